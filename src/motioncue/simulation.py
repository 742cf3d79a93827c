"""Closed-loop simulation: scenario -> reference -> MCA -> emulator -> what the driver felt.

:func:`simulate` runs any MCA that follows :class:`~motioncue.protocol.MotionCueingAlgorithm`
at its own rate against the platform emulator and returns a :class:`SimulationResult`. The
perceived signals of the simulator are computed from the emulator's real motion (forward
kinematics of the simulated legs), never from the MCA's own prediction.

The loop at sample ``k`` (time ``t_k``)::

    command_k = mca.step(CueingInput(t_k, f_s[k], omega_s[k], perceived_s[k], preview_k), state_k)
    sent_k = limiter(command_k)          # only with limiter=LimiterConfig(...)
    state_{k+1} = emulator.step(sent_k)

With ``limiter`` (a :class:`~motioncue.limiter.LimiterConfig`; off by default) the server's
final limiter (:class:`motioncue.limiter.PoseLimiter`) sits between the MCA and the emulator,
as on a rig: it keeps the legs ``leg_margin`` inside their range and their set-points' speed
and acceleration at the given fractions of the platform's limits, whatever the MCA asks; a
command within those limits passes unchanged. Each command it had to change is a
``command_limited`` event (one per changed leg), beside the emulator's own events. Off, the
emulator receives the MCA's commands as they are (what the MCA asks of the platform on its
own; the emulator clamps set-points and has end stops).
"""

from __future__ import annotations

import json
import platform as _pyplatform
import time
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, frames, metrics
from .emulator import EmulatorConfig, LimitEvent, PlatformEmulator
from .errors import ConfigError, InputDataError
from .protocol import Configured, CueingInput, MotionCueingAlgorithm, built_for, check_platform
from .reference import Reference, ReferenceConfig, build_reference, prediction
from .limiter import LimiterConfig, PoseLimiter

__all__ = ["SimulationResult", "simulate", "eye_point_motion"]

#: Time series of a result: name -> number of columns.
SERIES = {
    "ref_f": 3, "ref_omega": 3, "ref_f_scaled": 3, "ref_omega_scaled": 3,
    "ref_perceived": 6, "ref_perceived_scaled": 6,
    "sim_f": 3, "sim_omega": 3, "perceived": 6,
    "pose": 6, "pose_rate": 6, "pose_accel": 6, "legs": 6, "leg_rates": 6,
    "cmd_pose": 6, "cmd_rate": 6, "cmd_accel": 6,
}


def eye_point_motion(pose, pose_rate, pose_accel, eye_point):
    """Specific force [m/s^2] and angular velocity [rad/s] at the eye point in DF, for (n, 6) motion
    (:func:`motioncue.frames.pose_eye_motion`, kept here under its old name)."""
    return frames.pose_eye_motion(pose, pose_rate, pose_accel, eye_point)


def _jsonable(obj: Any) -> Any:
    if is_dataclass(obj) and not isinstance(obj, type):
        return {k: _jsonable(v) for k, v in asdict(obj).items()}
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return repr(obj)


@dataclass
class SimulationResult:
    """Everything a closed-loop run produced.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time [s].
    series : dict of str to ndarray
        Time series, each (n, k); names and widths in :data:`SERIES`:
        ``ref_f``/``ref_omega`` vehicle signals at the eye point, ``*_scaled`` after scaling,
        ``ref_perceived``/``ref_perceived_scaled`` perceived references (6: f_hat [m/s^2],
        omega_hat [rad/s]); ``sim_f``/``sim_omega`` what the simulator produced at the eye point,
        ``perceived`` what its driver perceives; ``pose``/``pose_rate``/``pose_accel``,
        ``legs``/``leg_rates`` the emulator's measured motion; ``cmd_*`` the MCA's commands.
    compute_time : ndarray, shape (n,)
        Wall time of each ``mca.step`` [s].
    diagnostics : dict of str to ndarray
        The MCA's per-step diagnostics.
    events : list of LimitEvent
        Every limit the emulator reached.
    metadata : dict
        Scenario, MCA, platform, reference and emulator configuration, versions, dt.
    """

    t: np.ndarray
    series: dict[str, np.ndarray]
    compute_time: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[LimitEvent] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(f"SimulationResult has no attribute {name!r}")

    @property
    def dt(self) -> float:
        return float(self.metadata.get("dt", self.t[1] - self.t[0]))

    @property
    def leg_range(self) -> tuple[float, float]:
        return float(self.metadata["leg_min"]), float(self.metadata["leg_max"])

    def event_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for e in self.events:
            counts[e.kind] = counts.get(e.kind, 0) + 1
        return counts

    # ------------------------------------------------------------------ indicators
    def indicators(self, max_delay: float = metrics.DEFAULT_MAX_DELAY) -> dict[str, Any]:
        """The thesis' indicators of this run, JSON-ready.

        Tracking is judged against the scaled perceived reference (what the MCA was asked to
        deliver); thresholds are table A.3's.
        """
        from .vestibular import THRESHOLDS

        track = metrics.tracking_indicators(self.series["ref_perceived_scaled"], self.series["perceived"],
                                            self.dt, THRESHOLDS.as_array(), max_delay)
        leg_min, leg_max = self.leg_range
        ct = self.compute_time
        return {
            "tracking": {name: ind.to_dict() for name, ind in track.items()},
            "workspace": metrics.workspace_indicators(self.series["legs"], leg_min, leg_max,
                                                      self.series["leg_rates"], self.dt),
            "events": self.event_counts(),
            "compute_time": {
                "median_s": float(np.median(ct)), "p99_s": float(np.percentile(ct, 99)),
                "max_s": float(np.max(ct)), "sample_time_s": self.dt,
                "overruns": int(np.count_nonzero(ct > self.dt)),
            },
            "mca": self.metadata.get("mca", {}).get("name"),
            "scenario": self.metadata.get("scenario", {}).get("name"),
        }

    # ---------------------------------------------------------------- persistence
    def save(self, path) -> Path:
        """Write the result as Parquet (``.parquet``) or NPZ (``.npz``) with its metadata."""
        path = Path(path)
        meta = json.dumps(_jsonable({"metadata": self.metadata,
                                     "events": [asdict(e) for e in self.events]}))
        columns: dict[str, np.ndarray] = {"t": self.t, "compute_time": self.compute_time}
        for name, arr in self.series.items():
            for j in range(arr.shape[1]):
                columns[f"{name}.{j}"] = arr[:, j]
        for name, arr in self.diagnostics.items():
            columns[f"diag.{name}"] = np.asarray(arr, dtype=float)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".npz":
            np.savez_compressed(path, __meta__=np.array(meta), **columns)
        elif path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: np.asarray(v) for k, v in columns.items()})
            table = table.replace_schema_metadata({b"motioncue": meta.encode()})
            pq.write_table(table, path)
        else:
            raise ConfigError("path", str(path), "a file name ending in .parquet or .npz")
        return path

    @classmethod
    def load(cls, path) -> "SimulationResult":
        """Read a result written by :meth:`save`."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["__meta__"]))
                columns = {k: data[k] for k in data.files if k != "__meta__"}
        elif path.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            raw = (table.schema.metadata or {}).get(b"motioncue")
            if raw is None:
                raise InputDataError("motioncue metadata", "is missing: not a motioncue result", source=str(path))
            meta = json.loads(raw.decode())
            columns = {name: table.column(name).to_numpy() for name in table.column_names}
        else:
            raise ConfigError("path", str(path), "a file name ending in .parquet or .npz")
        series = {}
        for name, width in SERIES.items():
            if f"{name}.0" in columns:
                series[name] = np.column_stack([columns[f"{name}.{j}"] for j in range(width)])
        diagnostics = {k[5:]: v for k, v in columns.items() if k.startswith("diag.")}
        events = [LimitEvent(**e) for e in meta["events"]]
        return cls(t=columns["t"], series=series, compute_time=columns["compute_time"],
                   diagnostics=diagnostics, events=events, metadata=meta["metadata"])


def _progress(n: int, enabled: bool, desc: str):
    if not enabled or n < 1000:
        return None
    from tqdm import tqdm

    return tqdm(total=n, desc=desc, unit="step", mininterval=0.5, leave=False)


def simulate(
    scenario,
    mca: MotionCueingAlgorithm,
    platform=None,
    *,
    reference: ReferenceConfig | Reference | None = None,
    emulator: EmulatorConfig | None = None,
    duration: float | None = None,
    limiter: LimiterConfig | None = None,
    progress: bool = False,
) -> SimulationResult:
    """Run ``mca`` on ``scenario`` in closed loop with the platform emulator.

    Parameters
    ----------
    scenario : motioncue.scenarios.Scenario
        Vehicle motion at the eye point; resampled to ``mca.dt`` if its own step differs.
    mca : MotionCueingAlgorithm
        Any MCA (``reset``/``step``/``diagnostics``).
    platform : StewartPlatform, optional
        The emulated platform. Default: the one the MCA was built for
        (:class:`~motioncue.protocol.PlatformBound`), else the "davsi" preset. An MCA built for
        another platform is refused.
    reference : ReferenceConfig or Reference, optional
        How the reference is made (scale, vestibular set, prediction) or a prebuilt one at
        ``mca.dt``.
    emulator : EmulatorConfig, optional
    duration : float, optional
        Simulate only the first ``duration`` seconds [s].
    limiter : LimiterConfig, optional
        Put the server's final command limiter between the MCA and the emulator; ``None`` (the
        default) sends the MCA's commands unchanged. The ``cmd_*`` series are what the MCA
        asked for either way; ``command_limited`` events say where the limiter acted.
    progress : bool
        Show a progress bar for long runs.
    """
    if not isinstance(mca, MotionCueingAlgorithm):
        raise ConfigError("mca", type(mca).__name__, "an object with name, dt, horizon, reset, step, diagnostics")
    if platform is None:
        platform = built_for(mca)
    if platform is None:
        from .platform import StewartPlatform

        platform = StewartPlatform.preset("davsi")
    check_platform(mca, platform)
    dt = float(mca.dt)
    if isinstance(reference, Reference):
        ref = reference
        if abs(ref.dt - dt) > 1e-9 * dt:
            raise ConfigError("reference", f"dt={ref.dt}", f"a reference built at the MCA's dt={dt}")
    else:
        ref = build_reference(scenario, reference, dt=dt)
    n = len(ref)
    if duration is not None:
        n = min(n, int(round(duration / dt)) + 1)
    predictor = prediction(ref.config.prediction, ref.config)
    horizon = np.asarray(mca.horizon, dtype=float)
    if limiter is not None and not isinstance(limiter, LimiterConfig):
        raise ConfigError("limiter", type(limiter).__name__, "a LimiterConfig or None")
    emu = PlatformEmulator(platform, dt, emulator)
    state = emu.reset()
    guard = PoseLimiter(platform, limiter, dt) if limiter is not None else None
    if guard is not None:
        guard.reset(state.pose)
    limited: list[LimitEvent] = []
    mca.reset(state)

    rec = {name: np.empty((n, 6)) for name in ("pose", "pose_rate", "pose_accel", "legs", "leg_rates",
                                               "cmd_pose", "cmd_rate", "cmd_accel")}
    compute = np.empty(n)
    diag: dict[str, np.ndarray] = {}
    bar = _progress(n, progress, f"{mca.name} on {getattr(scenario, 'name', 'scenario')}")
    for k in range(n):
        preview = predictor.preview(ref, k, horizon) if horizon.size else None
        inp = CueingInput(t=float(ref.t[k]), f=ref.f_scaled[k], omega=ref.omega_scaled[k],
                          perceived=ref.perceived_scaled[k], preview=preview)
        tic = time.perf_counter()
        cmd = mca.step(inp, state)
        compute[k] = time.perf_counter() - tic
        for key, value in mca.diagnostics().items():
            if key not in diag:
                diag[key] = np.full(n, np.nan)
            diag[key][k] = value
        rec["pose"][k], rec["pose_rate"][k], rec["pose_accel"][k] = state.pose, state.pose_rate, state.pose_accel
        rec["legs"][k], rec["leg_rates"][k] = state.legs, state.leg_rates
        rec["cmd_pose"][k], rec["cmd_rate"][k], rec["cmd_accel"][k] = cmd.pose, cmd.pose_rate, cmd.pose_accel
        if guard is not None:
            cmd, legs, was_limited = guard.apply(cmd)
            if was_limited:
                limited.extend(LimitEvent(float(ref.t[k]), int(i), "command_limited", float(guard.target[i]))
                               for i in np.flatnonzero(guard.changed))
        state = emu.step(cmd)
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()

    eye = platform.geometry.eye_point
    sim_f, sim_omega = eye_point_motion(rec["pose"], rec["pose_rate"], rec["pose_accel"], eye)
    perceived = ref.config.vestibular_model(dt).simulate(np.hstack([sim_f, sim_omega]))
    if not np.all(np.isfinite(perceived)):
        raise InputDataError("perceived", "is not finite: the simulated motion diverged")
    series = {
        "ref_f": ref.f[:n], "ref_omega": ref.omega[:n], "ref_f_scaled": ref.f_scaled[:n],
        "ref_omega_scaled": ref.omega_scaled[:n], "ref_perceived": ref.perceived[:n],
        "ref_perceived_scaled": ref.perceived_scaled[:n],
        "sim_f": sim_f, "sim_omega": sim_omega, "perceived": perceived, **rec,
    }
    metadata = {
        "dt": dt,
        "scenario": {"name": getattr(scenario, "name", "scenario"),
                     "parameters": getattr(scenario, "parameters", {})},
        "mca": {"name": mca.name, "config": _jsonable(mca.config if isinstance(mca, Configured) else None)},
        "platform": _jsonable(platform.geometry),
        "reference": _jsonable(ref.config),
        "emulator": _jsonable(emu.config),
        "limiter": _jsonable(limiter),
        "leg_min": emu.leg_min, "leg_max": emu.leg_max,
        "versions": {"motioncue": __version__, "numpy": np.__version__,
                     "python": _pyplatform.python_version()},
    }
    return SimulationResult(t=ref.t[:n].copy(), series=series, compute_time=compute, diagnostics=diag,
                            events=sorted(emu.events + limited, key=lambda e: e.t), metadata=metadata)

"""The score `motioncue tune` minimises: perceived tracking error relative to no motion at all.

For each drive the MCA runs in closed loop with the platform emulator
(:func:`motioncue.simulation.simulate`) and its perceived motion is compared with the scaled
perceived reference, channel by channel, as the comparison report judges it
(:data:`JUDGED`, which :mod:`motioncue.compare` uses too: surge, sway and heave over the whole drive, roll, pitch and
yaw where the reference is above its perception threshold). Each channel's RMSE is divided by
the RMSE of the null MCA (``make("null")``, the platform standing still) on the same drive,
so 1.0 means "no better than no motion" and 0 is perfect tracking. Only the channels the drive
excites perceptibly are judged: those whose null RMSE reaches the channel's perception
threshold (table A.3; for roll, pitch and yaw, judged on their above-threshold samples, any
above-threshold sample will do). Without that rule a channel the drive barely moves (heave
while braking: null RMSE 0.03 m/s^2 against a 0.28 m/s^2 threshold) divides an unfelt error by
a tiny number and dominates the score. Spurious motion on the other channels still counts
through the false-cue penalty. The score of a drive is

``sum_c w_c rmse_c / rmse_null_c / sum_c w_c + false_cue_weight * false_fraction``

with ``false_fraction`` the mean over the six channels of the time with a wrong cue over the
drive's duration: a false cue (perceived above threshold with the opposite sign of the
reference) or a spurious one (perceived above threshold while the reference is below it:
motion the car does not have, such as the roll of a tilt the canals notice), table A.3
thresholds. A sample that is both counts once. The score of a set of drives is the mean of their scores.

A trial is infeasible, and pruned rather than scored, when the emulator reports a limit event
(a clamped set-point, a leg speed or acceleration limit, an end stop), a leg leaves its range,
the MCA raises (a solver failure) or the perceived motion is not finite.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, MotioncueError
from ..cueing.search_space import SearchSpace
from ..platform import load_platform

__all__ = ["ObjectiveWeights", "TuneProblem", "Infeasible", "prepare", "evaluate", "drive_score",
           "build_mca", "base_config", "load_platform", "wrong_cue_seconds", "scenario_digest",
           "platform_key", "CHANNELS", "JUDGED"]

#: Version of the score's definition; a stored study made with another is not resumed.
OBJECTIVE_VERSION = 3
#: The six perceived channels, in the order of the weights.
CHANNELS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
#: Channels on which tracking is judged, here and in the comparison report: the translational
#: ones over the whole drive, the rotational ones on their above-threshold parts (below
#: threshold nobody feels them, thesis sec. 6.2); ``(channel, indicator suffix)``.
JUDGED = (("surge", ""), ("sway", ""), ("heave", ""), ("roll", "_above"), ("pitch", "_above"), ("yaw", "_above"))


@dataclass(frozen=True)
class ObjectiveWeights:
    """Weights of the tuning objective."""

    channels: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    """Weight of each judged channel's normalised RMSE, surge sway heave roll pitch yaw [-]."""
    false_cue: float = 1.0
    """Penalty per unit of wrong-cue (false or spurious) time fraction, mean over the channels [-]."""

    def __post_init__(self):
        w = tuple(float(x) for x in self.channels)
        if len(w) != 6 or not all(math.isfinite(x) and x >= 0 for x in w) or sum(w) <= 0:
            raise ConfigError("objective channel weights", self.channels,
                              "six finite weights >= 0, not all zero (surge,sway,heave,roll,pitch,yaw)")
        object.__setattr__(self, "channels", w)
        if not (math.isfinite(self.false_cue) and self.false_cue >= 0):
            raise ConfigError("objective false-cue weight", self.false_cue, "a finite float >= 0")


@dataclass(frozen=True)
class TuneProblem:
    """Everything a trial needs, picklable for Dask workers."""

    mca: str
    """MCA name for :func:`motioncue.cueing.make`."""
    space: SearchSpace
    """The parameters searched."""
    drives: tuple[str, ...]
    """Built-in scenario names or recording files (CSV/Parquet)."""
    platform: Any = "davsi"
    """Platform preset name or platform file, or a :class:`~motioncue.platform.StewartPlatform`."""
    dt: float = 0.01
    """Controller sample time [s]."""
    scale: float = 0.5
    """Scaling K of the non-gravity specific force and the angular velocity [-]."""
    prediction: str = "constant"
    """Reference prediction over an MPC's horizon."""
    duration: float | None = None
    """Use only the first ``duration`` seconds of each drive [s] (``--quick``)."""
    weights: ObjectiveWeights = field(default_factory=ObjectiveWeights)
    """Objective weights."""
    mca_options: dict[str, Any] = field(default_factory=dict)
    """Extra builder options (merged over the space's own ``builder_options``)."""
    null_rmse: tuple[tuple[float, ...], ...] = ()
    """Per drive, the null MCA's RMSE of each judged channel (filled by :func:`prepare`)."""
    scenarios: dict[str, Any] = field(default_factory=dict)
    """In-memory drives: drive name (as in ``drives``) -> :class:`~motioncue.scenarios.Scenario`,
    used instead of loading the name (a recording already in memory, a synthetic drive)."""
    base: Any = None
    """The config every trial starts from; None: the config the MCA's builder makes."""

    def options(self) -> dict[str, Any]:
        return {**self.space.builder_options, **self.mca_options}

    def drive_digest(self, source: str) -> str | None:
        """A hash of an in-memory drive's data (None for a name or file): part of the cache
        keys and of a stored study's signature, so different data is never mistaken for it."""
        scenario = self.scenarios.get(source)
        return None if scenario is None else scenario_digest(scenario)

    def platform_key(self) -> Any:
        """The platform as a hashable, JSON-able key: its name or file, or for a platform
        object its name and a hash of its pickled state."""
        return platform_key(self.platform)


def scenario_digest(scenario) -> str:
    """SHA-256 (first 16 hex digits) of a scenario's time, specific force and angular velocity."""
    import hashlib

    h = hashlib.sha256()
    for name in ("t", "f", "omega"):
        a = np.ascontiguousarray(np.asarray(getattr(scenario, name), dtype=float))
        h.update(name.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def platform_key(platform) -> Any:
    """See :meth:`TuneProblem.platform_key`."""
    if isinstance(platform, str):
        return platform
    import hashlib
    import pickle

    # the geometry and the limits, not the whole object: it caches forward-kinematics state
    state = pickle.dumps((platform.geometry, platform.limits))
    return f"{getattr(platform, 'name', 'platform')}#{hashlib.sha256(state).hexdigest()[:16]}"


def _load_platform(spec):
    """A platform from a name or file (:func:`load_platform`), or the platform object itself."""
    return load_platform(spec) if isinstance(spec, str) else spec


class Infeasible(MotioncueError):
    """A trial that must be pruned: a limit event, a leg out of range, a solver failure."""


# per-process caches: a Dask worker builds each drive's reference and the base MCA once
_DRIVES: dict[tuple, Any] = {}
_BASES: dict[tuple, Any] = {}
_NULLS: dict[tuple, tuple[float, ...]] = {}


def _drive(problem: TuneProblem, source: str):
    """``(scenario, reference)`` of one drive, cached per process."""
    from .. import scenarios
    from ..reference import ReferenceConfig, build_reference

    key = (source, problem.drive_digest(source), problem.dt, problem.scale, problem.prediction,
           problem.duration)
    if key not in _DRIVES:
        scenario = problem.scenarios.get(source)
        if scenario is None:
            scenario = scenarios.load(source)
        if problem.duration is not None:
            t0 = float(scenario.t[0])
            scenario = scenario.slice(t0, t0 + problem.duration)
        cfg = ReferenceConfig(scale=problem.scale, prediction=problem.prediction)
        _DRIVES[key] = (scenario, build_reference(scenario, cfg, dt=problem.dt))
    return _DRIVES[key]


def _construct(cls, config, platform):
    params = inspect.signature(cls).parameters
    return cls(config, platform=platform) if "platform" in params else cls(config)


def _base(problem: TuneProblem):
    """``(class, config, platform)`` of the MCA as its builder makes it, cached per process."""
    from ..cueing import make

    options = problem.options()
    key = (problem.mca, problem.platform_key(), problem.dt, repr(sorted(options.items())), repr(problem.base))
    if key not in _BASES:
        platform = _load_platform(problem.platform)
        mca = make(problem.mca, platform=platform, dt=problem.dt, **options)
        config = getattr(mca, "config", None)
        if config is None or not dataclasses.is_dataclass(config):
            raise ConfigError("--mca", problem.mca, "an MCA with a config dataclass to tune")
        if problem.base is not None:
            if type(problem.base) is not type(config):
                raise ConfigError("tune base config", type(problem.base).__name__,
                                  f"a {type(config).__name__} (the config of {problem.mca!r})")
            config = problem.base
        _BASES[key] = (type(mca), config, platform)
    return _BASES[key]


def base_config(problem: TuneProblem):
    """The config every trial starts from (``problem.base``, else the builder's default for the MCA)."""
    return _base(problem)[1]


def build_mca(problem: TuneProblem, values: dict[str, float] | None):
    """The MCA with the parameters ``values`` applied (``None``: the base config)."""
    cls, config, platform = _base(problem)
    if values:
        config = problem.space.apply(config, values)
    return _construct(cls, config, platform), platform


def _channel_errors(result) -> tuple[np.ndarray, np.ndarray]:
    """Judged RMSE and wrong-cue (false or spurious) seconds of each channel of a run."""
    from ..vestibular import THRESHOLDS

    ind = result.indicators()["tracking"]
    rmse = np.array([ind[ch][f"rmse{suffix}"] for ch, suffix in JUDGED], dtype=float)
    return rmse, wrong_cue_seconds(result.series["ref_perceived_scaled"], result.series["perceived"],
                                   THRESHOLDS.as_array(), result.dt)


def wrong_cue_seconds(reference, perceived, thresholds, dt: float) -> np.ndarray:
    """Per channel, the time [s] the perceived signal is above threshold while the reference is
    below it (spurious) or has the opposite sign (false); a sample that is both counts once."""
    ref, x = np.asarray(reference, float), np.asarray(perceived, float)
    felt = np.abs(x) > np.asarray(thresholds, float)
    unasked = np.abs(ref) <= np.asarray(thresholds, float)
    opposite = (np.sign(x) == -np.sign(ref)) & (ref != 0)
    return np.count_nonzero(felt & (unasked | opposite), axis=0) * float(dt)


def _check_feasible(result) -> None:
    if result.events:
        e = result.events[0]
        raise Infeasible(f"emulator limit event {e.kind} on leg {e.leg + 1} at t = {e.t:.2f} s "
                         f"({len(result.events)} events)")
    legs = result.series["legs"]
    lo, hi = result.leg_range
    if np.any(legs < lo) or np.any(legs > hi):
        raise Infeasible(f"a leg left [{lo:.4f}, {hi:.4f}] m")


def drive_score(rmse, false_seconds, null_rmse, duration: float, weights: ObjectiveWeights,
                thresholds=None) -> float:
    """Score of one drive from its judged RMSEs and false-cue seconds (see the module doc).

    ``thresholds`` are the six perception thresholds (default table A.3's); a channel is
    judged when its null RMSE is at least its threshold.
    """
    if thresholds is None:
        from ..vestibular import THRESHOLDS

        thresholds = THRESHOLDS.as_array()
    rmse, null_rmse = np.asarray(rmse, float), np.asarray(null_rmse, float)
    w = np.asarray(weights.channels, float)
    with np.errstate(invalid="ignore"):
        used = np.isfinite(null_rmse) & (null_rmse >= np.asarray(thresholds, float)) & (w > 0)
    if not used.any():
        raise ConfigError("drive", "(no judged channel)", "a drive whose perceived motion reaches the "
                          "perception threshold on at least one weighted channel")
    tracking = float(np.sum(w[used] * rmse[used] / null_rmse[used]) / np.sum(w[used]))
    false_fraction = float(np.mean(np.asarray(false_seconds, float))) / duration
    return tracking + weights.false_cue * false_fraction


def _run(problem: TuneProblem, source: str, mca, platform):
    from ..simulation import simulate

    scenario, ref = _drive(problem, source)
    return simulate(scenario, mca, platform, reference=ref)


def prepare(problem: TuneProblem) -> TuneProblem:
    """Load every drive and run the null MCA on it: the problem with ``null_rmse`` filled.

    Raises the loader's error for a bad drive before any trial runs.
    """
    from ..cueing import make

    platform = _load_platform(problem.platform)
    nulls = []
    for source in problem.drives:
        key = (source, problem.drive_digest(source), problem.platform_key(), problem.dt, problem.scale, problem.prediction, problem.duration)
        if key not in _NULLS:
            rmse, _false = _channel_errors(_run(problem, source, make("null", dt=problem.dt), platform))
            _NULLS[key] = tuple(float(x) for x in rmse)
        nulls.append(_NULLS[key])
    return dataclasses.replace(problem, null_rmse=tuple(nulls))


def evaluate(problem: TuneProblem, values: dict[str, float] | None, number: int = -1) -> dict[str, Any]:
    """Score of the parameters ``values`` on the problem's drives (a pure function of its inputs).

    Returns
    -------
    dict
        ``number``; ``state`` ("complete" or "pruned"); ``value`` (the mean drive score, NaN if
        pruned); ``drives`` (drive -> score); ``reason`` (why it was pruned, else "").
    """
    if len(problem.null_rmse) != len(problem.drives):
        problem = prepare(problem)
    scores: dict[str, float] = {}
    try:
        mca, platform = build_mca(problem, values)
        for source, null in zip(problem.drives, problem.null_rmse):
            result = _run(problem, source, mca, platform)
            _check_feasible(result)
            rmse, false = _channel_errors(result)
            duration = float(result.t[-1] - result.t[0]) + result.dt
            scores[source] = drive_score(rmse, false, null, duration, problem.weights)
    except Infeasible as exc:
        return {"number": number, "state": "pruned", "value": float("nan"), "drives": scores,
                "reason": str(exc)}
    except MotioncueError as exc:  # a solver failure, a config the parameters made invalid
        return {"number": number, "state": "pruned", "value": float("nan"), "drives": scores,
                "reason": f"{type(exc).__name__}: {exc}"}
    value = float(np.mean(list(scores.values())))
    if not math.isfinite(value):
        return {"number": number, "state": "pruned", "value": float("nan"), "drives": scores,
                "reason": "non-finite score"}
    return {"number": number, "state": "complete", "value": value, "drives": scores, "reason": ""}

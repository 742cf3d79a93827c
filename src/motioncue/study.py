"""Appendix E's case studies as grids of closed-loop runs, computed on a Dask cluster.

=============  ==============================================================  ===========
study          grid                                                            thesis
=============  ==============================================================  ===========
``sampling``   NMPC, N = 50, Ts in {0.05, 0.02, 0.01, 0.005} s                 E.1.1
``horizon``    NMPC, Ts = 0.01 s, N in {20, 50, 100, 200}                      E.1.2
``prediction`` NMPC, constant / known / trend prediction x N in {20, 50, 100}  E.1.3
``adaptive``   NMPC on the double slalom, adaptive vs constant weights         E.1.4
=============  ==============================================================  ===========

Every grid point is a plain dict (scenario, MCA and its options, dt, reference settings) run
by :func:`run_point`, a pure function of that dict. Results are cached on disk by a hash of
the point and motioncue's version, so a rerun computes only what changed. The grid runs on a
local Dask cluster by default (``LocalCluster``, one thread per worker process), on an existing
scheduler with ``scheduler=ADDRESS``, or in this process with ``in_process=True``.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import __version__
from ._json import clean, dumps
from ._validate import choice
from .errors import ConfigError

__all__ = ["STUDIES", "grid", "run_point", "run_study", "StudyResult", "point_key"]

STUDIES = ("sampling", "horizon", "prediction", "adaptive")


def _point(scenario, mca="nmpc", dt=0.01, prediction="constant", duration=None, **options) -> dict[str, Any]:
    return {"scenario": scenario, "mca": mca, "dt": dt, "prediction": prediction,
            "duration": duration, "options": options}


def grid(name: str, scenario: str = "slalom", quick: bool = False) -> list[dict[str, Any]]:
    """The grid points of study ``name`` on ``scenario`` (a built-in name or a recording path).

    ``quick`` shortens the runs (first 6 s) and the grids, for tests and smoke runs.
    """
    choice("study", name, STUDIES)
    duration = 6.0 if quick else None
    if name == "sampling":
        values = (0.02, 0.01) if quick else (0.05, 0.02, 0.01, 0.005)
        return [_point(scenario, dt=v, duration=duration, horizon=50) for v in values]
    if name == "horizon":
        values = (20, 50) if quick else (20, 50, 100, 200)
        return [_point(scenario, duration=duration, horizon=v) for v in values]
    if name == "prediction":
        values = (20, 50) if quick else (20, 50, 100)
        return [_point(scenario, prediction=p, duration=duration, horizon=v)
                for p in ("constant", "known", "trend") for v in values]
    # adaptive weights show at the platform's limits: the double-amplitude slalom (E.1.4)
    target = "slalom2x" if scenario == "slalom" else scenario
    return [_point(target, duration=duration, adaptive_weights=a) for a in (True, False)]


def point_key(point: dict[str, Any]) -> str:
    """Cache key of a grid point: a hash of the point and motioncue's version."""
    blob = json.dumps({"point": point, "version": __version__}, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


def _peak_leg_speed_near_limit(result, fraction: float = 0.1) -> float:
    """Largest leg speed [m/s] while a leg is within ``fraction`` of the stroke from a limit."""
    import numpy as np

    lo, hi = result.leg_range
    near = (result.legs < lo + fraction * (hi - lo)) | (result.legs > hi - fraction * (hi - lo))
    speeds = np.abs(result.leg_rates)[near]
    return float(speeds.max()) if speeds.size else 0.0


def run_point(point: dict[str, Any]) -> dict[str, Any]:
    """Run one grid point and return its indicators (JSON-ready); a pure function of ``point``."""
    from . import scenarios
    from .cueing import make
    from .platform import StewartPlatform
    from .reference import ReferenceConfig
    from .simulation import simulate

    platform = StewartPlatform.preset("davsi")
    scenario = scenarios.load(point["scenario"])
    reference = ReferenceConfig(prediction=point["prediction"])
    mca = make(point["mca"], platform=platform, dt=point["dt"], scenario=scenario, reference=reference,
               **point["options"])
    tic = time.perf_counter()
    result = simulate(scenario, mca, platform, reference=reference, duration=point["duration"])
    ind = result.indicators()
    ind["peak_leg_speed_near_limit"] = _peak_leg_speed_near_limit(result)
    ind["wall_s"] = time.perf_counter() - tic
    return clean({"point": point, "key": point_key(point), "indicators": ind})


@dataclass
class StudyResult:
    """Outcome of :func:`run_study`.

    Attributes
    ----------
    name : str
    points : list of dict
        The grid, in order.
    results : list of dict
        :func:`run_point` output per grid point, in grid order.
    computed : int
        How many points were computed (the rest came from the cache).
    backend : str
        ``"dask"`` with the scheduler address, or ``"in-process"``.
    """

    name: str
    points: list[dict[str, Any]]
    results: list[dict[str, Any]] = field(default_factory=list)
    computed: int = 0
    backend: str = ""

    def table(self) -> str:
        """One line per grid point: its varied settings and the main indicators."""
        lines = []
        for r in self.results:
            p, ind = r["point"], r["indicators"]
            tr, ct = ind["tracking"], ind["compute_time"]
            setting = ", ".join(f"{k}={v}" for k, v in {"dt": p["dt"], "prediction": p["prediction"],
                                                         **p["options"]}.items())
            lines.append(
                f"{setting:<45} RMSE surge {tr['surge']['rmse']:.4f} sway {tr['sway']['rmse']:.4f} "
                f"roll {tr['roll']['rmse']:.4f} | ED sway {_num(tr['sway']['ed'])} s | "
                f"IQR {ind['workspace']['iqr_mean'] * 1000:.1f} mm | p99 {ct['p99_s'] * 1000:.2f} ms")
        return "\n".join(lines)


def _num(x) -> str:
    return "n/a" if x is None else f"{x:.2f}"


def _validate_scenario(scenario: str) -> None:
    """Load the scenario once so that a bad file stops the study before any work."""
    from . import scenarios

    scenarios.load(scenario)


def run_study(name: str, scenario: str = "slalom", *, out_dir: Path | str = "out/study", quick: bool = False,
              scheduler: str | None = None, workers: int = 2, in_process: bool = False,
              progress: bool = True, use_cache: bool = True) -> StudyResult:
    """Run study ``name`` (see :data:`STUDIES`) and write ``<out_dir>/<name>/study.json``.

    Parameters
    ----------
    name : str
    scenario : str
        Built-in scenario name or recording file.
    out_dir : path
        Results and the per-point cache (``cache/``) go here.
    quick : bool
        Short runs and small grids.
    scheduler : str, optional
        Address of an existing Dask scheduler; default: a local cluster of ``workers`` processes.
    workers : int
        Worker processes of the local cluster.
    in_process : bool
        Run the grid here, one point after another, without Dask.
    progress : bool
        Show a progress bar.
    use_cache : bool
        Reuse cached points.
    """
    if workers < 1:
        raise ConfigError("workers", workers, "an integer >= 1")
    points = grid(name, scenario, quick=quick)
    for p in {p["scenario"] for p in points}:
        _validate_scenario(p)
    out = Path(out_dir) / name
    cache = out / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    found: dict[str, dict] = {}
    todo = []
    for p in points:
        path = cache / f"{point_key(p)}.json"
        if use_cache and path.is_file():
            found[point_key(p)] = json.loads(path.read_text())
        else:
            todo.append(p)
    backend = "in-process"
    if todo:
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc=f"study {name}", unit="run")

        def done(res):
            (cache / f"{res['key']}.json").write_text(dumps(res, indent=1))
            found[res["key"]] = res
            if bar is not None:
                bar.update()

        if in_process:
            for p in todo:
                done(run_point(p))
        else:
            backend = _run_dask(todo, done, scheduler, workers)
        if bar is not None:
            bar.close()
    study = StudyResult(name=name, points=points, results=[found[point_key(p)] for p in points],
                        computed=len(todo), backend=backend)
    (out / "study.json").write_text(dumps({"study": name, "scenario": scenario, "backend": backend,
                                           "computed": study.computed, "results": study.results}, indent=1))
    return study


def _run_dask(todo, done, scheduler: str | None, workers: int) -> str:
    from distributed import Client, LocalCluster, as_completed

    if scheduler:
        client, cluster = Client(scheduler), None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    try:
        address = client.scheduler.address
        futures = client.map(run_point, todo, pure=False)
        for fut in as_completed(futures):
            done(fut.result())
        return f"dask {address}" + ("" if scheduler else f" (local cluster, {workers} workers)")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

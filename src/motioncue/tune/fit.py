"""Fit an MCA to one drive with the tune machinery: ``compare --fit drive`` and
:func:`fit_classical`.

:func:`fit_to_drive` runs the MCA's declared search space (:func:`motioncue.tune.search_space`)
on that single drive with :func:`~motioncue.tune.runner.run_tune`: the same objective as
``motioncue tune`` (perceived RMSE per judged channel over the null MCA's, plus the wrong-cue
penalty; infeasible trials pruned), seeded, in this process by default, in a temporary study
directory unless ``out`` is given. Trial 0 is the starting config (the MCA's preset, or the
config given), so the fit is never worse on that drive than its preset when the preset is
feasible there and inside the space's ranges. When every trial is pruned the preset is kept
and the record says so.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["fit_to_drive", "fit_config", "fit_classical", "describe", "FIT_TRIALS", "FIT_SEED"]

#: Trial budget of a per-drive fit when none is given (``compare --fit drive`` without
#: ``--fit-trials``, :func:`fit_classical`): trial 0 is the preset and 7 more are searched. A closed-loop trial costs one run of the drive in the emulator (about
#: 3 ms per 10 ms sample on this project's 2-core test machine), so a fit to the 129 s lap
#: costs about 8 runs of it.
FIT_TRIALS = 8
#: Sampler seed of a per-drive fit when none is given.
FIT_SEED = 0


def _drive_name(scenario) -> str:
    name = str(getattr(scenario, "name", "") or "drive")
    return name


def _problem(mca: str, scenario, platform, dt: float, reference, space, base, mca_options, weights):
    from ..reference import ReferenceConfig
    from . import search_space
    from .objective import ObjectiveWeights, TuneProblem

    reference = reference or ReferenceConfig()
    default = ReferenceConfig(scale=reference.scale, prediction=reference.prediction)
    if reference != default:
        # the objective builds its reference from the scale and the prediction only
        raise ConfigError("reference", reference, "a ReferenceConfig that differs from the default only "
                          "in scale and prediction (the tune objective's reference)")
    options = {k: v for k, v in (mca_options or {}).items() if k != "tune"}
    name = _drive_name(scenario)
    return TuneProblem(mca=mca, space=space or search_space(mca), drives=(name,), platform=platform,
                       dt=float(dt), scale=float(reference.scale), prediction=reference.prediction,
                       weights=weights or ObjectiveWeights(), mca_options=options,
                       scenarios={name: scenario}, base=base)


def _run(problem, trials: int, seed: int, out, sampler: str, in_process: bool, workers: int,
         scheduler: str | None, progress: bool):
    from .runner import run_tune

    kwargs = dict(seed=seed, sampler=sampler, in_process=in_process, workers=workers,
                  scheduler=scheduler, progress=progress, start_from_base=True)
    if out is not None:
        return run_tune(problem, trials, Path(out), **kwargs)
    with tempfile.TemporaryDirectory(prefix="motioncue-fit-") as tmp:
        return run_tune(problem, trials, Path(tmp), **kwargs)


def _record(result, trials: int, seed: int, sampler: str) -> dict[str, Any]:
    """What a fit did, for the comparison's config and report (JSON-able)."""
    problem = result.problem
    rows = result.trials
    base = result.baseline.get("train", {})
    scenario = problem.scenarios[problem.drives[0]]
    record: dict[str, Any] = {
        "drive": problem.drives[0],
        "drive_s": float(scenario.t[-1] - scenario.t[0]),
        "trials": len(rows), "budget": int(trials),
        "complete": sum(r["state"] == "complete" for r in rows),
        "seed": int(seed), "sampler": sampler,
        "parameters": list(problem.space.names),
        "fitted": result.best is not None,
        "preset_score": base.get("value", float("nan")) if base.get("state") == "complete" else None,
        "preset_pruned": base.get("reason") or None if base.get("state") not in (None, "complete") else None,
        "best_score": result.train_score if result.best is not None else None,
        "best_trial": result.best["number"] if result.best is not None else None,
        "best_params": dict(result.best["params"]) if result.best is not None else {},
        "table": [{"number": r["number"], "state": r["state"], "score": r["value"], **r["params"],
                   "reason": r["reason"]} for r in rows],
    }
    if result.best is None:
        reasons = sorted({r["reason"] for r in rows if r["reason"]})
        record["note"] = ("every trial was pruned (infeasible), the preset is kept: "
                          + "; ".join(reasons[:3]))
    return record


def fit_config(mca: str, config, platform, scenario, *, dt: float | None = None, reference=None,
               trials: int = FIT_TRIALS, seed: int = FIT_SEED, out=None, space=None,
               mca_options: dict[str, Any] | None = None, weights=None, sampler: str = "tpe",
               in_process: bool = True, workers: int = 1, scheduler: str | None = None,
               progress: bool = False):
    """Fit ``config`` (an MCA's config dataclass) to one drive; see :func:`fit_to_drive`.

    Returns
    -------
    config : same type as ``config``
        The config with the best trial's parameters (``config`` itself when every trial was
        pruned).
    record : dict
        As :func:`fit_to_drive`'s.
    """
    if not dataclasses.is_dataclass(config):
        raise ConfigError("config", config, f"a config dataclass of {mca!r}")
    dt = float(getattr(config, "dt", 0.01) if dt is None else dt)
    problem = _problem(mca, scenario, platform, dt, reference, space, config, mca_options, weights)
    result = _run(problem, trials, seed, out, sampler, in_process, workers, scheduler, progress)
    record = _record(result, trials, seed, sampler)
    if result.best is None:
        return config, record
    return result.problem.space.apply(config, result.best["params"]), record


def fit_to_drive(name: str, scenario, platform, dt: float = 0.01, reference=None,
                 trials: int = FIT_TRIALS, seed: int = FIT_SEED, out=None, *, space=None, base=None,
                 mca_options: dict[str, Any] | None = None, weights=None, sampler: str = "tpe",
                 in_process: bool = True, workers: int = 1, scheduler: str | None = None,
                 progress: bool = False):
    """Fit the MCA ``name`` to one drive with the tune machinery.

    Parameters
    ----------
    name : str
        An MCA with a declared search space (:data:`motioncue.tune.MCA_SPACES`).
    scenario : Scenario
        The drive (in memory: a built-in scenario, a recording, a synthetic drive).
    platform : str or StewartPlatform
        Platform preset name or file, or the platform itself.
    dt : float
        Controller sample time [s].
    reference : ReferenceConfig, optional
        Its ``scale`` and ``prediction`` (the objective's reference uses only these).
    trials : int
        Trial budget (trial 0 is the starting config).
    seed : int
        Sampler seed.
    out : path, optional
        Study directory (kept); default a temporary one, removed afterwards.
    space : SearchSpace, optional
        Default the MCA's declared space.
    base : config dataclass, optional
        Where the search starts; default the config the MCA's builder makes with
        ``mca_options`` (its preset).
    mca_options : dict, optional
        Builder options (e.g. ``preset="FILE.toml"``); ``tune`` is dropped (no nested fit).
    weights : ObjectiveWeights, optional
    sampler, in_process, workers, scheduler, progress
        As :func:`~motioncue.tune.runner.run_tune` (default in process, one trial at a time).

    Returns
    -------
    mca : MCA
        Built with the best trial's parameters (the preset when every trial was pruned).
    record : dict
        ``drive``, ``drive_s`` [s], ``trials`` (finished), ``budget``, ``complete``, ``seed``,
        ``sampler``, ``parameters`` (searched), ``fitted`` (False when every trial was pruned),
        ``preset_score`` (the starting config's score on the drive; None if it is infeasible
        there, ``preset_pruned`` then says why), ``best_score``, ``best_trial``,
        ``best_params``, ``table`` (one row per trial), and ``note`` when nothing was fitted.
    """
    from .objective import build_mca

    from .._validate import choice
    from . import MCA_SPACES

    choice("fit mca", name, MCA_SPACES)
    problem = _problem(name, scenario, platform, dt, reference, space, base, mca_options, weights)
    result = _run(problem, trials, seed, out, sampler, in_process, workers, scheduler, progress)
    record = _record(result, trials, seed, sampler)
    mca, _platform = build_mca(result.problem, result.best["params"] if result.best is not None else None)
    return mca, record


def fit_classical(config, platform, scenario, reference_scale: float = 0.5, *, trials: int = FIT_TRIALS,
                  seed: int = FIT_SEED, out=None):
    """Fit a classical washout to a scenario (thesis E.2: re-tuned "for every maneuver to
    achieve the best possible results"): :func:`fit_config` with the classical search space.

    The space (:func:`motioncue.cueing.washout.classical.search_space`: gain, break
    frequencies, tilt bound) is searched on this one drive in closed loop with the emulator,
    starting from ``config`` (trial 0); the score is the tune objective and a trial with an
    emulator limit event is pruned.

    Parameters
    ----------
    config : ClassicalConfig
        Starting config (trial 0).
    platform : StewartPlatform or str
    scenario : Scenario or str
        The drive, or a built-in scenario name.
    reference_scale : float
        Upstream scaling K [-].
    trials : int
        Trial budget (:data:`FIT_TRIALS`).
    seed : int
        Sampler seed.
    out : path, optional
        Keep the study in this directory (default a temporary one).

    Returns
    -------
    config : ClassicalConfig
        The best trial's config (``config`` itself when every trial was infeasible).
    table : list of dict
        One row per trial: ``number``, ``state`` ("complete" or "pruned"), ``score``, the
        parameters, ``reason`` (why it was pruned).
    """
    from .._validate import positive_float
    from ..cueing.washout.classical import ClassicalConfig
    from ..reference import ReferenceConfig
    from .. import scenarios

    if not isinstance(config, ClassicalConfig):
        raise ConfigError("config", type(config).__name__, "a ClassicalConfig")
    if isinstance(scenario, str):
        scenario = scenarios.load(scenario)
    reference = ReferenceConfig(scale=positive_float("reference_scale", reference_scale))
    fitted, record = fit_config("classical", config, platform, scenario, dt=config.dt, reference=reference,
                                trials=trials, seed=seed, out=out)
    return fitted, record["table"]


def describe(record: dict[str, Any]) -> str:
    """A fit record in one line: what, on what, the budget, the best and the preset's score."""
    def num(x):
        return f"{x:.4f}" if isinstance(x, (int, float)) and math.isfinite(x) else "n/a"

    head = (f"fitted to the drive it is scored on ({record['drive']!r}, {record['drive_s']:.1f} s): "
            f"{record['trials']} trials ({record['complete']} feasible, seed {record['seed']}) over "
            f"{', '.join(record['parameters'])}")
    preset = (num(record["preset_score"]) if record.get("preset_score") is not None
              else f"infeasible ({record.get('preset_pruned')})")
    if not record["fitted"]:
        return f"{head}; {record.get('note', 'nothing fitted')}; preset score {preset}"
    return f"{head}; best score {num(record['best_score'])} (trial {record['best_trial']}) vs the preset's {preset}"

"""The ``motioncue tune`` subcommand: arguments, and the run that writes the study's outputs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["add_tune_arguments", "run_tune_command", "tune", "QUICK_DURATION"]

#: Seconds of each drive a ``--quick`` tune uses [s].
QUICK_DURATION = 10.0


def add_tune_arguments(p: argparse.ArgumentParser) -> None:
    """The ``tune`` subcommand's arguments."""
    from . import MCA_SPACES

    p.add_argument("--mca", required=True, choices=MCA_SPACES, help="MCA whose declared parameters are searched")
    p.add_argument("--train", required=True,
                   help="comma-separated training drives: built-in scenario names or CSV/Parquet recordings")
    p.add_argument("--test", default="", help="comma-separated held-out drives, scored with the best parameters")
    p.add_argument("--trials", type=int, default=20,
                   help="finished trials the study should hold; a rerun with the same --out resumes or "
                        "extends it (default 20)")
    p.add_argument("--out", default="out/tune", help="output directory: study journal, preset, report (default out/tune)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--sampler", choices=("tpe", "cmaes", "random"), default="tpe",
                   help="Optuna sampler (default tpe)")
    p.add_argument("--quick", action="store_true",
                   help=f"use the first {QUICK_DURATION:g} s of each drive (a smoke run)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of the local cluster, and trials asked at once (default 2)")
    p.add_argument("--in-process", action="store_true",
                   help="evaluate the trials in this process, without Dask (same trials for the same seed)")
    p.add_argument("--params", default=None, metavar="NAME,...",
                   help="search only these parameters of the MCA's space (default: all)")
    p.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="replace a parameter's range (repeatable)")
    p.add_argument("--false-cue-weight", type=float, default=1.0,
                   help="objective penalty per unit wrong-cue (false or spurious) time fraction (default 1.0)")
    p.add_argument("--channel-weights", default="1,1,1,1,1,1", metavar="W,W,W,W,W,W",
                   help="objective weights of surge,sway,heave,roll,pitch,yaw (default all 1)")
    p.add_argument("--platform", default="davsi", help="platform preset name or platform file (default davsi)")
    p.add_argument("--dt", type=float, default=0.01, help="controller sample time [s] (default 0.01)")
    p.add_argument("--scale", type=float, default=0.5,
                   help="scaling K of the non-gravity specific force and the angular velocity [-] (default 0.5)")
    p.add_argument("--prediction", choices=("constant", "known", "trend"), default="constant",
                   help="reference prediction over the MPC horizon: constant (today's sample held), "
                        "known (the drive's future, offline only) or trend (the slope of the last "
                        "0.05 s continued for about 0.5 s) (default constant)")
    p.add_argument("--no-start-from-base", action="store_true",
                   help="sample trial 0 too (default: trial 0 is the base config's own values, so the "
                        "tune never ends worse than it started)")
    p.add_argument("--duration", type=float, default=None,
                   help="use only the first S seconds of each drive [s] (overrides --quick)")


def _list(flag: str, text: str, required: bool) -> tuple[str, ...]:
    items = tuple(s.strip() for s in (text or "").split(",") if s.strip())
    if required and not items:
        raise ConfigError(flag, text, "at least one comma-separated name")
    return items


def _ranges(space, specs):
    for spec in specs:
        name, sep, rng = spec.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            low, high = float(lo), float(hi)
        except ValueError:
            low = high = float("nan")
        if not sep or not sep2 or not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError("--range", spec, "NAME=LOW:HIGH with two numbers, e.g. gain=0.2:1.0")
        space = space.with_range(name.strip(), low, high)
    return space


def tune(mca: str, train, *, test=(), trials: int = 20, out="out/tune", seed: int = 0,
         sampler: str = "tpe", duration: float | None = None, platform: str = "davsi",
         dt: float = 0.01, scale: float = 0.5, prediction: str = "constant", space=None,
         weights=None, mca_options: dict[str, Any] | None = None, scheduler: str | None = None,
         workers: int = 2, in_process: bool = False, progress: bool = True,
         start_from_base: bool = True):
    """Tune ``mca`` on the drives ``train``; write ``OUT/preset.toml``, ``OUT/report.html`` and
    ``OUT/tune.json`` next to the study journal. ``start_from_base``: trial 0 is the base
    config (see :func:`~motioncue.tune.runner.run_tune`).

    Returns
    -------
    result : TuneResult
    paths : dict of str to Path
        ``preset``, ``report``, ``json`` (no ``preset`` when every trial was pruned).
    """
    from .. import __version__
    from .._json import dumps
    from . import search_space
    from .objective import ObjectiveWeights, TuneProblem
    from ..cueing.preset_files import write_preset
    from .report import write_report
    from .runner import run_tune

    space = space or search_space(mca)
    problem = TuneProblem(mca=mca, space=space, drives=tuple(train), platform=platform, dt=dt,
                          scale=scale, prediction=prediction, duration=duration,
                          weights=weights or ObjectiveWeights(), mca_options=dict(mca_options or {}))
    result = run_tune(problem, trials, out, seed=seed, sampler=sampler, test=tuple(test),
                      scheduler=scheduler, workers=workers, in_process=in_process, progress=progress,
                      start_from_base=start_from_base)
    out = Path(out)
    paths: dict[str, Path] = {}
    if result.best is not None:
        test_score = (result.test.get("value") if result.test and result.test["state"] == "complete" else None)
        meta = {
            "train": list(problem.drives), "test": list(test), "trials": len(result.trials),
            "complete": sum(r["state"] == "complete" for r in result.trials), "seed": seed,
            "sampler": sampler, "best_trial": result.best["number"], "score": result.train_score,
            "test_score": test_score,
            "base_score": result.baseline.get("train", {}).get("value"),
            "base_test_score": result.baseline.get("test", {}).get("value") if test else None,
            "duration_s": duration, "dt": dt, "scale": scale, "platform": platform,
            "objective": {"channels": list(problem.weights.channels),
                          "false_cue": problem.weights.false_cue},
            "values": dict(result.best["params"]), "motioncue": __version__,
        }
        meta = {k: v for k, v in meta.items()
                if v is not None and not (isinstance(v, float) and not math.isfinite(v))}
        paths["preset"] = write_preset(out / "preset.toml", mca, result.overrides,
                                       builder=problem.options(), tune=meta)
    paths["report"] = write_report(result, out / "report.html", paths.get("preset"))
    paths["json"] = out / "tune.json"
    paths["json"].write_text(dumps({
        "mca": mca, "train": list(problem.drives), "test": list(test), "seed": seed, "sampler": sampler,
        "backend": result.backend, "computed": result.computed, "best": result.best,
        "train_score": result.train_score, "test": result.test, "baseline": result.baseline,
        "importances": result.importances, "trials": result.trials}, indent=1))
    return result, paths


def run_tune_command(args) -> int:
    """``motioncue tune``: validate everything, run, print the table and where the files are."""
    from . import search_space
    from .objective import ObjectiveWeights
    from .report import format_result
    from .runner import best_or_error

    space = search_space(args.mca)
    if args.params:
        space = space.subset(_list("--params", args.params, True))
    space = _ranges(space, args.range)
    space.validate()
    try:
        channels = tuple(float(x) for x in args.channel_weights.split(","))
    except ValueError:
        raise ConfigError("--channel-weights", args.channel_weights, "six comma-separated numbers") from None
    weights = ObjectiveWeights(channels=channels, false_cue=args.false_cue_weight)
    duration = args.duration if args.duration is not None else (QUICK_DURATION if args.quick else None)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError("--duration", duration, "a number of seconds > 0")
    result, paths = tune(args.mca, _list("--train", args.train, True), test=_list("--test", args.test, False),
                         trials=args.trials, out=args.out, seed=args.seed, sampler=args.sampler,
                         duration=duration, platform=args.platform, dt=args.dt, scale=args.scale,
                         prediction=args.prediction, space=space, weights=weights,
                         scheduler=args.scheduler, workers=args.workers, in_process=args.in_process,
                         start_from_base=not args.no_start_from_base)
    print(format_result(result))
    best_or_error(result)
    print(f"\npreset: {paths['preset'].resolve()}\nreport: {paths['report'].resolve()}\n"
          f"study: {(Path(args.out) / 'study.journal').resolve()} ({result.computed} trials computed now)")
    return 0

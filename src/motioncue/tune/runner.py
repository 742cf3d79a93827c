"""The Optuna study behind `motioncue tune`: seeded, stored under ``--out``, trials on Dask.

How the trials are made reproducible
------------------------------------
Trials are asked in batches of ``batch`` (the number of workers): every trial of a batch is
asked (sampled) before any is evaluated, the batch is evaluated (in this process, one after
the other, or on Dask workers at the same time), and the results are told in trial-number
order. Before each ask the sampler is re-created with a seed derived from ``(seed, trial
number)``, so a trial's parameters depend only on the seed, its number and the trials before
it, not on the sampler's history in this process. Hence the same seed and batch size give the
same trials in process and on Dask, on a rerun, and after an interruption.

Trial 0 of a new study is, by default (``start_from_base``), the base config's own values
(clipped into the space): it is queued (``study.enqueue_trial``) just before it is asked, so
it is asked, stored and resumed like any other trial, and every later trial's parameters
depend on it as on any earlier trial.

How a study resumes
-------------------
The study lives in an Optuna journal file (``OUT/study.journal``, JournalStorage with a
JournalFileBackend). ``trials`` is the total the study should hold: a rerun with the same
``--out`` first evaluates the trials an interruption left running (their parameters are in
the journal; they are told, not asked again), then asks new trials up to ``trials``. A larger
``trials`` extends a finished study. The study records its MCA, drives (an in-memory drive
by a hash of its data), space, seed, objective and whether trial 0 is the base config; a
rerun with different ones is refused.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ConfigError, MotioncueError
from .objective import OBJECTIVE_VERSION, TuneProblem, base_config, evaluate, prepare

__all__ = ["TuneResult", "run_tune", "open_study", "trial_seed", "SAMPLERS", "STUDY_NAME"]

SAMPLERS = ("tpe", "cmaes", "random")
STUDY_NAME = "motioncue-tune"
JOURNAL = "study.journal"


@dataclass
class TuneResult:
    """What :func:`run_tune` found."""

    problem: TuneProblem
    """The problem (with the null RMSEs of the training drives)."""
    trials: list[dict[str, Any]]
    """Every finished trial: ``number``, ``state``, ``value``, ``params``, ``drives``, ``reason``."""
    best: dict[str, Any] | None
    """The best complete trial (None if every trial was pruned)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Top-level config fields the best parameters change, with their new values."""
    train_score: float = float("nan")
    """Score of the best parameters on the training drives [-]."""
    test_drives: tuple[str, ...] = ()
    """The held-out drives."""
    test: dict[str, Any] = field(default_factory=dict)
    """Held-out evaluation of the best parameters (:func:`evaluate` output; empty without test drives)."""
    baseline: dict[str, dict[str, Any]] = field(default_factory=dict)
    """``{"train": ..., "test": ...}``: the base config's evaluations, for comparison."""
    importances: dict[str, float] = field(default_factory=dict)
    """Parameter importances (PED-ANOVA; empty when too few complete trials)."""
    backend: str = "in-process"
    """Where the trials ran."""
    computed: int = 0
    """Trials evaluated by this call."""
    seed: int = 0
    sampler: str = "tpe"
    out: Path | None = None


def trial_seed(seed: int, number: int) -> int:
    """The sampler seed of trial ``number`` of a study seeded with ``seed``."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(number)]).generate_state(1)[0])


def _sampler(kind: str, seed: int):
    import optuna

    if kind == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if kind == "cmaes":
        # CMA-ES needs two or more dimensions; its first trials and 1-D spaces fall back to
        # a seeded random sampler
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False,
                                            independent_sampler=optuna.samplers.RandomSampler(seed=seed))
    return optuna.samplers.RandomSampler(seed=seed)


def _signature(problem: TuneProblem, seed: int, sampler: str, batch: int,
               start_from_base: bool) -> dict[str, Any]:
    """What a stored study must match to be resumed."""
    sig = {
        "mca": problem.mca, "drives": list(problem.drives), "platform": problem.platform_key(),
        "dt": problem.dt, "scale": problem.scale, "prediction": problem.prediction,
        "duration": problem.duration, "seed": int(seed), "sampler": sampler, "batch": int(batch),
        "objective": OBJECTIVE_VERSION,
        "weights": {"channels": list(problem.weights.channels), "false_cue": problem.weights.false_cue},
        "mca_options": json.loads(json.dumps(problem.mca_options, default=repr)),
        "space": [[p.name, p.low, p.high, p.log, list(p.paths)] for p in problem.space.params],
        "start_from_base": bool(start_from_base),
    }
    # in-memory drives by the hash of their data, a given start config by its values
    digests = {d: problem.drive_digest(d) for d in problem.drives if d in problem.scenarios}
    if digests:
        sig["drive_data"] = digests
    if problem.base is not None:
        sig["base"] = json.loads(json.dumps(dataclasses.asdict(problem.base), default=repr))
    return sig


def open_study(out: Path, signature: dict[str, Any] | None = None):
    """The study stored in ``out`` (created if absent); with ``signature``, checked to match."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    study = optuna.create_study(storage=storage, study_name=STUDY_NAME, direction="minimize",
                                load_if_exists=True)
    if signature is not None:
        stored = study.user_attrs.get("signature")
        if stored is None:
            study.set_user_attr("signature", signature)
        elif stored != signature:
            diff = sorted(k for k in set(stored) | set(signature) if stored.get(k) != signature.get(k))
            raise ConfigError("--out", str(out), "a new directory or the same settings as the tune "
                              f"stored there (differs in: {', '.join(diff)})")
    return study


def _record(study, number: int, res: dict[str, Any]) -> None:
    """Tell the study the result of trial ``number``, with the per-drive scores as attributes."""
    import optuna
    from optuna.trial import TrialState

    frozen = study.get_trials(deepcopy=False)[number]
    trial = optuna.trial.Trial(study, frozen._trial_id)
    trial.set_user_attr("drives", res["drives"])
    trial.set_user_attr("reason", res["reason"])
    if res["state"] == "complete":
        study.tell(number, res["value"])
    else:
        study.tell(number, state=TrialState.PRUNED)


def _count(study) -> int:
    """Trials asked so far (a queued, not yet asked, trial 0 is not one)."""
    from optuna.trial import TrialState

    return sum(t.state != TrialState.WAITING for t in study.get_trials(deepcopy=False))


def _finished(study) -> list:
    from optuna.trial import TrialState

    return [t for t in study.get_trials(deepcopy=False)
            if t.state not in (TrialState.RUNNING, TrialState.WAITING)]


def _trial_rows(study) -> list[dict[str, Any]]:
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state in (TrialState.RUNNING, TrialState.WAITING):
            continue
        rows.append({"number": t.number, "state": t.state.name.lower(),
                     "value": float(t.value) if t.value is not None else float("nan"),
                     "params": dict(t.params), "drives": t.user_attrs.get("drives", {}),
                     "reason": t.user_attrs.get("reason", "")})
    return rows


class _InProcess:
    name = "in-process"

    def map(self, problem, jobs):
        return [evaluate(problem, values, number) for number, values in jobs]

    def run_many(self, items):
        return [evaluate(problem, values, number) for problem, number, values in items]

    def close(self):
        pass


class _Dask:
    def __init__(self, scheduler: str | None, workers: int):
        from distributed import Client, LocalCluster

        if scheduler:
            self.cluster, self.client = None, Client(scheduler)
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", silence_logs=40)
            self.client = Client(self.cluster)
        self.name = f"dask {self.client.scheduler.address}" + (
            "" if scheduler else f" (local cluster, {workers} workers)")
        self._problem = None

    def map(self, problem, jobs):
        if self._problem is not problem:  # ship the problem once per batch set, not per trial
            self._scattered = self.client.scatter(problem, broadcast=True)
            self._problem = problem
        futures = [self.client.submit(evaluate, self._scattered, values, number, pure=False)
                   for number, values in jobs]
        return self.client.gather(futures)

    def run_many(self, items):
        """Evaluate ``(problem, number, values)`` items at the same time."""
        futures = [self.client.submit(evaluate, problem, values, number, pure=False)
                   for problem, number, values in items]
        return self.client.gather(futures)

    def close(self):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_tune(problem: TuneProblem, trials: int, out, *, seed: int = 0, sampler: str = "tpe",
             test: tuple[str, ...] = (), scheduler: str | None = None, workers: int = 2,
             in_process: bool = False, batch: int | None = None, progress: bool = True,
             executor=None, on_told: Callable[[dict], None] | None = None,
             start_from_base: bool = True) -> TuneResult:
    """Tune ``problem`` until its study in ``out`` holds ``trials`` finished trials.

    Parameters
    ----------
    problem : TuneProblem
    trials : int
        Total finished trials the study should hold (a resumed or extended study counts the
        trials it already has).
    out : path
        Directory of the study journal.
    seed : int
        Seed of the sampler.
    sampler : {"tpe", "cmaes", "random"}
        Optuna's TPESampler (default), CmaEsSampler or RandomSampler.
    test : tuple of str
        Held-out drives, scored with the best parameters at the end.
    scheduler : str, optional
        Address of a Dask scheduler; default a LocalCluster of ``workers`` processes.
    workers : int
        Local workers, and the default batch size.
    in_process : bool
        Evaluate here, one trial after another (same trials as on Dask for the same batch).
    batch : int, optional
        Trials asked at once (default ``workers``); part of what a resumed study must match.
    progress : bool
        A tqdm bar with the best score so far.
    executor : object, optional
        Anything with ``map(problem, [(number, values)]) -> [result]`` and ``close()``
        (overrides ``in_process``/``scheduler``).
    on_told : callable, optional
        Called with each result after it is stored.
    start_from_base : bool
        Trial 0 of a new study evaluates the base config's own values
        (:meth:`~motioncue.cueing.search_space.SearchSpace.values_of`, clipped into the
        ranges) instead of a sampled point, so the best trial is never worse on the training
        drives than where the tune started (when the base config lies inside the space).
        Part of what a resumed study must match.
    """
    from optuna.trial import TrialState

    if sampler not in SAMPLERS:
        raise ConfigError("--sampler", sampler, "one of " + ", ".join(SAMPLERS))
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError("--trials", trials, "an integer >= 1")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", workers, "an integer >= 1")
    batch = workers if batch is None else batch
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ConfigError("batch", batch, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError("--seed", seed, "an integer")
    # before any work: the space against the MCA's config, then the drives (null runs)
    base = base_config(problem)
    problem.space.validate(base)
    start_values = problem.space.values_of(base) if start_from_base else None
    for source in test:
        if source not in problem.scenarios:
            from .. import scenarios

            scenarios.load(source)
    problem = prepare(problem)
    out = Path(out)
    study = open_study(out, _signature(problem, seed, sampler, batch, start_from_base))

    running = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.RUNNING]
    have = len(_finished(study))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max(trials, have), initial=have, desc=f"tune {problem.mca}", unit="trial")
    ex = executor or (_InProcess() if in_process else _Dask(scheduler, workers))
    computed = 0

    def tell(results):
        nonlocal computed
        for res in results:
            _record(study, res["number"], res)
            computed += 1
            if on_told is not None:
                on_told(res)
            if bar is not None:
                bar.update()
                done = [t for t in _finished(study) if t.state == TrialState.COMPLETE]
                if done:
                    bar.set_postfix(best=f"{min(t.value for t in done):.4f}")

    try:
        # trials an interruption left running: evaluate their stored parameters, then tell
        if running:
            tell(ex.map(problem, [(t.number, dict(t.params)) for t in running]))
        while _count(study) < trials:
            jobs = []
            n_total = _count(study)
            for number in range(n_total, min(trials, n_total + batch)):
                study.sampler = _sampler(sampler, trial_seed(seed, number))
                if number == 0 and start_values is not None and not study.get_trials(deepcopy=False):
                    # trial 0 is the starting config; ask() takes the queued trial, whose
                    # suggest_float calls return these values
                    study.enqueue_trial(start_values, skip_if_exists=False)
                trial = study.ask()
                if trial.number != number:  # another process writes to the same study
                    raise ConfigError("--out", str(out), "a study directory used by one tune at a time")
                jobs.append((number, problem.space.suggest(trial)))
            tell(ex.map(problem, jobs))
        if bar is not None:
            bar.close()
            bar = None
        rows = _trial_rows(study)
        complete = [r for r in rows if r["state"] == "complete"]
        best = min(complete, key=lambda r: (r["value"], r["number"])) if complete else None
        result = TuneResult(problem=problem, trials=rows, best=best, backend=ex.name, computed=computed,
                            seed=seed, sampler=sampler, out=out, test_drives=tuple(test))
        if best is not None:
            result.train_score = best["value"]
            result.overrides = problem.space.to_overrides(base_config(problem), best["params"])
            # the base config on the training drives (trial 0 when that is the base config
            # exactly), the best and the base config on each held-out drive (its null run
            # included), all at once
            first = rows[0] if rows and rows[0]["number"] == 0 else None
            reuse = (first is not None and start_values is not None and first["params"] == start_values
                     and problem.space.represents(base))
            items = [] if reuse else [(problem, -1, None)]
            for source in test:
                one = dataclasses.replace(problem, drives=(source,), null_rmse=())
                items += [(one, best["number"], best["params"]), (one, -1, None)]
            runs = _run_many(ex, items) if items else []
            if reuse:
                result.baseline["train"] = {**first, "number": -1}
            else:
                result.baseline["train"], runs = runs[0], runs[1:]
            if test:
                result.test = _merge(runs[0::2])
                result.baseline["test"] = _merge(runs[1::2])
    finally:
        if bar is not None:
            bar.close()
        if executor is None:
            ex.close()
    result.importances = importances(study)
    return result


def _run_many(ex, items):
    if hasattr(ex, "run_many"):
        return ex.run_many(items)
    return [ex.map(problem, [(number, values)])[0] for problem, number, values in items]


def _merge(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One evaluation of a set of drives from the evaluations of each (the score is the mean)."""
    drives: dict[str, float] = {}
    for r in runs:
        drives.update(r["drives"])
    pruned = [r for r in runs if r["state"] != "complete"]
    value = float(np.mean([r["value"] for r in runs])) if not pruned else float("nan")
    return {"number": runs[0]["number"], "state": "pruned" if pruned else "complete", "value": value,
            "drives": drives, "reason": "; ".join(r["reason"] for r in pruned)}


def importances(study) -> dict[str, float]:
    """PED-ANOVA parameter importances (optuna.importance; fANOVA would need scikit-learn),
    empty when fewer than 4 trials are complete or the space has one parameter."""
    import optuna
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if len(done) < 4:
        return {}
    try:
        imp = optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    except (ValueError, RuntimeError, ZeroDivisionError):
        return {}
    return {k: float(v) for k, v in imp.items() if math.isfinite(v)}


def best_or_error(result: TuneResult) -> dict[str, Any]:
    """The best trial, or a MotioncueError naming why every trial was pruned."""
    if result.best is not None:
        return result.best
    reasons = sorted({r["reason"] for r in result.trials if r["reason"]})
    raise MotioncueError(f"every trial of the tune was infeasible (pruned): {'; '.join(reasons[:3])}")

"""The comparison study: every MCA on the same drive, judged with the thesis' indicators.

:func:`compare` runs the chosen MCAs on one scenario (the MPCs also with the ``known``
prediction, to measure what prediction buys) and :func:`findings` checks which of the thesis'
headline results hold on this run, with the numbers that say so, judged only among the MCAs
that ran (a finding about an MCA that did not run is left out):

1. the nonlinear MPC has the lowest RMSE and the highest CC (section 6.2);
2. the classical washout has the lowest delay (ED);
3. the nonlinear MPC uses the most workspace (highest mean leg IQR, figure 15);
4. the ``known`` prediction reduces the MPCs' delays (E.1.3);
5. with the ``oracle`` run: the NMPC's surge and sway RMSE are within
   :data:`ORACLE_BAR` of the offline optimum's;
6. the same for the NMPC with the ``known`` prediction (when it ran): the oracle knows the
   whole drive, so this separates what the controller loses from what the constant preview
   does not know (on the slalom, measured: sway 6.1x the oracle's with the constant
   prediction, 1.8x with the known one);
7. with the ``oracle`` run: the oracle converged (IPOPT's status, in ``oracle_solver``), so
   that its RMSE is the offline optimum and the ratios to it are a bar;
8. every MCA cues better than standing still: on each translational channel whose reference
   crosses its threshold, the RMSE is below ``rmse_still``, the reference's own RMS (what a
   platform that does not move scores). The rotational channels are left out: tilt
   coordination adds sub-threshold rotation by design, which their whole-drive RMSE counts.

The ``oracle`` (:mod:`motioncue.cueing.oracle`, the NMPC's problem solved over the whole drive
with perfect knowledge) is the bar, not a competitor: it is left out of findings 1-3, and
when it ran every MCA's RMSE is also given as a ratio to the oracle's (``oracle_ratio``).

Fitting (``fit``): with ``"none"`` (the default) every MCA runs on its presets (or the
preset files given): a fair comparison of what ships. With ``"drive"`` every compared MCA
that has a declared search space (:data:`FITTED_MCAS`: classical, optimal, adaptive, lmpc,
nmpc) is tuned on the very drive it is then scored on, with the same trial budget
(``fit_trials``, seed ``fit_seed``) and the ``motioncue tune`` machinery
(:func:`motioncue.tune.fit.fit_to_drive`: trial 0 its preset, so a fit is never worse on the
drive than its preset when that is feasible), which is also fair, to the MCAs' best case. The
null, direct and oracle MCAs are not fitted. ``Comparison.config`` records what each MCA was
fitted to (``fitted``), and with ``"drive"`` the fits themselves (``fits``: budget, trials,
the best and the preset's score).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validate import choice
from .errors import ConfigError
from .metrics import CHANNELS, DEFAULT_MAX_DELAY
from .reference import ReferenceConfig, build_reference
from .limiter import LimiterConfig
from .simulation import SimulationResult, simulate
from .tables import COLUMNS, format_cell  # noqa: F401  (the report reads them from here too)
#: Channels on which tracking is judged (the tune objective's too): the translational ones
#: over the whole drive, the rotational ones on their above-threshold parts (sec. 6.2).
from .tune.objective import JUDGED  # noqa: E402

__all__ = ["Comparison", "compare", "findings", "oracle_ratios", "oracle_solver",
           "fit_descriptions", "format_comparison", "DEFAULT_MCAS", "MPC_NAMES", "FITS",
           "FITTED_MCAS", "ORACLE_BAR"]

DEFAULT_MCAS = ("classical", "lmpc", "nmpc")
MPC_NAMES = ("lmpc", "nmpc")
#: What ``compare(fit=...)`` accepts: ``"none"`` runs every MCA on its presets (the default),
#: ``"drive"`` tunes every MCA with a search space on the drive it is scored on.
FITS = ("none", "drive")
#: MCAs with a declared search space: tuned on the drive with ``fit="drive"``.
FITTED_MCAS = ("classical", "optimal", "adaptive", "lmpc", "nmpc")
#: Washout MCAs whose builders would fit themselves to a given scenario (``tune=True``):
#: compare always builds them with ``tune=False``.
_SELF_FITTING = ("classical", "optimal", "adaptive")
#: The NMPC is judged close to the offline optimum when its surge and sway RMSE are at most
#: this multiple of the oracle's [-].
ORACLE_BAR = 1.3
#: Relative margin above ``rmse_still`` before finding 8 calls an MCA worse than standing
#: still (the null MCA scores ``rmse_still`` itself, up to rounding).
STILL_TOLERANCE = 1e-9
#: An oracle RMSE below this is "the channel does not move": no ratio [channel unit].
_RATIO_FLOOR = 1e-6


@dataclass
class Comparison:
    """Results of :func:`compare`.

    Attributes
    ----------
    scenario : str
    results : dict of str to SimulationResult
        One per MCA with the reference's own prediction strategy.
    known : dict of str to SimulationResult
        The MPCs again with the ``known`` prediction (empty if not asked for).
    indicators : dict
        ``{"mcas": {name: indicators}, "known": {name: indicators}}``, plus
        ``"oracle_ratio": {name: {channel: RMSE / oracle RMSE}}`` when the oracle ran.
    findings : list of dict
        Output of :func:`findings`.
    config : dict
    """

    scenario: str
    results: dict[str, SimulationResult]
    known: dict[str, SimulationResult] = field(default_factory=dict)
    indicators: dict[str, Any] = field(default_factory=dict)
    findings: list[dict[str, Any]] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "config": self.config, "indicators": self.indicators,
                "findings": self.findings}


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def _best(values: dict[str, float], lowest: bool) -> str | None:
    ok = {k: v for k, v in values.items() if _finite(v)}
    if not ok:
        return None
    return (min if lowest else max)(ok, key=ok.get)


def findings(indicators: dict[str, dict], known: dict[str, dict] | None = None,
             oracle_solver: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Which of the thesis' findings hold, with evidence, among the MCAs that ran.

    Parameters
    ----------
    indicators : dict
        MCA name -> :meth:`SimulationResult.indicators` output.
    known : dict, optional
        MPC name -> indicators of the same MPC with the ``known`` prediction.
    oracle_solver : dict, optional
        The oracle's :func:`oracle_solver` (finding 7).

    Returns
    -------
    list of dict
        Each with ``finding`` (text), ``holds`` (True or False) and ``evidence`` (text with the
        numbers); a finding that needs an MCA that did not run is not in the list. The
        ``oracle`` is not a competitor in findings 1-3.
    """
    out: list[dict[str, Any]] = []
    names = [m for m in indicators if m != "oracle"]

    def channel_values(key: str, channel: str) -> dict[str, float]:
        return {m: indicators[m]["tracking"][channel][key] for m in names}

    # 1. NMPC lowest RMSE and highest CC, channel by channel
    if "nmpc" in names and len(names) > 1:
        wins, parts = 0, []
        for channel, suffix in JUDGED:
            rm = channel_values("rmse" + suffix, channel)
            cc = channel_values("cc" + suffix, channel)
            b_rm, b_cc = _best(rm, lowest=True), _best(cc, lowest=False)
            if b_rm == "nmpc" and b_cc == "nmpc":
                wins += 1
            label = channel + (" (above threshold)" if suffix else "")
            parts.append(f"{label}: lowest RMSE {b_rm} ({_fmt(rm.get(b_rm))}), highest CC {b_cc} "
                         f"({_fmt(cc.get(b_cc))}); nmpc {_fmt(rm['nmpc'])} / {_fmt(cc['nmpc'])}")
        out.append({"finding": "NMPC has the lowest RMSE and the highest CC",
                    "holds": wins == len(JUDGED), "score": f"{wins}/{len(JUDGED)} channels",
                    "evidence": "; ".join(parts)})

    # 2. CWF lowest delay
    if "classical" in names and len(names) > 1:
        wins, parts = 0, []
        for channel, _ in JUDGED:
            ed = {m: abs(v) if _finite(v) else v for m, v in channel_values("ed", channel).items()}
            best = _best(ed, lowest=True)
            wins += best == "classical"
            parts.append(f"{channel}: " + ", ".join(
                f"{m} {_fmt(v, 2)} s{_bound_mark(indicators[m], channel)}" for m, v in ed.items()))
        out.append({"finding": "the classical washout has the lowest delay (ED)",
                    "holds": wins >= len(JUDGED) / 2, "score": f"{wins}/{len(JUDGED)} channels",
                    "evidence": "; ".join(parts)})

    # 3. NMPC widest IQR
    if "nmpc" in names and len(names) > 1:
        iqr = {m: indicators[m]["workspace"]["iqr_mean"] for m in names}
        best = _best(iqr, lowest=False)
        out.append({"finding": "NMPC uses the most workspace (highest mean leg IQR)",
                    "holds": best == "nmpc",
                    "evidence": ", ".join(f"{m} {v * 1000:.1f} mm" for m, v in iqr.items())})

    # 4. known prediction reduces MPC delays
    known = known or {}
    parts, verdicts = [], []
    for m in (x for x in MPC_NAMES if x in known and x in names):
        for channel, _ in JUDGED[:2]:
            a = indicators[m]["tracking"][channel]["ed"]
            b = known[m]["tracking"][channel]["ed"]
            if _finite(a) and _finite(b):
                verdicts.append(abs(b) <= abs(a))
                parts.append(f"{m} {channel}: constant {_fmt(a, 2)} s -> known {_fmt(b, 2)} s")
    if verdicts:
        out.append({"finding": "the known prediction reduces the MPCs' delays",
                    "holds": all(verdicts), "evidence": "; ".join(parts)})

    # 5. NMPC close to the offline optimum; 6. the same with the oracle's information (the
    # known prediction): how much of the gap is the controller, how much the preview
    if "oracle" in indicators:
        for label, source in (("NMPC's", indicators), ("with the known prediction, NMPC's", known)):
            if "nmpc" not in source:
                continue
            ratios = oracle_ratios({"nmpc": source["nmpc"], "oracle": indicators["oracle"]})["nmpc"]
            judged = {ch: ratios[ch] for ch in ("surge", "sway") if ratios.get(ch) is not None}
            if not judged:
                continue
            text = ", ".join(
                f"{ch} {_fmt(source['nmpc']['tracking'][ch]['rmse'])} / "
                f"{_fmt(indicators['oracle']['tracking'][ch]['rmse'])} = {r:.2f}x"
                for ch, r in judged.items())
            out.append({"finding": f"{label} surge and sway RMSE are within {ORACLE_BAR:g}x of "
                                   "the oracle's",
                        "holds": all(r <= ORACLE_BAR for r in judged.values()),
                        "evidence": text})
    # 7. the bar is a bar only if the whole-drive NLP converged
    if "oracle" in indicators and oracle_solver is not None:
        ok = bool(oracle_solver["converged"])
        out.append({"finding": "the oracle converged (its RMSE is the offline optimum)",
                    "holds": ok, "evidence": _solver_text(oracle_solver)})
    # 8. a cue worth giving: below standing still on every channel that crosses its threshold
    if names:
        worse, judged = [], set()
        for channel in (ch for ch, suffix in JUDGED if not suffix):
            for m in names:
                track = indicators[m]["tracking"][channel]
                still = track.get("rmse_still")
                if still is None or not _finite(track.get("rmse_above")):
                    continue              # the channel never crosses its threshold: not judged
                judged.add(channel)
                if track["rmse"] > still * (1.0 + STILL_TOLERANCE):
                    worse.append((f"{m} {channel}", f"{_fmt(track['rmse'])} > {_fmt(still)}"))
        if judged:
            channels = ", ".join(ch for ch, _ in JUDGED if ch in judged)
            out.append({"finding": "every MCA cues better than standing still (RMSE below the "
                                   "reference's own RMS)",
                        "holds": not worse,
                        "score": (", ".join(w for w, _ in worse) + " worse") if worse
                        else f"{len(names)} MCAs on {channels}",
                        "evidence": ("worse than standing still: "
                                     + "; ".join(f"{w} {v}" for w, v in worse)) if worse
                        else f"all of {', '.join(names)} on {channels}"})
    return out


def oracle_solver(mca) -> dict[str, Any]:
    """``{"converged", "iterations", "status"}`` of an oracle MCA's whole-drive NLP (IPOPT)."""
    sol = mca.solution
    return {"converged": bool(sol.success), "iterations": int(sol.iterations),
            "status": str(sol.status)}


def _solver_text(solver: dict[str, Any]) -> str:
    text = f"IPOPT: {solver['status']} after {solver['iterations']} iterations"
    if not solver["converged"]:
        text += ("; its plan is not the offline optimum and the RMSE ratios to it are no bar "
                 "(a larger max_iter, e.g. --mca-opt oracle.max_iter=N, may converge)")
    return text


def _bound_mark(ind: dict, channel: str) -> str:
    return " (on the search bound)" if ind["tracking"][channel].get("ed_at_bound") else ""


def oracle_ratios(indicators: dict[str, dict]) -> dict[str, dict[str, float | None]]:
    """Each MCA's RMSE per channel divided by the oracle's (empty without an ``oracle`` run).

    A ratio is None where the oracle's RMSE is below 1e-6 (the channel does not move, or
    it is tracked exactly) or either RMSE is undefined.
    """
    if "oracle" not in indicators:
        return {}
    base = indicators["oracle"]["tracking"]
    out: dict[str, dict[str, float | None]] = {}
    for name, ind in indicators.items():
        if name == "oracle":
            continue
        row: dict[str, float | None] = {}
        for ch in CHANNELS:
            a, b = ind["tracking"][ch]["rmse"], base[ch]["rmse"]
            row[ch] = float(a / b) if _finite(a) and _finite(b) and b > _RATIO_FLOOR else None
        out[name] = row
    return out


def fit_descriptions(mcas, fit: str, scenario_name: str, options: dict[str, dict] | None = None,
                     fits: dict[str, dict] | None = None) -> dict[str, str]:
    """What each MCA was fitted to, in words (for the report and ``comparison.json``).

    ``fits`` are the records of :func:`motioncue.tune.fit.fit_to_drive` of the fitted MCAs.
    """
    from .tune.fit import describe

    options = options or {}
    fits = fits or {}
    out = {}
    for name in mcas:
        if name in fits:
            out[name] = describe(fits[name])
        elif name in _SELF_FITTING and fit == "none" and options.get(name, {}).get("tune") is True:
            out[name] = (f"fitted by its builder to the drive it is scored on ({scenario_name!r}, "
                         "tune=True)")
        elif name in FITTED_MCAS:
            skipped = fit == "drive" and options.get(name, {}).get("tune") is False
            out[name] = "presets, not fitted to the drive" + (" (tune=False)" if skipped else "")
        elif name == "oracle":
            out[name] = (f"solved for this drive ({scenario_name!r}) with perfect knowledge of "
                         "its future: the offline optimum of the NMPC's problem")
        else:
            out[name] = "nothing to fit"
    return out


def _fmt(value, digits: int = 4) -> str:
    return f"{value:.{digits}f}" if _finite(value) else "n/a"


def compare(scenario, mcas=DEFAULT_MCAS, platform=None, *, dt: float = 0.01,
            reference: ReferenceConfig | None = None, known: bool = True, progress: bool = False,
            options: dict[str, dict] | None = None, fit: str = "none", fit_trials: int | None = None,
            fit_seed: int = 0, limiter: LimiterConfig | None = None) -> Comparison:
    """Run each MCA in ``mcas`` on ``scenario``; the MPCs also with the ``known`` prediction.

    Parameters
    ----------
    scenario : Scenario
    mcas : sequence of str
        Names for :func:`motioncue.cueing.make`.
    platform : StewartPlatform, optional
        Default "davsi".
    dt : float
        Controller sample time [s].
    reference : ReferenceConfig, optional
    known : bool
        Also run the MPCs with the ``known`` prediction.
    progress : bool
        Progress bars.
    options : dict, optional
        MCA name -> keyword options for its builder.
    fit : {"none", "drive"}
        ``"none"``: every MCA on its presets; ``"drive"``: every MCA of :data:`FITTED_MCAS`
        tuned on ``scenario`` (see the module docs), except one whose options say
        ``tune=False``.
    fit_trials : int, optional
        Trial budget of each fit (default :data:`motioncue.tune.fit.FIT_TRIALS`).
    fit_seed : int
        Sampler seed of the fits.
    limiter : LimiterConfig, optional
        The final command limiter in every run (:func:`motioncue.simulate`); default none.
    """
    from dataclasses import replace

    from .cueing import make

    choice("fit", fit, FITS)
    if platform is None:
        from .platform import StewartPlatform

        platform = StewartPlatform.preset("davsi")
    reference = reference or ReferenceConfig()
    from .tune.fit import FIT_TRIALS, fit_to_drive

    trials = FIT_TRIALS if fit_trials is None else fit_trials
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError("--fit-trials", fit_trials, "an integer >= 1")
    options = {k: dict(v) for k, v in (options or {}).items()}
    asked = {k: dict(v) for k, v in options.items()}
    for name in _SELF_FITTING:
        # the builders do not fit themselves (unless asked to with tune=True): fit="drive"
        # fits with the tune machinery
        options.setdefault(name, {}).setdefault("tune", False)
    ref = build_reference(scenario, reference, dt=dt)
    results: dict[str, SimulationResult] = {}
    known_results: dict[str, SimulationResult] = {}
    solver = None
    fits: dict[str, dict] = {}
    for name in mcas:
        opts = options.get(name, {})
        if fit == "drive" and name in FITTED_MCAS and asked.get(name, {}).get("tune") is not False:
            mca, fits[name] = fit_to_drive(name, scenario, platform, dt, reference, trials=trials,
                                           seed=fit_seed, mca_options=opts, progress=progress)
        else:
            mca = make(name, platform=platform, dt=dt, scenario=scenario, reference=reference, **opts)
        results[name] = simulate(scenario, mca, platform, reference=ref, progress=progress, limiter=limiter)
        if name == "oracle":
            solver = oracle_solver(mca)
        if known and name in MPC_NAMES and reference.prediction != "known":
            kref = replace(reference, prediction="known")
            if name in fits:  # the MPC with the parameters fitted with the constant prediction
                kmca = type(mca)(mca.config, platform=platform)
            else:
                kmca = make(name, platform=platform, dt=dt, scenario=scenario, reference=kref, **opts)
            known_results[name] = simulate(scenario, kmca, platform, reference=build_reference(scenario, kref, dt=dt),
                                           progress=progress, limiter=limiter)
    ind = {name: r.indicators(max_delay=DEFAULT_MAX_DELAY) for name, r in results.items()}
    kind = {name: r.indicators(max_delay=DEFAULT_MAX_DELAY) for name, r in known_results.items()}
    indicators = {"mcas": ind, "known": kind}
    ratios = oracle_ratios(ind)
    if ratios:
        indicators["oracle_ratio"] = ratios
    if solver is not None:
        indicators["oracle_solver"] = solver
    name = getattr(scenario, "name", "scenario")
    return Comparison(
        scenario=name, results=results, known=known_results,
        indicators=indicators, findings=findings(ind, kind, solver),
        config={"mcas": list(mcas), "dt": dt, "reference": {"scale": reference.scale,
                                                             "prediction": reference.prediction,
                                                             "vestibular": reference.vestibular},
                "platform": platform.name, "duration_s": float(np.asarray(scenario.t)[-1]),
                "fit": fit, "fitted": fit_descriptions(mcas, fit, name, asked, fits),
                "fits": fits,
                "scenario_parameters": {k: v for k, v in getattr(scenario, "parameters", {}).items()
                                        if isinstance(v, (int, float, str, bool))}},
    )


def format_comparison(comparison: Comparison) -> str:
    """The comparison as an aligned text table: indicators, the RMSE as a ratio to the
    oracle's (when it ran), workspace use, and what each MCA was fitted to."""
    from .tables import align_rows, format_number, workspace_line

    ind = comparison.indicators["mcas"]
    ratios = comparison.indicators.get("oracle_ratio", {})
    cols = list(COLUMNS) + ([("ratio", "RMSE/oracle", "ratio")] if ratios else [])
    header = ["channel", "mca"] + [h for _, h, _ in cols]
    rows = []
    for channel in CHANNELS:
        for mca, values in ind.items():
            track = values["tracking"][channel]
            row = [channel, mca]
            for key, _, kind in cols:
                if key == "ratio":
                    r = ratios.get(mca, {}).get(channel)
                    row.append("-" if mca == "oracle" else ("n/a" if r is None else f"{r:.2f}"))
                else:
                    row.append(format_cell(track, key, kind, channel))
            rows.append(row)
    out = align_rows(header, rows)
    out.append("")
    out.append("units: RMSE in m/s^2 (surge, sway, heave) and deg/s (roll, pitch, yaw), as in the figures; "
               "'>thr' = samples where the reference is above the perception threshold; "
               "'>=' marks an ED on the bound of its search window")
    out += [workspace_line(mca, values) for mca, values in ind.items()]
    solver = comparison.indicators.get("oracle_solver")
    if solver is not None and not solver["converged"]:
        out.append(f"oracle: {_solver_text(solver)}")
    out.append("")
    out.append(f"fit: {comparison.config.get('fit', 'none')}")
    for mca, text in comparison.config.get("fitted", {}).items():
        out.append(f"  {mca}: {text}")
    return "\n".join(out)


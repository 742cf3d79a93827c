"""compare(): the fit modes, the oracle ratios, the window of ED, and the CLI flags."""

from __future__ import annotations

import json

import pytest

from motioncue import scenarios
from motioncue.cli import main
from motioncue.compare import compare, fit_descriptions, format_comparison, oracle_ratios
from motioncue.cueing import make, shipped
from motioncue.cueing.washout.classical import ClassicalConfig
from motioncue.platform import StewartPlatform
from motioncue.errors import ConfigError
from motioncue.metrics import DEFAULT_MAX_DELAY
from motioncue.simulation import _jsonable


@pytest.fixture(scope="module")
def short():
    return scenarios.get("step").slice(0.0, 6.0)


def test_fit_none_runs_the_classical_washout_on_its_preset(short):
    comp = compare(short, mcas=("null", "classical"), known=False, fit="none")
    # the builder's preset (the shipped tune over the "davsi" preset), not a fit to the drive
    preset = make("classical", platform=StewartPlatform.preset("davsi"), dt=0.01, tune=False).config
    assert comp.results["classical"].metadata["mca"]["config"] == _jsonable(preset)
    assert shipped.params("classical") and comp.results["classical"].metadata["mca"]["config"] != \
        _jsonable(ClassicalConfig.preset("davsi", dt=0.01))
    assert comp.config["fit"] == "none"
    assert comp.config["fitted"]["classical"] == "presets, not fitted to the drive"
    assert comp.config["fitted"]["null"] == "nothing to fit"
    # the JSON says it too
    assert comp.to_json()["config"]["fitted"]["classical"].startswith("presets")


def test_fit_descriptions_without_and_with_fit_records():
    text = fit_descriptions(("classical", "optimal", "lmpc", "nmpc", "oracle", "null"), "none", "lap")
    for name in ("classical", "optimal", "lmpc", "nmpc"):
        assert text[name] == "presets, not fitted to the drive"
    assert "perfect knowledge" in text["oracle"] and text["null"] == "nothing to fit"
    record = {"drive": "lap", "drive_s": 129.0, "trials": 8, "budget": 8, "complete": 7, "seed": 0,
              "parameters": ["gain"], "fitted": True, "preset_score": 1.2, "best_score": 0.8,
              "best_trial": 3}
    fitted = fit_descriptions(("classical",), "drive", "lap", fits={"classical": record})["classical"]
    assert "fitted to the drive it is scored on ('lap'" in fitted
    assert "8 trials" in fitted and "best score 0.8000 (trial 3) vs the preset's 1.2000" in fitted
    # an explicit tune=False option keeps an MCA out of fit="drive"
    off = fit_descriptions(("classical",), "drive", "lap", {"classical": {"tune": False}})
    assert off["classical"] == "presets, not fitted to the drive (tune=False)"


def test_compare_is_on_presets_by_default(short):
    import inspect

    assert inspect.signature(compare).parameters["fit"].default == "none"
    comp = compare(short, mcas=("optimal",), known=False)
    assert comp.config["fit"] == "none" and comp.config["fits"] == {}
    from motioncue.cueing.washout.optimal import OptimalConfig

    assert comp.results["optimal"].metadata["mca"]["config"] == _jsonable(OptimalConfig.preset("davsi", dt=0.01))


@pytest.fixture(scope="module")
def fitted_comparison():
    """A 5 s synthetic drive (the first 5 s of the built-in random drive, seed 4), classical and optimal fitted
    with 3 trials each."""
    drive = scenarios.get("random", seed=4, duration=10.0).slice(0.0, 5.0)
    return drive, compare(drive, mcas=("null", "classical", "optimal"), known=False, fit="drive",
                          fit_trials=3, fit_seed=1)


def test_fit_drive_tunes_each_mca_and_none_ends_worse_than_its_preset(fitted_comparison):
    from motioncue.tune import search_space
    from motioncue.tune.objective import ObjectiveWeights, _channel_errors, drive_score

    drive, comp = fitted_comparison
    fits = comp.config["fits"]
    assert set(fits) == {"classical", "optimal"}            # the null is not fitted
    null_rmse, _ = _channel_errors(comp.results["null"])
    for name, record in fits.items():
        assert record["budget"] == 3 and record["trials"] == 3 and record["seed"] == 1
        assert record["drive"] == drive.name and record["fitted"]
        assert record["parameters"] == list(search_space(name).names)
        # trial 0 is the preset: the best is no worse
        assert record["table"][0]["score"] == record["preset_score"]
        assert record["best_score"] <= record["preset_score"]
        # the comparison's own run of the fitted MCA scores what the fit found (same run,
        # scored independently here from the comparison's result and its null run)
        res = comp.results[name]
        rmse, false = _channel_errors(res)
        score = drive_score(rmse, false, null_rmse, float(res.t[-1] - res.t[0]) + res.dt, ObjectiveWeights())
        assert score == pytest.approx(record["best_score"], rel=1e-9)
        assert "best score" in comp.config["fitted"][name] and "3 trials" in comp.config["fitted"][name]
    assert comp.config["fitted"]["null"] == "nothing to fit"
    assert "fit: drive" in format_comparison(comp)


def test_the_report_and_json_of_a_drive_fit_say_what_was_fitted(fitted_comparison, tmp_path):
    import html

    from motioncue.report import write_comparison

    _drive, comp = fitted_comparison
    paths = write_comparison(comp, tmp_path)
    page = paths["report"].read_text()
    data = json.loads(paths["json"].read_text())
    assert data["config"]["fit"] == "drive"
    for name in ("classical", "optimal"):
        fit = data["config"]["fits"][name]
        assert fit["budget"] == 3 and fit["best_score"] <= fit["preset_score"]
        assert html.escape(data["config"]["fitted"][name]) in page
    assert 'data-fit="drive"' in page and "3 trials each, trial 0 its preset" in page


def test_an_unknown_fit_is_a_config_error(short):
    with pytest.raises(ConfigError, match="fit"):
        compare(short, mcas=("null",), fit="everything")


def test_ed_is_searched_within_the_wide_window(short):
    comp = compare(short, mcas=("null", "direct"), known=False)
    track = comp.indicators["mcas"]["direct"]["tracking"]["surge"]
    assert track["ed_bound"] == pytest.approx(DEFAULT_MAX_DELAY, abs=1e-12)
    assert "spurious" in track and "ed_at_bound" in track


def _ind(rmse):
    return {"tracking": {ch: {"rmse": v} for ch, v in rmse.items()}}


def test_oracle_ratios_by_hand():
    channels = ("surge", "sway", "heave", "roll", "pitch", "yaw")
    ind = {"oracle": _ind(dict(zip(channels, (0.2, 0.0, 0.1, 0.05, 0.01, float("nan"))))),
           "nmpc": _ind(dict(zip(channels, (0.3, 0.1, 0.1, 0.1, 0.04, 0.02))))}
    r = oracle_ratios(ind)
    assert set(r) == {"nmpc"}
    assert r["nmpc"]["surge"] == pytest.approx(1.5, rel=1e-12)
    assert r["nmpc"]["heave"] == pytest.approx(1.0, rel=1e-12)
    assert r["nmpc"]["roll"] == pytest.approx(2.0, rel=1e-12)
    assert r["nmpc"]["pitch"] == pytest.approx(4.0, rel=1e-12)
    assert r["nmpc"]["sway"] is None      # the oracle's 0: the channel does not move
    assert r["nmpc"]["yaw"] is None       # undefined
    assert oracle_ratios({"nmpc": ind["nmpc"]}) == {}


@pytest.fixture(scope="module")
def with_oracle(short):
    return compare(short, mcas=("null", "oracle"), known=False, fit="none")


def test_compare_with_the_oracle_reports_ratios(with_oracle):
    comp = with_oracle
    ind = comp.indicators["mcas"]
    ratio = comp.indicators["oracle_ratio"]["null"]["surge"]
    assert ratio == pytest.approx(ind["null"]["tracking"]["surge"]["rmse"]
                                  / ind["oracle"]["tracking"]["surge"]["rmse"], rel=1e-12)
    assert ratio > 1.0                     # staying neutral is worse than the optimum
    assert "oracle" not in comp.indicators["oracle_ratio"]
    text = format_comparison(comp)
    assert "RMSE/oracle" in text and f"{ratio:.2f}" in text
    assert "oracle: solved for this drive" in text


def _oracle_finding(comp):
    return [f for f in comp.findings if f["finding"].startswith("the oracle converged")]


def test_the_findings_say_whether_the_oracle_converged(with_oracle, short):
    """The ratios are a bar only if IPOPT converged: the findings say so, and the JSON records
    the solver's status, both when it converged and when it stopped at its iteration limit."""
    (ok,) = _oracle_finding(with_oracle)
    assert ok["holds"] is True and "Solve_Succeeded" in ok["evidence"]
    solver = with_oracle.indicators["oracle_solver"]
    assert solver["converged"] is True and solver["status"] == "Solve_Succeeded"
    assert solver["iterations"] >= 1
    capped = compare(short, mcas=("null", "oracle"), known=False, fit="none",
                     options={"oracle": {"max_iter": 2}})
    (bad,) = _oracle_finding(capped)
    assert bad["holds"] is False
    assert "Maximum_Iterations_Exceeded" in bad["evidence"] and "2 iterations" in bad["evidence"]
    assert capped.indicators["oracle_solver"] == {"converged": False, "iterations": 2,
                                                  "status": "Maximum_Iterations_Exceeded"}
    assert "not the offline optimum" in format_comparison(capped)


def test_cli_compare_on_a_random_drive_with_fit_none(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "--scenario", "random", "--scenario-opt", "seed=3",
                 "--scenario-opt", "duration=12", "--mca", "null,direct", "--fit", "none",
                 "--no-known", "--out", str(out)])
    assert code == 0
    data = json.loads((out / "comparison.json").read_text())
    assert data["scenario"] == "random"
    assert data["config"]["fit"] == "none"
    assert data["config"]["scenario_parameters"]["seed"] == 3
    assert data["config"]["duration_s"] == pytest.approx(12.0, abs=1e-9)
    assert "spurious [s]" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["--scenario-opt", "seed"],                     # no value
    ["--scenario-opt", "warp=3"],                   # not a parameter of random
    ["--scenario-opt", "seed=-2"],                  # not allowed
    ["--fit", "everything"],
    ["--fit-trials", "0", "--fit", "drive"],        # a budget below 1
])
def test_cli_compare_rejects_bad_flags(argv, tmp_path):
    base = ["compare", "--scenario", "random", "--mca", "null", "--no-known", "--out", str(tmp_path)]
    with pytest.raises(SystemExit) if argv[0] == "--fit" else _nothing():
        assert main(base + argv) == 2


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_the_report_carries_the_oracle_ratios(with_oracle, tmp_path):
    import re

    from motioncue.report import write_comparison

    paths = write_comparison(with_oracle, tmp_path)
    page = paths["report"].read_text()
    data = json.loads(paths["json"].read_text())
    cells = dict(re.findall(r'data-mca="null" data-ratio="(\w+)" data-value="([^"]+)"', page))
    assert set(cells) == {"surge", "sway", "heave", "roll", "pitch", "yaw"}
    for channel, shown in cells.items():
        value = data["indicators"]["oracle_ratio"]["null"][channel]
        if value is None:
            assert shown == "nan"
        else:
            assert float(shown) == value   # exact: the page carries the JSON's float
    assert "RMSE / oracle" in page and 'data-fit="none"' in page


def _track(rmse, still, above=True):
    """A channel's indicators with only what the standing-still finding reads."""
    return {"rmse": rmse, "rmse_still": still, "rmse_above": rmse if above else float("nan"),
            "cc": 0.5, "cc_above": 0.5, "ed": 0.1}


def _still_finding(comp_findings):
    return [f for f in comp_findings if f["finding"].startswith("every MCA cues better than")]


def test_the_findings_name_an_mca_that_cues_worse_than_standing_still():
    """slalom2x, the default NMPC: surge RMSE 0.237 where standing still gives 0.173. The
    finding names the MCA, the channel and both numbers; a channel that never crosses its
    threshold (rmse_above undefined) is not judged, nor is the oracle."""
    from motioncue.compare import findings
    from motioncue.metrics import CHANNELS

    def ind(**worse):
        track = {ch: _track(0.1, 0.2) for ch in CHANNELS}
        track.update(worse)
        return {"tracking": track, "workspace": {"iqr_mean": 0.05}}

    fs = findings({"lmpc": ind(), "nmpc": ind(surge=_track(0.237, 0.173)),
                   "oracle": ind(sway=_track(0.5, 0.2)),
                   "classical": ind(heave=_track(0.3, 0.2, above=False))})
    (f,) = _still_finding(fs)
    assert f["holds"] is False
    assert "nmpc surge 0.2370 > 0.1730" in f["evidence"]
    assert f["score"] == "nmpc surge worse"             # what the CLI prints beside the line
    assert "oracle" not in f["evidence"] and "heave" not in f["evidence"]
    (ok,) = _still_finding(findings({"lmpc": ind(), "nmpc": ind()}))
    assert ok["holds"] is True


def test_comparison_json_carries_rmse_still(short):
    comp = compare(short, mcas=("null", "classical"), known=False, fit="none")
    track = comp.to_json()["indicators"]["mcas"]["classical"]["tracking"]["surge"]
    null = comp.to_json()["indicators"]["mcas"]["null"]["tracking"]["surge"]
    # the null MCA is standing still: its RMSE is the bar itself
    assert null["rmse"] == pytest.approx(null["rmse_still"], rel=1e-9)
    assert track["rmse_still"] == pytest.approx(null["rmse_still"], rel=1e-9)
    assert track["rmse"] < track["rmse_still"]

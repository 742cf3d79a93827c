"""The command line: run on every built-in scenario, clear errors for a user's mistakes."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from motioncue import scenarios
from motioncue.cli import main
from motioncue.scenarios import write_recording


@pytest.mark.parametrize("name", scenarios.names())
def test_null_and_direct_run_on_every_builtin_scenario(name, tmp_path, capsys):
    # the lap (129 s) and the random drive (60 s) are generated whole and run for their first
    # 40 s: the lap's direct run reaches the end stops after 25 s
    limit = ["--duration", "40"] if scenarios.get(name).t[-1] > 40.0 else []
    for mca in ("null", "direct"):
        out = tmp_path / mca
        status = main(["run", "--scenario", name, "--mca", mca, "--out", str(out), "--no-plots", *limit])
        assert status == 0
        ind = json.loads((out / "indicators.json").read_text())
        assert set(ind["tracking"]) == {"surge", "sway", "heave", "roll", "pitch", "yaw"}
        if mca == "null":
            # the platform never moves: CC is undefined and reported as such (null in JSON, n/a in text)
            assert ind["tracking"]["surge"]["cc"] is None
            assert ind["workspace"]["iqr_mean"] == 0.0
        elif name == "lap":
            # 1:1 with no washout drifts into the end stops, and the emulator says so
            assert ind["events"].get("setpoint_clamped", 0) > 0
    text = capsys.readouterr().out
    assert "n/a" in text and "RMSE" in text


def test_run_writes_plots(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--scenario", "step", "--mca", "direct", "--out", str(out), "--duration", "3"]) == 0
    for fig in ("perceived", "legs", "workspace", "compute_time"):
        assert (out / f"{fig}.png").stat().st_size > 10_000


def _recording(tmp_path, mutate):
    s = scenarios.get("step").slice(0.0, 2.0)
    path = tmp_path / "drive.csv"
    write_recording(s, path)
    frame = pd.read_csv(path)
    mutate(frame)
    frame.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("mutate, words", [
    (lambda f: f.pop("f_y_mps2"), ["f_y_mps2"]),
    (lambda f: f.__setitem__("omega_z_radps", f["omega_z_radps"].where(f.index != 17, np.nan)), ["omega_z_radps", "17"]),
    (lambda f: f.__setitem__("time_s", f["time_s"].where(f.index != 30, 0.05)), ["time_s", "30"]),
])
def test_a_bad_recording_is_refused_naming_the_column(tmp_path, capsys, mutate, words):
    path = _recording(tmp_path, mutate)
    status = main(["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"), "--no-plots"])
    assert status == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


def test_unknown_names_are_errors_not_tracebacks(capsys):
    assert main(["run", "--scenario", "monaco", "--mca", "null", "--no-plots"]) == 2
    assert "monaco" in capsys.readouterr().err
    assert main(["compare", "--scenario", "step", "--mca", "classical,warp"]) == 2
    assert "warp" in capsys.readouterr().err


def test_help_and_fast_import():
    res = subprocess.run([sys.executable, "-m", "motioncue.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "compare" in res.stdout and "serve" in res.stdout
    code = "import sys, motioncue; assert 'acados' not in sys.modules and 'casadi' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0



# --- a new user's mistakes: one line naming the flag, exit 2, before any work (issue 17) -------------

def _no_simulation(monkeypatch):
    """Fail the test if the closed loop starts: the mistake must be reported before any work."""
    import motioncue.simulation

    def boom(*args, **kwargs):
        raise AssertionError("simulate() ran although the input was wrong")

    monkeypatch.setattr(motioncue.simulation, "simulate", boom)


def _refused(capsys, argv, *words):
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


RUN = ["run", "--scenario", "step", "--mca", "classical", "--no-plots"]


@pytest.mark.parametrize("value", ["-5", "0", "nan"])
def test_a_bad_duration_names_the_flag(value, tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    _refused(capsys, RUN + ["--out", str(tmp_path), "--duration", value], "--duration", value)


def test_an_unwritable_out_is_refused_before_simulating(capsys, monkeypatch):
    _no_simulation(monkeypatch)
    _refused(capsys, RUN + ["--out", "/proc/motioncue-x"], "--out", "/proc/motioncue-x")


def test_dt_zero_names_the_flag(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    err = _refused(capsys, RUN + ["--out", str(tmp_path), "--dt", "0"], "--dt")
    assert "ClassicalConfig" not in err


def test_scale_zero_and_negative_give_one_message(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    e0 = _refused(capsys, RUN + ["--out", str(tmp_path), "--scale", "0"], "--scale")
    e1 = _refused(capsys, RUN + ["--out", str(tmp_path), "--scale", "-1"], "--scale")
    assert e0.replace("0.0", "X") == e1.replace("-1.0", "X")


def test_an_unknown_platform_says_a_file_works_too(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    err = _refused(capsys, RUN + ["--out", str(tmp_path), "--platform", "nosuch"], "--platform", "nosuch")
    assert "file" in err and "davsi" in err


def test_a_z_up_recording_is_refused(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    # a recording whose z axis points up: +9.81 m/s^2 at rest
    path = _recording(tmp_path, lambda f: f.__setitem__("f_z_mps2", -f["f_z_mps2"]))
    err = _refused(capsys, ["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                            "--no-plots"], "f_z_mps2", "z")
    assert "down" in err and "-9.81" in err


def test_recording_errors_show_plain_numbers(tmp_path, capsys):
    path = _recording(tmp_path, lambda f: f.__setitem__("time_s", f["time_s"].where(f.index != 30, 0.05)))
    err = _refused(capsys, ["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                            "--no-plots"], "time_s")
    assert "np.float64" not in err


def test_a_semicolon_csv_is_named(tmp_path, capsys):
    s = scenarios.get("step").slice(0.0, 2.0)
    path = tmp_path / "drive.csv"
    write_recording(s, path)
    frame = pd.read_csv(path)
    frame.to_csv(path, index=False, sep=";")
    _refused(capsys, ["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                      "--no-plots"], "semicolon")


def test_the_jitter_message_speaks_to_cli_users(tmp_path, capsys):
    def jitter(f):
        f["time_s"] = f["time_s"] + np.where(f.index == 40, 0.003, 0.0)
    path = _recording(tmp_path, jitter)
    _refused(capsys, ["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                      "--no-plots"], "time_s", "--resample")


def test_a_recording_at_another_step_is_not_resampled_silently(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    path = _recording(tmp_path, lambda f: None)  # sampled at 0.01 s
    _refused(capsys, ["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                      "--no-plots", "--dt", "0.05"], "--dt", "--resample")


def test_resample_says_so(tmp_path, capsys):
    path = _recording(tmp_path, lambda f: None)
    status = main(["run", "--scenario", str(path), "--mca", "null", "--out", str(tmp_path / "o"),
                   "--no-plots", "--dt", "0.05", "--resample"])
    assert status == 0
    assert "resampl" in capsys.readouterr().err


def test_version(capsys):
    from motioncue import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_scenarios_prints_no_raw_markup(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert ":func:" not in out and "``" not in out and "slalom2x" in out


def test_platform_table_separates_units(capsys):
    assert main(["platform"]) == 0
    out = capsys.readouterr().out
    assert "leg_max m" not in out and "leg_min m" not in out and "leg_max deg" not in out
    assert "[m]" in out and "[deg]" in out


def test_tables_report_rotations_in_deg_per_s():
    """The indicator table scales rotational RMSE to deg/s, as the figures plot it."""
    from motioncue.tables import format_table

    zero = {"rmse": 0.0, "cc": None, "ed": None, "rmse_above": 0.0, "cc_above": None, "false": 0.0,
            "missing": 0.0}
    track = {c: dict(zero) for c in ("surge", "sway", "heave", "roll", "pitch", "yaw")}
    track["roll"]["rmse"] = 0.1  # rad/s
    ind = {"tracking": track, "workspace": {"iqr_mean": 0.0, "margin_to_min": 0.1, "margin_to_max": 0.1},
           "compute_time": {"p99_s": 0.0, "sample_time_s": 0.01}}
    text = format_table({"m": ind})
    roll = [line for line in text.splitlines() if line.startswith("roll")][0]
    assert f"{np.rad2deg(0.1):.4f}" in roll  # 5.7296 deg/s
    assert "deg/s" in text and "rad/s" not in text


def test_mca_and_scenario_options(tmp_path, capsys):
    out = tmp_path / "o"
    status = main(["run", "--scenario", "step", "--mca", "lmpc", "--out", str(out), "--no-plots",
                   "--duration", "0.2", "--mca-opt", "horizon=10", "--scenario-opt", "amplitude=1.5"])
    assert status == 0, capsys.readouterr().err
    res = pd.read_parquet(out / "result.parquet")
    assert len(res) > 0


@pytest.mark.parametrize("flag, value, words", [
    ("--mca-opt", "bogus=3", ["--mca-opt", "bogus", "horizon"]),
    ("--mca-opt", "horizon", ["--mca-opt", "KEY=VALUE"]),
    ("--scenario-opt", "bogus=3", ["--scenario-opt", "bogus", "amplitude"]),
])
def test_bad_options_are_refused(flag, value, words, tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    _refused(capsys, ["run", "--scenario", "step", "--mca", "lmpc", "--out", str(tmp_path), "--no-plots",
                      flag, value], *words)


def test_compare_refuses_bad_options_before_running(tmp_path, capsys, monkeypatch):
    _no_simulation(monkeypatch)
    import motioncue.compare

    monkeypatch.setattr(motioncue.compare, "simulate", lambda *a, **k: (_ for _ in ()).throw(AssertionError))
    _refused(capsys, ["compare", "--scenario", "step", "--mca", "classical,lmpc", "--out", str(tmp_path),
                      "--mca-opt", "lmpc.bogus=1"], "--mca-opt", "bogus")
    _refused(capsys, ["compare", "--scenario", "step", "--mca", "classical", "--out", str(tmp_path),
                      "--duration", "-1"], "--duration")


def test_option_values_are_typed():
    from motioncue.cli import parse_options

    assert parse_options("--x", ["a=1", "b=2.5", "c=true", "d=False", "e=none", "f=text", "g=1e-3"]) == {
        "a": 1, "b": 2.5, "c": True, "d": False, "e": None, "f": "text", "g": 1e-3}


def test_make_refuses_unknown_keywords():
    from motioncue import cueing
    from motioncue.errors import ConfigError

    with pytest.raises(ConfigError, match="bogus") as exc:
        cueing.make("null", bogus=3)
    assert "null" in str(exc.value)
    with pytest.raises(ConfigError, match="horizon"):
        cueing.make("lmpc", bogus=3)


def test_demo_is_part_of_the_cli():
    """No module motioncue.demo any more: the demo is a subcommand and imports nothing upward."""
    import importlib.util

    assert importlib.util.find_spec("motioncue.demo") is None
    assert "demo" in subprocess.run([sys.executable, "-m", "motioncue.cli", "--help"], capture_output=True,
                                    text=True).stdout


def test_a_step_the_builtins_cannot_take_names_dt(tmp_path, capsys, monkeypatch):
    """``run --dt 0.5``: refused naming --dt (before, the scenario was resampled silently)."""
    _no_simulation(monkeypatch)
    _refused(capsys, RUN + ["--out", str(tmp_path), "--dt", "0.5"], "--dt", "0.5")


def test_an_unprefixed_mca_opt_goes_to_the_mcas_that_take_it():
    import argparse

    from motioncue.cli import _mca_options

    args = argparse.Namespace(mca_opt=["horizon=20", "classical.gain=0.4"])
    assert _mca_options(args, ["classical", "lmpc"]) == {"classical": {"gain": 0.4}, "lmpc": {"horizon": 20}}

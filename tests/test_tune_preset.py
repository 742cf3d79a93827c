"""Preset files written by `motioncue tune`: make(name, preset=FILE), run/compare --preset."""

from __future__ import annotations

import pytest

from motioncue.cueing import make
from motioncue.errors import ConfigError
from motioncue.tune import search_space
from motioncue.cueing.preset_files import read_preset, write_preset


def _classical_preset(path, **extra_params):
    from motioncue.cueing.washout.classical import ClassicalConfig

    space = search_space("classical")
    values = {"gain": 0.8, "hp_frequency.xy": 1.25, "max_tilt": 0.1}
    overrides = space.to_overrides(ClassicalConfig.preset("davsi"), values)
    return write_preset(path, "classical", {**overrides, **extra_params}, builder=space.builder_options,
                        tune={"train": ["slalom", "braking"], "trials": 12, "seed": 3, "score": 0.5,
                              "values": values})


def test_make_applies_a_preset_file_and_skips_the_per_drive_fit(tmp_path):
    from motioncue import scenarios

    path = _classical_preset(tmp_path / "c.toml")
    # with a scenario the classical builder would normally re-fit gain and frequencies to it
    mca = make("classical", preset=str(path), scenario=scenarios.get("lane_change"))
    cfg = mca.config
    assert cfg.gain == pytest.approx(0.8, rel=1e-12)
    assert cfg.hp_frequency == pytest.approx((1.25, 1.25, 3.0), rel=1e-12)  # heave: the davsi 3.0
    assert cfg.max_tilt == pytest.approx((0.1, 0.1), rel=1e-12)
    # a field the file does not set is the builder's default: the shipped preset's over davsi
    assert cfg.rot_frequency == make("classical", tune=False).config.rot_frequency
    meta = read_preset(path)["tune"]
    assert meta["train"] == ["slalom", "braking"] and meta["trials"] == 12 and meta["seed"] == 3


def test_a_named_preset_still_means_the_builders_parameter_set():
    assert make("classical", preset="reid_nahon").config.rot_frequency == pytest.approx((2.5, 2.5, 2.5))


def test_unknown_parameter_and_wrong_mca_refused_with_one_line(tmp_path):
    path = _classical_preset(tmp_path / "bad.toml", gian=1.0)
    with pytest.raises(ConfigError, match="params.gian.*a field of ClassicalConfig") as exc:
        make("classical", preset=str(path))
    assert "\n" not in str(exc.value)
    good = _classical_preset(tmp_path / "good.toml")
    with pytest.raises(ConfigError, match="'optimal'"):
        make("optimal", preset=str(good))
    with pytest.raises(ConfigError, match="an existing preset TOML file"):
        make("classical", preset=str(tmp_path / "missing.toml"))


def test_nested_config_fields_round_trip(tmp_path):
    from motioncue.cueing.washout.optimal import OptimalConfig

    space = search_space("optimal")
    base = OptimalConfig.preset("davsi")
    overrides = space.to_overrides(base, {"tilt.r_position": 2.5, "gain": 0.4})
    path = write_preset(tmp_path / "o.toml", "optimal", overrides, builder=space.builder_options)
    cfg = make("optimal", preset=str(path)).config
    assert cfg.gain == pytest.approx(0.4, rel=1e-12)
    assert cfg.pitch_surge.r_position == pytest.approx(2.5, rel=1e-12)
    assert cfg.roll_sway.r_position == pytest.approx(2.5, rel=1e-12)
    assert cfg.heave == base.heave


def test_cli_run_and_compare_take_preset(tmp_path, capsys):
    from motioncue.cli import _preset_options, main

    path = str(_classical_preset(tmp_path / "c.toml"))
    assert _preset_options([path], ("classical", "null")) == {"classical": {"preset": path}}
    with pytest.raises(ConfigError, match="this one is for 'classical'"):
        _preset_options([path], ("null",))
    rc = main(["run", "--mca", "classical", "--scenario", "step", "--duration", "0.5", "--no-plots",
               "--preset", path, "--out", str(tmp_path / "run")])
    assert rc == 0
    bad = str(_classical_preset(tmp_path / "bad.toml", gian=1.0))
    rc = main(["run", "--mca", "classical", "--scenario", "step", "--duration", "0.5", "--no-plots",
               "--preset", bad, "--out", str(tmp_path / "run2")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "gian" in err


def test_cli_tune_writes_a_preset_that_make_accepts(tmp_path, capsys):
    import json

    import numpy as np

    from motioncue.cli import main
    from motioncue.scenarios import Scenario, write_recording

    t = np.arange(0.0, 1.5 + 0.01, 0.02)
    f = np.tile([0.0, 0.0, -9.81], (len(t), 1))
    f[:, 0] += 1.5 * np.sin(2 * np.pi * 0.5 * t)
    drive = tmp_path / "surge.csv"
    write_recording(Scenario("surge", t, f, np.zeros((len(t), 3))), drive)
    out = tmp_path / "tune"
    rc = main(["tune", "--mca", "classical", "--train", str(drive), "--test", str(drive), "--trials", "3",
               "--dt", "0.02", "--in-process", "--out", str(out), "--params", "gain,hp_frequency.xy",
               "--range", "gain=0.2:1.0"])
    text = capsys.readouterr().out
    assert rc == 0 and "hp_frequency.xy" in text and "train" in text and "test" in text
    data = json.loads((out / "tune.json").read_text())
    assert [r["number"] for r in data["trials"]] == [0, 1, 2]
    complete = [r for r in data["trials"] if r["state"] == "complete"]
    best = min(complete, key=lambda r: r["value"])
    # the held-out drive is the training drive here: the same score
    assert data["test"]["value"] == pytest.approx(best["value"], rel=1e-9)
    meta = read_preset(out / "preset.toml")
    assert meta["tune"]["trials"] == 3 and meta["tune"]["train"] == [str(drive)]
    assert meta["tune"]["score"] == pytest.approx(best["value"], rel=1e-12)
    cfg = make("classical", preset=str(out / "preset.toml"), dt=0.02).config
    assert cfg.gain == pytest.approx(best["params"]["gain"], rel=1e-12)
    assert 0.2 <= cfg.gain <= 1.0
    assert cfg.hp_frequency[0] == cfg.hp_frequency[1] == pytest.approx(best["params"]["hp_frequency.xy"], rel=1e-12)
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 1 and "optimisation history" in page.lower()

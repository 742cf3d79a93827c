"""The washout filters in closed loop with the emulator, as a user gets them: their presets on
the slalom and the lap (legs in range, no end stop or clamped set-point), and one closed-loop
fit to a short drive with the tune machinery (no worse than the preset, and here better)."""

import functools

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.cueing import make
from motioncue.cueing.washout.classical import ClassicalConfig, ClassicalWashout
from motioncue.platform import StewartPlatform
from motioncue.simulation import simulate

PLATFORM = StewartPlatform.preset("davsi")


@functools.lru_cache(maxsize=None)
def builtin(name):
    return scenarios.get(name)


# The classical "davsi" preset alone cues the slalom's sway with the wrong sign overall (sway
# CC -0.34 in closed loop); the shipped preset (issue 15, data/presets/classical.toml) fixed it,
# which made the strict xfail that marked it fail, so the case is an ordinary one now.
CASES = [(kind, scenario) for scenario in ("slalom", "lap") for kind in ("classical", "optimal", "adaptive")]


@pytest.mark.parametrize(("kind", "scenario"), CASES)
def test_preset_filter_keeps_every_leg_in_range_in_the_emulator(kind, scenario):
    drive = builtin(scenario)
    mca = make(kind, platform=PLATFORM, dt=0.01, tune=False)
    res = simulate(drive, mca, PLATFORM)
    lo, hi = PLATFORM.limits.leg_min, PLATFORM.limits.leg_max
    assert res.legs.min() > lo and res.legs.max() < hi
    counts = res.event_counts()
    assert counts.get("end_stop", 0) == 0 and counts.get("setpoint_clamped", 0) == 0, counts
    if kind == "classical":
        # the tilt limiter's acceleration limit keeps the servos out of saturation
        assert counts.get("acceleration_limit", 0) == 0, counts
    ind = res.indicators()
    # the filters cue in the right direction overall: the sway cue correlates positively
    assert ind["tracking"]["sway"]["cc"] > 0.0
    assert ind["workspace"]["iqr_mean"] > 0.005


def test_a_closed_loop_fit_to_a_short_drive_is_no_worse_than_the_preset_and_here_better():
    from motioncue.tune import search_space
    from motioncue.tune.fit import fit_classical
    from motioncue.tune.objective import ObjectiveWeights, _channel_errors, drive_score

    drive = builtin("slalom").slice(0.0, 10.0)
    preset = ClassicalConfig.preset("davsi")
    fitted, table = fit_classical(preset, PLATFORM, drive, 0.5, trials=4, seed=0)
    assert [row["number"] for row in table] == [0, 1, 2, 3]
    space = search_space("classical")
    # trial 0 is the preset itself (inside the space's ranges)
    for name, value in space.values_of(preset).items():
        assert table[0][name] == pytest.approx(value, rel=1e-12), name
    done = [row for row in table if row["state"] == "complete"]
    assert table[0]["state"] == "complete"
    best = min(done, key=lambda row: row["score"])
    assert best["score"] <= table[0]["score"]
    assert best["score"] < 0.95 * table[0]["score"]          # the fit buys something here
    assert fitted == space.apply(preset, {n: best[n] for n in space.names})

    # independently: the returned config run again in closed loop scores what the table says
    null = simulate(drive, make("null", dt=0.01), PLATFORM)
    null_rmse, _ = _channel_errors(null)

    def score(config):
        res = simulate(drive, ClassicalWashout(config, platform=PLATFORM), PLATFORM)
        assert not res.events
        rmse, false = _channel_errors(res)
        return drive_score(rmse, false, null_rmse, float(res.t[-1] - res.t[0]) + res.dt, ObjectiveWeights())

    assert score(fitted) == pytest.approx(best["score"], rel=1e-9)
    assert score(preset) == pytest.approx(table[0]["score"], rel=1e-9)
    assert np.isfinite(best["score"])

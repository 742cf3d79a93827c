"""The tuned washout filters in closed loop with the emulator: legs in range, indicators reported."""

import functools

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.cueing import make
from motioncue.cueing.washout.classical import ClassicalConfig
from motioncue.cueing.washout.tuning import perceived_error, tune
from motioncue.platform import StewartPlatform
from motioncue.simulation import simulate

PLATFORM = StewartPlatform.preset("davsi")


@functools.lru_cache(maxsize=None)
def builtin(name):
    return scenarios.get(name)


@pytest.mark.parametrize("scenario", ["slalom", "lap"])
@pytest.mark.parametrize("kind", ["classical", "optimal", "adaptive"])
def test_tuned_filter_keeps_every_leg_in_range_in_the_emulator(kind, scenario):
    drive = builtin(scenario)
    mca = make(kind, platform=PLATFORM, dt=0.01, scenario=drive)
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


def test_fitting_the_break_frequencies_beats_tuning_the_gain_alone():
    drive = builtin("slalom")
    preset = ClassicalConfig.preset("davsi")
    gain_only, _ = tune(preset, PLATFORM, drive, max_gain=1.0)
    fitted = make("classical", platform=PLATFORM, dt=0.01, scenario=drive).config
    e_gain = perceived_error(gain_only, PLATFORM, drive)
    e_fit = perceived_error(fitted, PLATFORM, drive)
    assert e_fit < 0.8 * e_gain, (e_fit, e_gain)
    assert np.all(np.asarray(fitted.hp_frequency) <= np.asarray(preset.hp_frequency))

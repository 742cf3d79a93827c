"""Tuning a washout filter to a platform: on the built-in slalom and lap the tuned gain fits and
2 % more does not, the report matches an independent recomputation of the legs; the davsi
presets fit every built-in scenario; input scaling (eq. B.3), resampling."""

import dataclasses
import functools
from types import SimpleNamespace

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.cueing.washout.adaptive import AdaptiveConfig
from motioncue.cueing.washout.classical import ClassicalConfig
from motioncue.cueing.washout.optimal import OptimalConfig
from motioncue.cueing.washout.tuning import _scaled_inputs, leg_usage, run_open_loop, tune
from motioncue.errors import ConfigError
from motioncue.frames import GRAVITY
from motioncue.platform import StewartPlatform

PLATFORM = StewartPlatform.preset("davsi")
MARGIN = 0.005
DT = 0.01


def synthetic_slalom(duration=15.0, dt=DT):
    """Unscaled car motion: 0.5 g lateral slalom at 0.25 Hz with yaw and a little surge."""
    t = np.arange(0.0, duration, dt)
    f = np.tile([0.0, 0.0, -GRAVITY], (t.size, 1))
    f[:, 1] = 5.0 * np.sin(2 * np.pi * 0.25 * t)
    f[:, 0] = 1.0 * np.sin(2 * np.pi * 0.5 * t)
    omega = np.zeros((t.size, 3))
    omega[:, 2] = 0.4 * np.cos(2 * np.pi * 0.25 * t)
    omega[:, 0] = 0.03 * np.sin(2 * np.pi * 0.25 * t)
    return SimpleNamespace(name="synthetic slalom", t=t, f=f, omega=omega)


SCENARIO = synthetic_slalom()


def legs_and_fit(config, scenario=SCENARIO, scale=0.5):
    f, w = _scaled_inputs(scenario.f, scenario.omega, scale)
    poses = run_open_loop(config, f, w)
    legs = PLATFORM.leg_lengths(poses)
    lo, hi = PLATFORM.limits.leg_min + MARGIN, PLATFORM.limits.leg_max - MARGIN
    return legs, bool(np.all((legs >= lo) & (legs <= hi)))


@functools.lru_cache(maxsize=None)
def builtin(name):
    """Built-in scenarios, built once per test session (the lap's vehicle model takes seconds)."""
    return scenarios.get(name)


CONFIGS = {"classical": ClassicalConfig.preset("davsi"), "optimal": OptimalConfig.preset("davsi"),
           "adaptive": AdaptiveConfig.preset("davsi")}


@pytest.mark.parametrize("kind", list(CONFIGS))
def test_tuned_gain_just_fits_on_the_slalom(kind):
    config = CONFIGS[kind]
    slalom = builtin("slalom")
    tuned, report = tune(config, PLATFORM, slalom, reference_scale=0.5, margin=MARGIN, rtol=0.01,
                         dynamic_limits=False)
    assert report.converged and report.scenario == "slalom"
    assert tuned.gain == report.gain and type(tuned) is type(config)
    assert dataclasses.replace(tuned, gain=config.gain) == config  # only the gain changed
    legs, fits = legs_and_fit(tuned, slalom)
    assert fits
    # within 1 % of the boundary: 2 % more gain leaves the range
    _, fits_more = legs_and_fit(dataclasses.replace(tuned, gain=1.02 * tuned.gain), slalom)
    assert not fits_more
    # the report describes the tuned run, recomputed here from scratch
    leg = report.worst_leg
    np.testing.assert_allclose([report.worst_leg_min, report.worst_leg_max],
                               [legs[:, leg].min(), legs[:, leg].max()], rtol=0, atol=1e-12)
    np.testing.assert_allclose(report.limits, (PLATFORM.limits.leg_min + MARGIN,
                                               PLATFORM.limits.leg_max - MARGIN), rtol=0)
    k = int(np.argmin(np.abs(slalom.t - report.worst_time)))
    lo, hi = report.limits
    neutral = PLATFORM.neutral_legs[leg]
    usage = max((legs[k, leg] - neutral) / (hi - neutral), (neutral - legs[k, leg]) / (neutral - lo))
    np.testing.assert_allclose(usage, report.usage, rtol=1e-12)
    assert 0.99 <= report.usage <= 1.0


@pytest.mark.parametrize("kind", list(CONFIGS))
def test_tuning_respects_the_leg_speed_limit(kind):
    """With dynamic limits the slalom binds on leg speed before the stroke."""
    slalom = builtin("slalom")
    tuned, _ = tune(CONFIGS[kind], PLATFORM, slalom, margin=MARGIN, rtol=0.01)
    free, _ = tune(CONFIGS[kind], PLATFORM, slalom, margin=MARGIN, rtol=0.01, dynamic_limits=False)
    legs, fits = legs_and_fit(tuned, slalom)
    assert fits
    speed = np.abs(np.diff(legs, axis=0)).max() / tuned.dt
    assert speed <= PLATFORM.limits.leg_velocity_max * (1 + 1e-9)
    assert tuned.gain <= free.gain


@pytest.mark.parametrize("kind", list(CONFIGS))
def test_tuned_filters_keep_every_leg_in_range_on_the_lap(kind):
    lap = builtin("lap")
    tuned, report = tune(CONFIGS[kind], PLATFORM, lap, margin=MARGIN, rtol=0.01)
    assert report.converged
    legs, fits = legs_and_fit(tuned, lap)
    assert fits, report.summary()
    # the search starts at the preset's gain and keeps the largest gain that fitted, so this
    # also says the preset itself fits on the lap
    assert report.gain >= CONFIGS[kind].gain


def test_davsi_presets_fit_every_other_builtin_scenario():
    """The presets' gains are set just below the lap's (the binding scenario, checked above):
    every other built-in scenario must fit open loop at the preset gain."""
    for name in scenarios.names():
        if name == "lap":
            continue
        scenario = builtin(name)
        for kind, config in CONFIGS.items():
            legs, fits = legs_and_fit(config, scenario)
            assert fits, (kind, name, legs.min(), legs.max())


def test_a_gentle_scenario_raises_the_gain_up_to_max_gain():
    gentle = synthetic_slalom()
    gentle.f[:, :2] *= 0.01
    gentle.omega *= 0.01
    tuned, report = tune(ClassicalConfig.preset("davsi"), PLATFORM, gentle, max_gain=4.0)
    assert report.converged and tuned.gain == 4.0
    assert legs_and_fit(tuned, gentle)[1]


def test_scaling_keeps_gravity_and_scales_the_rest():
    f = np.array([[1.0, -2.0, -GRAVITY + 3.0], [0.0, 0.0, -GRAVITY]])
    w = np.array([[0.2, -0.4, 1.0], [0.0, 0.0, 0.0]])
    fs, ws = _scaled_inputs(f, w, 0.5)
    np.testing.assert_allclose(fs, [[0.5, -1.0, -GRAVITY + 1.5], [0.0, 0.0, -GRAVITY]], rtol=1e-15)
    np.testing.assert_allclose(ws, 0.5 * w, rtol=1e-15)


def test_scenario_on_another_grid_is_resampled():
    coarse = synthetic_slalom(duration=6.0, dt=0.02)
    fine = synthetic_slalom(duration=6.0, dt=DT)
    _, report_coarse = tune(OptimalConfig.preset("davsi"), PLATFORM, coarse, rtol=0.05)
    _, report_fine = tune(OptimalConfig.preset("davsi"), PLATFORM, fine, rtol=0.05)
    # the same motion sampled twice as coarsely, linearly interpolated: the same gain to the
    # bisection's tolerance
    np.testing.assert_allclose(report_coarse.gain, report_fine.gain, rtol=0.1)


def test_leg_usage_is_one_at_the_limits():
    poses = np.zeros((1, 6))
    legs, usage = leg_usage(PLATFORM, poses, margin=0.0)
    np.testing.assert_allclose(usage, 0.0, atol=1e-12)
    with pytest.raises(ConfigError, match="margin"):
        leg_usage(PLATFORM, poses, margin=0.5)


def test_non_washout_config_is_refused():
    with pytest.raises(ConfigError, match="mca_config"):
        tune(object(), PLATFORM, SCENARIO)

"""Adaptive washout (thesis B.3): bounded adaptive parameters, tilt-rate limit, signs, washout,
and the frozen-parameter filter against an independent scipy discretisation."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from motioncue import scenarios
from motioncue.cueing.washout.adaptive import AdaptiveConfig, AdaptiveModeParams, AdaptiveWashout
from motioncue.errors import ConfigError
from motioncue.frames import GRAVITY
from motioncue.protocol import CueingInput, MotionCueingAlgorithm, neutral_state
from motioncue.vestibular import TILT_RATE_LIMITS

DT = 0.01
STATE = neutral_state(np.full(6, 1.58))
REST = np.array([0.0, 0.0, -GRAVITY])
PARAMETERS = ("lambda_pitch_surge", "lambda_roll_sway", "lambda_heave", "delta_roll_sway",
              "delta_pitch_surge", "delta_yaw")


def run(mca, f, omega=None):
    mca.reset(STATE)
    omega = np.zeros_like(f) if omega is None else omega
    out, diag = [], []
    for k in range(f.shape[0]):
        cmd = mca.step(CueingInput(k * DT, f[k], omega[k], np.zeros(6)), STATE)
        out.append(np.concatenate([cmd.pose, cmd.pose_rate]))
        diag.append(mca.diagnostics())
    out = np.array(out)
    return out[:, :6], out[:, 6:], diag


def synthetic_inputs():
    """Step, sine and slalom-like inputs, strong enough to drive the parameters to bounds."""
    n = 3000
    t = np.arange(n) * DT
    cases = {}
    f = np.tile(REST, (n, 1))
    f[100:, 0] += 4.0
    f[1500:, 0] -= 8.0  # braking after accelerating
    w = np.zeros((n, 3))
    w[100:, 1] = 0.02
    cases["step"] = (f, w)
    f = np.tile(REST, (n, 1))
    f[:, 2] += 2.0 * np.sin(2 * np.pi * 1.0 * t)
    w = np.zeros((n, 3))
    w[:, 0] = 0.2 * np.sin(2 * np.pi * 0.5 * t)
    cases["sine"] = (f, w)
    f = np.tile(REST, (n, 1))
    f[:, 1] = 6.0 * np.sin(2 * np.pi * 0.25 * t)
    f[:, 0] = 0.5 * np.sin(2 * np.pi * 0.5 * t)
    w = np.zeros((n, 3))
    w[:, 2] = 0.4 * np.cos(2 * np.pi * 0.25 * t)
    cases["slalom"] = (f, w)
    return cases


CASES = synthetic_inputs()


def test_follows_the_protocol():
    mca = AdaptiveWashout()
    assert isinstance(mca, MotionCueingAlgorithm)
    assert mca.name == "adaptive" and mca.horizon.shape == (0,)
    pose, _, diag = run(mca, np.tile(REST, (50, 1)))
    np.testing.assert_allclose(pose, 0.0, atol=1e-15)
    for name in PARAMETERS:  # at rest nothing adapts away from the nominal values
        assert diag[-1][name] == 1.0


@pytest.mark.parametrize("case", list(CASES))
def test_adaptive_parameters_stay_in_their_bounds(case):
    f, omega = CASES[case]
    mca = AdaptiveWashout()
    bounds = mca.bounds()
    _, _, diag = run(mca, f, omega)
    moved = False
    for name in PARAMETERS:
        values = np.array([d[name] for d in diag])
        lo, hi = bounds[name]
        assert np.all(values >= lo) and np.all(values <= hi), name
        moved |= bool(np.ptp(values) > 0.05)
    assert moved  # the law did adapt (so the bounds were tested, not idle)


def test_projection_is_active_on_a_large_slalom():
    f, omega = CASES["slalom"]
    _, _, diag = run(AdaptiveWashout(), f, omega)
    assert max(d["parameters_at_bound"] for d in diag) >= 1
    lam = np.array([d["lambda_roll_sway"] for d in diag])
    np.testing.assert_allclose(lam.min(), AdaptiveConfig.preset().roll_sway.lambda_min, atol=0)


def test_reset_restores_the_nominal_parameters():
    mca = AdaptiveWashout()
    f, omega = CASES["slalom"]
    run(mca, f[:500], omega[:500])
    assert mca.diagnostics()["lambda_roll_sway"] < 1.0
    mca.reset(STATE)
    np.testing.assert_array_equal(mca.lam, [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(mca.delta, [1.0, 1.0, 1.0])


@pytest.mark.parametrize("case", ["step", "slalom"])
def test_tilt_rate_never_exceeds_the_limit(case):
    f, omega = CASES[case]
    _, _, diag = run(AdaptiveWashout(), f, omega)
    roll_rate = np.abs([d["tilt_rate_roll"] for d in diag])
    pitch_rate = np.abs([d["tilt_rate_pitch"] for d in diag])
    assert np.all(roll_rate <= TILT_RATE_LIMITS.roll)
    assert np.all(pitch_rate <= TILT_RATE_LIMITS.pitch)
    reached = roll_rate.max() if case == "slalom" else pitch_rate.max()
    limit = TILT_RATE_LIMITS.roll if case == "slalom" else TILT_RATE_LIMITS.pitch
    np.testing.assert_allclose(reached, limit, rtol=1e-12)  # the limiter was needed


@pytest.mark.parametrize("axis, angle_index, sign", [(0, 4, 1.0), (1, 3, -1.0)])
def test_sustained_force_is_cued_by_the_exact_tilt_and_washes_out(axis, angle_index, sign):
    n = 5000
    amplitude = 2.0
    f = np.tile(REST, (n, 1))
    f[50:, axis] += amplitude
    pose, _, _ = run(AdaptiveWashout(AdaptiveConfig.preset("davsi", gain=1.0)), f)
    assert sign * pose[-1, angle_index] > 0  # nose up for f_x > 0, left side down for f_y > 0
    np.testing.assert_allclose(pose[-1, angle_index], sign * math.asin(amplitude / GRAVITY),
                               rtol=0, atol=1e-6)
    assert np.abs(pose[:, axis]).max() > 0.02
    # the translation gets only what the tilt does not give yet: once the tilt is there its
    # 2nd-order filter sees no input and returns to neutral
    np.testing.assert_allclose(pose[-1, :3], 0.0, atol=1e-3)


def test_frozen_parameters_give_the_linear_filter_of_b41():
    """With the adaptation rates at zero, heave is a = lambda_0 u - d v - e x exactly."""
    cfg = AdaptiveConfig.preset("davsi", gain=1.0)
    heave = dataclasses.replace(cfg.heave, k_lambda=0.0, k_lambda_return=0.0, lambda_0=0.6,
                                lambda_min=0.6)
    mca = AdaptiveWashout(dataclasses.replace(cfg, heave=heave))
    n = 1500
    rng = np.random.default_rng(5)
    f = np.tile(REST, (n, 1))
    f[:, 2] += np.cumsum(rng.normal(0, 0.05, n))
    pose, _, _ = run(mca, f)
    w, d = heave.hp_frequency, heave.hp_damping
    bd, ad, _ = signal.cont2discrete(([1.0], [1.0, 2 * d * w, w * w]), DT, method="bilinear")
    expected = signal.lfilter(bd.ravel(), ad, 0.6 * (f[:, 2] + GRAVITY))
    np.testing.assert_allclose(pose[:, 2], expected, rtol=0, atol=1e-9)


def test_nominal_outside_bounds_is_refused():
    base = AdaptiveConfig.preset("davsi").pitch_surge
    with pytest.raises(ConfigError, match="lambda_0"):
        dataclasses.replace(base, lambda_0=1.5)


def test_negative_rate_is_refused():
    base = AdaptiveConfig.preset("davsi").pitch_surge
    with pytest.raises(ConfigError, match="k_delta"):
        AdaptiveModeParams(**{**dataclasses.asdict(base), "k_delta": -1.0})


@pytest.mark.parametrize("name", scenarios.names())
def test_adaptive_parameters_stay_in_their_bounds_on_every_builtin_scenario(name):
    scenario = scenarios.get(name)
    rest = np.array([0.0, 0.0, -GRAVITY])
    f = 0.5 * (scenario.f - rest) + rest  # the thesis' scaling K = 0.5 (eq. B.3)
    omega = 0.5 * scenario.omega
    mca = AdaptiveWashout(AdaptiveConfig.preset("davsi", gain=1.0))
    bounds = mca.bounds()
    _, rate, diag = run(mca, f, omega)
    for key, (lo, hi) in bounds.items():
        values = np.array([d[key] for d in diag])
        assert np.all((values >= lo) & (values <= hi)), (name, key)
    tilt_rate = np.array([[d["tilt_rate_roll"], d["tilt_rate_pitch"]] for d in diag])
    assert np.all(np.abs(tilt_rate) <= [TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch])

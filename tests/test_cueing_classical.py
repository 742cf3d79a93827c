"""Classical washout (thesis B.1): washout by the final-value theorem, H + L = 1, tilt-rate limit,
physical signs, agreement with an independent scipy discretisation, validation."""

import math

import numpy as np
import pytest
from scipy import signal

from motioncue import scenarios
from motioncue.cueing.washout.classical import (ClassicalConfig, ClassicalWashout, simo_ss,
                                        specific_force_from_tilt, tilt_from_specific_force)
from motioncue.errors import ConfigError, InputDataError
from motioncue.frames import GRAVITY
from motioncue.protocol import CueingInput, MotionCueingAlgorithm, neutral_state
from motioncue.vestibular import TILT_RATE_LIMITS

DT = 0.01
STATE = neutral_state(np.full(6, 1.58))
REST = np.array([0.0, 0.0, -GRAVITY])


def preset(**changes):
    """The davsi preset at unit gain (the hand-derived values below assume gain 1)."""
    return ClassicalConfig.preset("davsi", **{"gain": 1.0, **changes})


def run(config, f, omega=None):
    """Pose, rate, accel (n, 6) each and the diagnostics of every step."""
    mca = ClassicalWashout(config)
    mca.reset(STATE)
    omega = np.zeros_like(f) if omega is None else omega
    out, diag = [], []
    for k in range(f.shape[0]):
        cmd = mca.step(CueingInput(k * DT, f[k], omega[k], np.zeros(6)), STATE)
        out.append(np.concatenate([cmd.pose, cmd.pose_rate, cmd.pose_accel]))
        diag.append(mca.diagnostics())
    out = np.array(out)
    return out[:, :6], out[:, 6:12], out[:, 12:], diag


def step_input(n, axis, amplitude, start=50):
    f = np.tile(REST, (n, 1))
    f[start:, axis] += amplitude
    return f


def slalom(n, amplitude=4.0, frequency=0.25, yaw_rate=0.3):
    """Slalom-like: lateral specific force and yaw rate oscillating together."""
    t = np.arange(n) * DT
    f = np.tile(REST, (n, 1))
    f[:, 1] = amplitude * np.sin(2 * np.pi * frequency * t)
    f[:, 0] = 0.3 * np.sin(4 * np.pi * frequency * t)  # a little speed change each half-period
    omega = np.zeros((n, 3))
    omega[:, 2] = yaw_rate * np.cos(2 * np.pi * frequency * t)
    omega[:, 0] = 0.02 * np.sin(2 * np.pi * frequency * t)
    return f, omega


# --------------------------------------------------------------------------- protocol, presets


def test_follows_the_mca_protocol():
    mca = ClassicalWashout(ClassicalConfig.preset("davsi"))
    assert isinstance(mca, MotionCueingAlgorithm)
    assert mca.name == "classical" and mca.dt == DT and mca.horizon.shape == (0,)
    cmd = mca.step(CueingInput(0.0, REST, np.zeros(3), np.zeros(6)), STATE)
    np.testing.assert_allclose(cmd.pose, np.zeros(6), atol=1e-15)  # at rest: nothing moves


def test_reset_starts_over():
    f, omega = slalom(300)
    mca = ClassicalWashout()
    first = [mca.step(CueingInput(k * DT, f[k], omega[k], np.zeros(6)), STATE).pose
             for k in range(300)]
    mca.reset(STATE)
    second = [mca.step(CueingInput(k * DT, f[k], omega[k], np.zeros(6)), STATE).pose
              for k in range(300)]
    np.testing.assert_array_equal(np.array(first), np.array(second))


@pytest.mark.parametrize("name", ["reid_nahon", "davsi"])
def test_presets_use_nahons_low_pass_rule(name):
    cfg = ClassicalConfig.preset(name)
    # eq. B.12: w_lp = 2 w_hp when the preset leaves lp_frequency open
    np.testing.assert_allclose(cfg.lp_frequency_resolved, 2 * np.array(cfg.hp_frequency[:2]),
                               rtol=0, atol=0)
    limits = cfg.tilt_rate_limit_resolved
    np.testing.assert_allclose(limits, (TILT_RATE_LIMITS.pitch, TILT_RATE_LIMITS.roll), rtol=0)


# --------------------------------------------------------------------------- linear parts


def test_simo_realisation_matches_each_transfer_function():
    den = np.polymul([1.0, 3.0, 2.25], [1.0, 0.5])
    nums = [[0, 0, 1.0, 0], [0, 1.0, 0, 0], [1.0, 0, 0, 0]]
    A, B, C, D = simo_ss(nums, den)
    w = np.logspace(-2, 2, 9)
    for k, num in enumerate(nums):
        _, h_ref = signal.freqs(num, den, worN=w)
        h = np.array([(C[k] @ np.linalg.solve(1j * wi * np.eye(3) - A, B))[0] + D[k, 0]
                      for wi in w])
        np.testing.assert_allclose(h, h_ref, rtol=1e-10, atol=1e-12)


def test_heave_acceleration_matches_an_independent_scipy_discretisation():
    cfg = preset(translational_input="vehicle")
    n = 1500
    rng = np.random.default_rng(3)
    f = np.tile(REST, (n, 1))
    f[:, 2] += np.cumsum(rng.normal(0, 0.05, n))  # a wandering vertical specific force
    _, _, acc, _ = run(cfg, f)
    num, den = cfg.translational_tf(2)
    bd, ad, _ = signal.cont2discrete((num, den), DT, method="bilinear")
    expected = signal.lfilter(bd.ravel(), ad, f[:, 2] + GRAVITY)
    np.testing.assert_allclose(acc[:, 2], expected, rtol=0, atol=1e-9)


def test_yaw_rate_is_the_high_passed_angular_velocity():
    cfg = preset()
    n = 1200
    omega = np.zeros((n, 3))
    omega[100:, 2] = 0.2
    _, rate, _, _ = run(cfg, np.tile(REST, (n, 1)), omega)
    num, den = cfg.rotational_tf(2)
    bd, ad, _ = signal.cont2discrete((num, den), DT, method="bilinear")
    # with zero roll and pitch the Euler yaw rate equals the body yaw rate
    np.testing.assert_allclose(rate[:, 5], signal.lfilter(bd.ravel(), ad, omega[:, 2]),
                               rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- washout (table B.1)


@pytest.mark.parametrize("translational_input", ["platform", "vehicle"])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_third_order_channel_returns_to_neutral_after_a_sustained_step(axis, translational_input):
    cfg = preset(translational_input=translational_input)
    pose, _, _, _ = run(cfg, step_input(6000, axis, 1.0))  # 60 s of 1 m/s^2
    assert np.max(np.abs(pose[:, axis])) > 0.02  # it did move first
    # final value theorem (B.6-B.7): x(inf) = lim s -> 0 of s * s^3/(D(s)(s + w_w)) / s^3 = 0
    np.testing.assert_allclose(pose[-1, :3], 0.0, atol=1e-3)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_second_order_channel_keeps_a_constant_offset(axis):
    cfg = preset(translational_order=2, translational_input="vehicle")
    amplitude = 1.0
    pose, _, _, _ = run(cfg, step_input(5000, axis, amplitude))
    w = cfg.hp_frequency[axis]
    # final value theorem: x(inf) = lim s -> 0 of s * s^2/(s^2 + 2 D w s + w^2) / s^3 * a = a / w^2
    np.testing.assert_allclose(pose[-1, axis], amplitude / w ** 2, rtol=1e-3)
    np.testing.assert_allclose(pose[-500:, axis], amplitude / w ** 2, rtol=1e-2)


@pytest.mark.parametrize("axis", [3, 4, 5])
def test_rotational_channel_washes_out_a_sustained_rotation(axis):
    n = 5000
    omega = np.zeros((n, 3))
    omega[100:, axis - 3] = 0.1
    pose, _, _, _ = run(preset(), np.tile(REST, (n, 1)), omega)
    assert abs(pose[:, axis]).max() > 0.02
    # 2nd-order high-pass then one integration: angle(inf) = lim s * s^2/D(s) / s^2 = 0
    np.testing.assert_allclose(pose[-1, 3:], 0.0, atol=1e-6)


def test_combined_rotation_washes_out_up_to_the_euler_angle_coupling():
    n = 5000
    omega = np.zeros((n, 3))
    omega[100:] = [0.05, 0.05, 0.2]
    pose, _, _, _ = run(preset(), np.tile(REST, (n, 1)), omega)
    # rotations about several axes do not commute: integrating Euler rates of a washed-out
    # body rate leaves a residual of the order of the product of the angles (here < 1e-3 rad)
    np.testing.assert_allclose(pose[-1, 3:], 0.0, atol=1e-3)


# --------------------------------------------------------------------------- H + L = 1 (B.10-B.11)


@pytest.mark.parametrize("order", [2, 3])
def test_complementary_channels_sum_to_the_input(order):
    cfg = preset(tilt_lowpass="complementary", translational_order=order,
                                 translational_input="vehicle", rate_limit_tilt=False)
    n = 3000
    t = np.arange(n) * DT
    f = np.tile(REST, (n, 1))
    f[100:, 0] += 0.05  # small steps: the small-angle regime
    f[100:, 1] += -0.04 + 0.02 * np.sin(1.3 * t[100:])
    pose, _, acc, _ = run(cfg, f)
    fx_tilt, fy_tilt = specific_force_from_tilt(pose[:, 3], pose[:, 4])
    # HP-channel force (P0 acceleration) plus tilt-channel force (gravity) is the input
    np.testing.assert_allclose(acc[:, 0] + fx_tilt, f[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(acc[:, 1] + fy_tilt, f[:, 1], rtol=0, atol=1e-9)


def test_complementary_low_pass_of_order_two_is_b10():
    cfg = preset(tilt_lowpass="complementary", translational_order=2)
    num, den = cfg.tilt_tf(0)
    w, d = cfg.hp_frequency[0], cfg.hp_damping[0]
    # L = 1 - s^2/(s^2 + 2 D w s + w^2) = (2 D w s + w^2)/(s^2 + 2 D w s + w^2): w_lp = w_hp
    np.testing.assert_allclose(np.trim_zeros(num, "f"), [2 * d * w, w * w], rtol=1e-14)
    np.testing.assert_allclose(den, [1.0, 2 * d * w, w * w], rtol=1e-14)


# --------------------------------------------------------------------------- tilt coordination


def test_exact_tilt_coordination_round_trip():
    rng = np.random.default_rng(7)
    fx, fy = rng.uniform(-4, 4, 200), rng.uniform(-4, 4, 200)
    roll, pitch = tilt_from_specific_force(fx, fy)
    back = specific_force_from_tilt(roll, pitch)
    np.testing.assert_allclose(back[0], fx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back[1], fy, rtol=0, atol=1e-12)


def test_sustained_forward_acceleration_pitches_nose_up_exactly():
    amplitude = 3.0  # 17.8 deg: far from small angles
    pose, _, _, diag = run(preset(max_tilt=0.4), step_input(6000, 0, amplitude))
    assert pose[-1, 4] > 0
    np.testing.assert_allclose(pose[-1, 4], math.asin(amplitude / GRAVITY), rtol=0, atol=1e-6)
    np.testing.assert_allclose(pose[-1, 3], 0.0, atol=1e-12)
    assert diag[-1]["tilt_pitch"] > 0


def test_sustained_right_turn_rolls_left_side_down():
    amplitude = 2.0
    pose, _, _, _ = run(preset(), step_input(6000, 1, amplitude))
    assert pose[-1, 3] < 0
    np.testing.assert_allclose(pose[-1, 3], -math.asin(amplitude / GRAVITY), rtol=0, atol=1e-6)


def test_tilt_is_clipped_to_max_tilt():
    cfg = preset(max_tilt=(math.radians(10), math.radians(8)))
    pose, _, _, _ = run(cfg, step_input(3000, 0, 4.0))
    np.testing.assert_allclose(pose[-1, 4], math.radians(10), rtol=0, atol=1e-12)


def _assert_tilt_rate_within_limits(rate, diag, pose=None, rotation_free=True):
    lim_roll, lim_pitch = TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch
    tilt_rate = np.array([[d["tilt_rate_roll"], d["tilt_rate_pitch"]] for d in diag])
    assert np.all(np.abs(tilt_rate[:, 0]) <= lim_roll)
    assert np.all(np.abs(tilt_rate[:, 1]) <= lim_pitch)
    tilt = np.array([[d["tilt_roll"], d["tilt_pitch"]] for d in diag])
    diff = np.abs(np.diff(tilt, axis=0)) / DT
    assert np.all(diff[:, 0] <= lim_roll * (1 + 1e-9))
    assert np.all(diff[:, 1] <= lim_pitch * (1 + 1e-9))
    if rotation_free:  # without rotation input the commanded roll/pitch rates are the tilt rates
        assert np.all(np.abs(rate[:, 3]) <= lim_roll)
        assert np.all(np.abs(rate[:, 4]) <= lim_pitch)
    # and the limiter was active: the limit was reached
    return np.max(np.abs(tilt_rate), axis=0)


def test_tilt_rate_never_exceeds_the_limit_on_a_large_step():
    n = 3000
    f = np.tile(REST, (n, 1))
    f[50:, 0] += 4.0
    f[50:, 1] += -4.0
    _, rate, _, diag = run(preset(), f)
    peak = _assert_tilt_rate_within_limits(rate, diag)
    np.testing.assert_allclose(peak, [TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch], rtol=1e-12)


def test_tilt_acceleration_is_limited_and_a_step_arrives_without_overshoot():
    n = 3000
    f = np.tile(REST, (n, 1))
    f[50:, 0] += 4.0
    f[50:, 1] += -4.0
    limit = (0.8, 1.2)                                  # (x -> pitch, y -> roll) [rad/s^2]
    _, _, _, diag = run(preset(tilt_accel_limit=limit), f)
    tilt = np.array([[d["tilt_roll"], d["tilt_pitch"]] for d in diag])
    rate = np.array([[d["tilt_rate_roll"], d["tilt_rate_pitch"]] for d in diag])
    target = np.array([[d["tilt_target_roll"], d["tilt_target_pitch"]] for d in diag])
    acc = np.abs(np.diff(np.vstack([np.zeros(2), rate]), axis=0)) / DT
    assert np.all(acc <= np.array(limit[::-1]) * (1 + 1e-12))
    assert np.all(np.abs(rate) <= [TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch])
    # the rate limit is still reached, and the tilt lands on the (settled) target
    np.testing.assert_allclose(np.abs(rate).max(axis=0),
                               [TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch], rtol=1e-12)
    np.testing.assert_allclose(tilt[-1], target[-1], rtol=0, atol=1e-12)
    # braking ahead of the target: overshoot below 0.03 deg (a few accel * dt^2)
    sign = np.sign(target[-1])
    assert np.max(sign * (tilt - target[-1])) < 5e-4


def test_tilt_rate_limiter_alone_is_the_thesis_limiter():
    """``tilt_accel_limit=None``: B.1's saturation on the rate alone. Where the tilt catches
    up with its target the rate drops from the limit to the target's rate in one sample."""
    f = np.tile(REST, (600, 1))
    f[50:, 1] += -4.0
    peaks = {}
    for limit in (None, (1.0, 1.0)):
        _, _, _, diag = run(preset(tilt_accel_limit=limit), f)
        rate = np.array([d["tilt_rate_roll"] for d in diag])
        tilt = np.array([d["tilt_roll"] for d in diag])
        target = np.array([d["tilt_target_roll"] for d in diag])
        peaks[limit] = np.abs(np.diff(rate)).max() / DT
        if limit is None:
            # while limited the tilt moves at exactly the limit, and then it is on target
            caught = np.flatnonzero(np.abs(tilt - target) < 1e-15)
            k = caught[caught > 60][0]
            np.testing.assert_allclose(abs(rate[k - 2]), TILT_RATE_LIMITS.roll, rtol=1e-12)
            np.testing.assert_allclose(tilt[k:], target[k:], rtol=0, atol=1e-15)
    assert peaks[None] > 2.0 and peaks[(1.0, 1.0)] <= 1.0 + 1e-12


def test_tilt_rate_never_exceeds_the_limit_on_a_slalom():
    f, omega = slalom(4000)
    _, rate, _, diag = run(preset(), f, omega)
    peak = _assert_tilt_rate_within_limits(rate, diag, rotation_free=False)
    np.testing.assert_allclose(peak[0], TILT_RATE_LIMITS.roll, rtol=1e-12)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("field, value", [
    ("hp_frequency", (-1.0, 1.0, 1.0)),
    ("hp_damping", (1.0, 1.0)),
    ("washout_frequency", "fast"),
    ("max_tilt", 2.0),
    ("translational_order", 4),
    ("tilt_lowpass", "first_order"),
    ("dt", 0.0),
    ("gain", float("nan")),
    ("tilt_accel_limit", (-1.0, 1.0)),
])
def test_bad_fields_raise_config_error_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        ClassicalConfig.preset("davsi", **{field: value})


def test_unknown_preset_is_refused():
    with pytest.raises(ConfigError, match="preset"):
        ClassicalConfig.preset("nonexistent")


def test_non_finite_input_is_refused():
    mca = ClassicalWashout()
    with pytest.raises(InputDataError):
        mca.step(CueingInput(0.0, np.array([np.nan, 0, -9.81]), np.zeros(3), np.zeros(6)), STATE)
    f = np.tile([0.0, 0.0, -GRAVITY], (6, 1))
    f[2, 0] = np.inf
    with pytest.raises(InputDataError, match=r"'f'.*row 2.*not finite.*column 0.*inf"):
        mca.simulate(f, np.zeros((6, 3)))


@pytest.mark.parametrize("translational_input", ["platform", "vehicle"])
def test_simulate_gives_the_numbers_of_step(translational_input):
    f, omega = slalom(1500)
    f[:, 0] += np.where(np.arange(1500) > 300, 2.5, 0.0)  # and a large surge step
    cfg = preset(translational_input=translational_input)
    pose, rate, acc, diag = run(cfg, f, omega)
    mca = ClassicalWashout(cfg)
    mca.reset(STATE)
    half = 700  # in two pieces: simulate continues from where the last call left it
    first = mca.simulate(f[:half], omega[:half])
    second = mca.simulate(f[half:], omega[half:])
    for k, expected in enumerate((pose, rate, acc)):
        got = np.vstack([first[k], second[k]])
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)
    assert mca.diagnostics() == pytest.approx(diag[-1], abs=1e-12)


@pytest.mark.parametrize("name", ["slalom", "slalom2x", "lap"])
def test_tilt_rate_never_exceeds_the_limit_on_builtin_scenarios(name):
    scenario = scenarios.get(name)
    f = 0.5 * (scenario.f - REST) + REST  # the thesis' scaling K = 0.5 (eq. B.3)
    mca = ClassicalWashout(ClassicalConfig.preset("davsi"))
    mca.reset(STATE)
    limits = np.array([TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch])
    peak = np.zeros(2)
    for k in range(len(f)):
        mca.step(CueingInput(scenario.t[k], f[k], 0.5 * scenario.omega[k], np.zeros(6)), STATE)
        d = mca.diagnostics()
        rate = np.abs([d["tilt_rate_roll"], d["tilt_rate_pitch"]])
        assert np.all(rate <= limits), (k, rate)
        peak = np.maximum(peak, rate)
    np.testing.assert_allclose(peak[0], limits[0], rtol=1e-12)  # the limiter was needed

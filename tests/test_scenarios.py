"""Tests of motioncue.scenarios: Scenario, virtual sensor, maneuvers, lap, recordings."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from motioncue import scenarios
from motioncue.errors import ConfigError, InputDataError
from motioncue.frames import GRAVITY
from motioncue.scenarios import Scenario, eye_point_motion, eye_point_signals
from motioncue.scenarios.recordings import read_recording, write_recording
from motioncue.scenarios.track import Corner, Straight, build_track, gp_circuit
from motioncue.scenarios.vehicle import HATCHBACK, body_attitude, magic_formula, quasi_static_attitude

G = GRAVITY
MANEUVERS = ["step", "slalom", "slalom2x", "lane_change", "braking"]


@pytest.fixture(scope="module")
def lap():
    """The lap, generated once per test session (the registry caches it too)."""
    return scenarios.get("lap")


def _runs(mask: np.ndarray) -> int:
    """Length of the longest run of True in ``mask``."""
    best = cur = 0
    for value in mask:
        cur = cur + 1 if value else 0
        best = max(best, cur)
    return best


# --------------------------------------------------------------------------------------------
# Built-ins: shapes, finiteness, uniform time
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", MANEUVERS + ["lap"])
def test_builtin_shapes(name, lap):
    s = lap if name == "lap" else scenarios.get(name)
    n = s.t.size
    assert s.name == name
    assert s.f.shape == (n, 3) and s.omega.shape == (n, 3)
    assert s.attitude.shape == (n, 3) and s.speed.shape == (n,) and s.position.shape == (n, 2)
    for arr in (s.t, s.f, s.omega, s.attitude, s.speed, s.position):
        assert np.all(np.isfinite(arr))
    np.testing.assert_allclose(np.diff(s.t), 0.01, rtol=1e-9)
    assert s.t[0] == 0.0
    assert s.dt == pytest.approx(0.01, rel=1e-12)
    assert s.description
    assert "dt" in s.parameters
    assert not s.f.flags.writeable


def test_names_are_the_builtins():
    assert scenarios.names() == ["step", "slalom", "slalom2x", "lane_change", "braking", "lap",
                                 "random"]


# --------------------------------------------------------------------------------------------
# Virtual sensor against hand-derived cases
# --------------------------------------------------------------------------------------------

def test_car_at_rest_feels_minus_g():
    z = np.zeros((4, 3))
    f, omega = eye_point_motion(z, z, z, z, eye_offset=(0.3, -0.4, -1.0))
    np.testing.assert_allclose(f, np.tile([0.0, 0.0, -G], (4, 1)), atol=1e-9)
    np.testing.assert_allclose(omega, 0.0, atol=1e-12)
    t = np.arange(200) * 0.01
    pos = np.tile([12.0, -3.0], (200, 1))
    att = np.tile([0.0, 0.0, 1.2], (200, 1))
    f, omega = eye_point_signals(t, pos, att)
    np.testing.assert_allclose(f, np.tile([0.0, 0.0, -G], (200, 1)), atol=1e-9)
    np.testing.assert_allclose(omega, 0.0, atol=1e-9)


def _circle(radius, speed, direction, t):
    """CoG on a circle driven at constant speed; direction +1 turns right, -1 left."""
    phi = speed * t / radius
    x = radius * np.sin(phi)
    y = direction * radius * (1.0 - np.cos(phi))
    zero = np.zeros_like(t)
    return np.column_stack([x, y]), np.column_stack([zero, zero, direction * phi])


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_sensor_constant_speed_circle(direction):
    radius, speed = 50.0, 20.0
    t = np.arange(0.0, 6.0, 1e-3)
    pos, att = _circle(radius, speed, direction, t)
    inner = t[(t > 1.0) & (t < 5.0)]
    f, omega = eye_point_signals(t, pos, att, eye_offset=(0.0, 0.0, 0.0), t_out=inner)
    # Hand-derived: centripetal V^2/R towards the centre, i.e. to the right in a right turn.
    np.testing.assert_allclose(f[:, 1], direction * speed**2 / radius, rtol=1e-6)
    np.testing.assert_allclose(f[:, 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(f[:, 2], -G, atol=1e-9)
    np.testing.assert_allclose(omega[:, 2], direction * speed / radius, rtol=1e-9)
    np.testing.assert_allclose(omega[:, :2], 0.0, atol=1e-9)
    if direction > 0:
        assert np.all(f[:, 1] > 0) and np.all(omega[:, 2] > 0)


def test_sensor_circle_eye_offset():
    # a_eye = a_cog + omega x (omega x r) = a_cog - w^2 (r_x, r_y, 0) for a yaw rate w.
    radius, speed, r = 40.0, 15.0, np.array([0.1, -0.35, -0.6])
    w = speed / radius
    t = np.arange(0.0, 5.0, 1e-3)
    pos, att = _circle(radius, speed, 1.0, t)
    inner = t[(t > 1.0) & (t < 4.0)]
    f, _ = eye_point_signals(t, pos, att, eye_offset=r, t_out=inner)
    expected = np.array([-w**2 * r[0], speed**2 / radius - w**2 * r[1], -G])
    np.testing.assert_allclose(f, np.tile(expected, (inner.size, 1)), atol=1e-6)


def test_sensor_pure_forward_acceleration():
    a = 2.5
    t = np.arange(0.0, 4.0, 1e-3)
    pos = np.column_stack([3.0 * t + 0.5 * a * t**2, np.zeros_like(t)])
    f, omega = eye_point_signals(t, pos, np.zeros((t.size, 3)))
    # A quintic reproduces the parabola exactly; rounding of ~30 m positions over 1 ms steps
    # (eps * 30 m / dt^2 ~ 1e-8 m/s^2 per sample, amplified by the spline) sets the floor.
    np.testing.assert_allclose(f[:, 0], a, rtol=1e-6)
    np.testing.assert_allclose(f[:, 1:], [[0.0, -G]] * t.size, atol=1e-6)
    np.testing.assert_allclose(omega, 0.0, atol=1e-12)


def test_sensor_splines_match_analytic_derivatives():
    # Invariant: the spline path and the closed-form path through the same frames functions.
    t = np.arange(0.0, 6.0, 1e-3)
    w = np.array([1.3, 0.7, 0.4])
    amp = np.array([0.05, 0.03, 0.8])
    att = amp * np.sin(w * t[:, None])
    rate = amp * w * np.cos(w * t[:, None])
    acc2 = -amp * w**2 * np.sin(w * t[:, None])
    pos = np.column_stack([10 * t + np.sin(t), 2 * np.cos(0.5 * t), 0.1 * np.sin(2 * t)])
    accel = np.column_stack([-np.sin(t), -0.5 * np.cos(0.5 * t), -0.4 * np.sin(2 * t)])
    inner = (t > 0.5) & (t < 5.5)
    f_s, w_s = eye_point_signals(t, pos, att, t_out=t[inner])
    f_a, w_a = eye_point_motion(att[inner], rate[inner], acc2[inner], accel[inner])
    np.testing.assert_allclose(f_s, f_a, atol=1e-7)
    np.testing.assert_allclose(w_s, w_a, atol=1e-9)


def test_sensor_rejects_bad_input():
    t = np.arange(20) * 0.01
    pos = np.zeros((20, 2))
    att = np.zeros((20, 3))
    att[7, 1] = np.nan
    with pytest.raises(InputDataError, match=r"'attitude'.*row 7"):
        eye_point_signals(t, pos, att)
    t_bad = t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(InputDataError, match=r"'t'.*row 5"):
        eye_point_signals(t_bad, pos, np.zeros((20, 3)))
    with pytest.raises(ConfigError, match="t_out"):
        eye_point_signals(t, pos, np.zeros((20, 3)), t_out=[1.0])


# --------------------------------------------------------------------------------------------
# Maneuvers
# --------------------------------------------------------------------------------------------

def test_step_is_exact():
    s = scenarios.get("step")
    a = np.where((s.t >= 1.0 - 1e-9) & (s.t < 9.0 - 1e-9), 2.0, 0.0)
    np.testing.assert_allclose(s.f[:, 0], a, atol=1e-12)
    np.testing.assert_allclose(s.f[:, 1:], [[0.0, -G]] * s.n, atol=1e-12)
    np.testing.assert_allclose(s.omega, 0.0, atol=1e-15)
    assert s.duration == pytest.approx(15.0, abs=1e-9)
    np.testing.assert_allclose(s.speed[-1], 2.0 * 8.0, rtol=1e-12)  # v = a * hold


def test_step_rise_time_is_smooth_and_keeps_the_area():
    s = scenarios.get("step", rise_time=0.5)
    assert np.max(np.abs(np.diff(s.f[:, 0]))) < 2.0 * math.pi / 2 / 0.5 * s.dt * 1.01
    # Cosine rise and fall of equal length keep the speed gain a * hold.
    np.testing.assert_allclose(s.speed[-1], 2.0 * 8.0, rtol=1e-12)


def test_braking_hold_phase_and_standstill():
    s = scenarios.get("braking")
    p = s.parameters
    theta = math.radians(1.5) * (-8.0) / G
    # In the constant phase the body is pitched and still: f = Ry(theta)^T (a_x, 0, -g).
    expected_fx = -8.0 * math.cos(theta) + G * math.sin(theta)
    expected_fz = -8.0 * math.sin(theta) - G * math.cos(theta)
    mid = np.argmin(np.abs(s.t - 0.5 * (2.0 + math.pi * 8 / 40 + p["stop_time"])))
    np.testing.assert_allclose(s.f[mid, 0], expected_fx, rtol=1e-9)
    np.testing.assert_allclose(s.f[mid, 2], expected_fz, rtol=1e-9)
    np.testing.assert_allclose(s.attitude[mid, 1], theta, rtol=1e-12)
    rest = s.t > p["stop_time"] + 1e-9
    np.testing.assert_allclose(s.speed[rest], 0.0, atol=1e-12)
    np.testing.assert_allclose(s.f[rest], [[0.0, 0.0, -G]] * int(rest.sum()), atol=1e-9)
    # Distance is the integral of speed (trapezoid on 10 ms samples).
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (s.speed[1:] + s.speed[:-1]) * s.dt)])
    np.testing.assert_allclose(s.position[:, 0], travelled, atol=2e-3)
    # Independent check of the closed-form distance: with v(t) = integral of |a| from t to the
    # stop, the stopping distance is the integral of |a(s)| s over the braking time s.
    t_on, t_off = math.pi * 8 / 40, math.pi * 8 / 20
    t_brake = p["stop_time"] - 2.0
    u = np.linspace(0.0, t_brake, 400001)
    dec = np.where(u < t_on, 4.0 * (1 - np.cos(math.pi * u / t_on)), 8.0)
    tail = u > t_brake - t_off
    dec[tail] = 4.0 * (1 + np.cos(math.pi * (u[tail] - (t_brake - t_off)) / t_off))
    dist = np.sum(0.5 * (dec[1:] * u[1:] + dec[:-1] * u[:-1]) * np.diff(u))
    assert p["stopping_distance"] == pytest.approx(dist, rel=1e-6)
    assert np.sum(0.5 * (dec[1:] + dec[:-1]) * np.diff(u)) == pytest.approx(100 / 3.6, rel=1e-6)


def test_slalom_peak_matches_amplitude_formula():
    s = scenarios.get("slalom", eye_offset=(0.0, 0.0, 0.0), roll_gradient_deg_per_g=0.0)
    v, spacing = 60 / 3.6, 18.0
    amplitude = 4.0 / (math.pi * v / spacing) ** 2  # hand: A (pi V / s)^2 = 4 m/s^2
    assert s.parameters["amplitude"] == pytest.approx(amplitude, rel=1e-12)
    assert np.max(np.abs(s.position[:, 1])) == pytest.approx(amplitude, rel=2e-3)
    peak = np.max(np.abs(s.f[:, 1]))
    assert peak == pytest.approx(amplitude * (math.pi * v / spacing) ** 2, rel=0.02)


def test_slalom2x_is_twice_slalom():
    one, two = scenarios.get("slalom"), scenarios.get("slalom2x")
    assert two.parameters["amplitude"] == pytest.approx(2 * one.parameters["amplitude"], rel=1e-12)
    assert np.max(np.abs(two.f[:, 1])) == pytest.approx(2 * np.max(np.abs(one.f[:, 1])), rel=0.02)
    assert np.max(np.abs(two.omega[:, 2])) == pytest.approx(2 * np.max(np.abs(one.omega[:, 2])), rel=0.02)


def test_slalom_roll_is_outwards():
    s = scenarios.get("slalom")
    right = s.f[:, 1] > 2.0  # pushed to the left door: turning right
    assert np.all(s.attitude[right, 0] < 0)


def test_lane_change_reaches_offset():
    s = scenarios.get("lane_change")
    y = s.position[:, 1]
    assert np.min(y) == pytest.approx(-3.5, abs=1e-9)
    np.testing.assert_allclose(y[[0, -1]], 0.0, atol=1e-12)
    assert s.parameters["sections"] == [15.0, 30.0, 25.0, 25.0, 15.0]
    # A 1.8 m wide car stays inside the ISO 3888-1 lanes (widths 1.1 w + 0.25, 1.2 w + 0.25,
    # 1.3 w + 0.25 m for lanes 1, 3, 5): its centre may stray (width - w) / 2 from the lane's.
    w = 1.8
    x = s.position[:, 0] - s.parameters["course_start_x"]
    for lo, hi, centre, width in ((0, 15, 0.0, 1.1 * w + 0.25), (45, 70, -3.5, 1.2 * w + 0.25),
                                  (95, 110, 0.0, 1.3 * w + 0.25)):
        inside = (x >= lo) & (x <= hi)
        assert np.max(np.abs(y[inside] - centre)) <= (width - w) / 2
    assert s.speed.min() == pytest.approx(80 / 3.6, rel=1e-9)


# --------------------------------------------------------------------------------------------
# The lap
# --------------------------------------------------------------------------------------------

def test_track_closes_and_has_the_right_length():
    track = gp_circuit()
    gap, heading = track.closure_error()
    assert gap < 0.05 and abs(heading) < 1e-3
    assert 4400.0 <= track.total_length <= 4600.0
    s = np.linspace(0.0, track.total_length, 200001)
    kappa = track.curvature(s)
    assert np.min(1.0 / np.abs(kappa[kappa != 0])) < 30.0
    assert kappa.min() < 0 < kappa.max()
    # Curvature is continuous (clothoids): no step changes it by more than the steepest
    # clothoid's rate times the step.
    steepest = np.max(np.abs(track.curvature_rate(s)))
    assert np.max(np.abs(np.diff(kappa))) <= steepest * (s[1] - s[0]) * (1 + 1e-9)


def test_lap_closes(lap):
    gap = np.hypot(*(lap.position[-1] - lap.position[0]))
    assert gap < lap.speed[-1] * lap.dt + 0.5
    assert lap.attitude[-1, 2] - lap.attitude[0, 2] == pytest.approx(2 * math.pi, abs=0.05)
    assert lap.parameters["track_length"] == pytest.approx(gp_circuit().total_length, rel=1e-12)


def test_lap_signals_make_sense(lap):
    mu = lap.parameters["mu"]
    assert np.max(np.abs(lap.f[:, 1])) <= mu * G * 1.05
    assert np.min(lap.f[:, 0]) < -7.0
    assert np.max(lap.speed) <= 250 / 3.6
    assert 100.0 <= lap.parameters["lap_time"] <= 135.0
    right = lap.omega[:, 2] > 0.2
    left = lap.omega[:, 2] < -0.2
    assert _runs(right) * lap.dt > 2.0 and _runs(left) * lap.dt > 2.0
    # Sustained right turns press the driver to the left door: f_y > 0 (vehicle y right).
    assert np.all(lap.f[right, 1] > 0) and np.all(lap.f[left, 1] < 0)
    # Roll outwards (left side down, roll < 0) in right turns.
    assert np.all(lap.attitude[right & (lap.f[:, 1] > 5.0), 0] < 0)
    np.testing.assert_allclose(np.median(lap.f[:, 2]), -G, atol=0.3)


def test_lap_is_cached(lap):
    assert scenarios.get("lap") is lap


def test_body_modes_match_lsim():
    from scipy.signal import lsim

    t = np.arange(4000) * 0.005
    accel = np.column_stack([3 * np.sin(t) + 2.0 * (t > 8), 5 * np.cos(0.7 * t)])
    roll, pitch = body_attitude(t, accel)
    roll_qs, pitch_qs = quasi_static_attitude(accel)
    for out, target, freq in ((roll, roll_qs, HATCHBACK.roll_frequency),
                              (pitch, pitch_qs, HATCHBACK.pitch_frequency)):
        w = 2 * math.pi * freq
        _, ref, _ = lsim(([w * w], [1.0, 2 * HATCHBACK.body_damping * w, w * w]), target, t)
        late = t > 5.0  # lsim starts from zero, body_attitude from rest at the first target
        np.testing.assert_allclose(out[late], ref[late], atol=1e-10)
    # Steady state: the gradient's angle, roll outwards.
    flat = np.tile([0.0, 4.0], (4000, 1))
    roll, _ = body_attitude(t, flat)
    np.testing.assert_allclose(roll[-1], -math.radians(4.0) * 4.0 / G, rtol=1e-9)


def test_magic_formula_slope_and_peak():
    fz = 4000.0
    alpha = np.linspace(0.0, 0.6, 60001)
    force = magic_formula(alpha, fz, 1.0 * fz, 21.9, 1.35)
    slope = (magic_formula(1e-7, fz, fz, 21.9, 1.35) - magic_formula(-1e-7, fz, fz, 21.9, 1.35)) / 2e-7
    assert slope == pytest.approx(21.9 * fz, rel=1e-6)
    assert force.max() == pytest.approx(fz, rel=1e-6)
    assert alpha[np.argmax(force)] == pytest.approx(math.tan(math.pi / 2.7) / (21.9 / 1.35), rel=1e-3)


def test_build_track_checks_angles():
    with pytest.raises(ConfigError, match="layout"):
        build_track([Straight(None), Corner(180.0, 50.0), Straight(None), Corner(90.0, 50.0)])


def test_build_track_closes_a_rectangle():
    layout = [Straight(None), Corner(90, 30), Straight(None), Corner(90, 30), Straight(200.0),
              Corner(90, 30), Straight(150.0), Corner(90, 30)]
    track = build_track(layout)
    gap, heading = track.closure_error()
    assert gap < 1e-9 and abs(heading) < 1e-12
    # By symmetry the solved straights equal the opposite given ones.
    straights = track.length[(track.k0 == 0) & (track.k1 == 0)]
    np.testing.assert_allclose(sorted(straights), [150.0, 150.0, 200.0, 200.0], rtol=1e-9)


# --------------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------------

def test_get_unknown_name_lists_builtins():
    with pytest.raises(ConfigError, match=r"scenario.*'nope'.*'slalom'.*'lap'"):
        scenarios.get("nope")


def test_get_unknown_override_lists_allowed():
    with pytest.raises(ConfigError, match=r"slalom\.speeed.*speed, spacing"):
        scenarios.get("slalom", speeed=10.0)


@pytest.mark.parametrize("name, key, value", [
    ("slalom", "speed", -1.0), ("step", "dt", 0.0), ("braking", "deceleration", 30.0),
    ("lane_change", "sections", (15, 30, 25)), ("lap", "mu", 3.0), ("step", "eye_offset", (0, 1)),
    ("braking", "initial_speed", 1.0), ("slalom2x", "cones", 2),
])
def test_get_invalid_value_names_field(name, key, value):
    with pytest.raises(ConfigError, match=f"{name}.{key}"):
        scenarios.get(name, **{key: value})


def test_get_overrides_apply():
    s = scenarios.get("step", amplitude=-1.0, initial_speed=10.0, dt=0.02)
    assert s.dt == pytest.approx(0.02, rel=1e-12)
    assert s.f[:, 0].min() == pytest.approx(-1.0, abs=1e-12)


def test_load_name_and_file(tmp_path):
    assert scenarios.load("step").name == "step"
    path = write_recording(scenarios.get("step"), tmp_path / "rec.csv")
    assert scenarios.load(str(path)).n == 1501
    with pytest.raises(ConfigError, match="scenario"):
        scenarios.load(tmp_path / "missing.csv")


# --------------------------------------------------------------------------------------------
# Scenario validation, resample, slice
# --------------------------------------------------------------------------------------------

def _simple(n=50, dt=0.01):
    t = np.arange(n) * dt
    f = np.column_stack([np.sin(t), t, np.full(n, -G)])
    omega = np.column_stack([t, -t, 2 * t])
    return t, f, omega


def test_scenario_validation_names_field_and_row():
    t, f, omega = _simple()
    bad = f.copy()
    bad[3, 1] = np.inf
    with pytest.raises(InputDataError, match=r"'f'.*row 3"):
        Scenario("x", t, bad, omega)
    with pytest.raises(InputDataError, match=r"'omega'.*shape"):
        Scenario("x", t, f, omega[:, :2])
    # a game's reset gives one-sample spikes of thousands of m/s^2: the classical washout drove
    # the emulated legs into their end stops (13 events) and the NMPC failed for the rest of
    # the drive on one of 1e5 m/s^2
    spike = f.copy()
    spike[4, 0] = 1e5
    with pytest.raises(InputDataError, match=r"'f', row 4 exceeds 50 m/s\^2"):
        Scenario("x", t, spike, omega)
    spin = omega.copy()
    spin[6, 2] = -10.5
    with pytest.raises(InputDataError, match=r"'omega', row 6 exceeds 10 rad/s"):
        Scenario("x", t, f, spin)
    at_bound = f.copy()
    at_bound[4, 0] = 50.0
    Scenario("x", t, at_bound, omega)
    t2 = t.copy()
    t2[10] = t2[9]
    with pytest.raises(InputDataError, match=r"'t'.*row 10"):
        Scenario("x", t2, f, omega)
    t3 = t.copy()
    t3[20:] += 0.003
    with pytest.raises(InputDataError, match=r"'t'.*row 20.*uniform"):
        Scenario("x", t3, f, omega)
    with pytest.raises(InputDataError, match=r"'speed'.*row 4"):
        Scenario("x", t, f, omega, speed=np.where(np.arange(50) == 4, np.nan, 1.0))
    with pytest.raises(ConfigError, match="parameters"):
        Scenario("x", t, f, omega, parameters={"a": object()})


def test_resample_is_linear_interpolation():
    t, f, omega = _simple(101, 0.01)
    s = Scenario("x", t, f, omega, speed=3 * t)
    fine = s.resample(0.0025)
    np.testing.assert_allclose(fine.t[-1], 1.0, atol=1e-12)
    np.testing.assert_allclose(fine.dt, 0.0025, rtol=1e-12)
    # Linear channels stay exact; the sine is the linear interpolant of its samples.
    np.testing.assert_allclose(fine.f[:, 1], fine.t, atol=1e-12)
    np.testing.assert_allclose(fine.speed, 3 * fine.t, atol=1e-12)
    np.testing.assert_allclose(fine.f[:, 0], np.interp(fine.t, t, f[:, 0]), atol=1e-12)
    coarse = s.resample(0.02)
    np.testing.assert_allclose(coarse.f, f[::2], atol=1e-12)
    np.testing.assert_allclose(coarse.omega, omega[::2], atol=1e-12)


@pytest.mark.parametrize("dt", [0.0, -0.01, 1e-6, 5.0, float("nan"), "fast"])
def test_resample_refuses_nonsense(dt):
    t, f, omega = _simple()
    with pytest.raises(ConfigError, match="dt"):
        Scenario("x", t, f, omega).resample(dt)


def test_slice():
    t, f, omega = _simple()
    s = Scenario("x", t, f, omega).slice(0.1, 0.2)
    np.testing.assert_allclose(s.t, t[10:21], atol=1e-15)
    np.testing.assert_allclose(s.f, f[10:21], atol=1e-15)
    with pytest.raises(ConfigError):
        Scenario("x", t, f, omega).slice(0.2, 0.1)
    with pytest.raises(ConfigError):
        Scenario("x", t, f, omega).slice(0.101, 0.105)


# --------------------------------------------------------------------------------------------
# Recordings
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("name", ["slalom", "braking"])
def test_recording_round_trip(tmp_path, suffix, name):
    s = scenarios.get(name)
    back = read_recording(write_recording(s, tmp_path / f"r{suffix}"))
    for field in ("t", "f", "omega", "attitude", "speed", "position"):
        np.testing.assert_allclose(getattr(back, field), getattr(s, field), rtol=0, atol=1e-12)
    if suffix == ".parquet":
        assert back.name == s.name and back.parameters == s.parameters
    else:
        assert back.name == "r"


def _frame(n=40):
    t = np.arange(n) * 0.01
    return pd.DataFrame({
        "time_s": t, "f_x_mps2": np.sin(t), "f_y_mps2": np.cos(t), "f_z_mps2": np.full(n, -G),
        "omega_x_radps": 0.1 * t, "omega_y_radps": 0.0 * t, "omega_z_radps": 0.2 * t,
    })


def _write(tmp_path, frame, name="bad.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def _missing(df):
    return df.drop(columns=["omega_z_radps"])


def _text(df):
    df = df.astype({"f_y_mps2": object})
    df.loc[5, "f_y_mps2"] = "abc"
    return df


def _nan(df):
    df.loc[7, "f_x_mps2"] = np.nan
    return df


def _inf(df):
    df.loc[8, "omega_y_radps"] = np.inf
    return df


def _backwards(df):
    df.loc[4, "time_s"] = df.loc[3, "time_s"]
    return df


def _irregular(df):
    df.loc[6:, "time_s"] += 0.004
    return df


def _big_f(df):
    df.loc[2, "f_z_mps2"] = -60.0
    return df


def _big_omega(df):
    df.loc[3, "omega_x_radps"] = 12.0
    return df


def _short(df):
    return df.iloc[:5]


def _partial_attitude(df):
    df["roll_rad"] = 0.0
    return df


@pytest.mark.parametrize("spoil, column, row", [
    (_missing, "omega_z_radps", "row 0"),
    (_text, "f_y_mps2", "row 5"),
    (_nan, "f_x_mps2", "row 7"),
    (_inf, "omega_y_radps", "row 8"),
    (_backwards, "time_s", "row 4"),
    (_irregular, "time_s", "row 6"),
    (_big_f, "f_z_mps2", "row 2"),
    (_big_omega, "omega_x_radps", "row 3"),
    (_short, "time_s", "rows"),
    (_partial_attitude, "pitch_rad", "row 0"),
])
def test_bad_recordings(tmp_path, spoil, column, row):
    path = _write(tmp_path, spoil(_frame()))
    with pytest.raises(InputDataError) as info:
        read_recording(path)
    message = str(info.value)
    assert column in message and row in message and "bad.csv" in message


def test_irregular_recording_tells_about_dt_and_resamples(tmp_path):
    path = _write(tmp_path, _irregular(_frame()))
    with pytest.raises(InputDataError, match="dt="):
        read_recording(path)
    s = read_recording(path, dt=0.01)
    np.testing.assert_allclose(np.diff(s.t), 0.01, rtol=1e-9)
    raw = _irregular(_frame())
    np.testing.assert_allclose(s.f[:, 0], np.interp(s.t, raw["time_s"], raw["f_x_mps2"]), atol=1e-12)


def test_unknown_columns_warn(tmp_path):
    df = _frame()
    df["temperature_C"] = 20.0
    with pytest.warns(UserWarning, match="temperature_C"):
        s = read_recording(_write(tmp_path, df, "extra.csv"))
    assert s.n == 40


def test_recording_parquet_bad_value(tmp_path):
    df = _nan(_frame())
    path = tmp_path / "bad.parquet"
    df.to_parquet(path, index=False)
    with pytest.raises(InputDataError, match=r"f_x_mps2.*row 7"):
        read_recording(path)


def test_figures(tmp_path, lap):
    from motioncue.scenarios.figures import make_lap_figures

    written = make_lap_figures(tmp_path, dpi=40)
    assert [p.name for p in written] == ["lap_track.png", "lap_signals.png"]
    assert all(p.stat().st_size > 1000 for p in written)


# --------------------------------------------------------------------------------------------
# Random drives
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def drives():
    """Three short random drives (the registry caches them)."""
    return {seed: scenarios.get("random", seed=seed, duration=40.0) for seed in (1, 2, 3)}


def test_random_is_reproducible_per_seed(drives):
    again = scenarios.get("random", seed=2, duration=40.0)
    # A fresh build (not the cached object) must give the same numbers bit for bit.
    from motioncue.scenarios.random_drive import _drive_cached

    _drive_cached.cache_clear()
    fresh = scenarios.get("random", seed=2, duration=40.0)
    assert fresh is not drives[2]
    np.testing.assert_array_equal(fresh.f, drives[2].f)
    np.testing.assert_array_equal(fresh.omega, drives[2].omega)
    np.testing.assert_array_equal(again.f, drives[2].f)


def test_random_differs_across_seeds(drives):
    for a, b in ((1, 2), (2, 3), (1, 3)):
        diff = np.sqrt(np.mean((drives[a].f - drives[b].f) ** 2))
        assert diff > 0.5, (a, b, diff)  # m/s^2: different drives, not a shifted copy
        assert drives[a].parameters["segments"] != drives[b].parameters["segments"]


def test_random_shape_duration_and_rest(drives):
    for s in drives.values():
        assert s.name == "random"
        np.testing.assert_allclose(np.diff(s.t), 0.01, rtol=1e-9)
        assert s.duration == pytest.approx(40.0, abs=1e-9)
        for arr in (s.f, s.omega, s.attitude, s.speed, s.position):
            assert np.all(np.isfinite(arr))
        # At rest at both ends: f = (0, 0, -g), omega = 0 (START_REST, END_REST).
        from motioncue.scenarios.random_drive import END_REST, START_REST

        start = s.t < START_REST - 0.2
        np.testing.assert_allclose(s.f[start], np.tile([0.0, 0.0, -G], (start.sum(), 1)), atol=1e-6)
        np.testing.assert_allclose(s.omega[start], 0.0, atol=1e-6)
        np.testing.assert_allclose(s.speed[start], 0.0, atol=1e-6)
        # At the end the body's pitch mode (1.8 Hz, damping 0.7) still rings down after the stop.
        end = s.t > s.t[-1] - END_REST + 1.0
        np.testing.assert_allclose(s.f[end], np.tile([0.0, 0.0, -G], (end.sum(), 1)), atol=1e-2)
        np.testing.assert_allclose(s.speed[end], 0.0, atol=1e-3)
        assert s.speed.max() > 10.0  # it does drive


def test_random_signs_follow_the_frames(drives):
    """A right turn (yaw rate > 0) pushes the driver left, i.e. specific force f_y > 0 (the
    lateral acceleration v r to the right); braking gives f_x < 0, launching f_x > 0."""
    for s in drives.values():
        accel = np.gradient(s.speed, s.dt)
        lateral = s.speed * s.omega[:, 2]  # v r [m/s^2], > 0 to the right
        turn = np.abs(lateral) > 2.0
        assert turn.sum() > 50
        assert np.all(np.sign(s.f[turn, 1]) == np.sign(lateral[turn]))
        # f_y tracks v r within the roll and eye-offset terms (a few tenths of m/s^2).
        np.testing.assert_allclose(s.f[turn, 1], lateral[turn], atol=1.0)
        braking, launching = accel < -2.0, accel > 2.0
        assert braking.sum() > 20 and launching.sum() > 20
        assert np.all(s.f[braking, 0] < 0.0) and np.all(s.f[launching, 0] > 0.0)
        np.testing.assert_allclose(s.f[braking | launching, 0], accel[braking | launching], atol=1.0)


def test_random_stays_within_the_friction_plan(drives):
    """The driver uses at most ``grip`` (0.8) of mu = 1 on the plan: horizontal acceleration
    below 0.8 g plus the lag's and the eye offset's small excess."""
    for s in drives.values():
        horizontal = np.hypot(s.f[:, 0], s.f[:, 1])
        assert horizontal.max() < 0.8 * G * 1.1
        assert s.speed.max() <= 130.0 / 3.6 * (1 + 1e-6)


def test_random_roads_have_every_kind_of_piece():
    from motioncue.scenarios.random_drive import random_road

    angles, kinds = [], set()
    for seed in range(10):
        track, limit, segments = random_road(np.random.default_rng(seed), 2000.0, 30.0)
        assert track.total_length >= 2000.0
        assert all(0.0 < cap <= 30.0 for _, _, cap in limit)
        kinds |= {seg["kind"] for seg in segments}
        angles += [seg["angle_deg"] for seg in segments if seg["kind"] == "corner"]
    assert kinds == {"straight", "corner", "lane_change"}
    assert min(angles) < 0.0 < max(angles)


@pytest.mark.parametrize("key, value", [("seed", -1), ("seed", 1.5), ("duration", 5.0),
                                        ("grip", 1.2), ("mu", 0.1), ("max_speed_kmh", 10.0)])
def test_random_rejects_bad_parameters(key, value):
    with pytest.raises(ConfigError, match=f"random.{key}"):
        scenarios.get("random", **{key: value})

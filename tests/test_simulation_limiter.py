"""The final command limiter in the offline loop: what an MCA asks beyond the platform never
reaches the emulator's end stops, and a command within the limits passes untouched."""

import numpy as np
import pytest

from motioncue.cueing import make
from motioncue.errors import ConfigError
from motioncue.limiter import LimiterConfig, PoseLimiter, limiter_bounds
from motioncue.platform import StewartPlatform
from motioncue.protocol import PlatformCommand
from motioncue.scenarios import Scenario
from motioncue.simulation import simulate

G = 9.81
DT = 0.01


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def box(t, a, b, value):
    return np.where((t >= a) & (t < b), value, 0.0)


def tumble():
    """A car that rolls over and pitches: 6 rad/s of roll for 5 s, -4 rad/s of pitch for 3 s,
    0.8 g sideways. Far beyond any platform: the classical washout's high-passed rotation
    alone asks for tens of degrees."""
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    f = np.column_stack([0 * t, box(t, 2, 7, 8.0), np.full_like(t, -G)])
    omega = np.column_stack([box(t, 2, 7, 6.0), box(t, 3, 6, -4.0), 0 * t])
    return Scenario("tumble", t, f, omega)


@pytest.fixture(scope="module")
def tumbles(platform):
    scenario = tumble()
    return {limited: simulate(scenario, make("classical", platform=platform), platform,
                              limiter=LimiterConfig() if limited else None)
            for limited in (True, False)}


def test_the_classical_washout_on_a_tumble_never_reaches_an_end_stop(platform, tumbles):
    """Reported defect: the filter washouts were commanded into the leg ends (3 end stops and
    446 clamped set-points here). With the server's limiter in the loop the emulator never clamps a
    set-point or hits an end stop, the legs stay inside the limiter's range (up to half its
    margin of servo overshoot), and every changed command is a ``command_limited`` event."""
    counts = tumbles[True].event_counts()
    assert counts.get("end_stop", 0) == 0
    assert counts.get("setpoint_clamped", 0) == 0
    assert counts.get("command_limited", 0) > 0
    lo, hi, _, _ = limiter_bounds(platform, LimiterConfig())
    half = 0.5 * LimiterConfig().leg_margin
    legs = tumbles[True].legs
    assert legs.min() >= lo - half and legs.max() <= hi + half


def test_without_the_limiter_the_same_tumble_reaches_the_end_stops(tumbles):
    """The drive does test the limiter: the MCA's own commands leave the stroke."""
    counts = tumbles[False].event_counts()
    assert counts.get("end_stop", 0) > 0 and counts.get("setpoint_clamped", 0) > 0
    assert "command_limited" not in counts


def test_the_limited_result_records_what_the_mca_asked_for(platform, tumbles):
    """``cmd_*`` stay the MCA's own commands (the same with or without the limiter, the
    classical washout being open loop); each event names the leg length that was asked."""
    np.testing.assert_allclose(tumbles[True].cmd_pose, tumbles[False].cmd_pose, rtol=0, atol=1e-12)
    ev = next(e for e in tumbles[True].events if e.kind == "command_limited")
    k = int(round(ev.t / DT))
    asked = np.asarray(platform.leg_lengths(tumbles[True].cmd_pose[k]))
    assert ev.value == pytest.approx(asked[ev.leg], abs=1e-12)
    assert tumbles[True].metadata["limiter"] == {"leg_margin": 0.01, "velocity_fraction": 0.95,
                                                "acceleration_fraction": 0.95}
    assert tumbles[False].metadata["limiter"] is None


def test_a_drive_within_the_limits_is_bit_for_bit_the_same_with_the_limiter(platform):
    t = np.arange(0.0, 6.0, DT)
    f = np.column_stack([0.6 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.sin(2 * np.pi * 0.7 * t), np.full_like(t, -G)])
    scenario = Scenario("gentle", t, f, np.zeros((t.size, 3)))
    a = simulate(scenario, make("classical", platform=platform), platform, limiter=LimiterConfig())
    b = simulate(scenario, make("classical", platform=platform), platform)
    assert a.events == [] and b.events == []
    np.testing.assert_array_equal(a.legs, b.legs)
    np.testing.assert_array_equal(a.perceived, b.perceived)


def test_a_wrong_limiter_is_refused_by_name(platform):
    t = np.arange(0.0, 1.0, DT)
    scenario = Scenario("still", t, np.tile([0.0, 0.0, -G], (t.size, 1)), np.zeros((t.size, 3)))
    with pytest.raises(ConfigError, match="limiter"):
        simulate(scenario, make("null", platform=platform), platform, limiter=True)
    with pytest.raises(ConfigError, match="limiter.acceleration_fraction"):
        LimiterConfig(acceleration_fraction=1.5)


# ------------------------------------------------------------------------ PoseLimiter itself
def test_a_command_within_the_limits_passes_as_the_same_object(platform):
    lim = PoseLimiter(platform, LimiterConfig(), DT)
    lim.reset(np.zeros(6))
    cmd = PlatformCommand(pose=np.array([0.001, 0, 0, 0, 0, 0]), pose_rate=np.array([0.05, 0, 0, 0, 0, 0]))
    out, legs, limited = lim.apply(cmd)
    assert out is cmd and not limited and not lim.changed.any()
    np.testing.assert_allclose(legs, platform.leg_lengths(cmd.pose), rtol=0, atol=1e-15)


def test_a_jump_is_limited_and_the_sent_pose_has_the_sent_legs(platform):
    """A 0.3 m jump of surge: the set-points move at most ``a_max dt^2`` in the first sample,
    and the pose sent is the forward kinematics of those legs (round trip to 1e-9 m)."""
    cfg = LimiterConfig()
    lo, hi, v_max, a_max = limiter_bounds(platform, cfg)
    lim = PoseLimiter(platform, cfg, DT)
    lim.reset(np.zeros(6))
    l0 = np.asarray(platform.leg_lengths(np.zeros(6)))
    out, legs, limited = lim.apply(PlatformCommand.hold(np.array([0.3, 0, 0, 0, 0, 0])))
    assert limited and lim.changed.any()
    assert np.max(np.abs(legs - l0)) <= a_max * DT**2 * (1 + 1e-9)
    np.testing.assert_allclose(platform.leg_lengths(out.pose), legs, rtol=0, atol=1e-9)
    # the feed-forward is the set-points' own motion: no leg faster than the limiter's speed
    _, rate, accel = platform.leg_motion(out.pose, out.pose_rate, out.pose_accel)
    assert np.max(np.abs(rate)) <= v_max and np.max(np.abs(accel)) <= a_max * (1 + 1e-6)


def test_a_feedforward_beyond_the_limits_is_scaled_into_them(platform):
    """The pose is reachable in one sample, but the rate the command feeds forward would
    drive every leg at about 2 m/s (three times the leg speed limit), and its acceleration
    would take them past the acceleration limit: the pose is kept, the rate scaled down to
    the limiter's speed (the fastest leg exactly at it) and the acceleration into its limit."""
    cfg = LimiterConfig()
    _, _, v_max, a_max = limiter_bounds(platform, cfg)
    lim = PoseLimiter(platform, cfg, DT)
    lim.reset(np.zeros(6))
    cmd = PlatformCommand(pose=np.zeros(6), pose_rate=np.array([0.0, 0, 2.0, 0, 0, 0]),
                          pose_accel=np.array([0.0, 0, 30.0, 0, 0, 0]))
    out, legs, limited = lim.apply(cmd)
    assert limited and out is not cmd and lim.changed.all()
    np.testing.assert_array_equal(out.pose, cmd.pose)
    _, rate, accel = platform.leg_motion(out.pose, out.pose_rate, out.pose_accel)
    assert np.max(np.abs(rate)) == pytest.approx(v_max, rel=1e-12)
    assert np.max(np.abs(accel)) == pytest.approx(a_max, rel=1e-9)
    # scaled, not turned: still pure heave
    np.testing.assert_allclose(out.pose_rate[[0, 1, 3, 4, 5]], 0.0, atol=1e-15)
    np.testing.assert_allclose(out.pose_accel[[0, 1, 3, 4, 5]], 0.0, atol=1e-15)


def test_a_non_finite_pose_holds_the_legs(platform):
    lim = PoseLimiter(platform, LimiterConfig(), DT)
    lim.reset(np.zeros(6))
    out, legs, limited = lim.apply(PlatformCommand.hold(np.array([np.nan, 0, 0, 0, 0, 0])))
    assert limited
    np.testing.assert_allclose(legs, platform.leg_lengths(np.zeros(6)), rtol=0, atol=1e-12)
    assert np.all(np.isfinite(out.pose)) and np.all(np.isfinite(out.pose_rate))

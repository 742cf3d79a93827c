"""Vehicle motion the platform cannot follow (``make("nmpc")`` as a user gets it).

A car that rolls over in a game turns at 3 rad/s for a second (172 deg). The NMPC's rate band
used to be ``omega_ref +- L`` around the scaled vehicle rate (``Constraints.rotation_excess``),
so it asked the platform to roll at no less than 1.5 - 0.06 rad/s: the plan traded that soft row
against the soft leg rows, planned a roll of 154-189 deg with legs 0.13 m past their limit, and
the platform rolled at 76 deg/s into the end stop (10 end-stop, 62 speed-limit and 168
acceleration-limit events of the emulator, 1711 samples on the fallback plan).

A car that spins (4 rad/s of yaw and 5 m/s^2 of braking from one sample to the next): the plan
bounds the DOF accelerations, not the legs', and the first commands asked the legs for up to
23 m/s^2 against the servo's 8.5 (25 acceleration-limit events at the onset and the end)."""

import numpy as np
import pytest

from motioncue import simulate
from motioncue.cueing import make
from motioncue.platform import StewartPlatform
from motioncue.scenarios.scenario import Scenario

pytestmark = [pytest.mark.acados, pytest.mark.slow]

DT = 0.01


def _drive(name, duration, rate_axis, rate, start=2.0, length=1.0, surge=0.0):
    t = np.arange(int(round(duration / DT)) + 1) * DT
    f = np.tile([0.0, 0.0, -9.81], (t.size, 1))
    omega = np.zeros((t.size, 3))
    on = (t >= start) & (t < start + length)
    omega[on, rate_axis] = rate
    f[on, 0] = surge
    return Scenario(name, t, f, omega)


@pytest.fixture(scope="module", params=[(0, 3.0), (1, -3.0)], ids=["roll", "pitch"])
def run(request):
    axis, rate = request.param
    platform = StewartPlatform.preset("davsi")
    mca = make("nmpc", platform=platform, dt=DT)
    return simulate(_drive("rollover", 8.0, axis, rate), mca, platform), mca


def test_a_rollover_keeps_the_legs_in_their_planned_range(run):
    result, mca = run
    margin = mca.config.constraints.leg_margin
    lo, hi = result.leg_range
    assert result.legs.min() >= lo + 0.5 * margin
    assert result.legs.max() <= hi - 0.5 * margin
    kinds = {e.kind for e in result.events}
    assert not kinds & {"end_stop", "velocity_limit"}, result.events[:5]


def test_a_rollover_is_washed_out_without_solver_failures(run):
    result, mca = run
    assert result.diagnostics["solver_failures"][-1] == 0
    attitude = np.degrees(result.pose[:, 3:5])
    # wherever the plan turned the platform, it is back near neutral 4 s after the rotation
    assert np.abs(attitude[result.t >= 7.0]).max() < 1.0


@pytest.fixture(scope="module")
def spin():
    platform = StewartPlatform.preset("davsi")
    mca = make("nmpc", platform=platform, dt=DT)
    drive = _drive("spin", 16.0, 2, 4.0, length=12.0, surge=-5.0)
    return simulate(drive, mca, platform), platform


def test_a_spin_asks_no_leg_for_more_acceleration_than_the_servo_has(spin):
    result, platform = spin
    assert not result.events, result.events[:5]
    from motioncue.cueing.nmpc.controller import LEG_ACCEL_SHARE

    _, _, cmd = platform.leg_motion(result.cmd_pose, result.cmd_rate, result.cmd_accel)
    a_max = platform.limits.leg_acceleration_max
    assert np.abs(cmd).max() <= LEG_ACCEL_SHARE * a_max * (1 + 1e-9)
    assert result.diagnostics["accel_limited"][-1] > 0     # the onset needed it
    lo, hi = result.leg_range
    assert lo < result.legs.min() and result.legs.max() < hi


def test_the_leg_acceleration_check_against_the_exact_leg_motion():
    """Random states, some far beyond any drive: the command's leg accelerations never exceed
    the cap, and a command within it passes unchanged (the cheap bound in front of the exact
    check never lets one through that the exact check would scale)."""
    from motioncue.cueing.nmpc.controller import LEG_ACCEL_SHARE

    platform = StewartPlatform.preset("davsi")
    mca = make("nmpc", platform=platform, dt=DT)
    cap = LEG_ACCEL_SHARE * platform.limits.leg_acceleration_max
    rng = np.random.default_rng(7)
    scaled = 0
    for _ in range(3000):
        pose = rng.normal(0.0, [0.05, 0.05, 0.03, 0.1, 0.1, 0.2])
        rate = rng.normal(0.0, [0.3, 0.3, 0.2, 0.5, 0.5, 1.0])
        accel = rng.normal(0.0, [4.0, 4.0, 3.0, 3.0, 3.0, 6.0])
        out = mca._within_leg_acceleration(pose, rate, accel)
        before = np.abs(platform.leg_motion(pose, rate, accel)[2]).max()
        after = platform.leg_motion(pose, rate, out)[2]
        zero = np.abs(platform.leg_motion(pose, rate, np.zeros(6))[2]).max()
        if before <= cap:
            np.testing.assert_array_equal(out, accel)
        else:
            scaled += 1
            # scaled along the same direction, to the cap (or to zero when the rates alone
            # reach it)
            s = out @ accel / (accel @ accel)
            np.testing.assert_allclose(out, s * accel, rtol=0, atol=1e-12)
            assert 0.0 <= s < 1.0
            if zero < cap:
                np.testing.assert_allclose(np.abs(after).max(), cap, rtol=1e-9)
    assert 300 < scaled < 2700          # both paths were exercised


def test_a_spin_on_a_small_rig_stops_every_leg_inside_half_the_planned_margin():
    """The 150 mm rig, a 2.5 rad/s spin with 6 m/s^2 sideways for 5 s, and the yaw ceiling off
    (a user's option): the soft leg rows gave way to the perceived-yaw band, which asks the
    platform not to stop yawing faster than the canals allow, and a leg reached its end stop.
    The command now brakes wherever a leg could no longer stop inside half of the margin."""
    platform = StewartPlatform.preset("home150")
    mca = make("nmpc", platform=platform, dt=DT, **{"constraints.yaw_ceiling": None})
    t = np.arange(int(round(12.0 / DT)) + 1) * DT
    f = np.tile([0.0, 0.0, -9.81], (t.size, 1))
    omega = np.zeros((t.size, 3))
    on = (t >= 2.0) & (t < 7.0)
    f[on, 1], omega[on, 2] = 6.0, 2.5
    result = simulate(Scenario("spin", t, f, omega), mca, platform)
    assert not result.events, result.events[:5]
    lo, hi = result.leg_range
    half = 0.5 * mca.config.constraints.leg_margin
    assert result.legs.min() >= lo + half - 1e-4 and result.legs.max() <= hi - half + 1e-4
    assert result.diagnostics["braked"][-1] > 0

"""What the driver gets from the default NMPC (``make("nmpc")``: a graded 2 s horizon, Ts = 0.01 s):
Table 1's tilt-rate limit on the platform's *measured* roll and pitch motion beyond the
vehicle's own rotation, the sustained-acceleration tilt, no roll left after a sway step, and no
pitch or surge cue on a lateral drive.

The rates are the emulator's (what the legs really did), not the controller's plan, and the
rotation the MCA is asked to cue is the reference's scaled vehicle angular velocity, so the
checks do not depend on how the controller splits its attitude into tilt and rotation. The same
checks on the lap are in ``test_cueing_nmpc_lap.py``.
"""

import math

import numpy as np
import pytest

from motioncue import scenarios, simulate
from motioncue.cueing import make
from motioncue.platform import StewartPlatform
from motioncue.scenarios import Scenario
from motioncue.vestibular import TILT_RATE_LIMITS

from nmpc_helpers import SERVO_OVERSHOOT, excess_ratio, nmpc_for

pytestmark = pytest.mark.acados

G = 9.81
SCALE = 0.5       # the reference's default scaling K


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def _step(name, axis, amplitude, start=1.0, end=6.0, duration=12.0, dt=0.01):
    """A specific-force step of ``amplitude`` [m/s^2] on ``axis`` from ``start`` to ``end``,
    no rotation (as the thesis' E.2.1 surge step)."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    f[(t >= start) & (t < end), axis] = amplitude
    return Scenario(name, t, f, np.zeros((t.size, 3)))


SURGE = _step("surge_step", 0, 2.0)
SWAY = _step("sway_step", 1, 3.0)


@pytest.fixture(scope="module")
def runs(platform):
    return {(w, sc.name): simulate(sc, nmpc_for(platform, w), platform)
            for w in ("default", "table2") for sc in (SURGE, SWAY)}


@pytest.mark.parametrize("weights", ["default", "table2"])
@pytest.mark.parametrize("scenario", ["surge_step", "sway_step"])
def test_measured_attitude_rate_beyond_the_vehicle_stays_within_table_1(runs, weights, scenario):
    res = runs[(weights, scenario)]
    # the step really asks for tilt coordination: the platform tilts by degrees
    assert np.rad2deg(np.abs(res.pose[:, 3:5]).max()) > 2.0
    assert excess_ratio(res) <= 1.0 + SERVO_OVERSHOOT, excess_ratio(res)
    assert not res.event_counts()


def _held_pitch(res):
    held = (res.t > 4.0) & (res.t < 6.0)
    return res.pose[held, 4], held


def test_sustained_surge_is_cued_by_nose_up_tilt(runs):
    # 2 m/s^2 scaled by K = 0.5 held for 5 s: gravity tilted by asin(1 / 9.81) = 5.85 deg
    res = runs[("default", "surge_step")]
    target = math.asin(SCALE * 2.0 / G)
    pitch, held = _held_pitch(res)
    assert pitch.min() > 0.0                                 # nose up throughout
    # the earlier default (perceived-rate weight 1.0) reached 3.8 deg, 65 % of the target
    assert pitch.max() >= 0.75 * target, np.rad2deg(pitch.max())
    # the driver feels the acceleration forward at its end, most of what the reference feels
    ref = res.series["ref_perceived_scaled"][held, 0]
    assert res.perceived[held, 0].mean() > 0.8 * ref.mean()


def test_sustained_surge_reaches_the_full_tilt(runs):
    # the 0.5 s horizon tracking the otolith's output alone stopped at 4.5 deg (78 %): the
    # 2 s horizon sees the sustained force and the specific-force cost asks for all of it
    pitch, _ = _held_pitch(runs[("default", "surge_step")])
    assert pitch.max() >= 0.9 * math.asin(SCALE * 2.0 / G), np.rad2deg(pitch.max())


@pytest.mark.parametrize("weights", ["default", "table2"])
def test_a_straight_line_drive_gives_no_lateral_motion(runs, platform, weights):
    """Mirror symmetry: the platform is symmetric about its x-z plane and the surge step has
    no lateral input, so the plan has none either. The symmetric plan can be unstable: with
    the LMPC's weights in the NMPC (perceived force 1, perceived rate 0.1 / 0.1 / 10, washout
    2 / 0.5, a 0.5 s horizon) the platform rolled to -4.7 deg and moved 0.21 m sideways from
    7.5 s on, a sway cue of 0.8 m/s^2 on a straight road."""
    pose = np.array([0.1, 0.05, 0.02, 0.03, 0.04, 0.05])
    mirrored = pose * [1, -1, 1, -1, 1, -1]
    np.testing.assert_allclose(np.sort(platform.leg_lengths(pose)),
                               np.sort(platform.leg_lengths(mirrored)), rtol=0, atol=1e-12)
    res = runs[(weights, "surge_step")]
    assert np.abs(res.pose[:, 1]).max() < 1e-6                     # y [m]
    assert np.abs(res.pose[:, [3, 5]]).max() < 1e-6                # roll, yaw [rad]
    assert np.abs(res.perceived[:, [1, 3, 5]]).max() < 1e-6


def test_no_roll_lingers_after_a_sway_step(runs):
    res = runs[("default", "sway_step")]
    # asin(1.5 / 9.81) = 8.8 deg taken back at Table 1's 3 deg/s needs 2.9 s: 2 s more allowed
    target = math.asin(SCALE * 3.0 / G)
    back = target / TILT_RATE_LIMITS.roll
    late = res.t > 6.0 + back + 2.0
    assert np.rad2deg(np.abs(res.pose[late, 3]).max()) < 1.0, \
        np.rad2deg(np.abs(res.pose[late, 3]).max())


@pytest.fixture(scope="module")
def slalom_runs(platform):
    """The first 10 s of the built-in slalom (four cones): the default NMPC and the
    classical washout on its presets (not fitted to the drive)."""
    sc = scenarios.get("slalom")
    return {name: simulate(sc, mca, platform, duration=10.0) for name, mca in (
        ("nmpc", make("nmpc", platform=platform, dt=0.01)),
        ("classical", make("classical", platform=platform, dt=0.01, tune=False)))}


def _rmse(res, channel):
    e = res.perceived[:, channel] - res.series["ref_perceived_scaled"][:, channel]
    return float(np.sqrt(np.mean(e * e)))


def test_a_lateral_drive_gives_no_pitch_and_no_surge_cue(slalom_runs):
    """A slalom is a lateral drive: the vehicle does not pitch (its attitude's pitch is 0)
    and its surge is a small oscillation. The platform must not pitch beyond the tilt that
    the largest surge force of the reference would ask for (asin(0.20 / g) = 1.2 deg), and
    its surge must be no worse than the classical washout's (which has no coupling between
    the channels). Before the specific-force cost and the longer horizon the default pitched
    2.3 deg nose down on these 10 s (surge RMSE 0.15 against the washout's 0.08)."""
    nmpc = slalom_runs["nmpc"]
    f_x = nmpc.series["ref_f_scaled"][:, 0]
    # the tilt that would cue the reference's largest surge force (about 0.8 deg); the
    # vehicle's own pitch (scaled) may be cued as rotation on top of that
    tilt_for_surge = math.asin(np.abs(f_x).max() / G)
    pitch = np.abs(nmpc.pose[:, 4]).max()
    assert pitch <= tilt_for_surge, (np.rad2deg(pitch), np.rad2deg(tilt_for_surge))
    assert _rmse(nmpc, 0) <= _rmse(slalom_runs["classical"], 0), (
        _rmse(nmpc, 0), _rmse(slalom_runs["classical"], 0))
    assert not nmpc.event_counts()


def _wrong_rotation_seconds(res):
    """Roll + pitch time [s] the driver feels a rotation above threshold that the vehicle's
    (scaled) one is below (spurious) or opposite to (false); a sample counts once."""
    from motioncue.tune.objective import wrong_cue_seconds
    from motioncue.vestibular import THRESHOLDS

    th = THRESHOLDS.as_array()[3:5]
    return float(wrong_cue_seconds(res.series["ref_perceived_scaled"][:, 3:5],
                                   res.perceived[:, 3:5], th, res.dt).sum())


def test_tilting_for_a_slalom_makes_no_more_wrong_rotation_than_the_washout(slalom_runs):
    """Issue 13: the rotation-excess bound alone let the platform roll at the vehicle's rate
    plus Table 1's limit, above the canals' threshold on every reversal while the vehicle's
    roll was below it (3.28 s of wrong roll and pitch on these 10 s against the washout's
    0.54 s). The ceiling on the total rate (Constraints.rotation_ceiling) keeps it below
    (0.04 s), and the sway cue stays better than the washout's (RMSE 0.98 against 1.11; 0.94
    without the ceiling)."""
    nmpc, classical = slalom_runs["nmpc"], slalom_runs["classical"]
    wrong, washout = _wrong_rotation_seconds(nmpc), _wrong_rotation_seconds(classical)
    assert wrong <= washout, (wrong, washout)
    # the lateral cue that tilting is for is still the better one
    assert _rmse(nmpc, 1) < _rmse(classical, 1), (_rmse(nmpc, 1), _rmse(classical, 1))


def _turn(duration=16.0, dt=0.01, rate=0.6, start=1.0, hold=4.0, ramp=0.5):
    """A long turn: the vehicle's yaw rate ramps to ``rate`` [rad/s] in ``ramp`` s, holds for
    ``hold`` s and ramps back, no translation (the yaw channel alone)."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    up = np.clip((t - start) / ramp, 0.0, 1.0)
    down = np.clip((t - start - ramp - hold) / ramp, 0.0, 1.0)
    omega = np.zeros((t.size, 3))
    omega[:, 2] = rate * (up - down)
    return Scenario("turn", t, np.tile([0.0, 0.0, -G], (t.size, 1)), omega)


@pytest.fixture(scope="module")
def turn_runs(platform):
    sc = _turn()
    return {name: simulate(sc, mca, platform) for name, mca in (
        ("nmpc", make("nmpc", platform=platform, dt=0.01)),
        ("classical", make("classical", platform=platform, dt=0.01, tune=False)))}


def _wrong_yaw_seconds(res, when):
    """Yaw time [s] in the samples ``when`` the driver feels a yaw above threshold that the
    vehicle's (scaled) one is below or opposite to."""
    from motioncue.tune.objective import wrong_cue_seconds
    from motioncue.vestibular import THRESHOLDS

    return float(wrong_cue_seconds(res.series["ref_perceived_scaled"][when, 5:6],
                                   res.perceived[when, 5:6], THRESHOLDS.as_array()[5:6],
                                   res.dt).sum())


TURN_END = 6.0    # _turn(): 1 s at rest, 0.5 s ramp, 4 s held, 0.5 s ramp


def test_after_a_long_turn_the_platform_does_not_yaw_against_it(turn_runs):
    """A 4 s turn at 0.6 rad/s (17 deg/s scaled) is longer than the yaw stroke (26 deg) can
    follow. Without a bound on the yaw rate the NMPC, matching the canals' after-effect in the
    reference once the turn ended, rotated the other way at 7.8 deg/s and then felt its own
    after-effect: 2.5 s of wrong yaw after this turn (random drive 73: 6.0 s of false yaw, the
    lap 11.2 s; the classical washout 0 and 0.6 s). Constraints.yaw_ceiling keeps the
    platform's yaw rate within 0.85 x Table 1's 2.6 deg/s while the vehicle's is below it."""
    res = turn_runs["nmpc"]
    after = res.t >= TURN_END
    bound = 0.85 * TILT_RATE_LIMITS.yaw * (1.0 + SERVO_OVERSHOOT)
    yaw_rate = np.abs(res.pose_rate[after, 5])
    assert yaw_rate.max() <= bound, (np.rad2deg(yaw_rate.max()), np.rad2deg(bound))
    # the turn itself is cued: the platform yaws with the vehicle at first
    assert np.rad2deg(res.pose_rate[:, 5].max()) > 5.0
    wrong = _wrong_yaw_seconds(res, after)
    washout = _wrong_yaw_seconds(turn_runs["classical"], after)
    assert wrong <= washout, (wrong, washout)
    assert not res.event_counts()


def test_while_a_long_turn_lasts_the_platform_does_not_yaw_against_it(turn_runs):
    """The NMPC cues the turn's onset and reaches the end of its yaw stroke within the turn.
    Stopping there is a yaw against the turn for the canals (1.71 s of wrong yaw before
    Constraints.perceived_yaw; the classical washout, which hardly cues the turn, 0.08 s): the
    band on the perceived yaw makes the plan slow the platform's yaw down early enough."""
    during = turn_runs["nmpc"].t < TURN_END
    wrong = _wrong_yaw_seconds(turn_runs["nmpc"], during)
    washout = _wrong_yaw_seconds(turn_runs["classical"], during)
    assert wrong <= washout, (wrong, washout)

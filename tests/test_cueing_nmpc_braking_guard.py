"""The NMPC's braking guard (``_can_stop``) must not hold a leg that is already past half of
its planned margin but at rest or moving back in (``make("nmpc")`` as a user gets it).

Reported defect (session 15): the guard asked whether every leg could stop inside the line at
half the planned margin; a leg already past that line can never pass that test, so any command
was replaced by braking, even one that took the leg back in. With ``weights="table2"`` on the
lap a leg slid 5.15 mm past the 10 mm planned margin at 58.2 s and came to rest 4.85 mm above
``leg_min``; the guard then braked 31 samples in all (27 after the fix: the rest are samples
where the plan still pushes outwards, which the guard is for)."""

import numpy as np
import pytest

from motioncue.cueing import make

pytestmark = [pytest.mark.acados]


@pytest.fixture(scope="module")
def mca():
    return make("nmpc")


def _state_with_legs_at(mca, margin, rate=None):
    """The NMPC state with every leg ``margin`` [m] above ``leg_min`` (a lowered platform),
    moving with pose rate ``rate``."""
    p = mca.platform
    pose = np.asarray(p.forward_kinematics(np.full(6, p.limits.leg_min + margin), guess=np.zeros(6)))
    rate = np.zeros(6) if rate is None else np.asarray(rate, dtype=float)
    return mca.model.state_from_pose(pose, rate), pose


def _heave_input(mca, a_z):
    """Heave acceleration ``a_z`` [m/s^2] along the platform frame's z, which points down
    (positive: sinking, every leg shortens)."""
    u = np.zeros(mca.model.nu)
    u[mca.model.iu.a_p] = [0.0, 0.0, a_z]
    return u


def test_a_leg_at_rest_past_half_the_margin_may_move_back_in(mca):
    half = 0.5 * mca.config.constraints.leg_margin
    x0, pose = _state_with_legs_at(mca, half - 0.0015)          # 3.5 mm above leg_min, at rest
    before = mca.counters["braked"]
    cmd = mca._command(x0, _heave_input(mca, -1.0))              # lift: every leg lengthens
    assert mca.counters["braked"] == before
    np.testing.assert_allclose(cmd.pose_accel[2], -1.0, rtol=1e-12)
    np.testing.assert_allclose(cmd.pose, pose, rtol=0, atol=1e-12)


def test_a_leg_past_half_the_margin_moving_further_out_is_still_braked(mca):
    half = 0.5 * mca.config.constraints.leg_margin
    x0, _ = _state_with_legs_at(mca, half - 0.0015, rate=[0, 0, 0.05, 0, 0, 0])
    before = mca.counters["braked"]
    cmd = mca._command(x0, _heave_input(mca, 1.0))               # still sinking, harder
    assert mca.counters["braked"] == before + 1
    assert cmd.pose_accel[2] < 0.0                                # decelerates the sinking


def test_a_leg_inside_the_line_moving_out_too_fast_to_stop_is_braked(mca):
    """The guard's purpose, unchanged: 9 mm above leg_min, sinking at 0.5 m/s (the legs
    shorten at 0.30 m/s), cannot stop within the 4 mm to the line at 0.7 of the servo's
    acceleration (7.4 mm needed)."""
    x0, _ = _state_with_legs_at(mca, 0.009, rate=[0, 0, 0.5, 0, 0, 0])
    before = mca.counters["braked"]
    cmd = mca._command(x0, _heave_input(mca, 0.0))
    assert mca.counters["braked"] == before + 1
    assert cmd.pose_accel[2] < 0.0

"""Inverse kinematics, Jacobians, second-order kinematics and the CasADi path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncue import frames
from motioncue.platform import StewartPlatform, kinematics


@pytest.fixture(scope="module")
def p() -> StewartPlatform:
    return StewartPlatform.preset("davsi")


def _poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, 6)) * [0.15, 0.15, 0.12, 0.12, 0.12, 0.12]


def test_lengths_match_an_independent_rotation(p):
    # scipy's intrinsic "ZYX" with (yaw, pitch, roll) is R = Rz Ry Rx, PF -> IF
    g = p.geometry
    for pose in _poses(20, 1):
        R = Rotation.from_euler("ZYX", pose[[5, 4, 3]]).as_matrix()
        want = [np.linalg.norm(g.p0_neutral + pose[:3] + R @ a - b)
                for a, b in zip(g.platform_joints, g.base_joints)]
        np.testing.assert_allclose(p.leg_lengths(pose), want, rtol=1e-13)


def test_pure_heave_hand_derived(p):
    # z down: heave +dz shortens the 1.182 m vertical span of every leg by dz
    plan_sq = 1.613**2 + 1.059**2 - 2 * 1.613 * 1.059 * math.cos(math.radians(40.0))
    for dz in (-0.3, 0.1, 0.25):
        want = math.sqrt(plan_sq + (1.182 - dz) ** 2)
        np.testing.assert_allclose(p.leg_lengths([0, 0, dz, 0, 0, 0]), want, rtol=1e-12)


def test_nose_up_lengthens_front_legs(p):
    # legs 0 and 5 end at the front platform joints (+-17.7 deg): pitching nose up lifts them
    l = p.leg_lengths([0, 0, 0, 0, math.radians(5), 0]) - p.neutral_legs
    assert l[0] > 0 and l[5] > 0
    np.testing.assert_allclose(l[0], l[5], rtol=1e-12)


def test_batch_shapes_and_no_per_pose_difference(p):
    poses = _poses(12, 2).reshape(3, 4, 6)
    lengths = p.leg_lengths(poses)
    assert lengths.shape == (3, 4, 6)
    assert p.leg_vectors(poses).shape == (3, 4, 6, 3)
    assert p.jacobian(poses).shape == (3, 4, 6, 6)
    for idx in np.ndindex(3, 4):
        np.testing.assert_allclose(lengths[idx], p.leg_lengths(poses[idx]), rtol=0, atol=1e-15)
    units = p.leg_units(poses)
    np.testing.assert_allclose(np.linalg.norm(units, axis=-1), 1.0, rtol=1e-14)


def test_120_degree_symmetry(p):
    rz = frames.rotation_matrix([0.0, 0.0, 2 * math.pi / 3])
    for pose in _poses(20, 3):
        # translation and yaw only: rotating the translation by 120 deg keeps the yaw
        ty = pose * [1, 1, 1, 0, 0, 1]
        rot = ty.copy()
        rot[:3] = rz @ ty[:3]
        np.testing.assert_allclose(p.leg_lengths(rot), np.roll(p.leg_lengths(ty), 2),
                                   rtol=1e-13)
        # full pose: conjugate the attitude, Rz R Rz^T
        full = pose.copy()
        full[:3] = rz @ pose[:3]
        full[3:] = frames.euler_from_rotation(rz @ frames.rotation_matrix(pose[3:]) @ rz.T)
        np.testing.assert_allclose(p.leg_lengths(full), np.roll(p.leg_lengths(pose), 2),
                                   rtol=1e-13)


def test_pose_jacobian_central_differences(p):
    h = 1e-6
    for pose in _poses(10, 4):
        J = p.jacobian(pose, wrt="pose")
        fd = np.empty((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            fd[:, k] = (p.leg_lengths(pose + e) - p.leg_lengths(pose - e)) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=1e-8)


def test_twist_jacobian_central_differences(p):
    # move along an independent screw: translation by v*h and rotation by exp(h [omega]x)
    rng = np.random.default_rng(5)
    h = 1e-6
    for pose in _poses(10, 6):
        R = frames.rotation_matrix(pose[3:])
        J = p.jacobian(pose, wrt="twist")
        fd = np.empty((6, 6))
        for k in range(6):
            out = []
            for s in (h, -h):
                tw = np.zeros(6)
                tw[k] = s
                Rn = Rotation.from_rotvec(tw[3:]).as_matrix() @ R
                moved = np.r_[pose[:3] + tw[:3], frames.euler_from_rotation(Rn)]
                out.append(p.leg_lengths(moved))
            fd[:, k] = (out[0] - out[1]) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=1e-8)
        twist = rng.normal(size=6)
        np.testing.assert_allclose(p.leg_velocities(pose, twist), J @ twist, rtol=1e-13)


def test_pose_jacobian_is_twist_jacobian_times_euler_rates(p):
    for pose in _poses(5, 7):
        rate = np.random.default_rng(8).normal(size=6)
        twist = np.r_[rate[:3], frames.angular_velocity(pose[3:], rate[3:])]
        np.testing.assert_allclose(p.leg_rates(pose, rate), p.leg_velocities(pose, twist),
                                   rtol=1e-12, atol=1e-14)


def _trajectory(t):
    """A smooth pose trajectory with its exact first and second derivatives."""
    amp = np.array([0.1, -0.08, 0.06, 0.09, -0.07, 0.1])
    w = np.array([1.3, 0.7, 2.1, 1.7, 0.9, 1.1])
    ph = np.array([0.1, 0.5, 1.0, 1.5, 2.0, 2.5])
    arg = w * np.asarray(t)[..., None] + ph
    return amp * np.sin(arg), amp * w * np.cos(arg), -amp * w**2 * np.sin(arg)


def test_leg_accelerations_against_differences_of_leg_rates(p):
    h = 1e-5
    t = np.linspace(0.0, 5.0, 51)
    q, qd, qdd = _trajectory(t)
    acc = p.leg_accelerations(q, qd, qdd)
    qp, qdp, _ = _trajectory(t + h)
    qm, qdm, _ = _trajectory(t - h)
    fd = (p.leg_rates(qp, qdp) - p.leg_rates(qm, qdm)) / (2 * h)
    np.testing.assert_allclose(acc, fd, atol=1e-8)
    # and the rates themselves are differences of the lengths
    fd_rate = (p.leg_lengths(qp) - p.leg_lengths(qm)) / (2 * h)
    np.testing.assert_allclose(p.leg_rates(q, qd), fd_rate, atol=1e-9)
    # the centripetal term matters: the linearised J_pose @ qdd misses it
    lin = np.einsum("...ij,...j->...i", p.jacobian(q, wrt="pose"), qdd)
    assert np.max(np.abs(acc - lin)) > 1e-3


def test_inverse_rates_and_accelerations_round_trip(p):
    t = np.linspace(0.0, 3.0, 31)
    q, qd, qdd = _trajectory(t)
    lr = p.leg_rates(q, qd)
    np.testing.assert_allclose(p.pose_rate_from_leg_rates(q, lr), qd, atol=1e-12)
    la = p.leg_accelerations(q, qd, qdd)
    np.testing.assert_allclose(p.pose_accel_from_leg_accels(q, qd, la), qdd, atol=1e-11)
    # single pose as well as batches
    np.testing.assert_allclose(p.pose_rate_from_leg_rates(q[3], lr[3]), qd[3], atol=1e-12)


def test_fused_leg_motion_equals_the_separate_functions(p):
    # the emulator's hot path computes all three at once, and inverts both with one Jacobian
    t = np.linspace(0.0, 5.0, 41)
    q, qd, qdd = _trajectory(t)
    l, ld, ldd = p.leg_motion(q, qd, qdd)
    np.testing.assert_allclose(l, p.leg_lengths(q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(ld, p.leg_rates(q, qd), rtol=0, atol=1e-14)
    np.testing.assert_allclose(ldd, p.leg_accelerations(q, qd, qdd), rtol=0, atol=1e-13)
    for k in range(0, t.size, 5):
        rate, accel = p.pose_motion_from_leg_motion(q[k], ld[k], ldd[k])
        np.testing.assert_allclose(rate, qd[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(accel, qdd[k], rtol=0, atol=1e-11)


@pytest.mark.parametrize("kind", ["SX", "MX"])
def test_numpy_and_casadi_give_identical_numbers(p, kind):
    ca = pytest.importorskip("casadi")
    sym = getattr(ca, kind)
    q, qd = sym.sym("q", 6), sym.sym("qd", 6)
    lengths = p.leg_lengths_expr(q)
    rates = p.leg_rates_expr(q, qd)
    assert lengths.shape == (6, 1) and rates.shape == (6, 1)
    f = ca.Function("legs", [q, qd], [lengths, rates])
    poses, prates, _ = _trajectory(np.linspace(0, 4, 25))
    for pose, rate in zip(poses, prates):
        l_ca, r_ca = (np.asarray(x).ravel() for x in f(pose, rate))
        np.testing.assert_allclose(l_ca, p.leg_lengths(pose), rtol=0, atol=1e-14)
        np.testing.assert_allclose(r_ca, p.leg_rates(pose, rate), rtol=0, atol=1e-13)
    # CasADi's AD Jacobian of the expression is the pose Jacobian
    jac = ca.Function("dlengths", [q], [ca.jacobian(lengths, q)])
    for pose in poses[:5]:
        np.testing.assert_allclose(np.asarray(jac(pose)), p.jacobian(pose, wrt="pose"),
                                   atol=1e-13)


def test_expr_functions_accept_numpy(p):
    g = p.geometry
    pose, rate, _ = _trajectory(0.3)
    np.testing.assert_allclose(
        kinematics.leg_lengths_expr(g.base_joints, g.platform_joints, g.p0_neutral, pose),
        p.leg_lengths(pose), rtol=0, atol=0)
    np.testing.assert_allclose(
        kinematics.leg_rates_expr(g.base_joints, g.platform_joints, g.p0_neutral, pose, rate),
        p.leg_rates(pose, rate), rtol=0, atol=0)


def test_eye_position(p):
    np.testing.assert_allclose(p.eye_position(np.zeros(6)), [0.0, 0.0, -1.579 - 0.7], atol=1e-12)
    # pitching nose up by 90 deg would swing the eye (0.7 m above P0) backwards: small angle
    th = 0.1
    np.testing.assert_allclose(p.eye_position([0, 0, 0, 0, th, 0]),
                               [-0.7 * math.sin(th), 0.0, -1.579 - 0.7 * math.cos(th)],
                               atol=1e-12)


def test_wrong_wrt_and_pose_shape(p):
    from motioncue.errors import ConfigError, InputDataError

    with pytest.raises(ConfigError, match="wrt"):
        p.jacobian(np.zeros(6), wrt="euler")
    with pytest.raises(InputDataError, match="pose"):
        p.leg_lengths(np.zeros(5))


def test_acceleration_scale_is_the_largest_scale_within_the_cap():
    """Hand-derived: with a0 = (1, -2, 0) and a1 = (3, -6, 0.5), |a0 + s (a1 - a0)| <= 4 holds
    up to s = 1.5, 0.5 and 8 on the three legs, so 0.5; clipped to [0, 1] otherwise."""
    from motioncue.platform.kinematics import acceleration_scale

    assert acceleration_scale([1.0, -2.0, 0.0], [3.0, -6.0, 0.5], 4.0) == pytest.approx(0.5, rel=1e-15)
    assert acceleration_scale([1.0, -2.0], [2.0, -3.0], 4.0) == 1.0          # within the cap
    assert acceleration_scale([5.0, 0.0], [6.0, 0.0], 4.0) == 0.0            # a0 alone beyond it
    assert acceleration_scale([0.0, 0.0], [0.0, 0.0], 4.0) == 1.0            # no acceleration

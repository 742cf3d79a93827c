"""Eye-point box of the linear MPC: eye <-> pose maps, exact leg range, feasibility, maximality."""

import itertools

import numpy as np
import pytest

from motioncue import frames
from motioncue.cueing.lmpc import eyebox
from motioncue.cueing.lmpc.eyebox import AttitudeBounds
from motioncue.errors import ConfigError, WorkspaceError
from motioncue.platform import StewartPlatform

RNG = np.random.default_rng(5)
DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def attitude():
    return AttitudeBounds((-6 * DEG, -5 * DEG, -4 * DEG), (6 * DEG, 7 * DEG, 4 * DEG))


@pytest.fixture(scope="module")
def box(platform, attitude):
    return eyebox.compute_eye_box(platform, attitude, margin=0.01,
                                  rate_limits=(0.05, 0.06, 0.17))


def _corners(lower, upper):
    return np.array(list(itertools.product(*zip(lower, upper))))


def test_pose_from_eye_round_trip_and_platform_eye_position(platform):
    eye_point = platform.geometry.eye_point
    d = RNG.uniform(-0.2, 0.2, size=(50, 3))
    ang = RNG.uniform(-0.2, 0.2, size=(50, 3))
    pose = eyebox.pose_from_eye(d, ang, eye_point)
    np.testing.assert_allclose(pose[:, 3:], ang, atol=0)
    np.testing.assert_allclose(eyebox.eye_from_pose(pose, eye_point), d, atol=1e-14)
    # independent: the platform's own eye position, relative to its neutral eye position
    neutral = platform.eye_position(np.zeros(6))
    np.testing.assert_allclose(platform.eye_position(pose) - neutral, d, atol=1e-14)


def test_pure_rotation_about_the_eye_keeps_the_eye_still(platform):
    eye_point = platform.geometry.eye_point
    pose = eyebox.pose_from_eye(np.zeros(3), [0.0, 0.1, 0.0], eye_point)
    # nose up by 0.1 rad about an eye 0.7 m above P0: P0 moves forward by 0.7 sin(0.1)
    np.testing.assert_allclose(pose[:3], [0.7 * np.sin(0.1), 0.0, -0.7 * (1 - np.cos(0.1))],
                               atol=1e-14)


def test_leg_range_over_box_is_exact(platform):
    g = platform.geometry
    lower, upper = np.array([-0.15, -0.1, -0.05]), np.array([0.1, 0.12, 0.04])
    ang = RNG.uniform(-0.1, 0.1, size=(6, 3))
    short, long_ = eyebox.leg_range_over_box(g, lower, upper, ang)
    n = 21
    axes = [np.linspace(a, b, n) for a, b in zip(lower, upper)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    for k in range(ang.shape[0]):
        legs = platform.leg_lengths(eyebox.pose_from_eye(pts, ang[k], g.eye_point))
        # the longest leg is at a box corner, which is on the grid: exact
        np.testing.assert_allclose(legs.max(axis=0), long_[k], atol=1e-12)
        # sampled minimum can only be larger, by at most the grid's half diagonal
        assert np.all(legs.min(axis=0) >= short[k] - 1e-12)
        step = np.linalg.norm((upper - lower) / (n - 1))
        assert np.all(legs.min(axis=0) - short[k] <= step)


def test_box_holds_on_random_poses_inside(platform, box, attitude):
    g = platform.geometry
    d = RNG.uniform(box.lower, box.upper, size=(20000, 3))
    ang = RNG.uniform(attitude.lower, attitude.upper, size=(20000, 3))
    corners = _corners(box.lower, box.upper)
    att_corners = _corners(attitude.lower, attitude.upper)
    d = np.vstack([d, np.repeat(corners, len(att_corners), axis=0)])
    ang = np.vstack([ang, np.tile(att_corners, (len(corners), 1))])
    legs = platform.leg_lengths(eyebox.pose_from_eye(d, ang, g.eye_point))
    # the margin is enforced on the attitude grid; between grid points allow 1 mm of it
    assert legs.min() >= g.leg_min + box.margin - 1e-3
    assert legs.max() <= g.leg_max - box.margin + 1e-3
    assert box.leg_slack >= box.margin - 1e-9


def test_box_is_maximal(platform, box, attitude):
    """Pushing any face out by 2 mm breaks the margin for some attitude corner or grid point."""
    g = platform.geometry
    att = attitude.grid(15)
    for k, side in itertools.product(range(3), (0, 1)):
        lo, hi = box.lower.copy(), box.upper.copy()
        if side:
            hi[k] += 2e-3
        else:
            lo[k] -= 2e-3
        short, long_ = eyebox.leg_range_over_box(g, lo, hi, att)
        assert short.min() < g.leg_min + box.margin or long_.max() > g.leg_max - box.margin


def test_box_contains_neutral_and_is_mirror_symmetric_in_sway(platform):
    """The davsi layout is symmetric about the x-z plane, so with symmetric roll/yaw the box is too."""
    att = AttitudeBounds.symmetric(5 * DEG, 5 * DEG, 3 * DEG)
    b = eyebox.compute_eye_box(platform, att, margin=0.01, tol=1e-5)
    assert np.all(b.lower < 0) and np.all(b.upper > 0)
    np.testing.assert_allclose(-b.lower[1], b.upper[1], atol=2e-5)


def test_bigger_attitude_set_gives_a_smaller_box(platform):
    small = eyebox.compute_eye_box(platform, AttitudeBounds.symmetric(3 * DEG, 3 * DEG, 2 * DEG))
    big = eyebox.compute_eye_box(platform, AttitudeBounds.symmetric(6 * DEG, 6 * DEG, 4 * DEG))
    # faces are found greedily, so compare the volume, which must shrink
    assert np.prod(big.upper - big.lower) < np.prod(small.upper - small.lower)


def test_max_extent_caps_the_faces(platform, attitude):
    b = eyebox.compute_eye_box(platform, attitude, max_extent=(1.0, 1.0, 0.02))
    assert b.upper[2] <= 0.02 + 1e-12 and b.lower[2] >= -0.02 - 1e-12


def test_velocity_bound_keeps_leg_speeds(platform, box, attitude):
    """Brute force: eye velocity and Euler-rate box corners at sampled poses, via the Jacobian."""
    g = platform.geometry
    rates = np.array([0.05, 0.06, 0.17])
    pts = _corners(box.lower, box.upper)
    att = attitude.grid(3)
    poses = eyebox.pose_from_eye(pts[None], att[:, None], g.eye_point).reshape(-1, 6)
    worst = 0.0
    for sv in itertools.product((-1, 1), repeat=3):
        for sw in itertools.product((-1, 1), repeat=3):
            beta_dot = np.array(sw) * rates
            v_eye = np.array(sv) * box.velocity
            R = frames.rotation_matrix(poses[:, 3:])
            omega = frames.angular_velocity(poses[:, 3:], np.broadcast_to(beta_dot, (len(poses), 3)))
            v_p0 = v_eye - np.cross(omega, np.einsum("nij,j->ni", R, g.eye_point))
            ld = platform.leg_velocities(poses, np.hstack([v_p0, omega]))
            worst = max(worst, float(np.abs(ld).max()))
    assert worst <= g.leg_velocity_max * (1 - 0.05) + 1e-12
    # and it is tight: the bound uses the limit somewhere (within 10 %)
    assert worst >= 0.9 * g.leg_velocity_max * (1 - 0.05)


def test_bad_attitudes_are_refused(platform):
    with pytest.raises(ConfigError, match="attitude"):
        AttitudeBounds((0.1, 0, 0), (0.2, 0.1, 0.1))
    with pytest.raises(ConfigError, match="attitude"):
        AttitudeBounds((-2.0, 0, 0), (0.2, 0.1, 0.1))
    with pytest.raises(WorkspaceError, match="neutral eye"):
        eyebox.compute_eye_box(platform, AttitudeBounds.symmetric(0.3, 0.3, 0.3))


def test_format_names_every_axis(box):
    text = eyebox.format_eye_box(box)
    for k, name in enumerate("xyz"):
        assert f"{box.lower[k]:.4f}" in text and f"{box.upper[k]:.4f}" in text
    assert "davsi" in text and "yaw" in text
    assert box.as_dict()["platform"] == "davsi"


def test_print_eye_box_uses_the_lmpc_defaults(capsys):
    from motioncue.cueing.lmpc import LinearMPCConfig

    b = eyebox.print_eye_box()
    out = capsys.readouterr().out
    assert "eye-point box (davsi)" in out and f"{b.upper[0]:.4f}" in out
    cfg = LinearMPCConfig()
    np.testing.assert_allclose(b.attitude.upper, cfg.angle_upper, atol=0)
    assert b.upper[2] <= cfg.box_max_extent[2] + 1e-12

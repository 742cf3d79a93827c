"""Forward kinematics: round trips, errors, far guesses, warm start and the batch version."""

from __future__ import annotations

import numpy as np
import pytest

from motioncue.errors import ConvergenceError, WorkspaceError
from motioncue.platform import StewartPlatform, kinematics

TOL = 1e-12


@pytest.fixture()
def p() -> StewartPlatform:
    return StewartPlatform.preset("davsi")


def _reachable(p: StewartPlatform, n: int, seed: int, scale: float = 1.0) -> np.ndarray:
    """Seeded random poses that keep every leg 1 mm inside its range."""
    rng = np.random.default_rng(seed)
    box = scale * np.array([0.45, 0.42, 0.38, 0.35, 0.35, 0.4])
    out = np.empty((0, 6))
    while len(out) < n:
        cand = rng.uniform(-1, 1, (4 * n, 6)) * box
        out = np.vstack([out, cand[p.is_reachable(cand, margin=1e-3)]])
    return out[:n]


def test_fk_of_ik_round_trip(p):
    poses = _reachable(p, 300, seed=11)
    for pose in poses:
        p.clear_fk_guess()
        got = p.forward_kinematics(p.leg_lengths(pose), tol=TOL)
        np.testing.assert_allclose(got, pose, rtol=0, atol=1e-9)


def test_fk_residual_is_within_tol(p):
    for pose in _reachable(p, 50, seed=12):
        lengths = p.leg_lengths(pose)
        got = p.forward_kinematics(lengths, guess=np.zeros(6), tol=TOL)
        assert np.max(np.abs(p.leg_lengths(got) - lengths)) <= TOL


def test_batch_matches_round_trip(p):
    poses = _reachable(p, 300, seed=13)
    got = p.forward_kinematics_batch(p.leg_lengths(poses), tol=TOL)
    np.testing.assert_allclose(got, poses, rtol=0, atol=1e-9)
    # a warm-started batch (guess = truth + noise) agrees too
    noisy = poses + np.random.default_rng(1).normal(scale=0.01, size=poses.shape)
    np.testing.assert_allclose(p.forward_kinematics_batch(p.leg_lengths(poses), guess=noisy),
                               poses, rtol=0, atol=1e-9)


def test_lengths_out_of_range_name_the_leg(p):
    lengths = p.neutral_legs.copy()
    lengths[3] = 1.95
    with pytest.raises(WorkspaceError, match=r"actuator 4.*1\.95"):
        p.forward_kinematics(lengths)
    lengths[3] = 1.2
    with pytest.raises(WorkspaceError, match=r"actuator 4.*1\.2"):
        p.forward_kinematics(lengths)
    batch = np.tile(p.neutral_legs, (4, 1))
    batch[2, 5] = 2.0
    with pytest.raises(WorkspaceError, match=r"sample \(2,\) actuator 6"):
        p.forward_kinematics_batch(batch)


def test_iteration_cap_raises_with_residual(p):
    pose = _reachable(p, 1, seed=14)[0]
    with pytest.raises(ConvergenceError, match=r"1 iterations.*residual"):
        p.forward_kinematics(p.leg_lengths(pose), guess=np.zeros(6), max_iter=1)


def test_far_guess_converges_right_or_raises(p):
    """From a far (but reachable) guess: the true pose, or ConvergenceError, never a wrong pose."""
    poses = _reachable(p, 120, seed=15)
    far = -poses[::-1] * 1.0  # the mirrored pose of another sample: far from the truth
    right = raised = 0
    for pose, guess in zip(poses, far):
        lengths = p.leg_lengths(pose)
        try:
            got = p.forward_kinematics(lengths, guess=guess, tol=TOL)
        except ConvergenceError:
            raised += 1
            continue
        assert np.max(np.abs(p.leg_lengths(got) - lengths)) <= TOL
        np.testing.assert_allclose(got, pose, rtol=0, atol=1e-9)
        right += 1
    assert right + raised == len(poses)
    assert right > 0
    print(f"far guesses: {right} converged to the true pose, {raised} raised ConvergenceError")


def test_wild_guess_never_returns_a_wrong_pose(p):
    # guesses far outside the workspace (upside down, 1 m off): converge right or raise
    rng = np.random.default_rng(16)
    pose = _reachable(p, 1, seed=17)[0]
    lengths = p.leg_lengths(pose)
    for _ in range(30):
        guess = rng.uniform(-1, 1, 6) * [1.0, 1.0, 1.0, 3.0, 1.5, 3.0]
        try:
            got = p.forward_kinematics(lengths, guess=guess, tol=TOL)
        except ConvergenceError:
            continue
        np.testing.assert_allclose(got, pose, rtol=0, atol=1e-9)


def test_other_assembly_mode_is_rejected(p):
    # the platform joints are coplanar, so moving the platform straight down by twice the
    # joint-plane height (1.182 m) mirrors every leg through the base plane: same leg lengths,
    # the platform below the base. Newton started next to it lands there, which must raise.
    g = p.geometry
    height = -(g.p0_neutral[2] + g.platform_joints[0, 2])
    mirror = np.array([0.0, 0.0, 2 * height, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(p.leg_lengths(mirror), p.neutral_legs, rtol=1e-14)
    with pytest.raises(ConvergenceError, match="assembly mode"):
        p.forward_kinematics(p.neutral_legs, guess=mirror + 1e-3, tol=TOL)


def test_default_guess_is_last_solution(p):
    g = p.geometry
    args = (g.base_joints, g.platform_joints, g.p0_neutral)
    kw = dict(leg_min=g.leg_min, leg_max=g.leg_max)
    a = _reachable(p, 1, seed=18)[0]
    b = a + 1e-4
    p.forward_kinematics(p.leg_lengths(a))
    got = p.forward_kinematics(p.leg_lengths(b))  # warm-started from a
    np.testing.assert_allclose(got, b, rtol=0, atol=1e-9)
    _, warm = kinematics.forward_kinematics(*args, p.leg_lengths(b), guess=a, **kw)
    _, cold = kinematics.forward_kinematics(*args, p.leg_lengths(b), **kw)
    assert warm < cold


def test_tracks_a_sampled_trajectory(p):
    t = np.arange(0, 3, 0.01)
    poses = 0.5 * _reachable(p, 1, seed=19)[0] * np.sin(2 * np.pi * 0.4 * t)[:, None]
    got = np.array([p.forward_kinematics(x) for x in p.leg_lengths(poses)])
    np.testing.assert_allclose(got, poses, rtol=0, atol=1e-9)

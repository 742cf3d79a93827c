"""Stewart-platform kinematics as pure functions (thesis section 3.2.1 and appendix A.2).

Every function takes the joint geometry explicitly, so the same formulas serve the numpy batch
path (poses of shape ``(..., 6)``, no Python loop over poses) and the CasADi path used inside the
nonlinear MPC model (:func:`leg_lengths_expr`, :func:`leg_rates_expr`):

* ``base_joints`` ``b_i`` (6, 3): base joints in IF [m];
* ``platform_joints`` ``a_i`` (6, 3): platform joints in PF, relative to P0 [m];
* ``p0_neutral`` (3,): position of P0 in IF at the neutral pose [m];
* ``pose`` (..., 6): ``(x, y, z, roll, pitch, yaw)`` of P0 relative to neutral, in IF [m, rad].

The leg vector (eq. 25 / A.12) is ``L_i = p0_neutral + t + R a_i - b_i`` with
``R = frames.rotation_matrix((roll, pitch, yaw))`` (Z-Y-X, PF to IF); ``l_i = |L_i|``,
``n_i = L_i / l_i``. The twist Jacobian (eq. A.13) has rows ``[n_i^T, ((R a_i) x n_i)^T]`` and maps
the twist ``(v, omega)`` of P0 in IF to the leg rates; the pose Jacobian
``J_pose = J_twist @ blockdiag(I, E)`` (``E = frames.euler_rate_matrix``) maps pose rates (Euler
rates) to leg rates and is the Jacobian of ``leg_lengths`` with respect to the pose (eq. 28-29).

Forward kinematics (eq. A.14-A.15) is Newton-Raphson on the pose with ``J_pose``, with a
backtracking safeguard and checks that the answer is the platform's own assembly mode; it
raises :class:`~motioncue.errors.WorkspaceError` or :class:`~motioncue.errors.ConvergenceError`
rather than returning a wrong pose.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import frames
from ..errors import ConvergenceError, InputDataError, WorkspaceError

__all__ = [
    "leg_vectors",
    "leg_lengths",
    "leg_units",
    "jacobian_twist",
    "jacobian_pose",
    "leg_velocities",
    "leg_rates",
    "leg_accelerations",
    "leg_motion",
    "acceleration_scale",
    "pose_motion_from_leg_motion",
    "pose_rate_from_leg_rates",
    "pose_accel_from_leg_accels",
    "leg_lengths_expr",
    "leg_rates_expr",
    "forward_kinematics",
    "forward_kinematics_batch",
]

#: Step halvings Newton may take when a full step does not reduce the residual.
_MAX_HALVINGS = 30


def _is_casadi(x: Any) -> bool:
    return type(x).__module__.split(".")[0] == "casadi"


def _as_pose(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 6:
        raise InputDataError(name, f"must have shape (..., 6), got shape {arr.shape}")
    return arr


def _vectors(base_joints, platform_joints, p0_neutral, pose):
    """Leg vectors ``L`` (..., 6, 3) and rotated platform joints ``r = R a`` (..., 6, 3)."""
    R = frames.rotation_matrix(pose[..., 3:6])
    # a (6, 3) @ R^T (..., 3, 3) -> (..., 6, 3): row k is R a_k, broadcast over the batch.
    r = platform_joints @ np.swapaxes(R, -1, -2)
    L = (p0_neutral + pose[..., 0:3])[..., None, :] + r - base_joints
    return L, r


_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


def _cross(u, v):
    """``np.cross`` over the last axis, about twice as fast for small arrays (FK hot path)."""
    return u[..., _NEXT] * v[..., _PREV] - u[..., _PREV] * v[..., _NEXT]


def _norms(L):
    return np.sqrt(np.einsum("...ij,...ij->...i", L, L))


def _twist_rows(L, r):
    """Lengths (..., 6), units (..., 6, 3) and twist Jacobian (..., 6, 6) from L and r."""
    l = _norms(L)
    n = L / l[..., None]
    J = np.concatenate([n, _cross(r, n)], axis=-1)
    return l, n, J


def _pose_from_twist_jacobian(J, angles):
    """``J_twist @ blockdiag(I, E(angles))`` without building the 6x6 block matrix."""
    E = frames.euler_rate_matrix(angles)
    return np.concatenate([J[..., :3], J[..., 3:] @ E], axis=-1)


def leg_vectors(base_joints, platform_joints, p0_neutral, pose) -> np.ndarray:
    """Leg vectors from base joint to platform joint in IF (eq. 25 / A.12).

    Parameters
    ----------
    base_joints : array_like, shape (6, 3)
        Base joints ``b_i`` in IF [m].
    platform_joints : array_like, shape (6, 3)
        Platform joints ``a_i`` in PF relative to P0 [m].
    p0_neutral : array_like, shape (3,)
        P0 in IF at the neutral pose [m].
    pose : array_like, shape (..., 6)
        ``(x, y, z, roll, pitch, yaw)`` relative to neutral in IF [m, rad].

    Returns
    -------
    L : ndarray, shape (..., 6, 3)
        ``L_i = p0_neutral + t + R a_i - b_i`` [m].
    """
    pose = _as_pose("pose", pose)
    return _vectors(np.asarray(base_joints, float), np.asarray(platform_joints, float),
                    np.asarray(p0_neutral, float), pose)[0]


def leg_lengths(base_joints, platform_joints, p0_neutral, pose) -> np.ndarray:
    """Leg lengths ``l_i = |L_i|`` (eq. 26 / A.5) [m], shape (..., 6)."""
    L = leg_vectors(base_joints, platform_joints, p0_neutral, pose)
    return np.sqrt(np.einsum("...ij,...ij->...i", L, L))


def leg_units(base_joints, platform_joints, p0_neutral, pose) -> np.ndarray:
    """Unit vectors along the legs ``n_i = L_i / l_i`` (eq. 27 / A.6), shape (..., 6, 3)."""
    L = leg_vectors(base_joints, platform_joints, p0_neutral, pose)
    return L / np.sqrt(np.einsum("...ij,...ij->...i", L, L))[..., None]


def jacobian_twist(base_joints, platform_joints, p0_neutral, pose) -> np.ndarray:
    """Twist Jacobian (eq. A.13), shape (..., 6, 6).

    Row ``i`` is ``[n_i^T, ((R a_i) x n_i)^T]``: ``l_dot = J_twist @ (v, omega)`` with ``v`` the
    velocity of P0 [m/s] and ``omega`` the angular velocity [rad/s], both in IF.
    """
    pose = _as_pose("pose", pose)
    L, r = _vectors(np.asarray(base_joints, float), np.asarray(platform_joints, float),
                    np.asarray(p0_neutral, float), pose)
    return _twist_rows(L, r)[2]


def jacobian_pose(base_joints, platform_joints, p0_neutral, pose) -> np.ndarray:
    """Pose Jacobian ``d(l)/d(pose) = J_twist @ blockdiag(I, E(angles))``, shape (..., 6, 6).

    ``E`` is :func:`motioncue.frames.euler_rate_matrix` (the thesis' ``T``, eq. 29), so
    ``l_dot = J_pose @ pose_rate`` with Euler-angle rates.
    """
    pose = _as_pose("pose", pose)
    J = jacobian_twist(base_joints, platform_joints, p0_neutral, pose)
    return _pose_from_twist_jacobian(J, pose[..., 3:6])


def leg_velocities(base_joints, platform_joints, p0_neutral, pose, twist) -> np.ndarray:
    """Leg rates [m/s] for a twist ``(v, omega)`` of P0 in IF [m/s, rad/s], shape (..., 6)."""
    twist = _as_pose("twist", twist)
    J = jacobian_twist(base_joints, platform_joints, p0_neutral, pose)
    return np.einsum("...ij,...j->...i", J, twist)


def leg_rates(base_joints, platform_joints, p0_neutral, pose, pose_rate) -> np.ndarray:
    """Leg rates [m/s] for a pose rate (translation rates and Euler rates) [m/s, rad/s]."""
    pose_rate = _as_pose("pose_rate", pose_rate)
    J = jacobian_pose(base_joints, platform_joints, p0_neutral, pose)
    return np.einsum("...ij,...j->...i", J, pose_rate)


def _joint_motion(base_joints, platform_joints, p0_neutral, pose, pose_rate, pose_accel):
    """Leg vectors, lengths, units and the joint velocity / acceleration in IF."""
    pose = _as_pose("pose", pose)
    pose_rate = _as_pose("pose_rate", pose_rate)
    pose_accel = _as_pose("pose_accel", pose_accel)
    L, r = _vectors(np.asarray(base_joints, float), np.asarray(platform_joints, float),
                    np.asarray(p0_neutral, float), pose)
    angles, rates = pose[..., 3:6], pose_rate[..., 3:6]
    omega = frames.angular_velocity(angles, rates)
    alpha = frames.angular_acceleration(angles, rates, pose_accel[..., 3:6])
    omega_b = np.broadcast_to(omega[..., None, :], r.shape)
    alpha_b = np.broadcast_to(alpha[..., None, :], r.shape)
    w_x_r = _cross(omega_b, r)
    v_joint = pose_rate[..., None, 0:3] + w_x_r
    a_joint = pose_accel[..., None, 0:3] + _cross(alpha_b, r) + _cross(omega_b, w_x_r)
    l = np.sqrt(np.einsum("...ij,...ij->...i", L, L))
    n = L / l[..., None]
    return l, n, v_joint, a_joint


def leg_accelerations(base_joints, platform_joints, p0_neutral, pose, pose_rate,
                      pose_accel) -> np.ndarray:
    """Exact leg accelerations [m/s^2], shape (..., 6).

    Differentiating ``l^2 = L . L`` twice gives ``l_dot^2 + l l_ddot = |v_P|^2 + L . a_P``, so
    ``l_ddot_i = n_i . a_Pi + (|v_Pi|^2 - l_dot_i^2) / l_i`` with ``v_Pi = v + omega x r_i`` and
    ``a_Pi = a + alpha x r_i + omega x (omega x r_i)`` the velocity and acceleration of platform
    joint ``i`` (``r_i = R a_i``); ``omega`` and ``alpha`` come from the Euler rates and
    accelerations via :func:`motioncue.frames.angular_velocity` / ``angular_acceleration``.
    The second term is the centripetal part that a linearised model (``J_pose @ pose_accel``)
    misses.

    Parameters
    ----------
    pose, pose_rate, pose_accel : array_like, shape (..., 6)
        Pose [m, rad], its rate [m/s, rad/s] and its second derivative [m/s^2, rad/s^2].
    """
    return leg_motion(base_joints, platform_joints, p0_neutral, pose, pose_rate, pose_accel)[2]


def acceleration_scale(a0, a1, cap: float) -> float:
    """The largest ``s`` in [0, 1] with ``|a0 + s (a1 - a0)| <= cap`` on every leg.

    At a fixed pose and pose rate the leg accelerations are affine in the pose acceleration:
    ``a0`` at none, ``a1`` at the full ``pose_accel`` (:func:`leg_accelerations`), so ``s
    pose_accel`` is the command scaled until no leg exceeds ``cap`` [m/s^2]. It is 0 where the
    velocity terms ``a0`` alone already exceed ``cap``.
    """
    a0 = np.asarray(a0, dtype=float)
    d = np.asarray(a1, dtype=float) - a0
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(d > 0, (cap - a0) / d, np.where(d < 0, (-cap - a0) / d, np.inf))
    return float(np.clip(np.min(room), 0.0, 1.0))


def leg_motion(base_joints, platform_joints, p0_neutral, pose, pose_rate,
               pose_accel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leg lengths [m], rates [m/s] and exact accelerations [m/s^2], shape (..., 6) each.

    The same numbers as :func:`leg_lengths`, :func:`leg_rates` and :func:`leg_accelerations`
    from one evaluation of the leg vectors (the emulator's set-points need all three at every
    servo substep): ``l_dot_i = n_i . v_Pi``, which equals ``J_pose @ pose_rate``.
    """
    l, n, v_joint, a_joint = _joint_motion(base_joints, platform_joints, p0_neutral, pose,
                                           pose_rate, pose_accel)
    l_dot = np.einsum("...ij,...ij->...i", n, v_joint)
    v_sq = np.einsum("...ij,...ij->...i", v_joint, v_joint)
    return l, l_dot, np.einsum("...ij,...ij->...i", n, a_joint) + (v_sq - l_dot**2) / l


def pose_motion_from_leg_motion(base_joints, platform_joints, p0_neutral, pose, leg_rate,
                                leg_accel) -> tuple[np.ndarray, np.ndarray]:
    """Pose rate and acceleration that give the leg rates and accelerations at ``pose``.

    :func:`pose_rate_from_leg_rates` then :func:`pose_accel_from_leg_accels` with one pose
    Jacobian for both (``l_dot = J q_dot``; ``l_ddot = J q_ddot + c(q, q_dot)``, ``c`` the leg
    accelerations at zero pose acceleration). Pose shape (6,).
    """
    pose = _as_pose("pose", pose)
    L, r = _vectors(np.asarray(base_joints, float), np.asarray(platform_joints, float),
                    np.asarray(p0_neutral, float), pose)
    l, n, J = _twist_rows(L, r)
    J = _pose_from_twist_jacobian(J, pose[..., 3:6])
    rate = np.linalg.solve(J, np.asarray(leg_rate, float))
    angles, rates = pose[3:6], rate[3:6]
    omega = frames.angular_velocity(angles, rates)
    # the joints' acceleration at zero pose acceleration: alpha = dE/dt beta_dot only
    alpha = frames.angular_acceleration(angles, rates, np.zeros(3))
    w_x_r = _cross(np.broadcast_to(omega, r.shape), r)
    v_joint = rate[0:3] + w_x_r
    a_joint = _cross(np.broadcast_to(alpha, r.shape), r) + _cross(np.broadcast_to(omega, r.shape), w_x_r)
    l_dot = np.einsum("ij,ij->i", n, v_joint)
    c = np.einsum("ij,ij->i", n, a_joint) + (np.einsum("ij,ij->i", v_joint, v_joint) - l_dot**2) / l
    return rate, np.linalg.solve(J, np.asarray(leg_accel, float) - c)


def pose_rate_from_leg_rates(base_joints, platform_joints, p0_neutral, pose,
                             leg_rate) -> np.ndarray:
    """Pose rate [m/s, rad/s] that produces the leg rates ``leg_rate`` [m/s] at ``pose``.

    Solves ``J_pose @ pose_rate = leg_rate`` (``np.linalg.solve``, batched).
    """
    leg_rate = _as_pose("leg_rates", leg_rate)
    J = jacobian_pose(base_joints, platform_joints, p0_neutral, pose)
    J, rhs = np.broadcast_arrays(J, leg_rate[..., None])
    return np.linalg.solve(J, rhs)[..., 0]


def pose_accel_from_leg_accels(base_joints, platform_joints, p0_neutral, pose, pose_rate,
                               leg_accel) -> np.ndarray:
    """Pose acceleration [m/s^2, rad/s^2] giving leg accelerations ``leg_accel`` [m/s^2].

    The leg accelerations are affine in the pose acceleration,
    ``l_ddot = J_pose @ pose_accel + c(pose, pose_rate)`` with ``c`` the leg accelerations at
    zero pose acceleration, so ``pose_accel = solve(J_pose, l_ddot - c)``.
    """
    leg_accel = _as_pose("leg_accels", leg_accel)
    pose_rate = _as_pose("pose_rate", pose_rate)
    c = leg_accelerations(base_joints, platform_joints, p0_neutral, pose, pose_rate,
                          np.zeros_like(pose_rate))
    J = jacobian_pose(base_joints, platform_joints, p0_neutral, pose)
    J, rhs = np.broadcast_arrays(J, (leg_accel - c)[..., None])
    return np.linalg.solve(J, rhs)[..., 0]


# --------------------------------------------------------------------------------------------
# CasADi path (the nonlinear MPC puts these inside its model)
# --------------------------------------------------------------------------------------------

def _casadi_legs(base_joints, platform_joints, p0_neutral, pose):
    import casadi as ca

    R = frames.rotation_matrix(pose[3:6])
    t = pose[0:3] + ca.DM(np.asarray(p0_neutral, float).reshape(3, 1))
    b = np.asarray(base_joints, float)
    a = np.asarray(platform_joints, float)
    r = [ca.mtimes(R, ca.DM(a[i].reshape(3, 1))) for i in range(6)]
    L = [t + r[i] - ca.DM(b[i].reshape(3, 1)) for i in range(6)]
    return ca, L, r


def leg_lengths_expr(base_joints, platform_joints, p0_neutral, pose):
    """Leg lengths for a CasADi pose (SX/MX, shape (6, 1)) or a numpy pose.

    The same formula as :func:`leg_lengths` (eq. 25-26, ``frames.rotation_matrix``): with a
    CasADi ``pose`` it returns a (6, 1) expression, with an array it returns
    :func:`leg_lengths` ``(..., 6)``.

    Examples
    --------
    >>> import casadi as ca
    >>> from motioncue.platform import StewartPlatform
    >>> g = StewartPlatform.preset("davsi").geometry
    >>> q = ca.SX.sym("q", 6)
    >>> expr = leg_lengths_expr(g.base_joints, g.platform_joints, g.p0_neutral, q)
    >>> expr.shape
    (6, 1)
    """
    if not _is_casadi(pose):
        return leg_lengths(base_joints, platform_joints, p0_neutral, pose)
    ca, L, _ = _casadi_legs(base_joints, platform_joints, p0_neutral, pose)
    return ca.vertcat(*[ca.sqrt(ca.dot(Li, Li)) for Li in L])


def leg_rates_expr(base_joints, platform_joints, p0_neutral, pose, pose_rate):
    """Leg rates ``J_pose @ pose_rate`` [m/s] for CasADi (6, 1) expressions or numpy arrays.

    Written as ``l_dot_i = n_i . (v + omega x R a_i)`` with
    ``omega = frames.angular_velocity(angles, euler_rates)`` (eq. 28-29 / A.13).
    """
    if not (_is_casadi(pose) or _is_casadi(pose_rate)):
        return leg_rates(base_joints, platform_joints, p0_neutral, pose, pose_rate)
    ca, L, r = _casadi_legs(base_joints, platform_joints, p0_neutral, pose)
    omega = frames.angular_velocity(pose[3:6], pose_rate[3:6])
    v = pose_rate[0:3]
    rates = [ca.dot(Li, v + ca.cross(omega, ri)) / ca.sqrt(ca.dot(Li, Li))
             for Li, ri in zip(L, r)]
    return ca.vertcat(*rates)


# --------------------------------------------------------------------------------------------
# Forward kinematics (eq. A.14-A.15)
# --------------------------------------------------------------------------------------------

def _check_lengths(lengths, leg_min, leg_max) -> np.ndarray:
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim == 0 or lengths.shape[-1] != 6:
        raise InputDataError("lengths", f"must have shape (..., 6), got shape {lengths.shape}")
    bad = ~np.isfinite(lengths)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        raise InputDataError("lengths", f"is not finite at index {tuple(int(i) for i in idx)}",
                             value=float(lengths[tuple(idx)]))
    outside = (lengths < leg_min) | (lengths > leg_max)
    if np.any(outside):
        idx = tuple(int(i) for i in np.argwhere(outside)[0])
        where = f"sample {idx[:-1]} " if len(idx) > 1 else ""
        raise WorkspaceError(
            f"{where}actuator {idx[-1] + 1}: length {lengths[idx]:.6g} m is outside "
            f"[leg_min, leg_max] = [{leg_min:.6g}, {leg_max:.6g}] m")
    return lengths


def _assembly_problem(L, J, det_sign) -> str | None:
    """Why a converged pose is not the platform's own assembly mode, or None if it is."""
    if np.any(L[..., 2] >= 0.0):
        return "a platform joint is not above its base joint"
    if det_sign != 0 and np.sign(np.linalg.det(J)) != det_sign:
        return "the Jacobian determinant changed sign (another assembly mode)"
    return None


def _canonical_angles(q: np.ndarray) -> np.ndarray:
    """Same rotation with pitch in [-pi/2, pi/2] and roll/yaw in (-pi, pi]."""
    if np.all(np.abs(q[..., 3:6]) <= np.pi / 2):
        return q
    q = q.copy()
    q[..., 3:6] = frames.euler_from_rotation(frames.rotation_matrix(q[..., 3:6]))
    return q


def forward_kinematics(base_joints, platform_joints, p0_neutral, lengths, *, leg_min: float,
                       leg_max: float, guess=None, tol: float = 1e-12, max_iter: int = 50,
                       det_sign: float = 0.0) -> tuple[np.ndarray, int]:
    """Pose whose leg lengths equal ``lengths``, by Newton-Raphson (eq. A.14-A.15).

    Each iteration solves ``J_pose(q) dq = l(q) - l_m`` (``np.linalg.solve``) and steps
    ``q <- q - dq``; if a full step does not reduce ``max|l(q) - l_m|`` the step is halved, so a
    far guess cannot run off. The result is accepted only when ``max|l(q) - l_m| <= tol`` and
    the pose is the platform's own assembly mode: every platform joint above its base joint and,
    when ``det_sign`` is given, ``sign(det J_twist)`` equal to it (its value at neutral).

    Parameters
    ----------
    base_joints, platform_joints, p0_neutral : array_like
        Geometry, see the module docstring [m].
    lengths : array_like, shape (6,)
        Measured leg lengths ``l_m`` [m].
    leg_min, leg_max : float
        Leg range [m]; lengths outside it raise :class:`WorkspaceError`.
    guess : array_like, shape (6,), optional
        Starting pose [m, rad]; neutral (zeros) if None.
    tol : float
        Tolerance on the largest leg-length residual [m].
    max_iter : int
        Newton iterations before :class:`ConvergenceError`.
    det_sign : float
        ``sign(det J_twist)`` of the wanted assembly mode, 0 to skip that check.

    Returns
    -------
    pose : ndarray, shape (6,)
        ``(x, y, z, roll, pitch, yaw)`` [m, rad].
    iterations : int
        Newton steps taken.

    Raises
    ------
    WorkspaceError
        A length is outside ``[leg_min, leg_max]`` (the message names the leg and value).
    ConvergenceError
        No convergence within ``max_iter``, a singular Jacobian, no descent, or convergence
        to another assembly mode (the message gives the residual and iterations).
    """
    lm = _check_lengths(lengths, leg_min, leg_max)
    if lm.shape != (6,):
        raise InputDataError("lengths", f"must have shape (6,), got {lm.shape}; "
                             "use forward_kinematics_batch for batches")
    b = np.asarray(base_joints, float)
    a = np.asarray(platform_joints, float)
    p0 = np.asarray(p0_neutral, float)
    q = np.zeros(6) if guess is None else np.array(_as_pose("guess", guess), dtype=float)
    if q.shape != (6,):
        raise InputDataError("guess", f"must have shape (6,), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputDataError("guess", "is not finite", value=q.tolist())
    L, r = _vectors(b, a, p0, q)
    res = _norms(L) - lm
    rn = float(np.max(np.abs(res)))
    J = None  # twist Jacobian of the last Newton step
    for it in range(max_iter + 1):
        if rn <= tol:
            # the twist Jacobian of the last step, a converged Newton step away, stands in for
            # the final one in the determinant-sign check (saves an evaluation per call)
            if J is None:
                J = _twist_rows(L, r)[2]
            problem = _assembly_problem(L, J, det_sign)
            if problem is not None:
                raise ConvergenceError(
                    f"forward kinematics converged (residual {rn:.3g} m after {it} iterations) "
                    f"to a pose that is not the platform's assembly mode: {problem}; "
                    "give a guess closer to the actual pose")
            return _canonical_angles(q), it
        if it == max_iter:
            break
        J = _twist_rows(L, r)[2]
        Jp = _pose_from_twist_jacobian(J, q[3:6])
        try:
            step = np.linalg.solve(Jp, res)
        except np.linalg.LinAlgError:
            step = None
        if step is None or not np.all(np.isfinite(step)):
            raise ConvergenceError(f"forward kinematics: singular Jacobian at iteration {it} "
                                   f"(residual {rn:.3g} m)")
        alpha = 1.0
        for _ in range(_MAX_HALVINGS):
            q_new = q - alpha * step
            L_new, r_new = _vectors(b, a, p0, q_new)
            res_new = _norms(L_new) - lm
            rn_new = float(np.max(np.abs(res_new)))
            if rn_new < rn or rn_new <= tol:
                break
            alpha *= 0.5
        else:
            raise ConvergenceError(f"forward kinematics: no descent after {it} iterations "
                                   f"(residual {rn:.3g} m, tol {tol:.3g} m)")
        q, L, r, res, rn = q_new, L_new, r_new, res_new, rn_new
    raise ConvergenceError(f"forward kinematics did not converge in {max_iter} iterations "
                           f"(residual {rn:.3g} m, tol {tol:.3g} m)")


def forward_kinematics_batch(base_joints, platform_joints, p0_neutral, lengths, *,
                             leg_min: float, leg_max: float, guess=None, tol: float = 1e-12,
                             max_iter: int = 50, det_sign: float = 0.0
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`forward_kinematics` for lengths of shape (n, 6).

    All samples iterate together (batched ``np.linalg.solve``); each sample halves its own
    step when it does not descend. ``guess`` is (n, 6) or (6,) (neutral if None).

    Returns
    -------
    poses : ndarray, shape (n, 6)
    iterations : ndarray of int, shape (n,)

    Raises
    ------
    WorkspaceError, ConvergenceError
        As :func:`forward_kinematics`; the message names the first failing sample.
    """
    lm = _check_lengths(lengths, leg_min, leg_max)
    if lm.ndim != 2:
        raise InputDataError("lengths", f"must have shape (n, 6), got {lm.shape}")
    n = lm.shape[0]
    b = np.asarray(base_joints, float)
    a = np.asarray(platform_joints, float)
    p0 = np.asarray(p0_neutral, float)
    q = np.zeros((n, 6)) if guess is None else np.array(
        np.broadcast_to(_as_pose("guess", guess), (n, 6)), dtype=float)
    if not np.all(np.isfinite(q)):
        raise InputDataError("guess", "is not finite")
    iters = np.zeros(n, dtype=int)
    L, r = _vectors(b, a, p0, q)
    l, _, J = _twist_rows(L, r)
    res = l - lm
    rn = np.max(np.abs(res), axis=-1)
    for it in range(max_iter):
        active = rn > tol
        if not np.any(active):
            break
        idx = np.flatnonzero(active)
        Jp = _pose_from_twist_jacobian(J[idx], q[idx, 3:6])
        try:
            step = np.linalg.solve(Jp, res[idx][..., None])[..., 0]
        except np.linalg.LinAlgError:
            bad = idx[np.abs(np.linalg.det(Jp)) == 0.0]
            first = int(bad[0]) if bad.size else int(idx[0])
            raise ConvergenceError(f"forward kinematics: singular Jacobian for sample {first} "
                                   f"at iteration {it} (residual {rn[first]:.3g} m)") from None
        if not np.all(np.isfinite(step)):
            first = int(idx[np.flatnonzero(~np.all(np.isfinite(step), axis=-1))[0]])
            raise ConvergenceError(f"forward kinematics: singular Jacobian for sample {first} "
                                   f"at iteration {it} (residual {rn[first]:.3g} m)")
        alpha = np.ones(idx.size)
        pending = np.ones(idx.size, dtype=bool)
        q_new = q[idx].copy()
        for _ in range(_MAX_HALVINGS):
            sel = np.flatnonzero(pending)
            q_try = q[idx[sel]] - alpha[sel, None] * step[sel]
            L_try = _vectors(b, a, p0, q_try)[0]
            rn_try = np.max(np.abs(np.sqrt(np.einsum("...ij,...ij->...i", L_try, L_try))
                                   - lm[idx[sel]]), axis=-1)
            ok = (rn_try < rn[idx[sel]]) | (rn_try <= tol)
            q_new[sel[ok]] = q_try[ok]
            pending[sel[ok]] = False
            alpha[sel[~ok]] *= 0.5
            if not np.any(pending):
                break
        if np.any(pending):
            first = int(idx[np.flatnonzero(pending)[0]])
            raise ConvergenceError(f"forward kinematics: no descent for sample {first} after "
                                   f"{it} iterations (residual {rn[first]:.3g} m)")
        q[idx] = q_new
        iters[idx] += 1
        L, r = _vectors(b, a, p0, q)
        l, _, J = _twist_rows(L, r)
        res = l - lm
        rn = np.max(np.abs(res), axis=-1)
    if np.any(rn > tol):
        first = int(np.flatnonzero(rn > tol)[0])
        raise ConvergenceError(f"forward kinematics did not converge for sample {first} in "
                               f"{max_iter} iterations (residual {rn[first]:.3g} m, "
                               f"tol {tol:.3g} m)")
    below = np.all(L[..., 2] < 0.0, axis=-1)
    same = np.ones(n, dtype=bool) if det_sign == 0 else np.sign(np.linalg.det(J)) == det_sign
    wrong = ~(below & same)
    if np.any(wrong):
        first = int(np.flatnonzero(wrong)[0])
        raise ConvergenceError(
            f"forward kinematics for sample {first} converged (residual {rn[first]:.3g} m after "
            f"{iters[first]} iterations) to a pose that is not the platform's assembly mode; "
            "give a guess closer to the actual pose")
    return _canonical_angles(q), iters

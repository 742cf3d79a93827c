"""The eye-point workspace box of the linear MPC (thesis C.2.2, C.4) and the eye <-> pose maps.

The linear MPC (appendix C) constrains the driver's eye point, not the legs: its position and
velocity must stay in a *constant* axis-aligned box, so that the problem stays a QP. The thesis
(C.4) notes that such a box must be chosen conservatively; here it is computed from the
platform instead of guessed.

What the box guarantees
-----------------------
Let ``d`` be the eye point's displacement from its neutral position in IF [m] and ``beta`` the
platform attitude ``(roll, pitch, yaw)`` [rad]. The platform pose that puts the eye at ``d`` with
attitude ``beta`` is (:func:`pose_from_eye`)::

    P0 - P0_neutral = d + r_d - R(beta) r_d          (r_d: eye point relative to P0 in PF)

Leg ``i`` then is ``L_i = d - c_i(beta)`` with ``c_i = b_i - P0_neutral - r_d - R(beta) (a_i -
r_d)``, so for one attitude the longest and shortest leg over a box ``[lo, hi]`` of ``d`` are
*exact* and cheap: the farthest box corner from ``c_i`` and the distance from ``c_i`` to the box
(:func:`leg_range_over_box`). A box is feasible when, for every attitude of the MPC's angle
bounds, every leg stays in ``[leg_min + margin, leg_max - margin]``.

How the box is found (:func:`compute_eye_box`)
----------------------------------------------
1. The attitude set (the MPC's angle bounds, a box of roll, pitch, yaw) is sampled on a grid
   that includes its 8 corners (``n_angles`` values per axis).
2. Each of the six faces alone: the largest excursion of the eye along that half-axis (a
   segment from 0) that is feasible for every sampled attitude, by bisection, capped by
   ``max_extent``. These give the box's *shape*.
3. The shape is scaled by one factor found by bisection (feasibility is monotone in the
   factor), then each face in turn is pushed out by bisection while the box stays feasible,
   for a few rounds, until no face moves by more than ``tol``: the result is *maximal* (no face
   can move out) though not necessarily of maximum volume. ``symmetric=True`` ties each
   ``lo`` to ``-hi`` (one factor per axis).
4. Verification: the platform's own inverse kinematics (``StewartPlatform.leg_lengths``) on a
   dense grid of box points (faces, edges, corners and interior) times a *different*, finer
   attitude grid (also with the corners). If a leg leaves its range there (an attitude between
   the samples of step 1 was worse), the verification attitudes are added to the set and the
   box is computed again. The smallest leg slack found is stored in :attr:`EyeBox.leg_slack`.

The eye-point velocity bound (:func:`eye_velocity_limit`) comes from the leg speed limit: leg
rate ``l_dot_i = n_i . v_eye + ((R (a_i - r_d)) x n_i) . omega``, whose maximum over a velocity
box and the angular-rate bounds is a sum of absolute values, evaluated on the same pose samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_array, positive_float, positive_int
from ...errors import ConfigError, WorkspaceError
from ...frames import euler_rate_matrix, rotation_matrix
from ...vestibular import TILT_RATE_LIMITS

__all__ = [
    "AttitudeBounds",
    "EyeBox",
    "eye_offset",
    "pose_from_eye",
    "eye_from_pose",
    "pose_motion",
    "leg_range_over_box",
    "compute_eye_box",
    "verify_eye_box",
    "eye_velocity_limit",
    "format_eye_box",
    "print_eye_box",
    "DEFAULT_ANGLE_LOWER",
    "DEFAULT_ANGLE_UPPER",
    "DEFAULT_RATE_LIMITS",
    "DEFAULT_MARGIN",
    "DEFAULT_MAX_EXTENT",
]

_FACES = ("x-", "x+", "y-", "y+", "z-", "z+")
_DEG = np.pi / 180.0

# Defaults of the linear MPC's box (LinearMPCConfig reads them from here, print_eye_box uses them).
#: Smallest roll, pitch, yaw the linear MPC may command [rad].
DEFAULT_ANGLE_LOWER = (-6.0 * _DEG, -6.0 * _DEG, -4.0 * _DEG)
#: Largest roll, pitch, yaw [rad].
DEFAULT_ANGLE_UPPER = (6.0 * _DEG, 6.0 * _DEG, 4.0 * _DEG)
#: Roll, pitch rate bounds (Table 1 of the thesis: 3.0 and 3.6 deg/s) and the yaw rate bound
#: (10 deg/s, a platform choice: yaw does not tilt gravity) [rad/s].
DEFAULT_RATE_LIMITS = (TILT_RATE_LIMITS.roll, TILT_RATE_LIMITS.pitch, 10.0 * _DEG)
#: Distance the box keeps from both leg limits [m].
DEFAULT_MARGIN = 0.01
#: Cap on each face of the box [m]: heave is capped to leave room for surge and sway.
DEFAULT_MAX_EXTENT = (1.0, 1.0, 0.03)


@dataclass(frozen=True)
class AttitudeBounds:
    """A box of platform attitudes ``lower <= (roll, pitch, yaw) <= upper``.

    Attributes
    ----------
    lower : tuple of 3 float
        Smallest roll, pitch, yaw [rad]; each <= 0 (neutral must be inside).
    upper : tuple of 3 float
        Largest roll, pitch, yaw [rad]; each >= 0.
    """

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self):
        lo = finite_array("attitude.lower", self.lower, (3,), unit="rad")
        hi = finite_array("attitude.upper", self.upper, (3,), unit="rad")
        if np.any(lo > 0) or np.any(hi < 0):
            raise ConfigError("attitude", (tuple(lo.tolist()), tuple(hi.tolist())),
                              "lower <= 0 <= upper per axis [rad]")
        if np.any(np.abs(np.concatenate([lo, hi])) >= np.pi / 2):
            raise ConfigError("attitude", (tuple(lo.tolist()), tuple(hi.tolist())), "angles within +-pi/2 [rad]")
        object.__setattr__(self, "lower", tuple(float(v) for v in lo))
        object.__setattr__(self, "upper", tuple(float(v) for v in hi))

    @classmethod
    def symmetric(cls, roll: float, pitch: float, yaw: float) -> AttitudeBounds:
        """``+-roll``, ``+-pitch``, ``+-yaw`` [rad]."""
        return cls((-roll, -pitch, -yaw), (roll, pitch, yaw))

    def grid(self, n: int) -> np.ndarray:
        """``n`` evenly spaced values per axis (corners included), shape (m, 3) [rad].

        An axis with ``lower == upper`` contributes one value, so ``m <= n**3``.
        """
        axes = [np.linspace(lo, hi, n if hi > lo else 1) for lo, hi in zip(self.lower, self.upper)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass(frozen=True)
class EyeBox:
    """Constant box of eye-point displacement and velocity (IF axes, relative to neutral).

    Attributes
    ----------
    lower, upper : ndarray, shape (3,)
        Eye displacement bounds ``lower <= d <= upper`` [m].
    velocity : ndarray, shape (3,)
        Eye velocity bound ``|v| <= velocity`` per axis [m/s].
    attitude : AttitudeBounds
        The attitudes the box is valid for.
    margin : float
        Distance kept from both leg limits [m].
    leg_slack : float
        Smallest ``min(l - leg_min, leg_max - l)`` found in the verification [m] (>= margin).
    platform : str
        Name of the platform.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    attitude: AttitudeBounds
    margin: float
    leg_slack: float
    platform: str = ""

    def __post_init__(self):
        for name in ("lower", "upper", "velocity"):
            arr = finite_array(f"eye_box.{name}", getattr(self, name), (3,), unit="m")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        if np.any(self.lower > 0) or np.any(self.upper < 0) or np.any(self.velocity <= 0):
            raise ConfigError("eye_box", (self.lower.tolist(), self.upper.tolist()),
                              "lower <= 0 <= upper and velocity > 0")

    def as_dict(self) -> dict:
        """Plain numbers (JSON-friendly)."""
        return {"lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "velocity": self.velocity.tolist(), "attitude_lower": list(self.attitude.lower),
                "attitude_upper": list(self.attitude.upper), "margin": self.margin,
                "leg_slack": self.leg_slack, "platform": self.platform}

    def __str__(self) -> str:
        return format_eye_box(self)


# ------------------------------------------------------------------------- eye <-> pose


def eye_offset(angles, eye_point) -> np.ndarray:
    """``R(angles) r_d - r_d``: how far the eye moves when P0 only rotates, shape (..., 3) [m]."""
    r = np.asarray(eye_point, dtype=float)
    return np.einsum("...ij,j->...i", rotation_matrix(angles), r) - r


def pose_from_eye(eye, angles, eye_point) -> np.ndarray:
    """Platform pose with the eye displaced by ``eye`` and attitude ``angles``.

    Parameters
    ----------
    eye : array_like, shape (..., 3)
        Eye displacement from its neutral position, IF [m].
    angles : array_like, shape (..., 3)
        ``(roll, pitch, yaw)`` [rad].
    eye_point : array_like, shape (3,)
        Eye point relative to P0 in PF [m].

    Returns
    -------
    pose : ndarray, shape (..., 6)
        ``(eye - (R r_d - r_d), angles)`` [m, rad].
    """
    eye = np.asarray(eye, dtype=float)
    angles = np.asarray(angles, dtype=float)
    xyz = eye - eye_offset(angles, eye_point)
    return np.concatenate([xyz, np.broadcast_to(angles, xyz.shape)], axis=-1)


def eye_from_pose(pose, eye_point) -> np.ndarray:
    """Eye displacement from neutral in IF [m] at ``pose`` (inverse of :func:`pose_from_eye`)."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., :3] + eye_offset(pose[..., 3:6], eye_point)


def pose_motion(eye0, angles0, eye_velocity0, euler_rates0, eye1, angles1, eye_point,
                dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, pose rate and the constant pose acceleration that reach the next pose in ``dt``.

    The pose rate is exact at the start (``v_P0 = v_eye - omega x R r_d``, Euler rates as
    given); the acceleration ``2 (pose1 - pose0 - rate0 dt) / dt^2`` makes
    ``pose0 + rate0 tau + accel tau^2 / 2`` end at ``pose1``.

    Parameters
    ----------
    eye0, eye1 : array_like, shape (3,)
        Eye displacement now and one sample later, IF [m].
    angles0, angles1 : array_like, shape (3,)
        Attitudes [rad].
    eye_velocity0 : array_like, shape (3,)
        Eye velocity now, IF [m/s].
    euler_rates0 : array_like, shape (3,)
        Euler-angle rates now [rad/s].
    eye_point : array_like, shape (3,)
        Eye point relative to P0 in PF [m].
    dt : float
        Sample time [s].
    """
    # one batched rotation for both samples: this runs every controller step
    ang = np.array([angles0, angles1], dtype=float)
    r = np.asarray(eye_point, dtype=float)
    arm = rotation_matrix(ang) @ r                                   # R r_d, shape (2, 3)
    pose0 = np.concatenate([np.asarray(eye0, dtype=float) - arm[0] + r, ang[0]])
    pose1 = np.concatenate([np.asarray(eye1, dtype=float) - arm[1] + r, ang[1]])
    rates = np.asarray(euler_rates0, dtype=float)
    w = euler_rate_matrix(ang[0]) @ rates
    a = arm[0]
    w_x_arm = np.array([w[1] * a[2] - w[2] * a[1], w[2] * a[0] - w[0] * a[2],
                        w[0] * a[1] - w[1] * a[0]])
    rate0 = np.concatenate([np.asarray(eye_velocity0, dtype=float) - w_x_arm, rates])
    return pose0, rate0, 2.0 * (pose1 - pose0 - rate0 * dt) / dt ** 2


# ------------------------------------------------------------------------- box feasibility


def _centres(geometry, angles: np.ndarray) -> np.ndarray:
    """``c_i(beta)`` with ``L_i = d - c_i``, shape (n_att, 6, 3) [m]."""
    r = np.asarray(geometry.eye_point, dtype=float)
    R = rotation_matrix(angles)                                       # (n, 3, 3)
    rot = np.einsum("nij,kj->nki", R, np.asarray(geometry.platform_joints) - r)
    return (np.asarray(geometry.base_joints) - np.asarray(geometry.p0_neutral) - r)[None] - rot


def leg_range_over_box(geometry, lower, upper, angles) -> tuple[np.ndarray, np.ndarray]:
    """Exact shortest and longest leg over an eye box, for each attitude.

    Parameters
    ----------
    geometry : PlatformGeometry
    lower, upper : array_like, shape (3,)
        Eye displacement box [m].
    angles : array_like, shape (n, 3)
        Attitudes [rad].

    Returns
    -------
    shortest, longest : ndarray, shape (n, 6)
        Leg lengths [m]: the distance from ``c_i`` to the box and to its farthest corner.
    """
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    c = _centres(geometry, np.atleast_2d(np.asarray(angles, dtype=float)))
    far = np.maximum(np.abs(lo - c), np.abs(hi - c))
    near = np.clip(c, lo, hi) - c
    return np.linalg.norm(near, axis=-1), np.linalg.norm(far, axis=-1)


def _feasible(geometry, faces: np.ndarray, centres: np.ndarray, margin: float) -> bool:
    lo, hi = -faces[0::2], faces[1::2]
    far = np.maximum(np.abs(lo - centres), np.abs(hi - centres))
    near = np.clip(centres, lo, hi) - centres
    return bool(np.all(np.linalg.norm(far, axis=-1) <= geometry.leg_max - margin)
                and np.all(np.linalg.norm(near, axis=-1) >= geometry.leg_min + margin))


def _bisect(ok, lo: float, hi: float, tol: float) -> float:
    """Largest value in [lo, hi] with ``ok`` true, for a monotone ``ok`` with ``ok(lo)``."""
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _largest_box(geometry, centres, margin, symmetric, tol, caps=None, reach=2.0) -> np.ndarray:
    feas = lambda f: _feasible(geometry, f, centres, margin)  # noqa: E731
    if not feas(np.zeros(6)):
        raise WorkspaceError("the neutral eye position is not reachable for every attitude of "
                             "the angle bounds: reduce the MPC's angle bounds or the margin")
    groups = [(0, 1), (2, 3), (4, 5)] if symmetric else [(k,) for k in range(6)]

    def with_group(base, group, value):
        f = base.copy()
        f[list(group)] = value
        return f

    zero = np.zeros(6)
    shape = np.array([0.0] * 6)
    for group in groups:
        cap = reach if caps is None else min(reach, float(caps[group[0]]))
        shape[list(group)] = _bisect(lambda s: feas(with_group(zero, group, s)), 0.0, cap, tol)
    if np.any(shape <= tol):
        raise WorkspaceError(f"no room for the eye point along {_FACES[int(np.argmin(shape))]} "
                             "for every attitude of the angle bounds")
    faces = _bisect(lambda s: feas(s * shape), 0.0, 1.0, tol / float(shape.max())) * shape
    for _ in range(20):
        moved = 0.0
        for group in groups:
            start = faces[group[0]]
            best = _bisect(lambda s: feas(with_group(faces, group, s)), start,
                           shape[group[0]], tol)
            moved = max(moved, best - start)
            faces = with_group(faces, group, best)
        if moved <= tol:
            break
    return faces


def verify_eye_box(platform, lower, upper, attitude: AttitudeBounds, n_points: int = 7,
                   n_angles: int = 8) -> float:
    """Smallest leg slack [m] on a dense grid of box points x attitudes, by the platform's IK.

    Slack is ``min(l - leg_min, leg_max - l)`` over ``n_points**3`` box points (corners, edges,
    faces and interior) times ``n_angles**3`` attitudes (corners included); negative means a
    leg out of range.
    """
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    axes = [np.linspace(a, b, n_points) for a, b in zip(lo, hi)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    att = attitude.grid(n_angles)
    g = platform.geometry
    slack = np.inf
    for chunk in np.array_split(att, max(1, att.shape[0] // 64)):
        poses = pose_from_eye(pts[None, :, :], chunk[:, None, :], g.eye_point)
        legs = platform.leg_lengths(poses)
        slack = min(slack, float(np.min(np.minimum(legs - g.leg_min, g.leg_max - legs))))
    return slack


def compute_eye_box(platform, attitude: AttitudeBounds, margin: float = 0.01, *,
                    rate_limits=None, velocity_shape=None,
                    velocity_margin: float = 0.05, symmetric: bool = False,
                    max_extent=None, n_angles: int = 7, tol: float = 1e-4) -> EyeBox:
    """The largest (maximal) eye box reachable for every attitude in ``attitude``.

    Parameters
    ----------
    platform : StewartPlatform
    attitude : AttitudeBounds
        Attitudes the MPC may command [rad].
    margin : float
        Distance kept from both leg limits [m].
    rate_limits : array_like, shape (3,), optional
        Largest roll, pitch, yaw (Euler) rates the MPC may command [rad/s], for the velocity
        bound; default Table 1's 3.0 and 3.6 deg/s for roll and pitch and 10 deg/s for yaw
        (the :class:`~motioncue.cueing.lmpc.LinearMPCConfig` defaults).
    velocity_shape : array_like, shape (3,), optional
        Ratio of the three velocity bounds; default the platform's datasheet velocities
        (davsi: Table 3, 0.81 / 0.81 / 0.61 m/s) or equal.
    velocity_margin : float
        Fraction of the leg speed limit kept in reserve [-].
    symmetric : bool
        Force ``lower = -upper``.
    max_extent : array_like, shape (3,), optional
        Cap on ``|lower|`` and ``upper`` per axis [m] (e.g. little heave, more surge and sway).
    n_angles : int
        Attitude grid values per axis for the search (corners included).
    tol : float
        Bisection tolerance [m].

    Returns
    -------
    EyeBox
    """
    margin = positive_float("margin", margin, unit="m", allow_zero=True)
    n_angles = positive_int("n_angles", n_angles, minimum=2)
    tol = positive_float("tol", tol, unit="m")
    if not isinstance(attitude, AttitudeBounds):
        raise ConfigError("attitude", attitude, "an AttitudeBounds")
    g = platform.geometry
    caps = None if max_extent is None else np.repeat(
        finite_array("max_extent", max_extent, (3,), unit="m"), 2)
    att = attitude.grid(n_angles)
    for _ in range(4):
        faces = _largest_box(g, _centres(g, att), margin, symmetric, tol, caps)
        lower, upper = -faces[0::2], faces[1::2]
        n_verify = n_angles + 1
        slack = verify_eye_box(platform, lower, upper, attitude, n_angles=n_verify)
        if slack >= margin - 1e-9:
            break
        att = np.concatenate([att, attitude.grid(n_verify), attitude.grid(2 * n_angles + 1)])
    else:  # pragma: no cover - the loop converges within two rounds for sensible bounds
        raise WorkspaceError(f"eye box verification failed: leg slack {slack:.4g} m < {margin} m")
    if rate_limits is None:
        rate_limits = (*TILT_RATE_LIMITS.as_array()[:2], np.deg2rad(10.0))
    velocity = eye_velocity_limit(platform, lower, upper, attitude, rate_limits,
                                  shape=velocity_shape, reserve=velocity_margin)
    return EyeBox(lower=lower, upper=upper, velocity=velocity, attitude=attitude,
                  margin=margin, leg_slack=slack, platform=getattr(platform, "name", ""))


def eye_velocity_limit(platform, lower, upper, attitude: AttitudeBounds, rate_limits,
                       shape=None, reserve: float = 0.05, n_points: int = 5,
                       n_angles: int = 5) -> np.ndarray:
    """Per-axis eye velocity bound [m/s] that keeps every leg under its speed limit.

    For each sampled pose (box points x attitudes) and leg, the largest leg rate over the box
    ``|v_k| <= s shape_k`` and the Euler-rate bounds ``|beta_dot_k| <= rate_limits_k`` is
    ``s sum_k |n_ik| shape_k + sum_k |(E^T w_i)_k| rate_limits_k`` with
    ``w_i = (R (a_i - r_d)) x n_i`` (leg rate ``n_i . v_eye + w_i . omega``, ``omega = E
    beta_dot``); ``s`` is the largest factor that keeps it below ``(1 - reserve)`` times the
    leg speed limit everywhere.
    """
    g = platform.geometry
    rates = finite_array("rate_limits", rate_limits, (3,), unit="rad/s")
    if shape is None:
        ref = getattr(platform.limits, "reference", None)
        shape = ref.velocity_max[:3] if ref is not None else np.ones(3)
    shape = finite_array("velocity_shape", shape, (3,))
    if np.any(shape <= 0):
        raise ConfigError("velocity_shape", shape.tolist(), "three values > 0")
    axes = [np.linspace(a, b, n_points) for a, b in zip(lower, upper)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    att = attitude.grid(n_angles)
    poses = pose_from_eye(pts[None, :, :], att[:, None, :], g.eye_point).reshape(-1, 6)
    n = platform.leg_units(poses)                                   # (m, 6, 3)
    R = rotation_matrix(poses[:, 3:6])
    arm = np.einsum("mij,kj->mki", R, np.asarray(g.platform_joints) - np.asarray(g.eye_point))
    w = np.cross(arm, n)                                            # (m, 6, 3)
    E = euler_rate_matrix(poses[:, 3:6])                            # (m, 3, 3)
    rot = np.abs(np.einsum("mji,mkj->mki", E, w)) @ rates           # (m, 6)
    lin = np.abs(n) @ shape                                         # (m, 6)
    budget = (1.0 - reserve) * g.leg_velocity_max - rot
    if np.any(budget <= 0):
        raise WorkspaceError("the angular-rate bounds alone use the whole leg speed limit")
    return float(np.min(budget / lin)) * shape


# ------------------------------------------------------------------------- printing


def format_eye_box(box: EyeBox) -> str:
    """A small table of the box, its velocity bound and the attitudes it holds for."""
    deg = 180.0 / np.pi
    lines = [f"eye-point box{f' ({box.platform})' if box.platform else ''}: displacement from "
             f"the neutral eye point, IF axes",
             f"  {'axis':<6}{'lower [m]':>11}{'upper [m]':>11}{'|v| [m/s]':>11}"]
    for k, name in enumerate("xyz"):
        lines.append(f"  {name:<6}{box.lower[k]:>11.4f}{box.upper[k]:>11.4f}"
                     f"{box.velocity[k]:>11.4f}")
    lo, hi = box.attitude.lower, box.attitude.upper
    lines.append("  valid for roll [{:.1f}, {:.1f}] deg, pitch [{:.1f}, {:.1f}] deg, yaw "
                 "[{:.1f}, {:.1f}] deg".format(lo[0] * deg, hi[0] * deg, lo[1] * deg,
                                                hi[1] * deg, lo[2] * deg, hi[2] * deg))
    lines.append(f"  leg margin {box.margin * 1000:.1f} mm, smallest verified leg slack "
                 f"{box.leg_slack * 1000:.1f} mm")
    return "\n".join(lines)


def print_eye_box(platform=None, attitude: AttitudeBounds | None = None, **kwargs) -> EyeBox:
    """Compute the eye box and print it; returns the box.

    Defaults are those of :class:`~motioncue.cueing.lmpc.LinearMPCConfig` (davsi platform,
    :data:`DEFAULT_ANGLE_LOWER` / :data:`DEFAULT_ANGLE_UPPER`, :data:`DEFAULT_RATE_LIMITS`,
    :data:`DEFAULT_MARGIN`, :data:`DEFAULT_MAX_EXTENT`); ``kwargs`` go to
    :func:`compute_eye_box`.

    Examples
    --------
    >>> box = print_eye_box()          # doctest: +SKIP
    eye-point box (davsi): displacement from the neutral eye point, IF axes
    ...
    """
    if platform is None:
        from ...platform import StewartPlatform

        platform = StewartPlatform.preset("davsi")
    kwargs.setdefault("margin", DEFAULT_MARGIN)
    kwargs.setdefault("rate_limits", np.array(DEFAULT_RATE_LIMITS))
    kwargs.setdefault("max_extent", DEFAULT_MAX_EXTENT)
    attitude = attitude or AttitudeBounds(DEFAULT_ANGLE_LOWER, DEFAULT_ANGLE_UPPER)
    box = compute_eye_box(platform, attitude, **kwargs)
    print(format_eye_box(box))
    return box

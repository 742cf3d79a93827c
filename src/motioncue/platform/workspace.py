"""Workspace of a Stewart platform: single-axis excursions, reachability, leg-rate demand.

The thesis limits the *actuator* workspace (section 3.2): a pose is reachable when every leg
length lies in ``[leg_min, leg_max]``. The single-axis excursions (each axis alone, the others
at neutral) are what datasheets such as the thesis' Table 3 print; they are computed here from
the geometry by bracketing the first leg that reaches a limit and refining with Brent's method.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import WorkspaceError
from . import kinematics
from .geometry import AXES, PerformanceReference, PlatformGeometry

__all__ = [
    "AxisExcursion",
    "ExcursionTable",
    "single_axis_excursions",
    "is_reachable",
    "check_reachable",
    "leg_demand",
]

Bound = Literal["leg_min", "leg_max", "none"]

#: Bracketing steps: fine enough that no leg can leave and re-enter its range within one step.
_STEP = (0.005,) * 3 + (np.deg2rad(0.25),) * 3
#: Search caps [m, rad]; pitch stays clear of the Z-Y-X gimbal lock at 90 deg.
_CAP = (5.0,) * 3 + (np.deg2rad(89.0),) * 3


@dataclass(frozen=True)
class AxisExcursion:
    """Range of one pose axis with the other five at neutral."""

    axis: str
    """Axis name: surge, sway, heave, roll, pitch or yaw."""
    minimum: float
    """Lower limit [m or rad] (``-inf`` if no leg limits it within the search cap)."""
    maximum: float
    """Upper limit [m or rad]."""
    minimum_leg: int | None
    """Index (0-based; messages and plots say actuator ``index + 1``) of the leg that reaches its limit at ``minimum``."""
    minimum_bound: Bound
    """Which limit of that leg: ``"leg_min"`` or ``"leg_max"``."""
    maximum_leg: int | None
    """Index (0-based; actuator ``index + 1``) of the leg that reaches its limit at ``maximum``."""
    maximum_bound: Bound
    """Which limit of that leg."""

    @property
    def range(self) -> float:
        """``maximum - minimum`` [m or rad]."""
        return self.maximum - self.minimum

    @property
    def rotational(self) -> bool:
        """True for roll, pitch and yaw."""
        return self.axis in AXES[3:]


@dataclass(frozen=True)
class ExcursionTable:
    """Single-axis excursions of all six axes, indexable by axis name."""

    axes: tuple[AxisExcursion, ...]
    """One entry per axis, in pose order."""

    def __getitem__(self, axis: str) -> AxisExcursion:
        for entry in self.axes:
            if entry.axis == axis:
                return entry
        raise KeyError(axis)

    def __iter__(self) -> Iterator[AxisExcursion]:
        return iter(self.axes)

    def as_dict(self) -> dict[str, tuple[float, float]]:
        """``{axis: (minimum, maximum)}`` [m, rad]."""
        return {e.axis: (e.minimum, e.maximum) for e in self.axes}

    @property
    def minimum(self) -> np.ndarray:
        """Lower limits in pose order, shape (6,) [m, rad]."""
        return np.array([e.minimum for e in self.axes])

    @property
    def maximum(self) -> np.ndarray:
        """Upper limits in pose order, shape (6,) [m, rad]."""
        return np.array([e.maximum for e in self.axes])

    def format(self, reference: PerformanceReference | None = None) -> str:
        """Text table (metres and degrees); with ``reference``, its ranges and the difference."""
        # the unit sits with the axis name, so no column runs into it
        head = f"{'axis':<11} {'min':>9} {'max':>9} {'range':>8}  {'limited by (min / max)':<39}"
        if reference is not None:
            head += f" {'ref min':>8} {'ref max':>8} {'ref range':>9} {'diff':>7}"
        lines = [head]
        for k, e in enumerate(self.axes):
            s, unit = (np.rad2deg(1.0), "deg") if e.rotational else (1.0, "m")
            why = (f"actuator {_n(e.minimum_leg)} {e.minimum_bound} / "
                   f"actuator {_n(e.maximum_leg)} {e.maximum_bound}")
            line = (f"{e.axis + ' [' + unit + ']':<11} {e.minimum * s:>9.4f} {e.maximum * s:>9.4f} "
                    f"{e.range * s:>8.4f}  {why:<39}")
            if reference is not None:
                rng = reference.excursion_range[k]
                line += (f" {reference.excursion_min[k] * s:>8.3f} "
                         f"{reference.excursion_max[k] * s:>8.3f} {rng * s:>9.3f} "
                         f"{(e.range - rng) / rng:>+7.1%}")
            lines.append(line)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.format()


def _margin(geometry: PlatformGeometry, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the nearer leg limit (negative outside), per pose and leg [m]."""
    l = kinematics.leg_lengths(geometry.base_joints, geometry.platform_joints,
                               geometry.p0_neutral, poses)
    return np.minimum(l - geometry.leg_min, geometry.leg_max - l), l


def _one_side(geometry: PlatformGeometry, k: int, sign: float, xtol: float):
    from scipy.optimize import brentq  # scipy only when excursions are computed

    step, cap = _STEP[k], _CAP[k]
    n = int(np.ceil(cap / step))
    s = np.linspace(0.0, n * step, n + 1)
    poses = np.zeros((n + 1, 6))
    poses[:, k] = sign * s
    # one vectorised pass over the whole bracket grid, then Brent on the first sign change
    inside = np.all(_margin(geometry, poses)[0] > 0.0, axis=-1)
    if inside.all():
        return sign * np.inf, None, "none"
    j = int(np.argmin(inside))  # first sample outside; sample j - 1 is inside

    def worst(u: float) -> float:
        pose = np.zeros(6)
        pose[k] = sign * u
        return float(np.min(_margin(geometry, pose)[0]))

    root = brentq(worst, s[j - 1], s[j], xtol=xtol, rtol=4 * np.finfo(float).eps)
    pose = np.zeros(6)
    pose[k] = sign * root
    m, l = _margin(geometry, pose)
    leg = int(np.argmin(m))
    bound: Bound = "leg_max" if abs(l[leg] - geometry.leg_max) < abs(l[leg] - geometry.leg_min) \
        else "leg_min"
    return sign * root, leg, bound


def single_axis_excursions(geometry: PlatformGeometry, xtol: float = 1e-12) -> ExcursionTable:
    """Excursions of each axis alone (others at neutral) from the leg limits.

    For each axis and direction the pose is stepped outwards (5 mm / 0.25 deg) until a leg
    leaves ``[leg_min, leg_max]``; the crossing is then found with ``scipy.optimize.brentq`` on
    the smallest leg margin, to ``xtol`` [m or rad] (the default, 1e-12, is far below the 1e-9
    needed for reporting). The leg that reaches its limit is recorded.
    """
    axes = []
    for k, name in enumerate(AXES):
        lo, lo_leg, lo_bound = _one_side(geometry, k, -1.0, xtol)
        hi, hi_leg, hi_bound = _one_side(geometry, k, +1.0, xtol)
        axes.append(AxisExcursion(name, lo, hi, lo_leg, lo_bound, hi_leg, hi_bound))
    return ExcursionTable(tuple(axes))


def is_reachable(geometry: PlatformGeometry, pose, margin: float = 0.0) -> np.ndarray:
    """Whether every leg lies in ``[leg_min + margin, leg_max - margin]`` at ``pose``.

    Parameters
    ----------
    pose : array_like, shape (..., 6)
        Poses [m, rad].
    margin : float
        Extra distance kept from both leg limits [m].

    Returns
    -------
    ndarray of bool, shape (...)
    """
    return np.all(_margin(geometry, pose)[0] >= margin, axis=-1)


def _n(leg: int | None) -> str:
    """The actuator's number as users see it (1-6, as the plots name them), or ``-``."""
    return "-" if leg is None else str(leg + 1)


def check_reachable(geometry: PlatformGeometry, pose, margin: float = 0.0) -> None:
    """Raise :class:`WorkspaceError` naming the first pose and leg that are out of range."""
    m, l = _margin(geometry, pose)
    bad = m < margin
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"pose {idx[:-1]}: " if len(idx) > 1 else ""
        raise WorkspaceError(
            f"{where}actuator {idx[-1] + 1} length {l[idx]:.6g} m is outside "
            f"[{geometry.leg_min + margin:.6g}, {geometry.leg_max - margin:.6g}] m "
            f"(leg range [{geometry.leg_min:g}, {geometry.leg_max:g}] m, margin {margin:g} m)")


def leg_demand(geometry: PlatformGeometry, velocity_max, acceleration_max,
               excursions: ExcursionTable | None = None, samples: int = 201
               ) -> tuple[float, float]:
    """Largest leg speed and acceleration needed for single-axis velocities / accelerations.

    For each axis ``k`` alone, at ``samples`` poses across its excursion range (others at
    neutral), the axis moves at ``velocity_max[k]`` with acceleration ``+-acceleration_max[k]``;
    the exact leg rates (``J_pose @ pose_rate``) and leg accelerations (with the centripetal
    term, :func:`kinematics.leg_accelerations`) are evaluated and their largest magnitudes over
    all legs, poses, signs and axes returned. This is how the davsi preset's leg speed and
    acceleration limits were derived from the thesis' Table 3.

    Returns
    -------
    (leg_speed, leg_acceleration) : tuple of float
        [m/s], [m/s^2].
    """
    velocity_max = np.asarray(velocity_max, float)
    acceleration_max = np.asarray(acceleration_max, float)
    table = excursions if excursions is not None else single_axis_excursions(geometry)
    g = geometry
    speed = accel = 0.0
    for k, e in enumerate(table):
        poses = np.zeros((samples, 6))
        poses[:, k] = np.linspace(e.minimum, e.maximum, samples)
        rate = np.zeros((samples, 6))
        rate[:, k] = velocity_max[k]
        lr = kinematics.leg_rates(g.base_joints, g.platform_joints, g.p0_neutral, poses, rate)
        speed = max(speed, float(np.max(np.abs(lr))))
        for sign in (-1.0, 1.0):
            acc = np.zeros((samples, 6))
            acc[:, k] = sign * acceleration_max[k]
            la = kinematics.leg_accelerations(g.base_joints, g.platform_joints, g.p0_neutral,
                                              poses, rate, acc)
            accel = max(accel, float(np.max(np.abs(la))))
    return speed, accel

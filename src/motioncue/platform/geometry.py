"""Platform geometry, leg limits and datasheet figures, validated on construction.

:class:`PlatformGeometry` holds what the kinematics needs (joints, neutral P0, leg limits, eye
point); :class:`PerformanceReference` holds a datasheet's single-axis figures (for the davsi
preset, the thesis' Table 3) for comparison only; :class:`PlatformLimits` bundles both for
``StewartPlatform.limits``.

Frames (docs/frames.md): IF at the base centroid, PF at the moving-plate centroid P0 with the axes
of IF at neutral; x forward, y right, z **down**; angles in a horizontal plane run from +x
towards +y.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import finite_array, finite_float, positive_float
from ..errors import ConfigError
from . import kinematics

__all__ = [
    "AXES",
    "PlatformGeometry",
    "PerformanceReference",
    "PlatformLimits",
    "MIN_JOINT_SPACING",
    "LEG_CLEARANCE",
    "MAX_NEUTRAL_CONDITION",
]

#: Names of the six pose components, in pose order.
AXES = ("surge", "sway", "heave", "roll", "pitch", "yaw")

#: Two joints of the same frame closer than this are treated as coincident [m].
MIN_JOINT_SPACING = 1e-3
#: Smallest distance allowed between two leg axes at neutral [m]. Real legs are tubes a few
#: centimetres thick; axes closer than this mean the legs cross or touch (a wrong row order).
LEG_CLEARANCE = 0.02
#: Largest condition number of the twist Jacobian at neutral. The davsi preset has about 1.7;
#: beyond this the platform is (near-)singular at neutral and cannot be controlled there.
MAX_NEUTRAL_CONDITION = 1e6


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.flags.writeable = False
    return arr


def _segment_distance(p1, q1, p2, q2) -> float:
    """Smallest distance [m] between segments p1-q1 and p2-q2.

    The squared distance is convex in the two segment parameters (s, t) in [0, 1]^2, so its
    minimum is the unconstrained critical point if that lies inside the square, else on an edge
    where one parameter is 0 or 1 and the other is the clamped projection.
    """
    d1, d2, w = q1 - p1, q2 - p2, p1 - p2
    a, b, c = d1 @ d1, d1 @ d2, d2 @ d2
    d, e = d1 @ w, d2 @ w
    candidates = []
    den = a * c - b * b
    if den > 1e-14 * a * c:
        s, t = (b * e - c * d) / den, (a * e - b * d) / den
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            candidates.append((s, t))
    for s in (0.0, 1.0):
        candidates.append((s, min(max((e + b * s) / c, 0.0), 1.0)))
    for t in (0.0, 1.0):
        candidates.append((min(max((b * t - d) / a, 0.0), 1.0), t))
    return min(float(np.linalg.norm(w + s * d1 - t * d2)) for s, t in candidates)


@dataclass(frozen=True, eq=False)
class PlatformGeometry:
    """Joint layout and actuator limits of a 6-6 Stewart platform.

    Row ``i`` of ``base_joints`` and row ``i`` of ``platform_joints`` are the two ends of leg
    ``i``; legs are numbered from 0 in that order everywhere (arrays and messages).
    Construction checks every field and the assembled platform at neutral, and raises
    :class:`~motioncue.errors.ConfigError` naming the field.

    Examples
    --------
    >>> g = PlatformGeometry.symmetric(
    ...     1.613, (60, 180, 300), 2.3, 1.059, (0, 120, 240), 17.7, 1.182, 0.397,
    ...     1.297, 1.937, leg_velocity_max=0.64, leg_acceleration_max=8.5,
    ...     eye_point=(0.0, 0.0, -0.7), name="davsi")
    >>> g.neutral_legs.round(3).tolist()
    [1.582, 1.582, 1.582, 1.582, 1.582, 1.582]
    """

    name: str
    """Name of the platform, e.g. ``"davsi"``."""
    base_joints: np.ndarray
    """Base joints ``b_i`` in IF, shape (6, 3) [m]."""
    platform_joints: np.ndarray
    """Platform joints ``a_i`` in PF relative to P0, shape (6, 3) [m]."""
    p0_neutral: np.ndarray
    """Position of P0 in IF at the neutral pose, shape (3,) [m] (z < 0: above the base)."""
    leg_min: float
    """Shortest leg length [m]."""
    leg_max: float
    """Longest leg length [m]."""
    leg_velocity_max: float
    """Largest leg speed |l_dot| [m/s]."""
    leg_acceleration_max: float
    """Largest leg acceleration |l_ddot| [m/s^2]."""
    eye_point: np.ndarray
    """Driver's eye point relative to P0 in PF, shape (3,) [m]; ``(0, 0, -0.7)`` is 0.7 m above
    P0 (the davsi default)."""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ConfigError("name", self.name, "a non-empty string")
        set_ = object.__setattr__
        set_(self, "base_joints", _readonly(finite_array("base_joints", self.base_joints, (6, 3),
                                                         unit="m")))
        set_(self, "platform_joints",
             _readonly(finite_array("platform_joints", self.platform_joints, (6, 3), unit="m")))
        set_(self, "p0_neutral", _readonly(finite_array("p0_neutral", self.p0_neutral, (3,),
                                                        unit="m")))
        set_(self, "eye_point", _readonly(finite_array("eye_point", self.eye_point, (3,),
                                                       unit="m")))
        for name, unit in (("leg_min", "m"), ("leg_max", "m"), ("leg_velocity_max", "m/s"),
                           ("leg_acceleration_max", "m/s^2")):
            set_(self, name, positive_float(name, getattr(self, name), unit=unit))
        if self.leg_min >= self.leg_max:
            raise ConfigError("leg_min", self.leg_min,
                              f"a length < leg_max = {self.leg_max:g} [m]")
        self._check_joints()
        L = kinematics.leg_vectors(self.base_joints, self.platform_joints, self.p0_neutral,
                                   np.zeros(6))
        legs = np.linalg.norm(L, axis=-1)
        # a plain attribute, not a dataclass field: asdict() and repr() show only the inputs
        set_(self, "_neutral_legs", _readonly(legs))
        self._check_neutral(L, legs)

    def _check_joints(self) -> None:
        for name in ("base_joints", "platform_joints"):
            joints = getattr(self, name)
            for i in range(6):
                for j in range(i + 1, 6):
                    gap = float(np.linalg.norm(joints[i] - joints[j]))
                    if gap < MIN_JOINT_SPACING:
                        raise ConfigError(
                            name, joints.tolist(),
                            f"six distinct joints, but rows {i} and {j} are {gap:.3g} m apart "
                            f"(< {MIN_JOINT_SPACING:g} m)")

    def _check_neutral(self, L: np.ndarray, legs: np.ndarray) -> None:
        if np.any(L[:, 2] >= 0.0):
            i = int(np.argmax(L[:, 2]))
            raise ConfigError(
                "p0_neutral", self.p0_neutral.tolist(),
                f"a neutral position with every platform joint above its base joint (z down: "
                f"platform z < base z), but actuator {i + 1} rises {-L[i, 2]:.4g} m")
        i_long, i_short = int(np.argmax(legs)), int(np.argmin(legs))
        if legs[i_long] > self.leg_max:
            raise ConfigError("leg_max", self.leg_max,
                              f"a length >= the longest neutral leg, actuator {i_long + 1} = "
                              f"{legs[i_long]:.6g} m")
        if legs[i_short] < self.leg_min:
            raise ConfigError("leg_min", self.leg_min,
                              f"a length <= the shortest neutral leg, actuator {i_short + 1} = "
                              f"{legs[i_short]:.6g} m")
        top = self.p0_neutral + self.platform_joints
        for i in range(6):
            for j in range(i + 1, 6):
                gap = _segment_distance(self.base_joints[i], top[i], self.base_joints[j], top[j])
                if gap < LEG_CLEARANCE:
                    raise ConfigError(
                        "platform_joints", self.platform_joints.tolist(),
                        f"legs that do not cross, but legs {i} and {j} come within {gap:.3g} m "
                        f"of each other at neutral (< {LEG_CLEARANCE:g} m); check the row "
                        "order of base_joints / platform_joints")
        J = kinematics.jacobian_twist(self.base_joints, self.platform_joints, self.p0_neutral,
                                      np.zeros(6))
        cond = float(np.linalg.cond(J))
        if not math.isfinite(cond) or cond > MAX_NEUTRAL_CONDITION:
            raise ConfigError("platform_joints", self.platform_joints.tolist(),
                              f"a non-singular Jacobian at neutral, but its condition number "
                              f"is {cond:.3g} (> {MAX_NEUTRAL_CONDITION:g})")

    # -- derived ----------------------------------------------------------------------------

    @property
    def neutral_legs(self) -> np.ndarray:
        """Leg lengths at the neutral pose, shape (6,) [m]."""
        return self._neutral_legs

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PlatformGeometry):
            return NotImplemented
        return (self.name == other.name
                and all(np.array_equal(getattr(self, k), getattr(other, k))
                        for k in ("base_joints", "platform_joints", "p0_neutral", "eye_point"))
                and all(getattr(self, k) == getattr(other, k)
                        for k in ("leg_min", "leg_max", "leg_velocity_max",
                                  "leg_acceleration_max")))

    __hash__ = None  # type: ignore[assignment]  # arrays inside: not hashable

    # -- parametric constructor -------------------------------------------------------------

    @classmethod
    def symmetric(cls, base_radius: float, base_pair_centres_deg: Sequence[float],
                  base_half_spacing_deg: float, platform_radius: float,
                  platform_pair_centres_deg: Sequence[float], platform_half_spacing_deg: float,
                  joint_height: float, p0_offset: float, leg_min: float, leg_max: float, *,
                  leg_velocity_max: float, leg_acceleration_max: float,
                  eye_point: Sequence[float], name: str = "symmetric") -> PlatformGeometry:
        """Build the common 3-pair (6-6) layout from a few dimensions.

        Base joints lie on a circle of ``base_radius`` in the plane z = 0 of IF, in three pairs
        centred on ``base_pair_centres_deg``, each joint ``base_half_spacing_deg`` either side of
        its pair's centre; the platform joints likewise on ``platform_radius``,
        ``joint_height`` above the base joint plane at neutral. Each base joint connects to the
        nearest joint of the neighbouring platform pair on its side (the joint at
        ``centre + half`` to the pair next counter-clockwise, i.e. towards +y from +x, the one at
        ``centre - half`` to the pair next clockwise): the usual zig-zag of a 6-6 hexapod.

        Legs are numbered pair by pair in the order of ``base_pair_centres_deg``, the joint at
        ``centre - half`` first. For davsi (pairs at 60/180/300 deg) actuator 1 (row 0) runs from base 57.7
        deg to platform 17.7 deg, actuator 2 from 62.3 to 102.3 deg, and a rotation by +120 deg about
        z maps leg ``i`` onto leg ``i + 2 (mod 6)``.

        Parameters
        ----------
        base_radius : float
            Radius of the base joint circle [m].
        base_pair_centres_deg : sequence of 3 floats
            Angles of the base pairs' centres from +x towards +y [deg].
        base_half_spacing_deg : float
            Angle of each base joint from its pair's centre [deg].
        platform_radius : float
            Radius of the platform joint circle [m].
        platform_pair_centres_deg : sequence of 3 floats
            Angles of the platform pairs' centres [deg].
        platform_half_spacing_deg : float
            Angle of each platform joint from its pair's centre [deg].
        joint_height : float
            Height of the platform joint plane above the base joint plane at neutral [m].
        p0_offset : float
            Height of P0 above the platform joint plane [m] (negative: below it).
        leg_min, leg_max : float
            Leg range [m].
        leg_velocity_max : float
            Largest leg speed [m/s].
        leg_acceleration_max : float
            Largest leg acceleration [m/s^2].
        eye_point : sequence of 3 floats
            Eye point relative to P0 in PF [m].
        name : str
            Platform name.
        """
        rb = positive_float("base_radius", base_radius, unit="m")
        rp = positive_float("platform_radius", platform_radius, unit="m")
        hb = _half_spacing("base_half_spacing_deg", base_half_spacing_deg)
        hp = _half_spacing("platform_half_spacing_deg", platform_half_spacing_deg)
        cb = _pair_centres("base_pair_centres_deg", base_pair_centres_deg)
        cp = _pair_centres("platform_pair_centres_deg", platform_pair_centres_deg)
        h = positive_float("joint_height", joint_height, unit="m")
        off = finite_float("p0_offset", p0_offset, unit="m")

        base_deg, plat_deg = [], []
        for c in cb:
            for side in (-1.0, 1.0):
                angle = c + side * hb
                # neighbouring platform pair on this side: smallest positive angular step
                steps = [(side * (p - c)) % 360.0 for p in cp]
                ahead = [(s, p) for s, p in zip(steps, cp) if s > 1e-9]
                if not ahead:
                    raise ConfigError("platform_pair_centres_deg", list(cp),
                                      "pair centres different from the base pairs' centres")
                pc = min(ahead)[1]
                joint = min((pc - hp, pc + hp), key=lambda p: abs(_wrap(p - angle)))
                base_deg.append(angle)
                plat_deg.append(joint)
        used = sorted(round(p % 360.0, 9) for p in plat_deg)
        if len(set(used)) != 6:
            raise ConfigError("platform_pair_centres_deg", list(cp),
                              "a layout where each platform joint takes exactly one leg, but "
                              f"the nearest-joint rule gives platform angles {plat_deg}")
        tb, tp = np.deg2rad(base_deg), np.deg2rad(plat_deg)
        base = np.stack([rb * np.cos(tb), rb * np.sin(tb), np.zeros(6)], axis=-1)
        # PF z is down: the joint plane lies p0_offset below P0, i.e. at z = +p0_offset.
        plat = np.stack([rp * np.cos(tp), rp * np.sin(tp), np.full(6, off)], axis=-1)
        p0 = np.array([0.0, 0.0, -(h + off)])
        return cls(name=name, base_joints=base, platform_joints=plat, p0_neutral=p0,
                   leg_min=leg_min, leg_max=leg_max, leg_velocity_max=leg_velocity_max,
                   leg_acceleration_max=leg_acceleration_max, eye_point=eye_point)


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def _half_spacing(name: str, value: Any) -> float:
    out = positive_float(name, value, unit="deg")
    if out >= 60.0:
        raise ConfigError(name, value, "an angle in (0, 60) [deg] so that pairs do not overlap")
    return out


def _pair_centres(name: str, value: Any) -> tuple[float, ...]:
    arr = finite_array(name, value, (3,), unit="deg")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True, eq=False)
class PerformanceReference:
    """A datasheet's single-axis figures, kept for comparison only (never enforced).

    Each array is in pose order (surge, sway, heave, roll, pitch, yaw) and SI units; the
    velocity and acceleration limits are symmetric (+-).
    """

    source: str
    """Where the figures come from, e.g. ``"thesis Table 3"``."""
    excursion_min: np.ndarray
    """Lower excursion per axis, shape (6,) [m, rad]."""
    excursion_max: np.ndarray
    """Upper excursion per axis, shape (6,) [m, rad]."""
    velocity_max: np.ndarray
    """Largest speed per axis, shape (6,) [m/s, rad/s]."""
    acceleration_max: np.ndarray
    """Largest acceleration per axis, shape (6,) [m/s^2, rad/s^2]."""

    def __post_init__(self):
        if not isinstance(self.source, str):
            raise ConfigError("source", self.source, "a string")
        for name in ("excursion_min", "excursion_max", "velocity_max", "acceleration_max"):
            object.__setattr__(self, name, _readonly(finite_array(name, getattr(self, name),
                                                                  (6,))))
        for name in ("velocity_max", "acceleration_max"):
            if np.any(getattr(self, name) <= 0):
                raise ConfigError(name, getattr(self, name).tolist(), "six values > 0")
        if np.any(self.excursion_min >= self.excursion_max):
            raise ConfigError("excursion_min", self.excursion_min.tolist(),
                              "values below excursion_max, axis by axis")

    @property
    def excursion_range(self) -> np.ndarray:
        """Full range ``max - min`` per axis, shape (6,) [m, rad]."""
        return self.excursion_max - self.excursion_min


@dataclass(frozen=True)
class PlatformLimits:
    """Actuator limits of a platform, with a datasheet's figures for reference."""

    leg_min: float
    """Shortest leg length [m]."""
    leg_max: float
    """Longest leg length [m]."""
    leg_velocity_max: float
    """Largest leg speed [m/s]."""
    leg_acceleration_max: float
    """Largest leg acceleration [m/s^2]."""
    reference: PerformanceReference | None
    """Datasheet single-axis excursions / velocities / accelerations (davsi: thesis Table 3),
    or None when the platform file gives none."""

    @property
    def leg_range(self) -> tuple[float, float]:
        """``(leg_min, leg_max)`` [m]."""
        return (self.leg_min, self.leg_max)

    @classmethod
    def from_geometry(cls, geometry: PlatformGeometry,
                      reference: PerformanceReference | None = None) -> PlatformLimits:
        """Limits of ``geometry``, with ``reference`` figures attached."""
        return cls(geometry.leg_min, geometry.leg_max, geometry.leg_velocity_max,
                   geometry.leg_acceleration_max, reference)

"""The data that flows between motioncue's blocks, and the protocol every MCA follows.

A closed loop (offline simulation or the real-time server) knows only this::

    mca.reset(state)
    for each sample:
        command = mca.step(CueingInput(...), state)
        state = platform.step(command)

See ``docs/architecture.md`` for frames, units and signs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import ConfigError

__all__ = [
    "Preview",
    "CueingInput",
    "PlatformState",
    "PlatformCommand",
    "MotionCueingAlgorithm",
    "PlatformBound",
    "Configured",
    "RealTimeSplit",
    "built_for",
    "check_platform",
    "neutral_state",
]


def _vec(x, n: int) -> np.ndarray:
    out = np.array(x, dtype=float).reshape(n)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Preview:
    """Predicted reference over an MCA's horizon; row 0 is the current sample.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Absolute times of the samples [s].
    f : ndarray, shape (M, 3)
        Scaled specific force at the eye point, vehicle frame [m/s^2].
    omega : ndarray, shape (M, 3)
        Scaled angular velocity at the eye point, vehicle frame [rad/s].
    perceived : ndarray, shape (M, 6)
        Perceived reference ``(f_hat [m/s^2], omega_hat [rad/s])``.
    """

    t: np.ndarray
    f: np.ndarray
    omega: np.ndarray
    perceived: np.ndarray


@dataclass(frozen=True)
class CueingInput:
    """What an MCA receives at one sample.

    Attributes
    ----------
    t : float
        Time [s].
    f : ndarray, shape (3,)
        Scaled specific force at the eye point in the vehicle frame [m/s^2]; upright at rest it
        is ``(0, 0, -9.81)`` (gravity is never scaled, eq. B.3).
    omega : ndarray, shape (3,)
        Scaled angular velocity at the eye point in the vehicle frame [rad/s].
    perceived : ndarray, shape (6,)
        Scaled perceived reference: otolith output (3) [m/s^2] then canal output (3) [rad/s].
    preview : Preview or None
        The reference predicted over the MCA's ``horizon``; None for MCAs without one.
    """

    t: float
    f: np.ndarray
    omega: np.ndarray
    perceived: np.ndarray
    preview: Preview | None = None


@dataclass(frozen=True)
class PlatformState:
    """The platform's measured state.

    Attributes
    ----------
    t : float
        Time [s].
    pose : ndarray, shape (6,)
        ``(x, y, z, roll, pitch, yaw)`` of P0 relative to neutral, IF [m, rad].
    pose_rate : ndarray, shape (6,)
        Time derivative of ``pose`` [m/s, rad/s] (Euler-angle rates).
    pose_accel : ndarray, shape (6,)
        Second time derivative of ``pose`` [m/s^2, rad/s^2].
    legs : ndarray, shape (6,)
        Leg lengths [m].
    leg_rates : ndarray, shape (6,)
        Leg velocities [m/s].
    """

    t: float
    pose: np.ndarray
    pose_rate: np.ndarray
    pose_accel: np.ndarray
    legs: np.ndarray
    leg_rates: np.ndarray

    def __post_init__(self):
        for name in ("pose", "pose_rate", "pose_accel", "legs", "leg_rates"):
            object.__setattr__(self, name, _vec(getattr(self, name), 6))


@dataclass(frozen=True)
class PlatformCommand:
    """Desired platform motion at the start of the next interval.

    The platform follows ``pose + pose_rate * tau + pose_accel * tau**2 / 2`` for ``tau`` in
    ``[0, dt]``: a filter MCA sends its filtered pose with its rates, an acceleration-level MCA
    (the NMPC) sends its current planned pose and rate with its input acceleration.

    Attributes
    ----------
    pose : ndarray, shape (6,)
        [m, rad], relative to neutral, IF.
    pose_rate : ndarray, shape (6,)
        [m/s, rad/s].
    pose_accel : ndarray, shape (6,)
        [m/s^2, rad/s^2].
    """

    pose: np.ndarray
    pose_rate: np.ndarray = field(default_factory=lambda: np.zeros(6))
    pose_accel: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def __post_init__(self):
        for name in ("pose", "pose_rate", "pose_accel"):
            object.__setattr__(self, name, _vec(getattr(self, name), 6))

    @classmethod
    def hold(cls, pose) -> "PlatformCommand":
        """Stay at ``pose`` with zero rate and acceleration."""
        return cls(pose=pose)


def neutral_state(legs, t: float = 0.0) -> PlatformState:
    """The platform at rest in its neutral pose, with neutral leg lengths ``legs`` [m]."""
    z = np.zeros(6)
    return PlatformState(t=t, pose=z, pose_rate=z, pose_accel=z, legs=legs, leg_rates=z)


@runtime_checkable
class MotionCueingAlgorithm(Protocol):
    """What every MCA provides.

    Attributes
    ----------
    name : str
        Short identifier used in results and reports (``"classical"``, ``"nmpc"`` ...).
    dt : float
        Sample time [s].
    horizon : ndarray
        Offsets [s] from now of the preview samples the MCA wants (empty for filters).

    Optional parts, each a protocol of its own that a closed loop checks with ``isinstance``:
    :class:`PlatformBound` (``platform``: the platform the MCA was built for, which the
    closed loop must then run), :class:`Configured` (``config``: its settings, kept with the
    results) and :class:`RealTimeSplit` (``prepare()`` and ``defer_preparation``: work that
    can wait until the command is sent).
    """

    name: str
    dt: float
    horizon: np.ndarray

    def reset(self, state: PlatformState) -> None:
        """Start over from the measured ``state`` (filters and plans cleared)."""

    def step(self, inp: CueingInput, state: PlatformState) -> PlatformCommand:
        """Advance one sample and return the platform command."""

    def diagnostics(self) -> dict[str, float]:
        """Numbers describing the last step (solver status, iterations, parameters)."""


@runtime_checkable
class PlatformBound(Protocol):
    """An MCA built for one platform (its eye point, leg limits or workspace).

    Attributes
    ----------
    platform : StewartPlatform or None
        The platform the MCA was built (and tuned) for; None: it works on any platform.
        :func:`check_platform` refuses to run it on another one.
    """

    platform: Any


@runtime_checkable
class Configured(Protocol):
    """An MCA with a settings object (a frozen dataclass), saved with the results."""

    config: Any


@runtime_checkable
class RealTimeSplit(Protocol):
    """An MCA whose step splits into a feedback part and a preparation (the RTI scheme).

    With ``defer_preparation = True`` the MCA's ``step`` returns its command without preparing
    the next one; the caller runs ``prepare()`` once the command is sent (the real-time server
    does, after each send), which is the same computation in the same order with less latency.
    """

    defer_preparation: bool

    def prepare(self) -> None:
        """Prepare the next step (linearise, condense); a no-op if nothing is pending."""


def built_for(mca) -> Any:
    """The platform ``mca`` was built for (:class:`PlatformBound`), or None."""
    return mca.platform if isinstance(mca, PlatformBound) else None


def check_platform(mca, platform, field: str = "platform") -> None:
    """Refuse to run ``mca`` on ``platform`` if it was built for another one.

    Two platforms are the same when their geometries are equal (joints, limits, eye point,
    name).

    Raises
    ------
    ConfigError
        ``field`` with ``platform``'s name, naming the platform the MCA was built for.
    """
    built = built_for(mca)
    if built is None or built is platform or built.geometry == platform.geometry:
        return
    raise ConfigError(field, platform.name,
                      f"the platform the MCA {mca.name!r} was built for, {built.name!r} (build the MCA "
                      f"for {platform.name!r}, or run it on {built.name!r})")

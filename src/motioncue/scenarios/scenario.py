"""The :class:`Scenario`: a uniformly sampled record of what the driver feels.

Every motion source (built-in maneuvers, the lap, recordings) ends up as a ``Scenario``: the
specific force and angular velocity at the driver's eye point in the vehicle frame (the MCA
input of ``docs/architecture.md``), on a uniform time grid, plus optional attitude, speed and
ground position for plots.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import ConfigError, InputDataError

#: Largest plausible specific-force component [m/s^2] (5 g: beyond what a car's driver
#: survives; a game's reset or teleport gives one-sample spikes of thousands).
MAX_SPECIFIC_FORCE = 50.0
#: Largest plausible angular-velocity component [rad/s].
MAX_ANGULAR_VELOCITY = 10.0
_PLAUSIBLE = {"f": (MAX_SPECIFIC_FORCE, "m/s^2"), "omega": (MAX_ANGULAR_VELOCITY, "rad/s")}

__all__ = ["Scenario", "UNIFORM_RTOL", "MAX_UPSAMPLING", "MAX_SPECIFIC_FORCE",
           "MAX_ANGULAR_VELOCITY"]

#: Relative tolerance on the time step for a grid to count as uniform [-].
UNIFORM_RTOL = 1e-6
#: Largest upsampling factor :meth:`Scenario.resample` accepts (finer grids invent data) [-].
MAX_UPSAMPLING = 100.0


def _frozen(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _first_bad_row(finite: np.ndarray) -> int:
    rows = finite if finite.ndim == 1 else np.all(finite, axis=tuple(range(1, finite.ndim)))
    return int(np.argmin(rows))


def _check_time(t: np.ndarray, field_name: str = "t", rtol: float = UNIFORM_RTOL) -> None:
    """Raise :class:`InputDataError` unless ``t`` is finite, increasing and uniform."""
    if t.ndim != 1:
        raise InputDataError(field_name, f"has shape {t.shape}, expected (n,)")
    if t.size < 2:
        raise InputDataError(field_name, f"has {t.size} samples, at least 2 are needed", row=t.size)
    finite = np.isfinite(t)
    if not np.all(finite):
        row = _first_bad_row(finite)
        raise InputDataError(field_name, "is not finite", row=row, value=float(t[row]))
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        raise InputDataError(field_name, "does not increase strictly", row=row, value=float(t[row]))
    dt = float(np.median(steps))
    off = np.abs(steps - dt) > rtol * dt
    if np.any(off):
        row = int(np.argmax(off)) + 1
        raise InputDataError(
            field_name, f"is not uniformly sampled: step {steps[row - 1]:.9g} s before this row, "
            f"median step {dt:.9g} s (relative tolerance {rtol:g})", row=row, value=float(t[row]))


@dataclass(frozen=True, eq=False)
class Scenario:
    """Motion felt at the driver's eye point, uniformly sampled.

    Arrays are copied and made read-only on construction, so a scenario can be shared
    (the lap is cached) without anyone changing it under another's feet.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5) * 0.01
    >>> f = np.tile([0.0, 0.0, -9.81], (5, 1))
    >>> s = Scenario("rest", t, f, np.zeros((5, 3)))
    >>> round(s.dt, 6), round(s.duration, 6)
    (0.01, 0.04)
    """

    #: Name (the registry name for built-ins, the file stem for recordings).
    name: str
    #: Sample times [s], shape (n,), uniform, strictly increasing.
    t: np.ndarray
    #: Specific force at the eye point in the vehicle frame (x forward, y right, z down)
    #: [m/s^2], shape (n, 3); upright at rest ``(0, 0, -9.81)``.
    f: np.ndarray
    #: Angular velocity at the eye point in the vehicle frame [rad/s], shape (n, 3).
    omega: np.ndarray
    #: Vehicle ``(roll, pitch, yaw)`` [rad], shape (n, 3), yaw continuous (not wrapped); optional.
    attitude: np.ndarray | None = None
    #: Vehicle speed [m/s], shape (n,); optional.
    speed: np.ndarray | None = None
    #: CoG position on the ground (x north, y east) [m], shape (n, 2); optional.
    position: np.ndarray | None = None
    #: One-paragraph description of the maneuver.
    description: str = ""
    #: The maneuver's parameters (JSON-serialisable: numbers, strings, lists, dicts).
    parameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("name", self.name, "a non-empty string")
        t = np.asarray(self.t, dtype=float)
        _check_time(t)
        n = t.size
        object.__setattr__(self, "t", _frozen(t))
        for name, width, required in (("f", 3, True), ("omega", 3, True), ("attitude", 3, False),
                                      ("speed", None, False), ("position", 2, False)):
            value = getattr(self, name)
            if value is None:
                if required:
                    raise InputDataError(name, "is missing")
                continue
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise InputDataError(name, "is not numeric") from None
            want = (n,) if width is None else (n, width)
            if arr.shape != want:
                raise InputDataError(name, f"has shape {arr.shape}, expected {want}")
            finite = np.isfinite(arr)
            if not np.all(finite):
                row = _first_bad_row(finite)
                raise InputDataError(name, "is not finite", row=row, value=arr[row].tolist())
            if name in _PLAUSIBLE:
                limit, unit = _PLAUSIBLE[name]
                over = np.any(np.abs(arr) > limit, axis=1)
                if over.any():
                    row = int(np.argmax(over))
                    raise InputDataError(name, f"exceeds {limit:g} {unit} in magnitude (a glitch, "
                                         "or not SI units)", row=row, value=arr[row].tolist())
            object.__setattr__(self, name, _frozen(arr))
        try:
            json.dumps(self.parameters, allow_nan=False)
        except (TypeError, ValueError):
            raise ConfigError("parameters", self.parameters, "a JSON-serialisable dict") from None
        object.__setattr__(self, "parameters", json.loads(json.dumps(self.parameters)))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """Sample time [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    def _optional(self):
        return {k: getattr(self, k) for k in ("attitude", "speed", "position")
                if getattr(self, k) is not None}

    def resample(self, dt: float) -> Scenario:
        """The same scenario on a new uniform grid, by linear interpolation.

        The new grid starts at ``t[0]`` and steps by ``dt`` up to ``t[-1]`` (the last sample
        is dropped if ``duration`` is not a multiple of ``dt``). Linear interpolation does not
        filter: downsampling a signal with content above the new Nyquist frequency aliases it,
        so low-pass the data first if that matters. The yaw angle is continuous, so it is
        interpolated like any other channel.

        Parameters
        ----------
        dt : float
            New sample time [s]; ``> 0``, at least ``self.dt / 100`` (upsampling by more than
            100 invents data) and at most ``duration`` (two samples).

        Raises
        ------
        ConfigError
            For a ``dt`` outside those bounds.
        """
        try:
            step = float(dt)
        except (TypeError, ValueError):
            raise ConfigError("dt", dt, "a float > 0 [s]") from None
        if not math.isfinite(step) or step <= 0:
            raise ConfigError("dt", dt, "a float > 0 [s]")
        if step < self.dt / MAX_UPSAMPLING:
            raise ConfigError("dt", dt, f"a float >= {self.dt / MAX_UPSAMPLING:g} s (upsampling "
                              f"the {self.dt:g} s grid by more than {MAX_UPSAMPLING:g}x invents data)")
        if step > self.duration * (1 + 1e-12):
            raise ConfigError("dt", dt, f"a float <= the duration {self.duration:g} s (two samples at least)")
        count = int(math.floor(self.duration / step * (1 + 1e-12))) + 1
        t_new = self.t[0] + step * np.arange(count)
        t_new[-1] = min(t_new[-1], self.t[-1])

        def interp(a):
            a = np.asarray(a)
            if a.ndim == 1:
                return np.interp(t_new, self.t, a)
            return np.column_stack([np.interp(t_new, self.t, a[:, j]) for j in range(a.shape[1])])

        extra = {k: interp(v) for k, v in self._optional().items()}
        return replace(self, t=t_new, f=interp(self.f), omega=interp(self.omega), **extra)

    def slice(self, t0: float, t1: float) -> Scenario:
        """The samples with ``t0 <= t <= t1`` [s] (a tolerance of 1e-6 dt on both ends).

        Times keep their values (they are not shifted to start at 0).

        Raises
        ------
        ConfigError
            If ``t0 >= t1`` or fewer than two samples fall in the window.
        """
        lo, hi = float(t0), float(t1)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ConfigError("t0, t1", (t0, t1), "finite times with t0 < t1 [s]")
        tol = 1e-6 * self.dt
        mask = (self.t >= lo - tol) & (self.t <= hi + tol)
        if mask.sum() < 2:
            raise ConfigError("t0, t1", (t0, t1), f"a window holding at least two samples of "
                              f"[{self.t[0]:g}, {self.t[-1]:g}] s")
        extra = {k: v[mask] for k, v in self._optional().items()}
        return replace(self, t=self.t[mask], f=self.f[mask], omega=self.omega[mask], **extra)

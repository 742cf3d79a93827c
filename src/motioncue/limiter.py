"""The final command limiter: every leg set-point passes it, on a rig and in simulation.

* :class:`LimiterConfig` - its margin and its speed and acceleration fractions (the server's
  ``[limiter]`` table; :func:`motioncue.simulate` uses the same defaults);
* :func:`limiter_bounds` - the range, speed and acceleration it keeps for a platform;
* :class:`CommandLimiter` - clamps leg set-points into the (margin-reduced) leg range and
  limits their speed and acceleration, *whatever* the source (MCA, ramp, washout) asked for.
  Set-points that already satisfy every limit pass bit-for-bit unchanged;
* :class:`PoseLimiter` - the limiter for pose commands: the legs of the commanded pose go
  through a :class:`CommandLimiter`, and a limited command becomes the pose of the limited
  legs (what :func:`motioncue.simulate` puts between every MCA and the emulator).

The limiter works on the sampled set-point sequence the motion controller receives, with
backward differences ``v_k = (l_k - l_{k-1}) / dt`` and ``a_k = (v_k - v_{k-1}) / dt``; it
guarantees ``|v_k| <= v_max``, ``|a_k| <= a_max`` and ``lo <= l_k <= hi`` for every sample,
which is exactly what a test reading the output packets checks. To keep the range clamp from
ever needing an infinite deceleration, the speed towards a bound is also limited to what can
still stop before it: ``v dt + v^2 / (2 a_max) <= d`` for the distance ``d`` left. That set
is invariant (a leg that satisfies it can always keep satisfying it while braking at
``a_max``), so the three limits never conflict once they hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import fraction, positive_float
from .errors import ConfigError, ConvergenceError, WorkspaceError
from .platform.kinematics import acceleration_scale
from .protocol import PlatformCommand

__all__ = ["LimiterConfig", "limiter_bounds", "CommandLimiter", "PoseLimiter"]


@dataclass(frozen=True)
class LimiterConfig:
    """The final command limiter every leg set-point passes.

    Attributes
    ----------
    leg_margin : float
        Set-points stay within ``[leg_min + margin, leg_max - margin]`` [m].
    velocity_fraction : float
        Set-point speed limit as a fraction of the platform's leg speed limit [-].
    acceleration_fraction : float
        Set-point acceleration limit as a fraction of the leg acceleration limit [-].
    """

    leg_margin: float = 0.01
    velocity_fraction: float = 0.95
    acceleration_fraction: float = 0.95

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        # the frozen dataclass stores the converted value, never the raw one (a "3.0" string
        # would pass a check on a converted copy and crash a safety path later)
        object.__setattr__(self, "leg_margin", positive_float("limiter.leg_margin", self.leg_margin, unit="m",
                                                              allow_zero=True, source=source))
        object.__setattr__(self, "velocity_fraction",
                           fraction("limiter.velocity_fraction", self.velocity_fraction, source=source))
        object.__setattr__(self, "acceleration_fraction",
                           fraction("limiter.acceleration_fraction", self.acceleration_fraction, source=source))


def limiter_bounds(platform, config) -> tuple[float, float, float, float]:
    """The :class:`CommandLimiter`'s ``(lo, hi, v_max, a_max)`` for ``platform`` [m, m, m/s,
    m/s^2]: the leg range reduced by ``config.leg_margin`` and the leg speed and acceleration
    limits times ``config.velocity_fraction`` and ``config.acceleration_fraction``
    (a :class:`LimiterConfig`).

    Raises
    ------
    ConfigError
        If the margin leaves no range (``limiter.leg_margin``).
    """
    limits = platform.limits
    lo = float(limits.leg_min) + config.leg_margin
    hi = float(limits.leg_max) - config.leg_margin
    if not lo < hi:
        raise ConfigError("limiter.leg_margin", config.leg_margin, "less than half the leg stroke [m]")
    return (lo, hi, float(limits.leg_velocity_max) * config.velocity_fraction,
            float(limits.leg_acceleration_max) * config.acceleration_fraction)


class CommandLimiter:
    """Clamp leg set-points to the leg range and limit their speed and acceleration.

    Parameters
    ----------
    lo, hi : float
        Allowed set-point range [m] (the leg range reduced by the margin).
    v_max : float
        Set-point speed limit [m/s].
    a_max : float
        Set-point acceleration limit [m/s^2].
    dt : float
        Sample time [s].
    """

    def __init__(self, lo: float, hi: float, v_max: float, a_max: float, dt: float):
        if not lo < hi:
            raise ValueError(f"limiter range: lo={lo} must be < hi={hi}")
        self.lo, self.hi = float(lo), float(hi)
        self.v_max, self.a_max, self.dt = float(v_max), float(a_max), float(dt)
        self.activations = 0
        self._legs = np.full(6, 0.5 * (lo + hi))
        self._rates = np.zeros(6)

    @property
    def legs(self) -> np.ndarray:
        """The last set-points [m]."""
        return self._legs.copy()

    @property
    def rates(self) -> np.ndarray:
        """Backward-difference speed of the last set-points [m/s]."""
        return self._rates.copy()

    def reset(self, legs, rates=None) -> None:
        """Start from set-points ``legs`` [m] moving at ``rates`` [m/s] (default at rest)."""
        self._legs = np.asarray(legs, dtype=float).reshape(6).copy()
        self._rates = np.zeros(6) if rates is None else np.asarray(rates, dtype=float).reshape(6).copy()

    def _speed_window(self) -> tuple[np.ndarray, np.ndarray]:
        l, v, a, dt = self._legs, self._rates, self.a_max, self.dt
        # the fastest speed towards a bound that can still stop before it (see module notes)
        d_hi = np.maximum(self.hi - l, 0.0)
        d_lo = np.maximum(l - self.lo, 0.0)
        brake_hi = a * (np.sqrt(dt * dt + 2.0 * d_hi / a) - dt)
        brake_lo = a * (np.sqrt(dt * dt + 2.0 * d_lo / a) - dt)
        upper = np.minimum(np.minimum(self.v_max, brake_hi), v + a * dt)
        lower = np.maximum(np.maximum(-self.v_max, -brake_lo), v - a * dt)
        return lower, upper

    def apply(self, target) -> tuple[np.ndarray, bool]:
        """Limit the next set-points.

        Parameters
        ----------
        target : array_like, shape (6,)
            Desired leg lengths [m].

        Returns
        -------
        legs : ndarray, shape (6,)
            The set-points to send; ``target`` itself if it satisfied every limit.
        limited : bool
            Whether anything was changed.
        """
        target = np.asarray(target, dtype=float).reshape(6)
        dt = self.dt
        lower, upper = self._speed_window()
        v_des = (target - self._legs) / dt
        ok = (np.all(np.isfinite(target)) and np.all(target >= self.lo) and np.all(target <= self.hi)
              and np.all(v_des >= lower) and np.all(v_des <= upper))
        if ok:
            out = target.copy()
            limited = False
        else:
            v_des = np.where(np.isfinite(v_des), v_des, 0.0)
            # an empty window only happens from an inconsistent start (e.g. a reset outside the
            # range): then brake as hard as allowed
            v = self._rates
            empty = lower > upper
            hard = np.where(np.abs(v) <= self.a_max * dt, 0.0, v - np.sign(v) * self.a_max * dt)
            v_new = np.where(empty, hard, np.clip(v_des, lower, upper))
            out = np.clip(self._legs + v_new * dt, self.lo, self.hi)
            limited = True
            self.activations += 1
        self._rates = (out - self._legs) / dt
        self._legs = out
        return out.copy(), limited


class PoseLimiter:
    """A :class:`CommandLimiter` for pose commands.

    The legs of ``command.pose`` (inverse kinematics) go through the limiter. A command whose
    legs satisfy every limit, and whose own rate and acceleration ask no leg for more than the
    limiter's speed and acceleration, passes unchanged. A command whose legs comply but whose
    rate or acceleration does not keeps its pose, with the rate and then the acceleration
    scaled down into the limits. Otherwise it is replaced by the pose of the limited legs (forward kinematics from the last pose) with the rate and acceleration of
    the limited set-points themselves (the parabola through the last three, continued over the
    next sample): a servo that feeds the command's rate and acceleration forward is never asked
    for more than the set-points.

    Parameters
    ----------
    platform : motioncue.platform.StewartPlatform
    config : LimiterConfig
    dt : float
        Sample time [s].
    """

    def __init__(self, platform, config, dt: float):
        self.platform = platform
        self.limiter = CommandLimiter(*limiter_bounds(platform, config), dt)
        self._pose = np.zeros(6)
        #: the leg lengths [m] the last command asked for (NaN for a non-finite pose)
        self.target = np.full(6, np.nan)
        #: the legs whose set-point or feed-forward the last :meth:`apply` changed
        self.changed = np.zeros(6, dtype=bool)

    def reset(self, pose) -> None:
        """Start at rest at ``pose``."""
        self._pose = np.asarray(pose, dtype=float).reshape(6).copy()
        self.limiter.reset(np.asarray(self.platform.leg_lengths(self._pose), dtype=float))

    def apply(self, command: PlatformCommand) -> tuple[PlatformCommand, np.ndarray, bool]:
        """The command to send, its leg lengths [m] and whether the limiter changed it.

        A non-finite pose counts as a command beyond every limit: the legs brake from where
        they are.
        """
        pose = np.asarray(command.pose, dtype=float)
        if np.all(np.isfinite(pose)):
            target, leg_rate, leg_accel = (np.asarray(x, dtype=float) for x in self.platform.leg_motion(
                pose, command.pose_rate, command.pose_accel))
        else:
            target = leg_rate = leg_accel = np.full(6, np.nan)
        self.target = target
        lim = self.limiter
        previous, previous_rates = lim.legs, lim.rates
        legs, limited = lim.apply(target)
        if not limited:
            over = (np.abs(leg_rate) > lim.v_max) | (np.abs(leg_accel) > lim.a_max)
            self.changed = over
            self._pose = pose.copy()
            if not over.any():
                return command, legs, False
            # the set-points comply, their feed-forward does not: scale it into the limits
            return self._scaled_feedforward(command, leg_rate), legs, True
        self.changed = ~(legs == target)
        for guess in (self._pose, np.zeros(6)):
            try:
                pose = np.asarray(self.platform.forward_kinematics(legs, guess=guess), dtype=float)
                break
            except (ConvergenceError, WorkspaceError):
                continue
        else:
            # legs inside the range that no pose reaches: hold the last pose and its legs
            self.limiter.reset(previous)
            self.changed = np.ones(6, dtype=bool)
            return PlatformCommand.hold(self._pose), previous, True
        return self._command(pose, previous_rates), legs, True

    def _scaled_feedforward(self, command: PlatformCommand, leg_rate: np.ndarray) -> PlatformCommand:
        """``command`` with its rate scaled down until no leg is faster than ``v_max``, and its
        acceleration until none accelerates harder than ``a_max`` (leg rates are linear in the
        pose rate, leg accelerations affine in the pose acceleration); the acceleration is
        dropped where the rate's own centripetal part already exceeds it."""
        lim, p = self.limiter, self.platform
        pose = np.asarray(command.pose, dtype=float)
        peak = float(np.max(np.abs(leg_rate)))
        rate = np.asarray(command.pose_rate, dtype=float) * min(1.0, lim.v_max / peak if peak > 0 else 1.0)
        accel = np.asarray(command.pose_accel, dtype=float)
        s = acceleration_scale(p.leg_motion(pose, rate, np.zeros(6))[2], p.leg_motion(pose, rate, accel)[2],
                               lim.a_max)
        return PlatformCommand(pose=pose, pose_rate=rate, pose_accel=accel * s)

    def _command(self, pose: np.ndarray, previous_rates: np.ndarray) -> PlatformCommand:
        # the parabola through the last three set-points, continued over the next sample: with
        # a constant acceleration a it arrives at the next set-point l + v dt + a dt^2 exactly,
        # in position and rate (v the backward difference, a its difference)
        lim = self.limiter
        accel = (lim.rates - previous_rates) / lim.dt
        rate, pose_accel = self.platform.pose_motion_from_leg_motion(
            pose, lim.rates + 0.5 * accel * lim.dt, accel)
        self._pose = pose
        return PlatformCommand(pose=pose, pose_rate=np.asarray(rate, dtype=float),
                               pose_accel=np.asarray(pose_accel, dtype=float))

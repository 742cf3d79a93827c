"""Safety building blocks: quintic ramps, ramp planning, e-stop braking, the command limiter.

* :func:`quintic` - the rest-ending quintic from ``(p0, v0, a0)`` to ``(p1, 0, 0)`` in time T:
  continuous position, velocity and acceleration at both ends (start ramp, stop ramp, watchdog
  washout, park);
* :func:`plan_ramp` - a pose-space quintic whose duration is stretched until the sampled leg
  set-points respect given leg speed and acceleration limits;
* :func:`plan_leg_ramp` - a rest-to-rest quintic in **leg** space (every leg moves
  monotonically from where it is to its target, so it never leaves the interval between the
  two: the e-stop park, which must not lean on the limiter);
* :func:`brake_legs` - one sample of e-stop braking: every leg decelerates towards zero speed;
* :func:`rig_limits` - the limiter's range, speed and acceleration and the park set-points for
  a server configuration (the pipeline's and ``motioncue rig``'s, one computation);
* :class:`~motioncue.limiter.CommandLimiter` (from :mod:`motioncue.limiter`, where the offline
  simulation uses it too) - the last thing every set-point passes: it clamps leg lengths into
  the (margin-reduced) leg range and limits the set-points' speed and acceleration, *whatever*
  the source (MCA, ramp, washout) asked for. Set-points that already satisfy every limit pass
  bit-for-bit unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..limiter import CommandLimiter, limiter_bounds
from ..protocol import PlatformCommand

__all__ = ["quintic", "Segment", "Ramp", "plan_ramp", "LegRamp", "plan_leg_ramp", "brake_legs",
           "CommandLimiter", "limiter_bounds", "RigLimits", "rig_limits", "smoothstep"]

#: Peak |velocity| of the rest-to-rest quintic over distance D in time T is 15/8 D/T ...
QUINTIC_VELOCITY_PEAK = 15.0 / 8.0
#: ... and peak |acceleration| is 10/sqrt(3) D/T^2.
QUINTIC_ACCELERATION_PEAK = 10.0 / np.sqrt(3.0)


def quintic(p0, v0, a0, p1, T: float, tau):
    """Position, velocity and acceleration of the quintic from ``(p0, v0, a0)`` at ``tau = 0``
    to ``(p1, 0, 0)`` at ``tau = T``; held at ``p1`` after ``T``.

    Parameters
    ----------
    p0, v0, a0, p1 : array_like, shape (k,)
        Start position, velocity, acceleration and end position (any units, per channel).
    T : float
        Duration [s] > 0.
    tau : float or array_like, shape (n,)
        Time since the start [s].

    Returns
    -------
    p, v, a : ndarray, shape (k,) or (n, k)
    """
    p0, v0, a0, p1 = (np.asarray(x, dtype=float) for x in (p0, v0, a0, p1))
    tau_in = np.asarray(tau, dtype=float)
    tau = np.clip(tau_in, 0.0, T)[..., None] if tau_in.ndim else min(max(float(tau_in), 0.0), T)
    d = p1 - p0
    c3 = (20.0 * d - 12.0 * v0 * T - 3.0 * a0 * T**2) / (2.0 * T**3)
    c4 = (-30.0 * d + 16.0 * v0 * T + 3.0 * a0 * T**2) / (2.0 * T**4)
    c5 = (12.0 * d - 6.0 * v0 * T - a0 * T**2) / (2.0 * T**5)
    p = p0 + tau * (v0 + tau * (0.5 * a0 + tau * (c3 + tau * (c4 + tau * c5))))
    v = v0 + tau * (a0 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)))
    a = a0 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5))
    done = tau_in >= T
    if np.any(done):
        # exactly the end point after T (no rounding residue in the held pose)
        if tau_in.ndim:
            p = np.where(done[:, None], p1, p)
            v = np.where(done[:, None], 0.0, v)
            a = np.where(done[:, None], 0.0, a)
        else:
            p, v, a = p1.copy(), np.zeros_like(p1), np.zeros_like(p1)
    return p, v, a


def smoothstep(s):
    """Quintic blend weight ``w(s) = 10 s^3 - 15 s^4 + 6 s^5`` on [0, 1] with its first two
    derivatives ``(w, w', w'')`` (with respect to ``s``); clamped outside [0, 1]."""
    s = min(max(float(s), 0.0), 1.0)
    w = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
    dw = 30.0 * s * s * (1.0 - s) ** 2
    ddw = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return w, dw, ddw


@dataclass(frozen=True)
class Segment:
    """One quintic piece of a :class:`Ramp`: from ``(p0, v0, a0)`` to ``(p1, 0, 0)`` in ``T`` [s]."""

    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    p1: np.ndarray
    T: float


@dataclass(frozen=True)
class Ramp:
    """A planned pose-space motion to rest (start, stop, park or washout): quintic segments
    run one after the other, each ending at rest where the next begins.

    Attributes
    ----------
    segments : tuple of Segment
    """

    segments: tuple

    @property
    def duration(self) -> float:
        """[s]"""
        return float(sum(seg.T for seg in self.segments))

    @property
    def end(self) -> np.ndarray:
        return self.segments[-1].p1

    def command(self, tau: float) -> PlatformCommand:
        """The command ``tau`` seconds after the start (held at the end pose afterwards)."""
        for seg in self.segments[:-1]:
            if tau < seg.T:
                break
            tau -= seg.T
        else:
            seg = self.segments[-1]
        p, v, a = quintic(seg.p0, seg.v0, seg.a0, seg.p1, seg.T, tau)
        return PlatformCommand(pose=p, pose_rate=v, pose_accel=a)

    def done(self, tau: float) -> bool:
        return tau >= self.duration


def _leg_demand(platform, seg: Segment, dt: float) -> tuple[float, float]:
    tau = np.arange(0.0, seg.T + 2.5 * dt, dt)
    poses, _, _ = quintic(seg.p0, seg.v0, seg.a0, seg.p1, seg.T, tau)
    legs = np.asarray(platform.leg_lengths(poses), dtype=float)
    vel = np.diff(legs, axis=0) / dt
    acc = np.diff(vel, axis=0) / dt
    return float(np.max(np.abs(vel), initial=0.0)), float(np.max(np.abs(acc), initial=0.0))


def _fit(platform, make_seg, T: float, v_lim: float, a_lim: float, dt: float, max_stretch: int) -> Segment:
    seg = make_seg(T)
    for _ in range(max_stretch):
        vel, acc = _leg_demand(platform, seg, dt)
        if vel <= v_lim and acc <= a_lim:
            break
        T *= 1.15
        seg = make_seg(T)
    return seg


def plan_ramp(platform, p0, v0, a0, p1, *, v_max: float, a_max: float, dt: float,
              min_duration: float, max_stretch: int = 12) -> Ramp:
    """A smooth pose-space motion from ``(p0, v0, a0)`` to rest at ``p1`` whose sampled leg
    set-points stay within ``v_max`` [m/s] and ``a_max`` [m/s^2].

    From rest it is one rest-to-rest quintic. From a moving start it is two: a short
    **settle** quintic that matches the start's pose, rate and acceleration and comes to rest
    at ``p0 + v0 T1 / 2 + a0 T1^2 / 12`` (about where a smooth stop ends up), then the
    rest-to-rest **return** to ``p1``. One long quintic that matched a moving start would
    overshoot by about ``0.2 |v0| T`` - centimetres for a washout of a few seconds.

    Durations start from the rest-to-rest bounds on the largest leg displacement ``D``,
    ``T = max(15/8 D / v_max, sqrt(10/sqrt(3) D / a_max))`` (the settle from
    ``3 v_leg / a_max``), and are stretched by 15 % (at most ``max_stretch`` times) until the
    set-points sampled every ``dt`` comply; the return lasts at least ``min_duration``
    minus the settle. A start that already moves faster or accelerates harder than the limits
    cannot comply at once: the settle's limits are raised to the start's own leg speed and
    acceleration (never worse than where it starts), and the final limiter keeps the hard
    limits.
    """
    p0, v0, a0, p1 = (np.asarray(x, dtype=float).reshape(6) for x in (p0, v0, a0, p1))
    v_leg = float(np.max(np.abs(platform.leg_rates(p0, v0))))
    a_leg = float(np.max(np.abs(platform.leg_accelerations(p0, v0, a0))))
    z = np.zeros(6)
    segments = []
    start = p0
    if v_leg > 1e-9 or a_leg > 1e-9:
        T1 = max(4.0 * dt, 3.0 * v_leg / a_max)

        def settle(T):
            return Segment(p0, v0, a0, p0 + 0.5 * v0 * T + a0 * T * T / 12.0, T)

        seg = _fit(platform, settle, T1, max(v_max, v_leg), max(a_max, a_leg), dt, max_stretch)
        segments.append(seg)
        start = seg.p1
    l0 = np.asarray(platform.leg_lengths(start), dtype=float)
    l1 = np.asarray(platform.leg_lengths(p1), dtype=float)
    D = float(np.max(np.abs(l1 - l0)))
    T2 = max(float(min_duration) - sum(seg.T for seg in segments),
             QUINTIC_VELOCITY_PEAK * D / v_max, float(np.sqrt(QUINTIC_ACCELERATION_PEAK * D / a_max)), 2.0 * dt)
    segments.append(_fit(platform, lambda T: Segment(start, z, z, p1, T), T2, v_max, a_max, dt, max_stretch))
    return Ramp(tuple(segments))


@dataclass(frozen=True)
class LegRamp:
    """A rest-to-rest quintic in leg space: ``l(tau) = l0 + (l1 - l0) w(tau / T)`` with the
    :func:`smoothstep` weight ``w``.

    Each leg moves monotonically, so it stays between its start and end lengths (both inside
    the leg range); its peak speed is ``15/8 |l1 - l0| / T`` and its peak acceleration
    ``10/sqrt(3) |l1 - l0| / T^2``, and the sampled backward differences never exceed these
    peaks (mean value theorem).

    Attributes
    ----------
    l0, l1 : ndarray, shape (6,)
        Start and end leg lengths [m].
    T : float
        Duration [s].
    """

    l0: np.ndarray
    l1: np.ndarray
    T: float

    @property
    def duration(self) -> float:
        """[s]"""
        return float(self.T)

    def legs(self, tau: float) -> np.ndarray:
        """Leg lengths ``tau`` seconds after the start [m] (exactly ``l1`` from ``T`` on)."""
        if tau >= self.T:
            return self.l1.copy()
        w, _, _ = smoothstep(tau / self.T)
        return self.l0 + (self.l1 - self.l0) * w

    def done(self, tau: float) -> bool:
        return tau >= self.T


def plan_leg_ramp(l0, l1, *, v_max: float, a_max: float, dt: float, min_duration: float) -> LegRamp:
    """The shortest :class:`LegRamp` from rest at ``l0`` to rest at ``l1`` [m] whose legs stay
    within ``v_max`` [m/s] and ``a_max`` [m/s^2], lasting at least ``min_duration`` [s]:
    ``T = max(min_duration, 15/8 D / v_max, sqrt(10/sqrt(3) D / a_max), 2 dt)`` for the
    largest leg displacement ``D``."""
    l0 = np.asarray(l0, dtype=float).reshape(6).copy()
    l1 = np.asarray(l1, dtype=float).reshape(6).copy()
    D = float(np.max(np.abs(l1 - l0)))
    T = max(float(min_duration), QUINTIC_VELOCITY_PEAK * D / v_max,
            float(np.sqrt(QUINTIC_ACCELERATION_PEAK * D / a_max)), 2.0 * dt)
    return LegRamp(l0, l1, T)


def brake_legs(legs, leg_rates, deceleration: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One sample of braking: every leg's speed moves towards zero by ``deceleration * dt``.

    Returns the next set-points and their speeds ``(l + v_new dt, v_new)``.
    """
    v = np.asarray(leg_rates, dtype=float)
    step = deceleration * dt
    v_new = np.where(np.abs(v) <= step, 0.0, v - np.sign(v) * step)
    return np.asarray(legs, dtype=float) + v_new * dt, v_new


@dataclass(frozen=True)
class RigLimits:
    """The server's set-point limits for one platform and configuration.

    Attributes
    ----------
    leg_lo, leg_hi : float
        Limiter range ``[leg_min + margin, leg_max - margin]`` [m].
    v_max, a_max : float
        Limiter speed and acceleration limits [m/s], [m/s^2].
    park_legs : ndarray, shape (6,)
        Park set-points [m] (``safety.park_leg_length`` or ``leg_lo + 1 mm``).
    """

    leg_lo: float
    leg_hi: float
    v_max: float
    a_max: float
    park_legs: np.ndarray


def rig_limits(config, platform) -> RigLimits:
    """The limits :class:`~motioncue.server.pipeline.CueingPipeline` and ``motioncue rig`` use
    for ``config`` (a :class:`~motioncue.server.config.ServerConfig`)."""
    lo, hi, v_max, a_max = limiter_bounds(platform, config.limiter)
    # 1 mm above the limiter's floor: the park pose's own round-off never touches it
    park = config.safety.park_leg_length if config.safety.park_leg_length is not None else lo + 1e-3
    if not lo <= park <= hi:
        raise ConfigError("safety.park_leg_length", park,
                          f"a leg length within the limiter's range [{lo:g}, {hi:g}] m")
    return RigLimits(lo, hi, v_max, a_max, np.full(6, float(park)))

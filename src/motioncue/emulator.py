"""Platform emulator: the ground truth of what the driver felt.

The emulator stands in for the motion system. Each sample it receives a
:class:`~motioncue.protocol.PlatformCommand`, turns the commanded pose trajectory into leg
length set-points by inverse kinematics, and moves six simulated legs towards them:

* each leg is a **second-order position servo** (natural frequency ``bandwidth_hz``, damping
  ``damping``; appendix A.2.1 quotes 5-15 Hz for motion systems), optionally with velocity and
  acceleration feed-forward of the set-point, as industrial motion controllers use;
* the servo's acceleration and velocity saturate at the leg limits and the position stops hard
  at the **end stops** ``[leg_min, leg_max]``;
* set-points outside the leg range are clamped before the servo sees them: whatever the MCA
  asks, no leg is ever driven past its limit.

Every saturation or clamp is recorded as a :class:`LimitEvent`. The real pose comes from
forward kinematics of the simulated legs, its rates and accelerations from the leg rates and
accelerations (the exact first- and second-order kinematics), so perceived signals computed from
the emulator's output are those of the motion the legs really made.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import positive_float, positive_int
from .errors import ConfigError, ConvergenceError
from .protocol import PlatformCommand, PlatformState

__all__ = ["ServoConfig", "EmulatorConfig", "LimitEvent", "PlatformEmulator"]

EVENT_KINDS = ("setpoint_clamped", "velocity_limit", "acceleration_limit", "end_stop")


@dataclass(frozen=True)
class ServoConfig:
    """Second-order leg servo.

    Attributes
    ----------
    bandwidth_hz : float
        Natural frequency of the closed position loop [Hz] (A.2.1: 5-15 Hz).
    damping : float
        Damping ratio [-].
    feedforward : bool
        Feed the set-point's velocity and acceleration forward (tracking without lag).
    substeps : int
        Integration steps per controller sample.
    """

    bandwidth_hz: float = 10.0
    damping: float = 0.9
    feedforward: bool = True
    substeps: int = 10

    def __post_init__(self):
        bw = positive_float("servo.bandwidth_hz", self.bandwidth_hz, unit="Hz")
        if not 0.5 <= bw <= 200.0:
            raise ConfigError("servo.bandwidth_hz", bw, "a bandwidth between 0.5 and 200 Hz")
        positive_float("servo.damping", self.damping)
        positive_int("servo.substeps", self.substeps)


@dataclass(frozen=True)
class EmulatorConfig:
    """Emulator settings; ``None`` limits are taken from the platform.

    Attributes
    ----------
    servo : ServoConfig
    leg_velocity_max : float or None
        Leg speed limit [m/s].
    leg_acceleration_max : float or None
        Leg acceleration limit [m/s^2].
    """

    servo: ServoConfig = field(default_factory=ServoConfig)
    leg_velocity_max: float | None = None
    leg_acceleration_max: float | None = None

    def __post_init__(self):
        if self.leg_velocity_max is not None:
            positive_float("emulator.leg_velocity_max", self.leg_velocity_max, unit="m/s")
        if self.leg_acceleration_max is not None:
            positive_float("emulator.leg_acceleration_max", self.leg_acceleration_max, unit="m/s^2")


@dataclass(frozen=True)
class LimitEvent:
    """One limit reached.

    Attributes
    ----------
    t : float
        Time [s] at the start of the sample in which it happened.
    leg : int
        Leg index 0-5.
    kind : str
        One of ``setpoint_clamped``, ``velocity_limit``, ``acceleration_limit``, ``end_stop``
        (the emulator's), or ``command_limited`` (the final command limiter of
        :func:`motioncue.simulate` changed this leg's set-point).
    value : float
        The value that was limited: set-point length [m], leg speed [m/s], acceleration
        [m/s^2] or position [m]; for ``command_limited`` the leg length the MCA asked for [m].
    """

    t: float
    leg: int
    kind: str
    value: float


class PlatformEmulator:
    """Simulated motion system with leg servos, limits and end stops.

    Parameters
    ----------
    platform : motioncue.platform.StewartPlatform
    dt : float
        Controller sample time [s].
    config : EmulatorConfig, optional

    Examples
    --------
    >>> from motioncue.platform import StewartPlatform
    >>> emu = PlatformEmulator(StewartPlatform.preset("davsi"), dt=0.01)
    >>> state = emu.reset()
    >>> state = emu.step(PlatformCommand.hold([0.05, 0, 0, 0, 0, 0]))
    """

    def __init__(self, platform, dt: float, config: EmulatorConfig | None = None):
        self.platform = platform
        self.dt = positive_float("dt", dt, unit="s")
        self.config = config or EmulatorConfig()
        limits = platform.limits
        self.leg_min = float(limits.leg_min)
        self.leg_max = float(limits.leg_max)
        self.v_max = float(self.config.leg_velocity_max or limits.leg_velocity_max)
        self.a_max = float(self.config.leg_acceleration_max or limits.leg_acceleration_max)
        servo = self.config.servo
        self._wn = 2.0 * np.pi * servo.bandwidth_hz
        self._zeta = servo.damping
        self._ff = 1.0 if servo.feedforward else 0.0
        self._h = self.dt / servo.substeps
        self._tau = self._h * np.arange(1, servo.substeps + 1)
        self.events: list[LimitEvent] = []
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self, pose=None) -> PlatformState:
        """Put the platform at rest at ``pose`` (default neutral) at t = 0 and clear events."""
        pose = np.zeros(6) if pose is None else np.asarray(pose, dtype=float).reshape(6)
        self.platform.check_reachable(pose)
        self.t = 0.0
        self._pose = pose.copy()
        self._legs = np.asarray(self.platform.leg_lengths(pose), dtype=float).copy()
        self._leg_rates = np.zeros(6)
        self._leg_accels = np.zeros(6)
        self._pose_rate = np.zeros(6)
        self._pose_accel = np.zeros(6)
        self.events = []
        return self.state

    @property
    def state(self) -> PlatformState:
        return PlatformState(t=self.t, pose=self._pose, pose_rate=self._pose_rate,
                             pose_accel=self._pose_accel, legs=self._legs, leg_rates=self._leg_rates)

    def _event(self, kind: str, legs: np.ndarray, values: np.ndarray) -> None:
        for i in np.flatnonzero(legs):
            self.events.append(LimitEvent(self.t, int(i), kind, float(values[i])))

    # ------------------------------------------------------------------------------ step
    def setpoints(self, command: PlatformCommand) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Leg set-points (lengths, rates, accelerations), shape (substeps, 6) each."""
        tau = self._tau[:, None]
        q = command.pose + command.pose_rate * tau + 0.5 * command.pose_accel * tau**2
        dq = command.pose_rate + command.pose_accel * tau
        ddq = np.broadcast_to(command.pose_accel, q.shape)
        return self.platform.leg_motion(q, dq, ddq)

    def step(self, command: PlatformCommand) -> PlatformState:
        """Follow ``command`` for one sample; returns the measured state at ``t + dt``."""
        l_ref, dl_ref, ddl_ref = self.setpoints(command)
        out = (l_ref < self.leg_min) | (l_ref > self.leg_max)
        if out.any():
            # Clamp set-points into the range; their rates are dropped where clamped so the
            # servo settles against the limit instead of pushing through it.
            excess = np.maximum(l_ref - self.leg_max, self.leg_min - l_ref)
            worst = l_ref[excess.argmax(axis=0), np.arange(6)]
            self._event("setpoint_clamped", out.any(axis=0), worst)
            l_ref = np.clip(l_ref, self.leg_min, self.leg_max)
            dl_ref = np.where(out, 0.0, dl_ref)
            ddl_ref = np.where(out, 0.0, ddl_ref)
        wn, zeta, ff, h = self._wn, self._zeta, self._ff, self._h
        l, dl = self._legs.copy(), self._leg_rates.copy()
        hit_a = np.zeros(6, bool)
        hit_v = np.zeros(6, bool)
        hit_stop = np.zeros(6, bool)
        peak_a, peak_v = np.zeros(6), np.zeros(6)
        ddl = self._leg_accels
        for j in range(l_ref.shape[0]):
            ddl = ff * ddl_ref[j] + 2.0 * zeta * wn * (ff * dl_ref[j] - dl) + wn * wn * (l_ref[j] - l)
            sat = np.abs(ddl) > self.a_max
            if sat.any():
                hit_a |= sat
                peak_a = np.where(sat & (np.abs(ddl) > np.abs(peak_a)), ddl, peak_a)
                ddl = np.clip(ddl, -self.a_max, self.a_max)
            dl_new = dl + h * ddl
            sat = np.abs(dl_new) > self.v_max
            if sat.any():
                hit_v |= sat
                peak_v = np.where(sat & (np.abs(dl_new) > np.abs(peak_v)), dl_new, peak_v)
                dl_new = np.clip(dl_new, -self.v_max, self.v_max)
            ddl = (dl_new - dl) / h
            l_new = l + h * dl_new  # semi-implicit Euler: stable for wn*h << 1
            stop = (l_new < self.leg_min) | (l_new > self.leg_max)
            if stop.any():
                hit_stop |= stop
                l_new = np.clip(l_new, self.leg_min, self.leg_max)
                dl_new = np.where(stop, 0.0, dl_new)
                ddl = np.where(stop, (dl_new - dl) / h, ddl)
            l, dl = l_new, dl_new
        self._event("acceleration_limit", hit_a, peak_a)
        self._event("velocity_limit", hit_v, peak_v)
        self._event("end_stop", hit_stop, l)
        self._legs, self._leg_rates, self._leg_accels = l, dl, ddl
        self.t += self.dt
        self._update_pose()
        return self.state

    def _update_pose(self) -> None:
        p = self.platform
        try:
            pose = p.forward_kinematics(self._legs, guess=self._pose)
        except ConvergenceError:
            # the previous pose is a poor guess only after a violent jump; neutral always works
            pose = p.forward_kinematics(self._legs, guess=np.zeros(6))
        self._pose = np.asarray(pose, dtype=float)
        # one pose Jacobian serves both inverse problems on this hot path
        self._pose_rate, self._pose_accel = p.pose_motion_from_leg_motion(
            self._pose, self._leg_rates, self._leg_accels)

    # ---------------------------------------------------------------------------- report
    def event_counts(self) -> dict[str, int]:
        """Number of events of each kind."""
        counts = {k: 0 for k in EVENT_KINDS}
        for e in self.events:
            counts[e.kind] += 1
        return counts

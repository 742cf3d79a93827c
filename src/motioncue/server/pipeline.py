"""The server's computation, free of sockets and clocks: telemetry in, one command per tick.

:class:`CueingPipeline` owns the telemetry adapter, the online reference, the MCA, the final
limiter, the platform feedback (emulator or command) and the safety state machine. The
real-time loop (:mod:`.loop`) and ``motioncue replay`` (:mod:`.recording`) drive it the same
way - ``feed(packet, arrival)`` for every datagram, ``request(control)`` for control
commands, ``tick(now)`` once per output sample - so a recording replays bit for bit.

While cueing, one tick is the same computation as one sample of
:func:`motioncue.simulation.simulate`::

    f_s, omega_s, perceived = reference.step(f, omega)          # ReferenceGenerator
    command = mca.step(CueingInput(k dt, f_s, omega_s, perceived, preview), state)
    legs = limiter(leg_lengths(command.pose))                   # unchanged when within limits
    state = emulator.step(command)                              # feedback = "emulator"

Phases (:class:`Phase`)::

    PARKED --start--> STARTING --ramp done--> WAITING --fresh telemetry--> RUNNING
    RUNNING --stale / MCA error--> WASHOUT --ramp done--> WAITING
    WASHOUT --fresh telemetry--> RESUMING (cross-fade to the restarted MCA) --> RUNNING
    WAITING --fresh telemetry--> RESUMING (fade-in from neutral; safety.fade_in) --> RUNNING
    any --stop--> STOPPING (to neutral) --> PARKING (to park) --> PARKED
    any --estop--> ESTOP_BRAKING (legs decelerate to rest) --> ESTOP_PARKING --> PARKED (latched)

The e-stop's park ramp is planned in leg space (:func:`~.safety.plan_leg_ramp`): every leg
moves monotonically from where braking left it to the park length, so none leaves the leg
range and the limiter never has to hold one. With ``safety.state_dir`` the latch is a file
(:class:`~.startup.EstopLatch`) that a restart reads: it stays PARKED until ``reset``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..errors import ConfigError, ConvergenceError, WorkspaceError
from ..platform import load_platform
from ..protocol import (CueingInput, PlatformCommand, PlatformState, RealTimeSplit,
                        check_platform, neutral_state)
from ..reference import ReferenceGenerator
from .config import ServerConfig
from .formats import make_adapter
from .packets import DROP_REASONS, NO_INPUT, Control, PacketDropped, Sample, Status
from .safety import CommandLimiter, Ramp, Segment, brake_legs, plan_leg_ramp, plan_ramp, rig_limits, smoothstep

__all__ = ["Phase", "TickOutput", "CueingPipeline", "load_platform", "build_mca"]

log = logging.getLogger("motioncue.server")


class Phase(Enum):
    """What the server is doing."""

    PARKED = "parked"
    STARTING = "starting"
    WAITING = "waiting"
    RUNNING = "running"
    RESUMING = "resuming"
    WASHOUT = "washout"
    STOPPING = "stopping"
    PARKING = "parking"
    ESTOP_BRAKING = "estop_braking"
    ESTOP_PARKING = "estop_parking"


_RAMP_PHASES = (Phase.STARTING, Phase.WASHOUT, Phase.STOPPING, Phase.PARKING, Phase.ESTOP_PARKING)
_STATUS = {
    Phase.PARKED: Status.PARKED, Phase.STARTING: Status.RAMPING, Phase.WAITING: Status.WAITING,
    Phase.RUNNING: Status.RUNNING, Phase.RESUMING: Status.RUNNING | Status.RESUMING,
    Phase.WASHOUT: Status.WASHOUT, Phase.STOPPING: Status.RAMPING | Status.STOPPING,
    Phase.PARKING: Status.RAMPING | Status.STOPPING, Phase.ESTOP_BRAKING: Status.ESTOP,
    Phase.ESTOP_PARKING: Status.ESTOP | Status.RAMPING,
}


@dataclass(frozen=True)
class TickOutput:
    """The result of one tick (what goes into the command packet, and why).

    Attributes
    ----------
    seq : int
        Output sequence number (tick index).
    status : Status
    input_seq : int
        ``seq`` of the telemetry sample the MCA used, or ``0xFFFFFFFF``.
    t : float
        Server time of the tick [s] (since the first tick).
    legs, pose : ndarray, shape (6,)
        Limited leg set-points [m] and their forward kinematics [m, rad].
    phase : Phase
    limited : bool
    sample_arrival : float or None
        Arrival time [s] of the sample first used in this tick (for the latency statistics).
    """

    seq: int
    status: Status
    input_seq: int
    t: float
    legs: np.ndarray
    pose: np.ndarray
    phase: Phase
    limited: bool
    sample_arrival: float | None


def build_mca(config: ServerConfig, platform):
    """The MCA named in ``config`` at the server's rate (``cueing.make``)."""
    from ..cueing import make

    scenario = None
    if config.mca_scenario is not None:
        from .. import scenarios

        scenario = scenarios.get(config.mca_scenario)
    try:
        mca = make(config.mca, platform=platform, dt=config.dt, scenario=scenario,
                   reference=config.reference, **config.mca_options)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        # a wrongly typed option reaches the MCA's own config class: one line, not a traceback
        raise ConfigError("mca_options", config.mca_options,
                          f"options the {config.mca!r} MCA accepts ({exc})") from None
    if abs(float(mca.dt) - config.dt) > 1e-12:
        raise ConfigError("rate_hz", config.rate_hz, f"the MCA's rate (its dt is {mca.dt} s)")
    if isinstance(mca, RealTimeSplit):
        # an RTI MPC prepares the next QP after the command is sent (CueingPipeline.after_send),
        # not before: the same computation in the same order, with less latency
        mca.defer_preparation = True
    return mca


def _solver_failed(diag: dict, last_count: float | None) -> tuple[bool, float | None]:
    """Whether the last MCA step reported a solver failure; MCAs with a cumulative
    ``solver_failures`` counter (the MPCs) are read by its increments, others by ``status``."""
    if "solver_failures" in diag:
        count = float(diag["solver_failures"])
        failed = last_count is not None and count > last_count
        return failed, count
    status = diag.get("status", 0.0)
    return bool(np.isfinite(status) and status != 0.0), last_count


class CueingPipeline:
    """Telemetry -> reference -> MCA -> limiter -> feedback, under the safety state machine.

    Parameters
    ----------
    config : ServerConfig
    platform : StewartPlatform, optional
        Default: ``load_platform(config.platform)``.
    mca : MotionCueingAlgorithm, optional
        Default: :func:`build_mca`. Its ``dt`` must be ``config.dt``; one built for a platform
        (:class:`~motioncue.protocol.PlatformBound`) must have been built for ``platform``.
    """

    def __init__(self, config: ServerConfig, platform=None, mca=None):
        self.config = config
        self.dt = dt = config.dt
        self.platform = platform if platform is not None else load_platform(config.platform)
        self.mca = mca if mca is not None else build_mca(config, self.platform)
        check_platform(self.mca, self.platform)
        self.horizon = np.asarray(self.mca.horizon, dtype=float)
        self.adapter = make_adapter(config.input)
        self.reference = ReferenceGenerator(config.reference, dt)
        p = self.platform
        safety = config.safety
        limits = rig_limits(config, p)
        self.leg_lo, self.leg_hi, self.v_max, self.a_max = limits.leg_lo, limits.leg_hi, limits.v_max, limits.a_max
        self.limiter = CommandLimiter(self.leg_lo, self.leg_hi, self.v_max, self.a_max, dt)
        self.park_legs = limits.park_legs
        self.park_pose = np.asarray(p.forward_kinematics(self.park_legs, guess=np.zeros(6)), dtype=float)
        self.neutral_legs = np.asarray(p.leg_lengths(np.zeros(6)), dtype=float)
        self.emulator = None
        if config.feedback == "emulator":
            from ..emulator import PlatformEmulator

            self.emulator = PlatformEmulator(p, dt)
        self.counters = {"packets": 0, "accepted": 0, "ticks": 0, "limited": 0, "solver_failures": 0,
                         "mca_errors": 0, "fk_failures": 0, "washouts": 0, "resumes": 0, "estops": 0,
                         "dropped": {r: 0 for r in DROP_REASONS}}
        self._pending: list[Control] = []
        self._pending_feedback: PlatformCommand | None = None
        self._ramp_finished = False
        self._mca_active = False
        self._t0: float | None = None
        self._tick = 0
        self._latest: Sample | None = None
        self._latest_new = False
        self._solver_count: float | None = None
        self._resume_not_before = -np.inf
        self.shutdown_requested = False
        self.estop_latched = False
        self._latch = None
        self._latch_write: str | None = None
        if safety.state_dir is not None:
            from .startup import EstopLatch

            out = config.output
            self._latch = EstopLatch(safety.state_dir, f"{out.host}-{out.port}")
            if self._latch.is_set():
                self.estop_latched = True
                log.warning("e-stop latch set by %s (%s): the platform stays parked until 'reset'",
                            self._latch.describe(), self._latch.path)
        self._park(initial=True)
        if safety.auto_start:
            self._pending.append(Control.START)

    # ================================================================== inputs
    def feed(self, data: bytes, arrival: float) -> Sample | None:
        """Decode one telemetry datagram; the sample if accepted, None if dropped (counted)."""
        self.counters["packets"] += 1
        try:
            sample = self.adapter.decode(data, arrival)
        except PacketDropped as exc:
            self.counters["dropped"][exc.reason] += 1
            return None
        except Exception:  # a parser bug must not stop the server; count it as malformed
            log.exception("telemetry decoder failed")
            self.counters["dropped"]["wrong_size"] += 1
            return None
        self.counters["accepted"] += 1
        self._latest = sample
        self._latest_new = True
        return sample

    def request(self, command: Control) -> None:
        """Queue a control command; it takes effect at the next tick."""
        self._pending.append(Control(command))

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def finished(self) -> bool:
        """A shutdown was requested and the platform is parked."""
        return self.shutdown_requested and self._phase is Phase.PARKED

    def is_fresh(self, now: float) -> bool:
        """Whether the latest valid sample is younger than the watchdog timeout."""
        return (self._latest is not None
                and now - self._latest.arrival <= self.config.safety.watchdog_timeout)

    def takes_telemetry(self, now: float) -> bool:
        """Whether a fresh sample would be cued at a tick now (lockstep ticks on it): while
        cueing, when waiting at neutral, or during a washout that may resume."""
        ph = self._phase
        return (ph in (Phase.RUNNING, Phase.RESUMING, Phase.WAITING)
                or (ph is Phase.WASHOUT and now >= self._resume_not_before))

    @property
    def last_arrival(self) -> float | None:
        return None if self._latest is None else self._latest.arrival

    # ================================================================== state helpers
    def _set_phase(self, phase: Phase, reason: str = "") -> None:
        log.info("phase %s -> %s%s", self._phase.value if hasattr(self, "_phase") else "-",
                 phase.value, f" ({reason})" if reason else "")
        self._phase = phase

    def _next_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, rate and acceleration the last command reaches at this tick (continuity)."""
        c, dt = self._cmd, self.dt
        return (c.pose + c.pose_rate * dt + 0.5 * c.pose_accel * dt * dt,
                c.pose_rate + c.pose_accel * dt, c.pose_accel.copy())

    def _plan(self, target, v_frac: float, a_frac: float, min_duration: float) -> Ramp:
        p0, v0, a0 = self._next_state()
        return plan_ramp(self.platform, p0, v0, a0, target, v_max=self.v_max * v_frac,
                         a_max=self.a_max * a_frac, dt=self.dt, min_duration=min_duration)

    def _begin_ramp(self, phase: Phase, ramp: Ramp, reason: str = "") -> None:
        self._ramp = ramp
        self._ramp_k0 = self._tick
        self._set_phase(phase, reason or f"{ramp.duration:.2f} s")

    def _ramp_tau(self) -> float:
        return (self._tick - self._ramp_k0) * self.dt

    def _park(self, initial: bool = False) -> None:
        self._cmd = PlatformCommand.hold(self.park_pose)
        self._pose_out = self.park_pose.copy()
        if initial:
            self.limiter.reset(self.park_legs)
            if self.emulator is not None:
                self._state = self.emulator.reset(self.park_pose)
            else:
                z = np.zeros(6)
                self._state = PlatformState(t=0.0, pose=self.park_pose, pose_rate=z, pose_accel=z,
                                            legs=self.park_legs, leg_rates=z)
            self._phase = Phase.PARKED
        else:
            self._set_phase(Phase.PARKED)

    def _washout(self, reason: str) -> None:
        s = self.config.safety
        ramp = self._plan(np.zeros(6), 1.0, 1.0, s.washout_time)
        self.counters["washouts"] += 1
        self.last_washout_duration = ramp.duration
        if ramp.duration > s.washout_time + 1e-9:
            log.warning("washout needs %.2f s (> washout_time %.2f s) to respect the leg limits",
                        ramp.duration, s.washout_time)
        self._begin_ramp(Phase.WASHOUT, ramp, f"{reason}, {ramp.duration:.2f} s")

    def _start_stop(self) -> None:
        s = self.config.safety
        self._begin_ramp(Phase.STOPPING, self._plan(np.zeros(6), s.ramp_velocity_fraction,
                                                    s.ramp_acceleration_fraction, s.min_ramp_time))

    def _start_mca(self, fresh: bool) -> None:
        """Reset reference and MCA; a fresh start re-seats the feedback at neutral, at rest."""
        self.reference.reset()
        if fresh:
            self.limiter.reset(self.neutral_legs)
            self._cmd = PlatformCommand.hold(np.zeros(6))
            if self.emulator is not None:
                # WAITING holds neutral at rest: re-seat the emulator there exactly, so the run
                # is the same computation as simulate() from its first sample
                self._state = self.emulator.reset()
            else:
                self._state = neutral_state(self.neutral_legs)
        self.mca.reset(self._state)
        self._mca_k = 0
        self._solver_count = None
        if fresh and not self.config.safety.fade_in:
            self._set_phase(Phase.RUNNING, "telemetry")
        elif fresh:
            # fade in from the neutral hold like a resume from a washout: the MCA's first
            # commands after a mid-corner restart start with a step in acceleration
            z = np.zeros(6)
            self._ramp = Ramp((Segment(z, z, z, z, self.dt),))
            self._ramp_k0 = self._fade_k0 = self._tick
            self._set_phase(Phase.RESUMING, "telemetry, fade-in")
        else:
            self.counters["resumes"] += 1
            self._fade_k0 = self._tick
            self._set_phase(Phase.RESUMING, "telemetry back")

    def _apply_controls(self) -> None:
        pending, self._pending = self._pending, []
        s = self.config.safety
        for cmd in pending:
            ph = self._phase
            if cmd is Control.ESTOP:
                self.counters["estops"] += 1
                self.estop_latched = True
                self._latch_write = "set"   # written after the command is on the wire
                if ph not in (Phase.PARKED, Phase.ESTOP_BRAKING, Phase.ESTOP_PARKING):
                    self._set_phase(Phase.ESTOP_BRAKING, "e-stop")
            elif cmd is Control.RESET:
                if ph is Phase.PARKED:
                    if self.estop_latched and self._latch is not None:
                        self._latch.clear()
                    self._latch_write = None
                    self.estop_latched = False
            elif cmd is Control.START:
                if ph is Phase.PARKED and not self.estop_latched:
                    self._begin_ramp(Phase.STARTING, self._plan(np.zeros(6), s.ramp_velocity_fraction,
                                                                s.ramp_acceleration_fraction, s.min_ramp_time))
            elif cmd in (Control.STOP, Control.SHUTDOWN):
                if cmd is Control.SHUTDOWN:
                    self.shutdown_requested = True
                if ph not in (Phase.PARKED, Phase.STOPPING, Phase.PARKING, Phase.ESTOP_BRAKING,
                              Phase.ESTOP_PARKING):
                    self._start_stop()

    # ================================================================== the tick
    def tick(self, now: float) -> TickOutput:
        """Compute the command of one output sample at monotonic time ``now`` [s]."""
        if self._t0 is None:
            self._t0 = now
        self.after_send()
        self._apply_controls()
        fresh = self.is_fresh(now)
        new = self._latest_new and fresh
        self._latest_new = False
        ph = self._phase
        if ph is Phase.WAITING and new:
            self._start_mca(fresh=True)
        elif ph is Phase.WASHOUT and new and now >= self._resume_not_before:
            self._start_mca(fresh=False)
        elif ph in (Phase.RUNNING, Phase.RESUMING) and not fresh:
            self._washout("stale")

        status = Status(0)
        input_seq = NO_INPUT
        arrival = None
        leg_target = None           # leg-space sources (park hold, e-stop braking)
        cmd = None                  # pose-space sources
        ph = self._phase
        self._mca_active = False
        if ph in (Phase.RUNNING, Phase.RESUMING):
            self._mca_active = True
            sample = self._latest
            mca_cmd, failed = self._step_mca(sample)
            if mca_cmd is None:
                self._washout("mca_error")
                self._resume_not_before = now + self.config.safety.crossfade_time
                ph = self._phase
            else:
                input_seq = sample.seq & 0xFFFFFFFF
                arrival = sample.arrival if new else None
                if failed:
                    status |= Status.SOLVER_FAILURE
                cmd = mca_cmd if ph is Phase.RUNNING else self._blend(mca_cmd)
        self._ramp_finished = False
        if ph is Phase.ESTOP_PARKING:
            tau = self._ramp_tau()
            leg_target = self._ramp.legs(tau)
            self._ramp_finished = self._ramp.done(tau)
        elif ph in _RAMP_PHASES:
            tau = self._ramp_tau()
            cmd = self._ramp.command(tau)
            # the ramp's last sample is its end point exactly; the next phase starts next tick
            self._ramp_finished = self._ramp.done(tau)
            if ph in (Phase.PARKING, Phase.ESTOP_PARKING) and self._ramp_finished:
                leg_target, cmd = self.park_legs.copy(), None
        elif ph is Phase.WAITING:
            cmd = PlatformCommand.hold(np.zeros(6))
        elif ph is Phase.PARKED:
            leg_target = self.park_legs.copy()
        elif ph is Phase.ESTOP_BRAKING:
            # a hair below the limiter's own bound, so round-off never flags the braking as limited
            decel = self.a_max * self.config.safety.estop_deceleration_fraction * (1.0 - 1e-6)
            leg_target, _ = brake_legs(self.limiter.legs, self.limiter.rates, decel, self.dt)

        if cmd is not None:
            leg_target = np.asarray(self.platform.leg_lengths(cmd.pose), dtype=float)
        legs, limited = self.limiter.apply(leg_target)
        if cmd is not None and not limited:
            # the legs are IK(cmd.pose) untouched: forward kinematics would only give the pose
            # back (to 1e-9) at about 0.2 ms a tick
            pose = np.array(cmd.pose, dtype=float)
        else:
            pose = self._forward_kinematics(legs)
        if limited or cmd is None:
            if limited:
                self.counters["limited"] += 1
            rate = np.asarray(self.platform.pose_rate_from_leg_rates(pose, self.limiter.rates), dtype=float)
            cmd = PlatformCommand(pose=pose, pose_rate=rate)
        self._cmd = cmd
        self._pending_feedback = cmd   # applied by after_send() (or the next tick)
        self._pose_out = pose

        status |= _STATUS[ph]
        if limited:
            status |= Status.LIMITED
        if not fresh:
            status |= Status.STALE
        if self.estop_latched:
            status |= Status.ESTOP
        out = TickOutput(seq=self._tick, status=status, input_seq=input_seq, t=now - self._t0,
                         legs=legs, pose=pose, phase=ph, limited=limited, sample_arrival=arrival)
        self._tick += 1
        self.counters["ticks"] += 1
        self._advance_phase()
        return out

    def after_send(self) -> None:
        """Work that can wait until the command is on the wire: the platform feedback
        (emulator step) and an MPC's preparation phase. Idempotent; :meth:`tick` calls it
        first if the loop did not."""
        if self._latch_write is not None and self._latch is not None:
            self._latch.set()
        self._latch_write = None
        cmd = self._pending_feedback
        if cmd is None:
            return
        self._pending_feedback = None
        self._feedback(cmd)
        if self._mca_active and isinstance(self.mca, RealTimeSplit):
            self.mca.prepare()

    # ================================================================== tick parts
    def _step_mca(self, sample: Sample):
        f_s, w_s, perceived = self.reference.step(sample.f, sample.omega)
        t = self._mca_k * self.dt
        # the reference's causal prediction ("constant" or "trend"), built online
        preview = self.reference.preview(t, self.horizon) if self.horizon.size else None
        inp = CueingInput(t=t, f=f_s, omega=w_s, perceived=perceived, preview=preview)
        try:
            cmd = self.mca.step(inp, self._state)
            diag = self.mca.diagnostics()
        except Exception:
            log.exception("MCA %s failed", getattr(self.mca, "name", "?"))
            self.counters["mca_errors"] += 1
            return None, False
        if not (np.all(np.isfinite(cmd.pose)) and np.all(np.isfinite(cmd.pose_rate))
                and np.all(np.isfinite(cmd.pose_accel))):
            self.counters["mca_errors"] += 1
            log.error("MCA %s returned a non-finite command", getattr(self.mca, "name", "?"))
            return None, False
        self._mca_k += 1
        failed, self._solver_count = _solver_failed(diag, self._solver_count)
        if failed:
            self.counters["solver_failures"] += 1
        return cmd, failed

    def _blend(self, mca_cmd: PlatformCommand) -> PlatformCommand:
        """Cross-fade from the washout ramp to the MCA with a quintic weight (C2 in time)."""
        T = self.config.safety.crossfade_time
        w, dw, ddw = smoothstep((self._tick - self._fade_k0) * self.dt / T)
        dw, ddw = dw / T, ddw / T**2
        r = self._ramp.command(self._ramp_tau())
        dp = mca_cmd.pose - r.pose
        dv = mca_cmd.pose_rate - r.pose_rate
        return PlatformCommand(
            pose=r.pose + w * dp,
            pose_rate=(1 - w) * r.pose_rate + w * mca_cmd.pose_rate + dw * dp,
            pose_accel=(1 - w) * r.pose_accel + w * mca_cmd.pose_accel + 2.0 * dw * dv + ddw * dp)

    def _forward_kinematics(self, legs: np.ndarray) -> np.ndarray:
        p = self.platform
        for guess in (self._pose_out, np.zeros(6)):
            try:
                return np.asarray(p.forward_kinematics(legs, guess=guess), dtype=float)
            except (ConvergenceError, WorkspaceError):
                continue
        self.counters["fk_failures"] += 1
        log.error("forward kinematics failed for legs %s: e-stop", legs.tolist())
        if self._phase not in (Phase.PARKED, Phase.ESTOP_BRAKING, Phase.ESTOP_PARKING):
            self.request(Control.ESTOP)
        return self._pose_out.copy()

    def _feedback(self, cmd: PlatformCommand) -> None:
        if self.emulator is not None:
            self._state = self.emulator.step(cmd)
            return
        dt = self.dt
        pose = cmd.pose + cmd.pose_rate * dt + 0.5 * cmd.pose_accel * dt * dt
        rate = cmd.pose_rate + cmd.pose_accel * dt
        p = self.platform
        self._state = PlatformState(t=getattr(self, "_mca_k", 0) * dt, pose=pose, pose_rate=rate,
                                    pose_accel=cmd.pose_accel, legs=p.leg_lengths(pose),
                                    leg_rates=p.leg_rates(pose, rate))

    def _advance_phase(self) -> None:
        """Transitions that happen when a ramp, braking or cross-fade has finished."""
        ph = self._phase
        s = self.config.safety
        if ph in _RAMP_PHASES and self._ramp_finished:
            if ph is Phase.STARTING or ph is Phase.WASHOUT:
                self._set_phase(Phase.WAITING, "at neutral")
            elif ph is Phase.STOPPING:
                self._begin_ramp(Phase.PARKING, self._plan(self.park_pose, s.ramp_velocity_fraction,
                                                           s.ramp_acceleration_fraction, s.min_ramp_time))
            elif ph is Phase.PARKING or ph is Phase.ESTOP_PARKING:
                self._park()
        elif ph is Phase.RESUMING and (self._tick - self._fade_k0) * self.dt >= s.crossfade_time:
            self._set_phase(Phase.RUNNING, "cross-fade done")
        elif ph is Phase.ESTOP_BRAKING and np.all(self.limiter.rates == 0.0):
            self._cmd = PlatformCommand.hold(self._pose_out)
            # in leg space: a pose-space path to park can dip through the leg floor
            self._begin_ramp(Phase.ESTOP_PARKING, plan_leg_ramp(
                self.limiter.legs, self.park_legs, v_max=self.v_max * s.estop_park_velocity_fraction,
                a_max=self.a_max * s.ramp_acceleration_fraction, dt=self.dt, min_duration=s.min_ramp_time))

"""Commissioning a rig: ``motioncue rig test | jog | park | show``.

Moves a platform by hand, through the same machinery as ``motioncue serve``: every set-point
is planned by :func:`~motioncue.server.safety.plan_ramp` (rest-to-rest quintics, stretched
until the sampled legs respect the ramp fractions of the leg speed and acceleration limits)
and then passes the :class:`~motioncue.server.safety.CommandLimiter` built exactly as the
server builds it (``[limiter]`` of the configuration), and goes out through the same output
sink (``[output]``: format, actuator map, transport).

* ``test`` - from park to neutral, then each DOF in turn (surge, sway, heave, roll, pitch,
  yaw) to ``+A``, ``-A`` and back to neutral, ``A`` a fraction (``--amplitude``, default 0.2)
  of that axis' single-axis excursion, slowly (``--speed``, default 0.25 of the server's ramp
  speed), then back to park;
* ``jog`` - from park to the pose given with ``--pose``, hold it ``--hold`` seconds, back to
  park (``--stay``: end at the pose; the controller holds the last set-point);
* ``park`` - from ``--from`` (default neutral) to park;
* ``show`` - print, for ``--pose``, each actuator's leg length and counts and the frame that
  would be sent (nothing is sent).

Each moving command assumes the platform starts where the previous one left it: at park
(where ``serve`` and ``rig`` leave it), or at ``--from`` for ``park``. Ctrl-C or an
``ESTOP`` control packet (``[control]``, as for ``serve``) brakes every leg at the limiter's
deceleration and then parks slowly (``safety.estop_park_velocity_fraction``); a ``STOP``
packet ends the sequence and parks at the session's speed. ``--dry-run`` sends the same
frames without waiting for their time slots (no pacing), without asking for confirmation and
without a control socket: for checking a setup against a receiver, never for a connected rig.
"""

from __future__ import annotations

import math
import signal
import socket
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .packets import NO_INPUT, Control, PacketDropped, Status, decode_control
from .safety import CommandLimiter, RigLimits, brake_legs, plan_ramp, rig_limits

__all__ = ["RigLimits", "rig_limits", "RigFrame", "RigSession", "parse_pose", "AXES",
           "commissioning_moves", "add_setup_arguments", "apply_setup_arguments", "add_rig_arguments", "run_rig"]

#: Pose axes in pose order (what ``test`` moves, one after the other).
AXES = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class RigFrame:
    """One sent set-point (the fields an output encoder reads)."""

    seq: int
    status: int
    input_seq: int
    t: float
    legs: np.ndarray
    pose: np.ndarray


class _Stop(Exception):
    def __init__(self, estop: bool):
        self.estop = estop


class RigSession:
    """Planned, limited moves sent through an output sink, one frame per sample.

    Parameters
    ----------
    config : ServerConfig
        Its ``rate_hz``, ``[limiter]``, ``[safety]`` and ``[control]`` apply.
    platform : StewartPlatform
    sink : OutputSink or None
        Where frames go; None keeps them only in :attr:`frames`.
    realtime : bool
        Pace frames at ``rate_hz`` on the monotonic clock (False: as fast as computed).
    start_pose : array_like, shape (6,), optional
        Where the platform is now; default the park pose.
    speed : float
        Fraction of the server's ramp speed and acceleration fractions for every move [-].
    keep_frames : bool
        Keep every frame in :attr:`frames` (tests, ``--dry-run`` summaries).
    """

    def __init__(self, config, platform, sink=None, *, realtime: bool = True, start_pose=None,
                 speed: float = 1.0, keep_frames: bool = True):
        self.config, self.platform, self.sink = config, platform, sink
        self.dt = config.dt
        self.limits = rig_limits(config, platform)
        self.realtime = realtime
        self.speed = float(speed)
        self.park_pose = np.asarray(platform.forward_kinematics(self.limits.park_legs, guess=np.zeros(6)), dtype=float)
        pose = self.park_pose if start_pose is None else np.asarray(start_pose, dtype=float).reshape(6)
        self.limiter = CommandLimiter(self.limits.leg_lo, self.limits.leg_hi, self.limits.v_max,
                                      self.limits.a_max, self.dt)
        self.limiter.reset(np.asarray(platform.leg_lengths(pose), dtype=float))
        self.pose = pose.copy()
        self.frames: list[RigFrame] = []
        self.keep_frames = keep_frames
        self.limited = 0
        self.send_errors = 0
        self.stopped: str | None = None
        self._seq = 0
        self._t0: float | None = None
        self._control = None
        self._interrupted = False
        if config.control.enabled:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                s.bind((config.control.host, config.control.port))
            except OSError as exc:
                s.close()
                raise ConfigError("control.port", config.control.port,
                                  f"a free UDP port for the e-stop packets ({exc}); is serve running?") from None
            s.setblocking(False)
            self._control = s

    # -------------------------------------------------------------------------- sending
    def _poll_stop(self, estop_only: bool = False) -> None:
        if self._interrupted:
            raise _Stop(estop=True)
        while self._control is not None:
            try:
                data = self._control.recv(64)
            except (BlockingIOError, InterruptedError):
                return
            try:
                cmd = decode_control(data)
            except PacketDropped:
                continue
            if cmd is Control.ESTOP:
                raise _Stop(estop=True)
            if cmd in (Control.STOP, Control.SHUTDOWN) and not estop_only:
                raise _Stop(estop=False)

    def _emit(self, target_legs, pose_wish, status: int) -> None:
        legs, limited = self.limiter.apply(target_legs)
        if limited:
            self.limited += 1
            status |= Status.LIMITED
            pose = np.asarray(self.platform.forward_kinematics(legs, guess=self.pose), dtype=float)
        else:
            pose = np.asarray(pose_wish, dtype=float) if pose_wish is not None else \
                np.asarray(self.platform.forward_kinematics(legs, guess=self.pose), dtype=float)
        self.pose = pose
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        due = self._t0 + self._seq * self.dt
        if self.realtime and due > now:
            time.sleep(due - now)
        frame = RigFrame(self._seq, int(status), NO_INPUT, self._seq * self.dt, legs, pose)
        if self.sink is not None:
            try:
                self.sink.send(frame)
            except OSError:
                self.send_errors += 1
        if self.keep_frames:
            self.frames.append(frame)
        self._seq += 1

    def _ramp(self, target, v_frac: float, a_frac: float, status: int, check: str = "all") -> None:
        v0 = np.zeros(6)
        ramp = plan_ramp(self.platform, self.pose, v0, v0, np.asarray(target, dtype=float),
                         v_max=self.limits.v_max * v_frac, a_max=self.limits.a_max * a_frac, dt=self.dt,
                         min_duration=self.config.safety.min_ramp_time)
        n = int(math.ceil(ramp.duration / self.dt - 1e-9))
        for k in range(1, n + 1):
            if check != "none":
                self._poll_stop(estop_only=check == "estop")
            cmd = ramp.command(k * self.dt)
            self._emit(np.asarray(self.platform.leg_lengths(cmd.pose), dtype=float), cmd.pose, status)

    # ---------------------------------------------------------------------------- moves
    def move_to(self, pose) -> None:
        """Ramp from the current pose (at rest) to ``pose`` [m, rad] at the session's speed."""
        s = self.config.safety
        self._ramp(pose, s.ramp_velocity_fraction * self.speed, s.ramp_acceleration_fraction * self.speed,
                   Status.RAMPING)

    def hold(self, seconds: float) -> None:
        """Hold the current pose for ``seconds`` [s]."""
        legs = self.limiter.legs
        for _ in range(int(round(seconds / self.dt))):
            self._poll_stop()
            self._emit(legs, self.pose, Status.RUNNING)

    def park(self) -> None:
        """Ramp to park at the session's speed, then send one ``PARKED`` frame (an e-stop on the way brakes and parks slowly)."""
        s = self.config.safety
        try:
            self._ramp(self.park_pose, s.ramp_velocity_fraction * self.speed,
                       s.ramp_acceleration_fraction * self.speed, Status.RAMPING | Status.STOPPING, check="estop")
        except _Stop:
            self.stopped = "estop"
            self._estop_park()
            return
        self._emit(self.limits.park_legs, None, Status.PARKED)

    def _estop_park(self) -> None:
        s = self.config.safety
        decel = self.limits.a_max * s.estop_deceleration_fraction * (1.0 - 1e-6)
        while np.any(self.limiter.rates != 0.0):
            legs, _ = brake_legs(self.limiter.legs, self.limiter.rates, decel, self.dt)
            self._emit(legs, None, Status.ESTOP)
        self._ramp(self.park_pose, s.estop_park_velocity_fraction, s.ramp_acceleration_fraction,
                   Status.ESTOP | Status.RAMPING, check="none")
        self._emit(self.limits.park_legs, None, Status.ESTOP | Status.PARKED)

    def run(self, moves, end_at_park: bool = True) -> None:
        """Run ``moves`` (callables taking the session) and park at the end; a Ctrl-C or an
        e-stop packet brakes and parks (:attr:`stopped` says which)."""
        old = None
        if sys.platform != "win32":
            try:
                old = signal.signal(signal.SIGINT, self._on_sigint)
            except ValueError:  # not the main thread (tests)
                old = None
        try:
            try:
                for move in moves:
                    move(self)
            except _Stop as stop:
                self.stopped = "estop" if stop.estop else "stop"
                if stop.estop:
                    self._estop_park()
                else:
                    self.park()
                return
            if end_at_park:
                self.park()
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)

    def _on_sigint(self, signum, frame) -> None:
        if self._interrupted:
            raise KeyboardInterrupt  # a second Ctrl-C: stop at once (the controller holds)
        self._interrupted = True

    def close(self) -> None:
        if self._control is not None:
            self._control.close()
        if self.sink is not None:
            self.sink.close()


def commissioning_moves(platform, amplitude: float = 0.2, hold: float = 0.5):
    """The ``rig test`` sequence: to neutral; per axis ``+A``, ``-A``, neutral; ``A`` =
    ``amplitude`` times the smaller side of the axis' single-axis excursion."""
    ex = platform.excursions()
    amp = amplitude * np.minimum(np.abs(ex.minimum), np.abs(ex.maximum))
    zero = np.zeros(6)
    moves = [lambda s: s.move_to(zero), lambda s: s.hold(hold)]
    for i in range(6):
        for sign in (1.0, -1.0, 0.0):
            pose = zero.copy()
            pose[i] = sign * amp[i]
            moves.append(lambda s, p=pose: s.move_to(p))
    return moves, amp


# -------------------------------------------------------------------------------------- CLI
def parse_pose(text: str, flag: str = "--pose") -> np.ndarray:
    """``"x,y,z,roll,pitch,yaw"`` in metres and degrees -> pose [m, rad]."""
    parts = [p for p in str(text).replace(" ", "").split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 6 or not all(math.isfinite(v) for v in vals):
        raise ConfigError(flag, text, "6 numbers x,y,z,roll,pitch,yaw [m, m, m, deg, deg, deg], "
                          "e.g. 0,0,-0.05,0,3,0")
    return np.array(vals[:3] + [math.radians(v) for v in vals[3:]])


def _check_pose(platform, limits: RigLimits, pose, flag: str) -> np.ndarray:
    legs = np.asarray(platform.leg_lengths(pose), dtype=float)
    bad = [i for i in range(6) if not limits.leg_lo <= legs[i] <= limits.leg_hi]
    if bad:
        i = bad[0]
        raise ConfigError(flag, [round(float(v), 6) for v in pose], f"a pose within the limiter's leg range "
                          f"[{limits.leg_lo:.4f}, {limits.leg_hi:.4f}] m (actuator {i + 1} would be {legs[i]:.4f} m)")
    return legs


def _input_formats() -> tuple[str, ...]:
    from .formats import FORMAT_NAMES

    return ("native", "outsim", "bng1") + FORMAT_NAMES


def add_setup_arguments(parser, with_input: bool = True) -> None:
    """Flags that set up a rig without a configuration file (``serve`` and ``rig``): platform,
    input, output and its format. Each overrides the configuration file's value."""
    from .actuators import OUTPUT_FORMATS

    parser.add_argument("--platform", default=None,
                        help="platform preset (davsi, home150, lab400) or a TOML/YAML platform file")
    if with_input:
        parser.add_argument("--input", default=None, metavar="FORMAT[:PORT]",
                            help="telemetry format and UDP port, e.g. forza:5300; formats: "
                                 + ", ".join(_input_formats()))
    parser.add_argument("--output", default=None, metavar="SPEC",
                        help="udp:HOST:PORT or serial:DEVICE[@BAUD], e.g. serial:/dev/ttyUSB0@115200")
    parser.add_argument("--format", default=None, choices=OUTPUT_FORMATS,
                        help="output format: mcpc (128-byte command packet), text (--template), binary (--layout)")
    parser.add_argument("--template", default=None,
                        help="text template over {a1}..{a6} (counts), {x} {y} {z} {roll} {pitch} {yaw}, "
                             "{l1}..{l6}, {status}, {seq}, {t}; e.g. '<{a1}><{a2}><{a3}><{a4}><{a5}><{a6}>\\n'")
    parser.add_argument("--layout", default=None, help="binary struct layout, e.g. '<6H'")
    parser.add_argument("--bits", type=int, default=None, help="actuator counts 0 .. 2^bits-1")


def apply_setup_arguments(args, data: dict) -> dict:
    """Merge the setup flags of :func:`add_setup_arguments` into a configuration dict."""
    if getattr(args, "platform", None):
        data["platform"] = args.platform
    spec = getattr(args, "input", None)
    if spec:
        name, _, port = spec.partition(":")
        if name not in _input_formats() or (port and not port.isdigit()):
            raise ConfigError("--input", spec, "FORMAT[:PORT] with FORMAT one of " + ", ".join(_input_formats()))
        inp = {**data.get("input", {}), "format": name}
        if port:
            inp["port"] = int(port)
        data["input"] = inp
    out = dict(data.get("output", {}))
    if args.output:
        from .actuators import parse_output_spec

        out.update(parse_output_spec(args.output))
    for key in ("format", "template", "layout", "bits"):
        v = getattr(args, key)
        if v is not None:
            # a template typed on a command line spells the newline as \n
            out[key] = v.encode().decode("unicode_escape") if key == "template" else v
    if args.bits is not None:
        out.pop("min_count", None)
        out.pop("max_count", None)
    data["output"] = out
    return data


def add_rig_arguments(parser) -> None:
    """Arguments of ``motioncue rig``."""
    parser.add_argument("action", choices=("test", "jog", "park", "show"),
                        help="test: each DOF in turn; jog: go to --pose; park: ramp to park; "
                             "show: print the counts for --pose")
    parser.add_argument("--config", default=None,
                        help="server configuration (TOML/YAML): its platform, [output], [limiter], [safety], [control]")
    add_setup_arguments(parser, with_input=False)
    parser.add_argument("--pose", default=None, help="x,y,z,roll,pitch,yaw [m, deg] (jog, show)")
    parser.add_argument("--from", dest="from_pose", default=None,
                        help="where the platform is now, x,y,z,roll,pitch,yaw [m, deg] (park; default neutral)")
    parser.add_argument("--amplitude", type=float, default=0.2,
                        help="test: fraction of each axis' single-axis excursion (default 0.2)")
    parser.add_argument("--speed", type=float, default=0.25,
                        help="fraction of the server's ramp speed and acceleration for every move (default 0.25)")
    parser.add_argument("--hold", type=float, default=2.0, help="jog: seconds at the pose (default 2)")
    parser.add_argument("--stay", action="store_true", help="jog: end at the pose instead of park")
    parser.add_argument("--dry-run", action="store_true",
                        help="send without real-time pacing or confirmation (a receiver, never a rig)")
    parser.add_argument("--yes", action="store_true", help="do not ask before moving the platform")


def _build_config(args):
    from .config import ServerConfig, load_config

    data = load_config(args.config).to_dict() if args.config else {}
    source = f"{args.config} and the command line" if args.config else "the command line"
    apply_setup_arguments(args, data)
    if args.action == "show" or args.dry_run:
        # nothing moves: no e-stop socket (and no clash with a running server's)
        data["control"] = {**data.get("control", {}), "enabled": False}
    return ServerConfig.from_dict(data, source=source)


def _fraction(flag: str, value: float) -> float:
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise ConfigError(flag, value, "a fraction in (0, 1]")
    return value


def _show(config, platform, pose) -> int:
    from .actuators import ActuatorMap, make_encoder

    limits = rig_limits(config, platform)
    legs = _check_pose(platform, limits, pose, "--pose")
    out = config.output
    print(f"platform {platform.name}: pose x,y,z = {pose[0]:+.4f}, {pose[1]:+.4f}, {pose[2]:+.4f} m, "
          f"roll,pitch,yaw = {math.degrees(pose[3]):+.3f}, {math.degrees(pose[4]):+.3f}, "
          f"{math.degrees(pose[5]):+.3f} deg; limiter range {limits.leg_lo:.4f} .. {limits.leg_hi:.4f} m")
    frame = RigFrame(0, int(Status.RUNNING), NO_INPUT, 0.0, legs, pose)
    if out.format == "mcpc":
        print("actuator  leg [m]")
        for i in range(6):
            print(f"{i + 1:>8}  {legs[i]:.6f}")
        print("format mcpc: the legs go out as float64 metres (no counts)")
        return 0
    amap = ActuatorMap.from_config(out, platform)
    counts = amap.counts(legs)
    print(f"stroke {amap.stroke_min:.4f} .. {amap.stroke_max:.4f} m -> counts {amap.min_count} .. {amap.max_count}")
    print("actuator  leg [m]    counts  channel")
    for i in range(6):
        ch = out.order.index(i + 1) + 1
        print(f"{i + 1:>8}  {legs[i]:.6f}  {counts[i]:>6}  a{ch}")
    data = make_encoder(out, platform).encode(frame)
    print("frame: " + (repr(data.decode("ascii")) if out.format == "text" else data.hex(" ")))
    return 0


def run_rig(args) -> int:
    """``motioncue rig ACTION``; returns the exit code (user errors raise ConfigError)."""
    from .actuators import make_sink
    from .pipeline import load_platform

    config = _build_config(args)
    platform = load_platform(config.platform)
    limits = rig_limits(config, platform)
    if args.action == "show":
        if args.pose is None:
            raise ConfigError("--pose", None, "a pose for show: x,y,z,roll,pitch,yaw [m, deg]")
        return _show(config, platform, parse_pose(args.pose))
    speed = _fraction("--speed", args.speed)
    start = None
    if args.action == "test":
        moves, amp = commissioning_moves(platform, _fraction("--amplitude", args.amplitude))
        end_park = True
        what = ("each DOF in turn: " + ", ".join(f"{a} +-{v:.3f} m" if i < 3 else f"{a} +-{math.degrees(v):.2f} deg"
                                                 for i, (a, v) in enumerate(zip(AXES, amp))))
    elif args.action == "jog":
        if args.pose is None:
            raise ConfigError("--pose", None, "a pose to jog to: x,y,z,roll,pitch,yaw [m, deg]")
        pose = parse_pose(args.pose)
        _check_pose(platform, limits, pose, "--pose")
        if not (math.isfinite(args.hold) and args.hold >= 0):
            raise ConfigError("--hold", args.hold, "a time >= 0 [s]")
        moves = [lambda s: s.move_to(pose), lambda s: s.hold(args.hold)]
        end_park = not args.stay
        what = f"to {args.pose} (m, deg), hold {args.hold:g} s" + ("" if args.stay else ", then park")
    else:
        start = np.zeros(6) if args.from_pose is None else parse_pose(args.from_pose, "--from")
        _check_pose(platform, limits, start, "--from")
        moves, end_park, what = [], True, "to park"
    if not (args.dry_run or args.yes):
        if not sys.stdin.isatty():
            raise ConfigError("--yes", False, "--yes (or --dry-run) when not asked on a terminal: the platform will move")
        answer = input(f"motioncue rig {args.action}: the platform will move {what}. Type 'yes' to go: ")
        if answer.strip().lower() != "yes":
            print("not moved")
            return 1
    sink = make_sink(config.output, platform)
    session = RigSession(config, platform, sink, realtime=not args.dry_run, start_pose=start, speed=speed,
                         keep_frames=False)
    try:
        session.run(moves, end_at_park=end_park)
    except KeyboardInterrupt:
        print(f"motioncue rig {args.action}: halted by a second Ctrl-C after {session._seq} frames; "
              "the controller holds the last set-point", file=sys.stderr)
        return 130
    finally:
        session.close()
    n = session._seq
    print(f"motioncue rig {args.action}: {what}; {n} frames ({n * config.dt:.2f} s at {config.rate_hz:g} Hz) "
          f"{sink.description}; limited {session.limited}, send errors {session.send_errors}"
          + (f"; stopped by {session.stopped}, parked" if session.stopped else ""))
    return 0 if session.send_errors == 0 else 1

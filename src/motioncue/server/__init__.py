"""The real-time motion cueing server: live telemetry in over UDP, safe platform commands out.

Modules (imported on first use; ``import motioncue.server`` is cheap):

* :mod:`.config` - :class:`ServerConfig` and :func:`load_config` (TOML/YAML);
* :mod:`.packets` - native, LFS OutSim and BeamNG "BNG1" telemetry adapters, the command
  and control packets;
* :mod:`.safety` - quintic ramps, ramp planning, e-stop braking, the final command limiter;
* :mod:`.pipeline` - :class:`CueingPipeline`: reference, MCA, limiter, feedback, phases;
* :mod:`.loop` - :class:`MotionServer`: sockets, threads, realtime and lockstep timing;
* :mod:`.status` - counters, statistics, the local HTTP endpoint;
* :mod:`.recording` - record a run, replay it deterministically.

The CLI (``motioncue serve`` / ``motioncue replay``) is wired through
:func:`add_serve_arguments` / :func:`run_serve` and :func:`add_replay_arguments` /
:func:`run_replay`. See ``docs/server.md``.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["ServerConfig", "load_config", "MotionServer", "CueingPipeline", "Recording", "replay",
           "add_serve_arguments", "run_serve", "add_replay_arguments", "run_replay"]

_LAZY = {"ServerConfig": "config", "load_config": "config", "MotionServer": "loop",
         "CueingPipeline": "pipeline", "Recording": "recording", "replay": "recording"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'motioncue.server' has no attribute {name!r}")


# ------------------------------------------------------------------------------ motioncue serve
def add_serve_arguments(parser) -> None:
    """Arguments of ``motioncue serve``."""
    parser.add_argument("--config", default=None,
                        help="server configuration file (TOML or YAML); optional: the flags below "
                             "cover the common case, and override the file")
    from .rig import add_setup_arguments  # --platform --input --output --format --template --layout --bits

    add_setup_arguments(parser)
    parser.add_argument("--axis-map", default=None, metavar="MAP",
                        help="signed axis map of the telemetry after its format's conversion, over the "
                             "channels x y z (specific force) and roll pitch yaw (rate), e.g. "
                             "'x=-y,y=x,yaw=-yaw'; unnamed channels unchanged (input.axis_map)")
    parser.add_argument("--axis-gain", default=None, metavar="GAINS",
                        help="gain per channel after the map, e.g. 'y=0.8,yaw=0.5' (input.axis_gain; "
                             "the specific force's deviation from rest, never gravity)")
    parser.add_argument("--axis-limit", default=None, metavar="LIMITS",
                        help="clip limit per channel after the gain, e.g. 'x=6,y=6' [m/s^2, rad/s] "
                             "(input.axis_limit)")
    parser.add_argument("--mca", default=None, help="override the configuration's MCA")
    parser.add_argument("--mode", choices=("realtime", "lockstep"), default=None,
                        help="override the timing mode")
    parser.add_argument("--wait", choices=("sleep", "spin"), default=None,
                        help="override how the realtime tick waits for its slot: sleep, or spin "
                             "(busy-wait; takes a core, keeps it from idling)")
    parser.add_argument("--record", default=None, metavar="FILE.npz",
                        help="record telemetry and commands to this file (for motioncue replay)")
    parser.add_argument("--duration", type=float, default=None,
                        help="shut down (ramp to park) after S seconds [s]")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"),
                        help="logging level (default INFO)")


def run_serve(args) -> int:
    """Run the server until a signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) or a shutdown command
    has parked the platform; a second signal halts at once."""
    import logging
    import signal
    import threading

    from .config import ServerConfig, load_config
    from .loop import MotionServer
    from .packets import Control

    logging.basicConfig(level=getattr(logging, args.log_level),
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    from .rig import apply_setup_arguments

    data = apply_setup_arguments(args, load_config(args.config).to_dict() if args.config else {})
    for flag in ("axis_map", "axis_gain", "axis_limit"):
        if getattr(args, flag, None) is not None:
            data["input"] = {**data.get("input", {}), flag: getattr(args, flag)}
    if args.mca:
        data["mca"] = args.mca
    if args.mode:
        data["mode"] = args.mode
    if args.wait:
        data["wait"] = args.wait
    if args.record:
        data["recording"] = {"path": args.record}
    source = f"{args.config} and the command line" if args.config else "the command line"
    config = ServerConfig.from_dict(data, source=source)
    log = logging.getLogger("motioncue.server")
    config = _check_startup(config, source, log)
    try:
        server = MotionServer(config)
    except OSError as exc:  # what the checks could not foresee (a race for a port, a serial device)
        from ..errors import ConfigError

        raise ConfigError("server", args.config, f"sockets and devices this machine can open ({exc})") from None
    log.info("telemetry (%s) on udp %s:%d, commands %s, control %s, status %s, mode %s, mca %s",
             config.input.format, *server.input_address, server._sink.description,
             server.control_address, server.http_address, config.mode, config.mca)
    interrupts = []

    def on_signal(signum, frame):
        interrupts.append(signum)
        if len(interrupts) == 1:
            log.info("signal %d: stopping (ramp to park); again to halt at once", signum)
            server.request(Control.SHUTDOWN)
        else:
            server.halt()

    # SIGHUP (a closed terminal, a dropped ssh session) and SIGQUIT (Ctrl-\\) park like
    # SIGINT and SIGTERM: their default action would end the process mid-motion
    names = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
    old = {s: signal.signal(s, on_signal) for s in (getattr(signal, n) for n in names if hasattr(signal, n))}
    timer = None
    if args.duration is not None:
        timer = threading.Timer(args.duration, server.request, args=(Control.SHUTDOWN,))
        timer.daemon = True
        timer.start()
    try:
        code = server.run()
    finally:
        if timer is not None:
            timer.cancel()
        for s, h in old.items():
            signal.signal(s, h)
        server.close()
    return code


def _check_startup(config, source: str, log):
    """Everything that can be checked before the server binds a socket or moves the
    platform; a mistake is a :class:`~motioncue.errors.ConfigError` (one line, exit 2)."""
    import dataclasses

    from .recording import check_writable
    from .startup import EstopLatch, check_ports, default_state_dir, resolve_output

    if config.safety.state_dir is None:
        config = dataclasses.replace(config, safety=dataclasses.replace(
            config.safety, state_dir=str(default_state_dir())))
    EstopLatch.check_writable(config.safety.state_dir, source)
    if config.recording.path:
        check_writable(config.recording.path)
    if config.output.transport == "udp":
        resolve_output(config.output, source)
    check_ports(config, source)
    for name, why in config.unsafe_settings():
        log.error("UNSAFE: %s is outside its safe range (%s); accepted because allow_unsafe = true",
                  name, why)
    return config


# ------------------------------------------------------------------------------ motioncue replay
def add_replay_arguments(parser) -> None:
    """Arguments of ``motioncue replay``."""
    parser.add_argument("recording", help="a recording written by motioncue serve (.npz)")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 unless the replayed commands equal the recorded ones (within --atol)")
    parser.add_argument("--atol", type=float, default=1e-12,
                        help="tolerance of --check on legs [m] and pose (default 1e-12)")
    parser.add_argument("--mca", default=None,
                        help="replay the telemetry through another MCA (no --check)")
    parser.add_argument("--every", type=int, default=0, metavar="N",
                        help="print every N-th command (default: summary only)")


def run_replay(args) -> int:
    """Replay a recording; print the commands and their differences from the recorded ones."""
    from ..errors import ConfigError
    from .pipeline import build_mca
    from .recording import Recording, compare, replay

    rec = Recording.load(args.recording)
    mca = None
    if args.mca:
        if args.check:
            raise ConfigError("--check", True, "no --check with --mca (a different MCA gives different commands)")
        import dataclasses

        cfg = dataclasses.replace(rec.config, mca=args.mca)
        mca = build_mca(cfg, rec.platform())
    if args.every < 0:
        raise ConfigError("--every", args.every, "an integer >= 0")
    every = args.every

    def show(out):
        if every and out.seq % every == 0:
            legs = " ".join(f"{x:.6f}" for x in out.legs)
            print(f"{out.seq:7d} {out.t:10.4f} {out.phase.value:<13} {int(out.status):#06x} {legs}")

    if every:
        print(f"{'seq':>7} {'t [s]':>10} {'phase':<13} {'status':>6} legs [m]")
    result = replay(rec, mca=mca, progress=show)
    diff = compare(rec.recorded, result)
    c = result.counters
    dropped = {k: v for k, v in c["dropped"].items() if v}
    print(f"replayed {len(result)} ticks from {len(rec.packets)} packets "
          f"({c['accepted']} accepted, dropped {dropped or 0}); limited {c['limited']}, "
          f"solver failures {c['solver_failures']}")
    print(f"vs recorded: {diff['n']} ticks compared, max |legs| diff {diff['max_leg_diff_m']:.3g} m, "
          f"max |pose| diff {diff['max_pose_diff']:.3g}, status mismatches {diff['status_mismatches']}, "
          f"input seq mismatches {diff['input_seq_mismatches']}")
    if args.check:
        ok = (diff["same_length"] and diff["max_leg_diff_m"] <= args.atol and diff["max_pose_diff"] <= args.atol
              and diff["status_mismatches"] == 0 and diff["input_seq_mismatches"] == 0)
        print("check: " + ("OK" if ok else "MISMATCH"))
        return 0 if ok else 1
    return 0

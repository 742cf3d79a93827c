"""Configuration of ``motioncue serve``: typed, frozen, validated, loaded from TOML or YAML.

A server configuration file has top-level keys for the loop and one table per component::

    mca = "classical"          # a real-time MCA of motioncue.cueing.names()
    platform = "davsi"         # a preset name or a TOML/YAML platform file
    mode = "realtime"          # or "lockstep" (one tick per valid telemetry packet)
    rate_hz = 100.0            # MCA and output rate [Hz]
    feedback = "emulator"      # or "command"

    [input]
    format = "native"          # or "outsim" (Live for Speed) or "bng1" (BeamNG motionSim)
    port = 4444

    [output]
    host = "127.0.0.1"
    port = 4445

    [safety]
    watchdog_timeout = 0.1     # [s]

Every field, its unit and its default is in ``docs/server.md`` ("Configuration reference").
A wrong value or an unknown key raises :class:`~motioncue.errors.ConfigError` naming the
dotted field (``safety.watchdog_timeout``), the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .._validate import choice, finite_float, fraction, positive_float
from ..cueing.registry import allowed_options, check_nested_option, names
from ..errors import ConfigError
from ..limiter import LimiterConfig
from ..reference import ReferenceConfig

__all__ = [
    "InputConfig",
    "OutputConfig",
    "ControlConfig",
    "SafetyConfig",
    "LimiterConfig",
    "StatusConfig",
    "RecordingConfig",
    "ServerConfig",
    "load_config",
    "MCA_NAMES",
    "SAFE_LIMITS",
]

def __getattr__(name: str) -> Any:
    # MCA_NAMES: the MCAs the server can run, read from the registry at each use, so an MCA
    # added with motioncue.cueing.register() is accepted (offline ones, the oracle, are not)
    if name == "MCA_NAMES":
        return mca_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def mca_names() -> tuple[str, ...]:
    """The MCAs the server can run: :func:`motioncue.cueing.registry.names` (real-time ones)."""
    return names(realtime=True)

InputFormat = Literal["native", "outsim", "bng1", "forza", "codemasters", "f1", "f1_2020"]
Mode = Literal["realtime", "lockstep"]
Feedback = Literal["emulator", "command"]
Wait = Literal["sleep", "spin"]

#: Bounds past which a setting effectively disables a safety function; such a configuration is
#: refused unless ``allow_unsafe = true`` (see :meth:`ServerConfig.unsafe_settings`):
#: ``watchdog_timeout`` [s] (the last cue is held this long after the game stops), the
#: ``washout_time`` [s] and ``min_ramp_time`` [s] (how long a washout or a stop may take), and
#: the smallest ``estop_deceleration_fraction`` [-] (the e-stop's braking).
SAFE_LIMITS = {"watchdog_timeout": 2.0, "washout_time": 10.0, "min_ramp_time": 30.0,
               "estop_deceleration_fraction": 0.25}


def _set(obj, name: str, value: Any) -> None:
    # the frozen dataclasses store the converted value, never the raw one (a "3.0" string
    # would pass a check on a converted copy and crash a safety path later)
    object.__setattr__(obj, name, value)


def _port(name: str, value: Any, source: str | None, allow_zero: bool = True) -> int:
    lo = 0 if allow_zero else 1
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= 65535:
        raise ConfigError(name, value, f"an integer UDP/TCP port {lo}..65535"
                          + (" (0: the OS picks a free one)" if allow_zero else ""), source)
    return value


def _host(name: str, value: Any, source: str | None) -> str:
    expected = "a host name or IPv4 address, e.g. '127.0.0.1'"
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(name, value, expected, source)
    if ":" in value:
        raise ConfigError(name, value, expected + " (IPv6 is not supported: the sockets are IPv4)", source)
    return value.strip()


def _bool(name: str, value: Any, source: str | None) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(name, value, "true or false", source)
    return value


def _vec3(name: str, value: Any, unit: str, source: str | None) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ConfigError(name, value, f"3 numbers [{unit}]", source)
    return tuple(finite_float(f"{name}[{i}]", v, unit=unit, source=source)
                 for i, v in enumerate(value))


def _optional_str(name: str, value: Any, expected: str, source: str | None) -> str | None:
    if value is not None and (not isinstance(value, str) or not value.strip()):
        raise ConfigError(name, value, expected, source)
    return value


@dataclass(frozen=True)
class InputConfig:
    """Where telemetry comes from and how it is converted.

    Attributes
    ----------
    format : {"native", "outsim", "bng1", "forza", "codemasters", "f1", "f1_2020"}
        Packet format: motioncue's native float64 format, Live for Speed OutSim (v1, 64/68
        bytes), BeamNG motionSim ("BNG1", 88 bytes), or a game format of
        :mod:`motioncue.server.formats` (Forza Data Out, Codemasters extradata=3, F1 23/24 and
        F1 2020-22 motion).
    host : str
        Address the telemetry socket binds to.
    port : int
        UDP port of the telemetry socket; 0 lets the OS pick one (tests).
    lever_arm : tuple of 3 float
        Eye point relative to the point the telemetry describes, motioncue vehicle frame
        (x forward, y right, z down) [m]; ``(0, 0, 0)`` when the telemetry is already at the
        eye point.
    max_specific_force : float
        Plausibility bound on each component of the converted specific force [m/s^2];
        larger values are dropped as ``out_of_range``.
    max_angular_rate : float
        Plausibility bound on each component of the angular velocity [rad/s].
    stream_restart_gap : float
        The largest forward step of the sender clock that continues the stream; a larger
        step or a step back is re-synchronised after 3 consistent packets (counted as
        ``stream_restarts``) [s].
    outsim_angular_velocity_frame : {"world", "vehicle"}
        Axes of OutSim's ``AngVel`` vector.
    bng1_acceleration_frame : {"vehicle", "world"}
        Axes of BNG1's acceleration vector.
    allow_from : tuple of str
        Addresses or CIDR networks telemetry is accepted from (default loopback only); the
        first sender is locked for the session (``motioncue.server.sources``).
    axis_map : tuple of 6 str
        Signed source of each channel x, y, z (specific force), roll, pitch, yaw (rate), after
        the format's conversion, e.g. ``"x=-y, y=x"`` (the rest unchanged); given as that
        string, a table or a list of six; stored as ``("-y", "+x", "+z", ...)``.
    axis_gain : tuple of 6 float
        Gain per channel after the map and the lever arm, on the specific force's deviation
        from rest (gravity is never scaled) [-], 0..10; ``"yaw=0.5"``, a table or six numbers.
    axis_limit : tuple of 6 (float or None)
        Clip limit per channel after the gain (force deviation from rest [m/s^2], rate
        [rad/s]); None: no clip.
    """

    format: InputFormat = "native"
    host: str = "127.0.0.1"
    port: int = 4444
    lever_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_specific_force: float = 150.0
    max_angular_rate: float = 20.0
    stream_restart_gap: float = 1.0
    outsim_angular_velocity_frame: Literal["world", "vehicle"] = "world"
    bng1_acceleration_frame: Literal["vehicle", "world"] = "vehicle"
    allow_from: tuple[str, ...] = ("127.0.0.0/8",)
    axis_map: tuple[str, ...] = ("+x", "+y", "+z", "+roll", "+pitch", "+yaw")
    axis_gain: tuple[float, ...] = (1.0,) * 6
    axis_limit: tuple[float | None, ...] = (None,) * 6

    def __post_init__(self):
        if isinstance(self.lever_arm, list):
            object.__setattr__(self, "lever_arm", tuple(self.lever_arm))
        if isinstance(self.allow_from, list):
            object.__setattr__(self, "allow_from", tuple(self.allow_from))
        self.validate()

    def validate(self, source: str | None = None) -> None:
        from .formats import FORMAT_NAMES  # forza, codemasters, f1, f1_2020 (described as data)

        choice("input.format", self.format, ("native", "outsim", "bng1") + FORMAT_NAMES, source)
        _set(self, "host", _host("input.host", self.host, source))
        _set(self, "port", _port("input.port", self.port, source))
        _set(self, "lever_arm", _vec3("input.lever_arm", self.lever_arm, "m", source))
        _set(self, "max_specific_force", positive_float("input.max_specific_force", self.max_specific_force,
                                                        unit="m/s^2", source=source))
        _set(self, "max_angular_rate", positive_float("input.max_angular_rate", self.max_angular_rate,
                                                      unit="rad/s", source=source))
        _set(self, "stream_restart_gap", positive_float("input.stream_restart_gap", self.stream_restart_gap,
                                                        unit="s", source=source))
        choice("input.outsim_angular_velocity_frame", self.outsim_angular_velocity_frame,
               ("world", "vehicle"), source)
        choice("input.bng1_acceleration_frame", self.bng1_acceleration_frame, ("vehicle", "world"), source)
        from .sources import parse_allow_from

        parse_allow_from("input.allow_from", self.allow_from, source)
        from .axes import parse_axis_gain, parse_axis_limit, parse_axis_map

        _set(self, "axis_map", parse_axis_map("input.axis_map", self.axis_map, source))
        _set(self, "axis_gain", parse_axis_gain("input.axis_gain", self.axis_gain, source))
        _set(self, "axis_limit", parse_axis_limit("input.axis_limit", self.axis_limit, source))

    def axes(self):
        """The :class:`~motioncue.server.packets.AxisMap` of ``axis_map``, ``axis_gain``, ``axis_limit``."""
        from .axes import AxisMap

        return AxisMap(source=self.axis_map, gain=self.axis_gain, limit=self.axis_limit)


@dataclass(frozen=True)
class OutputConfig:
    """Where platform commands go, and in which format (:mod:`motioncue.server.actuators`).

    Attributes
    ----------
    host : str
        Destination address of the command packets (the motion controller; ``udp``).
    port : int
        Destination UDP port (``udp``).
    transport : {"udp", "serial"}
        One datagram per tick, or a serial line (pyserial).
    format : {"mcpc", "text", "binary"}
        ``mcpc``: the 128-byte command packet; ``text``: ``template``; ``binary``: ``layout``.
    device : str or None
        Serial device (``serial``), e.g. ``"/dev/ttyUSB0"``.
    baudrate : int
        Serial speed [baud].
    template : str or None
        ``text``: a ``str.format`` template over the placeholders (``{a1}`` .. ``{a6}`` counts,
        ``{x}`` ... ``{yaw}``, ``{l1}`` ..., ``{status}``, ``{seq}``, ``{t}``).
    layout : str or None
        ``binary``: a struct layout with byte order, e.g. ``"<6H"``.
    fields : tuple of str or None
        ``binary``: the placeholder of each layout item; None: ``a1`` .. ``a6``.
    header, footer : tuple of int
        ``binary``: bytes before and after the packed items [0..255].
    bits : int or None
        Counts run ``0 .. 2^bits - 1``; None: ``min_count`` .. ``max_count`` (default 0 .. 65535).
    min_count, max_count : int or None
        Count range [-] (with ``bits`` unset).
    stroke_min, stroke_max : float or None
        Leg lengths at ``min_count`` and ``max_count`` [m]; None: the platform's leg range.
    invert : tuple of 6 bool
        Per actuator 1-6: counts fall as the leg extends.
    offset : tuple of 6 int
        Per actuator 1-6: counts added before the clamp [-].
    order : tuple of 6 int
        Channel N (``{aN}``) carries actuator ``order[N-1]``.
    length_unit : {"m", "mm"}
        Unit of the pose and leg placeholders.
    angle_unit : {"rad", "deg"}
        Unit of the angle placeholders.
    """

    host: str = "127.0.0.1"
    port: int = 4445
    transport: Literal["udp", "serial"] = "udp"
    format: Literal["mcpc", "text", "binary"] = "mcpc"
    device: str | None = None
    baudrate: int = 115200
    template: str | None = None
    layout: str | None = None
    fields: tuple | None = None
    header: tuple = ()
    footer: tuple = ()
    bits: int | None = None
    min_count: int | None = None
    max_count: int | None = None
    stroke_min: float | None = None
    stroke_max: float | None = None
    invert: tuple = (False,) * 6
    offset: tuple = (0,) * 6
    order: tuple = (1, 2, 3, 4, 5, 6)
    length_unit: Literal["m", "mm"] = "m"
    angle_unit: Literal["rad", "deg"] = "rad"

    def __post_init__(self):
        for name in ("fields", "header", "footer", "invert", "offset", "order"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        self.validate()

    def validate(self, source: str | None = None) -> None:
        from .actuators import validate_output

        _set(self, "host", _host("output.host", self.host, source))
        _set(self, "port", _port("output.port", self.port, source, allow_zero=False))
        validate_output(self, source)


@dataclass(frozen=True)
class ControlConfig:
    """The UDP control socket (start, stop, e-stop, reset, shutdown packets).

    Attributes
    ----------
    enabled : bool
        Open the control socket.
    host : str
        Address it binds to (keep it local unless the e-stop button is on another machine).
    port : int
        UDP port; 0 lets the OS pick one.
    token_file : str or None
        File the session's control token is written to (mode 0600); None:
        ``$XDG_STATE_HOME/motioncue/control-token`` (``~/.local/state/...``).
    estop_requires_token : bool
        Refuse unsigned UDP e-stop packets too (default: an unsigned e-stop is obeyed).
    """

    enabled: bool = True
    host: str = "127.0.0.1"
    port: int = 4446
    token_file: str | None = None
    estop_requires_token: bool = False

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        _bool("control.enabled", self.enabled, source)
        _set(self, "host", _host("control.host", self.host, source))
        _set(self, "port", _port("control.port", self.port, source))
        if self.token_file is not None and (not isinstance(self.token_file, str) or not self.token_file.strip()):
            raise ConfigError("control.token_file", self.token_file, "a file path", source)
        _bool("control.estop_requires_token", self.estop_requires_token, source)


@dataclass(frozen=True)
class SafetyConfig:
    """Start/stop ramps, watchdog washout, resume cross-fade and e-stop.

    Attributes
    ----------
    watchdog_timeout : float
        Telemetry older than this is stale and the platform washes out to neutral [s].
    washout_time : float
        Duration of the washout to neutral (longer only if the leg limits need it) [s].
    crossfade_time : float
        Cross-fade from the washout motion to the restarted MCA when telemetry resumes [s].
    park_leg_length : float or None
        Leg length of the park position (all legs equal) [m]; None: the shortest leg the
        limiter allows, ``leg_min + limiter.leg_margin``.
    ramp_velocity_fraction : float
        Planned start/stop ramps use at most this fraction of the leg speed limit [-].
    ramp_acceleration_fraction : float
        ... and of the leg acceleration limit [-].
    min_ramp_time : float
        Shortest start/stop/park ramp [s].
    estop_deceleration_fraction : float
        E-stop braking deceleration as a fraction of the leg acceleration limit [-].
    estop_park_velocity_fraction : float
        Leg-speed fraction of the slow park ramp after an e-stop [-].
    auto_start : bool
        Ramp from park to neutral as soon as the server starts (else wait for ``start``);
        never while the persisted e-stop latch is set.
    fade_in : bool
        Cross-fade over ``crossfade_time`` from the neutral hold into the MCA when telemetry
        starts (or comes back) while WAITING, as after a washout; false: the MCA's commands
        from the first sample, exactly as :func:`motioncue.simulation.simulate` computes
        them (a jolt when the game resumes mid-corner).
    state_dir : str or None
        Directory of the persisted e-stop latch file (``estop-<host>-<port>.json``, one per
        output address); ``motioncue serve`` uses ``$XDG_STATE_HOME/motioncue``
        (``~/.local/state/motioncue``) when it is not set; a pipeline built in Python with
        None keeps the latch in memory only.
    """

    watchdog_timeout: float = 0.1
    washout_time: float = 3.0
    crossfade_time: float = 1.0
    park_leg_length: float | None = None
    ramp_velocity_fraction: float = 0.5
    ramp_acceleration_fraction: float = 0.5
    min_ramp_time: float = 2.0
    estop_deceleration_fraction: float = 1.0
    estop_park_velocity_fraction: float = 0.25
    auto_start: bool = True
    fade_in: bool = True
    state_dir: str | None = None

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        for name in ("watchdog_timeout", "washout_time", "crossfade_time", "min_ramp_time"):
            _set(self, name, positive_float(f"safety.{name}", getattr(self, name), unit="s", source=source))
        if self.park_leg_length is not None:
            _set(self, "park_leg_length", positive_float("safety.park_leg_length", self.park_leg_length,
                                                         unit="m", source=source))
        for name in ("ramp_velocity_fraction", "ramp_acceleration_fraction", "estop_deceleration_fraction",
                     "estop_park_velocity_fraction"):
            _set(self, name, fraction(f"safety.{name}", getattr(self, name), source=source))
        _bool("safety.auto_start", self.auto_start, source)
        _bool("safety.fade_in", self.fade_in, source)
        _optional_str("safety.state_dir", self.state_dir, "a directory name", source)


@dataclass(frozen=True)
class StatusConfig:
    """Counters on a local HTTP endpoint and in the log.

    Attributes
    ----------
    http : bool
        Serve ``GET /status`` (JSON) and ``POST /estop|/stop|/start|/reset|/shutdown`` on
        127.0.0.1 (never on another interface).
    http_port : int
        TCP port of the endpoint; 0 lets the OS pick one.
    log_interval : float
        Seconds between status log lines (0: none) [s].
    window : int
        Number of recent ticks the latency and jitter statistics cover [-].
    """

    http: bool = True
    http_port: int = 8765
    log_interval: float = 5.0
    window: int = 2000

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        _bool("status.http", self.http, source)
        _set(self, "http_port", _port("status.http_port", self.http_port, source))
        _set(self, "log_interval", positive_float("status.log_interval", self.log_interval, unit="s",
                                                  allow_zero=True, source=source))
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 10:
            raise ConfigError("status.window", self.window, "an integer >= 10", source)


@dataclass(frozen=True)
class RecordingConfig:
    """Record received telemetry and sent commands for ``motioncue replay``.

    Attributes
    ----------
    path : str or None
        NPZ file written when the server stops; None records nothing.
    """

    path: str | None = None

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        if self.path is not None and (not isinstance(self.path, str) or not self.path.endswith(".npz")):
            raise ConfigError("recording.path", self.path, "a file name ending in .npz", source)


@dataclass(frozen=True)
class ServerConfig:
    """Everything ``motioncue serve`` needs.

    Attributes
    ----------
    mca : str
        Motion cueing algorithm (:func:`mca_names`: the registry's real-time MCAs).
    platform : str
        Platform preset name or platform file (TOML/YAML).
    mode : {"realtime", "lockstep"}
        ``realtime``: ticks at ``rate_hz`` on a monotonic clock, each using the latest valid
        sample; ``lockstep``: every valid telemetry packet triggers exactly one tick (tests,
        replays); between packets the server free-runs at ``rate_hz`` only when it is not
        cueing (ramps, waiting) or when telemetry is stale.
    rate_hz : float
        MCA sample rate and output rate [Hz]; the MCA's ``dt`` is ``1 / rate_hz``.
    feedback : {"emulator", "command"}
        Platform state given to the MCA: an in-process :class:`~motioncue.emulator.PlatformEmulator`
        fed the limited command, or the limited command itself.
    mca_options : dict
        Keyword options for :func:`motioncue.cueing.make` (e.g. ``{"horizon": 50}``).
    mca_scenario : str or None
        Built-in scenario a filter MCA is tuned to (``make(..., scenario=...)``); None: the
        MCA's default tuning.
    realtime_priority : int or None
        Run the tick and receiver threads with ``SCHED_FIFO`` at this priority (1..99;
        Linux, needs the privilege); None: normal scheduling.
    wait : {"sleep", "spin"}
        How the realtime tick thread waits for its next slot: ``"sleep"`` (then spin the last
        0.5 ms) frees the core; ``"spin"`` busy-waits so the core never idles between ticks.
        An idle (virtual) CPU comes back slow, so a step after a sleep takes longer than one
        after spinning (measured by ``motioncue bench serve``; figures in ``docs/server.md``,
        "Latency"). ``"spin"`` takes a whole core (give it an isolated one) and lowers the interpreter's thread
        switch interval to 0.1 ms so the receiver thread still gets to run.
    reference : ReferenceConfig
        Scaling and vestibular model of the online reference (prediction "constant" or "trend").
    allow_unsafe : bool
        Accept settings that switch a safety function off (:data:`SAFE_LIMITS`, or control
        and HTTP both off: then only a signal can stop the platform); they are logged as
        errors at start and listed in the status (``unsafe_settings``).
    input, output, control, safety, limiter, status, recording
        The component tables.
    """

    mca: str = "classical"
    platform: str = "davsi"
    mode: Mode = "realtime"
    rate_hz: float = 100.0
    feedback: Feedback = "emulator"
    mca_options: dict = field(default_factory=dict)
    mca_scenario: str | None = None
    realtime_priority: int | None = None
    wait: Wait = "sleep"
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    allow_unsafe: bool = False
    input: InputConfig = field(default_factory=InputConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    limiter: LimiterConfig = field(default_factory=LimiterConfig)
    status: StatusConfig = field(default_factory=StatusConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        """Raise :class:`ConfigError` naming the first bad field."""
        choice("mca", self.mca, mca_names(), source)
        if not isinstance(self.platform, str) or not self.platform:
            raise ConfigError("platform", self.platform, "a preset name or a platform file", source)
        choice("mode", self.mode, ("realtime", "lockstep"), source)
        rate = positive_float("rate_hz", self.rate_hz, unit="Hz", source=source)
        if not 1.0 <= rate <= 2000.0:
            raise ConfigError("rate_hz", self.rate_hz, "a rate between 1 and 2000 Hz", source)
        _set(self, "rate_hz", rate)
        _bool("allow_unsafe", self.allow_unsafe, source)
        choice("feedback", self.feedback, ("emulator", "command"), source)
        choice("wait", self.wait, ("sleep", "spin"), source)
        if not isinstance(self.mca_options, dict):
            raise ConfigError("mca_options", self.mca_options, "a table of keyword options", source)
        allowed = mca_option_names(self.mca) if self.mca_options else frozenset()
        if allowed is not None:   # a user's builder that takes any keyword gets its tables
            _set(self, "mca_options", _dotted(self.mca_options))
        for key, value in self.mca_options.items():
            if allowed is not None and key.partition(".")[0] not in allowed:
                raise ConfigError(f"mca_options.{key}", value,
                                  f"an option of the {self.mca!r} MCA: "
                                  + (", ".join(sorted(allowed)) if allowed else "none"), source)
            if "." in key:
                try:
                    check_nested_option(self.mca, key, value, owner="mca_options")
                except ConfigError as exc:
                    raise ConfigError(exc.field, exc.value, exc.expected, source) from None
        if self.mca_scenario is not None and not isinstance(self.mca_scenario, str):
            raise ConfigError("mca_scenario", self.mca_scenario, "a built-in scenario name", source)
        if self.realtime_priority is not None and (
                isinstance(self.realtime_priority, bool) or not isinstance(self.realtime_priority, int)
                or not 1 <= self.realtime_priority <= 99):
            raise ConfigError("realtime_priority", self.realtime_priority, "an integer 1..99 (SCHED_FIFO)", source)
        if self.reference.prediction == "known":
            raise ConfigError("reference.prediction", self.reference.prediction,
                              "'constant' or 'trend' (a live server cannot read the future)", source)
        for part in (self.input, self.output, self.control, self.safety, self.limiter,
                     self.status, self.recording):
            part.validate(source)
        if self.safety.watchdog_timeout < 1.0 / self.rate_hz:
            raise ConfigError("safety.watchdog_timeout", self.safety.watchdog_timeout,
                              f"at least one sample period (1/rate_hz = {1.0 / self.rate_hz:g} s)", source)
        unsafe = self.unsafe_settings()
        if unsafe and not self.allow_unsafe:
            name, why = unsafe[0]
            value = getattr(self.control, "enabled") if name == "control.enabled" else \
                getattr(self.safety, name.split(".", 1)[1])
            raise ConfigError(name, value, f"{why}, or allow_unsafe = true", source)

    def unsafe_settings(self) -> list[tuple[str, str]]:
        """The settings that switch a safety function off, as ``(field, what is safe)``."""
        s, lim, out = self.safety, SAFE_LIMITS, []
        for name in ("watchdog_timeout", "washout_time", "min_ramp_time"):
            if getattr(s, name) > lim[name]:
                out.append((f"safety.{name}", f"at most {lim[name]:g} s"))
        if s.estop_deceleration_fraction < lim["estop_deceleration_fraction"]:
            out.append(("safety.estop_deceleration_fraction", f"at least {lim['estop_deceleration_fraction']:g}"))
        if not self.control.enabled and not self.status.http:
            out.append(("control.enabled", "control or status.http on (else only a signal stops the platform)"))
        return out

    @property
    def dt(self) -> float:
        """Sample time [s]."""
        return 1.0 / float(self.rate_hz)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON/TOML-ready) that :meth:`from_dict` reads back."""
        out = dataclasses.asdict(self)
        return json.loads(json.dumps(out))  # tuples -> lists, a deep copy

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> ServerConfig:
        """Build from a dict as read from a file; unknown keys are errors."""
        if not isinstance(data, dict):
            raise ConfigError("config", type(data).__name__, "a table of settings", source)
        tables = {"reference": ReferenceConfig, "input": InputConfig, "output": OutputConfig,
                  "control": ControlConfig, "safety": SafetyConfig, "limiter": LimiterConfig,
                  "status": StatusConfig, "recording": RecordingConfig}
        top = {f.name for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in top:
                raise ConfigError(str(key), value, "a known key: " + ", ".join(sorted(top)), source)
            if key in tables:
                kwargs[key] = _build_table(key, tables[key], value, source)
            else:
                kwargs[key] = value
        try:
            return cls(**kwargs)
        except ConfigError as exc:
            # the same message, now naming the file
            raise ConfigError(exc.field, exc.value, exc.expected, source) from None


def _build_table(name: str, klass, value: Any, source: str | None):
    if not isinstance(value, dict):
        raise ConfigError(name, value, "a table of settings", source)
    known = {f.name for f in dataclasses.fields(klass)}
    for key in value:
        if key not in known:
            raise ConfigError(f"{name}.{key}", value[key], "a known key: " + ", ".join(sorted(known)), source)
    try:
        return klass(**value)
    except ConfigError as exc:
        raise ConfigError(exc.field, exc.value, exc.expected, source) from None


#: Set by the server, never an option.
_NOT_OPTIONS = {"platform", "dt", "scenario", "reference", "overrides", "horizon_steps"}


def _dotted(options: dict, prefix: str = "") -> dict:
    """``options`` with each table (a nested config's fields, ``[mca_options.constraints]``)
    replaced by its dotted keys (``"constraints.perceived_yaw"``), as ``cueing.make`` takes
    them."""
    out: dict = {}
    for key, value in options.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_dotted(value, f"{name}."))
        else:
            out[name] = value
    return out


def mca_option_names(mca: str) -> frozenset | None:
    """The keys ``mca_options`` may hold for the MCA called ``mca``: what ``cueing.make``
    accepts (:func:`motioncue.cueing.registry.allowed_options`); None for a registered
    builder that takes any keyword and checks it itself."""
    allowed = allowed_options(mca)
    return None if allowed is None else frozenset(allowed) - _NOT_OPTIONS


def load_config(path) -> ServerConfig:
    """Read a server configuration from a TOML (``.toml``) or YAML (``.yaml``/``.yml``) file.

    Raises
    ------
    ConfigError
        The file is missing, unreadable or holds a bad field (named, with the file name).
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ConfigError("config", source, "an existing TOML or YAML file")
    suffix = path.suffix.lower()
    text = path.read_text(encoding="utf-8")
    if suffix == ".toml":
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("config", source, f"valid TOML ({exc})") from None
    elif suffix in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text) or {}
        except yaml.YAMLError as exc:
            raise ConfigError("config", source, f"valid YAML ({exc})") from None
    else:
        raise ConfigError("config", source, "a file name ending in .toml, .yaml or .yml")
    return ServerConfig.from_dict(data, source=source)


"""UDP packet formats of the server: telemetry in (three formats), commands out, control.

Byte layouts, axis conventions and every conversion step are documented in
``docs/server.md``; the short version:

* **native** (``b"MCTI"``, 96 bytes, little endian): version, flags, sequence, time and the
  eye-point specific force and angular velocity in motioncue's vehicle frame as float64,
  optional attitude, CRC32;
* **OutSim** (Live for Speed, v1, 64 or 68 bytes): world-frame acceleration and angular
  velocity, heading/pitch/roll, in LFS axes (X right, Y forward, Z up);
* **BNG1** (BeamNG.drive motionSim, 88 bytes, ``'<4s21f'``): acceleration without gravity,
  up vector, roll/pitch/yaw with their rates and accelerations;
* **command** (``b"MCPC"``, 128 bytes): what the server sends to the motion controller;
* **control** (``b"MCCT"``): start, stop, e-stop, reset, shutdown; 56 bytes signed with
  HMAC-SHA256 of the session token, or 16 bytes unsigned (e-stop only).

Each telemetry adapter turns one datagram into a :class:`Sample` (eye-point specific force and
angular velocity, vehicle frame x forward / y right / z down) or raises :class:`PacketDropped`
with the reason it was dropped. :class:`TelemetryAdapter` holds what every format shares
(ordering and re-sync, lever arm, plausibility, the axis map); the formats themselves,
native, OutSim and BNG1 included, are data descriptions in :mod:`motioncue.server.formats`
(``NativeAdapter``, ``OutSimAdapter``, ``BNG1Adapter``). The ``encode_*`` functions build
packets (tests, senders, benchmarks); the ``*_from_motion`` helpers go the other way, from vehicle motion to packet
fields, so a scenario can be played in any format.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
import threading
import time
import zlib
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import Iterable

import numpy as np

from ..frames import GRAVITY, cross, rotation_matrix
from .axes import AXIS_NAMES, AxisMap

__all__ = [
    "DROP_REASONS",
    "RESYNC_PACKETS",
    "MAX_SEQUENCE_STEP",
    "PacketDropped",
    "Sample",
    "NATIVE_MAGIC",
    "NATIVE_SIZE",
    "NativeFlags",
    "encode_native",
    "OUTSIM_SIZE",
    "OUTSIM_SIZE_ID",
    "encode_outsim",
    "outsim_from_motion",
    "BNG1_SIZE",
    "encode_bng1",
    "bng1_from_motion",
    "LFS_TO_MC",
    "COMMAND_MAGIC",
    "COMMAND_SIZE",
    "CommandPacket",
    "encode_command",
    "decode_command",
    "Status",
    "CONTROL_MAGIC",
    "CONTROL_SIZE",
    "CONTROL_SIGNED_SIZE",
    "CONTROL_DROP_REASONS",
    "Control",
    "ControlPacket",
    "encode_control",
    "parse_control",
    "decode_control",
    "AXIS_NAMES",
    "AxisMap",
    "TelemetryAdapter",
]

#: A telemetry stream that jumps (key or sender clock) is re-synchronised at this many
#: consecutive consistent packets of the new numbering (see ``TelemetryAdapter._check_order``).
RESYNC_PACKETS = 3
#: The largest native sequence step that continues a stream (a larger one is a jump) [packets].
MAX_SEQUENCE_STEP = 1000

#: Every reason a telemetry packet can be dropped for (the status counters' keys).
DROP_REASONS = ("wrong_size", "bad_magic", "bad_version", "bad_checksum", "non_finite",
                "out_of_range", "duplicate", "out_of_order")


class PacketDropped(Exception):
    """A datagram was rejected; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


@dataclass(frozen=True)
class Sample:
    """One accepted telemetry sample, converted to motioncue's frame at the eye point.

    Attributes
    ----------
    seq : int
        Sequence number (native), OutSim time [ms], or a receive counter (BNG1 has neither).
    t : float
        Sender time [s] (NaN for BNG1).
    arrival : float
        Monotonic arrival time at the server [s].
    f : ndarray, shape (3,)
        Specific force at the eye point, vehicle frame (x fwd, y right, z down) [m/s^2].
    omega : ndarray, shape (3,)
        Angular velocity, vehicle frame [rad/s].
    """

    seq: int
    t: float
    arrival: float
    f: np.ndarray
    omega: np.ndarray


def _crc(data: bytes) -> int:
    return zlib.crc32(data) & 0xFFFFFFFF


# ------------------------------------------------------------------------------------------
# axes: LFS / BeamNG (x right, y forward, z up) <-> motioncue (x forward, y right, z down)
# ------------------------------------------------------------------------------------------

#: Maps a vector in LFS/BeamNG axes (X right, Y forward, Z up) to motioncue axes (x forward,
#: y right, z down). A proper rotation (det +1), its own inverse.
LFS_TO_MC = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


# ------------------------------------------------------------------------------------------
# native format
# ------------------------------------------------------------------------------------------

NATIVE_MAGIC = b"MCTI"
NATIVE_VERSION = 1
_NATIVE = struct.Struct("<4sHHId3d3d3d")
NATIVE_SIZE = _NATIVE.size + 4  # + CRC32


class NativeFlags(IntFlag):
    """Bits of the native packet's ``flags`` field."""

    ATTITUDE = 1  # the attitude field holds the vehicle's (roll, pitch, yaw)


def encode_native(seq: int, t: float, f, omega, attitude=None) -> bytes:
    """A native telemetry packet (96 bytes).

    Parameters
    ----------
    seq : int
        Sequence number, u32 (wraps).
    t : float
        Sender time [s].
    f, omega : array_like, shape (3,)
        Eye-point specific force [m/s^2] and angular velocity [rad/s], vehicle frame.
    attitude : array_like, shape (3,), optional
        Vehicle ``(roll, pitch, yaw)`` [rad]; sets :attr:`NativeFlags.ATTITUDE`.
    """
    flags = NativeFlags(0) if attitude is None else NativeFlags.ATTITUDE
    att = (0.0, 0.0, 0.0) if attitude is None else tuple(float(a) for a in attitude)
    body = _NATIVE.pack(NATIVE_MAGIC, NATIVE_VERSION, int(flags), seq & 0xFFFFFFFF, float(t),
                        *(float(x) for x in f), *(float(x) for x in omega), *att)
    return body + struct.pack("<I", _crc(body))


# ------------------------------------------------------------------------------------------
# Live for Speed OutSim (v1)
# ------------------------------------------------------------------------------------------

_OUTSIM = struct.Struct("<I3f3f3f3f3i")
OUTSIM_SIZE = _OUTSIM.size            # 64
OUTSIM_SIZE_ID = _OUTSIM.size + 4     # 68, with the optional OutSim ID


def encode_outsim(time_ms: int, ang_vel, heading: float, pitch: float, roll: float, accel,
                  vel=(0.0, 0.0, 0.0), pos=(0, 0, 0), outsim_id: int | None = None) -> bytes:
    """An OutSim packet: fields in LFS axes (X right, Y forward, Z up), SI units, float32.

    ``pos`` is in LFS fixed point (1 m = 65536).
    """
    data = _OUTSIM.pack(time_ms & 0xFFFFFFFF, *(float(x) for x in ang_vel), float(heading),
                        float(pitch), float(roll), *(float(x) for x in accel),
                        *(float(x) for x in vel), *(int(x) for x in pos))
    return data if outsim_id is None else data + struct.pack("<i", outsim_id)


def outsim_from_motion(f, omega, attitude, g: float = GRAVITY,
                       angular_velocity_frame: str = "world") -> dict:
    """OutSim fields for vehicle motion given in motioncue's frames.

    Parameters
    ----------
    f, omega : array_like, shape (3,)
        Specific force [m/s^2] and angular velocity [rad/s], motioncue vehicle frame.
    attitude : array_like, shape (3,)
        Vehicle ``(roll, pitch, yaw)`` [rad], motioncue Z-Y-X.

    Returns
    -------
    dict with ``ang_vel``, ``heading``, ``pitch``, ``roll``, ``accel`` (for :func:`encode_outsim`).
    """
    R = rotation_matrix(np.asarray(attitude, dtype=float))
    a_world = R @ np.asarray(f, dtype=float) + np.array([0.0, 0.0, g])  # a = R f + g_vec
    w = np.asarray(omega, dtype=float)
    w_out = R @ w if angular_velocity_frame == "world" else w
    roll, pitch, yaw = (float(a) for a in attitude)
    return {"ang_vel": LFS_TO_MC @ w_out, "heading": -yaw, "pitch": pitch, "roll": roll,
            "accel": LFS_TO_MC @ a_world}


# ------------------------------------------------------------------------------------------
# BeamNG motionSim "BNG1"
# ------------------------------------------------------------------------------------------

_BNG1 = struct.Struct("<4s21f")
BNG1_SIZE = _BNG1.size  # 88
BNG1_MAGIC = b"BNG1"


def encode_bng1(pos, vel, acc, up, angles, rates, accels, magic: bytes = BNG1_MAGIC) -> bytes:
    """A BNG1 packet: position, velocity, acceleration, up vector (3 each), then
    ``(roll, pitch, yaw)``, their rates and their accelerations; float32."""
    values = [*pos, *vel, *acc, *up, *angles, *rates, *accels]
    return _BNG1.pack(magic, *(float(v) for v in values))


def bng1_from_motion(f, omega, attitude, alpha=(0.0, 0.0, 0.0), g: float = GRAVITY,
                     acceleration_frame: str = "vehicle") -> dict:
    """BNG1 fields for vehicle motion in motioncue's frames (see :class:`BNG1Adapter`).

    Returns a dict with ``acc``, ``up``, ``angles``, ``rates``, ``accels`` (and zero ``pos``,
    ``vel``) for :func:`encode_bng1`.
    """
    f = np.asarray(f, dtype=float)
    R = rotation_matrix(np.asarray(attitude, dtype=float))
    a_body = f + R.T @ np.array([0.0, 0.0, g])          # kinematic acceleration, vehicle axes
    acc = LFS_TO_MC @ (a_body if acceleration_frame == "vehicle" else R @ a_body)
    up = LFS_TO_MC @ (R @ np.array([0.0, 0.0, -1.0]))    # vehicle up axis in world (Z up)
    roll, pitch, yaw = (float(a) for a in attitude)
    w = np.asarray(omega, dtype=float)
    al = np.asarray(alpha, dtype=float)
    # (rollRate, pitchRate, yawRate): body rates about forward, right and up
    return {"pos": (0.0, 0.0, 0.0), "vel": (0.0, 0.0, 0.0), "acc": acc, "up": up,
            "angles": (roll, pitch, -yaw), "rates": (w[0], w[1], -w[2]),
            "accels": (al[0], al[1], -al[2])}


# ------------------------------------------------------------------------------------------
# commands out
# ------------------------------------------------------------------------------------------

COMMAND_MAGIC = b"MCPC"
COMMAND_VERSION = 1
_COMMAND = struct.Struct("<4sHHIIId6d6d")
COMMAND_SIZE = _COMMAND.size + 4  # 128
NO_INPUT = 0xFFFFFFFF


class Status(IntFlag):
    """Bits of the command packet's status word."""

    RUNNING = 1 << 0        # the MCA drives the platform (includes the resume cross-fade)
    RAMPING = 1 << 1        # a start, stop or park ramp is being followed
    WASHOUT = 1 << 2        # telemetry is stale or the MCA failed: washing out to neutral
    ESTOP = 1 << 3          # e-stop latched (braking, parking or parked)
    LIMITED = 1 << 4        # the final limiter changed this set-point
    STALE = 1 << 5          # no fresh telemetry (older than the watchdog timeout)
    PARKED = 1 << 6         # at rest in the park position
    WAITING = 1 << 7        # at neutral, waiting for telemetry
    RESUMING = 1 << 8       # cross-fading from the washout to the restarted MCA
    SOLVER_FAILURE = 1 << 9  # the MCA reported a solver failure in this step
    STOPPING = 1 << 10      # ramping to park after a stop request


@dataclass(frozen=True)
class CommandPacket:
    """A decoded command packet.

    Attributes
    ----------
    seq : int
        Output sequence number.
    status : Status
    input_seq : int
        ``seq`` of the telemetry sample this command used (``0xFFFFFFFF``: none).
    t : float
        Server time of the tick [s].
    legs : ndarray, shape (6,)
        Leg length set-points [m].
    pose : ndarray, shape (6,)
        Forward kinematics of ``legs``: ``(x, y, z, roll, pitch, yaw)`` of P0 rel. neutral [m, rad].
    """

    seq: int
    status: Status
    input_seq: int
    t: float
    legs: np.ndarray
    pose: np.ndarray


def encode_command(seq: int, status: int, input_seq: int, t: float, legs, pose) -> bytes:
    """A command packet (128 bytes)."""
    body = _COMMAND.pack(COMMAND_MAGIC, COMMAND_VERSION, 0, seq & 0xFFFFFFFF, int(status),
                         input_seq & 0xFFFFFFFF, float(t), *(float(x) for x in legs),
                         *(float(x) for x in pose))
    return body + struct.pack("<I", _crc(body))


def decode_command(data: bytes) -> CommandPacket:
    """Parse a command packet; raises :class:`PacketDropped` on a bad one."""
    if len(data) != COMMAND_SIZE:
        raise PacketDropped("wrong_size", f"{len(data)} bytes, expected {COMMAND_SIZE}")
    body = data[:-4]
    if struct.unpack("<I", data[-4:])[0] != _crc(body):
        raise PacketDropped("bad_checksum")
    magic, version, _, seq, status, input_seq, t, *rest = _COMMAND.unpack(body)
    if magic != COMMAND_MAGIC:
        raise PacketDropped("bad_magic")
    if version != COMMAND_VERSION:
        raise PacketDropped("bad_version")
    return CommandPacket(seq, Status(status), input_seq, t, np.array(rest[:6]), np.array(rest[6:]))


# ------------------------------------------------------------------------------------------
# control packets
# ------------------------------------------------------------------------------------------

CONTROL_MAGIC = b"MCCT"
CONTROL_VERSION = 1
_CONTROL = struct.Struct("<4sHHI")
CONTROL_SIZE = _CONTROL.size + 4  # 16: unsigned (version 1, CRC32)
#: version 2: authenticated with HMAC-SHA256 of the session token
CONTROL_SIGNED_VERSION = 2
_CONTROL_SIGNED = struct.Struct("<4sHHIIQ")
CONTROL_SIGNED_SIZE = _CONTROL_SIGNED.size + 32  # 56
#: Reasons a control packet is refused (the status counter ``control_rejected``'s keys).
CONTROL_DROP_REASONS = ("wrong_size", "bad_magic", "bad_version", "bad_checksum", "out_of_range",
                        "bad_signature", "unauthenticated", "replayed", "stale")


class Control(IntEnum):
    """Control commands (UDP control packet or HTTP ``POST /<name>``)."""

    START = 1      # ramp from park to neutral (when parked and not e-stopped)
    STOP = 2       # wash out to neutral, then ramp to park
    ESTOP = 3      # brake every leg, then park slowly; latched until RESET
    RESET = 4      # clear a latched e-stop (only when parked)
    SHUTDOWN = 5   # STOP, then end the server when parked


@dataclass(frozen=True)
class ControlPacket:
    """A parsed control packet.

    Attributes
    ----------
    command : Control
    seq : int
        The sender's sequence number (informational).
    nonce_ns : int
        Signed packets: the sender's wall-clock time [ns since the Unix epoch], unique per
        packet (the replay check); 0 for unsigned ones.
    signed : bool
        Whether the packet carried a valid HMAC of the session token.
    """

    command: Control
    seq: int
    nonce_ns: int
    signed: bool


_nonce_lock = threading.Lock()
_last_nonce = 0


def _next_nonce() -> int:
    """``time.time_ns()``, but strictly increasing within this process (a coarse clock or
    two packets in the same nanosecond must not give a replayed nonce)."""
    global _last_nonce
    with _nonce_lock:
        _last_nonce = max(time.time_ns(), _last_nonce + 1)
        return _last_nonce


def _control_mac(key: bytes, body: bytes) -> bytes:
    return hmac.new(key, body, hashlib.sha256).digest()


def _key_bytes(key) -> bytes:
    return key.encode("utf-8") if isinstance(key, str) else bytes(key)


def encode_control(command: Control, seq: int = 0, key: str | bytes | None = None,
                   nonce_ns: int | None = None) -> bytes:
    """A control packet: unsigned (16 bytes, version 1) or, with ``key``, signed (56 bytes).

    Parameters
    ----------
    command : Control
    seq : int
        Sequence number, u32 (informational).
    key : str or bytes, optional
        The server's session token (``MotionServer.auth.token``, or the token file's text):
        the packet is signed with HMAC-SHA256 of it. Without it only ``ESTOP`` is accepted,
        and only while ``control.estop_requires_token`` is false.
    nonce_ns : int, optional
        Signed packets: a unique sender time [ns since the Unix epoch]; default
        ``time.time_ns()``, made strictly increasing within the process. The server refuses a nonce it has seen, or one more than
        30 s from its own clock.
    """
    if key is None:
        body = _CONTROL.pack(CONTROL_MAGIC, CONTROL_VERSION, int(command), seq & 0xFFFFFFFF)
        return body + struct.pack("<I", _crc(body))
    nonce = _next_nonce() if nonce_ns is None else int(nonce_ns)
    body = _CONTROL_SIGNED.pack(CONTROL_MAGIC, CONTROL_SIGNED_VERSION, int(command),
                                seq & 0xFFFFFFFF, 0, nonce & 0xFFFFFFFFFFFFFFFF)
    return body + _control_mac(_key_bytes(key), body)


def parse_control(data: bytes, key: str | bytes | None = None) -> ControlPacket:
    """Parse a control packet and check its checksum (unsigned) or HMAC (signed, with ``key``).

    Raises :class:`PacketDropped` (reason in :data:`CONTROL_DROP_REASONS`); a signed packet
    without ``key`` to check it is ``bad_signature``. The replay and policy checks are
    :class:`motioncue.server.auth.ControlAuth`'s.
    """
    if len(data) == CONTROL_SIZE:
        body = data[:-4]
        if struct.unpack("<I", data[-4:])[0] != _crc(body):
            raise PacketDropped("bad_checksum")
        magic, version, command, seq = _CONTROL.unpack(body)
        signed, nonce = False, 0
        if magic == CONTROL_MAGIC and version != CONTROL_VERSION:
            raise PacketDropped("bad_version")
    elif len(data) == CONTROL_SIGNED_SIZE:
        body = data[:-32]
        if key is None or not hmac.compare_digest(data[-32:], _control_mac(_key_bytes(key), body)):
            raise PacketDropped("bad_signature")
        magic, version, command, seq, _, nonce = _CONTROL_SIGNED.unpack(body)
        signed = True
        if magic == CONTROL_MAGIC and version != CONTROL_SIGNED_VERSION:
            raise PacketDropped("bad_version")
    else:
        raise PacketDropped("wrong_size", f"{len(data)} bytes, expected {CONTROL_SIZE} or "
                                          f"{CONTROL_SIGNED_SIZE}")
    if magic != CONTROL_MAGIC:
        raise PacketDropped("bad_magic")
    try:
        return ControlPacket(Control(command), seq, nonce, signed)
    except ValueError:
        raise PacketDropped("out_of_range", f"unknown command {command}") from None


def decode_control(data: bytes, key: str | bytes | None = None) -> Control:
    """The command of a control packet (:func:`parse_control`, no replay check)."""
    return parse_control(data, key).command


# ------------------------------------------------------------------------------------------
# telemetry adapters
# ------------------------------------------------------------------------------------------

def _finite(values: Iterable[float]) -> bool:
    return all(math.isfinite(v) for v in values)


class TelemetryAdapter:
    """Base class: ordering, plausibility and the lever arm, shared by every format.

    Parameters
    ----------
    lever_arm : array_like, shape (3,)
        Eye point relative to the telemetry's reference point, motioncue vehicle frame [m].
    max_specific_force, max_angular_rate : float
        Plausibility bounds per component [m/s^2], [rad/s].
    stream_restart_gap : float
        The largest forward step of the sender clock that continues a stream [s]; a larger
        step, or any step back, is a discontinuity (re-synchronised after
        :data:`RESYNC_PACKETS` consistent packets, see :meth:`_check_order`).
    g : float
        Gravity [m/s^2].
    axes : AxisMap, optional
        Signed axis map, gain and limit per channel (``input.axis_map``, ``axis_gain``,
        ``axis_limit``); None or the identity: the format's conversion unchanged.

    Notes
    -----
    The eye point moves with the rigid vehicle body, so (vehicle frame, ``r`` the lever arm)::

        f_eye = f_ref + alpha x r + omega x (omega x r),    omega_eye = omega_ref

    ``alpha`` comes from the packet when it has one (BNG1) or is the backward difference of
    the accepted angular velocities over the sender's time step (zero for the first sample of
    a stream).
    """

    name = "base"
    #: whether the format carries a sender clock to order packets by
    ordered = True

    def __init__(self, lever_arm=(0.0, 0.0, 0.0), max_specific_force: float = 150.0,
                 max_angular_rate: float = 20.0, stream_restart_gap: float = 1.0, g: float = GRAVITY,
                 axes: AxisMap | None = None):
        self.lever_arm = np.asarray(lever_arm, dtype=float).reshape(3)
        # the identity map is skipped: the samples stay bit-identical to the format's conversion
        self.axes = None if axes is None or axes.identity else axes
        self._remap = self.axes is not None and self.axes.source != AxisMap.source
        self._scale = self.axes is not None and not (
            all(x == 1.0 for x in self.axes.gain) and all(x is None for x in self.axes.limit))
        self._has_lever = bool(np.any(self.lever_arm != 0.0))
        self.max_f = float(max_specific_force)
        self.max_w = float(max_angular_rate)
        self.restart_gap = float(stream_restart_gap)
        self.g = float(g)
        self.stream_restarts = 0
        self.reset()

    def reset(self) -> None:
        """Forget the stream (ordering and differentiation state)."""
        self._last_key: int | None = None
        self._last_t: float | None = None
        self._last_omega: np.ndarray | None = None
        self._count = 0
        # a candidate new stream: (key, t, consecutive packets so far)
        self._candidate: tuple[int, float, int] | None = None

    # -- subclasses: parse the raw fields -------------------------------------------------
    def _parse(self, data: bytes):
        """Return ``(key, t, f_ref, omega, alpha_or_None)``; ``key`` orders packets (u32)."""
        raise NotImplementedError

    # -- shared ---------------------------------------------------------------------------
    def _key_step_max(self) -> int:
        """The largest key step that still continues a stream (native: packets)."""
        return MAX_SEQUENCE_STEP

    def _follows(self, key0: int, t0: float, key: int, t: float) -> bool:
        """Whether ``(key, t)`` continues a stream whose last packet was ``(key0, t0)``: the
        key moves forward by 1.. :meth:`_key_step_max` (u32 serial-number arithmetic) and the
        sender clock forward by 0..``stream_restart_gap``."""
        step = (key - key0) & 0xFFFFFFFF
        if not 0 < step <= self._key_step_max():
            return False
        if math.isfinite(t) and math.isfinite(t0):
            return 0.0 <= t - t0 <= self.restart_gap
        return True

    def _check_order(self, key: int, t: float) -> bool:
        """Accept a packet that continues the stream; True if it completes a re-sync.

        A packet that does not continue the stream (a late one, or a jump of the key or the
        clock: a restarted sender, or a spoofed packet) is dropped as ``out_of_order`` and
        starts a candidate stream; the candidate replaces the stream at its
        :data:`RESYNC_PACKETS`-th consecutive packet, i.e. when that many packets in a row
        continued each other and none continued the old stream (any packet of the old
        stream in between discards the candidate). So a restarted sender is back after
        ``RESYNC_PACKETS - 1`` dropped packets, and a stray or spoofed packet costs nothing.
        """
        if self._last_key is None:
            return False
        if self._follows(self._last_key, self._last_t, key, t):
            self._candidate = None
            return False
        if key == self._last_key:
            raise PacketDropped("duplicate", f"key {key}")
        cand = self._candidate
        # (a repeat of the candidate's last packet does not continue it: it starts over)
        n = cand[2] + 1 if cand is not None and self._follows(cand[0], cand[1], key, t) else 1
        if n >= RESYNC_PACKETS:
            self._candidate = None
            return True
        self._candidate = (key, t, n)
        raise PacketDropped("out_of_order", f"key {key} after {self._last_key} "
                                            f"(re-sync {n}/{RESYNC_PACKETS})")

    def decode(self, data: bytes, arrival: float) -> Sample:
        """Convert one datagram; raises :class:`PacketDropped` (reason in :data:`DROP_REASONS`)."""
        key, t, f, omega, alpha = self._parse(data)
        if not (_finite(f) and _finite(omega) and (alpha is None or _finite(alpha))):
            raise PacketDropped("non_finite")
        restart = self.ordered and self._check_order(key, t)
        if restart:
            self.stream_restarts += 1
            self._last_omega = None
        f = np.asarray(f, dtype=float)
        omega = np.asarray(omega, dtype=float)
        if self._remap:   # into motioncue's frame first: the lever arm is given in it
            f, omega, alpha = self.axes.remap(f, omega, alpha, self.g)
        if self._has_lever:
            if alpha is None:
                if (self._last_omega is not None and self._last_t is not None
                        and math.isfinite(t) and 0.0 < t - self._last_t <= self.restart_gap):
                    alpha = (omega - self._last_omega) / (t - self._last_t)
                else:
                    alpha = np.zeros(3)
            alpha = np.asarray(alpha, dtype=float)
            r = self.lever_arm
            f = f + cross(alpha, r) + cross(omega, cross(omega, r))
        if np.any(np.abs(f) > self.max_f) or np.any(np.abs(omega) > self.max_w):
            raise PacketDropped("out_of_range", f"f={f.tolist()} omega={omega.tolist()}")
        self._last_key = key
        self._last_t = t
        self._last_omega = omega
        self._count += 1
        if self._scale:
            f, omega = self.axes.scale(f, omega, self.g)
        return Sample(seq=int(key), t=float(t), arrival=float(arrival), f=f, omega=omega)


"""Game telemetry formats as data: a declarative description from which the adapter is built.

A :class:`TelemetryFormat` says where each field sits in the datagram (offset, struct code,
scale to SI), which datagrams are motion packets, which field orders them and which is the
sender's clock, and how the game's axes map onto motioncue's (x forward, y right, z down):

* ``acceleration`` - a **signed axis map**: three entries ``"+Name"`` / ``"-Name"`` for
  motioncue's x, y, z, over fields already scaled to m/s^2; it is the car's kinematic
  acceleration in vehicle axes (gravity not included; :attr:`TelemetryFormat.gravity` adds
  ``-R^T (0, 0, g)``);
* the attitude, either ``euler`` (signed map for motioncue's roll, pitch, yaw, composed
  Z-Y-X) or ``vectors`` (the car's forward and right unit vectors in world axes, and which
  world axis is up); only the tilt enters the specific force;
* ``angular_velocity`` - a signed map for motioncue's roll, pitch, yaw rates, or None: then
  the body rates come from the change of attitude between packets over the sender's clock
  (``omega = vee(log(E_prev^T E)) / dt``, with ``E`` the body axes in world coordinates - dot
  products only, so a left- or right-handed game world gives the same rates).

:func:`make_format_adapter` builds a :class:`~motioncue.server.packets.TelemetryAdapter`
(ordering, plausibility and lever arm are the shared ones) from a description;
:func:`encode_fields` packs a datagram from field values (tests, senders). Built-in
descriptions, :data:`FORMATS`:

* ``forza`` - Forza Motorsport 7 / Motorsport (2023) / Horizon 4-5 "Data Out", Sled (232
  bytes) and Dash (311 bytes; Horizon 324; Motorsport 2023 331): the Sled part carries every
  motion field at the same offsets in all of them. Source: Turn 10's "Forza Motorsport Data
  Out Documentation" (support.forzamotorsport.net, article 21742934024211) and the FM7 "Data
  Out feature details" post (forums.forza.net): ``AccelerationX/Y/Z`` "in the car's local
  space; X = right, Y = up, Z = forward", ``AngularVelocityX/Y/Z`` "X = pitch, Y = yaw, Z =
  roll", ``Yaw, Pitch, Roll``, ``IsRaceOn`` 1 when the race is on, ``TimestampMS``;
* ``codemasters`` - the Codemasters "extradata=3" legacy UDP packet (DiRT Rally, DiRT 4,
  GRID 2/Autosport, F1 2012-2017 in legacy mode): 66 float32 (264 bytes) - time [s],
  world velocity, the right and forward direction vectors in world axes (Y up),
  ``gforce_lat`` and ``gforce_lon`` [g] at offsets 136 and 140. Source: Codemasters' "UDP
  Output Setup" (2017) and the field list of the F1 2016 UDP packet (the first 38 floats,
  as listed on team-telemetry.de "UDP Output Specification");
* ``f1`` - the EA/Codemasters F1 23 / F1 24 motion packet (``packetId`` 0, 1349 bytes: the
  29-byte header and 22 ``CarMotionData`` of 60 bytes; the player's car by
  ``m_playerCarIndex``): world forward and right directions as int16 / 32767, ``gForceLateral``
  and ``gForceLongitudinal`` [g]. Source: "F1 23 UDP Specification" (EA forums, answers.ea.com
  thread 12632888). Other F1 packet types arrive on the same port and are dropped
  (``bad_magic``: not a motion packet);
* ``f1_2020`` - the F1 2020 / 2021 / 22 motion packet (1464 bytes: a 24-byte header, the same
  car records, then player-only data, not used). Source: "F1 2020 UDP Specification"
  (Codemasters forums, topic 50942).

Sign conventions the documentation does not state are **assumptions**, to be checked on a
new installation (drive a steady right turn: motioncue's status ``/status`` should show the
specific force's y positive; brake: x negative):

* Forza: the acceleration is kinematic (gravity not included), positive along the documented
  axes; Forza's frame (X right, Y up, Z forward) is left-handed, so its rotations are taken
  by the left-hand rule: motioncue roll rate = -Z, pitch rate = -X, yaw rate = +Y, and the
  angles likewise (roll = -Roll, pitch = -Pitch, yaw = +Yaw);
* Codemasters and F1: ``gforce_lat``/``gForceLateral`` is the car's acceleration towards its
  right and ``gforce_lon``/``gForceLongitudinal`` forwards, in g, without gravity; the vertical
  acceleration is not used (F1's ``gForceVertical`` is not documented well enough: the
  vertical specific force is gravity's component only).
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..frames import GRAVITY, rotation_matrix
from .packets import PacketDropped, TelemetryAdapter

__all__ = ["Field", "TelemetryFormat", "FORMATS", "FORMAT_NAMES", "FormatAdapter",
           "make_format_adapter", "make_adapter", "encode_fields", "NATIVE", "OUTSIM", "BNG1", "FORZA",
           "CODEMASTERS", "F1", "F1_2020", "NativeAdapter", "OutSimAdapter", "BNG1Adapter"]


@dataclass(frozen=True)
class Field:
    """One field of a datagram.

    Attributes
    ----------
    name : str
    offset : int
        Byte offset [B] (within the selected record for ``record`` fields).
    code : str
        :mod:`struct` code (``"f"``, ``"i"``, ``"I"``, ``"h"``, ``"H"``, ``"B"``, ``"Q"``).
    scale : float
        Multiplies the raw value to give SI units [-].
    record : bool
        Inside the per-car record chosen by :attr:`TelemetryFormat.record`.
    """

    name: str
    offset: int
    code: str
    scale: float = 1.0
    record: bool = False


@dataclass(frozen=True)
class TelemetryFormat:
    """A declarative telemetry format (see the module notes).

    Attributes
    ----------
    name : str
        The ``input.format`` name.
    sizes : tuple of int
        Accepted datagram lengths [B].
    fields : tuple of Field
    byte_order : str
        ``"<"`` little endian.
    require : tuple of (str, tuple of int)
        Fields that must hold one of the values (else ``bad_magic``: another packet type).
    active : str or None
        A field that is 0 when the game sends no motion (menus); such packets are dropped.
    record : tuple (index field, base offset, stride, count) or None
        Fields with ``record=True`` sit at ``base + index * stride + offset``, index < count.
    sequence : str or None
        A u32 field ordering the packets; None: the clock in ms.
    time : str or None
        The sender's clock (scaled to seconds); None: the format has no clock (nor a sequence):
        packets are taken in arrival order, keyed by a receive counter (BNG1).
    acceleration : tuple of 3 str
        Signed axis map for motioncue's x, y, z (m/s^2, kinematic); ``"0"``: not in the
        packet, taken as zero. With ``gravity = False`` it is the specific force itself (native).
    gravity : bool
        Subtract gravity with the attitude: ``f = a - R^T (0, 0, g)``.
    acceleration_frame : {"vehicle", "world"}
        Axes of ``acceleration``: the car's, or the world's (then ``f = R^T (a - (0, 0, g))``).
    euler : tuple of 3 str or None
        Signed map for motioncue's (roll, pitch, yaw) [rad].
    forward, right : tuple of 3 str or None
        The car's forward and right unit vectors, world axes (``vectors`` attitude).
    up_axis : int
        Which world component (0, 1, 2) of ``forward``/``right`` is vertical, positive up.
    angular_velocity : tuple of 3 str or None
        Signed map for motioncue's roll, pitch, yaw rates [rad/s]; None: from the attitude.
    angular_velocity_frame : {"vehicle", "world"}
        Axes of ``angular_velocity`` (world: ``omega = R^T w``).
    angular_acceleration : tuple of 3 str or None
        Signed map of the angular acceleration [rad/s^2] for the lever arm; None: the
        backward difference of the rates.
    up_vector : tuple of 3 str or None
        Signed map of the car's up unit vector into motioncue's world axes (z down), compared
        with the attitude's: disagreements over 0.05 are counted (``up_mismatches``).
    magic : tuple (field, allowed values) or None
        Like ``require`` (``bad_magic``), checked first.
    checksum : str or None
        A u32 field holding the CRC32 (``zlib.crc32``) of every byte before it (``bad_checksum``).
    version : tuple (field, allowed values) or None
        ``bad_version`` otherwise.
    finite : tuple of str
        Fields that must be finite even if unused (``non_finite``), checked before any other
        field is read.
    sequence_unit : {"packets", "ms"}
        What a step of ``sequence`` counts: packets (a stream continues for steps up to 1000)
        or milliseconds of the sender clock (up to ``stream_restart_gap``).
    source : str
        Where the layout comes from (for the docs).
    """

    name: str
    sizes: tuple
    fields: tuple
    time: str | None
    acceleration: tuple
    byte_order: str = "<"
    require: tuple = ()
    active: str | None = None
    record: tuple | None = None
    sequence: str | None = None
    gravity: bool = True
    acceleration_frame: str = "vehicle"
    euler: tuple | None = None
    forward: tuple | None = None
    right: tuple | None = None
    up_axis: int = 1
    angular_velocity: tuple | None = None
    angular_velocity_frame: str = "vehicle"
    angular_acceleration: tuple | None = None
    up_vector: tuple | None = None
    magic: tuple | None = None
    checksum: str | None = None
    version: tuple | None = None
    finite: tuple = ()
    sequence_unit: str = "packets"
    source: str = ""
    _by_name: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate field names")
        self._by_name.update({f.name: f for f in self.fields})
        maps = [self.acceleration, self.euler, self.forward, self.right, self.angular_velocity,
                self.angular_acceleration, self.up_vector]
        used = [s[1:] if s[:1] in "+-" else s for m in maps if m for s in m if s != "0"]
        used += ([self.time] if self.time else []) + ([self.sequence] if self.sequence else [])
        used += [r for r, _ in self.require] + [c[0] for c in (self.magic, self.version) if c]
        used += ([self.active] if self.active else []) + ([self.record[0]] if self.record else [])
        used += ([self.checksum] if self.checksum else []) + list(self.finite)
        missing = [u for u in used if u not in self._by_name]
        if missing:
            raise ValueError(f"{self.name}: unknown fields {missing}")
        vectors = self.forward is not None and self.right is not None
        if self.euler is not None and vectors:
            raise ValueError(f"{self.name}: give either euler or forward + right")
        if self.euler is None and not vectors and (self.gravity or self.acceleration_frame == "world"
                                                   or self.angular_velocity_frame == "world"):
            raise ValueError(f"{self.name}: gravity and world axes need an attitude (euler or vectors)")
        if self.angular_velocity is None and not vectors:
            raise ValueError(f"{self.name}: rates from the attitude need the forward + right vectors")
        if self.time is None and self.sequence is not None:
            raise ValueError(f"{self.name}: a sequence without a clock")

    def field(self, name: str) -> Field:
        return self._by_name[name]

    def offset(self, f: Field, data: bytes | None = None, index: int | None = None) -> int:
        if not f.record:
            return f.offset
        idx_field, base, stride, _ = self.record
        if index is None:
            index = self.read(data, idx_field)
        return base + int(index) * stride + f.offset

    def read(self, data: bytes, name: str, index: int | None = None) -> float:
        f = self._by_name[name]
        raw = _struct(self.byte_order + f.code).unpack_from(data, self.offset(f, data, index))[0]
        return raw * f.scale if f.scale != 1.0 else raw


@lru_cache(maxsize=None)
def _struct(code: str) -> struct.Struct:
    return struct.Struct(code)


def _signed(fmt: TelemetryFormat, data: bytes, spec, index=None) -> np.ndarray:
    out = np.zeros(3)
    for i, s in enumerate(spec):
        if s == "0":
            continue
        sign = -1.0 if s[0] == "-" else 1.0
        out[i] = sign * float(fmt.read(data, s.lstrip("+-"), index))
    return out


def encode_fields(fmt: TelemetryFormat, values: dict, size: int | None = None, index: int = 0) -> bytes:
    """A datagram of ``fmt`` with the given field values (SI units: divided by each field's
    scale and rounded for integer codes); other bytes are zero.

    Parameters
    ----------
    values : dict
        Field name -> value; record fields go to the record ``index`` (and the index field,
        if it is not given, is set to ``index``).
    size : int, optional
        Datagram length [B]; default the first of ``fmt.sizes``.
    """
    buf = bytearray(size if size is not None else fmt.sizes[0])
    vals = dict(values)
    if fmt.record is not None:
        vals.setdefault(fmt.record[0], index)
    for name, v in vals.items():
        f = fmt.field(name)
        raw = v / f.scale if f.scale != 1.0 else v
        if f.code in "bBhHiIlLqQ":
            raw = int(round(raw))
        struct.pack_into(fmt.byte_order + f.code, buf, fmt.offset(f, None, index if f.record else None), raw)
    return bytes(buf)


def _vee_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (body axes): ``vee(log R)``."""
    c = min(max(0.5 * (float(np.trace(R)) - 1.0), -1.0), 1.0)
    angle = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = math.sin(angle)
    return 0.5 * w if s < 1e-9 else w * (angle / (2.0 * s))


class FormatAdapter(TelemetryAdapter):
    """A :class:`~motioncue.server.packets.TelemetryAdapter` built from a :class:`TelemetryFormat`.

    Conversion (``a`` the signed-mapped acceleration, ``R`` the attitude)::

        f     = a - R^T (0, 0, g)              (gravity, vehicle axes)
        f     = R^T (a - (0, 0, g))            (gravity, world axes)
        f     = a                              (no gravity: already the specific force)
        omega = signed map of the rates (R^T of it in world axes),
                or  vee(log(E_prev^T E)) / (t - t_prev)

    With ``vectors``, only the tilt is needed: the components of "down" along the car's
    forward, right and down axes are ``(-fwd_up, -right_up, sqrt(1 - fwd_up^2 - right_up^2))``.

    Parameters
    ----------
    fmt : TelemetryFormat
    acceleration_frame, angular_velocity_frame : {"vehicle", "world"}, optional
        Override the description's (``input.bng1_acceleration_frame``,
        ``input.outsim_angular_velocity_frame``).
    *args, **kwargs
        As for :class:`~motioncue.server.packets.TelemetryAdapter`.
    """

    def __init__(self, fmt: TelemetryFormat, *args, acceleration_frame: str | None = None,
                 angular_velocity_frame: str | None = None, **kwargs):
        self.fmt = fmt
        self.name = fmt.name
        self.ordered = fmt.time is not None
        self.acceleration_frame = acceleration_frame or fmt.acceleration_frame
        self.angular_velocity_frame = angular_velocity_frame or fmt.angular_velocity_frame
        #: packets whose up vector disagrees with their attitude (formats with an up vector)
        self.up_mismatches = 0 if fmt.up_vector is not None else None
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._prev_axes: np.ndarray | None = None
        self._prev_time: float | None = None
        self._pending = None

    def _key_step_max(self) -> int:
        if self.fmt.sequence_unit == "ms":
            # the key is the sender clock [ms]: the clock rule alone decides
            return max(1, int(self.restart_gap * 1e3))
        return super()._key_step_max()

    def _axes(self, data: bytes, index) -> np.ndarray:
        fwd = _signed(self.fmt, data, self.fmt.forward, index)
        right = _signed(self.fmt, data, self.fmt.right, index)
        nf, nr = np.linalg.norm(fwd), np.linalg.norm(right)
        if not (0.5 < nf < 1.5 and 0.5 < nr < 1.5) or abs(float(fwd @ right)) > 0.2 * nf * nr:
            raise PacketDropped("out_of_range", "direction vectors not unit/orthogonal")
        fwd, right = fwd / nf, right / nr
        right = right - (right @ fwd) * fwd
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        if down[self.fmt.up_axis] > 0.0:   # a left-handed world: the cross product points up
            down = -down
        return np.column_stack([fwd, right, down])

    def _check_frame(self, data: bytes) -> None:
        """Size, magic, checksum, version and the fields that must be finite."""
        fmt = self.fmt
        if len(data) not in fmt.sizes:
            raise PacketDropped("wrong_size", f"{len(data)} bytes, expected {' or '.join(map(str, fmt.sizes))}")
        if fmt.magic is not None and fmt.read(data, fmt.magic[0]) not in fmt.magic[1]:
            raise PacketDropped("bad_magic")
        for name, allowed in fmt.require:
            if fmt.read(data, name) not in allowed:
                raise PacketDropped("bad_magic", f"{name} = {fmt.read(data, name)}, not a motion packet")
        if fmt.checksum is not None:
            off = fmt.field(fmt.checksum).offset
            if fmt.read(data, fmt.checksum) != zlib.crc32(data[:off]) & 0xFFFFFFFF:
                raise PacketDropped("bad_checksum")
        if fmt.version is not None and fmt.read(data, fmt.version[0]) not in fmt.version[1]:
            raise PacketDropped("bad_version", f"version {fmt.read(data, fmt.version[0])}")
        if fmt.finite and not all(math.isfinite(fmt.read(data, n)) for n in fmt.finite):
            raise PacketDropped("non_finite")

    def _parse(self, data: bytes):
        fmt = self.fmt
        self._check_frame(data)
        if fmt.active is not None and fmt.read(data, fmt.active) == 0:
            raise PacketDropped("out_of_range", f"{fmt.active} = 0 (no motion: menus or paused)")
        index = None
        if fmt.record is not None:
            index = int(fmt.read(data, fmt.record[0]))
            if not 0 <= index < fmt.record[3]:
                raise PacketDropped("out_of_range", f"{fmt.record[0]} = {index}")
        t = float(fmt.read(data, fmt.time)) if fmt.time is not None else float("nan")
        a = _signed(fmt, data, fmt.acceleration, index)
        if not ((fmt.time is None or math.isfinite(t)) and np.all(np.isfinite(a))):
            raise PacketDropped("non_finite")
        axes = R = None
        if fmt.euler is not None:
            angles = _signed(fmt, data, fmt.euler, index)
            if not np.all(np.isfinite(angles)):
                raise PacketDropped("non_finite")
            if np.max(np.abs(angles)) > 1e3:
                raise PacketDropped("out_of_range", "attitude")
            R = rotation_matrix(angles)
            down = R.T @ np.array([0.0, 0.0, 1.0])
        elif fmt.forward is not None:
            axes = self._axes(data, index)
            if not np.all(np.isfinite(axes)):
                raise PacketDropped("non_finite")
            down = -axes[fmt.up_axis, :]    # world "down" in body components
        if not fmt.gravity:
            f = a
        elif self.acceleration_frame == "world":
            f = R.T @ (a - np.array([0.0, 0.0, self.g]))
        else:
            f = a - self.g * down
        if fmt.up_vector is not None:
            up = _signed(fmt, data, fmt.up_vector, index)
            if np.max(np.abs(R @ np.array([0.0, 0.0, -1.0]) - up)) > 0.05:
                self.up_mismatches += 1
        alpha = None
        if fmt.angular_acceleration is not None:
            alpha = _signed(fmt, data, fmt.angular_acceleration, index)
        if fmt.angular_velocity is not None:
            omega = _signed(fmt, data, fmt.angular_velocity, index)
            if self.angular_velocity_frame == "world":
                omega = R.T @ omega
        else:
            omega = np.zeros(3)
            prev_t = self._prev_time
            if (axes is not None and self._prev_axes is not None and prev_t is not None
                    and 0.0 < t - prev_t <= self.restart_gap):
                omega = _vee_log(self._prev_axes.T @ axes) / (t - prev_t)
        self._pending = (axes, t)
        if fmt.time is None:
            key = self._count          # no clock, no sequence: a receive counter
        elif fmt.sequence:
            key = int(fmt.read(data, fmt.sequence))
        else:
            key = int(round(t * 1000.0))
        return key & 0xFFFFFFFF, t, f, omega, alpha

    def decode(self, data: bytes, arrival: float):
        self._pending = None
        sample = super().decode(data, arrival)
        # the attitude is remembered only for accepted packets (a dropped duplicate or
        # out-of-order packet must not become the reference of the next difference)
        if self._pending is not None:
            self._prev_axes, self._prev_time = self._pending
        return sample


# ------------------------------------------------------------------ motioncue native (MCTI)
#: motioncue's native telemetry (96 B): the eye-point specific force and angular velocity in
#: motioncue's vehicle frame, float64, with a CRC32 (layout in docs/server.md).
NATIVE = TelemetryFormat(
    name="native", sizes=(96,),
    fields=(Field("magic", 0, "4s"), Field("version", 4, "H"), Field("flags", 6, "H"), Field("seq", 8, "I"),
            Field("t", 12, "d"), Field("f_x", 20, "d"), Field("f_y", 28, "d"), Field("f_z", 36, "d"),
            Field("omega_x", 44, "d"), Field("omega_y", 52, "d"), Field("omega_z", 60, "d"),
            Field("roll", 68, "d"), Field("pitch", 76, "d"), Field("yaw", 84, "d"), Field("crc", 92, "I")),
    magic=("magic", (b"MCTI",)), checksum="crc", version=("version", (1,)),
    # the attitude is informational, but a NaN there is a corrupt or hostile packet
    finite=("t", "roll", "pitch", "yaw"),
    time="t", sequence="seq", gravity=False,
    acceleration=("+f_x", "+f_y", "+f_z"), angular_velocity=("+omega_x", "+omega_y", "+omega_z"),
    source="motioncue (docs/server.md, Native telemetry)",
)

# ------------------------------------------------------------------------ Live for Speed OutSim
#: Live for Speed OutSim v1 (64 B, 68 with the OutSim ID). LFS axes X right, Y forward, Z up;
#: attitude Rz(Heading) Rx(Pitch) Ry(Roll), i.e. motioncue roll = Roll, pitch = Pitch,
#: yaw = -Heading; acceleration and (by default) angular velocity in world axes.
OUTSIM = TelemetryFormat(
    name="outsim", sizes=(64, 68),
    fields=(Field("Time", 0, "I", 1e-3), Field("TimeRaw", 0, "I"),
            Field("AngVelX", 4, "f"), Field("AngVelY", 8, "f"), Field("AngVelZ", 12, "f"),
            Field("Heading", 16, "f"), Field("Pitch", 20, "f"), Field("Roll", 24, "f"),
            Field("AccelX", 28, "f"), Field("AccelY", 32, "f"), Field("AccelZ", 36, "f"),
            Field("VelX", 40, "f"), Field("VelY", 44, "f"), Field("VelZ", 48, "f"),
            Field("PosX", 52, "i"), Field("PosY", 56, "i"), Field("PosZ", 60, "i")),
    finite=("AngVelX", "AngVelY", "AngVelZ", "Heading", "Pitch", "Roll", "AccelX", "AccelY", "AccelZ",
            "VelX", "VelY", "VelZ"),
    time="Time", sequence="TimeRaw", sequence_unit="ms",
    # LFS (X right, Y forward, Z up) -> motioncue (x forward, y right, z down)
    acceleration=("+AccelY", "+AccelX", "-AccelZ"), acceleration_frame="world",
    euler=("+Roll", "+Pitch", "-Heading"),
    angular_velocity=("+AngVelY", "+AngVelX", "-AngVelZ"), angular_velocity_frame="world",
    source="Live for Speed, InSim.txt OutSimPack (docs/server.md, OutSim)",
)

# -------------------------------------------------------------------- BeamNG.drive motionSim
_BNG1_NAMES = ("posX", "posY", "posZ", "velX", "velY", "velZ", "accX", "accY", "accZ", "upX", "upY", "upZ",
               "rollPos", "pitchPos", "yawPos", "rollRate", "pitchRate", "yawRate", "rollAcc", "pitchAcc",
               "yawAcc")

#: BeamNG.drive motionSim "BNG1" (88 B, ``'<4s21f'``): vehicle axes x right, y forward, z up
#: (acceleration without gravity); angles and body rates with the LFS senses (assumed, see
#: docs/server.md), no clock: arrival order.
BNG1 = TelemetryFormat(
    name="bng1", sizes=(88,),
    fields=(Field("magic", 0, "4s"),) + tuple(Field(n, 4 + 4 * i, "f") for i, n in enumerate(_BNG1_NAMES)),
    magic=("magic", (b"BNG1",)), finite=_BNG1_NAMES, time=None,
    acceleration=("+accY", "+accX", "-accZ"),
    euler=("+rollPos", "+pitchPos", "-yawPos"),
    angular_velocity=("+rollRate", "+pitchRate", "-yawRate"),
    angular_acceleration=("+rollAcc", "+pitchAcc", "-yawAcc"),
    up_vector=("+upY", "+upX", "-upZ"),
    source="BeamNG, MotionSim UDP protocol (documentation.beamng.com/modding/protocols)",
)


# ----------------------------------------------------------------------------------- Forza
_FZ = [("IsRaceOn", 0, "i"), ("TimestampMS", 4, "I"), ("EngineMaxRpm", 8, "f"), ("EngineIdleRpm", 12, "f"),
       ("CurrentEngineRpm", 16, "f"), ("AccelerationX", 20, "f"), ("AccelerationY", 24, "f"),
       ("AccelerationZ", 28, "f"), ("VelocityX", 32, "f"), ("VelocityY", 36, "f"), ("VelocityZ", 40, "f"),
       ("AngularVelocityX", 44, "f"), ("AngularVelocityY", 48, "f"), ("AngularVelocityZ", 52, "f"),
       ("Yaw", 56, "f"), ("Pitch", 60, "f"), ("Roll", 64, "f")]

#: Forza "Data Out": Sled 232 B; Dash 311 B (FM7), 324 B (Horizon 4/5), 331 B (Motorsport 2023).
FORZA = TelemetryFormat(
    name="forza", sizes=(232, 311, 324, 331),
    fields=tuple(Field(n, o, c, 1e-3 if n == "TimestampMS" else 1.0) for n, o, c in _FZ)
    + (Field("TimestampRaw", 4, "I"),),
    time="TimestampMS", sequence="TimestampRaw", active="IsRaceOn",
    # local space X right, Y up, Z forward -> motioncue x = Z, y = X, z = -Y
    acceleration=("+AccelerationZ", "+AccelerationX", "-AccelerationY"),
    # left-handed frame, left-hand rule (assumed): roll = -Roll, pitch = -Pitch, yaw = +Yaw
    euler=("-Roll", "-Pitch", "+Yaw"),
    angular_velocity=("-AngularVelocityZ", "-AngularVelocityX", "+AngularVelocityY"),
    source="Turn 10, Forza Motorsport Data Out Documentation (support.forzamotorsport.net)",
)

# ----------------------------------------------------------------------- Codemasters legacy
_CM = ["time", "lap_time", "lap_distance", "total_distance", "x", "y", "z", "speed", "xv", "yv", "zv",
       "xr", "yr", "zr", "xd", "yd", "zd"]

#: Codemasters "extradata=3": 66 float32 (264 B); Y is up in the world.
CODEMASTERS = TelemetryFormat(
    name="codemasters", sizes=(264,),
    fields=tuple(Field(n, 4 * i, "f") for i, n in enumerate(_CM))
    + (Field("gforce_lat", 136, "f", GRAVITY), Field("gforce_lon", 140, "f", GRAVITY)),
    time="time",
    acceleration=("+gforce_lon", "+gforce_lat", "0"),   # no vertical acceleration in the packet
    forward=("+xd", "+yd", "+zd"), right=("+xr", "+yr", "+zr"), up_axis=1,
    source="Codemasters, UDP Output Setup (2017), extradata=3; F1 2016 UDP packet field list",
)

# ------------------------------------------------------------------------------- F1 23 / 24
_F1_CAR = [("worldPositionX", 0, "f"), ("worldPositionY", 4, "f"), ("worldPositionZ", 8, "f"),
           ("worldVelocityX", 12, "f"), ("worldVelocityY", 16, "f"), ("worldVelocityZ", 20, "f"),
           ("worldForwardDirX", 24, "h"), ("worldForwardDirY", 26, "h"), ("worldForwardDirZ", 28, "h"),
           ("worldRightDirX", 30, "h"), ("worldRightDirY", 32, "h"), ("worldRightDirZ", 34, "h"),
           ("gForceLateral", 36, "f"), ("gForceLongitudinal", 40, "f"), ("gForceVertical", 44, "f"),
           ("yaw", 48, "f"), ("pitch", 52, "f"), ("roll", 56, "f")]


def _f1_field(name, off, code):
    scale = 1.0 / 32767.0 if code == "h" else (GRAVITY if name.startswith("gForce") else 1.0)
    return Field(name, off, code, scale, record=True)


#: F1 23 / F1 24 motion packet (id 0): 29-byte header + 22 x 60-byte CarMotionData = 1349 B.
F1 = TelemetryFormat(
    name="f1", sizes=(1349,),
    fields=(Field("packetFormat", 0, "H"), Field("packetId", 6, "B"), Field("sessionTime", 15, "f"),
            Field("frameIdentifier", 19, "I"), Field("playerCarIndex", 27, "B"))
    + tuple(_f1_field(*spec) for spec in _F1_CAR),
    require=(("packetFormat", (2023, 2024)), ("packetId", (0,))),
    record=("playerCarIndex", 29, 60, 22),
    time="sessionTime", sequence="frameIdentifier",
    acceleration=("+gForceLongitudinal", "+gForceLateral", "0"),
    forward=("+worldForwardDirX", "+worldForwardDirY", "+worldForwardDirZ"),
    right=("+worldRightDirX", "+worldRightDirY", "+worldRightDirZ"), up_axis=1,
    source="EA / Codemasters, F1 23 UDP Specification (motion packet), also F1 24",
)

#: F1 2020 / 2021 / 2022 motion packet (id 0): 24-byte header (no game year, no overall frame
#: identifier), the same 22 x 60-byte CarMotionData, then 120 bytes of player-car data = 1464 B.
F1_2020 = TelemetryFormat(
    name="f1_2020", sizes=(1464,),
    fields=(Field("packetFormat", 0, "H"), Field("packetId", 5, "B"), Field("sessionTime", 14, "f"),
            Field("frameIdentifier", 18, "I"), Field("playerCarIndex", 22, "B"))
    + tuple(_f1_field(*spec) for spec in _F1_CAR),
    require=(("packetFormat", (2020, 2021, 2022)), ("packetId", (0,))),
    record=("playerCarIndex", 24, 60, 22),
    time="sessionTime", sequence="frameIdentifier",
    acceleration=("+gForceLongitudinal", "+gForceLateral", "0"),
    forward=F1.forward, right=F1.right, up_axis=1,
    source="Codemasters, F1 2020 UDP Specification (motion packet; unchanged in F1 2021 and F1 22)",
)

#: Every built-in telemetry format by ``input.format`` name.
FORMATS = {fmt.name: fmt for fmt in (NATIVE, OUTSIM, BNG1, FORZA, CODEMASTERS, F1, F1_2020)}
#: The game formats added to native, OutSim and BNG1 (the ``input.format`` values beyond those).
FORMAT_NAMES = tuple(n for n in FORMATS if n not in ("native", "outsim", "bng1"))


def make_format_adapter(name: str, **kwargs) -> FormatAdapter:
    """The adapter of the built-in format ``name`` (keyword arguments as for
    :class:`~motioncue.server.packets.TelemetryAdapter`)."""
    return FormatAdapter(FORMATS[name], **kwargs)


def make_adapter(config) -> TelemetryAdapter:
    """The telemetry adapter of an :class:`~motioncue.server.config.InputConfig`, built from
    its format's description."""
    kw = dict(lever_arm=config.lever_arm, max_specific_force=config.max_specific_force,
              max_angular_rate=config.max_angular_rate, stream_restart_gap=config.stream_restart_gap,
              axes=config.axes() if hasattr(config, "axes") else None)
    if config.format == "outsim":
        kw["angular_velocity_frame"] = config.outsim_angular_velocity_frame
    elif config.format == "bng1":
        kw["acceleration_frame"] = config.bng1_acceleration_frame
    return make_format_adapter(config.format, **kw)


# the adapters of the three first formats, by their old names (same constructor arguments)
class NativeAdapter(FormatAdapter):
    """motioncue's native format (:data:`NATIVE`): already at the eye point in the vehicle
    frame, float64; the lever arm (default zero) moves it further if needed."""

    def __init__(self, *args, **kwargs):
        super().__init__(NATIVE, *args, **kwargs)


class OutSimAdapter(FormatAdapter):
    """Live for Speed OutSim v1 (:data:`OUTSIM`); ``angular_velocity_frame`` "world" (default)
    or "vehicle" for the axes of AngVel."""

    def __init__(self, *args, angular_velocity_frame: str = "world", **kwargs):
        super().__init__(OUTSIM, *args, angular_velocity_frame=angular_velocity_frame, **kwargs)


class BNG1Adapter(FormatAdapter):
    """BeamNG.drive motionSim (:data:`BNG1`); ``acceleration_frame`` "vehicle" (default) or
    "world"; :attr:`up_mismatches` counts packets whose up vector disagrees with the attitude."""

    def __init__(self, *args, acceleration_frame: str = "vehicle", **kwargs):
        super().__init__(BNG1, *args, acceleration_frame=acceleration_frame, **kwargs)

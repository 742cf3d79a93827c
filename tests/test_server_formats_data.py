"""Issue 16, item 3: native, OutSim and BNG1 are data descriptions (``formats.NATIVE``,
``OUTSIM``, ``BNG1``) like the game formats. The hand-written decoders they replace are kept
here, verbatim, as the independent implementation: on the same packet streams (valid motion,
every kind of bad packet, restarts and duplicates) both give the same samples, bit for bit,
the same drop reasons and the same counters."""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

from motioncue.frames import rotation_matrix
from motioncue.server.formats import BNG1, FORMATS, NATIVE, OUTSIM, FormatAdapter
from motioncue.server.packets import (LFS_TO_MC, PacketDropped, TelemetryAdapter, bng1_from_motion, encode_bng1,
                                      encode_native, encode_outsim, outsim_from_motion)

# ----------------------------------------------------------------------------- the old decoders
_NATIVE = struct.Struct("<4sHHId3d3d3d")
_OUTSIM = struct.Struct("<I3f3f3f3f3i")
_BNG1 = struct.Struct("<4s21f")


def _finite(values):
    return all(math.isfinite(v) for v in values)


class LegacyNative(TelemetryAdapter):
    name = "native"

    def _parse(self, data):
        if len(data) != 96:
            raise PacketDropped("wrong_size")
        if data[:4] != b"MCTI":
            raise PacketDropped("bad_magic")
        body = data[:-4]
        if struct.unpack("<I", data[-4:])[0] != zlib.crc32(body) & 0xFFFFFFFF:
            raise PacketDropped("bad_checksum")
        magic, version, flags, seq, t, *vals = _NATIVE.unpack(body)
        if version != 1:
            raise PacketDropped("bad_version")
        if not math.isfinite(t) or not _finite(vals[6:9]):
            raise PacketDropped("non_finite")
        return seq, t, vals[0:3], vals[3:6], None


class LegacyOutSim(TelemetryAdapter):
    name = "outsim"

    def __init__(self, *args, angular_velocity_frame="world", **kwargs):
        self.angular_velocity_frame = angular_velocity_frame
        super().__init__(*args, **kwargs)

    def _key_step_max(self):
        return max(1, int(self.restart_gap * 1e3))

    def _parse(self, data):
        if len(data) not in (64, 68):
            raise PacketDropped("wrong_size")
        time_ms, wx, wy, wz, heading, pitch, roll, ax, ay, az, *rest = _OUTSIM.unpack(data[:64])
        if not _finite((wx, wy, wz, heading, pitch, roll, ax, ay, az, *rest[:3])):
            raise PacketDropped("non_finite")
        if max(abs(heading), abs(pitch), abs(roll)) > 1e3:
            raise PacketDropped("out_of_range", "attitude")
        angles = np.array([roll, pitch, -heading])
        R = rotation_matrix(angles)
        M = LFS_TO_MC
        a_world = M @ np.array([ax, ay, az])
        f = R.T @ (a_world - np.array([0.0, 0.0, self.g]))
        w = M @ np.array([wx, wy, wz])
        if self.angular_velocity_frame == "world":
            w = R.T @ w
        return time_ms, time_ms * 1e-3, f, w, None


class LegacyBNG1(TelemetryAdapter):
    name = "bng1"
    ordered = False

    def __init__(self, *args, acceleration_frame="vehicle", **kwargs):
        self.acceleration_frame = acceleration_frame
        self.up_mismatches = 0
        super().__init__(*args, **kwargs)

    def _parse(self, data):
        if len(data) != 88:
            raise PacketDropped("wrong_size")
        magic, *v = _BNG1.unpack(data)
        if magic != b"BNG1":
            raise PacketDropped("bad_magic")
        if not _finite(v):
            raise PacketDropped("non_finite")
        acc, up = np.array(v[6:9]), np.array(v[9:12])
        roll, pitch, yaw = v[12:15]
        if max(abs(roll), abs(pitch), abs(yaw)) > 1e3:
            raise PacketDropped("out_of_range", "attitude")
        rates, accels = v[15:18], v[18:21]
        M = LFS_TO_MC
        angles = np.array([roll, pitch, -yaw])
        R = rotation_matrix(angles)
        a_mc = M @ acc
        if self.acceleration_frame == "world":
            a_mc = R.T @ a_mc
        f = a_mc - R.T @ np.array([0.0, 0.0, self.g])
        up_expected = M @ (R @ np.array([0.0, 0.0, -1.0]))
        if np.max(np.abs(up_expected - up)) > 0.05:
            self.up_mismatches += 1
        omega = np.array([rates[0], rates[1], -rates[2]])
        alpha = np.array([accels[0], accels[1], -accels[2]])
        return self._count, float("nan"), f, omega, alpha


# ----------------------------------------------------------------------------- packet streams
def _motion(rng):
    f = rng.normal(scale=3.0, size=3) + (0.0, 0.0, -9.81)
    w = rng.normal(scale=0.4, size=3)
    att = rng.normal(scale=0.2, size=3)
    return f, w, att


def _flip(data: bytes, rng) -> bytes:
    b = bytearray(data)
    i = int(rng.integers(len(b)))
    b[i] ^= 1 << int(rng.integers(8))
    return bytes(b)


def native_stream(rng, n=400):
    out, seq = [], 0
    for k in range(n):
        f, w, att = _motion(rng)
        seq += 1
        r = rng.random()
        if r < 0.05:
            seq += int(rng.integers(2000, 1 << 30))            # a jump: re-sync after 3
        elif r < 0.08:
            seq -= 1                                             # a duplicate
        data = encode_native(seq, 0.01 * k, f, w, attitude=att if r < 0.5 else None)
        r = rng.random()
        if r < 0.04:
            data = _flip(data, rng)
        elif r < 0.06:
            data = data[:-1]
        elif r < 0.08:
            data = encode_native(seq, 0.01 * k, (float("nan"), 0, 0), w)
        elif r < 0.10:
            data = encode_native(seq, 0.01 * k, f, w, attitude=(0.0, float("inf"), 0.0))
        elif r < 0.12:
            body = bytearray(data[:-4])
            body[4] = 2                                          # version 2, CRC recomputed
            data = bytes(body) + struct.pack("<I", zlib.crc32(bytes(body)) & 0xFFFFFFFF)
        elif r < 0.13:
            data = b"XXXX" + data[4:]
        elif r < 0.15:
            data = encode_native(seq, 0.01 * k, (200.0, 0, 0), w)   # past the plausibility bound
        out.append(data)
    return out


def outsim_stream(rng, n=400, frame="world"):
    out, ms = [], 1000
    for k in range(n):
        f, w, att = _motion(rng)
        ms += 10
        r = rng.random()
        if r < 0.04:
            ms += 5000                                           # a clock jump
        elif r < 0.07:
            ms -= 10                                             # a duplicate
        fields = outsim_from_motion(f, w, att, angular_velocity_frame=frame)
        data = encode_outsim(ms, **fields, outsim_id=7 if r > 0.5 else None)
        r = rng.random()
        if r < 0.03:
            data = data[:63]
        elif r < 0.06:
            data = encode_outsim(ms, **{**fields, "vel": (0.0, float("nan"), 0.0)})
        elif r < 0.08:
            data = encode_outsim(ms, **{**fields, "heading": 2e3})
        elif r < 0.10:
            data = _flip(data, rng)
        out.append(data)
    return out


def bng1_stream(rng, n=400, frame="vehicle"):
    out = []
    for _ in range(n):
        f, w, att = _motion(rng)
        fields = bng1_from_motion(f, w, att, alpha=rng.normal(size=3), acceleration_frame=frame)
        r = rng.random()
        if r < 0.1:
            fields["up"] = -np.asarray(fields["up"])            # an up vector that disagrees
        data = encode_bng1(**fields)
        r = rng.random()
        if r < 0.03:
            data = b"BNG2" + data[4:]
        elif r < 0.06:
            data = data + b"\0"
        elif r < 0.08:
            data = encode_bng1(**{**fields, "rates": (0.0, float("nan"), 0.0)})
        elif r < 0.10:
            data = encode_bng1(**{**fields, "angles": (0.0, 0.0, 5e3)})
        elif r < 0.14:
            data = _flip(data, rng)
        out.append(data)
    return out


def _run(adapter, packets):
    out = []
    for k, data in enumerate(packets):
        try:
            s = adapter.decode(data, 0.01 * k)
            out.append((s.seq, s.t, tuple(s.f), tuple(s.omega)))
        except PacketDropped as exc:
            out.append(exc.reason)
    return out


def _same(a, b):
    """Equal samples (NaN times equal) and equal drop reasons."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, str) or isinstance(y, str):
            assert x == y
            continue
        assert x[0] == y[0] and (x[1] == y[1] or (math.isnan(x[1]) and math.isnan(y[1])))
        assert x[2] == y[2] and x[3] == y[3], (x, y)


LEVER = dict(lever_arm=(0.4, -0.35, -0.6))


@pytest.mark.parametrize("kw", [{}, LEVER])
def test_native_description_decodes_like_the_hand_written_decoder(kw):
    packets = native_stream(np.random.default_rng(1))
    old, new = LegacyNative(**kw), FormatAdapter(NATIVE, **kw)
    a, b = _run(old, packets), _run(new, packets)
    _same(a, b)
    assert old.stream_restarts == new.stream_restarts > 0
    reasons = {x for x in a if isinstance(x, str)}
    assert {"bad_checksum", "wrong_size", "non_finite", "bad_version", "bad_magic", "out_of_range",
            "duplicate", "out_of_order"} <= reasons
    assert sum(not isinstance(x, str) for x in a) > 200


@pytest.mark.parametrize("frame", ["world", "vehicle"])
@pytest.mark.parametrize("kw", [{}, LEVER])
def test_outsim_description_decodes_like_the_hand_written_decoder(frame, kw):
    packets = outsim_stream(np.random.default_rng(2), frame=frame)
    old = LegacyOutSim(angular_velocity_frame=frame, **kw)
    new = FormatAdapter(OUTSIM, angular_velocity_frame=frame, **kw)
    a, b = _run(old, packets), _run(new, packets)
    _same(a, b)
    assert old.stream_restarts == new.stream_restarts > 0
    assert {"wrong_size", "non_finite", "out_of_range", "duplicate", "out_of_order"} <= {x for x in a if isinstance(x, str)}


@pytest.mark.parametrize("kw", [{}, LEVER])
def test_bng1_description_decodes_like_the_hand_written_decoder(kw):
    packets = bng1_stream(np.random.default_rng(3))
    old, new = LegacyBNG1(**kw), FormatAdapter(BNG1, **kw)
    a, b = _run(old, packets), _run(new, packets)
    _same(a, b)
    assert old.up_mismatches == new.up_mismatches > 20
    assert {"wrong_size", "bad_magic", "non_finite", "out_of_range"} <= {x for x in a if isinstance(x, str)}


def test_bng1_world_acceleration_agrees_to_rounding():
    # the description takes f = R^T (a - g) for world-axis accelerations (as OutSim always
    # did); the old BNG1 decoder computed R^T a - R^T g: the same to a few ulps
    packets = bng1_stream(np.random.default_rng(4), frame="world")
    a = _run(LegacyBNG1(acceleration_frame="world"), packets)
    b = _run(FormatAdapter(BNG1, acceleration_frame="world"), packets)
    assert [isinstance(x, str) for x in a] == [isinstance(x, str) for x in b]
    for x, y in zip(a, b):
        if isinstance(x, str):
            assert x == y
        else:
            np.testing.assert_allclose(x[2], y[2], rtol=0, atol=1e-13)
            assert x[3] == y[3]


def test_every_input_format_is_a_description():
    assert {"native", "outsim", "bng1", "forza", "codemasters", "f1", "f1_2020"} <= set(FORMATS)
    assert FORMATS["native"] is NATIVE and FORMATS["outsim"] is OUTSIM and FORMATS["bng1"] is BNG1

"""Telemetry adapters, command and control packets: hand-derived conversions, drops by reason."""

import math
import struct

import numpy as np
import pytest

from motioncue.frames import rotation_matrix
from motioncue.server.formats import BNG1Adapter, NativeAdapter, OutSimAdapter
from motioncue.server.packets import (
    BNG1_SIZE, COMMAND_SIZE, CONTROL_SIZE, NATIVE_SIZE, Control, PacketDropped, Status, bng1_from_motion, decode_command, decode_control,
    encode_bng1, encode_command, encode_control, encode_native, encode_outsim, outsim_from_motion,
)

try:  # new in the fix of issue 14; the tests below fail without it
    from motioncue.server.packets import RESYNC_PACKETS
except ImportError:
    RESYNC_PACKETS = 3

G = 9.81
U32 = 2.0**-24  # float32 unit round-off


def drop_reason(adapter, data):
    with pytest.raises(PacketDropped) as exc:
        adapter.decode(data, 0.0)
    return exc.value.reason


# ----------------------------------------------------------------------------- native
def test_native_round_trip_is_exact():
    f, w = np.array([1.25, -0.5, -9.3]), np.array([0.01, -0.2, 0.3])
    s = NativeAdapter().decode(encode_native(7, 1.5, f, w, attitude=(0.1, 0.2, 0.3)), 2.0)
    assert len(encode_native(0, 0.0, f, w)) == NATIVE_SIZE == 96
    np.testing.assert_array_equal(s.f, f)
    np.testing.assert_array_equal(s.omega, w)
    assert (s.seq, s.t, s.arrival) == (7, 1.5, 2.0)


def test_native_drops_by_reason():
    good = encode_native(1, 0.0, (0, 0, -G), (0, 0, 0))
    a = NativeAdapter()
    assert drop_reason(a, good[:-1]) == "wrong_size"
    assert drop_reason(a, b"XXXX" + good[4:]) == "bad_magic"
    corrupt = bytearray(good)
    corrupt[30] ^= 0x01
    assert drop_reason(a, bytes(corrupt)) == "bad_checksum"
    # a wrong version with a correct checksum
    body = bytearray(good[:-4])
    body[4:6] = struct.pack("<H", 9)
    import zlib
    assert drop_reason(a, bytes(body) + struct.pack("<I", zlib.crc32(bytes(body)))) == "bad_version"
    assert drop_reason(a, encode_native(2, 0.0, (math.nan, 0, -G), (0, 0, 0))) == "non_finite"
    assert drop_reason(a, encode_native(2, math.inf, (0, 0, -G), (0, 0, 0))) == "non_finite"
    assert drop_reason(a, encode_native(2, 0.0, (1e6, 0, -G), (0, 0, 0))) == "out_of_range"
    a.decode(encode_native(10, 0.1, (0, 0, -G), (0, 0, 0)), 0.0)
    assert drop_reason(a, encode_native(10, 0.1, (0, 0, -G), (0, 0, 0))) == "duplicate"
    assert drop_reason(a, encode_native(9, 0.09, (0, 0, -G), (0, 0, 0))) == "out_of_order"
    # a gap is fine
    assert a.decode(encode_native(15, 0.15, (0, 0, -G), (0, 0, 0)), 0.0).seq == 15


def _nat(seq, t):
    return encode_native(seq, t, (0, 0, -G), (0, 0, 0))


def test_native_sequence_wraps_and_sender_restart():
    a = NativeAdapter(stream_restart_gap=1.0)
    a.decode(_nat(0xFFFFFFFF, 100.0), 0.0)
    assert a.decode(_nat(0, 100.01), 0.0).seq == 0  # wrapped: newer
    # a restarted sender: sequence and time start over, far back in time; adopted at its
    # RESYNC_PACKETS-th consecutive packet, the ones before are dropped
    assert RESYNC_PACKETS == 3
    assert drop_reason(a, _nat(0xFFFF0000, 0.0)) == "out_of_order"
    assert drop_reason(a, _nat(0xFFFF0001, 0.01)) == "out_of_order"
    assert a.decode(_nat(0xFFFF0002, 0.02), 0.0).t == 0.02
    assert a.stream_restarts == 1


def test_native_nan_attitude_is_dropped_even_with_the_flag_clear():
    # docs: "non_finite (any NaN/inf field, including unused ones)"; the flag only says
    # whether the attitude is meaningful
    body = bytearray(encode_native(1, 0.0, (0, 0, -G), (0, 0, 0))[:-4])
    assert struct.unpack("<H", body[6:8])[0] == 0  # attitude flag clear
    import zlib
    for bad in (math.nan, math.inf):
        b = bytearray(body)
        b[68:76] = struct.pack("<d", bad)
        data = bytes(b) + struct.pack("<I", zlib.crc32(bytes(b)))
        assert drop_reason(NativeAdapter(), data) == "non_finite"


def test_one_spoofed_packet_far_ahead_does_not_lock_out_the_stream():
    # issue 14: one packet 2^30 ahead made every later real packet "out_of_order"
    a = NativeAdapter()
    accepted = 0
    for k in range(500):
        if k == 10:
            assert drop_reason(a, _nat(k + 2**30, k * 0.01)) == "out_of_order"
        try:
            a.decode(_nat(k, k * 0.01), 0.0)
            accepted += 1
        except PacketDropped:
            pass
    assert accepted == 500 and a.stream_restarts == 0


def test_a_spoofed_burst_ahead_is_undone_by_the_real_stream():
    # a burst of RESYNC_PACKETS consistent packets far ahead takes the stream over, but the
    # real stream, still coming, takes it back after RESYNC_PACKETS of its own packets
    a = NativeAdapter()
    for k in range(10):
        a.decode(_nat(k, k * 0.01), 0.0)
    for j in range(RESYNC_PACKETS):
        try:
            a.decode(_nat(2**30 + j, 10.0 + 0.01 * j), 0.0)
        except PacketDropped:
            pass
    got = []
    for k in range(10, 30):
        try:
            got.append(a.decode(_nat(k, k * 0.01), 0.0).seq)
        except PacketDropped:
            pass
    assert got == list(range(10 + RESYNC_PACKETS - 1, 30))


@pytest.mark.parametrize("back", [True, False])
def test_game_restart_with_the_clock_continuing_resyncs(back):
    # sequence back to 0 (or jumping ahead) while the sender clock goes on: re-synchronised
    # at the RESYNC_PACKETS-th packet of the new numbering, not locked out
    a = NativeAdapter()
    for k in range(1000, 1100):
        a.decode(_nat(k, k * 0.01), 0.0)
    first = 0 if back else 10**6
    got = []
    for j in range(20):
        try:
            got.append(a.decode(_nat(first + j, 11.0 + 0.01 * j), 0.0).seq)
        except PacketDropped as exc:
            assert exc.reason == "out_of_order"
    assert got == [first + j for j in range(RESYNC_PACKETS - 1, 20)]
    assert a.stream_restarts == 1


def test_outsim_clock_jump_far_ahead_is_harmless():
    # OutSim orders by its Time [ms]: one packet 0.5 s ahead must not drop the real stream
    a = OutSimAdapter()
    kw = outsim_from_motion((0, 0, -G), (0, 0, 0), (0, 0, 0))
    got = 0
    for k in range(1, 200):
        if k == 50:
            assert drop_reason(a, encode_outsim(k * 10 + 500_000, **kw)) == "out_of_order"
        a.decode(encode_outsim(k * 10, **kw), 0.0)
        got += 1
    assert got == 199


def test_lever_arm_centripetal_and_tangential_terms():
    # steady yaw rate r, eye 1 m ahead of the reference point: omega x (omega x r) = (-r^2, 0, 0)
    r = 0.5
    a = NativeAdapter(lever_arm=(1.0, 0.0, 0.0))
    s = a.decode(encode_native(0, 0.0, (0, 0, -G), (0, 0, r)), 0.0)
    np.testing.assert_allclose(s.f, [-r * r, 0.0, -G], atol=1e-15)
    # yaw acceleration alpha from the differenced rates: alpha x r = (0, alpha, 0)
    alpha, dt = 2.0, 0.01
    s = a.decode(encode_native(1, dt, (0, 0, -G), (0, 0, r + alpha * dt)), 0.0)
    w = r + alpha * dt
    np.testing.assert_allclose(s.f, [-w * w, alpha, -G], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s.omega, [0, 0, w], atol=0)


# ----------------------------------------------------------------------------- OutSim
def outsim(time_ms=0, ang_vel=(0, 0, 0), heading=0.0, pitch=0.0, roll=0.0, accel=(0, 0, 0), **kw):
    return encode_outsim(time_ms, ang_vel, heading, pitch, roll, accel, **kw)


def test_outsim_car_at_rest_feels_gravity_down():
    s = OutSimAdapter().decode(outsim(), 0.0)
    np.testing.assert_allclose(s.f, [0.0, 0.0, -G], atol=1e-12)
    np.testing.assert_allclose(s.omega, 0.0, atol=0)


def test_outsim_forward_acceleration_for_any_heading():
    # heading h rotates the car's forward axis (LFS +Y at h = 0) anticlockwise about Z-up
    a = 3.0
    for h in (0.0, 0.7, math.pi / 2, -2.5):
        fwd = (-math.sin(h), math.cos(h), 0.0)
        s = OutSimAdapter().decode(outsim(heading=h, accel=[a * c for c in fwd]), 0.0)
        np.testing.assert_allclose(s.f, [a, 0.0, -G], atol=1e-6)


def test_outsim_steady_right_turn():
    # heading 0, speed v, turning right (clockwise seen from above) at r: the acceleration
    # points to the car's right (+X), the angular velocity along -Z (down)
    v, r = 20.0, 0.3
    s = OutSimAdapter().decode(outsim(ang_vel=(0, 0, -r), accel=(v * r, 0, 0)), 0.0)
    np.testing.assert_allclose(s.f, [0.0, v * r, -G], atol=1e-6)
    np.testing.assert_allclose(s.omega, [0.0, 0.0, r], atol=1e-7)
    assert s.f[1] > 0 and s.omega[2] > 0


def test_outsim_nose_up_at_rest_is_felt_as_forward_specific_force():
    th = 0.2  # LFS pitch anticlockwise from right: nose up
    s = OutSimAdapter().decode(outsim(pitch=th), 0.0)
    np.testing.assert_allclose(s.f, [G * math.sin(th), 0.0, -G * math.cos(th)], atol=1e-6)


def test_outsim_sizes_id_and_drops():
    a = OutSimAdapter()
    assert len(outsim()) == 64 and len(outsim(outsim_id=3)) == 68
    a.decode(outsim(time_ms=10, outsim_id=3), 0.0)
    assert drop_reason(a, outsim(time_ms=20)[:63]) == "wrong_size"
    assert drop_reason(a, outsim(time_ms=20, accel=(math.nan, 0, 0))) == "non_finite"
    assert drop_reason(a, outsim(time_ms=20, accel=(1e5, 0, 0))) == "out_of_range"
    assert drop_reason(a, outsim(time_ms=10)) == "duplicate"
    assert drop_reason(a, outsim(time_ms=5)) == "out_of_order"


def test_outsim_vehicle_frame_angular_velocity_option():
    s = OutSimAdapter(angular_velocity_frame="vehicle").decode(outsim(heading=1.0, ang_vel=(0.1, 0.2, 0.3)), 0.0)
    np.testing.assert_allclose(s.omega, [0.2, 0.1, -0.3], rtol=1e-6)


# ----------------------------------------------------------------------------- BNG1
def bng1(acc=(0, 0, 0), up=(0, 0, 1), angles=(0, 0, 0), rates=(0, 0, 0), accels=(0, 0, 0), **kw):
    return encode_bng1((0, 0, 0), (0, 0, 0), acc, up, angles, rates, accels, **kw)


def test_bng1_rest_forward_and_right_turn():
    assert len(bng1()) == BNG1_SIZE == 88
    a = BNG1Adapter()
    np.testing.assert_allclose(a.decode(bng1(), 0.0).f, [0, 0, -G], atol=1e-12)
    np.testing.assert_allclose(a.decode(bng1(acc=(0, 2.0, 0)), 0.0).f, [2.0, 0, -G], atol=1e-12)
    v, r = 15.0, 0.4
    s = a.decode(bng1(acc=(v * r, 0, 0), rates=(0, 0, -r)), 0.0)
    np.testing.assert_allclose(s.f, [0, v * r, -G], atol=1e-6)
    np.testing.assert_allclose(s.omega, [0, 0, r], atol=1e-7)
    assert a.up_mismatches == 0


def test_bng1_roll_at_rest_and_up_vector_check():
    # right side down by phi: gravity in the vehicle frame pulls to the right, f_y = -g sin(phi)
    # ... specific force f = -g_body: (0, -g sin(phi), -g cos(phi)) with z down
    phi = 0.1
    up = (math.sin(phi), 0.0, math.cos(phi))  # the car's up axis leans to the right (+X)
    a = BNG1Adapter()
    s = a.decode(bng1(up=up, angles=(phi, 0, 0)), 0.0)
    np.testing.assert_allclose(s.f, [0.0, -G * math.sin(phi), -G * math.cos(phi)], atol=1e-6)
    assert a.up_mismatches == 0
    a.decode(bng1(up=(0, 0, 1), angles=(0.5, 0, 0)), 0.0)  # inconsistent: counted, still used
    assert a.up_mismatches == 1


def test_bng1_packet_angular_acceleration_feeds_the_lever_arm():
    # yaw acceleration alpha about down, eye 1 m ahead: alpha x r = (0, alpha, 0)
    s = BNG1Adapter(lever_arm=(1.0, 0, 0)).decode(bng1(accels=(0, 0, -2.0)), 0.0)
    np.testing.assert_allclose(s.f, [0.0, 2.0, -G], atol=1e-6)


def test_bng1_drops():
    a = BNG1Adapter()
    assert drop_reason(a, bng1()[:80]) == "wrong_size"
    assert drop_reason(a, bng1(magic=b"BNG2")) == "bad_magic"
    assert drop_reason(a, bng1(acc=(0, math.inf, 0))) == "non_finite"
    assert drop_reason(a, bng1(rates=(100.0, 0, 0))) == "out_of_range"


# ----------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("fmt", ["outsim", "outsim_vehicle", "bng1", "bng1_world"])
def test_motion_round_trip_within_float32(fmt):
    rng = np.random.default_rng(3)
    for _ in range(50):
        att = rng.uniform(-0.3, 0.3, 3) * (1, 1, 10)
        f = rng.normal(0, 3, 3) + (0, 0, -G)
        w = rng.normal(0, 0.5, 3)
        if fmt.startswith("outsim"):
            frame = "vehicle" if fmt.endswith("vehicle") else "world"
            data = encode_outsim(1, **outsim_from_motion(f, w, att, angular_velocity_frame=frame))
            s = OutSimAdapter(angular_velocity_frame=frame).decode(data, 0.0)
            a_world = rotation_matrix(att) @ f + (0, 0, G)
            bound_f = U32 * (np.linalg.norm(a_world) + np.abs(att).sum() * np.linalg.norm(f)) * 1.01
        else:
            frame = "world" if fmt.endswith("world") else "vehicle"
            data = encode_bng1(**bng1_from_motion(f, w, att, acceleration_frame=frame))
            s = BNG1Adapter(acceleration_frame=frame).decode(data, 0.0)
            a_body = f + rotation_matrix(att).T @ (0, 0, G)
            bound_f = U32 * (np.linalg.norm(a_body) * (1 + (frame == "world") * 2 * np.abs(att).sum())
                             + np.abs(att).sum() * G) * 1.01
        assert np.max(np.abs(s.f - f)) <= bound_f + 1e-12
        np.testing.assert_allclose(s.omega, w, rtol=0, atol=U32 * np.linalg.norm(w) * (2 + 2 * np.abs(att).sum()))


# ----------------------------------------------------------------------------- out, control
def test_command_packet_round_trip_and_checksum():
    legs, pose = np.linspace(1.3, 1.9, 6), np.array([0.01, -0.02, 0.03, 0.001, -0.002, 0.003])
    data = encode_command(41, Status.RUNNING | Status.LIMITED, 17, 12.5, legs, pose)
    assert len(data) == COMMAND_SIZE == 128
    p = decode_command(data)
    assert (p.seq, p.input_seq, p.t) == (41, 17, 12.5)
    assert p.status == Status.RUNNING | Status.LIMITED
    np.testing.assert_array_equal(p.legs, legs)
    np.testing.assert_array_equal(p.pose, pose)
    bad = bytearray(data)
    bad[50] ^= 0x10
    with pytest.raises(PacketDropped):
        decode_command(bytes(bad))


def test_status_bits_are_distinct_powers_of_two():
    values = [int(s) for s in Status]
    assert len(set(values)) == len(values)
    assert all(v & (v - 1) == 0 for v in values)


def test_control_packets():
    for c in Control:
        data = encode_control(c, seq=5)
        assert len(data) == CONTROL_SIZE == 16
        assert decode_control(data) is c
    with pytest.raises(PacketDropped):
        decode_control(encode_control(Control.ESTOP)[:-1] + b"\x00")


def test_signed_control_packet_layout_and_hmac():
    # the documented layout, built here independently: <4sHHIIQ then HMAC-SHA256 of bytes 0-23
    import hashlib
    import hmac

    from motioncue.server.packets import CONTROL_SIGNED_SIZE, parse_control

    key = "k3y-token"
    data = encode_control(Control.RESET, seq=7, key=key, nonce_ns=1_700_000_000_123_456_789)
    body = struct.pack("<4sHHIIQ", b"MCCT", 2, 4, 7, 0, 1_700_000_000_123_456_789)
    assert data == body + hmac.new(key.encode(), body, hashlib.sha256).digest()
    assert len(data) == CONTROL_SIGNED_SIZE == 56
    p = parse_control(data, key)
    assert (p.command, p.seq, p.nonce_ns, p.signed) == (Control.RESET, 7, 1_700_000_000_123_456_789, True)
    assert not parse_control(encode_control(Control.ESTOP)).signed
    for bad_key in (None, "other", key + "x"):
        with pytest.raises(PacketDropped) as exc:
            parse_control(data, bad_key)
        assert exc.value.reason == "bad_signature"
    for i in (0, 6, 12, 23, 40):  # any flipped bit breaks the HMAC
        b = bytearray(data)
        b[i] ^= 0x10
        with pytest.raises(PacketDropped) as exc:
            parse_control(bytes(b), key)
        assert exc.value.reason == "bad_signature"
    with pytest.raises(PacketDropped) as exc:
        parse_control(data[:-1], key)
    assert exc.value.reason == "wrong_size"


def test_signed_control_nonces_are_unique_and_near_the_clock():
    import time as _time

    from motioncue.server.packets import parse_control

    t0 = _time.time_ns()
    nonces = [parse_control(encode_control(Control.STOP, key="k" * 20), "k" * 20).nonce_ns
              for _ in range(2000)]
    assert all(b > a for a, b in zip(nonces, nonces[1:]))   # strictly increasing
    assert t0 <= nonces[0] and nonces[-1] - _time.time_ns() < 10**9

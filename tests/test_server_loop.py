"""The server over real UDP sockets on 127.0.0.1: equality with simulate() in every format,
watchdog washout, ramps and e-stop through the control socket and HTTP, fuzzing, replay.

Every wait is bounded; the 20 s fuzz run is marked ``slow`` (it still runs in ``make test``).
"""

import argparse
import json
import socket
import threading
import time
import urllib.request

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.platform import StewartPlatform
from motioncue.server.config import ServerConfig
from motioncue.server.loop import MotionServer
from motioncue.server.packets import DROP_REASONS, Control, Status, encode_control, encode_native
from motioncue.server.testing import CommandReceiver, PacedSender, float32_leg_bound, scenario_packets
from motioncue.simulation import simulate

import server_helpers

DT = 0.01
START = 250  # slalom's weave starts at 2.5 s


_PROTOTYPES = {}


def make_mca(name, platform):
    """A fresh MCA; built (and tuned, for the filters) once, then copied."""
    import copy

    from motioncue import cueing

    if name not in _PROTOTYPES:
        _PROTOTYPES[name] = cueing.make(name, platform=platform, dt=DT)
    return copy.deepcopy(_PROTOTYPES[name])


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def Slice(n):  # noqa: N802  (reads as the scenario it stands for)
    """Samples START:START+n of the slalom, re-timed to start at 0."""
    return server_helpers.Slice(START, n)


def server_config(rx_port, **kw):
    return server_helpers.server_config(rx_port, **server_helpers.merged(
        {"mode": "lockstep", "safety": {"watchdog_timeout": 2.0, "fade_in": False}}, kw))


def has(status, flag):
    return lambda pkts: any(p.status & flag for p in pkts)


def http(server, method, path):
    host, port = server.http_address
    # a state change needs the session token and a JSON body (docs/server.md, "Threat model")
    headers = {"Authorization": f"Bearer {server.auth.token}", "Content-Type": "application/json"}
    req = urllib.request.Request(f"http://{host}:{port}{path}", method=method,
                                 data=b"{}" if method == "POST" else None, headers=headers)
    with urllib.request.urlopen(req, timeout=2.0) as r:
        return r.status, json.loads(r.read())


def play(fmt, mca, platform, n, rx=None, **cfg):
    """Run a server, play n slalom samples at 100 Hz in ``fmt``; return the cueing packets."""
    own = rx is None
    rx = rx or CommandReceiver()
    server = MotionServer(server_config(rx.port, input={"format": fmt, "port": 0}, **cfg), platform=platform,
                          mca=mca)
    try:
        server.start()
        assert rx.wait_for(has(None, Status.WAITING), 10.0), "the start ramp did not finish"
        tx = PacedSender(server.input_address, 100.0)
        tx.send(scenario_packets(Slice(n), fmt))
        tx.close()
        # n cued commands, and every packet fed (realtime cues the newest sample per tick)
        running = lambda pkts: (sum(1 for p in pkts if p.status & Status.RUNNING) >= n  # noqa: E731
                                and server.snapshot()["counters"]["packets"] >= n)
        # a bounded wait, generous because a loaded CI machine runs the ticks late
        assert rx.wait_for(running, 20.0), "not every packet produced a command"
        snap = server.snapshot()
    finally:
        server.close()
        if own:
            rx.close()
    cue = [p for p in rx.snapshot() if p.status & Status.RUNNING]
    return cue, snap


def reference_legs(mca_name, platform, n):
    res = simulate(Slice(n), make_mca(mca_name, platform), platform)
    return np.asarray(platform.leg_lengths(res.series["cmd_pose"])), res.series["cmd_pose"]


# ------------------------------------------------------------------ equality with simulate()
@pytest.mark.parametrize("name, n", [("null", 100), ("direct", 150), ("classical", 200)])
def test_native_float64_commands_equal_simulate(platform, name, n):
    cue, snap = play("native", make_mca(name, platform), platform, n)
    assert len(cue) == n and [p.input_seq for p in cue] == list(range(n))
    assert not any(p.status & Status.LIMITED for p in cue)
    legs, pose = reference_legs(name, platform, n)
    np.testing.assert_allclose(np.array([p.legs for p in cue]), legs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([p.pose for p in cue]), pose, rtol=0, atol=1e-9)
    assert snap["counters"]["dropped_total"] == 0


_BOUNDS = {}


@pytest.mark.parametrize("fmt", ["outsim", "bng1"])
@pytest.mark.parametrize("name, n", [("direct", 150), ("classical", 200)])
def test_float32_formats_within_the_derived_bound(platform, fmt, name, n):
    """OutSim and BNG1 carry float32 fields: each arrives as x (1 + d), |d| <= 2^-24. The
    conversion turns that into a per-sample input error eps_f, eps_omega
    (testing.float32_input_error: |df| <= u (|a| + sum|angles| |f or g|)), and the closed loop
    propagates it to the legs by at most sum_c gain_c eps_c, the l1 norms of the impulse
    responses from each input channel to the legs over the run (testing.input_to_leg_gain),
    times 2 for the linearisation. The observed difference must stay below that bound."""
    cue, _ = play(fmt, make_mca(name, platform), platform, n)
    assert len(cue) == n and not any(p.status & Status.LIMITED for p in cue)
    legs, _ = reference_legs(name, platform, n)
    err = float(np.max(np.abs(np.array([p.legs for p in cue]) - legs)))
    key = (fmt, name)
    if key not in _BOUNDS:
        _BOUNDS[key] = float32_leg_bound(fmt, lambda: make_mca(name, platform), platform, Slice(n))
    bound = _BOUNDS[key]["bound_m"]
    print(f"{fmt}/{name}: max |legs - simulate| = {err:.3g} m <= bound {bound:.3g} m ({_BOUNDS[key]})")
    assert err <= bound
    assert bound < 1e-5  # the bound is far below the motion itself (centimetres)
    assert err > 0.0     # float32 is visible: the comparison is not trivially exact


# ------------------------------------------------------------------ watchdog washout
def test_stopping_the_sender_washes_out_within_the_configured_time(platform):
    rx = CommandReceiver()
    timeout, washout = 0.1, 1.5
    cfg = server_config(rx.port, mode="realtime", safety={"watchdog_timeout": timeout, "washout_time": washout})
    server = MotionServer(cfg, platform=platform, mca=make_mca("direct", platform))
    try:
        server.start()
        assert rx.wait_for(has(None, Status.WAITING), 10.0)
        tx = PacedSender(server.input_address, 100.0)
        tx.send(scenario_packets(Slice(120), "native"))
        tx.close()
        waiting_again = lambda pk: any(p.status & Status.WAITING and p.status & Status.STALE  # noqa: E731
                                       and p.seq > last_running(pk) for p in pk)
        assert rx.wait_for(waiting_again, timeout + washout + 3.0)
    finally:
        server.close()
        rx.close()
    pk = rx.snapshot()
    k_run = last_running(pk)
    k_wait = next(p.seq for p in pk if p.seq > k_run and p.status & Status.WAITING)
    by_seq = {p.seq: p for p in pk}
    assert sorted(by_seq) == list(range(pk[0].seq, pk[-1].seq + 1)), "lost command packets"
    t_run, t_wait = by_seq[k_run].t, by_seq[k_wait].t
    info = (f"washout took {t_wait - t_run:.3f} s, planned {server.pipeline.last_washout_duration:.3f} s, "
            f"overruns {server.status.overruns}")
    # in ticks (the set-point stream) and in server time, allowing for slots a stalled
    # machine made the loop skip (counted as overruns)
    assert (k_wait - k_run) * DT <= timeout + washout + 3 * DT, info
    assert t_wait - t_run <= timeout + washout + (3 + server.status.overruns) * DT, info
    np.testing.assert_array_equal(by_seq[k_wait].legs, platform.leg_lengths(np.zeros(6)))
    legs = np.array([by_seq[k].legs for k in range(k_run - 5, k_wait + 1)])
    moved = np.max(np.abs(legs[0] - legs[-1]))
    assert moved > 5e-3  # it really washed out from somewhere
    # the legs' physical speed limit, per tick of the stream the controller receives
    v_max = platform.limits.leg_velocity_max
    assert np.max(np.abs(np.diff(legs, axis=0))) <= v_max * DT
    assert np.max(np.abs(np.diff(legs, n=2, axis=0))) <= platform.limits.leg_acceleration_max * DT**2


def test_spin_wait_still_receives_every_packet_and_restores_the_switch_interval(platform):
    """wait = "spin": the tick thread never sleeps (and holds the GIL while it spins); the
    receiver thread must still queue every datagram, and the interpreter setting comes back."""
    import sys

    before = sys.getswitchinterval()
    n = 150
    cue, snap = play("native", make_mca("classical", platform), platform, n, mode="realtime",
                     wait="spin")
    assert sys.getswitchinterval() == before
    assert len(cue) >= n
    # every datagram reached the pipeline (realtime mode cues the newest per tick, so not every
    # sequence number appears as a command's input) and the cueing followed the stream to its end
    assert snap["counters"]["packets"] == snap["counters"]["accepted"] == n
    assert snap["counters"]["dropped_total"] == 0
    assert max(p.input_seq for p in cue) == n - 1


def last_running(pk):
    seqs = [p.seq for p in pk if p.status & Status.RUNNING]
    return max(seqs) if seqs else 10**9


# ------------------------------------------------------------------ ramps, e-stop, HTTP
def test_ramps_estop_and_http_control(platform):
    rx = CommandReceiver()
    # default ramp fractions and minimum time; a quicker park after the e-stop
    cfg = ServerConfig.from_dict({
        "mca": "null", "mode": "realtime", "input": {"port": 0}, "output": {"port": rx.port},
        "control": {"port": 0}, "status": {"http_port": 0, "log_interval": 0.0},
        "safety": {"estop_park_velocity_fraction": 0.5, "min_ramp_time": 1.0}})
    server = MotionServer(cfg, platform=platform, mca=make_mca("direct", platform))
    ctl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stop_send = threading.Event()
    try:
        server.start()
        assert rx.wait_for(has(None, Status.WAITING), 10.0)
        tx = PacedSender(server.input_address, 100.0)
        sender = threading.Thread(target=tx.send, args=(scenario_packets(Slice(400), "native"), stop_send))
        sender.start()
        assert rx.wait_for(lambda pk: sum(p.status & Status.RUNNING > 0 for p in pk) > 100, 5.0)
        ctl.sendto(encode_control(Control.ESTOP), server.control_address)
        assert rx.wait_for(lambda pk: pk[-1].status & Status.PARKED, 10.0)
        stop_send.set()
        sender.join()
        tx.close()
        code, snap = http(server, "GET", "/status")
        assert code == 200 and snap["estop_latched"] and snap["phase"] == "parked"
        assert snap["counters"]["estops"] == 1 and snap["latency_s"]["n"] > 50
        assert http(server, "POST", "/start")[0] == 202  # ignored: the e-stop is latched
        time.sleep(0.1)
        assert server.snapshot()["phase"] == "parked"
        http(server, "POST", "/reset")
        http(server, "POST", "/start")
        assert rx.wait_for(lambda pk: pk[-1].status & Status.WAITING, 10.0)
        http(server, "POST", "/shutdown")
        assert server.join(15.0), "shutdown did not park and end the server"
    finally:
        stop_send.set()
        ctl.close()
        server.close()
        rx.close()
    pk = rx.snapshot()
    seqs = [p.seq for p in pk]
    assert seqs == list(range(seqs[0], seqs[-1] + 1))
    legs = np.array([p.legs for p in pk])
    park = np.full(6, server.pipeline.park_legs[0])
    np.testing.assert_allclose(legs[0], park, atol=1e-12)
    np.testing.assert_array_equal(legs[-1], park)
    assert pk[-1].status & Status.PARKED and not pk[-1].status & Status.ESTOP
    lim = platform.limits
    assert np.max(np.abs(np.diff(legs, axis=0))) <= lim.leg_velocity_max * DT
    assert np.max(np.abs(np.diff(legs, n=2, axis=0))) <= lim.leg_acceleration_max * DT**2
    flags = [p.status for p in pk]
    # the ramps (start, park after e-stop, start, stop) never needed the limiter
    ramping = [p for p in pk if p.status & Status.RAMPING]
    assert len(ramping) > 300 and not any(p.status & Status.LIMITED for p in ramping)
    assert any(f & Status.ESTOP for f in flags) and any(f & Status.STOPPING for f in flags)


# ------------------------------------------------------------------ replay through the CLI entry
def test_serve_cli_records_and_replay_check(tmp_path, platform):
    from motioncue.server import add_replay_arguments, add_serve_arguments, run_replay, run_serve

    rx = CommandReceiver()
    port = free_udp_port()
    conf = tmp_path / "serve.toml"
    conf.write_text(f'mca = "direct"\nmode = "realtime"\n[input]\nport = {port}\n[output]\nport = {rx.port}\n'
                    '[control]\nport = 0\n[status]\nhttp = false\nlog_interval = 0.0\n'
                    '[safety]\nmin_ramp_time = 0.5\nramp_velocity_fraction = 1.0\n'
                    'ramp_acceleration_fraction = 1.0\n')
    rec = tmp_path / "run.npz"
    p = argparse.ArgumentParser()
    add_serve_arguments(p)
    args = p.parse_args(["--config", str(conf), "--record", str(rec), "--duration", "4.0",
                         "--log-level", "WARNING"])
    sender = threading.Thread(target=_send_when_listening, args=(rx, port), daemon=True)
    sender.start()
    assert run_serve(args) == 0
    sender.join(5.0)
    rx.close()
    q = argparse.ArgumentParser()
    add_replay_arguments(q)
    assert run_replay(q.parse_args([str(rec), "--check"])) == 0
    # a recording whose commands were altered must fail the check
    data = dict(np.load(rec))
    data["out_legs"] = data["out_legs"] + 1e-9 * (np.arange(len(data["out_legs"]))[:, None] == 300)
    bad = tmp_path / "bad.npz"
    np.savez(bad, **data)
    assert run_replay(q.parse_args([str(bad), "--check"])) == 1
    pk = rx.snapshot()
    assert any(p.status & Status.RUNNING for p in pk) and pk[-1].status & Status.PARKED


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _send_when_listening(rx, port):
    if rx.wait_for(has(None, Status.WAITING), 10.0):
        tx = PacedSender(("127.0.0.1", port), 100.0)
        tx.send(scenario_packets(Slice(100), "native"))
        tx.close()


# ------------------------------------------------------------------ fuzzing
def _fuzz_packets(rng, seq, last_valid):
    """One bad packet and the drop reason the server must count for it."""
    kind = rng.integers(9)
    good = encode_native(seq, seq * DT, (0.1, 0.0, -9.81), (0.0, 0.0, 0.01))
    if kind == 0:
        n = int(rng.integers(0, 200))
        n = n + 1 if n == len(good) else n
        return rng.bytes(n), "wrong_size"
    if kind == 1:
        return good[: int(rng.integers(1, len(good)))], "wrong_size"
    if kind == 2:
        return b"JUNK" + rng.bytes(len(good) - 4), "bad_magic"
    if kind == 3:
        b = bytearray(good)
        b[int(rng.integers(4, len(good) - 4))] ^= 1 << int(rng.integers(8))
        return bytes(b), "bad_checksum"
    if kind == 4:
        import struct
        import zlib
        body = bytearray(good[:-4])
        body[4:6] = struct.pack("<H", int(rng.integers(2, 60000)))
        return bytes(body) + struct.pack("<I", zlib.crc32(bytes(body))), "bad_version"
    if kind == 5:
        vals = [np.nan if rng.random() < 0.5 else 0.0 for _ in range(3)]
        vals[int(rng.integers(3))] = np.nan
        return encode_native(seq, seq * DT, vals, (0.0, 0.0, 0.0)), "non_finite"
    if kind == 6:
        return encode_native(seq, seq * DT, (0.0, 1e9, -9.81), (0.0, 0.0, 0.0)), "out_of_range"
    if kind == 7:
        return last_valid, "duplicate"
    return encode_native(seq - 9, (seq - 9) * DT, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0)), "out_of_order"


#: Length of the fuzz run [s]: about 2000 bad packets of 8 kinds, enough for every reason to
#: occur many times; the counting is a mechanism, so a longer run checks nothing more.
FUZZ_SECONDS = 20.0


@pytest.mark.slow
def test_fuzz_every_bad_packet_counted(platform):
    rx = CommandReceiver()
    cfg = server_config(rx.port, mode="realtime", safety={"watchdog_timeout": 1.0})
    server = MotionServer(cfg, platform=platform, mca=make_mca("classical", platform))
    rng = np.random.default_rng(2024)
    expected = {}
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        server.start()
        assert rx.wait_for(has(None, Status.WAITING), 10.0)
        sc = scenarios.get("slalom")
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < FUZZ_SECONDS:
            seq = 2 * k + 2  # valid packets use even sequence numbers, bad "new" ones odd
            i = START + k % 1500
            valid = encode_native(seq, seq * DT, sc.f[i], sc.omega[i])
            tx.sendto(valid, server.input_address)
            for _ in range(int(rng.integers(0, 3))):
                data, reason = _fuzz_packets(rng, seq + 1, valid)
                tx.sendto(data, server.input_address)
                expected[reason] = expected.get(reason, 0) + 1
            k += 1
            rem = t0 + k * DT - time.monotonic()
            if rem > 0:
                time.sleep(rem)
            else:
                # this sender was descheduled: go on from now instead of catching up, so it
                # never sends a burst of more than one slot's datagrams (a burst of 17 by one
                # slot is dropped as overflow without any server overrun, seen once under load)
                t0 = time.monotonic() - k * DT
        time.sleep(0.3)
        assert server._thread.is_alive()
        code, snap = http(server, "GET", "/status")
    finally:
        tx.close()
        server.close()
        rx.close()
    c = snap["counters"]
    assert code == 200 and snap["phase"] == "running" and c["washouts"] == 0
    # every datagram is accounted for: accepted, dropped for its reason, or (only after a
    # stall long enough to skip slots, when more than MAX_FEED_PER_TICK arrived by one slot)
    # dropped unread as overflow, newest first
    overflow = c["dropped"]["overflow"]
    assert c["packets"] == k + sum(expected.values())
    assert all(c["dropped"][r] <= expected.get(r, 0) for r in DROP_REASONS)
    assert k - overflow <= c["accepted"] <= k
    assert c["accepted"] + sum(c["dropped"].values()) == c["packets"]
    if server.status.overruns == 0:
        assert overflow == 0 and c["accepted"] == k
        assert c["dropped"] == {r: expected.get(r, 0) for r in c["dropped"]}
    assert sum(expected.values()) > 0.75 * FUZZ_SECONDS / DT and set(expected) == set(DROP_REASONS)
    pk = rx.snapshot()
    # commands kept flowing: every slot sent, but for those a loaded machine made the loop skip
    assert len(pk) + server.status.overruns > 0.9 * FUZZ_SECONDS / DT

"""Priorities in the server's loop, over real UDP sockets on 127.0.0.1 (issue 14, items 1, 5, 6, 13).

* a flood of valid telemetry (one local process sending as fast as it can) does not delay an
  e-stop or a stop: the ESTOP / STOPPING command is on the wire within 2 ticks of the request,
  counted in the server's own tick sequence, and the realtime loop skips no slot;
* lockstep at 300 Hz and 1 kHz input is paced: the commands' slot times are at least one
  period apart, no more commands per second of wall time than ``rate_hz``, every leg within
  the limiter's real-time speed limit, and a washout takes its wall time;
* the command socket is bound to the output's interface (loopback here), not 0.0.0.0.

Every wait is bounded; the senders stop by themselves.
"""

import multiprocessing as mp
import os
import socket
import threading
import time

import numpy as np
import pytest

from motioncue.platform import StewartPlatform
from motioncue.server.loop import MotionServer
from motioncue.server.packets import Control, Status, encode_control
from motioncue.server.testing import CommandReceiver, scenario_packets

from server_helpers import Slice, merged, server_config

DT = 0.01


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


#: SCHED_FIFO priority for the server's tick thread where allowed (root): the tests measure the
#: loop's mechanism, not how the shared machine schedules a normal process; only the tick thread
#: gets it (what ``realtime_priority`` gives a real installation), the senders do not
PRIORITY = 50 if hasattr(os, "geteuid") and os.geteuid() == 0 else None


def start(server):
    """``server.start()``, with the tick thread on SCHED_FIFO where allowed."""
    def run():
        if PRIORITY is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
            except OSError:
                pass
        server.run()

    server._thread = threading.Thread(target=run, name="test-tick", daemon=True)
    server._thread.start()


def config(rx_port, **kw):
    return server_config(rx_port, **merged(
        {"mode": "realtime", "status": {"http": False}, "safety": {"watchdog_timeout": 0.5}}, kw))


def _flood(address, stop, counter, max_seconds=20.0):
    """Valid native packets (rising sequence, rising sender clock), as fast as one process
    can, until ``stop`` is set (at most ``max_seconds``)."""
    from motioncue.server.packets import encode_native

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    end, seq = time.monotonic() + max_seconds, 1
    while not stop.is_set() and time.monotonic() < end:
        for _ in range(50):
            try:
                s.sendto(encode_native(seq, 1e-5 * seq, (0.2, 0.0, -9.81), (0.0, 0.0, 0.01)), address)
            except OSError:  # a full loopback queue
                pass
            seq += 1
        counter.value = seq - 1
    s.close()


class Flood:
    """A flooding process for the duration of a ``with`` block."""

    def __init__(self, address):
        ctx = mp.get_context("spawn")
        self.stop, self.sent = ctx.Event(), ctx.Value("q", 0)
        self.proc = ctx.Process(target=_flood, args=(address, self.stop, self.sent), daemon=True)

    def __enter__(self):
        self.proc.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.proc.join(10.0)
        if self.proc.is_alive():
            self.proc.terminate()


def _wait_running(server, rx, timeout=20.0):
    assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), timeout), "no start ramp"
    end = time.monotonic() + timeout
    while server.pipeline.phase.value != "running" and time.monotonic() < end:
        time.sleep(0.01)
    assert server.pipeline.phase.value == "running", server.pipeline.phase


def _first_with(pk, flag):
    return next((p.seq for p in pk if p.status & flag), None)


@pytest.mark.parametrize("via", ["request", "udp"])
def test_estop_under_a_telemetry_flood_is_sent_within_two_ticks(platform, via):
    rx = CommandReceiver()
    server = MotionServer(config(rx.port), platform=platform)
    ctl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        start(server)
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
        with Flood(server.input_address) as flood:
            _wait_running(server, rx)
            time.sleep(1.0)                       # the flood is on, the MCA cues it
            sent_before = flood.sent.value
            overruns_before = server.status.overruns
            # the next tick to start has seq = ticks (the counter rises at the end of a tick)
            requested_at = server.pipeline.counters["ticks"]
            if via == "request":
                server.request(Control.ESTOP)    # what POST /estop does
            else:
                ctl.sendto(encode_control(Control.ESTOP), server.control_address)
            assert rx.wait_for(lambda pk: _first_with(pk, Status.ESTOP) is not None, 5.0), "no ESTOP command"
            time.sleep(0.2)
            sent = flood.sent.value
        snap = server.snapshot()
    finally:
        ctl.close()
        server.close()
        rx.close()
    pk = rx.snapshot()
    k = _first_with(pk, Status.ESTOP)
    info = f"e-stop requested before tick {requested_at}, first ESTOP command is tick {k}; {snap['counters']}"
    assert k - requested_at <= 2, info
    # the flood really was one: far more packets than ticks reached the server
    c = snap["counters"]
    assert c["packets"] > 5 * c["ticks"], info
    # ... and it went on while the e-stop was requested and sent: more packets than 5 per tick
    # of that window (the e-stop's ticks and the 0.2 s after it)
    assert sent - sent_before > 5 * (k - requested_at + 20), (sent_before, sent)
    # no slot skipped while the flood was on: the loop catches up instead of skipping, and
    # every command carries its slot time, one period after the previous one (on the old
    # loop the stream had gaps of seconds, the slots in them skipped as overruns)
    assert server.status.overruns == overruns_before == 0, info
    seqs = [p.seq for p in pk]
    assert seqs == list(range(seqs[0], seqs[-1] + 1)), "lost command packets"
    t = np.array([p.t for p in pk])
    np.testing.assert_allclose(np.diff(t), DT, rtol=0, atol=1e-9)


def test_stop_through_the_control_port_under_a_flood_starts_within_two_ticks(platform):
    rx = CommandReceiver()
    server = MotionServer(config(rx.port), platform=platform)
    ctl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        start(server)
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
        with Flood(server.input_address):
            _wait_running(server, rx)
            time.sleep(0.5)
            requested_at = server.pipeline.counters["ticks"]
            ctl.sendto(encode_control(Control.STOP, key=server.auth.token), server.control_address)
            assert rx.wait_for(lambda pk: _first_with(pk, Status.STOPPING) is not None, 5.0), "no stop"
            # the stop ramps to neutral, then to park, although the flood goes on
            assert rx.wait_for(lambda pk: pk[-1].status & Status.PARKED, 10.0), "did not park"
    finally:
        ctl.close()
        server.close()
        rx.close()
    pk = rx.snapshot()
    k = _first_with(pk, Status.STOPPING)
    assert k - requested_at <= 2, f"stop requested before tick {requested_at}, STOPPING at tick {k}"
    legs = np.array([p.legs for p in pk])
    lim = platform.limits
    assert np.max(np.abs(np.diff(legs, axis=0))) <= lim.leg_velocity_max * DT


# ------------------------------------------------------------------ lockstep pacing


def _send_at(address, packets, rate_hz, stop):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    for k, data in enumerate(packets):
        if stop.is_set():
            break
        rem = t0 + k / rate_hz - time.monotonic()
        if rem > 0:
            time.sleep(rem)
        s.sendto(data, address)
    s.close()


@pytest.mark.parametrize("rate", [300.0, 1000.0])
def test_lockstep_is_paced_at_any_input_rate(platform, rate):
    """The slalom's weave, sent at ``rate`` packets/s for 1.5 s, then nothing (a washout)."""
    washout = 1.5
    rx = CommandReceiver()
    cfg = config(rx.port, mca="classical", mode="lockstep",
                 safety={"watchdog_timeout": 0.1, "washout_time": washout})
    server = MotionServer(cfg, platform=platform)
    stop = threading.Event()
    try:
        start(server)
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
        n = int(1.5 * rate)
        packets = scenario_packets(Slice(150, min(n, 1500)), "native") * (1 + n // 1500)
        _send_at(server.input_address, packets[:n], rate, stop)
        last_run = lambda pk: max((p.seq for p in pk if p.status & Status.RUNNING), default=-1)  # noqa: E731
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING and p.seq > last_run(pk) for p in pk),
                           washout + 5.0), "no washout to WAITING"
    finally:
        stop.set()
        server.close()
        rx.close()
    pk, times = rx.packets, np.array(rx.times)
    run = [i for i, p in enumerate(pk) if p.status & Status.RUNNING]
    assert len(run) > 50
    i0, i1 = run[0], run[-1]
    # 1. slot times (the command's t) at least one period apart, so a controller timing the
    #    set-points by t sees at most the limiter's leg speed
    t = np.array([p.t for p in pk])
    assert np.min(np.diff(t)) >= DT * (1 - 1e-9), np.min(np.diff(t))
    legs = np.array([p.legs for p in pk])
    v_lim = 0.95 * platform.limits.leg_velocity_max
    speed_by_t = np.abs(np.diff(legs, axis=0)) / np.diff(t)[:, None]
    assert np.max(speed_by_t) <= v_lim * (1 + 1e-9)
    # 2. in wall time: no more commands per 0.5 s than 0.5 s of slots, plus the window's edges
    #    (2) and at most one catch-up after a stall of the loaded machine (the loop catches up
    #    at most _LOCKSTEP_MAX_LAG = 5 slots back to back, then the newest packet wins); the old
    #    loop sent one command per packet: 150 and 500 per 0.5 s
    burst = 5 + 2
    cueing = times[i0:i1 + 1]
    per_window = np.searchsorted(cueing, cueing + 0.5) - np.arange(cueing.size)
    assert per_window.max() <= 0.5 / DT + burst, (per_window.max(), rate)
    # the displacement over any 0.25 s of wall time is within the real-time speed limit
    j = np.searchsorted(times, times + 0.25)
    ok = j < len(times)
    disp = np.abs(legs[j[ok]] - legs[np.nonzero(ok)[0]]).max(axis=1)
    assert np.max(disp / (times[j[ok]] - times[ok] + burst * DT)) <= v_lim, rate
    # 3. the washout after the sender stopped took its planned duration of wall time
    k_wait = next(i for i in range(i1, len(pk)) if pk[i].status & Status.WAITING)
    assert times[k_wait] - times[i1] >= washout - 0.1, (times[k_wait] - times[i1], rate)
    assert server.status.overruns == 0


# ------------------------------------------------------------------ item 13
def test_the_command_socket_is_bound_to_the_outputs_interface(platform):
    rx = CommandReceiver()
    server = MotionServer(config(rx.port), platform=platform)
    try:
        start(server)
        assert rx.wait_for(lambda pk: len(pk) > 3, 5.0)
        host, _ = server._sink.transport._sock.getsockname()[:2]
    finally:
        server.close()
        rx.close()
    assert host == "127.0.0.1"


# ------------------------------------------------------------------ item 6
class StallingMCA:
    """An MCA that sleeps once, at its ``at``-th step, for ``seconds`` (a stalled tick)."""

    def __init__(self, inner, at, seconds):
        self._inner, self._at, self._seconds, self._n = inner, at, seconds, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def step(self, inp, state):
        self._n += 1
        if self._n == self._at:
            time.sleep(self._seconds)
        return self._inner.step(inp, state)


def test_catch_up_commands_carry_their_slot_time(platform):
    """A tick stalled for 6 periods is caught up back to back; each caught-up command carries
    its own slot time, so the leg speed computed from the commands' t stays within the
    limiter's limit (with the compute time as t it was 1.4-1.6 m/s)."""
    from motioncue import cueing

    rx = CommandReceiver()
    mca = StallingMCA(cueing.make("direct", platform=platform, dt=DT), at=60, seconds=0.06)
    server = MotionServer(config(rx.port, mca="direct"), platform=platform, mca=mca)
    try:
        start(server)
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
        sender = threading.Thread(target=_send_at, args=(server.input_address,
                                  scenario_packets(Slice(250, 150), "native"), 100.0, threading.Event()))
        sender.start()
        sender.join(10.0)
        assert rx.wait_for(lambda pk: sum(1 for p in pk if p.status & Status.RUNNING) >= 140, 5.0)
    finally:
        server.close()
        rx.close()
    pk = [p for p in rx.snapshot() if p.status & Status.RUNNING]
    t = np.array([p.t for p in pk])
    legs = np.array([p.legs for p in pk])
    speed = np.abs(np.diff(legs, axis=0)) / np.diff(t)[:, None]
    assert np.max(speed) > 0.01   # it moved
    assert np.max(speed) <= 0.95 * platform.limits.leg_velocity_max * (1 + 1e-9), np.max(speed)
    # a controller timing the set-points by t sees the per-slot speed |dl| / dt, during the
    # catch-up too (with the compute time as t, the back-to-back catch-up looked 10x faster)
    per_slot = np.abs(np.diff(legs, axis=0)) / DT
    assert np.max(speed - per_slot) <= 1e-9, np.max(speed / np.maximum(per_slot, 1e-12))
    # every t is a slot time, one period apart (more only where a loaded machine made the loop
    # skip slots after a stall of more than 10 periods: counted as overruns)
    np.testing.assert_allclose(t / DT, np.round(t / DT), rtol=0, atol=1e-6)
    gaps = np.round(np.diff(t) / DT)
    assert gaps.min() == 1 and np.sum(gaps - 1) <= server.status.overruns, (gaps.max(), server.status.overruns)


def test_a_slow_status_reader_does_not_stall_the_ticks(platform):
    """The tick thread takes no lock a status reader holds: with ``status.lock`` held for
    0.4 s (as a slow snapshot would), the commands keep coming and a snapshot is served."""
    rx = CommandReceiver()
    server = MotionServer(config(rx.port), platform=platform)
    try:
        start(server)
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
        result = {}
        with server.status.lock:
            before = server.pipeline.counters["ticks"]
            reader = threading.Thread(target=lambda: result.update(snap=server.snapshot()), daemon=True)
            reader.start()
            time.sleep(0.4)
            during = server.pipeline.counters["ticks"] - before
            reader.join(0.5)
    finally:
        server.close()
        rx.close()
    assert during >= 20, during            # 40 slots in 0.4 s; none while blocked
    assert "snap" in result and result["snap"]["counters"]["ticks"] >= before

"""The real-time loop: UDP sockets, the tick thread, status and recording.

Threads:

* **tick** (the caller of :meth:`MotionServer.run`) - owns the sockets and the
  :class:`~motioncue.server.pipeline.CueingPipeline`. Each tick, in this order: reads every
  control command (the control socket and :meth:`MotionServer.request`, which HTTP and the
  signal handlers use), then the telemetry that arrived by the tick's slot (bounded: the
  newest :data:`MAX_FEED_PER_TICK` datagrams, older ones dropped and counted as
  ``dropped.overflow``), ticks, sends the command, then runs the work that can wait (emulator,
  an MPC's preparation). There is no receiver thread: the kernel's socket buffer queues the
  datagrams between ticks, and its receive stamps (``SO_TIMESTAMPNS``) keep their arrival
  times exact. A flood of telemetry therefore costs a bounded number of reads per tick and
  never starves the tick thread of the interpreter lock, and a control command never waits
  behind telemetry;
* **http** (optional) - :class:`~motioncue.server.status.StatusHTTPServer` on 127.0.0.1. It
  reads a snapshot the tick thread publishes after each send; it never takes a lock the tick
  thread needs.

Timing modes (``ServerConfig.mode``):

``realtime``
    ticks at the slots ``t_0 + k / rate_hz`` on the monotonic clock (sleep, then a short spin
    for the last 0.5 ms; or spin all the way with ``wait = "spin"``). A tick feeds the
    datagrams that arrived by its slot and the MCA uses the newest valid sample (the previous
    one again if none arrived: sample and hold). Ticks that start late are caught up back to
    back, each with its own slot's telemetry and its slot time as the command's ``t``, so
    the set-point sequence stays complete and ramps keep wall time; only after a stall of
    more than 10 periods are the missed slots skipped (counted as ``overruns``).
``lockstep``
    a valid telemetry packet that will be cued triggers one tick at its arrival, but two ticks'
    slots are never closer than one period: a sender faster than ``rate_hz`` has its packets
    merged (the newest wins), so the platform never moves faster than real time. When the
    server is not cueing (ramps, parked, waiting) or telemetry is stale it free-runs at
    ``rate_hz``, so ramps and the watchdog washout take their wall time. A control command
    triggers a tick at the next allowed slot.

The command's ``t`` is the tick's slot time (since the first slot), not the time it was
computed, so a controller that times set-points by ``t`` sees the real leg speeds during a
catch-up.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import select
import socket
import struct
import sys
import threading
import time

from .config import ServerConfig
from .actuators import make_sink
from .auth import ControlAuth
from .live import LiveView, ObservedReference
from .packets import Control, PacketDropped
from .pipeline import CueingPipeline, Phase
from .recording import Recorder
from .sources import SourceFilter
from .status import ServerStatus, StatusHTTPServer, format_status_line

__all__ = ["MotionServer", "MAX_FEED_PER_TICK", "MAX_READS_PER_TICK"]

log = logging.getLogger("motioncue.server")

_SPIN = 5e-4  # the last 0.5 ms before a tick is spun, not slept: sleep() overshoots by ~0.1 ms
#: a late tick loop catches up on up to this many missed slots (back to back) before it skips
_MAX_CATCH_UP = 10
#: telemetry datagrams fed to the pipeline per tick at most: the newest of those that arrived by
#: the slot; older ones are dropped (``dropped.overflow``). A 1 kHz sender gives 10 per 10 ms tick.
MAX_FEED_PER_TICK = 16
#: datagrams read from the telemetry socket per tick at most (a flood costs ~5 us a read); the
#: rest wait in the kernel's buffer
MAX_READS_PER_TICK = 256
#: lockstep: a tick takes one packet while it serves the packets at most this many periods
#: after their arrival; further behind, the newest pending packet wins
_LOCKSTEP_MAX_LAG = 5
#: control datagrams read per tick at most
_MAX_CONTROL_READS = 64
#: the telemetry socket's receive buffer [bytes] (the kernel doubles it): ~150 datagrams, 0.15 s
#: of a 1 kHz sender; a larger buffer only makes the samples read under a flood older
_RCVBUF = 1 << 16
#: the interpreter's thread switch interval while the server runs [s]: a thread waiting for
#: the interpreter lock (the tick thread, woken at its slot, behind an HTTP request) waits at
#: most this long (CPython's default is 5 ms)
_SWITCH_INTERVAL = 5e-4


# Python does not export SO_TIMESTAMPNS; on Linux it is 35 (asm-generic/socket.h), and the
# control message it produces has the same type number
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)
_ANC_SIZE = socket.CMSG_SPACE(16) if hasattr(socket, "CMSG_SPACE") else 0
_TIMESPEC = struct.Struct("@qq")


def _kernel_arrival(ancillary, fallback: float) -> float:
    """The kernel's receive stamp (CLOCK_REALTIME) moved onto the monotonic clock."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack(data[:_TIMESPEC.size])
            age = time.time() - (sec + 1e-9 * nsec)
            if 0.0 <= age < 1.0:
                return fallback - age
    return fallback


def _set_realtime(priority: int | None) -> str:
    """Put the calling thread on SCHED_FIFO at ``priority``; returns the policy in effect."""
    if priority is None:
        return "normal"
    if not hasattr(os, "sched_setscheduler"):
        log.warning("SCHED_FIFO is not available on this system: normal scheduling")
        return "normal (SCHED_FIFO unavailable)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread
    except OSError as exc:
        log.warning("SCHED_FIFO priority %d refused (%s): normal scheduling", priority, exc)
        return "normal (SCHED_FIFO refused)"
    return f"SCHED_FIFO {priority}"


def _sleep_until(deadline: float, spin: bool = False) -> None:
    if spin:
        while time.monotonic() < deadline:
            pass
        return
    while True:
        rem = deadline - time.monotonic()
        if rem <= 0.0:
            return
        if rem > _SPIN:
            time.sleep(rem - _SPIN)


class MotionServer:
    """Telemetry over UDP in, MCA at a fixed rate, safe platform commands over UDP out.

    Parameters
    ----------
    config : ServerConfig
    platform, mca : optional
        Passed to :class:`~motioncue.server.pipeline.CueingPipeline`.

    Examples
    --------
    >>> server = MotionServer(config)          # doctest: +SKIP
    >>> server.start()                          # runs in a background thread
    >>> server.request(Control.SHUTDOWN)        # ramp to park, then end
    >>> server.join()
    """

    def __init__(self, config: ServerConfig, platform=None, mca=None):
        self.config = config
        self.pipeline = CueingPipeline(config, platform=platform, mca=mca)
        # datagrams the loop reads but does not feed (more than MAX_FEED_PER_TICK by a slot)
        self.pipeline.counters["dropped"].setdefault("overflow", 0)
        self.sources = SourceFilter.from_config(config)   # one trusted telemetry sender
        self.auth = ControlAuth.from_config(config)        # the session token (0600 file)
        self.status = ServerStatus(config.status.window, config.dt, pipeline=self.pipeline,
                                   sources=self.sources, auth=self.auth)
        # the live view's ring keeps the perceived reference: the generator is wrapped, its
        # numbers are unchanged
        self._observed = ObservedReference(self.pipeline.reference)
        self.pipeline.reference = self._observed
        self.recorder = Recorder(config) if config.recording.path else None
        self._controls: collections.deque = collections.deque()   # from request()
        # (arrival, data, sender address) read from the socket, not yet fed
        self._pending: collections.deque = collections.deque()
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self._socks: list[socket.socket] = []
        self.exit_code = 0

        # the command output (format and transport of [output]), built once; a UDP sink is
        # resolved once and bound to the route's local address (never 0.0.0.0)
        self._sink = make_sink(config.output, self.pipeline.platform)
        self._input = self._bind(config.input.host, config.input.port, rcvbuf=_RCVBUF)
        # kernel receive time stamps: a datagram read at the next tick keeps its arrival time
        self._kernel_stamps = _SO_TIMESTAMPNS is not None
        if self._kernel_stamps:
            try:
                self._input.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            except OSError:
                self._kernel_stamps = False
        self._control = None
        if config.control.enabled:
            self._control = self._bind(config.control.host, config.control.port)
        # request() wakes a lockstep wait through this pair
        self._wake_r, self._wake_w = socket.socketpair()
        for s in (self._wake_r, self._wake_w):
            s.setblocking(False)
            self._socks.append(s)
        self.http = None
        self.live = None
        if config.status.http:
            # the published status: the HTTP thread never takes a lock the tick thread holds
            self.live = LiveView(self.status, self.pipeline)
            self.http = StatusHTTPServer(config.status.http_port, self.status.published_json,
                                         self.request, auth=self.auth, pages=self.live.handle)
            host, port = self.http.address
            # the token travels in the fragment, which the browser never sends to the server
            log.info("live view: http://%s:%d/live#token=%s", host, port, self.auth.token)

    def _bind(self, host: str, port: int, rcvbuf: int | None = None) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socks.append(s)
        if rcvbuf:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        s.bind((host, port))
        s.setblocking(False)
        return s

    # ------------------------------------------------------------------ addresses, control
    @property
    def input_address(self) -> tuple[str, int]:
        return self._input.getsockname()[:2]

    @property
    def control_address(self) -> tuple[str, int] | None:
        return None if self._control is None else self._control.getsockname()[:2]

    @property
    def http_address(self) -> tuple[str, int] | None:
        return None if self.http is None else self.http.address

    @property
    def output_address(self) -> tuple[str, int] | None:
        """The controller's UDP address (resolved once at start); None for a serial port."""
        address = getattr(self._sink.transport, "address", None)
        return None if address is None else tuple(address[:2])

    def request(self, command: Control) -> None:
        """Queue a control command (thread-safe; also from a signal handler). The next tick
        applies it before it looks at any telemetry."""
        self._controls.append(Control(command))
        try:
            self._wake_w.send(b"\0")
        except OSError:  # the pipe is full (a wake-up is pending anyway) or closed
            pass

    def snapshot(self) -> dict:
        """The status dict as ``GET /status`` serves it (thread-safe; built from what the
        tick thread published, it never blocks the tick thread)."""
        return json.loads(self.status.published_json())

    # ------------------------------------------------------------------ intake (tick thread)
    def _read_controls(self) -> bool:
        """Apply every queued control command (requests first, then the control socket);
        True if there was one."""
        got = False
        try:
            while self._wake_r.recv(4096):
                pass
        except OSError:
            pass
        while self._controls:
            self._queue_control(self._controls.popleft())
            got = True
        if self._control is not None:
            for _ in range(_MAX_CONTROL_READS):
                try:
                    data = self._control.recv(64)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break  # closed
                try:
                    self._queue_control(self.auth.control_packet(data))
                    got = True
                except PacketDropped:
                    self.status.control_dropped += 1
        return got

    def _queue_control(self, command: Control) -> None:
        if self.recorder is not None:
            self.recorder.control(self.pipeline.counters["ticks"], command)
        self.pipeline.request(command)

    def _pull_input(self) -> None:
        """Move up to MAX_READS_PER_TICK datagrams from the telemetry socket to the pending queue."""
        sock, stamped, pending = self._input, self._kernel_stamps, self._pending
        for _ in range(MAX_READS_PER_TICK):
            try:
                if stamped:
                    data, anc, _, source = sock.recvmsg(65535, _ANC_SIZE)
                else:
                    data, source = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break  # closed
            arrival = time.monotonic()
            if stamped:
                arrival = _kernel_arrival(anc, arrival)
            if self.sources.admit(source, data, arrival):   # allow-list and the locked sender
                pending.append((arrival, data, source))
        excess = len(pending) - 4 * MAX_READS_PER_TICK
        if excess > 0:  # far behind the input (a long catch-up under a flood): oldest go
            self._overflow(excess)
            for _ in range(excess):
                pending.popleft()

    def _overflow(self, n: int) -> None:
        c = self.pipeline.counters
        c["packets"] += n
        c["dropped"]["overflow"] += n

    def _feed_until(self, slot: float, first_valid: bool = False) -> bool:
        """Feed the datagrams that arrived by ``slot`` (the newest MAX_FEED_PER_TICK of them),
        or with ``first_valid`` only up to the first valid sample; True if one was valid."""
        pending = self._pending
        if first_valid:
            rec, feed = self.recorder, self.pipeline.feed
            while pending and pending[0][0] <= slot:
                arrival, data, _source = pending.popleft()
                if rec is not None:
                    rec.packet(arrival, data)
                if feed(data, arrival) is not None:
                    return True
            return False
        batch = []
        while pending and pending[0][0] <= slot:
            batch.append(pending.popleft())
        if len(batch) > MAX_FEED_PER_TICK:
            self._overflow(len(batch) - MAX_FEED_PER_TICK)
            batch = batch[-MAX_FEED_PER_TICK:]
        valid = False
        rec, feed = self.recorder, self.pipeline.feed
        for arrival, data, _source in batch:
            if rec is not None:
                rec.packet(arrival, data)
            if feed(data, arrival) is not None:
                valid = True
        return valid

    # ------------------------------------------------------------------ the tick
    def _tick(self, slot: float, start: float, realtime: bool) -> None:
        """One tick at ``slot`` (the command's time), started at ``start`` [s]."""
        out = self.pipeline.tick(slot)
        # published before the send (~20 us): whoever has seen this command can read its status
        self.status.last_output = out
        self.status.publish(start)
        try:
            self._sink.send(out)
        except OSError as exc:
            self.status.send_errors += 1
            if self.status.send_errors == 1:  # once; the count is in the status
                log.error("sending the command (%s) failed (%s); counted as send_errors",
                          self._sink.description, exc)
        sent = time.monotonic()
        # the live view's ring: three row writes, after the send
        self.status.ring.record(out.t, out.pose, self._observed.take())
        latency = None if out.sample_arrival is None else sent - out.sample_arrival
        self.status.record_tick(start, slot if realtime else None, latency, out, compute=sent - start)
        if self.recorder is not None:
            self.recorder.tick(slot, out)

    def _after_send(self) -> None:
        tic = time.monotonic()
        self.pipeline.after_send()
        self.status.post_send.append(time.monotonic() - tic)

    def _log_status(self, now: float) -> None:
        interval = self.config.status.log_interval
        if interval > 0 and now >= self._next_log:
            self._next_log = now + interval
            log.info(format_status_line(self.status.snapshot(self.pipeline)))

    def run(self, duration: float | None = None) -> int:
        """Run until a shutdown has parked the platform, :meth:`halt` is called, or
        ``duration`` [s] has passed (then halts without ramping: tests only). Returns 0."""
        end = None if duration is None else time.monotonic() + duration
        self.status.scheduling = _set_realtime(self.config.realtime_priority)
        self._next_log = time.monotonic() + self.config.status.log_interval
        switch = sys.getswitchinterval()
        realtime = self.config.mode == "realtime"
        try:
            spin = realtime and self.config.wait == "spin"
            # the spinning tick thread holds the interpreter lock; hand it over every 0.1 ms
            sys.setswitchinterval(min(switch, 1e-4 if spin else _SWITCH_INTERVAL))
            last = self._run_realtime(end) if realtime else self._run_lockstep(end)
            if self.pipeline.finished:
                # one last command from the park position, one period later, so the controller
                # sees PARKED
                slot = max(last + self.config.dt, time.monotonic())
                _sleep_until(slot)
                self._read_controls()
                self._pull_input()
                self._feed_until(slot)
                self._tick(slot, time.monotonic(), realtime)
                self.pipeline.after_send()
        finally:
            sys.setswitchinterval(switch)
            self._finish()
        return self.exit_code

    def _run_realtime(self, end: float | None) -> float:
        period = self.config.dt
        t0 = time.monotonic()
        k = 0
        spin = self.config.wait == "spin"
        slot = t0
        while not self._halt.is_set():
            slot = t0 + k * period
            _sleep_until(slot, spin)
            start = time.monotonic()
            self._read_controls()          # control first: an e-stop never waits for telemetry
            self._pull_input()
            self._feed_until(slot)
            self._tick(slot, start, True)
            self._after_send()
            self._log_status(start)
            if self.pipeline.finished or (end is not None and start >= end):
                break
            k += 1
            late = time.monotonic() - (t0 + k * period)
            if late > _MAX_CATCH_UP * period:
                # a long stall: drop the missed slots instead of bursting them out
                skipped = int(late // period)
                self.status.overruns += skipped
                k += skipped
        return slot

    def _run_lockstep(self, end: float | None) -> float:
        period = self.config.dt
        timeout = self.config.safety.watchdog_timeout
        pipe = self.pipeline
        last_slot = time.monotonic() - period
        control_waiting = False
        lag_limit = _LOCKSTEP_MAX_LAG * period
        while not self._halt.is_set():
            now = time.monotonic()
            if end is not None and now >= end:
                break
            control_waiting |= self._read_controls()
            self._pull_input()
            earliest = last_slot + period
            cueing = pipe.phase in (Phase.RUNNING, Phase.RESUMING) and pipe.is_fresh(now)
            telemetry = merge = False
            if self._pending and pipe.takes_telemetry(max(self._pending[0][0], earliest)):
                # a packet ticks at its arrival, but never sooner than one period after the
                # last tick's slot: the platform does not move faster than real time
                slot, telemetry = max(self._pending[0][0], earliest), True
                if slot - self._pending[0][0] > lag_limit:
                    # behind the input (a sender faster than rate_hz, or a stall): the
                    # newest sample wins, the ticks come back to the input's time
                    slot, merge = max(self._pending[-1][0], earliest), True
            elif control_waiting or not cueing:
                # a control at once (paced), or free-running; never to slots in the past
                slot = max(earliest, now)
            else:
                slot = max(pipe.last_arrival + timeout + 1e-4, earliest)   # the watchdog
            if slot > now:
                # sleep until the slot; wake up for a control, and for telemetry if none is pending
                watch = [self._wake_r] + ([self._control] if self._control is not None else [])
                if not self._pending:
                    watch.append(self._input)
                wait = min(slot - now, 0.05)
                if wait > 2 * _SPIN:
                    select.select(watch, [], [], wait - _SPIN)
                    continue
                _sleep_until(slot)
            start = time.monotonic()
            control_waiting |= self._read_controls()
            # one sample per tick while the ticks keep up with the input (one tick per packet)
            valid = self._feed_until(slot, first_valid=telemetry and not merge)
            if telemetry and not valid and not control_waiting and cueing:
                continue                   # only invalid datagrams: no tick for them
            self._tick(slot, start, False)
            last_slot = slot
            control_waiting = False
            self._after_send()
            self._log_status(time.monotonic())
            if pipe.finished:
                break
        return last_slot

    def _finish(self) -> None:
        if self.recorder is not None and self.config.recording.path:
            path = self.recorder.save(self.config.recording.path)
            log.info("recording written to %s", path)

    # ------------------------------------------------------------------ lifecycle
    def start(self, duration: float | None = None) -> threading.Thread:
        """Run in a background thread (tests, benchmarks)."""
        self._thread = threading.Thread(target=self.run, kwargs={"duration": duration},
                                        name="motioncue-tick", daemon=True)
        self._thread.start()
        return self._thread

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the background run to end; True if it did."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def halt(self) -> None:
        """Stop the loop at once (no ramp; the platform holds its last set-point)."""
        self._halt.set()
        try:
            self._wake_w.send(b"\0")
        except OSError:
            pass

    def close(self) -> None:
        """Halt, join the tick thread and close every socket and the HTTP endpoint."""
        self.halt()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        if self.http is not None:
            self.http.close()
        for s in self._socks:
            s.close()
        self._sink.close()
        self.auth.close()

    def __enter__(self) -> MotionServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

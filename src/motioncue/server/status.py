"""Status and counters of a running server: statistics, a local HTTP endpoint, log lines.

:class:`ServerStatus` keeps rolling windows of the tick jitter, tick interval and
arrival-to-command latency, and composes them with the pipeline's counters into one JSON-ready
:meth:`~ServerStatus.snapshot`. :class:`StatusHTTPServer` serves it on **127.0.0.1 only**:

* ``GET /status`` (or ``/``): the snapshot as JSON;
* ``GET /live`` and ``GET /live.json``: the live view (:mod:`motioncue.server.live`);
* ``POST /start``, ``/stop``, ``/estop``, ``/reset``, ``/shutdown``: a control command
  (202 Accepted, applied at the next tick), only with the session token and a JSON body
  (:func:`motioncue.server.auth.check_http_request`).

The endpoint serves the status the tick thread last published (:meth:`ServerStatus.publish`)
and never takes the tick's lock; one thread serves every connection.
"""

from __future__ import annotations

import json
import logging
import selectors
import socket
import threading
import time
from collections import deque
from typing import Callable

import numpy as np

from .live import SignalRing
from .packets import Control

__all__ = ["ServerStatus", "StatusHTTPServer", "format_status_line"]

log = logging.getLogger("motioncue.server")

#: Open HTTP connections at most; more are closed at once (one thread serves them all).
HTTP_MAX_CONNECTIONS = 32
#: An HTTP connection is closed this long after it was accepted, answered or not [s].
HTTP_TIMEOUT_S = 2.0
#: The tick thread refreshes the timing statistics of the published status this often [s].
PUBLISH_STATS_INTERVAL_S = 0.1
_MAX_BODY = 4096  # a control POST's body is "{}"
_MAX_HEAD = 16384


def _stats(values) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p99": None, "max": None, "n": 0}
    a = np.fromiter(values, dtype=float)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


class _Published:
    """One tick's status, built by the tick thread and never changed afterwards."""

    __slots__ = ("time", "state", "raw")

    def __init__(self, time_: float, state: dict, raw: tuple):
        self.time = time_
        self.state = state
        self.raw = raw


class ServerStatus:
    """Rolling timing statistics plus the pipeline's counters.

    Parameters
    ----------
    window : int
        Number of recent ticks the statistics cover.
    dt : float
        Nominal tick period [s].
    pipeline : CueingPipeline, optional
        With it, every :meth:`record_tick` publishes the status (:meth:`published_json`).
    sources, auth : optional
        The server's :class:`~motioncue.server.sources.SourceFilter` and
        :class:`~motioncue.server.auth.ControlAuth`, whose counters the status shows.

    Notes
    -----
    The tick thread holds :attr:`lock` while it feeds, ticks and records, so a snapshot taken
    by another thread under the lock never sees a half-updated tick. The HTTP endpoint does
    not take it: at every tick the tick thread publishes an immutable copy of the state
    (counters, phase, legs: a few microseconds), and every :data:`PUBLISH_STATS_INTERVAL_S`
    a copy of the timing windows; :meth:`published_json` turns the latest publication into
    JSON once and serves those bytes to every request until the next one. A client polling
    ``/status`` never blocks or delays a tick.
    """

    def __init__(self, window: int, dt: float, pipeline=None, sources=None, auth=None):
        self.lock = threading.Lock()
        self.dt = float(dt)
        self.started = time.monotonic()
        self.jitter: deque[float] = deque(maxlen=window)
        self.interval: deque[float] = deque(maxlen=window)
        self.latency: deque[float] = deque(maxlen=window)
        self.tick_times: deque[float] = deque(maxlen=window)
        self.compute: deque[float] = deque(maxlen=window)
        self.post_send: deque[float] = deque(maxlen=window)
        self.overruns = 0
        self.send_errors = 0
        self.control_dropped = 0
        self.last_tick: float | None = None
        self.last_output = None
        self.scheduling = "normal"
        self.pipeline = pipeline
        self.sources = sources
        self.auth = auth
        #: the last seconds of poses and perceived reference, for the live view
        self.ring = SignalRing(1.0 / self.dt)
        self._raw: tuple = self._raw_windows()
        self._raw_time = -np.inf
        self._published: _Published | None = None
        self._stats_cache: tuple = (None, {})
        self._json_cache: tuple = (None, b"{}")
        if pipeline is not None:
            self.publish(time.monotonic())

    def record_tick(self, start: float, scheduled: float | None, latency: float | None, output,
                    compute: float | None = None) -> None:
        """One tick: its start time, its scheduled time (realtime mode), the latency of a new
        sample [s], the :class:`~motioncue.server.pipeline.TickOutput` and the time from the
        tick's start to the command's send [s]. Publishes the status if a pipeline is set."""
        if compute is not None:
            self.compute.append(compute)
        if self.last_tick is not None:
            self.interval.append(start - self.last_tick)
        self.last_tick = start
        self.tick_times.append(start)
        if scheduled is not None:
            self.jitter.append(start - scheduled)
        if latency is not None:
            self.latency.append(latency)
        self.last_output = output
        if self.pipeline is not None:
            self.publish(start)

    # ------------------------------------------------------------------ composition
    def _raw_windows(self) -> tuple:
        return (tuple(self.interval), tuple(self.jitter), tuple(self.latency), tuple(self.compute),
                tuple(self.post_send), (self.tick_times[0], self.tick_times[-1], len(self.tick_times))
                if self.tick_times else None)

    @staticmethod
    def _window_stats(raw: tuple) -> dict:
        interval, jitter, latency, compute, post_send, span = raw
        rate = None
        if span is not None and span[2] > 1 and span[1] > span[0]:
            rate = (span[2] - 1) / (span[1] - span[0])
        return {"tick_rate_hz": rate, "tick_interval_s": _stats(interval), "jitter_s": _stats(jitter),
                "latency_s": _stats(latency), "compute_s": _stats(compute),
                "post_send_s": _stats(post_send)}

    def _state(self, pipeline, now: float) -> dict:
        out = {
            "uptime_s": now - self.started,
            "nominal_rate_hz": 1.0 / self.dt,
            "overruns": self.overruns,
            "send_errors": self.send_errors,
            "control_dropped": self.control_dropped,
            "scheduling": self.scheduling,
        }
        o = self.last_output
        if o is not None:
            out.update({"seq": o.seq, "phase": o.phase.value, "status_word": int(o.status),
                        "status_flags": [f.name for f in type(o.status) if f in o.status],
                        "legs_m": o.legs.tolist(), "pose": o.pose.tolist()})
        if pipeline is not None:
            c = pipeline.counters
            out["counters"] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in c.items()}
            out["counters"]["dropped_total"] = int(sum(c["dropped"].values()))
            out["counters"]["stream_restarts"] = pipeline.adapter.stream_restarts
            if getattr(pipeline.adapter, "up_mismatches", None) is not None:
                out["counters"]["bng1_up_mismatches"] = pipeline.adapter.up_mismatches
            last = pipeline.last_arrival
            out["input_age_s"] = None if last is None else now - last
            out["estop_latched"] = pipeline.estop_latched
            out["mca"] = getattr(pipeline.mca, "name", None)
            out["input_format"] = pipeline.config.input.format
            out["mode"] = pipeline.config.mode
            # the safety bounds an operator lifted with allow_unsafe (fixed for the session)
            out["allow_unsafe"] = pipeline.config.allow_unsafe
            out["unsafe_settings"] = [name for name, _ in pipeline.config.unsafe_settings()]
        if self.sources is not None:
            out["sources"] = self.sources.stats()
        if self.auth is not None:
            # read without the auth lock: its keys are fixed, a copy under the GIL is whole
            out["control_rejected"] = dict(self.auth.rejected)
            out["unsigned_estops"] = self.auth.unsigned_estops
        return out

    def snapshot(self, pipeline=None) -> dict:
        """Everything as a JSON-ready dict (call with :attr:`lock` held or from the tick thread)."""
        now = time.monotonic()
        out = self._state(pipeline, now)
        out.update(self._window_stats(self._raw_windows()))
        return out

    # ------------------------------------------------------------------ publication
    def publish(self, now: float) -> None:
        """Tick thread: publish this tick's status for :meth:`published_json` (an immutable
        copy; the timing windows are copied every :data:`PUBLISH_STATS_INTERVAL_S`)."""
        if now - self._raw_time >= PUBLISH_STATS_INTERVAL_S:
            self._raw = self._raw_windows()
            self._raw_time = now
        # one reference assignment: a reader sees the old publication or the new one
        self._published = _Published(now, self._state(self.pipeline, now), self._raw)

    @property
    def published(self) -> _Published | None:
        """The latest publication (``time``, ``state``, ``raw`` windows; never changed), or None."""
        return self._published

    def published_json(self) -> bytes:
        """The latest published status as JSON bytes, plus ``snapshot_age_s`` (how old the
        publication is [s]: a stuck tick loop shows as a growing age). Takes no lock the
        tick thread holds; safe from any thread."""
        pub = self._published
        if pub is None:
            return json.dumps({"phase": None, "snapshot_age_s": None}).encode()
        cached_pub, data = self._json_cache
        if cached_pub is not pub:
            raw, stats = self._stats_cache
            if raw is not pub.raw:
                stats = self._window_stats(pub.raw)
                self._stats_cache = (pub.raw, stats)
            data = json.dumps({**pub.state, **stats}).encode()
            self._json_cache = (pub, data)
        return data[:-1] + b', "snapshot_age_s": %.6f}' % (time.monotonic() - pub.time)


def format_status_line(snap: dict) -> str:
    """One log line from a snapshot."""
    c = snap.get("counters", {})
    lat = snap["latency_s"]
    jit = snap["jitter_s"]
    rate = snap["tick_rate_hz"]

    def ms(x):
        return "-" if x is None else f"{1e3 * x:.2f}"

    dropped = {k: v for k, v in c.get("dropped", {}).items() if v}
    return (f"phase={snap.get('phase', '-')} rate={'-' if rate is None else f'{rate:.1f}'}Hz "
            f"latency med/p99={ms(lat['median'])}/{ms(lat['p99'])}ms "
            f"jitter p99={ms(jit['p99'])}ms overruns={snap['overruns']} "
            f"packets={c.get('packets', 0)} accepted={c.get('accepted', 0)} dropped={dropped or 0} "
            f"limited={c.get('limited', 0)} solver_failures={c.get('solver_failures', 0)} "
            f"mca_errors={c.get('mca_errors', 0)}")


_REASONS = {200: "OK", 202: "Accepted", 400: "Bad Request", 401: "Unauthorized", 403: "Forbidden",
            404: "Not Found", 405: "Method Not Allowed", 408: "Request Timeout",
            413: "Payload Too Large", 415: "Unsupported Media Type", 431: "Request Header Fields Too Large",
            500: "Internal Server Error", 503: "Service Unavailable"}
_SINGLE = ("host", "origin", "authorization", "content-type", "content-length", "sec-fetch-site")


class _Headers(dict):
    """Request headers by lower-case name (``get`` is case-insensitive)."""

    def get(self, key, default=None):
        return super().get(key.lower(), default)


def _parse_head(head: bytes):
    """``(method, path, headers)`` of a request head, or None if it is malformed (or names
    one of the security-relevant headers twice: which one a proxy or browser meant is
    ambiguous)."""
    try:
        lines = head.decode("latin-1").split("\r\n")
        method, path, version = lines[0].split(" ")
    except ValueError:
        return None
    if not version.startswith("HTTP/1."):
        return None
    headers = _Headers()
    for line in lines[1:]:
        if not line:
            continue
        name, sep, value = line.partition(":")
        name = name.strip().lower()
        if not sep or not name:
            return None
        if name in headers and name in _SINGLE:
            return None
        headers[name] = value.strip()
    return method, path, headers


class _Connection:
    __slots__ = ("sock", "started", "buf", "out")

    def __init__(self, sock, started: float):
        self.sock = sock
        self.started = started
        self.buf = bytearray()
        self.out: bytes | None = None


class StatusHTTPServer:
    """``GET /status`` and ``POST /<control>`` on 127.0.0.1, served by one thread.

    Parameters
    ----------
    port : int
        TCP port (0: any free port; see :attr:`address`).
    snapshot : callable
        Returns the status as JSON bytes (or a dict). Called on the HTTP thread: it must not
        take a lock the tick thread holds (the server passes
        :meth:`ServerStatus.published_json`).
    control : callable
        Receives a :class:`~motioncue.server.packets.Control`.
    auth : ControlAuth, optional
        The session token and counters; every request is checked with
        :func:`~motioncue.server.auth.check_http_request`. None: no checks (tests of the
        status alone only; the server always passes one).
    pages : callable, optional
        ``pages(path, query)`` for other ``GET`` paths: ``(code, content type, body, extra
        headers)`` or None (404); the server passes :meth:`~motioncue.server.live.LiveView.handle`.

    Notes
    -----
    One thread with a ``selectors`` loop serves every connection (non-blocking sockets, at
    most :data:`HTTP_MAX_CONNECTIONS` open, each closed after :data:`HTTP_TIMEOUT_S`), so
    the endpoint uses one thread whatever the clients do, and a slow client delays nobody.
    Requests are parsed by a few lines of code instead of :mod:`http.server` (which starts a
    thread per connection and parses headers with the ``email`` package): less interpreter
    time per request, taken in short slices between system calls, so the tick thread gets
    the interpreter lock back quickly. Responses never carry ``Access-Control-Allow-*``
    headers: a browser never lets another origin's page read the status or send a
    non-simple request (a preflight ``OPTIONS`` is answered 403).
    """

    def __init__(self, port: int, snapshot: Callable[[], dict | bytes], control: Callable[[Control], None],
                 auth=None, pages: Callable | None = None):
        self._snapshot = snapshot
        self._control = control
        self._auth = auth
        self._pages = pages
        self.refused = 0
        # 127.0.0.1 only: the endpoint can e-stop and shut down the platform
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listen.bind(("127.0.0.1", port))
        except OSError:
            self._listen.close()
            raise
        self._listen.listen(64)
        self._listen.setblocking(False)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="motioncue-http", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        return self._listen.getsockname()[:2]

    # ------------------------------------------------------------------ the loop
    def _serve(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listen, selectors.EVENT_READ, None)
        conns: dict[socket.socket, _Connection] = {}
        try:
            while not self._stop.is_set():
                for key, events in sel.select(timeout=0.1):
                    if key.data is None:
                        self._accept(sel, conns)
                    elif events & selectors.EVENT_WRITE:
                        self._write(sel, conns, key.data)
                    else:
                        self._read(sel, conns, key.data)
                now = time.monotonic()
                for c in [c for c in conns.values() if now - c.started > HTTP_TIMEOUT_S]:
                    self._drop(sel, conns, c)
        finally:
            for c in list(conns.values()):
                self._drop(sel, conns, c)
            sel.close()

    def _accept(self, sel, conns) -> None:
        while True:
            try:
                sock, _ = self._listen.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if len(conns) >= HTTP_MAX_CONNECTIONS:
                self.refused += 1
                sock.close()
                continue
            sock.setblocking(False)
            c = _Connection(sock, time.monotonic())
            conns[sock] = c
            sel.register(sock, selectors.EVENT_READ, c)
            self._read(sel, conns, c)  # the request is often there already

    def _drop(self, sel, conns, c: _Connection) -> None:
        conns.pop(c.sock, None)
        try:
            sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()

    def _read(self, sel, conns, c: _Connection) -> None:
        try:
            data = c.sock.recv(8192)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(sel, conns, c)
            return
        c.buf += data
        end = c.buf.find(b"\r\n\r\n")
        if end < 0:
            if len(c.buf) > _MAX_HEAD:
                self._respond(sel, conns, c, 431, {"error": "header"})
            return
        parsed = _parse_head(bytes(c.buf[:end]))
        if parsed is None:
            self._respond(sel, conns, c, 400, {"error": "request"})
            return
        method, path, headers = parsed
        try:
            length = int(headers.get("content-length") or 0)
        except ValueError:
            length = -1
        if not 0 <= length <= _MAX_BODY:
            self._refuse(sel, conns, c, 413, "body")
            return
        body = bytes(c.buf[end + 4:end + 4 + length])
        if len(body) < length:
            return  # the rest of the body is still on its way
        sel.modify(c.sock, selectors.EVENT_WRITE, c)  # no more reading from this one
        code, payload, extra, ctype = self._handle(method, path, headers, body)
        self._respond(sel, conns, c, code, payload, extra, ctype)

    def _refuse(self, sel, conns, c, code: int, reason: str) -> None:
        if self._auth is not None:
            self._auth.count(f"http_{reason}")
        self._respond(sel, conns, c, code, {"error": reason})

    def _respond(self, sel, conns, c: _Connection, code: int, payload, extra: dict | None = None,
                 ctype: str = "application/json") -> None:
        data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
        # nosniff: a page of another origin cannot run a response as a script or style
        head = [f"HTTP/1.0 {code} {_REASONS.get(code, 'Error')}", f"Content-Type: {ctype}",
                f"Content-Length: {len(data)}", "Cache-Control: no-store", "Connection: close",
                "X-Content-Type-Options: nosniff"]
        head += [f"{k}: {v}" for k, v in (extra or {}).items()]
        c.out = ("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + data
        try:
            sel.modify(c.sock, selectors.EVENT_WRITE, c)
        except (KeyError, ValueError):
            pass
        self._write(sel, conns, c)

    def _write(self, sel, conns, c: _Connection) -> None:
        if c.out is None:
            return
        try:
            sent = c.sock.send(c.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(sel, conns, c)
            return
        c.out = c.out[sent:]
        if not c.out:
            try:
                c.sock.shutdown(socket.SHUT_WR)
            except OSError:
                pass
            self._drop(sel, conns, c)

    # ------------------------------------------------------------------ one request
    def _handle(self, method: str, path: str, headers, body: bytes):
        """``(code, payload, extra headers, content type)`` of one request."""
        code, payload, extra = self._route(method, path, headers, body)
        if isinstance(payload, tuple):   # a page: (content type, body)
            return code, payload[1], extra, payload[0]
        return code, payload, extra, "application/json"

    def _route(self, method: str, path: str, headers, body: bytes):
        if self._auth is not None:
            from .auth import check_http_request

            code, reason = check_http_request(method, path, headers, self.address[1], self._auth.token, body)
            if code:
                self._auth.count(f"http_{reason}")
                return code, {"error": reason}, ({"WWW-Authenticate": "Bearer"} if code == 401 else None)
        elif method not in ("GET", "POST"):
            return 405, {"error": "method"}, None
        path, _, query = path.partition("?")
        if method == "GET":
            if path.rstrip("/") in ("", "/status"):
                return 200, self._snapshot(), None
            page = None
            if self._pages is not None:
                try:
                    page = self._pages(path, query)
                except Exception:   # a bug in a page must not end the thread that serves e-stops
                    log.exception("HTTP page %s failed", path)
                    return 500, {"error": "page"}, None
            if page is not None:
                code, ctype, data, extra = page
                return code, (ctype, data), extra
            return 404, {"error": f"unknown path {path}"}, None
        name = path.strip("/").upper()
        if name not in Control.__members__:
            return 404, {"error": f"unknown command {path}", "commands": [c.name.lower() for c in Control]}, None
        self._control(Control[name])
        return 202, {"accepted": name.lower()}, None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._listen.close()

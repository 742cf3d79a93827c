"""The live view of a running server: a signal ring buffer and one self-contained web page.

* :class:`SignalRing` - the last seconds of the commanded pose and the perceived reference,
  written by the tick thread (three row writes per tick, preallocated arrays);
* :class:`ObservedReference` - wraps the pipeline's
  :class:`~motioncue.reference.ReferenceGenerator` and keeps its last perceived output for
  the ring (the numbers it returns are the generator's, untouched);
* :class:`LiveView` - the HTTP side: the page (``GET /live``) and its data
  (``GET /live.json?since=N``), with the platform's perceived motion computed from the ring
  on the HTTP thread, incrementally (the vestibular model of the commanded motion at the eye
  point, as :func:`motioncue.simulation.simulate` computes it for the emulator's motion).

The page is static HTML with one inline script and one inline style, allowed by their
SHA-256 hashes in a strict Content-Security-Policy (no other script, style, frame, form
target or connection than this origin). It never contains the session token: the operator
opens ``/live#token=...`` (the URL the server logs at start; a fragment is never sent to the
server) or pastes the token; the script moves it to ``sessionStorage`` (this tab and origin
only) and removes it from the address bar. See ``docs/server.md``, "Live view".
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import threading
import time
from functools import lru_cache
from importlib import resources
from urllib.parse import parse_qs

import numpy as np

from .._json import clean

__all__ = ["LIVE_SECONDS", "LIVE_POLL_S", "SignalRing", "ObservedReference", "LiveView",
           "live_page", "live_headers", "SIGNAL_NAMES"]

#: Seconds of signals the ring keeps (and the page plots) [s].
LIVE_SECONDS = 5.0
#: The page polls ``/live.json`` this often [s] (20 Hz; the view must update at >= 10 Hz).
LIVE_POLL_S = 0.05
#: The six signals plotted, reference vs perceived (vehicle frame: x fwd, y right, z down).
SIGNAL_NAMES = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
_MAX_ROWS = 20000


class SignalRing:
    """The last :data:`LIVE_SECONDS` of ticks: slot time, commanded pose, perceived reference.

    Parameters
    ----------
    rate_hz : float
        Tick rate [Hz]; the ring holds ``ceil(LIVE_SECONDS * rate_hz) + 1`` rows.

    Notes
    -----
    Only the tick thread writes (:meth:`record`); :attr:`count` (ticks recorded so far) is
    advanced after the row is written, so a reader that sees ``count = n`` finds rows
    ``n - size .. n - 1`` complete, and checks ``count`` again after copying to discard the
    rows that were overwritten meanwhile (:meth:`read`).
    """

    def __init__(self, rate_hz: float):
        self.size = int(min(_MAX_ROWS, math.ceil(LIVE_SECONDS * float(rate_hz)) + 1))
        self.t = np.full(self.size, np.nan)
        self.pose = np.zeros((self.size, 6))
        self.ref = np.full((self.size, 6), np.nan)
        self.count = 0

    def record(self, t: float, pose, ref) -> None:
        """Tick thread: one tick's slot time [s], limited pose [m, rad] and perceived reference
        (6, ``[f_hat [m/s^2], omega_hat [rad/s]]``; None while the MCA is not cueing)."""
        i = self.count % self.size
        self.t[i] = t
        self.pose[i] = pose
        if ref is None:
            self.ref[i] = np.nan
        else:
            self.ref[i] = ref
        self.count += 1

    def read(self, since: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Rows with tick index ``>= since`` still in the ring: ``(first index, t, pose, ref)``
        (copies; any thread)."""
        end = self.count
        start = max(int(since), end - self.size + 1, 0)
        if start >= end:
            empty = np.empty((0, 6))
            return end, np.empty(0), empty, empty
        idx = np.arange(start, end) % self.size
        t, pose, ref = self.t[idx], self.pose[idx], self.ref[idx]
        # rows the tick thread overwrote while they were copied are dropped
        lost = max(0, self.count - self.size + 1 - start)
        if lost:
            t, pose, ref, start = t[lost:], pose[lost:], ref[lost:], start + lost
        return start, t, pose, ref


class ObservedReference:
    """A :class:`~motioncue.reference.ReferenceGenerator` that remembers its last perceived
    output (for the ring); every call and value is the wrapped generator's."""

    def __init__(self, reference):
        self._reference = reference
        self._last = None

    def step(self, f, omega):
        out = self._reference.step(f, omega)
        self._last = out[2]
        return out

    def reset(self) -> None:
        self._reference.reset()

    def take(self):
        """The perceived reference of the last step since the previous call, or None."""
        last, self._last = self._last, None
        return last

    def __getattr__(self, name):
        return getattr(self._reference, name)


@lru_cache(maxsize=1)
def live_page() -> tuple[bytes, str]:
    """``(html bytes, Content-Security-Policy)`` of the page: its one inline script and style
    are allowed by their SHA-256 hashes."""
    html = resources.files("motioncue.server").joinpath("live.html").read_text(encoding="utf-8")

    def inline(tag: str) -> str:
        start = html.index(f"<{tag}>") + len(tag) + 2
        return html[start:html.index(f"</{tag}>", start)]

    def digest(text: str) -> str:
        return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode() + "'"

    csp = (f"default-src 'none'; script-src {digest(inline('script'))}; style-src {digest(inline('style'))}; "
           "connect-src 'self'; img-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")
    return html.encode("utf-8"), csp


def live_headers(csp: str | None = None) -> dict:
    """Response headers of the page: CSP, no framing (clickjacking), no sniffing, no referrer,
    no window shared with an opener of another origin."""
    out = {"X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer",
           "Cross-Origin-Opener-Policy": "same-origin", "Cross-Origin-Resource-Policy": "same-origin"}
    if csp is not None:
        out["Content-Security-Policy"] = csp
    return out


def _backward_motion(pose: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Rate and acceleration of pose rows ``2..`` by backward differences (rows 0, 1 are history)."""
    rate = (pose[2:] - pose[1:-1]) / dt
    accel = (pose[2:] - 2.0 * pose[1:-1] + pose[:-2]) / (dt * dt)
    return rate, accel


class LiveView:
    """The HTTP side of the live view (called on the HTTP thread only).

    Parameters
    ----------
    status : ServerStatus
        Its published state (phase, legs, counters) and :attr:`~ServerStatus.ring`.
    pipeline : CueingPipeline
        For the leg range, the eye point, the reference's vestibular model and ``dt``.
    """

    def __init__(self, status, pipeline):
        self.status = status
        self.ring: SignalRing = status.ring
        p = pipeline.platform
        self.dt = float(pipeline.dt)
        self.eye = np.asarray(p.geometry.eye_point, dtype=float)
        self.model = pipeline.config.reference.vestibular_model(self.dt)
        limits = p.limits
        self.limits = {"leg_min": float(limits.leg_min), "leg_max": float(limits.leg_max),
                       "lo": float(pipeline.leg_lo), "hi": float(pipeline.leg_hi)}
        self.perceived = np.full((self.ring.size, 6), np.nan)
        self._done = 0            # ticks whose perceived motion is computed
        self._history: np.ndarray | None = None   # the two poses before tick _done
        self._x: np.ndarray | None = None         # the vestibular model's state at tick _done
        self._lock = threading.Lock()

    def _advance(self) -> None:
        """Run the vestibular model over the ticks recorded since the last call."""
        from ..frames import pose_eye_motion

        first, _, pose, _ = self.ring.read(self._done)
        if pose.shape[0] == 0:
            return
        if first != self._done or self._history is None:
            # (re)start: the ring moved on without us, or the first call; the model at rest
            self._x = None
            self._history = np.repeat(pose[:1], 2, axis=0)
        rows = np.vstack([self._history, pose])
        rate, accel = _backward_motion(rows, self.dt)
        f, w = pose_eye_motion(rows[2:], rate, accel, self.eye)
        # the model's state is carried from one call to the next (block products, no loop per sample)
        y, self._x = self.model.simulate(np.hstack([f, w]), x0=self._x, return_state=True)
        idx = np.arange(first, first + pose.shape[0]) % self.ring.size
        self.perceived[idx] = y
        self._history = rows[-2:]
        self._done = first + pose.shape[0]

    def data(self, since: int) -> dict:
        """The page's data: the published status plus the signals of ticks ``>= since``."""
        with self._lock:
            self._advance()
            first, t, _, ref = self.ring.read(since)
            n = max(0, self._done - first)   # rows recorded after _advance wait for the next call
            t, ref = t[:n], ref[:n]
            idx = np.arange(first, first + n) % self.ring.size
            perceived = self.perceived[idx]
        pub = self.status.published
        state = {} if pub is None else clean(pub.state)
        if pub is not None:
            state["snapshot_age_s"] = time.monotonic() - pub.time
            span = pub.raw[-1]    # (first tick, last tick, ticks) of the timing window
            if span is not None and span[2] > 1 and span[1] > span[0]:
                state["tick_rate_hz"] = (span[2] - 1) / (span[1] - span[0])
        state.update(limits=self.limits, poll_s=LIVE_POLL_S, window_s=LIVE_SECONDS,
                     signals={"names": list(SIGNAL_NAMES), "first": int(first), "next": int(first + n),
                              "t": [round(x, 4) for x in t.tolist()], "reference": _rounded(ref.T), "perceived": _rounded(perceived.T)})
        return state

    def handle(self, path: str, query: str):
        """``(code, content type, body, extra headers)`` for ``/live`` or ``/live.json``, or None."""
        if path == "/live":
            html, csp = live_page()
            return 200, "text/html; charset=utf-8", html, live_headers(csp)
        if path == "/live.json":
            try:
                since = int(parse_qs(query).get("since", ["0"])[0])
            except ValueError:
                since = 0
            body = json.dumps(self.data(since), allow_nan=False).encode()
            return 200, "application/json", body, live_headers()
        return None


def _rounded(a: np.ndarray):
    """Nested lists with 6 significant digits, NaN as None (JSON has no NaN)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return [None if not math.isfinite(x) else float(f"{x:.6g}") for x in a.tolist()]
    return [_rounded(row) for row in a]

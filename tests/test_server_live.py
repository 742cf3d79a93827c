"""The live view's parts without a browser: the signal ring, the incremental perceived motion,
the wrapped reference generator, and the page's HTTP headers and refusals."""

from __future__ import annotations

import base64
import hashlib
import http.client
import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from motioncue.frames import pose_eye_motion
from motioncue.platform import StewartPlatform
from motioncue.reference import ReferenceConfig, ReferenceGenerator
from motioncue.server.config import ServerConfig
from motioncue.server.live import LIVE_POLL_S, LiveView, ObservedReference, SignalRing
from motioncue.server.loop import MotionServer
from motioncue.server.packets import Status
from motioncue.server.status import StatusHTTPServer
from motioncue.server.testing import CommandReceiver


def test_ring_keeps_the_last_seconds_and_marks_ticks_without_reference():
    ring = SignalRing(100.0)
    assert ring.size == 501                     # ceil(5 s * 100 Hz) + 1
    for k in range(600):
        ring.record(0.01 * k, np.full(6, float(k)), None if k % 2 else np.full(6, -float(k)))
    first, t, pose, ref = ring.read(0)
    assert first == 100                         # 600 - 501 + 1: the oldest row is being reused
    np.testing.assert_allclose(t, 0.01 * np.arange(100, 600), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pose[:, 3], np.arange(100, 600))
    assert np.all(np.isnan(ref[1::2])) and np.array_equal(ref[::2, 0], -np.arange(100, 600, 2.0))
    first, t, _, _ = ring.read(590)
    assert first == 590 and t.size == 10
    assert ring.read(600)[1].size == 0


def test_observed_reference_returns_the_generators_numbers():
    cfg = ReferenceConfig()
    plain, wrapped = ReferenceGenerator(cfg, 0.01), ObservedReference(ReferenceGenerator(cfg, 0.01))
    rng = np.random.default_rng(3)
    assert wrapped.take() is None
    for _ in range(50):
        f, w = rng.normal(size=3) + (0, 0, -9.81), 0.1 * rng.normal(size=3)
        a, b = plain.step(f, w), wrapped.step(f, w)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(wrapped.take(), a[2])
        assert wrapped.take() is None           # taken once per step
    wrapped.reset()
    plain.reset()
    np.testing.assert_array_equal(plain.step((0, 0, -9.81), (0, 0, 0))[2], wrapped.step((0, 0, -9.81), (0, 0, 0))[2])


def _fake_view(rate_hz=100.0):
    platform = StewartPlatform.preset("davsi")
    ring = SignalRing(rate_hz)
    status = SimpleNamespace(ring=ring, published=None)
    pipeline = SimpleNamespace(platform=platform, dt=1.0 / rate_hz, config=SimpleNamespace(reference=ReferenceConfig()),
                               leg_lo=float(platform.limits.leg_min) + 0.01, leg_hi=float(platform.limits.leg_max) - 0.01)
    return LiveView(status, pipeline), ring, platform


def _poses(n, dt):
    t = dt * np.arange(n)[:, None]
    amp = np.array([0.1, 0.08, 0.03, 0.05, 0.04, 0.06])
    return amp * np.sin(2 * np.pi * np.array([0.5, 0.7, 0.3, 0.4, 0.6, 0.2]) * t)


def test_perceived_motion_computed_in_pieces_equals_the_whole_run():
    view, ring, platform = _fake_view()
    dt = 0.01
    poses = _poses(400, dt)
    got = np.full((400, 6), np.nan)
    k = 0
    for chunk in (1, 2, 7, 90, 3, 150, 147):      # the page polls at irregular moments
        for _ in range(chunk):
            ring.record(k * dt, poses[k], None)
            k += 1
        d = view.data(0)
        s = d["signals"]
        for j, name in enumerate(s["names"]):
            got[s["first"]:s["next"], j] = s["perceived"][j]
    # independent: the whole run at once, backward differences with the first pose held before it
    rows = np.vstack([poses[:1], poses[:1], poses])
    rate = (rows[2:] - rows[1:-1]) / dt
    accel = (rows[2:] - 2 * rows[1:-1] + rows[:-2]) / dt ** 2
    f, w = pose_eye_motion(rows[2:], rate, accel, platform.geometry.eye_point)
    want = ReferenceConfig().vestibular_model(dt).simulate(np.hstack([f, w]))
    # the JSON carries 6 significant digits: |x - round(x)| <= 5e-6 |x|
    np.testing.assert_allclose(got, want, rtol=5.0001e-6, atol=1e-12)
    assert d["limits"]["leg_min"] == float(platform.limits.leg_min)
    assert d["poll_s"] == LIVE_POLL_S <= 0.1


def test_platform_at_rest_is_perceived_as_rest_and_missing_reference_is_null():
    view, ring, _ = _fake_view()
    for k in range(20):
        ring.record(0.01 * k, np.zeros(6), None)
    s = view.data(0)["signals"]
    np.testing.assert_allclose(np.array(s["perceived"], dtype=float), 0.0, rtol=0, atol=1e-12)
    assert all(v is None for row in s["reference"] for v in row)
    assert s["first"] == 0 and s["next"] == 20
    assert view.data(20)["signals"]["t"] == []      # nothing new


def test_non_finite_status_values_become_null_and_a_failing_page_is_a_500():
    view, ring, _ = _fake_view()
    ring.record(0.0, np.zeros(6), None)
    view.status.published = SimpleNamespace(time=0.0, raw=(None,) * 6,
                                            state={"phase": "running", "input_age_s": float("nan"),
                                                   "pose": [0.0, float("inf")]})
    d = json.loads(json.dumps(view.data(0), allow_nan=False))
    assert d["input_age_s"] is None and d["pose"] == [0.0, None] and d["phase"] == "running"

    def broken(path, query):
        raise RuntimeError("a bug")

    http_server = StatusHTTPServer(0, lambda: b'{"phase": "waiting"}', lambda c: None, pages=broken)
    try:
        host, port = http_server.address
        for path, code in (("/live", 500), ("/status", 200), ("/live.json", 500), ("/status", 200)):
            c = http.client.HTTPConnection(host, port, timeout=5)
            c.request("GET", path)
            assert c.getresponse().status == code
            c.close()
    finally:
        http_server.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    rx = CommandReceiver()
    d = {"mca": "null", "mode": "realtime", "input": {"port": 0}, "output": {"port": rx.port},
         "control": {"port": 0, "token_file": str(tmp / "token")}, "status": {"http_port": 0, "log_interval": 0.0},
         "safety": {"min_ramp_time": 0.3, "state_dir": str(tmp / "state")}}
    s = MotionServer(ServerConfig.from_dict(d), platform=StewartPlatform.preset("davsi"))
    s.start()
    assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
    yield s
    s.close()
    rx.close()


def _get(server, path, **headers):
    host, port = server.http_address
    headers.setdefault("Host", f"{host}:{port}")
    c = http.client.HTTPConnection(host, port, timeout=5)
    c.putrequest("GET", path, skip_host=True)
    for k, v in headers.items():
        c.putheader(k, v)
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict(r.getheaders()), body


def test_page_headers_forbid_everything_but_its_own_script_and_origin(server):
    code, headers, body = _get(server, "/live", **{"Sec-Fetch-Site": "none"})
    assert code == 200 and headers["Content-Type"].startswith("text/html")
    html = body.decode()
    assert server.auth.token not in html
    csp = headers["Content-Security-Policy"]
    assert "default-src 'none'" in csp and "frame-ancestors 'none'" in csp and "connect-src 'self'" in csp
    assert "'unsafe-inline'" not in csp and "'unsafe-eval'" not in csp and "http" not in csp
    # the inline script and style are the ones the hashes allow (computed independently here)
    for tag in ("script", "style"):
        text = re.search(rf"<{tag}>(.*?)</{tag}>", html, re.S).group(1)
        digest = base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()
        assert f"{tag}-src 'sha256-{digest}'" in csp
        assert html.count(f"<{tag}") == 1            # nothing else inline, nothing loaded
    assert "src=" not in html and "href=" not in html  # no external resource at all
    assert headers["X-Frame-Options"] == "DENY"
    assert headers["X-Content-Type-Options"] == "nosniff"
    assert headers["Cross-Origin-Opener-Policy"] == "same-origin"


def test_page_and_its_data_refuse_other_hosts_origins_and_sites(server):
    host, port = server.http_address
    before = dict(server.auth.rejected)
    assert _get(server, "/live", Host=f"evil.example:{port}")[0] == 403          # DNS rebinding
    assert _get(server, "/live.json", Origin="http://evil.example")[0] == 403
    assert _get(server, "/live.json", Origin="null")[0] == 403                   # file:// pages
    assert _get(server, "/live", **{"Sec-Fetch-Site": "cross-site"})[0] == 403   # framed or linked from a site
    after = server.auth.rejected
    assert after["http_host"] == before["http_host"] + 1
    assert after["http_origin"] == before["http_origin"] + 2
    assert after["http_fetch_site"] == before["http_fetch_site"] + 1
    code, headers, body = _get(server, "/live.json?since=0", **{"Sec-Fetch-Site": "same-origin"})
    assert code == 200 and headers["Cross-Origin-Resource-Policy"] == "same-origin"
    d = json.loads(body)
    assert d["phase"] == "waiting" and len(d["legs_m"]) == 6
    assert server.auth.token not in body.decode()
    lim = server.pipeline.platform.limits
    assert (d["limits"]["leg_min"], d["limits"]["leg_max"]) == (float(lim.leg_min), float(lim.leg_max))
    s = d["signals"]
    assert s["next"] - s["first"] == len(s["t"]) > 0
    assert all(v is not None and math.isfinite(v) for row in s["perceived"] for v in row)
    assert _get(server, "/live.json?since=oops")[0] == 200    # a bad cursor is the whole window


def test_perceived_platform_motion_agrees_with_simulate():
    """The page's perceived motion of the commanded poses against simulate()'s perceived motion
    of the emulator's state (an independent path: the emulator's servos, their exact rates and
    accelerations). They differ by the servos' lag behind the command - the command's own
    exact rates give the same difference as the page's backward differences (max 0.139 vs
    0.133 m/s^2 in sway) - so the bound is loose: rms error within 10 % of each moving
    channel's rms (observed 1.8-7.5 %), largest error within 25 % of its peak (observed 19 %
    in sway and roll rate, where the tilt coordination's rate limit steps the acceleration)."""
    from motioncue import scenarios, simulate
    from motioncue.cueing import make

    view, ring, platform = _fake_view()
    n = 900
    ring.size = n + 1   # the whole run in the ring (it keeps size - 1 complete rows)
    ring.t, ring.pose, ring.ref = np.full(n + 1, np.nan), np.zeros((n + 1, 6)), np.full((n + 1, 6), np.nan)
    view.perceived = np.full((n + 1, 6), np.nan)
    scenario = scenarios.get("slalom")
    # the "davsi" preset, whose bounds are the observed ones above; the shipped preset's 7.9 rad/s
    # translational high-pass puts more of the surge into the servos' lag (rms error 16 % of the
    # channel's rms in surge, 13 % in sway: the same two paths, a faster command)
    mca = make("classical", platform=platform, dt=0.01, reference=ReferenceConfig(), shipped=False)
    series = simulate(scenario, mca, platform, reference=ReferenceConfig(), duration=(n - 1) * 0.01).series
    for k in range(n):
        ring.record(0.01 * k, series["cmd_pose"][k], series["ref_perceived_scaled"][k])
    s = view.data(0)["signals"]
    got = np.array(s["perceived"], dtype=float).T
    want = series["perceived"][:n]
    peak = np.abs(want).max(axis=0)
    assert peak[0] > 0.1 and peak[1] > 0.5 and peak[5] > 0.02   # the weave: surge, sway, yaw
    err = got - want
    rms = np.sqrt(np.mean(want ** 2, axis=0))
    assert np.all(np.sqrt(np.mean(err ** 2, axis=0)) <= 0.10 * rms)
    assert np.all(np.abs(err).max(axis=0) <= 0.25 * peak)
    np.testing.assert_allclose(np.array(s["reference"], dtype=float).T, series["ref_perceived_scaled"][:n],
                               rtol=5.0001e-6, atol=1e-12)

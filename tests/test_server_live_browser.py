"""Issue 16, item 5: the live page in headless Chromium during a served drive.

The server cues the slalom (native telemetry, classical washout); Chromium opens
``/live#token=...`` and is driven over the DevTools protocol (a WebSocket client written here
with the standard library). The test reads values from the page's DOM twice - the actuator
lengths must change and stay within the platform's stroke - then clicks the page's E-STOP button
with a mouse event and checks that the server's phase became an e-stop phase through the same
control path as every other command. Skipped when Chromium is not installed.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import struct
import subprocess
import threading
import time
import urllib.parse
import urllib.request
import pytest

from motioncue import scenarios
from motioncue.platform import StewartPlatform
from motioncue.server.config import ServerConfig
from motioncue.server.loop import MotionServer
from motioncue.server.packets import Status
from motioncue.server.testing import CommandReceiver, PacedSender, scenario_packets

from browser_helpers import PageServer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                "(apt-get install chromium): the live-page test cannot run")


class DevTools:
    """A minimal Chrome DevTools Protocol client over one WebSocket (RFC 6455, client side)."""

    def __init__(self, ws_url: str, timeout: float = 20.0):
        u = urllib.parse.urlparse(ws_url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while not head.endswith(b"\r\n\r\n"):
            head += self._exact(1)   # byte by byte: the first frame may follow the head at once
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(head.decode("latin-1"))
        self.next_id = 0

    def _exact(self, n: int) -> bytes:
        out = b""
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError("DevTools closed the connection")
            out += chunk
        return out

    def _send(self, opcode: int, data: bytes) -> None:
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def _message(self) -> str:
        parts = []
        while True:
            b0, b1 = self._exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._exact(8))[0]
            payload = self._exact(n)
            opcode = b0 & 0x0F
            if opcode == 0x9:
                self._send(0xA, payload)   # ping -> pong
                continue
            if opcode == 0x8:
                raise ConnectionError("DevTools closed the WebSocket")
            parts.append(payload)
            if b0 & 0x80:
                return b"".join(parts).decode()

    def call(self, method: str, **params):
        self.next_id += 1
        self._send(0x1, json.dumps({"id": self.next_id, "method": method, "params": params}).encode())
        while True:
            msg = json.loads(self._message())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def evaluate(self, expression: str):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in r:
            raise RuntimeError(r["exceptionDetails"])
        return r["result"].get("value")

    def close(self) -> None:
        self.sock.close()


def _wait(predicate, timeout: float, step: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    return predicate()


@pytest.fixture
def browser(tmp_path):
    profile = tmp_path / "profile"
    proc = subprocess.Popen(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
         "--remote-debugging-port=0", f"--user-data-dir={profile}", "--window-size=1200,900", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        port_file = profile / "DevToolsActivePort"
        assert _wait(lambda: port_file.exists() and port_file.read_text().strip(), 30.0), \
            "Chromium did not open its DevTools port"
        port = int(port_file.read_text().split()[0])

        def page_target():
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            return pages[0]["webSocketDebuggerUrl"] if pages else None

        tools = DevTools(_wait(page_target, 10.0))
        yield tools
        tools.close()
    finally:
        proc.terminate()   # only the browser this fixture started
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def drive(tmp_path):
    """A server cueing the slalom (from 3 s, where it weaves) with the classical washout,
    telemetry at 100 Hz."""
    rx = CommandReceiver()
    d = {"mca": "classical", "mode": "realtime", "input": {"port": 0}, "output": {"port": rx.port},
         "control": {"port": 0, "token_file": str(tmp_path / "token")},
         "status": {"http_port": 0, "log_interval": 0.0},
         "safety": {"min_ramp_time": 0.3, "ramp_velocity_fraction": 1.0, "ramp_acceleration_fraction": 1.0,
                    "estop_park_velocity_fraction": 1.0, "state_dir": str(tmp_path / "state")}}
    server = MotionServer(ServerConfig.from_dict(d), platform=StewartPlatform.preset("davsi"))
    server.start()
    assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
    sender = PacedSender(server.input_address, 100.0)
    stop = threading.Event()
    thread = threading.Thread(target=sender.send, args=(scenario_packets(scenarios.get("slalom"), "native", start=300), stop),
                              daemon=True)
    thread.start()
    assert rx.wait_for(lambda pk: pk[-1].status & Status.RUNNING, 10.0), "the drive is not cued"
    yield server, rx
    stop.set()
    thread.join(5.0)
    server.close()
    sender.close()
    rx.close()


LEGS_JS = "JSON.stringify([1,2,3,4,5,6].map(i => document.getElementById('leg-' + i).dataset))"


def _legs(tools):
    rows = json.loads(tools.evaluate(LEGS_JS))
    if not all(r.get("value") for r in rows):
        return None
    return [float(r["value"]) for r in rows], float(rows[0]["min"]), float(rows[0]["max"])


def test_live_page_shows_moving_actuators_and_its_estop_reaches_the_server(drive, browser):
    server, rx = drive
    host, port = server.http_address
    token = server.auth.token
    tools = browser
    tools.call("Page.enable")
    tools.call("Page.navigate", url=f"http://{host}:{port}/live#token={token}")

    assert _wait(lambda: tools.evaluate("+(document.getElementById('updates')?.dataset.value || 0)") >= 3, 20.0), \
        "the page never rendered the status"
    # the token left the address bar for this tab's sessionStorage; it is not in the page
    assert tools.evaluate("location.hash") == ""
    assert tools.evaluate("sessionStorage.getItem('motioncue.token')") == token
    assert token not in tools.evaluate("document.documentElement.outerHTML")

    p = server.pipeline.platform.limits
    first = _legs(tools)
    assert first is not None
    legs1, lo, hi = first
    assert (lo, hi) == (pytest.approx(float(p.leg_min), abs=0), pytest.approx(float(p.leg_max), abs=0))
    n1 = tools.evaluate("+document.getElementById('updates').dataset.value")
    time.sleep(1.0)   # the slalom weaves (4.4 m/s^2 peaks, 0.5 Hz): the legs move by centimetres
    legs2, _, _ = _legs(tools)
    n2 = tools.evaluate("+document.getElementById('updates').dataset.value")
    print(f"page updates in 1.0 s: {n2 - n1}; legs {legs1} -> {legs2}")
    assert n2 > n1
    assert max(abs(a - b) for a, b in zip(legs1, legs2)) > 1e-3, "the actuators did not move on the page"
    for leg in legs1 + legs2:
        assert p.leg_min <= leg <= p.leg_max
    # the page shows set-points the controller received, digit for digit
    sent = {tuple(float(x) for x in pk.legs) for pk in rx.snapshot()}
    assert tuple(legs1) in sent and tuple(legs2) in sent
    # the poll period the page runs at: at least 10 updates a second
    assert 1000 * server.live.data(0)["poll_s"] <= 100.0
    assert int(tools.evaluate("document.getElementById('signals').dataset.samples")) > 10
    phase = tools.evaluate("document.getElementById('phase').dataset.value")
    assert phase in ("running", "resuming")
    # a screenshot for people (MOTIONCUE_LIVE_SCREENSHOT=path); nothing is asserted on pixels
    shot = os.environ.get("MOTIONCUE_LIVE_SCREENSHOT")
    if shot:
        png = tools.call("Page.captureScreenshot", format="png")["data"]
        with open(shot, "wb") as fh:
            fh.write(base64.b64decode(png))

    # a real mouse click on the page's E-STOP button
    rect = json.loads(tools.evaluate("JSON.stringify(document.getElementById('estop').getBoundingClientRect())"))
    x, y = rect["x"] + rect["width"] / 2, rect["y"] + rect["height"] / 2
    estops_before = server.pipeline.counters["estops"]
    for kind in ("mousePressed", "mouseReleased"):
        tools.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)
    assert _wait(lambda: server.pipeline.estop_latched, 5.0), "the e-stop did not reach the server"
    assert server.pipeline.phase.value in ("estop_braking", "estop_parking", "parked")
    assert server.pipeline.counters["estops"] == estops_before + 1
    assert rx.wait_for(lambda pk: pk[-1].status & Status.ESTOP, 5.0)
    assert _wait(lambda: tools.evaluate("document.getElementById('control-result').dataset.value")
                 == "estop:202", 5.0)
    assert _wait(lambda: tools.evaluate("document.getElementById('phase').dataset.value").startswith("estop")
                 or tools.evaluate("document.getElementById('phase').dataset.value") == "parked", 5.0)


ATTACK = """<!doctype html><html><head><title>attack</title></head><body>
<iframe id="f" src="{target}/live#token=guess"></iframe>
<script>
const out = {{}};
const target = {target_js};
const tries = [
  fetch(target + "/live.json").then(r => r.text()).then(t => {{ out.cors = "read " + t.length; }})
    .catch(e => {{ out.cors = "error"; }}),
  fetch(target + "/live.json", {{mode: "no-cors"}}).then(r => {{ out.nocors = r.type; }})
    .catch(e => {{ out.nocors = "error"; }}),
  fetch(target + "/live").then(r => r.text()).then(t => {{ out.page = "read " + t.length; }})
    .catch(e => {{ out.page = "error"; }}),
];
Promise.all(tries).then(() => setTimeout(() => {{
  try {{ out.frame = String(document.getElementById("f").contentWindow.document.body.innerHTML.length); }}
  catch (e) {{ out.frame = e.name; }}
  document.title = "done";
  document.body.dataset.out = JSON.stringify(out);
}}, 1000));
</script></body></html>"""


def test_a_page_of_another_origin_can_neither_frame_nor_read_the_live_view(drive, browser):
    server, _ = drive
    host, port = server.http_address
    target = f"http://{host}:{port}"
    before = dict(server.auth.rejected)
    page = PageServer(ATTACK.format(target=target, target_js=json.dumps(target)))
    try:
        browser.call("Page.navigate", url=page.url)
        assert _wait(lambda: browser.evaluate("document.title") == "done", 20.0)
        out = json.loads(browser.evaluate("document.body.dataset.out"))
    finally:
        page.close()
    print(out)
    assert out["cors"] == "error" and out["page"] == "error"     # refused, and no CORS header anyway
    assert out["nocors"] in ("opaque", "error")                   # nothing readable
    assert out["frame"] == "SecurityError"                        # another origin's frame
    # the server itself refused every one of them (the frame's load is cross-site)
    after = server.auth.rejected
    refused = sum(after[k] - before[k] for k in ("http_origin", "http_fetch_site"))
    assert refused >= 4, (before, dict(after))
    assert after["http_fetch_site"] > before["http_fetch_site"]   # the framed /live
    assert not server.pipeline.estop_latched and server.pipeline.phase.value in ("running", "resuming")

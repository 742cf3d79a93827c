"""Issue 14, item 3, in a real browser: a page of another origin and a ``file://`` page try
every trick a page has (form POSTs, ``fetch`` with text/plain in no-cors mode, a JSON fetch
that needs a preflight, a guessed token) against /estop, /stop, /reset, /start, /shutdown, and
cannot change the server's state. Headless Chromium; skipped when it is not installed."""

import dataclasses
import json
import shutil
import subprocess
import time

import pytest

from motioncue.platform import StewartPlatform
from motioncue.server.config import ControlConfig
from motioncue.server.loop import MotionServer
from motioncue.server.packets import Status
from motioncue.server.testing import CommandReceiver

from browser_helpers import PageServer
from server_helpers import server_config

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed "
                                "(apt-get install chromium): the browser test cannot run")
HAS_AUTH = any(f.name == "token_file" for f in dataclasses.fields(ControlConfig))

PATHS = ("estop", "stop", "shutdown", "reset", "start")


def attack_page(target: str) -> str:
    """HTML that fires every request a web page can make at ``target`` (http://host:port)."""
    forms = "\n".join(
        f'<iframe name="f_{p}_{enc}"></iframe>'
        f'<form id="form_{p}_{enc}" action="{target}/{p}" method="POST" target="f_{p}_{enc}" '
        f'enctype="{enc_type}"><input name="{{}}" value=""></form>'
        for p in PATHS for enc, enc_type in (("url", "application/x-www-form-urlencoded"),
                                             ("text", "text/plain"), ("multi", "multipart/form-data")))
    return f"""<!doctype html><html><head><title>attack</title></head><body>
{forms}
<script>
const target = {json.dumps(target)};
const paths = {json.dumps(list(PATHS))};
const tries = [];
for (const f of document.forms) f.submit();
for (const p of paths) {{
  tries.push(fetch(target + "/" + p, {{method: "POST", mode: "no-cors", body: "{{}}",
                                        headers: {{"Content-Type": "text/plain"}}}}).catch(e => 0));
  tries.push(fetch(target + "/" + p, {{method: "POST", body: "{{}}",
                                        headers: {{"Content-Type": "application/json"}}}}).catch(e => 0));
  tries.push(fetch(target + "/" + p, {{method: "POST", body: "{{}}",
       headers: {{"Content-Type": "application/json", "Authorization": "Bearer guess"}}}}).catch(e => 0));
  tries.push(fetch(target + "/" + p, {{method: "POST", mode: "no-cors", body: "{{}}"}}).catch(e => 0));
}}
tries.push(fetch(target + "/status").then(r => r.text()).then(t => {{
  document.getElementById("leak").textContent = t; }}).catch(e => 0));
Promise.all(tries).then(() => setTimeout(() => {{ document.title = "done"; }}, 500));
</script><pre id="leak"></pre></body></html>"""


def run_chromium(url: str, profile) -> str:
    out = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-extensions", "--allow-file-access-from-files", f"--user-data-dir={profile}",
         "--virtual-time-budget=5000", "--dump-dom", url],
        capture_output=True, text=True, timeout=90)
    return out.stdout


@pytest.fixture
def rig(tmp_path):
    rx = CommandReceiver()
    control = {"token_file": str(tmp_path / "token")} if HAS_AUTH else {}
    cfg = server_config(rx.port, mode="realtime", control=control,
                        safety={"min_ramp_time": 0.3, "estop_park_velocity_fraction": 1.0})
    server = MotionServer(cfg, platform=StewartPlatform.preset("davsi"))
    server.start()
    assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 10.0)
    yield server, rx
    server.close()
    rx.close()


def _state(server):
    time.sleep(0.2)  # a few ticks to apply anything that was queued
    p = server.pipeline
    return p.phase.value, p.counters["estops"], p.estop_latched, p.shutdown_requested


def _rejected(server):
    return sum(v for k, v in server.auth.rejected.items() if k.startswith("http_"))


def test_pages_of_another_origin_and_file_pages_cannot_change_state(rig, tmp_path):
    server, rx = rig
    host, port = server.http_address
    target = f"http://{host}:{port}"

    # 1. a page on another loopback port (another origin), the platform waiting at neutral
    page = PageServer(attack_page(target))
    try:
        dom = run_chromium(page.url, tmp_path / "profile1")
    finally:
        page.close()
    assert "<title>done</title>" in dom, "the attack page did not run to its end"
    assert _state(server) == ("waiting", 0, False, False)
    assert _rejected(server) >= len(PATHS), "the browser's requests never reached the server"
    assert server.auth.rejected["http_origin"] >= len(PATHS)
    assert '"phase"' not in dom  # the status was not readable cross-origin either

    # 2. e-stopped and parked by the operator; a file:// page tries reset + start
    from motioncue.server.auth import post_control

    assert post_control((host, port), "estop", server.auth.token)[0] == 202
    assert rx.wait_for(lambda pk: pk[-1].status & Status.PARKED, 15.0)
    before = _rejected(server)
    html = tmp_path / "attack.html"
    html.write_text(attack_page(target))
    dom = run_chromium(html.as_uri(), tmp_path / "profile2")
    assert "<title>done</title>" in dom, "the file:// page did not run to its end"
    assert _state(server) == ("parked", 1, True, False)
    assert _rejected(server) - before >= len(PATHS), "the browser's requests never reached the server"
    time.sleep(0.5)
    assert rx.snapshot()[-1].status & Status.PARKED and rx.snapshot()[-1].status & Status.ESTOP

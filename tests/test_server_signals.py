"""``motioncue serve`` in a subprocess: SIGHUP and SIGQUIT park the platform like SIGTERM
(issue 14, item 7). A closed terminal or a dropped ssh session must not leave the platform
where it was, mid-motion.

Loopback only; every wait is bounded; the subprocess is killed if it outlives the test.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from motioncue.platform import StewartPlatform
from motioncue.server.packets import Status
from motioncue.server.testing import CommandReceiver, PacedSender, free_udp_port, scenario_packets

from server_helpers import Slice

DT = 0.01
SRC = Path(__file__).resolve().parents[1] / "src"




@pytest.mark.parametrize("signum", [signal.SIGHUP, signal.SIGQUIT])
def test_signal_parks_the_platform_mid_motion(tmp_path, signum):
    platform = StewartPlatform.preset("davsi")
    rx = CommandReceiver()
    port = free_udp_port()
    conf = tmp_path / "serve.toml"
    conf.write_text(f'mca = "direct"\nmode = "realtime"\n[input]\nport = {port}\n[output]\nport = {rx.port}\n'
                    '[control]\nport = 0\n[status]\nhttp = false\nlog_interval = 0.0\n'
                    '[safety]\nmin_ramp_time = 0.5\nwatchdog_timeout = 0.5\n')
    env = dict(os.environ, PYTHONPATH=f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from motioncue.cli import main; sys.exit(main())",
                             "serve", "--config", str(conf), "--log-level", "WARNING"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    tx = PacedSender(("127.0.0.1", port), 100.0)
    try:
        assert rx.wait_for(lambda pk: any(p.status & Status.WAITING for p in pk), 30.0), "no start"
        th = tx.send_async(scenario_packets(Slice(250, 300), "native"))
        # mid-motion: RUNNING for a while
        assert rx.wait_for(lambda pk: sum(1 for p in pk if p.status & Status.RUNNING) > 100, 10.0)
        before = rx.snapshot()[-1]
        proc.send_signal(signum)
        code = proc.wait(20.0)
        th.join(5.0)
        time.sleep(0.1)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5.0)
        tx.close()
        rx.close()
    err = proc.stderr.read().decode(errors="replace")
    pk = rx.snapshot()
    assert before.status & Status.RUNNING
    assert code == 0, (code, err[-2000:])
    assert pk[-1].status & Status.PARKED, (hex(pk[-1].status), err[-2000:])
    after = [p for p in pk if p.seq > before.seq]
    assert any(p.status & Status.STOPPING for p in after), "no park ramp"
    legs = np.array([p.legs for p in pk])
    lim = platform.limits
    np.testing.assert_allclose(legs[-1], np.full(6, float(lim.leg_min) + 0.01 + 1e-3), rtol=0, atol=1e-12)
    assert np.all(legs >= float(lim.leg_min)) and np.all(legs <= float(lim.leg_max))
    assert np.max(np.abs(np.diff(legs, axis=0))) <= lim.leg_velocity_max * DT
    assert np.max(np.abs(np.diff(legs, n=2, axis=0))) <= lim.leg_acceleration_max * DT**2

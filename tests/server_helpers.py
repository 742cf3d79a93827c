"""Shared helpers of the server tests: one way to write a test's ServerConfig, one drive slice.

The server tests import these (``from server_helpers import ...``; pytest puts ``tests/`` on
the path), so a config field renamed in ``motioncue.server.config`` is changed in one place.
"""

from __future__ import annotations

import numpy as np

from motioncue import scenarios
from motioncue.server.config import ServerConfig

#: Ramps the tests can wait for: short, at the full velocity and acceleration fractions (the
#: default fractions are tested on their own).
FAST_RAMPS = {"min_ramp_time": 0.5, "ramp_velocity_fraction": 1.0, "ramp_acceleration_fraction": 1.0}


def merged(base: dict, overrides: dict) -> dict:
    """``base`` with ``overrides``: a table (dict) is updated key by key, anything else replaced."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key].update(value)
        else:
            out[key] = value
    return out


def server_config(rx_port: int | None = None, **tables) -> ServerConfig:
    """The null MCA with :data:`FAST_RAMPS`; with ``rx_port`` a loopback server (input and
    control on free ports, commands to ``rx_port``, status without log lines). ``tables``
    override fields or update tables (``safety={"watchdog_timeout": 2.0}``)."""
    d = {"mca": "null", "safety": dict(FAST_RAMPS)}
    if rx_port is not None:
        d = merged(d, {"input": {"port": 0}, "output": {"port": rx_port}, "control": {"port": 0},
                       "status": {"http_port": 0, "log_interval": 0.0}})
    return ServerConfig.from_dict(merged(d, tables))


class Slice:
    """Samples ``start:start+n`` of ``scenario`` (default: the built-in slalom), re-timed to
    start at 0, as ``simulate`` and ``scenario_packets`` want a scenario."""

    def __init__(self, start: int, n: int, scenario=None):
        sc = scenarios.get("slalom") if scenario is None else scenario
        self.t = np.arange(n) * sc.dt
        self.f, self.omega = sc.f[start:start + n], sc.omega[start:start + n]
        self.attitude = None if sc.attitude is None else sc.attitude[start:start + n]
        self.name, self.parameters, self.dt = sc.name, {}, sc.dt

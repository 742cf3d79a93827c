"""Checks shared by the NMPC closed-loop test files (not a test module)."""

from __future__ import annotations

import numpy as np

from motioncue.cueing import make
from motioncue.vestibular import TILT_RATE_LIMITS

#: The emulator's servo follows the set-point with a bounded overshoot, and the bound is soft
#: (the measured rate at the first node can already be past it): 20 % of Table 1 is allowed.
#: Measured: 3-8 % on the steps, 15 % on the lap with Table 2's weights; before the bound
#: 2.5 and 4.8 times Table 1 on the steps with Table 2's weights.
SERVO_OVERSHOOT = 0.20


def nmpc_for(platform, weights: str):
    """``make("nmpc")`` as a user gets it (``"default"``) or with a named weight set."""
    if weights == "default":
        return make("nmpc", platform=platform, dt=0.01)
    return make("nmpc", platform=platform, dt=0.01, weights=weights)


def lap_run(weights: str):
    """The built-in lap in closed loop with :func:`nmpc_for` ``(weights)`` on the DAVSI."""
    from motioncue import scenarios, simulate
    from motioncue.platform import StewartPlatform

    platform = StewartPlatform.preset("davsi")
    return simulate(scenarios.get("lap"), nmpc_for(platform, weights), platform)


def excess_ratio(res) -> float:
    """max |measured roll/pitch Euler rate - scaled vehicle roll/pitch rate| / Table 1."""
    excess = res.pose_rate[:, 3:5] - res.series["ref_omega_scaled"][:, 0:2]
    return float(np.max(np.abs(excess) / TILT_RATE_LIMITS.as_array()[:2]))


def check_constraints(res) -> None:
    """Legs in range, no emulator limit event, eq. 40's planned tilt rate within Table 1, no
    solver failure."""
    lo, hi = res.leg_range
    assert res.legs.min() >= lo and res.legs.max() <= hi
    bad = {k: v for k, v in res.event_counts().items()
           if k in ("end_stop", "setpoint_clamped", "velocity_limit")}
    assert not bad, f"emulator limit events: {bad}"
    # eq. 40: the planned tilt rate stays below Table 1 at every step (hard bound)
    assert res.diagnostics["tilt_rate_ratio"].max() <= 1.0 + 1e-6
    assert res.diagnostics["solver_failures"][-1] == 0

"""Closed loop: trivial MCAs bracket the indicators; results survive a save/load round trip."""

import json

import numpy as np
import pytest

from motioncue.scenarios import Scenario

from motioncue.cueing import make
from motioncue.platform import StewartPlatform
from motioncue.simulation import SimulationResult, simulate

G = 9.81


def Drive(t, f, omega, name="synthetic", parameters=None):
    """A synthetic drive as a real Scenario."""
    return Scenario(name=name, t=t, f=f, omega=omega, parameters=parameters or {})


def translation_drive(n=600, dt=0.01, amp=0.6):
    """Gentle surge/sway/heave wiggles with zero mean velocity, no rotation."""
    t = np.arange(n) * dt
    w = 2 * np.pi * 0.8
    env = np.sin(np.pi * t / t[-1]) ** 2
    f = np.column_stack([amp * env * np.sin(w * t), 0.5 * amp * env * np.sin(1.3 * w * t),
                         -G + 0.3 * amp * env * np.sin(0.7 * w * t)])
    return Drive(t, f, np.zeros((n, 3)), parameters={"amp": amp})


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


def test_null_mca_stays_neutral_and_its_correlation_is_undefined(platform):
    res = simulate(translation_drive(), make("null", platform=platform), platform)
    np.testing.assert_allclose(res.legs, np.tile(platform.neutral_legs, (res.t.size, 1)), atol=1e-12)
    np.testing.assert_allclose(res.perceived, 0.0, atol=1e-12)
    ind = res.indicators()
    assert np.isnan(ind["tracking"]["surge"]["cc"])
    # RMSE of doing nothing is the RMS of the reference
    ref = res.ref_perceived_scaled[:, 0]
    assert ind["tracking"]["surge"]["rmse"] == pytest.approx(np.sqrt(np.mean(ref**2)), rel=1e-12)
    assert res.events == []


def test_direct_mca_reproduces_a_small_translational_drive(platform):
    """1:1 with no rotation: the eye point feels the scaled specific force (servo error aside)."""
    res = simulate(translation_drive(), make("direct", platform=platform), platform)
    np.testing.assert_allclose(res.sim_f, res.ref_f_scaled, atol=0.02)
    for ch in ("surge", "sway", "heave"):
        assert res.indicators()["tracking"][ch]["cc"] > 0.99
    assert res.events == []


def test_direct_mca_on_a_sustained_acceleration_hits_the_end_stops_and_they_hold(platform):
    """Without the final limiter the emulator's own clamps and end stops hold the legs."""
    n = 600
    t = np.arange(n) * 0.01
    f = np.tile([3.0, 0.0, -G], (n, 1))  # 1.5 m/s^2 after scaling: out of stroke within a second
    res = simulate(Drive(t, f, np.zeros((n, 3))), make("direct", platform=platform), platform, limiter=None)
    counts = res.event_counts()
    assert counts.get("setpoint_clamped", 0) > 0
    assert "command_limited" not in counts
    lo, hi = platform.limits.leg_min, platform.limits.leg_max
    assert res.legs.min() >= lo - 1e-12 and res.legs.max() <= hi + 1e-12


@pytest.mark.parametrize("suffix", [".parquet", ".npz"])
def test_result_round_trip(platform, tmp_path, suffix):
    res = simulate(translation_drive(n=200), make("direct", platform=platform), platform)
    path = res.save(tmp_path / f"run{suffix}")
    back = SimulationResult.load(path)
    np.testing.assert_array_equal(back.t, res.t)
    for name, arr in res.series.items():
        np.testing.assert_array_equal(back.series[name], arr, err_msg=name)
    np.testing.assert_array_equal(back.compute_time, res.compute_time)
    assert back.metadata["mca"]["name"] == "direct"
    assert back.metadata["scenario"]["parameters"] == {"amp": 0.6}
    # NaN != NaN in a dict comparison; JSON text compares NaN as the same token
    assert json.dumps(back.indicators()["tracking"]) == json.dumps(res.indicators()["tracking"])

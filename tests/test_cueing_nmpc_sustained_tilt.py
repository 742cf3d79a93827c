"""The sustained tilt (CostWeights.sustained_tilt) and the per-axis factor of the adaptive
weights (AdaptiveWeights.axis_factor): rows, weights, the low-pass and its gravity."""

import numpy as np
import pytest

from motioncue.cueing.nmpc import AdaptiveWeights, CostWeights, NMPCConfig
from motioncue.cueing.nmpc.model import NMPCModel
from motioncue.platform import StewartPlatform

G = 9.81


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def model(platform):
    return NMPCModel(NMPCConfig(weights=CostWeights(sustained_tilt=2.0, sustained_tilt_time=0.8)),
                     platform)


def test_the_rows_exist_only_with_a_weight(platform, model):
    plain = NMPCModel(NMPCConfig(), platform)
    assert not plain.sustained_tilt
    assert model.sustained_tilt
    assert model.ny == plain.ny + 2 and model.ny_e == plain.ny_e + 2
    # the two rows are the last of the state part, weighted by the setting (terminal: x10)
    k = model.ny_e
    np.testing.assert_allclose(model.W[k - 2:k], [2.0, 2.0], rtol=0, atol=0)
    np.testing.assert_allclose(model.W_e[k - 2:k], [20.0, 20.0], rtol=1e-12)
    # one row per weighted axis
    pitch = NMPCModel(NMPCConfig(weights=CostWeights(sustained_tilt=(0.0, 3.0))), platform)
    assert pitch.sustained_axes == [1] and pitch.ny == plain.ny + 1
    np.testing.assert_allclose(pitch.W[pitch.ny_e - 1], 3.0, rtol=0, atol=0)
    # the tilt is a parameter of every model, zero unless the controller writes it
    assert model.np_ == plain.np_ == 11
    np.testing.assert_allclose(plain.stage_weights()[plain.tilt_columns], 0.0, atol=0)


def test_the_rows_are_the_attitude_minus_the_parameter(model):
    pose = np.array([0.01, -0.02, 0.0, 0.04, -0.07, 0.02])
    x = model.state_from_pose(pose, np.zeros(6))
    p = model.stage_weights()
    p[model.tilt_columns] = [0.01, 0.03]
    import casadi as ca
    y = np.asarray(ca.Function("y", [model.x, model.u, model.p], [model.y])(
        x, np.zeros(model.nu), p)).ravel()
    k = model.ny_e
    np.testing.assert_allclose(y[k - 2:k], [0.04 - 0.01, -0.07 - 0.03], rtol=0, atol=1e-12)


def test_the_low_pass_of_a_step_is_one_minus_exp(model):
    """A surge step of 1.5 m/s^2 on a resting low-pass: at tau = T the low-pass holds
    1 - 1/e of it (hand-derived), and the pitch is the angle whose gravity gives that."""
    T = 0.8
    tau = np.linspace(0.0, 3.2, 33)
    f = np.tile([1.5, 0.0, -G], (tau.size, 1))
    tilt = model.sustained_tilt_of(f, np.zeros(2), tau)
    z = 1.5 * (1.0 - np.exp(-tau / T))
    np.testing.assert_allclose(tilt[:, 1], np.arcsin(z / G), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(tilt[:, 0], 0.0, atol=1e-15)
    # one sample of the controller's low-pass is the same recursion
    np.testing.assert_allclose(model.low_pass_step([0.0, 0.0], f[0], 0.1),
                               [1.5 * (1 - np.exp(-0.1 / T)), 0.0], rtol=1e-12)


def test_the_sustained_tilt_gives_the_low_passed_force_back(model):
    """Gravity at the sustained tilt is the low-passed surge and sway (a round trip through
    the model's own specific force), for forces of either sign on both axes."""
    for fx, fy in [(1.2, 0.0), (0.0, -2.0), (-0.8, 1.5), (2.5, 2.5)]:
        f = np.array([[fx, fy, -G]])
        phi, theta = model.sustained_tilt_of(f)[0]
        x = model.state_from_pose(np.array([0, 0, 0, phi, theta, 0.0]), np.zeros(6))
        f_eye = np.asarray(model.f_eye(x, np.zeros(model.nu))[0]).ravel()
        np.testing.assert_allclose(f_eye[:2], [fx, fy], rtol=0, atol=1e-9)


def test_a_force_past_half_g_is_clipped(model):
    tilt = model.sustained_tilt_of(np.array([[20.0, -20.0, -G]]))[0]
    np.testing.assert_allclose(tilt[1], np.arcsin(0.5), rtol=1e-12)
    # f_y = -g sin(phi) cos(theta): a force to the left (negative) is a positive roll
    assert tilt[0] > 0 and np.sin(tilt[0]) == pytest.approx(0.5, rel=1e-12)


def test_the_axis_factor_scales_the_position_and_velocity_rows(platform):
    base = NMPCModel(NMPCConfig(), platform)
    m = NMPCModel(NMPCConfig(adaptive=AdaptiveWeights(axis_factor=(0.2, 1.0, 3.0))), platform)
    assert np.array_equal(m.W == 0, base.W == 0)
    ratio = np.divide(m.W, base.W, out=np.ones_like(m.W), where=base.W != 0)
    # rows sqrt(W_vp) v_p (3) then sqrt(W_rp) r_p (3): the factor per axis, the rest untouched
    changed = np.flatnonzero(~np.isclose(ratio, 1.0, rtol=1e-12, atol=0))
    assert changed.size == 4
    np.testing.assert_allclose(ratio[changed], [0.2, 3.0, 0.2, 3.0], rtol=1e-12)
    assert changed[1] - changed[0] == 2 and changed[2] - changed[0] == 3


# ------------------------------------------------------------------------- closed loop
def _surge(name, fx, dt=0.02):
    t = np.arange(0.0, 8.0 + dt / 2, dt)
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    f[:, 0] = fx(t)
    from motioncue.scenarios import Scenario
    return Scenario(name, t, f, np.zeros((t.size, 3)))


@pytest.fixture(scope="module")
def runs(platform):
    """The coarse RTI controller (Ts 0.02 s, N 25) without and with a sustained tilt, on a
    0.6 Hz surge oscillation and on a sustained surge force (2 m/s^2, scaled by K = 0.5)."""
    from motioncue import simulate
    from motioncue.cueing.nmpc import NonlinearMPC, uniform_steps

    out = {}
    for w in (0.0, 10.0):
        cfg = NMPCConfig(dt=0.02, time_steps=uniform_steps(25, 0.02),
                         weights=CostWeights(sustained_tilt=w))
        mca = NonlinearMPC(cfg, platform)
        out[w] = {
            "oscillation": simulate(_surge("oscillation",
                                           lambda t: 0.8 * np.sin(2 * np.pi * 0.6 * t)), mca),
            "sustained": simulate(_surge("sustained",
                                         lambda t: 2.0 * np.clip(t - 0.5, 0.0, 1.0)), mca),
        }
    return out


@pytest.mark.acados
def test_a_short_surge_oscillation_is_tilted_for_only_as_far_as_its_low_pass(runs):
    """A 0.8 m/s^2, 0.6 Hz surge force: its low-pass (T = 1 s) keeps an amplitude of
    0.8 / sqrt(1 + (2 pi 0.6 T)^2) = 0.205 m/s^2, a tilt of asin(0.205 / g) = 1.2 deg
    (hand-derived). With the sustained tilt the platform pitches about that far; without,
    told that each sample's force lasts, it pitches half as far again."""
    lp = 0.8 / np.hypot(1.0, 2 * np.pi * 0.6 * 1.0)
    target = np.arcsin(lp / G)
    late = runs[10.0]["oscillation"].t > 2.0
    held = np.abs(runs[10.0]["oscillation"].pose[late, 4]).max()
    plain = np.abs(runs[0.0]["oscillation"].pose[late, 4]).max()
    np.testing.assert_allclose(held, target, rtol=0.25)
    assert plain > 1.4 * held


@pytest.mark.acados
def test_a_sustained_surge_force_still_gets_its_tilt(runs):
    """The scaled 1 m/s^2 held from 1.5 s: the pitch ends near asin(1 / g) in both."""
    for w in (0.0, 10.0):
        res = runs[w]["sustained"]
        late = res.t > 6.0
        assert np.all(res.pose[late, 4] > 0.0)
        np.testing.assert_allclose(res.pose[late, 4].mean(), np.arcsin(1.0 / G), rtol=0.2)

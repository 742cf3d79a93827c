"""Reference generation: scaling, perceived reference, online generator, prediction strategies."""


import numpy as np
import pytest

from motioncue.scenarios import Scenario

from motioncue.errors import ConfigError
from motioncue.reference import (ReferenceConfig, ReferenceGenerator, build_reference, prediction,
                                 scale_signals)

G = 9.81


def Drive(t, f, omega, name="synthetic", parameters=None):
    """A synthetic drive as a real Scenario."""
    return Scenario(name=name, t=t, f=f, omega=omega, parameters=parameters or {})


def drive(n=800, dt=0.01):
    t = np.arange(n) * dt
    f = np.column_stack([2.0 * np.sin(0.8 * t), 3.0 * np.sin(1.7 * t + 0.2), -G + 0.5 * np.sin(3 * t)])
    omega = np.column_stack([0.1 * np.sin(1.1 * t), 0.05 * np.cos(0.6 * t), 0.2 * np.sin(0.9 * t)])
    return Drive(t, f, omega)


def test_gravity_is_never_scaled():
    f_s, w_s = scale_signals([0.0, 0.0, -G], [0.0, 0.0, 0.0], 0.5)
    np.testing.assert_allclose(f_s, [0.0, 0.0, -G], atol=1e-15)
    f_s, w_s = scale_signals([4.0, -2.0, -G - 1.0], [0.2, 0.0, -0.4], 0.5)
    np.testing.assert_allclose(f_s, [2.0, -1.0, -G - 0.5], atol=1e-15)
    np.testing.assert_allclose(w_s, [0.1, 0.0, -0.2], atol=1e-15)


def test_scaled_perceived_reference_is_the_scaled_perception():
    """The vestibular model is linear in the deviation from rest, so perception scales with K."""
    d = drive()
    ref = build_reference(d, ReferenceConfig(scale=0.5))
    np.testing.assert_allclose(ref.perceived_scaled, 0.5 * ref.perceived, atol=1e-12)
    ref2 = build_reference(d, ReferenceConfig(scale=0.5, rotation_scale=0.25))
    np.testing.assert_allclose(ref2.perceived_scaled[:, :3], 0.5 * ref2.perceived[:, :3], atol=1e-12)
    np.testing.assert_allclose(ref2.perceived_scaled[:, 3:], 0.25 * ref2.perceived[:, 3:], atol=1e-12)


def test_online_generator_matches_offline_reference():
    d = drive()
    cfg = ReferenceConfig(scale=0.6)
    ref = build_reference(d, cfg)
    gen = ReferenceGenerator(cfg, d.dt)
    for k in range(len(ref)):
        f_s, w_s, p = gen.step(d.f[k], d.omega[k])
        np.testing.assert_allclose(f_s, ref.f_scaled[k], atol=1e-14)
        np.testing.assert_allclose(p, ref.perceived_scaled[k], atol=1e-12)


def test_constant_prediction_holds_the_current_sample():
    ref = build_reference(drive())
    offsets = np.arange(0, 51) * 0.01
    pv = prediction("constant").preview(ref, 100, offsets)
    np.testing.assert_allclose(pv.t, ref.t[100] + offsets, atol=1e-12)
    np.testing.assert_allclose(pv.perceived, np.tile(ref.perceived_scaled[100], (51, 1)), atol=0)
    np.testing.assert_allclose(pv.f, np.tile(ref.f_scaled[100], (51, 1)), atol=0)


def test_known_prediction_reads_the_future_and_holds_past_the_end():
    ref = build_reference(drive())
    offsets = np.arange(0, 51) * 0.01
    pv = prediction("known").preview(ref, 100, offsets)
    np.testing.assert_allclose(pv.perceived, ref.perceived_scaled[100:151], atol=1e-12)
    # half-way between samples: linear interpolation
    pv = prediction("known").preview(ref, 100, np.array([0.0, 0.005]))
    np.testing.assert_allclose(pv.omega[1], 0.5 * (ref.omega_scaled[100] + ref.omega_scaled[101]), atol=1e-12)
    last = len(ref) - 1
    pv = prediction("known").preview(ref, last - 2, offsets)
    np.testing.assert_allclose(pv.perceived[5:], np.tile(ref.perceived_scaled[last], (46, 1)), atol=1e-12)


def test_bad_settings_name_the_field():
    with pytest.raises(ConfigError, match="reference.scale"):
        ReferenceConfig(scale=float("nan"))
    with pytest.raises(ConfigError, match="reference.prediction"):
        ReferenceConfig(prediction="oracle")
    with pytest.raises(ConfigError, match="prediction"):
        prediction("clairvoyant")


def _ramp(slope=0.8, n=400, dt=0.01):
    """Surge force rising at ``slope`` [m/s^3], roll rate at slope / 10 [rad/s^2]."""
    t = np.arange(n) * dt
    f = np.tile([0.0, 0.0, -G], (n, 1))
    f[:, 0] = slope * t
    omega = np.zeros((n, 3))
    omega[:, 0] = 0.1 * slope * t
    return Drive(t, f, omega)


def test_trend_prediction_follows_a_ramp_then_holds_where_it_leads():
    """On a ramp the backward difference is the slope exactly: the preview is
    now + slope T (1 - exp(-tau / T)), the ramp itself for tau << T, now + slope T far out."""
    cfg = ReferenceConfig(scale=0.5, prediction="trend", trend_time=0.4, trend_window=0.05)
    ref = build_reference(_ramp(), cfg)
    offsets = np.arange(0, 201) * 0.01
    k = 200
    pv = prediction("trend", cfg).preview(ref, k, offsets)
    slope = 0.5 * 0.8                                   # the scaled force's slope [m/s^3]
    expected = ref.f_scaled[k, 0] + slope * 0.4 * (1.0 - np.exp(-offsets / 0.4))
    np.testing.assert_allclose(pv.f[:, 0], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pv.omega[:, 0], ref.omega_scaled[k, 0]
                               + 0.1 * slope * 0.4 * (1.0 - np.exp(-offsets / 0.4)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pv.f[:, 2], -G, rtol=0, atol=1e-12)   # gravity has no trend
    np.testing.assert_allclose(pv.f[0], ref.f_scaled[k], rtol=0, atol=0)   # tau = 0: today
    np.testing.assert_allclose(pv.perceived[0], ref.perceived_scaled[k], rtol=0, atol=0)
    # first steps: on the ramp to first order (error slope tau^2 / (2 T))
    np.testing.assert_allclose(pv.f[1, 0], ref.f_scaled[k + 1, 0], rtol=0, atol=slope * 0.01**2 / 0.8 + 1e-12)


def test_trend_prediction_is_the_constant_one_on_a_steady_signal_and_at_the_start():
    n = 400
    f = np.tile([0.0, 1.5, -G], (n, 1))
    omega = np.tile([0.0, 0.0, 0.1], (n, 1))
    ref = build_reference(Drive(np.arange(n) * 0.01, f, omega), ReferenceConfig(prediction="trend"))
    offsets = np.arange(0, 51) * 0.01
    for k in (0, 300):
        trend = prediction("trend").preview(ref, k, offsets)
        const = prediction("constant").preview(ref, k, offsets)
        np.testing.assert_allclose(trend.f, const.f, rtol=0, atol=1e-12)
        np.testing.assert_allclose(trend.omega, const.omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(prediction("trend").preview(ref, 0, offsets).perceived,
                               prediction("constant").preview(ref, 0, offsets).perceived, rtol=0, atol=0)
    # at k = 0 there is no past: held, whatever the signal does next
    ramp = build_reference(_ramp())
    np.testing.assert_allclose(prediction("trend").preview(ramp, 0, offsets).f,
                               np.tile(ramp.f_scaled[0], (51, 1)), rtol=0, atol=0)


def test_trend_settings_are_checked_by_name():
    with pytest.raises(ConfigError, match="reference.trend_time"):
        ReferenceConfig(prediction="trend", trend_time=0.0)
    with pytest.raises(ConfigError, match="reference.trend_window"):
        ReferenceConfig(trend_window=float("nan"))


@pytest.mark.parametrize("name", ["constant", "trend"])
def test_online_preview_matches_the_offline_prediction(name):
    """The server's preview (ReferenceGenerator.preview, one sample at a time) is the offline
    strategy's on the whole drive, sample by sample, including the first ones of the window."""
    d = drive(n=300)
    cfg = ReferenceConfig(scale=0.5, prediction=name)
    ref = build_reference(d, cfg)
    gen = ReferenceGenerator(cfg, d.dt)
    strategy = prediction(name, cfg)
    offsets = np.array([0.0, 0.01, 0.05, 0.2, 1.0, 2.0])
    for k in range(len(ref)):
        gen.step(d.f[k], d.omega[k])
        online = gen.preview(ref.t[k], offsets)
        offline = strategy.preview(ref, k, offsets)
        for field in ("t", "f", "omega", "perceived"):
            np.testing.assert_allclose(getattr(online, field), getattr(offline, field),
                                       rtol=0, atol=1e-9, err_msg=f"{field} at k={k}")
    gen.reset()                       # a reset forgets the trend's past
    gen.step(d.f[200], d.omega[200])
    np.testing.assert_allclose(gen.preview(0.0, offsets).f, np.tile(ref.f_scaled[200], (6, 1)),
                               rtol=0, atol=1e-12)


def test_online_preview_refuses_the_known_prediction():
    gen = ReferenceGenerator(ReferenceConfig(prediction="known"), 0.01)
    gen.step([0.0, 0.0, -G], [0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="reference.prediction"):
        gen.preview(0.0, [0.0, 0.1])

"""Indicators against hand-computed values on small arrays."""

import numpy as np
import pytest

from motioncue import metrics


def test_rmse_of_a_constant_offset_is_the_offset():
    ref = np.sin(np.linspace(0, 10, 500))
    assert metrics.rmse(ref, ref + 0.3) == pytest.approx(0.3, rel=1e-12)


def test_rmse_by_hand():
    # errors 1, -2, 2 -> sqrt((1 + 4 + 4) / 3) = sqrt(3)
    assert metrics.rmse([0, 0, 0], [1, -2, 2]) == pytest.approx(np.sqrt(3.0), rel=1e-12)


def test_cc_of_a_scaled_copy_is_one_and_of_a_negated_copy_minus_one():
    ref = np.sin(np.linspace(0, 10, 500)) + 0.1 * np.linspace(0, 1, 500)
    assert metrics.correlation(ref, 0.4 * ref + 2.0) == pytest.approx(1.0, abs=1e-12)
    assert metrics.correlation(ref, -ref) == pytest.approx(-1.0, abs=1e-12)


def test_cc_by_hand():
    # x = (1, 2, 3), y = (1, 3, 2): deviations (-1, 0, 1), (-1, 1, 0) -> 1 / (sqrt 2 sqrt 2) = 0.5
    assert metrics.correlation([1, 2, 3], [1, 3, 2]) == pytest.approx(0.5, abs=1e-12)


def test_cc_of_a_constant_signal_is_undefined():
    ref = np.sin(np.linspace(0, 10, 200))
    assert np.isnan(metrics.correlation(ref, np.zeros_like(ref)))


@pytest.mark.parametrize("shift", [0, 7, 23])
def test_ed_of_a_shifted_copy_equals_the_shift(shift):
    dt = 0.01
    t = np.arange(0, 20, dt)
    ref = np.sin(0.7 * t) * np.exp(-0.05 * t) + 0.3 * np.sin(2.3 * t)
    lagged = np.concatenate([np.full(shift, ref[0]), ref[: ref.size - shift]])
    assert metrics.estimated_delay(ref, lagged, dt) == pytest.approx(shift * dt, abs=1e-12)
    assert metrics.estimated_delay(lagged, ref, dt) == pytest.approx(-shift * dt, abs=1e-12)


def test_iqr_of_a_known_sample():
    # numpy's linear percentile of 1..9: q75 = 7, q25 = 3
    assert metrics.iqr(np.arange(1, 10)) == pytest.approx(4.0, abs=1e-12)
    legs = np.column_stack([np.arange(1, 10), 2 * np.arange(1, 10)])
    np.testing.assert_allclose(metrics.iqr(legs), [4.0, 8.0], atol=1e-12)


def test_false_and_missing_cues_by_hand():
    dt = 0.1
    ref = np.array([0.0, 0.5, 0.5, 0.5, -0.5, -0.5, 0.0, 0.5])
    sim = np.array([0.0, 0.5, -0.3, -0.3, 0.1, -0.5, 0.3, 0.0])
    thr = 0.17
    false = metrics.false_cues(ref, sim, thr, dt)
    # samples 2 and 3 (sim -0.3 while ref +0.5): one episode, 0.2 s
    assert (false.samples, false.episodes) == (2, 1)
    assert false.seconds == pytest.approx(0.2, abs=1e-12)
    missing = metrics.missing_cues(ref, sim, thr, dt)
    # samples 4 (sim 0.1 < thr) and 7 (sim 0): two episodes
    assert (missing.samples, missing.episodes) == (2, 2)


def test_tracking_indicators_for_a_perfect_copy():
    dt = 0.01
    t = np.arange(0, 5, dt)
    ref = np.column_stack([np.sin((k + 1) * t) for k in range(6)])
    out = metrics.tracking_indicators(ref, ref, dt, thresholds=np.full(6, 0.1))
    assert set(out) == set(metrics.CHANNELS)
    for ind in out.values():
        assert ind.rmse == pytest.approx(0.0, abs=1e-15)
        assert ind.cc == pytest.approx(1.0, abs=1e-12)
        assert ind.ed == pytest.approx(0.0, abs=1e-12)
        assert ind.false.samples == 0 and ind.missing.samples == 0


def test_workspace_indicators():
    legs = np.column_stack([np.linspace(1.4, 1.6, 101)] * 6)
    out = metrics.workspace_indicators(legs, 1.3, 1.9)
    assert out["iqr_mean"] == pytest.approx(0.1, abs=1e-12)
    assert out["margin_to_min"] == pytest.approx(0.1, abs=1e-12)
    assert out["margin_to_max"] == pytest.approx(0.3, abs=1e-12)


def test_mismatched_shapes_are_rejected():
    with pytest.raises(ValueError, match="same shape"):
        metrics.rmse(np.zeros(3), np.zeros(4))


def test_spurious_cues_by_hand():
    dt = 0.1
    thr = 0.17
    ref = np.array([0.0, 0.1, 0.5, 0.1, -0.1, 0.0, 0.0])
    sim = np.array([0.3, 0.1, 0.5, -0.2, -0.3, 0.0, 0.25])
    spurious = metrics.spurious_cues(ref, sim, thr, dt)
    # above threshold while the reference is not: samples 0, 3, 4 and 6 -> runs {0}, {3, 4}, {6}
    assert (spurious.samples, spurious.episodes) == (4, 3)
    assert spurious.seconds == pytest.approx(0.4, abs=1e-12)
    # sample 3 (sim -0.2 against ref +0.1) is also a false cue: the two overlap by definition
    false = metrics.false_cues(ref, sim, thr, dt)
    assert (false.samples, false.episodes) == (1, 1)
    # a simulator that stays below threshold has none, whatever the reference does
    assert metrics.spurious_cues(ref, np.full(7, 0.17), thr, dt).samples == 0


def _lagged(shift: int, dt: float = 0.01, duration: float = 20.0):
    t = np.arange(0, duration, dt)
    ref = np.sin(0.7 * t) * np.exp(-0.05 * t) + 0.3 * np.sin(2.3 * t)
    return ref, np.concatenate([np.full(shift, ref[0]), ref[: ref.size - shift]])


def test_ed_finds_a_delay_beyond_one_second_by_default():
    # the classical washout's surge delay on the step is about 1.28 s: the default window sees it
    ref, lagged = _lagged(128)
    assert metrics.DEFAULT_MAX_DELAY >= 2.0
    assert metrics.estimated_delay(ref, lagged, 0.01) == pytest.approx(1.28, abs=1e-12)
    ind = metrics.channel_indicators(ref, lagged, 0.01, threshold=0.1)
    assert ind.ed == pytest.approx(1.28, abs=1e-12)
    assert ind.ed_bound == pytest.approx(metrics.DEFAULT_MAX_DELAY, abs=1e-12)
    assert ind.ed_at_bound is False


def test_ed_on_the_bound_of_a_narrow_window_is_flagged():
    # 1.28 s true delay searched within 1 s: CC rises towards the true shift, so the search
    # stops on the bound, and the indicator says so
    ref, lagged = _lagged(128)
    ind = metrics.channel_indicators(ref, lagged, 0.01, threshold=0.1, max_delay=1.0)
    assert ind.ed == pytest.approx(1.0, abs=1e-12)
    assert ind.ed_bound == pytest.approx(1.0, abs=1e-12)
    assert ind.ed_at_bound is True
    # a lead on the negative bound too
    ind = metrics.channel_indicators(lagged, ref, 0.01, threshold=0.1, max_delay=1.0)
    assert ind.ed == pytest.approx(-1.0, abs=1e-12) and ind.ed_at_bound is True


def test_delay_bound_of_short_signals():
    # at most n - 2 samples of shift: 20 samples of 0.1 s -> 18 * 0.1 = 1.8 s
    assert metrics.delay_bound(20, 0.1, 3.0) == pytest.approx(1.8, abs=1e-12)
    assert metrics.delay_bound(50, 0.1, 3.0) == pytest.approx(3.0, abs=1e-12)
    assert metrics.delay_bound(2, 0.1, 3.0) == 0.0


def test_tracking_indicators_carry_the_new_counts():
    dt = 0.01
    t = np.arange(0, 5, dt)
    ref = np.column_stack([np.sin((k + 1) * t) for k in range(6)])
    sim = ref.copy()
    sim[:100, 0] = 0.5          # 1 s of 0.5 on surge where the reference is sin(t) < 0.1 ...
    out = metrics.tracking_indicators(ref, sim, dt, thresholds=np.full(6, 0.1))
    # ... for t < asin(0.1) = 0.1002 s, i.e. samples 0..10: 11 samples of spurious cue
    assert out["surge"].spurious.samples == 11
    assert out["sway"].spurious.samples == 0
    d = out["surge"].to_dict()
    assert d["spurious"]["seconds"] == pytest.approx(0.11, abs=1e-12)
    assert d["ed_at_bound"] is False


def test_nyquist_amplitude_of_an_alternation_is_its_amplitude():
    k = np.arange(200)
    x = np.column_stack([3.0 * (-1.0) ** k, np.full(200, 5.0), 0.01 * k])
    amp = metrics.nyquist_amplitude(x)
    # by hand: the alternation in full, nothing of a constant, half a sample's increase of a ramp
    np.testing.assert_allclose(amp, [3.0, 0.0, 0.005], rtol=0, atol=1e-12)


def test_nyquist_amplitude_counts_a_step_at_one_window_th():
    x = np.r_[np.zeros(50), np.full(50, 8.0)]
    assert metrics.nyquist_amplitude(x) == pytest.approx(8.0 / metrics.NYQUIST_WINDOW, abs=1e-12)
    # a burst of alternation shorter than the window counts in proportion to its length
    burst = np.zeros(100)
    burst[40:44] = 2.0 * (-1.0) ** np.arange(4)
    assert metrics.nyquist_amplitude(burst) == pytest.approx(2.0 * 4 / 8, abs=1e-12)
    assert metrics.nyquist_amplitude(np.ones(3)) == 0.0


def test_workspace_leg_chatter_is_the_nyquist_amplitude_of_the_leg_accelerations():
    dt, k = 0.01, np.arange(301)
    legs = np.full((301, 6), 1.6)
    rates = np.zeros((301, 6))
    # the rate of leg 2 zig-zags by 0.02 m/s per sample: its acceleration alternates +-2 m/s^2
    rates[:, 2] = 0.01 * (-1.0) ** k
    ws = metrics.workspace_indicators(legs, 1.3, 1.9, rates, dt)
    assert ws["leg_chatter"] == pytest.approx(2.0, rel=1e-12)
    assert "leg_chatter" not in metrics.workspace_indicators(legs, 1.3, 1.9)


def test_rmse_still_is_the_references_own_rms_and_the_null_signals_rmse():
    """Standing still perceives nothing, so its RMSE is the reference's RMS: the bar below
    which a cue is worth giving at all."""
    t = np.arange(0.0, 4.0, 0.01)
    ref = 0.5 * np.sin(2 * np.pi * t)                     # RMS 0.5 / sqrt(2)
    ind = metrics.channel_indicators(ref, 0.8 * ref, 0.01, threshold=0.17)
    assert ind.rmse_still == pytest.approx(0.5 / np.sqrt(2), rel=1e-3)
    assert ind.rmse_still == pytest.approx(metrics.rmse(ref, np.zeros_like(ref)), rel=0, abs=1e-15)
    assert ind.rmse == pytest.approx(0.2 * ind.rmse_still, rel=1e-12)
    assert ind.to_dict()["rmse_still"] == ind.rmse_still

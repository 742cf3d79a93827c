"""Optimal washout (thesis B.2): the Riccati solution, its gain against python-control, the
stability of W(s), the assembly of W against the closed-loop resolvent, signs, validation."""

import dataclasses

import control
import numpy as np
import pytest

from motioncue import vestibular
from motioncue.cueing.washout.optimal import (MODES, OptimalConfig, OptimalWashout,
                                      design, design_mode)
from motioncue.errors import ConfigError, InputDataError
from motioncue.frames import GRAVITY
from motioncue.lti import DiscreteLTI
from motioncue.protocol import CueingInput, MotionCueingAlgorithm, neutral_state

DT = 0.01
STATE = neutral_state(np.full(6, 1.58))
REST = np.array([0.0, 0.0, -GRAVITY])
DESIGNS = design(OptimalConfig.preset("davsi"))
UNIT = OptimalConfig.preset("davsi", gain=1.0)  # the hand-derived values assume gain 1


def run(mca, f, omega=None):
    mca.reset(STATE)
    omega = np.zeros_like(f) if omega is None else omega
    out = []
    for k in range(f.shape[0]):
        cmd = mca.step(CueingInput(k * DT, f[k], omega[k], np.zeros(6)), STATE)
        out.append(np.concatenate([cmd.pose, cmd.pose_rate, cmd.pose_accel]))
    out = np.array(out)
    return out[:, :6], out[:, 6:12], out[:, 12:]


@pytest.mark.parametrize("mode", list(MODES))
def test_riccati_solution_satisfies_the_are(mode):
    d = DESIGNS[mode]
    A, B, Q, R, N, P = d.A, d.B, d.Q, d.R, d.N, d.P
    PBN = P @ B + N
    residual = A.T @ P + P @ A - PBN @ np.linalg.solve(R, PBN.T) + Q
    scale = np.linalg.norm(Q) + 2 * np.linalg.norm(A.T @ P) + np.linalg.norm(
        PBN @ np.linalg.solve(R, PBN.T))
    assert np.linalg.norm(residual) / scale < 1e-8
    np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(P).min() > -1e-9 * np.abs(P).max()  # positive semi-definite
    assert np.all(np.linalg.eigvalsh(R) > 0)  # input weight positive definite


@pytest.mark.parametrize("mode", list(MODES))
def test_gain_matches_python_control_lqr(mode):
    d = DESIGNS[mode]
    K, S, _ = control.lqr(d.A, d.B, d.Q, d.R, d.N)
    np.testing.assert_allclose(d.K, K, rtol=1e-6, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(d.P, S, rtol=1e-6, atol=1e-9 * np.abs(S).max())


@pytest.mark.parametrize("mode", list(MODES))
def test_closed_loop_and_w_are_stable(mode):
    d = DESIGNS[mode]
    assert np.linalg.eigvals(d.A - d.B @ d.K).real.max() < 0
    Aw = d.W[0]
    assert np.linalg.eigvals(Aw).real.max() < 0
    disc = DiscreteLTI.from_continuous(*d.W, dt=DT)
    assert np.abs(np.linalg.eigvals(disc.Ad)).max() < 1.0


@pytest.mark.parametrize("mode", list(MODES))
def test_w_is_the_closed_loop_from_car_motion_to_simulator_input(mode):
    """Eq. B.38-B.40: W(s) = -K_z (sI - (A - B K)_zz)^-1 (A_za - B_z K_a) - K_a, from the
    full closed loop with the car states turned into inputs, compared at several frequencies."""
    d = DESIGNS[mode]
    n_a = len(d.inputs)
    n = d.A.shape[0]
    iz, ia = np.arange(n - n_a), np.arange(n - n_a, n)
    Acl = d.A - d.B @ d.K
    Aw, Bw, Cw, Dw = d.W
    u_rows = [i for i, name in enumerate(d.outputs) if name in ("a", "rate")]
    for w in (0.03, 0.3, 3.0, 30.0):
        s = 1j * w
        resolvent = np.linalg.solve(s * np.eye(len(iz)) - Acl[np.ix_(iz, iz)],
                                    d.A[np.ix_(iz, ia)] - d.B[iz] @ d.K[:, ia])
        expected = -d.K[:, iz] @ resolvent - d.K[:, ia]
        got = Cw @ np.linalg.solve(s * np.eye(Aw.shape[0]) - Aw, Bw) + Dw
        np.testing.assert_allclose(got[u_rows], expected, rtol=1e-9, atol=1e-12)


def test_mca_follows_the_protocol_and_rests_at_rest():
    mca = OptimalWashout()
    assert isinstance(mca, MotionCueingAlgorithm)
    assert mca.name == "optimal" and mca.horizon.shape == (0,)
    pose, _, _ = run(mca, np.tile(REST, (100, 1)))
    np.testing.assert_allclose(pose, 0.0, atol=1e-15)


def test_sustained_forward_acceleration_pitches_nose_up_and_right_turn_rolls_left_down():
    n = 6000
    f = np.tile(REST, (n, 1))
    f[100:, 0] += 1.0
    f[100:, 1] += 1.0
    pose, _, _ = run(OptimalWashout(UNIT), f)
    assert pose[-1, 4] > 0 and pose[-1, 3] < 0
    # the static gain of W from f to the angle: close to the coordination angle 1/g (the
    # trade-off of the cost puts it a little below; it is not a hand-tuned number)
    for mode, sign in (("pitch_surge", 1.0), ("roll_sway", -1.0)):
        Aw, Bw, Cw, Dw = DESIGNS[mode].W
        dc = Dw - Cw @ np.linalg.solve(Aw, Bw)
        angle_row = DESIGNS[mode].outputs.index("angle")
        np.testing.assert_allclose(dc[angle_row, 0], sign / GRAVITY, rtol=0.05)
    np.testing.assert_allclose(pose[-1, 4], 1.0 / GRAVITY, rtol=0.05)
    np.testing.assert_allclose(pose[-1, 3], -1.0 / GRAVITY, rtol=0.05)


def test_pose_and_rate_obey_the_trapezoidal_rule_of_tustin():
    """With the bilinear transform p(z) = dt/2 (z + 1)/(z - 1) v(z): p[k+1] - p[k] is the
    trapezoidal integral of the rate, exactly."""
    rng = np.random.default_rng(11)
    n = 1500
    f = np.tile(REST, (n, 1)) + np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)
    omega = np.cumsum(rng.normal(0, 0.002, (n, 3)), axis=0)
    pose, rate, _ = run(OptimalWashout(), f, omega)
    np.testing.assert_allclose(np.diff(pose, axis=0), 0.5 * DT * (rate[1:] + rate[:-1]),
                               rtol=0, atol=1e-12)


def test_gain_scales_the_motion_linearly():
    n = 800
    f = np.tile(REST, (n, 1))
    f[50:, :2] += [0.7, -0.4]
    omega = np.zeros((n, 3))
    omega[50:, 2] = 0.1
    base, _, _ = run(OptimalWashout(UNIT), f, omega)
    double, _, _ = run(OptimalWashout(OptimalConfig.preset("davsi", gain=2.0)), f, omega)
    np.testing.assert_allclose(double, 2.0 * base, rtol=1e-10, atol=1e-14)


def _weights(**changes):
    base = OptimalConfig.preset("davsi").pitch_surge
    return dataclasses.replace(base, **changes)


def test_zero_position_weight_has_no_stabilising_solution():
    oto, can = vestibular.otolith("telban"), vestibular.canal("telban", "pitch")
    with pytest.raises(ConfigError, match="r_position"):
        design_mode("pitch_surge", _weights(r_position=0.0), oto, can)


def test_yaw_without_angle_weight_has_no_stabilising_solution():
    can = vestibular.canal("telban", "yaw")
    yaw = dataclasses.replace(OptimalConfig.preset("davsi").yaw, r_angle=0.0)
    with pytest.raises(ConfigError, match="r_angle"):
        design_mode("yaw", yaw, None, can)


@pytest.mark.parametrize("field, value", [("r_acceleration", 0.0), ("q_specific_force", -1.0),
                                          ("noise_translational", 0.0)])
def test_bad_weights_raise_config_error(field, value):
    with pytest.raises(ConfigError, match=field):
        _weights(**{field: value})


def test_unknown_vestibular_set_is_refused():
    with pytest.raises(ConfigError, match="vestibular"):
        OptimalConfig.preset("davsi", vestibular="unknown")


def test_simulate_refuses_non_finite_input_naming_the_sample():
    f, omega = np.tile(REST, (10, 1)), np.zeros((10, 3))
    omega[4, 2] = np.nan
    mca = OptimalWashout()
    mca.reset(STATE)
    with pytest.raises(InputDataError, match=r"'omega'.*row 4.*not finite.*column 2.*nan"):
        mca.simulate(f, omega)
    # nothing was consumed: the filter continues as a fresh one would
    omega[4, 2] = 0.0
    fresh = OptimalWashout()
    fresh.reset(STATE)
    np.testing.assert_allclose(mca.simulate(f, omega)[0], fresh.simulate(f, omega)[0], rtol=0,
                               atol=0)


def test_simulate_gives_the_numbers_of_step():
    rng = np.random.default_rng(2)
    n = 1200
    f = np.tile(REST, (n, 1)) + np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)
    omega = np.cumsum(rng.normal(0, 0.002, (n, 3)), axis=0)
    expected = run(OptimalWashout(), f, omega)
    mca = OptimalWashout()
    mca.reset(STATE)
    first, second = mca.simulate(f[:500], omega[:500]), mca.simulate(f[500:], omega[500:])
    for k in range(3):
        np.testing.assert_allclose(np.vstack([first[k], second[k]]), expected[k], rtol=0,
                                   atol=1e-10)

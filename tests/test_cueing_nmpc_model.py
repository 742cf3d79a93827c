"""Nonlinear MPC description (no solver): CasADi model vs the numpy foundation, integrator,
adaptive weights (eq. 45), configuration checks, state split and plan shifting."""

import numpy as np
import pytest

from motioncue import frames, vestibular
from motioncue.cueing.nmpc import (AdaptiveWeights, Constraints, CostWeights, Integrator,
                                   NMPCConfig, SolverOptions, graded_steps, uniform_steps)
from motioncue.cueing.nmpc.model import NMPCModel, erk_step
from motioncue.cueing.nmpc.weights import barrier_sum, calibrate
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform

RNG = np.random.default_rng(20260213)


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module", params=[("constraint", "roll_pitch"), ("state", "roll_pitch"),
                                        ("constraint", "roll_pitch_yaw")],
                ids=lambda p: "-".join(p))
def model(request, platform):
    legs, tilt_axes = request.param
    return NMPCModel(NMPCConfig(legs=legs, tilt_axes=tilt_axes), platform)


def _random_state(model, n=25):
    ix = model.idx
    X = np.zeros((n, model.nx))
    X[:, ix.beta_rot] = RNG.uniform(-0.2, 0.2, (n, 3))
    X[:, ix.beta_rot_dot] = RNG.uniform(-0.5, 0.5, (n, 3))
    X[:, ix.beta_tilt] = RNG.uniform(-0.15, 0.15, (n, model.n_tilt))
    X[:, ix.beta_tilt_dot] = RNG.uniform(-0.05, 0.05, (n, model.n_tilt))
    X[:, ix.r_p] = RNG.uniform(-0.2, 0.2, (n, 3))
    X[:, ix.v_p] = RNG.uniform(-0.5, 0.5, (n, 3))
    X[:, ix.vestibular] = RNG.normal(0.0, 0.5, (n, ix.vestibular.stop - ix.vestibular.start))
    U = RNG.uniform(-3.0, 3.0, (n, model.nu))
    return X, U


def _numpy_path(model, x, u):
    """Perceived output and vestibular derivative from the numpy frames + vestibular model."""
    ix, iu = model.idx, model.iu
    tilt = np.zeros(3)                    # the tilt axes are the first n_tilt of roll, pitch, yaw
    tilt_rate, tilt_acc = np.zeros(3), np.zeros(3)
    nt = model.n_tilt
    tilt[:nt], tilt_rate[:nt], tilt_acc[:nt] = x[ix.beta_tilt], x[ix.beta_tilt_dot], u[iu.tilt]
    beta = x[ix.beta_rot] + tilt
    dbeta = x[ix.beta_rot_dot] + tilt_rate
    ddbeta = u[iu.rot] + tilt_acc
    omega = frames.angular_velocity(beta, dbeta)
    alpha = frames.angular_acceleration(beta, dbeta, ddbeta)
    f = frames.specific_force_at(model.eye_point, beta, omega, alpha, u[iu.a_p])
    w_df = frames.angular_velocity_in_body(beta, omega)
    vm = vestibular.VestibularModel("telban", dt=0.01)          # physical model, continuous A-D
    uv = np.concatenate([f, w_df]) - vm.input_offset
    xv = x[ix.vestibular]
    return vm.C @ xv + vm.D @ uv, vm.A @ xv + vm.B @ uv


def test_perceived_and_vestibular_dynamics_equal_the_numpy_path(model):
    X, U = _random_state(model)
    ix = model.idx
    for x, u in zip(X, U):
        if ix.legs is not None:
            x = x.copy()
            x[ix.legs] = np.asarray(model.f_legs(x)).ravel()
        y_np, xvdot_np = _numpy_path(model, x, u)
        y_ca = np.asarray(model.f_perceived(x, u)).ravel()
        xdot = np.asarray(model.f_dyn(x, u, model.stage_weights())).ravel()
        np.testing.assert_allclose(y_ca, y_np, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(xdot[ix.vestibular], xvdot_np, rtol=1e-9, atol=1e-12)


def test_kinematic_chain_and_legs_match_the_platform(model, platform):
    X, U = _random_state(model)
    ix = model.idx
    for x, u in zip(X, U):
        xdot = np.asarray(model.f_dyn(x, u, model.stage_weights())).ravel()
        # eq. 30: integrator chains, total acceleration = tilt + rot (eq. 31)
        np.testing.assert_array_equal(xdot[ix.beta_rot], x[ix.beta_rot_dot])
        np.testing.assert_array_equal(xdot[ix.beta_rot_dot], u[model.iu.rot])
        np.testing.assert_array_equal(xdot[ix.beta_tilt_dot], u[model.iu.tilt])
        np.testing.assert_array_equal(xdot[ix.v_p], u[model.iu.a_p])
        pose, rate = model.pose_of(x)
        np.testing.assert_allclose(np.asarray(model.f_legs(x)).ravel(), platform.leg_lengths(pose),
                                   rtol=1e-12)
        np.testing.assert_allclose(np.asarray(model.f_leg_rates(x)).ravel(),
                                   platform.leg_rates(pose, rate), rtol=1e-9, atol=1e-12)
        if ix.legs is not None:      # eq. 28: leg states move with the exact leg rates
            np.testing.assert_allclose(xdot[ix.legs], platform.leg_rates(pose, rate), rtol=1e-9,
                                       atol=1e-12)


def test_rate_rows_map_each_axis_band_to_plus_minus_one(model):
    """The path constraint rows of Constraints.rotation_excess, .rotation_ceiling and
    .yaw_ceiling (one row per axis): the total Euler rate (rotational + tilt part) scaled so
    that +-1 are the ends of the axis' band: on roll and pitch the intersection of
    omega_ref +- Table 1 (asking for no more than L) and [min(-0.85 L, omega_ref), max(0.85 L,
    omega_ref)], on yaw the latter alone."""
    from motioncue.vestibular import TILT_RATE_LIMITS

    X, _ = _random_state(model)
    rows = model.rotation_rows
    assert rows.stop - rows.start == 3 and model.rate_axes == [0, 1, 2]
    ix = model.idx
    np.testing.assert_allclose(np.rad2deg(TILT_RATE_LIMITS.as_array()), [3.0, 3.6, 2.6], rtol=1e-12)
    # roll 1 deg/s (below the ceiling 0.85 * 3 = 2.55): [1 - 3, 1 + 3] and [-2.55, 2.55];
    # pitch -4 deg/s (beyond 0.85 * 3.6 = 3.06): [-4 - 3.6, -4 + 3.6] and [-4, 3.06];
    # yaw 5 deg/s (beyond 0.85 * 2.6 = 2.21): [-2.21, 5]
    omega_ref = np.deg2rad([1.0, -4.0, 5.0])
    lo, hi = np.deg2rad([-2.0, -4.0, -2.21]), np.deg2rad([2.55, -0.4, 5.0])
    p = model.stage_weights()[None, :]
    model.set_rotation(p, omega_ref[None, :])
    p = p[0]
    np.testing.assert_allclose(p[[2, 3, 5]], omega_ref, rtol=0, atol=0)
    for x in X:
        if ix.legs is not None:
            x = x.copy()
            x[ix.legs] = np.asarray(model.f_legs(x)).ravel()
        total = x[ix.beta_rot_dot] + model.tilt_map @ x[ix.beta_tilt_dot]   # eq. 31, by hand
        # the band at this attitude (Constraints.attitude_limit's brake, its own test in
        # test_cueing_nmpc_attitude.py)
        beta = (x[ix.beta_rot] + model.tilt_map @ x[ix.beta_tilt])[:2]
        a, b = model.attitude_brake(lo, hi, beta)
        h = np.asarray(model.f_h(x, p)).ravel()
        np.testing.assert_allclose(h[rows], (2 * total - (b + a)) / (b - a), rtol=1e-12,
                                   atol=1e-12)
    np.testing.assert_allclose(model.rate_bounds(omega_ref), (lo, hi), rtol=1e-12, atol=0)
    np.testing.assert_allclose(model.uh[rows], 1.0, rtol=0, atol=0)
    np.testing.assert_allclose(model.lh[rows], -1.0, rtol=0, atol=0)
    # soft, like the legs: the measured rate at node 0 may already be past it
    assert set(range(rows.start, rows.stop)) <= set(model.soft_h.tolist())


def test_rate_rows_follow_the_options(platform):
    """Without the yaw ceiling two rows (roll, pitch); without all three options none."""
    m = NMPCModel(NMPCConfig(constraints=Constraints(yaw_ceiling=None)), platform)
    assert m.rate_axes == [0, 1] and m.rotation_rows.stop - m.rotation_rows.start == 2
    m = NMPCModel(NMPCConfig(constraints=Constraints(rotation_excess=False, rotation_ceiling=None,
                                                     yaw_ceiling=None, attitude_limit=None)),
                  platform)
    assert m.rate_axes == [] and m.rotation_rows.stop == m.rotation_rows.start
    m = NMPCModel(NMPCConfig(constraints=Constraints(rotation_excess=False, rotation_ceiling=None,
                                                     attitude_limit=None)), platform)
    assert m.rate_axes == [2]
    np.testing.assert_allclose(m.rate_bounds(np.deg2rad([9.0, 9.0, -1.0])),
                               (np.deg2rad([-2.21]), np.deg2rad([2.21])), rtol=1e-12, atol=0)


def test_the_perceived_yaw_row_maps_its_band_to_plus_minus_one(platform):
    """Constraints.perceived_yaw = 0.85: the perceived yaw rate (the canal model's output) in
    [min(-0.85 thr, r), max(0.85 thr, r)], thr = 2.6 deg/s (Table A.3), r the reference's
    perceived yaw at the node: r = 5 deg/s gives [-2.21, 5], r = -1 deg/s [-2.21, 2.21]."""
    m = NMPCModel(NMPCConfig(), platform)           # the default: 0.85
    assert m.config.constraints.perceived_yaw == 0.85
    plain = NMPCModel(NMPCConfig(constraints=Constraints(perceived_yaw=None)), platform)
    assert plain.perceived_rows == {} and m.nh == plain.nh + 1 and m.perceived_axes == [2]
    k = m.perceived_rows[2]
    assert k in m.soft_h.tolist() and m.lh[k] == -1.0 and m.uh[k] == 1.0
    X, U = _random_state(m)
    for r_deg, lo_deg, hi_deg in ((5.0, -2.21, 5.0), (-1.0, -2.21, 2.21)):
        lo, hi = np.deg2rad(lo_deg), np.deg2rad(hi_deg)
        np.testing.assert_allclose(m.perceived_band(np.deg2rad(r_deg), 2), (lo, hi), rtol=1e-12)
        p = m.stage_weights()
        p[m.perceived_columns[2]] = np.deg2rad(r_deg)
        for x, u in zip(X, U):
            yaw = float(np.asarray(m.f_perceived(x, u)).ravel()[5])
            h = np.asarray(m.f_h(x, p)).ravel()
            np.testing.assert_allclose(h[k], (2 * yaw - (hi + lo)) / (hi - lo), rtol=1e-12,
                                       atol=1e-12)


def test_the_perceived_roll_and_pitch_rows_use_their_thresholds(platform):
    """Constraints.perceived_roll_pitch = 0.85 (off by default): two more rows, the bands of
    the perceived roll and pitch rates with the thresholds 3.0 and 3.6 deg/s: a roll
    reference of -6 deg/s gives [-6, 2.55], a pitch reference of 1 deg/s [-3.06, 3.06]."""
    base = NMPCModel(NMPCConfig(), platform)
    m = NMPCModel(NMPCConfig(constraints=Constraints(perceived_roll_pitch=0.85)), platform)
    assert base.config.constraints.perceived_roll_pitch is None and m.nh == base.nh + 2
    assert m.perceived_axes == [0, 1, 2]
    k = m.perceived_rows[0]
    assert m.perceived_rows[1] == k + 1
    p = m.stage_weights()
    p[m.perceived_columns[:2]] = np.deg2rad([-6.0, 1.0])
    lo, hi = np.deg2rad([-6.0, -3.06]), np.deg2rad([2.55, 3.06])
    X, U = _random_state(m)
    for x, u in zip(X, U):
        rate = np.asarray(m.f_perceived(x, u)).ravel()[3:5]
        h = np.asarray(m.f_h(x, p)).ravel()
        np.testing.assert_allclose(h[k:k + 2], (2 * rate - (hi + lo)) / (hi - lo), rtol=1e-12,
                                   atol=1e-12)
    assert {k, k + 1} <= set(m.soft_h.tolist())


@pytest.mark.parametrize("name", ["rotation_ceiling", "yaw_ceiling", "perceived_yaw",
                                  "perceived_roll_pitch"])
@pytest.mark.parametrize("value", [0.0, 1.5, float("nan"), "x"])
def test_rate_ceilings_are_checked(name, value):
    with pytest.raises(ConfigError, match=f"constraints.{name}: got"):
        Constraints(**{name: value})


@pytest.mark.parametrize("excess, ceiling, omega, lo, hi", [
    # (roll, pitch) limits L = (3, 3.6) deg/s; omega_ref in deg/s
    (True, None, (1.0, -2.0), (-2.0, -5.6), (4.0, 1.6)),
    (False, 0.85, (1.0, -4.0), (-2.55, -4.0), (2.55, 3.06)),
    (True, 0.85, (1.0, -4.0), (-2.0, -4.0), (2.55, -0.4)),
    # a reference faster than 2 L may be followed, but is not asked for more than L
    (True, None, (10.0, -10.0), (3.0, -13.6), (13.0, -3.6)),
    (True, 0.85, (10.0, -10.0), (3.0, -10.0), (10.0, -3.6)),
    # beyond the ceiling only in the reference's direction (the yaw's band: no excess band)
    (False, 0.85, (5.0, -5.0), (-2.55, -5.0), (5.0, 3.06)),
])
def test_rate_band_intersects_the_bands(excess, ceiling, omega, lo, hi):
    from motioncue.cueing.nmpc.model import rate_band

    L = np.array([3.0, 3.6])
    got = rate_band(np.array(omega), L, excess, ceiling)
    np.testing.assert_allclose(got[0], lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[1], hi, rtol=0, atol=1e-12)


def test_rest_is_an_equilibrium_with_zero_perception(model):
    x = model.state_from_pose(np.zeros(6), np.zeros(6))
    u = np.zeros(model.nu)
    np.testing.assert_allclose(np.asarray(model.f_perceived(x, u)).ravel(), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(model.f_dyn(x, u, model.stage_weights())).ravel(), 0.0,
                               atol=1e-12)


def test_held_pitch_gives_the_exact_tilted_gravity(platform):
    # eq. 21 with gravity, not eq. 14's small angle: a held pitch theta feels g sin(theta).
    m = NMPCModel(NMPCConfig(), platform)
    theta = 0.3
    x = m.state_from_pose([0, 0, 0, 0, theta, 0], np.zeros(6))
    f_df, _ = m.f_eye(x, np.zeros(m.nu))
    np.testing.assert_allclose(np.asarray(f_df).ravel(),
                               [9.81 * np.sin(theta), 0.0, -9.81 * np.cos(theta)], rtol=1e-12,
                               atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_erk_step_is_the_butcher_polynomial_on_a_linear_ode(order):
    # x' = -x: one step of an explicit RK of order p multiplies by sum_{j<=p} (-h)^j / j!
    h, steps = 0.1, 3
    x = erk_step(lambda x, u, p: -x, 1.0, 0.0, 0.0, h * steps, order, steps)
    poly = sum((-h) ** j / np.prod(np.arange(1, j + 1)) for j in range(order + 1))
    assert x == pytest.approx(poly**steps, rel=1e-14)


def test_integrator_steps_follow_max_step():
    cfg = Integrator(order=2, steps=2, max_step=0.01)
    assert [cfg.steps_for(h) for h in (0.005, 0.01, 0.02, 0.05)] == [2, 2, 2, 5]


# ------------------------------------------------------------------- adaptive weights (eq. 45)
L0 = np.full(6, 1.5821853)
LMIN, LMAX = 1.297, 1.937


@pytest.mark.parametrize("retraction", [True, False])
def test_calibration_hits_the_two_settings(retraction):
    s = AdaptiveWeights(position_neutral=0.01, position_limit=2.0, velocity_neutral=0.02,
                        velocity_limit=0.5, retraction=retraction)
    law = calibrate(s, LMIN, LMAX, L0)
    limit = L0.copy()
    limit[3] = LMAX
    np.testing.assert_allclose(law(L0), [0.01, 0.02], rtol=1e-12)
    np.testing.assert_allclose(law(limit), [2.0, 0.5], rtol=1e-12)
    # eq. 45 form: W = (S - a) / b with S of eq. 45
    S = barrier_sum(limit, LMIN, LMAX, 1.1, retraction)
    assert (S - law.a) / law.b == pytest.approx(2.0, rel=1e-12)


def test_retraction_mirror_guards_l_min_like_l_max():
    law = calibrate(AdaptiveWeights(position_neutral=0.01, position_limit=1.0), LMIN, LMAX, L0)
    down, up = L0.copy(), L0.copy()
    down[0], up[0] = LMIN, LMAX
    np.testing.assert_allclose(law(down), law(up), rtol=1e-12)


def test_plain_eq45_lowers_weights_on_retraction_down_to_the_floor():
    s = AdaptiveWeights(position_neutral=0.01, position_limit=1.0, retraction=False, floor=0.5)
    law = calibrate(s, LMIN, LMAX, L0)
    w = law(np.full(6, LMIN))[0]
    assert w == pytest.approx(0.5 * 0.01, rel=1e-12)


def test_weight_law_is_the_same_in_casadi():
    import casadi as ca

    law = calibrate(AdaptiveWeights(), LMIN, LMAX, L0)
    legs = ca.SX.sym("l", 6)
    f = ca.Function("w", [legs], [ca.vertcat(*law(legs))])
    for lv in RNG.uniform(1.35, 1.9, (10, 6)):
        np.testing.assert_allclose(np.asarray(f(lv)).ravel(), law(lv), rtol=1e-12)


# ------------------------------------------------------------------- configuration
@pytest.mark.parametrize("make, field", [
    (lambda: NMPCConfig(time_steps=()), "time_steps"),
    (lambda: NMPCConfig(dt=0.01, time_steps=(0.005, 0.01)), "time_steps"),
    (lambda: NMPCConfig(backend="osqp"), "backend"),
    (lambda: NMPCConfig(legs="both"), "legs"),
    (lambda: CostWeights(perceived_force=(1.0, 2.0)), "weights.perceived_force"),
    (lambda: CostWeights(legs=-1.0), "weights.legs"),
    (lambda: AdaptiveWeights(position_neutral=1.0, position_limit=0.5), "adaptive.position_limit"),
    (lambda: AdaptiveWeights(mode="sometimes"), "adaptive.mode"),
    (lambda: AdaptiveWeights(barrier_factor=0.9), "adaptive.barrier_factor"),
    (lambda: Integrator(order=3), "integrator.order"),
    (lambda: Constraints(tilt_rate=(0.1, 0.0, 0.1)), "constraints.tilt_rate"),
    (lambda: CostWeights(sustained_tilt=-1.0), "weights.sustained_tilt"),
    (lambda: CostWeights(sustained_tilt=(1.0, 2.0, 3.0)), "weights.sustained_tilt"),
    (lambda: CostWeights(sustained_tilt_time=0.0), "weights.sustained_tilt_time"),
    (lambda: AdaptiveWeights(axis_factor=(1.0, 0.0, 1.0)), "adaptive.axis_factor"),
    (lambda: AdaptiveWeights(axis_factor=(1.0, 1.0)), "adaptive.axis_factor"),
])
def test_bad_configuration_names_the_field(make, field):
    with pytest.raises(ConfigError) as err:
        make()
    assert err.value.field == field


def test_grids_and_solver_key():
    steps = graded_steps(0.01, 20, 36, 0.05)
    cfg = NMPCConfig(time_steps=steps)
    assert cfg.N == 56 and cfg.look_ahead == pytest.approx(2.0, abs=1e-12)
    assert uniform_steps(3, 0.02) == (0.02, 0.02, 0.02)
    # weights that reach the solver as parameters do not change the generated code
    a = NMPCConfig().solver_key()
    b = NMPCConfig(adaptive=AdaptiveWeights(mode="constant", position_limit=5.0)).solver_key()
    c = NMPCConfig(weights=CostWeights(legs=1e-2)).solver_key()
    assert a == b and a != c
    # ... but the per-axis factor lives in the weight matrix, which is generated code
    d = NMPCConfig(adaptive=AdaptiveWeights(axis_factor=(0.5, 1.0, 1.0))).solver_key()
    assert d != a


def test_the_qp_is_condensed_to_blocks_of_two_intervals():
    """The default condensing rule is N // 2, and the solver key holds the resolved horizon:
    a solver built under the old rule (N // 5, key None) is not reused."""
    assert NMPCConfig().qp_cond_horizon == 25
    assert NMPCConfig(time_steps=uniform_steps(41, 0.01)).qp_cond_horizon == 20
    assert NMPCConfig(time_steps=uniform_steps(1, 0.01)).qp_cond_horizon == 1
    assert NMPCConfig(solver=SolverOptions(qp_cond_n=10)).qp_cond_horizon == 10
    assert NMPCConfig().solver_key() == NMPCConfig(solver=SolverOptions(qp_cond_n=25)).solver_key()
    assert NMPCConfig().solver_key() != NMPCConfig(solver=SolverOptions(qp_cond_n=10)).solver_key()
    with pytest.raises(ConfigError, match="solver.qp_cond_n.*51.*N = 50"):
        NMPCConfig(solver=SolverOptions(qp_cond_n=51))


def test_state_split_round_trip(platform):
    m = NMPCModel(NMPCConfig(), platform)
    pose, rate = RNG.uniform(-0.2, 0.2, 6), RNG.uniform(-0.3, 0.3, 6)
    tilt, tilt_rate = RNG.uniform(-0.05, 0.05, 2), RNG.uniform(-0.03, 0.03, 2)
    x = m.state_from_pose(pose, rate, tilt, tilt_rate)
    p2, r2 = m.pose_of(x)
    np.testing.assert_allclose(p2, pose, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r2, rate, rtol=0, atol=1e-15)
    # the tilt part is the controller's own; the rest of the attitude is rotation
    np.testing.assert_array_equal(x[m.idx.beta_tilt], tilt)
    np.testing.assert_allclose(x[m.idx.beta_rot] + np.r_[tilt, 0.0], pose[3:], rtol=0, atol=1e-15)
    assert x[m.idx.beta_rot][2] == pose[5]          # no yaw tilt by default: yaw is all rotation


def test_reference_rows_and_stage_scale(platform):
    m = NMPCModel(NMPCConfig(time_steps=graded_steps(0.01, 2, 2, 0.05)), platform)
    rows = m.reference_rows(np.ones((5, 6)))
    assert rows.shape == (5, m.ny)
    np.testing.assert_array_equal(rows[:, :6], 1.0)
    np.testing.assert_array_equal(rows[:, 6:], 0.0)
    np.testing.assert_allclose(m.stage_scale, [1.0, 1.0, 5.0, 5.0], rtol=1e-12)
    # the specific-force rows: the scaled force minus upright gravity (0, 0, -g)
    f = np.tile([0.5, -0.2, -9.81 + 0.3], (5, 1))
    rows = m.reference_rows(np.ones((5, 6)), f)
    np.testing.assert_allclose(rows[:, 6:9], np.tile([0.5, -0.2, 0.3], (5, 1)), rtol=0,
                               atol=1e-12)
    np.testing.assert_array_equal(rows[:, 9:], 0.0)
    # no decay: every node tracks with factor 1; a decay T: exp(-tau / (2 T)) on the residual
    np.testing.assert_array_equal(m.tracking_scale([0.0, 0.3]), [1.0, 1.0])
    decayed = NMPCModel(NMPCConfig(weights=CostWeights(tracking_decay=0.5)), platform)
    np.testing.assert_allclose(decayed.tracking_scale([0.0, 0.5, 1.0]),
                               [1.0, np.exp(-0.5), np.exp(-1.0)], rtol=1e-14)


def test_unstable_integrator_steps_are_refused(platform):
    # ERK2 is stable for |h lambda| < 2; the Telban otolith has lambda = -62.5 rad/s
    coarse = graded_steps(0.01, 5, 10, 0.05)
    NMPCModel(NMPCConfig(time_steps=coarse, integrator=Integrator(max_step=0.025)), platform)
    with pytest.raises(ConfigError) as err:
        NMPCModel(NMPCConfig(time_steps=coarse, integrator=Integrator(steps=1, max_step=0.05)),
                  platform)
    assert err.value.field == "integrator.max_step"


def test_discrete_map_equals_the_erk_integrator_for_every_step_count(platform):
    """One expression with the interval and step count as symbols covers a graded grid."""
    import casadi as ca

    m = NMPCModel(NMPCConfig(), platform)
    h, n = ca.SX.sym("h"), ca.SX.sym("n")
    phi = ca.Function("phi", [m.x, m.u, m.p, h, n], [m.discrete_map(h, n, 2, 4)])
    X, U = _random_state(m, n=5)
    for x, u in zip(X, U):
        for hv, nv in ((0.01, 2), (0.05, 3), (0.1, 4)):
            ref = np.asarray(m.integrator(hv, steps=nv)(x, u, [1e-3, 2e-3, 0.01, -0.02, 1.0, 0.03, 0.02, -0.01, 0.04, -0.03, 0.05])).ravel()
            got = np.asarray(phi(x, u, [1e-3, 2e-3, 0.01, -0.02, 1.0, 0.03, 0.02, -0.01, 0.04, -0.03, 0.05], hv, nv)).ravel()
            np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-14)


def test_reduced_vestibular_order_matches_telban_in_band():
    """The "reduced" models against eq. A.17/A.18 (Telban): canal over 0.05-5 Hz, otolith
    over 0.05-1 Hz (above that its dropped 10 Hz pole shows)."""
    from motioncue import vestibular
    from motioncue.cueing.nmpc.model import _reduced_canal, _reduced_otolith

    p = vestibular.VestibularParams.preset("telban")
    w5, w1 = 2 * np.pi * np.geomspace(0.05, 5.0, 60), 2 * np.pi * np.geomspace(0.05, 1.0, 60)
    for c in p.canal:
        ratio = _reduced_canal(c).frequency_response(w5) / vestibular.canal(c).frequency_response(w5)
        np.testing.assert_allclose(ratio, 1.0, rtol=0, atol=0.045)
    o = p.otolith[0]
    ratio = _reduced_otolith(o).frequency_response(w1) / vestibular.otolith(o).frequency_response(w1)
    np.testing.assert_allclose(ratio, 1.0, rtol=0, atol=0.11)
    assert _reduced_canal(c).n_states == 1 and _reduced_otolith(o).n_states == 1

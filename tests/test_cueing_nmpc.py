"""Nonlinear MPC closed loop (acados RTI and IPOPT): cache, exact reference correction, RTI vs
converged IPOPT, constraints on the built-in scenarios, adaptive weights (E.1.4), signs and
failure handling.

Two solver configurations are built (and cached across runs by configuration hash): the
thesis' default (Ts = 0.01 s, N = 50) and a coarser one with the same 0.5 s look-ahead
(Ts = 0.02 s, N = 25) that keeps the closed-loop runs and the IPOPT reference short.
"""

import contextlib

import numpy as np
import pytest

from motioncue import scenarios, simulate
from motioncue.cueing.nmpc import AdaptiveWeights, NMPCConfig, NonlinearMPC, uniform_steps
from motioncue.platform import StewartPlatform
from motioncue.protocol import CueingInput, Preview, neutral_state
from motioncue.reference import ReferenceConfig
from motioncue.scenarios import Scenario

from nmpc_helpers import check_constraints

pytestmark = pytest.mark.acados

CHANNELS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
COARSE = NMPCConfig(dt=0.02, time_steps=uniform_steps(25, 0.02))


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def default_mca(platform):
    return NonlinearMPC(NMPCConfig(), platform)


@pytest.fixture(scope="module")
def coarse_mca(platform):
    return NonlinearMPC(COARSE, platform)


@pytest.fixture(scope="module")
def coarse_runs(coarse_mca):
    """Every built-in maneuver with the coarse RTI controller (the lap, with the default
    controller a user gets, is in ``test_cueing_nmpc_lap.py``)."""
    return {name: simulate(scenarios.get(name), coarse_mca)
            for name in ("step", "slalom", "slalom2x", "lane_change", "braking")}


def _inp(mca, perceived, t=0.0):
    ref = np.broadcast_to(np.asarray(perceived, dtype=float), (mca.horizon.size, 6))
    pv = Preview(t=t + mca.horizon, f=np.zeros((ref.shape[0], 3)),
                 omega=np.zeros((ref.shape[0], 3)), perceived=ref)
    return CueingInput(t=t, f=np.zeros(3), omega=np.zeros(3), perceived=ref[0], preview=pv)


# ------------------------------------------------------------------------- build and cache
def test_second_construction_loads_the_cached_library(default_mca, platform):
    lib = default_mca.solver.library
    mtime = lib.stat().st_mtime_ns
    again = NonlinearMPC(NMPCConfig(adaptive=AdaptiveWeights(mode="constant")), platform)
    assert again.solver.compiled is False
    assert again.solver.key == default_mca.solver.key
    assert lib.stat().st_mtime_ns == mtime


def test_compiled_predictor_equals_the_casadi_integrator(default_mca):
    """The library's shooting map (symbolic sensitivities) is the model's ERK step."""
    mca, rng = default_mca, np.random.default_rng(3)
    F = mca.model.integrator(0.01)
    predict = mca.solver.predictor(0.01)
    for _ in range(10):
        x = mca.model.state_from_pose(rng.uniform(-0.1, 0.1, 6), rng.uniform(-0.2, 0.2, 6))
        x[mca.model.idx.vestibular] = rng.normal(0.0, 0.3, mca.model.idx.vestibular.stop
                                                 - mca.model.idx.vestibular.start)
        u = rng.uniform(-2.0, 2.0, mca.model.nu)
        p = [1e-3 * rng.uniform(1, 5), 1e-3 * rng.uniform(1, 5), *rng.uniform(-0.05, 0.05, 2),
             rng.uniform(0.5, 1.0), rng.uniform(-0.05, 0.05), *rng.uniform(-0.1, 0.1, 5)]
        np.testing.assert_allclose(predict(x, u, p), np.asarray(F(x, u, p)).ravel(), rtol=1e-12,
                                   atol=1e-14)


def test_symbolic_and_forward_sensitivities_give_the_same_closed_loop(coarse_mca, platform):
    """Two ways to the same shooting Jacobians: the commands agree to round-off."""
    from motioncue.cueing.nmpc import Integrator

    fwd = NonlinearMPC(COARSE.replace(integrator=Integrator(sensitivities="forward")), platform)
    assert fwd.solver.key != coarse_mca.solver.key
    sc = scenarios.get("slalom")
    a = simulate(sc, coarse_mca, duration=3.0)
    b = simulate(sc, fwd, duration=3.0)
    np.testing.assert_allclose(a.legs, b.legs, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.perceived, b.perceived, rtol=0, atol=1e-6)


def test_horizon_is_the_shooting_grid(default_mca):
    np.testing.assert_allclose(default_mca.horizon, 0.01 * np.arange(51), rtol=0, atol=1e-12)


# ------------------------------------------------------------------------- RTI mechanics
@contextlib.contextmanager
def _tight_qp(mca):
    """QPs solved to 1e-12 from a cold start (for exact comparisons); then the configured
    options again and the controller reset."""
    s, opts = mca.solver._solver, mca.config.solver
    tols = ("qp_tol_stat", "qp_tol_eq", "qp_tol_ineq", "qp_tol_comp")
    for k in tols:
        s.options_set(k, 1e-12)
    s.options_set("qp_warm_start", 0)
    try:
        yield
    finally:
        for k in tols:
            s.options_set(k, opts.qp_tol)
        s.options_set("qp_warm_start", opts.qp_warm_start)
        mca.reset(None)


def test_feedback_reference_correction_is_exact(default_mca):
    """Correcting the prepared gradient equals preparing with the new reference (GN)."""
    mca, s = default_mca, default_mca.solver
    N = mca.config.N
    with _tight_qp(mca):
        t = np.linspace(0.0, 0.5, N + 1)
        # the stage references: perceived (6), then the specific force minus gravity (3)
        old = np.zeros((N + 1, mca.model.n_ref))
        new = np.column_stack([0.3 * np.sin(3 * t), 1.0 + 0 * t, 0 * t, 0.02 * t, 0 * t, 0.05 + 0 * t,
                               0.2 * np.sin(3 * t), 0.5 + 0 * t, 0 * t])
        x0 = mca.model.state_from_pose([0.02, -0.01, 0.0, 0.01, 0.02, 0.0], np.zeros(6))
        X, U = np.tile(x0, (N + 1, 1)), np.zeros((N, mca.model.nu))
        params = np.tile(mca.model.stage_weights(), (N + 1, 1))
        s.reset()
        s.set_iterate(X, U)
        s.set_reference(old, params)
        s.prepare()
        s.correct_reference(new)
        st1, u1 = s.feedback(x0)
        u1 = u1.copy()
        s.reset()
        s.set_iterate(X, U)
        s.set_reference(new, params)
        s.prepare()
        st2, u2 = s.feedback(x0)
        assert st1 == st2 == 0
        np.testing.assert_allclose(u1, u2, rtol=1e-7, atol=1e-9)
        assert np.abs(u2).max() > 0.1      # the new reference really moves the platform


def test_advanced_step_feedback_is_the_qp_at_the_measured_state(default_mca):
    """Advanced step: the QP solved at a predicted state and a guessed reference, moved
    along HPIPM's tangential predictor, equals the QP solved at the measured state and the
    new reference. Exact here: no inequality is active, so the QP solution is affine in
    both (to the interior point's tolerance)."""
    mca, s = default_mca, default_mca.solver
    N, m = mca.config.N, mca.model
    with _tight_qp(mca):
        t = np.linspace(0.0, 0.5, N + 1)
        guess = np.column_stack([0.1 + 0 * t, 0.05 * t, 0 * t, 0 * t, 0.01 + 0 * t, 0 * t,
                                 0.1 + 0 * t, 0 * t, 0 * t])
        new = guess + np.column_stack([0.05 * np.sin(4 * t), 0.08 + 0 * t, 0 * t, 0.005 * t,
                                       0 * t, 0.01 + 0 * t, 0.03 * np.sin(4 * t), 0.05 + 0 * t,
                                       0 * t])
        x_pred = m.state_from_pose([0.01, -0.005, 0.0, 0.005, 0.01, 0.0], np.zeros(6))
        x_meas = m.state_from_pose([0.012, -0.004, 0.001, 0.005, 0.011, -0.002],
                                   [0.01, -0.02, 0.0, 0.0, 0.01, 0.0])
        X, U = np.tile(x_pred, (N + 1, 1)), np.zeros((N, m.nu))
        params = np.tile(m.stage_weights(), (N + 1, 1))

        def qp(ref, x0, advanced):
            s.reset()
            s.set_iterate(X, U)
            s.set_reference(ref, params)
            if advanced:
                st, _ = s.prepare_advanced(x_pred)
                u = s.feedback_sensitivity(x_meas - x_pred, new)
            else:
                s.prepare()
                st, u = s.feedback(x0)
            Xs, Us = s.get_iterate()
            return st, u.copy(), Xs.copy(), Us.copy()

        st0, u_pred, _, _ = qp(guess, x_pred, False)
        st1, u1, X1, U1 = qp(guess, None, True)
        st2, u2, X2, U2 = qp(new, x_meas, False)
        assert st0 == st1 == st2 == 0
        assert np.abs(u2 - u_pred).max() > 0.05      # the new data really moves the plan
        np.testing.assert_allclose(u1, u2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(U1, U2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(X1, X2, rtol=0, atol=1e-6)


def test_advanced_step_solves_the_qp_where_a_leg_would_pass_its_margin(coarse_mca, platform):
    """With a leg-speed cap of zero every predicted input is refused, so every sample solves
    its QP at the measured state: the closed loop is the QP-feedback loop."""
    from motioncue.cueing.nmpc import SolverOptions

    assert coarse_mca.config.solver.feedback == "advanced_step"
    strict = NonlinearMPC(COARSE, platform)
    lo, hi, _ = strict._predictor_caps
    strict._predictor_caps = (lo, hi, 0.0)
    qp = NonlinearMPC(COARSE.replace(solver=SolverOptions(feedback="qp")), platform)
    sc = scenarios.get("slalom")
    a, b = simulate(sc, strict, duration=2.0), simulate(sc, qp, duration=2.0)
    steps = a.t.size
    assert a.diagnostics["feedback_resolved"][-1] == steps - 1   # all but the first step
    assert b.diagnostics["feedback_resolved"][-1] == 0
    np.testing.assert_allclose(a.legs, b.legs, rtol=0, atol=1e-6)
    # with the real caps the predictor is used, and on this stretch it is the QP's solution
    # to 1e-6 m (1.04e-7 measured once the soft roll/pitch rate rows are in the QP; 1e-7 held
    # without them)
    c = simulate(sc, coarse_mca, duration=2.0)
    assert c.diagnostics["feedback_resolved"][-1] == 0
    np.testing.assert_allclose(c.legs, b.legs, rtol=0, atol=1e-6)


def _projected_roll_rate(mca, rot_rate, tilt_rate, omega_ref, push):
    """Total roll Euler rate [deg/s] at node 1 after :meth:`NonlinearMPC._project` of an
    input that pushes the rotational roll acceleration to ``push`` (+1 / -1) times its bound,
    from roll rates ``rot_rate`` + ``tilt_rate`` [deg/s], node 1 asked to cue ``omega_ref``."""
    m, h = mca.model, mca.config.time_steps[0]
    x0 = m.state_from_pose(np.zeros(6), np.deg2rad([0, 0, 0, rot_rate + tilt_rate, 0, 0]),
                           tilt_rate=np.deg2rad([tilt_rate, 0.0]))
    u = np.zeros(m.nu)
    u[m.iu.rot.start] = push * m.ubu[m.iu.rot.start]
    saved = mca._params.copy()
    try:
        mca._params[1, 2:4] = np.deg2rad([omega_ref, 0.0])
        v = mca._project(x0, u)
    finally:
        mca._params[:] = saved
    total = m.pose_of(x0)[1][3] + h * (v[m.iu.rot.start] + v[m.iu.tilt.start])
    return float(np.rad2deg(total))


def test_projected_predictor_keeps_the_total_roll_rate_under_the_ceiling(coarse_mca):
    """Issue 13: the tangential predictor's input is projected on the rate ceiling too (not
    only on the band around the reference), so the first interval ends at c x Table 1."""
    m = coarse_mca.model
    lim = float(np.rad2deg(m.tilt_rate_limits[0]))
    c = coarse_mca.config.constraints.rotation_ceiling
    # the rotational acceleration bound alone would take it past Table 1 in one interval
    assert np.rad2deg(m.ubu[m.iu.rot.start]) * coarse_mca.config.time_steps[0] > lim
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 0.0, 2.0, 0.0, +1), c * lim,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 0.0, 2.0, 0.0, -1), -c * lim,
                               rtol=0, atol=1e-9)


def test_projection_only_pushes_a_rate_outside_the_bands_back(coarse_mca):
    """The rows are soft: a rate already past the ceiling may not grow but is not forced
    back in one interval; with a vehicle rotation above the ceiling the band is the
    reference's rate, and Table 1 below it."""
    m, h = coarse_mca.model, coarse_mca.config.time_steps[0]
    lim = float(np.rad2deg(m.tilt_rate_limits[0]))
    step = float(np.rad2deg(m.ubu[m.iu.rot.start])) * h
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 4.0, 0.0, 0.0, +1), 4.0,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 4.0, 0.0, 0.0, -1), 4.0 - step,
                               rtol=0, atol=1e-9)
    omega = 5.0                               # above c x Table 1 and Table 1
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 3.0, 0.0, omega, +1), omega,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(_projected_roll_rate(coarse_mca, 3.0, 0.0, omega, -1),
                               max(omega - lim, 3.0 - step), rtol=0, atol=1e-9)


def test_shift_is_exact_for_a_trajectory_linear_in_time(platform):
    from motioncue.cueing.nmpc import graded_steps

    mca = NonlinearMPC(NMPCConfig(time_steps=graded_steps(0.01, 5, 5, 0.03), backend="ipopt"),
                       platform)
    tau = mca.horizon
    X = np.outer(tau, np.ones(mca.model.nx))
    U = np.outer(tau[:-1], np.ones(mca.model.nu))
    Xs, Us = mca._shifted(X, U)
    inside = tau + 0.01 <= tau[-1]
    np.testing.assert_allclose(Xs[inside, 0], tau[inside] + 0.01, rtol=0, atol=1e-14)
    # piecewise-constant inputs: the interval containing tau_k + dt
    j = np.searchsorted(tau, tau[:-1] + 0.01, side="right") - 1
    np.testing.assert_allclose(Us[:, 0], tau[np.minimum(j, len(tau) - 2)], rtol=0, atol=1e-14)


# ------------------------------------------------------------------------- RTI vs IPOPT
@pytest.fixture(scope="module")
def slalom_cut_ipopt(platform):
    """3 s cut from the middle of the slalom (keeps the IPOPT loop, ~0.1 s per step, short)
    and the converged IPOPT closed loop on it."""
    full = scenarios.get("slalom")
    cut = (full.t >= 3.0) & (full.t <= 6.0)
    sc = Scenario("slalom_cut", full.t[cut] - 3.0, full.f[cut], full.omega[cut])
    ref = ReferenceConfig(prediction="known")
    return sc, ref, simulate(sc, NonlinearMPC(COARSE.replace(backend="ipopt"), platform),
                             reference=ref)


@pytest.mark.parametrize("feedback", ["qp", "advanced_step"])
def test_rti_closed_loop_tracks_like_the_converged_ipopt_loop(coarse_mca, platform,
                                                             slalom_cut_ipopt, feedback):
    from motioncue.cueing.nmpc import SolverOptions

    sc, ref, ipopt = slalom_cut_ipopt
    mca = coarse_mca if feedback == coarse_mca.config.solver.feedback else NonlinearMPC(
        COARSE.replace(solver=SolverOptions(feedback=feedback)), platform)
    assert mca.solver.key == coarse_mca.solver.key      # one library serves both modes
    rti = simulate(sc, mca, reference=ref)
    err = lambda r: np.sqrt(np.mean((r.perceived - r.ref_perceived_scaled) ** 2, axis=0))
    e_rti, e_ipopt = err(rti), err(ipopt)
    # a real tracking problem, not a trivial one (sway; with the roll/pitch rate bound the
    # converged surge error of this cut is 0.029)
    assert e_ipopt[1] > 0.1 and e_ipopt[0] > 0.01
    # 3 % of each channel's RMSE; 1e-4 absolute for channels that are almost zero
    # (3 %: with the soft roll/pitch rate rows the RTI loop differs by up to 2.7 %, measured).
    # The yaw: the vehicle's scaled yaw rate reaches 6.9 deg/s here and both loops ride the
    # soft yaw ceiling (Constraints.yaw_ceiling), the converged one about 5 % past it where the
    # RTI stays on it; both yaw RMSEs (0.0037, 0.0026 rad/s) are below a tenth of the canals'
    # threshold, so the yaw is held to 3 % of that threshold instead (without the ceiling the
    # two agree within 1 %: 0.00566 and 0.00569)
    from motioncue.vestibular import THRESHOLDS

    np.testing.assert_allclose(e_rti[:5], e_ipopt[:5], rtol=0.03, atol=1e-4,
                               err_msg=f"RTI {e_rti} vs IPOPT {e_ipopt}")
    np.testing.assert_allclose(e_rti[5], e_ipopt[5], rtol=0.03, atol=0.03 * THRESHOLDS.yaw,
                               err_msg=f"RTI {e_rti} vs IPOPT {e_ipopt}")
    assert ipopt.diagnostics["solver_failures"][-1] == 0
    assert rti.diagnostics["solver_failures"][-1] == 0


# ------------------------------------------------------------------------- constraints
@pytest.mark.parametrize("name", ["step", "slalom", "slalom2x", "lane_change", "braking"])
def test_constraints_hold_on_the_builtin_maneuvers(coarse_runs, name):
    check_constraints(coarse_runs[name])


def test_constraints_hold_on_the_double_slalom_at_100_hz(default_mca):
    res = simulate(scenarios.get("slalom2x"), default_mca)
    check_constraints(res)
    # the planned legs keep the configured margin (soft constraint, exact L1 penalty)
    margin = default_mca.config.constraints.leg_margin
    lo, hi = res.leg_range
    assert res.legs.min() >= lo + 0.5 * margin and res.legs.max() <= hi - 0.5 * margin


# ------------------------------------------------------------------------- adaptive weights
def _peak_leg_speed_near_limit(res, distance=0.1):
    lo, hi = res.leg_range
    near = np.minimum(res.legs - lo, hi - res.legs) < distance
    return np.abs(res.leg_rates[near]).max() if near.any() else 0.0


def test_adaptive_weights_slow_the_legs_near_their_limits(coarse_runs, platform):
    # E.1.4: the double slalom drives the legs to their limits
    adaptive = coarse_runs["slalom2x"]
    constant = simulate(scenarios.get("slalom2x"),
                        NonlinearMPC(COARSE.replace(adaptive=AdaptiveWeights(mode="constant")),
                                     platform))
    lo, hi = constant.leg_range
    assert np.minimum(constant.legs - lo, hi - constant.legs).min() < 0.05  # reaches the limit
    v_adaptive, v_constant = _peak_leg_speed_near_limit(adaptive), _peak_leg_speed_near_limit(constant)
    assert v_adaptive < 0.8 * v_constant, (v_adaptive, v_constant)
    assert adaptive.diagnostics["w_rp"].max() > 10 * constant.diagnostics["w_rp"].max()


# ------------------------------------------------------------------------- physical signs
def _sustained(name, f_body, duration=8.0, dt=0.02):
    t = np.arange(0.0, duration + dt / 2, dt)
    ramp = np.clip((t - 0.5) / 1.0, 0.0, 1.0)
    f = np.tile([0.0, 0.0, -9.81], (t.size, 1))
    f += ramp[:, None] * np.asarray(f_body)[None, :]
    return Scenario(name, t, f, np.zeros((t.size, 3)))


def test_forward_force_is_cued_by_nose_up_pitch(coarse_mca):
    res = simulate(_sustained("accelerate", [2.0, 0.0, 0.0]), coarse_mca)
    late = res.t > 4.0
    assert np.all(res.pose[late, 4] > 0.0)            # pitch > 0: nose up
    assert np.mean(res.perceived[late, 0]) > 0.3      # and the driver feels it forward


def test_right_turn_force_is_cued_by_rolling_left_side_down(coarse_mca):
    res = simulate(_sustained("right_turn", [0.0, 2.0, 0.0]), coarse_mca)
    late = res.t > 4.0
    assert np.all(res.pose[late, 3] < 0.0)            # roll < 0
    assert np.mean(res.perceived[late, 1]) > 0.3


# ------------------------------------------------------------------------- failure handling
def _run(mca, inputs, platform):
    from motioncue.emulator import PlatformEmulator

    emu = PlatformEmulator(platform, mca.dt)
    state = emu.reset()
    mca.reset(state)
    cmds = []
    for inp in inputs:
        cmd = mca.step(inp, state)
        cmds.append(cmd)
        state = emu.step(cmd)
    return cmds, state


def test_nan_reference_falls_back_and_is_counted(coarse_mca, platform):
    good = _inp(coarse_mca, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    nan = _inp(coarse_mca, [np.nan, 1.0, 0.0, 0.0, 0.0, 0.0])
    cmds, _ = _run(coarse_mca, [good] * 20 + [nan] * 2 + [good] * 20, platform)
    d = coarse_mca.diagnostics()
    assert d["invalid_reference"] == 2 and d["fallback_plan"] == 2
    assert d["solver_failures"] == 0 and d["fallback"] == 0.0   # recovered
    for c in cmds:
        assert np.all(np.isfinite(c.pose_accel))
        assert np.all(np.isfinite(platform.leg_lengths(c.pose)))


def test_solver_failures_use_the_plan_then_return_to_neutral(coarse_mca, platform, monkeypatch):
    mca = coarse_mca
    real = mca.solver.feedback
    calls = {"n": 0}

    def failing(x0):
        calls["n"] += 1
        if 20 < calls["n"] <= 30:             # ten consecutive failures
            status, u = real(x0)
            return 4, np.full_like(u, np.nan)
        return real(x0)

    monkeypatch.setattr(mca.solver, "feedback", failing)
    good = _inp(mca, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    cmds, state = _run(mca, [good] * 60, platform)
    d = mca.diagnostics()
    k = mca.config.fallback.max_failures
    assert d["solver_failures"] == 10
    assert d["fallback_plan"] == k and d["fallback_neutral"] == 10 - k
    assert d["consecutive_failures"] == 0 and d["fallback"] == 0.0
    lo, hi = platform.limits.leg_range
    for c in cmds:
        legs = platform.leg_lengths(c.pose + c.pose_rate * mca.dt + 0.5 * c.pose_accel * mca.dt**2)
        assert np.all(legs >= lo) and np.all(legs <= hi)


def test_nan_measurement_uses_the_prediction(coarse_mca, platform):
    mca = coarse_mca
    mca.reset(neutral_state(platform.neutral_legs))
    good = _inp(mca, [0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    state = neutral_state(platform.neutral_legs)
    mca.step(good, state)
    bad = neutral_state(platform.neutral_legs)
    object.__setattr__(bad, "pose", np.full(6, np.nan))
    cmd = mca.step(good, bad)
    assert mca.diagnostics()["invalid_measurement"] == 1
    assert np.all(np.isfinite(cmd.pose)) and np.all(np.isfinite(cmd.pose_accel))


def test_commands_never_leave_the_leg_range(coarse_mca, platform):
    """A plan that would drive a leg past its limit within the interval is braked."""
    mca = coarse_mca
    m = mca.model
    # near the surge limit and moving fast towards it
    x0 = m.state_from_pose([0.55, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0])
    before = mca.counters["command_clamped"]
    cmd = mca._command(x0, np.array([7.0, 0, 0, 0, 0, 0, 0, 0, 0]))
    assert mca.counters["command_clamped"] == before + 1
    lo, hi = platform.limits.leg_range
    end = cmd.pose + cmd.pose_rate * mca.dt + 0.5 * cmd.pose_accel * mca.dt**2
    legs = platform.leg_lengths(end)
    assert np.all(legs >= lo) and np.all(legs <= hi)


def test_diagnostics_report_the_phases(coarse_runs):
    d = coarse_runs["slalom"].diagnostics
    for key in ("status", "qp_status", "qp_iter", "sqp_iter", "feedback_time", "preparation_time",
                "w_rp", "w_vp", "solver_failures", "fallback_plan", "fallback_neutral",
                "command_clamped", "invalid_reference", "tilt_rate_ratio",
                "rotation_rate_ratio"):
        assert key in d
    assert np.all(d["feedback_time"] > 0) and np.all(d["preparation_time"] > 0)
    assert np.all(d["qp_iter"] >= 1)

"""Linear MPC (thesis appendix C): model, QP against closed-form LQ, constraints, signs, loop."""

import numpy as np
import pytest
from scipy.linalg import expm

from motioncue.cueing.lmpc import controller as lmpc
from motioncue.cueing.lmpc.eyebox import EyeBox
from motioncue.cueing.lmpc import LinearMPC, LinearMPCConfig, blocking_matrix, cueing_model
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform
from motioncue.protocol import CueingInput, neutral_state
from motioncue.vestibular import TILT_RATE_LIMITS, VestibularModel

pytestmark = pytest.mark.acados
N = 50
DT = 0.01


@pytest.fixture(scope="module")
def platform():
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def box(platform):
    from motioncue.cueing.lmpc.eyebox import compute_eye_box

    cfg = LinearMPCConfig()
    return compute_eye_box(platform, cfg.attitude, cfg.box_margin, rate_limits=cfg.rate_limits,
                           max_extent=cfg.box_max_extent)


@pytest.fixture(scope="module")
def mpcs(platform, box):
    """One MPC per QP back end (built once: acados compiles on first use)."""
    out = {}
    for key, kw in {"acados": {}, "acados-coupled": dict(decouple=False),
                    "daqp": dict(solver="daqp"), "qpoases": dict(solver="qpoases")}.items():
        out[key] = LinearMPC(LinearMPCConfig(eye_box=box, **kw), platform)
    return out


def _input(perceived, t=0.0):
    p = np.asarray(perceived, dtype=float)
    return CueingInput(t=t, f=np.zeros(3), omega=np.zeros(3), perceived=p, preview=None)


# ------------------------------------------------------------------------------ model


def test_model_dimensions_and_output_order():
    m = cueing_model(DT)
    assert (m.A.shape, m.B.shape, m.C.shape, m.D.shape) == ((21, 21), (21, 6), (18, 21), (18, 6))
    # angular rate output is the input omega itself (C.32: D_v has I on alpha_dot)
    np.testing.assert_array_equal(m.D[m.rows("angular_rate")], np.hstack([np.zeros((3, 3)),
                                                                          np.eye(3)]))


def test_model_reuses_the_vestibular_matrices():
    """Same canal/otolith/tilt blocks as VestibularModel(tilt_coordination=True), omega shared."""
    vm = VestibularModel("telban", dt=DT, tilt_coordination=True)
    m = cueing_model(DT)
    np.testing.assert_array_equal(m.A[:15, :15], vm.A)
    np.testing.assert_array_equal(m.B[:15, 0:3], vm.B[:, 0:3])
    np.testing.assert_array_equal(m.B[:15, 3:6], vm.B[:, 3:6] + vm.B[:, 6:9])


def _continuous_step(m, u, t):
    """Exact continuous step response y(t) = C int_0^t e^{A s} ds B u + D u (matrix exponential)."""
    n, k = m.A.shape[0], m.B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:] = m.A, m.B
    out = []
    for tk in t:
        x = expm(M * tk)[:n, n:] @ u
        out.append(m.C @ x + m.D @ u)
    return np.array(out)


def test_discrete_step_response_converges_like_dt_squared():
    """Tustin's state is not the physical one: start from the state that is physically at rest
    under the step input (``discrete_state(0, u)``), else the error is O(dt) from t = 0."""
    u = np.array([1.0, -0.5, 0.2, 0.01, 0.02, -0.03])
    times = np.linspace(0.0, 2.0, 21)
    errors = []
    for dt in (0.004, 0.002, 0.001):
        m = cueing_model(dt)
        steps = int(round(2.0 / dt))
        x = m.discrete_state(np.zeros(21), u)
        ys = []
        for _ in range(steps + 1):
            ys.append(m.Cd @ x + m.Dd @ u)
            x = m.Ad @ x + m.Bd @ u
        ys = np.array(ys)[np.round(times / dt).astype(int)]
        ref = _continuous_step(m, u, times)
        errors.append(np.max(np.abs(ys - ref)))
    ratios = errors[1] / errors[0], errors[2] / errors[1]
    # Tustin is second order: halving dt divides the error by about 4
    assert all(0.2 < r < 0.3 for r in ratios), (errors, ratios)
    assert errors[-1] < 1e-3


def test_tustin_outputs_keep_the_dc_gain():
    m = cueing_model(DT)
    # sustained unit forward acceleration: the perceived f_x settles to the otolith gain 0.4
    u = np.array([1.0, 0, 0, 0, 0, 0])
    x = np.zeros(21)
    for _ in range(6000):
        x = m.Ad @ x + m.Bd @ u
    y = m.Cd @ x + m.Dd @ u
    np.testing.assert_allclose(y[0], 0.4, atol=1e-3)
    # a held nose-up pitch of 0.01 rad is felt as +g * 0.01 forward (times the gain 0.4)
    m2 = cueing_model(DT)
    xc = np.zeros(21)
    xc[13] = 0.01                                    # pitch angle state
    oto = slice(6, 12)
    xc[oto] = -np.linalg.solve(m2.A[oto, oto], m2.A[oto, 12:15] @ xc[12:15])
    y = m2.C @ xc
    np.testing.assert_allclose(y[0], 0.4 * 9.81 * 0.01, rtol=1e-12)
    np.testing.assert_allclose(y[1], 0.0, atol=1e-15)


# ------------------------------------------------------------------------------ QP vs LQ


def _batch_lq(mpc, zref, T=None):
    """Closed-form unconstrained LQ by batch least squares, built by simulating the model."""
    m, qp = mpc.model, mpc.qp
    nu, n = 6, N
    Cz, Dz = qp.Cz, qp.Dz
    Q = np.diag(qp.Q)
    Qn = np.diag(qp.Q_terminal)

    def outputs(x0, U):
        x, Z = x0.copy(), []
        for k in range(n):
            Z.append(Cz @ x + Dz @ U[k])
            x = m.Ad @ x + m.Bd @ U[k]
        Z.append(Cz @ x)
        return np.concatenate(Z)

    x0 = mpc._x.copy()
    free = outputs(x0, np.zeros((n, nu)))
    cols = []
    for j in range(n * nu):
        U = np.zeros(n * nu)
        U[j] = 1.0
        cols.append(outputs(np.zeros(21), U.reshape(n, nu)))
    G = np.array(cols).T
    if T is not None:
        G = G @ np.kron(T, np.eye(nu))
    w = np.concatenate([np.tile(Q, n), Qn])
    r = zref.ravel() - free
    Up = np.linalg.solve(G.T @ (w[:, None] * G), G.T @ (w * r))
    U = Up.reshape(-1, nu)
    return U if T is None else T @ U


def _zref(perceived):
    z = np.zeros((N + 1, 21))
    z[:, :6] = perceived
    return z


def _inside(mpc, U, slack=1e-4):
    """All bounds hold with room to spare (so the unconstrained optimum is the QP's)."""
    qp = mpc.qp
    Y = mpc.predict(U)
    rows = np.concatenate([np.arange(18)[mpc.model.rows(n)] for n in lmpc._CONSTRAINED])
    c = Y[:, rows]
    return (np.all(c > qp.c_lo + slack) and np.all(c < qp.c_hi - slack)
            and np.all(U > qp.u_lo + slack) and np.all(U < qp.u_hi - slack))


SMALL = [0.05, -0.03, 0.02, 0.001, -0.002, 0.004]


@pytest.mark.parametrize("key", ["acados", "acados-coupled", "daqp", "qpoases"])
def test_unconstrained_qp_equals_closed_form_lq(mpcs, key):
    mpc = mpcs[key]
    mpc.reset(None)
    U_lq = _batch_lq(mpc, _zref(SMALL))
    assert _inside(mpc, U_lq)
    U, status, _ = mpc.plan(_input(SMALL))
    assert status == 0
    np.testing.assert_allclose(U, U_lq, atol=1e-6, rtol=0)


def test_unconstrained_from_a_moving_state(mpcs):
    """Same check after some steps, so x0 is not zero (all four back ends agree with LQ)."""
    for mpc in mpcs.values():
        mpc.reset(None)
        for k in range(30):
            mpc.step(_input(SMALL, t=k * DT), None)
        U_lq = _batch_lq(mpc, _zref(SMALL))
        assert _inside(mpc, U_lq)
        U, status, _ = mpc.plan(_input(SMALL))
        np.testing.assert_allclose(U, U_lq, atol=1e-6, rtol=0)


def test_input_blocking_equals_blocked_closed_form(platform, box):
    lengths = [1, 1, 2, 2, 4, 8, 16, 16]
    T = blocking_matrix(lengths)
    for solver in ("acados", "daqp"):
        mpc = LinearMPC(LinearMPCConfig(eye_box=box, solver=solver,
                                        blocking=tuple(map(tuple, T.astype(int)))), platform)
        U_lq = _batch_lq(mpc, _zref(SMALL), T=T)
        assert _inside(mpc, U_lq)
        U, status, _ = mpc.plan(_input(SMALL))
        assert status == 0
        np.testing.assert_allclose(U, U_lq, atol=1e-6, rtol=0)
        # the plan is piecewise constant on the blocks
        np.testing.assert_array_equal(U[4], U[5])
        np.testing.assert_array_equal(U[-16], U[-1])


# ------------------------------------------------------------------------------ constraints


BIG = [0.4 * 4.0, -0.4 * 3.0, 0.0, 0.0, 0.0, 0.3]


@pytest.mark.parametrize("key", ["acados", "daqp"])
def test_active_constraints_are_met_in_the_prediction(mpcs, key):
    """Drive hard into the bounds: every bound holds to 1e-6 and some are really active."""
    mpc = mpcs[key]
    mpc.reset(None)
    qp = mpc.qp
    rows = np.concatenate([np.arange(18)[mpc.model.rows(n)] for n in lmpc._CONSTRAINED])
    active_inputs = active_outputs = 0
    for k in range(120):
        U, status, _ = mpc.plan(_input(BIG, t=k * DT))
        assert status == 0
        Y = mpc.predict(U)[:, rows]
        assert np.all(U >= qp.u_lo - 1e-6) and np.all(U <= qp.u_hi + 1e-6)
        assert np.all(Y >= qp.c_lo - 1e-6) and np.all(Y <= qp.c_hi + 1e-6)
        active_inputs += int(np.sum(np.minimum(U - qp.u_lo, qp.u_hi - U) < 1e-6))
        active_outputs += int(np.sum(np.minimum(Y - qp.c_lo, qp.c_hi - Y) < 1e-6))
        mpc.step(_input(BIG, t=k * DT), None)
    # the pitch/roll rate limits and the eye box / angle bounds were really active
    assert active_inputs > 0 and active_outputs > 0


def test_tilt_rate_stays_below_table_1(mpcs):
    mpc = mpcs["acados"]
    mpc.reset(None)
    for k in range(200):
        cmd = mpc.step(_input(BIG, t=k * DT), None)
        assert abs(cmd.pose_rate[3]) <= TILT_RATE_LIMITS.roll + 1e-6
        assert abs(cmd.pose_rate[4]) <= TILT_RATE_LIMITS.pitch + 1e-6


def test_constrained_solutions_agree_across_back_ends(mpcs):
    """Decoupled and coupled HPIPM (interior point) and DAQP (active set) give one optimum."""
    ref = mpcs["daqp"]
    ref.reset(None)
    for k in range(40):
        ref.step(_input(BIG, t=k * DT), None)
    U_ref, _, _ = ref.plan(_input(BIG))
    for key in ("acados", "acados-coupled", "qpoases"):
        mpc = mpcs[key]
        mpc._x = ref._x.copy()
        U, status, _ = mpc.plan(_input(BIG))
        assert status == 0
        np.testing.assert_allclose(U, U_ref, atol=1e-6, err_msg=key)


def test_split_finds_the_four_groups(mpcs):
    groups = lmpc.split_qp(mpcs["acados"].qp)
    inputs = sorted(tuple(int(i) for i in g[2]) for g in groups)
    # (a_x, pitch rate), (a_y, roll rate), (a_z,), (yaw rate,)
    assert inputs == [(0, 4), (1, 3), (2,), (5,)]


# ------------------------------------------------------------------------------ signs, loop


def _run(mpc, f, seconds=4.0):
    """Own loop: perceived reference of a sustained specific force from the vestibular model."""
    vm = VestibularModel("telban", dt=DT)
    mpc.reset(None)
    cmd = None
    for k in range(int(seconds / DT)):
        per = vm.step(np.concatenate([f, np.zeros(3)]))
        cmd = mpc.step(CueingInput(t=k * DT, f=f, omega=np.zeros(3), perceived=per), None)
    return cmd


def test_forward_force_pitches_nose_up(mpcs):
    cmd = _run(mpcs["acados"], np.array([2.0, 0.0, -9.81]))
    assert cmd.pose[4] > 0.01                    # pitch [rad]
    assert abs(cmd.pose[3]) < 1e-6


def test_right_turn_rolls_left_side_down(mpcs):
    cmd = _run(mpcs["acados"], np.array([0.0, 2.0, -9.81]))
    assert cmd.pose[3] < -0.01                   # roll [rad]
    assert abs(cmd.pose[4]) < 1e-6


def test_known_preview_is_anticipated(mpcs):
    """A step 0.3 s ahead in a "known" preview moves the plan now; a flat preview does not."""
    from motioncue.protocol import Preview

    mpc = mpcs["acados"]
    per = np.zeros((N + 1, 6))
    per[30:, 0] = 0.4
    t = mpc.horizon
    future = Preview(t=t, f=np.zeros((N + 1, 3)), omega=np.zeros((N + 1, 3)), perceived=per)
    flat = Preview(t=t, f=np.zeros((N + 1, 3)), omega=np.zeros((N + 1, 3)),
                   perceived=np.zeros((N + 1, 6)))
    mpc.reset(None)
    U_flat, _, _ = mpc.plan(CueingInput(t=0.0, f=np.zeros(3), omega=np.zeros(3),
                                        perceived=np.zeros(6), preview=flat))
    np.testing.assert_allclose(U_flat, 0.0, atol=1e-9)
    U, _, _ = mpc.plan(CueingInput(t=0.0, f=np.zeros(3), omega=np.zeros(3),
                                   perceived=np.zeros(6), preview=future))
    assert np.abs(U[0]).max() > 1e-3             # the plan reacts now
    assert U[:30, 4].max() > 1e-3                # nose-up tilt starts before the step
    assert mpc.predict(U)[30:, 0].mean() > 0.05  # and the forward cue is produced
    # and the reference rows really follow the preview (zero-padded platform outputs)
    z = mpc._zref(CueingInput(t=0.0, f=np.zeros(3), omega=np.zeros(3), perceived=np.zeros(6),
                              preview=future))
    np.testing.assert_array_equal(z[:, :6], per)
    np.testing.assert_array_equal(z[:, 6:], 0.0)


def test_command_reaches_the_next_planned_pose(mpcs):
    """pose + rate dt + accel dt^2 / 2 is the pose the next command starts from."""
    mpc = mpcs["acados"]
    mpc.reset(None)
    cmds = [mpc.step(_input(BIG, t=k * DT), None) for k in range(60)]
    for c0, c1 in zip(cmds[:-1], cmds[1:]):
        end = c0.pose + c0.pose_rate * DT + 0.5 * c0.pose_accel * DT ** 2
        # differs only through the next sample's re-optimised input (Tustin feed-through)
        np.testing.assert_allclose(end, c1.pose, atol=2e-4)


def test_fallback_uses_the_shifted_plan(mpcs, monkeypatch):
    mpc = mpcs["acados"]
    mpc.reset(None)
    for k in range(10):
        mpc.step(_input(SMALL, t=k * DT), None)
    plan = mpc._plan.copy()
    before = mpc.diagnostics()["fallbacks"]
    monkeypatch.setattr(mpc._solver, "solve", lambda x0, z: (np.full((N, 6), np.nan), 4, 0.0))
    mpc.step(_input(SMALL), None)
    d = mpc.diagnostics()
    assert d["fallback"] == 1.0 and d["fallbacks"] == before + 1
    np.testing.assert_array_equal(mpc._plan[:-1], plan[1:])


def test_unreachable_plan_is_never_commanded(platform):
    """With a box far too big the plan leaves the workspace; the command holds a safe pose."""
    huge = EyeBox(lower=np.full(3, -1.0), upper=np.full(3, 1.0), velocity=np.full(3, 5.0),
                  attitude=LinearMPCConfig().attitude, margin=0.0, leg_slack=0.0)
    w = lmpc.LinearMPCWeights(position=(1e-6,) * 3, velocity=(1e-6,) * 3)
    mpc = LinearMPC(LinearMPCConfig(eye_box=huge, weights=w, solver="daqp"), platform)
    for k in range(400):
        cmd = mpc.step(_input([3.0, 3.0, 0, 0, 0, 0], t=k * DT), None)
        assert platform.is_reachable(cmd.pose)
    assert mpc.diagnostics()["ik_holds"] > 0


def test_reset_from_a_tilted_platform_starts_at_rest(mpcs):
    mpc = mpcs["acados"]
    pose = np.array([0.02, -0.01, 0.0, 0.0, 0.03, 0.0])
    legs = mpc.platform.leg_lengths(pose)
    state = neutral_state(legs)
    state = type(state)(t=0.0, pose=pose, pose_rate=np.zeros(6), pose_accel=np.zeros(6),
                        legs=legs, leg_rates=np.zeros(6))
    mpc.reset(state)
    U = np.zeros((N, 6))
    Y = mpc.predict(U)
    np.testing.assert_allclose(Y[0, mpc.model.rows("angle")], pose[3:], atol=1e-12)
    from motioncue.cueing.lmpc.eyebox import eye_from_pose

    np.testing.assert_allclose(Y[0, mpc.model.rows("position")],
                               eye_from_pose(pose, mpc.platform.geometry.eye_point), atol=1e-12)
    # the held tilt is felt as a steady specific force, not as a transient
    np.testing.assert_allclose(Y[0, 0], 0.4 * 9.81 * 0.03, rtol=1e-9)


# ------------------------------------------------------------------------------ config


def test_bad_configs_are_refused():
    with pytest.raises(ConfigError, match="blocking"):
        LinearMPCConfig(blocking=((1, 0),) * 50 + ((0, 0),))
    with pytest.raises(ConfigError, match="blocking"):
        LinearMPCConfig(blocking=tuple(map(tuple, blocking_matrix([25, 25])[::-1].astype(int))))
    with pytest.raises(ConfigError, match="acceleration"):
        lmpc.LinearMPCWeights(acceleration=(0.0, 1.0, 1.0))
    with pytest.raises(ConfigError, match="solver"):
        LinearMPCConfig(solver="gurobi")
    with pytest.raises(ConfigError, match="tilt_rate_limit"):
        LinearMPCConfig(tilt_rate_limit=(0.0, 0.1))


def test_blocking_matrix_is_c12():
    T = blocking_matrix([1, 1, 3])
    np.testing.assert_array_equal(T, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1]])
    assert lmpc.block_lengths(T, 5) == (1, 1, 3)


# ------------------------------------------------------------------------------ harness


@pytest.mark.slow
@pytest.mark.parametrize("name, duration", [("slalom", None), ("lap", 12.0)])
def test_closed_loop_keeps_every_leg_in_range(platform, box, name, duration):
    import motioncue
    from motioncue import scenarios

    mpc = LinearMPC(LinearMPCConfig(eye_box=box), platform)
    res = motioncue.simulate(scenarios.get(name), mpc, platform, duration=duration)
    g = platform.geometry
    assert res.legs.min() >= g.leg_min and res.legs.max() <= g.leg_max
    assert res.cmd_pose.shape[0] == res.t.size
    # every commanded pose was inside the leg range too (checked by the MPC before sending)
    assert np.all(platform.is_reachable(res.cmd_pose))
    assert res.event_counts().get("end_stop", 0) == 0
    assert res.event_counts().get("setpoint_clamped", 0) == 0
    assert np.nanmax(res.diagnostics["fallbacks"]) == 0

"""The offline optimum ("oracle"): the NMPC's problem over the whole drive, solved once.

With perfect knowledge of the future, the best any MCA can do under the NMPC's platform,
constraints and perception model is the solution of the NMPC's optimal control problem over
the *whole* drive. :func:`solve_oracle` builds that NLP from the same CasADi description the
NMPC uses (:class:`~motioncue.cueing.nmpc.model.NMPCModel`: its dynamics, residuals, weights,
bounds and soft leg constraints), on a coarser grid, and solves it to convergence with IPOPT;
:class:`OracleMCA` plays the solution back through the emulator like any MCA.

Formulation (the NMPC's, with the horizon stretched over the drive):

* one multiple-shooting interval of ``grid_step`` seconds per node (default: the multiple of
  the controller's ``dt`` closest to 0.05 s, five 10 ms samples), integrated by the model's own ERK map
  (:meth:`NMPCModel.integrator`, the config's tableau and step length, so the dynamics are
  integrated exactly as in the NMPC); the input is held over each interval;
* stage ``k`` is weighted by ``grid_step / dt`` (the model's per-sample weights, so the cost
  per second equals the NMPC's), its reference is the scaled perceived reference of the
  drive at the node's time (perfect knowledge), the adaptive weights are the neutral ones
  (``NMPCModel.stage_weights()``: eq. 45 is a receding-horizon device; over the whole drive
  the leg constraints themselves keep the legs in range);
* the same hard bounds (inputs, tilt rates at nodes 1..N, the total Euler acceleration) and
  the same soft leg constraints with L1 and L2 slack penalties; node 0 is the neutral state;
* Gauss-Newton Hessian (the residuals' Jacobian), as the NMPC's RTI and IPOPT reference.

Why a coarser grid and the whole drive at once (not overlapping windows): the NLP is banded
(one stage couples only to the next), so IPOPT's sparse factorisation grows linearly with
the number of intervals; the lap's 129 s at 0.05 s is 2577 intervals and about 1.5e5
variables, solved in minutes on one core. Between nodes the planned platform motion is
known exactly (the kinematic states are double integrators of the held input), so the replay
evaluates the plan at every controller sample without interpolation error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import positive_float, positive_int
from ..errors import ConfigError, SolverUnavailableError
from ..protocol import CueingInput, PlatformCommand, PlatformState

__all__ = ["OracleConfig", "OracleSolution", "OracleMCA", "solve_oracle", "build_oracle",
           "DEFAULT_GRID_STEP"]

#: Default shooting interval [s]: five 10 ms samples. The lap (129 s) is then 2577 intervals,
#: about 1.5e5 variables: about 70 s of one core (IPOPT with MUMPS, 29 iterations).
DEFAULT_GRID_STEP = 0.05


@dataclass(frozen=True)
class OracleConfig:
    """How the whole-drive NLP is built and solved."""

    #: Length of each shooting interval [s], a multiple of the controller's ``dt``; None:
    #: the multiple of ``dt`` closest to :data:`DEFAULT_GRID_STEP`.
    grid_step: float | None = None
    #: IPOPT's convergence tolerance (scaled NLP error) [-].
    tol: float = 1e-6
    #: IPOPT's iteration limit [-].
    max_iter: int = 3000  # the roll/pitch rate-excess rows bind often: ~900 iterations on slalom2x
    #: IPOPT's print level (0 silent, 5 per iteration) [-].
    print_level: int = 0

    def __post_init__(self):
        if self.grid_step is not None:
            positive_float("oracle.grid_step", self.grid_step, unit="s")
        positive_float("oracle.tol", self.tol)
        positive_int("oracle.max_iter", self.max_iter)
        positive_int("oracle.print_level", self.print_level, minimum=0)
        if self.print_level > 12:
            raise ConfigError("oracle.print_level", self.print_level, "an integer in [0, 12]")


@dataclass(frozen=True)
class OracleSolution:
    """The whole-drive optimum on its grid."""

    #: Node times from the start of the drive [s], shape (N + 1,).
    t: np.ndarray
    #: States at the nodes, shape (N + 1, nx).
    X: np.ndarray
    #: Inputs held over each interval, shape (N, nu).
    U: np.ndarray
    #: Largest slack of the soft leg constraints [m or m/s] (0: every constraint held).
    max_slack: float
    #: IPOPT's return status, iteration count, objective and wall time [s].
    status: str
    iterations: int
    cost: float
    solve_time: float
    #: Time to build the NLP [s].
    build_time: float
    #: Everything else worth recording (sizes, grid, NMPC config summary).
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """Whether IPOPT reported convergence (to the tolerance or to the acceptable one)."""
        return self.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _grid(duration: float, dt: float, step: float | None) -> tuple[int, int]:
    if step is None:
        step = max(1, round(DEFAULT_GRID_STEP / dt)) * dt
    ratio = step / dt
    per = int(round(ratio))
    if per < 1 or abs(ratio - per) > 1e-6 * ratio:
        raise ConfigError("oracle.grid_step", step, f"a multiple of the sample time dt = {dt:g} s")
    # one interval past the end, so that the last sample is inside the plan, not on its end
    n = int(math.ceil(duration / step - 1e-9)) + 1
    return n, per


def solve_oracle(perceived: np.ndarray, dt: float, model, config: OracleConfig | None = None,
                 omega: np.ndarray | None = None, f: np.ndarray | None = None) -> OracleSolution:
    """Solve the NMPC's problem over a whole drive with perfect knowledge of the future.

    Parameters
    ----------
    perceived : ndarray, shape (n, 6)
        The scaled perceived reference of the drive at every controller sample
        (``Reference.perceived_scaled``) [m/s^2, rad/s].
    dt : float
        Controller sample time [s] (the reference's).
    model : NMPCModel
        The NMPC's problem description (:func:`motioncue.cueing.builders.nmpc_model`).
    config : OracleConfig, optional
    omega : ndarray, shape (n, 3), optional
        The scaled vehicle angular velocity at the same samples (``Reference.omega_scaled``)
        [rad/s]: the rotation the NMPC's roll/pitch rate bound lets the platform have beyond
        Table 1. None: zero (the bound then holds the platform's absolute roll/pitch rate).
    f : ndarray, shape (n, 3), optional
        The scaled specific force at the same samples (``Reference.f_scaled``) [m/s^2], the
        reference of the NMPC's specific-force rows (``CostWeights.specific_force``). None:
        upright gravity (those rows then pull towards no force).

    Returns
    -------
    OracleSolution
    """
    import casadi as ca

    if not ca.has_nlpsol("ipopt"):
        raise SolverUnavailableError("casadi's IPOPT plugin is not available: the oracle needs it")
    config = config or OracleConfig()
    perceived = np.asarray(perceived, dtype=float)
    if perceived.ndim != 2 or perceived.shape[1] != 6 or perceived.shape[0] < 2:
        raise ConfigError("perceived", perceived.shape, "an (n, 6) array with n >= 2")
    tic = time.perf_counter()
    duration = (perceived.shape[0] - 1) * dt
    N, per = _grid(duration, dt, config.grid_step)
    h = per * dt
    m = model
    nx, nu = m.nx, m.nu
    params = np.asarray(m.stage_weights(), dtype=float).ravel()
    if params.size != m.np_:
        raise ConfigError("nmpc model parameters", m.np_,
                          f"{params.size} parameters per node as NMPCModel.stage_weights() gives")
    # references at the nodes; past the end of the drive the last sample is held
    idx = np.minimum(np.arange(N + 1) * per, perceived.shape[0] - 1)
    node_params = np.tile(params, (N + 1, 1))
    if omega is not None:
        omega = np.asarray(omega, dtype=float)
        if omega.shape != (perceived.shape[0], 3) or not np.all(np.isfinite(omega)):
            raise ConfigError("omega", omega.shape, f"a finite ({perceived.shape[0]}, 3) array, one row per "
                              "sample of perceived")
        # the vehicle's scaled roll, pitch and yaw rate, which the NMPC's rate rows measure
        # the platform's rates against
        m.set_rotation(node_params, omega[idx])
    # the model's own layout of the stage references (the perceived preview and zeros)
    if f is not None:
        f = np.asarray(f, dtype=float)
        if f.shape != (perceived.shape[0], 3) or not np.all(np.isfinite(f)):
            raise ConfigError("f", f.shape, f"a finite ({perceived.shape[0]}, 3) array, one row per "
                              "sample of perceived")
        f = f[idx]
    else:
        f = np.tile([0.0, 0.0, -m.g], (idx.size, 1))
    ref = np.asarray(m.reference_rows(perceived[idx], f), dtype=float)
    # the reference's perceived rotation (Constraints.perceived_yaw, .perceived_roll_pitch)
    node_params[:, m.perceived_columns] = perceived[idx, 3:6]
    if m.sustained_tilt:
        # the low-pass of the drive's force on the oracle's nodes (CostWeights.sustained_tilt)
        node_params[:, m.tilt_columns] = m.sustained_tilt_of(f, None, idx * dt)

    cfg = m.config
    c = cfg.constraints
    zl, Zl = float(c.slack_l1), float(c.slack_l2)
    scale = h / cfg.dt
    soft_sel = m.idxbx[m.soft_bx] if m.soft_bx.size else np.zeros(0, dtype=int)
    nsl = m.nh + soft_sel.size
    soft_lo = np.concatenate([m.lbx[m.soft_bx], m.lh]) if nsl else np.zeros(0)
    soft_up = np.concatenate([m.ubx[m.soft_bx], m.uh]) if nsl else np.zeros(0)
    ny, ny_e = m.ny, m.ny_e
    W = ca.DM(m.W)
    W_e = ca.DM(m.W_e)

    # ---- one stage as CasADi functions of z_k = (x_k, u_k, sl_k, su_k)
    x, u, p = m.x, m.u, m.p
    sl = ca.SX.sym("sl", nsl)
    su = ca.SX.sym("su", nsl)
    r = ca.SX.sym("r", m.ny)
    x_next = ca.SX.sym("x_next", nx)
    F = m.integrator(h)
    # the rows of a solver that knows the whole drive: the rate rows without the attitude
    # brake, the attitude bound itself as linear rows (NMPCModel.h_offline, .attitude)
    soft_expr = ca.vertcat(x[soft_sel.tolist()], m.h_offline) if nsl else ca.SX.zeros(0, 1)
    att_lim = m.attitude_bounds

    def soft_rows():
        # lower - sl <= e <= upper + su with sl, su >= 0, written as two one-sided rows
        return [soft_expr + sl, soft_expr - su]

    z = ca.vertcat(x, u, sl, su)
    res = ca.sqrt(scale * W) * (m.y - r)
    slack_res = math.sqrt(scale * Zl) * ca.vertcat(sl, su)
    cost = 0.5 * ca.sumsqr(res) + scale * zl * ca.sum1(ca.vertcat(sl, su)) + 0.5 * ca.sumsqr(slack_res)
    g_stage = ca.vertcat(F(x, u, p) - x_next, ca.mtimes(ca.DM(m.D_g), u), *soft_rows(),
                         m.attitude)
    jr = ca.jacobian(ca.vertcat(res, slack_res), z)
    stage = ca.Function("stage", [z, x_next, p, r], [cost, g_stage])
    stage_h = ca.Function("stage_h", [z, p, r], [ca.mtimes(jr.T, jr)])
    # derivatives stage by stage (SX), mapped below: CasADi's MX differentiation of the mapped
    # stage is ~10x slower than evaluating these sparse stage Jacobians
    stage_grad = ca.Function("stage_grad", [z, p, r], [ca.gradient(cost, z)])
    stage_jac = ca.Function("stage_jac", [z, p], [ca.jacobian(g_stage, z)])
    zN = ca.vertcat(x, sl, su)
    # the terminal residual is the state part of the stage residual, which comes first
    res_e = ca.sqrt(W_e) * (m.y_e - r[:ny_e])
    slack_e = math.sqrt(Zl) * ca.vertcat(sl, su)
    cost_e = 0.5 * ca.sumsqr(res_e) + zl * ca.sum1(ca.vertcat(sl, su)) + 0.5 * ca.sumsqr(slack_e)
    g_end = ca.vertcat(*(soft_rows() if nsl else []), m.attitude)
    jr_e = ca.jacobian(ca.vertcat(res_e, slack_e), zN)
    final = ca.Function("final", [zN, p, r], [cost_e, g_end])
    final_h = ca.Function("final_h", [zN, p, r], [ca.mtimes(jr_e.T, jr_e)])
    final_grad = ca.Function("final_grad", [zN, p, r], [ca.gradient(cost_e, zN)])
    final_jac = ca.Function("final_jac", [zN, p], [ca.jacobian(g_end, zN)])

    # ---- the whole drive: stages mapped over N (one C loop, not N copies of the graph)
    nz, nzN = nx + nu + 2 * nsl, nx + 2 * nsl
    Z = ca.MX.sym("Z", nz, N)
    ZN = ca.MX.sym("ZN", nzN)
    P = ca.MX.sym("P", m.np_, N + 1)
    REF = ca.MX.sym("REF", ny, N + 1)
    X_next = ca.horzcat(Z[:nx, 1:], ZN[:nx]) if N > 1 else ZN[:nx]
    costs, gs = stage.map(N)(Z, X_next, P[:, :N], REF[:, :N])
    cost_N, g_N = final(ZN, P[:, N], REF[:, N])
    w = ca.vertcat(ca.vec(Z), ZN)
    pvec = ca.vertcat(ca.vec(P), ca.vec(REF))
    J = ca.sum2(costs) + cost_N
    g = ca.vertcat(ca.vec(gs), g_N)
    nlp = {"x": w, "p": pvec, "f": J, "g": g}

    def blockdiag(mapped, width, last):
        return ca.diagcat(*[mapped[:, k * width:(k + 1) * width] for k in range(N)], last)

    grads = stage_grad.map(N)(Z, P[:, :N], REF[:, :N])
    jacs = stage_jac.map(N)(Z, P[:, :N])
    grad_N, jac_N = final_grad(ZN, P[:, N], REF[:, N]), final_jac(ZN, P[:, N])
    # the defect rows' -I on x_{k+1}: a constant sparse block below the stage diagonal
    ng_k = int(g_stage.shape[0])
    c_rows, c_cols = [], []
    for k in range(N):
        c_rows += list(range(k * ng_k, k * ng_k + nx))
        c_cols += list(range((k + 1) * nz, (k + 1) * nz + nx))
    shift = ca.DM(ca.Sparsity.triplet(int(g.shape[0]), int(w.shape[0]), c_rows, c_cols),
                  -1.0)
    jac_g = ca.Function("nlp_jac_g", [w, pvec], [g, blockdiag(jacs, nz, jac_N) + shift])
    grad_f = ca.Function("nlp_grad_f", [w, pvec], [J, ca.vertcat(ca.vec(grads), grad_N)])
    blocks = stage_h.map(N)(Z, P[:, :N], REF[:, :N])
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.shape[0])
    H = lam_f * blockdiag(blocks, nz, final_h(ZN, P[:, N], REF[:, N]))
    hess = ca.Function("nlp_hess_l", [w, pvec, lam_f, lam_g], [ca.triu(H)])
    opts = {"ipopt.print_level": int(config.print_level), "print_time": config.print_level > 0,
            "ipopt.sb": "yes", "ipopt.tol": float(config.tol),
            "ipopt.max_iter": int(config.max_iter), "ipopt.mu_strategy": "adaptive",
            "hess_lag": hess, "jac_g": jac_g, "grad_f": grad_f}
    solver = ca.nlpsol("oracle", "ipopt", nlp, opts)

    # ---- bounds and the initial guess (at rest in the neutral pose)
    x0 = m.state_from_pose(np.zeros(6), np.zeros(6))
    hard = [i for j, i in enumerate(m.idxbx) if j not in set(m.soft_bx.tolist())]
    hard_pos = [j for j in range(m.idxbx.size) if j not in set(m.soft_bx.tolist())]
    lbz = np.full((nz, N), -np.inf)
    ubz = np.full((nz, N), np.inf)
    lbz[hard, :] = m.lbx[hard_pos][:, None]
    ubz[hard, :] = m.ubx[hard_pos][:, None]
    lbz[:nx, 0] = ubz[:nx, 0] = x0
    lbz[nx:nx + nu, :] = m.lbu[:, None]
    ubz[nx:nx + nu, :] = m.ubu[:, None]
    lbz[nx + nu:, :] = 0.0
    lbN = np.concatenate([np.full(nx, -np.inf), np.zeros(2 * nsl)])
    ubN = np.full(nzN, np.inf)
    lbN[hard] = m.lbx[hard_pos]
    ubN[hard] = m.ubx[hard_pos]
    lbw = np.concatenate([lbz.ravel("F"), lbN])
    ubw = np.concatenate([ubz.ravel("F"), ubN])
    inf = np.full(nsl, np.inf)
    lbg_k = np.concatenate([np.zeros(nx), m.lg, soft_lo, -inf, -att_lim])
    ubg_k = np.concatenate([np.zeros(nx), m.ug, inf, soft_up, att_lim])
    lbg = np.concatenate([np.tile(lbg_k, N), soft_lo, -inf, -att_lim])
    ubg = np.concatenate([np.tile(ubg_k, N), inf, soft_up, att_lim])
    w0 = np.concatenate([np.tile(np.concatenate([x0, np.zeros(nu + 2 * nsl)]), N),
                         np.concatenate([x0, np.zeros(2 * nsl)])])
    pv = np.concatenate([node_params.ravel(), ref.ravel()])
    build_time = time.perf_counter() - tic

    tic = time.perf_counter()
    sol = solver(x0=w0, p=pv, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - tic
    stats = solver.stats()
    wsol = np.asarray(sol["x"]).ravel()
    Zs = wsol[:nz * N].reshape(N, nz)
    ZNs = wsol[nz * N:]
    X = np.vstack([Zs[:, :nx], ZNs[:nx]])
    U = Zs[:, nx:nx + nu]
    slacks = np.concatenate([Zs[:, nx + nu:].ravel(), ZNs[nx:]])
    info = {"intervals": N, "grid_step_s": h, "variables": int(w.shape[0]),
            "constraints": int(g.shape[0]), "nx": nx, "nu": nu, "soft_constraints": nsl,
            "stage_scale": scale}
    return OracleSolution(
        t=np.arange(N + 1) * h, X=X, U=U, max_slack=float(slacks.max(initial=0.0)),
        status=str(stats.get("return_status", "unknown")), iterations=int(stats.get("iter_count", 0)),
        cost=float(sol["f"]), solve_time=solve_time, build_time=build_time, info=info)


class OracleMCA:
    """Plays the whole-drive optimum back, one controller sample at a time.

    ``step`` ignores the measured state (the plan was made for the whole drive) and sends the
    planned pose, rate and acceleration at the sample's time; past the end of the plan it
    holds the last pose. Like the NMPC, it never commands a pose whose legs leave the
    platform's range: such a sample is replaced by a stop within the interval (counted in
    :meth:`diagnostics` as ``command_clamped``).

    Parameters
    ----------
    solution : OracleSolution
    model : NMPCModel
        The model the solution was computed with (state layout, platform).
    dt : float
        Controller sample time [s].
    """

    name = "oracle"

    def __init__(self, solution: OracleSolution, model, dt: float):
        self.solution = solution
        self.model = model
        self.dt = float(dt)
        self.horizon = np.zeros(0)
        self.config = {"grid_step": solution.info.get("grid_step_s"),
                       "nmpc": model.config, "status": solution.status,
                       "iterations": solution.iterations, "solve_time_s": solution.solve_time}
        self.platform = model.platform      # protocol.PlatformBound: checked by simulate
        self._leg_min, self._leg_max = model.leg_min, model.leg_max
        pose, rate = model.pose_of(solution.X)
        self._pose, self._rate = pose, rate
        self._accel = model.pose_accel_of(solution.U)
        self.reset(None)

    def reset(self, state: PlatformState | None) -> None:
        self._k = 0
        self._clamped = 0

    def plan_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planned ``(pose, pose_rate, pose_accel)`` at ``t`` seconds from the start."""
        sol = self.solution
        h = sol.t[1] - sol.t[0]
        n = sol.U.shape[0]
        if t >= sol.t[-1] - 1e-12:
            return self._pose[-1], np.zeros(6), np.zeros(6)
        k = min(int(math.floor(t / h + 1e-9)), n - 1)
        tau = t - sol.t[k]
        a = self._accel[k]
        return (self._pose[k] + self._rate[k] * tau + 0.5 * a * tau * tau,
                self._rate[k] + a * tau, a)

    def step(self, inp: CueingInput, state: PlatformState) -> PlatformCommand:
        pose, rate, accel = self.plan_at(self._k * self.dt)
        self._k += 1
        end = pose + rate * self.dt + 0.5 * accel * self.dt ** 2
        if not self._legs_ok(end):
            self._clamped += 1
            accel = -rate / self.dt
            end = pose + 0.5 * rate * self.dt
            if not self._legs_ok(end):
                return PlatformCommand.hold(pose if self._legs_ok(pose) else np.zeros(6))
        return PlatformCommand(pose=pose, pose_rate=rate, pose_accel=accel)

    def _legs_ok(self, pose) -> bool:
        legs = self.platform.leg_lengths(pose)
        return bool(np.all(legs >= self._leg_min) and np.all(legs <= self._leg_max))

    def diagnostics(self) -> dict[str, float]:
        """Solver facts of the plan and the replay's clamp count."""
        s = self.solution
        return {"command_clamped": float(self._clamped), "iterations": float(s.iterations),
                "success": 1.0 if s.success else 0.0, "max_slack": s.max_slack}


def build_oracle(platform, dt: float, model, scenario=None, reference=None, *,
                 grid_step: float | None = None, tol: float = 1e-6, max_iter: int = 3000,
                 print_level: int = 0) -> OracleMCA:
    """The oracle MCA for ``scenario`` (see the module docs) on the NMPC's problem ``model``
    (``make("oracle", ...)`` passes :func:`motioncue.cueing.builders.nmpc_model`)."""
    from ..reference import ReferenceConfig, build_reference

    if scenario is None:
        raise ConfigError("scenario", None, "the drive the oracle is solved for (oracle needs the "
                          "whole drive in advance)")
    reference = reference or ReferenceConfig()
    ref = build_reference(scenario, reference, dt=dt)
    cfg = OracleConfig(grid_step=grid_step, tol=tol, max_iter=max_iter, print_level=print_level)
    solution = solve_oracle(ref.perceived_scaled, dt, model, cfg, omega=ref.omega_scaled,
                            f=ref.f_scaled)
    return OracleMCA(solution, model, dt)

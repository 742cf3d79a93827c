"""The converged reference: the NMPC's OCP solved to convergence with IPOPT (CasADi).

The same :class:`~.model.NMPCModel` as the RTI solver: multiple shooting with the same ERK
tableau and steps per interval, the same least-squares residuals and weights (stage costs
scaled by their interval, as acados does), the same hard bounds, and the same soft leg
constraints (L1 + L2 penalties on non-negative slacks). It offers the interface of
:class:`~.acados_solver.AcadosRTISolver`, with a feedback step that solves the whole NLP
and an empty preparation phase, so :class:`~.controller.NonlinearMPC` runs either backend.

About 0.1-1 s per step: for offline studies and tests, not for real time.
"""

from __future__ import annotations

import numpy as np

from ...errors import SolverUnavailableError
from .model import NMPCModel

__all__ = ["IpoptSolver"]


class IpoptSolver:
    """Multiple-shooting NLP of an :class:`NMPCModel` solved by IPOPT.

    Parameters
    ----------
    model : NMPCModel
    """

    compiled = False
    build_time = 0.0

    def __init__(self, model: NMPCModel):
        import casadi as ca

        self.model = model
        cfg = model.config
        N, nx, nu, ny, ny_e = cfg.N, model.nx, model.nu, model.ny, model.ny_e
        self.N, self.nx, self.nu, self.ny, self.ny_e, self.np_ = N, nx, nu, ny, ny_e, model.np_
        self.n_ref = model.n_ref
        nh, npar = model.nh, model.np_
        nsb = model.soft_bx.size

        X = ca.SX.sym("X", nx, N + 1)
        U = ca.SX.sym("U", nu, N)
        nsl = nh + nsb
        SL = ca.SX.sym("SL", nsl, N + 1)   # slacks of lower bounds
        SU = ca.SX.sym("SU", nsl, N + 1)   # slacks of upper bounds
        X0 = ca.SX.sym("X0", nx)
        REF = ca.SX.sym("REF", model.n_ref, N + 1)
        PAR = ca.SX.sym("PAR", npar, N + 1)

        y_fun = ca.Function("y", [model.x, model.u, model.p], [model.y])
        ye_fun = ca.Function("ye", [model.x, model.p], [model.y_e])
        h_fun = model.f_h
        W, W_e = ca.DM(model.W), ca.DM(model.W_e)
        c = cfg.constraints
        zl, Zl = c.slack_l1, c.slack_l2
        steps = cfg.time_steps
        stage_scale = model.stage_scale

        J = 0
        R = []   # weighted residuals: the quadratic part of J is 0.5 * ||R||^2
        g, lbg, ubg = [X[:, 0] - X0], [np.zeros(nx)], [np.zeros(nx)]
        integrators = {}
        for k in range(N + 1):
            xk = X[:, k]
            if k < N:
                h = steps[k]
                if h not in integrators:
                    integrators[h] = model.integrator(h)
                F = integrators[h]
                uk = U[:, k]
                g.append(F(xk, uk, PAR[:, k]) - X[:, k + 1])
                lbg.append(np.zeros(nx))
                ubg.append(np.zeros(nx))
                r = y_fun(xk, uk, PAR[:, k]) - ca.vertcat(REF[:, k], ca.DM.zeros(ny - model.n_ref))
                J += stage_scale[k] * 0.5 * ca.sum1(W * r**2)
                R.append(ca.sqrt(stage_scale[k] * W) * r)
                slack_scale = stage_scale[k]
                g.append(model.D_g @ uk)
                lbg.append(model.lg)
                ubg.append(model.ug)
            else:
                r = ye_fun(xk, PAR[:, k]) - ca.vertcat(REF[:, k], ca.DM.zeros(ny_e - model.n_ref))
                J += 0.5 * ca.sum1(W_e * r**2)
                R.append(ca.sqrt(W_e) * r)
                slack_scale = 1.0
            # Soft constraints: lower - sl <= expr <= upper + su, sl, su >= 0.
            soft, lo, up = [], [], []
            if nsb:
                sel = model.idxbx[model.soft_bx]
                soft.append(xk[sel])
                lo.append(model.lbx[model.soft_bx])
                up.append(model.ubx[model.soft_bx])
            if nh:
                soft.append(h_fun(xk, PAR[:, k]))
                lo.append(model.lh)
                up.append(model.uh)
            if nsl:
                e = ca.vertcat(*soft)
                lo, up = np.concatenate(lo), np.concatenate(up)
                g.append(e + SL[:, k])
                lbg.append(lo)
                ubg.append(np.full(nsl, np.inf))
                g.append(e - SU[:, k])
                lbg.append(np.full(nsl, -np.inf))
                ubg.append(up)
                J += slack_scale * (zl * ca.sum1(SL[:, k] + SU[:, k])
                                    + 0.5 * Zl * ca.sum1(SL[:, k]**2 + SU[:, k]**2))
                R.append(np.sqrt(slack_scale * Zl) * ca.vertcat(SL[:, k], SU[:, k]))

        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(SL), ca.vec(SU))
        p = ca.vertcat(X0, ca.vec(REF), ca.vec(PAR))
        nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g)}
        # Gauss-Newton Hessian of the Lagrangian (the same approximation as the RTI): the
        # exact one of the integrators is ~10x more expensive and changes only the path to
        # the optimum, not the optimum (the KKT conditions use exact first derivatives).
        JR = ca.jacobian(ca.vertcat(*R), w)
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", sum(np.size(b) for b in lbg))
        hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g],
                           [ca.triu(lam_f * ca.mtimes(JR.T, JR))])
        s = cfg.solver
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": s.ipopt_tol,
                "ipopt.max_iter": s.ipopt_max_iter, "ipopt.sb": "yes",
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-8, "ipopt.warm_start_mult_bound_push": 1e-8,
                "hess_lag": hess}
        if not ca.has_nlpsol("ipopt"):
            raise SolverUnavailableError("casadi's IPOPT plugin is not available: the NMPC's "
                                         "backend='ipopt' needs the PyPI casadi wheel")
        self._solver = ca.nlpsol("nmpc_ipopt", "ipopt", nlp, opts)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)

        # Bounds on the decision variables: tilt rates hard at nodes 1..N, inputs, slacks >= 0.
        lbx = np.full((nx, N + 1), -np.inf)
        ubx = np.full((nx, N + 1), np.inf)
        hard = [i for j, i in enumerate(model.idxbx) if j not in set(model.soft_bx.tolist())]
        hard_pos = [j for j in range(model.idxbx.size) if j not in set(model.soft_bx.tolist())]
        lbx[hard, 1:] = model.lbx[hard_pos][:, None]
        ubx[hard, 1:] = model.ubx[hard_pos][:, None]
        lbu = np.repeat(model.lbu[:, None], N, axis=1)
        ubu = np.repeat(model.ubu[:, None], N, axis=1)
        zeros = np.zeros((nsl, N + 1))
        self._lbw = np.concatenate([lbx.ravel("F"), lbu.ravel("F"), zeros.ravel("F"),
                                    zeros.ravel("F")])
        self._ubw = np.concatenate([ubx.ravel("F"), ubu.ravel("F"),
                                    np.full(2 * nsl * (N + 1), np.inf)])
        self._nsl = nsl
        self.X = np.zeros((N + 1, nx))
        self.U = np.zeros((N, nu))
        self.yref = np.zeros((N + 1, model.n_ref))
        self.params = np.tile(model.stage_weights(), (N + 1, 1))
        self._lam_g = None
        self._lam_x = None
        self.u0 = np.zeros(nu)
        self._iters = 0
        self._status = "none"
        self._cost = float("nan")

    # ------------------------------------------------------------------ data
    def set_reference(self, perceived, params=None) -> None:
        self.yref[:] = perceived[:self.N + 1]
        if params is not None:
            self.params[:] = params

    def correct_reference(self, perceived) -> None:
        self.set_reference(perceived)

    def set_iterate(self, X, U) -> None:
        self.X[:] = X
        self.U[:] = U

    def get_iterate(self):
        return self.X, self.U

    def reset(self) -> None:
        self._lam_g = None
        self._lam_x = None

    # ------------------------------------------------------------------ phases
    def prepare(self) -> int:
        return 0

    def feedback(self, x0):
        N, nsl = self.N, self._nsl
        w0 = np.concatenate([self.X.ravel(), self.U.ravel(),
                             np.zeros(2 * nsl * (N + 1))])
        p = np.concatenate([np.asarray(x0, dtype=float), self.yref.ravel(), self.params.ravel()])
        args = {"x0": w0, "p": p, "lbx": self._lbw, "ubx": self._ubw, "lbg": self._lbg,
                "ubg": self._ubg}
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
            args["lam_x0"] = self._lam_x
        sol = self._solver(**args)
        stats = self._solver.stats()
        self._iters = int(stats.get("iter_count", 0))
        self._status = stats.get("return_status", "unknown")
        ok = bool(stats.get("success", False))
        w = np.asarray(sol["x"]).ravel()
        nX = (N + 1) * self.nx
        self.X[:] = w[:nX].reshape(N + 1, self.nx)
        self.U[:] = w[nX:nX + N * self.nu].reshape(N, self.nu)
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        self._lam_x = np.asarray(sol["lam_x"]).ravel()
        self._cost = float(sol["f"])
        self.u0[:] = self.U[0]
        return (0 if ok else 4), self.u0

    def solve_full(self, x0):
        return self.feedback(x0)

    def qp_stats(self):
        return (0 if self._status == "Solve_Succeeded" else 1), self._iters

    def cost(self) -> float:
        return self._cost

"""QP back ends of :class:`motioncue.cueing.lmpc.LinearMPC`.

* :class:`_AcadosQP` - acados with HPIPM on the lifted (input-blocked) stages, with a small
  generated C hook that sets ``x0`` and every stage's reference, solves and reads ``u`` in one
  call (per-stage Python ``set()`` calls would cost more than the QP);
* :class:`_CondensedQP` - the condensed QP solved by a CasADi ``conic`` plugin (DAQP, qpOASES);
* :class:`_SplitQP` - one back end per decoupled sub-problem (pitch-surge, roll-sway, heave+yaw).
"""

from __future__ import annotations

import contextlib
import io
import time
from importlib import resources
from string import Template
from typing import TYPE_CHECKING

import numpy as np

from ..._acados import QPWarmStart, SolverStatus
from .qp import QPStructure, condensed_qp, split_qp

if TYPE_CHECKING:  # annotations only: lmpc imports this module
    from .config import LinearMPCConfig


def _lifted(qp: QPStructure):
    """Per-block data of the lifted stages (acados): dynamics, stacked cost and constraints."""
    nx, nu = qp.Bd.shape
    mmax = max(qp.lengths)
    nz, nc = qp.Cz.shape[0], qp.Cc.shape[0]
    P = [np.eye(nx)]
    S = [np.zeros((nx, nu))]                   # S_i = sum_{l<i} A^l B: input effect after i
    for _ in range(mmax):
        S.append(S[-1] + P[-1] @ qp.Bd)
        P.append(qp.Ad @ P[-1])
    blocks = []
    for mj in qp.lengths:
        b = dict(A=P[mj], B=S[mj], Vx=np.zeros((mmax * nz, nx)), Vu=np.zeros((mmax * nz, nu)),
                 W=np.zeros((mmax * nz, mmax * nz)), C=np.zeros((mmax * nc, nx)),
                 D=np.zeros((mmax * nc, nu)),
                 lg=-np.ones(mmax * nc), ug=np.ones(mmax * nc))  # padding: 0 in [-1, 1]
        for i in range(mj):
            z, c = slice(i * nz, (i + 1) * nz), slice(i * nc, (i + 1) * nc)
            b["Vx"][z], b["Vu"][z] = qp.Cz @ P[i], qp.Cz @ S[i] + qp.Dz
            b["W"][z, z] = 2.0 * qp.Q              # acados minimises 1/2 |.|^2_W
            b["C"][c], b["D"][c] = qp.Cc @ P[i], qp.Cc @ S[i] + qp.Dc
            b["lg"][c], b["ug"][c] = qp.c_lo, qp.c_hi
        blocks.append(b)
    return blocks


# --------------------------------------------------------------------------- QP solvers


#: The C hook's sources: package data in ``csrc/``, ``string.Template``s with ``${name}`` and
#: ``${NAME}`` (the solver's name), read with :mod:`importlib.resources`.
IO_FILES = ("lmpc_io.c", "lmpc_io.h")


def io_source(name: str) -> str:
    """The text of the C hook file ``name`` (one of :data:`IO_FILES`)."""
    return resources.files(__package__).joinpath("csrc", name).read_text(encoding="utf-8")


class _AcadosQP:
    """acados SQP_RTI + HPIPM on the lifted-stage QP; structure compiled once, data set here.

    The per-step data go through acados' ``custom_update`` hook: a small C function
    (``csrc/lmpc_io.c``) compiled into the solver sets x0 and all yref, solves and copies the
    plan out in one call;
    ``AcadosOcpSolver.set/get`` would cost about 10 us per call, 100+ calls per step.
    """

    def __init__(self, qp: QPStructure, config: LinearMPCConfig):
        from ctypes import c_int, c_void_p

        from ... import _acados

        at = _acados.load()
        blocks = _lifted(qp)
        nx, nu = qp.Bd.shape
        self.n, nz = len(qp.lengths), qp.Cz.shape[0]
        mmax = max(qp.lengths)
        ny, ng, nc = blocks[0]["Vx"].shape[0], blocks[0]["C"].shape[0], qp.Cc.shape[0]
        opts = dict(hpipm_mode=config.hpipm_mode, qp_tol=config.qp_tol,
                    qp_max_iter=config.qp_max_iter, cond_N=config.qp_cond_N,
                    qp_solver=config.acados_qp_solver)
        # bump the tag when _describe changes; the C hook's text is hashed as it is
        sources = {fname: io_source(fname) for fname in IO_FILES}
        key = _acados.cache_key("lmpc-acados-3", nx, nu, ny, ng, nz, nc, self.n, opts,
                                *sources.values())
        name = f"lmpc_{key}"
        export = _acados.cache_dir() / name
        ocp = self._describe(at, name, nx, nu, ny, ng, nz, nc, self.n, config)
        ocp.code_export_directory = str(export)
        built = (export / ".built").is_file()
        if not built:
            export.mkdir(parents=True, exist_ok=True)
            for fname, text in sources.items():
                (export / fname).write_text(Template(text).substitute(name=name, NAME=name.upper()))
        # acados prints build logs and an OpenMP note on stdout; keep the caller's output clean.
        with contextlib.redirect_stdout(io.StringIO()):
            self.solver = s = at.AcadosOcpSolver(ocp, json_file=str(export / "acados_ocp.json"),
                                                 build=not built, generate=not built,
                                                 verbose=False)
        (export / ".built").touch()
        for j, b in enumerate(blocks):
            s.set(j, "p", np.concatenate([b["A"].ravel(order="F"), b["B"].ravel(order="F")]))
            for fld in ("Vx", "Vu", "W"):
                s.cost_set(j, fld, b[fld], api="new")
            for fld in ("C", "D"):
                s.constraints_set(j, fld, b[fld], api="new")
            for fld, val in (("lg", b["lg"]), ("ug", b["ug"]), ("lbu", qp.u_lo), ("ubu", qp.u_hi)):
                s.constraints_set(j, fld, val)
        s.cost_set(self.n, "Vx", qp.Cz, api="new")
        s.cost_set(self.n, "W", 2.0 * qp.Q_terminal, api="new")
        s.constraints_set(self.n, "C", qp.Cc, api="new")
        s.constraints_set(self.n, "lg", qp.c_lo)
        s.constraints_set(self.n, "ug", qp.c_hi)
        # Reference sample feeding each row of each stage's stacked yref (-1: zero padding).
        starts = np.concatenate([[0], np.cumsum(qp.lengths)[:-1]]).astype(int)
        self._idx = np.array([[st + i if i < mj else -1 for i in range(mmax)]
                              for st, mj in zip(starts, qp.lengths)])
        self._data = np.zeros(nx + (self.n + 1) * ny + self.n * nu + 2)
        d = self._data
        self._x0 = d[:nx]
        self._yref = d[nx:nx + (self.n + 1) * ny].reshape(self.n + 1, ny)
        self._u = d[nx + (self.n + 1) * ny:-2].reshape(self.n, nu)
        self._update = getattr(s.shared_lib, f"{name}_acados_custom_update")
        self._update.argtypes, self._update.restype = [c_void_p, c_void_p, c_int], c_int
        self._args = (s.capsule, int(d.ctypes.data), int(d.size))

    @staticmethod
    def _describe(at, name, nx, nu, ny, ng, nz, nc, n_stages, config):
        import casadi as ca

        ocp = at.AcadosOcp()
        model = at.AcadosModel()
        model.name = name
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        p = ca.SX.sym("p", nx * nx + nx * nu)
        # Stage matrices are parameters, so one compiled solver serves every tuning and blocking.
        model.disc_dyn_expr = (ca.mtimes(ca.reshape(p[:nx * nx], nx, nx), x)
                               + ca.mtimes(ca.reshape(p[nx * nx:], nx, nu), u))
        model.x, model.u, model.p = x, u, p
        ocp.model = model
        ocp.parameter_values = np.zeros(nx * nx + nx * nu)
        ocp.dims.N = n_stages
        c = ocp.cost
        c.cost_type = c.cost_type_e = "LINEAR_LS"
        c.Vx, c.Vu, c.W, c.yref = np.zeros((ny, nx)), np.zeros((ny, nu)), np.eye(ny), np.zeros(ny)
        c.Vx_e, c.W_e, c.yref_e = np.zeros((nz, nx)), np.eye(nz), np.zeros(nz)
        k = ocp.constraints
        k.C, k.D, k.lg, k.ug = np.zeros((ng, nx)), np.zeros((ng, nu)), -np.ones(ng), np.ones(ng)
        k.C_e, k.lg_e, k.ug_e = np.zeros((nc, nx)), -np.ones(nc), np.ones(nc)
        k.idxbu, k.lbu, k.ubu = np.arange(nu), -np.ones(nu), np.ones(nu)
        k.x0 = np.zeros(nx)
        o = ocp.solver_options
        o.integrator_type = "DISCRETE"
        o.nlp_solver_type = "SQP_RTI"       # one Newton step solves a QP exactly
        o.qp_solver = config.acados_qp_solver
        o.hessian_approx = "GAUSS_NEWTON"
        o.hpipm_mode = config.hpipm_mode
        o.qp_solver_iter_max = config.qp_max_iter
        o.qp_solver_warm_start = QPWarmStart.PRIMAL
        if config.qp_cond_N is not None:
            o.qp_solver_cond_N = min(config.qp_cond_N, n_stages)
        for tol in ("stat", "eq", "ineq", "comp"):
            setattr(o, f"qp_solver_tol_{tol}", config.qp_tol)
        o.tf = float(n_stages)              # unit stage "time": acados scales stage costs by it
        o.print_level = 0
        o.custom_update_filename, o.custom_update_header_filename = "lmpc_io.c", "lmpc_io.h"
        o.custom_update_copy = False         # written into the export folder above
        return ocp

    def solve(self, x0: np.ndarray, zref: np.ndarray):
        nz = zref.shape[1]
        if self._idx.shape[1] == 1:           # no blocking: one sample per stage
            self._yref[:, :nz] = zref
        else:
            self._yref[:-1] = np.where(self._idx[..., None] >= 0, zref[np.maximum(self._idx, 0)],
                                       0.0).reshape(self.n, -1)
            self._yref[-1, :nz] = zref[-1]
        self._x0[:] = x0
        tic = time.perf_counter()
        self._update(*self._args)
        self.solve_time = time.perf_counter() - tic
        return self._u.copy(), int(self._data[-2]), float(self._data[-1])

    def reset(self) -> None:
        self.solver.reset()


class _CondensedQP:
    """The dense condensed QP through a CasADi ``conic`` plugin, warm-started."""

    _OPTIONS = {
        "qpoases": lambda tol, it: {"printLevel": "none", "error_on_fail": False,
                                    "nWSR": 10 * it, "terminationTolerance": tol},
        "daqp": lambda tol, it: {"error_on_fail": False,
                                 "daqp": {"primal_tol": tol, "dual_tol": tol, "iter_limit": 10 * it}},
    }

    def __init__(self, qp: QPStructure, config: LinearMPCConfig):
        import casadi as ca

        Phi, Gam, _, Pc, Gc = condensed_qp(qp)
        N, self._nu, self._nc1 = qp.N, qp.Bd.shape[1], qp.Cc.shape[0]
        W = np.kron(np.diag(np.r_[np.ones(N), 0.0]), qp.Q) + \
            np.kron(np.diag(np.r_[np.zeros(N), 1.0]), qp.Q_terminal)
        H = 2.0 * Gam.T @ W @ Gam
        self._Hg, self._Phi, self._Pc = 2.0 * Gam.T @ W, Phi, Pc
        self._clo, self._chi = np.tile(qp.c_lo, N + 1), np.tile(qp.c_hi, N + 1)
        nb = len(qp.lengths)
        self._lbx, self._ubx = np.tile(qp.u_lo, nb), np.tile(qp.u_hi, nb)
        self._h, self._a = ca.DM(0.5 * (H + H.T)), ca.DM(Gc)
        opts = self._OPTIONS[config.solver](config.qp_tol, config.qp_max_iter)
        self._conic = ca.conic("lmpc_qp", config.solver, {"h": self._h.sparsity(),
                                                          "a": self._a.sparsity()}, opts)
        self._x, self._lam_x, self._lam_a = np.zeros(H.shape[0]), np.zeros(H.shape[0]), \
            np.zeros(Gc.shape[0])

    @staticmethod
    def _shift(v: np.ndarray, width: int) -> np.ndarray:
        return np.concatenate([v[width:], v[-width:]])

    def solve(self, x0: np.ndarray, zref: np.ndarray):
        g = self._Hg @ (self._Phi @ x0 - zref.ravel())
        pc = self._Pc @ x0
        sol = self._conic(h=self._h, g=g, a=self._a, lba=self._clo - pc, uba=self._chi - pc,
                          lbx=self._lbx, ubx=self._ubx, x0=self._x, lam_x0=self._lam_x,
                          lam_a0=self._lam_a)
        stats = self._conic.stats()
        x = np.asarray(sol["x"]).ravel()
        # Warm start for the next sample: the plan shifted by one block.
        self._x = self._shift(x, self._nu)
        self._lam_x = self._shift(np.asarray(sol["lam_x"]).ravel(), self._nu)
        self._lam_a = self._shift(np.asarray(sol["lam_a"]).ravel(), self._nc1)
        iters = float(stats.get("iter_count", -1))      # DAQP reports -1: not counted
        ok = stats.get("success", False)
        return (x.reshape(-1, self._nu), SolverStatus.SUCCESS if ok else SolverStatus.QP_FAILURE,
                iters if iters >= 0 else float("nan"))

    def reset(self) -> None:
        self._x[:], self._lam_x[:], self._lam_a[:] = 0.0, 0.0, 0.0


class _SplitQP:
    """Independent sub-QPs (:func:`split_qp`) solved one after the other, results merged."""

    def __init__(self, qp: QPStructure, config: LinearMPCConfig, decouple: bool):
        kind = _AcadosQP if config.solver == "acados" else _CondensedQP
        idx = [np.arange(n) for n in (qp.Ad.shape[0], qp.Bd.shape[1], qp.Cz.shape[0],
                                        qp.Cc.shape[0])]
        groups = [g[1:] for g in split_qp(qp)] if decouple else [tuple(idx)]
        # Small independent groups share one solver (block-diagonal) while no bigger than the
        # largest group: each solver call has a fixed cost (heave + yaw: 7 states, 2 inputs).
        size = lambda g: len(g[0]) + len(g[1])  # noqa: E731
        groups.sort(key=size)
        while len(groups) > 1 and size(groups[0]) + size(groups[1]) <= size(groups[-1]):
            a, b = groups.pop(0), groups.pop(0)
            groups.append(tuple(np.sort(np.concatenate([u, v])) for u, v in zip(a, b)))
            groups.sort(key=size)
        self.parts = [(kind(qp.subproblem(*g), config), *g[:3]) for g in groups]
        self._shape = (len(qp.lengths), qp.Bd.shape[1])

    def solve(self, x0: np.ndarray, zref: np.ndarray):
        U = np.zeros(self._shape)
        status, iters = SolverStatus.SUCCESS, 0.0
        for part, xs, us, zs in self.parts:
            Ug, st, it = part.solve(x0[xs], zref[:, zs])
            U[:, us] = Ug
            status, iters = max(status, st), max(iters, it)
        return U, status, iters

    def reset(self) -> None:
        for part, *_ in self.parts:
            part.reset()

"""The linear MPC (thesis appendix C): its cueing model, its QP and the MCA :class:`LinearMPC`.

Model (C.2.1). Input ``u = [a (3), omega (3)]``: the eye point's non-gravitational acceleration
[m/s^2] and the platform's angular rate [rad/s] (DF = IF axes to first order).

* Rotation vs tilt: as in C.25/C.30, **one** rate drives canals and angle integrators,
  ``u9 = [a, omega, omega]`` into :class:`~motioncue.vestibular.VestibularModel`
  ``(tilt_coordination=True)``, whose matrices are reused unchanged (eq. 13-18). Its "tilt"
  states are thus the total attitude ``alpha``; only roll and pitch tilt gravity (eq. 14). A
  split into tilt and rotation rates (eq. 19) would let a linear model tilt unseen by the canals
  or rotate unfelt by the otoliths.
* Eye-point integrators (C.27-C.29) ``v' = a``, ``p' = v``, states ``(v_x, p_x, ..., p_z)``;
  ``p`` is the eye's displacement from neutral, commanded in IF.
* 21 states, 6 inputs, 18 outputs in C.34 order ``f_hat, omega_hat, alpha, v, p, alpha_dot``,
  discretised in one block with Tustin (C.35, :func:`motioncue.lti.discretize`). Tustin's state
  is not the physical one and every output feeds through the current input, so all bounds are
  on outputs ``y_k = C_d x_k + D_d u_k``.

Constraints (C.2.2, C.37). Roll and pitch rates within Table 1 (3.0, 3.6 deg/s): every roll or
pitch angle is a tilt here. The yaw rate is not a tilt rate (yaw does not tilt gravity): it is
bounded by ``yaw_rate_limit``, a platform choice, not by the 2.6 deg/s threshold. Attitude in
the angle bounds; eye displacement and velocity in the constant box of
:func:`~motioncue.cueing.lmpc.eyebox.compute_eye_box` (valid for every attitude of those bounds);
eye acceleration within the platform's datasheet figures (davsi: Table 3).

Cost and reference (C.2.3). ``sum_k |z_k - r_k|^2_Q``, ``k = 0..N``, ``z = [y (18), a (3)]``,
``r = [f_hat, omega_hat`` of the harness' Preview on :attr:`LinearMPC.horizon` (``"constant"``
or ``"known"`` prediction)``, 0 ...]``: platform outputs are regulated to zero (washout). At
``k = N`` the input is taken as zero, weights times ``weights.terminal``.

Input blocking (C.1.7). ``blocking`` is T (N x N', contiguous blocks), ``u = (T kron I) u'``
(C.11 has the factors swapped). acados realises it exactly with *lifted stages*: stage j spans
block j's ``m_j`` samples with dynamics ``A^m_j, sum_i A^i B`` and stacks those samples' cost
rows and bounds (zero-padded to the longest block), so everything still holds at every sample.

QP. The problem splits exactly into pitch-surge, roll-sway, heave and yaw (:func:`split_qp`;
thesis C.3, Bruschetta et al.), solved one after the other (heave and yaw share a solver). ``solver="acados"``: SQP_RTI (one
iteration solves a QP) with a discrete linear model, LINEAR_LS cost and HPIPM with partial
condensing, warm-started; compiled once per problem *structure* and cached by hash under
``motioncue._acados.cache_dir()``: matrices, weights and bounds are set at run time. ``"daqp"``,
``"qpoases"``: the condensed dense QP (:func:`condensed_qp`) through CasADi's conic plugins,
warm-started with the shifted solution. benchmarks/lmpc.py compares them.

Command. The planned eye displacement and attitude now and one sample later become platform
poses (``P0 = eye - R(alpha) r_d``); rate and constant acceleration make the emulator's
quadratic end at the next planned pose (:func:`~motioncue.cueing.lmpc.eyebox.pose_motion`). The pose
at the start, middle and end of the interval is checked with the platform's IK; an unreachable
one is never sent (the last safe pose is held, counted in ``diagnostics()["ik_holds"]``). A
failed QP falls back to the previous plan shifted by one sample (``"fallbacks"``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ... import lti
from ..._acados import SolverStatus
from ..._validate import choice
from ...errors import ConfigError
from ...frames import GRAVITY, angular_velocity, rotation_matrix
from ...protocol import CueingInput, PlatformCommand, PlatformState
from ...vestibular import VestibularModel
from .config import _CONSTRAINED, OUTPUTS, SOLVERS, LinearMPCConfig, LinearMPCWeights
from .eyebox import EyeBox, compute_eye_box, eye_from_pose, pose_motion
# the QP's structure and transforms live one layer down, shared with the QP back ends
from .qp import QPStructure, block_lengths, blocking_matrix, condensed_qp, split_qp

__all__ = [
    "LinearMPCWeights",
    "LinearMPCConfig",
    "CueingModel",
    "cueing_model",
    "blocking_matrix",
    "QPStructure",
    "qp_structure",
    "condensed_qp",
    "LinearMPC",
    "SOLVERS",
]

# --------------------------------------------------------------------------- model (C.2.1)


@dataclass(frozen=True)
class CueingModel:
    """The linear cueing model: continuous ``(A, B, C, D)`` and its Tustin ``(Ad, Bd, Cd, Dd)``.

    21 states (vestibular 15: canals, otoliths, angles; integrators 6), 6 inputs
    ``[a, omega]``, 18 outputs (C.34 order, :data:`OUTPUTS`, three each).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    dt: float
    """Sample time [s]."""

    @staticmethod
    def rows(name: str) -> slice:
        """Output rows of ``name`` (one of :data:`OUTPUTS`)."""
        k = OUTPUTS.index(choice("output", name, OUTPUTS))
        return slice(3 * k, 3 * k + 3)

    def discrete_state(self, xc, u) -> np.ndarray:
        """Tustin state whose physical state is ``xc`` under the current input ``u``.

        scipy's bilinear form gives ``y = C (I - A dt/2)^-1 (x_d + B u dt/2) + D u``, so the
        physical state is ``(I - A dt/2)^-1 (x_d + B u dt/2)``; this inverts that.
        """
        ima = np.eye(self.A.shape[0]) - 0.5 * self.dt * self.A
        return ima @ xc - 0.5 * self.dt * self.B @ u


def cueing_model(dt: float, vestibular: str = "telban", method: lti.Method = "tustin",
                 g: float = GRAVITY) -> CueingModel:
    """Build the model of C.2.1 (see the module docstring) and discretise it."""
    vm = VestibularModel(vestibular, dt=dt, method=method, tilt_coordination=True, g=g)
    nv = vm.n_states
    share = np.zeros((9, 6))                    # u9 = [a, omega (tilt), omega (rotation)]
    share[0:3, 0:3] = share[3:6, 3:6] = share[6:9, 3:6] = np.eye(3)
    n = nv + 6
    A = np.zeros((n, n))
    B = np.zeros((n, 6))
    A[:nv, :nv] = vm.A
    B[:nv] = vm.B @ share
    C = np.zeros((18, n))
    D = np.zeros((18, 6))
    C[0:6, :nv] = vm.C
    D[0:6] = vm.D @ share
    C[6:9, vm.state_slice("tilt")] = np.eye(3)
    for k in range(3):
        iv, ip = nv + 2 * k, nv + 2 * k + 1     # C.29: (v_x, p_x, v_y, p_y, v_z, p_z)
        B[iv, k] = 1.0
        A[ip, iv] = 1.0
        C[9 + k, iv] = 1.0
        C[12 + k, ip] = 1.0
    D[15:18, 3:6] = np.eye(3)
    Ad, Bd, Cd, Dd = lti.discretize(A, B, C, D, dt, method)
    return CueingModel(A, B, C, D, Ad, Bd, Cd, Dd, float(dt))


# --------------------------------------------------------------------------- the QP


def qp_structure(model: CueingModel, config: LinearMPCConfig, box: EyeBox,
                 acceleration_limit) -> QPStructure:
    """The QP of C.37 for ``config`` with the eye box ``box``."""
    N = config.horizon_steps
    lengths = block_lengths(config.blocking, N) if config.blocking is not None else (1,) * N
    nx = model.Ad.shape[0]
    Cz = np.vstack([model.Cd, np.zeros((3, nx))])
    Dz = np.vstack([model.Dd, np.hstack([np.eye(3), np.zeros((3, 3))])])
    q = config.weights.diagonal()
    rows = np.concatenate([np.arange(18)[model.rows(n)] for n in _CONSTRAINED])
    att = config.attitude
    u_hi = np.concatenate([np.asarray(acceleration_limit, dtype=float), config.rate_limits])
    return QPStructure(model.Ad, model.Bd, lengths, Cz, Dz, np.diag(q),
                       np.diag(q * config.weights.terminal), model.Cd[rows], model.Dd[rows],
                       np.concatenate([att.lower, -box.velocity, box.lower]),
                       np.concatenate([att.upper, box.velocity, box.upper]), -u_hi, u_hi)


# --------------------------------------------------------------------------- the MCA


class LinearMPC:
    """Linear MPC motion cueing algorithm (thesis C.2) with a constant eye-point box.

    Parameters
    ----------
    config : LinearMPCConfig, optional
    platform : StewartPlatform, optional
        Default: the "davsi" preset. Gives the eye point, the eye box and the IK checks.

    Attributes
    ----------
    model : CueingModel
    box : EyeBox
    qp : QPStructure
    """

    name = "lmpc"

    def __init__(self, config: LinearMPCConfig | None = None, platform=None):
        self.config = config or LinearMPCConfig()
        if not isinstance(self.config, LinearMPCConfig):
            raise ConfigError("config", self.config, "a LinearMPCConfig")
        if platform is None:
            from ...platform import StewartPlatform

            platform = StewartPlatform.preset("davsi")
        cfg = self.config
        self.platform = platform
        self.dt = float(cfg.dt)
        self.horizon = np.arange(cfg.horizon_steps + 1) * self.dt
        self.model = cueing_model(self.dt, cfg.vestibular)
        self.box = cfg.eye_box or compute_eye_box(
            platform, cfg.attitude, cfg.box_margin, rate_limits=cfg.rate_limits,
            max_extent=cfg.box_max_extent)
        self.qp = qp_structure(self.model, cfg, self.box, self._acceleration_limit())
        from .solvers import _SplitQP  # the QP back ends import this module's QP types

        self._solver = _SplitQP(self.qp, cfg, cfg.decouple)
        self._T = None if cfg.blocking is None else self.qp.T   # None: one input per sample
        self._eye = np.asarray(platform.geometry.eye_point, dtype=float)
        self._fallbacks = 0
        self._holds = 0
        self.reset(None)

    def _acceleration_limit(self) -> np.ndarray:
        if self.config.acceleration_limit is not None:
            return np.asarray(self.config.acceleration_limit, dtype=float)
        ref = getattr(self.platform.limits, "reference", None)
        if ref is not None:
            return np.asarray(ref.acceleration_max[:3], dtype=float)
        return np.full(3, float(self.platform.limits.leg_acceleration_max))

    # ---- protocol

    def reset(self, state: PlatformState | None) -> None:
        """Start from ``state`` (its pose and rate set the platform part of the model)."""
        m = self.model
        xc = np.zeros(m.A.shape[0])
        if state is not None and np.any(np.asarray(state.pose) != 0):
            pose, rate = np.asarray(state.pose, float), np.asarray(state.pose_rate, float)
            ang = pose[3:6]
            omega = angular_velocity(ang, rate[3:6])
            idx = {n: np.nonzero(m.C[m.rows(n)])[1] for n in ("angle", "velocity", "position")}
            xc[idx["angle"]] = ang
            xc[idx["velocity"]] = rate[:3] + np.cross(omega, rotation_matrix(ang) @ self._eye)
            xc[idx["position"]] = eye_from_pose(pose, self._eye)
            # vestibular states at rest under the held tilt: A_vv x_v + A_va alpha = 0
            dyn = np.setdiff1d(np.arange(xc.size), np.concatenate(list(idx.values())))
            xc[dyn] = -np.linalg.solve(m.A[np.ix_(dyn, dyn)], m.A[np.ix_(dyn, idx["angle"])] @ ang)
        self._x = m.discrete_state(xc, np.zeros(6))
        self._plan = np.zeros((self.config.horizon_steps, 6))
        self._solver.reset()
        self._last_pose = None if state is None else np.asarray(state.pose, float).copy()
        self._diag = {"status": 0.0, "qp_iterations": 0.0, "solve_time": 0.0, "fallback": 0.0,
                      "fallbacks": float(self._fallbacks), "ik_holds": float(self._holds)}

    def _zref(self, inp: CueingInput) -> np.ndarray:
        n = self.horizon.size
        z = np.zeros((n, self.qp.Cz.shape[0]))
        pv = inp.preview
        if pv is not None and np.asarray(pv.perceived).shape[0] >= 1:
            per = np.asarray(pv.perceived, dtype=float)
            take = min(n, per.shape[0])
            z[:take, :6] = per[:take]
            z[take:, :6] = per[take - 1]
        else:
            z[:, :6] = np.asarray(inp.perceived, dtype=float)
        return z

    def plan(self, inp: CueingInput):
        """Solve the QP for the current state; returns ``(U per sample (N, 6), status, iters)``."""
        U, status, iters = self._solver.solve(self._x, self._zref(inp))
        if status != SolverStatus.SUCCESS or not np.all(np.isfinite(U)):
            return None, status, iters
        return (U if self._T is None else self._T @ U), status, iters

    def predict(self, U: np.ndarray) -> np.ndarray:
        """Model outputs (N + 1, 18) of the plan ``U`` (N, 6) from the current state.

        Row ``k < N`` is ``C_d x_k + D_d u_k``; row ``N`` is ``C_d x_N`` (the QP's terminal
        sample, input taken as zero).
        """
        m = self.model
        x = self._x.copy()
        Y = np.empty((U.shape[0] + 1, 18))
        for k, u in enumerate(U):
            Y[k] = m.Cd @ x + m.Dd @ u
            x = m.Ad @ x + m.Bd @ u
        Y[-1] = m.Cd @ x
        return Y

    def step(self, inp: CueingInput, state: PlatformState) -> PlatformCommand:
        """Solve, apply the first input to the model, return the platform command.

        ``state`` is not fed back: as in published linear MPC cueing, the prediction runs on
        the model's own state (the vestibular states cannot be measured, and Tustin's platform
        states depend on the input being chosen); :meth:`reset` takes the measured pose.
        """
        tic = time.perf_counter()
        U, status, iters = self.plan(inp)
        fallback = U is None
        if fallback:
            # Robust fallback: the previous plan shifted by one sample (last input held).
            self._fallbacks += 1
            U = np.vstack([self._plan[1:], self._plan[-1:]])
            self._solver.reset()
        self._plan = U
        m = self.model
        u0, u1 = U[0], U[1]
        y0 = m.Cd @ self._x + m.Dd @ u0
        x1 = m.Ad @ self._x + m.Bd @ u0
        y1 = m.Cd @ x1 + m.Dd @ u1
        self._x = x1
        cmd = self._command(y0, y1)
        self._diag = {"status": float(status), "qp_iterations": iters,
                      "solve_time": time.perf_counter() - tic, "fallback": float(fallback),
                      "fallbacks": float(self._fallbacks), "ik_holds": float(self._holds)}
        return cmd

    def diagnostics(self) -> dict[str, float]:
        return dict(self._diag)

    # ---- command

    def _command(self, y0: np.ndarray, y1: np.ndarray) -> PlatformCommand:
        pos, ang, vel, rate = (self.model.rows(n) for n in ("position", "angle", "velocity",
                                                            "angular_rate"))
        dt = self.dt
        pose0, rate0, accel = pose_motion(y0[pos], y0[ang], y0[vel], y0[rate], y1[pos], y1[ang],
                                          self._eye, dt)
        taus = np.array([0.0, 0.5 * dt, dt])[:, None]
        if not np.all(self.platform.is_reachable(pose0 + rate0 * taus + 0.5 * accel * taus ** 2)):
            self._holds += 1
            hold = self._last_pose if self._last_pose is not None else np.zeros(6)
            return PlatformCommand.hold(hold)
        self._last_pose = pose0 + rate0 * dt + 0.5 * accel * dt ** 2
        return PlatformCommand(pose=pose0, pose_rate=rate0, pose_accel=accel)


# --------------------------------------------------------------------------- tuning


def search_space():
    """What ``motioncue tune --mca lmpc`` searches (:class:`motioncue.tune.SearchSpace`).

    The cost weights, on log scales over two decades or more around the defaults: perceived
    specific force (surge and sway shared, heave alone), perceived angular velocity (roll and
    pitch shared), and the platform's position and velocity weights (all axes shared).
    """
    from ..search_space import Param, SearchSpace

    def axes(name, *idx):
        return tuple(f"weights.{name}[{i}]" for i in idx)

    return SearchSpace("lmpc", (
        Param("f_hat.xy", 0.05, 20.0, log=True, targets=axes("f_hat", 0, 1),
              doc="perceived specific-force weight, surge and sway [1/(m/s^2)^2]"),
        Param("f_hat.z", 0.05, 20.0, log=True, targets=axes("f_hat", 2),
              doc="perceived specific-force weight, heave [1/(m/s^2)^2]"),
        Param("omega_hat.xy", 0.5, 500.0, log=True, targets=axes("omega_hat", 0, 1),
              doc="perceived angular-velocity weight, roll and pitch [1/(rad/s)^2]"),
        Param("position", 0.05, 50.0, log=True, targets=axes("position", 0, 1, 2),
              doc="platform position weight, all axes [1/m^2]"),
        Param("velocity", 0.01, 20.0, log=True, targets=axes("velocity", 0, 1, 2),
              doc="platform velocity weight, all axes [1/(m/s)^2]"),
    ))

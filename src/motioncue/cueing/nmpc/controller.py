"""The nonlinear MPC motion cueing algorithm (thesis chapter 1 sections 3-4, appendix D).

:class:`NonlinearMPC` follows :class:`motioncue.protocol.MotionCueingAlgorithm`. Each
``step(inp, state)``:

1. **state feedback** - the measured pose and pose rate give ``r_p, v_p`` and the total
   attitude; the tilt/rotation split and the vestibular states come from the controller's own
   prediction (the previous ``x0`` integrated over one sample with the applied input), and the
   measured-minus-predicted attitude (and rate) is assigned to the rotational part, which is
   not rate limited, so the hard tilt-rate bounds stay feasible at ``x0``;
2. **feedback phase** - the newest preview (``inp.preview.perceived`` on :attr:`horizon`)
   enters through an exact gradient correction (its roll and pitch rates ``omega`` become the
   stage parameters of the bound on the roll/pitch rate beyond the vehicle's,
   ``Constraints.rotation_excess``; with the advanced step the QP solved in the preparation
   used the previous preview's, shifted by one sample), ``x0`` is embedded and the prepared QP is
   solved (acados ``rti_phase = 2``); its wall time is ``feedback_time``. With
   ``SolverOptions(feedback="advanced_step")`` (the default) that QP was already solved in
   the preparation phase, at the predicted state plus the persistent part of the
   measured-minus-predicted state (the servo's lag or lead repeats from one sample to the
   next; a low-pass of it, :data:`OFFSET_GAIN`) and the shifted preview; the feedback phase
   moves its solution along the QP's tangential predictor for the remaining state difference and the preview's change (one HPIPM back-solve), clips the
   input to its bounds and the one-interval tilt-rate bound, and solves the QP at the
   measured state after all if the input would take a leg past half of the planned margin
   of its stroke or speed at the next sample (``feedback_resolved``);
3. **command** - the planned current pose and rate with the first input as acceleration
   (protocol: an acceleration-level MCA), checked against the leg range by inverse
   kinematics at the end of the interval;
4. **preparation phase** for the next sample - the solution is shifted by one sample (D.7),
   the adaptive weights are updated, the problem is linearised and condensed (acados
   ``rti_phase = 1``) and, with the advanced step, the QP solved; its wall time is
   ``preparation_time``. With
   ``defer_preparation=True`` this runs at the start of the next ``step`` (or when
   :meth:`NonlinearMPC.prepare` is called, e.g. by a server right after sending the command).

Robustness: a solver status other than success, a non-finite input or solution, or a
non-finite measurement makes the step use the shifted previous plan; after
``fallback.max_failures`` consecutive failures the platform returns smoothly to neutral
(critically damped). The solver is re-initialised from the current state after every
failure, and every event is counted in :meth:`NonlinearMPC.diagnostics`.
"""

from __future__ import annotations

import time

import numpy as np

from ..._acados import SolverStatus
from ...errors import ConfigError
from ...platform.kinematics import acceleration_scale
from ...protocol import CueingInput, PlatformCommand, PlatformState
from .config import NMPCConfig
from .model import NMPCModel

#: Weight of the newest measured-minus-predicted state in the offset the advanced step adds to
#: the predicted state (a one-pole low-pass, time constant -dt / ln(1 - 0.3) = 2.8 samples).
#: Carried in full (1.0, as before), a mismatch that changes sign every sample came back on
#: the wrong side: through the servo the loop held a limit cycle at half the sample rate, on a
#: random drive (seed 94) a 50 Hz zig-zag of the commanded leg acceleration up to 9.7 m/s^2
#: and two acceleration-limit events. At 0.3 the alternating part is carried with a gain of
#: 0.3 / (2 - 0.3) = 0.18 and a constant one in full; on the nine scored drives the RMSE moved
#: by at most 0.001 and the wrong rotational cue time by at most 0.1 s.
OFFSET_GAIN = 0.3
#: Share of the servo's leg acceleration limit the command may ask for. The plan bounds the
#: DOF accelerations, not the legs': at the onset of a violent step (a 4 rad/s spin with
#: 5 m/s^2 of braking at once) the first commands asked the legs for up to 23 m/s^2 against
#: the servo's 8.5, and the emulator measured acceleration-limit events for 0.08 s. The servo
#: overshoots a capped command: at 0.75 (6.38 m/s^2) it passed 8.5 on that spin in two of four
#: variants of the problem (8.62-8.69); at 0.7 in none tried.
LEG_ACCEL_SHARE = 0.7

__all__ = ["NonlinearMPC"]

_COUNTERS = ("solver_failures", "invalid_reference", "invalid_measurement", "fallback_plan",
             "fallback_neutral", "command_clamped", "qp_maxiter", "feedback_projected",
             "feedback_resolved", "accel_limited", "braked")


class NonlinearMPC:
    """Nonlinear MPC MCA with real-time iteration (acados) or IPOPT.

    Parameters
    ----------
    config : NMPCConfig, optional
        Defaults to the thesis' setup (Ts = 0.01 s, N = 50, Table 2 weights).
    platform : motioncue.platform.StewartPlatform, optional
        Defaults to the "davsi" preset.
    defer_preparation : bool
        Run the preparation phase at the start of the next step instead of at the end of
        this one (for servers that send the command first).
    record_cost : bool
        Evaluate the NLP cost of every solution for :meth:`diagnostics` (``"cost"``; about
        0.07 ms per step with acados, so off by default and NaN then).

    Attributes
    ----------
    name : str
        ``"nmpc"``.
    dt : float
        Sample time [s].
    horizon : ndarray, shape (N + 1,)
        Offsets of the shooting nodes from now [s] (where the preview is wanted).
    model : NMPCModel
    solver : AcadosRTISolver or IpoptSolver

    Examples
    --------
    >>> mca = NonlinearMPC(NMPCConfig(backend="ipopt", time_steps=(0.01,) * 10))  # doctest: +SKIP
    """

    name = "nmpc"

    def __init__(self, config: NMPCConfig | None = None, platform=None,
                 defer_preparation: bool = False, record_cost: bool = False):
        if config is None:
            config = NMPCConfig()
        if not isinstance(config, NMPCConfig):
            raise ConfigError("config", type(config).__name__, "an NMPCConfig")
        if platform is None:
            from ...platform import StewartPlatform

            platform = StewartPlatform.preset("davsi")
        self.config = config
        self.platform = platform
        self.defer_preparation = bool(defer_preparation)
        self.record_cost = bool(record_cost)
        self.dt = config.dt
        self.model = NMPCModel(config, platform)
        self.horizon = np.concatenate([[0.0], np.cumsum(config.time_steps)])
        if config.backend == "acados":
            from .acados_solver import AcadosRTISolver

            self.solver = AcadosRTISolver(self.model)
        else:
            from .ipopt_solver import IpoptSolver

            self.solver = IpoptSolver(self.model)
        # the one-sample prediction of the state: compiled when the solver has it
        predictor = getattr(self.solver, "predictor", None)
        self._predict = (predictor(self.dt) if predictor is not None else None) \
            or self.model.integrator(self.dt)
        self._advanced_step = (config.solver.feedback == "advanced_step"
                               and hasattr(self.solver, "prepare_advanced"))
        c, g = config.constraints, platform.geometry
        self._predictor_caps = (
            g.leg_min + 0.5 * c.leg_margin, g.leg_max - 0.5 * c.leg_margin,
            g.leg_velocity_max - 0.5 * c.leg_velocity_margin if c.leg_velocity else None)
        self._shift_tables()
        self._leg_min, self._leg_max = self.model.leg_min, self.model.leg_max
        self._leg_accel_cap = LEG_ACCEL_SHARE * g.leg_acceleration_max
        self._joint_radius = float(np.max(np.linalg.norm(g.platform_joints, axis=1)))
        self.reset(None)

    # ------------------------------------------------------------------ setup
    def _shift_tables(self) -> None:
        """Interpolation of the plan at ``tau_k + dt`` (the shift of D.7 on any grid)."""
        tau = self.horizon
        target = tau + self.dt
        j = np.clip(np.searchsorted(tau, target, side="right") - 1, 0, tau.size - 2)
        w = np.clip((target - tau[j]) / (tau[j + 1] - tau[j]), 0.0, 1.0)
        self._sx_lo, self._sx_hi, self._sx_w = j, j + 1, w[:, None]
        # inputs are piecewise constant: the interval that contains tau_k + dt
        ju = np.clip(np.searchsorted(tau, target[:-1], side="right") - 1, 0, tau.size - 2)
        self._su = ju

    def reset(self, state: PlatformState | None) -> None:
        """Start over from the measured ``state`` (or neutral when None)."""
        m = self.model
        pose = np.zeros(6) if state is None else np.asarray(state.pose, dtype=float)
        rate = np.zeros(6) if state is None else np.asarray(state.pose_rate, dtype=float)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(rate))):
            pose, rate = np.zeros(6), np.zeros(6)
        x0 = m.state_from_pose(pose, rate)
        self._x_pred = x0.copy()
        self._x_adv = x0.copy()
        self._mismatch = np.zeros(m.nx)   # measured minus predicted state of the last step
        self._offset = np.zeros(m.nx)     # its low-pass, added to the advanced step's state
        self._u_last = np.zeros(m.nu)
        self._X = np.tile(x0, (self.config.N + 1, 1))
        self._U = np.zeros((self.config.N, m.nu))
        self._plan = None            # last good solution (X, U)
        self._backup = None          # plan for the next sample, shifted once per sample
        self._consecutive = 0
        self._prepared = False
        self._pending = False
        self._advanced = None        # (status, qp stats) of a QP solved in the preparation
        # stage references: the perceived preview (6), then the specific force minus upright
        # gravity (3; CostWeights.specific_force)
        self._perceived = np.zeros((self.config.N + 1, m.n_ref))
        self._omega_ref = np.zeros((self.config.N + 1, 3))  # reference roll/pitch/yaw rates
        # the sustained tilt (CostWeights.sustained_tilt): its low-pass state and its nodes
        self._lowpass = None
        self._tilt_ref = np.zeros((self.config.N + 1, 2))
        self._params = np.tile(m.stage_weights(), (self.config.N + 1, 1))
        # the tracking weights' decay along the horizon (CostWeights.tracking_decay): the
        # perceived residual and its reference are both scaled by column 4
        self._track = m.tracking_scale(self.horizon)[:, None]
        self._params[:, 4] = self._track[:, 0]
        self._legs_meas = m.neutral_legs.copy()
        self.counters = {k: 0 for k in _COUNTERS}
        self._diag = {"status": 0.0, "qp_status": 0.0, "qp_iter": 0.0, "sqp_iter": 0.0,
                      "feedback_time": 0.0, "preparation_time": 0.0, "cost": float("nan"),
                      "w_rp": float(self._params[0, 0]), "w_vp": float(self._params[0, 1]),
                      "fallback": 0.0, "tilt_rate_ratio": 0.0, "rotation_rate_ratio": 0.0}
        self.solver.reset()
        self.solver.set_iterate(self._X, self._U)

    # ------------------------------------------------------------------ step
    def step(self, inp: CueingInput, state: PlatformState) -> PlatformCommand:
        """One sample: feedback on the measured state, then (unless deferred) preparation."""
        if self._pending:
            self.prepare()
        tic = time.perf_counter()
        m, cfg = self.model, self.config
        x0, measured_ok = self._initial_state(state)
        self._mismatch = x0 - self._x_pred
        perceived, ref_ok = self._reference(inp)
        if ref_ok:
            self._omega_ref[:] = self._rotation_reference(inp)
            if m.sustained_tilt:
                self._tilt_ref[:] = self._sustained_tilt(perceived[:, 6:8])
        self._params[:, m.tilt_columns] = self._tilt_ref
        # the reference's perceived rotation (Constraints.perceived_yaw, .perceived_roll_pitch)
        self._params[:, m.perceived_columns] = perceived[:, 3:6]
        # this sample's reference rotation bounds the platform's rates (Constraints.
        # rotation_excess, .rotation_ceiling, .yaw_ceiling) wherever the QP is set up in the
        # feedback phase
        m.set_rotation(self._params, self._omega_ref)
        status, qp_status, qp_iter = -1, -1, 0
        u0 = None
        if measured_ok and ref_ok:
            status, u, (qp_status, qp_iter) = self._solve(x0, perceived)
            if status == SolverStatus.SUCCESS and u is not None and np.all(np.isfinite(u)):
                u0 = u.copy()
            if qp_status == SolverStatus.MAXITER:
                self.counters["qp_maxiter"] += 1
        if not measured_ok:
            self.counters["invalid_measurement"] += 1
        if not ref_ok:
            self.counters["invalid_reference"] += 1
        failed = u0 is None
        if failed:
            if measured_ok and ref_ok:
                self.counters["solver_failures"] += 1
            u0 = self._fallback_input(x0)
            self._consecutive += 1
        else:
            self._consecutive = 0
        self._perceived[:] = perceived if ref_ok else self._perceived
        cmd = self._command(x0, u0)
        t_fb = time.perf_counter() - tic
        self._x0, self._u_last, self._failed = x0, u0, failed
        tilt_ratio = float(np.max(np.abs(x0[m.idx.beta_tilt_dot]) / m.tilt_rate_limits))
        rot_ratio = float(np.max(np.abs(m.rotation_excess(x0, self._omega_ref[0]))
                                 / m.tilt_rate_limits[:2]))
        self._diag.update(status=float(status), qp_status=float(qp_status),
                          qp_iter=float(qp_iter), sqp_iter=1.0 if status >= 0 else 0.0,
                          feedback_time=t_fb, fallback=1.0 if failed else 0.0,
                          tilt_rate_ratio=tilt_ratio, rotation_rate_ratio=rot_ratio)
        legs = np.asarray(state.legs, dtype=float)
        if measured_ok and np.all(np.isfinite(legs)):
            self._legs_meas = legs
        self._pending = True
        if not self.defer_preparation:
            self.prepare()
        return cmd

    def prepare(self) -> None:
        """Preparation phase for the next sample (shift, weights, linearise, condense)."""
        if not self._pending:
            return
        tic = time.perf_counter()
        m, cfg = self.model, self.config
        self._pending = False
        x_next = np.asarray(self._predict(self._x0, self._u_last, self._params[0])).ravel()
        if not np.all(np.isfinite(x_next)):
            x_next = self._x0.copy()
        self._x_pred = x_next
        if self._failed:
            # Re-initialise from the fallback plan (or the prediction): the solver's own
            # iterate may be garbage after a failure.
            if self._backup is not None:
                X, U = self._shifted(*self._backup)
            else:
                X, U = np.tile(x_next, (cfg.N + 1, 1)), np.zeros((cfg.N, m.nu))
            self._backup = (X.copy(), U.copy())
            X[0] = x_next
            self.solver.reset()
        else:
            if self.record_cost:
                self._diag["cost"] = self.solver.cost()
            Xs, Us = self.solver.get_iterate()
            self._plan = (Xs.copy(), Us.copy())
            X, U = self._shifted(Xs, Us)
            # D.7: the new last node is the old one simulated one sample further
            x_end = np.asarray(self._predict(Xs[-1], Us[-1], self._params[-1])).ravel()
            if np.all(np.isfinite(x_end)):
                X[-1] = x_end
            self._backup = (X.copy(), U.copy())
            if cfg.solver.warm_start == "keep":
                X, U = Xs.copy(), Us.copy()
            X[0] = x_next
        self.solver.set_iterate(X, U)
        self._prepared_iterate = (X, U)
        mode = cfg.adaptive.mode
        if mode == "measured":
            self._params[:, :2] = m.stage_weights(self._legs_meas)[:2]
        elif mode == "predicted":
            poses, _ = m.pose_of(X)
            w_r, w_v = m.law(self.platform.leg_lengths(poses))
            self._params[:, 0], self._params[:, 1] = w_r, w_v
        w = self._params[0]
        m.set_rotation(self._params, self._shifted_reference(self._omega_ref))
        self._params[:, m.tilt_columns] = self._shifted_reference(self._tilt_ref)
        guess = self._shifted_reference(self._perceived)
        self._params[:, m.perceived_columns] = guess[:, 3:6]
        self.solver.set_reference(guess * self._track, self._params)
        if self._advanced_step:
            # the persistent part of the measured-minus-predicted state (the servo's lag or
            # lead) is expected again in the next sample; the QP is solved there and the
            # predictor covers the rest
            self._offset += OFFSET_GAIN * (self._mismatch - self._offset)
            x_adv = x_next + self._offset
            if self._failed or not np.all(np.isfinite(x_adv)):
                self._offset[:] = 0.0
                x_adv = x_next
            status, _ = self.solver.prepare_advanced(x_adv)
            self._advanced = (status, self.solver.qp_stats())
            self._x_adv = x_adv
        else:
            self.solver.prepare()
        self._prepared = True
        self._diag.update(preparation_time=time.perf_counter() - tic,
                          w_rp=float(w[0]), w_vp=float(w[1]))

    # ------------------------------------------------------------------ pieces
    def _solve(self, x0: np.ndarray, perceived: np.ndarray):
        """The feedback phase proper: ``(status, u0, (qp_status, qp_iter))``."""
        s, cfg = self.solver, self.config
        perceived = perceived * self._track
        if self._advanced is not None:
            # advanced step: the QP was solved at the prediction; move along its tangent
            status, qp = self._advanced
            self._advanced = None
            if status != SolverStatus.SUCCESS:
                return status, None, qp
            ref = perceived if cfg.solver.correct_reference else None
            u = self._project(x0, s.feedback_sensitivity(x0 - self._x_adv, ref))
            if not self._predictor_leaves_limits(x0, u):
                return status, u, qp
            # the predictor does not see a leg constraint that the prediction left inactive:
            # solve this sample's QP at the measured state after all
            self.counters["feedback_resolved"] += 1
            s.set_iterate(*self._prepared_iterate)
            s.set_reference(perceived, self._params)
            s.prepare()
            status, u = s.feedback(x0)
            return status, u, s.qp_stats()
        if not self._prepared:
            s.set_reference(perceived, self._params)
            s.prepare()
            self._prepared = True
        elif cfg.solver.correct_reference:
            s.correct_reference(perceived)
        status, u = s.feedback(x0)
        return status, u, s.qp_stats()

    def _initial_state(self, state: PlatformState) -> tuple[np.ndarray, bool]:
        pose = np.asarray(state.pose, dtype=float)
        rate = np.asarray(state.pose_rate, dtype=float)
        xp = self._x_pred
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(rate))):
            return xp.copy(), False
        ix = self.model.idx
        return self.model.state_from_pose(pose, rate, tilt=xp[ix.beta_tilt],
                                          tilt_rate=xp[ix.beta_tilt_dot],
                                          vest=xp[ix.vestibular]), True

    def _reference(self, inp: CueingInput) -> tuple[np.ndarray, bool]:
        """The stage references on :attr:`horizon` (N + 1, 9): the perceived preview and the
        scaled specific force minus upright gravity (the current ones held without a
        preview)."""
        n = self.horizon.size
        pv = inp.preview
        if pv is None:
            ref = np.broadcast_to(np.asarray(inp.perceived, dtype=float), (n, 6))
            f = np.broadcast_to(np.asarray(inp.f, dtype=float), (n, 3))
        else:
            ref = np.asarray(pv.perceived, dtype=float)
            f = np.asarray(pv.f, dtype=float)
            if ref.shape != (n, 6) or f.shape != (n, 3):
                offsets = np.asarray(pv.t, dtype=float) - float(inp.t)
                ref = np.column_stack([np.interp(self.horizon, offsets, ref[:, j])
                                       for j in range(6)])
                f = np.column_stack([np.interp(self.horizon, offsets, f[:, j])
                                     for j in range(3)])
        rows = np.hstack([ref, self.model.force_reference(f)])
        ok = bool(np.all(np.isfinite(rows)))
        return (rows if ok else self._perceived.copy()), ok

    def _sustained_tilt(self, f_xy: np.ndarray) -> np.ndarray:
        """The sustained tilt on :attr:`horizon` (N + 1, 2) of the force preview's surge and
        sway ``f_xy`` (N + 1, 2), after one sample of the low-pass on the current force."""
        m = self.model
        if self._lowpass is None:
            self._lowpass = f_xy[0].copy()
        else:
            self._lowpass = m.low_pass_step(self._lowpass, f_xy[0], self.config.dt)
        return m.sustained_tilt_of(f_xy, self._lowpass, self.horizon)

    def _rotation_reference(self, inp: CueingInput) -> np.ndarray:
        """The scaled vehicle roll, pitch and yaw rates on :attr:`horizon` (N + 1, 3)
        [rad/s]: the preview's ``omega`` or, without a preview, the current one held."""
        n = self.horizon.size
        pv = inp.preview
        if pv is None or pv.omega is None:
            om = np.broadcast_to(np.asarray(inp.omega, dtype=float)[0:3], (n, 3))
        else:
            om = np.asarray(pv.omega, dtype=float)
            if om.shape[0] != n:
                offsets = np.asarray(pv.t, dtype=float) - float(inp.t)
                om = np.column_stack([np.interp(self.horizon, offsets, om[:, j])
                                      for j in range(3)])
            else:
                om = om[:, 0:3]
        om = np.asarray(om, dtype=float)
        return om if np.all(np.isfinite(om)) else self._omega_ref

    def _shifted(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = self._sx_w
        Xn = (1.0 - w) * X[self._sx_lo] + w * X[self._sx_hi]
        return Xn, U[self._su].copy()

    def _shifted_reference(self, ref: np.ndarray) -> np.ndarray:
        # the best guess of the next preview from this one (exact for "known" on a uniform
        # grid up to the last node); corrected in the feedback phase if configured
        w = self._sx_w
        return (1.0 - w) * ref[self._sx_lo] + w * ref[self._sx_hi]

    def _project(self, x0: np.ndarray, u: np.ndarray, count: bool = True) -> np.ndarray:
        """The tangential predictor can leave the QP's feasible set where the active set
        changes: clip the input to its bounds and the tilt acceleration so that the tilt rate
        at the end of the first interval stays within Table 1 (eq. 40 holds whatever the
        predictor says), then the rotational acceleration so that the total Euler rates there
        stay in the bands of ``Constraints.rotation_excess``, ``.rotation_ceiling`` and
        ``.yaw_ceiling``, braked towards ``.attitude_limit`` as the QP's rows are. The
        fallback plan's input goes through it too (``count=False``: not a feedback event)."""
        m = self.model
        v = np.clip(u, m.lbu, m.ubu)
        rate, lim, h = x0[m.idx.beta_tilt_dot], m.tilt_rate_limits, self.config.time_steps[0]
        it = m.iu.tilt
        v[it] = np.clip(v[it], (-lim - rate) / h, (lim - rate) / h)
        axes = m.rate_axes
        if axes:
            pose, rate = m.pose_of(x0)
            total = rate[3:6][axes]
            lo, hi = self._rate_bands(total, pose[3:5] + h * rate[3:5])
            ir = np.arange(m.iu.rot.start, m.iu.rot.start + 3)[axes]
            # the tilt part's share of each axis' acceleration (E maps tilt to Euler axes)
            tilt_acc = (m.tilt_map @ v[it])[axes]
            lo = (lo - total) / h - tilt_acc
            hi = (hi - total) / h - tilt_acc
            v[ir] = np.clip(np.clip(v[ir], lo, hi), m.lbu[ir], m.ubu[ir])
        if count and np.any(np.abs(v - u) > 1e-9):
            self.counters["feedback_projected"] += 1
        return v

    def _rate_bands(self, total: np.ndarray, attitude: np.ndarray):
        """``(lo, hi)``: the total Euler rate at node 1 of each axis in ``model.rate_axes``
        [rad/s] that the rate rows (:meth:`.model.NMPCModel.rate_bounds`, braked by
        :meth:`.model.NMPCModel.attitude_brake` at node 1's roll and pitch ``attitude`` [rad])
        allow for node 1's reference rotation. The rows are soft in the QP, so a rate already
        outside the band is only pushed towards it: the band is widened to hold today's rate
        ``total``."""
        m = self.model
        lo, hi = m.rate_bounds(self._omega_at(1))
        if m.config.constraints.attitude_limit is not None:
            lo, hi = m.attitude_brake(lo, hi, attitude)
        return np.minimum(lo, total), np.maximum(hi, total)

    def _omega_at(self, k: int) -> np.ndarray:
        """The reference roll, pitch and yaw rate in node ``k``'s parameters (3,) [rad/s]."""
        return self._params[k, self.model.rotation_columns]

    def _predictor_leaves_limits(self, x0: np.ndarray, u: np.ndarray) -> bool:
        """Whether ``u`` takes a leg past half of the planned margin of its stroke or speed
        at the next measurement, one sample ahead, with this sample's measured-minus-predicted
        pose rate carried over."""
        m, h = self.model, self.dt
        pose, rate = m.pose_of(x0)
        accel = m.pose_accel_of(u)
        end = pose + rate * h + 0.5 * accel * h * h
        if not np.all(np.isfinite(end)):
            return True
        legs = self.platform.leg_lengths(end)
        lo, hi, v_cap = self._predictor_caps
        if np.any(legs < lo) or np.any(legs > hi):
            return True
        if v_cap is None:
            return False
        _, miss = m.pose_of(self._mismatch)
        speed = self.platform.jacobian(end, wrt="pose") @ (rate + miss + accel * h)
        return bool(np.max(np.abs(speed)) > v_cap)

    def _fallback_input(self, x0: np.ndarray) -> np.ndarray:
        """Shifted previous plan, or a critically damped return to neutral. The plan's input
        is projected like the advanced step's (:meth:`_project`): replayed as it was, it was
        planned for the state the plan predicted, and after a failed solve on the square
        waves of ``tests/test_cueing_nmpc_attitude.py`` it drove the pitch rate to 3.5x
        Table 1 within four samples."""
        m, cfg = self.model, self.config
        if self._backup is not None and self._consecutive < cfg.fallback.max_failures:
            self.counters["fallback_plan"] += 1
            return self._project(x0, self._backup[1][0], count=False)
        self.counters["fallback_neutral"] += 1
        wn = cfg.fallback.return_bandwidth
        pose, rate = m.pose_of(x0)
        acc = -wn * wn * pose - 2.0 * wn * rate
        u = np.zeros(m.nu)
        iu = m.iu
        u[iu.a_p] = np.clip(acc[0:3], m.lbu[iu.a_p], m.ubu[iu.a_p])
        # the tilt rates stop within a sample; the rotational part (no tilt-rate limit) takes
        # the rest of the attitude acceleration
        tilt_dd = -x0[m.idx.beta_tilt_dot] / self.dt
        u[iu.tilt] = np.clip(tilt_dd, m.lbu[iu.tilt], m.ubu[iu.tilt])
        u[iu.rot] = np.clip(acc[3:6] - m.tilt_map @ u[iu.tilt], m.lbu[iu.rot], m.ubu[iu.rot])
        return u

    def _command(self, x0: np.ndarray, u0: np.ndarray) -> PlatformCommand:
        m = self.model
        pose, rate = m.pose_of(x0)
        accel = self._within_leg_acceleration(pose, rate, m.pose_accel_of(u0))
        dt = self.dt
        end = pose + rate * dt + 0.5 * accel * dt * dt
        legs = self.platform.leg_lengths(end) if np.all(np.isfinite(end)) else None
        if legs is None or not self._in_range(legs):
            self.counters["command_clamped"] += 1
            accel = -rate / dt      # stop within the interval
            end = pose + 0.5 * rate * dt
            if not self._legs_ok(end):
                return PlatformCommand.hold(pose if self._legs_ok(pose) else np.zeros(6))
        elif not self._can_stop(legs, end, rate + accel * dt):
            self.counters["braked"] += 1
            accel = self._within_leg_acceleration(pose, rate, self._braking(pose, rate))
        return PlatformCommand(pose=pose, pose_rate=rate, pose_accel=accel)

    def _can_stop(self, legs, end, rate_end) -> bool:
        """Whether every leg, at the end of this sample's command (``legs`` at the pose
        ``end``, moving with ``rate_end``), can still stop inside half of the planned margin
        decelerating at :data:`LEG_ACCEL_SHARE` of the servo's limit, ``l + v |v| / (2 a)``.
        The plan keeps the legs in range through soft rows, which another soft row (a
        perceived-rotation band) can outweigh. :meth:`_leg_speed_bound` skips the exact check
        away from the limits. Only a leg moving outwards can fail: one already past the line
        but at rest or moving back in passes (it used to fail, so a command that took it back
        in was replaced by braking)."""
        a = self._leg_accel_cap
        lo, hi = self._predictor_caps[0:2]
        room = float(min(np.min(legs) - lo, hi - np.max(legs)))
        speed = self._leg_speed_bound(rate_end)
        if room > speed * speed / (2.0 * a):
            return True
        v = self.platform.leg_motion(end, rate_end, np.zeros(6))[1]
        stop = legs + v * np.abs(v) / (2.0 * a)
        return not bool(np.any((stop < lo) & (v < 0.0)) or np.any((stop > hi) & (v > 0.0)))

    def _braking(self, pose, rate) -> np.ndarray:
        """The pose acceleration that brings the whole pose rate to rest along its direction,
        so that the fastest leg decelerates at :data:`LEG_ACCEL_SHARE` of the servo's limit."""
        v = self.platform.leg_motion(pose, rate, np.zeros(6))[1]
        T = max(self.dt, float(np.max(np.abs(v))) / self._leg_accel_cap)
        return -rate / T

    def _within_leg_acceleration(self, pose, rate, accel) -> np.ndarray:
        """``accel`` scaled towards zero until no leg is asked for more than
        :data:`LEG_ACCEL_SHARE` of the servo's acceleration limit. The leg accelerations are
        affine in the pose acceleration, ``a(s) = a0 + s (a1 - a0)`` for ``s accel``, so the
        largest ``s`` in [0, 1] is read off leg by leg (0 when the velocity terms ``a0``
        alone reach the cap)."""
        cap = self._leg_accel_cap
        # A bound first (0.01 ms against 0.15 for the exact leg motion), in the terms of
        # _leg_speed_bound: |alpha| <= |beta_ddot|_1 + |beta_dot|_1^2, so
        # |l_ddot| <= |t_ddot| + R (|alpha| + |omega|^2) + (|t_dot| + R |omega|)^2 / l_min.
        R, w = self._joint_radius, float(np.abs(rate[3:6]).sum())
        bound = (float(np.linalg.norm(accel[0:3]))
                 + R * (float(np.abs(accel[3:6]).sum()) + 2.0 * w * w)
                 + self._leg_speed_bound(rate) ** 2 / self._leg_min)
        if bound <= cap:
            return accel
        a1 = self.platform.leg_motion(pose, rate, accel)[2]
        if np.max(np.abs(a1)) <= cap:
            return accel
        self.counters["accel_limited"] += 1
        a0 = self.platform.leg_motion(pose, rate, np.zeros(6))[2]
        return accel * acceleration_scale(a0, a1, cap)

    def _leg_speed_bound(self, rate) -> float:
        """An upper bound on every leg's speed [m/s] at pose rate ``rate``: the platform
        joints lie within ``R`` of the platform's origin and the Euler axes are unit vectors,
        so ``|omega| <= |beta_dot|_1`` and ``|l_dot| <= |t_dot| + R |beta_dot|_1``."""
        return (float(np.linalg.norm(rate[0:3]))
                + self._joint_radius * float(np.abs(rate[3:6]).sum()))

    def _legs_ok(self, pose: np.ndarray) -> bool:
        return bool(np.all(np.isfinite(pose))) and self._in_range(self.platform.leg_lengths(pose))

    def _in_range(self, legs: np.ndarray) -> bool:
        return bool(np.all(legs >= self._leg_min) and np.all(legs <= self._leg_max))

    # ------------------------------------------------------------------ report
    def diagnostics(self) -> dict[str, float]:
        """Values of the last step: solver status, QP status/iterations, phase times [s],
        adaptive weights at node 0, fallback flag and cumulative event counters."""
        out = dict(self._diag)
        out.update({k: float(v) for k, v in self.counters.items()})
        out["consecutive_failures"] = float(self._consecutive)
        return out

    @property
    def plan(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last good plan ``(X (N+1, nx), U (N, nu))``, or None."""
        return self._plan

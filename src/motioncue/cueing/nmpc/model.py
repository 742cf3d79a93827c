"""The nonlinear MPC problem, described once as CasADi expressions (thesis eq. 17-46).

Every solver (acados RTI, IPOPT) and every check is built from one :class:`NMPCModel`; the
physics come from the foundation's functions on CasADi symbols (``frames``, ``vestibular``,
``platform.kinematics``), so there is a single source of truth.

States (``nx = 18 + n_vestibular`` [+ 6 with legs as states]), in this order:

=================  ====  =============================================================
``beta_rot``       3     rotational part of the Euler angles (roll, pitch, yaw) [rad]
``beta_rot_dot``   3     its Euler rates [rad/s]
``beta_tilt``      nt    tilt part of the Euler angles [rad] (eq. 31: total = rot + tilt)
``beta_tilt_dot``  nt    its Euler rates [rad/s] (hard-bounded, Table 1 / eq. 40)
``r_p``            3     P0 position relative to neutral, IF [m]
``v_p``            3     P0 velocity, IF [m/s]
``x_canal``        3 nc  canal states (roll, pitch, yaw), physical model
``x_otolith``      3 no  otolith states (x, y, z), physical model
``legs``           6     leg lengths [m] (only with ``legs="state"``, eq. 28)
=================  ====  =============================================================

Inputs (``nu = 6 + nt``, eq. 33): ``a_p`` (3) P0 acceleration in IF [m/s^2],
``beta_tilt_ddot`` (nt) and ``beta_rot_ddot`` (3) Euler accelerations [rad/s^2].

``nt`` is the number of tilt axes (:attr:`NMPCConfig.tilt_axes`): 2 by default, roll and pitch.
Gravity has no component about the vertical, so a yaw "tilt" cues nothing (thesis A.4: "the yaw
angle does not affect the tilt coordination"); in eq. 30-33 it is a second copy of the yaw
rotation with the same weights, which only enlarges the QP (by two states and an input, about
a fifth of the QP time at N = 50). ``tilt_axes="roll_pitch_yaw"`` keeps the thesis' three.

The vestibular states are those of the *physical* model: the otoliths see the deviation of
the eye-point specific force from upright 1 g, ``f_DF - (0, 0, -g)``, with ``f_DF`` from
eq. 21 with gravity (:func:`motioncue.frames.specific_force_at`), so tilt coordination comes
out of the rotation exactly instead of the small-angle eq. 13-14; the canals see the
eye-point angular velocity in DF.

Cost residual (nonlinear least squares, eq. 36-39), ``y`` with ``ny = 30 + 2 nt + nu``:
``f_hat (3), omega_hat (3)`` (tracked against the preview), ``f_DF - (0, 0, -g)`` (3, the
specific force itself against the preview's scaled ``f``; weight
``CostWeights.specific_force``, 0 in the thesis), ``beta_rot_dot, beta_rot`` (3
each), ``beta_tilt_dot, beta_tilt`` (nt each), ``sqrt(W_vp) v_p, sqrt(W_rp) r_p`` (3 each; the
adaptive weights live inside the residual so the weight matrix stays constant),
``legs - l_neutral`` (6) and ``u`` (nu). The terminal residual is the state part at ``u = 0``.

Parameters ``p = (W_rp, W_vp, omega_ref_roll, omega_ref_pitch, s_track, omega_ref_yaw,
tilt_roll, tilt_pitch, r_roll, r_pitch, r_yaw)`` of each node: the weights (the neutral ones with ``"constant"``, eq. 45 at the measured legs with
``"measured"``, the thesis, or eq. 45 at the legs the previous plan predicts for that node
with ``"predicted"``), the scaled vehicle roll, pitch and yaw rate the MCA is asked to cue at
that node (the preview's ``omega``) [rad/s], and the factor ``s_track`` on the perceived residual
(the node's reference is multiplied by it too): ``exp(-tau / (2 T))`` at ``tau`` seconds ahead
with ``CostWeights.tracking_decay = T``, 1 without a decay; and the sustained tilt at that
node [rad] (``CostWeights.sustained_tilt``: the roll and pitch whose gravity gives the
low-passed scaled specific force, see :meth:`NMPCModel.sustained_tilt_of`), read only by the
optional rows ``beta - tilt`` (one per weighted axis, the last of the state residual); and
the reference's perceived roll, pitch and yaw rate ``r`` [rad/s], which bound the perceived
rates (``Constraints.perceived_yaw``, ``.perceived_roll_pitch``, see below).

The tilt-rate limit (Table 1, eq. 40) is meant for the attitude motion the vehicle does not
have: tilting gravity must stay below the canals' threshold. The specific force and the canals
see the *total* attitude ``beta_rot + beta_tilt``, so a bound on ``beta_tilt_dot`` alone lets
the rotational part tilt gravity at any rate. With ``Constraints.rotation_excess`` (the
default) the path constraints also bound the platform's total roll and pitch Euler rate minus
the reference's rotation rate by the Table 1 limits::

    | beta_rot_dot + beta_tilt_dot - omega_ref |  <=  tilt_rate_limit      (roll, pitch)

so whatever state produces it, the roll and pitch motion beyond what the vehicle's own
rotation asks is as slow as Table 1 allows. The band never asks for more than the limit itself
(:func:`rate_band`): a vehicle rotating faster than twice the limit (a rollover) may be
followed, not must be. The bound is soft (the L1/L2 slack penalties of
the leg constraints, an exact penalty), because the measured rate at the first node can
exceed it by the servo's overshoot; the hard bound on ``beta_tilt_dot`` stays (eq. 40).

The excess bound alone still lets the platform roll at the vehicle's rate *plus* the limit:
while the vehicle rotates below the threshold, the sum is above it, and the driver feels a
rotation the car does not have (a spurious cue; the tilt of a slalom at the tilt-rate limit
did this on every reversal). With ``Constraints.rotation_ceiling = c`` (the default 0.85) the
total rate is bounded too, to a one-sided band::

    min(-c L, omega_ref) <= beta_rot_dot + beta_tilt_dot <= max(c L, omega_ref)   (roll, pitch)

with ``L`` the Table 1 limit: beyond ``c L`` only in the reference's direction and no faster.

The ceilings bound the platform's rates; ``Constraints.perceived_yaw`` (default 0.85) bounds
what the canal model makes of them: the perceived yaw rate in ``[min(-c thr, r), max(c thr,
r)]`` with the yaw threshold ``thr`` and the reference's perceived yaw ``r``, so stopping at
the end of the yaw stroke is not felt as a yaw against the turn (``.perceived_roll_pitch``
adds the same on roll and pitch, off by default).

The yaw has no tilt, but the same ceiling (``Constraints.yaw_ceiling``, default 0.85 of Table
1's 2.6 deg/s) keeps the platform from a yaw rate the vehicle does not have: beyond ``c`` times
the limit the platform yaws only in the vehicle's direction and no faster than it. Without it
the NMPC, which cannot follow a long turn, rotated the other way after the turn to reproduce
the canals' after-effect in the reference, and then felt its own after-effect as a false cue.

``Constraints.attitude_limit`` ``L`` (default 10 deg of roll, 6 deg of pitch) bounds the total
roll and pitch ``beta`` themselves through the same rows: towards the limit the total rate is
at most ``k (L - |beta|)`` (:meth:`NMPCModel.attitude_brake`), so the attitude slows down
smoothly and comes to rest at ``L``. A tilt the rate limit cannot take back within about 2 s
is a false cue when the force it was held for ends, and the constant prediction cannot see
that end coming.

Both bands are one row per axis (:func:`rate_band` gives their intersection ``[lo, hi]``),
written as ``(2 rate - (hi + lo)) / (hi - lo)`` so that its bounds are constant (+-1, soft like
the others): one row per axis for every band costs less in every QP than one per band.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ... import frames, vestibular
from ...errors import ConfigError
from ..washout.blocks import tilt_from_specific_force
from .config import NMPCConfig
from .weights import WeightLaw, calibrate

__all__ = ["StateIndex", "InputIndex", "NMPCModel", "erk_step", "rate_band", "TABLEAUS",
           "STABILITY_LIMIT"]

#: Real-axis stability limits ``|h lambda|`` of the explicit tableaus (Euler, midpoint: 2; RK4:
#: 2.785).
STABILITY_LIMIT = {1: 2.0, 2: 2.0, 4: 2.785}

#: Butcher tableaus of acados' ERK integrator (``sim_erk_integrator.c``): order -> (A, b, c).
TABLEAUS = {
    1: ([[0.0]], [1.0], [0.0]),
    2: ([[0.0, 0.0], [0.5, 0.0]], [0.0, 1.0], [0.0, 0.5]),
    4: ([[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0.0, 0.5, 0.5, 1.0]),
}


def rate_band(omega_ref, limit, excess: bool, ceiling: float | None, fmax=np.maximum,
              fmin=np.minimum):
    """``(lo, hi)``: the platform's total Euler rate on an axis [rad/s] that ``Constraints``
    allow for the reference's rate ``omega_ref`` on it: ``omega_ref +- limit`` with ``excess``
    (``.rotation_excess``), widened so that it never demands more than ``limit`` (a rotation
    faster than ``2 limit`` may be followed, not must be); ``[min(-c limit, omega_ref),
    max(c limit, omega_ref)]`` with a ``ceiling`` ``c`` (``.rotation_ceiling``,
    ``.yaw_ceiling``: beyond ``c limit`` only in the reference's direction and no faster than
    it); their intersection with both (never empty: ``omega_ref`` lies in both). With
    neither, the first band. Numpy by default; pass CasADi's ``fmax, fmin`` (and the limits
    as a ``DM``) for an expression of the parameters."""
    # The excess band never asks for more than ``limit`` of rate: ``omega_ref +- limit`` alone
    # made the platform chase a rollover (3 rad/s) into its end stops. Up to 2 ``limit`` (every
    # built-in drive) it is ``omega_ref +- limit`` as before.
    ex_lo, ex_hi = fmin(omega_ref - limit, limit), fmax(omega_ref + limit, -limit)
    if ceiling is None:
        return ex_lo, ex_hi
    lo, hi = fmin(-ceiling * limit, omega_ref), fmax(ceiling * limit, omega_ref)
    if not excess:
        return lo, hi
    return fmax(ex_lo, lo), fmin(ex_hi, hi)


#: Gain of the attitude bound's brake [1/s] (``Constraints.attitude_limit``): the total roll or
#: pitch rate towards its limit is at most this times the distance left, so the attitude
#: comes to rest at the limit with a 0.5 s time constant; from the ceiling's 3.06 deg/s of
#: pitch the brake starts 1.5 deg before the limit. (Two extra rows ``|beta| <= L`` made
#: HPIPM fail at the onset of a rollover, docs/nmpc.md.)
ATTITUDE_BRAKE = 2.0
#: Narrowest the braked roll/pitch band gets, as a fraction of the ceiling's rate [-].
ATTITUDE_BAND_FLOOR = 0.5

#: largest sustained tilt (roll, pitch) [rad]: 30 deg, a sine of 0.5
_SUSTAINED_TILT_MAX = np.pi / 6


def _scaled_row(value, lo, hi):
    """A band row scaled to constant bounds: ``value`` at ``lo`` is -1, at ``hi`` +1."""
    return (2 * value - (hi + lo)) / (hi - lo)


def _lag(z, f, a):
    """One step of a first-order lag from ``z`` towards the held input ``f``, ``a`` =
    ``exp(-h / T)``."""
    return f + (z - f) * a


@dataclass(frozen=True)
class StateIndex:
    """Slices of the state vector."""

    beta_rot: slice
    beta_rot_dot: slice
    beta_tilt: slice
    beta_tilt_dot: slice
    r_p: slice
    v_p: slice
    canal: slice
    otolith: slice
    vestibular: slice
    legs: slice | None
    nx: int


@dataclass(frozen=True)
class InputIndex:
    """Slices of the input vector."""

    a_p: slice
    tilt: slice
    rot: slice
    nu: int


def erk_step(f, x, u, p, h: float, order: int, steps: int):
    """``steps`` steps of acados' explicit RK tableau ``order`` over ``h`` seconds (ZOH input)."""
    A, b, _ = TABLEAUS[order]
    dt = h / steps
    for _ in range(steps):
        k = []
        for i in range(order):
            xi = x
            for j in range(i):
                if A[i][j] != 0.0:
                    xi = xi + dt * A[i][j] * k[j]
            k.append(f(xi, u, p))
        x = x + dt * sum(bi * ki for bi, ki in zip(b, k) if bi != 0.0)
    return x


def _reduced_canal(p) -> vestibular.LTIModel:
    """``T_L s / (T_L s + 1)``: eq. A.17 without the adaptation (``T_a`` -> inf) and ``T_S``.

    Within a horizon of seconds Telban's 80 s adaptation pole does not move: within 4% of the
    full canal over 0.05-5 Hz, one state per axis instead of two. (Reid's 0.1 s ``T_S`` is
    in the band: the reduced model is for Telban's set, see ``NMPCConfig.vestibular_order``.)
    """
    return vestibular.LTIModel.from_tf([p.T_L, 0.0], [p.T_L, 1.0])


def _reduced_otolith(p) -> vestibular.LTIModel:
    """``k (tau_a s + 1) / (tau_L s + 1)``: eq. A.18 without the fast pole ``tau_S``.

    Telban's ``tau_S = 0.016 s`` is a 62.5 rad/s pole (10 Hz), above what a hexapod
    reproduces; dropping it removes a state per axis and the integrator's stiffest mode (within
    10% of the full otolith over 0.05-1 Hz, 50% at 5 Hz).
    """
    return vestibular.otolith(replace(p, tau_S=0.0))


class NMPCModel:
    """Dynamics, cost residuals and constraints of the NMPC, built once from a config.

    Parameters
    ----------
    config : NMPCConfig
    platform : motioncue.platform.StewartPlatform

    Attributes
    ----------
    idx : StateIndex
    nx, nu, np_, ny, ny_e, nh : int
        Dimensions (``np_`` is the number of parameters).
    x, u, p : casadi.SX
        Symbols.
    xdot : casadi.SX
        Explicit ODE right-hand side ``f(x, u, p)``.
    y, y_e : casadi.SX
        Stage residual (x, u, p) and terminal residual (x, p).
    W, W_e : ndarray
        Diagonal weights of ``y`` and ``y_e`` per sample (Table 2); stage ``k`` is weighted
        by ``stage_scale[k] = dt_k / dt``, the terminal cost once.
    h : casadi.SX
        Nonlinear path constraints (legs and/or leg rates); ``lh``, ``uh`` their bounds.
    """

    def __init__(self, config: NMPCConfig, platform):
        import casadi as ca

        self.config = config
        self.platform = platform
        geom = platform.geometry
        self.leg_min, self.leg_max = float(geom.leg_min), float(geom.leg_max)
        self.leg_velocity_max = float(geom.leg_velocity_max)
        self.neutral_legs = np.asarray(geom.neutral_legs, dtype=float)
        self.eye_point = np.asarray(geom.eye_point, dtype=float)
        self.g = config.g

        params = vestibular.VestibularParams.preset(config.vestibular)
        if config.vestibular_order == "full":
            canals = [vestibular.canal(c) for c in params.canal]
            otoliths = [vestibular.otolith(o) for o in params.otolith]
        else:
            canals = [_reduced_canal(c) for c in params.canal]
            otoliths = [_reduced_otolith(o) for o in params.otolith]
        Av, Bv, Cv, Dv = vestibular.vestibular_matrices(canals, otoliths, config.g,
                                                        tilt_coordination=False)
        self.vestibular_matrices = (Av, Bv, Cv, Dv)
        self._check_integrator(Av)
        nc = sum(m.n_states for m in canals)
        nv = Av.shape[0]
        with_legs = config.legs == "state"
        nt = 2 if config.tilt_axes == "roll_pitch" else 3
        k = 12 + 2 * nt                      # kinematic states
        nx = k + nv + (6 if with_legs else 0)
        self.idx = StateIndex(
            beta_rot=slice(0, 3), beta_rot_dot=slice(3, 6), beta_tilt=slice(6, 6 + nt),
            beta_tilt_dot=slice(6 + nt, 6 + 2 * nt), r_p=slice(k - 6, k - 3), v_p=slice(k - 3, k),
            canal=slice(k, k + nc), otolith=slice(k + nc, k + nv),
            vestibular=slice(k, k + nv), legs=slice(k + nv, nx) if with_legs else None, nx=nx)
        nu = 6 + nt
        self.iu = InputIndex(a_p=slice(0, 3), tilt=slice(3, 3 + nt), rot=slice(3 + nt, nu), nu=nu)
        self.n_tilt = nt
        #: (3, nt) map from the tilt angles to the Euler angles (roll, pitch[, yaw])
        self.tilt_map = np.eye(3)[:, :nt]
        self.nx, self.nu = nx, nu
        self.law: WeightLaw = calibrate(config.adaptive, self.leg_min, self.leg_max,
                                        self.neutral_legs)

        x = ca.SX.sym("x", nx)
        u = ca.SX.sym("u", nu)
        self.np_ = 11
        p = ca.SX.sym("p", self.np_)
        self.x, self.u, self.p = x, u, p
        #: columns of ``p`` that hold the reference's roll, pitch and yaw rate
        self.rotation_columns = [2, 3, 5]
        #: columns of ``p`` that hold the sustained tilt's roll and pitch [rad]
        self.tilt_columns = [6, 7]
        #: columns of ``p`` that hold the reference's perceived roll, pitch and yaw rate [rad/s]
        self.perceived_columns = [8, 9, 10]
        ix = self.idx
        b_rot, db_rot = x[ix.beta_rot], x[ix.beta_rot_dot]
        b_tilt, db_tilt = x[ix.beta_tilt], x[ix.beta_tilt_dot]
        r_p, v_p = x[ix.r_p], x[ix.v_p]
        xv = x[ix.vestibular]
        iu = self.iu
        a_p, dd_tilt, dd_rot = u[iu.a_p], u[iu.tilt], u[iu.rot]
        E = ca.DM(self.tilt_map)

        beta = b_rot + ca.mtimes(E, b_tilt)
        dbeta = db_rot + ca.mtimes(E, db_tilt)
        ddbeta = dd_rot + ca.mtimes(E, dd_tilt)
        pose = ca.vertcat(r_p, beta)
        pose_rate = ca.vertcat(v_p, dbeta)

        # Eye-point motion (eq. 21 with gravity, eq. 23 with the Z-Y-X matrices).
        omega = frames.angular_velocity(beta, dbeta)
        alpha = frames.angular_acceleration(beta, dbeta, ddbeta)
        f_df = frames.specific_force_at(ca.DM(self.eye_point), beta, omega, alpha, a_p, g=config.g)
        omega_df = frames.angular_velocity_in_body(beta, omega)
        f_dev = f_df - ca.DM([0.0, 0.0, -config.g])
        u_v = ca.vertcat(f_dev, omega_df)
        perceived = ca.mtimes(ca.DM(Cv), xv) + ca.mtimes(ca.DM(Dv), u_v)

        legs_expr = platform.leg_lengths_expr(pose)
        leg_rates = platform.leg_rates_expr(pose, pose_rate)
        legs = x[ix.legs] if with_legs else legs_expr

        xdot_parts = [db_rot, dd_rot, db_tilt, dd_tilt, v_p, a_p,
                      ca.mtimes(ca.DM(Av), xv) + ca.mtimes(ca.DM(Bv), u_v)]
        if with_legs:
            xdot_parts.append(leg_rates)
        self.xdot = ca.vertcat(*xdot_parts)

        # The weights enter as parameters in every mode. Making them a differentiable
        # function of the node's own legs (eq. 45 inside the cost) rewards moving to where the
        # weights are small (e.g. lifting the platform) and stalls Gauss-Newton: measured, a
        # 3e-3 shooting defect that never converged. "predicted" mode therefore evaluates
        # eq. 45 on the previous plan's legs at each node and passes them per stage.
        w_r, w_v = p[0], p[1]
        w = config.weights
        # p[4]: the square root of the node's tracking factor (CostWeights.tracking_decay);
        # the controller scales the node's reference by the same factor
        state_res = [p[4] * perceived, p[4] * f_dev, db_rot, b_rot, db_tilt, b_tilt, ca.sqrt(w_v) * v_p,
                     ca.sqrt(w_r) * r_p, legs - ca.DM(self.neutral_legs)]
        #: axes (0 roll, 1 pitch) with a sustained-tilt row (CostWeights.sustained_tilt > 0)
        self.sustained_axes = [i for i in (0, 1) if w.sustained_tilt[i] > 0]
        self.sustained_tilt = bool(self.sustained_axes)
        for i in self.sustained_axes:
            state_res.append(beta[i] - p[self.tilt_columns[i]])
        self.y = ca.vertcat(*state_res, u)
        self.y_e = ca.substitute(ca.vertcat(*state_res), u, ca.DM.zeros(nu))
        self.ny, self.ny_e = int(self.y.shape[0]), int(self.y_e.shape[0])
        w_state = np.concatenate([
            w.perceived_force, w.perceived_rate, w.specific_force, [w.rot_rate] * 3, [w.rot_angle] * 3,
            [w.tilt_rate] * nt, [w.tilt_angle] * nt, np.tile(config.adaptive.axis_factor, 2),
            [w.legs] * 6, [w.sustained_tilt[i] for i in self.sustained_axes]])
        self.W = np.concatenate([w_state, w.accel, w.tilt_accel[:nt], w.rot_accel])
        self.W_e = w.terminal * w_state
        #: factor of each stage cost: dt_k / dt (1 on a uniform grid, as in the thesis)
        self.stage_scale = np.asarray(config.time_steps, dtype=float) / config.dt
        self.perceived_slice = slice(0, 6)
        #: residual rows with a reference: the perceived (6), then the specific force (3)
        self.n_ref = 9

        # Path constraints: legs (eq. 41) unless they are states, leg speeds if asked.
        c = config.constraints
        room = float(min(np.min(self.neutral_legs) - self.leg_min, self.leg_max - np.max(self.neutral_legs)))
        if c.leg_margin >= room:
            raise ConfigError("constraints.leg_margin", c.leg_margin,
                              f"a margin < {room:g} m, so that the neutral legs lie inside the planned "
                              f"range (legs {self.leg_min:g}-{self.leg_max:g} m, neutral "
                              f"{np.min(self.neutral_legs):g}-{np.max(self.neutral_legs):g} m)")
        h, lh, uh = [], [], []
        if not with_legs:
            h.append(legs_expr)
            lh += [self.leg_min + c.leg_margin] * 6
            uh += [self.leg_max - c.leg_margin] * 6
        limits = np.asarray(c.tilt_rate if c.tilt_rate is not None
                            else vestibular.TILT_RATE_LIMITS.as_array(), dtype=float)
        tilt = limits[:nt]
        self.tilt_rate_limits = tilt
        #: Table 1 limits of the three Euler axes (roll, pitch, yaw) [rad/s]
        self.rate_limits = limits
        #: Euler axes whose total rate the rows ``rotation_rows`` keep in :meth:`rate_bounds`
        self.rate_axes = ([0, 1] if c.rotation_excess or c.rotation_ceiling is not None else []) \
            + ([2] if c.yaw_ceiling is not None else [])
        self.rotation_rows = slice(0, 0)
        if self.rate_axes:
            n0, k = len(lh), len(self.rate_axes)
            lo, hi = self.rate_bounds(ca.vertcat(*[p[i] for i in self.rotation_columns]),
                                      casadi=True)
            # one row per axis for both bands, scaled to their intersection
            unbraked = _scaled_row(dbeta[self.rate_axes], lo, hi)
            if c.attitude_limit is not None:
                lo, hi = self.attitude_brake(lo, hi, beta[:2], casadi=True)
            h.append(_scaled_row(dbeta[self.rate_axes], lo, hi))
            lh += [-1.0] * k
            uh += [1.0] * k
            self.rotation_rows = slice(n0, n0 + k)
        #: perceived rotation axis (0 roll, 1 pitch, 2 yaw) -> its row of ``h``
        #: (Constraints.perceived_roll_pitch, .perceived_yaw)
        self.perceived_rows = {}
        for axis in self.perceived_axes:
            lo, hi = self.perceived_band(p[self.perceived_columns[axis]], axis, casadi=True)
            h.append(_scaled_row(perceived[3 + axis], lo, hi))
            lh.append(-1.0)
            uh.append(1.0)
            self.perceived_rows[axis] = len(lh) - 1
        if c.leg_velocity:
            vmax = self.leg_velocity_max - c.leg_velocity_margin
            if vmax <= 0:
                raise ConfigError("constraints.leg_velocity_margin", c.leg_velocity_margin,
                                  f"a margin < leg_velocity_max = {self.leg_velocity_max:g} [m/s]")
            h.append(leg_rates)
            lh += [-vmax] * 6
            uh += [vmax] * 6
        self.h = ca.vertcat(*h) if h else ca.SX.zeros(0, 1)
        #: ``h`` for a solver that knows the whole drive (the oracle): the rate rows without the
        #: attitude brake, which keeps ``attitude_limit`` on a receding horizon; such a solver
        #: keeps the bound itself, as the linear rows ``attitude`` in ``attitude_bounds``
        #: (the braked rows are nonlinear in the attitude, and the whole-drive Gauss-Newton
        #: IPOPT cycled on them: 3000 iterations on the built-in braking, 14 without them)
        rr = self.rotation_rows
        self.h_offline = self.h if c.attitude_limit is None else \
            ca.vertcat(self.h[:rr.start], unbraked, self.h[rr.stop:])
        #: total roll and pitch [rad] and their bounds (empty without ``attitude_limit``)
        self.attitude = beta[:2] if c.attitude_limit is not None else ca.SX.zeros(0, 1)
        self.attitude_bounds = np.asarray(c.attitude_limit if c.attitude_limit is not None
                                          else (), dtype=float)
        self.lh, self.uh = np.array(lh, dtype=float), np.array(uh, dtype=float)
        self.nh = int(self.h.shape[0])

        # Box bounds: tilt rates hard (eq. 40); legs soft when they are states.
        idxbx = list(range(ix.beta_tilt_dot.start, ix.beta_tilt_dot.stop))
        lbx, ubx = list(-tilt), list(tilt)
        if with_legs:
            idxbx += list(range(ix.legs.start, ix.legs.stop))
            lbx += [self.leg_min + c.leg_margin] * 6
            ubx += [self.leg_max - c.leg_margin] * 6
        self.idxbx = np.array(idxbx, dtype=int)
        self.lbx, self.ubx = np.array(lbx), np.array(ubx)
        #: positions in idxbx of the soft bounds (the legs), empty otherwise
        self.soft_bx = np.arange(nt, nt + 6) if with_legs else np.zeros(0, dtype=int)
        self.soft_h = np.arange(self.nh)

        ref = getattr(platform.limits, "reference", None)
        acc = c.accel
        if acc is None:
            acc = ref.acceleration_max[:3] if ref is not None else (7.1, 7.1, 10.0)
        ang = c.angular_accel
        if ang is None:
            ang = ref.acceleration_max[3:] if ref is not None else np.deg2rad([260.0, 260.0, 510.0])
        self.accel_limits = np.asarray(acc, dtype=float)
        self.angular_accel_limits = np.asarray(ang, dtype=float)
        self.lbu = -np.concatenate([self.accel_limits, self.angular_accel_limits[:nt],
                                    self.angular_accel_limits])
        self.ubu = -self.lbu
        # General linear constraint on the total Euler acceleration, tilt + rot.
        self.D_g = np.hstack([np.zeros((3, 3)), self.tilt_map, np.eye(3)])
        self.lg, self.ug = -self.angular_accel_limits, self.angular_accel_limits

        # Functions used by the controller, the IPOPT backend and the tests.
        self.f_dyn = ca.Function("f_dyn", [x, u, p], [self.xdot])
        self.f_perceived = ca.Function("perceived", [x, u], [perceived])
        self.f_eye = ca.Function("eye", [x, u], [f_df, omega_df])
        self.f_h = ca.Function("h", [x, p], [self.h])
        self.f_legs = ca.Function("legs", [x], [legs_expr])
        self.f_leg_rates = ca.Function("leg_rates", [x], [leg_rates])
        self._ca = ca

    def _check_integrator(self, Av) -> None:
        """Refuse integrator steps on which the fastest vestibular mode is unstable."""
        cfg = self.config.integrator
        fastest = float(np.max(np.abs(np.linalg.eigvals(Av)))) if Av.size else 0.0
        limit = STABILITY_LIMIT[cfg.order]
        for h in set(self.config.time_steps):
            step = h / cfg.steps_for(h)
            if step * fastest >= 0.9 * limit:
                raise ConfigError(
                    "integrator.max_step", cfg.max_step,
                    f"steps with h |lambda| < {0.9 * limit:.3g} for the fastest vestibular mode "
                    f"({fastest:.4g} rad/s, ERK{cfg.order}): a step below "
                    f"{0.9 * limit / fastest:.4g} s, got {step:.4g} s on {h:g} s intervals")

    # ------------------------------------------------------------------ integrators
    def integrator(self, h: float, steps: int | None = None):
        """CasADi function ``F(x, u, p)``: the state after ``h`` seconds with the config's ERK."""
        ca = self._ca
        cfg = self.config.integrator
        n = cfg.steps_for(h) if steps is None else steps
        xn = erk_step(self.f_dyn, self.x, self.u, self.p, h, cfg.order, n)
        return ca.Function("F", [self.x, self.u, self.p], [xn])

    def discrete_map(self, h, n, n_min: int, n_max: int):
        """The ERK map of one interval as an expression of ``x, u, p`` and the symbols ``h``
        (interval length) and ``n`` (step count, ``n_min <= n <= n_max``): ``n_max`` steps of
        ``h / n`` of which the first ``n`` act, so one expression serves every interval of a
        graded grid. Equals :meth:`integrator` ``(h, n)``."""
        ca = self._ca
        cfg = self.config.integrator
        x = self.x
        for j in range(n_max):
            step = erk_step(self.f_dyn, x, self.u, self.p, h / n, cfg.order, 1)
            x = step if j < n_min else ca.if_else(j < n, step, x)
        return x

    # ------------------------------------------------------------------ helpers
    def state_from_pose(self, pose, pose_rate, tilt=None, tilt_rate=None, vest=None) -> np.ndarray:
        """A state vector from a measured pose and rate.

        The attitude is split as ``beta_rot = beta - beta_tilt``: the tilt part (and the
        vestibular states) come from the controller's own prediction, the measured-minus-
        predicted attitude goes to the rotational part, which is not rate limited.
        """
        ix = self.idx
        x = np.zeros(self.nx)
        pose = np.asarray(pose, dtype=float)
        pose_rate = np.asarray(pose_rate, dtype=float)
        nt, E = self.n_tilt, self.tilt_map
        tilt = np.zeros(nt) if tilt is None else np.asarray(tilt, dtype=float)
        tilt_rate = np.zeros(nt) if tilt_rate is None else np.asarray(tilt_rate, dtype=float)
        x[ix.beta_tilt], x[ix.beta_tilt_dot] = tilt, tilt_rate
        x[ix.beta_rot] = pose[3:6] - E @ tilt
        x[ix.beta_rot_dot] = pose_rate[3:6] - E @ tilt_rate
        x[ix.r_p], x[ix.v_p] = pose[0:3], pose_rate[0:3]
        if vest is not None:
            x[ix.vestibular] = vest
        if ix.legs is not None:
            x[ix.legs] = np.asarray(self.f_legs(x)).ravel()
        return x

    def pose_of(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(pose, pose_rate)`` of state(s) ``x`` (..., nx)."""
        x = np.asarray(x, dtype=float)
        ix = self.idx
        Et = self.tilt_map.T
        beta = x[..., ix.beta_rot] + x[..., ix.beta_tilt] @ Et
        dbeta = x[..., ix.beta_rot_dot] + x[..., ix.beta_tilt_dot] @ Et
        return (np.concatenate([x[..., ix.r_p], beta], axis=-1),
                np.concatenate([x[..., ix.v_p], dbeta], axis=-1))

    def pose_accel_of(self, u) -> np.ndarray:
        """``pose_accel`` (a_p, total Euler acceleration) of input(s) ``u`` (..., nu)."""
        u = np.asarray(u, dtype=float)
        iu = self.iu
        return np.concatenate([u[..., iu.a_p], u[..., iu.rot] + u[..., iu.tilt] @ self.tilt_map.T],
                              axis=-1)

    def reference_rows(self, perceived, f=None) -> np.ndarray:
        """Stage references (M, ny): the perceived preview in the first six columns, the
        scaled specific force ``f`` (M, 3) minus upright gravity in the next three (zero when
        None), zeros else."""
        perceived = np.asarray(perceived, dtype=float)
        out = np.zeros((perceived.shape[0], self.ny))
        out[:, :6] = perceived
        if f is not None:
            out[:, 6:9] = self.force_reference(f)
        return out

    def force_reference(self, f) -> np.ndarray:
        """The specific-force rows' reference: the scaled specific force ``f`` (..., 3) minus
        upright gravity ``(0, 0, -g)`` [m/s^2], as the model's ``f_dev``."""
        out = np.array(f, dtype=float)
        out[..., 2] += self.g
        return out

    def stage_weights(self, legs=None) -> np.ndarray:
        """Parameters (:attr:`np_`): the neutral weights ``W_rp, W_vp``, or eq. 45 at ``legs``,
        an undecayed tracking weight (column 4, see :meth:`tracking_scale`) and zeros else: no
        reference rotation (:attr:`rotation_columns`, :meth:`set_rotation`), no sustained tilt
        (:attr:`tilt_columns`) and no perceived reference rotation (:attr:`perceived_columns`)."""
        out = np.zeros(self.np_)
        if legs is None or self.config.adaptive.mode == "constant":
            a = self.config.adaptive
            out[0], out[1] = a.position_neutral, a.velocity_neutral
        else:
            out[:2] = [float(w) for w in self.law(np.asarray(legs, dtype=float))]
        out[4] = 1.0
        return out

    def tracking_scale(self, offsets) -> np.ndarray:
        """Column 4 of the parameters at nodes ``offsets`` [s] ahead: ``exp(-tau / (2 T))``,
        the square root of the tracking weights' factor (``CostWeights.tracking_decay``
        ``T``; ones without a decay). The node's perceived reference is multiplied by it."""
        tau = np.asarray(offsets, dtype=float)
        T = self.config.weights.tracking_decay
        return np.ones_like(tau) if T is None else np.exp(-0.5 * tau / T)

    def rate_bounds(self, omega_ref, casadi: bool = False):
        """``(lo, hi)`` of the rows ``rotation_rows``: the total Euler rate of each axis in
        ``rate_axes`` that the constraints allow for the reference's roll, pitch and yaw rate
        ``omega_ref`` (3,) [rad/s] (:func:`rate_band`: both bands on roll and pitch, the yaw
        ceiling on yaw). ``casadi``: ``omega_ref`` is a (3, 1) expression."""
        c = self.config.constraints
        fns, lim, cat = (), self.rate_limits, np.concatenate
        if casadi:
            import casadi as ca

            fns, lim = (ca.fmax, ca.fmin), ca.DM(self.rate_limits)
            cat = lambda parts: ca.vertcat(*parts)  # noqa: E731
        lo, hi = [], []
        if 0 in self.rate_axes:
            a, b = rate_band(omega_ref[0:2], lim[0:2], c.rotation_excess, c.rotation_ceiling, *fns)
            lo.append(a), hi.append(b)
        if 2 in self.rate_axes:
            a, b = rate_band(omega_ref[2:3], lim[2:3], False, c.yaw_ceiling, *fns)
            lo.append(a), hi.append(b)
        return cat(lo), cat(hi)

    def attitude_brake(self, lo, hi, beta, casadi: bool = False):
        """``(lo, hi)`` of :meth:`rate_bounds` with the roll and pitch rows narrowed by
        ``Constraints.attitude_limit`` ``L`` at the total roll and pitch ``beta`` (2,) [rad]:
        towards a limit the total rate is at most ``k (L - |beta|)``, ``k =``
        :data:`ATTITUDE_BRAKE` (so the attitude comes to rest at ``L``, slowing down smoothly
        on the way), ``hi = min(hi, max(k (L - beta), lo + w))``, ``lo = max(lo, min(-k (L +
        beta), hi - w))``, ``w`` being :data:`ATTITUDE_BAND_FLOOR` of the ceiling's rate. The
        band stays at least ``w`` wide and inside the rate band itself, so an attitude already
        past its limit is taken back no faster than the band allows and the row stays well
        scaled. ``casadi``: ``lo``, ``hi`` and ``beta`` are expressions."""
        fmax, fmin, arr = np.maximum, np.minimum, np.asarray
        if casadi:
            import casadi as ca

            fmax, fmin, arr = ca.fmax, ca.fmin, ca.DM
        c = self.config.constraints
        rest_lo, rest_hi = lo[2:], hi[2:]
        limit = arr(np.asarray(c.attitude_limit, dtype=float))
        floor = arr(ATTITUDE_BAND_FLOOR * (c.rotation_ceiling or 1.0) * self.rate_limits[:2])
        lo, hi = lo[0:2], hi[0:2]
        hi_rp = fmin(hi, fmax(ATTITUDE_BRAKE * (limit - beta), lo + floor))
        lo_rp = fmax(lo, fmin(-ATTITUDE_BRAKE * (limit + beta), hi - floor))
        if casadi:
            return ca.vertcat(lo_rp, rest_lo), ca.vertcat(hi_rp, rest_hi)
        return np.concatenate([lo_rp, rest_lo]), np.concatenate([hi_rp, rest_hi])

    @property
    def perceived_axes(self) -> list[int]:
        """Rotation axes (0 roll, 1 pitch, 2 yaw) whose perceived rate has a band."""
        c = self.config.constraints
        return ([0, 1] if c.perceived_roll_pitch is not None else []) \
            + ([2] if c.perceived_yaw is not None else [])

    def perceived_band(self, r, axis: int, casadi: bool = False):
        """``(lo, hi)`` of the perceived rate on rotation ``axis`` (0 roll, 1 pitch, 2 yaw)
        that ``Constraints.perceived_roll_pitch`` / ``.perceived_yaw`` ``c`` allows for the
        reference's perceived rate ``r`` there [rad/s]: ``[min(-c thr, r), max(c thr, r)]``
        with ``thr`` the axis' threshold (Table A.3; :func:`rate_band` without the excess
        band)."""
        c = self.config.constraints
        factor = c.perceived_yaw if axis == 2 else c.perceived_roll_pitch
        thr = vestibular.THRESHOLDS.as_array()[3 + axis]
        fns = ()
        if casadi:
            import casadi as ca
            fns = (ca.fmax, ca.fmin)
        return rate_band(r, thr, False, factor, *fns)

    def set_rotation(self, params: np.ndarray, omega_ref) -> None:
        """Write the reference's roll, pitch and yaw rate ``omega_ref`` (nodes, 3) [rad/s]
        into the parameter rows ``params`` (nodes, np_) in place (:attr:`rotation_columns`)."""
        params[:, self.rotation_columns] = np.asarray(omega_ref, dtype=float)[:, 0:3]

    def sustained_tilt_of(self, f, z0=None, offsets=None) -> np.ndarray:
        """The sustained tilt (roll, pitch) [rad] at each node (M, 2) of a force preview ``f``
        (M, 3) [m/s^2] (the scaled specific force, as the preview's ``f``).

        The low-pass ``z`` of the surge and sway of ``f`` (:attr:`CostWeights.sustained_tilt_time`
        ``T``) starts at ``z0`` (2,) (``f[0]`` when None) and holds each node's force to the next,
        ``z_{k+1} = f_k + (z_k - f_k) exp(-(tau_{k+1} - tau_k) / T)`` on the node times
        ``offsets`` (M,) [s]. The tilt is the roll and pitch whose gravity gives ``z``'s
        surge and sway (Z-Y-X angles: ``f_x = g sin(theta)``, ``f_y = -g sin(phi) cos(theta)``;
        :func:`~motioncue.cueing.washout.blocks.tilt_from_specific_force`), each angle clipped
        to +-30 deg (a sine of 0.5).
        """
        f = np.atleast_2d(np.asarray(f, dtype=float))
        z = np.empty((f.shape[0], 2))
        z[0] = f[0, :2] if z0 is None else np.asarray(z0, dtype=float)[:2]
        if f.shape[0] > 1:
            a = np.exp(-np.diff(np.asarray(offsets, dtype=float))
                       / self.config.weights.sustained_tilt_time)
            for k in range(f.shape[0] - 1):
                z[k + 1] = _lag(z[k], f[k, :2], a[k])
        phi, theta = tilt_from_specific_force(z[:, 0], z[:, 1], g=self.g,
                                              max_tilt=(_SUSTAINED_TILT_MAX,) * 2)
        return np.column_stack([phi, theta])

    def low_pass_step(self, z, f, h: float) -> np.ndarray:
        """The sustained-tilt low-pass state ``z`` (2,) one sample ``h`` [s] on, with the
        force ``f`` (3,) held over it."""
        a = np.exp(-h / self.config.weights.sustained_tilt_time)
        return _lag(np.asarray(z, dtype=float)[:2], np.asarray(f, dtype=float)[:2], a)

    def rotation_excess(self, x, omega_ref) -> np.ndarray:
        """Total roll and pitch Euler rate of state(s) ``x`` minus ``omega_ref`` (..., 2)
        [rad/s]: what :attr:`NMPCConfig.constraints` ``.rotation_excess`` bounds."""
        _, rate = self.pose_of(x)
        return rate[..., 3:5] - np.asarray(omega_ref, dtype=float)[..., 0:2]

    def description(self) -> dict:
        """What defines the generated code beyond the config: platform and model dimensions."""
        g = self.platform.geometry
        return {
            "platform": {k: np.asarray(getattr(g, k)).tolist() for k in
                         ("base_joints", "platform_joints", "p0_neutral", "eye_point")}
            | {"leg_min": g.leg_min, "leg_max": g.leg_max,
               "leg_velocity_max": g.leg_velocity_max},
            "accel_limits": self.accel_limits.tolist(),
            "angular_accel_limits": self.angular_accel_limits.tolist(),
            "tilt_rate_limits": self.tilt_rate_limits.tolist(),
            "vestibular": [m.tolist() for m in self.vestibular_matrices],
            "nx": self.nx, "nu": self.nu, "ny": self.ny, "nh": self.nh, "model_version": 7,
        }

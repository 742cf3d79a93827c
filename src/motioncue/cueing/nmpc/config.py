"""Typed, frozen configuration of the nonlinear MPC motion cueing algorithm.

One :class:`NMPCConfig` describes everything that defines a solver: the horizon grid, the
cost weights (thesis Table 2), the adaptive weights (eq. 45), the constraints (Table 1,
eq. 40-41, Table 3), the integrator and the solver options. The problem is built once from it
(:mod:`.model`) and every backend (acados RTI, IPOPT) is compiled from that one description;
the acados code is cached under a hash of :meth:`NMPCConfig.solver_key` and the platform.

Units are SI with angles in radians; weights are per squared unit of the quantity they
penalise, e.g. ``[1/(m/s^2)^2]`` for a specific force.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Literal

from ..._acados import QPWarmStart, RiccatiAlgorithm
from ..._validate import (MAX_HORIZON_STEPS, MAX_HORIZON_WHY, choice, finite_float, positive_float,
                         positive_int)
from ...errors import ConfigError

__all__ = [
    "CostWeights",
    "AdaptiveWeights",
    "Constraints",
    "Integrator",
    "SolverOptions",
    "FallbackOptions",
    "NMPCConfig",
    "uniform_steps",
    "graded_steps",
]

Backend = Literal["acados", "ipopt"]
LegModel = Literal["constraint", "state"]
WeightMode = Literal["constant", "measured", "predicted"]
QPSolver = Literal["PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM", "FULL_CONDENSING_QPOASES"]
HpipmMode = Literal["SPEED_ABS", "SPEED", "BALANCE", "ROBUST"]
WarmStart = Literal["shift", "keep"]
FeedbackMode = Literal["qp", "advanced_step"]

_BACKENDS = ("acados", "ipopt")
_LEG_MODELS = ("constraint", "state")
_WEIGHT_MODES = ("constant", "measured", "predicted")
_QP_SOLVERS = ("PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM", "FULL_CONDENSING_QPOASES")
_HPIPM_MODES = ("SPEED_ABS", "SPEED", "BALANCE", "ROBUST")
_ERK_ORDERS = (1, 2, 4)  # acados' ERK tableaus: Euler, explicit midpoint, classic RK4


def _numbers(name: str, value, unit: str, n: int, allow_zero: bool = True) -> tuple[float, ...]:
    """``value`` as ``n`` finite numbers >= 0 (> 0 without ``allow_zero``); a number stands for
    all ``n``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value,) * n
    expected = f"a number or {('two', 'three')[n - 2]} numbers [{unit}]"
    try:
        items = tuple(value)
    except TypeError:
        raise ConfigError(name, value, expected) from None
    if len(items) != n:
        raise ConfigError(name, value, expected)
    return tuple(positive_float(name, v, unit=unit, allow_zero=allow_zero) for v in items)


def _triple(name: str, value, unit: str, allow_zero: bool = True) -> tuple[float, float, float]:
    return _numbers(name, value, unit, 3, allow_zero)


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class CostWeights:
    """Weights of the least-squares cost (eq. 36-39, 44; thesis Table 2 as defaults).

    Weights are per sample, as in the thesis (ACADO): on a uniform grid the cost is
    ``sum_k ||y_k - y_ref_k||^2_W + ||y_N - y_ref_N||^2_P``; on a graded grid stage ``k``
    counts ``dt_k / dt`` times, so time is weighted evenly. ``P`` is the state part of ``W``
    times :attr:`terminal`. Scalars apply to all three axes.
    """

    perceived_force: tuple[float, float, float] = (2e-2, 2e-2, 2e-2)
    """W_a_hat on the perceived specific force error [1/(m/s^2)^2] (Table 2: 2e-2)."""
    perceived_rate: tuple[float, float, float] = (10e-2, 10e-2, 10e-2)
    """W_omega_hat on the perceived angular velocity error [1/(rad/s)^2] (Table 2: 10e-2)."""
    specific_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Weight on the error of the eye-point specific force itself, the otoliths' input, against
    the scaled reference's [1/(m/s^2)^2] (not in the thesis: 0). The otolith model passes a
    slow force at about a third of its gain, so tracking its output alone leaves slow force
    errors (a drifting pitch, a short sustained tilt) nearly free (see :mod:`.model`)."""
    rot_rate: float = 1e-3
    """W_omega_rot on the rotational Euler rates [1/(rad/s)^2] (Table 2)."""
    rot_angle: float = 1e-3
    """W_beta_rot on the rotational angles [1/rad^2] (Table 2)."""
    tilt_rate: float = 1e-3
    """W_omega_tilt on the tilt Euler rates [1/(rad/s)^2] (Table 2)."""
    tilt_angle: float = 1e-3
    """W_beta_tilt on the tilt angles [1/rad^2] (Table 2)."""
    legs: float = 1e-3
    """W_l on the leg lengths minus neutral [1/m^2] (Table 2)."""
    accel: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)
    """Input weight on the P0 acceleration a_p [1/(m/s^2)^2] (not given by the thesis)."""
    tilt_accel: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
    """Input weight on the tilt Euler accelerations (roll, pitch, yaw; yaw only with
    ``tilt_axes="roll_pitch_yaw"``) [1/(rad/s^2)^2] (not given by the thesis)."""
    rot_accel: tuple[float, float, float] = (1e-4, 1e-4, 1e-4)
    """Input weight on the rotational Euler accelerations [1/(rad/s^2)^2]."""
    terminal: float = 10.0
    """Terminal weight P = terminal * (state part of the stage weights) [-]."""
    sustained_tilt: tuple[float, float] = (0.0, 0.0)
    """Weights (roll, pitch) on the platform's total roll and pitch minus the *sustained
    tilt*: the attitude whose gravity supplies the low-passed scaled specific force (time
    constant :attr:`sustained_tilt_time`) [1/rad^2] (not in the thesis: 0, no such row; a
    number applies to both). It tells the plan which part of a force to tilt for (the part a
    classical washout's tilt channel passes) and which to leave to translation, which the
    constant prediction cannot: it holds every force, so every force looks worth the tilt
    (see :mod:`.model`)."""
    sustained_tilt_time: float = 1.0
    """Time constant of the first-order low-pass of the sustained tilt [s]."""
    tracking_decay: float | None = None
    """Time constant ``T`` [s] of a decay of the tracking weights along the horizon: the
    perceived-error weights of the node ``tau_k`` seconds ahead are multiplied by
    ``exp(-tau_k / T)`` (the other weights stay). None: no decay (the thesis). With the
    constant prediction the far part of a long horizon is a guess: a decay lets the
    horizon see the workspace and the washout without acting on that guess (see
    :mod:`.model`)."""

    def __post_init__(self):
        for name, unit in (("perceived_force", "1/(m/s^2)^2"), ("perceived_rate", "1/(rad/s)^2"),
                           ("specific_force", "1/(m/s^2)^2"),
                           ("accel", "1/(m/s^2)^2"), ("tilt_accel", "1/(rad/s^2)^2"),
                           ("rot_accel", "1/(rad/s^2)^2")):
            _set(self, name, _triple(f"weights.{name}", getattr(self, name), unit))
        for name in ("rot_rate", "rot_angle", "tilt_rate", "tilt_angle", "legs", "terminal"):
            _set(self, name, positive_float(f"weights.{name}", getattr(self, name),
                                            allow_zero=True))
        _set(self, "sustained_tilt", _numbers("weights.sustained_tilt", self.sustained_tilt,
                                              "1/rad^2", 2))
        _set(self, "sustained_tilt_time", positive_float("weights.sustained_tilt_time",
                                                         self.sustained_tilt_time, unit="s"))
        if self.tracking_decay is not None:
            _set(self, "tracking_decay", positive_float("weights.tracking_decay",
                                                        self.tracking_decay, unit="s"))


@dataclass(frozen=True)
class AdaptiveWeights:
    """Adaptive weights on the P0 position and velocity (eq. 45, Figure 5).

    With ``S(l) = sum_i phi(l_i)`` and ``phi(l) = 1 / ((c l_max)^2 - l^2)`` (``c`` =
    :attr:`barrier_factor`, 1.1 in the thesis), eq. 45 is ``W = (S - a) / b``. The two
    settings below fix ``a, b`` (and ``c, d`` for the velocity) through two points: ``W`` at
    the neutral legs (point m of Figure 5) and ``W`` with one leg at ``l_max`` and the others
    neutral (points n1, n2), see :func:`motioncue.cueing.nmpc.weights.calibrate`.
    """

    mode: WeightMode = "predicted"
    """``"constant"``: the neutral weights always; ``"measured"``: eq. 45 at the measured legs,
    the same on every node (the thesis); ``"predicted"``: eq. 45 at the legs of the previous
    plan (shifted) on each node, so the damping starts before the limit is reached."""
    position_neutral: float = 1e-3
    """W_rp at the neutral legs [1/m^2]."""
    position_limit: float = 1.0
    """W_rp with one leg at l_max [1/m^2]."""
    velocity_neutral: float = 1e-3
    """W_vp at the neutral legs [1/(m/s)^2]."""
    velocity_limit: float = 0.5
    """W_vp with one leg at l_max [1/(m/s)^2]."""
    barrier_factor: float = 1.1
    """Factor c on l_max in eq. 45 [-] (> 1; 1.1 in the thesis)."""
    retraction: bool = True
    """Also raise the weights near l_min with the mirror term ``1 / (l^2 - (l_min / c)^2)``
    (eq. 45 alone lowers them when legs retract)."""
    floor: float = 0.1
    """Lower bound of each weight as a fraction of its neutral value [-]."""
    axis_factor: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Factor on both weights per IF axis (x, y, z) [-]: the cost weighs ``v_p`` and ``r_p``
    along axis ``i`` by ``axis_factor[i] * W`` (1 each: eq. 45 on every axis, the thesis). A
    surge factor below 1 lets the platform cue short surge forces by translation where the
    lateral drives' washout would hold it still."""

    def __post_init__(self):
        choice("adaptive.mode", self.mode, _WEIGHT_MODES)
        for name in ("position_neutral", "position_limit", "velocity_neutral", "velocity_limit"):
            _set(self, name, positive_float(f"adaptive.{name}", getattr(self, name)))
        if self.position_limit <= self.position_neutral:
            raise ConfigError("adaptive.position_limit", self.position_limit,
                              f"a weight > position_neutral = {self.position_neutral:g}")
        if self.velocity_limit <= self.velocity_neutral:
            raise ConfigError("adaptive.velocity_limit", self.velocity_limit,
                              f"a weight > velocity_neutral = {self.velocity_neutral:g}")
        c = positive_float("adaptive.barrier_factor", self.barrier_factor)
        if c <= 1.0:
            raise ConfigError("adaptive.barrier_factor", c, "a factor > 1")
        if not isinstance(self.retraction, bool):
            raise ConfigError("adaptive.retraction", self.retraction, "True or False")
        f = positive_float("adaptive.floor", self.floor)
        if f > 1.0:
            raise ConfigError("adaptive.floor", f, "a fraction in (0, 1]")
        _set(self, "axis_factor", _triple("adaptive.axis_factor", self.axis_factor, "-",
                                          allow_zero=False))


@dataclass(frozen=True)
class Constraints:
    """Constraints of the OCP (eq. 40-41, Table 3).

    ``None`` limits are taken from the thesis (Table 1 via
    :data:`motioncue.vestibular.TILT_RATE_LIMITS`) or the platform (leg range, leg speed,
    Table 3 accelerations from its reference data).
    """

    leg_margin: float = 0.01
    """Safety margin inside ``[leg_min, leg_max]`` for the planned legs [m]; less than the
    neutral legs' distance to either limit (checked with the platform)."""
    leg_velocity: bool = True
    """Also bound the leg speeds by the platform's ``leg_velocity_max`` (soft)."""
    leg_velocity_margin: float = 0.05
    """Margin below ``leg_velocity_max`` [m/s]."""
    tilt_rate: tuple[float, float, float] | None = None
    """Hard bounds on |tilt Euler rates| (roll, pitch, yaw) [rad/s]; None: Table 1."""
    rotation_excess: bool = True
    """Also bound the platform's total roll and pitch Euler rates minus the reference's
    (scaled vehicle) roll and pitch rates by the same limits (soft, exact L1 penalty), so the
    rotational part cannot tilt gravity faster than Table 1 either (see :mod:`.model`)."""
    rotation_ceiling: float | None = 0.85
    """Also bound the platform's total roll and pitch Euler rates to ``[min(-c limit,
    omega_ref), max(c limit, omega_ref)]``, ``c`` this factor of the Table 1 limits (soft,
    exact L1 penalty; None: off): while the vehicle's scaled rotation is below the canals'
    threshold the platform's is too, so tilting never makes a rotation the driver feels and
    the vehicle does not have (a spurious cue). Below 1 because the canals' response to a
    quick change of rate overshoots the rate by a few percent (the Table 1 limits equal the
    thresholds)."""
    yaw_ceiling: float | None = 0.85
    """Bound the platform's yaw Euler rate to ``[min(-c limit, omega_ref), max(c limit,
    omega_ref)]``, ``c`` this factor of the Table 1 yaw limit, ``omega_ref`` the scaled
    vehicle yaw rate (soft, exact L1 penalty; None: off): a yaw above the canals' threshold
    only in the vehicle's direction and no faster than it, so washing the yaw back, or
    rotating against a turn's after-effect, stays below the threshold."""
    perceived_yaw: float | None = 0.85
    """Bound the *perceived* yaw rate (the canal model's output) to ``[min(-c thr, r),
    max(c thr, r)]``, ``c`` this factor of the yaw threshold (Table A.3, 2.6 deg/s), ``r``
    the reference's perceived yaw rate at the node (soft, exact L1 penalty; None: off): the
    driver feels no yaw against the one the reference makes them feel, and none while it is
    below the threshold, including the after-effect of the platform's own yaw stopping at the
    end of its stroke, which a bound on the platform's rate cannot see. Below 1 for the same
    reason as :attr:`rotation_ceiling` (measured: at 1 the soft bound is ridden at the
    threshold and the cue time above it is not reduced)."""
    perceived_roll_pitch: float | None = None
    """The same band on the perceived roll and pitch rates (their thresholds 3.0 and 3.6 deg/s;
    None: off, the default). It removes nearly every wrong roll and pitch cue (the lap: 24 s
    to 0.01 s) for 1-3 % more surge and sway RMSE (docs/nmpc.md, "The perceived-rotation
    bands")."""
    attitude_limit: tuple[float, float] | None = (math.radians(10.0), math.radians(6.0))
    """Bound on the platform's total roll and pitch, ``|beta_rot + beta_tilt| <= limit``
    (roll, pitch) [rad] (None: off), kept by braking the total rate in the rate rows of
    :attr:`rotation_excess` / :attr:`rotation_ceiling` (soft like them; one of them must be
    on): towards the limit the rate is at most ``2/s (limit - |beta|)``. With the constant
    prediction the plan believes that today's force lasts and tilts for it as far as the legs
    allow (the built-in braking: 10.7 deg of pitch); when the force ends, the tilt can only be
    taken back at the Table 1 rate, and the driver feels it as a force the car does not have
    for as long as that takes. 6 deg of pitch is what the rate ceiling takes back in about
    2 s (0.85 of 3.6 deg/s) and the linear MPC's attitude bound; 10 deg of roll was the best
    measured compromise between the lap and drives with long corners (docs/nmpc.md, "A bound
    on the attitude")."""
    accel: tuple[float, float, float] | None = None
    """Bounds on |a_p| (surge, sway, heave) [m/s^2]; None: Table 3 (7.1, 7.1, 10)."""
    angular_accel: tuple[float, float, float] | None = None
    """Bounds on |Euler accelerations| (roll, pitch, yaw) [rad/s^2], applied to the tilt and
    rotational parts and to their sum; None: Table 3 (260, 260, 510 deg/s^2)."""
    slack_l1: float = 100.0
    """Exact (L1) penalty per sample on the slack of the soft leg constraints [1/m]."""
    slack_l2: float = 10.0
    """Quadratic penalty per sample on the same slacks [1/m^2] (keeps the QP strictly
    convex)."""

    def __post_init__(self):
        _set(self, "leg_margin", positive_float("constraints.leg_margin", self.leg_margin,
                                                unit="m", allow_zero=True))
        if not isinstance(self.leg_velocity, bool):
            raise ConfigError("constraints.leg_velocity", self.leg_velocity, "True or False")
        if not isinstance(self.rotation_excess, bool):
            raise ConfigError("constraints.rotation_excess", self.rotation_excess,
                              "True or False")
        for name in ("rotation_ceiling", "yaw_ceiling", "perceived_yaw", "perceived_roll_pitch"):
            value = getattr(self, name)
            if value is not None:
                c = positive_float(f"constraints.{name}", value)
                if c > 1.0:
                    raise ConfigError(f"constraints.{name}", value,
                                      "a factor in (0, 1] of the Table 1 limits, or None")
                _set(self, name, c)
        _set(self, "leg_velocity_margin", positive_float(
            "constraints.leg_velocity_margin", self.leg_velocity_margin, unit="m/s",
            allow_zero=True))
        if self.attitude_limit is not None:
            limit = _numbers("constraints.attitude_limit", self.attitude_limit, "rad", 2,
                             allow_zero=False)
            if max(limit) >= math.pi / 2:
                raise ConfigError("constraints.attitude_limit", self.attitude_limit,
                                  "a roll and a pitch bound below pi/2 [rad], or None")
            _set(self, "attitude_limit", limit)
            if not self.rotation_excess and self.rotation_ceiling is None:
                raise ConfigError("constraints.attitude_limit", self.attitude_limit,
                                  "None when constraints.rotation_excess is False and "
                                  "constraints.rotation_ceiling is None (it brakes their rows)")
        for name, unit in (("tilt_rate", "rad/s"), ("accel", "m/s^2"),
                           ("angular_accel", "rad/s^2")):
            if getattr(self, name) is not None:
                _set(self, name, _triple(f"constraints.{name}", getattr(self, name), unit,
                                         allow_zero=False))
        _set(self, "slack_l1", positive_float("constraints.slack_l1", self.slack_l1))
        _set(self, "slack_l2", positive_float("constraints.slack_l2", self.slack_l2,
                                              allow_zero=True))


@dataclass(frozen=True)
class Integrator:
    """Explicit Runge-Kutta integrator of every shooting interval (appendix D.1).

    Each interval of length ``h_k`` gets ``max(steps, ceil(h_k / max_step))`` steps, so
    coarse intervals of a graded grid stay accurate and stable (the Telban otolith has a
    62.5 rad/s pole: explicit midpoint is stable for ``h < 2/62.5 = 0.032 s``, RK4 for
    ``h < 0.0446 s``).
    """

    order: Literal[1, 2, 4] = 2
    """Stages of the ERK tableau: 1 Euler, 2 explicit midpoint (the thesis), 4 classic RK4."""
    steps: int = 2
    """Least number of steps per interval (the thesis: 2)."""
    max_step: float = 0.01
    """Longest integrator step [s]."""
    sensitivities: Literal["symbolic", "forward"] = "symbolic"
    """How the acados solver gets the shooting Jacobians. ``"symbolic"``: the ERK steps are
    written out as one discrete map per interval (interval length and step count as
    parameters) and CasADi differentiates it once, so the generated code exploits the sparsity
    of the chains and the linear vestibular part; ``"forward"``: acados' own ERK integrator
    with forward sensitivities (dense, nx + nu directions). Both integrate the same tableau
    with the same steps; the first is measured faster (``motioncue bench nmpc``). On a graded
    grid every interval then costs as many steps as the longest."""

    def __post_init__(self):
        if self.order not in _ERK_ORDERS:
            raise ConfigError("integrator.order", self.order, "1, 2 or 4")
        choice("integrator.sensitivities", self.sensitivities, ("symbolic", "forward"))
        positive_int("integrator.steps", self.steps)
        positive_float("integrator.max_step", self.max_step, unit="s")

    def steps_for(self, h: float) -> int:
        """Number of integrator steps on an interval of ``h`` seconds."""
        return max(self.steps, int(math.ceil(h / self.max_step - 1e-9)))


@dataclass(frozen=True)
class SolverOptions:
    """Options of the acados RTI solver and of the IPOPT reference (Table D.1 otherwise)."""

    qp_solver: QPSolver = "PARTIAL_CONDENSING_HPIPM"
    """QP solver (full condensing with qpOASES was slower and broke constraints in early measurements)."""
    hpipm_mode: HpipmMode = "SPEED"
    """HPIPM preset."""
    qp_cond_n: int | None = None
    """Horizon after partial condensing; None: ``max(1, N // 2)``, blocks of two intervals
    (:attr:`NMPCConfig.qp_cond_horizon`)."""
    qp_iter_max: int = 50
    """Iteration limit of the QP solver."""
    qp_tol: float | None = 1e-4
    """Tolerance of every QP residual (stationarity, equality, inequality, complementarity);
    None keeps the HPIPM mode's own."""
    qp_warm_start: QPWarmStart = QPWarmStart.PRIMAL
    """HPIPM warm start (:class:`~motioncue._acados.QPWarmStart`; the integers 0 cold, 1 primal,
    2 primal and dual, or the names, are converted)."""
    qp_ric_alg: RiccatiAlgorithm = RiccatiAlgorithm.SQUARE_ROOT
    """HPIPM Riccati recursion (:class:`~motioncue._acados.RiccatiAlgorithm`; 0 classical and
    1 square-root, or the names, are converted)."""
    levenberg_marquardt: float = 1e-4
    """Levenberg-Marquardt regularisation added to the Gauss-Newton Hessian (Table D.1)."""
    warm_start: WarmStart = "shift"
    """``"shift"``: shift the previous plan by one sample (D.7); ``"keep"``: reuse it as is."""
    correct_reference: bool = True
    """Apply the newest preview in the feedback phase through an exact gradient correction
    (Gauss-Newton: the Hessian does not depend on the reference); False: the preparation
    phase uses the previous preview shifted by one sample."""
    feedback: FeedbackMode = "advanced_step"
    """``"qp"``: the feedback phase solves the prepared QP at the measured state (RTI,
    appendix D.4). ``"advanced_step"``: the preparation phase also solves that QP, at the
    predicted state (plus the low-passed measured-minus-predicted state) and the shifted preview;
    the feedback phase adds the QP's tangential predictor for the rest of the state's and the
    preview's change, one back-solve through HPIPM's last factorization (advanced-step
    NMPC: Zavala & Biegler, Automatica 45, 2009; advanced-step RTI: Nurkanovic et al., IEEE
    CDC 2019). Exact while the active set stays; where the predicted input would take a leg
    past half of its planned margin the QP is solved at the measured state instead
    (``feedback_resolved`` in the diagnostics). acados only."""
    ipopt_tol: float = 1e-8
    """IPOPT convergence tolerance."""
    ipopt_max_iter: int = 500
    """IPOPT iteration limit."""
    compile_flags: str = "-O2"
    """C compiler flags for the generated acados code."""

    def __post_init__(self):
        choice("solver.qp_solver", self.qp_solver, _QP_SOLVERS)
        choice("solver.hpipm_mode", self.hpipm_mode, _HPIPM_MODES)
        if self.qp_cond_n is not None:
            positive_int("solver.qp_cond_n", self.qp_cond_n)
        positive_int("solver.qp_iter_max", self.qp_iter_max)
        if self.qp_tol is not None:
            positive_float("solver.qp_tol", self.qp_tol)
        object.__setattr__(self, "qp_ric_alg",
                           RiccatiAlgorithm.coerce("solver.qp_ric_alg", self.qp_ric_alg))
        object.__setattr__(self, "qp_warm_start",
                           QPWarmStart.coerce("solver.qp_warm_start", self.qp_warm_start))
        positive_float("solver.levenberg_marquardt", self.levenberg_marquardt, allow_zero=True)
        choice("solver.warm_start", self.warm_start, ("shift", "keep"))
        if not isinstance(self.correct_reference, bool):
            raise ConfigError("solver.correct_reference", self.correct_reference, "True or False")
        choice("solver.feedback", self.feedback, ("qp", "advanced_step"))
        positive_float("solver.ipopt_tol", self.ipopt_tol)
        positive_int("solver.ipopt_max_iter", self.ipopt_max_iter)
        if not isinstance(self.compile_flags, str):
            raise ConfigError("solver.compile_flags", self.compile_flags, "a string")


@dataclass(frozen=True)
class FallbackOptions:
    """What the controller does when the solver fails (status != success or NaN)."""

    max_failures: int = 3
    """Consecutive failures served from the shifted previous plan before returning to
    neutral."""
    return_bandwidth: float = 0.5
    """Natural frequency of the critically damped return to neutral [rad/s]."""

    def __post_init__(self):
        positive_int("fallback.max_failures", self.max_failures, minimum=0)
        positive_float("fallback.return_bandwidth", self.return_bandwidth, unit="rad/s")


def uniform_steps(n: int, dt: float) -> tuple[float, ...]:
    """``n`` shooting intervals of ``dt`` seconds."""
    positive_int("N", n)
    positive_float("dt", dt, unit="s")
    return (float(dt),) * n


def graded_steps(dt: float, n_fine: int, n_coarse: int, coarse: float) -> tuple[float, ...]:
    """``n_fine`` intervals of ``dt`` then ``n_coarse`` of ``coarse`` seconds.

    Examples
    --------
    >>> steps = graded_steps(0.01, 20, 36, 0.05)      # 0.2 s fine + 1.8 s coarse = 2 s
    >>> len(steps), round(sum(steps), 9)
    (56, 2.0)
    """
    positive_int("n_fine", n_fine, minimum=0)
    positive_int("n_coarse", n_coarse, minimum=0)
    positive_float("dt", dt, unit="s")
    positive_float("coarse", coarse, unit="s")
    if n_fine + n_coarse < 1:
        raise ConfigError("n_fine + n_coarse", n_fine + n_coarse, "at least one interval")
    return (float(dt),) * n_fine + (float(coarse),) * n_coarse


@dataclass(frozen=True)
class NMPCConfig:
    """Configuration of :class:`~motioncue.cueing.nmpc.NonlinearMPC`.

    Examples
    --------
    >>> cfg = NMPCConfig(dt=0.01, time_steps=uniform_steps(50, 0.01))
    >>> cfg.N, round(cfg.look_ahead, 9)
    (50, 0.5)
    """

    dt: float = 0.01
    """Sample time of the controller [s] (the thesis: 0.01)."""
    time_steps: tuple[float, ...] = field(default_factory=lambda: uniform_steps(50, 0.01))
    """Lengths of the shooting intervals [s] (the thesis: 50 x 0.01); a graded grid
    (:func:`graded_steps`) sees further at the same cost. The first interval should equal
    ``dt`` so node 1 is the next sample."""
    backend: Backend = "acados"
    """``"acados"``: real-time iteration; ``"ipopt"``: the converged reference (CasADi)."""
    legs: LegModel = "constraint"
    """Leg lengths as nonlinear path constraints ``h(x)`` or as states with eq. 28."""
    vestibular: str = "telban"
    """Vestibular parameter set of the model (tables A.1/A.2)."""
    vestibular_order: Literal["full", "reduced"] = "full"
    """``"full"``: eq. A.17/A.18 as published (12 states with Telban's set); ``"reduced"``:
    without the canal adaptation and the otolith's fast pole (6 states), a smaller QP. With
    Telban's set the reduced canal is within 4% of the full one over 0.05-5 Hz and the
    reduced otolith within 10% over 0.05-1 Hz (its dropped 10 Hz pole is 50% at 5 Hz); with
    Reid's and Ormsby's sets the dropped poles lie in the band (errors above 100% at 1 Hz), so
    use "full" with them."""
    tilt_axes: Literal["roll_pitch", "roll_pitch_yaw"] = "roll_pitch"
    """Axes with a tilt part (eq. 30-33): roll and pitch, the two that tilt coordination can
    use; ``"roll_pitch_yaw"`` adds the thesis' yaw tilt, which gravity does not see (A.4) and
    which costs two states and an input (see :mod:`.model`)."""
    g: float = 9.81
    """Gravity [m/s^2]."""
    weights: CostWeights = field(default_factory=CostWeights)
    """Constant cost weights."""
    adaptive: AdaptiveWeights = field(default_factory=AdaptiveWeights)
    """Adaptive weights on r_p and v_p."""
    constraints: Constraints = field(default_factory=Constraints)
    """Constraints."""
    integrator: Integrator = field(default_factory=Integrator)
    """Integrator of the shooting intervals."""
    solver: SolverOptions = field(default_factory=SolverOptions)
    """Solver options."""
    fallback: FallbackOptions = field(default_factory=FallbackOptions)
    """Failure handling."""

    def __post_init__(self):
        dt = positive_float("dt", self.dt, unit="s")
        try:
            steps = tuple(float(s) for s in self.time_steps)
        except (TypeError, ValueError):
            raise ConfigError("time_steps", self.time_steps,
                              "a sequence of interval lengths [s]") from None
        if not steps:
            raise ConfigError("time_steps", self.time_steps, "at least one interval")
        if len(steps) > MAX_HORIZON_STEPS:
            raise ConfigError("time_steps", f"{len(steps)} intervals",
                              f"at most {MAX_HORIZON_STEPS} ({MAX_HORIZON_WHY})")
        for s in steps:
            positive_float("time_steps", s, unit="s")
        if steps[0] < dt * (1 - 1e-9):
            raise ConfigError("time_steps", steps[0], f"a first interval >= dt = {dt:g} [s]")
        _set(self, "time_steps", steps)
        choice("backend", self.backend, _BACKENDS)
        choice("legs", self.legs, _LEG_MODELS)
        choice("vestibular", self.vestibular, ("telban", "reid", "ormsby"))
        choice("vestibular_order", self.vestibular_order, ("full", "reduced"))
        choice("tilt_axes", self.tilt_axes, ("roll_pitch", "roll_pitch_yaw"))
        positive_float("g", self.g, unit="m/s^2")
        for name, kind in (("weights", CostWeights), ("adaptive", AdaptiveWeights),
                           ("constraints", Constraints), ("integrator", Integrator),
                           ("solver", SolverOptions), ("fallback", FallbackOptions)):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(name, getattr(self, name), f"a {kind.__name__}")
        if self.solver.qp_cond_n is not None and self.solver.qp_cond_n > len(steps):
            raise ConfigError("solver.qp_cond_n", self.solver.qp_cond_n,
                              f"at most the number of intervals N = {len(steps)}")

    @property
    def N(self) -> int:
        """Number of shooting intervals."""
        return len(self.time_steps)

    @property
    def look_ahead(self) -> float:
        """Length of the horizon [s]."""
        return float(sum(self.time_steps))

    @property
    def qp_cond_horizon(self) -> int:
        """The QP's horizon after partial condensing: ``solver.qp_cond_n``, or blocks of two
        intervals (``N // 2``). Measured on the slalom (docs/nmpc.md "What it costs"): at
        N = 50 blocks of two are 5.5 % faster than blocks of five (``N // 5``, the rule until
        2026-12-18; both timed in turns in one process; 13 % in back-to-back processes) and
        12 % faster than no condensing; at the graded N = 41 of ``make("nmpc")`` 8 % and 11 %
        (back-to-back processes). HPIPM's Riccati recursion costs about
        ``(nx + nu_block)^3`` per block, and two intervals' inputs (2 x 8) are few against the
        ~28 states, while five (40) are not."""
        n = self.solver.qp_cond_n
        return int(n) if n is not None else max(1, self.N // 2)

    def replace(self, **changes) -> "NMPCConfig":
        """A copy with ``changes`` applied (``dataclasses.replace``)."""
        return replace(self, **changes)

    def solver_key(self) -> dict:
        """Everything that changes the generated solver code.

        The adaptive weights reach the solver as run-time parameters (all but their
        per-axis factor, which is in the weight matrix), and the fallback options and the
        feedback mode live in Python (the library has both feedback functions), so none is
        part of the key: changing them reuses a built solver.
        """
        data = asdict(self)
        for name in ("fallback", "backend", "adaptive"):
            data.pop(name)
        data["axis_factor"] = list(self.adaptive.axis_factor)
        data["solver"].pop("feedback")
        data["solver"]["qp_cond_n"] = self.qp_cond_horizon   # the resolved rule, not None
        return data

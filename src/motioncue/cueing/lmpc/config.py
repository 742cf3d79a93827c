"""Configuration of the linear MPC (thesis C.2): cost weights, bounds, horizon and QP solver.

:class:`LinearMPCConfig` holds every setting of :class:`~motioncue.cueing.lmpc.LinearMPC`;
:class:`LinearMPCWeights` the diagonal cost weights. Both are frozen and validated: a bad value
raises :class:`~motioncue.errors.ConfigError` naming the field (``lmpc.<field>``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..._validate import choice, finite_array, horizon_steps, positive_float, positive_int
from ...errors import ConfigError
from .eyebox import (DEFAULT_ANGLE_LOWER, DEFAULT_ANGLE_UPPER, DEFAULT_MARGIN, DEFAULT_MAX_EXTENT,
                     DEFAULT_RATE_LIMITS, AttitudeBounds, EyeBox)
from .qp import block_lengths

__all__ = ["LinearMPCWeights", "LinearMPCConfig", "SOLVERS", "OUTPUTS"]

Solver = Literal["acados", "qpoases", "daqp"]
SOLVERS: tuple[str, ...] = ("acados", "qpoases", "daqp")
_ACADOS_QP = ("PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM", "FULL_CONDENSING_QPOASES")
#: Output names in C.34 order; the cost vector z appends the input acceleration (3 rows).
OUTPUTS = ("f_hat", "omega_hat", "angle", "velocity", "position", "angular_rate")
_CONSTRAINED = ("angle", "velocity", "position")


def _triple(name: str, value, unit: str, positive: bool = True) -> tuple[float, float, float]:
    arr = finite_array(name, value, (3,), unit=unit)
    if positive and np.any(arr < 0):
        raise ConfigError(name, tuple(arr.tolist()), f"three values >= 0 [{unit}]")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class LinearMPCWeights:
    """Diagonal weights of the squared errors (x, y, z or roll, pitch, yaw per field)."""

    f_hat: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """Perceived specific-force error [(m/s^2)^-2]."""
    omega_hat: tuple[float, float, float] = (10.0, 10.0, 10.0)
    """Perceived angular-velocity error [(rad/s)^-2]."""
    angle: tuple[float, float, float] = (0.1, 0.1, 0.5)
    """Platform attitude (washout to 0) [rad^-2]."""
    velocity: tuple[float, float, float] = (0.5, 0.5, 0.5)
    """Eye-point velocity (washout) [(m/s)^-2]."""
    position: tuple[float, float, float] = (2.0, 2.0, 2.0)
    """Eye-point displacement (washout) [m^-2]."""
    angular_rate: tuple[float, float, float] = (0.1, 0.1, 0.1)
    """Angular rate input alpha_dot [(rad/s)^-2]; > 0 keeps the QP strictly convex."""
    acceleration: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
    """Eye-point acceleration input [(m/s^2)^-2]; > 0 keeps the QP strictly convex."""
    terminal: float = 1.0
    """Factor on all weights at the terminal sample N [-]."""

    def __post_init__(self):
        for name in ("f_hat", "omega_hat", "angle", "velocity", "position", "angular_rate",
                     "acceleration"):
            object.__setattr__(self, name, _triple(f"weights.{name}", getattr(self, name), "-"))
        for name in ("angular_rate", "acceleration"):
            if min(getattr(self, name)) <= 0:
                raise ConfigError(f"weights.{name}", getattr(self, name), "three values > 0")
        object.__setattr__(self, "terminal", positive_float("weights.terminal", self.terminal,
                                                            allow_zero=True))

    def diagonal(self) -> np.ndarray:
        """Weights of the cost vector ``z`` (21,) in the order of C.34, then acceleration."""
        return np.concatenate([getattr(self, n) for n in (*OUTPUTS, "acceleration")])


@dataclass(frozen=True)
class LinearMPCConfig:
    """Settings of :class:`LinearMPC` (defaults: thesis C.2 with N = 50, Ts = 0.01 s)."""

    dt: float = 0.01
    """Sample time Ts [s]."""
    horizon_steps: int = 50
    """Prediction horizon N [samples]."""
    weights: LinearMPCWeights = field(default_factory=LinearMPCWeights)
    """Cost weights."""
    vestibular: str = "telban"
    """Vestibular parameter set (tables A.1/A.2)."""
    tilt_rate_limit: tuple[float, float] = DEFAULT_RATE_LIMITS[:2]
    """Roll and pitch rate bounds [rad/s] (Table 1: 3.0 and 3.6 deg/s)."""
    yaw_rate_limit: float = DEFAULT_RATE_LIMITS[2]
    """Yaw rate bound [rad/s] (a platform choice, not a perception threshold)."""
    angle_lower: tuple[float, float, float] = DEFAULT_ANGLE_LOWER
    """Smallest roll, pitch, yaw the MPC may command [rad]; the eye box holds for all of them."""
    angle_upper: tuple[float, float, float] = DEFAULT_ANGLE_UPPER
    """Largest roll, pitch, yaw [rad]."""
    acceleration_limit: tuple[float, float, float] | None = None
    """Eye-point acceleration bound [m/s^2]; None: the platform's datasheet figures (Table 3)
    or its leg acceleration limit."""
    box_margin: float = DEFAULT_MARGIN
    """Distance the eye box keeps from both leg limits [m]."""
    box_max_extent: tuple[float, float, float] = DEFAULT_MAX_EXTENT
    """Cap on each face of the eye box [m]: heave is capped to leave room for surge and sway."""
    eye_box: EyeBox | None = None
    """A precomputed box (overrides the computation from the platform)."""
    blocking: tuple[tuple[int, ...], ...] | None = None
    """Input blocking matrix T (N x N', 0/1, one 1 per row, contiguous blocks), or None."""
    solver: Solver = "acados"
    """QP solver: ``"acados"`` (HPIPM, structured) or a condensed QP via CasADi."""
    qp_tol: float = 1e-8
    """QP solver tolerance [-]."""
    qp_max_iter: int = 100
    """QP solver iteration limit."""
    hpipm_mode: Literal["SPEED_ABS", "SPEED", "BALANCE", "ROBUST"] = "BALANCE"
    """HPIPM mode (acados)."""
    acados_qp_solver: str = "PARTIAL_CONDENSING_HPIPM"
    """QP solver inside acados (one of :data:`_ACADOS_QP`)."""
    qp_cond_N: int | None = 10
    """acados partial condensing: stages after condensing (None: no condensing)."""
    decouple: bool = True
    """Solve the independent pitch-surge, roll-sway, heave and yaw sub-QPs separately (the
    same optimum, :func:`split_qp`); False solves the one coupled QP."""

    def __post_init__(self):
        positive_float("lmpc.dt", self.dt, unit="s")
        horizon_steps("lmpc.horizon_steps", self.horizon_steps, minimum=2)
        if not isinstance(self.weights, LinearMPCWeights):
            raise ConfigError("lmpc.weights", self.weights, "a LinearMPCWeights")
        choice("lmpc.vestibular", self.vestibular, ("telban", "reid", "ormsby"))
        rates = finite_array("lmpc.tilt_rate_limit", self.tilt_rate_limit, (2,), unit="rad/s")
        if np.any(rates <= 0):
            raise ConfigError("lmpc.tilt_rate_limit", self.tilt_rate_limit, "two values > 0")
        positive_float("lmpc.yaw_rate_limit", self.yaw_rate_limit, unit="rad/s")
        AttitudeBounds(self.angle_lower, self.angle_upper)
        if self.acceleration_limit is not None:
            acc = finite_array("lmpc.acceleration_limit", self.acceleration_limit, (3,))
            if np.any(acc <= 0):
                raise ConfigError("lmpc.acceleration_limit", self.acceleration_limit, "> 0")
        positive_float("lmpc.box_margin", self.box_margin, unit="m", allow_zero=True)
        ext = finite_array("lmpc.box_max_extent", self.box_max_extent, (3,), unit="m")
        if np.any(ext <= 0):
            raise ConfigError("lmpc.box_max_extent", self.box_max_extent, "three values > 0")
        if self.eye_box is not None and not isinstance(self.eye_box, EyeBox):
            raise ConfigError("lmpc.eye_box", self.eye_box, "an EyeBox or None")
        if self.blocking is not None:
            block_lengths(self.blocking, self.horizon_steps)
        choice("lmpc.solver", self.solver, SOLVERS)
        positive_float("lmpc.qp_tol", self.qp_tol)
        positive_int("lmpc.qp_max_iter", self.qp_max_iter)
        choice("lmpc.hpipm_mode", self.hpipm_mode, ("SPEED_ABS", "SPEED", "BALANCE", "ROBUST"))
        choice("lmpc.acados_qp_solver", self.acados_qp_solver, _ACADOS_QP)
        if self.qp_cond_N is not None:
            positive_int("lmpc.qp_cond_N", self.qp_cond_N)
        if not isinstance(self.decouple, bool):
            raise ConfigError("lmpc.decouple", self.decouple, "True or False")

    @property
    def attitude(self) -> AttitudeBounds:
        return AttitudeBounds(self.angle_lower, self.angle_upper)

    @property
    def rate_limits(self) -> np.ndarray:
        """Roll, pitch, yaw rate bounds [rad/s]."""
        return np.array([*self.tilt_rate_limit, self.yaw_rate_limit])

"""Fit a washout filter to a platform: the largest gain that keeps every leg in its range.

The washout filters are feed-forward, so their motion on a scenario does not depend on the
platform: :func:`tune` runs the MCA open loop over the scenario's scaled inputs, computes the
leg lengths of the pose trajectory by inverse kinematics (``platform.leg_lengths``) and finds,
by a bracketing search (false position with a bisection-like safeguard, to ``rtol`` = 1 %),
the config's ``gain`` at which the worst leg excursion just fits in
``[leg_min + margin, leg_max - margin]``. The gain multiplies the translational and rotational
channels of the classical filter (its tilt channel is bounded by the tilt-rate limit and
``max_tilt`` instead) and the whole input of the optimal and adaptive filters.

The scenario inputs are scaled with :func:`motioncue.reference.scale_signals` (eq. B.3):
``f_s = K (f - f_rest) + f_rest`` with ``f_rest = (0, 0, -g)`` and ``omega_s = K omega``.

Fitting more than the gain (the classical washout's break frequencies, the mode weights), in
closed loop with the emulator, is the ``motioncue tune`` machinery's job
(:func:`motioncue.tune.fit.fit_classical`, :func:`motioncue.tune.fit.fit_to_drive`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..._validate import positive_float
from ...errors import ConfigError
from ...protocol import CueingInput, neutral_state

__all__ = ["TuningReport", "tune", "run_open_loop", "leg_usage", "build"]


@dataclass(frozen=True)
class TuningReport:
    """What :func:`tune` found."""

    gain: float
    """Tuned overall gain (the config's ``gain`` field) [-]."""
    multiplier: float
    """Tuned gain over the starting config's gain [-] (NaN if that was 0)."""
    worst_leg: int
    """Index (0-5) of the leg closest to its limits at the tuned gain."""
    worst_leg_min: float
    """Shortest length of that leg over the scenario [m]."""
    worst_leg_max: float
    """Longest length of that leg over the scenario [m]."""
    worst_time: float
    """Time of that leg's worst excursion [s]."""
    usage: float
    """Worst excursion from neutral as a fraction of the room to the margin-reduced limit
    (<= 1 fits) [-]."""
    limits: tuple[float, float]
    """``(leg_min + margin, leg_max - margin)`` [m]."""
    leg_rate_max: float
    """Largest leg speed on the tuned trajectory (finite differences, for information) [m/s]."""
    evaluations: int
    """Number of open-loop runs."""
    converged: bool
    """True when the bracket is within ``rtol`` or ``max_gain`` fits; False when
    ``max_evaluations`` ran out first."""
    scenario: str
    """Scenario name (or ``"custom"``)."""
    reference_scale: float
    """Upstream scaling K used for the inputs [-]."""
    scaling: str
    """How the inputs were scaled."""
    gain_scope: str
    """What the tuned gain multiplies."""

    def summary(self) -> str:
        """One line for logs and reports."""
        return (f"{self.scenario}: gain {self.gain:.4g} (x{self.multiplier:.3g}), worst leg "
                f"{self.worst_leg + 1} in [{self.worst_leg_min:.4f}, {self.worst_leg_max:.4f}] m "
                f"at t = {self.worst_time:.2f} s, usage {self.usage:.3f} of "
                f"[{self.limits[0]:.4f}, {self.limits[1]:.4f}] m, {self.evaluations} runs")


_SCALING_NOTE = ("motioncue.reference.scale_signals: f_s = K (f - f_rest) + f_rest, "
                 "f_rest = (0, 0, -g); omega_s = K omega (eq. B.3)")


def _scaled_inputs(f, omega, scale: float):
    """Scale the non-gravity specific force and the angular velocity by ``scale`` (eq. B.3)."""
    from ...reference import scale_signals

    return scale_signals(f, omega, scale)


def _gain_scope(config) -> str:
    from .classical import ClassicalConfig

    if isinstance(config, ClassicalConfig):
        return ("translational and rotational channels (the tilt channel is bounded by its rate "
                "limit and max_tilt, not scaled)")
    return "the input of every mode (specific force and angular velocity)"


def build(config):
    """The MCA of a washout config (classical, optimal or adaptive)."""
    from .adaptive import AdaptiveConfig, AdaptiveWashout
    from .classical import ClassicalConfig, ClassicalWashout
    from .optimal import OptimalConfig, OptimalWashout

    for kind, cls in ((ClassicalConfig, ClassicalWashout), (OptimalConfig, OptimalWashout),
                      (AdaptiveConfig, AdaptiveWashout)):
        if isinstance(config, kind):
            return cls(config)
    raise ConfigError("mca_config", config, "a ClassicalConfig, OptimalConfig or AdaptiveConfig")


def run_open_loop(config, f, omega, t0: float = 0.0) -> np.ndarray:
    """Poses (n, 6) the MCA of ``config`` commands for inputs ``f``, ``omega`` (n, 3) at its dt.

    The platform state passed to ``step`` stays neutral: the washout filters do not use it.
    MCAs with a ``simulate(f, omega)`` method (the classical and optimal washout: the same
    numbers as step by step, faster) use it.
    """
    mca = build(config)
    state = neutral_state(np.zeros(6))
    mca.reset(state)
    if hasattr(mca, "simulate"):
        return mca.simulate(f, omega)[0]
    zeros = np.zeros(6)
    poses = np.empty((len(f), 6))
    dt = mca.dt
    for k in range(len(f)):
        poses[k] = mca.step(CueingInput(t0 + k * dt, f[k], omega[k], zeros), state).pose
    return poses


def leg_usage(platform, poses, margin: float = 0.0):
    """Leg lengths (n, 6) and usage (n, 6): excursion from neutral over the room to the limit.

    Usage is ``(L - L0) / (leg_max - margin - L0)`` when extending and
    ``(L0 - L) / (L0 - leg_min - margin)`` when retracting; ``<= 1`` means within the limits.
    """
    legs = np.asarray(platform.leg_lengths(poses), dtype=float)
    lo = platform.limits.leg_min + margin
    hi = platform.limits.leg_max - margin
    neutral = np.asarray(platform.neutral_legs, dtype=float)
    if not np.all((lo < neutral) & (neutral < hi)):
        raise ConfigError("margin", margin, "a margin that leaves the neutral legs inside "
                          f"[leg_min + margin, leg_max - margin] = [{lo}, {hi}] m")
    ext = (legs - neutral) / (hi - neutral)
    ret = (neutral - legs) / (neutral - lo)
    return legs, np.maximum(ext, ret)


def _scenario(scenario):
    """A :class:`~motioncue.scenarios.Scenario` from a scenario, a name or an object with
    ``t``, ``f`` and ``omega`` (validated by the Scenario)."""
    from ...scenarios import Scenario, get

    if isinstance(scenario, str):
        return get(scenario)
    if isinstance(scenario, Scenario):
        return scenario
    try:
        return Scenario(name=str(getattr(scenario, "name", "custom")), t=scenario.t,
                        f=scenario.f, omega=scenario.omega)
    except AttributeError:
        raise ConfigError("scenario", scenario, "a Scenario with t, f (n, 3) and omega (n, 3), "
                          "or a scenario name") from None


def _scenario_arrays(scenario, dt: float):
    """``(name, t, f, omega)`` of a scenario (see :func:`_scenario`) on the grid ``dt``
    (:meth:`motioncue.scenarios.Scenario.resample` when the scenario's own grid differs)."""
    scenario = _scenario(scenario)
    if not math.isclose(scenario.dt, dt, rel_tol=1e-6):
        scenario = scenario.resample(dt)
    return scenario.name, np.asarray(scenario.t), np.asarray(scenario.f), np.asarray(scenario.omega)


def tune(mca_config, platform, scenario, reference_scale: float = 0.5, margin: float = 0.005,
         *, rtol: float = 0.01, max_gain: float = 16.0, max_evaluations: int = 40,
         dynamic_limits: bool = True):
    """Largest overall gain of ``mca_config`` whose open-loop motion keeps every leg in range.

    With ``dynamic_limits`` the legs' speed (finite differences of the open-loop leg lengths)
    must also stay within ``platform.limits.leg_velocity_max``: a trajectory that fits the
    stroke but not the actuators' speed is distorted by the motion system's saturation, which
    is worse than a smaller gain.

    Parameters
    ----------
    mca_config : ClassicalConfig, OptimalConfig or AdaptiveConfig
        Starting config; its ``gain`` field is what is tuned (everything else is kept).
    platform : StewartPlatform
        Provides ``leg_lengths(poses)``, ``neutral_legs`` and ``limits.leg_min/leg_max``.
    scenario : Scenario or str
        Object with ``t`` (n,), ``f`` (n, 3) and ``omega`` (n, 3) at the eye point, vehicle
        frame, unscaled; or a name for ``motioncue.scenarios.get``. Resampled to the config's dt
        if needed.
    reference_scale : float
        Upstream scaling K of the non-gravity specific force and angular velocity [-].
    margin : float
        Distance kept from each leg limit [m].
    rtol : float
        Relative width of the final bracket [-] (0.01: the gain is within 1 % of the largest
        feasible one).
    max_gain : float
        Upper bound of the search [-].
    max_evaluations : int
        Cap on open-loop runs.
    dynamic_limits : bool
        Also respect the leg speed limit.

    Returns
    -------
    config, report : same type as ``mca_config``, TuningReport
        The config with the tuned ``gain`` (the largest feasible one found) and the report.
    """
    if not hasattr(mca_config, "gain") or not dataclasses.is_dataclass(mca_config):
        raise ConfigError("mca_config", mca_config, "a washout config with a gain field")
    reference_scale = positive_float("reference_scale", reference_scale)
    margin = positive_float("margin", margin, unit="m", allow_zero=True)
    rtol = positive_float("rtol", rtol)
    max_gain = positive_float("max_gain", max_gain)
    name, t, f, omega = _scenario_arrays(scenario, mca_config.dt)
    f_s, w_s = _scaled_inputs(f, omega, reference_scale)
    evaluations = 0

    def usage_at(gain):
        nonlocal evaluations
        evaluations += 1
        poses = run_open_loop(dataclasses.replace(mca_config, gain=gain), f_s, w_s, t[0])
        legs, usage = leg_usage(platform, poses, margin)
        worst = float(usage.max())
        if dynamic_limits and len(legs) > 2:
            dt = mca_config.dt
            # speed only: the tilt-rate limiter's corners are acceleration impulses that do not
            # scale with the gain and that the servo absorbs in a sample or two
            speed = np.abs(np.diff(legs, axis=0)).max() / dt
            worst = max(worst, speed / platform.limits.leg_velocity_max)
        return worst, (poses, legs, usage)

    # Bracketing search on h(g) = usage(g) - 1 (fits iff h <= 0): lo is the largest gain found
    # to fit (g = 0, the neutral platform, always fits: h = -1), hi the smallest found not to.
    # The worst usage grows almost in proportion to the gain, so false position (regula falsi)
    # aimed just below the boundary needs few runs; each step is kept inside the bracket
    # (bisection-like safeguard), and once lo is within rtol/2 of the boundary a probe at
    # lo (1 + 0.9 rtol) closes the bracket.
    lo, h_lo, hi, h_hi, best = 0.0, -1.0, None, None, None
    gain = min(mca_config.gain if mca_config.gain > 0 else 1.0, max_gain)
    converged = False
    while evaluations < max_evaluations:
        u, run = usage_at(gain)
        if u <= 1.0:
            lo, h_lo, best = gain, u - 1.0, run
        else:
            hi, h_hi = gain, u - 1.0
        if hi is None and lo >= max_gain:
            converged = True
            break
        if hi is not None and lo > 0 and hi - lo <= rtol * lo:
            converged = True
            break
        target = -0.25 * rtol
        if lo > 0 and h_lo >= -0.5 * rtol and (hi is None or lo * (1 + 0.9 * rtol) < hi):
            gain = min(lo * (1.0 + 0.9 * rtol), max_gain)  # close the bracket from above
        elif hi is None:  # extrapolate the proportional model towards the target, <= 4x
            gain = min(max_gain, lo * min(4.0, max(1.0 + rtol, (1.0 + target) / (1.0 + h_lo))))
        else:
            gain = lo + (target - h_lo) * (hi - lo) / (h_hi - h_lo)
            width = hi - lo
            gain = min(max(gain, lo + 0.05 * width), hi - 0.05 * width)
    if best is None:  # not even a small gain was found to fit: report the neutral run
        lo = 0.0
        _, best = usage_at(0.0)
    poses, legs, usage = best
    k, leg = np.unravel_index(int(np.argmax(usage)), usage.shape)
    dt = mca_config.dt
    rates = np.abs(np.diff(legs, axis=0)) / dt if len(legs) > 1 else np.zeros((1, 6))
    tuned = dataclasses.replace(mca_config, gain=float(lo))
    report = TuningReport(
        gain=float(lo), multiplier=float(lo / mca_config.gain) if mca_config.gain > 0 else float("nan"),
        worst_leg=int(leg), worst_leg_min=float(legs[:, leg].min()),
        worst_leg_max=float(legs[:, leg].max()), worst_time=float(t[k]),
        usage=float(usage.max()),
        limits=(platform.limits.leg_min + margin, platform.limits.leg_max - margin),
        leg_rate_max=float(rates.max()), evaluations=evaluations, converged=converged,
        scenario=name, reference_scale=reference_scale, scaling=_SCALING_NOTE,
        gain_scope=_gain_scope(mca_config))
    return tuned, report

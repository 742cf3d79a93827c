"""Adaptive washout filter (thesis B.3; Parrish et al. 1975, Reid & Nahon 1985, Telban 2005).

Per decoupled mode (pitch-surge, roll-sway, heave, yaw) the nonlinear filter of eq. B.41,

    a_s = lambda u - d v_s - e x_s            (translation, u = demanded specific force)
    w_r = delta w_v - k_r theta_r             (rotation, w_r = d theta_r / dt)

has two adaptive parameters, ``lambda`` (translational gain) and ``delta`` (rotational gain),
moved by the steepest-descent law of eq. B.43 on the instantaneous cost of eq. B.42,

    J = 1/2 [Q_a (f_v - f_s)^2 + Q_r (w_v - w_s)^2 + Q_v v_s^2 + Q_d x_s^2 + Q_t theta_r^2]
    lambda' = -K_lambda dJ/dlambda + K_ilambda (lambda_0 - lambda),  likewise delta,

and projected onto documented bounds ``[min, max]`` after every step, so neither can diverge.

Three choices of ours, each documented where it is made:

* tilt coordination: B.41 as printed integrates the vehicle acceleration into a tilt rate
  (``theta_s' = gamma x_v'' + ...``), which tilts without bound under a sustained
  acceleration. Here the tilt follows the exact coordination angle of the car's specific force
  (``f_x = g sin(theta)``, ``f_y = -g cos(theta) sin(phi)``) through a first-order lag of
  bandwidth ``tilt_bandwidth``, rate-limited at the tilt thresholds; the translational filter
  gets only what the tilt does not yet give, ``u = f_v - f_tilt`` (Reid & Nahon's
  coordination: the translation carries the onset, the tilt the sustained part);
* the rotational washout ``k_r`` (0 gives B.41 exactly) returns the angle to neutral, and the
  optional ``Q_t theta_r^2`` term lets the adaptation see the angle;
* the gradient uses the sensitivities ``dx_s/dlambda`` (the translational filter driven by
  ``u``) and ``dtheta_r/ddelta`` (the rotational filter driven by ``w_v``), computed by the same
  linear filters (MIT rule: the parameters are frozen for the sensitivity).

The linear parts run as :class:`motioncue.lti.DiscreteLTI` (the translational filter is LTI
from its input ``lambda u``, the rotational one from ``delta w_v``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ... import frames
from ..._validate import positive_float
from ...errors import ConfigError, InputDataError
from ...lti import DiscreteLTI, Method
from ...protocol import CueingInput, PlatformCommand, PlatformState
from .blocks import (bind, block_diag_ss as _block_diag_ss, check_sampling, clip as _clip,
                     default_tilt_rate_limits, highpass_den, per_axis, simo_ss,
                     tilt_target as _tilt_target)

__all__ = ["AdaptiveModeParams", "AdaptiveConfig", "AdaptiveWashout", "MODES"]

_G = frames.GRAVITY
_G_VEC = frames.gravity_vector()
#: Mode name -> (translational axis or None, rotational axis or None).
MODES: dict[str, tuple[int | None, int | None]] = {
    "pitch_surge": (0, 1),
    "roll_sway": (1, 0),
    "heave": (2, None),
    "yaw": (None, 2),
}


@dataclass(frozen=True)
class AdaptiveModeParams:
    """Filter, cost and adaptation parameters of one mode (eq. B.41-B.43).

    Fields of a part the mode lacks (translation for yaw, rotation for heave) are ignored but
    validated.
    """

    hp_frequency: float
    """Translational break frequency ``sqrt(e)`` [rad/s] of ``a = lambda u - d v - e x``."""
    hp_damping: float
    """Translational damping ``d / (2 sqrt(e))`` [-]."""
    rot_washout: float
    """Rotational washout ``k_r`` [1/s], >= 0 (0: B.41 as printed, no return to neutral)."""
    tilt_bandwidth: float
    """Bandwidth of the tilt's first-order lag towards the coordination angle [rad/s]."""
    q_specific_force: float
    """``Q_a``: weight on the specific-force error [1/(m/s^2)^2]."""
    q_angular_velocity: float
    """``Q_r``: weight on the angular-velocity error [1/(rad/s)^2]."""
    q_velocity: float
    """``Q_v``: weight on the platform velocity [1/(m/s)^2]."""
    q_position: float
    """``Q_d``: weight on the platform position [1/m^2]."""
    q_angle: float
    """``Q_t``: weight on the rotational angle [1/rad^2] (our addition, 0 gives B.42)."""
    k_lambda: float
    """``K_lambda``: steepest-descent rate of lambda [s^-1 per unit of dJ/dlambda]."""
    k_lambda_return: float
    """``K_ilambda``: pull of lambda back to ``lambda_0`` [1/s]."""
    k_delta: float
    """``K_delta``: steepest-descent rate of delta."""
    k_delta_return: float
    """``K_idelta``: pull of delta back to ``delta_0`` [1/s]."""
    lambda_0: float
    """Nominal translational gain [-]."""
    lambda_min: float
    """Lower bound of lambda [-] (projection)."""
    lambda_max: float
    """Upper bound of lambda [-] (projection)."""
    delta_0: float
    """Nominal rotational gain [-]."""
    delta_min: float
    """Lower bound of delta [-]."""
    delta_max: float
    """Upper bound of delta [-]."""

    def __post_init__(self):
        own = "AdaptiveModeParams"
        for name in ("hp_frequency", "hp_damping", "tilt_bandwidth"):
            object.__setattr__(self, name, positive_float(f"{own}.{name}", getattr(self, name)))
        for name in ("rot_washout", "q_specific_force", "q_angular_velocity", "q_velocity",
                     "q_position", "q_angle", "k_lambda", "k_lambda_return", "k_delta",
                     "k_delta_return", "lambda_0", "lambda_min", "lambda_max", "delta_0",
                     "delta_min", "delta_max"):
            object.__setattr__(self, name, positive_float(f"{own}.{name}", getattr(self, name),
                                                          allow_zero=True))
        for p in ("lambda", "delta"):
            lo, nom, hi = (getattr(self, f"{p}_{s}") for s in ("min", "0", "max"))
            if not lo <= nom <= hi:
                raise ConfigError(f"{own}.{p}_0", nom, f"{p}_min <= {p}_0 <= {p}_max "
                                  f"(bounds [{lo}, {hi}])")


@dataclass(frozen=True)
class AdaptiveConfig:
    """Parameters of :class:`AdaptiveWashout`. Presets: :meth:`preset` (``"davsi"``)."""

    pitch_surge: AdaptiveModeParams
    """Surge translation with pitch."""
    roll_sway: AdaptiveModeParams
    """Sway translation with roll."""
    heave: AdaptiveModeParams
    """Heave translation (its rotational and tilt fields are ignored)."""
    yaw: AdaptiveModeParams
    """Yaw rotation (its translational and tilt fields are ignored)."""
    tilt_rate_limit: tuple[float, float] | None = None
    """Largest tilt rate (x -> pitch, y -> roll) [rad/s]; None: vestibular.TILT_RATE_LIMITS."""
    max_tilt: tuple[float, float] = (math.radians(20.0), math.radians(20.0))
    """Largest tilt angle (x -> pitch, y -> roll) [rad]."""
    gain: float = 1.0
    """Input gain on all modes [-] (set by :func:`motioncue.cueing.washout.tuning.tune`)."""
    dt: float = 0.01
    """Sample time [s]."""
    method: Method = "tustin"
    """Discretisation of the linear parts."""
    name: str = "adaptive"
    """Name used in results."""

    def __post_init__(self):
        own = "AdaptiveConfig"
        for mode in MODES:
            if not isinstance(getattr(self, mode), AdaptiveModeParams):
                raise ConfigError(f"{own}.{mode}", getattr(self, mode), "an AdaptiveModeParams")
        if self.tilt_rate_limit is not None:
            object.__setattr__(self, "tilt_rate_limit", per_axis(
                own, "tilt_rate_limit", self.tilt_rate_limit, 2, unit="rad/s"))
        max_tilt = per_axis(own, "max_tilt", self.max_tilt, 2, unit="rad")
        if max(max_tilt) > math.pi / 2:
            raise ConfigError(f"{own}.max_tilt", self.max_tilt, "angles <= pi/2 [rad]")
        object.__setattr__(self, "max_tilt", max_tilt)
        object.__setattr__(self, "gain", positive_float(f"{own}.gain", self.gain, allow_zero=True))
        check_sampling(self, own)

    @classmethod
    def preset(cls, name: str = "davsi", **overrides) -> "AdaptiveConfig":
        """A named parameter set (see :mod:`motioncue.cueing.washout.presets`), fields overridable."""
        from .presets import build

        return build(cls, name, overrides, AdaptiveModeParams, MODES)

    @property
    def tilt_rate_limit_resolved(self) -> tuple[float, float]:
        """``tilt_rate_limit`` or the vestibular module's Table 1 values (pitch, roll) [rad/s]."""
        return self.tilt_rate_limit if self.tilt_rate_limit is not None else default_tilt_rate_limits()


def _translational_ss(p: AdaptiveModeParams):
    """``x, v, a`` of ``a = w - d v - e x`` for input ``w``: ``(1, s, s^2) / (s^2 + d s + e)``."""
    den = highpass_den(p.hp_frequency, p.hp_damping)
    return simo_ss([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]], den)


def _rotational_ss(p: AdaptiveModeParams):
    """``theta, theta'`` of ``theta' = w - k_r theta``: ``(1, s) / (s + k_r)``."""
    return simo_ss([[0, 1.0], [1.0, 0]], [1.0, p.rot_washout])


class AdaptiveWashout:
    """Adaptive washout MCA with bounded adaptive parameters.

    Parameters
    ----------
    config : AdaptiveConfig, optional
        Parameters; default ``AdaptiveConfig.preset("davsi")``.
    platform : StewartPlatform, optional
        The platform it was fitted to (``make`` sets it; :class:`~motioncue.protocol.PlatformBound`).

    Notes
    -----
    ``diagnostics()`` reports the adaptive parameters ``lambda_<mode>`` and ``delta_<mode>``,
    the tilt angles and rates and the instantaneous cost of each mode.
    """

    _T_MODES = ("pitch_surge", "roll_sway", "heave")  # translation axes x, y, z
    _R_MODES = ("roll_sway", "pitch_surge", "yaw")  # rotation axes roll, pitch, yaw

    def __init__(self, config: AdaptiveConfig | None = None, platform=None):
        c = bind(self, config, AdaptiveConfig, platform)
        tp = [getattr(c, m) for m in self._T_MODES]
        rp = [getattr(c, m) for m in self._R_MODES]
        t_ss = _block_diag_ss([_translational_ss(p) for p in tp])
        r_ss = _block_diag_ss([_rotational_ss(p) for p in rp])
        # each filter runs twice in one DiscreteLTI: on the adapted input (the motion) and on
        # the raw input (the sensitivity to the adaptive gain); outputs are (x, v, a) per
        # translational axis and (theta, theta') per rotational axis, motion first
        self._trans = DiscreteLTI.from_continuous(*_block_diag_ss([t_ss, t_ss]), c.dt, c.method,
                                                  name="adaptive translation")
        self._rot = DiscreteLTI.from_continuous(*_block_diag_ss([r_ss, r_ss]), c.dt, c.method,
                                                name="adaptive rotation")
        self._tp = {k: np.array([getattr(p, k) for p in tp]) for k in (
            "q_specific_force", "q_velocity", "q_position", "k_lambda", "k_lambda_return",
            "lambda_0", "lambda_min", "lambda_max")}
        self._rp = {k: np.array([getattr(p, k) for p in rp]) for k in (
            "q_specific_force", "q_angular_velocity", "q_angle", "k_delta", "k_delta_return",
            "delta_0", "delta_min", "delta_max", "tilt_bandwidth")}
        self._bandwidth = tuple(float(b) for b in self._rp["tilt_bandwidth"][:2])  # (roll, pitch)
        self._rate_limit = tuple(c.tilt_rate_limit_resolved[::-1])  # (roll, pitch)
        self.reset()

    # ------------------------------------------------------------------ protocol

    def reset(self, state: PlatformState | None = None) -> None:
        """Clear the filters and put the adaptive parameters back to their nominal values."""
        for sys in (self._trans, self._rot):
            sys.reset()
        self.lam = self._tp["lambda_0"].copy()  # (x, y, z)
        self.delta = self._rp["delta_0"].copy()  # (roll, pitch, yaw)
        self._tilt = np.zeros(2)  # (roll, pitch)
        self._tilt_rate = np.zeros(2)
        self._att = np.zeros(3)
        self._rates = np.zeros(3)
        self._cost = np.zeros(4)
        self._saturated = 0

    def step(self, inp: CueingInput, state: PlatformState | None = None) -> PlatformCommand:
        """Advance one sample."""
        f = np.asarray(inp.f, dtype=float).reshape(3)
        w = np.asarray(inp.omega, dtype=float).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
            raise InputDataError("CueingInput.f/omega", "is not finite", value=(f, w))
        c, dt, k = self.config, self.dt, self.config.gain
        f_v = k * (f + _G_VEC)  # non-gravity specific force (x, y, z)
        w_v = frames.euler_rates(self._att, k * w, frame="body")  # (roll, pitch, yaw) rates

        # tilt: rate-limited first-order lag towards the exact coordination angle (scalar maths:
        # numpy's per-call overhead would dominate on 2-vectors)
        roll_t, pitch_t = _tilt_target(f_v[0], f_v[1], c.max_tilt[0], c.max_tilt[1])
        bw = self._bandwidth
        lim_roll, lim_pitch = self._rate_limit
        rate_roll = _clip(bw[0] * (roll_t - self._tilt[0]), -lim_roll, lim_roll)
        rate_pitch = _clip(bw[1] * (pitch_t - self._tilt[1]), -lim_pitch, lim_pitch)
        roll, pitch = self._tilt[0] + rate_roll * dt, self._tilt[1] + rate_pitch * dt
        cp = math.cos(pitch)
        f_tilt = np.array([_G * math.sin(pitch), -_G * cp * math.sin(roll), 0.0])

        # translation: the demand not yet given by the tilt, through the adaptive gain; the
        # same filter on the raw demand gives the sensitivity d(x, v, a)/d lambda
        u = f_v - f_tilt
        y = self._trans.step(np.concatenate([self.lam * u, u]))
        x, v, a = y[0:9:3], y[1:9:3], y[2:9:3]
        sx, sv, sa = y[9::3], y[10::3], y[11::3]

        # rotation: adaptive gain on the vehicle's Euler rates, washed out; sensitivity likewise
        z = self._rot.step(np.concatenate([self.delta * w_v, w_v]))
        th, th_rate = z[0:6:2], z[1:6:2]
        rs, rs_rate = z[6::2], z[7::2]

        att = th.copy()
        att[0] += roll
        att[1] += pitch
        rates = th_rate.copy()
        rates[0] += rate_roll
        rates[1] += rate_pitch
        c0, c1 = math.cos(att[0]), math.cos(att[1])
        f_s = a + np.array([_G * math.sin(att[1]), -_G * c1 * math.sin(att[0]), 0.0])
        e_f = f_v - f_s
        e_w = w_v - rates

        # steepest descent (B.43) with the sensitivities, then projection onto the bounds
        tp, rp = self._tp, self._rp
        dj_dl = -tp["q_specific_force"] * e_f * sa + tp["q_velocity"] * v * sv + tp["q_position"] * x * sx
        # d f_s / d delta through the tilted gravity: roll -> f_y, pitch -> f_x
        df_dangle = np.array([-_G * c1 * c0, _G * c1, 0.0])
        e_f_rot = np.array([e_f[1], e_f[0], 0.0])  # the force error each rotation acts on
        dj_dd = (-rp["q_specific_force"] * e_f_rot * df_dangle * rs
                 - rp["q_angular_velocity"] * e_w * rs_rate + rp["q_angle"] * th * rs)
        lam = self.lam + dt * (-tp["k_lambda"] * dj_dl + tp["k_lambda_return"] * (tp["lambda_0"] - self.lam))
        dlt = self.delta + dt * (-rp["k_delta"] * dj_dd + rp["k_delta_return"] * (rp["delta_0"] - self.delta))
        self.lam = np.minimum(np.maximum(lam, tp["lambda_min"]), tp["lambda_max"])
        self.delta = np.minimum(np.maximum(dlt, rp["delta_min"]), rp["delta_max"])
        self._saturated = int((self.lam != lam).sum() + (self.delta != dlt).sum())

        half = 0.5 * (tp["q_specific_force"] * e_f ** 2 + tp["q_velocity"] * v ** 2
                      + tp["q_position"] * x ** 2)
        rot_cost = 0.5 * (rp["q_angular_velocity"] * e_w ** 2 + rp["q_angle"] * th ** 2)
        self._cost = np.array([half[0] + rot_cost[1], half[1] + rot_cost[0], half[2], rot_cost[2]])

        accs = (rates - self._rates) / dt
        self._tilt = np.array([roll, pitch])
        self._tilt_rate = np.array([rate_roll, rate_pitch])
        self._att, self._rates = att, rates
        return PlatformCommand(pose=np.concatenate([x, att]), pose_rate=np.concatenate([v, rates]),
                               pose_accel=np.concatenate([a, accs]))

    def diagnostics(self) -> dict[str, float]:
        """Adaptive parameters, tilt angles/rates [rad, rad/s] and mode costs of the last step."""
        out = {
            "lambda_pitch_surge": float(self.lam[0]), "lambda_roll_sway": float(self.lam[1]),
            "lambda_heave": float(self.lam[2]),
            "delta_roll_sway": float(self.delta[0]), "delta_pitch_surge": float(self.delta[1]),
            "delta_yaw": float(self.delta[2]),
            "tilt_roll": float(self._tilt[0]), "tilt_pitch": float(self._tilt[1]),
            "tilt_rate_roll": float(self._tilt_rate[0]),
            "tilt_rate_pitch": float(self._tilt_rate[1]),
            "parameters_at_bound": float(self._saturated),
            "gain": float(self.config.gain),
        }
        for name, value in zip(MODES, self._cost):
            out[f"cost_{name}"] = float(value)
        return out

    # ------------------------------------------------------------------ bounds

    def bounds(self) -> dict[str, tuple[float, float]]:
        """``{parameter: (min, max)}`` for every adaptive parameter reported by diagnostics()."""
        tp, rp = self._tp, self._rp
        out = {f"lambda_{m}": (float(tp["lambda_min"][i]), float(tp["lambda_max"][i]))
               for i, m in enumerate(self._T_MODES)}
        out.update({f"delta_{m}": (float(rp["delta_min"][i]), float(rp["delta_max"][i]))
                    for i, m in enumerate(self._R_MODES)})
        return out


# --------------------------------------------------------------------------- tuning


def search_space():
    """What ``motioncue tune --mca adaptive`` searches (:class:`motioncue.tune.SearchSpace`).

    The gain, the high-pass break frequencies and the adaptation rate and position penalty of
    the tilt modes (shared by pitch-surge and roll-sway), and the heave break frequency, on
    log scales around the "davsi" preset. The builder's per-drive gain fit is off.
    """
    from ..search_space import mode_washout_space

    return mode_washout_space("adaptive", (0.05, 1.2), tilt=(
        ("hp_frequency", 0.3, 8.0, "translational high-pass break frequency, tilt modes [rad/s]"),
        ("k_lambda", 0.1, 50.0, "adaptation rate of the translational gain, tilt modes [-]"),
        ("q_position", 0.5, 500.0, "platform position penalty of the adaptation, tilt modes [1/m^2]"),
    ), heave=(
        ("hp_frequency", 0.3, 8.0, "translational high-pass break frequency, heave [rad/s]"),
    ))

"""Classical washout filter (thesis B.1; Reid & Nahon 1985, Nahon & Reid 1990).

Three channels, each a bank of per-axis linear filters (:class:`motioncue.lti.DiscreteLTI`)
with a small nonlinear part:

translational
    the eye-point specific force is rotated into IF with the platform attitude of the previous
    command and gravity is added, ``a = R(beta) f + g_vec`` (zero at rest upright), then
    high-pass filtered by eq. B.8 (a 2nd-order high-pass times a 1st-order washout,
    ``s^3 / ((s^2 + 2 D w s + w^2)(s + w_w))``) and integrated twice into the P0 position;
    with ``translational_order=2`` the washout factor is left out and a sustained acceleration
    leaves a constant offset ``a / w^2`` (table B.1);
tilt (tilt coordination, B.1.3)
    the longitudinal and lateral specific force is low-pass filtered (eq. B.9, by default with
    ``w_lp = 2 w_hp``, eq. B.12), the tilt that makes gravity give that force is solved
    *exactly* for Z-Y-X angles and z down, ``f_x = g sin(theta)`` and
    ``f_y = -g cos(theta) sin(phi)`` (nose up for forward acceleration, left side down for a
    right turn), and a rate limiter on the angle keeps the tilt rate at or below the
    perception threshold (:data:`motioncue.vestibular.TILT_RATE_LIMITS`);
rotational
    the angular velocity is high-pass filtered (eq. B.14), turned into Euler-angle rates at the
    current attitude (:func:`motioncue.frames.euler_rates`) and integrated.

The platform attitude is the tilt plus the rotational angles. All gains act on the
non-gravity part of the (already scaled, eq. B.3) input: the reference generator scales by
K = 0.5 upstream, so the per-channel gains default to 1; the overall ``gain`` of the
translational and rotational channels is what :func:`motioncue.cueing.washout.tuning.tune` fits to a
platform (the "davsi" preset carries the value that fits every built-in scenario).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ... import frames
from ..._validate import choice, positive_float, signal_pair
from ...errors import ConfigError, InputDataError
from ...lti import DiscreteLTI, Method, tf_to_ss
from ...protocol import CueingInput, PlatformCommand, PlatformState
# the shared filter pieces live in blocks.py; the public ones stay importable from here
from .blocks import (bind, block_diag_ss as _block_diag_ss, check_sampling, clip as _clip,
                     default_tilt_rate_limits, highpass_den, limited_rate as _limited_rate, per_axis,
                     simo_ss, specific_force_from_tilt, tilt_from_specific_force,
                     tilt_target as _tilt_target, translational_highpass)

__all__ = [
    "ClassicalConfig",
    "ClassicalWashout",
    "highpass_den",
    "translational_highpass",
    "simo_ss",
    "tilt_from_specific_force",
    "specific_force_from_tilt",
    "default_tilt_rate_limits",
]

_G = frames.GRAVITY
_G_VEC = frames.gravity_vector()


# --------------------------------------------------------------------------- configuration

Axis3 = tuple[float, float, float]
Axis2 = tuple[float, float]


@dataclass(frozen=True)
class ClassicalConfig:
    """Parameters of :class:`ClassicalWashout` (thesis B.1).

    Per-axis tuples are ``(x, y, z)`` for the translational channel, ``(roll, pitch, yaw)`` for
    the rotational channel and ``(x, y)`` for the tilt channel, where the x force is cued by
    pitch and the y force by roll. A single number is accepted for every axis.
    Presets: :meth:`preset` (``"reid_nahon"``, ``"davsi"``).
    """

    hp_frequency: Axis3
    """Translational high-pass break frequency ``w_hp`` (x, y, z) [rad/s], eq. B.8."""
    hp_damping: Axis3
    """Translational high-pass damping ``D_hp`` (x, y, z) [-]."""
    washout_frequency: Axis3
    """First-order washout frequency ``w_w`` (x, y, z) [rad/s]; unused when order is 2."""
    rot_frequency: Axis3
    """Rotational high-pass break frequency ``w_r`` (roll, pitch, yaw) [rad/s], eq. B.14."""
    rot_damping: Axis3
    """Rotational high-pass damping ``D_r`` (roll, pitch, yaw) [-]."""
    lp_frequency: Axis2 | None = None
    """Tilt low-pass break frequency ``w_lp`` (x, y) [rad/s], eq. B.9; None: ``2 w_hp`` (B.12)."""
    lp_damping: Axis2 = (1.0, 1.0)
    """Tilt low-pass damping ``D_lp`` (x, y) [-]."""
    tilt_lowpass: Literal["second_order", "complementary"] = "second_order"
    """``"second_order"``: eq. B.9. ``"complementary"``: ``L = 1 - H`` with ``H`` the axis'
    translational high-pass, so that H + L = 1 (B.10-B.11); with ``translational_order=2`` this
    is ``w_lp = w_hp``, ``D_lp = D_hp`` with the numerator ``2 D w s + w^2`` that makes the sum
    exactly 1 (eq. B.9 alone at ``w_lp = w_hp`` sums to ``(s^2 + w^2)/(s^2 + 2 D w s + w^2)``)."""
    tilt_rate_limit: Axis2 | None = None
    """Largest tilt rate (x -> pitch, y -> roll) [rad/s]; None: vestibular.TILT_RATE_LIMITS
    (3.6 and 3.0 deg/s, Table 1)."""
    tilt_accel_limit: Axis2 | None = (1.0, 1.0)
    """Largest tilt acceleration (x -> pitch, y -> roll) [rad/s^2] of the tilt-rate limiter,
    which then also brakes ahead of the target (overshoot a few ``accel * dt^2``); None:
    the thesis' limiter on the rate alone, whose corners are acceleration steps of up to
    ``tilt_rate_limit / dt`` (5 rad/s^2 at 100 Hz) that the legs' servos saturate on. Ours:
    1 rad/s^2 reaches the full 3 deg/s in 0.05 s and costs 0.08 deg of tilt per corner."""
    max_tilt: Axis2 = (math.radians(20.0), math.radians(20.0))
    """Largest tilt angle (x -> pitch, y -> roll) [rad]; the tilt target is clipped to it."""
    rate_limit_tilt: bool = True
    """Apply the tilt-rate limiter (turn off only for linear analysis)."""
    translational_order: Literal[2, 3] = 3
    """3: eq. B.8, washes out; 2: the 2nd-order factor only (keeps an offset, table B.1)."""
    translational_input: Literal["platform", "vehicle"] = "platform"
    """``"platform"``: ``a = R(beta) f + g_vec`` with the last commanded attitude (Reid & Nahon);
    ``"vehicle"``: ``a = f + g_vec`` (vehicle axes taken as IF, fig. B.1; makes the channels
    additive for the H + L = 1 analysis)."""
    translational_gain: Axis3 = (1.0, 1.0, 1.0)
    """Extra gain on the translational channel input (x, y, z) [-]."""
    tilt_gain: Axis2 = (1.0, 1.0)
    """Extra gain on the tilt channel input (x, y) [-]."""
    rotational_gain: Axis3 = (1.0, 1.0, 1.0)
    """Extra gain on the rotational channel input (roll, pitch, yaw) [-]."""
    gain: float = 1.0
    """Gain on the translational and rotational channels [-] (what
    :func:`motioncue.cueing.washout.tuning.tune` sets), on top of the upstream scaling K. The tilt
    channel is bounded by its rate limit and ``max_tilt`` instead (``tilt_gain`` scales it)."""
    dt: float = 0.01
    """Sample time [s]."""
    method: Method = "tustin"
    """Discretisation of the linear filters (``"tustin"`` or ``"zoh"``)."""
    name: str = "classical"
    """Name used in results."""

    def __post_init__(self):
        own = "ClassicalConfig"
        for name in ("hp_frequency", "hp_damping", "washout_frequency", "rot_frequency",
                     "rot_damping"):
            unit = "rad/s" if "frequency" in name else "-"
            object.__setattr__(self, name, per_axis(own, name, getattr(self, name), 3, unit=unit))
        if self.lp_frequency is not None:
            object.__setattr__(self, "lp_frequency",
                               per_axis(own, "lp_frequency", self.lp_frequency, 2, unit="rad/s"))
        object.__setattr__(self, "lp_damping", per_axis(own, "lp_damping", self.lp_damping, 2))
        if self.tilt_rate_limit is not None:
            object.__setattr__(self, "tilt_rate_limit",
                               per_axis(own, "tilt_rate_limit", self.tilt_rate_limit, 2,
                                        unit="rad/s"))
        if self.tilt_accel_limit is not None:
            object.__setattr__(self, "tilt_accel_limit",
                               per_axis(own, "tilt_accel_limit", self.tilt_accel_limit, 2,
                                        unit="rad/s^2"))
        max_tilt = per_axis(own, "max_tilt", self.max_tilt, 2, unit="rad")
        if max(max_tilt) > math.pi / 2:
            raise ConfigError(f"{own}.max_tilt", self.max_tilt, "angles <= pi/2 [rad]")
        object.__setattr__(self, "max_tilt", max_tilt)
        for name, n in (("translational_gain", 3), ("tilt_gain", 2), ("rotational_gain", 3)):
            object.__setattr__(self, name, per_axis(own, name, getattr(self, name), n,
                                                    allow_zero=True))
        object.__setattr__(self, "gain", positive_float(f"{own}.gain", self.gain, allow_zero=True))
        choice(f"{own}.tilt_lowpass", self.tilt_lowpass, ("second_order", "complementary"))
        choice(f"{own}.translational_input", self.translational_input, ("platform", "vehicle"))
        if self.translational_order not in (2, 3) or isinstance(self.translational_order, bool):
            raise ConfigError(f"{own}.translational_order", self.translational_order, "2 or 3")
        if not isinstance(self.rate_limit_tilt, bool):
            raise ConfigError(f"{own}.rate_limit_tilt", self.rate_limit_tilt, "True or False")
        check_sampling(self, own)

    @classmethod
    def preset(cls, name: str = "davsi", **overrides) -> "ClassicalConfig":
        """A named parameter set (see :mod:`motioncue.cueing.washout.presets`), fields overridable."""
        from .presets import build

        return build(cls, name, overrides)

    @property
    def lp_frequency_resolved(self) -> Axis2:
        """``lp_frequency``, or ``2 w_hp`` of x and y (B.12) when it is None [rad/s]."""
        if self.lp_frequency is not None:
            return self.lp_frequency
        return (2.0 * self.hp_frequency[0], 2.0 * self.hp_frequency[1])

    @property
    def tilt_rate_limit_resolved(self) -> Axis2:
        """``tilt_rate_limit``, or the vestibular module's Table 1 values [rad/s]."""
        return self.tilt_rate_limit if self.tilt_rate_limit is not None else default_tilt_rate_limits()

    def translational_tf(self, axis: int):
        """``(num, den)`` of the translational high-pass of ``axis`` (0 = x, 1 = y, 2 = z)."""
        washout = self.washout_frequency[axis] if self.translational_order == 3 else None
        return translational_highpass(self.hp_frequency[axis], self.hp_damping[axis], washout)

    def tilt_tf(self, axis: int):
        """``(num, den)`` of the tilt low-pass of ``axis`` (0 = x, 1 = y)."""
        if self.tilt_lowpass == "complementary":
            num, den = self.translational_tf(axis)
            return den - num, den  # 1 - H: same denominator, numerator den - num
        w, d = self.lp_frequency_resolved[axis], self.lp_damping[axis]
        return np.array([w * w]), highpass_den(w, d)

    def rotational_tf(self, axis: int):
        """``(num, den)`` of the rotational high-pass of ``axis`` (0 = roll, 1 = pitch, 2 = yaw)."""
        den = highpass_den(self.rot_frequency[axis], self.rot_damping[axis])
        return np.array([1.0, 0.0, 0.0]), den


# --------------------------------------------------------------------------- the MCA


@dataclass
class _Memory:
    """What the filter carries from one sample to the next (besides the LTI states)."""

    attitude: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tilt: np.ndarray = field(default_factory=lambda: np.zeros(2))  # (roll, pitch) [rad]
    tilt_rate: np.ndarray = field(default_factory=lambda: np.zeros(2))
    tilt_target: np.ndarray = field(default_factory=lambda: np.zeros(2))
    rot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rot_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    limited: bool = False


class ClassicalWashout:
    """Classical washout filter MCA (thesis B.1, Nahon & Reid's 6-DOF scheme).

    Parameters
    ----------
    config : ClassicalConfig, optional
        Filter parameters; default ``ClassicalConfig.preset("davsi")``.
    platform : StewartPlatform, optional
        The platform it was fitted to (``make`` sets it; :class:`~motioncue.protocol.PlatformBound`).

    Notes
    -----
    ``step`` returns the P0 pose of the filters' state after this sample, its rate and its
    acceleration. The tilt rate is limited first and then integrated, so the commanded tilt
    rate never exceeds the limit; the rotational Euler rates are integrated with the
    trapezoidal rule (consistent with the Tustin filters); angular accelerations are backward
    differences of the rates. :meth:`simulate` runs a whole signal with the same numbers.

    Examples
    --------
    >>> import numpy as np
    >>> from motioncue.protocol import CueingInput, neutral_state
    >>> mca = ClassicalWashout()
    >>> state = neutral_state(np.full(6, 1.58))
    >>> mca.reset(state)
    >>> for k in range(2000):   # 20 s of 1 m/s^2 forward (scaled) acceleration
    ...     cmd = mca.step(CueingInput(k * 0.01, np.array([1.0, 0.0, -9.81]), np.zeros(3),
    ...                                np.zeros(6)), state)
    >>> bool(cmd.pose[4] > 0)                  # nose up
    True
    """

    def __init__(self, config: ClassicalConfig | None = None, platform=None):
        c = bind(self, config, ClassicalConfig, platform)
        self._rate_limit = tuple(c.tilt_rate_limit_resolved[::-1])  # (roll, pitch)
        self._accel_limit = (None if c.tilt_accel_limit is None
                             else tuple(c.tilt_accel_limit[::-1]))  # (roll, pitch)
        self._max_tilt = (c.max_tilt[0], c.max_tilt[1])  # (pitch, roll)
        self._k_trans = c.gain * np.array(c.translational_gain)
        self._k_tilt = np.array(c.tilt_gain)
        self._k_rot = c.gain * np.array(c.rotational_gain)
        trans = []
        for axis in range(3):
            num, den = c.translational_tf(axis)
            # position, velocity and acceleration of P0: num / (s^2 den), num / (s den), num / den
            order = den.size - 1
            pos_num = np.zeros(den.size)
            pos_num[-(order - 1)] = 1.0  # s^(n-2)
            vel_num = np.zeros(den.size)
            vel_num[-order] = 1.0  # s^(n-1)
            trans.append(simo_ss([pos_num, vel_num, num], den))
        A, B, C, D = _block_diag_ss(trans)
        # outputs of the block-diagonal stack are (pos, vel, acc) per axis; reorder to
        # (pos x y z, vel x y z, acc x y z)
        order_out = [3 * axis + k for k in range(3) for axis in range(3)]
        self._trans = DiscreteLTI.from_continuous(A, B, C[order_out], D[order_out], c.dt,
                                                  c.method, name="classical translational")
        self._tilt = DiscreteLTI.from_continuous(
            *_block_diag_ss([tf_to_ss(*c.tilt_tf(axis)) for axis in range(2)]), c.dt, c.method,
            name="classical tilt low-pass")
        self._rot = DiscreteLTI.from_continuous(
            *_block_diag_ss([tf_to_ss(*c.rotational_tf(axis)) for axis in range(3)]), c.dt,
            c.method, name="classical rotational high-pass")
        self._m = _Memory()
        self._a_in = np.zeros(3)

    def reset(self, state: PlatformState | None = None) -> None:
        """Clear every filter; the filter starts from neutral whatever ``state`` says."""
        for sys in (self._trans, self._tilt, self._rot):
            sys.reset()
        self._m = _Memory()
        self._a_in = np.zeros(3)

    def step(self, inp: CueingInput, state: PlatformState | None = None) -> PlatformCommand:
        """Advance one sample with the scaled eye-point specific force and angular velocity."""
        f = np.asarray(inp.f, dtype=float).reshape(3)
        w = np.asarray(inp.omega, dtype=float).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
            raise InputDataError("CueingInput.f/omega", "is not finite", value=(f, w))

        # translational channel: non-gravity acceleration in IF (attitude of the previous
        # command), high-pass, double integration
        if self.config.translational_input == "platform":
            a_in = frames.rotation_matrix(self._m.attitude) @ f + _G_VEC
        else:
            a_in = f + _G_VEC
        self._a_in = a_in * self._k_trans
        y = self._trans.step(self._a_in)
        attitude, rates, accs = self._attitude_step(self._tilt.step(f[:2] * self._k_tilt),
                                                    self._rot.step(w * self._k_rot))
        return PlatformCommand(pose=np.concatenate([y[0:3], attitude]),
                               pose_rate=np.concatenate([y[3:6], rates]),
                               pose_accel=np.concatenate([y[6:9], accs]))

    def simulate(self, f, omega):
        """Poses, rates and accelerations (n, 6 each) for input arrays ``f``, ``omega`` (n, 3).

        The same numbers as ``n`` calls of :meth:`step` (to rounding), from the current state,
        which is left where those calls would leave it; the linear filters run over the whole
        signal at once, only the tilt limiter and the Euler-rate integration step by step.
        The attitude does not depend on the translational channel, so the IF transformation
        of the whole input can be done after it.
        """
        f, omega = signal_pair(f, omega)
        n = f.shape[0]
        f_lp = self._tilt.simulate(f[:, :2] * self._k_tilt)
        w_hp = self._rot.simulate(omega * self._k_rot)
        previous = np.empty((n, 3))
        att, rates, accs = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for k in range(n):
            previous[k] = self._m.attitude
            att[k], rates[k], accs[k] = self._attitude_step(f_lp[k], w_hp[k])
        if self.config.translational_input == "platform":
            a_in = np.einsum("nij,nj->ni", frames.rotation_matrix(previous), f) + _G_VEC
        else:
            a_in = f + _G_VEC
        a_in = a_in * self._k_trans
        if n:
            self._a_in = a_in[-1]
        y = self._trans.simulate(a_in)
        return (np.hstack([y[:, 0:3], att]), np.hstack([y[:, 3:6], rates]),
                np.hstack([y[:, 6:9], accs]))

    def _attitude_step(self, f_lp, w_hp):
        """Tilt coordination with rate limit and the rotational integration for one sample.

        ``f_lp``: low-passed (x, y) specific force [m/s^2]; ``w_hp``: high-passed body rates
        [rad/s]. Returns attitude, Euler rates and accelerations (3 each) and updates the memory.
        """
        m, dt = self._m, self.dt
        # exact tilt coordination, rate limit on the angle. Scalar maths here: numpy's
        # per-call overhead on 2-vectors would dominate the step.
        roll_t, pitch_t = _tilt_target(f_lp[0], f_lp[1], *self._max_tilt)
        if self.config.rate_limit_tilt:
            # limit the rate itself, then integrate it: the commanded tilt rate is then within
            # the limit exactly (not just up to rounding of an angle difference)
            lim_roll, lim_pitch = self._rate_limit
            if self._accel_limit is None:
                rate_roll = _clip((roll_t - m.tilt[0]) / dt, -lim_roll, lim_roll)
                rate_pitch = _clip((pitch_t - m.tilt[1]) / dt, -lim_pitch, lim_pitch)
            else:
                acc_roll, acc_pitch = self._accel_limit
                rate_roll = _limited_rate(roll_t, m.tilt_target[0], m.tilt[0], m.tilt_rate[0],
                                          lim_roll, acc_roll, dt)
                rate_pitch = _limited_rate(pitch_t, m.tilt_target[1], m.tilt[1],
                                           m.tilt_rate[1], lim_pitch, acc_pitch, dt)
            tilt_rate = np.array([rate_roll, rate_pitch])
            tilt = m.tilt + tilt_rate * dt
        else:
            tilt = np.array([roll_t, pitch_t])
            tilt_rate = (tilt - m.tilt) / dt
        target = np.array([roll_t, pitch_t])
        tilt_acc = (tilt_rate - m.tilt_rate) / dt

        # rotational channel: high-passed body rates -> Euler rates at the current attitude,
        # trapezoidal integration
        rot_rate = frames.euler_rates(m.attitude, w_hp, frame="body")
        rot = m.rot + 0.5 * dt * (m.rot_rate + rot_rate)
        rot_acc = (rot_rate - m.rot_rate) / dt

        attitude = rot.copy()
        attitude[:2] += tilt
        rates = rot_rate.copy()
        rates[:2] += tilt_rate
        accs = rot_acc.copy()
        accs[:2] += tilt_acc

        m.limited = bool(abs(roll_t - tilt[0]) > 1e-12 or abs(pitch_t - tilt[1]) > 1e-12)
        m.tilt, m.tilt_rate, m.tilt_target = tilt, tilt_rate, target
        m.rot, m.rot_rate, m.attitude = rot, rot_rate, attitude
        return attitude, rates, accs

    def diagnostics(self) -> dict[str, float]:
        """Tilt angles, rates and targets [rad, rad/s] of the last step and whether it was limited."""
        m = self._m
        return {
            "tilt_roll": float(m.tilt[0]), "tilt_pitch": float(m.tilt[1]),
            "tilt_rate_roll": float(m.tilt_rate[0]), "tilt_rate_pitch": float(m.tilt_rate[1]),
            "tilt_target_roll": float(m.tilt_target[0]),
            "tilt_target_pitch": float(m.tilt_target[1]),
            "tilt_rate_limited": float(m.limited),
            "hp_input_x": float(self._a_in[0]), "hp_input_y": float(self._a_in[1]),
            "hp_input_z": float(self._a_in[2]),
            "gain": float(self.config.gain),
        }


# --------------------------------------------------------------------------- tuning


def search_space():
    """What ``motioncue tune --mca classical`` searches (:class:`motioncue.tune.SearchSpace`).

    Break frequencies on log scales around the "davsi" preset, the overall gain, and the
    tilt angle bound; the tilt-rate limit stays at the perception threshold (thesis Table 1:
    3.0 deg/s roll, 3.6 deg/s pitch), which is what keeps tilt coordination unfelt. The
    builder's per-drive fit is off while tuning (``tune=False``): the search sets the gain.
    """
    from ..search_space import Param, SearchSpace

    return SearchSpace("classical", (
        Param("gain", 0.1, 1.5, doc="overall gain of the translational and rotational channels [-]"),
        Param("hp_frequency.xy", 0.3, 8.0, log=True, targets=("hp_frequency[0]", "hp_frequency[1]"),
              doc="translational high-pass break frequency, surge and sway [rad/s]"),
        Param("hp_frequency.z", 0.3, 8.0, log=True, targets=("hp_frequency[2]",),
              doc="translational high-pass break frequency, heave [rad/s]"),
        Param("washout_frequency", 0.05, 3.0, log=True,
              targets=("washout_frequency[0]", "washout_frequency[1]", "washout_frequency[2]"),
              doc="first-order washout break frequency, all axes [rad/s]"),
        Param("rot_frequency", 0.1, 5.0, log=True,
              targets=("rot_frequency[0]", "rot_frequency[1]", "rot_frequency[2]"),
              doc="rotational high-pass break frequency, all axes [rad/s]"),
        Param("max_tilt", math.radians(2.0), math.radians(20.0), targets=("max_tilt[0]", "max_tilt[1]"),
              doc="tilt-coordination angle bound, roll and pitch [rad]"),
    ), builder_options={"tune": False})

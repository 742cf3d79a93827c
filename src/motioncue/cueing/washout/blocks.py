"""Pieces shared by the washout filters (classical, optimal, adaptive).

Pure functions: per-axis config checks, the high-pass transfer functions of thesis B.1, state
space realisations and their block-diagonal stacks, the exact tilt-coordination angle (Z-Y-X
angles, z down: ``f_x = g sin(theta)``, ``f_y = -g cos(theta) sin(phi)``) and the rate- and
acceleration-limited following of a tilt target. Every filter module imports them from here,
so no filter depends on another's internals.
"""

from __future__ import annotations

import math

import numpy as np

from ... import frames
from ..._validate import choice, positive_float
from ...errors import ConfigError
from ...lti import tf_to_ss

__all__ = [
    "per_axis",
    "check_sampling",
    "bind",
    "default_tilt_rate_limits",
    "highpass_den",
    "translational_highpass",
    "simo_ss",
    "block_diag_ss",
    "tilt_from_specific_force",
    "specific_force_from_tilt",
    "clip",
    "limited_rate",
    "tilt_target",
]

_G = frames.GRAVITY


# --------------------------------------------------------------------------- validation helpers


def per_axis(owner: str, name: str, value, n: int, *, unit: str = "",
             allow_zero: bool = False) -> tuple[float, ...]:
    """``value`` (a number or ``n`` numbers) as a tuple of ``n`` floats > 0 (or >= 0)."""
    label = f"{owner}.{name}"
    if np.ndim(value) == 0:
        value = (value,) * n
    try:
        items = tuple(value)
    except TypeError:
        raise ConfigError(label, value, f"a number or {n} numbers [{unit}]") from None
    if len(items) != n:
        raise ConfigError(label, value, f"a number or {n} numbers [{unit}]")
    return tuple(positive_float(f"{label}[{i}]", v, unit=unit, allow_zero=allow_zero)
                 for i, v in enumerate(items))


def check_sampling(config, owner: str) -> None:
    """Check and set the fields every washout config has: ``dt`` [s] > 0, ``method`` ("tustin"
    or "zoh") and a non-empty ``name`` (the frozen ``config`` is updated in place)."""
    object.__setattr__(config, "dt", positive_float(f"{owner}.dt", config.dt, unit="s"))
    choice(f"{owner}.method", config.method, ("tustin", "zoh"))
    if not isinstance(config.name, str) or not config.name:
        raise ConfigError(f"{owner}.name", config.name, "a non-empty string")


def bind(mca, config, config_class, platform):
    """Set what every washout MCA holds: its ``config`` (default ``config_class.preset("davsi")``,
    refused if of another class), the ``platform`` it was fitted to (or None), and the
    protocol's ``name``, ``dt`` and ``horizon`` (empty: filters want no preview). Returns the
    config."""
    config = config_class.preset("davsi") if config is None else config
    if not isinstance(config, config_class):
        article = "an" if config_class.__name__[0] in "AEIOU" else "a"
        raise ConfigError("config", config, f"{article} {config_class.__name__}")
    mca.config, mca.platform = config, platform
    mca.name, mca.dt, mca.horizon = config.name, config.dt, np.empty(0)
    return config


def default_tilt_rate_limits() -> tuple[float, float]:
    """Tilt-rate limits ``(x -> pitch, y -> roll)`` [rad/s] from the vestibular module (Table 1)."""
    from ...vestibular import TILT_RATE_LIMITS

    return (TILT_RATE_LIMITS.pitch, TILT_RATE_LIMITS.roll)


# --------------------------------------------------------------------------- pure maths


def highpass_den(omega: float, damping: float, washout: float | None = None) -> np.ndarray:
    """Denominator ``(s^2 + 2 D w s + w^2)`` times ``(s + w_w)`` if ``washout`` is given."""
    den = np.array([1.0, 2.0 * damping * omega, omega * omega])
    if washout is not None:
        den = np.polymul(den, [1.0, washout])
    return den


def translational_highpass(omega: float, damping: float, washout: float | None):
    """Numerator and denominator of eq. B.8 (order 3) or of its 2nd-order factor (``washout=None``)."""
    den = highpass_den(omega, damping, washout)
    num = np.zeros(den.size)
    num[0] = 1.0  # s^n with n = order
    return num, den


def simo_ss(nums, den):
    """One realisation ``(A, B, C, D)`` of several transfer functions ``num_k / den``.

    :func:`motioncue.lti.tf_to_ss` gives the observable canonical form, whose ``A`` depends on
    ``den`` only and whose ``B`` holds the numerator; its transpose (the controllable canonical
    form, same transfer function) therefore shares ``A`` and ``B = e_1`` between numerators,
    and the numerators go into the rows of ``C``.
    """
    rows_c, rows_d, A = [], [], None
    for num in nums:
        Ao, Bo, Co, Do = tf_to_ss(num, den)
        A = Ao.T
        rows_c.append(Bo.T)
        rows_d.append(Do)
    B = tf_to_ss([1.0], den)[2].T  # e_1
    return A, B, np.vstack(rows_c), np.vstack(rows_d)


def block_diag_ss(systems):
    """Block-diagonal stack of ``(A, B, C, D)`` systems (inputs and outputs concatenated)."""
    from scipy.linalg import block_diag

    A = block_diag(*[s[0] for s in systems])
    B = block_diag(*[s[1] for s in systems])
    C = block_diag(*[s[2] for s in systems])
    D = block_diag(*[s[3] for s in systems])
    return A, B, C, D


def tilt_from_specific_force(f_x, f_y, g: float = _G, max_tilt=(math.pi / 2, math.pi / 2)):
    """Tilt ``(roll, pitch)`` [rad] whose gravity gives the specific force ``(f_x, f_y)``.

    Solves ``f_x = g sin(theta)`` and ``f_y = -g cos(theta) sin(phi)`` exactly (the x and y
    components of ``R^T (0, 0, -g)`` for Z-Y-X angles, z down), each angle clipped to
    ``max_tilt = (pitch_max, roll_max)`` [rad] and the sines to [-1, 1].

    Examples
    --------
    >>> roll, pitch = tilt_from_specific_force(1.0, 1.0)
    >>> bool(pitch > 0 and roll < 0)   # nose up for f_x > 0, left side down for f_y > 0
    True
    """
    pitch = np.clip(np.arcsin(np.clip(f_x / g, -1.0, 1.0)), -max_tilt[0], max_tilt[0])
    s_roll = -f_y / (g * np.cos(pitch))
    roll = np.clip(np.arcsin(np.clip(s_roll, -1.0, 1.0)), -max_tilt[1], max_tilt[1])
    return roll, pitch


def specific_force_from_tilt(roll, pitch, g: float = _G):
    """``(f_x, f_y)`` [m/s^2] that gravity gives a platform tilted by ``(roll, pitch)`` at rest."""
    return g * np.sin(pitch), -g * np.cos(pitch) * np.sin(roll)


def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]`` (a scalar; faster than ``np.clip`` per sample)."""
    return lo if x < lo else hi if x > hi else x


def limited_rate(target: float, target_prev: float, angle: float, rate: float,
                  rate_max: float, accel_max: float, dt: float) -> float:
    """The next rate of an angle that follows ``target`` with ``|rate| <= rate_max`` and
    ``|d rate / dt| <= accel_max`` (one axis, one sample).

    Exact following (``(target - angle) / dt``) unless a limit binds. Towards the target the
    speed relative to the target is held to ``sqrt(2 accel_max gap)``, where ``gap`` is what
    stays to close if the target keeps its rate: the largest speed from which the angle can
    still brake onto the target; sampling leaves an overshoot of a few ``accel_max dt^2``.
    """
    follow = (target - angle) / dt
    target_rate = (target - target_prev) / dt
    gap = target_prev - angle
    brake = target_rate + math.copysign(math.sqrt(2.0 * accel_max * abs(gap)), gap)
    if (gap > 0.0 and follow > brake) or (gap < 0.0 and follow < brake):
        follow = brake
    step = accel_max * dt
    return clip(clip(follow, -rate_max, rate_max), rate - step, rate + step)


def tilt_target(f_x: float, f_y: float, pitch_max: float, roll_max: float):
    """Scalar :func:`tilt_from_specific_force` (numpy's per-call overhead dominates on scalars)."""
    pitch = clip(math.asin(clip(f_x / _G, -1.0, 1.0)), -pitch_max, pitch_max)
    roll = clip(math.asin(clip(-f_y / (_G * math.cos(pitch)), -1.0, 1.0)), -roll_max, roll_max)
    return roll, pitch

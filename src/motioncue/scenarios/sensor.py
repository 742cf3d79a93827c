"""The virtual sensor: specific force and angular velocity at the driver's eye point.

The thesis (section 6.1, appendix E.1) records the motion cueing reference with "a virtual
sensor placed on the eyepoint of the driver". Here the sensor is a pure function of the
vehicle's rigid-body motion, built on :mod:`motioncue.frames` (eq. 21 of the thesis)::

    omega_IF = E(angles) angles_dot                     frames.angular_velocity(..., "inertial")
    alpha_IF = E angles_ddot + dE/dt angles_dot         frames.angular_acceleration
    f_eye    = R^T (a_cog + alpha x r + omega x (omega x r) - g_vec),  r = R p_eye
                                                        frames.specific_force_at
    omega_eye = E_b(angles) angles_dot                  frames.angular_velocity(..., "body")

Two entry points: :func:`eye_point_motion` takes the derivatives (when they are known
analytically), :func:`eye_point_signals` takes a finely sampled trajectory and obtains them
from interpolating splines (``scipy.interpolate.make_interp_spline``, quintic by default), not
from noisy finite differences.

Default eye point, :data:`DEFAULT_EYE_OFFSET` = ``(0.1, -0.35, -0.6)`` m from the centre of
gravity in the vehicle frame (x forward, y right, z down): the head of the driver of a
left-hand-drive compact car sits about 0.35 m left of the centre line, slightly ahead of the
CoG (front seats of a hatchback are close to the CoG) and 0.6 m above it (CoG about 0.55 m
above the road, seated eye height about 1.15 m).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_interp_spline

from ..errors import ConfigError, InputDataError
from ..frames import GRAVITY, angular_acceleration, angular_velocity, specific_force_at

__all__ = ["DEFAULT_EYE_OFFSET", "eye_point_motion", "eye_point_signals", "eye_offset_tuple",
           "sample_drive"]

#: Eye point relative to the vehicle's centre of gravity in the vehicle frame [m]: 0.1 m
#: forward, 0.35 m left (left-hand drive), 0.6 m up.
DEFAULT_EYE_OFFSET: tuple[float, float, float] = (0.1, -0.35, -0.6)


def eye_offset_tuple(value, field: str = "eye_offset") -> tuple[float, float, float]:
    """Validate an eye offset: three finite numbers [m], each within 5 m of the CoG."""
    expected = "three finite numbers (x forward, y right, z down) [m], each within +-5 m"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, value, expected) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > 5.0):
        raise ConfigError(field, value, expected)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def eye_point_motion(attitude, attitude_rate, attitude_accel, accel,
                     eye_offset=DEFAULT_EYE_OFFSET, g: float = GRAVITY):
    """Specific force and angular velocity at the eye point from known derivatives.

    Parameters
    ----------
    attitude : array_like, shape (n, 3)
        Vehicle ``(roll, pitch, yaw)`` [rad] (Z-Y-X, ``R = Rz Ry Rx`` maps vehicle to ground).
    attitude_rate, attitude_accel : array_like, shape (n, 3)
        Their first and second time derivatives [rad/s], [rad/s^2].
    accel : array_like, shape (n, 3)
        Acceleration of the centre of gravity in the ground frame (z down) [m/s^2].
    eye_offset : array_like, shape (3,)
        Eye point relative to the CoG in the vehicle frame [m].
    g : float
        Gravity [m/s^2].

    Returns
    -------
    f : ndarray, shape (n, 3)
        Specific force at the eye point in the vehicle frame [m/s^2]; ``(0, 0, -g)`` at rest.
    omega : ndarray, shape (n, 3)
        Angular velocity in the vehicle frame [rad/s] (the same at every point of the body).

    Examples
    --------
    >>> import numpy as np
    >>> z = np.zeros((1, 3))
    >>> f, w = eye_point_motion(z, z, z, z)
    >>> np.allclose(f, [[0.0, 0.0, -9.81]]) and np.allclose(w, 0.0)
    True
    """
    att = np.asarray(attitude, dtype=float)
    rate = np.asarray(attitude_rate, dtype=float)
    acc = np.asarray(attitude_accel, dtype=float)
    a_cog = np.asarray(accel, dtype=float)
    offset = np.asarray(eye_offset_tuple(eye_offset))
    omega_if = angular_velocity(att, rate, frame="inertial")
    alpha_if = angular_acceleration(att, rate, acc)
    f = specific_force_at(offset, att, omega_if, alpha_if, a_cog, g)
    omega = angular_velocity(att, rate, frame="body")
    return f, omega


def _check_rows(field: str, arr: np.ndarray, n: int, width: int | None):
    shape_ok = arr.ndim == 1 if width is None else (arr.ndim == 2 and arr.shape[1] == width)
    if not shape_ok or arr.shape[0] != n:
        want = f"({n},)" if width is None else f"({n}, {width})"
        raise InputDataError(field, f"has shape {arr.shape}, expected {want}")
    bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
    if np.any(bad):
        row = int(np.argmax(bad))
        raise InputDataError(field, "is not finite", row=row, value=arr[row].tolist())


def eye_point_signals(t, position, attitude, eye_offset=DEFAULT_EYE_OFFSET, *, t_out=None,
                      order: int = 5, g: float = GRAVITY):
    """Specific force and angular velocity at the eye point from a sampled trajectory.

    The CoG position and the attitude are interpolated by splines of degree ``order``; their
    derivatives give the velocity, acceleration, Euler rates and Euler accelerations that
    :func:`eye_point_motion` needs. Sample finely (the maneuvers use 1 kHz, the lap 200 Hz):
    the spline's second derivative converges as ``dt^(order - 1)``. The yaw angle is
    unwrapped first, so a yaw that jumps by 2 pi between samples is fine.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing sample times [s].
    position : array_like, shape (n, 2) or (n, 3)
        CoG position in the ground frame (x north, y east, z down) [m]; z = 0 if (n, 2).
    attitude : array_like, shape (n, 3)
        ``(roll, pitch, yaw)`` [rad].
    eye_offset : array_like, shape (3,)
        Eye point relative to the CoG in the vehicle frame [m].
    t_out : array_like, shape (m,), optional
        Times at which to evaluate [s] (within ``[t[0], t[-1]]``); default ``t``.
    order : int
        Spline degree, 3 or 5.
    g : float
        Gravity [m/s^2].

    Returns
    -------
    f : ndarray, shape (m, 3)
        Specific force at the eye point in the vehicle frame [m/s^2].
    omega : ndarray, shape (m, 3)
        Angular velocity in the vehicle frame [rad/s].

    Raises
    ------
    InputDataError
        If an array has the wrong shape, a non-finite entry, or time does not increase
        (the message names the array and the first bad row).
    ConfigError
        If ``order`` is not 3 or 5, or ``t_out`` leaves the sampled interval.
    """
    if order not in (3, 5):
        raise ConfigError("order", order, "3 or 5 (cubic or quintic spline)")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < order + 2:
        raise InputDataError("t", f"has shape {t.shape}, expected (n,) with n >= {order + 2}")
    n = t.size
    _check_rows("t", t, n, None)
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 1
        raise InputDataError("t", "does not increase strictly", row=row, value=float(t[row]))
    pos = np.asarray(position, dtype=float)
    if pos.ndim == 2 and pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(n)])
    _check_rows("position", pos, n, 3)
    att = np.asarray(attitude, dtype=float)
    _check_rows("attitude", att, n, 3)
    att = att.copy()
    att[:, 2] = np.unwrap(att[:, 2])
    tq = t if t_out is None else np.asarray(t_out, dtype=float)
    span = 1e-9 * max(1.0, abs(t[-1]))
    if tq.ndim != 1 or tq.size == 0 or tq.min() < t[0] - span or tq.max() > t[-1] + span:
        raise ConfigError("t_out", f"[{tq.min():g}, {tq.max():g}] s" if tq.size else tq,
                          f"times within the sampled interval [{t[0]:g}, {t[-1]:g}] s")
    spline_pos = make_interp_spline(t, pos, k=order, axis=0)
    spline_att = make_interp_spline(t, att, k=order, axis=0)
    accel = spline_pos.derivative(2)(tq)
    angles = spline_att(tq)
    rates = spline_att.derivative(1)(tq)
    accels = spline_att.derivative(2)(tq)
    return eye_point_motion(angles, rates, accels, accel, eye_offset, g)


def sample_drive(t, position, attitude, eye_offset, t_out):
    """A simulated drive at its output times: the eye point's signals and the body's pose.

    Parameters
    ----------
    t : array_like, shape (n,)
        The simulation's sample times [s].
    position : array_like, shape (n, 2)
        CoG on the ground (x north, y east) [m].
    attitude : array_like, shape (n, 3)
        ``(roll, pitch, yaw)`` [rad].
    eye_offset : array_like, shape (3,)
        Eye point relative to the CoG in the vehicle frame [m].
    t_out : array_like, shape (m,)
        Output times [s].

    Returns
    -------
    f, omega : ndarray, shape (m, 3)
        :func:`eye_point_signals` at ``t_out``.
    attitude_out : ndarray, shape (m, 3)
        The attitude, linearly interpolated at ``t_out`` [rad].
    position_out : ndarray, shape (m, 2)
        The ground position, linearly interpolated at ``t_out`` [m].
    """
    f, omega = eye_point_signals(t, position, attitude, eye_offset, t_out=t_out)
    attitude_out = np.column_stack([np.interp(t_out, t, attitude[:, k]) for k in range(3)])
    position_out = np.column_stack([np.interp(t_out, t, position[:, k]) for k in range(2)])
    return f, omega, attitude_out, position_out

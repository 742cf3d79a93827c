"""Small input checks shared by every configuration and data reader.

They turn a wrong value into a :class:`~motioncue.errors.ConfigError` that names the field,
instead of letting numpy or CasADi fail later with an unrelated message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .errors import ConfigError, InputDataError


def finite_float(field: str, value: Any, *, unit: str = "", source: str | None = None) -> float:
    """Return ``value`` as a finite float or raise :class:`ConfigError`."""
    expected = f"a finite number{f' [{unit}]' if unit else ''}"
    if isinstance(value, bool):
        raise ConfigError(field, value, expected, source)
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, expected, source) from None
    if not math.isfinite(out):
        raise ConfigError(field, value, expected, source)
    return out


def positive_float(field: str, value: Any, *, unit: str = "", allow_zero: bool = False,
                   source: str | None = None) -> float:
    """Return ``value`` as a finite float > 0 (or >= 0) or raise :class:`ConfigError`."""
    out = finite_float(field, value, unit=unit, source=source)
    if out < 0 or (out == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(field, value, f"a finite number {bound}{f' [{unit}]' if unit else ''}", source)
    return out


def fraction(field: str, value: Any, *, source: str | None = None) -> float:
    """Return ``value`` as a finite float in (0, 1] or raise :class:`ConfigError`."""
    out = finite_float(field, value, source=source)
    if not 0.0 < out <= 1.0:
        raise ConfigError(field, value, "a fraction in (0, 1]", source)
    return out


def positive_int(field: str, value: Any, *, minimum: int = 1, maximum: int | None = None,
                 why: str = "", source: str | None = None) -> int:
    """Return ``value`` as an int >= ``minimum`` (and <= ``maximum``, ``why`` saying what the
    ceiling is for) or raise :class:`ConfigError`."""
    want = f"an integer >= {minimum}" if maximum is None else \
        f"an integer from {minimum} to {maximum}" + (f" ({why})" if why else "")
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(field, value, want, source)
    if value < minimum or (maximum is not None and value > maximum):
        raise ConfigError(field, value, want, source)
    return int(value)


#: Most shooting intervals an MPC's horizon may have: 10 s at 100 Hz. The step time grows
#: with N (the NMPC: 24 ms at N = 200 on the test VM) and the problem's memory with it (a
#: horizon of 10**6 took the test VM's 23 GB while the NMPC's problem was being built), so a
#: larger one is a typing error, not a real-time controller.
MAX_HORIZON_STEPS = 1000
MAX_HORIZON_WHY = "the horizon's intervals: 10 s at 100 Hz; the step time and the memory grow with them"


def horizon_steps(field: str, value: Any, *, minimum: int = 1, source: str | None = None) -> int:
    """Return ``value`` as a number of horizon intervals, ``minimum`` to
    :data:`MAX_HORIZON_STEPS`, or raise :class:`ConfigError`."""
    return positive_int(field, value, minimum=minimum, maximum=MAX_HORIZON_STEPS,
                        why=MAX_HORIZON_WHY, source=source)


def choice(field: str, value: Any, allowed: Iterable[str], source: str | None = None) -> str:
    """Return ``value`` if it is one of ``allowed`` or raise :class:`ConfigError`."""
    allowed = tuple(allowed)
    if value not in allowed:
        raise ConfigError(field, value, "one of " + ", ".join(repr(a) for a in allowed), source)
    return value


def finite_array(field: str, value: Any, shape: tuple[int | None, ...] | None = None, *,
                 unit: str = "", source: str | None = None) -> np.ndarray:
    """Return ``value`` as a float array of ``shape`` (``None`` = any length) with finite entries."""
    want = "an array" if shape is None else "an array of shape (" + ", ".join(
        "n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    want += f" of finite numbers{f' [{unit}]' if unit else ''}"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, value, want, source) from None
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape)):
            raise ConfigError(field, value, want, source)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(field, value, want, source)
    return arr


def signal_pair(f: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
    """``f`` and ``omega`` as finite float arrays of one shape ``(n, 3)`` (the batch input of
    the filter MCAs' ``simulate``), else :class:`~motioncue.errors.InputDataError` naming the
    array, the first bad row and column and the value."""
    f = np.asarray(f, dtype=float)
    omega = np.asarray(omega, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3 or omega.shape != f.shape:
        raise InputDataError("f/omega", f"must both have shape (n, 3), got {f.shape}, "
                             f"{omega.shape}")
    for name, arr in (("f", f), ("omega", omega)):
        bad = ~np.isfinite(arr)
        if bad.any():
            row, col = (int(i) for i in np.argwhere(bad)[0])
            raise InputDataError(name, f"is not finite (NaN or inf) in column {col}", row=row,
                                 value=float(arr[row, col]))
    return f, omega

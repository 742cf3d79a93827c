"""The signed axis map, per-axis gain and clip limit of the telemetry (``input.axis_map``,
``input.axis_gain``, ``input.axis_limit``; ``motioncue serve --axis-map`` ...).

A game or an installation whose axes or signs differ from what its format's description
assumes is corrected without code: each of the six channels (specific force x, y, z, angular
rate roll, pitch, yaw, in motioncue's vehicle frame: x forward, y right, z down) takes a
signed channel of the converted telemetry, then a gain and a clip limit. The
:class:`~motioncue.server.packets.TelemetryAdapter` applies :class:`AxisMap` before the MCA.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import finite_float
from ..errors import ConfigError
from ..frames import GRAVITY

__all__ = ["AXIS_NAMES", "AxisMap", "MAX_AXIS_GAIN", "parse_axis_map", "parse_axis_gain", "parse_axis_limit"]

#: The six telemetry channels: specific force along x, y, z and angular rate about x (roll),
#: y (pitch), z (yaw), motioncue's vehicle frame (x forward, y right, z down).
AXIS_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")

#: Other names of the telemetry channels in ``input.axis_*`` (the plots' names).
_AXIS_ALIASES = {"f_x": "x", "f_y": "y", "f_z": "z", "omega_x": "roll", "omega_y": "pitch", "omega_z": "yaw"}
#: The largest per-axis gain accepted [-].
MAX_AXIS_GAIN = 10.0


def _axis_name(name: str, value: Any, text: Any, source: str | None) -> str:
    key = str(text).strip().lower()
    key = _AXIS_ALIASES.get(key, key)
    if key not in AXIS_NAMES:
        raise ConfigError(name, value, f"channels named {', '.join(AXIS_NAMES)} (or f_x .. omega_z), "
                          f"not {text!r}", source)
    return key


def _axis_items(name: str, value: Any, source: str | None) -> list[tuple[str, Any]]:
    """``(channel, value)`` pairs of ``"x=a, yaw=b"``, a table or a list of six."""
    if isinstance(value, str):
        items = []
        for part in (p for p in value.split(",") if p.strip()):
            key, sep, v = part.partition("=")
            if not sep:
                raise ConfigError(name, value, "comma-separated CHANNEL=VALUE items, e.g. 'x=-y,y=x'", source)
            items.append((key, v.strip()))
    elif isinstance(value, dict):
        items = list(value.items())
    elif isinstance(value, (list, tuple)) and len(value) == 6:
        items = list(zip(AXIS_NAMES, value))
    else:
        raise ConfigError(name, value, "a table or 'CHANNEL=VALUE,...' over x, y, z, roll, pitch, yaw, "
                          "or a list of six", source)
    out, seen = [], set()
    for key, v in items:
        axis = _axis_name(name, value, key, source)
        if axis in seen:
            raise ConfigError(name, value, f"each channel once ({axis} is given twice)", source)
        seen.add(axis)
        out.append((axis, v))
    return out


def parse_axis_map(name: str, value: Any, source: str | None) -> tuple[str, ...]:
    """The signed source of each channel, e.g. ``('+x', '-y', ...)``; forces from forces,
    rates from rates, every source once."""
    mapping = {a: "+" + a for a in AXIS_NAMES}
    for axis, v in _axis_items(name, value, source):
        text = str(v).strip().lower()
        sign = "-" if text.startswith("-") else "+"
        src = _axis_name(name, value, text.lstrip("+-").strip(), source)
        if (AXIS_NAMES.index(src) < 3) != (AXIS_NAMES.index(axis) < 3):
            raise ConfigError(name, value, f"forces mapped from forces and rates from rates "
                              f"({axis} = {text})", source)
        mapping[axis] = sign + src
    used = [m[1:] for m in mapping.values()]
    for src in AXIS_NAMES:
        if used.count(src) > 1:
            raise ConfigError(name, value, f"a permutation: every channel the source of one channel "
                              f"({src} is used {used.count(src)} times; map the others too)", source)
    return tuple(mapping[a] for a in AXIS_NAMES)


def parse_axis_gain(name: str, value: Any, source: str | None) -> tuple[float, ...]:
    gains = dict.fromkeys(AXIS_NAMES, 1.0)
    for axis, v in _axis_items(name, value, source):
        g = finite_float(f"{name}.{axis}", v, source=source)
        if not 0.0 <= g <= MAX_AXIS_GAIN:
            raise ConfigError(f"{name}.{axis}", v, f"a gain in [0, {MAX_AXIS_GAIN:g}] [-]", source)
        gains[axis] = g
    return tuple(gains[a] for a in AXIS_NAMES)


def parse_axis_limit(name: str, value: Any, source: str | None) -> tuple[float | None, ...]:
    limits: dict[str, float | None] = dict.fromkeys(AXIS_NAMES)
    for axis, v in _axis_items(name, value, source):
        if v is None or (isinstance(v, str) and v.strip().lower() in ("none", "inf", "")):
            continue
        unit = "m/s^2" if AXIS_NAMES.index(axis) < 3 else "rad/s"
        try:
            lim = float(v) if not isinstance(v, bool) else float("nan")
        except (TypeError, ValueError):
            lim = float("nan")
        if lim == float("inf"):
            continue
        if not (lim > 0.0 and lim < float("inf")):
            raise ConfigError(f"{name}.{axis}", v, f"a limit > 0 [{unit}], or none", source)
        limits[axis] = lim
    return tuple(limits[a] for a in AXIS_NAMES)


@dataclass(frozen=True)
class AxisMap:
    """A signed axis map, then a gain and a clip limit per channel (``input.axis_*``).

    Attributes
    ----------
    source : tuple of 6 str
        For each channel of :data:`AXIS_NAMES`, the signed channel of the converted telemetry
        it takes: ``"+x"``, ``"-y"``, ... (forces from forces, rates from rates).
    gain : tuple of 6 float
        Multiplies each channel after the map and the lever arm [-] (the specific force's
        deviation from rest, ``f - (0, 0, -g)``, so a gain never scales gravity).
    limit : tuple of 6 (float or None)
        Clips each channel's magnitude after the gain (force deviation from rest [m/s^2],
        rate [rad/s]); None: no clip.

    Notes
    -----
    The map acts on the deviation from rest, so flipping ``z`` flips the heave acceleration
    and keeps gravity pointing down; the angular acceleration a format carries (BNG1) is
    mapped like the rates. Order in the adapter: decode, map, lever arm, plausibility bounds,
    gain, limit.
    """

    source: tuple = ("+x", "+y", "+z", "+roll", "+pitch", "+yaw")
    gain: tuple = (1.0,) * 6
    limit: tuple = (None,) * 6

    @property
    def identity(self) -> bool:
        """Whether the map changes nothing (then the adapter skips it: bit-identical)."""
        return (self.source == AxisMap.source and all(g == 1.0 for g in self.gain)
                and all(lim is None for lim in self.limit))

    def _indices(self) -> tuple[np.ndarray, np.ndarray]:
        idx = np.array([AXIS_NAMES.index(s[1:]) for s in self.source])
        sign = np.array([-1.0 if s[0] == "-" else 1.0 for s in self.source])
        return idx, sign

    def remap(self, f, omega, alpha, g: float = GRAVITY):
        """The signed map of ``(f, omega, alpha)``; ``alpha`` may be None."""
        idx, sign = self._indices()
        rest = np.array([0.0, 0.0, -g])
        v = np.concatenate([np.asarray(f, dtype=float) - rest, np.asarray(omega, dtype=float)])
        v = sign * v[idx]
        if alpha is not None:
            a = np.concatenate([np.zeros(3), np.asarray(alpha, dtype=float)])
            alpha = (sign * a[idx])[3:]
        return v[:3] + rest, v[3:], alpha

    def scale(self, f, omega, g: float = GRAVITY):
        """Gain, then the clip limit, of ``(f, omega)``."""
        rest = np.array([0.0, 0.0, -g])
        v = np.asarray(self.gain) * np.concatenate([np.asarray(f, dtype=float) - rest,
                                                     np.asarray(omega, dtype=float)])
        lim = np.array([np.inf if x is None else x for x in self.limit])
        v = np.clip(v, -lim, lim)
        return v[:3] + rest, v[3:]

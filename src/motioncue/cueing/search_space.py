"""Declared search spaces: which config fields `motioncue tune` may change, and over what range.

A :class:`Param` is one dimension of the search: a name (what Optuna and the preset file
call it), a range, a log scale where the parameter is a frequency or a weight, and the config
field(s) it sets. A target is a dotted path into the MCA's config dataclass, with an index for
per-axis tuples: ``"gain"``, ``"hp_frequency[2]"``, ``"weights.perceived_rate[0]"``. Several
targets share one sampled value (surge and sway of a symmetric platform, say), which keeps
the search small.

:meth:`SearchSpace.validate` checks every range and resolves every target against a config
instance, so a bad range or a renamed config field is refused with one line before any
simulation runs.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError

__all__ = ["Param", "SearchSpace", "parse_target", "get_target", "set_target", "mode_washout_space",
           "TILT_MODES"]

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Param:
    """One tunable dimension."""

    name: str
    """Name in the study and the preset file, e.g. ``"hp_frequency.xy"``."""
    low: float
    """Lower bound [unit of the field]."""
    high: float
    """Upper bound [unit of the field]."""
    log: bool = False
    """Sample on a log scale (frequencies, weights)."""
    targets: tuple[str, ...] = ()
    """Config paths set to the sampled value; empty: the name itself is the path."""
    doc: str = ""
    """What the parameter is, with its unit."""

    @property
    def paths(self) -> tuple[str, ...]:
        return self.targets or (self.name,)


@dataclass(frozen=True)
class SearchSpace:
    """The tunable parameters of one MCA."""

    mca: str
    """Name for :func:`motioncue.cueing.make`."""
    params: tuple[Param, ...]
    """The dimensions, in a fixed order (the order Optuna samples them)."""
    builder_options: dict[str, Any] = field(default_factory=dict)
    """Options for the MCA's builder when tuning (e.g. ``tune=False``: no per-drive fit)."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise ConfigError(f"{self.mca} search space parameter", name,
                          "one of " + ", ".join(self.names))

    def subset(self, names) -> "SearchSpace":
        """Only the parameters ``names`` (unknown names refused)."""
        keep = [self.param(n) for n in names]
        return dataclasses.replace(self, params=tuple(keep))

    def with_range(self, name: str, low: float, high: float) -> "SearchSpace":
        """The same space with parameter ``name``'s range replaced."""
        p = self.param(name)
        params = tuple(dataclasses.replace(q, low=float(low), high=float(high)) if q is p else q
                       for q in self.params)
        return dataclasses.replace(self, params=params)

    def validate(self, config=None) -> None:
        """Raise ConfigError (one line) for a bad range, a duplicate name or, when ``config``
        is given, a target that is not a numeric field of it."""
        seen: set[str] = set()
        if not self.params:
            raise ConfigError(f"{self.mca} search space", "()", "at least one parameter")
        for p in self.params:
            where = f"{self.mca} search space parameter {p.name!r}"
            if p.name in seen:
                raise ConfigError(where, p.name, "a name used once")
            seen.add(p.name)
            lo, hi = p.low, p.high
            if not (isinstance(lo, (int, float)) and isinstance(hi, (int, float))
                    and math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigError(f"{where} range", (lo, hi), "finite bounds with low < high")
            if p.log and lo <= 0:
                raise ConfigError(f"{where} range", (lo, hi), "low > 0 on a log scale")
            if config is not None:
                for path in p.paths:
                    value = get_target(config, path, owner=where)
                    if isinstance(value, bool) or not isinstance(value, (int, float)):
                        raise ConfigError(f"{where} target {path!r}", value,
                                          f"a numeric field of {type(config).__name__}")

    def suggest(self, trial) -> dict[str, float]:
        """Sample every parameter on an Optuna trial."""
        return {p.name: float(trial.suggest_float(p.name, p.low, p.high, log=p.log)) for p in self.params}

    def distributions(self) -> dict[str, Any]:
        """Optuna distributions, for trials told without sampling (resumed trials)."""
        from optuna.distributions import FloatDistribution

        return {p.name: FloatDistribution(p.low, p.high, log=p.log) for p in self.params}

    def apply(self, config, values: dict[str, float]):
        """``config`` with every target of every parameter in ``values`` set."""
        for name, value in values.items():
            for path in self.param(name).paths:
                config = set_target(config, path, float(value))
        return config

    def values_of(self, config) -> dict[str, float]:
        """The inverse of :meth:`apply`: each parameter's value in ``config``, clipped into
        its range.

        A parameter with several targets takes its first target's value (the others are
        the same on the shipped presets; :meth:`represents` says whether they are).
        """
        out = {}
        for p in self.params:
            value = float(get_target(config, p.paths[0], owner=f"{self.mca} search space parameter {p.name!r}"))
            out[p.name] = min(max(value, float(p.low)), float(p.high))
        return out

    def represents(self, config) -> bool:
        """True when :meth:`values_of` loses nothing: applying it gives ``config`` back
        (no value clipped, targets sharing a parameter equal)."""
        try:
            return bool(self.apply(config, self.values_of(config)) == config)
        except (ValueError, TypeError):  # a field whose == is not a bool (an array)
            return False

    def to_overrides(self, config, values: dict[str, float]) -> dict[str, Any]:
        """The top-level config fields that ``values`` change, with their new values: what
        a preset file stores."""
        new = self.apply(config, values)
        out = {}
        for name in values:
            for path in self.param(name).paths:
                top = parse_target(path)[0][0]
                out[top] = getattr(new, top)
        return out


def parse_target(path: str) -> list[tuple[str, int | None]]:
    """``"a.b[2]"`` -> ``[("a", None), ("b", 2)]``."""
    parts = []
    for seg in str(path).split("."):
        m = _SEGMENT.match(seg)
        if m is None:
            raise ConfigError("search space target", path, "a dotted field path like 'weights.legs' or "
                              "'hp_frequency[2]'")
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return parts


def _field(obj, name: str, path: str, owner: str):
    if not dataclasses.is_dataclass(obj) or name not in {f.name for f in dataclasses.fields(obj)}:
        allowed = (", ".join(f.name for f in dataclasses.fields(obj)) if dataclasses.is_dataclass(obj)
                   else "none (not a config dataclass)")
        raise ConfigError(f"{owner} target {path!r}", name,
                          f"a field of {type(obj).__name__}: {allowed}")
    return getattr(obj, name)


def get_target(config, path: str, owner: str = "search space") -> Any:
    """The value at ``path`` in ``config``."""
    obj = config
    for name, index in parse_target(path):
        obj = _field(obj, name, path, owner)
        if index is not None:
            if not isinstance(obj, (tuple, list)) or index >= len(obj):
                raise ConfigError(f"{owner} target {path!r}", obj, f"a tuple with an element {index}")
            obj = obj[index]
    return obj


def set_target(config, path: str, value: Any, owner: str = "search space"):
    """A copy of ``config`` (frozen dataclasses, replaced) with ``path`` set to ``value``."""
    (name, index), rest = parse_target(path)[0], parse_target(path)[1:]
    current = _field(config, name, path, owner)
    if index is not None:
        if not isinstance(current, (tuple, list)) or index >= len(current):
            raise ConfigError(f"{owner} target {path!r}", current, f"a tuple with an element {index}")
        items = list(current)
        items[index] = (set_target(items[index], ".".join(_fmt(s) for s in rest), value, owner)
                        if rest else value)
        new = tuple(items)
    elif rest:
        new = set_target(current, ".".join(_fmt(s) for s in rest), value, owner)
    else:
        new = value
    return dataclasses.replace(config, **{name: new})


def _fmt(seg: tuple[str, int | None]) -> str:
    return seg[0] if seg[1] is None else f"{seg[0]}[{seg[1]}]"


#: The two tilt-coordinated modes of the optimal and adaptive washouts (per-mode configs).
TILT_MODES = ("pitch_surge", "roll_sway")


def mode_washout_space(mca: str, gain: tuple[float, float], tilt, heave) -> SearchSpace:
    """The search space of a washout configured per mode (the optimal and adaptive filters).

    The overall gain (linear scale), then one parameter per entry of ``tilt`` shared by the two
    tilt modes (:data:`TILT_MODES`, which a symmetric platform treats alike), then the heave
    mode's own; every mode parameter on a log scale. The builder's per-drive gain fit is off
    (``tune=False``): the search sets the gain.

    Parameters
    ----------
    mca : str
        The MCA's name for :func:`motioncue.cueing.make`.
    gain : (float, float)
        Range of ``gain`` [-].
    tilt, heave : sequence of (field, low, high, doc)
        Fields of the mode configs, their ranges [unit of the field] and what they are; the
        parameters are named ``tilt.<field>`` and ``heave.<field>``.
    """
    params = [Param("gain", *gain, doc="overall input gain [-]")]
    params += [Param(f"tilt.{name}", low, high, log=True,
                     targets=tuple(f"{mode}.{name}" for mode in TILT_MODES), doc=doc)
               for name, low, high, doc in tilt]
    params += [Param(f"heave.{name}", low, high, log=True, targets=(f"heave.{name}",), doc=doc)
               for name, low, high, doc in heave]
    return SearchSpace(mca, tuple(params), builder_options={"tune": False})

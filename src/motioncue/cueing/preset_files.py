"""Preset files: a tuned MCA as TOML, for ``make(name, preset=FILE)`` and ``--preset FILE``.

A preset file looks like::

    mca = "classical"

    [builder]            # options of the MCA's builder (here: no per-drive fit)
    tune = false

    [params]             # config fields, replacing the builder's defaults
    gain = 0.81
    hp_frequency = [1.2, 1.2, 3.0]

    [params.pitch_surge] # a nested config (e.g. the optimal washout's modes): only the given
    r_position = 2.0     # fields are replaced

    [tune]               # how it was made (informational)
    train = ["slalom", "braking"]
    trials = 40
    seed = 0
    score = 0.62

Unknown ``params`` names are refused with one line naming the config class and its fields.
TOML has no null: a field that may be None (e.g. a constraint that is off) is written and read
as the string ``"none"``.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import tomllib
import typing
from functools import cache
from pathlib import Path
from typing import Any

from ..errors import ConfigError, InputDataError

__all__ = ["write_preset", "read_preset", "apply_params", "apply_nested", "make_from_preset",
           "to_toml_value", "is_preset_file"]

#: how a preset file spells None (TOML has no null)
NONE = "none"


def is_preset_file(value) -> bool:
    """True when ``value`` is a path-like ending in ``.toml`` (a preset file, not a preset name)."""
    return isinstance(value, (str, Path)) and str(value).lower().endswith(".toml")


def to_toml_value(value: Any) -> Any:
    """A config value as TOML can hold it: tuples as lists, dataclasses as tables, None as
    :data:`NONE`."""
    if value is None:
        return NONE
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_toml_value(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [to_toml_value(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError("preset value", value, "a finite number")
    return value


def write_preset(path, mca: str, params: dict[str, Any], *, builder: dict[str, Any] | None = None,
                 tune: dict[str, Any] | None = None) -> Path:
    """Write a preset file; ``params`` maps config field names to values (dataclasses become
    tables)."""
    import tomli_w

    doc: dict[str, Any] = {"mca": mca}
    if builder:
        doc["builder"] = {k: to_toml_value(v) for k, v in builder.items()}
    doc["params"] = {k: to_toml_value(v) for k, v in params.items()}
    if tune:
        doc["tune"] = {k: to_toml_value(v) for k, v in tune.items() if v is not None}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(doc))
    return path


def read_preset(path) -> dict[str, Any]:
    """The parsed preset file, checked for ``mca`` (a string) and ``params`` (a table)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("preset", str(path), "an existing preset TOML file")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputDataError("preset", f"is not valid TOML ({exc})", source=str(path)) from None
    if not isinstance(data.get("mca"), str):
        raise ConfigError("preset mca", data.get("mca"), "an MCA name (mca = \"classical\")", source=str(path))
    for key in ("params", "builder", "tune"):
        if not isinstance(data.get(key, {}), dict):
            raise ConfigError(f"preset {key}", data.get(key), "a table", source=str(path))
    data.setdefault("params", {})
    data.setdefault("builder", {})
    return data


@cache
def _optional_fields(cls) -> frozenset[str]:
    """Names of the fields of the dataclass ``cls`` whose type admits None."""
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):   # an annotation that does not resolve: no field is
        return frozenset()           # optional, and "none" reaches the config's own check
    return frozenset(name for name, t in hints.items() if type(None) in typing.get_args(t))


def _coerce(current: Any, value: Any, where: str, source: str | None, optional: bool = False):
    """``value`` from TOML in the shape of the config's ``current`` value; :data:`NONE` is
    None for a field that may be None."""
    if optional and (value is None or (isinstance(value, str) and value.strip().lower() == NONE)):
        return None
    if dataclasses.is_dataclass(current) and not isinstance(current, type):
        if not isinstance(value, dict):
            raise ConfigError(where, value, f"a table of {type(current).__name__} fields", source=source)
        return apply_params(current, value, where, source)
    if isinstance(value, dict) and current is not None:
        raise ConfigError(where, value, f"a {type(current).__name__}, not a table of fields",
                          source=source)
    if isinstance(current, tuple) and isinstance(value, list):
        return tuple(value)
    return value


def apply_params(config, params: dict[str, Any], owner: str = "preset params", source: str | None = None):
    """``config`` with the fields in ``params`` replaced (nested tables into nested configs)."""
    names = [f.name for f in dataclasses.fields(config)]
    optional = _optional_fields(type(config))
    changes = {}
    for key, value in params.items():
        if key not in names:
            raise ConfigError(f"{owner}.{key}", value, f"a field of {type(config).__name__}: "
                              + ", ".join(names), source=source)
        changes[key] = _coerce(getattr(config, key), value, f"{owner}.{key}", source,
                               optional=key in optional)
    return dataclasses.replace(config, **changes)


def _config_of(mca, name: str, source: str | None = None):
    config = getattr(mca, "config", None)
    if config is None or not dataclasses.is_dataclass(config):
        raise ConfigError("preset mca", name, "an MCA with a config dataclass", source=source)
    return config


def _rebuilt(mca, config, platform):
    """An MCA of ``mca``'s class on ``config``."""
    cls = type(mca)
    kwargs = {"platform": platform} if "platform" in inspect.signature(cls).parameters else {}
    return cls(config, **kwargs)


def apply_nested(mca, name: str, options: dict[str, Any], platform):
    """``mca`` rebuilt with dotted options ``{"constraints.perceived_yaw": None, ...}``
    replacing fields of its config's nested configs (``make(name, **options)``, ``--mca-opt``).

    Raises
    ------
    ConfigError
        Naming ``name.KEY`` for a field the config does not have, or a value it refuses.
    """
    params: dict[str, Any] = {}
    for key, value in options.items():
        *path, leaf = key.split(".")
        node = params
        for part in path:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{name}.{key}", value, f"one value per field ({part} is set twice)")
        node[leaf] = value
    return _rebuilt(mca, apply_params(_config_of(mca, name), params, owner=name), platform)


def make_from_preset(builder, name: str, path, platform, dt: float, scenario=None, reference=None,
                     **options):
    """The MCA ``name`` built by ``builder`` with the preset file ``path`` applied."""
    path = Path(path)
    data = read_preset(path)
    if data["mca"] != name:
        raise ConfigError("preset mca", data["mca"], f"{name!r} (the MCA asked for)", source=str(path))
    mca = builder(platform, dt, scenario=scenario, reference=reference, **{**data["builder"], **options})
    config = apply_params(_config_of(mca, name, str(path)), data["params"], source=str(path))
    return _rebuilt(mca, config, platform)

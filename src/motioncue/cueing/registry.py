"""Build any MCA by name, as the CLI, the comparison study and the server do.

This is the one list of MCA names: the CLI's ``--mca`` choices and the server's ``mca`` field
read :func:`names` when they are used, so an MCA added with :func:`register` is accepted by
``make``, ``motioncue run --mca`` and a server config alike.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .._validate import choice

__all__ = ["NAMES", "BUILTIN_NAMES", "names", "make", "register", "allowed_options",
           "check_options"]

#: The MCAs that come with motioncue (their builders register when first needed).
BUILTIN_NAMES = ("null", "direct", "classical", "optimal", "adaptive", "lmpc", "nmpc", "oracle")
#: Built-in MCAs that need the whole drive beforehand, so the real-time server cannot run them.
_OFFLINE = {"oracle"}
#: MCAs whose builder takes the dotted options of make() itself (the oracle hands them to the
#: NMPC whose problem it solves; it has no config of its own to apply them to).
_FORWARDS_NESTED: set[str] = set()

_BUILDERS: dict[str, Callable[..., Any]] = {}


def register(name: str, *, realtime: bool = True, forwards_nested: bool = False):
    """Decorator: ``builder(platform, dt, scenario, reference, **options) -> MCA``.

    ``name`` becomes one of :func:`names` (for :func:`make`, the CLI and the server); a
    built-in name is replaced. ``realtime=False`` marks an MCA that needs the whole drive
    beforehand (offline only: the server refuses it). ``forwards_nested=True``: the builder
    gets the dotted options (``constraints.attitude_limit``) among its keywords, instead of
    :func:`make` applying them to the built MCA's config afterwards.
    """
    if not isinstance(name, str) or not name.isidentifier():
        from ..errors import ConfigError

        raise ConfigError("name", name, "an MCA name made of letters, digits and _")

    def deco(fn):
        if name in _BUILDERS and fn.__module__ == f"{__package__}.builders":
            return fn  # the built-in builders load late: a user's replacement made before stays
        _BUILDERS[name] = fn
        for flags, on in ((_OFFLINE, not realtime), (_FORWARDS_NESTED, forwards_nested)):
            (flags.add if on else flags.discard)(name)
        return fn

    return deco


def names(realtime: bool = False) -> tuple[str, ...]:
    """The MCA names :func:`make` knows: the built-in ones, then those added by :func:`register`.

    ``realtime=True`` leaves out the offline ones (the oracle), which the server cannot run.
    """
    every = BUILTIN_NAMES + tuple(n for n in _BUILDERS if n not in BUILTIN_NAMES)
    return tuple(n for n in every if not (realtime and n in _OFFLINE))


def __getattr__(name: str) -> Any:
    if name == "NAMES":
        return names()  # read at each use: register() adds to it
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@register("null")
def _null(platform, dt, scenario=None, reference=None):
    from .trivial import NullMCA

    return NullMCA(dt=dt)


@register("direct")
def _direct(platform, dt, scenario=None, reference=None):
    from .trivial import DirectConfig, DirectMCA

    return DirectMCA(DirectConfig(dt=dt))


def make(name: str, platform=None, dt: float = 0.01, scenario=None, reference=None, **options):
    """The MCA called ``name`` for ``platform`` at sample time ``dt`` [s].

    Parameters
    ----------
    name : str
        One of :func:`names`.
    platform : StewartPlatform, optional
        Default: the "davsi" preset.
    dt : float
        Sample time [s].
    scenario : Scenario, optional
        The drive the MCA will run on; filter MCAs are tuned to it (the thesis tunes the
        classical washout to each maneuver), MPCs ignore it.
    reference : ReferenceConfig, optional
        Scaling and prediction settings, for MCAs that tune against the scaled input.
    **options
        Passed to the builder (e.g. ``horizon=100`` for the MPCs); a name the builder does not
        take raises :class:`~motioncue.errors.ConfigError` listing the allowed ones
        (:func:`allowed_options`).
        ``preset`` naming a ``.toml`` file loads a preset written by ``motioncue tune``
        (:mod:`motioncue.cueing.preset_files`): its ``mca`` must be ``name``, its ``[builder]``
        options are passed to the builder and its ``[params]`` replace config fields (an unknown
        field is refused). Any other ``preset`` (e.g. ``"davsi"``) is the builder's named preset.
        A dotted name replaces a field of a nested config after the builder has run, e.g.
        ``make("nmpc", **{"constraints.perceived_yaw": None})``.
    """
    from .preset_files import apply_nested, is_preset_file, make_from_preset

    builder = _builder(name)
    preset = options.get("preset")
    from_file = preset is not None and is_preset_file(preset)
    if from_file:
        options = {k: v for k, v in options.items() if k != "preset"}
    check_options(name, options)
    if platform is None:
        from ..platform import StewartPlatform

        platform = StewartPlatform.preset("davsi")
    # dotted options replace fields of the built MCA's config, unless the builder takes them
    nested = {} if name in _FORWARDS_NESTED else {k: v for k, v in options.items() if "." in k}
    options = {k: v for k, v in options.items() if k not in nested}
    if from_file:
        mca = make_from_preset(builder, name, preset, platform, dt, scenario=scenario,
                               reference=reference, **options)
    else:
        mca = builder(platform, dt, scenario=scenario, reference=reference, **options)
    return apply_nested(mca, name, nested, platform) if nested else mca


# Where the ``**overrides`` of the built-in builders go (module, config class) and the config
# fields the builder sets itself, so an unknown keyword is refused with the allowed names.
_OVERRIDES = {
    "classical": ("washout.classical", "ClassicalConfig", ("dt",)),
    "optimal": ("washout.optimal", "OptimalConfig", ("dt",)),
    "adaptive": ("washout.adaptive", "AdaptiveConfig", ("dt",)),
    "lmpc": ("lmpc.config", "LinearMPCConfig", ("dt", "horizon_steps")),
    "nmpc": ("nmpc.config", "NMPCConfig", ("dt", "time_steps", "weights")),
}
_FIXED = ("platform", "dt", "scenario", "reference")


def allowed_options(name: str) -> tuple[str, ...] | None:
    """Keyword options :func:`make` accepts for ``name`` (None: the builder takes any).

    Raises
    ------
    ConfigError
        If ``name`` is not a registered MCA.
    """
    import inspect
    from dataclasses import fields

    _builder(name)
    fn = _BUILDERS[name]
    params = inspect.signature(fn).parameters.values()
    named = [p.name for p in params
             if p.name not in _FIXED and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if not any(p.kind is p.VAR_KEYWORD for p in params):
        return tuple(named)
    if name not in _OVERRIDES or fn.__module__ != f"{__package__}.builders":
        return None  # a user's builder with **options: it checks them itself
    import importlib

    module, cls, fixed = _OVERRIDES[name]
    config = getattr(importlib.import_module(f"{__package__}.{module}"), cls)
    extra = [f.name for f in fields(config) if f.name not in fixed and f.name not in named]
    return tuple(named + extra)


def check_options(name: str, options: dict, owner: str | None = None) -> None:
    """Raise :class:`~motioncue.errors.ConfigError` for a keyword ``make(name, ...)`` does not
    know, named ``owner.KEY`` (default ``name.KEY``); a dotted key must name a field of the
    MCA's nested configs (:func:`check_nested_option`)."""
    from ..errors import ConfigError

    owner = name if owner is None else owner
    allowed = allowed_options(name)
    if allowed is None:
        return
    for key, value in options.items():
        if key.partition(".")[0] not in allowed:
            raise ConfigError(f"{owner}.{key}", value, f"an option of MCA {name!r}: "
                              + ("one of " + ", ".join(allowed) if allowed else "it takes none"))
        if "." in key:
            check_nested_option(name, key, value, owner)


def _unwrap_optional(hint):
    """``X`` of ``X | None`` (a nested config that may be off), else ``hint``."""
    import typing

    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if len(args) == 1 and type(None) in typing.get_args(hint) else hint


def check_nested_option(name: str, key: str, value, owner: str | None = None) -> None:
    """Refuse a dotted option ``key`` (``"constraints.perceived_yaw"``) unless each part names
    a field of the nested config the part before it names, starting at the config class of
    the built-in MCA ``name``. The value itself is checked when the MCA is built.

    Raises
    ------
    ConfigError
        Naming ``owner.PATH`` up to the first part that is not a field, with the fields there.
    """
    import dataclasses
    import importlib
    import typing

    from ..errors import ConfigError

    if name not in _OVERRIDES:
        return
    owner = name if owner is None else owner
    module, cls, _ = _OVERRIDES[name]
    node = getattr(importlib.import_module(f"{__package__}.{module}"), cls)
    parts = key.split(".")
    for i, part in enumerate(parts):
        where = f"{owner}." + ".".join(parts[:i + 1])
        if not (isinstance(node, type) and dataclasses.is_dataclass(node)):
            raise ConfigError(f"{owner}." + ".".join(parts[:i]), value,
                              "a nested config with fields (it holds a single value)")
        names = [f.name for f in dataclasses.fields(node)]
        if part not in names:
            raise ConfigError(where, value, f"a field of {node.__name__}: " + ", ".join(names))
        node = _unwrap_optional(typing.get_type_hints(node)[part])


def _builder(name: str):
    if name not in _BUILDERS:
        choice("mca", name, names())
        # builders of the heavier MCAs register themselves when their module is imported
        import importlib

        importlib.import_module(f"{__package__}.builders")
    return _BUILDERS[name]

"""The MCA presets shipped with the package: preset files written by ``motioncue tune``.

A shipped preset is an ordinary preset file (:mod:`motioncue.cueing.preset_files`) in the
package's ``data/presets`` folder, named for its MCA (``classical.toml``). Its ``[params]``
are applied by the MCA's builder over the hand-written base the tune started from, so
``make("classical")`` is the tuned washout; its ``[tune]`` table records how it was made: the
training and held-out drives, the trials, the seed, and the scores of the preset and of its
base on both sets (:func:`record`).

Which MCA applies its shipped preset, and when, is the builder's decision (a washout's gains
only hold on the platform they were tuned for; see :func:`applies_to`).
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

__all__ = ["shipped_names", "read", "record", "params", "applies_to"]

_FOLDER = ("data", "presets")


def _file(mca: str):
    return resources.files("motioncue").joinpath(*_FOLDER, f"{mca}.toml")


def shipped_names() -> tuple[str, ...]:
    """The MCAs that have a shipped preset."""
    folder = resources.files("motioncue").joinpath(*_FOLDER)
    if not folder.is_dir():
        return ()
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


@functools.lru_cache(maxsize=None)
def read(mca: str) -> dict[str, Any] | None:
    """The parsed shipped preset of ``mca`` (None when there is none); parsed once per
    process (every ``make`` asks for it), so callers must not change what it returns."""
    from .preset_files import read_preset

    path = _file(mca)
    if not path.is_file():
        return None
    with resources.as_file(path) as real:
        return read_preset(real)


def record(mca: str) -> dict[str, Any]:
    """How the shipped preset of ``mca`` was made (its ``[tune]`` table; empty without one)."""
    data = read(mca)
    return dict(data.get("tune", {})) if data else {}


def params(mca: str) -> dict[str, Any]:
    """The config fields the shipped preset of ``mca`` sets (empty without one)."""
    data = read(mca)
    return dict(data["params"]) if data else {}


def applies_to(mca: str, platform) -> bool:
    """True when ``mca`` has a shipped preset tuned on ``platform`` (compared by name)."""
    made_on = record(mca).get("platform")
    return bool(params(mca)) and made_on is not None and made_on == getattr(platform, "name", None)

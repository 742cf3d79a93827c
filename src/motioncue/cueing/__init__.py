"""Motion cueing algorithms, all following :class:`motioncue.protocol.MotionCueingAlgorithm`.

=================  ===========================================================  =============
name               class                                                        thesis
=================  ===========================================================  =============
``null``           :class:`~motioncue.cueing.trivial.NullMCA` (stays neutral)   -
``direct``         :class:`~motioncue.cueing.trivial.DirectMCA` (1:1, no washout) -
``classical``      :class:`ClassicalWashout` (:mod:`.washout`)                  B.1
``optimal``        :class:`OptimalWashout` (:mod:`.washout`)                    B.2
``adaptive``       :class:`AdaptiveWashout` (:mod:`.washout`)                   B.3
``lmpc``           :class:`LinearMPC` (:mod:`.lmpc`)                            C.2
``nmpc``           :class:`NonlinearMPC` (:mod:`.nmpc`)                         ch. 1, D
``oracle``         :class:`~motioncue.cueing.oracle.OracleMCA` (offline)        -
=================  ===========================================================  =============

One package per family: :mod:`.washout` (the three filters, their shared blocks, presets and
tuning), :mod:`.lmpc` and :mod:`.nmpc`; this package keeps the registry (:func:`make`,
:func:`register`, :func:`names`), the builders, the trivial MCAs and the oracle, and re-exports
the classes and their configs.

Classes are imported on first use, so ``import motioncue.cueing`` stays cheap and acados is
loaded only when an MPC solver is built. :func:`make` builds any of them by name.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["NAMES", "names", "make", "register", "NullMCA", "DirectMCA", "ClassicalWashout",
           "ClassicalConfig", "OptimalWashout", "OptimalConfig", "AdaptiveWashout", "AdaptiveConfig",
           "LinearMPC", "LinearMPCConfig", "NonlinearMPC", "NMPCConfig"]

from .registry import make, names, register  # noqa: E402  (cheap: imports nothing heavy)

_CLASSES = {
    "NullMCA": "trivial", "DirectMCA": "trivial",
    "ClassicalWashout": "washout.classical", "ClassicalConfig": "washout.classical",
    "OptimalWashout": "washout.optimal", "OptimalConfig": "washout.optimal",
    "AdaptiveWashout": "washout.adaptive", "AdaptiveConfig": "washout.adaptive",
    "LinearMPC": "lmpc", "LinearMPCConfig": "lmpc", "NonlinearMPC": "nmpc", "NMPCConfig": "nmpc",
}


def __getattr__(name: str) -> Any:
    if name == "NAMES":
        return names()  # read at each use, so a register()ed MCA is in it
    if name in _CLASSES:
        return getattr(importlib.import_module(f"{__name__}.{_CLASSES[name]}"), name)
    raise AttributeError(f"module 'motioncue.cueing' has no attribute {name!r}")

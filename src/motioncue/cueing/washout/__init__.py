"""Washout filters (thesis appendix B): classical, optimal and adaptive.

Modules
-------
* :mod:`.blocks` - the pieces the filters share: high-pass transfer functions, state-space
  realisations, the exact tilt-coordination angle, the rate-limited tilt;
* :mod:`.presets` - named parameter sets of the three filters, as plain data;
* :mod:`.classical` - :class:`ClassicalWashout`, :class:`ClassicalConfig` (B.1);
* :mod:`.optimal` - :class:`OptimalWashout`, :class:`OptimalConfig` (B.2);
* :mod:`.adaptive` - :class:`AdaptiveWashout`, :class:`AdaptiveConfig` (B.3);
* :mod:`.tuning` - fitting a filter's gain to a platform and a drive (:func:`tune`; the
  closed-loop fit of every parameter is :mod:`motioncue.tune.fit`'s).

The filters import :mod:`.blocks` and :mod:`.presets` only; :mod:`.tuning` imports the filters.
"""

from __future__ import annotations

from .adaptive import AdaptiveConfig, AdaptiveModeParams, AdaptiveWashout
from .classical import ClassicalConfig, ClassicalWashout
from .optimal import OptimalConfig, OptimalModeWeights, OptimalWashout
from .tuning import TuningReport, leg_usage, run_open_loop, tune

__all__ = ["ClassicalWashout", "ClassicalConfig", "OptimalWashout", "OptimalConfig",
           "OptimalModeWeights", "AdaptiveWashout", "AdaptiveConfig", "AdaptiveModeParams",
           "TuningReport", "tune", "run_open_loop", "leg_usage"]

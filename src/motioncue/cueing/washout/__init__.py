"""Washout filters (thesis appendix B): classical, optimal and adaptive.

Modules
-------
* :mod:`.blocks` - the pieces the filters share: high-pass transfer functions, state-space
  realisations, the exact tilt-coordination angle, the rate-limited tilt;
* :mod:`.presets` - named parameter sets of the three filters, as plain data;
* :mod:`.classical` - :class:`ClassicalWashout`, :class:`ClassicalConfig` (B.1);
* :mod:`.optimal` - :class:`OptimalWashout`, :class:`OptimalConfig` (B.2);
* :mod:`.adaptive` - :class:`AdaptiveWashout`, :class:`AdaptiveConfig` (B.3);
* :mod:`.tuning` - fitting a filter's gain (and the classical filter's break frequencies) to
  a platform and a drive (:func:`tune`, :func:`fit_classical`).

The filters import :mod:`.blocks` and :mod:`.presets` only; :mod:`.tuning` imports the filters.
"""

from __future__ import annotations

from .adaptive import AdaptiveConfig, AdaptiveModeParams, AdaptiveWashout
from .classical import ClassicalConfig, ClassicalWashout
from .optimal import OptimalConfig, OptimalModeWeights, OptimalWashout
from .tuning import TuningReport, fit_classical, leg_usage, run_open_loop, tune

__all__ = ["ClassicalWashout", "ClassicalConfig", "OptimalWashout", "OptimalConfig",
           "OptimalModeWeights", "AdaptiveWashout", "AdaptiveConfig", "AdaptiveModeParams",
           "TuningReport", "tune", "fit_classical", "run_open_loop", "leg_usage"]

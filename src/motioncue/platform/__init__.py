"""Stewart-platform model: geometry, presets and platform files, kinematics, workspace.

* :class:`PlatformGeometry` (joints, neutral P0, leg limits, eye point; validated) with the
  parametric :meth:`PlatformGeometry.symmetric` 3-pair layout;
* :class:`StewartPlatform` (``preset("davsi")``, ``from_file`` / ``to_file``, inverse and
  forward kinematics, Jacobians, workspace) and its :class:`PlatformLimits`;
  :func:`load_platform` reads a user's choice (a preset name or a platform file);
* the pure functions behind them in :mod:`.kinematics` (numpy batches and CasADi),
  :mod:`.workspace` and :mod:`.io` (the platform-file format).

Conventions: pose ``(x, y, z, roll, pitch, yaw)`` of P0 relative to neutral in IF [m, rad];
IF/PF with x forward, y right, z down; Z-Y-X attitude (:mod:`motioncue.frames`).
"""

from __future__ import annotations

from .geometry import AXES, PerformanceReference, PlatformGeometry, PlatformLimits
from .stewart import PRESETS, StewartPlatform, load_platform
from .workspace import AxisExcursion, ExcursionTable

__all__ = [
    "AXES",
    "PRESETS",
    "AxisExcursion",
    "ExcursionTable",
    "PerformanceReference",
    "PlatformGeometry",
    "PlatformLimits",
    "StewartPlatform",
    "load_platform",
]

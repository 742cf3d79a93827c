"""Kept for code written before the washout filters moved: :mod:`motioncue.cueing.washout.adaptive`.

``from motioncue.cueing.adaptive import ...`` keeps working; new code imports AdaptiveWashout, AdaptiveConfig from
:mod:`motioncue.cueing` or :mod:`motioncue.cueing.washout`.
"""

from __future__ import annotations

from .washout.adaptive import *  # noqa: F401,F403  (the moved module's public names)
from .washout.adaptive import __all__  # noqa: F401

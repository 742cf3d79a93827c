"""Kept for code written before the washout filters moved: :mod:`motioncue.cueing.washout.optimal`.

``from motioncue.cueing.optimal import ...`` keeps working; new code imports OptimalWashout, OptimalConfig from
:mod:`motioncue.cueing` or :mod:`motioncue.cueing.washout`.
"""

from __future__ import annotations

from .washout.optimal import *  # noqa: F401,F403  (the moved module's public names)
from .washout.optimal import __all__  # noqa: F401

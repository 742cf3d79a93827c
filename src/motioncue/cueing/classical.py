"""Kept for code written before the washout filters moved: :mod:`motioncue.cueing.washout.classical`.

``from motioncue.cueing.classical import ...`` keeps working; new code imports ClassicalWashout, ClassicalConfig from
:mod:`motioncue.cueing` or :mod:`motioncue.cueing.washout`.
"""

from __future__ import annotations

from .washout.classical import *  # noqa: F401,F403  (the moved module's public names)
from .washout.classical import __all__  # noqa: F401

"""Array aliases for annotations, so a signature says the dtype without spelling numpy's generics.

``FloatArray`` is what the engine computes with (SI values in float64); ``BoolArray`` holds masks
(feasible samples, stance legs); ``IntArray`` holds indices. The shape is not part of the type:
each docstring states it, e.g. ``u: Joint torques [N·m], shape (k,)``.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

FloatArray: TypeAlias = NDArray[np.float64]
BoolArray: TypeAlias = NDArray[np.bool_]
IntArray: TypeAlias = NDArray[np.intp]

__all__ = ["BoolArray", "FloatArray", "IntArray"]

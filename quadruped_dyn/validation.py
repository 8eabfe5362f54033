"""Input checks shared by the planners: real numbers and arrays, with the project's errors."""

from __future__ import annotations

import math
from typing import SupportsFloat, SupportsIndex

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput

__all__ = ["positive_array", "real_number"]


def real_number(
    name: str,
    value: SupportsFloat | SupportsIndex | str,
    *,
    minimum: float | None = None,
    strict: bool = False,
) -> float:
    """A finite real number, optionally ``>= minimum`` (``> minimum`` when ``strict``).

    ``value`` is anything ``float()`` converts; anything else raises :class:`InvalidInput`.

    Raises:
        InvalidInput: Not a number, not finite, or below the bound (the message says which).
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise InvalidInput(name, f"must be finite, got {value!r}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        raise InvalidInput(name, f"must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return x


def positive_array(name: str, value: ArrayLike, *, allow_zero: bool = False) -> NDArray[np.float64]:
    """A float array of finite values, all ``> 0`` (``>= 0`` with ``allow_zero``).

    Raises:
        InvalidInput: Not numbers, not finite, or out of range.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"must be a real number, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(name, f"must be finite, got {value!r}")
    if np.any(arr < 0.0) if allow_zero else np.any(arr <= 0.0):
        raise InvalidInput(name, f"must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return arr

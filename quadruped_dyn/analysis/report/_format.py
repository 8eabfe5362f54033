"""How report values are written: in report.json (docs/report-json.md) and in text.

report.json has no NaN, no infinity and no numpy types (:func:`json_safe`); text shows numbers to
a few significant digits with a dash for a missing value (:func:`fmt`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["floats", "fmt", "json_safe", "nan_if_null", "speed_key"]


def json_safe(obj: Any) -> Any:
    """A JSON-safe copy: NaN and infinities become None, numpy scalars Python numbers.

    Tuples become lists and mapping keys strings; idempotent.

    Args:
        obj: Nested dicts, lists, tuples, numbers, strings, booleans and None.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def nan_if_null(x: float | None) -> float:
    """A JSON number read back: ``null`` (a NaN or an infinity when written) as NaN."""
    return math.nan if x is None else x


def floats(values: Iterable[Any]) -> tuple[float, ...]:
    """A JSON list of numbers read back (``null`` as NaN), as a tuple of floats."""
    return tuple(nan_if_null(x) for x in values)


def speed_key(V: float) -> str:
    """The key of a speed [m/s] in report.json's per-speed objects (``f"{V:g}"``)."""
    return f"{V:g}"


def fmt(x: float | str | None, digits: int = 4) -> str:
    """A value in text: ``digits`` significant digits, ``—`` for None or NaN, ``∞`` for inf.

    Args:
        x: A number, a string (returned as it is) or None.
        digits: Significant digits.
    """
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if isinstance(x, float) and not math.isfinite(x):
        return "—" if math.isnan(x) else ("∞" if x > 0 else "−∞")
    return f"{x:.{digits}g}"

"""Generic input checks shared by the engine, the planners and the analysis, with one message style.

Every check raises :class:`~quadruped_dyn.exceptions.InvalidInput` with the message
``"invalid NAME: VALUE; must be ..."``: the argument's name, the offending value shown short (for an
array, its shape or the indices of its bad entries), and what would be valid. Each returns the value
converted (a ``float`` or a float array), so a caller writes ``x = positive_real("x", x)``.

Checks specific to one domain (a URDF tree, trajectory meta values, a trajectory/robot pair)
stay in their modules; the ones here know nothing but numbers and shapes.
"""

from __future__ import annotations

import math
import reprlib
from typing import SupportsFloat, SupportsIndex

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput

__all__ = [
    "array_in_range",
    "finite_array",
    "finite_real",
    "finite_scalar_or_1d",
    "finite_vector",
    "positive_array",
    "positive_real",
    "real_in_range",
    "real_number",
]

_SHOW = reprlib.Repr()
_SHOW.maxstring = 40
_SHOW.maxother = 60
_SHOW.maxlist = _SHOW.maxtuple = 6


def _fail(name: str, shown: str, must: str) -> InvalidInput:
    """The error ``invalid NAME: SHOWN; must be MUST``."""
    return InvalidInput(name, f"{shown}; must be {must}")


def _scalar(name: str, value: object, must: str) -> float:
    """``float(value)``, or the error saying what it must be."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _fail(name, _SHOW.repr(value), must) from None


def finite_real(name: str, value: object, *, unit: str = "") -> float:
    """A finite real number.

    Args:
        name: The argument's name, for the message.
        value: Anything ``float()`` accepts.
        unit: The SI unit, shown in the message (e.g. ``"s"``); empty for none.

    Returns:
        ``float(value)``.

    Raises:
        InvalidInput: Not a number, or NaN or infinite.
    """
    must = "a finite real number" + (f" [{unit}]" if unit else "")
    x = _scalar(name, value, must)
    if not math.isfinite(x):
        raise _fail(name, _SHOW.repr(value), must)
    return x


def positive_real(name: str, value: object, *, allow_zero: bool = False, unit: str = "") -> float:
    """A finite real number ``> 0`` (``>= 0`` with ``allow_zero``).

    Args:
        name: The argument's name, for the message.
        value: Anything ``float()`` accepts.
        allow_zero: Accept 0.
        unit: The SI unit, shown in the message (e.g. ``"s"``); empty for none.

    Returns:
        ``float(value)``.

    Raises:
        InvalidInput: Not a number, not finite, or out of range.
    """
    kind = "a non-negative finite number (>= 0)" if allow_zero else "a positive finite number (> 0)"
    must = kind + (f" [{unit}]" if unit else "")
    x = _scalar(name, value, must)
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise _fail(name, _SHOW.repr(value), must)
    return x


def real_in_range(
    name: str,
    value: object,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = True,
) -> float:
    """A finite real number in an interval, ``[low, high)`` by default (e.g. a phase or a fraction).

    Args:
        name: The argument's name, for the message.
        value: Anything ``float()`` accepts.
        low: Lower bound.
        high: Upper bound.
        low_open: Exclude ``low``.
        high_open: Exclude ``high``.

    Returns:
        ``float(value)``.

    Raises:
        InvalidInput: Not a number, not finite, or outside the interval.
    """
    must = _interval(low, high, low_open, high_open)
    x = _scalar(name, value, must)
    if not math.isfinite(x) or _outside(np.asarray(x), low, high, low_open, high_open):
        raise _fail(name, _SHOW.repr(value), must)
    return x


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    left, right = "(" if low_open else "[", ")" if high_open else "]"
    return f"a finite number in {left}{low:g}, {high:g}{right}"


def _outside(
    x: NDArray[np.float64], low: float, high: float, low_open: bool, high_open: bool
) -> bool:
    below = x <= low if low_open else x < low
    above = x >= high if high_open else x > high
    return bool(np.any(below | above))


def array_in_range(
    name: str,
    value: ArrayLike,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = True,
) -> NDArray[np.float64]:
    """A float array (any shape, a scalar included) of finite values in an interval.

    Args:
        name: The argument's name, for the message.
        value: Anything ``np.asarray(value, dtype=float)`` accepts.
        low: Lower bound.
        high: Upper bound.
        low_open: Exclude ``low``.
        high_open: Exclude ``high``.

    Returns:
        The values as a float array of the input's shape.

    Raises:
        InvalidInput: Not numbers, not finite, or an entry outside the interval.
    """
    arr = _real_array(name, value)
    _finite_or_fail(name, arr)
    if _outside(arr, low, high, low_open, high_open):
        raise _fail(name, _SHOW.repr(value), _interval(low, high, low_open, high_open))
    return arr


def real_number(
    name: str,
    value: SupportsFloat | SupportsIndex | str,
    *,
    minimum: float | None = None,
    strict: bool = False,
) -> float:
    """A finite real number, optionally ``>= minimum`` (``> minimum`` when ``strict``).

    Args:
        name: The argument's name, for the message.
        value: Anything ``float()`` accepts.
        minimum: Lower bound; None for none.
        strict: Exclude ``minimum`` itself.

    Returns:
        ``float(value)``.

    Raises:
        InvalidInput: Not a number, not finite, or below the bound (the message says which).
    """
    x = _scalar(name, value, "a real number")
    if not math.isfinite(x):
        raise _fail(name, _SHOW.repr(value), "finite")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        raise _fail(name, _SHOW.repr(value), f"{'>' if strict else '>='} {minimum:g}")
    return x


def _real_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _fail(name, _SHOW.repr(value), "real numbers") from None


def _finite_or_fail(name: str, arr: NDArray[np.float64]) -> None:
    if not np.all(np.isfinite(arr)):
        bad_mask = ~np.isfinite(arr)
        where = np.flatnonzero(bad_mask) if arr.ndim <= 1 else np.argwhere(bad_mask)
        raise _fail(name, f"non-finite values at indices {_SHOW.repr(where.tolist())}", "finite")


def positive_array(name: str, value: ArrayLike, *, allow_zero: bool = False) -> NDArray[np.float64]:
    """A float array (any shape, a scalar included) of finite values, all ``> 0`` (or ``>= 0``).

    Args:
        name: The argument's name, for the message.
        value: Anything ``np.asarray(value, dtype=float)`` accepts.
        allow_zero: Accept zeros.

    Returns:
        The values as a float array of the input's shape.

    Raises:
        InvalidInput: Not numbers, not finite, or out of range.
    """
    arr = _real_array(name, value)
    _finite_or_fail(name, arr)
    if np.any(arr < 0.0) if allow_zero else np.any(arr <= 0.0):
        raise _fail(name, _SHOW.repr(value), ">= 0" if allow_zero else "> 0")
    return arr


def finite_array(
    name: str, value: ArrayLike, shape: tuple[int | None, ...] | None = None
) -> NDArray[np.float64]:
    """A contiguous float array of finite values, of a given shape.

    Only real (integer or floating) data is accepted: strings, booleans and objects are refused even
    where numpy could convert them.

    Args:
        name: The argument's name, for the message.
        value: An array-like of real numbers.
        shape: The required shape; an entry None accepts any length on that axis; None (the
            default) accepts any shape.

    Returns:
        The values as a C-contiguous float64 array.

    Raises:
        InvalidInput: Not an array of real numbers, wrong shape, or a NaN/inf entry (the message
            gives the shape or the indices).
    """
    try:
        raw = np.asarray(value)
    except Exception as exc:  # noqa: BLE001 - anything numpy cannot read
        raise _fail(name, f"not an array ({exc})", "an array of real numbers") from exc
    if raw.dtype == object or raw.dtype.kind not in "iuf":
        raise _fail(name, f"dtype {raw.dtype}", "an array of real numbers")
    if shape is not None and (
        raw.ndim != len(shape)
        or any(want is not None and got != want for got, want in zip(raw.shape, shape, strict=True))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape)
        want += ",)" if len(shape) == 1 else ")"
        raise _fail(name, f"shape {raw.shape}", f"shape {want}")
    # (ascontiguousarray would make a 0-d array 1-d)
    arr = np.ascontiguousarray(raw, dtype=float) if raw.ndim else np.asarray(raw, dtype=float)
    _finite_or_fail(name, arr)
    return arr


def finite_vector(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A float vector of ``n`` finite values: :func:`finite_array` with shape ``(n,)``.

    Args:
        name: The argument's name, for the message.
        value: An array-like of ``n`` real numbers.
        n: The required length.

    Returns:
        The values as a C-contiguous float64 array of shape ``(n,)``.

    Raises:
        InvalidInput: Not real numbers, not of shape ``(n,)``, or a NaN/inf entry.
    """
    return finite_array(name, value, (n,))


def finite_scalar_or_1d(name: str, value: ArrayLike, *, unit: str = "") -> NDArray[np.float64]:
    """A finite real scalar or 1-D array of them (e.g. sample times), kept 0-d or 1-D as given.

    Args:
        name: The argument's name, for the message.
        value: Anything ``np.asarray(value, dtype=float)`` accepts, with at most one axis.
        unit: The SI unit, shown in the message (e.g. ``"s"``); empty for none.

    Returns:
        The values as a float array of shape ``()`` or ``(n,)``.

    Raises:
        InvalidInput: Not numbers, more than one axis, or a NaN/inf entry.
    """
    arr = _real_array(name, value)
    if arr.ndim > 1:
        raise _fail(
            name, f"shape {arr.shape}", "a scalar or a 1-D array" + (f" [{unit}]" if unit else "")
        )
    _finite_or_fail(name, arr)
    return arr

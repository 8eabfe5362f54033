"""Input checks shared by the engine and the planners, and the work limits (docs/limits.md).

The **work limits** bound how much work one call may start, so that a typo (``--cycles 1000000``)
or an absurd value (``v = 1e5`` rad/s) fails at once with one line naming the limit, instead of
running for hours. Each limit is a constant of this module, checked here before any work starts,
and documented with its reason in docs/limits.md ("Work limits"):

* :data:`MAX_SAMPLES_PER_CYCLE`, :data:`MAX_CYCLES`, :data:`MAX_SAMPLES`: samples of a walk
  (:func:`check_walk_size`) and of one torque sequence (:func:`check_sample_count`);
* :data:`MAX_POSITION`, :data:`MAX_SPEED`, :data:`MAX_ACCELERATION`: magnitudes of the
  configuration, generalized velocity and acceleration of a state (:func:`check_motion`);
* :data:`MAX_ITER`: a QP solver's iteration cap (:func:`bounded_int`);
* :data:`MAX_FRICTION_FACETS`: facets of the friction pyramid;
* :data:`MAX_FORCE`: the smallest normal force asked of a stance foot (``fz_min``);
* :data:`MAX_WORKERS_PER_CORE`: local worker processes of a sweep (:func:`check_workers`);
* :data:`MAX_REPLAY_STEPS`, :data:`MAX_MUJOCO_STEPS`, :data:`MAX_SIMULATED_SAMPLES`: steps of an
  exact replay or a MuJoCo simulation, and samples a simulation may extend a walk to;
* :data:`MIN_FRICTION`: the smallest friction coefficient;
* :data:`MIN_CONTACT_TOL`, :data:`MAX_CONTACT_TOL`: the range of the contact conditions'
  reporting tolerance (``ContactSettings.tol``);
* :data:`MIN_PERIOD`, :data:`MAX_PERIOD`, :data:`MAX_STRIDE`, :data:`MAX_SWING_HEIGHT`: the
  periods and lengths of a walk (and of the stability criteria's inputs);
* :data:`MAX_PD_STIFFNESS`, :data:`MAX_PD_TIME_CONSTANT`: the joint PD of a MuJoCo simulation.

The friction coefficient and the sole half-lengths have no upper limit: any finite μ >= 0.01 and
h > 0 are valid, and the contact rows are scaled so that they cannot overflow
(:func:`quadruped_dyn.contact.contact_inequalities`).

The generic checks (a finite real, a positive real, a finite vector or array of a shape, a value
in a range) raise :class:`~quadruped_dyn.exceptions.InvalidInput` with one message style,
``"invalid NAME: VALUE; must be ..."``, and return the value converted. Checks specific to one
domain (a URDF tree, trajectory meta values, a trajectory/robot pair) stay in their modules.
"""

from __future__ import annotations

import math
import os
import reprlib
from typing import SupportsFloat, SupportsIndex

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput

__all__ = [
    "MAX_ACCELERATION",
    "MAX_CONTACT_TOL",
    "MAX_CYCLES",
    "MAX_FORCE",
    "MAX_FRICTION_FACETS",
    "MAX_ITER",
    "MAX_MUJOCO_STEPS",
    "MAX_PD_STIFFNESS",
    "MAX_QP_EPS_ABS",
    "MAX_PD_TIME_CONSTANT",
    "MAX_PERIOD",
    "MAX_POSITION",
    "MAX_REPLAY_STEPS",
    "MAX_SAMPLES",
    "MAX_SAMPLES_PER_CYCLE",
    "MAX_SIMULATED_SAMPLES",
    "MAX_SPEED",
    "MAX_STRIDE",
    "MAX_SWING_HEIGHT",
    "MAX_WORKERS_PER_CORE",
    "MIN_CONTACT_TOL",
    "MIN_FRICTION",
    "MIN_PERIOD",
    "array_in_range",
    "bounded_int",
    "check_motion",
    "check_sample_count",
    "check_walk_size",
    "check_workers",
    "finite_array",
    "finite_real",
    "finite_scalar_or_1d",
    "finite_vector",
    "positive_array",
    "positive_real",
    "real_in_range",
    "real_number",
]

#: Samples per cycle of a walk (a period sampled every 0.08 ms at T = 0.8 s; the report uses 100).
MAX_SAMPLES_PER_CYCLE = 10_000
#: Cycles of a walk, replay or simulation (the walks are steady: 1 or 2 cycles say everything).
MAX_CYCLES = 1_000
#: Samples of one walk or one torque sequence (about a minute and 250 MB for Collie-2).
MAX_SAMPLES = 50_000
#: Largest ``|q_i|`` of a configuration [m or rad], per component: float64 still resolves 1e-11 m
#: or rad there; at a base 1e20 m away the contact Jacobian lost its rank to round-off and a
#: standing robot was called singular.
MAX_POSITION = 1e5
#: Largest ``|v_i|`` of a state [m/s or rad/s], per component.
MAX_SPEED = 1e4
#: Largest ``|a_i|`` of a state [m/s² or rad/s²], per component.
MAX_ACCELERATION = 1e6
#: Largest iteration cap of a QP solver (``max_iter``).
MAX_ITER = 1_000_000
#: Loosest tolerance of a QP solver (ProxSuite's ``eps_abs``) [N or N·m], a tenth of the default
#: reporting tolerance (1e-6): a looser solve leaves violations above it, and at eps_abs = 1 a
#: standing Collie-2 was reported infeasible.
MAX_QP_EPS_ABS = 1e-7
#: Largest number of facets of the inscribed friction pyramid (0.12 % from the cone at 64).
MAX_FRICTION_FACETS = 64
#: Largest ``fz_min`` [N], the smallest normal force asked of a stance foot (100 tonnes-force).
MAX_FORCE = 1e6
#: Local sweep workers per core (CPU-bound points gain nothing beyond one per core).
MAX_WORKERS_PER_CORE = 4
#: Most integration steps of one exact replay (duration / dt), checked before it starts: about
#: 1 ms each for Collie-2 (RK4), and every step's node is kept (about 1 kB).
MAX_REPLAY_STEPS = 100_000
#: Most MuJoCo steps of one simulation (cycles · T / timestep), checked before it starts: about
#: 0.7 ms each for Collie-2 with the progress bar, so about 12 minutes at the limit.
MAX_MUJOCO_STEPS = 1_000_000
#: Most samples a simulation may extend a walk to (``simulate --cycles`` × samples per cycle);
#: the extended walk and its replay hold a few kB per sample, so this bounds memory near 1 GB.
MAX_SIMULATED_SAMPLES = 200_000
#: Smallest friction coefficient μ: no floor a walk can use is more slippery (wet ice is about
#: 0.02-0.05), and between 1e-6 and 1e-3 the nearly flat friction pyramid made ProxSuite's solves
#: run 10-25 s per sample (μ = 1e-4: more than 200 s for 8 samples of a trot).
MIN_FRICTION = 0.01
#: Smallest reporting tolerance of the contact conditions [N or N·m]: ProxSuite solves to
#: ``eps_abs = 1e-10`` (scaled with the problem), so below 1e-9 its round-off counts as violation.
MIN_CONTACT_TOL = 1e-9
#: Largest reporting tolerance [N or N·m]: violations below it are not reported, and a sample the
#: QP did not solve counts as feasible if its least total violation is below it (1 mN).
MAX_CONTACT_TOL = 1e-3
#: Shortest period of a walk [s].
MIN_PERIOD = 0.05
#: Longest period of a walk [s] (also the largest ``T_max`` input of the trot criterion, whose
#: calibration grows as cosh(√a T / 2) and overflowed from T ≈ 260 s).
MAX_PERIOD = 20.0
#: Longest stride of a walk [m].
MAX_STRIDE = 2.0
#: Highest foot lift of a swing [m] (1e308 m made the swing spline NaN inside the planner).
MAX_SWING_HEIGHT = 2.0
#: Largest joint PD stiffness of a MuJoCo simulation, as a fraction of each joint's torque limit
#: per rad [1/rad]: at 1000 an error of 1 mrad asks the whole limit (a position servo).
MAX_PD_STIFFNESS = 1e3
#: Largest joint PD time constant kd / kp [s].
MAX_PD_TIME_CONSTANT = 1.0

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


def bounded_int(name: str, value: object, *, minimum: int = 1, maximum: int) -> int:
    """A whole number in ``[minimum, maximum]``.

    Args:
        name: The argument's name, for the message.
        value: The value (an ``int``, or a float with an integral value).
        minimum: Smallest valid value.
        maximum: Largest valid value (a work limit of this module).

    Returns:
        The value as an ``int``.

    Raises:
        InvalidInput: Not a whole number, or out of range (the message names the limit).
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInput(name, f"{value!r}; must be an integer in [{minimum}, {maximum}]")
    if not (math.isfinite(value) and int(value) == value):
        raise InvalidInput(name, f"{value!r}; must be an integer in [{minimum}, {maximum}]")
    n = int(value)
    if n < minimum:
        raise InvalidInput(name, f"{n}; must be >= {minimum}")
    if n > maximum:
        raise InvalidInput(name, f"{n} exceeds the limit {maximum} (docs/limits.md)")
    return n


def check_sample_count(n: int, *, what: str = "samples") -> None:
    """Samples of one walk, trajectory or torque sequence: at most :data:`MAX_SAMPLES`.

    Raises:
        InvalidInput: More samples than the limit.
    """
    if n > MAX_SAMPLES:
        raise InvalidInput(
            what,
            f"{n} samples exceed the limit of {MAX_SAMPLES} per call (docs/limits.md); "
            "split the work into shorter pieces",
        )


def check_walk_size(samples_per_cycle: object, cycles: object, *, minimum_samples: int = 8) -> None:
    """Samples per cycle, cycles and their product against the work limits.

    Args:
        samples_per_cycle: Samples per period, in ``[minimum_samples, MAX_SAMPLES_PER_CYCLE]``.
        cycles: Cycles, in ``[1, MAX_CYCLES]``.
        minimum_samples: Smallest valid samples per cycle.

    Raises:
        InvalidInput: A value out of range, or more than :data:`MAX_SAMPLES` samples in all.
    """
    n = bounded_int(
        "samples_per_cycle",
        samples_per_cycle,
        minimum=minimum_samples,
        maximum=MAX_SAMPLES_PER_CYCLE,
    )
    c = bounded_int("cycles", cycles, minimum=1, maximum=MAX_CYCLES)
    if n * c > MAX_SAMPLES:
        raise InvalidInput(
            "cycles",
            f"{c} cycles x {n} samples per cycle = {n * c} samples exceed the limit of "
            f"{MAX_SAMPLES} (docs/limits.md)",
        )


def check_motion(name: str, x: NDArray[np.float64], limit: float) -> None:
    """Components of a configuration, velocity or acceleration (finite) below ``limit``.

    Args:
        name: ``"q"``, ``"v"`` or ``"a"`` (or the name of the arrays), for the message.
        x: The values, any shape.
        limit: :data:`MAX_POSITION`, :data:`MAX_SPEED` or :data:`MAX_ACCELERATION`.

    Raises:
        InvalidInput: A component with ``|x| > limit``.
    """
    if x.size == 0:
        return
    worst = float(np.max(np.abs(x)))
    if worst > limit:
        units = {MAX_POSITION: "m or rad", MAX_SPEED: "m/s or rad/s"}
        unit = units.get(limit, "m/s² or rad/s²")
        raise InvalidInput(
            name, f"|{name}| = {worst:.3g} exceeds the limit {limit:g} {unit} (docs/limits.md)"
        )


def check_workers(workers: object) -> int:
    """Local worker processes: an integer in ``[1, MAX_WORKERS_PER_CORE x cores]``.

    Raises:
        InvalidInput: Not an integer >= 1, or more than the limit on this machine.
    """
    cores = os.cpu_count() or 1
    limit = MAX_WORKERS_PER_CORE * cores
    n = bounded_int("workers", workers, minimum=1, maximum=max(limit, 2**62))
    if n > limit:
        raise InvalidInput(
            "workers",
            f"{n} exceeds the limit {limit} ({MAX_WORKERS_PER_CORE} per core, {cores} cores; "
            "docs/limits.md)",
        )
    return n

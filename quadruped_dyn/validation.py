"""Input checks shared by the engine and the planners, and the work limits (docs/limits.md).

The **work limits** bound how much work one call may start, so that a typo (``--cycles 1000000``)
or an absurd value (``v = 1e5`` rad/s) fails at once with one line naming the limit, instead of
running for hours. Each limit is a constant of this module, checked here before any work starts,
and documented with its reason in docs/limits.md ("Work limits"):

* :data:`MAX_SAMPLES_PER_CYCLE`, :data:`MAX_CYCLES`, :data:`MAX_SAMPLES`: samples of a walk
  (:func:`check_walk_size`) and of one torque sequence (:func:`check_sample_count`);
* :data:`MAX_SPEED`, :data:`MAX_ACCELERATION`: magnitudes of the generalized velocity and
  acceleration of a state (:func:`check_motion`);
* :data:`MAX_ITER`: a QP solver's iteration cap (:func:`bounded_int`);
* :data:`MAX_FRICTION_FACETS`: facets of the friction pyramid;
* :data:`MAX_FORCE`: the smallest normal force asked of a stance foot (``fz_min``);
* :data:`MAX_WORKERS_PER_CORE`: local worker processes of a sweep (:func:`check_workers`).

The friction coefficient and the sole half-lengths have no upper limit: any finite μ > 0 and
h > 0 are valid, and the contact rows are scaled so that they cannot overflow
(:func:`quadruped_dyn.contact.contact_inequalities`).
"""

from __future__ import annotations

import math
import os

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput

__all__ = [
    "MAX_ACCELERATION",
    "MAX_CYCLES",
    "MAX_FORCE",
    "MAX_FRICTION_FACETS",
    "MAX_ITER",
    "MAX_SAMPLES",
    "MAX_SAMPLES_PER_CYCLE",
    "MAX_SPEED",
    "MAX_WORKERS_PER_CORE",
    "bounded_int",
    "check_motion",
    "check_sample_count",
    "check_walk_size",
    "check_workers",
    "positive_array",
    "real_number",
]

#: Samples per cycle of a walk (a period sampled every 0.08 ms at T = 0.8 s; the report uses 100).
MAX_SAMPLES_PER_CYCLE = 10_000
#: Cycles of a walk, replay or simulation (the walks are steady: 1 or 2 cycles say everything).
MAX_CYCLES = 1_000
#: Samples of one walk or one torque sequence (about a minute and 250 MB for Collie-2).
MAX_SAMPLES = 50_000
#: Largest ``|v_i|`` of a state [m/s or rad/s], per component.
MAX_SPEED = 1e4
#: Largest ``|a_i|`` of a state [m/s² or rad/s²], per component.
MAX_ACCELERATION = 1e6
#: Largest iteration cap of a QP solver (``max_iter``).
MAX_ITER = 1_000_000
#: Largest number of facets of the inscribed friction pyramid (0.12 % from the cone at 64).
MAX_FRICTION_FACETS = 64
#: Largest ``fz_min`` [N], the smallest normal force asked of a stance foot (100 tonnes-force).
MAX_FORCE = 1e6
#: Local sweep workers per core (CPU-bound points gain nothing beyond one per core).
MAX_WORKERS_PER_CORE = 4


def real_number(
    name: str, value: object, *, minimum: float | None = None, strict: bool = False
) -> float:
    """A finite real number, optionally ``>= minimum`` (``> minimum`` when ``strict``).

    Raises:
        InvalidInput: Not a number, not finite, or below the bound (the message says which).
    """
    try:
        x = float(value)  # type: ignore[arg-type]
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
    """Components of a velocity or acceleration (finite, checked before) below ``limit``.

    Args:
        name: ``"v"`` or ``"a"`` (or the name of the arrays), for the message.
        x: The values, any shape.
        limit: :data:`MAX_SPEED` or :data:`MAX_ACCELERATION`.

    Raises:
        InvalidInput: A component with ``|x| > limit``.
    """
    if x.size == 0:
        return
    worst = float(np.max(np.abs(x)))
    if worst > limit:
        unit = "m/s or rad/s" if limit == MAX_SPEED else "m/s² or rad/s²"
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

"""A bounded in-process cache of planned walks (:func:`planners.wholebody.plan_walk`).

A report plans some walks more than once: the sizing, the simulation and the figures re-evaluate
walks of the main sweep, the sensitivity solves one walk under several contact settings (the
plan does not depend on them), the bisections of the report sweep meet the same strides again.
A plan is a function of the robot and the :class:`~planners.wholebody.WalkSpec` alone (every
parameter the planner reads is one of the spec's fields, and a robot is immutable once built), so
:class:`PlanCache` keys a plan by the robot's identity and the spec's fields (their ``repr``:
exact floats, and ``-0.0`` apart from ``0.0``, ``1`` from ``1.0``).

**No aliasing.** The cache keeps its own copy of every array of a plan and returns a fresh copy
on every call: a caller that changes a returned plan's arrays in place changes neither the cached
plan nor what the next caller gets.

**Threads.** The bookkeeping is locked, so one cache may serve several threads (docs/threads.md);
the planning itself runs outside the lock.

**Robot identity.** A robot is held by a weak reference: the key is the robot object itself (not
an equal one, not its name), and an entry whose robot was garbage collected never answers for a
new robot that reuses its ``id``.
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import fields, replace
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import Robot

if TYPE_CHECKING:
    from planners.wholebody import WalkPlan, WalkSpec

T = TypeVar("T")

__all__ = ["PLANS", "PlanCache", "per_robot"]

_CONSTANTS: weakref.WeakKeyDictionary[Robot, dict[object, object]] = weakref.WeakKeyDictionary()
_CONSTANTS_LOCK = threading.Lock()


def per_robot(robot: Robot, key: object, make: Callable[[], T]) -> T:
    """A constant of a robot the planners use on every call, computed once per robot object.

    ``make()`` is called the first time ``(robot, key)`` is asked for and its value kept for as
    long as the robot lives (a weak reference, as :class:`PlanCache`: the robot object itself,
    never an equal one). A robot is immutable once built, so its standing pose, leg length and
    batched leg kinematics are functions of the robot alone. An exception of ``make`` is raised
    and nothing is kept. The caller must not change the value in place (copy what it hands on).

    Args:
        robot: The robot.
        key: What is cached (hashable), e.g. ``("standing", 0.31)``.
        make: Computes the value.
    """
    with _CONSTANTS_LOCK:
        found = _CONSTANTS.setdefault(robot, {})
        if key in found:
            return found[key]  # type: ignore[return-value]
    value = make()  # outside the lock; two threads may compute one constant: the same value
    with _CONSTANTS_LOCK:
        return _CONSTANTS.setdefault(robot, {}).setdefault(key, value)  # type: ignore[return-value]


def _copy(plan: WalkPlan) -> WalkPlan:
    """The plan with a copy of each of its arrays (spec, gait and speed are immutable)."""
    arrays = {
        f.name: getattr(plan, f.name).copy()
        for f in fields(plan)
        if isinstance(getattr(plan, f.name), np.ndarray)
    }
    return replace(plan, **arrays)


def _nbytes(plan: WalkPlan) -> int:
    """Bytes of the plan's arrays."""
    return sum(
        getattr(plan, f.name).nbytes
        for f in fields(plan)
        if isinstance(getattr(plan, f.name), np.ndarray)
    )


class PlanCache:
    """Least-recently-used cache of planned walks (module docstring).

    At most ``maxsize`` plans and ``max_bytes`` of their arrays are kept, the least recently used
    forgotten first; a plan larger than ``max_bytes`` alone is returned and not kept. (A report
    plan, 100 samples of a 12-joint robot, has ~55 kB of arrays: the defaults keep the ~450
    walks of the full report (22 MB), whose later steps evaluate walks of its first ones again.)

    Args:
        maxsize: Largest number of plans kept, >= 1.
        max_bytes: Largest total size of the kept plans' arrays [bytes], >= 1.

    Raises:
        InvalidInput: If ``maxsize`` or ``max_bytes`` is not an integer >= 1.
    """

    def __init__(self, maxsize: int = 1024, max_bytes: int = 32_000_000):
        for name, value in (("maxsize", maxsize), ("max_bytes", max_bytes)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidInput(name, f"{value!r}; must be an integer >= 1")
        self.maxsize = maxsize
        self.max_bytes = max_bytes
        self.hits = 0
        self.misses = 0
        self.nbytes = 0
        self._plans: OrderedDict[tuple[int, str], tuple[weakref.ref[Robot], WalkPlan, int]] = (
            OrderedDict()
        )
        self._lock = threading.Lock()  # the bookkeeping; planning runs outside it

    def __len__(self) -> int:
        """Number of plans kept."""
        return len(self._plans)

    def clear(self) -> None:
        """Forget every plan (and the hit and miss counts)."""
        with self._lock:
            self._plans.clear()
            self.hits = self.misses = self.nbytes = 0

    def plan(self, robot: Robot, spec: WalkSpec) -> WalkPlan:
        """:func:`planners.wholebody.plan_walk` of ``(robot, spec)``, planned once and copied.

        Args:
            robot: The robot.
            spec: The walk.

        Returns:
            A plan equal to a fresh ``plan_walk(robot, spec)``, with arrays of its own.

        Raises:
            As :func:`planners.wholebody.plan_walk` (errors are not cached).
        """
        from planners.wholebody import plan_walk

        key = (id(robot), repr(spec))  # repr: exact floats, and tells -0.0 from 0.0, 1 from 1.0
        with self._lock:
            found = self._plans.get(key)
            if found is not None and found[0]() is robot:
                self._plans.move_to_end(key)
                self.hits += 1
                return _copy(found[1])
            self.misses += 1
        plan = plan_walk(robot, spec)  # two threads may plan one walk at once: the same plan
        size = _nbytes(plan)
        with self._lock:
            if key in self._plans:  # another thread's, or an entry whose robot is gone
                self._forget(key)
            if size <= self.max_bytes:
                self._plans[key] = (weakref.ref(robot), _copy(plan), size)
                self.nbytes += size
                while len(self._plans) > self.maxsize or self.nbytes > self.max_bytes:
                    self._forget(next(iter(self._plans)))
        return plan

    def _forget(self, key: tuple[int, str]) -> None:
        self.nbytes -= self._plans.pop(key)[2]


PLANS = PlanCache()
"""The process's plan cache (the sweep's :func:`~quadruped_dyn.analysis.sweep.evaluate_walk` plans
through it)."""

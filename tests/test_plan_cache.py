"""The in-process cache of planned walks (planners.plan_cache): exact, bounded, no aliasing."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from planners.plan_cache import PLANS, PlanCache, _nbytes
from planners.wholebody import WalkSpec, leg_length, plan_and_solve, plan_walk
from quadruped_dyn.exceptions import InvalidInput, UnreachableTarget
from quadruped_dyn.robot import Robot


def _spec(stride: float, **kw) -> WalkSpec:
    return WalkSpec(gait="trot", period=0.5, stride=stride, samples_per_cycle=16, cycles=1, **kw)


def _assert_same_plan(a, b) -> None:
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
            assert x.dtype == y.dtype
        else:
            assert x == y, f.name


def test_a_cached_plan_is_the_fresh_plan_and_owns_its_arrays(collie2):
    cache = PlanCache(maxsize=4)
    fresh = plan_walk(collie2, _spec(0.05))
    first = cache.plan(collie2, _spec(0.05))  # a miss: planned
    second = cache.plan(collie2, _spec(0.05))  # a hit: the kept copy, copied
    assert (cache.misses, cache.hits, len(cache)) == (1, 1, 1)
    _assert_same_plan(first, fresh)
    _assert_same_plan(second, fresh)
    for plan in (first, second):  # no caller can change what the next one gets
        for name in ("t", "q", "v", "a", "contact", "feet", "roll_angle"):
            arr = getattr(plan, name)
            arr[...] = np.logical_not(arr) if arr.dtype == bool else arr + 1.0
    _assert_same_plan(cache.plan(collie2, _spec(0.05)), fresh)


def test_every_spec_field_and_the_robot_object_are_the_key(collie2):
    cache = PlanCache()
    specs = [
        _spec(0.05),
        _spec(0.05, swing_height=0.02),
        _spec(0.05, roll="none"),
        _spec(0.05, hip_height=0.9 * leg_length(collie2)),
        WalkSpec(gait="pace", period=0.5, stride=0.05, samples_per_cycle=16, cycles=1),
        WalkSpec(gait="trot", period=0.6, stride=0.05, samples_per_cycle=16, cycles=1),
        WalkSpec(gait="trot", period=0.5, stride=0.05, samples_per_cycle=20, cycles=1),
        WalkSpec(gait="trot", period=0.5, stride=0.05, samples_per_cycle=16, cycles=2),
        WalkSpec(gait="trot", period=0.5, stride=0.05, duty_factor=0.6, samples_per_cycle=16),
    ]
    for spec in specs:
        _assert_same_plan(cache.plan(collie2, spec), plan_walk(collie2, spec))
    assert cache.misses == len(specs) and cache.hits == 0
    other = Robot.collie2()  # an equal robot, another object: planned again, not assumed equal
    cache.plan(other, _spec(0.05))
    assert cache.misses == len(specs) + 1
    # exact floats: a stride one ulp away is another walk
    cache.plan(collie2, _spec(np.nextafter(0.05, 1.0)))
    assert cache.misses == len(specs) + 2


def test_the_cache_is_bounded_least_recently_used_first(collie2):
    cache = PlanCache(maxsize=2)
    for S in (0.01, 0.02, 0.01, 0.03):  # 0.01 asked again: 0.02 is the least recently used
        cache.plan(collie2, _spec(S))
    assert len(cache) == 2 and (cache.misses, cache.hits) == (3, 1)
    cache.plan(collie2, _spec(0.01))
    assert cache.hits == 2
    cache.plan(collie2, _spec(0.02))
    assert cache.misses == 4 and len(cache) == 2
    cache.clear()
    assert len(cache) == 0 and cache.hits == cache.misses == 0
    for bad in (0, -1, 2.5, True):
        with pytest.raises(InvalidInput, match="maxsize"):
            PlanCache(maxsize=bad)
        with pytest.raises(InvalidInput, match="max_bytes"):
            PlanCache(max_bytes=bad)


def test_the_cache_is_bounded_in_bytes(collie2):
    one = plan_walk(collie2, _spec(0.01))
    arrays = ("t", "q", "v", "a", "contact", "feet", "roll_angle")
    size = sum(getattr(one, name).nbytes for name in arrays)
    cache = PlanCache(max_bytes=size + size // 2)  # room for one plan
    for S in (0.01, 0.02):
        cache.plan(collie2, _spec(S))
    assert len(cache) == 1 and cache.nbytes == size
    cache.plan(collie2, _spec(0.02))
    assert cache.hits == 1
    small = PlanCache(max_bytes=size - 1)  # a plan larger than the bound: returned, not kept
    _assert_same_plan(small.plan(collie2, _spec(0.01)), one)
    assert len(small) == 0 and small.nbytes == 0


def test_errors_are_raised_and_not_kept(collie2):
    cache = PlanCache()
    for _ in range(2):
        with pytest.raises(UnreachableTarget):
            cache.plan(collie2, _spec(1.9))
    assert cache.misses == 2 and len(cache) == 0


def test_plan_and_solve_through_a_cache_is_the_uncached_result(collie2):
    cache = PlanCache()
    spec = _spec(0.04)
    ref = plan_and_solve(collie2, spec)
    for mu in (0.6, 0.6, 0.3):  # the plan does not depend on the contact settings
        got = plan_and_solve(collie2, spec, mu=mu, plans=cache)
        if mu == 0.6:
            np.testing.assert_array_equal(got.trajectory.u, ref.trajectory.u)
            assert got.summary == ref.summary
        _assert_same_plan(got.plan, ref.plan)
    assert (cache.misses, cache.hits) == (1, 2)


def test_the_sweep_evaluates_walks_through_the_process_cache():
    from quadruped_dyn.analysis.sweep import evaluate_walk, walk_params

    params = walk_params(
        robot="collie2", gait="trot", period=0.5, stride=0.03, samples_per_cycle=16, cycles=1,
        mu=0.6, objective="joule", swing_height=0.03,
    )  # fmt: skip
    PLANS.clear()
    first = evaluate_walk(params)
    again = evaluate_walk({**params, "mu": 0.4})  # another point, the same walk
    assert (PLANS.misses, PLANS.hits) == (1, 1)
    _assert_same_plan(again.plan, first.plan)
    np.testing.assert_array_equal(evaluate_walk(params).trajectory.u, first.trajectory.u)


def test_one_cache_serves_several_threads(collie2):
    from concurrent.futures import ThreadPoolExecutor

    cache = PlanCache(maxsize=2)  # small: the threads also evict each other's plans
    strides = [0.01, 0.02, 0.03] * 4
    with ThreadPoolExecutor(4) as pool:
        plans = list(pool.map(lambda S: cache.plan(collie2, _spec(S)), strides))
    for S, plan in zip(strides, plans, strict=True):
        _assert_same_plan(plan, plan_walk(collie2, _spec(S)))
    assert cache.hits + cache.misses == len(strides) and len(cache) <= 2
    assert cache.nbytes == len(cache) * _nbytes(plans[0])  # the books agree with what is kept


def test_per_robot_constants_are_kept_per_robot_object_and_handed_out_as_copies(collie2):
    """per_robot computes a constant once per robot object (an equal robot is another key), a
    failed computation keeps nothing, and the standing pose is a fresh array on every call."""
    import gc
    import weakref

    from planners.plan_cache import _CONSTANTS, per_robot
    from planners.wholebody import _nominal_offsets, _standing, standing_configuration

    calls = []
    assert per_robot(collie2, ("test", 1), lambda: calls.append(1) or 7) == 7
    assert per_robot(collie2, ("test", 1), lambda: calls.append(1) or 8) == 7
    assert calls == [1]
    with pytest.raises(ZeroDivisionError):
        per_robot(collie2, ("test", 2), lambda: 1 / 0)
    assert ("test", 2) not in _CONSTANTS[collie2]
    other = Robot.collie2()
    assert per_robot(other, ("test", 1), lambda: 9) == 9
    ref = weakref.ref(other)
    del other
    gc.collect()
    assert ref() is None and all(r is not None for r in _CONSTANTS.keys())
    q = standing_configuration(collie2)
    q[:] = np.nan  # the caller's array: the kept pose is untouched
    hips, hip_z = _nominal_offsets(collie2)
    fresh = _standing(collie2, 0.85 * leg_length(collie2), hips, hip_z)
    np.testing.assert_array_equal(standing_configuration(collie2), fresh)

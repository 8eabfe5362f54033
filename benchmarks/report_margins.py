"""CPU time of the report's repeated planning work: the crawl's static margins and re-planned walks.

Two measurements, each the minimum over ``--repeats`` runs of ``time.process_time``:

* **margins**: what the report asks of the crawl's static-margin criterion, on a fresh
  ``gait_stability`` of the robot: ``max_stable_stride`` at each period of the preset's grid (the
  compute step's scan and bisection) and ``is_stable`` at each grid walk's stride
  ``S = V alpha T`` (the energy grid of the assemble step); the count of margins computed;
* **plans**: one ``plan_walk`` of a report walk (trot, T = 0.6 s, S = 0.06 m, one cycle) against
  the same walk from a warm :class:`planners.plan_cache.PlanCache` (a copy of the kept plan).

Run it on two trees to compare (``PYTHONPATH=TREE python benchmarks/report_margins.py``)::

    python benchmarks/report_margins.py [--preset default|quick] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

from planners.gaits import make_gait
from planners.wholebody import WalkSpec, plan_walk
from quadruped_dyn.analysis.criteria.stability import gait_stability
from quadruped_dyn.analysis.report.settings import ReportSettings
from quadruped_dyn.registry import get_robot


def _margins(robot, settings: ReportSettings) -> tuple[float, int]:
    t0 = time.process_time()
    stab = gait_stability(robot)
    alpha = make_gait("crawl").duty_factor
    for T in settings.periods:
        stab.max_stable_stride("crawl", T)
    for T in settings.periods:
        for V in settings.speeds:
            stab.is_stable("crawl", T, V * alpha * T)
    return time.process_time() - t0, len(stab.limit("crawl").margins)  # type: ignore[attr-defined]


def _plans(robot, repeats: int) -> tuple[float, float | None]:
    spec = WalkSpec(gait="trot", period=0.6, stride=0.06, samples_per_cycle=100, cycles=1)
    fresh = min(_timed(lambda: plan_walk(robot, spec)) for _ in range(repeats))
    try:
        from planners.plan_cache import PlanCache
    except ImportError:  # a tree without the cache
        return fresh, None
    cache = PlanCache()
    cache.plan(robot, spec)
    return fresh, min(_timed(lambda: cache.plan(robot, spec)) for _ in range(repeats))


def _timed(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main() -> None:
    """Print the two measurements."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=("default", "quick"), default="default")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    settings = getattr(ReportSettings, args.preset)()
    robot = get_robot(settings.robot)
    runs = [_margins(robot, settings) for _ in range(args.repeats)]
    print(
        f"margins ({args.preset}): {min(t for t, _ in runs):.2f} s CPU, "
        f"{runs[0][1]} margins (min of {args.repeats})"
    )
    fresh, hit = _plans(robot, args.repeats)
    cached = "no cache in this tree" if hit is None else f"{hit * 1e3:.2f} ms from the cache"
    print(f"plan of a report walk: {fresh * 1e3:.1f} ms planned, {cached}")


if __name__ == "__main__":
    main()

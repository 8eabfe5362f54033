"""CPU time of ``plan_walk`` per sample, the leg IK's Newton iterations compiled and in numpy.

For each benchmark walk (``common.walk_spec``: one cycle, the robots at Collie-2's Froude
number), the minimum over ``--repeats`` runs of ``time.process_time`` of ``plan_walk`` [µs per
sample] with ``planners.leg_batch.COMPILED_LEGS`` True and False, the two alternated in one
process (the machine may be shared: alternation and CPU time keep the ratio honest), and the
ratio; then the largest difference of the two plans' q, v and a (the compiled iterations agree
with numpy's to round-off, tests/test_legs_kernel.py). The reference is the engine's own numpy
path, the one every machine without a C compiler runs. BLAS threads pinned to 1. Writes JSON
(default ``benchmarks/results/planning_cpu.json``) and prints a markdown table::

    python benchmarks/planning_cpu.py [--robots collie2 solo12 go2 anymal_b]
        [--gaits trot pace crawl crawl-shift] [--samples-per-cycle 40 100 400] [--repeats 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from planners import leg_batch  # noqa: E402
from planners.wholebody import plan_walk  # noqa: E402
from quadruped_dyn.registry import get_robot  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    CRAWL_SHIFT,
    RESULTS_DIR,
    machine_info,
    table,
    walk_spec,
    write_json,
)


def _row(name: str, gait: str, n: int, repeats: int) -> dict[str, Any]:
    robot = get_robot(name)
    spec = walk_spec(robot, gait, samples_per_cycle=n)
    best = {True: np.inf, False: np.inf}
    plans = {}
    for flag in (True, False):  # warm-up, and the plans to compare
        leg_batch.COMPILED_LEGS = flag
        plans[flag] = plan_walk(robot, spec)
    for _ in range(repeats):
        for flag in (True, False):
            leg_batch.COMPILED_LEGS = flag
            t0 = time.process_time()
            plan_walk(robot, spec)
            best[flag] = min(best[flag], time.process_time() - t0)
    leg_batch.COMPILED_LEGS = leg_batch._compiled_legs is not None
    diff = max(
        float(np.max(np.abs(getattr(plans[True], k) - getattr(plans[False], k))))
        for k in ("q", "v", "a")
    )
    return {
        "robot": name,
        "gait": gait,
        "samples": n,
        "compiled_us": best[True] / n * 1e6,
        "numpy_us": best[False] / n * 1e6,
        "speedup": best[False] / best[True],
        "max_diff": diff,
    }


def main() -> None:
    """Time ``plan_walk`` both ways on every requested walk; print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["collie2", "solo12", "go2", "anymal_b"])
    parser.add_argument("--gaits", nargs="+", default=["trot", "pace", "crawl", CRAWL_SHIFT])
    parser.add_argument("--samples-per-cycle", nargs="+", type=int, default=[40, 100, 400])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / "planning_cpu.json")
    args = parser.parse_args()
    if leg_batch._compiled_legs is None:
        sys.exit("planning_cpu.py: planners._legs is not built here; nothing to compare")
    info = machine_info()
    rows = [
        _row(name, gait, n, args.repeats)
        for name in args.robots
        for gait in args.gaits
        if not (gait == CRAWL_SHIFT and get_robot(name).sole is not None)  # point feet only
        for n in args.samples_per_cycle
    ]
    info["load_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    write_json(args.out, {"machine": info, "rows": rows})
    print(
        table(
            rows,
            [
                ("robot", "robot", ""),
                ("gait", "gait", ""),
                ("samples", "N", ""),
                ("compiled_us", "compiled µs", "{:.1f}"),
                ("numpy_us", "numpy µs", "{:.1f}"),
                ("speedup", "numpy/compiled", "{:.2f}"),
                ("max_diff", "largest difference of q, v, a", "{:.1e}"),
            ],
        )
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

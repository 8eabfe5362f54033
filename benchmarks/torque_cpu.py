"""CPU time of ``solve_sequence`` per sample on the benchmark walks, infeasible samples apart.

For each walk (``walk_problem``: one planned cycle, the robots at Collie-2's Froude number), the
minimum over ``--repeats`` runs of ``time.process_time`` [µs per sample] of ``solve_sequence``
on all samples, on the feasible samples alone and on the infeasible samples alone (each its own
call, as ``solver_speed.py`` times them), and the infeasible/feasible ratio; then a call of as
many feasible samples as there are infeasible ones (each infeasible sample's nearest feasible
neighbour of the same stance set) and the infeasible call's time over it: a call of 2–4 samples
costs ~1–3 ms whatever they are, so the first ratio of a walk with few infeasible samples
measures mostly that per-call work, the second the price of infeasibility alone. CPU time, not wall
time: steadier than ``solver_speed.py``'s wall-clock medians on a shared machine, a check of
its engine column. BLAS threads pinned to 1. Run it on two trees to compare
(``PYTHONPATH=TREE python benchmarks/torque_cpu.py``, alternating the trees)::

    python benchmarks/torque_cpu.py [--robots collie2 solo12] [--gaits trot crawl]
        [--samples-per-cycle 100 400] [--repeats 5] [--mu 0.6]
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

from quadruped_dyn import solve_sequence  # noqa: E402
from quadruped_dyn.registry import get_robot  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import walk_problem  # noqa: E402


def _cpu_us(fn: Any, n: int, repeats: int) -> float:
    """Minimum CPU time of ``fn()`` over ``repeats`` runs after one warm-up, per item [µs]."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return float(best / n * 1e6)


def _feasible_neighbours(feas: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Per infeasible sample the nearest feasible one of the same stance set not yet taken.

    A call of these costs what a call of as many samples costs anyway (the per-call work), so
    the infeasible call's time over theirs is the price of infeasibility alone; fewer than the
    infeasible samples where a stance set has too few feasible samples. Sorted indices.
    """
    free = feas.copy()
    out = []
    for i in np.flatnonzero(~feas).tolist():
        same = np.flatnonzero(free & np.all(contact == contact[i], axis=1))
        if same.size:
            j = int(same[np.argmin(np.abs(same - i))])
            free[j] = False
            out.append(j)
    return np.array(sorted(out), dtype=int)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--robots", nargs="+", default=["collie2", "solo12", "go2", "anymal_b"])
    ap.add_argument("--gaits", nargs="+", default=["trot", "pace", "crawl"])
    ap.add_argument("--samples-per-cycle", nargs="+", type=int, default=[100, 400])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mu", type=float, default=0.6)
    args = ap.parse_args(argv)
    print(
        "| walk | N | infeasible | all µs | feasible µs | infeasible µs | infeasible/feasible "
        "| as many feasible µs | infeasible/as many feasible |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.robots:
        robot = get_robot(name)
        for gait in args.gaits:
            for spc in args.samples_per_cycle:
                ps = walk_problem(robot, gait, samples_per_cycle=spc)

                def run(idx: Any, ps: Any = ps, robot: Any = robot) -> Any:
                    return solve_sequence(
                        robot, ps.q[idx], ps.v[idx], ps.a[idx], ps.contact[idx], mu=args.mu
                    )

                feas = np.asarray(run(slice(None)).feasible)
                cells = [_cpu_us(lambda: run(slice(None)), ps.n, args.repeats)]
                for mask in (feas, ~feas):
                    idx = np.flatnonzero(mask)
                    cells.append(
                        _cpu_us(lambda idx=idx: run(idx), idx.size, args.repeats)
                        if idx.size
                        else np.nan
                    )
                ratio = cells[2] / cells[1] if np.isfinite(cells[2]) else np.nan
                near = _feasible_neighbours(feas, ps.contact)
                same = (
                    _cpu_us(lambda near=near: run(near), near.size, args.repeats)
                    if near.size == (~feas).sum() > 0
                    else np.nan
                )
                print(
                    f"| {name} {gait} {spc} | {ps.n} | {int((~feas).sum())} | {cells[0]:.0f} | "
                    f"{cells[1]:.0f} | {cells[2]:.0f} | {ratio:.1f} | {same:.0f} | "
                    f"{cells[2] / same:.1f} |"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""End-to-end throughput of whole trajectories: serial and across worker processes.

Run: ``python benchmarks/throughput.py [--samples-per-cycle 50 100 200 400] [--workers 1 2]
[--cycles 4] [--repeats 3] [--out FILE]``. Writes JSON (default
``benchmarks/results/throughput.json``) and prints a markdown table.

End to end = dynamics terms + projection (or its wrench-space equivalent) + QP, by the engine's
default path :func:`quadruped_dyn.solve_sequence` on Collie-2 trot walks of
:func:`planners.wholebody.plan_walk` (planning is not timed). *Serial*: one process solves the
whole trajectory. *Batched*: the trajectory is cut into one contiguous chunk per worker process
(a warm ``ProcessPoolExecutor``: robot built and code imported once per worker, before timing);
each worker solves its chunk with its own warm-started solver. BLAS threads are pinned to 1 so the
processes do not fight over the cores. The table also gives the CPU time of the slowest worker:
when it is well below the wall time, the workers waited for a core (other load on the machine)
or for inter-process transfers rather than computed.

The machine is calibrated before and after the measurements by
:func:`common.calibrate_parallelism`: busy loops of ≥ 1 s, one alone and one per worker process
at once; their speedup (about 2 on an idle 2-core machine, about 1 when other jobs take a core)
is printed beside every multi-worker speedup, which cannot exceed it.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    RESULTS_DIR,
    ProblemSet,
    calibrate_parallelism,
    machine_info,
    table,
    walk_problem,
    write_json,
)

_ROBOT = None


def _init_worker() -> None:
    """Build the robot once per worker process."""
    global _ROBOT
    from quadruped_dyn import get_robot

    _ROBOT = get_robot("collie2", base="paper")


def _solve_chunk(chunk: tuple[Any, ...]) -> tuple[int, float]:
    """Solve one chunk: (feasible count, CPU time [s])."""
    from quadruped_dyn import solve_sequence

    q, v, a, contact, mu = chunk
    t = time.process_time()
    sol = solve_sequence(_ROBOT, q, v, a, contact, mu=mu)
    return int(sol.feasible.sum()), time.process_time() - t


def _chunks(ps: ProblemSet, n: int, mu: float) -> list[tuple[Any, ...]]:
    """``n`` contiguous chunks (q, v, a, contact, mu) of the problem set."""
    bounds = np.linspace(0, ps.n, n + 1).astype(int)
    return [
        (ps.q[b:e], ps.v[b:e], ps.a[b:e], ps.contact[b:e], mu)
        for b, e in zip(bounds[:-1], bounds[1:], strict=True)
    ]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status (0)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples-per-cycle", type=int, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--cycles", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mu", type=float, default=0.6)
    ap.add_argument("--calibration-seconds", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=RESULTS_DIR / "throughput.json")
    args = ap.parse_args(argv)

    from quadruped_dyn import get_robot

    t0 = time.perf_counter()
    info = machine_info()
    robot = get_robot("collie2", base="paper")
    _init_worker()
    rows: list[dict[str, Any]] = []
    pools = {w: ProcessPoolExecutor(w, initializer=_init_worker) for w in args.workers if w > 1}
    calib: list[dict[str, Any]] = []
    calib_after: list[dict[str, Any]] = []
    try:
        # ≥ 1 s busy loops, serial vs w processes, before and after the measurements
        calib = [calibrate_parallelism(args.calibration_seconds, w) for w in pools]
        for spc in args.samples_per_cycle:
            ps = walk_problem(robot, "trot", samples_per_cycle=spc, cycles=args.cycles)
            serial = None
            for w in args.workers:
                chunks = _chunks(ps, w, args.mu)
                pool_w = pools.get(w)

                def run(
                    chunks: list[tuple[Any, ...]] = chunks,
                    pool: ProcessPoolExecutor | None = pool_w,
                ) -> list[tuple[int, float]]:
                    if pool is None:  # serial: in this process
                        return [_solve_chunk(c) for c in chunks]
                    return list(pool.map(_solve_chunk, chunks))

                run()  # warm-up (imports, first workspaces)
                times, cpu = [], []
                for _ in range(args.repeats):
                    t = time.perf_counter()
                    res = run()
                    times.append(time.perf_counter() - t)
                    feas = sum(r[0] for r in res)
                    cpu.append(max(r[1] for r in res))
                best, med = min(times), float(np.median(times))
                sps = ps.n / med
                if w == 1:
                    serial = sps
                rows.append(
                    {
                        "samples_per_cycle": spc,
                        "samples": ps.n,
                        "workers": w,
                        "median_s": med,
                        "best_s": best,
                        "us_per_sample": med / ps.n * 1e6,
                        "samples_per_s": sps,
                        "speedup_vs_serial": sps / serial if serial else None,
                        "slowest_worker_cpu_s": float(np.median(cpu)),
                        "feasible": feas,
                    }
                )
        calib_after = [calibrate_parallelism(args.calibration_seconds, w) for w in pools]
    finally:
        for p in pools.values():
            p.shutdown()
    avail = {
        c["workers"]: (c["available_parallelism"], a["available_parallelism"])
        for c, a in zip(calib, calib_after, strict=True)
    }
    for r in rows:
        if r["workers"] > 1:
            before, after = avail[r["workers"]]
            r["available_parallelism"] = f"{before:.2f} / {after:.2f}"
            r["available_parallelism_before"] = before
            r["available_parallelism_after"] = after
    cols = [
        ("samples_per_cycle", "samples/cycle", ""),
        ("samples", "N", ""),
        ("workers", "workers", ""),
        ("us_per_sample", "µs/sample", "{:.1f}"),
        ("samples_per_s", "samples/s", "{:.0f}"),
        ("speedup_vs_serial", "× serial", "{:.2f}"),
        ("available_parallelism", "available parallelism before / after", ""),
        ("slowest_worker_cpu_s", "slowest worker CPU s", "{:.3f}"),
        ("median_s", "wall s", "{:.3f}"),
        ("feasible", "feasible", ""),
    ]
    print(table(rows, cols))
    for c, a in zip(calib, calib_after, strict=True):
        print(
            f"\ncalibration: {c['workers']} busy loops of {c['serial_s']:.1f} s in "
            f"{c['workers']} processes ran {c['available_parallelism']:.2f}x one before the "
            f"measurements, {a['available_parallelism']:.2f}x after (ideal {c['workers']}): "
            "the parallel speedup this machine allowed; a '× serial' is judged against it"
        )
    out = {
        "machine": info,
        "calibration": {"before": calib, "after": calib_after},
        "load_average_at_end": os.getloadavg(),
        "rows": rows,
        "runtime_s": time.perf_counter() - t0,
    }
    path = write_json(args.out, out)
    print(
        f"\nmachine: {info['cpu_model']}, {info['usable_cores']} cores SHARED with other jobs, "
        f"load {info['load_average_at_start']} at start, {out['load_average_at_end']} at end; "
        f"wrote {path} in {out['runtime_s']:.0f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

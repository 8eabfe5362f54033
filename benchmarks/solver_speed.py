"""Engine torques against lean independent pipelines, per robot, gait and sampling.

Run: ``python benchmarks/solver_speed.py [--robots collie2 solo12 go2 anymal_b]
[--gaits trot pace crawl crawl-shift] [--samples-per-cycle 100 400] [--repeats 3] [--out FILE]``.
Writes JSON (default ``benchmarks/results/solver_speed.json``) and prints markdown tables.

Per robot, gait and samples per cycle (one cycle of :func:`planners.wholebody.plan_walk`; the
gait ``crawl-shift``, point-foot robots only, is the crawl planned with ``roll="shift"``, which
is torque-feasible on point feet, where the plain crawl has 16-27 % infeasible samples):

* **engine**: :func:`quadruped_dyn.solve_sequence` (the default path), µs per sample = run time
  / N, median over ``--repeats`` runs after one warm-up run;
* **lean**: :mod:`lean` (Pinocchio + numpy + one QP library, none of the engine's projection,
  problem-building or solver code) with quadprog, OSQP and ProxSuite dense, one timed run each
  after a warm-up on the first samples; ``engine / lean`` is the ratio of the two per-sample
  times in the same run. The lean torques are checked against the engine's on the samples both
  call feasible (``max |Δu|``), and the samples where they disagree on feasibility are counted;
* **planning**: the plan_walk call that made the samples, per sample, wall and CPU time
  (``time.process_time``) (timed once, not part of the torque numbers);
* **infeasible samples**: the engine re-timed on the feasible and on the infeasible samples
  apart (one run each, warm), µs per sample of each; and what the infeasible samples add to the
  walk's own call, per infeasible sample (the whole call against the call of its feasible
  samples, minima of 7 interleaved rounds), against a feasible sample's cost in that call.

It ends with cProfile top entries of the engine on Collie-2 trot and on a point-foot trot, and a
table of the speed targets (met or missed, with the measured numbers). The machine's available
parallelism (≥ 1 s busy loops, serial vs 2 processes) and the load average are recorded.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import io  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from quadruped_dyn import Robot  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    CRAWL_SHIFT,
    RESULTS_DIR,
    calibrate_parallelism,
    machine_info,
    repeat_times,
    table,
    walk_problem,
    write_json,
)
from lean import LIBRARIES, dense_qp, lean_model, lean_solve  # noqa: E402

ROBOTS = ("collie2", "solo12", "go2", "anymal_b")
POINT_FOOT_ROBOTS = ("solo12", "go2", "anymal_b")
GAITS = ("trot", "pace", "crawl", CRAWL_SHIFT)
"""The benchmark's walks; ``crawl-shift`` (the crawl with ``roll="shift"``, ``common.walk_problem``)
on point-foot robots only (on Collie-2's soles it is the plain crawl)."""


def _max_du(u: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> float | None:
    """Largest |u − ref| [N·m] over the masked samples, None when none."""
    return float(np.max(np.abs(u[mask] - ref[mask]))) if mask.any() else None


def _per_sample_us(fn: Callable[[], Any], n: int, repeats: int, warmup: int = 1) -> float:
    """Median run time of ``fn`` over ``repeats`` runs / ``n`` [µs]."""
    return float(np.median(repeat_times(fn, repeats=repeats, warmup=warmup)) / n * 1e6)


MARGINAL_ROUNDS = 7
"""Interleaved rounds of the marginal-cost measurement (:func:`_marginal_infeasible`)."""


def _marginal_infeasible(engine: Callable[..., Any], feas: np.ndarray, n: int) -> dict[str, float]:
    """What the infeasible samples add to the call they belong to, per infeasible sample.

    The walk's whole call and the call of its feasible samples alone are timed in
    :data:`MARGINAL_ROUNDS` interleaved rounds (one warm-up each); with the minima ``T_all`` and
    ``T_feas``, an infeasible sample adds ``(T_all - T_feas) / n_infeasible`` and a feasible
    one costs ``T_feas / n_feasible``; their ratio is ``marginal_infeasible_ratio``. (The
    ``infeasible_cost_ratio`` of the row times the infeasible samples in a call of their own,
    which for 2-4 samples measures mostly the per-call work of a tiny call.)
    """
    idx = np.flatnonzero(feas)
    n_inf = n - idx.size
    engine(), engine(idx)
    t_all, t_feas = [], []
    for _ in range(MARGINAL_ROUNDS):
        t_all.append(float(repeat_times(engine, repeats=1, warmup=0)[0]))
        t_feas.append(float(repeat_times(lambda: engine(idx), repeats=1, warmup=0)[0]))
    added = (min(t_all) - min(t_feas)) / n_inf
    feasible = min(t_feas) / idx.size
    return {
        "marginal_infeasible_us": added * 1e6,
        "marginal_feasible_us": feasible * 1e6,
        "marginal_infeasible_ratio": added / feasible,
    }


def bench_row(
    robot: Robot, gait: str, spc: int, *, mu: float, objective: str, repeats: int
) -> dict[str, Any]:
    """One row: engine, lean pipelines, planning and infeasible-sample costs."""
    from quadruped_dyn import solve_sequence

    t, cpu = time.perf_counter(), time.process_time()
    ps = walk_problem(robot, gait, samples_per_cycle=spc, cycles=1)
    plan_us = (time.perf_counter() - t) / ps.n * 1e6
    plan_cpu_us = (time.process_time() - cpu) / ps.n * 1e6
    q, v, a, c = ps.q, ps.v, ps.a, ps.contact

    def engine(idx: Any = slice(None)) -> Any:
        return solve_sequence(robot, q[idx], v[idx], a[idx], c[idx], mu=mu, objective=objective)

    sol = engine()
    feas = np.asarray(sol.feasible)
    engine_us = _per_sample_us(engine, ps.n, repeats)
    row: dict[str, Any] = {
        "robot": robot.name,
        "gait": gait,
        "samples_per_cycle": spc,
        "samples": ps.n,
        "stance_legs": sorted({int(x) for x in c.sum(1)}),
        "engine_us": engine_us,
        "planning_us": plan_us,
        "planning_cpu_us": plan_cpu_us,
        "engine_feasible": int(feas.sum()),
        "engine_infeasible": int((~feas).sum()),
    }
    # engine on the feasible and the infeasible samples apart (warm: after the runs above)
    for key, mask in (("feasible", feas), ("infeasible", ~feas)):
        idx = np.flatnonzero(mask)
        if idx.size:

            def run_subset(idx: np.ndarray = idx) -> Any:
                return engine(idx)

            row[f"engine_{key}_us"] = _per_sample_us(run_subset, idx.size, 1, 0)
    if "engine_infeasible_us" in row and "engine_feasible_us" in row:
        row["infeasible_cost_ratio"] = row["engine_infeasible_us"] / row["engine_feasible_us"]
        row.update(_marginal_infeasible(engine, feas, ps.n))
    lm = lean_model(robot, mu=mu, objective=objective)
    # the engine's (u, f) against the lean rows: how far its "feasible" answers are outside them
    data = robot.model.createData()
    viol_g, viol_eq = [], []
    for i in np.flatnonzero(feas):
        qp = dense_qp(lm, data, q[i], v[i], a[i], c[i])
        f = np.asarray(sol.wrench[i])[c[i]][:, list(lm.comps)].ravel()
        x = np.concatenate([np.asarray(sol.u[i]), f])
        viol_g.append(float(np.max(qp[4] @ x - qp[5], initial=0.0)))
        viol_eq.append(float(np.max(np.abs(qp[2][: len(lm.act)] @ x - qp[3][: len(lm.act)]))))
    viol_g_arr = np.array(viol_g)
    row["engine_max_row_violation"] = float(viol_g_arr.max(initial=0.0))
    row["engine_samples_violating_rows"] = int(np.sum(viol_g_arr > 1e-6))
    row["engine_max_eq2_residual"] = float(max(viol_eq, default=0.0))
    w = min(ps.n, 10)
    for lib in LIBRARIES:
        lean_solve(lm, q[:w], v[:w], a[:w], c[:w], lib)  # warm-up
        t = time.perf_counter()
        u, ok, consistency = lean_solve(lm, q, v, a, c, lib)
        row[f"{lib}_us"] = (time.perf_counter() - t) / ps.n * 1e6
        row[f"ratio_{lib}"] = engine_us / row[f"{lib}_us"]
        row[f"{lib}_feasible"] = int(ok.sum())
        row[f"{lib}_feasibility_mismatch"] = int((ok != feas).sum())
        row[f"{lib}_max_du"] = _max_du(u, np.asarray(sol.u), ok & feas)
    row["max_consistency_residual"] = float(consistency.max(initial=0.0))  # |J a + drift|
    fastest = min(LIBRARIES, key=lambda lib: row[f"{lib}_us"])
    row["fastest_lean"] = fastest
    row["ratio_fastest"] = engine_us / row[f"{fastest}_us"]
    row["planning_ratio_fastest"] = plan_us / row[f"{fastest}_us"]
    row["planning_ratio_engine"] = plan_us / engine_us
    return row


def profile_engine(
    robot: Robot, gait: str, spc: int, *, mu: float, top: int = 12
) -> dict[str, Any]:
    """Profile (cProfile) of solve_sequence on one planned cycle: top entries by internal time."""
    from quadruped_dyn import solve_sequence

    ps = walk_problem(robot, gait, samples_per_cycle=spc, cycles=1)
    args = (robot, ps.q, ps.v, ps.a, ps.contact)
    solve_sequence(*args, mu=mu)  # warm-up
    prof = cProfile.Profile()
    prof.enable()
    solve_sequence(*args, mu=mu)
    prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    total = st.total_tt  # type: ignore[attr-defined]  # pstats' documented-by-use fields
    entries = []
    for (file, line, func), (_cc, nc, tt, ct, _) in st.stats.items():  # type: ignore[attr-defined]
        entries.append(
            {
                "function": f"{Path(file).name}:{line}({func})",
                "calls": nc,
                "tottime_us_per_sample": tt / ps.n * 1e6,
                "cumtime_us_per_sample": ct / ps.n * 1e6,
            }
        )
    entries.sort(key=lambda e: -e["tottime_us_per_sample"])
    return {
        "name": f"{robot.name}-{gait}",
        "samples": ps.n,
        "total_us_per_sample_profiled": total / ps.n * 1e6,
        "top_by_tottime": entries[:top],
    }


def targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The speed issue's targets, each met or missed, with the measured numbers."""
    out = []

    def add(target: str, values: dict[str, float], ok: bool) -> None:
        hi = max(values, key=values.__getitem__)
        lo = min(values, key=values.__getitem__)
        meas = f"worst {values[hi]:.2f} ({hi}), best {values[lo]:.2f} ({lo}), {len(values)} rows"
        if ok:
            meas = f"all {len(values)} rows within; worst {values[hi]:.2f} ({hi})"
        out.append(
            {
                "target": target,
                "measured": meas,
                "values": values,
                "status": "met" if ok else "missed",
            }
        )

    def worst(
        robots: tuple[str, ...], key: str, gaits: tuple[str, ...] = GAITS
    ) -> dict[str, float]:
        vals = {
            f"{r['robot']}-{r['gait']}-{r['samples_per_cycle']}": r[key]
            for r in rows
            if r["robot"] in robots and r["gait"] in gaits and r.get(key) is not None
        }
        return vals

    for robots, label in ((("collie2",), "Collie-2"), (POINT_FOOT_ROBOTS, "point-foot robots")):
        # engine / lean: ≤ 0.25 means the engine needs at most a quarter of the lean time
        vals = worst(robots, "ratio_fastest")
        if vals:
            add(
                f"torques ≤ 0.25x the fastest lean pipeline, {label} (engine/lean)",
                vals,
                max(vals.values()) <= 0.25,
            )
    plan = {
        f"{r['robot']}-{r['gait']}-{r['samples_per_cycle']}": r["planning_ratio_fastest"]
        for r in rows
    }
    add(
        "planning ≤ 1x the fastest lean torque pipeline per sample (planning/lean)",
        plan,
        max(plan.values()) <= 1.0,
    )
    inf = worst(ROBOTS, "infeasible_cost_ratio")
    if inf:
        add("an infeasible sample ≤ 10x a feasible one", inf, max(inf.values()) <= 10.0)
    marginal = worst(ROBOTS, "marginal_infeasible_ratio")
    if marginal:
        add(
            "the same, as what an infeasible sample adds to its walk's call (marginal)",
            marginal,
            max(marginal.values()) <= 10.0,
        )
    for gait, label in (
        ("crawl", "crawl ≤ 1.5x trot per sample (engine)"),
        (CRAWL_SHIFT, "the same, point-foot crawls planned with roll='shift' (all feasible)"),
    ):
        crawl = {}
        for r in rows:
            if r["gait"] != gait:
                continue
            for t in rows:
                if (t["robot"], t["gait"], t["samples_per_cycle"]) == (
                    r["robot"],
                    "trot",
                    r["samples_per_cycle"],
                ):
                    key = f"{r['robot']}-{r['samples_per_cycle']}"
                    crawl[key] = r["engine_us"] / t["engine_us"]
        if crawl:
            add(label, crawl, max(crawl.values()) <= 1.5)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit status (0)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--gaits", nargs="+", default=list(GAITS))
    ap.add_argument("--samples-per-cycle", type=int, nargs="+", default=[100, 400])
    ap.add_argument("--repeats", type=int, default=3, help="timed engine runs (median)")
    ap.add_argument("--mu", type=float, default=0.6)
    ap.add_argument("--objective", default="torque", choices=("torque", "joule"))
    ap.add_argument("--profile-samples", type=int, default=400)
    ap.add_argument("--out", type=Path, default=RESULTS_DIR / "solver_speed.json")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", module="osqp")

    from quadruped_dyn import get_robot

    t_start = time.perf_counter()
    info = machine_info()
    calib = calibrate_parallelism()
    rows, skipped = [], []
    for name in args.robots:
        robot = get_robot(name)
        try:  # warm-up of the planner (imports, caches): not in the planning times
            walk_problem(robot, "trot", samples_per_cycle=16)
        except Exception:  # noqa: BLE001, S110 - the rows below report the failure
            pass
        for gait in args.gaits:
            if gait == CRAWL_SHIFT and name not in POINT_FOOT_ROBOTS:
                continue  # the plain crawl: the shift moves point-foot bodies only
            for spc in args.samples_per_cycle:
                try:
                    row = bench_row(
                        robot, gait, spc, mu=args.mu, objective=args.objective, repeats=args.repeats
                    )
                except Exception as exc:  # noqa: BLE001 - a robot the planner cannot walk: say so
                    skipped.append(f"{name}-{gait}-{spc}: {type(exc).__name__}: {exc}"[:200])
                    continue
                rows.append(row)
                print(
                    f"{name}-{gait}-{spc}: engine {row['engine_us']:.0f} µs, quadprog "
                    f"{row['quadprog_us']:.0f} µs ({time.perf_counter() - t_start:.0f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    profiles = []
    point = next((r for r in args.robots if r in POINT_FOOT_ROBOTS), None)
    for name in [r for r in ("collie2",) if r in args.robots] + ([point] if point else []):
        profiles.append(profile_engine(get_robot(name), "trot", args.profile_samples, mu=args.mu))
    tg = targets(rows) if rows else []
    results = {
        "machine": info,
        "calibration": calib,
        "load_average_at_end": os.getloadavg(),
        "settings": {
            "mu": args.mu,
            "objective": args.objective,
            "repeats": args.repeats,
            "lean_runs": 1,
        },
        "rows": rows,
        "skipped": skipped,
        "profiles": profiles,
        "targets": tg,
        "runtime_s": time.perf_counter() - t_start,
    }
    path = write_json(args.out, results)

    print("### Engine vs lean pipelines (µs per sample)\n")
    cols = [
        ("robot", "robot", ""),
        ("gait", "gait", ""),
        ("samples", "N", ""),
        ("engine_us", "engine", "{:.0f}"),
        ("quadprog_us", "lean quadprog", "{:.0f}"),
        ("osqp_us", "lean OSQP", "{:.0f}"),
        ("proxsuite_us", "lean ProxSuite", "{:.0f}"),
        ("ratio_quadprog", "engine/quadprog", "{:.2f}"),
        ("ratio_osqp", "engine/OSQP", "{:.2f}"),
        ("ratio_proxsuite", "engine/ProxSuite", "{:.2f}"),
        ("ratio_fastest", "engine/fastest lean", "{:.2f}"),
        ("planning_us", "planning", "{:.0f}"),
        ("planning_cpu_us", "planning CPU", "{:.0f}"),
        ("planning_ratio_fastest", "planning/fastest lean", "{:.1f}"),
    ]
    print(table(rows, cols))
    print("\n### Agreement with the engine and infeasible samples\n")
    cols2 = [
        ("robot", "robot", ""),
        ("gait", "gait", ""),
        ("samples", "N", ""),
        ("engine_infeasible", "engine infeasible", ""),
        ("quadprog_feasibility_mismatch", "feasibility differs (quadprog)", ""),
        ("quadprog_max_du", "max |Δu| quadprog N·m", "{:.1e}"),
        ("osqp_max_du", "max |Δu| OSQP N·m", "{:.1e}"),
        ("proxsuite_max_du", "max |Δu| ProxSuite N·m", "{:.1e}"),
        ("max_consistency_residual", "max |J a + drift| m/s²", "{:.0e}"),
        ("engine_samples_violating_rows", "engine 'feasible' outside the rows", ""),
        ("engine_max_row_violation", "by at most N or N·m", "{:.2g}"),
        ("engine_feasible_us", "engine µs/feasible", "{:.0f}"),
        ("engine_infeasible_us", "engine µs/infeasible", "{:.0f}"),
        ("infeasible_cost_ratio", "infeasible/feasible", "{:.1f}"),
        ("marginal_infeasible_us", "µs an infeasible sample adds to its call", "{:.0f}"),
        ("marginal_infeasible_ratio", "added/feasible", "{:.1f}"),
    ]
    print(table(rows, cols2))
    for p in profiles:
        print(
            f"\n### cProfile, {p['name']}, {p['samples']} samples "
            f"({p['total_us_per_sample_profiled']:.0f} µs/sample under the profiler)\n"
        )
        print(
            table(
                p["top_by_tottime"],
                [
                    ("function", "function", ""),
                    ("calls", "calls", ""),
                    ("tottime_us_per_sample", "own µs/sample", "{:.1f}"),
                    ("cumtime_us_per_sample", "cum µs/sample", "{:.1f}"),
                ],
            )
        )
    if tg:
        print("\n### Targets\n")
        print(
            table(
                tg,
                [("target", "target", ""), ("measured", "measured", ""), ("status", "status", "")],
            )
        )
    for s in skipped:
        print(f"\nskipped {s}")
    print(
        f"\nmachine: {info['cpu_model']}, {info['usable_cores']} cores SHARED with other jobs; "
        f"load {info['load_average_at_start']} at start, {results['load_average_at_end']} at end; "
        f"available parallelism (2 x 1 s busy loops) {calib['available_parallelism']:.2f}; "
        f"engine median of {args.repeats} runs, lean 1 run each"
    )
    print(f"wrote {path} in {results['runtime_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

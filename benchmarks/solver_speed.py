"""Solver speed on the same torque problems: eq. (27), ProxSuite variants, OSQP, quadprog.

Run: ``python benchmarks/solver_speed.py [--samples-per-cycle 100] [--repeats 3] [--out FILE]``.
Writes JSON (default ``benchmarks/results/solver_speed.json``) and prints markdown tables.

Two parts, on the same samples (Collie-2 trot, pace and crawl walks of plan_walk; Solo-12 random
states when example-robot-data loads):

* **solver only**: each solver on the identical u-space QP of
  :func:`quadruped_dyn.solvers.build_problem` (H = 2 diag(weights), A_eq, b_eq, G, c, lb, ub),
  time per sample, iterations, max torque difference to the reference (ProxSuite dense, cold,
  eps_abs = 1e-12). Pinocchio's ``contactInverseDynamics`` on the same states is timed too (it
  solves a different problem, see ``PIN_CID_NOTE``).
* **end to end** (terms + projection + QP): the engine's default path (``solve_sequence``,
  trajectory mode), its per-sample reference path, and a straightforward per-sample pipeline with
  qpsolvers + OSQP or quadprog. The ``ratio`` column of both parts is time / the default path's
  end-to-end time per sample on the same problem set, in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    PIN_CID_NOTE,
    RESULTS_DIR,
    machine_info,
    per_call_times,
    repeat_times,
    stats_us,
    table,
    walk_problem,
    write_json,
)

EPS = 1e-10  # the engine's default ProxSuite tolerance
#: OSQP (ADMM) does not reach 1e-10 in reasonable time on these QPs (100k iterations and more):
#: it is asked for 1e-8 with solution polishing, which makes a successful solve accurate.
OSQP_OPTS = {"eps_abs": 1e-8, "eps_rel": 0.0, "polish": True, "max_iter": 10_000}


def _short(exc: Exception) -> str:
    lines = [ln for ln in str(exc).splitlines() if ln.strip()]
    return f"{type(exc).__name__}: {lines[-1] if lines else ''}"[:200]


def _max_du(x, ref):
    d = np.abs(np.asarray(x) - ref)
    return float(np.nanmax(d)) if np.any(np.isfinite(d)) else None


def u_space_problems(ps, settings):
    from quadruped_dyn import build_problem, compute_projection, compute_terms

    legs = np.array(ps.robot.legs)
    out = []
    for i in range(ps.n):
        terms = compute_terms(ps.robot, ps.q[i], ps.v[i], stance=tuple(legs[ps.contact[i]]))
        out.append(build_problem(ps.robot, compute_projection(terms), ps.a[i], settings=settings))
    return out


def qp_arrays(p):
    f = p.standard_form()  # the engine's own, as ProxQPSolver gets it
    return f.P, f.q, f.A, f.b, f.G, f.h, f.lb, f.ub


def proxsuite_rows(problems, u_ref):
    import proxsuite

    from quadruped_dyn import LagrangeSolver, ProxQPSolver

    dense = proxsuite.proxqp.dense
    rows = []

    def engine_solver(label, solver, note=""):
        its = []

        def fn(p):
            u, it, _ = solver._solve_u(p)
            its.append((u, it))

        solver.reset()
        per = per_call_times(fn, problems, warmup=0)  # first pass: includes the cold start
        solver.reset()
        its.clear()
        per = per_call_times(fn, problems, warmup=1)
        us = np.array([u for u, _ in its[-len(problems) :]])
        rows.append(
            {
                "solver": label,
                **stats_us(per),
                "iterations": float(np.mean([it for _, it in its[-len(problems) :]])),
                "max_du": _max_du(us, u_ref),
                "note": note,
            }
        )

    engine_solver(
        "eq. 27 closed form (LagrangeSolver)",
        LagrangeSolver(),
        "no inequalities: differs wherever a contact condition is active",
    )
    engine_solver("ProxSuite dense, cold", ProxQPSolver(warm_start=False))
    engine_solver("ProxSuite dense, warm start", ProxQPSolver())
    engine_solver(
        "ProxSuite dense, warm, keep preconditioner", ProxQPSolver(update_preconditioner=False)
    )

    # batch solving: BatchQP + solve_in_parallel, and solve_no_gil in a thread pool
    def batch(nthreads):
        qps = dense.BatchQP()
        for p in problems:
            H, g, A, b, G, c, lb, ub = qp_arrays(p)
            qp = qps.init_qp_in_place(p.robot.k, A.shape[0], G.shape[0] + p.robot.k)
            qp.settings.eps_abs = EPS
            qp.settings.eps_rel = 0.0
            qp.settings.eps_primal_inf = 1e-9
            qp.settings.verbose = False
            C = np.vstack([G, np.eye(p.robot.k)])
            l_in = np.concatenate([np.full(G.shape[0], -1e20), lb])
            u_in = np.concatenate([c, ub])
            qp.init(H, g, A, b, C, l_in, u_in)
        dense.solve_in_parallel(qps, num_threads=nthreads)
        return np.array([qps.get(i).results.x for i in range(qps.size())]), [
            qps.get(i).results.info.iter for i in range(qps.size())
        ]

    def no_gil_args(p):
        H, g, A, b, G, c, lb, ub = qp_arrays(p)
        C = np.vstack([G, np.eye(p.robot.k)])
        return (
            H,
            g,
            A,
            b,
            C,
            np.concatenate([np.full(G.shape[0], -1e20), lb]),
            np.concatenate([c, ub]),
        )

    pre = [no_gil_args(p) for p in problems]

    def no_gil_one(args):
        r = dense.solve_no_gil(*args, eps_abs=EPS, eps_rel=0.0, verbose=False)
        return np.array(r.x), r.info.iter

    def pool(nthreads):
        with ThreadPoolExecutor(nthreads) as ex:
            res = list(ex.map(no_gil_one, pre))
        return np.array([x for x, _ in res]), [it for _, it in res]

    for label, fn in [
        ("ProxSuite BatchQP solve_in_parallel, 1 thread (incl. init)", lambda: batch(1)),
        ("ProxSuite BatchQP solve_in_parallel, 2 threads (incl. init)", lambda: batch(2)),
        ("ProxSuite solve_no_gil, serial (default eps_primal_inf)", lambda: pool(1)),
        ("ProxSuite solve_no_gil, thread pool of 2", lambda: pool(2)),
    ]:
        try:
            out = {}

            def run(out=out, fn=fn):
                out["r"] = fn()

            t = repeat_times(run, repeats=3) / len(problems)
            x, its = out["r"]
            rows.append(
                {
                    "solver": label,
                    **stats_us(t),
                    "iterations": float(np.mean(its)),
                    "max_du": _max_du(x, u_ref),
                    "note": "time per sample = batch time / N (median, p95 over 3 runs)",
                }
            )
        except Exception as exc:  # noqa: BLE001 - report, do not hide
            rows.append({"solver": label, "note": f"failed: {_short(exc)}"})
    return rows


def qpsolvers_rows(problems, u_ref):
    import qpsolvers

    rows = []
    opts = {
        "osqp": OSQP_OPTS,
        "quadprog": {},
    }
    for name, kw in opts.items():
        its = []

        def fn(p, name=name, kw=kw, its=its):
            H, g, A, b, G, c, lb, ub = qp_arrays(p)
            prob = qpsolvers.Problem(H, g, G, c, A, b, lb, ub)
            sol = qpsolvers.solve_problem(prob, solver=name, **kw)
            info = sol.extras.get("info")
            it = getattr(info, "iter", None) if info is not None else sol.extras.get("iterations")
            if it is not None and np.ndim(it) > 0:
                it = int(np.sum(it))
            its.append((sol.x if sol.found else np.full(p.robot.k, np.nan), it))

        per = per_call_times(fn, problems, warmup=1)
        xs = np.array([x for x, _ in its[-len(problems) :]])
        it_vals = [it for _, it in its[-len(problems) :] if it is not None]
        rows.append(
            {
                "solver": f"{name} via qpsolvers",
                **stats_us(per),
                "iterations": float(np.mean(it_vals)) if it_vals else None,
                "max_du": _max_du(xs, u_ref),
                "note": f"{int(np.sum(np.isnan(xs[:, 0])))} not solved"
                if np.isnan(xs).any()
                else "",
            }
        )
    return rows


def pin_cid_row(ps):
    import pinocchio as pin

    robot = ps.robot
    model = robot.model
    data = model.createData()
    items = []
    for i in range(ps.n):
        cms = pin.StdVec_PointContactConstraintModel()
        for leg in np.array(robot.legs)[ps.contact[i]]:
            fr = model.frames[robot.foot_frame_ids[robot.leg_index(leg)]]
            cm = pin.PointContactConstraintModel(model, fr.parentJoint, fr.placement)
            cms.append(cm)
        cds = pin.StdVec_PointContactConstraintData()
        for cm in cms:
            cds.append(cm.createData())
        items.append((ps.q[i], ps.v[i], ps.a[i], cms, cds, np.zeros(3 * len(cms))))
    settings = pin.ProximalSettings(1e-10, 1e-10, 1e-6, 200)

    def fn(it):
        q, v, a, cms, cds, corr = it
        return pin.contactInverseDynamics(model, data, q, v, a, 1e-3, cms, cds, corr, settings)

    try:
        per = per_call_times(fn, items, warmup=1)
    except Exception as exc:  # noqa: BLE001 - report the API problem instead of hiding it
        return {"solver": "pinocchio contactInverseDynamics", "note": f"failed: {_short(exc)}"}
    return {
        "solver": "pinocchio contactInverseDynamics",
        **stats_us(per),
        "iterations": None,
        "max_du": None,
        "note": "different problem (see note)",
    }


def end_to_end_rows(ps, settings, u_ref, repeats):
    import qpsolvers

    from quadruped_dyn import build_problem, compute_projection, compute_terms, solve_sequence

    robot = ps.robot
    legs = np.array(robot.legs)
    args = (robot, ps.q, ps.v, ps.a, ps.contact)

    def straightforward(name):
        out = np.full((ps.n, robot.k), np.nan)
        for i in range(ps.n):
            terms = compute_terms(robot, ps.q[i], ps.v[i], stance=tuple(legs[ps.contact[i]]))
            p = build_problem(robot, compute_projection(terms), ps.a[i], settings=settings)
            H, g, A, b, G, c, lb, ub = qp_arrays(p)
            kw = OSQP_OPTS if name == "osqp" else {}
            x = qpsolvers.solve_qp(H, g, G, c, A, b, lb, ub, solver=name, **kw)
            if x is not None:
                out[i] = x
        return out

    cases = [
        (
            "engine default: solve_sequence (trajectory mode)",
            lambda: solve_sequence(*args, settings=settings).u_closest,
        ),
        (
            "engine trajectory mode, lagrange (eq. 27)",
            lambda: solve_sequence(*args, settings=settings, solver="lagrange").u_closest,
        ),
        (
            "engine per-sample reference path",
            lambda: solve_sequence(*args, settings=settings, trajectory_mode=False).u_closest,
        ),
        ("per-sample pipeline + qpsolvers OSQP", lambda: straightforward("osqp")),
        ("per-sample pipeline + qpsolvers quadprog", lambda: straightforward("quadprog")),
    ]
    rows = []
    for label, fn in cases:
        out = {}

        def run(out=out, fn=fn):
            out["u"] = fn()

        slow = "OSQP" in label  # ~100x slower than the rest: one timed run keeps the budget
        t = repeat_times(run, repeats=1 if slow else repeats, warmup=0 if slow else 1) / ps.n
        rows.append(
            {
                "solver": label,
                **stats_us(t),
                "max_du": _max_du(out["u"], u_ref),
                "note": "per sample = run time / N (median, p95 over runs)",
            }
        )
    return rows


def reference(problems):
    from quadruped_dyn import ProxQPSolver

    s = ProxQPSolver(eps_abs=1e-12, warm_start=False)
    sols = [s.solve(p) for p in problems]
    u = np.array([x.u for x in sols])
    ok = np.array([x.feasible for x in sols])
    u[~ok] = np.nan  # infeasible samples: no reference torques, left out of max |du|
    return u, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples-per-cycle", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mu", type=float, default=0.6)
    ap.add_argument("--out", type=Path, default=RESULTS_DIR / "solver_speed.json")
    args = ap.parse_args(argv)
    # OSQP's "max iterations" / "infeasible" warnings: counted in the "not solved" note instead
    warnings.filterwarnings("ignore", module="qpsolvers")

    from quadruped_dyn import ContactSettings, get_robot

    t_start = time.perf_counter()
    info = machine_info()
    settings = ContactSettings(mu=args.mu)
    collie = get_robot("collie2", base="paper")
    sets = [
        walk_problem(collie, gait, samples_per_cycle=args.samples_per_cycle)
        for gait in ("trot", "pace", "crawl")
    ]
    for other in ("solo12", "go2"):
        try:  # point-foot robots: their trot (with the planner's balancing sway), 2 stance legs
            sets.append(
                walk_problem(get_robot(other), "trot", samples_per_cycle=args.samples_per_cycle)
            )
        except Exception as exc:  # noqa: BLE001 - example-robot-data missing: say so
            print(f"{other} not benchmarked: {_short(exc)}")
    results = {"machine": info, "note": PIN_CID_NOTE, "problems": []}
    for ps in sets:
        problems = u_space_problems(ps, settings)
        u_ref, ref_ok = reference(problems)
        e2e = end_to_end_rows(ps, settings, u_ref, args.repeats)
        default = e2e[0]["median_us"]
        solver_rows = proxsuite_rows(problems, u_ref) + qpsolvers_rows(problems, u_ref)
        solver_rows.append(pin_cid_row(ps))
        for r in e2e + solver_rows:
            if r.get("median_us") is not None:
                r["ratio"] = r["median_us"] / default
        entry = {
            "name": ps.name,
            "source": ps.source,
            "samples": ps.n,
            "stance_legs": sorted({int(x) for x in ps.contact.sum(1)}),
            "reference_feasible": int(ref_ok.sum()),
            "end_to_end": e2e,
            "solver_only": solver_rows,
        }
        results["problems"].append(entry)
        cols = [
            ("solver", "solver", ""),
            ("median_us", "median µs", "{:.1f}"),
            ("p95_us", "p95 µs", "{:.1f}"),
            ("iterations", "iter", "{:.1f}"),
            ("max_du", "max |Δu| N·m", "{:.1e}"),
            ("ratio", "× default", "{:.2f}"),
            ("note", "note", ""),
        ]
        print(
            f"\n### {ps.name} ({ps.source}, {ps.n} samples, {int(ref_ok.sum())} feasible, "
            f"stance legs {entry['stance_legs']})"
        )
        print("\nEnd to end (terms + projection + QP), per sample:\n")
        print(table(e2e, cols))
        print("\nSolver only, same u-space QP, per sample:\n")
        print(table(solver_rows, cols))
    print(f"\nNote: {PIN_CID_NOTE}")
    results["runtime_s"] = time.perf_counter() - t_start
    path = write_json(args.out, results)
    print(
        f"\nmachine: {info['cpu_model']}, {info['usable_cores']} cores, "
        f"load {info['load_average_at_start']}"
    )
    print(f"wrote {path} in {results['runtime_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The ``sweep`` subcommand: a resumable grid of walks, gaits x periods x strides (docs/cli.md).

``quadruped-dyn sweep --gaits ... --periods ... --strides ... --out DIR`` runs the grid
(:mod:`quadruped_dyn.analysis.sweep`) on local processes or a Dask cluster and prints one line per
point.
"""

from __future__ import annotations

import argparse
import math

from planners.gaits import GAITS
from quadruped_dyn.cli.args import (
    add_parallel_arguments,
    add_solver_argument,
    add_stability_arguments,
    count,
    list_of,
    load_robot,
    output_dir,
    positive,
)
from quadruped_dyn.exceptions import InvalidInput

__all__ = ["register"]


def _cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep and print one line per point (torque feasibility and stability)."""
    from quadruped_dyn.analysis.criteria.stability import gait_stability, walk_verdict
    from quadruped_dyn.analysis.sweep import run_sweep, walk_grid, walk_point
    from quadruped_dyn.exceptions import UnknownGait

    gaits = tuple(g.strip() for g in args.gaits.split(",") if g.strip())
    if not gaits:
        raise InvalidInput("--gaits", "needs at least one gait")
    for g in gaits:
        if g not in GAITS:
            raise UnknownGait(g, GAITS)
    for g in dict.fromkeys(gaits):
        if GAITS[g].stability is None:
            print(f"note: {g} has no stability criterion: {GAITS[g].no_stability_reason}")
    points = walk_grid(
        gaits,
        args.periods,
        args.strides,
        robot=args.robot,
        samples_per_cycle=args.samples_per_cycle,
        cycles=args.cycles,
        mu=args.mu,
        objective=args.objective,
        swing_height=args.swing_height,
        max_iter=args.max_iter,
        solver=args.solver,
    )
    stab = gait_stability(
        load_robot(args.robot),
        xi_limit=math.radians(args.xi_limit_deg),
        trot_T_max_at_S0=args.trot_tmax_s0,
    )
    res = run_sweep(
        walk_point,
        points,
        directory=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
    )
    print(
        f"{'gait':<6} {'T [s]':>6} {'S [m]':>7} {'V_G':>7} {'feasible':>8} {'stable':>6} "
        f"{'T_max [s]':>9} {'P [J/m]':>10}  failure"
    )
    for p, r in zip(res.points, res.results, strict=True):
        P = r["P"]
        P_txt = f"{P:10.4g}" if P is not None and math.isfinite(P) else f"{'-':>10}"
        V = r["speed"]
        V_txt = f"{V:7.4f}" if V is not None and math.isfinite(V) else f"{'-':>7}"
        verdict = walk_verdict(stab, p["gait"], p["period"], p["stride"])
        stable = {True: "yes", False: "no", None: "-"}[verdict.stable]
        T_max = verdict.T_max
        T_txt = f"{T_max:9.4f}" if T_max is not None else f"{'-':>9}"
        print(
            f"{p['gait']:<6} {p['period']:6.3f} {p['stride']:7.4f} {V_txt} "
            f"{str(r['feasible']):>8} {stable:>6} {T_txt} {P_txt}  {r['failure']}"
        )
    print(
        f"{len(res.points)} points ({res.n_computed} computed, {res.n_cached} cached); "
        f"results in {res.directory}"
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subcommand to the ``quadruped-dyn`` sub-parsers."""
    s = subparsers.add_parser(
        "sweep",
        help="resumable grid of walks: gaits x periods x strides",
        description="Plan and solve every walk of the grid (Joule-optimal QP torques by default) "
        "and store feasibility and the energies of eq. 20-22 in OUT/results.jsonl as each point "
        "finishes; a rerun computes only the missing points.",
    )
    s.add_argument(
        "--gaits",
        default="trot,pace",
        help=f"comma-separated gaits of {', '.join(GAITS)} (default trot,pace)",
    )
    s.add_argument(
        "--periods",
        type=list_of(float, "--periods"),
        required=True,
        help="comma-separated periods [s]",
    )
    s.add_argument(
        "--strides",
        type=list_of(float, "--strides", allow_zero=True),
        required=True,
        help="comma-separated strides [m]",
    )
    s.add_argument(
        "--robot",
        default="collie2",
        help="registered robot name (default collie2), or a quadruped .urdf or MJCF .xml file "
        "(points keyed by its content: a changed file is recomputed)",
    )
    s.add_argument("--samples-per-cycle", type=count, default=100, help="samples per cycle")
    s.add_argument("--cycles", type=count, default=1, help="cycles per walk (default 1)")
    s.add_argument("--mu", type=positive(float), default=0.6, help="friction coefficient")
    s.add_argument("--objective", choices=["joule", "torque"], default="joule")
    s.add_argument("--swing-height", type=positive(float), default=0.03, help="foot lift [m]")
    add_solver_argument(s)
    add_stability_arguments(s)
    s.add_argument(
        "--max-iter", type=count, default=1000, help="ProxSuite iteration cap per sample"
    )
    s.add_argument(
        "--out", type=output_dir, default="sweeps", help="sweep directory (default sweeps/)"
    )
    add_parallel_arguments(s)
    s.set_defaults(func=_cmd_sweep)

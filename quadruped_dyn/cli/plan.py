"""The ``plan`` subcommand: plan and solve one walk, write its file and figures (docs/cli.md)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from planners.gaits import GAITS
from quadruped_dyn.cli.args import (
    add_solver_argument,
    add_stability_arguments,
    count,
    load_robot,
    output_file,
    positive,
    stability_judge,
)

__all__ = ["register"]


def _cmd_plan(args: argparse.Namespace) -> int:
    """Plan, solve and summarise one walk; 0 when torque-feasible and stable, else 1."""
    from planners.wholebody import WalkSpec, plan_and_solve

    robot = load_robot(args.robot)
    if args.plots:
        from quadruped_dyn.plots import check_directory

        check_directory(args.plots)  # before the work: a bad folder fails at once
    spec = WalkSpec(
        gait=args.gait,
        period=args.period,
        stride=args.stride,
        duty_factor=args.duty_factor,
        samples_per_cycle=args.samples_per_cycle,
        cycles=args.cycles,
        roll=args.roll,
        support=args.support,
    )
    judge = stability_judge(robot, args)  # before the work: bad inputs fail at once
    res = plan_and_solve(
        robot,
        spec,
        mu=args.mu,
        objective=args.objective,
        solver=args.solver,
        progress=True,
        stability=judge,
    )
    s = res.summary
    print(
        f"{robot.name} {spec.gait}: T = {spec.period} s, S = {spec.stride} m, "
        f"alpha = {res.plan.gait.duty_factor}, {s.n_samples} samples"
    )
    print(s.describe())
    ok = np.isfinite(res.trajectory.u).all(axis=1)
    if ok.any():
        from quadruped_dyn.solvers import objective_weights

        w = objective_weights(robot, "joule")
        dt = spec.period / spec.samples_per_cycle
        last = slice(len(ok) - spec.samples_per_cycle, len(ok))
        if ok[last].all():
            e_joule = float(np.sum(res.trajectory.u[last] ** 2 * w) * dt)
            P_val = e_joule / (s.speed * spec.period) if s.speed > 0 else math.inf
            if math.isfinite(P_val):
                P = f"{P_val:.4f} J/m"
            elif s.speed > 0:  # a stride of 1e-320 m: E_e / (V_G T) beyond float64
                P = f"beyond float64 (V_G = {s.speed:.3g} m/s covers almost no distance)"
            else:
                P = "undefined (V_G = 0: stepping in place covers no distance)"
            print(f"Joule loss per cycle (eq. 21): {e_joule:.4f} J, P = E_e/(V_G T) (eq. 22): {P}")
    if args.sizing:
        from quadruped_dyn.sizing import size_actuators

        print(size_actuators(robot, res, progress=True).describe())
    if args.out:
        path = res.trajectory.save(args.out)
        print(f"wrote {path}")
    if args.plots:
        from quadruped_dyn.plots import walk_figures

        for fig in walk_figures(res.trajectory, robot, args.plots).values():
            print(f"wrote {fig.path}")
    if s.valid:
        return 0
    why = []
    if not s.feasible:
        why.append(f"torque-infeasible ({s.n_infeasible}/{s.n_samples} samples)")
    if s.stable is False:
        why.append("unstable by the gait's stability criterion")
    elif s.stable is None:
        why.append("stability unknown (no criterion for this walk)")
    print(f"not a valid walk: {'; '.join(why)}")
    return 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``plan`` subcommand to the ``quadruped-dyn`` sub-parsers ``sub``."""
    p = sub.add_parser("plan", help="plan one steady walk, compute its torques, write the file")
    p.add_argument(
        "--gait",
        required=True,
        choices=list(GAITS),
        help="a registered gait (planners.gaits.GAITS, docs/gaits.md)",
    )
    p.add_argument("--period", type=positive(float), required=True, help="period T [s]")
    p.add_argument("--stride", type=float, required=True, help="stride S relative to the body [m]")
    p.add_argument("--robot", default="collie2", help="registered robot name (default collie2)")
    p.add_argument("--duty-factor", type=positive(float), default=None, help="duty factor alpha")
    p.add_argument("--samples-per-cycle", type=count, default=100)
    p.add_argument("--cycles", type=count, default=2)
    p.add_argument("--mu", type=positive(float), default=0.6, help="friction coefficient")
    p.add_argument("--objective", choices=["torque", "joule"], default="torque")
    add_solver_argument(p)
    add_stability_arguments(p)
    p.add_argument("--roll", choices=["pendulum", "none", "shift"], default="pendulum")
    p.add_argument(
        "--support",
        choices=["constant", "galerkin"],
        default="constant",
        help="body height in support: constant, or the sec. 6.2.2 Galerkin motion",
    )
    p.add_argument(
        "--sizing",
        action="store_true",
        help="also print the actuator sizing table: per joint group the smallest scale of its "
        "torque limits that makes every sample feasible (docs/sizing.md)",
    )
    p.add_argument(
        "--out", type=output_file(".npz"), default=None, help="trajectory file to write (.npz)"
    )
    p.add_argument(
        "--plots",
        default=None,
        metavar="DIR",
        help="write the walk's figures (torques, contact forces, centre of pressure) as PNG "
        "into DIR (docs/figures.md)",
    )
    p.set_defaults(func=_cmd_plan)

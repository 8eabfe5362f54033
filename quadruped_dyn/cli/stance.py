"""The ``stance`` subcommand: torques and floor wrenches of a standing robot (docs/cli.md)."""

from __future__ import annotations

import argparse

import numpy as np

from quadruped_dyn.cli.args import add_solver_argument, load_robot, positive

__all__ = ["register"]


def _cmd_stance(args: argparse.Namespace) -> int:
    """Torques of a quasi-static stance (all feet down, or a chosen set); 1 when infeasible."""
    from planners.wholebody import standing_configuration
    from quadruped_dyn.torques import solve_torques

    robot = load_robot(args.robot)
    stance = tuple(args.stance.split(",")) if args.stance else robot.legs
    q = standing_configuration(robot, height=args.height)
    zero = np.zeros(robot.nv)
    sol = solve_torques(
        robot,
        q,
        zero,
        zero,
        stance=stance,
        solver=args.solver,
        mu=args.mu,
        objective=args.objective,
    )
    print(f"{robot.name}: stance {','.join(sol.stance)}, solver {sol.solver}: {sol.status}")
    if not sol.feasible:  # never presented as valid: what is printed is labelled the closest
        print(
            "  INFEASIBLE: no torques meet every condition. The closest torques the solver found "
            "(NOT valid; they violate the conditions listed below):"
        )
    for name, u in zip(robot.actuated_joints, sol.u, strict=True):
        print(f"  {name:<22s} {u:+9.4f} N·m")
    for leg, w in zip(robot.legs, sol.wrench, strict=True):
        if leg in sol.stance:
            print(f"  {leg} wrench [N, N·m]: " + " ".join(f"{x:+8.3f}" for x in w))
    for viol in sol.violations:
        print(f"  violated: {viol} {viol.unit}")
    return 0 if sol.feasible else 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``stance`` subcommand to the ``quadruped-dyn`` sub-parsers ``sub``."""
    s = sub.add_parser("stance", help="torques and floor wrenches of a standing robot")
    s.add_argument("--robot", default="collie2", help="registered robot name (default collie2)")
    s.add_argument("--stance", default="", help="comma-separated stance legs (default all)")
    s.add_argument("--height", type=positive(float), default=None, help="base height [m]")
    s.add_argument("--mu", type=positive(float), default=0.6, help="friction coefficient")
    add_solver_argument(s)
    s.add_argument("--objective", choices=["torque", "joule"], default="torque")
    s.set_defaults(func=_cmd_stance)

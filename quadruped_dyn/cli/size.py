"""The ``size`` subcommand: the actuators a robot needs to walk a gait at a target speed.

``quadruped-dyn size --gait trot --speed 0.3`` tries the periods of a grid at that speed (stride
``S = V_G α T``), skips those beyond the gait's stability limit, and sizes the stable walks
(:mod:`quadruped_dyn.analysis.criteria.speed_torque`, docs/sizing.md).
"""

from __future__ import annotations

import argparse

from planners.gaits import GAITS
from quadruped_dyn.cli.args import (
    add_stability_arguments,
    count,
    list_of,
    load_robot,
    positive,
)

__all__ = ["register"]


def _cmd_size(args: argparse.Namespace) -> int:
    """Print the table per period and the best; 0 when a stable period can be sized, else 1."""
    import math

    from quadruped_dyn.analysis.criteria.speed_torque import DEFAULT_PERIODS, torque_for_speed

    robot = load_robot(args.robot)
    res = torque_for_speed(
        robot,
        args.gait,
        args.speed,
        periods=args.periods or DEFAULT_PERIODS,
        samples_per_cycle=args.samples_per_cycle,
        mu=args.mu,
        xi_limit=math.radians(args.xi_limit_deg),
        trot_T_max_at_S0=args.trot_tmax_s0,
    )
    print(res.describe())
    return 0 if res.best is not None else 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``size`` subcommand to the ``quadruped-dyn`` sub-parsers ``sub``."""
    p = sub.add_parser(
        "size",
        help="actuator sizing for a target speed: the torque limits a gait needs at V_G",
        description="For each period of a grid, the walk at the target speed (S = V_G alpha T) "
        "is judged by the gait's stability criterion; the stable ones are planned, solved and "
        "sized: the smallest scale of all torque limits, and the hip pitch torque with the other "
        "joints unlimited, that make every sample torque-feasible (docs/sizing.md).",
    )
    p.add_argument(
        "--gait", required=True, choices=list(GAITS), help="a registered gait (docs/gaits.md)"
    )
    p.add_argument("--speed", type=positive(float), required=True, help="target speed V_G [m/s]")
    p.add_argument("--robot", default="collie2", help="registered robot name (default collie2)")
    p.add_argument(
        "--periods",
        type=list_of(float, "--periods"),
        default=None,
        help="comma-separated periods [s] (default 0.3 to 1.2 by 0.05)",
    )
    p.add_argument(
        "--samples-per-cycle", type=count, default=20, help="samples per period (default 20)"
    )
    p.add_argument("--mu", type=positive(float), default=0.6, help="friction coefficient")
    add_stability_arguments(p)
    p.set_defaults(func=_cmd_size)

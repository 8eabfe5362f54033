"""Argument types and loaders shared by every subcommand (docs/cli.md).

Each parser turns one command-line word into a checked value or raises
``argparse.ArgumentTypeError`` with a message naming what was wrong and what is valid; argparse then
prints ``quadruped-dyn CMD: error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from quadruped_dyn.robot import Robot

__all__ = ["add_solver_argument", "count", "list_of", "load_robot", "positive"]


def positive(kind: type[float] | type[int]) -> Callable[[str], float]:
    """An argparse type accepting a finite number of ``kind`` that is > 0."""

    def parse(text: str) -> float:
        try:
            val = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(val) or val <= 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be finite and > 0")
        return val

    return parse


def count(text: str) -> int:
    """An argparse type accepting a whole number >= 1 (workers, cycles, samples, iterations)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return n


def list_of(
    kind: type[float] | type[int], name: str, *, allow_zero: bool = False
) -> Callable[[str], tuple[float, ...]]:
    """An argparse type for a comma-separated list of finite numbers > 0 (>= 0 with allow_zero)."""

    def parse(text: str) -> tuple[float, ...]:
        out = []
        for item in text.split(","):
            item = item.strip()
            if not item:
                continue
            try:
                val = kind(item)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{item!r} in {name} is not a number") from None
            if not math.isfinite(val) or val < 0 or (val == 0 and not allow_zero):
                bound = ">= 0" if allow_zero else "> 0"
                raise argparse.ArgumentTypeError(f"{item!r} in {name} must be finite and {bound}")
            out.append(val)
        if not out:
            raise argparse.ArgumentTypeError(f"{name} needs at least one value")
        return tuple(out)

    return parse


def load_robot(name: str, base: str | None = None) -> Robot:
    """A registered robot by name, or a quadruped URDF or MJCF file with its legs found.

    (:func:`quadruped_dyn.registry.robot_by_name_or_path`.)

    Raises:
        UnknownRobot: ``name`` is neither a registered robot nor a ``.urdf`` or ``.xml`` path.
    """
    from quadruped_dyn.registry import robot_by_name_or_path

    return robot_by_name_or_path(name, base=base)


def add_solver_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--solver NAME``: a solver of the registry (docs/solvers.md), checked when parsed.

    Not argparse ``choices``: ``qpsolvers:NAME`` is valid for any installed qpsolvers solver, and
    listing them would import qpsolvers at every start.
    """
    from quadruped_dyn.solvers import DEFAULT_SOLVER, solver_argument

    parser.add_argument(
        "--solver",
        type=solver_argument,
        default=DEFAULT_SOLVER,
        metavar="NAME",
        help="torque solver: proxsuite (default, QP with the contact conditions), lagrange "
        "(eq. 27), or qpsolvers:NAME for an installed qpsolvers solver, e.g. qpsolvers:quadprog",
    )

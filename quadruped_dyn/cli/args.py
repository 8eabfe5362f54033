"""Argument types and loaders shared by every subcommand (docs/cli.md).

Each parser turns one command-line word into a checked value or raises
``argparse.ArgumentTypeError`` with a message naming what was wrong and what is valid; argparse then
prints ``quadruped-dyn CMD: error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from quadruped_dyn.robot import Robot

if TYPE_CHECKING:
    from planners.wholebody import StabilityJudge

__all__ = [
    "add_solver_argument",
    "add_stability_arguments",
    "stability_judge",
    "count",
    "gait_list",
    "list_of",
    "load_robot",
    "output_dir",
    "output_file",
    "positive",
    "scheduler_address",
]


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


def output_file(suffix: str) -> Callable[[str], str]:
    """An argparse type for an output file ending in ``suffix``, checked before any work.

    Refused (one line, exit status 2): a wrong extension, an existing folder, a parent folder
    that does not exist or is a file, a folder where no file can be created (read-only).
    """

    def parse(text: str) -> str:
        from quadruped_dyn.exceptions import InvalidInput
        from quadruped_dyn.fileio import check_output_file

        try:
            check_output_file(text, suffix=suffix)
        except InvalidInput as exc:
            raise argparse.ArgumentTypeError(exc.problem) from None
        return text

    return parse


def output_dir(text: str) -> str:
    """An argparse type for an output folder, checked before any work.

    The folder may be missing (it is created) but its parent must exist; a file, a missing parent
    or a read-only folder is refused (one line, exit status 2).
    """
    from quadruped_dyn.exceptions import InvalidInput
    from quadruped_dyn.fileio import check_output_dir

    try:
        check_output_dir(text)
    except InvalidInput as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None
    return text


def scheduler_address(text: str) -> str:
    """An argparse type for a Dask scheduler address, checked before any work (not connected).

    (:func:`quadruped_dyn.analysis.dask_cluster.check_scheduler_address`: ``SCHEME://HOST:PORT``,
    scheme tcp, tls, ws or wss, port 1-65535.)
    """
    from quadruped_dyn.analysis.dask_cluster import check_scheduler_address
    from quadruped_dyn.exceptions import InvalidInput

    try:
        return check_scheduler_address(text)
    except InvalidInput as exc:
        raise argparse.ArgumentTypeError(exc.problem) from None


def add_parallel_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--scheduler`` and ``--no-progress`` of the sweeping subcommands."""
    parser.add_argument(
        "--workers", type=count, default=None, help="local processes (default: cores)"
    )
    parser.add_argument(
        "--scheduler",
        type=scheduler_address,
        default=None,
        help="Dask scheduler address (tcp://host:port); checked before any work, and a scheduler "
        "that cannot be reached (10 s) or is lost ends the run with exit status 2, the points "
        "finished kept",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def gait_list(text: str) -> tuple[str, ...]:
    """An argparse type for comma-separated registered gait names (``planners.gaits.GAITS``)."""
    from planners.gaits import GAITS

    names = tuple(g.strip() for g in text.split(",") if g.strip())
    if not names:
        raise argparse.ArgumentTypeError("needs at least one gait")
    for g in names:
        if g not in GAITS:
            raise argparse.ArgumentTypeError(f"unknown gait {g!r}; valid: {', '.join(GAITS)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"{text!r} names a gait twice")
    return names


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


def add_stability_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--xi-limit-deg`` and ``--trot-tmax-s0``: the stability inputs, as ``report`` has them.

    The defaults are the report's (the paper's experimental 10° and 0.8 s), so that a walk's
    stability verdict agrees with the report's stability section.
    """
    from planners.pendulum import PACE_XI1_LIMIT_PAPER, TROT_T_MAX_S0_PAPER

    parser.add_argument(
        "--xi-limit-deg",
        type=positive(float),
        default=math.degrees(PACE_XI1_LIMIT_PAPER),
        help="stability INPUT: pace limit angle xi1limit [deg] (default the paper's 10, as the "
        "report)",
    )
    parser.add_argument(
        "--trot-tmax-s0",
        type=positive(float),
        default=TROT_T_MAX_S0_PAPER,
        help="stability INPUT: trot maximum period at S = 0 [s] (default the paper's 0.8, as "
        "the report)",
    )


def stability_judge(robot: Robot, args: argparse.Namespace) -> StabilityJudge:
    """The stability criterion of a robot with the inputs of :func:`add_stability_arguments`."""
    from quadruped_dyn.analysis.criteria.stability import stability_judge as judge

    return judge(
        robot, xi_limit=math.radians(args.xi_limit_deg), trot_T_max_at_S0=args.trot_tmax_s0
    )

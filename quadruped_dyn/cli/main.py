"""Command line: ``quadruped-dyn {stance,plan,simulate,report,sweep} ...`` (docs/cli.md).

Every subcommand has ``--help``; bad input exits with status 2 and a one-line ``error:`` message;
long work shows a progress bar. Each subcommand is one module of this package with a
``register(subparsers)`` function; adding one is a module and one entry in :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence
from typing import TextIO

from quadruped_dyn.exceptions import QuadrupedDynError, QuadrupedDynWarning

__all__ = ["SUBCOMMANDS", "main"]

#: Modules whose ``register(subparsers)`` adds one subcommand each, in help order.
SUBCOMMANDS = (
    "quadruped_dyn.cli.stance",
    "quadruped_dyn.cli.plan",
    "quadruped_dyn.cli.simulate",
    "quadruped_dyn.cli.report",
    "quadruped_dyn.cli.sweep",
)


def parser() -> argparse.ArgumentParser:
    """The ``quadruped-dyn`` argument parser with every subcommand registered."""
    from quadruped_dyn import __version__

    p = argparse.ArgumentParser(
        prog="quadruped-dyn",
        description="Dynamics of dynamic quadruped walking (Kimura, Shimoyama and Miura).",
    )
    p.add_argument("--version", action="version", version=f"quadruped-dyn {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadruped-dyn`` console script; returns the exit status."""
    args = parser().parse_args(argv)
    show = warnings.showwarning

    def one_line(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        if issubclass(category, QuadrupedDynWarning):  # said to the user, as one line
            print(f"quadruped-dyn {args.command}: warning: {message}", file=sys.stderr)
        else:
            show(message, category, filename, lineno, file, line)

    try:
        warnings.showwarning = one_line
        return int(args.func(args) or 0)
    except QuadrupedDynError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"quadruped-dyn {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadruped-dyn {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = show

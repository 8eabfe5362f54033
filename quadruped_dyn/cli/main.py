"""Command line: ``quadruped-dyn {stance,plan,simulate,viz,report,sweep,size} ...`` (docs/cli.md).

Every subcommand has ``--help``; long work shows a progress bar. Each subcommand is one module of
this package with a ``register(subparsers)`` function; adding one is a module and one entry in
:data:`SUBCOMMANDS`.

Exit status (docs/cli.md): 0 done and valid; 1 computed, but the result is infeasible, unstable or
diverged (the output says which); 2 bad input (one line ``quadruped-dyn CMD: error: ...``); 3 an
internal error (a bug: one line, and ``--debug`` shows the traceback); 130 interrupted. No failure
prints a raw traceback unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any, TextIO

from quadruped_dyn.exceptions import QuadrupedDynError, QuadrupedDynWarning

__all__ = ["EXIT_BAD_INPUT", "EXIT_INFEASIBLE", "EXIT_INTERNAL", "SUBCOMMANDS", "main"]

#: Exit status of a computed but infeasible, unstable or diverged result.
EXIT_INFEASIBLE = 1
#: Exit status of bad input: a wrong value, a missing or unreadable file, an unknown name.
EXIT_BAD_INPUT = 2
#: Exit status of an internal error (a bug); ``--debug`` shows its traceback.
EXIT_INTERNAL = 3

#: Modules whose ``register(subparsers)`` adds one subcommand each, in help order.
SUBCOMMANDS = (
    "quadruped_dyn.cli.stance",
    "quadruped_dyn.cli.plan",
    "quadruped_dyn.cli.simulate",
    "quadruped_dyn.cli.viz",
    "quadruped_dyn.cli.report",
    "quadruped_dyn.cli.sweep",
    "quadruped_dyn.cli.size",
)


class _Parser(argparse.ArgumentParser):
    """argparse's parser, refusing ``--opt=--``.

    argparse drops a ``--`` given as an option's value and stores an empty list, never calling
    the option's type: ``plan --xi-limit-deg=--`` reached the work with ``[]`` and failed there
    with TypeError. The subcommands' parsers are of this class too (``add_subparsers``).
    """

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def parser() -> argparse.ArgumentParser:
    """The ``quadruped-dyn`` argument parser with every subcommand registered."""
    from quadruped_dyn import __version__

    p = _Parser(
        prog="quadruped-dyn",
        description="Dynamics of dynamic quadruped walking (Kimura, Shimoyama and Miura).",
    )
    p.add_argument("--version", action="version", version=f"quadruped-dyn {__version__}")
    p.add_argument("--debug", action="store_true", help="show the traceback of any error")
    sub = p.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    for command in sub.choices.values():  # ``quadruped-dyn plan ... --debug`` works as well
        command.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
    return p


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _fail(command: str, message: str, status: int, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    print(f"quadruped-dyn {command}: error: {message}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadruped-dyn`` console script; returns the exit status.

    Args:
        argv: The arguments after the program name (default ``sys.argv[1:]``).

    Returns:
        The exit status: 0, 1 (infeasible, unstable, diverged), 2 (bad input), 3 (internal error)
        or 130 (interrupted). argparse's own usage errors exit with 2 through ``SystemExit``.
    """
    args = parser().parse_args(argv)
    debug = bool(args.debug) or os.environ.get("QUADRUPED_DYN_DEBUG") == "1"
    command = args.command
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
        return _fail(command, _one_line(exc), EXIT_BAD_INPUT, debug)
    except KeyboardInterrupt:
        print(f"quadruped-dyn {command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a reader that closed, e.g. ``| head``
        sys.stderr.close()
        return 0
    except MemoryError:
        return _fail(command, "out of memory (use smaller inputs)", EXIT_BAD_INPUT, debug)
    except OSError as exc:  # files: missing, unreadable, a directory, read-only, disk full
        where = f" {exc.filename!s}" if exc.filename else ""
        reason = exc.strerror or _one_line(exc)
        return _fail(command, f"cannot use{where}: {reason}", EXIT_BAD_INPUT, debug)
    except Exception as exc:  # a bug: one line, never a raw traceback unless asked
        message = (
            f"internal error ({type(exc).__name__}: {_one_line(exc)}); "
            "rerun with --debug for the traceback and report it"
        )
        return _fail(command, message, EXIT_INTERNAL, debug)
    finally:
        warnings.showwarning = show

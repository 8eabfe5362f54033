"""The ``viz`` subcommand: a talk-ready standalone HTML page of a walk (docs/visualisation.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from quadruped_dyn.cli.args import load_robot, positive

__all__ = ["register"]


def _cmd_viz(args: argparse.Namespace) -> int:
    """Write the page; 0 once written, infeasible samples included (they are drawn red)."""
    from quadruped_dyn.viz import export_walk_html

    out = args.out if args.out is not None else str(Path(args.trajectory).with_suffix(".html"))
    robot = load_robot(args.robot) if args.robot else None
    path = export_walk_html(
        args.trajectory,
        out,
        robot=robot,
        play=not args.no_play,
        loop=not args.once,
        legend=not args.no_legend,
        aspect=args.aspect,
    )
    print(f"wrote {path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``viz`` subcommand to the ``quadruped-dyn`` sub-parsers."""
    s = subparsers.add_parser(
        "viz",
        help="a standalone HTML animation of a trajectory file, framed for a talk",
        description="Write one standalone HTML page (meshcat, no server needed) of a walk: the "
        "robot framed over the whole walk, floor forces coloured by their friction-cone margin, "
        "cones, CoM, support polygon, infeasible samples in red, and a legend.",
    )
    s.add_argument("trajectory", help="trajectory file (.npz) written by 'quadruped-dyn plan'")
    s.add_argument("--out", default=None, help="page to write (default: TRAJECTORY.html)")
    s.add_argument("--robot", default=None, help="robot name or URDF (default: the file's meta)")
    s.add_argument("--no-play", action="store_true", help="open on the first sample")
    s.add_argument("--once", action="store_true", help="play once instead of looping")
    s.add_argument("--no-legend", action="store_true", help="the 3-D view alone")
    s.add_argument(
        "--aspect",
        type=positive(float),
        default=4.0 / 3.0,
        help="width/height of the window the framing is for (default 4:3; 16:9 is 1.778)",
    )
    s.set_defaults(func=_cmd_viz)

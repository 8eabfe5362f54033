"""The ``report`` subcommand: the paper reproduction (docs/cli.md, docs/report-json.md).

``quadruped-dyn report [--out DIR] [--quick] [--robot NAME] [--compare all|none|NAMES] ...``
reproduces sec. 4-8 of the paper for any registered robot, with the cross-robot comparison table
(:func:`quadruped_dyn.analysis.report.build_report`), on local processes or a Dask cluster.
"""

from __future__ import annotations

import argparse

from quadruped_dyn.cli.args import add_parallel_arguments, count, gait_list, output_dir, positive

__all__ = ["register"]


def _cmd_report(args: argparse.Namespace) -> int:
    """Build the report into ``args.out`` and print its conclusions."""
    from quadruped_dyn.analysis.report import ReportSettings, build_report

    preset = ReportSettings.quick if args.quick else ReportSettings.default
    overrides = {"robot": args.robot}
    if args.xi_limit_deg is not None:
        overrides["xi_limit_deg"] = args.xi_limit_deg
    if args.trot_tmax_s0 is not None:
        overrides["trot_T_max_at_S0"] = args.trot_tmax_s0
    if args.samples_per_cycle is not None:
        overrides["samples_per_cycle"] = args.samples_per_cycle
    if args.gaits is not None:
        overrides["gaits"] = args.gaits
    settings = preset(**overrides)
    rep = build_report(
        args.out,
        settings=settings,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
        compare=args.compare,
    )
    print(f"wrote {args.out}/report.md, report.json and {len(rep.figures)} figures")
    for c in rep.conclusions:
        print(f"  conclusion {c.id}: {'holds' if c.holds else 'does not hold'}")
    if rep.run is not None:
        print(f"  {rep.run.computed} points computed, {rep.run.cached} cached")
    robots = rep.comparison.robots
    print(f"  comparison table: {', '.join(robots) if robots else 'none'}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``report`` subcommand to the ``quadruped-dyn`` sub-parsers."""
    r = subparsers.add_parser(
        "report",
        help="reproduce sec. 4-8 of the paper: report.md, figures, report.json",
        description="Reproduce the paper's criteria (stability, maximum speed, energy) from the "
        "engine's computations. The sweep is cached in OUT/sweep and resumes when rerun.",
    )
    r.add_argument(
        "--out", type=output_dir, default="reports", help="output directory (default reports/)"
    )
    r.add_argument(
        "--quick", action="store_true", help="coarse grid, 40 samples per cycle (for tests)"
    )
    r.add_argument("--robot", default="collie2", help="registered robot name (default collie2)")
    r.add_argument(
        "--gaits",
        type=gait_list,
        default=None,
        metavar="G1,G2",
        help="comma-separated registered gaits (bound, crawl, pace, trot); default the paper's "
        "trot,pace,crawl",
    )
    r.add_argument(
        "--compare",
        default=None,
        metavar="all|none|NAMES",
        help="robots of the comparison table: 'all' registered robots, 'none', or "
        "comma-separated names (default: collie2 and --robot)",
    )
    r.add_argument(
        "--xi-limit-deg",
        type=positive(float),
        default=None,
        help="INPUT: pace limit angle xi1limit [deg] (default the paper's 10; for robots other "
        "than collie2 an assumption)",
    )
    r.add_argument(
        "--trot-tmax-s0",
        type=positive(float),
        default=None,
        help="INPUT: trot maximum period at S = 0 [s] (default the paper's 0.8)",
    )
    r.add_argument(
        "--samples-per-cycle", type=count, default=None, help="override samples per cycle"
    )
    add_parallel_arguments(r)
    r.set_defaults(func=_cmd_report)

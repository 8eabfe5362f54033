r"""The report's sweep points: what to walk, the point functions, and the comparison sweep.

Two resumable sweeps (:mod:`quadruped_dyn.analysis.sweep`) feed the report:

* ``DIR/sweep``: for every gait and period a max-stride bisection
  (:func:`~quadruped_dyn.analysis.criteria.max_speed.max_stride_point`, sec. 5), and for every
  gait, period and speed a walk of stride :math:`S = V_G\alpha T` with Joule-optimal torques
  (:func:`~quadruped_dyn.analysis.sweep.walk_point`, sec. 6);
* ``DIR/compare``: one :func:`~quadruped_dyn.analysis.criteria.compare.robot_criteria` row per
  robot of the comparison table.

The point functions' results are dicts (the sweep stores them as JSON); :mod:`.compute` reads them
once into the typed results of :mod:`.model`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadruped_dyn.analysis.report.model import Comparison
from quadruped_dyn.analysis.report.settings import COLLIE2, ReportSettings
from quadruped_dyn.exceptions import InvalidInput, UnknownRobot

__all__ = ["ReportSweep", "compare_names", "compare_point", "comparison", "report_point", "run"]

Point = dict[str, Any]
"""Parameters of one sweep point (JSON-able)."""


def report_point(params: Point) -> dict[str, Any]:
    """Sweep point function of the report: dispatches on ``params["task"]``.

    Args:
        params: A walk point (``quadruped_dyn.analysis.sweep.walk_params``, task ``"walk"``), a
            max-stride point (``criteria.max_speed.max_stride_params``, task ``"max_stride"``),
            a comparison row (task ``"compare"``, :func:`compare_point`) or a MuJoCo
            simulation of a walk (task ``"simulate"``, :func:`.simulation.simulate_point`).

    Raises:
        InvalidInput: On an unknown task.
    """
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_point
    from quadruped_dyn.analysis.sweep import walk_point

    task = params.get("task")
    if task == "walk":
        return walk_point(params)
    if task == "max_stride":
        return max_stride_point(params)
    if task == "compare":
        return compare_point(params)
    if task == "simulate":
        from quadruped_dyn.analysis.report.simulation import simulate_point

        return simulate_point(params)
    raise InvalidInput("task", f"{task!r}; valid: 'walk', 'max_stride', 'compare', 'simulate'")


def compare_point(params: Point) -> dict[str, Any]:
    """Sweep point function of the comparison: one robot's row of the comparison table.

    Args:
        params: ``{"task": "compare", "engine": fingerprint, "robot": name, "quick": bool}``.

    Returns:
        :func:`quadruped_dyn.analysis.criteria.compare.robot_criteria` of the robot.

    Raises:
        UnknownRobot: If the robot is not registered.
    """
    from quadruped_dyn.analysis.criteria.compare import robot_criteria
    from quadruped_dyn.analysis.sweep import cached_robot

    return robot_criteria(cached_robot(params["robot"]), quick=bool(params["quick"]))


def compare_names(compare: str | Sequence[str] | None, robot: str) -> tuple[str, ...]:
    """The robots of the comparison table, checked against the registry, duplicates dropped.

    Args:
        compare: None for Collie-2 and ``robot``, ``"all"`` for every registered robot,
            ``"none"`` for no table, or registry names (a sequence or a comma-separated string).
        robot: The reported robot.

    Raises:
        UnknownRobot: If a name is not registered.
    """
    from quadruped_dyn.registry import robot_names

    if compare is None:
        names: tuple[str, ...] = (COLLIE2, robot)
    elif isinstance(compare, str):
        if compare == "all":
            names = robot_names()
        elif compare == "none":
            names = ()
        else:
            names = tuple(x.strip() for x in compare.split(",") if x.strip())
    else:
        names = tuple(compare)
    known = robot_names()
    for n in names:
        if n not in known:
            raise UnknownRobot(n, known)
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class ReportSweep:
    """The finished report sweep: each point's result by what it computed.

    Attributes:
        max_stride: (gait, period) -> :func:`max_stride_point`'s result.
        walks: (gait, period, speed) -> (stride [m], :func:`walk_point`'s result).
        points: Number of points.
        cached: Points found in the cache.
        computed: Points computed by this run.
        directory: The sweep directory.
    """

    max_stride: dict[tuple[str, float], dict[str, Any]]
    walks: dict[tuple[str, float, float], tuple[float, dict[str, Any]]]
    points: int
    cached: int
    computed: int
    directory: Path


def run(
    settings: ReportSettings,
    *,
    max_stable_stride: dict[tuple[str, float], float],
    duty_factors: dict[str, float],
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> ReportSweep:
    r"""Run (or resume) the report sweep: max-stride bisections first (longest), then the grid.

    Args:
        settings: What to compute; periods and speeds are taken in ascending order.
        max_stable_stride: (gait, period) -> largest stable stride [m] (the top of the
            bisection; negative if the period is unstable at any stride).
        duty_factors: Gait -> :math:`\alpha` [-]; the grid's stride is :math:`V_G\alpha T`.
        directory: The sweep directory (a rerun resumes it).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_params
    from quadruped_dyn.analysis.sweep import point_key, run_sweep, walk_params

    def walk(g: str, T: float, S: float) -> Point:
        return walk_params(
            robot=settings.robot,
            gait=g,
            period=T,
            stride=S,
            samples_per_cycle=settings.samples_per_cycle,
            cycles=settings.cycles,
            mu=settings.mu,
            objective="joule",
            swing_height=settings.swing_height,
        )

    periods = sorted(float(T) for T in settings.periods)
    speeds = sorted(float(V) for V in settings.speeds)
    stride_points = {
        (g, T): max_stride_params(
            walk(g, T, 0.0),
            s_max=settings.stride_search_max,
            tol=settings.stride_tol,
            s_stable=max_stable_stride[(g, T)],
        )
        for g in settings.gaits
        for T in periods
    }
    energy_points = {
        (g, T, V): walk(g, T, V * duty_factors[g] * T)
        for g in settings.gaits
        for T in periods
        for V in speeds
    }
    sweep = run_sweep(
        report_point,
        [*stride_points.values(), *energy_points.values()],
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="report sweep",
    )
    by_key = dict(zip(sweep.keys, sweep.results, strict=True))
    return ReportSweep(
        max_stride={k: by_key[point_key(p)] for k, p in stride_points.items()},
        walks={k: (p["stride"], by_key[point_key(p)]) for k, p in energy_points.items()},
        points=len(sweep.keys),
        cached=sweep.n_cached,
        computed=sweep.n_computed,
        directory=directory,
    )


def comparison(
    names: tuple[str, ...],
    *,
    quick: bool,
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> Comparison:
    """The comparison table's rows, as a resumable sweep (one point per robot).

    Args:
        names: Robots (:func:`compare_names`); none gives a table-less :class:`Comparison`
            with its reason, and no sweep directory.
        quick: The quick recipe of ``robot_criteria``.
        directory: The sweep directory (a rerun resumes it).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from quadruped_dyn.analysis.criteria.compare import FROUDE, format_table
    from quadruped_dyn.analysis.sweep import engine_fingerprint, run_sweep

    recipe = (
        "criteria.compare.robot_criteria, the same recipe for every robot: standing posture "
        "(hip pitch axes at 0.85 l, knees bent), xi1limit = 10° and the trot calibration "
        "T_max(S = 0) = 0.8 s (Collie-2's experimental values, assumed for the others), "
        f"energy trots at the Froude number {FROUDE:g}; the sections above use the neutral "
        "posture (legs straight), so their values differ from this table's for the same robot"
    )
    if not names:
        reason = "no robots to compare (compare='none')"
        return Comparison((), quick, FROUDE, (), None, reason, recipe)
    points = [
        {"task": "compare", "engine": engine_fingerprint(), "robot": n, "quick": bool(quick)}
        for n in names
    ]
    res = run_sweep(
        report_point,
        points,
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="comparison",
    )
    rows = tuple(res.results)
    return Comparison(names, quick, FROUDE, rows, format_table(rows), None, recipe)

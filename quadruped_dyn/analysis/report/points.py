r"""The report's sweep points: what to walk, the point functions, and the comparison sweep.

Resumable sweeps (:mod:`quadruped_dyn.analysis.sweep`) feed the report:

* ``DIR/sweep``: for every gait and period a max-stride bisection
  (:func:`~quadruped_dyn.analysis.criteria.max_speed.max_stride_point`, sec. 5), and for every
  gait, period and speed a walk of stride :math:`S = V_G\alpha T` with Joule-optimal torques
  (:func:`~quadruped_dyn.analysis.sweep.walk_point`, sec. 6);
* ``DIR/compare``: one :func:`~quadruped_dyn.analysis.criteria.compare.robot_criteria` row per
  robot of the comparison table and its full-dynamics max-stride bisections (those the report
  sweep holds are taken from it);
* ``DIR/simulation`` (:mod:`.simulation`): the MuJoCo runs of the key walks.

The point functions' results are dicts (the sweep stores them as JSON); :mod:`.compute` reads them
once into the typed results of :mod:`.model`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadruped_dyn.analysis.report.model import Comparison
from quadruped_dyn.analysis.report.settings import COLLIE2, ReportSettings
from quadruped_dyn.exceptions import InvalidInput, UnknownRobot

__all__ = [
    "COMPARISON_RECIPE",
    "ReportSweep",
    "compare_names",
    "compare_point",
    "comparison",
    "energy_strides",
    "max_stride_points",
    "report_point",
    "report_walk",
    "run",
]

Point = dict[str, Any]
"""Parameters of one sweep point (JSON-able)."""


COMPARISON_RECIPE = (
    "criteria.compare.robot_criteria, the same recipe for every robot: its own standing "
    "posture (its SRDF 'standing' state, else legs straight at zero angles as Collie-2's, "
    "else 0.85 l) and its own torque limits; xi1limit = 10° and the trot calibration "
    "T_max(S = 0) = 0.8 s are Collie-2's experimental values, borrowed for the others "
    "(marked per row); V_Gmax analytic by eq. 17/19, V_Gmax full by the report's bisection "
    "on the stride (trot and pace, the preset's periods scaled to the robot); every speed "
    "with its Froude number V²/(g l); energy trots at the Froude number {froude:g}"
)
"""How the comparison rows are computed, in words (``{froude}``: the energy trots' Fr)."""


def report_point(params: Point) -> dict[str, Any]:
    """Sweep point function of the report: dispatches on ``params["task"]``.

    Args:
        params: A walk point (``quadruped_dyn.analysis.sweep.walk_params``, task ``"walk"``), a
            max-stride point (``criteria.max_speed.max_stride_params``, task ``"max_stride"``),
            a comparison row (task ``"compare"``, :func:`compare_point`), a sizing point
            (tasks ``"sizing"`` and ``"speed_torque"``, :mod:`.sizing`) or a MuJoCo
            simulation of a walk (task ``"simulate"``, :func:`.simulation.simulate_point`).

    Raises:
        InvalidInput: On an unknown task.
    """
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_point
    from quadruped_dyn.analysis.report.sizing import sizing_point, speed_torque_point
    from quadruped_dyn.analysis.sweep import walk_point

    task = params.get("task")
    if task == "walk":
        return walk_point(params)
    if task == "max_stride":
        return max_stride_point(params)
    if task == "compare":
        return compare_point(params)
    if task == "sizing":
        return sizing_point(params)
    if task == "speed_torque":
        return speed_torque_point(params)
    if task == "simulate":
        from quadruped_dyn.analysis.report.simulation import simulate_point

        return simulate_point(params)
    raise InvalidInput(
        "task",
        f"{task!r}; valid: 'walk', 'max_stride', 'compare', 'sizing', 'speed_torque', 'simulate'",
    )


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
        by_key: Every point's result by its key (:func:`~quadruped_dyn.analysis.sweep.point_key`).
    """

    max_stride: dict[tuple[str, float], dict[str, Any]]
    walks: dict[tuple[str, float, float], tuple[float, dict[str, Any]]]
    points: int
    cached: int
    computed: int
    directory: Path
    by_key: dict[str, dict[str, Any]] = field(default_factory=dict)


def report_walk(
    settings: ReportSettings,
    gait: str,
    period: float,
    stride: float,
    hip_height: float | None = None,
    objective: str = "joule",
    walk_options: dict[str, Any] | None = None,
) -> Point:
    """A walk point of the report's recipe (Joule-optimal torques, the settings' samples, μ).

    Args:
        settings: The report's settings (robot, samples, cycles, μ, swing height).
        gait: The gait.
        period: T [s].
        stride: S [m].
        hip_height: Hip height [m]; None for the planner's default 0.85 l.
        objective: The torques' objective, ``"joule"`` (eq. 21) or ``"torque"`` (eq. 26).
        walk_options: Further :func:`~quadruped_dyn.analysis.sweep.walk_params` arguments (the
            paper mode's ``torque_limit_legs``, ``coriolis``).
    """
    from quadruped_dyn.analysis.sweep import walk_params

    return walk_params(
        robot=settings.robot,
        gait=gait,
        period=period,
        stride=stride,
        samples_per_cycle=settings.samples_per_cycle,
        cycles=settings.cycles,
        mu=settings.mu,
        objective=objective,
        swing_height=settings.swing_height,
        hip_height=hip_height,
        **(walk_options or {}),
    )


def max_stride_points(
    settings: ReportSettings,
    gaits: Sequence[str],
    max_stable_stride: dict[tuple[str, float], float],
    hip_height: float | None = None,
    objective: str = "joule",
    walk_options: dict[str, Any] | None = None,
) -> dict[tuple[str, float], Point]:
    """The max-stride bisections of the report (sec. 5): (gait, period) -> point.

    Args:
        settings: The report's settings (periods, search top and tolerance, walk recipe).
        gaits: The gaits.
        max_stable_stride: (gait, period) -> largest stable stride [m] (negative: none).
        hip_height: Hip height of the walks [m]; None for the planner's default 0.85 l.
        objective: The walks' objective (:func:`report_walk`).
        walk_options: Further walk parameters (:func:`report_walk`).
    """
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_params

    return {
        (g, T): max_stride_params(
            report_walk(settings, g, T, 0.0, hip_height, objective, walk_options),
            s_max=settings.stride_search_max,
            tol=settings.stride_tol,
            s_stable=max_stable_stride[(g, T)],
        )
        for g in gaits
        for T in sorted(float(T) for T in settings.periods)
    }


def energy_strides(
    settings: ReportSettings, duty_factors: dict[str, float]
) -> dict[tuple[str, float, float], float]:
    r"""The energy grid's strides: (gait, T, :math:`V_G`) -> :math:`S = V_G\alpha T` [m].

    Args:
        settings: The report's settings (gaits, periods and speeds, taken in ascending order).
        duty_factors: Gait -> :math:`\alpha` [-].
    """
    periods = sorted(float(T) for T in settings.periods)
    speeds = sorted(float(V) for V in settings.speeds)
    return {
        (g, T, V): V * duty_factors[g] * T for g in settings.gaits for T in periods for V in speeds
    }


def run(
    settings: ReportSettings,
    *,
    max_stable_stride: dict[tuple[str, float], float],
    duty_factors: dict[str, float],
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    objective: str = "joule",
    walk_options: dict[str, Any] | None = None,
    desc: str = "report sweep",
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
        objective: The torques' objective, ``"joule"`` (eq. 21) or ``"torque"`` (eq. 26).
        walk_options: Further :func:`~quadruped_dyn.analysis.sweep.walk_params` arguments of
            every walk (the paper mode's ``torque_limit_legs``, ``coriolis``).
        desc: The progress bar's label.
    """
    from quadruped_dyn.analysis.sweep import point_key, run_sweep

    opts = walk_options or {}
    stride_points = max_stride_points(
        settings, settings.gaits, max_stable_stride, None, objective, opts
    )
    energy_points = {
        key: report_walk(settings, key[0], key[1], S, None, objective, opts)
        for key, S in energy_strides(settings, duty_factors).items()
    }
    sweep = run_sweep(
        report_point,
        [*stride_points.values(), *energy_points.values()],
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc=desc,
    )
    by_key = dict(zip(sweep.keys, sweep.results, strict=True))
    return ReportSweep(
        max_stride={k: by_key[point_key(p)] for k, p in stride_points.items()},
        walks={k: (p["stride"], by_key[point_key(p)]) for k, p in energy_points.items()},
        points=len(sweep.keys),
        cached=sweep.n_cached,
        computed=sweep.n_computed,
        directory=directory,
        by_key=by_key,
    )


def _full_speed_points(
    name: str, quick: bool, settings: ReportSettings | None
) -> dict[tuple[str, float], Point]:
    """One robot's full-dynamics bisections (trot, pace), walks in its own posture.

    The reported robot's grid is the report's ``settings``; another's the preset's (quick or
    full) scaled to it.
    """
    from quadruped_dyn.analysis.criteria.compare import FULL_SPEED_GAITS, full_speed_caps
    from quadruped_dyn.analysis.criteria.posture import own_posture
    from quadruped_dyn.analysis.sweep import cached_robot

    robot = cached_robot(name)
    own = settings if settings is not None and settings.robot == name else None
    s = own or (ReportSettings.quick(robot=name) if quick else ReportSettings.default(robot=name))
    caps = full_speed_caps(robot, FULL_SPEED_GAITS, s.periods)
    return max_stride_points(s, FULL_SPEED_GAITS, caps, own_posture(robot).walk_hip_height)


def comparison(
    names: tuple[str, ...],
    *,
    quick: bool,
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    settings: ReportSettings | None = None,
    known: dict[str, dict[str, Any]] | None = None,
) -> Comparison:
    """The comparison table's rows, as a resumable sweep: a row point and bisections per robot.

    Each robot has one :func:`compare_point` (its row) and the full-dynamics max-stride
    bisections of :data:`~quadruped_dyn.analysis.criteria.compare.FULL_SPEED_GAITS` over the
    report preset's periods scaled to it (the reported robot: the report's own settings), walks
    in its own posture; points already computed by the report sweep (``known``, same key) are
    taken from it.

    Args:
        names: Robots (:func:`compare_names`); none gives a table-less :class:`Comparison`
            with its reason, and no sweep directory.
        quick: The quick recipe of ``robot_criteria`` and the quick preset's grid.
        directory: The sweep directory (a rerun resumes it).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
        settings: The report's settings (used for its own robot), None for presets only.
        known: Results of the report sweep by point key (``ReportSweep.by_key``).
    """
    from quadruped_dyn.analysis.criteria.compare import FROUDE, format_table, full_speed
    from quadruped_dyn.analysis.sweep import cached_robot, engine_fingerprint, point_key, run_sweep

    recipe = COMPARISON_RECIPE.format(froude=FROUDE)
    if not names:
        reason = "no robots to compare (compare='none')"
        return Comparison((), quick, FROUDE, (), None, reason, recipe)
    known = known or {}
    rows_p = [
        {"task": "compare", "engine": engine_fingerprint(), "robot": n, "quick": bool(quick)}
        for n in names
    ]
    bisect = {n: _full_speed_points(n, quick, settings) for n in names}
    todo = [p for pts in bisect.values() for p in pts.values() if point_key(p) not in known]
    res = run_sweep(
        report_point,
        [*rows_p, *todo],
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="comparison",
    )
    found = {**known, **dict(zip(res.keys, res.results, strict=True))}
    rows = []
    for n, p in zip(names, rows_p, strict=True):
        g = -float(cached_robot(n).model.gravity.linear[2])
        row = found[point_key(p)]
        results = {k: found[point_key(pt)] for k, pt in bisect[n].items()}
        rows.append(row | full_speed(row, results, g))
    rows_t = tuple(rows)
    return Comparison(names, quick, FROUDE, rows_t, format_table(rows_t), None, recipe)

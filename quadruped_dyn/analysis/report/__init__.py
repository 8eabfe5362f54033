r"""The reproduction report: sec. 4-8 of the paper from the engine's own computations.

:func:`build_report` is a pipeline of four steps, each a module testable alone:

1. **compute** (:mod:`.compute`, sweeps in :mod:`.points`): the whole-body sweeps and the
   criteria, as the typed results of :mod:`.model` and :mod:`.energy`:

   * **stability** (sec. 4): pace :math:`T_{max}` by eq. (10) and by the exact pendulum
     solution from the input :math:`\xi_{1limit}`; trot :math:`T_{max}(S)` of the diagonal
     pendulum calibrated on the input :math:`T_{max}(S = 0)` and predicted elsewhere
     (:mod:`quadruped_dyn.analysis.criteria.stability`);
   * **maximum speed** (sec. 5): eq. (14)-(19) from the robot's J, l, U_limit, and from the full
     dynamics the largest feasible and stable stride of every gait and period, by bisection
     (:mod:`quadruped_dyn.analysis.criteria.max_speed`);
   * **energy** (sec. 6-7): for every gait, period and speed the Joule loss (eq. 21) of the
     Joule-optimal QP torques, the positive work (eq. 20) and :math:`P` (eq. 22), the fit of
     eq. (23) with its goodness and constancy check, and :math:`T_{opt}` per speed
     (:mod:`quadruped_dyn.analysis.criteria.energy_fit`);
   * the **gait selection** (sec. 8.3.3), the paper-versus-engine table (:mod:`.paper`) and the
     comparison across robots;
   * the **sensitivity** (:mod:`.sensitivity`, sweep ``DIR/sensitivity``): each conclusion on a
     reduced problem along each assumed input (total mass, stance torque limit,
     :math:`\xi_{1limit}`, :math:`\mu`, sole size) over a stated range, and where it flips;
   * the **assumptions ledger** (:mod:`.assumptions`): every value used that is not in the
     paper, with its source and the conclusions it can influence (qualitatively; measured by
     the sensitivity for the inputs it varies), and why
     trot's fitted :math:`T_{opt}` is not the paper's 0.8 s, from the terms of :math:`dP/dT`
     (:func:`.t_opt.explain_t_opt`);

2. **judge** (:mod:`.conclusions`): the five conclusions of the abstract, each with whether it
   holds for this model and the computed evidence, and again under the paper's idealisations
   (:mod:`.paper_mode`: its own sweep in ``DIR/paper_assumptions``); the actuator sizing of the
   key walks (:mod:`.sizing`, ``DIR/sizing``) is computed with the sweeps;
3. **draw** (:mod:`.figures`): the PNG figures;
4. **write**: ``DIR/report.json`` (:meth:`.model.Report.to_json`, docs/report-json.md) and
   ``DIR/report.md`` (:mod:`.markdown`).

The whole-body points run as a resumable sweep cached in ``DIR/sweep``
(:mod:`quadruped_dyn.analysis.sweep`).

The paper's **experimental inputs** (:math:`\xi_{1limit} = 10°`, trot :math:`T_{max} = 0.8` s at
S = 0) are parameters of :class:`ReportSettings`, marked as inputs in the report. The paper's
stated results, used only for the side-by-side comparison table, are in :data:`PAPER_VALUES`.

**Any registered robot** (``ReportSettings(robot=...)``, :func:`quadruped_dyn.registry.robot_names`)
is reported with the same recipe; the robot-specific parts are:

* the inputs are Collie-2's experimental values: for another robot they are **assumptions**,
  labelled so in report.md ("the paper's Collie-2 value, assumed for this robot");
* the trot diagonal pendulum needs soles (its tolerance is the sole's width, calibrated on the
  measured :math:`T_{max}(S = 0)`): for point feet its :math:`T_{max}` is not defined by the model
  (``null`` in report.json with a ``reason``), and trot's stability cap is the pace
  :math:`T_{max}` of eq. (10)
  (:data:`quadruped_dyn.analysis.criteria.stability.TROT_CAP_RULE_POINT_FEET`),
  which is also the :math:`T_{max}` of eq. (14);
* where :math:`\xi_{1limit} \ge b/a` (eq. 9 violated), the exact pace :math:`T_{max}` is ``null``
  with a reason (eq. 10, the limit used, exists);
* the paper's numbers are Collie-2's: the paper-versus-engine table is given for Collie-2 only;
* the grids of the presets scale with the leg length (:mod:`.settings`, :func:`scaled_settings`).

**Comparison across robots.** ``build_report(..., compare=...)`` adds the table of
:func:`quadruped_dyn.analysis.criteria.compare.robot_criteria` (pendulum :math:`T_{max}`, analytic
:math:`V_{Gmax}` of eq. 17 beside the full-dynamics one of the same bisection as sec. 5's, a Froude
number for every speed, :math:`T_{opt}` and :math:`P` at a common Froude number) for Collie-2 and
the reported robot, or for any list of robots (``"all"``: every registered one). It is computed
as a resumable sweep in ``DIR/compare`` (one row point and the bisections per robot, the quick
recipe with the quick preset; bisections the report sweep already holds are taken from it) and
stored under ``"comparison"`` in report.json. Each robot is measured in its own standing posture
(:mod:`quadruped_dyn.analysis.criteria.posture`) with its own torque limits; Collie-2's row is the
sections' Collie-2. Inputs borrowed from Collie-2 and criteria that do not apply are marked per row.

**Simulated proof.** Each gait's maximum-speed and T_opt walks are run in MuJoCo
(:mod:`.simulation`, resumable sweep ``DIR/simulation``) and the report states whether they walk,
with slip and the Joule ratio (``"simulation"``).
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path
from typing import Any

from quadruped_dyn.analysis.report.compute import Computed, compute
from quadruped_dyn.analysis.report.conclusions import CONCLUSIONS, explain_failures, judge
from quadruped_dyn.analysis.report.figures import (
    ASSEMBLED,
    FIGURES,
    LATE,
    draw,
    draw_apart,
    merge_drawn,
)
from quadruped_dyn.analysis.report.markdown import markdown
from quadruped_dyn.analysis.report.model import Report, RunFacts
from quadruped_dyn.analysis.report.paper import PAPER_VALUES
from quadruped_dyn.analysis.report.points import compare_point, report_point
from quadruped_dyn.analysis.report.settings import (
    COLLIE2,
    GAITS,
    L_REF,
    ReportSettings,
    grid_scale,
    scaled_settings,
)
from quadruped_dyn.fileio import atomic_write

__all__ = [
    "COLLIE2",
    "CONCLUSIONS",
    "GAITS",
    "L_REF",
    "PAPER_VALUES",
    "Report",
    "ReportSettings",
    "RunFacts",
    "build_report",
    "compare_point",
    "grid_scale",
    "report_point",
    "scaled_settings",
    "write_report",
]


_WORKER_MODULES = (
    "quadruped_dyn.analysis.report.points",
    "quadruped_dyn.analysis.report.simulation",
    "mujoco",
)
"""What the report's workers import as they start, while the report works on (the point
functions' modules)."""


def build_report(
    out: str | Path,
    *,
    settings: ReportSettings | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    compare: str | Sequence[str] | None = None,
) -> Report:
    """Compute the report and write ``out/report.md``, ``out/report.json`` and the figures.

    With local workers (``workers`` > 1, no scheduler) the report's sweeps share one pool of
    processes (:func:`~quadruped_dyn.analysis.sweep.shared_workers`), and the figures are drawn
    in it while the later sweeps run: those of the assembled report as soon as it is assembled,
    the sensitivity's as soon as its step ends (:func:`~.figures.draw_apart`; the same bytes as
    drawn here, tested).

    Args:
        out: Output directory (created); the sweep cache is ``out/sweep`` (a rerun resumes it),
            the comparison's ``out/compare``.
        settings: What to compute (default :meth:`ReportSettings.default`).
        workers: Local worker processes for the sweep (default one per core).
        scheduler: Dask distributed scheduler address, or None for local processes.
        progress: Show progress bars.
        compare: Robots of the comparison table (module docstring): None for Collie-2 and the
            reported robot, ``"all"`` for every registered robot, ``"none"`` for no table, or
            registry names (a sequence or a comma-separated string). The quick recipe of
            :func:`~quadruped_dyn.analysis.criteria.compare.robot_criteria` is used with the quick
            preset.

    Returns:
        The report: :meth:`Report.to_json` is the content of ``report.json``; ``run`` holds the
        run's time and cache use.

    Raises:
        InvalidInput: On bad settings.
        UnknownRobot: If the robot, or a robot to compare, is not registered.
    """
    from quadruped_dyn.analysis.sweep import shared_workers

    t_start = time.perf_counter()
    out = Path(out)
    jobs = _FigureJobs(out, local=scheduler is None)
    local = shared_workers(workers, preload=_WORKER_MODULES) if scheduler is None else None
    with local or contextlib.nullcontext():  # on a Dask cluster no local worker is started
        computed = compute(
            out,
            settings or ReportSettings.default(),
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            compare=compare,
            on_assembled=jobs.start_assembled,
            on_explained=jobs.start_late,
        )
        report = _judged(computed)  # while the workers draw
        drawn = jobs.results()
    left = [name for name in FIGURES if name not in jobs.submitted]  # without a pool: all
    if left:
        drawn.append(draw(out, report, computed.stability, left))
    files, captions = merge_drawn(*drawn)
    report = replace(report, figures=files, figure_captions=captions)
    sweep = computed.sweep
    run = RunFacts(time.perf_counter() - t_start, sweep.directory, sweep.cached, sweep.computed)
    report = replace(report, run=run)
    write_report(out, report)
    return report


class _FigureJobs:
    """The report's figures drawn in its shared workers (:func:`~.figures.draw_apart`).

    The eight figures of the assembled report go as one job as soon as it is assembled (a
    second job would have the other worker import matplotlib too, ~0.5 s, while the
    explanation steps' points keep both workers busy anyway), the sensitivity's as soon as its
    step ends. Without a shared pool (one worker, a Dask cluster) nothing is submitted and the
    report draws every figure itself at the end.
    """

    def __init__(self, out: Path, *, local: bool) -> None:
        self.out = out
        self.local = local
        self.futures: list[Future[tuple[dict[str, str], dict[str, str]]]] = []
        self.submitted: set[str] = set()  # the figures drawn in a worker

    def _submit(self, report: Report, names: tuple[str, ...]) -> None:
        from quadruped_dyn.analysis.sweep import submit_shared

        if self.local and (fut := submit_shared(draw_apart, self.out, report, names)):
            self.futures.append(fut)
            self.submitted.update(names)

    def start_assembled(self, assembled: Report, _: object) -> None:
        """``on_assembled`` of :func:`~.compute.compute`."""
        self._submit(assembled, ASSEMBLED)

    def start_late(self, step: str, done: Report) -> None:
        """``on_explained`` of :func:`~.compute.compute` (called from the steps' threads)."""
        if step == "sensitivity":
            self._submit(done, LATE)

    def results(self) -> list[tuple[dict[str, str], dict[str, str]]]:
        """Files and captions of every job, waited for (each a :func:`~.figures.draw` result)."""
        return [_result(fut) for fut in self.futures]


def _result(fut: Future[Any]) -> Any:
    """A future's result, waited for in short steps (so that Ctrl-C reaches this thread)."""
    from concurrent.futures import TimeoutError as Pending

    from quadruped_dyn.analysis.sweep import WAKE_S

    while True:
        try:
            return fut.result(timeout=WAKE_S)
        except Pending:
            continue


def _judged(computed: Computed) -> Report:
    """The computed report with its conclusions, under the full model and the paper's mode."""
    report = computed.report
    report = replace(
        report, conclusions=judge(report, computed.stability, computed.hip_pitch_joints)
    )
    if report.paper_mode is not None:
        from quadruped_dyn.analysis.report.paper_mode import judge_paper_mode

        mode = judge_paper_mode(
            report, report.paper_mode, computed.stability, computed.hip_pitch_joints
        )
        report = replace(report, paper_mode=mode)
    return replace(report, conclusions=explain_failures(report))


def write_report(out: str | Path, report: Report) -> None:
    """Write ``out/report.json`` and ``out/report.md`` (the figures are drawn before).

    report.json holds results only: the same inputs give the same bytes whatever the run
    (worker count, cache state, time taken); those run facts go to report.md and the caller.

    Args:
        out: The report directory (existing).
        report: The judged report with its figures.
    """
    out = Path(out)
    text = json.dumps(report.to_json(), indent=2, sort_keys=False, allow_nan=False)
    atomic_write(out / "report.json", text + "\n")
    atomic_write(out / "report.md", markdown(report))

r"""Compute step of the report: the sweeps and the criteria of sec. 4-8 as typed results.

:func:`compute` runs the sweeps of :mod:`.points` and evaluates

* **stability** (sec. 4): pace :math:`T_{max}` by eq. (10) and by the exact solution of eq. (8)
  from the input :math:`\xi_{1limit}`; the trot diagonal pendulum calibrated on the input
  :math:`T_{max}(S = 0)` (:mod:`quadruped_dyn.analysis.criteria.stability`);
* **maximum speed** (sec. 5): eq. (14)-(19) from J, l, U_limit; eq. (15) per gait capped by its
  stability limit; the full-dynamics bisections (:mod:`quadruped_dyn.analysis.criteria.max_speed`);
* **energy** (sec. 6-7): the grid of P (eq. 22), the fit of eq. (23), its constancy and
  :math:`T_{opt}` (:mod:`.energy`, :mod:`quadruped_dyn.analysis.criteria.energy_fit`);
* the **gait selection** (sec. 8.3.3): least P per speed among stable, feasible walks;
* the paper-versus-engine table (:mod:`.paper`) and the cross-robot comparison.

The result is a :class:`~.model.Report` without conclusions and figures, and the stability models
the later steps evaluate (:class:`Computed`).
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from quadruped_dyn.analysis.criteria.max_speed import RobotSpeedParameters
from quadruped_dyn.analysis.criteria.stability import GaitStability
from quadruped_dyn.analysis.report import points, simulation
from quadruped_dyn.analysis.report._format import speed_key
from quadruped_dyn.analysis.report.energy import (
    Constancy,
    EnergyGrid,
    GaitEnergy,
    GridOptimum,
    RatioStats,
)
from quadruped_dyn.analysis.report.max_speed import AnalyticMaxSpeed, MaxSpeed, NumericMaxSpeed
from quadruped_dyn.analysis.report.model import (
    BestPeriod,
    Comparison,
    GaitChoice,
    GridScaling,
    Inputs,
    Report,
    RobotSummary,
)
from quadruped_dyn.analysis.report.paper import paper_table
from quadruped_dyn.analysis.report.settings import COLLIE2, L_REF, TROT, ReportSettings
from quadruped_dyn.analysis.report.stability import (
    TROT_PREDICTION_STRIDE,
    PaceResult,
    Stability,
    TrotResult,
)
from quadruped_dyn.analysis.report.t_opt import explain_t_opt
from quadruped_dyn.robot import Robot

__all__ = ["Computed", "assemble", "compute", "report_stability"]

GRID_SCALING_RULE = (
    "presets: periods and speeds x sqrt(l/0.3 m), strides and swing height x "
    "l/0.3 m, 4 significant digits; Collie-2's grid unscaled; overrides as given"
)
"""The grid scaling of :mod:`.settings`, in the words of report.json."""


@dataclass(frozen=True, eq=False)
class Computed:
    """What the compute step hands to the judge and the drawing.

    Attributes:
        report: The report, without conclusions and figures.
        stability: The stability models of the robot (sec. 4), evaluated by both.
        hip_pitch_joints: The robot's hip pitch joints, fore-right first (failure names).
        sweep: The report sweep (its raw results and cache use).
    """

    report: Report
    stability: GaitStability
    hip_pitch_joints: tuple[str, ...]
    sweep: points.ReportSweep


def compute(
    out: Path,
    settings: ReportSettings,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    compare: str | Sequence[str] | None,
    on_assembled: Callable[[Report, GaitStability], None] | None = None,
    on_explained: Callable[[str, Report], None] | None = None,
) -> Computed:
    """Run the sweeps into ``out`` and evaluate the criteria.

    The sweeps' directories: ``sweep``, ``compare``, ``paper_assumptions``, ``sizing``,
    ``sensitivity`` and ``simulation``.

    Robots are checked before ``out`` is created.

    Args:
        out: The report directory (created).
        settings: What to compute.
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show progress bars.
        compare: Robots of the comparison table (:func:`.points.compare_names`).
        on_assembled: Called with the assembled report (the sweep's criteria, before the
            explanations' sweeps) and the stability models; the report starts its figures so.
        on_explained: Called as each explanation step ends, in the step's thread, with the
            step's name (``"paper"``, ``"sizing"``, ``"sensitivity"``, ``"simulation"``) and
            the report with the fields of that step set (those of the others not yet); the
            report starts the figure of the sensitivity so.

    Raises:
        UnknownRobot: If the robot or a robot to compare is not registered.
    """
    from planners.gaits import make_gait
    from quadruped_dyn.analysis.sweep import cached_robot

    robot = cached_robot(settings.robot)
    names = points.compare_names(compare, settings.robot)
    out.mkdir(parents=True, exist_ok=True)
    stab = report_stability(settings)
    alpha = {g: make_gait(g).duty_factor for g in settings.gaits}
    sweep = _report_sweep(out, settings, stab, alpha, workers, scheduler, progress)
    comparison = points.comparison(
        names,
        quick=settings.preset == "quick",
        directory=out / "compare",
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        settings=settings,
        known=sweep.by_key,
    )
    report = assemble(robot, settings, stab, alpha, sweep, comparison)
    if on_assembled is not None:
        on_assembled(report, stab)
    report = _explanations(
        out,
        robot,
        report,
        stab,
        sweep,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        on_explained=on_explained,
    )
    hip_pitch = tuple(joints[1] for joints in robot.leg_joints.values())
    return Computed(report=report, stability=stab, hip_pitch_joints=hip_pitch, sweep=sweep)


def _report_sweep(
    out: Path,
    settings: ReportSettings,
    stab: GaitStability,
    alpha: dict[str, float],
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> points.ReportSweep:
    """The report sweep in ``out/sweep``, the grid's stability judged meanwhile.

    The bisections' tops are the largest stable strides (the crawl's static-margin scan runs
    here, before the sweep); the energy grid's stability is judged in a thread while the sweep
    runs (:func:`_judge_stability_meanwhile`).
    """
    periods = sorted(float(T) for T in settings.periods)
    tops = {(g, T): stab.max_stable_stride(g, T) for g in settings.gaits for T in periods}
    finish_judging = _judge_stability_meanwhile(stab, points.energy_strides(settings, alpha))
    try:
        return points.run(
            settings,
            max_stable_stride=tops,
            duty_factors=alpha,
            directory=out / "sweep",
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
    finally:
        finish_judging()


def _judge_stability_meanwhile(
    stab: GaitStability, strides: dict[tuple[str, float, float], float]
) -> Callable[[], None]:
    """Judge the stability of the energy grid's walks in a thread; returns its stop-and-join.

    The static margins of a crawl's grid (a planned walk each, ~30 ms) were computed by the
    assembly after the report sweep, while the workers waited; this thread computes them while
    the sweep runs (the report's process only waits for its points then), and the assembly
    finds them kept (:class:`~quadruped_dyn.analysis.criteria.stability.StaticMarginLimit`,
    which this thread alone uses until it is joined). Stopped (after the margin at hand) when
    the sweep ends or is interrupted; the assembly computes whatever is left. Errors are left to
    the assembly, which asks again.

    Args:
        stab: The stability models.
        strides: (gait, T, V) -> stride [m] of the grid's walks (:func:`.points.energy_strides`).
    """
    from quadruped_dyn.exceptions import QuadrupedDynError

    stop = threading.Event()

    def judge_all() -> None:
        for (g, T, _), S in strides.items():
            if stop.is_set():
                return
            with contextlib.suppress(QuadrupedDynError):
                stab.is_stable(g, T, S)

    thread = threading.Thread(target=judge_all, name="report-stability", daemon=True)
    thread.start()

    def finish() -> None:
        stop.set()
        thread.join()

    return finish


def report_stability(settings: ReportSettings) -> GaitStability:
    r"""The stability models (sec. 4) of the report's robot from the report's inputs.

    Args:
        settings: The report's settings (robot, :math:`\xi_{1limit}`, trot
            :math:`T_{max}(S = 0)`).

    Raises:
        UnknownRobot: If the robot is not registered.
    """
    from quadruped_dyn.analysis.criteria.stability import gait_stability
    from quadruped_dyn.analysis.sweep import cached_robot

    return gait_stability(
        cached_robot(settings.robot),
        xi_limit=math.radians(settings.xi_limit_deg),
        trot_T_max_at_S0=settings.trot_T_max_at_S0,
    )


def _explanations(
    out: Path,
    robot: Robot,
    report: Report,
    stab: GaitStability,
    sweep: points.ReportSweep,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    on_explained: Callable[[str, Report], None] | None = None,
) -> Report:
    """The report with what explains its conclusions, each from its own resumable sweep.

    The paper mode (:mod:`.paper_mode`, ``out/paper_assumptions``), the actuator sizing of the
    key walks (:mod:`.sizing`, ``out/sizing``), the sensitivity of the conclusions
    (:mod:`.sensitivity`, ``out/sensitivity``) and the MuJoCo runs of the key walks
    (:mod:`.simulation`, ``out/simulation``). Each needs only the assembled report, and each
    sets fields of its own; when their sweeps share a pool of local workers
    (:func:`~quadruped_dyn.analysis.sweep.shares_workers`) the four run at once, one thread
    each, so that their points fill the workers together
    (:func:`~quadruped_dyn.analysis.sweep.concurrently`; the same results as one after the
    other).
    """
    from quadruped_dyn.analysis.report.paper_mode import compute_paper_mode
    from quadruped_dyn.analysis.report.sensitivity import with_sensitivity
    from quadruped_dyn.analysis.report.sizing import compute_sizing
    from quadruped_dyn.analysis.sweep import concurrently, shares_workers

    w, sch, pr = workers, scheduler, progress
    steps: dict[str, Callable[[], Report]] = {
        "paper": lambda: replace(
            report,
            paper_mode=compute_paper_mode(
                out, robot, report.settings, stab, workers=w, scheduler=sch, progress=pr
            ),
        ),
        "sizing": lambda: replace(
            report, sizing=compute_sizing(out, report, workers=w, scheduler=sch, progress=pr)
        ),
        "sensitivity": lambda: with_sensitivity(
            report, robot, report.settings, sweep.max_stride, out, w, sch, pr
        ),
        "simulation": lambda: replace(
            report,
            simulation=simulation.run(
                report, directory=out / "simulation", workers=w, scheduler=sch, progress=pr
            ),
        ),
    }
    if on_explained is not None:
        steps = {name: _announced(name, step, on_explained) for name, step in steps.items()}
    done = concurrently(steps, parallel=scheduler is None and shares_workers(workers))
    return replace(
        done["sensitivity"],  # the report with the sensitivity's fields set
        paper_mode=done["paper"].paper_mode,
        sizing=done["sizing"].sizing,
        simulation=done["simulation"].simulation,
    )


def _announced(
    name: str, step: Callable[[], Report], hook: Callable[[str, Report], None]
) -> Callable[[], Report]:
    """``step``, then ``hook(name, its result)``, in the same thread."""

    def run() -> Report:
        result = step()
        hook(name, result)
        return result

    return run


def assemble(
    robot: Robot,
    settings: ReportSettings,
    stab: GaitStability,
    duty_factors: dict[str, float],
    sweep: points.ReportSweep,
    comparison: Comparison,
) -> Report:
    r"""The criteria of every section from the finished sweeps (module docstring).

    Args:
        robot: The reported robot.
        settings: What was computed.
        stab: The robot's stability models (sec. 4).
        duty_factors: Gait -> :math:`\alpha` [-].
        sweep: The finished report sweep.
        comparison: The comparison across robots.
    """
    from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters
    from quadruped_dyn.analysis.report.assumptions import (
        INFLUENCE_NOTE,
        assumptions,
        influence_texts,
    )
    from quadruped_dyn.analysis.report.paper import PAPER_VALUES

    speed_par = robot_speed_parameters(robot)
    periods = tuple(sorted(float(T) for T in settings.periods))
    speeds = tuple(sorted(float(V) for V in settings.speeds))
    energy = {
        g: gait_energy(energy_grid(g, periods, speeds, sweep, stab), duty_factors[g])
        for g in settings.gaits
    }
    stability = Stability(pace=pace_result(stab, settings), trot=trot_result(stab, settings))
    summary = RobotSummary(
        name=robot.name,
        leg_length=speed_par.l,
        swing_inertia=speed_par.J,
        torque_limit=speed_par.U_limit,
        mass=robot.mass,
    )
    max_speed = max_speed_result(robot, stab, speed_par, settings.gaits, periods, sweep)
    is_paper_robot = robot.name == COLLIE2
    ledger = assumptions(robot, settings)
    return Report(
        robot=summary,
        inputs=inputs(stab, settings, is_paper_robot),
        settings=settings,
        stability=stability,
        max_speed=max_speed,
        energy=energy,
        gait_selection=gait_selection(energy, speeds),
        paper_comparison=paper_table(summary, stability, max_speed, energy)
        if is_paper_robot
        else (),
        paper_comparison_reason=None
        if is_paper_robot
        else f"the paper's stated numbers are Collie-2's; {robot.name} is not compared with them",
        grid_scaling=GridScaling(L_REF, speed_par.l, GRID_SCALING_RULE),
        comparison=comparison,
        sweep_points=sweep.points,
        assumptions=ledger,
        assumptions_note=INFLUENCE_NOTE,
        assumptions_influence=influence_texts(ledger),
        t_opt_explanation=explain_t_opt(
            TROT,
            energy.get(TROT),
            PAPER_VALUES.T_opt_trot,
            "paper sec. 8.2.3: trot's period of least P, Collie-2"
            + ("" if is_paper_robot else f"'s, compared for {robot.name}"),
        ),
    )


# ---- stability (sec. 4) --------------------------------------------------------------------------


def inputs(stab: GaitStability, settings: ReportSettings, is_paper_robot: bool) -> Inputs:
    """The paper's experimental inputs as used, and whether they are the robot's own."""
    note = (
        "the paper's experimental values, inputs of the stability models"
        if is_paper_robot
        else "the paper's Collie-2 experimental values, assumed for this robot"
    )
    if stab.trot is not None:
        return Inputs(settings.xi_limit_deg, settings.trot_T_max_at_S0, note)
    reason = (
        f"not used: {stab.trot_reason}; the input {settings.trot_T_max_at_S0:g} s calibrates "
        "the diagonal pendulum only"
    )
    return Inputs(settings.xi_limit_deg, None, note, reason)


def pace_result(stab: GaitStability, settings: ReportSettings) -> PaceResult:
    """The pace pendulum of eq. (8) and its :math:`T_{max}` (eq. 10 and exact)."""
    pace = stab.pace
    return PaceResult(
        a=pace.pendulum.a,
        b=pace.pendulum.b,
        J=pace.pendulum.J,
        saddle_deg=math.degrees(pace.pendulum.saddle),
        xi_limit_deg=settings.xi_limit_deg,
        T_max_eq10=pace.T_max_eq10,
        T_max_exact=pace.T_max_exact,
        T_max_exact_reason=pace.T_max_exact_reason if pace.T_max_exact is None else None,
    )


def trot_result(stab: GaitStability, settings: ReportSettings) -> TrotResult:
    """The trot diagonal pendulum and its :math:`T_{max}(S)`, or the point-feet cap."""
    trot = stab.trot
    if trot is None:
        return TrotResult(
            *(None,) * 8,
            reason="the diagonal pendulum of sec. 4.2 is not defined for point feet: its one "
            "tolerance is the sole's width across the support line, calibrated on a measured "
            "T_max(S = 0); this robot has no soles",
            cap_rule=stab.trot_rule,
            cap_T_max=stab.trot_T_max_at_S0,
        )
    strides = np.linspace(0.0, 0.2, 41)
    xi_limit = trot.pendulum.xi_limit
    assert xi_limit is not None  # trot_stability calibrates the pendulum
    return TrotResult(
        T_max_S0=trot.T_max(0.0),
        T_max_S6=trot.T_max(TROT_PREDICTION_STRIDE),
        T_max_at_S0_input=settings.trot_T_max_at_S0,
        xi_limit_deg=math.degrees(xi_limit),
        a=trot.pendulum.a,
        h=trot.pendulum.h,
        curve_stride=tuple(strides.tolist()),
        curve_T_max=tuple(trot.T_max(S) for S in strides),
    )


# ---- maximum speed (sec. 5) ----------------------------------------------------------------------


def analytic_by_gait(stab: GaitStability, speed_par: RobotSpeedParameters) -> AnalyticMaxSpeed:
    """Eq. (15) of the duty-factor-0.5 gaits, capped by stability (and trot's stride by 2l).

    Pace: eq. (15) at the pace :math:`T_{max}`. Trot: the largest :math:`V = 2S/T` with S the
    least of eq. (15)'s stride, the largest stable stride and 2l, over 4001 periods up to trot's
    :math:`T_{max}(S = 0)`.
    """
    from planners.swing import max_speed_analysis, stride_limit_torque

    J, l, U = speed_par.J, speed_par.l, speed_par.U_limit  # noqa: E741 (paper's symbols)
    pace_an = max_speed_analysis(U, J, l, stab.pace.T_max)
    Ts = np.linspace(1e-3, stab.trot_T_max_at_S0, 4001)
    S_torque = np.asarray(stride_limit_torque(U, J, l, Ts))  # one call: 4001 checks were 0.3 s
    S_stable = np.array([stab.max_stable_stride(TROT, float(T)) for T in Ts])
    S_trot = np.minimum(np.minimum(S_torque, S_stable), 2 * l)
    V_trot = 2.0 * np.maximum(S_trot, 0.0) / Ts
    k = int(np.argmax(V_trot))
    return AnalyticMaxSpeed(
        pace=pace_an.V_Gmax, trot=float(V_trot[k]), trot_T=float(Ts[k]), trot_S=float(S_trot[k])
    )


def max_speed_result(
    robot: Robot,
    stab: GaitStability,
    speed_par: RobotSpeedParameters,
    gaits: Sequence[str],
    periods: tuple[float, ...],
    sweep: points.ReportSweep,
) -> MaxSpeed:
    """Eq. (14)-(19) with trot's :math:`T_{max}(S = 0)`, eq. (15) per gait, the bisections."""
    from planners.swing import speed_limit_torque
    from quadruped_dyn.analysis.criteria.max_speed import analytic_max_speed

    # eq. 14's T_max: trot's at S = 0 (Collie-2: the input; point feet: the pace cap)
    analytic = analytic_max_speed(robot, T_max=stab.trot_T_max_at_S0)
    J, l, U = speed_par.J, speed_par.l, speed_par.U_limit  # noqa: E741 (paper's symbols)
    numeric = {}
    for g in gaits:
        rows = [sweep.max_stride[(g, T)] for T in periods]
        numeric[g] = NumericMaxSpeed(
            periods=periods,
            stride=tuple(float(r["stride"]) for r in rows),
            speed=tuple(float(r["speed"]) for r in rows),
            P_at_max=tuple(math.nan if r["P"] is None else float(r["P"]) for r in rows),
            limited_by=tuple(r["limited_by"] for r in rows),
            failure=tuple(r["failure"] for r in rows),
            eq15_speed=tuple(float(speed_limit_torque(U, J, l, T)) for T in periods),
        )
    return MaxSpeed(
        S_max=analytic.S_max,
        V_Gmax=analytic.V_Gmax,
        type=analytic.type,
        T_speed_opt=analytic.T_speed_opt,
        T_max_used=analytic.T_max,
        T_max_source="trot T_max at S = 0 (input)"
        if stab.trot is not None
        else "trot stability cap for point feet: the pace T_max of eq. 10",
        S_limit=analytic.S_limit,
        analytic=analytic_by_gait(stab, speed_par),
        numeric=numeric,
    )


# ---- energy (sec. 6-7) and gait selection (sec. 8.3.3) -------------------------------------------


def energy_grid(
    gait: str,
    periods: tuple[float, ...],
    speeds: tuple[float, ...],
    sweep: points.ReportSweep,
    stab: GaitStability,
) -> EnergyGrid:
    """The grid of one gait from the sweep's walks; stability judged at each walk's stride."""
    shape = (len(periods), len(speeds))
    P, E_e, E_m = (np.full(shape, np.nan) for _ in range(3))
    feasible, stable = np.zeros(shape, bool), np.zeros(shape, bool)
    for i, T in enumerate(periods):
        for j, V in enumerate(speeds):
            S, r = sweep.walks[(gait, T, V)]
            feasible[i, j] = r["feasible"]
            stable[i, j] = stab.is_stable(gait, T, S)
            for arr, name in ((P, "P"), (E_e, "E_e"), (E_m, "E_m")):
                arr[i, j] = r[name] if r[name] is not None else np.nan
    return EnergyGrid(np.array(periods), np.array(speeds), P, E_e, E_m, feasible, stable)


def gait_energy(grid: EnergyGrid, duty_factor: float) -> GaitEnergy:
    """The energy results of one gait: E_m/E_e, grid and model :math:`T_{opt}`, eq. (23) fit.

    Eq. (23) has four coefficients: with fewer than 4 feasible points there is no fit
    (``coefficients_reason``). With a fit, a speed where the fitted P has no minimum in T
    (:math:`C_{sp} = 0` or no positive root) has a non-finite :math:`T_{opt}` (``T_opt_reason``).
    """
    from quadruped_dyn.analysis.criteria.energy_fit import (
        constancy_check,
        fit_energy_model,
        t_opt_grid,
        t_opt_model,
    )

    ok = grid.ok
    TT, VV = grid.mesh
    speeds = [float(V) for V in grid.speeds]
    ratio = grid.E_m[ok] / grid.E_e[ok]
    if ratio.size:
        ratios = RatioStats(float(np.median(ratio)), float(np.max(ratio)))
    else:
        ratios = RatioStats(math.nan, math.nan, "no feasible grid point")
    t_grid = tuple(
        GridOptimum(
            *t_opt_grid(grid.periods, np.where(ok[:, j], grid.P[:, j], np.nan)),
            n_periods=int(ok[:, j].sum()),
        )
        for j in range(len(speeds))
    )
    n_ok = int(ok.sum())
    if n_ok < 4:
        return GaitEnergy(
            duty_factor=duty_factor,
            grid=grid,
            E_m_over_E_e=ratios,
            T_opt_grid=t_grid,
            fit=None,
            constancy=None,
            T_opt=(math.nan,) * len(speeds),
            P_model=None,
            coefficients_reason=f"{n_ok} feasible grid points; the four coefficients of eq. 23 "
            "need at least 4, so no fit and no model T_opt (null)",
        )
    fit = fit_energy_model(VV[ok], TT[ok], grid.P[ok])
    T_opt = tuple(t_opt_model(fit, V) for V in speeds)
    nulls = [speed_key(V) for V, x in zip(speeds, T_opt, strict=True) if not math.isfinite(x)]
    return GaitEnergy(
        duty_factor=duty_factor,
        grid=grid,
        E_m_over_E_e=ratios,
        T_opt_grid=t_grid,
        fit=fit,
        constancy=Constancy.from_json(constancy_check(VV[ok], TT[ok], grid.P[ok])),
        T_opt=T_opt,
        P_model=np.where(ok, fit.predict(VV, TT).reshape(TT.shape), np.nan),
        T_opt_reason=f"null at {', '.join(nulls)} m/s: the fitted P has no minimum in T there "
        "(C_sp = 0: P falls for ever with T, or no positive root of dP/dT = 0)"
        if nulls
        else None,
    )


def gait_selection(
    energy: dict[str, GaitEnergy], speeds: tuple[float, ...]
) -> tuple[GaitChoice, ...]:
    """Per speed, the gait of least P among the stable, feasible walks (sec. 8.3.3)."""
    out = []
    for j, V in enumerate(speeds):
        best = {}
        for g, e in energy.items():
            grid = e.grid
            mask = grid.feasible[:, j] & grid.stable[:, j] & np.isfinite(grid.P[:, j])
            if mask.any():
                i = int(np.nanargmin(np.where(mask, grid.P[:, j], np.nan)))
                best[g] = BestPeriod(P=float(grid.P[i, j]), T=float(grid.periods[i]))
        choice = min(best, key=lambda g: best[g].P) if best else None
        out.append(GaitChoice(speed=V, gait=choice, by_gait=best))
    return tuple(out)

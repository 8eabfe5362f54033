r"""The paper's assumptions as a mode: the full-dynamics pipeline under the paper's idealisations.

The report's sections use the full model: every actuated joint within its torque limit, the exact
velocity terms of eq. (2), Joule-optimal torques. The paper's own analysis idealises three of
these (:data:`IDEALISATIONS`, each with its section):

* **the torque limit on the swinging leg only** (sec. 5, eq. 12-13): :math:`U_{limit}` is "the
  limitation of the actuator torque which activates the swinging leg", and eq. (13) bounds the
  stride by the swing leg's inertial torque alone; here the torque QP's rows
  :math:`|u_j| \le \bar u_j` apply only to the joints of the legs in swing at each sample, the
  stance legs' joints are unlimited
  (:attr:`~quadruped_dyn.contact.ContactSettings.torque_limit_legs` ``= "swing"``);
* **no Coriolis or centripetal forces** (sec. 2.1, assumption 4): ``coriolis=False``;
* **the torques of least** :math:`\sum u_i^2` (sec. 6.2.3, eq. 26-27): objective ``"torque"``.

The other statements of sec. 2-6 are kept, or are already the full model's (:data:`KEPT`).

:func:`compute_paper_mode` runs the bisections and the energy grid of the report under these
idealisations as its own resumable sweep (``DIR/paper_assumptions``) on a reduced grid
(:func:`paper_mode_settings`: trot and pace, the report's periods, every other speed, half
the samples per cycle), and
:func:`judge_paper_mode` judges the five conclusions with the report's own judge
(:func:`~.conclusions.judge`) on the mode's results, each beside the full model's verdict, with
which idealisation decides the difference and, where a conclusion does not hold, its mechanism and
the conditions under which it would hold.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from quadruped_dyn.analysis.criteria.stability import GaitStability
from quadruped_dyn.analysis.report._format import json_safe
from quadruped_dyn.analysis.report.energy import GaitEnergy
from quadruped_dyn.analysis.report.max_speed import MaxSpeed
from quadruped_dyn.analysis.report.model import Conclusion, GaitChoice, Report
from quadruped_dyn.analysis.report.settings import PACE, TROT, ReportSettings
from quadruped_dyn.robot import Robot

__all__ = [
    "DIRECTORY",
    "IDEALISATIONS",
    "KEPT",
    "MIN_SAMPLES",
    "OBJECTIVE",
    "WALK_OPTIONS",
    "Idealisation",
    "PaperConclusion",
    "PaperMode",
    "compute_paper_mode",
    "judge_paper_mode",
    "markdown_section",
    "paper_mode_settings",
]

DIRECTORY = "paper_assumptions"
"""The mode's sweep directory, under the report directory."""

WALK_OPTIONS: dict[str, Any] = {"torque_limit_legs": "swing", "coriolis": False}
"""The walk points' options of the mode (:func:`~quadruped_dyn.analysis.sweep.walk_params`)."""

MIN_SAMPLES = 20
"""Fewest samples per cycle of the mode's walks (:func:`paper_mode_settings`)."""

OBJECTIVE = "torque"
"""The torques' objective of the mode: eq. (26), least sum of squared torques."""


@dataclass(frozen=True)
class Idealisation:
    """One statement of the paper about its model, and what the mode does with it.

    Attributes:
        name: Short name.
        section: Where the paper states it.
        statement: What the paper assumes, in the report's words.
        adopted: Whether the mode adopts it (True) or keeps the full model's treatment.
        how: How the mode applies it, or why it is kept as in the full model.
    """

    name: str
    section: str
    statement: str
    adopted: bool
    how: str

    def to_json(self) -> dict[str, Any]:
        """An item of ``paper_assumptions.idealisations`` in report.json."""
        return {
            "name": self.name,
            "section": self.section,
            "statement": self.statement,
            "adopted": self.adopted,
            "how": self.how,
        }


SWING_LIMIT = "swing-leg torque limit"
NO_CORIOLIS = "no Coriolis or centripetal forces"
LEAST_SQUARES = "torques of least sum of squares"

IDEALISATIONS = (
    Idealisation(
        SWING_LIMIT,
        "sec. 5, eq. 12-13",
        "U_limit limits the actuator torque that swings a leg; the stride bound of eq. 13 counts "
        "the swing leg's inertial torque 48 J S/(l T^2) alone",
        True,
        "the torque QP's rows |u_j| <= limit_j apply to the joints of the legs in swing at each "
        "sample only; stance legs unlimited (ContactSettings.torque_limit_legs = 'swing')",
    ),
    Idealisation(
        NO_CORIOLIS,
        "sec. 2.1, assumption 4",
        "the centripetal and Coriolis forces can be ignored",
        True,
        "g of eq. 2 holds gravity only (coriolis = False)",
    ),
    Idealisation(
        LEAST_SQUARES,
        "sec. 6.2.3, eq. 26-27",
        "the torques of eq. 3 are those of least sum u_i^2",
        True,
        "objective 'torque' (W = I) instead of the full model's Joule weights R/(G K)^2 of eq. 21",
    ),
)
"""The idealisations the mode adopts."""

KEPT = (
    Idealisation(
        "contact conditions",
        "sec. 2.2, conditions b.1-b.2",
        "the vertical reaction is >= 0 and the horizontal one within friction",
        False,
        "kept: the paper states them as requirements on f, the QP enforces them (with the sole's "
        "centre of pressure) as in the full model",
    ),
    Idealisation(
        "point contact",
        "sec. 3.2 (inverted pendulum), sec. 2.2 (m = 5 j)",
        "the supporting legs form an inverted pendulum without ankle actuators",
        False,
        "kept as in the full model: the pendulum plans the body's roll (the planner's model, "
        "used by both), while eq. 2 has 5 constraint rows per stance leg, a sole that transmits "
        "moments",
    ),
    Idealisation(
        "massless legs",
        "sec. 5, eq. 12 (J)",
        "none: the swing leg's inertia J enters eq. 12 and the legs' joints are state variables "
        "of eq. 2",
        False,
        "kept: the full model's leg masses",
    ),
    Idealisation(
        "no interference between the axes",
        "sec. 2.1, assumption 5",
        "pitch, roll and yaw interact only through the floor's reaction",
        False,
        "not applied to eq. 2: it reduces the equations to the closed forms of sec. 4-5 "
        "(App. B-C), which the report evaluates beside the full dynamics (eq. 10, 15, 17)",
    ),
    Idealisation(
        "no joint friction; Joule loss only",
        "sec. 2.1 assumption 3, sec. 6.1",
        "joint friction is ignored and the energy is the Joule loss of eq. 21",
        False,
        "already the full model's",
    ),
    Idealisation(
        "steady walk, alpha = 0.5",
        "sec. 3.1 assumptions 6-8, sec. 4.1 eq. 4",
        "steady walks of trot and pace with duty factor 0.5",
        False,
        "already the full model's; the mode sweeps trot and pace only (the crawl is the paper's "
        "static reference of sec. 7, not one of its gaits)",
    ),
)
"""The other statements of sec. 2-6 and why the mode keeps them as in the full model."""

FULL_MODEL = "none (full model)"
VARIANTS: dict[str, tuple[dict[str, Any], str]] = {
    SWING_LIMIT: ({"torque_limit_legs": "swing"}, "joule"),
    NO_CORIOLIS: ({"coriolis": False}, "joule"),
    LEAST_SQUARES: ({}, "torque"),
    FULL_MODEL: ({}, "joule"),
}
"""The attribution's single-idealisation variants: walk options and objective."""


def paper_mode_settings(settings: ReportSettings) -> ReportSettings:
    """The mode's reduced grid: trot and pace, the report's periods, every other speed.

    The periods are kept (conclusions 2 and 3 are trends in T); every other speed of the report's
    grid, from the first, is swept (conclusions 4 and 5 compare periods and gaits at each speed);
    each walk has half the report's samples per cycle (at least :data:`MIN_SAMPLES`): planning
    the walks is most of the sweep's time. The other settings are the report's.

    Args:
        settings: The report's settings.
    """
    gaits = tuple(g for g in settings.gaits if g in (TROT, PACE)) or (TROT, PACE)
    speeds = tuple(sorted(float(V) for V in settings.speeds))[::2]
    samples = max(MIN_SAMPLES, settings.samples_per_cycle // 2)
    return replace(settings, gaits=gaits, speeds=speeds, samples_per_cycle=samples)


@dataclass(frozen=True)
class PaperConclusion:
    """A conclusion under the paper's idealisations (an item of ``conclusions_paper_assumptions``).

    Attributes:
        conclusion: The verdict and evidence of the report's judge on the mode's results.
        full_model_holds: The full model's verdict.
        carried_by: Which idealisation decides the difference (or why there is none), in words.
        would_hold_if: Where it does not hold in the mode: its mechanism and the conditions under
            which it would hold; None where it holds.
    """

    conclusion: Conclusion
    full_model_holds: bool
    carried_by: str
    would_hold_if: str | None

    def to_json(self) -> dict[str, Any]:
        """The item: the keys of a ``conclusions`` item, then the mode's own."""
        out = self.conclusion.to_json()
        out.update(full_model_holds=self.full_model_holds, carried_by=self.carried_by)
        if self.would_hold_if is not None:
            out["would_hold_if"] = self.would_hold_if
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PaperConclusion:
        """Inverse of :meth:`to_json`."""
        c = Conclusion(**{k: d[k] for k in ("id", "statement", "holds", "evidence")})
        return cls(c, d["full_model_holds"], d["carried_by"], d.get("would_hold_if"))


@dataclass(frozen=True, eq=False)
class PaperMode:
    """The mode's results (``paper_assumptions`` in report.json) and its judged conclusions.

    Attributes:
        settings: Its reduced grid (:func:`paper_mode_settings`).
        max_speed: Sec. 5 under the idealisations (analytic parts as the report's).
        energy: Sec. 6-7 under the idealisations, per gait.
        gait_selection: Sec. 8.3.3 under the idealisations.
        sweep_points: Points of its sweep.
        attribution: Gait -> the mode's maximum-speed walk (``period``, ``stride``, ``speed``)
            and, per single idealisation of :data:`VARIANTS` (each alone, the others as in the
            full model), whether that walk is ``feasible`` and its ``failure``.
        conclusions: The five conclusions under it (empty until judged).
    """

    settings: ReportSettings
    max_speed: MaxSpeed
    energy: Mapping[str, GaitEnergy]
    gait_selection: tuple[GaitChoice, ...]
    sweep_points: int
    attribution: Mapping[str, dict[str, Any]]
    conclusions: tuple[PaperConclusion, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The ``paper_assumptions`` object of report.json (without the conclusions)."""
        return json_safe(
            {
                "idealisations": [i.to_json() for i in IDEALISATIONS],
                "kept": [i.to_json() for i in KEPT],
                "objective": OBJECTIVE,
                "walk_options": dict(WALK_OPTIONS),
                "grid": {
                    "gaits": list(self.settings.gaits),
                    "periods": list(self.settings.periods),
                    "speeds": list(self.settings.speeds),
                    "samples_per_cycle": self.settings.samples_per_cycle,
                    "stride_tol": self.settings.stride_tol,
                },
                "max_speed": {
                    "by_gait": self.max_speed.by_gait,
                    "numeric": {g: n.to_json() for g, n in self.max_speed.numeric.items()},
                },
                "energy": {g: e.to_json() for g, e in self.energy.items()},
                "gait_selection": [s.to_json() for s in self.gait_selection],
                "attribution": dict(self.attribution),
                "sweep": {"directory": DIRECTORY, "points": self.sweep_points},
            }
        )

    @classmethod
    def from_json(
        cls, d: dict[str, Any], conclusions: Sequence[dict[str, Any]], report: dict[str, Any]
    ) -> PaperMode:
        """Inverse of :meth:`to_json`, with the ``conclusions_paper_assumptions`` list.

        Args:
            d: The ``paper_assumptions`` object.
            conclusions: The ``conclusions_paper_assumptions`` list.
            report: The whole parsed report.json (the settings and analytic results it shares).
        """
        grid = d["grid"]
        settings = replace(
            ReportSettings.from_json(report["settings"]),
            gaits=tuple(grid["gaits"]),
            periods=tuple(grid["periods"]),
            speeds=tuple(grid["speeds"]),
            samples_per_cycle=grid["samples_per_cycle"],
            stride_tol=grid["stride_tol"],
        )
        ms = MaxSpeed.from_json({**report["max_speed"], "numeric": d["max_speed"]["numeric"]})
        return cls(
            settings=settings,
            max_speed=ms,
            energy={g: GaitEnergy.from_json(e) for g, e in d["energy"].items()},
            gait_selection=tuple(GaitChoice.from_json(s) for s in d["gait_selection"]),
            sweep_points=d["sweep"]["points"],
            attribution=dict(d["attribution"]),
            conclusions=tuple(PaperConclusion.from_json(c) for c in conclusions),
        )


def compute_paper_mode(
    out: Path,
    robot: Robot,
    settings: ReportSettings,
    stab: GaitStability,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> PaperMode:
    """Run the mode's sweep into ``out/paper_assumptions`` and evaluate sec. 5-8 from it.

    Args:
        out: The report directory (existing).
        robot: The reported robot.
        settings: The report's settings (the mode's grid is :func:`paper_mode_settings`).
        stab: The robot's stability models (sec. 4; the idealisations do not enter them).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from planners.gaits import make_gait
    from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters
    from quadruped_dyn.analysis.report import points
    from quadruped_dyn.analysis.report.compute import (
        energy_grid,
        gait_energy,
        gait_selection,
        max_speed_result,
    )

    ps = paper_mode_settings(settings)
    periods = tuple(sorted(float(T) for T in ps.periods))
    speeds = tuple(sorted(float(V) for V in ps.speeds))
    alpha = {g: make_gait(g).duty_factor for g in ps.gaits}
    sweep = points.run(
        ps,
        max_stable_stride={(g, T): stab.max_stable_stride(g, T) for g in ps.gaits for T in periods},
        duty_factors=alpha,
        directory=out / DIRECTORY,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        objective=OBJECTIVE,
        walk_options=WALK_OPTIONS,
        desc="paper-assumptions sweep",
    )
    energy = {
        g: gait_energy(energy_grid(g, periods, speeds, sweep, stab), alpha[g]) for g in ps.gaits
    }
    speed_par = robot_speed_parameters(robot)
    max_speed = max_speed_result(robot, stab, speed_par, ps.gaits, periods, sweep)
    attribution = _attribution(
        out, ps, max_speed, workers=workers, scheduler=scheduler, progress=progress
    )
    return PaperMode(
        settings=ps,
        max_speed=max_speed,
        energy=energy,
        gait_selection=gait_selection(energy, speeds),
        sweep_points=sweep.points,
        attribution=attribution,
    )


def _attribution(
    out: Path,
    ps: ReportSettings,
    max_speed: MaxSpeed,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> dict[str, dict[str, Any]]:
    """Each gait's maximum-speed walk of the mode under each idealisation alone.

    A resumable sweep of its own in ``out/paper_assumptions/attribution`` (one walk point per gait
    and variant of :data:`VARIANTS`).
    """
    from quadruped_dyn.analysis.report.points import report_point
    from quadruped_dyn.analysis.sweep import point_key, run_sweep, walk_params

    walks = {g: n for g, n in max_speed.numeric.items() if n.stride[n.best] > 0}
    points = {
        (g, name): walk_params(
            robot=ps.robot,
            gait=g,
            period=n.T_at_V_Gmax,
            stride=n.stride[n.best],
            samples_per_cycle=ps.samples_per_cycle,
            cycles=ps.cycles,
            mu=ps.mu,
            objective=objective,
            swing_height=ps.swing_height,
            **options,
        )
        for g, n in walks.items()
        for name, (options, objective) in VARIANTS.items()
    }
    res = run_sweep(
        report_point,
        list(points.values()),
        directory=out / DIRECTORY / "attribution",
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="paper-assumptions attribution",
    )
    by_key = dict(zip(res.keys, res.results, strict=True))
    return {
        g: {
            "period": n.T_at_V_Gmax,
            "stride": n.stride[n.best],
            "speed": n.V_Gmax,
            "variants": {
                name: {
                    "feasible": by_key[point_key(points[(g, name)])]["feasible"],
                    "failure": by_key[point_key(points[(g, name)])]["failure"],
                }
                for name in VARIANTS
            },
        }
        for g, n in walks.items()
    }


def judge_paper_mode(
    report: Report,
    mode: PaperMode,
    stability: GaitStability,
    hip_pitch_joints: Sequence[str],
) -> PaperMode:
    """The mode with its five conclusions judged (module docstring).

    Args:
        report: The judged full-model report (its conclusions are compared).
        mode: The computed mode.
        stability: The robot's stability models.
        hip_pitch_joints: The robot's hip pitch joints (names in failure descriptions).
    """
    from quadruped_dyn.analysis.report.conclusions import judge

    as_report = replace(
        report,
        settings=mode.settings,
        max_speed=mode.max_speed,
        energy=mode.energy,
        gait_selection=mode.gait_selection,
        conclusions=(),
    )
    verdicts = judge(as_report, stability, hip_pitch_joints)
    full = {c.id: c.holds for c in report.conclusions}
    judged = tuple(
        PaperConclusion(
            conclusion=c,
            full_model_holds=full.get(c.id, False),
            carried_by=_carried_by(c, full.get(c.id, False), report, mode),
            would_hold_if=None if c.holds else _would_hold_if(c.id, report, mode),
        )
        for c in verdicts
    )
    return replace(mode, conclusions=judged)


# ---- what carries each conclusion ----------------------------------------------------------------


def _speeds(ms: MaxSpeed) -> str:
    """``trot 0.26 m/s at T = 0.6 s, pace ...``: each gait's V_Gmax and its period."""
    return ", ".join(
        f"{g} {n.V_Gmax:.3f} m/s at T = {n.T_at_V_Gmax:g} s" for g, n in ms.numeric.items()
    )


def _limits(ms: MaxSpeed) -> str:
    """What holds each gait's largest stride, over the periods: ``trot: stability x3, ...``."""
    parts = []
    for g, n in ms.numeric.items():
        counts: dict[str, int] = {}
        for lim, fail in zip(n.limited_by, n.failure, strict=True):
            what = lim if lim != "dynamics" else f"dynamics ({fail.split(' by ')[0] or '?'})"
            counts[what] = counts.get(what, 0) + 1
        parts.append(f"{g}: " + ", ".join(f"{k} x{v}" for k, v in counts.items()))
    return "; ".join(parts)


def _attribution_text(mode: PaperMode) -> tuple[str, list[str]]:
    """The attribution in words, and the idealisations that alone make every such walk feasible."""
    parts, alone = [], []
    for name in VARIANTS:
        if (
            name != FULL_MODEL
            and mode.attribution
            and all(a["variants"][name]["feasible"] for a in mode.attribution.values())
        ):
            alone.append(name)
    for g, a in mode.attribution.items():
        cases = ", ".join(
            f"{name}: " + ("feasible" if v["feasible"] else f"infeasible ({v['failure']})")
            for name, v in a["variants"].items()
        )
        parts.append(
            f"{g}'s maximum-speed walk of the mode (T = {a['period']:g} s, S = "
            f"{a['stride']:.3f} m) with each idealisation alone: {cases}"
        )
    return "; ".join(parts), alone


def _speed_lead(mode: PaperMode) -> tuple[float, float]:
    """Pace's V_Gmax lead over trot's [m/s], and trot's bisection resolution [m/s]."""
    ms = mode.max_speed
    b = ms.by_gait
    trot, e = ms.numeric.get(TROT), mode.energy.get(TROT)
    tol = mode.settings.stride_tol
    res = tol / (e.duty_factor * trot.T_at_V_Gmax) if trot is not None and e else math.nan
    return b.get(PACE, math.nan) - b.get(TROT, math.nan), res


def _carried_by(c: Conclusion, full_holds: bool, report: Report, mode: PaperMode) -> str:
    """Which idealisation decides the difference between the full model and the mode."""
    if c.id == 1:
        return (
            "none: conclusion 1 rests on the stability pendulums of sec. 4, which no idealisation "
            "of the mode enters (the same verdict in both)"
        )
    same = c.holds == full_holds
    verdict = f"no difference ({'holds' if c.holds else 'fails'} in both)"
    if c.id == 4:
        if same:
            return verdict
        return (
            f"the {LEAST_SQUARES} and the {SWING_LIMIT} together (not separated): the energy grid "
            "changes with the torque distribution (eq. 26 instead of the Joule weights) and with "
            "the walks the stance legs' limits no longer exclude"
        )
    _, alone = _attribution_text(mode)
    who = (
        f"the {' and the '.join(alone)}: alone it makes every maximum-speed walk of the mode "
        "feasible, each other idealisation alone does not (paper_assumptions.attribution)"
        if alone
        else "no single idealisation: none alone makes every maximum-speed walk of the mode "
        "feasible (paper_assumptions.attribution)"
    )
    head = verdict if same else who
    return (
        f"{head}; V_Gmax full model {_speeds(report.max_speed)}; paper's assumptions "
        f"{_speeds(mode.max_speed)}"
    )


def _would_hold_if(id_: int, report: Report, mode: PaperMode) -> str:
    """The mechanism of a conclusion that fails in the mode, and when it would hold."""
    from quadruped_dyn.analysis.report.conclusions import _trot_cheaper

    ms = mode.max_speed
    if id_ == 1:
        return (
            "the roll amplitude of the pendulums of sec. 4 would have to grow with T; it does for "
            "every input of the report, so this is not reached"
        )
    if id_ == 2:
        return (
            f"the largest strides in the mode are held by {_limits(ms)}; eq. 15's linear law in T "
            "holds only on the periods where the swing leg's torque (eq. 13) holds the stride, "
            "not the stability limit, the sole's centre of pressure or the leg's reach: it would "
            "hold on a grid of such periods (a smaller U_limit/J, or a wider sole where the "
            "centre of pressure binds)"
        )
    if id_ == 3:
        pace_T = report.stability.pace.T_max_eq10
        return (
            f"V_Gmax ({_speeds(ms)}) has no maximum before the grid's longest period for some "
            "gait: its speed grows up to the longest stable period, i.e. the maximum is at "
            f"T_max (eq. 17's point A, type a: S_max = {report.max_speed.S_max:.3f} m < 2l); "
            "it would hold, as point A, on a grid extending past the gait's T_max (pace eq. 10: "
            f"{pace_T:.3f} s; trot T_max(S) of sec. 4.2), where the walk is unstable"
        )
    if id_ == 4:
        return (
            "P needs an interior minimum in T at a given speed: the swing terms (C_sw, C_up of "
            "eq. 23) must outgrow the support term C_sp at short periods within the feasible, "
            "stable grid; it would hold with a grid that reaches the periods where the swing "
            "terms dominate"
        )
    as_report = replace(report, energy=mode.energy)
    wins, total = _trot_cheaper(as_report)
    lead, res = _speed_lead(mode)
    return (
        f"energy: trot has the lower P at {wins}/{total} points where both are feasible and "
        f"stable (needs more than half); speed: pace leads trot by {lead:+.3f} m/s (needs more "
        f"than trot's resolution {res:.3f} m/s), their strides held by {_limits(ms)}; pace "
        "would be the faster where its longer stable periods are not cut by the sole's centre "
        "of pressure or reach, i.e. where the swing leg's torque holds both gaits' strides"
    )


# ---- report.md -----------------------------------------------------------------------------------


def markdown_section(report: Report) -> list[str]:
    """The section of report.md: the idealisations, the conclusions side by side, the evidence."""
    mode = report.paper_mode
    if mode is None:
        return []
    s = mode.settings
    out = [
        "## The conclusions under the paper's assumptions\n",
        "The same full-dynamics pipeline (planned whole-body walks, QP torques, bisections, energy "
        "grid, the same judge) with the paper's idealisations of its own model:\n",
        "| idealisation | paper | what the paper assumes | in this mode |",
        "|---|---|---|---|",
        *(f"| {i.name} | {i.section} | {i.statement} | {i.how} |" for i in IDEALISATIONS),
        "",
        "Kept as in the full model: "
        + "; ".join(f"{i.name} ({i.section}): {i.how}" for i in KEPT)
        + ".\n",
        f"Reduced grid (its own resumable sweep, `{DIRECTORY}/`, {mode.sweep_points} points): "
        f"gaits {', '.join(s.gaits)}; periods {', '.join(f'{T:g}' for T in s.periods)} s; speeds "
        f"{', '.join(f'{V:g}' for V in s.speeds)} m/s (every other speed of the report's); "
        f"{s.samples_per_cycle} samples per cycle (half the report's); bisection tolerance "
        f"{s.stride_tol:g} m.\n",
        "| gait | V_Gmax full model [m/s] (T [s]) | V_Gmax paper's assumptions [m/s] (T [s]) |",
        "|---|---|---|",
    ]
    for g, n in mode.max_speed.numeric.items():
        f = report.max_speed.numeric.get(g)
        full = f"{f.V_Gmax:.3f} ({f.T_at_V_Gmax:g})" if f is not None else "—"
        out.append(f"| {g} | {full} | {n.V_Gmax:.3f} ({n.T_at_V_Gmax:g}) |")
    out.append("")
    if mode.attribution:
        names = list(VARIANTS)
        out += [
            "Each idealisation alone at the mode's maximum-speed walks (the others as in the "
            "full model):\n",
            "| gait | T [s] | S [m] | " + " | ".join(names) + " |",
            "|---|---|---|" + "---|" * len(names),
        ]
        for g, a in mode.attribution.items():
            cells = " | ".join(
                "feasible" if a["variants"][n]["feasible"] else a["variants"][n]["failure"]
                for n in names
            )
            out.append(f"| {g} | {a['period']:g} | {a['stride']:.4f} | {cells} |")
    out += [
        "",
        "| conclusion | full model | paper's assumptions | carried by |",
        "|---|---|---|---|",
    ]

    def verdict(holds: bool) -> str:
        return "holds" if holds else "does not hold"

    for c in mode.conclusions:
        out.append(
            f"| ({c.conclusion.id}) | {verdict(c.full_model_holds)} | "
            f"**{verdict(c.conclusion.holds)}** | {c.carried_by} |"
        )
    out.append("")
    for c in mode.conclusions:
        more = f" Would hold: {c.would_hold_if}." if c.would_hold_if else ""
        out.append(f"{c.conclusion.id}. {c.conclusion.evidence}{more}\n")
    return out

"""Write step of the report: report.md from the typed report, one function per section.

Numbers are shown as report.json holds them: a NaN or an infinity (no value) is a dash
(:func:`_cell`). The paper's inputs are marked **INPUT**, and labelled as assumptions for a robot
other than Collie-2.
"""

from __future__ import annotations

import math

from quadruped_dyn.analysis.criteria.energy_fit import COEFFICIENTS
from quadruped_dyn.analysis.report._format import fmt, speed_key
from quadruped_dyn.analysis.report.figures import FIGURES
from quadruped_dyn.analysis.report.model import Report

__all__ = ["markdown"]


def _cell(x: float | str | None, digits: int = 4) -> str:
    """A value as report.json holds it, in text: non-finite floats are a dash, like None."""
    if isinstance(x, float) and not math.isfinite(x):
        x = None
    return fmt(x, digits)


#: Captions of the figures whose content is fixed by the recipe (units, what is drawn, the
#: paper's values); the data-dependent ones are in ``report.figure_captions``.
CAPTIONS = {
    "pace_phase": "Phase plot of the pace roll pendulum, eq. (8) ξ1'' = a ξ1 − b: roll angle ξ1 "
    "[deg] against its rate dξ1/dt [deg/s]. Line a: the steady walk at T_max of eq. (10); "
    "line b: a start that falls; dotted: the saddle b/a; dashed: ξ1limit, the paper's "
    "experimental input (10°; an assumption for robots other than Collie-2).",
    "trot_T_max": "Trot maximum period T_max [s] against the stride S [cm] of the diagonal "
    "pendulum (sec. 4.2), calibrated on the paper's T_max(S = 0) = 0.8 s (input, square) and "
    "predicted elsewhere (circle at S = 6 cm); triangle: the paper's T_max(6 cm) = 0.6 s "
    "(Collie-2 only; for point feet the cap of eq. 10 is drawn instead).",
    "max_speed": "Maximum speed V_Gmax [m/s] against the period T [s] (sec. 5). Dashed: eq. (15), "
    "U_limit l T/(24 J) of the swing leg alone; dotted: the stride limit S = 2l; dash-dotted: "
    "the stability limits of sec. 4; markers: the full dynamics, the largest stride with every "
    "QP sample within the torque limits, unilateral contact, friction and centre of pressure "
    "(bisection), per gait.",
    "energy": "Energy consumption P = E_e/(V_G T) [J/m] (eq. 22) of the Joule-optimal QP torques "
    "against the speed V_G [m/s], one panel per gait and one curve per period T; open circle: "
    "the period's maximum-speed walk (sec. 7).",
    "gait_selection": "Gait selection (sec. 8.3.3): per speed V_G [m/s] the least P [J/m] of each "
    "gait over its stable periods; star: the chosen gait; dotted: each gait's V_Gmax.",
    "sensitivity": "Sensitivity of the five conclusions: one panel per assumed input over its "
    "plausible range (the others nominal), one row per conclusion; green where its reduced "
    "problem says it holds, red where not; black ticks: the flips (bisected); dots: the scanned "
    "values; dashed: the nominal value.",
}


def _figure(rep: Report, name: str, alt: str) -> list[str]:
    """A figure of report.md with its caption (static, or computed with the figure)."""
    caption = rep.figure_captions.get(name) or CAPTIONS.get(name, "")
    return [f"![{alt}]({FIGURES[name]})\n", f"*{caption}*\n"]


def markdown(report: Report) -> str:
    """The content of report.md.

    Args:
        report: The judged report with its figures (their files are linked by name).
    """
    sections = (
        _header,
        _inputs,
        _robot,
        _stability,
        _max_speed,
        _energy,
        _walk,
        _gait_selection,
        _paper,
        _comparison,
        _simulation,
        _conclusions,
        _paper_mode,
        _sizing,
        _sensitivity,
        _assumptions,
    )
    return "\n".join(line for section in sections for line in section(report)) + "\n"


def _header(rep: Report) -> list[str]:
    """Title, settings, run time and, for another robot than Collie-2, the grid scaling."""
    s = rep.settings
    runtime = f"computed in {rep.run.runtime_s:.0f} s" if rep.run else "run time not recorded"
    out = [
        "# Reproduction of Kimura, Shimoyama and Miura, sec. 4-8, with quadruped_dyn\n",
        f"Robot `{rep.robot.name}`; settings preset `{s.preset}` ({s.samples_per_cycle} samples "
        f"per cycle, {s.cycles} cycle(s), μ = {s.mu}); {runtime}. Every number below is computed "
        "by the engine (Pinocchio models, planned whole-body walks, QP torques), except the "
        "inputs of the next section.\n",
    ]
    if not rep.is_paper_robot:
        sc = rep.grid_scaling
        out.append(
            f"Grid scaled to the robot: l / l_ref = {sc.leg_length:.4f} m / "
            f"{sc.reference_leg_length:g} m = {sc.ratio:.4f} ({sc.rule}): periods "
            f"{', '.join(f'{T:g}' for T in s.periods)} s, speeds "
            f"{', '.join(f'{V:g}' for V in s.speeds)} m/s, swing height {s.swing_height:g} m.\n"
        )
    return out


def _inputs(rep: Report) -> list[str]:
    """The table of the paper's experimental inputs."""
    inp, paper_robot = rep.inputs, rep.is_paper_robot
    assumed = "" if paper_robot else " (the paper's Collie-2 value, assumed for this robot)"
    trot = f"| trot T_max at S = 0 (sec. 4.2) — **INPUT**{assumed} | "
    if rep.stability.trot.defined:
        trot += (
            f"{inp.trot_T_max_at_S0:g} s | calibrates the one tolerance of the trot pendulum; "
            "also the T_max of eq. 14 (the paper's use) |\n"
        )
    else:
        trot += f"n/a | {inp.trot_T_max_at_S0_reason or ''} |\n"
    return [
        "## Inputs (the paper's experimental values)\n"
        if paper_robot
        else "## Inputs (the paper's Collie-2 experimental values, assumed for this robot)\n",
        "| input | value | where it is used |\n|---|---|---|",
        f"| ξ1limit, pace limit angle (sec. 4.3) — **INPUT**{assumed} | "
        f"{inp.xi_limit_deg:g}° | pace T_max by eq. 10 and the exact pendulum |",
        trot,
    ]


def _robot(rep: Report) -> list[str]:
    """The robot's parameters of sec. 5."""
    rb = rep.robot
    reach = "" if rep.is_paper_robot else "maximal sagittal reach, "
    foot = "sole" if rep.is_paper_robot else "foot"
    return [
        "## Robot (Pinocchio)\n",
        f"- leg length l ({reach}hip pitch axis to {foot}) = {rb.leg_length:.4f} m",
        f"- swing-leg inertia J about the hip pitch axis = {rb.swing_inertia:.5f} kg m²",
        f"- U_limit (hip pitch effort) = {rb.torque_limit:.3f} N m; mass = {rb.mass:.3f} kg\n",
    ]


def _stability(rep: Report) -> list[str]:
    """The pace and trot pendulums of sec. 4."""
    p, t = rep.stability.pace, rep.stability.trot
    given = "input" if rep.is_paper_robot else "assumed"
    head = (
        f"Pace pendulum (eq. 8, 45): a = {p.a:.3f} 1/s², b = {p.b:.3f} 1/s², "
        f"b/a = {p.saddle_deg:.2f}°. With ξ1limit = {p.xi_limit_deg:g}° "
    )
    if p.T_max_exact is not None:
        pace = (
            f"{head}({given}): T_max = {p.T_max_eq10:.4f} s by eq. 10, {p.T_max_exact:.4f} s by "
            "the exact steady solution (the a ξ1 term opposes b, so the linearised eq. 10 is "
            "conservative). The stability limit used for pace below is eq. 10.\n"
        )
    else:
        pace = (
            f"{head}(assumed): T_max = {p.T_max_eq10:.4f} s by eq. 10; exact T_max: n/a "
            f"({p.T_max_exact_reason}). The stability limit used for pace below is eq. 10.\n"
        )
    if t.defined:
        trot = (
            f"Trot diagonal pendulum: a = {t.a:.3f} 1/s², CoM height {t.h:.3f} m; tolerance "
            f"calibrated on T_max(S = 0) = {t.T_max_at_S0_input:g} s ({given}) gives a limit "
            f"angle {t.xi_limit_deg:.2f}°, and **predicts** T_max(S = 6 cm) = {t.T_max_S6:.4f} s"
            + (" (paper: 0.6 s).\n" if rep.is_paper_robot else ".\n")
        )
    else:
        trot = (
            f"Trot diagonal pendulum: T_max n/a — {t.reason}. Stability cap of trot used "
            f"below: {t.cap_rule}: T_max = {t.cap_T_max:.4f} s at every stride.\n"
        )
    figures = [
        *_figure(rep, "pace_phase", "pace phase plot"),
        *_figure(rep, "trot_T_max", "trot T_max"),
    ]
    return ["## Stability (sec. 4)\n", pace, trot, *figures]


def _max_speed(rep: Report) -> list[str]:
    """Eq. (14)-(19) and the table of the full-dynamics bisections of sec. 5."""
    ms, an = rep.max_speed, rep.max_speed.analytic
    out = [
        "## Maximum speed (sec. 5)\n",
        f"Analytic (eq. 14-19) with T_max = {ms.T_max_used:g} s: S_max = {ms.S_max:.4f} m, "
        f"V_Gmax = {ms.V_Gmax:.4f} m/s (eq. 17), type {ms.type} (2l = {ms.S_limit:.3f} m), "
        f"eq. 18 period {ms.T_speed_opt:.4f} s. Per gait, eq. 15 capped by stability: pace "
        f"{an.pace:.4f} m/s, trot {an.trot:.4f} m/s (at T = {an.trot_T:.3f} s).\n",
        "Full dynamics (largest stride with every QP sample feasible — torque limits, unilateral, "
        "friction, centre of pressure — and the period stable; bisection):\n",
        "| gait | T [s] | S [m] | V_Gmax [m/s] | eq. 15 [m/s] | limited by | failing condition |",
        "|---|---|---|---|---|---|---|",
    ]
    for g, d in ms.numeric.items():
        for i, T in enumerate(d.periods):
            out.append(
                f"| {g} | {T:g} | {_cell(d.stride[i])} | {_cell(d.speed[i])} | "
                f"{_cell(d.eq15_speed[i])} | {d.limited_by[i]} | {d.failure[i] or ''} |"
            )
    return [*out, "", *_figure(rep, "max_speed", "max speed")]


def _energy(rep: Report) -> list[str]:
    """The fit of eq. (23), E_m/E_e, the constancy check and T_opt of sec. 6-7."""
    out = [
        "## Energy consumption (sec. 6-7)\n",
        "Joule-optimal QP torques (objective eq. 21), E_e per cycle (eq. 21), P = E_e/(V_G T) "
        "(eq. 22); eq. 23 fitted by least squares on relative residuals with coefficients ≥ 0.\n",
        "| gait | C_sw | C_up | C_sp | C_body | R² | rel. RMS | points |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g, e in rep.energy.items():
        coefficients = " | ".join(_cell(e.coefficients[name]) for name in COEFFICIENTS)
        r2, rel_rms = (e.fit.r2, e.fit.rel_rms) if e.fit else (math.nan, math.nan)
        out.append(
            f"| {g} | {coefficients} | {_cell(r2)} | {_cell(rel_rms)} | "
            f"{e.n_feasible}/{e.n_points} |"
        )
    out.append("")
    medians = [e.E_m_over_E_e.median for e in rep.energy.values()]
    medians = [x for x in medians if math.isfinite(x)]
    out.append(
        "Kinetic energy (eq. 20) against Joule loss (eq. 21), sec. 6.1: E_m / E_e over the "
        "feasible grid, median (max): "
        + ", ".join(
            f"{g} {_cell(e.E_m_over_E_e.median, 3)} ({_cell(e.E_m_over_E_e.max, 3)})"
            for g, e in rep.energy.items()
        )
        + (
            " — the Joule loss dominates, as the paper finds for Collie-2 (sec. 6.1).\n"
            if medians and max(medians) < 1.0
            else " — the Joule loss does not dominate everywhere, unlike the paper's finding.\n"
        )
    )
    return [*out, *_constancy(rep), *_t_opt(rep)]


def _constancy(rep: Report) -> list[str]:
    """The constancy of the coefficients of eq. (23) over sub-grids (paper App. D)."""
    out = [
        "Constancy of the coefficients (paper App. D): refit on sub-grids; largest relative "
        "deviation from the full fit, and correlation of the residuals with T and V_G:\n",
        "| gait | C_sw | C_up | C_sp | C_body | corr(res, T) | corr(res, V) |",
        "|---|---|---|---|---|---|---|",
    ]
    for g, e in rep.energy.items():
        if k := e.constancy:
            devs = " | ".join(_cell(k.max_rel_deviation[name], 3) for name in COEFFICIENTS)
            out.append(
                f"| {g} | {devs} | {_cell(k.residual_corr_T, 3)} | {_cell(k.residual_corr_V, 3)} |"
            )
    out.append("")
    for g, e in rep.energy.items():
        if not (k := e.constancy):
            continue
        dev = {c: x for c, x in k.max_rel_deviation.items() if math.isfinite(x)}
        const = [c for c, x in dev.items() if x <= 0.2]
        vary = [c for c, x in dev.items() if x > 0.2]
        out.append(
            f"- {g}: constant within 20 % over the sub-grids: {', '.join(const) or 'none'}; "
            f"varying by more: {', '.join(vary) or 'none'}."
        )
    return [*out, ""]


def _t_opt(rep: Report) -> list[str]:
    """T_opt per speed from the fit and from the grid."""
    out = [
        "T_opt per speed, from dP/dT = 0 of the fit (model) and from the grid (parabolic "
        "refinement; `end` = minimum at the end of the feasible periods):\n",
        "| gait | V_G [m/s] | T_opt model [s] | T_opt grid [s] |\n|---|---|---|---|",
    ]
    for g, e in rep.energy.items():
        for V, x, gr in zip(e.grid.speeds, e.T_opt, e.T_opt_grid, strict=True):
            tag = "" if gr.interior else " (end)"
            shown = tag if math.isfinite(gr.T_opt) and gr.T_opt else ""
            out.append(f"| {g} | {speed_key(V)} | {_cell(x)} | {_cell(gr.T_opt)}{shown} |")
    out += ["", *_t_opt_explanation(rep), *_figure(rep, "energy", "energy")]
    if "energy_period" in rep.figures:
        out += _figure(rep, "energy_period", "energy against period")
    return out


def _walk(rep: Report) -> list[str]:
    """The walk drawn in full: its torques and contact forces against their bounds."""
    if "walk_torques" not in rep.figures:
        return [
            "## One walk in full\n",
            "No walk of the energy grid is feasible and stable: none is drawn.\n",
        ]
    return [
        "## One walk in full\n",
        *_figure(rep, "walk_torques", "joint torques"),
        *_figure(rep, "walk_contact", "contact forces"),
    ]


def _gait_selection(rep: Report) -> list[str]:
    """The gait of least P per speed (sec. 8.3.3)."""
    out = [
        "## Gait selection (sec. 8.3.3)\n",
        "| V_G [m/s] | gait of least P (stable, within limits) | P [J/m] | at T [s] |",
        "|---|---|---|---|",
    ]
    for s in rep.gait_selection:
        if s.gait:
            b = s.by_gait[s.gait]
            out.append(f"| {s.speed:g} | {s.gait} | {_cell(b.P)} | {_cell(b.T)} |")
        else:
            out.append(f"| {s.speed:g} | none | — | — |")
    return [*out, "", *_figure(rep, "gait_selection", "gait selection")]


def _paper(rep: Report) -> list[str]:
    """The paper's numbers beside the engine's (Collie-2 only)."""
    out = ["## The paper's numbers and the engine's\n"]
    if rep.paper_comparison:
        out.append("| quantity | paper | engine | rel. diff | note |\n|---|---|---|---|---|")
        for r in rep.paper_comparison:
            out.append(
                f"| {r.quantity} | {_cell(r.paper)} | {_cell(r.engine)} | "
                f"{_cell(r.rel_diff, 3)} | {r.note} |"
            )
    else:
        out.append(f"n/a: {rep.paper_comparison_reason or ''}.")
    return [*out, ""]


def _comparison(rep: Report) -> list[str]:
    """The cross-robot comparison table."""
    c = rep.comparison
    if not c.rows:
        return ["## Comparison across robots\n", f"n/a: {c.reason}.\n"]
    recipe = "quick" if c.quick else "full"
    return [
        "## Comparison across robots\n",
        f"Robots: {', '.join(c.robots)} ({recipe} recipe). {c.recipe}.\n",
        f"{c.table}\n",
    ]


def _simulation(rep: Report) -> list[str]:
    """The MuJoCo runs of the key walks (:mod:`.simulation`)."""
    from quadruped_dyn.analysis.report.simulation import summary_lines

    return summary_lines(rep.simulation, rep.settings.gaits)


def _conclusions(rep: Report) -> list[str]:
    """The five conclusions with their verdicts and evidence."""
    return [
        "## The five conclusions of the abstract\n",
        *(
            f"{c.id}. *{c.statement}* — **{'holds' if c.holds else 'does not hold'}** "
            f"for this model. {c.evidence}"
            + (f" **Mechanism:** {c.mechanism}." if c.mechanism else "")
            + (f" **Would hold if:** {c.would_hold_if}." if c.would_hold_if else "")
            + "\n"
            for c in rep.conclusions
        ),
    ]


def _paper_mode(rep: Report) -> list[str]:
    """The conclusions under the paper's assumptions (:mod:`.paper_mode`)."""
    from quadruped_dyn.analysis.report.paper_mode import markdown_section

    return markdown_section(rep)


def _sizing(rep: Report) -> list[str]:
    """The actuator sizing of the key walks (:mod:`.sizing`)."""
    from quadruped_dyn.analysis.report.sizing import markdown_section

    return markdown_section(rep)


def _sensitivity(rep: Report) -> list[str]:
    """The sensitivity of the conclusions to the assumed inputs, with its figure."""
    if rep.sensitivity is None:
        return []
    from quadruped_dyn.analysis.report.sensitivity import markdown_section

    full = tuple(c.holds for c in rep.conclusions)
    figure = _figure(rep, "sensitivity", "sensitivity") if "sensitivity" in rep.figures else []
    return [*markdown_section(rep.sensitivity, full), *figure]


def _t_opt_explanation(rep: Report) -> list[str]:
    """Why trot's fitted T_opt is not the paper's: the terms of dP/dT, the coefficients needed."""
    ex = rep.t_opt_explanation
    if ex is None:
        return []
    head = f"**Why {ex.gait}'s T_opt is not the paper's {ex.target_T:g} s** ({ex.target_source}). "
    if ex.reason is not None:
        return [head + ex.reason + ".\n"]
    behind = ""
    if ex.decisive is not None and rep.assumptions:
        from quadruped_dyn.analysis.report.assumptions import TERM_GROUPS

        groups = TERM_GROUPS[ex.decisive]
        n = {g: sum(a.influence == g for a in rep.assumptions) for g in groups}
        behind = (
            f" The assumptions that enter {ex.decisive} (a qualitative mapping; their "
            "quantitative influence is the sensitivity analysis, not yet computed): the ledger's "
            + ", ".join(f"`{g}` ({k})" for g, k in n.items() if k)
            + " entries (section Assumptions)."
        )
    out = [
        head + ex.summary + behind + "\n",
        "| V_G [m/s] | T_opt [s] | dP/dT terms at T_opt: C_sw, C_up, C_sp [J/(m s)] | "
        f"at {ex.target_T:g} s | {ex.target_T:g} s would need (factor, others held): "
        "C_sw, C_up, C_sp |",
        "|---|---|---|---|---|",
    ]
    for r in ex.by_speed:
        terms = [
            ", ".join(_cell(x, 3) for x in d.terms.values()) for d in (r.at_T_opt, r.at_target)
        ]
        need = ", ".join(
            f"×{_cell(c.factor, 3)}" if c.attainable else f"{_cell(c.required, 3)} (< 0)"
            for c in r.required.values()
        )
        out.append(
            f"| {speed_key(r.speed)} | {_cell(r.T_opt)} | {terms[0]} | {terms[1]} | {need} |"
        )
    return [*out, ""]


def _assumptions(rep: Report) -> list[str]:
    """The assumptions ledger: every value not in the paper, its source and what it can move."""
    if not rep.assumptions:
        return []
    out = [
        "## Assumptions (values the report uses that are not in the paper)\n",
        f"Conclusions column: {rep.assumptions_note or ''}.\n",
        "| name | value | unit | kind | source | conclusions | how |",
        "|---|---|---|---|---|---|---|",
    ]
    for a in rep.assumptions:
        value = (
            ", ".join(_cell(x) for x in a.value) if isinstance(a.value, tuple) else _cell(a.value)
        )
        which = ", ".join(f"({i})" for i in a.conclusions) or "none"
        out.append(
            f"| `{a.name}` | {value} | {a.unit} | {a.kind} | {a.source} | {which} | "
            f"`{a.influence}` |"
        )
    out += ["", "How each group of the last column acts:\n"]
    out += [f"- `{g}`: {how}" for g, how in rep.assumptions_influence.items()]
    return [*out, ""]

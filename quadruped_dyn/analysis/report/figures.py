"""Draw step of the report: the PNG figures of report.md, from the typed results.

* ``energy_P_vs_speed.png``: P (eq. 22) against :math:`V_G` per gait, one curve per period,
  with each period's maximum-speed walk (sec. 7);
* ``max_speed_vs_period.png``: :math:`V_{Gmax}` against T from the full dynamics, with eq. (15),
  the stride limit 2l and the stability limits (sec. 5);
* ``pace_phase_plot.png``: the pace roll pendulum's phase plot, eq. (8), lines a and b of
  sec. 4.3;
* ``trot_T_max_vs_stride.png``: trot :math:`T_{max}` against the stride (sec. 4.2);
* ``gait_selection.png``: the least P per speed of each gait and the chosen gait (sec. 8.3.3);
* ``energy_P_vs_period.png``: P against T at fixed speed with eq. (23) fitted and
  :math:`T_{opt}` marked, the paper's trot :math:`T_{opt}` = 0.8 s drawn for Collie-2 (sec. 7,
  :mod:`quadruped_dyn.analysis.energy_figure`);
* ``walk_torques.png`` and ``walk_contact.png``: one actual walk, the most economical feasible and
  stable walk of the energy grid (:func:`showcase_walk`): joint torques against time with their
  limits, and floor forces and centre of pressure against their bounds (:mod:`quadruped_dyn.plots`);
* ``sensitivity.png``: per assumed input, where along its range each conclusion holds
  (:func:`.sensitivity.plot_sensitivity`), when the sensitivity is computed.

Each figure is a matplotlib :class:`~matplotlib.figure.Figure` (no pyplot state) in a layout fixed
in inches (:func:`quadruped_dyn.plots.grid_figure`, no layout engine), drawn once by matplotlib's
Agg renderer as it is saved; the files carry no software metadata, so the same results give the
same bytes.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadruped_dyn.analysis.criteria.stability import GaitStability
from quadruped_dyn.analysis.report.model import Report
from quadruped_dyn.analysis.report.paper import PAPER_VALUES
from quadruped_dyn.analysis.report.settings import CRAWL, PACE, TROT

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "ASSEMBLED",
    "FIGURES",
    "GAIT_COLORS",
    "ShowcaseWalk",
    "draw",
    "LATE",
    "draw_apart",
    "merge_drawn",
    "showcase_walk",
]

GAIT_COLORS: dict[str, str] = defaultdict(
    lambda: "tab:purple", {TROT: "tab:blue", PACE: "tab:red", CRAWL: "tab:green"}
)
"""Colour of each gait in every figure (a gait beyond the paper's three: purple)."""

_DPI = 110
"""Resolution [dots per inch] of the report's own figures (the walk's and energy-vs-period's:
:data:`quadruped_dyn.plots.DPI`)."""

FIGURES = {
    "energy": "energy_P_vs_speed.png",
    "max_speed": "max_speed_vs_period.png",
    "pace_phase": "pace_phase_plot.png",
    "trot_T_max": "trot_T_max_vs_stride.png",
    "gait_selection": "gait_selection.png",
    "energy_period": "energy_P_vs_period.png",
    "walk_torques": "walk_torques.png",
    "walk_contact": "walk_contact.png",
    "sensitivity": "sensitivity.png",
}
"""Figure name (report.json ``figures`` key) -> PNG file name in the report directory."""


@dataclass(frozen=True)
class ShowcaseWalk:
    r"""The walk the report draws in full: the energy grid's most economical valid walk.

    Attributes:
        gait: Gait name.
        period: Period T [s].
        speed: Speed :math:`V_G` [m/s].
        stride: Stride :math:`S = V_G \alpha T` [m].
        P: Its energy per distance (eq. 22) [J/m].
    """

    gait: str
    period: float
    speed: float
    stride: float
    P: float


def showcase_walk(report: Report) -> ShowcaseWalk | None:
    """The feasible and stable walk of least P over every gait's energy grid (None if none).

    A function of the report's results alone, so report.md names the same walk when it is
    rewritten from report.json.
    """
    best: ShowcaseWalk | None = None
    for g, e in report.energy.items():
        grid = e.grid
        TT, VV = grid.mesh
        valid = grid.ok & grid.stable
        for i, j in zip(*np.nonzero(valid), strict=True):
            T, V, P = float(TT[i, j]), float(VV[i, j]), float(grid.P[i, j])
            if best is None or P < best.P:
                best = ShowcaseWalk(g, T, V, V * e.duty_factor * T, P)
    return best


ASSEMBLED = (
    "energy",
    "max_speed",
    "pace_phase",
    "trot_T_max",
    "gait_selection",
    "energy_period",
    "walk_torques",
    "walk_contact",
)
"""The figures drawn from the assembled report alone (all but the sensitivity's): the report
draws them in a worker while its later sweeps run (:func:`draw_apart`)."""

LATE = ("sensitivity",)
"""The figures that need an explanation step's result: the report draws each in a worker as
soon as its step ends, while the other steps run (:func:`draw_apart`)."""

_ORDER = (*ASSEMBLED[:5], "sensitivity", *ASSEMBLED[5:])
"""The order of report.json's ``figures`` (the report's own figures, then the walk's)."""


def draw(
    out: Path,
    report: Report,
    stability: GaitStability,
    names: Sequence[str] | None = None,
) -> tuple[dict[str, str], dict[str, str]]:
    """Write the figures into ``out``, each file atomically, in this process.

    Every figure is a :class:`~matplotlib.figure.Figure` with a layout fixed in inches
    (:func:`quadruped_dyn.plots.grid_figure`), no pyplot state and no layout engine, so each is
    drawn once, at its save. The showcase walk (:func:`showcase_walk`) is replanned once for its
    two figures.

    Args:
        out: The report directory.
        report: The computed report.
        stability: The robot's stability models (sec. 4), for the pendulum curves.
        names: The figures to draw (default all of :data:`FIGURES` the report has data for).

    Returns:
        Figure name -> PNG file name (:data:`FIGURES`), report.json's ``figures``; and figure
        name -> caption for the figures whose caption depends on their data
        (``figure_captions``).
    """
    from quadruped_dyn.analysis.energy_figure import EnergyGrid, plot_energy_vs_period
    from quadruped_dyn.plots import save_png

    wanted = set(FIGURES if names is None else names)
    painters = {
        "energy": lambda: _energy(report),
        "max_speed": lambda: _max_speed(report, stability),
        "pace_phase": lambda: _pace_phase(report, stability),
        "trot_T_max": lambda: _trot_T_max(report, stability),
        "gait_selection": lambda: _gait_selection(report),
    }
    if report.sensitivity is not None:
        from quadruped_dyn.analysis.report.sensitivity import plot_sensitivity

        sens = report.sensitivity
        painters["sensitivity"] = lambda: plot_sensitivity(sens)
    files = {}
    for name, paint in painters.items():
        if name in wanted:
            save_png(paint(), out / FIGURES[name], dpi=_DPI)
            files[name] = FIGURES[name]
    captions = {}
    if "energy_period" in wanted:
        grids = [EnergyGrid.from_report(g, e.to_json()) for g, e in report.energy.items()]
        paper = (
            {TROT: PAPER_VALUES.T_opt_trot}
            if report.is_paper_robot and TROT in report.energy
            else None
        )
        path = out / FIGURES["energy_period"]
        captions["energy_period"] = plot_energy_vs_period(grids, path, paper_T_opt=paper).caption
    walk = showcase_walk(report)
    if walk is not None and {"walk_torques", "walk_contact"} & wanted:
        captions.update(_walk_figures(out, walk, report.settings))
    for name in captions:
        files[name] = FIGURES[name]
    return files, captions


def draw_apart(
    out: Path, report: Report, names: Sequence[str]
) -> tuple[dict[str, str], dict[str, str]]:
    """:func:`draw` of some figures, the stability models rebuilt here.

    A top-level function of picklable arguments, for a worker process; the models are those of
    the report's compute step (:func:`~.compute.report_stability`, the same numbers).

    Args:
        out: The report directory.
        report: The report with the figures' data: as assembled (its sweep's criteria) for
            :data:`ASSEMBLED`, with the sensitivity's fields for :data:`LATE`.
        names: The figures to draw.
    """
    from quadruped_dyn.analysis.report.compute import report_stability

    return draw(out, report, report_stability(report.settings), names)


def merge_drawn(
    *parts: tuple[dict[str, str], dict[str, str]],
) -> tuple[dict[str, str], dict[str, str]]:
    """The files and captions of figures drawn apart, in :func:`draw`'s order of all of them."""
    files = {k: v for part in parts for k, v in part[0].items()}
    captions = {k: v for part in parts for k, v in part[1].items()}
    return (
        {k: files[k] for k in _ORDER if k in files},
        {k: captions[k] for k in _ORDER if k in captions},
    )


def _walk_figures(out: Path, walk: ShowcaseWalk, settings: Any) -> dict[str, str]:
    """The showcase walk replanned as in the sweep, its torque and contact figures drawn.

    Returns:
        ``walk_torques`` and ``walk_contact`` -> caption.
    """
    from quadruped_dyn.analysis.sweep import cached_robot, evaluate_walk, walk_params
    from quadruped_dyn.plots import plot_contact, plot_torques

    st = settings
    params = walk_params(
        robot=st.robot,
        gait=walk.gait,
        period=walk.period,
        stride=walk.stride,
        samples_per_cycle=st.samples_per_cycle,
        cycles=st.cycles,
        mu=st.mu,
        objective="joule",
        swing_height=st.swing_height,
    )
    trajectory = evaluate_walk(params).trajectory
    robot = cached_robot(st.robot)
    what = (
        f"The walk drawn: {walk.gait}, T = {walk.period:g} s, V_G = {walk.speed:g} m/s "
        f"(S = {walk.stride:.4g} m), the feasible and stable walk of least P "
        f"({walk.P:.4g} J/m) of the energy grid, Joule-optimal QP torques. "
    )
    return {
        name: what + plot(trajectory, robot, out / FIGURES[name]).caption
        for name, plot in (("walk_torques", plot_torques), ("walk_contact", plot_contact))
    }


def _single(size: tuple[float, float], left: float, title: str) -> tuple[Figure, Axes]:
    """A one-panel figure of the report in a fixed layout and its panel, titled.

    Args:
        size: Figure (width, height) [inches].
        left: Room for the y tick labels and label [inches].
        title: The panel's title.
    """
    from quadruped_dyn.plots import Margins, grid_figure, panel_title

    fig, axes = grid_figure(size, 1, 1, Margins(left=left, right=0.15, top=0.4, bottom=0.6))
    panel_title(axes[0, 0], title)
    return fig, axes[0, 0]


def _energy(report: Report) -> Figure:
    """P against V_G per gait, one curve per period, open circle: the period's maximum speed."""
    from matplotlib import colormaps

    from quadruped_dyn.plots import Margins, grid_figure, panel_title

    gaits = list(report.energy)
    fig, axes = grid_figure(
        (5.0 * len(gaits), 4.0),
        1,
        len(gaits),
        Margins(left=0.95, right=0.25, top=0.7, bottom=0.6, wspace=0.95),
        sharex=False,
    )
    cmap = colormaps["viridis"]
    for ax, g in zip(axes[0], gaits, strict=True):
        e, num = report.energy[g], report.max_speed.numeric[g]
        grid = e.grid
        n = len(grid.periods)
        for i, T in enumerate(grid.periods):
            c = cmap(i / max(1, n - 1))
            m = grid.feasible[i] & np.isfinite(grid.P[i]) & grid.stable[i]
            V, P = list(grid.speeds[m]), list(grid.P[i][m])
            vmax, pmax = num.speed[i], num.P_at_max[i]
            if vmax and pmax is not None and math.isfinite(pmax) and vmax > 0:
                V.append(vmax)
                P.append(pmax)
                ax.plot([vmax], [pmax], "o", color=c, mfc="white")
            if V:
                order = np.argsort(V, kind="stable")
                ax.plot(
                    np.array(V)[order],
                    np.array(P)[order],
                    "-",
                    marker=".",
                    color=c,
                    label=f"T = {T:g} s",
                )
        panel_title(ax, f"{g} (α = {e.duty_factor:g})")
        ax.set_xlabel("V_G [m/s]")
        ax.set_ylabel("P [J/m]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no feasible, stable walk", transform=ax.transAxes, ha="center")
    fig.suptitle("Energy consumption P (eq. 22); open circle: maximum speed of the period")
    return fig


def _max_speed(report: Report, stab: GaitStability) -> Figure:
    """V_Gmax against T: full dynamics, eq. (15), the stride limit and the stability limits."""
    from planners.swing import speed_limit_torque

    rb = report.robot
    J, l, U = rb.swing_inertia, rb.leg_length, rb.torque_limit  # noqa: E741 (paper's symbols)
    numeric = report.max_speed.numeric
    periods = next(iter(numeric.values())).periods
    Tl = np.linspace(0.2, max(periods) * 1.05, 200)
    fig, ax = _single((6.5, 4.5), 0.8, "Maximum speed versus period (sec. 5)")
    ax.plot(Tl, speed_limit_torque(U, J, l, Tl), "k--", label="eq. 15: U_limit l T / (24 J)")
    ax.plot(Tl, 4 * l / Tl, "k:", label="stride limit S = 2l: V = 4l/T")
    if stab.trot is not None:
        trot_stable = [2 * max(stab.trot.max_stable_stride(T), 0) / T for T in Tl]
        ax.plot(
            Tl,
            trot_stable,
            color=GAIT_COLORS[TROT],
            ls="-.",
            lw=1,
            label="trot stability: 2 S_stable(T)/T",
        )
    else:
        ax.axvline(
            stab.trot_T_max_at_S0,
            color=GAIT_COLORS[TROT],
            ls=(0, (1, 4)),
            lw=2,
            label="trot cap (point feet: pace T_max)",
        )
    ax.axvline(
        stab.pace.T_max_eq10, color=GAIT_COLORS[PACE], ls="-.", lw=1, label="pace T_max (eq. 10)"
    )
    for g, num in numeric.items():
        ax.plot(periods, num.speed, "o-", color=GAIT_COLORS[g], label=f"{g}: full dynamics")
    ax.set_ylim(0, 1.3 * max(max(num.speed) for num in numeric.values()) + 0.05)
    ax.set_xlabel("T [s]")
    ax.set_ylabel("V_Gmax [m/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _pace_phase(report: Report, stab: GaitStability) -> Figure:
    """Phase plot of eq. (8): line a (steady walk at T_max) and line b (a fall)."""
    pend = stab.pace.pendulum
    line_a, line_b = pend.phase_lines(stab.pace.T_max_eq10)
    fig, ax = _single((6.0, 4.5), 0.85, "Pace roll pendulum, eq. 8: ξ1'' = a ξ1 − b")
    ax.plot(
        np.degrees(line_a.xi1),
        np.degrees(line_a.xi1_dot),
        "b-",
        label=f"line a: steady walk, T = {stab.pace.T_max_eq10:.3f} s",
    )
    ax.plot(
        np.degrees(line_b.xi1),
        np.degrees(line_b.xi1_dot),
        "r-",
        label="line b: falls (1.1 × separatrix rate)",
    )
    ax.axvline(math.degrees(pend.saddle), color="k", ls=":", label="b/a (saddle)")
    ax.axvline(
        report.settings.xi_limit_deg,
        color="g",
        ls="--",
        label="ξ1limit (input)" if report.is_paper_robot else "ξ1limit (assumed)",
    )
    ax.set_xlabel("ξ1 [deg]")
    ax.set_ylabel("dξ1/dt [deg/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _trot_T_max(report: Report, stab: GaitStability) -> Figure:
    """Trot T_max against the stride, or the point-feet cap."""
    trot = report.stability.trot
    settings = report.settings
    fig, ax = _single((6.0, 4.5), 0.8, "Trot maximum period versus stride (sec. 4.2)")
    if stab.trot is not None:
        assert trot.curve_T_max is not None  # the pendulum's curve, computed for soles
        stride = np.array(trot.curve_stride)
        ax.plot(100 * stride, trot.curve_T_max, "b-", label="diagonal pendulum")
        ax.plot([0], [settings.trot_T_max_at_S0], "ks", mfc="white", label="paper, S = 0 (input)")
        if report.is_paper_robot:
            ax.plot([6], [PAPER_VALUES.trot_T_max_S6], "k^", label="paper, S = 6 cm")
        ax.plot([6], [stab.trot.T_max(0.06)], "bo", label="prediction, S = 6 cm")
    else:
        S_top = 100 * settings.stride_search_max
        ax.plot(
            [0, S_top],
            [stab.trot_T_max_at_S0] * 2,
            "b--",
            label="cap used: pace T_max, eq. 10 (assumed rule)",
        )
        ax.text(
            0.5,
            0.35,
            "diagonal pendulum not defined for point feet\n(its tolerance is the sole width)",
            transform=ax.transAxes,
            ha="center",
            fontsize=9,
        )
        ax.set_ylim(0, 1.3 * stab.trot_T_max_at_S0)
    ax.set_xlabel("S [cm]")
    ax.set_ylabel("T_max [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _gait_selection(report: Report) -> Figure:
    """Least P per speed of each gait over its stable periods; ★ the chosen gait."""
    fig, ax = _single(
        (6.5, 4.5), 0.95, "Gait selection (sec. 8.3.3): ★ = chosen gait; dotted: V_Gmax"
    )
    selection = report.gait_selection
    for g in report.energy:
        pts = [(s.speed, s.by_gait[g].P) for s in selection if g in s.by_gait]
        if pts:
            ax.plot(
                *zip(*pts, strict=True),
                "o-",
                color=GAIT_COLORS[g],
                alpha=0.6,
                label=f"{g}: least P over stable periods",
            )
    for s in selection:
        if s.gait:
            ax.plot([s.speed], [s.by_gait[s.gait].P], "*", ms=14, color=GAIT_COLORS[s.gait])
    for g, v in report.max_speed.by_gait.items():
        ax.axvline(v, color=GAIT_COLORS[g], ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("V_G [m/s]")
    ax.set_ylabel("P [J/m]")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return fig

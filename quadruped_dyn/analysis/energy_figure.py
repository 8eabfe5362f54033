r"""Energy consumption against the period at fixed speed, with eq. (23) fitted and T_opt marked.

The paper's sec. 6.2.1 result: at a given speed :math:`V_G` the energy consumption
:math:`P = E_e/(V_G T)` [J/m] (eq. 22) of a gait has a minimum in the period T, at the root
:math:`T_{opt}` of :math:`dP/dT = 0` of the four-term model

.. math:: P = C_{sw}\frac{V_G}{T^2} + C_{up}\frac{1}{V_G T^4} + C_{sp}\,T^2 V_G
          + \frac{C_{body}}{V_G}                                                 \qquad (23)

(:mod:`quadruped_dyn.analysis.criteria.energy_fit`); the paper finds :math:`T_{opt} = 0.8` s for
trot (sec. 8.2.3: the experiment coincides with the calculation).

:func:`plot_energy_vs_period` draws, for each gait a panel and for each speed a colour, the
computed P against T (the report's energy grid, :class:`EnergyGrid`), the fitted eq. (23) at that
speed, the model's :math:`T_{opt}` (:func:`~.criteria.energy_fit.t_opt_model`) and, where given,
the paper's value. The fit is the report's: eq. (23) by relative least squares with coefficients
:math:`\ge 0` over every feasible point of the gait's grid (stable or not), with at least 4 points.

P is drawn, not :math:`E_e`: at a fixed speed :math:`E_e = P V_G T` has another minimiser, and the
paper's :math:`T_{opt}` is the one of P.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from quadruped_dyn.analysis.criteria.energy_fit import EnergyFit, fit_energy_model, t_opt_model
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.plots import (
    Margins,
    WalkFigure,
    check_png_path,
    grid_figure,
    panel_title,
    save_png,
)

__all__ = ["EnergyGrid", "energy_period_figure", "plot_energy_vs_period"]

#: How far beyond the feasible periods of a speed its curve is drawn to show its T_opt (factor
#: on each end); a T_opt further away is named in the caption instead.
T_OPT_MARGIN = 1.5


@dataclass(frozen=True, eq=False)
class EnergyGrid:
    """The computed energy consumption of one gait over periods × speeds (the report's grid).

    Attributes:
        gait: Gait name.
        periods: Periods T [s], shape (nT,), > 0, increasing.
        speeds: Speeds V_G [m/s], shape (nV,), > 0, increasing.
        P: Energy consumption (eq. 22) [J/m], shape (nT, nV); NaN where not feasible.
        feasible: Walk within every contact condition and torque limit, shape (nT, nV) bool.
        stable: Within the stability limit of sec. 4, shape (nT, nV) bool, or None (not known).
    """

    gait: str
    periods: NDArray[np.float64]
    speeds: NDArray[np.float64]
    P: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    stable: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        for name in ("periods", "speeds"):
            x = np.asarray(getattr(self, name), dtype=float)
            if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)) or np.any(x <= 0):
                raise InvalidInput(name, f"{self.gait}: need a non-empty 1-d array of values > 0")
            if x.size > 1 and np.any(np.diff(x) <= 0):
                raise InvalidInput(name, f"{self.gait}: must be strictly increasing")
            object.__setattr__(self, name, x)
        shape = (self.periods.size, self.speeds.size)
        P = np.asarray(self.P, dtype=float)
        feasible = np.asarray(self.feasible)
        if P.shape != shape or feasible.shape != shape or feasible.dtype != bool:
            raise InvalidInput(
                "P, feasible",
                f"{self.gait}: shapes {P.shape}, {feasible.shape} ({feasible.dtype}); expected "
                f"{shape} (periods × speeds), feasible bool",
            )
        ok = feasible & np.isfinite(P)
        if np.any(P[ok] <= 0):
            raise InvalidInput("P", f"{self.gait}: energy consumptions must be > 0 [J/m]")
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "feasible", feasible)
        if self.stable is not None:
            stable = np.asarray(self.stable)
            if stable.shape != shape or stable.dtype != bool:
                raise InvalidInput("stable", f"{self.gait}: expected a bool array of {shape}")
            object.__setattr__(self, "stable", stable)

    @classmethod
    def from_report(cls, gait: str, entry: Mapping) -> EnergyGrid:
        """The grid of one gait from ``report.json``'s ``energy[gait]`` (docs/report-json.md).

        Args:
            gait: The gait name.
            entry: ``report["energy"][gait]``, with its ``grid`` (``periods``, ``speeds``, ``P``
                with null for NaN, ``feasible``, ``stable``).

        Raises:
            InvalidInput: No ``grid`` or a malformed one.
        """
        grid = entry.get("grid") if isinstance(entry, Mapping) else None
        if not isinstance(grid, Mapping) or not {"periods", "speeds", "P", "feasible"} <= set(grid):
            raise InvalidInput("entry", f"{gait}: a report energy entry with a grid is needed")
        P = [[math.nan if x is None else x for x in row] for row in grid["P"]]
        stable = grid.get("stable")
        return cls(
            gait=gait,
            periods=np.array(grid["periods"], dtype=float),
            speeds=np.array(grid["speeds"], dtype=float),
            P=np.array(P, dtype=float),
            feasible=np.array(grid["feasible"], dtype=bool),
            stable=None if stable is None else np.array(stable, dtype=bool),
        )

    @property
    def usable(self) -> NDArray[np.bool_]:
        """Feasible points with a finite P, the points fitted, shape (nT, nV)."""
        return self.feasible & np.isfinite(self.P)

    def fit(self) -> EnergyFit | None:
        """Eq. (23) fitted on the usable points as the report does, or None with fewer than 4."""
        ok = self.usable
        if ok.sum() < 4:
            return None
        TT, VV = np.meshgrid(self.periods, self.speeds, indexing="ij")
        return fit_energy_model(VV[ok], TT[ok], self.P[ok])


def _speed_colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(0.85 * j / max(1, n - 1)) for j in range(n)]


def energy_period_figure(
    grids: Sequence[EnergyGrid], *, paper_T_opt: Mapping[str, float] | None = None
) -> tuple[Figure, str]:
    """The figure of P against T per gait and speed (module docstring) and its caption; not saved.

    Kept in one piece: one figure drawn panel by panel; the rest is the checks of the inputs and the
    caption text, which say what the panels show.

    Args:
        grids: One grid per gait (a panel each, in this order).
        paper_T_opt: The paper's T_opt [s] by gait, drawn as a vertical line (e.g.
            ``{"trot": 0.8}``); None or empty for none.

    Returns:
        ``(figure, caption)``. Curves by ``gid``: ``"P:<gait>:<V>"`` (the computed points, stable
        and unstable together, in period order), ``"fit:<gait>:<V>"``, ``"T_opt:<gait>:<V>"``
        (one point) and ``"paper_T_opt:<gait>"``, with ``<V>`` the speed formatted ``:g``.

    Raises:
        InvalidInput: No grid, a non-grid, a gait twice, or a bad paper value.
    """
    grids = list(grids)
    if not grids or not all(isinstance(g, EnergyGrid) for g in grids):
        raise InvalidInput("grids", "need one or more EnergyGrid (one per gait)")
    names = [g.gait for g in grids]
    if len(set(names)) != len(names):
        raise InvalidInput("grids", f"a gait appears twice in {names}")
    paper = dict(paper_T_opt or {})
    for gait, T in paper.items():
        if gait not in names or not (math.isfinite(T) and T > 0):
            raise InvalidInput("paper_T_opt", f"{gait}: {T!r}; need a gait of the grids, T > 0 [s]")
    fig, grid_axes = grid_figure(
        (5.0 * len(grids), 4.4),
        1,
        len(grids),
        Margins(left=1.0, right=0.15, top=0.6, bottom=0.5, wspace=1.05),
        sharex=False,
    )
    axes = grid_axes[0]
    no_minimum: list[str] = []
    for ax, grid in zip(axes, grids, strict=True):
        fit = grid.fit()
        colors = _speed_colors(grid.speeds.size)
        ok = grid.usable
        for j, V in enumerate(grid.speeds):
            if not ok[:, j].any():
                continue
            c = colors[j]
            T_ok, P_ok = grid.periods[ok[:, j]], grid.P[ok[:, j], j]
            ax.plot(
                T_ok, P_ok, "o", color=c, ms=5, gid=f"P:{grid.gait}:{V:g}", label=f"V_G = {V:g} m/s"
            )
            if grid.stable is not None:
                bad = ok[:, j] & ~grid.stable[:, j]
                if bad.any():  # beyond the stability limit: white centre
                    ax.plot(grid.periods[bad], grid.P[bad, j], "o", color="white", ms=2.5)
            if fit is None:
                continue
            t_opt = t_opt_model(fit, float(V))
            lo, hi = float(T_ok[0]), float(T_ok[-1])  # the feasible periods at this speed
            drawn = math.isfinite(t_opt) and lo / T_OPT_MARGIN <= t_opt <= hi * T_OPT_MARGIN
            if drawn:
                lo, hi = min(lo, t_opt), max(hi, t_opt)
            else:
                no_minimum.append(f"{grid.gait} at {V:g} m/s")
            Tl = np.linspace(lo, hi, 200)
            ax.plot(Tl, fit.predict(V, Tl), "-", color=c, lw=1, gid=f"fit:{grid.gait}:{V:g}")
            if drawn:
                P_opt = float(fit.predict(V, t_opt)[0])
                ax.plot(
                    [t_opt],
                    [P_opt],
                    "*",
                    color=c,
                    ms=12,
                    mec="black",
                    mew=0.6,
                    gid=f"T_opt:{grid.gait}:{V:g}",
                )
        if grid.gait in paper:
            T_p = float(paper[grid.gait])
            ax.axvline(
                T_p,
                color="black",
                ls="-.",
                lw=1.2,
                gid=f"paper_T_opt:{grid.gait}",
                label=f"paper T_opt = {T_p:g} s",
            )
        fit_txt = f", eq. 23 R² = {fit.r2:.4f}" if fit is not None else ", no fit (< 4 points)"
        panel_title(ax, f"{grid.gait}{fit_txt}", fontsize=10)
        ax.set_xlabel("period T [s]")
        ax.set_ylabel("P [J/m] (eq. 22)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no feasible walk", transform=ax.transAxes, ha="center")
    fig.suptitle("Energy consumption against the period at fixed speed; ★ T_opt of eq. 23")
    unstable = (
        ", white centre: beyond the stability limit of sec. 4"
        if any(g.stable is not None for g in grids)
        else ""
    )
    caption = (
        "Energy consumption P = E_e/(V_G T) [J/m] (eq. 22, Joule loss of eq. 21) against the "
        "period T [s] at fixed speed V_G, one panel per gait, one colour per speed. Dots: the "
        f"computed walks within every contact condition and torque limit{unstable}; lines: "
        "eq. 23 fitted on each gait's feasible grid (relative least squares, coefficients ≥ 0); "
        "stars: T_opt, the root of dP/dT = 0 of the fit at that speed."
    )
    if paper:
        values = ", ".join(f"T_opt = {T:g} s for {g}" for g, T in paper.items())
        caption += f" Dash-dotted: the paper's value {values} (sec. 8.2.3, Collie-2)."
    if no_minimum:
        caption += (
            " No T_opt within the drawn periods (the fit has no minimum in T, or it lies beyond "
            f"{T_OPT_MARGIN:g}× the feasible periods) for: {', '.join(no_minimum)}."
        )
    return fig, caption


def plot_energy_vs_period(
    grids: Sequence[EnergyGrid],
    path: str | Path,
    *,
    paper_T_opt: Mapping[str, float] | None = None,
) -> WalkFigure:
    """Draw :func:`energy_period_figure` into a PNG file.

    Args:
        grids: One grid per gait.
        path: The ``.png`` file to write; its folder must exist.
        paper_T_opt: The paper's T_opt [s] by gait (e.g. ``{"trot": 0.8}``).

    Returns:
        The file and the caption.

    Raises:
        InvalidInput: Bad grids or paper values, not a ``.png`` path, or a missing folder.
    """
    path = check_png_path(path)
    fig, caption = energy_period_figure(grids, paper_T_opt=paper_T_opt)
    return WalkFigure(save_png(fig, path), caption)

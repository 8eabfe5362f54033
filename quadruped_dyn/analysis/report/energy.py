r"""The energy results of one gait (sec. 6-7): the grid, the fit of eq. (23), :math:`T_{opt}`.

For a gait of duty factor :math:`\alpha`, every grid point (period T, speed :math:`V_G`) is a
whole-body walk of stride :math:`S = V_G\alpha T` with Joule-optimal QP torques; its Joule loss
per cycle :math:`E_e` (eq. 21), positive work :math:`E_m` (eq. 20) and energy per distance
:math:`P = E_e/(V_G T)` (eq. 22). Eq. (23),
:math:`P = C_{sw}V/T^2 + C_{up}/(VT^4) + C_{sp}T^2V + C_{body}/V`, is fitted to the feasible points
(:mod:`quadruped_dyn.analysis.criteria.energy_fit`), and :math:`T_{opt}` per speed is found from
:math:`dP/dT = 0` of the fit and from the grid.

Why the fitted :math:`T_{opt}` differs from the paper's is in :mod:`.t_opt`.

Per-speed values are tuples aligned with :attr:`EnergyGrid.speeds`; report.json keys them by
:func:`~quadruped_dyn.analysis.report._format.speed_key`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadruped_dyn.analysis.criteria.energy_fit import (
    COEFFICIENTS,
    EnergyFit,
)
from quadruped_dyn.analysis.report._format import json_safe, nan_if_null, speed_key

__all__ = ["Constancy", "EnergyGrid", "GaitEnergy", "GridOptimum", "RatioStats"]


@dataclass(frozen=True, eq=False)
class EnergyGrid:
    """Energy grid of one gait over (period, speed).

    Attributes:
        periods: Periods T [s], ascending, shape (nT,).
        speeds: Speeds :math:`V_G` [m/s], ascending, shape (nV,).
        P: Energy per distance (eq. 22) [J/m], shape (nT, nV), NaN where infeasible.
        E_e: Joule loss per cycle (eq. 21) [J], shape (nT, nV), NaN where infeasible.
        E_m: Positive mechanical work per cycle (eq. 20) [J], shape (nT, nV), NaN where
            infeasible.
        feasible: Every QP sample within the limits, bool, shape (nT, nV).
        stable: The period within the gait's stability limit at the stride, bool, shape (nT, nV).
    """

    periods: np.ndarray
    speeds: np.ndarray
    P: np.ndarray
    E_e: np.ndarray
    E_m: np.ndarray
    feasible: np.ndarray
    stable: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """Feasible points with a finite P, bool, shape (nT, nV)."""
        return self.feasible & np.isfinite(self.P)

    @property
    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(T, V)`` at every point [s], [m/s], each shape (nT, nV)."""
        TT, VV = np.meshgrid(self.periods, self.speeds, indexing="ij")
        return TT, VV

    def to_json(self) -> dict[str, Any]:
        """An ``energy.<gait>.grid`` object of report.json."""
        return json_safe(
            {
                "periods": self.periods.tolist(),
                "speeds": self.speeds.tolist(),
                "P": self.P.tolist(),
                "E_e": self.E_e.tolist(),
                "E_m": self.E_m.tolist(),
                "feasible": self.feasible.tolist(),
                "stable": self.stable.tolist(),
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> EnergyGrid:
        """Inverse of :meth:`to_json` (``null`` read as NaN)."""
        arrays = {k: np.array(d[k], dtype=float) for k in ("periods", "speeds", "P", "E_e", "E_m")}
        return cls(
            **arrays,
            feasible=np.array(d["feasible"], dtype=bool),
            stable=np.array(d["stable"], dtype=bool),
        )


@dataclass(frozen=True)
class RatioStats:
    """:math:`E_m/E_e` over the feasible grid (sec. 6.1: the Joule loss dominates).

    Attributes:
        median: Median [-], NaN without feasible points.
        max: Largest [-], NaN without feasible points.
        reason: Why they are NaN, else None.
    """

    median: float
    max: float
    reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """An ``energy.<gait>.E_m_over_E_e`` object of report.json."""
        out: dict[str, Any] = {"median": self.median, "max": self.max}
        if self.reason is not None:
            out["reason"] = self.reason
        return json_safe(out)


@dataclass(frozen=True)
class GridOptimum:
    """Period of least P on the grid at one speed (:func:`~.energy_fit.t_opt_grid`).

    Attributes:
        T_opt: The period [s] (parabola vertex if interior), NaN without feasible periods.
        interior: Whether the minimum is interior to the feasible periods.
        n_periods: Feasible periods at this speed.
    """

    T_opt: float
    interior: bool
    n_periods: int


@dataclass(frozen=True)
class Constancy:
    """The constancy check of the coefficients of eq. (23) (paper App. D).

    Attributes:
        subfits: Sub-grid name -> coefficient name -> value (:func:`~.energy_fit.constancy_check`).
        max_rel_deviation: Coefficient name -> largest relative deviation of a sub-grid fit [-]
            (NaN when the full fit's coefficient is 0 or no sub-grid was fitted).
        residual_corr_T: Correlation of the full fit's relative residuals with T [-].
        residual_corr_V: Correlation of the full fit's relative residuals with V [-].
    """

    subfits: Mapping[str, Mapping[str, float]]
    max_rel_deviation: Mapping[str, float]
    residual_corr_T: float
    residual_corr_V: float

    def to_json(self) -> dict[str, Any]:
        """An ``energy.<gait>.constancy`` object of report.json."""
        return json_safe(
            {
                "subfits": {k: dict(v) for k, v in self.subfits.items()},
                "max_rel_deviation": dict(self.max_rel_deviation),
                "residual_corr_T": self.residual_corr_T,
                "residual_corr_V": self.residual_corr_V,
            }
        )

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Constancy:
        """From report.json's object or :func:`~.energy_fit.constancy_check`'s dict."""
        return cls(
            subfits={k: {c: nan_if_null(x) for c, x in v.items()} for k, v in d["subfits"].items()},
            max_rel_deviation={c: nan_if_null(x) for c, x in d["max_rel_deviation"].items()},
            residual_corr_T=nan_if_null(d["residual_corr_T"]),
            residual_corr_V=nan_if_null(d["residual_corr_V"]),
        )


@dataclass(frozen=True, eq=False)
class GaitEnergy:
    r"""The energy results of one gait (an ``energy.<gait>`` object of report.json).

    Attributes:
        duty_factor: :math:`\alpha` of the gait [-].
        grid: The energy grid.
        E_m_over_E_e: Work against Joule loss over the feasible grid.
        T_opt_grid: Grid optimum per speed (aligned with ``grid.speeds``).
        fit: The fit of eq. (23), None with fewer than 4 feasible points.
        constancy: Its constancy check, None without a fit.
        T_opt: :math:`T_{opt}` of the fit per speed [s] (aligned with ``grid.speeds``): inf
            where :math:`C_{sp} = 0`, NaN where there is no positive root or no fit.
        P_model: The fitted P [J/m], shape (nT, nV), NaN where infeasible; None without a fit.
        coefficients_reason: Why there is no fit, else None.
        T_opt_reason: Why some ``T_opt`` are not finite (with a fit), else None.
    """

    duty_factor: float
    grid: EnergyGrid
    E_m_over_E_e: RatioStats
    T_opt_grid: tuple[GridOptimum, ...]
    fit: EnergyFit | None
    constancy: Constancy | None
    T_opt: tuple[float, ...]
    P_model: np.ndarray | None
    coefficients_reason: str | None = None
    T_opt_reason: str | None = None

    @property
    def n_points(self) -> int:
        """Grid points."""
        return int(self.grid.P.size)

    @property
    def n_feasible(self) -> int:
        """Feasible grid points with a finite P."""
        return int(self.grid.ok.sum())

    @property
    def n_feasible_stable(self) -> int:
        """Feasible and stable grid points with a finite P."""
        return int((self.grid.ok & self.grid.stable).sum())

    @property
    def coefficients(self) -> dict[str, float]:
        """The coefficients of eq. (23) by name (NaN without a fit)."""
        if self.fit is None:
            return dict.fromkeys(COEFFICIENTS, math.nan)
        return self.fit.coefficients

    def to_json(self) -> dict[str, Any]:
        """The ``energy.<gait>`` object of report.json."""
        keys = [speed_key(V) for V in self.grid.speeds]
        out: dict[str, Any] = {
            "duty_factor": self.duty_factor,
            "n_points": self.n_points,
            "n_feasible": self.n_feasible,
            "n_feasible_stable": self.n_feasible_stable,
            "grid": self.grid.to_json(),
            "E_m_over_E_e": self.E_m_over_E_e.to_json(),
            "T_opt_grid": {
                k: {"T_opt": o.T_opt, "interior": o.interior, "n_periods": o.n_periods}
                for k, o in zip(keys, self.T_opt_grid, strict=True)
            },
            "coefficients": self.coefficients,
        }
        T_opt = dict(zip(keys, self.T_opt, strict=True))
        f = self.fit
        if f is None:
            out["fit"] = {"r2": math.nan, "rel_rms": math.nan, "n_points": self.n_feasible}
            out["T_opt"] = T_opt
            out["coefficients_reason"] = self.coefficients_reason
            return json_safe(out)
        out["fit"] = {
            "r2": f.r2,
            "rel_rms": f.rel_rms,
            "max_rel_error": f.max_rel_error,
            "n_points": f.n_points,
            "active_bounds": list(f.active_bounds),
        }
        out["constancy"] = self.constancy.to_json() if self.constancy else None
        out["T_opt"] = T_opt
        out["P_model"] = None if self.P_model is None else self.P_model.tolist()
        if self.T_opt_reason is not None:
            out["T_opt_reason"] = self.T_opt_reason
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> GaitEnergy:
        """Inverse of :meth:`to_json`.

        ``null`` reads as NaN, except a null ``T_opt`` of a fit with :math:`C_{sp} = 0`, which
        :func:`~.energy_fit.t_opt_model` gives as inf (P falls for ever with T).
        """
        fit = None
        if "coefficients_reason" not in d:
            q = d["fit"]
            fit = EnergyFit(
                **{c: nan_if_null(x) for c, x in d["coefficients"].items()},
                r2=nan_if_null(q["r2"]),
                rel_rms=nan_if_null(q["rel_rms"]),
                max_rel_error=nan_if_null(q["max_rel_error"]),
                n_points=q["n_points"],
                active_bounds=tuple(q["active_bounds"]),
            )
        r = d["E_m_over_E_e"]
        return cls(
            duty_factor=d["duty_factor"],
            grid=EnergyGrid.from_json(d["grid"]),
            E_m_over_E_e=RatioStats(
                nan_if_null(r["median"]), nan_if_null(r["max"]), r.get("reason")
            ),
            T_opt_grid=tuple(
                GridOptimum(nan_if_null(o["T_opt"]), o["interior"], o["n_periods"])
                for o in d["T_opt_grid"].values()
            ),
            fit=fit,
            constancy=Constancy.from_json(d["constancy"]) if d.get("constancy") else None,
            T_opt=tuple(
                (math.inf if fit is not None and fit.C_sp == 0.0 else math.nan) if x is None else x
                for x in d["T_opt"].values()
            ),
            P_model=None if d.get("P_model") is None else np.array(d["P_model"], dtype=float),
            coefficients_reason=d.get("coefficients_reason"),
            T_opt_reason=d.get("T_opt_reason"),
        )

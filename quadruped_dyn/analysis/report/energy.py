r"""The energy results of one gait (sec. 6-7): the grid, the fit of eq. (23), :math:`T_{opt}`.

For a gait of duty factor :math:`\alpha`, every grid point (period T, speed :math:`V_G`) is a
whole-body walk of stride :math:`S = V_G\alpha T` with Joule-optimal QP torques; its Joule loss
per cycle :math:`E_e` (eq. 21), positive work :math:`E_m` (eq. 20) and energy per distance
:math:`P = E_e/(V_G T)` (eq. 22). Eq. (23),
:math:`P = C_{sw}V/T^2 + C_{up}/(VT^4) + C_{sp}T^2V + C_{body}/V`, is fitted to the feasible points
(:mod:`quadruped_dyn.analysis.criteria.energy_fit`), and :math:`T_{opt}` per speed is found from
:math:`dP/dT = 0` of the fit and from the grid.

Why the fitted :math:`T_{opt}` differs from the paper's (trot: 0.8 s, sec. 8.2.3) is computed
from the fit, not written by hand (:class:`TOptExplanation`, :func:`explain_t_opt`): the terms of
:math:`dP/dT` at both periods, and the value each coefficient alone would need for the target to
be the optimum (:func:`~quadruped_dyn.analysis.criteria.energy_fit.coefficient_for_t_opt`).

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
    DPDT_TERMS,
    EnergyFit,
    coefficient_for_t_opt,
    dpdt_terms,
)
from quadruped_dyn.analysis.report._format import json_safe, nan_if_null, speed_key

__all__ = [
    "CoefficientForTarget",
    "Constancy",
    "DerivativeTerms",
    "EnergyGrid",
    "GaitEnergy",
    "GridOptimum",
    "RatioStats",
    "TOptAtSpeed",
    "TOptExplanation",
    "explain_t_opt",
]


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


# ---- why T_opt is not the paper's ----------------------------------------------------------------


@dataclass(frozen=True)
class DerivativeTerms:
    r"""The terms of :math:`dP/dT` of the fitted eq. (23) at one period and speed.

    Attributes:
        T: The period [s].
        terms: Coefficient name (:data:`~.energy_fit.DPDT_TERMS`) -> its term of :math:`dP/dT`
            [J/(m s)] (:func:`~.energy_fit.dpdt_terms`): ``C_sw`` and ``C_up`` negative, ``C_sp``
            positive.
    """

    T: float
    terms: Mapping[str, float]

    @property
    def dP_dT(self) -> float:
        """Their sum, :math:`dP/dT` [J/(m s)]: 0 at :math:`T_{opt}`, > 0 beyond it."""
        return float(sum(self.terms.values()))

    @property
    def shares(self) -> dict[str, float]:
        """Each term over the sum of their magnitudes [-] (signed; the magnitudes sum to 1)."""
        total = sum(abs(x) for x in self.terms.values())
        return {c: x / total if total > 0 else math.nan for c, x in self.terms.items()}

    def to_json(self) -> dict[str, Any]:
        """An ``at_T_opt`` or ``at_target`` object of report.json."""
        return json_safe(
            {
                "T": self.T,
                "dP_dT": self.dP_dT,
                "terms": dict(self.terms),
                "shares": self.shares,
            }
        )

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> DerivativeTerms:
        """Inverse of :meth:`to_json` (the sum and shares are recomputed)."""
        return cls(T=d["T"], terms={c: nan_if_null(x) for c, x in d["terms"].items()})


@dataclass(frozen=True)
class CoefficientForTarget:
    r"""The value one coefficient alone would need for the target period to be :math:`T_{opt}`.

    Attributes:
        name: The coefficient (:data:`~.energy_fit.DPDT_TERMS`).
        fitted: Its fitted value (unit of :class:`~.energy_fit.EnergyFit`).
        required: The value that puts the root of :math:`dP/dT = 0` at the target, the other
            coefficients held (:func:`~.energy_fit.coefficient_for_t_opt`); negative where no
            energy term of that kind can do it.
    """

    name: str
    fitted: float
    required: float

    @property
    def factor(self) -> float:
        """``required / fitted`` [-] (NaN when the fitted value is 0)."""
        return self.required / self.fitted if self.fitted != 0.0 else math.nan

    @property
    def attainable(self) -> bool:
        """Whether the required value is a non-negative energy coefficient (App. D)."""
        return bool(self.required >= 0.0)

    def to_json(self) -> dict[str, Any]:
        """An item of a ``required`` object of report.json."""
        return json_safe(
            {
                "fitted": self.fitted,
                "required": self.required,
                "factor": self.factor,
                "attainable": self.attainable,
            }
        )


@dataclass(frozen=True)
class TOptAtSpeed:
    r"""The fitted :math:`T_{opt}` against the target at one speed.

    Attributes:
        speed: :math:`V_G` [m/s].
        T_opt: The fit's :math:`T_{opt}` [s].
        at_T_opt: The terms of :math:`dP/dT` at :math:`T_{opt}` (they balance).
        at_target: The terms of :math:`dP/dT` at the target period.
        required: Coefficient name -> the value it alone would need (``C_sw``, ``C_up``,
            ``C_sp``).
    """

    speed: float
    T_opt: float
    at_T_opt: DerivativeTerms
    at_target: DerivativeTerms
    required: Mapping[str, CoefficientForTarget]

    def to_json(self) -> dict[str, Any]:
        """A per-speed object of ``t_opt_explanation.by_speed``."""
        return json_safe(
            {
                "T_opt": self.T_opt,
                "at_T_opt": self.at_T_opt.to_json(),
                "at_target": self.at_target.to_json(),
                "required": {c: r.to_json() for c, r in self.required.items()},
            }
        )

    @classmethod
    def from_json(cls, speed: float, d: Mapping[str, Any]) -> TOptAtSpeed:
        """Inverse of :meth:`to_json` at ``speed`` [m/s] (its key)."""
        return cls(
            speed=speed,
            T_opt=nan_if_null(d["T_opt"]),
            at_T_opt=DerivativeTerms.from_json(d["at_T_opt"]),
            at_target=DerivativeTerms.from_json(d["at_target"]),
            required={
                c: CoefficientForTarget(c, nan_if_null(r["fitted"]), nan_if_null(r["required"]))
                for c, r in d["required"].items()
            },
        )


@dataclass(frozen=True)
class TOptExplanation:
    r"""Why a gait's fitted :math:`T_{opt}` is not the paper's (``"t_opt_explanation"``).

    Attributes:
        gait: The gait (trot: the paper's 0.8 s of sec. 8.2.3).
        target_T: The paper's :math:`T_{opt}` [s].
        target_source: Where it comes from.
        T_opt_high_speed: :math:`(C_{sw}/C_{sp})^{1/4}` [s], the limit of :math:`T_{opt}` as
            the speed grows (the :math:`C_{up}/V^2` term vanishes), NaN without a fit.
        by_speed: Per speed of the grid with a finite :math:`T_{opt}`, ascending.
        decisive: The coefficient needing the least relative change
            (:math:`|\ln(\text{factor})|`, summed over speeds) among those attainable at every
            speed, None if none is.
        summary: The explanation in words, from the numbers above.
        reason: Why there is no explanation (no fit, no finite :math:`T_{opt}`), else None.
    """

    gait: str
    target_T: float
    target_source: str
    T_opt_high_speed: float
    by_speed: tuple[TOptAtSpeed, ...]
    decisive: str | None
    summary: str
    reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``t_opt_explanation`` object of report.json."""
        out: dict[str, Any] = {
            "gait": self.gait,
            "target_T": self.target_T,
            "target_source": self.target_source,
            "T_opt_high_speed": self.T_opt_high_speed,
            "by_speed": {speed_key(s.speed): s.to_json() for s in self.by_speed},
            "decisive": self.decisive,
            "summary": self.summary,
        }
        if self.reason is not None:
            out["reason"] = self.reason
        return json_safe(out)

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> TOptExplanation:
        """Inverse of :meth:`to_json`."""
        return cls(
            gait=d["gait"],
            target_T=d["target_T"],
            target_source=d["target_source"],
            T_opt_high_speed=nan_if_null(d["T_opt_high_speed"]),
            by_speed=tuple(TOptAtSpeed.from_json(float(k), v) for k, v in d["by_speed"].items()),
            decisive=d["decisive"],
            summary=d["summary"],
            reason=d.get("reason"),
        )


#: What each term of dP/dT stands for (sec. 6.2.1).
_TERM_MEANING = {
    "C_sw": "swinging the legs forward",
    "C_up": "lifting the swinging legs",
    "C_sp": "holding the support legs against gravity",
}


def explain_t_opt(
    gait: str, energy: GaitEnergy | None, target_T: float, target_source: str
) -> TOptExplanation:
    r"""Why the fitted :math:`T_{opt}` of a gait is not ``target_T``, from its fit of eq. (23).

    At every speed with a finite :math:`T_{opt}`: the terms of :math:`dP/dT` at :math:`T_{opt}`
    and at the target, and for each of :math:`C_{sw}, C_{up}, C_{sp}` the value it alone would
    need for the target to be the optimum (:math:`C_{body}` does not enter :math:`dP/dT`).

    Args:
        gait: The gait's name.
        energy: Its energy results, None if the gait was not computed.
        target_T: The target period [s] (the paper's :math:`T_{opt}`).
        target_source: Where the target comes from, in words.
    """
    fit = None if energy is None else energy.fit
    T_inf = math.nan
    if fit is not None and fit.C_sp > 0:
        T_inf = (fit.C_sw / fit.C_sp) ** 0.25
    rows = []
    if fit is not None and energy is not None:
        for V, T_opt in zip(energy.grid.speeds, energy.T_opt, strict=True):
            if not math.isfinite(T_opt):
                continue
            V = float(V)
            rows.append(
                TOptAtSpeed(
                    speed=V,
                    T_opt=T_opt,
                    at_T_opt=DerivativeTerms(T_opt, dpdt_terms(fit, V, T_opt)),
                    at_target=DerivativeTerms(target_T, dpdt_terms(fit, V, target_T)),
                    required={
                        c: CoefficientForTarget(
                            c, fit.coefficients[c], coefficient_for_t_opt(fit, c, V, target_T)
                        )
                        for c in DPDT_TERMS
                    },
                )
            )
    if not rows:
        why = (
            f"{gait} was not computed"
            if energy is None
            else energy.coefficients_reason or energy.T_opt_reason or "no finite T_opt"
        )
        return TOptExplanation(
            gait, target_T, target_source, T_inf, (), None, "", reason=f"not explained: {why}"
        )
    cost = {
        c: sum(abs(math.log(r.required[c].factor)) for r in rows)
        for c in DPDT_TERMS
        if all(r.required[c].attainable and r.required[c].factor > 0 for r in rows)
    }
    decisive = min(cost, key=lambda c: cost[c]) if cost else None
    return TOptExplanation(
        gait=gait,
        target_T=target_T,
        target_source=target_source,
        T_opt_high_speed=T_inf,
        by_speed=tuple(rows),
        decisive=decisive,
        summary=_summary(gait, target_T, T_inf, rows, decisive),
    )


def _summary(
    gait: str, target: float, T_inf: float, rows: list[TOptAtSpeed], decisive: str | None
) -> str:
    """The explanation in words, every number from the rows."""
    first = rows[0]
    parts = [
        f"{gait}: the fitted T_opt is "
        + ", ".join(f"{r.T_opt:.3f} s at {speed_key(r.speed)} m/s" for r in rows)
        + f" against the paper's {target:g} s. dP/dT = -2 C_sw V/T^3 - 4 C_up/(V T^5) + "
        "2 C_sp T V (C_body does not enter it); at "
        f"{target:g} s the support term 2 C_sp T V is "
        + ", ".join(f"{r.at_target.shares['C_sp']:.0%}" for r in rows)
        + " of the terms' magnitudes, so P still rises with T there (dP/dT = "
        f"{first.at_target.dP_dT:.3g} J/(m s) at {speed_key(first.speed)} m/s); at T_opt it "
        "balances the swing and lift terms, which split "
        + ", ".join(
            f"{-r.at_T_opt.shares['C_sw'] / 0.5:.0%}/{-r.at_T_opt.shares['C_up'] / 0.5:.0%}"
            for r in rows
        )
        + "."
    ]
    if math.isfinite(T_inf):
        parts.append(
            f"As V grows the lifting term C_up/V^2 fades and T_opt tends to (C_sw/C_sp)^(1/4) = "
            f"{T_inf:.3f} s: the ratio of swinging to support costs sets it."
        )
    need = []
    for c in DPDT_TERMS:
        fs = [r.required[c] for r in rows]
        if all(f.attainable for f in fs):
            need.append(f"{c} x " + "/".join(f"{f.factor:.3g}" for f in fs))
        else:
            need.append(f"{c}: not attainable alone (negative at some speed)")
    parts.append(
        f"For T_opt = {target:g} s at the speeds above, one coefficient alone, the others held, "
        f"would have to change: {'; '.join(need)}."
    )
    if decisive is not None:
        parts.append(
            f"The least relative change is in {decisive} ({_TERM_MEANING[decisive]}): with the "
            "engine's other coefficients, that term decides how far T_opt is from the paper's."
        )
    return " ".join(parts)

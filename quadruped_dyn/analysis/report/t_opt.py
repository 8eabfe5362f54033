r"""Why the fitted :math:`T_{opt}` differs from the paper's (trot: 0.8 s, sec. 8.2.3).

Computed from the fit of eq. (23), not written by hand (:class:`TOptExplanation`,
:func:`explain_t_opt`): the terms of :math:`dP/dT` at both periods, and the value each coefficient
alone would need for the target to be the optimum
(:func:`~quadruped_dyn.analysis.criteria.energy_fit.coefficient_for_t_opt`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from quadruped_dyn.analysis.criteria.energy_fit import (
    DPDT_TERMS,
    coefficient_for_t_opt,
    dpdt_terms,
)
from quadruped_dyn.analysis.report._format import json_safe, nan_if_null, speed_key
from quadruped_dyn.analysis.report.energy import GaitEnergy

__all__ = [
    "CoefficientForTarget",
    "DerivativeTerms",
    "TOptAtSpeed",
    "TOptExplanation",
    "explain_t_opt",
]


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

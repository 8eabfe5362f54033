r"""The maximum-speed results of sec. 5: eq. (14)-(19) and the full-dynamics bisections.

Eq. (14) bounds the stride by the swing leg's torque, :math:`S_{max}`; eq. (15) the speed,
:math:`V_G \le U l T/(24J)`; eq. (17) gives :math:`V_{Gmax}` at :math:`T_{max}` and eq. (18) the
speed-maximizing period when the stride limit 2l binds (type b). From the full dynamics, the
largest stride with every QP sample feasible and the period stable is found by bisection for
every gait and period (:mod:`quadruped_dyn.analysis.criteria.max_speed`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadruped_dyn.analysis.report._format import floats, json_safe

__all__ = ["AnalyticMaxSpeed", "MaxSpeed", "NumericMaxSpeed"]


@dataclass(frozen=True)
class NumericMaxSpeed:
    r"""Largest feasible and stable stride of one gait per period, from the full dynamics.

    Attributes:
        periods: Periods T [s], ascending, shape (nT,).
        stride: Largest feasible and stable stride S [m] per period.
        speed: Its speed :math:`V_G = S/(\alpha T)` [m/s] per period.
        P_at_max: P of the walk at that stride [J/m] (NaN at S = 0).
        limited_by: ``"bracket"``, ``"stability"``, ``"dynamics"`` or ``"unstable"``
            (:class:`~quadruped_dyn.analysis.criteria.max_speed.MaxStrideResult`).
        failure: First failing condition at the bisection's upper end (``""`` if none).
        eq15_speed: Eq. (15) speed limit :math:`U l T/(24J)` [m/s] per period.
    """

    periods: tuple[float, ...]
    stride: tuple[float, ...]
    speed: tuple[float, ...]
    P_at_max: tuple[float, ...]
    limited_by: tuple[str, ...]
    failure: tuple[str, ...]
    eq15_speed: tuple[float, ...]

    @property
    def best(self) -> int:
        """Index of the period of the largest speed."""
        return int(np.argmax(self.speed))

    @property
    def V_Gmax(self) -> float:
        """The gait's largest speed over the periods [m/s]."""
        return self.speed[self.best]

    @property
    def T_at_V_Gmax(self) -> float:
        """The period of that speed [s]."""
        return self.periods[self.best]

    def to_json(self) -> dict[str, Any]:
        """A ``max_speed.numeric.<gait>`` object of report.json."""
        return json_safe(
            {
                "periods": list(self.periods),
                "stride": list(self.stride),
                "speed": list(self.speed),
                "P_at_max": list(self.P_at_max),
                "limited_by": list(self.limited_by),
                "failure": list(self.failure),
                "V_Gmax": self.V_Gmax,
                "T_at_V_Gmax": self.T_at_V_Gmax,
                "eq15_speed": list(self.eq15_speed),
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> NumericMaxSpeed:
        """Inverse of :meth:`to_json` (``V_Gmax`` and ``T_at_V_Gmax`` are derived)."""
        return cls(
            periods=floats(d["periods"]),
            stride=floats(d["stride"]),
            speed=floats(d["speed"]),
            P_at_max=floats(d["P_at_max"]),
            limited_by=tuple(d["limited_by"]),
            failure=tuple(d["failure"]),
            eq15_speed=floats(d["eq15_speed"]),
        )


@dataclass(frozen=True)
class AnalyticMaxSpeed:
    """Eq. (15) per gait of duty factor 0.5, capped by its stability limit.

    Attributes:
        pace: Pace :math:`V_{Gmax}` at its :math:`T_{max}` [m/s].
        trot: Trot :math:`V_{Gmax}` [m/s], where the torque and stability limits cross.
        trot_T: Its period [s].
        trot_S: Its stride [m].
    """

    pace: float
    trot: float
    trot_T: float
    trot_S: float


@dataclass(frozen=True)
class MaxSpeed:
    """Maximum speed of sec. 5 (``"max_speed"``): eq. (14)-(19) and the full dynamics.

    Attributes:
        S_max: Eq. (14) stride limit of the swing leg [m].
        V_Gmax: Eq. (17) maximum speed [m/s].
        type: ``"a"`` (S_max < 2l) or ``"b"`` (sec. 5).
        T_speed_opt: Eq. (18) period [s].
        T_max_used: The :math:`T_{max}` of eq. (14) [s].
        T_max_source: Where it comes from.
        S_limit: Geometric stride limit 2l [m].
        analytic: Eq. (15) capped by stability, per gait.
        numeric: Full-dynamics result per gait, in report order.
    """

    S_max: float
    V_Gmax: float
    type: str
    T_speed_opt: float
    T_max_used: float
    T_max_source: str
    S_limit: float
    analytic: AnalyticMaxSpeed
    numeric: Mapping[str, NumericMaxSpeed]

    @property
    def by_gait(self) -> dict[str, float]:
        """Full-dynamics :math:`V_{Gmax}` per gait [m/s]."""
        return {g: n.V_Gmax for g, n in self.numeric.items()}

    def to_json(self) -> dict[str, Any]:
        """The ``max_speed`` object of report.json."""
        a = self.analytic
        return json_safe(
            {
                "S_max": self.S_max,
                "V_Gmax": self.V_Gmax,
                "type": self.type,
                "T_speed_opt": self.T_speed_opt,
                "T_max_used": self.T_max_used,
                "T_max_source": self.T_max_source,
                "S_limit": self.S_limit,
                "by_gait": self.by_gait,
                "by_gait_analytic": {
                    "pace": a.pace,
                    "trot": a.trot,
                    "trot_T": a.trot_T,
                    "trot_S": a.trot_S,
                },
                "numeric": {g: n.to_json() for g, n in self.numeric.items()},
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> MaxSpeed:
        """Inverse of :meth:`to_json` (``by_gait`` is derived)."""
        return cls(
            **{k: d[k] for k in ("S_max", "V_Gmax", "type", "T_speed_opt", "T_max_used")},
            T_max_source=d["T_max_source"],
            S_limit=d["S_limit"],
            analytic=AnalyticMaxSpeed(**d["by_gait_analytic"]),
            numeric={g: NumericMaxSpeed.from_json(n) for g, n in d["numeric"].items()},
        )

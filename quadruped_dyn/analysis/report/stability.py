r"""The stability results of sec. 4: the pace and trot roll pendulums and their :math:`T_{max}`.

Pace (sec. 4.3): the roll pendulum :math:`\ddot\xi_1 = a\xi_1 - b` of eq. (8) with a and b from
eq. (45); :math:`T_{max}` by eq. (10) from the input :math:`\xi_{1limit}`, and from the exact
steady solution where eq. (9), :math:`\xi_{1limit} < b/a`, holds. Trot (sec. 4.2): the diagonal
pendulum, its one tolerance calibrated on the input :math:`T_{max}(S = 0)`, predicts
:math:`T_{max}(S)`; it needs soles, so for point feet its values are None with a reason, and trot
is capped at the pace :math:`T_{max}` of eq. (10)
(:mod:`quadruped_dyn.analysis.criteria.stability`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from quadruped_dyn.analysis.report._format import floats, json_safe

__all__ = ["TROT_PREDICTION_STRIDE", "PaceResult", "Stability", "TrotResult"]

TROT_PREDICTION_STRIDE = 0.06
"""Stride of the paper's second trot experiment (sec. 4.2: S = 6 cm) [m]."""


@dataclass(frozen=True)
class PaceResult:
    r"""The pace roll pendulum :math:`\ddot\xi_1 = a\xi_1 - b` (eq. 8, 45) and its limit.

    Attributes:
        a: Pendulum coefficient a [1/s²].
        b: Pendulum coefficient b [1/s²].
        J: Roll inertia about the support line [kg m²].
        saddle_deg: Saddle b/a [deg].
        xi_limit_deg: Limit angle used [deg] (input).
        T_max_eq10: :math:`T_{max}` by eq. (10) [s], the limit the report uses.
        T_max_exact: :math:`T_{max}` of the exact steady solution [s]; None where
            :math:`\xi_{1limit} \ge b/a` (eq. 9 violated).
        T_max_exact_reason: Why ``T_max_exact`` is None.
    """

    a: float
    b: float
    J: float
    saddle_deg: float
    xi_limit_deg: float
    T_max_eq10: float
    T_max_exact: float | None
    T_max_exact_reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``stability.pace`` object of report.json."""
        out: dict[str, Any] = {
            "a": self.a,
            "b": self.b,
            "J": self.J,
            "saddle_deg": self.saddle_deg,
            "xi_limit_deg": self.xi_limit_deg,
            "T_max_eq10": self.T_max_eq10,
            "T_max_exact": self.T_max_exact,
        }
        if self.T_max_exact is None:
            out["T_max_exact_reason"] = self.T_max_exact_reason
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PaceResult:
        """Inverse of :meth:`to_json`."""
        return cls(**d)


@dataclass(frozen=True)
class TrotResult:
    r"""The trot diagonal pendulum of sec. 4.2, or why it is not defined (point feet).

    Attributes:
        T_max_S0: :math:`T_{max}` at S = 0 [s] (the calibration input), None for point feet.
        T_max_S6: :math:`T_{max}` predicted at S = 6 cm [s], None for point feet.
        T_max_at_S0_input: The calibration input [s], None for point feet.
        xi_limit_deg: Calibrated limit angle [deg], None for point feet.
        a: Pendulum coefficient [1/s²], None for point feet.
        h: CoM height over the support line [m], None for point feet.
        curve_stride: Strides of the :math:`T_{max}(S)` curve [m], None for point feet.
        curve_T_max: :math:`T_{max}` at those strides [s], None for point feet.
        reason: Why the pendulum is not defined (point feet), else None.
        cap_rule: The rule capping trot's period instead (point feet), else None.
        cap_T_max: The cap [s] (the pace :math:`T_{max}` of eq. 10), else None.
    """

    T_max_S0: float | None
    T_max_S6: float | None
    T_max_at_S0_input: float | None
    xi_limit_deg: float | None
    a: float | None
    h: float | None
    curve_stride: tuple[float, ...] | None
    curve_T_max: tuple[float, ...] | None
    reason: str | None = None
    cap_rule: str | None = None
    cap_T_max: float | None = None

    @property
    def defined(self) -> bool:
        """Whether the diagonal pendulum is defined (the robot has soles)."""
        return self.T_max_S0 is not None

    def to_json(self) -> dict[str, Any]:
        """The ``stability.trot`` object of report.json."""
        out: dict[str, Any] = {
            "T_max": {"0.0": self.T_max_S0, "0.06": self.T_max_S6},
            "T_max_at_S0_input": self.T_max_at_S0_input,
            "xi_limit_deg": self.xi_limit_deg,
            "a": self.a,
            "h": self.h,
            "curve": None
            if self.curve_stride is None
            else {"stride": list(self.curve_stride), "T_max": list(self.curve_T_max or ())},
        }
        if self.reason is not None:
            out["reason"] = self.reason
            out["stability_cap"] = {"rule": self.cap_rule, "T_max": self.cap_T_max}
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrotResult:
        """Inverse of :meth:`to_json`."""
        curve, cap = d["curve"], d.get("stability_cap") or {}
        return cls(
            T_max_S0=d["T_max"]["0.0"],
            T_max_S6=d["T_max"]["0.06"],
            T_max_at_S0_input=d["T_max_at_S0_input"],
            xi_limit_deg=d["xi_limit_deg"],
            a=d["a"],
            h=d["h"],
            curve_stride=None if curve is None else floats(curve["stride"]),
            curve_T_max=None if curve is None else floats(curve["T_max"]),
            reason=d.get("reason"),
            cap_rule=cap.get("rule"),
            cap_T_max=cap.get("T_max"),
        )


@dataclass(frozen=True)
class Stability:
    """Stability limits of sec. 4 (``"stability"``).

    Attributes:
        pace: The pace pendulum (sec. 4.3).
        trot: The trot diagonal pendulum (sec. 4.2).
    """

    pace: PaceResult
    trot: TrotResult

    def to_json(self) -> dict[str, Any]:
        """The ``stability`` object of report.json."""
        return {"pace": self.pace.to_json(), "trot": self.trot.to_json()}

r"""Stability criteria of the gaits: what bounds the period of each one (sec. 4).

Every gait record of :data:`planners.gaits.GAITS` names its criterion
(:class:`planners.gaits.StabilityCriterion`) or says why it has none; :func:`gait_stability`
evaluates each record's criterion through the mapping ``_CRITERIA`` (criterion -> function) and
returns a :class:`GaitStability` with one :class:`PeriodLimit` per gait. Adding a gait with an
existing criterion needs nothing here.

The roll motion is an inverted pendulum that must not fall during a support phase (sec. 4.1);
the longer the period, the larger the roll amplitude, so each dynamic gait has a maximum period
:math:`T_{max}`.

* **Lateral pendulum, pace** (sec. 4.3, App. B): :math:`\ddot\xi_1 = a\xi_1 - b` (eq. 8). The
  steady walk stays below the limit angle :math:`\xi_{1limit}` while :math:`T < \sqrt{32\xi_{1limit}
  /b}` (eq. 10, the "b dominant" approximation) or, from the exact steady solution of eq. (8),
  while :math:`\xi_{1max}(T) = (b/a)(1 - 1/\cosh(\sqrt a T/4)) < \xi_{1limit}`. The limit angle is
  the paper's **experimental input** :math:`\xi_{1limit} = 10°`. The gait's stability limit used
  by the other criteria is eq. (10), the paper's own criterion.
* **Diagonal pendulum, trot** (sec. 4.2): the pendulum about the diagonal support line of
  :class:`planners.pendulum.TrotPendulum`. Its one tolerance (the limit angle) is calibrated on
  the paper's **experimental input** :math:`T_{max}(S = 0) = 0.8` s; :math:`T_{max}(S)` at any
  other stride (paper: 0.6 s at 6 cm) is then a prediction.
* **Pitch pendulum, bound** (the paper names the gait, sec. 3.1, but does not analyse it): with
  the fore pair down the robot pitches about the fore support line as pace rolls about its
  lateral one, App. B's pendulum with the pitch inertia and the fore-hind half distance
  (:func:`planners.pendulum.bound_pendulum_parameters`, module docstring of
  :mod:`planners.pendulum`); likewise the hind pair. :math:`T_{max}` is eq. (10) with the larger
  pitch ``b`` of the two (the exact steady solution is also given), stride independent. The
  limit angle is **assumed** to be pace's :math:`\xi_{1limit}` (no bound experiment exists).
* **Static margin, crawl** (static walk, :math:`\alpha = 0.75`): three legs are always on the
  floor and the walk is static by definition (sec. 1) when the ground projection of the centre
  of mass stays inside the support polygon: the static stability margin of the planned walk over
  the cycle must be positive (:func:`planners.static_margin.static_margin`, computed with
  Pinocchio on the planner's configurations). It does not depend on the period: :math:`T_{max}`
  is :math:`\infty` at a stride whose margin is positive and 0 at one whose margin is not.

Every pendulum parameter (``a``, ``b``, inertias, heights) is computed with Pinocchio from the
robot at its neutral configuration (legs straight and vertical, the App. B idealisation that the
paper's Collie-2 numbers use) by :mod:`planners.pendulum`, for any robot: the pace pendulum takes
each leg's first joint as its hip roll (abduction) joint (:func:`planners.wholebody.pace_pendulum`),
bound's its second joint as its hip pitch joint (:func:`planners.wholebody.bound_pendulum`), and
the support pairs are the gait records' (``robot.legs`` is ordered fore-right, hind-right,
fore-left, hind-left).

**Robots without an exact pace limit.** When the saddle :math:`b/a` lies at or below
:math:`\xi_{1limit}` (eq. 9 violated; e.g. several point-foot robots with the assumed 10°), the
exact steady amplitude :math:`(b/a)(1 - 1/\cosh(\sqrt a T/4))` stays below :math:`\xi_{1limit}`
at every period, so the exact model gives no finite :math:`T_{max}`:
:attr:`PaceStability.T_max_exact` is None with the reason. Eq. (10), the limit used, exists for
every robot with :math:`b > 0`.

**Point feet in trot.** The diagonal pendulum's one tolerance comes from the sole's width (the
uncertain pivot line) calibrated on a measured :math:`T_{max}(S = 0)`; with point feet (no
``robot.sole``) it is not defined, and trot is capped with a documented rule instead: the pace
:math:`T_{max}` of eq. (10), stride independent (:data:`TROT_CAP_RULE_POINT_FEET`). Two-leg
support with the body's lateral sway balancing the moment about the support line is common to
both gaits, and App. B's lateral pendulum is the one roll model every robot has.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from planners.gaits import GAITS, GaitRecord, StabilityCriterion
from planners.pendulum import (
    PACE_XI1_LIMIT_PAPER,
    TROT_T_MAX_S0_PAPER,
    PacePendulum,
    TrotPendulum,
    trot_pendulum_parameters,
)
from planners.static_margin import StaticMargin, static_margin
from planners.wholebody import StabilityJudge, StabilityVerdict, WalkPlan
from quadruped_dyn.exceptions import InvalidInput, UnknownGait, UnreachableTarget
from quadruped_dyn.robot import Robot
from quadruped_dyn.validation import MAX_PERIOD, real_in_range
from quadruped_dyn.validation import positive_real as _positive

__all__ = [
    "MAX_KEPT_MARGINS",
    "TROT_CAP_RULE_POINT_FEET",
    "BoundStability",
    "DiagonalPendulumLimit",
    "GaitStability",
    "LateralPendulumLimit",
    "NoCriterion",
    "PaceStability",
    "PeriodLimit",
    "PitchPendulumLimit",
    "StaticMarginLimit",
    "TrotStability",
    "bound_stability",
    "gait_stability",
    "pace_stability",
    "stability_judge",
    "trot_stability",
    "walk_verdict",
]


def _limit_angle(xi_limit: float) -> float:
    """A limit angle of the support legs [rad], checked: in (0, π/2].

    A leg beyond horizontal is no support, and 1e308 rad made the pendulum's cosh overflow.
    """
    return real_in_range("xi_limit", xi_limit, 0.0, math.pi / 2, low_open=True, high_open=False)


TROT_CAP_RULE_POINT_FEET = (
    "point feet: the diagonal pendulum needs soles, so trot is capped at the pace T_max of eq. 10 "
    "(assumed, stride independent)"
)
"""The stability rule of trot for robots without soles (module docstring)."""

_MAX_STRIDE = 2.0  # [m] the largest stride a WalkSpec accepts: the static scan's end
MAX_KEPT_MARGINS = 1024
"""Static margins a :class:`StaticMarginLimit` keeps (least recently asked strides forgotten)."""


def _pair(robot, support_legs, roles: tuple[int, int]) -> tuple[str, str]:
    if support_legs is None:
        if len(robot.legs) != 4:
            raise InvalidInput(
                "robot", f"{robot.name} has {len(robot.legs)} legs; the pendulums need 4"
            )
        return robot.legs[roles[0]], robot.legs[roles[1]]
    legs = robot.check_legs(support_legs)
    if len(legs) != 2:
        raise InvalidInput("support_legs", f"{support_legs!r}; expected two different legs")
    return tuple(support_legs)


@dataclass(frozen=True)
class PaceStability:
    r"""Maximum period of pace (sec. 4.3, eq. 8-10).

    Attributes:
        pendulum: The roll pendulum of App. B (``a``, ``b`` of eq. 45 from Pinocchio).
        xi_limit: The limit angle :math:`\xi_{1limit}` [rad] (input: the paper's experimental
            10°).
        T_max_eq10: :math:`\sqrt{32\xi_{1limit}/b}` [s], eq. (10).
        T_max_exact: Root of :math:`\xi_{1max}(T) = \xi_{1limit}` with the exact steady solution
            of eq. (8) [s]; None when :math:`\xi_{1limit} \ge b/a` (eq. 9 violated: the exact
            steady amplitude never reaches the limit, no finite period bound).
        T_max_exact_reason: Why ``T_max_exact`` is None (``""`` when it is a number).
    """

    pendulum: PacePendulum
    xi_limit: float
    T_max_eq10: float
    T_max_exact: float | None
    T_max_exact_reason: str = ""

    @property
    def T_max(self) -> float:
        """The stability limit used for pace: eq. (10), the paper's criterion [s]."""
        return self.T_max_eq10

    def xi1_max(self, T: ArrayLike) -> NDArray[np.float64]:
        r"""Exact largest support-leg angle of the steady walk of period T [rad].

        Args:
            T: Periods [s], > 0, scalar or shape (N,).
        """
        return np.array([self.pendulum.xi1_max(x) for x in np.atleast_1d(T)])

    def xi1_max_eq10(self, T: ArrayLike) -> NDArray[np.float64]:
        r"""Largest angle of the "b dominant" approximation, :math:`bT^2/32` [rad].

        Args:
            T: Periods [s], > 0, scalar or shape (N,).
        """
        return np.array([self.pendulum.xi1_max_eq10(x) for x in np.atleast_1d(T)])


def pace_stability(
    robot: Robot,
    *,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    support_legs: tuple[str, str] | None = None,
    q: ArrayLike | None = None,
    beyond_saddle: str = "raise",
) -> PaceStability:
    r"""The maximum period of pace from the robot's roll pendulum (eq. 10 and exact).

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot` with four legs whose first joints are the
            hip roll (abduction) joints (any naming: :func:`planners.wholebody.pace_pendulum`).
        xi_limit: Limit angle :math:`\xi_{1limit}` [rad], in (0, π/2]; default the paper's
            experimental 10° (an input, not a result; for robots other than Collie-2 an assumption).
        support_legs: The lateral support pair; default the robot's fore-right and hind-right
            legs (``robot.legs[:2]``).
        q: Configuration, shape (nq,), with level soles and hips; default the neutral one (legs
            straight and vertical, the paper's App. B setting).
        beyond_saddle: What to do when :math:`\xi_{1limit} \ge b/a` (eq. 9 violated):
            ``"raise"`` (InvalidInput) or ``"none"`` (``T_max_exact`` None, with the reason).

    Raises:
        InvalidInput: If xi_limit is not in (0, π/2], or with ``beyond_saddle="raise"`` not below
            b/a.
        UnknownLeg: If a support leg is not one of the robot's legs.
    """
    from planners.wholebody import pace_pendulum

    xi = _limit_angle(xi_limit)
    if beyond_saddle not in ("raise", "none"):
        raise InvalidInput("beyond_saddle", f"{beyond_saddle!r}; valid: 'raise', 'none'")
    legs = _pair(robot, support_legs, GAITS["pace"].pair(0))
    pend = pace_pendulum(robot, robot.neutral() if q is None else q, legs)
    if xi < pend.saddle or beyond_saddle == "raise":
        exact, reason = pend.t_max_exact(xi), ""
    else:
        exact = None
        reason = (
            f"eq. 9 violated: xi1limit = {math.degrees(xi):.4g}° is not below the saddle b/a = "
            f"{math.degrees(pend.saddle):.4g}°; the exact steady amplitude "
            "(b/a)(1 - 1/cosh(sqrt(a) T/4)) stays below b/a at every period, so the exact model "
            "gives no finite T_max (eq. 10 does)"
        )
    return PaceStability(
        pendulum=pend,
        xi_limit=xi,
        T_max_eq10=pend.t_max_eq10(xi),
        T_max_exact=exact,
        T_max_exact_reason=reason,
    )


@dataclass(frozen=True)
class TrotStability:
    r"""Maximum period of trot as a function of the stride (sec. 4.2).

    Attributes:
        pendulum: The calibrated diagonal pendulum.
        T_max_at_S0: The calibration input, :math:`T_{max}(S = 0)` [s] (paper's experiment).
    """

    pendulum: TrotPendulum
    T_max_at_S0: float

    def T_max(self, stride: float) -> float:
        """Predicted maximum period at a stride [s].

        Args:
            stride: Stride S [m], >= 0.
        """
        return self.pendulum.t_max(stride)

    def max_stable_stride(self, period: float) -> float:
        r"""Largest stride whose :math:`T_{max}(S)` is at least the period [m].

        Inverts :math:`\theta_0(S)\cosh(\sqrt a T/2) = \theta_{limit}`:
        :math:`S = (h\,\theta_{limit}/\cosh(\sqrt a T/2) - \mathrm{offset0})/k_{stride}`;
        -1 when even S = 0 is not stable, ``inf`` when the angle does not grow with the stride.

        Args:
            period: Period T [s], > 0.
        """
        p = self.pendulum
        T = _positive("period", period)
        if p.xi_limit is None:
            raise InvalidInput("xi_limit", "not calibrated; call calibrate(T_max_at_S0) first")
        theta0 = p.xi_limit / math.cosh(math.sqrt(p.a) * T / 2.0)
        if T > self.T_max(0.0) * (1.0 + 1e-12):
            return -1.0
        extra = max(theta0 * p.h - p.offset0, 0.0)
        return math.inf if p.k_stride == 0.0 else extra / p.k_stride


def trot_stability(
    robot: Robot,
    *,
    T_max_at_S0: float = TROT_T_MAX_S0_PAPER,
    support_legs: tuple[str, str] | None = None,
) -> TrotStability:
    r"""The trot pendulum of the robot, calibrated on the maximum period at S = 0.

    Computed at the neutral configuration (legs straight and vertical).

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot` with soles (``robot.sole``).
        T_max_at_S0: Maximum period at stride 0 [s], in (0, 20]; default the paper's
            experimental 0.8 s (an input: the one tolerance of the model is calibrated on it).
        support_legs: The diagonal support pair; default the fore-right and hind-left legs
            (``robot.legs[0]``, ``robot.legs[3]``).

    Raises:
        InvalidInput: If the robot has no soles or T_max_at_S0 is not in (0, 20] s
            (:data:`~quadruped_dyn.validation.MAX_PERIOD`).
        UnknownLeg: If a support leg is not one of the robot's legs.
    """
    T0 = real_in_range("T_max_at_S0", T_max_at_S0, 0.0, MAX_PERIOD, low_open=True, high_open=False)
    if robot.sole is None:
        raise InvalidInput("robot.sole", "the trot pendulum needs soles (hx, hy)")
    legs = _pair(robot, support_legs, GAITS["trot"].pair(0))
    model, pattern = robot.model, "{leg}_foot"
    if any(robot.foot_frames[robot.leg_index(leg)] != pattern.format(leg=leg) for leg in legs):
        # other sole-frame names: measure on a copy whose two sole frames follow the pattern
        model, pattern = pin.Model(model), "__trot_{leg}_foot"
        for leg in legs:
            fid = robot.foot_frame_ids[robot.leg_index(leg)]
            frame = model.frames[fid]
            frame.name = pattern.format(leg=leg)
            model.frames[fid] = frame
    pend = trot_pendulum_parameters(
        model, robot.neutral(), support_legs=legs, sole=robot.sole, foot_frame=pattern
    )
    return TrotStability(pendulum=pend.calibrate(T0), T_max_at_S0=T0)


@dataclass(frozen=True)
class BoundStability:
    r"""Maximum period of bound from its pitch pendulums (module docstring).

    Attributes:
        fore: The pitch pendulum about the fore support line (fore pair on the floor).
        hind: The pitch pendulum about the hind support line.
        xi_limit: The limit angle of the support legs' pitch [rad] (**assumed**: the pace
            experiment's :math:`\xi_{1limit}` unless given; the paper has no bound experiment).
        T_max_eq10: :math:`\sqrt{32\xi_{limit}/b}` with the larger ``b`` of the two pendulums
            [s], eq. (10) in the pitch plane.
        T_max_exact: The smaller root of :math:`\xi_{1max}(T) = \xi_{limit}` of the two exact
            steady solutions [s]; None when :math:`\xi_{limit}` is not below a saddle ``b/a``.
        T_max_exact_reason: Why ``T_max_exact`` is None (``""`` when it is a number).
    """

    fore: PacePendulum
    hind: PacePendulum
    xi_limit: float
    T_max_eq10: float
    T_max_exact: float | None
    T_max_exact_reason: str = ""

    @property
    def T_max(self) -> float:
        """The stability limit used for bound: eq. (10) in the pitch plane [s]."""
        return self.T_max_eq10

    @property
    def pendulum(self) -> PacePendulum:
        """The binding pendulum: the one with the larger ``b`` (the fore one on a tie)."""
        return self.fore if self.fore.b >= self.hind.b else self.hind


def bound_stability(
    robot: Robot,
    *,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    q: NDArray[np.float64] | None = None,
    beyond_saddle: str = "raise",
) -> BoundStability:
    r"""The maximum period of bound from the robot's fore and hind pitch pendulums.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot` with four legs whose second joints are the
            hip pitch joints (:func:`planners.wholebody.bound_pendulum`).
        xi_limit: Limit angle of the support legs' pitch [rad], in (0, π/2]; default the pace
            experiment's 10° (an assumption for bound: the paper reports no bound experiment).
        q: Configuration, shape (nq,), with level soles and hips; default the neutral one (legs
            straight and vertical, App. B's setting).
        beyond_saddle: When :math:`\xi_{limit}` is not below a pendulum's saddle ``b/a``:
            ``"raise"`` (InvalidInput) or ``"none"`` (``T_max_exact`` None, with the reason).

    Raises:
        InvalidInput: If xi_limit is not in (0, π/2], a hip pitch axis is not parallel to its
            support line, or with ``beyond_saddle="raise"`` the limit is not below a saddle.
    """
    from planners.wholebody import bound_pendulum

    xi = _limit_angle(xi_limit)
    if beyond_saddle not in ("raise", "none"):
        raise InvalidInput("beyond_saddle", f"{beyond_saddle!r}; valid: 'raise', 'none'")
    if len(robot.legs) != 4:
        raise InvalidInput(
            "robot", f"{robot.name} has {len(robot.legs)} legs; the pendulums need 4"
        )
    q0 = robot.neutral() if q is None else q
    fore_roles, hind_roles = GAITS["bound"].pair(0), GAITS["bound"].pair(1)
    fore, hind = (
        bound_pendulum(robot, q0, (robot.legs[i], robot.legs[j]))
        for i, j in (fore_roles, hind_roles)
    )
    lowest = min(fore.saddle, hind.saddle)
    if xi < lowest or beyond_saddle == "raise":
        exact, reason = min(fore.t_max_exact(xi), hind.t_max_exact(xi)), ""
    else:
        exact = None
        reason = (
            f"eq. 9 violated in pitch: xi_limit = {math.degrees(xi):.4g}° is not below the saddle "
            f"b/a = {math.degrees(lowest):.4g}°, so the exact model gives no finite T_max (eq. 10 "
            "does)"
        )
    return BoundStability(
        fore=fore,
        hind=hind,
        xi_limit=xi,
        T_max_eq10=min(fore.t_max_eq10(xi), hind.t_max_eq10(xi)),
        T_max_exact=exact,
        T_max_exact_reason=reason,
    )


# ---- the period limit of each gait ---------------------------------------------------------------


class PeriodLimit:
    """The stability limit of one gait: what its criterion says about periods and strides.

    Subclasses implement :meth:`T_max`; a period is stable when it is at most ``T_max(stride)``
    (with a 1e-12 relative margin for round-off). Every registered gait gets one from
    :func:`gait_stability`.

    Attributes:
        gait: Gait name.
        criterion: The record's criterion, or None (:class:`NoCriterion`).
    """

    gait: str
    criterion: StabilityCriterion | None

    @property
    def rule(self) -> str:
        """One line: how the limit is obtained (or why there is none)."""
        raise NotImplementedError

    def T_max(self, stride: float) -> float:
        """Maximum stable period at a stride [s] (``inf``: every period).

        Args:
            stride: Stride S [m], >= 0.
        """
        raise NotImplementedError

    def is_stable(self, period: float, stride: float) -> bool:
        """Whether the period is within the limit, T <= T_max(S).

        Args:
            period: Period T [s].
            stride: Stride S [m], >= 0.
        """
        return float(period) <= self.T_max(stride) * (1.0 + 1e-12)

    def max_stable_stride(self, period: float) -> float:
        """Largest stride at which the period is stable [m] (-1 if none, ``inf`` if any).

        This default is for limits that do not depend on the stride.

        Args:
            period: Period T [s], > 0.
        """
        _positive("period", period)
        return math.inf if self.is_stable(period, 0.0) else -1.0


@dataclass(frozen=True)
class LateralPendulumLimit(PeriodLimit):
    """Pace: eq. (10) of App. B's roll pendulum, stride independent.

    Attributes:
        gait: Gait name.
        pace: The pendulum and its limits.
        criterion: ``StabilityCriterion.LATERAL_PENDULUM``.
    """

    gait: str
    pace: PaceStability
    criterion: StabilityCriterion = StabilityCriterion.LATERAL_PENDULUM

    @property
    def rule(self) -> str:
        """How the limit is obtained."""
        return "lateral pendulum (App. B): T < sqrt(32 xi1limit / b), eq. 10"

    def T_max(self, stride: float) -> float:
        """Eq. (10) [s], at any stride >= 0 [m]."""
        _positive("stride", stride, allow_zero=True)
        return self.pace.T_max


@dataclass(frozen=True)
class DiagonalPendulumLimit(PeriodLimit):
    """Trot: the calibrated diagonal pendulum, or for point feet the pace cap.

    Attributes:
        gait: Gait name.
        trot: The calibrated pendulum, or None for a robot without soles.
        cap: The pace limit that caps a trot on point feet (:data:`TROT_CAP_RULE_POINT_FEET`).
        reason: Why ``trot`` is None (``""`` when it is given).
        criterion: ``StabilityCriterion.DIAGONAL_PENDULUM``.
    """

    gait: str
    trot: TrotStability | None
    cap: PaceStability
    reason: str = ""
    criterion: StabilityCriterion = StabilityCriterion.DIAGONAL_PENDULUM

    @property
    def rule(self) -> str:
        """How the limit is obtained (diagonal pendulum or the point-feet rule)."""
        if self.trot is not None:
            return "diagonal pendulum, tolerance calibrated on T_max(S = 0)"
        return TROT_CAP_RULE_POINT_FEET

    @property
    def T_max_at_S0(self) -> float:
        """Maximum period at S = 0 [s]: the calibration input, or the point-feet cap."""
        return self.trot.T_max_at_S0 if self.trot is not None else self.cap.T_max

    def T_max(self, stride: float) -> float:
        """The pendulum's :math:`T_{max}(S)` [s], or the cap, at a stride >= 0 [m]."""
        if self.trot is None:
            _positive("stride", stride, allow_zero=True)
            return self.cap.T_max
        return self.trot.T_max(stride)

    def max_stable_stride(self, period: float) -> float:
        """Largest stable stride at a period [m] (-1 if none, ``inf`` if any).

        Args:
            period: Period T [s], > 0.
        """
        if self.trot is not None:
            return self.trot.max_stable_stride(period)
        return super().max_stable_stride(period)


@dataclass(frozen=True)
class PitchPendulumLimit(PeriodLimit):
    """Bound: eq. (10) of the pitch pendulums, stride independent.

    Attributes:
        gait: Gait name.
        bound: The fore and hind pendulums and their limits.
        criterion: ``StabilityCriterion.PITCH_PENDULUM``.
    """

    gait: str
    bound: BoundStability
    criterion: StabilityCriterion = StabilityCriterion.PITCH_PENDULUM

    @property
    def rule(self) -> str:
        """How the limit is obtained."""
        return (
            "pitch pendulum about the fore and hind support lines (App. B in the pitch plane): "
            "T < sqrt(32 xi_limit / b), eq. 10; xi_limit assumed equal to pace's"
        )

    def T_max(self, stride: float) -> float:
        """Eq. (10) with the pitch ``b`` [s], at any stride >= 0 [m]."""
        _positive("stride", stride, allow_zero=True)
        return self.bound.T_max


@dataclass(frozen=True, eq=False)
class StaticMarginLimit(PeriodLimit):
    """A static walk: stable where the static stability margin is positive, at every period.

    The margin is :func:`planners.static_margin.static_margin` of the walk the planner plans,
    computed when first asked for a stride and kept (the :data:`MAX_KEPT_MARGINS` most recently
    asked strides: a report asks for ~50). It does not depend on the period, so
    :meth:`T_max` is ``inf`` at a stride whose margin is positive and 0 at one whose margin is
    not. :meth:`max_stable_stride` scans the strides ``0, step, 2 step, ...`` until the legs cannot
    make them (then the reach, not the stability, bounds the stride: ``inf``) and bisects the
    first step at which the margin stops being positive down to ``step / 64``.

    Attributes:
        gait: Gait name.
        robot: The robot.
        duty_factor: The gait's duty factor.
        step: Stride step of the scan [m] (default a sixteenth of the leg length).
        criterion: ``StabilityCriterion.STATIC_MARGIN``.
    """

    gait: str
    robot: Robot
    duty_factor: float
    step: float
    criterion: StabilityCriterion = StabilityCriterion.STATIC_MARGIN
    _margins: dict = field(default_factory=dict, repr=False)
    _stride_limit: list = field(default_factory=list, repr=False)

    @property
    def rule(self) -> str:
        """How the limit is obtained."""
        return (
            "static walk: the static stability margin of the support polygon must stay > 0 over "
            "the cycle (period independent)"
        )

    @property
    def margins(self) -> Mapping[float, StaticMargin]:
        """The margins kept, stride [m] -> :class:`StaticMargin` (read only; class docstring)."""
        return MappingProxyType(self._margins)

    def margin(self, stride: float) -> StaticMargin:
        """The static margin of the planned walk at a stride (computed once per stride).

        Args:
            stride: Stride S [m], >= 0.

        Raises:
            UnreachableTarget: If the legs cannot make the stride.
        """
        S = _positive("stride", stride, allow_zero=True)
        found = self._margins.pop(S, None)  # re-inserted last: the least recently used go first
        if found is None:
            found = static_margin(self.robot, S, gait=self.gait, duty_factor=self.duty_factor)
            while len(self._margins) >= MAX_KEPT_MARGINS:
                del self._margins[next(iter(self._margins))]
        self._margins[S] = found
        return found

    def T_max(self, stride: float) -> float:
        """``inf`` if the margin at the stride is positive, else 0 [s]."""
        return math.inf if self.margin(stride).stable else 0.0

    def is_stable(self, period: float, stride: float) -> bool:
        """Whether the margin at the stride is positive (every period alike).

        Args:
            period: Period T [s], > 0.
            stride: Stride S [m], >= 0.
        """
        _positive("period", period)
        return self.margin(stride).stable

    def max_stable_stride(self, period: float) -> float:
        """Largest stride below which every stride is statically stable [m] (class docstring).

        Args:
            period: Period T [s], > 0 (the result does not depend on it).
        """
        _positive("period", period)
        if not self._stride_limit:
            self._stride_limit.append(self._scan())
        return self._stride_limit[0]

    def _stable(self, stride: float) -> bool | None:
        try:
            return self.margin(stride).stable
        except UnreachableTarget:
            return None

    def _scan(self) -> float:
        if not self._stable(0.0):
            return -1.0
        k = 1
        while k * self.step <= _MAX_STRIDE:
            ok = self._stable(k * self.step)
            if ok is None:
                return math.inf  # the legs cannot make this stride: the reach bounds it
            if not ok:
                lo, hi = (k - 1) * self.step, k * self.step
                while hi - lo > self.step / 64.0:
                    mid = 0.5 * (lo + hi)
                    if self._stable(mid):
                        lo = mid
                    else:
                        hi = mid
                return lo
            k += 1
        return math.inf


@dataclass(frozen=True)
class NoCriterion(PeriodLimit):
    """A gait whose record states why it has no stability criterion.

    Attributes:
        gait: Gait name.
        reason: The record's one-line reason.
        criterion: None.
    """

    gait: str
    reason: str
    criterion: None = None

    @property
    def rule(self) -> str:
        """The reason there is no criterion."""
        return f"no stability criterion: {self.reason}"

    def T_max(self, stride: float) -> float:
        """Never a number: the gait has no criterion.

        Raises:
            InvalidInput: Always, with the record's reason.
        """
        raise InvalidInput("gait", f"{self.gait} has no stability criterion: {self.reason}")


@dataclass(frozen=True)
class _Inputs:
    robot: Robot
    xi_limit: float
    trot_T_max_at_S0: float
    bound_xi_limit: float
    pace: PaceStability


def _lateral(record: GaitRecord, inp: _Inputs) -> PeriodLimit:
    return LateralPendulumLimit(gait=record.name, pace=inp.pace)


def _diagonal(record: GaitRecord, inp: _Inputs) -> PeriodLimit:
    if inp.robot.sole is None:
        return DiagonalPendulumLimit(
            gait=record.name, trot=None, cap=inp.pace, reason=TROT_CAP_RULE_POINT_FEET
        )
    pair = record.pair(0)
    legs = (inp.robot.legs[pair[0]], inp.robot.legs[pair[1]])
    trot = trot_stability(inp.robot, T_max_at_S0=inp.trot_T_max_at_S0, support_legs=legs)
    return DiagonalPendulumLimit(gait=record.name, trot=trot, cap=inp.pace)


def _pitch(record: GaitRecord, inp: _Inputs) -> PeriodLimit:
    bound = bound_stability(inp.robot, xi_limit=inp.bound_xi_limit, beyond_saddle="none")
    return PitchPendulumLimit(gait=record.name, bound=bound)


def _static(record: GaitRecord, inp: _Inputs) -> PeriodLimit:
    from planners.wholebody import leg_length

    return StaticMarginLimit(
        gait=record.name,
        robot=inp.robot,
        duty_factor=record.duty_factor,
        step=leg_length(inp.robot) / 16.0,
    )


_CRITERIA: dict[StabilityCriterion, Callable[[GaitRecord, _Inputs], PeriodLimit]] = {
    StabilityCriterion.LATERAL_PENDULUM: _lateral,
    StabilityCriterion.DIAGONAL_PENDULUM: _diagonal,
    StabilityCriterion.PITCH_PENDULUM: _pitch,
    StabilityCriterion.STATIC_MARGIN: _static,
}
"""How each criterion of :class:`planners.gaits.StabilityCriterion` is evaluated."""


@dataclass(frozen=True)
class GaitStability:
    """The stability limits of every registered gait of a robot, for the sweeps and the report.

    Attributes:
        limits: Gait name -> its :class:`PeriodLimit` (one per record of
            :data:`planners.gaits.GAITS`, or of the records given to :func:`gait_stability`).
    """

    limits: Mapping[str, PeriodLimit]

    def limit(self, gait: str) -> PeriodLimit:
        """The limit of a gait.

        Args:
            gait: A gait name.

        Raises:
            UnknownGait: If the gait is not among :attr:`limits`.
        """
        if gait not in self.limits:
            raise UnknownGait(gait, tuple(self.limits))
        return self.limits[gait]

    def rule(self, gait: str) -> str:
        """One line: how the gait's limit is obtained, or why it has none."""
        return self.limit(gait).rule

    def T_max(self, gait: str, stride: float) -> float:
        """Maximum stable period of a gait at a stride [s] (``inf``: every period).

        Args:
            gait: A gait name.
            stride: Stride S [m], >= 0.

        Raises:
            UnknownGait: For a gait that is not registered.
            InvalidInput: For a gait without a criterion (with its reason), or a bad stride.
        """
        return self.limit(gait).T_max(stride)

    def is_stable(self, gait: str, period: float, stride: float) -> bool:
        """Whether the period is within the gait's stability limit at the stride.

        Args:
            gait: A gait name.
            period: Period T [s].
            stride: Stride S [m], >= 0.
        """
        return self.limit(gait).is_stable(period, stride)

    def max_stable_stride(self, gait: str, period: float) -> float:
        """Largest stride at which the period is stable [m] (-1 if none, ``inf`` if any).

        Args:
            gait: A gait name.
            period: Period T [s], > 0.
        """
        return self.limit(gait).max_stable_stride(period)

    # ---- the paper's two named models (sec. 4.2, 4.3), as the report's sections use them

    def _first(self, kind: type[PeriodLimit]) -> PeriodLimit:
        for lim in self.limits.values():
            if isinstance(lim, kind):
                return lim
        raise InvalidInput("gaits", f"no registered gait has a {kind.__name__}")

    @property
    def pace(self) -> PaceStability:
        """The lateral (pace) pendulum's limit, stride independent."""
        lim = self._first(LateralPendulumLimit)
        assert isinstance(lim, LateralPendulumLimit)
        return lim.pace

    @property
    def trot(self) -> TrotStability | None:
        """The diagonal (trot) pendulum, or None for a robot without soles."""
        lim = self._first(DiagonalPendulumLimit)
        assert isinstance(lim, DiagonalPendulumLimit)
        return lim.trot

    @property
    def trot_reason(self) -> str:
        """Why :attr:`trot` is None (``""`` when it is given)."""
        lim = self._first(DiagonalPendulumLimit)
        assert isinstance(lim, DiagonalPendulumLimit)
        return lim.reason

    @property
    def trot_T_max_at_S0(self) -> float:
        """Trot's maximum period at S = 0 [s]: the calibration input, or the point-feet cap."""
        lim = self._first(DiagonalPendulumLimit)
        assert isinstance(lim, DiagonalPendulumLimit)
        return lim.T_max_at_S0

    @property
    def trot_rule(self) -> str:
        """How trot's stability limit is obtained (diagonal pendulum or the point-feet rule)."""
        return self._first(DiagonalPendulumLimit).rule


def gait_stability(
    robot: Robot,
    *,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    trot_T_max_at_S0: float = TROT_T_MAX_S0_PAPER,
    bound_xi_limit: float | None = None,
    records: Iterable[GaitRecord] | None = None,
) -> GaitStability:
    """Stability limits of every registered gait of a robot (module docstring).

    Each record's criterion is evaluated by the function :data:`_CRITERIA` maps it to; a record
    without a criterion gets a :class:`NoCriterion` carrying its reason. Never raises for
    ``xi_limit`` beyond a saddle (``T_max_exact`` is then None) nor for point feet (trot is then
    capped by the pace limit). The static margin of a static walk is computed when first asked.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        xi_limit: Pace limit angle [rad] (input; paper 10°).
        trot_T_max_at_S0: Trot maximum period at S = 0 [s] (input; paper 0.8 s); not used for a
            robot without soles.
        bound_xi_limit: Limit angle of bound's pitch pendulums [rad]; default ``xi_limit`` (an
            assumption: the paper has no bound experiment).
        records: The gaits to evaluate; default every record of :data:`planners.gaits.GAITS`.

    Raises:
        InvalidInput: If xi_limit, bound_xi_limit or trot_T_max_at_S0 is out of range.
    """
    pace = pace_stability(robot, xi_limit=xi_limit, beyond_saddle="none")
    inputs = _Inputs(
        robot=robot,
        xi_limit=pace.xi_limit,
        trot_T_max_at_S0=_positive("trot_T_max_at_S0", trot_T_max_at_S0),
        bound_xi_limit=pace.xi_limit
        if bound_xi_limit is None
        else _positive("bound_xi_limit", bound_xi_limit),
        pace=pace,
    )
    limits: dict[str, PeriodLimit] = {}
    for record in GAITS.values() if records is None else records:
        if record.stability is None:
            limits[record.name] = NoCriterion(gait=record.name, reason=record.no_stability_reason)
        else:
            limits[record.name] = _CRITERIA[record.stability](record, inputs)
    return GaitStability(limits=MappingProxyType(limits))


# ---- the verdict on one walk (plan, sweep, API: the summary of planners.wholebody) ---------------

_CRITERION_WORDS = {
    StabilityCriterion.LATERAL_PENDULUM: "pendulum",
    StabilityCriterion.DIAGONAL_PENDULUM: "pendulum",
    StabilityCriterion.PITCH_PENDULUM: "pitch-pendulum",
    StabilityCriterion.STATIC_MARGIN: "static-margin",
}


def walk_verdict(
    stability: GaitStability,
    gait: str,
    period: float,
    stride: float,
    duty_factor: float | None = None,
) -> StabilityVerdict:
    """The stability verdict on one walk by its gait's criterion.

    The criteria are those of :func:`gait_stability` (the report's): a period is stable when
    ``T <= T_max(S)`` (:meth:`PeriodLimit.is_stable`). A walk whose duty factor differs from the
    gait record's gets no verdict (``stable`` None): the pendulum limits are derived for the
    record's support phases (two legs down for half a period), the static margin for the record's
    duty factor.

    Args:
        stability: The robot's limits, from :func:`gait_stability`.
        gait: Gait name.
        period: Period T [s], > 0.
        stride: Stride S [m], >= 0.
        duty_factor: The walk's duty factor; None: the record's.

    Returns:
        The verdict; ``stable`` None with the reason when the gait has no criterion.

    Raises:
        UnknownGait: If ``gait`` is not among the limits.
        InvalidInput: If the period is not positive or the stride is negative.
    """
    lim = stability.limit(gait)
    T, S = _positive("period", period), _positive("stride", stride, allow_zero=True)
    if isinstance(lim, NoCriterion):
        return StabilityVerdict(stable=None, text=f"no criterion: {lim.reason}", rule=lim.rule)
    record = GAITS.get(gait)
    if (
        duty_factor is not None
        and record is not None
        and abs(duty_factor - record.duty_factor) > 1e-12
    ):
        reason = (
            f"the {gait} criterion holds at the gait's duty factor {record.duty_factor:g}; this "
            f"walk has {duty_factor:g}"
        )
        return StabilityVerdict(stable=None, text=f"no criterion: {reason}", rule=reason)
    assert lim.criterion is not None  # every limit but NoCriterion names its criterion
    what = f"the {gait} {_CRITERION_WORDS[lim.criterion]} criterion"
    if isinstance(lim, StaticMarginLimit):
        try:
            m = lim.margin(S)
        except UnreachableTarget as exc:
            reason = f"the static margin at S = {S:g} m cannot be computed: {exc}"
            return StabilityVerdict(stable=None, text=f"no criterion: {reason}", rule=lim.rule)
        ok = m.stable
        sign = ">" if ok else "<="
        detail = f"margin {m.margin:.4g} m {sign} 0 at S = {S:g} m, any period"
    else:
        ok = lim.is_stable(T, S)
        T_max = lim.T_max(S)
        detail = f"T = {T:g} s {'<=' if ok else '>'} T_max = {T_max:.4f} s at S = {S:g} m"
        if isinstance(lim, DiagonalPendulumLimit) and lim.trot is None:
            detail += "; point feet: the pace cap of eq. 10"
    return StabilityVerdict(
        stable=bool(ok),
        text=f"{'stable' if ok else 'unstable'} by {what} ({detail})",
        T_max=lim.T_max(S),
        rule=lim.rule,
    )


def stability_judge(
    robot: Robot,
    *,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    trot_T_max_at_S0: float = TROT_T_MAX_S0_PAPER,
) -> StabilityJudge:
    r"""The ``stability=`` argument of :func:`planners.wholebody.plan_and_solve` for a robot.

    Evaluates :func:`gait_stability` once, with the report's inputs (defaults: the paper's
    experimental :math:`\xi_{1limit} = 10°` and trot :math:`T_{max}(S = 0) = 0.8` s), so that
    ``plan`` and the report's stability section agree; each call then judges one plan by
    :func:`walk_verdict`.

    Args:
        robot: The robot the walks are planned for.
        xi_limit: Pace limit angle [rad] (input; paper 10°).
        trot_T_max_at_S0: Trot maximum period at S = 0 [s] (input; paper 0.8 s).

    Raises:
        InvalidInput: If xi_limit or trot_T_max_at_S0 is out of range.
    """
    stab = gait_stability(robot, xi_limit=xi_limit, trot_T_max_at_S0=trot_T_max_at_S0)

    def judge(plan: WalkPlan) -> StabilityVerdict:
        return walk_verdict(
            stab, plan.gait.name, plan.spec.period, plan.spec.stride, plan.gait.duty_factor
        )

    return judge

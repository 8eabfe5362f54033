r"""Stability criterion of the dynamic walk: the maximum period of each gait (sec. 4).

The roll motion is an inverted pendulum that must not fall during a support phase (sec. 4.1);
the longer the period, the larger the roll amplitude, so each gait has a maximum period
:math:`T_{max}`.

* **Pace** (sec. 4.3, App. B): :math:`\ddot\xi_1 = a\xi_1 - b` (eq. 8). The steady walk stays
  below the limit angle :math:`\xi_{1limit}` while :math:`T < \sqrt{32\xi_{1limit}/b}` (eq. 10,
  the "b dominant" approximation) or, from the exact steady solution of eq. (8), while
  :math:`\xi_{1max}(T) = (b/a)(1 - 1/\cosh(\sqrt a T/4)) < \xi_{1limit}`. The limit angle is the
  paper's **experimental input** :math:`\xi_{1limit} = 10°`. The gait's stability limit used by
  the other criteria is eq. (10), the paper's own criterion.
* **Trot** (sec. 4.2): the pendulum about the diagonal support line of
  :class:`planners.pendulum.TrotPendulum`. Its one tolerance (the limit angle) is calibrated on
  the paper's **experimental input** :math:`T_{max}(S = 0) = 0.8` s; :math:`T_{max}(S)` at any
  other stride (paper: 0.6 s at 6 cm) is then a prediction.
* **Crawl** (static walk, :math:`\alpha = 0.75`): three legs are always on the floor, the body is
  statically supported and no roll pendulum limits the period: :math:`T_{max} = \infty` (whether
  the centre of mass stays supported is checked by the full dynamics, not here).

Every parameter (``a``, ``b``, inertias, heights) is computed with Pinocchio from the robot at
its neutral configuration (legs straight and vertical, the App. B idealisation that the paper's
Collie-2 numbers use) by :mod:`planners.pendulum`, for any robot: the pace pendulum takes each
leg's first joint as its hip roll (abduction) joint (:func:`planners.wholebody.pace_pendulum`),
and the support pairs are given by the robot's leg roles (``robot.legs`` is ordered fore-right,
hind-right, fore-left, hind-left).

**Robots without an exact pace limit.** When the saddle :math:`b/a` lies at or below
:math:`\xi_{1limit}` (eq. 9 violated; e.g. several point-foot robots with the assumed 10°), the
exact steady amplitude :math:`(b/a)(1 - 1/\cosh(\sqrt a T/4))` stays below :math:`\xi_{1limit}`
at every period, so the exact model gives no finite :math:`T_{max}`:
:attr:`PaceStability.T_max_exact` is None with the reason. Eq. (10), the limit used, exists for
every robot with :math:`b > 0`.

**Point feet in trot.** The diagonal pendulum's one tolerance comes from the sole's width (the
uncertain pivot line) calibrated on a measured :math:`T_{max}(S = 0)`; with point feet (no
``robot.sole``) it is not defined, and :class:`GaitStability` caps trot with a documented rule
instead: the pace :math:`T_{max}` of eq. (10), stride independent
(:data:`TROT_CAP_RULE_POINT_FEET`). Two-leg support with the body's lateral sway balancing the
moment about the support line is common to both gaits, and App. B's lateral pendulum is the one
roll model every robot has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from planners.pendulum import (
    PACE_XI1_LIMIT_PAPER,
    TROT_T_MAX_S0_PAPER,
    PacePendulum,
    TrotPendulum,
    trot_pendulum_parameters,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownGait
from quadruped_dyn.robot import Robot

__all__ = [
    "TROT_CAP_RULE_POINT_FEET",
    "GaitStability",
    "PaceStability",
    "TrotStability",
    "gait_stability",
    "pace_stability",
    "trot_stability",
]


TROT_CAP_RULE_POINT_FEET = (
    "point feet: the diagonal pendulum needs soles, so trot is capped at the pace T_max of eq. 10 "
    "(assumed, stride independent)"
)
"""The stability rule of trot for robots without soles (module docstring)."""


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


def _positive_or_zero(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"{value!r} is not a number") from None
    if not math.isfinite(x) or x < 0.0:
        raise InvalidInput(name, f"{value!r}; must be finite and >= 0")
    return x


def _positive(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"{value!r} is not a number") from None
    if not math.isfinite(x) or x <= 0.0:
        raise InvalidInput(name, f"{value!r}; must be finite and > 0")
    return x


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
        xi_limit: Limit angle :math:`\xi_{1limit}` [rad], > 0; default the paper's experimental
            10° (an input, not a result; for robots other than Collie-2 an assumption).
        support_legs: The lateral support pair; default the robot's fore-right and hind-right
            legs (``robot.legs[:2]``).
        q: Configuration, shape (nq,), with level soles and hips; default the neutral one (legs
            straight and vertical, the paper's App. B setting).
        beyond_saddle: What to do when :math:`\xi_{1limit} \ge b/a` (eq. 9 violated):
            ``"raise"`` (InvalidInput) or ``"none"`` (``T_max_exact`` None, with the reason).

    Raises:
        InvalidInput: If xi_limit is not positive, or with ``beyond_saddle="raise"`` not below
            b/a.
        UnknownLeg: If a support leg is not one of the robot's legs.
    """
    from planners.wholebody import pace_pendulum

    xi = _positive("xi_limit", xi_limit)
    if beyond_saddle not in ("raise", "none"):
        raise InvalidInput("beyond_saddle", f"{beyond_saddle!r}; valid: 'raise', 'none'")
    legs = _pair(robot, support_legs, (0, 1))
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
        T_max_at_S0: Maximum period at stride 0 [s], > 0; default the paper's experimental 0.8 s
            (an input: the one tolerance of the model is calibrated on it).
        support_legs: The diagonal support pair; default the fore-right and hind-left legs
            (``robot.legs[0]``, ``robot.legs[3]``).

    Raises:
        InvalidInput: If the robot has no soles or T_max_at_S0 is not positive.
        UnknownLeg: If a support leg is not one of the robot's legs.
    """
    T0 = _positive("T_max_at_S0", T_max_at_S0)
    if robot.sole is None:
        raise InvalidInput("robot.sole", "the trot pendulum needs soles (hx, hy)")
    legs = _pair(robot, support_legs, (0, 3))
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
class GaitStability:
    """The stability limits of all gaits of a robot, for the sweeps.

    Attributes:
        pace: Pace limit (stride independent).
        trot: Trot limit (stride dependent), or None for a robot without soles, whose trot is
            capped by :data:`TROT_CAP_RULE_POINT_FEET` (the pace :math:`T_{max}` of eq. 10).
        trot_reason: Why ``trot`` is None (``""`` when it is given).
    """

    pace: PaceStability
    trot: TrotStability | None
    trot_reason: str = ""

    @property
    def trot_T_max_at_S0(self) -> float:
        """Trot's maximum period at S = 0 [s]: the calibration input, or the point-feet cap."""
        return self.trot.T_max_at_S0 if self.trot is not None else self.pace.T_max

    @property
    def trot_rule(self) -> str:
        """How trot's stability limit is obtained (diagonal pendulum or the point-feet rule)."""
        if self.trot is not None:
            return "diagonal pendulum, tolerance calibrated on T_max(S = 0)"
        return TROT_CAP_RULE_POINT_FEET

    def T_max(self, gait: str, stride: float) -> float:
        """Maximum stable period of a gait at a stride [s] (``inf`` for the static crawl).

        Args:
            gait: ``"trot"``, ``"pace"`` or ``"crawl"``.
            stride: Stride S [m], >= 0.

        Raises:
            UnknownGait: For another gait.
        """
        if gait == "pace":
            return self.pace.T_max
        if gait == "trot":
            if self.trot is None:
                _positive_or_zero("stride", stride)
                return self.pace.T_max
            return self.trot.T_max(stride)
        if gait == "crawl":
            return math.inf
        raise UnknownGait(gait, ("crawl", "pace", "trot"))

    def is_stable(self, gait: str, period: float, stride: float) -> bool:
        """Whether the period is within the gait's stability limit, T <= T_max(S).

        Args:
            gait: ``"trot"``, ``"pace"`` or ``"crawl"``.
            period: Period T [s].
            stride: Stride S [m], >= 0.
        """
        return float(period) <= self.T_max(gait, stride) * (1.0 + 1e-12)

    def max_stable_stride(self, gait: str, period: float) -> float:
        """Largest stride at which the period is stable [m] (-1 if none, ``inf`` if any).

        Args:
            gait: ``"trot"``, ``"pace"`` or ``"crawl"``.
            period: Period T [s], > 0.
        """
        if gait == "trot" and self.trot is not None:
            return self.trot.max_stable_stride(period)
        _positive("period", period)
        return math.inf if self.is_stable(gait, period, 0.0) else -1.0


def gait_stability(
    robot: Robot,
    *,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    trot_T_max_at_S0: float = TROT_T_MAX_S0_PAPER,
) -> GaitStability:
    """Stability limits of pace, trot and crawl of a robot (module docstring).

    Never raises for ``xi_limit`` beyond the pace saddle (``pace.T_max_exact`` is then None) nor
    for point feet (``trot`` is then None and trot is capped by the pace limit).

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        xi_limit: Pace limit angle [rad] (input; paper 10°).
        trot_T_max_at_S0: Trot maximum period at S = 0 [s] (input; paper 0.8 s); not used for a
            robot without soles.

    Raises:
        InvalidInput: If xi_limit or trot_T_max_at_S0 is not positive.
    """
    pace = pace_stability(robot, xi_limit=xi_limit, beyond_saddle="none")
    T0 = _positive("trot_T_max_at_S0", trot_T_max_at_S0)
    if robot.sole is None:
        return GaitStability(pace=pace, trot=None, trot_reason=TROT_CAP_RULE_POINT_FEET)
    return GaitStability(pace=pace, trot=trot_stability(robot, T_max_at_S0=T0))

r"""Maximum-speed criterion (sec. 5): analytic (eq. 12-19) and from the full dynamics.

**Analytic.** The swing actuator (hip pitch) must deliver the inertial torque
:math:`U_{max} = 48JS/(lT^2)` (eq. 12) below :math:`U_{limit}`, so
:math:`S \le U_{limit} l T^2/(48J)` (eq. 13) and :math:`V_G \le U_{limit} l T/(24J)` (eq. 15);
the robot is of type a when
:math:`S_{max}` at :math:`T_{max}` (eq. 14) is below the structural limit :math:`2l` (eq. 16), and
reaches eq. (17) at :math:`T_{max}`; else of type b with eq. (18)-(19). The robot's values come
from Pinocchio, for any robot: the hip pitch joint of a leg is its second joint
(``robot.leg_joints[leg][1]``, after the hip roll / abduction joint); :math:`J` is the swinging
leg's inertia about that joint's axis at the neutral configuration
(:func:`planners.pendulum.swing_leg_inertia`, the joint-space inertia of ``crba``), :math:`l`
the leg's maximal sagittal reach from that axis to the foot (:func:`planners.wholebody.leg_length`;
for a leg straight at its zero angles, Collie-2's included, the neutral-pose distance from the
hip pitch axis to the sole), :math:`U_{limit}` that joint's effort limit
(``robot.torque_limits``). The formulas are :func:`planners.swing.max_speed_analysis`.

**Numeric.** For a gait and period, the largest stride whose whole-body walk is feasible: the QP
torques of every sample stay within the torque limits with all contact conditions holding
(``plan_and_solve(...).summary.feasible``), and the period is stable for that stride
(:class:`~quadruped_dyn.analysis.criteria.stability.GaitStability`). It is found by bisection on the
stride. Bisection assumes that feasibility is monotone in the stride (a longer stride asks for
larger swing accelerations and larger support-leg moments); that is the physics of eq. (12) and
App. D (c), but it is not proven for the full dynamics: a non-monotone feasibility set would make
the bisection return one of its boundaries, not necessarily the largest. The result is bracketed
to ``tol``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from planners.pendulum import swing_leg_inertia
from planners.swing import MaxSpeedAnalysis, max_speed_analysis
from quadruped_dyn.exceptions import InvalidInput, QuadrupedDynError, UnknownLeg
from quadruped_dyn.robot import Robot
from quadruped_dyn.validation import positive_real

__all__ = [
    "MaxStrideResult",
    "RobotSpeedParameters",
    "analytic_max_speed",
    "hip_pitch_joint",
    "leg_length",
    "max_feasible_stride",
    "max_stride_params",
    "max_stride_point",
    "robot_speed_parameters",
    "swing_torque_limit",
]


def _leg(robot: Robot, leg: str | None) -> str:
    if leg is None:
        return robot.legs[0]
    if leg not in robot.legs:
        raise UnknownLeg(leg, robot.legs)
    return leg


def hip_pitch_joint(robot: Robot, leg: str | None = None) -> str:
    """Name of a leg's hip pitch joint: its second joint, ``robot.leg_joints[leg][1]``.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        leg: Leg name; default the first leg (fore-right).

    Raises:
        UnknownLeg: If the leg does not exist.
        InvalidInput: If the leg has fewer than 2 joints or that joint is not actuated.
    """
    leg = _leg(robot, leg)
    joints = robot.leg_joints[leg]
    if len(joints) < 2:
        raise InvalidInput("leg", f"leg {leg} has joints {joints}; no hip pitch (second) joint")
    name = joints[1]
    if name not in robot.actuated_joints:
        raise InvalidInput("leg", f"the hip pitch joint {name!r} of leg {leg} is not actuated")
    return name


def leg_length(robot: Robot, leg: str | None = None) -> float:
    r"""Length :math:`l` of a leg: its maximal sagittal reach from the hip pitch axis [m].

    :func:`planners.wholebody.leg_length`: the leg stretched straight in the plane normal to the
    hip pitch axis, from the joint placements at the neutral configuration. For a leg straight
    at zero (Collie-2: legs straight and vertical) it is the distance from the hip pitch axis to
    the sole.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        leg: Leg name; default the first leg (fore-right).

    Raises:
        UnknownLeg: If the leg does not exist.
        InvalidInput: If it has no hip pitch joint.
    """
    from planners.wholebody import leg_length as reach

    leg = _leg(robot, leg)
    hip_pitch_joint(robot, leg)
    return float(reach(robot, leg))


def swing_torque_limit(robot: Robot, leg: str | None = None) -> float:
    """:math:`U_{limit}`: torque limit of the hip pitch joint that swings the leg [N·m].

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        leg: Leg name; default the first leg (fore-right).

    Raises:
        UnknownLeg: If the leg does not exist.
        InvalidInput: If it has no actuated hip pitch joint.
    """
    name = hip_pitch_joint(robot, leg)
    return float(robot.torque_limits[robot.actuated_joints.index(name)])


@dataclass(frozen=True)
class RobotSpeedParameters:
    """The robot's values entering sec. 5.

    Attributes:
        J: Swinging leg's inertia about the hip pitch axis [kg m²].
        l: Leg length, hip pitch axis to sole [m].
        U_limit: Hip pitch torque limit [N·m].
        leg: The leg they were computed for.
    """

    J: float
    l: float  # noqa: E741 (the paper's symbol)
    U_limit: float
    leg: str


def robot_speed_parameters(robot: Robot, leg: str | None = None) -> RobotSpeedParameters:
    """J, l and U_limit of a robot's leg, from Pinocchio and the URDF limits.

    J at the neutral configuration (the paper's straight leg), about the hip pitch joint
    :func:`hip_pitch_joint`.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        leg: Leg name; default the first leg (fore-right).

    Raises:
        UnknownLeg: If the leg does not exist.
        InvalidInput: If it has no actuated hip pitch joint.
    """
    leg = _leg(robot, leg)
    return RobotSpeedParameters(
        J=swing_leg_inertia(robot, leg, hip_pitch_joint=hip_pitch_joint(robot, leg)),
        l=leg_length(robot, leg),
        U_limit=swing_torque_limit(robot, leg),
        leg=leg,
    )


def analytic_max_speed(robot: Robot, *, T_max: float, leg: str | None = None) -> MaxSpeedAnalysis:
    r"""Sec. 5 for a robot: :math:`S_{max}`, :math:`V_{Gmax}`, type, eq. (18) period.

    Args:
        robot: A :class:`~quadruped_dyn.robot.Robot`.
        T_max: Maximum stable period [s], > 0 (sec. 4; the paper uses 0.8 s, trot at S = 0).
        leg: The leg whose J, l, U_limit are used (all legs are alike, assumption 7); default
            the first leg (fore-right).

    Raises:
        InvalidInput: If T_max is not positive.
    """
    p = robot_speed_parameters(robot, leg)
    return max_speed_analysis(p.U_limit, p.J, p.l, T_max)


@dataclass(frozen=True)
class MaxStrideResult:
    """Largest feasible and stable stride of a gait at one period.

    Attributes:
        stride: Largest stride found feasible [m] (0 if none).
        upper: Smallest stride found infeasible [m], or the bracket's top if all were feasible.
        limited_by: ``"bracket"`` (feasible up to the search's top), ``"stability"`` (the
            stability limit binds before the dynamics), ``"dynamics"`` (torque or contact
            conditions), or ``"unstable"`` (the period is not stable at any stride).
        evaluations: Number of whole-body walks computed.
        failure: The first failing condition at ``upper`` (``""`` if none), e.g.
            ``"torque_limit FR_hip_pitch"``.
    """

    stride: float
    upper: float
    limited_by: str
    evaluations: int
    failure: str


def max_feasible_stride(
    is_feasible: Callable[[float], tuple[bool, str]],
    *,
    s_max: float,
    tol: float,
    s_stable: float = math.inf,
) -> MaxStrideResult:
    r"""Bisection on the stride for the largest one that ``is_feasible`` accepts.

    The search is on :math:`[0, \min(s_{max}, s_{stable})]`: strides beyond ``s_stable`` are
    unstable (sec. 4). The top is tried first, then bisection to ``tol`` (module docstring:
    feasibility is assumed monotone in the stride); stride 0 is tried only when no stride of the
    bracket was found feasible (then the answer is 0 either way, ``"dynamics"`` with the failure
    at 0 if 0 fails too). Before, 0 was tried second, one walk more on every bracket whose top
    fails; a robot that cannot walk even at 0 now costs the whole bisection.

    Args:
        is_feasible: Stride [m] -> (feasible, failure description). Errors of the project
            (:class:`~quadruped_dyn.exceptions.QuadrupedDynError`, e.g. an unreachable foot
            target) count as infeasible.
        s_max: Top of the search bracket [m], > 0.
        tol: Width of the final bracket [m], > 0.
        s_stable: Largest stable stride [m] (``inf`` if the stability does not bind; negative
            if the period is not stable at any stride).

    Raises:
        InvalidInput: If s_max or tol is not positive or s_stable is NaN.
    """
    s_max, tol = positive_real("s_max", s_max, unit="m"), positive_real("tol", tol, unit="m")
    if math.isnan(s_stable):
        raise InvalidInput(
            "s_stable", "is NaN; must be a stride [m], or negative if none is stable"
        )
    evaluations = 0

    def check(S: float) -> tuple[bool, str]:
        nonlocal evaluations
        evaluations += 1
        try:
            return is_feasible(S)
        except QuadrupedDynError as exc:
            return False, f"{type(exc).__name__}: {str(exc).splitlines()[0]}"

    if s_stable < 0.0:
        return MaxStrideResult(0.0, 0.0, "unstable", 0, "period beyond T_max at every stride")
    top = min(s_max, s_stable)
    top_limit = "stability" if s_stable < s_max else "bracket"
    ok, why = check(top)
    if ok:
        return MaxStrideResult(top, top, top_limit, evaluations, "")
    lo, hi, fail = 0.0, top, why
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok, why = check(mid)
        if ok:
            lo = mid
        else:
            hi, fail = mid, why
    if lo == 0.0:
        ok0, why0 = check(0.0)
        if not ok0:
            return MaxStrideResult(0.0, 0.0, "dynamics", evaluations, why0)
    return MaxStrideResult(lo, hi, "dynamics", evaluations, fail)


def max_stride_params(walk: dict, *, s_max: float, tol: float, s_stable: float = math.inf) -> dict:
    """The parameters of a max-stride sweep point (see :func:`max_stride_point`).

    Args:
        walk: The walk parameters (:func:`quadruped_dyn.analysis.sweep.walk_params`); their
            stride is ignored.
        s_max: Top of the search bracket [m], > 0.
        tol: Width of the final bracket [m], > 0.
        s_stable: Largest stable stride [m] (capped at ``s_max``; negative if none).
    """
    params = {k: v for k, v in walk.items() if k != "stride"}
    params.update(
        task="max_stride", s_max=float(s_max), tol=float(tol), s_stable=min(s_stable, s_max)
    )
    return params


def max_stride_point(params: dict) -> dict:
    """Sweep point function: the largest feasible and stable stride at one gait and period.

    Args:
        params: A point of :func:`max_stride_params`.

    Returns:
        ``stride``, ``upper`` [m], ``limited_by``, ``evaluations``, ``failure`` of
        :class:`MaxStrideResult`, ``speed`` [m/s], the walking speed at ``stride``, and ``P``
        [J/m], the energy consumption (eq. 22) of the walk at ``stride`` (NaN at stride 0).
    """
    from planners.gaits import make_gait, walking_speed
    from quadruped_dyn.analysis.sweep import describe_failure, evaluate_walk, point_robot
    from quadruped_dyn.energy import cycle_energy

    energies: dict[float, float] = {}

    def feasible(S: float) -> tuple[bool, str]:
        res = evaluate_walk({**params, "stride": float(S)})
        if res.summary.feasible and S > 0.0:
            energies[S] = cycle_energy(point_robot(params), res.trajectory).P
        return res.summary.feasible, describe_failure(res.summary)

    out = max_feasible_stride(
        feasible, s_max=params["s_max"], tol=params["tol"], s_stable=params["s_stable"]
    )
    alpha = make_gait(params["gait"]).duty_factor
    return {
        "stride": out.stride,
        "upper": out.upper,
        "limited_by": out.limited_by,
        "evaluations": out.evaluations,
        "failure": out.failure,
        "speed": float(walking_speed(out.stride, params["period"], alpha)),
        "P": energies.get(out.stride, math.nan),
    }

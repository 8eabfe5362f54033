r"""The torque a robot needs to reach a target speed: actuator sizing over the stable periods.

A steady walk at speed :math:`V_G` and period T has the stride :math:`S = V_G\alpha T` (eq. 11).
For each period of a grid, :func:`torque_for_speed` judges the walk by the gait's stability
criterion (:func:`~quadruped_dyn.analysis.criteria.stability.walk_verdict`, the report's); a
stable walk is planned and solved and sized (:func:`quadruped_dyn.sizing.size_actuators`): the
smallest uniform scale of **all** torque limits, and the hip pitch torque with the other joints
unlimited (``"hip pitch alone"``), that make every sample torque-feasible. The answer is the
stable period of the grid with the smallest all-joints scale: the actuators the speed needs, at the
best period of the grid (not a continuous optimum over T).

Beside each hip pitch need stands the analytic one of sec. 5, :math:`U_{max} = 48JS/(lT^2)`
(eq. 12, App. C: the inertial torque of the swinging leg alone), for comparison: the full dynamics
add the support leg's share and gravity. See ``docs/sizing.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planners.gaits import make_gait
from planners.pendulum import PACE_XI1_LIMIT_PAPER, TROT_T_MAX_S0_PAPER
from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters
from quadruped_dyn.analysis.criteria.stability import gait_stability, walk_verdict
from quadruped_dyn.exceptions import InvalidInput, QuadrupedDynError
from quadruped_dyn.robot import Robot
from quadruped_dyn.validation import MAX_PERIOD, MAX_STRIDE, MIN_PERIOD

__all__ = ["DEFAULT_PERIODS", "SpeedPoint", "SpeedSizing", "torque_for_speed"]

DEFAULT_PERIODS = tuple(round(0.3 + 0.05 * i, 2) for i in range(19))
"""Periods tried by default [s]: 0.3 to 1.2 s by 0.05 s."""


@dataclass(frozen=True)
class SpeedPoint:
    """One period of :func:`torque_for_speed`.

    Attributes:
        period: T [s].
        stride: S = V_G α T [m].
        stable: The stability verdict (None: no criterion).
        T_max: The criterion's maximum period at this stride [s] (None without a criterion).
        scale: Smallest uniform scale of all torque limits making every sample feasible [-]
            (NaN when not planned: unstable or not plannable; ``inf``: no scale does).
        hip_pitch: Hip pitch torque needed with the other joints unlimited [N·m] (NaN, ``inf``
            alike).
        analytic: Eq. (12), :math:`48JS/(lT^2)` [N·m].
        note: Why the point was not sized ("" when it was).
    """

    period: float
    stride: float
    stable: bool | None
    T_max: float | None
    scale: float
    hip_pitch: float
    analytic: float
    note: str = ""


@dataclass(frozen=True)
class SpeedSizing:
    """What a robot needs to walk a gait at a target speed.

    Attributes:
        robot: Robot name.
        gait: Gait name.
        speed: Target V_G [m/s].
        hip_pitch_limit: The robot's hip pitch torque limit [N·m].
        points: One :class:`SpeedPoint` per period tried.
        best: The stable, sized point with the smallest ``scale``; None when there is none.
    """

    robot: str
    gait: str
    speed: float
    hip_pitch_limit: float
    points: tuple[SpeedPoint, ...]
    best: SpeedPoint | None

    def describe(self) -> str:
        """A table per period and the answer, for people."""
        lines = [
            f"{self.robot} {self.gait} at V_G = {self.speed:g} m/s: actuators needed per period",
            f"{'T [s]':>6} {'S [m]':>7} {'stable':>6} {'T_max [s]':>9} {'scale (all)':>11} "
            f"{'hip pitch [N·m]':>15} {'eq. 12 [N·m]':>12}  note",
        ]
        for p in self.points:
            stable = {True: "yes", False: "no", None: "-"}[p.stable]
            T_max = f"{p.T_max:9.4f}" if p.T_max is not None else f"{'-':>9}"
            scale = f"{p.scale:11.4f}" if not math.isnan(p.scale) else f"{'-':>11}"
            hp = f"{p.hip_pitch:15.4g}" if not math.isnan(p.hip_pitch) else f"{'-':>15}"
            lines.append(
                f"{p.period:6.3f} {p.stride:7.4f} {stable:>6} {T_max} {scale} {hp} "
                f"{p.analytic:12.4g}  {p.note}"
            )
        if self.best is None:
            lines.append("no stable period of the grid can be sized for this speed")
        else:
            b = self.best
            lines.append(
                f"best: T = {b.period:g} s, S = {b.stride:.4g} m: all limits x {b.scale:.4f}; "
                f"hip pitch alone {b.hip_pitch:.4g} N·m (limit {self.hip_pitch_limit:g} N·m)"
            )
        return "\n".join(lines)


def torque_for_speed(
    robot: Robot,
    gait: str,
    speed: float,
    *,
    periods: Sequence[float] = DEFAULT_PERIODS,
    samples_per_cycle: int = 20,
    mu: float = 0.6,
    xi_limit: float = PACE_XI1_LIMIT_PAPER,
    trot_T_max_at_S0: float = TROT_T_MAX_S0_PAPER,
    progress: bool = False,
) -> SpeedSizing:
    """The actuators a robot needs to walk a gait at a target speed (module docstring).

    Kept in one piece: one pass over the periods of the grid, each stable one planned, solved and
    sized in turn; the steps share the robot, the judge and the running best.

    Args:
        robot: The robot.
        gait: A registered gait.
        speed: Target V_G [m/s], in (0, 80]: 80 m/s is the fastest walk a
            :class:`~planners.wholebody.WalkSpec` describes (2 m strides at α T = 0.025 s).
        periods: Periods to try [s], each in [0.05, 20] (the periods of a walk,
            :data:`~quadruped_dyn.validation.MAX_PERIOD`).
        samples_per_cycle: Samples per period of each planned walk (one cycle).
        mu: Friction coefficient.
        xi_limit: Pace limit angle [rad] (stability input; paper 10°).
        trot_T_max_at_S0: Trot maximum period at S = 0 [s] (stability input; paper 0.8 s).
        progress: Show a progress bar per planned walk.

    Returns:
        Per period the verdict and the needs, and the best stable period.

    Raises:
        InvalidInput: A speed or period out of range, no periods.
        UnknownGait: An unknown gait.
    """
    from planners.wholebody import WalkSpec, plan_and_solve
    from quadruped_dyn.sizing import ALL_JOINTS, HIP_PITCH_ALONE, default_groups, size_actuators

    fastest = MAX_STRIDE / (0.5 * MIN_PERIOD)  # 2 m strides at α T = 0.025 s: 80 m/s
    if not (isinstance(speed, int | float) and math.isfinite(speed) and 0 < speed <= fastest):
        raise InvalidInput(
            "speed", f"{speed!r} m/s; must be a finite number in (0, {fastest:g}] m/s"
        )
    Ts = [float(T) for T in periods]
    if not Ts or not all(math.isfinite(T) and MIN_PERIOD <= T <= MAX_PERIOD for T in Ts):
        raise InvalidInput(
            "periods",
            f"{list(periods)!r} s; need at least one, each in [{MIN_PERIOD:g}, {MAX_PERIOD:g}] s",
        )
    alpha = make_gait(gait).duty_factor
    stab = gait_stability(robot, xi_limit=xi_limit, trot_T_max_at_S0=trot_T_max_at_S0)
    params = robot_speed_parameters(robot)
    groups = [g for g in default_groups(robot) if g.name in (ALL_JOINTS, HIP_PITCH_ALONE)]
    points = []
    for T in Ts:
        S = speed * alpha * T
        analytic = 48.0 * params.J * S / (params.l * T**2)
        nan = math.nan
        try:
            verdict = walk_verdict(stab, gait, T, S)
        except InvalidInput as exc:  # a stride beyond what a WalkSpec accepts
            points.append(SpeedPoint(T, S, None, None, nan, nan, analytic, str(exc)))
            continue
        if verdict.stable is not True:
            note = "unstable" if verdict.stable is False else verdict.text
            points.append(SpeedPoint(T, S, verdict.stable, verdict.T_max, nan, nan, analytic, note))
            continue
        try:
            spec = WalkSpec(gait=gait, period=T, stride=S, samples_per_cycle=samples_per_cycle)
            walk = plan_and_solve(robot, spec, mu=mu, progress=progress)
        except QuadrupedDynError as exc:
            note = f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
            points.append(SpeedPoint(T, S, True, verdict.T_max, nan, nan, analytic, note))
            continue
        sizing = size_actuators(robot, walk, groups=groups, prune=True)  # exact for the scale
        hp = sizing.group(HIP_PITCH_ALONE)
        points.append(
            SpeedPoint(
                T, S, True, verdict.T_max, sizing.group(ALL_JOINTS).scale, hp.needed, analytic
            )
        )
    sized = [p for p in points if p.stable is True and np.isfinite(p.scale)]
    best = min(sized, key=lambda p: p.scale) if sized else None
    return SpeedSizing(
        robot=robot.name,
        gait=gait,
        speed=float(speed),
        hip_pitch_limit=params.U_limit,
        points=tuple(points),
        best=best,
    )

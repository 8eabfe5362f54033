r"""Whole-body trajectories of steady walks, and their torques (sec. 3, 4, 6.2.2, App. B, C).

A :class:`WalkSpec` (gait, period T, stride S, duty factor α, ...) becomes sampled ``q, v, a``
of the whole robot:

* **Contact schedule** from :mod:`planners.gaits`; speed ``V_G = S / (α T)`` (eq. 11 at α = 0.5).
* **Base**: forward at constant speed ``V_G`` (steady walk, assumptions 6-7); the body angle is
  held level (eq. 42 with ``ξ2max = 0``, the paper's choice), so roll and pitch of the base are 0.
* **Roll motion** (``roll="pendulum"``), chosen by the gait record's
  :class:`~planners.gaits.RollModel`: with the lateral pendulum (pace) the support legs tilt about
  the line through their soles as link 1 of the App. B pendulum, ``ξ1(t)`` the exact steady solution
  of eq. (8) with J, a, b computed from the robot
  (:func:`planners.pendulum.pace_pendulum_parameters`); the body (link 2) hangs level from the hip
  roll axes, so the base sways sideways by ``l1 sin ξ1`` and drops by ``l1 (1 − cos ξ1)``. In trot
  the pendulum about the diagonal support line is upright (``θ = 0``): the symmetric body's CoM lies
  on that line for every stride (both diagonal feet are displaced by ±S/2), so the planned roll is
  zero and the pendulum only sets the stability limit (:class:`planners.pendulum.TrotPendulum`). For
  **point feet** (no ankle moment at all) the pendulum condition is imposed exactly on the full
  dynamics: a lateral base sway, solved by Newton's method (analytic partials) as a periodic
  spline, makes the moment about every two-foot support line vanish (:func:`line_moment`), which
  is the inverted pendulum of sec. 3.2 with no ankle actuator, swing-leg reactions included.
  Bound's lateral fore and hind support lines get the same condition from a **fore-aft** sway (its
  pitch pendulum, kept upright by moving the body over the support line; on soles it is not
  planned). The crawl moves level at constant speed; with ``roll="shift"`` and point feet its
  body shifts into each support triangle (:mod:`planners.shift`). ``roll="none"`` holds the body
  on the straight line (the walk of sec. 3.2 that the paper shows unrealisable).
* **Feet**: a stance foot stays where it touched down, ``S/2`` ahead of its hip; a swinging foot
  follows :class:`planners.swing.SwingTrajectory` (App. C's cubic, with a lift of height ΔH)
  from lift-off to the next touch-down. Feet are kept level (sole parallel to the floor).
* **Joints** by inverse kinematics (Newton on each leg's own Jacobian; all samples of a walk at
  once by :mod:`planners.leg_batch` where the leg chains allow, else sample by sample with
  Pinocchio, the same iterates to ~1e-14), and joint
  velocities and accelerations by exact differential kinematics:
  ``J_leg q̇_leg = ṗ_foot − J_base v_base`` and
  ``J_leg q̈_leg = p̈_foot − J_base a_base − h(q, v)``, with the foot's classical acceleration
  drift ``h`` of :mod:`quadruped_dyn.dynamics`. Stance feet therefore satisfy ``E ẍ + h = 0``
  to round-off (no finite differences of q anywhere).

:func:`plan_and_solve` then computes the torques of every sample with the engine (ProxSuite QP by
default) and returns a :class:`~quadruped_dyn.trajectory.Trajectory` (``docs/trajectory-file.md``)
and a :class:`WalkSummary` saying whether the walk is feasible and, for each infeasible sample,
which condition on which leg fails by how much.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.linalg.lapack import dgetrf as _dgetrf
from scipy.linalg.lapack import dgetrs as _dgetrs

from planners.gaits import Gait, GaitRecord, RollModel, gait_record, make_gait, walking_speed
from planners.leg_batch import IK_MAX_ITER as _IK_MAX_ITER
from planners.leg_batch import IK_TOL as _IK_TOL
from planners.leg_batch import SINGULAR_TOL as _SINGULAR_TOL
from planners.leg_batch import LegBatch
from planners.leg_batch import cross as _cross
from planners.plan_cache import per_robot
from planners.swing import SwingTrajectory
from quadruped_dyn.contact import ContactSettings, Violation
from quadruped_dyn.exceptions import InvalidInput, UnreachableTarget
from quadruped_dyn.robot import Robot, repository_root
from quadruped_dyn.solvers import TorqueSolver
from quadruped_dyn.torques import SequenceSolution, solve_sequence
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.trajectory_meta import SampleViolation, TrajectoryMeta
from quadruped_dyn.validation import (
    MAX_PERIOD,
    MAX_STRIDE,
    MAX_SWING_HEIGHT,
    MIN_PERIOD,
    check_walk_size,
    real_in_range,
)

if TYPE_CHECKING:
    from planners.pendulum import PacePendulum
    from planners.plan_cache import PlanCache

__all__ = [
    "ROLL_MODES",
    "StabilityJudge",
    "StabilityVerdict",
    "check_walkable",
    "WalkPlan",
    "WalkResult",
    "WalkSpec",
    "WalkSummary",
    "bound_pendulum",
    "foot_task_rows",
    "knee_bends_forward",
    "leg_length",
    "line_moment",
    "pace_pendulum",
    "plan_and_solve",
    "plan_walk",
    "standing_configuration",
]

ROLL_MODES = ("pendulum", "none", "shift")
_ROLLING = ("pendulum", "shift")  # the modes that plan the gait's roll or balance model
SUPPORT_MODES = ("constant", "galerkin")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL
# point feet: the roll models balanced by a base sway about two-foot support lines -> sway axis
_LINE_BALANCE_AXIS = {
    RollModel.LATERAL_PENDULUM: 1,
    RollModel.DIAGONAL_PENDULUM: 1,
    RollModel.PITCH_PENDULUM: 0,
}


@dataclass(frozen=True)
class WalkSpec:
    """A steady walk to plan.

    Attributes:
        gait: A name of :data:`planners.gaits.GAITS` (``"trot"``, ``"pace"``, ``"bound"``,
            ``"crawl"``).
        period: Period T [s], in [0.05, 20] (:data:`~quadruped_dyn.validation.MAX_PERIOD`).
        stride: Stride S relative to the body [m], in [0, 2] (sec. 5).
        duty_factor: α; default the gait record's (0.5, crawl 0.75).
        samples_per_cycle: Samples per period, in [8, 10 000]
            (:data:`~quadruped_dyn.validation.MAX_SAMPLES_PER_CYCLE`).
        cycles: Number of steady cycles sampled, in [1, 1 000]; at most 50 000 samples in all
            (:data:`~quadruped_dyn.validation.MAX_CYCLES`, ``MAX_SAMPLES``, docs/limits.md).
        roll: ``"pendulum"`` (sec. 3.2, App. B), ``"none"``, or ``"shift"``: as ``"pendulum"``,
            and a crawl on point feet (roll model ``TRIANGLE_SWAY``) also shifts the body into each
            support triangle (:mod:`planners.shift`). Opt-in: the report and the static margin
            keep the crawl's level walk of sec. 7.
        swing_height: Lift ΔH of a swinging foot [m], in [0, 2]
            (:data:`~quadruped_dyn.validation.MAX_SWING_HEIGHT`).
        hip_height: Height of the hip pitch axes above the floor [m]; default 0.85 × leg length.
        support: Body height during support: ``"constant"``, or ``"galerkin"``, the supporting
            leg's pitch motion of sec. 6.2.2 (the height profile minimising eq. 25 under the linear
            model eq. 24, :func:`planners.support.optimize_support_height`), for the pair gaits
            (a record with support pairs) with α = 0.5.
    """

    gait: str
    period: float
    stride: float
    duty_factor: float | None = None
    samples_per_cycle: int = 100
    cycles: int = 2
    roll: str = "pendulum"
    swing_height: float = 0.03
    hip_height: float | None = None
    support: str = "constant"

    def __post_init__(self):
        for name in ("period", "stride", "swing_height"):
            val = getattr(self, name)
            if not isinstance(val, int | float) or not math.isfinite(val):
                raise InvalidInput(name, f"{val!r}; must be a finite number")
        if not MIN_PERIOD <= self.period <= MAX_PERIOD:
            raise InvalidInput(
                "period", f"{self.period!r} s; valid range [{MIN_PERIOD:g}, {MAX_PERIOD:g}] s"
            )
        if not 0.0 <= self.stride <= MAX_STRIDE:
            raise InvalidInput("stride", f"{self.stride!r} m; valid range [0, {MAX_STRIDE:g}] m")
        if not 0.0 <= self.swing_height <= MAX_SWING_HEIGHT:
            raise InvalidInput(
                "swing_height", f"{self.swing_height!r} m; valid range [0, {MAX_SWING_HEIGHT:g}] m"
            )
        check_walk_size(self.samples_per_cycle, self.cycles)  # the work limits, docs/limits.md
        if self.support not in SUPPORT_MODES:
            raise InvalidInput("support", f"{self.support!r}; valid: {', '.join(SUPPORT_MODES)}")
        if self.roll not in ROLL_MODES:
            raise InvalidInput("roll", f"{self.roll!r}; valid: {', '.join(ROLL_MODES)}")
        if self.hip_height is not None and not (
            math.isfinite(self.hip_height) and self.hip_height > 0
        ):
            raise InvalidInput("hip_height", f"{self.hip_height!r} m; must be > 0")
        make_gait(self.gait, duty_factor=self.duty_factor)  # validates name and α


@dataclass(frozen=True, eq=False)
class WalkPlan:
    """Sampled whole-body motion of a walk.

    Attributes:
        spec: The walk.
        gait: The gait (schedule).
        t: Sample times [s], shape (N,).
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations, shape (N, nv).
        contact: Stance flags, shape (N, L), robot leg order.
        speed: Walking speed V_G [m/s].
        feet: Foot positions in the world frame [m], shape (N, L, 3).
        roll_angle: Support-leg roll angle ξ1 of the pendulum [rad], shape (N,).
    """

    spec: WalkSpec
    gait: Gait
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    contact: np.ndarray
    speed: float
    feet: np.ndarray
    roll_angle: np.ndarray


@dataclass(frozen=True)
class StabilityVerdict:
    """A walk judged by its gait's stability criterion (sec. 4), beside its torque feasibility.

    The planners only carry the verdict: the criteria (the pendulums of sec. 4 with their
    calibrated inputs, the static margin) are evaluated by the analysis layer,
    :func:`quadruped_dyn.analysis.criteria.stability.stability_judge`, the same code the report's
    stability section uses.

    Attributes:
        stable: True when the period is within the criterion's limit at the walk's stride, False
            when beyond it, None when the gait has no criterion (or it does not apply to the walk).
        text: One line for people: ``"stable by the trot pendulum criterion (T = ... s <= T_max
            = ... s at S = ... m)"``, ``"unstable by ... (T = ... s > T_max = ...)"`` or
            ``"no criterion: <reason>"``.
        T_max: The criterion's maximum stable period at the walk's stride [s] (``inf``: every
            period, 0: none), None without a criterion.
        rule: How the limit is obtained (the criterion's one-line rule), or the reason there is
            none.
    """

    stable: bool | None
    text: str
    T_max: float | None = None
    rule: str = ""


StabilityJudge = Callable[["WalkPlan"], StabilityVerdict]
"""A stability criterion given to :func:`plan_and_solve`: the planned walk -> its verdict."""


@dataclass(frozen=True)
class WalkSummary:
    """Whether a planned walk's torques exist within all conditions, and whether it is stable.

    Attributes:
        feasible: Torque-feasible: every sample solved within the contact conditions and torque
            limits (eq. 3). Says nothing about stability: see ``stability``.
        n_samples: Number of samples.
        n_infeasible: Number of infeasible samples.
        failures: One dict per violated condition of an infeasible sample: ``sample``, ``t`` [s],
            ``condition``, ``leg``, ``joint``, ``value`` [N or N·m].
        speed: V_G [m/s].
        max_torque_ratio: max |u_i| / limit_i over the feasible samples (0 if none).
        stability: The verdict of the gait's stability criterion, or None when
            :func:`plan_and_solve` was given no criterion (``stability=`` argument).
    """

    feasible: bool
    n_samples: int
    n_infeasible: int
    failures: tuple[dict, ...]
    speed: float
    max_torque_ratio: float
    stability: StabilityVerdict | None = None

    @property
    def stable(self) -> bool | None:
        """The stability verdict (True, False, or None: no criterion or not judged)."""
        return None if self.stability is None else self.stability.stable

    @property
    def valid(self) -> bool:
        """Torque-feasible and stable by the gait's criterion (False when either is not known)."""
        return self.feasible and self.stable is True

    def stability_line(self) -> str:
        """``"stable: yes|no|unknown, <verdict>"`` (``"stable: not judged ..."`` without one)."""
        v = self.stability
        if v is None:
            return "stable: not judged (no stability criterion was given to plan_and_solve)"
        word = {True: "yes", False: "no", None: "unknown"}[v.stable]
        return f"stable: {word}, {v.text}"

    def describe(self, limit: int = 8) -> str:
        """A few lines for people: torque feasibility (which condition fails where), stability."""
        head = (
            f"torque-feasible: {'yes' if self.feasible else 'no'}, "
            f"{self.n_samples - self.n_infeasible}/{self.n_samples} samples solved, "
            f"V_G = {self.speed:.4f} m/s, max |u|/limit = {self.max_torque_ratio:.3f}"
        )
        lines = [head]
        worst: dict[tuple[str, str], dict] = {}
        for f in self.failures:
            key = (f["condition"], f["leg"] + (f":{f['joint']}" if f["joint"] else ""))
            if key not in worst or f["value"] > worst[key]["value"]:
                worst[key] = f
        samples: dict[tuple[str, str], set[int]] = {}
        for g in self.failures:
            key = (g["condition"], g["leg"] + (f":{g['joint']}" if g["joint"] else ""))
            samples.setdefault(key, set()).add(int(g["sample"]))
        for (cond, where), f in sorted(worst.items(), key=lambda kv: -kv[1]["value"])[:limit]:
            n = len(samples[(cond, where)])
            unit = Violation(cond, f["leg"], float(f["value"]), f["joint"]).unit
            lines.append(
                f"  {cond} on {where or 'body'}: worst {f['value']:.4g} {unit} at t = "
                f"{f['t']:.4f} s (sample {f['sample']}), {n} of {self.n_samples} samples"
            )
        if len(worst) > limit:
            lines.append(f"  ... {len(worst) - limit} more conditions violated")
        lines.append(self.stability_line())
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class WalkResult:
    """A planned walk with its torques.

    Attributes:
        plan: The motion.
        trajectory: The trajectory file content (``docs/trajectory-file.md``).
        solution: Per-sample torque solutions.
        summary: Feasibility and failures.
    """

    plan: WalkPlan
    trajectory: Trajectory
    solution: SequenceSolution
    summary: WalkSummary


# ---------------------------------------------------------------------------------- geometry
def foot_task_rows(robot: Robot, leg: str) -> tuple[int, ...]:
    """Rows of the foot's 6-D (world-aligned) motion that inverse kinematics controls.

    Five-joint legs (Collie-2) place the sole: position and the two tilt angles (the sole stays
    level; yaw follows). Three-joint legs place a point foot: position only.
    """
    n = len(robot.leg_joints[leg])
    if n >= 5:
        return (0, 1, 2, 3, 4)
    if n == 3:
        return (0, 1, 2)
    raise InvalidInput("robot", f"leg {leg} has {n} joints; planners handle 3- or 5-joint legs")


def _hip_joint_id(robot: Robot, leg: str) -> int:
    """The hip pitch joint: the second joint of the leg chain (after hip roll / abduction)."""
    return robot.joint_id(robot.leg_joints[leg][1])


def _joint_axis_world(model: pin.Model, data: pin.Data, jid: int) -> np.ndarray:
    """World direction of a 1-DoF revolute joint's axis (after ``computeJointJacobians``)."""
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)
    w = J[3:, model.joints[jid].idx_v]
    return w / max(float(np.linalg.norm(w)), 1e-300)


def leg_length(robot: Robot, leg: str | None = None) -> float:
    r"""Leg length l [m]: the maximal reach of the leg from its hip pitch axis to the foot.

    The sum of the chain's segment lengths, hip pitch joint → each following joint → foot
    frame, each segment projected on the plane normal to the hip pitch axis (the leg's sagittal
    plane), from the joint placements at the neutral configuration: the hip-to-foot distance of
    the leg stretched straight in its sagittal plane, whatever the URDF's zero pose. Lateral
    offsets along the axis do not count. For a leg that is straight at its zero angles
    (Collie-2, Solo-12's sagittal chain, the Unitree robots) it is the zero-pose distance; for
    ANYmal, whose shank is tilted at zero, it is the longer stretched length.
    Computed once per robot and leg (:func:`planners.plan_cache.per_robot`).
    """
    leg = leg or robot.legs[0]
    return per_robot(robot, ("leg_length", leg), lambda: _leg_length(robot, leg))


def _leg_length(robot: Robot, leg: str) -> float:
    """:func:`leg_length`, computed."""
    model = robot.model
    data = model.createData()
    q = robot.neutral()
    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    chain = [robot.joint_id(j) for j in robot.leg_joints[leg][1:]]
    axis = _joint_axis_world(model, data, chain[0])
    points = [data.oMi[j].translation for j in chain]
    points.append(data.oMf[robot.foot_frame_ids[robot.leg_index(leg)]].translation)
    total = 0.0
    for p0, p1 in zip(points[:-1], points[1:], strict=True):
        d = p1 - p0
        total += float(np.linalg.norm(d - (d @ axis) * axis))
    return total


def _nominal_offsets(robot: Robot) -> tuple[np.ndarray, float]:
    """Nominal foot positions under the hips in the base frame at neutral, shape (L, 3).

    x and z are the hip pitch joint's, y is the foot frame's at neutral (a leg whose foot is
    offset sideways from its hip pitch joint, e.g. Solo-12, keeps that offset instead of being
    rolled under the joint). Also returns the hip pitch joints' mean z. Computed once per robot.
    """
    hips, hip_z = per_robot(robot, "nominal_offsets", lambda: _nominal_offsets_of(robot))
    return hips.copy(), hip_z


def _nominal_offsets_of(robot: Robot) -> tuple[np.ndarray, float]:
    """:func:`_nominal_offsets`, computed."""
    model = robot.model
    data = model.createData()
    q = robot.neutral()
    if robot.base == "paper":
        q[:5] = 0.0
    pin.framesForwardKinematics(model, data, q)
    base_p = data.oMi[1].translation if robot.base != "fixed" else np.zeros(3)
    hips = np.array(
        [data.oMi[_hip_joint_id(robot, leg)].translation - base_p for leg in robot.legs]
    )
    feet_y = np.array([data.oMf[f].translation[1] - base_p[1] for f in robot.foot_frame_ids])
    hips[:, 1] = feet_y
    return hips, float(np.mean(hips[:, 2]))


def knee_bends_forward(robot: Robot, leg: str) -> bool:
    """Whether a leg's knee bends forward (knee ahead of the hip-foot line).

    ``robot.knee_forward[leg]`` when given; otherwise from the knee joint's limits when they allow
    one direction only (e.g. Unitree's calf angles are all negative about +y: backward); else
    forward.
    """
    if leg in robot.knee_forward:
        return bool(robot.knee_forward[leg])
    model = robot.model
    jid = robot.joint_id(robot.leg_joints[leg][2])
    data = model.createData()
    pin.computeJointJacobians(model, data, robot.neutral())
    sy = np.sign(_joint_axis_world(model, data, jid)[1]) or 1.0
    i = model.joints[jid].idx_q
    lo, hi = model.lowerPositionLimit[i] * sy, model.upperPositionLimit[i] * sy
    if hi <= 0.0 < -lo:  # only negative rotations about +y: the shank swings forward
        return False
    return True


def _knee_seed(robot: Robot, q: np.ndarray, bend: float = 0.6) -> np.ndarray:
    """Initial guess of inverse kinematics: knees bent in each robot's own direction.

    Hip pitch ``-β``, knee ``2β`` (and ankle pitch ``-β`` on 5-joint legs) about the world +y
    axis for a forward knee, the opposite signs for a backward knee; a joint whose axis points
    along -y gets the opposite angle.
    """
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, robot.neutral())
    q = q.copy()
    for leg in robot.legs:
        joints = robot.leg_joints[leg]
        sign = 1.0 if knee_bends_forward(robot, leg) else -1.0
        vals = [(-sign * bend, joints[1]), (2 * sign * bend, joints[2])]
        if len(joints) >= 5:
            vals.append((-sign * bend, joints[3]))
        for val, name in vals:
            jid = model.getJointId(name)
            if _joint_axis_world(model, data, jid)[1] < 0.0:
                val = -val
            lo, hi = (
                model.lowerPositionLimit[model.joints[jid].idx_q],
                model.upperPositionLimit[model.joints[jid].idx_q],
            )
            q[model.joints[jid].idx_q] = float(np.clip(val, lo, hi))
    return q


def _set_base(robot: Robot, q: np.ndarray, p: np.ndarray) -> None:
    """Write a level base pose at position p (world) into q."""
    if robot.base == "paper":
        q[:3] = p
        q[3:5] = 0.0
    elif robot.base == "free_flyer":
        q[:3] = p
        q[3:7] = (0.0, 0.0, 0.0, 1.0)


def _base_velocity(robot: Robot, v: np.ndarray, a: np.ndarray, pd: np.ndarray, pdd: np.ndarray):
    """Level base: paper coordinates' rates, or the free flyer's local twist (R = I)."""
    if robot.base in ("paper", "free_flyer"):
        v[:3] = pd
        a[:3] = pdd
        nb = 5 if robot.base == "paper" else 6
        v[3:nb] = 0.0
        a[3:nb] = 0.0


class _LegIK:
    """Inverse kinematics and exact differential kinematics of the legs of one robot.

    Written for the cost of many small calls (plan_walk solves every sample, the balancing sway
    many more): per Newton iteration one ``computeJointJacobians`` (which also places the
    joints) and ``updateFramePlacements``, the task error on floats, index arrays and slices
    built once, LAPACK ``gesv`` (:func:`_solve`) for the square leg systems (every 3- and
    5-joint leg), and the leg Jacobians of the solved configuration kept for :meth:`rates`.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.fids = [int(f) for f in robot.foot_frame_ids]
        self.rows = {leg: np.array(foot_task_rows(robot, leg), dtype=np.intp) for leg in robot.legs}
        self.cols = {leg: robot.leg_v_indices(leg) for leg in robot.legs}
        self.qidx = {
            leg: np.array(
                [self.model.joints[robot.joint_id(j)].idx_q for j in robot.leg_joints[leg]]
            )
            for leg in robot.legs
        }
        self.base_cols = np.arange(robot.n_base_v)
        legs = robot.legs
        # per leg, in robot leg order: (rows, cols) index of the leg block, q and v slices
        self._ix = [np.ix_(self.rows[leg], self.cols[leg]) for leg in legs]
        self._bix = [np.ix_(self.rows[leg], self.base_cols) for leg in legs]
        self._qs = [_as_slice(self.qidx[leg]) for leg in legs]
        self._vs = [_as_slice(np.asarray(self.cols[leg])) for leg in legs]
        self._pos_only = [len(self.rows[leg]) == 3 for leg in legs]
        self._square = [len(self.rows[leg]) == len(self.cols[leg]) for leg in legs]
        # every leg joint's q index, its limits, and each leg's positions in that list
        self._qall = np.concatenate([self.qidx[leg] for leg in legs])
        self._loall = self.model.lowerPositionLimit[self._qall]
        self._hiall = self.model.upperPositionLimit[self._qall]
        ends = np.cumsum([0] + [len(self.qidx[leg]) for leg in legs])
        self._qpos = [range(int(b), int(e)) for b, e in zip(ends[:-1], ends[1:], strict=True)]
        self._nb = robot.n_base_v
        self._row_list = [self.rows[leg] for leg in legs]
        self._held: np.ndarray | None = None  # configuration whose Jacobians data holds
        self._jac: list[np.ndarray] = []  # LWA foot Jacobians (6, nv) at ``_held``

    @property
    def batch(self) -> LegBatch | None:
        """The robot's :class:`~planners.leg_batch.LegBatch` (all samples at once), or None.

        Built once per robot (:func:`planners.plan_cache.per_robot`); the batch is read-only.
        """
        build = LegBatch.build  # the key names the builder (a test may switch it off)
        robot = self.robot
        return per_robot(
            robot, ("leg_batch", getattr(build, "__func__", build)), lambda: build(robot)
        )

    def _place(self, q: np.ndarray) -> None:
        """Joint placements, joint Jacobians and frame placements of q in ``self.data``."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _task_error(self, i: int, target: Sequence[float]) -> np.ndarray:
        """Task error of leg i: target − foot position, then ``z_sole × e_z`` (level sole)."""
        M = self.data.oMf[self.fids[i]]
        p = M.translation
        if self._pos_only[i]:
            return np.array((target[0] - p[0], target[1] - p[1], target[2] - p[2]))
        z = M.rotation[:, 2]
        # z × (0, 0, 1) = (z_y, −z_x, 0), the rotation taking the sole normal to z
        return np.array((target[0] - p[0], target[1] - p[1], target[2] - p[2], z[1], -z[0], 0.0))[
            self.rows[self.robot.legs[i]]
        ]

    def _leg_step(self, i: int, err: np.ndarray) -> np.ndarray:
        """Newton step of leg i's joints for task error err (limited to 0.3 rad per joint).

        The least-squares step; for a square, well-conditioned leg block LU (``gesv``) gives it
        to round-off at a fraction of the cost. A singular block (a stretched leg) or an LU
        step beyond 1e6 rad (the block is then near singular, where LU and least squares part)
        takes ``lstsq``, which drops the singular directions.
        """
        J = pin.getFrameJacobian(self.model, self.data, self.fids[i], _LWA)[self._ix[i]]
        step = math.inf
        if self._square[i]:
            dq, info = _dgesv(J, err)[2:]
            if info == 0:
                step = max(map(abs, dq.tolist()))
        if not step <= 1e6:  # also NaN
            dq = np.linalg.lstsq(J, err, rcond=None)[0]
            step = max(map(abs, dq.tolist()))
        if step > 0.3:
            dq *= 0.3 / step
        return dq

    def solve(
        self, q: np.ndarray, targets: np.ndarray, t: float, *, polish: bool = False
    ) -> np.ndarray:
        """Leg joint angles putting each foot at its target (world) with a level sole.

        Args:
            q: Initial guess with the base pose set, shape (nq,).
            targets: Foot positions in the world frame [m], shape (L, 3), robot leg order.
            t: Sample time [s] (named in errors).
            polish: One more Newton step per leg from its first iterate below the tolerance:
                the root to round-off whatever the start (:mod:`planners.leg_batch`,
                "polished solves").

        Returns:
            The configuration, shape (nq,).

        Raises:
            UnreachableTarget: No convergence, a singular leg pose or a joint limit exceeded.
        """
        q = q.copy()
        tg = np.asarray(targets, dtype=float).tolist()
        L = len(self.fids)
        done = [False] * L  # polished: the leg took its step from below the tolerance
        for _ in range(_IK_MAX_ITER):
            self._place(q)
            worst = 0.0
            for i in range(L):
                if done[i]:
                    continue
                err = self._task_error(i, tg[i])
                e = max(map(abs, err.tolist()))
                worst = max(worst, e)
                if e < _IK_TOL:
                    if not polish:
                        continue
                    done[i] = True
                q[self._qs[i]] += self._leg_step(i, err)
            if worst < _IK_TOL:
                break
        else:
            self._place(q)
        if polish:
            self._place(q)
        self._check(q, targets, t)
        return q

    def _check(self, q: np.ndarray, targets: np.ndarray, t: float) -> None:
        """Raise for a foot off its target, a singular leg pose or a joint beyond its limits.

        Keeps the foot Jacobians of q for :meth:`rates` (``self.data`` holds q's placements).
        """
        model, data, robot = self.model, self.data, self.robot
        self._jac = [pin.getFrameJacobian(model, data, f, _LWA) for f in self.fids]
        self._held = q.copy()
        blocks = [J[ix] for J, ix in zip(self._jac, self._ix, strict=True)]
        sv_all = (
            np.linalg.svd(np.stack(blocks), compute_uv=False)
            if len({b.shape for b in blocks}) == 1
            else None
        )
        qall = q[self._qall]
        outside = ((qall < self._loall - 1e-9) | (qall > self._hiall + 1e-9)).tolist()
        for i, leg in enumerate(robot.legs):
            err = self._task_error(i, targets[i])
            e = max(map(abs, err.tolist()))
            if e > 1e-9:
                raise UnreachableTarget(
                    leg, t, targets[i], f"inverse kinematics did not converge (error {e:.2e} m)"
                )
            sv = (
                sv_all[i] if sv_all is not None else np.linalg.svd(blocks[i], compute_uv=False)
            ).tolist()
            if sv[-1] < _SINGULAR_TOL * sv[0]:
                raise UnreachableTarget(
                    leg,
                    t,
                    targets[i],
                    f"singular leg pose (relative sigma_min {sv[-1] / sv[0]:.2e})",
                )
            if any(outside[k] for k in self._qpos[i]):
                raise UnreachableTarget(leg, t, targets[i], "joint limits exceeded")

    def _jacobians(self, q: np.ndarray) -> list[np.ndarray]:
        """LWA foot Jacobians (6, nv) at q (those of the last solve when q is its result)."""
        if self._held is None or not np.array_equal(q, self._held):
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            self._jac = [pin.getFrameJacobian(self.model, self.data, f, _LWA) for f in self.fids]
            self._held = q.copy()
        return self._jac

    def _leg_solve(self, Js: list[np.ndarray], x: np.ndarray, base: np.ndarray, task: list):
        """Leg joint rates of every leg: ``J_leg x_leg = task − J_base base`` (x in place)."""
        nb = self._nb
        for i, J in enumerate(Js):
            rhs = task[i] - J[self._bix[i]] @ base[:nb]
            A = J[self._ix[i]]
            x[self._vs[i]] = (
                _solve(A, rhs) if self._square[i] else np.linalg.lstsq(A, rhs, rcond=None)[0]
            )

    def rates(self, q, v, a, foot_v, foot_a):
        """Leg joint velocities and accelerations from foot velocities/accelerations (world).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity with the base part set, shape (nv,); leg part written in place.
            a: Acceleration with the base part set, shape (nv,); leg part written in place.
            foot_v: Foot velocities [m/s], shape (L, 3) (soles keep their orientation).
            foot_a: Foot accelerations [m/s²], shape (L, 3).

        Returns:
            ``(v, a)``, the same arrays.
        """
        model, data = self.model, self.data
        Js = self._jacobians(q)
        L = len(self.fids)
        rows = [self.rows[leg] for leg in self.robot.legs]
        zero3 = np.zeros(3)
        task = [np.concatenate([foot_v[i], zero3])[rows[i]] for i in range(L)]
        self._leg_solve(Js, v, v, task)
        # drift with the full velocity, zero acceleration
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        task = [
            np.concatenate([foot_a[i], zero3])[rows[i]]
            - pin.getFrameClassicalAcceleration(model, data, self.fids[i], _LWA).vector[rows[i]]
            for i in range(L)
        ]
        self._leg_solve(Js, a, a, task)
        return v, a


def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A x = b`` for a small square A by LAPACK ``gesv`` without numpy.linalg's call overhead.

    The same routine as ``np.linalg.solve`` (identical results); a singular A goes to
    ``np.linalg.solve``, which raises ``LinAlgError`` as before.
    """
    x, info = _dgesv(A, b)[2:]
    return x if info == 0 else np.linalg.solve(A, b)


class _LU:
    """LAPACK's LU of a square matrix (``getrf``) for the solves of several right-hand sides.

    The sway's chord steps solve with one Jacobian until they stop contracting: the
    factorisation is made once (O(n³); 2.7 ms at 400 samples, a step's solve after it 0.05 ms)
    instead of a ``gesv`` per step. ``gesv`` is ``getrf`` then ``getrs``, so the steps are
    :func:`_solve`'s: bitwise with one BLAS thread (seen up to 800 unknowns), to round-off with
    OpenBLAS's threads, whose ``gesv`` of a large system sums in another order. A singular
    matrix goes to ``np.linalg.solve`` at each solve, which raises ``LinAlgError`` as
    :func:`_solve` does.
    """

    def __init__(self, A: np.ndarray) -> None:
        self.A = A
        self.lu, self.piv, info = _dgetrf(A)
        self.singular = info != 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A x = b`` [the units of b over A's] for b of shape (n,)."""
        if self.singular:
            return np.linalg.solve(self.A, b)
        return _dgetrs(self.lu, self.piv, b)[0]


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive indices (cheaper to index with), else the index array."""
    idx = np.asarray(idx, dtype=np.intp)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def standing_configuration(robot: Robot, *, height: float | None = None) -> np.ndarray:
    """All feet on the floor under their hips, level body, hip pitch axes at ``height`` [m].

    Args:
        robot: The robot.
        height: Hip height above the floor [m], in (0, 10 × :func:`leg_length`] (above the
            leg's reach the height is unreachable; beyond ten reaches it is a typo: 1e308 m made
            the leg IK fail inside LAPACK); default 0.85 × :func:`leg_length` (the leg's maximal
            reach, so the default is the same fraction of every robot's stretched leg).

    Returns:
        Configuration, shape (nq,) (a new array; solved once per robot and height,
        :func:`planners.plan_cache.per_robot`).

    Raises:
        InvalidInput: A robot the planners cannot walk (:func:`check_walkable`), or a height
            outside (0, 10 × leg length].
        UnreachableTarget: The height cannot be reached with level feet.
    """
    check_walkable(robot)
    hips, hip_z = _nominal_offsets(robot)
    reach = leg_length(robot)
    h = (
        0.85 * reach
        if height is None
        else real_in_range("height", height, 0.0, 10 * reach, low_open=True, high_open=False)
    )
    return per_robot(robot, ("standing", h), lambda: _standing(robot, h, hips, hip_z)).copy()


def _standing(robot: Robot, h: float, hips: np.ndarray, hip_z: float) -> np.ndarray:
    """:func:`standing_configuration` at hip height h [m], solved."""
    base_p = np.array([0.0, 0.0, h - hip_z])
    q = _knee_seed(robot, robot.neutral())
    _set_base(robot, q, base_p)
    targets = np.column_stack([hips[:, 0], hips[:, 1], np.zeros(len(robot.legs))])
    return _LegIK(robot).solve(q, targets, float("nan"))


# ---------------------------------------------------------------------------------- planning
def pace_pendulum(robot: Robot, q: ArrayLike, support_legs: tuple[str, str]) -> PacePendulum:
    r"""The App. B pace roll pendulum of any robot (eq. 8, 44, 45).

    :func:`planners.pendulum.pace_pendulum_parameters` with each leg's first joint as its hip
    roll (abduction) joint and its foot frame as the sole. Collie-2's names (``{leg}_hip_roll``,
    ``{leg}_foot``) are used as they are; other robots are measured on a copy of their model
    whose joints and foot frames are renamed to that pattern (the model itself is unchanged).

    Args:
        robot: The robot.
        q: A standing configuration with level soles and hips, shape (nq,).
        support_legs: The lateral pair of support legs, e.g. ``("FR", "HR")``.

    Returns:
        The :class:`~planners.pendulum.PacePendulum`.
    """
    from planners.pendulum import pace_pendulum_parameters

    model, hip, foot = _renamed(robot, support_legs, 0, "{leg}_hip_roll")
    return pace_pendulum_parameters(
        model, q, tuple(support_legs), hip_roll_joint=hip, foot_frame=foot
    )


def bound_pendulum(robot: Robot, q: np.ndarray, support_legs: tuple[str, str]) -> PacePendulum:
    r"""Bound's pitch pendulum of any robot about a fore or hind support line.

    :func:`planners.pendulum.bound_pendulum_parameters` with each leg's second joint as its hip
    pitch joint (the chain is hip roll, hip pitch, knee, ...) and its foot frame as the sole,
    renamed on a copy of the model as :func:`pace_pendulum` does.

    Args:
        robot: The robot.
        q: A standing configuration with level soles and hips, shape (nq,).
        support_legs: The fore pair ``(legs[0], legs[2])`` or the hind pair
            ``(legs[1], legs[3])``.

    Returns:
        The :class:`~planners.pendulum.PacePendulum` in the pitch plane.
    """
    from planners.pendulum import bound_pendulum_parameters

    model, hip, foot = _renamed(robot, support_legs, 1, "{leg}_hip_pitch")
    return bound_pendulum_parameters(
        model, q, tuple(support_legs), hip_pitch_joint=hip, foot_frame=foot
    )


def _renamed(
    robot: Robot, support_legs: tuple[str, str], joint: int, hip: str
) -> tuple[pin.Model, str, str]:
    """The model with the legs' ``joint``-th joints and foot frames named by the patterns."""
    legs = robot.check_legs(support_legs)
    model, foot = robot.model, "{leg}_foot"
    if all(
        robot.leg_joints[leg][joint] == hip.format(leg=leg)
        and robot.foot_frames[robot.leg_index(leg)] == foot.format(leg=leg)
        for leg in legs
    ):
        return model, hip, foot
    model = pin.Model(model)
    hip, foot = "__pendulum_{leg}_hip", "__pendulum_{leg}_foot"
    for leg in legs:
        model.names[robot.joint_id(robot.leg_joints[leg][joint])] = hip.format(leg=leg)
        fid = robot.foot_frame_ids[robot.leg_index(leg)]
        frame = model.frames[fid]
        frame.name = foot.format(leg=leg)
        model.frames[fid] = frame
    return model, hip, foot


def _pace_roll(robot: Robot, record: GaitRecord, q_stand: np.ndarray):
    """The lateral pendulum of the record's first support pair (pace: fore-right, hind-right)."""
    first = record.pair(0)  # validated lateral: (0, 1) or (2, 3)
    return pace_pendulum(robot, q_stand, (robot.legs[first[0]], robot.legs[first[1]]))


def check_walkable(robot: Robot) -> None:
    """Check that the planners can walk a robot; raise with what does not fit.

    Four legs (role order fore-right, hind-right, fore-left, hind-left), each a chain of 3 joints
    (hip roll, hip pitch, knee: point foot, position-only IK) or 5 joints (with ankle pitch and
    roll: level sole), with lateral (world y) hip pitch and knee axes at the neutral pose.

    Raises:
        InvalidInput: What does not fit, naming the leg and its joints.
    """
    per_robot(robot, "walkable", lambda: _check_walkable(robot))  # only a pass is kept


def _check_walkable(robot: Robot) -> bool:
    """:func:`check_walkable`, checked: True, or the error."""
    if len(robot.legs) != 4:
        raise InvalidInput(
            "robot",
            f"walk planning needs 4 legs (fore-right, hind-right, fore-left, hind-left), "
            f"{robot.name} has {len(robot.legs)}: {robot.legs}",
        )
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, robot.neutral())
    for leg in robot.legs:
        joints = robot.leg_joints[leg]
        if len(joints) not in (3, 5):
            raise InvalidInput(
                "robot",
                f"leg {leg} of {robot.name} has {len(joints)} joints {joints}; the planners "
                "handle 3-joint legs (hip roll, hip pitch, knee; point foot) or 5-joint legs "
                "(with ankle pitch and roll)",
            )
        for name in joints[1:3]:
            axis = _joint_axis_world(model, data, robot.joint_id(name))
            if abs(axis[1]) < 0.9:
                raise InvalidInput(
                    "robot",
                    f"joint {name} of leg {leg} turns about {np.round(axis, 3).tolist()} at the "
                    "neutral pose; the hip pitch and knee axes must be lateral (world y)",
                )
    return True


def _galerkin_height(robot, gait, spec, q_stand, h_hip, t) -> np.ndarray:
    """Base height offset and derivatives, shape (N, 3), from the sec. 6.2.2 support motion."""
    from planners.support import SupportLegModel, optimize_support_height

    alpha = gait.duty_factor
    if gait_record(gait.name).support_pairs is None or abs(alpha - 0.5) > 1e-12:
        raise InvalidInput(
            "support",
            f"'galerkin' needs a pair gait with duty factor 0.5, got {gait.name} with {alpha}",
        )
    leg = robot.legs[0]
    joints = robot.leg_joints[leg]
    model = SupportLegModel.from_pinocchio(
        robot.model,
        leg,
        supported_mass=robot.mass / 2.0,
        q_stand=q_stand,
        hip_pitch=joints[1],
        knee=joints[2],
        foot=robot.foot_frames[0],
        h0=h_hip,
    )
    motion = optimize_support_height(model, stride=spec.stride, period=spec.period)
    # every half period a pair touches down: time since the last touch-down of any pair
    tau = np.mod(t, spec.period / 2.0)
    h, hd, hdd = motion.evaluate(tau)
    return np.column_stack([np.asarray(h) - motion.h0, hd, hdd])


def plan_walk(robot: Robot, spec: WalkSpec) -> WalkPlan:
    """Plan the whole-body motion of a steady walk.

    Kept in one piece: the base and feet trajectories are built in place, each step (roll pendulum,
    Galerkin height, feet, balance sway) adding to the same nine base and feet arrays; split, each
    step would take and return them all.

    Args:
        robot: The robot (legs in the role order fore-right, hind-right, fore-left, hind-left).
        spec: The walk.

    Returns:
        The sampled motion; stance feet have zero velocity and acceleration (E ẍ + h = 0).

    Raises:
        UnknownGait: Unknown gait name.
        InvalidInput: Out-of-range period, stride, duty factor or options.
        UnreachableTarget: A foot target that a leg cannot reach (leg, time and target named),
            or a singular leg pose.
    """
    check_walkable(robot)
    gait = make_gait(spec.gait, duty_factor=spec.duty_factor, legs=robot.legs)
    T, S, alpha = spec.period, spec.stride, gait.duty_factor
    V = float(walking_speed(S, T, alpha))
    hips, hip_z = _nominal_offsets(robot)
    h_hip = 0.85 * leg_length(robot) if spec.hip_height is None else spec.hip_height
    z_base0 = h_hip - hip_z
    N = spec.samples_per_cycle * spec.cycles
    t = np.arange(N) * (T / spec.samples_per_cycle)
    q_stand = standing_configuration(robot, height=h_hip)

    # roll motion: lateral sway y(t) and drop of the base (pace pendulum), zero otherwise
    sway = np.zeros((N, 3))  # y, ydot, yddot
    drop = np.zeros((N, 3))  # z offset and its derivatives
    xi = np.zeros(N)
    record = gait_record(gait.name)
    if spec.roll in _ROLLING and record.roll_model is RollModel.LATERAL_PENDULUM:
        pend = _pace_roll(robot, record, q_stand)
        T0 = T / 2.0
        tau = np.mod(t, T)
        first = tau < T0 - 1e-12 * T  # the record's first pair supports (pace: the right pair)
        local = np.where(first, tau, tau - T0)
        local = np.clip(local, 0.0, T0)
        rt = pend.trajectory(T, local)
        # a support pair's hips sway outwards: the right pair's to -y, the left pair's to +y
        out_first = -1.0 if record.pair(0) == (0, 1) else 1.0
        side = np.where(first, out_first, -out_first)
        l1 = pend.l1
        s_, c_ = np.sin(rt.xi1), np.cos(rt.xi1)
        xi = np.asarray(rt.xi1)
        sway[:, 0] = side * l1 * s_
        sway[:, 1] = side * l1 * c_ * rt.xi1_dot
        sway[:, 2] = side * l1 * (c_ * rt.xi1_ddot - s_ * rt.xi1_dot**2)
        drop[:, 0] = -l1 * (1.0 - c_)
        drop[:, 1] = -l1 * s_ * rt.xi1_dot
        drop[:, 2] = -l1 * (c_ * rt.xi1_dot**2 + s_ * rt.xi1_ddot)

    if spec.support == "galerkin":
        drop += _galerkin_height(robot, gait, spec, q_stand, h_hip, t)
    base_p = np.column_stack([V * t, sway[:, 0], z_base0 + drop[:, 0]])
    base_v = np.column_stack([np.full(N, V), sway[:, 1], drop[:, 1]])
    base_a = np.column_stack([np.zeros(N), sway[:, 2], drop[:, 2]])

    def x_base(time):
        return V * time

    phase = gait.phase(t, T)
    L = len(robot.legs)
    feet = np.zeros((N, L, 3))
    feet_v = np.zeros((N, L, 3))
    feet_a = np.zeros((N, L, 3))
    t_stance, t_swing = alpha * T, (1.0 - alpha) * T
    for j in range(L):
        X, Y = hips[j, 0], hips[j, 1]
        start = phase.start_time[:, j]
        down = np.asarray(phase.stance[:, j], dtype=bool)
        feet[down, j, 0] = x_base(start[down]) + X + S / 2.0
        feet[down, j, 1] = Y
        for t0 in np.unique(start[~down]).tolist():  # one swing phase: all its samples at once
            idx = np.flatnonzero(~down & (start == t0))
            p0 = np.array([x_base(t0) + X - S / 2.0, Y, 0.0])
            p1 = np.array([x_base(t0 + t_swing) + X + S / 2.0, Y, 0.0])
            sw = SwingTrajectory(p0, p1, t0, t_swing, spec.swing_height)
            feet[idx, j], feet_v[idx, j], feet_a[idx, j] = sw.evaluate(t[idx])
    del t_stance

    if (
        spec.roll == "shift"
        and robot.contact_model == "point"
        and record.roll_model is RollModel.TRIANGLE_SWAY
    ):
        _com_shift(robot, q_stand, (base_p, base_v, base_a), feet, phase.stance, t, V, spec)
    # one per robot and thread (its pin.Data is scratch space; a thread reuses its own)
    ik = per_robot(robot, ("leg_ik", threading.get_ident()), lambda: _LegIK(robot))
    balance = (
        spec.roll in _ROLLING
        and robot.contact_model == "point"
        and record.roll_model in _LINE_BALANCE_AXIS
    )
    if balance:
        axis = _LINE_BALANCE_AXIS[record.roll_model]
        n_c = spec.samples_per_cycle
        one = slice(0, n_c)
        y_bal, at_sway = _balance_sway(
            robot,
            ik,
            base_p[one],
            base_v[one],
            base_a[one],
            feet[one],
            feet_v[one],
            feet_a[one],
            t[one],
            np.asarray(phase.stance[one], dtype=bool),
            q_stand,
            T,
            axis,
        )
        reps = spec.cycles
        base_p[:, axis] += np.tile(y_bal[0], reps)
        base_v[:, axis] += np.tile(y_bal[1], reps)
        base_a[:, axis] += np.tile(y_bal[2], reps)
    else:
        at_sway = None
    kin = (base_p, base_v, base_a, feet, feet_v, feet_a, t)
    if at_sway is None:
        q, v, a = _whole_body(robot, ik, *kin, q_stand)
    elif spec.cycles == 1:  # the sway's last residual was planned at exactly these arrays
        q, v, a = at_sway
    else:  # polished, as the sway's residuals: from its solutions (every cycle alike: a level
        # base, translated feet), one Newton step each
        approx = np.tile(at_sway[0], (spec.cycles, 1))
        q, v, a = _whole_body(robot, ik, *kin, approx, polish=True)
    return WalkPlan(
        spec=spec,
        gait=gait,
        t=t,
        q=q,
        v=v,
        a=a,
        contact=np.asarray(phase.stance, dtype=bool),
        speed=V,
        feet=feet,
        roll_angle=xi,
    )


def _com_shift(robot, q_stand, base, feet, stance, t, V, spec) -> None:
    """Add the crawl's centre-of-mass shift (:func:`planners.shift.triangle_shift`) to the base.

    ``base`` is the (position, velocity, acceleration) arrays, shape (N, 3) each, changed in place.
    """
    from planners.shift import triangle_shift

    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, q_stand)
    n_c = spec.samples_per_cycle
    one = slice(0, n_c)
    offset = com[:2] - q_stand[:2]  # the base's x, y (paper and free-flyer bases)
    shift = triangle_shift(
        t[one],
        np.asarray(stance[one], dtype=bool),
        feet[one],
        V,
        offset,
        float(com[2]),
        spec.period,
    )
    for k in range(3):
        base[k][:, :2] += np.tile(shift[k], (spec.cycles, 1))


def _whole_body(
    robot,
    ik,
    base_p,
    base_v,
    base_a,
    feet,
    feet_v,
    feet_a,
    t,
    q_guess,
    *,
    approx=None,
    polish=False,
):
    """Joint angles, rates and accelerations of every sample.

    Each sample's IK starts from the previous sample's solution, the first from ``q_guess``
    (shape (nq,)), or, for ``q_guess`` of shape (N, nq), sample i from ``q_guess[i]``. All
    samples at once where the robot allows (:func:`_batch_solve`; ``approx``, shape (N, nq),
    solutions to the IK tolerance if known), else sample by sample. ``polish``: polished leg
    IK solves (:mod:`planners.leg_batch`; the solutions to round-off, whatever the start).
    """
    batch = ik.batch
    if batch is not None:
        q, pose = _batch_solve(batch, base_p, feet, t, q_guess, approx, polish)
        v = np.zeros((len(t), robot.nv))
        a = np.zeros((len(t), robot.nv))
        v[:, :3] = base_v
        a[:, :3] = base_a
        return (q, *batch.rates(pose, v, a, feet_v, feet_a))
    N = len(t)
    q = np.zeros((N, robot.nq))
    v = np.zeros((N, robot.nv))
    a = np.zeros((N, robot.nv))
    for i in range(N):
        guess = q_guess[i] if q_guess.ndim == 2 else (q[i - 1] if i else q_guess)
        kin = (base_p[i], base_v[i], base_a[i], feet[i], feet_v[i], feet_a[i], t[i])
        q[i], v[i], a[i] = _sample_kinematics(
            robot,
            ik,
            *kin,
            guess,
            polish,
        )
    return q, v, a


def _batch_solve(batch: LegBatch, base_p, feet, t, q_guess, approx=None, polish=False):
    """Leg IK of all samples at once, started where the sample-by-sample solve starts.

    ``q_guess`` of shape (N, nq): sample i starts from ``q_guess[i]``. Of shape (nq,): the
    sample-by-sample solve starts sample 0 from it and each next sample from its predecessor's
    solution; a first batched pass from ``q_guess`` gives those solutions (to the IK tolerance),
    and the second pass starts each sample from its predecessor's. Newton's final iterate is
    insensitive to its start to first order, so the second pass reproduces the sequential
    iterates, stopping rule included, to ~1e-14 (a single pass would differ by the stopping
    tolerance, ~1e-11 rad in q and ~1e-10 in the accelerations). ``approx`` (N, nq), solutions
    known to the IK tolerance, replaces the first pass. ``polish``: a polished solve
    (:mod:`planners.leg_batch`), the same solutions to round-off from any start, so one pass
    from ``approx`` if given, else from ``q_guess``.

    Returns:
        ``(q, pose)`` of :meth:`~planners.leg_batch.LegBatch.solve`.
    """
    start = q_guess if approx is None or not polish else approx
    q0 = np.array(np.broadcast_to(start, (len(t), batch.robot.nq)))
    q0[:, :3] = base_p  # the level base (_set_base): position, level orientation kept
    if polish:
        return batch.solve(q0, feet, t, polish=True)
    if np.ndim(q_guess) == 1:
        first = batch.solve(q0, feet, t, check=False)[0] if approx is None else approx
        q0[1:, 3:] = first[:-1, 3:]
    return batch.solve(q0, feet, t)


def _sample_kinematics(robot, ik, p, pd, pdd, feet, feet_v, feet_a, t, guess, polish=False):
    qi = guess.copy()
    _set_base(robot, qi, p)
    qi = ik.solve(qi, feet, float(t), polish=polish)
    vi = np.zeros(robot.nv)
    ai = np.zeros(robot.nv)
    _base_velocity(robot, vi, ai, pd, pdd)
    vi, ai = ik.rates(qi, vi, ai, feet_v, feet_a)
    return qi, vi, ai


def line_moment(
    robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: Sequence[str]
) -> float:
    r"""Moment about the line through two point contacts that the motion demands [N·m].

    With two point feet the whole robot, joints locked, can still turn about the line through
    its feet: that motion ``δx = (w, 0)`` keeps the feet fixed (``E δx = 0``) and moves no
    actuated joint (``Cᵀ δx = 0``), so eq. (2) projected on it, ``wᵀ (A ẍ − g)``, must vanish:
    neither the joints nor the point contacts can act on it. This is the inverted pendulum of
    sec. 3.2 with no actuator at the ankles, computed from the full dynamics. ``w`` is scaled to
    a unit rotation, so the value is a moment.

    Args:
        robot: The robot.
        q: Configuration, shape (nq,).
        v: Velocity, shape (nv,).
        a: Acceleration, shape (nv,).
        stance: The two stance legs.
    """
    from quadruped_dyn.dynamics import compute_terms

    terms = compute_terms(robot, q, v, stance=stance, contact_model="point")
    nb = robot.n_base_v
    w = _line_axis(terms.E[:, :nb])
    return float(w @ (terms.A @ a - terms.g)[:nb])


def _line_axis(E_base: np.ndarray) -> np.ndarray:
    """The base motion ``w`` of :func:`line_moment` from the stance rows' base block (m, nb).

    The null vector of the block, scaled to a unit rotation; the SVD's sign is arbitrary, so
    the axis is oriented along +x (then +y) and the moment is a smooth function of the state
    (Newton differentiates it).
    """
    return _line_axes(E_base[None])[0]


def _line_axes(E_base: np.ndarray) -> np.ndarray:
    """:func:`_line_axis` of a stack of base blocks (K, m, nb), shape (K, nb)."""
    return _orient_axes(np.linalg.svd(E_base)[2][:, -1])


def _orient_axes(w: np.ndarray) -> np.ndarray:
    """Null vectors w (K, nb) of base blocks scaled to a unit rotation, oriented along +x, +y."""
    return w * _axis_scale(w)[:, None]


def _axis_scale(w: np.ndarray) -> np.ndarray:
    """The factor (K,) of :func:`_orient_axes`: the sign over the rotation part's length."""
    nb = w.shape[1]
    rot = w[:, 3:nb]  # rotation rates of the base (FreeFlyer: local angular velocity; paper: φ̇)
    key = rot[:, 0] + 1e-3 * rot[:, 1] if rot.shape[1] > 1 else rot[:, 0]
    sign = np.where(key == 0.0, 1.0, np.sign(key))
    return sign / np.maximum(np.linalg.norm(rot, axis=1), 1e-12)


class _Sway:
    r"""The line moments of one cycle's two-point-foot samples as functions of a lateral sway.

    A sample's moment ``r_i`` (:func:`line_moment`) depends on the sway's ``y_i, ẏ_i, ÿ_i`` only.
    Its partials, with ``s = ∂q/∂y`` the base's unit lateral motion with the stance and swing
    feet held on their paths (implicit function theorem on the leg IK:
    ``s_leg = −J_leg⁻¹ J_base e_y``, which is also ``∂v/∂ẏ`` and ``∂a/∂ÿ``):

    * ``∂r/∂ÿ = wᵀ (M s)_base`` (r is affine in a);
    * ``∂r/∂ẏ = wᵀ (∂τ/∂v s + M δa_ẏ)_base``, ``δa_ẏ`` the leg accelerations' rate through the
      feet's acceleration drift;
    * ``∂r/∂y = δwᵀ τ_base + wᵀ (∂τ/∂q s + ∂τ/∂v δv + M δa)_base``: ``δv, δa`` the rates of
      the leg rates along s (:meth:`~planners.leg_batch.LegBatch.held_feet_tangents`), ``δw``
      of the line axis, the dynamics' partials from Pinocchio's ``computeRNEADerivatives``.

    All three analytic, batched (:meth:`_partials_batch`: the chain's own forward-mode
    kinematics) or one sample at a time for robots the batch does not reproduce
    (:meth:`_partials_sample`: Pinocchio's kinematics derivatives); the two agree to round-off.

    The moments are those of :func:`line_moment`, computed from the leg IK's own kinematics
    (``rnea`` for ``A ẍ − g`` and the foot Jacobians already at hand).
    """

    def __init__(self, robot, ik, base, feet, t, contact, axis=1):
        self.robot, self.ik, self.t, self.axis = robot, ik, t, axis
        self.nominal = base  # base p, v, a without the sway, each (N, 3)
        self.bp, self.bv, self.ba = (b.copy() for b in base)
        self.feet, self.feet_v, self.feet_a = feet
        self.two = np.flatnonzero(contact.sum(axis=1) == 2)
        self.stance = [np.flatnonzero(c) for c in contact]
        self.tangent: np.ndarray | None = None  # ∂q/∂y (n, nv) of the last batched partials
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # q, v, a (N, ·)
        self._pose: tuple | None = None  # (q, pose of q's two-foot samples), last residual

    def moment(self, i: int, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
        """:func:`line_moment` of sample i's stance at (q, v, a) [N·m]."""
        ik, nb = self.ik, self.robot.n_base_v
        Js = ik._jacobians(q)
        w = _line_axis(np.vstack([Js[j][:3, :nb] for j in self.stance[i]]))
        return float(w @ pin.rnea(ik.model, ik.data, q, v, a)[:nb])

    def rates(self, i: int, q: np.ndarray, dv: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Sample i's v, a at q, the base's lateral velocity changed by dv [m/s]."""
        v, a = np.zeros(self.robot.nv), np.zeros(self.robot.nv)
        pd = self.bv[i].copy()
        pd[self.axis] += dv
        _base_velocity(self.robot, v, a, pd, self.ba[i])
        return self.ik.rates(q, v, a, self.feet_v[i], self.feet_a[i])

    def _moments(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, pose) -> np.ndarray:
        """:meth:`moment` of every two-foot sample at q, v, a (each (n, ·)), pose of q [N·m]."""
        nb, model, data = self.robot.n_base_v, self.ik.model, self.ik.data
        w = self._axes(q, pose)
        tau = np.array([pin.rnea(model, data, q[k], v[k], a[k])[:nb] for k in range(len(q))])
        return np.einsum("ki,ki->k", w, tau)

    def _axes(self, q: np.ndarray, pose) -> np.ndarray:
        """:func:`_line_axis` of every two-foot sample at q (n, nq), pose of q, shape (n, nb).

        For a free-flyer base in closed form: the base twist ``(v, ω)`` that keeps feet at
        ``r₁, r₂`` (from the base) fixed is ``ω ∥ r₁ − r₂``, ``v = r₁ × ω`` (the null vector of
        the 6 x 6 block, which the SVD gives otherwise).
        """
        batch, nb = self.ik.batch, self.robot.n_base_v
        n = len(q)
        legs = np.array([self.stance[i] for i in self.two.tolist()])  # (n, 2), leg order
        pairs = np.arange(n)[:, None] * batch.L + legs
        if batch.free_base:
            d = pose.foot[pairs[:, 0]] - pose.foot[pairs[:, 1]]
            r = pose.foot[pairs[:, 0]] - (q[:, :3] + batch.c0)
            return _orient_axes(np.concatenate([_cross(r, d), d], axis=1))
        E = batch.base_block(pose, np.repeat(q[:, :3], batch.L, axis=0))[pairs]
        return _line_axes(E.reshape(n, 3 * legs.shape[1], nb))

    def _rates_batch(self, pose, dv: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`rates` of every two-foot sample at the pose's q, each (n, nv)."""
        two, nv = self.two, self.robot.nv
        v, a = np.zeros((two.size, nv)), np.zeros((two.size, nv))
        v[:, :3] = self.bv[two]
        v[:, self.axis] += dv
        a[:, :3] = self.ba[two]
        return self.ik.batch.rates(pose, v, a, self.feet_v[two], self.feet_a[two])

    def residual(self, y: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Moments of the two-foot samples [N·m] at sway y (3, N), and the configurations.

        Each sample's IK starts from ``guess[i]`` (e.g. :meth:`predict`), or for a guess of
        shape (nq,) from it; the solves are polished (:mod:`planners.leg_batch`), so the
        moments do not depend on the start but to round-off.
        """
        for b, nom, k in zip((self.bp, self.bv, self.ba), self.nominal, range(3), strict=True):
            b[:] = nom
            b[:, self.axis] += y[k]
        batch, two = self.ik.batch, self.two
        kin = (self.bp, self.bv, self.ba, self.feet, self.feet_v, self.feet_a, self.t)
        q, v, a = _whole_body(self.robot, self.ik, *kin, guess, polish=True)
        self.last = (q, v, a)
        if batch is not None:
            self._pose = (q, batch.pose(q[two]))
            return self._moments(q[two], v[two], a[two], self._pose[1]), q
        return np.array([self.moment(i, q[i], v[i], a[i]) for i in two.tolist()]), q

    def predict(self, q: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """Start of the next residual's IK: q (N, nq) moved by the sway step dy (N,) [m].

        Along the tangent ``s = ∂q/∂y`` of the last :meth:`partials` on the two-foot samples
        (the others keep q): the IK then starts O(dy²) from its solution instead of O(dy).
        Only with the batched kinematics (else q).
        """
        s = self.tangent
        if s is None:
            return q
        batch, two = self.ik.batch, self.two
        out = q.copy()
        out[two, self.axis] += dy[two]  # the base (a level base: q's first three are p)
        leg = s[:, batch.vidx] * dy[two, None, None]
        out[two[:, None, None], batch.qidx[None]] += leg
        return out

    def partials(self, q: np.ndarray) -> np.ndarray:
        """∂r/∂y, ∂r/∂ẏ, ∂r/∂ÿ of every two-foot sample at the last residual, shape (3, n)."""
        if self.ik.batch is not None:
            return self._partials_batch(q)
        return np.array([self._partials_sample(i, q[i]) for i in self.two.tolist()]).T

    def _partials_sample(self, i: int, qi: np.ndarray) -> tuple[float, float, float]:
        """:meth:`partials` of sample i at qi, one sample at a time with Pinocchio's derivatives.

        The formulas of :meth:`_partials_batch` from independent kinematics: the rates of the
        leg rates along s from Pinocchio's Jacobian time variation and forward-kinematics
        derivatives (:meth:`_sample_tangents`), the line axis' rate from its null vector's.
        """
        ik, nb, model, data = self.ik, self.robot.n_base_v, self.robot.model, self.ik.data
        Js = ik._jacobians(qi)
        s = np.zeros(model.nv)
        s[self.axis] = 1.0  # the base's motion along the sway (level base: world axes)
        ik._leg_solve(Js, s, s, [np.zeros(len(r)) for r in ik._row_list])
        E = np.vstack([Js[j][:3, :nb] for j in self.stance[i]])
        v, a = self.rates(i, qi)
        dv, da, da_v, dJ = self._sample_tangents(qi, v, a, s)
        dE = np.vstack([dJ[j][:3, :nb] for j in self.stance[i]])
        w = _line_axes(E[None])[0]
        dw = _null_axis_rates(E[None], dE[None], w[None])[0]
        d_q, d_v, d_a = (p[:nb] for p in pin.computeRNEADerivatives(model, data, qi, v, a))
        tau = data.tau[:nb]
        r_y = dw @ tau + w @ (d_q @ s + d_v @ dv + d_a @ da)
        return float(r_y), float(w @ (d_v @ s + d_a @ da_v)), float(w @ (d_a @ s))

    def _sample_tangents(self, qi, v, a, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """Rates of one sample's leg rates along s (feet held), from Pinocchio's derivatives.

        What :meth:`~planners.leg_batch.LegBatch.held_feet_tangents` computes batched:
        ``J δv = −J̇(q, s) v`` (the Jacobian's rate along s is its time variation at velocity
        s); ``J δa = −(∂A/∂q s + ∂A/∂v δv)`` for the feet's LWA classical accelerations A, from
        the LOCAL frame derivatives of ``getFrameAccelerationDerivatives`` (A = R (a + ω × v)
        locally, and R turns at the frame's world rate ``ω_s = J_ω s`` along s); ``J δa_v =
        −∂A/∂v s`` for the velocity change s.

        Returns:
            ``(δv, δa, δa_v, J̇)``: δv, δa, δa_v (nv,) with zero base parts; J̇ the feet's LWA
            Jacobian rates along s, (6, nv) each, robot leg order.
        """
        ik, model, data = self.ik, self.robot.model, self.ik.data
        Js = ik._jacobians(qi)
        rows, zero = ik._row_list, np.zeros(model.nv)
        pin.computeJointJacobiansTimeVariation(model, data, qi, s)
        pin.updateFramePlacements(model, data)
        dJ = [pin.getFrameJacobianTimeVariation(model, data, f, _LWA).copy() for f in ik.fids]
        dv = np.zeros(model.nv)
        ik._leg_solve(Js, dv, zero, [-(dJ[k] @ v)[r] for k, r in enumerate(rows)])
        pin.forwardKinematics(model, data, qi, v, a)
        pin.updateFramePlacements(model, data)
        acc = [pin.getFrameClassicalAcceleration(model, data, f, _LWA).vector for f in ik.fids]
        pin.computeForwardKinematicsDerivatives(model, data, qi, v, a)
        task_y, task_v = [], []
        for k, f in enumerate(ik.fids):
            vdq, adq, adv, ada = (
                x.copy() for x in pin.getFrameAccelerationDerivatives(model, data, f, _LOCAL)
            )
            R = data.oMf[f].rotation
            vl = ada @ v  # the frame's LOCAL twist (linear, angular)

            def rate(dq, dvel, vdq=vdq, adq=adq, adv=adv, ada=ada, vl=vl):
                dtw = vdq @ dq + ada @ dvel  # the LOCAL twist's rate
                dac = adq @ dq + adv @ dvel  # the LOCAL spatial acceleration's rate
                lin = dac[:3] + np.cross(dtw[3:], vl[:3]) + np.cross(vl[3:], dtw[:3])
                return np.concatenate([lin, dac[3:]])

            turn = Js[k][3:] @ s  # the frame's world rate of turn along s
            moved = np.concatenate([R @ x for x in np.split(rate(s, dv), 2)])
            moved += np.concatenate([np.cross(turn, acc[k][:3]), np.cross(turn, acc[k][3:])])
            task_y.append(-moved[rows[k]])
            faster = rate(zero, s)
            task_v.append(-np.concatenate([R @ faster[:3], R @ faster[3:]])[rows[k]])
        da, da_v = np.zeros(model.nv), np.zeros(model.nv)
        ik._leg_solve(Js, da, zero, task_y)
        ik._leg_solve(Js, da_v, zero, task_v)
        return dv, da, da_v, dJ

    def _partials_batch(self, q: np.ndarray) -> np.ndarray:
        """:meth:`partials` with the batched leg kinematics, every partial analytic.

        Per sample ``r = wᵀ τ_b`` with ``τ = rnea(q, v, a)``; along the tangent s (feet held)
        the rates move by ``δv, δa`` (:meth:`~planners.leg_batch.LegBatch.held_feet_tangents`) and
        the line axis by ``δw`` (:meth:`_axes_tangent`), so ``∂r/∂y = δwᵀ τ_b + wᵀ (∂τ/∂q s +
        ∂τ/∂v δv + M δa)_b``; ``∂r/∂ẏ = wᵀ (∂τ/∂v s + M δa_ẏ)_b`` (ẏ moves v by s and a by
        ``δa_ẏ``, the feet's drift); ``∂r/∂ÿ = wᵀ (M s)_b``. The dynamics' partials are
        Pinocchio's ``computeRNEADerivatives`` (its ∂τ/∂q in the tangent space, as s).
        """
        batch, model, data = self.ik.batch, self.robot.model, self.ik.data
        two, nb, n = self.two, self.robot.n_base_v, self.two.size
        Q = q[two]
        pose = self._pose if self._pose is not None and self._pose[0] is q else None
        pose = batch.pose(Q) if pose is None else pose[1]
        if self.last is not None and self.last[0] is q:
            V, A = self.last[1][two], self.last[2][two]
        else:
            V, A = self._rates_batch(pose)
        e = np.zeros((n, 3))
        e[:, self.axis] = 1.0  # the base's motion along the sway (level base: world axes)
        s, dv_y, da_y, da_yd, dfoot = batch.held_feet_tangents(pose, V, A, e)
        self.tangent = s
        w = self._axes(Q, pose)
        dw = self._axes_tangent(Q, pose, e, dfoot)
        tau = np.empty((n, nb))
        d_q, d_v, d_a = (np.empty((n, nb, model.nv)) for _ in range(3))
        for k in range(n):  # copied: Pinocchio's arrays are overwritten by the next call
            dq_k, dv_k, da_k = pin.computeRNEADerivatives(model, data, Q[k], V[k], A[k])
            tau[k], d_q[k], d_v[k], d_a[k] = data.tau[:nb], dq_k[:nb], dv_k[:nb], da_k[:nb]

        def wt(P: np.ndarray, x: np.ndarray) -> np.ndarray:
            return np.einsum("ki,kij,kj->k", w, P, x)

        out = np.zeros((3, n))
        out[0] = np.einsum("ki,ki->k", dw, tau) + wt(d_q, s) + wt(d_v, dv_y) + wt(d_a, da_y)
        out[1] = wt(d_v, s) + wt(d_a, da_yd)
        out[2] = wt(d_a, s)
        return out

    def _axes_tangent(
        self, q: np.ndarray, pose, dbase: np.ndarray, dfoot: np.ndarray
    ) -> np.ndarray:
        """Rate (n, nb) of :meth:`_axes` as the bases move by dbase (n, 3), feet by dfoot (n L, 3).

        Free-flyer base: of the closed form ``(r₁ × d, d)`` scaled by ``1/|d|`` (the sign is
        constant near the sample); otherwise :func:`_null_axis_rates`.
        """
        batch, nb = self.ik.batch, self.robot.n_base_v
        n = len(q)
        legs = np.array([self.stance[i] for i in self.two.tolist()])
        pairs = np.arange(n)[:, None] * batch.L + legs
        dr = dfoot - np.repeat(dbase, batch.L, axis=0)  # rate of each foot from the base
        if batch.free_base:
            d = pose.foot[pairs[:, 0]] - pose.foot[pairs[:, 1]]
            r = pose.foot[pairs[:, 0]] - (q[:, :3] + batch.c0)
            dd = dfoot[pairs[:, 0]] - dfoot[pairs[:, 1]]
            raw = np.concatenate([_cross(r, d), d], axis=1)
            draw = np.concatenate([_cross(dr[pairs[:, 0]], d) + _cross(r, dd), dd], axis=1)
            f = _axis_scale(raw)
            df = -f * np.einsum("ki,ki->k", d, dd) / np.einsum("ki,ki->k", d, d)
            return draw * f[:, None] + raw * df[:, None]
        E = batch.base_block(pose, np.repeat(q[:, :3], batch.L, axis=0))[pairs]
        E = E.reshape(n, 3 * legs.shape[1], nb)
        # base_block's column c is u_c + w_c × r: its rate w_c × δr
        dE = np.swapaxes(_cross(batch.w[None], dr[:, None, :]), 1, 2)[pairs]
        dE = dE.reshape(n, 3 * legs.shape[1], nb)
        return _null_axis_rates(E, dE, _line_axes(E))


def _null_axis_rates(E: np.ndarray, dE: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rates (K, nb) of the line axes w (K, nb) (:func:`_line_axes` of E) as E moves by dE.

    ``E w = 0`` differentiated: the null vector's rate ``u = −E⁺ δE w``, less its component
    along w that keeps the rotation part of unit length: ``δw = u − w (w_rotᵀ u_rot)``.
    """
    nb = w.shape[1]
    u = -np.einsum("kij,kj->ki", np.linalg.pinv(E), np.einsum("kij,kj->ki", dE, w))
    return u - w * np.einsum("ki,ki->k", w[:, 3:nb], u[:, 3:nb])[:, None]


@functools.lru_cache(maxsize=8)
def _spline_derivatives(t_bytes: bytes, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Derivative matrices (N, N) of the periodic cubic spline through the samples.

    ``ẏ = D1 y``, ``ÿ = D2 y`` at the sample times t (float64 bytes) for period T [s]. Kept per
    (t, T) (read-only arrays; 8 samplings, 20 MB at most at 400 samples): the plans of a sweep
    with one sampling share them (scipy's spline of the N x N identity took ~3 ms, a tenth of
    a point-foot trot's plan).
    """
    from scipy.interpolate import CubicSpline

    t = np.frombuffer(t_bytes, dtype=float)
    N = len(t)
    knots = np.append(t, t[0] + T)
    eye = np.vstack([np.eye(N), np.eye(N)[:1]])
    spl = CubicSpline(knots, eye, bc_type="periodic")
    D1, D2 = spl.derivative(1)(t), spl.derivative(2)(t)
    D1.setflags(write=False)
    D2.setflags(write=False)
    return D1, D2


def _balance_sway(
    robot, ik, base_p, base_v, base_a, feet, feet_v, feet_a, t, contact, q0, T, axis=1
):
    r"""Base sway that makes every two-point-foot support phase dynamically possible.

    The sway is along world ``axis``: 1 (lateral, y) for the diagonal and lateral support lines of
    trot and pace, 0 (fore-aft, x) for bound's lateral fore and hind support lines, the one
    direction in which a translation of the body moves its centre of mass across that line.
    Unknowns: the sway ``y`` at the samples of one cycle, a periodic cubic spline (so ``ẏ`` and
    ``ÿ`` are exact derivatives of one C² function). Conditions: :func:`line_moment` = 0 at each
    sample with exactly two stance feet; where more feet are down (a duty factor above 0.5) the
    sway is free, and each Newton step takes the smoothest one, least :math:`\sum \ddot y^2` over
    the cycle's samples, among those meeting the linearised conditions (a minimum-norm step on
    the free samples asks accelerations beyond any friction). Newton's method; the Jacobian is
    local in time (the moment of sample i depends on ``y_i, ẏ_i, ÿ_i`` only), its three partials
    per sample from
    :meth:`_Sway.partials`, chained with the spline's derivative matrices, and kept for the next
    step while each step shrinks the residual at least 100x (then the chord step converges as
    fast as Newton's from ~1e-3 of mg·l down; a slower step recomputes them; the Jacobian's LU
    is kept with it, :class:`_LU`). On the samples the balance then holds to round-off (1e-11
    of mg·l), the QP sees no ``dynamics`` violation; where round-off stops the iteration above
    that but within the acceptance of 1e-8 of mg·l (a step that does not halve the residual:
    seen at 400 samples with four-foot samples, whose smoothest-sway system is ill-conditioned,
    at ~1e-10 of mg·l), it stops there instead of spending its iterations.

    Returns:
        ``(y, (q, v, a))``: the sway, its value, rate and acceleration at the samples, shape
        (3, N), and the whole-body motion of the last residual (at that sway: base arrays plus
        y, polished leg IK), shapes (N, nq), (N, nv), (N, nv); None where no sample has two feet
        down (no sway).
    """
    N = len(t)
    sway = _Sway(robot, ik, (base_p, base_v, base_a), (feet, feet_v, feet_a), t, contact, axis)
    two = sway.two
    y = np.zeros((3, N))
    if two.size == 0:
        return y, None
    D1, D2 = _spline_derivatives(t.tobytes(), float(T))
    scale = robot.mass * 9.81 * leg_length(robot)
    r, q = sway.residual(y, q0)
    J, lu, last = None, None, math.inf
    W = None
    if two.size < N:  # four-foot samples are free: the smoothest sway, least ∫ ÿ² over the cycle
        G = D2.T @ D2
        W = G + 1e-9 * np.trace(G) / N * np.eye(N)
    for _ in range(12):
        worst = float(np.max(np.abs(r)))
        if worst < 1e-11 * scale:
            break
        if worst < 1e-8 * scale and worst > 0.5 * last:
            break  # the floor of round-off, where the last step did not halve the residual
        if J is None or worst > 1e-2 * last:  # keep the Jacobian while it contracts 100x a step
            dr = sway.partials(q)
            J = dr[0][:, None] * np.eye(N)[two] + dr[1][:, None] * D1[two]
            J += dr[2][:, None] * D2[two]
            if W is None:
                lu = _LU(J)
            else:
                lu = _LU(np.block([[W, J.T], [J, np.zeros((two.size, two.size))]]))
        last = worst
        assert lu is not None
        if two.size == N:
            dy = lu.solve(-r)
        else:
            dy = lu.solve(np.concatenate([np.zeros(N), J @ y[0] - r]))[:N] - y[0]
        y = y + np.vstack([dy, D1 @ dy, D2 @ dy])
        r, q = sway.residual(y, sway.predict(q, dy))
    if np.max(np.abs(r)) > 1e-8 * scale:
        from quadruped_dyn.exceptions import QuadrupedDynError

        raise QuadrupedDynError(
            f"no balancing sway found for the two-point-foot phases of {robot.name}: residual "
            f"moment {np.max(np.abs(r)):.3e} N·m after Newton's method"
        )
    return y, sway.last


def _urdf_meta(robot: Robot) -> str:
    """``meta["urdf"]``: the robot's description file, relative to the repository root when inside.

    The URDF, else the MJCF of :meth:`Robot.from_mjcf`; absolute outside the repository (a wheel
    install has none); ``"<pin.Model NAME>"`` for a robot built from a model (no file).
    """
    path = robot.urdf_path or robot.mjcf_path
    if path is None:
        return f"<pin.Model {robot.name}>"
    root = repository_root()
    if root is not None:
        try:
            return str(path.resolve().relative_to(root))
        except ValueError:
            pass
    return str(path)


def plan_and_solve(
    robot: Robot,
    spec: WalkSpec,
    *,
    mu: float = 0.6,
    objective: str = "torque",
    solver: str | TorqueSolver = "proxsuite",
    settings: ContactSettings | None = None,
    coriolis: bool = True,
    progress: bool = False,
    stability: StabilityJudge | None = None,
    plans: PlanCache | None = None,
) -> WalkResult:
    """Plan a walk, compute the torques of every sample, and judge its stability.

    Kept in one piece: a plan, one solve and the records built from them; most of its length is the
    trajectory meta data, one field per line.

    Args:
        robot: The robot.
        spec: The walk.
        mu: Friction coefficient (ignored when ``settings`` is given).
        objective: ``"torque"`` (eq. 26) or ``"joule"`` (eq. 21).
        solver: ``"proxsuite"`` (contact conditions enforced), ``"lagrange"`` (eq. 27),
            ``"qpsolvers:NAME"`` (``quadruped_dyn.solvers.solver_names``) or a solver instance.
        settings: Full contact settings.
        coriolis: Exact velocity terms (True) or the paper's assumption 4.
        progress: Show a progress bar.
        stability: The gait's stability criterion, called with the plan; e.g.
            ``quadruped_dyn.analysis.criteria.stability.stability_judge(robot)`` (the report's
            criteria and inputs). None: the summary's ``stability`` is None (not judged); the
            planners cannot evaluate the criteria themselves (they live in the analysis layer).
        plans: A cache of plans (:class:`planners.plan_cache.PlanCache`) to plan through (the
            same plan, planned once per robot and spec); None: plan afresh.

    Returns:
        The plan, the trajectory (NaN torques on infeasible samples), the per-sample solutions
        and the summary (torque feasibility and the stability verdict).
    """
    settings = settings or ContactSettings(mu=mu)
    plan = plan_walk(robot, spec) if plans is None else plans.plan(robot, spec)
    sol = solve_sequence(
        robot,
        plan.q,
        plan.v,
        plan.a,
        plan.contact,
        solver=solver,
        objective=objective,
        settings=settings,
        coriolis=coriolis,
        progress=progress,
    )
    failures = []
    for entry in sol.failures():
        i = entry["sample"]
        for viol in entry["violations"]:
            failures.append({"sample": i, "t": float(plan.t[i]), **viol})
    ok = sol.feasible
    ratio = float(np.max(np.abs(sol.u[ok]) / robot.torque_limits)) if np.any(ok) else 0.0
    summary = WalkSummary(
        feasible=bool(np.all(ok)),
        n_samples=len(plan.t),
        n_infeasible=int(np.sum(~ok)),
        failures=tuple(failures),
        speed=plan.speed,
        max_torque_ratio=ratio,
        stability=None if stability is None else stability(plan),
    )
    from quadruped_dyn.solvers import objective_weights

    meta = TrajectoryMeta(
        urdf=_urdf_meta(robot),
        robot=robot.name,
        base=robot.base,
        contact_model=robot.contact_model,
        legs=tuple(robot.legs),
        foot_frames=tuple(robot.foot_frames),
        actuated_joints=tuple(robot.actuated_joints),
        mu=settings.mu,
        friction_facets=settings.friction_facets,
        sole=settings.sole or robot.sole or None,
        coriolis=coriolis,
        objective=objective,
        weights=tuple(objective_weights(robot, objective).tolist()),
        gait=plan.gait.name,
        period=spec.period,
        stride=spec.stride,
        duty_factor=plan.gait.duty_factor,
        solver=solver if isinstance(solver, str) else solver.name,
        speed=plan.speed,
        roll=spec.roll,
        samples_per_cycle=spec.samples_per_cycle,
        cycles=spec.cycles,
        swing_height=spec.swing_height,
        hip_height=spec.hip_height,
        support=spec.support,
        feasible=summary.feasible,
        infeasible=tuple(
            SampleViolation(f["sample"], f["condition"], f["leg"], f["value"], f["joint"])
            for f in failures
        ),
        # null: the planner's default height (0.85 × leg length), as files have always said
        null_keys=frozenset({"hip_height"}) if spec.hip_height is None else frozenset(),
    )
    traj = Trajectory(
        t=plan.t,
        q=plan.q,
        v=plan.v,
        a=plan.a,
        u=sol.u,
        wrench=sol.wrench,
        contact=plan.contact,
        meta=meta,
    )
    return WalkResult(plan=plan, trajectory=traj, solution=sol, summary=summary)

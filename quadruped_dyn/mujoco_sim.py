r"""Contact simulation in MuJoCo: do the computed torques make the robot walk?

The exact replay (:mod:`quadruped_dyn.replay`) holds the stance feet as bilateral constraints, so
it cannot tell whether the contact conditions (b.1), (b.2) and the centre of pressure hold. Here
the same URDF is simulated in MuJoCo with a floor, unilateral frictional contacts at the soles
(the URDF's sole boxes, ``2 hx × 2 hy``, friction μ), and one motor per actuated joint, driven the
way feed-forward torques are used on a real robot:

.. math::  \tau = \mathrm{clip}\bigl(u_{ff}(t) + K_p (\theta_{plan}(t) - \theta)
           + K_d (\dot\theta_{plan}(t) - \dot\theta),\ \pm u_{limit}\bigr)

with the planned torques ``u_ff`` (eq. 26 or 21 solutions, interpolated as in
:class:`~quadruped_dyn.replay.PlannedMotion`), a small joint PD around the planned joint motion
and the URDF torque limits. Nothing holds the feet: if the plan asks the floor for a pulling
force, a friction force outside the cone or a centre of pressure outside the sole, the feet lift,
slide or tip and the PD has to make up the difference, or the robot falls.

Model. ``mujoco.MjSpec`` reads the URDF (with an in-memory ``<mujoco><compiler .../></mujoco>``
element that keeps the feet as separate bodies, ``fusestatic="false"``, and the URDF inertias
as written, ``balanceinertia="false"``); the file itself is not changed. MuJoCo gets the text
that :func:`quadruped_dyn.urdf_io.read_urdf` checked, with the collision geometry only and every
collision mesh replaced by the file the URDF confinement rule resolved
(:func:`quadruped_dyn.urdf_io.resolved_geometry_xml`: inside the URDF's folder or a package
folder, never an absolute path or one climbing out; a missing collision mesh is an error). Added
programmatically: the floor plane, the base joints (``"paper"``: slide x, y, z then hinge x
(roll φ1) then hinge y (pitch φ2), the same coordinates and order as Pinocchio's composite joint,
so ``qpos`` equals the Pinocchio ``q``; ``"free"``: a free joint, yaw included), the motors, and
the contact settings: only the sole boxes touch the floor through friction (condim 3, elliptic
cone); every other geom is kept to detect a fall (a body part touching the floor), and the legs
do not collide with each other. MuJoCo's joint armature, damping and friction loss stay 0, so
its mass matrix and bias forces equal Pinocchio's (tested).

Figures of a run (:class:`SimulationReport`): cycles walked before a fall criterion, base drift
against the plan, the PD's share of the joint torque, foot slip, the Joule loss of eq. (21)
spent in simulation next to the plan's prediction.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from quadruped_dyn.exceptions import InvalidInput, InvalidURDF
from quadruped_dyn.replay import PlannedMotion, TrackingErrors, extend_trajectory, tracking_errors
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.trajectory_meta import MujocoSimulationMeta
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.urdf_io import read_urdf, resolved_geometry_xml
from quadruped_dyn.validation import (
    MAX_MUJOCO_STEPS,
    MAX_PD_STIFFNESS,
    MAX_PD_TIME_CONSTANT,
    positive_real,
    real_in_range,
)

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "MAX_STEPS",
    "MUJOCO_BASES",
    "FallCriteria",
    "MujocoModel",
    "PDGains",
    "SimulationReport",
    "build_mujoco_model",
    "check_simulation_steps",
    "simulate_mujoco",
]

MUJOCO_BASES = ("paper", "free", "fixed")

_COMPILER = (
    '<mujoco><compiler angle="radian" discardvisual="true" fusestatic="false" '
    'balanceinertia="false" strippath="false"/></mujoco>'
)


@dataclass(frozen=True, eq=False)
class MujocoModel:
    """A compiled MuJoCo model of a robot and the index maps to the robot's vectors.

    Attributes:
        model: The ``mujoco.MjModel``.
        base: ``"paper"``, ``"free"`` or ``"fixed"``.
        joint_qpos: ``qpos`` address of each actuated joint, shape (k,), order of
            ``robot.actuated_joints`` (also the actuator order).
        joint_dof: ``qvel`` address of each actuated joint, shape (k,).
        foot_bodies: Body id of each foot (its frame is the robot's foot frame), shape (L,).
        sole_geoms: Geom id of each sole box, shape (L,).
        floor_geom: Geom id of the floor (-1 for a fixed base).
        mu: Sliding friction coefficient of the soles on the floor.
    """

    model: mujoco.MjModel
    base: str
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    foot_bodies: np.ndarray
    sole_geoms: np.ndarray
    floor_geom: int
    mu: float


def _import_mujoco() -> ModuleType:
    try:
        import mujoco
    except ImportError:
        raise InvalidInput(
            "engine", "MuJoCo is not installed (pip install 'mujoco>=4.0,<5')"
        ) from None
    module: ModuleType = mujoco  # MuJoCo ships no type information: the import is Any
    return module


def build_mujoco_model(
    robot: Robot,
    *,
    base: str = "paper",
    mu: float = 0.6,
    timestep: float = 5e-4,
    contact_timeconst: float = 0.005,
) -> MujocoModel:
    """Load the robot's URDF in MuJoCo and add floor, base joints, contacts and motors.

    Kept in one piece: one edit of a single MjSpec (options, base joints, soles, actuators, floor)
    in the order MuJoCo compiles it; the steps share the spec and the names found along the way.

    Args:
        robot: The robot (its URDF is read; the file is not modified).
        base: ``"paper"`` (5 base joints x, y, z, roll, pitch, as Pinocchio's ``"paper"``
            base), ``"free"`` (free joint) or ``"fixed"`` (no floor; for model comparisons).
        mu: Sliding friction coefficient μ of sole and floor [-], > 0.
        timestep: Simulation step [s], > 0.
        contact_timeconst: MuJoCo contact ``solref`` time constant [s] (>= 2 timesteps): the
            contact's stiffness; 5 ms sinks the robot about 0.2 mm into the floor.

    Returns:
        The compiled model with its index maps.

    Raises:
        InvalidInput: Unknown base, non-positive μ or timestep, a sole without a box geom, a
            robot without a URDF (built from a model or an MJCF), or MuJoCo not installed.
        InvalidURDF: The URDF no longer passes :func:`~quadruped_dyn.urdf_io.read_urdf`, a
            collision mesh is outside the URDF's folder and the package folders or missing, or
            MuJoCo cannot compile the model (e.g. a mesh format it does not read).
    """
    mujoco = _import_mujoco()

    if base not in MUJOCO_BASES:
        raise InvalidInput("base", f"{base!r}; valid: {', '.join(MUJOCO_BASES)}")
    mu, timestep = positive_real("mu", mu), positive_real("timestep", timestep, unit="s")
    contact_timeconst = positive_real("contact_timeconst", contact_timeconst, unit="s")
    if contact_timeconst < 2 * timestep:
        raise InvalidInput("contact_timeconst", "must be at least two timesteps (MuJoCo's rule)")
    if robot.urdf_path is None:
        raise InvalidInput(
            "robot", f"{robot.name} was not built from a URDF; the MuJoCo model is built from one"
        )
    desc = read_urdf(robot.urdf_path)  # read again: the checked text is what MuJoCo gets
    root_el = resolved_geometry_xml(desc, robot.package_dirs, kind="collision", missing="error")
    root_el.insert(0, ET.fromstring(_COMPILER))
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(root_el, encoding="unicode"))
    except ValueError as exc:
        raise InvalidURDF(str(robot.urdf_path), f"MuJoCo cannot read it: {_first(exc)}") from exc
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    root = spec.worldbody.first_body()
    if base == "paper":
        for nm, typ, axis in (
            ("base_x", mujoco.mjtJoint.mjJNT_SLIDE, (1, 0, 0)),
            ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, (0, 1, 0)),
            ("base_z", mujoco.mjtJoint.mjJNT_SLIDE, (0, 0, 1)),
            ("base_roll", mujoco.mjtJoint.mjJNT_HINGE, (1, 0, 0)),
            ("base_pitch", mujoco.mjtJoint.mjJNT_HINGE, (0, 1, 0)),
        ):
            root.add_joint(name=nm, type=typ, axis=list(axis), limited=0)
    elif base == "free":
        root.add_freejoint(name="base")
    feet = []
    for fname in robot.foot_frames:
        body = spec.body(fname)
        if body is None:
            raise InvalidInput("urdf", f"foot frame {fname!r} is not a link (MuJoCo body)")
        feet.append(fname)
    sole_names = []
    solref = [float(contact_timeconst), 1.0]
    for geom in spec.geoms:
        body_name = geom.parent.name
        if body_name in feet and geom.type == mujoco.mjtGeom.mjGEOM_BOX:
            geom.contype, geom.conaffinity = 1, 0
            geom.friction = [float(mu), 0.0, 0.0]
            geom.condim = 3
            geom.solref = solref
            if not geom.name:  # URDF collision elements have no names; the soles need one
                geom.name = f"{body_name}_sole"
            sole_names.append((feet.index(body_name), geom.name))
        else:
            geom.contype, geom.conaffinity = 2, 0
    if sorted(i for i, _ in sole_names) != list(range(len(feet))):
        raise InvalidInput("urdf", "every foot needs exactly one box collision geom (its sole)")
    if base != "fixed":
        spec.worldbody.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
            contype=0, conaffinity=3, friction=[float(mu), 0.0, 0.0], condim=3, solref=solref,
        )  # fmt: skip
    for jn in robot.actuated_joints:
        act = spec.add_actuator(name=f"{jn}_motor", target=jn)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
    try:
        model = spec.compile()
    except ValueError as exc:
        raise InvalidURDF(str(robot.urdf_path), f"MuJoCo cannot compile it: {_first(exc)}") from exc
    jq = np.array([model.jnt_qposadr[model.joint(jn).id] for jn in robot.actuated_joints])
    jd = np.array([model.jnt_dofadr[model.joint(jn).id] for jn in robot.actuated_joints])
    fb = np.array([model.body(f).id for f in feet])
    sg = np.array([model.geom(nm).id for _, nm in sorted(sole_names)])
    floor = model.geom("floor").id if base != "fixed" else -1
    return MujocoModel(model, base, jq, jd, fb, sg, floor, float(mu))


def _first(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


# ------------------------------------------------------------------------------ the controller
@dataclass(frozen=True)
class PDGains:
    """Joint PD gains around the planned motion.

    Attributes:
        kp: Stiffness per actuated joint [N·m/rad], shape (k,).
        kd: Damping per actuated joint [N·m·s/rad], shape (k,).
    """

    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def scaled(
        cls, robot: Robot, *, stiffness: float = 3.0, time_constant: float = 0.02
    ) -> PDGains:
        """Gains proportional to each joint's torque limit.

        ``kp_i = stiffness · u_limit_i`` (the full limit for an error of 1/stiffness rad) and
        ``kd_i = time_constant · kp_i``.

        Args:
            robot: The robot.
            stiffness: [1/rad], in [0, 1000] (:data:`~quadruped_dyn.validation.MAX_PD_STIFFNESS`);
                default 3: 0.1 rad of error asks 30 % of the limit.
            time_constant: kd / kp [s], in [0, 1]
                (:data:`~quadruped_dyn.validation.MAX_PD_TIME_CONSTANT`).
        """
        stiffness = real_in_range("stiffness", stiffness, 0.0, MAX_PD_STIFFNESS, high_open=False)
        time_constant = real_in_range(
            "time_constant", time_constant, 0.0, MAX_PD_TIME_CONSTANT, high_open=False
        )
        kp = stiffness * robot.torque_limits
        return cls(kp=kp, kd=time_constant * kp)


@dataclass(frozen=True)
class FallCriteria:
    """When a simulated walk counts as fallen.

    Attributes:
        height_error: Largest |base height − planned| [m].
        tilt: Largest |roll| or |pitch| of the base [rad] (yaw too, for a free base).
        body_contact: A geom other than a sole touching the floor is a fall.
    """

    height_error: float = 0.05
    tilt: float = 0.35
    body_contact: bool = True


@dataclass(frozen=True, eq=False)
class SimulationReport:
    """Figures of a MuJoCo walk.

    Attributes:
        cycles: Cycles simulated (asked).
        period: Period T [s].
        survived_cycles: Whole cycles walked before a fall criterion (= cycles if none).
        fell: True when a fall criterion was met.
        fall_reason: Which criterion and when ("" if none).
        progress: Forward base displacement walked [m].
        planned_progress: Forward displacement of the plan over the same time [m].
        drift: Tracking errors against the plan at the sample times walked (no wrench).
        final_drift: Base error at the end [m, m, m, rad, rad(, rad yaw)].
        pd_share: Share of the PD in the joint torque, ``Σ|τ_pd| / (Σ|u_ff| + Σ|τ_pd|)`` over
            joints and time steps.
        pd_rms: RMS PD torque [N·m].
        ff_rms: RMS feed-forward torque [N·m].
        saturation: Fraction of joint-steps at the torque limit.
        slip_max: Largest horizontal displacement of a foot in contact during a planned stance,
            from where it touched [m].
        slip_mean: Mean over stance phases of that displacement [m].
        liftoff: Fraction of planned-stance time during which a stance sole had no contact.
        joule_sim: Joule loss of eq. (21) per cycle with the applied torques [J].
        joule_plan: Joule loss of eq. (21) per cycle of the plan's torques [J].
        trajectory: The simulated motion at the plan's sample times (trajectory file format;
            ``u`` the applied torques, ``wrench`` the floor's wrench on each sole).
    """

    cycles: int
    period: float
    survived_cycles: int
    fell: bool
    fall_reason: str
    progress: float
    planned_progress: float
    drift: TrackingErrors
    final_drift: np.ndarray
    pd_share: float
    pd_rms: float
    ff_rms: float
    saturation: float
    slip_max: float
    slip_mean: float
    liftoff: float
    joule_sim: float
    joule_plan: float
    trajectory: Trajectory = field(repr=False)

    @property
    def walked(self) -> bool:
        """Kept walking all the cycles and made at least half the planned progress."""
        return (not self.fell) and self.progress >= 0.5 * self.planned_progress

    def describe(self) -> str:
        """The figures as a few lines of text."""
        d = self.drift
        return "\n".join(
            [
                f"walked {self.survived_cycles}/{self.cycles} cycles"
                + (f" (fell: {self.fall_reason})" if self.fell else "")
                + f", progress {self.progress:.4f} m of {self.planned_progress:.4f} m planned",
                f"base drift: position max {d.base_position_max:.4f} m rms "
                f"{d.base_position_rms:.4f} m, attitude max {np.degrees(d.base_attitude_max):.2f}"
                f" deg; joints max {np.degrees(d.joint_max):.2f} deg rms "
                f"{np.degrees(d.joint_rms):.2f} deg",
                f"torque: PD share {100 * self.pd_share:.1f} %, PD rms {self.pd_rms:.4f} N·m, "
                f"feed-forward rms {self.ff_rms:.4f} N·m, at limit {100 * self.saturation:.2f} %",
                f"feet: slip max {1e3 * self.slip_max:.2f} mm, mean {1e3 * self.slip_mean:.2f} mm "
                f"per stance, stance sole off the floor {100 * self.liftoff:.1f} % of stance time",
                f"Joule loss (eq. 21) per cycle: simulated {self.joule_sim:.4f} J, planned "
                f"{self.joule_plan:.4f} J (ratio {self.joule_sim / self.joule_plan:.3f})"
                if self.joule_plan > 0
                else f"Joule loss per cycle: simulated {self.joule_sim:.4f} J",
            ]
        )


def _quat_paper(roll: float, pitch: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of Rx(roll) Ry(pitch)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    qx = np.array([cr, sr, 0.0, 0.0])
    qy = np.array([cp, 0.0, sp, 0.0])
    w1, x1, y1, z1 = qx
    w2, x2, y2, z2 = qy
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rot(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _paper_from_rot(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch (R ≈ Rz(yaw) Rx(roll) Ry(pitch)) and yaw of a rotation."""
    yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    cz, sz = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    Rr = Rz.T @ R
    roll = float(np.arctan2(Rr[2, 1], Rr[1, 1]))
    pitch = float(np.arctan2(Rr[0, 2], Rr[0, 0]))
    return roll, pitch, yaw


class _StateMap:
    """Pinocchio ``paper``-base (q, v) <-> MuJoCo (qpos, qvel)."""

    def __init__(self, robot: Robot, mj: MujocoModel):
        self.robot, self.mj = robot, mj
        self.nq, self.nv = mj.model.nq, mj.model.nv

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, mj = self.robot, self.mj
        qpos, qvel = np.zeros(self.nq), np.zeros(self.nv)
        qpos[mj.joint_qpos] = q[r.actuated_q_idx]
        qvel[mj.joint_dof] = v[r.actuated_v_idx]
        if mj.base == "paper":
            qpos[:5], qvel[:5] = q[:5], v[:5]
        elif mj.base == "free":
            roll, pitch = q[3], q[4]
            qpos[:3] = q[:3]
            qpos[3:7] = _quat_paper(roll, pitch)
            R = _rot(qpos[3:7])
            cr, sr = np.cos(roll), np.sin(roll)
            w_world = v[3] * np.array([1.0, 0, 0]) + v[4] * np.array([0.0, cr, sr])
            qvel[:3] = v[:3]
            qvel[3:6] = R.T @ w_world
        return qpos, qvel

    def to_pinocchio(
        self, qpos: np.ndarray, qvel: np.ndarray
    ) -> tuple[FloatArray, FloatArray, float]:
        """(q, v, yaw) in the paper-base coordinates; yaw 0 unless the base is free."""
        r, mj = self.robot, self.mj
        q, v = np.zeros(r.nq), np.zeros(r.nv)
        q[r.actuated_q_idx] = qpos[mj.joint_qpos]
        v[r.actuated_v_idx] = qvel[mj.joint_dof]
        yaw = 0.0
        if mj.base == "paper":
            q[:5], v[:5] = qpos[:5], qvel[:5]
        elif mj.base == "free":
            R = _rot(qpos[3:7])
            roll, pitch, yaw = _paper_from_rot(R)
            q[:3], q[3], q[4] = qpos[:3], roll, pitch
            w_world = R @ qvel[3:6]
            cr, sr = np.cos(roll), np.sin(roll)
            # w_world = roll_dot e_x + pitch_dot (0, cr, sr) (+ yaw rate, ignored)
            v[:3] = qvel[:3]
            v[3] = w_world[0]
            v[4] = w_world[1] * cr + w_world[2] * sr
        return q, v, yaw


# -------------------------------------------------------------------------------- simulation
#: Most MuJoCo steps a simulation may take (cycles · T / timestep), checked before it starts: the
#: work limit :data:`quadruped_dyn.validation.MAX_MUJOCO_STEPS` (docs/limits.md).
MAX_STEPS = MAX_MUJOCO_STEPS


def check_simulation_steps(trajectory: Trajectory, *, cycles: int, timestep: float) -> None:
    """Check a simulation's timestep and length before any work.

    Args:
        trajectory: The trajectory to simulate.
        cycles: Cycles simulated.
        timestep: MuJoCo step [s]: 1/n of the sample spacing (n >= 1), at most
            :data:`MAX_STEPS` steps over ``cycles`` periods.

    Raises:
        InvalidInput: Naming the limit the timestep breaks.
    """
    if not (isinstance(timestep, int | float) and np.isfinite(timestep) and timestep > 0):
        raise InvalidInput("timestep", f"{timestep!r}; must be a finite step > 0 [s]")
    t = trajectory.t
    ds = float(t[1] - t[0]) if t.shape[0] >= 2 else float(trajectory.meta.period)
    steps = cycles * trajectory.meta.period / timestep  # first: inf for a subnormal step
    if steps > MAX_STEPS:
        raise InvalidInput(
            "timestep",
            f"{timestep!r} s over {cycles} cycles of {trajectory.meta.period:g} s is "
            f"{steps:.3g} steps, above the limit of {MAX_STEPS:,} steps; use a larger step or "
            "fewer cycles",
        )
    per_sample = ds / timestep
    if per_sample < 1 - 1e-9 or abs(per_sample - round(per_sample)) > 1e-6:
        raise InvalidInput(
            "timestep", f"{timestep!r} s must divide the sample spacing {ds!r} s (1/n of it)"
        )


def _checked_inputs(
    robot: Robot,
    trajectory: Trajectory,
    cycles: int,
    gains: PDGains | None,
    u: np.ndarray | None,
    base: str,
) -> tuple[Trajectory, np.ndarray, np.ndarray]:
    """The checks of :func:`simulate_mujoco`: the walk with its torques and the PD gains."""
    if robot.base != "paper":
        raise InvalidInput("robot", f"base {robot.base!r}; the simulation maps the 'paper' base")
    if base not in ("paper", "free"):
        raise InvalidInput("base", f"{base!r}; valid: paper, free")
    if int(cycles) != cycles or cycles < 1:
        raise InvalidInput("cycles", f"{cycles!r}; integer >= 1")
    gains = gains or PDGains.scaled(robot)
    kp, kd = np.asarray(gains.kp, float), np.asarray(gains.kd, float)
    if kp.shape != (robot.k,) or kd.shape != (robot.k,):
        raise InvalidInput("gains", f"kp, kd shapes {kp.shape}, {kd.shape}; expected ({robot.k},)")
    if u is not None:
        trajectory = trajectory.with_torques(u)
    if not np.all(np.isfinite(trajectory.u)):
        bad = int(np.sum(~np.all(np.isfinite(trajectory.u), axis=1)))
        raise InvalidInput(
            "trajectory",
            f"NaN torques on {bad} infeasible samples: pass u= (e.g. "
            "quadruped_dyn.torques.closest_torques(robot, trajectory).u)",
        )
    return trajectory, kp, kd


def _floor_pairs(
    geom_pairs: list[list[int]], floor: int, sole_of: dict[int, int]
) -> tuple[list[tuple[int, int, bool]], bool]:
    """The sole-floor contacts among MuJoCo's contacts, and whether another geometry touches.

    Args:
        geom_pairs: The two geom ids of each contact (``d.contact.geom`` as a list), (ncon, 2).
        floor: The floor's geom id.
        sole_of: The foot index of each sole geom id.

    Returns:
        ``(soles, body_hit)``: per sole-floor contact ``(contact index, foot index, whether
        the sole is the contact's first geom)``; whether a geometry other than a sole touches
        the floor.
    """
    soles = []
    body_hit = False
    for ic, (g1, g2) in enumerate(geom_pairs):
        other = g2 if g1 == floor else g1 if g2 == floor else None
        if other is None:
            continue
        j = sole_of.get(other)
        if j is None:
            body_hit = True
        else:
            soles.append((ic, j, other == g1))
    return soles, body_hit


def _sole_wrenches(
    mujoco: ModuleType, mj: MujocoModel, d: Any, soles: list[tuple[int, int, bool]]
) -> np.ndarray:
    """The floor's wrenches on the feet from their contacts (:func:`_floor_pairs`' ``soles``).

    Returns:
        Shape (L, 6): world-aligned wrenches on the feet about the foot bodies' origins
        [N, N·m] (zero for a foot without contact).
    """
    wrench = np.zeros((len(mj.foot_bodies), 6))
    f6 = np.zeros(6)
    frames, points, xpos = d.contact.frame, d.contact.pos, d.xpos
    for ic, j, sole_first in soles:
        mujoco.mj_contactForce(mj.model, d, ic, f6)
        frame = frames[ic].reshape(3, 3)  # rows: normal, tangents
        f_world = frame.T @ f6[:3]
        if sole_first:  # force on geom1 from geom2 is minus the reported one
            f_world = -f_world
        fx, fy, fz = f_world.tolist()
        rx, ry, rz = (points[ic] - xpos[mj.foot_bodies[j]]).tolist()
        wrench[j, :3] += f_world
        wrench[j, 3:] += (ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx)  # r × f
    return wrench


def _fall_reason(
    q_p: np.ndarray,
    yaw: float,
    q_plan: np.ndarray,
    body_hit: bool,
    criteria: FallCriteria,
    t: float,
) -> str:
    """Why the robot counts as fallen at time ``t`` [s] (empty: it has not)."""
    dz = abs(q_p[2] - q_plan[2])
    tilt = max(abs(q_p[3]), abs(q_p[4]), abs(yaw))
    if dz > criteria.height_error:
        return f"base height off the plan by {dz:.3f} m at t = {t:.3f} s"
    if tilt > criteria.tilt:
        return f"base tilted {np.degrees(tilt):.1f} deg at t = {t:.3f} s"
    if criteria.body_contact and body_hit:
        return f"a body part touched the floor at t = {t:.3f} s"
    return ""


def _running_sum(start: float, per_step: np.ndarray) -> float:
    """``start`` plus the values of ``per_step`` added one after the other (a running sum)."""
    return float(np.cumsum(np.concatenate([[start], per_step]))[-1])


@dataclass
class _TorqueTally:
    """Sums of the applied torques over the simulation steps, added block by block."""

    sum_pd: float = 0.0
    sum_ff: float = 0.0
    sq_pd: float = 0.0
    sq_ff: float = 0.0
    sat: int = 0
    joule: float = 0.0

    def add(
        self,
        u_ff: np.ndarray,
        tau_pd: np.ndarray,
        tau: np.ndarray,
        w_joule: np.ndarray,
        timestep: float,
    ) -> None:
        """Add steps: feed-forward, PD and applied (clipped) torques [N·m], shape (n, k) each.

        Per step the sum over the joints, then the running sum over the steps: the sums a
        step-by-step tally makes, bit for bit.
        """
        self.sum_pd = _running_sum(self.sum_pd, np.sum(np.abs(tau_pd), axis=1))
        self.sum_ff = _running_sum(self.sum_ff, np.sum(np.abs(u_ff), axis=1))
        self.sq_pd = _running_sum(self.sq_pd, np.sum(tau_pd**2, axis=1))
        self.sq_ff = _running_sum(self.sq_ff, np.sum(u_ff**2, axis=1))
        self.joule = _running_sum(self.joule, np.sum(w_joule * tau**2, axis=1) * timestep)


class _SlipTracker:
    """Slip of the feet in planned stance (distance from where each first touched) and lift-off."""

    def __init__(self, n_legs: int) -> None:
        self.anchor: list[tuple[float, float] | None] = [None] * n_legs
        self.cur_slip = [0.0] * n_legs
        self.slips: list[float] = []
        self.stance_steps = 0
        self.off_steps = 0
        self.prev_flags = [False] * n_legs

    def step(self, flags: list[bool], touching: list[bool], feet_xy: list[list[float]]) -> None:
        """One step: planned stance flags, feet touching the floor, feet ``(x, y)`` [m]."""
        for j, (on, was_on) in enumerate(zip(flags, self.prev_flags, strict=True)):
            if on and not was_on:
                self.anchor[j] = None
                self.cur_slip[j] = 0.0
            if on:
                self.stance_steps += 1
                if touching[j]:
                    x, y = feet_xy[j]
                    a = self.anchor[j]
                    if a is None:
                        a = self.anchor[j] = (x, y)
                    dx, dy = x - a[0], y - a[1]
                    self.cur_slip[j] = max(self.cur_slip[j], math.sqrt(dx * dx + dy * dy))
                else:
                    self.off_steps += 1
            elif was_on:
                self.slips.append(self.cur_slip[j])
        self.prev_flags = flags

    def finish(self) -> None:
        """Close the stance phases still open at the end."""
        for j in range(len(self.prev_flags)):
            if self.prev_flags[j]:
                self.slips.append(self.cur_slip[j])


def _planned_joule(trajectory: Trajectory, w_joule: np.ndarray, T: float, ds: float) -> float:
    """Joule loss per cycle of the planned torques over the whole cycles of the input walk."""
    from quadruped_dyn.energy import joule_loss

    n_cyc = int(trajectory.n_samples // int(round(T / ds)))
    return float(
        joule_loss(
            trajectory.t[: n_cyc * int(round(T / ds))],
            trajectory.u[: n_cyc * int(round(T / ds))],
            w_joule,
            period=T,
        )
    )


@dataclass(eq=False)
class _Run:
    """What one MuJoCo run recorded: per sample reached, the state, torques and floor wrenches."""

    tally: _TorqueTally
    slip: _SlipTracker
    index: list[int] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    v: list[np.ndarray] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    wrench: list[np.ndarray] = field(default_factory=list)
    fell: bool = False
    reason: str = ""
    t_fail: float | None = None


#: Simulation steps whose planned references are computed at once (bounds their memory).
_BLOCK = 2048


@dataclass(frozen=True, eq=False)
class _Loop:
    """What the step loop of :func:`_run_steps` reads: the model, the plan and the settings."""

    mujoco: ModuleType
    mj: MujocoModel
    d: Any
    smap: _StateMap
    plan: Trajectory
    kp: np.ndarray
    kd: np.ndarray
    limits: np.ndarray
    w_joule: np.ndarray
    timestep: float
    per_sample: int
    criteria: FallCriteria
    sole_of: dict[int, int]


def _slice(index: np.ndarray) -> slice | np.ndarray:
    """A run of consecutive indices as a slice (a view, no copy), else the indices."""
    i0 = int(index[0]) if index.size else 0
    if np.array_equal(index, np.arange(i0, i0 + index.size)):
        return slice(i0, i0 + index.size)
    return index


def _run_block(loop: _Loop, run: _Run, motion: PlannedMotion, steps: range) -> None:
    """Simulate the steps ``steps`` (until a fall) and add them to ``run``.

    The feed-forward torques, joint references and stance flags of the block are computed
    before its loop (:meth:`PlannedMotion.torques`, :meth:`PlannedMotion.joint_states`, the
    same values as time by time); the torque sums are reduced after it.
    """
    mujoco, mj, d, kp, kd, limits = loop.mujoco, loop.mj, loop.d, loop.kp, loop.kd, loop.limits
    t = np.arange(steps.start, steps.stop) * loop.timestep
    phase = motion.phases_at(t)
    flags = np.array([p.flags for p in motion.phases], dtype=bool)[phase].tolist()
    u_ff = motion.torques(t, phase)
    th_ref, dth_ref = motion.joint_states(t)
    qpos, qvel, ctrl, xpos = d.qpos, d.qvel, d.ctrl, d.xpos
    jq, jd, feet, floor = _slice(mj.joint_qpos), _slice(mj.joint_dof), mj.foot_bodies, mj.floor_geom
    sole_of, low, n_legs = loop.sole_of, -limits, len(feet)
    pd_rows, tau_rows, raw_rows = [], [], []
    for i, step in enumerate(steps):
        tau_pd = kp * (th_ref[i] - qpos[jq]) + kd * (dth_ref[i] - qvel[jd])
        raw = u_ff[i] + tau_pd
        tau = np.minimum(np.maximum(raw, low), limits)  # np.clip's values, without its overhead
        raw_rows.append(raw)
        ctrl[:] = tau
        soles, body_hit = _floor_pairs(d.contact.geom.tolist(), floor, sole_of)
        if step % loop.per_sample == 0 and _sampled(loop, run, step, tau, soles, body_hit):
            break
        pd_rows.append(tau_pd)
        tau_rows.append(tau)
        touching = [False] * n_legs
        for _, j, _ in soles:
            touching[j] = True
        run.slip.step(flags[i], touching, xpos[feet, :2].tolist())
        mujoco.mj_step(mj.model, d)
    n = len(pd_rows)
    if n:
        run.tally.add(u_ff[:n], np.array(pd_rows), np.array(tau_rows), loop.w_joule, loop.timestep)
    run.tally.sat += int(np.count_nonzero(np.abs(np.array(raw_rows)) >= limits))


def _sampled(
    loop: _Loop,
    run: _Run,
    step: int,
    tau: np.ndarray,
    soles: list[tuple[int, int, bool]],
    body_hit: bool,
) -> bool:
    """Record a step on a plan sample (state, torques, floor wrenches); True if it fell there."""
    q_p, v_p, yaw = loop.smap.to_pinocchio(loop.d.qpos, loop.d.qvel)
    i = step // loop.per_sample
    run.index.append(i)
    run.q.append(q_p)
    run.v.append(v_p)
    run.u.append(tau)
    run.wrench.append(_sole_wrenches(loop.mujoco, loop.mj, loop.d, soles))
    t = step * loop.timestep
    run.reason = _fall_reason(q_p, yaw, loop.plan.q[i], body_hit, loop.criteria, t)
    if run.reason:
        run.fell, run.t_fail = True, t
    return run.fell


def _run_steps(
    mujoco: ModuleType,
    mj: MujocoModel,
    d: Any,
    smap: _StateMap,
    robot: Robot,
    plan: Trajectory,
    motion: PlannedMotion,
    kp: np.ndarray,
    kd: np.ndarray,
    *,
    timestep: float,
    criteria: FallCriteria,
    progress: bool,
) -> _Run:
    """Step MuJoCo over the planned motion (feed-forward plus PD), until its end or a fall.

    The steps go in blocks of :data:`_BLOCK` (:func:`_run_block`): the planned references are
    computed per block, vectorised, and the per-step loop does only what depends on the
    simulated state (the PD, the contacts, the samples' records, the slip); the results are
    those of a step-by-step loop, bit for bit (tests/test_mujoco_sim.py).
    """
    n_steps = int(round(motion.end / timestep))
    loop = _Loop(
        mujoco, mj, d, smap, plan, kp, kd, robot.torque_limits, robot.joule_weights,
        timestep, int(round(motion.spacing / timestep)), criteria,
        {int(g): j for j, g in enumerate(mj.sole_geoms)},
    )  # fmt: skip
    run = _Run(_TorqueTally(), _SlipTracker(len(robot.legs)))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, desc="mujoco", unit="step", leave=False)
    for start in range(0, n_steps, _BLOCK):
        _run_block(loop, run, motion, range(start, min(start + _BLOCK, n_steps)))
        if bar is not None:
            bar.update(min(_BLOCK, n_steps - start))
        if run.fell:
            break
    if bar is not None:
        bar.close()
    run.slip.finish()
    return run


def _simulation_report(
    mujoco: ModuleType,
    robot: Robot,
    trajectory: Trajectory,
    plan: Trajectory,
    run: _Run,
    end_state: tuple[np.ndarray, float],
    x0: float,
    *,
    cycles: int,
    n_steps: int,
    ds: float,
    sim_meta: dict[str, Any],
) -> SimulationReport:
    """The figures of a run and the simulated trajectory (``end_state``: final q, yaw)."""
    T, timestep, base = plan.meta.period, sim_meta["timestep"], sim_meta["base"]
    tally, slip, fell = run.tally, run.slip, run.fell
    steps_done = (int(round(run.t_fail / timestep)) if fell else n_steps) or 1
    walked_time = steps_done * timestep
    survived = int(np.floor(walked_time / T + 1e-9)) if fell else int(cycles)
    idx = np.array(run.index, dtype=int)
    Q, V = np.array(run.q), np.array(run.v)
    drift = tracking_errors(robot, plan=plan, plan_index=idx, q=Q, v=V, wrench=None)
    q_last, yaw_last = end_state
    i_last = min(int(round(walked_time / ds)), plan.n_samples - 1)
    final = np.concatenate([q_last[:5] - plan.q[i_last, :5], [yaw_last] if base == "free" else []])
    n_js = steps_done * robot.k
    acc = np.gradient(V, ds, axis=0) if len(V) > 1 else np.zeros_like(V)
    sim_traj = Trajectory(
        t=plan.t[idx], q=Q, v=V, a=acc, u=np.array(run.u), wrench=np.array(run.wrench),
        contact=plan.contact[idx],
        meta=replace(plan.meta, simulation=MujocoSimulationMeta(
            mujoco_version=mujoco.__version__, fell=fell, fall_reason=run.reason, **sim_meta)),
    )  # fmt: skip
    sums = tally.sum_pd + tally.sum_ff
    return SimulationReport(
        cycles=int(cycles),
        period=T,
        survived_cycles=survived,
        fell=fell,
        fall_reason=run.reason,
        progress=float(q_last[0] - x0),
        planned_progress=float(plan.q[i_last, 0] - plan.q[0, 0]),
        drift=drift,
        final_drift=final,
        pd_share=tally.sum_pd / sums if sums > 0 else 0.0,
        pd_rms=float(np.sqrt(tally.sq_pd / n_js)),
        ff_rms=float(np.sqrt(tally.sq_ff / n_js)),
        saturation=tally.sat / n_js,
        slip_max=float(max(slip.slips)) if slip.slips else 0.0,
        slip_mean=float(np.mean(slip.slips)) if slip.slips else 0.0,
        liftoff=slip.off_steps / slip.stance_steps if slip.stance_steps else 0.0,
        joule_sim=tally.joule / (walked_time / T),
        joule_plan=_planned_joule(trajectory, robot.joule_weights, T, ds),
        trajectory=sim_traj,
    )


def simulate_mujoco(
    robot: Robot,
    trajectory: Trajectory,
    *,
    cycles: int = 5,
    gains: PDGains | None = None,
    u: np.ndarray | None = None,
    base: str = "paper",
    mu: float | None = None,
    timestep: float = 5e-4,
    criteria: FallCriteria | None = None,
    progress: bool = False,
) -> SimulationReport:
    r"""Simulate a planned walk in MuJoCo with feed-forward torques and a small joint PD.

    Args:
        robot: The robot the trajectory was planned for (``"paper"`` base).
        trajectory: A steady walk of whole cycles with its torques (extended periodically to
            ``cycles``, see :func:`~quadruped_dyn.replay.extend_trajectory`).
        cycles: Cycles to simulate, >= 1.
        gains: Joint PD gains; default :meth:`PDGains.scaled`.
        u: Feed-forward torques [N·m], shape (N, k), instead of ``trajectory.u`` (e.g. the
            solver's closest torques of an infeasible walk, ``SequenceSolution.u_closest``).
        base: MuJoCo base, ``"paper"`` (5 DoF, as planned) or ``"free"`` (6 DoF, yaw free).
        mu: Friction coefficient; default the trajectory's ``meta.mu``.
        timestep: Simulation step [s]; divides the sample spacing, at most :data:`MAX_STEPS`
            steps over the cycles (checked before any work).
        criteria: Fall criteria; default :class:`FallCriteria`.
        progress: Show a progress bar.

    Returns:
        The figures of the run and the simulated trajectory.

    Raises:
        InvalidInput: A robot whose base is not ``"paper"``, NaN torques without ``u``, bad
            options, a timestep that does not divide the sample spacing or that would take more
            than :data:`MAX_STEPS` steps, MuJoCo not installed.
    """
    mujoco = _import_mujoco()
    trajectory, kp, kd = _checked_inputs(robot, trajectory, cycles, gains, u, base)
    criteria = criteria or FallCriteria()
    check_simulation_steps(trajectory, cycles=int(cycles), timestep=timestep)
    plan = extend_trajectory(robot, trajectory, cycles=int(cycles))
    motion = PlannedMotion.from_trajectory(robot, plan)
    mu = plan.meta.mu if mu is None else float(mu)
    mj = build_mujoco_model(robot, base=base, mu=mu, timestep=timestep)
    d = mujoco.MjData(mj.model)
    smap = _StateMap(robot, mj)
    d.qpos[:], d.qvel[:] = smap.to_mujoco(plan.q[0], plan.v[0])
    mujoco.mj_forward(mj.model, d)
    x0 = float(d.qpos[0])
    run = _run_steps(
        mujoco, mj, d, smap, robot, plan, motion, kp, kd,
        timestep=timestep, criteria=criteria, progress=progress,
    )  # fmt: skip
    q_last, _, yaw_last = smap.to_pinocchio(d.qpos, d.qvel)
    sim_meta = {"base": base, "timestep": timestep, "mu": mu}
    sim_meta |= {"kp": tuple(kp.tolist()), "kd": tuple(kd.tolist())}
    return _simulation_report(
        mujoco, robot, trajectory, plan, run, (q_last, yaw_last), x0,
        cycles=cycles, n_steps=int(round(motion.end / timestep)), ds=motion.spacing,
        sim_meta=sim_meta,
    )  # fmt: skip

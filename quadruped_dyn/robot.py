"""The robot model: a Pinocchio model plus legs, feet, actuated joints, motors and limits.

A :class:`Robot` is complete when built (overrides of the description's torque limits and motors
are constructor arguments) and never changes afterwards: its attributes cannot be reassigned and
its arrays are read-only. Ways to get one (docs/robots.md):

* :meth:`Robot.from_urdf`: a URDF, read safely (:mod:`quadruped_dyn.urdf_io`), with one of the
  bases (docs/robots.md):

  * ``"paper"``: the paper's base coordinates x, y, z, roll φ1, pitch φ2 (Pinocchio composite
    joint PX, PY, PZ, RX, RY; nq = nv = 5 + joints), n = 25 for Collie-2 as in the paper;
  * ``"free_flyer"``: Pinocchio's FreeFlyer (nq = 7 + joints, nv = 6 + joints);
  * ``"fixed"``: the body welded to the world (tests only);

* :meth:`Robot.from_model` / :meth:`Robot.from_robot_wrapper`: an existing ``pin.Model`` or
  ``pin.RobotWrapper`` (the base is read from the model's root joint);
* :meth:`Robot.from_mjcf`: an MJCF (MuJoCo XML) file through Pinocchio's MJCF parser;
* :meth:`Robot.collie2`: the shipped Collie-2 (:mod:`quadruped_dyn.data`).

:meth:`Robot.to_robot_wrapper` goes back to a ``pin.RobotWrapper`` (model, collision and visual
geometry) for Pinocchio's own algorithms and viewers.

Each leg is the kinematic chain from the base to its foot frame; its joints are found from the
model's tree, so any quadruped whose legs are serial chains works. Without an explicit leg map,
:func:`discover_legs` finds a quadruped's four feet. The actuated joints are the legs' joints in
leg order (then any other moving joint), and fix the order of the torque vector ``u``.
"""

from __future__ import annotations

import threading
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import FrozenInstanceError, dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from quadruped_dyn.data import (
    COLLIE2_KNEE_FORWARD,
    COLLIE2_LEGS,
    collie2_sole,
    collie2_urdf_path,
    repository_root,
)
from quadruped_dyn.exceptions import (
    InvalidInput,
    InvalidMJCF,
    InvalidURDF,
    UnknownFrame,
    UnknownJoint,
    UnknownLeg,
)
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.urdf_io import (
    MotorSpec,
    check_mjcf,
    mesh_references,
    read_urdf,
    resolved_geometry_xml,
)
from quadruped_dyn.validation import (
    MAX_ACCELERATION,
    MAX_POSITION,
    MAX_SPEED,
    check_motion,
    finite_vector,
    positive_real,
)

__all__ = [
    "BASES",
    "CONTACT_COMPONENTS",
    "CONTACT_MODELS",
    "DEFAULT_MOTOR",
    "LEG_ROLES",
    "WRENCH_COMPONENTS",
    "Motor",
    "Robot",
    "discover_legs",
    "joint_rows",
    "model_base",
    "repository_root",
]

BASES = ("paper", "free_flyer", "fixed")
CONTACT_MODELS = ("point", "paper", "flat")

#: Names of the six components of a per-leg floor wrench ``[fx, fy, fz, mx, my, mz]`` (forces [N]
#: then moments [N·m], world-aligned axes at the sole centre); the indices below refer to them.
WRENCH_COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")

#: Wrench components ``[fx, fy, fz, mx, my, mz]`` (indices) that each contact model constrains.
CONTACT_COMPONENTS: dict[str, tuple[int, ...]] = {
    "point": (0, 1, 2),
    "paper": (0, 1, 2, 3, 4),
    "flat": (0, 1, 2, 3, 4, 5),
}

#: Leg roles of a quadruped found by :func:`discover_legs`, in the project's leg order:
#: fore-right, hind-right, fore-left, hind-left.
LEG_ROLES = ("FR", "HR", "FL", "HL")

#: Motor parameters used when a URDF has no transmission for a joint (assumed: they make the
#: Joule objective of eq. 21 proportional to the torque objective of eq. 26).
DEFAULT_MOTOR = MotorSpec(resistance=1.0, gear_ratio=1.0, torque_constant=1.0, assumed=True)

_PAPER_BASE_JOINTS = (
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelRX",
    "JointModelRY",
)


@dataclass(frozen=True)
class Motor:
    """DC motor and gear of one actuated joint (eq. 21).

    Attributes:
        resistance: Armature resistance R [Ω].
        gear_ratio: Gear ratio G [-] (joint torque = G × motor torque).
        torque_constant: Torque constant K [N·m/A].
        assumed: True when the values are documented defaults, not the robot's own.
    """

    resistance: float
    gear_ratio: float
    torque_constant: float
    assumed: bool = False

    @property
    def joule_weight(self) -> float:
        """Weight ``R / (G K)²`` [Ω·A²/(N·m)² = W/(N·m)²] of ``u²`` in the Joule loss of eq. 21."""
        return self.resistance / (self.gear_ratio * self.torque_constant) ** 2


def _base_joint(base: str) -> pin.JointModelComposite | pin.JointModelFreeFlyer | None:
    if base == "paper":
        comp = pin.JointModelComposite()
        comp.addJoint(pin.JointModelPX())
        comp.addJoint(pin.JointModelPY())
        comp.addJoint(pin.JointModelPZ())
        comp.addJoint(pin.JointModelRX())
        comp.addJoint(pin.JointModelRY())
        return comp
    if base == "free_flyer":
        return pin.JointModelFreeFlyer()
    return None


def _check_base(base: object) -> str:
    if base not in BASES:
        raise InvalidInput("base", f"{base!r}; valid: {', '.join(BASES)}")
    return str(base)


def model_base(model: pin.Model) -> str:
    """The base of a Pinocchio model, read from its root joint.

    ``"free_flyer"`` when joint 1 is a ``JointModelFreeFlyer`` carrying the rest of the tree,
    ``"paper"`` when it is the composite PX, PY, PZ, RX, RY (identity placements) that
    :meth:`Robot.from_urdf` builds, ``"fixed"`` when the body is welded to the world (several
    joints hang from the universe, or the only one has a single DoF).

    Args:
        model: The model.

    Returns:
        ``"paper"``, ``"free_flyer"`` or ``"fixed"``.

    Raises:
        InvalidInput: The root joint is some other multi-DoF joint (planar, spherical, ...).
    """
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    if len(roots) != 1 or model.joints[roots[0]].nv <= 1:
        return "fixed"
    joint = model.joints[roots[0]]
    kind = joint.shortname()
    if kind == "JointModelFreeFlyer":
        return "free_flyer"
    if kind == "JointModelComposite":
        comp = joint.extract()
        kinds = tuple(j.shortname() for j in comp.joints)
        if kinds == _PAPER_BASE_JOINTS and all(p.isIdentity() for p in comp.jointPlacements):
            return "paper"
        kind = f"composite {kinds}"
    raise InvalidInput(
        "model",
        f"root joint {model.names[roots[0]]!r} is a {kind}; valid bases: a JointModelFreeFlyer, "
        "the paper's composite (PX, PY, PZ, RX, RY) or none (fixed)",
    )


def discover_legs(model: pin.Model, *, source: str = "model") -> dict[str, str]:
    """Find a quadruped's four feet in a Pinocchio model.

    The rule (also that of ``--robot path.urdf`` on the command line): the leg tips are the
    model's four leaf joints (joints with no child joint); each foot is the frame attached to a
    tip that lies farthest from that joint at the neutral configuration (the tip of the leg
    chain; between frames at the same place, the body frame, i.e. the URDF link or MJCF body,
    rather than the fixed joint that carries it); its role follows the foot's position at
    neutral, where the base is at the world origin: fore (x > 0) or hind, right (y < 0) or left.

    Args:
        model: The model (any base).
        source: What the model came from, for error messages (a file name, say).

    Returns:
        Role -> foot frame name, in the order of :data:`LEG_ROLES` (FR, HR, FL, HL).

    Raises:
        InvalidInput: Not four leaf joints, or two feet in the same quadrant.
    """
    parents = {model.parents[j] for j in range(1, model.njoints)}
    leaves = [j for j in range(1, model.njoints) if j not in parents]
    if len(leaves) != 4:
        raise InvalidInput(
            "legs",
            f"{source}: found {len(leaves)} leg tips ({[model.names[j] for j in leaves]}); a "
            "quadruped has 4: give legs={role: foot frame} explicitly",
        )
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    feet: dict[str, str] = {}
    for j in leaves:
        origin = data.oMi[j].translation
        # farthest frame on the tip joint; between frames at one place, the link (BODY) frame
        far = max(
            (f for f in range(model.nframes) if model.frames[f].parentJoint == j),
            key=lambda f: (
                float(np.linalg.norm(data.oMf[f].translation - origin)),
                model.frames[f].type == pin.FrameType.BODY,
            ),
        )
        p = data.oMf[far].translation
        role = ("F" if p[0] > 0 else "H") + ("R" if p[1] < 0 else "L")
        if role in feet:
            raise InvalidInput(
                "legs",
                f"{source}: feet {feet[role]!r} and {model.frames[far].name!r} are both in the "
                f"{role} quadrant at the neutral configuration; give legs explicitly",
            )
        feet[role] = model.frames[far].name
    return {role: feet[role] for role in LEG_ROLES}


def _one_line(exc: Exception) -> str:
    """Pinocchio's error text on one line: its ``message:`` part, without the C++ location."""
    text = str(exc)
    if "message:" in text:
        text = text.split("message:", 1)[1]
    return " ".join(text.split())


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _geometry_pair(
    geometry_models: object,
) -> tuple[pin.GeometryModel | None, pin.GeometryModel | None]:
    """Check ``(collision_model, visual_model)`` (entries may be None)."""
    if geometry_models is None:
        return None, None
    if not isinstance(geometry_models, tuple | list) or len(geometry_models) != 2:
        raise InvalidInput(
            "geometry_models",
            "expected a pair (collision_model, visual_model), entries may be None",
        )
    for role, gm in zip(("collision", "visual"), geometry_models, strict=True):
        if gm is not None and not isinstance(gm, pin.GeometryModel):
            raise InvalidInput(
                "geometry_models",
                f"{role} model is a {type(gm).__name__}; expected a pin.GeometryModel or None",
            )
    return geometry_models[0], geometry_models[1]


class Robot:
    """A legged robot: Pinocchio model, legs, foot frames, actuated joints, motors and limits.

    Build it with :meth:`from_urdf`, :meth:`from_model`, :meth:`from_robot_wrapper`,
    :meth:`from_mjcf` or :meth:`collie2`; the constructor is not meant to be called directly. A
    robot is immutable once built (assigning an attribute raises ``FrozenInstanceError``) and
    safe to share between threads (docs/threads.md).

    Attributes:
        name: Robot name.
        urdf_path: The URDF file it was built from, or None (built from a model or an MJCF).
        mjcf_path: The MJCF file it was built from, or None.
        base: ``"paper"``, ``"free_flyer"`` or ``"fixed"``.
        model: The Pinocchio model (owned by the robot: do not modify).
        data: The calling thread's Pinocchio data of ``model`` (scratch space of the engine,
            one per thread: a robot may be used from several threads, docs/threads.md).
        legs: Leg names, in the order used for per-leg arrays (e.g. wrench, contact).
        foot_frames: Foot frame name per leg (same order as ``legs``).
        foot_frame_ids: Pinocchio frame ids of the feet, same order.
        leg_joints: Per leg, the names of its joints from the body to the foot (read-only map).
        actuated_joints: Names of the actuated joints; the order of the torque vector ``u`` (k,).
        actuated_v_idx: Velocity indices of the actuated joints, shape (k,).
        actuated_q_idx: Configuration indices of the actuated joints, shape (k,).
        contact_model: Default contact model, ``"point"``, ``"paper"`` or ``"flat"``.
        sole: Sole half-lengths ``(hx, hy)`` [m] along the foot's x and y, or None (point feet).
        motors: One :class:`Motor` per actuated joint.
        torque_limits: Joint torque limits [N·m], shape (k,): the description's ``effort`` (URDF)
            or ``actuatorfrcrange`` (MJCF), or the override given at construction; the model's
            ``effortLimit`` holds the same values.
        joule_weights: ``R / (G K)²`` per actuated joint [W/(N·m)²], shape (k,) (eq. 21).
        knee_forward: Per leg, whether its knee bends forward (read-only map; may be empty).
        package_dirs: Folders in which the URDF's ``package://`` URIs resolve.
        C: Actuation matrix (eq. 2), shape (nv, k): ``C[actuated_v_idx[i], i] = 1``.
    """

    def __init__(
        self,
        *,
        name: str,
        base: str,
        model: pin.Model,
        legs: Mapping[str, str],
        contact_model: str = "point",
        sole: tuple[float, float] | None = None,
        motors: Mapping[str, MotorSpec] | None = None,
        torque_limits: Mapping[str, float] | None = None,
        motor_overrides: Mapping[str, MotorSpec | Motor] | None = None,
        package_dirs: Sequence[str | Path] = (),
        knee_forward: Mapping[str, bool] | None = None,
        urdf_path: str | Path | None = None,
        mjcf_path: str | Path | None = None,
        collision_model: pin.GeometryModel | None = None,
        visual_model: pin.GeometryModel | None = None,
    ):
        """Assemble a robot from a built model (use the ``from_*`` class methods).

        Kept in one piece: it sets the attributes in dependency order (legs, then leg chains, then
        actuated joints, limits, motors, selection matrix), each check using the attributes set
        before it; split, each step would read and write half of the object.

        Args:
            name: Robot name.
            base: ``"paper"``, ``"free_flyer"`` or ``"fixed"``, as the model's root joint.
            model: The Pinocchio model; the robot owns it from now on (its ``effortLimit`` is
                set from ``torque_limits``), so pass a model nobody else holds.
            legs: Leg name -> foot frame name, in leg order.
            contact_model: ``"point"``, ``"paper"`` or ``"flat"``.
            sole: Sole half-lengths ``(hx, hy)`` [m], needed by ``"paper"`` and ``"flat"``.
            motors: Motor parameters read from the description (joint -> spec; joints that are
                not actuated are ignored); other actuated joints get :data:`DEFAULT_MOTOR`.
            torque_limits: Joint name -> torque limit [N·m] replacing the description's effort.
            motor_overrides: Joint name -> motor replacing the description's (or the default).
            package_dirs: Folders in which ``package://`` URIs resolve (URDF geometry only).
            knee_forward: Per leg, True when the knee bends forward (inverse kinematics seed).
            urdf_path: The URDF file the model was built from, if any.
            mjcf_path: The MJCF file the model was built from, if any.
            collision_model: Collision geometry of the model, if given (else read from the file).
            visual_model: Visual geometry of the model, if given (else read from the file).

        Raises:
            InvalidInput: Unknown contact model, bad sole, legs that are not serial chains, a
                torque limit that is not finite and > 0, a massless moving chain (model only).
            UnknownFrame: A foot frame that is not in the model (the message lists the frames).
            UnknownJoint: An override names a joint that is not actuated.
            InvalidURDF: The URDF's mass matrix is not positive definite (InvalidMJCF for MJCF).
        """
        self.name = name
        self.urdf_path = Path(urdf_path) if urdf_path is not None else None
        self.mjcf_path = Path(mjcf_path) if mjcf_path is not None else None
        self.base = _check_base(base)
        self.model = model
        self.package_dirs = tuple(str(p) for p in package_dirs)
        if contact_model not in CONTACT_MODELS:
            raise InvalidInput("contact_model", f"{contact_model!r}; valid: {CONTACT_MODELS}")
        if contact_model != "point" and sole is None:
            raise InvalidInput("sole", f"contact model {contact_model!r} needs a sole (hx, hy)")
        if sole is not None:
            sole = (float(sole[0]), float(sole[1]))
            if not all(np.isfinite(sole)) or min(sole) <= 0.0:
                raise InvalidInput("sole", f"half-lengths must be finite and > 0, got {sole}")
        self.contact_model = contact_model
        self.sole = sole
        if len(legs) == 0:
            raise InvalidInput("legs", "at least one leg (name -> foot frame) is needed")
        self.legs: tuple[str, ...] = tuple(legs)
        self.foot_frames: tuple[str, ...] = tuple(legs[leg] for leg in self.legs)
        frame_names = [f.name for f in model.frames]
        ids = []
        for fname in self.foot_frames:
            if not model.existFrame(fname):
                raise UnknownFrame(fname, frame_names)
            ids.append(model.getFrameId(fname))
        self.foot_frame_ids: tuple[int, ...] = tuple(ids)
        # Leg chains: the moving joints that support each foot frame, body to foot.
        base_joints = {1} if base != "fixed" else set()
        leg_joints: dict[str, tuple[str, ...]] = {}
        self._leg_joint_ids: dict[str, tuple[int, ...]] = {}
        seen: dict[int, str] = {}
        for leg, fid in zip(self.legs, self.foot_frame_ids, strict=True):
            parent = model.frames[fid].parentJoint
            chain = [j for j in model.supports[parent] if j != 0 and j not in base_joints]
            if not chain:
                raise InvalidInput("legs", f"foot frame of leg {leg} is not moved by any leg joint")
            for j in chain:
                if j in seen:
                    raise InvalidInput(
                        "legs",
                        f"joint {model.names[j]} is shared by legs {seen[j]} and {leg}; "
                        "legs must be separate chains",
                    )
                seen[j] = leg
            self._leg_joint_ids[leg] = tuple(chain)
            leg_joints[leg] = tuple(model.names[j] for j in chain)
        self.leg_joints: Mapping[str, tuple[str, ...]] = MappingProxyType(leg_joints)
        others = [
            j
            for j in range(1, model.njoints)
            if j not in seen and j not in base_joints and model.joints[j].nv > 0
        ]
        act_ids = [j for leg in self.legs for j in self._leg_joint_ids[leg]] + others
        for j in act_ids:
            if model.joints[j].nv != 1:
                raise InvalidInput(
                    "model", f"joint {model.names[j]} has {model.joints[j].nv} DoF; legs need 1-DoF"
                )
        self.actuated_joints: tuple[str, ...] = tuple(model.names[j] for j in act_ids)
        self._actuated_joint_ids = tuple(act_ids)
        self.actuated_v_idx = _readonly(np.array([model.joints[j].idx_v for j in act_ids], int))
        self.actuated_q_idx = _readonly(np.array([model.joints[j].idx_q for j in act_ids], int))
        for given in (torque_limits, motor_overrides):
            for joint in given or {}:
                if joint not in self.actuated_joints:
                    raise UnknownJoint(joint, self.actuated_joints)
        effort = np.array(model.effortLimit, dtype=float)
        for joint, value in (torque_limits or {}).items():
            limit = positive_real(f"torque_limits[{joint!r}]", value, unit="N·m")
            effort[self.actuated_v_idx[self.actuated_joints.index(joint)]] = limit
        if torque_limits:
            model.effortLimit = effort
        self.torque_limits = _readonly(effort[self.actuated_v_idx].copy())
        specs = {**(motors or {}), **(motor_overrides or {})}
        self.motors: tuple[Motor, ...] = tuple(
            Motor(**vars(specs.get(name, DEFAULT_MOTOR))) for name in self.actuated_joints
        )
        self.joule_weights = _readonly(np.array([m.joule_weight for m in self.motors]))
        self.knee_forward: Mapping[str, bool] = MappingProxyType(dict(knee_forward or {}))
        self.n_base_v = model.nv - len(act_ids) if base != "fixed" else 0
        C = np.zeros((model.nv, len(act_ids)))
        C[self.actuated_v_idx, np.arange(len(act_ids))] = 1.0
        self.C = _readonly(C)
        self._leg_v_idx = {
            leg: _readonly(
                np.array([model.joints[j].idx_v for j in self._leg_joint_ids[leg]], dtype=int)
            )
            for leg in self.legs
        }
        self._leg_u_idx = {}
        pos = 0
        for leg in self.legs:
            n = len(self._leg_joint_ids[leg])
            self._leg_u_idx[leg] = _readonly(np.arange(pos, pos + n))
            pos += n
        self._collision_model = collision_model.clone() if collision_model is not None else None
        self._visual_model = visual_model.clone() if visual_model is not None else None
        self._local = threading.local()  # per-thread pin.Data behind :attr:`data`
        self._check_mass_matrix()
        self._frozen = True

    def __setattr__(self, name: str, value: object) -> None:
        if getattr(self, "_frozen", False):
            raise FrozenInstanceError(
                f"cannot assign to Robot.{name}: a robot is complete when built; pass the value "
                "to its constructor (Robot.from_urdf, from_model, ...)"
            )
        super().__setattr__(name, value)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        legs: Mapping[str, str] | None = None,
        base: str = "free_flyer",
        contact_model: str = "point",
        sole: tuple[float, float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        name: str | None = None,
        knee_forward: Mapping[str, bool] | None = None,
        torque_limits: Mapping[str, float] | None = None,
        motors: Mapping[str, MotorSpec | Motor] | None = None,
    ) -> Robot:
        """Build a robot from a URDF file.

        Args:
            path: The URDF file.
            legs: Leg name -> foot frame name (a URDF link or joint name), in leg order. Default:
                a quadruped's feet found by :func:`discover_legs` (roles FR, HR, FL, HL).
            base: ``"paper"``, ``"free_flyer"`` or ``"fixed"`` (docs/conventions.md).
            contact_model: ``"point"`` (3 force rows per stance leg), ``"paper"`` (5 rows, m = 5
                per leg as the paper) or ``"flat"`` (6 rows).
            sole: Sole half-lengths ``(hx, hy)`` [m] along world x, y when the foot is level;
                needed by the ``paper`` and ``flat`` models (centre-of-pressure limits).
            package_dirs: Folders in which ``package://`` URIs resolve (meshes, for display and
                MuJoCo only).
            name: Robot name (default: the file's stem).
            knee_forward: Per leg, True when the knee bends forward (knee ahead of the hip-foot
                line); used by inverse kinematics. Default: planners choose per robot.
            torque_limits: Joint name -> torque limit [N·m] replacing the URDF's ``effort`` (for
                placeholders; the model's ``effortLimit`` gets the same value).
            motors: Joint name -> motor parameters replacing the URDF transmission's (or the
                default :data:`DEFAULT_MOTOR`).

        Returns:
            The robot.

        Raises:
            InvalidURDF: Missing, unreadable, malformed, unsafe or physically invalid file, over
                a limit of ``docs/limits.md`` (size, joints, links, depth), or a mesh reference
                outside the URDF's folder and the package folders (absolute, ``..``, other URI
                schemes); a mesh that merely does not exist is accepted (dynamics need none).
            InvalidInput: Unknown base or contact model, bad sole, legs that are not serial
                chains, no four leg tips to discover, a non-positive torque limit.
            UnknownFrame: A foot frame that is not in the model (the message lists the frames).
            UnknownJoint: An override names a joint that is not actuated.
        """
        _check_base(base)
        desc = read_urdf(path)
        mesh_references(desc, package_dirs)  # refuses meshes outside the allowed folders
        root = _base_joint(base)
        try:
            if root is None:
                model = pin.buildModelFromXML(desc.xml)
            else:
                model = pin.buildModelFromXML(desc.xml, root)
        except (RuntimeError, ValueError) as exc:  # pinocchio's own parse errors
            raise InvalidURDF(
                str(path), f"Pinocchio could not build a model: {_one_line(exc)}"
            ) from exc
        if base != "fixed":
            model.names[1] = "base"
        if legs is None:
            legs = discover_legs(model, source=str(path))
        return cls(
            name=name or Path(path).stem,
            base=base,
            model=model,
            legs=legs,
            contact_model=contact_model,
            sole=sole,
            motors=desc.motors,
            torque_limits=torque_limits,
            motor_overrides=motors,
            package_dirs=package_dirs,
            knee_forward=knee_forward,
            urdf_path=Path(path),
        )

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        *,
        legs: Mapping[str, str] | None = None,
        geometry_models: tuple[pin.GeometryModel | None, pin.GeometryModel | None] | None = None,
        base: str | None = None,
        contact_model: str = "point",
        sole: tuple[float, float] | None = None,
        name: str | None = None,
        knee_forward: Mapping[str, bool] | None = None,
        torque_limits: Mapping[str, float] | None = None,
        motors: Mapping[str, MotorSpec | Motor] | None = None,
    ) -> Robot:
        """Build a robot from a Pinocchio model (a copy is taken; the caller's is not changed).

        Args:
            model: The ``pin.Model``. Its root joint gives the base (:func:`model_base`): a
                FreeFlyer, the paper's composite PX, PY, PZ, RX, RY, or none (fixed).
            legs: Leg name -> foot frame name, in leg order. Default: a quadruped's feet found
                by :func:`discover_legs` (roles FR, HR, FL, HL).
            geometry_models: ``(collision_model, visual_model)`` of the model (either may be
                None); copied. Used by :meth:`geometry_model`, :meth:`to_robot_wrapper` and the
                viewer.
            base: The expected base (``"paper"``, ``"free_flyer"`` or ``"fixed"``), checked
                against the model's root joint; None (default) accepts the model's.
            contact_model: ``"point"``, ``"paper"`` or ``"flat"`` (see :meth:`from_urdf`).
            sole: Sole half-lengths ``(hx, hy)`` [m] (``"paper"`` and ``"flat"`` need them).
            name: Robot name (default: ``model.name``, else ``"robot"``).
            knee_forward: Per leg, True when the knee bends forward.
            torque_limits: Joint name -> torque limit [N·m] replacing ``model.effortLimit``.
            motors: Joint name -> motor parameters (default :data:`DEFAULT_MOTOR`, assumed).

        Returns:
            The robot (``urdf_path`` and ``mjcf_path`` None).

        Raises:
            InvalidInput: Not a ``pin.Model``, a base that is not the model's, an unsupported
                root joint, no four leg tips to discover, bad geometry models, and the checks of
                :meth:`from_urdf` (legs, sole, contact model, limits, positive definite mass
                matrix).
            UnknownFrame: A foot frame that is not in the model.
            UnknownJoint: An override names a joint that is not actuated.
        """
        if not isinstance(model, pin.Model):
            raise InvalidInput("model", f"got {type(model).__name__}; expected a pinocchio.Model")
        found = model_base(model)
        if base is not None and _check_base(base) != found:
            raise InvalidInput(
                "base",
                f"{base!r}, but the model's root joint makes it {found!r}; build the model with "
                f"the root joint you want (e.g. Robot.from_urdf(path, base={base!r}))",
            )
        collision, visual = _geometry_pair(geometry_models)
        model = pin.Model(model)
        if found != "fixed":
            model.names[1] = "base"
        label = f"model {model.name!r}" if model.name else "model"
        if legs is None:
            legs = discover_legs(model, source=label)
        return cls(
            name=name or model.name or "robot",
            base=found,
            model=model,
            legs=legs,
            contact_model=contact_model,
            sole=sole,
            torque_limits=torque_limits,
            motor_overrides=motors,
            knee_forward=knee_forward,
            collision_model=collision,
            visual_model=visual,
        )

    @classmethod
    def from_robot_wrapper(cls, robot_wrapper: pin.RobotWrapper, **kwargs: Any) -> Robot:
        """Build a robot from a ``pin.RobotWrapper``: its model and its geometry models.

        Args:
            robot_wrapper: The wrapper (``model``, ``collision_model``, ``visual_model``).
            **kwargs: The keyword arguments of :meth:`from_model` except ``geometry_models``.

        Returns:
            The robot.

        Raises:
            InvalidInput: Not a ``pin.RobotWrapper``, ``geometry_models`` given, and the errors of
                :meth:`from_model`.
        """
        if not isinstance(robot_wrapper, pin.RobotWrapper):
            raise InvalidInput(
                "robot_wrapper",
                f"got {type(robot_wrapper).__name__}; expected a pinocchio.RobotWrapper",
            )
        if "geometry_models" in kwargs:
            raise InvalidInput(
                "geometry_models", "taken from the RobotWrapper; use Robot.from_model to pass them"
            )
        geometry = (robot_wrapper.collision_model, robot_wrapper.visual_model)
        return cls.from_model(robot_wrapper.model, geometry_models=geometry, **kwargs)

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        *,
        legs: Mapping[str, str] | None = None,
        base: str = "free_flyer",
        contact_model: str = "point",
        sole: tuple[float, float] | None = None,
        name: str | None = None,
        knee_forward: Mapping[str, bool] | None = None,
        torque_limits: Mapping[str, float] | None = None,
        motors: Mapping[str, MotorSpec | Motor] | None = None,
    ) -> Robot:
        """Build a robot from an MJCF (MuJoCo XML) file, through Pinocchio's MJCF parser.

        The file (and its includes) is first checked for safety (:func:`~quadruped_dyn.urdf_io.
        check_mjcf`). Pinocchio reads bodies, joints (``range`` -> position limits,
        ``actuatorfrcrange`` -> ``effortLimit``) and inertials; a body without a joint is a fixed
        frame (a foot, say). MJCF has no motor resistance or torque constant: every joint gets
        :data:`DEFAULT_MOTOR` unless ``motors`` says otherwise. A joint without
        ``actuatorfrcrange`` has no torque limit (``effortLimit`` is Pinocchio's default, the
        largest float); give ``torque_limits`` for those.

        Args:
            path: The MJCF file.
            legs: Leg name -> foot frame name (an MJCF body name), in leg order. Default: a
                quadruped's feet found by :func:`discover_legs`.
            base: ``"free_flyer"`` (default), ``"paper"`` or ``"fixed"``: the root joint added to
                the root body. When the root body has its own ``<freejoint/>``, only
                ``"free_flyer"`` fits and the file's joint is used.
            contact_model: ``"point"``, ``"paper"`` or ``"flat"`` (see :meth:`from_urdf`).
            sole: Sole half-lengths ``(hx, hy)`` [m] (``"paper"`` and ``"flat"`` need them).
            name: Robot name (default: the file's stem).
            knee_forward: Per leg, True when the knee bends forward.
            torque_limits: Joint name -> torque limit [N·m] replacing the file's.
            motors: Joint name -> motor parameters (default :data:`DEFAULT_MOTOR`, assumed).

        Returns:
            The robot (``mjcf_path`` set).

        Raises:
            InvalidMJCF: Missing, unreadable, unsafe or malformed file, not an MJCF (a URDF,
                say), a file Pinocchio cannot parse, a mass matrix that is not positive definite.
            InvalidInput: Unknown base, or one the file's free joint excludes, and the checks of
                :meth:`from_urdf`.
            UnknownFrame: A foot frame that is not in the model.
        """
        _check_base(base)
        p = check_mjcf(path)
        try:
            model = pin.buildModelFromMJCF(str(p))
            own = model_base(model)
            if own == "fixed" and base != "fixed":
                root = pin.JointModel(_base_joint(base))
                model = pin.buildModelFromMJCFAndRootJoint(str(p), root, "base")
        except (RuntimeError, ValueError) as exc:  # pinocchio's own parse errors
            raise InvalidMJCF(
                str(path), f"Pinocchio could not build a model: {_one_line(exc)}"
            ) from exc
        if own != "fixed" and own != base:
            raise InvalidInput(
                "base", f"{base!r}, but the MJCF's root body has a free joint: use 'free_flyer'"
            )
        if base != "fixed":
            model.names[1] = "base"
        if legs is None:
            legs = discover_legs(model, source=str(path))
        return cls(
            name=name or Path(path).stem,
            base=base,
            model=model,
            legs=legs,
            contact_model=contact_model,
            sole=sole,
            torque_limits=torque_limits,
            motor_overrides=motors,
            knee_forward=knee_forward,
            mjcf_path=p,
        )

    @classmethod
    def collie2(cls, *, base: str = "paper", contact_model: str = "paper") -> Robot:
        """The shipped Collie-2 model (``urdf/collie2.urdf``, generated from its parameter file).

        Args:
            base: ``"paper"`` (n = 25 as in the paper), ``"free_flyer"`` or ``"fixed"``.
            contact_model: ``"paper"`` (default, m = 5 per stance leg), ``"point"`` or ``"flat"``.

        Returns:
            The robot, legs ``FR, HR, FL, HL`` with foot frames ``<LEG>_foot`` at the sole centres,
            motors from the URDF's transmissions, torque limits from its ``effort``.

        Raises:
            InvalidURDF: The shipped files are missing (a broken install).
        """
        return cls.from_urdf(
            collie2_urdf_path(),
            legs=COLLIE2_LEGS,
            base=base,
            contact_model=contact_model,
            sole=collie2_sole(),
            name="collie2",
            knee_forward=COLLIE2_KNEE_FORWARD,
        )

    def _check_mass_matrix(self) -> None:
        q = self.neutral()
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        w = np.linalg.eigvalsh(M)
        if not np.all(np.isfinite(w)) or w[0] <= 1e-12 * max(1.0, w[-1]):
            problem = (
                f"the mass matrix is not positive definite (smallest eigenvalue {w[0]:.3e}): a "
                "moving link without mass or inertia"
            )
            if self.urdf_path is not None:
                raise InvalidURDF(str(self.urdf_path), problem)
            if self.mjcf_path is not None:
                raise InvalidMJCF(str(self.mjcf_path), problem)
            raise InvalidInput("model", problem)

    # ------------------------------------------------------------------ interop
    def geometry_model(
        self, geom_type: pin.GeometryType = pin.GeometryType.VISUAL
    ) -> pin.GeometryModel:
        """The robot's collision or visual geometry, as a new ``pin.GeometryModel``.

        From the geometry models given at construction (:meth:`from_model`), else read from the
        URDF (with :attr:`package_dirs`, only the mesh files the confinement rule of
        :func:`~quadruped_dyn.urdf_io.resolve_resource` allows; a missing one is dropped with a
        warning) or the MJCF
        (``pin.buildGeomFromMJCF``); an empty model when there is none. Each call returns a new
        object, so changing it does not change the robot.

        Args:
            geom_type: ``pin.GeometryType.VISUAL`` (default) or ``pin.GeometryType.COLLISION``.

        Returns:
            The geometry model; its objects' ``parentJoint`` refer to :attr:`model`.

        Raises:
            InvalidInput: ``geom_type`` is not a ``pin.GeometryType``.
            InvalidURDF: A mesh reference outside the allowed folders, or Pinocchio cannot load
                the URDF's geometry (a mesh that does not parse, say).
            InvalidMJCF: Pinocchio cannot load the MJCF's geometry.
        """
        if not isinstance(geom_type, pin.GeometryType):
            raise InvalidInput(
                "geom_type", f"{geom_type!r}; valid: pin.GeometryType.VISUAL or .COLLISION"
            )
        stored = (
            self._collision_model if geom_type == pin.GeometryType.COLLISION else self._visual_model
        )
        if stored is not None:
            return stored.clone()
        try:
            if self.urdf_path is not None:
                # only the meshes the confinement rule allows, at their resolved paths
                # (docs/limits.md): a reference outside the URDF's folder and the package
                # folders is refused, a missing mesh is dropped with a warning
                kind = "collision" if geom_type == pin.GeometryType.COLLISION else "visual"
                desc = read_urdf(self.urdf_path)
                xml = ET.tostring(
                    resolved_geometry_xml(desc, self.package_dirs, kind=kind, missing="drop"),
                    encoding="unicode",
                )
                return pin.buildGeomFromUrdfString(self.model, xml, geom_type)
            if self.mjcf_path is not None:
                return pin.buildGeomFromMJCF(self.model, str(self.mjcf_path), geom_type)
        except (RuntimeError, ValueError) as exc:
            what = f"Pinocchio could not load the {geom_type.name.lower()} geometry: "
            what += _one_line(exc)
            if self.urdf_path is not None:
                raise InvalidURDF(str(self.urdf_path), what) from exc
            raise InvalidMJCF(str(self.mjcf_path), what) from exc
        return pin.GeometryModel()

    def to_robot_wrapper(self) -> pin.RobotWrapper:
        """A ``pin.RobotWrapper`` of this robot, for Pinocchio's own algorithms and viewers.

        Its model is a copy of :attr:`model` (same joints, frames, inertias, limits, so
        ``rw.mass(q)`` is the engine's A), with the collision and visual geometry of
        :meth:`geometry_model`. Changing the wrapper does not change the robot.

        Returns:
            The wrapper.

        Raises:
            InvalidURDF: The URDF's geometry cannot be loaded (InvalidMJCF for an MJCF).
        """
        return pin.RobotWrapper(
            pin.Model(self.model),
            self.geometry_model(pin.GeometryType.COLLISION),
            self.geometry_model(pin.GeometryType.VISUAL),
        )

    # ------------------------------------------------------------------ helpers
    @property
    def data(self) -> pin.Data:
        """This thread's Pinocchio data for :attr:`model` (created on first use in a thread).

        The engine's algorithms write into it (docs/threads.md): each thread gets its own, so
        one robot can be used from several threads at once. Its contents are scratch space,
        overwritten by the next engine call in the same thread.
        """
        try:
            return self._local.data
        except AttributeError:
            data = self._local.data = self.model.createData()
            return data

    def new_data(self) -> pin.Data:
        """A new Pinocchio data for :attr:`model`, the caller's own (the engine never uses it)."""
        return self.model.createData()

    @property
    def nq(self) -> int:
        """Configuration size."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Velocity size n (the paper's n = 25 for Collie-2 with the paper base)."""
        return int(self.model.nv)

    @property
    def k(self) -> int:
        """Number of actuated joints (the paper's k = 20 for Collie-2)."""
        return len(self.actuated_joints)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(pin.computeTotalMass(self.model))

    def leg_index(self, leg: str) -> int:
        """Index of ``leg`` in :attr:`legs`.

        Raises:
            UnknownLeg: ``leg`` is not one of the robot's legs.
        """
        try:
            return self.legs.index(leg)
        except ValueError:
            raise UnknownLeg(leg, self.legs) from None

    def check_legs(self, legs: Sequence[str]) -> tuple[str, ...]:
        """Validate a set of leg names; returns them in the robot's leg order.

        Raises:
            UnknownLeg: A name that is not a leg.
            InvalidInput: A leg named twice.
        """
        if isinstance(legs, str):
            legs = (legs,)
        legs = tuple(legs)
        for leg in legs:
            self.leg_index(leg)
        if len(set(legs)) != len(legs):
            raise InvalidInput("stance", f"a leg is named twice in {legs}")
        return tuple(leg for leg in self.legs if leg in legs)

    def leg_v_indices(self, leg: str) -> np.ndarray:
        """Velocity indices of a leg's joints, shape (joints of the leg,)."""
        self.leg_index(leg)
        return self._leg_v_idx[leg]

    def leg_u_indices(self, leg: str) -> np.ndarray:
        """Indices of a leg's joints in the torque vector ``u``."""
        self.leg_index(leg)
        return self._leg_u_idx[leg]

    def joint_id(self, name: str) -> int:
        """Pinocchio joint id of a joint name.

        Raises:
            UnknownJoint: No such joint.
        """
        if not self.model.existJointName(name):
            raise UnknownJoint(name, list(self.model.names)[1:])
        return int(self.model.getJointId(name))

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of a frame name.

        Raises:
            UnknownFrame: No such frame.
        """
        if not self.model.existFrame(name):
            raise UnknownFrame(name, [f.name for f in self.model.frames])
        return int(self.model.getFrameId(name))

    def neutral(self) -> FloatArray:
        """Pinocchio's neutral configuration, shape (nq,)."""
        q: FloatArray = pin.neutral(self.model)
        return q

    def check_state(
        self, q: ArrayLike, v: ArrayLike | None = None, a: ArrayLike | None = None
    ) -> tuple[FloatArray, ...]:
        """Validate state arrays: float, finite, shapes (nq,), (nv,), (nv,), within the limits.

        Configurations [m, rad] are limited to ``|q_i| <= 1e5``, velocities [m/s, rad/s] to
        ``|v_i| <= 1e4`` and accelerations [m/s², rad/s²] to ``|a_i| <= 1e6``
        (:data:`~quadruped_dyn.validation.MAX_POSITION`, ``MAX_SPEED``, ``MAX_ACCELERATION``,
        docs/limits.md).

        Returns:
            The arrays as contiguous float64 copies (those given).

        Raises:
            InvalidInput: Wrong shape or dtype, NaN or infinite values, a value over its limit.
        """
        out = [finite_vector("q", q, self.nq)]
        check_motion("q", out[0], MAX_POSITION)
        if v is not None:
            out.append(finite_vector("v", v, self.nv))
            check_motion("v", out[-1], MAX_SPEED)
        if a is not None:
            out.append(finite_vector("a", a, self.nv))
            check_motion("a", out[-1], MAX_ACCELERATION)
        return tuple(out)

    def foot_placements(self, q: ArrayLike) -> list[pin.SE3]:
        """World placements of the foot frames at ``q`` (leg order)."""
        (q,) = self.check_state(q)
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return [data.oMf[f].copy() for f in self.foot_frame_ids]

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, base={self.base!r}, nq={self.nq}, nv={self.nv}, k={self.k}, "
            f"legs={self.legs}, contact_model={self.contact_model!r})"
        )


def joint_rows(robot: Robot) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The robot's joints by position in the leg chains: one row per position, then the rest.

    Row j holds the j-th joint of every leg chain, in ``robot.legs`` order (``""`` where a chain is
    shorter), named by what its joints' names share after the leg prefix (the text up to the
    first ``_``: ``FR_hip_roll`` and ``HL_hip_roll`` give ``hip_roll``), else ``joint j``. The
    actuated joints of no leg follow in rows of ``len(robot.legs)`` named ``other`` (``""``
    padded). The rows of the torque figure (:func:`quadruped_dyn.plots.joint_groups`) and the
    joint groups of the actuator sizing (:func:`quadruped_dyn.sizing.default_groups`).

    Args:
        robot: The robot.

    Returns:
        ``(name, joint names)`` per row, each of ``len(robot.legs)`` names.
    """
    chains = [robot.leg_joints[leg] for leg in robot.legs]
    rows = []
    for j in range(max(len(c) for c in chains)):
        names = tuple(c[j] if j < len(c) else "" for c in chains)
        suffixes = {n.split("_", 1)[1] if "_" in n else n for n in names if n}
        rows.append((suffixes.pop() if len(suffixes) == 1 else f"joint {j + 1}", names))
    in_legs = {n for c in chains for n in c}
    others = [n for n in robot.actuated_joints if n not in in_legs]
    width = len(robot.legs)
    for i in range(0, len(others), width):
        row = tuple(others[i : i + width])
        rows.append(("other", row + ("",) * (width - len(row))))
    return tuple(rows)

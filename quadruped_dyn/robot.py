"""The robot model: a Pinocchio model plus legs, feet, actuated joints, motors and limits.

A :class:`Robot` is built from a URDF (read safely, see :mod:`quadruped_dyn.urdf_io`) with one of
the bases of DESIGN.md section 3:

* ``"paper"``: the paper's base coordinates x, y, z, roll φ1, pitch φ2 (Pinocchio composite joint
  PX, PY, PZ, RX, RY; nq = nv = 5 + joints), n = 25 for Collie-2 as in the paper;
* ``"free_flyer"``: Pinocchio's FreeFlyer (nq = 7 + joints, nv = 6 + joints);
* ``"fixed"``: the body welded to the world (tests only).

Each leg is the kinematic chain from the base to its foot frame; its joints are found from the
model's tree, so any quadruped whose legs are serial chains works. The actuated joints are the legs'
joints in leg order (then any other moving joint), and fix the order of the torque vector ``u``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from quadruped_dyn.exceptions import InvalidInput, InvalidURDF, UnknownFrame, UnknownLeg
from quadruped_dyn.urdf_io import MotorSpec, mesh_references, read_urdf

__all__ = ["BASES", "CONTACT_MODELS", "Motor", "Robot", "repository_root"]

BASES = ("paper", "free_flyer", "fixed")
CONTACT_MODELS = ("point", "paper", "flat")

#: Wrench components ``[fx, fy, fz, mx, my, mz]`` (indices) that each contact model constrains.
CONTACT_COMPONENTS: dict[str, tuple[int, ...]] = {
    "point": (0, 1, 2),
    "paper": (0, 1, 2, 3, 4),
    "flat": (0, 1, 2, 3, 4, 5),
}

#: Motor parameters used when a URDF has no transmission for a joint (assumed: they make the
#: Joule objective of eq. 21 proportional to the torque objective of eq. 26).
DEFAULT_MOTOR = MotorSpec(resistance=1.0, gear_ratio=1.0, torque_constant=1.0, assumed=True)


def repository_root() -> Path:
    """The repository root (the folder that holds ``urdf/`` and ``quadruped_dyn/``)."""
    return Path(__file__).resolve().parent.parent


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


def _base_joint(base: str):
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


class Robot:
    """A legged robot: Pinocchio model, legs, foot frames, actuated joints, motors and limits.

    Build it with :meth:`from_urdf` or :meth:`collie2`; the constructor is not meant to be called
    directly.

    Attributes:
        name: Robot name.
        urdf_path: The URDF file it was built from.
        base: ``"paper"``, ``"free_flyer"`` or ``"fixed"``.
        model: The Pinocchio model (do not modify).
        legs: Leg names, in the order used for per-leg arrays (e.g. wrench, contact).
        foot_frames: Foot frame name per leg (same order as ``legs``).
        foot_frame_ids: Pinocchio frame ids of the feet, same order.
        leg_joints: Per leg, the names of its joints from the body to the foot.
        actuated_joints: Names of the actuated joints; the order of the torque vector ``u`` (k,).
        actuated_v_idx: Velocity indices of the actuated joints, shape (k,).
        contact_model: Default contact model, ``"point"``, ``"paper"`` or ``"flat"``.
        sole: Sole half-lengths ``(hx, hy)`` [m] along the foot's x and y, or None (point feet).
        motors: One :class:`Motor` per actuated joint.
        torque_limits: Joint torque limits [N·m], shape (k,), from the URDF ``effort``.
    """

    def __init__(
        self,
        *,
        name: str,
        urdf_path: Path,
        base: str,
        model: pin.Model,
        legs: Mapping[str, str],
        contact_model: str,
        sole: tuple[float, float] | None,
        motors: Mapping[str, MotorSpec],
        package_dirs: Sequence[str] = (),
        knee_forward: Mapping[str, bool] | None = None,
    ):
        self.name = name
        self.urdf_path = Path(urdf_path)
        self.base = base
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
        self.leg_joints: dict[str, tuple[str, ...]] = {}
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
            self.leg_joints[leg] = tuple(model.names[j] for j in chain)
        others = [
            j
            for j in range(1, model.njoints)
            if j not in seen and j not in base_joints and model.joints[j].nv > 0
        ]
        act_ids = [j for leg in self.legs for j in self._leg_joint_ids[leg]] + others
        for j in act_ids:
            if model.joints[j].nv != 1:
                raise InvalidInput(
                    "urdf", f"joint {model.names[j]} has {model.joints[j].nv} DoF; legs need 1-DoF"
                )
        self.actuated_joints: tuple[str, ...] = tuple(model.names[j] for j in act_ids)
        self._actuated_joint_ids = tuple(act_ids)
        self.actuated_v_idx = np.array([model.joints[j].idx_v for j in act_ids], dtype=int)
        self.actuated_q_idx = np.array([model.joints[j].idx_q for j in act_ids], dtype=int)
        self.torque_limits = np.array(model.effortLimit)[self.actuated_v_idx].astype(float)
        self.motors: tuple[Motor, ...] = tuple(
            Motor(**vars(motors.get(name, DEFAULT_MOTOR))) for name in self.actuated_joints
        )
        self.knee_forward = dict(knee_forward or {})
        self.n_base_v = model.nv - len(act_ids) if base != "fixed" else 0
        C = np.zeros((model.nv, len(act_ids)))
        C[self.actuated_v_idx, np.arange(len(act_ids))] = 1.0
        C.setflags(write=False)
        self.C = C
        self.joule_weights = np.array([m.joule_weight for m in self.motors])
        self._leg_v_idx = {
            leg: np.array([model.joints[j].idx_v for j in self._leg_joint_ids[leg]], dtype=int)
            for leg in self.legs
        }
        self._leg_u_idx = {}
        pos = 0
        for leg in self.legs:
            n = len(self._leg_joint_ids[leg])
            self._leg_u_idx[leg] = np.arange(pos, pos + n)
            pos += n
        self.data = model.createData()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        legs: Mapping[str, str],
        base: str = "free_flyer",
        contact_model: str = "point",
        sole: tuple[float, float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        name: str | None = None,
        knee_forward: Mapping[str, bool] | None = None,
    ) -> Robot:
        """Build a robot from a URDF file.

        Args:
            path: The URDF file.
            legs: Leg name -> foot frame name (a URDF link or joint name), in leg order.
            base: ``"paper"``, ``"free_flyer"`` or ``"fixed"`` (DESIGN.md section 3).
            contact_model: ``"point"`` (3 force rows per stance leg), ``"paper"`` (5 rows, m = 5
                per leg as the paper) or ``"flat"`` (6 rows).
            sole: Sole half-lengths ``(hx, hy)`` [m] along world x, y when the foot is level;
                needed by the ``paper`` and ``flat`` models (centre-of-pressure limits).
            package_dirs: Folders in which ``package://`` URIs resolve (meshes, for display and
                MuJoCo only).
            name: Robot name (default: the file's stem).
            knee_forward: Per leg, True when the knee bends forward (knee ahead of the hip-foot
                line); used by inverse kinematics. Default: planners choose per robot.

        Returns:
            The robot.

        Raises:
            InvalidURDF: Missing, unreadable, malformed, unsafe or physically invalid file, over
                a limit of ``docs/limits.md`` (size, joints, links, depth), or a mesh reference
                outside the URDF's folder and the package folders (absolute, ``..``, other URI
                schemes); a mesh that merely does not exist is accepted (dynamics need none).
            InvalidInput: Unknown base or contact model, bad sole, legs that are not serial chains.
            UnknownFrame: A foot frame that is not in the model (the message lists the frames).
        """
        if base not in BASES:
            raise InvalidInput("base", f"{base!r}; valid: {', '.join(BASES)}")
        desc = read_urdf(path)
        mesh_references(desc, package_dirs)  # refuses meshes outside the allowed folders
        root = _base_joint(base)
        try:
            if root is None:
                model = pin.buildModelFromXML(desc.xml)
            else:
                model = pin.buildModelFromXML(desc.xml, root)
        except (RuntimeError, ValueError) as exc:  # pinocchio's own parse errors
            raise InvalidURDF(str(path), f"Pinocchio could not build a model: {exc}") from exc
        if base != "fixed":
            model.names[1] = "base"
        robot = cls(
            name=name or Path(path).stem,
            urdf_path=Path(path),
            base=base,
            model=model,
            legs=legs,
            contact_model=contact_model,
            sole=sole,
            motors=desc.motors,
            package_dirs=[str(p) for p in package_dirs],
            knee_forward=knee_forward,
        )
        robot._check_mass_matrix()
        return robot

    @classmethod
    def collie2(cls, *, base: str = "paper", contact_model: str = "paper") -> Robot:
        """The shipped Collie-2 model (``urdf/collie2.urdf``, generated from its parameter file).

        Args:
            base: ``"paper"`` (n = 25 as in the paper), ``"free_flyer"`` or ``"fixed"``.
            contact_model: ``"paper"`` (default, m = 5 per stance leg), ``"point"`` or ``"flat"``.

        Returns:
            The robot, legs ``FR, HR, FL, HL`` with foot frames ``<LEG>_foot`` at the sole centres.
        """
        from quadruped_dyn.registry import get_robot_spec

        return get_robot_spec("collie2").build(base=base, contact_model=contact_model)

    def _check_mass_matrix(self) -> None:
        q = self.neutral()
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        w = np.linalg.eigvalsh(M)
        if not np.all(np.isfinite(w)) or w[0] <= 1e-12 * max(1.0, w[-1]):
            raise InvalidURDF(
                str(self.urdf_path),
                f"the mass matrix is not positive definite (smallest eigenvalue {w[0]:.3e}): a "
                "moving link without mass or inertia",
            )

    # ------------------------------------------------------------------ helpers
    @property
    def nq(self) -> int:
        """Configuration size."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Velocity size n (the paper's n = 25 for Collie-2 with the paper base)."""
        return self.model.nv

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
        from quadruped_dyn.exceptions import UnknownJoint

        if not self.model.existJointName(name):
            raise UnknownJoint(name, list(self.model.names)[1:])
        return self.model.getJointId(name)

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of a frame name.

        Raises:
            UnknownFrame: No such frame.
        """
        if not self.model.existFrame(name):
            raise UnknownFrame(name, [f.name for f in self.model.frames])
        return self.model.getFrameId(name)

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration, shape (nq,)."""
        return pin.neutral(self.model)

    def check_state(self, q, v=None, a=None) -> tuple[np.ndarray, ...]:
        """Validate state arrays: float, finite, shapes (nq,), (nv,), (nv,).

        Returns:
            The arrays as contiguous float64 copies (those given).

        Raises:
            InvalidInput: Wrong shape or dtype, NaN or infinite values.
        """
        out = [_vector("q", q, self.nq)]
        if v is not None:
            out.append(_vector("v", v, self.nv))
        if a is not None:
            out.append(_vector("a", a, self.nv))
        return tuple(out)

    def foot_placements(self, q) -> list[pin.SE3]:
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


def _vector(name: str, x, n: int) -> np.ndarray:
    try:
        arr = np.asarray(x)
    except Exception as exc:  # noqa: BLE001 - anything numpy cannot read
        raise InvalidInput(name, f"not an array ({exc})") from exc
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise InvalidInput(name, f"dtype {arr.dtype} is not a real number type")
    if arr.shape != (n,):
        raise InvalidInput(name, f"shape {arr.shape}, expected ({n},)")
    arr = np.ascontiguousarray(arr, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr))
        raise InvalidInput(name, f"non-finite values at indices {bad.tolist()}")
    return arr

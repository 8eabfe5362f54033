"""Registry of known robots: adding a robot is one :class:`RobotSpec` and one registry line.

``get_robot("collie2")`` builds the shipped Collie-2 model; the other names are the quadrupeds
shipped by example-robot-data (:mod:`quadruped_dyn.robots_erd`): ``a1``, ``anymal_b``, ``b1``,
``go1``, ``go2``, ``hyq``, ``laikago``, ``solo12`` (ANYmal C is specified in :data:`PENDING`, and
:data:`FAILED_ROBOTS` says why each other one is not registered). A name that is not
registered is rejected with the list of names (a user's own URDF goes through
:meth:`quadruped_dyn.robot.Robot.from_urdf` with its leg configuration, or a :class:`RobotSpec`
of its own).

Every robot's legs are named by role, in the order fore-right, hind-right, fore-left, hind-left:
``FR, HR, FL, HL`` (the URDFs' own prefixes differ: Unitree's ``FR, RR, FL, RL``, ANYmal's
``RF, RH, LF, LH``, HyQ's ``rf, rh, lf, lh``); ``legs`` maps each role to the URDF's foot frame.

Values and where they come from (``RobotSpec.notes`` says it per robot):

* **Torque limits** are the URDF joints' ``effort``. They are checked to be positive and below
  :data:`MAX_PLAUSIBLE_EFFORT`; where a URDF has a placeholder (Solo-12: 1000 N·m on every
  joint) the spec's ``torque_limits`` override it with a value from the robot's public
  specification, listed in ``assumed_torque_limits``.
* **Motors** (R, G, K of eq. 21): Collie-2's come from its URDF transmissions (paper values).
  The example-robot-data URDFs have none; where a robot's gear ratio and torque constant are
  public they are given (``motors``) and the unknown resistance is the documented default; every
  other joint gets the documented default :data:`quadruped_dyn.robot.DEFAULT_MOTOR`
  (R = G = K = 1). Either way ``robot.motors[i].assumed`` is True: Joule losses (eq. 21) of these
  robots are then proportional to the integral of squared torques, in W/(N·m)² × N²m² s, not
  measured joules.
* **Knees** (``knee_forward``, used by the inverse kinematics seed): from each robot's own
  standing posture in its example-robot-data SRDF. Unitree robots (A1, Go1, Go2, B1, Laikago)
  have all knees bending backward; ANYmal B/C, HyQ and Solo-12 have the "X" configuration, fore
  knees backward and hind knees forward.
* **Feet**: point feet (``contact_model="point"``, ``sole=None``); the foot frame is the centre of
  the foot sphere, and the contact point is taken there (assumed: the sphere radius, 1-3 cm, is
  neglected).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from quadruped_dyn.data import (
    COLLIE2_KNEE_FORWARD,
    COLLIE2_LEGS,
    collie2_sole,
    collie2_urdf_path,
    repository_root,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownRobot
from quadruped_dyn.robot import DEFAULT_MOTOR, LEG_ROLES, Robot
from quadruped_dyn.robots_erd import example_robot_data_robot, example_robot_data_share
from quadruped_dyn.urdf_io import MotorSpec

if TYPE_CHECKING:
    from quadruped_dyn.trajectory import Trajectory

__all__ = [
    "FAILED_ROBOTS",
    "MAX_PLAUSIBLE_EFFORT",
    "PENDING",
    "ROBOTS",
    "RobotSpec",
    "ROBOT_FILE_SUFFIXES",
    "get_robot",
    "get_robot_spec",
    "robot_by_name_or_path",
    "robot_for_trajectory",
    "robot_names",
]

MAX_PLAUSIBLE_EFFORT = 500.0
"""Largest joint effort [N·m] taken from a URDF as a real torque limit (HyQ's hydraulic joints
have 150 N·m); above it the value is a placeholder and the spec must override it."""

ROLES = LEG_ROLES


@dataclass(frozen=True)
class RobotSpec:
    """How to build one robot.

    Attributes:
        name: Registry name.
        urdf: Callable returning the URDF path (resolved lazily, so a missing optional package
            only matters when that robot is used).
        legs: Leg name -> foot frame name, in leg order (fore-right, hind-right, fore-left,
            hind-left).
        contact_model: Default contact model (``"point"`` for point feet).
        sole: Callable returning sole half-lengths ``(hx, hy)`` [m], or None for point feet.
        package_dirs: Callable returning the folders where ``package://`` URIs resolve.
        knee_forward: Per leg, whether its knee bends forward (for inverse kinematics).
        torque_limits: Joint name -> torque limit [N·m] replacing the URDF's ``effort`` (only for
            placeholders; list them in ``assumed_torque_limits``).
        assumed_torque_limits: Names of the joints whose limits are not the URDF's (assumed from
            a public specification, see ``notes``).
        motors: Joint name -> motor parameters replacing the URDF's (or the default) motor.
        notes: Where the values come from; which are assumed.
    """

    name: str
    urdf: Callable[[], Path]
    legs: dict[str, str]
    contact_model: str = "point"
    sole: Callable[[], tuple[float, float]] | None = None
    package_dirs: Callable[[], list[Path]] = field(default=lambda: [])
    knee_forward: dict[str, bool] = field(default_factory=dict)
    torque_limits: dict[str, float] = field(default_factory=dict)
    assumed_torque_limits: tuple[str, ...] = ()
    motors: dict[str, MotorSpec] = field(default_factory=dict)
    notes: str = ""

    def build(self, *, base: str = "free_flyer", contact_model: str | None = None) -> Robot:
        """Build the :class:`Robot` (see :meth:`Robot.from_urdf` for the arguments).

        Raises:
            InvalidURDF: The URDF is missing or invalid.
            InvalidInput: A torque limit is zero, negative or a placeholder
                (> :data:`MAX_PLAUSIBLE_EFFORT`) that the spec does not override.
            UnknownJoint: An override names a joint that is not actuated.
        """
        robot = Robot.from_urdf(
            self.urdf(),
            legs=self.legs,
            base=base,
            contact_model=contact_model or self.contact_model,
            sole=self.sole() if self.sole is not None else None,
            package_dirs=self.package_dirs(),
            name=self.name,
            knee_forward=self.knee_forward,
            torque_limits=self.torque_limits,
            motors=self.motors,
        )
        bad = [
            (j, float(u))
            for j, u in zip(robot.actuated_joints, robot.torque_limits, strict=True)
            if not (math.isfinite(u) and 0.0 < u <= MAX_PLAUSIBLE_EFFORT)
        ]
        if bad:
            raise InvalidInput(
                "torque_limits",
                f"{self.name}: joint efforts {bad[:4]} N·m are not real limits (must be in "
                f"(0, {MAX_PLAUSIBLE_EFFORT:g}]); give them in RobotSpec.torque_limits",
            )
        return robot


# ----------------------------------------------------------------------- example-robot-data
def _erd(*parts: str) -> Callable[[], Path]:
    return lambda: example_robot_data_robot(*parts)


def _erd_share() -> list[Path]:
    return [example_robot_data_share()]


def _feet(fr: str, hr: str, fl: str, hl: str) -> dict[str, str]:
    return dict(zip(ROLES, (fr, hr, fl, hl), strict=True))


_UNITREE_FEET = _feet("FR_foot", "RR_foot", "FL_foot", "RL_foot")
_ANYMAL_FEET = _feet("RF_FOOT", "RH_FOOT", "LF_FOOT", "LH_FOOT")
_KNEES_BACK = dict.fromkeys(ROLES, False)
_KNEES_X = {"FR": False, "HR": True, "FL": False, "HL": True}  # fore back, hind forward
_ERD_NOTE = (
    "example-robot-data URDF; torque limits = URDF effort; motors = documented default "
    "(assumed, R = G = K = 1); knees from the SRDF standing posture; point feet at the foot "
    "sphere centres (radius neglected, assumed)."
)

#: Solo-12 joints (ODRI actuator module): gear 9, motor torque constant 0.025 N·m/A
#: (blmc_robots / odri_control_interface Solo12 sources); resistance unknown (default, assumed).
_SOLO12_JOINTS = tuple(f"{leg}_{j}" for leg in ROLES for j in ("HAA", "HFE", "KFE"))
_SOLO12_MOTOR = MotorSpec(
    resistance=DEFAULT_MOTOR.resistance, gear_ratio=9.0, torque_constant=0.025, assumed=True
)
_SOLO12_TORQUE = 2.7
"""Solo-12 joint torque limit [N·m]: 0.025 N·m/A × 9 × 12 A, the actuator module's peak torque
(Grimminger et al. 2020, "An open torque-controlled modular robot architecture for legged
locomotion research"); assumed: the URDF's effort is a 1000 N·m placeholder."""


ROBOTS: dict[str, RobotSpec] = {
    "collie2": RobotSpec(
        name="collie2",
        urdf=collie2_urdf_path,
        legs=COLLIE2_LEGS,
        contact_model="paper",
        sole=collie2_sole,
        knee_forward=COLLIE2_KNEE_FORWARD,
        notes="urdf/collie2_params.toml: paper values with their sections, the rest assumed.",
    ),
    "a1": RobotSpec(
        name="a1",
        urdf=_erd("a1_description", "urdf", "a1.urdf"),
        legs=_UNITREE_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_BACK,
        notes="Unitree A1. " + _ERD_NOTE,
    ),
    "go2": RobotSpec(
        name="go2",
        urdf=_erd("go2_description", "urdf", "go2.urdf"),
        legs=_UNITREE_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_BACK,
        notes="Unitree Go2. " + _ERD_NOTE,
    ),
    "laikago": RobotSpec(
        name="laikago",
        urdf=_erd("laikago_description", "urdf", "laikago.urdf"),
        legs=_UNITREE_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_BACK,
        notes="Unitree Laikago. " + _ERD_NOTE + " (Laikago's SRDF does not parse; its knees "
        "follow its joint limits, calf angles <= -0.61 rad: backward.)",
    ),
    "solo12": RobotSpec(
        name="solo12",
        urdf=_erd("solo_description", "robots", "solo12.urdf"),
        legs=_feet("FR_FOOT", "HR_FOOT", "FL_FOOT", "HL_FOOT"),
        package_dirs=_erd_share,
        knee_forward=_KNEES_X,
        torque_limits=dict.fromkeys(_SOLO12_JOINTS, _SOLO12_TORQUE),
        assumed_torque_limits=_SOLO12_JOINTS,
        motors=dict.fromkeys(_SOLO12_JOINTS, _SOLO12_MOTOR),
        notes="ODRI Solo-12. example-robot-data URDF; its efforts are 1000 N·m placeholders: "
        "torque limits 2.7 N·m (0.025 N·m/A × 9 × 12 A, public spec, assumed); motors G = 9, "
        "K = 0.025 N·m/A (ODRI sources), R = 1 Ω (default, assumed); knees from the SRDF; point "
        "feet.",
    ),
    "anymal_b": RobotSpec(
        name="anymal_b",
        urdf=_erd("anymal_b_simple_description", "robots", "anymal.urdf"),
        legs=_ANYMAL_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_X,
        notes="ANYbotics ANYmal B (simple collision model). " + _ERD_NOTE,
    ),
    "b1": RobotSpec(
        name="b1",
        urdf=_erd("b1_description", "urdf", "b1.urdf"),
        legs=_UNITREE_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_BACK,
        notes="Unitree B1. " + _ERD_NOTE,
    ),
    "go1": RobotSpec(
        name="go1",
        urdf=_erd("go1_description", "urdf", "go1.urdf"),
        legs=_UNITREE_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_BACK,
        notes="Unitree Go1. " + _ERD_NOTE,
    ),
    "hyq": RobotSpec(
        name="hyq",
        urdf=_erd("hyq_description", "robots", "hyq_no_sensors.urdf"),
        legs=_feet("rf_foot", "rh_foot", "lf_foot", "lh_foot"),
        package_dirs=_erd_share,
        knee_forward=_KNEES_X,
        notes="IIT HyQ (hydraulic). " + _ERD_NOTE,
    ),
}

#: Specs of example-robot-data quadrupeds that do not load: ANYmal C's four depth-camera links
#: (0.16 kg each, not negligible) have an inertia that violates the triangle inequality, which
#: :func:`quadruped_dyn.urdf_io.read_urdf` refuses. Kept so that a fixed URDF is one line away.
PENDING: dict[str, RobotSpec] = {
    "anymal_c": RobotSpec(
        name="anymal_c",
        urdf=_erd("anymal_c_simple_description", "urdf", "anymal.urdf"),
        legs=_ANYMAL_FEET,
        package_dirs=_erd_share,
        knee_forward=_KNEES_X,
        notes="ANYbotics ANYmal C (simple collision model). " + _ERD_NOTE,
    ),
}

#: example-robot-data quadrupeds that are not registered, and why.
FAILED_ROBOTS: dict[str, str] = {
    **{
        name: "the URDF's depth-camera links (0.16 kg each) have an inertia that violates the "
        "triangle inequality; quadruped_dyn.urdf_io.read_urdf refuses it"
        for name in ("anymal_c",)
    },
    "solo": "Solo-8 (solo_description/robots/solo.urdf) loads, but its legs have 2 joints (no "
    "hip abduction): a point foot needs 3 (position) and the planners handle 3- or 5-joint legs",
    "quadruped": "quadruped_description/urdf/quadruped.urdf has 2-joint legs whose knees are "
    "locked by [0, 0] limits and no foot frames",
}


def robot_names() -> tuple[str, ...]:
    """Names of the registered robots, sorted."""
    return tuple(sorted(ROBOTS))


def get_robot_spec(name: str) -> RobotSpec:
    """The registry entry of a robot.

    Raises:
        UnknownRobot: Not a registered name (the message lists them).
    """
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):
        raise UnknownRobot(name, robot_names()) from None


def get_robot(name: str, *, base: str | None = None, contact_model: str | None = None) -> Robot:
    """Build a registered robot.

    Args:
        name: Registry name (see :func:`robot_names`).
        base: ``"paper"``, ``"free_flyer"`` or ``"fixed"``; default ``"paper"`` for Collie-2 (the
            paper's n = 25) and ``"free_flyer"`` for the others.
        contact_model: Override the robot's default contact model.

    Raises:
        UnknownRobot: Not a registered name.
        InvalidURDF: The robot's URDF is missing (e.g. example-robot-data not installed).
    """
    spec = get_robot_spec(name)
    if base is None:
        base = "paper" if name == "collie2" else "free_flyer"
    return spec.build(base=base, contact_model=contact_model)


def robot_from_urdf_path(path: str | Path, *, base: str = "free_flyer") -> Robot:
    """A user's quadruped URDF with its legs found automatically (for the command line).

    The legs are found by :func:`quadruped_dyn.robot.discover_legs` (the same rule as
    :meth:`Robot.from_model` without ``legs``): the model's four leaf joints are the leg tips,
    each foot is the frame farthest from its tip joint at the neutral configuration, and roles
    follow the feet's positions at neutral: fore (x > 0) or hind, right (y < 0) or left. Point
    contacts, no sole; motors are the documented defaults unless the URDF has transmissions. For
    anything else (soles, other leg names), use :meth:`Robot.from_urdf` with an explicit ``legs``
    mapping.

    Args:
        path: The URDF file.
        base: ``"free_flyer"`` (default), ``"paper"`` or ``"fixed"``.

    Raises:
        InvalidURDF: Unreadable, malformed or unsafe file.
        InvalidInput: Not four legs, or two feet in the same quadrant.
    """
    return Robot.from_urdf(path, legs=None, base=base, contact_model="point")


#: File suffixes that ``--robot PATH`` accepts: a URDF, or an MJCF (MuJoCo XML) file.
ROBOT_FILE_SUFFIXES = (".urdf", ".xml")


def robot_by_name_or_path(name: str, *, base: str | None = None) -> Robot:
    """A registered robot by name, or a quadruped URDF or MJCF file with its legs found.

    The rule of ``--robot`` on the command line (docs/cli.md): a registered name
    (:func:`robot_names`), else a path ending in ``.urdf`` (:func:`robot_from_urdf_path`) or
    ``.xml`` (:meth:`Robot.from_mjcf`, legs found the same way).

    Args:
        name: Registry name or file path.
        base: ``"paper"``, ``"free_flyer"`` or ``"fixed"``; default the registry's for a
            registered robot, ``"free_flyer"`` for a file.

    Raises:
        UnknownRobot: Neither a registered name nor a ``.urdf`` or ``.xml`` path.
        InvalidURDF: The URDF cannot be read (InvalidMJCF for an MJCF).
        InvalidInput: Not four legs, or two feet in the same quadrant.
    """
    if name in ROBOTS:
        return get_robot(name, base=base)
    suffix = Path(name).suffix
    if suffix == ".urdf":
        return robot_from_urdf_path(name, base=base or "free_flyer")
    if suffix == ".xml":
        return Robot.from_mjcf(name, base=base or "free_flyer")
    raise UnknownRobot(name, [*robot_names(), "<path to a .urdf or MJCF .xml file>"])


def robot_for_trajectory(trajectory: Trajectory) -> Robot:
    """Rebuild the robot of a trajectory from its meta.

    A registered name in ``meta.robot`` (or none: Collie-2) is built by the registry with
    ``meta.base``; any other name is looked up as the URDF (or MJCF ``.xml``) file ``meta.urdf``
    (relative to the repository root when not absolute), with its legs found automatically
    (:func:`robot_from_urdf_path`).

    Args:
        trajectory: The trajectory.

    Returns:
        The robot.

    Raises:
        InvalidInput: An unregistered robot whose URDF file is not found.
        InvalidURDF: The URDF file cannot be read.
    """
    meta = trajectory.meta
    name = meta.robot
    if name is None or name in ROBOTS:
        return get_robot(name or "collie2", base=meta.base)
    urdf = meta.urdf
    path = Path(str(urdf)) if urdf else None
    root = repository_root()
    if path is not None and not path.is_absolute() and root is not None:
        path = root / path
    if path is None or not path.is_file():
        raise InvalidInput(
            "trajectory",
            f"meta robot {name!r} is not registered and its urdf {urdf!r} is not a file; "
            "give the robot explicitly",
        )
    return robot_by_name_or_path(str(path), base=meta.base)  # the one rule of --robot

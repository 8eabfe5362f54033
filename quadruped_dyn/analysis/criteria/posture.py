r"""Each robot's own standing posture, for the cross-robot comparison.

The rule, the same for every robot, in this order:

1. **A "standing" state in the robot's SRDF** (example-robot-data ships one for most of its
   quadrupeds: the posture its makers stand it in): the mean height of the hip pitch axes above
   the feet in that state gives the hip height :math:`h`, and the posture is
   :func:`planners.wholebody.standing_configuration` at :math:`h` (level body, feet under the
   hips, the robot's own knee directions); its walks are planned at :math:`h`.
2. **Legs straight and vertical at the zero angles, within the joint limits** (Collie-2): that
   neutral configuration, the paper's App. B posture and the one the report's stability and
   maximum-speed sections evaluate; its walks are planned at the planner's default hip height
   0.85 l (as the report's walks).
3. Otherwise the planner's standing posture at 0.85 l, walks likewise.

l is the leg's maximal reach (:func:`planners.wholebody.leg_length`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from quadruped_dyn.robot import Robot

__all__ = ["Posture", "own_posture", "srdf_standing_height"]

_STRAIGHT_TOL = 1e-6  # [m] feet under the hip pitch axes and l below them: "straight"


@dataclass(frozen=True, eq=False)
class Posture:
    """A robot's standing posture (module docstring).

    Attributes:
        q: Configuration, shape (nq,).
        hip_height: Height of the hip pitch axes above the floor in ``q`` [m].
        walk_hip_height: Hip height of its walks [m], None for the planner's default 0.85 l.
        source: Which rule gave it, in words.
    """

    q: np.ndarray
    hip_height: float
    walk_hip_height: float | None
    source: str


def _hip_and_feet(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hip pitch joint and foot frame positions in the world at ``q``, shapes (L, 3)."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    hips = np.array(
        [data.oMi[robot.joint_id(robot.leg_joints[leg][1])].translation for leg in robot.legs]
    )
    feet = np.array([data.oMf[f].translation for f in robot.foot_frame_ids])
    return hips, feet


def _straight_at_neutral(robot: Robot, l_: float) -> bool:
    q = robot.neutral()
    model = robot.model
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    start = 7 if robot.base == "free_flyer" else (5 if robot.base == "paper" else 0)
    inside = bool(np.all((q[start:] >= lo[start:] - 1e-12) & (q[start:] <= hi[start:] + 1e-12)))
    hips, feet = _hip_and_feet(robot, q)
    d = hips - feet
    return (
        inside
        and bool(np.all(np.abs(d[:, 0]) < _STRAIGHT_TOL))
        and bool(np.all(np.abs(d[:, 2] - l_) < _STRAIGHT_TOL))
    )


def _srdf_files(urdf: Path) -> list[Path]:
    """The SRDFs of a URDF's package whose name is a prefix of the URDF's, or the reverse."""
    folder = urdf.parent.parent / "srdf"
    if not folder.is_dir():
        return []
    stem = urdf.stem
    return sorted(
        f for f in folder.glob("*.srdf") if stem.startswith(f.stem) or f.stem.startswith(stem)
    )


def srdf_standing_height(robot: Robot, urdf: str | Path) -> tuple[float, Path] | None:
    """Hip height [m] of the robot's SRDF "standing" state and its file, or None if none.

    The state's joint values (all of them joints of the model; the root joint is ignored) are set
    on the neutral configuration; the height is the mean over the legs of the hip pitch axis
    above the foot frame.

    Args:
        robot: The robot.
        urdf: Its URDF file (the SRDF is looked for in the package's ``srdf`` folder).
    """
    names = set(robot.model.names)
    for path in _srdf_files(Path(urdf)):
        root = ET.parse(path).getroot()
        for state in root.iter("group_state"):
            if state.get("name") != "standing":
                continue
            values = {
                j.get("name"): j.get("value")
                for j in state.iter("joint")
                if j.get("name") != "root_joint"
            }
            if not values or not set(values) <= names:
                continue
            q = robot.neutral()
            for name, value in values.items():
                jid = robot.model.getJointId(name)
                q[robot.model.joints[jid].idx_q] = float(str(value).split()[0])
            hips, feet = _hip_and_feet(robot, q)
            h = float(np.mean(hips[:, 2] - feet[:, 2]))
            if math.isfinite(h) and h > 0:
                return h, path
    return None


def own_posture(robot: Robot) -> Posture:
    """The robot's own standing posture by the rule of the module docstring.

    Args:
        robot: A robot the planners can walk (:func:`planners.wholebody.check_walkable`).

    Raises:
        UnreachableTarget: The SRDF's height cannot be reached with level feet.
    """
    from planners.wholebody import leg_length, standing_configuration
    from quadruped_dyn.registry import ROBOTS

    l_ = leg_length(robot, robot.legs[0])
    spec = ROBOTS.get(robot.name)
    found = srdf_standing_height(robot, spec.urdf()) if spec is not None else None
    if found is not None:
        h, path = found
        return Posture(
            standing_configuration(robot, height=h),
            h,
            h,
            f"the 'standing' state of {path.name} (hip height {h:.3f} m = {h / l_:.2f} l), "
            "feet under the hips; walks at that height",
        )
    if _straight_at_neutral(robot, l_):
        return Posture(
            robot.neutral(),
            l_,
            None,
            "legs straight and vertical at zero angles (the paper's App. B posture, as the "
            "report's sections); walks at the planner's 0.85 l",
        )
    h = 0.85 * l_
    return Posture(
        standing_configuration(robot, height=h),
        h,
        None,
        "no standing state in the robot's files: the planner's 0.85 l; walks likewise",
    )

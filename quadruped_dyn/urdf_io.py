"""Safe reading of robot descriptions (URDF, and the safety part for MJCF).

A URDF is untrusted input: it is read with :mod:`defusedxml` (no DTD entities, no external
entities, so a "billion laughs" or an external-entity file is refused before anything expands), its
size is bounded, and its inertial data is checked (non-negative mass, symmetric positive
semi-definite inertia obeying the triangle inequality) before Pinocchio sees it. Motor parameters
are read from standard ``<transmission>`` elements: ``<mechanicalReduction>`` is the gear ratio G
and the project's ``<motor resistance="R" torque_constant="K"/>`` inside ``<actuator>`` gives the
armature resistance R [Ω] and torque constant K [N·m/A] of eq. 21.

An MJCF (MuJoCo XML) file is parsed by Pinocchio itself; :func:`check_mjcf` first reads it, and
every file it includes, with the same safety rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree.ElementTree import Element

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException

from quadruped_dyn.exceptions import InvalidMJCF, InvalidURDF

__all__ = [
    "MAX_INCLUDES",
    "MAX_URDF_BYTES",
    "MotorSpec",
    "UrdfDescription",
    "check_mjcf",
    "read_urdf",
]

#: Largest robot description accepted [bytes]. The largest robot URDF of example-robot-data is well
#: under 1 MB; anything far beyond is not a robot description.
MAX_URDF_BYTES = 8 * 1024 * 1024

#: Largest number of files an MJCF may pull in with ``<include file="...">``.
MAX_INCLUDES = 64

#: Links lighter than this fraction of the robot's mass are exempt from the triangle inequality
#: (placeholder links); their inertia is below any solver tolerance of the robot's dynamics.
NEGLIGIBLE_MASS_FRACTION = 1e-4


@dataclass(frozen=True)
class MotorSpec:
    """Motor parameters of one joint, as read from a URDF transmission.

    Attributes:
        resistance: Armature resistance R [Ω].
        gear_ratio: Gear ratio G [-].
        torque_constant: Torque constant K [N·m/A].
        assumed: True when these are defaults rather than the file's values.
    """

    resistance: float
    gear_ratio: float
    torque_constant: float
    assumed: bool = False


@dataclass(frozen=True)
class UrdfDescription:
    """A URDF that passed the safety and physics checks.

    Attributes:
        path: The file.
        xml: Its text, to hand to Pinocchio.
        robot_name: The ``<robot name>``.
        motors: Joint name -> motor parameters, for joints with a transmission.
    """

    path: Path
    xml: str
    robot_name: str
    motors: dict[str, MotorSpec] = field(default_factory=dict)


def _float_attr(
    path: str, elem: Element, attr: str, where: str, default: float | None = None
) -> float:
    raw = elem.get(attr)
    if raw is None:
        if default is None:
            raise InvalidURDF(path, f"{where}: missing attribute {attr!r}")
        return default
    try:
        val = float(raw)
    except ValueError:
        raise InvalidURDF(path, f"{where}: {attr}={raw!r} is not a number") from None
    if not math.isfinite(val):
        raise InvalidURDF(path, f"{where}: {attr}={raw!r} is not finite")
    return val


def _read_xml(
    path: str | Path, error: type[InvalidURDF] | type[InvalidMJCF]
) -> tuple[Path, str, Element]:
    """Read a robot description's XML safely; returns (path, text, root element).

    Raises:
        InvalidURDF | InvalidMJCF (``error``): Missing or unreadable file, too large, not UTF-8,
            not XML, a DTD or entities.
    """
    p = Path(path)
    spath = str(path)
    if not p.exists():
        raise error(spath, "no such file")
    if not p.is_file():
        raise error(spath, "not a regular file")
    size = p.stat().st_size
    if size > MAX_URDF_BYTES:
        raise error(
            spath, f"{size} bytes is far larger than a robot description (limit {MAX_URDF_BYTES})"
        )
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise error(spath, f"cannot read: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(spath, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    try:
        root = SafeET.fromstring(text, forbid_dtd=True)
    except DefusedXmlException as exc:
        raise error(
            spath, f"refused unsafe XML ({type(exc).__name__}: DTDs and entities are not allowed)"
        ) from exc
    except SafeET.ParseError as exc:
        raise error(spath, f"malformed XML: {exc}") from exc
    return p, text, root


def read_urdf(path: str | Path) -> UrdfDescription:
    """Read and check a URDF file.

    Args:
        path: The file.

    Returns:
        The checked description.

    Raises:
        InvalidURDF: Missing or unreadable file, too large, not XML, entities or a DTD, no
            ``<robot>`` root, a link with negative mass, an inertia that is not symmetric positive
            semi-definite, or that violates the triangle inequality on a link heavier than
            :data:`NEGLIGIBLE_MASS_FRACTION` of the robot, non-finite numbers, bad motor data.
    """
    p, text, root = _read_xml(path, InvalidURDF)
    spath = str(path)
    if root.tag != "robot":
        hint = "; an MJCF file: use Robot.from_mjcf" if root.tag == "mujoco" else ""
        raise InvalidURDF(spath, f"root element is <{root.tag}>, expected <robot>{hint}")
    links = root.findall("link")
    if not links:
        raise InvalidURDF(spath, "no <link> element")
    checked = [_check_inertial(spath, link) for link in links]
    total = sum(mass for mass, _ in checked)
    for mass, problem in checked:
        # A placeholder link (URDF exporters add 1e-6 kg dummies with a 3e-6 kg m² inertia about
        # one axis) cannot change any result of the robot measurably; a real link with an
        # impossible inertia is refused.
        if problem and mass >= NEGLIGIBLE_MASS_FRACTION * total:
            raise InvalidURDF(spath, problem)
    motors = _read_motors(spath, root)
    return UrdfDescription(path=p, xml=text, robot_name=root.get("name", p.stem), motors=motors)


def _check_inertial(path: str, link: Element) -> tuple[float, str]:
    """Check one link's inertial block; returns (mass, triangle-inequality problem or "")."""
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, ""  # massless frame; a moving massless chain fails the mass-matrix check
    where = f"link {name!r}"
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise InvalidURDF(path, f"{where}: <inertial> without <mass>")
    mass = _float_attr(path, mass_el, "value", where + " mass")
    if mass < 0.0:
        raise InvalidURDF(path, f"{where}: negative mass {mass} kg")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise InvalidURDF(path, f"{where}: <inertial> without <inertia>")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ixx, ixy, ixz, iyy, iyz, izz = (
        _float_attr(path, inertia_el, a, where + " inertia", 0.0) for a in names
    )
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(inertia)
    scale = max(1e-12, float(np.max(np.abs(eig))))
    if eig[0] < -1e-9 * scale:
        raise InvalidURDF(
            path,
            f"{where}: inertia is not positive semi-definite (eigenvalues {np.round(eig, 12)})",
        )
    if mass == 0.0 and scale > 1e-12:
        raise InvalidURDF(path, f"{where}: zero mass with a non-zero inertia")
    tol = 1e-9 * scale
    if eig[0] + eig[1] < eig[2] - tol:
        return mass, (
            f"{where}: inertia violates the triangle inequality (principal moments {eig}); "
            "no rigid body has it"
        )
    return mass, ""


def _read_motors(path: str, root: Element) -> dict[str, MotorSpec]:
    motors: dict[str, MotorSpec] = {}
    for tr in root.findall("transmission"):
        joint = tr.find("joint")
        actuator = tr.find("actuator")
        jname = None if joint is None else joint.get("name")
        if jname is None or actuator is None:
            continue
        where = f"transmission of joint {jname!r}"
        red = actuator.find("mechanicalReduction")
        if red is None:
            red = tr.find("mechanicalReduction")
        gear = 1.0
        if red is not None and red.text is not None:
            try:
                gear = float(red.text)
            except ValueError:
                raise InvalidURDF(path, f"{where}: mechanicalReduction {red.text!r}") from None
        motor = actuator.find("motor")
        if motor is None:
            continue  # a gear ratio alone does not define the Joule loss; defaults apply
        resistance = _float_attr(path, motor, "resistance", where)
        kt = _float_attr(path, motor, "torque_constant", where)
        if resistance <= 0 or kt <= 0 or not math.isfinite(gear) or gear <= 0:
            raise InvalidURDF(
                path, f"{where}: R, K and G must be > 0 (R={resistance}, K={kt}, G={gear})"
            )
        motors[jname] = MotorSpec(resistance=resistance, gear_ratio=gear, torque_constant=kt)
    return motors


def check_mjcf(path: str | Path) -> Path:
    """Check that a file is a safe MJCF (MuJoCo XML) description before Pinocchio parses it.

    The file and every file it includes (``<include file="...">``, relative to the including
    file) are read like a URDF (:func:`read_urdf`: size bound, UTF-8, no DTD or entities); the
    root element must be ``<mujoco>``. Physical checks are left to the model (the robot's mass
    matrix must be positive definite).

    Args:
        path: The MJCF file.

    Returns:
        The file's path.

    Raises:
        InvalidMJCF: Missing or unreadable file, too large, not XML, a DTD or entities, a root
            element other than ``<mujoco>`` (a URDF, say), a missing included file, or more than
            :data:`MAX_INCLUDES` includes.
    """
    p, _, root = _read_xml(path, InvalidMJCF)
    if root.tag != "mujoco":
        hint = "; a URDF: use Robot.from_urdf" if root.tag == "robot" else ""
        raise InvalidMJCF(str(path), f"root element is <{root.tag}>, expected <mujoco>{hint}")
    todo = [(p, root)]
    seen = {p.resolve()}
    while todo:
        parent, elem = todo.pop()
        for inc in elem.iter("include"):
            name = inc.get("file")
            if not name:
                raise InvalidMJCF(str(parent), "<include> without a file attribute")
            child = (parent.parent / name).resolve()
            if child in seen:
                continue
            seen.add(child)
            if len(seen) > MAX_INCLUDES + 1:
                raise InvalidMJCF(str(path), f"more than {MAX_INCLUDES} included files")
            _, _, child_root = _read_xml(child, InvalidMJCF)
            todo.append((child, child_root))
    return p

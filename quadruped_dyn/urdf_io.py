"""Safe reading of robot descriptions (URDF, and the safety part for MJCF).

A URDF is untrusted input: it is read with :mod:`defusedxml` (no DTD entities, no external
entities, so a "billion laughs" or an external-entity file is refused before anything expands), its
size, element count and nesting are bounded while it is parsed, its kinematic tree (joint and link
counts, depth, one root, no loops) is checked, and so is its inertial data (non-negative mass,
symmetric positive semi-definite inertia obeying the triangle inequality) before Pinocchio sees
it: Pinocchio's parser recurses along the tree and its data grows with nv³, so a 50 000-link chain
would crash it and a 1000-joint leg take gigabytes. The limits, their values and messages are in
``docs/limits.md``.

Mesh and texture references are resolved by one rule (:func:`resolve_resource`): a relative path
resolves inside the URDF's own folder tree, ``package://NAME/PATH`` inside ``NAME`` of one of the
declared package folders; absolute paths, other URI schemes (``file://``, ``http://``) and paths
that climb out of their root (``..``, or a symbolic link leading outside) are refused. The
visualisation and the MuJoCo model open only the files this rule resolved
(:func:`resolved_geometry_xml`), never the raw strings of the file. Motor parameters
are read from standard ``<transmission>`` elements: ``<mechanicalReduction>`` is the gear ratio G
and the project's ``<motor resistance="R" torque_constant="K"/>`` inside ``<actuator>`` gives the
armature resistance R [Ω] and torque constant K [N·m/A] of eq. 21.

An MJCF (MuJoCo XML) file is parsed by Pinocchio itself; :func:`check_mjcf` first reads it, and
every file it includes, with the same safety rules.
"""

from __future__ import annotations

import io
import math
import re
import stat
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException

from quadruped_dyn.exceptions import InvalidMJCF, InvalidURDF, QuadrupedDynWarning

__all__ = [
    "MAX_INCLUDES",
    "MAX_MESH_BYTES",
    "MAX_URDF_BYTES",
    "MAX_URDF_DEPTH",
    "MAX_URDF_DOF",
    "MAX_URDF_ELEMENTS",
    "MAX_URDF_JOINTS",
    "MAX_URDF_LINKS",
    "MAX_XML_DEPTH",
    "MotorSpec",
    "ResourceRef",
    "UrdfDescription",
    "check_mjcf",
    "mesh_references",
    "read_urdf",
    "resolve_resource",
    "resolved_geometry_xml",
]

#: Largest robot description accepted [bytes]. The largest robot URDF of example-robot-data is well
#: under 1 MB; anything far beyond is not a robot description.
MAX_URDF_BYTES = 8 * 1024 * 1024

#: Largest number of files an MJCF may pull in with ``<include file="...">``.
MAX_INCLUDES = 64

#: Most XML elements in a URDF (example-robot-data's largest, TIAGo dual, has 3851).
MAX_URDF_ELEMENTS = 50_000

#: Deepest XML element nesting (URDF needs 5: robot/link/visual/geometry/mesh; Gazebo blocks more).
MAX_XML_DEPTH = 32

#: Most ``<joint>`` elements, fixed ones included (TIAGo dual: 129).
MAX_URDF_JOINTS = 256

#: Most degrees of freedom of the URDF's joints (TIAGo dual: 101). Pinocchio's ``Data`` holds
#: nv × nv × nv tensors (second-order derivatives), so its memory grows with nv³: 160 MB at
#: nv = 134 (this limit plus a free-flyer base), 1.1 GB at nv = 262, 8 GB per tensor at 1000.
MAX_URDF_DOF = 128

#: Degrees of freedom of each URDF joint type (Pinocchio's velocity dimension).
_JOINT_DOF = {
    "fixed": 0,
    "revolute": 1,
    "continuous": 1,
    "prismatic": 1,
    "planar": 3,
    "floating": 6,
}

#: Most ``<link>`` elements (TIAGo dual: 130).
MAX_URDF_LINKS = 257

#: Longest chain of joints from the root link to a leaf (TIAGo dual: 21). Pinocchio's URDF parser
#: recurses once per joint of a chain; a 50 000-link chain overflows its stack.
MAX_URDF_DEPTH = 64

#: Largest mesh or texture file opened [bytes] (example-robot-data's largest, Go1's trunk, 29 MB).
MAX_MESH_BYTES = 64 * 1024 * 1024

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
    path: str, elem: ET.Element, attr: str, where: str, default: float | None = None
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
) -> tuple[Path, str, ET.Element]:
    """Read a robot description's XML safely; returns (path, text, root element).

    The read is bounded (:data:`MAX_URDF_BYTES`, even if the file grows meanwhile) and so is the
    parse (:func:`_parse_bounded`: element count, nesting, joints and links).

    Raises:
        InvalidURDF | InvalidMJCF (``error``): Missing or unreadable file, too large, not UTF-8,
            not XML, a DTD or entities, over a count or nesting limit.
    """
    p = Path(path)
    spath = str(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(spath, "no such file") from None
    except OSError as exc:
        raise error(spath, f"unusable path ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(spath, "not a regular file")
    size = st.st_size
    if size > MAX_URDF_BYTES:
        raise error(
            spath, f"{size} bytes is far larger than a robot description (limit {MAX_URDF_BYTES})"
        )
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_URDF_BYTES + 1)  # bounded, even if the file grows meanwhile
    except OSError as exc:
        raise error(spath, f"cannot read: {exc.strerror or exc}") from exc
    if len(raw) > MAX_URDF_BYTES:
        raise error(spath, f"larger than the limit of {MAX_URDF_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(spath, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    return p, text, _parse_bounded(spath, raw, error)


def read_urdf(path: str | Path) -> UrdfDescription:
    """Read and check a URDF file.

    Args:
        path: The file.

    Returns:
        The checked description.

    Raises:
        InvalidURDF: Missing or unreadable file, too large, not XML, entities or a DTD, more
            elements or deeper nesting than :data:`MAX_URDF_ELEMENTS`, :data:`MAX_XML_DEPTH`, no
            ``<robot>`` root, more joints, links or degrees of freedom than
            :data:`MAX_URDF_JOINTS`, :data:`MAX_URDF_LINKS`, :data:`MAX_URDF_DOF`, a chain
            deeper than :data:`MAX_URDF_DEPTH`, a kinematic
            graph that is not one tree (missing link, several roots, a loop, a link with two
            parent joints), a link with negative mass, an inertia that is not symmetric positive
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
    _check_tree(spath, root, links)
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


def _parse_bounded(
    path: str, raw: bytes, error: type[InvalidURDF] | type[InvalidMJCF] = InvalidURDF
) -> ET.Element:
    """Parse XML without DTDs, stopping as soon as a count or nesting limit is passed.

    Limits: :data:`MAX_URDF_JOINTS` and :data:`MAX_URDF_LINKS` (children of ``<robot>``),
    :data:`MAX_URDF_ELEMENTS`, :data:`MAX_XML_DEPTH`; memory stays bounded by them.
    """
    depth = count = 0
    top = {"joint": 0, "link": 0}
    limits = {"joint": MAX_URDF_JOINTS, "link": MAX_URDF_LINKS}
    root = None
    try:
        for event, elem in SafeET.iterparse(
            io.BytesIO(raw), events=("start", "end"), forbid_dtd=True
        ):
            if event == "end":
                depth -= 1
                continue
            if root is None:
                root = elem
            depth += 1
            count += 1
            if depth == 2 and elem.tag in top:
                top[elem.tag] += 1
                if top[elem.tag] > limits[elem.tag]:
                    raise error(path, f"more than the limit of {limits[elem.tag]} {elem.tag}s")
            if depth > MAX_XML_DEPTH:
                raise error(
                    path, f"XML elements nested deeper than the limit of {MAX_XML_DEPTH} levels"
                )
            if count > MAX_URDF_ELEMENTS:
                raise error(path, f"more than the limit of {MAX_URDF_ELEMENTS} XML elements")
    except DefusedXmlException as exc:
        raise error(
            path, f"refused unsafe XML ({type(exc).__name__}: DTDs and entities are not allowed)"
        ) from exc
    except SafeET.ParseError as exc:
        raise error(path, f"malformed XML: {exc}") from exc
    if root is None:
        raise error(path, "malformed XML: no element")
    parsed: ET.Element = root
    return parsed


def _check_tree(path: str, root: ET.Element, links: list[ET.Element]) -> None:
    """Joint and link counts, one root, no loop, chain depth: before Pinocchio recurses on it."""
    joints = root.findall("joint")
    if len(joints) > MAX_URDF_JOINTS:
        raise InvalidURDF(path, f"{len(joints)} joints, more than the limit of {MAX_URDF_JOINTS}")
    if len(links) > MAX_URDF_LINKS:
        raise InvalidURDF(path, f"{len(links)} links, more than the limit of {MAX_URDF_LINKS}")
    dof = sum(_JOINT_DOF.get(j.get("type", ""), 1) for j in joints)
    if dof > MAX_URDF_DOF:
        raise InvalidURDF(
            path, f"{dof} degrees of freedom, more than the limit of {MAX_URDF_DOF} (Pinocchio's "
            "memory grows with their cube)",
        )  # fmt: skip
    names = [link.get("name") or "" for link in links]
    if any(not n for n in names):
        raise InvalidURDF(path, "a <link> without a name")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InvalidURDF(path, f"link names used twice: {dup[:5]}")
    known = set(names)
    parent_of: dict[str, str] = {}
    for joint in joints:
        jname = joint.get("name", "?")
        ends: list[str] = []
        for end in ("parent", "child"):
            el = joint.find(end)
            link = el.get("link") if el is not None else None
            if link is None:
                raise InvalidURDF(path, f"joint {jname!r} has no <{end} link=...>")
            if link not in known:
                raise InvalidURDF(path, f"joint {jname!r}: {end} link {link!r} is not a <link>")
            ends.append(link)
        parent, child = ends
        if child in parent_of:
            raise InvalidURDF(path, f"link {child!r} is the child of two joints")
        parent_of[child] = parent
    roots = [n for n in names if n not in parent_of]
    if len(roots) != 1:
        shown = roots[:5] if roots else "none (a loop)"
        raise InvalidURDF(path, f"the links must form one tree; root links: {shown}")
    depth: dict[str, int] = {roots[0]: 0}
    for name in names:  # iterative: a deep chain must not recurse here either
        chain = []
        node = name
        while node not in depth:
            chain.append(node)
            node = parent_of[node]
            if len(chain) > len(names):
                raise InvalidURDF(path, f"the joints form a loop through link {name!r}")
        d = depth[node]
        for link in reversed(chain):
            d += 1
            depth[link] = d
        if d > MAX_URDF_DEPTH:
            raise InvalidURDF(
                path, f"a chain of {d} joints (to link {name!r}), deeper than the limit of "
                f"{MAX_URDF_DEPTH}",
            )  # fmt: skip


def _check_inertial(path: str, link: ET.Element) -> tuple[float, str]:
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


def _read_motors(path: str, root: ET.Element) -> dict[str, MotorSpec]:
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


# ------------------------------------------------------------------------------ meshes, textures
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


@dataclass(frozen=True)
class ResourceRef:
    """A mesh or texture reference of a URDF, resolved by the rule of :func:`resolve_resource`.

    Attributes:
        kind: ``"visual"``, ``"collision"`` or ``"texture"``.
        link: The link it belongs to (``""`` for a material texture).
        uri: The reference as written in the file.
        path: The file it resolves to (absolute, symbolic links resolved), or None when no file
            exists there (a missing mesh, or a package that no package folder holds).
        root: The folder tree it is confined to (the URDF's folder, or a package's folder).
    """

    kind: str
    link: str
    uri: str
    path: Path | None
    root: Path


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def resolve_resource(
    uri: str,
    *,
    urdf_dir: str | Path,
    package_dirs: Sequence[str | Path] = (),
    urdf: str = "<string>",
    where: str = "mesh",
) -> tuple[Path | None, Path]:
    """Resolve a mesh or texture reference of a URDF by the project's confinement rule.

    * a relative path (``meshes/leg.stl``) resolves against ``urdf_dir`` and must stay inside it;
    * ``package://NAME/PATH`` resolves to ``D/NAME/PATH`` for the first package folder ``D``
      that holds the file, and must stay inside ``D/NAME``;
    * absolute paths, any other URI scheme (``file://``, ``http://``, ...) and any path that
      leaves its root (``..`` components, or a symbolic link pointing outside) are refused.

    Args:
        uri: The reference as written (a ``<mesh filename>`` or ``<texture filename>``).
        urdf_dir: The folder of the URDF file (relative references resolve there).
        package_dirs: The declared package folders (``RobotSpec.package_dirs``).
        urdf: The URDF's path, for messages.
        where: What refers to it (e.g. ``"visual mesh of link 'trunk'"``), for messages.

    Returns:
        ``(path, root)``: the resolved file (None when it does not exist) and the folder it is
        confined to.

    Raises:
        InvalidURDF: The reference breaks the rule, or resolves to something that is not a
            regular file, or to a file larger than :data:`MAX_MESH_BYTES`.
    """
    if not isinstance(uri, str) or not uri.strip():
        raise InvalidURDF(urdf, f"{where}: empty file name")
    if any(ord(c) < 32 for c in uri):
        raise InvalidURDF(urdf, f"{where}: control characters in file name {uri!r}")
    try:
        return _resolve(uri, Path(urdf_dir), package_dirs, urdf, where)
    except (OSError, RuntimeError) as exc:  # a name too long, a symbolic-link loop (Path.resolve)
        raise InvalidURDF(urdf, f"{where}: unusable path {uri!r} ({exc})") from None


def _resolve(
    uri: str, urdf_dir: Path, package_dirs: Sequence[str | Path], urdf: str, where: str
) -> tuple[Path | None, Path]:
    rule = "mesh files must be inside the URDF's folder or a declared package folder"
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        if name in ("", ".", "..") or "\\" in name or not rest:
            raise InvalidURDF(urdf, f"{where}: {uri!r} is not package://NAME/PATH")
        candidates = [Path(d) / name for d in package_dirs]
        if not candidates:
            return None, Path(name)
        found: tuple[Path, Path] | None = None
        for base in candidates:
            root = base.resolve()
            target = (base / rest).resolve()
            if not _inside(target, root):
                raise InvalidURDF(urdf, f"{where}: {uri!r} climbs out of package {name!r}; {rule}")
            if found is None and target.exists():
                found = (target, root)
        if found is None:
            return None, candidates[0].resolve()
        return _regular(found[0], uri, urdf, where), found[1]
    if _SCHEME.match(uri):
        raise InvalidURDF(urdf, f"{where}: {uri!r}: only package:// URIs are allowed; {rule}")
    if uri.startswith(("/", "\\")) or Path(uri).is_absolute():
        raise InvalidURDF(urdf, f"{where}: absolute path {uri!r} refused; {rule}")
    root = Path(urdf_dir).resolve()
    target = (root / uri).resolve()
    if not _inside(target, root):
        raise InvalidURDF(urdf, f"{where}: {uri!r} leads outside the URDF's folder {root}; {rule}")
    if not target.exists():
        return None, root
    return _regular(target, uri, urdf, where), root


def _regular(target: Path, uri: str, urdf: str, where: str) -> Path:
    if not target.is_file():
        raise InvalidURDF(urdf, f"{where}: {uri!r} is not a regular file")
    size = target.stat().st_size
    if size > MAX_MESH_BYTES:
        raise InvalidURDF(
            urdf, f"{where}: {uri!r} has {size} bytes, more than the limit of {MAX_MESH_BYTES}"
        )
    return target


def _references(
    desc: UrdfDescription, root: ET.Element, package_dirs: Sequence[str | Path]
) -> list[tuple[ET.Element | None, ET.Element, ResourceRef]]:
    """(visual/collision element or None, mesh/texture element, reference), in file order."""
    urdf = str(desc.path)
    urdf_dir = desc.path.resolve().parent
    out: list[tuple[ET.Element | None, ET.Element, ResourceRef]] = []
    for link in root.findall("link"):
        lname = link.get("name", "?")
        for kind in ("visual", "collision"):
            for item in link.findall(kind):
                for mesh in item.iter("mesh"):
                    where = f"{kind} mesh of link {lname!r}"
                    uri = mesh.get("filename", "")
                    path, base = resolve_resource(
                        uri, urdf_dir=urdf_dir, package_dirs=package_dirs, urdf=urdf, where=where
                    )
                    out.append((item, mesh, ResourceRef(kind, lname, uri, path, base)))
    for tex in root.iter("texture"):
        tex_uri = tex.get("filename")
        if tex_uri is None:
            continue
        path, base = resolve_resource(
            tex_uri, urdf_dir=urdf_dir, package_dirs=package_dirs, urdf=urdf, where="texture"
        )
        out.append((None, tex, ResourceRef("texture", "", tex_uri, path, base)))
    return out


def mesh_references(
    desc: UrdfDescription, package_dirs: Sequence[str | Path] = ()
) -> tuple[ResourceRef, ...]:
    """Every mesh and texture reference of a checked URDF, resolved (:func:`resolve_resource`).

    Args:
        desc: The URDF (from :func:`read_urdf`).
        package_dirs: The declared package folders.

    Returns:
        The references, in file order (visual and collision meshes per link, then textures).

    Raises:
        InvalidURDF: A reference breaks the rule (the message names the link and the path).
    """
    root = SafeET.fromstring(desc.xml, forbid_dtd=True)
    return tuple(ref for _, _, ref in _references(desc, root, package_dirs))


def _check_dae_textures(dae: Path, ref: ResourceRef, urdf: str) -> None:
    """A Collada mesh's image references obey the same rule (the viewer embeds their bytes)."""
    where = f"visual mesh {ref.uri!r} of link {ref.link!r}"
    images = 0  # inside <library_images>, where the viewer reads image files from
    try:
        for event, elem in SafeET.iterparse(str(dae), events=("start", "end"), forbid_dtd=True):
            is_library = elem.tag.endswith("library_images")
            if event == "start":
                images += is_library
                continue
            images -= is_library
            if images > 0 and "init_from" in elem.tag:
                image = (elem.text or "").strip()
                if image:
                    _check_texture(image, dae.parent, ref.root, urdf, where)
            elem.clear()
    except DefusedXmlException as exc:
        raise InvalidURDF(urdf, f"{where}: refused unsafe XML ({type(exc).__name__})") from exc
    except (SafeET.ParseError, OSError) as exc:
        raise InvalidURDF(urdf, f"{where}: unreadable Collada file ({exc})") from exc


def _check_obj_materials(obj: Path, ref: ResourceRef, urdf: str) -> None:
    """A Wavefront mesh's ``mtllib`` files obey the same rule (the mesh loader opens them)."""
    where = f"visual mesh {ref.uri!r} of link {ref.link!r}"
    try:
        with obj.open("rb") as fh:
            for raw in fh:
                if raw.lstrip().startswith(b"mtllib"):
                    for name in raw.decode("utf-8", "replace").split()[1:]:
                        _check_texture(name, obj.parent, ref.root, urdf, where)
    except OSError as exc:
        raise InvalidURDF(urdf, f"{where}: unreadable ({exc.strerror or exc})") from exc


def _check_texture(image: str, folder: Path, root: Path, urdf: str, where: str) -> None:
    rule = "files a mesh refers to must be inside its own folder tree"
    if _SCHEME.match(image) or image.startswith(("/", "\\")) or Path(image).is_absolute():
        raise InvalidURDF(urdf, f"{where}: referenced file {image!r} refused; {rule}")
    try:
        target = (folder / image).resolve()
        if not _inside(target, root):
            raise InvalidURDF(
                urdf, f"{where}: referenced file {image!r} leads outside {root}; {rule}"
            )
        if target.exists():
            _regular(target, image, urdf, where + ", referenced file")
    except (OSError, RuntimeError) as exc:
        raise InvalidURDF(urdf, f"{where}: unusable path {image!r} ({exc})") from None


def resolved_geometry_xml(
    desc: UrdfDescription,
    package_dirs: Sequence[str | Path] = (),
    *,
    kind: str,
    missing: str,
) -> ET.Element:
    """The URDF with one kind of geometry only, every mesh replaced by its resolved file.

    What Pinocchio's geometry loader or MuJoCo then open is exactly what the rule of
    :func:`resolve_resource` allowed: the other kind of geometry is removed, each kept mesh's
    ``filename`` is the absolute resolved path, and material textures are removed (neither the
    viewer nor MuJoCo needs them).

    Args:
        desc: The URDF (from :func:`read_urdf`).
        package_dirs: The declared package folders.
        kind: ``"visual"`` (for display) or ``"collision"`` (for MuJoCo).
        missing: What to do with a mesh file that does not exist: ``"drop"`` its element with a
            :class:`~quadruped_dyn.exceptions.QuadrupedDynWarning` (display: the robot is valid
            without it), or ``"error"`` (simulation: collision shapes change the result).

    Returns:
        The modified XML root element (serialise it with :func:`xml.etree.ElementTree.tostring`).

    Raises:
        InvalidURDF: A reference (or a visual Collada mesh's texture) breaks the rule, or, with
            ``missing="error"``, a mesh file does not exist.
    """
    if kind not in ("visual", "collision") or missing not in ("drop", "error"):
        raise ValueError(f"kind={kind!r}, missing={missing!r}")
    urdf = str(desc.path)
    root = SafeET.fromstring(desc.xml, forbid_dtd=True)
    refs = _references(desc, root, package_dirs)
    dropped = []
    for item, elem, ref in refs:
        if item is None or ref.kind != kind:  # textures (item None) are removed below
            continue
        if ref.path is None:
            if missing == "error":
                raise InvalidURDF(
                    urdf, f"{ref.kind} mesh of link {ref.link!r}: file {ref.uri!r} not found"
                )
            dropped.append(f"{ref.link}: {ref.uri}")
            item.set("_drop", "1")
            continue
        if kind == "visual" and ref.path.suffix.lower() == ".dae":
            _check_dae_textures(ref.path, ref, urdf)
        if kind == "visual" and ref.path.suffix.lower() == ".obj":
            _check_obj_materials(ref.path, ref, urdf)
        elem.set("filename", str(ref.path))
    other = "collision" if kind == "visual" else "visual"
    for link in root.findall("link"):
        for item in link.findall(other) + [i for i in link.findall(kind) if i.get("_drop")]:
            link.remove(item)
    for material in root.iter("material"):
        for tex in material.findall("texture"):
            material.remove(tex)
    if dropped:
        warnings.warn(
            QuadrupedDynWarning(
                f"{urdf}: {len(dropped)} {kind} mesh file(s) not found, drawn without them: "
                + "; ".join(dropped[:5])
            ),
            stacklevel=3,
        )
    result: ET.Element = root
    return result

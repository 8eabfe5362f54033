r"""Meshcat visualisation of a robot and of a walk: robot, contact forces, friction cones, support.

Every function takes an existing :class:`meshcat.Visualizer` (``meshcat.Visualizer()`` starts a
local zmq server on 127.0.0.1; :func:`local_viewer` starts one and stops it afterwards).

* :class:`RobotVisual` (:func:`load_robot`) loads the robot's URDF visual geometry with Pinocchio
  (``pin.buildGeomFromUrdfString``; the meshes are made by
  ``pinocchio.visualize.MeshcatVisualizer``) and places it at a configuration. The viewer
  embeds the bytes of every mesh (and Collada texture) it loads, so it is given only files that
  the URDF confinement rule of :func:`quadruped_dyn.urdf_io.resolve_resource` allows: a reference
  outside the URDF's folder and the robot's package folders is refused, a missing mesh is dropped
  with a warning.
* :func:`animate_trajectory` turns a :class:`~quadruped_dyn.trajectory.Trajectory` into a meshcat
  animation played in real time, with a time scrubber in the browser's control panel. It draws

  - the contact force of each stance foot as an arrow (length ``force_scale · |f|``), coloured by
    its margin to the Coulomb cone ``μ fz − sqrt(fx² + fy²)``
    (:func:`quadruped_dyn.contact.friction_margin`) relative to ``μ fz``: red when the force is
    on or outside the cone, then orange, yellow, green (:data:`MARGIN_LEVELS`,
    :data:`MARGIN_COLORS`);
  - the friction cone at each stance foot, apex at the sole centre, half-angle ``atan(μ)``;
  - the projection of the centre of mass on the floor, and the support polygon (the convex hull of
    the stance feet: a line with two feet, as in trot and pace);
  - highlighted samples (by default the infeasible ones, where the torques are NaN): the whole robot
    turns red.
* :func:`export_html` writes the scene with its animation as one standalone HTML file that opens in
  a browser with no server running (meshcat's ``static_html``), atomically
  (:func:`quadruped_dyn.fileio.atomic_write`).

Scene layout. Meshcat's standalone page replays the animation before the objects it moves, and
creating an object replaces its scene node; so every animated node here is a pure group whose
meshes sit in child nodes: ``<root>/links/<joint>`` (placement of a joint), ``.../ok`` and
``.../alert`` (normal and red copies of the joint's geometry), ``forces/<leg>``, ``cones/<leg>``,
``support/<leg>-<leg>`` and ``com``.
"""

from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import meshcat
import meshcat.animation as mc_anim
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from quadruped_dyn.contact import friction_margin
from quadruped_dyn.exceptions import InvalidInput, InvalidURDF
from quadruped_dyn.fileio import atomic_write, make_parent
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.urdf_io import read_urdf, resolved_geometry_xml

__all__ = [
    "ALERT_COLOR",
    "MARGIN_COLORS",
    "MARGIN_LEVELS",
    "RobotVisual",
    "TrajectoryAnimation",
    "animate_trajectory",
    "export_html",
    "friction_cone_half_angle",
    "load_robot",
    "local_viewer",
    "margin_level",
    "set_camera",
    "support_edges",
]

#: Lower bounds of the relative friction margin ``(μ fz − |f_t|) / (μ fz)`` of the arrow colours
#: after the first (red: on or outside the cone, or no push, ``fz ≤ 0``).
MARGIN_LEVELS = (0.0, 0.25, 0.5)
#: Arrow colours (0xRRGGBB) per margin level: red (≤ 0), orange (0–0.25), yellow (0.25–0.5),
#: green (> 0.5: the tangential force is less than half of what friction can hold).
MARGIN_COLORS = (0xE01010, 0xF08010, 0xE0D020, 0x20B040)
#: Colour (RGBA in [0, 1]) of the robot at highlighted samples.
ALERT_COLOR = (0.9, 0.05, 0.05, 1.0)
_CONE_COLOR = 0x3080E0
_SUPPORT_COLOR = 0x202020
_COM_COLOR = 0xC020C0

# Three.js cylinders and cones lie along y; this turns y into z (rotation of +90° about x).
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
_EZ = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------------------- viewer
@contextlib.contextmanager
def local_viewer() -> Iterator[meshcat.Visualizer]:
    """Start a meshcat server on 127.0.0.1, yield its visualizer, stop the server on exit.

    Yields:
        A :class:`meshcat.Visualizer` connected to its own freshly started server.
    """
    vis = meshcat.Visualizer()
    try:
        yield vis
    finally:
        window = vis.window
        with contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
        proc = getattr(window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        for stream in (getattr(proc, "stdout", None), getattr(proc, "stderr", None)):
            if stream is not None:
                stream.close()


def set_camera(
    viewer: meshcat.Visualizer,
    target,
    *,
    offset=(0.0, -1.2, 0.45),
) -> None:
    """Point meshcat's default camera at a target from an offset.

    Args:
        viewer: The meshcat visualizer.
        target: Point looked at (the orbit centre) [m], shape (3,), world frame.
        offset: Camera position relative to the target [m], shape (3,), world axes (x forward,
            y left, z up); the default looks from the robot's right side, slightly from above.

    Raises:
        InvalidInput: Non-finite or wrongly shaped target or offset.
    """
    target = _finite_vector("target", target, 3)
    offset = _finite_vector("offset", offset, 3)
    if np.linalg.norm(offset) == 0.0:
        raise InvalidInput("offset", "must be non-zero")
    T = np.eye(4)
    T[:3, 3] = target
    viewer["/Cameras/default"].set_transform(T)
    # the camera lives in a frame rotated so that three.js' y is up: (x, y, z) -> (x, z, -y)
    viewer["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )


def export_html(viewer: meshcat.Visualizer, path: str | Path) -> Path:
    """Write the viewer's scene (with its animation, if any) as one standalone HTML file.

    The page embeds meshcat's JavaScript and every object, so it opens in a browser with no
    server and no network.

    Args:
        viewer: The meshcat visualizer.
        path: Output file; must end in ``.html``; folders are created. Written atomically: an
            existing page is replaced whole or, on failure, left as it was.

    Returns:
        The path written.

    Raises:
        InvalidInput: The path does not end in ``.html``, or is a folder.
        WriteFailed: The page could not be written (full disk, read-only folder).
    """
    path = Path(path)
    if path.suffix.lower() != ".html":
        raise InvalidInput("path", f"{path}: standalone pages end in .html")
    html = viewer.static_html()
    make_parent(path)
    return atomic_write(path, html)


# ---------------------------------------------------------------------------------------- robot
class _PathMeshcatVisualizer(MeshcatVisualizer):
    """Pinocchio's meshcat visualizer, loading each geometry at a path that RobotVisual chooses."""

    node_paths: dict[str, str]

    def getViewerNodeName(self, geometry_object, geometry_type):  # noqa: D102 - pinocchio's API
        return self.node_paths[geometry_object.name]


class RobotVisual:
    """A robot's URDF visual geometry loaded in a meshcat viewer, placed per joint.

    Each moving joint's geometry hangs under the group ``<root>/links/<joint>``, placed at the
    joint's world placement; under it, ``ok`` holds the geometry in its URDF colours and ``alert``
    a red copy (hidden unless :meth:`display` is asked to highlight).

    Attributes:
        robot: The robot.
        viewer: The meshcat visualizer.
        root: Scene path of the robot.
        visual_model: Pinocchio visual geometry model (from the URDF).
        joint_ids: Pinocchio ids of the joints that carry geometry.
        link_paths: Scene path of each of those joints' groups (same order).
    """

    def __init__(self, viewer: meshcat.Visualizer, robot: Robot, *, root: str = "robot"):
        """Load the robot's geometry (see :func:`load_robot`)."""
        if not isinstance(root, str) or not root or root.startswith("/"):
            raise InvalidInput("root", f"{root!r}: need a relative scene path")
        self.robot = robot
        self.viewer = viewer
        self.root = root
        self.visual_model = _visual_model(robot)
        model = robot.model
        viz = _PathMeshcatVisualizer(model, None, self.visual_model)
        viz.initViewer(viewer=viewer)
        joint_ids: list[int] = []
        for obj in self.visual_model.geometryObjects:
            if obj.parentJoint not in joint_ids:
                joint_ids.append(int(obj.parentJoint))
        self.joint_ids = tuple(joint_ids)
        self.link_paths = tuple(f"{root}/links/{model.names[j]}" for j in joint_ids)
        self._link_of = dict(zip(joint_ids, self.link_paths, strict=True))
        viewer[root].delete()
        for state, color in (("ok", None), ("alert", list(ALERT_COLOR))):
            viz.node_paths = {
                obj.name: f"{self._link_of[obj.parentJoint]}/{state}/{obj.name}"
                for obj in self.visual_model.geometryObjects
            }
            for obj in self.visual_model.geometryObjects:
                viz.loadViewerGeometryObject(obj, pin.GeometryType.VISUAL, color)
                T = obj.placement.homogeneous.copy()
                T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
                viewer[viz.node_paths[obj.name]].set_transform(T)
        self.pin_visualizer = viz
        self.data = model.createData()
        self.display(robot.neutral())

    def joint_placements(self, q) -> np.ndarray:
        """World placements of the geometry-carrying joints, shape (len(joint_ids), 4, 4).

        Args:
            q: Configuration, shape (nq,).
        """
        (q,) = self.robot.check_state(q)
        pin.forwardKinematics(self.robot.model, self.data, q)
        return np.array([self.data.oMi[j].homogeneous for j in self.joint_ids])

    def display(self, q, *, alert: bool = False) -> None:
        """Place the robot at a configuration (outside an animation).

        Args:
            q: Configuration, shape (nq,).
            alert: Show the red copy instead of the URDF colours.
        """
        for path, T in zip(self.link_paths, self.joint_placements(q), strict=True):
            self.viewer[path].set_transform(T)
        self.set_alert(alert)

    def set_alert(self, alert: bool) -> None:
        """Show the robot red (``alert=True``) or in its URDF colours."""
        for path in self.link_paths:
            self.viewer[f"{path}/ok"].set_property("visible", not alert)
            self.viewer[f"{path}/alert"].set_property("visible", bool(alert))


def _visual_model(robot: Robot) -> pin.GeometryModel:
    """The robot's visual geometry, read from the URDF with only the meshes the rule allows."""
    desc = read_urdf(robot.urdf_path)  # read again: the checked text is what is loaded
    xml = ET.tostring(
        resolved_geometry_xml(desc, robot.package_dirs, kind="visual", missing="drop"),
        encoding="unicode",
    )
    try:
        return pin.buildGeomFromUrdfString(robot.model, xml, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:  # a mesh file that does not parse
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InvalidURDF(str(robot.urdf_path), f"visual geometry: {first}") from exc


def load_robot(viewer: meshcat.Visualizer, robot: Robot, *, root: str = "robot") -> RobotVisual:
    """Load a robot's URDF visual geometry into a meshcat viewer, at its neutral configuration.

    Args:
        viewer: The meshcat visualizer.
        robot: The robot (its ``urdf_path`` and ``package_dirs`` locate the geometry).
        root: Scene path under which the robot is drawn (replaced if it exists).

    Returns:
        The loaded robot; :meth:`RobotVisual.display` places it.

    Raises:
        InvalidInput: An empty or absolute root path.
        InvalidURDF: A mesh or texture reference outside the URDF's folder and the robot's
            package folders, or a mesh file that does not parse (a missing mesh file is dropped
            with a :class:`~quadruped_dyn.exceptions.QuadrupedDynWarning`).
    """
    return RobotVisual(viewer, robot, root=root)


# ---------------------------------------------------------------------------------------- helpers
def friction_cone_half_angle(mu: float) -> float:
    """Half-angle ``atan(μ)`` [rad] of the Coulomb friction cone.

    Raises:
        InvalidInput: μ not finite or not > 0.
    """
    mu = _positive("mu", mu)
    return float(np.arctan(mu))


def margin_level(wrench, mu: float) -> np.ndarray:
    r"""Colour level of contact forces by their relative margin to the friction cone.

    The relative margin is ``(μ fz − sqrt(fx² + fy²)) / (μ fz)``: 1 for a vertical push, 0 on the
    cone. Level 0 (red) is a margin ≤ 0 or ``fz ≤ 0``; level i ≥ 1 is a margin above
    ``MARGIN_LEVELS[i - 1]`` (and at most the next bound).

    Args:
        wrench: Wrenches [N, N·m], shape (..., 6), world-aligned axes; only the force is used.
        mu: Friction coefficient.

    Returns:
        Levels 0..len(MARGIN_LEVELS), shape (...,) int; −1 where the wrench is not finite.
    """
    mu = _positive("mu", mu)
    w = np.asarray(wrench, dtype=float)
    if w.shape[-1:] != (6,):
        raise InvalidInput("wrench", f"shape {w.shape}, expected (..., 6)")
    margin = friction_margin(w, mu)
    fz = w[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(fz > 0.0, margin / (mu * np.where(fz > 0.0, fz, 1.0)), -1.0)
    level = np.zeros(rel.shape, dtype=int)
    for bound in MARGIN_LEVELS:
        level += rel > bound
    finite = np.all(np.isfinite(w[..., :3]), axis=-1)
    return np.where(finite, level, -1)


def support_edges(points) -> tuple[tuple[int, int], ...]:
    """Edges of the support polygon: the convex hull of the stance feet on the floor.

    Args:
        points: Stance foot positions [m], shape (n, 2) (x, y) or (n, 3) (z ignored).

    Returns:
        Pairs ``(i, j)``, ``i < j``, of indices into ``points``: no edge for n ≤ 1, the segment for
        two feet (the support line of trot and pace), the hull's boundary for n ≥ 3 (collinear
        feet give the segment between the extreme ones).

    Raises:
        InvalidInput: Wrong shape or non-finite values.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InvalidInput("points", f"shape {p.shape}, expected (n, 2) or (n, 3)")
    if not np.all(np.isfinite(p)):
        raise InvalidInput("points", "non-finite values")
    p = p[:, :2]
    n = p.shape[0]
    if n <= 1:
        return ()
    if n == 2:
        return ((0, 1),)
    order = sorted(range(n), key=lambda i: (p[i, 0], p[i, 1]))
    scale = max(float(np.ptp(p[:, 0])), float(np.ptp(p[:, 1])), 1e-300)

    def cross(o, a, b):
        return (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])

    def chain(idx):
        out: list[int] = []
        for i in idx:
            while len(out) >= 2 and cross(out[-2], out[-1], i) <= 1e-12 * scale**2:
                out.pop()
            out.append(i)
        return out

    lower, upper = chain(order), chain(order[::-1])
    hull = lower[:-1] + upper[:-1]
    if len(hull) == 2:
        return (tuple(sorted(hull)),)
    edges = {tuple(sorted((hull[i], hull[(i + 1) % len(hull)]))) for i in range(len(hull))}
    return tuple(sorted(edges))


def _positive(name: str, x) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise InvalidInput(name, f"{x!r} is not a number") from None
    if not (np.isfinite(x) and x > 0.0):
        raise InvalidInput(name, f"{x!r}; must be finite and > 0")
    return x


def _finite_vector(name: str, x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InvalidInput(name, f"{x!r}; need {n} finite numbers")
    return arr


def _quat_z_to(d: np.ndarray) -> list[float]:
    """Three.js quaternion ``[x, y, z, w]`` of the rotation taking +z to the unit vector ``d``."""
    qt = pin.Quaternion.FromTwoVectors(_EZ, d)
    return [float(c) for c in qt.coeffs()]


def _js_quat(R: np.ndarray) -> list[float]:
    return [float(c) for c in pin.Quaternion(R).coeffs()]


def _along_z(z0: float) -> np.ndarray:
    """Static transform of a y-axis three.js solid laid along z, centred at height ``z0``."""
    T = _Y_TO_Z.copy()
    T[2, 3] = z0
    return T


# ---------------------------------------------------------------------------------------- animation
@dataclass(frozen=True)
class TrajectoryAnimation:
    """What :func:`animate_trajectory` put in the viewer.

    Attributes:
        n_frames: Number of animation keyframes (= trajectory samples N).
        fps: Keyframes per second of animation time [1/s] (= 1 / sample period: real time).
        duration: Animation length [s] (``t[-1] − t[0]``).
        mu: Friction coefficient of the drawn cones and margins.
        force_scale: Arrow length per newton [m/N].
        highlighted: Indices of the samples drawn red.
        floor_height: Height of the floor [m] (where the CoM projection and support are drawn).
        paths: Scene paths of the animated groups.
        animation: The meshcat animation sent to the viewer (its keyframes, by scene path).
    """

    n_frames: int
    fps: float
    duration: float
    mu: float
    force_scale: float
    highlighted: tuple[int, ...]
    floor_height: float
    paths: tuple[str, ...]
    animation: mc_anim.Animation = field(repr=False, compare=False)


class _Recorder:
    """Keyframes of the animation; sample 0 is also applied to the scene itself.

    Applying the first sample makes the scene right before the animation plays (or when it is not
    played), in the live viewer and in the standalone page.
    """

    def __init__(self, viewer: meshcat.Visualizer, animation: mc_anim.Animation, frames):
        self.viewer = viewer
        self.animation = animation
        self.frames = frames

    def _frame(self, i: int, path: str):
        return self.animation.at_frame(self.viewer, float(self.frames[i]))[path]

    def transform(self, i: int, path: str, T: np.ndarray) -> None:
        self._frame(i, path).set_transform(T)
        if i == 0:
            self.viewer[path].set_transform(T)

    def prop(self, i: int, path: str, name: str, jstype: str, value) -> None:
        self._frame(i, path).set_property(name, jstype, value)
        if i == 0:
            self.viewer[path].set_property(name, value)


def _step_keys(values: Sequence) -> list[tuple[int, object]]:
    """Keyframes of a piecewise-constant track: the first sample, every change and the last.

    The last key makes every clip as long as the walk: meshcat loops each clip over its own
    duration, so a clip ending at its last change would restart early.
    """
    keys = [(0, values[0])]
    for i in range(1, len(values)):
        if values[i] != values[i - 1]:
            keys.append((i, values[i]))
    if keys[-1][0] != len(values) - 1:
        keys.append((len(values) - 1, values[-1]))
    return keys


def animate_trajectory(
    viewer: meshcat.Visualizer,
    robot: Robot | RobotVisual,
    trajectory: Trajectory,
    *,
    mu: float | None = None,
    force_scale: float = 0.004,
    cone_height: float = 0.06,
    highlight=None,
    forces: bool = True,
    cones: bool = True,
    support: bool = True,
    com: bool = True,
    camera: bool = True,
    play: bool = True,
    repetitions: int = 1,
    root: str = "robot",
) -> TrajectoryAnimation:
    r"""Animate a walk in meshcat, in real time and scrubbable, with its contact forces.

    The animation has one keyframe per sample at ``fps = 1 / Δt`` (Δt the median sample period),
    so playing it takes the walk's own time; the browser's "Animations" panel has play, pause,
    reset and a time slider. Drawn per sample: the robot; per stance foot, its contact force
    (arrow of length ``force_scale · |f|`` plus a head, coloured by :func:`margin_level`) and its
    friction cone (half-angle ``atan(μ)``); the centre of mass projected on the floor; the support
    polygon (:func:`support_edges`). Highlighted samples show the robot red; swing feet and
    non-finite wrenches show no arrow.

    Args:
        viewer: The meshcat visualizer.
        robot: The robot, or a :class:`RobotVisual` already loaded in ``viewer`` (reused).
        trajectory: The walk; its ``contact`` and ``wrench`` columns in ``robot.legs`` order.
        mu: Friction coefficient; default ``trajectory.meta["mu"]``.
        force_scale: Arrow length per unit force [m/N].
        cone_height: Height of the drawn cones [m].
        highlight: Samples to show red, shape (N,) bool; default the infeasible samples (any NaN
            torque, ``~trajectory.feasible``).
        forces: Draw the force arrows.
        cones: Draw the friction cones.
        support: Draw the support polygon.
        com: Draw the centre of mass projection.
        camera: Aim the camera at the walk (:func:`set_camera`).
        play: Start playing when the page opens (False: show the first sample).
        repetitions: How many times the animation plays.
        root: Scene path of the robot when ``robot`` is a :class:`Robot`.

    Returns:
        What was drawn.

    Raises:
        InvalidInput: A trajectory that does not fit the robot (nq, legs), no μ, a bad highlight
            mask, non-positive scales or repetitions.
    """
    if isinstance(robot, RobotVisual):
        if robot.viewer is not viewer:
            raise InvalidInput("robot", "the RobotVisual was loaded in another viewer")
        rob = robot.robot
    else:
        rob = robot
    tr = trajectory
    if not isinstance(tr, Trajectory):
        raise InvalidInput("trajectory", f"expected a Trajectory, got {type(tr).__name__}")
    N = tr.n_samples
    if tr.q.shape[1] != rob.nq:
        raise InvalidInput("trajectory", f"q has {tr.q.shape[1]} columns, robot nq = {rob.nq}")
    if tr.contact.shape[1] != len(rob.legs):
        raise InvalidInput(
            "trajectory", f"{tr.contact.shape[1]} contact columns, robot legs {rob.legs}"
        )
    legs_meta = tr.meta.get("legs")
    if legs_meta is not None and tuple(legs_meta) != rob.legs:
        raise InvalidInput("trajectory", f"legs {legs_meta} differ from the robot's {rob.legs}")
    if mu is None:
        mu = tr.meta.get("mu")
        if mu is None:
            raise InvalidInput("mu", "not given and not in trajectory.meta")
    mu = _positive("mu", mu)
    force_scale = _positive("force_scale", force_scale)
    cone_height = _positive("cone_height", cone_height)
    if not isinstance(repetitions, int | np.integer) or repetitions < 1:
        raise InvalidInput("repetitions", f"{repetitions!r}; need an integer >= 1")
    if highlight is None:
        mask = ~tr.feasible
    else:
        mask = np.asarray(highlight)
        if mask.shape != (N,) or mask.dtype != bool:
            raise InvalidInput("highlight", f"shape {mask.shape} {mask.dtype}, need ({N},) bool")
    visual = robot if isinstance(robot, RobotVisual) else load_robot(viewer, rob, root=root)
    dt = float(np.median(np.diff(tr.t))) if N > 1 else 1.0
    fps = 1.0 / dt
    frames = (tr.t - tr.t[0]) * fps

    # kinematics of every sample: joint placements, feet, CoM
    model, data = rob.model, rob.model.createData()
    L = len(rob.legs)
    placements = np.empty((N, len(visual.joint_ids), 4, 4))
    feet = np.empty((N, L, 3))
    com_pos = np.empty((N, 3))
    for i in range(N):
        q = tr.q[i]
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        for k, j in enumerate(visual.joint_ids):
            placements[i, k] = data.oMi[j].homogeneous
        for k, fid in enumerate(rob.foot_frame_ids):
            feet[i, k] = data.oMf[fid].translation
        com_pos[i] = pin.centerOfMass(model, data, q, False)
    stance_z = feet[..., 2][tr.contact]
    floor = float(np.median(stance_z)) if stance_z.size else 0.0

    rec = _Recorder(viewer, mc_anim.Animation(default_framerate=fps), frames)
    paths: list[str] = []

    # robot
    alert = [bool(x) for x in mask]
    for k, path in enumerate(visual.link_paths):
        paths.append(path)
        for i in range(N):
            rec.transform(i, path, placements[i, k])
        for i, on in _step_keys(alert):
            rec.prop(i, f"{path}/ok", "visible", "boolean", not on)
            rec.prop(i, f"{path}/alert", "visible", "boolean", on)

    if forces:
        _draw_arrows(viewer, rob.legs)
        level = margin_level(tr.wrench, mu)  # (N, L)
        for k, leg in enumerate(rob.legs):
            path = f"forces/{leg}"
            paths.append(path)
            f = tr.wrench[:, k, :3]
            norm = np.linalg.norm(f, axis=1)
            shown = [
                bool(tr.contact[i, k] and np.isfinite(norm[i]) and norm[i] > 0.0) for i in range(N)
            ]
            for i in range(N):
                length = force_scale * norm[i] if shown[i] else 1e-6
                d = f[i] / norm[i] if shown[i] else _EZ
                rec.prop(i, path, "position", "vector3", [float(c) for c in feet[i, k]])
                rec.prop(i, path, "quaternion", "quaternion", _quat_z_to(d))
                rec.prop(i, f"{path}/shaft", "scale", "vector3", [1.0, 1.0, float(length)])
                rec.prop(i, f"{path}/head", "position", "vector3", [0.0, 0.0, float(length)])
            for i, on in _step_keys(shown):
                rec.prop(i, path, "visible", "boolean", on)
            lv = [int(x) for x in level[:, k]]
            for c in range(len(MARGIN_COLORS)):
                for i, on in _step_keys([x == c for x in lv]):
                    for part in ("shaft", "head"):
                        rec.prop(i, f"{path}/{part}/c{c}", "visible", "boolean", on)

    if cones:
        half = friction_cone_half_angle(mu)
        for k, leg in enumerate(rob.legs):
            path = f"cones/{leg}"
            paths.append(path)
            viewer[path].delete()
            shape = mg.Cylinder(cone_height, radiusTop=np.tan(half) * cone_height, radiusBottom=0.0)
            viewer[f"{path}/shape"].set_object(
                shape, mg.MeshLambertMaterial(color=_CONE_COLOR, opacity=0.35)
            )
            viewer[f"{path}/shape"].set_transform(_along_z(cone_height / 2))
            viewer[f"{path}/wire"].set_object(
                shape, mg.MeshBasicMaterial(color=_CONE_COLOR, wireframe=True, opacity=0.5)
            )
            viewer[f"{path}/wire"].set_transform(_along_z(cone_height / 2))
            for i in range(N):
                rec.prop(i, path, "position", "vector3", [float(c) for c in feet[i, k]])
            for i, on in _step_keys([bool(x) for x in tr.contact[:, k]]):
                rec.prop(i, path, "visible", "boolean", on)

    if support:
        pairs = [(a, b) for a in range(L) for b in range(a + 1, L)]
        edge_on = np.zeros((N, len(pairs)), dtype=bool)
        for i in range(N):
            idx = np.flatnonzero(tr.contact[i])
            for a, b in support_edges(feet[i, idx]):
                edge_on[i, pairs.index((int(idx[a]), int(idx[b])))] = True
        for e, (a, b) in enumerate(pairs):
            path = f"support/{rob.legs[a]}-{rob.legs[b]}"
            paths.append(path)
            viewer[path].delete()
            bar = mg.Cylinder(1.0, radius=0.003)
            viewer[f"{path}/shape"].set_object(bar, mg.MeshLambertMaterial(color=_SUPPORT_COLOR))
            viewer[f"{path}/shape"].set_transform(_along_z(0.0))
            for i in range(N):
                pa = feet[i, a].copy()
                pb = feet[i, b].copy()
                pa[2] = pb[2] = floor + 0.002
                seg = pb - pa
                length = float(np.linalg.norm(seg))
                d = seg / length if length > 0 else _EZ
                rec.prop(i, path, "position", "vector3", [float(c) for c in 0.5 * (pa + pb)])
                rec.prop(i, path, "quaternion", "quaternion", _quat_z_to(d))
                rec.prop(i, path, "scale", "vector3", [1.0, 1.0, max(length, 1e-6)])
            for i, on in _step_keys([bool(x) for x in edge_on[:, e]]):
                rec.prop(i, path, "visible", "boolean", on)

    if com:
        path = "com"
        paths.append(path)
        viewer[path].delete()
        disc = mg.Cylinder(0.003, radius=0.012)
        viewer[f"{path}/shape"].set_object(disc, mg.MeshLambertMaterial(color=_COM_COLOR))
        viewer[f"{path}/shape"].set_transform(_along_z(0.0))
        for i in range(N):
            p = [float(com_pos[i, 0]), float(com_pos[i, 1]), floor + 0.003]
            rec.prop(i, path, "position", "vector3", p)

    if camera:
        centre = com_pos.mean(axis=0)
        span = float(np.ptp(com_pos[:, 0]))
        target = np.array([centre[0], centre[1], 0.5 * (centre[2] + floor)])
        set_camera(viewer, target, offset=(0.2, -(0.75 + span), 0.3))

    viewer.set_animation(rec.animation, play=play, repetitions=int(repetitions))
    return TrajectoryAnimation(
        n_frames=N,
        fps=fps,
        duration=float(tr.t[-1] - tr.t[0]),
        mu=mu,
        force_scale=force_scale,
        highlighted=tuple(int(i) for i in np.flatnonzero(mask)),
        floor_height=floor,
        paths=tuple(paths),
        animation=rec.animation,
    )


def _draw_arrows(viewer: meshcat.Visualizer, legs: Sequence[str]) -> None:
    """Create, per leg, a unit arrow along z in every margin colour (all hidden but one)."""
    # wider than Collie-2's shank (1.8 cm), since a stance foot's force runs along its leg
    shaft = mg.Cylinder(1.0, radius=0.007)
    head = mg.Cylinder(0.025, radiusTop=0.0, radiusBottom=0.015)
    for leg in legs:
        path = f"forces/{leg}"
        viewer[path].delete()
        for c, color in enumerate(MARGIN_COLORS):
            mat = mg.MeshLambertMaterial(color=color)
            viewer[f"{path}/shaft/c{c}/shape"].set_object(shaft, mat)
            viewer[f"{path}/shaft/c{c}/shape"].set_transform(_along_z(0.5))
            viewer[f"{path}/head/c{c}/shape"].set_object(head, mat)
            viewer[f"{path}/head/c{c}/shape"].set_transform(_along_z(0.0125))

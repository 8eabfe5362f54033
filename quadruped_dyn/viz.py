r"""Meshcat visualisation of a robot and of a walk: robot, contact forces, friction cones, support.

Every function takes an existing :class:`meshcat.Visualizer` (``meshcat.Visualizer()`` starts a
local zmq server on 127.0.0.1; :func:`local_viewer` starts one and stops it afterwards).

* :class:`RobotVisual` (:func:`load_robot`) loads the robot's visual geometry
  (:meth:`~quadruped_dyn.robot.Robot.geometry_model`: the models given to ``Robot.from_model``, or
  read by Pinocchio from the URDF with ``robot.package_dirs``, or from the MJCF; the meshes are
  made by ``pinocchio.visualize.MeshcatVisualizer``) and places it at a configuration. The viewer
  embeds the bytes of every mesh (and Collada texture) it loads, so a URDF robot's geometry
  holds only files that the confinement rule of :func:`quadruped_dyn.urdf_io.resolve_resource`
  allows: a reference outside the URDF's folder and the robot's package folders is refused, a
  missing mesh is dropped with a warning.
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
* :func:`export_walk_html` makes a talk-ready page of a trajectory (file): the camera framed on
  the robot over the whole walk (:func:`walk_points`, :func:`frame_camera`), no axes or grid on a
  plain background (:func:`plain_scene`), and a title and colour legend overlaid in HTML
  (:func:`walk_legend_html`). ``docs/visualisation.md`` explains the page and its colours.

Scene layout. Meshcat's standalone page replays the animation before the objects it moves, and
creating an object replaces its scene node; so every animated node here is a pure group whose
meshes sit in child nodes: ``<root>/links/<joint>`` (placement of a joint), ``.../ok`` and
``.../alert`` (normal and red copies of the joint's geometry), ``forces/<leg>``, ``cones/<leg>``,
``support/<leg>-<leg>`` and ``com``.
"""

from __future__ import annotations

import contextlib
import html
import io
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import meshcat
import meshcat.animation as mc_anim
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from quadruped_dyn.contact import friction_margin
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.fileio import atomic_write, make_parent
from quadruped_dyn.registry import robot_for_trajectory
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.typing import BoolArray, FloatArray
from quadruped_dyn.validation import finite_vector as _finite_vector
from quadruped_dyn.validation import positive_real as _positive
from quadruped_dyn.validation import real_in_range

__all__ = [
    "ALERT_COLOR",
    "CONE_COLOR",
    "COM_COLOR",
    "LEGEND_BAND",
    "MARGIN_COLORS",
    "MAX_ASPECT",
    "MIN_ASPECT",
    "MARGIN_LEVELS",
    "PAGE_BACKGROUND",
    "SUPPORT_COLOR",
    "TITLE_BAND",
    "CameraView",
    "RobotVisual",
    "TrajectoryAnimation",
    "add_overlay",
    "animate_trajectory",
    "export_html",
    "export_walk_html",
    "frame_camera",
    "friction_cone_half_angle",
    "load_robot",
    "local_viewer",
    "margin_level",
    "plain_scene",
    "robot_for_trajectory",
    "set_camera",
    "support_edges",
    "walk_legend_html",
    "walk_points",
    "walk_title",
]

#: Lower bounds of the relative friction margin ``(μ fz − |f_t|) / (μ fz)`` of the arrow colours
#: after the first (red: on or outside the cone, or no push, ``fz ≤ 0``).
MARGIN_LEVELS = (0.0, 0.25, 0.5)
#: Arrow colours (0xRRGGBB) per margin level: red (≤ 0), orange (0–0.25), yellow (0.25–0.5),
#: green (> 0.5: the tangential force is less than half of what friction can hold).
MARGIN_COLORS = (0xE01010, 0xF08010, 0xE0D020, 0x20B040)
#: Colour (RGBA in [0, 1]) of the robot at highlighted samples.
ALERT_COLOR = (0.9, 0.05, 0.05, 1.0)
#: Colour (0xRRGGBB) of the friction cones.
CONE_COLOR = 0x3080E0
#: Colour (0xRRGGBB) of the support polygon's edges.
SUPPORT_COLOR = 0x202020
#: Colour (0xRRGGBB) of the centre-of-mass marker (its projection on the floor).
COM_COLOR = 0xC020C0
#: Plain background (RGB in [0, 1]) of :func:`plain_scene` and the talk page: a light blue-grey
#: that the white, black and blue parts of a robot all stand out from.
PAGE_BACKGROUND = (0.80, 0.84, 0.89)
#: Heights of the talk page's title band (top) and legend band (bottom), as fractions of the
#: view's height; :func:`export_walk_html` frames the walk between them.
TITLE_BAND = 0.075
LEGEND_BAND = 0.13
_HEAD_LENGTH = 0.025  # force arrows' heads [m]
_HEAD_RADIUS = 0.015

# Three.js cylinders and cones lie along y; this turns y into z (rotation of +90° about x).
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
_EZ = np.array([0.0, 0.0, 1.0])
#: Scene nodes that :func:`set_camera` translates to bring its target to the viewer's origin.
_SHIFTED_NODES = ("/meshcat", "/Grid", "/Axes")

#: Narrowest window the framing is for (width / height): a phone held upright is 0.45.
MIN_ASPECT = 0.1
#: Widest window (width / height): an ultra-wide screen is 3.6. Beyond, the framing's camera
#: leaves any sensible distance (an aspect of 1e-320 made the camera's target NaN).
MAX_ASPECT = 10.0


def _aspect(aspect: float) -> float:
    """The window's width / height, checked: in [:data:`MIN_ASPECT`, :data:`MAX_ASPECT`]."""
    return real_in_range("aspect", aspect, MIN_ASPECT, MAX_ASPECT, high_open=False)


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
    target: ArrayLike,
    *,
    offset: ArrayLike = (0.0, -1.2, 0.45),
) -> None:
    """Point meshcat's default camera at a target from an offset.

    Meshcat 0.3's orbit controls always look at (and turn about) the viewer's origin, whatever
    the camera node's transform. So the target is brought to the origin instead: the scene
    (``/meshcat``) and meshcat's grid and axes are translated by ``−target`` (the lights stay),
    ``/Cameras/default`` is reset to the identity, and the camera sits at ``offset``. Objects keep
    their coordinates relative to one another, and the mouse orbits about the target.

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
    shift = np.eye(4)
    shift[:3, 3] = -target
    for node in _SHIFTED_NODES:
        viewer[node].set_transform(shift)
    viewer["/Cameras/default"].set_transform(np.eye(4))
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
        InvalidInput: The path does not end in ``.html``, is a folder, or cannot be written.
        WriteFailed: The page could not be written (full disk, read-only folder).
    """
    path = _html_path("path", path)
    _write_atomic(path, viewer.static_html(), "path")
    return path


def _html_path(name: str, path: str | Path) -> Path:
    """Check an output page path: a file name ending in ``.html``, not an existing folder."""
    try:
        path = Path(path)
    except TypeError:
        raise InvalidInput(name, f"{path!r} is not a file path") from None
    if path.is_dir():
        raise InvalidInput(name, f"{path} is a folder; give a file name ending in .html")
    if path.suffix.lower() != ".html":
        raise InvalidInput(name, f"{path}: standalone pages end in .html")
    return path


def _write_atomic(path: Path, text: str, name: str) -> None:
    """Write a page atomically (:func:`quadruped_dyn.fileio.atomic_write`), its folder created.

    A reader never sees a half-written page, and a failed write leaves any old file intact.

    Raises:
        InvalidInput: The folder cannot be created (``name`` is the argument reported).
        WriteFailed: The page could not be written (full disk, read-only folder).
    """
    try:
        make_parent(path)
    except OSError as exc:
        raise InvalidInput(name, f"{path}: cannot write there ({exc.strerror})") from None
    atomic_write(path, text)


# ---------------------------------------------------------------------------------------- robot
class _PathMeshcatVisualizer(MeshcatVisualizer):  # type: ignore[misc]  # pinocchio: untyped
    """Pinocchio's meshcat visualizer, loading each geometry at a path that RobotVisual chooses."""

    node_paths: dict[str, str]

    def getViewerNodeName(  # noqa: D102 - pinocchio's API
        self, geometry_object: pin.GeometryObject, geometry_type: pin.GeometryType
    ) -> str:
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
        visual_model: Pinocchio visual geometry model (``robot.geometry_model()``).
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
        self.visual_model = robot.geometry_model(pin.GeometryType.VISUAL)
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

    def joint_placements(self, q: ArrayLike) -> np.ndarray:
        """World placements of the geometry-carrying joints, shape (len(joint_ids), 4, 4).

        Args:
            q: Configuration, shape (nq,).
        """
        (q,) = self.robot.check_state(q)
        pin.forwardKinematics(self.robot.model, self.data, q)
        return np.array([self.data.oMi[j].homogeneous for j in self.joint_ids])

    def display(self, q: ArrayLike, *, alert: bool = False) -> None:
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


def load_robot(viewer: meshcat.Visualizer, robot: Robot, *, root: str = "robot") -> RobotVisual:
    """Load a robot's URDF visual geometry into a meshcat viewer, at its neutral configuration.

    Args:
        viewer: The meshcat visualizer.
        robot: The robot (:meth:`~quadruped_dyn.robot.Robot.geometry_model` gives the geometry).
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


def margin_level(wrench: ArrayLike, mu: float) -> np.ndarray:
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


def support_edges(points: ArrayLike) -> tuple[tuple[int, int], ...]:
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

    def cross(o: int, a: int, b: int) -> float:
        return float(
            (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])
        )

    def chain(idx: Sequence[int]) -> list[int]:
        out: list[int] = []
        for i in idx:
            while len(out) >= 2 and cross(out[-2], out[-1], i) <= 1e-12 * scale**2:
                out.pop()
            out.append(i)
        return out

    lower, upper = chain(order), chain(order[::-1])
    hull = lower[:-1] + upper[:-1]
    if len(hull) == 2:
        a, b = sorted(hull)
        return ((a, b),)
    edges = {(min(a, b), max(a, b)) for a, b in zip(hull, hull[1:] + hull[:1], strict=True)}
    return tuple(sorted(edges))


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

    def __init__(
        self, viewer: meshcat.Visualizer, animation: mc_anim.Animation, frames: FloatArray
    ):
        self.viewer = viewer
        self.animation = animation
        self.frames = frames

    def _frame(self, i: int, path: str) -> meshcat.Visualizer:
        return self.animation.at_frame(self.viewer, float(self.frames[i]))[path]

    def transform(self, i: int, path: str, T: np.ndarray) -> None:
        self._frame(i, path).set_transform(T)
        if i == 0:
            self.viewer[path].set_transform(T)

    def prop(self, i: int, path: str, name: str, jstype: str, value: object) -> None:
        self._frame(i, path).set_property(name, jstype, value)
        if i == 0:
            self.viewer[path].set_property(name, value)


def _step_keys(values: Sequence[object]) -> list[tuple[int, object]]:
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


def _animation_inputs(
    viewer: meshcat.Visualizer,
    robot: Robot | RobotVisual,
    trajectory: Trajectory,
    mu: float | None,
    highlight: ArrayLike | None,
    repetitions: int,
) -> tuple[Robot, Trajectory, float, np.ndarray]:
    """The checks of :func:`animate_trajectory`: the robot, the walk, μ and the highlight mask."""
    if isinstance(robot, RobotVisual):
        if robot.viewer is not viewer:
            raise InvalidInput("robot", "the RobotVisual was loaded in another viewer")
        rob = robot.robot
    else:
        rob = robot
    tr = _check_walk(rob, trajectory)
    mu = _positive("mu", _meta_mu(tr, mu))
    if not isinstance(repetitions, int | np.integer) or repetitions < 1:
        raise InvalidInput("repetitions", f"{repetitions!r}; need an integer >= 1")
    return rob, tr, mu, _highlight_mask(tr, highlight)


def _sample_recorder(viewer: meshcat.Visualizer, tr: Trajectory) -> tuple[_Recorder, float]:
    """A recorder with one keyframe per sample at ``fps = 1 / Δt`` (Δt the median period); fps."""
    fps = 1.0 / (float(np.median(np.diff(tr.t))) if tr.n_samples > 1 else 1.0)
    return _Recorder(viewer, mc_anim.Animation(default_framerate=fps), (tr.t - tr.t[0]) * fps), fps


def _highlight_mask(tr: Trajectory, highlight: ArrayLike | None) -> np.ndarray:
    """The samples to show red, shape (N,) bool: ``highlight`` checked, or the infeasible ones."""
    N = tr.n_samples
    if highlight is None:
        mask = ~tr.feasible
    else:
        mask = np.asarray(highlight)
        if mask.shape != (N,) or mask.dtype != bool:
            raise InvalidInput("highlight", f"shape {mask.shape} {mask.dtype}, need ({N},) bool")
    return mask


def _sample_kinematics(
    rob: Robot, visual: RobotVisual, tr: Trajectory
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Per sample: the visual's joint placements (N, J, 4, 4), feet (N, L, 3), CoM (N, 3) [m].

    Also the floor height [m]: the median height of the stance feet (0 without any).
    """
    N = tr.n_samples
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
    return placements, feet, com_pos, floor


def _drawn_points(
    visual: RobotVisual,
    tr: Trajectory,
    mu: float,
    force_scale: float | None,
    cone_height: float | None,
) -> FloatArray:
    """Every point the animation draws (:func:`walk_points`); None: those arrows or cones off."""
    return walk_points(
        visual, tr, forces=force_scale is not None, force_scale=force_scale or 1.0,
        cones=cone_height is not None, mu=mu, cone_height=cone_height or 1.0,
    )  # fmt: skip


def _animate_robot(
    rec: _Recorder, visual: RobotVisual, placements: np.ndarray, mask: BoolArray
) -> list[str]:
    """Key the links' placements and their red (highlighted) or normal look; the paths keyed."""
    paths: list[str] = []
    N = len(placements)
    alert = [bool(x) for x in mask]
    for k, path in enumerate(visual.link_paths):
        paths.append(path)
        for i in range(N):
            rec.transform(i, path, placements[i, k])
        for i, on in _step_keys(alert):
            rec.prop(i, f"{path}/ok", "visible", "boolean", not on)
            rec.prop(i, f"{path}/alert", "visible", "boolean", on)
    return paths


def _animate_forces(
    viewer: meshcat.Visualizer,
    rec: _Recorder,
    rob: Robot,
    tr: Trajectory,
    feet: np.ndarray,
    mu: float,
    force_scale: float,
) -> list[str]:
    """Key the stance feet's force arrows (length, direction, margin colour); the paths keyed."""
    paths: list[str] = []
    N = tr.n_samples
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
    return paths


def _animate_cones(
    viewer: meshcat.Visualizer,
    rec: _Recorder,
    rob: Robot,
    tr: Trajectory,
    feet: np.ndarray,
    mu: float,
    cone_height: float,
) -> list[str]:
    """Key the stance feet's friction cones; the paths keyed."""
    paths: list[str] = []
    N = tr.n_samples
    half = friction_cone_half_angle(mu)
    for k, leg in enumerate(rob.legs):
        path = f"cones/{leg}"
        paths.append(path)
        viewer[path].delete()
        shape = mg.Cylinder(cone_height, radiusTop=np.tan(half) * cone_height, radiusBottom=0.0)
        viewer[f"{path}/shape"].set_object(
            shape, mg.MeshLambertMaterial(color=CONE_COLOR, opacity=0.35)
        )
        viewer[f"{path}/shape"].set_transform(_along_z(cone_height / 2))
        viewer[f"{path}/wire"].set_object(
            shape, mg.MeshBasicMaterial(color=CONE_COLOR, wireframe=True, opacity=0.5)
        )
        viewer[f"{path}/wire"].set_transform(_along_z(cone_height / 2))
        for i in range(N):
            rec.prop(i, path, "position", "vector3", [float(c) for c in feet[i, k]])
        for i, on in _step_keys([bool(x) for x in tr.contact[:, k]]):
            rec.prop(i, path, "visible", "boolean", on)
    return paths


def _animate_support(
    viewer: meshcat.Visualizer,
    rec: _Recorder,
    rob: Robot,
    tr: Trajectory,
    feet: np.ndarray,
    floor: float,
) -> list[str]:
    """Key the support polygon's edges on the floor; the paths keyed."""
    paths: list[str] = []
    N = tr.n_samples
    L = len(rob.legs)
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
        viewer[f"{path}/shape"].set_object(bar, mg.MeshLambertMaterial(color=SUPPORT_COLOR))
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
    return paths


def _animate_com(
    viewer: meshcat.Visualizer, rec: _Recorder, com_pos: np.ndarray, floor: float
) -> list[str]:
    """Key the centre of mass projected on the floor; the paths keyed."""
    paths: list[str] = []
    N = len(com_pos)
    path = "com"
    paths.append(path)
    viewer[path].delete()
    disc = mg.Cylinder(0.003, radius=0.012)
    viewer[f"{path}/shape"].set_object(disc, mg.MeshLambertMaterial(color=COM_COLOR))
    viewer[f"{path}/shape"].set_transform(_along_z(0.0))
    for i in range(N):
        p = [float(com_pos[i, 0]), float(com_pos[i, 1]), floor + 0.003]
        rec.prop(i, path, "position", "vector3", p)
    return paths


def animate_trajectory(
    viewer: meshcat.Visualizer,
    robot: Robot | RobotVisual,
    trajectory: Trajectory,
    *,
    mu: float | None = None,
    force_scale: float = 0.004,
    cone_height: float = 0.06,
    highlight: ArrayLike | None = None,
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
        mu: Friction coefficient; default ``trajectory.meta.mu``.
        force_scale: Arrow length per unit force [m/N].
        cone_height: Height of the drawn cones [m].
        highlight: Samples to show red, shape (N,) bool; default the infeasible samples (any NaN
            torque, ``~trajectory.feasible``).
        forces: Draw the force arrows.
        cones: Draw the friction cones.
        support: Draw the support polygon.
        com: Draw the centre of mass projection.
        camera: Frame the whole walk in the view (:func:`walk_points`, :func:`frame_camera`
            with its defaults).
        play: Start playing when the page opens (False: show the first sample).
        repetitions: How many times the animation plays.
        root: Scene path of the robot when ``robot`` is a :class:`Robot`.

    Returns:
        What was drawn.

    Raises:
        InvalidInput: A trajectory that does not fit the robot (nq, legs), a bad μ or highlight
            mask, non-positive scales or repetitions.
    """
    rob, tr, mu, mask = _animation_inputs(viewer, robot, trajectory, mu, highlight, repetitions)
    force_scale = _positive("force_scale", force_scale)
    cone_height = _positive("cone_height", cone_height)
    visual = robot if isinstance(robot, RobotVisual) else load_robot(viewer, rob, root=root)
    placements, feet, com_pos, floor = _sample_kinematics(rob, visual, tr)
    rec, fps = _sample_recorder(viewer, tr)
    paths = _animate_robot(rec, visual, placements, mask)
    paths += _animate_forces(viewer, rec, rob, tr, feet, mu, force_scale) if forces else []
    paths += _animate_cones(viewer, rec, rob, tr, feet, mu, cone_height) if cones else []
    paths += _animate_support(viewer, rec, rob, tr, feet, floor) if support else []
    paths += _animate_com(viewer, rec, com_pos, floor) if com else []
    if camera:
        sizes = (force_scale if forces else None, cone_height if cones else None)
        frame_camera(viewer, _drawn_points(visual, tr, mu, *sizes))
    viewer.set_animation(rec.animation, play=play, repetitions=int(repetitions))
    return TrajectoryAnimation(
        n_frames=tr.n_samples,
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
    head = mg.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=_HEAD_RADIUS)
    for leg in legs:
        path = f"forces/{leg}"
        viewer[path].delete()
        for c, color in enumerate(MARGIN_COLORS):
            mat = mg.MeshLambertMaterial(color=color)
            viewer[f"{path}/shaft/c{c}/shape"].set_object(shaft, mat)
            viewer[f"{path}/shaft/c{c}/shape"].set_transform(_along_z(0.5))
            viewer[f"{path}/head/c{c}/shape"].set_object(head, mat)
            viewer[f"{path}/head/c{c}/shape"].set_transform(_along_z(_HEAD_LENGTH / 2))


# ---------------------------------------------------------------------------------------- framing
def walk_points(
    robot: Robot | RobotVisual,
    trajectory: Trajectory,
    *,
    forces: bool = True,
    force_scale: float = 0.004,
    cones: bool = True,
    cone_height: float = 0.06,
    mu: float | None = None,
) -> np.ndarray:
    """Points whose convex hull holds everything drawn of a walk, over all its samples.

    Per sample: the 8 corners of each visual geometry's local bounding box (Pinocchio's
    ``aabb_local`` of the primitive or mesh, in the geometry frame) placed at the geometry's world
    placement; the tip of each drawn force arrow (as :func:`animate_trajectory` draws it, head
    included); the rim of each stance foot's friction cone. The support polygon and the CoM
    marker lie on the floor between the feet, inside the hull. A local box holds its primitive,
    so the points over-reach the robot by at most ``(√3 − 1)`` times the radius of its largest
    sphere or cylinder.

    Args:
        robot: The robot, or a :class:`RobotVisual` (its loaded geometry is reused).
        trajectory: The walk; ``q`` shape (N, nq); ``contact``, ``wrench`` in ``robot.legs`` order.
        forces: Include the force arrows' tips.
        force_scale: Arrow length per newton [m/N], as given to :func:`animate_trajectory`.
        cones: Include the friction cones' rims.
        cone_height: Height of the drawn cones [m].
        mu: Friction coefficient of the cones; default ``trajectory.meta.mu``.

    Returns:
        Points [m], shape (M, 3), world frame.

    Raises:
        InvalidInput: A trajectory that does not fit the robot, non-positive scales, no μ for
            the cones.
    """
    if isinstance(robot, RobotVisual):
        rob, gmodel = robot.robot, robot.visual_model
    else:
        rob, gmodel = robot, None
    tr = _check_walk(rob, trajectory)
    force_scale = _positive("force_scale", force_scale)
    cone_height = _positive("cone_height", cone_height)
    mu_cone = _positive("mu", _meta_mu(tr, mu)) if cones else 0.0
    gmodel = gmodel if gmodel is not None else rob.geometry_model(pin.GeometryType.VISUAL)
    # geometry box corners in their parent joint's frame, shape (K, 3), with each one's joint
    corners, joints = [], []
    signs = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    for obj in gmodel.geometryObjects:
        geom = obj.geometry
        geom.computeLocalAABB()
        lo, hi = np.asarray(geom.aabb_local.min_), np.asarray(geom.aabb_local.max_)
        box = lo + signs * (hi - lo)
        M = obj.placement
        corners.append(box @ M.rotation.T + M.translation)
        joints.extend([int(obj.parentJoint)] * 8)
    local = np.concatenate(corners) if corners else np.zeros((0, 3))
    jidx = np.asarray(joints, dtype=int)
    model, data = rob.model, rob.model.createData()
    out = []
    for i in range(tr.n_samples):
        pin.forwardKinematics(model, data, tr.q[i])
        pin.updateFramePlacements(model, data)
        R = np.array([data.oMi[j].rotation for j in range(model.njoints)])
        p = np.array([data.oMi[j].translation for j in range(model.njoints)])
        out.append(np.einsum("kab,kb->ka", R[jidx], local) + p[jidx])
        for k, fid in enumerate(rob.foot_frame_ids):
            if not tr.contact[i, k]:
                continue
            foot = data.oMf[fid].translation
            f = tr.wrench[i, k, :3]
            norm = float(np.linalg.norm(f))
            if forces and np.isfinite(norm) and norm > 0.0:
                out.append((foot + (force_scale * norm + _HEAD_LENGTH) * f / norm)[None])
            if cones:
                r = mu_cone * cone_height  # tan(atan μ) · height
                rim = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0]], dtype=float)
                rim[:, 2] = cone_height
                out.append(foot + rim)
    return np.concatenate(out) if out else np.zeros((0, 3))


@dataclass(frozen=True)
class CameraView:
    """A perspective camera that :func:`frame_camera` aimed at a set of points.

    The camera sits at ``target + offset`` and looks at ``target`` with world z up; meshcat's
    mouse orbit turns about ``target``.

    Attributes:
        target: Point looked at (the orbit centre) [m], shape (3,), world frame.
        offset: Camera position relative to the target [m], shape (3,), world axes.
        fov: Vertical field of view [rad].
        aspect: Width / height of the view the framing was computed for [-].
        window: ``(left, right, bottom, top)``: the rectangle of the view, in normalised device
            coordinates (−1 … 1 across the view), that the points fill.
    """

    target: FloatArray
    offset: FloatArray
    fov: float
    aspect: float
    window: tuple[float, float, float, float]

    @property
    def position(self) -> FloatArray:
        """Camera position [m], shape (3,), world frame."""
        return self.target + self.offset


def frame_camera(
    viewer: meshcat.Visualizer | None,
    points: ArrayLike,
    *,
    direction: ArrayLike = (0.45, -1.0, 0.55),
    fov: float = float(np.deg2rad(35.0)),
    aspect: float = 4.0 / 3.0,
    window: Sequence[float] = (-0.94, 0.94, -0.94, 0.94),
    near: float = 0.05,
) -> CameraView:
    r"""Aim meshcat's camera so that a set of points fills a window of the view, as close as can be.

    Kept in one piece: its checks (points, direction, field of view, window) and one closed-form
    computation of the nearest camera position along the view axes that keeps every point inside the
    window; 32 of its lines are the documentation of that geometry.

    The camera looks along ``−direction`` with world z up, so its axes are fixed: right
    ``r = f × z / |f × z|``, up ``u = r × f``, forward ``f``. A point ``p`` is in the window when
    ``xl (p − P)·f ≤ (p − P)·r ≤ xh (p − P)·f`` (``xl, xh`` the window's left and right edges
    times ``tan(fov / 2) · aspect``) and likewise vertically: constraints linear in the camera
    position ``P``. The closest camera (largest ``P·f``) has, per pair of edges,
    ``P·f ≤ (min(p·r − xl p·f) − max(p·r − xh p·f)) / (xh − xl)``; the tighter pair sets it, and
    the points touch both of its edges exactly; across the other pair the camera is centred in
    the interval that keeps them inside. The camera also stays at least ``near`` in front of
    every point. The target is on the camera's axis at the depth of the points' bounding-box
    centre.

    Args:
        viewer: The meshcat visualizer to aim (``None``: only compute the view).
        points: Points to frame [m], shape (M, 3), world frame, M ≥ 1.
        direction: From the points towards the camera, shape (3,), world axes (x forward, y
            left, z up); not vertical. The default looks from the front right, from above.
        fov: Vertical field of view [rad], in (0, π).
        aspect: Width / height of the browser view the framing is for, in [0.1, 10]
            (:data:`MIN_ASPECT`, :data:`MAX_ASPECT`); a wider view shows more on the sides, a
            narrower one cuts the points off.
        window: ``(left, right, bottom, top)`` in normalised device coordinates, each in
            [−1, 1], ``left < 0 < right`` and ``bottom < 0 < top``.
        near: Smallest distance [m] along the view from the camera to any point.

    Returns:
        The camera's view.

    Raises:
        InvalidInput: Empty or non-finite points, a vertical or zero direction, a field of view,
            aspect, window or near distance out of range.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise InvalidInput("points", f"shape {pts.shape}, expected (M, 3) with M >= 1")
    if not np.all(np.isfinite(pts)):
        raise InvalidInput("points", "non-finite values")
    d = _finite_vector("direction", direction, 3)
    fov = _positive("fov", fov)
    if fov >= np.pi:
        raise InvalidInput("fov", f"{fov!r} rad; need 0 < fov < π")
    aspect = _aspect(aspect)
    near = _positive("near", near)
    try:
        xl, xh, yl, yh = (float(w) for w in window)
    except (TypeError, ValueError):
        raise InvalidInput("window", f"{window!r}; need (left, right, bottom, top)") from None
    if not (-1.0 <= xl < 0.0 < xh <= 1.0 and -1.0 <= yl < 0.0 < yh <= 1.0):
        raise InvalidInput(
            "window", f"{window!r}; need -1 <= left < 0 < right <= 1 and the same for bottom, top"
        )
    if np.linalg.norm(d) == 0.0:
        raise InvalidInput("direction", "must be non-zero")
    f = -d / np.linalg.norm(d)
    side = np.cross(f, _EZ)
    if np.linalg.norm(side) < 1e-6:
        raise InvalidInput("direction", f"{direction!r} is vertical; the camera keeps z up")
    r = side / np.linalg.norm(side)
    u = np.cross(r, f)
    tx, ty = np.tan(fov / 2.0) * aspect, np.tan(fov / 2.0)
    a, b, c = pts @ r, pts @ u, pts @ f
    pairs = []
    for s, lo, hi in ((a, xl * tx, xh * tx), (b, yl * ty, yh * ty)):
        m = float(np.min(s - lo * c))  # P·s_axis − lo P·f <= m
        M = float(np.max(s - hi * c))  # P·s_axis − hi P·f >= M
        pairs.append((lo, hi, m, M, (m - M) / (hi - lo)))
    C = min(pairs[0][4], pairs[1][4], float(np.min(c)) - near)
    A, B = (0.5 * ((M + hi * C) + (m + lo * C)) for lo, hi, m, M, _ in pairs)
    position = A * r + B * u + C * f
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    depth = max(float(centre @ f) - C, near)
    target = position + depth * f
    view = CameraView(
        target=target,
        offset=position - target,
        fov=fov,
        aspect=aspect,
        window=(xl, xh, yl, yh),
    )
    if viewer is not None:
        set_camera(viewer, view.target, offset=view.offset)
        # three.js keeps the field of view in degrees and re-reads it at every render
        viewer["/Cameras/default/rotated/<object>"].set_property("fov", float(np.rad2deg(fov)))
    return view


def plain_scene(viewer: meshcat.Visualizer, *, background: ArrayLike = PAGE_BACKGROUND) -> None:
    """Hide meshcat's axes and grid and make the background one plain colour.

    Args:
        viewer: The meshcat visualizer.
        background: Background colour, RGB in [0, 1], shape (3,) (meshcat's gradient gets the
            same colour at top and bottom).

    Raises:
        InvalidInput: A colour that is not 3 numbers in [0, 1].
    """
    rgb = _finite_vector("background", background, 3)
    if np.any(rgb < 0.0) or np.any(rgb > 1.0):
        raise InvalidInput("background", f"{background!r}; need RGB values in [0, 1]")
    viewer["/Axes"].set_property("visible", False)
    viewer["/Grid"].set_property("visible", False)
    colour = [float(x) for x in rgb]
    viewer["/Background"].set_property("top_color", colour)
    viewer["/Background"].set_property("bottom_color", colour)


# ---------------------------------------------------------------------------------------- talk page


def _css(color: int) -> str:
    return f"#{int(color):06x}"


def _css_rgb(rgb: Sequence[float]) -> str:
    return "#" + "".join(f"{round(255 * float(x)):02x}" for x in rgb[:3])


def _meta_mu(tr: Trajectory, mu: float | None) -> float:
    """μ as given, else ``trajectory.meta.mu`` (still to be checked by :func:`_positive`)."""
    return tr.meta.mu if mu is None else mu


def _check_walk(rob: Robot, tr: Trajectory) -> Trajectory:
    """Check that a trajectory fits a robot (configuration size, legs)."""
    if not isinstance(tr, Trajectory):
        raise InvalidInput("trajectory", f"expected a Trajectory, got {type(tr).__name__}")
    if tr.q.shape[1] != rob.nq:
        raise InvalidInput("trajectory", f"q has {tr.q.shape[1]} columns, robot nq = {rob.nq}")
    if tr.contact.shape[1] != len(rob.legs):
        raise InvalidInput(
            "trajectory", f"{tr.contact.shape[1]} contact columns, robot legs {rob.legs}"
        )
    if tuple(tr.meta.legs) != rob.legs:
        raise InvalidInput(
            "trajectory", f"legs {list(tr.meta.legs)} differ from the robot's {rob.legs}"
        )
    return tr


def _number(x: float | str | None, unit: str) -> str:
    """A number from the meta with its unit, or ``"?"`` when it is missing or not a number."""
    if x is None:
        return "?"
    try:
        return f"{float(x):g} {unit}"
    except ValueError:
        return "?"


def walk_title(robot: Robot, trajectory: Trajectory) -> str:
    """One line naming a walk: robot, gait, period T, stride S, feasible samples.

    Args:
        robot: The robot.
        trajectory: The walk (its ``meta`` gives gait, period and stride when present).

    Returns:
        Plain text, e.g. ``"collie2 · trot · T = 0.8 s · S = 0.1 m · 18/20 feasible"`` (samples).
    """
    meta = trajectory.meta
    n = trajectory.n_samples
    ok = int(np.sum(trajectory.feasible))
    parts = [
        str(robot.name),
        meta.gait,
        f"T = {_number(meta.period, 's')}",
        f"S = {_number(meta.stride, 'm')}",
        f"{ok}/{n} feasible",
    ]
    return " · ".join(parts)


def walk_legend_html(
    title: str,
    *,
    mu: float,
    force_scale: float = 0.004,
    n_highlighted: int = 0,
    background: ArrayLike = PAGE_BACKGROUND,
) -> str:
    """The talk page's overlay: a title band at the top and a colour legend at the bottom.

    Kept in one piece: one HTML fragment written top to bottom; most of its lines are the CSS and
    HTML template of the title and legend, which read best in one place.

    Absolutely positioned HTML (not 3-D objects), sized in ``vh`` so that it scales with the
    window and fits the bands :data:`TITLE_BAND` and :data:`LEGEND_BAND` that the camera leaves
    free. The legend gives the force arrows' colour scale (the relative friction margin
    ``(μ fz − |f_t|) / (μ fz)`` with the bounds :data:`MARGIN_LEVELS` and colours
    :data:`MARGIN_COLORS`), the arrow length scale, the friction cone, the support polygon, the
    CoM marker and the red robot of infeasible samples.

    Args:
        title: The title line (plain text; escaped here).
        mu: Friction coefficient of the cones and margins.
        force_scale: Arrow length per newton [m/N].
        n_highlighted: Number of samples drawn red (said in the legend).
        background: Page background, RGB in [0, 1] (the bands' backdrop is a lighter tint).

    Returns:
        An HTML fragment (``<style>`` and two ``<div>``), ids ``qd-title`` and ``qd-legend``.
    """
    mu = _positive("mu", mu)
    force_scale = _positive("force_scale", force_scale)
    bounds = [f"{b:g}" for b in MARGIN_LEVELS]
    labels = [f"≤ {bounds[0]} (on or outside the cone)"]
    labels += [f"{lo} – {hi}" for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]
    labels.append(f"> {bounds[-1]}")
    swatches = "".join(
        f'<span class="qd-item" data-margin-level="{i}">'
        f'<i class="qd-sw" style="background:{_css(c)}"></i>{html.escape(lab)}</span>'
        for i, (c, lab) in enumerate(zip(MARGIN_COLORS, labels, strict=True))
    )
    newtons = 100.0
    arrow = f"arrow length {force_scale * newtons * 100:g} cm per {newtons:g} N"
    bad = (
        f"infeasible sample, no valid torques ({n_highlighted} drawn red)"
        if n_highlighted
        else "infeasible sample, no valid torques (none here)"
    )
    tint = _css_rgb([0.5 + 0.5 * float(x) for x in np.asarray(background, dtype=float)])
    style = f"""<style>
#qd-title, #qd-legend {{
  position: absolute; z-index: 10; pointer-events: none; color: #14181f;
  font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif;
  background: {tint}e6; border-radius: 0.6vh; box-sizing: border-box;
}}
#qd-title {{
  left: 1vh; top: 0.8vh; max-width: calc(100vw - 270px); padding: 0.5vh 1.2vh;
  font-size: 2.5vh; font-weight: bold; line-height: 1.3;
  white-space: nowrap; overflow: hidden; text-overflow: ellipsis;
}}
#qd-legend {{
  left: 1vh; right: 1vh; bottom: 0.8vh; padding: 0.5vh 1.2vh;
  font-size: 1.95vh; line-height: 1.35; display: flex; flex-wrap: wrap; column-gap: 1.8vh;
}}
#qd-legend .qd-item {{ white-space: nowrap; }}
#qd-legend .qd-sw {{
  display: inline-block; width: 1.6vh; height: 1.6vh; margin-right: 0.5vh;
  vertical-align: -0.2vh; border-radius: 0.3vh;
}}
#qd-legend .qd-line {{ height: 0.45vh; width: 2.4vh; border-radius: 0; vertical-align: 0.4vh; }}
#qd-legend .qd-dot {{ border-radius: 50%; }}
#qd-legend .qd-cone {{ opacity: 0.6; border-radius: 0 0 50% 50%; }}
</style>"""
    items = (
        f'<span class="qd-item qd-head"><b>Contact force</b>, colour = friction margin '
        f"(μf<sub>z</sub> − |f<sub>t</sub>|)/(μf<sub>z</sub>):</span>{swatches}"
        f'<span class="qd-item" data-key="arrow">{html.escape(arrow)}</span>'
        f'<span class="qd-item" data-key="cone"><i class="qd-sw qd-cone" '
        f'style="background:{_css(CONE_COLOR)}"></i>friction cone, μ = {mu:g}</span>'
        f'<span class="qd-item" data-key="support"><i class="qd-sw qd-line" '
        f'style="background:{_css(SUPPORT_COLOR)}"></i>support polygon (stance feet)</span>'
        f'<span class="qd-item" data-key="com"><i class="qd-sw qd-dot" '
        f'style="background:{_css(COM_COLOR)}"></i>centre of mass on the floor</span>'
        f'<span class="qd-item" data-key="infeasible"><i class="qd-sw" '
        f'style="background:{_css_rgb(ALERT_COLOR)}"></i>robot red: {html.escape(bad)}</span>'
    )
    return (
        f'{style}\n<div id="qd-title">{html.escape(title)}</div>\n'
        f'<div id="qd-legend" role="note" aria-label="legend">{items}</div>\n'
    )


def add_overlay(page: str, fragment: str, *, title: str | None = None) -> str:
    """Put an HTML fragment at the end of a standalone meshcat page's body (and set its title).

    Args:
        page: The page, from :meth:`meshcat.Visualizer.static_html`.
        fragment: HTML to add after the viewer (e.g. :func:`walk_legend_html`).
        title: Text for the page's ``<title>`` (escaped here), or None to keep meshcat's.

    Returns:
        The new page.

    Raises:
        InvalidInput: The page has no ``</body>`` (not a standalone meshcat page).
    """
    end = page.rfind("</body>")
    if end < 0:
        raise InvalidInput("page", "no </body>: not a standalone meshcat page")
    page = page[:end] + fragment + page[end:]
    if title is not None:
        page = page.replace("<title>MeshCat</title>", f"<title>{html.escape(title)}</title>", 1)
    return page


def export_walk_html(
    trajectory: Trajectory | str | Path,
    out: str | Path,
    *,
    robot: Robot | None = None,
    mu: float | None = None,
    force_scale: float = 0.004,
    play: bool = True,
    loop: bool = True,
    legend: bool = True,
    direction: ArrayLike = (0.45, -1.0, 0.55),
    fov: float = float(np.deg2rad(35.0)),
    aspect: float = 4.0 / 3.0,
    background: ArrayLike = PAGE_BACKGROUND,
) -> Path:
    """Write a talk-ready standalone HTML page of a walk (``quadruped-dyn viz TRAJ --out PAGE``).

    Kept in one piece: one page built in order (input and output checks, the scene recorded in a
    local viewer, framing, legend overlay, atomic write), each step using the viewer or the page of
    the one before; 36 of its lines are its documentation.

    The page is :func:`animate_trajectory`'s scene (force arrows coloured by cone margin,
    friction cones, CoM, support polygon, infeasible samples red) with the camera framed on the
    robot over the whole walk (:func:`walk_points`, :func:`frame_camera`, between the title and
    legend bands), no axes or grid on a plain background (:func:`plain_scene`), and the title
    and legend of :func:`walk_legend_html`. It opens in a browser with no server or network.
    The file is written atomically (temporary file, fsync, rename).

    Args:
        trajectory: A :class:`~quadruped_dyn.trajectory.Trajectory` or the path of a trajectory
            file (``.npz``, ``docs/trajectory-file.md``).
        out: The page to write; ends in ``.html``; folders are created; never the input file.
        robot: The robot; default rebuilt from the trajectory's meta
            (:func:`robot_for_trajectory`).
        mu: Friction coefficient; default ``trajectory.meta.mu``.
        force_scale: Arrow length per newton [m/N].
        play: Start playing when the page opens (False: show the first sample).
        loop: Repeat the animation (10 000 times) instead of playing it once.
        legend: Overlay the title and legend (False: the 3-D view alone, framed on the whole
            view's height).
        direction: From the walk towards the camera, shape (3,), world axes; not vertical.
        fov: Vertical field of view [rad].
        aspect: Width / height of the browser window the framing is for, in [0.1, 10] (4:3 by
            default; wider windows show more on the sides).
        background: Plain background colour, RGB in [0, 1].

    Returns:
        The path written.

    Raises:
        InvalidInput: A missing file, a folder, a file that is not a trajectory, an output path
            that is a folder, does not end in ``.html`` or is the input, a robot that does not
            fit the trajectory, bad scales or camera settings.
        InvalidURDF: The robot's URDF cannot be read.
    """
    aspect = _aspect(aspect)  # before the work
    source: Path | None = None
    if isinstance(trajectory, Trajectory):
        tr = trajectory
    elif isinstance(trajectory, str | os.PathLike):
        source = Path(trajectory)
        if source.is_dir():
            raise InvalidInput("trajectory", f"{source} is a folder, not a trajectory file")
        tr = Trajectory.load(source)
    else:
        raise InvalidInput(
            "trajectory", f"expected a Trajectory or a file path, got {type(trajectory).__name__}"
        )
    path = _html_path("out", out)
    if source is not None and (
        path.resolve() == source.resolve() or (path.exists() and os.path.samefile(path, source))
    ):
        raise InvalidInput("out", f"{path} is the input trajectory; choose another file")
    if robot is None:
        robot = robot_for_trajectory(tr)
    elif not isinstance(robot, Robot):
        raise InvalidInput("robot", f"expected a Robot, got {type(robot).__name__}")
    _check_walk(robot, tr)
    mu = _positive("mu", _meta_mu(tr, mu))
    force_scale = _positive("force_scale", force_scale)
    # the window between the bands, in normalised device coordinates, with a small margin
    top, bottom = (1.0 - 2.0 * TITLE_BAND, -1.0 + 2.0 * LEGEND_BAND) if legend else (1.0, -1.0)
    window = (-0.94, 0.94, bottom + 0.04, top - 0.04)
    with contextlib.redirect_stdout(io.StringIO()), local_viewer() as viewer:
        visual = load_robot(viewer, robot)
        anim = animate_trajectory(
            viewer,
            visual,
            tr,
            mu=mu,
            force_scale=force_scale,
            camera=False,
            play=play,
            repetitions=10_000 if loop else 1,
        )
        points = walk_points(visual, tr, force_scale=force_scale, mu=mu)
        frame_camera(viewer, points, direction=direction, fov=fov, aspect=aspect, window=window)
        plain_scene(viewer, background=background)
        page = viewer.static_html()
    title = walk_title(robot, tr)
    if legend:
        fragment = walk_legend_html(
            title,
            mu=mu,
            force_scale=force_scale,
            n_highlighted=len(anim.highlighted),
            background=background,
        )
        page = add_overlay(page, fragment, title=title)
    else:
        page = add_overlay(page, "", title=title)
    _write_atomic(path, page, "out")
    return path

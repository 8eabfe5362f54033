"""Meshcat visualisation: keyframes against the kinematics, helpers, standalone page, browser."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pinocchio as pin
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn import viz
from quadruped_dyn.contact import friction_margin
from quadruped_dyn.exceptions import InvalidInput

MU = 0.6
NAN_SAMPLES = (3, 4)


@pytest.fixture(scope="module")
def viewer():
    with viz.local_viewer() as vis:
        yield vis


@pytest.fixture(scope="module")
def walk(collie2):
    """A short trot (one cycle, 20 samples) with samples 3 and 4 made infeasible (NaN)."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=20, cycles=1)
    tr = plan_and_solve(collie2, spec, mu=MU).trajectory
    u, w = tr.u.copy(), tr.wrench.copy()
    u[list(NAN_SAMPLES)] = np.nan
    w[list(NAN_SAMPLES)] = np.nan
    return dataclasses.replace(tr, u=u, wrench=w)


@pytest.fixture(scope="module")
def animated(viewer, collie2, walk):
    return viz.animate_trajectory(viewer, collie2, walk, play=False)


def _clips(anim):
    return {path.lower(): clip for path, clip in anim.animation.clips.items()}


def _track(clips, path, prop, N):
    """Per-frame values of a track (piecewise constant between keys), frames 0..N-1."""
    tr = clips[f"/meshcat/{path}"].tracks[prop]
    frames = np.asarray(tr.frames)
    out = []
    for i in range(N):
        k = int(np.searchsorted(frames, i + 1e-9, side="right")) - 1
        out.append(tr.values[k])
    return out


def _kinematics(robot, q):
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return data


# ---------------------------------------------------------------------------------------- helpers
def test_support_edges_cases():
    assert viz.support_edges(np.zeros((0, 2))) == ()
    assert viz.support_edges([[0.1, 0.2]]) == ()
    assert viz.support_edges([[0.0, 0.0], [1.0, 1.0]]) == ((0, 1),)
    square = [[0, 0, 0.0], [1, 1, 0.0], [1, 0, 0.0], [0, 1, 0.0]]  # 3-D points, z ignored
    assert viz.support_edges(square) == ((0, 2), (0, 3), (1, 2), (1, 3))
    # a foot inside the triangle of the other three is not on the polygon
    assert viz.support_edges([[0, 0], [2, 0], [1, 0.5], [1, 2]]) == ((0, 1), (0, 3), (1, 3))
    # collinear feet: the segment between the extreme ones
    assert viz.support_edges([[0, 0], [2, 0], [1, 0]]) == ((0, 1),)


def test_support_edges_rejects_bad_points():
    with pytest.raises(InvalidInput, match="points"):
        viz.support_edges(np.zeros((3, 4)))
    with pytest.raises(InvalidInput, match="non-finite"):
        viz.support_edges([[0.0, np.nan], [1.0, 0.0]])


def test_margin_level_bins():
    fz = 20.0

    # tangential force t -> relative margin 1 - t / (mu fz)
    def w(t, fz=fz):
        return [t, 0.0, fz, 0.0, 0.0, 0.0]

    wr = np.array(
        [
            w(0.0),  # vertical: margin 1 -> green
            w(MU * fz * 0.6),  # 0.4 -> yellow
            w(MU * fz * 0.9),  # 0.1 -> orange
            w(MU * fz * 1.1),  # outside the cone -> red
            w(0.0, fz=0.0),  # no push -> red
            w(0.0, fz=-1.0),  # pulling -> red
            [np.nan] * 6,  # infeasible sample -> -1
        ]
    )
    assert viz.margin_level(wr, MU).tolist() == [3, 2, 1, 0, 0, 0, -1]
    # consistent with the engine's margin (positive inside, negative outside)
    assert np.all((friction_margin(wr[:4], MU) > 0) == (viz.margin_level(wr[:4], MU) > 0))
    assert viz.margin_level(wr.reshape(7, 1, 6), MU).shape == (7, 1)


def test_margin_level_and_cone_reject_bad_input():
    with pytest.raises(InvalidInput, match="mu"):
        viz.margin_level(np.zeros((2, 6)), -0.1)
    with pytest.raises(InvalidInput, match="wrench"):
        viz.margin_level(np.zeros((2, 3)), MU)
    with pytest.raises(InvalidInput, match="mu"):
        viz.friction_cone_half_angle(float("nan"))
    assert viz.friction_cone_half_angle(MU) == pytest.approx(np.arctan(MU), rel=1e-15)


# ---------------------------------------------------------------------------------------- robot
def test_robot_visual_geometry_and_placements(viewer, collie2):
    vis = viz.load_robot(viewer, collie2, root="standing")
    # every visual of the URDF (primitives only) was loaded, grouped by its parent joint
    n_visuals = len(re.findall(r"<visual[\s>]", collie2.urdf_path.read_text()))
    assert len(vis.visual_model.geometryObjects) == n_visuals > 20
    assert len(vis.joint_ids) == 1 + collie2.k  # the base and the 20 leg joints
    rng = np.random.default_rng(3)
    q = collie2.neutral()
    q[collie2.actuated_q_idx] = rng.uniform(-0.5, 0.5, collie2.k)
    data = _kinematics(collie2, q)
    T = vis.joint_placements(q)
    for k, j in enumerate(vis.joint_ids):
        np.testing.assert_allclose(T[k], data.oMi[j].homogeneous, rtol=0, atol=1e-14)
    vis.display(q, alert=True)
    viewer["standing"].delete()
    with pytest.raises(InvalidInput, match="root"):
        viz.load_robot(viewer, collie2, root="/abs")


# ---------------------------------------------------------------------------------------- animation
def test_animation_timing_and_highlight(animated, walk):
    N = walk.n_samples
    dt = walk.t[1] - walk.t[0]
    assert animated.n_frames == N
    assert animated.fps == pytest.approx(1.0 / dt, rel=1e-12)  # real time
    assert animated.duration == pytest.approx(walk.t[-1] - walk.t[0], rel=1e-15)
    assert animated.highlighted == NAN_SAMPLES
    assert animated.mu == MU
    # every clip spans the whole walk (meshcat loops a clip over its own duration)
    for clip in animated.animation.clips.values():
        for track in clip.tracks.values():
            assert track.frames[0] == pytest.approx(0.0, abs=1e-12)
            assert track.frames[-1] == pytest.approx(N - 1, rel=1e-12)


def test_robot_keyframes_follow_kinematics(animated, walk, collie2):
    clips = _clips(animated)
    N = walk.n_samples
    path = "robot/links/FR_knee_pitch"
    jid = collie2.model.getJointId("FR_knee_pitch")
    pos = _track(clips, path, "position", N)
    quat = _track(clips, path, "quaternion", N)
    for i in range(N):
        M = _kinematics(collie2, walk.q[i]).oMi[jid]
        np.testing.assert_allclose(pos[i], M.translation, rtol=0, atol=1e-12)
        qt = pin.Quaternion(np.array(quat[i]))  # [x, y, z, w]: three.js and Eigen agree
        np.testing.assert_allclose(qt.toRotationMatrix(), M.rotation, rtol=0, atol=1e-12)
    bad = np.zeros(N, dtype=bool)
    bad[list(NAN_SAMPLES)] = True
    for link in ("robot/links/base", path):
        assert _track(clips, f"{link}/alert", "visible", N) == bad.tolist()
        assert _track(clips, f"{link}/ok", "visible", N) == (~bad).tolist()


def test_force_arrows_cones_support_com(animated, walk, collie2):
    clips = _clips(animated)
    N, legs = walk.n_samples, collie2.legs
    level = viz.margin_level(walk.wrench, MU)
    for k, leg in enumerate(legs):
        shown = _track(clips, f"forces/{leg}", "visible", N)
        scale = _track(clips, f"forces/{leg}/shaft", "scale", N)
        quat = _track(clips, f"forces/{leg}", "quaternion", N)
        pos = _track(clips, f"forces/{leg}", "position", N)
        cone_on = _track(clips, f"cones/{leg}", "visible", N)
        cone_pos = _track(clips, f"cones/{leg}", "position", N)
        bins = np.array(
            [_track(clips, f"forces/{leg}/shaft/c{c}", "visible", N) for c in range(4)]
        ).T
        for i in range(N):
            foot = _kinematics(collie2, walk.q[i]).oMf[collie2.foot_frame_ids[k]].translation
            np.testing.assert_allclose(pos[i], foot, rtol=0, atol=1e-12)
            np.testing.assert_allclose(cone_pos[i], foot, rtol=0, atol=1e-12)
            assert cone_on[i] == bool(walk.contact[i, k])
            f = walk.wrench[i, k, :3]
            expect = bool(walk.contact[i, k]) and i not in NAN_SAMPLES
            assert shown[i] == expect
            if expect:
                assert scale[i][2] == pytest.approx(0.004 * np.linalg.norm(f), rel=1e-12)
                R = pin.Quaternion(np.array(quat[i])).toRotationMatrix()
                np.testing.assert_allclose(R[:, 2], f / np.linalg.norm(f), rtol=0, atol=1e-12)
                # exactly one colour shown, the margin's
                assert bins[i].tolist() == [c == level[i, k] for c in range(4)]
    # trot: two diagonal stance feet -> one support line, between those feet, on the floor
    pairs = [(a, b) for a in range(4) for b in range(a + 1, 4)]
    on = np.array([_track(clips, f"support/{legs[a]}-{legs[b]}", "visible", N) for a, b in pairs]).T
    for i in range(N):
        stance = tuple(np.flatnonzero(walk.contact[i]))
        assert len(stance) == 2
        assert on[i].tolist() == [p == stance for p in pairs]
        a, b = stance
        data = _kinematics(collie2, walk.q[i])
        d = (
            data.oMf[collie2.foot_frame_ids[a]].translation
            - data.oMf[collie2.foot_frame_ids[b]].translation
        )
        seg = _track(clips, f"support/{legs[a]}-{legs[b]}", "scale", N)[i][2]
        assert seg == pytest.approx(np.hypot(d[0], d[1]), rel=1e-12)
    com = _track(clips, "com", "position", N)
    for i in range(N):
        c = pin.centerOfMass(collie2.model, collie2.model.createData(), walk.q[i])
        np.testing.assert_allclose(com[i][:2], c[:2], rtol=0, atol=1e-12)
        assert com[i][2] == pytest.approx(animated.floor_height + 0.003, abs=1e-15)
    assert abs(animated.floor_height) < 1e-9  # the planner's floor is z = 0


def test_animation_rejects_bad_input(viewer, collie2, collie2_ff, walk):
    N = walk.n_samples
    with pytest.raises(InvalidInput, match="nq"):
        viz.animate_trajectory(viewer, collie2_ff, walk)
    with pytest.raises(InvalidInput, match="highlight"):
        viz.animate_trajectory(viewer, collie2, walk, highlight=np.zeros(N - 1, dtype=bool))
    with pytest.raises(InvalidInput, match="highlight"):
        viz.animate_trajectory(viewer, collie2, walk, highlight=np.zeros(N))
    with pytest.raises(InvalidInput, match="mu"):
        viz.animate_trajectory(viewer, collie2, walk, mu=0.0)
    with pytest.raises(InvalidInput, match="force_scale"):
        viz.animate_trajectory(viewer, collie2, walk, force_scale=-1.0)
    with pytest.raises(InvalidInput, match="repetitions"):
        viz.animate_trajectory(viewer, collie2, walk, repetitions=0)
    # every trajectory has a μ (TrajectoryMeta requires it); the legs must be the robot's
    swapped = dataclasses.replace(walk.meta, legs=tuple(reversed(walk.meta.legs)))
    with pytest.raises(InvalidInput, match="differ from the robot"):
        viz.animate_trajectory(viewer, collie2, dataclasses.replace(walk, meta=swapped))
    with pytest.raises(InvalidInput, match="path"):
        viz.export_html(viewer, "scene.txt")
    with pytest.raises(InvalidInput, match="target"):
        viz.set_camera(viewer, [0.0, np.nan, 0.0])


# ---------------------------------------------------------------------------------------- pages
@pytest.fixture(scope="module")
def pages(tmp_path_factory, viewer, collie2, walk):
    """Standalone pages: the walk at sample 0, the same highlighted red, an empty scene."""
    out = tmp_path_factory.mktemp("pages")
    visual = viz.load_robot(viewer, collie2)
    anim = viz.animate_trajectory(viewer, visual, walk, play=False)
    walk_page = viz.export_html(viewer, out / "walk.html")
    first = np.zeros(walk.n_samples, dtype=bool)
    first[0] = True
    viz.animate_trajectory(viewer, visual, walk, play=False, highlight=first)
    red_page = viz.export_html(viewer, out / "sub" / "walk_red.html")
    for path in ("robot", "forces", "cones", "support", "com"):
        viewer[path].delete()
    import meshcat.animation

    viewer.set_animation(meshcat.animation.Animation(), play=False)
    empty_page = viz.export_html(viewer, out / "empty.html")  # same camera, nothing drawn
    return {"walk": walk_page, "red": red_page, "empty": empty_page, "anim": anim, "dir": out}


def test_export_html_is_standalone(pages):
    html = pages["walk"].read_text(encoding="utf-8")
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "new MeshCat.Viewer" in html  # the viewer's JavaScript is inlined
    low = html.lower()
    assert "<script src" not in low and "<link" not in low  # nothing loaded from elsewhere
    # the robot, overlays and keyframes are in the page (the empty scene has the same viewer code)
    assert pages["walk"].stat().st_size > pages["empty"].stat().st_size + 100_000


def test_browser_draws_robot(pages):
    import browser_check as bc

    chromium = bc.chromium_or_skip()
    d = pages["dir"]
    shots = bc.screenshots(
        {pages[k]: d / f"{k}.png" for k in ("walk", "red", "empty")}, chromium=chromium
    )
    walk, red, empty = (shots[pages[k]] for k in ("walk", "red", "empty"))
    H, W, _ = walk.shape
    # 1. the robot is drawn: many pixels differ from the empty scene with the same camera, and
    #    they sit around the image centre (the camera aims at the walk's centre of mass)
    changed = bc.changed_pixels(walk, empty)
    assert changed.mean() > 0.02, f"only {changed.mean():.4f} of the pixels show the robot"
    ys, xs = np.nonzero(changed)
    assert W * 0.25 < np.median(xs) < W * 0.75 and H * 0.2 < np.median(ys) < H * 0.8
    # 2. the highlight is drawn: the robot is red at a highlighted sample, not otherwise
    assert bc.red_pixels(red) > 2000 and bc.red_pixels(walk) < 500
    # ... and the red pixels are the robot's (where the walk page differs from the empty scene)
    assert np.mean(changed[bc.red_mask(red)]) > 0.9


# ---------------------------------------------------------------------------------------- framing
def _last_commands(page_html):
    """The last meshcat command per (type, path, property) of a page: what the viewer ends with."""
    import browser_check as bc

    last = {}
    for cmd in bc.page_commands(page_html):
        last[(cmd["type"], cmd.get("path"), cmd.get("property"))] = cmd
    return last


def _primitive_bounds(obj, M):
    """World AABB of a Box, Cylinder (axis z) or Sphere at placement M, from its exact extents."""
    import coal

    g, R = obj.geometry, M.rotation
    if isinstance(g, coal.Box):
        h = np.abs(R) @ np.asarray(g.halfSide)
    elif isinstance(g, coal.Cylinder):
        a = R[:, 2]
        h = g.halfLength * np.abs(a) + g.radius * np.sqrt(np.clip(1.0 - a**2, 0.0, None))
    elif isinstance(g, coal.Sphere):
        h = np.full(3, g.radius)
    else:
        raise AssertionError(f"{obj.name}: unexpected {type(g).__name__}")
    return M.translation - h, M.translation + h, getattr(g, "radius", 0.0)


def test_walk_points_hold_the_robot_geometry(collie2, walk):
    pts = viz.walk_points(collie2, walk, forces=False, cones=False)
    gm = pin.buildGeomFromUrdf(collie2.model, str(collie2.urdf_path), pin.GeometryType.VISUAL)
    gd, data = gm.createData(), collie2.model.createData()
    signs = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    boxes, lo_ex, hi_ex, r_max = [], np.full(3, np.inf), np.full(3, -np.inf), 0.0
    for q in walk.q:
        # Pinocchio's own geometry placements (not the joint placements walk_points composes)
        pin.updateGeometryPlacements(collie2.model, data, gm, gd, q)
        for k, obj in enumerate(gm.geometryObjects):
            M = gd.oMg[k]
            obj.geometry.computeLocalAABB()
            lo, hi = (
                np.asarray(obj.geometry.aabb_local.min_),
                np.asarray(obj.geometry.aabb_local.max_),
            )
            boxes.append((lo + signs * (hi - lo)) @ M.rotation.T + M.translation)
            a, b, r = _primitive_bounds(obj, M)
            lo_ex, hi_ex, r_max = np.minimum(lo_ex, a), np.maximum(hi_ex, b), max(r_max, r)
    boxes = np.concatenate(boxes)
    assert pts.shape == boxes.shape == (walk.n_samples * len(gm.geometryObjects) * 8, 3)
    # the same box corners as composing oMg with each geometry's local box (rounding only)
    np.testing.assert_allclose(pts.min(axis=0), boxes.min(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pts.max(axis=0), boxes.max(axis=0), rtol=0, atol=1e-12)
    # they hold the exact primitives, and over-reach by at most (sqrt 3 - 1) r_max (a sphere's
    # local cube turned along its diagonal; a cylinder's box over-reaches less)
    slack = (np.sqrt(3.0) - 1.0) * r_max
    assert np.all(pts.min(axis=0) <= lo_ex + 1e-12) and np.all(pts.max(axis=0) >= hi_ex - 1e-12)
    assert np.all(lo_ex - pts.min(axis=0) <= slack + 1e-12)
    assert np.all(pts.max(axis=0) - hi_ex <= slack + 1e-12)
    # the floor is z = 0: the soles' boxes reach it and nothing goes below
    assert pts[:, 2].min() == pytest.approx(lo_ex[2], abs=1e-12)


def test_walk_points_include_drawn_arrows_and_cones(animated, walk, collie2):
    """Arrow tips and cone rims, recomputed from the animation's own keyframes."""
    clips = _clips(animated)
    N = walk.n_samples
    robot_only = viz.walk_points(collie2, walk, forces=False, cones=False)
    pts = viz.walk_points(collie2, walk)
    # the robot's points are among them, bit for bit; the rest are arrows and cones
    robot_rows = {tuple(p) for p in robot_only}
    in_robot = np.array([tuple(p) in robot_rows for p in pts])
    assert in_robot.sum() == len(robot_only)
    extra = pts[~in_robot]
    expected = []
    h = 0.06  # animate_trajectory's default cone height
    for k, leg in enumerate(collie2.legs):
        shown = _track(clips, f"forces/{leg}", "visible", N)
        pos = _track(clips, f"forces/{leg}", "position", N)
        quat = _track(clips, f"forces/{leg}", "quaternion", N)
        scale = _track(clips, f"forces/{leg}/shaft", "scale", N)
        cone = _track(clips, f"cones/{leg}", "position", N)
        for i in range(N):
            if shown[i]:
                axis = pin.Quaternion(np.array(quat[i])).toRotationMatrix()[:, 2]
                expected.append(np.asarray(pos[i]) + (scale[i][2] + 0.025) * axis)
            if walk.contact[i, k]:
                for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    expected.append(np.asarray(cone[i]) + [MU * h * d[0], MU * h * d[1], h])
    expected = np.array(expected)
    assert extra.shape == expected.shape
    dist = np.linalg.norm(extra[:, None, :] - expected[None, :, :], axis=2)
    assert np.all(dist.min(axis=1) < 1e-12) and np.all(dist.min(axis=0) < 1e-12)


def _ndc(view, pts):
    """three.js' perspective projection: a camera at view.position looking at view.target, z up."""
    fwd = view.target - view.position
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = pts - view.position
    depth = rel @ fwd
    t = np.tan(view.fov / 2.0)
    return (rel @ right) / depth / (t * view.aspect), (rel @ up) / depth / t, depth


@pytest.mark.parametrize("seed", range(6))
def test_frame_camera_is_the_closest_camera_that_holds_the_points(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(200, 3)) * rng.uniform(0.05, 1.0, 3) + rng.uniform(-2.0, 2.0, 3)
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2])
    window = (-rng.uniform(0.3, 1.0), rng.uniform(0.3, 1.0), -rng.uniform(0.3, 1.0), 0.8)
    fov, aspect = rng.uniform(0.3, 1.5), rng.uniform(0.5, 2.5)
    view = viz.frame_camera(None, pts, direction=direction, fov=fov, aspect=aspect, window=window)
    x, y, depth = _ndc(view, pts)
    left, r, b, t = window
    tol = 1e-9
    assert np.all(depth > 0.05 - tol)
    assert (
        x.min() >= left - tol and x.max() <= r + tol and y.min() >= b - tol and y.max() <= t + tol
    )
    # tight: the points touch both edges of one pair
    x_tight = abs(x.min() - left) < tol and abs(x.max() - r) < tol
    y_tight = abs(y.min() - b) < tol and abs(y.max() - t) < tol
    assert x_tight or y_tight
    # closest: one millimetre nearer along the view and a point leaves the window
    step = 1e-3 * (view.target - view.position) / np.linalg.norm(view.offset)
    nearer = dataclasses.replace(view, target=view.target + step)
    nearer = dataclasses.replace(nearer, offset=view.position - nearer.target + step)
    x2, y2, _ = _ndc(nearer, pts)
    assert x2.min() < left or x2.max() > r or y2.min() < b or y2.max() > t
    # the camera looks along -direction; the target is on its axis at the box centre's depth
    np.testing.assert_allclose(
        view.offset / np.linalg.norm(view.offset),
        direction / np.linalg.norm(direction),
        rtol=0,
        atol=1e-12,
    )
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    fwd = -view.offset / np.linalg.norm(view.offset)
    assert (centre - view.target) @ fwd == pytest.approx(0.0, abs=1e-9)


def test_frame_camera_keeps_near_distance_and_sets_meshcat(viewer):
    # a 1 mm cloud: the fit would put the camera closer than `near`; it stops at `near`
    pts = np.array([[0.0, 0.0, 0.0], [1e-3, 1e-3, 1e-3]])
    view = viz.frame_camera(viewer, pts, near=0.2)
    _, _, depth = _ndc(view, pts)
    assert depth.min() == pytest.approx(0.2, rel=1e-12)
    last = _last_commands(viewer.static_html())
    shift = np.array(last[("set_transform", "/meshcat", None)]["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(shift[:3, 3], -view.target, rtol=0, atol=1e-15)
    for node in ("/Grid", "/Axes"):
        assert last[("set_transform", node, None)]["matrix"] == list(shift.T.ravel())
    cam = np.array(last[("set_transform", "/Cameras/default", None)]["matrix"])
    np.testing.assert_array_equal(cam, np.eye(4).ravel())
    cam_path = "/Cameras/default/rotated/<object>"
    o = view.offset
    assert last[("set_property", cam_path, "position")]["value"] == pytest.approx(
        [o[0], o[2], -o[1]], abs=1e-15
    )
    assert last[("set_property", cam_path, "fov")]["value"] == pytest.approx(35.0, rel=1e-12)


def test_frame_camera_and_plain_scene_reject_bad_input(viewer):
    pts = np.zeros((2, 3))
    pts[1] = 1.0
    with pytest.raises(InvalidInput, match="points"):
        viz.frame_camera(None, np.zeros((0, 3)))
    with pytest.raises(InvalidInput, match="points"):
        viz.frame_camera(None, [[0.0, np.inf, 0.0]])
    with pytest.raises(InvalidInput, match="vertical"):
        viz.frame_camera(None, pts, direction=(0.0, 0.0, 1.0))
    with pytest.raises(InvalidInput, match="direction"):
        viz.frame_camera(None, pts, direction=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidInput, match="fov"):
        viz.frame_camera(None, pts, fov=np.pi)
    with pytest.raises(InvalidInput, match="window"):
        viz.frame_camera(None, pts, window=(0.1, 0.9, -0.9, 0.9))
    with pytest.raises(InvalidInput, match="window"):
        viz.frame_camera(None, pts, window=(-1.0, 1.0))
    with pytest.raises(InvalidInput, match="aspect"):
        viz.frame_camera(None, pts, aspect=0.0)
    with pytest.raises(InvalidInput, match="background"):
        viz.plain_scene(viewer, background=(1.0, 0.5, 1.5))


# ---------------------------------------------------------------------------------------- talk page
@pytest.fixture(scope="module")
def walk_file(tmp_path_factory, walk):
    return walk.save(tmp_path_factory.mktemp("traj") / "walk.npz")


@pytest.fixture(scope="module")
def talk(tmp_path_factory, walk, walk_file):
    """Talk pages of the walk at sample 0: as planned (plus 3, 4 NaN), and with sample 0 NaN too."""
    import browser_check as bc

    out = tmp_path_factory.mktemp("talk")
    u, w = walk.u.copy(), walk.wrench.copy()
    u[0] = w[0] = np.nan
    red_file = dataclasses.replace(walk, u=u, wrench=w).save(out / "walk_red.npz")
    pages = {
        "talk": viz.export_walk_html(walk_file, out / "talk.html", play=False),
        "red": viz.export_walk_html(red_file, out / "sub" / "talk_red.html", play=False),
    }
    for key in ("talk", "red"):
        empty = out / f"{key}_empty.html"
        empty.write_text(bc.strip_scene(pages[key].read_text(encoding="utf-8")), encoding="utf-8")
        pages[f"{key}_empty"] = empty
    pages["dir"] = out
    return pages


def test_export_walk_html_page(talk, walk, collie2):
    import browser_check as bc

    page = talk["talk"].read_text(encoding="utf-8")
    low = page.lower()
    assert low.lstrip().startswith("<!doctype html>") and "new meshcat.viewer" in low
    assert "<script src" not in low and "<link" not in low  # standalone
    # no temporary file left beside the pages
    assert sorted(p.name for p in talk["dir"].iterdir() if p.name.startswith(".")) == []
    # the viewer's axes and grid hidden, a plain background
    last = _last_commands(page)
    assert last[("set_property", "/Axes", "visible")]["value"] is False
    assert last[("set_property", "/Grid", "visible")]["value"] is False
    top = last[("set_property", "/Background", "top_color")]["value"]
    assert top == last[("set_property", "/Background", "bottom_color")]["value"]
    assert top == pytest.approx(viz.PAGE_BACKGROUND, abs=1e-15)
    # the camera frames the walk's points in the window between the title and legend bands
    shift = np.array(last[("set_transform", "/meshcat", None)]["matrix"]).reshape(4, 4).T
    target = -shift[:3, 3]
    p = last[("set_property", "/Cameras/default/rotated/<object>", "position")]["value"]
    fov = np.deg2rad(last[("set_property", "/Cameras/default/rotated/<object>", "fov")]["value"])
    view = viz.CameraView(
        target=target, offset=np.array([p[0], -p[2], p[1]]), fov=fov, aspect=4 / 3, window=(0,) * 4
    )
    x, y, _ = _ndc(view, viz.walk_points(collie2, walk))
    top_edge, bottom_edge = 1 - 2 * viz.TITLE_BAND - 0.04, -1 + 2 * viz.LEGEND_BAND + 0.04
    tol = 1e-9
    assert x.min() >= -0.94 - tol and x.max() <= 0.94 + tol
    assert y.min() >= bottom_edge - tol and y.max() <= top_edge + tol
    assert abs(y.min() - bottom_edge) < tol and abs(y.max() - top_edge) < tol  # fills the height
    # infeasible samples still red in the keyframes (the animation is in the page)
    anim = [c for c in bc.page_commands(page) if c["type"] == "set_animation"]
    assert len(anim) == 1 and anim[0]["options"] == {"play": False, "repetitions": 10_000}
    # the title and the legend, in HTML
    n_ok = int(walk.feasible.sum())
    title = f"collie2 · trot · T = 0.8 s · S = 0.1 m · {n_ok}/{walk.n_samples} feasible"
    assert f"<title>{title}</title>" in page
    assert f'<div id="qd-title">{title}</div>' in page
    legend = page[page.index('<div id="qd-legend"') :]
    for level, color in enumerate(viz.MARGIN_COLORS):
        assert (
            f'data-margin-level="{level}"><i class="qd-sw" style="background:#{color:06x}">'
            in legend
        )
    for text in ("≤ 0 (on or outside the cone)", "0 – 0.25", "0.25 – 0.5", "&gt; 0.5"):
        assert text in legend
    assert "arrow length 40 cm per 100 N" in legend and "friction cone, μ = 0.6" in legend
    for key, color in (
        ("support", viz.SUPPORT_COLOR),
        ("com", viz.COM_COLOR),
        ("cone", viz.CONE_COLOR),
    ):
        assert re.search(
            rf'data-key="{key}"><i class="[^"]*" style="background:#{color:06x}"', legend
        )
    assert 'data-key="infeasible"><i class="qd-sw" style="background:#e60d0d"' in legend
    assert f"({len(NAN_SAMPLES)} drawn red)" in legend


def test_walk_title_and_legend_escape_text(collie2, walk):
    meta = dataclasses.replace(walk.meta, gait="<b>trot</b>")
    tr = dataclasses.replace(walk, meta=meta)
    title = viz.walk_title(collie2, tr)
    n_ok = walk.n_samples - len(NAN_SAMPLES)
    T, N = f"{walk.meta.period:g}", walk.n_samples
    assert title == f"collie2 · <b>trot</b> · T = {T} s · S = 0.1 m · {n_ok}/{N} feasible"
    frag = viz.walk_legend_html(title, mu=MU)
    assert "&lt;b&gt;trot&lt;/b&gt;" in frag and "<b>trot</b>" not in frag
    assert "(none here)" in frag
    with pytest.raises(InvalidInput, match="page"):
        viz.add_overlay("<html>no body</html>", frag)


def test_robot_for_trajectory(collie2, walk, tmp_path):
    robot = viz.robot_for_trajectory(walk)
    assert (robot.name, robot.base, robot.nq, robot.legs) == ("collie2", "paper", 25, collie2.legs)
    # an unregistered name: the URDF in the meta (relative to the repository root)
    other = dataclasses.replace(walk, meta=dataclasses.replace(walk.meta, robot="my_collie"))
    robot = viz.robot_for_trajectory(other)
    assert robot.urdf_path.resolve() == collie2.urdf_path.resolve() and robot.nq == collie2.nq
    no_file = dataclasses.replace(other.meta, urdf=str(tmp_path / "no.urdf"))
    missing = dataclasses.replace(other, meta=no_file)
    with pytest.raises(InvalidInput, match="my_collie.*not registered"):
        viz.robot_for_trajectory(missing)


def test_export_walk_html_rejects_bad_input(tmp_path, walk_file, walk, collie2_ff):
    def check(exc_info, *words):
        msg = str(exc_info.value)
        assert "\n" not in msg
        for word in words:
            assert word in msg

    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(tmp_path / "missing.npz", tmp_path / "a.html")
    check(e, "missing.npz", "no such trajectory file")
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(tmp_path, tmp_path / "a.html")
    check(e, "is a folder")
    not_npz = tmp_path / "notes.npz"
    not_npz.write_text("hello")
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(not_npz, tmp_path / "a.html")
    check(e, "not an .npz")
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(other, tmp_path / "a.html")
    check(e, "expected exactly")
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(walk_file, tmp_path)
    check(e, "is a folder", ".html")
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(walk_file, tmp_path / "walk.png")
    check(e, "end in .html")
    # a trajectory file whose name ends in .html, as output: refused, file left intact
    named = tmp_path / "walk.html"
    named.write_bytes(walk_file.read_bytes())
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(named, tmp_path / "." / "walk.html")
    check(e, "is the input trajectory")
    link = tmp_path / "link.html"
    link.hardlink_to(named)
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(named, link)
    check(e, "is the input trajectory")
    assert named.read_bytes() == walk_file.read_bytes()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InvalidInput) as e:
        viz.export_walk_html(walk_file, blocker / "a.html")
    check(e, "is a file")
    with pytest.raises(InvalidInput, match="nq"):
        viz.export_walk_html(walk_file, tmp_path / "a.html", robot=collie2_ff)
    with pytest.raises(InvalidInput, match="robot"):
        viz.export_walk_html(walk_file, tmp_path / "a.html", robot="collie2")
    with pytest.raises(InvalidInput, match="trajectory"):
        viz.export_walk_html(42, tmp_path / "a.html")
    # (a trajectory without mu cannot be built: TrajectoryMeta requires it, test_trajectory_meta)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["file", "link.html", "notes.npz", "other.npz", "walk.html"]
    )


def test_browser_talk_page(talk):
    import browser_check as bc

    chromium = bc.chromium_or_skip()
    d = talk["dir"]
    keys = ("talk", "talk_empty", "red", "red_empty")
    shots = bc.screenshots({talk[k]: d / f"{k}.png" for k in keys}, chromium=chromium)
    img, empty, red, red_empty = (shots[talk[k]] for k in keys)
    H, W, _ = img.shape
    bg = np.round(255 * np.array(viz.PAGE_BACKGROUND)).astype(int)
    # 1. a plain background: without the scene, every pixel of the 3-D view between the title
    #    and the legend (and left of meshcat's control button) is the background colour; no
    #    axes, no grid
    rows = slice(int(0.1 * H), int((1 - viz.LEGEND_BAND - 0.02) * H))
    view = empty[rows].astype(int)
    assert np.abs(view - bg).max() <= 2, np.abs(view - bg).max()
    # 2. framing: the robot covers a large part of the view. Measured the same way (pixels that
    #    differ from the page without its scene) on this walk at sample 0, the page that
    #    animate_trajectory + export_html made before export_walk_html existed covered 0.036 of
    #    the view; export_walk_html's covers 0.154
    changed = bc.changed_pixels(img, empty)
    assert changed.mean() > 0.12, f"the robot covers only {changed.mean():.4f} of the view"
    ys, xs = np.nonzero(changed)
    # ... all inside the framing window (NDC x ±0.94, y between the bands), to 2 pixels
    assert xs.min() >= 0.03 * W - 2 and xs.max() <= 0.97 * W + 2
    assert ys.min() >= (viz.TITLE_BAND + 0.02) * H - 2
    assert ys.max() <= (1 - viz.LEGEND_BAND - 0.02) * H + 2
    # 3. the infeasible highlight: the robot is red at an infeasible sample, not otherwise
    red_changed = bc.changed_pixels(red, red_empty)
    assert bc.red_pixels(red) > 10_000 and np.mean(red_changed[bc.red_mask(red)]) > 0.9
    view_rows = slice(int(0.1 * H), int((1 - viz.LEGEND_BAND) * H))
    assert bc.red_pixels(img[view_rows]) < 500
    # 4. the legend is drawn: each margin colour's swatch is in the legend band
    band = img[int((1 - viz.LEGEND_BAND) * H) :].astype(int)
    for color in viz.MARGIN_COLORS:
        rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255])
        assert np.sum(np.all(np.abs(band - rgb) <= 3, axis=-1)) >= 30, f"no #{color:06x} swatch"


def test_browser_talk_page_dom(talk):
    """The legend and title are in the DOM that Chromium built, beside meshcat's canvas."""
    import browser_check as bc

    chromium = bc.chromium_or_skip()
    dom = bc.dump_dom(talk["talk"], chromium=chromium)
    assert "<canvas" in dom  # the viewer ran
    legend = re.search(r'<div id="qd-legend"[^>]*>(.*?)</div>', dom, re.S)
    assert legend is not None
    assert len(re.findall(r"data-margin-level=", legend.group(1))) == len(viz.MARGIN_COLORS)
    for key in ("cone", "support", "com", "infeasible", "arrow"):
        assert f'data-key="{key}"' in legend.group(1)
    assert re.search(r'<div id="qd-title">collie2 · trot · T = 0.8 s · S = 0.1 m · ', dom)


def test_cli_viz_writes_the_page_and_refuses_bad_output(walk, tmp_path, capsys):
    from quadruped_dyn.cli import main

    path = walk.save(tmp_path / "walk.npz")
    assert main(["viz", str(path), "--out", str(tmp_path / "walk.html")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'walk.html'}"
    page = (tmp_path / "walk.html").read_text()
    assert "<html" in page.lower() and "feasible" in page
    assert main(["viz", str(path), "--out", str(path)]) == 2  # never the input
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadruped-dyn viz: error: ")
    assert main(["viz", str(tmp_path / "missing.npz")]) == 2

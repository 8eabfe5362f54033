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

    chromium = bc.find_chromium()
    if chromium is None:
        pytest.skip("no Chromium executable found (apt-get install -y chromium); CI installs it")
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

"""Attacks on the files, resources and journals the project reads and writes (docs/limits.md).

Classes: URDF structure and size, mesh paths, trajectory ``.npz`` structure and size, output
paths (including a full disk and overwriting an input in place), sweep journal corruption. Each
attack must end in the expected result or one clear project error: never a traceback, a hang, a
crash, a silent wrong result, lost data, or bytes read from outside the robot's folders.

Attacks that crashed or exhausted memory before the limits existed (a 50 000-link chain, a
50 000-link star, a 1000-joint leg, a decompression bomb) run in a child process with an address
space limit and a timeout, so that a regression fails the test instead of the test run. The fuzz
tests use hypothesis, seeded, with no example database written.
"""

from __future__ import annotations

import base64
import dataclasses
import errno
import hashlib
import io
import json
import math
import os
import resource
import shutil
import struct
import subprocess
import sys
import textwrap
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadruped_dyn import fileio
from quadruped_dyn.analysis.sweep import (
    MAX_RECORD_BYTES,
    RESULTS_FILE,
    SORTED_FILE,
    load_results,
    record_check,
    run_sweep,
    scan_journal,
)
from quadruped_dyn.cli.main import main
from quadruped_dyn.exceptions import (
    InvalidInput,
    InvalidURDF,
    QuadrupedDynError,
    QuadrupedDynWarning,
    WriteFailed,
)
from quadruped_dyn.robot import Robot, repository_root
from quadruped_dyn.trajectory import (
    MAX_META_CHARS,
    MAX_META_DEPTH,
    MAX_TRAJECTORY_ARRAY_BYTES,
    TRAJECTORY_KEYS,
    Trajectory,
)
from quadruped_dyn.trajectory_meta import TrajectoryMeta
from quadruped_dyn.urdf_io import (
    MAX_MESH_BYTES,
    MAX_URDF_DEPTH,
    MAX_URDF_DOF,
    MAX_URDF_ELEMENTS,
    MAX_URDF_JOINTS,
    MAX_URDF_LINKS,
    MAX_XML_DEPTH,
    mesh_references,
    read_urdf,
    resolve_resource,
)

FUZZ = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,  # seeded: the same cases every run
    database=None,  # nothing written to the tree
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
MARK = b"SECRET-MARKER-9f3a7c21-must-not-leak"
INSIDE_MARK = b"INSIDE-MARKER-5b1e-drawn-on-purpose"
INERTIAL = (
    '<inertial><mass value="1"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)


# ------------------------------------------------------------------------------------ helpers
def run_bounded(code: str, *, timeout: float = 90, memory: int = 3 * 2**30):
    """Run Python code in a child process limited to ``memory`` bytes of address space."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    env = {**os.environ, "PYTHONPATH": f"{repository_root()}{os.pathsep}" + os.environ.get(
        "PYTHONPATH", ""
    )}  # fmt: skip
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=limit,
        env=env,
    )


def ascii_stl(marker: bytes) -> bytes:
    """A valid one-triangle ASCII STL whose solid name is ``marker``."""
    return (
        b"solid " + marker + b"\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
        b"   vertex 0.1 0 0\n   vertex 0 0.1 0\n  endloop\n endfacet\nendsolid " + marker + b"\n"
    )


def binary_stl_tetrahedron() -> bytes:
    P = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    tris = b"".join(struct.pack("<12fH", 0, 0, 0, *P[a], *P[b], *P[c], 0) for a, b, c in faces)
    return bytes(80) + struct.pack("<I", len(faces)) + tris


def leaks(blob: bytes, secret: bytes) -> bool:
    """Whether ``secret`` is in ``blob``, raw or base64-encoded at any of the 3 alignments."""
    if secret in blob:
        return True
    return any(base64.b64encode(b"\0" * k + secret)[4:-4] in blob for k in range(3))


def tiny_urdf(visual_mesh: str | None = None, collision_mesh: str | None = None) -> str:
    """A base and one foot on a revolute joint; optional mesh references on the base."""
    vis = f'<visual><geometry><mesh filename="{visual_mesh}"/></geometry></visual>'
    col = f'<collision><geometry><mesh filename="{collision_mesh}"/></geometry></collision>'
    box = '<geometry><box size="0.1 0.1 0.02"/></geometry>'
    return (
        f'<robot name="r"><link name="base">{INERTIAL}{vis if visual_mesh else ""}'
        f"{col if collision_mesh else ''}</link>"
        '<joint name="j1" type="revolute"><parent link="base"/><child link="foot"/>'
        '<origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/>'
        '<limit effort="10" velocity="10" lower="-1" upper="1"/></joint>'
        f'<link name="foot">{INERTIAL}<visual>{box}</visual><collision>{box}</collision></link>'
        "</robot>"
    )


def tiny_robot(path: Path, package_dirs=()) -> Robot:
    return Robot.from_urdf(path, legs={"L": "foot"}, base="fixed", package_dirs=package_dirs)


def tree_urdf(parents: list[int], *, joint_type: str = "continuous") -> str:
    """Link i + 1 hangs from link parents[i] (link 0 is the root)."""
    parts = ['<robot name="t"><link name="l0"/>']
    for i, p in enumerate(parents, start=1):
        parts.append(
            f'<link name="l{i}"/><joint name="j{i}" type="{joint_type}"><parent link="l{p}"/>'
            f'<child link="l{i}"/><axis xyz="0 1 0"/></joint>'
        )
    parts.append("</robot>")
    return "".join(parts)


def chain(n: int) -> list[int]:
    return list(range(n))


# ------------------------------------------------------------------------- URDF structure, size
@pytest.mark.parametrize(
    ("what", "parents", "legs", "limit"),
    [
        ("50 000-link chain (Pinocchio's parser segfaulted)", chain(50_000), {"L": "l50000"},
         "limit of 257 links"),
        ("50 000-link star (hung)", [0] * 50_000, {"L": "l1"}, "limit of 257 links"),
    ],
)  # fmt: skip
def test_huge_trees_are_refused_before_pinocchio(tmp_path, what, parents, legs, limit):
    path = tmp_path / "huge.urdf"
    path.write_text(tree_urdf(parents))
    assert path.stat().st_size < 8 * 2**20  # under the file-size cap: the tree limits act
    res = run_bounded(
        f"""
        from quadruped_dyn.exceptions import InvalidURDF
        from quadruped_dyn.robot import Robot
        try:
            Robot.from_urdf({str(path)!r}, legs={legs!r}, base="fixed")
        except InvalidURDF as exc:
            print("REFUSED", exc)
        """
    )
    assert res.returncode == 0, f"{what}: {res.returncode} {res.stderr[-500:]}"
    assert "REFUSED" in res.stdout and limit in res.stdout, res.stdout


def test_thousand_joint_leg_is_refused_within_bounded_memory(tmp_path):
    """Pinocchio's Data holds nv³ tensors: 1000 joints took > 3.5 GB; the DoF limit stops it."""
    parts = ['<robot name="leg"><link name="l0">' + INERTIAL + "</link>"]
    for i in range(1, 1001):
        parts.append(
            f'<link name="l{i}">{INERTIAL}</link><joint name="j{i}" type="revolute">'
            f'<parent link="l{i - 1}"/><child link="l{i}"/><origin xyz="0 0 -0.01"/>'
            '<axis xyz="0 1 0"/><limit effort="10" velocity="10" lower="-1" upper="1"/></joint>'
        )
    path = tmp_path / "leg.urdf"
    path.write_text("".join(parts) + "</robot>")
    res = run_bounded(
        f"""
        from quadruped_dyn.exceptions import InvalidURDF
        from quadruped_dyn.robot import Robot
        try:
            Robot.from_urdf({str(path)!r}, legs={{"L": "l1000"}}, base="free_flyer")
        except InvalidURDF as exc:
            print("REFUSED", exc)
        """,
        memory=2 * 2**30,
    )
    assert res.returncode == 0, res.stderr[-500:]
    named = (f"limit of {MAX_URDF_JOINTS} joints", f"limit of {MAX_URDF_LINKS} links")
    assert "REFUSED" in res.stdout and any(n in res.stdout for n in named), res.stdout


@pytest.mark.parametrize(
    ("limit_name", "ok", "bad", "message"),
    [
        ("depth", chain(MAX_URDF_DEPTH), chain(MAX_URDF_DEPTH + 1), f"limit of {MAX_URDF_DEPTH}"),
        ("dof", [0] * MAX_URDF_DOF, [0] * (MAX_URDF_DOF + 1), "degrees of freedom"),
    ],
)
def test_tree_limits_hold_at_their_boundary(tmp_path, limit_name, ok, bad, message):
    good = tmp_path / "ok.urdf"
    good.write_text(tree_urdf(ok))
    assert read_urdf(good).robot_name == "t"  # exactly at the limit: accepted
    worse = tmp_path / "bad.urdf"
    worse.write_text(tree_urdf(bad))
    with pytest.raises(InvalidURDF, match=message):
        read_urdf(worse)


def test_fixed_joints_count_as_joints_not_dof(tmp_path):
    path = tmp_path / "fixed.urdf"
    path.write_text(tree_urdf([0] * MAX_URDF_JOINTS, joint_type="fixed"))
    read_urdf(path)  # 256 fixed joints, no DoF: accepted
    path.write_text(tree_urdf([0] * (MAX_URDF_JOINTS + 1), joint_type="fixed"))
    with pytest.raises(InvalidURDF, match=f"limit of ({MAX_URDF_JOINTS} joints|{MAX_URDF_LINKS})"):
        read_urdf(path)


def test_xml_nesting_and_element_count(tmp_path):
    path = tmp_path / "deep.urdf"
    deep = "<a>" * 200_000 + "</a>" * 200_000
    path.write_text(tiny_urdf().replace("</robot>", f"<gazebo>{deep}</gazebo></robot>"))
    with pytest.raises(InvalidURDF, match=f"deeper than the limit of {MAX_XML_DEPTH}"):
        read_urdf(path)
    wide = "<a/>" * (MAX_URDF_ELEMENTS + 1)
    path.write_text(tiny_urdf().replace("</robot>", f"<gazebo>{wide}</gazebo></robot>"))
    with pytest.raises(InvalidURDF, match=f"limit of {MAX_URDF_ELEMENTS} XML elements"):
        read_urdf(path)


@pytest.mark.parametrize(
    ("what", "extra", "message"),
    [
        ("loop", '<joint name="j2" type="revolute"><parent link="foot"/><child link="base"/>'
         '<axis xyz="1 0 0"/><limit effort="1" velocity="1"/></joint>', "one tree"),
        ("missing link", '<joint name="j2" type="fixed"><parent link="foot"/>'
         '<child link="nowhere"/></joint>', "'nowhere' is not a <link>"),
        ("two roots", '<link name="other"/>', "root links: \\['base', 'other'\\]"),
        ("two parents", '<link name="x"/><joint name="j2" type="fixed"><parent link="base"/>'
         '<child link="x"/></joint><joint name="j3" type="fixed"><parent link="foot"/>'
         '<child link="x"/></joint>', "child of two joints"),
        ("duplicate link", '<link name="foot"/>', "used twice"),
    ],
)  # fmt: skip
def test_graphs_that_are_not_one_tree(tmp_path, what, extra, message):
    path = tmp_path / "g.urdf"
    path.write_text(tiny_urdf().replace("</robot>", extra + "</robot>"))
    with pytest.raises(InvalidURDF, match=message):
        tiny_robot(path)


def test_unusable_urdf_paths(tmp_path):
    with pytest.raises(InvalidURDF, match="unusable path"):
        read_urdf(tmp_path / ("x" * 300 + ".urdf"))
    (tmp_path / "zero.urdf").symlink_to("/dev/zero")
    with pytest.raises(InvalidURDF, match="not a regular file"):
        read_urdf(tmp_path / "zero.urdf")
    os.mkfifo(tmp_path / "fifo.urdf")
    with pytest.raises(InvalidURDF, match="not a regular file"):
        read_urdf(tmp_path / "fifo.urdf")


@FUZZ
@given(data=st.data())
def test_fuzzed_urdf_gives_a_robot_or_a_project_error(tmp_path_factory, data):
    """Random byte edits of a valid URDF: a robot or a project error, never anything else."""
    text = bytearray(tiny_urdf().encode())
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(text) - 1))
        op = data.draw(st.sampled_from(["flip", "delete", "insert"]))
        byte = data.draw(st.sampled_from(list(b'<>/"= \x00\xff&;!-?axyz019.e')))
        if op == "flip":
            text[at] = byte
        elif op == "delete":
            del text[at]
        else:
            text.insert(at, byte)
    path = tmp_path_factory.mktemp("fuzz") / "r.urdf"
    path.write_bytes(bytes(text))
    try:
        robot = tiny_robot(path)
    except QuadrupedDynError:
        return
    assert robot.nv >= 1 and np.all(np.isfinite(robot.torque_limits))


# ------------------------------------------------------------------------------------ mesh paths
@pytest.fixture()
def tree(tmp_path):
    """A URDF folder, a package folder and secrets outside both, with links in and out."""
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret.stl").write_bytes(ascii_stl(MARK))
    udir = tmp_path / "robot" / "urdf"
    (udir / "meshes").mkdir(parents=True)
    (udir / "meshes" / "a.stl").write_bytes(ascii_stl(INSIDE_MARK))
    (udir / "meshes" / "out_link.stl").symlink_to(tmp_path / "outside" / "secret.stl")
    (udir / "meshes" / "in_link.stl").symlink_to("a.stl")
    (udir / "meshes" / "loop.stl").symlink_to("loop.stl")
    pkg = tmp_path / "share" / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "m.stl").write_bytes(ascii_stl(INSIDE_MARK))
    (pkg / "esc").symlink_to(tmp_path / "outside", target_is_directory=True)
    return {"tmp": tmp_path, "urdf_dir": udir, "share": tmp_path / "share", "pkg": pkg}


_PARTS = ["..", ".", "meshes", "a.stl", "out_link.stl", "in_link.stl", "loop.stl", "m.stl",
          "esc", "secret.stl", "outside", "pkg", "urdf", "robot", "", "%2e%2e", "~"]  # fmt: skip
_PREFIXES = ["", "/", "./", "package://", "package://pkg/", "package://../", "file://",
             "file:///", "http://host/", "PACKAGE://pkg/", "\\", "C:/"]  # fmt: skip


@FUZZ
@given(prefix=st.sampled_from(_PREFIXES), parts=st.lists(st.sampled_from(_PARTS), max_size=6))
def test_mesh_references_resolve_only_inside_their_roots(tree, prefix, parts):
    uri = prefix + "/".join(parts)
    roots = {tree["urdf_dir"].resolve(), tree["pkg"].resolve()}
    secret = (tree["tmp"] / "outside" / "secret.stl").resolve()
    try:
        path, root = resolve_resource(
            uri, urdf_dir=tree["urdf_dir"], package_dirs=[tree["share"]], where="mesh"
        )
    except InvalidURDF as exc:
        assert "mesh" in str(exc)
        return
    if path is None:
        return
    assert root in roots and (path == root or root in path.parents), (uri, path)
    assert path != secret and (tree["tmp"] / "outside").resolve() not in path.parents


def test_mesh_rule_cases(tree):
    def res(uri):
        return resolve_resource(uri, urdf_dir=tree["urdf_dir"], package_dirs=[tree["share"]])

    assert res("meshes/a.stl")[0] == (tree["urdf_dir"] / "meshes" / "a.stl").resolve()
    assert res("meshes/in_link.stl")[0] == (tree["urdf_dir"] / "meshes" / "a.stl").resolve()
    assert res("package://pkg/m.stl")[0] == (tree["pkg"] / "m.stl").resolve()
    assert res("meshes/none.stl")[0] is None  # missing, but allowed: dynamics need no mesh
    assert res("package://unknown/m.stl")[0] is None
    for uri, message in [
        ("/etc/passwd", "absolute path"),
        (str(tree["tmp"] / "outside" / "secret.stl"), "absolute path"),
        ("../../outside/secret.stl", "leads outside"),
        ("meshes/out_link.stl", "leads outside"),
        ("package://pkg/../../outside/secret.stl", "climbs out of package"),
        ("package://pkg/esc/secret.stl", "climbs out of package"),
        ("package://../outside/secret.stl", "is not package://NAME/PATH"),
        ("file:///etc/passwd", "only package://"),
        ("http://example.org/a.stl", "only package://"),
        ("meshes/loop.stl", "unusable path"),
        ("meshes/a.stl\x00.png", "control characters"),
        ("meshes", "not a regular file"),
    ]:
        with pytest.raises(InvalidURDF, match=message):
            res(uri)


def test_mesh_size_limit(tree):
    big = tree["urdf_dir"] / "meshes" / "big.stl"
    with big.open("wb") as fh:
        fh.truncate(MAX_MESH_BYTES + 1)  # sparse: no disk used
    with pytest.raises(InvalidURDF, match=f"more than the limit of {MAX_MESH_BYTES}"):
        resolve_resource("meshes/big.stl", urdf_dir=tree["urdf_dir"])


def test_robot_refuses_a_urdf_with_meshes_outside(tree):
    path = tree["urdf_dir"] / "r.urdf"
    for uri in ("/etc/passwd", "../../outside/secret.stl", "meshes/out_link.stl"):
        path.write_text(tiny_urdf(visual_mesh=uri))
        with pytest.raises(InvalidURDF, match="visual mesh of link 'base'"):
            tiny_robot(path)
        path.write_text(tiny_urdf(collision_mesh=uri))
        with pytest.raises(InvalidURDF, match="collision mesh of link 'base'"):
            tiny_robot(path)


@pytest.fixture(scope="module")
def viewer():
    from quadruped_dyn import viz

    with viz.local_viewer() as vis:
        yield vis


def _page(viewer, robot, path: Path) -> bytes:
    from quadruped_dyn import viz

    viewer["robot"].delete()
    viz.load_robot(viewer, robot)
    return viz.export_html(viewer, path).read_bytes()


def test_viewer_embeds_inside_meshes_and_nothing_from_outside(tree, viewer):
    path = tree["urdf_dir"] / "r.urdf"
    path.write_text(tiny_urdf(visual_mesh="meshes/a.stl"))
    robot = tiny_robot(path)
    page = _page(viewer, robot, tree["tmp"] / "inside.html")
    assert leaks(page, INSIDE_MARK)  # positive control: the detector sees an embedded mesh
    assert not leaks(page, MARK)
    # the file changes after the robot was built (the rule is applied again when loading)
    from quadruped_dyn import viz

    for uri in ("/etc/passwd", "../../outside/secret.stl", "meshes/out_link.stl"):
        path.write_text(tiny_urdf(visual_mesh=uri))
        with pytest.raises(InvalidURDF, match="refused|leads outside"):
            viz.load_robot(viewer, robot)
    page = viz.export_html(viewer, tree["tmp"] / "after.html").read_bytes()
    assert not leaks(page, MARK) and not leaks(page, b"root:x:0:0")


def test_viewer_refuses_outside_textures_and_materials(tree, viewer):
    from quadruped_dyn import viz

    udir = tree["urdf_dir"]
    secret_png = tree["tmp"] / "outside" / "secret.png"
    secret_png.write_bytes(MARK * 4)
    dae = (
        '<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" '
        'version="1.4.1"><library_images><image id="i"><init_from>IMAGE</init_from></image>'
        "</library_images></COLLADA>"
    )
    obj = "mtllib MTL\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n"
    cases = [
        ("m.dae", dae.replace("IMAGE", str(secret_png))),
        ("m.dae", dae.replace("IMAGE", "../../../outside/secret.png")),
        ("m.obj", obj.replace("MTL", str(tree["tmp"] / "outside" / "secret.mtl"))),
    ]
    path = udir / "r.urdf"
    for name, text in cases:
        (udir / "meshes" / name).write_text(text)
        path.write_text(tiny_urdf(visual_mesh=f"meshes/{name}"))
        robot = tiny_robot(path)  # the URDF itself obeys the rule
        with pytest.raises(InvalidURDF, match="referenced file"):
            viz.load_robot(viewer, robot)


def test_viewer_drops_a_missing_mesh_with_a_warning(tree, viewer):
    path = tree["urdf_dir"] / "r.urdf"
    path.write_text(tiny_urdf(visual_mesh="meshes/none.stl"))
    robot = tiny_robot(path)
    from quadruped_dyn import viz

    with pytest.warns(QuadrupedDynWarning, match="1 visual mesh file.*not found.*none.stl"):
        visual = viz.load_robot(viewer, robot)
    assert visual.visual_model.ngeoms == 1  # the foot's box; the base's mesh is dropped


def test_mujoco_opens_only_resolved_collision_meshes(tree, monkeypatch):
    from quadruped_dyn.mujoco_sim import build_mujoco_model

    udir = tree["urdf_dir"]
    (udir / "meshes" / "tet.stl").write_bytes(binary_stl_tetrahedron())
    path = udir / "r.urdf"
    path.write_text(tiny_urdf(collision_mesh="meshes/tet.stl"))
    robot = tiny_robot(path)
    monkeypatch.chdir("/")  # relative meshes resolve at the URDF, not the working folder
    assert build_mujoco_model(robot, base="fixed").model.nmesh == 1
    (tree["tmp"] / "outside" / "tet.stl").write_bytes(binary_stl_tetrahedron())
    for uri in (str(tree["tmp"] / "outside" / "tet.stl"), "../../outside/tet.stl"):
        path.write_text(tiny_urdf(collision_mesh=uri))  # changed after the robot was built
        with pytest.raises(InvalidURDF, match="collision mesh of link 'base'"):
            build_mujoco_model(robot, base="fixed")
    path.write_text(tiny_urdf(collision_mesh="meshes/none.stl"))
    with pytest.raises(InvalidURDF, match="not found"):
        build_mujoco_model(robot, base="fixed")
    path.write_text('<!DOCTYPE r [<!ENTITY a "b">]>' + tiny_urdf())
    with pytest.raises(InvalidURDF, match="DTD"):
        build_mujoco_model(robot, base="fixed")


def test_registered_robots_meshes_obey_the_rule():
    from quadruped_dyn.registry import ROBOTS

    for name, spec in ROBOTS.items():
        refs = mesh_references(read_urdf(spec.urdf()), spec.package_dirs())
        assert all(r.path is not None for r in refs), name  # every mesh found in its package


# --------------------------------------------------------------------------- trajectory files
def _trajectory(N: int = 6) -> Trajectory:
    rng = np.random.default_rng(1)
    return Trajectory(
        t=np.arange(N) * 0.01,
        q=rng.normal(size=(N, 7)),
        v=rng.normal(size=(N, 6)),
        a=rng.normal(size=(N, 6)),
        u=rng.normal(size=(N, 2)),
        wrench=rng.normal(size=(N, 2, 6)),
        contact=rng.random((N, 2)) > 0.5,
        meta=TrajectoryMeta(
            urdf="r.urdf", base="free_flyer", contact_model="point", legs=("A", "B"),
            foot_frames=("a_foot", "b_foot"), actuated_joints=("j1", "j2"), mu=0.6,
            friction_facets=4, sole=None, coriolis=True, objective="torque", weights=(1.0, 1.0),
            gait="trot", period=0.8, stride=0.1, duty_factor=0.5, solver="proxsuite",
        ),
    )  # fmt: skip


def _with_extra(tr: Trajectory, **extra: object) -> Trajectory:
    """The trajectory with unknown meta keys (kept in ``TrajectoryMeta.extra``)."""
    return dataclasses.replace(tr, meta=dataclasses.replace(tr.meta, extra=extra))


def _arrays(tr: Trajectory) -> dict:
    out = {k: getattr(tr, k) for k in TRAJECTORY_KEYS if k != "meta"}
    out["meta"] = np.array(tr.meta.to_json_str())
    return out


def _members(path: Path, arrays: dict, *, version=None) -> Path:
    """Write the arrays as an npz member by member (any names, dtypes and npy versions)."""
    with zipfile.ZipFile(path, "w") as zf:
        for key, arr in arrays.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, arr, version=version)
    return path


def _deflate_bomb(data_bytes: int, header: bytes) -> tuple[bytes, int]:
    """A raw deflate stream of ``header`` then ``data_bytes`` zeros, made without inflating it.

    Each 64 MiB block of zeros is compressed once after a full flush (the window reset makes it
    independent of what precedes it), so the block can be repeated. Returns (stream, CRC-32).
    """
    chunk = bytes(2**26)
    head = zlib.compressobj(9, zlib.DEFLATED, -15)
    stream = [head.compress(header) + head.flush(zlib.Z_FULL_FLUSH)]
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = comp.compress(chunk) + comp.flush(zlib.Z_FULL_FLUSH)
    reps, rest = divmod(data_bytes, len(chunk))
    crc = zlib.crc32(header)
    for _ in range(reps):
        crc = zlib.crc32(chunk, crc)
    crc = zlib.crc32(chunk[:rest], crc)
    stream += [block * reps, comp.compress(chunk[:rest]) + comp.flush()]
    return b"".join(stream), crc


def test_a_small_file_that_decompresses_into_a_gigabyte_is_refused_unread(tmp_path):
    """A genuine deflate bomb: 1 GiB of q in a ~1 MiB file (the tester's: 8 GB in 7.8 MB)."""
    arrays = _arrays(_trajectory())
    n = 2**30 // (8 * 7)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (n, 7)}
    )
    stream, crc = _deflate_bomb(n * 7 * 8, header.getvalue())
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w") as zf:
        for key, arr in arrays.items():
            if key != "q":
                with zf.open(f"{key}.npy", "w") as fh:
                    np.lib.format.write_array(fh, arr)
        zf.writestr("q.npy", stream)  # stored as-is; the headers are then marked deflated
    raw = bytearray(path.read_bytes())
    size = len(header.getvalue()) + n * 7 * 8
    for sig, method_at in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        at = 0
        while (at := raw.find(sig, at)) >= 0:
            name_at = at + (30 if sig == b"PK\x03\x04" else 46)
            if raw[name_at : name_at + 5] == b"q.npy":
                raw[at + method_at : at + method_at + 2] = struct.pack("<H", 8)
                crc_at = at + method_at + 6
                raw[crc_at : crc_at + 4] = struct.pack("<I", crc)
                raw[crc_at + 8 : crc_at + 12] = struct.pack("<I", size)  # uncompressed size
            at += 4
    path.write_bytes(bytes(raw))
    assert path.stat().st_size < 2 * 2**20
    with zipfile.ZipFile(path) as zf:  # a genuine bomb: it inflates to what it declares
        assert zf.getinfo("q.npy").file_size == size > MAX_TRAJECTORY_ARRAY_BYTES
        with zf.open("q.npy") as fh:
            first = fh.read(2**22)
    assert first.startswith(b"\x93NUMPY") and first.endswith(bytes(2**20))
    res = run_bounded(
        f"""
        from quadruped_dyn.exceptions import InvalidInput
        from quadruped_dyn.trajectory import Trajectory
        try:
            Trajectory.load({str(path)!r})
        except InvalidInput as exc:
            print("REFUSED", exc)
        """,
        memory=2 * 2**30,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr[-500:]
    assert "once decompressed, more than the limit" in res.stdout, res.stdout


@pytest.mark.parametrize(
    ("what", "make", "message"),
    [
        ("header claims 2**35 rows", "lie", "its header says"),
        ("CRC error", "crc", "Bad CRC-32"),
        ("truncated member", "truncate", "its header says"),
        ("encrypted flag", "encrypt", "encrypted"),
        ("compression method 99", "method", "compression method 99"),
        ("duplicate member", "duplicate", "each once"),
        ("member without .npy", "noext", "expected exactly"),
        ("extra member", "extra", "expected exactly"),
        ("structured dtype", "struct", "refused"),
        ("object meta", "object", "pickle"),
        ("npy version 3.0", "v3", "version"),
        ("int times", "int_t", "expected 1-d float"),
        ("20 members", "many", "lists 20 members"),
        ("not a zip", "garbage", "not an .npz"),
    ],
)
def test_damaged_or_hostile_npz_is_a_clear_error(tmp_path, what, make, message):
    arrays = _arrays(_trajectory())
    path = tmp_path / f"{make}.npz"
    if make == "lie":
        with zipfile.ZipFile(path, "w") as zf:
            for key, arr in arrays.items():
                with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                    if key == "v":
                        np.lib.format.write_array_header_1_0(
                            fh, {"descr": "<f8", "fortran_order": False, "shape": (2**35, 6)}
                        )
                        fh.write(bytes(8 * 36))
                    else:
                        np.lib.format.write_array(fh, arr)
    elif make in ("crc", "encrypt", "method"):
        _members(path, arrays)
        raw = bytearray(path.read_bytes())
        if make == "crc":
            at = raw.find(b"\x93NUMPY", raw.find(b"q.npy")) + 140
            raw[at] ^= 0x40
        else:
            at = 0
            while (at := raw.find(b"PK\x01\x02", at)) >= 0:
                if make == "encrypt":
                    raw[at + 8] |= 1
                else:
                    raw[at + 10] = 99
                at += 4
        path.write_bytes(bytes(raw))
    elif make == "truncate":
        with zipfile.ZipFile(path, "w") as zf:
            for key, arr in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, arr)
                zf.writestr(f"{key}.npy", buf.getvalue()[:200] if key == "a" else buf.getvalue())
    elif make == "duplicate":
        _members(path, arrays)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
            with zipfile.ZipFile(path, "a") as zf, zf.open("u.npy", "w") as fh:
                np.lib.format.write_array(fh, arrays["u"] * 2)
    elif make == "noext":
        with zipfile.ZipFile(path, "w") as zf:
            for key, arr in arrays.items():
                with zf.open(key if key == "t" else f"{key}.npy", "w") as fh:
                    np.lib.format.write_array(fh, arr)
    elif make == "extra":
        _members(path, {**arrays, "x": np.zeros(3)})
    elif make == "struct":
        s = np.zeros(arrays["q"].shape, dtype=[("x", "<f8")])
        _members(path, {**arrays, "q": s})
    elif make == "object":
        np.savez(path, **{**arrays, "meta": np.array([{"x": 1}], dtype=object)})
    elif make == "v3":
        _members(path, arrays, version=(3, 0))
    elif make == "int_t":
        _members(path, {**arrays, "t": np.arange(6)})
    elif make == "many":
        with zipfile.ZipFile(path, "w") as zf:
            for i in range(20):
                zf.writestr(f"{i}.npy", b"")
    else:
        path.write_bytes(b"hello, not a zip")
    with pytest.raises(InvalidInput, match=message):
        Trajectory.load(path)


def test_zero_or_one_sample(tmp_path):
    tr = _trajectory()
    for n in (0, 1):
        arrays = {k: (v[:n] if k != "meta" else v) for k, v in _arrays(tr).items()}
        path = _members(tmp_path / f"n{n}.npz", arrays)
        with pytest.raises(InvalidInput, match=f"{n} samples; a trajectory file needs >= 2"):
            Trajectory.load(path)
        short = Trajectory(**{k: arrays[k] for k in TRAJECTORY_KEYS if k != "meta"}, meta=tr.meta)
        with pytest.raises(InvalidInput, match=">= 2"):
            short.save(tmp_path / f"s{n}.npz")  # what load refuses is never written


@pytest.mark.parametrize(
    ("meta", "message"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested 100000 levels deep"),
        ('{"a": ' + "9" * 100_000 + "}", "not JSON"),
        ("[1, 2]", "expected a JSON object"),
        ('{"a": "unterminated \\" ' + "[" * 40, "nested|not JSON"),
    ],
    ids=["deep", "huge-integer", "list", "unterminated"],
)
def test_hostile_meta_text(tmp_path, meta, message):
    path = _members(tmp_path / "m.npz", {**_arrays(_trajectory()), "meta": np.array(meta)})
    with pytest.raises(InvalidInput, match=message):
        Trajectory.load(path)


def test_meta_depth_and_size_limits_at_their_boundary(tmp_path):
    tr = _trajectory()
    nested: object = 1
    for _ in range(MAX_META_DEPTH - 1):
        nested = [nested]
    ok = _with_extra(tr, deep=nested, s="[[[[{{{{")
    back = Trajectory.load(ok.save(tmp_path / "ok.npz"))  # brackets inside strings do not count
    assert back.meta == ok.meta
    too = _with_extra(tr, deep=[nested])
    with pytest.raises(InvalidInput, match=f"limit of {MAX_META_DEPTH}"):
        too.save(tmp_path / "deep.npz")
    big = _with_extra(tr, pad="x" * MAX_META_CHARS)
    with pytest.raises(InvalidInput, match=f"limit of {MAX_META_CHARS}"):
        big.save(tmp_path / "big.npz")
    path = _members(
        tmp_path / "big2.npz", {**_arrays(tr), "meta": np.array("x" * (MAX_META_CHARS + 1))}
    )
    with pytest.raises(InvalidInput, match=f"limit of {MAX_META_CHARS} characters"):
        Trajectory.load(path)


def test_meta_code_point_beyond_unicode(tmp_path):
    text = _trajectory().meta.to_json_str()
    codes = np.frombuffer(text.encode("utf-32-le"), dtype="<u4").copy()
    codes[1] = 0x7FFFFFFF
    meta = codes.view(f"<U{codes.size}").reshape(())
    path = _members(tmp_path / "cp.npz", {**_arrays(_trajectory()), "meta": meta})
    with pytest.raises(InvalidInput, match="U\\+10FFFF"):
        Trajectory.load(path)


@FUZZ
@given(data=st.data())
def test_fuzzed_npz_loads_identically_or_is_refused(tmp_path_factory, data):
    """Random byte edits anywhere in a file: the same arrays bit for bit, or InvalidInput."""
    tr = _trajectory()
    folder = tmp_path_factory.mktemp("npz")
    original = tr.save(folder / "a.npz").read_bytes()
    raw = bytearray(original)
    for _ in range(data.draw(st.integers(1, 3))):
        at = data.draw(st.integers(0, len(raw) - 1))
        if data.draw(st.booleans()):
            raw[at] ^= 1 << data.draw(st.integers(0, 7))
        else:
            del raw[at:]
            break
    path = folder / "b.npz"
    path.write_bytes(bytes(raw))
    try:
        back = Trajectory.load(path)
    except InvalidInput:
        return
    for key in TRAJECTORY_KEYS[:-1]:
        assert getattr(back, key).tobytes() == getattr(tr, key).tobytes(), key
    assert back.meta == tr.meta


@FUZZ
@given(
    meta=st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=20),
        lambda kids: (
            st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3)
        ),
        max_leaves=40,
    )
)
def test_any_json_meta_round_trips_or_is_refused_by_save(tmp_path_factory, meta):
    tr = _trajectory()
    t = _with_extra(tr, x=meta)
    path = tmp_path_factory.mktemp("meta") / "m.npz"
    try:
        t.save(path)
    except InvalidInput:
        return
    back = Trajectory.load(path)
    assert back.meta.to_json_str() == t.meta.to_json_str()


def test_save_is_deterministic_and_atomic(tmp_path, monkeypatch):
    tr = _trajectory()
    a = tr.save(tmp_path / "a.npz").read_bytes()
    assert tr.save(tmp_path / "a.npz").read_bytes() == a  # replaced with identical bytes
    good = (tmp_path / "a.npz").read_bytes()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fileio.os, "fsync", full)
    other = Trajectory(**{**tr.__dict__, "u": tr.u * 2})
    with pytest.raises(WriteFailed, match="No space left on device.*unchanged"):
        other.save(tmp_path / "a.npz")
    assert (tmp_path / "a.npz").read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]  # no temporary file left


# ------------------------------------------------------------------------------ output paths
def test_atomic_write_keeps_the_old_file_on_any_failure(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    path.write_text("old")
    os.chmod(path, 0o640)

    def boom(fh):
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fileio.atomic_write(path, boom)
    assert path.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["f.txt"]

    def refused(src, dst):  # e.g. the folder turned read-only between the write and the move
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(fileio.os, "replace", refused)
    with pytest.raises(WriteFailed, match="Read-only file system"):
        fileio.atomic_write(path, "new")
    monkeypatch.undo()
    assert path.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["f.txt"]
    fileio.atomic_write(path, "new")
    assert path.read_text() == "new" and (path.stat().st_mode & 0o777) == 0o640
    long = tmp_path / ("x" * 250 + ".txt")  # the temporary name must fit too
    assert fileio.atomic_write(long, b"ok").read_bytes() == b"ok"
    with pytest.raises(InvalidInput, match="is a folder"):
        fileio.atomic_write(tmp_path, "x")
    with pytest.raises(InvalidInput, match="does not exist"):
        fileio.atomic_write(tmp_path / "no" / "f.txt", "x")


def test_output_checks(tmp_path, monkeypatch):
    (tmp_path / "d.npz").mkdir()
    (tmp_path / "file").write_text("x")
    cases = [
        (tmp_path / "d.npz", "is a folder"),
        (tmp_path / "file" / "x.npz", "is a file, not a folder"),
        (tmp_path / "missing" / "x.npz", "does not exist"),
        (tmp_path / "x.NPZ", "must end in .npz"),
        (tmp_path / ("x" * 300 + ".npz"), "unusable path"),
    ]
    for path, message in cases:
        with pytest.raises(InvalidInput, match=message):
            fileio.check_output_file(path, suffix=".npz")
    with pytest.raises(InvalidInput, match="is a file"):
        fileio.check_output_dir(tmp_path / "file")
    with pytest.raises(InvalidInput, match="parent folder .* does not exist"):
        fileio.check_output_dir(tmp_path / "a" / "b")
    assert fileio.check_output_dir(tmp_path / "new") == tmp_path / "new"  # created later

    def read_only(*args, **kwargs):  # what mkstemp meets on a read-only file system
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(fileio.tempfile, "mkstemp", read_only)
    with pytest.raises(InvalidInput, match="read-only"):
        fileio.check_output_file(tmp_path / "x.npz", suffix=".npz")
    with pytest.raises(InvalidInput, match="read-only"):
        fileio.check_output_dir(tmp_path)


def test_same_file():
    assert fileio.same_file("a/../x.npz", "x.npz")


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """A short planned trot written by the CLI (the input of the simulate attacks)."""
    out = tmp_path_factory.mktemp("plan") / "trot.npz"
    argv = ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1"]
    # exit 1: torque-feasible but beyond trot's T_max at this stride (the file is written)
    assert main([*argv, "--samples-per-cycle", "20", "--cycles", "1", "--out", str(out)]) == 1
    return out


def test_simulate_never_overwrites_its_input(planned, tmp_path, capsys):
    x = tmp_path / "x.npz"
    shutil.copy(planned, x)
    before = x.read_bytes()
    (tmp_path / "sub").mkdir()
    os.link(x, tmp_path / "hard.npz")
    (tmp_path / "soft.npz").symlink_to(x)
    for out in (x, tmp_path / "hard.npz", tmp_path / "soft.npz", tmp_path / "sub" / ".." / "x.npz"):
        capsys.readouterr()
        assert main(["simulate", str(x), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is the input trajectory" in err[0]
        assert x.read_bytes() == before


@pytest.mark.parametrize("command", ["plan", "simulate", "report", "sweep"])
def test_bad_output_paths_stop_before_the_work(tmp_path, planned, capsys, command):
    (tmp_path / "d.npz").mkdir()
    (tmp_path / "file").write_text("x")
    head = {
        "plan": ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1"],
        "simulate": ["simulate", str(planned)],
        "report": ["report", "--quick"],
        "sweep": ["sweep", "--periods", "0.8", "--strides", "0.1"],
    }[command]
    bad = (
        [tmp_path / "d.npz", tmp_path / "file" / "x.npz", tmp_path / "none" / "x.npz"]
        if command in ("plan", "simulate")
        else [tmp_path / "file", tmp_path / "none" / "dir"]
    )
    for out in bad:
        with pytest.raises(SystemExit) as exc:  # argparse: nothing was computed
            main([*head, "--out", str(out)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert "argument --out" in err[-1] and len(err[-1]) < 300


def test_simulate_cycles_are_bounded(planned, capsys):
    assert main(["simulate", str(planned), "--cycles", "100000000"]) == 2
    assert "exceed the limit" in capsys.readouterr().err


def test_export_html_is_atomic(tmp_path, monkeypatch):
    from quadruped_dyn import viz

    class Page:  # the one method export_html uses of a meshcat.Visualizer
        def static_html(self) -> str:
            return "<!DOCTYPE html><p>new</p>"

    path = tmp_path / "p.html"
    path.write_text("good page")
    monkeypatch.setattr(fileio.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(28, "full")))
    with pytest.raises(WriteFailed):
        viz.export_html(Page(), path)
    assert path.read_text() == "good page" and os.listdir(tmp_path) == ["p.html"]
    monkeypatch.undo()
    assert viz.export_html(Page(), path).read_text() == "<!DOCTYPE html><p>new</p>"
    with pytest.raises(InvalidInput, match="is a file"):
        viz.export_html(Page(), tmp_path / "p.html" / "x.html")


# -------------------------------------------------------------------------- journal corruption
def cheap(params: dict) -> dict:
    x = params["x"]
    return {"E_e": 51.5 + x, "v": [math.sin(x) / 3.0, x / 7.0], "nan": math.nan}


POINTS = [{"x": float(i)} for i in range(6)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    run_sweep(cheap, POINTS, directory=d, workers=1, progress=False)
    return {"journal": (d / RESULTS_FILE).read_bytes(), "sorted": (d / SORTED_FILE).read_bytes()}


def _resume(directory: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = run_sweep(cheap, POINTS, directory=directory, workers=1, progress=False)
    said = [str(w.message) for w in caught if issubclass(w.category, QuadrupedDynWarning)]
    return res, said


def test_flipped_digit_is_dropped_recomputed_and_said(tmp_path, reference):
    (tmp_path / RESULTS_FILE).write_bytes(reference["journal"].replace(b"51.5", b"59.5", 1))
    res, said = _resume(tmp_path)
    assert [r["E_e"] for r in res.results] == [51.5 + i for i in range(6)]
    assert (res.n_dropped, res.n_computed) == (1, 1)
    assert len(said) == 1 and "1 of 6 records dropped" in said[0]
    assert (tmp_path / SORTED_FILE).read_bytes() == reference["sorted"]
    res, said = _resume(tmp_path)  # the journal was rewritten: said once, nothing recomputed
    assert (res.n_dropped, res.n_computed, said) == (0, 0, [])


def test_non_utf8_nul_and_oversized_lines(tmp_path, reference):
    lines = reference["journal"].splitlines(keepends=True)
    corrupt = lines[0][:10] + b"\xff\xfe" + lines[0][12:]
    huge = b"[" * (MAX_RECORD_BYTES + 10) + b"\n"
    (tmp_path / RESULTS_FILE).write_bytes(
        corrupt + b"\x00" * 50 + b"\n" + huge + b"".join(lines[1:])
    )
    res, said = _resume(tmp_path)
    assert res.n_dropped == 3 and res.n_computed == 1
    assert (tmp_path / SORTED_FILE).read_bytes() == reference["sorted"]
    assert "3 of 8 records dropped" in said[0]


def test_old_journal_without_checksums_is_recomputed(tmp_path, reference):
    old = []
    for line in reference["journal"].splitlines():
        rec = json.loads(line)
        del rec["check"]
        old.append(json.dumps(rec, sort_keys=True, separators=(",", ":")).encode())
    (tmp_path / RESULTS_FILE).write_bytes(b"\n".join(old) + b"\n")
    assert load_results(tmp_path) == {}  # never trusted
    res, said = _resume(tmp_path)
    assert res.n_computed == 6 and "6 of them without a checksum (older format)" in said[0]
    assert (tmp_path / SORTED_FILE).read_bytes() == reference["sorted"]


def test_record_check_is_sha256_of_canonical_json(reference):
    rec = json.loads(reference["journal"].splitlines()[0])
    text = json.dumps(
        {k: rec[k] for k in ("key", "params", "result")}, sort_keys=True, separators=(",", ":")
    )
    assert rec["check"] == hashlib.sha256(text.encode()).hexdigest()
    assert record_check(rec["key"], rec["params"], rec["result"]) == rec["check"]


def test_journal_that_is_a_folder_or_a_link(tmp_path, reference):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / RESULTS_FILE).mkdir()
    with pytest.raises(InvalidInput, match="not a regular file"):
        run_sweep(cheap, POINTS, directory=tmp_path / "a", workers=1, progress=False)
    outside = tmp_path / "outside.txt"
    outside.write_bytes(b"")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / RESULTS_FILE).symlink_to(outside)
    with pytest.raises(InvalidInput, match="a link"):
        run_sweep(cheap, POINTS, directory=tmp_path / "b", workers=1, progress=False)
    assert outside.read_bytes() == b""  # nothing written through the link
    (tmp_path / "c").write_text("x")
    with pytest.raises(InvalidInput, match="is a file"):
        run_sweep(cheap, POINTS, directory=tmp_path / "c", workers=1, progress=False)


def test_full_disk_while_appending_keeps_the_finished_points(tmp_path, monkeypatch):
    import quadruped_dyn.analysis.sweep as sweep

    calls = {"n": 0}
    real = os.fsync

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] > 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd)

    monkeypatch.setattr(sweep.os, "fsync", fsync)
    with pytest.raises(WriteFailed, match="points finished before are kept"):
        run_sweep(cheap, POINTS, directory=tmp_path, workers=1, progress=False)
    monkeypatch.undo()
    assert len(load_results(tmp_path)) >= 3
    res, _ = _resume(tmp_path)
    assert [r["E_e"] for r in res.results] == [51.5 + i for i in range(6)]


@FUZZ
@given(data=st.data())
def test_fuzzed_journal_never_changes_the_results(tmp_path_factory, reference, data):
    """Random edits of the journal: results.json is the uncorrupted one, bit for bit."""
    raw = bytearray(reference["journal"])
    for _ in range(data.draw(st.integers(1, 5))):
        at = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["flip", "byte", "cut", "dup"]))
        if op == "flip":
            raw[at] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "byte":
            raw[at] = data.draw(st.sampled_from(list(b'\x00\xff\n{}[]"\\0123456789.e-')))
        elif op == "cut":
            del raw[at : at + data.draw(st.integers(1, 200))]
        else:
            end = min(len(raw), at + data.draw(st.integers(1, 300)))
            raw[at:at] = raw[at:end]
    d = tmp_path_factory.mktemp("journal")
    (d / RESULTS_FILE).write_bytes(bytes(raw))
    scan = scan_journal(d)
    res, said = _resume(d)
    assert (d / SORTED_FILE).read_bytes() == reference["sorted"]
    assert res.n_dropped == scan.n_dropped
    assert bool(said) == (scan.n_dropped > 0)
    if said:
        assert f"{scan.n_dropped} of {scan.n_lines} records dropped" in said[0]

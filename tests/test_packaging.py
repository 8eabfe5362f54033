"""The wheel: every package and the shipped Collie-2 files, and a Robot built outside the tree.

The wheel is built (``pip wheel --no-deps --no-build-isolation``) from a copy of the project's
sources, so that setuptools' ``build/`` and ``*.egg-info`` do not land in the repository, and
installed into fresh virtual environments outside the source tree. ``--system-site-packages``
spares reinstalling Pinocchio; the wheel itself is installed with ``--no-deps
--force-reinstall`` and the probe checks that ``quadruped_dyn`` is imported from the venv.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import compiler_found

from quadruped_dyn import Robot

ROOT = Path(__file__).resolve().parents[1]
SOURCES = (
    "pyproject.toml", "setup.py", "README.md", "LICENSE", "quadruped_dyn", "planners", "urdf",
    "csrc",  # the compiled modules' shared header
)  # fmt: skip
DATA = ("collie2.urdf", "collie2_params.toml")

PROBE = """
import importlib.resources, json
import quadruped_dyn
from quadruped_dyn import Robot
from planners.wholebody import _urdf_meta
from quadruped_dyn.data import repository_root
from quadruped_dyn.solvers import wrench
from planners import leg_batch
robot = Robot.collie2()
root = repository_root()
print(json.dumps({
    "file": quadruped_dyn.__file__,
    "resources": str(importlib.resources.files("quadruped_dyn._urdf")),
    "urdf": str(robot.urdf_path),
    "nq": robot.nq, "nv": robot.nv, "k": robot.k, "mass": robot.mass,
    "root": None if root is None else str(root),
    "meta_urdf": _urdf_meta(robot),
    "compiled": wrench.COMPILED_ROUNDS,
    "compiled_file": getattr(wrench._compiled_rounds, "__file__", None),
    "compiled_legs": leg_batch.COMPILED_LEGS,
    "legs_file": getattr(leg_batch._compiled_legs, "__file__", None),
}))
"""


def _run(args: list[str], cwd: Path, timeout: float = 120.0) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    proc = subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert proc.returncode == 0, f"{args[:4]} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> tuple[Path, Path]:
    """(source copy, wheel)."""
    tmp = tmp_path_factory.mktemp("packaging")
    src = tmp / "src"
    src.mkdir()
    # no compiled module of an editable install either: the wheel's build must make its own
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", "*.pyc", "*.so", "*.pyd")
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    dist = tmp / "dist"
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + ["-w", str(dist), str(src)],
        cwd=tmp,
    )
    (wheel,) = dist.glob("quadruped_dyn-*.whl")
    return src, wheel


def _venv(path: Path) -> Path:
    _run(
        [sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(path)],
        path.parent,
    )
    return path / "bin" / "python"


def _pip_install(python: Path, *args: str) -> None:
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", *args],
        python.parent,
    )


def _probe(python: Path, cwd: Path) -> dict:
    cwd.mkdir(exist_ok=True)
    return json.loads(_run([str(python), "-c", PROBE], cwd=cwd).strip().splitlines()[-1])


def test_wheel_holds_every_package_and_the_shipped_files(build):
    _, wheel = build
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        metadata = zf.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    # every Python file of the source packages (a package missing from pyproject's list fails)
    for pkg in ("quadruped_dyn", "planners"):
        for py in (ROOT / pkg).rglob("*.py"):
            if "__pycache__" not in py.parts:
                assert py.relative_to(ROOT).as_posix() in names, py
    for name in (*DATA, "__init__.py", "generate_collie2.py"):
        assert f"quadruped_dyn/_urdf/{name}" in names
    assert {"quadruped_dyn/py.typed", "planners/py.typed"} <= names
    stems = ("quadruped_dyn/solvers/_active_set", "planners/_legs")
    assert {f"{stem}.pyi" for stem in stems} <= names
    assert not {f"{stem}.c" for stem in stems} & names  # the modules, not their sources
    if compiler_found():  # the compiled modules (setup.py), a platform wheel
        for stem in stems:
            ext = [n for n in names if n.startswith(f"{stem}.")]
            assert any(n.endswith((".so", ".pyd")) for n in ext), ext
        assert not wheel.name.endswith("-none-any.whl"), wheel.name
    with zipfile.ZipFile(wheel) as zf:
        for name in DATA:  # the package data are the repository's files, byte for byte
            assert zf.read(f"quadruped_dyn/_urdf/{name}") == (ROOT / "urdf" / name).read_bytes()
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "License-Expression: BSD-3-Clause" in metadata
    assert "License-File: LICENSE" in metadata


def test_wheel_install_builds_collie2_outside_the_tree(build, tmp_path):
    _, wheel = build
    python = _venv(tmp_path / "venv")
    _pip_install(python, "--no-deps", "--force-reinstall", str(wheel))
    out = _probe(python, tmp_path / "run")
    venv = (tmp_path / "venv").resolve()
    assert Path(out["file"]).resolve().is_relative_to(venv), out["file"]
    assert not Path(out["file"]).resolve().is_relative_to(ROOT)
    assert Path(out["urdf"]).resolve().is_relative_to(venv)
    assert Path(out["resources"]).resolve() == Path(out["urdf"]).resolve().parent
    assert out["root"] is None  # no repository in a wheel install
    assert out["meta_urdf"] == out["urdf"]  # so a planned walk records the absolute path
    assert (out["nq"], out["nv"], out["k"]) == (25, 25, 20)
    # the same bytes give the same model: the mass of the install under test, bit for bit
    assert out["mass"] == Robot.collie2().mass
    assert out["compiled"] == out["compiled_legs"] == compiler_found()
    if out["compiled"]:
        assert Path(out["compiled_file"]).resolve().is_relative_to(venv)
        assert Path(out["legs_file"]).resolve().is_relative_to(venv)


def test_editable_install_finds_the_files_with_importlib_resources(build, tmp_path):
    src, _ = build
    python = _venv(tmp_path / "venv")
    _pip_install(python, "--no-deps", "--no-build-isolation", "-e", str(src))
    out = _probe(python, tmp_path / "run")
    assert Path(out["file"]).resolve().is_relative_to(src.resolve())
    # setuptools' editable finder maps quadruped_dyn._urdf to the checkout's urdf/ folder
    assert Path(out["resources"]).resolve() == (src / "urdf").resolve()
    assert Path(out["urdf"]).resolve() == (src / "urdf" / "collie2.urdf").resolve()
    assert out["root"] == str(src.resolve())
    assert out["meta_urdf"] == "urdf/collie2.urdf"  # relative to the checkout's root
    assert (out["nq"], out["nv"]) == (25, 25)
    assert out["mass"] == Robot.collie2().mass
    # built in place by the editable install
    assert out["compiled"] == out["compiled_legs"] == compiler_found()

"""Files shipped with the package: the Collie-2 URDF, its parameter file, and where to find them.

The files live in the repository's top-level ``urdf/`` folder, beside their generator
``urdf/generate_collie2.py``. ``pyproject.toml`` maps that folder to the subpackage
``quadruped_dyn._urdf`` (``[tool.setuptools.package-dir]``) and declares the two files its package
data, so a wheel installs them as ``site-packages/quadruped_dyn/_urdf/``. They are located with
:mod:`importlib.resources`:

* **wheel install**: ``quadruped_dyn._urdf`` is a folder inside the installed package;
* **editable install**: setuptools' editable finder maps ``quadruped_dyn._urdf`` to the
  checkout's ``urdf/`` folder;
* **checkout on** ``sys.path`` **only** (not installed, e.g. ``PYTHONPATH=.``), or an editable
  install of *another* checkout: ``quadruped_dyn._urdf`` is not importable, or is not this
  package's own copy; the files are then read from this checkout's ``urdf/`` folder, so the data
  always belong to the code that runs.

What the URDF does not say about Collie-2 (leg roles, knee direction) is here too, so that
:meth:`quadruped_dyn.robot.Robot.collie2` and the registry build the same robot.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.resources
import importlib.util
import tomllib
from pathlib import Path
from typing import Any

from quadruped_dyn.exceptions import InvalidURDF

__all__ = [
    "COLLIE2_KNEE_FORWARD",
    "COLLIE2_LEGS",
    "collie2_params",
    "collie2_params_path",
    "collie2_sole",
    "collie2_urdf_path",
    "repository_root",
    "shipped_file",
]

#: The subpackage that holds the shipped files once installed (``urdf/`` in the repository).
DATA_PACKAGE = "quadruped_dyn._urdf"

#: Collie-2's legs in the order fore-right, hind-right, fore-left, hind-left, and their foot frames
#: (the sole centres, see ``urdf/generate_collie2.py``).
COLLIE2_LEGS: dict[str, str] = {leg: f"{leg}_foot" for leg in ("FR", "HR", "FL", "HL")}

#: Collie-2's knees all bend forward (the paper's Fig. 1).
COLLIE2_KNEE_FORWARD: dict[str, bool] = dict.fromkeys(COLLIE2_LEGS, True)

_PACKAGE_DIR = Path(__file__).resolve().parent
_extracted = contextlib.ExitStack()  # files extracted from a zipped install, removed at exit
atexit.register(_extracted.close)


def repository_root() -> Path | None:
    """The source checkout this package runs from, or None when it runs from an installed wheel.

    A checkout is recognised by ``pyproject.toml`` and ``urdf/`` beside the package folder; an
    editable install runs from its checkout, a wheel from ``site-packages`` (no such files).
    """
    root = _PACKAGE_DIR.parent
    if (root / "pyproject.toml").is_file() and (root / "urdf").is_dir():
        return root
    return None


def _installed_data_dir() -> Path | None:
    """The folder of ``quadruped_dyn._urdf`` found by importlib.resources, if it is ours."""
    try:
        spec = importlib.util.find_spec(DATA_PACKAGE)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    files = importlib.resources.files(DATA_PACKAGE)
    if isinstance(files, Path):
        folder = files.resolve()
    else:  # a zipped install: extract the files once, for libraries that need real paths
        folder = _extracted.enter_context(importlib.resources.as_file(files)).resolve()
    root = repository_root()
    own = {_PACKAGE_DIR / "_urdf"} | ({(root / "urdf").resolve()} if root is not None else set())
    return folder if folder in own else None


def shipped_file(name: str) -> Path:
    """Path of a file shipped in ``quadruped_dyn._urdf`` (the repository's ``urdf/`` folder).

    Args:
        name: File name, e.g. ``"collie2.urdf"``.

    Returns:
        An existing file on the file system.

    Raises:
        InvalidURDF: The file is not installed (a broken install, or not package data).
    """
    folder = _installed_data_dir()
    if folder is None:
        root = repository_root()
        folder = root / "urdf" if root is not None else _PACKAGE_DIR / "_urdf"
    path = folder / name
    if not path.is_file():
        raise InvalidURDF(
            str(path), f"shipped file {name!r} is missing; reinstall quadruped-dyn (wheel or -e)"
        )
    return path


def collie2_urdf_path() -> Path:
    """The shipped Collie-2 URDF (``urdf/collie2.urdf``)."""
    return shipped_file("collie2.urdf")


def collie2_params_path() -> Path:
    """The parameter file Collie-2's URDF is generated from (``urdf/collie2_params.toml``)."""
    return shipped_file("collie2_params.toml")


def collie2_params() -> dict[str, Any]:
    """Collie-2's parameters, with the source of every value (``urdf/collie2_params.toml``).

    Raises:
        InvalidURDF: The file is missing or is not valid TOML.
    """
    path = collie2_params_path()
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidURDF(str(path), f"not valid TOML: {exc}") from exc


def collie2_sole() -> tuple[float, float]:
    """Collie-2's sole half-lengths ``(hx, hy)`` [m] along the foot's x and y axes."""
    sole = collie2_params()["sole"]
    return (float(sole["hx"]), float(sole["hy"]))

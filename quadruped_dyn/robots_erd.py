"""Locating example-robot-data's robots (docs/robots.md).

The ``example-robot-data`` wheel installs URDFs under the environment's
``cmeel.prefix/share/example-robot-data/robots`` and ships no Python loader. The folder is found
once from the installed distribution's file list; its parent ``share`` folder is the package
directory in which ``package://example-robot-data/...`` URIs resolve.
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

from quadruped_dyn.exceptions import QuadrupedDynError

__all__ = ["example_robot_data_dir", "example_robot_data_robot", "example_robot_data_share"]


@functools.cache
def example_robot_data_dir() -> Path:
    """The installed ``.../share/example-robot-data`` folder.

    Raises:
        QuadrupedDynError: example-robot-data is not installed or has no robots folder.
    """
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise QuadrupedDynError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("example-robot-data")
            if i + 1 < len(parts) and parts[i + 1] == "robots":
                root = Path(str(dist.locate_file(Path(*parts[: i + 1])))).resolve()
                if (root / "robots").is_dir():
                    return root
    raise QuadrupedDynError("example-robot-data is installed but its robots folder was not found")


def example_robot_data_share() -> Path:
    """The ``share`` folder (package directory for ``package://example-robot-data/...``)."""
    return example_robot_data_dir().parent


def example_robot_data_robot(*parts: str) -> Path:
    """A file under example-robot-data's ``robots`` folder.

    Args:
        parts: Path components below ``robots``, e.g. ``("go2_description", "urdf", "go2.urdf")``.

    Returns:
        The path (it exists).

    Raises:
        InvalidURDF: The file is not there (the message lists the robot folders installed).
        QuadrupedDynError: example-robot-data is not installed.
    """
    from quadruped_dyn.exceptions import InvalidURDF

    robots = example_robot_data_dir() / "robots"
    path = robots.joinpath(*parts)
    if not path.is_file():
        folders = ", ".join(sorted(p.name for p in robots.iterdir() if p.is_dir()))
        raise InvalidURDF(str(path), f"not in example-robot-data; robot folders: {folders}")
    return path

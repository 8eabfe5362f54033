"""Writing files safely: atomic replacement and output paths checked before the work.

Every file the project writes (trajectory ``.npz``, ``report.md``, ``report.json``, figures,
sweep results, standalone HTML pages) goes through :func:`atomic_write`: the content is written to
a temporary file in the destination's own folder, flushed and ``fsync``-ed, then moved over the
destination with :func:`os.replace` (atomic on POSIX) and the folder is ``fsync``-ed. A failure at
any step (a full disk, a read-only folder, an error or Ctrl-C in the middle) removes the temporary
file and leaves an existing destination untouched: readers see either the old file or the new one,
never a torn one.

:func:`check_output_file` and :func:`check_output_dir` test an output path before long work starts
(a folder given for a file, a file given for a folder, a missing or read-only parent), and
:func:`same_file` tells whether an output would overwrite an input. Limits and messages:
``docs/limits.md``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from quadruped_dyn.exceptions import InvalidInput, WriteFailed

__all__ = [
    "atomic_write",
    "check_output_dir",
    "check_output_file",
    "make_dir",
    "make_parent",
    "same_file",
]

_TMP_SUFFIX = ".tmp"


def _umask() -> int:
    """The process umask (read once; ``os.umask`` can only be read by setting it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _umask()


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _kind(path: Path, name: str) -> str:
    """What is at ``path``: ``"missing"``, ``"dir"``, ``"file"`` or ``"other"``.

    An unusable path (a name too long, a symbolic-link loop, no permission to look) is an
    :class:`InvalidInput` naming ``name``.
    """
    try:
        st = path.stat()
    except FileNotFoundError:
        return "missing"
    except NotADirectoryError:
        raise InvalidInput(name, f"{path}: a part of its folder path is a file") from None
    except OSError as exc:
        raise InvalidInput(name, f"{path}: unusable path ({_reason(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        return "dir"
    return "file" if stat.S_ISREG(st.st_mode) else "other"


def atomic_write(
    path: str | Path,
    content: bytes | str | Callable[[IO[bytes]], object],
    *,
    encoding: str = "utf-8",
) -> Path:
    """Write a file atomically: the destination is either replaced whole or left as it was.

    Args:
        path: The destination file; its folder must exist.
        content: The bytes, a text (encoded with ``encoding``), or a function that writes the
            content to the binary file object it is given (e.g. ``lambda fh: np.savez(fh, ...)``).
        encoding: Encoding of a text ``content``.

    Returns:
        The destination path.

    Raises:
        InvalidInput: The destination is a folder, or its folder does not exist.
        WriteFailed: The operating system refused a step (full disk, read-only folder, ...); the
            destination is unchanged and no temporary file is left.
        Exception: Whatever ``content`` raises; the destination is unchanged likewise.
    """
    path = Path(path)
    folder = path.parent
    kind = _kind(path, "path")
    if kind == "dir":
        raise InvalidInput("path", f"{path} is a folder; a file name is needed")
    if _kind(folder, "path") != "dir":
        raise InvalidInput("path", f"{path}: folder {folder} does not exist")
    try:
        mode = path.stat().st_mode & 0o7777  # keep an existing file's permissions
    except OSError:
        mode = 0o666 & ~_UMASK
    # the temporary name must fit where the final one does (names are limited to 255 bytes)
    prefix = f".{path.name[:64]}."
    try:
        fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=_TMP_SUFFIX)
    except OSError as exc:
        raise WriteFailed(path, _reason(exc)) from exc
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(content):
                content(fh)
            else:
                fh.write(content.encode(encoding) if isinstance(content, str) else content)
            fh.flush()
            os.fchmod(fh.fileno(), mode)
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise WriteFailed(path, _reason(exc)) from exc
    except BaseException:
        _remove(tmp)
        raise
    _fsync_dir(folder)
    return path


def _remove(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink()


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable (best effort: some file systems cannot fsync a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def make_dir(folder: str | Path, *, name: str = "path") -> Path:
    """Create a folder (and its missing parents) to write files in, if it does not exist.

    Args:
        folder: The folder.
        name: The argument's name in the error message.

    Returns:
        The folder.

    Raises:
        InvalidInput: The folder, or a part of its path, is a file.
        WriteFailed: A folder could not be created (read-only, no permission, ...).
    """
    folder = Path(folder)
    if _kind(folder, name) == "dir":
        return folder
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InvalidInput(name, f"{folder}: it, or a part of its path, is a file") from None
    except OSError as exc:
        raise WriteFailed(folder, _reason(exc)) from exc
    return folder


def make_parent(path: str | Path) -> None:
    """Create the missing folders above a file about to be written.

    Args:
        path: The file.

    Raises:
        InvalidInput: A part of the folder path is a file.
        WriteFailed: A folder could not be created (read-only, no permission, ...).
    """
    make_dir(Path(path).parent)


def _check_writable_dir(name: str, path: Path, folder: Path) -> None:
    """A file can be created in ``folder`` (tried for real: permissions alone lie for root)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadruped-dyn-probe-")
    except OSError as exc:
        why = "read-only" if exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM) else "unusable"
        raise InvalidInput(
            name, f"{path}: folder {folder} is {why} ({_reason(exc)}); choose a writable folder"
        ) from None
    os.close(fd)
    _remove(Path(probe))


def check_output_file(path: str | Path, *, suffix: str | None = None, name: str = "out") -> Path:
    """Check, before the work, that a file can be written at ``path``.

    Args:
        path: The output file.
        suffix: Required file extension (e.g. ``".npz"``), or None.
        name: The argument's name in the error message.

    Returns:
        The path.

    Raises:
        InvalidInput: Wrong extension, an existing folder at ``path``, a parent folder that does
            not exist or is a file, a parent folder where no file can be created, or a path the
            system cannot use (a name too long, a symbolic-link loop).
    """
    path = Path(path)
    if suffix is not None and path.suffix != suffix:
        raise InvalidInput(name, f"{path}: the file name must end in {suffix}")
    folder = path.parent
    folder_kind = _kind(folder, name)
    if folder_kind == "missing":
        raise InvalidInput(name, f"{path}: folder {folder} does not exist")
    if folder_kind != "dir":
        raise InvalidInput(name, f"{path}: {folder} is a file, not a folder")
    kind = _kind(path, name)
    if kind == "dir":
        raise InvalidInput(name, f"{path} is a folder; give a file name ending in {suffix or ''}")
    if kind == "other":
        raise InvalidInput(name, f"{path} exists and is not a regular file")
    _check_writable_dir(name, path, folder)
    return path


def check_output_dir(path: str | Path, *, name: str = "out") -> Path:
    """Check, before the work, that ``path`` is or can become a folder to write files in.

    The folder itself may be missing (it is created by the writer), but its parent must exist.

    Args:
        path: The output folder.
        name: The argument's name in the error message.

    Returns:
        The path.

    Raises:
        InvalidInput: ``path`` is a file, its parent does not exist or is a file, or no file can
            be created in it (or in its parent, when it does not exist yet).
    """
    path = Path(path)
    kind = _kind(path, name)
    if kind == "dir":
        _check_writable_dir(name, path, path)
        return path
    if kind != "missing":
        raise InvalidInput(name, f"{path} is a file; an output folder is needed")
    folder = path.parent
    folder_kind = _kind(folder, name)
    if folder_kind == "missing":
        raise InvalidInput(name, f"{path}: parent folder {folder} does not exist")
    if folder_kind != "dir":
        raise InvalidInput(name, f"{path}: {folder} is a file, not a folder")
    _check_writable_dir(name, path, folder)
    return path


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name the same file (same inode, or the same resolved path).

    Hard links and symbolic links to one file count as the same file, as do spellings such as
    ``x.npz`` and ``sub/../x.npz``.
    """
    a, b = Path(a), Path(b)
    with contextlib.suppress(OSError):
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    return a.resolve() == b.resolve()

"""Trajectory files: the ``.npz`` contract of ``docs/trajectory-file.md``.

One file holds exactly the arrays ``t, q, v, a, u, wrench, contact, meta``. ``meta`` is a 0-d
string holding JSON, read and written as a :class:`~quadruped_dyn.trajectory_meta.TrajectoryMeta`.
Files are read without pickle (``allow_pickle=False``) and every array's shape and dtype is
checked, so a file cannot smuggle in code or mismatched data. Writing is deterministic: the same
trajectory gives a bitwise identical file. Writing is atomic
(:func:`quadruped_dyn.fileio.atomic_write`: on a full disk an existing file is left intact).

A file is untrusted input: before any array is decompressed, the zip directory (member count,
names, compression, encryption) and every member's ``.npy`` header (dtype, shape, and the size it
implies against the member's uncompressed size) are checked against the limits of
``docs/limits.md``, so a small file cannot expand into gigabytes; a CRC or truncation error, fewer
than :data:`MIN_SAMPLES` samples, and a ``meta`` string too long or nested too deep for JSON
parsing are refused with :class:`~quadruped_dyn.exceptions.InvalidInput`.

Infeasible samples carry NaN torques and wrenches (never torques presented as valid); their
indices and violated conditions are listed in ``meta.infeasible``.
"""

from __future__ import annotations

import math
import re
import stat
import struct
import zipfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import ArrayLike

from quadruped_dyn.contact import Violation
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.fileio import atomic_write, make_parent
from quadruped_dyn.robot import WRENCH_COMPONENTS
from quadruped_dyn.trajectory_meta import REQUIRED_META_KEYS, TrajectoryMeta
from quadruped_dyn.typing import BoolArray

__all__ = ["META_KEYS", "TRAJECTORY_KEYS", "Trajectory", "TrajectoryMeta"]

TRAJECTORY_KEYS = ("t", "q", "v", "a", "u", "wrench", "contact", "meta")

#: Keys that ``meta`` holds at least (``docs/trajectory-file.md``).
META_KEYS = REQUIRED_META_KEYS

#: Largest trajectory file read [bytes] (a 10-cycle, 1000-samples-per-cycle walk is ~20 MB).
MAX_TRAJECTORY_BYTES = 512 * 1024 * 1024

#: Largest total size of the arrays once decompressed [bytes], read from the headers before any
#: data is: a 7.8 MB file can otherwise expand into 8 GB.
MAX_TRAJECTORY_ARRAY_BYTES = 512 * 1024 * 1024

#: Fewest samples of a trajectory file (a time step needs two).
MIN_SAMPLES = 2

#: Longest ``meta`` JSON text [characters] (a 10 000-sample walk infeasible everywhere: ~4 M).
MAX_META_CHARS = 8 * 1024 * 1024

#: Deepest nesting of ``[`` and ``{`` in the ``meta`` JSON (the contract's meta needs 4).
MAX_META_DEPTH = 32

#: Dimensions and dtype kinds of the arrays, checked from the ``.npy`` headers.
_LAYOUT = {
    "t": (1, "f"),
    "q": (2, "f"),
    "v": (2, "f"),
    "a": (2, "f"),
    "u": (2, "f"),
    "wrench": (3, "f"),
    "contact": (2, "b"),
    "meta": (0, "U"),
}


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled walk with its torques and contact wrenches.

    Attributes:
        t: Time [s], shape (N,), strictly increasing.
        q: Pinocchio configurations, shape (N, nq).
        v: Velocities [m/s, rad/s], shape (N, nv).
        a: Accelerations [m/s², rad/s²], shape (N, nv).
        u: Actuated joint torques [N·m], shape (N, k), order ``meta.actuated_joints``; NaN on
            infeasible samples.
        wrench: Floor wrench per leg [N, N·m], shape (N, L, 6), world-aligned axes at the sole
            centre, legs in the order ``meta.legs``; NaN on infeasible samples.
        contact: Stance flag per leg, shape (N, L) bool.
        meta: What the trajectory is (robot, contact model, solver, walk).

    Raises:
        InvalidInput: Arrays of wrong shapes or dtypes, non-finite ``t, q, v, a``, times not
            increasing, a meta that is not a :class:`TrajectoryMeta` or whose ``legs`` and
            ``actuated_joints`` do not match L and k.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    wrench: np.ndarray
    contact: np.ndarray
    meta: TrajectoryMeta

    def __post_init__(self) -> None:
        _validate(
            {k: getattr(self, k) for k in TRAJECTORY_KEYS if k != "meta"}, self.meta, "trajectory"
        )

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def feasible(self) -> BoolArray:
        """Per sample, whether the torques are valid (finite), shape (N,)."""
        ok: BoolArray = np.all(np.isfinite(self.u), axis=1)
        return ok

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """Joint names of the columns of ``u``: ``meta.actuated_joints``."""
        return tuple(self.meta.actuated_joints)

    @property
    def legs(self) -> tuple[str, ...]:
        """Leg names of the columns of ``contact`` and axis 1 of ``wrench``: ``meta.legs``."""
        return tuple(self.meta.legs)

    def torques_by_joint(self) -> dict[str, np.ndarray]:
        """Torques [N·m] by actuated joint name, each of shape (N,) (copies; NaN if infeasible)."""
        return {joint: self.u[:, i].copy() for i, joint in enumerate(self.actuated_joints)}

    def wrench_by_leg(self) -> dict[str, dict[str, np.ndarray]]:
        """Floor wrench by leg and component (fx, fy, fz [N], mx, my, mz [N·m]), each (N,).

        World-aligned axes at the sole centre (docs/results.md); zeros while a leg swings,
        NaN on infeasible samples; copies.
        """
        return {
            leg: {c: self.wrench[:, j, i].copy() for i, c in enumerate(WRENCH_COMPONENTS)}
            for j, leg in enumerate(self.legs)
        }

    def __repr__(self) -> str:
        N = self.n_samples
        span = f"t = {self.t[0]:.4g} .. {self.t[-1]:.4g} s" if N else "no samples"
        meta = self.meta
        what = ", ".join(f"{k} {v!r}" for k, v in (("robot", meta.robot), ("gait", meta.gait)) if v)
        worst = max(meta.infeasible or (), key=lambda f: f.value, default=None)
        worst_txt = "none"
        if worst is not None:
            v = Violation(worst.condition, worst.leg, worst.value, worst.joint)
            worst_txt = f"{v} {v.unit} at sample {worst.sample}"
        return (
            f"Trajectory(N={N} samples, {span}, nq={self.q.shape[1]}, nv={self.v.shape[1]}, "
            f"k={self.u.shape[1]} torques [N·m], L={self.contact.shape[1]} leg wrenches [N, N·m], "
            f"{int(np.sum(self.feasible))} feasible{', ' + what if what else ''}, "
            f"worst violation: {worst_txt})"
        )

    def with_torques(self, u: ArrayLike) -> Trajectory:
        """The same trajectory driven by other torques (e.g. a solver's closest ones).

        Args:
            u: Torques [N·m], shape (N, k), same order as :attr:`u`.

        Raises:
            InvalidInput: Wrong shape.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != self.u.shape:
            raise InvalidInput("u", f"shape {u.shape}, expected {self.u.shape}")
        return replace(self, u=u)

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` file (exactly the contract's arrays), atomically; returns the path.

        Missing folders are created. The file is written to a temporary file beside it and moved
        over ``path`` only when complete: on any failure an existing file is left unchanged.

        Raises:
            InvalidInput: A path not ending in ``.npz`` or that is a folder, fewer than
                :data:`MIN_SAMPLES` samples, a meta that is not JSON or over
                :data:`MAX_META_CHARS` or :data:`MAX_META_DEPTH` (a file :meth:`load` would
                refuse), arrays over :data:`MAX_TRAJECTORY_ARRAY_BYTES`.
            WriteFailed: The file could not be written (full disk, read-only folder).
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise InvalidInput("path", f"{path}: trajectory files end in .npz")
        if self.n_samples < MIN_SAMPLES:
            raise InvalidInput(
                "trajectory", f"{self.n_samples} samples; a trajectory file needs >= {MIN_SAMPLES}"
            )
        meta = self.meta.to_json_str()
        _check_meta_text(meta, "trajectory")
        arrays = {k: getattr(self, k) for k in TRAJECTORY_KEYS if k != "meta"}
        arrays["meta"] = np.array(meta)
        total = sum(a.nbytes for a in arrays.values())
        if total > MAX_TRAJECTORY_ARRAY_BYTES:
            raise InvalidInput(
                "trajectory",
                f"arrays of {total} bytes, more than the limit of {MAX_TRAJECTORY_ARRAY_BYTES}",
            )
        make_parent(path)
        return atomic_write(path, lambda fh: np.savez(fh, **arrays))

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory file written by :meth:`save` (no pickle; sizes checked first).

        Raises:
            InvalidInput: Missing file, not an npz, missing, extra or duplicated arrays, an
                encrypted or unusually compressed member, a damaged file (CRC error,
                truncation), arrays over :data:`MAX_TRAJECTORY_ARRAY_BYTES` once decompressed,
                a header whose shape does not match the member's size, wrong shapes or dtypes,
                object arrays, fewer than :data:`MIN_SAMPLES` samples, a meta over
                :data:`MAX_META_CHARS` or :data:`MAX_META_DEPTH`, a meta that is not JSON or fails
                :meth:`TrajectoryMeta.from_json` (the message names the key).
        """
        path = Path(path)
        try:
            st = path.stat()
        except OSError as exc:
            raise InvalidInput(
                "path", f"{path}: no such trajectory file ({exc.strerror})"
            ) from None
        if not stat.S_ISREG(st.st_mode):
            raise InvalidInput("path", f"{path}: no such trajectory file (not a regular file)")
        if st.st_size > MAX_TRAJECTORY_BYTES:
            raise InvalidInput("path", f"{path}: larger than {MAX_TRAJECTORY_BYTES} bytes")
        arrays = _read_npz(path)
        meta_text = _meta_text(path, arrays.pop("meta"))
        try:
            meta = TrajectoryMeta.from_json_str(meta_text)
            return cls(**arrays, meta=meta)
        except InvalidInput as exc:
            raise InvalidInput(exc.name, f"{path}: {exc.problem}") from None


# ------------------------------------------------------------------------------ npz container
def _bad(path: Path, problem: str) -> InvalidInput:
    return InvalidInput("trajectory file", f"{path}: {problem}")


def _zip_entry_count(path: Path, fh: IO[bytes]) -> None:
    """Refuse a zip whose directory is far larger than 8 members before zipfile parses it."""
    size = fh.seek(0, 2)
    tail = min(size, 22 + 65535)
    fh.seek(size - tail)
    data = fh.read(tail)
    at = data.rfind(b"PK\x05\x06")
    if at < 0 or len(data) - at < 22:
        raise _bad(path, "not an .npz file (no zip directory)")
    _, _, _, n_disk, n_total, cd_size, _, _ = struct.unpack("<4s4H2LH", data[at : at + 22])
    limit = 2 * len(TRAJECTORY_KEYS)
    if n_total > limit or n_disk > limit or cd_size > limit * 1024:
        raise _bad(
            path, f"its zip directory lists {n_total} members; a trajectory has "
            f"{len(TRAJECTORY_KEYS)} ({', '.join(TRAJECTORY_KEYS)})",
        )  # fmt: skip


def _member_header(
    path: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo
) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of one member, from its ``.npy`` header; checked against its size."""
    key = info.filename[: -len(".npy")]
    with zf.open(info) as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise _bad(path, f"array {key}: .npy format version {version} (1.0 and 2.0 are read)")
        offset = fp.tell()
    ndim, kind = _LAYOUT[key]
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None:
        raise _bad(
            path,
            f"array {key}: dtype {dtype} refused (object arrays need pickle; structured "
            "dtypes are not the contract's)",
        )
    if dtype.kind != kind or len(shape) != ndim or any(d < 0 for d in shape):
        want = {"f": "float", "b": "bool", "U": "string"}[kind]
        raise _bad(path, f"array {key}: shape {shape} dtype {dtype}, expected {ndim}-d {want}")
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes != info.file_size - offset:
        raise _bad(
            path, f"array {key}: its header says {nbytes} bytes of data, the member holds "
            f"{info.file_size - offset}",
        )  # fmt: skip
    return shape, dtype


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a trajectory file, every size checked before the data is decompressed."""
    names = {f"{k}.npy" for k in TRAJECTORY_KEYS}
    try:
        with path.open("rb") as fh:
            _zip_entry_count(path, fh)
            with zipfile.ZipFile(fh) as zf:
                infos = zf.infolist()
                found = [i.filename for i in infos]
                if sorted(found) != sorted(names):
                    raise _bad(
                        path, f"arrays {sorted(found)[:12]}, expected exactly "
                        f"{list(TRAJECTORY_KEYS)} (as .npy members, each once)",
                    )  # fmt: skip
                for info in infos:
                    if info.flag_bits & 0x1:
                        raise _bad(path, f"member {info.filename} is encrypted")
                    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                        raise _bad(
                            path, f"member {info.filename}: compression method "
                            f"{info.compress_type} (stored and deflated are read)",
                        )  # fmt: skip
                total = sum(i.file_size for i in infos)
                if total > MAX_TRAJECTORY_ARRAY_BYTES:
                    raise _bad(
                        path, f"arrays of {total} bytes once decompressed, more than the limit "
                        f"of {MAX_TRAJECTORY_ARRAY_BYTES}",
                    )  # fmt: skip
                headers = {i.filename[:-4]: _member_header(path, zf, i) for i in infos}
                n = headers["t"][0][0]
                if n < MIN_SAMPLES:
                    raise _bad(path, f"{n} samples; a trajectory file needs >= {MIN_SAMPLES}")
                if headers["meta"][1].itemsize // 4 > MAX_META_CHARS:
                    raise _bad(path, f"meta longer than the limit of {MAX_META_CHARS} characters")
                arrays = {}
                for info in infos:
                    with zf.open(info) as fp:
                        arrays[info.filename[:-4]] = np.lib.format.read_array(
                            fp, allow_pickle=False
                        )
                        fp.read(1)  # at the end: zipfile checks the CRC here at the latest
    except InvalidInput:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, struct.error) as exc:
        raise _bad(path, f"damaged or not an .npz file ({exc})") from exc
    return arrays


def _meta_text(path: Path, meta_arr: np.ndarray) -> str:
    """The meta JSON text of a 0-d string array: code points, size and nesting checked."""
    if meta_arr.shape != () or meta_arr.dtype.kind != "U":
        raise InvalidInput("meta", f"{path}: must be a 0-d string, got {meta_arr.dtype}")
    codes = np.frombuffer(
        meta_arr.tobytes(), dtype=meta_arr.dtype.byteorder.replace("|", "=") + "u4"
    )
    if codes.size and int(codes.max()) > 0x10FFFF:
        raise InvalidInput("meta", f"{path}: not text (a code point above U+10FFFF)")
    text = str(meta_arr)
    _check_meta_text(text, str(path))
    return text


#: A JSON string literal, closed or not (so that scanning stays linear on any input).
_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?', re.S)


def _check_meta_text(text: str, where: str) -> None:
    """Refuse meta JSON longer than MAX_META_CHARS or nested deeper than MAX_META_DEPTH."""
    if len(text) > MAX_META_CHARS:
        raise InvalidInput(
            "meta", f"{where}: {len(text)} characters, more than the limit of {MAX_META_CHARS}"
        )
    bare = _JSON_STRING.sub("", text).encode("ascii", "replace")
    c = np.frombuffer(bare, dtype=np.uint8)
    step = np.isin(c, (91, 123)).astype(np.int32) - np.isin(c, (93, 125)).astype(np.int32)
    depth = int(np.cumsum(step).max()) if step.size else 0
    if depth > MAX_META_DEPTH:
        raise InvalidInput(
            "meta", f"{where}: JSON nested {depth} levels deep, more than the limit of "
            f"{MAX_META_DEPTH}",
        )  # fmt: skip


def _validate(arrays: dict[str, np.ndarray], meta: TrajectoryMeta, where: str) -> None:
    t = arrays["t"]
    for name, arr in arrays.items():
        if not isinstance(arr, np.ndarray):
            raise InvalidInput(name, f"{where}: must be a numpy array")
        if arr.dtype == object:
            raise InvalidInput(name, f"{where}: object arrays are not allowed")
    if t.ndim != 1:
        raise InvalidInput("t", f"shape {t.shape}, expected (N,)")
    N = t.shape[0]
    if N > 1 and not np.all(np.diff(t) > 0):
        raise InvalidInput("t", "times must be strictly increasing")
    for name in ("t", "q", "v", "a"):
        if arrays[name].dtype.kind != "f" or not np.all(np.isfinite(arrays[name])):
            raise InvalidInput(name, f"{where}: must be finite floats")
    q, v, a, u, w, c = (arrays[k] for k in ("q", "v", "a", "u", "wrench", "contact"))
    if q.ndim != 2 or q.shape[0] != N:
        raise InvalidInput("q", f"shape {q.shape}, expected ({N}, nq)")
    if v.ndim != 2 or v.shape[0] != N or a.shape != v.shape:
        raise InvalidInput("v, a", f"shapes {v.shape}, {a.shape}, expected ({N}, nv) both")
    if u.ndim != 2 or u.shape[0] != N or u.dtype.kind != "f":
        raise InvalidInput("u", f"shape {u.shape} dtype {u.dtype}, expected ({N}, k) float")
    if c.ndim != 2 or c.shape[0] != N or c.dtype != bool:
        raise InvalidInput("contact", f"shape {c.shape} dtype {c.dtype}, expected ({N}, L) bool")
    L = c.shape[1]
    if w.shape != (N, L, 6) or w.dtype.kind != "f":
        raise InvalidInput("wrench", f"shape {w.shape}, expected ({N}, {L}, 6) float")
    if not isinstance(meta, TrajectoryMeta):
        raise InvalidInput(
            "meta",
            f"{where}: got {type(meta).__name__}; expected a TrajectoryMeta "
            "(TrajectoryMeta.from_json reads a dict)",
        )
    meta.check_arrays(n_legs=L, n_actuated=u.shape[1])

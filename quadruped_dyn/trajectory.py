"""Trajectory files: the ``.npz`` contract of ``docs/trajectory-file.md``.

One file holds exactly the arrays ``t, q, v, a, u, wrench, contact, meta``. ``meta`` is a 0-d
string holding JSON, read and written as a :class:`~quadruped_dyn.trajectory_meta.TrajectoryMeta`.
Files are read without pickle (``allow_pickle=False``) and every array's shape and dtype is
checked, so a file cannot smuggle in code or mismatched data. Writing is deterministic: the same
trajectory gives a bitwise identical file.

Infeasible samples carry NaN torques and wrenches (never torques presented as valid); their
indices and violated conditions are listed in ``meta.infeasible``.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from quadruped_dyn.contact import Violation
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import WRENCH_COMPONENTS
from quadruped_dyn.trajectory_meta import REQUIRED_META_KEYS, TrajectoryMeta
from quadruped_dyn.typing import BoolArray

__all__ = ["META_KEYS", "TRAJECTORY_KEYS", "Trajectory", "TrajectoryMeta"]

TRAJECTORY_KEYS = ("t", "q", "v", "a", "u", "wrench", "contact", "meta")

#: Keys that ``meta`` holds at least (``docs/trajectory-file.md``).
META_KEYS = REQUIRED_META_KEYS

#: Largest trajectory file read [bytes] (a 10-cycle, 1000-samples-per-cycle walk is ~20 MB).
MAX_TRAJECTORY_BYTES = 512 * 1024 * 1024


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
        """Write the ``.npz`` file (exactly the contract's arrays); returns the path."""
        path = Path(path)
        if path.suffix != ".npz":
            raise InvalidInput("path", f"{path}: trajectory files end in .npz")
        meta = self.meta.to_json_str()
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            path,
            t=self.t,
            q=self.q,
            v=self.v,
            a=self.a,
            u=self.u,
            wrench=self.wrench,
            contact=self.contact,
            meta=np.array(meta),
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory file written by :meth:`save` (no pickle; shapes checked).

        Raises:
            InvalidInput: Missing file, not an npz, missing or extra arrays, wrong shapes or
                dtypes, object arrays, a meta that is not JSON or fails
                :meth:`TrajectoryMeta.from_json` (the message names the key).
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidInput("path", f"{path}: no such trajectory file")
        if path.stat().st_size > MAX_TRAJECTORY_BYTES:
            raise InvalidInput("path", f"{path}: larger than {MAX_TRAJECTORY_BYTES} bytes")
        if not zipfile.is_zipfile(path):
            raise InvalidInput("path", f"{path}: not an .npz file")
        try:
            with np.load(path, allow_pickle=False) as npz:
                keys = set(npz.files)
                if keys != set(TRAJECTORY_KEYS):
                    raise InvalidInput(
                        "trajectory file",
                        f"{path}: arrays {sorted(keys)}, expected exactly {list(TRAJECTORY_KEYS)}",
                    )
                arrays = {k: npz[k] for k in TRAJECTORY_KEYS}
        except InvalidInput:
            raise
        except ValueError as exc:  # object arrays need pickle: refused
            raise InvalidInput("trajectory file", f"{path}: {exc}") from exc
        meta_arr = arrays.pop("meta")
        if meta_arr.shape != () or meta_arr.dtype.kind != "U":
            raise InvalidInput("meta", f"{path}: must be a 0-d string, got {meta_arr.dtype}")
        try:
            meta = TrajectoryMeta.from_json_str(str(meta_arr))
            return cls(**arrays, meta=meta)
        except InvalidInput as exc:
            raise InvalidInput(exc.name, f"{path}: {exc.problem}") from None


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

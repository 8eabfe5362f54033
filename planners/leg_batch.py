r"""Leg kinematics of many samples at once, for a level base (the walk planner's hot path).

:class:`LegBatch` does what :class:`planners.wholebody._LegIK` does one sample at a time —
Newton's method on each leg's own Jacobian, the singularity and joint-limit checks, and the
exact differential kinematics ``J_leg q̇_leg = ṗ_foot − ṗ_base`` and
``J_leg q̈_leg = p̈_foot − p̈_base − h(q, v)`` — on stacks of (sample, leg) pairs with numpy, so
that the Python cost is paid per Newton iteration of a whole cycle instead of per sample. The
Newton iterations, the pose and the rates also run compiled, one C call each for all pairs
(:mod:`planners._legs`, :data:`COMPILED_LEGS`; docs/performance.md, "Planning: the compiled
leg kinematics"); the numpy code is their reference and the path without a C compiler.

It is built only for the chains it reproduces exactly (:meth:`LegBatch.build` returns ``None``
otherwise and the planner keeps the per-sample path): every leg a chain of revolute joints
about their own x, y or z axis hanging from the base joint, with the foot frame on the last leg
joint, and a base whose level pose at position ``p`` places the base body at ``(I, c + p)``
with its translational velocity columns the identity on every foot (both checked against
Pinocchio at construction). The forward kinematics is the chain product of the joint
placements and axis rotations; the foot Jacobian's column of joint k is ``z_k × (p_f − p_k)``
(position) and ``z_k`` (orientation), world-aligned; the foot's classical acceleration drift
at zero joint and base acceleration and zero base angular velocity is the recursion

.. math::
    α_k = α_{k-1} + ω_{k-1} × \dot q_k z_k,\quad
    a_k = a_{k-1} + α_{k-1} × d_k + ω_{k-1} × (ω_{k-1} × d_k),\quad
    ω_k = ω_{k-1} + \dot q_k z_k

(``d_k`` from joint k−1 to joint k, the foot the last link).

``tests/test_leg_batch.py`` checks all three against Pinocchio's ``forwardKinematics``/
``getFrameJacobian``/``getFrameClassicalAcceleration`` and the rates against finite differences.

:meth:`LegBatch.held_feet_tangents` differentiates the rates along the motion that moves the
base with every foot held (the balancing sway's partials in :mod:`planners.wholebody`): the same
recursions in forward mode, on (3, K) rows, tested against central differences of the rates.

**Polished solves** (``polish=True``). Newton's method stops at the first iterate whose task
error is below ``IK_TOL`` (1e-12 m), which keeps a trace of the start: up to ~1e-11 rad in q and
~3e-10 in the accelerations between a leg solved from its standing pose and from the previous
sample's solution. A polished solve takes one more step from that iterate, which leaves an
error of ~C·e² + round-off (C of order 5 here): the root to round-off whatever the start. The
balancing sway's residuals use it, so that each Newton pass of the sway can start wherever is
cheapest (one pass, from the previous iterate's solution moved along the sway's tangent);
a plan's own solve is unpolished (the sequential solve's iterates, as before).
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from quadruped_dyn._compiled import load_compiled
from quadruped_dyn.exceptions import UnreachableTarget
from quadruped_dyn.robot import Robot

__all__ = ["COMPILED_LEGS", "IK_MAX_ITER", "IK_TOL", "SINGULAR_TOL", "LegBatch", "cross"]

IK_TOL = 1e-12  # [m, rad] Newton stops below this task error
IK_MAX_ITER = 50
IK_STEP_MAX = 0.3  # [rad] largest Newton step per joint
SINGULAR_TOL = 1e-4  # relative smallest singular value of a leg Jacobian called singular

#: The interface of :mod:`planners._legs` this module calls (its ``INTERFACE_VERSION``).
_LEGS_INTERFACE = 4


def _load_compiled_legs() -> ModuleType | None:
    """The compiled leg kinematics, or None where not built or built from another version.

    :func:`quadruped_dyn._compiled.load_compiled`: then the numpy path runs.
    """
    return load_compiled("planners._legs", _LEGS_INTERFACE, "the leg kinematics run in numpy")


_compiled_legs = _load_compiled_legs()

#: Run the batched leg kinematics compiled (:mod:`planners._legs`) when built: the IK's Newton
#: iterations, the chains' pose and the legs' rates. False: in numpy
#: (:meth:`LegBatch._newton_numpy`, :meth:`LegBatch._pose_plain` or
#: :meth:`LegBatch._pose_general`, :meth:`LegBatch.rates`' solves), the reference the compiled
#: code is tested against.
COMPILED_LEGS = _compiled_legs is not None

_AXES = {"RX": 0, "RY": 1, "RZ": 2}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def cross(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """Cross product of stacks of 3-vectors (a, b broadcast) along ``axis`` (negative).

    ``axis=-1``: vectors on the last axis, shape (..., 3); ``axis=-2``: stored as rows over K
    pairs, shape (..., 3, K) (the rows layout of :meth:`LegBatch.held_feet_tangents`).
    """
    at: tuple[Any, ...] = (slice(None),) * (-1 - axis)  # the axes after the vectors'
    i0: tuple[Any, ...] = (Ellipsis, 0, *at)
    i1: tuple[Any, ...] = (Ellipsis, 1, *at)
    i2: tuple[Any, ...] = (Ellipsis, 2, *at)
    a0, a1, a2 = a[i0], a[i1], a[i2]
    b0, b1, b2 = b[i0], b[i1], b[i2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=axis)


def _det3(A: np.ndarray) -> np.ndarray:
    """Determinants of a stack of 3x3 matrices (K, 3, 3), shape (K,)."""
    return (
        A[:, 0, 0] * (A[:, 1, 1] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 1])
        - A[:, 0, 1] * (A[:, 1, 0] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 0])
        + A[:, 0, 2] * (A[:, 1, 0] * A[:, 2, 1] - A[:, 1, 1] * A[:, 2, 0])
    )


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` [rad] (K,) about the coordinate axes ``axis`` (K,) ∈ {0, 1, 2}.

    Returns shape (K, 3, 3), the matrices of Pinocchio's ``JointModelRX/RY/RZ``.
    """
    K = angle.shape[0]
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((K, 3, 3))
    idx = np.arange(K)
    i = axis
    j = (axis + 1) % 3
    k = (axis + 2) % 3
    R[idx, i, i] = 1.0
    R[idx, j, j] = c
    R[idx, k, k] = c
    R[idx, j, k] = -s
    R[idx, k, j] = s
    return R


class _Pose:
    """Forward kinematics of K (sample, leg) chains: joint frames, foot frame, task Jacobian.

    Attributes:
        p: Joint origins in the world [m], shape (K, n, 3).
        z: Joint axes in the world, shape (K, n, 3).
        foot: Foot positions [m], shape (K, 3).
        Rf: Foot frame rotations, shape (K, 3, 3).
        J: Task Jacobians (rows: position, then the sole's x and y tilt rates for 5 rows),
            shape (K, r, n).
    """

    __slots__ = ("J", "_Rf", "foot", "p", "z")

    def __init__(self, p, z, foot, Rf, J):
        self.p, self.z, self.foot, self._Rf, self.J = p, z, foot, Rf, J

    @property
    def Rf(self) -> np.ndarray:
        """Foot frame rotations (K, 3, 3), formed on first use (point feet's IK needs none)."""
        if callable(self._Rf):
            self._Rf = self._Rf()
        return self._Rf


class LegBatch:
    """Batched leg inverse and differential kinematics of a robot with a level base.

    Use :meth:`build`; arrays are in robot leg order, the world frame, SI units.
    """

    def __init__(self, robot: Robot, rows: int, chains: list[list[int]], base: tuple):
        model = robot.model
        self.robot = robot
        self.legs = list(robot.legs)
        self.L = len(self.legs)
        self.n = len(chains[0])
        self.r = rows  # task rows per leg: 3 (point foot) or 5 (level sole)
        self.R0, self.c0, self.u, self.w = base  # base body placement at p = 0: (I, c0)
        # base velocity column c moves a foot at r (from the base body) by u[c] + w[c] × r
        eye = np.eye(6)
        self.free_base = self.u.shape[0] == 6 and bool(
            max(np.max(np.abs(self.u - eye[:, :3])), np.max(np.abs(self.w - eye[:, 3:]))) < 1e-12
        )  # a free flyer's twist (v, ω) at the base origin, world-aligned
        L, n = self.L, self.n
        self.Rp = np.empty((L, n, 3, 3))  # joint placements in their parent
        self.tp = np.empty((L, n, 3))
        self.ax = np.empty((L, n), dtype=np.intp)  # rotation axis index
        self.unit = np.zeros((L, n, 3))  # the axis as a vector
        for li, chain in enumerate(chains):
            for k, jid in enumerate(chain):
                M = model.jointPlacements[jid]
                self.Rp[li, k], self.tp[li, k] = M.rotation, M.translation
                self.ax[li, k] = _AXES[model.joints[jid].shortname()[-2:]]
                self.unit[li, k, self.ax[li, k]] = 1.0
        # per joint position: the axis shared by every leg's joint with an identity placement
        self._plain = [
            int(self.ax[0, k])
            if (self.ax[:, k] == self.ax[0, k]).all() and (self.Rp[:, k] == np.eye(3)).all()
            else None
            for k in range(n)
        ]
        self.Rf = np.empty((L, 3, 3))
        self.tf = np.empty((L, 3))
        for li, fid in enumerate(robot.foot_frame_ids):
            F = model.frames[int(fid)].placement
            self.Rf[li], self.tf[li] = F.rotation, F.translation
        # the compiled kinematics' constants: the sole's z axis in the last joint frame, the axes
        # and which placements turn the frame
        self._rfz = np.ascontiguousarray(self.Rf[:, :, 2])
        self._axes = np.ascontiguousarray(self.ax, dtype=np.int64)
        self._placed = (self.Rp != np.eye(3)).any(axis=(2, 3)).astype(np.uint8)
        self.qidx = np.array(
            [[model.joints[j].idx_q for j in chain] for chain in chains], dtype=np.intp
        )
        self.vidx = np.array(
            [[model.joints[j].idx_v for j in chain] for chain in chains], dtype=np.intp
        )
        self.lo = model.lowerPositionLimit[self.qidx]
        self.hi = model.upperPositionLimit[self.qidx]

    @classmethod
    def build(cls, robot: Robot) -> LegBatch | None:
        """The batch of a robot it reproduces exactly (module docstring), else ``None``."""
        model = robot.model
        if robot.base not in ("paper", "free_flyer") or len(robot.legs) == 0:
            return None
        chains = [[robot.joint_id(j) for j in robot.leg_joints[leg]] for leg in robot.legs]
        n = len(chains[0])
        if n not in (3, 5) or any(len(c) != n for c in chains):
            return None
        base_id = int(model.parents[chains[0][0]])
        for chain, fid in zip(chains, robot.foot_frame_ids, strict=True):
            parents = [base_id, *chain[:-1]]
            if [int(model.parents[j]) for j in chain] != parents:
                return None
            if any(model.joints[j].shortname()[-2:] not in _AXES for j in chain):
                return None
            if any(not model.joints[j].shortname().startswith("JointModelR") for j in chain):
                return None
            if int(model.frames[int(fid)].parentJoint) != chain[-1]:
                return None
        base = cls._level_base(robot, base_id)
        if base is None:
            return None
        return cls(robot, 5 if n == 5 else 3, chains, base)

    @staticmethod
    def _level_base(robot: Robot, base_id: int) -> tuple[np.ndarray, ...] | None:
        """``(R0, c0, u, w)`` of a level base, or None where it does not hold.

        The base body sits at ``(R0, c0 + p)`` for a level base at position p with
        ``R0 = I``, and base velocity column c moves a foot at ``r`` from the base body by
        ``u[c] + w[c] × r`` (linear) and ``w[c]`` (angular), the three translational columns
        being the identity. Checked on every foot at two base positions and a bent leg.
        """
        from planners.wholebody import _set_base

        model, data = robot.model, robot.model.createData()
        nb = robot.n_base_v
        q = robot.neutral()
        q[nb + 1 :] += 0.3  # the leg joints bent (free flyer: nq = nv + 1)
        out = []
        for p in (np.zeros(3), np.array([0.31, -0.17, 0.23])):
            _set_base(robot, q, p)
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            M = data.oMi[base_id]
            cols = []
            for fid in robot.foot_frame_ids:
                J = pin.getFrameJacobian(model, data, int(fid), _LWA)[:, :nb]
                if np.max(np.abs(J[:, :3] - np.eye(6, 3))) > 1e-14:
                    return None
                w = J[3:].T  # (nb, 3)
                r = data.oMf[int(fid)].translation - M.translation
                cols.append((J[:3].T - cross(w, r), w))
            out.append((M.rotation.copy(), M.translation - p, cols))
        (R0, c0, cols0), (R1, c1, cols1) = out
        if np.max(np.abs(R0 - np.eye(3))) > 0 or np.max(np.abs(R1 - R0)) > 0:
            return None
        if np.max(np.abs(c1 - c0)) > 1e-14:
            return None
        u, w = cols0[0]
        for uf, wf in cols0 + cols1:
            if max(np.max(np.abs(uf - u)), np.max(np.abs(wf - w))) > 1e-13:
                return None
        return R0, c0, u, w

    # ------------------------------------------------------------------ forward kinematics
    def _pose(self, qleg: np.ndarray, base: np.ndarray, leg: np.ndarray) -> _Pose:
        """Chains of the pairs: joint angles (K, n), base positions (K, 3), leg indices (K,)."""
        if COMPILED_LEGS:
            return self._pose_compiled(qleg, base, leg)
        if None in self._plain:
            return self._pose_general(qleg, base, leg)
        return self._pose_plain(qleg, base, leg)

    def _pose_compiled(self, qleg: np.ndarray, base: np.ndarray, leg: np.ndarray) -> _Pose:
        """:meth:`_pose` by :mod:`planners._legs`, for every chain.

        The products and sums of :meth:`_pose_plain` (and of :meth:`_pose_general` where a
        placement turns the frame); sin and cos are the C library's (tests/test_legs_kernel.py).
        """
        assert _compiled_legs is not None
        K, n, r = qleg.shape[0], self.n, self.r
        P, Z = np.empty((K, n, 3)), np.empty((K, n, 3))
        foot, R, J = np.empty((K, 3)), np.empty((K, 3, 3)), np.empty((K, r, n))
        _compiled_legs.pose(
            K,
            n,
            self.L,
            r,
            *self._chain(base, leg),
            np.ascontiguousarray(qleg, dtype=float),
            P,
            Z,
            foot,
            R,
            J,
        )
        Rf_leg = self.Rf[leg]
        return _Pose(P, Z, foot, lambda: R @ Rf_leg, J)

    def _chain(self, base: np.ndarray, leg: np.ndarray) -> tuple[np.ndarray, ...]:
        """The chains' arguments of :mod:`planners._legs`' ``newton`` and ``pose``, in order."""
        return (
            np.ascontiguousarray(base, dtype=float),
            self.c0,
            self.tp,
            self.tf,
            self.Rp,
            self._placed,
            np.ascontiguousarray(leg, dtype=np.int64),
            self._axes,
        )

    def _pose_plain(self, qleg: np.ndarray, base: np.ndarray, leg: np.ndarray) -> _Pose:
        """:meth:`_pose` of chains whose joints all have identity placements and shared axes.

        The frame's world columns are kept as (3, K) arrays, so that each joint rotates two of
        them with four products on contiguous rows (the same products and sums as
        :meth:`_pose_general`'s, bitwise equal results, ~30 % fewer numpy calls and copies).
        """
        K, n = qleg.shape
        tp = self.tp[leg]
        cos, sin = np.cos(qleg.T), np.sin(qleg.T)  # (n, K)
        cols = list(np.eye(3)[:, :, None])  # R0 = I (checked in build): column j is e_j
        t = (base + self.c0 + tp[:, 0]).T  # (3, K)
        P = np.empty((n, 3, K))
        Z = np.empty((n, 3, K))
        for k in range(n):
            if k:
                tk = tp[:, k].T
                t = t + (cols[0] * tk[0] + cols[1] * tk[1] + cols[2] * tk[2])
            i = self._plain[k]
            assert i is not None  # _pose sends only plain chains here
            j, m = (i + 1) % 3, (i + 2) % 3
            c, s = cos[k], sin[k]
            Z[k] = cols[i]
            cj, cm = cols[j], cols[m]
            cols[j] = c * cj + s * cm
            cols[m] = c * cm - s * cj
            P[k] = t
        tf = self.tf[leg].T
        foot = t + (cols[0] * tf[0] + cols[1] * tf[1] + cols[2] * tf[2])
        Rf_leg = self.Rf[leg]

        def Rf() -> np.ndarray:
            return np.stack(cols, axis=-1).transpose(1, 0, 2) @ Rf_leg

        d = foot - P  # (n, 3, K)
        Jt = np.empty((self.r, n, K))  # foot Jacobian columns z_k × (p_f − p_k), then z_k's x, y
        Jt[0] = Z[:, 1] * d[:, 2] - Z[:, 2] * d[:, 1]
        Jt[1] = Z[:, 2] * d[:, 0] - Z[:, 0] * d[:, 2]
        Jt[2] = Z[:, 0] * d[:, 1] - Z[:, 1] * d[:, 0]
        if self.r == 5:
            Jt[3:] = Z[:, :2].transpose(1, 0, 2)
        J = np.ascontiguousarray(Jt.transpose(2, 0, 1))
        return _Pose(P.transpose(2, 0, 1), Z.transpose(2, 0, 1), foot.T, Rf, J)

    def _pose_general(self, qleg: np.ndarray, base: np.ndarray, leg: np.ndarray) -> _Pose:
        """:meth:`_pose` of any chain of RX/RY/RZ joints (placement rotations, mixed axes)."""
        K, n = qleg.shape
        R = np.broadcast_to(self.R0, (K, 3, 3))
        t = base + self.c0
        p = np.empty((K, n, 3))
        z = np.empty((K, n, 3))
        Rp, tp, ax, unit = self.Rp[leg], self.tp[leg], self.ax[leg], self.unit[leg]
        cos, sin = np.cos(qleg)[:, :, None], np.sin(qleg)[:, :, None]
        for k in range(n):
            # R0 = I (checked in build): the first joint's parent frame is the base's
            t = t + (tp[:, 0] if k == 0 else np.einsum("kij,kj->ki", R, tp[:, k]))
            i = self._plain[k]
            if i is None:  # general: a placement rotation or axes differing between legs
                R = R @ Rp[:, k]
                z[:, k] = np.einsum("kij,kj->ki", R, unit[:, k])
                R = R @ _axis_rotations(ax[:, k], qleg[:, k])
            else:  # identity placement, axis i on every leg: rotate two columns of R
                c, s = cos[:, k], sin[:, k]
                cj, ck = R[:, :, (i + 1) % 3], R[:, :, (i + 2) % 3]
                z[:, k] = R[:, :, i]
                R = np.array(R)
                R[:, :, (i + 1) % 3] = c * cj + s * ck
                R[:, :, (i + 2) % 3] = c * ck - s * cj
            p[:, k] = t
        foot = t + np.einsum("kij,kj->ki", R, self.tf[leg])
        Rf = R @ self.Rf[leg]
        J = np.empty((K, self.r, n))
        J[:, :3] = np.swapaxes(cross(z, foot[:, None, :] - p), 1, 2)
        if self.r == 5:
            J[:, 3:] = np.swapaxes(z[:, :, :2], 1, 2)
        return _Pose(p, z, foot, Rf, J)

    def _error(self, pose: _Pose, target: np.ndarray) -> np.ndarray:
        """Task error (K, r): target − foot, then ``z_sole × e_z``'s x, y (level sole)."""
        e = target - pose.foot
        if self.r == 3:
            return e
        zs = pose.Rf[:, :, 2]
        return np.concatenate([e, zs[:, 1:2], -zs[:, 0:1]], axis=1)

    # ------------------------------------------------------------------ inverse kinematics
    def solve(
        self,
        q0: np.ndarray,
        targets: np.ndarray,
        t: np.ndarray,
        *,
        check: bool = True,
        polish: bool = False,
    ) -> tuple[np.ndarray, _Pose]:
        """Leg joint angles of every sample putting each foot at its target with a level sole.

        Per (sample, leg) the Newton iteration of ``_LegIK.solve`` (the same step, 0.3 rad step
        limit, tolerance and iteration limit), all pairs at once.

        Args:
            q0: Initial guesses with the base poses set (level), shape (M, nq).
            targets: Foot positions [m], shape (M, L, 3).
            t: Sample times [s], shape (M,) (named in errors).
            check: Whether to raise for unreachable targets (else the iterates are returned).
            polish: One more Newton step from the iterate below the tolerance (module
                docstring, "polished solves"): the solution to round-off, whatever the start.

        Returns:
            The configurations (M, nq) and the pose of the solution (pairs sample-major).

        Raises:
            UnreachableTarget: The first sample (in time) whose leg did not converge, is
                singular or beyond its joint limits, as ``_LegIK.solve`` says it.
        """
        M, L = q0.shape[0], self.L
        q = np.array(q0, dtype=float)
        leg = np.tile(np.arange(L, dtype=np.int64), M)
        base = np.repeat(q[:, :3], L, axis=0)
        tg = np.ascontiguousarray(np.asarray(targets, dtype=float).reshape(M * L, 3))
        qleg = q[:, self.qidx].reshape(M * L, self.n)
        left = np.full(M * L, IK_MAX_ITER, dtype=np.int64)  # Newton steps each pair may take
        if COMPILED_LEGS:
            active = self._newton_compiled(qleg, base, leg, tg, left, polish)
        else:
            active = np.arange(M * L)
        if active.size:
            self._newton_numpy(qleg, base, leg, tg, active, left, polish)
        pose = self._pose(qleg, base, leg)
        q[:, self.qidx] = qleg.reshape(M, L, self.n)
        if check:
            self._check(q, pose, tg, t)
        return q, pose

    def _newton_numpy(
        self,
        qleg: np.ndarray,
        base: np.ndarray,
        leg: np.ndarray,
        tg: np.ndarray,
        active: np.ndarray,
        left: np.ndarray,
        polish: bool,
    ) -> None:
        """The Newton iterations of the pairs ``active`` in numpy, all at once, in place.

        Each pair takes at most ``left`` more steps (counted down here). Plain: a pair stops at
        the first iterate whose task error is below ``IK_TOL``; polished: every iterate steps,
        the first below the tolerance for the last time.

        Args:
            qleg: Joint angles [rad] of all K pairs, shape (K, n) (updated).
            base: Base positions [m], shape (K, 3).
            leg: Leg indices, shape (K,).
            tg: Foot targets [m], shape (K, 3).
            active: The pairs to iterate (indices into K).
            left: Steps left per pair, shape (K,) (updated).
            polish: Polished solves (:meth:`solve`).
        """
        while active.size:
            pose = self._pose(qleg[active], base[active], leg[active])
            err = self._error(pose, tg[active])
            keep = np.max(np.abs(err), axis=1) >= IK_TOL
            if not polish:  # the pairs below the tolerance are done before their step
                if not keep.any():
                    return
                active, J, err = active[keep], pose.J[keep], err[keep]
                keep = np.ones(active.size, dtype=bool)
            else:
                J = pose.J
            qleg[active] += self._steps(J, err)
            left[active] -= 1
            active = active[keep & (left[active] > 0)]

    def _newton_compiled(
        self,
        qleg: np.ndarray,
        base: np.ndarray,
        leg: np.ndarray,
        tg: np.ndarray,
        left: np.ndarray,
        polish: bool,
    ) -> np.ndarray:
        """:meth:`_newton_numpy` of every pair by :mod:`planners._legs`.

        Returns:
            The pairs the compiled iterations left to numpy (an LU step it does not take:
            an exactly singular Jacobian, or a step beyond 1e6 rad or not finite, where
            :meth:`_steps` takes ``lstsq``'s), with ``left`` their steps left.
        """
        assert _compiled_legs is not None
        K, n = qleg.shape
        q = np.ascontiguousarray(qleg)
        iters = np.empty(K, dtype=np.int64)
        status = np.empty(K, dtype=np.uint8)
        _compiled_legs.newton(
            K,
            n,
            self.L,
            self.r,
            *self._chain(base, leg),
            tg,
            self._rfz,
            q,
            iters,
            status,
            IK_TOL,
            IK_MAX_ITER,
            IK_STEP_MAX,
            polish,
        )
        qleg[:] = q
        left -= iters
        return np.flatnonzero(status == 2)

    @staticmethod
    def _steps(J: np.ndarray, err: np.ndarray) -> np.ndarray:
        """Newton steps (K, n) of ``_LegIK._leg_step`` for Jacobians (K, r, n), errors (K, r).

        LU; ``lstsq`` where LU fails or its step exceeds 1e6 rad; then at most 0.3 rad per joint.
        """
        try:
            dq = np.linalg.solve(J, err[..., None])[..., 0]
        except np.linalg.LinAlgError:
            dq = np.full(err.shape, np.nan)
            for k in range(J.shape[0]):
                try:
                    dq[k] = np.linalg.solve(J[k], err[k])
                except np.linalg.LinAlgError:
                    pass
        step = np.max(np.abs(dq), axis=1)
        for k in np.flatnonzero(~(step <= 1e6)).tolist():  # also NaN
            dq[k] = np.linalg.lstsq(J[k], err[k], rcond=None)[0]
            step[k] = np.max(np.abs(dq[k]))
        big = step > IK_STEP_MAX
        dq[big] *= (IK_STEP_MAX / step[big])[:, None]
        return dq

    def _check(self, q: np.ndarray, pose: _Pose, tg: np.ndarray, t: np.ndarray) -> None:
        """Raise for the first sample with a foot off target, a singular leg or a joint limit."""
        L = self.L
        e = np.max(np.abs(self._error(pose, tg)), axis=1)
        # σ_min / σ_max ≥ |det J| / ‖J‖_F^n (σ_min σ_max^(n-1) ≥ |det|, σ_max ≤ ‖J‖_F): only
        # the legs this bound does not clear (with a factor 2 for round-off) need more. Then
        # σ_min / σ_max ≥ 1 / (‖J⁻¹‖_F ‖J‖_F) (σ_min = 1 / ‖J⁻¹‖_2), which clears every leg of
        # condition number below ~1 / (2 n SINGULAR_TOL) (the n^(n/2) of the first bound is what
        # leaves all of a 5-joint leg's pairs to it); only what neither clears takes its SVD.
        J = pose.J
        n = J.shape[2]
        fro2 = np.einsum("kij,kij->k", J, J)
        det = _det3(J) if n == 3 else np.linalg.det(J)
        doubt = np.flatnonzero(~(np.abs(det) >= 2 * SINGULAR_TOL * fro2 ** (n / 2)))
        if doubt.size:
            try:
                Ji = np.linalg.inv(J[doubt])
                bound = 1.0 / np.sqrt(np.einsum("kij,kij->k", Ji, Ji) * fro2[doubt])
            except np.linalg.LinAlgError:  # an exactly singular leg among them
                bound = np.zeros(doubt.size)
            doubt = doubt[~(bound >= 2 * SINGULAR_TOL)]
        sv = np.ones((J.shape[0], n))
        if doubt.size:
            sv[doubt] = np.linalg.svd(J[doubt], compute_uv=False)
        singular = sv[:, -1] < SINGULAR_TOL * sv[:, 0]
        qleg = q[:, self.qidx]
        outside = ((qleg < self.lo - 1e-9) | (qleg > self.hi + 1e-9)).any(axis=2).reshape(-1)
        bad = (e > 1e-9) | singular | outside
        if not bad.any():
            return
        i = int(np.flatnonzero(bad)[0]) // L
        for k in range(i * L, (i + 1) * L):  # the per-sample order: legs, then the checks
            args = (self.legs[k - i * L], float(t[i]), tg[k])
            if e[k] > 1e-9:
                raise UnreachableTarget(
                    *args, f"inverse kinematics did not converge (error {e[k]:.2e} m)"
                )
            if singular[k]:
                raise UnreachableTarget(
                    *args, f"singular leg pose (relative sigma_min {sv[k, -1] / sv[k, 0]:.2e})"
                )
            if outside[k]:
                raise UnreachableTarget(*args, "joint limits exceeded")

    # ------------------------------------------------------------- differential kinematics
    def pose(self, q: np.ndarray) -> _Pose:
        """The pose of configurations q (M, nq) with level bases (pairs sample-major)."""
        M, L = q.shape[0], self.L
        return self._pose(
            q[:, self.qidx].reshape(M * L, self.n),
            np.repeat(q[:, :3], L, axis=0),
            np.tile(np.arange(L), M),
        )

    def base_block(self, pose: _Pose, base: np.ndarray) -> np.ndarray:
        """Foot position rows of the base Jacobian columns, shape (K, 3, nb).

        Args:
            pose: The pose of K (sample, leg) pairs.
            base: The base positions of the pairs [m], shape (K, 3).
        """
        r = pose.foot - (base + self.c0)
        return np.swapaxes(self.u[None] + cross(self.w[None], r[:, None, :]), 1, 2)

    def rates(
        self,
        pose: _Pose,
        v: np.ndarray,
        a: np.ndarray,
        foot_v: np.ndarray,
        foot_a: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Leg joint velocities and accelerations of every sample (in place in v, a).

        Args:
            pose: The pose of the samples (:meth:`solve` or :meth:`pose`).
            v: Velocities with the base part set (translation; base angular rates zero),
                shape (M, nv); the leg part is written.
            a: Accelerations likewise, shape (M, nv).
            foot_v: Foot velocities [m/s], shape (M, L, 3) (soles keep their orientation).
            foot_a: Foot accelerations [m/s²], shape (M, L, 3).

        Returns:
            ``(v, a)``, the same arrays.
        """
        M, L, n, r = v.shape[0], self.L, self.n, self.r
        task = np.zeros((M * L, r))
        task[:, :3] = (np.asarray(foot_v, dtype=float) - v[:, None, :3]).reshape(M * L, 3)
        if COMPILED_LEGS and self._rates_compiled(pose, v, a, task, foot_a):
            return v, a
        qd = np.linalg.solve(pose.J, task[..., None])[..., 0]
        v[:, self.vidx] = qd.reshape(M, L, n)
        drift = self._drift(pose, qd)
        task[:] = 0.0
        task[:, :3] = (np.asarray(foot_a, dtype=float) - a[:, None, :3]).reshape(M * L, 3)
        task -= drift[:, :r]
        a[:, self.vidx] = np.linalg.solve(pose.J, task[..., None])[..., 0].reshape(M, L, n)
        return v, a

    def _rates_compiled(
        self, pose: _Pose, v: np.ndarray, a: np.ndarray, task_v: np.ndarray, foot_a: np.ndarray
    ) -> bool:
        """:meth:`rates` by :mod:`planners._legs` (one LU per pair for both solves).

        Returns:
            False, with v and a untouched, where a pair's Jacobian is exactly singular: numpy's
            solve then raises as it always did.
        """
        assert _compiled_legs is not None
        M, L, n, r = v.shape[0], self.L, self.n, self.r
        K = M * L
        task_a = np.zeros((K, r))
        task_a[:, :3] = (np.asarray(foot_a, dtype=float) - a[:, None, :3]).reshape(K, 3)
        qd, qdd = np.empty((K, n)), np.empty((K, n))
        status = np.empty(K, dtype=np.uint8)
        _compiled_legs.rates(
            K,
            n,
            r,
            np.ascontiguousarray(pose.p, dtype=float),
            np.ascontiguousarray(pose.z, dtype=float),
            np.ascontiguousarray(pose.foot, dtype=float),
            np.ascontiguousarray(pose.J, dtype=float),
            task_v,
            task_a,
            qd,
            qdd,
            status,
        )
        if status.any():
            return False
        v[:, self.vidx] = qd.reshape(M, L, n)
        a[:, self.vidx] = qdd.reshape(M, L, n)
        return True

    def _drift(self, pose: _Pose, qd: np.ndarray) -> np.ndarray:
        """Classical foot acceleration (linear, angular) at zero accelerations, shape (K, 6)."""
        K, n = qd.shape
        w = np.zeros((K, 3))
        alpha = np.zeros((K, 3))
        acc = np.zeros((K, 3))
        for k in range(n):
            wz = qd[:, k, None] * pose.z[:, k]
            if k:
                d = pose.p[:, k] - pose.p[:, k - 1]
                acc = acc + cross(alpha, d) + cross(w, cross(w, d))
                alpha = alpha + cross(w, wz)
            w = w + wz
        d = pose.foot - pose.p[:, n - 1]
        acc = acc + cross(alpha, d) + cross(w, cross(w, d))
        return np.concatenate([acc, alpha], axis=1)

    # --------------------------------------------------------- derivatives with the feet held
    def held_feet_tangents(
        self, pose: _Pose, v: np.ndarray, a: np.ndarray, base: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        r"""The motion moving the base with every foot held, and the leg rates' rates along it.

        ``s``: base translation ``base`` and leg joints ``s_leg = −J⁻¹ base`` (``J s_leg +
        base = 0``: every foot, and a level sole, stays put to first order). Differentiating
        :meth:`rates`' ``J q̇ = ṗ_f − ṗ_b`` and ``J q̈ + h(q, q̇) = p̈_f − p̈_b`` (implicit function
        theorem, feet's rates and the base's acceleration fixed):

        * q moved along s: ``J δq̇ = −δJ q̇`` and ``J δq̈ = −δJ q̈ − δh`` (``δJ``, ``δh`` the
          Jacobian's and the drift's rates along s: :meth:`_tangent_chain`,
          :meth:`_drift_tangent`);
        * the base velocity moved by ``base``: ``δq̇ = s_leg`` (the same system) and
          ``J δq̈ = −δh`` with q fixed (``h`` does not depend on the base's translational
          velocity).

        Args:
            pose: The pose of M samples (pairs sample-major), level bases.
            v: Their velocities, shape (M, nv), as :meth:`rates` gives.
            a: Their accelerations, shape (M, nv), likewise.
            base: The base translation [m] per sample (world), shape (M, 3).

        Returns:
            ``(s, δv, δa, δa_v, δp_f)``: s (M, nv) per unit of motion; along it the rates
            δv, δa (M, nv, zero base parts); δa_v (M, nv), the accelerations' rate per unit
            velocity change s; δp_f (M L, 3), the feet's rate (zero to round-off).
        """
        M, L, n, r = v.shape[0], self.L, self.n, self.r
        K = M * L
        Ji = _inverse_rows(pose.J)  # (n, r, K): J⁻¹'s entries as rows over the pairs
        b = np.repeat(base, L, axis=0).T  # (3, K)
        s_leg = -(Ji[:, :3] * b).sum(axis=1)  # (n, K)
        P, Z, F = pose.p.transpose(1, 2, 0), pose.z.transpose(1, 2, 0), pose.foot.T
        dP, dZ, dF, C = self._tangent_chain(P, Z, F, b, s_leg)
        qd = v[:, self.vidx].reshape(K, n).T
        qdd = a[:, self.vidx].reshape(K, n).T

        def apply(rhs: np.ndarray) -> np.ndarray:  # J⁻¹ rhs, rhs (r, K)
            return (Ji * rhs).sum(axis=1)

        def times_dJ(x: np.ndarray) -> np.ndarray:  # δJ x (r, K) for leg rates x (n, K)
            out = (C * x[:, None]).sum(axis=0)
            if r == 5:
                out = np.concatenate([out, (dZ[:, :2] * x[:, None]).sum(axis=0)])
            return out

        dqd = apply(-times_dJ(qd))
        zero = np.zeros_like
        both = (  # q moved (pose tangent, δq̇), then the velocity moved (pose fixed, s_leg)
            np.concatenate([P, P], axis=-1),
            np.concatenate([Z, Z], axis=-1),
            np.concatenate([F, F], axis=-1),
            np.concatenate([dP, zero(dP)], axis=-1),
            np.concatenate([dZ, zero(dZ)], axis=-1),
            np.concatenate([dF, zero(dF)], axis=-1),
            np.concatenate([qd, qd], axis=-1),
            np.concatenate([dqd, s_leg], axis=-1),
        )
        dh = self._drift_tangent(*both)[:r]
        dqdd = apply(-dh[:, :K] - times_dJ(qdd))
        dqdd_v = apply(-dh[:, K:])
        out = [np.zeros_like(v) for _ in range(4)]
        out[0][:, :3] = base
        for o, x in zip(out, (s_leg, dqd, dqdd, dqdd_v), strict=True):
            o[:, self.vidx] = x.T.reshape(M, L, n)
        return (*out, dF.T)

    @staticmethod
    def _tangent_chain(P, Z, F, b, s_leg) -> tuple[np.ndarray, ...]:
        """Rates of joint origins, axes and feet along s, and the Jacobian columns' rates.

        Rows layout: P, Z (n, 3, K), F (3, K), b (3, K) the base's translation, s_leg (n, K).
        With ``Ω_k = Σ_{j<k} s_j z_j`` the rate of turn of joint k's parent link (the base does
        not turn): ``δz_k = Ω_k × z_k``, ``δp_k = δp_{k−1} + Ω_k × (p_k − p_{k−1})`` (``δp_0 =
        b``), ``δp_f = δp_{n−1} + Ω_n × (p_f − p_{n−1})``, and the position rows' columns
        ``δ(z_k × (p_f − p_k)) = δz_k × (p_f − p_k) + z_k × (δp_f − δp_k)``.

        Returns:
            ``(δP, δZ, δF, δC)``, shapes (n, 3, K), (n, 3, K), (3, K), (n, 3, K).
        """
        n = P.shape[0]
        dP, dZ = np.empty_like(P), np.empty_like(Z)
        om = np.zeros_like(F)
        prev = b
        for k in range(n):
            dZ[k] = cross(om, Z[k], axis=-2)
            if k:
                prev = prev + cross(om, P[k] - P[k - 1], axis=-2)
            dP[k] = prev
            om = om + s_leg[k] * Z[k]
        dF = prev + cross(om, F - P[n - 1], axis=-2)
        dC = cross(dZ, F - P, axis=-2) + cross(Z, dF - dP, axis=-2)
        return dP, dZ, dF, dC

    @staticmethod
    def _drift_tangent(P, Z, F, dP, dZ, dF, qd, dqd) -> np.ndarray:
        """Rate (6, K) of :meth:`_drift` (linear, angular): its recursion in forward mode.

        Rows layout as :meth:`_tangent_chain`: the pose P, Z, F and its rates dP, dZ, dF, the
        leg rates qd (n, K) and their rate dqd (n, K).
        """
        n = P.shape[0]
        w, alpha, acc = (np.zeros_like(F) for _ in range(3))
        dw, dalpha, dacc = (np.zeros_like(F) for _ in range(3))
        for k in range(n + 1):
            if k:  # the link from joint k − 1 to joint k (the foot for k = n)
                d = (F if k == n else P[k]) - P[k - 1]
                dd = (dF if k == n else dP[k]) - dP[k - 1]
                wd = cross(w, d, axis=-2)
                dacc = (
                    dacc
                    + cross(dalpha, d, axis=-2)
                    + cross(alpha, dd, axis=-2)
                    + cross(dw, wd, axis=-2)
                    + cross(w, cross(dw, d, axis=-2) + cross(w, dd, axis=-2), axis=-2)
                )
                acc = acc + cross(alpha, d, axis=-2) + cross(w, wd, axis=-2)
            if k == n:
                break
            wz = qd[k] * Z[k]
            dwz = dqd[k] * Z[k] + qd[k] * dZ[k]
            if k:
                dalpha = dalpha + cross(dw, wz, axis=-2) + cross(w, dwz, axis=-2)
                alpha = alpha + cross(w, wz, axis=-2)
            w, dw = w + wz, dw + dwz
        return np.concatenate([dacc, dalpha])


def _inverse_rows(J: np.ndarray) -> np.ndarray:
    """Inverses of square task Jacobians J (K, n, n) as rows, shape (n, n, K).

    3 x 3: the adjugate over the determinant (entries as rows over the K pairs, a fraction of
    ``np.linalg.inv``'s cost; the legs are checked non-singular, so this is J⁻¹ to round-off
    times the condition number); else ``np.linalg.inv``.
    """
    if J.shape[1:] != (3, 3):
        return np.linalg.inv(J).transpose(1, 2, 0)
    (a, b, c), (d, e, f), (g, h, i) = J.transpose(1, 2, 0)
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    adj = np.array(
        (
            (A, c * h - b * i, b * f - c * e),
            (B, a * i - c * g, c * d - a * f),
            (C, b * g - a * h, a * e - b * d),
        )
    )
    return adj / (a * A + b * B + c * C)

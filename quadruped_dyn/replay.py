r"""Exact replay: integrate the constrained forward dynamics driven by the computed torques alone.

The torques of a trajectory are computed so that the planned accelerations satisfy eq. (2) with
the stance feet held (eq. 31-32). Conversely, the planned motion must be *the* solution of the
forward dynamics

.. math::  A(x)\,\ddot x = C u(t) + g(x, \dot x) + E^T f, \qquad E \ddot x + h = 0

started from the planned initial state, with the same stance feet held as bilateral contacts (the
constraint rows ``E`` and drift ``h`` of :func:`quadruped_dyn.dynamics.compute_terms`, same
contact model). :func:`replay` integrates it with a small fixed step and compares the result with
the plan: the tracking errors of base and joints and the contact wrench ``f`` must vanish as the
step shrinks, at the order of the scheme. The forward dynamics is Pinocchio's KKT solve
``pin.forwardDynamics(model, data, q, v, C u, E, h)`` (exact Coriolis terms); the configuration is
integrated on the manifold with ``pin.integrate``.

Contact switching follows the trajectory's stance flags. A contact phase is a maximal run of
samples with the same flags; it starts at its first sample (a sample on a touch-down belongs to
the stance that begins there, as in :mod:`planners.gaits`) and ends at the first sample of the
next phase. At a phase start the legs that touch down are added to the held contacts where the
foot *is* (the constraint acts on accelerations, so the foot stays where it lands) and a plastic
impact (``pin.impulseDynamics``, restitution 0) removes the velocity of every held foot: in the
plan the swinging foot lands at rest, so this impulse is as small as the tracking error. No
Baumgarte stabilization is used: the drift of a held foot is an integration error of the same
order as the scheme, and :attr:`TrackingErrors.foot_max` reports it.

Schemes. ``"euler"``: semi-implicit (symplectic) Euler, ``v⁺ = v + dt a(q, v, t)``,
``q⁺ = q ⊕ dt v⁺``, order 1. ``"rk4"``: the classical Runge-Kutta scheme on the manifold (stage
states ``q ⊕ c dt k_v``, increments combined in the tangent space of the step's start), order 4.

Torques between samples. The torque is a function of time given by its samples: at a sample time
it is the sample itself; elsewhere, within a contact phase, it is the cubic Lagrange polynomial
through the four nearest samples *of the same phase* (extrapolated at the end of a phase, whose
last instant belongs to the next phase). The interpolation error is :math:`O(\Delta s^4)` for a
sample spacing :math:`\Delta s` and torques smooth within each phase, so it does not lower the
order of RK4 when :math:`\Delta s \le dt`; linear interpolation would limit the replay to order 2.
When ``dt`` is an integer multiple of the spacing (Euler) or of twice the spacing (RK4, whose
midpoint stages then fall on samples), every stage uses an exact sample except the last stage
before a phase end, and the replay converges to the plan at the scheme's full order. With a finer
``dt`` than the samples the replay converges instead to the motion driven by the interpolated
torques, :math:`O(\Delta s^4)` from the plan. Where the torques are only continuous (an inequality
of the QP becoming active or inactive within a phase, e.g. a torque limit), the order of RK4 may
fall towards 2 in the steps that contain such a kink. Everything else is exact up to the torque
solver's tolerance, which gives the error floor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from quadruped_dyn.dynamics import DynamicsTerms, compute_terms
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.trajectory_meta import PinocchioReplayMeta
from quadruped_dyn.typing import FloatArray

__all__ = [
    "REPLAY_METHODS",
    "ContactPhase",
    "ConvergenceStudy",
    "PlannedMotion",
    "ReplayResult",
    "TrackingErrors",
    "extend_trajectory",
    "replay",
    "replay_convergence",
    "tracking_errors",
]

REPLAY_METHODS = ("euler", "rk4")

_SNAP = 1e-9  # relative to the sample spacing: times closer than this to a sample are on it


# ----------------------------------------------------------------------------------- the plan
def _uniform_spacing(t: np.ndarray) -> float:
    if t.shape[0] < 2:
        raise InvalidInput("t", "a trajectory needs at least 2 samples")
    dts = np.diff(t)
    ds = float(np.mean(dts))
    if np.max(np.abs(dts - ds)) > 1e-9 * ds:
        raise InvalidInput("t", "samples must be uniform in time")
    return ds


def _check_robot(robot: Robot, traj: Trajectory) -> None:
    if traj.q.shape[1] != robot.nq or traj.v.shape[1] != robot.nv:
        raise InvalidInput(
            "trajectory",
            f"q, v have {traj.q.shape[1]}, {traj.v.shape[1]} columns; robot {robot.name} "
            f"(base {robot.base}) has nq = {robot.nq}, nv = {robot.nv}",
        )
    if traj.u.shape[1] != robot.k or traj.contact.shape[1] != len(robot.legs):
        raise InvalidInput(
            "trajectory",
            f"u has {traj.u.shape[1]} columns and contact {traj.contact.shape[1]}; the robot has "
            f"k = {robot.k} and {len(robot.legs)} legs",
        )
    if traj.meta.actuated_joints != robot.actuated_joints:
        raise InvalidInput("trajectory", "meta actuated_joints differ from the robot's")
    if traj.meta.legs != robot.legs:
        raise InvalidInput(
            "trajectory", f"meta legs {list(traj.meta.legs)} differ from the robot's {robot.legs}"
        )


def extend_trajectory(robot: Robot, traj: Trajectory, *, cycles: int) -> Trajectory:
    """Repeat a steady walk periodically over more cycles.

    A steady walk (assumption 6) is periodic in everything but the base's forward position: the
    joints, velocities, accelerations, torques, wrenches and stance flags repeat with the period
    T, and the base (and the footholds) advance by ``V_G T`` each cycle. The advance is measured
    from the samples when the trajectory holds more than one cycle, else taken from
    ``meta.speed`` (or ``stride / (duty_factor period)``, gaits.py).

    Args:
        robot: The robot of the trajectory.
        traj: A trajectory of whole cycles of ``T = meta.period``, ``t_j = j T / n`` (the
            planners' convention).
        cycles: Number of cycles of the result, >= 1 (fewer than the trajectory's truncates).

    Returns:
        The trajectory over ``cycles`` periods (same meta, with ``cycles`` updated).

    Raises:
        InvalidInput: Samples that do not cover whole uniform cycles, bad ``cycles``.
    """
    _check_robot(robot, traj)
    if int(cycles) != cycles or cycles < 1:
        raise InvalidInput("cycles", f"{cycles!r}; integer >= 1")
    T = traj.meta.period  # finite and > 0 (TrajectoryMeta)
    ds = _uniform_spacing(traj.t)
    n = int(round(T / ds))
    N = traj.n_samples
    if abs(n * ds - T) > 1e-9 * T or N % n != 0 or abs(traj.t[0]) > 1e-9 * T:
        raise InvalidInput(
            "trajectory", f"samples do not cover whole cycles of T = {T} s from t = 0 (N = {N})"
        )
    have = N // n
    meta = replace(traj.meta, cycles=int(cycles))
    if cycles <= have:
        sl = slice(0, cycles * n)
        return Trajectory(
            t=traj.t[sl], q=traj.q[sl], v=traj.v[sl], a=traj.a[sl], u=traj.u[sl],
            wrench=traj.wrench[sl], contact=traj.contact[sl], meta=meta,
        )  # fmt: skip
    if have >= 2:
        shift = traj.q[n, :3] - traj.q[0, :3]
    else:
        speed = traj.meta.speed
        if speed is None:
            speed = traj.meta.stride / (traj.meta.duty_factor * T)
        shift = np.array([float(speed) * T, 0.0, 0.0])
    if robot.base == "fixed":
        shift = np.zeros(3)
    idx = np.arange(cycles * n)
    src = idx % (have * n)
    k = (idx // (have * n)) * have
    q = traj.q[src].copy()
    if robot.base != "fixed":
        q[:, :3] += k[:, None] * shift[None, :]
    return Trajectory(
        t=idx * (T / n), q=q, v=traj.v[src], a=traj.a[src], u=traj.u[src],
        wrench=traj.wrench[src], contact=traj.contact[src], meta=meta,
    )  # fmt: skip


@dataclass(frozen=True)
class ContactPhase:
    """A maximal run of samples with the same stance flags.

    Attributes:
        start: Start time [s] (its first sample).
        end: End time [s] (the next phase's first sample, or the horizon's end).
        stance: Stance legs, in robot leg order.
        flags: Stance flags, shape (L,).
        first: Index of its first sample.
        last: Index of its last sample.
    """

    start: float
    end: float
    stance: tuple[str, ...]
    flags: tuple[bool, ...]
    first: int
    last: int


def _lagrange(ts: np.ndarray, ys: np.ndarray, t: float) -> np.ndarray:
    out = np.zeros(ys.shape[1:])
    for j in range(len(ts)):
        w = 1.0
        for m in range(len(ts)):
            if m != j:
                w *= (t - ts[m]) / (ts[j] - ts[m])
        out = out + w * ys[j]
    return out


@dataclass(frozen=True, eq=False)
class PlannedMotion:
    """A sampled trajectory as functions of time: contact phases, torques, planned joint states.

    Attributes:
        robot: The robot.
        trajectory: The samples (possibly extended over several cycles).
        spacing: Sample spacing Δs [s].
        end: End of the horizon [s]: last sample + Δs.
        phases: The contact phases, in time order.
        u: Torques used [N·m], shape (N, k) (the trajectory's or an override).
    """

    robot: Robot
    trajectory: Trajectory
    spacing: float
    end: float
    phases: tuple[ContactPhase, ...]
    u: np.ndarray = field(repr=False)
    _starts: FloatArray = field(init=False, repr=False)  # phase start times, set when built

    @classmethod
    def from_trajectory(
        cls, robot: Robot, traj: Trajectory, *, u: np.ndarray | None = None
    ) -> PlannedMotion:
        """Split a trajectory into contact phases.

        Args:
            robot: The robot of the trajectory.
            traj: Uniformly sampled trajectory.
            u: Torques [N·m], shape (N, k), replacing ``traj.u`` (e.g. the solver's closest
                torques of an infeasible walk); default ``traj.u``.

        Raises:
            InvalidInput: Shapes that do not match the robot, non-uniform samples, NaN torques
                (an infeasible walk: pass ``u`` explicitly to drive it anyway).
        """
        _check_robot(robot, traj)
        ds = _uniform_spacing(traj.t)
        uu = traj.u if u is None else np.asarray(u, dtype=float)
        if uu.shape != traj.u.shape:
            raise InvalidInput("u", f"shape {uu.shape}, expected {traj.u.shape}")
        if not np.all(np.isfinite(uu)):
            bad = np.flatnonzero(~np.all(np.isfinite(uu), axis=1))
            raise InvalidInput(
                "u",
                f"{bad.size} samples without valid torques (first {bad[0]}): the walk is "
                "infeasible; pass the solver's closest torques explicitly to drive it anyway",
            )
        c = traj.contact
        change = np.flatnonzero(np.any(c[1:] != c[:-1], axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [traj.n_samples]])
        end_time = float(traj.t[-1] + ds)
        legs = np.array(robot.legs)
        phases = []
        for i0, i1 in zip(starts, ends, strict=True):
            flags = tuple(bool(x) for x in c[i0])
            phases.append(
                ContactPhase(
                    start=float(traj.t[i0]),
                    end=float(traj.t[i1]) if i1 < traj.n_samples else end_time,
                    stance=tuple(legs[c[i0]]),
                    flags=flags,
                    first=int(i0),
                    last=int(i1 - 1),
                )
            )
        motion = cls(robot, traj, ds, end_time, tuple(phases), uu)
        object.__setattr__(motion, "_starts", np.array([p.start for p in phases]))
        return motion

    def phase_at(self, t: float) -> int:
        """Index of the phase that holds time ``t`` (a boundary belongs to the later phase)."""
        starts = self._starts
        return max(int(np.searchsorted(starts, t + _SNAP * self.spacing, side="right")) - 1, 0)

    def torque(self, t: float, phase: int) -> np.ndarray:
        """Torque [N·m], shape (k,), at time ``t`` within contact phase ``phase``.

        The sample at a sample time; else the cubic Lagrange polynomial through the four nearest
        samples of the phase (fewer if the phase has fewer), see the module docstring.
        """
        p = self.phases[phase]
        ts = self.trajectory.t
        x = (t - ts[0]) / self.spacing
        j = int(round(x))
        if abs(x - j) < _SNAP and p.first <= j <= p.last:
            sample: FloatArray = self.u[j]
            return sample
        n = p.last - p.first + 1
        width = min(4, n)
        lo = int(np.clip(int(np.floor(x)) - (width // 2 - 1), p.first, p.last - width + 1))
        sl = slice(lo, lo + width)
        return _lagrange(ts[sl], self.u[sl], t)

    def joint_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned actuated joint angles [rad] and rates [rad/s], shape (k,) each, at time ``t``.

        Cubic Hermite interpolation of the samples (angles from angles and rates, rates from
        rates and accelerations), clamped to the horizon.
        """
        tr = self.trajectory
        qi, vi = self.robot.actuated_q_idx, self.robot.actuated_v_idx
        x = float(np.clip((t - tr.t[0]) / self.spacing, 0.0, tr.n_samples - 1))
        i = min(int(np.floor(x)), tr.n_samples - 2)
        s = x - i
        h = self.spacing
        h00, h10, h01, h11 = (
            2 * s**3 - 3 * s**2 + 1,
            s**3 - 2 * s**2 + s,
            -2 * s**3 + 3 * s**2,
            (s**3 - s**2),
        )
        q = (
            h00 * tr.q[i, qi]
            + h10 * h * tr.v[i, vi]
            + h01 * tr.q[i + 1, qi]
            + h11 * h * tr.v[i + 1, vi]
        )
        v = (
            h00 * tr.v[i, vi]
            + h10 * h * tr.a[i, vi]
            + h01 * tr.v[i + 1, vi]
            + h11 * h * tr.a[i + 1, vi]
        )
        return q, v


# ------------------------------------------------------------------------------- the results
@dataclass(frozen=True)
class TrackingErrors:
    """Errors of a simulated motion against the plan, at the plan's sample times.

    Attributes:
        n_compared: Number of samples compared.
        base_position_max: Max abs base position error [m] (any axis).
        base_position_rms: RMS base position error [m] (over samples and axes).
        base_attitude_max: Max abs base attitude error [rad] (roll, pitch; or the rotation
            vector's components for a free-flyer base).
        base_attitude_rms: RMS base attitude error [rad].
        joint_max: Max abs joint angle error [rad].
        joint_rms: RMS joint angle error [rad].
        velocity_max: Max abs velocity error [m/s, rad/s] (all nv components).
        force_max: Max abs error of the stance feet's contact forces fx, fy, fz [N].
        force_rms: RMS contact force error [N].
        moment_max: Max abs error of the contact moments [N·m] (0 without moment rows).
        moment_rms: RMS contact moment error [N·m].
        foot_max: Max distance of a stance foot from its planned position [m].
    """

    n_compared: int
    base_position_max: float
    base_position_rms: float
    base_attitude_max: float
    base_attitude_rms: float
    joint_max: float
    joint_rms: float
    velocity_max: float
    force_max: float
    force_rms: float
    moment_max: float
    moment_rms: float
    foot_max: float

    def as_dict(self) -> dict[str, float]:
        """The errors by name."""
        return dict(vars(self))


def _stats(x: ArrayLike) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return 0.0, 0.0
    return float(np.max(np.abs(x))), float(np.sqrt(np.mean(x**2)))


def tracking_errors(
    robot: Robot,
    *,
    plan: Trajectory,
    plan_index: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    wrench: np.ndarray | None = None,
    components: Sequence[int] = (0, 1, 2, 3, 4),
) -> TrackingErrors:
    """Tracking errors of simulated states against planned samples.

    Args:
        robot: The robot.
        plan: The planned trajectory.
        plan_index: For each simulated state, the index of the planned sample at the same time,
            shape (M,).
        q: Simulated configurations, shape (M, nq).
        v: Simulated velocities, shape (M, nv).
        wrench: Simulated contact wrenches [N, N·m], shape (M, L, 6), world-aligned at the sole
            centres; None skips the wrench errors.
        components: Wrench components that the contact model has.

    Returns:
        The errors (base position and attitude, joints, velocities, stance wrenches, stance feet).
    """
    idx = np.asarray(plan_index, dtype=int)
    model = robot.model
    dq = np.array([pin.difference(model, plan.q[i], qs) for i, qs in zip(idx, q, strict=True)])
    dq = dq.reshape(len(idx), robot.nv)
    nb = robot.n_base_v
    dv = v - plan.v[idx]
    stance = plan.contact[idx]
    df, dm = [], []
    if wrench is not None:
        dw = wrench - plan.wrench[idx]
        ok = stance & np.all(np.isfinite(plan.wrench[idx]), axis=2)
        df = dw[ok][:, [c for c in (0, 1, 2) if c in components]].ravel()
        dm = dw[ok][:, [c for c in (3, 4, 5) if c in components]].ravel()
    data = model.createData()
    foot = []
    for i, qs in zip(idx, q, strict=True):
        pin.framesForwardKinematics(model, data, plan.q[i])
        p_plan = [data.oMf[f].translation.copy() for f in robot.foot_frame_ids]
        pin.framesForwardKinematics(model, data, qs)
        for j, f in enumerate(robot.foot_frame_ids):
            if plan.contact[i, j]:
                foot.append(np.linalg.norm(data.oMf[f].translation - p_plan[j]))
    bp = _stats(dq[:, : min(3, nb)])
    ba = _stats(dq[:, 3:nb])
    jt = _stats(dq[:, nb:])
    fs = _stats(df)
    ms = _stats(dm)
    return TrackingErrors(
        n_compared=len(idx),
        base_position_max=bp[0],
        base_position_rms=bp[1],
        base_attitude_max=ba[0],
        base_attitude_rms=ba[1],
        joint_max=jt[0],
        joint_rms=jt[1],
        velocity_max=_stats(dv)[0],
        force_max=fs[0],
        force_rms=fs[1],
        moment_max=ms[0],
        moment_rms=ms[1],
        foot_max=float(max(foot)) if foot else 0.0,
    )


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """A replayed motion and its errors against the plan.

    Attributes:
        method: ``"euler"`` or ``"rk4"``.
        dt: Step [s].
        t: Node times [s], shape (M,) (phase starts and every step's end).
        q: Configurations, shape (M, nq).
        v: Velocities, shape (M, nv) (after the touch-down impulse at a phase start).
        a: Accelerations, shape (M, nv).
        u: Torques applied [N·m], shape (M, k).
        wrench: Contact wrenches of the held feet [N, N·m], shape (M, L, 6), world-aligned at
            the sole centres (zero for swing legs).
        contact: Held feet, shape (M, L) bool.
        plan_index: Per node, the index of the planned sample at that time, or -1.
        errors: Errors against the plan at the nodes that fall on samples.
        impulse_max: Largest touch-down impulse [N·s] (a measure of the landing velocity error).
        plan: The planned trajectory (extended over the replayed cycles).
    """

    method: str
    dt: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    wrench: np.ndarray
    contact: np.ndarray
    plan_index: np.ndarray
    errors: TrackingErrors
    impulse_max: float
    plan: Trajectory = field(repr=False)

    def to_trajectory(self) -> Trajectory:
        """The replayed motion at the planned sample times, in the trajectory file format.

        The meta is the plan's, with ``simulation`` describing the replay.
        """
        on = self.plan_index >= 0
        meta = replace(
            self.plan.meta, simulation=PinocchioReplayMeta(method=self.method, dt=self.dt)
        )
        return Trajectory(
            t=self.t[on], q=self.q[on], v=self.v[on], a=self.a[on], u=self.u[on],
            wrench=self.wrench[on], contact=self.contact[on], meta=meta,
        )  # fmt: skip


# ----------------------------------------------------------------------------- the integrator
class _Dynamics:
    def __init__(self, robot: Robot, contact_model: str):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.contact_model = contact_model
        self.evaluations = 0

    def constraint(self, q: FloatArray, v: FloatArray, stance: tuple[str, ...]) -> DynamicsTerms:
        terms = compute_terms(
            self.robot, q, v, stance=stance, contact_model=self.contact_model, coriolis=True
        )
        return terms

    def accel(
        self, q: FloatArray, v: FloatArray, u: FloatArray, stance: tuple[str, ...]
    ) -> tuple[FloatArray, FloatArray, tuple[tuple[str, int], ...]]:
        self.evaluations += 1
        terms = self.constraint(q, v, stance)
        tau = self.robot.C @ u
        if terms.m == 0:
            a = pin.aba(self.model, self.data, q, v, tau)
            return np.array(a), np.zeros(0), terms.rows
        a = pin.forwardDynamics(self.model, self.data, q, v, tau, terms.E, terms.h)
        return np.array(a), np.array(self.data.lambda_c), terms.rows

    def impact(
        self, q: FloatArray, v: FloatArray, stance: tuple[str, ...]
    ) -> tuple[FloatArray, float]:
        if not stance:
            return v, 0.0
        terms = self.constraint(q, v, stance)
        v_after = pin.impulseDynamics(self.model, self.data, q, v, terms.E, 0.0)
        return np.array(v_after), float(np.max(np.abs(self.data.impulse_c)))


def _wrench(robot: Robot, rows: Sequence[tuple[str, int]], f: FloatArray) -> FloatArray:
    w = np.zeros((len(robot.legs), 6))
    for (leg, comp), val in zip(rows, f, strict=True):
        w[robot.leg_index(leg), comp] = val
    return w


def _check_step(dt: float, ds: float, method: str) -> None:
    if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
        raise InvalidInput("dt", f"{dt!r}; must be a finite step > 0 [s]")
    r = dt / ds
    ok = abs(r - round(r)) < 1e-9 * max(r, 1.0) and round(r) >= 1
    ri = ds / dt
    ok = ok or abs(ri - round(ri)) < 1e-9 * ri
    if not ok:
        raise InvalidInput(
            "dt",
            f"{dt!r} s; must be an integer multiple or an integer fraction of the sample spacing "
            f"{ds!r} s so that the steps end on the samples",
        )
    if method not in REPLAY_METHODS:
        raise InvalidInput("method", f"{method!r}; valid: {', '.join(REPLAY_METHODS)}")


def replay(
    robot: Robot,
    trajectory: Trajectory,
    *,
    dt: float,
    method: str = "rk4",
    cycles: int | None = None,
    u: np.ndarray | None = None,
) -> ReplayResult:
    r"""Integrate the forward dynamics with the stance feet held, driven by the torques alone.

    Args:
        robot: The robot of the trajectory (same base and contact model as it was planned with).
        trajectory: The planned trajectory with its torques.
        dt: Step [s]; an integer multiple or fraction of the sample spacing (see the module
            docstring for the order of convergence: RK4 at its full order needs ``dt`` a multiple
            of twice the spacing).
        method: ``"euler"`` (semi-implicit Euler, order 1) or ``"rk4"`` (order 4).
        cycles: Replay this many periods (the walk repeated periodically, see
            :func:`extend_trajectory`); default the trajectory's own samples.
        u: Torques [N·m], shape (N, k), to use instead of ``trajectory.u`` (N of the
            trajectory before extension).

    Returns:
        The replayed motion, the contact wrenches seen and the errors against the plan.

    Raises:
        InvalidInput: Mismatched robot and trajectory, NaN torques, bad step or method.
    """
    _check_robot(robot, trajectory)
    if u is not None:
        trajectory = trajectory.with_torques(u)
    plan = trajectory if cycles is None else extend_trajectory(robot, trajectory, cycles=cycles)
    motion = PlannedMotion.from_trajectory(robot, plan)
    ds = motion.spacing
    _check_step(dt, ds, method)
    cm = plan.meta.contact_model
    dyn = _Dynamics(robot, cm)
    model = robot.model
    q = plan.q[0].copy()
    v = plan.v[0].copy()
    T, Q, V, A, U, W, Cf = [], [], [], [], [], [], []
    held: tuple[str, ...] = ()
    impulse_max = 0.0

    def record(
        t: float,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
        u: FloatArray,
        w: FloatArray,
        flags: tuple[bool, ...],
    ) -> None:
        T.append(t)
        Q.append(q.copy())
        V.append(v.copy())
        A.append(a)
        U.append(u)
        W.append(w)
        Cf.append(flags)

    for ip, ph in enumerate(motion.phases):
        stance = ph.stance
        if any(leg not in held for leg in stance):
            v, imp = dyn.impact(q, v, stance)
            impulse_max = max(impulse_max, imp)
        held = stance
        t = ph.start
        length = ph.end - ph.start
        n_full = int(np.floor(length / dt + 1e-9))
        steps = [dt] * n_full
        rest = length - n_full * dt
        if rest > 1e-9 * ds:
            steps.append(rest)
        for k, h in enumerate(steps):
            u0 = motion.torque(t, ip)
            a0, f0, rows = dyn.accel(q, v, u0, stance)
            record(t, q, v, a0, u0, _wrench(robot, rows, f0), ph.flags)
            if method == "euler":
                v = v + h * a0
                q = pin.integrate(model, q, h * v)
            else:
                um = motion.torque(t + 0.5 * h, ip)
                ue = motion.torque(t + h, ip)
                k1v, k1a = v, a0
                q2 = pin.integrate(model, q, 0.5 * h * k1v)
                k2v = v + 0.5 * h * k1a
                k2a = dyn.accel(q2, k2v, um, stance)[0]
                q3 = pin.integrate(model, q, 0.5 * h * k2v)
                k3v = v + 0.5 * h * k2a
                k3a = dyn.accel(q3, k3v, um, stance)[0]
                q4 = pin.integrate(model, q, h * k3v)
                k4v = v + h * k3a
                k4a = dyn.accel(q4, k4v, ue, stance)[0]
                q = pin.integrate(model, q, h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v))
                v = v + h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a)
            t = ph.start + (k + 1) * dt if k < n_full else ph.end
        if ip == len(motion.phases) - 1:
            ue = motion.torque(motion.end, ip)
            ae, fe, rows = dyn.accel(q, v, ue, stance)
            record(motion.end, q, v, ae, ue, _wrench(robot, rows, fe), ph.flags)
    t_arr = np.array(T)
    x = (t_arr - plan.t[0]) / ds
    j = np.round(x).astype(int)
    on = (np.abs(x - j) < 1e-6) & (j >= 0) & (j < plan.n_samples)
    plan_index = np.where(on, j, -1)
    q_arr, v_arr, w_arr = np.array(Q), np.array(V), np.array(W)
    from quadruped_dyn.robot import CONTACT_COMPONENTS

    errors = tracking_errors(
        robot,
        plan=plan,
        plan_index=plan_index[on],
        q=q_arr[on],
        v=v_arr[on],
        wrench=w_arr[on],
        components=CONTACT_COMPONENTS[cm],
    )
    return ReplayResult(
        method=method,
        dt=float(dt),
        t=t_arr,
        q=q_arr,
        v=v_arr,
        a=np.array(A),
        u=np.array(U),
        wrench=w_arr,
        contact=np.array(Cf, dtype=bool),
        plan_index=plan_index,
        errors=errors,
        impulse_max=impulse_max,
        plan=plan,
    )


# ---------------------------------------------------------------------------- convergence
@dataclass(frozen=True, eq=False)
class ConvergenceStudy:
    """Replays of one trajectory with shrinking steps, and the observed orders.

    Attributes:
        method: The scheme.
        dts: Steps [s], decreasing, shape (n,).
        results: One :class:`ReplayResult` per step.
        orders: Per error name, the observed orders between consecutive steps,
            ``log(e_i / e_{i+1}) / log(dt_i / dt_{i+1})``, shape (n − 1,).
    """

    method: str
    dts: np.ndarray
    results: tuple[ReplayResult, ...]
    orders: dict[str, np.ndarray]

    def table(self) -> str:
        """The errors and orders as text lines."""
        keys = ("base_position_max", "base_attitude_max", "joint_max", "force_max")
        lines = [f"{self.method}: dt [s]   " + "  ".join(f"{k:>18s}" for k in keys)]
        for i, r in enumerate(self.results):
            e = r.errors.as_dict()
            row = f"{self.method}: {self.dts[i]:.5f}  " + "  ".join(f"{e[k]:18.3e}" for k in keys)
            lines.append(row)
        lines.append(
            f"{self.method}: order    "
            + "  ".join(f"{' '.join(f'{o:.2f}' for o in self.orders[k]):>18s}" for k in keys)
        )
        return "\n".join(lines)


def replay_convergence(
    robot: Robot,
    trajectory: Trajectory,
    *,
    dts: Sequence[float],
    method: str = "rk4",
    cycles: int | None = None,
) -> ConvergenceStudy:
    """Replay with several steps and measure the order of convergence to the plan.

    Args:
        robot: The robot.
        trajectory: The planned trajectory.
        dts: Steps [s], at least 2, each valid for :func:`replay`; sorted decreasing here.
        method: ``"euler"`` or ``"rk4"``.
        cycles: Periods replayed (default the trajectory's samples).

    Returns:
        The study.

    Raises:
        InvalidInput: Fewer than 2 steps, or a step :func:`replay` refuses.
    """
    steps = np.array(sorted((float(d) for d in dts), reverse=True))
    if steps.size < 2:
        raise InvalidInput("dts", "need at least 2 steps to measure an order")
    results = tuple(
        replay(robot, trajectory, dt=float(d), method=method, cycles=cycles) for d in steps
    )
    orders = {}
    for key in results[0].errors.as_dict():
        if key == "n_compared":
            continue
        e = np.array([r.errors.as_dict()[key] for r in results])
        with np.errstate(divide="ignore", invalid="ignore"):
            orders[key] = np.log(e[:-1] / e[1:]) / np.log(steps[:-1] / steps[1:])
    return ConvergenceStudy(method=method, dts=steps, results=results, orders=orders)

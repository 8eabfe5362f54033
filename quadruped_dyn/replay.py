r"""Exact replay: integrate the constrained forward dynamics driven by the computed torques alone.

The torques of a trajectory are computed so that the planned accelerations satisfy eq. (2) with
the stance feet held (eq. 31-32). Conversely, the planned motion must be *the* solution of the
forward dynamics

.. math::  A(x)\,\ddot x = C u(t) + g(x, \dot x) + E^T f, \qquad E \ddot x + h = 0

started from the planned initial state, with the same stance feet held as bilateral contacts (the
constraint rows ``E`` and drift ``h`` of :func:`quadruped_dyn.dynamics.compute_terms`, same
contact model). :func:`replay` integrates it with a small fixed step and compares the result with
the plan: within the horizon of validity (below) the tracking errors of base and joints and the
contact wrench ``f`` shrink with the step at the order of the scheme. The forward dynamics is
Pinocchio's KKT solve ``pin.forwardDynamics(model, data, q, v, C u, E, h)`` (exact Coriolis
terms); the configuration is integrated on the manifold with ``pin.integrate``. The user's view
of what this measures is ``docs/simulation.md``.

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

Open-loop instability and the horizon of validity. The replay is open loop (fixed
torques, no feedback) and the walk is unstable: a deviation from the plan grows
exponentially. The replay linearised over one period (:func:`floquet_analysis`) has,
for Collie-2 at T = 0.6 s, S = 0.06 m, the dominant Floquet multiplier 804 per period
in trot (rate ln 804 / T = 11.15 1/s) and 3470 in pace (13.6 1/s), the same to 0.5 %
for steps of 2 to 8 spacings and 60 or 120 samples per cycle; at T = 0.8 s, S = 0.1 m:
11.4 and 14.0 1/s. That is about twice the rate :math:`\sqrt a` of the sec. 4.2 and
App. B pendulums (5.66 and 6.31 1/s): in the replay the stance feet are held, with
their moments, so the robot cannot tip about the support line, but every joint is
driven by fixed torques without any stiffness, and the fastest modes roll the body on
the stance legs' hip roll joints (with the swing legs' knees; frozen-time eigenvalues
up to 16.5 1/s). Every error source (the scheme's, the torque solver's tolerance, the
torques interpolated between samples) is amplified by about :math:`e^{11 t}`: from
about 1e-6 rad after the first step to 1e-2 rad within about a second, after which the
replayed motion leaves the plan and finally reaches a singular, non-finite state.
:func:`replay` therefore measures the angular error (:func:`angle_error`) at every node
on a sample, reports the *horizon of validity* (the first time it exceeds
``threshold``, default :data:`DEFAULT_THRESHOLD` = 1e-2 rad) and its growth rate
(:func:`fit_growth_rate`, a least-squares fit of its logarithm over its last two
decades before the horizon, about half a period: an effective rate of the leading
modes, 9.5 1/s for the trot above), and stops as diverged when it exceeds ``bound``
(:data:`DEFAULT_BOUND` = 0.5 rad) or when the state or the dynamics become non-finite,
returning the motion up to there.

Convergence with the step. Up to the horizon the errors shrink with the step at the scheme's
order (measured on the walks above, errors up to the common horizon of three steps: RK4 3.35 to
4.14 from 8, 4 and 2 spacings; Euler 0.99 to 1.00 from 1/2, 1/4 and 1/8 spacing), down to a floor
set by the torque samples:

* Torques between samples. The torque is a function of time given by its samples: at a sample
  time it is the sample itself; elsewhere, within a contact phase, it is the cubic Lagrange
  polynomial through the four nearest samples *of the same phase* (extrapolated at the end of a
  phase, whose last instant belongs to the next phase). When ``dt`` is an integer multiple of
  the spacing (Euler) or of twice the spacing (RK4, whose midpoint stages then fall on samples),
  every stage uses an exact sample except the last stage before a phase end, and the replay
  converges to the plan at the scheme's order. Two spacings is thus the finest RK4 step that
  uses only samples.
* A finer ``dt`` uses interpolated torques: the replay converges in ``dt`` (steps of 1/2 and 1/4
  spacing agree to 2 %) to the motion of the *interpolated* torques, which is not the plan. Its
  distance to the plan is the interpolation error's effect: :math:`O(\Delta s^4)` for a sample
  spacing :math:`\Delta s` where the torques are smooth, larger in the few intervals where an
  inequality of the QP switches within a phase (a torque limit reached at the end of a stance,
  where the cubic overshoots by up to 2e-2 of 1.15 N·m at 100 samples per cycle). So below two
  spacings a smaller step can be *worse* (one cycle, 120 samples: base attitude 4.9e-5 rad at
  a quarter spacing against 1.6e-5 rad at two spacings), while more samples per cycle always
  help (60 to 120 samples: that motion comes 9 to 17 times closer to the plan, order 3.2 to
  4.1). To make the replay agree better, refine the samples, not the step.
* The torque solver's tolerance, and the steps that contain a kink of the torques (an active
  inequality switching), where RK4's order may fall towards 2.

Bounded work. The step is checked before any work: :data:`MIN_STEP_FRACTION` to
:data:`MAX_STEP_SPACINGS` sample spacings, an integer multiple or fraction of the spacing, and at
most :data:`MAX_STEPS` steps over the replayed time (:func:`check_replay_step`).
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
from quadruped_dyn.validation import MAX_REPLAY_STEPS, MAX_SPEED, positive_real

__all__ = [
    "DEFAULT_BOUND",
    "DEFAULT_THRESHOLD",
    "GROWTH_FIT_DECADES",
    "MAX_STEPS",
    "MAX_STEP_SPACINGS",
    "MIN_STEP_FRACTION",
    "REPLAY_METHODS",
    "ContactPhase",
    "ConvergenceStudy",
    "FloquetAnalysis",
    "GrowthFit",
    "PlannedMotion",
    "ReplayResult",
    "TrackingErrors",
    "angle_error",
    "check_replay_step",
    "extend_trajectory",
    "fit_growth_rate",
    "floquet_analysis",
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

    def phases_at(self, t: ArrayLike) -> np.ndarray:
        """:meth:`phase_at` of each time of ``t`` [s], shape (n,): phase indices, shape (n,)."""
        tt = np.asarray(t, dtype=float)
        idx = np.searchsorted(self._starts, tt + _SNAP * self.spacing, side="right") - 1
        out: np.ndarray = np.maximum(idx, 0)
        return out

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

    def torques(self, t: ArrayLike, phases: ArrayLike | None = None) -> np.ndarray:
        """:meth:`torque` at each time of ``t`` [s], shape (n,): torques [N·m], shape (n, k).

        The same arithmetic as :meth:`torque`, time by time (the same values, bit for bit),
        vectorised over the times.

        Args:
            t: Times [s], shape (n,).
            phases: The contact phase of each time, shape (n,); default :meth:`phases_at`.
        """
        tt = np.asarray(t, dtype=float)
        ph = self.phases_at(tt) if phases is None else np.asarray(phases, dtype=int)
        first = np.array([p.first for p in self.phases], dtype=int)[ph]
        last = np.array([p.last for p in self.phases], dtype=int)[ph]
        ts = self.trajectory.t
        x = (tt - ts[0]) / self.spacing
        j = np.rint(x).astype(int)  # round half to even, as round()
        on = (np.abs(x - j) < _SNAP) & (first <= j) & (j <= last)
        out = np.empty((tt.shape[0], self.u.shape[1]))
        out[on] = self.u[j[on]]
        width = np.minimum(4, last - first + 1)
        lo = np.clip(np.floor(x).astype(int) - (width // 2 - 1), first, last - width + 1)
        for w in np.unique(width[~on]):
            sel = np.flatnonzero(~on & (width == w))
            rows = lo[sel, None] + np.arange(w)[None, :]
            out[sel] = _lagrange_batch(ts[rows], self.u[rows], tt[sel])
        return out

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

    def joint_states(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`joint_state` at each time of ``t`` [s], shape (n,): angles, rates, (n, k) each.

        The same arithmetic as :meth:`joint_state`, time by time (the same values, bit for bit;
        the powers by ``pow`` as Python's ``**`` on a float), vectorised over the times.
        """
        tr = self.trajectory
        qi, vi = self.robot.actuated_q_idx, self.robot.actuated_v_idx
        tt = np.asarray(t, dtype=float)
        x = np.clip((tt - tr.t[0]) / self.spacing, 0.0, tr.n_samples - 1)
        i = np.minimum(np.floor(x).astype(int), tr.n_samples - 2)
        s = x - i
        h = self.spacing
        # np.power with an array exponent calls pow() element by element; s ** 2 would square
        s2, s3 = np.power(s, np.full_like(s, 2.0)), np.power(s, np.full_like(s, 3.0))
        h00, h10 = (2 * s3 - 3 * s2 + 1)[:, None], (s3 - 2 * s2 + s)[:, None]
        h01, h11 = (-2 * s3 + 3 * s2)[:, None], (s3 - s2)[:, None]
        qa, qb = tr.q[i][:, qi], tr.q[i + 1][:, qi]
        va, vb = tr.v[i][:, vi], tr.v[i + 1][:, vi]
        aa, ab = tr.a[i][:, vi], tr.a[i + 1][:, vi]
        q = h00 * qa + h10 * h * va + h01 * qb + h11 * h * vb
        v = h00 * va + h10 * h * aa + h01 * vb + h11 * h * ab
        return q, v


def _lagrange_batch(ts: np.ndarray, ys: np.ndarray, t: np.ndarray) -> np.ndarray:
    """:func:`_lagrange` per row: nodes ``ts`` (n, w), values ``ys`` (n, w, k), times (n,)."""
    n, width = ts.shape
    out = np.zeros((n, *ys.shape[2:]))
    for j in range(width):
        w = np.ones(n)
        for m in range(width):
            if m != j:
                w *= (t - ts[:, m]) / (ts[:, j] - ts[:, m])
        out = out + w[:, None] * ys[:, j]
    return out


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


def angle_error(robot: Robot, q_plan: np.ndarray, q: np.ndarray) -> float:
    """The angular configuration error [rad]: largest |component| of the attitude and joints.

    The components of ``pin.difference(model, q_plan, q)`` past the base position: base roll and
    pitch (``"paper"`` base) or the rotation vector (free flyer), and every joint angle. The base
    position error [m] is left out (another unit; it follows the attitude).

    Args:
        robot: The robot.
        q_plan: Planned configuration, shape (nq,).
        q: Simulated configuration, shape (nq,).
    """
    dq = pin.difference(robot.model, q_plan, q)
    return float(np.max(np.abs(dq[min(3, robot.n_base_v) :])))


@dataclass(frozen=True)
class GrowthFit:
    """An exponential fit ``e(t) ≈ c exp(rate t)`` of an error over the part where it grows.

    Attributes:
        rate: Growth rate [1/s] (slope of ``ln e`` against t, least squares); NaN when the
            error did not grow by the fitted decades, or fewer than 3 nodes fall in the window.
        start: Start of the window [s].
        end: End of the window [s].
        n_points: Nodes fitted.
        growth: Running maximum of ``e`` at the window's end over its value at the start,
            >= 1 (how much the error grew over the window).
    """

    rate: float
    start: float
    end: float
    n_points: int
    growth: float


#: Decades of error growth fitted by :func:`fit_growth_rate` (below the window's end).
GROWTH_FIT_DECADES = 2.0


def fit_growth_rate(
    t: np.ndarray,
    error: np.ndarray,
    *,
    end: float | None = None,
    decades: float = GROWTH_FIT_DECADES,
) -> GrowthFit:
    r"""Growth rate of an error over the last ``decades`` decades of its growth.

    The window ends at ``end`` (default the last time) and starts where the running maximum
    :math:`m(t) = \max_{s \le t} e(s)` first reaches :math:`m(\text{end})\,10^{-\text{decades}}`,
    which leaves out the initial build-up (integration errors accumulating before the
    instability dominates). The rate is the least-squares slope of :math:`\ln e` against t over
    the nodes of the window with :math:`e > 0`. When the error grew by less than ``decades``
    decades from its first non-zero value, the window would hold the build-up: no rate (NaN).

    Args:
        t: Times [s], increasing, shape (M,).
        error: Errors (any unit), >= 0, shape (M,).
        end: End of the window [s].
        decades: Decades of growth fitted, > 0.

    Returns:
        The fit.

    Raises:
        InvalidInput: Shapes that differ, ``decades`` <= 0.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    if t.shape != e.shape or t.ndim != 1:
        raise InvalidInput("t, error", f"shapes {t.shape}, {e.shape}; expected equal (M,)")
    decades = positive_real("decades", decades)
    if end is not None:
        keep = t <= float(end) + 1e-12 * max(1.0, abs(float(end)))
        t, e = t[keep], e[keep]
    positive = np.flatnonzero(e > 0.0)
    if positive.size == 0:
        lo, hi = (float(t[0]), float(t[-1])) if t.size else (0.0, 0.0)
        return GrowthFit(float("nan"), lo, hi, 0, 1.0)
    t, e = t[positive[0] :], e[positive[0] :]
    env = np.maximum.accumulate(e)
    first = int(np.argmax(env >= env[-1] * 10.0 ** (-decades)))
    tw, ew = t[first:], e[first:]
    pos = ew > 0.0
    growth = float(env[-1] / env[first])
    n = int(np.sum(pos))
    rate = float("nan")
    if n >= 3 and not (first == 0 and env[-1] < env[0] * 10.0**decades):
        rate = float(np.polyfit(tw[pos], np.log(ew[pos]), 1)[0])
    return GrowthFit(rate, float(tw[0]), float(tw[-1]), n, growth)


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """A replayed motion, its errors against the plan and how long it stayed valid.

    Attributes:
        method: ``"euler"`` or ``"rk4"``.
        dt: Step [s].
        t: Node times [s], shape (M,) (phase starts and every step's end), up to the stop.
        q: Configurations, shape (M, nq).
        v: Velocities, shape (M, nv) (after the touch-down impulse at a phase start).
        a: Accelerations, shape (M, nv).
        u: Torques applied [N·m], shape (M, k).
        wrench: Contact wrenches of the held feet [N, N·m], shape (M, L, 6), world-aligned at
            the sole centres (zero for swing legs).
        contact: Held feet, shape (M, L) bool.
        plan_index: Per node, the index of the planned sample at that time, or -1.
        errors: Errors against the plan at the nodes that fall on samples, up to the stop.
        impulse_max: Largest touch-down impulse [N·s] (a measure of the landing velocity error).
        plan: The planned trajectory (extended over the replayed cycles).
        robot: The robot replayed.
        error_t: Times of the nodes on samples [s], shape (S,).
        error: Angular error (:func:`angle_error`) at those nodes [rad], shape (S,).
        threshold: Error [rad] that ends the horizon of validity.
        bound: Error [rad] at which the replay stops as diverged.
        horizon: First time [s] the error exceeds ``threshold``; None if it never did.
        growth: Exponential fit of the error up to the horizon (or the stop), see
            :func:`fit_growth_rate`.
        diverged: The replay stopped before the plan's end: the error passed ``bound``, or the
            state or the dynamics became non-finite.
        stop_time: Time of the last node [s] (the plan's end unless diverged).
        stop_reason: Why it stopped early ("" if it did not).
        end: The plan's end [s].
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
    robot: Robot = field(repr=False)
    error_t: np.ndarray = field(repr=False)
    error: np.ndarray = field(repr=False)
    threshold: float
    bound: float
    horizon: float | None
    growth: GrowthFit
    diverged: bool
    stop_time: float
    stop_reason: str
    end: float

    @property
    def growth_rate(self) -> float:
        """The error's growth rate [1/s] (``growth.rate``; NaN if not measurable)."""
        return self.growth.rate

    @property
    def valid_until(self) -> float:
        """End of the horizon of validity [s]: ``horizon``, else the last node's time."""
        return self.stop_time if self.horizon is None else self.horizon

    def errors_until(self, time: float) -> TrackingErrors:
        """Errors against the plan over the nodes on samples at times <= ``time`` [s].

        Raises:
            InvalidInput: No node on a sample before ``time``.
        """
        on = (self.plan_index >= 0) & (self.t <= time + _SNAP * self.plan.meta.period)
        if not np.any(on):
            raise InvalidInput("time", f"{time!r} s is before the first compared sample")
        from quadruped_dyn.robot import CONTACT_COMPONENTS

        return tracking_errors(
            self.robot,
            plan=self.plan,
            plan_index=self.plan_index[on],
            q=self.q[on],
            v=self.v[on],
            wrench=self.wrench[on],
            components=CONTACT_COMPONENTS[self.plan.meta.contact_model],
        )

    def to_trajectory(self) -> Trajectory:
        """The replayed motion at the planned sample times, in the trajectory file format.

        A diverged replay gives the samples up to its stop. The meta is the plan's, with
        ``simulation`` describing the replay.

        Raises:
            InvalidInput: Fewer than 2 samples replayed (diverged at once).
        """
        on = self.plan_index >= 0
        if int(np.sum(on)) < 2:
            raise InvalidInput(
                "replay", f"diverged at t = {self.stop_time:.4g} s, before 2 samples were replayed"
            )
        meta = replace(
            self.plan.meta, simulation=PinocchioReplayMeta(method=self.method, dt=self.dt)
        )
        return Trajectory(
            t=self.t[on], q=self.q[on], v=self.v[on], a=self.a[on], u=self.u[on],
            wrench=self.wrench[on], contact=self.contact[on], meta=meta,
        )  # fmt: skip


# ----------------------------------------------------------------------------- the integrator
class _Stop(Exception):
    """The integration cannot go on (non-finite state or dynamics)."""


class _Dynamics:
    def __init__(self, robot: Robot, contact_model: str) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.contact_model = contact_model
        self.evaluations = 0

    def constraint(self, q: FloatArray, v: FloatArray, stance: tuple[str, ...]) -> DynamicsTerms:
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise _Stop("the state became non-finite")
        if np.max(np.abs(v), initial=0.0) > MAX_SPEED:  # the engine's limit on a state
            raise _Stop(f"a velocity passed {MAX_SPEED:g} m/s or rad/s")
        return compute_terms(
            self.robot, q, v, stance=stance, contact_model=self.contact_model, coriolis=True
        )

    def accel(
        self, q: FloatArray, v: FloatArray, u: FloatArray, stance: tuple[str, ...]
    ) -> tuple[FloatArray, FloatArray, tuple[tuple[str, int], ...]]:
        self.evaluations += 1
        terms = self.constraint(q, v, stance)
        tau = self.robot.C @ u
        if terms.m == 0:
            a = np.array(pin.aba(self.model, self.data, q, v, tau))
            f = np.zeros(0)
        else:
            a = np.array(pin.forwardDynamics(self.model, self.data, q, v, tau, terms.E, terms.h))
            f = np.array(self.data.lambda_c)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(f))):
            raise _Stop("the forward dynamics became non-finite")
        return a, f, terms.rows

    def impact(
        self, q: FloatArray, v: FloatArray, stance: tuple[str, ...]
    ) -> tuple[FloatArray, float]:
        if not stance:
            return v, 0.0
        terms = self.constraint(q, v, stance)
        v_after = np.array(pin.impulseDynamics(self.model, self.data, q, v, terms.E, 0.0))
        if not np.all(np.isfinite(v_after)):
            raise _Stop("the touch-down impulse became non-finite")
        return v_after, float(np.max(np.abs(self.data.impulse_c)))


def _wrench(robot: Robot, rows: Sequence[tuple[str, int]], f: FloatArray) -> FloatArray:
    w = np.zeros((len(robot.legs), 6))
    for (leg, comp), val in zip(rows, f, strict=True):
        w[robot.leg_index(leg), comp] = val
    return w


#: Most integration steps a replay may take (duration / dt), checked before it starts: the work
#: limit :data:`quadruped_dyn.validation.MAX_REPLAY_STEPS` (docs/limits.md).
MAX_STEPS = MAX_REPLAY_STEPS
#: Smallest step, as a fraction of the sample spacing.
MIN_STEP_FRACTION = 1e-3
#: Largest step, in sample spacings.
MAX_STEP_SPACINGS = 16
#: Default error [rad] that ends the horizon of validity (:attr:`ReplayResult.horizon`).
DEFAULT_THRESHOLD = 1e-2
#: Default error [rad] at which a replay stops as diverged.
DEFAULT_BOUND = 0.5


def check_replay_step(dt: float, ds: float, method: str, duration: float) -> None:
    """Check a replay's step against the sample spacing and the work limit, before any work.

    Valid: ``MIN_STEP_FRACTION · ds <= dt <= MAX_STEP_SPACINGS · ds``, ``dt`` an integer
    multiple or fraction of ``ds`` (steps end on samples), at most :data:`MAX_STEPS` steps over
    ``duration``.

    Args:
        dt: Step [s].
        ds: Sample spacing [s].
        method: ``"euler"`` or ``"rk4"``.
        duration: Time replayed [s].

    Raises:
        InvalidInput: Naming the limit that ``dt`` or ``method`` breaks.
    """
    if method not in REPLAY_METHODS:
        raise InvalidInput("method", f"{method!r}; valid: {', '.join(REPLAY_METHODS)}")
    dt = positive_real("dt", dt, unit="s")
    if dt < MIN_STEP_FRACTION * ds * (1 - 1e-9):
        raise InvalidInput(
            "dt",
            f"{dt!r} s is below the smallest step, {MIN_STEP_FRACTION:g} of the sample spacing "
            f"({MIN_STEP_FRACTION * ds:.4g} s)",
        )
    if dt > MAX_STEP_SPACINGS * ds * (1 + 1e-9):
        raise InvalidInput(
            "dt",
            f"{dt!r} s is above the largest step, {MAX_STEP_SPACINGS} sample spacings "
            f"({MAX_STEP_SPACINGS * ds:.4g} s)",
        )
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
    steps = duration / dt
    if steps > MAX_STEPS:
        raise InvalidInput(
            "dt",
            f"{dt!r} s over {duration:.4g} s is {steps:.3g} steps, above the limit of "
            f"{MAX_STEPS:,} steps; use a larger step or fewer cycles",
        )


@dataclass
class _Run:
    """The nodes of an integration (lists appended per node) and how it ended."""

    T: list[float] = field(default_factory=list)
    Q: list[np.ndarray] = field(default_factory=list)
    V: list[np.ndarray] = field(default_factory=list)
    A: list[np.ndarray] = field(default_factory=list)
    U: list[np.ndarray] = field(default_factory=list)
    W: list[np.ndarray] = field(default_factory=list)
    C: list[tuple[bool, ...]] = field(default_factory=list)
    ET: list[float] = field(default_factory=list)
    E: list[float] = field(default_factory=list)
    impulse_max: float = 0.0
    stop_reason: str = ""
    held: tuple[str, ...] = ()


def _integrate(
    robot: Robot,
    motion: PlannedMotion,
    *,
    dt: float,
    method: str,
    q0: np.ndarray,
    v0: np.ndarray,
    bound: float,
) -> _Run:
    """The integration loop of :func:`replay`.

    Kept in one piece: one integration loop over the stance phases whose state (q, v, the run
    record, the stop condition) carries from one step to the next; its record helper closes over
    that state.

    Stops at the first non-finite value, or at an error beyond ``bound`` on a sample node (that
    node recorded).
    """
    plan = motion.trajectory
    ds = motion.spacing
    dyn = _Dynamics(robot, plan.meta.contact_model)
    model = robot.model
    run = _Run()
    q, v = q0.copy(), v0.copy()

    def record(
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        u: np.ndarray,
        f: np.ndarray,
        rows: tuple[tuple[str, int], ...],
        flags: tuple[bool, ...],
    ) -> bool:
        """Record a node; False when its error is beyond the bound."""
        run.T.append(t)
        run.Q.append(q.copy())
        run.V.append(v.copy())
        run.A.append(a)
        run.U.append(u)
        run.W.append(_wrench(robot, rows, f))
        run.C.append(flags)
        x = (t - plan.t[0]) / ds
        j = int(round(x))
        if abs(x - j) < 1e-6 and 0 <= j < plan.n_samples:
            e = angle_error(robot, plan.q[j], q)
            run.ET.append(t)
            run.E.append(e)
            if e > bound:
                run.stop_reason = (
                    f"angular error {e:.3g} rad beyond the bound {bound:g} rad at t = {t:.4g} s"
                )
                return False
        return True

    try:
        for ip, ph in enumerate(motion.phases):
            stance = ph.stance
            if any(leg not in run.held for leg in stance):
                v, imp = dyn.impact(q, v, stance)
                run.impulse_max = max(run.impulse_max, imp)
            run.held = stance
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
                if not record(t, q, v, a0, u0, f0, rows, ph.flags):
                    return run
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
                record(motion.end, q, v, ae, ue, fe, rows, ph.flags)
    except _Stop as stop:
        last = run.T[-1] if run.T else motion.phases[0].start
        run.stop_reason = f"{stop} after t = {last:.4g} s"
    return run


def replay(
    robot: Robot,
    trajectory: Trajectory,
    *,
    dt: float,
    method: str = "rk4",
    cycles: int | None = None,
    u: np.ndarray | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    bound: float = DEFAULT_BOUND,
    initial_state: tuple[np.ndarray, np.ndarray] | None = None,
) -> ReplayResult:
    r"""Integrate the forward dynamics with the stance feet held, driven by the torques alone.

    The walk is open-loop unstable: the error against the plan grows exponentially (see the
    module docstring). The replay measures it at every node on a sample (:func:`angle_error`),
    reports the horizon of validity (the first time it exceeds ``threshold``) and its growth
    rate (:func:`fit_growth_rate`), and stops as diverged when it exceeds ``bound`` or when the
    state or the dynamics become non-finite: it then returns the motion up to there.

    Args:
        robot: The robot of the trajectory (same base and contact model as it was planned with).
        trajectory: The planned trajectory with its torques.
        dt: Step [s]; an integer multiple or fraction of the sample spacing, between
            :data:`MIN_STEP_FRACTION` and :data:`MAX_STEP_SPACINGS` spacings, at most
            :data:`MAX_STEPS` steps. RK4 uses only the torque samples when ``dt`` is a multiple
            of twice the spacing (Euler: of the spacing); a finer step uses interpolated
            torques (module docstring).
        method: ``"euler"`` (semi-implicit Euler, order 1) or ``"rk4"`` (order 4).
        cycles: Replay this many periods (the walk repeated periodically, see
            :func:`extend_trajectory`); default the trajectory's own samples.
        u: Torques [N·m], shape (N, k), to use instead of ``trajectory.u`` (N of the
            trajectory before extension).
        threshold: Angular error [rad], > 0, that ends the horizon of validity.
        bound: Angular error [rad], >= ``threshold``, at which the replay stops as diverged
            (``math.inf``: only a non-finite state stops it).
        initial_state: Start from ``(q0, v0)``, shapes (nq,), (nv,), instead of the plan's first
            sample (e.g. a perturbed state; the touch-down impulse of the first phase still
            projects ``v0`` onto the held feet's constraints).

    Returns:
        The replayed motion, the contact wrenches seen, the errors against the plan, the
        horizon and growth rate, and whether (and why) it diverged.

    Raises:
        InvalidInput: Mismatched robot and trajectory, NaN torques, a step or method outside
            the limits (before any work), bad threshold, bound or initial state.
    """
    _check_robot(robot, trajectory)
    threshold = positive_real("threshold", threshold, unit="rad")
    if not (isinstance(bound, int | float) and not np.isnan(bound) and bound > 0):
        raise InvalidInput("bound", f"{bound!r}; must be an angle > 0 [rad] (inf: no bound)")
    if bound < threshold:
        raise InvalidInput("bound", f"{bound!r} rad is below the threshold {threshold!r} rad")
    ds = _uniform_spacing(trajectory.t)
    duration = (
        trajectory.n_samples * ds if cycles is None else float(cycles) * trajectory.meta.period
    )
    check_replay_step(dt, ds, method, duration)
    if u is not None:
        trajectory = trajectory.with_torques(u)
    plan = trajectory if cycles is None else extend_trajectory(robot, trajectory, cycles=cycles)
    motion = PlannedMotion.from_trajectory(robot, plan)
    if initial_state is None:
        q0, v0 = plan.q[0], plan.v[0]
    else:
        q0, v0 = robot.check_state(*initial_state)
    run = _integrate(robot, motion, dt=float(dt), method=method, q0=q0, v0=v0, bound=bound)
    return _result(robot, motion, run, method=method, dt=float(dt), threshold=threshold,
                   bound=bound)  # fmt: skip


def _result(
    robot: Robot,
    motion: PlannedMotion,
    run: _Run,
    *,
    method: str,
    dt: float,
    threshold: float,
    bound: float,
) -> ReplayResult:
    plan = motion.trajectory
    ds = motion.spacing
    cm = plan.meta.contact_model
    t_arr = np.array(run.T)
    x = (t_arr - plan.t[0]) / ds
    j = np.round(x).astype(int)
    on = (np.abs(x - j) < 1e-6) & (j >= 0) & (j < plan.n_samples)
    plan_index = np.where(on, j, -1)
    nq, nv, L = robot.nq, robot.nv, len(robot.legs)
    q_arr = np.array(run.Q).reshape(-1, nq)
    v_arr = np.array(run.V).reshape(-1, nv)
    w_arr = np.array(run.W).reshape(-1, L, 6)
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
    et, ee = np.array(run.ET, dtype=float), np.array(run.E, dtype=float)
    over = np.flatnonzero(ee > threshold)
    horizon = float(et[over[0]]) if over.size else None
    growth = fit_growth_rate(et, ee, end=horizon)
    stop_time = float(t_arr[-1]) if t_arr.size else float(motion.phases[0].start)
    res = ReplayResult(
        method=method,
        dt=dt,
        t=t_arr,
        q=q_arr,
        v=v_arr,
        a=np.array(run.A).reshape(-1, nv),
        u=np.array(run.U).reshape(-1, robot.k),
        wrench=w_arr,
        contact=np.array(run.C, dtype=bool).reshape(-1, L),
        plan_index=plan_index,
        errors=errors,
        impulse_max=run.impulse_max,
        plan=plan,
        robot=robot,
        error_t=et,
        error=ee,
        threshold=float(threshold),
        bound=float(bound),
        horizon=horizon,
        growth=growth,
        diverged=bool(run.stop_reason),
        stop_time=stop_time,
        stop_reason=run.stop_reason,
        end=float(motion.end),
    )
    return res


# ---------------------------------------------------------------------- the linearised replay
@dataclass(frozen=True, eq=False)
class FloquetAnalysis:
    """The open-loop replay linearised over one period: monodromy matrix and multipliers.

    Attributes:
        period: Period T [s].
        dt: Step of the replays [s].
        method: Their scheme.
        matrix: Monodromy matrix, shape (2 nv, 2 nv): the state deviation ``(δq, δv)``
            (tangent space: ``pin.difference`` and velocity difference) just after the
            touch-down that starts the next period, per unit deviation at ``t = 0``.
        multipliers: Its eigenvalues (Floquet multipliers), by decreasing modulus, shape (2 nv,).
        rate: Growth rate of the dominant mode, ``ln|μ_max| / T`` [1/s].
    """

    period: float
    dt: float
    method: str
    matrix: np.ndarray = field(repr=False)
    multipliers: np.ndarray = field(repr=False)
    rate: float


def floquet_analysis(
    robot: Robot,
    trajectory: Trajectory,
    *,
    dt: float,
    method: str = "rk4",
    eps: float = 1e-6,
) -> FloquetAnalysis:
    r"""Linearise the open-loop replay over one period by central finite differences.

    Each of the ``2 nv`` state components at ``t = 0`` is perturbed by ``±eps`` (configuration
    through ``pin.integrate``) and the first period replayed (no error bound); the deviations at
    the start of the next period, after its touch-down impulse, form the monodromy matrix. A
    steady walk is periodic, so its eigenvalues (Floquet multipliers) say how a small deviation
    grows per period: the dominant one gives the rate ``ln|μ_max| / T`` that the replay's error
    follows once it dominates (:attr:`ReplayResult.growth`). Cost: ``4 nv`` replays of a period.

    Args:
        robot: The robot.
        trajectory: A steady walk of whole periods (its first period is used).
        dt: Step [s] (as :func:`replay`).
        method: ``"euler"`` or ``"rk4"``.
        eps: Perturbation [rad, m, rad/s, m/s], > 0.

    Returns:
        The analysis.

    Raises:
        InvalidInput: As :func:`replay`; a perturbed replay that becomes non-finite.
    """
    _check_robot(robot, trajectory)
    eps = positive_real("eps", eps)
    ds = _uniform_spacing(trajectory.t)
    T = trajectory.meta.period
    check_replay_step(dt, ds, method, T)
    plan = extend_trajectory(robot, trajectory, cycles=1)
    motion = PlannedMotion.from_trajectory(robot, plan)
    dyn = _Dynamics(robot, plan.meta.contact_model)
    model, nv = robot.model, robot.nv
    first = motion.phases[0].stance

    def final(q0: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        run = _integrate(robot, motion, dt=float(dt), method=method, q0=q0, v0=v0, bound=np.inf)
        if run.stop_reason:
            raise InvalidInput("eps", f"{eps!r}: a perturbed replay stopped: {run.stop_reason}")
        q, v = run.Q[-1], run.V[-1]
        if any(leg not in run.held for leg in first):
            try:
                v, _ = dyn.impact(q, v, first)
            except _Stop as stop:
                raise InvalidInput("eps", f"{eps!r}: {stop}") from None
        return q, v

    q0, v0 = plan.q[0], plan.v[0]
    qn, vn = final(q0, v0)
    M = np.zeros((2 * nv, 2 * nv))
    for j in range(2 * nv):
        cols = []
        for sign in (1.0, -1.0):
            d = np.zeros(nv)
            d[j % nv] = sign * eps
            qp, vp = (pin.integrate(model, q0, d), v0) if j < nv else (q0, v0 + d)
            qf, vf = final(qp, vp)
            cols.append(np.concatenate([pin.difference(model, qn, qf), vf - vn]))
        M[:, j] = (cols[0] - cols[1]) / (2 * eps)
    mult = np.linalg.eigvals(M)
    mult = mult[np.argsort(-np.abs(mult))]
    return FloquetAnalysis(
        period=float(T),
        dt=float(dt),
        method=method,
        matrix=M,
        multipliers=mult,
        rate=float(np.log(np.abs(mult[0])) / T),
    )


# ---------------------------------------------------------------------------- convergence
@dataclass(frozen=True, eq=False)
class ConvergenceStudy:
    """Replays of one trajectory with shrinking steps, and the observed orders.

    The errors are compared over a common horizon: up to the earliest time any replay's error
    passed its threshold or stopped (:attr:`ReplayResult.valid_until`), where the open-loop
    replay is still a valid check of the plan.

    Attributes:
        method: The scheme.
        dts: Steps [s], decreasing, shape (n,).
        results: One :class:`ReplayResult` per step.
        horizon: End of the common horizon [s].
        errors: Per step, the errors over the common horizon.
        orders: Per error name, the observed orders between consecutive steps,
            ``log(e_i / e_{i+1}) / log(dt_i / dt_{i+1})``, shape (n − 1,).
    """

    method: str
    dts: np.ndarray
    results: tuple[ReplayResult, ...]
    horizon: float
    errors: tuple[TrackingErrors, ...]
    orders: dict[str, np.ndarray]

    def table(self) -> str:
        """The errors and orders as text lines."""
        keys = ("base_position_max", "base_attitude_max", "joint_max", "force_max")
        lines = [
            f"{self.method}: errors up to t = {self.horizon:.4g} s",
            f"{self.method}: dt [s]   " + "  ".join(f"{k:>18s}" for k in keys),
        ]
        for i, err in enumerate(self.errors):
            e = err.as_dict()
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
    threshold: float = DEFAULT_THRESHOLD,
    bound: float = DEFAULT_BOUND,
) -> ConvergenceStudy:
    """Replay with several steps and measure the order of convergence to the plan.

    Args:
        robot: The robot.
        trajectory: The planned trajectory.
        dts: Steps [s], at least 2, each valid for :func:`replay`; sorted decreasing here.
        method: ``"euler"`` or ``"rk4"``.
        cycles: Periods replayed (default the trajectory's samples).
        threshold: Angular error [rad] that ends each replay's horizon of validity.
        bound: Angular error [rad] at which a replay stops.

    Returns:
        The study, its errors over the common horizon of validity.

    Raises:
        InvalidInput: Fewer than 2 steps, or a step :func:`replay` refuses.
    """
    steps = np.array(sorted((float(d) for d in dts), reverse=True))
    if steps.size < 2:
        raise InvalidInput("dts", "need at least 2 steps to measure an order")
    results = tuple(
        replay(robot, trajectory, dt=float(d), method=method, cycles=cycles,
               threshold=threshold, bound=bound)
        for d in steps
    )  # fmt: skip
    horizon = min(r.valid_until for r in results)
    errors = tuple(r.errors_until(horizon) for r in results)
    orders = {}
    for key in errors[0].as_dict():
        if key == "n_compared":
            continue
        e = np.array([err.as_dict()[key] for err in errors])
        with np.errstate(divide="ignore", invalid="ignore"):
            orders[key] = np.log(e[:-1] / e[1:]) / np.log(steps[:-1] / steps[1:])
    return ConvergenceStudy(
        method=method, dts=steps, results=results, horizon=horizon, errors=errors, orders=orders
    )

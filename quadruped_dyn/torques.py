"""Torque computation for one sample or a sequence of samples (the main Python entry points).

>>> from quadruped_dyn import Robot, solve_torques          # doctest: +SKIP
>>> robot = Robot.collie2()
>>> sol = solve_torques(robot, q, v, a, stance=("FR", "HL"), mu=0.6)
>>> sol.u, sol.wrench, sol.status, sol.violations

A sequence is solved by :func:`solve_sequence` in *trajectory mode*: the dynamics terms of all
samples are computed with few Pinocchio calls each, and the torque problems are solved in wrench
coordinates, batched by stance set (:mod:`quadruped_dyn.solvers.wrench`): the closed form of
eq. (27) for all samples at once, a batched active set, and the solver's QP (ProxSuite,
warm-started, by default) only where that does not settle a sample. It is used for the solvers
whose capabilities declare ``batched_wrench``. Samples outside its assumptions fall back to the
reference per-sample path (projection of sec. 2.3, :func:`~quadruped_dyn.solvers.build_problem`,
the solver's ``solve``), which :func:`solve_torques` always uses; both give the same torques
(tests/test_fast_path.py).

:func:`closest_torques` fills the infeasible samples of a trajectory file (NaN torques) with the
elastic QP's torques, the closest the engine can give, to drive a simulation anyway
(``quadruped-dyn simulate --infeasible closest``).
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast, overload

import numpy as np
from numpy.typing import ArrayLike

from quadruped_dyn.contact import ContactSettings, Violation
from quadruped_dyn.dynamics import compute_terms, compute_trajectory_terms
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.projection import compute_projection
from quadruped_dyn.robot import WRENCH_COMPONENTS, Robot
from quadruped_dyn.solvers import (
    DEFAULT_SOLVER,
    TorqueSolution,
    TorqueSolver,
    build_problem,
    make_solver,
    objective_weights,
)
from quadruped_dyn.solvers.wrench import WrenchBatchResult, solve_wrench_batch
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.typing import BoolArray, FloatArray, IntArray
from quadruped_dyn.validation import (
    MAX_ACCELERATION,
    MAX_POSITION,
    MAX_SPEED,
    check_motion,
    check_sample_count,
)

__all__ = [
    "VIOLATION_UNITS",
    "ClosestTorques",
    "SequenceSolution",
    "SolutionViews",
    "closest_torques",
    "solve_sequence",
    "solve_torques",
]


def _wrench_by_leg(wrench: FloatArray, legs: Sequence[str]) -> dict[str, dict[str, FloatArray]]:
    """``wrench`` (N, L, 6) by leg name and component name, copies of shape (N,)."""
    return {
        leg: {c: wrench[:, j, i].copy() for i, c in enumerate(WRENCH_COMPONENTS)}
        for j, leg in enumerate(legs)
    }


@functools.lru_cache(maxsize=64)
def _settings_of_mu(mu: float | None) -> ContactSettings:
    """``ContactSettings`` of a bare μ (None: the defaults), validated once and shared (frozen).

    Its validation costs ~30 µs, a tenth of a two-sample ``solve_sequence`` call.
    """
    return ContactSettings() if mu is None else ContactSettings(mu=mu)


def _settings(settings: ContactSettings | None, mu: float | None) -> ContactSettings:
    if settings is None:
        if mu is None or type(mu) is float:  # a key that equals no other type's (1 == True)
            return _settings_of_mu(mu)
        return ContactSettings(mu=mu)
    if mu is not None and mu != settings.mu:
        raise InvalidInput("mu", "give mu either directly or inside settings, not both")
    return settings


def solve_torques(
    robot: Robot,
    q: ArrayLike,
    v: ArrayLike,
    a: ArrayLike,
    *,
    stance: Sequence[str],
    solver: str | TorqueSolver = DEFAULT_SOLVER,
    objective: str = "torque",
    mu: float | None = None,
    settings: ContactSettings | None = None,
    contact_model: str | None = None,
    coriolis: bool = True,
) -> TorqueSolution:
    """Joint torques realising a planned acceleration at one state.

    Args:
        robot: The robot.
        q: Configuration, shape (nq,).
        v: Velocity, shape (nv,) [m/s, rad/s].
        a: Planned acceleration ẍ, shape (nv,) [m/s², rad/s²]; stance feet must have zero
            acceleration in their constrained directions (``E ẍ + h = 0``).
        stance: Legs on the floor.
        solver: ``"proxsuite"`` (QP with the contact conditions), ``"lagrange"`` (eq. 27),
            ``"qpsolvers:NAME"`` (an installed qpsolvers solver on the same QP; see
            :func:`~quadruped_dyn.solvers.solver_names`), or a
            :class:`~quadruped_dyn.solvers.TorqueSolver` instance.
        objective: ``"torque"`` (Σ u², eq. 26) or ``"joule"`` (eq. 21).
        mu: Friction coefficient (shortcut for ``settings=ContactSettings(mu=...)``).
        settings: Contact settings (μ, facets, fz_min, sole, torque limits).
        contact_model: ``"point"``, ``"paper"`` or ``"flat"``; default the robot's.
        coriolis: Exact velocity terms (True) or the paper's assumption 4 (False).

    Returns:
        Torques u [N·m] (k,), wrench per leg (L, 6) world-aligned at the sole centres, status
        and violations.

    Raises:
        InvalidInput: Bad shapes, NaN, ``|v| > 1e4`` or ``|a| > 1e6`` (docs/limits.md), unknown
            solver or objective.
        UnknownLeg: A stance leg that does not exist.
        SingularConfiguration: The stance legs' constraint Jacobian is rank deficient.
    """
    settings = _settings(settings, mu)
    solver_obj = make_solver(solver) if isinstance(solver, str) else solver
    terms = compute_terms(
        robot, q, v, stance=stance, contact_model=contact_model, coriolis=coriolis
    )
    proj = compute_projection(terms)
    problem = build_problem(robot, proj, a, settings=settings, objective=objective)
    return solver_obj.solve(problem)


class SolutionViews(Sequence[TorqueSolution]):
    """The per-sample :class:`TorqueSolution` views of a :class:`SequenceSolution`, on demand.

    A sequence of N items; item i is built from the stacked arrays the first time it is asked
    for (its ``u`` and ``wrench`` are rows of ``u_closest`` and ``wrench_closest``, not
    copies) and then kept, so ``views[i] is views[i]``.
    """

    def __init__(self, seq: SequenceSolution):
        self._seq = seq
        self._items: list[TorqueSolution | None] = [None] * seq.n_samples

    def __len__(self) -> int:
        return len(self._items)

    def _item(self, i: int) -> TorqueSolution:
        sol = self._items[i]
        if sol is None:
            seq = self._seq
            sol = TorqueSolution(
                u=seq.u_closest[i],
                f=seq.f[i],
                wrench=seq.wrench_closest[i],
                status="solved" if seq.feasible[i] else "infeasible",
                violations=seq.violations[i],
                solver=seq.solver,
                objective=float(seq.objective[i]),
                eom_residual=float(seq.eom_residual[i]),
                iterations=int(seq.iterations[i]),
                stance=seq.stance[i],
                actuated_joints=seq.actuated_joints,
                legs=seq.legs,
                info=seq.info[i],
            )
            self._items[i] = sol
        return sol

    @overload
    def __getitem__(self, index: int) -> TorqueSolution: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[TorqueSolution, ...]: ...

    def __getitem__(self, index: int | slice) -> TorqueSolution | tuple[TorqueSolution, ...]:
        if isinstance(index, slice):
            return tuple(self._item(i) for i in range(*index.indices(len(self))))
        n = len(self)
        i = operator.index(index)
        if not -n <= i < n:
            raise IndexError(f"sample {i} of {n}")
        return self._item(i % n)


@dataclass(frozen=True, eq=False)
class SequenceSolution:
    """Torques of a sequence of samples, as stacked arrays (per-sample views on demand).

    Attributes:
        u: Torques [N·m], shape (N, k); NaN rows for infeasible samples.
        wrench: Floor wrench per leg [N, N·m], shape (N, L, 6); NaN for infeasible samples.
        u_closest: The solver's torques for every sample, infeasible ones included (diagnosis).
        wrench_closest: The wrenches of ``u_closest``, shape (N, L, 6).
        feasible: Per sample, whether the torques are valid, shape (N,).
        actuated_joints: Joint names of the columns of ``u`` (the robot's tuple, not a copy).
        legs: Leg names of axis 1 of ``wrench`` (the robot's tuple).
        violations: Per sample, the violated conditions (empty where feasible), length N.
        objective: ``uᵀ W u`` of ``u_closest`` per sample [N²·m² or W], shape (N,).
        eom_residual: Max abs residual of eq. (2) per sample [N, N·m], shape (N,).
        iterations: Solver iterations per sample (0 for closed forms), shape (N,).
        stance: Per sample, the stance legs, length N.
        f: Per sample, the constraint wrench components of eq. (37), shape (m,) each.
        info: Per sample, the solver's details (``"path"``: ``"trajectory"`` on the fast path).
        solver: The solver's name.
    """

    u: FloatArray
    wrench: FloatArray
    u_closest: FloatArray
    wrench_closest: FloatArray
    feasible: BoolArray
    actuated_joints: tuple[str, ...]
    legs: tuple[str, ...]
    violations: tuple[tuple[Violation, ...], ...]
    objective: FloatArray
    eom_residual: FloatArray
    iterations: IntArray
    stance: tuple[tuple[str, ...], ...]
    f: tuple[FloatArray, ...]
    info: tuple[dict[str, Any], ...]
    solver: str
    _views: SolutionViews | None = field(default=None, init=False, repr=False)

    @property
    def solutions(self) -> SolutionViews:
        """The per-sample :class:`TorqueSolution` objects (built on first access, then kept)."""
        views = self._views
        if views is None:
            views = SolutionViews(self)
            object.__setattr__(self, "_views", views)  # a cache of a frozen dataclass
        return views

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.u.shape[0])

    @property
    def all_feasible(self) -> bool:
        """True when every sample is solved."""
        return bool(np.all(self.feasible))

    def torques_by_joint(self, *, closest: bool = False) -> dict[str, FloatArray]:
        """Torques [N·m] by actuated joint name, each of shape (N,) (copies).

        Args:
            closest: False (default): ``u``, NaN on infeasible samples; True: ``u_closest``, the
                solver's torques on every sample (diagnosis only where infeasible).
        """
        u = self.u_closest if closest else self.u
        return {joint: u[:, i].copy() for i, joint in enumerate(self.actuated_joints)}

    def wrench_by_leg(self, *, closest: bool = False) -> dict[str, dict[str, FloatArray]]:
        """Floor wrench by leg and component (fx, fy, fz [N], mx, my, mz [N·m]), each (N,).

        World-aligned axes at the sole centre; zeros while a leg swings; copies.

        Args:
            closest: False (default): ``wrench``, NaN on infeasible samples; True:
                ``wrench_closest``.
        """
        w = self.wrench_closest if closest else self.wrench
        return _wrench_by_leg(w, self.legs)

    def worst_violation(self) -> tuple[int, Violation] | None:
        """The largest violation over the samples, with its sample index, or None."""
        found = [(i, v) for i, vs in enumerate(self.violations) for v in vs]
        return max(found, key=lambda iv: iv[1].value) if found else None

    def __repr__(self) -> str:
        worst = self.worst_violation()
        if worst is None:
            worst_txt = "none"
        else:
            worst_txt = f"{worst[1]} {worst[1].unit} at sample {worst[0]}"
        ok = self.feasible
        if np.any(ok) and self.u.size:
            umax = f"max |u| = {float(np.max(np.abs(self.u[ok]))):.4g} over feasible samples"
        else:
            umax = "no feasible sample"
        return (
            f"SequenceSolution(N={self.n_samples} samples, {int(np.sum(ok))} feasible, "
            f"k={len(self.actuated_joints)} torques [N·m] {umax}, L={len(self.legs)} leg "
            f"wrenches [N, N·m], worst violation: {worst_txt})"
        )

    def failures(self) -> list[dict[str, Any]]:
        """Per infeasible sample: index, and each violated condition, leg and margin."""
        out: list[dict[str, Any]] = []
        for i in np.flatnonzero(~self.feasible).tolist():
            out.append(
                {
                    "sample": i,
                    "violations": [
                        {
                            "condition": v.condition,
                            "leg": v.leg,
                            "joint": v.joint,
                            "value": v.value,
                        }
                        for v in self.violations[i]
                    ],
                }
            )
        return out


def solve_sequence(
    robot: Robot,
    q: FloatArray,
    v: FloatArray,
    a: FloatArray,
    contact: BoolArray,
    *,
    solver: str | TorqueSolver = DEFAULT_SOLVER,
    objective: str = "torque",
    mu: float | None = None,
    settings: ContactSettings | None = None,
    contact_model: str | None = None,
    coriolis: bool = True,
    progress: bool = False,
    trajectory_mode: bool = True,
) -> SequenceSolution:
    """Torques for N samples, one solver re-used (warm-started) across them (trajectory mode).

    Kept in one piece: the batched fast path and the per-sample reference path fill one stack of
    per-sample arrays (the reference path takes what the fast path rerouted); about half is
    argument checks.

    Args:
        robot: The robot.
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv).
        a: Accelerations, shape (N, nv).
        contact: Stance flags, shape (N, L) bool, leg order of ``robot.legs``.
        solver: Solver name or instance (see :func:`solve_torques`).
        objective: ``"torque"`` or ``"joule"``.
        mu: Friction coefficient shortcut.
        settings: Contact settings.
        contact_model: Contact model; default the robot's.
        coriolis: Exact velocity terms or the paper's assumption 4.
        progress: Show a progress bar (over the samples left to the per-sample path).
        trajectory_mode: Solve in wrench coordinates, batched (the fast path, default) when the
            solver's capabilities declare ``batched_wrench``; False solves every sample by the
            reference per-sample path. Both give the same torques to solver tolerance; solvers
            without ``batched_wrench`` always use the per-sample path.

    Returns:
        The torques, wrenches, flags and diagnosis as stacked arrays; per-sample
        :class:`TorqueSolution` views on demand (``.solutions``).

    Raises:
        InvalidInput: Inconsistent shapes, NaN, more than 50 000 samples, ``|v| > 1e4`` or
            ``|a| > 1e6`` (docs/limits.md), unknown objective or solver.
        SingularConfiguration: A sample's stance Jacobian is rank deficient.
    """
    settings = _settings(settings, mu)
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    contact = np.asarray(contact)
    N = q.shape[0] if q.ndim == 2 else -1
    if q.shape != (N, robot.nq) or v.shape != (N, robot.nv) or a.shape != (N, robot.nv):
        raise InvalidInput(
            "q, v, a",
            f"shapes {q.shape}, {v.shape}, {a.shape}; expected (N, {robot.nq}), (N, {robot.nv}) "
            f"and (N, {robot.nv})",
        )
    if contact.shape != (N, len(robot.legs)) or contact.dtype != bool:
        raise InvalidInput(
            "contact",
            f"shape {contact.shape} dtype {contact.dtype}; expected ({N}, {len(robot.legs)}) bool",
        )
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(v)) or not np.all(np.isfinite(a)):
        bad = np.flatnonzero(~np.all(np.isfinite(np.hstack([q, v, a])), axis=1))
        raise InvalidInput("q, v, a", f"non-finite values in samples {bad[:10].tolist()}")
    check_sample_count(N)  # the work limits, docs/limits.md
    check_motion("q", q, MAX_POSITION)
    check_motion("v", v, MAX_SPEED)
    check_motion("a", a, MAX_ACCELERATION)
    solver_obj = make_solver(solver) if isinstance(solver, str) else solver
    weights = objective_weights(robot, objective)
    legs = np.array(robot.legs)
    acc = _Stack(robot, N, solver_obj.name)
    todo: Iterable[int] = range(N)
    caps = solver_obj.capabilities
    if trajectory_mode and caps.batched_wrench and N:
        tterms = compute_trajectory_terms(
            robot, q, v, a, contact, contact_model=contact_model, coriolis=coriolis
        )
        batch = solve_wrench_batch(
            robot,
            tterms,
            a,
            settings=settings,
            weights=weights,
            solver=solver_obj,
            enforce=caps.inequalities,
        )
        acc.take_batch(batch, weights)
        todo = np.flatnonzero(batch.reroute)
    iterator = todo
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(todo, desc="torques", unit="sample", leave=False)
    for i in iterator:
        terms = compute_terms(
            robot,
            q[i],
            v[i],
            stance=tuple(legs[contact[i]]),
            contact_model=contact_model,
            coriolis=coriolis,
        )
        proj = compute_projection(terms)
        problem = build_problem(robot, proj, a[i], settings=settings, objective=objective)
        acc.take(i, solver_obj.solve(problem))
    # every sample is solved by now: by the batch (~reroute) or by the loop above (todo)
    return acc.result()


class _Stack:
    """The stacked per-sample results of :func:`solve_sequence`, filled by either path."""

    def __init__(self, robot: Robot, N: int, solver: str):
        self.robot, self.solver = robot, solver
        L = len(robot.legs)
        self.u = np.full((N, robot.k), np.nan)
        self.wrench = np.full((N, L, 6), np.nan)
        self.feasible = np.zeros(N, dtype=bool)
        self.objective = np.zeros(N)
        self.eom = np.zeros(N)
        self.iterations = np.zeros(N, dtype=int)
        self.violations: list[tuple[Violation, ...]] = [()] * N
        self.stance: list[tuple[str, ...]] = [()] * N
        self.f: list[FloatArray] = [np.zeros(0)] * N
        self.info: list[dict[str, Any]] = [{}] * N

    def take_batch(self, batch: WrenchBatchResult, weights: FloatArray) -> None:
        """The samples the fast path solved (``~batch.reroute``)."""
        good = np.flatnonzero(~batch.reroute)
        u = batch.u[good]
        self.u[good] = u
        self.wrench[good] = batch.wrench[good]
        self.objective[good] = np.einsum("nk,k,nk->n", u, weights, u)
        self.eom[good] = batch.eom_residual[good]
        self.iterations[good] = batch.iterations[good]
        for i in good.tolist():
            viol = batch.violations[i]
            self.feasible[i] = not viol
            self.violations[i] = viol
            self.stance[i] = batch.stance[i]
            self.f[i] = cast(FloatArray, batch.f[i])  # None only where reroute
            self.info[i] = batch.info[i]

    def take(self, i: int, sol: TorqueSolution) -> None:
        """Sample i, solved by the reference path."""
        self.u[i], self.wrench[i], self.feasible[i] = sol.u, sol.wrench, sol.feasible
        self.objective[i], self.eom[i], self.iterations[i] = (
            sol.objective,
            sol.eom_residual,
            sol.iterations,
        )
        self.violations[i], self.stance[i], self.f[i], self.info[i] = (
            sol.violations,
            sol.stance,
            sol.f,
            sol.info,
        )

    def result(self) -> SequenceSolution:
        """The :class:`SequenceSolution` (NaN in ``u``, ``wrench`` where infeasible)."""
        u_valid, w_valid = self.u.copy(), self.wrench.copy()
        u_valid[~self.feasible] = np.nan
        w_valid[~self.feasible] = np.nan
        return SequenceSolution(
            u=u_valid,
            wrench=w_valid,
            u_closest=self.u,
            wrench_closest=self.wrench,
            feasible=self.feasible,
            actuated_joints=self.robot.actuated_joints,
            legs=self.robot.legs,
            violations=tuple(self.violations),
            objective=self.objective,
            eom_residual=self.eom,
            iterations=self.iterations,
            stance=tuple(self.stance),
            f=tuple(self.f),
            info=tuple(self.info),
            solver=self.solver,
        )


#: Unit of a violation's amount, by condition (:class:`~quadruped_dyn.contact.Violation`).
VIOLATION_UNITS = {
    "unilateral": "N",
    "friction": "N",
    "cop_x": "N·m",
    "cop_y": "N·m",
    "torque_limit": "N·m",
    "dynamics": "N, N·m (eq. 3 residual)",
}


@dataclass(frozen=True, eq=False)
class ClosestTorques:
    """A trajectory's torques with its infeasible samples filled by the closest torques.

    Attributes:
        u: Torques [N·m], shape (N, k), all finite: the file's where feasible, the solver's
            closest on the filled samples.
        filled: Indices of the filled samples, shape (F,).
        t: Their times [s], shape (F,).
        solutions: Per filled sample, the ProxSuite solution (its ``violations`` say which
            condition on which leg is violated by how much; none if the re-solve found the
            sample feasible after all).
    """

    u: np.ndarray
    filled: np.ndarray
    t: np.ndarray
    solutions: tuple[TorqueSolution, ...]

    def violations(self) -> list[dict[str, object]]:
        """Per violation of a filled sample: sample, t [s], condition, leg, joint, value, unit."""
        out: list[dict[str, object]] = []
        for i, t, sol in zip(self.filled, self.t, self.solutions, strict=True):
            for v in sol.violations:
                out.append(
                    {
                        "sample": int(i),
                        "t": float(t),
                        "condition": v.condition,
                        "leg": v.leg,
                        "joint": v.joint,
                        "value": float(v.value),
                        "unit": VIOLATION_UNITS.get(v.condition, ""),
                    }
                )
        return out

    def describe(self, limit: int = 20) -> str:
        """One line per violation of the filled samples (at most ``limit``, then a count)."""
        rows = self.violations()
        lines = []
        for r in rows[:limit]:
            where = f"{r['leg']}" + (f":{r['joint']}" if r["joint"] else "")
            lines.append(
                f"sample {r['sample']} (t = {r['t']:.4f} s): {r['condition']} on "
                f"{where or 'body'} by {r['value']:.4g} {r['unit']}"
            )
        if len(rows) > limit:
            lines.append(f"... {len(rows) - limit} more violations")
        clean = [int(i) for i, s in zip(self.filled, self.solutions, strict=True) if s.feasible]
        if clean:
            lines.append(f"samples {clean}: feasible when re-solved (no violation)")
        return "\n".join(lines)


def closest_torques(robot: Robot, trajectory: Trajectory) -> ClosestTorques:
    """Fill a trajectory's infeasible samples (NaN torques) with the closest torques.

    Each infeasible sample is solved again, alone, by the ProxSuite solver with the file's
    settings (``meta``: μ, friction facets, sole, objective, contact model, Coriolis terms).
    For an infeasible sample the solver's elastic QP keeps eq. (3) exact and relaxes every
    contact condition and torque limit by a slack whose sum it minimises
    (:mod:`quadruped_dyn.solvers.proxqp`): its torques realise the planned accelerations with
    the least total violation, and its violations name each violated condition, leg and
    amount. Where even eq. (3) has no solution they are the least-squares torques (violation
    ``"dynamics"``). These torques are a choice to simulate anyway, not valid torques.

    Args:
        robot: The robot of the trajectory.
        trajectory: The trajectory (its feasible samples are kept as they are).

    Returns:
        The filled torques and, per filled sample, the solution with its violations.

    Raises:
        InvalidInput: A trajectory whose shapes do not match the robot, or a sample whose
            closest torques are not finite.
    """
    tr = trajectory
    if tr.q.shape[1] != robot.nq or tr.u.shape[1] != robot.k:
        raise InvalidInput(
            "trajectory",
            f"q, u have {tr.q.shape[1]}, {tr.u.shape[1]} columns; robot {robot.name} has "
            f"nq = {robot.nq}, k = {robot.k}",
        )
    meta = tr.meta
    settings = ContactSettings(
        mu=meta.mu,
        friction_facets=meta.friction_facets,
        sole=(float(meta.sole[0]), float(meta.sole[1])) if meta.sole is not None else None,
    )
    solver = make_solver("proxsuite", warm_start=False)
    legs = np.array(robot.legs)
    bad = np.flatnonzero(~np.all(np.isfinite(tr.u), axis=1))
    u = tr.u.copy()
    sols = []
    for i in bad:
        sol = solve_torques(
            robot, tr.q[i], tr.v[i], tr.a[i], stance=tuple(legs[tr.contact[i]]),
            solver=solver, objective=meta.objective, settings=settings,
            contact_model=meta.contact_model, coriolis=meta.coriolis,
        )  # fmt: skip
        if not np.all(np.isfinite(sol.u)):
            raise InvalidInput("trajectory", f"sample {i}: the solver gave no finite torques")
        u[i] = sol.u
        sols.append(sol)
    return ClosestTorques(u=u, filled=bad, t=tr.t[bad].copy(), solutions=tuple(sols))

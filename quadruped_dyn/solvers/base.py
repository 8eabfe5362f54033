r"""The torque problem and its solution, shared by every torque solver.

The problem (built separately from solving it, so it can be inspected and tested without a
solver): find the joint torques ``u`` (k,) that

* realise the planned accelerations ẍ: eq. (3) ``Q C u = Q (A ẍ − g)``;
* minimise ``uᵀ W u``: ``W = I`` for ``objective="torque"`` (eq. 26) or
  ``W = diag(R_i / (G_i K_i)²)`` for ``objective="joule"`` (the Joule loss rate of eq. 21);
* and, for solvers that handle inequalities, keep the floor's wrench ``f(u) = F u + f0``
  (eq. 37) inside the contact conditions (:mod:`quadruped_dyn.contact`) and ``|u| ≤ u_limit``.

**Formulation over u alone** (not over (u, f)): f is an affine function of u once eq. (3) holds,
so the QP has only k = 20 variables and n − m equalities, the closed form of eq. (27) is exactly
the same problem without inequalities, and every returned torque comes with the unique wrench the
floor must then supply. Equality rows are scaled to unit norm (same solution set, better
conditioning for the solver).

**Standard form** (:meth:`TorqueProblem.standard_form`, computed once per problem and handed to
every QP backend): ``min ½ uᵀPu + qᵀu  s.t.  G u ≤ h,  A u = b,  lb ≤ u ≤ ub`` with ``P = 2W``,
``q = 0``, ``(G, h)`` the contact rows, ``(A, b)`` eq. (3) and ``(lb, ub)`` the torque limits.

**Capabilities** (:class:`Capabilities`): what a solver declares it can do, read by
:func:`quadruped_dyn.torques.solve_sequence` to pick the fast path, never a class check. See
``docs/solvers.md``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from quadruped_dyn.contact import (
    ContactSettings,
    Violation,
    contact_inequalities,
    contact_violations,
)
from quadruped_dyn.exceptions import InvalidInput, SolverError
from quadruped_dyn.projection import Projection
from quadruped_dyn.robot import CONTACT_COMPONENTS, WRENCH_COMPONENTS, Robot
from quadruped_dyn.typing import FloatArray

__all__ = [
    "OBJECTIVES",
    "Capabilities",
    "QPResult",
    "StandardForm",
    "TorqueProblem",
    "TorqueSolution",
    "TorqueSolver",
    "WrenchQP",
    "build_problem",
    "finish_solution",
    "objective_weights",
    "torque_bounds",
]

OBJECTIVES = ("torque", "joule")


def objective_weights(robot: Robot, objective: str) -> FloatArray:
    """Per-joint weights of ``uᵀ W u``: ones (eq. 26) or ``R/(G K)²`` (eq. 21), shape (k,).

    Raises:
        InvalidInput: Unknown objective.
    """
    if objective == "torque":
        return np.ones(robot.k)
    if objective == "joule":
        return robot.joule_weights.copy()
    raise InvalidInput("objective", f"{objective!r}; valid: {', '.join(OBJECTIVES)}")


def torque_bounds(
    robot: Robot, settings: ContactSettings, stance: tuple[str, ...]
) -> tuple[FloatArray, FloatArray]:
    """The torque bounds ``(lb, ub)`` [N·m], shape (k,) each, of a sample with these stance legs.

    ``±robot.torque_limits`` with ``settings.torque_limits``, else ``±inf``; with
    ``settings.torque_limit_legs == "swing"`` the joints of the stance legs are unbounded
    (``±inf``): only the swinging legs' actuators are limited, as in the paper's sec. 5.

    Args:
        robot: The robot.
        settings: Contact settings.
        stance: The sample's stance legs.
    """
    if not settings.torque_limits:
        return np.full(robot.k, -np.inf), np.full(robot.k, np.inf)
    ub = robot.torque_limits.copy()
    if settings.torque_limit_legs == "swing" and stance:
        index = {j: i for i, j in enumerate(robot.actuated_joints)}
        free = [index[j] for leg in stance for j in robot.leg_joints[leg] if j in index]
        ub[free] = np.inf
    return -ub, ub


@dataclass(frozen=True, eq=False)
class StandardForm:
    r"""The torque problem as ``min ½ uᵀPu + qᵀu  s.t.  G u ≤ h,  A u = b,  lb ≤ u ≤ ub``.

    The argument order of ``qpsolvers.Problem(P, q, G, h, A, b, lb, ub)``. The arrays are shared
    by every backend that solves the problem: read them, never modify them in place.

    Attributes:
        P: Cost matrix ``2W`` (``uᵀWu`` is eq. 26 or 21), shape (k, k), symmetric positive definite.
        q: Cost vector, zeros, shape (k,).
        G: Contact inequality rows on u (:attr:`TorqueProblem.G`), shape (r, k).
        h: Their bounds (:attr:`TorqueProblem.c`), shape (r,).
        A: Eq. (3) ``Q C`` with unit-norm rows (:attr:`TorqueProblem.A_eq`), shape (n − m, k);
            orthonormal rows, shape (rank, k), in ``standard_form(orthonormal=True)``.
        b: Its right-hand side (:attr:`TorqueProblem.b_eq`), shape (n − m,) (or (rank,)).
        lb: Lower torque bounds [N·m], shape (k,); ``-inf`` without limits.
        ub: Upper torque bounds [N·m], shape (k,); ``+inf`` without limits.
    """

    P: FloatArray
    q: FloatArray
    G: FloatArray
    h: FloatArray
    A: FloatArray
    b: FloatArray
    lb: FloatArray
    ub: FloatArray

    def astuple(self) -> tuple[FloatArray, ...]:
        """``(P, q, G, h, A, b, lb, ub)``, the positional arguments of ``qpsolvers.solve_qp``."""
        return (self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub)


@dataclass(frozen=True, eq=False)
class TorqueProblem:
    """One sample's torque problem.

    Attributes:
        robot: The robot.
        projection: Projection of the sample (terms inside).
        a: Planned accelerations ẍ, shape (n,).
        settings: Contact settings (μ, facets, limits).
        objective: ``"torque"`` or ``"joule"``.
        weights: Diagonal of W, shape (k,).
        A_eq: Eq. (3) matrix ``Q C`` with unit-norm rows, shape (n − m, k).
        b_eq: Its right-hand side ``Q (A ẍ − g)``, scaled alike, shape (n − m,).
        G: Contact inequality rows on u, ``G_f F``, shape (r, k).
        c: Their bounds ``c_f − G_f f0``, shape (r,): ``G u ≤ c``.
        labels: ``(condition, leg)`` of each inequality row.
        lb: Lower torque bounds [N·m], shape (k,) (``-inf`` without limits).
        ub: Upper torque bounds [N·m], shape (k,).
        sole: Sole half-lengths used for the centre-of-pressure rows, or None.
    """

    robot: Robot
    projection: Projection
    a: FloatArray
    settings: ContactSettings
    objective: str
    weights: FloatArray
    A_eq: FloatArray
    b_eq: FloatArray
    G: FloatArray
    c: FloatArray
    labels: tuple[tuple[str, str], ...]
    lb: FloatArray
    ub: FloatArray
    sole: tuple[float, float] | None
    _standard: StandardForm | None = field(default=None, init=False, repr=False)
    _standard_orthonormal: StandardForm | None = field(default=None, init=False, repr=False)

    @property
    def key(self) -> tuple[tuple[str, ...], int, int]:
        """Problem structure (sizes): samples with the same key can share a warm-started QP."""
        return (self.projection.terms.stance, self.A_eq.shape[0], self.G.shape[0])

    def standard_form(self, *, orthonormal: bool = False) -> StandardForm:
        """The problem in the standard QP form, computed on the first call and then cached.

        Args:
            orthonormal: Eq. (3) as orthonormal rows: with the SVD ``A = U S Vᵀ`` of the
                unit-norm rows, truncated to their numerical rank r, ``A' = Vᵣᵀ`` and
                ``b' = Sᵣ⁻¹ Uᵣᵀ b``: the same solution set, perfectly conditioned equalities.
                First-order solvers need it: on a Collie-2 trot, σ_min of the unit-norm rows is
                ~3e-4 and OSQP does not converge in 20 000 iterations on those samples, but
                converges in ~100 with orthonormal rows. When eq. (3) is not consistent on its
                numerical range (a rank-deficient QC whose right-hand side leaves it: no torque
                realises the motion), the unit-norm form is returned instead, so that the
                backend fails on it and the diagnosis names the ``"dynamics"`` violation.

        Returns:
            The same :class:`StandardForm` object on every call with the same argument.
        """
        form = self._standard
        if form is None:
            form = StandardForm(
                P=np.diag(2.0 * self.weights),
                q=np.zeros(self.robot.k),
                G=self.G,
                h=self.c,
                A=self.A_eq,
                b=self.b_eq,
                lb=self.lb,
                ub=self.ub,
            )
            object.__setattr__(self, "_standard", form)  # a cache of a frozen dataclass
        if not orthonormal:
            return form
        ortho = self._standard_orthonormal
        if ortho is None:
            ortho = _orthonormal_equalities(form)
            object.__setattr__(self, "_standard_orthonormal", ortho)
        return ortho


def _orthonormal_equalities(form: StandardForm) -> StandardForm:
    """``form`` with eq. (3) as orthonormal rows (see :meth:`TorqueProblem.standard_form`)."""
    A, b = form.A, form.b
    if A.shape[0] == 0:
        return form
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(S > S[0] * max(A.shape) * np.finfo(float).eps)) if S[0] > 0 else 0
    Ur = U[:, :rank]
    proj = Ur.T @ b
    outside = b - Ur @ proj
    if np.max(np.abs(outside)) > 1e-12 * max(1.0, float(np.max(np.abs(b)))):
        return form  # eq. (3) inconsistent: the backend and the diagnosis see it as it is
    return replace(form, A=Vt[:rank], b=proj / S[:rank])


def build_problem(
    robot: Robot,
    projection: Projection,
    a: ArrayLike,
    *,
    settings: ContactSettings | None = None,
    objective: str = "torque",
) -> TorqueProblem:
    """Build the torque problem of one sample.

    Args:
        robot: The robot.
        projection: From :func:`quadruped_dyn.projection.compute_projection`.
        a: Planned accelerations ẍ, shape (n,); must satisfy ``E ẍ + h = 0``.
        settings: Contact settings; default :class:`ContactSettings()`.
        objective: ``"torque"`` (eq. 26) or ``"joule"`` (eq. 21).

    Returns:
        The problem.

    Raises:
        InvalidInput: Bad shapes, non-finite ẍ, unknown objective.
    """
    settings = settings or ContactSettings()
    terms = projection.terms
    (a,) = robot.check_state(terms.q, a=a)[1:]
    weights = objective_weights(robot, objective)
    A_eq = np.asarray(projection.QC)
    b_eq = projection.rhs(a)
    norms = np.linalg.norm(A_eq, axis=1)
    scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    A_eq = A_eq * scale[:, None]
    b_eq = b_eq * scale
    sole = settings.sole if settings.sole is not None else robot.sole
    comps = CONTACT_COMPONENTS[terms.contact_model]
    if 3 in comps and terms.stance and sole is None:
        raise InvalidInput("sole", f"contact model {terms.contact_model!r} needs (hx, hy)")
    Gf, cf, labels = contact_inequalities(terms.rows, settings, sole)
    G = Gf @ projection.F
    c = cf - Gf @ projection.f0
    lb, ub = torque_bounds(robot, settings, terms.stance)
    return TorqueProblem(
        robot=robot,
        projection=projection,
        a=a,
        settings=settings,
        objective=objective,
        weights=weights,
        A_eq=A_eq,
        b_eq=b_eq,
        G=G,
        c=c,
        labels=labels,
        lb=lb,
        ub=ub,
        sole=sole,
    )


@dataclass(frozen=True, eq=False)
class TorqueSolution:
    """Torques of one sample, with the floor's wrench and what they violate.

    Attributes:
        u: Joint torques [N·m], shape (k,), order of ``robot.actuated_joints``. When ``status`` is
            ``"infeasible"`` they are the closest the solver found, NOT valid torques.
        f: Constraint wrench components (eq. 37), shape (m,), order of ``terms.rows``.
        wrench: Floor wrench per leg [N, N·m], shape (L, 6), world-aligned axes at the sole
            centre; zero for swing legs and for components the contact model does not have.
        status: ``"solved"`` (eq. 3 holds and every enforced condition holds) or ``"infeasible"``.
        violations: The conditions violated (empty when solved).
        solver: Solver name.
        objective: Value of ``uᵀ W u`` [N²·m² or W].
        eom_residual: Max abs residual of the full equations of motion (eq. 2) [N, N·m].
        iterations: Solver iterations (0 for closed forms).
        stance: Stance legs.
        actuated_joints: Joint names of the entries of ``u`` (the robot's tuple, not a copy).
        legs: Leg names of the rows of ``wrench`` (the robot's tuple).
        info: Solver details (status text, timings).
    """

    u: FloatArray
    f: FloatArray
    wrench: FloatArray
    status: str
    violations: tuple[Violation, ...]
    solver: str
    objective: float
    eom_residual: float
    iterations: int
    stance: tuple[str, ...]
    actuated_joints: tuple[str, ...]
    legs: tuple[str, ...]
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """True when the torques are valid (``status == "solved"``)."""
        return self.status == "solved"

    def worst_violation(self) -> Violation | None:
        """The largest violation, or None."""
        return max(self.violations, key=lambda v: v.value) if self.violations else None

    def torques_by_joint(self) -> dict[str, float]:
        """Joint torques [N·m] by actuated joint name (``u``; not valid when infeasible)."""
        return dict(zip(self.actuated_joints, self.u.tolist(), strict=True))

    def wrench_by_leg(self) -> dict[str, dict[str, float]]:
        """Floor wrench by leg and component, ``{leg: {"fx": .., "fy", "fz", "mx", "my", "mz"}}``.

        Forces [N] and moments [N·m] on world-aligned axes at the sole centre (the rows of
        ``wrench``, component names :data:`quadruped_dyn.robot.WRENCH_COMPONENTS`); every leg is
        listed, swing legs with zeros.
        """
        return {
            leg: dict(zip(WRENCH_COMPONENTS, row.tolist(), strict=True))
            for leg, row in zip(self.legs, self.wrench, strict=True)
        }

    def __repr__(self) -> str:
        worst = self.worst_violation()
        worst_txt = f"{worst} {worst.unit}" if worst is not None else "none"
        umax = float(np.max(np.abs(self.u))) if self.u.size else 0.0
        return (
            f"TorqueSolution(status={self.status!r}, solver={self.solver!r}, "
            f"stance={self.stance}, k={self.u.size} torques [N·m] max |u| = {umax:.4g}, "
            f"L={len(self.legs)} leg wrenches [N, N·m], objective = {self.objective:.4g}, "
            f"eom residual = {self.eom_residual:.2e} [N, N·m], worst violation: {worst_txt})"
        )


@dataclass(frozen=True)
class Capabilities:
    """What a solver declares it can do; read by the callers, never inferred from its class.

    Attributes:
        inequalities: Enforces the contact conditions and torque limits (False: eq. 3 only, the
            violations are reported but not avoided).
        batched_wrench: Can serve the batched wrench-coordinate fast path of
            :func:`quadruped_dyn.torques.solve_sequence` (:mod:`quadruped_dyn.solvers.wrench`):
            with ``inequalities`` it provides :meth:`TorqueSolver.wrench_qp` and
            :attr:`TorqueSolver.kkt_tol`.
        warm_start: Re-uses its previous solution as the start of the next solve.
    """

    inequalities: bool = True
    batched_wrench: bool = False
    warm_start: bool = False


@dataclass(frozen=True, eq=False)
class QPResult:
    """The outcome of one QP solve by a backend.

    Attributes:
        x: The solution, shape (n,); None when the backend did not solve the problem.
        iterations: Backend iterations (0 when it does not say).
        info: Backend details (at least ``"status"``: the backend's status text).
    """

    x: FloatArray | None
    iterations: int
    info: dict[str, Any]

    @property
    def solved(self) -> bool:
        """True when the backend returned a solution."""
        return self.x is not None


class WrenchQP(ABC):
    r"""A QP of fixed sizes, solved for a sequence of data (one stance set of the fast path).

    ``min ½ xᵀHx + gᵀx  s.t.  A x = b,  l ≤ C x ≤ u`` (``±1e20`` in l, u: no bound). A
    workspace may warm start each solve from the previous one.
    """

    @abstractmethod
    def solve(
        self,
        H: FloatArray,
        g: FloatArray,
        A: FloatArray,
        b: FloatArray,
        C: FloatArray,
        l: FloatArray,  # noqa: E741 - the usual name of the lower bound
        u: FloatArray,
    ) -> QPResult:
        """Solve one QP.

        Args:
            H: Cost matrix, shape (n, n), symmetric positive definite.
            g: Cost vector, shape (n,).
            A: Equality rows, shape (n_eq, n).
            b: Their right-hand side, shape (n_eq,).
            C: Inequality rows, shape (n_in, n).
            l: Their lower bounds, shape (n_in,).
            u: Their upper bounds, shape (n_in,).

        Returns:
            The result; ``x`` None when not solved (the fast path then reroutes the sample to
            the per-sample path and its diagnosis).
        """


class TorqueSolver(ABC):
    """A torque solver: ``solve(problem) -> TorqueSolution``.

    Adding a solver is one module with a subclass and one line in the registry
    (:mod:`quadruped_dyn.solvers.registry`; see ``docs/solvers.md``). Subclasses set
    :attr:`name` and :attr:`capabilities` and implement :meth:`_solve_u`; the base class turns
    torques into the full solution (wrench, violations, residual) the same way for all. Solvers
    that enforce inequalities derive from
    :class:`~quadruped_dyn.solvers.diagnosis.QPTorqueSolver`, which adds the shared diagnosis
    of infeasible samples.

    Args:
        dynamics_tol: Relative residual of eq. (3) above which a solution is "infeasible".
    """

    name: str = "?"
    #: What the solver can do (see :class:`Capabilities`).
    capabilities: Capabilities = Capabilities()

    def __init__(self, *, dynamics_tol: float = 1e-6):
        self.dynamics_tol = dynamics_tol

    @property
    def kkt_tol(self) -> float:
        """Tolerance of the fast path's KKT verification of its batched active-set solutions.

        Relative; see :func:`quadruped_dyn.solvers.wrench.solve_wrench_batch`. 1e-10 here; a
        subclass overrides the property (ProxSuite: its ``eps_abs``).
        """
        return 1e-10

    @abstractmethod
    def _solve_u(self, problem: TorqueProblem) -> tuple[FloatArray, int, dict[str, Any]]:
        """Return (u, iterations, info) for the problem."""

    def solve(self, problem: TorqueProblem) -> TorqueSolution:
        """Solve one problem and report the conditions its torques violate."""
        u, iterations, info = self._solve_u(problem)
        return finish_solution(problem, u, self.name, iterations, info, self.dynamics_tol)

    def reset(self) -> None:  # noqa: B027 - stateless solvers have nothing to forget
        """Forget warm-start state (no-op for stateless solvers)."""

    def wrench_qp(self, n: int, n_eq: int, n_in: int) -> WrenchQP:
        """A workspace for the fast path's wrench-space QPs of one stance set.

        Provided by solvers whose capabilities have ``batched_wrench`` and ``inequalities``.

        Args:
            n: Variables (wrench components m).
            n_eq: Equality rows (base DoF).
            n_in: Inequality rows (contact rows and two-sided torque limits).

        Raises:
            SolverError: The solver does not serve the fast path's QPs.
        """
        raise SolverError(
            f"solver {self.name!r} declares no wrench-space QP (capabilities.batched_wrench with "
            "inequalities needs TorqueSolver.wrench_qp)"
        )


def finish_solution(
    problem: TorqueProblem,
    u: FloatArray,
    solver: str,
    iterations: int,
    info: dict[str, Any],
    dynamics_tol: float,
) -> TorqueSolution:
    """Wrench, violations and residual for torques ``u`` of a problem."""
    robot = problem.robot
    proj = problem.projection
    terms = proj.terms
    u = np.asarray(u, dtype=float)
    f = proj.F @ u + proj.f0
    wrench = np.zeros((len(robot.legs), 6))
    for (leg, comp), val in zip(terms.rows, f, strict=True):
        wrench[robot.leg_index(leg), comp] = val
    resid = terms.residual(problem.a, u, f)
    scale = max(1.0, float(np.max(np.abs(terms.A @ problem.a - terms.g))))
    eom = float(np.max(np.abs(resid))) if resid.size else 0.0
    eq_resid = problem.A_eq @ u - problem.b_eq
    violations = []
    eq_norm = float(np.max(np.abs(eq_resid))) if eq_resid.size else 0.0
    if not np.all(np.isfinite(u)):  # a backend's NaN passes every ">" test: never "solved"
        violations.append(Violation("dynamics", "", math.inf))
    elif eq_norm > dynamics_tol * scale:
        violations.append(Violation("dynamics", "", eq_norm))
    violations += contact_violations(
        robot.legs,
        wrench,
        terms.stance,
        problem.settings,
        problem.sole,
        CONTACT_COMPONENTS[terms.contact_model],
    )
    if problem.settings.torque_limits:
        over = np.abs(u) - problem.ub  # the limits (inf on stance legs with "swing")
        for i in np.flatnonzero(over > problem.settings.tol):
            joint = robot.actuated_joints[i]
            leg = next((lg for lg in robot.legs if joint in robot.leg_joints[lg]), "")
            violations.append(Violation("torque_limit", leg, float(over[i]), joint))
    status = "solved" if not violations else "infeasible"
    return TorqueSolution(
        u=u,
        f=f,
        wrench=wrench,
        status=status,
        violations=tuple(violations),
        solver=solver,
        objective=float(u @ (problem.weights * u)),
        eom_residual=eom,
        iterations=int(iterations),
        stance=terms.stance,
        actuated_joints=robot.actuated_joints,
        legs=robot.legs,
        info=info,
    )

r"""The shared diagnosis of samples a QP backend does not solve, and the base of QP solvers.

Every solver that enforces the inequalities (:class:`QPTorqueSolver`: ProxSuite, any
qpsolvers backend) hands the standard form (:meth:`TorqueProblem.standard_form
<quadruped_dyn.solvers.base.TorqueProblem.standard_form>`) to its backend. When the backend
solves it, its solution is the answer. When it does not (infeasible, or stopped without
converging), the backend's own status never decides alone; :func:`diagnose_unsolved` does, the
same way for every backend:

1. Is eq. (3) ``QC u = Q(Aẍ − g)`` solvable at all (least squares, the residual test of
   :func:`~quadruped_dyn.solvers.base.finish_solution`)? If not, no torque realises the motion
   (e.g. an unactuated direction about the line of two point feet): the least-squares torques
   are returned and the solution is reported with a ``"dynamics"`` violation.
2. Otherwise the **elastic QP** decides: eq. (3) kept exact, every inequality row (contact rows
   and finite torque bounds) relaxed by a slack ``s ≥ 0``,

   .. math::
       \min_{u, s}\ \sum s + 10^{-3} \sum s^2 + 10^{-6}\, u^T W u \quad \text{s.t.}\quad
       QC\,u = Q(A\ddot x - g),\quad G_i u - s \le h_i,\quad s \ge 0,

   always feasible. The L1 term finds the least total violation [N, N·m], so the violated rows
   are few and named; the small quadratic terms make it strictly convex (a unique answer).
   Relaxing eq. (3) too (ProxSuite's ``primal_infeasibility_solving``) would blame the dynamics
   for what is a contact condition. If the total slack is at most ``settings.tol`` the problem
   is feasible after all: the backend retries (:meth:`QPTorqueSolver._retry_qp`), and if that
   fails too the elastic torques (feasible, not minimal) are returned with
   ``info["fallback"] = "elastic"``. Otherwise the elastic torques are returned: the closest the
   motion gets to the conditions, a diagnosis and never valid torques; the base's
   ``finish_solution`` names each violated condition, leg and amount.

The elastic QP is always solved by ProxSuite (a core dependency) with the same settings, so
every backend reports exactly the same violations, amounts included, on an infeasible sample.

Tolerances: ProxSuite's tolerance is absolute, and float64 cannot resolve an absolute 1e-10 on
data of magnitude 1e6 or more (its spacing there is 1e-10): such a solve runs to its iteration
cap, for minutes (118 s for one sample at ``|v| = 1e4`` rad/s). :func:`attainable_tolerance`
raises the tolerance to ``100 ε`` times the problem's scale (:func:`qp_scale`) where that is
larger, which leaves every problem of scale below 4.5e3 N (every walk of the registered robots)
unchanged.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import proxsuite

from quadruped_dyn.solvers.base import QPResult, TorqueProblem, TorqueSolver
from quadruped_dyn.typing import FloatArray

__all__ = [
    "ELASTIC_EPS_ABS",
    "ELASTIC_MAX_ITER",
    "RESOLUTION_ULPS",
    "ElasticResult",
    "QPTorqueSolver",
    "attainable_tolerance",
    "diagnose_unsolved",
    "dynamics_scale",
    "elastic_qp",
    "qp_scale",
]

#: ProxSuite absolute tolerance of the elastic QP (the default of ``ProxQPSolver.eps_abs``).
ELASTIC_EPS_ABS = 1e-10
#: Iteration cap of the elastic QP (the default of ``ProxQPSolver.max_iter``).
ELASTIC_MAX_ITER = 10_000

#: Units of float64 round-off (``ε`` = 2.2e-16) times a problem's scale below which an absolute
#: QP tolerance is not asked for (:func:`attainable_tolerance`).
RESOLUTION_ULPS = 100.0

_dense = proxsuite.proxqp.dense
_INF = 1e20


def dynamics_scale(problem: TorqueProblem) -> float:
    """Scale of eq. (3)'s residual test: ``max(1, |A ẍ − g|_∞)`` [N, N·m]."""
    terms = problem.projection.terms
    return max(1.0, float(np.max(np.abs(terms.A @ problem.a - terms.g))))


def qp_scale(problem: TorqueProblem) -> float:
    """Magnitude of a problem's QP data [N, N·m]: :func:`dynamics_scale`, or larger bounds.

    The largest of ``max(1, |A ẍ − g|_∞)``, the contact rows' right-hand sides (``fz_min``, the
    wrench at zero torque) and eq. (3)'s, the numbers a QP solver's residuals are made of.
    """
    form = problem.standard_form()
    parts = [dynamics_scale(problem)]
    for arr in (form.h, form.b):
        finite = arr[np.isfinite(arr)]
        if finite.size:
            parts.append(float(np.max(np.abs(finite))))
    return max(parts)


def attainable_tolerance(eps_abs: float, scale: float) -> float:
    """An absolute tolerance that float64 can meet on data of magnitude ``scale``.

    Args:
        eps_abs: The tolerance asked for.
        scale: The data's magnitude (:func:`qp_scale`) [N, N·m].

    Returns:
        ``max(eps_abs, RESOLUTION_ULPS · ε · scale)``: ``eps_abs`` itself for a scale up to
        4.5e3 at the default 1e-10.
    """
    return max(eps_abs, RESOLUTION_ULPS * float(np.finfo(float).eps) * scale)


@dataclass(frozen=True, eq=False)
class ElasticResult:
    """Solution of the elastic QP.

    Attributes:
        u: Torques [N·m], shape (k,): eq. (3) holds, the inequalities as nearly as possible.
        iterations: ProxSuite iterations.
        status: ProxSuite's status name.
        slack: Total violation ``Σ max(s, 0)`` [N, N·m] (0 when the problem is feasible).
    """

    u: FloatArray
    iterations: int
    status: str
    slack: float


def elastic_qp(
    problem: TorqueProblem,
    *,
    eps_abs: float = ELASTIC_EPS_ABS,
    max_iter: int = ELASTIC_MAX_ITER,
) -> ElasticResult:
    """The elastic QP of the module docstring, solved by ProxSuite.

    Args:
        problem: The torque problem (its standard form is used).
        eps_abs: ProxSuite absolute tolerance (raised by :func:`attainable_tolerance` on data of
            large magnitude).
        max_iter: ProxSuite iteration cap.

    Returns:
        The closest torques and the total slack.
    """
    form = problem.standard_form()
    k = problem.robot.k
    finite_ub = np.isfinite(form.ub)
    finite_lb = np.isfinite(form.lb)
    eye = np.eye(k)
    Gi = np.vstack([form.G, eye[finite_ub], -eye[finite_lb]])
    hi = np.concatenate([form.h, form.ub[finite_ub], -form.lb[finite_lb]])
    r = Gi.shape[0]
    nx = k + r
    H = np.zeros((nx, nx))
    H[:k, :k] = np.diag(2e-6 * problem.weights)
    H[k:, k:] = 2e-3 * np.eye(r)
    g = np.concatenate([np.zeros(k), np.ones(r)])
    A = np.hstack([form.A, np.zeros((form.A.shape[0], r))])
    C = np.hstack([Gi, -np.eye(r)])
    l_box = np.concatenate([np.full(k, -_INF), np.zeros(r)])
    u_box = np.full(nx, _INF)
    qp = _dense.QP(nx, A.shape[0], r, True)
    qp.settings.eps_abs = attainable_tolerance(eps_abs, qp_scale(problem))
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.verbose = False
    qp.settings.eps_primal_inf = 1e-14  # the elastic problem is always feasible
    qp.init(H, g, A, form.b, C, np.full(r, -_INF), hi, l_box, u_box)
    qp.solve()
    x = np.array(qp.results.x)
    slack = float(np.sum(np.maximum(x[k:], 0.0)))
    return ElasticResult(x[:k], int(qp.results.info.iter), qp.results.info.status.name, slack)


def diagnose_unsolved(
    problem: TorqueProblem,
    first: QPResult,
    retry: Callable[[], QPResult | None],
    *,
    dynamics_tol: float,
    eps_abs: float = ELASTIC_EPS_ABS,
    max_iter: int = ELASTIC_MAX_ITER,
) -> tuple[FloatArray, int, dict[str, Any]]:
    """Torques of a problem the backend did not solve, decided as in the module docstring.

    Args:
        problem: The torque problem.
        first: The backend's failed result (its iterations and info are kept).
        retry: Called when the elastic QP finds the problem feasible: the backend's second
            attempt, or None when it has none.
        dynamics_tol: Relative residual of eq. (3) above which it is not solvable.
        eps_abs: ProxSuite tolerance of the elastic QP.
        max_iter: Its iteration cap.

    Returns:
        ``(u, iterations, info)`` for :func:`~quadruped_dyn.solvers.base.finish_solution`;
        info gains ``qp_infeasible``, ``dynamics_infeasible``, ``closest_status``, ``retry``
        (and ``retry_rows`` when the backend says which eq. 3 rows it retried on) or
        ``fallback`` as they apply.
    """
    form = problem.standard_form()
    info = dict(first.info)
    u_ls = np.asarray(np.linalg.lstsq(form.A, form.b, rcond=None)[0], dtype=np.float64)
    resid = np.max(np.abs(form.A @ u_ls - form.b), initial=0.0)
    if resid > dynamics_tol * dynamics_scale(problem):  # the test finish_solution applies
        info["qp_infeasible"] = True
        info["dynamics_infeasible"] = True
        return u_ls, first.iterations, info
    closest = elastic_qp(problem, eps_abs=eps_abs, max_iter=max_iter)
    info["closest_status"] = closest.status
    iterations = first.iterations + closest.iterations
    if closest.slack <= problem.settings.tol:
        again = retry()
        if again is not None:
            iterations += again.iterations
            info["retry"] = again.info.get("status", "")
            if "rows" in again.info:
                info["retry_rows"] = again.info["rows"]
            if again.solved:
                return np.asarray(again.x), iterations, info
        info["fallback"] = "elastic"
        return closest.u, iterations, info
    info["qp_infeasible"] = True
    return closest.u, iterations, info


class QPTorqueSolver(TorqueSolver):
    """Base of the solvers that enforce the inequalities by solving the standard form.

    A subclass implements :meth:`_solve_qp` (and optionally :meth:`_retry_qp`); every sample
    its backend does not solve is decided by :func:`diagnose_unsolved`, shared by all.
    """

    @property
    def elastic_eps_abs(self) -> float:
        """Tolerance of the elastic QP of the diagnosis (:data:`ELASTIC_EPS_ABS` here)."""
        return ELASTIC_EPS_ABS

    @property
    def elastic_max_iter(self) -> int:
        """Iteration cap of the elastic QP of the diagnosis (:data:`ELASTIC_MAX_ITER` here)."""
        return ELASTIC_MAX_ITER

    @abstractmethod
    def _solve_qp(self, problem: TorqueProblem) -> QPResult:
        """Solve ``problem.standard_form()`` with the backend."""

    def _retry_qp(self, problem: TorqueProblem) -> QPResult | None:
        """A second attempt after the diagnosis found the problem feasible (default: none)."""
        return None

    def _solve_u(self, problem: TorqueProblem) -> tuple[FloatArray, int, dict[str, Any]]:
        first = self._solve_qp(problem)
        if first.solved:
            return np.asarray(first.x), first.iterations, first.info
        return diagnose_unsolved(
            problem,
            first,
            lambda: self._retry_qp(problem),
            dynamics_tol=self.dynamics_tol,
            eps_abs=self.elastic_eps_abs,
            max_iter=self.elastic_max_iter,
        )

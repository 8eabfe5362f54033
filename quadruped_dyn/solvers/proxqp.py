r"""Minimum-norm torques with the contact conditions: a ProxSuite dense QP.

The problem of :mod:`quadruped_dyn.solvers.base`, over ``u`` alone (k variables):

.. math::
    \min_u\; u^T W u \quad \text{s.t.}\quad QC\,u = Q(A\ddot x - g)\ \text{(eq. 3)},\quad
    G (F u + f_0) \le c,\quad |u| \le u_{limit},

where ``F u + f0`` is the floor's wrench of eq. (37) and ``G, c`` hold (b.1) unilateral contact,
(b.2) the inscribed friction pyramid and the centre-of-pressure limits. Torque limits are
ProxSuite box constraints.

Warm start: one ProxSuite ``QP`` object is kept per problem structure (stance set and sizes) and
per thread, so consecutive samples of a trajectory with the same stance re-use its workspace and
start from the previous sample's primal and dual solution. One solver may be shared by several
threads (docs/threads.md): each thread warm starts from its own previous solves only, so a
thread's results are those it would get from a solver of its own.

The standard form (:meth:`~quadruped_dyn.solvers.base.TorqueProblem.standard_form`) is handed to
ProxSuite as it is (inequality rows with lower bound ``-1e20``, torque limits as box constraints).

Infeasible samples: when ProxSuite reports the problem primal infeasible (or stops without
converging), the shared diagnosis of :mod:`quadruped_dyn.solvers.diagnosis` decides (eq. 3 kept
exact, every inequality relaxed in an elastic QP); a retry after a false infeasibility report is
a cold solve whose infeasibility test cannot fire on a feasible problem, on eq. (3)'s unit-norm
rows and then, if that fails too, on its orthonormal rows.

Fast path: :meth:`ProxQPSolver.wrench_qp` gives :mod:`quadruped_dyn.solvers.wrench` a
warm-started ProxSuite workspace per stance set.
"""

from __future__ import annotations

import threading
from dataclasses import replace
from typing import Any

import numpy as np
import proxsuite

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.solvers.base import Capabilities, QPResult, TorqueProblem, WrenchQP
from quadruped_dyn.solvers.diagnosis import QPTorqueSolver, attainable_tolerance, qp_scale
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.validation import MAX_ITER, MAX_QP_EPS_ABS, bounded_int, real_number

__all__ = ["ProxQPSolver"]

_dense = proxsuite.proxqp.dense
_Status = proxsuite.proxqp.QPSolverOutput
_Guess = proxsuite.proxqp.InitialGuess


def _info(results: Any) -> dict[str, Any]:
    """ProxSuite's status, solve time [µs] and residuals, as the solution's ``info``."""
    return {
        "status": results.info.status.name,
        "solve_time_us": float(results.info.solve_time),
        "primal_residual": float(results.info.pri_res),
        "dual_residual": float(results.info.dua_res),
    }


class ProxQPSolver(QPTorqueSolver):
    """ProxSuite dense QP, warm-started across samples of the same stance structure.

    Args:
        eps_abs: Absolute primal/dual tolerance of ProxSuite, in (0, 1e-7]
            (:data:`~quadruped_dyn.validation.MAX_QP_EPS_ABS`). 1e-10 keeps torques within
            ~1e-9 N·m of the exact optimum (the tests compare to 1e-8). On problems of scale
            above 4.5e3 N it is raised to what float64 resolves there
            (:func:`~quadruped_dyn.solvers.diagnosis.attainable_tolerance`).
        max_iter: Iteration cap, in [1, 1 000 000] (:data:`~quadruped_dyn.validation.MAX_ITER`).
        warm_start: Start each solve from the previous solution of the same structure.
        update_preconditioner: Recompute ProxSuite's Ruiz preconditioner at every update.
        dynamics_tol: Relative residual of eq. (3) above which a solution is "infeasible".
        eps_primal_inf: ProxSuite's primal infeasibility threshold, > 0.

    Raises:
        InvalidInput: A tolerance that is not finite and > 0 (or eps_abs above 1e-7), an
            iteration cap out of range.
    """

    name = "proxsuite"
    capabilities = Capabilities(inequalities=True, batched_wrench=True, warm_start=True)

    def __init__(
        self,
        *,
        eps_abs: float = 1e-10,
        max_iter: int = 10_000,
        warm_start: bool = True,
        update_preconditioner: bool = True,
        dynamics_tol: float = 1e-6,
        eps_primal_inf: float = 1e-4,
    ):
        super().__init__(dynamics_tol=dynamics_tol)
        self.eps_primal_inf = real_number(
            "eps_primal_inf", eps_primal_inf, minimum=0.0, strict=True
        )
        self.eps_abs = real_number("eps_abs", eps_abs, minimum=0.0, strict=True)
        if self.eps_abs > MAX_QP_EPS_ABS:  # eps_abs = 1 made a standing robot "infeasible"
            raise InvalidInput(
                "eps_abs",
                f"{self.eps_abs!r}; must be <= {MAX_QP_EPS_ABS:g}: a looser solve leaves "
                "violations above the reporting tolerance (docs/limits.md)",
            )
        self.max_iter = bounded_int("max_iter", max_iter, maximum=MAX_ITER)
        self.warm_start = warm_start
        self.update_preconditioner = update_preconditioner
        if not warm_start:
            self.capabilities = replace(self.capabilities, warm_start=False)
        self._local = threading.local()  # per thread: {problem key: ProxSuite QP}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        del state["_local"]  # workspaces are per thread and per process: not pickled
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    @property
    def _qps(self) -> dict[tuple[tuple[str, ...], int, int], Any]:
        """The calling thread's warm-start workspaces, by problem key."""
        local = self._local
        qps: dict[tuple[tuple[str, ...], int, int], Any] | None = getattr(local, "qps", None)
        if qps is None:
            qps = {}
            local.qps = qps
        return qps

    @property
    def kkt_tol(self) -> float:
        """The fast path's KKT tolerance: ProxSuite's ``eps_abs``."""
        return self.eps_abs

    @property
    def elastic_eps_abs(self) -> float:
        """The diagnosis's elastic QP uses this solver's ``eps_abs``."""
        return self.eps_abs

    @property
    def elastic_max_iter(self) -> int:
        """The diagnosis's elastic QP uses this solver's ``max_iter``."""
        return self.max_iter

    def reset(self) -> None:
        """Drop the cached QP workspaces of every thread (next solves are cold)."""
        self._local = threading.local()

    def new_qp(self, n: int, n_eq: int, n_in: int, *, box: bool = True) -> Any:
        """A ProxSuite dense QP of these sizes with this solver's settings.

        Args:
            n: Variables.
            n_eq: Equality rows.
            n_in: Inequality rows.
            box: With box constraints on the variables.
        """
        qp = _dense.QP(n, n_eq, n_in, box)
        s = qp.settings
        s.eps_abs = self.eps_abs
        s.eps_rel = 0.0
        s.max_iter = self.max_iter
        s.verbose = False
        # ProxSuite's infeasibility test (threshold 1e-4, its default) stops infeasible samples
        # after a few iterations, but it also fires on some feasible ones: every "not solved" is
        # therefore decided by the shared diagnosis, never by this test alone.
        s.eps_primal_inf = self.eps_primal_inf
        s.initial_guess = (
            _Guess.WARM_START_WITH_PREVIOUS_RESULT
            if self.warm_start
            else _Guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        )
        return qp

    def wrench_qp(self, n: int, n_eq: int, n_in: int) -> WrenchQP:
        """A warm-started ProxSuite workspace for the fast path (see :class:`TorqueSolver`)."""
        return _ProxWrenchQP(self, n, n_eq, n_in)

    @staticmethod
    def _matrices(problem: TorqueProblem, *, orthonormal: bool = False) -> tuple[FloatArray, ...]:
        form = problem.standard_form(orthonormal=orthonormal)
        l_in = np.full(form.G.shape[0], -1e20)
        return form.P, form.q, form.A, form.b, form.G, l_in, form.h, form.lb, form.ub

    def _solve_qp(self, problem: TorqueProblem) -> QPResult:
        k = problem.robot.k
        key = problem.key
        args = self._matrices(problem)
        qp = self._qps.get(key)
        if qp is None or not self.warm_start:
            qp = self.new_qp(k, problem.A_eq.shape[0], problem.G.shape[0])
            qp.init(*args)
            if self.warm_start:
                self._qps[key] = qp
        else:
            qp.update(*args, update_preconditioner=self.update_preconditioner)
        qp.settings.eps_abs = attainable_tolerance(self.eps_abs, qp_scale(problem))
        qp.solve()
        res = qp.results
        iterations = int(res.info.iter)
        if res.info.status == _Status.PROXQP_SOLVED:
            return QPResult(np.array(res.x), iterations, _info(res))
        self._qps.pop(key, None)  # do not warm start the next sample from a failed solve
        return QPResult(None, iterations, _info(res))

    def _retry_qp(self, problem: TorqueProblem) -> QPResult:
        """Cold solves whose infeasibility test cannot fire on a feasible problem.

        Called when ProxSuite's first solve failed but the elastic QP found the problem
        feasible: first on the unit-norm rows of eq. (3), then, if that fails too (e.g. the
        iteration cap at ``eps_abs = 1e-12`` on a Collie-2 trot sample), on its orthonormal
        rows (:meth:`TorqueProblem.standard_form`), which ProxSuite solves far more easily.
        """
        iterations = 0
        for orthonormal in (False, True):
            args = self._matrices(problem, orthonormal=orthonormal)
            exact = self.new_qp(problem.robot.k, args[2].shape[0], problem.G.shape[0])
            exact.settings.initial_guess = _Guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            exact.settings.eps_primal_inf = 1e-14
            exact.settings.eps_abs = attainable_tolerance(self.eps_abs, qp_scale(problem))
            exact.init(*args)
            exact.solve()
            res = exact.results
            iterations += int(res.info.iter)
            rows = "orthonormal" if orthonormal else "unit"
            info = {"status": res.info.status.name, "rows": rows}
            if res.info.status == _Status.PROXQP_SOLVED:
                return QPResult(np.array(res.x), iterations, info)
            if problem.standard_form(orthonormal=True) is problem.standard_form():
                break  # no other form to try
        return QPResult(None, iterations, info)


class _ProxWrenchQP(WrenchQP):
    """One stance set's wrench-space QPs: one ProxSuite workspace, warm-started.

    The wrench-space matrices of one stance set change slowly along a trajectory (G_f is
    constant): the Ruiz preconditioner of the workspace's first sample is kept (faster; the
    accuracy is ProxSuite's eps_abs either way, checked against the reference path in
    tests/test_fast_path.py). After a failed solve the next one starts afresh.
    """

    def __init__(self, solver: ProxQPSolver, n: int, n_eq: int, n_in: int):
        self._solver = solver
        self._sizes = (n, n_eq, n_in)
        self._qp: Any = None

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
        """Solve one QP (see :meth:`WrenchQP.solve`)."""
        args = (H, g, A, b, C, l, u)
        if self._qp is None or not self._solver.warm_start:
            self._qp = self._solver.new_qp(*self._sizes, box=False)
            self._qp.init(*args)
        else:
            self._qp.update(*args, update_preconditioner=False)
        qp = self._qp
        qp.solve()
        res = qp.results
        if res.info.status != _Status.PROXQP_SOLVED:
            self._qp = None  # do not warm start from a failed solve
            return QPResult(None, int(res.info.iter), _info(res))
        return QPResult(np.array(res.x), int(res.info.iter), _info(res))

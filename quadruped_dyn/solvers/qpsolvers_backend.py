r"""Any QP solver installed for qpsolvers: ``solver="qpsolvers:NAME"``.

The standard form of the torque problem
(:meth:`~quadruped_dyn.solvers.base.TorqueProblem.standard_form`,
``min ½ uᵀPu + qᵀu  s.t.  G u ≤ h,  A u = b,  lb ≤ u ≤ ub``, with eq. (3) as orthonormal rows, the
variant first-order solvers need) is handed to
``qpsolvers.solve_problem`` with ``solver=NAME`` (quadprog, osqp, daqp, piqp, clarabel, highs,
proxqp, ...: whatever ``qpsolvers.available_solvers`` lists). Infinite torque bounds are dropped
(partly infinite ones become rows of G), dense matrices are converted to CSC for the solvers
that only take sparse ones. A sample the backend does not solve is decided by the shared
diagnosis (:mod:`quadruped_dyn.solvers.diagnosis`), so every backend names the same violations
as the default ``"proxsuite"``.

Accuracy: :data:`DEFAULT_OPTIONS` makes the first-order and interior-point backends that were
tested converge far below the contact conditions' reporting tolerance (``ContactSettings.tol`` =
1e-6); every option can be overridden (``make_solver("qpsolvers:osqp", eps_abs=1e-7)``). quadprog
(Goldfarb-Idnani, an exact active-set method) needs none. See ``docs/solvers.md`` for the
tolerances the tests assert.

The backend also serves the fast path of :func:`quadruped_dyn.torques.solve_sequence`: the
wrench-space QPs that the batched active set does not settle are solved by the same backend.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from quadruped_dyn.exceptions import InvalidInput, SolverError
from quadruped_dyn.solvers.base import Capabilities, QPResult, TorqueProblem, WrenchQP
from quadruped_dyn.solvers.diagnosis import QPTorqueSolver
from quadruped_dyn.typing import FloatArray

if TYPE_CHECKING:
    import qpsolvers

__all__ = ["DEFAULT_OPTIONS", "PREFIX", "QPSolversSolver", "installed_backends"]

#: Registry names of this backend are ``PREFIX + NAME``.
PREFIX = "qpsolvers:"


def _osqp_options() -> dict[str, Any]:
    """OSQP at tight tolerances with solution polishing (its 1.x names, or 0.6's)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major = int(version("osqp").split(".")[0])
    except (PackageNotFoundError, ValueError):
        major = 0
    if major >= 1:  # "polish" was renamed; raise_error's default is about to change
        return {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "raise_error": False}
    return {"eps_abs": 1e-9, "eps_rel": 1e-9, "polish": True}


#: Options given to a backend unless the caller gives its own (tested ones only).
#: OSQP (ADMM, first order): tight tolerances and solution polishing, which re-solves the KKT
#: system of the active set it found, so its torques agree with quadprog to ~1e-11 relative on
#: the tests' walks. ProxQP through qpsolvers: the engine's own ProxSuite tolerance.
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": _osqp_options(),
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
}

_INF = 1e20


def installed_backends() -> tuple[str, ...]:
    """The qpsolvers solvers installed here (``qpsolvers.available_solvers``), sorted."""
    import qpsolvers

    return tuple(sorted(qpsolvers.available_solvers))


def _iterations(solution: qpsolvers.Solution) -> int:
    """Iterations from a qpsolvers solution's extras (0 when the backend does not say)."""
    extras = solution.extras or {}
    it = getattr(extras.get("info"), "iter", None)
    if it is None:
        it = extras.get("iterations")
    if it is None:
        return 0
    return int(np.ravel(it)[0])  # quadprog: (iterations, constraints dropped)


class QPSolversSolver(QPTorqueSolver):
    """A qpsolvers backend on the standard form, with the shared diagnosis.

    Args:
        backend: A name of ``qpsolvers.available_solvers`` (e.g. ``"quadprog"``, ``"osqp"``).
        dynamics_tol: Relative residual of eq. (3) above which a solution is "infeasible".
        **options: Backend options (forwarded to ``qpsolvers.solve_problem``), on top of
            :data:`DEFAULT_OPTIONS`.

    Raises:
        InvalidInput: ``backend`` is not an installed qpsolvers solver (the message lists them).
    """

    capabilities = Capabilities(inequalities=True, batched_wrench=True, warm_start=False)

    def __init__(self, backend: str, *, dynamics_tol: float = 1e-6, **options: Any):
        super().__init__(dynamics_tol=dynamics_tol)
        installed = installed_backends()
        if backend not in installed:
            raise InvalidInput(
                "solver",
                f"{PREFIX}{backend!s}: {backend!r} is not an installed qpsolvers solver; "
                f"installed: {', '.join(installed) or 'none'}",
            )
        self.backend = backend
        self.name = f"{PREFIX}{backend}"
        self.options = {**DEFAULT_OPTIONS.get(backend, {}), **options}
        import qpsolvers

        self._sparse = backend not in qpsolvers.dense_solvers

    def _solve_qp(self, problem: TorqueProblem) -> QPResult:
        form = problem.standard_form(orthonormal=True)
        return self.solve_arrays(*form.astuple())

    def _retry_qp(self, problem: TorqueProblem) -> QPResult | None:
        """The diagnosis found the problem feasible: try eq. (3)'s unit-norm rows instead."""
        form = problem.standard_form()
        if form is problem.standard_form(orthonormal=True):
            return None  # the same problem again would fail again
        res = self.solve_arrays(*form.astuple())
        return QPResult(res.x, res.iterations, {**res.info, "rows": "unit"})

    def wrench_qp(self, n: int, n_eq: int, n_in: int) -> WrenchQP:
        """The fast path's wrench-space QPs, by this backend (see :class:`TorqueSolver`)."""
        return _QPSolversWrenchQP(self)

    def solve_arrays(
        self,
        P: FloatArray,
        q: FloatArray,
        G: FloatArray,
        h: FloatArray,
        A: FloatArray,
        b: FloatArray,
        lb: FloatArray | None,
        ub: FloatArray | None,
    ) -> QPResult:
        """Solve ``min ½ xᵀPx + qᵀx  s.t.  G x ≤ h,  A x = b,  lb ≤ x ≤ ub`` by the backend.

        Args:
            P: Shape (n, n), symmetric positive definite.
            q: Shape (n,).
            G: Shape (r, n) (r may be 0).
            h: Shape (r,).
            A: Shape (p, n) (p may be 0).
            b: Shape (p,).
            lb: Shape (n,) with ``-inf`` for no bound, or None.
            ub: Shape (n,) with ``+inf`` for no bound, or None.

        Returns:
            The solution, ``x`` None when the backend reports none.

        Raises:
            InvalidInput: The backend rejects an option.
            SolverError: The backend failed for a reason other than infeasibility.
        """
        import qpsolvers
        import scipy.sparse as spa

        n = q.shape[0]
        lb_ = np.full(n, -np.inf) if lb is None else lb
        ub_ = np.full(n, np.inf) if ub is None else ub
        fin_lb, fin_ub = np.isfinite(lb_), np.isfinite(ub_)
        if fin_lb.all() and fin_ub.all():
            box: tuple[FloatArray | None, FloatArray | None] = (lb_, ub_)
        else:  # only finite bounds, as rows of G (solvers differ in how they take infinities)
            eye = np.eye(n)
            G = np.vstack([G, eye[fin_ub], -eye[fin_lb]])
            h = np.concatenate([h, ub_[fin_ub], -lb_[fin_lb]])
            box = (None, None)
        Gx, hx = (G, h) if G.shape[0] else (None, None)
        Ax, bx = (A, b) if A.shape[0] else (None, None)
        if self._sparse:
            P = spa.csc_matrix(P)
            Gx = None if Gx is None else spa.csc_matrix(Gx)
            Ax = None if Ax is None else spa.csc_matrix(Ax)
        prob = qpsolvers.Problem(P, q, Gx, hx, Ax, bx, *box)
        try:
            with warnings.catch_warnings():
                # a backend's "not solved" warning: the status is in the result's info
                warnings.filterwarnings("ignore", module="qpsolvers")
                sol = qpsolvers.solve_problem(prob, solver=self.backend, **self.options)
        except TypeError as exc:
            raise InvalidInput(
                "solver options", f"{self.name} rejects {sorted(self.options)}: {exc}"
            ) from exc
        except qpsolvers.QPError as exc:
            raise SolverError(f"{self.name} failed: {exc}") from exc
        raw = getattr((sol.extras or {}).get("info"), "status", None)  # OSQP, ProxQP
        info: dict[str, Any] = {
            "status": str(raw) if raw is not None else ("solved" if sol.found else "not solved"),
            "backend": self.backend,
        }
        solve_time = getattr(sol, "solve_time", None)  # qpsolvers >= 4.4
        if solve_time is not None:
            info["solve_time_us"] = float(solve_time) * 1e6
        x = np.asarray(sol.x, dtype=float) if sol.found and sol.x is not None else None
        if x is not None and not np.all(np.isfinite(x)):
            x = None
            info["status"] = "non-finite solution"
        return QPResult(x, _iterations(sol), info)


class _QPSolversWrenchQP(WrenchQP):
    """The fast path's QPs ``l ≤ C x ≤ u`` as ``G x ≤ h`` rows for a qpsolvers backend."""

    def __init__(self, solver: QPSolversSolver):
        self._solver = solver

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
        """Solve one QP (see :meth:`WrenchQP.solve`); ``±1e20`` bounds are dropped."""
        up = u < _INF
        lo = l > -_INF
        G = np.vstack([C[up], -C[lo]])
        h = np.concatenate([u[up], -l[lo]])
        return self._solver.solve_arrays(H, g, G, h, A, b, None, None)

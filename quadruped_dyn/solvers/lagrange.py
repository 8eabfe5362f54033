r"""Closed-form minimum-norm torques: eq. (27), Lagrange's multiplier method.

Minimising ``Σ u_i²`` (eq. 26) subject to eq. (3) ``Q C u = Q (A ẍ − g)`` gives the linear
system of eq. (27)

.. math::
    \begin{bmatrix} QC & 0 \\ 2I & -(QC)^T \end{bmatrix}
    \begin{bmatrix} u \\ \lambda \end{bmatrix} =
    \begin{bmatrix} Q(A\ddot x - g) \\ 0 \end{bmatrix},

whose solution is the minimum-norm solution ``u = (QC)⁺ Q(Aẍ − g)``. It is computed by a
least-squares solve (LAPACK ``gelsd``, SVD based), which stays exact when ``QC`` is rank deficient
and, when eq. (3) has no solution at all, returns the least-squares torques and the solution is
reported with a ``"dynamics"`` violation. With ``objective="joule"`` the same is done in the
weighted variables ``W^{1/2} u``. The contact conditions (b.1), (b.2), the centre of pressure and
the torque limits are not enforced (the paper's point of sec. 3.2) but every violation is
reported.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla

from quadruped_dyn.solvers.base import Capabilities, TorqueProblem, TorqueSolver
from quadruped_dyn.typing import FloatArray

__all__ = ["LagrangeSolver", "kkt_system_27"]


def kkt_system_27(problem: TorqueProblem) -> tuple[FloatArray, FloatArray]:
    """The literal matrix and right-hand side of eq. (27) (torque objective), for checks.

    Returns:
        ``(K, rhs)`` with K of shape (n − m + k, k + n − m) and rhs of shape (n − m + k,).
    """
    QC, r = problem.A_eq, problem.b_eq
    p, k = QC.shape
    W = np.diag(problem.weights)
    K = np.block([[QC, np.zeros((p, p))], [2.0 * W, -QC.T]])
    rhs = np.concatenate([r, np.zeros(k)])
    return K, rhs


class LagrangeSolver(TorqueSolver):
    """Eq. (27): minimum-norm (or minimum-Joule) torques satisfying eq. (3); no inequalities."""

    name = "lagrange"
    capabilities = Capabilities(inequalities=False, batched_wrench=True, warm_start=False)

    def _solve_u(self, problem: TorqueProblem) -> tuple[FloatArray, int, dict[str, Any]]:
        w_sqrt = np.sqrt(problem.weights)
        M = problem.A_eq / w_sqrt[None, :]
        if M.shape[0] == 0:
            return np.zeros(problem.robot.k), 0, {"rank": 0}
        z, _, rank, _ = sla.lstsq(M, problem.b_eq, lapack_driver="gelsd", check_finite=False)
        return z / w_sqrt, 0, {"rank": int(rank)}

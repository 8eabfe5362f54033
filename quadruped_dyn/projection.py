r"""Constraint projection of sec. 2.3 and App. A (eq. 3, 33-40).

With ``Λ = E A⁻¹ Eᵀ`` (the inverse operational-space inertia of the contacts):

* eq. (37): ``f(u) = −Λ⁻¹ {E A⁻¹ (C u + g) + h}``, written here ``f(u) = F u + f0``;
* eq. (38): ``ẍ(u) = P (C u + g) − A⁻¹ Eᵀ Λ⁻¹ h``;
* eq. (40): ``P = A⁻¹ − A⁻¹ Eᵀ Λ⁻¹ E A⁻¹`` and ``Q = E_p P``;
* eq. (3)/(39): ``Q C u = Q (A ẍ − g)``, the ``n − m`` equations left once ``Eᵀ f`` is eliminated.

``E_p`` (eq. 33) is chosen as an **orthonormal basis of the null space of E** (its rows are
orthonormal and orthogonal to every row of E, taken from the SVD of E). Then ``E* = [E_p; E]`` is
invertible, ``range(P) = null(E)``, and eq. (3) holds if and only if some ``f`` satisfies the full
eq. (2) — the reduction loses nothing.

Numerics: Cholesky factorizations of A and of Λ; A⁻¹ is formed only because P needs it by
definition (by a Cholesky solve against the identity). A rank-deficient E (a stretched or singular
stance leg) raises :class:`~quadruped_dyn.exceptions.SingularConfiguration` naming the leg whose
own Jacobian block is worst conditioned and its smallest relative singular value; nothing is
regularized silently.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from quadruped_dyn.dynamics import DynamicsTerms
from quadruped_dyn.exceptions import InvalidInput, SingularConfiguration
from quadruped_dyn.typing import FloatArray
from quadruped_dyn.validation import finite_vector

__all__ = ["DEFAULT_SINGULAR_TOL", "Projection", "compute_projection"]

#: Relative singular value of E below which the stance is called singular. Round-off in E is
#: ~1e-16 relative, so 1e-8 separates "exactly singular" from "badly conditioned but valid" by
#: eight orders of magnitude either way.
DEFAULT_SINGULAR_TOL = 1e-8


@dataclass(frozen=True, eq=False)
class Projection:
    r"""P, Q, E_p of eq. (40) and the affine maps u ↦ f (eq. 37) and u ↦ ẍ (eq. 38).

    Attributes:
        terms: The dynamics terms it was built from.
        P: Shape (n, n), eq. (40).
        E_p: Shape (n − m, n); orthonormal rows spanning null(E) (eq. 33).
        Q: ``E_p P``, shape (n − m, n), eq. (40).
        F: Linear part of f(u), shape (m, k): ``−Λ⁻¹ E A⁻¹ C``.
        f0: Constant part of f(u), shape (m,): ``−Λ⁻¹ (E A⁻¹ g + h)``.
        QC: ``Q C``, shape (n − m, k), the matrix of eq. (3) and (27).
        sigma_min: Smallest singular value of E relative to its largest (1.0 when m = 0).
    """

    terms: DynamicsTerms
    P: FloatArray
    E_p: FloatArray
    Q: FloatArray
    F: FloatArray
    f0: FloatArray
    QC: FloatArray
    sigma_min: float
    _chol_A: tuple[FloatArray, bool]
    _AinvEt: FloatArray
    _LamInv_h: FloatArray

    def forces(self, u: ArrayLike) -> FloatArray:
        """Constraint wrench components f(u) of eq. (37), shape (m,), in ``terms.rows`` order.

        Args:
            u: Joint torques [N·m], shape (k,).
        """
        u = finite_vector("u", u, self.F.shape[1])
        return self.F @ u + self.f0

    def accelerations(self, u: ArrayLike) -> FloatArray:
        """Accelerations ẍ(u) of eq. (38), shape (n,).

        Args:
            u: Joint torques [N·m], shape (k,).
        """
        t = self.terms
        u = finite_vector("u", u, t.C.shape[1])
        return self.P @ (t.C @ u + t.g) - self._AinvEt @ self._LamInv_h

    def rhs(self, a: ArrayLike) -> FloatArray:
        """Right-hand side ``Q (A ẍ − g)`` of eq. (3), shape (n − m,).

        Args:
            a: Accelerations ẍ, shape (n,).
        """
        acc = np.asarray(a, dtype=np.float64)
        if acc.shape != (self.terms.n,):
            raise InvalidInput("a", f"shape {acc.shape}, expected ({self.terms.n},)")
        return self.Q @ (self.terms.A @ acc - self.terms.g)

    def solve_A(self, b: FloatArray) -> FloatArray:
        """``A⁻¹ b`` by the Cholesky factor of A."""
        x: FloatArray = sla.cho_solve(self._chol_A, b)
        return x


def _diagnose_singular(terms: DynamicsTerms, s_rel: float, tol: float) -> NoReturn:
    """Name the stance leg whose own rows of E, on its own columns, are worst conditioned."""
    worst_leg, worst = terms.stance[0] if terms.stance else "", np.inf
    scale = np.linalg.norm(terms.E, 2) if terms.m else 1.0
    for leg in terms.stance:
        rows = [i for i, (lg, _) in enumerate(terms.rows) if lg == leg]
        block = terms.E[rows]
        cols = np.flatnonzero(np.any(block != 0.0, axis=0))
        # the leg's own joints: columns no other stance leg uses
        others = [i for i, (lg, _) in enumerate(terms.rows) if lg != leg]
        if others:
            shared = np.any(terms.E[others] != 0.0, axis=0)
            cols = np.array([c for c in cols if not shared[c]], dtype=int)
        if cols.size == 0:
            sig = 0.0
        else:
            sv = np.linalg.svd(block[:, cols], compute_uv=False)
            sig = float(sv[-1] / scale) if sv.size >= len(rows) else 0.0
        if sig < worst:
            worst_leg, worst = leg, sig
    raise SingularConfiguration(
        worst_leg,
        s_rel,
        detail=(
            f"rank-deficient E (tolerance {tol:.1e}); the leg's own block has relative "
            f"sigma_min {worst:.3e} (stretched knee or aligned joint axes)"
        ),
    )


def compute_projection(
    terms: DynamicsTerms, *, singular_tol: float = DEFAULT_SINGULAR_TOL
) -> Projection:
    """Build P, Q, E_p, f(u) and ẍ(u) of eq. (37)-(40) from the dynamics terms.

    Args:
        terms: From :func:`quadruped_dyn.dynamics.compute_terms`.
        singular_tol: Relative singular value of E below which the stance is singular.

    Returns:
        The projection.

    Raises:
        SingularConfiguration: E is rank deficient (leg and smallest singular value named).
    """
    A, g, C, E, h = terms.A, terms.g, terms.C, terms.E, terms.h
    n, m = terms.n, terms.m
    chol_A = sla.cho_factor(A, lower=True, check_finite=False)
    Ainv = sla.cho_solve(chol_A, np.eye(n), check_finite=False)
    if m == 0:
        P = Ainv
        E_p = np.eye(n)
        F = np.zeros((0, C.shape[1]))
        f0 = np.zeros(0)
        AinvEt = np.zeros((n, 0))
        LamInv_h = np.zeros(0)
        s_rel = 1.0
    else:
        if m > n:
            _diagnose_singular(terms, 0.0, singular_tol)
        U, s, Vt = np.linalg.svd(E, full_matrices=True)
        s_rel = float(s[-1] / s[0]) if s[0] > 0 else 0.0
        if s_rel < singular_tol:
            _diagnose_singular(terms, s_rel, singular_tol)
        E_p = Vt[m:].copy()
        AinvEt = Ainv @ E.T
        Lam = E @ AinvEt
        chol_L = sla.cho_factor(Lam, lower=True, check_finite=False)
        LamInv_E_Ainv = sla.cho_solve(chol_L, AinvEt.T, check_finite=False)  # (m, n)
        P = Ainv - AinvEt @ LamInv_E_Ainv
        P = 0.5 * (P + P.T)
        F = -LamInv_E_Ainv @ C
        LamInv_h = sla.cho_solve(chol_L, h, check_finite=False)
        f0 = -(LamInv_E_Ainv @ g) - LamInv_h
    Q = E_p @ P
    QC = Q @ C
    for arr in (P, E_p, Q, F, f0, QC):
        arr.setflags(write=False)
    return Projection(
        terms=terms,
        P=P,
        E_p=E_p,
        Q=Q,
        F=F,
        f0=f0,
        QC=QC,
        sigma_min=s_rel,
        _chol_A=chol_A,
        _AinvEt=AinvEt,
        _LamInv_h=LamInv_h,
    )

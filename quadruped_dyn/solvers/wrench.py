r"""Trajectory mode: the torque problem of many samples in wrench coordinates, batched.

The torque problem of :mod:`quadruped_dyn.solvers.base` is posed over u with eq. (3)
``Q C u = Q (A ẍ − g)``. Eq. (3) holds if and only if ``C u − (A ẍ − g) ∈ range(Eᵀ)``
(``E_p P y = 0 ⇔ P y = 0 ⇔ y ∈ range(Eᵀ)``, App. A), i.e. if and only if some f satisfies
eq. (2) ``A ẍ = C u + g + Eᵀ f``. Split eq. (2) into the unactuated (base, subscript b) and
actuated (subscript a) rows, with ``τ = A ẍ − g`` from Pinocchio's inverse dynamics:

.. math::
    E_b^T f = \tau_b, \qquad u = \tau_a - E_a^T f .

When ẍ is consistent with the constraints (``E ẍ + h = 0``, eq. 32), this f is exactly the
wrench of eq. (37) for that u (they differ by ``Λ⁻¹ (E ẍ + h)``), so the problem over f

.. math::
    \min_f (\tau_a - E_a^T f)^T W (\tau_a - E_a^T f) \ \text{s.t.}\ E_b^T f = \tau_b,\
    G_f f \le c_f,\ lb \le \tau_a - E_a^T f \le ub

has the same torques as the problem over u, with m variables instead of k and neither A⁻¹,
P, Q nor E_p (no Cholesky of A, no SVD of E). Its closed form without inequalities (the
minimiser of eq. 26/21 under eq. 3, i.e. eq. 27) is one small KKT solve per sample, done for all
samples of a stance set at once; when it already satisfies every inequality it *is* the QP
optimum (a strictly convex QP whose unconstrained-by-inequalities minimiser is feasible), and the
QP is skipped. The other samples go to a batched primal active-set iteration whose result is
accepted only when the KKT conditions are verified (so it is the QP optimum, found by whatever
path). The stance sets with the same number of legs (whose contact rows are the same) are one
batch, each sample with its own legs and torque bounds (a crawl's four three-leg sets at once);
each round's KKT systems are solved by block elimination on the equality-constrained KKT
matrix, factorised once per sample in one batched call, i.e. as ``|S| × |S|`` systems of the
active rows S, and checked by the residual of the full KKT system. The rounds themselves run
compiled (:mod:`quadruped_dyn.solvers._active_set`, each sample warm-started from its stance
set's previous one) where the package was built with a C compiler, otherwise in numpy, all
samples of a round at once (:data:`COMPILED_ROUNDS`).

**Rank-deficient base rows** (two point feet: nothing acts about the line through them, so
``E_b`` has rank nb − 1; one point foot: m = 3 < nb) stay on this path: the base rows are reduced
to their rank in batch by the SVD ``E_b = U S Vᵀ`` of the (Ng, m, nb) stack, ``(E_b V)ᵀ f = Vᵀ
τ_b`` without the components of zero singular value, which ``τ_b`` must not have (a motion no
torque realises; checked, such samples go to the reference path's diagnosis).

**Infeasible samples** are decided and diagnosed here too. The active set gives a sample up as
soon as its active set repeats (an exact cycle: an infeasible sample cannot converge, and used to
spend every round of :data:`ACTIVE_SET_ROUNDS`); what it does not settle goes to the
diagnosis's elastic QP (:mod:`quadruped_dyn.solvers.diagnosis`) written in wrench coordinates,
the same rows and objective as in u-space so the same minimiser, solved exactly on a working set
of rows (started from the rows the active set last held active for the sample and the previous
infeasible sample's: consecutive samples bind the same rows, so one working-set solve instead of
two or three): compiled, all infeasible samples of a group in one call, each working set's QP by
a primal active set (:data:`COMPILED_ELASTIC`, :func:`_elastic_compiled`); otherwise by
quadprog, each QP taken from the sample's QP over all rows, built in batch for the group's
infeasible samples (:func:`_elastic_qp`). A total slack above the reporting
tolerance makes the sample infeasible, its elastic torques the closest ones, and the batched
checks name each violated condition, leg and amount as the reference path does. The rest
(feasible) goes to the solver's QP workspace (:meth:`TorqueSolver.wrench_qp
<quadruped_dyn.solvers.base.TorqueSolver.wrench_qp>`; ProxSuite warm-started, for the default
solver), one per stance set and rank.

Samples outside the assumptions (ẍ inconsistent with the constraints beyond
:data:`CONSISTENCY_TOL`, a nearly singular E, flight, base rows with a singular value between
:data:`RANK_CUT` and :data:`SINGULAR_SCREEN`, an equation residual above the solver's tolerance,
a QP the solver does not solve) are flagged ``reroute``: the caller solves them by the reference
per-sample path (projection of sec. 2.3 and the solver's ``solve``), which has the full
diagnosis.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
import quadprog

from quadruped_dyn._compiled import load_compiled
from quadruped_dyn.contact import (
    ContactSettings,
    Violation,
    contact_excess,
    contact_inequalities,
)
from quadruped_dyn.dynamics import TrajectoryTerms, contact_rows, stance_groups
from quadruped_dyn.robot import CONTACT_COMPONENTS, Robot
from quadruped_dyn.solvers.base import TorqueSolver, WrenchQP, torque_bounds
from quadruped_dyn.typing import BoolArray, FloatArray, IntArray

__all__ = [
    "ACTIVE_SET_ROUNDS",
    "COMPILED_ROUNDS",
    "CONSISTENCY_TOL",
    "MERGE_MAX_SAMPLES",
    "RANK_CUT",
    "WrenchBatchResult",
    "solve_wrench_batch",
]

#: Largest ``|E ẍ + h|`` [m/s², rad/s²] for which a sample is solved in wrench coordinates. The
#: torques then differ from the projected problem's by at most ~``|E_a| |Λ⁻¹| · 1e-10`` ≈ 1e-9
#: N·m; planned trajectories satisfy the constraint to round-off (~1e-15).
CONSISTENCY_TOL = 1e-10

#: Relative ``σ_min(E)`` below which a sample is rerouted to the reference path, whose exact SVD
#: check (``DEFAULT_SINGULAR_TOL`` = 1e-8) decides. The cheap check uses the eigenvalues of
#: ``E Eᵀ``, accurate to ~1e-8 in σ, so it keeps a factor 100 of margin.
SINGULAR_SCREEN = 1e-6

#: Relative singular value of the base rows ``E_b`` below which it counts as exactly zero: the
#: base rows are then reduced to their rank (two point feet: nothing acts about the line through
#: them). The singular values come from the eigenvalues of ``E_bᵀ E_b``, which resolve σ only
#: down to ~``sqrt(ε)`` ≈ 1.5e-8 relative, so a structural zero reads as ≤ ~1e-8 here.
#: Singular values between this and :data:`SINGULAR_SCREEN` are ambiguous and the sample is
#: rerouted to the reference path.
RANK_CUT = 1e-7

#: Rounds of the batched active-set iterations before a sample is left to the solver's QP.
ACTIVE_SET_ROUNDS = 12

_INF = 1e20

#: Largest relative residual of a KKT solve (:func:`_kkt_solve`) taken as exact; a nearly
#: singular KKT matrix gives residuals of order 1 (seen: 0.6 N on a Go2 crawl sample).
_KKT_RESIDUAL = 1e-9

#: Most samples of one batch made of several stance sets (:func:`_merged_stance_sets`,
#: :func:`_active_set_groups`): merging serves a round's numpy calls to more samples, up to here;
#: beyond, the stacks (~0.8 kB per sample and inequality row) only cost memory (a 20 000-sample
#: crawl in one batch: twice the peak of one batch per stance set) and leave the cache. A stance
#: set larger than this stays one batch, as without merging.
MERGE_MAX_SAMPLES = 1024

#: Give up a problem of the batched active set as soon as its active set repeats
#: (:func:`_active_set_batch`); False only to check that it changes no result (tests).
_DETECT_CYCLES = True

#: The interface of :mod:`quadruped_dyn.solvers._active_set` this module calls (its
#: ``INTERFACE_VERSION``).
_ROUNDS_INTERFACE = 3


def _load_compiled_rounds() -> ModuleType | None:
    """The compiled rounds, or None where not built or built from another version.

    :func:`quadruped_dyn._compiled.load_compiled`: then the numpy rounds run.
    """
    return load_compiled(
        "quadruped_dyn.solvers._active_set", _ROUNDS_INTERFACE, "the active set runs in numpy"
    )


_compiled_rounds = _load_compiled_rounds()

#: Run the active-set rounds compiled (:mod:`quadruped_dyn.solvers._active_set`) when built;
#: False: in numpy (:func:`_rounds_numpy`), the reference the compiled rounds are tested against.
COMPILED_ROUNDS = _compiled_rounds is not None

#: Solve the diagnosis's elastic QPs compiled (the same module's ``elastic``, all infeasible
#: samples of a group in one call) when built; False: one quadprog solve per working set
#: (:func:`_elastic_qp`), the reference they are tested against and the fallback of a problem
#: the compiled solve gives up.
COMPILED_ELASTIC = _compiled_rounds is not None


@dataclass(frozen=True, eq=False)
class WrenchBatchResult:
    """Per-sample results of :func:`solve_wrench_batch` (N samples, L legs, k torques).

    Attributes:
        u: Torques [N·m], shape (N, k); NaN where ``reroute``.
        f: Per sample, the constraint wrench components of eq. (37), shape (m,), order of
            :func:`quadruped_dyn.dynamics.contact_rows`; None where ``reroute``.
        wrench: Floor wrench per leg [N, N·m], shape (N, L, 6); NaN where ``reroute``.
        eom_residual: Max abs residual of eq. (2) [N, N·m], shape (N,).
        iterations: QP iterations, shape (N,) (0 for the closed form).
        violations: Per sample, the violated conditions (same checks and order as
            :func:`quadruped_dyn.solvers.base.finish_solution`).
        info: Per sample, solver details.
        reroute: Samples to solve by the reference per-sample path, shape (N,) bool.
        stance: Per sample, the stance legs.
    """

    u: FloatArray
    f: list[FloatArray | None]
    wrench: FloatArray
    eom_residual: FloatArray
    iterations: IntArray
    violations: list[tuple[Violation, ...]]
    info: list[dict[str, Any]]
    reroute: BoolArray
    stance: list[tuple[str, ...]]

    @classmethod
    def _empty(cls, N: int, L: int, k: int, stance: list[tuple[str, ...]]) -> WrenchBatchResult:
        """N unsolved samples (NaN torques and wrenches), to be filled group by group."""
        return cls(
            u=np.full((N, k), np.nan),
            f=[None] * N,
            wrench=np.full((N, L, 6), np.nan),
            eom_residual=np.full(N, np.nan),
            iterations=np.zeros(N, dtype=int),
            violations=[()] * N,
            info=[{} for _ in range(N)],
            reroute=np.zeros(N, dtype=bool),
            stance=stance,
        )

    def _store(
        self,
        p: _GroupProblem,
        u: np.ndarray,
        f: np.ndarray,
        wr: np.ndarray,
        eom_g: np.ndarray,
        n_it: np.ndarray,
        viols: list[tuple[Violation, ...]],
        infos: list[dict[str, Any]],
    ) -> None:
        """Fill in the samples of one stance set solved here (``p.ok``); reroute the others."""
        idx, ok = p.idx, p.ok
        good = np.flatnonzero(ok)
        self.u[idx[good]] = u[good]
        self.wrench[idx[good]] = wr[good]
        self.eom_residual[idx[good]] = eom_g[good]
        self.iterations[idx[good]] = n_it[good]
        for s, i in zip(good.tolist(), idx[good].tolist(), strict=True):
            self.f[i] = f[s]
            self.violations[i] = viols[s]
            self.info[i] = infos[s]
        self.reroute[idx[~ok]] = True


def _violations(
    robot: Robot,
    legs_idx: tuple[int, ...] | IntArray,
    wrench: FloatArray,
    u: FloatArray,
    settings: ContactSettings,
    sole: tuple[float, float] | None,
    moments: bool,
    ub: FloatArray | None = None,
) -> tuple[list[tuple[Violation, ...]], BoolArray]:
    """Contact and torque-limit violations of Ng samples of one stance set, batched.

    The contact conditions are ``contact_excess``, the same function ``contact_violations``
    applies to one sample (same conditions, tolerances and order), followed by the torque limits
    in ``finish_solution`` (``|u| ≤ ub``, the stance set's upper bounds of
    :func:`~quadruped_dyn.solvers.base.torque_bounds`, shape (k,) or per sample (Ng, k); None:
    the robot's limits). ``legs_idx``: the stance legs, one tuple for every sample or per sample
    (Ng, ls). Returns the per-sample tuples and the flag array.
    """
    tol = settings.tol
    legs = np.asarray(legs_idx, dtype=int)
    if legs.ndim == 1:
        legs = np.broadcast_to(legs, (len(u), legs.size))
    checks = contact_excess(wrench[np.arange(len(u))[:, None], legs], settings, sole, moments)
    viol = np.stack([val for _, val in checks], axis=-1) > tol  # (Ng, ls, nchecks)
    any_contact = np.any(viol, axis=(1, 2))
    if settings.torque_limits:
        over = np.abs(u) - (robot.torque_limits if ub is None else ub)
        over_flag = over > settings.tol
        any_torque = np.any(over_flag, axis=1)
    else:
        over = over_flag = None
        any_torque = np.zeros(len(u), dtype=bool)
    flagged = any_contact | any_torque
    out: list[tuple[Violation, ...]] = [()] * len(u)
    if not flagged.any():
        return out, flagged
    # every flagged entry at once (np.nonzero's order: sample, leg, check, as the loops of
    # contact_violations), then each sample's torque limits after its contact conditions
    per: dict[int, list[Violation]] = {s: [] for s in np.flatnonzero(flagged).tolist()}
    names = [name for name, _ in checks]
    si, ji, ci = np.nonzero(viol)
    values = np.stack([val for _, val in checks], axis=-1)[si, ji, ci]
    for s, leg_i, c, v in zip(
        si.tolist(), legs[si, ji].tolist(), ci.tolist(), values.tolist(), strict=True
    ):
        per[s].append(Violation(names[c], robot.legs[leg_i], v))
    if over_flag is not None and over is not None:
        leg_of = [
            next((lg for lg in robot.legs if joint in robot.leg_joints[lg]), "")
            for joint in robot.actuated_joints
        ]
        si, ii = np.nonzero(over_flag)
        for s, i, v in zip(si.tolist(), ii.tolist(), over[si, ii].tolist(), strict=True):
            per[s].append(Violation("torque_limit", leg_of[i], v, robot.actuated_joints[i]))
    for s, vs in per.items():
        out[s] = tuple(vs)
    return out, flagged


def _singular(K: FloatArray) -> BoolArray:
    """Which matrices of a stack K (B, n, n) are exactly singular, shape (B,).

    LAPACK's LU (``slogdet``, no error for singular members) has a zero pivot exactly where
    ``solve`` and ``inv`` raise; NaN or infinite entries count as singular too.
    """
    sign, logdet = np.linalg.slogdet(K)
    out: BoolArray = (sign == 0) | ~np.isfinite(logdet)
    return out


def _solve_stack(K: FloatArray, rhs: FloatArray) -> tuple[FloatArray, BoolArray]:
    """``K x = rhs`` for a stack K (B, n, n), rhs (B, n) or (B, n, r): ``(x, singular)``.

    One batched LAPACK solve; when a matrix of the stack is exactly singular (numpy then raises
    for the whole stack) the singular members are found by one batched LU (:func:`_singular`)
    and replaced by the identity, so the regular matrices still go by one batched call and get
    the same LAPACK solve, bit for bit (the crawls' active sets hit such matrices on most
    rounds; the halving of the stack this replaces took 5–10 calls per singular member).
    Singular matrices get x = NaN.
    """
    vector = rhs.ndim == 2
    b = rhs[..., None] if vector else rhs
    try:
        x: FloatArray = np.linalg.solve(K, b).astype(float, copy=False)
    except np.linalg.LinAlgError:
        singular = _singular(K)
        K = K.copy()
        K[singular] = np.eye(K.shape[1])
        x = np.linalg.solve(K, b).astype(float, copy=False)
        x[singular] = np.nan
    else:
        singular = np.zeros(len(K), dtype=bool)
    return (x[..., 0] if vector else x), singular


@dataclass(eq=False)
class _EqualityKKT:
    r"""B equality-constrained QPs ``min ½ xᵀHx + gᵀx s.t. Aeq x = beq``, with their KKT inverse.

    The KKT matrix ``K₀ = [H Aeqᵀ; Aeq 0]`` (absent equality rows ``eq_pad`` pinned by a unit
    diagonal) is factorised once per problem (the first m columns of its inverse); with the
    blocks ``P = (K₀⁻¹)ₓₓ`` (m, m) and ``M = (K₀⁻¹)_λₓ`` (nb, m) and the equality-constrained
    solution ``(x₀, λ₀)``, the KKT system of an active set S of rows ``D_S x = e_S``

    .. math::
        [H\ A_{eq}^T\ D_S^T;\ A_{eq}\ 0\ 0;\ D_S\ 0\ 0] [x; λ; z_S] = [−g; b_{eq}; e_S]

    is, by block elimination, ``(D_S P D_Sᵀ) z_S = D_S x₀ − e_S``, ``x = x₀ − P D_Sᵀ z_S``,
    ``λ = λ₀ − M D_Sᵀ z_S``: an |S| × |S| solve (≤ 7 rows on the crawls) instead of one of size
    m + nb + |S| (22–28 on Collie-2) every round. The same solution: every answer is checked
    by the residual of the full KKT system (:meth:`solve`).
    """

    H: FloatArray  # (B, m, m)
    g: FloatArray  # (B, m)
    Aeq: FloatArray  # (B, nb, m)
    beq: FloatArray  # (B, nb)
    P: FloatArray  # (B, m, m)
    M: FloatArray  # (B, nb, m)
    x0: FloatArray  # (B, m)
    lam0: FloatArray  # (B, nb)
    singular: BoolArray  # (B,): K₀ exactly singular
    scale_gb: FloatArray  # (B,): max |g|, |beq| (the scale of the residual test)

    @classmethod
    def build(
        cls,
        H: FloatArray,
        g: FloatArray,
        Aeq: FloatArray,
        beq: FloatArray,
        eq_pad: BoolArray | None,
    ) -> _EqualityKKT:
        """Invert the B matrices ``K₀`` and solve for ``(x₀, λ₀)``."""
        B, m = g.shape
        nb = Aeq.shape[1]
        K = np.zeros((B, m + nb, m + nb))
        K[:, :m, :m] = H
        K[:, :m, m:] = Aeq.transpose(0, 2, 1)
        K[:, m:, :m] = Aeq
        if eq_pad is not None:
            _pad_equalities(K, eq_pad, m)
        # the first m columns of K₀⁻¹ and the solution: one solve with m + 1 right-hand sides
        rhs = np.zeros((B, m + nb, m + 1))
        rhs[:, :m, :m] = np.eye(m)
        rhs[:, :m, m] = -g
        rhs[:, m:, m] = beq
        X, singular = _solve_stack(K, rhs)
        scale_gb = np.max(np.abs(rhs[:, :, m]), axis=1)
        P, M, x0, lam0 = (
            np.ascontiguousarray(a) for a in (X[:, :m, :m], X[:, m:, :m], X[:, :m, m], X[:, m:, m])
        )
        return cls(H, g, Aeq, beq, P, M, x0, lam0, singular, scale_gb)

    def solve(
        self, t: IntArray, D: FloatArray, e: FloatArray, active: BoolArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The KKT systems of the problems ``t`` with the active rows ``active`` (T, R) of D, e.

        ``D`` (B, R, m), ``e`` (B, R): the rows of every problem. Returns ``(x, z, bad)``:
        shapes (T, m), (T, R) (the multipliers of the active rows, 0 elsewhere) and (T,) bool
        (singular KKT matrix, a non-finite solution, or a residual of the full KKT system above
        ``_KKT_RESIDUAL`` relative: a nearly singular system solves without error but not
        accurately).
        """
        T = len(t)
        # the active rows of each problem in increasing order, padded to the largest count
        # (padding: inactive rows with valid False, their rows of D zeroed and diagonals
        # pinned); a stable argsort of ~active lists the active rows first, in order
        count = active.sum(axis=1)
        smax = int(count.max(initial=0))
        order = np.argsort(~active, axis=1, kind="stable")[:, :smax]
        valid = np.arange(smax) < count[:, None]
        Ds = D[t[:, None], order] * valid[..., None]  # (T, s, m)
        es = np.where(valid, e[t[:, None], order], 0.0)
        full = T == len(self.x0)  # every problem (the first round): no gathers

        def sub(arr: Any) -> Any:
            return arr if full else arr[t]

        P, x0 = sub(self.P), sub(self.x0)
        PDt = P @ Ds.transpose(0, 2, 1)  # (T, m, s)
        S = Ds @ PDt
        # unit diagonal on the padding (its rows and columns of S are exactly zero; + 0.0
        # leaves the others as they are)
        diag = np.einsum("bii->bi", S)
        diag += ~valid
        r = np.einsum("bsm,bm->bs", Ds, x0) - es
        zs, bad = _solve_stack(S, r)
        x = x0 - np.einsum("bms,bs->bm", PDt, zs)
        DtZ = np.einsum("bsm,bs->bm", Ds, zs)
        lam = sub(self.lam0) - np.einsum("bnm,bm->bn", sub(self.M), DtZ)
        H, g, Aeq, beq = sub(self.H), sub(self.g), sub(self.Aeq), sub(self.beq)
        res = np.concatenate(
            [
                np.einsum("bij,bj->bi", H, x) + g + np.einsum("bnm,bn->bm", Aeq, lam) + DtZ,
                np.einsum("bnm,bm->bn", Aeq, x) - beq,
                np.einsum("bsm,bm->bs", Ds, x) - es,
            ],
            axis=1,
        )
        scale = 1.0 + np.maximum(sub(self.scale_gb), np.max(np.abs(es), axis=1, initial=0.0))
        bad |= sub(self.singular) | ~np.all(np.isfinite(x), axis=1)
        bad |= ~(np.max(np.abs(res), axis=1) <= _KKT_RESIDUAL * scale)
        z = np.zeros(active.shape)
        z[np.arange(T)[:, None], order] = zs  # the padding's zs is exactly 0 (zero rows, rhs 0)
        return x, z, bad


def _active_set_batch(
    H: FloatArray,
    g: FloatArray,
    Aeq: FloatArray,
    beq: FloatArray,
    D: FloatArray,
    e: FloatArray,
    x0: FloatArray,
    *,
    tol: float,
    max_rounds: int,
    eq_pad: BoolArray | None = None,
    active_out: BoolArray | None = None,
    compiled: bool | None = None,
    seeds: IntArray | None = None,
) -> tuple[FloatArray, BoolArray, IntArray]:
    r"""Batched primal active-set iterations with exact KKT verification.

    For each of B problems ``min ½ xᵀHx + gᵀx  s.t.  Aeq x = beq,  D x ≤ e`` (``e = +inf`` rows
    never bind), starting from the equality-constrained minimiser ``x0``: add the most violated
    row, or drop the active row of most negative multiplier, and re-solve the KKT system
    ``[H Aeqᵀ D_Sᵀ; Aeq 0 0; D_S 0 0]`` of the active set S (by block elimination,
    :class:`_EqualityKKT`, whose factorisation is done here for all problems at once). A problem
    is done when its KKT conditions hold:
    stationarity and the equalities by construction, every row ``D x ≤ e + tol (1 + |e|)`` and every
    multiplier ``z ≥ −tol (1 + max |z|)``. For a strictly convex QP these conditions identify
    *the* optimum, however the active set was found; problems not done after ``max_rounds`` (or
    with a singular KKT matrix, or more active rows than the KKT system can hold) are left to the
    solver's QP. A problem whose active set returns
    to one of its earlier rounds' is given up at once (``done`` False, as after ``max_rounds``):
    a round's iterate and multipliers are the KKT solution of its active set, so the rounds are
    a function of the active set alone and a repeated set cycles for ever (infeasible problems
    do: they used to spend all ``max_rounds`` rounds there). ``eq_pad`` (B, nb) marks equality
    rows that are absent (zero rows of a base block reduced to its rank): their multiplier is
    pinned to 0 by a unit diagonal in the KKT matrix. ``active_out`` (B, R) bool, if given,
    receives each problem's last active set (for the problems not done: a guess of the rows
    that bind, which the elastic QP of the diagnosis starts from).

    The rounds run compiled (:mod:`quadruped_dyn.solvers._active_set`, one problem after the
    other) or in numpy (:func:`_rounds_numpy`, all problems of a round at once); ``compiled``
    None takes :data:`COMPILED_ROUNDS`. Both make the same decisions on the same numbers; their
    dot products sum in other orders, so x agrees to round-off (tests/test_active_set_kernel.py).
    The compiled rounds also take ``seeds`` (B,) int, each problem's warm start: an earlier
    problem (the same stance set's previous sample) whose final active set, if it was settled,
    is tried first (the problem then solved from the empty set where it does not settle); -1 or
    None: none. A settled problem's x is the optimum however it was reached, so seeds change the
    rounds (``rounds`` counts both starts'), not the results; the numpy rounds ignore them.

    Returns:
        ``(x, done, rounds)``: shapes (B, m), (B,) bool, (B,) int.
    """
    B, m = x0.shape
    R = D.shape[1]
    D = np.ascontiguousarray(D)  # gathered and multiplied every round
    x = np.array(x0, dtype=float, order="C")
    kkt = _EqualityKKT.build(H, g, Aeq, beq, eq_pad)
    active = np.zeros((B, R), dtype=bool)
    kernel = _compiled_rounds if (COMPILED_ROUNDS if compiled is None else compiled) else None
    if compiled and kernel is None:
        raise RuntimeError("the compiled active-set rounds are not built (setup.py)")
    if kernel is not None:
        done = np.zeros(B, dtype=bool)
        rounds = np.zeros(B, dtype=np.int64)
        c = np.ascontiguousarray
        seed = np.full(B, -1, dtype=np.int64) if seeds is None else c(seeds, dtype=np.int64)
        kernel.rounds(
            B, m, Aeq.shape[1], R, kkt.P, kkt.M, kkt.x0, kkt.lam0, c(kkt.scale_gb, dtype=float),
            c(H, dtype=float), c(g, dtype=float), c(Aeq, dtype=float), c(beq, dtype=float),
            c(D, dtype=float), c(e, dtype=float), c(kkt.singular, dtype=bool), seed,
            x, active, done, rounds,
            float(tol), int(max_rounds), _KKT_RESIDUAL, _DETECT_CYCLES,
        )  # fmt: skip
    else:
        x, done, rounds = _rounds_numpy(kkt, D, e, x, active, tol=tol, max_rounds=max_rounds)
    if active_out is not None:
        active_out[:] = active
    return x, done, rounds


def _rounds_numpy(
    kkt: _EqualityKKT,
    D: FloatArray,
    e: FloatArray,
    x: FloatArray,
    active: BoolArray,
    *,
    tol: float,
    max_rounds: int,
) -> tuple[FloatArray, BoolArray, IntArray]:
    """The rounds of :func:`_active_set_batch` in numpy: each round for all its problems at once.

    Kept in one piece: one loop of active-set rounds whose state (iterates, active sets,
    multipliers, done flags) carries from one round to the next; split, it would pass six arrays
    between steps on the hot path. ``x`` (B, m) holds the starting iterates and receives the
    last ones, ``active`` (B, R) the last active sets. Returns ``(x, done, rounds)``.
    """
    B, m = x.shape
    nb = kkt.Aeq.shape[1]
    R = D.shape[1]
    z = np.zeros((B, R))
    active[:] = False
    done = np.zeros(B, dtype=bool)
    failed = np.zeros(B, dtype=bool)
    rounds = np.zeros(B, dtype=np.int64)
    scale_e = 1.0 + np.abs(np.where(np.isfinite(e), e, 0.0))
    # the active sets of the rounds so far, packed to bytes (the empty set first): a row per
    # round, compared with the new sets in one call per round
    seen = np.zeros((max_rounds + 2, B, (R + 7) // 8), dtype=np.uint8)
    n_seen = 1
    for _ in range(max_rounds + 1):
        todo = np.flatnonzero(~done & ~failed)
        if todo.size == 0:
            break
        xs, zs, acts = x[todo], z[todo], active[todo]
        if todo.size == B:  # every problem (the first rounds): no gathers
            viol = (np.einsum("brm,bm->br", D, xs) - e) / scale_e
        else:
            viol = (np.einsum("brm,bm->br", D[todo], xs) - e[todo]) / scale_e[todo]
        viol = np.where(acts, -np.inf, viol)
        zmin_tol = -tol * (1.0 + np.max(np.abs(zs), axis=1, initial=0.0))
        z_masked = np.where(acts, zs, np.inf)
        worst_z = np.argmin(z_masked, axis=1)
        dual_bad = z_masked[np.arange(todo.size), worst_z] < zmin_tol
        worst_v = np.argmax(viol, axis=1)
        primal_bad = viol[np.arange(todo.size), worst_v] > tol
        conv = ~dual_bad & ~primal_bad
        done[todo[conv]] = True
        step = ~conv
        # every problem still to do has stepped in every round: the same count for all
        if not np.any(step) or rounds[todo].max(initial=0) >= max_rounds:
            break
        t = todo[step]
        # drop first (most negative multiplier), otherwise add the most violated row
        drop = dual_bad[step]
        active[t[drop], worst_z[step][drop]] = False
        active[t[~drop], worst_v[step][~drop]] = True
        rounds[t] += 1
        # more active rows than the KKT system can hold: give the problem up
        over = active[t].sum(axis=1) > m - nb + 1 + m
        failed[t[over]] = True
        t = t[~over]
        if _DETECT_CYCLES and t.size:
            packed = np.packbits(active[t], axis=1)
            cycled = np.any(np.all(seen[:n_seen, t] == packed, axis=2), axis=0)
            seen[n_seen, t] = packed
            n_seen += 1
            failed[t[cycled]] = True
            t = t[~cycled]
        if t.size == 0:
            continue
        xt, z[t], bad = kkt.solve(t, D, e, active[t])
        failed[t[bad]] = True
        x[t] = xt
    return x, done & ~failed, rounds


def _pad_equalities(K: FloatArray, eq_pad: BoolArray, m: int) -> None:
    """Unit diagonal on the absent equality rows ``eq_pad`` (B, nb) of KKT matrices K (B, ·, ·)."""
    bi, j = np.nonzero(eq_pad)
    K[bi, m + j, m + j] = 1.0


@dataclass(eq=False)
class _GroupProblem:
    """The wrench problem of the Ng samples of one stance set, with m constraint rows.

    ``H f + g`` is the gradient of the objective in the constraint forces f (eq. 27 in wrench
    coordinates); ``Ebᵀ f = τ_b`` are the base rows of the equations of motion, imposed as
    ``Bᵀ f = β``: the same rows, or where they are rank deficient their reduction to their rank
    (``B = E_b V``, ``β = Vᵀ τ_b`` with ``E_b = U S Vᵀ``; the columns of zero singular value are
    absent, marked in ``eq_pad``); ``ok`` marks the samples still handled here (False: left to
    the reference path).
    """

    idx: np.ndarray  # (Ng,) sample indices
    legs: np.ndarray  # (Ng, ls) each sample's stance legs (indices into robot.legs)
    sid: np.ndarray  # (Ng,) each sample's stance set (index into the walk's distinct sets)
    m: int
    tau: np.ndarray  # (Ng, n)
    tau_a: np.ndarray  # (Ng, k)
    tau_b: np.ndarray  # (Ng, nb)
    Ea: np.ndarray  # (Ng, m, k)
    Eb: np.ndarray  # (Ng, m, nb)
    H: np.ndarray  # (Ng, m, m)
    g: np.ndarray  # (Ng, m)
    ok: np.ndarray  # (Ng,) bool
    B: np.ndarray  # (Ng, m, nb): the base rows as imposed, Bᵀ f = β
    beta: np.ndarray  # (Ng, nb)
    eq_pad: np.ndarray  # (Ng, nb) bool: absent columns of B (zero singular values of E_b)


def _group_problem(
    terms: TrajectoryTerms,
    idx: np.ndarray,
    legs: np.ndarray,
    sid: np.ndarray,
    comps: tuple[int, ...],
    act: np.ndarray,
    base: np.ndarray,
    weights: np.ndarray,
) -> _GroupProblem:
    """The blocks of the samples ``idx``, screened for consistency and rank.

    ``legs`` (Ng, ls): each sample's stance legs (the same number for all), ``sid`` (Ng,) its
    stance set.
    """
    m = len(comps) * legs.shape[1]
    n = terms.J.shape[-1]
    at = (idx[:, None], legs)
    Ji = terms.J[at][:, :, list(comps)]  # (Ng, ls, nc, n)
    E = Ji.reshape(len(idx), m, n)
    Ea_dd = terms.acc[at][:, :, list(comps)].reshape(len(idx), m)
    ok = np.max(np.abs(Ea_dd), axis=1) <= CONSISTENCY_TOL
    # cheap rank screen: eigenvalues of E Eᵀ (m × m)
    EEt = E @ E.transpose(0, 2, 1)
    lam = np.linalg.eigvalsh(EEt)
    s_rel = np.sqrt(np.maximum(lam[:, 0], 0.0) / np.maximum(lam[:, -1], 1e-300))
    ok &= s_rel >= SINGULAR_SCREEN
    tau = terms.tau[idx]
    tau_a, tau_b = tau[:, act], tau[:, base]
    Ea = E[:, :, act]  # (Ng, m, k)
    Eb = E[:, :, base]  # (Ng, m, nb)
    B, beta, eq_pad = _base_rows(Eb, tau_b, ok)
    EaW = Ea * weights
    H = 2.0 * EaW @ Ea.transpose(0, 2, 1)  # (Ng, m, m)
    g = -2.0 * np.einsum("smk,sk->sm", EaW, tau_a)
    return _GroupProblem(idx, legs, sid, m, tau, tau_a, tau_b, Ea, Eb, H, g, ok, B, beta, eq_pad)


def _base_rows(
    Eb: np.ndarray, tau_b: np.ndarray, ok: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The base rows ``E_bᵀ f = τ_b`` reduced to their rank, in batch: ``(B, β, eq_pad)``.

    Samples of full rank keep ``B = E_b``, ``β = τ_b``. Where singular values of ``E_b`` (Ng, m,
    nb) are zero (below :data:`RANK_CUT` relative: two point feet, one foot), the rows are
    rotated by the SVD ``E_b = U S Vᵀ`` (V from the eigenvectors of ``E_bᵀ E_b``) to
    ``(E_b V)ᵀ f = Vᵀ τ_b`` and the components of zero singular value dropped (``eq_pad``): the
    same solution set when ``τ_b`` has no component there, which the residual test of eq. (2)
    (``_eom_residual``, on the unreduced rows) checks; a component above 1e-9 of ``|τ_b|``
    reroutes the sample to the reference path's diagnosis (no torque realises the motion).
    Singular values between :data:`RANK_CUT` and :data:`SINGULAR_SCREEN` reroute too (``ok``
    False, in place).
    """
    # the SVD of E_b through the eigendecomposition of its Gram matrix E_bᵀ E_b = V S² Vᵀ:
    # eigenvalues alone for the rank test of every sample, V for the deficient ones only
    # (batched 6 x 6 stacks, µs per matrix here: eigvalsh 10, eigh 18, svd 12-18, svd+uv 27-32)
    gram = Eb.transpose(0, 2, 1) @ Eb
    lam = np.linalg.eigvalsh(gram)[:, ::-1]  # descending, as singular values
    rel = np.sqrt(np.maximum(lam, 0.0) / np.maximum(lam[:, :1], 1e-300))
    zero = rel < RANK_CUT
    ok &= np.all((rel >= SINGULAR_SCREEN) | zero, axis=1)
    eq_pad = np.zeros(tau_b.shape, dtype=bool)
    deficient = np.flatnonzero(ok & zero.any(axis=1))
    if deficient.size == 0:
        return Eb, tau_b, eq_pad
    B, beta = Eb.copy(), tau_b.copy()
    lam_d, Vd = np.linalg.eigh(gram[deficient])
    Vd = Vd[:, :, ::-1]
    pad = np.sqrt(np.maximum(lam_d[:, ::-1], 0.0) / np.maximum(lam_d[:, -1:], 1e-300)) < RANK_CUT
    B[deficient] = (Eb[deficient] @ Vd) * ~pad[:, None, :]
    rot = np.einsum("sbj,sb->sj", Vd, tau_b[deficient])
    scale = np.maximum(1.0, np.max(np.abs(tau_b[deficient]), axis=1))
    ok[deficient] &= np.max(np.where(pad, np.abs(rot), 0.0), axis=1) <= 1e-9 * scale
    beta[deficient] = np.where(pad, 0.0, rot)
    eq_pad[deficient] = pad
    return B, beta, eq_pad


def _closed_form(p: _GroupProblem) -> np.ndarray:
    """Eq. 27 without inequalities, ``[H B; Bᵀ 0] [f; λ] = [−g; β]``: f, shape (Ng, m).

    Samples whose KKT matrix is singular or whose f is not finite get ``ok`` False and f = 0.
    """
    m, nb, ng = p.m, p.B.shape[2], len(p.idx)
    K = np.zeros((ng, m + nb, m + nb))
    K[:, :m, :m] = p.H
    K[:, :m, m:] = p.B
    K[:, m:, :m] = p.B.transpose(0, 2, 1)
    _pad_equalities(K, p.eq_pad, m)
    rhs = np.concatenate([-p.g, p.beta], axis=1)
    sol, singular = _solve_stack(K, rhs)
    p.ok &= ~singular
    f = sol[:, :m]
    p.ok &= np.all(np.isfinite(f), axis=1)
    return np.where(p.ok[:, None], f, 0.0)


@dataclass(eq=False)
class _GroupSolve:
    """The problem of a group of stance sets' samples on its way through the batch.

    ``f`` (Ng, m) the current constraint forces (closed form, then the QP's), ``n_it`` (Ng,)
    and ``infos`` the per-sample iteration counts and details; with the inequalities enforced,
    their rows ``l_in ≤ C f ≤ u_in`` (C (Ng, R, m); ``±1e20``: no bound), ``need`` (indices
    into the group) the samples whose closed form violates them and ``hint`` (Ng, R) bool the
    rows of the batched active set's last active set where it settled nothing (the elastic QP's
    starting rows).
    """

    p: _GroupProblem
    ub: np.ndarray  # (Ng, k) each sample's torque upper bounds (its stance set's)
    f: np.ndarray
    n_it: np.ndarray
    infos: list[dict[str, Any]]
    C: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    l_in: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    u_in: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    need: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    hint: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))


def _inequality_rows(
    gs: _GroupSolve, Gf: np.ndarray, cf: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]
) -> None:
    """The rows ``l_in ≤ C f ≤ u_in`` of a group's samples and the samples that violate them.

    The contact rows ``Gf f ≤ cf`` (the same for every sample of the group) and the torque
    bounds ``lb ≤ τ_a − E_aᵀ f ≤ ub`` (lb, ub (Ng, k)); ``gs.need``: the samples still handled
    here (``ok``) whose closed form is outside a row by more than 1e-12 relative.
    """
    p, f = gs.p, gs.f
    ng, tau_a = len(p.idx), p.tau_a
    lb, ub = bounds
    C = np.empty((ng, Gf.shape[0] + tau_a.shape[1], p.m))  # C-contiguous: gathered per round
    C[:, : Gf.shape[0]] = Gf
    C[:, Gf.shape[0] :] = -p.Ea.transpose(0, 2, 1)
    finite = np.isfinite(lb)
    l_in = np.concatenate(
        [np.full((ng, Gf.shape[0]), -_INF), np.where(finite, lb - tau_a, -_INF)], 1
    )
    u_in = np.concatenate(
        [np.broadcast_to(cf, (ng, cf.size)), np.where(finite, ub - tau_a, _INF)], 1
    )
    Cf = np.einsum("srm,sm->sr", C, f)
    margin = 1e-12 * (1.0 + np.abs(u_in))
    inside = np.all(Cf <= u_in + margin, axis=1) & np.all(
        Cf >= l_in - 1e-12 * (1.0 + np.abs(l_in)), axis=1
    )
    gs.C, gs.l_in, gs.u_in = C, l_in, u_in
    gs.need = np.flatnonzero(p.ok & ~inside)


def _active_set_groups(groups: list[_GroupSolve], solver: TorqueSolver) -> None:
    """The batched active set of the samples ``need`` of every stance set, one batch per shape.

    Stance sets with the same numbers of constraint forces m, base rows and inequality rows
    (the crawl's four three-leg sets, the trot's two pairs) go into one
    :func:`_active_set_batch`: its numpy calls (the gathers here, the equality KKT
    factorisation, and in numpy all the rounds) cost about the same for 3 problems as for 300,
    so one batch of the walk's four crawl sets makes a quarter of the calls of four batches (the
    groups of one wave of :func:`solve_wrench_batch`, at most :data:`MERGE_MAX_SAMPLES` samples
    unless one stance set has more). Each problem is warm-started from the one before it of its
    stance set (:func:`_previous_of_same_set`; compiled rounds only). Each problem's
    rounds are its own (active set, KKT solve, verification), so the result is that
    of solving each set alone. The samples settled here get their f, rounds and
    ``"active_set"`` status; ``need`` keeps the others.
    """
    by_shape: dict[tuple[int, ...], list[_GroupSolve]] = {}
    for gs in groups:
        if gs.need.size:
            by_shape.setdefault((gs.p.m, gs.p.B.shape[2], gs.C.shape[1]), []).append(gs)
    for members in by_shape.values():
        # one-sided rows D f ≤ e: the upper bounds, then the lower bounds, each only where some
        # sample of the batch has one (a row with e = +inf in every problem never binds)
        hi = np.any(np.concatenate([gs.u_in[gs.need] < _INF for gs in members]), axis=0)
        lo = np.any(np.concatenate([gs.l_in[gs.need] > -_INF for gs in members]), axis=0)
        rows = np.concatenate([np.flatnonzero(hi), np.flatnonzero(lo)])
        rows_e = np.concatenate([np.flatnonzero(hi), hi.size + np.flatnonzero(lo)])
        sign = np.where(np.arange(rows.size) < np.count_nonzero(hi), 1.0, -1.0)
        parts = []
        for gs in members:
            p, nd = gs.p, gs.need
            # integer takes: a boolean mask on the middle axis is ~20x slower (7 ms per call of
            # a 400-sample crawl) and leaves D non-contiguous
            C = np.take(gs.C[nd], rows, axis=1) * sign[:, None]
            e = np.take(np.concatenate([gs.u_in[nd], -gs.l_in[nd]], axis=1), rows_e, axis=1)
            parts.append(
                (
                    p.H[nd], p.g[nd], p.B[nd].transpose(0, 2, 1), p.beta[nd],
                    C,
                    np.where(np.abs(e) >= _INF, np.inf, e), gs.f[nd], p.eq_pad[nd],
                )
            )  # fmt: skip
        H, g, Aeq, beq, D, e, x0, eq_pad = (
            np.concatenate(arrs) if len(arrs) > 1 else arrs[0] for arrs in zip(*parts, strict=True)
        )
        last = np.zeros(D.shape[:2], dtype=bool)
        x_as, done, rounds = _active_set_batch(
            H, g, Aeq, beq, D, e, x0, tol=solver.kkt_tol, max_rounds=ACTIVE_SET_ROUNDS,
            eq_pad=eq_pad, active_out=last, seeds=_previous_of_same_set(members),
        )  # fmt: skip
        start = 0
        for gs in members:
            nd = gs.need
            sl = slice(start, start + nd.size)
            start += nd.size
            ok = done[sl]
            # the last active rows of the samples not settled (rows of C, either side)
            gs.hint = np.zeros(gs.C.shape[:2], dtype=bool)
            bi, r = np.nonzero(last[sl] & ~ok[:, None])
            gs.hint[nd[bi], rows[r]] = True
            gs.f[nd[ok]] = x_as[sl][ok]
            gs.n_it[nd[ok]] = rounds[sl][ok]
            for s in nd[ok].tolist():
                gs.infos[s] = {"path": "trajectory", "status": "active_set"}
            gs.need = nd[~ok]


def _previous_of_same_set(members: list[_GroupSolve]) -> IntArray:
    """Per problem of a batch of :func:`_active_set_groups`, the one before it of its stance set.

    The problems are the members' samples ``need`` in order (increasing sample index within a
    group); each one's seed is the latest earlier problem with the same stance set (a sample's
    neighbour in time, or the set's previous sample the closed form did not settle), -1 for a
    set's first.
    """
    sid = np.concatenate([gs.p.sid[gs.need] for gs in members])
    order = np.argsort(sid, kind="stable")
    seeds = np.full(sid.size, -1, dtype=np.int64)
    same = sid[order[1:]] == sid[order[:-1]]
    seeds[order[1:][same]] = order[:-1][same]
    return seeds


def _finish_inequalities(gs: _GroupSolve, solver: TorqueSolver, slack_tol: float) -> None:
    """The samples the active set did not settle: the elastic QP, then the solver's QP.

    The elastic QP in wrench coordinates (:func:`_diagnose_infeasible`) decides as the
    reference diagnosis does: a total slack above ``slack_tol`` makes the sample infeasible
    (its elastic f is kept, a diagnosis, ``info["qp_infeasible"]``). The rest go to the
    solver's QP one by one; where that fails ``ok`` is set False and the reference path decides.
    """
    p, need, C, l_in, u_in = gs.p, gs.need, gs.C, gs.l_in, gs.u_in
    if need.size:
        tols = (solver.kkt_tol, slack_tol)
        rows = (C, l_in, u_in, gs.hint)
        need = _diagnose_infeasible(p, gs.f, rows, need, tols, gs.n_it, gs.infos)
    failed = _solver_qps(p, gs.f, C, l_in, u_in, need, solver, gs.n_it, gs.infos)
    p.ok[failed] = False  # the reference path decides (its diagnosis retries a feasible QP)


def _diagnose_infeasible(
    p: _GroupProblem,
    f: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    need: np.ndarray,
    tols: tuple[float, float],
    n_it: np.ndarray,
    infos: list[dict[str, Any]],
) -> np.ndarray:
    """The elastic QP (:func:`_elastic_qp`) of the samples ``need``; returns those not infeasible.

    ``rows``: the group's inequality rows ``(C, l_in, u_in)`` and the active set's last rows
    (``hint``, :class:`_GroupSolve`). ``tols``: the KKT tolerance of the working-set check and
    the reporting tolerance. A total
    slack above the latter (the reference diagnosis's test) makes a sample infeasible: its
    elastic f replaces ``f[s]`` (a diagnosis, ``info["qp_infeasible"]``; ``n_it[s]`` gains the
    solve's iterations). The others (feasible, or not decided here) are returned for the
    solver's QP. The QPs are solved compiled (:func:`_elastic_compiled`, ``closest_status``
    "active_set") where the module is built and :data:`COMPILED_ELASTIC`; those it gives up, or
    all without it, by quadprog (``closest_status`` "quadprog"), each working set started from
    ``hint`` and the final set of the stance set's previous infeasible sample solved here.
    """
    kkt_tol, slack_tol = tols
    C, l_in, u_in, hint = rows
    rest: list[int] = []
    if COMPILED_ELASTIC and _compiled_rounds is not None:
        out_f, slack, iters, solved = _elastic_compiled(p, f, rows, need, tols)
        for j in np.flatnonzero(solved).tolist():
            s = int(need[j])
            if slack[j] <= slack_tol:
                rest.append(s)
                continue
            f[s] = out_f[j]
            n_it[s] += int(iters[j])
            infos[s] = _elastic_info(float(slack[j]), "active_set")
        need = need[~solved]
        if not need.size:
            return np.array(sorted(rest), dtype=int)
    el = _ElasticRows.build(p, C, l_in, u_in, need, f)
    # the working set of the stance set's last infeasible sample (same rows, same legs), with
    # the rows the active set held active for this sample
    work: dict[int, np.ndarray] = {}
    for j, s in enumerate(need.tolist()):
        sid = int(p.sid[s])
        res = _elastic_qp(el, j, kkt_tol, hint[s] | work[sid] if sid in work else hint[s])
        if res is None or res[1] <= slack_tol:
            rest.append(s)
            continue
        work[sid] = res[3]
        f[s] = res[0]
        n_it[s] += res[2]
        infos[s] = _elastic_info(res[1], "quadprog")
    return np.array(sorted(rest), dtype=int)


def _elastic_info(slack: float, status: str) -> dict[str, Any]:
    """The ``info`` of a sample the elastic QP found infeasible (``status``: who solved it)."""
    return {
        "path": "trajectory",
        "status": "elastic",
        "qp_infeasible": True,
        "closest_status": status,
        "slack": slack,
    }


def _elastic_compiled(
    p: _GroupProblem,
    f: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    need: np.ndarray,
    tols: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The elastic QPs of the samples ``need`` in one compiled call: ``(f, slack, iters, solved)``.

    Shapes (J, m), (J,), (J,) int, (J,) bool, J = ``need.size``, started from ``f[need]``. The
    compiled solve (``_active_set.elastic``) runs the working-set rounds of :func:`_elastic_qp`
    on the same rows from the same starting working sets, each working set's QP by a primal
    active set with an exact KKT check instead of quadprog: the QP is strictly convex (the same
    positive-definiteness test as quadprog's), so both find its one minimiser, to round-off.
    ``iters``: the active set's iterations. A problem it gives up (``solved`` False: a cost not
    positive definite, nearly dependent working rows, a KKT residual above
    :data:`_KKT_RESIDUAL`, the iterations spent) is left to :func:`_diagnose_infeasible`'s
    quadprog path.
    """
    kernel = _compiled_rounds
    assert kernel is not None  # _diagnose_infeasible calls this only where it is built
    kkt_tol, slack_tol = tols
    C, l_in, u_in, hint = rows
    J, R, m = need.size, C.shape[1], p.m
    Cn, u_n, l_n = C[need], u_in[need], l_in[need]
    hi, lo = u_n < _INF, l_n > -_INF
    out_f = np.zeros((J, m))
    slack = np.zeros(J)
    iters = np.zeros(J, dtype=np.int64)
    solved = np.zeros(J, dtype=bool)
    work = np.zeros((J, R), dtype=bool)
    sid = np.ascontiguousarray(p.sid[need], dtype=np.int64)
    c = np.ascontiguousarray
    kernel.elastic(
        J, m, p.B.shape[2], R, c(p.H[need]), c(p.g[need]), c(p.B[need]), c(p.beta[need]), c(Cn),
        np.where(hi, u_n, np.inf), np.where(lo, l_n, -np.inf),
        1.0 + np.where(hi, np.abs(u_n), 0.0) + np.where(lo, np.abs(l_n), 0.0),
        c(f[need]), c(~p.eq_pad[need]), c(hint[need]), sid,
        out_f, slack, iters, solved, work,
        int(sid.max(initial=-1)) + 1, float(kkt_tol), float(slack_tol), ELASTIC_ROUNDS,
        _ELASTIC_INNER_ROUNDS, _KKT_RESIDUAL,
    )  # fmt: skip
    return out_f, slack, iters, solved


def _solver_qps(
    p: _GroupProblem,
    f: np.ndarray,
    C: np.ndarray,
    l_in: np.ndarray,
    u_in: np.ndarray,
    need: np.ndarray,
    solver: TorqueSolver,
    n_it: np.ndarray,
    infos: list[dict[str, Any]],
) -> np.ndarray:
    """The samples ``need`` by the solver's wrench-space QP, one by one; returns those it fails.

    A failed sample's ``infos`` entry holds the solver's report (``path`` "trajectory").
    """
    EbT = p.B.transpose(0, 2, 1)
    # by stance set and the number of base rows imposed (the rank)
    workspaces: dict[tuple[int, int], WrenchQP] = {}
    failed: list[int] = []
    for s in need:
        rows = ~p.eq_pad[s]
        n_eq = int(rows.sum())
        key = (int(p.sid[s]), n_eq)
        if key not in workspaces:
            workspaces[key] = solver.wrench_qp(p.m, n_eq, C.shape[1])
        res = workspaces[key].solve(
            p.H[s], p.g[s], EbT[s][rows], p.beta[s][rows], C[s], l_in[s], u_in[s]
        )
        n_it[s] = res.iterations
        infos[s] = {"path": "trajectory", **res.info}
        if not res.solved:
            failed.append(s)
            continue
        f[s] = res.x
    return np.array(failed, dtype=int)


#: Rounds of the elastic QP's row selection (:func:`_elastic_qp`) before the reference path
#: decides.
ELASTIC_ROUNDS = 8

#: Active-set iterations of one working set's QP in the compiled elastic solve before the
#: problem is left to quadprog (:func:`_elastic_compiled`; 3.5–6.5 on the benchmark walks).
_ELASTIC_INNER_ROUNDS = 60


#: Elastic QPs whose full matrices (:class:`_ElasticRows`) are built in one batch: ~25–100 kB
#: per problem (point feet – Collie-2's crawl), one block kept at a time.
_ELASTIC_BLOCK = 64


@dataclass(eq=False)
class _ElasticRows:
    r"""The elastic QPs of the samples ``need`` of one group over all their rows, built in batch.

    Per problem j (sample ``need[j]``: m forces, nb base rows, R inequality rows
    ``l ≤ C f ≤ u``), the QP of :func:`_elastic_qp` with a slack for every row, in quadprog's
    form ``min ½ xᵀGx − aᵀx s.t. Atᵀ x ≥ b`` (first columns equalities) over ``x = (f, t)``:
    ``G`` (m + R, m + R) the cost ``diag(10⁻⁶ sym(H) / 2, 2·10⁻³)``; ``a`` (m + R,)
    ``(−10⁻⁶ g, −1)``; ``At`` (m + R, nb + 3R) the columns of the base rows ``Bᵀ f = β``, of
    ``u_i − C_i f + t_i ≥ 0``, of ``C_i f − l_i + t_i ≥ 0`` and of ``t_i ≥ 0``, for every row
    i; ``b`` (nb + 3R,) their right-hand sides. The QP over a working set S of rows
    (:func:`_elastic_subproblem`) takes the rows and columns of S from these (the upper and
    lower sides only of the rows that have them, the base rows only where ``eq_pad`` is
    False), the same matrices entry for entry as assembling it alone, with six numpy takes
    instead of ~20 calls. The full matrices are built :data:`_ELASTIC_BLOCK` problems at a time
    (one numpy call per block and array), as the loop reaches them.

    Per problem also: ``Ct`` (J, m, R) the rows transposed, ``hi``/``lo`` (J, R) which rows have
    an upper/lower bound, ``u_hi``/``l_lo`` (J, R) the bounds (±inf where none), ``scale``
    (J, R) ``1 + |bounds|`` of the working-set check, ``excess0`` (J, R) each row's excess at the
    starting f, ``keep`` (J, nb) the base rows imposed and ``n_eq`` their number.
    """

    p: _GroupProblem
    need: np.ndarray
    Ct: np.ndarray
    hi: np.ndarray
    lo: np.ndarray
    u_hi: np.ndarray
    l_lo: np.ndarray
    scale: np.ndarray
    excess0: np.ndarray
    keep: np.ndarray  # (J, nb) bool: the base rows imposed (eq_pad False)
    n_eq: list[int]  # their count per problem
    forces: np.ndarray  # (m,) True: the forces' place in the working-set masks
    blocks: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=dict
    )

    @classmethod
    def build(
        cls,
        p: _GroupProblem,
        C: np.ndarray,
        l_in: np.ndarray,
        u_in: np.ndarray,
        need: np.ndarray,
        f0: np.ndarray,
    ) -> _ElasticRows:
        """The data of the samples ``need`` (indices into the group), started from ``f0[need]``."""
        Cn, u_n, l_n = C[need], u_in[need], l_in[need]
        hi, lo = u_n < _INF, l_n > -_INF
        u_hi, l_lo = np.where(hi, u_n, np.inf), np.where(lo, l_n, -np.inf)  # no bound: ±inf
        cf = np.einsum("jrm,jm->jr", Cn, f0[need])
        return cls(
            p=p,
            need=need,
            Ct=np.ascontiguousarray(Cn.transpose(0, 2, 1)),
            hi=hi,
            lo=lo,
            u_hi=u_hi,
            l_lo=l_lo,
            scale=1.0 + np.where(hi, np.abs(u_n), 0.0) + np.where(lo, np.abs(l_n), 0.0),
            excess0=np.maximum(cf - u_hi, l_lo - cf),
            keep=~p.eq_pad[need],
            n_eq=np.count_nonzero(~p.eq_pad[need], axis=1).tolist(),
            forces=np.ones(p.m, dtype=bool),
        )

    def full(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(G, a, At, b)`` of problem j over all its rows (its block built on first use).

        Only the last block is kept (the problems are solved in order): the memory of one
        block (~5–7 MB on Collie-2's crawl), however many samples are infeasible.
        """
        blk, r = divmod(j, _ELASTIC_BLOCK)
        if blk not in self.blocks:
            self.blocks.clear()
            self.blocks[blk] = self._build_block(blk * _ELASTIC_BLOCK)
        G, a, At, b = self.blocks[blk]
        return G[r], a[r], At[r], b[r]

    def _build_block(self, j0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The full matrices of the problems ``j0 …`` of one block (see the class)."""
        p, sl = self.p, slice(j0, j0 + _ELASTIC_BLOCK)
        idx = self.need[sl]
        Ct = self.Ct[sl]
        J, m, R = Ct.shape
        nb = p.B.shape[2]
        H = p.H[idx]
        G = np.zeros((J, m + R, m + R))
        G[:, :m, :m] = 0.5e-6 * (H + H.transpose(0, 2, 1))
        d = np.arange(m, m + R)
        G[:, d, d] = 2e-3
        a = np.full((J, m + R), -1.0)
        a[:, :m] = -1e-6 * p.g[idx]
        At = np.zeros((J, m + R, nb + 3 * R))
        At[:, :m, :nb] = p.B[idx]
        At[:, :m, nb : nb + R] = -Ct
        At[:, :m, nb + R : nb + 2 * R] = Ct
        for c0 in (nb, nb + R, nb + 2 * R):  # the slacks' unit entries
            At[:, d, c0 + d - m] = 1.0
        b = np.zeros((J, nb + 3 * R))
        b[:, :nb] = p.beta[idx]
        b[:, nb : nb + R] = -self.u_hi[sl]
        b[:, nb + R : nb + 2 * R] = self.l_lo[sl]
        return G, a, At, b


def _elastic_qp(
    el: _ElasticRows, j: int, tol: float, work0: np.ndarray
) -> tuple[np.ndarray, float, int, np.ndarray] | None:
    r"""The diagnosis's elastic QP for problem ``j`` of ``el`` in wrench coordinates, by quadprog.

    The elastic QP of :mod:`quadruped_dyn.solvers.diagnosis` (eq. 3 exact, every inequality
    relaxed by a slack, ``min Σ s + 10⁻³ Σ s² + 10⁻⁶ uᵀWu``) with ``u = τ_a − E_aᵀ f``: the base
    rows ``Bᵀ f = β`` exact, each row ``l ≤ C_i f ≤ u`` (C (R, m); ``±1e20``: no bound) relaxed
    by one slack ``t_i ≥ 0``. One slack serves both sides of a two-sided row (a torque limit): at
    most one side is violated, so the objective and the minimiser are those of the u-space QP,
    whose rows are the same (the contact rows ``G_f f ≤ c_f`` and ``|u| ≤ u_limit``).

    Only the rows of a working set S enter (first those the starting f violates and those of
    ``work0`` (R,) bool, the previous infeasible sample's final set: consecutive samples of a
    walk bind the same rows, and a row of S that holds at the minimiser costs nothing either, so
    any starting S gives the same minimiser, only in fewer rounds): a row left out costs nothing
    while it holds, so when every row outside S holds at the minimiser over S (within
    ``tol (1 + |bound|)``), that minimiser satisfies the full problem's KKT conditions (slack
    and multiplier 0 there) and *is* its minimiser; otherwise the violated rows join S and it
    is solved again (at most :data:`ELASTIC_ROUNDS` times). quadprog (Goldfarb-Idnani) solves
    each exactly: ~1e-12 N·m, where ProxSuite's u-space elastic solve is good to ~5e-5 N·m
    (tests/test_qpsolvers_backend.py).

    Returns:
        ``(f, total slack [N, N·m], quadprog iterations, final working set (R,) bool)``, or None
        when not solved (quadprog fails, e.g. on a singular cost when m > k; or the rounds run
        out): the reference path decides.
    """
    Ct, u_hi, l_lo = el.Ct[j], el.u_hi[j], el.l_lo[j]
    work = (el.excess0[j] > 0.0) | work0
    iterations = 0
    for _ in range(ELASTIC_ROUNDS):
        res = _elastic_subproblem(el, j, work)
        if res is None:
            return None
        f, slack, it = res
        iterations += it
        cf = f @ Ct
        out = ~work & (np.maximum(cf - u_hi, l_lo - cf) > tol * el.scale[j])
        if not out.any():
            return f, slack, iterations, work
        work |= out
    return None


def _elastic_subproblem(
    el: _ElasticRows, j: int, work: np.ndarray
) -> tuple[np.ndarray, float, int] | None:
    """The elastic QP of :func:`_elastic_qp` over the rows ``work`` (R,) bool only, by quadprog.

    Its matrices are the rows and columns of ``work`` in :meth:`_ElasticRows.full`: the forces
    and the slacks of the rows of ``work``; the base rows kept, the upper sides of the rows of
    ``work`` that have one, their lower sides, their slacks' signs (each in increasing row
    order). Returns ``(f, total slack, quadprog iterations)`` or None.
    """
    G, a, At, b = el.full(j)
    m = el.Ct.shape[1]
    xs = np.flatnonzero(np.concatenate([el.forces, work]))
    cols = np.flatnonzero(np.concatenate([el.keep[j], work & el.hi[j], work & el.lo[j], work]))
    try:
        res = quadprog.solve_qp(
            G.take(xs, 0).take(xs, 1),
            a.take(xs),
            At.take(xs, 0).take(cols, 1),
            b.take(cols),
            el.n_eq[j],
        )
    except ValueError:
        return None
    x = res[0]
    return x[:m], float(np.maximum(x[m:], 0.0).sum()), int(np.ravel(res[3])[0])


def _eom_residual(
    p: _GroupProblem, f: np.ndarray, u: np.ndarray, dynamics_tol: float
) -> np.ndarray:
    """Largest residual of the equations of motion per sample, shape (Ng,); ``ok`` False above tol.

    The base rows ``Ebᵀ f = τ_b`` and the actuated rows ``τ_a = u + Eaᵀ f``.
    """
    res_b = np.abs(np.einsum("smb,sm->sb", p.Eb, f) - p.tau_b)
    res_a = np.abs(p.tau_a - u - np.einsum("smk,sm->sk", p.Ea, f))
    eom_g = np.maximum(res_b.max(axis=1, initial=0.0), res_a.max(axis=1))
    scale = np.maximum(1.0, np.max(np.abs(p.tau), axis=1))
    p.ok &= eom_g <= dynamics_tol * scale
    out: FloatArray = eom_g
    return out


def _chunks(sizes: list[int], cap: int) -> list[list[int]]:
    """Consecutive runs of indices into ``sizes``, each adding up to at most ``cap``.

    An item larger than ``cap`` makes a run of its own.
    """
    out: list[list[int]] = [[]]
    total = 0
    for i, n in enumerate(sizes):
        if out[-1] and total + n > cap:
            out.append([])
            total = 0
        out[-1].append(i)
        total += n
    return out if out[-1] else []


@functools.lru_cache(maxsize=256)
def _contact_rows_of(
    stance: tuple[str, ...],
    contact_model: str,
    settings: ContactSettings,
    sole: tuple[float, float] | None,
) -> tuple[FloatArray, FloatArray]:
    """The contact rows ``G_f f ≤ c_f`` of a stance set (:func:`contact_inequalities`), kept.

    Read-only arrays, shared by every call with the same arguments (a walk has 2–8 stance sets,
    each built anew per call before: ~0.15 ms each).
    """
    Gf, cf, _ = contact_inequalities(contact_rows(stance, contact_model), settings, sole)
    Gf.setflags(write=False)
    cf.setflags(write=False)
    return Gf, cf


def _merged_stance_sets(
    groups: list[tuple[str, ...]],
    contact_model: str,
    settings: ContactSettings,
    sole: tuple[float, float] | None,
    enforce: bool,
    counts: IntArray,
) -> list[list[int]]:
    """The walk's stance sets (indices into ``groups``, their legs) solved together, by group.

    Stance sets with the same number of legs have constraint forces of the same size and, the
    rows of :func:`contact_inequalities` depending only on each row's place in the stance set,
    the same contact rows ``G_f f ≤ c_f``: they are solved as one batch (each sample with its
    own legs, torque bounds and KKT systems), so every numpy call of the closed form, the rank
    screens, the active set and the checks serves all of them (a crawl's four three-leg sets:
    one call instead of four), up to :data:`MERGE_MAX_SAMPLES` samples per group (``counts``:
    the samples of each set). Sets whose contact rows differ anyway stay apart.
    """
    by_size: dict[int, list[int]] = {}
    for gi, legs_idx in enumerate(groups):
        by_size.setdefault(len(legs_idx), []).append(gi)
    out: list[list[int]] = []
    for ls, gis in by_size.items():
        if ls == 0 or not enforce:
            out.append(gis)
            continue
        rows: list[tuple[tuple[FloatArray, FloatArray], list[int]]] = []
        for gi in gis:
            Gc = _contact_rows_of(groups[gi], contact_model, settings, sole)
            for known, members in rows:
                if all(np.array_equal(a, b) for a, b in zip(known, Gc, strict=True)):
                    members.append(gi)
                    break
            else:
                rows.append((Gc, [gi]))
        for _, members in rows:
            sizes = [int(counts[gi]) for gi in members]
            out.extend([members[i] for i in run] for run in _chunks(sizes, MERGE_MAX_SAMPLES))
    return out


def solve_wrench_batch(
    robot: Robot,
    terms: TrajectoryTerms,
    a: FloatArray,
    *,
    settings: ContactSettings,
    weights: FloatArray,
    solver: TorqueSolver,
    enforce: bool,
) -> WrenchBatchResult:
    r"""Torques of N samples in wrench coordinates: closed form, then a QP where needed.

    Args:
        robot: The robot.
        terms: From :func:`quadruped_dyn.dynamics.compute_trajectory_terms`.
        a: Planned accelerations ẍ [m/s², rad/s²], shape (N, n).
        settings: Contact settings (μ, facets, fz_min, sole, torque limits, tolerance).
        weights: Diagonal of W (eq. 26 or 21), shape (k,).
        solver: A solver whose capabilities have ``batched_wrench``. Used through its declared
            interface only: ``dynamics_tol`` (residual test), and with ``enforce`` its
            ``kkt_tol`` (verification of the batched active set) and ``wrench_qp`` (the
            workspace of the QPs the active set does not settle, one per stance set).
        enforce: Enforce the inequalities (the solver's QP) or not (eq. 27 only).

    Returns:
        The per-sample results; ``reroute`` marks the samples left to the reference path.

    Raises:
        InvalidInput: A sole-based contact model without sole half-lengths.
    """
    N, L = terms.contact.shape
    k = robot.k
    comps = CONTACT_COMPONENTS[terms.contact_model]
    sole = settings.sole if settings.sole is not None else robot.sole
    groups, inverse = stance_groups(terms.contact)
    group_stance = [tuple(robot.legs[j] for j in grp) for grp in groups]
    out = WrenchBatchResult._empty(N, L, k, [group_stance[j] for j in inverse.tolist()])
    counts = np.bincount(inverse, minlength=len(groups))
    merged = _merged_stance_sets(group_stance, terms.contact_model, settings, sole, enforce, counts)
    ctx = _BatchContext(robot, terms, settings, sole, weights, groups, group_stance, inverse)
    # waves of groups of at most MERGE_MAX_SAMPLES samples, each solved and stored before the
    # next is built (the memory of one wave, as of one stance set before the merging)
    sizes = [int(counts[gis].sum()) for gis in merged]
    for wave in _chunks(sizes, MERGE_MAX_SAMPLES):
        solves = []
        for w in wave:
            gs = _setup_group(ctx, merged[w], enforce)
            if gs is None:  # flight: the reference path (no contact rows at all)
                out.reroute[np.isin(inverse, merged[w])] = True
            else:
                solves.append(gs)
        if enforce:
            _active_set_groups(solves, solver)
            for gs in solves:
                _finish_inequalities(gs, solver, settings.tol)
        for gs in solves:
            _finish_group(out, gs, robot, comps, settings, sole, solver.dynamics_tol)
    return out


@dataclass(frozen=True, eq=False)
class _BatchContext:
    """What every group of one :func:`solve_wrench_batch` call shares."""

    robot: Robot
    terms: TrajectoryTerms
    settings: ContactSettings
    sole: tuple[float, float] | None
    weights: FloatArray
    groups: list[tuple[int, ...]]  # the distinct stance sets (leg indices)
    group_stance: list[tuple[str, ...]]  # the same, leg names
    inverse: IntArray  # (N,) each sample's stance set


def _setup_group(ctx: _BatchContext, gis: list[int], enforce: bool) -> _GroupSolve | None:
    """The group of the stance sets ``gis``: its blocks, closed form and (``enforce``) rows.

    None for flight (no stance leg): the caller reroutes those samples.
    """
    robot, groups, inverse = ctx.robot, ctx.groups, ctx.inverse
    comps = CONTACT_COMPONENTS[ctx.terms.contact_model]
    member = np.zeros(len(groups), dtype=bool)  # a lookup: np.isin sorts (~25 µs a call)
    member[gis] = True
    idx = np.flatnonzero(member[inverse])
    sid = inverse[idx]
    ls, k = len(groups[gis[0]]), robot.k
    if ls == 0:
        return None
    # per stance set, then per sample: the legs and the torque bounds
    legs_of, lb_of, ub_of = np.zeros((len(groups), ls), dtype=int), {}, {}
    for g in gis:
        legs_of[g] = groups[g]
        lb_of[g], ub_of[g] = torque_bounds(robot, ctx.settings, ctx.group_stance[g])
    lb = np.array([lb_of[g] for g in sid.tolist()]).reshape(len(idx), k)
    ub = np.array([ub_of[g] for g in sid.tolist()]).reshape(len(idx), k)
    act = robot.actuated_v_idx
    unactuated = np.ones(robot.nv, dtype=bool)
    unactuated[act] = False
    base = np.flatnonzero(unactuated)  # as np.setdiff1d(arange(nv), act), without its sorts
    p = _group_problem(ctx.terms, idx, legs_of[sid], sid, comps, act, base, ctx.weights)
    infos: list[dict[str, Any]] = [{"path": "trajectory", "status": "closed_form"} for _ in idx]
    gs = _GroupSolve(p, ub, _closed_form(p), np.zeros(len(idx), dtype=int), infos)
    if enforce:
        stance = ctx.group_stance[gis[0]]
        Gf, cf = _contact_rows_of(stance, ctx.terms.contact_model, ctx.settings, ctx.sole)
        _inequality_rows(gs, Gf, cf, (lb, ub))
    else:
        for inf in infos:
            inf["rank"] = robot.nv - len(comps) * ls
    return gs


def _finish_group(
    out: WrenchBatchResult,
    gs: _GroupSolve,
    robot: Robot,
    comps: tuple[int, ...],
    settings: ContactSettings,
    sole: tuple[float, float] | None,
    dynamics_tol: float,
) -> None:
    """A group's torques ``u = τ_a − E_aᵀ f``, residuals, wrenches and violations, into ``out``."""
    p, f, ng, ls, nc = gs.p, gs.f, len(gs.p.idx), gs.p.legs.shape[1], len(comps)
    u = p.tau_a - np.einsum("smk,sm->sk", p.Ea, f)
    eom_g = _eom_residual(p, f, u, dynamics_tol)
    wr = np.zeros((ng, len(robot.legs), 6))
    wr_stance = np.zeros((ng, ls, 6))
    wr_stance[:, :, list(comps)] = f.reshape(ng, ls, nc)
    wr[np.arange(ng)[:, None], p.legs] = wr_stance
    viols, _ = _violations(robot, p.legs, wr, u, settings, sole, 3 in comps, gs.ub)
    out._store(p, u, f, wr, eom_g, gs.n_it, viols, gs.infos)

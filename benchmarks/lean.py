r"""Lean independent torque pipelines: Pinocchio + numpy + one QP library, no engine code.

This is the baseline of ``solver_speed.py``. It uses none of the engine's projection,
problem-building or solver code, only the robot's Pinocchio model and its data fields (actuated
velocity indices, foot frames, torque limits, sole, objective weights). Per sample:

1. Pinocchio ``crba`` (M), ``nonLinearEffects`` (b), the ``LOCAL_WORLD_ALIGNED`` frame Jacobians
   of the stance feet and their drifts (the classical frame accelerations at ``a = 0``), keeping
   the contact model's rows (point: fx, fy, fz; paper: + mx, my; flat: all 6).
2. One dense QP over ``x = (u, f)`` (k + m variables) with the engine's conditions
   (docs/conventions.md):

   * eq. (2) in Pinocchio's signs, ``M a + b = C u + Jᵀ f`` (the paper's ``A ẍ = C u + g + Eᵀ f``
     with ``g = −b``): the actuated rows ``u + J_aᵀ f = τ_a`` and the base rows
     ``J_bᵀ f = τ_b`` (τ = M a + b), the base rows reduced by an SVD to their rank when they are
     rank deficient (two point feet: nothing acts about the line through them), the sample
     being infeasible when the dropped part of τ_b is not zero;
   * unilateral ``fz ≥ fz_min``; the N-facet pyramid
     ``cos(2πk/N) fx + sin(2πk/N) fy ≤ μ cos(π/N) fz``; for sole models ``|mx| ≤ hy fz``,
     ``|my| ≤ hx fz``; torque limits ``|u| ≤ effort``;
   * objective ``Σ w_i u_i²`` (w = 1 for the torque objective, ``R/(G K)²`` for Joule).

3. Solved by quadprog (Goldfarb–Idnani), OSQP (ADMM, sparse) or ProxSuite (dense).

quadprog needs a positive definite Hessian while the objective has no f term; it gets
``H + ρ KᵀK`` and ``g − ρ Kᵀτ`` with K = [C, Jᵀ] the equality matrix, which adds
``ρ |K x − τ|²``, zero on the feasible set: the same minimiser, exactly (positive definite when
the stance rows of J are independent, which the engine also requires).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from quadruped_dyn import Robot

#: One sample's QP: (H, g, A, b, G, c, lb, ub, ok); see :func:`dense_qp`.
QP = tuple[
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    bool,
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_COMPONENTS = {"point": (0, 1, 2), "paper": (0, 1, 2, 3, 4), "flat": (0, 1, 2, 3, 4, 5)}
#: Relative singular-value cut of the base rows (as an SVD rank decision).
RANK_TOL = 1e-9
#: Residual of the dropped base rows [N, N·m] above which a sample is infeasible.
DYN_TOL = 1e-6
#: Solver tolerances: ProxSuite at the engine's default; OSQP (ADMM) cannot reach 1e-10, asked
#: for 1e-8 with polishing.
PROX_EPS = 1e-10
OSQP_OPTS = {
    "eps_abs": 1e-8,
    "eps_rel": 0.0,
    "polish": True,
    "max_iter": 10_000,
    "verbose": False,
}
LIBRARIES = ("quadprog", "osqp", "proxsuite")


@dataclass(frozen=True)
class LeanModel:
    """What the lean pipeline reads from a robot (plain arrays, read once).

    Attributes:
        model: The Pinocchio model.
        act: Actuated velocity indices, shape (k,).
        base: Base (unactuated) velocity indices, shape (nv − k,).
        feet: Foot frame ids per leg, shape (L,).
        comps: Wrench components kept per stance leg.
        limits: Torque limits [N·m], shape (k,), or None when not enforced.
        weights: Objective weights, shape (k,).
        mu_eff: μ cos(π/N) [-].
        facets: Pyramid facet directions (cos, sin), shape (N, 2).
        fz_min: Smallest normal force [N].
        sole: Sole half-lengths (hx, hy) [m] or None.
    """

    model: pin.Model
    act: np.ndarray
    base: np.ndarray
    feet: np.ndarray
    comps: tuple[int, ...]
    limits: np.ndarray | None
    weights: np.ndarray
    mu_eff: float
    facets: np.ndarray
    fz_min: float
    sole: tuple[float, float] | None


def lean_model(
    robot: Robot, *, mu: float = 0.6, objective: str = "torque", facets: int = 4
) -> LeanModel:
    """The lean pipeline's view of ``robot`` (robot's contact model, sole and torque limits).

    Args:
        robot: The robot (its Pinocchio model and data fields only).
        mu: Friction coefficient μ [-].
        objective: ``"torque"`` (Σ u²) or ``"joule"`` (Σ R/(G K)² u²).
        facets: Facets N of the friction pyramid.

    Returns:
        The plain arrays the pipeline uses.
    """
    act = np.asarray(robot.actuated_v_idx, dtype=int)
    base = np.setdiff1d(np.arange(robot.model.nv), act)
    ang = 2.0 * np.pi * np.arange(facets) / facets
    if objective == "torque":
        w = np.ones(len(act))
    elif objective == "joule":
        w = np.asarray(robot.joule_weights, dtype=float)
    else:
        raise ValueError(f"objective {objective!r}; valid: torque, joule")
    return LeanModel(
        model=robot.model,
        act=act,
        base=base,
        feet=np.asarray(robot.foot_frame_ids, dtype=int),
        comps=_COMPONENTS[robot.contact_model],
        limits=np.asarray(robot.torque_limits, dtype=float),
        weights=w,
        mu_eff=mu * np.cos(np.pi / facets),
        facets=np.column_stack([np.cos(ang), np.sin(ang)]),
        fz_min=0.0,
        sole=None if robot.sole is None else tuple(robot.sole),
    )


def dense_qp(
    lm: LeanModel,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    stance: np.ndarray,
    drift: np.ndarray | None = None,
) -> QP:
    """Pinocchio terms and the dense (u, f) QP of one sample.

    Args:
        lm: :func:`lean_model` of the robot.
        data: Pinocchio data of ``lm.model`` (overwritten).
        q: Configuration, shape (nq,).
        v: Velocity, shape (nv,) [m/s, rad/s].
        a: Acceleration, shape (nv,) [m/s², rad/s²].
        stance: Stance flags per leg, shape (L,) bool.
        drift: If given, shape (1,): receives ``max |J a + drift|`` over the stance rows
            [m/s², rad/s²], the kinematic consistency of ``a`` (eq. 32; the engine reroutes a
            sample above 1e-10).

    Returns:
        ``(H, g, A, b, G, c, lb, ub, ok)`` for ``min ½xᵀHx + gᵀx, A x = b, G x ≤ c,
        lb ≤ x ≤ ub`` with x = (u, f); ``ok`` False when the base rows are inconsistent
        (the sample is infeasible before any inequality).
    """
    model = lm.model
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    tau = M @ a + pin.nonLinearEffects(model, data, q, v)
    legs = np.flatnonzero(stance)
    comps = list(lm.comps)
    nc = len(comps)
    m = nc * len(legs)
    k = len(lm.act)
    J = np.empty((m, model.nv))
    h = np.empty(m)
    if m:
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, leg in enumerate(legs):
            fid = int(lm.feet[leg])
            J[i * nc : (i + 1) * nc] = pin.getFrameJacobian(model, data, fid, _LWA)[comps]
            # the drift: the frame's classical acceleration at a = 0
            h[i * nc : (i + 1) * nc] = pin.getFrameClassicalAcceleration(
                model, data, fid, _LWA
            ).vector[comps]
    if drift is not None:
        drift[0] = float(np.max(np.abs(J @ a + h), initial=0.0))
    n = k + m
    # equalities: u + J_aᵀ f = τ_a (k rows), J_bᵀ f = τ_b (reduced to its rank)
    Ja_t = J[:, lm.act].T
    Jb_t = J[:, lm.base].T
    tau_a, tau_b = tau[lm.act], tau[lm.base]
    ok = True
    if m:
        U, s, _ = np.linalg.svd(Jb_t, full_matrices=True)
        r = int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0
        if r < Jb_t.shape[0]:
            ok = bool(np.all(np.abs(U[:, r:].T @ tau_b) <= DYN_TOL))
            Jb_t, tau_b = U[:, :r].T @ Jb_t, U[:, :r].T @ tau_b
    else:
        ok = bool(np.all(np.abs(tau_b) <= DYN_TOL))
        Jb_t, tau_b = np.zeros((0, 0)), np.zeros(0)
    A = np.zeros((k + Jb_t.shape[0], n))
    A[:k, :k] = np.eye(k)
    A[:k, k:] = Ja_t
    A[k:, k:] = Jb_t
    b = np.concatenate([tau_a, tau_b])
    # contact inequalities on f, per stance leg: unilateral, N facets, CoP
    nf = lm.facets.shape[0]
    per = 1 + nf + (4 if nc >= 5 else 0)
    G = np.zeros((per * len(legs), n))
    c = np.zeros(per * len(legs))
    for i in range(len(legs)):
        o, r0 = k + i * nc, i * per
        G[r0, o + 2] = -1.0
        c[r0] = -lm.fz_min
        G[r0 + 1 : r0 + 1 + nf, o] = lm.facets[:, 0]
        G[r0 + 1 : r0 + 1 + nf, o + 1] = lm.facets[:, 1]
        G[r0 + 1 : r0 + 1 + nf, o + 2] = -lm.mu_eff
        if nc >= 5:
            if lm.sole is None:
                raise ValueError("moment rows (paper/flat contact model) need the sole (hx, hy)")
            hx, hy = lm.sole
            j = r0 + 1 + nf
            G[j : j + 4, o + 2] = (-hy, -hy, -hx, -hx)
            G[j, o + 3], G[j + 1, o + 3] = 1.0, -1.0
            G[j + 2, o + 4], G[j + 3, o + 4] = 1.0, -1.0
    H = np.zeros((n, n))
    H[np.arange(k), np.arange(k)] = 2.0 * lm.weights
    lb = np.full(n, -np.inf)
    ub = np.full(n, np.inf)
    if lm.limits is not None:
        lb[:k], ub[:k] = -lm.limits, lm.limits
    return H, np.zeros(n), A, b, G, c, lb, ub, ok


def _solve_quadprog(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    G: np.ndarray,
    c: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    k: int,
) -> np.ndarray | None:
    """quadprog: x = (u, f) of the QP (``dense_qp``'s arrays), None if not solved."""
    import quadprog

    # ρ |A x − b|²: zero on the feasible set, makes H positive definite (module docstring)
    rho = float(np.mean(np.diag(H)[:k])) if k else 1.0
    Hq = H + rho * (A.T @ A)
    gq = g - rho * (A.T @ b)
    fin = np.isfinite(ub)
    # quadprog: min ½xᵀGx − aᵀx s.t. Cᵀx ≥ b, the first meq rows equalities
    eye = np.eye(H.shape[0])
    C = np.vstack([A, -G, -eye[fin], eye[np.isfinite(lb)]])
    bb = np.concatenate([b, -c, -ub[fin], lb[np.isfinite(lb)]])
    try:
        x = quadprog.solve_qp(Hq, -gq, C.T, bb, A.shape[0])[0]
    except ValueError:  # "constraints are inconsistent, no solution"
        return None
    return x


def _solve_osqp(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    G: np.ndarray,
    c: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    k: int,
) -> np.ndarray | None:
    """osqp: x = (u, f) of the QP (``dense_qp``'s arrays), None if not solved."""
    import osqp
    from scipy import sparse

    n = H.shape[0]
    fin = np.isfinite(lb) | np.isfinite(ub)
    Aall = np.vstack([A, G, np.eye(n)[fin]])
    lo = np.concatenate([b, np.full(G.shape[0], -np.inf), lb[fin]])
    hi = np.concatenate([b, c, ub[fin]])
    solver = osqp.OSQP()
    solver.setup(
        P=sparse.triu(sparse.csc_matrix(H), format="csc"),
        q=g,
        A=sparse.csc_matrix(Aall),
        l=lo,
        u=hi,
        **OSQP_OPTS,
    )
    res = solver.solve()
    if res.info.status_val not in (1, 2):  # solved, solved inaccurate
        return None
    return np.asarray(res.x)


def _solve_proxsuite(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    G: np.ndarray,
    c: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    k: int,
) -> np.ndarray | None:
    """proxsuite: x = (u, f) of the QP (``dense_qp``'s arrays), None if not solved."""
    import proxsuite

    dense = proxsuite.proxqp.dense
    n = H.shape[0]
    fin = np.isfinite(lb) | np.isfinite(ub)
    C = np.vstack([G, np.eye(n)[fin]])
    lo = np.concatenate([np.full(G.shape[0], -1e20), lb[fin]])
    hi = np.concatenate([c, ub[fin]])
    res = dense.solve(H, g, A, b, C, lo, hi, eps_abs=PROX_EPS, eps_rel=0.0, verbose=False)
    if res.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        return None
    return np.asarray(res.x)


_SOLVERS: dict[str, Callable[..., np.ndarray | None]] = {
    "quadprog": _solve_quadprog,
    "osqp": _solve_osqp,
    "proxsuite": _solve_proxsuite,
}


def check_feasible(x: np.ndarray, qp: QP, tol: float = 1e-6) -> bool:
    """Whether ``x`` meets the QP's rows to ``tol`` [N, N·m] (an OSQP/ProxSuite answer)."""
    H, g, A, b, G, c, lb, ub, _ = qp
    return bool(
        np.all(np.abs(A @ x - b) <= tol)
        and np.all(G @ x <= c + tol)
        and np.all(x <= ub + tol)
        and np.all(x >= lb - tol)
    )


def lean_solve(
    lm: LeanModel,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    contact: np.ndarray,
    library: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torques of N samples by the lean pipeline with one QP library.

    Args:
        lm: :func:`lean_model` of the robot.
        q: Configurations, shape (N, nq).
        v: Velocities, shape (N, nv) [m/s, rad/s].
        a: Accelerations, shape (N, nv) [m/s², rad/s²].
        contact: Stance flags, shape (N, L).
        library: ``"quadprog"``, ``"osqp"`` or ``"proxsuite"``.

    Returns:
        ``(u, feasible, consistency)``: u shape (N, k) [N·m], NaN rows where not solved;
        feasible (N,) bool; consistency (N,) ``max |J a + drift|`` [m/s², rad/s²] per sample.
    """
    solve = _SOLVERS[library]
    data = lm.model.createData()
    k = len(lm.act)
    n_samples = q.shape[0]
    u = np.full((n_samples, k), np.nan)
    feas = np.zeros(n_samples, dtype=bool)
    consistency = np.zeros(n_samples)
    for i in range(n_samples):
        qp = dense_qp(lm, data, q[i], v[i], a[i], contact[i], consistency[i : i + 1])
        if not qp[-1]:
            continue
        x = solve(*qp[:-1], k)
        if x is None:
            continue
        if library != "quadprog" and not check_feasible(x, qp):
            continue  # an "inaccurate" answer outside the rows is not a solution
        u[i] = x[:k]
        feas[i] = True
    return u, feas, consistency

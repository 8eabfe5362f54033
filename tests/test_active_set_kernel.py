"""The compiled active-set rounds against the numpy rounds and an exact QP solve.

``quadruped_dyn.solvers._active_set`` (C, built by setup.py where a compiler is found) runs the
rounds of the batched active set one problem after the other; ``wrench._rounds_numpy`` runs
them for all problems of a round at once and is the fallback where the module is not built.
They take the same decisions on the same numbers: the same done flags, round counts and last
active sets, and the iterates of the problems settled to round-off (their dot products sum in
other orders, C loops against numpy's einsum and LAPACK's LU: ~1e-15 relative measured; 1e-11
is asserted, below every tolerance of the path, the KKT residual test being 1e-9). A decision
can only differ where a KKT residual falls within round-off of its threshold, which the
walks below never do (random ill-posed QPs with multipliers of 1e6 did, on problems that
neither path settles). The settled problems are also checked against quadprog.
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from conftest import assert_same_walk_results, compiler_found, froude_walk, random_convex_parts

from quadruped_dyn import solve_sequence
from quadruped_dyn.registry import robot_names
from quadruped_dyn.solvers import wrench

X_REL = 1e-11


requires_compiled = pytest.mark.skipif(
    wrench._compiled_rounds is None and not compiler_found(),
    reason="no C compiler: the rounds are not built here (the numpy rounds are tested)",
)


def _both(args, kwargs, batch=wrench._active_set_batch):
    """The compiled and the numpy rounds on copies of the same inputs, without warm starts:
    (x, done, rounds, last) each."""
    out = []
    for compiled in (True, False):
        kw = {k: v for k, v in kwargs.items() if k != "seeds"}
        last = np.zeros((args[0].shape[0], args[4].shape[1]), dtype=bool)
        kw["active_out"] = last
        x, done, rounds = batch(*(np.array(a, copy=True) for a in args), compiled=compiled, **kw)
        out.append((x, done, rounds, last))
    return out


def _assert_same(c, n):
    xc, dc, rc, lc = c
    xn, dn, rn, ln = n
    np.testing.assert_array_equal(dc, dn)
    np.testing.assert_array_equal(rc, rn)
    np.testing.assert_array_equal(lc, ln)
    # the iterates of the settled problems (the only ones used; a problem given up for a
    # nearly singular system has the last round's x, which round-off moves at will)
    xc, xn = xc[dc], xn[dc]
    err = np.max(np.abs(xc - xn), axis=1, initial=0.0) / (1.0 + np.max(np.abs(xn), axis=1))
    assert np.all(err <= X_REL), err.max()


def _assert_warm_same_optimum(args, kwargs, cold, batch=wrench._active_set_batch):
    """The compiled rounds with the warm starts ``kwargs["seeds"]`` against ``cold`` (the same
    without): every problem settled cold is settled warm, at the same x (the optimum: 1e-9
    relative, the KKT residual test's tolerance; a warm start may also settle a problem the cold
    rounds give up, not the other way round). Returns (rounds warm, rounds cold)."""
    kw = dict(kwargs)
    kw["active_out"] = np.zeros((args[0].shape[0], args[4].shape[1]), dtype=bool)
    x, done, rounds = batch(*(np.array(a, copy=True) for a in args), compiled=True, **kw)
    xc, dc = cold[0], cold[1]
    assert np.all(done[dc])
    err = np.max(np.abs(x[dc] - xc[dc]), axis=1, initial=0.0)
    assert np.all(err <= 1e-9 * (1.0 + np.max(np.abs(xc[dc]), axis=1))), err.max(initial=0.0)
    return int(rounds.sum()), int(cold[2].sum())


WALKS = [(name, gait, 12) for name in robot_names() for gait in ("trot", "pace", "crawl")] + [
    ("collie2", "crawl", 100),
    ("collie2", "trot", 200),
    ("solo12", "crawl", 100),
]


@requires_compiled
@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("mu", [0.6, 0.05])
@pytest.mark.parametrize(("name", "gait", "samples"), WALKS)
def test_compiled_rounds_equal_numpy_rounds(name, gait, samples, mu, objective, monkeypatch):
    """Every batched active set of a walk run both ways on the same problems (every robot and
    gait, feasible walks and, at μ = 0.05, walks with many infeasible samples): the same done
    flags, rounds and last active sets, iterates to round-off; the compiled rounds with their
    warm starts (as the engine runs them) at the same optimum; and the walk's results with
    the compiled rounds against those with the numpy rounds: the same feasibility and
    violations, torques, wrenches and amounts to 1e-9 N·m / N (their difference is round-off in the
    active set's iterates, carried through the rest of the path)."""
    robot, plan = froude_walk(name, gait, samples)
    original = wrench._active_set_batch
    seen = {"problems": 0, "given_up": 0, "warm": 0, "cold": 0}

    def both_ways(*args, **kwargs):
        c, n = _both(args, kwargs, original)
        _assert_same(c, n)
        warm, cold = _assert_warm_same_optimum(args, kwargs, c, original)
        seen["problems"] += len(c[1])
        seen["given_up"] += int(np.sum(~c[1]))
        seen["warm"] += warm
        seen["cold"] += cold
        return original(*args, **kwargs)

    monkeypatch.setattr(wrench, "_active_set_batch", both_ways)
    args = (robot, plan.q, plan.v, plan.a, plan.contact)
    compiled = solve_sequence(*args, mu=mu, objective=objective)
    monkeypatch.setattr(wrench, "_active_set_batch", original)
    monkeypatch.setattr(wrench, "COMPILED_ROUNDS", False)
    numpy_rounds = solve_sequence(*args, mu=mu, objective=objective)
    assert_same_walk_results(compiled, numpy_rounds, 1e-9)
    if mu == 0.05:  # most stances slip: the active set runs and gives problems up
        assert seen["problems"] > 0 and seen["given_up"] > 0, seen
    if samples >= 100 and mu == 0.6:  # the warm starts spare rounds on long feasible walks
        assert seen["warm"] < seen["cold"], seen


def _random_qps(rng, B, m, nb, R, *, infeasible=0.0):
    """B strictly convex QPs ``min ½xᵀHx + gᵀx, Aeq x = beq, D x ≤ e`` with the closed form's
    start ``x0`` (the equality-constrained minimiser): feasible by construction (a point xf
    satisfies every row with a random margin, the minimiser of the objective is elsewhere), but
    a share made infeasible (two opposite rows with a gap); some rows unbounded (e = +inf)."""
    H, g, Aeq, xf, beq = random_convex_parts(rng, B, m, nb)
    D = rng.standard_normal((B, R, m))
    e = np.einsum("brm,bm->br", D, xf) + rng.uniform(0.0, 3.0, (B, R))
    e[rng.random((B, R)) < 0.2] = np.inf
    bad = rng.random(B) < infeasible
    D[bad, 1] = -D[bad, 0]
    e[bad, 0], e[bad, 1] = -1.0, -1.0  # D₀ x ≤ −1 and −D₀ x ≤ −1: no x
    K = np.zeros((B, m + nb, m + nb))
    K[:, :m, :m], K[:, :m, m:], K[:, m:, :m] = H, Aeq.transpose(0, 2, 1), Aeq
    x0 = np.linalg.solve(K, np.concatenate([-g, beq], axis=1)[..., None])[:, :m, 0]
    return (H, g, Aeq, beq, D, e, x0), bad


def _quadprog(H, g, Aeq, beq, D, e):
    fin = np.isfinite(e)
    C = np.vstack([Aeq, -D[fin]]).T
    b = np.concatenate([beq, -e[fin]])
    return quadprog.solve_qp(H, -g, C, b, Aeq.shape[0])[0]


@requires_compiled
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("m", "nb", "R"), [(9, 6, 30), (18, 6, 60), (6, 5, 20), (4, 0, 12)])
def test_random_qps_both_ways_and_quadprog(seed, m, nb, R, monkeypatch):
    """Random QPs, a fifth infeasible, with few and many rounds allowed (12 and 3: problems run
    out of rounds) and with the cycle exit off: both rounds the same, and every problem they
    settle at quadprog's optimum (1e-8 relative: both exact, the KKT residual test at 1e-9)."""
    rng = np.random.default_rng(seed)
    args, bad = _random_qps(rng, 300, m, nb, R, infeasible=0.2)
    for max_rounds in (12, 3):
        for cycles in (True, False):
            monkeypatch.setattr(wrench, "_DETECT_CYCLES", cycles)
            c, n = _both(args, {"tol": 1e-9, "max_rounds": max_rounds})
            _assert_same(c, n)
            # warm starts from the previous problem (unrelated here: most fail, and the cold
            # start that follows must still settle what the cold rounds settle)
            kw = {"tol": 1e-9, "max_rounds": max_rounds, "seeds": np.arange(300) - 1}
            _assert_warm_same_optimum(args, kw, c)
            x, done = c[0], c[1]
            assert not np.any(done & bad)  # an infeasible problem is never settled
            if max_rounds == 12:  # enough settled to mean something (31-244 of 300 here)
                assert np.count_nonzero(done) >= 30
            for i in np.flatnonzero(done)[:40]:
                ref = _quadprog(*(a[i] for a in args[:6]))
                assert np.max(np.abs(x[i] - ref)) <= 1e-8 * (1.0 + np.max(np.abs(ref)))


@requires_compiled
@pytest.mark.parametrize(("m", "nb", "R"), [(15, 5, 60), (9, 6, 30)])
def test_warm_starts_on_a_slowly_changing_problem(m, nb, R):
    """A walk's samples in miniature: each problem the one before it perturbed by 1e-3, so the
    warm start from its final active set settles it in far fewer rounds, at quadprog's optimum
    (1e-8 relative), every problem the cold rounds settle settled."""
    rng = np.random.default_rng(3)
    base, _ = _random_qps(rng, 50, m, nb, R)
    c, _ = _both(base, {"tol": 1e-9, "max_rounds": 12})
    i = int(np.flatnonzero(c[1] & (c[2] >= 4))[0])  # one that takes several rounds
    B = 120
    walk = [np.repeat(a[i : i + 1], B, axis=0) for a in base[:6]]
    drift = np.cumsum(1e-3 * rng.standard_normal((B, m)), axis=0)
    walk[1] = walk[1] + drift  # g drifts: the optimum moves, the binding rows mostly stay
    Hs, gs, As, bs = walk[:4]
    K = np.zeros((B, m + nb, m + nb))
    K[:, :m, :m], K[:, :m, m:], K[:, m:, :m] = Hs, As.transpose(0, 2, 1), As
    x0s = np.linalg.solve(K, np.concatenate([-gs, bs], axis=1)[..., None])[:, :m, 0]
    args = (*walk, x0s)
    kw = {"tol": 1e-9, "max_rounds": 12}
    cold, n = _both(args, kw)
    _assert_same(cold, n)
    assert np.count_nonzero(cold[1]) >= 0.9 * B and np.median(cold[2][cold[1]]) >= 3
    warm_rounds, cold_rounds = _assert_warm_same_optimum(
        args, {**kw, "seeds": np.arange(B) - 1}, cold
    )
    assert warm_rounds < 0.5 * cold_rounds, (warm_rounds, cold_rounds)
    for i in np.flatnonzero(cold[1])[::10]:
        ref = _quadprog(*(a[i] for a in args[:6]))
        assert np.max(np.abs(cold[0][i] - ref)) <= 1e-8 * (1.0 + np.max(np.abs(ref)))


@requires_compiled
def test_degenerate_problems_both_ways():
    """A singular equality KKT matrix (a zero H), a duplicated row and a problem with no row
    bounded: the same outcome both ways; the singular one is never settled, the duplicate never
    joins its twin in the active set (once one binds the other's violation is the same, zero),
    the unbounded one is settled in round 0."""
    rng = np.random.default_rng(7)
    (H, g, Aeq, beq, D, e, x0), _ = _random_qps(rng, 6, 5, 2, 10)
    H[0] = 0.0  # K₀ singular: problem 0 is never settled
    D[1, 1] = D[1, 0]
    # two identical rows, violated at the start: both active would make the system singular
    e[1, 0] = e[1, 1] = D[1, 0] @ x0[1] - 0.5
    e[2] = np.inf  # nothing binds: settled at x0 in round 0
    c, n = _both((H, g, Aeq, beq, D, e, x0), {"tol": 1e-9, "max_rounds": 12})
    _assert_same(c, n)
    assert not c[1][0]
    assert c[1][2] and c[2][2] == 0
    assert c[3][1, 0] != c[3][1, 1]  # one of the twins binds, the other never joins it


@requires_compiled
def test_compiled_rounds_reject_wrong_buffers():
    """A buffer of the wrong size is a ValueError naming it, not a read past its end."""
    from quadruped_dyn.solvers import _active_set

    B, m, nb, R = 2, 3, 1, 4
    f = np.zeros
    args = [
        f((B, m, m)), f((B, nb, m)), f((B, m)), f((B, nb)), f(B), f((B, m, m)), f((B, m)),
        f((B, nb, m)), f((B, nb)), f((B, R, m)), f((B, R)), f(B, dtype=bool),
        np.full(B, -1, dtype=np.int64),
        f((B, m)), f((B, R), dtype=bool), f(B, dtype=bool), f(B, dtype=np.int64),
    ]  # fmt: skip
    _active_set.rounds(B, m, nb, R, *args, 1e-9, 12, 1e-9, True)
    args[9] = f((B, R - 1, m))
    with pytest.raises(ValueError, match="D has"):
        _active_set.rounds(B, m, nb, R, *args, 1e-9, 12, 1e-9, True)
    args[9] = f((B, R, m))
    with pytest.raises(ValueError, match="contiguous"):
        _active_set.rounds(B, m, nb, R, *args[:2], f((m, B)).T, *args[3:], 1e-9, 12, 1e-9, True)

"""The compiled elastic QPs of the diagnosis against quadprog's and a 40-digit solve.

An infeasible sample's diagnosis solves the elastic QP of ``wrench._elastic_qp`` (every
inequality relaxed by a slack, the least total slack): over a working set of rows, each working
set's QP by quadprog, one sample after the other, in Python. ``_active_set.elastic`` (C) runs the
same working-set rounds for all infeasible samples of a group in one call, each working set's QP
by a primal active set with an exact KKT check and a final refinement step. The QP is strictly
convex, so both find its one minimiser; what differs is round-off: against a 40-digit solve of
the same QP the compiled f is within ~1e-14 N, quadprog's within ~4e-10 N (measured on the walks
below). The walk-level tolerance against quadprog, 1e-8 N·m / N, is quadprog's error with room;
the exactness itself is asserted against the 40-digit solve (1e-11 N).
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from conftest import assert_same_walk_results, compiler_found, froude_walk, random_convex_parts

from quadruped_dyn import solve_sequence
from quadruped_dyn.registry import robot_names
from quadruped_dyn.solvers import wrench

requires_compiled = pytest.mark.skipif(
    wrench._compiled_rounds is None and not compiler_found(),
    reason="no C compiler: the compiled elastic QPs are not built here (quadprog's are tested)",
)

#: The compiled solve against quadprog on whole walks [N·m, N]: quadprog's own error (up to
#: ~4e-10 N in f against a 40-digit solve, ~1.3e-9 N in the wrenches it implies) with room.
WALK_TOL = 1e-8


class _Recorder:
    """Stands in for the compiled module: calls it and keeps a copy of every ``elastic`` call's
    arguments after the call (inputs and outputs)."""

    def __init__(self, module):
        self.module = module
        self.calls: list[list] = []

    def __getattr__(self, name):
        return getattr(self.module, name)

    def elastic(self, *args):
        self.module.elastic(*args)
        self.calls.append([np.copy(a) if isinstance(a, np.ndarray) else a for a in args])


def _recorded(monkeypatch, *args, **kwargs):
    """``solve_sequence(*args, **kwargs)`` with the compiled elastic calls recorded."""
    rec = _Recorder(wrench._compiled_rounds)
    monkeypatch.setattr(wrench, "_compiled_rounds", rec)
    out = solve_sequence(*args, **kwargs)
    monkeypatch.setattr(wrench, "_compiled_rounds", rec.module)
    return out, rec.calls


@requires_compiled
@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("mu", [0.6, 0.05])
@pytest.mark.parametrize("gait", ["trot", "pace", "crawl"])
@pytest.mark.parametrize("name", robot_names())
def test_compiled_elastic_equals_quadprog_on_walks(name, gait, mu, objective, monkeypatch):
    """Every robot and gait, 100 samples, feasible walks and (μ = 0.05) walks with many
    infeasible samples: the compiled elastic QPs against quadprog's, the same feasibility and
    violated conditions, legs and joints, torques, wrenches and amounts within WALK_TOL. The
    compiled solve decides (``closest_status`` "active_set") all but a few problems: those it
    gives up (a nearly dependent working set) go to quadprog, at most 10 %."""
    robot, plan = froude_walk(name, gait, 100)
    args = (robot, plan.q, plan.v, plan.a, plan.contact)
    compiled, calls = _recorded(monkeypatch, *args, mu=mu, objective=objective)
    monkeypatch.setattr(wrench, "COMPILED_ELASTIC", False)
    reference = solve_sequence(*args, mu=mu, objective=objective)
    assert_same_walk_results(compiled, reference, WALK_TOL)
    problems = sum(c[0] for c in calls)
    given_up = sum(int(np.sum(~c[19])) for c in calls)
    assert given_up <= 0.1 * problems, (given_up, problems)
    infeasible = [s.info for s in compiled.solutions if s.info.get("qp_infeasible")]
    statuses = {i.get("closest_status") for i in infeasible if i.get("status") == "elastic"}
    assert statuses <= {"active_set", "quadprog"}
    if problems > given_up:
        assert "active_set" in statuses
    for info in (s.info for s in reference.solutions if s.info.get("status") == "elastic"):
        assert info["closest_status"] == "quadprog"


def _working_set_qp(call, j):
    """The QP of problem j's final working set S in quadprog's form, the objective and rows of
    ``wrench._elastic_subproblem`` built here from the call's inputs: (G, a, A (rows), b, n_eq,
    m) for ``min ½ xᵀGx − aᵀx, A[:n_eq] x = b[:n_eq], A[n_eq:] x ≥ b[n_eq:]``."""
    _, m, _, _, H, g, B, beta, C, u, lo, *_ = call
    keep, work = call[13][j], call[20][j]
    S = np.flatnonzero(work)
    k, n = S.size, m + S.size
    G = np.zeros((n, n))
    G[:m, :m] = 0.5e-6 * (H[j] + H[j].T)
    G[m:, m:] = 2e-3 * np.eye(k)
    a = -np.concatenate([1e-6 * g[j], np.ones(k)])
    rows = [np.concatenate([B[j][:, i], np.zeros(k)]) for i in np.flatnonzero(keep)]
    b = [beta[j][i] for i in np.flatnonzero(keep)]
    for s, i in enumerate(S):
        slack = np.zeros(k)
        slack[s] = 1.0
        if np.isfinite(u[j][i]):  # u_i − C_i f + t_i ≥ 0
            rows.append(np.concatenate([-C[j][i], slack]))
            b.append(-u[j][i])
        if np.isfinite(lo[j][i]):  # C_i f − l_i + t_i ≥ 0
            rows.append(np.concatenate([C[j][i], slack]))
            b.append(lo[j][i])
        rows.append(np.concatenate([np.zeros(m), slack]))  # t_i ≥ 0
        b.append(0.0)
    return G, a, np.array(rows), np.array(b), int(keep.sum()), m


def _exact(G, a, A, b, active):
    """The minimiser of ``½ xᵀGx − aᵀx`` with the rows ``active`` of ``A x = b`` held, solved in
    40 significant digits (mpmath), and its multipliers: (x, multipliers) as floats."""
    mpmath = pytest.importorskip("mpmath")
    with mpmath.workdps(40):
        n, rows = G.shape[0], A[active]
        N = n + rows.shape[0]
        K = mpmath.zeros(N, N)
        rhs = mpmath.zeros(N, 1)
        for r in range(n):
            for c in range(n):
                K[r, c] = mpmath.mpf(G[r, c])
            rhs[r] = mpmath.mpf(a[r])
        for r in range(rows.shape[0]):
            for c in range(n):
                K[n + r, c] = K[c, n + r] = mpmath.mpf(rows[r, c])
            rhs[n + r] = mpmath.mpf(b[active][r])
        sol = mpmath.lu_solve(K, rhs)
        return (
            np.array([float(sol[i]) for i in range(n)]),
            np.array([float(-sol[i]) for i in range(n, N)]),
        )


@requires_compiled
@pytest.mark.parametrize(
    ("name", "gait", "mu"),
    [("go2", "crawl", 0.6), ("solo12", "pace", 0.6), ("anymal_b", "crawl", 0.6),
     ("collie2", "crawl", 0.05), ("collie2", "pace", 0.05)],
)  # fmt: skip
def test_compiled_elastic_is_the_exact_minimiser(name, gait, mu, monkeypatch):
    """Problems of whole walks, each final working set's QP solved in 40 digits on the active
    rows quadprog finds (checked to be the minimiser: every row held, every multiplier ≥ 0, so
    the KKT conditions of the strictly convex QP): the compiled f within 1e-11 N of it (measured
    ~1e-14), quadprog's within 1e-8 N (measured up to ~4e-10: the walk tolerance's basis)."""
    robot, plan = froude_walk(name, gait, 100)
    _, calls = _recorded(monkeypatch, robot, plan.q, plan.v, plan.a, plan.contact, mu=mu)
    checked = 0
    for call in calls:
        f, status = call[16], call[19]
        for j in np.flatnonzero(status)[:6]:
            G, a, A, b, n_eq, m = _working_set_qp(call, j)
            xq, _, _, _, _, iact = quadprog.solve_qp(G, a, A.T, b, n_eq)
            active = np.zeros(b.size, dtype=bool)
            active[:n_eq] = True
            active[np.asarray(iact, dtype=int)[np.asarray(iact) > 0] - 1] = True
            x, z = _exact(G, a, A, b, active)
            assert np.all(A[n_eq:] @ x - b[n_eq:] >= -1e-9 * (1.0 + np.abs(b[n_eq:])))
            assert np.all(z[n_eq:] >= -1e-12 * (1.0 + np.max(np.abs(z))))
            assert np.max(np.abs(f[j] - x[:m])) <= 1e-11
            assert np.max(np.abs(xq[:m] - x[:m])) <= 1e-8
            checked += 1
    assert checked >= 4, checked


@requires_compiled
def test_starting_working_sets_change_no_result(monkeypatch):
    """The compiled solve starts each problem's working set with the active set's last rows
    (``hint``) and the stance set's previous infeasible problem's final set (by ``sid``); from the
    violated rows alone (hint cleared, no stance sets) every problem gets the same status, slack
    and f (to 1e-12 N), in at least as many rounds."""
    robot, plan = froude_walk("solo12", "pace", 100)
    _, calls = _recorded(monkeypatch, robot, plan.q, plan.v, plan.a, plan.contact, mu=0.6)
    assert calls
    carried = 0
    for call in calls:
        again = [np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in call]
        again[14][:] = False  # hint
        again[15][:] = -1  # sid: no stance set memory
        again[16][:] = 0.0
        carried += int(np.sum(call[14]))
        wrench._compiled_rounds.elastic(*again)
        np.testing.assert_array_equal(again[19], call[19])
        ok = call[19]
        assert np.max(np.abs(again[16][ok] - call[16][ok]), initial=0.0) <= 1e-12
        assert np.max(np.abs(again[17][ok] - call[17][ok]), initial=0.0) <= 1e-12
        assert int(again[18][ok].sum()) >= int(call[18][ok].sum())
    assert carried > 0


@requires_compiled
def test_given_up_problems_go_to_quadprog(monkeypatch):
    """A problem the compiled solve gives up (here all of them: no rounds allowed; one round is
    enough for every problem of this walk, whose starts are their minimisers) is solved by
    quadprog's path: the same results as that path alone, ``closest_status`` "quadprog"."""
    robot, plan = froude_walk("solo12", "pace", 100)
    args = (robot, plan.q, plan.v, plan.a, plan.contact)
    monkeypatch.setattr(wrench, "_ELASTIC_INNER_ROUNDS", 0)
    fallback, calls = _recorded(monkeypatch, *args, mu=0.6)
    assert sum(int(np.sum(~c[19])) for c in calls) > 0
    monkeypatch.setattr(wrench, "COMPILED_ELASTIC", False)
    reference = solve_sequence(*args, mu=0.6)
    assert_same_walk_results(fallback, reference, WALK_TOL)
    given_up = [c[0] - int(np.sum(c[19])) for c in calls]
    infeasible = [s.info for s in fallback.solutions if s.info.get("qp_infeasible")]
    statuses = [info.get("closest_status") for info in infeasible]
    assert statuses.count("quadprog") >= sum(given_up) > 0


def _random_elastic(rng, J, m, nb, R):
    """J elastic problems, their rows violated at the start f0 (a point meeting the base rows):
    the arguments of ``_active_set.elastic`` (every row in the hint, so S = all rows) with some
    rows two-sided, some one-sided, two rows of problem 0 identical."""
    H, g, Bt, f0, beta = random_convex_parts(rng, J, m, nb)
    B = np.ascontiguousarray(Bt.transpose(0, 2, 1))  # (J, m, nb): the base rows as columns
    C = rng.standard_normal((J, R, m))
    cf = np.einsum("jrm,jm->jr", C, f0)
    u = cf + rng.uniform(-1.0, 2.0, (J, R))  # some violated at f0
    lo = np.where(rng.random((J, R)) < 0.4, u - rng.uniform(0.1, 1.0, (J, R)), -np.inf)
    u[rng.random((J, R)) < 0.15] = np.inf
    C[0, 1], u[0, 1], lo[0, 1] = C[0, 0], u[0, 0], lo[0, 0]
    bounded = np.where(np.isfinite(u), np.abs(u), 0.0) + np.where(np.isfinite(lo), np.abs(lo), 0.0)
    scale = 1.0 + bounded
    keep = np.ones((J, nb), dtype=bool)
    hint = np.ones((J, R), dtype=bool)
    sid = np.arange(J, dtype=np.int64)
    outs = [np.zeros((J, m)), np.zeros(J), np.zeros(J, dtype=np.int64), np.zeros(J, dtype=bool),
            np.zeros((J, R), dtype=bool)]  # fmt: skip
    return [J, m, nb, R, H, g, B, beta, C, u, lo, scale, f0, keep, hint, sid, *outs]


def _quadprog_elastic(H, g, B, beta, C, u, lo):
    """The elastic QP over every row, built and solved here by quadprog: (f, total slack)."""
    m, R = g.size, C.shape[0]
    n = m + R
    G = np.zeros((n, n))
    G[:m, :m] = 0.5e-6 * (H + H.T)
    G[m:, m:] = 2e-3 * np.eye(R)
    a = -np.concatenate([1e-6 * g, np.ones(R)])
    cols, b = [np.concatenate([B[:, i], np.zeros(R)]) for i in range(B.shape[1])], list(beta)
    for i in range(R):
        e = np.zeros(R)
        e[i] = 1.0
        if np.isfinite(u[i]):
            cols.append(np.concatenate([-C[i], e]))
            b.append(-u[i])
        if np.isfinite(lo[i]):
            cols.append(np.concatenate([C[i], e]))
            b.append(lo[i])
        cols.append(np.concatenate([np.zeros(m), e]))
        b.append(0.0)
    x = quadprog.solve_qp(G, a, np.array(cols).T, np.array(b), B.shape[1])[0]
    return x[:m], float(np.maximum(x[m:], 0.0).sum())


@requires_compiled
@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("m", "nb", "R"), [(9, 5, 27), (15, 5, 47), (6, 0, 10)])
def test_random_elastic_problems_against_quadprog(seed, m, nb, R):
    """Random problems, every row in the working set from the start: the compiled solve against
    quadprog on the whole elastic QP (built independently here), f to 1e-7 relative (quadprog's
    accuracy on these less well scaled problems) and the total slack to 1e-9 relative; a
    problem whose cost is not positive definite (H = 0) is given up, not solved. Problem 0 has
    two identical rows: where both bind at a kink their working rows are dependent, and the
    compiled solve may give it up (quadprog's path then decides: the walks' test counts that)
    but never returns another point."""
    from quadruped_dyn.solvers import _active_set

    rng = np.random.default_rng(seed)
    args = _random_elastic(rng, 6, m, nb, R)
    args[4][5] = 0.0  # not positive definite: given up
    _active_set.elastic(*args, 6, 1e-10, 1e-9, 8, 200, 1e-9)
    f, slack, iters, status = args[16:20]
    assert not status[5]
    assert np.all(status[1:5]), status
    assert np.all(iters[1:5] > 0)
    for j in np.flatnonzero(status):
        fq, sq = _quadprog_elastic(*(args[i][j] for i in range(4, 11)))
        assert np.max(np.abs(f[j] - fq)) <= 1e-7 * (1.0 + np.max(np.abs(fq)))
        assert abs(slack[j] - sq) <= 1e-9 * (1.0 + sq)


@requires_compiled
def test_compiled_elastic_rejects_wrong_buffers():
    """A buffer of the wrong size is a ValueError naming it, not a read past its end."""
    from quadruped_dyn.solvers import _active_set

    args = _random_elastic(np.random.default_rng(0), 2, 4, 2, 5)
    _active_set.elastic(*args, 2, 1e-10, 1e-9, 8, 60, 1e-9)
    bad = list(args)
    bad[8] = np.zeros((2, 4, 4))
    with pytest.raises(ValueError, match="C has"):
        _active_set.elastic(*bad, 2, 1e-10, 1e-9, 8, 60, 1e-9)
    bad = list(args)
    bad[20] = np.zeros((2, 4), dtype=bool)
    with pytest.raises(ValueError, match="work has"):
        _active_set.elastic(*bad, 2, 1e-10, 1e-9, 8, 60, 1e-9)

"""One Robot (and one solver) used from several threads gives each call its single-thread result.

The engine writes its Pinocchio algorithms' results into ``robot.data``; before it was per thread,
two threads interleaving their calls read each other's mass matrices and Jacobians (about 1 % of
solve_torques calls and 3 % of solve_sequence calls off by up to 2 N·m, silently). The switch
interval is lowered so that the threads interleave often: with the shared data these tests fail.

Tolerances: LagrangeSolver is pure NumPy, bitwise identical. ProxSuite's results depend on
where its inputs lie in memory at the 1e-13 level (Eigen's vectorised loops round differently
on differently aligned arrays; a lone second thread, with its own allocator arena, differs from
the main thread as much), so ProxSuite results are compared to 1e-12 relative, 1e-6 on the
diagnosis path (below): a wrong mass matrix or Jacobian moves the torques by 1e-3 N·m or more.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

import numpy as np
import pytest
from conftest import random_state, rel_err

from quadruped_dyn import ProxQPSolver, solve_sequence, solve_torques

N_THREADS = 4
STANCES = (("FR", "HL"), ("HR", "FL"), ("FR", "HR", "FL", "HL"), ("FR", "HR", "FL"))


@pytest.fixture(autouse=True)
def _frequent_switches():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    yield
    sys.setswitchinterval(old)


@pytest.fixture(scope="module")
def walks(collie2):
    from planners.wholebody import WalkSpec, plan_walk

    return [
        plan_walk(collie2, WalkSpec(gait=g, period=0.8, stride=0.1, samples_per_cycle=24, cycles=1))
        for g in ("trot", "pace")
    ]


def _threaded(jobs: list, run: Callable) -> list:
    """``run(job)`` for every job, job i on thread i mod N_THREADS, all threads at once."""
    out: list = [None] * len(jobs)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(k, len(jobs), N_THREADS):
                out[i] = run(jobs[i])
        except BaseException as exc:  # noqa: BLE001 - re-raised in the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(N_THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return out


@pytest.mark.parametrize(
    ("solver", "states", "tol", "n_calls"),
    [
        ("lagrange", "random", 0.0, 1000),
        ("proxsuite", "walk", 1e-12, 400),
        # random states are mostly infeasible: the elastic QP of the diagnosis decides them, an
        # iterative ProxSuite solve at eps_abs = 1e-10 on an ill-conditioned problem (weights
        # 2e-6 on u, 2e-3 on slacks): its allocation-dependent rounding reaches 1.4e-7
        # relative on one of these 150 states (sample 112) even in a lone second thread with
        # no other thread running, so 1e-6; a wrong mass matrix or Jacobian moves u by 1e-3+
        ("proxsuite", "random", 1e-6, 150),
    ],
)
def test_solve_torques_from_threads_equals_single_thread(
    collie2, walks, solver, states, tol, n_calls
):
    rng = np.random.default_rng(7)
    legs = np.array(collie2.legs)
    planned = [
        (plan.q[i], plan.v[i], plan.a[i], tuple(legs[plan.contact[i]]))
        for plan in walks
        for i in range(len(plan.t))
    ]
    jobs = []
    for i in range(n_calls):
        if states == "walk":
            jobs.append(planned[int(rng.integers(len(planned)))])
        else:
            q, v = random_state(collie2, rng)
            jobs.append((q, v, rng.normal(size=collie2.nv), STANCES[i % len(STANCES)]))

    def run(job):
        q, v, a, stance = job
        return solve_torques(collie2, q, v, a, stance=stance, solver=solver, mu=0.6)

    ref = [run(job) for job in jobs]
    got = _threaded(jobs, run)
    pairs = list(zip(ref, got, strict=True))
    if tol == 0.0:
        bad = [i for i, (r, g) in enumerate(pairs) if not np.array_equal(r.u, g.u)]
    else:
        bad = [i for i, (r, g) in enumerate(pairs) if rel_err(g.u, r.u) > tol]
    assert not bad, f"{len(bad)}/{n_calls} calls differ from their single-thread result"
    assert [r.status for r in ref] == [g.status for g in got]


def test_solve_sequence_from_threads_equals_single_thread(collie2, walks):
    rng = np.random.default_rng(3)
    jobs = []
    for _ in range(400):
        plan = walks[int(rng.integers(len(walks)))]
        start = int(rng.integers(0, len(plan.t) - 6))
        jobs.append((plan, slice(start, start + 6)))

    def run(job):
        plan, sl = job
        return solve_sequence(collie2, plan.q[sl], plan.v[sl], plan.a[sl], plan.contact[sl], mu=0.6)

    ref = [run(job) for job in jobs]
    got = _threaded(jobs, run)
    bad = [
        i
        for i, (r, g) in enumerate(zip(ref, got, strict=True))
        if rel_err(g.u_closest, r.u_closest) > 1e-12 or not np.array_equal(g.feasible, r.feasible)
    ]
    assert not bad, f"{len(bad)}/{len(jobs)} sequences differ from their single-thread result"


def test_shared_warm_started_solver_is_per_thread(collie2, walks):
    """Threads sharing one ProxQPSolver each get what a solver of their own gives.

    Each thread solves its own list of samples, in order, warm-started; the reference replays
    that list in one thread with a fresh solver.
    """
    legs = np.array(collie2.legs)
    samples = [
        (plan.q[i], plan.v[i], plan.a[i], tuple(legs[plan.contact[i]]))
        for plan in walks
        for i in range(len(plan.t))
    ]
    rng = np.random.default_rng(11)
    lists = [[samples[j] for j in rng.permutation(len(samples))[:40]] for _ in range(N_THREADS)]

    def solve_list(items, solver):
        return [
            solve_torques(collie2, q, v, a, stance=st, solver=solver, mu=0.6)
            for q, v, a, st in items
        ]

    ref = [solve_list(items, ProxQPSolver()) for items in lists]
    shared = ProxQPSolver()
    got = _threaded(lists, lambda items: solve_list(items, shared))
    for r_list, g_list in zip(ref, got, strict=True):
        for r, g in zip(r_list, g_list, strict=True):
            # a warm start changes the path, not the optimum: ProxSuite's tolerance (eps_abs =
            # 1e-10; its rounding moves the stopping test by an iteration now and then). Two
            # threads updating one workspace solved each other's problems (2 N·m off).
            assert rel_err(g.u, r.u) < 1e-9


def test_reset_and_pickle_of_a_warm_started_solver(collie2, walks):
    import pickle

    plan = walks[0]
    legs = np.array(collie2.legs)
    solver = ProxQPSolver()

    def solve(i, by=solver):
        st = tuple(legs[plan.contact[i]])
        return solve_torques(collie2, plan.q[i], plan.v[i], plan.a[i], stance=st, solver=by)

    cold = solve(0).iterations
    assert solve(0).iterations < cold  # warm: starts at the previous solution
    twin = pickle.loads(pickle.dumps(solver))  # workspaces are not pickled: the copy is cold
    assert twin.eps_abs == solver.eps_abs
    assert solve(0, twin).iterations == cold
    seen: list[int] = []
    worker = threading.Thread(target=lambda: seen.append(solve(0).iterations))
    worker.start()
    worker.join()
    assert seen == [cold]  # another thread starts cold
    solver.reset()
    assert solve(0).iterations == cold
    assert collie2.data is collie2.data  # one per thread, kept
    other: list = []
    t = threading.Thread(target=lambda: other.append(collie2.data))
    t.start()
    t.join()
    assert other[0] is not collie2.data

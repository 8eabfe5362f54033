"""The fast path on every robot of the registry, every gait, both objectives.

For each registered robot, one cycle of the planner's trot, pace and crawl (the robot's own
contact model: point feet on every robot but Collie-2, whose two-point-foot stances have base
rows of rank 5 < 6), solved by ``solve_sequence``'s fast path, must equal

* the reference per-sample path (``trajectory_mode=False``): the same feasibility flags and the
  same violated conditions, legs and joints, the amounts to the reference's elastic-QP accuracy
  (tests/test_qpsolvers_backend.py: ~5e-5 N·m, compared to 1e-4 relative), the torques of
  feasible samples to 1e-6 relative (the reference ProxSuite u-space QP at eps_abs 1e-10 is
  good to ~1e-7 N·m on Collie-2's walks, tests/test_fast_path.py; the exact comparison is the
  next one);
* an independent QP on the reference's u-space problem solved by quadprog (Goldfarb-Idnani,
  exact): the QP itself on feasible samples (1e-9 relative: both exact, the u-space rows are
  ill-conditioned, σ_min ~3e-4), and on infeasible samples the elastic QP of the diagnosis
  written out over (u, s) (1e-6 relative: its strong convexity is only ~2e-6, so round-off in
  its data moves its minimiser by ~1e-7 N·m).

Every sample must stay on the fast path (no sample rerouted to the reference path), point feet
and infeasible samples included.
"""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from conftest import assert_same_walk_results, froude_walk, rel_err

from quadruped_dyn import build_problem, compute_projection, compute_terms, solve_sequence
from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.registry import robot_names

AMOUNT_REL = 1e-4


def _plan(name, gait):
    return froude_walk(name, gait)


def _independent_rows(A, b):
    """eq. 3's rows reduced to their rank by SVD (as the lean benchmark pipeline does).

    Two point feet leave the base rows of rank 5 < 6; quadprog needs independent equality rows
    and calls a dependent pair inconsistent at any residual (2.8e-11 measured on ANYmal B's
    trot, within the planner's 1e-11 m g l balance). Cut: singular values below 1e-10 of the
    largest (the dependent one is at 1e-16, the smallest kept at 5e-2).
    """
    U, sv, Vt = np.linalg.svd(A, full_matrices=False)
    r = int(np.sum(sv > 1e-10 * sv[0]))
    return sv[:r, None] * Vt[:r], U[:, :r].T @ b


def _quadprog_u(prob):
    """The u-space QP (orthonormal eq. 3 rows) by quadprog, or None when it is infeasible."""
    form = prob.standard_form(orthonormal=True)
    k = form.P.shape[0]
    lim = np.isfinite(form.ub)
    Aeq, beq = _independent_rows(form.A, form.b)
    C = np.vstack([Aeq, -form.G, -np.eye(k)[lim], np.eye(k)[lim]])
    b = np.concatenate([beq, -form.h, -form.ub[lim], form.lb[lim]])
    try:
        return quadprog.solve_qp(form.P, -form.q, C.T, b, Aeq.shape[0])[0]
    except ValueError:
        return None


def _quadprog_elastic_u(prob):
    """The diagnosis's elastic QP over (u, s), by quadprog: the closest torques."""
    form = prob.standard_form(orthonormal=True)
    k = form.P.shape[0]
    lim = np.isfinite(form.ub)
    Gi = np.vstack([form.G, np.eye(k)[lim], -np.eye(k)[lim]])
    hi = np.concatenate([form.h, form.ub[lim], -form.lb[lim]])
    r = Gi.shape[0]
    P = np.zeros((k + r, k + r))
    P[:k, :k] = np.diag(2e-6 * prob.weights)
    P[k:, k:] = 2e-3 * np.eye(r)
    a = -np.concatenate([np.zeros(k), np.ones(r)])
    Aeq, beq = _independent_rows(form.A, form.b)
    A = np.hstack([Aeq, np.zeros((Aeq.shape[0], r))])
    C = np.vstack([A, np.hstack([-Gi, np.eye(r)]), np.hstack([np.zeros((r, k)), np.eye(r)])])
    b = np.concatenate([beq, -hi, np.zeros(r)])
    return quadprog.solve_qp(P, a, C.T, b, A.shape[0])[0][:k]


@pytest.mark.parametrize("mu", [0.6, 0.05])
@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("gait", ["trot", "pace", "crawl"])
@pytest.mark.parametrize("name", robot_names())
def test_fast_path_every_robot(name, gait, objective, mu):
    """μ = 0.6: mostly feasible samples (the crawls have infeasible ones at the ends of support
    phases); μ = 0.05: infeasible samples in every trot and pace."""
    robot, plan = _plan(name, gait)
    args = (robot, plan.q, plan.v, plan.a, plan.contact)
    fast = solve_sequence(*args, mu=mu, objective=objective)
    ref = solve_sequence(*args, mu=mu, objective=objective, trajectory_mode=False)
    assert all(s.info.get("path") == "trajectory" for s in fast.solutions), [
        s.info for s in fast.solutions if s.info.get("path") != "trajectory"
    ]
    legs = np.array(robot.legs)
    settings = ContactSettings(mu=mu)
    probs = []
    for i in range(len(plan.t)):
        terms = compute_terms(robot, plan.q[i], plan.v[i], stance=tuple(legs[plan.contact[i]]))
        probs.append(
            build_problem(
                robot, compute_projection(terms), plan.a[i], settings=settings, objective=objective
            )
        )
    # The reference path's diagnosis is ProxSuite's elastic QP (iterative, ill-conditioned):
    # on a marginal sample (least total violation ~1e-16 by quadprog, exactly) its slack can land
    # on either side of tol from run to run (solo12 trot at mu = 0.05, sample 3). Where the two
    # paths disagree, the exact elastic QP decides, and it must side with the fast path.
    for i in np.flatnonzero(fast.feasible != ref.feasible):
        form = probs[i].standard_form(orthonormal=True)
        slack = np.sum(np.maximum(form.G @ _quadprog_elastic_u(probs[i]) - form.h, 0.0))
        assert slack < 1e-3 * settings.tol, (i, slack)
        assert fast.feasible[i] == (_quadprog_u(probs[i]) is not None), i
    same = fast.feasible == ref.feasible
    if mu > 0.5:
        assert fast.feasible.any()
    elif gait != "crawl":  # the slow crawl needs little friction: feasible at μ = 0.05 on Go1
        assert not fast.feasible.all()
    kept = [i for i in range(len(plan.t)) if same[i]]
    for a, b in ((fast.solutions[i], ref.solutions[i]) for i in kept):
        assert [(v.condition, v.leg, v.joint) for v in a.violations] == [
            (v.condition, v.leg, v.joint) for v in b.violations
        ]
        for va, vb in zip(a.violations, b.violations, strict=True):
            assert va.value == pytest.approx(vb.value, rel=AMOUNT_REL, abs=1e-5)
    ok = fast.feasible & same
    if ok.any():
        assert rel_err(fast.u[ok], ref.u[ok]) < 1e-6
    for i, prob in enumerate(probs):
        x = _quadprog_u(prob)
        if fast.feasible[i]:
            assert x is not None
            assert rel_err(fast.u[i], x) < 1e-9
        else:
            assert fast.solutions[i].info.get("qp_infeasible")
            assert rel_err(fast.u_closest[i], _quadprog_elastic_u(prob)) < 1e-6


@pytest.mark.parametrize("mu", [0.6, 0.05])
@pytest.mark.parametrize("gait", ["trot", "pace", "crawl"])
@pytest.mark.parametrize("name", robot_names())
def test_early_exits_change_no_result(name, gait, mu, monkeypatch):
    """The batched active set's cycle exit and the elastic QP's starting working set (the
    active set's last rows and the one carried from the stance set's previous infeasible
    sample; quadruped_dyn.solvers.wrench) against the same path without them (the elastic QP
    started from the violated rows alone), every robot and gait: the same feasibility and
    violations, torques and wrenches (infeasible samples' closest ones included) to 1e-9 N·m /
    N. Where the path without them ran a problem out of its rounds, the cycle exit must have
    spared rounds; where two or more samples of one stance set are infeasible, a starting
    working set must have been given. The elastic QPs by quadprog's path, whose starts these
    are (the compiled elastic solve's: tests/test_elastic_kernel.py)."""
    from quadruped_dyn.solvers import wrench

    monkeypatch.setattr(wrench, "COMPILED_ELASTIC", False)
    robot, plan = _plan(name, gait)
    args = (robot, plan.q, plan.v, plan.a, plan.contact)
    rounds = {"total": 0, "exhausted": 0}
    carried = [0]
    active_set, elastic = wrench._active_set_batch, wrench._elastic_qp

    def counting_active_set(*a, **kw):
        x, done, r = active_set(*a, **kw)
        rounds["total"] += int(r.sum())
        rounds["exhausted"] += int(np.sum(~done & (r >= kw["max_rounds"])))
        return x, done, r

    def recording_elastic(*a):
        carried[0] += int(np.any(a[-1]))
        return elastic(*a)

    monkeypatch.setattr(wrench, "_active_set_batch", counting_active_set)
    monkeypatch.setattr(wrench, "_elastic_qp", recording_elastic)
    fast = solve_sequence(*args, mu=mu)
    fast_rounds = rounds["total"]
    rounds.update(total=0, exhausted=0)

    def cold_elastic(*a):
        return elastic(*a[:-1], np.zeros_like(a[-1]))

    monkeypatch.setattr(wrench, "_DETECT_CYCLES", False)
    monkeypatch.setattr(wrench, "_elastic_qp", cold_elastic)
    cold = solve_sequence(*args, mu=mu)
    # every sample, the infeasible ones' elastic (closest) torques included
    assert_same_walk_results(fast, cold, 1e-9)
    if rounds["exhausted"]:
        assert fast_rounds < rounds["total"], (fast_rounds, rounds)
    infeasible_stances = [tuple(c) for c in plan.contact[~fast.feasible].tolist()]
    if any(infeasible_stances.count(st) >= 2 for st in infeasible_stances):
        assert carried[0] > 0

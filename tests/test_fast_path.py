"""Trajectory mode (solve_sequence's fast path) against the reference per-sample path.

The reference path is the straightforward computation: compute_terms -> compute_projection
(P, Q, E_p of eq. 37-40) -> build_problem (eq. 3 over u) -> the solver's ``solve``. The fast path
solves the same problem in wrench coordinates (quadruped_dyn.solvers.wrench). Closed forms agree
to round-off (1e-8 relative is tight). QP comparisons use the reference ProxSuite at
eps_abs = 1e-12: at the default 1e-10 the u-space QP itself is only good to ~1e-6 N·m on these
trot samples (checked against quadprog), while the wrench-space QP is good to ~1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from conftest import bent_stance_pose, random_state, rel_err

from quadruped_dyn import (
    LagrangeSolver,
    ProxQPSolver,
    SingularConfiguration,
    build_problem,
    compute_projection,
    compute_terms,
    solve_sequence,
)
from quadruped_dyn.dynamics import compute_trajectory_terms


@pytest.fixture(scope="module")
def plans(collie2):
    from planners.wholebody import WalkSpec, plan_walk

    return {
        gait: plan_walk(
            collie2, WalkSpec(gait=gait, period=0.8, stride=0.1, samples_per_cycle=24, cycles=1)
        )
        for gait in ("trot", "pace", "crawl")
    }


def _args(robot, plan):
    return (robot, plan.q, plan.v, plan.a, plan.contact)


def _same_violations(a, b):
    key = [(v.condition, v.leg, v.joint) for v in a.violations]
    return key == [(v.condition, v.leg, v.joint) for v in b.violations]


def test_trajectory_terms_match_compute_terms(collie2, plans):
    plan = plans["trot"]
    tt = compute_trajectory_terms(collie2, plan.q, plan.v, plan.a, plan.contact)
    legs = np.array(collie2.legs)
    for i in range(0, len(plan.t), 5):
        terms = compute_terms(collie2, plan.q[i], plan.v[i], stance=tuple(legs[plan.contact[i]]))
        assert rel_err(tt.tau[i], terms.A @ plan.a[i] - terms.g) < 1e-12
        rows = [collie2.leg_index(leg) for leg in terms.stance]
        E = tt.J[i][rows][:, [0, 1, 2, 3, 4]].reshape(terms.m, -1)
        np.testing.assert_array_equal(E, terms.E)
        acc = tt.acc[i][rows][:, [0, 1, 2, 3, 4]].reshape(-1)
        assert rel_err(acc - E @ plan.a[i], terms.h) < 1e-12
        # a planned walk keeps the stance feet still: E ẍ + h = 0 to round-off
        assert np.max(np.abs(acc)) < 1e-12


@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("gait", ["trot", "pace", "crawl"])
def test_lagrange_fast_equals_reference(collie2, plans, gait, objective):
    args = _args(collie2, plans[gait])
    fast = solve_sequence(*args, solver="lagrange", objective=objective)
    ref = solve_sequence(*args, solver="lagrange", objective=objective, trajectory_mode=False)
    assert all(s.info.get("path") == "trajectory" for s in fast.solutions)
    assert rel_err(fast.u_closest, ref.u_closest) < 1e-8
    assert rel_err(fast.wrench_closest, ref.wrench_closest) < 1e-8
    np.testing.assert_array_equal(fast.feasible, ref.feasible)
    for a, b in zip(fast.solutions, ref.solutions, strict=True):
        assert _same_violations(a, b)
        assert a.stance == b.stance
        assert a.eom_residual < 1e-8 * max(1.0, np.max(np.abs(a.u)))


@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("gait", ["trot", "pace", "crawl"])
def test_qp_fast_equals_reference(collie2, plans, gait, objective):
    args = _args(collie2, plans[gait])
    fast = solve_sequence(*args, objective=objective, mu=0.6)
    ref = solve_sequence(*args, objective=objective, mu=0.6, trajectory_mode=False)
    # feasibility and the diagnosis: the reference path with the default solver settings
    np.testing.assert_array_equal(fast.feasible, ref.feasible)
    for a, b in zip(fast.solutions, ref.solutions, strict=True):
        assert _same_violations(a, b)
    # values: the reference QP at eps_abs 1e-12 (it stops unconverged on a few samples at that
    # tolerance and then reports them infeasible; those are left out, at most 20 %)
    tight = solve_sequence(
        *args,
        objective=objective,
        mu=0.6,
        solver=ProxQPSolver(eps_abs=1e-12),
        trajectory_mode=False,
    )
    ok = fast.feasible & tight.feasible
    assert ok.sum() >= 0.8 * fast.feasible.sum() and ok.sum() > 0
    assert rel_err(fast.u[ok], tight.u[ok]) < 1e-8
    assert rel_err(fast.wrench[ok], tight.wrench[ok]) < 1e-8
    # the QP was really exercised: some samples have active inequalities
    assert any(s.iterations > 0 for s in fast.solutions)


@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("gait", ["trot", "crawl"])
def test_qp_fast_equals_quadprog(collie2, plans, gait, objective):
    """An independent active-set solver (Goldfarb-Idnani) on the reference u-space problem.

    Both are exact active-set solutions, so the agreement is round-off (1e-10 relative).
    """
    plan = plans[gait]
    fast = solve_sequence(*_args(collie2, plan), mu=0.6, objective=objective)
    legs = np.array(collie2.legs)
    compared = 0
    for i in range(0, len(plan.t), 2):
        terms = compute_terms(collie2, plan.q[i], plan.v[i], stance=tuple(legs[plan.contact[i]]))
        p = build_problem(collie2, compute_projection(terms), plan.a[i], objective=objective)
        x = qpsolvers.solve_qp(
            np.diag(2 * p.weights),
            np.zeros(collie2.k),
            p.G,
            p.c,
            p.A_eq,
            p.b_eq,
            p.lb,
            p.ub,
            solver="quadprog",
        )
        if x is None:
            assert not fast.feasible[i]
            continue
        assert fast.feasible[i]
        assert rel_err(fast.u[i], x) < 1e-10
        compared += 1
    assert compared >= len(plan.t) // 4


def test_proxsuite_branch_equals_active_set(collie2, plans, monkeypatch):
    """With the batched active set switched off, ProxSuite solves every active sample."""
    import quadruped_dyn.solvers.wrench as wrench

    args = _args(collie2, plans["trot"])
    fast = solve_sequence(*args, mu=0.6)
    assert any(s.info.get("status") == "active_set" for s in fast.solutions)
    monkeypatch.setattr(wrench, "ACTIVE_SET_ROUNDS", 0)
    prox = solve_sequence(*args, mu=0.6)
    assert not any(s.info.get("status") == "active_set" for s in prox.solutions)
    assert any(s.info.get("status") == "PROXQP_SOLVED" for s in prox.solutions)
    np.testing.assert_array_equal(fast.feasible, prox.feasible)
    assert rel_err(fast.u, prox.u) < 1e-8


def test_inconsistent_acceleration_is_rerouted(collie2):
    """ẍ violating E ẍ + h = 0 is outside the wrench formulation: the reference path solves it."""
    rng = np.random.default_rng(7)
    q = np.array([bent_stance_pose(collie2, bend=0.5)] * 3)
    v = np.zeros((3, collie2.nv))
    a = rng.normal(scale=0.1, size=(3, collie2.nv))
    contact = np.ones((3, 4), dtype=bool)
    fast = solve_sequence(collie2, q, v, a, contact, solver="lagrange")
    ref = solve_sequence(collie2, q, v, a, contact, solver="lagrange", trajectory_mode=False)
    assert all(s.info.get("path") != "trajectory" for s in fast.solutions)
    assert rel_err(fast.u_closest, ref.u_closest) < 1e-12


def test_singular_stance_raises(collie2):
    q = np.array([collie2.neutral()] * 2)
    z = np.zeros((2, collie2.nv))
    with pytest.raises(SingularConfiguration):
        solve_sequence(collie2, q, z, z, np.ones((2, 4), dtype=bool))


def test_solo12_free_flyer_point_contacts(solo12):
    """Another robot, base and contact model: random states, consistent accelerations."""
    rng = np.random.default_rng(11)
    stances = [("FR", "HL"), ("FR", "HR", "FL"), ("FR", "HR", "FL", "HL")]
    qs, vs, accs, cs = [], [], [], []
    for j in range(12):
        stance = stances[j % 3]
        q, v = random_state(solo12, rng)
        proj = compute_projection(compute_terms(solo12, q, v, stance=stance))
        qs.append(q)
        vs.append(v)
        accs.append(proj.accelerations(rng.normal(scale=0.3, size=solo12.k)))
        cs.append([leg in stance for leg in solo12.legs])
    args = (solo12, np.array(qs), np.array(vs), np.array(accs), np.array(cs))
    for solver in (LagrangeSolver(), ProxQPSolver(eps_abs=1e-12)):
        fast = solve_sequence(*args, solver=solver, mu=0.8)
        ref = solve_sequence(*args, solver=solver, mu=0.8, trajectory_mode=False)
        both = fast.feasible & ref.feasible
        np.testing.assert_array_equal(fast.feasible, ref.feasible)
        assert rel_err(fast.u_closest[both], ref.u_closest[both]) < 1e-8
        if solver.name == "lagrange":
            assert rel_err(fast.u_closest, ref.u_closest) < 1e-8


@pytest.mark.parametrize("solver", ["lagrange", "proxsuite"])
def test_point_foot_trot_equals_reference(solver):
    """Two point feet: the base rows Ebᵀ f = τ_b are rank deficient (nothing acts about the line
    through the feet). The fast path once returned a non-optimal wrench there (Σu² 2.4x the
    optimum); such samples must give the reference path's torques."""
    import math

    from planners.wholebody import WalkSpec, leg_length, plan_walk
    from quadruped_dyn import get_robot

    robot = get_robot("solo12")
    sc = leg_length(robot) / 0.3
    plan = plan_walk(
        robot,
        WalkSpec(
            gait="trot",
            period=0.8 * math.sqrt(sc),
            stride=0.1 * sc,
            swing_height=0.03 * sc,
            samples_per_cycle=16,
            cycles=1,
        ),
    )
    fast = solve_sequence(*_args(robot, plan), solver=solver)
    ref = solve_sequence(*_args(robot, plan), solver=solver, trajectory_mode=False)
    assert fast.all_feasible and ref.all_feasible
    assert rel_err(fast.u, ref.u) < 1e-8


def test_labelled_views_of_a_sequence(collie2, plans):
    plan = plans["trot"]
    seq = solve_sequence(*_args(collie2, plan), mu=0.15)  # low μ: some samples infeasible
    N = len(plan.t)
    assert seq.actuated_joints is collie2.actuated_joints and seq.legs is collie2.legs
    assert all(s.actuated_joints is collie2.actuated_joints for s in seq.solutions)
    assert 0 < seq.feasible.sum() < N
    for closest, u, w in ((False, seq.u, seq.wrench), (True, seq.u_closest, seq.wrench_closest)):
        by_joint = seq.torques_by_joint(closest=closest)
        assert list(by_joint) == list(collie2.actuated_joints)
        for i, name in enumerate(collie2.actuated_joints):
            assert by_joint[name].shape == (N,)
            np.testing.assert_array_equal(by_joint[name], u[:, i])
        by_leg = seq.wrench_by_leg(closest=closest)
        for j, leg in enumerate(collie2.legs):
            for c, name in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
                np.testing.assert_array_equal(by_leg[leg][name], w[:, j, c])
    # per sample, the sequence's labelled views are the sample solutions' ones
    by_joint = seq.torques_by_joint(closest=True)
    for k in range(0, N, 5):
        for name, value in seq.solutions[k].torques_by_joint().items():
            assert by_joint[name][k] == value
    # NaN on the infeasible samples of the valid views; copies, not views of the arrays
    assert np.all(np.isnan(seq.torques_by_joint()["FR_hip_pitch"][~seq.feasible]))
    seq.torques_by_joint()["FR_hip_pitch"][:] = 1e9
    assert np.all(seq.u[:, 1][seq.feasible] != 1e9)
    sample, worst = seq.worst_violation()
    assert worst.value == max(v.value for s in seq.solutions for v in s.violations)
    text = repr(seq)
    assert text.startswith(f"SequenceSolution(N={N} samples, {int(seq.feasible.sum())} feasible")
    assert f"worst violation: {worst} {worst.unit} at sample {sample})" in text


def _reference_contact_violations(legs, wrench, stance, settings, sole, moments):
    """The per-sample checks written out one leg at a time (the former ``contact_violations``)."""
    out = []
    for leg in stance:
        w = wrench[list(legs).index(leg)]
        fz = w[2]
        if settings.fz_min - fz > settings.tol:
            out.append(("unilateral", leg, float(settings.fz_min - fz)))
        N = settings.friction_facets  # the pyramid the QP enforces, facet by facet
        slip = max(
            float(np.cos(2 * np.pi * k / N) * w[0] + np.sin(2 * np.pi * k / N) * w[1])
            - settings.mu * np.cos(np.pi / N) * max(fz, 0.0)
            for k in range(N)
        )
        if slip > settings.tol:
            out.append(("friction", leg, slip))
        if moments and sole is not None:
            ey = float(abs(w[3]) - sole[1] * max(fz, 0.0))
            ex = float(abs(w[4]) - sole[0] * max(fz, 0.0))
            if ey > settings.tol:
                out.append(("cop_y", leg, ey))
            if ex > settings.tol:
                out.append(("cop_x", leg, ex))
    return out


@pytest.mark.parametrize("moments", [False, True])
def test_contact_violations_per_sample_equal_batched(collie2, moments):
    # contact_violations (one sample, reporting) and the fast solver's batched _violations share
    # contact_excess; both must equal the one-leg-at-a-time reference exactly on random wrenches
    from quadruped_dyn.contact import ContactSettings, contact_violations
    from quadruped_dyn.solvers.wrench import _violations

    rng = np.random.default_rng(20261215)
    settings = ContactSettings(mu=0.6, fz_min=1.0, torque_limits=False)
    sole = (0.02, 0.015)
    components = (0, 1, 2, 3, 4) if moments else (0, 1, 2)
    legs = collie2.legs
    for _ in range(20):
        stance_idx = tuple(sorted(rng.choice(len(legs), size=rng.integers(1, 5), replace=False)))
        stance = tuple(legs[i] for i in stance_idx)
        wrench = rng.normal(scale=[5.0, 5.0, 20.0, 0.5, 0.5, 0.5], size=(16, len(legs), 6))
        u = np.zeros((16, len(collie2.torque_limits)))
        batched, flagged = _violations(collie2, stance_idx, wrench, u, settings, sole, moments)
        for s in range(16):
            ref = _reference_contact_violations(legs, wrench[s], stance, settings, sole, moments)
            one = contact_violations(legs, wrench[s], stance, settings, sole, components)
            assert [(v.condition, v.leg, v.value) for v in one] == ref
            assert [(v.condition, v.leg, v.value) for v in batched[s]] == ref
            assert flagged[s] == bool(ref)


def test_a_force_inside_the_cone_but_outside_the_pyramid_is_a_violation():
    """The QP enforces the pyramid: a wrench is 'solved' only within those rows, not the cone."""
    from quadruped_dyn.contact import ContactSettings, contact_violations

    settings = ContactSettings(mu=0.6)
    fz = 10.0
    ft = 0.95 * settings.mu * fz  # inside the exact cone (|f_t| < mu fz) ...
    w = np.array([[ft, 0.0, fz, 0.0, 0.0, 0.0]])  # ... along a pyramid corner direction (k = 0)
    viol = contact_violations(("FR",), w, ("FR",), settings, None, (0, 1, 2))
    bound = settings.mu * np.cos(np.pi / 4) * fz
    assert [(v.condition, v.leg) for v in viol] == [("friction", "FR")]
    assert viol[0].value == pytest.approx(ft - bound, rel=1e-12)


def test_sequence_arrays_and_per_sample_views(collie2, plans):
    """The solution is stacked arrays; the per-sample TorqueSolution views are built from them
    on demand, kept, and equal to the reference path's objects where both paths agree."""
    plan = plans["crawl"]
    seq = solve_sequence(*_args(collie2, plan), mu=0.15)  # feasible and infeasible samples
    ref = solve_sequence(*_args(collie2, plan), mu=0.15, trajectory_mode=False)
    N = len(plan.t)
    assert 0 < seq.feasible.sum() < N
    assert seq.objective.shape == seq.eom_residual.shape == seq.iterations.shape == (N,)
    assert len(seq.violations) == len(seq.stance) == len(seq.f) == len(seq.info) == N
    views = seq.solutions
    assert len(views) == N and seq.solutions is views
    assert views[3] is views[3] and views[-1] is views[N - 1]
    assert [s.stance for s in views[2:5]] == list(seq.stance[2:5])
    with pytest.raises(IndexError):
        views[N]
    weights = np.ones(collie2.k)
    for i, (s, r) in enumerate(zip(views, ref.solutions, strict=True)):
        assert np.shares_memory(s.u, seq.u_closest) and np.array_equal(s.u, seq.u_closest[i])
        assert s.feasible == bool(seq.feasible[i]) == (not seq.violations[i])
        assert s.violations is seq.violations[i] and s.solver == r.solver == "proxsuite"
        assert s.objective == pytest.approx(float(s.u @ (weights * s.u)), rel=1e-12)
        assert s.stance == r.stance and s.f.shape == r.f.shape
        assert _same_violations(s, r)
    # failures() and worst_violation() read the arrays: the same as from the views
    assert [f["sample"] for f in seq.failures()] == np.flatnonzero(~seq.feasible).tolist()
    worst = max(
        ((i, v) for i, s in enumerate(views) for v in s.violations), key=lambda t: t[1].value
    )
    assert seq.worst_violation() == worst

"""qpsolvers backends (``solver="qpsolvers:NAME"``) against the default ProxSuite solver.

Samples: Collie-2 (paper base, sole contacts) and Solo-12 (free flyer, point feet) trots and a
crawl, at friction coefficients low enough that the feasible samples have active contact
inequalities and some samples are infeasible, plus static stances (active friction and torque
limits), the paper's sec. 3.2 two-leg stances (infeasible centre of pressure) and a point-foot
motion that eq. (3) cannot realise.

References and tolerances (relative to ``max(1, max |u|)``):

* The default ``solve_sequence`` (trajectory mode): its QP torques agree with quadprog on the
  u-space problem to 1e-10 on Collie-2 (tests/test_fast_path.py) and to 1e-9 on every robot of
  the registry, Solo-12's two-point-foot samples (rank-deficient base rows) included
  (tests/test_fast_path_robots.py).
* quadprog (Goldfarb-Idnani) is an exact active-set method: 1e-9 (observed <= 5e-13 on
  Collie-2, <= 8e-11 on Solo-12).
* OSQP is a first-order method (ADMM); at ``eps_abs = eps_rel = 1e-9`` with solution polishing
  (re-solving the KKT system of the active set it found) it is as exact as quadprog when the
  polish succeeds, which it did on every sample here. 1e-8 is asserted, ten times its
  tolerance (observed: the same as quadprog).
* The per-sample ProxSuite path (``solve_torques``) is good to ~3e-7 N·m only on the walks (its
  eq. (3) rows are ill-conditioned, see ``TorqueProblem.standard_form``); on the static stances
  compared with it here it is good to 1e-7 like in tests/test_solvers.py.
* Infeasible samples: the same status and the same violated conditions, legs and joints,
  exactly. The amounts and the diagnosis torques come from the same elastic QP
  (quadruped_dyn.solvers.diagnosis), solved by ProxSuite at eps_abs = 1e-10 for every backend;
  that QP's strong convexity is only ~2e-6 (its 1e-6 uᵀWu term), so ProxSuite pins its torques
  down to ~5e-5 N·m (3e-5 to 5e-5 against quadprog's exact solution of it on Collie-2 walks) and
  the digits below that change from run to run (ProxSuite is not bitwise repeatable: the same
  elastic QP took 99, 106 and 119 iterations in three processes). They are compared to 1e-4
  relative (observed <= 2.6e-5); most samples agree to 1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import bent_stance_pose, kkt_solve, random_state, rel_err

from quadruped_dyn import (
    ContactSettings,
    InvalidInput,
    LagrangeSolver,
    build_problem,
    compute_projection,
    compute_terms,
    get_robot,
    solve_sequence,
    solve_torques,
)
from quadruped_dyn.contact import friction_margin
from quadruped_dyn.solvers import make_solver

BACKENDS = ["quadprog", "osqp"]
TOL = {"quadprog": 1e-9, "osqp": 1e-8}
#: The elastic QP's torques (and so the violation amounts) are good to ~5e-5 N·m (module doc).
ELASTIC_TOL = 1e-4
AMOUNT_REL = 1e-4


@pytest.fixture(scope="module")
def walks(collie2):
    """(robot, q, v, a, contact, mu) of walks with active inequalities and infeasible samples."""
    from planners.wholebody import WalkSpec, leg_length, plan_walk

    solo = get_robot("solo12")
    s = leg_length(solo) / 0.3  # Collie-2's walk at the same Froude number
    out = {}
    for name, robot, spec, mu in [
        ("collie2-trot", collie2, WalkSpec(gait="trot", period=0.8, stride=0.1), 0.1),
        ("collie2-crawl", collie2, WalkSpec(gait="crawl", period=0.8, stride=0.1), 0.1),
        (
            "solo12-trot",
            solo,
            WalkSpec(gait="trot", period=0.8 * s**0.5, stride=0.1 * s, swing_height=0.03 * s),
            0.1,
        ),
    ]:
        spec = type(spec)(**{**spec.__dict__, "samples_per_cycle": 24, "cycles": 1})
        plan = plan_walk(robot, spec)
        out[name] = (robot, plan.q, plan.v, plan.a, plan.contact, mu)
    return out


_DEFAULT: dict = {}


def _default(walks, name, objective):
    """The default solver's sequence (cached: it is the reference of several tests)."""
    key = (name, objective)
    if key not in _DEFAULT:
        *args, mu = walks[name]
        _DEFAULT[key] = solve_sequence(*args, mu=mu, objective=objective)
    return _DEFAULT[key]


def _elastic(sol) -> bool:
    """Whether the torques are the elastic QP's (the diagnosis), not a QP solution."""
    return bool(sol.info.get("qp_infeasible") or sol.info.get("fallback"))


def _keys(sol):
    return [(v.condition, v.leg, v.joint) for v in sol.violations]


def _assert_same_diagnosis(sol, ref):
    assert sol.status == ref.status
    assert _keys(sol) == _keys(ref), (sol.violations, ref.violations)
    for a, b in zip(sol.violations, ref.violations, strict=True):
        assert a.value == pytest.approx(b.value, rel=AMOUNT_REL, abs=1e-5)


def _active_rows(robot, q, v, a, stance, u, mu, objective):
    """Number of contact rows and torque limits active at u (within 1e-7)."""
    terms = compute_terms(robot, q, v, stance=stance)
    prob = build_problem(
        robot, compute_projection(terms), a, settings=ContactSettings(mu=mu), objective=objective
    )
    form = prob.standard_form()
    tol = 1e-7 * (1.0 + np.abs(form.h))
    return int(np.sum(form.G @ u >= form.h - tol) + np.sum(np.abs(u) >= form.ub - 1e-7))


@pytest.mark.parametrize("trajectory_mode", [False, True])
@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("walk", ["collie2-trot", "collie2-crawl", "solo12-trot"])
def test_sequence_equals_default(walks, walk, backend, objective, trajectory_mode):
    *args, mu = walks[walk]
    ref = _default(walks, walk, objective)
    sol = solve_sequence(
        *args,
        mu=mu,
        objective=objective,
        solver=f"qpsolvers:{backend}",
        trajectory_mode=trajectory_mode,
    )
    assert all(s.solver == f"qpsolvers:{backend}" for s in sol.solutions)
    if not trajectory_mode:  # every sample was solved by the backend (or its diagnosis)
        assert all(s.info.get("backend") == backend for s in sol.solutions)
    # the walks exercise both branches: infeasible samples, and active inequalities
    assert 0 < ref.feasible.sum() < len(ref.feasible)
    np.testing.assert_array_equal(sol.feasible, ref.feasible)
    for a, b in zip(sol.solutions, ref.solutions, strict=True):
        _assert_same_diagnosis(a, b)
    # samples both QPs solved, and those whose torques are, for either, the shared elastic QP's
    # (infeasible; or feasible within the exact cone but not within the inscribed pyramid; or
    # ProxSuite failed on a feasible QP twice, e.g. Solo-12 samples 6 and 18 at μ = 0.1, where
    # the elastic torques then equal quadprog's to 1e-13)
    pairs = zip(sol.solutions, ref.solutions, strict=True)
    elastic = np.array([_elastic(a) or _elastic(b) for a, b in pairs])
    ok = ref.feasible & ~elastic
    assert ok.sum() >= len(ok) // 3
    assert rel_err(sol.u[ok], ref.u[ok]) < TOL[backend]
    assert rel_err(sol.wrench[ok], ref.wrench[ok]) < TOL[backend]
    assert rel_err(sol.u_closest[elastic], ref.u_closest[elastic]) < ELASTIC_TOL
    robot, q, v, a, contact = args
    legs = np.array(robot.legs)
    feasible = np.flatnonzero(ok)
    active = [
        _active_rows(robot, q[i], v[i], a[i], tuple(legs[contact[i]]), ref.u[i], mu, objective)
        for i in feasible[:: max(1, len(feasible) // 6)]
    ]
    assert sum(n > 0 for n in active) >= 2, active


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_path_workspace_is_the_backend(walks, backend, monkeypatch):
    """With the batched active set off, the backend solves the fast path's wrench-space QPs."""
    import quadruped_dyn.solvers.wrench as wrench

    *args, mu = walks["collie2-crawl"]
    ref = _default(walks, "collie2-crawl", "torque")
    monkeypatch.setattr(wrench, "ACTIVE_SET_ROUNDS", 0)
    sol = solve_sequence(*args, mu=mu, solver=f"qpsolvers:{backend}")
    by_backend = [s for s in sol.solutions if s.info.get("path") == "trajectory"]
    assert sum(s.info.get("backend") == backend for s in by_backend) >= 4
    np.testing.assert_array_equal(sol.feasible, ref.feasible)
    assert rel_err(sol.u[ref.feasible], ref.u[ref.feasible]) < TOL[backend]


def _static_sample(robot, stance, rng):
    q = bent_stance_pose(robot, bend=0.5)
    v = np.zeros(robot.nv)
    terms = compute_terms(robot, q, v, stance=stance)
    proj = compute_projection(terms)
    u0 = np.linalg.lstsq(proj.QC, proj.rhs(np.zeros(robot.nv)), rcond=None)[0]
    return q, v, proj.accelerations(u0 + rng.normal(scale=0.05, size=robot.k)), terms


@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_torques_with_active_constraints(collie2, backend, objective):
    """Tight μ and torque limits on static stances: ProxSuite, quadprog and OSQP agree."""
    rng = np.random.default_rng(3)
    active_seen = 0
    for mu in (0.3, 0.12):
        for stance in [("FR", "HR", "FL", "HL"), ("FR", "HR", "HL")]:
            q, v, a, terms = _static_sample(collie2, stance, rng)
            kw = {"stance": stance, "mu": mu, "objective": objective}
            ref = solve_torques(collie2, q, v, a, **kw)
            sol = solve_torques(collie2, q, v, a, solver=f"qpsolvers:{backend}", **kw)
            _assert_same_diagnosis(sol, ref)
            if not ref.feasible:
                continue
            assert rel_err(sol.u, ref.u) < 1e-7  # ProxSuite's u-space accuracy (docstring)
            other = solve_torques(collie2, q, v, a, solver="qpsolvers:quadprog", **kw)
            assert rel_err(sol.u, other.u) < TOL[backend]
            active_seen += _active_rows(collie2, q, v, a, stance, sol.u, mu, objective) > 0
            # the full equations of motion with the floor's wrench, and the conditions
            a_kkt, f_kkt = kkt_solve(terms, sol.u)
            assert rel_err(a_kkt, a) < 1e-7 and rel_err(sol.f, f_kkt) < 1e-7
            w = sol.wrench[[collie2.leg_index(leg) for leg in stance]]
            assert np.all(friction_margin(w, mu) >= -1e-8) and np.all(w[:, 2] >= -1e-8)
            assert np.all(np.abs(sol.u) <= collie2.torque_limits + 1e-8)
    assert active_seen >= 2


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_torques_point_feet(solo12, backend):
    """Solo-12 random states and stances (point feet, free flyer), μ = 0.3."""
    rng = np.random.default_rng(11)
    for j, stance in enumerate([("FR", "HL"), ("FR", "HR", "FL"), ("FR", "HR", "FL", "HL")] * 2):
        q, v = random_state(solo12, rng)
        proj = compute_projection(compute_terms(solo12, q, v, stance=stance))
        a = proj.accelerations(rng.normal(scale=0.3, size=solo12.k))
        objective = ("torque", "joule")[j % 2]
        kw = {"stance": stance, "mu": 0.3, "objective": objective}
        ref = solve_torques(solo12, q, v, a, solver=make_solver("proxsuite", eps_abs=1e-12), **kw)
        sol = solve_torques(solo12, q, v, a, solver=f"qpsolvers:{backend}", **kw)
        _assert_same_diagnosis(sol, ref)
        assert _elastic(sol) == _elastic(ref)
        assert rel_err(sol.u, ref.u) < (ELASTIC_TOL if _elastic(ref) else 1e-8)


@pytest.mark.parametrize("backend", BACKENDS)
def test_infeasible_samples_same_diagnosis(collie2, solo12, backend):
    """Sec. 3.2 two-leg stances held still (centre of pressure), and a point-foot motion that
    eq. (3) cannot realise (a rotation about the line of the two feet)."""
    q = bent_stance_pose(collie2, bend=0.5)
    zero = np.zeros(collie2.nv)
    for stance, worst in [(("FR", "HR"), "cop_y"), (("FR", "HL"), None)]:
        for objective in ("torque", "joule"):
            kw = {"stance": stance, "mu": 0.6, "objective": objective}
            ref = solve_torques(collie2, q, zero, zero, **kw)
            sol = solve_torques(collie2, q, zero, zero, solver=f"qpsolvers:{backend}", **kw)
            _assert_same_diagnosis(sol, ref)
            assert _elastic(sol) == _elastic(ref)
            # the elastic QP's torques, or a QP solution (ProxSuite's u-space accuracy)
            assert rel_err(sol.u, ref.u) < (ELASTIC_TOL if _elastic(ref) else 1e-7)
            if worst:
                assert not sol.feasible and sol.worst_violation().condition == worst
                assert sol.info.get("qp_infeasible")
    # Solo-12 on FR, HL: ẍ with E ẍ + h = 0 plus a null-space motion of E
    rng = np.random.default_rng(3)
    qs, vs = random_state(solo12, rng)
    stance = ("FR", "HL")
    terms = compute_terms(solo12, qs, vs, stance=stance)
    proj = compute_projection(terms)
    a0 = proj.accelerations(rng.normal(scale=0.3, size=solo12.k))
    _, s, Vt = np.linalg.svd(terms.E)
    a = a0 + Vt[len(s) :].T @ rng.normal(size=solo12.nv - len(s))
    assert np.max(np.abs(terms.E @ a + terms.h)) < 1e-10
    ref = solve_torques(solo12, qs, vs, a, stance=stance)
    sol = solve_torques(solo12, qs, vs, a, stance=stance, solver=f"qpsolvers:{backend}")
    lag = solve_torques(solo12, qs, vs, a, stance=stance, solver="lagrange")
    _assert_same_diagnosis(sol, ref)
    assert _keys(sol)[0] == ("dynamics", "", "") and sol.info["dynamics_infeasible"]
    # the least-squares torques of eq. (3), as the closed form gives them
    assert rel_err(sol.u, lag.u) < 1e-8 and rel_err(sol.u, ref.u) < 1e-12


def test_unknown_backend_is_the_projects_error(collie2):
    q = bent_stance_pose(collie2)
    z = np.zeros(collie2.nv)
    with pytest.raises(InvalidInput, match="installed: .*quadprog"):
        solve_torques(collie2, q, z, z, stance=collie2.legs, solver="qpsolvers:nope")
    with pytest.raises(InvalidInput, match="installed: .*osqp"):
        solve_sequence(
            collie2, q[None], z[None], z[None], np.ones((1, 4), bool), solver="qpsolvers:x"
        )
    bogus = make_solver("qpsolvers:quadprog", bogus_option=1)
    with pytest.raises(InvalidInput, match="rejects"):
        solve_torques(collie2, q, z, z, stance=collie2.legs, solver=bogus)


def test_lagrange_and_backends_agree_when_nothing_is_active(collie2):
    """Wide limits on a four-leg stance: every QP backend returns eq. (27)'s torques."""
    settings = ContactSettings(mu=1.0, torque_limits=False)
    checked = 0
    for bend in (0.3, 0.4, 0.5, 0.6, 0.7):
        q = bent_stance_pose(collie2, bend=bend)
        terms = compute_terms(collie2, q, np.zeros(collie2.nv), stance=collie2.legs)
        proj = compute_projection(terms)
        u0 = np.linalg.lstsq(proj.QC, proj.rhs(np.zeros(collie2.nv)), rcond=None)[0]
        prob = build_problem(collie2, proj, proj.accelerations(u0), settings=settings)
        lag = LagrangeSolver().solve(prob)
        if np.min(prob.c - prob.G @ lag.u) <= 1e-3:  # not inactive by a clear margin
            continue
        for backend in BACKENDS:
            sol = make_solver(f"qpsolvers:{backend}").solve(prob)
            assert sol.feasible
            assert rel_err(sol.u, lag.u) < TOL[backend]
        checked += 1
    assert checked >= 2

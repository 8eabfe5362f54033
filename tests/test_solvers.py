"""Minimum-norm torques: eq. (27) and the ProxSuite QP, against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from conftest import bent_stance_pose, kkt_solve, random_state, rel_err

from quadruped_dyn import (
    ContactSettings,
    InvalidInput,
    LagrangeSolver,
    ProxQPSolver,
    build_problem,
    compute_projection,
    compute_terms,
    solve_torques,
)
from quadruped_dyn.contact import friction_margin
from quadruped_dyn.solvers import kkt_system_27


def _problem(robot, q, v, a, stance, **kw):
    model = kw.pop("contact_model", None)
    terms = compute_terms(robot, q, v, stance=stance, contact_model=model)
    proj = compute_projection(terms)
    return build_problem(robot, proj, a, **kw)


def _consistent_acc(robot, q, v, stance, rng, scale=0.3, contact_model=None):
    """ẍ of eq. (38) for torques near the static ones: realisable by construction."""
    terms = compute_terms(robot, q, v, stance=stance, contact_model=contact_model)
    proj = compute_projection(terms)
    u_static = LagrangeSolver().solve(
        build_problem(robot, proj, np.zeros(robot.nv) * 0 + _a0(proj))
    )
    u = u_static.u + rng.normal(scale=scale, size=robot.k)
    return proj.accelerations(u)


def _a0(proj):
    """Accelerations of zero torque (consistent with the constraints)."""
    return proj.accelerations(np.zeros(proj.terms.C.shape[1]))


def test_lagrange_solves_eq27(collie2):
    rng = np.random.default_rng(0)
    q, v = random_state(collie2, rng)
    stance = ("FR", "HL")
    a = _consistent_acc(collie2, q, v, stance, rng)
    prob = _problem(collie2, q, v, a, stance)
    sol = LagrangeSolver().solve(prob)
    K, rhs = kkt_system_27(prob)
    # the literal eq. (27): [QC 0; 2I −QCᵀ][u; λ] = [Q(Aẍ − g); 0] has a solution with this u
    p = prob.A_eq.shape[0]
    lam, *_ = np.linalg.lstsq(prob.A_eq.T, 2 * sol.u, rcond=None)
    assert rel_err(K @ np.concatenate([sol.u, lam]), rhs) < 1e-8
    # and the full equations of motion hold with the eq. (37) forces
    assert sol.eom_residual < 1e-8 * max(1.0, np.max(np.abs(collie2.C @ sol.u)))
    assert p == collie2.nv - 10


def test_lagrange_is_minimum_norm_among_all_solutions(collie2):
    """Any other torque satisfying eq. (3) (add a null-space direction of QC) has larger Σu²."""
    rng = np.random.default_rng(1)
    q, v = random_state(collie2, rng)
    stance = ("FR", "HR", "FL")
    a = _consistent_acc(collie2, q, v, stance, rng)
    prob = _problem(collie2, q, v, a, stance)
    sol = LagrangeSolver().solve(prob)
    _, s, Vt = np.linalg.svd(prob.A_eq)
    null = Vt[len(s) :]
    assert null.shape[0] > 0
    for _ in range(5):
        other = sol.u + null.T @ rng.normal(size=null.shape[0])
        assert np.allclose(prob.A_eq @ other, prob.b_eq, atol=1e-9)
        assert other @ other > sol.u @ sol.u


def test_qp_equals_eq27_when_no_inequality_is_active(collie2):
    """Static and gently moving four-leg and three-leg stances, wide limits: the QP is eq. (27)."""
    rng = np.random.default_rng(2)
    checked = 0
    settings = ContactSettings(mu=1.0, torque_limits=False)
    for stance in [("FR", "HR", "FL", "HL"), ("FR", "HR", "FL", "HL"), ("FR", "FL", "HL")]:
        for _ in range(4):
            q = bent_stance_pose(collie2, bend=rng.uniform(0.3, 0.7))
            v = np.zeros(collie2.nv)
            terms = compute_terms(collie2, q, v, stance=stance)
            proj = compute_projection(terms)
            u0 = LagrangeSolver().solve(build_problem(collie2, proj, _a0(proj) * 0 + _static(proj)))
            a = proj.accelerations(u0.u + rng.normal(scale=0.01, size=collie2.k))
            prob = build_problem(collie2, proj, a, settings=settings)
            lag = LagrangeSolver().solve(prob)
            # inactive by a clear margin: every inequality row strictly inside
            slack = prob.c - prob.G @ lag.u
            if not (lag.feasible and slack.min() > 1e-3):
                continue
            qp = ProxQPSolver().solve(prob)
            assert qp.feasible
            assert rel_err(qp.u, lag.u) < 1e-8
            checked += 1
    assert checked >= 3, "too few samples with all inequalities inactive"


def _static(proj):
    """Accelerations realised by the minimum-norm torques for ẍ ≈ 0 (quasi-static samples)."""
    t = proj.terms
    prob_u = np.linalg.lstsq(proj.QC, proj.rhs(np.zeros(t.n)), rcond=None)[0]
    return proj.accelerations(prob_u)


@pytest.mark.parametrize("objective", ["torque", "joule"])
@pytest.mark.parametrize("mu", [0.3, 0.12])
def test_qp_with_active_constraints_equals_quadprog(collie2, objective, mu):
    """Tight μ and torque limits activate inequalities; an independent QP solver agrees."""
    rng = np.random.default_rng(3)
    compared = 0
    for stance in [("FR", "HR", "FL", "HL"), ("FR", "HR", "HL")]:
        q = bent_stance_pose(collie2, bend=0.5)
        v = np.zeros(collie2.nv)
        terms = compute_terms(collie2, q, v, stance=stance)
        proj = compute_projection(terms)
        a = proj.accelerations(
            LagrangeSolver().solve(build_problem(collie2, proj, _static(proj))).u
            + rng.normal(scale=0.05, size=collie2.k)
        )
        prob = build_problem(collie2, proj, a, settings=ContactSettings(mu=mu), objective=objective)
        qp = ProxQPSolver().solve(prob)
        H = np.diag(2 * prob.weights)
        ref = qpsolvers.solve_qp(
            H,
            np.zeros(collie2.k),
            prob.G,
            prob.c,
            prob.A_eq,
            prob.b_eq,
            prob.lb,
            prob.ub,
            solver="quadprog",
        )
        if ref is None:
            assert not qp.feasible
            continue
        assert qp.feasible, qp.violations
        active = np.sum(prob.G @ ref > prob.c - 1e-7) + np.sum(np.abs(ref) > prob.ub - 1e-7)
        compared += int(active > 0)
        assert rel_err(qp.u, ref) < 1e-7  # both solvers at ~1e-10; the QP's conditioning ~1e2
        # full equations of motion and the exact Coulomb cone
        a_kkt, f_kkt = kkt_solve(terms, qp.u)
        assert rel_err(a_kkt, a) < 1e-7
        assert rel_err(qp.f, f_kkt) < 1e-7
        w = qp.wrench[[collie2.leg_index(leg) for leg in stance]]
        assert np.all(friction_margin(w, mu) >= -1e-8)
        assert np.all(w[:, 2] >= -1e-8)
        hx, hy = collie2.sole
        assert np.all(np.abs(w[:, 3]) <= hy * w[:, 2] + 1e-8)
        assert np.all(np.abs(w[:, 4]) <= hx * w[:, 2] + 1e-8)
    assert compared >= 1, "no sample had an active inequality"


def test_swing_leg_and_missing_components_are_zero(collie2):
    rng = np.random.default_rng(4)
    q = bent_stance_pose(collie2)
    stance = ("FR", "HL")
    v = np.zeros(collie2.nv)
    for model in ("paper", "point"):
        sol = solve_torques(
            collie2,
            q,
            v,
            np.zeros(collie2.nv),
            stance=stance,
            solver="lagrange",
            contact_model=model,
        )
        for leg in ("HR", "FL"):
            assert np.all(sol.wrench[collie2.leg_index(leg)] == 0.0)
        for leg in stance:
            w = sol.wrench[collie2.leg_index(leg)]
            assert w[5] == 0.0
            if model == "point":
                assert np.all(w[3:] == 0.0)
    del rng


def test_paper_sec32_two_leg_support_without_pendulum(collie2):
    """Sec. 3.2: in two-leg support with the body held still (no inverted-pendulum motion),
    eq. (27) demands wrenches the feet cannot give; the QP either respects every condition or says
    infeasible with the diagnosis (condition, leg, amount)."""
    q = bent_stance_pose(collie2, bend=0.5)
    v = np.zeros(collie2.nv)
    a = np.zeros(collie2.nv)  # the body does not move, the swing legs are held
    for stance in [("FR", "HR"), ("FR", "HL")]:  # pace pair, trot pair
        lag = solve_torques(collie2, q, v, a, stance=stance, solver="lagrange")
        conds = {viol.condition for viol in lag.violations}
        # eq. (27) realises the motion (no "dynamics" violation) but not with a real floor
        assert "dynamics" not in conds
        assert conds & {"unilateral", "cop_x", "cop_y"}, lag.violations
        qp = solve_torques(collie2, q, v, a, stance=stance, mu=0.6)
        if qp.feasible:
            w = qp.wrench[[collie2.leg_index(leg) for leg in stance]]
            hx, hy = collie2.sole
            assert np.all(w[:, 2] >= 0)
            assert np.all(friction_margin(w, 0.6) >= -1e-8)
            assert np.all(np.abs(w[:, 3]) <= hy * w[:, 2] + 1e-8)
            assert np.all(np.abs(w[:, 4]) <= hx * w[:, 2] + 1e-8)
            assert np.all(np.abs(qp.u) <= collie2.torque_limits + 1e-8)
        else:
            assert qp.violations and all(viol.value > 0 for viol in qp.violations)
        if stance == ("FR", "HR"):
            # pace pair: the centre of mass is beside the support line; only the feet's roll
            # moments can hold it, far beyond what a 3 cm wide sole gives
            assert not qp.feasible
            worst = qp.worst_violation()
            assert worst.condition == "cop_y" and worst.leg in stance
            mg_offset = (
                collie2.mass
                * 9.81
                * abs(collie2.model.jointPlacements[collie2.joint_id("FR_hip_roll")].translation[1])
            )
            assert (
                sum(viol.value for viol in qp.violations if viol.condition == "cop_y") < mg_offset
            )


def test_qp_warm_start_reuses_workspace(collie2):
    solver = ProxQPSolver()
    rng = np.random.default_rng(5)
    q = bent_stance_pose(collie2)
    v = np.zeros(collie2.nv)
    stance = collie2.legs
    terms = compute_terms(collie2, q, v, stance=stance)
    proj = compute_projection(terms)
    base = LagrangeSolver().solve(build_problem(collie2, proj, _static(proj))).u
    its = []
    for _ in range(5):
        a = proj.accelerations(base + rng.normal(scale=1e-3, size=collie2.k))
        prob = build_problem(collie2, proj, a)
        sol = solver.solve(prob)
        its.append(sol.iterations)
        cold = ProxQPSolver(warm_start=False).solve(prob)
        assert rel_err(sol.u, cold.u) < 1e-8
    assert len(solver._qps) == 1


def test_bad_inputs(collie2):
    q = bent_stance_pose(collie2)
    v = np.zeros(collie2.nv)
    with pytest.raises(InvalidInput, match="shape"):
        solve_torques(collie2, q[:-1], v, v, stance=("FR",))
    bad = v.copy()
    bad[3] = np.nan
    with pytest.raises(InvalidInput, match="non-finite"):
        solve_torques(collie2, q, bad, v, stance=("FR",))
    with pytest.raises(InvalidInput, match="objective"):
        solve_torques(collie2, q, v, v, stance=("FR",), objective="speed")
    with pytest.raises(InvalidInput, match="solver"):
        solve_torques(collie2, q, v, v, stance=("FR",), solver="magic")
    with pytest.raises(InvalidInput, match="mu"):
        ContactSettings(mu=0.0)
    with pytest.raises(InvalidInput, match="sole"):
        ContactSettings(sole=(-0.01, 0.02))
    with pytest.raises(InvalidInput, match="dtype"):
        solve_torques(collie2, q.astype(str), v, v, stance=("FR",))


def test_labelled_views_and_repr(collie2):
    q = bent_stance_pose(collie2)
    zero = np.zeros(collie2.nv)
    sol = solve_torques(collie2, q, zero, zero, stance=collie2.legs, mu=0.6)
    assert sol.feasible
    # the names are the robot's own tuples (no copies per solution)
    assert sol.actuated_joints is collie2.actuated_joints and sol.legs is collie2.legs
    by_joint = sol.torques_by_joint()
    assert list(by_joint) == list(collie2.actuated_joints)
    # each name's torque is the generalized force C u at that joint's own velocity index
    tau = collie2.C @ sol.u
    for name, value in by_joint.items():
        iv = collie2.model.joints[collie2.model.getJointId(name)].idx_v
        assert isinstance(value, float) and value == tau[iv]
    by_leg = sol.wrench_by_leg()
    assert list(by_leg) == list(collie2.legs)
    for leg, comps in by_leg.items():
        assert list(comps) == ["fx", "fy", "fz", "mx", "my", "mz"]
        np.testing.assert_array_equal(list(comps.values()), sol.wrench[collie2.leg_index(leg)])
    # standing still: the floor carries the weight
    total_fz = sum(c["fz"] for c in by_leg.values())
    assert total_fz == pytest.approx(collie2.mass * 9.81, rel=1e-6)
    text = repr(sol)
    assert text.startswith("TorqueSolution(status='solved', solver='proxsuite'")
    assert "k=20 torques [N·m]" in text and "L=4 leg wrenches [N, N·m]" in text
    assert "worst violation: none" in text and "\n" not in text
    # two-leg support with the body held still: eq. (27) asks the floor for what it cannot give
    bad = solve_torques(collie2, q, zero, zero, stance=("FR", "HR"), solver="lagrange")
    worst = bad.worst_violation()
    assert not bad.feasible and worst is not None
    assert f"worst violation: {worst} {worst.unit})" in repr(bad)
    assert all(c == 0.0 for c in bad.wrench_by_leg()["FL"].values())  # a swing leg

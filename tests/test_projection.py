"""Constraint projection (sec. 2.3, App. A) against independent computations.

(i) eq. (3) holds for torques and accelerations of the full equations of motion; (ii) f(u) of
eq. (37) equals the forces of the full KKT system; (iii) ẍ(u) of eq. (38) equals Pinocchio's own
constrained forward dynamics. Tolerance 1e-8 relative: all of it is exact linear algebra, and
round-off in these well-conditioned systems is ~1e-12.
"""

from __future__ import annotations

import zlib

import numpy as np
import pinocchio as pin
import pytest
from conftest import kkt_solve, random_state, rel_err

from quadruped_dyn import (
    SingularConfiguration,
    UnknownLeg,
    compute_projection,
    compute_terms,
)

STANCES = [("FR",), ("FR", "HL"), ("FR", "HR"), ("FR", "HR", "FL"), ("FR", "HR", "FL", "HL")]
CASES = [
    ("solo12", "point"),
    ("collie2", "paper"),
    ("collie2", "point"),
    ("collie2_ff", "paper"),
    ("collie2_ff", "flat"),
]


@pytest.fixture(params=CASES, ids=[f"{r}-{c}" for r, c in CASES])
def case(request):
    name, model = request.param
    return request.getfixturevalue(name), model


def _pin_constraint_models(robot, terms):
    kind = {"point": pin.ContactType.CONTACT_3D, "flat": pin.ContactType.CONTACT_6D}
    cms = pin.StdVec_RigidConstraintModel()
    for leg in terms.stance:
        fr = robot.model.frames[robot.foot_frame_ids[robot.leg_index(leg)]]
        cms.append(
            pin.RigidConstraintModel(
                kind[terms.contact_model],
                robot.model,
                fr.parentJoint,
                fr.placement,
                pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
            )
        )
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    return cms, cds


@pytest.mark.parametrize("stance", STANCES, ids=["-".join(s) for s in STANCES])
def test_projection_against_full_equations(case, stance):
    robot, model = case
    if model == "flat" and len(stance) == 4:
        # Four flat feet on legs without a yaw joint: 24 constraints on 26 DoF, the yaw rows
        # nearly dependent (cond(E A⁻¹ Eᵀ) ~ 1e7), so the explicit-inverse reference itself is
        # only good to ~1e-6. Three flat feet and the other models cover the math.
        stance = stance[:3]
    # a seed fixed by the case (Python's hash() of strings changes per process: not reproducible)
    rng = np.random.default_rng(zlib.crc32(repr((robot.name, model, stance)).encode()))
    for _ in range(3):
        q, v = random_state(robot, rng)
        terms = compute_terms(robot, q, v, stance=stance, contact_model=model)
        proj = compute_projection(terms)
        n, m = terms.n, terms.m
        assert (
            proj.P.shape == (n, n) and proj.Q.shape == (n - m, n) and proj.E_p.shape == (n - m, n)
        )
        # E_p: orthonormal rows, orthogonal to E's rows (the documented choice)
        np.testing.assert_allclose(proj.E_p @ proj.E_p.T, np.eye(n - m), atol=1e-12)
        assert rel_err(proj.E_p @ terms.E.T, np.zeros((n - m, m))) < 1e-12
        # P matches its definition (eq. 40) computed with explicit inverses, as a reference
        Ainv = np.linalg.inv(terms.A)
        P_ref = Ainv - Ainv @ terms.E.T @ np.linalg.inv(terms.E @ Ainv @ terms.E.T) @ terms.E @ Ainv
        assert rel_err(proj.P, P_ref) < 1e-8
        u = rng.normal(scale=0.5, size=robot.k)
        a_kkt, f_kkt = kkt_solve(terms, u)
        # (i) eq. (3) for the torques and accelerations of the full equations of motion
        assert rel_err(proj.QC @ u, proj.rhs(a_kkt)) < 1e-8
        # (ii) eq. (37) equals the KKT forces
        assert rel_err(proj.forces(u), f_kkt) < 1e-8
        # eq. (38) equals the KKT accelerations, which keep the feet fixed (E ẍ + h = 0)
        assert rel_err(proj.accelerations(u), a_kkt) < 1e-8
        assert rel_err(terms.E @ a_kkt + terms.h, np.zeros(m)) < 1e-9
        # full equations of motion with f(u)
        assert rel_err(terms.residual(a_kkt, u, proj.forces(u)), np.zeros(n)) < 1e-8
        # (iii) Pinocchio's own constrained forward dynamics
        data = robot.model.createData()
        tau = robot.C @ u
        if model in ("point", "flat"):
            if model == "flat":
                # Pinocchio's 6D constraint takes the spatial (not classical) acceleration as its
                # drift; the two agree when the stance feet do not move, the physical case.
                v = v - np.linalg.pinv(terms.E) @ (terms.E @ v)
                terms = compute_terms(robot, q, v, stance=stance, contact_model=model)
                proj = compute_projection(terms)
            cms, cds = _pin_constraint_models(robot, terms)
            pin.initConstraintDynamics(robot.model, data, cms, cds)
            ddq = pin.constraintDynamics(robot.model, data, q, v, tau, cms, cds)
            assert rel_err(proj.accelerations(u), ddq) < 1e-8
            lam = np.concatenate(
                [cd.contact_force.vector[: 3 if model == "point" else 6] for cd in cds]
            )
            assert rel_err(proj.forces(u), lam) < 1e-8
        else:  # the paper's 5-row model: Pinocchio's KKT forward dynamics on E, h
            ddq = pin.forwardDynamics(robot.model, data, q, v, tau, terms.E, terms.h, 0.0)
            assert rel_err(proj.accelerations(u), ddq) < 1e-8
            assert rel_err(proj.forces(u), data.lambda_c) < 1e-8


def test_drift_is_finite_difference_of_constraint_velocity(collie2):
    """h = Ė ẋ: d/dt (E ẋ) along a path with ẍ = 0 (central differences, step 1e-6)."""
    rng = np.random.default_rng(3)
    q, v = random_state(collie2, rng)
    stance = ("FR", "HL")
    eps = 1e-6
    t0 = compute_terms(collie2, q, v, stance=stance)
    qp = pin.integrate(collie2.model, q, v * eps)
    qm = pin.integrate(collie2.model, q, -v * eps)
    Ep = compute_terms(collie2, qp, v, stance=stance).E
    Em = compute_terms(collie2, qm, v, stance=stance).E
    fd = (Ep @ v - Em @ v) / (2 * eps)
    # central difference error O(eps²)·|d³| ~ 1e-10; 1e-6 relative covers round-off eps_mach/eps
    assert rel_err(t0.h, fd) < 1e-6


def test_jacobian_rows_are_finite_differences_of_foot_position(collie2):
    rng = np.random.default_rng(4)
    q, _ = random_state(collie2, rng)
    terms = compute_terms(collie2, q, np.zeros(collie2.nv), stance=("HR",))
    model, data = collie2.model, collie2.model.createData()
    fid = collie2.foot_frame_ids[collie2.leg_index("HR")]
    eps = 1e-7
    J = np.zeros((3, collie2.nv))
    for i in range(collie2.nv):
        dv = np.zeros(collie2.nv)
        dv[i] = eps
        pin.framesForwardKinematics(model, data, pin.integrate(model, q, dv))
        p1 = data.oMf[fid].translation.copy()
        pin.framesForwardKinematics(model, data, pin.integrate(model, q, -dv))
        p0 = data.oMf[fid].translation.copy()
        J[:, i] = (p1 - p0) / (2 * eps)
    assert rel_err(terms.E[:3], J) < 1e-7


def test_coriolis_false_keeps_only_gravity(collie2):
    rng = np.random.default_rng(5)
    q, v = random_state(collie2, rng)
    t_exact = compute_terms(collie2, q, v, stance=("FR",))
    t_grav = compute_terms(collie2, q, v, stance=("FR",), coriolis=False)
    g_pin = pin.computeGeneralizedGravity(collie2.model, collie2.model.createData(), q)
    np.testing.assert_allclose(t_grav.g, -g_pin, rtol=0, atol=1e-12)
    b = pin.nonLinearEffects(collie2.model, collie2.model.createData(), q, v)
    np.testing.assert_allclose(t_exact.g, -b, rtol=0, atol=1e-12)
    assert not np.allclose(t_exact.g, t_grav.g)


def test_sizes_match_paper(collie2):
    """n = 25, k = 20, m = 5 per stance leg (sec. 2.2)."""
    q = collie2.neutral()
    for j in range(1, 5):
        stance = collie2.legs[:j]
        terms = compute_terms(collie2, q + 0.0, np.zeros(25), stance=stance)
        assert terms.A.shape == (25, 25) and terms.C.shape == (25, 20)
        assert terms.E.shape == (5 * j, 25)


def test_stretched_stance_leg_is_singular(collie2):
    """At q = 0 every leg is straight: with 4 stance legs E is rank deficient."""
    q = collie2.neutral()
    terms = compute_terms(collie2, q, np.zeros(25), stance=collie2.legs)
    with pytest.raises(SingularConfiguration, match="leg") as info:
        compute_projection(terms)
    assert info.value.leg in collie2.legs
    assert info.value.sigma_min < 1e-8


def test_unknown_leg(collie2):
    with pytest.raises(UnknownLeg, match="valid: FR, HR, FL, HL"):
        compute_terms(collie2, collie2.neutral(), np.zeros(25), stance=("XX",))

"""Roll pendulums of pace (App. B, eq. 5-10, 41-45) and trot (sec. 4.2), on the Collie-2 model."""

from __future__ import annotations

import math
import types
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import paper_base
from scipy.integrate import solve_ivp

from planners.pendulum import (
    PACE_XI1_LIMIT_PAPER,
    TROT_T_MAX_S0_PAPER,
    PacePendulum,
    TrotPendulum,
    bound_pendulum_parameters,
    pace_pendulum_parameters,
    swing_leg_inertia,
    trot_pendulum_parameters,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownFrame, UnknownLeg

URDF = Path(__file__).resolve().parents[1] / "urdf" / "collie2.urdf"
SOLE = (0.02, 0.015)  # hx, hy of urdf/collie2_params.toml [m]
T_MAX_PACE_PAPER = 0.85  # sec. 4.3: experimental T_max of pace [s]
B_PAPER = 32 * PACE_XI1_LIMIT_PAPER / T_MAX_PACE_PAPER**2  # eq. (10) solved for b [1/s^2]
ODE = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-13}


@pytest.fixture(scope="module")
def model() -> pin.Model:
    return pin.buildModelFromUrdf(str(URDF), paper_base())


@pytest.fixture(scope="module")
def pace(model) -> PacePendulum:
    return pace_pendulum_parameters(model, None, ("FR", "HR"))


@pytest.fixture
def toy() -> PacePendulum:
    # Made-up parts with a larger a T^2 than Collie-2's, so that a dominates.
    return PacePendulum.from_parts(m1=1.0, p1=0.15, l1=0.3, J1=0.01, m2=4.0, p2=0.07)


def integrate(p: PacePendulum, x0: float, v0: float, t: np.ndarray):
    """Eq. (8) integrated numerically."""
    sol = solve_ivp(lambda _, y: [y[1], p.a * y[0] - p.b], (0.0, t[-1]), [x0, v0], t_eval=t, **ODE)
    assert sol.success
    return sol.y


# ---- calibration of the Collie-2 model (task A's check, through Pinocchio) -----------------------


def test_b_gives_the_papers_pace_t_max(pace):
    assert pace.b == pytest.approx(B_PAPER, rel=0.02)  # calibration target, 2 %
    T = pace.t_max_eq10(PACE_XI1_LIMIT_PAPER)
    assert T == pytest.approx(T_MAX_PACE_PAPER, rel=0.02)  # sec. 4.3: 0.85 s for 10 deg


def test_collie2_satisfies_eq9_and_app_b_geometry(pace):
    assert PACE_XI1_LIMIT_PAPER < pace.saddle  # eq. (9): xi1limit < b/a
    assert abs(pace.h2) < 1e-3  # link 2's CoM at the hip roll axis height, as App. B assumes
    assert pace.l1 == pytest.approx(0.3, abs=1e-12)  # sec. 5: hip to sole l = 0.3 m
    assert pace.support_legs == ("FR", "HR")


def test_parameters_do_not_depend_on_the_base(model, pace):
    ff = pin.buildModelFromUrdf(str(URDF), pin.JointModelFreeFlyer())
    fixed = pin.buildModelFromUrdf(str(URDF))
    q = pin.neutral(ff)
    q[:3] = [0.3, -0.2, 0.37]  # any base position, the soles stay level
    for other in (pace_pendulum_parameters(ff, q), pace_pendulum_parameters(fixed)):
        for name in ("J", "a", "b", "m1", "p1", "l1", "J1", "m2", "p2", "h2"):
            assert getattr(other, name) == pytest.approx(getattr(pace, name), rel=1e-12, abs=1e-14)


def test_parameters_two_ways(model, pace):
    # Subtree masses and CoMs from pin.centerOfMass instead of crba's composite inertias.
    # (Pinocchio gives data.com[j] of a subtree j > 0 in joint j's frame, data.com[0] in the world.)
    data = model.createData()
    q = pin.neutral(model)
    pin.centerOfMass(model, data, q, True)
    pin.framesForwardKinematics(model, data, q)
    hips = [model.getJointId(f"{leg}_hip_roll") for leg in ("FR", "HR")]
    m1 = sum(data.mass[j] for j in hips)
    c1 = sum(data.mass[j] * data.oMi[j].act(data.com[j]) for j in hips) / m1
    sole_z = data.oMf[model.getFrameId("FR_foot")].translation[2]
    m_total = sum(inertia.mass for inertia in model.inertias)
    c_total = data.com[0]  # the root joint carries the whole robot (paper base)
    c2 = (m_total * c_total - m1 * c1) / (m_total - m1)
    hip = data.oMi[hips[0]].translation
    assert pace.m1 == pytest.approx(m1, rel=1e-12)
    assert pace.p1 == pytest.approx(c1[2] - sole_z, rel=1e-12)
    assert pace.m2 == pytest.approx(m_total - m1, rel=1e-12)
    assert pace.p2 == pytest.approx(c2[1] - hip[1], rel=1e-10)  # right support: link 2 at +y
    # J1 by summing the bodies' inertias about link 1's CoM, x axis.
    J1 = 0.0
    for j in hips:
        for i in model.subtrees[j]:
            Y = data.oMi[i].act(model.inertias[i])
            r = Y.lever - c1
            J1 += Y.inertia[0, 0] + Y.mass * (r[1] ** 2 + r[2] ** 2)
    assert pace.J1 == pytest.approx(J1, rel=1e-12)
    J, a, b = pace.J, pace.a, pace.b
    assert J == pytest.approx(pace.J1 + pace.m1 * pace.p1**2 + pace.m2 * pace.l1**2, rel=1e-14)
    assert a == pytest.approx((pace.m1 * pace.p1 + pace.m2 * pace.l1) * 9.81 / J, rel=1e-14)
    assert b == pytest.approx(pace.m2 * pace.p2 * 9.81 / J, rel=1e-14)


def test_left_pair_mirrors_right_pair(model, pace):
    left = pace_pendulum_parameters(model, None, ("FL", "HL"))
    assert left.b == pytest.approx(pace.b, rel=1e-12) and left.a == pytest.approx(pace.a, rel=1e-12)


def test_ankle_pivot_excludes_the_feet(model, pace):
    ankle = pace_pendulum_parameters(model, pivot="ankle")
    assert ankle.l1 == pytest.approx(0.27, abs=1e-12)  # ankle roll axis 0.03 m above the sole
    assert ankle.m2 == pytest.approx(pace.m2, rel=1e-14)
    assert ankle.m1 < pace.m1
    assert ankle.b > pace.b  # the shorter link 1 falls faster


def test_robot_object_is_accepted(model, pace):
    robot = types.SimpleNamespace(model=model)
    assert pace_pendulum_parameters(robot).b == pace.b


# ---- closed forms of eq. (8) against numerical integration ---------------------------------------


@pytest.mark.parametrize("T", [0.3, 0.85, 1.5])
def test_steady_trajectory_matches_integration(pace, toy, T):
    for p in (pace, toy):
        traj = p.trajectory(T, samples=41)
        x0, v0 = p.steady_initial_state(T)
        assert (traj.xi1[0], traj.xi1_dot[0]) == pytest.approx((x0, v0), abs=1e-15)
        xi, xi_dot = integrate(p, x0, v0, traj.t)
        scale = p.saddle
        np.testing.assert_allclose(traj.xi1, xi, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(traj.xi1_dot, xi_dot, rtol=0, atol=1e-9 * scale * math.sqrt(p.a))
        np.testing.assert_allclose(traj.xi1_ddot, p.a * xi - p.b, rtol=0, atol=1e-8 * p.b)


@pytest.mark.parametrize("T", [0.3, 0.85, 1.5])
def test_steady_conditions_hold(toy, T):
    # Eq. (5), (6) with T0 = T/2 (eq. 7), on the numerically integrated motion.
    T0 = T / 2
    x0, v0 = toy.steady_initial_state(T)
    xi, xi_dot = integrate(toy, x0, v0, np.array([0.0, T0 / 2, T0]))
    assert xi[2] == pytest.approx(-xi[0], abs=1e-10)
    assert xi_dot[2] == pytest.approx(-xi_dot[0], rel=1e-9)
    assert xi_dot[1] == pytest.approx(0.0, abs=1e-9)  # the maximum is at T0/2
    assert toy.xi1_max(T) == pytest.approx(xi[1], rel=1e-9)
    assert toy.xi1_max(T) == pytest.approx(toy.trajectory(T, T0 / 2).xi1[0], rel=1e-13)


def test_response_matches_integration(toy):
    t = np.linspace(0.0, 0.6, 31)
    for x0, v0 in [(0.0, 0.3), (0.1, -0.5), (-0.05, 2.0)]:
        line = toy.response(t, xi1_0=x0, xi1_dot_0=v0)
        xi, xi_dot = integrate(toy, x0, v0, t)
        np.testing.assert_allclose(line.xi1, xi, rtol=1e-10, atol=1e-11)
        np.testing.assert_allclose(line.xi1_dot, xi_dot, rtol=1e-10, atol=1e-11)


def test_eq10_is_the_small_angle_limit(toy, pace):
    # exact T_max / T_max of eq. (10) -> 1 as xi1limit -> 0. With eps = a xi1limit / b, the
    # exact T_max = (4/sqrt a) arccosh(1/(1 - eps)) = eq. (10) x (1 + 5 eps / 12 + O(eps^2)).
    for p in (toy, pace):
        for xi in (1e-2, 1e-3, 1e-4, 1e-5):
            gap = p.t_max_exact(xi) / p.t_max_eq10(xi) - 1.0
            assert gap > 0.0  # the exact solution always allows the longer period
            eps = p.a * xi / p.b
            assert gap / eps == pytest.approx(5 / 12, rel=2 * eps)
        # ... and likewise xi1max(T) -> b T^2 / 32 as T -> 0
        assert p.xi1_max(1e-3) / p.xi1_max_eq10(1e-3) == pytest.approx(1.0, abs=1e-6)


def test_t_max_exact(pace, toy):
    for p in (pace, toy):
        for xi in (0.05, PACE_XI1_LIMIT_PAPER, 0.9 * p.saddle):
            T = p.t_max_exact(xi)
            assert p.xi1_max(T) == pytest.approx(xi, rel=1e-12)
            closed = 4 / math.sqrt(p.a) * math.acosh(1 / (1 - p.a * xi / p.b))
            assert T == pytest.approx(closed, rel=1e-11)
    # eq. (10) at xi1max: the parabola of the b-dominant motion.
    T = pace.t_max_eq10(PACE_XI1_LIMIT_PAPER)
    assert pace.xi1_max_eq10(T) == pytest.approx(PACE_XI1_LIMIT_PAPER, rel=1e-14)


def test_phase_lines(toy):
    T = 0.8
    line_a, line_b = toy.phase_lines(T)
    assert line_a.xi1[-1] == pytest.approx(-line_a.xi1[0], abs=1e-12)  # line a: reciprocation
    assert line_a.xi1_dot[-1] == pytest.approx(-line_a.xi1_dot[0], rel=1e-12)
    assert line_a.xi1.max() < toy.saddle
    assert line_b.xi1[-1] > toy.saddle and np.all(line_b.xi1_dot > 0)  # line b: falls
    assert line_a.xi1_dot[0] < toy.separatrix_velocity()


def test_xi2_of_eq42():
    T = 0.8
    t = np.linspace(0, T / 2, 5)
    np.testing.assert_array_equal(PacePendulum.xi2(t, T=T), 1.5 * np.pi)
    xi2 = PacePendulum.xi2(t, T=T, xi2_max=0.05)
    np.testing.assert_allclose(xi2[[0, 2, 4]], 1.5 * np.pi + np.array([0, 0.05, 0]), atol=1e-15)
    with pytest.raises(InvalidInput, match="eq. \\(43\\)"):
        PacePendulum.xi2(t, T=T, xi2_max=0.2)


# ---- bad inputs ----------------------------------------------------------------------------------


def test_bad_inputs(model, pace):
    for bad in (0.0, -1.0, float("nan"), float("inf"), "x"):
        with pytest.raises(InvalidInput):
            pace.xi1_max(bad)
    with pytest.raises(InvalidInput, match="eq. \\(9\\)"):
        pace.t_max_exact(1.01 * pace.saddle)
    with pytest.raises(InvalidInput, match="support phase"):
        pace.trajectory(0.8, [0.0, 0.5])
    with pytest.raises(InvalidInput, match="samples"):
        pace.trajectory(0.8, samples=1)
    with pytest.raises(UnknownLeg, match="'XX'.*FR"):
        pace_pendulum_parameters(model, None, ("XX", "HR"))
    with pytest.raises(UnknownFrame, match="XX_foot"):
        pace_pendulum_parameters(model, None, ("FR", "HR"), foot_frame="XX_foot")
    with pytest.raises(InvalidInput, match="support_legs"):
        pace_pendulum_parameters(model, None, ("FR", "FR"))
    with pytest.raises(InvalidInput, match="q"):
        pace_pendulum_parameters(model, np.zeros(3))
    q = pin.neutral(model)
    q[5] = np.nan
    with pytest.raises(InvalidInput, match="NaN"):
        pace_pendulum_parameters(model, q)
    with pytest.raises(InvalidInput, match="pivot"):
        pace_pendulum_parameters(model, pivot="knee")
    with pytest.raises(InvalidInput, match="model"):
        pace_pendulum_parameters("collie2")


def test_unlevel_soles_are_rejected(model):
    q = pin.neutral(model)
    q[model.joints[model.getJointId("FR_knee_pitch")].idx_q] = 0.5  # FR sole rises
    with pytest.raises(InvalidInput, match="not level"):
        pace_pendulum_parameters(model, q)


def test_inconsistent_pendulum_is_rejected(pace):
    with pytest.raises(InvalidInput, match="eq. \\(45\\)"):
        PacePendulum(**{**pace.__dict__, "b": 2 * pace.b})
    with pytest.raises(InvalidInput, match="m2"):
        PacePendulum.from_parts(m1=1.0, p1=0.1, l1=0.3, J1=0.0, m2=-1.0, p2=0.05)


# ---- trot (sec. 4.2) -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trot(model) -> TrotPendulum:
    return trot_pendulum_parameters(model, None, ("FR", "HL"), sole=SOLE)


def test_trot_calibration_and_prediction(trot):
    calibrated = trot.calibrate(TROT_T_MAX_S0_PAPER)
    assert calibrated.t_max(0.0) == pytest.approx(TROT_T_MAX_S0_PAPER, rel=1e-12)
    strides = np.linspace(0.0, 0.15, 16)
    t_max = [calibrated.t_max(S) for S in strides]
    assert np.all(np.diff(t_max) < 0)  # sec. 4.2: a longer stride lowers T_max
    # The prediction at S = 6 cm (paper: 0.6 s, experiment). Not fitted: the model gives
    # ~0.66 s (+10 %); this bound records the agreement, it is not a tuning target.
    assert calibrated.t_max(0.06) == pytest.approx(0.6, rel=0.15)
    assert calibrated.final_angle(calibrated.t_max(0.06), 0.06) == pytest.approx(
        calibrated.xi_limit, rel=1e-12
    )
    assert calibrated.tolerable_growth == pytest.approx(
        math.cosh(math.sqrt(trot.a) * TROT_T_MAX_S0_PAPER / 2), rel=1e-14
    )


def test_trot_initial_angle_geometry(trot):
    # Feet at (+-0.2, -+0.062): the diagonal's normal n = (w, L)/D with w = 0.124, L = 0.4.
    w, L = 0.124, 0.4
    D = math.hypot(w, L)
    assert trot.k_stride == pytest.approx(w / D / 2, rel=1e-12)
    assert trot.offset0 == pytest.approx(SOLE[0] * w / D + SOLE[1] * L / D, rel=1e-10)
    assert trot.initial_angle(0.06) - trot.initial_angle(0.0) == pytest.approx(
        0.06 * trot.k_stride / trot.h, rel=1e-12
    )


def test_trot_inertia_two_ways(trot):
    # Inertia about the diagonal line from the free flyer's 6x6 composite inertia (crba's base
    # block), applied to the twist of a unit rotation about the line.
    ff = pin.buildModelFromUrdf(str(URDF), pin.JointModelFreeFlyer())
    data = ff.createData()
    q = pin.neutral(ff)
    M = pin.crba(ff, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    pin.framesForwardKinematics(ff, data, q)
    p_a = data.oMf[ff.getFrameId("FR_foot")].translation
    p_b = data.oMf[ff.getFrameId("HL_foot")].translation
    u = (p_b - p_a) / np.linalg.norm(p_b - p_a)
    twist = np.concatenate([np.cross(u, q[:3] - p_a), u])  # [v at base origin, omega]
    assert trot.J == pytest.approx(twist @ M[:6, :6] @ twist, rel=1e-12)
    assert trot.m == pytest.approx(M[0, 0], rel=1e-14)


def test_trot_bad_inputs(model, trot):
    with pytest.raises(InvalidInput, match="not calibrated"):
        trot.t_max(0.0)
    with pytest.raises(InvalidInput, match="stride"):
        trot.calibrate(0.8).t_max(-0.01)
    with pytest.raises(InvalidInput, match="sole"):
        trot_pendulum_parameters(model, sole=(0.02,))
    with pytest.raises(InvalidInput, match="T"):
        trot.calibrate(0.0)


def test_swing_leg_inertia_bad_leg(model):
    with pytest.raises(UnknownLeg, match="unknown leg .XX.; valid: FL, FR, HL, HR"):
        swing_leg_inertia(model, "XX")


# ---- bound: App. B's pendulum in the pitch plane -------------------------------------------------


@pytest.fixture(scope="module")
def bound(model) -> PacePendulum:
    return bound_pendulum_parameters(model, None, ("FR", "FL"))


def _pitch_motion(model, pend, legs, omega):
    """Velocity of the pendulum's motion at q = neutral: link 1 (the pair's legs below the hip
    pitch joints) turns at ``omega`` about the support line, link 2 translates with the hips."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    v = np.zeros(model.nv)
    v[0] = pend.l1 * omega  # paper base PX: the hip moves by omega y x (l1 z) = l1 omega x
    for leg in legs:
        jid = model.getJointId(f"{leg}_hip_pitch")
        iv = model.joints[jid].idx_v
        axis = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)[3:, iv]
        v[iv] = omega * np.sign(axis[1])  # link 1 turns at omega about +y, link 2 does not
    return q, v


@pytest.mark.parametrize("legs", [("FR", "FL"), ("HR", "HL")])
def test_bound_pendulum_from_the_whole_robot(model, legs):
    """J, a, b of the pitch pendulum from Pinocchio's whole-robot quantities, not from the
    crba subtree split: J = 2 K / omega^2 of the pendulum motion, a J = m g dx_com/dxi (the CoM
    velocity of that motion), b J = m g d, d the CoM's distance behind (ahead of) the line."""
    pend = bound_pendulum_parameters(model, None, legs)
    assert pend.support_legs == legs
    omega = 0.7
    q, v = _pitch_motion(model, pend, legs, omega if legs[0] == "FR" else -omega)
    data = model.createData()
    K = pin.computeKineticEnergy(model, data, q, v)
    # eq. 45's J neglects m1 d1^2 (link 1's CoM off the vertical through the line): 0 here
    assert 2 * K / omega**2 == pytest.approx(pend.J, rel=1e-12)
    m = sum(inertia.mass for inertia in model.inertias)
    pin.centerOfMass(model, data, q, v)
    vx = abs(data.vcom[0][0])
    assert m * pend.g * vx / omega == pytest.approx(pend.a * pend.J, rel=1e-12)
    pin.framesForwardKinematics(model, data, q)
    line_x = data.oMf[model.getFrameId(f"{legs[0]}_foot")].translation[0]
    d = abs(data.com[0][0] - line_x)
    assert m * pend.g * d == pytest.approx(pend.b * pend.J, rel=1e-10)


def test_bound_pendulum_geometry(model, bound, pace):
    # link 2's CoM the fore-hind half distance behind the fore hip pitch axis (hips at x = +-0.2)
    assert bound.p2 == pytest.approx(0.2, rel=0.3)
    assert bound.l1 == pytest.approx(0.3, abs=1e-12)  # hip pitch axis 0.3 m above the soles
    hind = bound_pendulum_parameters(model, None, ("HR", "HL"))
    for name in ("J", "a", "b", "p2"):  # Collie-2 is fore-hind symmetric at q = neutral
        assert getattr(hind, name) == pytest.approx(getattr(bound, name), rel=1e-12)
    assert bound.b > 2.5 * pace.b  # the long lever: bound's limit is much shorter than pace's
    assert PACE_XI1_LIMIT_PAPER < bound.saddle  # eq. (9) holds in pitch too


@pytest.mark.parametrize("T", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("S", [0.0, 0.06, 0.12])
def test_bound_steady_cycle_with_a_stride(bound, T, S):
    """Fore phase: the legs sweep from -sigma to sigma = S/(2 l1); hind phase (its own sign, away
    from link 2's CoM) from sigma to -sigma, starting with the body's velocity. Integrated, the
    cycle closes (steady) and the gravity part of the angle is pace's steady solution, whose
    maximum is xi1_max(T) at every stride."""
    p, T0 = bound, T / 2
    w, sig = math.sqrt(p.a), S / (2 * p.l1)
    _, v_g = p.steady_initial_state(T)
    v0 = v_g + sig * w / math.tanh(w * T0 / 2)  # + d/dt of sigma sinh(w(t - T0/2))/sinh(w T0/2)
    t = np.linspace(0.0, T0, 401)
    xi, xi_dot = integrate(p, -sig, v0, t)
    assert xi[-1] == pytest.approx(sig, abs=1e-9)
    gravity_part = xi - sig * np.sinh(w * (t - T0 / 2)) / math.sinh(w * T0 / 2)
    # its maximum is at T0/2, sample 200 of the grid; 1e-9 of the saddle is the ODE's accuracy
    assert gravity_part.max() == pytest.approx(p.xi1_max(T), rel=0, abs=1e-9 * p.saddle)
    # the body's forward velocity l1 cos(xi) xi_dot is continuous: the hind phase starts with
    # -xi_dot (its angle counts backwards) and, the hind pendulum being the same, ends where the
    # fore phase began: the cycle repeats
    xh, xh_dot = integrate(p, sig, -xi_dot[-1], t)
    assert xh[-1] == pytest.approx(-sig, abs=1e-9)
    assert -xh_dot[-1] == pytest.approx(v0, rel=1e-8)


def test_bound_t_max_by_integration(bound):
    T = bound.t_max_exact(PACE_XI1_LIMIT_PAPER)
    x0, v0 = bound.steady_initial_state(T)
    xi, _ = integrate(bound, x0, v0, np.linspace(0.0, T / 2, 2001))
    assert xi.max() == pytest.approx(PACE_XI1_LIMIT_PAPER, rel=1e-6)  # grid of T/4000
    assert bound.t_max_eq10(PACE_XI1_LIMIT_PAPER) < T


def test_bound_pendulum_bad_inputs(model):
    with pytest.raises(InvalidInput, match="not parallel to the support line"):
        bound_pendulum_parameters(model, None, ("FR", "HR"))  # a lateral pair: roll, not pitch
    with pytest.raises(UnknownLeg, match="XX"):
        bound_pendulum_parameters(model, None, ("XX", "FL"))
    with pytest.raises(InvalidInput, match="support_legs"):
        bound_pendulum_parameters(model, None, ("FR",))

"""The paper's criteria: stability (sec. 4), maximum speed (sec. 5), energy fit (sec. 6)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from planners.pendulum import PACE_XI1_LIMIT_PAPER, swing_leg_inertia
from planners.swing import max_speed_analysis
from quadruped_dyn.analysis.criteria.energy_fit import (
    COEFFICIENTS,
    constancy_check,
    energy_model_features,
    fit_energy_model,
    t_opt_grid,
    t_opt_model,
)
from quadruped_dyn.analysis.criteria.max_speed import (
    analytic_max_speed,
    hip_pitch_joint,
    leg_length,
    max_feasible_stride,
    max_stride_params,
    max_stride_point,
    robot_speed_parameters,
    swing_torque_limit,
)
from quadruped_dyn.analysis.criteria.stability import (
    TROT_CAP_RULE_POINT_FEET,
    NoCriterion,
    PitchPendulumLimit,
    StaticMarginLimit,
    bound_stability,
    gait_stability,
    pace_stability,
    trot_stability,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownGait, UnknownLeg, UnreachableTarget


@pytest.fixture(scope="module")
def robot():
    from quadruped_dyn.robot import Robot

    return Robot.collie2()


# ---- stability -----------------------------------------------------------------------------------


def test_pace_maximum_period_by_eq10_and_exactly(robot):
    st = pace_stability(robot)
    b = st.pendulum.b
    assert st.xi_limit == PACE_XI1_LIMIT_PAPER == math.radians(10.0)
    assert st.T_max_eq10 == pytest.approx(math.sqrt(32 * st.xi_limit / b), rel=1e-14)
    # the exact root reaches the limit angle, and the closed form of the docstring agrees
    assert st.pendulum.xi1_max(st.T_max_exact) == pytest.approx(st.xi_limit, rel=1e-10)
    a = st.pendulum.a
    closed = 4 / math.sqrt(a) * math.acosh(1 / (1 - a * st.xi_limit / b))
    assert st.T_max_exact == pytest.approx(closed, rel=1e-10)
    # the a xi1 term opposes b: the linearised eq. 10 is the conservative one
    assert st.T_max_exact > st.T_max_eq10
    assert st.T_max == st.T_max_eq10


def test_pace_amplitude_grows_with_the_period(robot):
    st = pace_stability(robot)
    T = np.linspace(0.2, 1.5, 14)
    assert np.all(np.diff(st.xi1_max(T)) > 0)
    np.testing.assert_allclose(st.xi1_max_eq10(T), st.pendulum.b * T**2 / 32, rtol=1e-14)
    with pytest.raises(InvalidInput, match="xi_limit"):
        pace_stability(robot, xi_limit=-1.0)
    with pytest.raises(InvalidInput, match="b/a"):
        pace_stability(robot, xi_limit=1.0)  # beyond the saddle: eq. 9 violated


def test_trot_calibrated_on_S0_and_predicting_other_strides(robot):
    st = trot_stability(robot, T_max_at_S0=0.8)
    assert st.T_max(0.0) == pytest.approx(0.8, rel=1e-12)
    T6 = st.T_max(0.06)
    assert 0.0 < T6 < 0.8
    S = np.linspace(0, 0.2, 21)
    assert np.all(np.diff([st.T_max(x) for x in S]) < 0)
    # max_stable_stride inverts T_max(S)
    for T in (0.5, 0.65, 0.75):
        S_T = st.max_stable_stride(T)
        assert S_T > 0
        assert st.T_max(S_T) == pytest.approx(T, rel=1e-10)
    assert st.max_stable_stride(0.81) == -1.0
    # another calibration input moves the whole curve
    assert trot_stability(robot, T_max_at_S0=0.7).T_max(0.06) < T6
    with pytest.raises(InvalidInput, match="T_max_at_S0"):
        trot_stability(robot, T_max_at_S0=0.0)


def test_trot_stability_of_an_uncalibrated_pendulum_says_so(robot):
    st = trot_stability(robot, T_max_at_S0=0.8)
    raw = dataclasses.replace(st, pendulum=dataclasses.replace(st.pendulum, xi_limit=None))
    for call in (lambda: raw.T_max(0.0), lambda: raw.max_stable_stride(0.5)):
        with pytest.raises(InvalidInput, match="not calibrated"):
            call()


def test_gait_stability_limits(robot):
    st = gait_stability(robot)
    assert st.T_max("pace", 0.3) == st.pace.T_max_eq10
    assert st.T_max("trot", 0.06) == st.trot.T_max(0.06)
    assert st.T_max("crawl", 0.1) == math.inf
    assert st.is_stable("pace", 0.8, 0.1) and not st.is_stable("pace", 0.9, 0.0)
    assert st.is_stable("trot", 0.8, 0.0) and not st.is_stable("trot", 0.8, 0.01)
    assert st.max_stable_stride("pace", 0.8) == math.inf
    assert st.max_stable_stride("pace", 0.9) == -1.0
    assert st.max_stable_stride("crawl", 5.0) == math.inf
    # every registered gait has a limit (bound: its pitch pendulum); unknown names are refused
    with pytest.raises(UnknownGait, match="gallop.*valid: bound, crawl, pace, trot"):
        st.T_max("gallop", 0.0)


def test_pace_pendulum_of_any_robot_at_the_neutral_pose(robot):
    from planners.pendulum import pace_pendulum_parameters
    from planners.wholebody import pace_pendulum
    from quadruped_dyn.registry import get_robot

    # Collie-2: the App. B pendulum of its own joint names, at q = neutral (legs straight)
    assert pace_stability(robot).pendulum == pace_pendulum_parameters(robot, None, ("FR", "HR"))
    go2 = get_robot("go2")  # hip roll joints named FR_hip_joint, ...
    st = pace_stability(go2, beyond_saddle="none")
    assert st.pendulum == pace_pendulum(go2, go2.neutral(), ("FR", "HR"))
    assert st.T_max_eq10 == pytest.approx(math.sqrt(32 * st.xi_limit / st.pendulum.b), rel=1e-14)
    # Go2's saddle b/a is below 10 deg: eq. 9 violated, the exact steady amplitude never reaches
    # the limit angle, so no exact T_max (None with the reason), or an error if asked to raise
    assert st.pendulum.saddle < PACE_XI1_LIMIT_PAPER
    assert st.T_max_exact is None and "eq. 9" in st.T_max_exact_reason
    assert st.pendulum.xi1_max(5.0) < st.pendulum.saddle < st.xi_limit
    with pytest.raises(InvalidInput, match="b/a"):
        pace_stability(go2)
    below = pace_stability(go2, xi_limit=0.5 * st.pendulum.saddle, beyond_saddle="none")
    assert below.pendulum.xi1_max(below.T_max_exact) == pytest.approx(below.xi_limit, rel=1e-10)
    assert below.T_max_exact_reason == ""
    with pytest.raises(InvalidInput, match="beyond_saddle"):
        pace_stability(go2, beyond_saddle="maybe")
    with pytest.raises(UnknownLeg, match="XX"):
        pace_stability(go2, support_legs=("FR", "XX"))


def test_point_feet_trot_is_capped_by_the_pace_limit():
    from quadruped_dyn.registry import get_robot

    solo = get_robot("solo12")
    assert solo.sole is None
    st = gait_stability(solo)
    assert st.trot is None and st.trot_reason == TROT_CAP_RULE_POINT_FEET == st.trot_rule
    cap = st.pace.T_max_eq10
    assert st.trot_T_max_at_S0 == cap
    assert st.T_max("trot", 0.0) == st.T_max("trot", 0.3) == cap
    assert st.is_stable("trot", cap, 0.2) and not st.is_stable("trot", 1.01 * cap, 0.0)
    assert st.max_stable_stride("trot", 0.9 * cap) == math.inf
    assert st.max_stable_stride("trot", 1.1 * cap) == -1.0
    with pytest.raises(InvalidInput, match="stride"):
        st.T_max("trot", -0.1)
    with pytest.raises(InvalidInput, match="sole"):
        trot_stability(solo)
    # Solo-12's saddle is above 10 deg: the exact limit exists and exceeds eq. 10's
    assert st.pace.T_max_exact > st.pace.T_max_eq10


def test_trot_stability_default_pair_is_fore_right_and_hind_left(robot):
    st = trot_stability(robot)
    assert st.pendulum.support_legs == ("FR", "HL")
    assert trot_stability(robot, support_legs=("FR", "HL")) == st
    assert gait_stability(robot).trot_T_max_at_S0 == 0.8


def test_every_registered_gait_has_a_criterion_or_a_reason(robot):
    from planners.gaits import GAITS

    st = gait_stability(robot)
    assert set(st.limits) == set(GAITS)
    for name, record in GAITS.items():
        lim = st.limit(name)
        assert lim.gait == name and lim.criterion == record.stability and st.rule(name)
        if record.stability is None:
            assert isinstance(lim, NoCriterion) and record.no_stability_reason in st.rule(name)
        else:
            assert st.T_max(name, 0.0) > 0.0  # Collie-2: every gait is stable somewhere
    assert isinstance(st.limit("bound"), PitchPendulumLimit)
    assert isinstance(st.limit("crawl"), StaticMarginLimit)


def test_bound_maximum_period_from_its_pitch_pendulums(robot):
    from planners.wholebody import bound_pendulum

    st = bound_stability(robot)
    assert st.fore == bound_pendulum(robot, robot.neutral(), ("FR", "FL"))
    assert st.hind == bound_pendulum(robot, robot.neutral(), ("HR", "HL"))
    assert st.xi_limit == PACE_XI1_LIMIT_PAPER  # assumed: pace's experimental limit angle
    b = max(st.fore.b, st.hind.b)
    assert st.T_max == st.T_max_eq10 == pytest.approx(math.sqrt(32 * st.xi_limit / b), rel=1e-14)
    a = st.pendulum.a
    closed = 4 / math.sqrt(a) * math.acosh(1 / (1 - a * st.xi_limit / st.pendulum.b))
    assert st.T_max_exact == pytest.approx(closed, rel=1e-10)
    # the long fore-hind lever: bound must step much faster than pace to stay up
    assert st.T_max < 0.7 * pace_stability(robot).T_max
    gs = gait_stability(robot)
    assert gs.T_max("bound", 0.1) == st.T_max  # stride independent, like pace
    assert gs.is_stable("bound", st.T_max, 0.0) and not gs.is_stable("bound", 1.01 * st.T_max, 0)
    assert gs.max_stable_stride("bound", 0.9 * st.T_max) == math.inf
    assert gs.max_stable_stride("bound", 1.1 * st.T_max) == -1.0
    # its own limit angle, when given, moves only bound's limit
    other = gait_stability(robot, bound_xi_limit=math.radians(5.0))
    assert other.T_max("bound", 0.0) == pytest.approx(st.T_max / math.sqrt(2), rel=1e-14)
    assert other.T_max("pace", 0.0) == gs.T_max("pace", 0.0)
    with pytest.raises(InvalidInput, match="bound_xi_limit"):
        gait_stability(robot, bound_xi_limit=0.0)
    with pytest.raises(InvalidInput, match="b/a"):
        bound_stability(robot, xi_limit=1.0)  # beyond the saddle
    assert bound_stability(robot, xi_limit=1.0, beyond_saddle="none").T_max_exact is None


def test_bound_of_a_robot_with_unequal_fore_and_hind_pendulums():
    from quadruped_dyn.registry import get_robot

    go2 = get_robot("go2")
    st = bound_stability(go2, beyond_saddle="none")
    assert st.fore.b != pytest.approx(st.hind.b, rel=0.01)  # go2's CoM is not centred
    assert st.T_max == min(st.fore.t_max_eq10(st.xi_limit), st.hind.t_max_eq10(st.xi_limit))
    assert st.pendulum.b == max(st.fore.b, st.hind.b)


def test_crawl_is_stable_where_its_static_margin_is_positive(robot):
    from planners.static_margin import static_margin
    from quadruped_dyn.registry import get_robot

    st = gait_stability(robot)
    lim = st.limit("crawl")
    assert lim.margin(0.05) == static_margin(robot, 0.05)
    assert lim.margin(0.05).stable  # Collie-2's soles keep the CoM ~17 mm inside
    assert st.T_max("crawl", 0.05) == math.inf
    assert st.is_stable("crawl", 0.3, 0.05) and st.is_stable("crawl", 30.0, 0.05)
    # stable at every stride the legs can make: the reach, not the stability, bounds the stride
    assert st.max_stable_stride("crawl", 0.8) == math.inf
    assert max(lim.margins) >= 0.25 and all(m.stable for m in lim.margins.values())
    # Solo-12's point feet: at alpha = 0.75 the CoM crosses the diagonal (margin 0): not a static
    # walk at any period or stride
    solo = gait_stability(get_robot("solo12"))
    assert abs(solo.limit("crawl").margin(0.0).margin) < 1e-9
    assert solo.T_max("crawl", 0.0) == 0.0 and not solo.is_stable("crawl", 1.0, 0.0)
    assert solo.max_stable_stride("crawl", 1.0) == -1.0
    with pytest.raises(InvalidInput, match="period"):
        st.is_stable("crawl", 0.0, 0.05)


def test_a_new_record_is_dispatched_by_its_criterion_or_says_why_not(robot):
    from planners.gaits import GaitRecord, RollModel, StabilityCriterion

    # a slower trot (alpha 0.6 by default) reuses the diagonal pendulum with no code here
    slow = GaitRecord(
        name="slowtrot",
        summary="diagonal pairs, longer stance",
        phase_offsets=(0.0, 0.5, 0.5, 0.0),
        duty_factor=0.6,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.DIAGONAL_PENDULUM,
        stability=StabilityCriterion.DIAGONAL_PENDULUM,
    )
    amble = GaitRecord(
        name="amble",
        summary="four-beat, lateral sequence, alpha 0.5",
        phase_offsets=(0.75, 0.5, 0.25, 0.0),
        duty_factor=0.5,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.NONE,
        stability=None,
        no_stability_reason="two- and three-leg support alternate; no pendulum model here",
    )
    st = gait_stability(robot, records=[slow, amble])
    assert set(st.limits) == {"slowtrot", "amble"}
    assert st.T_max("slowtrot", 0.06) == trot_stability(robot).T_max(0.06)
    assert st.rule("amble") == "no stability criterion: " + amble.no_stability_reason
    with pytest.raises(InvalidInput, match="amble has no stability criterion: two- and"):
        st.T_max("amble", 0.0)
    with pytest.raises(InvalidInput, match="no stability criterion"):
        st.is_stable("amble", 0.5, 0.0)
    with pytest.raises(UnknownGait, match="valid: slowtrot, amble"):
        st.T_max("trot", 0.0)


# ---- maximum speed: analytic -------------------------------------------------------------------


def test_robot_values_of_sec5_from_pinocchio(robot):
    p = robot_speed_parameters(robot)
    assert p.J == swing_leg_inertia(robot, "FR")
    # J is the kinetic energy of the leg turning alone about the hip pitch axis: 2 K / w^2
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    v = np.zeros(model.nv)
    v[model.joints[model.getJointId("FR_hip_pitch")].idx_v] = 1.7
    assert 2 * pin.computeKineticEnergy(model, data, q, v) / 1.7**2 == pytest.approx(p.J, rel=1e-12)
    # l: hip pitch axis to sole at q = 0 (legs straight down), along -z
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    for leg in robot.legs:
        hip = data.oMi[model.getJointId(f"{leg}_hip_pitch")].translation
        sole = data.oMf[model.getFrameId(f"{leg}_foot")].translation
        assert leg_length(robot, leg) == pytest.approx(hip[2] - sole[2], rel=1e-14)
        assert (
            swing_torque_limit(robot, leg)
            == model.effortLimit[model.joints[model.getJointId(f"{leg}_hip_pitch")].idx_v]
        )
    with pytest.raises(UnknownLeg, match="XX"):
        leg_length(robot, "XX")


@pytest.mark.parametrize("name", ["go2", "solo12", "anymal_b"])
def test_robot_values_of_sec5_for_any_naming(name):
    from planners.wholebody import leg_length as reach
    from quadruped_dyn.registry import get_robot

    r = get_robot(name)
    for leg in r.legs:
        joint = hip_pitch_joint(r, leg)
        assert joint == r.leg_joints[leg][1]
        assert swing_torque_limit(r, leg) == r.torque_limits[r.actuated_joints.index(joint)]
        assert leg_length(r, leg) == reach(r, leg)
    p = robot_speed_parameters(r)
    assert p.leg == r.legs[0]
    # J = 2 K / w^2 of the fore-right leg turning alone about its hip pitch axis, at neutral
    model, data = r.model, r.model.createData()
    v = np.zeros(model.nv)
    v[model.joints[model.getJointId(hip_pitch_joint(r))].idx_v] = 1.3
    K = pin.computeKineticEnergy(model, data, r.neutral(), v)
    assert 2 * K / 1.3**2 == pytest.approx(p.J, rel=1e-12)
    assert analytic_max_speed(r, T_max=0.7) == max_speed_analysis(p.U_limit, p.J, p.l, 0.7)
    with pytest.raises(UnknownLeg, match="XX"):
        hip_pitch_joint(r, "XX")


def test_analytic_max_speed_is_sec5_on_the_robot_values(robot):
    p = robot_speed_parameters(robot)
    an = analytic_max_speed(robot, T_max=0.8)
    ref = max_speed_analysis(p.U_limit, p.J, p.l, 0.8)
    assert an == ref
    assert an.S_max == pytest.approx(p.U_limit * p.l * 0.8**2 / (48 * p.J), rel=1e-14)
    assert an.type == ("a" if an.S_max <= 2 * p.l else "b")


# ---- maximum speed: bisection ------------------------------------------------------------------


def threshold(limit: float, calls: list):
    def feasible(S: float):
        calls.append(S)
        return S <= limit, "" if S <= limit else f"torque_limit by {S - limit:.3g}"

    return feasible


def test_bisection_brackets_the_largest_feasible_stride():
    calls: list = []
    out = max_feasible_stride(threshold(0.1234, calls), s_max=0.6, tol=1e-3)
    assert out.stride <= 0.1234 < out.upper
    assert out.upper - out.stride <= 1e-3
    assert out.limited_by == "dynamics" and out.failure.startswith("torque_limit")
    assert out.evaluations == len(calls) == 1 + math.ceil(math.log2(0.6 / 1e-3))
    assert 0.0 not in calls  # a feasible stride was found: 0 is not tried


def test_bisection_limits_and_edge_cases():
    out = max_feasible_stride(threshold(1.0, []), s_max=0.6, tol=1e-3)
    assert (out.stride, out.limited_by, out.evaluations) == (0.6, "bracket", 1)
    out = max_feasible_stride(threshold(1.0, []), s_max=0.6, tol=1e-3, s_stable=0.2)
    assert (out.stride, out.limited_by) == (0.2, "stability")
    out = max_feasible_stride(threshold(0.1, []), s_max=0.6, tol=1e-3, s_stable=0.3)
    assert out.limited_by == "dynamics" and out.stride <= 0.1 < out.upper
    calls: list = []
    out = max_feasible_stride(threshold(-1.0, calls), s_max=0.6, tol=1e-3)
    assert (out.stride, out.upper, out.limited_by) == (0.0, 0.0, "dynamics")
    assert calls[-1] == 0.0 and out.evaluations == len(calls) == 2 + math.ceil(math.log2(600))
    assert out.failure == "torque_limit by 1"  # the failure at 0
    calls = []
    out = max_feasible_stride(threshold(1e-4, calls), s_max=0.6, tol=1e-3)  # below tol: 0 is
    assert (out.stride, out.limited_by, calls[-1]) == (0.0, "dynamics", 0.0)  # tried, feasible
    assert 0.0 < out.upper <= 1e-3 and out.failure.startswith("torque_limit")
    out = max_feasible_stride(threshold(1.0, []), s_max=0.6, tol=1e-3, s_stable=-1.0)
    assert (out.stride, out.limited_by, out.evaluations) == (0.0, "unstable", 0)

    def unreachable(S):
        if S > 0.3:
            raise UnreachableTarget("FR", 0.0, (S, 0, 0), "too far")
        return True, ""

    out = max_feasible_stride(unreachable, s_max=0.6, tol=1e-3)
    assert out.stride <= 0.3 < out.upper and "UnreachableTarget" in out.failure
    with pytest.raises(InvalidInput, match="tol"):
        max_feasible_stride(unreachable, s_max=0.6, tol=0.0)
    with pytest.raises(InvalidInput, match="s_max"):
        max_feasible_stride(unreachable, s_max=math.inf, tol=0.1)


def test_max_stride_of_the_full_dynamics(robot):
    # Pace at T = 0.6 s: the bisection's stride is feasible, its upper end is not.
    from quadruped_dyn.analysis.sweep import evaluate_walk, walk_params

    walk = walk_params(
        robot="collie2",
        gait="pace",
        period=0.6,
        stride=0.0,
        samples_per_cycle=40,
        cycles=1,
        mu=0.6,
        objective="joule",
        swing_height=0.03,
    )
    params = max_stride_params(walk, s_max=0.3, tol=0.02)
    out = max_stride_point(params)
    assert out["limited_by"] == "dynamics"
    assert 0.0 < out["stride"] < out["upper"] <= out["stride"] + 0.02
    assert evaluate_walk({**walk, "stride": out["stride"]}).summary.feasible
    assert not evaluate_walk({**walk, "stride": out["upper"]}).summary.feasible
    assert out["speed"] == pytest.approx(out["stride"] / (0.5 * 0.6), rel=1e-14)
    assert out["P"] > 0
    # the swing torque of eq. 12 alone allows more: the full dynamics is stricter than eq. 13
    p = robot_speed_parameters(robot)
    assert out["stride"] < p.U_limit * p.l * 0.6**2 / (48 * p.J)


# ---- energy fit ---------------------------------------------------------------------------------


def grid(seed: int = 0):
    rng = np.random.default_rng(seed)
    T, V = np.meshgrid(np.linspace(0.4, 1.0, 7), np.linspace(0.04, 0.24, 6), indexing="ij")
    c = np.array([30.0, 0.05, 900.0, 40.0]) * rng.uniform(0.5, 1.5, 4)
    return V.ravel(), T.ravel(), c


def test_fit_recovers_exact_coefficients():
    V, T, c = grid()
    P = energy_model_features(V, T) @ c
    fit = fit_energy_model(V, T, P)
    np.testing.assert_allclose([fit.coefficients[k] for k in COEFFICIENTS], c, rtol=1e-9)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert fit.rel_rms < 1e-10 and fit.max_rel_error < 1e-9
    assert fit.active_bounds == ()
    np.testing.assert_allclose(fit.predict(V, T), P, rtol=1e-9)


def test_fit_with_noise_reports_its_goodness():
    V, T, c = grid(1)
    rng = np.random.default_rng(2)
    P = energy_model_features(V, T) @ c * (1 + 0.05 * rng.standard_normal(V.size))
    fit = fit_energy_model(V, T, P)
    model = fit.predict(V, T)
    r2 = 1 - np.sum((model - P) ** 2) / np.sum((P - P.mean()) ** 2)
    assert fit.r2 == pytest.approx(r2, rel=1e-12)
    assert 0.8 < fit.r2 < 1.0
    assert fit.rel_rms == pytest.approx(np.sqrt(np.mean(((model - P) / P) ** 2)), rel=1e-12)
    assert 0.02 < fit.rel_rms < 0.08


def test_fit_keeps_coefficients_non_negative():
    V, T, _ = grid()
    P = 50.0 / V - 200.0 * T**2 * V  # exact eq. 23 with C_sp = -200 < 0
    X = energy_model_features(V, T)
    free = np.linalg.lstsq(X / P[:, None], np.ones_like(P), rcond=None)[0]
    assert free[2] == pytest.approx(-200.0, rel=1e-8)  # unconstrained, the term goes negative
    fit = fit_energy_model(V, T, P)
    assert all(x >= 0 for x in fit.coefficients.values())
    assert "C_sp" in fit.active_bounds
    assert fit.r2 < 1.0


def test_constancy_check_detects_varying_coefficients():
    V, T, c = grid(3)
    X = energy_model_features(V, T)
    exact = constancy_check(V, T, X @ c)
    assert np.nanmax(list(exact["max_rel_deviation"].values())) < 1e-8
    assert set(exact["subfits"]) == {"T_low", "T_high", "V_low", "V_high"}
    drift = X @ c * (1 + 2.0 * (T - 0.7))  # every coefficient grows with T
    varying = constancy_check(V, T, drift)
    assert np.nanmax(list(varying["max_rel_deviation"].values())) > 0.1


def test_t_opt_of_the_model_is_the_minimum_of_P():
    V, T, c = grid(4)
    fit = fit_energy_model(V, T, energy_model_features(V, T) @ c)
    for speed in (0.05, 0.1, 0.2):
        T_opt = t_opt_model(fit, speed)

        def P(x, speed=speed):
            return float(fit.predict(speed, x)[0])

        h = 1e-5
        dP = (P(T_opt + h) - P(T_opt - h)) / (2 * h)
        assert abs(dP) < 1e-6 * P(T_opt)
        assert P(T_opt) < P(0.9 * T_opt) and P(T_opt) < P(1.1 * T_opt)
    with pytest.raises(InvalidInput, match="speed"):
        t_opt_model(fit, 0.0)


def test_t_opt_on_a_grid():
    T = np.array([0.9, 0.5, 0.7, 0.6, 0.8])
    P = 3.0 * (T - 0.66) ** 2 + 1.0
    T_opt, interior = t_opt_grid(T, P)
    assert interior and T_opt == pytest.approx(0.66, rel=1e-12)
    T_opt, interior = t_opt_grid(T, -T)
    assert (T_opt, interior) == (0.9, False)
    T_opt, interior = t_opt_grid(T, np.where(T < 0.7, np.nan, P))  # NaN: infeasible
    assert (T_opt, interior) == (0.7, False)
    assert math.isnan(t_opt_grid(T, np.full(5, np.nan))[0])


def test_fit_rejects_bad_grids():
    V, T, c = grid()
    P = energy_model_features(V, T) @ c
    with pytest.raises(InvalidInput, match="at least 4"):
        fit_energy_model(V[:3], T[:3], P[:3])
    with pytest.raises(InvalidInput, match="P"):
        fit_energy_model(V, T, np.where(np.arange(P.size) == 2, np.nan, P))
    with pytest.raises(InvalidInput, match="speeds"):
        fit_energy_model(-V, T, P)
    with pytest.raises(InvalidInput, match="shape"):
        fit_energy_model(V, T, P[:-1])


def test_static_margins_are_kept_per_stride_and_bounded(robot, monkeypatch):
    """A stride's margin is computed once and kept (the same object again), at most
    MAX_KEPT_MARGINS of them, the least recently asked forgotten first; a forgotten stride's
    margin computed again is the fresh computation's."""
    from planners.static_margin import static_margin
    from quadruped_dyn.analysis.criteria import stability

    computed = []

    def counting(*args, **kwargs):
        computed.append(args[1])
        return static_margin(*args, **kwargs)

    monkeypatch.setattr(stability, "static_margin", counting)
    monkeypatch.setattr(stability, "MAX_KEPT_MARGINS", 2)
    lim = gait_stability(robot).limit("crawl")
    first = lim.margin(0.02)
    assert lim.margin(0.02) is first and lim.is_stable(0.5, 0.02) and computed == [0.02]
    lim.margin(0.04)
    lim.margin(0.02)  # 0.02 is now the most recently asked: 0.04 goes first
    lim.margin(0.06)
    assert list(lim.margins) == [0.02, 0.06] and computed == [0.02, 0.04, 0.06]
    again = lim.margin(0.04)
    assert computed == [0.02, 0.04, 0.06, 0.04] and list(lim.margins) == [0.06, 0.04]
    assert again == static_margin(robot, 0.04)  # every field, exactly

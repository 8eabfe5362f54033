"""Registered quadrupeds through one pipeline: loading, standing, a trot cycle, comparison."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planners.pendulum import pace_pendulum_parameters
from planners.swing import max_speed_analysis
from planners.wholebody import (
    WalkSpec,
    check_walkable,
    leg_length,
    line_moment,
    pace_pendulum,
    plan_and_solve,
    standing_configuration,
)
from quadruped_dyn import (
    InvalidInput,
    InvalidURDF,
    Robot,
    UnknownFrame,
    UnknownRobot,
    compute_terms,
    get_robot,
    solve_torques,
)
from quadruped_dyn.analysis.criteria.compare import FROUDE, _fit_t_opt, compare_robots, format_table
from quadruped_dyn.analysis.criteria.posture import own_posture
from quadruped_dyn.registry import FAILED_ROBOTS, PENDING, ROBOTS
from quadruped_dyn.robots_erd import example_robot_data_robot, example_robot_data_share

ERD = sorted(name for name in ROBOTS if name != "collie2")
ALL = ["collie2", *ERD]


@pytest.fixture(scope="module")
def robots():
    return {name: get_robot(name) for name in ALL}


def _stance(robot, flags):
    return tuple(np.array(robot.legs)[flags])


def _eom_residual(robot, q, v, a, stance, u, wrench):
    """|A a − C u − g − Eᵀ f| recomputed from the engine's terms (eq. 2)."""
    terms = compute_terms(robot, q, v, stance=stance)
    f = np.concatenate(
        [wrench[robot.leg_index(leg)][list(_components(robot))] for leg in terms.stance]
    )
    r = terms.A @ a - terms.C @ u - terms.g - (terms.E.T @ f if terms.m else 0.0)
    return float(np.max(np.abs(r))), terms


def _components(robot):
    return {"point": (0, 1, 2), "paper": (0, 1, 2, 3, 4), "flat": tuple(range(6))}[
        robot.contact_model
    ]


def test_registry_lists_what_loads_and_why_not():
    assert {"collie2", "a1", "go2", "laikago", "solo12", "anymal_b", "b1", "go1", "hyq"} <= set(
        ROBOTS
    )
    for name in ("solo", "quadruped", *PENDING):
        assert FAILED_ROBOTS[name]
    with pytest.raises(UnknownRobot, match="solo12"):
        get_robot("no_such_robot")


@pytest.mark.parametrize("name", sorted(PENDING))
def test_pending_robots_are_refused_by_the_urdf_reader(name):
    # a real (0.16 kg) link with an impossible inertia: refused, with the link named
    with pytest.raises(InvalidURDF, match="depth_camera.*triangle inequality"):
        PENDING[name].build()


@pytest.mark.parametrize("name", ERD)
def test_erd_robot_description(robots, name):
    robot = robots[name]
    assert robot.base == "free_flyer" and robot.legs == ("FR", "HR", "FL", "HL")
    assert robot.contact_model == "point" and robot.sole is None
    assert robot.k == 12 and all(len(robot.leg_joints[leg]) == 3 for leg in robot.legs)
    assert robot.package_dirs == (str(example_robot_data_share()),)
    # role order: fore legs ahead of hind legs, right legs at negative y
    feet = np.array([p.translation for p in robot.foot_placements(robot.neutral())])
    assert feet[0, 0] > 0 > feet[1, 0] and feet[2, 0] > 0 > feet[3, 0]
    assert feet[0, 1] < 0 < feet[2, 1] and feet[1, 1] < 0 < feet[3, 1]
    # torque limits: the URDF effort, or a documented assumed value, never 0 or a placeholder
    assert np.all(robot.torque_limits > 0) and np.all(robot.torque_limits <= 500)
    effort = np.array(robot.model.effortLimit)[robot.actuated_v_idx]
    np.testing.assert_array_equal(effort, robot.torque_limits)
    assert all(m.assumed for m in robot.motors)  # no published R, G, K for these robots
    np.testing.assert_allclose(
        robot.joule_weights,
        [m.resistance / (m.gear_ratio * m.torque_constant) ** 2 for m in robot.motors],
        rtol=1e-15,
    )


def test_solo12_placeholder_limits_are_replaced(robots):
    solo = robots["solo12"]
    spec = ROBOTS["solo12"]
    assert set(spec.assumed_torque_limits) == set(solo.actuated_joints)
    np.testing.assert_allclose(solo.torque_limits, 0.025 * 9 * 12, rtol=1e-12)
    np.testing.assert_allclose(solo.joule_weights, 1.0 / (9 * 0.025) ** 2, rtol=1e-12)


def test_leg_length_is_the_sagittal_reach(robots):
    # go2: thigh and calf of 0.213 m, straight at zero
    assert leg_length(robots["go2"]) == pytest.approx(0.426, rel=1e-12)
    # solo12: 0.16 + 0.16 m in the sagittal plane; the zero-pose distance adds lateral offsets
    solo = robots["solo12"]
    assert leg_length(solo) == pytest.approx(0.32, rel=1e-12)
    data = solo.model.createData()
    pin.framesForwardKinematics(solo.model, data, solo.neutral())
    d = data.oMf[solo.foot_frame_ids[0]].translation - data.oMi[solo.joint_id("FR_HFE")].translation
    assert np.linalg.norm(d) > 0.32 + 1e-3
    assert leg_length(robots["collie2"]) == pytest.approx(0.3, rel=1e-12)


@pytest.mark.parametrize("name", ALL)
def test_standing_posture_and_knees(robots, name):
    robot = robots[name]
    q = standing_configuration(robot)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    l_ = leg_length(robot)
    for i, leg in enumerate(robot.legs):
        joints = robot.leg_joints[leg]
        hip = data.oMi[robot.joint_id(joints[1])].translation
        knee = data.oMi[robot.joint_id(joints[2])].translation
        foot = data.oMf[robot.foot_frame_ids[i]].translation
        assert abs(foot[2]) < 1e-10 and hip[2] == pytest.approx(0.85 * l_, abs=1e-10)
        # the knee lies ahead of (forward) or behind (backward) the hip-foot line
        s = (knee[2] - hip[2]) / (foot[2] - hip[2])
        ahead = knee[0] > hip[0] + s * (foot[0] - hip[0])
        assert ahead == robot.knee_forward[leg], (leg, ahead)


@pytest.mark.parametrize("name", ALL)
def test_standing_torques_satisfy_eom(robots, name):
    robot = robots[name]
    q = standing_configuration(robot)
    zero = np.zeros(robot.nv)
    sol = solve_torques(robot, q, zero, zero, stance=robot.legs, mu=0.6)
    assert sol.status == "solved"
    res, _ = _eom_residual(robot, q, zero, zero, robot.legs, sol.u, sol.wrench)
    # ProxSuite's tolerance on eq. (3) mapped through A: well below 1e-6 of the weight
    assert res < 1e-6 * robot.mass * 9.81
    assert np.sum(sol.wrench[:, 2]) == pytest.approx(robot.mass * 9.81, rel=1e-6)


@pytest.mark.parametrize("name", ALL)
def test_one_trot_cycle(robots, name):
    """A gentle trot scaled with the leg: stance feet exact, every sample solved, eq. (2) holds.

    Point feet need the balancing sway (roll="pendulum"): two diagonal point contacts exert no
    moment about the line through them, so the level-body trot is not realisable; the planned
    sway makes that moment vanish (planners.wholebody.line_moment), the QP then finds torques.
    """
    robot = robots[name]
    l_ = leg_length(robot)
    T = 0.8 * math.sqrt(l_ / 0.3)
    spec = WalkSpec(
        gait="trot",
        period=T,
        stride=0.1 * l_ / 0.3,
        samples_per_cycle=24,
        cycles=1,
        swing_height=0.1 * l_,
    )
    res = plan_and_solve(robot, spec, mu=0.6)
    plan = res.plan
    worst = 0.0
    for i in range(len(plan.t)):
        stance = _stance(robot, plan.contact[i])
        terms = compute_terms(robot, plan.q[i], plan.v[i], stance=stance)
        worst = max(
            worst,
            float(np.max(np.abs(terms.E @ plan.v[i]))),
            float(np.max(np.abs(terms.E @ plan.a[i] + terms.h))),
        )
        sol = res.solution.solutions[i]
        assert sol.feasible, sol.violations
        r, _ = _eom_residual(robot, plan.q[i], plan.v[i], plan.a[i], stance, sol.u, sol.wrench)
        assert r < 1e-6 * robot.mass * 9.81
        assert sol.eom_residual < 1e-6 * robot.mass * 9.81
        assert np.all(np.abs(sol.u) <= robot.torque_limits * (1 + 1e-6))
        if robot.contact_model == "point" and len(stance) == 2:
            # the balance is exact on the samples: no moment about the support line
            m = line_moment(robot, plan.q[i], plan.v[i], plan.a[i], stance)
            assert abs(m) < 1e-8 * robot.mass * 9.81 * l_
    assert worst < 1e-8
    assert res.summary.feasible, res.summary.describe()


@pytest.mark.parametrize("name", ["solo12", "go2"])
def test_point_feet_without_roll_are_not_realisable(robots, name):
    """Sec. 3.2 for point feet: the same trot with the roll motion switched off asks for a
    moment about the support line that nothing can supply; the QP names the body dynamics."""
    robot = robots[name]
    l_ = leg_length(robot)
    spec = WalkSpec(
        gait="trot",
        period=0.8 * math.sqrt(l_ / 0.3),
        stride=0.1 * l_ / 0.3,
        samples_per_cycle=24,
        cycles=1,
        swing_height=0.1 * l_,
        roll="none",
    )
    res = plan_and_solve(robot, spec, mu=0.6)
    assert not res.summary.feasible
    assert "dynamics" in {f["condition"] for f in res.summary.failures}


def test_generic_pace_pendulum_matches_named_patterns(robots):
    go2 = robots["go2"]
    q = standing_configuration(go2)
    ours = pace_pendulum(go2, q, ("FR", "HR"))
    direct = pace_pendulum_parameters(
        go2.model, q, ("FR", "RR"), hip_roll_joint="{leg}_hip_joint", foot_frame="{leg}_foot"
    )
    for key in ("J", "a", "b", "m1", "p1", "l1", "J1", "m2", "p2"):
        assert getattr(ours, key) == pytest.approx(getattr(direct, key), rel=1e-12)
    assert go2.model.names[go2.joint_id("FR_hip_joint")] == "FR_hip_joint"  # model untouched


def test_user_urdf_errors():
    path = example_robot_data_robot("go2_description", "urdf", "go2.urdf")
    with pytest.raises(UnknownFrame, match="FR_foot"):
        Robot.from_urdf(path, legs={"FR": "FR_toe", "HR": "RR_foot"})
    solo8 = Robot.from_urdf(
        example_robot_data_robot("solo_description", "robots", "solo.urdf"),
        legs={leg: f"{leg}_FOOT" for leg in ("FR", "HR", "FL", "HL")},
    )
    with pytest.raises(InvalidInput, match="2 joints"):
        check_walkable(solo8)
    with pytest.raises(InvalidInput, match="4 legs"):
        check_walkable(Robot.from_urdf(path, legs={"FR": "FR_foot", "HR": "RR_foot"}))
    with pytest.raises(InvalidURDF, match="robot folders"):
        example_robot_data_robot("nope_description", "robot.urdf")


def test_fit_t_opt_recovers_eq23_minimum():
    c = np.array([0.02, 0.001, 0.5, 0.3])  # C_sw V, C_up / V, C_sp V, C_body / V at fixed V
    T = np.linspace(0.3, 1.0, 6)
    P = c[0] / T**2 + c[1] / T**4 + c[2] * T**2 + c[3]
    T_opt, P_opt = _fit_t_opt(T, P)
    # dP/dT = 0: -2 c0/T^3 - 4 c1/T^5 + 2 c2 T = 0  <=>  c2 T^6 - c0 T^2 - 2 c1 = 0
    roots = np.roots([c[2], 0, 0, 0, -c[0], 0, -2 * c[1]])
    exact = float(max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0))
    assert abs(T_opt - exact) <= (T[-1] - T[0]) / 2000  # the minimisation grid's spacing
    P_exact = c[0] / exact**2 + c[1] / exact**4 + c[2] * exact**2 + c[3]
    assert P_opt == pytest.approx(P_exact, rel=1e-6)


def test_compare_robots(robots):
    rows = compare_robots([robots["collie2"], robots["solo12"]], quick=True)
    collie, solo = rows
    for row, robot in zip(rows, (robots["collie2"], robots["solo12"]), strict=True):
        q = own_posture(robot).q  # each robot in its own standing posture (criteria.posture)
        pend = pace_pendulum(robot, q, ("FR", "HR"))
        assert row["pace_T_max_eq10"] == pytest.approx(math.sqrt(32 * math.radians(10) / pend.b))
        ms = max_speed_analysis(
            row["U_limit"], row["J_swing"], row["leg_length"], row["T_max_eq14"]
        )
        assert row["V_Gmax"] == pytest.approx(ms.V_Gmax, rel=1e-12)
        assert row["speed"] == pytest.approx(math.sqrt(FROUDE * 9.81 * row["leg_length"]), rel=1e-3)
        assert len(row["P"]) == 4
    assert collie["trot_T_max"] is not None and solo["trot_T_max"] is None
    assert solo["torque_limits_assumed"] and solo["motors_assumed"]
    assert not collie["motors_assumed"]
    # point feet trot with the balancing sway: every period feasible, an energy optimum found
    assert solo["trot_feasible"] == "4/4" and solo["T_opt"] is not None
    assert np.all(np.isfinite(solo["P"])) and solo["P_opt"] <= np.min(solo["P"]) * (1 + 1e-9)
    table = format_table(rows)
    assert table.count("\n| ") >= 2 and "| collie2 |" in table and "| solo12 |" in table
    assert "torque limits assumed" in table
    with pytest.raises(InvalidInput):
        compare_robots([])

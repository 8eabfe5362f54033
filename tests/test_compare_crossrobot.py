"""The cross-robot comparison: own postures, full-dynamics V_Gmax, Froude numbers, borrowed inputs.

The full-dynamics maximum speed of a row is checked by re-solving the walk at the stride found
(feasible) and one bisection tolerance above it (infeasible), independently of the bisection; the
posture's hip height is re-measured by forward kinematics.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planners.gaits import make_gait, walking_speed
from planners.wholebody import leg_length
from quadruped_dyn.analysis.criteria.compare import (
    FROUDE,
    FROUDE_WALK_LIMIT,
    FULL_SPEED_GAITS,
    format_table,
    full_speed,
)
from quadruped_dyn.analysis.criteria.posture import own_posture, srdf_standing_height
from quadruped_dyn.analysis.report import ReportSettings
from quadruped_dyn.analysis.report.points import comparison, report_walk
from quadruped_dyn.analysis.sweep import evaluate_walk
from quadruped_dyn.registry import get_robot, get_robot_spec

SETTINGS = ReportSettings.quick(robot="go1", periods=(0.6,))


@pytest.fixture(scope="module")
def go1_row(tmp_path_factory):
    c = comparison(
        ("go1",),
        quick=True,
        directory=tmp_path_factory.mktemp("cmp"),
        workers=1,
        scheduler=None,
        progress=False,
        settings=SETTINGS,
    )
    assert c.table == format_table(c.rows)
    return c.rows[0]


def _hip_minus_foot(robot, q) -> np.ndarray:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    hips = [data.oMi[robot.joint_id(robot.leg_joints[leg][1])].translation for leg in robot.legs]
    feet = [data.oMf[f].translation for f in robot.foot_frame_ids]
    return np.array(hips) - np.array(feet)


def test_postures_are_each_robots_own():
    go1 = get_robot("go1")
    p = own_posture(go1)
    h, path = srdf_standing_height(go1, get_robot_spec("go1").urdf())
    assert path.name == "go1.srdf" and p.hip_height == h == p.walk_hip_height
    d = _hip_minus_foot(go1, p.q)
    np.testing.assert_allclose(d[:, 2], h, atol=1e-6)  # the IK's tolerance
    assert 0.5 * leg_length(go1) < h < 0.7 * leg_length(go1)  # knees bent, as Go1 stands
    collie2 = get_robot("collie2")
    c = own_posture(collie2)
    assert np.array_equal(c.q, collie2.neutral()) and c.walk_hip_height is None
    np.testing.assert_allclose(_hip_minus_foot(collie2, c.q)[:, 2], 0.3, rtol=1e-12)


def test_full_dynamics_v_gmax_resolves_at_the_found_stride(go1_row):
    row = go1_row
    robot = get_robot("go1")
    assert row["V_Gmax_full"] is not None and row["V_Gmax_full_gait"] in FULL_SPEED_GAITS
    T, S, gait = row["V_Gmax_full_T"], row["V_Gmax_full_S"], row["V_Gmax_full_gait"]
    alpha = make_gait(gait).duty_factor
    assert row["V_Gmax_full"] == pytest.approx(float(walking_speed(S, T, alpha)), rel=1e-12)
    g = -robot.model.gravity.linear[2]
    assert row["Fr_full"] == pytest.approx(row["V_Gmax_full"] ** 2 / (g * row["leg_length"]))
    h = own_posture(robot).walk_hip_height
    assert row["walk_hip_height"] == h
    at = evaluate_walk(report_walk(SETTINGS, gait, T, S, h))
    assert at.summary.feasible
    if row["V_Gmax_full_limited_by"] == "dynamics":
        above = evaluate_walk(report_walk(SETTINGS, gait, T, S + SETTINGS.stride_tol, h))
        assert not above.summary.feasible
    # the other gait's best is not faster
    others = [v for v in row["V_Gmax_full_by_gait"].values() if v is not None]
    assert max(others) == row["V_Gmax_full"]


def test_every_speed_has_its_froude_number_and_eq17_beyond_a_walk_says_why(go1_row):
    row = go1_row
    g = 9.81
    l_ = row["leg_length"]
    assert row["Fr_max"] == pytest.approx(row["V_Gmax"] ** 2 / (g * l_), rel=1e-12)
    assert row["froude"] == FROUDE and row["speed"] == pytest.approx(math.sqrt(FROUDE * g * l_))
    # Go1's swing-leg bound is far beyond a walk: marked as not applicable, with the reason
    assert row["Fr_max"] > FROUDE_WALK_LIMIT > row["Fr_full"]
    assert "Fr = " in row["not_applicable"]["V_Gmax_eq17"]
    assert "point feet" in row["not_applicable"]["trot_stability"]
    assert any("xi1limit = 10°" in b for b in row["borrowed"])
    table = format_table([row])
    assert "borrowed from Collie-2: xi1limit" in table and "does not apply (V_Gmax_eq17)" in table


def test_full_speed_without_a_feasible_stride_gives_the_reason():
    res = {
        ("trot", 0.6): {"stride": 0.0, "P": math.nan, "speed": 0.0, "limited_by": "dynamics",
                        "failure": "friction FR by 2"},
        ("pace", 0.6): {"stride": 0.0, "P": math.nan, "speed": 0.0, "limited_by": "unstable",
                        "failure": ""},
    }  # fmt: skip
    out = full_speed({"leg_length": 0.4}, res, 9.81)
    assert out["V_Gmax_full"] is None and out["Fr_full"] is None
    assert (
        "friction FR by 2" in out["V_Gmax_full_failure"]
        and "unstable" in out["V_Gmax_full_failure"]
    )
    assert out["V_Gmax_full_by_gait"] == {"trot": None, "pace": None}


def test_walk_params_carry_a_hip_height_only_when_given():
    from quadruped_dyn.analysis.sweep import walk_params
    from quadruped_dyn.exceptions import InvalidInput

    kw = dict(robot="collie2", gait="trot", period=0.6, stride=0.05, samples_per_cycle=40,
              cycles=1, mu=0.6, objective="joule", swing_height=0.03)  # fmt: skip
    assert "hip_height" not in walk_params(**kw)  # the keys of the points made before it
    assert walk_params(**kw, hip_height=0.25)["hip_height"] == 0.25
    with pytest.raises(InvalidInput, match="hip_height"):
        walk_params(**kw, hip_height=-0.1)

"""Every registered robot × trot, pace, bound, crawl, at Froude-scaled periods and strides.

Each case is planned and solved (40 samples, one cycle) at the report's quick grid point T = 0.6 s,
V_G = 0.12 m/s of Collie-2, scaled to the robot (periods and speeds × sqrt(l / 0.3 m), swing
height × l / 0.3 m: ``quadruped_dyn.analysis.report.settings.scaled_settings``), μ = 0.6. Then:

* every feasible sample passes an independent check from the trajectory alone, with Pinocchio's
  own algorithms: the full equations of motion ``rnea(q, v, a) = S u + Σ J_footᵀ w`` (eq. 2), the
  stance feet at rest, unilateral contact, the exact friction cone, the centre of pressure in the
  sole (point feet: no moment), no wrench on a swinging foot, |u| <= limit;
* every infeasible sample carries NaN torques and at least one failure naming its condition, its
  leg and a positive amount, and the conditions are the ones the physics predicts (docs/gaits.md,
  "Robot × gait matrix", gives the table and the reasons);
* the outcome of every case (feasible or which conditions fail) is asserted.

The crawl is planned with ``roll="shift"`` (the centre-of-mass shift into each support triangle,
:mod:`planners.shift`, point feet only; for the other gaits ``"shift"`` is ``"pendulum"``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planners.gaits import make_gait, stride_for_speed
from planners.static_margin import plan_margin
from planners.wholebody import WalkSpec, line_moment, plan_and_solve
from quadruped_dyn.analysis.report.settings import ReportSettings, grid_scale, scaled_settings
from quadruped_dyn.analysis.sweep import cached_robot
from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.registry import robot_names
from quadruped_dyn.robot import CONTACT_COMPONENTS
from quadruped_dyn.torques import solve_sequence

ROBOTS = robot_names()
GAITS = ("trot", "pace", "bound", "crawl")
MU = 0.6
SAMPLES = 40

# The outcome at μ = 0.6: None = every sample feasible, else the set of violated conditions.
# Bound on point feet: the fore-aft balancing sway puts the centre of pressure on the support line,
# but at the support exchange the centre of mass is (d + S/2) from the new line (d half the
# fore-hind foot distance), so the floor force must lean by about (d + S/2)/h: more than μ = 0.6
# for every point-foot robot (0.59-0.86 from the plan alone, the swing legs add the rest);
# B1 and HyQ also exceed their hip pitch torque limits. Collie-2's bound is planned level (its
# pitch pendulum is not planned): centre of pressure and hip pitch torque. Pace on ANYmal-B and
# Solo-12: friction at the support exchange of the lateral sway. Collie-2's crawl: one sample of
# each hip pitch asks 0.069 N·m beyond its 1.15 N·m limit.
BOUND_POINT = {"friction", "unilateral"}
EXPECTED: dict[tuple[str, str], set[str] | None] = {
    **{(r, g): None for r in ROBOTS for g in GAITS},
    **{(r, "bound"): BOUND_POINT for r in ROBOTS if r != "collie2"},
    ("b1", "bound"): BOUND_POINT | {"torque_limit"},
    ("hyq", "bound"): BOUND_POINT | {"torque_limit"},
    ("collie2", "bound"): {"cop_x", "cop_y", "friction", "torque_limit", "unilateral"},
    ("anymal_b", "pace"): {"friction"},
    ("solo12", "pace"): {"friction"},
    ("collie2", "crawl"): {"torque_limit"},
}


def _spec(name: str, gait: str) -> WalkSpec:
    """The quick grid's T = 0.6 s, V_G = 0.12 m/s of Collie-2, Froude-scaled to the robot."""
    quick = scaled_settings(
        ReportSettings(periods=(0.6,), speeds=(0.12,), samples_per_cycle=SAMPLES, cycles=1),
        grid_scale(name),
    )
    T, V = quick.periods[0], quick.speeds[0]
    alpha = make_gait(gait).duty_factor
    return WalkSpec(
        gait=gait,
        period=T,
        stride=float(stride_for_speed(V, T, alpha)),
        samples_per_cycle=SAMPLES,
        cycles=1,
        swing_height=quick.swing_height,
        roll="shift",
    )


def _check_feasible_samples(robot, plan, sol, mu: float) -> float:
    """Independent check of every feasible sample of a plan and its torque solution (from the
    arrays alone); returns the worst residual of the equations of motion relative to m g."""
    model = robot.model
    data = model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    rows = list(CONTACT_COMPONENTS[robot.contact_model])
    v_idx = [model.joints[model.getJointId(j)].idx_v for j in robot.actuated_joints]
    sole = robot.sole
    weight = robot.mass * 9.81
    worst = 0.0
    for i in np.flatnonzero(sol.feasible):
        q, v, a, u, w = plan.q[i], plan.v[i], plan.a[i], sol.u[i], sol.wrench[i]
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= robot.torque_limits * (1 + 1e-9))
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        tau = np.zeros(model.nv)
        tau[v_idx] = u
        for j, fid in enumerate(robot.foot_frame_ids):
            tau += pin.computeFrameJacobian(model, data, q, fid, lwa).T @ w[j]
            if not plan.contact[i, j]:
                assert np.all(w[j] == 0.0), f"sample {i}: wrench on swinging leg {j}"
                continue
            vel = pin.getFrameVelocity(model, data, fid, lwa).vector[rows]
            acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector[rows]
            assert np.max(np.abs(vel)) < 1e-8 and np.max(np.abs(acc)) < 1e-8
            fx, fy, fz, mx, my, mz = w[j]
            tol = 1e-7 * weight  # the QP's tolerance on its unit-scaled rows, in newtons
            assert fz >= -tol
            assert np.hypot(fx, fy) <= mu * fz + tol  # inside the exact cone (pyramid inscribed)
            if sole is None:
                assert max(abs(mx), abs(my), abs(mz)) <= tol  # a point foot takes no moment
            else:
                hx, hy = sole
                assert abs(mx) <= hy * fz + tol and abs(my) <= hx * fz + tol
        resid = pin.rnea(model, data, q, v, a) - tau
        worst = max(worst, float(np.max(np.abs(resid))) / weight)
    return worst


def _check_infeasible_samples(res) -> set[str]:
    """Every infeasible sample: NaN torques and a named condition, leg and positive amount."""
    bad = np.flatnonzero(~res.solution.feasible)
    assert np.all(np.isnan(res.trajectory.u[bad]))
    by_sample: dict[int, list[dict]] = {}
    for f in res.summary.failures:
        by_sample.setdefault(int(f["sample"]), []).append(f)
    assert set(by_sample) == set(bad.tolist())
    for f in res.summary.failures:
        assert f["condition"] and f["value"] > 0
        assert f["leg"] in res.plan.gait.legs or f["condition"] == "dynamics"
    return {f["condition"] for f in res.summary.failures}


_RESULTS: dict[tuple[str, str], object] = {}


def _result(name: str, gait: str):
    """The case planned and solved once per test session (the bound test re-solves its plan)."""
    if (name, gait) not in _RESULTS:
        _RESULTS[(name, gait)] = plan_and_solve(cached_robot(name), _spec(name, gait), mu=MU)
    return _RESULTS[(name, gait)]


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("name", ROBOTS)
def test_every_sample_is_checked_or_diagnosed(name, gait):
    robot = cached_robot(name)
    res = _result(name, gait)
    assert res.trajectory.meta.sole == robot.sole and res.trajectory.meta.mu == MU
    eom = _check_feasible_samples(robot, res.plan, res.solution, MU)
    # ProxSuite meets the unit-scaled rows of eq. (3) to ~1e-10; on the full equations that is
    # ~1e-8 of the weight (tests/test_trajectory_meta.py measured 3e-8 on Collie-2)
    assert eom < 1e-7
    conditions = _check_infeasible_samples(res)
    if gait == "crawl":
        # at α = 0.75 a support change swaps two triangles that share only the diagonal, so on
        # point feet no centre-of-mass path has a positive static margin (the shifted one
        # neither): the shifted crawl is balanced dynamically, its zero-moment point inside every
        # triangle; Collie-2's soles leave a margin of about 17 mm
        margin = plan_margin(robot, res.plan).margin
        assert margin <= 1e-12 if robot.sole is None else margin > 0.01
    expected = EXPECTED[(name, gait)]
    if expected is None:
        assert res.summary.feasible, res.summary.describe()
    else:
        assert not res.summary.feasible
        assert "dynamics" not in conditions  # the balance holds: only the limits fail
        assert conditions <= expected, res.summary.describe()
        assert conditions & expected, res.summary.describe()
        lines = res.summary.describe().splitlines()
        assert all(" on " in line and "worst" in line for line in lines[1:-1] if "more" not in line)


@pytest.mark.parametrize("name", ["go2", "solo12"])
def test_bound_on_point_feet_is_feasible_where_friction_allows(name):
    """With μ = 1.2 (above the lean (d + S/2)/h at the exchange) the balanced bound is feasible,
    every sample passes the independent check, and the moment about each support line vanishes."""
    robot = cached_robot(name)
    plan = _result(name, "bound").plan
    sol = solve_sequence(
        robot, plan.q, plan.v, plan.a, plan.contact, settings=ContactSettings(mu=1.2)
    )
    assert np.all(sol.feasible), sol.failures()
    assert _check_feasible_samples(robot, plan, sol, 1.2) < 1e-7
    legs = np.array(robot.legs)
    scale = robot.mass * 9.81 * 0.3
    for i in range(len(plan.t)):
        stance = tuple(legs[plan.contact[i]])
        assert len(stance) == 2 and {s[0] for s in stance} in ({"F"}, {"H"})
        assert abs(line_moment(robot, plan.q[i], plan.v[i], plan.a[i], stance)) < 1e-8 * scale
    # the sway is fore-aft: the base's lateral position stays on the line of the walk
    assert np.max(np.abs(plan.q[:, 1])) < 1e-12
    assert np.ptp(plan.q[:, 0] - plan.speed * plan.t) > 0.05


def test_four_foot_phases_get_the_smoothest_balancing_sway():
    """Go2's pace at α = 0.6 on point feet: the sway is free on the four-foot samples, and the
    smoothest one (least Σ ÿ²) makes the walk feasible (a minimum-norm Newton step asked
    1.6 kN of pull from the floor); every sample passes the independent check and the moment
    about each two-foot support line vanishes."""
    robot = cached_robot("go2")
    spec = _spec("go2", "pace")
    speed = spec.stride / (0.5 * spec.period)  # the matrix's V_G, at the duty factor 0.6
    spec = replace(spec, duty_factor=0.6, stride=float(stride_for_speed(speed, spec.period, 0.6)))
    res = plan_and_solve(robot, spec, mu=MU)
    assert res.summary.feasible, res.summary.describe()
    assert _check_feasible_samples(robot, res.plan, res.solution, MU) < 1e-7
    plan, legs = res.plan, np.array(robot.legs)
    scale = robot.mass * 9.81 * 0.3
    two = [i for i in range(len(plan.t)) if plan.contact[i].sum() == 2]
    assert 0 < len(two) < len(plan.t)
    for i in two:
        stance = tuple(legs[plan.contact[i]])
        assert abs(line_moment(robot, plan.q[i], plan.v[i], plan.a[i], stance)) < 1e-8 * scale


def test_triangle_shift_puts_the_pendulum_zmp_inside_every_support():
    """planners.shift on Go2's crawl: the collocation conditions hold to round-off, the shift is
    periodic and C², and the linear pendulum's ZMP of every sample lies inside its support triangle
    by at least SHIFT_FRACTION of the centroid's margin; fewer than three feet are refused."""
    from scipy.interpolate import CubicSpline

    from planners.shift import SHIFT_FRACTION, triangle_shift
    from planners.static_margin import polygon_margin, support_polygon
    from planners.wholebody import plan_walk
    from quadruped_dyn.exceptions import InvalidInput

    robot = cached_robot("go2")
    spec = _spec("go2", "crawl")
    level = plan_walk(robot, replace(spec, roll="pendulum"))
    t, T, V = level.t, spec.period, level.speed
    c0, zc = np.array([0.01, -0.004]), 0.3
    s, sd, sdd = triangle_shift(t, level.contact, level.feet, V, c0, zc, T)
    zmp = np.column_stack([V * t, np.zeros(len(t))]) + c0 + s - sdd * zc / 9.81
    for i in range(len(t)):
        poly = support_polygon(level.feet[i, level.contact[i], :2])
        inner = polygon_margin(poly.mean(axis=0), poly)
        assert polygon_margin(zmp[i], poly) >= SHIFT_FRACTION * inner - 1e-12
    # the rates are those of the periodic spline through the shift values (an independent fit)
    spl = CubicSpline(np.append(t, T), np.vstack([s, s[:1]]), bc_type="periodic")
    np.testing.assert_allclose(spl(t, 1), sd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(spl(t, 2), sdd, rtol=0, atol=1e-7)
    assert 0.003 < np.max(np.abs(s)) < 0.05  # centimetres, not the body's size
    two = level.contact.copy()
    two[5] = (True, False, False, True)
    with pytest.raises(InvalidInput, match="three feet down; sample 5"):
        triangle_shift(t, two, level.feet, V, c0, zc, T)

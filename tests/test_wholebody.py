"""Whole-body walks: stance feet fixed, exact differential kinematics, feasibility (sec. 3.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from planners.wholebody import WalkSpec, plan_and_solve, plan_walk, standing_configuration
from quadruped_dyn import InvalidInput, UnknownGait, UnreachableTarget, compute_terms
from quadruped_dyn.contact import friction_margin

GAITS = ["trot", "pace", "crawl", "bound"]


def _stance(robot, flags):
    return tuple(np.array(robot.legs)[flags])


@pytest.mark.parametrize("base", ["paper", "free_flyer"])
@pytest.mark.parametrize("gait", GAITS)
def test_stance_feet_fixed(request, gait, base):
    """E ẋ = 0 and E ẍ + h = 0 for every stance foot, every sample, to 1e-8."""
    robot = request.getfixturevalue("collie2" if base == "paper" else "collie2_ff")
    plan = plan_walk(
        robot, WalkSpec(gait=gait, period=0.8, stride=0.08, samples_per_cycle=32, cycles=2)
    )
    assert plan.q.shape == (64, robot.nq) and plan.contact.shape == (64, 4)
    worst = 0.0
    for i in range(len(plan.t)):
        terms = compute_terms(robot, plan.q[i], plan.v[i], stance=_stance(robot, plan.contact[i]))
        if terms.m:
            worst = max(
                worst,
                np.max(np.abs(terms.E @ plan.v[i])),
                np.max(np.abs(terms.E @ plan.a[i] + terms.h)),
            )
    assert worst < 1e-8
    # feet on the floor in stance, sole level
    data = robot.model.createData()
    for i in range(0, len(plan.t), 5):
        pin.framesForwardKinematics(robot.model, data, plan.q[i])
        for j, fid in enumerate(robot.foot_frame_ids):
            M = data.oMf[fid]
            assert abs(M.rotation[2, 2] - 1.0) < 1e-10
            if plan.contact[i, j]:
                assert abs(M.translation[2]) < 1e-10


def test_rates_match_finite_differences_of_q(collie2):
    """v and a are exact derivatives of the planned q: central differences agree to O(dt²)."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=800, cycles=1)
    plan = plan_walk(collie2, spec)
    dt = plan.t[1] - plan.t[0]
    model = collie2.model
    # interior samples away from phase switches (a swing foot's acceleration jumps there)
    switch = np.any(plan.contact[1:] != plan.contact[:-1], axis=1)
    near = np.zeros(len(plan.t), dtype=bool)
    for i in np.flatnonzero(switch):
        near[max(0, i - 2) : i + 4] = True
    errs_v, errs_a = [], []
    for i in range(1, len(plan.t) - 1):
        if near[i]:
            continue
        dq = pin.difference(model, plan.q[i - 1], plan.q[i + 1]) / (2 * dt)
        da = (plan.v[i + 1] - plan.v[i - 1]) / (2 * dt)
        errs_v.append(np.max(np.abs(dq - plan.v[i])))
        errs_a.append(np.max(np.abs(da - plan.a[i])))
    # O(dt²) with dt = 1 ms and jerks ~ 1e2-1e3 rad/s³: 1e-3 is a generous bound, a wrong
    # derivative would be off by O(1)
    assert max(errs_v) < 1e-3 and max(errs_a) < 5e-2
    assert np.max(np.abs(plan.v)) > 0.1 and np.max(np.abs(plan.a)) > 1.0


def _assert_conditions(robot, res, mu):
    traj = res.trajectory
    hx, hy = robot.sole
    for i in range(traj.n_samples):
        sol = res.solution.solutions[i]
        assert sol.feasible
        # eq. (2) relative to its terms (~50 N of weight), at solver tolerance: ProxSuite meets the
        # unit-scaled rows of eq. (3) to 1e-10; mapped back through A and the light links'
        # small inertias that is ~1e-8 relative on the full equations (measured worst 3e-8)
        assert sol.eom_residual < 1e-7 * robot.mass * 9.81
        for j in range(len(robot.legs)):
            w = traj.wrench[i, j]
            if traj.contact[i, j]:
                assert w[2] >= -1e-8
                assert friction_margin(w, mu) >= -1e-8
                assert abs(w[3]) <= hy * w[2] + 1e-8 and abs(w[4]) <= hx * w[2] + 1e-8
            else:
                assert np.all(w == 0.0)
        assert np.all(np.abs(traj.u[i]) <= robot.torque_limits + 1e-8)


@pytest.mark.parametrize("gait", ["trot", "pace"])
def test_pendulum_planned_walks_are_feasible(collie2, gait):
    """Sec. 3.2, 4: trot at T = 0.8 s, S = 0.1 m and pace at T = 0.8 s satisfy every condition."""
    spec = WalkSpec(gait=gait, period=0.8, stride=0.1, samples_per_cycle=40, cycles=2)
    res = plan_and_solve(collie2, spec, mu=0.6)
    assert res.summary.feasible, res.summary.describe()
    _assert_conditions(collie2, res, 0.6)
    assert res.trajectory.meta.gait == gait and res.trajectory.meta.period == 0.8
    if gait == "pace":
        assert np.max(res.plan.roll_angle) > 0.05  # the pendulum sways the body


def test_pace_without_roll_demands_impossible_wrenches(collie2):
    """The same pace with the roll motion switched off: in the two-leg supporting phases the
    feet would have to hold the body's gravity moment with a centre of pressure outside the sole."""
    spec = WalkSpec(
        gait="pace", period=0.8, stride=0.1, samples_per_cycle=40, cycles=1, roll="none"
    )
    res = plan_and_solve(collie2, spec, mu=0.6)
    assert not res.summary.feasible
    two_leg = plan_walk(collie2, spec).contact.sum(axis=1) == 2
    failed = {f["sample"] for f in res.summary.failures}
    assert failed and all(two_leg[i] for i in failed)
    conds = {f["condition"] for f in res.summary.failures}
    assert conds & {"cop_y", "unilateral"}
    assert np.all(np.isnan(res.trajectory.u[sorted(failed)]))  # no torques presented as valid
    lag = plan_and_solve(collie2, spec, solver="lagrange")
    assert not lag.summary.feasible


def test_trot_eq27_violates_while_qp_respects(collie2):
    """Trot: the body's CoM stays on the diagonal support line (symmetric feet), so the planned
    pendulum roll is zero; eq. (27)'s minimum-norm torques still demand centre-of-pressure or
    unilateral violations in two-leg support (sec. 3.2), which the QP avoids."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=40, cycles=1)
    plan_none = plan_walk(collie2, WalkSpec(**{**spec.__dict__, "roll": "none"}))
    plan_pend = plan_walk(collie2, spec)
    np.testing.assert_array_equal(plan_none.q, plan_pend.q)
    lag = plan_and_solve(collie2, spec, solver="lagrange")
    assert not lag.summary.feasible
    assert {f["condition"] for f in lag.summary.failures} & {"cop_x", "cop_y", "unilateral"}
    assert plan_and_solve(collie2, spec).summary.feasible


def test_speed_and_schedule(collie2):
    for gait, alpha in [("trot", 0.5), ("crawl", 0.75), ("pace", 0.6)]:
        spec = WalkSpec(
            gait=gait, period=1.0, stride=0.06, duty_factor=alpha, samples_per_cycle=20, cycles=1
        )
        plan = plan_walk(collie2, spec)
        assert plan.speed == pytest.approx(0.06 / (alpha * 1.0), rel=1e-12)
        np.testing.assert_allclose(plan.v[:, 0], plan.speed, rtol=1e-12)
        assert np.mean(plan.contact) == pytest.approx(alpha, abs=1e-12)


def test_unreachable_and_bad_specs(collie2):
    with pytest.raises(UnreachableTarget, match=r"leg (FR|HR|FL|HL) cannot reach .* at t ="):
        plan_walk(
            collie2, WalkSpec(gait="trot", period=0.8, stride=0.6, samples_per_cycle=16, cycles=1)
        )
    with pytest.raises(UnknownGait, match="gallop"):
        WalkSpec(gait="gallop", period=0.8, stride=0.1)
    with pytest.raises(InvalidInput, match="period"):
        WalkSpec(gait="trot", period=-1.0, stride=0.1)
    with pytest.raises(InvalidInput, match="stride"):
        WalkSpec(gait="trot", period=0.8, stride=float("nan"))
    with pytest.raises(InvalidInput, match="roll"):
        WalkSpec(gait="trot", period=0.8, stride=0.1, roll="wobble")
    with pytest.raises(UnreachableTarget):
        standing_configuration(collie2, height=0.5)


def test_trajectory_roundtrip(collie2, tmp_path):
    from quadruped_dyn import Trajectory
    from quadruped_dyn.trajectory import META_KEYS, TRAJECTORY_KEYS

    res = plan_and_solve(
        collie2, WalkSpec(gait="pace", period=0.8, stride=0.1, samples_per_cycle=16, cycles=1)
    )
    path = res.trajectory.save(tmp_path / "walk.npz")
    with np.load(path, allow_pickle=False) as npz:
        assert set(npz.files) == set(TRAJECTORY_KEYS)
    back = Trajectory.load(path)
    for key in TRAJECTORY_KEYS[:-1]:
        np.testing.assert_array_equal(getattr(back, key), getattr(res.trajectory, key))
    assert set(META_KEYS) <= set(back.meta.to_json())
    assert back.meta == res.trajectory.meta
    assert back.meta.urdf == "urdf/collie2.urdf"
    again = res.trajectory.save(tmp_path / "walk2.npz")
    assert path.read_bytes() == again.read_bytes()  # deterministic files


def test_galerkin_support_height_saves_energy_in_trot(collie2):
    """Sec. 6.2.2: the supporting legs' optimised height motion lowers the Joule loss (eq. 21)
    of the full-dynamics trot (measured: about 4 %), stays feasible, keeps the feet fixed."""
    energies = {}
    for support in ("constant", "galerkin"):
        spec = WalkSpec(
            gait="trot", period=0.8, stride=0.1, samples_per_cycle=40, cycles=1, support=support
        )
        res = plan_and_solve(collie2, spec, objective="joule")
        assert res.summary.feasible, res.summary.describe()
        energies[support] = float(np.sum(res.trajectory.u**2 * collie2.joule_weights)) * 0.8 / 40
        z = res.plan.q[:, 2]
        if support == "galerkin":
            assert 0.005 < z.max() - z.min() < 0.05  # the body height moves (paper: "h increases")
        else:
            assert np.ptp(z) < 1e-12
    assert energies["galerkin"] < energies["constant"]
    with pytest.raises(InvalidInput, match="galerkin"):
        plan_walk(collie2, WalkSpec(gait="crawl", period=1.0, stride=0.05, support="galerkin"))


def test_record_fields_choose_the_roll_and_balance_motion(collie2, solo12):
    """The planner reads the gait record: pace's lateral pendulum sways the body; bound on soles
    and the crawl (by default) move level at constant speed; bound on point feet sways fore-aft
    until the moment about each support line vanishes; ``roll="shift"`` shifts a point-foot
    crawl into its support triangles (and changes nothing on soles)."""
    from planners.wholebody import bound_pendulum, line_moment

    spec = {"period": 0.6, "stride": 0.05, "samples_per_cycle": 16, "cycles": 1}
    pace = plan_walk(collie2, WalkSpec(gait="pace", **spec))
    assert np.ptp(pace.q[:, 1]) > 0.01 and np.max(pace.roll_angle) > 0.02
    level = [(collie2, "bound", "pendulum"), (collie2, "crawl", "shift")]
    level += [(robot, "crawl", "pendulum") for robot in (collie2, solo12)]
    for robot, gait, roll in level:
        plan = plan_walk(robot, WalkSpec(gait=gait, roll=roll, **spec))
        np.testing.assert_array_equal(plan.roll_angle, 0.0)
        assert np.ptp(plan.q[:, 1]) == 0.0  # no lateral sway
        np.testing.assert_allclose(plan.q[:, 0], plan.speed * plan.t, rtol=0, atol=1e-15)
    shifted = plan_walk(solo12, WalkSpec(gait="crawl", roll="shift", **spec))
    assert np.ptp(shifted.q[:, 1]) > 0.005 and np.ptp(shifted.q[:, 0] - shifted.speed * shifted.t)
    bound = plan_walk(solo12, WalkSpec(gait="bound", **spec))
    assert np.ptp(bound.q[:, 1]) == 0.0 and np.ptp(bound.q[:, 0] - bound.speed * bound.t) > 0.05
    scale = solo12.mass * 9.81 * 0.3
    for i in range(len(bound.t)):
        st = _stance(solo12, bound.contact[i])
        assert abs(line_moment(solo12, bound.q[i], bound.v[i], bound.a[i], st)) < 1e-8 * scale
    # without the sway (roll="none") the moment about the fore support line is unbalanced; at the
    # first sample (at rest: S = 0) it is the weight's moment m g d, d the CoM's distance from
    # the line, which the pitch pendulum's J b = m2 p2 g gives up to link 1's own lever m1 g d1
    # (App. B's legs are straight; the planner's knees are bent: 3 % here)
    plan = plan_walk(
        solo12, WalkSpec(gait="bound", period=0.6, stride=0.0, samples_per_cycle=16, roll="none")
    )
    stance = _stance(solo12, plan.contact[0])
    assert stance == ("FR", "FL")
    assert not plan.v[0].any() and not plan.a[0].any()
    moment = line_moment(solo12, plan.q[0], plan.v[0], plan.a[0], stance)
    data = solo12.model.createData()
    pin.centerOfMass(solo12.model, data, plan.q[0])
    pin.framesForwardKinematics(solo12.model, data, plan.q[0])
    d = data.com[0][0] - data.oMf[solo12.foot_frame_ids[0]].translation[0]
    assert abs(moment) == pytest.approx(solo12.mass * 9.81 * abs(d), rel=1e-10)
    pend = bound_pendulum(solo12, plan.q[0], stance)
    assert abs(moment) == pytest.approx(pend.J * pend.b, rel=0.05)


def test_balance_sway_partials_match_finite_differences_of_the_full_plan(solo12):
    """The balancing sway's Newton partials (analytic in y, ẏ and ÿ) equal central differences
    of the full per-sample plan (leg IK re-solved, rates, then the reference line_moment from
    compute_terms), at an unbalanced sway."""
    from planners.wholebody import _LegIK, _sample_kinematics, _Sway, leg_length, line_moment

    plan = plan_walk(
        solo12, WalkSpec(gait="trot", period=0.5, stride=0.05, samples_per_cycle=16, cycles=1)
    )
    model, data = solo12.model, solo12.model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    N, L = len(plan.t), len(solo12.legs)
    feet_v, feet_a = np.zeros((N, L, 3)), np.zeros((N, L, 3))
    for i in range(N):  # the planned feet's velocities and accelerations, from the plan itself
        pin.forwardKinematics(model, data, plan.q[i], plan.v[i], plan.a[i])
        pin.computeJointJacobians(model, data, plan.q[i])
        pin.updateFramePlacements(model, data)
        for j, f in enumerate(solo12.foot_frame_ids):
            feet_v[i, j] = pin.getFrameVelocity(model, data, f, lwa).linear
            feet_a[i, j] = pin.getFrameClassicalAcceleration(model, data, f, lwa).linear
    base = (plan.q[:, :3].copy(), plan.v[:, :3].copy(), plan.a[:, :3].copy())
    ik = _LegIK(solo12)
    sway = _Sway(solo12, ik, base, (plan.feet, feet_v, feet_a), plan.t, plan.contact)
    om = 2 * np.pi / 0.5
    y = 0.004 * np.vstack(
        [np.sin(om * plan.t), om * np.cos(om * plan.t), -(om**2) * np.sin(om * plan.t)]
    )
    r, q = sway.residual(y, plan.q)
    dr = sway.partials(q)
    scale = solo12.mass * 9.81 * leg_length(solo12)
    assert sway.two.size == N and np.max(np.abs(r)) > 1e-3 * scale  # really unbalanced
    for n, i in enumerate(sway.two):
        stance = _stance(solo12, plan.contact[i])
        ref = [sway.bp[i], sway.bv[i], sway.ba[i]]
        qi, vi, ai = _sample_kinematics(
            solo12, ik, *ref, plan.feet[i], feet_v[i], feet_a[i], plan.t[i], q[i]
        )
        assert r[n] == pytest.approx(line_moment(solo12, qi, vi, ai, stance), abs=1e-12 * scale)
        for c, h in enumerate((1e-5, 1e-4, 1e-3)):  # y [m], ẏ [m/s], ÿ [m/s²]
            vals = []
            for sgn in (1.0, -1.0):
                moved = [b.copy() for b in ref]
                moved[c][1] += sgn * h
                qi, vi, ai = _sample_kinematics(
                    solo12, ik, *moved, plan.feet[i], feet_v[i], feet_a[i], plan.t[i], q[i]
                )
                vals.append(line_moment(solo12, qi, vi, ai, stance))
            fd = (vals[0] - vals[1]) / (2 * h)
            # y: truncation h² r''' and round-off eps |terms| / h, both < 1e-8 of the partial
            assert dr[c, n] == pytest.approx(fd, rel=1e-7, abs=1e-9 * scale)


def _robot(request, name):
    """A test robot by fixture name, or Collie-2 on point contacts (paper base) for
    ``collie2_point``."""
    if name != "collie2_point":
        return request.getfixturevalue(name)
    from quadruped_dyn.robot import Robot

    return Robot.collie2(base="paper", contact_model="point")


def _unbalanced_sway(robot, samples=24):
    """A _Sway of one point-foot trot cycle (the plan's own feet, rates and accelerations) at
    an unbalanced sway of 4 mm (leg-length scaled), its last residual's configurations."""
    from planners.wholebody import _LegIK, _Sway, leg_length

    scale = leg_length(robot) / 0.3
    T = 0.8 * np.sqrt(scale)
    spec = WalkSpec(gait="trot", period=T, stride=0.1 * scale, samples_per_cycle=samples)
    plan = plan_walk(robot, dataclasses.replace(spec, roll="none", swing_height=0.03 * scale))
    model, data = robot.model, robot.model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    N, L = len(plan.t), len(robot.legs)
    feet_v, feet_a = np.zeros((N, L, 3)), np.zeros((N, L, 3))
    for i in range(N):
        pin.forwardKinematics(model, data, plan.q[i], plan.v[i], plan.a[i])
        pin.updateFramePlacements(model, data)
        for j, f in enumerate(robot.foot_frame_ids):
            feet_v[i, j] = pin.getFrameVelocity(model, data, f, lwa).linear
            feet_a[i, j] = pin.getFrameClassicalAcceleration(model, data, f, lwa).linear
    base = (plan.q[:, :3].copy(), plan.v[:, :3].copy(), plan.a[:, :3].copy())
    sway = _Sway(robot, _LegIK(robot), base, (plan.feet, feet_v, feet_a), plan.t, plan.contact)
    om = 2 * np.pi / T
    y = (
        0.004
        * scale
        * np.vstack([np.sin(om * plan.t), om * np.cos(om * plan.t), -(om**2) * np.sin(om * plan.t)])
    )
    return sway, sway.residual(y, plan.q)[1]


@pytest.mark.parametrize("name", ["solo12", "collie2_point"])
def test_balance_sway_partials_are_the_derivatives_of_the_batched_residual(request, name):
    """The analytic partials of the batched sway (rnea derivatives, leg-rate and line-axis
    tangents) against central differences of the same residual: in y along the tangent s
    (q ± h s by pin.integrate, rates and moments recomputed), whose error is ~h² times a third
    derivative: at h = 1e-3 and 5e-4 m the errors' ratio is 4 to 1 % (an error in the analytic
    partial would show as a floor, ratio 1), and at h = 1e-6 m (round-off ~eps |τ| / h left)
    they agree to 1e-9 of the partials' scale; in ẏ (r quadratic in ẏ: the difference exact to
    round-off) to 1e-10. solo12: a free flyer's closed-form line axis; Collie-2 on point
    contacts: the paper base's SVD null vector and five-row (level sole) leg tasks."""
    robot = _robot(request, name)
    sway, q = _unbalanced_sway(robot)
    dr = sway.partials(q)
    batch, two, s = sway.ik.batch, sway.two, sway.tangent
    assert batch is not None and s is not None and two.size > 10
    Q = q[two]

    def fd(h, dv=0.0):
        vals = []
        for sgn in (1.0, -1.0):
            Qd = np.array([pin.integrate(robot.model, Q[k], sgn * h * s[k]) for k in range(len(Q))])
            pose = batch.pose(Qd)
            vals.append(sway._moments(Qd, *sway._rates_batch(pose, sgn * dv), pose))
        return (vals[0] - vals[1]) / (2 * (h or dv))

    def err(h):
        return np.max(np.abs(fd(h) - dr[0])) / np.max(np.abs(dr[0]))

    assert err(1e-3) / err(5e-4) == pytest.approx(4.0, rel=0.01)
    assert err(1e-6) < 1e-9
    np.testing.assert_allclose(fd(0.0, 1e-3), dr[1], rtol=0, atol=1e-10 * np.max(np.abs(dr[1])))


@pytest.mark.parametrize("name", ["solo12", "collie2_point"])
def test_balance_sway_partials_per_sample_equal_the_batched(request, monkeypatch, name):
    """The per-sample partials (Pinocchio's Jacobian time variation and forward-kinematics
    derivatives, the line axis' null-vector rate) equal the batched ones (the chain's own
    forward-mode kinematics, the closed-form axis for a free flyer) at the same unbalanced sway:
    two independent computations of the same derivatives, to 1e-12 of each partial's scale
    (round-off: 6e-15 measured)."""
    from planners import leg_batch

    robot = _robot(request, name)
    batched, q = _unbalanced_sway(robot)
    dr = batched.partials(q)
    monkeypatch.setattr(leg_batch.LegBatch, "build", classmethod(lambda cls, robot: None))
    single, q1 = _unbalanced_sway(robot)
    assert single.ik.batch is None
    np.testing.assert_allclose(q1, q, rtol=0, atol=1e-12)
    dr1 = single.partials(q1)
    for k in range(3):
        np.testing.assert_allclose(dr1[k], dr[k], rtol=0, atol=1e-12 * np.max(np.abs(dr[k])))


def test_balance_sway_tangent_moves_and_predicts_the_configurations(solo12):
    """The sway's move along its tangent is pin.integrate's (exactly, a level free flyer), and
    the predicted start of the next residual is O(dy²) from the solved configurations (24 dy²
    rad measured, at 1e-6 and 1e-3 m of sway; the unpredicted start is dy·|s|, ~4 dy)."""
    from planners.wholebody import _LegIK, _Sway

    plan = plan_walk(
        solo12, WalkSpec(gait="trot", period=0.5, stride=0.05, samples_per_cycle=16, cycles=1)
    )
    N = len(plan.t)
    base = (plan.q[:, :3].copy(), plan.v[:, :3].copy(), plan.a[:, :3].copy())
    zero = np.zeros((N, len(solo12.legs), 3))
    sway = _Sway(solo12, _LegIK(solo12), base, (plan.feet, zero, zero), plan.t, plan.contact)
    y = np.zeros((3, N))
    r, q = sway.residual(y, plan.q)
    sway.partials(q)
    s = sway.tangent
    step = np.full(N, 1e-6)
    ref = np.array([pin.integrate(solo12.model, q[i], 1e-6 * s[k]) for k, i in enumerate(sway.two)])
    np.testing.assert_array_equal(sway.predict(q, step)[sway.two], ref)
    for dy in (1e-6, 1e-3):
        step = np.full(N, dy)
        moved = y.copy()
        moved[0] += step
        guess = sway.predict(q, step)
        _, solved = sway.residual(moved, guess)
        off = np.max(np.abs(guess - solved))
        plain = np.max(np.abs(q[:, 7:] - solved[:, 7:]))
        assert off < 30.0 * dy**2 and off < 1e-2 * plain

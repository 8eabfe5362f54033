"""The batched leg kinematics (planners.leg_batch) against Pinocchio and the per-sample path."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from planners import leg_batch
from planners.leg_batch import LegBatch
from planners.wholebody import WalkSpec, plan_walk, standing_configuration
from quadruped_dyn import UnreachableTarget

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _random_states(robot, batch, rng, m=6):
    """Bent-leg configurations near standing, base velocities and leg rates, each (m, ·)."""
    q = np.tile(standing_configuration(robot), (m, 1))
    q[:, batch.qidx.ravel()] += rng.normal(0.0, 0.2, (m, batch.qidx.size))
    q[:, :3] += rng.normal(0.0, 0.1, (m, 3))
    v = np.zeros((m, robot.nv))
    v[:, :3] = rng.normal(0.0, 1.0, (m, 3))
    v[:, batch.vidx.ravel()] = rng.normal(0.0, 2.0, (m, batch.vidx.size))
    a = np.zeros((m, robot.nv))
    a[:, :3] = rng.normal(0.0, 1.0, (m, 3))
    a[:, batch.vidx.ravel()] = rng.normal(0.0, 5.0, (m, batch.vidx.size))
    return q, v, a


def _feet(robot, q, v, a):
    """Pinocchio's foot positions, velocities, classical accelerations and rotations (world)."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    fids = [int(f) for f in robot.foot_frame_ids]
    return (
        np.array([data.oMf[f].translation for f in fids]),
        np.array([pin.getFrameVelocity(model, data, f, LWA).vector for f in fids]),
        np.array([pin.getFrameClassicalAcceleration(model, data, f, LWA).vector for f in fids]),
        np.array([data.oMf[f].rotation for f in fids]),
    )


@pytest.mark.parametrize("name", ["collie2", "collie2_ff", "solo12"])
def test_pose_jacobian_and_drift_equal_pinocchio(request, name):
    """Forward kinematics, task Jacobian (LWA rows) and the acceleration drift of the batch equal
    Pinocchio's forwardKinematics / getFrameJacobian / getFrameClassicalAcceleration."""
    robot = request.getfixturevalue(name)
    batch = LegBatch.build(robot)
    assert batch is not None
    q, v, _ = _random_states(robot, batch, np.random.default_rng(1))
    pose = batch.pose(q)
    drift = batch._drift(pose, v[:, batch.vidx].reshape(-1, batch.n))
    model, data = robot.model, robot.model.createData()
    for i in range(len(q)):
        pos, _, acc, rot = _feet(robot, q[i], v[i], np.zeros(robot.nv))
        pin.computeJointJacobians(model, data, q[i])
        pin.updateFramePlacements(model, data)
        for j, fid in enumerate(robot.foot_frame_ids):
            k = i * batch.L + j
            np.testing.assert_allclose(pose.foot[k], pos[j], rtol=0, atol=1e-14)
            np.testing.assert_allclose(pose.Rf[k], rot[j], rtol=0, atol=1e-14)
            J = pin.getFrameJacobian(model, data, int(fid), LWA)
            np.testing.assert_allclose(
                pose.J[k], J[: batch.r][:, batch.vidx[j]], rtol=0, atol=1e-14
            )
            np.testing.assert_allclose(
                batch.base_block(pose, np.repeat(q[:, :3], batch.L, axis=0))[k],
                J[:3, : robot.n_base_v],
                rtol=0,
                atol=1e-14,
            )
            np.testing.assert_allclose(drift[k], acc[j], rtol=0, atol=1e-12)


def _random_motion(robot, *, seed):
    """A batch, random states (:func:`_random_states`), random foot velocities [m/s] and
    accelerations [m/s²] of shape (m, L, 3), and the generator for further draws."""
    batch = LegBatch.build(robot)
    rng = np.random.default_rng(seed)
    q, v, a = _random_states(robot, batch, rng)
    m, L = len(q), batch.L
    foot_v, foot_a = rng.normal(0.0, 0.5, (m, L, 3)), rng.normal(0.0, 3.0, (m, L, 3))
    return batch, q, v, a, foot_v, foot_a, rng


@pytest.mark.parametrize("name", ["collie2", "solo12"])
def test_rates_move_the_feet_as_asked(request, name):
    """The batch's joint rates give the asked foot velocities and accelerations: exactly by
    Pinocchio's frame velocity and classical acceleration, and by central differences of the
    feet's positions (:func:`_fd_rates`, steps 1e-4 and 5e-5 s: velocity to 1e-9 m/s,
    acceleration to 1e-6 m/s², the extrapolation's truncation and round-off); soles keep their
    orientation."""
    robot = request.getfixturevalue(name)
    batch, q, v, a, foot_v, foot_a, _ = _random_motion(robot, seed=2)
    v[:, batch.vidx.ravel()] = 0.0
    a[:, batch.vidx.ravel()] = 0.0
    batch.rates(batch.pose(q), v, a, foot_v, foot_a)
    for i in range(len(q)):
        _, vel, acc, _ = _feet(robot, q[i], v[i], a[i])
        np.testing.assert_allclose(vel[:, :3], foot_v[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(acc[:, :3], foot_a[i], rtol=0, atol=1e-10)
        if batch.r == 5:  # level soles: no tilt rate or acceleration
            np.testing.assert_allclose(vel[:, 3:5], 0.0, rtol=0, atol=1e-12)
            np.testing.assert_allclose(acc[:, 3:5], 0.0, rtol=0, atol=1e-10)
        fd_v, fd_a = _fd_rates(robot, q[i], v[i], a[i], 1e-4)
        np.testing.assert_allclose(fd_v, foot_v[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(fd_a, foot_a[i], rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", ["collie2", "solo12"])
def test_held_feet_tangents_equal_central_differences_of_the_rates(request, name):
    """The motion moving the base with every foot held (the feet's rate 0 to 1e-13 m per m),
    and the rates of :meth:`LegBatch.rates` along it (feet velocities and accelerations
    fixed), against central differences of the rates. In q the difference's error is ~h² times
    a third derivative (a second-order method): at h = 1e-3 and 5e-4 the errors' ratio is 4 to
    1 % (an error in the analytic rate would show as a floor, ratio 1), and at h = 1e-6 the
    difference (then round-off, ~eps |v| / h) agrees to 1e-8 of the rates' scale. As a velocity
    change: the rates are affine in the base velocity and the accelerations quadratic, so that
    central difference is exact to round-off (1e-10)."""
    robot = request.getfixturevalue(name)
    batch, q, v, a, foot_v, foot_a, rng = _random_motion(robot, seed=3)
    m, L = len(q), batch.L
    base_v, base_a = v[:, :3].copy(), a[:, :3].copy()

    def rates(qq, dvb=0.0):
        vv, aa = np.zeros_like(v), np.zeros_like(a)
        vv[:, :3], aa[:, :3] = base_v + dvb, base_a
        return batch.rates(batch.pose(qq), vv, aa, foot_v, foot_a)

    v0, a0 = rates(q)
    base = rng.normal(0.0, 1.0, (m, 3))
    pose = batch.pose(q)
    s, dv, da, da_v, dfoot = batch.held_feet_tangents(pose, v0, a0, base)
    np.testing.assert_allclose(dfoot, 0.0, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(s[:, :3], base)
    s_leg = s[:, batch.vidx].reshape(m * L, batch.n)
    np.testing.assert_allclose(
        np.einsum("kij,kj->ki", pose.J, s_leg)[:, :3],
        -np.repeat(base, L, axis=0),
        rtol=0,
        atol=1e-13,
    )

    def moved(h):  # the configuration moved by h s: base translation and joint angles add
        out = q.copy()
        out[:, :3] += h * s[:, :3]
        out[:, batch.qidx.ravel()] += h * s[:, batch.vidx.ravel()]
        return out

    def fd_error(h):
        (vp, ap), (vm, am) = rates(moved(h)), rates(moved(-h))
        ev = np.max(np.abs((vp - vm) / (2 * h) - dv)) / np.max(np.abs(dv))
        ea = np.max(np.abs((ap - am) / (2 * h) - da)) / np.max(np.abs(da))
        return ev, ea

    coarse, fine, tiny = fd_error(1e-3), fd_error(5e-4), fd_error(1e-6)
    for c, f in zip(coarse, fine, strict=True):
        assert c / f == pytest.approx(4.0, rel=0.01)
    assert max(tiny) < 1e-8
    (vp, ap), (vm, am) = rates(q, 1e-2 * base), rates(q, -1e-2 * base)
    np.testing.assert_allclose((vp - vm) / 2e-2, s, rtol=0, atol=1e-10 * np.max(np.abs(s)))
    np.testing.assert_allclose((ap - am) / 2e-2, da_v, rtol=0, atol=1e-10 * np.max(np.abs(da_v)))


def _fd_rates(robot, q, v, a, h):
    """Central differences of the feet along q(t) = q + t v + t² a / 2, Richardson-extrapolated
    from steps h and h / 2 (truncation ~h⁴): the velocity (round-off ~eps / h) and the
    acceleration (round-off ~eps / h²), each (L, 3)."""
    zero = np.zeros(robot.nv)

    def at(s):
        return _feet(robot, pin.integrate(robot.model, q, s * v + s * s / 2 * a), zero, zero)[0]

    p0 = at(0.0)
    first = [(at(d) - at(-d)) / (2 * d) for d in (h, h / 2)]
    second = [(at(d) - 2 * p0 + at(-d)) / d**2 for d in (h, h / 2)]
    return (4 * first[1] - first[0]) / 3, (4 * second[1] - second[0]) / 3


def test_planned_feet_are_on_their_targets_by_pinocchio(solo12, collie2):
    """Every sample of a batched plan puts each foot on the plan's target (Pinocchio's forward
    kinematics, 1e-10 m) and keeps Collie-2's soles level (1e-10)."""
    for robot in (solo12, collie2):
        plan = plan_walk(
            robot, WalkSpec(gait="trot", period=0.8, stride=0.06, samples_per_cycle=24, cycles=1)
        )
        zero = np.zeros(robot.nv)
        for i in range(len(plan.t)):
            pos, _, _, rot = _feet(robot, plan.q[i], zero, zero)
            np.testing.assert_allclose(pos, plan.feet[i], rtol=0, atol=1e-10)
            if robot.contact_model != "point":
                np.testing.assert_allclose(rot[:, :2, 2], 0.0, rtol=0, atol=1e-10)


@pytest.mark.parametrize("gait", ["trot", "pace", "crawl", "bound"])
@pytest.mark.parametrize("name", ["collie2", "collie2_ff", "solo12"])
def test_batched_plan_equals_the_per_sample_plan(request, monkeypatch, name, gait):
    """plan_walk with the batch equals plan_walk sample by sample (_LegIK, the batch switched
    off) to 1e-10 in q, v and a, balancing sway (point feet) included; Collie-2 on its paper
    base and on a free flyer."""
    robot = request.getfixturevalue(name)
    spec = WalkSpec(gait=gait, period=0.8, stride=0.06, samples_per_cycle=20, cycles=2)
    fast = plan_walk(robot, spec)
    monkeypatch.setattr(leg_batch.LegBatch, "build", classmethod(lambda cls, robot: None))
    slow = plan_walk(robot, spec)
    for key in ("q", "v", "a"):
        np.testing.assert_allclose(getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", ["collie2", "solo12", "go2", "anymal_b"])
def test_plain_chain_kinematics_equal_the_general_chain_product_bitwise(name):
    """The column form for joints with identity placements and shared axes gives exactly the
    general chain product's pose, Jacobian and foot frame (the general path, in turn, is the
    one the Pinocchio test above checks on Collie-2 and Solo-12 through :meth:`_pose`)."""
    from quadruped_dyn import get_robot

    robot = get_robot(name)
    batch = LegBatch.build(robot)
    assert None not in batch._plain
    rng = np.random.default_rng(3)
    K = 8 * batch.L
    qleg = rng.uniform(-2.0, 2.0, (K, batch.n))
    base = rng.uniform(-1.0, 1.0, (K, 3))
    leg = rng.integers(0, batch.L, K)
    plain, general = batch._pose_plain(qleg, base, leg), batch._pose_general(qleg, base, leg)
    for key in ("p", "z", "foot", "Rf", "J"):
        np.testing.assert_array_equal(getattr(plain, key), getattr(general, key), err_msg=key)


@pytest.mark.parametrize("name", ["collie2", "solo12"])
def test_polished_solves_do_not_depend_on_the_start(request, name):
    """A polished leg IK solve (one Newton step more from below the tolerance) gives the same
    angles from the standing pose, from each sample's predecessor and from a perturbed start
    (1e-14 rad), batched and sample by sample alike; the unpolished solve differs from it by
    its stopping trace only (< 1e-10 rad)."""
    from planners.wholebody import _LegIK, _set_base

    robot = request.getfixturevalue(name)
    plan = plan_walk(
        robot, WalkSpec(gait="trot", period=0.8, stride=0.06, samples_per_cycle=16, cycles=1)
    )
    batch = LegBatch.build(robot)
    stand = standing_configuration(robot)
    rng = np.random.default_rng(5)
    starts = [np.tile(stand, (16, 1)), np.roll(plan.q, 1, axis=0), plan.q.copy()]
    starts[2][:, batch.qidx.ravel()] += rng.normal(0.0, 0.05, (16, batch.qidx.size))
    sols = []
    for q0 in starts:
        q0[:, :3] = plan.q[:, :3]
        sols.append(batch.solve(q0, plan.feet, plan.t, polish=True)[0])
    for sol in sols[1:]:
        np.testing.assert_allclose(sol, sols[0], rtol=0, atol=1e-14)
    ik = _LegIK(robot)
    for i in range(16):
        q0 = stand.copy()
        _set_base(robot, q0, plan.q[i, :3])
        seq = ik.solve(q0, plan.feet[i], float(plan.t[i]), polish=True)
        np.testing.assert_allclose(seq, sols[0][i], rtol=0, atol=1e-13)
    np.testing.assert_allclose(plan.q, sols[0], rtol=0, atol=1e-10)


def test_unreachable_target_named_as_the_per_sample_path_names_it(collie2, monkeypatch):
    """An unreachable stride fails at the same sample and leg, for the same reason, batched or
    not."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.6, samples_per_cycle=16, cycles=1)
    with pytest.raises(UnreachableTarget) as fast:
        plan_walk(collie2, spec)
    monkeypatch.setattr(leg_batch.LegBatch, "build", classmethod(lambda cls, robot: None))
    with pytest.raises(UnreachableTarget) as slow:
        plan_walk(collie2, spec)
    assert (fast.value.leg, fast.value.time) == (slow.value.leg, slow.value.time)
    assert fast.value.reason.split("(")[0] == slow.value.reason.split("(")[0]


@pytest.mark.parametrize("gait", ["trot", "pace"])
def test_a_balanced_cycle_is_the_sway_s_last_residual(solo12, gait):
    """A one-cycle plan of a balanced gait is the sway's last residual (polished IK at the
    plan's own base and feet); it equals the first cycle of a two-cycle plan, which takes one
    more polished Newton step from it, to round-off (1e-13 in q, v, a)."""
    spec = WalkSpec(gait=gait, period=0.8, stride=0.06, samples_per_cycle=20, cycles=1)
    one = plan_walk(solo12, spec)
    two = plan_walk(solo12, dataclasses.replace(spec, cycles=2))
    assert np.ptp(one.q[:, 1]) > 1e-3  # the sway is there
    for key in ("q", "v", "a"):
        np.testing.assert_allclose(getattr(two, key)[:20], getattr(one, key), rtol=0, atol=1e-13)

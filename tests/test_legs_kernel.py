"""The compiled leg kinematics of the batched leg IK (planners._legs) against numpy.

The references are the paths without the module: :meth:`LegBatch._newton_numpy` for the
Newton iterations, :meth:`LegBatch._pose_plain` for the pose (:meth:`LegBatch._pose_general`
for HyQ's rotated joint placements), numpy's solves and
:meth:`LegBatch._drift` for the rates. The solutions are also checked on Pinocchio's forward
kinematics, independently of both (and tests/test_leg_batch.py checks the pose and rates, now
the compiled ones, against Pinocchio's Jacobians, velocities and accelerations). The two agree
to round-off: the sums are written in numpy's order (bitwise equal iterates on most walks), but
sin and cos are the C library's and the LU is not LAPACK's, and an iterate that lands at the
tolerance by an ulp can take one more step on one side (the root is the same to ~C·IK_TOL², C
of order 5; the polished solves to round-off).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import compiler_found

from planners import leg_batch
from planners.leg_batch import IK_MAX_ITER, IK_TOL, LegBatch
from planners.wholebody import WalkSpec, _set_base, plan_walk, standing_configuration
from quadruped_dyn.registry import get_robot, robot_names

GAITS = ("trot", "pace", "crawl", "bound")


ROBOTS = robot_names()
"""Every registry robot: plain chains, and HyQ's, whose joint placements are rotated."""


requires_compiled = pytest.mark.skipif(
    leg_batch._compiled_legs is None and not compiler_found(),
    reason="no C compiler: the module is not built here (the numpy iterations are tested)",
)


def _batch(name: str) -> tuple:
    robot = get_robot(name)
    batch = LegBatch.build(robot)
    assert batch is not None, f"{name}: no batch"
    return robot, batch


def _problem(robot, batch, rng, m=8, spread=0.25, start_spread=0.15):
    """m samples: targets where Pinocchio puts the feet of bent legs near standing, and starts
    near those configurations (the base poses of both the same)."""
    q_true = np.tile(standing_configuration(robot), (m, 1))
    q_true[:, batch.qidx.ravel()] += rng.normal(0.0, spread, (m, batch.qidx.size))
    q_true[:, batch.qidx.ravel()] = np.clip(
        q_true[:, batch.qidx.ravel()], batch.lo.ravel() + 0.05, batch.hi.ravel() - 0.05
    )
    for i in range(m):
        _set_base(robot, q_true[i], q_true[i, :3] + rng.normal(0.0, 0.02, 3))
    targets = np.array([_feet(robot, q) for q in q_true])
    q0 = q_true.copy()
    q0[:, batch.qidx.ravel()] += rng.normal(0.0, start_spread, (m, batch.qidx.size))
    return q0, targets


def _feet(robot, q):
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    return np.array([data.oMf[int(f)].translation for f in robot.foot_frame_ids])


def _both(batch, q0, targets, polish, monkeypatch):
    """The solve with the compiled iterations and with numpy's, and each one's steps per pair."""
    out = {}
    for compiled in (True, False):
        monkeypatch.setattr(leg_batch, "COMPILED_LEGS", compiled)
        lefts = []
        numpy_newton = LegBatch._newton_numpy

        def spy(self, qleg, base, leg, tg, active, left, polish, _f=numpy_newton, _seen=lefts):
            _f(self, qleg, base, leg, tg, active, left, polish)
            _seen.append(left)

        monkeypatch.setattr(LegBatch, "_newton_numpy", spy)
        t = np.arange(q0.shape[0]) * 0.01
        q, pose = batch.solve(q0, targets, t, check=False, polish=polish)
        monkeypatch.setattr(LegBatch, "_newton_numpy", numpy_newton)
        out[compiled] = (q, pose, lefts)
    return out[True], out[False]


@requires_compiled
@pytest.mark.parametrize("polish", [False, True])
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_iterations_equal_numpy_s_and_reach_the_targets(name, polish, monkeypatch):
    """Random reachable targets from starts 0.15 rad off, every registry robot: the compiled
    and the numpy iterations give the same joint angles (1e-12 rad; polished 1e-13) and the
    feet on their targets by Pinocchio's kinematics (1e-11 m)."""
    robot, batch = _batch(name)
    q0, targets = _problem(robot, batch, np.random.default_rng(7))
    (qc, _, _), (qn, _, _) = _both(batch, q0, targets, polish, monkeypatch)
    np.testing.assert_allclose(qc, qn, rtol=0, atol=1e-13 if polish else 1e-12)
    for q, tg in zip(qc, targets, strict=True):
        np.testing.assert_allclose(_feet(robot, q), tg, rtol=0, atol=1e-11)


@requires_compiled
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_iterations_take_numpy_s_steps(name, monkeypatch):
    """The same number of Newton steps per pair: LegBatch._newton_compiled leaves each pair's
    steps left as the numpy iterations count them down."""
    robot, batch = _batch(name)
    q0, targets = _problem(robot, batch, np.random.default_rng(11), m=12)
    M, L = q0.shape[0], batch.L
    base = np.repeat(q0[:, :3], L, axis=0)
    leg = np.tile(np.arange(L, dtype=np.int64), M)
    tg = np.ascontiguousarray(targets.reshape(M * L, 3))
    for polish in (False, True):
        qc = q0[:, batch.qidx].reshape(M * L, batch.n)
        qn = qc.copy()
        left_c = np.full(M * L, IK_MAX_ITER, dtype=np.int64)
        left_n = left_c.copy()
        rest = batch._newton_compiled(qc, base, leg, tg, left_c, polish)
        assert rest.size == 0  # no singular leg near standing
        batch._newton_numpy(qn, base, leg, tg, np.arange(M * L), left_n, polish)
        np.testing.assert_array_equal(left_c, left_n)
        assert (left_c < IK_MAX_ITER).all() and (left_c > 0).all()
        np.testing.assert_allclose(qc, qn, rtol=0, atol=1e-13 if polish else 1e-12)


@requires_compiled
@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("name", ["collie2", "solo12", "go2", "anymal_b", "hyq"])
def test_planned_walks_equal_with_either_iterations(name, gait, monkeypatch):
    """plan_walk with the compiled iterations equals plan_walk with numpy's: q, v, a to 1e-12
    (in units of rad, rad/s, rad/s²; the balancing sway's polished solves of point feet
    included)."""
    robot = get_robot(name)
    spec = WalkSpec(gait=gait, period=0.8, stride=0.06, samples_per_cycle=20, cycles=2)
    fast = plan_walk(robot, spec)
    monkeypatch.setattr(leg_batch, "COMPILED_LEGS", False)
    slow = plan_walk(robot, spec)
    for key in ("q", "v", "a"):
        np.testing.assert_allclose(getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-12)


@requires_compiled
@pytest.mark.parametrize("name", ["solo12", "go2"])
def test_a_singular_start_is_left_to_numpy_s_least_squares_step(name, monkeypatch):
    """Straight legs (every joint at 0) have parallel pitch and knee axes, an exactly singular
    Jacobian: the compiled iterations stop there (status 2, no step taken), numpy continues
    with lstsq's step, and the solve equals the all-numpy one."""
    robot, batch = _batch(name)
    q0, targets = _problem(robot, batch, np.random.default_rng(3), m=4)
    q0[:, batch.qidx.ravel()] = 0.0
    M, L = q0.shape[0], batch.L
    qleg = q0[:, batch.qidx].reshape(M * L, batch.n)
    left = np.full(M * L, IK_MAX_ITER, dtype=np.int64)
    rest = batch._newton_compiled(
        qleg,
        np.repeat(q0[:, :3], L, axis=0),
        np.tile(np.arange(L, dtype=np.int64), M),
        np.ascontiguousarray(targets.reshape(M * L, 3)),
        left,
        False,
    )
    np.testing.assert_array_equal(rest, np.arange(M * L))  # every leg straight
    np.testing.assert_array_equal(left, IK_MAX_ITER)  # stopped before the first step
    np.testing.assert_array_equal(qleg, 0.0)
    (qc, _, lefts), (qn, _, _) = _both(batch, q0, targets, False, monkeypatch)
    assert len(lefts) == 1  # numpy continued the pairs the compiled iterations left
    np.testing.assert_allclose(qc, qn, rtol=0, atol=1e-12)
    for q, tg in zip(qc, targets, strict=True):
        np.testing.assert_allclose(_feet(robot, q), tg, rtol=0, atol=1e-11)


@requires_compiled
def test_iterations_spent_are_returned_as_they_are():
    """A target a metre out of reach: that pair spends every iteration in both (none left, not
    handed to numpy) at iterates that agree; the others converge as before."""
    robot, batch = _batch("solo12")
    q0, targets = _problem(robot, batch, np.random.default_rng(5), m=2)
    targets[1, 0, 2] -= 1.0  # sample 1, first leg: a metre below where its foot can reach
    M, L = q0.shape[0], batch.L
    base = np.repeat(q0[:, :3], L, axis=0)
    leg = np.tile(np.arange(L, dtype=np.int64), M)
    tg = np.ascontiguousarray(targets.reshape(M * L, 3))
    qc = q0[:, batch.qidx].reshape(M * L, batch.n)
    qn = qc.copy()
    left_c = np.full(M * L, IK_MAX_ITER, dtype=np.int64)
    left_n = left_c.copy()
    assert batch._newton_compiled(qc, base, leg, tg, left_c, False).size == 0
    batch._newton_numpy(qn, base, leg, tg, np.arange(M * L), left_n, False)
    np.testing.assert_array_equal(left_c, left_n)
    assert left_c[L] == 0 and (np.delete(left_c, L) > 0).all()
    np.testing.assert_allclose(qc, qn, rtol=0, atol=1e-9)


def test_hyq_s_chains_are_not_plain():
    """HyQ's joint placements are rotated: the case of the compiled chain product that turns
    the frame at a joint (``placed``), which the other registry robots do not reach."""
    batch = LegBatch.build(get_robot("hyq"))
    assert batch is not None and None in batch._plain and batch._placed.any()
    others = [n for n in robot_names() if n != "hyq"]
    assert not any(LegBatch.build(get_robot(n))._placed.any() for n in others)


@requires_compiled
def test_wrong_buffers_raise_value_error():
    """Buffers of the wrong size, a leg index out of range, an axis not 0-2 or sizes other than
    n = r = 3 or 5: ValueError, nothing written."""
    from planners import _legs

    K, n, L = 2, 3, 4
    args = dict(
        base=np.zeros((K, 3)),
        c0=np.zeros(3),
        tp=np.zeros((L, n, 3)),
        tf=np.zeros((L, 3)),
        Rp=np.tile(np.eye(3), (L, n, 1, 1)),
        placed=np.zeros((L, n), dtype=np.uint8),
        leg=np.zeros(K, dtype=np.int64),
        axes=np.zeros((L, n), dtype=np.int64),
        target=np.zeros((K, 3)),
        rfz=np.zeros((L, 3)),
        q=np.ones((K, n)),
        iters=np.zeros(K, dtype=np.int64),
        status=np.zeros(K, dtype=np.uint8),
    )

    def call(sizes=(K, n, L, 3), **over):
        a = {**args, **over}
        _legs.newton(*sizes, *a.values(), IK_TOL, IK_MAX_ITER, 0.3, False)

    call()  # the right buffers run
    with pytest.raises(ValueError, match="tp has"):
        call(tp=np.zeros((L, n, 2)))
    with pytest.raises(ValueError, match="status has"):
        call(status=np.zeros(K, dtype=np.int64))
    with pytest.raises(ValueError, match="leg indices"):
        call(leg=np.array([0, L], dtype=np.int64))
    with pytest.raises(ValueError, match="axes"):
        call(axes=np.full((L, n), 3, dtype=np.int64))
    with pytest.raises(ValueError, match="placed has"):
        call(placed=np.zeros((L, n), dtype=np.int64))
    with pytest.raises(ValueError, match="n = r"):
        call(sizes=(K, n, L, 5))
    q = np.ones((K, n))
    with pytest.raises(ValueError):
        call(q=q, leg=np.array([-1, 0], dtype=np.int64))
    np.testing.assert_array_equal(q, 1.0)


@requires_compiled
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_pose_equals_numpy_s_chain_product(name):
    """Random joint angles, base positions and legs: the compiled pose's joint origins, axes,
    foot, foot frame and Jacobian equal numpy's chain product (the column form of plain chains,
    the general product of HyQ's) to 1e-15 (m, -; the C library's sin and cos against numpy's,
    an ulp at most; HyQ's placement products summed in another order)."""
    robot, batch = _batch(name)
    rng = np.random.default_rng(4)
    K = 16 * batch.L
    qleg = rng.uniform(-2.0, 2.0, (K, batch.n))
    base = rng.uniform(-1.0, 1.0, (K, 3))
    leg = rng.integers(0, batch.L, K)
    compiled = batch._pose_compiled(qleg, base, leg)
    numpy_pose = (batch._pose_general if None in batch._plain else batch._pose_plain)(
        qleg, base, leg
    )
    for key in ("p", "z", "foot", "Rf", "J"):
        np.testing.assert_allclose(
            getattr(compiled, key), getattr(numpy_pose, key), rtol=0, atol=1e-15, err_msg=key
        )


def _states(robot, batch, rng, m=6):
    """Bent legs near standing with base and foot velocities and accelerations."""
    q, _ = _problem(robot, batch, rng, m=m)
    v = np.zeros((m, robot.nv))
    a = np.zeros((m, robot.nv))
    v[:, :3] = rng.normal(0.0, 1.0, (m, 3))
    a[:, :3] = rng.normal(0.0, 1.0, (m, 3))
    foot_v = rng.normal(0.0, 1.0, (m, batch.L, 3))
    foot_a = rng.normal(0.0, 5.0, (m, batch.L, 3))
    return q, v, a, foot_v, foot_a


@requires_compiled
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_rates_equal_numpy_s(name, monkeypatch):
    """The joint velocities and accelerations of random states, the same pose: compiled (one LU
    per pair) and numpy's (two LAPACK solves and the drift) agree to 1e-12 relative to the
    largest rate."""
    robot = get_robot(name)
    batch = LegBatch.build(robot)
    q, v0, a0, foot_v, foot_a = _states(robot, batch, np.random.default_rng(6))
    monkeypatch.setattr(leg_batch, "COMPILED_LEGS", False)
    pose = batch.pose(q)
    vn, an = batch.rates(pose, v0.copy(), a0.copy(), foot_v, foot_a)
    monkeypatch.setattr(leg_batch, "COMPILED_LEGS", True)
    vc, ac = batch.rates(pose, v0.copy(), a0.copy(), foot_v, foot_a)
    np.testing.assert_allclose(vc, vn, rtol=0, atol=1e-12 * np.max(np.abs(vn)))
    np.testing.assert_allclose(ac, an, rtol=0, atol=1e-12 * np.max(np.abs(an)))


@requires_compiled
def test_a_singular_jacobian_leaves_the_rates_to_numpy():
    """A pair whose Jacobian is exactly singular: the compiled rates write nothing and report
    it, and rates() then raises numpy's LinAlgError, as without the module."""
    robot, batch = _batch("solo12")
    q, v, a, foot_v, foot_a = _states(robot, batch, np.random.default_rng(8), m=2)
    pose = batch.pose(q)
    pose.J[3] = 0.0  # one pair's Jacobian exactly singular
    v0, a0 = v.copy(), a.copy()
    task = np.zeros((2 * batch.L, batch.r))
    task[:, :3] = (foot_v - v[:, None, :3]).reshape(-1, 3)
    assert not batch._rates_compiled(pose, v, a, task, foot_a)
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(a, a0)
    with pytest.raises(np.linalg.LinAlgError):
        batch.rates(pose, v, a, foot_v, foot_a)


@requires_compiled
def test_pose_and_rates_reject_wrong_buffers():
    """pose() and rates(): buffers of the wrong size, a leg index out of range or sizes other
    than n = r = 3 or 5 raise ValueError."""
    from planners import _legs

    K, n, L = 2, 3, 4
    f = np.zeros
    pose_args = [f((K, 3)), f(3), f((L, n, 3)), f((L, 3)), np.tile(np.eye(3), (L, n, 1, 1))]
    pose_args += [f((L, n), dtype=np.uint8), f(K, dtype=np.int64), f((L, n), dtype=np.int64)]
    pose_args += [f((K, n)), f((K, n, 3)), f((K, n, 3)), f((K, 3)), f((K, 3, 3)), f((K, 3, n))]
    _legs.pose(K, n, L, 3, *pose_args)  # the right buffers run
    bad = list(pose_args)
    bad[13] = f((K, 3, n + 1))
    with pytest.raises(ValueError, match="pose: J has"):
        _legs.pose(K, n, L, 3, *bad)
    bad = list(pose_args)
    bad[6] = np.array([0, L], dtype=np.int64)
    with pytest.raises(ValueError, match="leg indices"):
        _legs.pose(K, n, L, 3, *bad)
    with pytest.raises(ValueError, match="n = r"):
        _legs.pose(K, n, L, 5, *pose_args)
    rates_args = [f((K, n, 3)), f((K, n, 3)), f((K, 3)), np.tile(np.eye(3), (K, 1, 1))]
    rates_args += [f((K, 3)), f((K, 3)), f((K, n)), f((K, n)), np.ones(K, dtype=np.uint8)]
    _legs.rates(K, n, 3, *rates_args)
    np.testing.assert_array_equal(rates_args[-1], 0)  # identity Jacobians: solved
    bad = list(rates_args)
    bad[8] = np.zeros(K, dtype=np.int64)
    with pytest.raises(ValueError, match="rates: status has"):
        _legs.rates(K, n, 3, *bad)
    with pytest.raises(ValueError, match="n = r"):
        _legs.rates(K, n, 5, *rates_args)

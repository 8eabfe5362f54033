"""The compiled Newton iterations of the batched leg IK (planners._leg_newton) against numpy.

The reference is :meth:`LegBatch._newton_numpy`, the path without the module; the solutions
are also checked on Pinocchio's forward kinematics, independently of both. The two agree to
round-off: the sums are written in numpy's order (bitwise equal iterates on most walks), but
sin and cos are the C library's, and an iterate that lands at the tolerance by an ulp can take
one more step on one side (the root is the same to ~C·IK_TOL², C of order 5; the polished
solves to round-off).
"""

from __future__ import annotations

import sys
import types

import numpy as np
import pinocchio as pin
import pytest
from conftest import compiler_found

from planners import leg_batch
from planners.leg_batch import IK_MAX_ITER, IK_TOL, LegBatch
from planners.wholebody import WalkSpec, _set_base, plan_walk, standing_configuration
from quadruped_dyn.exceptions import QuadrupedDynWarning
from quadruped_dyn.registry import get_robot, robot_names

GAITS = ("trot", "pace", "crawl", "bound")


def _is_plain(name: str) -> bool:
    batch = LegBatch.build(get_robot(name))
    return batch is not None and None not in batch._plain


ROBOTS = [name for name in robot_names() if _is_plain(name)]
"""The registry robots of plain chains, which the compiled iterations serve (all but HyQ)."""


def test_compiled_newton_built_where_a_compiler_is():
    """Where the interpreter's C compiler is on PATH the install must have built the module
    (setup.py's optional extension fails silently, so this is where a broken build shows)."""
    if compiler_found():
        from planners import _leg_newton

        assert leg_batch.COMPILED_NEWTON
        assert leg_batch._compiled_newton is _leg_newton
    else:
        assert not leg_batch.COMPILED_NEWTON
        assert leg_batch._compiled_newton is None


def test_a_module_built_from_another_version_is_not_called(monkeypatch):
    """A module from an older _leg_newton.c (another INTERFACE_VERSION, or none) is not used,
    and a warning says how to rebuild."""
    import planners

    for stale in ({"INTERFACE_VERSION": leg_batch._NEWTON_INTERFACE - 1}, {}):
        fake = types.ModuleType("planners._leg_newton")
        fake.__file__ = "/old/_leg_newton.so"
        fake.__dict__.update(stale)
        monkeypatch.setattr(planners, "_leg_newton", fake, raising=False)
        monkeypatch.setitem(sys.modules, "planners._leg_newton", fake)
        with pytest.warns(QuadrupedDynWarning, match="built from another version.*pip install -e"):
            assert leg_batch._load_compiled_newton() is None
    monkeypatch.undo()
    if compiler_found():
        assert leg_batch._load_compiled_newton() is leg_batch._compiled_newton is not None


requires_compiled = pytest.mark.skipif(
    leg_batch._compiled_newton is None and not compiler_found(),
    reason="no C compiler: the module is not built here (the numpy iterations are tested)",
)


def _batch(name: str) -> tuple:
    robot = get_robot(name)
    batch = LegBatch.build(robot)
    assert batch is not None and None not in batch._plain, f"{name}: not a plain chain"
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
        monkeypatch.setattr(leg_batch, "COMPILED_NEWTON", compiled)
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
@pytest.mark.parametrize("name", ["collie2", "solo12", "go2", "anymal_b", "a1"])
def test_planned_walks_equal_with_either_iterations(name, gait, monkeypatch):
    """plan_walk with the compiled iterations equals plan_walk with numpy's: q, v, a to 1e-12
    (in units of rad, rad/s, rad/s²; the balancing sway's polished solves of point feet
    included)."""
    robot = get_robot(name)
    spec = WalkSpec(gait=gait, period=0.8, stride=0.06, samples_per_cycle=20, cycles=2)
    fast = plan_walk(robot, spec)
    monkeypatch.setattr(leg_batch, "COMPILED_NEWTON", False)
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


def test_chains_that_are_not_plain_iterate_in_numpy(monkeypatch):
    """HyQ's legs have placement rotations (not plain chains): the compiled iterations are not
    called, numpy's run and the feet reach their targets."""
    robot = get_robot("hyq")
    batch = LegBatch.build(robot)
    assert batch is not None and None in batch._plain

    def fail(*args, **kwargs):
        raise AssertionError("compiled iterations called for a chain that is not plain")

    monkeypatch.setattr(LegBatch, "_newton_compiled", fail)
    q0, targets = _problem(robot, batch, np.random.default_rng(2), m=3)
    q, _ = batch.solve(q0, targets, np.arange(3) * 0.01, check=True)
    for qi, tg in zip(q, targets, strict=True):
        np.testing.assert_allclose(_feet(robot, qi), tg, rtol=0, atol=1e-11)


@requires_compiled
def test_wrong_buffers_raise_value_error():
    """Buffers of the wrong size, a leg index out of range, an axis not 0-2 or sizes other than
    n = r = 3 or 5: ValueError, nothing written."""
    from planners import _leg_newton

    K, n, L = 2, 3, 4
    args = dict(
        base=np.zeros((K, 3)),
        target=np.zeros((K, 3)),
        c0=np.zeros(3),
        tp=np.zeros((L, n, 3)),
        tf=np.zeros((L, 3)),
        rfz=np.zeros((L, 3)),
        leg=np.zeros(K, dtype=np.int64),
        axes=np.zeros(n, dtype=np.int64),
        q=np.ones((K, n)),
        iters=np.zeros(K, dtype=np.int64),
        status=np.zeros(K, dtype=np.uint8),
    )

    def call(sizes=(K, n, L, 3), **over):
        a = {**args, **over}
        _leg_newton.newton(*sizes, *a.values(), IK_TOL, IK_MAX_ITER, 0.3, False)

    call()  # the right buffers run
    with pytest.raises(ValueError, match="tp has"):
        call(tp=np.zeros((L, n, 2)))
    with pytest.raises(ValueError, match="status has"):
        call(status=np.zeros(K, dtype=np.int64))
    with pytest.raises(ValueError, match="leg indices"):
        call(leg=np.array([0, L], dtype=np.int64))
    with pytest.raises(ValueError, match="axes"):
        call(axes=np.array([0, 1, 3], dtype=np.int64))
    with pytest.raises(ValueError, match="n = r"):
        call(sizes=(K, n, L, 5))
    q = np.ones((K, n))
    with pytest.raises(ValueError):
        call(q=q, leg=np.array([-1, 0], dtype=np.int64))
    np.testing.assert_array_equal(q, 1.0)

"""Exact replay: forward dynamics driven by the computed torques reproduces the plan."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import pytest

from planners.wholebody import WalkSpec, plan_and_solve, plan_walk
from quadruped_dyn.dynamics import compute_terms
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.projection import compute_projection
from quadruped_dyn.replay import (
    PlannedMotion,
    extend_trajectory,
    replay,
    replay_convergence,
)
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.trajectory_meta import PinocchioReplayMeta

PERIOD = 0.6
SPC = 120  # samples per cycle: spacing 5 ms
DS = PERIOD / SPC


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.collie2()


@pytest.fixture(scope="module")
def walks(robot):
    out = {}
    for gait in ("trot", "pace"):
        res = plan_and_solve(
            robot, WalkSpec(gait=gait, period=PERIOD, stride=0.06, samples_per_cycle=SPC, cycles=1)
        )
        assert res.summary.feasible
        out[gait] = res.trajectory
    return out


@pytest.mark.parametrize("gait", ["trot", "pace"])
def test_rk4_converges_at_fourth_order(robot, walks, gait):
    # dt a multiple of twice the spacing: every RK4 stage uses an exact torque sample except the
    # last stage of a phase (cubic extrapolation, O(ds^4)); the order is then the scheme's.
    study = replay_convergence(robot, walks[gait], dts=[8 * DS, 4 * DS, 2 * DS], method="rk4")
    for key in ("base_position_max", "base_attitude_max", "joint_max", "force_max"):
        e = [r.errors.as_dict()[key] for r in study.results]
        assert e[0] > e[1] > e[2], (key, e)
        # observed 3.1-4.2 (pre-asymptotic at the coarsest step), 3.7-4.1 between the finer two
        assert np.all(study.orders[key] > 3.0), (key, study.orders[key])
        assert study.orders[key][-1] > 3.5, (key, study.orders[key])
    fine = study.results[-1].errors
    # one cycle, dt = 10 ms: far below the plan's own scale (joints move ~0.3 rad, forces ~25 N)
    assert fine.joint_max < 1e-3 and fine.base_position_max < 1e-4 and fine.force_max < 2e-2
    assert fine.foot_max < 1e-5  # held feet stay on their footholds without Baumgarte terms
    assert study.results[-1].impulse_max < 1e-5  # the feet land at rest as planned


def test_euler_converges_at_first_order(robot, walks):
    study = replay_convergence(robot, walks["trot"], dts=[DS / 2, DS / 4, DS / 8], method="euler")
    for key in ("base_position_max", "joint_max", "force_max"):
        o = study.orders[key]
        assert np.all((o > 0.8) & (o < 1.5)), (key, o)


def test_first_node_matches_the_engine_projection(robot, walks):
    tr = walks["trot"]
    res = replay(robot, tr, dt=2 * DS, method="rk4")
    stance = tuple(np.array(robot.legs)[tr.contact[0]])
    proj = compute_projection(compute_terms(robot, tr.q[0], tr.v[0], stance=stance))
    a = proj.accelerations(tr.u[0])
    f = proj.forces(tr.u[0])
    # Pinocchio's KKT solve and the engine's projection (eq. 37-38) are the same math
    np.testing.assert_allclose(res.a[0], a, rtol=0, atol=1e-9 * np.abs(a).max())
    rows = proj.terms.rows
    w = np.array([res.wrench[0, robot.leg_index(leg), c] for leg, c in rows])
    np.testing.assert_allclose(w, f, rtol=0, atol=1e-9 * np.abs(f).max())
    # and the planned torques realise the planned acceleration (to the QP's tolerance)
    np.testing.assert_allclose(a, tr.a[0], rtol=0, atol=1e-5)


def test_replay_of_two_cycles_and_trajectory_output(robot, walks, tmp_path):
    tr = walks["trot"]
    coarse = replay(robot, tr, dt=4 * DS, method="rk4", cycles=2)
    res = replay(robot, tr, dt=2 * DS, method="rk4", cycles=2)
    assert res.t[-1] == pytest.approx(2 * PERIOD)
    assert res.errors.n_compared == 2 * SPC // 2
    # open loop, the walk is unstable (an inverted pendulum): errors grow over the cycles but
    # still converge at order ~4 when the step is halved
    assert coarse.errors.joint_max / res.errors.joint_max > 10.0
    out = res.to_trajectory()
    path = out.save(tmp_path / "replay.npz")
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.q, out.q)
    assert back.meta.simulation == PinocchioReplayMeta(method="rk4", dt=2 * DS)
    assert back.meta.to_json()["simulation"] == {
        "engine": "pinocchio",
        "method": "rk4",
        "dt": 2 * DS,
    }
    assert back.meta == replace(tr.meta, cycles=2, simulation=back.meta.simulation)


def test_extend_trajectory_matches_a_two_cycle_plan(robot, walks):
    two = plan_walk(
        robot, WalkSpec(gait="trot", period=PERIOD, stride=0.06, samples_per_cycle=SPC, cycles=2)
    )
    ext = extend_trajectory(robot, walks["trot"], cycles=2)
    np.testing.assert_allclose(ext.t, two.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ext.q, two.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ext.v, two.v, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ext.contact, two.contact)
    short = extend_trajectory(robot, ext, cycles=1)
    assert short.n_samples == SPC
    np.testing.assert_array_equal(short.q, walks["trot"].q)


def test_torque_interpolation_is_exact_on_samples_and_cubic_between(robot, walks):
    tr = walks["trot"]
    motion = PlannedMotion.from_trajectory(robot, tr)
    assert [p.start for p in motion.phases] == [0.0, pytest.approx(PERIOD / 2)]
    np.testing.assert_array_equal(motion.torque(tr.t[7], 0), tr.u[7])
    # a cubic in time is reproduced exactly by the 4-point Lagrange interpolation
    t = tr.t
    cubic = (1.0 + 2.0 * t - 3.0 * t**2 + 0.5 * t**3)[:, None] * np.ones(robot.k)
    m2 = PlannedMotion.from_trajectory(robot, tr, u=cubic)
    tm = 0.5 * (t[10] + t[11])
    np.testing.assert_allclose(
        m2.torque(tm, 0), cubic[0] * 0 + (1 + 2 * tm - 3 * tm**2 + 0.5 * tm**3)
    )
    end = PERIOD / 2  # phase end: extrapolated within the phase
    np.testing.assert_allclose(
        m2.torque(end - 1e-3, 0),
        1 + 2 * (end - 1e-3) - 3 * (end - 1e-3) ** 2 + 0.5 * (end - 1e-3) ** 3,
    )


def test_bad_inputs(robot, walks):
    tr = walks["trot"]
    with pytest.raises(InvalidInput, match="dt"):
        replay(robot, tr, dt=0.7 * DS)
    with pytest.raises(InvalidInput, match="dt"):
        replay(robot, tr, dt=-1.0)
    with pytest.raises(InvalidInput, match="method"):
        replay(robot, tr, dt=DS, method="rk2")
    bad = tr.u.copy()
    bad[3] = np.nan
    with pytest.raises(InvalidInput, match="infeasible"):
        replay(robot, tr, dt=DS, u=bad)
    with pytest.raises(InvalidInput, match="shape"):
        replay(robot, tr, dt=DS, u=bad[:, :3])
    with pytest.raises(InvalidInput, match="nq"):
        replay(Robot.collie2(base="free_flyer"), tr, dt=DS)
    with pytest.raises(InvalidInput, match="cycles"):
        extend_trajectory(robot, tr, cycles=0)


def test_cli_simulate_replay(robot, walks, tmp_path, capsys):
    from quadruped_dyn.cli import simulate

    path = walks["trot"].save(tmp_path / "trot.npz")
    parser = argparse.ArgumentParser()
    simulate.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["simulate", str(path), "--out", str(tmp_path / "sim.npz")])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "exact replay (rk4" in text and "joints" in text
    sim = Trajectory.load(tmp_path / "sim.npz")
    assert isinstance(sim.meta.simulation, PinocchioReplayMeta)
    args = parser.parse_args(["simulate", str(path), "--dt", "0.0013"])
    with pytest.raises(InvalidInput, match="dt"):
        args.func(args)

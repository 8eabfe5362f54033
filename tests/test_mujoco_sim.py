"""MuJoCo contact simulation: same model as Pinocchio, and the feasible trot walks."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.mujoco_sim import (
    FallCriteria,
    PDGains,
    _StateMap,
    build_mujoco_model,
    simulate_mujoco,
)
from quadruped_dyn.robot import Robot
from quadruped_dyn.trajectory_meta import MujocoSimulationMeta


def _dof_map(robot: Robot, mj) -> np.ndarray:
    """MuJoCo dof index of each Pinocchio velocity index (joints matched by name)."""
    vmap = np.zeros(robot.nv, dtype=int)
    vmap[robot.actuated_v_idx] = mj.joint_dof
    if robot.base == "paper":
        vmap[:5] = [mj.model.jnt_dofadr[mj.model.joint(n).id] for n in
                    ("base_x", "base_y", "base_z", "base_roll", "base_pitch")]  # fmt: skip
    return vmap


@pytest.mark.parametrize("base", ["fixed", "paper"])
def test_mass_matrix_and_bias_equal_pinocchio(base):
    # MuJoCo reads the same URDF; armature, damping and friction loss are 0 and the URDF
    # inertias are diagonal in their link frames, so the two models are the same to round-off.
    robot = Robot.collie2(base=base)
    mj = build_mujoco_model(robot, base=base)
    m = mj.model
    d = mujoco.MjData(m)
    assert np.all(m.dof_armature == 0) and np.all(m.dof_damping == 0)
    vmap = _dof_map(robot, mj)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = pin.randomConfiguration(robot.model)
        if base == "paper":
            q[:5] = rng.uniform(-0.5, 0.5, 5)
        v = rng.standard_normal(robot.nv)
        qpos = np.zeros(m.nq)
        qpos[mj.joint_qpos] = q[robot.actuated_q_idx]
        if base == "paper":
            qpos[vmap[:5]] = q[:5]
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Mp = pin.crba(robot.model, robot.data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M[np.ix_(vmap, vmap)], Mp, rtol=0, atol=1e-12 * np.abs(Mp).max())
        gp = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        np.testing.assert_allclose(d.qfrc_bias[vmap], gp, rtol=0, atol=1e-12 * np.abs(gp).max())
        qvel = np.zeros(m.nv)
        qvel[vmap] = v
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        b = pin.nonLinearEffects(robot.model, robot.data, q, v)
        np.testing.assert_allclose(d.qfrc_bias[vmap], b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_free_base_state_map_round_trip():
    robot = Robot.collie2()
    mj = build_mujoco_model(robot, base="free")
    smap = _StateMap(robot, mj)
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(robot.model)
    q[:5] = rng.uniform(-0.4, 0.4, 5)
    v = rng.standard_normal(robot.nv)
    qpos, qvel = smap.to_mujoco(q, v)
    q2, v2, yaw = smap.to_pinocchio(qpos, qvel)
    np.testing.assert_allclose(q2, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-12)
    assert abs(yaw) < 1e-12
    # the body's world orientation in MuJoCo equals Pinocchio's Rx(roll) Ry(pitch)
    d = mujoco.MjData(mj.model)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(mj.model, d)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q, v)
    pin.updateFramePlacements(robot.model, data)
    for j, fid in enumerate(robot.foot_frame_ids):
        np.testing.assert_allclose(
            d.xpos[mj.foot_bodies[j]], data.oMf[fid].translation, rtol=0, atol=1e-12
        )


@pytest.fixture(scope="module")
def trot():
    robot = Robot.collie2()
    res = plan_and_solve(
        robot, WalkSpec(gait="trot", period=0.6, stride=0.06, samples_per_cycle=100, cycles=1)
    )
    assert res.summary.feasible
    return robot, res


def test_feasible_trot_walks_five_cycles(trot):
    robot, res = trot
    rep = simulate_mujoco(robot, res.trajectory, cycles=5)
    assert not rep.fell and rep.survived_cycles == 5 and rep.walked, rep.describe()
    # measured (MuJoCo is deterministic): progress 0.695 of 0.599 m, PD share 15 %, slip
    # 0.5 mm, Joule loss 57.2 J simulated vs 56.2 J planned per cycle
    assert 0.8 * rep.planned_progress < rep.progress < 1.3 * rep.planned_progress
    assert rep.pd_share < 0.25 and rep.pd_rms < 0.3 * rep.ff_rms
    assert rep.slip_max < 2e-3
    assert rep.liftoff < 0.02
    assert 0.9 < rep.joule_sim / rep.joule_plan < 1.15
    tr = rep.trajectory
    assert tr.n_samples == 500 and isinstance(tr.meta.simulation, MujocoSimulationMeta)
    assert tr.meta.simulation.fell is False and tr.meta.simulation.fall_reason == ""
    # the floor carries the weight: mean vertical contact force = m g (to 1 %)
    fz = tr.wrench[1:, :, 2].sum(axis=1).mean()
    assert fz == pytest.approx(robot.mass * 9.81, rel=1e-2)


def test_contact_conditions_violated_walk_falls(trot):
    # the same speed in pace without the pendulum roll: no torques satisfy the centre of
    # pressure condition; driven by eq. 27's torques (which ignore it) the robot falls in cycle 1.
    robot = trot[0]
    spec = WalkSpec(
        gait="pace", period=0.6, stride=0.06, samples_per_cycle=40, cycles=1, roll="none"
    )
    res = plan_and_solve(robot, spec, solver="lagrange")
    assert not res.summary.feasible
    with pytest.raises(InvalidInput, match="NaN"):
        simulate_mujoco(robot, res.trajectory, cycles=2)
    rep = simulate_mujoco(robot, res.trajectory, cycles=2, u=res.solution.u_closest)
    assert rep.fell and rep.survived_cycles == 0, rep.describe()


def test_bad_inputs(trot):
    robot, res = trot
    with pytest.raises(InvalidInput, match="base"):
        build_mujoco_model(robot, base="wheeled")
    with pytest.raises(InvalidInput, match="mu"):
        build_mujoco_model(robot, mu=0.0)
    with pytest.raises(InvalidInput, match="two timesteps"):
        build_mujoco_model(robot, timestep=0.01)
    with pytest.raises(InvalidInput, match="stiffness"):
        PDGains.scaled(robot, stiffness=-1.0)
    with pytest.raises(InvalidInput, match="gains"):
        simulate_mujoco(robot, res.trajectory, gains=PDGains(np.ones(3), np.ones(3)))
    with pytest.raises(InvalidInput, match="base"):
        simulate_mujoco(Robot.collie2(base="free_flyer"), res.trajectory)
    with pytest.raises(InvalidInput, match="timestep"):
        simulate_mujoco(robot, res.trajectory, cycles=1, timestep=7e-4)
    assert FallCriteria().tilt > 0

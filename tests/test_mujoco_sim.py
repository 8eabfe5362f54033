"""MuJoCo contact simulation: same model as Pinocchio, the feasible trot walks, and infeasible
samples are driven only by explicit choice (the closest torques)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn import mujoco_sim
from quadruped_dyn.cli.main import main
from quadruped_dyn.dynamics import compute_terms
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.mujoco_sim import (
    MAX_STEPS,
    FallCriteria,
    PDGains,
    _StateMap,
    build_mujoco_model,
    simulate_mujoco,
)
from quadruped_dyn.replay import PlannedMotion, extend_trajectory
from quadruped_dyn.robot import Robot
from quadruped_dyn.torques import closest_torques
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


@pytest.fixture(scope="module")
def falling_pace(trot):
    # the same speed in pace without the pendulum roll: no torques satisfy the centre of
    # pressure condition; eq. 27's torques (which ignore it) are its closest torques
    robot = trot[0]
    spec = WalkSpec(
        gait="pace", period=0.6, stride=0.06, samples_per_cycle=40, cycles=1, roll="none"
    )
    res = plan_and_solve(robot, spec, solver="lagrange")
    assert not res.summary.feasible
    return robot, res


def test_contact_conditions_violated_walk_falls(falling_pace):
    # driven by eq. 27's torques the robot falls in cycle 1
    robot, res = falling_pace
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


@pytest.fixture(scope="module")
def crawl():
    # T = 0.8 s, S = 0.1 m: 4 of 100 samples ask a hip pitch 0.0137 N·m beyond its limit
    robot = Robot.collie2()
    spec = WalkSpec(gait="crawl", period=0.8, stride=0.1, samples_per_cycle=100, cycles=1)
    res = plan_and_solve(robot, spec)
    assert res.summary.n_infeasible == 4
    return robot, res


def test_closest_torques_fill_the_infeasible_samples_of_a_crawl(crawl):
    robot, res = crawl
    tr = res.trajectory
    filled = closest_torques(robot, tr)
    bad = np.flatnonzero(~tr.feasible)
    np.testing.assert_array_equal(filled.filled, bad)
    np.testing.assert_array_equal(filled.u[tr.feasible], tr.u[tr.feasible])  # kept as they are
    assert np.all(np.isfinite(filled.u))
    # the re-solve (per-sample reference path) names the violations the planner recorded
    # (batched fast path) in the file's meta: same condition, leg, joint and amount
    got = [(v["sample"], v["condition"], v["leg"], v["joint"]) for v in filled.violations()]
    want = [(v.sample, v.condition, v.leg, v.joint) for v in tr.meta.infeasible]
    assert got == want and all(g[1] == "torque_limit" for g in got)
    for v, m in zip(filled.violations(), tr.meta.infeasible, strict=True):
        assert v["value"] == pytest.approx(m.value, rel=1e-6) and v["unit"] == "N·m"
        # the amount is the torque beyond the URDF limit, computed from the filled torques
        j = robot.actuated_joints.index(v["joint"])
        over = abs(filled.u[v["sample"], j]) - robot.torque_limits[j]
        assert over == pytest.approx(v["value"], rel=1e-9)
    # eq. (3) is exact: Pinocchio's constrained forward dynamics with the filled torques (stance
    # feet held) gives the planned accelerations, to the QP's tolerance
    data = robot.model.createData()
    legs = np.array(robot.legs)
    for i in bad:
        terms = compute_terms(robot, tr.q[i], tr.v[i], stance=tuple(legs[tr.contact[i]]))
        a = pin.forwardDynamics(
            robot.model, data, tr.q[i], tr.v[i], robot.C @ filled.u[i], terms.E, terms.h
        )
        np.testing.assert_allclose(a, tr.a[i], rtol=0, atol=1e-6 * np.abs(tr.a[i]).max())
    assert "sample 1 (t = 0.0080 s): torque_limit on FL:FL_hip_pitch by 0.01372 N·m" in (
        filled.describe()
    )


def test_crawl_with_infeasible_samples_by_explicit_choice(crawl, tmp_path, capsys):
    robot, res = crawl
    tr = res.trajectory
    with pytest.raises(InvalidInput, match="NaN torques on 4 infeasible samples"):
        simulate_mujoco(robot, tr, cycles=1)
    rep = simulate_mujoco(robot, tr, cycles=1, u=closest_torques(robot, tr).u)
    # measured: walks its cycle, 0.130 of 0.132 m (MuJoCo clips the 0.0137 N·m excess)
    assert not rep.fell and rep.progress > 0.8 * rep.planned_progress, rep.describe()
    path = str(tr.save(tmp_path / "crawl.npz"))
    assert main(["simulate", path, "--engine", "mujoco", "--cycles", "1"]) == 2
    err = capsys.readouterr().err
    assert "4 of 100 samples are infeasible" in err and "--infeasible closest" in err
    argv = ["simulate", path, "--engine", "mujoco", "--cycles", "1", "--infeasible", "closest"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "filled 4 infeasible samples with the closest torques" in text
    for i, t, leg in ((1, 0.008, "FL"), (26, 0.208, "HR"), (51, 0.408, "FR"), (76, 0.608, "HL")):
        line = f"sample {i} (t = {t:.4f} s): torque_limit on {leg}:{leg}_hip_pitch by 0.01372 N·m"
        assert line in text
    assert "walked 1/1 cycles" in text


def test_simulation_length_is_checked_before_any_work(trot):
    robot, res = trot
    with pytest.raises(InvalidInput, match=f"above the limit of {MAX_STEPS:,} steps"):
        simulate_mujoco(robot, res.trajectory, cycles=10**6)
    with pytest.raises(InvalidInput, match="must divide the sample spacing"):
        simulate_mujoco(robot, res.trajectory, cycles=1, timestep=0.012)  # above the spacing


def _reference_run(robot, plan, motion, mj, d, smap, criteria):
    """The step loop written step by step: every reference, contact and sum at its own step."""
    gains = PDGains.scaled(robot)
    dt = mj.model.opt.timestep
    per_sample = int(round(motion.spacing / dt))
    sole_of = {int(g): j for j, g in enumerate(mj.sole_geoms)}
    lim, L = robot.torque_limits, len(robot.legs)
    out = {"index": [], "q": [], "v": [], "u": [], "wrench": [], "reason": "", "t_fail": None}
    sums = dict.fromkeys(("sum_pd", "sum_ff", "sq_pd", "sq_ff", "joule", "sat"), 0.0)
    anchor, slip, slips, prev = [None] * L, np.zeros(L), [], np.zeros(L, dtype=bool)
    stance = off = 0
    for step in range(int(round(motion.end / dt))):
        t = step * dt
        flags = np.array(motion.phases[motion.phase_at(t)].flags)
        u_ff = motion.torque(t, motion.phase_at(t))
        th_ref, dth_ref = motion.joint_state(t)
        tau_pd = gains.kp * (th_ref - d.qpos[mj.joint_qpos])
        tau_pd = tau_pd + gains.kd * (dth_ref - d.qvel[mj.joint_dof])
        tau = np.clip(u_ff + tau_pd, -lim, lim)
        sums["sat"] += int(np.sum(np.abs(u_ff + tau_pd) >= lim))
        d.ctrl[:] = tau
        touching, wrench, body_hit = np.zeros(L, dtype=bool), np.zeros((L, 6)), False
        for ic in range(d.ncon):
            con = d.contact[ic]
            g1, g2 = int(con.geom[0]), int(con.geom[1])
            other = g2 if g1 == mj.floor_geom else g1 if g2 == mj.floor_geom else None
            if other is not None and other not in sole_of:
                body_hit = True
            elif other is not None:
                j = sole_of[other]
                touching[j] = True
                if step % per_sample:
                    continue  # the wrench is recorded on the samples only
                f6 = np.zeros(6)
                mujoco.mj_contactForce(mj.model, d, ic, f6)
                f = (-1.0 if other == g1 else 1.0) * (np.array(con.frame).reshape(3, 3).T @ f6[:3])
                wrench[j] += np.concatenate([f, np.cross(con.pos - d.xpos[mj.foot_bodies[j]], f)])
        if step % per_sample == 0:
            q_p, v_p, yaw = smap.to_pinocchio(d.qpos, d.qvel)
            record = (step // per_sample, q_p, v_p, tau, wrench)
            for key, val in zip(("index", "q", "v", "u", "wrench"), record, strict=True):
                out[key].append(val)
            out["reason"] = mujoco_sim._fall_reason(
                q_p, yaw, plan.q[step // per_sample], body_hit, criteria, t
            )
            if out["reason"]:
                out["t_fail"] = t
                break
        sums["sum_pd"] += float(np.sum(np.abs(tau_pd)))
        sums["sum_ff"] += float(np.sum(np.abs(u_ff)))
        sums["sq_pd"] += float(np.sum(tau_pd**2))
        sums["sq_ff"] += float(np.sum(u_ff**2))
        sums["joule"] += float(np.sum(robot.joule_weights * tau**2)) * dt
        for j in range(L):
            if flags[j] and not prev[j]:
                anchor[j], slip[j] = None, 0.0
            if flags[j] and touching[j]:
                p = np.array(d.xpos[mj.foot_bodies[j]][:2])
                anchor[j] = p if anchor[j] is None else anchor[j]
                slip[j] = max(slip[j], float(np.linalg.norm(p - anchor[j])))
            elif not flags[j] and prev[j]:
                slips.append(slip[j])
            stance, off = stance + int(flags[j]), off + int(flags[j] and not touching[j])
        prev = flags
        mujoco.mj_step(mj.model, d)
    slips += [slip[j] for j in range(L) if prev[j]]
    return out | sums | {"slips": slips, "stance_steps": stance, "off_steps": off}


@pytest.mark.parametrize("walk", ["trot", "falling_pace"])
def test_step_loop_equals_a_step_by_step_loop_bit_for_bit(walk, request, monkeypatch):
    # _run_steps computes the references per block of steps before its loop and reduces the
    # sums after it; a loop that computes everything at its own step must give the same floats:
    # states, applied torques, floor wrenches, sums, slips and the fall. Blocks of 100 steps
    # (not a multiple of the 12 steps per sample) so that the runs cross block boundaries: the
    # trot's 1200 steps are 12 blocks, the pace falls at t = 0.39 s (step 312, block 4).
    robot, res = request.getfixturevalue(walk)
    u = None if walk == "trot" else res.solution.u_closest
    traj = res.trajectory if u is None else res.trajectory.with_torques(u)
    plan = extend_trajectory(robot, traj, cycles=1)
    motion = PlannedMotion.from_trajectory(robot, plan)
    runs = []
    for fast in (True, False):
        mj = build_mujoco_model(robot, mu=plan.meta.mu, timestep=motion.spacing / 12)
        d = mujoco.MjData(mj.model)
        smap = _StateMap(robot, mj)
        d.qpos[:], d.qvel[:] = smap.to_mujoco(plan.q[0], plan.v[0])
        mujoco.mj_forward(mj.model, d)
        if fast:
            monkeypatch.setattr(mujoco_sim, "_BLOCK", 100)
            gains = PDGains.scaled(robot)
            run = mujoco_sim._run_steps(
                mujoco, mj, d, smap, robot, plan, motion, gains.kp, gains.kd,
                timestep=motion.spacing / 12, criteria=FallCriteria(), progress=False,
            )  # fmt: skip
        else:
            ref = _reference_run(robot, plan, motion, mj, d, smap, FallCriteria())
        runs.append(d.qpos.copy())
    assert run.fell == (walk == "falling_pace") and run.reason == ref["reason"]
    assert run.t_fail == ref["t_fail"]
    assert walk == "trot" or run.t_fail > 300 * motion.spacing / 12  # past three blocks
    assert run.index == ref["index"]
    for key in ("q", "v", "u", "wrench"):
        np.testing.assert_array_equal(np.array(getattr(run, key)), np.array(ref[key]), err_msg=key)
    for key in ("sum_pd", "sum_ff", "sq_pd", "sq_ff", "joule", "sat"):
        assert getattr(run.tally, key) == ref[key], key
    assert run.slip.slips == ref["slips"] and len(ref["slips"]) > 0
    assert (run.slip.stance_steps, run.slip.off_steps) == (ref["stance_steps"], ref["off_steps"])
    np.testing.assert_array_equal(runs[0], runs[1])  # the final MuJoCo states


def test_consecutive_joint_addresses_are_read_as_a_view():
    # the step loop reads qpos/qvel of the joints through a slice when their addresses are
    # consecutive (both bases of Collie-2), else by the index array: the same values
    x = np.arange(30.0) * 1.5
    for index in (np.array([5, 6, 7, 8]), np.array([7, 5, 6]), np.array([3, 9])):
        sel = mujoco_sim._slice(index)
        assert isinstance(sel, slice) == bool(np.all(np.diff(index) == 1))
        np.testing.assert_array_equal(x[sel], x[index])
    mj = build_mujoco_model(Robot.collie2(), base="free")
    assert mujoco_sim._slice(mj.joint_qpos) == slice(7, 27)
    assert mujoco_sim._slice(mj.joint_dof) == slice(6, 26)

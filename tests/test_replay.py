"""Exact replay: forward dynamics driven by the computed torques reproduces the plan."""

from __future__ import annotations

import argparse
import math
import re
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planners.pendulum import trot_pendulum_parameters
from planners.wholebody import (
    WalkSpec,
    leg_length,
    plan_and_solve,
    plan_walk,
    standing_configuration,
)
from quadruped_dyn.cli.main import main
from quadruped_dyn.dynamics import compute_terms
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.projection import compute_projection
from quadruped_dyn.replay import (
    MAX_STEPS,
    PlannedMotion,
    extend_trajectory,
    fit_growth_rate,
    floquet_analysis,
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
    # last stage of a phase (cubic extrapolation, O(ds^4)); the order is then the scheme's. The
    # errors are compared up to the common horizon of validity: the 8 DS replay's angular error
    # passes 1e-2 rad at 0.54 s (trot) and 0.46 s (pace), before the cycle's end.
    study = replay_convergence(robot, walks[gait], dts=[8 * DS, 4 * DS, 2 * DS], method="rk4")
    assert 0.4 < study.horizon < PERIOD
    assert study.horizon == min(r.valid_until for r in study.results)
    for key in ("base_position_max", "base_attitude_max", "joint_max", "force_max"):
        e = [err.as_dict()[key] for err in study.errors]
        assert e[0] > e[1] > e[2], (key, e)
        # observed 3.35-4.14 (pre-asymptotic at the coarsest step), 3.80-3.98 between the finer
        assert np.all(study.orders[key] > 3.0), (key, study.orders[key])
        assert study.orders[key][-1] > 3.5, (key, study.orders[key])
    fine = study.results[-1]
    assert not fine.diverged and fine.horizon is None  # the finest step is valid all the cycle
    e = fine.errors
    # one cycle, dt = 10 ms: far below the plan's own scale (joints move ~0.3 rad, forces ~25 N)
    assert e.joint_max < 1e-3 and e.base_position_max < 1e-4 and e.force_max < 2e-2
    assert e.foot_max < 1e-5  # held feet stay on their footholds without Baumgarte terms
    assert fine.impulse_max < 1e-5  # the feet land at rest as planned


def test_euler_converges_at_first_order(robot, walks):
    study = replay_convergence(robot, walks["trot"], dts=[DS / 2, DS / 4, DS / 8], method="euler")
    assert 0.25 < study.horizon < PERIOD  # Euler's error passes 1e-2 rad at 0.305 s (DS / 2)
    for key in ("base_position_max", "base_attitude_max", "joint_max", "force_max"):
        o = study.orders[key]
        assert np.all((o > 0.9) & (o < 1.1)), (key, o)  # observed 0.99-1.00


@pytest.mark.parametrize("gait", ["trot", "pace"])
def test_errors_shrink_at_the_order_within_the_horizon_of_two_cycles(robot, walks, gait):
    # Over two cycles the open-loop walk diverges: the coarse replays stop, but up to the
    # common horizon the errors still converge at RK4's order (3 steps, 2 order estimates).
    study = replay_convergence(
        robot, walks[gait], dts=[8 * DS, 4 * DS, 2 * DS], method="rk4", cycles=2
    )
    assert study.results[0].diverged and study.horizon < PERIOD
    for key in ("base_attitude_max", "joint_max"):
        assert np.all(study.orders[key] > 3.3), (key, study.orders[key])  # observed 3.35-3.99


def test_divergence_stops_cleanly_and_is_reported(robot, walks, tmp_path):
    tr = walks["trot"]
    res = replay(robot, tr, dt=2 * DS, cycles=4)
    # the default bound (0.5 rad) stops it in the third cycle; everything kept is finite
    assert res.diverged and res.end == pytest.approx(4 * PERIOD)
    assert 2 * PERIOD < res.stop_time < 3 * PERIOD, res.stop_time
    assert "beyond the bound 0.5 rad" in res.stop_reason
    assert res.error[-1] > 0.5 and np.all(res.error[:-1] <= 0.5)
    assert res.error_t[-1] == pytest.approx(res.stop_time) == res.t[-1]
    for arr in (res.q, res.v, res.a, res.u, res.wrench, res.error):
        assert np.all(np.isfinite(arr))
    # the horizon: the first sample where the angular error passes the threshold
    h = np.flatnonzero(res.error > res.threshold)[0]
    assert res.horizon == res.error_t[h] and np.all(res.error[:h] <= res.threshold)
    assert res.horizon == pytest.approx(1.09)  # as for two cycles: same motion up to there
    assert res.growth.end == res.horizon and res.growth.growth == pytest.approx(100, rel=0.2)
    out = res.to_trajectory()  # the samples up to the stop
    assert out.t[-1] == pytest.approx(res.stop_time) and out.n_samples < 4 * SPC
    # no bound: it goes on until a velocity passes the engine's state limit (|v| <= 1e4,
    # docs/limits.md) or the state is no longer finite, then stops cleanly (the pre-fix replay
    # raised "invalid v: non-finite values" there)
    wild = replay(robot, tr, dt=2 * DS, cycles=4, bound=math.inf)
    assert wild.diverged and re.search("non-finite|velocity passed 10000", wild.stop_reason)
    assert res.stop_time < wild.stop_time < 4 * PERIOD
    assert np.all(np.isfinite(wild.q)) and np.all(np.isfinite(wild.v))
    np.testing.assert_array_equal(wild.q[: len(res.t)], res.q)  # same motion up to the bound


def test_fit_growth_rate_recovers_an_exponential():
    t = np.linspace(0.0, 1.0, 201)
    e = 1e-7 * np.exp(9.0 * t)
    fit = fit_growth_rate(t, e)
    assert fit.rate == pytest.approx(9.0, rel=1e-10)  # ln e is exactly linear
    assert fit.growth == pytest.approx(100.0, rel=0.05) and fit.end == 1.0
    assert fit.start == pytest.approx(1.0 - math.log(100) / 9.0, abs=t[1])
    # a build-up before the growth (a constant floor) is left out of the 2-decade window
    fit2 = fit_growth_rate(t, np.maximum(e, 1e-6), end=0.9)
    assert fit2.rate == pytest.approx(9.0, rel=1e-10) and fit2.end == pytest.approx(0.9)
    # growth by less than 2 decades: not measured
    assert math.isnan(fit_growth_rate(t, 1.0 + t).rate)
    assert math.isnan(fit_growth_rate(t, np.zeros_like(t)).rate)
    with pytest.raises(InvalidInput, match="decades"):
        fit_growth_rate(t, e, decades=0.0)


def test_growth_is_the_open_loop_instability(robot, walks):
    # The error's growth is the walk's own open-loop instability: the linearised replay over
    # one period (monodromy matrix by central differences of 4 nv replays) has Floquet
    # multipliers 804, 540, 262 per 0.6 s: rate ln(804) / 0.6 = 11.15 1/s, independent of the
    # step (8 DS and 4 DS agree to 0.2 %) and of the sampling (60 samples per cycle: 11.148).
    tr = walks["trot"]
    fl = floquet_analysis(robot, tr, dt=4 * DS)
    coarse = floquet_analysis(robot, tr, dt=8 * DS)
    assert fl.rate == pytest.approx(11.15, rel=2e-3)
    assert coarse.rate == pytest.approx(fl.rate, rel=5e-3)
    mu = fl.multipliers
    assert abs(mu[0].imag) < 1e-6 * abs(mu[0]) and abs(mu[1]) < abs(mu[0])
    # a replay started on the dominant mode deviates from the nominal one by mu per period
    # (to 1e-3), and by mu**2 after two to 20 %: measured 1.145 mu**2 at 4 DS (0.960 at 2 DS),
    # the same for eps from 1e-8 to 1e-10 (so linear): the second period's nominal motion has
    # drifted from the plan's periodic orbit, where the monodromy matrix was taken.
    w, vec = np.linalg.eig(fl.matrix)
    k = int(np.argmax(np.abs(w)))
    d = vec[:, k].real / np.linalg.norm(vec[:, k].real)
    eps, nv = 1e-9, robot.nv
    q0 = pin.integrate(robot.model, tr.q[0], eps * d[:nv])
    nominal = replay(robot, tr, dt=4 * DS, cycles=2)
    moved = replay(robot, tr, dt=4 * DS, cycles=2, initial_state=(q0, tr.v[0] + eps * d[nv:]))
    for c, expected, tol in ((1, abs(mu[0]), 1e-3), (2, abs(mu[0]) ** 2, 0.2)):
        i = int(np.argmin(np.abs(nominal.t - c * PERIOD)))
        dq = pin.difference(robot.model, nominal.q[i], moved.q[i])
        dev = np.linalg.norm(np.concatenate([dq, moved.v[i] - nominal.v[i]])) / eps
        assert dev == pytest.approx(expected, rel=tol), (c, dev, expected)
    # The replay's fitted rate (2 decades of error growth before the horizon, about half a
    # period) is an effective rate of the leading modes: 9.50 1/s here, between the third
    # (ln 262 / 0.6 = 9.28) and the first (11.15) exponent.
    res = replay(robot, tr, dt=2 * DS, cycles=2)
    exponents = np.log(np.abs(mu[:3])) / PERIOD
    assert 0.95 * exponents[2] < res.growth_rate < 1.02 * exponents[0], (res.growth, exponents)
    # Not the sec. 4.2 pendulum's rate sqrt(a) = 5.66 1/s: in the replay the stance feet are
    # held (so the robot cannot tip about the support line) but every joint is driven by fixed
    # torques, without stiffness: the body rolls on the stance legs' hip roll joints.
    q_stand = standing_configuration(robot, height=0.85 * leg_length(robot))
    pend = trot_pendulum_parameters(robot.model, q_stand, ("FR", "HL"), sole=robot.sole)
    assert fl.rate > 1.5 * math.sqrt(pend.a)


def test_fine_steps_converge_to_the_interpolated_torques_motion(robot):
    # Below 2 spacings RK4's stages use interpolated torques: the replay converges (in dt) to
    # the motion of those torques, not to the plan; that motion approaches the plan at order
    # ~4 in the spacing. So a finer step can be *worse* at fixed samples (attitude 4.9e-5 rad
    # at DS / 4 against 1.6e-5 at 2 DS, 120 samples per cycle) while more samples per cycle
    # always help.
    limit, exact = {}, {}
    for spc in (60, 120):
        spec = WalkSpec(gait="trot", period=PERIOD, stride=0.06, samples_per_cycle=spc, cycles=1)
        tr = plan_and_solve(robot, spec).trajectory
        ds = PERIOD / spc
        half, quarter = (replay(robot, tr, dt=f * ds).errors for f in (0.5, 0.25))
        for key in ("base_attitude_max", "joint_max", "base_position_max"):
            a, b = getattr(half, key), getattr(quarter, key)
            assert a == pytest.approx(b, rel=0.02), (spc, key, a, b)  # converged in dt
        limit[spc] = quarter
        exact[spc] = replay(robot, tr, dt=2 * ds).errors
    assert limit[120].base_attitude_max > 2.0 * exact[120].base_attitude_max
    for key in ("base_attitude_max", "joint_max", "base_position_max"):
        # measured ratios 9.2 (attitude, order 3.2), 16.7 and 17.1 (order 4.1)
        ratio = getattr(limit[60], key) / getattr(limit[120], key)
        assert ratio > 8.0, (key, ratio)


def test_work_limits_are_checked_before_any_work(robot, walks):
    tr = walks["trot"]
    start = time.perf_counter()
    with pytest.raises(InvalidInput, match="below the smallest step.*sample spacing"):
        replay(robot, tr, dt=1e-9)
    with pytest.raises(InvalidInput, match="above the largest step, 16 sample spacings"):
        replay(robot, tr, dt=32 * DS)
    with pytest.raises(InvalidInput, match=f"above the limit of {MAX_STEPS:,} steps"):
        replay(robot, tr, dt=2 * DS, cycles=10**9)  # no extension to 1e9 cycles is attempted
    with pytest.raises(InvalidInput, match="steps"):
        replay(robot, tr, dt=DS / 1000)  # 120 000 steps over one cycle
    assert time.perf_counter() - start < 0.5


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
    # open loop, the walk is unstable: errors grow over the cycles (the coarse step's passes
    # 1e-2 rad at 0.84 s, the finer one's at 1.09 s) but up to there still shrink at order ~4
    # when the step is halved
    assert coarse.horizon < res.horizon < 2 * PERIOD and not res.diverged
    horizon = coarse.valid_until
    assert coarse.errors_until(horizon).joint_max / res.errors_until(horizon).joint_max > 10.0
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


def test_batch_interpolation_equals_the_scalar_one_bit_for_bit(robot, walks):
    # PlannedMotion.torques / joint_states / phases_at (the MuJoCo loop's references, computed
    # for many times at once) against torque / joint_state / phase_at time by time: the same
    # floats. Two cycles of the trot with the stance flags changed on a few samples, so that
    # phases of 1, 2 and 3 samples (Lagrange through fewer than 4 samples) occur; times on and
    # between samples, at phase boundaries and outside the horizon (clamped joint states).
    tr = extend_trajectory(robot, walks["trot"], cycles=2)
    contact = tr.contact.copy()
    contact[5] = ~contact[5]  # a phase of one sample
    contact[40:42] = ~contact[40:42]  # two samples
    contact[80:83] = [True, True, True, True]  # three samples
    tr = replace(tr, contact=contact)
    motion = PlannedMotion.from_trajectory(robot, tr)
    widths = {p.last - p.first + 1 for p in motion.phases}
    assert {1, 2, 3} <= widths and max(widths) >= 4
    rng = np.random.default_rng(7)
    t = np.concatenate(
        [
            np.arange(int(round(motion.end / (DS / 7)))) * (DS / 7),  # 7 steps per spacing
            tr.t,
            [p.start for p in motion.phases],
            rng.uniform(-2 * DS, motion.end + 2 * DS, 500),
        ]
    )
    phases = motion.phases_at(t)
    assert phases.tolist() == [motion.phase_at(float(x)) for x in t]
    scalar_u = [motion.torque(float(x), int(p)) for x, p in zip(t, phases, strict=True)]
    np.testing.assert_array_equal(motion.torques(t), np.array(scalar_u))
    q, v = motion.joint_states(t)
    scalar = [motion.joint_state(float(x)) for x in t]
    np.testing.assert_array_equal(q, np.array([s[0] for s in scalar]))
    np.testing.assert_array_equal(v, np.array([s[1] for s in scalar]))
    # on a sample of its phase the torque is the sample; the joint state the planned one (to
    # 1e-12: t_j / Δs lands within an ulp of j, the Hermite weights are 0 and 1 to ~1e-15)
    on = motion.phases_at(tr.t)
    np.testing.assert_array_equal(motion.torques(tr.t, on), tr.u)
    q_s, v_s = motion.joint_states(tr.t)
    np.testing.assert_allclose(q_s, tr.q[:, robot.actuated_q_idx], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v_s, tr.v[:, robot.actuated_v_idx], rtol=0, atol=1e-12)


def test_bad_inputs(robot, walks):
    tr = walks["trot"]
    with pytest.raises(InvalidInput, match="dt"):
        replay(robot, tr, dt=0.7 * DS)
    with pytest.raises(InvalidInput, match="threshold"):
        replay(robot, tr, dt=DS, threshold=0.0)
    with pytest.raises(InvalidInput, match="bound.*below the threshold"):
        replay(robot, tr, dt=DS, threshold=0.1, bound=0.01)
    with pytest.raises(InvalidInput, match="invalid v"):
        replay(robot, tr, dt=DS, initial_state=(tr.q[0], np.full(robot.nv, np.nan)))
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
    assert args.func(args) == 0  # one cycle: valid all along
    text = capsys.readouterr().out
    assert "exact replay (rk4" in text and "joints" in text
    assert "valid over the whole replay" in text
    assert "error growth: not measured" in text  # 1.3e-6 rad after one step, x76 to the end
    sim = Trajectory.load(tmp_path / "sim.npz")
    assert isinstance(sim.meta.simulation, PinocchioReplayMeta)
    args = parser.parse_args(["simulate", str(path), "--dt", "0.0013"])
    with pytest.raises(InvalidInput, match="dt"):
        args.func(args)


def test_cli_simulate_reports_divergence_and_limits(walks, tmp_path, capsys):
    path = str(walks["pace"].save(tmp_path / "pace.npz"))
    out = str(tmp_path / "sim.npz")
    # computed but diverged: exit 1, the stop, the horizon and the growth rate printed
    assert main(["simulate", path, "--cycles", "3", "--dt", str(DS), "--out", out]) == 1
    text = capsys.readouterr().out
    assert "DIVERGED: stopped at t = " in text and "beyond the bound 0.5 rad" in text
    assert "horizon of validity: t = " in text and "error growth: rate" in text
    assert "torques between samples are interpolated" in text  # dt = DS with RK4
    sim = Trajectory.load(out)
    assert PERIOD < sim.t[-1] < 3 * PERIOD and sim.n_samples < 3 * SPC
    # limits refused before any work, one line, exit 2
    for argv, match in (
        (["--dt", "1e-9"], "below the smallest step"),
        (["--dt", "1"], "above the largest step"),
        (["--cycles", "200", "--dt", str(DS / 8)], "above the limit of 100,000 steps"),
        (["--cycles", "100000000"], "exceed the limit of 200000 simulated samples"),
        (["--engine", "mujoco", "--timestep", "1e-9"], "timestep.*above the limit"),
        (["--engine", "mujoco", "--timestep", "0.003"], "must divide the sample spacing"),
    ):
        start = time.perf_counter()
        assert main(["simulate", path, *argv]) == 2, argv
        err = capsys.readouterr().err
        assert re.search(match, err) and len(err.strip().splitlines()) == 1, err
        assert time.perf_counter() - start < 2.0


def test_cli_simulate_help_says_what_is_true(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in (
        "open-loop unstable",
        "horizon of validity",
        "stops as diverged",
        "Within the horizon the errors shrink with the step at the scheme's order",
        "interpolated torques",
        "--infeasible",
    ):
        assert phrase in text, phrase
    assert "errors against the plan shrink with the step)" not in text  # the old claim

"""Energy of a cycle (eq. 20-22): analytic signals, a real walk's torques, bad inputs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quadruped_dyn.energy import (
    cycle_energy,
    cycle_integral,
    energy_consumption,
    joule_loss,
    positive_work,
)
from quadruped_dyn.exceptions import InvalidInput


def times(T: float, n: int, c: int, phase: float = 0.0) -> np.ndarray:
    return phase + np.arange(n * c) * T / n


# ---- analytic signals ---------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "c", "phase"), [(16, 1, 0.0), (40, 2, 0.0), (40, 3, 0.123)])
def test_rectangle_rule_is_exact_for_a_trigonometric_polynomial(n, c, phase):
    # y = 3 + 2 sin(wt) + cos(2wt)^2 (harmonics up to 4 < n): integral over T is 3T + T/2.
    T = 0.8
    t = times(T, n, c, phase)
    w = 2 * np.pi / T
    y = 3 + 2 * np.sin(w * t) + np.cos(2 * w * t) ** 2
    assert cycle_integral(t, y, period=T) == pytest.approx(3.5 * T, rel=1e-13)


def test_rectangle_rule_is_spectrally_accurate_for_a_smooth_periodic_signal():
    # exp(cos(wt)) has every harmonic; its integral over T is T I0(1). The error falls faster
    # than any power of 1/n (about 2T I_n(1)): 3e-3 at n = 4, 1e-7 at 8, round-off at 16.
    T = 0.6
    exact = T * np.i0(1.0)
    errs = []
    for n in (4, 8, 16):
        t = times(T, n, 1)
        errs.append(abs(cycle_integral(t, np.exp(np.cos(2 * np.pi * t / T)), period=T) - exact))
    assert errs[0] > 1e-5
    assert errs[1] < 1e-6 * exact
    assert errs[2] < 1e-14 * exact


def test_joule_loss_of_sinusoidal_torques():
    # u_i = A_i sin(wt + phi_i): integral of w_i u_i^2 over T = w_i A_i^2 T / 2.
    rng = np.random.default_rng(0)
    T, n = 0.7, 50
    t = times(T, n, 2)
    A = rng.uniform(0.1, 2.0, 5)
    phi = rng.uniform(0, 2 * np.pi, 5)
    weights = rng.uniform(1.0, 30.0, 5)
    u = A * np.sin(2 * np.pi * t[:, None] / T + phi)
    assert joule_loss(t, u, weights, period=T) == pytest.approx(
        float(np.sum(weights * A**2) * T / 2), rel=1e-12
    )


def test_positive_work_keeps_only_delivered_power():
    T, n = 1.0, 2000
    t = times(T, n, 1)
    s = np.sin(2 * np.pi * t / T)[:, None]
    # u and rate in phase: power sin^2 >= 0, all of it counts: T/2.
    assert positive_work(t, s, s, period=T) == pytest.approx(T / 2, rel=1e-12)
    # in anti-phase: power <= 0, nothing is delivered.
    assert positive_work(t, s, -s, period=T) == 0.0
    # constant rate: positive part of sin, integral T/pi. The kink at the zero crossings makes
    # the rule O(1/n^2) there instead of spectral: 1e-6 relative at n = 2000.
    assert positive_work(t, s, np.ones_like(s), period=T) == pytest.approx(T / np.pi, rel=1e-6)


def test_energy_consumption_is_joule_loss_per_distance():
    assert energy_consumption(12.0, speed=0.25, period=0.8) == pytest.approx(12.0 / 0.2, rel=1e-15)


def test_nan_torques_give_nan_energy():
    T, n = 0.8, 10
    t = times(T, n, 1)
    u = np.ones((n, 2))
    u[3, 1] = np.nan
    assert math.isnan(joule_loss(t, u, np.ones(2), period=T))
    assert math.isnan(positive_work(t, u, np.ones_like(u), period=T))


# ---- bad input -----------------------------------------------------------------------------------


def test_bad_inputs_are_rejected():
    T, n = 0.8, 10
    t = times(T, n, 2)
    y = np.ones(t.shape)
    with pytest.raises(InvalidInput, match="period"):
        cycle_integral(t, y, period=0.0)
    with pytest.raises(InvalidInput, match="period"):
        cycle_integral(t, y, period=float("nan"))
    with pytest.raises(InvalidInput, match="whole cycles"):
        cycle_integral(t[:-3], y[:-3], period=T)
    with pytest.raises(InvalidInput, match="divide the period"):
        cycle_integral(t * 1.01, y, period=T)
    bumpy = t.copy()
    bumpy[5] += 1e-3
    with pytest.raises(InvalidInput, match="not uniform"):
        cycle_integral(bumpy, y, period=T)
    with pytest.raises(InvalidInput, match="shape"):
        cycle_integral(t, y[:-1], period=T)
    with pytest.raises(InvalidInput, match="weights"):
        joule_loss(t, np.ones((t.size, 2)), np.array([1.0, -1.0]), period=T)
    with pytest.raises(InvalidInput, match="shapes"):
        joule_loss(t, np.ones((t.size, 2)), np.ones(3), period=T)
    with pytest.raises(InvalidInput, match="shapes"):
        positive_work(t, np.ones((t.size, 2)), np.ones((t.size, 3)), period=T)
    with pytest.raises(InvalidInput, match="speed"):
        energy_consumption(1.0, speed=0.0, period=T)


# ---- a real walk ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot():
    from quadruped_dyn.robot import Robot

    return Robot.collie2()


@pytest.fixture(scope="module")
def walks(robot):
    from planners.wholebody import WalkSpec, plan_and_solve

    spec = WalkSpec(gait="trot", period=0.8, stride=0.08, samples_per_cycle=40, cycles=2)
    return {obj: plan_and_solve(robot, spec, objective=obj) for obj in ("joule", "torque")} | {
        "one_cycle": plan_and_solve(robot, replace(spec, cycles=1), objective="joule")
    }


def test_cycle_energy_of_a_walk_from_its_own_torques(robot, walks):
    traj = walks["joule"].trajectory
    assert walks["joule"].summary.feasible
    e = cycle_energy(robot, traj)
    T, n = traj.meta.period, traj.meta.samples_per_cycle
    # direct sums, motor by motor, of eq. 21 and eq. 20 over the samples of the two cycles
    E_e = 0.0
    for i, m in enumerate(robot.motors):
        E_e += float(
            np.sum(m.resistance * (traj.u[:, i] / (m.gear_ratio * m.torque_constant)) ** 2)
        )
    E_e *= T / n / 2
    rates = traj.v[:, robot.actuated_v_idx]
    E_m = float(np.sum(np.maximum(traj.u * rates, 0.0))) * T / n / 2
    assert e.E_e == pytest.approx(E_e, rel=1e-12)
    assert e.E_m == pytest.approx(E_m, rel=1e-12)
    assert (e.samples_per_cycle, e.cycles, e.feasible) == (40, 2, True)
    assert e.speed == pytest.approx(0.08 / (0.5 * 0.8), rel=1e-15)
    assert e.P == pytest.approx(e.E_e / (e.speed * T), rel=1e-15)
    # the trajectory's Joule weights are the robot's motors' R / (G K)^2
    np.testing.assert_allclose(traj.meta.weights, robot.joule_weights, rtol=1e-15)


def test_steady_walk_energy_is_the_same_in_every_cycle(robot, walks):
    # The plan is steady from t = 0: one cycle and the mean of two agree to the QP tolerance.
    two = cycle_energy(robot, walks["joule"].trajectory)
    one = cycle_energy(robot, walks["one_cycle"].trajectory)
    assert one.cycles == 1
    assert one.E_e == pytest.approx(two.E_e, rel=1e-6)
    assert one.E_m == pytest.approx(two.E_m, rel=1e-6)


def test_joule_objective_minimizes_the_joule_loss(robot, walks):
    # Same walk and constraints: the Joule-optimal torques lose no more than the least-squares
    # torques at every sample, hence over the cycle (margin: QP tolerance).
    ej = cycle_energy(robot, walks["joule"].trajectory)
    et = cycle_energy(robot, walks["torque"].trajectory)
    assert walks["torque"].summary.feasible
    assert ej.E_e <= et.E_e * (1 + 1e-9)
    w = robot.joule_weights
    per_sample_j = walks["joule"].trajectory.u ** 2 @ w
    per_sample_t = walks["torque"].trajectory.u ** 2 @ w
    assert np.all(per_sample_j <= per_sample_t * (1 + 1e-6) + 1e-9)


def test_net_joint_work_over_a_cycle_is_small(robot, walks):
    # Over one steady cycle the robot's energy returns to its start and the stance feet do no
    # work, so the net joint work is 0 in continuous time; sampled at 40 per cycle with torques
    # that jump at contact switches, it is a small fraction of the delivered work E_m.
    traj = walks["joule"].trajectory
    net = cycle_integral(traj.t, traj.u * traj.v[:, robot.actuated_v_idx], period=traj.meta.period)
    assert abs(net) < 0.1 * cycle_energy(robot, traj).E_m


def test_cycle_energy_checks_the_metadata(robot, walks):
    traj = walks["joule"].trajectory
    # a meta without a period cannot be built (tests/test_trajectory_meta.py); other joints:
    other = replace(
        traj, meta=replace(traj.meta, actuated_joints=tuple(reversed(robot.actuated_joints)))
    )
    with pytest.raises(InvalidInput, match="actuated joints"):
        cycle_energy(robot, other)

"""Work limits (docs/limits.md, "Work limits"): checked before the work, one line naming the limit.

And the numbers the limits protect: friction rows that cannot overflow at any finite μ (μ = 1e300
gives the torques of μ = 1e6 where friction does not bind), QP tolerances that float64 can meet
at the largest allowed velocity (a solve at |v| = 1e4 rad/s took 80 s, one at 1e5 never ended).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import random_state, rel_err

from quadruped_dyn import (
    ContactSettings,
    ProxQPSolver,
    build_problem,
    compute_projection,
    compute_terms,
    solve_sequence,
    solve_torques,
)
from quadruped_dyn.contact import contact_inequalities, contact_violations
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.solvers.diagnosis import attainable_tolerance, dynamics_scale, elastic_qp
from quadruped_dyn.validation import (
    MAX_ACCELERATION,
    MAX_CYCLES,
    MAX_POSITION,
    MAX_SAMPLES,
    MAX_SAMPLES_PER_CYCLE,
    MAX_SPEED,
    bounded_int,
    check_walk_size,
)


@pytest.fixture(scope="module")
def trot(collie2):
    from planners.wholebody import WalkSpec, plan_walk

    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=24, cycles=1)
    return plan_walk(collie2, spec)


def _fast(call, seconds=1.0):
    t0 = time.perf_counter()
    call()
    return time.perf_counter() - t0 < seconds


def test_walk_sizes_are_refused_before_planning():
    from planners.wholebody import WalkSpec

    base = dict(gait="trot", period=0.8, stride=0.1)
    cases = [
        ({"samples_per_cycle": MAX_SAMPLES_PER_CYCLE + 1}, "samples_per_cycle: 10001 exceeds"),
        ({"samples_per_cycle": 7}, "samples_per_cycle: 7; must be >= 8"),
        ({"samples_per_cycle": 24.5}, "samples_per_cycle"),
        ({"cycles": MAX_CYCLES + 1}, "cycles: 1001 exceeds the limit 1000"),
        ({"cycles": 0}, "cycles: 0; must be >= 1"),
        ({"samples_per_cycle": 10_000, "cycles": 6}, "60000 samples exceed the limit of 50000"),
    ]
    for kw, message in cases:
        with pytest.raises(InvalidInput, match=message):
            WalkSpec(**base, **kw)
    WalkSpec(**base, samples_per_cycle=10_000, cycles=5)  # 50 000 samples: at the limit
    check_walk_size(MAX_SAMPLES_PER_CYCLE, MAX_SAMPLES // MAX_SAMPLES_PER_CYCLE)
    for bad in (True, "8", float("nan"), float("inf"), None):
        with pytest.raises(InvalidInput, match="integer"):
            bounded_int("cycles", bad, maximum=10)


def test_state_magnitudes_are_refused_at_once(collie2, trot):
    q, v, a = trot.q[3], trot.v[3], trot.a[3]
    stance = tuple(np.array(collie2.legs)[trot.contact[3]])
    for vv, aa, message in [
        (np.full_like(v, 1e5), a, r"\|v\| = 1e\+05 exceeds the limit 10000"),
        (v, np.full_like(a, 1e300), r"\|a\| = 1e\+300 exceeds the limit 1e\+06"),
    ]:
        assert _fast(lambda vv=vv, aa=aa, message=message: _raises(collie2, q, vv, aa, stance,
                                                                   message))  # fmt: skip
    N = len(trot.t)
    big_v = trot.v.copy()
    big_v[5, 2] = -2 * MAX_SPEED
    with pytest.raises(InvalidInput, match=r"\|v\| = 2e\+04 exceeds"):
        solve_sequence(collie2, trot.q, big_v, trot.a, trot.contact)
    big_a = trot.a.copy()
    big_a[1, 0] = 1.5 * MAX_ACCELERATION
    with pytest.raises(InvalidInput, match=r"\|a\| = 1.5e\+06 exceeds"):
        solve_sequence(collie2, trot.q, trot.v, big_a, trot.contact)
    many = MAX_SAMPLES + 1
    rows = np.arange(many) % N
    with pytest.raises(InvalidInput, match="50001 samples exceed the limit of 50000"):
        solve_sequence(collie2, trot.q[rows], trot.v[rows], trot.a[rows], trot.contact[rows])


def _raises(robot, q, v, a, stance, message):
    with pytest.raises(InvalidInput, match=message):
        solve_torques(robot, q, v, a, stance=stance)


def test_solver_and_contact_settings_limits():
    for kw, message in [
        ({"max_iter": 10**7}, "max_iter: 10000000 exceeds the limit 1000000"),
        ({"max_iter": 0}, "max_iter: 0; must be >= 1"),
        ({"eps_abs": 0.0}, "eps_abs"),
        ({"eps_abs": float("nan")}, "eps_abs"),
        ({"eps_primal_inf": -1.0}, "eps_primal_inf"),
    ]:
        with pytest.raises(InvalidInput, match=message):
            ProxQPSolver(**kw)
    with pytest.raises(InvalidInput, match="friction_facets: 65 exceeds the limit 64"):
        ContactSettings(friction_facets=65)
    with pytest.raises(InvalidInput, match="mu"):
        ContactSettings(mu=float("inf"))
    ContactSettings(mu=1.7e308, friction_facets=64)  # any finite μ is valid
    with pytest.raises(InvalidInput, match="fz_min: 2000000.0 N exceeds the limit 1e"):
        ContactSettings(fz_min=2e6)  # at 1e308 a sample took 350 s and was reported solved
    for eps in (1.0, 1e308):  # eps_abs = 1 made a standing robot "infeasible"
        with pytest.raises(InvalidInput, match="eps_abs: .*; must be <= 1e-07"):
            ProxQPSolver(eps_abs=eps)
    for tol in (0.0, 1e-10, 2e-3, 1e308, float("nan")):  # a huge tol passed violated samples
        with pytest.raises(
            InvalidInput, match=r"tol: .*; must be a finite number in \[1e-09, 0.001\]"
        ):
            ContactSettings(tol=tol)
    assert ContactSettings(tol=1e-3).tol == 1e-3 and ContactSettings(tol=1e-9).tol == 1e-9
    for mu in (1e-5, 1e-4, 0.0099):  # 145 s (mu = 1e-5) for 8 samples of a trot
        with pytest.raises(InvalidInput, match="mu: .*; must be >= 0.01"):
            ContactSettings(mu=mu)
    assert ContactSettings(mu=0.01).mu == 0.01


def test_pd_gains_and_mujoco_steps_are_bounded(collie2):
    from quadruped_dyn import replay
    from quadruped_dyn.mujoco_sim import MAX_STEPS, PDGains
    from quadruped_dyn.validation import MAX_MUJOCO_STEPS, MAX_REPLAY_STEPS

    assert MAX_STEPS == MAX_MUJOCO_STEPS and replay.MAX_STEPS == MAX_REPLAY_STEPS
    for kw, message in [
        ({"stiffness": 1e308}, r"stiffness: 1e\+308; must be a finite number in \[0, 1000\]"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"time_constant": 2.0}, r"time_constant: 2.0; must be a finite number in \[0, 1\]"),
    ]:  # stiffness 1e308 made infinite gains and a MuJoCo warning, then a meta error
        with pytest.raises(InvalidInput, match=message):
            PDGains.scaled(collie2, **kw)
    gains = PDGains.scaled(collie2, stiffness=1e3, time_constant=1.0)
    np.testing.assert_array_equal(gains.kp, 1e3 * collie2.torque_limits)
    np.testing.assert_array_equal(gains.kd, gains.kp)


def test_configurations_far_out_are_refused_and_those_inside_are_exact(collie2):
    """On a flat floor the torques do not depend on where the robot stands: at the limit, 1e5 m
    away, they agree with those at the origin to 1e-10 N·m (5e-11 measured); at 1e20 m the
    contact Jacobian lost its rank to round-off and the stance was called singular."""
    from planners.wholebody import standing_configuration

    q0 = standing_configuration(collie2)
    zero = np.zeros(collie2.nv)
    ref = solve_torques(collie2, q0, zero, zero, stance=collie2.legs)
    q = q0.copy()
    q[0], q[1] = MAX_POSITION, -MAX_POSITION
    far = solve_torques(collie2, q, zero, zero, stance=collie2.legs)
    assert far.feasible and np.max(np.abs(far.u - ref.u)) < 1e-10
    assert np.max(np.abs(far.wrench - ref.wrench)) < 1e-10
    for i, value in ((0, 1e20), (6, -1e308)):
        q = q0.copy()
        q[i] = value
        with pytest.raises(
            InvalidInput, match=r"invalid q: \|q\| = .* exceeds the limit 100000 m or rad"
        ):
            solve_torques(collie2, q, zero, zero, stance=collie2.legs)


def test_friction_rows_are_the_same_inequalities_and_never_overflow():
    rows = [("FR", c) for c in range(3)]
    rng = np.random.default_rng(5)
    w = np.column_stack([rng.normal(0, 50, 500), rng.normal(0, 50, 500), rng.uniform(-5, 40, 500)])
    for mu in (0.6, 3.0, 1e6, 1e300, 1.7e308):
        G, c, labels = contact_inequalities(rows, ContactSettings(mu=mu), None)
        assert np.all(np.isfinite(G)) and np.max(np.abs(G)) <= 1.0
        fric = np.array([lab[0] == "friction" for lab in labels])
        # the unscaled row cos fx + sin fy - μ cos(π/N) fz <= 0, evaluated exactly where it can be
        ang = 2 * np.pi * np.arange(4) / 4
        with np.errstate(over="ignore"):
            unscaled = w[:, :2] @ np.array([np.cos(ang), np.sin(ang)]) - np.outer(
                w[:, 2], np.full(4, mu * np.cos(np.pi / 4))
            )
        scaled = w @ G[fric].T - c[fric]
        assert np.array_equal(scaled <= 0, unscaled <= 0)
        if mu <= 1.0 / np.cos(np.pi / 4):  # no scaling: the rows of before, bitwise
            assert np.array_equal(G[fric][:, 2], np.full(4, -mu * np.cos(np.pi / 4)))
    # violations at a huge μ: no overflow warning, a sliding foot with fz > 0 does not violate
    with np.errstate(all="raise"):
        wrench = np.array([[30.0, 40.0, 2.0, 0, 0, 0]])
        assert contact_violations(("FR",), wrench, ("FR",), ContactSettings(mu=1e308), None,
                                  (0, 1, 2)) == []  # fmt: skip
        out = contact_violations(("FR",), wrench, ("FR",), ContactSettings(mu=1.0), None, (0, 1, 2))
        # the pyramid's worst facet (k = 1, +y): 40 - 1.0 cos(pi/4) 2 N (docs/conventions.md)
        worst = 40.0 - np.cos(np.pi / 4) * 2.0
        assert [v.condition for v in out] == ["friction"] and out[0].value == pytest.approx(worst)


def test_huge_mu_gives_the_answer_of_mu_1e6(collie2, trot):
    """Friction does not bind on this trot at μ = 0.6: every μ >= 0.6 gives the same torques."""
    args = (collie2, trot.q, trot.v, trot.a, trot.contact)
    ref = solve_sequence(*args, mu=1e6, objective="joule")
    assert ref.all_feasible
    for mu in (0.6, 1e300, 1.7e308):
        seq = solve_sequence(*args, mu=mu, objective="joule")
        assert seq.all_feasible
        assert rel_err(seq.u, ref.u) < 1e-9  # ProxSuite's tolerance on the QP samples
    legs = np.array(collie2.legs)
    for i in range(0, len(trot.t), 6):  # the per-sample path (u-space QP)
        st = tuple(legs[trot.contact[i]])
        one = [solve_torques(collie2, trot.q[i], trot.v[i], trot.a[i], stance=st, mu=mu)
               for mu in (1e6, 1e300, 1.7e308)]  # fmt: skip
        assert all(s.feasible for s in one)
        assert rel_err(one[1].u, one[0].u) < 1e-8 and rel_err(one[2].u, one[0].u) < 1e-8


def test_huge_sole_gives_the_answer_of_a_1_km_sole(collie2, trot):
    """Centre-of-pressure rows are scaled as the friction rows (a 1e308 m sole took 295 s)."""
    legs = np.array(collie2.legs)
    for i in (3, 15):
        st = tuple(legs[trot.contact[i]])
        sols = [
            solve_torques(collie2, trot.q[i], trot.v[i], trot.a[i], stance=st,
                          settings=ContactSettings(sole=(h, h)))
            for h in (1e3, 1e300, 1.7e308)
        ]  # fmt: skip
        assert all(s.feasible for s in sols)
        assert rel_err(sols[1].u, sols[0].u) < 1e-8 and rel_err(sols[2].u, sols[0].u) < 1e-8
    rows = [("FR", c) for c in range(5)]
    G, _, _ = contact_inequalities(rows, ContactSettings(sole=(1.7e308, 2.0)), (1.7e308, 2.0))
    assert np.all(np.isfinite(G)) and np.max(np.abs(G)) <= 1.0


def test_qp_tolerance_is_one_float64_can_meet(collie2):
    """At the speed limit the QPs finish in a fraction of a second and keep eq. (3) exact."""
    assert attainable_tolerance(1e-10, 4.5e3) == 1e-10  # every real walk: unchanged
    assert attainable_tolerance(1e-10, 1e8) == pytest.approx(100 * np.finfo(float).eps * 1e8)
    rng = np.random.default_rng(0)
    q, v = random_state(collie2, rng)
    a = rng.normal(size=collie2.nv)
    v_max = np.sign(v) * MAX_SPEED
    t0 = time.perf_counter()
    sol = solve_torques(collie2, q, v_max, a, stance=("FR", "HL"))
    assert time.perf_counter() - t0 < 5.0  # 80 s with the absolute 1e-10
    terms = compute_terms(collie2, q, v_max, stance=("FR", "HL"))
    problem = build_problem(collie2, compute_projection(terms), a, settings=ContactSettings())
    scale = dynamics_scale(problem)
    assert scale > 1e8
    assert not sol.feasible  # 1e4 rad/s everywhere: no friction holds these feet
    # the diagnosis keeps eq. (3) to float64's resolution at that scale
    assert np.max(np.abs(problem.A_eq @ sol.u - problem.b_eq)) < 1e-8 * scale
    # the diagnosis's elastic QP converges (it ran to its iteration cap before)
    assert elastic_qp(problem).status == "PROXQP_SOLVED"


def test_nan_torques_from_a_backend_are_never_solved(collie2, trot):
    """A backend's NaN passed every "value > tol" test (fz_min = 1e308 was reported solved)."""
    from quadruped_dyn.solvers.base import finish_solution

    st = tuple(np.array(collie2.legs)[trot.contact[3]])
    terms = compute_terms(collie2, trot.q[3], trot.v[3], stance=st)
    problem = build_problem(collie2, compute_projection(terms), trot.a[3])
    sol = finish_solution(problem, np.full(collie2.k, np.nan), "test", 0, {}, 1e-6)
    assert sol.status == "infeasible"
    assert [(v.condition, v.value) for v in sol.violations][0] == ("dynamics", np.inf)

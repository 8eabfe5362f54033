"""Sensitivity of the conclusions: each walk threshold against a direct recomputation at it ± ε.

The thresholds (criteria.sensitivity) come from the sizing LP (HiGHS) and an LP bisection; each is
checked here by the engine's own pipeline (planner, ProxSuite QP, diagnosis) on a robot or a
setting built at the threshold's value times (1 ± ε): feasible on one side, not on the other. The
reduced problem (report.sensitivity_eval) is checked on synthetic walks whose thresholds are linear
in the stride, where the flip of conclusion (5) is known in closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn.analysis.criteria.sensitivity import (
    MASS,
    MU,
    SOLE,
    STANCE,
    mass_scaled_robot,
    sole_scaled_robot,
    walk_thresholds,
)
from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.robot import Robot
from quadruped_dyn.torques import solve_sequence

EPS = 1e-4
SPEC = WalkSpec(gait="pace", period=0.6, stride=0.08, samples_per_cycle=40, swing_height=0.03)
RANGES = {MU: (0.3, 1.0), SOLE: (0.5, 1.5)}
TOL = {MU: 0.01, SOLE: 0.02}


@pytest.fixture(scope="module")
def robot():
    return Robot.collie2()


@pytest.fixture(scope="module")
def walk(robot):
    return plan_and_solve(robot, SPEC, mu=0.6, objective="joule")


@pytest.fixture(scope="module")
def thresholds(robot, walk):
    return walk_thresholds(robot, walk, RANGES, TOL)


def _feasible(robot, walk, **settings):
    """The engine's QP verdict on the planned motion of ``walk`` with ``robot`` and settings."""
    plan = walk.plan
    sol = solve_sequence(
        robot,
        plan.q,
        plan.v,
        plan.a,
        plan.contact,
        objective="joule",
        settings=ContactSettings(**{"mu": 0.6, **settings}),
    )
    return np.asarray(sol.feasible, dtype=bool)


def test_the_walk_binds_near_its_nominal_limits(walk, thresholds):
    # the probe is feasible and close to its hip pitch limit: every threshold is informative
    assert walk.summary.feasible
    assert 0.9 < thresholds[STANCE] < 1.0 and 1.0 < thresholds[MASS] < 1.1
    assert 0.3 < thresholds[MU] < 0.6 and 0.5 < thresholds[SOLE] <= 1.0


def test_mass_threshold_matches_a_robot_built_with_scaled_inertias(robot, thresholds):
    k = thresholds[MASS]
    heavy, light = mass_scaled_robot(robot, k * (1 + EPS)), mass_scaled_robot(robot, k * (1 - EPS))
    assert heavy.mass == pytest.approx(robot.mass * k * (1 + EPS), rel=1e-12)
    # re-planned on the scaled robot: the planner's motion does not depend on a uniform scale
    a = plan_and_solve(light, SPEC, mu=0.6, objective="joule")
    b = plan_and_solve(heavy, SPEC, mu=0.6, objective="joule")
    assert a.summary.feasible and not b.summary.feasible
    assert np.max(np.abs(b.plan.q - a.plan.q)) < 1e-9


def test_mass_scale_multiplies_the_unlimited_torques(robot, walk):
    """Homogeneity: without limits the Joule-optimal torques of the same motion scale by k."""
    k = 1.37
    heavy = mass_scaled_robot(robot, k)
    plan = walk.plan
    args = (plan.q, plan.v, plan.a, plan.contact)
    free = ContactSettings(mu=0.6, torque_limits=False)
    u1 = solve_sequence(robot, *args, objective="torque", settings=free).u
    uk = solve_sequence(heavy, *args, objective="torque", settings=free).u
    assert np.max(np.abs(uk - k * u1)) < 1e-6 * np.max(np.abs(u1))


def _stance_scaled(robot, legs, f):
    """Collie-2 with the torque limits of the joints of ``legs`` times f."""
    limits = {
        j: f * float(robot.torque_limits[robot.actuated_joints.index(j)])
        for leg in legs
        for j in robot.leg_joints[leg]
    }
    return Robot.from_model(
        robot.model,
        legs=dict(zip(robot.legs, robot.foot_frames, strict=True)),
        contact_model=robot.contact_model,
        sole=robot.sole,
        name=robot.name,
        knee_forward=dict(robot.knee_forward),
        torque_limits=limits,
        motors=dict(zip(robot.actuated_joints, robot.motors, strict=True)),
    )


def test_stance_threshold_matches_the_engines_qp_with_stance_limits(robot, walk, thresholds):
    f = thresholds[STANCE]
    contact = walk.plan.contact
    sets = {tuple(np.array(robot.legs)[c]) for c in contact}
    # each support phase with its own stance legs' limits scaled: the binding phase flips at f
    verdicts = {}
    for legs in sets:
        rows = np.all(contact == np.isin(robot.legs, legs), axis=1)
        above = _feasible(_stance_scaled(robot, legs, f * (1 + EPS)), walk)[rows]
        below = _feasible(_stance_scaled(robot, legs, f * (1 - EPS)), walk)[rows]
        assert above.all()
        verdicts[legs] = below.all()
    assert not all(verdicts.values())


@pytest.mark.parametrize("name", [MU, SOLE])
def test_contact_threshold_brackets_the_engines_feasibility(robot, walk, thresholds, name):
    t = thresholds[name]
    if name == MU:
        at, below = _feasible(robot, walk, mu=t), _feasible(robot, walk, mu=t - TOL[MU])
    else:
        hx, hy = robot.sole
        at = _feasible(sole_scaled_robot(robot, t), walk, sole=(t * hx, t * hy))
        s = t - TOL[SOLE]
        below = _feasible(sole_scaled_robot(robot, s), walk, sole=(s * hx, s * hy))
    assert at.all() and not below.all()


def test_a_sizing_lp_the_dual_simplex_cannot_solve_falls_back_to_the_interior_point(robot):
    """Pace T = 1 s, S = 9 cm, 100 samples: one stance LP stopped HiGHS's dual simplex (status 4,
    "Not Set") and sample_scale raised; the interior point method solves it."""
    spec = WalkSpec(gait="pace", period=1.0, stride=0.09, samples_per_cycle=100, swing_height=0.03)
    res = plan_and_solve(robot, spec, mu=0.6, objective="joule")
    th = walk_thresholds(robot, res, RANGES, {MU: 0.1, SOLE: 0.2})
    assert res.summary.feasible and 0.5 < th[STANCE] < 1.0
    assert 1.0 < th[MASS] < 2.0  # feasible at nominal: the mass can grow until a limit binds


def test_sole_scaled_robot_keeps_everything_but_the_sole(robot):
    r = sole_scaled_robot(robot, 0.5)
    assert r.sole == pytest.approx((0.5 * robot.sole[0], 0.5 * robot.sole[1]), rel=1e-15)
    assert r.mass == pytest.approx(robot.mass, rel=1e-15)
    assert np.array_equal(r.torque_limits, robot.torque_limits)
    assert np.array_equal(r.joule_weights, robot.joule_weights)
    with pytest.raises(Exception, match="must be"):
        sole_scaled_robot(robot, -1.0)


# ---- the reduced problem on synthetic walks with a closed-form flip -----------------------------


def _synthetic(robot):
    """Trot and pace at T = 0.5 s whose stance thresholds are linear in the stride.

    Trot needs f = S / 0.1 (so S*(f) = 0.1 f, V = 0.4 f), pace f = 1 + (S - 0.1) / 0.05 (V = 0.2
    + 0.2 f): pace is faster by 0.2 - 0.2 f, more than trot's resolution tol/(alpha T) = 0.016
    m/s below f = 0.92, so conclusion (5) (trot cheaper at its one point) flips there.
    """
    from quadruped_dyn.analysis.criteria.stability import gait_stability
    from quadruped_dyn.analysis.report.sensitivity_eval import ProbeWalk, ReducedProblem

    stab = gait_stability(robot)
    T, strides = 0.5, tuple(round(0.02 * k, 12) for k in range(1, 7))
    need = {"trot": lambda S: S / 0.1, "pace": lambda S: 1 + (S - 0.1) / 0.05}
    walks = {}
    for g in ("trot", "pace"):
        for S in strides:
            th = {STANCE: need[g](S), MASS: 1 / need[g](S), MU: 0.3, SOLE: 0.5}
            walks[(g, T, S)] = ProbeWalk(g, T, S, need[g](S) <= 1, 100.0, th)
        S_e = 0.1 * 0.5 * T
        walks[(g, T, S_e)] = ProbeWalk(
            g, T, S_e, True, 100.0 if g == "trot" else 200.0, {STANCE: 0.1, MASS: 3.0}
        )
    assert stab.max_stable_stride("trot", T) > strides[-1]
    return ReducedProblem(
        robot=robot,
        duty_factors={"trot": 0.5, "pace": 0.5},
        speed_periods={"trot": (T,), "pace": (T,)},
        strides={("trot", T): strides, ("pace", T): strides},
        stride_step=0.02,
        resolution=0.004,
        energy_speed=0.1,
        energy_periods=(T,),
        walks=walks,
        stability_at=lambda name, x: stab,
    )


def test_reduced_problem_finds_the_closed_form_flip(robot):
    from quadruped_dyn.analysis.report.sensitivity_eval import flips

    rp = _synthetic(robot)
    for f in (0.6, 0.8, 1.0):
        d_t, d_p = rp.max_speed("trot", STANCE, f), rp.max_speed("pace", STANCE, f)
        assert d_t.speed[0] == pytest.approx(0.4 * f, rel=1e-12)
        assert d_p.speed[0] == pytest.approx(0.2 + 0.2 * f, rel=1e-12)
    found = flips(rp, STANCE, [0.6, 0.8, 1.0, 1.1], 5, 1e-6)
    assert len(found) == 1
    x, holds_above = found[0]
    assert x == pytest.approx(0.92, abs=1e-6) and holds_above is False
    assert rp.verdicts(STANCE, 0.92 - 1e-4)[4] and not rp.verdicts(STANCE, 0.92 + 1e-4)[4]
    # the mass scale reads the same thresholds the other way (feasible iff k <= 1/f*)
    assert rp.max_speed("trot", MASS, 1 / 0.8).speed[0] == pytest.approx(0.32, rel=1e-12)


def test_sensitivity_json_round_trips(robot):
    from quadruped_dyn.analysis.report.sensitivity import (
        InputSensitivity,
        Sensitivity,
        sensitivity_inputs,
    )
    from quadruped_dyn.analysis.report.settings import ReportSettings

    inp = sensitivity_inputs(robot, ReportSettings.quick())
    assert [i.name for i in inp] == [MASS, STANCE, "xi_limit_deg", MU, SOLE]
    assert all(i.lo < i.nominal < i.hi for i in inp)
    no = (False, True, True, True, False)
    top = (False, True, True, True, True)
    s = InputSensitivity(inp[1], (0.5, 1.0, 3.0), (no, no, top), ((),) * 4 + (((2.0, True),),))
    sens = Sensitivity("m", {"walks": 3}, no, (s,), {"5": "why"})
    back = Sensitivity.from_json(sens.to_json())
    assert back.to_json() == sens.to_json()
    assert sens.conditions(5) == (
        "would hold: flips on stance_torque_scale in [0.5, 3]: holds above 2, fails below"
    )
    assert sens.conditions(1) == "would hold for no single input within its range"
    assert sens.conditions(2) == "would fail for no single input within its range"


def _bisect(feasible, lo, hi, tol):
    """The plain bisection of contact_threshold: smallest feasible value to a bracket of tol."""
    if feasible(lo):
        return lo
    if not feasible(hi):
        return np.inf
    a, b = lo, hi
    while b - a > tol:
        mid = 0.5 * (a + b)
        a, b = (a, mid) if feasible(mid) else (mid, b)
    return b


def test_screened_thresholds_equal_the_one_by_one_lps(robot, walk, thresholds):
    """The thresholds (pruned, fast_scale screening, contact rows rebuilt from the nominal
    problems, per-sample verdicts carried along the bisection by monotonicity) against the
    reference: the sizing LP (linprog) of every sample alone for the scale thresholds, and for
    μ and the sole a bisection testing every sample, its problem rebuilt by build_problem, by
    its own LP at every step. Equal exactly: the binding sample and near-limit samples are
    decided by linprog on both paths."""
    from dataclasses import replace

    from quadruped_dyn.analysis.criteria.sensitivity import FEASIBILITY_TOL
    from quadruped_dyn.sizing import sample_scale, trajectory_problems
    from quadruped_dyn.solvers.base import build_problem

    problems = trajectory_problems(robot, walk.trajectory)
    every = list(range(robot.k))

    def stance(p):
        return [j for leg in p.projection.terms.stance for j in robot.leg_u_indices(leg)]

    scale = max(sample_scale(p, stance(p))[0] for p in problems if stance(p))
    assert thresholds[STANCE] == scale
    assert thresholds[MASS] == 1.0 / max(sample_scale(p, every)[0] for p in problems)
    base = problems[0].settings

    def feasible_at(settings):
        def test(p):
            q = build_problem(robot, p.projection, p.a, settings=settings, objective=p.objective)
            return sample_scale(q, every)[0] <= 1.0 + FEASIBILITY_TOL

        return all(test(p) for p in problems)

    mu = _bisect(lambda x: feasible_at(replace(base, mu=x)), *RANGES[MU], TOL[MU])
    assert thresholds[MU] == mu
    hx, hy = base.sole if base.sole is not None else robot.sole
    sole = _bisect(
        lambda x: feasible_at(replace(base, sole=(x * hx, x * hy))), *RANGES[SOLE], TOL[SOLE]
    )
    assert thresholds[SOLE] == sole


@pytest.mark.parametrize("settings", [{"mu": 0.35}, {"sole": (0.004, 0.003)}, {"mu": 1.0}])
def test_contact_rows_are_build_problems(robot, walk, settings):
    """The sensitivity's contact rows at other settings (built once per stance rows, applied
    to the nominal problem's projection) are those of build_problem at those settings, bit for
    bit, on every sample."""
    from dataclasses import replace

    from quadruped_dyn.analysis.criteria.sensitivity import _contact_rows
    from quadruped_dyn.sizing import trajectory_problems
    from quadruped_dyn.solvers.base import build_problem

    memo: dict = {}
    for p in trajectory_problems(robot, walk.trajectory):
        s = replace(p.settings, **settings)
        q = build_problem(robot, p.projection, p.a, settings=s, objective=p.objective)
        G, c = _contact_rows(p, s, memo)
        np.testing.assert_array_equal(G, q.G)
        np.testing.assert_array_equal(c, q.c)
    assert 0 < len(memo) <= 4  # one per stance set of the pace (and flight, if any)

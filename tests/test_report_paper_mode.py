"""The report's paper mode (:mod:`quadruped_dyn.analysis.report.paper_mode`) and sizing table.

The full-model report is the golden quick report (tests/golden/report_quick.json, read back with
``Report.from_json``): its full-model results are unchanged by the mode, which adds keys only.
The mode is computed on the quick grid; its conclusions are re-derived here from its numbers, its
walks re-solved directly, and the sizing table's scales checked by quadprog re-solves at
``scale (1 ± 1e-6)``.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import qpsolvers

from quadruped_dyn.analysis.criteria.stability import gait_stability
from quadruped_dyn.analysis.report import Report, ReportSettings
from quadruped_dyn.analysis.report import paper_mode as pm
from quadruped_dyn.analysis.report import sizing as rs
from quadruped_dyn.analysis.sweep import cached_robot, evaluate_walk, walk_params
from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.sizing import default_groups, size_actuators, trajectory_problems

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"
EPS = 1e-6


@pytest.fixture(scope="module")
def robot():
    return cached_robot("collie2")


@pytest.fixture(scope="module")
def full():
    return Report.from_json(json.loads(GOLDEN.read_text()))


@pytest.fixture(scope="module")
def stab(robot):
    return gait_stability(robot)


@pytest.fixture(scope="module")
def mode(tmp_path_factory, robot, full, stab):
    out = tmp_path_factory.mktemp("paper_mode")
    computed = pm.compute_paper_mode(
        out, robot, ReportSettings.quick(), stab, workers=1, scheduler=None, progress=False
    )
    hip_pitch = tuple(joints[1] for joints in robot.leg_joints.values())
    return pm.judge_paper_mode(full, computed, stab, hip_pitch)


def _params(mode, gait, period, stride, **options):
    s = mode.settings
    return walk_params(
        robot=s.robot,
        gait=gait,
        period=period,
        stride=stride,
        samples_per_cycle=s.samples_per_cycle,
        cycles=s.cycles,
        mu=s.mu,
        swing_height=s.swing_height,
        **{"objective": pm.OBJECTIVE, **pm.WALK_OPTIONS, **options},
    )


def test_the_reduced_grid_is_the_stated_one(mode):
    q = ReportSettings.quick()
    s = mode.settings
    assert s.gaits == ("trot", "pace") and s.periods == q.periods
    assert s.speeds == tuple(sorted(q.speeds))[::2]
    assert s.samples_per_cycle == max(pm.MIN_SAMPLES, q.samples_per_cycle // 2)


def test_the_modes_walks_are_the_idealised_qp(robot, mode):
    """A walk point of the mode is plan_and_solve with the swing-only limits, gravity-only g and
    eq. 26; the full model cannot torque the mode's fastest pace, the swing-only QP can."""
    from planners.wholebody import WalkSpec, plan_and_solve

    n = mode.max_speed.numeric["pace"]
    T, S = n.T_at_V_Gmax, n.stride[n.best]
    got = evaluate_walk(_params(mode, "pace", T, S))
    s = mode.settings
    spec = WalkSpec(
        gait="pace",
        period=T,
        stride=S,
        samples_per_cycle=s.samples_per_cycle,
        cycles=s.cycles,
        swing_height=s.swing_height,
    )
    want = plan_and_solve(
        robot,
        spec,
        objective="torque",
        settings=ContactSettings(torque_limit_legs="swing"),
        coriolis=False,
    )
    assert got.summary.feasible and want.summary.feasible
    np.testing.assert_allclose(got.trajectory.u, want.trajectory.u, rtol=0, atol=1e-12)
    exact = plan_and_solve(
        robot, spec, objective="torque", settings=ContactSettings(torque_limit_legs="swing")
    )
    assert np.max(np.abs(exact.trajectory.u - got.trajectory.u)) > 1e-6  # coriolis is applied
    assert not plan_and_solve(robot, spec, objective="joule").summary.feasible
    # beyond the bisection's bracket the mode fails by the condition it names
    if n.limited_by[n.best] == "dynamics":
        up = evaluate_walk(_params(mode, "pace", T, n.stride[n.best] + mode.settings.stride_tol))
        assert not up.summary.feasible


def _trend_holds(d, tol, alpha):
    idx = [i for i, lim in enumerate(d.limited_by) if lim == "dynamics" and d.stride[i] > 0]
    if len(idx) < 2:
        return None
    s = np.array([d.stride[i] for i in idx])
    v = np.array([d.speed[i] for i in idx])
    err = np.array([tol / (alpha * d.periods[i]) for i in idx])
    return bool(
        np.all(np.diff(s) > -tol)
        and np.all(np.diff(v) > -(err[:-1] + err[1:]))
        and v[-1] - v[0] > err[0]
    )


def test_the_conclusions_follow_from_the_modes_numbers(full, mode):
    c = {x.conclusion.id: x for x in mode.conclusions}
    assert sorted(c) == [1, 2, 3, 4, 5]
    ms, tol = mode.max_speed, mode.settings.stride_tol
    # (1): the pendulums, untouched by the idealisations
    assert c[1].conclusion.holds == c[1].full_model_holds == full.conclusions[0].holds
    # (2): every judged gait's largest stride and speed grow over its torque-limited periods
    trends = [_trend_holds(d, tol, 0.5) for d in ms.numeric.values()]
    judged = [t for t in trends if t is not None]
    assert c[2].conclusion.holds == (bool(judged) and all(judged))
    # (3): trot's and pace's V_Gmax peak before the longest period
    peaks = [d.speed[d.best] > d.speed[-1] and d.speed[d.best] > 0 for d in ms.numeric.values()]
    assert c[3].conclusion.holds == all(peaks)
    # (5): trot cheaper at most common points, pace faster by more than trot's resolution
    t, p = mode.energy["trot"].grid, mode.energy["pace"].grid
    both = t.stable & t.feasible & p.stable & p.feasible & np.isfinite(t.P) & np.isfinite(p.P)
    wins = int((t.P[both] < p.P[both]).sum())
    trot = ms.numeric["trot"]
    res = tol / (0.5 * trot.T_at_V_Gmax)
    speed_ok = ms.by_gait["pace"] - ms.by_gait["trot"] > res
    assert c[5].conclusion.holds == (wins * 2 > int(both.sum()) and speed_ok)
    for x, f in zip(mode.conclusions, full.conclusions, strict=True):
        assert x.full_model_holds == f.holds
        assert (x.would_hold_if is None) == x.conclusion.holds  # the bar: every failure explained
        assert x.carried_by


def test_the_attribution_is_each_idealisation_alone(mode):
    """Each variant's verdict of the mode's fastest walk, re-solved: the options as stated."""
    for gait, a in mode.attribution.items():
        for name, (options, objective) in pm.VARIANTS.items():
            params = _params(mode, gait, a["period"], a["stride"], objective=objective)
            for key in pm.WALK_OPTIONS:
                params.pop(key, None)
            params.update(options)
            res = evaluate_walk(params)
            assert res.summary.feasible == a["variants"][name]["feasible"], (gait, name)


def test_paper_mode_json_round_trips_and_is_in_report_md(full, mode):
    d = replace(full, paper_mode=mode).to_json()
    assert len(d["conclusions_paper_assumptions"]) == 5
    for item in d["conclusions_paper_assumptions"]:
        assert {"id", "statement", "holds", "evidence", "full_model_holds", "carried_by"} <= set(
            item
        )
    again = Report.from_json(json.loads(json.dumps(d)))
    assert again.to_json() == d
    md = "\n".join(pm.markdown_section(again))
    assert "## The conclusions under the paper's assumptions" in md
    assert md.count("| (") == 5


# ---- sizing --------------------------------------------------------------------------------------


def test_key_walks_are_the_reports(full):
    walks = rs.key_walks(full)
    for w in walks:
        if w.kind == rs.MAX_SPEED_WALK:
            d = full.max_speed.numeric[w.gait]
            assert (w.period, w.stride, w.speed) == (d.T_at_V_Gmax, d.stride[d.best], d.V_Gmax)
        else:
            fastest = max(s.speed for s in full.gait_selection if w.gait in s.by_gait)
            best = next(s for s in full.gait_selection if s.speed == fastest).by_gait[w.gait]
            alpha = full.energy[w.gait].duty_factor
            assert (w.period, w.speed) == (best.T, fastest)
            assert w.stride == pytest.approx(fastest * alpha * best.T, rel=1e-15)
    assert {(w.gait, w.kind) for w in walks} >= {
        ("trot", rs.MAX_SPEED_WALK),
        ("trot", rs.T_OPT_WALK),
    }


def _feasible(problem, lb, ub):
    f = problem.standard_form(orthonormal=True)
    x = qpsolvers.solve_qp(f.P, f.q, f.G, f.h, f.A, f.b, lb, ub, solver="quadprog")
    return x is not None


@pytest.fixture(scope="module")
def trot_walk(robot, full):
    from planners.wholebody import WalkSpec, plan_and_solve

    w = next(w for w in rs.key_walks(full) if (w.gait, w.kind) == ("trot", rs.MAX_SPEED_WALK))
    spec = WalkSpec(gait="trot", period=w.period, stride=w.stride, samples_per_cycle=40, cycles=1)
    return plan_and_solve(robot, spec, objective="joule")


def test_pruned_sizing_equals_the_full_sizing(robot, trot_walk):
    pruned = size_actuators(robot, trot_walk, prune=True)
    every = size_actuators(robot, trot_walk)
    for a, b in zip(pruned.groups, every.groups, strict=True):
        assert a.scale == b.scale and a.sample == b.sample and a.joint == b.joint, a.name
        assert np.all(a.scales >= b.scales * (1 - 1e-6) - 1e-12)  # skipped: an upper bound


@pytest.mark.parametrize("group", ["hip_pitch", "all joints", "hip pitch alone"])
def test_the_sizing_scale_is_the_feasibility_boundary(robot, trot_walk, group):
    """At scale (1 + eps) every sample is feasible, at (1 - eps) the binding one is not."""
    g = size_actuators(robot, trot_walk, prune=True).group(group)
    spec = next(s for s in default_groups(robot) if s.name == group)
    idx = [robot.actuated_joints.index(j) for j in spec.joints]
    problems = trajectory_problems(robot, trot_walk.trajectory)

    def limits(factor):
        lim = robot.torque_limits.copy() if spec.others_limited else np.full(robot.k, 1e6)
        lim[idx] = robot.torque_limits[idx] * g.scale * factor
        return lim

    up = limits(1 + EPS)
    assert all(_feasible(p, -up, up) for p in problems)
    down = limits(1 - EPS)
    assert not _feasible(problems[g.sample], -down, down)


def test_the_sizing_point_is_size_actuators(robot, trot_walk, full):
    w = next(w for w in rs.key_walks(full) if (w.gait, w.kind) == ("trot", rs.MAX_SPEED_WALK))
    params = walk_params(
        robot="collie2",
        gait="trot",
        period=w.period,
        stride=w.stride,
        samples_per_cycle=40,
        cycles=1,
        mu=0.6,
        objective="joule",
        swing_height=0.03,
    )
    got = rs.sizing_point({**params, "task": "sizing"})
    want = size_actuators(robot, trot_walk)
    for g in want.groups:
        assert got["groups"][g.name]["scale"] == pytest.approx(g.scale, rel=1e-12)
        assert got["groups"][g.name]["needed"] == pytest.approx(g.needed, rel=1e-12)


def test_the_speed_torque_point_is_torque_for_speed(robot):
    from quadruped_dyn.analysis.criteria.speed_torque import torque_for_speed
    from quadruped_dyn.analysis.sweep import engine_fingerprint

    params = {
        "task": "speed_torque",
        "engine": engine_fingerprint(),
        "robot": "collie2",
        "gait": "trot",
        "speed": 0.3,
        "periods": [0.4, 0.5],
        "samples_per_cycle": 20,
        "mu": 0.6,
        "xi_limit_deg": 10.0,
        "trot_T_max_at_S0": 0.8,
    }
    got = rs.speed_torque_point(params)
    want = torque_for_speed(robot, "trot", 0.3, periods=[0.4, 0.5], samples_per_cycle=20)
    assert want.best is not None and math.isfinite(want.best.scale)
    assert got["best"]["period"] == want.best.period
    assert got["best"]["scale"] == pytest.approx(want.best.scale, rel=1e-12)
    assert got["best"]["hip_pitch"] == pytest.approx(want.best.hip_pitch, rel=1e-12)

"""Actuator sizing (quadruped_dyn.sizing), checked against an independent QP solver and the LP."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from scipy.optimize import linprog

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn.cli.main import main
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.registry import get_robot
from quadruped_dyn.sizing import (
    ALL_JOINTS,
    HIP_PITCH_ALONE,
    LP_TOL,
    TIE_RTOL,
    JointSet,
    default_groups,
    fast_scale,
    sample_problems,
    sample_scale,
    size_actuators,
    trajectory_problems,
)

UNLIMITED = 1e6  # [N·m] a box that never binds (quadprog takes finite bounds)


@pytest.fixture(scope="module")
def collie2():
    return get_robot("collie2")


def _walk(robot, period, stride=0.1, gait="trot"):
    spec = WalkSpec(gait=gait, period=period, stride=stride, samples_per_cycle=20, cycles=1)
    return plan_and_solve(robot, spec)


@pytest.fixture(scope="module")
def walks(collie2):
    """A torque-feasible trot (T = 0.8 s) and one beyond the hip pitch limit (T = 0.5 s)."""
    return {T: _walk(collie2, T) for T in (0.8, 0.5)}


@pytest.fixture(scope="module")
def sizings(collie2, walks):
    return {T: size_actuators(collie2, w) for T, w in walks.items()}


def _quadprog_feasible(problem, limits):
    """Whether the torque QP has a solution within ``limits`` [N·m]: quadprog, exact active set."""
    f = problem.standard_form(orthonormal=True)
    x = qpsolvers.solve_qp(f.P, f.q, f.G, f.h, f.A, f.b, -limits, limits, solver="quadprog")
    return x is not None


@pytest.mark.parametrize("period", [0.8, 0.5])
def test_binding_scale_is_the_feasibility_boundary(collie2, walks, sizings, period):
    """At the binding sample the QP (quadprog, not the sizing LP) is feasible with the group's
    limits scaled by s (1 + 1e-6) and infeasible at s (1 - 1e-6): the scale is exact to 1e-6."""
    problems = trajectory_problems(collie2, walks[period].trajectory)
    joints = list(collie2.actuated_joints)
    checked = 0
    for g in sizings[period].groups:
        if not np.isfinite(g.scale):
            continue
        idx = [joints.index(j) for j in g.joints]
        for factor, feasible in ((1 + 1e-6, True), (1 - 1e-6, False)):
            limits = collie2.torque_limits.copy() if g.others_limited else np.full(20, UNLIMITED)
            limits[idx] = collie2.torque_limits[idx] * g.scale * factor
            assert _quadprog_feasible(problems[g.sample], limits) is feasible, (g.name, factor)
        checked += 1
    assert checked >= 3  # hip pitch, all joints, hip pitch alone at least


def test_every_sample_is_feasible_at_the_walk_scale(collie2, walks, sizings):
    """The walk's scale (the max over samples) makes every sample feasible (quadprog)."""
    problems = trajectory_problems(collie2, walks[0.5].trajectory)
    g = sizings[0.5].group("hip_pitch")
    idx = [list(collie2.actuated_joints).index(j) for j in g.joints]
    limits = collie2.torque_limits.copy()
    limits[idx] *= g.scale * (1 + 1e-9)
    assert all(_quadprog_feasible(p, limits) for p in problems)
    # and each sample's own scale is its boundary: feasible at scales[i] (1 + 1e-6)
    for i in (0, 5, 15):
        own = collie2.torque_limits.copy()
        own[idx] *= g.scales[i] * (1 + 1e-6)
        assert _quadprog_feasible(problems[i], own)


def test_the_lp_optimum_satisfies_every_condition(collie2, walks, sizings):
    """The torques at the optimum meet eq. (3), the contact rows and |u_j| <= s limit_j."""
    problems = trajectory_problems(collie2, walks[0.8].trajectory)
    joints = list(collie2.actuated_joints)
    lim = collie2.torque_limits
    for g in sizings[0.8].groups:
        idx = [joints.index(j) for j in g.joints]
        s, u = sample_scale(problems[g.sample], idx, others_limited=g.others_limited)
        assert s == g.scale and u is not None
        p = problems[g.sample]
        np.testing.assert_allclose(p.A_eq @ u, p.b_eq, rtol=0, atol=1e-8)
        assert np.max(p.G @ u - p.c) <= 1e-8
        assert np.all(np.abs(u[idx]) <= s * lim[idx] + 1e-9)
        others = [j for j in range(len(joints)) if j not in idx]
        if g.others_limited:
            assert np.all(np.abs(u[others]) <= lim[others] + 1e-9)
        ratio = np.abs(u[idx]) / lim[idx]
        assert ratio.max() == pytest.approx(s, rel=1e-9)
        assert g.needed == pytest.approx(g.scale * g.limit, rel=1e-15)


def test_the_lp_agrees_with_an_interior_point_solve_of_eq3_as_built(collie2, walks, sizings):
    """Another formulation (eq. 3 as unit-norm rows, not orthonormal; HiGHS interior point):
    the same scale to 1e-7 (the interior-point method's tolerance)."""
    problems = trajectory_problems(collie2, walks[0.8].trajectory)
    joints = list(collie2.actuated_joints)
    g = sizings[0.8].group(ALL_JOINTS)
    p = problems[g.sample]
    k, lim = collie2.k, collie2.torque_limits
    A_ub = np.vstack(
        [
            np.hstack([p.G, np.zeros((p.G.shape[0], 1))]),
            np.hstack([np.eye(k), -lim[:, None]]),
            np.hstack([-np.eye(k), -lim[:, None]]),
        ]
    )
    b_ub = np.concatenate([p.c, np.zeros(2 * k)])
    res = linprog(
        np.r_[np.zeros(k), 1.0],
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=np.hstack([p.A_eq, np.zeros((p.A_eq.shape[0], 1))]),
        b_eq=p.b_eq,
        bounds=[(None, None)] * k + [(0, None)],
        method="highs-ipm",
    )
    assert res.status == 0 and len(g.joints) == len(joints)
    assert res.x[-1] == pytest.approx(g.scale, rel=1e-7)


def test_sizing_matches_the_walk_verdicts(sizings, walks):
    """Torque-feasible walk: every group fits (s <= 1) and the LP's min-max ratio is at most the
    QP's max |u|/limit; the T = 0.5 s trot exceeds the hip pitch limit only (the diagnosis also
    names the centres of pressure it would move), and scaling hip pitch alone makes it feasible."""
    feasible = sizings[0.8]
    assert walks[0.8].summary.feasible
    for g in feasible.groups:
        assert g.scale <= 1 + 1e-9, g.name
    assert feasible.group(ALL_JOINTS).scale <= walks[0.8].summary.max_torque_ratio + 1e-9
    fast = sizings[0.5]
    failures = walks[0.5].summary.failures
    joints = {f["joint"].split("_", 1)[1] for f in failures if f["condition"] == "torque_limit"}
    assert not walks[0.5].summary.feasible and joints == {"hip_pitch"}
    hp = fast.group("hip_pitch")
    assert hp.scale > 1 and hp.joint.endswith("_hip_pitch") and hp.limit == 1.15
    # with only the hip pitch limit scaled the others cannot help: the same as all joints ...
    assert fast.group(ALL_JOINTS).scale == pytest.approx(hp.scale, rel=1e-9)
    # ... and without the other limits at all, no more is needed
    assert fast.group(HIP_PITCH_ALONE).scale <= hp.scale * (1 + 1e-9)
    # scaling another group cannot make the hip pitch samples feasible
    for name in ("hip_roll", "knee_pitch", "ankle_pitch", "ankle_roll"):
        g = fast.group(name)
        assert np.isinf(g.scale) and g.reason and np.isinf(g.scales[g.sample])
    table = fast.describe()
    assert "hip pitch alone" in table and "inf" in table


def test_default_groups_follow_the_leg_chains(collie2):
    groups = default_groups(collie2)
    names = [g.name for g in groups]
    assert names == [
        "hip_roll",
        "hip_pitch",
        "knee_pitch",
        "ankle_pitch",
        "ankle_roll",
        ALL_JOINTS,
        HIP_PITCH_ALONE,
    ]
    assert all(len(g.joints) == 4 for g in groups if g.name != ALL_JOINTS)
    alone = groups[-1]
    assert not alone.others_limited and alone.joints == groups[1].joints
    assert set(groups[-2].joints) == set(collie2.actuated_joints)


def _one_by_one(problems, group, others_limited):
    """The reference path: sample_scale on every sample, no screening, no pruning."""
    out = [sample_scale(p, group, others_limited=others_limited) for p in problems]
    return np.array([s for s, _ in out]), [u for _, u in out]


@pytest.mark.parametrize("period", [0.8, 0.5])
def test_screened_and_pruned_sizing_equal_the_one_by_one_lps(collie2, walks, sizings, period):
    """size_actuators (fast_scale screening, with and without pruning) against sample_scale on
    every sample: the same scale (to 1e-12 relative: the binding sample is solved by
    sample_scale in both), binding sample and joint; the screened per-sample scales agree to
    1e-9 relative or LP_TOL absolute (HiGHS' tolerances are absolute: 2.4e-12 measured on a
    scale of 0.0019); the same infeasible samples (T = 0.5 s is beyond the hip pitch limit:
    some groups are inf)."""
    walk = walks[period]
    problems = trajectory_problems(collie2, walk.trajectory)
    joints = list(collie2.actuated_joints)
    limits = collie2.torque_limits
    pruned = size_actuators(collie2, walk, prune=True)
    for g, p in zip(sizings[period].groups, pruned.groups, strict=True):
        idx = [joints.index(j) for j in g.joints]
        ref, optima = _one_by_one(problems, idx, g.others_limited)
        finite = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(g.scales), finite)
        np.testing.assert_allclose(g.scales[finite], ref[finite], rtol=1e-9, atol=LP_TOL)
        top = ref[finite].max()  # the first within TIE_RTOL of the largest binds (ties)
        i = int(np.flatnonzero(finite & (ref >= top * (1 - TIE_RTOL)))[0])
        ratio = np.abs(optima[i][idx]) / limits[idx]
        j = joints[idx[int(np.flatnonzero(ratio >= ratio.max() * (1 - TIE_RTOL))[0])]]
        for sized in (g, p):
            assert sized.finite_scale == pytest.approx(ref[i], rel=1e-12, abs=0)
            assert sized.joint == j
            assert sized.sample == (i if finite.all() else int(np.flatnonzero(~finite)[0]))
        assert np.all(p.scales[finite] >= ref[finite] * (1 - 1e-9))  # bounds where skipped


@pytest.mark.parametrize("period", [0.8, 0.5])
def test_fast_scale_is_the_linprog_lp_on_every_sample_and_group(collie2, walks, period):
    """fast_scale (one reused highspy model, warm-started, no presolve) against sample_scale
    (scipy's linprog with presolve, the reference) on every sample and group, others limited
    and not: the same infeasible samples and the same scales to 1e-9 relative or LP_TOL
    (measured: <= 4e-13); its basis carried from sample to sample changes nothing."""
    problems = trajectory_problems(collie2, walks[period].trajectory)
    joints = list(collie2.actuated_joints)
    infeasible = 0
    for g in default_groups(collie2):
        idx = [joints.index(j) for j in g.joints]
        ref, _ = _one_by_one(problems, idx, g.others_limited)
        got = np.array([fast_scale(p, idx, others_limited=g.others_limited) for p in problems])
        np.testing.assert_array_equal(np.isinf(got), np.isinf(ref))
        finite = np.isfinite(ref)
        np.testing.assert_allclose(got[finite], ref[finite], rtol=1e-9, atol=LP_TOL)
        infeasible += int((~finite).sum())
    assert (infeasible > 0) == (period == 0.5)  # the fast trot has groups without a scale


def test_fast_scale_with_replaced_contact_rows_is_the_linprog_lp(collie2, walks):
    """The ``rows`` override (the sensitivity's other μ): fast_scale and sample_scale on the
    rows of the problem rebuilt at μ = 0.05 agree, and equal sample_scale on that problem."""
    from dataclasses import replace

    from quadruped_dyn.solvers.base import build_problem

    problems = trajectory_problems(collie2, walks[0.8].trajectory)
    every = list(range(collie2.k))
    changed = infeasible = 0
    for p in problems:
        q = build_problem(collie2, p.projection, p.a, settings=replace(p.settings, mu=0.05))
        ref, _ = sample_scale(q, every)
        assert sample_scale(p, every, rows=(q.G, q.c))[0] == ref
        got = fast_scale(p, every, rows=(q.G, q.c))
        assert np.isinf(got) == np.isinf(ref)
        if np.isfinite(ref):
            assert got == pytest.approx(ref, rel=1e-9, abs=LP_TOL)
        changed += int(np.isfinite(ref) and ref > sample_scale(p, every)[0] * (1 + 1e-6))
        infeasible += int(np.isinf(ref))
    assert changed > 0 and infeasible > 0  # μ = 0.05 raises some scales, removes others


def test_fast_scale_from_threads_is_the_single_lp(collie2, walks):
    """Four threads screening the same walk at once (one HiGHS model per thread) get the values
    of sample_scale, as one thread does."""
    from concurrent.futures import ThreadPoolExecutor

    problems = trajectory_problems(collie2, walks[0.8].trajectory)
    every = list(range(collie2.k))
    ref, _ = _one_by_one(problems, every, True)

    def run(_):
        return np.array([fast_scale(p, every) for p in problems for _ in range(3)])

    with ThreadPoolExecutor(4) as ex:
        outs = list(ex.map(run, range(4)))
    for out in outs:
        np.testing.assert_allclose(out, np.repeat(ref, 3), rtol=1e-9, atol=LP_TOL)


def test_sample_problems_are_trajectory_problems_built_on_demand(collie2, walks):
    traj = walks[0.8].trajectory
    lazy = sample_problems(collie2, traj)
    full = trajectory_problems(collie2, traj)
    assert len(lazy) == len(full) == traj.n_samples
    assert lazy[3] is lazy[3] and lazy[-1] is lazy[len(lazy) - 1]
    for a, b in zip(lazy, full, strict=True):
        np.testing.assert_array_equal(a.G, b.G)
        np.testing.assert_array_equal(a.c, b.c)
        np.testing.assert_array_equal(a.A_eq, b.A_eq)
        np.testing.assert_array_equal(a.b_eq, b.b_eq)
    with pytest.raises(IndexError):
        lazy[len(lazy)]


def test_default_groups_equal_the_torque_figure_rows_without_matplotlib(collie2):
    """The leg-position groups are the rows of plots.joint_groups (the figure's oracle), built
    without importing matplotlib (checked in a fresh interpreter)."""
    import subprocess
    import sys

    from quadruped_dyn.plots import joint_groups

    rows = [(g.name, tuple(j for j in g.joints if j)) for g in joint_groups(collie2)]
    assert [(g.name, g.joints) for g in default_groups(collie2)[:-2]] == rows
    code = (
        "import sys; from quadruped_dyn.registry import get_robot; "
        "from quadruped_dyn.sizing import default_groups; default_groups(get_robot('collie2')); "
        "sys.exit('matplotlib' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_bad_groups_raise_the_project_error(collie2, walks):
    for bad, pattern in (
        ((JointSet("x", ("FR_nose",)),), "FR_nose"),
        ((JointSet("x", ()),), "(none)"),
    ):
        with pytest.raises(InvalidInput, match=pattern):
            size_actuators(collie2, walks[0.8], groups=bad)
    res = size_actuators(collie2, walks[0.8], groups=(JointSet("hp", ("FR_hip_pitch",)),))
    with pytest.raises(InvalidInput, match="valid: hp"):
        res.group("knee")


def test_plan_sizing_prints_the_table(capsys):
    argv = ["plan", "--gait", "pace", "--period", "0.8", "--stride", "0.1", "--sizing"]
    assert main([*argv, "--samples-per-cycle", "16", "--cycles", "1"]) == 0
    out = capsys.readouterr().out
    assert "actuator sizing of collie2 over 16 samples:" in out
    assert "limit [N·m]" in out and "needed [N·m]" in out
    rows = [line for line in out.splitlines() if line.startswith(("hip_pitch ", "hip pitch alone"))]
    assert len(rows) == 2 and all("_hip_pitch)" in r for r in rows)


def test_a_walk_no_actuator_can_make_is_infinite(collie2):
    """Pace on the straight line (sec. 3.2, roll none): its centre of pressure leaves the soles
    whatever the torques; every group's scale is inf, and quadprog, with no torque limits at all,
    confirms that those samples (and only those) have no solution."""
    spec = WalkSpec(
        gait="pace", period=0.8, stride=0.1, samples_per_cycle=16, cycles=1, roll="none"
    )
    walk = plan_and_solve(collie2, spec)
    res = size_actuators(collie2, walk)
    g = res.group(ALL_JOINTS)
    assert (
        np.isinf(g.scale) and np.isinf(g.needed) and "contact conditions at any scale" in g.reason
    )
    problems = trajectory_problems(collie2, walk.trajectory)
    unlimited = np.full(collie2.k, UNLIMITED)
    for i, p in enumerate(problems):
        assert _quadprog_feasible(p, unlimited) is bool(np.isfinite(g.scales[i])), i
    finite = g.scales[np.isfinite(g.scales)]
    if finite.size:
        assert g.finite_scale == finite.max()
    assert all(np.isinf(h.scale) for h in res.groups)
    assert "inf" in res.describe()


def test_the_walk_is_feasible_with_the_sized_hip_pitch_and_not_below(collie2, sizings):
    """End to end through the project's own pipeline: Collie-2 rebuilt with its hip pitch limits
    at s (1 + 1e-6) x 1.15 N·m solves every sample of the T = 0.5 s trot (ProxSuite QP); at
    s (1 - 1e-5) it does not (1e-5: above the QP's 1e-6 N·m reporting tolerance, 2e-5 N·m)."""
    import dataclasses

    from quadruped_dyn.registry import get_robot_spec

    hp = sizings[0.5].group("hip_pitch")
    spec = get_robot_spec("collie2")
    results = {}
    for factor in (1 + 1e-6, 1 - 1e-5):
        limits = {**spec.torque_limits, **{j: 1.15 * hp.scale * factor for j in hp.joints}}
        robot = dataclasses.replace(spec, torque_limits=limits).build(base="paper")
        assert robot.torque_limits[robot.actuated_joints.index(hp.joint)] == limits[hp.joint]
        results[factor] = _walk(robot, 0.5).summary
    assert results[1 + 1e-6].feasible
    weak = results[1 - 1e-5]
    assert not weak.feasible
    assert {f["joint"] for f in weak.failures if f["condition"] == "torque_limit"} <= set(hp.joints)


def test_ties_of_the_binding_sample_and_joint_go_to_the_first():
    """A symmetric gait's legs bind alike half a period apart: scales and torque ratios that
    differ by round-off are a tie (TIE_RTOL), broken by order, so the reported sample and joint
    do not depend on the last bits of the LPs (they flipped between runs of equal plans)."""
    from quadruped_dyn.sizing import _group_sizing

    joints = ("FR_hip_pitch", "HL_hip_pitch", "FR_knee_pitch")
    limits = np.array([1.15, 1.15, 2.0])
    t = np.array([0.0, 0.1, 0.2, 0.3])
    g = JointSet("hip_pitch", joints[:2])
    u = np.array([1.2, 1.2 * (1 + 1e-14), 0.5])  # the two hips tie by round-off
    optima = [u, u, u, u]
    row = np.array([0.9, 1.3, 1.3 * (1 + 1e-13), 1.0])
    got = _group_sizing(g, row, optima, [0, 1], joints, limits, t)
    assert (got.sample, got.t, got.joint) == (1, 0.1, "FR_hip_pitch")
    assert got.scale == row[1] and got.needed == got.scale * 1.15  # the binding sample's own
    # a real difference (beyond the tolerance) is not a tie
    row2 = np.array([0.9, 1.3, 1.3 * (1 + 100 * TIE_RTOL), 1.0])
    u2 = np.array([1.2, 1.2 * (1 + 100 * TIE_RTOL), 0.5])
    got2 = _group_sizing(g, row2, [u2] * 4, [0, 1], joints, limits, t)
    assert (got2.sample, got2.joint) == (2, "HL_hip_pitch")

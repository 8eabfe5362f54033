"""Torque limits on the swinging legs only (ContactSettings.torque_limit_legs = "swing").

The paper's sec. 5 limits the torque that swings a leg (eq. 12-13); the report's paper mode poses
the torque QP with ``|u_j| <= limit_j`` on the joints of the legs in swing at each sample only.
Checked independently: the QP is rebuilt here from the problem's unbounded rows (torque limits
off), the swing-leg box written from the robot's leg chains and the sample's contact flags, and
solved by quadprog (an exact active-set method); the fast path (wrench coordinates, ProxSuite) and
the per-sample path must give its torques. Tolerance 1e-6 N·m: the u-space ProxSuite QP at its
default eps_abs is good to ~1e-6 N·m on these samples (tests/test_fast_path.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from quadruped_dyn import build_problem, compute_projection, compute_terms, solve_sequence
from quadruped_dyn.contact import ContactSettings
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.solvers.base import torque_bounds

UNLIMITED = 1e6  # [N·m] quadprog takes finite bounds; never binds on these walks


@pytest.fixture(scope="module")
def pace(collie2):
    """A pace the full model cannot torque (stance hip pitch over its limit), 24 samples."""
    from planners.wholebody import WalkSpec, plan_walk

    return plan_walk(
        collie2, WalkSpec(gait="pace", period=0.8, stride=0.2, samples_per_cycle=24, cycles=1)
    )


def _swing_box(robot, contact_row):
    """The swing-only box, written from the leg chains and the contact flags alone."""
    ub = np.full(robot.k, UNLIMITED)
    for leg, on_floor in zip(robot.legs, contact_row, strict=True):
        if not on_floor:
            for j in robot.leg_joints[leg]:
                i = robot.actuated_joints.index(j)
                ub[i] = robot.torque_limits[i]
    return ub


def _quadprog(robot, plan, i):
    legs = np.array(robot.legs)
    terms = compute_terms(robot, plan.q[i], plan.v[i], stance=tuple(legs[plan.contact[i]]))
    free = ContactSettings(torque_limits=False)
    form = build_problem(robot, compute_projection(terms), plan.a[i], settings=free).standard_form(
        orthonormal=True
    )
    assert np.all(np.isinf(form.ub))  # the limits below are the test's own
    ub = _swing_box(robot, plan.contact[i])
    x = qpsolvers.solve_qp(
        form.P, form.q, form.G, form.h, form.A, form.b, -ub, ub, solver="quadprog"
    )
    return x, ub


@pytest.mark.parametrize("fast", [True, False])
def test_swing_only_limits_match_quadprog(collie2, pace, fast):
    settings = ContactSettings(torque_limit_legs="swing")
    sol = solve_sequence(
        collie2, pace.q, pace.v, pace.a, pace.contact, settings=settings, trajectory_mode=fast
    )
    full = solve_sequence(collie2, pace.q, pace.v, pace.a, pace.contact)
    assert not np.all(full.feasible)  # the full model fails this walk ...
    assert np.all(sol.feasible)  # ... the swing-only limits do not
    over_stance = 0
    for i in range(len(pace.t)):
        x, ub = _quadprog(collie2, pace, i)
        assert x is not None
        np.testing.assert_allclose(sol.u[i], x, rtol=0, atol=1e-6)
        assert np.all(np.abs(sol.u[i]) <= ub + 1e-6)
        over_stance += int(np.any(np.abs(sol.u[i]) > collie2.torque_limits + 1e-3))
    assert over_stance > 0  # some stance leg is beyond its limit: the option changes the QP


def test_torque_bounds_free_exactly_the_stance_joints(collie2):
    settings = ContactSettings(torque_limit_legs="swing")
    stance = ("FR", "HL")
    lb, ub = torque_bounds(collie2, settings, stance)
    for leg in collie2.legs:
        for j in collie2.leg_joints[leg]:
            i = collie2.actuated_joints.index(j)
            want = np.inf if leg in stance else collie2.torque_limits[i]
            assert ub[i] == want and lb[i] == -want
    lb_all, ub_all = torque_bounds(collie2, ContactSettings(), stance)
    np.testing.assert_array_equal(ub_all, collie2.torque_limits)
    np.testing.assert_array_equal(lb_all, -collie2.torque_limits)


def test_a_violation_on_a_swing_leg_is_still_reported(collie2):
    """A fast trot (eq. 12: 48 J S/(l T^2) = 3.1 N·m > 1.15 N·m): the swinging hip pitch binds and
    every torque-limit violation names a leg in swing at its sample."""
    from planners.wholebody import WalkSpec, plan_walk

    plan = plan_walk(
        collie2, WalkSpec(gait="trot", period=0.4, stride=0.2, samples_per_cycle=24, cycles=1)
    )
    settings = ContactSettings(torque_limit_legs="swing")
    sol = solve_sequence(collie2, plan.q, plan.v, plan.a, plan.contact, settings=settings)
    named = 0
    for s, row in zip(sol.solutions, plan.contact, strict=True):
        for v in s.violations:
            if v.condition == "torque_limit":
                assert not row[collie2.leg_index(v.leg)], (v, row)
                named += 1
    assert named > 0 and not np.all(sol.feasible)


def test_bad_torque_limit_legs_is_a_one_line_error():
    with pytest.raises(InvalidInput, match="torque_limit_legs.*valid: all, swing"):
        ContactSettings(torque_limit_legs="stance")

"""The torque needed for a target speed (quadruped_dyn.analysis.criteria.speed_torque, CLI size)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn.analysis.criteria.max_speed import analytic_max_speed
from quadruped_dyn.analysis.criteria.speed_torque import torque_for_speed
from quadruped_dyn.analysis.criteria.stability import gait_stability
from quadruped_dyn.cli.main import main
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.registry import get_robot, get_robot_spec

PERIODS = (0.5, 0.55, 0.7)


@pytest.fixture(scope="module")
def collie2():
    return get_robot("collie2")


@pytest.fixture(scope="module")
def trot(collie2):
    return torque_for_speed(collie2, "trot", 0.3, periods=PERIODS)


def test_strides_verdicts_and_the_best_point(collie2, trot):
    stab = gait_stability(collie2)
    for p in trot.points:
        assert p.stride == pytest.approx(0.3 * 0.5 * p.period, rel=1e-15)  # S = V_G alpha T
        assert p.T_max == stab.T_max("trot", p.stride)
        assert p.stable is stab.is_stable("trot", p.period, p.stride)
        if not p.stable:  # beyond T_max: not planned
            assert math.isnan(p.scale) and p.note == "unstable"
    sized = [p for p in trot.points if np.isfinite(p.scale)]
    assert [p.period for p in sized] == [0.5, 0.55]
    assert trot.best is min(sized, key=lambda p: p.scale)
    # hip pitch alone binds for Collie-2: its need is the all-joints scale times 1.15 N·m
    for p in sized:
        assert p.hip_pitch == pytest.approx(p.scale * 1.15, rel=1e-9)
    assert "best: T = 0.55 s" in trot.describe()


def test_the_best_scale_makes_the_walk_and_less_does_not(trot):
    """Collie-2 rebuilt with every limit scaled by s (1 + 1e-6) walks the best period's trot
    (ProxSuite QP, every sample); at s (1 - 1e-5) it does not (1e-5: above the QP's 1e-6 N·m
    reporting tolerance)."""
    best = trot.best
    assert best is not None
    spec = get_robot_spec("collie2")
    base = get_robot("collie2")
    feasible = {}
    for factor in (1 + 1e-6, 1 - 1e-5):
        limits = {
            j: float(u) * best.scale * factor
            for j, u in zip(base.actuated_joints, base.torque_limits, strict=True)
        }
        robot = dataclasses.replace(spec, torque_limits=limits).build(base="paper")
        walk = WalkSpec(gait="trot", period=best.period, stride=best.stride, samples_per_cycle=20)
        feasible[factor] = plan_and_solve(robot, walk).summary.feasible
    assert feasible == {1 + 1e-6: True, 1 - 1e-5: False}


def test_the_analytic_column_is_eq12(collie2, trot):
    """At the torque-limited stride of eq. (13)-(14), eq. (12) gives exactly U_limit."""
    T = 0.5
    ana = analytic_max_speed(collie2, T_max=T)
    speed = ana.S_max / (0.5 * T)
    res = torque_for_speed(collie2, "trot", speed, periods=(T,))
    assert res.points[0].analytic == pytest.approx(ana.U_limit, rel=1e-12)
    assert res.hip_pitch_limit == ana.U_limit


def test_bad_inputs_raise_the_project_error(collie2):
    for kwargs in ({"speed": 0.0}, {"speed": math.inf}, {"speed": 0.3, "periods": ()}):
        with pytest.raises(InvalidInput):
            torque_for_speed(collie2, "trot", **kwargs)
    with pytest.raises(InvalidInput, match="periods"):
        torque_for_speed(collie2, "trot", 0.3, periods=(0.5, -1.0))


def test_cli_size(capsys):
    assert main(["size", "--gait", "trot", "--speed", "0.3", "--periods", "0.55,0.7"]) == 0
    out = capsys.readouterr().out
    assert "best: T = 0.55 s" in out and "unstable" in out
    assert main(["size", "--gait", "trot", "--speed", "0.3", "--periods", "0.7"]) == 1
    assert "no stable period of the grid" in capsys.readouterr().out

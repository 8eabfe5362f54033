"""A walk's stability verdict beside its torque feasibility (plan, sweep, API summary)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from planners.gaits import GAITS
from planners.wholebody import StabilityVerdict, WalkSpec, plan_and_solve
from quadruped_dyn.analysis.criteria.stability import (
    gait_stability,
    stability_judge,
    walk_verdict,
)
from quadruped_dyn.analysis.report.compute import pace_result, trot_result
from quadruped_dyn.analysis.report.settings import ReportSettings
from quadruped_dyn.cli.main import main
from quadruped_dyn.exceptions import InvalidInput, UnknownGait
from quadruped_dyn.registry import get_robot

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"
SMALL = ["--samples-per-cycle", "16", "--cycles", "1"]


@pytest.fixture(scope="module")
def collie2():
    return get_robot("collie2")


@pytest.fixture(scope="module")
def report_stability(collie2):
    """The report's stability section for Collie-2, built as the report builds it."""
    settings = ReportSettings()
    stab = gait_stability(
        collie2,
        xi_limit=math.radians(settings.xi_limit_deg),
        trot_T_max_at_S0=settings.trot_T_max_at_S0,
    )
    return trot_result(stab, settings), pace_result(stab, settings)


def test_plan_calls_the_fast_trot_torque_feasible_but_unstable(capsys, report_stability):
    """Trot T = 0.8 s, S = 0.1 m: every QP sample solves, but T > T_max(0.1 m) of the report."""
    assert main(["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", *SMALL]) == 1
    out = capsys.readouterr().out
    assert "torque-feasible: yes, 16/16 samples solved" in out
    m = re.search(
        r"stable: no, unstable by the trot pendulum criterion \(T = 0\.8 s > "
        r"T_max = (\d+\.\d{4}) s at S = 0\.1 m\)",
        out,
    )
    assert m, out
    trot, _ = report_stability
    i = int(np.argmin(np.abs(np.asarray(trot.curve_stride) - 0.1)))
    assert trot.curve_stride[i] == pytest.approx(0.1, abs=1e-15)
    assert float(m.group(1)) == pytest.approx(trot.curve_T_max[i], abs=5e-5)  # 4 decimals
    # and the committed golden report says the same for this stride
    golden = json.loads(GOLDEN.read_text())["stability"]["trot"]["curve"]
    j = golden["stride"].index(0.1)
    assert float(m.group(1)) == pytest.approx(golden["T_max"][j], abs=5e-5)
    assert out.rstrip().endswith("not a valid walk: unstable by the gait's stability criterion")


def test_api_summary_has_both_verdicts(collie2, report_stability):
    """plan_and_solve(stability=...) carries the verdict; T_max equal to the report's to 1e-12."""
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=16, cycles=1)
    res = plan_and_solve(collie2, spec, stability=stability_judge(collie2))
    s = res.summary
    assert s.feasible and s.stable is False and not s.valid
    trot, _ = report_stability
    assert s.stability is not None and s.stability.T_max is not None
    assert s.stability.T_max == pytest.approx(trot.curve_T_max[20], rel=1e-12)
    lines = s.describe().splitlines()
    assert lines[0].startswith("torque-feasible: yes") and lines[-1].startswith("stable: no")
    # the trajectory file does not change with the verdict: same torques, same meta
    bare = plan_and_solve(collie2, spec)
    assert bare.summary.stability is None and bare.summary.stable is None
    assert not bare.summary.valid and "stable: not judged" in bare.summary.describe()
    np.testing.assert_array_equal(bare.trajectory.u, res.trajectory.u)
    assert bare.trajectory.meta == res.trajectory.meta


def test_pace_verdict_is_eq10_of_the_report(collie2, report_stability):
    _, pace = report_stability
    stab = gait_stability(collie2)
    v = walk_verdict(stab, "pace", 0.8, 0.1)
    assert v.stable is True and v.T_max == pace.T_max_eq10
    assert v.text.startswith("stable by the pace pendulum criterion (T = 0.8 s <= T_max = 0.8500")
    assert walk_verdict(stab, "pace", 0.86, 0.1).stable is False


@pytest.mark.parametrize("gait", ["trot", "pace", "bound"])
def test_the_verdict_changes_exactly_at_T_max(collie2, gait):
    """Just below T_max stable, just above unstable: the verdict is the criterion's boundary."""
    stab = gait_stability(collie2)
    for S in (0.0, 0.05, 0.1):
        T_max = stab.T_max(gait, S)
        assert walk_verdict(stab, gait, T_max * (1 - 1e-9), S).stable is True
        v = walk_verdict(stab, gait, T_max * (1 + 1e-9), S)
        assert v.stable is False and v.text.startswith(f"unstable by the {gait} ")
        assert v.T_max == T_max


def test_crawl_verdict_is_the_static_margin(collie2):
    from planners.static_margin import static_margin

    stab = gait_stability(collie2)
    v = walk_verdict(stab, "crawl", 1.0, 0.1)
    m = static_margin(collie2, 0.1, gait="crawl", duty_factor=GAITS["crawl"].duty_factor)
    assert v.stable is m.stable is True and v.T_max == math.inf
    assert f"margin {m.margin:.4g} m > 0 at S = 0.1 m" in v.text
    # a stride the legs cannot make: no verdict, with the reason
    far = walk_verdict(stab, "crawl", 1.0, 0.3)
    assert far.stable is None and far.text.startswith("no criterion: the static margin")


def test_no_verdict_without_a_criterion_or_at_another_duty_factor(collie2):
    stab = gait_stability(collie2)
    other = walk_verdict(stab, "trot", 0.5, 0.05, duty_factor=0.6)
    assert other.stable is None and "duty factor 0.5; this walk has 0.6" in other.text
    record = dataclasses.replace(
        GAITS["trot"], stability=None, no_stability_reason="an untested gait"
    )
    none = walk_verdict(gait_stability(collie2, records=[record]), "trot", 0.5, 0.05)
    assert none == StabilityVerdict(
        stable=None,
        text="no criterion: an untested gait",
        rule="no stability criterion: an untested gait",
    )
    with pytest.raises(UnknownGait):
        walk_verdict(stab, "gallop", 0.5, 0.05)
    for T, S in ((0.0, 0.1), (0.5, -0.1), (math.nan, 0.1)):
        with pytest.raises(InvalidInput):
            walk_verdict(stab, "trot", T, S)


def test_plan_stability_inputs_move_the_limit(capsys):
    """--trot-tmax-s0 is the report's input: calibrated on 1.2 s, T = 0.8 s at 0.1 m is stable."""
    args = ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", *SMALL]
    assert main([*args, "--trot-tmax-s0", "1.2"]) == 0
    assert "stable: yes, stable by the trot pendulum criterion" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main([*args, "--xi-limit-deg", "-3"])
    assert info.value.code == 2


def test_sweep_prints_the_stability_column(tmp_path, capsys):
    argv = ["sweep", "--gaits", "trot,pace", "--periods", "0.8", "--strides", "0.1"]
    small = ["--samples-per-cycle", "16", "--workers", "1", "--no-progress"]
    assert main([*argv, *small, "--out", str(tmp_path / "s")]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = lines.index(next(line for line in lines if line.startswith("gait ")))
    assert "stable" in lines[head] and "T_max [s]" in lines[head]
    rows = {line.split()[0]: line.split() for line in lines[head + 1 : head + 3]}
    assert rows["trot"][4:7] == ["True", "no", "0.5834"]
    assert rows["pace"][4:7] == ["True", "yes", "0.8500"]

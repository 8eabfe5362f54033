"""The report for robots other than Collie-2 (point feet), and the cross-robot comparison table.

Small grids (2 periods x 2 speeds, 16 samples per cycle, a coarse bisection) keep the two
point-foot reports (Unitree Go2, Solo-12) fast; the grid is the robot-scaled quick preset
thinned out, so the walks are the ones the real quick report computes.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from planners.pendulum import PACE_XI1_LIMIT_PAPER
from planners.swing import max_speed_analysis
from planners.wholebody import leg_length, pace_pendulum
from quadruped_dyn.analysis.criteria.compare import format_table
from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters
from quadruped_dyn.analysis.criteria.posture import own_posture
from quadruped_dyn.analysis.criteria.stability import TROT_CAP_RULE_POINT_FEET, gait_stability
from quadruped_dyn.analysis.report import (
    CONCLUSIONS,
    L_REF,
    Report,
    ReportSettings,
    build_report,
    grid_scale,
    scaled_settings,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownRobot
from quadruped_dyn.registry import get_robot

NUMBER = (int, float)
FIGURES = {"energy", "max_speed", "pace_phase", "trot_T_max", "gait_selection"}


def small(robot: str) -> ReportSettings:
    base = ReportSettings.quick(robot=robot)
    return replace(
        base,
        periods=base.periods[::2],
        speeds=base.speeds[:2],
        samples_per_cycle=16,
        stride_tol=round(base.stride_search_max / 3.5, 4),
    )


@pytest.fixture(scope="module")
def go2_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("report_go2")
    rep = build_report(out, settings=small("go2"), workers=2, progress=False)
    return out, rep


@pytest.fixture(scope="module")
def solo12_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("report_solo12")
    rep = build_report(out, settings=small("solo12"), workers=2, progress=False, compare="none")
    return out, rep


def strict_json(path):
    """report.json parsed, refusing NaN and infinities (not valid JSON)."""

    def bad(token):
        raise ValueError(f"invalid JSON constant {token}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


def number_or_reason(value, container: dict, reason_key: str):
    if value is None:
        assert isinstance(container.get(reason_key), str) and len(container[reason_key]) > 20
    else:
        assert isinstance(value, NUMBER) and math.isfinite(value)


def check_schema(r: dict) -> None:
    """docs/report-json.md, with null values allowed where a reason key documents them."""
    for key in ("leg_length", "swing_inertia", "torque_limit", "mass"):
        assert isinstance(r["robot"][key], NUMBER) and r["robot"][key] > 0
    pace = r["stability"]["pace"]
    for key in ("b", "xi_limit_deg", "T_max_eq10"):
        assert isinstance(pace[key], NUMBER) and pace[key] > 0
    number_or_reason(pace["T_max_exact"], pace, "T_max_exact_reason")
    trot = r["stability"]["trot"]
    assert set(trot["T_max"]) >= {"0.0", "0.06"}
    for v in trot["T_max"].values():
        number_or_reason(v, trot, "reason")
    ms = r["max_speed"]
    for key in ("S_max", "V_Gmax", "T_speed_opt"):
        assert isinstance(ms[key], NUMBER) and ms[key] > 0
    assert ms["type"] in ("a", "b")
    assert set(ms["by_gait"]) == {"trot", "pace", "crawl"}
    assert all(isinstance(v, NUMBER) for v in ms["by_gait"].values())
    for gait in ("trot", "pace", "crawl"):
        e = r["energy"][gait]
        assert set(e["coefficients"]) == {"C_sw", "C_up", "C_sp", "C_body"}
        for v in e["coefficients"].values():
            number_or_reason(v, e, "coefficients_reason")
        assert e["T_opt"] and all(float(k) > 0 for k in e["T_opt"])
        for v in e["T_opt"].values():
            if v is None:
                assert e.get("coefficients_reason") or e.get("T_opt_reason")
            else:
                assert isinstance(v, NUMBER) and v > 0
    cs = r["conclusions"]
    assert [c["id"] for c in cs] == [1, 2, 3, 4, 5]
    for c in cs:
        assert c["statement"] == CONCLUSIONS[c["id"] - 1]
        assert isinstance(c["holds"], bool)
        assert isinstance(c["evidence"], str) and len(c["evidence"]) > 40


@pytest.mark.parametrize("which", ["go2_out", "solo12_out"])
def test_point_foot_report_is_schema_valid_with_figures(which, request):
    out, rep = request.getfixturevalue(which)
    on_disk = strict_json(out / "report.json")
    check_schema(on_disk)
    assert Report.from_json(on_disk).to_json() == on_disk  # point-foot nulls and reasons too
    run_facts = {"runtime_s", "sweep"}
    assert {k: v for k, v in on_disk.items() if k not in run_facts} == {
        k: v for k, v in rep.to_json().items() if k not in run_facts
    }
    # the trot diagonal pendulum needs soles: null with the reason, trot capped by pace
    trot = on_disk["stability"]["trot"]
    assert trot["T_max"] == {"0.0": None, "0.06": None} and "point feet" in trot["reason"]
    pace_T = on_disk["stability"]["pace"]["T_max_eq10"]
    assert trot["stability_cap"] == {"rule": TROT_CAP_RULE_POINT_FEET, "T_max": pace_T}
    assert on_disk["inputs"]["trot_T_max_at_S0"] is None
    assert "not used" in on_disk["inputs"]["trot_T_max_at_S0_reason"]
    assert on_disk["paper_comparison"] == [] and on_disk["paper_comparison_reason"]
    # a free-flyer base is not mapped to MuJoCo: no key walk is judged, each says why (a walk
    # found says it is not simulated; a gait without one says that)
    walks = on_disk["simulation"]["walks"]
    assert walks and all(w["walks"] is None and w["reason"] for w in walks)
    assert all("not simulated" in w["reason"] for w in walks if w["period"] is not None)
    assert any(w["period"] is not None for w in walks)
    assert set(rep.figures) >= FIGURES
    md = (out / "report.md").read_text(encoding="utf-8")
    for name in rep.figures.values():
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
        assert f"({name})" in md
    for c in rep.conclusions:
        verdict = "holds" if c.holds else "does not hold"
        assert f"*{c.statement}* — **{verdict}**" in md


def test_point_foot_report_marks_the_assumed_inputs(go2_out):
    out, rep = go2_out
    md = (out / "report.md").read_text(encoding="utf-8")
    assert md.count("**INPUT**") == 2
    assert md.count("(the paper's Collie-2 value, assumed for this robot)") == 2
    assert "assumed for this robot" in rep.inputs.note
    assert "Trot diagonal pendulum: T_max n/a" in md


def test_point_foot_numbers_are_the_engines(go2_out):
    rep = go2_out[1].to_json()
    robot = get_robot("go2")
    p = robot_speed_parameters(robot)
    assert p.l == leg_length(robot, "FR")
    assert rep["robot"]["leg_length"] == p.l and rep["robot"]["swing_inertia"] == p.J
    assert rep["robot"]["torque_limit"] == p.U_limit
    assert p.U_limit == robot.torque_limits[robot.actuated_joints.index("FR_thigh_joint")]
    st = gait_stability(robot)
    pace = rep["stability"]["pace"]
    assert pace["b"] == st.pace.pendulum.b and pace["T_max_eq10"] == st.pace.T_max_eq10
    # Go2's saddle b/a lies below the assumed 10 deg: no exact T_max (eq. 9 violated)
    assert pace["saddle_deg"] < 10.0 and pace["T_max_exact"] is None
    assert "eq. 9" in pace["T_max_exact_reason"]
    # eq. 14 with the trot cap of point feet (the pace T_max)
    an = max_speed_analysis(p.U_limit, p.J, p.l, st.pace.T_max_eq10)
    ms = rep["max_speed"]
    assert ms["T_max_used"] == st.pace.T_max_eq10 and "point feet" in ms["T_max_source"]
    assert (ms["S_max"], ms["V_Gmax"], ms["type"]) == (an.S_max, an.V_Gmax, an.type)
    for g, v in ms["by_gait"].items():
        assert v == max(ms["numeric"][g]["speed"])
    # every grid period is within the cap, so every point is stable
    for g in ("trot", "pace"):
        assert all(all(row) for row in rep["energy"][g]["grid"]["stable"])


def test_comparison_table_of_collie2_and_the_robot(go2_out):
    out, rep = go2_out[0], go2_out[1].to_json()
    cmp_ = rep["comparison"]
    assert cmp_["robots"] == ["collie2", "go2"] and cmp_["quick"] is True
    assert [row["robot"] for row in cmp_["rows"]] == ["collie2", "go2"]
    robot = get_robot("go2")
    pend = pace_pendulum(robot, own_posture(robot).q, ("FR", "HR"))  # its SRDF standing
    go2 = cmp_["rows"][1]
    assert go2["pace_T_max_eq10"] == pend.t_max_eq10(PACE_XI1_LIMIT_PAPER)
    assert go2["trot_T_max"] is None  # point feet
    # in its SRDF standing posture Go2's saddle b/a is above 10 deg: the exact T_max exists
    assert go2["pace_T_max_exact"] == pend.t_max_exact(PACE_XI1_LIMIT_PAPER)
    assert cmp_["rows"][0]["trot_T_max"] > 0  # Collie-2 has soles
    assert cmp_["table"] == format_table(cmp_["rows"])
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "## Comparison across robots" in md and cmp_["table"] in md
    assert (out / "compare" / "results.json").is_file()


def test_no_comparison_on_request(solo12_out):
    out, rep = solo12_out[0], solo12_out[1].to_json()
    assert rep["comparison"]["rows"] == [] and rep["comparison"]["table"] is None
    assert "none" in rep["comparison"]["reason"]
    assert not (out / "compare").exists()


def test_grids_scale_with_the_leg_length():
    collie = ReportSettings.quick()
    assert abs(grid_scale("collie2") - 1.0) < 1e-9
    assert collie.periods == (0.5, 0.6, 0.7, 0.8) and collie.speeds == (0.06, 0.12, 0.18)
    assert (collie.stride_search_max, collie.stride_tol, collie.swing_height) == (0.6, 0.02, 0.03)
    assert ReportSettings.default() == ReportSettings()
    go2 = ReportSettings.quick(robot="go2")
    k = leg_length(get_robot("go2")) / L_REF
    assert grid_scale("go2") == pytest.approx(k, rel=1e-15)
    for got, base in zip(go2.periods, collie.periods, strict=True):
        assert got == pytest.approx(base * math.sqrt(k), rel=5e-4)
    for got, base in zip(go2.speeds, collie.speeds, strict=True):
        assert got == pytest.approx(base * math.sqrt(k), rel=5e-4)
    assert go2.stride_search_max == pytest.approx(0.6 * k, rel=5e-4)
    assert go2.swing_height == pytest.approx(0.03 * k, rel=5e-4)
    # explicit overrides are used as given
    assert ReportSettings.quick(robot="go2", periods=(0.7,)).periods == (0.7,)
    with pytest.raises(InvalidInput, match="scale"):
        scaled_settings(collie, 0.0)


def test_unknown_robots_are_refused_before_computing(tmp_path):
    with pytest.raises(UnknownRobot, match="nosuch"):
        ReportSettings.quick(robot="nosuch")
    with pytest.raises(UnknownRobot, match="nosuch"):
        build_report(tmp_path / "r", settings=small("go2"), compare="go2,nosuch", progress=False)
    assert not (tmp_path / "r").exists()

"""The reproduction report (--quick): report.json schema (docs/report-json.md), figures, numbers."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from planners.swing import max_speed_analysis
from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters
from quadruped_dyn.analysis.criteria.stability import pace_stability, trot_stability
from quadruped_dyn.analysis.report import CONCLUSIONS, ReportSettings, build_report
from quadruped_dyn.exceptions import InvalidInput, UnknownGait

NUMBER = (int, float)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("report")


@pytest.fixture(scope="module")
def report(out):
    return build_report(out, settings=ReportSettings.quick(), workers=2, progress=False)


@pytest.fixture(scope="module")
def robot():
    from quadruped_dyn.robot import Robot

    return Robot.collie2()


def test_report_json_has_every_design_key_with_its_type(out, report):
    on_disk = json.loads((out / "report.json").read_text())
    # the file holds the results; run facts (time taken, cache use, paths) stay out of it
    run_facts = {"runtime_s", "sweep"}
    assert {k: v for k, v in on_disk.items() if k not in run_facts} == {
        k: v for k, v in report.to_json().items() if k not in run_facts
    }
    assert on_disk["sweep"] == {"directory": "sweep", "points": report.sweep_points}
    assert "runtime_s" not in on_disk
    r = on_disk
    for key in ("leg_length", "swing_inertia", "torque_limit", "mass"):
        assert isinstance(r["robot"][key], NUMBER) and r["robot"][key] > 0
    pace = r["stability"]["pace"]
    for key in ("b", "xi_limit_deg", "T_max_eq10", "T_max_exact"):
        assert isinstance(pace[key], NUMBER) and pace[key] > 0
    assert pace["xi_limit_deg"] == pytest.approx(10.0, rel=1e-12)
    trot = r["stability"]["trot"]["T_max"]
    assert set(trot) >= {"0.0", "0.06"} and all(isinstance(v, NUMBER) for v in trot.values())
    ms = r["max_speed"]
    for key in ("S_max", "V_Gmax", "T_speed_opt"):
        assert isinstance(ms[key], NUMBER) and ms[key] > 0
    assert ms["type"] in ("a", "b")
    assert set(ms["by_gait"]) == {"trot", "pace", "crawl"}
    assert all(isinstance(v, NUMBER) for v in ms["by_gait"].values())
    for gait in ("trot", "pace", "crawl"):
        e = r["energy"][gait]
        assert set(e["coefficients"]) == {"C_sw", "C_up", "C_sp", "C_body"}
        assert all(isinstance(v, NUMBER) for v in e["coefficients"].values())
        assert e["T_opt"] and all(float(k) > 0 for k in e["T_opt"])
        assert all(v is None or isinstance(v, NUMBER) for v in e["T_opt"].values())
    assert all(isinstance(v, NUMBER) for v in r["energy"]["trot"]["T_opt"].values())


def test_five_conclusions_with_holds_and_evidence(report):
    cs = report.to_json()["conclusions"]
    assert [c["id"] for c in cs] == [1, 2, 3, 4, 5]
    for c in cs:
        assert c["statement"] == CONCLUSIONS[c["id"] - 1]
        assert isinstance(c["holds"], bool)
        assert isinstance(c["evidence"], str) and len(c["evidence"]) > 40


def test_every_failing_conclusion_carries_its_mechanism_and_conditions(out, report):
    """Issue bar: a conclusion that does not hold says why and when it would (report.json)."""
    data = json.loads((out / "report.json").read_text())
    sens, mode = data["sensitivity"], {c["id"]: c for c in data["conclusions_paper_assumptions"]}
    failing = [c for c in data["conclusions"] if not c["holds"]]
    assert failing  # (2) and (5) fail in the full model (the report's own finding)
    for c in failing:
        key = str(c["id"])
        assert c["mechanism"] and c["would_hold_if"], c["id"]
        if sens["holds_nominal"][c["id"] - 1] == c["holds"]:  # the reduced problem agrees
            assert sens["conditions"][key] in c["would_hold_if"]
        else:  # the full preset can disagree on (2): its flips are not presented as conditions
            assert sens["conditions"][key] not in c["would_hold_if"]
        if mode[c["id"]]["holds"]:  # the paper mode's attribution names the idealisation
            assert mode[c["id"]]["carried_by"] in c["mechanism"]
            assert "paper's idealisations" in c["would_hold_if"]
    for c in data["conclusions"]:
        if c["holds"]:
            assert "mechanism" not in c and "would_hold_if" not in c
    md = (out / "report.md").read_text()
    assert md.count("**Would hold if:**") == len(failing)


def test_sensitivity_covers_every_input_and_agrees_with_the_judge_at_nominal(out, report):
    """Each conclusion along each input; the reduced verdicts at nominal are the judge's."""
    sens = json.loads((out / "report.json").read_text())["sensitivity"]
    names = [s["input"]["name"] for s in sens["inputs"]]
    assert names == ["mass_scale", "stance_torque_scale", "xi_limit_deg", "mu", "sole_scale"]
    assert sens["holds_nominal"] == [c.holds for c in report.conclusions]
    for s in sens["inputs"]:
        lo, hi = s["input"]["range"]
        assert s["values"][0] == lo and s["values"][-1] == hi and s["input"]["source"]
        for c in "12345":
            assert len(s["holds"][c]) == len(s["values"])
            changes = sum(
                a != b for a, b in zip(s["holds"][c][:-1], s["holds"][c][1:], strict=True)
            )
            assert len(s["flips"][c]) == changes
            assert all(lo < f["value"] < hi for f in s["flips"][c])
    for check in sens["probes"]["nominal_check"]:  # the interpolated stride within the bracket
        lo, hi = check["bisection"]
        step = sens["probes"]["stride_step"]
        assert lo - step <= check["reduced_stride"] <= hi + 1e-12
    assert (out / "sensitivity" / "results.json").is_file()
    assert "## Sensitivity of the conclusions" in (out / "report.md").read_text()
    assert report.assumptions_influence["torque_limit"].startswith("sensitivity (")


def test_figures_are_non_empty_pngs(out, report):
    assert set(report.figures) >= {
        "energy",
        "max_speed",
        "pace_phase",
        "trot_T_max",
        "gait_selection",
        "sensitivity",
    }
    md = (out / "report.md").read_text()
    for name in report.figures.values():
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
        assert f"({name})" in md


def test_report_md_marks_the_inputs_and_holds_every_conclusion(out, report):
    md = (out / "report.md").read_text()
    assert md.count("**INPUT**") == 2
    assert "ξ1limit" in md and "T_max at S = 0" in md
    for c in report.conclusions:
        verdict = "holds" if c.holds else "does not hold"
        assert f"*{c.statement}* — **{verdict}**" in md


def test_numbers_are_the_engines(robot, report):
    report = report.to_json()
    p = robot_speed_parameters(robot)
    an = max_speed_analysis(p.U_limit, p.J, p.l, 0.8)
    ms = report["max_speed"]
    assert ms["S_max"] == an.S_max and ms["V_Gmax"] == an.V_Gmax and ms["type"] == an.type
    assert ms["T_speed_opt"] == an.T_speed_opt
    assert report["robot"]["swing_inertia"] == p.J and report["robot"]["leg_length"] == p.l
    assert report["robot"]["mass"] == robot.mass
    pace = pace_stability(robot)
    assert report["stability"]["pace"]["T_max_eq10"] == pace.T_max_eq10
    assert report["stability"]["pace"]["T_max_exact"] == pace.T_max_exact
    assert report["stability"]["pace"]["b"] == pace.pendulum.b
    trot = trot_stability(robot)
    assert report["stability"]["trot"]["T_max"]["0.06"] == trot.T_max(0.06)
    assert report["stability"]["trot"]["T_max"]["0.0"] == pytest.approx(0.8, rel=1e-12)
    for g, v in ms["by_gait"].items():
        assert v == max(ms["numeric"][g]["speed"])
    table = {row["quantity"]: row for row in report["paper_comparison"]}
    row = table["S_max [m] at T_max = 0.8 s (eq. 14)"]
    assert row["engine"] == an.S_max and row["rel_diff"] == pytest.approx((an.S_max - 0.3) / 0.3)


def test_collie2_keeps_the_paper_grid_and_adds_the_comparison(out, report):
    report = report.to_json()
    s = report["settings"]
    assert s["periods"] == [0.5, 0.6, 0.7, 0.8] and s["speeds"] == [0.06, 0.12, 0.18]
    assert (s["stride_search_max"], s["stride_tol"], s["swing_height"]) == (0.6, 0.02, 0.03)
    assert report["grid_scaling"]["ratio"] == pytest.approx(1.0, abs=1e-9)
    # Collie-2 has soles and its own inputs: nothing is null, nothing assumed
    assert "reason" not in report["stability"]["trot"]
    assert "T_max_exact_reason" not in report["stability"]["pace"]
    assert report["inputs"]["note"] == (
        "the paper's experimental values, inputs of the stability models"
    )
    assert report["max_speed"]["T_max_used"] == 0.8
    assert len(report["paper_comparison"]) == 11
    cmp_ = report["comparison"]
    assert cmp_["robots"] == ["collie2"] and [r["robot"] for r in cmp_["rows"]] == ["collie2"]
    assert cmp_["quick"] is True and cmp_["rows"][0]["trot_T_max"] > 0
    assert cmp_["table"] in (out / "report.md").read_text()
    # Collie-2's row is the sections' Collie-2: same posture, same limits, same bisection
    row = cmp_["rows"][0]
    assert row["pace_T_max_eq10"] == report["stability"]["pace"]["T_max_eq10"]
    assert row["T_max_eq14"] == report["max_speed"]["T_max_used"]
    assert row["V_Gmax"] == pytest.approx(report["max_speed"]["V_Gmax"], rel=1e-12)
    by_gait = report["max_speed"]["by_gait"]
    assert row["V_Gmax_full"] == max(by_gait["trot"], by_gait["pace"])
    assert row["borrowed"] == [] and row["not_applicable"] == {}
    assert row["trot_feasible"] == "4/4"  # at Fr = 0.01, inside Collie-2's V_Gmax


def test_energy_fit_reproduces_the_grid_within_its_r2(report):
    for e in report.to_json()["energy"].values():
        P = np.array(e["grid"]["P"], dtype=float)
        model = np.array(e["P_model"], dtype=float)
        ok = np.array(e["grid"]["feasible"]) & np.isfinite(P)
        assert ok.sum() == e["n_feasible"] == e["fit"]["n_points"]
        res = model[ok] - P[ok]
        r2 = 1 - np.sum(res**2) / np.sum((P[ok] - P[ok].mean()) ** 2)
        assert e["fit"]["r2"] == pytest.approx(r2, rel=1e-9)
        assert e["fit"]["rel_rms"] == pytest.approx(np.sqrt(np.mean((res / P[ok]) ** 2)), rel=1e-9)
        # P = E_e / (V_G T) at every feasible grid point
        V, T = np.meshgrid(e["grid"]["speeds"], e["grid"]["periods"])
        E_e = np.array(e["grid"]["E_e"], dtype=float)
        np.testing.assert_allclose(P[ok], E_e[ok] / (V[ok] * T[ok]), rtol=1e-12)


def test_gait_selection_picks_the_least_stable_feasible_P(report):
    r = report.to_json()
    for s, j in zip(r["gait_selection"], range(99), strict=False):
        cands = {}
        for g, e in r["energy"].items():
            P = np.array(e["grid"]["P"], dtype=float)[:, j]
            ok = np.array(e["grid"]["feasible"])[:, j] & np.array(e["grid"]["stable"])[:, j]
            ok &= np.isfinite(P)
            if ok.any():
                cands[g] = P[ok].min()
        assert s["gait"] == (min(cands, key=cands.get) if cands else None)


def test_simulation_of_the_key_walks_is_each_walks_verdict(out, report):
    """Every gait's max-speed and T_opt walk simulated; each verdict recomputed from figures."""
    from quadruped_dyn.analysis.report.simulation import CYCLES_QUICK, key_walks, verdict

    sim = report.to_json()["simulation"]
    l_ = report.robot.leg_length
    assert sim["cycles"] == CYCLES_QUICK
    keyed = [(w.gait, w.kind, w.period, w.stride) for w in key_walks(report)]
    assert [(w["gait"], w["kind"], w["period"], w["stride"]) for w in sim["walks"]] == keyed
    for w in sim["walks"]:
        assert isinstance(w["walks"], bool), w
        assert (w["walks"], tuple(w["failed"])) == verdict(w["figures"], l_)
        f = w["figures"]
        assert w["joule_ratio"] == pytest.approx(f["joule_sim"] / f["joule_plan"], rel=1e-12)
        assert f["fell"] or f["survived_cycles"] == sim["cycles"]
    md = (out / "report.md").read_text()
    assert "## Simulated proof of the key walks (MuJoCo)" in md
    assert (out / "simulation" / "results.json").is_file()


def test_report_json_is_bitwise_deterministic_across_worker_counts(out, report, tmp_path):
    """Same inputs, computed afresh in one process instead of two workers: the same bytes."""
    before = (out / "report.json").read_bytes()
    build_report(tmp_path, settings=ReportSettings.quick(), workers=1, progress=False)
    assert (tmp_path / "report.json").read_bytes() == before
    assert (tmp_path / "sweep" / "results.json").read_bytes() == (
        out / "sweep" / "results.json"
    ).read_bytes()


def test_rerun_resumes_from_the_cache(out, report):
    before = (out / "report.json").read_bytes()
    again = build_report(out, settings=ReportSettings.quick(), workers=2, progress=False)
    assert (out / "report.json").read_bytes() == before
    assert again.run.computed == 0
    assert again.run.cached == report.sweep_points
    for key in ("stability", "max_speed", "energy", "conclusions", "paper_comparison"):
        assert again.to_json()[key] == report.to_json()[key]


def test_each_step_from_the_file_gives_the_runs_output(out, report, robot, tmp_path):
    """judge, draw and write from report.json alone reproduce what the run wrote."""
    from quadruped_dyn.analysis.criteria.stability import gait_stability
    from quadruped_dyn.analysis.report import Report
    from quadruped_dyn.analysis.report.conclusions import explain_failures, judge
    from quadruped_dyn.analysis.report.figures import draw
    from quadruped_dyn.analysis.report.markdown import markdown

    on_disk = json.loads((out / "report.json").read_text())
    again = Report.from_json(on_disk)
    assert again.to_json() == on_disk == report.to_json()
    stab = gait_stability(robot)
    hip_pitch = tuple(joints[1] for joints in robot.leg_joints.values())
    judged = replace(again, conclusions=judge(again, stab, hip_pitch))
    assert explain_failures(judged) == report.conclusions
    # report.md differs in its run-time sentence only (run facts are not in report.json)
    md_run, md_file = (out / "report.md").read_text().splitlines(), markdown(again).splitlines()
    assert [i for i, (a, b) in enumerate(zip(md_run, md_file, strict=True)) if a != b] == [2]
    assert "run time not recorded" in md_file[2] and "computed in" in md_run[2]
    files, captions = draw(tmp_path, again, stab)
    assert captions == report.figure_captions
    for name in files.values():
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name


def test_settings_are_validated():
    with pytest.raises(UnknownGait):
        ReportSettings.quick(gaits=("gallop",))
    with pytest.raises(InvalidInput, match="periods"):
        ReportSettings.quick(periods=(0.5, -1.0))
    with pytest.raises(InvalidInput, match="xi_limit_deg"):
        ReportSettings.quick(xi_limit_deg=math.nan)


# ---- command line --------------------------------------------------------------------------------


def parser():
    from quadruped_dyn.cli.main import parser

    return parser()


def test_cli_report_and_sweep(out, report, tmp_path, capsys):
    args = parser().parse_args(
        ["report", "--quick", "--out", str(out), "--workers", "2", "--no-progress"]
    )
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "report.md" in text and "0 points computed" in text
    args = parser().parse_args(
        [
            "sweep",
            "--gaits",
            "trot",
            "--periods",
            "0.8",
            "--strides",
            "0.06",
            "--samples-per-cycle",
            "40",
            "--out",
            str(tmp_path),
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert args.func(args) == 0
    assert "1 points (1 computed, 0 cached)" in capsys.readouterr().out
    bad = parser().parse_args(
        [
            "sweep",
            "--gaits",
            "gallop",
            "--periods",
            "0.8",
            "--strides",
            "0.06",
            "--out",
            str(tmp_path),
        ]
    )
    with pytest.raises(UnknownGait, match="gallop"):
        bad.func(bad)
    with pytest.raises(SystemExit):
        parser().parse_args(["sweep", "--periods", "0.8,-1", "--strides", "0.1"])
    assert parser().parse_args(["report"]).compare is None
    args = parser().parse_args(["report", "--robot", "go2", "--compare", "all"])
    assert (args.robot, args.compare) == ("go2", "all")


def test_the_report_takes_a_gait_beyond_the_papers_three(tmp_path):
    """bound (docs/gaits.md) on a one-point grid: judged by its own stability criterion."""
    settings = ReportSettings.quick(gaits=("trot", "bound"), periods=(0.5,), speeds=(0.06,))
    rep = build_report(tmp_path, settings=settings, workers=1, progress=False, compare="none")
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert list(on_disk["energy"]) == ["trot", "bound"] == list(rep.energy)
    bound = rep.max_speed.numeric["bound"]
    # Collie-2's bound pitch pendulum allows T <= 0.47 s (eq. 10 in pitch): T = 0.5 s is unstable
    assert bound.limited_by == ("unstable",) and on_disk["max_speed"]["by_gait"]["bound"] == 0.0
    assert "| bound |" in (tmp_path / "report.md").read_text()

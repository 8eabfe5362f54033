"""The report's steps alone, without a sweep: the typed model, judge, draw and write.

Inputs are the golden ``report --quick`` file (tests/golden/report_quick.json) read back with
``Report.from_json``, and small hand-made grids; the stability models are the robot's own. Each
step must give from the file what it gave in the run that wrote the file.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadruped_dyn.analysis.criteria.energy_fit import EnergyFit
from quadruped_dyn.analysis.criteria.stability import gait_stability
from quadruped_dyn.analysis.report import CONCLUSIONS, Report, ReportSettings
from quadruped_dyn.analysis.report._format import fmt, json_safe, speed_key
from quadruped_dyn.analysis.report.compute import gait_energy, trot_result
from quadruped_dyn.analysis.report.conclusions import explain_failures, judge
from quadruped_dyn.analysis.report.energy import EnergyGrid, GaitEnergy
from quadruped_dyn.analysis.report.figures import (
    ASSEMBLED,
    FIGURES,
    LATE,
    draw,
    draw_apart,
    merge_drawn,
)
from quadruped_dyn.analysis.report.markdown import markdown
from quadruped_dyn.analysis.report.stability import TrotResult
from quadruped_dyn.exceptions import InvalidInput, UnknownGait
from quadruped_dyn.registry import get_robot

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"


@pytest.fixture(scope="module")
def golden() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def collie2():
    return get_robot("collie2")


def test_from_json_to_json_gives_the_file_back_byte_for_byte(golden):
    rep = Report.from_json(golden)
    assert rep.to_json() == golden
    text = json.dumps(rep.to_json(), indent=2, sort_keys=False, allow_nan=False) + "\n"
    assert text == GOLDEN.read_text(encoding="utf-8")
    assert rep.run is None  # run facts are never in the file


def test_typed_values_are_the_files(golden):
    rep = Report.from_json(golden)
    assert rep.robot.swing_inertia == golden["robot"]["swing_inertia"]
    assert rep.stability.trot.T_max_S6 == golden["stability"]["trot"]["T_max"]["0.06"]
    assert rep.max_speed.by_gait == golden["max_speed"]["by_gait"]
    for g, num in rep.max_speed.numeric.items():
        assert num.V_Gmax == golden["max_speed"]["numeric"][g]["V_Gmax"] == max(num.speed)
        assert num.T_at_V_Gmax == golden["max_speed"]["numeric"][g]["T_at_V_Gmax"]
    crawl = rep.energy["crawl"]
    assert crawl.grid.P.shape == (4, 3) and crawl.grid.feasible.dtype == bool
    # null in the file: no minimum of the fitted P in T; with C_sp = 0 it reads back as inf,
    # what t_opt_model gives (P falls for ever with T), elsewhere as NaN
    assert crawl.fit is not None and crawl.fit.C_sp == 0.0
    assert crawl.T_opt == (math.inf,) * 3 and crawl.T_opt_reason
    trot = rep.energy["trot"]
    assert [speed_key(V) for V in trot.grid.speeds] == list(golden["energy"]["trot"]["T_opt"])
    assert trot.n_feasible == golden["energy"]["trot"]["n_feasible"] == trot.fit.n_points
    rows = {r.quantity: r for r in rep.paper_comparison}
    assert rows["T_opt trot [s] (median over speeds, model)"].engine == np.median(trot.T_opt)
    assert rows["type (sec. 5)"].rel_diff == 0.0 and rows["type (sec. 5)"].engine == "a"


def test_judge_gives_the_files_conclusions(golden, collie2):
    rep = Report.from_json(golden)
    hip_pitch = tuple(joints[1] for joints in collie2.leg_joints.values())
    got = judge(replace(rep, conclusions=()), gait_stability(collie2), hip_pitch)
    got = explain_failures(replace(rep, conclusions=got))  # the judge, then the explanations
    assert [c.to_json() for c in got] == golden["conclusions"]
    assert [c.statement for c in got] == list(CONCLUSIONS)


def test_markdown_from_the_file_marks_inputs_and_every_conclusion(golden):
    md = markdown(Report.from_json(golden))
    assert md.count("**INPUT**") == 2 and "run time not recorded" in md
    for c in golden["conclusions"]:
        verdict = "holds" if c["holds"] else "does not hold"
        assert f"*{c['statement']}* — **{verdict}**" in md
    for name in FIGURES.values():
        assert f"({name})" in md
    assert golden["comparison"]["table"] in md
    # a NaN or infinite value is a dash, as report.json's null
    assert "| crawl | 0.06 | — |" in md


def test_draw_from_the_file_writes_every_figure(golden, collie2, tmp_path):
    files, captions = draw(tmp_path, Report.from_json(golden), gait_stability(collie2))
    assert files == FIGURES == golden["figures"]
    assert captions == golden["figure_captions"]
    for name in files.values():
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_draw_writes_the_same_bytes_again(golden, collie2, tmp_path):
    """The same results give the same files, byte for byte (no metadata, no layout engine)."""
    report, stab = Report.from_json(golden), gait_stability(collie2)
    first, second = tmp_path / "first", tmp_path / "second"
    first.mkdir()
    second.mkdir()
    want = draw(first, report, stab)
    assert draw(second, report, stab) == want
    for name in want[0].values():
        assert (second / name).read_bytes() == (first / name).read_bytes(), name
    assert sorted(p.name for p in second.iterdir()) == sorted(want[0].values())  # no temp files


def test_figures_drawn_apart_in_a_worker_are_the_same(golden, collie2, tmp_path):
    """The report draws the assembled report's figures in a worker while its later sweeps run
    and the sensitivity's in a worker when its step ends (draw_apart, the stability models
    rebuilt there): the same files, bytes, captions and order as one serial draw; ASSEMBLED and
    LATE are every figure."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    report, stab = Report.from_json(golden), gait_stability(collie2)
    whole, apart = tmp_path / "whole", tmp_path / "apart"
    whole.mkdir()
    apart.mkdir()
    want = draw(whole, report, stab)
    assert sorted((*ASSEMBLED, *LATE)) == sorted(FIGURES)
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        late = pool.submit(draw_apart, apart, report, LATE).result()
        early = pool.submit(draw_apart, apart, report, ASSEMBLED).result()
    got = merge_drawn(late, early)
    assert got == want and list(got[0]) == list(want[0]) and list(got[1]) == list(want[1])
    assert set(early[0]) == set(ASSEMBLED) and set(late[0]) == {"sensitivity"}
    for name in want[0].values():
        assert (apart / name).read_bytes() == (whole / name).read_bytes(), name


def test_report_figures_fixed_layouts_hold_every_label(golden, collie2, solo12):
    """The report's own figures (fixed layouts, no tight_layout): every label inside the figure
    and clear of the other panels, with a robot on soles (Collie-2: the trot's pendulum curve)
    and on point feet (Solo-12: the trot capped by the pace's T_max)."""
    from test_plots import assert_layout_fits

    from quadruped_dyn.analysis.report import figures
    from quadruped_dyn.analysis.report.sensitivity import plot_sensitivity

    report = Report.from_json(golden)
    assert report.sensitivity is not None
    assert_layout_fits(plot_sensitivity(report.sensitivity))
    assert_layout_fits(figures._energy(report))
    assert_layout_fits(figures._gait_selection(report))
    for robot in (collie2, solo12):
        stab = gait_stability(robot)
        assert (stab.trot is None) == (robot is solo12)
        for paint in (figures._max_speed, figures._pace_phase, figures._trot_T_max):
            assert_layout_fits(paint(report, stab))


def test_from_json_refuses_a_broken_file(golden):
    broken = {k: v for k, v in golden.items() if k != "max_speed"}
    with pytest.raises(InvalidInput, match="report.json.*max_speed"):
        Report.from_json(broken)
    with pytest.raises(InvalidInput, match="settings"):
        ReportSettings.from_json({"robot": "collie2"})
    with pytest.raises(UnknownGait, match="gallop"):
        ReportSettings.from_json({**golden["settings"], "gaits": ["gallop"]})


def test_settings_round_trip():
    s = ReportSettings.quick()
    assert ReportSettings.from_json(s.to_json()) == s
    assert s.to_json()["periods"] == [0.5, 0.6, 0.7, 0.8]


def grid(n_feasible: int) -> EnergyGrid:
    """A 3 x 3 grid whose P is eq. 23 with known coefficients, ``n_feasible`` points feasible."""
    fit = EnergyFit(50.0, 0.2, 400.0, 60.0, 1.0, 0.0, 0.0, 9, ())
    periods, speeds = np.array([0.5, 0.7, 0.9]), np.array([0.05, 0.1, 0.2])
    TT, VV = np.meshgrid(periods, speeds, indexing="ij")
    P = fit.predict(VV, TT).reshape(TT.shape)
    feasible = np.zeros(P.shape, bool)
    feasible.flat[:n_feasible] = True
    P = np.where(feasible, P, np.nan)
    E_e = P * VV * TT
    return EnergyGrid(periods, speeds, P, E_e, 0.01 * E_e, feasible, np.ones(P.shape, bool))


def test_gait_energy_recovers_the_coefficients_and_round_trips():
    e = gait_energy(grid(9), 0.5)
    # P is eq. 23 exactly: the fit recovers its coefficients (NNLS on a 9 x 4 full-rank system)
    np.testing.assert_allclose(
        [e.fit.C_sw, e.fit.C_up, e.fit.C_sp, e.fit.C_body], [50.0, 0.2, 400.0, 60.0], rtol=1e-9
    )
    # dP/dT = 0 of eq. 23: C_sp x^3 - C_sw x - 2 C_up / V^2 = 0, x = T^2
    for V, T in zip(e.grid.speeds, e.T_opt, strict=True):
        x = T**2
        assert 400.0 * x**3 - 50.0 * x - 2 * 0.2 / V**2 == pytest.approx(0.0, abs=1e-9)
    d = e.to_json()
    assert list(d)[-2:] == ["T_opt", "P_model"] and "coefficients_reason" not in d
    assert GaitEnergy.from_json(json.loads(json.dumps(d))).to_json() == d


def test_gait_energy_without_a_fit_says_why():
    e = gait_energy(grid(3), 0.75)
    assert e.fit is None and e.constancy is None and e.P_model is None
    d = e.to_json()
    assert "3 feasible grid points" in d["coefficients_reason"]
    assert d["coefficients"] == dict.fromkeys(("C_sw", "C_up", "C_sp", "C_body"))
    assert d["fit"] == {"r2": None, "rel_rms": None, "n_points": 3}
    assert list(d["T_opt"].values()) == [None, None, None]
    assert GaitEnergy.from_json(json.loads(json.dumps(d))).to_json() == d


def test_point_foot_trot_is_null_with_its_reason_and_round_trips():
    go2 = get_robot("go2")
    stab = gait_stability(go2)
    t = trot_result(stab, ReportSettings.quick(robot="go2"))
    assert not t.defined and "point feet" in t.reason
    d = t.to_json()
    assert d["T_max"] == {"0.0": None, "0.06": None} and d["curve"] is None
    assert d["stability_cap"] == {"rule": stab.trot_rule, "T_max": stab.pace.T_max}
    assert TrotResult.from_json(d).to_json() == d


def test_json_safe_and_fmt():
    raw = {"a": (np.float64(1.5), math.nan, -math.inf), 2: np.bool_(True), "b": [np.int64(3)]}
    safe = json_safe(raw)
    assert safe == {"a": [1.5, None, None], "2": True, "b": [3]}
    assert type(safe["a"][0]) is float and type(safe["2"]) is bool and type(safe["b"][0]) is int
    assert json_safe(safe) == safe
    assert [fmt(x) for x in (None, "a", math.nan, math.inf, 0.123456)] == [
        "—",
        "a",
        "—",
        "∞",
        "0.1235",
    ]

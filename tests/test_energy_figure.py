"""P against T at fixed speed: eq. 23 fitted as the report does, T_opt at the model's minimum."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from test_plots import assert_layout_fits

from quadruped_dyn.analysis.energy_figure import (
    EnergyGrid,
    energy_period_figure,
    plot_energy_vs_period,
)
from quadruped_dyn.exceptions import InvalidInput

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"
TRUE = {"C_sw": 0.5, "C_up": 0.02, "C_sp": 2.0, "C_body": 1.0}


def model(V, T):
    """Eq. 23 written out, independently of energy_fit."""
    c = TRUE
    return c["C_sw"] * V / T**2 + c["C_up"] / (V * T**4) + c["C_sp"] * T**2 * V + c["C_body"] / V


def lines_by_gid(fig) -> dict:
    return {ln.get_gid(): ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid()}


@pytest.fixture
def synthetic() -> EnergyGrid:
    periods = np.linspace(0.3, 1.2, 10)
    speeds = np.array([0.1, 0.2, 0.3])
    TT, VV = np.meshgrid(periods, speeds, indexing="ij")
    P = model(VV, TT)
    feasible = np.ones(P.shape, bool)
    feasible[-1, 2] = feasible[0, 0] = False  # two infeasible walks: no P
    P[~feasible] = np.nan
    return EnergyGrid("trot", periods, speeds, P, feasible, stable=TT <= 1.0)


def test_fit_curve_and_t_opt_on_an_exact_model(synthetic):
    fit = synthetic.fit()
    for name, value in TRUE.items():  # exact data, full-rank: the least squares recover it
        assert fit.coefficients[name] == pytest.approx(value, rel=1e-9)
    fig, caption = energy_period_figure([synthetic], paper_T_opt={"trot": 0.8})
    lines = lines_by_gid(fig)
    ok = synthetic.usable
    for j, V in enumerate(synthetic.speeds):
        pts = lines[f"P:trot:{V:g}"]
        np.testing.assert_array_equal(pts.get_xdata(), synthetic.periods[ok[:, j]])
        np.testing.assert_array_equal(pts.get_ydata(), synthetic.P[ok[:, j], j])
        curve = lines[f"fit:trot:{V:g}"]
        x, y = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
        np.testing.assert_allclose(y, model(V, x), rtol=1e-9)
        # T_opt: the minimum of eq. 23 found by a bounded scalar search, not by the cubic
        best = minimize_scalar(
            lambda T, V=V: model(V, T),
            bounds=(0.05, 5.0),
            method="bounded",
            options={"xatol": 1e-10},
        )
        star = lines[f"T_opt:trot:{V:g}"]
        (t_opt,), (p_opt,) = star.get_xdata(), star.get_ydata()
        assert t_opt == pytest.approx(best.x, rel=1e-7)  # the search's own tolerance
        assert p_opt == pytest.approx(model(V, t_opt), rel=1e-9)
        assert x[0] <= t_opt <= x[-1]  # the curve is drawn through its minimum
    assert lines["paper_T_opt:trot"].get_xdata() == [0.8, 0.8]
    assert "T_opt = 0.8 s for trot" in caption and "P = E_e/(V_G T) [J/m]" in caption
    assert fig.axes[0].get_xlabel() == "period T [s]"
    assert fig.axes[0].get_ylabel() == "P [J/m] (eq. 22)"


def test_the_report_grid_gives_the_reports_fit_and_t_opt():
    """report.json's energy grid, redrawn: the same coefficients and T_opt as the report's."""
    rep = json.loads(GOLDEN.read_text())
    grids = [EnergyGrid.from_report(g, e) for g, e in rep["energy"].items()]
    fig, caption = energy_period_figure(grids, paper_T_opt={"trot": 0.8})
    assert_layout_fits(fig)  # the fixed layout holds the three panels' log-axis labels
    lines = lines_by_gid(fig)
    for grid in grids:
        e = rep["energy"][grid.gait]
        fit = grid.fit()
        for name, value in e["coefficients"].items():
            # the report's fit on the same numbers (JSON floats round-trip exactly): the margin
            # only admits another BLAS's last bits, as tests/test_golden.py does
            assert fit.coefficients[name] == pytest.approx(value, rel=1e-9, abs=1e-12)
        for V, T in e["T_opt"].items():
            star = lines.get(f"T_opt:{grid.gait}:{float(V):g}")
            if T is None:
                assert star is None
            else:
                assert star.get_xdata()[0] == pytest.approx(T, rel=1e-9)
    assert "paper_T_opt:pace" not in lines
    assert "crawl at 0.06 m/s" in caption  # crawl's fit has C_sp = 0: P falls for ever with T


def test_plot_writes_a_png(synthetic, tmp_path):
    out = plot_energy_vs_period([synthetic], tmp_path / "e.png", paper_T_opt={"trot": 0.8})
    data = out.path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and 10_000 < len(data) < 2_000_000
    assert out.caption


def test_bad_inputs(synthetic, tmp_path):
    p, v = synthetic.periods, synthetic.speeds
    good = np.ones((p.size, v.size), bool)
    with pytest.raises(InvalidInput, match="expected"):
        EnergyGrid("trot", p, v, np.ones((2, 2)), good)
    with pytest.raises(InvalidInput, match="periods"):
        EnergyGrid("trot", -p, v, np.ones(good.shape), good)
    with pytest.raises(InvalidInput, match="increasing"):
        EnergyGrid("trot", p[::-1], v, np.ones(good.shape), good)
    with pytest.raises(InvalidInput, match="bool"):
        EnergyGrid("trot", p, v, np.ones(good.shape), good.astype(int))
    with pytest.raises(InvalidInput, match="> 0"):
        EnergyGrid("trot", p, v, -np.ones(good.shape), good)
    with pytest.raises(InvalidInput, match="grid"):
        EnergyGrid.from_report("trot", {"T_opt": {}})
    with pytest.raises(InvalidInput, match="EnergyGrid"):
        energy_period_figure([])
    with pytest.raises(InvalidInput, match="twice"):
        energy_period_figure([synthetic, synthetic])
    with pytest.raises(InvalidInput, match="paper_T_opt"):
        energy_period_figure([synthetic], paper_T_opt={"pace": 0.8})
    with pytest.raises(InvalidInput, match="paper_T_opt"):
        energy_period_figure([synthetic], paper_T_opt={"trot": math.nan})
    with pytest.raises(InvalidInput, match=r"\.png"):
        plot_energy_vs_period([synthetic], tmp_path / "e.svg")
    with pytest.raises(InvalidInput, match="does not exist"):
        plot_energy_vs_period([synthetic], tmp_path / "no" / "e.png")
    few = EnergyGrid("pace", p[:2], v[:1], np.ones((2, 1)), np.ones((2, 1), bool))
    assert few.fit() is None  # < 4 points: drawn without a curve, said in the title
    fig, _ = energy_period_figure([few])
    assert "no fit" in fig.axes[0].get_title()

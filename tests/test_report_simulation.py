"""The report's simulated proof of the key walks (quadruped_dyn.analysis.report.simulation).

Verdicts come from real MuJoCo runs of small walks (40 samples per cycle, 2 cycles): a trot well
inside Collie-2's limits must walk, a pace at twice its stable period (beyond the roll
pendulum's T_max, sec. 4) must fall and be reported as not walking. The figures are checked
against independent computations: the plan's Joule loss against eq. (21) of
:func:`quadruped_dyn.energy.cycle_energy`, the planned progress against the gait's speed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from quadruped_dyn.analysis.report import Report
from quadruped_dyn.analysis.report.simulation import (
    JOULE_RATIO_MAX,
    SimulatedWalk,
    Simulation,
    key_walks,
    simulate_point,
    thresholds,
    timestep,
    verdict,
)
from quadruped_dyn.analysis.sweep import evaluate_walk, point_robot, walk_params

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"
L = 0.3  # Collie-2's leg length [m]


def _point(gait: str, T: float, S: float, cycles: int = 2) -> dict:
    p = walk_params(
        robot="collie2",
        gait=gait,
        period=T,
        stride=S,
        samples_per_cycle=40,
        cycles=1,
        mu=0.6,
        objective="joule",
        swing_height=0.03,
    )
    p.update(
        task="simulate",
        sim_cycles=cycles,
        timestep=timestep(T, 40),
        height_error=thresholds(L)["height_error_max"],
    )
    return p


def test_a_trot_inside_the_limits_walks_and_its_figures_are_consistent():
    from planners.gaits import make_gait, walking_speed
    from quadruped_dyn.energy import cycle_energy

    p = _point("trot", 0.6, 0.06)
    r = simulate_point(p)
    ok, failed = verdict(r, L)
    assert ok and failed == ()
    assert not r["fell"] and r["survived_cycles"] == 2
    walk = {k: v for k, v in p.items() if k not in ("sim_cycles", "timestep", "height_error")}
    res = evaluate_walk({**walk, "task": "walk"})
    E_e = cycle_energy(point_robot(walk), res.trajectory).E_e
    assert r["joule_plan"] == pytest.approx(E_e, rel=1e-9)
    V = float(walking_speed(0.06, 0.6, make_gait("trot").duty_factor))
    # the plan's base advances at V; over 2 periods less the last sample spacing at most
    assert 2 * 0.6 * V * (1 - 1 / 40) - 1e-9 <= r["planned_progress"] <= 2 * 0.6 * V + 1e-9


def test_a_pace_beyond_its_stable_period_falls_and_is_reported_as_not_walking():
    r = simulate_point(_point("pace", 2.0, 0.0))
    ok, failed = verdict(r, L)
    assert r["fell"] and r["survived_cycles"] < 2 and r["fall_reason"]
    assert not ok and failed[0].startswith("fell (")


def test_an_infeasible_walk_is_not_simulated():
    r = simulate_point(_point("crawl", 0.5, 0.15))
    assert set(r) == {"error"} and "infeasible" in r["error"]


def _figures(**over) -> dict:
    base = {
        "fell": False,
        "fall_reason": "",
        "progress": 0.3,
        "planned_progress": 0.3,
        "drift_position_max": 0.01,
        "slip_max": 0.001,
        "joule_sim": 10.0,
        "joule_plan": 10.0,
    }
    return base | over


@pytest.mark.parametrize(
    ("over", "word"),
    [
        ({"fell": True, "fall_reason": "base tilted"}, "fell"),
        ({"progress": 0.149}, "progress"),
        ({"drift_position_max": 0.25 * L + 1e-6}, "base drift"),
        ({"slip_max": 0.05 * L + 1e-6}, "foot slip"),
        ({"joule_sim": 10.0 * JOULE_RATIO_MAX * 1.001}, "Joule ratio"),
        ({"joule_sim": 10.0 / JOULE_RATIO_MAX / 1.001}, "Joule ratio"),
        ({"joule_plan": 0.0}, "Joule ratio"),
    ],
)
def test_each_threshold_fails_the_verdict_alone(over, word):
    assert verdict(_figures(), L) == (True, ())
    ok, failed = verdict(_figures(**over), L)
    assert not ok and len(failed) == 1 and failed[0].startswith(word)


def test_thresholds_at_their_bounds_pass():
    th = thresholds(L)
    f = _figures(
        progress=0.15, drift_position_max=th["drift_position_max"], slip_max=th["slip_max"]
    )
    assert verdict(f, L) == (True, ())


def test_timestep_divides_the_sample_spacing_and_is_at_most_half_a_millisecond():
    for T, n in ((0.5, 40), (0.7, 100), (0.3497, 24), (1.0, 7)):
        dt = timestep(T, n)
        k = (T / n) / dt
        assert dt <= 5e-4 * (1 + 1e-12) and abs(k - round(k)) < 1e-9


def test_key_walks_of_the_golden_report_are_its_fastest_and_least_p_walks():
    rep = Report.from_json(json.loads(GOLDEN.read_text(encoding="utf-8")))
    walks = key_walks(rep)
    assert [(w.gait, w.kind) for w in walks] == [
        (g, k) for g in rep.settings.gaits for k in ("max_speed", "t_opt")
    ]
    for w in walks:
        if w.kind == "max_speed":
            num = rep.max_speed.numeric[w.gait]
            rows = zip(num.speed, num.stride, num.P_at_max, strict=True)
            ok = [v for v, S, P in rows if S > 0 and math.isfinite(P)]
            assert w.speed == max(ok)
            i = num.periods.index(w.period)
            assert (w.stride, w.speed) == (num.stride[i], num.speed[i])
        else:
            best = [c for c in rep.gait_selection if w.gait in c.by_gait][-1]
            alpha = rep.energy[w.gait].duty_factor
            assert w.period == best.by_gait[w.gait].T and w.speed == best.speed
            assert w.stride == pytest.approx(best.speed * alpha * w.period, rel=1e-15)


def test_simulation_round_trips_through_json():
    sim = Simulation(
        2,
        thresholds(L),
        (
            SimulatedWalk("trot", "max_speed", 0.6, 0.08, 0.26, 0.024, True, (), {"a": 1}, 0.99),
            SimulatedWalk("pace", "t_opt", *(math.nan,) * 4, None, (), {}, math.nan, "none"),
        ),
        "how",
    )
    back = Simulation.from_json(json.loads(json.dumps(sim.to_json())))
    assert back.to_json() == sim.to_json()
    assert back.walks[0] == sim.walks[0] and back.walks[1].reason == "none"

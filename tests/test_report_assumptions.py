"""The report's assumptions ledger and the explanation of trot's T_opt, without a sweep.

Ledger: every entry's value is checked against the model the report runs on, computed
independently of the ledger's reading of the parameter file: masses and inertias from Pinocchio's
bodies (the primitives' inertias summed here with the parallel-axis theorem), lengths from the
joint placements, limits and motors from the Robot, grids from the settings, the hip height
from a planned walk. Every entry must be checked by one of these (no entry is skipped).

T_opt explanation: the terms of dP/dT against a central finite difference of the fitted P, and
each coefficient's required value against an independent minimisation of the fitted P with that
coefficient changed (scipy's bounded Brent), which must land on the target period.
"""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize_scalar

from planners.wholebody import WalkSpec, plan_walk
from quadruped_dyn.analysis.criteria.energy_fit import (
    DPDT_TERMS,
    EnergyFit,
    coefficient_for_t_opt,
    dpdt_terms,
    t_opt_model,
)
from quadruped_dyn.analysis.report import Report, ReportSettings
from quadruped_dyn.analysis.report.assumptions import (
    INFLUENCES,
    TERM_GROUPS,
    TOTAL_MASS,
    assumptions,
    collie2_param_entries,
)
from quadruped_dyn.analysis.report.markdown import markdown
from quadruped_dyn.analysis.report.model import Assumption
from quadruped_dyn.analysis.report.t_opt import explain_t_opt
from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.registry import get_robot

GOLDEN = Path(__file__).parent / "golden" / "report_quick.json"
LEG_BODY = {  # parameter-file link -> the leg joint whose Pinocchio body it is
    "hip_roll_link": "hip_roll",
    "thigh": "hip_pitch",
    "shank": "knee_pitch",
    "ankle_pitch_link": "ankle_pitch",
    "ankle_roll_link": "ankle_roll",  # the foot (fixed joint) merges into it
}


@pytest.fixture(scope="module")
def collie2():
    return get_robot("collie2")


@pytest.fixture(scope="module")
def ledger(collie2) -> dict[str, Assumption]:
    entries = assumptions(collie2, ReportSettings.quick())
    by_name = {a.name: a for a in entries}
    assert len(by_name) == len(entries)  # names are unique
    return by_name


# ---- the ledger against the model --------------------------------------------------------------


def _primitive(shape: str, m: float, a: dict) -> np.ndarray:
    """Inertia of a uniform primitive about its centre, link axes [kg m^2]."""
    if shape == "box":
        x, y, z = a["size"]
        return m / 12 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    if shape == "sphere":
        return 0.4 * m * a["radius"] ** 2 * np.eye(3)
    r, h = a["radius"], a["length"]
    along, across = 0.5 * m * r * r, m * (3 * r * r + h * h) / 12
    return np.diag([along if k == "xyz".index(a.get("axis", "z")) else across for k in range(3)])


def _body(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> pin.Inertia:
    """Spatial inertia of (mass, centre, inertia about the centre) parts, summed."""
    total = pin.Inertia.Zero()
    for m, c, inertia in parts:
        total += pin.Inertia(m, np.asarray(c, float), inertia)
    return total


def _part(table: dict, ledger: dict[str, Assumption], prefix: str, xyz=None, size=None):
    """(mass, centre, inertia) of a part, its numbers taken from the ledger entries."""
    vals = {
        k: ledger[f"{prefix}.{k}"].value
        for k in ("mass", "size", "radius", "length", "xyz")
        if f"{prefix}.{k}" in ledger
    }
    if size is not None:
        vals["size"] = size
    vals["axis"] = table.get("axis", "z")
    centre = xyz if xyz is not None else vals.get("xyz", table.get("xyz"))
    return vals["mass"], np.asarray(centre, float), _primitive(table["shape"], vals["mass"], vals)


def _assert_inertia(got: pin.Inertia, want: pin.Inertia) -> None:
    # 1e-12: the URDF writes 12 significant digits, the sums here are exact otherwise
    assert got.mass == pytest.approx(want.mass, rel=1e-12)
    np.testing.assert_allclose(got.lever, want.lever, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.inertia, want.inertia, rtol=1e-9, atol=1e-12)


def test_every_assumption_equals_the_models_value(collie2, ledger):
    from quadruped_dyn.data import collie2_params

    params, model, checked = collie2_params(), collie2.model, set()
    # total mass from Pinocchio, and the same as the robot's
    assert ledger[TOTAL_MASS].value == pytest.approx(pin.computeTotalMass(model), rel=1e-14)
    assert ledger[TOTAL_MASS].value == pytest.approx(collie2.mass, rel=1e-14)
    checked.add(TOTAL_MASS)

    # leg links: mass, centre and inertia of each Pinocchio body from the ledger's parts
    for link, joint in LEG_BODY.items():
        parts = []
        for table in params["links"][link]["parts"]:
            prefix = f"links.{link}.parts[{table['name']}]"
            parts.append(_part(table, ledger, prefix))
            checked |= {n for n in ledger if n.startswith(prefix + ".")}
        if link == "ankle_roll_link":  # the sole box on the foot frame, ankle_height below
            hx, hy, th = (ledger[f"sole.{k}"].value for k in ("hx", "hy", "thickness"))
            geo = params["geometry"]
            ankle = geo["leg_length"] - ledger["geometry.thigh_length"].value
            ankle -= ledger["geometry.shank_length"].value
            m = ledger["foot.mass"].value
            parts.append(
                (
                    m,
                    np.array([0, 0, th / 2 - ankle]),
                    _primitive("box", m, {"size": (2 * hx, 2 * hy, th)}),
                )
            )
            checked |= {"foot.mass", "sole.thickness"}
        want = _body(parts)
        for leg in ("FR", "HR", "FL", "HL"):
            _assert_inertia(model.inertias[model.getJointId(f"{leg}_{joint}")], want)

    # the body: frame box, and per leg the hip roll motor and its bracket (down to the box)
    body = params["body"]
    parts = []
    for table in body["parts"]:
        prefix = f"body.parts[{table['name']}]"
        parts.append(_part(table, ledger, prefix, xyz=table["xyz"]))  # xyz: sec. 2.1, centred
        checked |= {n for n in ledger if n.startswith(prefix + ".")}
    frame = next(t for t in body["parts"] if t["name"] == "frame")
    bottom = frame["xyz"][2] - ledger["body.parts[frame].size"].value[2] / 2
    hx, hy, hz = (ledger[f"geometry.hip_{k}"].value for k in "xyz")
    inward, width = (
        ledger["body.hip_roll_motor.inward"].value,
        ledger["body.hip_bracket.width"].value,
    )
    for fore in (1, -1):
        for side in (1, -1):
            c = np.array([fore * (hx - inward), side * hy, hz])
            parts.append(_part(body["hip_roll_motor"], ledger, "body.hip_roll_motor", xyz=c))
            h = bottom - hz
            parts.append(
                _part(
                    {"shape": "box"},
                    ledger,
                    "body.hip_bracket",
                    xyz=c + [0, 0, h / 2],
                    size=(width, width, h),
                )
            )
    checked |= {n for n in ledger if n.startswith(("body.hip_roll_motor.", "body.hip_bracket."))}
    _assert_inertia(model.inertias[model.getJointId("base")], _body(parts))

    # lengths from the joint placements
    for leg, (fore, side) in {"FR": (1, -1), "HR": (-1, -1), "FL": (1, 1), "HL": (-1, 1)}.items():
        hip = model.jointPlacements[model.getJointId(f"{leg}_hip_roll")].translation
        np.testing.assert_array_equal(hip, [fore * hx, side * hy, hz])
        knee = model.jointPlacements[model.getJointId(f"{leg}_knee_pitch")].translation
        ankle = model.jointPlacements[model.getJointId(f"{leg}_ankle_pitch")].translation
        assert knee[2] == -ledger["geometry.thigh_length"].value
        assert ankle[2] == -ledger["geometry.shank_length"].value
    checked |= {
        f"geometry.{k}" for k in ("hip_x", "hip_y", "hip_z", "thigh_length", "shank_length")
    }

    # joint limits, torque limits and motors from the Robot (every leg)
    for i, name in enumerate(collie2.actuated_joints):
        kind = name.split("_", 1)[1]
        jid = model.getJointId(name)
        iq, iv = model.joints[jid].idx_q, model.joints[jid].idx_v
        for key, got in (
            ("lower", model.lowerPositionLimit[iq]),
            ("upper", model.upperPositionLimit[iq]),
            ("effort", collie2.torque_limits[i]),
        ):
            if f"joints.{kind}.{key}" in ledger:  # the hip pitch effort is the paper's
                assert ledger[f"joints.{kind}.{key}"].value == got
                checked.add(f"joints.{kind}.{key}")
        motor = collie2.motors[i]
        for key in ("resistance", "torque_constant", "gear_ratio"):
            assert ledger[f"motors.{kind}.{key}"].value == getattr(motor, key)
            checked.add(f"motors.{kind}.{key}")
        rpm = ledger[f"motors.{kind}.no_load_speed_rpm"].value
        assert model.velocityLimit[iv] == pytest.approx(rpm * 2 * math.pi / 60 / motor.gear_ratio)
        checked.add(f"motors.{kind}.no_load_speed_rpm")
    assert (ledger["sole.hx"].value, ledger["sole.hy"].value) == collie2.sole
    checked |= {"sole.hx", "sole.hy"}

    # settings, and the walks' posture from a planned walk
    settings = ReportSettings.quick()
    for name in [n for n in ledger if n.startswith("settings.")]:
        got = getattr(settings, name.split(".", 1)[1])
        assert ledger[name].value == (tuple(got) if isinstance(got, tuple) else got)
        checked.add(name)
    plan = plan_walk(
        collie2, WalkSpec(gait="trot", period=0.6, stride=0.0, samples_per_cycle=8, cycles=1)
    )
    data = model.createData()
    pin.forwardKinematics(model, data, plan.q[0])
    hips = [data.oMi[model.getJointId(f"{leg}_hip_pitch")].translation[2] for leg in collie2.legs]
    assert ledger["posture.hip_height"].value == pytest.approx(float(np.mean(hips)), abs=1e-9)
    defaults = {f.name: f.default for f in fields(WalkSpec)}
    assert ledger["posture.support"].value == plan.spec.support == defaults["support"]
    assert ledger["posture.roll"].value == plan.spec.roll == defaults["roll"]
    checked |= {"posture.hip_height", "posture.support", "posture.roll"}

    assert set(ledger) == checked, sorted(set(ledger) - checked)


def test_the_ledger_is_the_parameter_files_non_paper_values_with_their_comments(ledger):
    entries = collie2_param_entries()
    for name, value, comment in entries:
        if comment.startswith(("assumed", "calibrated", "assumption")):
            a = ledger[name]
            assert a.value == (tuple(value) if isinstance(value, list) else value)
            assert comment in a.source
            assert a.kind == ("calibrated" if comment.startswith("calibrated") else "assumed")
        else:  # the paper's values (sec. 5: l, U_limit; sec. 2.1: the body origin)
            assert comment.startswith("sec."), comment
            assert name not in ledger
    names = [n for n, _, _ in entries]
    assert "geometry.leg_length" in names and "joints.hip_pitch.effort" in names
    for a in ledger.values():
        assert a.source.startswith(("assumed", "calibrated")), a
        assert set(a.conclusions) <= {1, 2, 3, 4, 5}
        assert a.conclusions == INFLUENCES[a.influence][0]
        assert INFLUENCES[a.influence][1].startswith(("qualitative:", "none:"))
        assert Assumption.from_json(json.loads(json.dumps(a.to_json()))) == a


def test_another_robots_ledger_is_the_registrys_overrides():
    solo = get_robot("solo12")
    settings = ReportSettings.quick(robot="solo12")
    ledger = {a.name: a for a in assumptions(solo, settings)}
    for i, joint in enumerate(solo.actuated_joints):
        assert ledger[f"torque_limits.{joint}"].value == solo.torque_limits[i]
        for key in ("resistance", "gear_ratio", "torque_constant"):
            assert ledger[f"motors.{joint}.{key}"].value == getattr(solo.motors[i], key)
    assert ledger["feet"].value == "point" and solo.sole is None
    assert ledger["settings.xi_limit_deg"].kind == "input"
    assert ledger["settings.periods"].value == settings.periods
    assert not any(n.startswith(("links.", "joints.", "robot.")) for n in ledger)


# ---- the T_opt explanation ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def trot_fit() -> EnergyFit:
    c = json.loads(GOLDEN.read_text())["energy"]["trot"]["coefficients"]
    return EnergyFit(**c, r2=1.0, rel_rms=0.0, max_rel_error=0.0, n_points=12, active_bounds=())


@pytest.mark.parametrize("V", [0.06, 0.12, 0.18])
def test_dpdt_terms_sum_to_the_derivative_of_the_fitted_P(trot_fit, V):
    for T in (0.5, 0.8):
        h = 1e-5
        fd = (trot_fit.predict(V, T + h)[0] - trot_fit.predict(V, T - h)[0]) / (2 * h)
        # central difference: truncation ~h^2 P''' ~ 1e-8 relative, rounding ~1e-11 / h
        assert sum(dpdt_terms(trot_fit, V, T).values()) == pytest.approx(fd, rel=1e-7)
    at_opt = dpdt_terms(trot_fit, V, t_opt_model(trot_fit, V))
    assert abs(sum(at_opt.values())) <= 1e-12 * sum(abs(x) for x in at_opt.values())


@pytest.mark.parametrize("V", [0.06, 0.12, 0.18])
@pytest.mark.parametrize("name", DPDT_TERMS)
def test_the_required_coefficient_makes_the_target_the_minimum(trot_fit, V, name):
    target = 0.8
    c = coefficient_for_t_opt(trot_fit, name, V, target)
    assert c > 0  # trot's values are all attainable
    changed = replace(trot_fit, **{name: c})
    res = minimize_scalar(
        lambda T: float(changed.predict(V, T)[0]),
        bounds=(0.2, 2.0),
        method="bounded",
        options={"xatol": 1e-10},
    )
    assert res.success and res.x == pytest.approx(target, abs=1e-6)
    assert t_opt_model(changed, V) == pytest.approx(target, rel=1e-12)


def test_required_coefficient_rejects_c_body(trot_fit):
    with pytest.raises(InvalidInput, match="C_body"):
        coefficient_for_t_opt(trot_fit, "C_body", 0.1, 0.8)
    with pytest.raises(InvalidInput, match="period"):
        dpdt_terms(trot_fit, 0.1, 0.0)


def test_the_files_explanation_is_recomputed_from_its_fit():
    golden = json.loads(GOLDEN.read_text())
    rep = Report.from_json(golden)
    ex = explain_t_opt("trot", rep.energy["trot"], 0.8, rep.t_opt_explanation.target_source)
    assert ex.to_json() == golden["t_opt_explanation"] == rep.t_opt_explanation.to_json()
    fit = rep.energy["trot"].fit
    assert ex.T_opt_high_speed == pytest.approx((fit.C_sw / fit.C_sp) ** 0.25, rel=1e-15)
    for row in ex.by_speed:
        assert row.T_opt < 0.8 and row.at_target.dP_dT > 0  # P rises with T at 0.8 s
        assert sum(abs(x) for x in row.at_T_opt.shares.values()) == pytest.approx(1.0)
    assert ex.decisive == "C_sp"  # the support term needs the least relative change
    text = markdown(rep)
    assert "## Assumptions" in text and "Why trot's T_opt" in text
    assert golden["assumptions_note"] in text
    assert "The assumptions that enter C_sp" in text
    for groups in TERM_GROUPS.values():
        assert set(groups) <= set(INFLUENCES)


def test_no_fit_gives_a_reason_not_numbers():
    rep = Report.from_json(json.loads(GOLDEN.read_text()))
    ex = explain_t_opt("crawl", rep.energy["crawl"], 0.8, "test")
    assert ex.by_speed == () and ex.decisive is None and "not explained" in (ex.reason or "")
    assert explain_t_opt("trot", None, 0.8, "test").reason == "not explained: trot was not computed"

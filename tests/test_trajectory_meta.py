"""The trajectory file contract, golden (docs/trajectory-file.md), and TrajectoryMeta's checks."""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planners.wholebody import WalkSpec, plan_and_solve
from quadruped_dyn import InvalidInput, Trajectory, TrajectoryMeta, get_robot
from quadruped_dyn.exceptions import UnknownMetaKey
from quadruped_dyn.robot import CONTACT_COMPONENTS, repository_root
from quadruped_dyn.trajectory import TRAJECTORY_KEYS
from quadruped_dyn.trajectory_meta import (
    MAX_META_DEPTH,
    OPTIONAL_META_KEYS,
    REQUIRED_META_KEYS,
    MujocoSimulationMeta,
    PinocchioReplayMeta,
    SampleViolation,
)

SPC = 8  # samples per cycle: a small walk, the contract does not depend on the count

#: The JSON type of every key a planned file holds (hip_height: null, the planner's default).
PLANNED_TYPES = {
    "urdf": str,
    "robot": str,
    "base": str,
    "contact_model": str,
    "legs": list,
    "foot_frames": list,
    "actuated_joints": list,
    "mu": float,
    "friction_facets": int,
    "sole": list,
    "coriolis": bool,
    "objective": str,
    "weights": list,
    "gait": str,
    "period": float,
    "stride": float,
    "duty_factor": float,
    "solver": str,
    "speed": float,
    "roll": str,
    "support": str,
    "samples_per_cycle": int,
    "cycles": int,
    "swing_height": float,
    "hip_height": type(None),
    "feasible": bool,
    "infeasible": list,
}


@pytest.fixture(scope="module")
def robot():
    return get_robot("collie2")


@pytest.fixture(scope="module")
def trot(robot):
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=SPC, cycles=1)
    res = plan_and_solve(robot, spec)
    assert res.summary.feasible
    return res.trajectory


def _old_dict_meta(robot, /, **changes):
    """A meta dict as the dict-based planner wrote it (every key, same literal structure)."""
    meta = {
        "urdf": "urdf/collie2.urdf",
        "robot": "collie2",
        "base": "paper",
        "contact_model": "paper",
        "legs": ["FR", "HR", "FL", "HL"],
        "foot_frames": ["FR_foot", "HR_foot", "FL_foot", "HL_foot"],
        "actuated_joints": list(robot.actuated_joints),
        "mu": 0.6,
        "friction_facets": 4,
        "sole": [0.02, 0.015],
        "coriolis": True,
        "objective": "joule",
        "weights": robot.joule_weights.tolist(),
        "gait": "trot",
        "period": 0.8,
        "stride": 0.1,
        "duty_factor": 0.5,
        "solver": "proxsuite",
        "speed": 0.25,
        "roll": "pendulum",
        "samples_per_cycle": SPC,
        "cycles": 1,
        "swing_height": 0.03,
        "hip_height": 0.25,
        "support": "constant",
        "feasible": False,
        "infeasible": [
            {"sample": 3, "condition": "cop_y", "leg": "FR", "joint": "", "value": 1.25},
            {
                "sample": 3,
                "condition": "torque_limit",
                "leg": "FR",
                "joint": "FR_ankle_roll",
                "value": 0.62,
            },
        ],
    }
    meta.update(changes)
    return {k: v for k, v in meta.items() if v is not _DROP}


_DROP = object()


def _write_old_file(path, traj, meta: dict) -> str:
    """Write a file exactly as the dict-based Trajectory.save did; return its meta text."""
    text = json.dumps(meta, sort_keys=True, allow_nan=True)
    arrays = {k: getattr(traj, k) for k in TRAJECTORY_KEYS[:-1]}
    np.savez(path, **arrays, meta=np.array(text))
    return text


def _meta_text(path) -> str:
    with np.load(path, allow_pickle=False) as npz:
        return str(npz["meta"])


# ------------------------------------------------------------------------------ golden contract
def test_planned_file_has_exactly_the_contract(robot, trot, tmp_path):
    path = trot.save(tmp_path / "trot.npz")
    N, k, L = SPC, robot.k, len(robot.legs)
    with np.load(path, allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(TRAJECTORY_KEYS)
        shapes = {key: (npz[key].shape, npz[key].dtype) for key in npz.files}
        text = str(npz["meta"])
    assert shapes == {
        "t": ((N,), np.float64),
        "q": ((N, robot.nq), np.float64),
        "v": ((N, robot.nv), np.float64),
        "a": ((N, robot.nv), np.float64),
        "u": ((N, k), np.float64),
        "wrench": ((N, L, 6), np.float64),
        "contact": ((N, L), np.bool_),
        "meta": ((), np.dtype(f"<U{len(text)}")),
    }
    assert (robot.nq, robot.nv, k, L) == (25, 25, 20, 4)  # the paper's n = 25 for Collie-2
    meta = json.loads(text)
    assert set(meta) == set(PLANNED_TYPES)
    assert set(REQUIRED_META_KEYS) <= set(meta) <= set(REQUIRED_META_KEYS + OPTIONAL_META_KEYS)
    for key, kind in PLANNED_TYPES.items():
        assert type(meta[key]) is kind, key
    assert meta["legs"] == list(robot.legs) and meta["foot_frames"] == list(robot.foot_frames)
    assert meta["actuated_joints"] == list(robot.actuated_joints)
    assert meta["weights"] == [1.0] * k and meta["sole"] == list(robot.sole)
    assert (meta["gait"], meta["period"], meta["stride"], meta["duty_factor"]) == (
        "trot",
        0.8,
        0.1,
        0.5,
    )
    assert meta["speed"] == pytest.approx(0.1 / (0.5 * 0.8), rel=1e-15)
    assert (meta["samples_per_cycle"], meta["cycles"], meta["feasible"]) == (SPC, 1, True)
    assert meta["infeasible"] == [] and meta["urdf"] == "urdf/collie2.urdf"
    assert text == json.dumps(meta, sort_keys=True)  # sorted keys, the file's own formatting


def test_save_load_save_is_byte_identical(trot, tmp_path):
    first = trot.save(tmp_path / "a.npz")
    back = Trajectory.load(first)
    assert back.meta == trot.meta
    second = back.save(tmp_path / "b.npz")
    assert _meta_text(second) == _meta_text(first)
    assert second.read_bytes() == first.read_bytes()


def test_planned_file_is_physically_consistent(robot, trot, tmp_path):
    """From the file alone: stance feet at rest in their constrained directions (1e-8), and
    M a + b = C u + Σ J_footᵀ w (eq. 2 with Pinocchio's RNEA) to the solver's tolerance."""
    tr = Trajectory.load(trot.save(tmp_path / "trot.npz"))
    model = robot.model
    data = model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    fids = [model.getFrameId(name) for name in tr.meta.foot_frames]
    rows = list(CONTACT_COMPONENTS[tr.meta.contact_model])
    v_idx = [model.joints[model.getJointId(j)].idx_v for j in tr.meta.actuated_joints]
    foot, eom = 0.0, 0.0
    for i in range(tr.n_samples):
        q, v, a = tr.q[i], tr.v[i], tr.a[i]
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        tau = np.zeros(model.nv)
        tau[v_idx] = tr.u[i]
        for j, fid in enumerate(fids):
            J = pin.computeFrameJacobian(model, data, q, fid, lwa)
            tau += J.T @ tr.wrench[i, j]
            if tr.contact[i, j]:
                vel = pin.getFrameVelocity(model, data, fid, lwa).vector[rows]
                acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector[rows]
                foot = max(foot, np.max(np.abs(vel)), np.max(np.abs(acc)))
        eom = max(eom, np.max(np.abs(pin.rnea(model, data, q, v, a) - tau)))
    assert foot < 1e-8
    # solver tolerance, as in tests/test_wholebody.py: ProxSuite meets the unit-scaled rows of
    # eq. (3) to 1e-10, ~1e-8 relative on the full equations (measured worst 3e-8 of m g)
    assert eom < 1e-7 * robot.mass * 9.81


def test_infeasible_samples_carry_nan_and_are_listed(robot, tmp_path):
    # the pace of sec. 3.2 without its roll motion: the two-leg phases cannot hold the body
    spec = WalkSpec(gait="pace", period=0.8, stride=0.1, samples_per_cycle=16, cycles=1)
    res = plan_and_solve(robot, replace(spec, roll="none"))
    tr = Trajectory.load(res.trajectory.save(tmp_path / "pace.npz"))
    assert tr.meta.feasible is False and tr.meta.infeasible
    bad = sorted({entry.sample for entry in tr.meta.infeasible})
    assert bad == list(np.flatnonzero(~tr.feasible))
    assert np.all(np.isnan(tr.u[bad])) and np.all(np.isnan(tr.wrench[bad]))
    assert np.all(np.isfinite(tr.u[tr.feasible])) and np.all(np.isfinite(tr.wrench[tr.feasible]))
    assert all(isinstance(e, SampleViolation) and e.value > 0 for e in tr.meta.infeasible)


def test_the_documented_numpy_reader_runs(trot, tmp_path, monkeypatch, capsys):
    """The page's "without this package" snippet, run as written on a planned file."""
    page = (repository_root() / "docs" / "trajectory-file.md").read_text(encoding="utf-8")
    snippet = re.search(r"without this package.*?```python\n(.*?)```", page, re.S).group(1)
    trot.save(tmp_path / "walk.npz")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(snippet, "docs/trajectory-file.md", "exec"), scope)
    assert capsys.readouterr().out == f"trot 0.8 s: {SPC} of {SPC} samples feasible\n"
    np.testing.assert_array_equal(scope["u_knee"], trot.u[:, 2])  # FR_knee_pitch, 3rd joint
    np.testing.assert_array_equal(scope["fz_FR"], trot.wrench[:, 0, 2])


# ------------------------------------------------------------------------------ older files
@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"hip_height": None},
        {"support": _DROP},  # files before the support modes
        {"operator_note": {"by": "hand", "values": [1, 2.5, None]}},  # a key we do not know
        {"simulation": {"engine": "pinocchio", "method": "rk4", "dt": 0.02}},
    ],
    ids=["all-keys", "hip-null", "no-support", "extra-key", "replay"],
)
def test_file_of_the_dict_based_code_loads_and_resaves_unchanged(robot, trot, tmp_path, changes):
    old = _old_dict_meta(robot, **changes)
    text = _write_old_file(tmp_path / "old.npz", trot, old)
    tr = Trajectory.load(tmp_path / "old.npz")
    m = tr.meta
    assert m.legs == ("FR", "HR", "FL", "HL") and m.actuated_joints == robot.actuated_joints
    assert (m.mu, m.friction_facets, m.sole, m.objective) == (0.6, 4, (0.02, 0.015), "joule")
    assert m.weights == tuple(robot.joule_weights.tolist())
    assert m.infeasible == (
        SampleViolation(3, "cop_y", "FR", 1.25),
        SampleViolation(3, "torque_limit", "FR", 0.62, joint="FR_ankle_roll"),
    )
    assert m.support == ("constant" if "support" in old else None)
    assert m.hip_height == old["hip_height"]
    assert m.extra == ({"operator_note": old["operator_note"]} if "operator_note" in old else {})
    if "simulation" in old:
        assert m.simulation == PinocchioReplayMeta(method="rk4", dt=0.02)
    assert m.to_json() == old
    tr.save(tmp_path / "new.npz")
    assert _meta_text(tmp_path / "new.npz") == text
    assert (tmp_path / "new.npz").read_bytes() == (tmp_path / "old.npz").read_bytes()


def test_mujoco_simulation_record_round_trips(robot):
    sim = {
        "engine": "mujoco",
        "mujoco_version": "3.2.0",
        "base": "free",
        "timestep": 0.0005,
        "mu": 0.8,
        "kp": [3.0] * robot.k,
        "kd": [0.1] * robot.k,
        "fell": True,
        "fall_reason": "base tilted 31.0 deg at t = 1.200 s",
    }
    old = _old_dict_meta(robot, simulation=sim)
    m = TrajectoryMeta.from_json(old)
    assert isinstance(m.simulation, MujocoSimulationMeta)
    assert m.simulation.fell and m.simulation.kp == (3.0,) * robot.k
    assert m.to_json() == old
    with pytest.raises(InvalidInput, match="'simulation.kp'.*20 gains"):
        TrajectoryMeta.from_json({**old, "simulation": {**sim, "kp": [3.0] * 19}})


# ------------------------------------------------------------------------------ the typed record
def test_numbers_are_normalised_and_optional_nulls_kept(robot):
    old = _old_dict_meta(robot, period=1, friction_facets=4.0, robot=None, speed=_DROP)
    m = TrajectoryMeta.from_json(old)
    assert type(m.period) is float and m.period == 1.0
    assert type(m.friction_facets) is int and m.friction_facets == 4
    assert m.robot is None and m.null_keys == {"robot"} and m.speed is None
    out = m.to_json()
    assert out["robot"] is None and "speed" not in out
    assert (out["period"], out["friction_facets"]) == (1.0, 4)
    # giving a value drops the null; the record stays frozen, comparable and hashable
    named = replace(m, robot="collie2", speed=0.3)
    assert named.null_keys == frozenset() and named.to_json()["robot"] == "collie2"
    assert hash(named) == hash(replace(m, robot="collie2", speed=0.3))
    assert named == replace(m, robot="collie2", speed=0.3) and named != m
    with pytest.raises(AttributeError):
        m.mu = 0.1  # type: ignore[misc]


def test_extra_keys_are_copied_not_shared(robot):
    note = {"list": [1, 2]}
    m = TrajectoryMeta.from_json({**_old_dict_meta(robot), "note": note})
    note["list"].append(3)
    assert m.extra == {"note": {"list": [1, 2]}}
    out = m.to_json()
    out["note"]["list"].append(4)
    assert m.extra == {"note": {"list": [1, 2]}}


def test_deprecated_key_access_still_answers(robot):
    """``meta["gait"]`` and ``meta.get`` of the dict meta, for callers not yet migrated."""
    m = TrajectoryMeta.from_json(_old_dict_meta(robot, robot=_DROP))
    with pytest.warns(DeprecationWarning, match="use the attribute"):
        assert m["gait"] == "trot"
    with pytest.warns(DeprecationWarning):
        assert m.get("robot", "collie2") == "collie2"  # absent: the default, as for a dict
    with pytest.warns(DeprecationWarning):
        assert m["infeasible"][1]["joint"] == "FR_ankle_roll"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        with pytest.raises(UnknownMetaKey, match="unknown meta key 'robot'; valid: actuated"):
            m["robot"]
    with pytest.raises(TypeError):
        iter(m)  # not a mapping: no iteration over keys


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"robot": ["collie2"]}, r"'robot'.*list.*non-empty string"),
        ({"legs": 4}, r"'legs'.*got 4 \(int\).*list of distinct"),
        ({"legs": ["FR", "FR", "FL", "HL"]}, r"'legs'.*distinct"),
        ({"foot_frames": ["FR_foot"]}, r"'foot_frames'.*expected 4 names"),
        ({"actuated_joints": "FR_hip_roll"}, r"'actuated_joints'.*list"),
        ({"mu": float("nan")}, r"'mu'.*finite number > 0"),
        ({"mu": float("inf")}, r"'mu'.*finite"),
        ({"mu": "0.6"}, r"'mu'.*str.*finite number"),
        ({"mu": True}, r"'mu'.*bool"),
        ({"mu": 0.0}, r"'mu'.*> 0"),
        ({"friction_facets": 4.5}, r"'friction_facets'.*integer >= 3"),
        ({"friction_facets": 2}, r"'friction_facets'.*integer >= 3"),
        ({"sole": [0.02]}, r"'sole'.*list of 2"),
        ({"sole": [0.02, -0.01]}, r"'sole\[1\]'.*> 0"),
        ({"coriolis": 1}, r"'coriolis'.*true or false"),
        ({"objective": "energy"}, r"'objective'.*valid: torque, joule"),
        ({"base": "floating"}, r"'base'.*valid: paper, free_flyer, fixed"),
        ({"contact_model": "soft"}, r"'contact_model'.*valid: point, paper, flat"),
        ({"weights": [1.0] * 19}, r"'weights'.*list of 20"),
        ({"weights": [-1.0] * 20}, r"'weights\[0\]'.*>= 0"),
        ({"gait": 3}, r"'gait'.*non-empty string"),
        ({"period": 0.0}, r"'period'.*> 0"),
        ({"stride": -0.1}, r"'stride'.*>= 0"),
        ({"duty_factor": 1.0}, r"'duty_factor'.*> 0 and < 1"),
        ({"samples_per_cycle": 0}, r"'samples_per_cycle'.*integer >= 1"),
        ({"hip_height": 0.0}, r"'hip_height'.*> 0"),
        ({"feasible": "yes"}, r"'feasible'.*true or false"),
        ({"feasible": True}, r"'feasible'.*2 violations are listed"),
        ({"infeasible": "none"}, r"'infeasible'.*list of objects"),
        ({"infeasible": [[3, "cop_y"]]}, r"'infeasible\[0\]'.*object with keys"),
        ({"infeasible": [{"sample": 3, "condition": "cop_y", "leg": "FR"}]}, r"missing value"),
        (
            {"infeasible": [{"sample": 3, "condition": "cop_y", "leg": "FR", "value": 1, "x": 0}]},
            r"unknown x; valid keys: sample, condition, leg, value, joint",
        ),
        (
            {"infeasible": [{"sample": -1, "condition": "cop_y", "leg": "FR", "value": 1.0}]},
            r"'infeasible\[0\].sample'.*integer >= 0",
        ),
        (
            {"infeasible": [{"sample": 1, "condition": "slip", "leg": "FR", "value": 1.0}]},
            r"'infeasible\[0\].condition'.*valid: unilateral, friction",
        ),
        (
            {"infeasible": [{"sample": 1, "condition": "friction", "leg": "XX", "value": 1.0}]},
            r"'infeasible\[0\].leg'.*valid: '', FR, HR, FL, HL",
        ),
        ({"simulation": {"engine": "bullet"}}, r"'simulation.engine'.*valid: pinocchio, mujoco"),
        ({"simulation": [1]}, r"'simulation'.*'engine' key"),
        ({"simulation": {"engine": "pinocchio", "method": "rk4"}}, r"missing dt"),
        (
            {"simulation": {"engine": "pinocchio", "method": "rk2", "dt": 0.01}},
            r"'simulation.method'.*valid: euler, rk4",
        ),
        ({"period": _DROP, "solver": _DROP}, r"missing required keys period, solver"),
        ({"deep": json.loads("[" * 40 + "]" * 40)}, rf"'deep'.*deeper than {MAX_META_DEPTH}"),
    ],
)
def test_bad_meta_is_refused_with_one_line_naming_the_key(robot, changes, match):
    with pytest.raises(InvalidInput, match=match) as info:
        TrajectoryMeta.from_json(_old_dict_meta(robot, **changes))
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("invalid meta")


def test_bad_meta_in_a_file_names_the_file_and_key(robot, trot, tmp_path):
    _write_old_file(tmp_path / "bad.npz", trot, _old_dict_meta(robot, legs=4))
    with pytest.raises(InvalidInput, match=r"bad.npz: got 4 \(int\)") as info:
        Trajectory.load(tmp_path / "bad.npz")
    assert "meta key 'legs'" in str(info.value)
    for text, match in (
        ("[" * 100_000 + "]" * 100_000, "nested too deeply|nested 100000 levels deep"),
        ("[1, 2]", "got list; expected a JSON object"),
        ("{nope", "not JSON"),
    ):
        arrays = {k: getattr(trot, k) for k in TRAJECTORY_KEYS[:-1]}
        np.savez(tmp_path / "bad.npz", **arrays, meta=np.array(text))
        with pytest.raises(InvalidInput, match=match):
            Trajectory.load(tmp_path / "bad.npz")


def test_meta_lengths_are_checked_against_the_arrays(robot, trot):
    with pytest.raises(InvalidInput, match=r"'legs'.*expected 3 names: contact has 3 columns"):
        Trajectory(
            **{**trot.__dict__, "contact": trot.contact[:, :3], "wrench": trot.wrench[:, :3]}
        )
    with pytest.raises(InvalidInput, match=r"'actuated_joints'.*expected 19 names: u has 19"):
        Trajectory(**{**trot.__dict__, "u": trot.u[:, :19]})
    with pytest.raises(InvalidInput, match="expected a TrajectoryMeta"):
        Trajectory(**{**trot.__dict__, "meta": trot.meta.to_json()})


def test_constructor_checks_like_from_json(trot):
    with pytest.raises(InvalidInput, match=r"'mu'.*finite number > 0"):
        replace(trot.meta, mu=float("nan"))
    with pytest.raises(InvalidInput, match=r"'infeasible\[0\]'.*SampleViolation"):
        replace(trot.meta, infeasible=({"sample": 0},))
    with pytest.raises(InvalidInput, match="null_keys"):
        replace(trot.meta, null_keys=frozenset({"mu"}))
    with pytest.raises(InvalidInput, match="extra"):
        replace(trot.meta, extra={"gait": "pace"})  # a known key cannot hide in extra
    with pytest.raises(InvalidInput, match=r"'note'.*JSON value"):
        replace(trot.meta, extra={"note": object()})

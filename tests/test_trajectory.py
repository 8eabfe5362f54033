"""Trajectory file contract (docs/trajectory-file.md): exact keys, no pickle, checked shapes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadruped_dyn import InvalidInput, Trajectory, TrajectoryMeta
from quadruped_dyn.trajectory_meta import SampleViolation


def _meta(k=20, L=4):
    legs = ("FR", "HR", "FL", "HL")[:L]
    return TrajectoryMeta(
        urdf="urdf/collie2.urdf",
        base="paper",
        contact_model="paper",
        legs=legs,
        foot_frames=tuple(f"{leg}_foot" for leg in legs),
        actuated_joints=tuple(f"j{i}" for i in range(k)),
        mu=0.6,
        friction_facets=4,
        sole=(0.02, 0.015),
        coriolis=True,
        objective="torque",
        weights=(1.0,) * k,
        gait="trot",
        period=0.8,
        stride=0.1,
        duty_factor=0.5,
        solver="proxsuite",
    )


def _traj(N=5, nq=25, nv=25, k=20, L=4):
    rng = np.random.default_rng(0)
    return Trajectory(
        t=np.arange(N) * 0.01,
        q=rng.normal(size=(N, nq)),
        v=rng.normal(size=(N, nv)),
        a=rng.normal(size=(N, nv)),
        u=rng.normal(size=(N, k)),
        wrench=rng.normal(size=(N, L, 6)),
        contact=rng.random((N, L)) > 0.5,
        meta=_meta(k, L),
    )


def test_roundtrip_exact(tmp_path):
    tr = _traj()
    back = Trajectory.load(tr.save(tmp_path / "a.npz"))
    for key in ("t", "q", "v", "a", "u", "wrench", "contact"):
        np.testing.assert_array_equal(getattr(back, key), getattr(tr, key))
        assert getattr(back, key).dtype == getattr(tr, key).dtype
    assert back.meta == tr.meta


def test_pickled_or_extra_arrays_are_refused(tmp_path):
    tr = _traj()
    arrays = {k: getattr(tr, k) for k in ("t", "q", "v", "a", "u", "wrench", "contact")}
    p = tmp_path / "evil.npz"
    np.savez(p, **arrays, meta=np.array([{"x": 1}], dtype=object))
    with pytest.raises(InvalidInput, match="pickle|0-d string"):
        Trajectory.load(p)
    p2 = tmp_path / "extra.npz"
    np.savez(p2, **arrays, meta=np.array("{}"), extra=np.zeros(3))
    with pytest.raises(InvalidInput, match="expected exactly"):
        Trajectory.load(p2)
    p3 = tmp_path / "notzip.npz"
    p3.write_bytes(b"hello")
    with pytest.raises(InvalidInput, match="not an .npz"):
        Trajectory.load(p3)
    with pytest.raises(InvalidInput, match="no such"):
        Trajectory.load(tmp_path / "none.npz")


def test_shapes_checked():
    tr = _traj()
    with pytest.raises(InvalidInput, match="wrench"):
        Trajectory(**{**tr.__dict__, "wrench": np.zeros((5, 4, 3))})
    with pytest.raises(InvalidInput, match="contact"):
        Trajectory(**{**tr.__dict__, "contact": np.zeros((5, 4))})
    with pytest.raises(InvalidInput, match="increasing"):
        Trajectory(**{**tr.__dict__, "t": np.zeros(5)})
    bad = tr.q.copy()
    bad[1, 1] = np.nan
    with pytest.raises(InvalidInput, match="finite"):
        Trajectory(**{**tr.__dict__, "q": bad})


def test_with_torques():
    tr = _traj()
    other = tr.with_torques(np.zeros_like(tr.u))
    assert np.all(other.u == 0.0) and other.q is tr.q and other.meta == tr.meta
    with pytest.raises(InvalidInput, match="shape"):
        tr.with_torques(np.zeros((2, 2)))


def test_labelled_views(tmp_path):
    tr = _traj()  # the typed meta always names the joints and legs (test_trajectory_meta)
    joints = [f"j{i}" for i in range(tr.u.shape[1])]
    back = Trajectory.load(tr.save(tmp_path / "t.npz"))
    for t in (tr, back):
        assert t.actuated_joints == tuple(joints) and t.legs == ("FR", "HR", "FL", "HL")
        by_joint = t.torques_by_joint()
        assert list(by_joint) == joints
        for i, name in enumerate(joints):
            np.testing.assert_array_equal(by_joint[name], tr.u[:, i])
        by_leg = t.wrench_by_leg()
        for j, leg in enumerate(t.legs):
            for c, comp in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
                np.testing.assert_array_equal(by_leg[leg][comp], tr.wrench[:, j, c])
    text = repr(tr)
    assert text.startswith(f"Trajectory(N={tr.n_samples} samples, t = 0 .. 0.04 s")
    assert "feasible, gait 'trot', worst violation: none)" in text
    u = tr.u.copy()
    u[2] = np.nan
    meta = dataclasses.replace(tr.meta, feasible=False, infeasible=(
        SampleViolation(sample=2, condition="friction", leg="FR", value=0.5),
        SampleViolation(sample=2, condition="torque_limit", leg="FR", value=0.1, joint="j1"),
    ))  # fmt: skip
    bad = dataclasses.replace(tr, u=u, meta=meta)
    assert f"{tr.n_samples - 1} feasible" in repr(bad)
    assert "worst violation: friction leg FR by 0.5 N at sample 2)" in repr(bad)

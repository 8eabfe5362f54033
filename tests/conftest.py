"""Shared fixtures: robots, seeded random states, and an independent KKT solve of eq. (2)."""

from __future__ import annotations

import math
import shutil
import sysconfig

import numpy as np
import pinocchio as pin
import pytest

from quadruped_dyn import Robot, get_robot
from quadruped_dyn.registry import ROBOTS
from quadruped_dyn.robot import repository_root


def paper_base() -> pin.JointModelComposite:
    """The paper's base (x, y, z, roll, pitch) built with Pinocchio directly.

    Independent of quadruped_dyn.robot, for tests that check the model itself.
    """
    root = pin.JointModelComposite()
    for joint in (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ()):
        root.addJoint(joint)
    root.addJoint(pin.JointModelRX())
    root.addJoint(pin.JointModelRY())
    return root


@pytest.fixture(scope="session")
def solo12() -> Robot:
    from quadruped_dyn.robots_erd import example_robot_data_dir

    path = example_robot_data_dir() / "robots" / "solo_description" / "robots" / "solo12.urdf"
    return Robot.from_urdf(
        path,
        legs={leg: f"{leg}_FOOT" for leg in ("FR", "HR", "FL", "HL")},
        base="free_flyer",
        contact_model="point",
    )


@pytest.fixture(scope="session")
def collie2() -> Robot:
    return get_robot("collie2", base="paper")


@pytest.fixture(scope="session")
def collie2_ff() -> Robot:
    return get_robot("collie2", base="free_flyer")


def random_state(robot: Robot, rng: np.random.Generator, *, spread: float = 0.6):
    """A random configuration near a bent-knee pose and a random velocity."""
    model = robot.model
    q = robot.neutral()
    lo = np.maximum(model.lowerPositionLimit, -spread)
    hi = np.minimum(model.upperPositionLimit, spread)
    idx = robot.actuated_q_idx
    q[idx] = rng.uniform(lo[idx], hi[idx])
    if robot.base == "free_flyer":
        q[:3] = rng.uniform(-0.2, 0.2, 3)
        quat = pin.Quaternion(pin.exp3(rng.uniform(-0.3, 0.3, 3)))
        q[3:7] = quat.coeffs()
    elif robot.base == "paper":
        q[:5] = rng.uniform(-0.2, 0.2, 5)
    v = rng.normal(scale=0.5, size=robot.nv)
    return q, v


def kkt_solve(terms, u):
    """Independent solve of eq. (2) with E ẍ + h = 0: the full KKT system, dense LU."""
    n, m = terms.n, terms.m
    K = np.block([[terms.A, -terms.E.T], [terms.E, np.zeros((m, m))]])
    rhs = np.concatenate([terms.C @ u + terms.g, -terms.h])
    sol = np.linalg.solve(K, rhs)
    return sol[:n], sol[n:]


def rel_err(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return float(np.max(np.abs(x - y)) / max(1.0, float(np.max(np.abs(y)))))


collie2_available = "collie2" in ROBOTS and (repository_root() / "urdf" / "collie2.urdf").exists()


def bent_stance_pose(robot: Robot, *, bend: float = 0.5, base_height: float | None = None):
    """Collie-2-like pose: hip pitch −β, knee 2β, ankle pitch −β (foot level); feet on z = 0."""
    q = robot.neutral()
    model = robot.model
    for leg in robot.legs:
        joints = robot.leg_joints[leg]
        for name, val in zip(joints[1:4], (-bend, 2 * bend, -bend), strict=False):
            jid = model.getJointId(name)
            q[model.joints[jid].idx_q] = val
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    zmin = min(data.oMf[f].translation[2] for f in robot.foot_frame_ids)
    if robot.base == "paper":
        q[2] = -zmin if base_height is None else base_height
    elif robot.base == "free_flyer":
        q[2] = -zmin if base_height is None else base_height
    return q


def random_convex_parts(rng: np.random.Generator, B: int, m: int, n_eq: int):
    """Parts of B random strictly convex QPs over m variables: ``(H, g, A, x, b)``, H (B, m, m)
    positive definite (its least eigenvalue ≥ 0.1), g (B, m), equality rows A (B, n_eq, m) and
    a point x (B, m) that meets them, ``b = A x`` (B, n_eq)."""
    L = rng.standard_normal((B, m, m))
    H = L @ L.transpose(0, 2, 1) + 0.1 * np.eye(m)
    g = rng.standard_normal((B, m))
    A = rng.standard_normal((B, n_eq, m))
    x = rng.standard_normal((B, m))
    return H, g, A, x, np.einsum("bnm,bm->bn", A, x)


def compiler_found() -> bool:
    """The interpreter's C compiler is on PATH: setup.py's optional extension (the compiled
    active-set rounds) is then built by every install, and tests require it."""
    cc = (sysconfig.get_config_var("CC") or "").split()
    return bool(cc) and shutil.which(cc[0]) is not None


_FROUDE_WALKS: dict = {}


def froude_walk(name: str, gait: str, samples_per_cycle: int = 12):
    """``(robot, plan)``: one planned cycle of a registry robot's gait at Collie-2's Froude number.

    Collie-2's T = 0.8 s, S = 0.1 m and 0.03 m swing height, scaled with the robot's leg length l
    (T ∝ sqrt(l), S and the lift ∝ l), so every robot's walk is one it can do; cached per
    (name, gait, samples).
    """
    from planners.wholebody import WalkSpec, leg_length, plan_walk

    key = (name, gait, samples_per_cycle)
    if key not in _FROUDE_WALKS:
        robot = get_robot(name)
        sc = leg_length(robot) / 0.3
        spec = WalkSpec(
            gait=gait,
            period=0.8 * math.sqrt(sc),
            stride=0.1 * sc,
            swing_height=0.03 * sc,
            samples_per_cycle=samples_per_cycle,
            cycles=1,
        )
        _FROUDE_WALKS[key] = (robot, plan_walk(robot, spec))
    return _FROUDE_WALKS[key]


def assert_same_walk_results(a, b, tol: float = 1e-9) -> None:
    """Two ``TorqueSequence`` of one walk agree: the same feasibility, every sample's torques
    and wrenches (the infeasible ones' closest) within ``tol`` [N·m, N], the same violated
    conditions, legs and joints, their amounts within ``tol``."""
    np.testing.assert_array_equal(a.feasible, b.feasible)
    assert np.max(np.abs(a.u_closest - b.u_closest)) <= tol
    assert np.max(np.abs(a.wrench_closest - b.wrench_closest)) <= tol
    for sa, sb in zip(a.solutions, b.solutions, strict=True):
        assert [(v.condition, v.leg, v.joint) for v in sa.violations] == [
            (v.condition, v.leg, v.joint) for v in sb.violations
        ]
        for va, vb in zip(sa.violations, sb.violations, strict=True):
            assert abs(va.value - vb.value) <= tol

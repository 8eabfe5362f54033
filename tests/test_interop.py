"""Interop with the Pinocchio ecosystem: Robot from a pin.Model, a RobotWrapper or an MJCF file,
back to a RobotWrapper; leg discovery; a Robot complete (and frozen) when built."""

from __future__ import annotations

import re
from dataclasses import FrozenInstanceError

import numpy as np
import pinocchio as pin
import pytest

from quadruped_dyn import InvalidInput, InvalidURDF, Robot, compute_terms, get_robot
from quadruped_dyn.data import collie2_urdf_path
from quadruped_dyn.exceptions import InvalidMJCF, UnknownFrame, UnknownJoint
from quadruped_dyn.registry import ROBOTS, robot_from_urdf_path
from quadruped_dyn.robot import DEFAULT_MOTOR, Motor, discover_legs, model_base
from quadruped_dyn.robots_erd import example_robot_data_robot, example_robot_data_share
from quadruped_dyn.urdf_io import MotorSpec

SOLO12_URDF = example_robot_data_robot("solo_description", "robots", "solo12.urdf")
SOLO12_LEGS = {leg: f"{leg}_FOOT" for leg in ("FR", "HR", "FL", "HL")}


def _sym(M: np.ndarray) -> np.ndarray:
    return np.triu(M) + np.triu(M, 1).T


def _dynamics(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass matrix, generalized gravity and foot positions (leg order) with Pinocchio directly."""
    data = robot.model.createData()
    M = _sym(pin.crba(robot.model, data, q))
    g = pin.computeGeneralizedGravity(robot.model, data, q)
    pin.framesForwardKinematics(robot.model, data, q)
    feet = np.array([data.oMf[f].translation for f in robot.foot_frame_ids])
    return M, g, feet


def _random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    q = robot.neutral()
    q[robot.actuated_q_idx] = rng.uniform(-1.0, 1.0, robot.k)
    if robot.base == "free_flyer":
        q[:3] = rng.uniform(-0.2, 0.2, 3)
        q[3:7] = pin.Quaternion(pin.exp3(rng.uniform(-0.5, 0.5, 3))).coeffs()
    elif robot.base == "paper":
        q[:5] = rng.uniform(-0.3, 0.3, 5)
    return q


def _v_permutation(a: Robot, b: Robot) -> np.ndarray:
    """Index array P with b's velocity P[i] being a's velocity i (base first, joints by name)."""
    perm = np.arange(a.nv)
    for j in range(1, a.model.njoints):
        if a.model.joints[j].nv == 1:
            jb = b.model.getJointId(a.model.names[j])
            perm[a.model.joints[j].idx_v] = b.model.joints[jb].idx_v
    return perm


def _q_in(a: Robot, b: Robot, q: np.ndarray) -> np.ndarray:
    """a's configuration q expressed in b's joint order."""
    qb = b.neutral()
    qb[: a.n_base_v + (1 if a.base == "free_flyer" else 0)] = q[
        : a.n_base_v + (1 if a.base == "free_flyer" else 0)
    ]
    for i, name in enumerate(a.actuated_joints):
        qb[b.model.joints[b.model.getJointId(name)].idx_q] = q[a.actuated_q_idx[i]]
    return qb


# ------------------------------------------------------------------------------ leg discovery
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_discovery_finds_every_registered_robots_feet(name):
    """The discovery rule, on each registered URDF, gives the registry's own leg map."""
    spec = ROBOTS[name]
    robot = robot_from_urdf_path(spec.urdf())
    assert dict(zip(robot.legs, robot.foot_frames, strict=True)) == spec.legs
    assert discover_legs(robot.model) == spec.legs


def test_discovery_errors_are_one_line():
    arm = pin.buildSampleModelManipulator()  # one serial chain: one leg tip
    with pytest.raises(InvalidInput, match=r"found 1 leg tips .*a quadruped has 4") as exc:
        discover_legs(arm, source="arm")
    assert "\n" not in str(exc.value)
    # two feet in the same quadrant: mirror the fore-left leg of Solo-12 onto the fore-right side
    model = pin.buildModelFromUrdf(str(SOLO12_URDF), pin.JointModelFreeFlyer())
    jid = model.getJointId("FL_HAA")
    placement = model.jointPlacements[jid].copy()
    placement.translation = placement.translation * np.array([1.0, -1.0, 1.0])
    model.jointPlacements[jid] = placement
    with pytest.raises(InvalidInput, match="both in the FR quadrant"):
        Robot.from_model(model)


# ------------------------------------------------------------------------------ from_model
def test_from_model_equals_from_urdf():
    urdf = Robot.from_urdf(SOLO12_URDF, legs=SOLO12_LEGS)
    model = pin.buildModelFromUrdf(str(SOLO12_URDF), pin.JointModelFreeFlyer())
    effort_before = np.array(model.effortLimit)
    robot = Robot.from_model(model, torque_limits={"FR_KFE": 2.0})
    assert robot.base == "free_flyer" and robot.urdf_path is None and robot.mjcf_path is None
    assert robot.legs == urdf.legs and robot.foot_frames == urdf.foot_frames
    assert robot.actuated_joints == urdf.actuated_joints
    assert robot.mass == urdf.mass
    # the caller's model is copied, not changed (root joint name, effort limits)
    assert model.names[1] == "root_joint" and robot.model.names[1] == "base"
    np.testing.assert_array_equal(model.effortLimit, effort_before)
    assert robot.torque_limits[robot.actuated_joints.index("FR_KFE")] == 2.0
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = _random_q(urdf, rng)
        for x, y in zip(_dynamics(robot, q), _dynamics(urdf, q), strict=True):
            np.testing.assert_array_equal(x, y)  # same model, same algorithm: bit for bit


@pytest.mark.parametrize("base", ["paper", "free_flyer", "fixed"])
def test_from_model_reads_the_base_from_the_root_joint(base):
    collie = Robot.collie2(base=base, contact_model="point")
    assert model_base(collie.model) == base
    robot = Robot.from_model(
        collie.model, legs=dict(zip(collie.legs, collie.foot_frames, strict=True))
    )
    assert robot.base == base and robot.nv == collie.nv and robot.k == collie.k
    with pytest.raises(InvalidInput, match="root joint makes it"):
        Robot.from_model(collie.model, base="fixed" if base != "fixed" else "paper")


def test_from_model_bad_inputs():
    for bad in ("model.urdf", None, pin.Data()):
        with pytest.raises(InvalidInput, match="expected a pinocchio.Model") as exc:
            Robot.from_model(bad)  # type: ignore[arg-type]
        assert "\n" not in str(exc.value)
    with pytest.raises(InvalidInput, match="found 1 leg tips"):
        Robot.from_model(pin.buildSampleModelManipulator())
    planar = pin.Model()
    root = planar.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "root")
    planar.appendBodyToJoint(root, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(InvalidInput, match="root joint 'root' is a JointModelPlanar"):
        Robot.from_model(planar)
    model = pin.buildModelFromUrdf(str(SOLO12_URDF), pin.JointModelFreeFlyer())
    with pytest.raises(InvalidInput, match="geometry_models"):
        Robot.from_model(model, geometry_models=(pin.GeometryModel(),))  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="visual model is a str"):
        Robot.from_model(model, geometry_models=(None, "visual"))  # type: ignore[arg-type]
    with pytest.raises(UnknownFrame, match="FR_TOE"):
        Robot.from_model(model, legs={"FR": "FR_TOE"})
    with pytest.raises(InvalidInput, match="base"):
        Robot.from_model(model, base="floating")


# ------------------------------------------------------------------------------ RobotWrapper
def test_to_robot_wrapper_gives_the_engines_mass_matrix(collie2):
    rw = collie2.to_robot_wrapper()
    assert isinstance(rw, pin.RobotWrapper) and rw.model is not collie2.model
    n_visual = len(re.findall(r"<visual[\s>]", collie2.urdf_path.read_text()))
    n_collision = len(re.findall(r"<collision[\s>]", collie2.urdf_path.read_text()))
    assert rw.visual_model.ngeoms == n_visual > 0
    assert rw.collision_model.ngeoms == n_collision > 0
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = _random_q(collie2, rng)
        v = rng.standard_normal(collie2.nv)
        terms = compute_terms(collie2, q, v, stance=())
        np.testing.assert_allclose(_sym(rw.mass(q)), terms.A, rtol=0, atol=1e-14)
        # the engine's g is minus Pinocchio's nonlinear effects (eq. 2 sign, docs/results.md)
        np.testing.assert_allclose(
            rw.nle(q, v), -terms.g, rtol=0, atol=1e-12 * np.abs(terms.g).max()
        )
    # changing the wrapper does not change the robot
    rw.model.effortLimit = np.zeros(rw.model.nv)
    assert np.all(collie2.model.effortLimit[collie2.actuated_v_idx] > 0)


def test_robot_wrapper_round_trip(collie2):
    rw = collie2.to_robot_wrapper()
    back = Robot.from_robot_wrapper(rw, contact_model="paper", sole=collie2.sole)
    assert back.legs == collie2.legs and back.foot_frames == collie2.foot_frames
    assert back.actuated_joints == collie2.actuated_joints and back.base == "paper"
    np.testing.assert_array_equal(back.torque_limits, collie2.torque_limits)
    assert all(m == Motor(**vars(DEFAULT_MOTOR)) for m in back.motors)  # no URDF transmissions
    # the wrapper's geometry is the robot's, copied
    vis = back.geometry_model(pin.GeometryType.VISUAL)
    assert vis.ngeoms == rw.visual_model.ngeoms and vis is not back.geometry_model()
    q = _random_q(collie2, np.random.default_rng(2))
    for x, y in zip(_dynamics(back, q), _dynamics(collie2, q), strict=True):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(InvalidInput, match="expected a pinocchio.RobotWrapper"):
        Robot.from_robot_wrapper(collie2.model)  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="geometry_models"):
        Robot.from_robot_wrapper(rw, geometry_models=(None, None))


# ------------------------------------------------------------------------------ MJCF
@pytest.fixture(scope="module")
def solo12_mjcf(tmp_path_factory):
    """Solo-12's URDF written back as MJCF by MuJoCo itself (mj_saveLastXML)."""
    mujoco = pytest.importorskip("mujoco")
    tmp = tmp_path_factory.mktemp("mjcf")
    text = SOLO12_URDF.read_text().replace("package://", f"{example_robot_data_share()}/")
    # keep the foot links as bodies (MuJoCo fuses fixed links by default for URDFs) and the
    # inertias as written; the same compiler options as quadruped_dyn.mujoco_sim
    compiler = (
        '<mujoco><compiler angle="radian" discardvisual="true" fusestatic="false" '
        'balanceinertia="false" strippath="false"/></mujoco>'
    )
    text = re.sub(r"(<robot\b[^>]*>)", lambda m: m.group(1) + compiler, text, count=1)
    urdf = tmp / "solo12.urdf"
    urdf.write_text(text)
    model = mujoco.MjModel.from_xml_path(str(urdf))
    path = tmp / "solo12.xml"
    mujoco.mj_saveLastXML(str(path), model)
    return path


def test_from_mjcf_matches_mujoco_on_the_same_file(solo12_mjcf):
    """Pinocchio's MJCF route against MuJoCo's own dynamics of the same file: exact."""
    import mujoco

    robot = Robot.from_mjcf(solo12_mjcf, base="fixed")
    assert robot.mjcf_path == solo12_mjcf and robot.urdf_path is None
    mm = mujoco.MjModel.from_xml_path(str(solo12_mjcf))
    md = mujoco.MjData(mm)
    qadr = [mm.jnt_qposadr[mm.joint(n).id] for n in robot.model.names[1:]]
    dadr = [mm.jnt_dofadr[mm.joint(n).id] for n in robot.model.names[1:]]
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = _random_q(robot, rng)
        md.qpos[:] = 0.0
        md.qpos[qadr] = q
        md.qvel[:] = 0.0
        mujoco.mj_forward(mm, md)
        M_mj = np.zeros((mm.nv, mm.nv))
        mujoco.mj_fullM(mm, md, M_mj)
        M, g, feet = _dynamics(robot, q)
        np.testing.assert_allclose(M_mj[np.ix_(dadr, dadr)], M, rtol=0, atol=1e-12 * abs(M).max())
        np.testing.assert_allclose(md.qfrc_bias[dadr], g, rtol=0, atol=1e-12 * abs(g).max())
        feet_mj = np.array([md.xpos[mm.body(f).id] for f in robot.foot_frames])
        np.testing.assert_allclose(feet_mj, feet, rtol=0, atol=1e-12)


def test_from_mjcf_matches_the_urdf_route(solo12_mjcf):
    urdf = Robot.from_urdf(SOLO12_URDF, legs=SOLO12_LEGS)
    robot = Robot.from_mjcf(solo12_mjcf)  # legs discovered, free-flyer base
    assert robot.base == "free_flyer" and robot.nv == urdf.nv == 18
    assert robot.legs == urdf.legs and robot.foot_frames == urdf.foot_frames
    assert robot.actuated_joints == urdf.actuated_joints
    # actuatorfrcrange carries the URDF effort
    np.testing.assert_array_equal(robot.torque_limits, urdf.torque_limits)
    # MuJoCo's XML writer prints 6 significant digits (e.g. mass 2.50000279 -> 2.49999824 in
    # all, inertias as principal moments and a rounded quaternion): every number is off by up
    # to 5e-6 relative, so the two routes agree to ~1e-5, not 1e-8 (measured: 1.8e-6, the base
    # mass). The exact check of the MJCF route is against MuJoCo on the same file (above).
    rtol = 2e-5
    assert robot.mass == pytest.approx(urdf.mass, rel=5e-6)
    perm = _v_permutation(urdf, robot)
    rng = np.random.default_rng(9)
    for _ in range(3):
        q = _random_q(urdf, rng)
        M_u, g_u, feet_u = _dynamics(urdf, q)
        M_m, g_m, feet_m = _dynamics(robot, _q_in(urdf, robot, q))
        np.testing.assert_allclose(M_m[np.ix_(perm, perm)], M_u, rtol=0, atol=rtol * abs(M_u).max())
        np.testing.assert_allclose(g_m[perm], g_u, rtol=0, atol=rtol * abs(g_u).max())
        np.testing.assert_allclose(feet_m, feet_u, rtol=0, atol=1e-6)  # positions printed to 1 µm


def test_from_mjcf_bases_and_free_joint(solo12_mjcf, tmp_path):
    paper = Robot.from_mjcf(solo12_mjcf, base="paper")
    assert paper.base == "paper" and paper.nv == 17 and paper.model.names[1] == "base"
    text = solo12_mjcf.read_text()
    free = tmp_path / "free.xml"
    free.write_text(text.replace('<body name="base_link">', '<body name="base_link"><freejoint/>'))
    robot = Robot.from_mjcf(free)
    assert robot.base == "free_flyer" and robot.nv == 18 and robot.model.njoints == 14
    with pytest.raises(InvalidInput, match="free joint"):
        Robot.from_mjcf(free, base="paper")


def test_from_mjcf_bad_inputs(tmp_path, solo12_mjcf):
    cases = [
        (tmp_path / "missing.xml", "no such file"),
        (collie2_urdf_path(), r"root element is <robot>, expected <mujoco>; a URDF"),
    ]
    text_file = tmp_path / "notes.xml"
    text_file.write_text("just some text")
    cases.append((text_file, "malformed XML"))
    laughs = tmp_path / "laughs.xml"
    laughs.write_text('<!DOCTYPE m [<!ENTITY a "aaaa">]><mujoco model="&a;"/>')
    cases.append((laughs, "unsafe XML"))
    missing_include = tmp_path / "inc.xml"
    missing_include.write_text('<mujoco><include file="nowhere.xml"/></mujoco>')
    cases.append((missing_include, "nowhere.xml: no such file"))
    bad_joint = tmp_path / "bad.xml"
    bad_joint.write_text(
        '<mujoco><worldbody><body name="b"><joint type="nonsense"/>'
        '<geom size="0.1"/></body></worldbody></mujoco>'
    )
    cases.append((bad_joint, "Pinocchio could not build a model"))
    for path, match in cases:
        with pytest.raises(InvalidMJCF, match=match) as exc:
            Robot.from_mjcf(path)
        assert "\n" not in str(exc.value), str(exc.value)
    with pytest.raises(InvalidURDF, match="an MJCF file: use Robot.from_mjcf"):
        Robot.from_urdf(solo12_mjcf)
    with pytest.raises(InvalidInput, match="base"):
        Robot.from_mjcf(solo12_mjcf, base="floating")


# ------------------------------------------------------------------------------ complete when built
def test_overrides_are_constructor_arguments():
    motor = MotorSpec(resistance=2.0, gear_ratio=9.0, torque_constant=0.025, assumed=True)
    robot = Robot.from_urdf(
        SOLO12_URDF, legs=SOLO12_LEGS, torque_limits={"FR_HAA": 2.7}, motors={"HL_KFE": motor}
    )
    i, j = robot.actuated_joints.index("FR_HAA"), robot.actuated_joints.index("HL_KFE")
    assert robot.torque_limits[i] == 2.7 and robot.model.effortLimit[robot.actuated_v_idx[i]] == 2.7
    others = np.delete(robot.torque_limits, i)
    assert np.all(others == 1000.0)  # the URDF's placeholder, untouched elsewhere
    assert robot.motors[j] == Motor(**vars(motor))
    assert robot.joule_weights[j] == pytest.approx(2.0 / (9 * 0.025) ** 2, rel=1e-15)
    assert robot.joule_weights[i] == 1.0
    with pytest.raises(UnknownJoint, match="unknown joint 'FR_HIP'"):
        Robot.from_urdf(SOLO12_URDF, legs=SOLO12_LEGS, torque_limits={"FR_HIP": 1.0})
    with pytest.raises(UnknownJoint, match="valid: FR_HAA"):
        Robot.from_urdf(SOLO12_URDF, legs=SOLO12_LEGS, motors={"XX": motor})
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InvalidInput, match="torque_limits"):
            Robot.from_urdf(SOLO12_URDF, legs=SOLO12_LEGS, torque_limits={"FR_HAA": bad})


def test_registry_robot_equals_the_direct_build():
    solo = get_robot("solo12")
    spec = ROBOTS["solo12"]
    direct = Robot.from_urdf(
        spec.urdf(),
        legs=spec.legs,
        torque_limits=spec.torque_limits,
        motors=spec.motors,
        knee_forward=spec.knee_forward,
    )
    np.testing.assert_array_equal(solo.torque_limits, direct.torque_limits)
    np.testing.assert_array_equal(solo.model.effortLimit, direct.model.effortLimit)
    assert solo.motors == direct.motors and solo.knee_forward == direct.knee_forward
    collie = Robot.collie2()
    reg = get_robot("collie2")
    assert collie.urdf_path == reg.urdf_path == collie2_urdf_path()
    assert (collie.legs, collie.foot_frames, collie.sole) == (reg.legs, reg.foot_frames, reg.sole)
    assert collie.motors == reg.motors and dict(collie.knee_forward) == dict(reg.knee_forward)
    np.testing.assert_array_equal(collie.torque_limits, reg.torque_limits)


def test_a_robot_cannot_be_changed_after_construction(collie2):
    with pytest.raises(FrozenInstanceError, match="complete when built"):
        collie2.torque_limits = np.ones(collie2.k)  # type: ignore[misc]
    with pytest.raises(FrozenInstanceError):
        collie2.motors = ()  # type: ignore[misc]
    for arr in (
        collie2.torque_limits,
        collie2.joule_weights,
        collie2.actuated_v_idx,
        collie2.actuated_q_idx,
        collie2.C,
        collie2.leg_v_indices("FR"),
        collie2.leg_u_indices("FR"),
    ):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0
    with pytest.raises(TypeError):
        collie2.leg_joints["FR"] = ()  # type: ignore[index]
    with pytest.raises(TypeError):
        collie2.knee_forward["FR"] = False  # type: ignore[index]


def test_a_robot_from_a_wrapper_walks_like_the_original(collie2):
    """The whole pipeline on a Robot built from a RobotWrapper: same torques as the URDF's."""
    from planners.wholebody import WalkSpec, plan_and_solve

    back = Robot.from_robot_wrapper(
        collie2.to_robot_wrapper(),
        contact_model="paper",
        sole=collie2.sole,
        knee_forward=collie2.knee_forward,
        motors=dict(zip(collie2.actuated_joints, collie2.motors, strict=True)),
        name="collie2_rw",
    )
    spec = WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=24, cycles=1)
    ours, theirs = plan_and_solve(back, spec), plan_and_solve(collie2, spec)
    assert ours.summary.feasible and theirs.summary.feasible
    np.testing.assert_array_equal(ours.trajectory.u, theirs.trajectory.u)
    assert ours.trajectory.meta.urdf == "<pin.Model collie2_rw>"
    assert theirs.trajectory.meta.urdf == "urdf/collie2.urdf"

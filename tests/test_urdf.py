"""codegen.robots.urdf against numeric Pinocchio: M, h, the tool's pose and the constraints' J."""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin  # the PyPI wheel `pin`, numeric only: the independent reference
import pytest

from codegen.dynamics import constraint_jacobian
from codegen.robots.urdf import (SURFACES, Inertial, ToolBody, attach_tool, dynamics_only, lock_joints, param_names,
                                 urdf_arm, with_inertials)

URDF = Path(__file__).resolve().parent.parent / "configs" / "urdf"
UR5 = (URDF / "ur5.urdf").read_text()
PANDA = (URDF / "panda_hand.urdf").read_text()
UR5_JOINTS = tuple(f"joint{i}" for i in range(1, 7))
PANDA_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGERS = {"finger_joint1": 0.02, "finger_joint2": 0.035}
G = 9.80665
LIMIT = 1e-10  # the parity target; adam and Pinocchio agree to about 1e-14 here


def _pinocchio(urdf: str, locked: dict[str, float] | None = None, payload: float = 0.0, tool: str = "tool0"):
    model = pin.buildModelFromXML(urdf)
    if locked:
        q_ref = pin.neutral(model)
        for name, value in locked.items():
            q_ref[model.joints[model.getJointId(name)].idx_q] = value
        model = pin.buildReducedModel(model, [model.getJointId(n) for n in locked], q_ref)
    model.gravity.linear = np.array([0.0, 0.0, -G])
    fid = model.getFrameId(tool)
    if payload:
        frame = model.frames[fid]
        model.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(payload, np.zeros(3), np.zeros((3, 3))))
    return model, model.createData(), fid


def _params(robot, payload=0.0, **surface):
    v = dict.fromkeys(robot.param_names, 0.0)
    v.update(g=G, payload=payload, **surface)
    return np.array([v[k] for k in robot.param_names])


def _pose(robot):
    q = ca.SX.sym("q", robot.n)
    return ca.Function("pose", [q], [robot.tool_pose(q)])


def _dynamics(robot):
    q, dq, p = ca.SX.sym("q", robot.n), ca.SX.sym("dq", robot.n), ca.SX.sym("p", robot.n_p)
    return ca.Function("f", [q, dq, p], [robot.mass_matrix(q, p), robot.bias(q, dq, p)])


@pytest.mark.parametrize("urdf,joints,tool,locked,payload", [
    (UR5, UR5_JOINTS, "tool0", None, 0.0),
    (UR5, UR5_JOINTS, "tool0", None, 1.7),  # an unmodelled payload at the tool
    (PANDA, PANDA_JOINTS, "tcp", FINGERS, 0.0),  # the hand's prismatic fingers locked
], ids=["ur5", "ur5_payload", "panda_fingers_locked"])
def test_mass_matrix_bias_and_tool_pose_match_pinocchio(urdf, joints, tool, locked, payload):
    robot = urdf_arm(urdf, joints, tool, ("plane",), locked)
    f = _dynamics(robot)
    pose = _pose(robot)
    model, data, fid = _pinocchio(urdf, locked, payload, tool)
    p = _params(robot, payload, s1_nz=1.0)
    rng = np.random.default_rng(len(joints))
    for _ in range(40):
        q, dq = rng.uniform(-np.pi, np.pi, robot.n), rng.normal(size=robot.n)
        M, h = (np.array(v) for v in f(q, dq, p))
        upper = pin.crba(model, data, q)  # Pinocchio fills the upper triangle
        np.testing.assert_allclose(M, np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(h.ravel(), pin.rnea(model, data, q, dq, np.zeros(robot.n)), rtol=0, atol=LIMIT)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(np.array(pose(q)), data.oMf[fid].homogeneous, rtol=0, atol=LIMIT)


def test_gravity_is_a_parameter_and_the_link_friction_viscous():
    robot = urdf_arm(UR5, UR5_JOINTS, "tool0", ("plane",))
    f = _dynamics(robot)
    model, data, _ = _pinocchio(UR5)
    q, dq = np.full(6, 0.3), np.arange(1.0, 7.0)
    p = _params(robot)
    p_moon = p.copy()
    p_moon[robot.param_names.index("g")] = 1.62
    gravity = pin.computeGeneralizedGravity(model, data, q)
    h_earth = np.array(f(q, np.zeros(6), p)[1]).ravel()
    h_moon = np.array(f(q, np.zeros(6), p_moon)[1]).ravel()
    np.testing.assert_allclose(h_earth, gravity, rtol=0, atol=LIMIT)
    np.testing.assert_allclose(h_moon, gravity * 1.62 / G, rtol=0, atol=LIMIT)
    c = p.copy()
    c[[robot.param_names.index(f"c{j}") for j in range(1, 7)]] = 0.5
    np.testing.assert_allclose(np.array(f(q, dq, c)[1] - f(q, dq, p)[1]).ravel(), 0.5 * dq, rtol=0, atol=1e-12)


def _frame_jacobians(model, data, fid, q):
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return data.oMf[fid], J[:3], J[3:]


def test_each_surface_and_its_jacobian_against_pinocchio_kinematics():
    """phi from Pinocchio's pose, and J = dphi/dq from its frame Jacobian (linear and angular)."""
    surfaces = ("plane", "sphere", "cylinder", "normal")
    robot = urdf_arm(PANDA, PANDA_JOINTS, "tcp", surfaces, FINGERS)
    assert robot.m == 5
    q, p = ca.SX.sym("q", robot.n), ca.SX.sym("p", robot.n_p)
    f = ca.Function("c", [q, p], [robot.constraint(q, p), constraint_jacobian(robot, q, p)])
    values = dict(s1_px=0.1, s1_py=-0.2, s1_pz=0.3, s1_nx=0.2, s1_ny=-0.1, s1_nz=2.0,
                  s2_cx=0.4, s2_cy=0.1, s2_cz=0.5, s2_r=0.3,
                  s3_ax=0.0, s3_ay=0.5, s3_az=0.0, s3_ux=1.0, s3_uy=0.2, s3_uz=0.1, s3_r=0.25,
                  s4_nx=0.0, s4_ny=0.3, s4_nz=-1.0)
    pv = _params(robot, **values)
    model, data, fid = _pinocchio(PANDA, FINGERS, tool="tcp")
    rng = np.random.default_rng(7)
    for _ in range(40):
        qq = rng.uniform(-2.5, 2.5, robot.n)
        phi, J = (np.array(v) for v in f(qq, pv))
        pin.computeJointJacobians(model, data, qq)
        pin.framesForwardKinematics(model, data, qq)
        oMf, Jv, Jw = _frame_jacobians(model, data, fid, qq)
        x, R = oMf.translation, oMf.rotation
        n1 = np.array([0.2, -0.1, 2.0]) / np.linalg.norm([0.2, -0.1, 2.0])
        d2 = x - np.array([0.4, 0.1, 0.5])
        d3 = x - np.array([0.0, 0.5, 0.0])
        u3 = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
        r3 = d3 - (d3 @ u3) * u3
        n4 = np.array([0.0, 0.3, -1.0]) / np.linalg.norm([0.0, 0.3, -1.0])
        expected_phi = [n1 @ (x - np.array([0.1, -0.2, 0.3])), np.linalg.norm(d2) - 0.3,
                        np.linalg.norm(r3) - 0.25, R[:, 0] @ n4, R[:, 1] @ n4]
        # d(e.n)/dq = n . (w x e) = (e x n) . w for a body axis e turning at w = Jw q'
        expected_J = np.vstack([n1 @ Jv, d2 / np.linalg.norm(d2) @ Jv, r3 / np.linalg.norm(r3) @ Jv,
                                np.cross(R[:, 0], n4) @ Jw, np.cross(R[:, 1], n4) @ Jw])
        np.testing.assert_allclose(phi.ravel(), expected_phi, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(J.T, expected_J, rtol=0, atol=LIMIT)  # J is n x m: (dphi/dq)^T


def test_a_mounted_tool_matches_pinocchio_with_the_body_added_to_its_joint():
    """A tool body (off-centre, unequal moments) and a TCP: Pinocchio gets them through its own API,
    an inertia added to the last joint and a frame, not through the URDF attach_tool writes."""
    body = ToolBody(mass=1.3, com=(0.01, -0.02, 0.05), inertia=(4e-3, 3e-3, 2e-3))
    tcp = (0.02, 0.01, 0.12)
    robot = urdf_arm(UR5, UR5_JOINTS, "tool0", ("plane",), tool_body=body, tcp=tcp)
    f, pose = _dynamics(robot), _pose(robot)
    model, data, fid = _pinocchio(UR5, payload=0.0)
    flange = model.frames[fid]
    model.inertias[flange.parentJoint] += flange.placement.act(pin.Inertia(body.mass, np.array(body.com),
                                                                           np.diag(body.inertia)))
    tip = flange.placement * pin.SE3(np.eye(3), np.array(tcp))
    payload = 0.6  # the payload sits at the TCP
    model.inertias[flange.parentJoint] += tip.act(pin.Inertia(payload, np.zeros(3), np.zeros((3, 3))))
    data = model.createData()
    p = _params(robot, payload, s1_nz=1.0)
    rng = np.random.default_rng(5)
    for _ in range(40):
        q, dq = rng.uniform(-np.pi, np.pi, 6), rng.normal(size=6)
        M, h = (np.array(v) for v in f(q, dq, p))
        upper = pin.crba(model, data, q)
        np.testing.assert_allclose(M, np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(h.ravel(), pin.rnea(model, data, q, dq, np.zeros(6)), rtol=0, atol=LIMIT)
        pin.forwardKinematics(model, data, q)
        np.testing.assert_allclose(np.array(pose(q)), (data.oMi[flange.parentJoint] * tip).homogeneous,
                                   rtol=0, atol=LIMIT)


def test_no_tool_leaves_the_urdf_and_the_frame_as_they_are():
    assert attach_tool(UR5, "tool0", None, (0.0, 0.0, 0.0)) == (UR5, "tool0")
    with pytest.raises(ValueError, match="tool frame 'flange' is not a link"):
        attach_tool(UR5, "flange", None, (0.0, 0.0, 0.1))


def test_a_locked_revolute_joint_sits_where_the_moving_one_would():
    locked = {**FINGERS, "joint7": 0.7}
    reduced = _pose(urdf_arm(PANDA, PANDA_JOINTS[:6], "tcp", ("plane",), locked))
    full = _pose(urdf_arm(PANDA, PANDA_JOINTS, "tcp", ("plane",), FINGERS))
    q = np.array([0.1, -0.4, 0.2, -1.9, 0.3, 1.2])
    np.testing.assert_allclose(np.array(reduced(q)), np.array(full(np.append(q, 0.7))), rtol=0, atol=1e-15)


def test_the_parameter_vector_names_joints_then_gravity_payload_and_surfaces():
    assert param_names(2, ("sphere",)) == ("c1", "c2", "k1", "k2", "t1", "t2", "f1", "f2", "g", "payload",
                                           "s1_cx", "s1_cy", "s1_cz", "s1_r")
    assert {s.rows for s in SURFACES.values()} == {1, 2}


@pytest.mark.parametrize("call,message", [
    (lambda: urdf_arm(UR5, UR5_JOINTS, "tool0", ("wall",)), "unknown surfaces"),
    (lambda: urdf_arm(UR5, UR5_JOINTS[:5], "tool0", ("plane",)), r"neither used nor locked: \['joint6'\]"),
    (lambda: lock_joints(UR5, {"joint9": 0.0}), "not in the URDF"),
    (lambda: lock_joints(UR5, {"tool0_fixed": 0.0}), "is fixed, not a revolute or prismatic"),
    (lambda: urdf_arm(PANDA, PANDA_JOINTS, "tcp", ("plane",)), "neither used nor locked"),  # the fingers
])
def test_bad_arms_are_one_line_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# The 7-DoF arm's first build takes 75 s of the default suite's ten minutes: it runs under `slow`.
@pytest.fixture(scope="module", params=["ur5", pytest.param("panda_fingers_locked", marks=pytest.mark.slow)])
def arm_library(request):
    """The generated C of a 6-DoF and a 7-DoF arm, each on a table (built on demand, once)."""
    from codegen.robots.urdf import Arm
    from codegen.spec import Structure
    from runtime.library import load

    if request.param == "ur5":
        arm, tool = Arm("ur5", UR5, UR5_JOINTS, "tool0"), "tool0"
        reference = _pinocchio(UR5, tool=tool)
    else:
        arm, tool = Arm("panda_hand", PANDA, PANDA_JOINTS, "tcp", tuple(sorted(FINGERS.items()))), "tcp"
        reference = _pinocchio(PANDA, FINGERS, tool=tool)
    lib = load(Structure(robot="urdf", sigma=(1,), n_xc=2, surfaces=("plane",), arm=arm), say=lambda msg: None)
    return lib, reference


def test_the_generated_c_matches_pinocchio(arm_library):
    """M, g, h, the tool pose and the table's J from the compiled library, at random q (limit 1e-10)."""
    lib, (model, data, fid) = arm_library
    n = lib.manifest.n
    names = lib.manifest.param_names
    v = dict.fromkeys(names, 0.0)
    v.update(g=G, s1_pz=0.25, s1_nz=1.0)
    p = np.array([v[k] for k in names])
    rng = np.random.default_rng(n)
    for _ in range(200):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n)
        M, h, tool = (o.copy() for o in lib.rigid_body(q, dq, p))
        _, g, _ = lib.rigid_body(q, np.zeros(n), p)
        upper = pin.crba(model, data, q)
        np.testing.assert_allclose(M.reshape(n, n, order="F"), np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(g, pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=LIMIT)
        np.testing.assert_allclose(h, pin.rnea(model, data, q, dq, np.zeros(n)), rtol=0, atol=LIMIT)
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        oMf, Jv, _ = _frame_jacobians(model, data, fid, q)
        np.testing.assert_allclose(tool.reshape(4, 4, order="F"), oMf.homogeneous, rtol=0, atol=LIMIT)
        phi, J = lib.phi_J(q, p)
        np.testing.assert_allclose(phi, [oMf.translation[2] - 0.25], rtol=0, atol=LIMIT)
        np.testing.assert_allclose(J[:, 0], Jv[2], rtol=0, atol=LIMIT)


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["plant"].update(urdf="urdf/nowhere.urdf"), r"\[plant.urdf\] cannot read 'urdf/nowhere.urdf'"),
    (lambda d: d["plant"]["joints"][5].update(name="wrist9"),
     r"\[plant.joints\[5\].name\] 'wrist9' is not among the movable joints of urdf/ur5.urdf; its movable joints: "
     r"\['joint1', .*'joint6'\]"),
    (lambda d: d["plant"]["joints"][5].update(name="jiont6"), r"'jiont6' .* \(did you mean 'joint6'\?\)"),
    (lambda d: d["plant"].update(locked={"joint6": 7.0}) or d["plant"]["joints"].pop(),
     r"\[plant.locked\] joint6 = 7.0 is beyond the URDF's limits \[-6.2832, 6.2832\]"),
    (lambda d: d["plant"].update(tool="flange"), r"\[plant.urdf\] .*ur5.urdf: .*flange"),
    (lambda d: d["plant"]["surfaces"][0].update(type="line"), r"\[plant.surfaces\[0\].type\] must be one of"),
    (lambda d: d["plant"]["joints"][0].update(k=-1.0), r"\[plant.joints\[0\].k\] must be > 0"),
    (lambda d: d["plant"].update(locked={"joint9": 0.1}), r"not in the URDF"),
    (lambda d: d["plant"].update(surfaces="plane"), r"\[plant.surfaces\] must be a non-empty list of tables"),
    (lambda d: d["plant"].update(tcp=[0.0, 0.1]), r"\[plant.tcp\] must have 3 entries"),
    (lambda d: d["plant"].update(tcp=0.1), r"\[plant.tcp\] must be a list of 3 numbers, got 0.1"),
    (lambda d: d["plant"].update(tool_body={"mass": 1.0, "com": [0, 0, 0], "inertia": [1e-3, 1e-3, 3e-3]}),
     r"\[plant.tool_body.inertia\] \[0.001, 0.001, 0.003\] breaks the triangle inequality"),
    (lambda d: d["plant"].update(tool_body={"mass": 0.0, "com": [0, 0, 0], "inertia": [1e-3, 1e-3, 1e-3]}),
     r"\[plant.tool_body.mass\] must be > 0"),
    (lambda d: d["plant"].update(tool_body={"mass": 1.0, "com": [0, 0, 0], "inertia": [1e-3] * 3, "izz": 1.0}),
     r"\[plant.tool_body.izz\] is not a known key"),
])
def test_a_bad_urdf_plant_is_a_one_line_config_error(edit, message):
    """Each edit of a valid URDF config gives one ConfigError naming its key (the unedited one parses)."""
    import tomllib

    from codegen.config import ConfigError, parse

    path = URDF.parent / "ur5_table.toml"
    data = tomllib.loads(path.read_text())
    assert parse(data, path).robot.n == 6
    data = tomllib.loads(path.read_text())
    edit(data)
    with pytest.raises(ConfigError, match=message):
        parse(data, path)


def test_select_joints_scores_a_spatial_arm_whose_base_joint_cannot_press():
    """On a horizontal table the base joint moves the tool along it: J_sigma = 0 there and D is
    undefined, which must score as a singular candidate, not stop the search. The shoulder
    presses: its D is 1e-7 by the scale of harmonic-drive joints, and sound all the same."""
    from codegen.config import load_config
    from codegen.selection import choose, evaluate

    config = load_config(URDF.parent / "ur5_table.toml")
    candidates = {c.sigma: c for c in evaluate(config)}
    assert len(candidates) == 6
    base = candidates[(0,)]
    assert base.j_min["plant"] < 1e-12 and base.d_min["plant"] == 0.0 and base.failure() is not None
    shoulder = candidates[(1,)]
    assert shoulder.j_min["plant"] > 0.1 and shoulder.d_min["plant"] < 1e-6 and shoulder.failure() is None
    assert choose(config) == config.sigma == (1,)


@pytest.fixture(scope="module")
def ur5_library():
    """The shipped UR5 table task's library (built on demand, once)."""
    from codegen.config import load_config
    from runtime.library import load

    return load(load_config(URDF.parent / "ur5_table.toml").structure, say=lambda msg: None)


@pytest.fixture(scope="module", params=["ur5_table", "ur5_table_hardware"])
def ur5_task(request):
    """A shipped UR5 task and its library (built on demand, once for both: one structure)."""
    from codegen.config import load_config
    from runtime.library import load

    config = load_config(URDF.parent / f"{request.param}.toml")
    return config, load(config.structure, say=lambda msg: None)


@pytest.mark.parametrize("seed", range(1, 7))
def test_the_shipped_ur5_tasks_meet_their_targets(ur5_task, seed):
    """The UR5 task's targets after 3 s, on model seeds 1-6 (and sensor seeds 1-6 on the hardware):
    every position error <= 1e-2 rad, force RMS <= 5 % of the peak, |phi| <= 1e-8, no NaN; and
    the table never pulls. The numbers are the task's own, not the configs' [targets]."""
    import dataclasses

    from runtime.loop import simulate

    config, lib = ur5_task
    config = dataclasses.replace(config, seed=seed)
    if not config.sensors.ideal:
        config = dataclasses.replace(config, sensors=dataclasses.replace(config.sensors, seed=seed))
    result = simulate(config, lib, decimate=50)
    m = result.metrics
    assert config.simulation.metrics_from == 3.0 and result.ok
    assert all(np.all(np.isfinite(v)) for v in result.signals.values())
    assert max(m[f"position_error_max_q{j + 1}"] for j in config.alpha) <= 1e-2
    assert m["force_error_rms_relative_1"] <= 0.05
    assert m["constraint_residual_max"] <= 1e-8
    assert m["lambda_min"] > 0.0


@pytest.fixture(scope="module")
def ur5_contact():
    from codegen.config import load_config
    from runtime.library import load
    config = load_config(URDF.parent / "ur5_table_contact.toml")
    return config, load(config.structure, say=lambda msg: None)


def _ur5_contact_run(ur5_contact, seed):
    import dataclasses

    from runtime.loop import simulate
    config, lib = ur5_contact
    config = dataclasses.replace(config, seed=seed, sensors=dataclasses.replace(config.sensors, seed=seed))
    result = simulate(config, lib, decimate=50)
    m = result.metrics
    assert result.ok and all(np.all(np.isfinite(v)) for v in result.signals.values())
    assert max(m[f"position_error_max_q{j + 1}"] for j in config.alpha) <= 1e-2
    assert m["force_error_rms_relative_1"] <= 0.05
    assert m["lambda_min"] > 0.0
    # It rubs: the pad slides at up to 0.15 m/s, and the friction is mu lambda there.
    assert m["slip_max"] > 0.1 and m["friction_max"] > 0.25 * 20.0
    return m


def test_the_ur5_on_a_compliant_rubbing_table_meets_its_targets_on_its_worst_seed(ur5_contact):
    """configs/ur5_table_contact.toml (1e6 N/m, mu = 0.3, the law compensating it) on seed 6, the
    worst of 1-6 (8.5e-3 rad on the second wrist): the UR5 task's targets, written out."""
    _ur5_contact_run(ur5_contact, 6)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 6))
def test_the_ur5_on_a_compliant_rubbing_table_meets_its_targets(ur5_contact, seed):
    _ur5_contact_run(ur5_contact, seed)


def test_the_ur5_task_needs_the_feedforward(ur5_task):
    """Without it the e3 and e4 loops' lag drags the wrists: ten times the position target."""
    import dataclasses

    from runtime.loop import simulate

    config, lib = ur5_task
    off = dataclasses.replace(config, control=dataclasses.replace(config.control, feedforward=False))
    assert simulate(off, lib, decimate=50).metrics["position_error_max"] > 5e-2


# A vendor file's extras: a transmission per joint and a Gazebo block, both naming joints.
_EXTRAS = "".join(
    f'<transmission name="t{j}"><type>transmission_interface/SimpleTransmission</type>'
    f'<joint name="{j}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
    f'<actuator name="m{j}"><mechanicalReduction>100</mechanicalReduction></actuator></transmission>'
    for j in UR5_JOINTS) + '<gazebo reference="joint6"><implicitSpringDamper>1</implicitSpringDamper></gazebo>'
UR5_VENDOR = UR5.replace("</robot>", _EXTRAS + "</robot>")


def test_transmissions_and_gazebo_blocks_name_no_joints():
    """Only the <robot>'s own <joint> elements are joints: locking a joint that has a transmission
    works, and gives the URDF the plain file gives; the movable joints are the same six."""
    from codegen.robots.urdf import movable
    import xml.etree.ElementTree as ET
    assert movable(ET.fromstring(UR5_VENDOR)) == movable(ET.fromstring(UR5)) == list(UR5_JOINTS)
    locked, plain = (ET.fromstring(lock_joints(u, {"joint6": 0.3})) for u in (UR5_VENDOR, UR5))
    joint = [j for j in locked.findall("joint") if j.get("name") == "joint6"][0]
    want = [j for j in plain.findall("joint") if j.get("name") == "joint6"][0]
    assert joint.get("type") == "fixed" and joint.find("origin").attrib == want.find("origin").attrib


@pytest.mark.parametrize("call,message", [
    (lambda: urdf_arm(UR5, UR5_JOINTS[:5] + ("jiont6",), "tool0", ("plane",)),
     r"joints not among the URDF's movable ones: 'jiont6' \(did you mean 'joint6'\?\); its movable joints: "
     r"\['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6'\]"),
    (lambda: lock_joints(UR5, {"jont6": 0.0}), r"locked joints not in the URDF: 'jont6' \(did you mean 'joint6'\?\)"),
    (lambda: attach_tool(UR5, "tool9", None, (0.0, 0.0, 0.1)),
     r"tool frame 'tool9' is not a link of the URDF \(did you mean 'tool0'\?\); its links: \['base_link'"),
])
def test_a_misspelt_name_is_named_with_its_closest_match_and_the_choices(call, message):
    with pytest.raises(ValueError, match=message):
        call()


VENDOR = Path(__file__).resolve().parent / "vendor"


def vendor_urdf(name: str) -> str:
    """A third-party URDF from tests/vendor, checked to be the published file (SHA256SUMS)."""
    import hashlib
    sums = dict(reversed(line.split()) for line in (VENDOR / "SHA256SUMS").read_text().splitlines())
    data = (VENDOR / name).read_bytes()
    assert hashlib.sha256(data).hexdigest() == sums[name], f"tests/vendor/{name} is not the published file"
    return data.decode()


def test_every_vendor_urdf_is_the_published_file():
    names = sorted(p.name for p in VENDOR.glob("*.urdf"))
    assert names == ["kinova.urdf", "panda.urdf", "ur10_robot.urdf", "ur5_robot.urdf", "xarm7.urdf"]
    for name in names:
        vendor_urdf(name)


@pytest.mark.parametrize("name, joints, tool, locked", [
    ("panda.urdf", tuple(f"panda_joint{i}" for i in range(1, 8)), "panda_link8",
     {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
    ("xarm7.urdf", tuple(f"joint{i}" for i in range(1, 8)), "link_eef", {}),
])
def test_a_vendor_urdf_is_read_without_a_word_on_stderr(capfd, name, joints, tool, locked):
    """The Panda's and the xArm7's vendor attributes (a <dynamics> with D, K, mu_coulomb ...) made
    the URDF parser write a line each to stderr on every command; the chain is read without one."""
    robot = urdf_arm(vendor_urdf(name), joints, tool, ("plane",), locked=locked)
    assert robot.n == 7
    assert capfd.readouterr().err == ""


def test_the_default_guards_let_a_7_dof_arm_run_where_its_det_D_is_1e_30():
    """The vendor Panda on a table through its flange, pressing with the shoulder, harmonic-drive
    joints: |det D| is far below any absolute threshold one could fix for all arms (the old
    default 1e-6 stopped it at t = 0), while the scale-free ratios the guards now judge are
    those of a sound configuration; and the ratios are what NumPy computes from M and J."""
    from codegen.dynamics import D_and_g, Split, guard_values
    from codegen.layout import GUARDS

    joints = tuple(f"panda_joint{i}" for i in range(1, 8))
    robot = urdf_arm(vendor_urdf("panda.urdf"), joints, "panda_link8", ("plane",),
                     locked={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])  # the tool over the table, pointing down
    x0 = np.array(_pose(robot)(q0))[:3, 3]
    values = dict.fromkeys(robot.param_names, 0.0)
    values.update(g=G, s1_pz=float(x0[2]), s1_nz=-1.0, **{f"k{j}": 1e4 for j in range(1, 8)},
                  **{f"t{j}": 0.1 for j in range(1, 8)})
    p = np.array([values[k] for k in robot.param_names])
    sp = Split.from_sigma(7, (1,))
    q = ca.SX.sym("q", 7)
    J = constraint_jacobian(robot, q, p)
    D, _ = D_and_g(robot, sp, q, ca.DM.zeros(7), ca.DM.zeros(1), p)
    got = dict(zip(GUARDS, np.array(ca.Function("g", [q], [guard_values(J, sp, D, robot.constraint(q, p))])(q0)).ravel()))
    Dv = np.array(ca.Function("D", [q], [D.matrix])(q0))
    Jv = np.array(ca.Function("J", [q], [J])(q0)).ravel()
    assert got["det_D_min"] < 1e-25  # what the old absolute default judged
    assert got["D_ratio_min"] == pytest.approx(np.linalg.det(Dv) / np.prod(np.diag(Dv)), rel=1e-9)
    assert got["J_sigma_ratio_min"] == pytest.approx(abs(Jv[1]) / np.linalg.norm(Jv), rel=1e-12)
    assert got["D_ratio_min"] > 1e-3 and got["J_sigma_ratio_min"] > 0.1  # far from both default thresholds


def test_joint_limits_are_what_pinocchio_reads_from_the_vendor_urdf():
    """Position, speed and effort limits and the damping of each joint, against Pinocchio's own URDF reader."""
    from codegen.robots.urdf import joint_limits

    text = vendor_urdf("kinova.urdf")
    model = pin.buildModelFromXML(text)
    names = [model.names[i] for i in range(1, model.njoints) if model.joints[i].nv == 1]
    limits = joint_limits(text, tuple(names))
    assert len(limits) >= 6
    for lim in limits:
        i = model.getJointId(lim.name)
        idx_q, idx_v = model.joints[i].idx_q, model.joints[i].idx_v
        assert lim.effort == pytest.approx(model.effortLimit[idx_v])
        assert lim.velocity == pytest.approx(model.velocityLimit[idx_v])
        assert lim.damping == pytest.approx(model.damping[idx_v])
        if model.joints[i].nq == 1:  # a continuous joint (nq = 2) has no position limits
            assert (lim.lower, lim.upper) == pytest.approx((model.lowerPositionLimit[idx_q],
                                                            model.upperPositionLimit[idx_q]))


def _ur5_task_with(tmp_path, urdf_edit=lambda u: u, config_edit=lambda c: c):
    """configs/ur5_table.toml and its URDF copied to tmp_path, each edited as a text."""
    (tmp_path / "urdf").mkdir(parents=True, exist_ok=True)
    (tmp_path / "urdf" / "ur5.urdf").write_text(urdf_edit(UR5))
    path = tmp_path / "ur5_table.toml"
    path.write_text(config_edit((URDF.parent / "ur5_table.toml").read_text()))
    return path


def test_a_limit_or_a_damping_edit_leaves_the_model_hash_and_a_mass_edit_does_not(tmp_path):
    """The hash reads only what the dynamics read: new limits, dampings or comments rebuild nothing."""
    from codegen.config import load_config
    from codegen.spec import model_hash

    shipped = model_hash(load_config(URDF.parent / "ur5_table.toml").structure)
    edits = [lambda u: u.replace('effort="150"', 'effort="90"').replace('velocity="3.15"', 'velocity="2.0"'),
             lambda u: u.replace('<limit lower="-6.2832"', '<dynamics damping="0.3"/><limit lower="-6.0"'),
             lambda u: u.replace("<robot", "<!-- a vendor's comment -->\n<robot", 1)]
    for k, edit in enumerate(edits):
        assert edit(UR5) != UR5
        assert model_hash(load_config(_ur5_task_with(tmp_path / str(k), edit)).structure) == shipped
    heavier = _ur5_task_with(tmp_path / "m", lambda u: u.replace('<mass value="3.7"/>', '<mass value="3.8"/>', 1))
    assert model_hash(load_config(heavier).structure) != shipped


def test_the_urdf_gives_the_link_damping_and_the_actuators_effort_limits_where_the_config_is_silent(tmp_path):
    from codegen.config import load_config

    damped = lambda u: u.replace('<limit lower="-6.2832"', '<dynamics damping="0.7"/><limit lower="-6.2832"', 1)
    silent = lambda c: c.replace('{ name = "joint1", k = 3.0e4, t = 0.13, f = 2.0, c = 0.02 }',
                                 '{ name = "joint1", k = 3.0e4, t = 0.13, f = 2.0 }') + "\n[actuators]\nlag = 1e-4\n"
    config = load_config(_ur5_task_with(tmp_path, damped, silent))
    values = dict(zip(config.robot.param_names, config.plant))
    assert values["c1"] == 0.7 and values["c2"] == 0.02
    assert config.actuators.tau_max == (150.0,) * 6  # the effort="150" of each of the file's joints
    assert any("c1 = 0.7" in n for n in config.notes) and any("effort limits" in n for n in config.notes)
    # Given in the config, the config's values hold, and nothing is noted.
    config = load_config(_ur5_task_with(tmp_path, damped, lambda c: c + "\n[actuators]\ntau_max = 30.0\n"))
    assert dict(zip(config.robot.param_names, config.plant))["c1"] == 0.02
    assert config.actuators.tau_max == (30.0,) * 6 and config.notes == ()


def test_a_link_damping_the_urdf_does_not_give_is_still_asked_for(tmp_path):
    from codegen.config import ConfigError, load_config

    silent = lambda c: c.replace('{ name = "joint1", k = 3.0e4, t = 0.13, f = 2.0, c = 0.02 }',
                                 '{ name = "joint1", k = 3.0e4, t = 0.13, f = 2.0 }')
    with pytest.raises(ConfigError, match=r"\[plant.joints\[0\].c\] is missing"):
        load_config(_ur5_task_with(tmp_path, config_edit=silent))


@pytest.mark.parametrize("edit,message", [
    (lambda u: u.replace('<limit lower="-6.2832" upper="6.2832"', '<limit lower="-0.1" upper="0.1"', 1),
     r"joint 1 \(joint1\) leaves its URDF position limit \[-0.1, 0.1\] rad at t=0\.5[23] s \(0\.10"),
    (lambda u: u.replace('velocity="3.15"', 'velocity="0.15"', 1),
     r"joint 1 \(joint1\) leaves its URDF speed limit 0.15 rad/s at t=0\.00 s \(0\.2 rad/s\)"),
])
def test_a_motion_beyond_a_joint_limit_is_refused_before_it_is_simulated(tmp_path, ur5_library, edit, message):
    """The base sweeps 0.2 sin(t) rad: a limit of 0.1 rad is crossed at asin(1/2) = 0.52 s, and one of
    0.15 rad/s at the start, and simulate says which joint, which limit and when, in one line, with exit 2. The
    limit is not in the model hash, so the shipped arm's library serves."""
    import subprocess
    import sys

    path = _ur5_task_with(tmp_path, edit)
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(path), "--out", str(tmp_path / "o"),
                           "--no-figure"], capture_output=True, text=True, cwd=URDF.parent.parent, timeout=600)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]) and "nothing was simulated" in lines[0], lines
    assert not (tmp_path / "o" / "trajectory.csv").exists()



def test_a_table_normal_of_the_wrong_sign_is_named_before_the_run(tmp_path, ur5_library):
    """With nz = +1 the table's normal points up, out of it: the model's push would pull. The start
    still puts the pad on the plane, but the flange, 10 cm up the tool, is then inside the
    'surface'. simulate names the surface and the normal, in one line, with exit 2."""
    import subprocess
    import sys

    from codegen.config import load_config
    from codegen.robots.urdf import flange_side
    from codegen.selection import coarse_motion

    config = load_config(URDF.parent / "ur5_table.toml")
    q0 = coarse_motion(config)[1][0]
    side = flange_side(config.robot, config.arm, config.surfaces, q0, np.array(config.plant))
    assert side == {0: pytest.approx(-0.10, abs=1e-3)}  # the right sign: the flange 10 cm above, outside
    flipped = _ur5_task_with(tmp_path, config_edit=lambda c: c.replace("nz = -1.0", "nz = 1.0"))
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(flipped), "--out", str(tmp_path / "o"),
                           "--no-figure"], capture_output=True, text=True, cwd=URDF.parent.parent, timeout=600)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "[plant.surfaces[0]] its normal points out of the surface" in lines[0], lines
    assert re.search(r"the flange \(tool0\) 0\.(09[5-9]|10)\d* m inside it", lines[0]), lines[0]


@pytest.mark.parametrize("surfaces", [("plane",), ("sphere",), ("cylinder", "plane")])
def test_the_recursive_J_and_J_dot_equal_those_by_AD(surfaces):
    """J from the joint axes and J'^T q' from the TCP's acceleration at q'' = 0 (plus the curvature
    of a sphere or a cylinder) against AD of phi and of J along q', at random states of the Panda
    with a TCP offset."""
    import dataclasses

    from codegen.dynamics import jdot_t_dq
    robot = urdf_arm(PANDA, PANDA_JOINTS, "tcp", surfaces, FINGERS, tcp=(0.01, -0.02, 0.1))
    assert robot.constraint_bias is not None and robot.constraint_gradient is not None
    by_ad = dataclasses.replace(robot, constraint_bias=None, constraint_gradient=None)
    q, dq, p = ca.SX.sym("q", robot.n), ca.SX.sym("dq", robot.n), ca.SX.sym("p", robot.n_p)
    f = ca.Function("f", [q, dq, p], [jdot_t_dq(robot, q, dq, p), jdot_t_dq(by_ad, q, dq, p),
                                      constraint_jacobian(robot, q, p), constraint_jacobian(by_ad, q, p)])
    rng = np.random.default_rng(3)
    for _ in range(100):
        pp = rng.normal(size=robot.n_p)
        bias, bias_ad, J, J_ad = f(rng.uniform(-np.pi, np.pi, robot.n), rng.normal(size=robot.n) * 2, pp)
        np.testing.assert_allclose(np.array(bias), np.array(bias_ad), rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(np.array(J), np.array(J_ad), rtol=1e-12, atol=1e-12)


def test_an_orientation_row_leaves_the_constraint_bias_to_AD():
    robot = urdf_arm(UR5, UR5_JOINTS, "tool0", ("plane", "normal"))
    assert robot.constraint_bias is None and robot.constraint_gradient is None


def test_a_models_own_inertials_are_pinocchios_on_the_urdf_edited_by_hand():
    """with_inertials' link3 (centre of mass and inertia) and link6 (mass), against Pinocchio on
    the UR5's text with the same numbers typed into its <inertial> elements."""
    given = (("link3", Inertial(com=(-0.2, 0.01, 0.03), inertia=(0.002, 0.0001, 0.0, 0.03, 0.0, 0.031))),
             ("link6", Inertial(mass=0.3)))
    robot = urdf_arm(with_inertials(dynamics_only(UR5), given), UR5_JOINTS, "tool0", ("plane",))
    by_hand = (UR5.replace('<origin xyz="-0.24225 0 0.0265" rpy="0 0 0"/>', '<origin xyz="-0.2 0.01 0.03" rpy="0 0 0"/>')
               .replace('<inertia ixx="0.001864" ixy="0" ixz="0" iyy="0.0307684267" iyz="0" izz="0.0307684267"/>',
                        '<inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.03" iyz="0" izz="0.031"/>')
               .replace('<mass value="0.1879"/>', '<mass value="0.3"/>'))
    assert by_hand.count("0.0001") == 1 and '<mass value="0.3"/>' in by_hand
    model, data, _ = _pinocchio(by_hand)
    plain, plain_data, _ = _pinocchio(UR5)
    f = _dynamics(robot)
    p = _params(robot, s1_nz=1.0)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, dq = rng.uniform(-np.pi, np.pi, robot.n), rng.normal(size=robot.n)
        M, h = (np.array(v) for v in f(q, dq, p))
        upper = pin.crba(model, data, q)
        np.testing.assert_allclose(M, np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(h.ravel(), pin.rnea(model, data, q, dq, np.zeros(robot.n)), rtol=0, atol=LIMIT)
        assert np.abs(M - pin.crba(plain, plain_data, q)).max() > 1e-3  # the edit moved M


def test_inertials_for_a_missing_link_or_without_mass_are_refused():
    with pytest.raises(ValueError, match=r"has no link 'lnk6' \(did you mean 'link6'\?\)"):
        with_inertials(dynamics_only(UR5), (("lnk6", Inertial(mass=1.0)),))
    with pytest.raises(ValueError, match=r"link 'tool0' has no <inertial>: give its mass and inertia"):
        with_inertials(dynamics_only(UR5), (("tool0", Inertial(mass=1.0)),))
    text = with_inertials(dynamics_only(UR5), (("tool0", Inertial(mass=0.5, inertia=(1e-3, 0, 0, 1e-3, 0, 1e-3))),))
    assert 'name="tool0">\n    <inertial>' in text and '<mass value="0.5" />' in text

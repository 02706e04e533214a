"""codegen.robots.recursive against numeric Pinocchio on random serial chains, and its refusals."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin  # the PyPI wheel `pin`, numeric only: the independent reference
import pytest

from codegen.robots.recursive import (NotSerial, crba, frame_acceleration_bias, frame_point, frame_point_gradient,
                                      frame_pose, rnea, serial_chain)
from codegen.robots.urdf import urdf_arm

LIMIT = 1e-10
GRAVITY = np.array([0.0, 0.0, -9.81])


def _f(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def _inertial(rng) -> str:
    A = rng.normal(size=(3, 3))
    I = A @ A.T * 0.05 + 0.01 * np.eye(3)
    return (f'<inertial><origin xyz="{_f(rng.normal(scale=0.1, size=3))}" rpy="{_f(rng.uniform(-3, 3, 3))}"/>'
            f'<mass value="{rng.uniform(0.5, 3.0):.17g}"/>'
            f'<inertia ixx="{I[0, 0]:.17g}" ixy="{I[0, 1]:.17g}" ixz="{I[0, 2]:.17g}" iyy="{I[1, 1]:.17g}" '
            f'iyz="{I[1, 2]:.17g}" izz="{I[2, 2]:.17g}"/></inertial>')


def _joint(name, kind, parent, child, rng, axis) -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_f(rng.normal(scale=0.3, size=3))}" rpy="{_f(rng.uniform(-3, 3, 3))}"/>'
            + (f'<axis xyz="{_f(axis)}"/>' if axis is not None else "")
            + '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>')


# Each axis kind the chain reads: coordinate axes either way, a skewed one, URDF's default (x), a slide.
AXES = [("revolute", (0, 0, 1)), ("revolute", (0, -1, 0)), ("revolute", (0.3, -0.5, 0.8)),
        ("revolute", None), ("prismatic", (1, 0, 0)), ("revolute", (-1, 0, 0))]


def _random_chain(seed: int) -> tuple[str, tuple[str, ...]]:
    """A serial chain with every axis kind, a link without inertia, and bodies made of several links
    through fixed joints (one on the base, which does not move)."""
    rng = np.random.default_rng(seed)
    parts = ['<robot name="chain"><link name="base">' + _inertial(rng) + '</link>',
             '<link name="pedestal">' + _inertial(rng) + '</link>',
             _joint("pedestal_fix", "fixed", "base", "pedestal", rng, None)]
    parent = "pedestal"
    names = []
    for i, (kind, axis) in enumerate(AXES, 1):
        link = f"l{i}"
        parts.append(f'<link name="{link}">' + ("" if i == 2 else _inertial(rng)) + "</link>")
        parts.append(_joint(f"j{i}", kind, parent, link, rng, axis))
        names.append(f"j{i}")
        parent = link
        if i in (3, 6):  # a second link bolted on, and a third on it
            parts += [f'<link name="{link}_a">' + _inertial(rng) + "</link>",
                      _joint(f"{link}_fix_a", "fixed", link, f"{link}_a", rng, None),
                      f'<link name="{link}_b">' + _inertial(rng) + "</link>",
                      _joint(f"{link}_fix_b", "fixed", f"{link}_a", f"{link}_b", rng, None)]
    parts += ['<link name="tool"/>', _joint("tool_fix", "fixed", "l6_b", "tool", rng, None), "</robot>"]
    return "".join(parts), tuple(names)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_M_h_and_the_frame_pose_match_pinocchio_on_a_random_chain(seed):
    urdf, joints = _random_chain(seed)
    chain = serial_chain(urdf, joints, "tool")
    n = len(joints)
    q, dq, ddq, m = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n), ca.SX.sym("m")
    point = ca.SX(np.array([0.05, -0.02, 0.1]))
    f = ca.Function("f", [q, dq, ddq, m], [crba(chain, q, (m, point)),
                                          rnea(chain, q, dq, ddq, ca.SX(GRAVITY), (m, point)),
                                          frame_pose(chain, q)])
    model = pin.buildModelFromXML(urdf)
    model.gravity.linear = GRAVITY
    last = model.getJointId(joints[-1])
    model.inertias[last] += pin.Inertia(0.7, np.array([0.05, -0.02, 0.1]), np.zeros((3, 3)))
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(seed + 10)
    for _ in range(100):
        qq, dd, aa = rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n)
        M, tau, T = (np.array(v) for v in f(qq, dd, aa, 0.7))
        upper = pin.crba(model, data, qq)
        np.testing.assert_allclose(M, np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
        np.testing.assert_allclose(tau.ravel(), pin.rnea(model, data, qq, dd, aa), rtol=0, atol=LIMIT)
        pin.framesForwardKinematics(model, data, qq)
        np.testing.assert_allclose(T, data.oMf[fid].homogeneous, rtol=0, atol=LIMIT)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_frame_point_its_gradient_and_its_acceleration_bias_match_the_pose_and_AD(seed):
    """The frame's origin by Horner's rule against the pose's, (dx/dq)^T g against AD's, and
    g . J'(q, q') q' against AD of J along q', with a slide in the chain, a random g, and a gravity
    of any direction and size: the bias shares RNEA's forward pass and takes gravity out."""
    urdf, joints = _random_chain(seed)
    chain = serial_chain(urdf, joints, "tool")
    n = len(joints)
    q, dq, gravity, g = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("gravity", 3), ca.SX.sym("g", 3)
    x = frame_pose(chain, q)[:3, 3]
    J = ca.jacobian(x, q)
    f = ca.Function("f", [q, dq, gravity, g],
                    [frame_point(chain, q)[0], x, frame_point_gradient(chain, q, g), J.T @ g,
                     frame_acceleration_bias(chain, q, dq, gravity, g), ca.dot(g, ca.jtimes(J @ dq, q, dq))])
    rng = np.random.default_rng(seed)
    for _ in range(100):
        point, pose, grad, grad_ad, bias, bias_ad = (np.array(v) for v in f(
            rng.uniform(-np.pi, np.pi, n), rng.normal(size=n) * 2, rng.normal(size=3) * 10, rng.normal(size=3)))
        np.testing.assert_allclose(point, pose, rtol=0, atol=1e-14)
        np.testing.assert_allclose(grad, grad_ad, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(bias, bias_ad, rtol=1e-12, atol=1e-11)


def _branching() -> str:
    rng = np.random.default_rng(5)
    parts = ['<robot name="two"><link name="base">' + _inertial(rng) + "</link>"]
    for arm in ("a", "b"):
        parent = "base"
        for i in (1, 2):
            # a vendor's attribute, which the URDF parser adam reads with does not know
            parts += [f'<link name="{arm}{i}" vendor_colour="red">' + _inertial(rng) + "</link>",
                      _joint(f"{arm}_j{i}", "revolute", parent, f"{arm}{i}", rng, (0, 0, 1))]
            parent = f"{arm}{i}"
    parts += ['<link name="tool"/>', _joint("tool_fix", "fixed", "a2", "tool", rng, None), "</robot>"]
    return "".join(parts)


def test_a_tree_is_no_serial_chain_and_its_arm_falls_back_to_the_tree_algorithms(capfd, caplog):
    import logging
    caplog.set_level(logging.INFO, logger="codegen.robots.urdf")
    urdf = _branching()
    joints = ("a_j1", "a_j2", "b_j1", "b_j2")
    with pytest.raises(NotSerial, match="b_j1 does not follow a_j2"):
        serial_chain(urdf, joints, "tool")
    with pytest.raises(NotSerial, match="moves with joint b_j1, which is not among"):
        serial_chain(urdf, joints[:2], "tool")
    robot = urdf_arm(urdf, joints, "tool", ("plane",))
    assert capfd.readouterr().err == ""  # the parser's complaints are counted in the log instead
    said = [r.getMessage() for r in caplog.records]
    assert any("no serial chain" in m for m in said) and any("the URDF parser ignored 4" in m for m in said)
    q, dq, p = ca.SX.sym("q", 4), ca.SX.sym("dq", 4), ca.SX.sym("p", robot.n_p)
    f = ca.Function("f", [q, dq, p], [robot.mass_matrix(q, p), robot.bias(q, dq, p), robot.tool_pose(q)])
    values = dict.fromkeys(robot.param_names, 0.0)
    values.update(g=9.81, payload=0.7)
    pp = np.array([values[k] for k in robot.param_names])
    model = pin.buildModelFromXML(urdf)
    model.gravity.linear = GRAVITY
    frame = model.frames[model.getFrameId("tool")]
    model.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(0.7, np.zeros(3), np.zeros((3, 3))))
    data = model.createData()
    qq, dd = np.array([0.3, -0.7, 1.1, 0.4]), np.array([0.5, -1.2, 0.8, 2.0])
    M, h, T = (np.array(v) for v in f(qq, dd, pp))
    upper = pin.crba(model, data, qq)
    np.testing.assert_allclose(M, np.triu(upper) + np.triu(upper, 1).T, rtol=0, atol=LIMIT)
    np.testing.assert_allclose(h.ravel(), pin.rnea(model, data, qq, dd, np.zeros(4)), rtol=0, atol=LIMIT)
    pin.framesForwardKinematics(model, data, qq)
    np.testing.assert_allclose(T, data.oMf[model.getFrameId("tool")].homogeneous, rtol=0, atol=LIMIT)


def test_a_frame_off_the_last_joint_and_a_floating_joint_are_refused():
    urdf, joints = _random_chain(1)
    with pytest.raises(NotSerial, match="frame l3 does not move with the last joint j6"):
        serial_chain(urdf, joints, "l3")
    with pytest.raises(NotSerial, match="joint j2 is of type floating"):
        serial_chain(urdf.replace('name="j2" type="revolute"', 'name="j2" type="floating"'), joints, "tool")

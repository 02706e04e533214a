"""Spatial arms from URDF: the rigid bodies by recursion over the joints, each made flexible (1)-(3).

M(q), the Coriolis and gravity torques and the tool frame's pose are CasADi SX
from :mod:`codegen.robots.recursive` (Featherstone's RNEA and CRBA) for a serial
chain, and from adam-robotics' tree algorithms for joints that form none. Each
joint the task uses becomes a flexible joint with its own stiffness, motor
inertia and motor friction; the URDF's other joints are locked
(:func:`lock_joints`) and fold into the bodies. Contact surfaces act on the
TCP, the tool frame's origin or a point offset from it (:func:`attach_tool`),
in the base frame's coordinates (:data:`SURFACES`). As for the
planar chains, phi > 0 lies inside the surface and lambda > 0 is a push: the
constraint's force on the links is -J lambda.

The link inertias come from the URDF and are taken as known, and so is a tool
mounted on the tool frame (:func:`attach_tool`). What the model may get wrong
are the joints (k, T, F), gravity and an unmodelled payload, a point mass at
the contact frame's origin (the tool frame's, or the TCP's when one is set).
"""

from __future__ import annotations

import difflib
import logging
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import casadi as ca
import numpy as np

from codegen.robot import Robot
from codegen.robots import recursive

log = logging.getLogger(__name__)

JOINT_PARAMS = ("c", "k", "t", "f")  # link viscous friction, stiffness, motor inertia, motor friction


@dataclass(frozen=True)
class Surface:
    """A contact on the tool frame: rows of phi(position, rotation, params) = 0."""

    name: str
    params: tuple[str, ...]
    rows: int
    phi: Callable[[ca.SX, ca.SX, dict], list]
    doc: str
    touches: bool = True  # the TCP on a surface, where a contact model applies; False for an orientation


def _unit(v: ca.SX) -> ca.SX:
    return v / ca.norm_2(v)


def _vec(p: dict, *keys: str) -> ca.SX:
    return ca.vertcat(*(p[k] for k in keys))


def _plane(x, R, p):
    return [ca.dot(_unit(_vec(p, "nx", "ny", "nz")), x - _vec(p, "px", "py", "pz"))]


def _sphere(x, R, p):
    return [ca.norm_2(x - _vec(p, "cx", "cy", "cz")) - p["r"]]


def _cylinder(x, R, p):
    d = x - _vec(p, "ax", "ay", "az")
    u = _unit(_vec(p, "ux", "uy", "uz"))
    return [ca.norm_2(d - ca.dot(d, u) * u) - p["r"]]


def _normal(x, R, p):
    n = _unit(_vec(p, "nx", "ny", "nz"))
    return [ca.dot(R[:, 0], n), ca.dot(R[:, 1], n)]


SURFACES = {s.name: s for s in (
    Surface("plane", ("px", "py", "pz", "nx", "ny", "nz"), 1, _plane,
            "the TCP on the plane through p; n points into the surface, the way the "
            "tool pushes (down, (0, 0, -1), for a table below it)"),
    Surface("sphere", ("cx", "cy", "cz", "r"), 1, _sphere,
            "the TCP on the sphere of radius r about c, pushing outwards (inside a bowl)"),
    Surface("cylinder", ("ax", "ay", "az", "ux", "uy", "uz", "r"), 1, _cylinder,
            "the TCP on the cylinder of radius r about the axis through a along u, "
            "pushing outwards (inside a pipe)"),
    Surface("normal", ("nx", "ny", "nz"), 2, _normal,
            "the tool's z axis along n (its x and y axes normal to n): two rows", touches=False),
)}


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _matrix_rpy(R: np.ndarray) -> np.ndarray:
    """URDF's roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-12:
        return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])
    return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])  # gimbal lock: yaw folded into roll


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def movable(root: ET.Element) -> list[str]:
    """The URDF's joints that move, in file order: the ``<robot>``'s own ``<joint>`` elements only
    (a ``<transmission>`` or a Gazebo block names joints too, and is no joint)."""
    return [j.get("name") for j in root.findall("joint") if j.get("type") != "fixed"]


def mimics(root: ET.Element) -> dict[str, str]:
    """Each ``<mimic>`` joint of the URDF and the joint it follows (a gripper's second finger)."""
    return {j.get("name"): m.get("joint") for j in root.findall("joint") if (m := j.find("mimic")) is not None}


# What a URDF says that the rigid-body dynamics do not read: a joint's limits, its damping and
# friction, its safety and calibration data, and the vendor's ROS and Gazebo blocks.
_NOT_DYNAMICS = ("limit", "dynamics", "safety_controller", "calibration")
_NOT_ROBOT = ("transmission", "gazebo")


@dataclass(frozen=True)
class JointLimits:
    """What a joint's ``<limit>`` and ``<dynamics>`` say (None where the URDF is silent): the
    position range (rad, or m), the speed (rad/s) and effort (N m) limits, and the viscous
    damping (N m s/rad) and Coulomb friction (N m) of the joint."""

    name: str
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    damping: float | None = None
    friction: float | None = None


def joint_limits(urdf: str, joints: tuple[str, ...]) -> tuple[JointLimits, ...]:
    """Each of ``joints``' limits and dynamics as the URDF gives them. A continuous joint has no
    position range, whatever its ``<limit>`` says (the URDF specification)."""
    root = ET.fromstring(urdf)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    out = []
    for name in joints:
        joint = by_name.get(name)
        if joint is None:
            raise ValueError(f"joint {name!r} is not in the URDF: {_named([name], movable(root))}")
        values: dict[str, float | None] = {}
        for tag, keys in (("limit", ("lower", "upper", "velocity", "effort")), ("dynamics", ("damping", "friction"))):
            el = joint.find(tag)
            for key in keys:
                raw = el.get(key) if el is not None else None
                try:
                    values[key] = None if raw is None else float(raw)
                except ValueError:
                    raise ValueError(f"joint {name!r}: <{tag} {key}={raw!r}> is not a number") from None
        if joint.get("type") == "continuous":
            values["lower"] = values["upper"] = None
        out.append(JointLimits(name=name, **values))
    return tuple(out)


def dynamics_only(urdf: str) -> str:
    """The URDF without what its rigid-body dynamics do not read (:data:`_NOT_DYNAMICS` of each
    joint, the vendor's :data:`_NOT_ROBOT` blocks, comments and layout): the text whose bytes
    enter the model hash, so that a limit, a damping or a comment edited rebuilds nothing."""
    root = ET.fromstring(urdf)
    for tag in _NOT_ROBOT:
        for el in root.findall(tag):
            root.remove(el)
    for joint in root.findall("joint"):
        for tag in _NOT_DYNAMICS:
            for el in joint.findall(tag):
                joint.remove(el)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _closest(name: str, candidates: list[str]) -> str:
    match = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def _named(unknown: list[str], candidates: list[str]) -> str:
    """``unknown`` names, each with its closest candidate, then the candidates themselves."""
    return f"{', '.join(repr(u) + _closest(u, candidates) for u in unknown)}; its movable joints: {candidates}"


def lock_joints(urdf: str, locked: dict[str, float]) -> str:
    """The URDF with each joint of ``locked`` made fixed at its value (rad, or m if prismatic).

    The joint's motion at that value is folded into its origin, so the child
    link sits where the moving joint would put it.
    """
    root = ET.fromstring(urdf)
    joints = {j.get("name"): j for j in root.findall("joint")}
    unknown = sorted(set(locked) - set(joints))
    if unknown:
        raise ValueError(f"locked joints not in the URDF: {_named(unknown, movable(root))}")
    for name, value in locked.items():
        joint = joints[name]
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            raise ValueError(f"joint {name!r} is {kind}, not a revolute or prismatic joint to lock")
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        R = _rpy_matrix(np.array([float(v) for v in origin.get("rpy", "0 0 0").split()]))
        axis_el = joint.find("axis")
        axis = np.array([float(v) for v in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
        if kind == "prismatic":
            xyz = xyz + R @ (axis / np.linalg.norm(axis)) * value
        else:
            R = R @ _axis_rotation(axis, value)
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(float(v)) for v in _matrix_rpy(R)))
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
            for el in joint.findall(tag):
                joint.remove(el)
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class ToolBody:
    """A rigid tool fixed to the tool frame: its mass (kg), its centre of mass and its principal
    moments of inertia about it (kg m^2), both along the tool frame's axes."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]


@dataclass(frozen=True)
class Inertial:
    """A link's inertial as a model gives it in place of its URDF's: the mass (kg), the centre of
    mass (m, in the link frame) and the inertia about it (kg m^2: ixx, ixy, ixz, iyy, iyz, izz in
    the inertial frame, the URDF's <inertial><origin rpy>). None keeps the URDF's value."""

    mass: float | None = None
    com: tuple[float, float, float] | None = None
    inertia: tuple[float, float, float, float, float, float] | None = None


INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def with_inertials(urdf: str, links: tuple[tuple[str, Inertial], ...]) -> str:
    """The URDF with each named link's <inertial> values replaced (:class:`Inertial`); a link
    without one gets one at its frame, which then needs a mass and an inertia.

    Raises
    ------
    ValueError
        For a link the URDF does not have, or one without an inertial given no mass and inertia.
    """
    root = ET.fromstring(urdf)
    by_name = {el.get("name"): el for el in root.findall("link")}
    for name, given in links:
        link = by_name.get(name)
        if link is None:
            raise ValueError(f"has no link {name!r}{_closest(name, list(by_name))}")
        inertial = link.find("inertial")
        if inertial is None:
            if given.mass is None or given.inertia is None:
                raise ValueError(f"link {name!r} has no <inertial>: give its mass and inertia")
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", **dict.fromkeys(INERTIA_KEYS, "0"))
        for tag in ("origin", "mass", "inertia"):
            if inertial.find(tag) is None:
                ET.SubElement(inertial, tag, **({"xyz": "0 0 0"} if tag == "origin" else {}))
        if given.mass is not None:
            inertial.find("mass").set("value", repr(float(given.mass)))
        if given.com is not None:
            inertial.find("origin").set("xyz", " ".join(repr(float(v)) for v in given.com))
        if given.inertia is not None:
            for key, v in zip(INERTIA_KEYS, given.inertia):
                inertial.find("inertia").set(key, repr(float(v)))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def attach_tool(urdf: str, frame: str, body: ToolBody | None, tcp: tuple[float, float, float]) -> tuple[str, str]:
    """The URDF with ``body`` fixed to ``frame`` and a frame at ``tcp`` (m, in ``frame``), and that frame's name.

    The contact surfaces act on the returned frame: the point the tool touches
    with, not the flange it is mounted on. Without a body and with tcp = 0 the
    URDF is returned as it is, with ``frame``.
    """
    if body is None and not any(tcp):
        return urdf, frame
    root = ET.fromstring(urdf)
    links = [link.get("name") for link in root.findall("link")]
    if frame not in links:
        raise ValueError(f"tool frame {frame!r} is not a link of the URDF{_closest(frame, links)}; its links: {links}")

    def fixed(child: str, xyz) -> ET.Element:
        joint = ET.SubElement(root, "joint", name=f"{child}_fixed", type="fixed")
        ET.SubElement(joint, "parent", link=frame)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=" ".join(repr(float(v)) for v in xyz), rpy="0 0 0")
        return ET.SubElement(root, "link", name=child)

    if body is not None:
        inertial = ET.SubElement(fixed(f"{frame}_tool_body", (0, 0, 0)), "inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(v)) for v in body.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(body.mass)))
        ixx, iyy, izz = (repr(float(v)) for v in body.inertia)
        ET.SubElement(inertial, "inertia", ixx=ixx, iyy=iyy, izz=izz, ixy="0", ixz="0", iyz="0")
    tip = f"{frame}_tcp"
    fixed(tip, tcp)
    return ET.tostring(root, encoding="unicode"), tip


@dataclass(frozen=True)
class Arm:
    """What a structure takes from a URDF: its text (whose bytes enter the model hash), the joints
    the task uses in order, the tool frame, the joints locked, with their values, and the tool
    mounted on the tool frame with its contact point (:func:`attach_tool`)."""

    name: str
    urdf: str
    joints: tuple[str, ...]
    tool: str
    locked: tuple[tuple[str, float], ...] = ()
    tool_body: ToolBody | None = None
    tcp: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def robot(self, surfaces: tuple[str, ...]) -> Robot:
        return urdf_arm(self.urdf, self.joints, self.tool, surfaces, dict(self.locked), self.tool_body, self.tcp)


def param_names(n: int, surfaces: tuple[str, ...]) -> tuple[str, ...]:
    """c1..cn, k1.., t1.., f1.., g, payload, then s<k>_<param> per surface."""
    names = [f"{p}{j}" for p in JOINT_PARAMS for j in range(1, n + 1)] + ["g", "payload"]
    for k, s in enumerate(surfaces, 1):
        names += [f"s{k}_{q}" for q in SURFACES[s].params]
    return tuple(names)


@lru_cache(maxsize=None)
def _cached_arm(urdf: str, joints: tuple[str, ...], tool: str, surfaces: tuple[str, ...],
                locked: tuple[tuple[str, float], ...], tool_body: ToolBody | None,
                tcp: tuple[float, float, float]) -> Robot:
    return _build(urdf, joints, tool, surfaces, dict(locked), tool_body, tcp)


def urdf_arm(urdf: str, joints: tuple[str, ...], tool: str, surfaces: tuple[str, ...],
             locked: dict[str, float] | None = None, tool_body: ToolBody | None = None,
             tcp: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Robot:
    """The robot (1)-(3) of a URDF arm on ``joints``, with ``surfaces`` on frame ``tool`` (m = their rows).

    ``locked`` joints are fixed at their values first; the URDF's other
    non-fixed joints must be in ``joints`` or ``locked``. A ``tool_body`` and a
    ``tcp`` offset mount a tool on ``tool`` (:func:`attach_tool`); the surfaces
    and the robot's ``tool_pose`` are then the TCP's. Built once per arguments.
    """
    return _cached_arm(urdf, tuple(joints), tool, tuple(surfaces), tuple(sorted((locked or {}).items())),
                       tool_body, tuple(float(v) for v in tcp))


@contextmanager
def _quiet_parser():
    """urdf_parser_py's complaints about the tags and attributes it does not know, collected
    instead of written to stderr: vendor URDFs carry dozens (Gazebo, ROS, a vendor's
    ``<dynamics>`` extras), none of which the dynamics read."""
    from urdf_parser_py.xml_reflection import core
    ignored: list[str] = []
    previous, core.on_error = core.on_error, ignored.append
    try:
        yield ignored
    finally:
        core.on_error = previous


def _build(urdf: str, joints: tuple[str, ...], tool: str, surfaces: tuple[str, ...],
           locked: dict[str, float], tool_body: ToolBody | None, tcp: tuple[float, float, float]) -> Robot:
    unknown = [s for s in surfaces if s not in SURFACES]
    if unknown:
        raise ValueError(f"unknown surfaces {unknown}; known: {sorted(SURFACES)}")
    text, contact = attach_tool(lock_joints(urdf, locked), tool, tool_body, tcp)
    moving = movable(ET.fromstring(text))
    absent = [j for j in joints if j not in moving]
    if absent:
        raise ValueError(f"joints not among the URDF's movable ones: {_named(absent, moving)}")
    loose = sorted(set(moving) - set(joints))
    if loose:
        raise ValueError(f"joints neither used nor locked: {loose}")
    n = len(joints)
    names = param_names(n, surfaces)
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    p = ca.SX.sym("p", len(names))
    v = dict(zip(names, ca.vertsplit(p)))
    try:
        chain: recursive.SerialChain | None = recursive.serial_chain(text, joints, contact)
    except recursive.NotSerial as exc:
        log.info("the joints are no serial chain (%s): the dynamics come from adam's tree algorithms", exc)
        chain = None
        T, M, rigid = _tree_dynamics(text, joints, contact, q, dq, v)
        x = T[:3, 3]
    else:
        # The payload, a point mass at the contact frame's origin, rides on the last joint's body.
        payload = (v["payload"], ca.SX(chain.frame_p))
        T = recursive.frame_pose(chain, q)
        M = recursive.crba(chain, q, payload)
        gravity = ca.vertcat(0, 0, -v["g"])
        rigid = recursive.rnea(chain, q, dq, ca.SX.zeros(n), gravity, payload)
        x = recursive.frame_point(chain, q)[0]
    R = T[:3, :3]
    friction = ca.vertcat(*(v[f"c{j}"] for j in range(1, n + 1))) * dq
    h = rigid + friction
    rows, normals, biases, gradients = [], [], [], []
    # Each row's normal: the gradient of its phi in the TCP, taken at a free point and moved to the TCP.
    point = ca.SX.sym("x", 3)
    dx = (ca.jacobian(x, q) if chain is None else recursive.frame_jacobian(chain, q)) @ dq
    for k, s in enumerate(surfaces, 1):
        sp = {name: v[f"s{k}_{name}"] for name in SURFACES[s].params}
        rows += SURFACES[s].phi(x, R, sp)
        for row in SURFACES[s].phi(point, R, sp):
            H, grad = ca.hessian(row, point)
            normals.append(ca.substitute(grad, point, x))
            # J'^T q' of a row of the TCP alone: grad phi . x'' at q'' = 0, plus x'^T (d2 phi / dx2) x'.
            if chain is not None:
                biases.append(ca.substitute(recursive.frame_acceleration_bias(chain, q, dq, gravity, grad)
                                            + dx.T @ H @ dx, point, x))
                gradients.append(ca.substitute(recursive.frame_point_gradient(chain, q, grad), point, x))

    f_M = ca.Function("M", [q, p], [M], {"cse": True})
    f_h = ca.Function("h", [q, dq, p], [h], {"cse": True})
    f_phi = ca.Function("phi", [q, p], [ca.vertcat(*rows)], {"cse": True})
    f_T = ca.Function("tool", [q], [T], {"cse": True})
    f_x = ca.Function("tcp", [q], [x], {"cse": True})
    f_normals = ca.Function("normals", [q, p], [ca.horzcat(*normals)], {"cse": True})
    # A row of the tool's orientation ("normal") depends on R too: its J and J'^T q' are left to AD.
    touches = chain is not None and all(SURFACES[s].touches for s in surfaces)
    f_bias = ca.Function("bias", [q, dq, p], [ca.vertcat(*biases)], {"cse": True}) if touches else None
    f_J = ca.Function("J", [q, p], [ca.horzcat(*gradients)], {"cse": True}) if touches else None
    diag = {key: ca.Function(key, [p], [ca.vertcat(*(v[f"{key}{j}"] for j in range(1, n + 1)))])
            for key in ("k", "t", "f")}
    return Robot(
        name="urdf",
        n=n,
        m=len(rows),
        param_names=names,
        uncertain=tuple(x for x in names if x[0] in "ktf" and x[1:].isdigit()) + ("g", "payload"),
        link_friction=tuple(f"c{j}" for j in range(1, n + 1)),
        mass_matrix=lambda qq, pp: f_M(qq, pp),
        bias=lambda qq, dd, pp: f_h(qq, dd, pp),
        stiffness=lambda pp: diag["k"](pp),
        motor_inertia=lambda pp: diag["t"](pp),
        motor_friction=lambda pp: diag["f"](pp),
        constraint=lambda qq, pp: f_phi(qq, pp),
        tool_pose=lambda qq: f_T(qq),
        contact_point=lambda qq, pp: f_x(qq),
        surface_normals=lambda qq, pp: f_normals(qq, pp),
        constraint_bias=(lambda qq, dd, pp: f_bias(qq, dd, pp)) if f_bias is not None else None,
        constraint_gradient=(lambda qq, pp: f_J(qq, pp)) if f_J is not None else None,
    )


def _tree_dynamics(text: str, joints: tuple[str, ...], contact: str, q: ca.SX, dq: ca.SX,
                   v: dict) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The contact frame's pose, M(q) and the Coriolis, gravity and payload torques by adam's
    algorithms for a kinematic tree, for joints that are no serial chain."""
    from adam.casadi import KinDynComputations

    H = ca.SX.eye(4)
    # Gravity is a parameter: the gravity torques are linear in it, so adam computes them for 1 m/s^2.
    with _quiet_parser() as ignored:
        kin = KinDynComputations(text, list(joints), gravity=np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]))
    if ignored:
        log.info("the URDF parser ignored %d tags or attributes it does not know (vendor, Gazebo and ROS "
                 "extensions), the first: %s", len(ignored), ignored[0])
    T = kin.forward_kinematics(contact, H, q)
    Jv = ca.jacobian(T[:3, 3], q)
    # The payload, a point mass m at the contact frame's origin: M += m Jv^T Jv, its Coriolis
    # torques m Jv^T Jv' q', and its weight m g dz/dq.
    M = kin.mass_matrix(H, q)[6:, 6:] + v["payload"] * (Jv.T @ Jv)
    coriolis = (kin.coriolis_term(H, q, ca.SX.zeros(6), dq)[6:]
                + v["payload"] * (Jv.T @ ca.jtimes(Jv @ dq, q, dq)))
    gravity = v["g"] * (kin.gravity_term(H, q)[6:] + v["payload"] * Jv[2, :].T)
    return T, M, coriolis + gravity


def flange_side(robot: Robot, arm: Arm, surfaces: tuple[str, ...], q: np.ndarray, p: np.ndarray) -> dict[int, float]:
    """Each point surface's phi at the tool frame's origin (the flange), at ``q``, by its index
    in ``surfaces``, for a TCP offset from the flange (none without one). The tool reaches the surface from outside it, so the flange
    lies on its free side, phi < 0, when the TCP is on it: phi > 0 there says the surface's
    normal points the wrong way (out of it, not the way the tool pushes)."""
    if not any(arm.tcp):
        return {}
    T = np.array(_tool_pose(robot)(q))
    R, x = T[:3, :3], T[:3, 3]
    flange = x - R @ np.array(arm.tcp)
    values = dict(zip(robot.param_names, p))
    out = {}
    for k, s in enumerate(surfaces):
        if SURFACES[s].touches:
            sp = {name: values[f"s{k + 1}_{name}"] for name in SURFACES[s].params}
            out[k] = float(SURFACES[s].phi(ca.DM(flange), ca.DM(R), sp)[0])
    return out


def _tool_pose(robot: Robot) -> ca.Function:
    q = ca.SX.sym("q", robot.n)
    return ca.Function("tool", [q], [robot.tool_pose(q)])

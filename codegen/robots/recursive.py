"""A serial arm's rigid-body dynamics by recursion over its joints, in CasADi SX.

Featherstone, *Rigid Body Dynamics Algorithms* (2008): the recursive Newton-Euler
algorithm (RNEA, sec. 5.3) for the bias torques h(q, q') and the composite-rigid-body
algorithm (CRBA, sec. 6.2) for M(q), written with 3 x 3 rotations and 3-vectors in each
body's own frame rather than 6 x 6 spatial matrices: a joint's rotation about its axis
costs a handful of products, and no product with a structural zero is formed. The
expressions are much smaller than those of a general tree algorithm, whose spatial
transforms CasADi multiplies out in full.

The chain is read from the URDF text that :mod:`codegen.robots.urdf` builds (joints
locked, tool attached): every link hangs from one of the ``joints`` through fixed joints
only, and those joints form one path from the root. Each body is the composite of the
links rigidly attached to it.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import casadi as ca
import numpy as np


def _rpy(rpy) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _origin(el: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    """An ``<origin>``'s rotation and translation (identity when absent)."""
    if el is None:
        return np.eye(3), np.zeros(3)
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in el.get("rpy", "0 0 0").split()])
    return _rpy(rpy), xyz


@dataclass(frozen=True)
class Body:
    """A rigid body in its joint's frame: mass, centre of mass, rotational inertia about the centre."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @staticmethod
    def of_link(link: ET.Element | None, R: np.ndarray, p: np.ndarray) -> "Body":
        """A URDF link's inertial, placed by (R, p) in the frame it is expressed in."""
        inertial = None if link is None else link.find("inertial")
        if inertial is None:
            return Body(0.0, np.zeros(3), np.zeros((3, 3)))
        Ri, pi = _origin(inertial.find("origin"))
        m = float(inertial.find("mass").get("value"))
        i = {k: float(inertial.find("inertia").get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]])
        Rc = R @ Ri
        return Body(m, R @ pi + p, Rc @ I @ Rc.T)

    def __add__(self, other: "Body") -> "Body":
        m = self.mass + other.mass
        if m == 0.0:
            return self
        c = (self.mass * self.com + other.mass * other.com) / m

        def shifted(b: Body) -> np.ndarray:
            d = b.com - c
            return b.inertia + b.mass * (d @ d * np.eye(3) - np.outer(d, d))

        return Body(m, c, shifted(self) + shifted(other))


@dataclass(frozen=True)
class Joint:
    """A moving joint: its frame's fixed placement in the previous joint's frame, its unit axis and
    type, and the body that moves with it."""

    name: str
    R: np.ndarray
    p: np.ndarray
    axis: np.ndarray
    revolute: bool
    body: Body


@dataclass(frozen=True)
class SerialChain:
    """The joints from the root outwards, and a named frame's fixed placement in the last joint's frame."""

    joints: tuple[Joint, ...]
    frame_R: np.ndarray
    frame_p: np.ndarray


class NotSerial(ValueError):
    """The URDF's moving joints do not form one path from its root."""


def serial_chain(urdf: str, joints: tuple[str, ...], frame: str) -> SerialChain:
    """The chain of ``joints`` (the URDF's moving joints, root outwards) with ``frame`` on the last."""
    root = ET.fromstring(urdf)
    links = {ln.get("name"): ln for ln in root.findall("link")}
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    children: dict[str, list[ET.Element]] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    base = [name for name in links if name not in by_child]
    if len(base) != 1:
        raise NotSerial(f"the URDF has {len(base)} root links")

    def owner(link: str) -> tuple[str | None, np.ndarray, np.ndarray]:
        """The moving joint a link hangs from (None: the base) and the link's placement in its frame."""
        R, p = np.eye(3), np.zeros(3)
        while link in by_child:
            j = by_child[link]
            Rj, pj = _origin(j.find("origin"))
            if j.get("type") != "fixed":
                return j.get("name"), R, p
            R, p = Rj @ R, Rj @ p + pj
            link = j.find("parent").get("link")
        return None, R, p

    bodies = {name: Body(0.0, np.zeros(3), np.zeros((3, 3))) for name in joints}
    for name, link in links.items():
        j, R, p = owner(name)
        if j is None:
            continue
        if j not in bodies:
            raise NotSerial(f"link {name} moves with joint {j}, which is not among {joints}")
        bodies[j] = bodies[j] + Body.of_link(link, R, p)
    chain = []
    previous = None
    for name in joints:
        j = next(jt for jt in root.findall("joint") if jt.get("name") == name)
        parent = j.find("parent").get("link")
        up, R, p = owner(parent)
        if up != previous:
            raise NotSerial(f"joint {name} does not follow {previous} on one path from the root")
        Rj, pj = _origin(j.find("origin"))
        axis = np.array([float(v) for v in (j.find("axis").get("xyz") if j.find("axis") is not None
                                           else "1 0 0").split()])
        if j.get("type") not in ("revolute", "continuous", "prismatic"):
            raise NotSerial(f"joint {name} is of type {j.get('type')}")
        chain.append(Joint(name, R @ Rj, R @ pj + p, axis / np.linalg.norm(axis),
                           j.get("type") != "prismatic", bodies[name]))
        previous = name
    up, R, p = owner(frame)
    if up != previous:
        raise NotSerial(f"frame {frame} does not move with the last joint {previous}")
    return SerialChain(tuple(chain), R, p)


def _rotation(axis: np.ndarray, c: ca.SX, s: ca.SX) -> ca.SX:
    """R(axis, q) from cos q and sin q: an elementary rotation for a coordinate axis (the usual
    URDF joint, no product with 0 or 1), else Rodrigues' c I + s [k]x + (1 - c) k k^T."""
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) < 1e-15:
        s = s if axis[k] > 0 else -s
        i, j = (k + 1) % 3, (k + 2) % 3
        R = ca.SX.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R
    K = ca.SX(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return c * ca.SX.eye(3) + s * K + (1 - c) * ca.SX(np.outer(axis, axis))


class Turn:
    """Joint i's rotation in the previous joint's frame, R = R0 R(axis, q_i), applied to vectors
    one factor at a time: a coordinate axis's R(axis, q_i) turns one plane (four products of cos
    and sin), and the fixed R0 is skipped where it is the identity. ``T`` is R^T."""

    def __init__(self, joint: Joint, qi: ca.SX, transposed: bool = False):
        self.joint, self.qi, self.transposed = joint, qi, transposed
        self.R0 = None if np.array_equal(joint.R, np.eye(3)) else ca.SX(joint.R)
        self.plane: tuple[int, int, int] | None = None
        if joint.revolute:
            k = int(np.argmax(np.abs(joint.axis)))
            self.c, self.sin = ca.cos(qi), ca.sin(qi)
            if abs(abs(joint.axis[k]) - 1.0) < 1e-15:
                # sine of the turn about +e_k: the axis may point along -e_k
                self.s = self.sin if joint.axis[k] > 0 else -self.sin
                self.plane = ((k + 1) % 3, (k + 2) % 3, k)

    @property
    def T(self) -> "Turn":
        out = copy.copy(self)
        out.transposed = not self.transposed
        return out

    @property
    def matrix(self) -> ca.SX:
        """R itself (R^T if transposed), for products of rotations."""
        R = ca.SX(self.joint.R)
        if self.joint.revolute:
            R = R @ _rotation(self.joint.axis, self.c, self.sin)
        return R.T if self.transposed else R

    def _joint(self, v: ca.SX, sign: int) -> ca.SX:
        """R(axis, sign q_i) v."""
        if not self.joint.revolute:
            return v
        if self.plane is None:
            Rq = _rotation(self.joint.axis, self.c, self.sin)
            return (Rq.T if sign < 0 else Rq) @ v
        a, b, k = self.plane
        s = sign * self.s
        turned = {a: self.c * v[a] - s * v[b], b: s * v[a] + self.c * v[b], k: v[k]}
        return ca.vertcat(*(turned[r] for r in range(3)))

    def __matmul__(self, v: ca.SX) -> ca.SX:
        if self.transposed:
            return self._joint(v if self.R0 is None else self.R0.T @ v, -1)
        v = self._joint(v, 1)
        return v if self.R0 is None else self.R0 @ v


def _local(chain: SerialChain, q: ca.SX) -> list[tuple[Turn, ca.SX]]:
    """Each joint frame's rotation and origin in the previous one's: X_i = (R0_i R(axis_i, q_i), p0_i)."""
    out = []
    for i, j in enumerate(chain.joints):
        p = ca.SX(j.p) if j.revolute else ca.SX(j.p) + ca.SX(j.R @ j.axis) * q[i]
        out.append((Turn(j, q[i]), p))
    return out


def frame_pose(chain: SerialChain, q: ca.SX) -> ca.SX:
    """The frame's 4 x 4 pose in the root's frame."""
    R, p = ca.SX.eye(3), ca.SX.zeros(3)
    for Ri, pi in _local(chain, q):
        p, R = p + R @ pi, R @ Ri.matrix
    p, R = p + R @ ca.SX(chain.frame_p), R @ ca.SX(chain.frame_R)
    return ca.vertcat(ca.horzcat(R, p), ca.SX([[0, 0, 0, 1]]))


def frame_jacobian(chain: SerialChain, q: ca.SX) -> ca.SX:
    """dx/dq of the frame's origin x, 3 x n in the root's frame: column i is z_i x (x - o_i) for a
    hinge and z_i for a slide, z_i and o_i joint i's axis and origin (the products of
    :func:`frame_pose`, which CSE shares)."""
    R, p = ca.SX.eye(3), ca.SX.zeros(3)
    axes = []
    for j, (Ri, pi) in zip(chain.joints, _local(chain, q)):
        p, R = p + R @ pi, R @ Ri.matrix
        axes.append((R @ ca.SX(j.axis), p, j.revolute))
    x = p + R @ ca.SX(chain.frame_p)
    return ca.horzcat(*(ca.cross(z, x - o) if revolute else z for z, o, revolute in axes))


def _motions(chain: SerialChain, X: list[tuple[Turn, ca.SX]], dq: ca.SX, ddq: ca.SX | None,
             a0: ca.SX) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """Each joint frame's angular velocity w, angular acceleration w' and its origin's linear
    acceleration a, in its own frame: Newton-Euler's forward pass from a root accelerating at a0
    (``ddq`` None: q'' = 0)."""
    w, dw, a = ca.SX.zeros(3), ca.SX.zeros(3), a0
    out = []
    for i, (j, (R, p)) in enumerate(zip(chain.joints, X)):
        # the parent's motion, in this joint's frame
        a = R.T @ (a + ca.cross(dw, p) + ca.cross(w, ca.cross(w, p)))
        w_in, dw = R.T @ w, R.T @ dw
        z = ca.SX(j.axis)
        if j.revolute:
            w = w_in + z * dq[i]
            dw = dw + ca.cross(w_in, z * dq[i])
        else:
            w = w_in
            a = a + 2 * ca.cross(w, z * dq[i])
        if ddq is not None:
            if j.revolute:
                dw = dw + z * ddq[i]
            else:
                a = a + z * ddq[i]
        out.append((w, dw, a))
    return out


def frame_point(chain: SerialChain, q: ca.SX) -> tuple[ca.SX, list[ca.SX]]:
    """The frame's origin x in the root's frame and, for each joint i, x - o_i in joint i's own
    frame, by Horner's rule from the frame inwards (v = p_i + R_i v): no product of rotations."""
    v = ca.SX(chain.frame_p)
    arms: list[ca.SX] = []
    for R, p in reversed(_local(chain, q)):
        arms.insert(0, v)
        v = p + R @ v
    return v, arms


def _gradients_in_joint_frames(chain: SerialChain, q: ca.SX, grad: ca.SX) -> list[ca.SX]:
    """A root-frame vector in each joint's frame, R_i^T ... R_1^T grad, root outwards."""
    out = []
    for R, _ in _local(chain, q):
        grad = R.T @ grad
        out.append(grad)
    return out


def frame_point_gradient(chain: SerialChain, q: ca.SX, grad: ca.SX) -> ca.SX:
    """(dx/dq)^T grad, n x 1, for the frame's origin x and a root-frame vector grad: a hinge's entry
    is grad . (z_i x (x - o_i)) and a slide's grad . z_i, each taken in joint i's own frame."""
    _, arms = frame_point(chain, q)
    out = []
    for j, g, arm in zip(chain.joints, _gradients_in_joint_frames(chain, q, grad), arms):
        z = ca.SX(j.axis)
        out.append(ca.dot(g, ca.cross(z, arm)) if j.revolute else ca.dot(g, z))
    return ca.vertcat(*out)


def frame_acceleration_bias(chain: SerialChain, q: ca.SX, dq: ca.SX, gravity: ca.SX, grad: ca.SX) -> ca.SX:
    """grad . J'(q, q') q' for the frame's origin and a root-frame vector grad: grad along the
    origin's acceleration at q'' = 0 and no gravity. The forward pass is :func:`rnea`'s own at
    q'' = 0 (CSE shares it), whose accelerations are linear in the root's: a root accelerating
    at -gravity adds -gravity to the frame's, and grad . gravity takes it off again. grad is
    carried into the last joint's frame rather than the acceleration into the root's."""
    w, dw, a = _motions(chain, _local(chain, q), dq, ca.SX.zeros(len(chain.joints)), -gravity)[-1]
    c = ca.SX(chain.frame_p)
    g = _gradients_in_joint_frames(chain, q, grad)[-1]
    return ca.dot(g, a + ca.cross(dw, c) + ca.cross(w, ca.cross(w, c))) + ca.dot(grad, gravity)


def rnea(chain: SerialChain, q: ca.SX, dq: ca.SX, ddq: ca.SX, gravity: ca.SX,
         point_mass: tuple[ca.SX, ca.SX] | None = None) -> ca.SX:
    """tau = M(q) q'' + C(q, q') q' + G(q) by Newton-Euler (Featherstone sec. 5.3), in body frames.

    ``gravity`` is the 3-vector of the gravitational acceleration in the root's frame, entered
    as an upward acceleration of the root. ``point_mass = (m, c)`` adds a particle of mass m at
    c in the last joint's frame.
    """
    X = _local(chain, q)
    forces = []
    for i, (j, (w, dw, a)) in enumerate(zip(chain.joints, _motions(chain, X, dq, ddq, -gravity))):
        b = j.body
        c = ca.SX(b.com)
        a_c = a + ca.cross(dw, c) + ca.cross(w, ca.cross(w, c))
        f = b.mass * a_c
        n = ca.cross(c, f) + ca.SX(b.inertia) @ dw + ca.cross(w, ca.SX(b.inertia) @ w)
        if point_mass is not None and i == len(chain.joints) - 1:
            m, cp = point_mass
            fp = m * (a + ca.cross(dw, cp) + ca.cross(w, ca.cross(w, cp)))
            f, n = f + fp, n + ca.cross(cp, fp)
        forces.append((f, n))
    tau = [None] * len(chain.joints)
    f_out, n_out = ca.SX.zeros(3), ca.SX.zeros(3)
    for i in reversed(range(len(chain.joints))):
        f, n = forces[i]
        if i + 1 < len(chain.joints):
            R, p = X[i + 1]
            fc = R @ f_out
            f, n = f + fc, n + R @ n_out + ca.cross(p, fc)
        f_out, n_out = f, n
        z = ca.SX(chain.joints[i].axis)
        tau[i] = ca.dot(n if chain.joints[i].revolute else f, z)
    return ca.vertcat(*tau)


def crba(chain: SerialChain, q: ca.SX, point_mass: tuple[ca.SX, ca.SX] | None = None) -> ca.SX:
    """M(q) by composite rigid bodies (Featherstone sec. 6.2), in body frames.

    Each composite body i (joint i's body and all beyond it) is held as its mass m, first
    moment h = m c and rotational inertia I about joint i's origin; M_ij (j <= i) is the
    force of composite i under a unit acceleration of joint i, carried down to joint j.
    """
    X = _local(chain, q)
    nj = len(chain.joints)
    comp = []
    for i, j in enumerate(chain.joints):
        b = j.body
        c = b.com
        m, h = ca.SX(b.mass), ca.SX(b.mass * c)
        I = ca.SX(b.inertia + b.mass * (c @ c * np.eye(3) - np.outer(c, c)))
        if point_mass is not None and i == nj - 1:
            mp, cp = point_mass
            m, h = m + mp, h + mp * cp
            I = I + mp * (ca.dot(cp, cp) * ca.SX.eye(3) - cp @ cp.T)
        comp.append([m, h, I])
    for i in reversed(range(1, nj)):
        p = X[i][1]
        m, h, I = comp[i]
        # composite i moved into joint i-1's frame: h' = m p + R h, and I' about the new origin,
        # R I R^T - [p]x[Rh]x - [Rh]x[p]x - m [p]x[p]x with [a]x[b]x = b a^T - (a . b) 1, on one
        # triangle; R = R0 R(axis, q_i) is applied one factor at a time
        Rh, I_rot = _rotated(X[i][0], h, I)
        I_new = _symmetric(lambda a, b: I_rot[a, b] - (Rh[a] * p[b] + p[a] * Rh[b]) - m * (p[a] * p[b])
                           + (2 * ca.dot(p, Rh) + m * ca.dot(p, p) if a == b else 0))
        comp[i - 1] = [comp[i - 1][0] + m, comp[i - 1][1] + m * p + Rh, comp[i - 1][2] + I_new]
    M = ca.SX(nj, nj)
    for i in range(nj):
        m, h, I = comp[i]
        z = ca.SX(chain.joints[i].axis)
        # the spatial force of composite i under a unit acceleration of joint i, at joint i's origin
        if chain.joints[i].revolute:
            f, n = ca.cross(z, h), I @ z
        else:
            f, n = m * z, ca.cross(h, z)
        for k in range(i, -1, -1):
            zk = ca.SX(chain.joints[k].axis)
            M[i, k] = ca.dot(n if chain.joints[k].revolute else f, zk)
            M[k, i] = M[i, k]
            if k > 0:
                R, p = X[k]
                f = R @ f
                n = R @ n + ca.cross(p, f)
    return M


def _symmetric(entry) -> ca.SX:
    """The symmetric 3 x 3 matrix with lower-triangle entries ``entry(a, b)``, b <= a."""
    S = ca.SX(3, 3)
    for a in range(3):
        for b in range(a + 1):
            S[a, b] = S[b, a] = entry(a, b)
    return S


def _rotated(R: Turn, h: ca.SX, I: ca.SX) -> tuple[ca.SX, ca.SX]:
    """R h and R I R^T for a symmetric I, on one triangle: a coordinate axis's turn changes one
    plane of I (a handful of products of cos and sin), then the fixed R0 acts."""
    if R.plane is not None:
        a, b, k = R.plane
        c, s = R.c, R.s
        cc, ss, cs = c * c, s * s, c * s
        u = cs * I[a, b]
        plane = {(a, a): cc * I[a, a] - 2 * u + ss * I[b, b], (b, b): ss * I[a, a] + 2 * u + cc * I[b, b],
                 (b, a): cs * (I[a, a] - I[b, b]) + (cc - ss) * I[a, b],
                 (a, k): c * I[a, k] - s * I[b, k], (b, k): s * I[a, k] + c * I[b, k], (k, k): I[k, k]}
        I = _symmetric(lambda r, t: plane.get((r, t), plane.get((t, r))))
    elif R.joint.revolute:
        I = _similar(_rotation(R.joint.axis, R.c, R.sin), I)
    if R.R0 is not None:
        I = _similar(R.R0, I)
    return R @ h, I


def _similar(A: ca.SX, I: ca.SX) -> ca.SX:
    """A I A^T for a symmetric I, on one triangle."""
    T = A @ I
    return _symmetric(lambda r, t: ca.dot(T[r, :].T, A[t, :].T))

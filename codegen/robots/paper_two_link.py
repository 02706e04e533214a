"""The paper's two-link planar arm with its tip on a wall, eqs. (50)-(54), Fig. 3.

Angles are measured from the upward vertical (the gravity terms of h are
-c3 sin q1 - c4 sin(q1+q2)), and the wall is the vertical line x = a, with x
the horizontal tip coordinate l1 sin q1 + l2 sin(q1+q2).
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca

from codegen.robot import Robot


class Params(NamedTuple):
    """The Fig. 3 symbols, in the order of the parameter vector."""

    m1: ca.SX
    m2: ca.SX
    i1: ca.SX
    i2: ca.SX
    l1: ca.SX
    l2: ca.SX
    lc1: ca.SX
    lc2: ca.SX
    g: ca.SX
    k1: ca.SX
    k2: ca.SX
    t1: ca.SX
    t2: ca.SX
    f1: ca.SX
    f2: ca.SX
    a: ca.SX
    c5: ca.SX
    c6: ca.SX


def _unpack(p: ca.SX) -> Params:
    return Params(*ca.vertsplit(p))


def _sin_cos_12(q: ca.SX) -> tuple[ca.SX, ca.SX]:
    """sin(q1+q2) and cos(q1+q2) by the angle-sum identities.

    The generated code then needs the sines and cosines of q1 and q2 only: one
    libm sincos fewer per evaluation, in the controller and in each RK4 stage.
    """
    s1, c1, s2, c2 = ca.sin(q[0]), ca.cos(q[0]), ca.sin(q[1]), ca.cos(q[1])
    return s1 * c2 + c1 * s2, c1 * c2 - s1 * s2


def coefficients(p: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """c0 ... c4 below eq. (54)."""
    s = _unpack(p)
    c0 = s.m2 * s.l1 * s.lc2
    c1 = s.m1 * s.lc1**2 + s.i1 + s.m2 * s.l1**2 + s.m2 * s.lc2**2 + s.i2
    c2 = s.m2 * s.lc2**2 + s.i2
    c3 = s.g * (s.m1 * s.lc1 + s.m2 * s.l1)
    c4 = s.m2 * s.g * s.lc2
    return c0, c1, c2, c3, c4


def mass_matrix(q: ca.SX, p: ca.SX) -> ca.SX:
    """m11, m12, m22 of eqs. (50)-(51)."""
    c0, c1, c2, _, _ = coefficients(p)
    m11 = c1 + 2 * c0 * ca.cos(q[1])
    m12 = c2 + c0 * ca.cos(q[1])
    return ca.blockcat([[m11, m12], [m12, c2]])


def bias(q: ca.SX, dq: ca.SX, p: ca.SX) -> ca.SX:
    """h1, h2 of eqs. (50)-(51)."""
    s = _unpack(p)
    c0, _, _, c3, c4 = coefficients(p)
    s12, _ = _sin_cos_12(q)
    h1 = (-c0 * ca.sin(q[1]) * dq[1] * (2 * dq[0] + dq[1])
          - c3 * ca.sin(q[0]) - c4 * s12 + s.c5 * dq[0])
    h2 = c0 * ca.sin(q[1]) * dq[0] ** 2 - c4 * s12 + s.c6 * dq[1]
    return ca.vertcat(h1, h2)


def stiffness(p: ca.SX) -> ca.SX:
    """Diagonal of K: k1, k2."""
    s = _unpack(p)
    return ca.vertcat(s.k1, s.k2)


def motor_inertia(p: ca.SX) -> ca.SX:
    """Diagonal of T: t1, t2."""
    s = _unpack(p)
    return ca.vertcat(s.t1, s.t2)


def motor_friction(p: ca.SX) -> ca.SX:
    """Diagonal of F: f1, f2."""
    s = _unpack(p)
    return ca.vertcat(s.f1, s.f2)


def constraint(q: ca.SX, p: ca.SX) -> ca.SX:
    """phi(q) = l1 sin q1 + l2 sin(q1+q2) - a, eq. (54)."""
    s = _unpack(p)
    s12, _ = _sin_cos_12(q)
    return s.l1 * ca.sin(q[0]) + s.l2 * s12 - s.a


def tip(q: ca.SX, p: ca.SX) -> ca.SX:
    """The tip (x, z): x = l1 sin q1 + l2 sin(q1+q2) horizontal, z upward (Fig. 3)."""
    s = _unpack(p)
    s12, c12 = _sin_cos_12(q)
    return ca.vertcat(s.l1 * ca.sin(q[0]) + s.l2 * s12, s.l1 * ca.cos(q[0]) + s.l2 * c12)


def wall_normal(q: ca.SX, p: ca.SX) -> ca.SX:
    """d phi / d tip = (1, 0): the wall x = a is vertical."""
    return ca.SX([1.0, 0.0])


ROBOT = Robot(
    name="paper_two_link",
    n=2,
    m=1,
    param_names=Params._fields,
    # The paper perturbs these 16; link friction c5, c6 is taken as known.
    uncertain=Params._fields[:16],
    link_friction=("c5", "c6"),
    mass_matrix=mass_matrix,
    bias=bias,
    stiffness=stiffness,
    motor_inertia=motor_inertia,
    motor_friction=motor_friction,
    constraint=constraint,
    contact_point=tip,
    surface_normals=wall_normal,
)

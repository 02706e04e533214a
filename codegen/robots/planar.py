"""Planar serial chains of n revolute flexible joints, with contact surfaces on the tool.

Geometry as in the paper's Fig. 3: joint angles are relative, the absolute
angle of link i is phi_i = q_1 + ... + q_i, measured from the upward vertical,
and x is horizontal. M(q) comes from the link Jacobians,
M = sum_i m_i J_i^T J_i + I_i a_i^T a_i, and the Coriolis/centrifugal torques
from M by AD, C(q, q') q' = M'(q) q' - 1/2 d/dq (q'^T M q'), so that nothing is
differentiated by hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import casadi as ca

from codegen.robot import Robot

LINK_PARAMS = ("m", "l", "lc", "i", "c")   # mass, length, centre-of-mass distance, inertia, link friction
JOINT_PARAMS = ("k", "t", "f")             # stiffness, motor inertia, motor friction


@dataclass(frozen=True)
class Surface:
    """A contact constraint on the tool: phi(x_tip, z_tip, tool angle, params) = 0."""

    name: str
    params: tuple[str, ...]
    phi: Callable[[ca.SX, ca.SX, ca.SX, dict], ca.SX]
    doc: str
    touches: bool = True  # the tip on a curve, where a contact model applies; False for an orientation


SURFACES = {s.name: s for s in (
    Surface("line", ("angle", "offset"),
            lambda x, z, psi, p: ca.cos(p["angle"]) * x + ca.sin(p["angle"]) * z - p["offset"],
            "a wall: the tip on the line n.p = offset, n = (cos angle, sin angle) from the x axis"),
    Surface("circle", ("cx", "cz", "r"),
            lambda x, z, psi, p: ca.sqrt((x - p["cx"]) ** 2 + (z - p["cz"]) ** 2) - p["r"],
            "an arc: the tip on the circle of radius r about (cx, cz)"),
    Surface("orientation", ("angle",),
            lambda x, z, psi, p: psi - p["angle"],
            "the tool held at a fixed absolute angle (e.g. normal to a wall)", touches=False),
)}


def param_names(n: int, surfaces: tuple[str, ...]) -> tuple[str, ...]:
    """m1..mn, l1.., lc1.., i1.., c1.., k1.., t1.., f1.., g, then s<k>_<param> per surface."""
    names = [f"{p}{j}" for p in LINK_PARAMS + JOINT_PARAMS for j in range(1, n + 1)] + ["g"]
    for k, s in enumerate(surfaces, 1):
        names += [f"s{k}_{q}" for q in SURFACES[s].params]
    return tuple(names)


def _unpack(p: ca.SX, names: tuple[str, ...]) -> dict[str, ca.SX]:
    return dict(zip(names, ca.vertsplit(p)))


def _per_link(v: dict, key: str, n: int) -> list:
    return [v[f"{key}{j}"] for j in range(1, n + 1)]


@lru_cache(maxsize=None)
def planar_chain(n: int, surfaces: tuple[str, ...]) -> Robot:
    """The robot (1)-(3) for an n-link planar chain touching ``surfaces`` (m = len(surfaces))."""
    unknown = [s for s in surfaces if s not in SURFACES]
    if unknown:
        raise ValueError(f"unknown surfaces {unknown}; known: {sorted(SURFACES)}")
    names = param_names(n, surfaces)
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    p = ca.SX.sym("p", len(names))
    v = _unpack(p, names)
    m, l, lc, inertia, c = (_per_link(v, k, n) for k in LINK_PARAMS)
    phi_abs = [sum(ca.vertsplit(q)[: j + 1]) for j in range(n)]
    s_abs = [ca.sin(a) for a in phi_abs]
    c_abs = [ca.cos(a) for a in phi_abs]

    M = ca.SX(n, n)
    V = 0
    x_base, z_base = 0, 0
    for j in range(n):
        x_com, z_com = x_base + lc[j] * s_abs[j], z_base + lc[j] * c_abs[j]
        Jv = ca.jacobian(ca.vertcat(x_com, z_com), q)
        a = ca.DM([[1.0] * (j + 1) + [0.0] * (n - j - 1)])
        M += m[j] * (Jv.T @ Jv) + inertia[j] * (a.T @ a)
        V += v["g"] * m[j] * z_com
        x_base, z_base = x_base + l[j] * s_abs[j], z_base + l[j] * c_abs[j]
    Mdq = M @ dq
    coriolis = ca.jtimes(Mdq, q, dq) - 0.5 * ca.gradient(dq.T @ Mdq, q)
    h = coriolis + ca.gradient(V, q) + ca.vertcat(*c) * dq

    constraints, normals = [], []
    # Each surface's normal: the gradient of its phi in the tip, taken at a free point and moved to the tip.
    point = ca.SX.sym("x", 2)
    for k, s in enumerate(surfaces, 1):
        sp = {name: v[f"s{k}_{name}"] for name in SURFACES[s].params}
        constraints.append(SURFACES[s].phi(x_base, z_base, phi_abs[-1], sp))
        grad = ca.gradient(SURFACES[s].phi(point[0], point[1], phi_abs[-1], sp), point)
        normals.append(ca.substitute(grad, point, ca.vertcat(x_base, z_base)))

    f_M = ca.Function("M", [q, p], [M], {"cse": True})
    f_h = ca.Function("h", [q, dq, p], [h], {"cse": True})
    f_phi = ca.Function("phi", [q, p], [ca.vertcat(*constraints)], {"cse": True})
    f_tip = ca.Function("tip", [q, p], [ca.vertcat(x_base, z_base)], {"cse": True})
    f_normals = ca.Function("normals", [q, p], [ca.horzcat(*normals)], {"cse": True})
    diag = {key: ca.Function(key, [p], [ca.vertcat(*_per_link(v, key, n))]) for key in JOINT_PARAMS}
    return Robot(
        name="planar",
        n=n,
        m=len(surfaces),
        param_names=names,
        # Link friction is taken as known, as c5, c6 are in the paper.
        uncertain=tuple(x for x in names if not (x.startswith("c") and x[1:].isdigit())),
        link_friction=tuple(f"c{k + 1}" for k in range(n)),
        mass_matrix=lambda qq, pp: f_M(qq, pp),
        bias=lambda qq, dd, pp: f_h(qq, dd, pp),
        stiffness=lambda pp: diag["k"](pp),
        motor_inertia=lambda pp: diag["t"](pp),
        motor_friction=lambda pp: diag["f"](pp),
        constraint=lambda qq, pp: f_phi(qq, pp),
        contact_point=lambda qq, pp: f_tip(qq, pp),
        surface_normals=lambda qq, pp: f_normals(qq, pp),
    )

"""The paper's two-link arm: an independent Lagrangian derivation in SymPy against eqs. (50)-(54)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from codegen.robots import paper_two_link as arm

t = sp.symbols("t")
m1, m2, i1, i2, l1, l2, lc1, lc2, g, c5, c6 = sp.symbols("m1 m2 i1 i2 l1 l2 lc1 lc2 g c5 c6", positive=True)
q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)


def lagrangian_lhs():
    """M q'' + h from Fig. 3's geometry: angles from the upward vertical, links as rods with inertia."""
    # Centres of mass, x horizontal (towards the wall), z up.
    x1, z1 = lc1 * sp.sin(q1), lc1 * sp.cos(q1)
    x2 = l1 * sp.sin(q1) + lc2 * sp.sin(q1 + q2)
    z2 = l1 * sp.cos(q1) + lc2 * sp.cos(q1 + q2)
    v2 = lambda x, z: sp.diff(x, t) ** 2 + sp.diff(z, t) ** 2  # noqa: E731
    kinetic = (m1 * v2(x1, z1) + i1 * sp.diff(q1, t) ** 2
               + m2 * v2(x2, z2) + i2 * (sp.diff(q1, t) + sp.diff(q2, t)) ** 2) / 2
    potential = g * (m1 * z1 + m2 * z2)
    rayleigh = (c5 * sp.diff(q1, t) ** 2 + c6 * sp.diff(q2, t) ** 2) / 2
    L = kinetic - potential
    return [sp.diff(sp.diff(L, sp.diff(q, t)), t) - sp.diff(L, q) + sp.diff(rayleigh, sp.diff(q, t))
            for q in (q1, q2)]


def paper_lhs():
    """m11 q1'' + m12 q2'' + h1 and m12 q1'' + m22 q2'' + h2, eqs. (50)-(51) as printed."""
    c0 = m2 * l1 * lc2
    c1 = m1 * lc1**2 + i1 + m2 * l1**2 + m2 * lc2**2 + i2
    c2 = m2 * lc2**2 + i2
    c3 = g * (m1 * lc1 + m2 * l1)
    c4 = m2 * g * lc2
    d1, d2 = sp.diff(q1, t), sp.diff(q2, t)
    dd1, dd2 = sp.diff(q1, t, 2), sp.diff(q2, t, 2)
    m11, m12, m22 = c1 + 2 * c0 * sp.cos(q2), c2 + c0 * sp.cos(q2), c2
    h1 = -c0 * sp.sin(q2) * d2 * (2 * d1 + d2) - c3 * sp.sin(q1) - c4 * sp.sin(q1 + q2) + c5 * d1
    h2 = c0 * sp.sin(q2) * d1**2 - c4 * sp.sin(q1 + q2) + c6 * d2
    return [m11 * dd1 + m12 * dd2 + h1, m12 * dd1 + m22 * dd2 + h2]


def test_lagrangian_equals_paper_closed_form():
    for derived, printed in zip(lagrangian_lhs(), paper_lhs()):
        assert sp.simplify(sp.expand_trig(derived - printed)) == 0


def test_codegen_model_matches_lagrangian_numerically():
    """The CasADi M(q), h(q, q') used by codegen, against the SymPy derivation at random states."""
    names = arm.Params._fields
    p_sym = ca.SX.sym("p", len(names))
    q_sym, dq_sym = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    f = ca.Function("f", [q_sym, dq_sym, p_sym],
                    [arm.mass_matrix(q_sym, p_sym), arm.bias(q_sym, dq_sym, p_sym)])
    Q1, Q2, D1, D2, A1, A2 = sp.symbols("Q1 Q2 D1 D2 A1 A2")
    subs = {sp.diff(q1, t, 2): A1, sp.diff(q2, t, 2): A2, sp.diff(q1, t): D1, sp.diff(q2, t): D2}
    lhs = [e.subs(subs).subs({q1: Q1, q2: Q2}) for e in lagrangian_lhs()]
    syms = [Q1, Q2, D1, D2, A1, A2, m1, m2, i1, i2, l1, l2, lc1, lc2, g, c5, c6]
    num = sp.lambdify(syms, lhs, "numpy")
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.uniform(0.2, 2.0, len(names))
        value = dict(zip(names, p))
        q, dq, ddq = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
        M, h = (np.array(v) for v in f(q, dq, p))
        want = np.array(num(*q, *dq, *ddq, *(value[k] for k in
                                             ("m1", "m2", "i1", "i2", "l1", "l2", "lc1", "lc2", "g", "c5", "c6"))))
        np.testing.assert_allclose(M @ ddq + h.ravel(), want, rtol=0, atol=1e-13)  # 2.8e-14 achieved


@pytest.mark.parametrize("q", [(0.4, 1.8), (0.1, 0.2), (-1.0, 2.5)])
def test_constraint_is_the_tip_on_the_wall(q):
    p = np.arange(1.0, 19.0)
    value = dict(zip(arm.Params._fields, p))
    got = float(ca.Function("phi", [ps := ca.SX.sym("p", 18)], [arm.constraint(ca.DM(q), ps)])(p))
    tip_x = value["l1"] * np.sin(q[0]) + value["l2"] * np.sin(q[0] + q[1])
    assert got == pytest.approx(tip_x - value["a"], rel=1e-14)

"""codegen.linalg's written-out solves against NumPy's LAPACK ones."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from codegen import linalg
from codegen import dynamics as dyn


def _f(n: int, k: int = 2) -> ca.Function:
    A, B = ca.SX.sym("A", n, n), ca.SX.sym("B", n, k)
    return ca.Function("f", [A, B], [linalg.solve(A, B), linalg.ldl_solve(A, B), linalg.det(A), linalg.adjugate(A)])


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_solves_and_det_match_lapack(n):
    rng = np.random.default_rng(n)
    f = _f(n)
    for _ in range(200):
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 2))
        G = rng.normal(size=(n, n))
        S = G @ G.T + 0.1 * np.eye(n)
        x, _, d, adj = (np.array(v) for v in f(A, B))
        cond = np.linalg.cond(A)
        np.testing.assert_allclose(x, np.linalg.solve(A, B), rtol=0, atol=1e-14 * cond * np.abs(x).max())
        np.testing.assert_allclose(d.item(), np.linalg.det(A), rtol=1e-12, atol=1e-14)
        if n <= linalg.EXPLICIT_MAX:
            np.testing.assert_allclose(adj, np.linalg.det(A) * np.linalg.inv(A), atol=1e-12 * max(1, np.abs(adj).max()))
        _, y, _, _ = (np.array(v) for v in f(S, B))
        np.testing.assert_allclose(y, np.linalg.solve(S, B), rtol=0,
                                   atol=1e-14 * np.linalg.cond(S) * np.abs(y).max())


def test_ldl_solve_reads_only_the_lower_triangle():
    """M's upper triangle may be an expression of its own; only one triangle enters."""
    rng = np.random.default_rng(0)
    f = _f(4)
    G = rng.normal(size=(4, 4))
    S = G @ G.T + np.eye(4)
    junk = S + np.triu(rng.normal(size=(4, 4)), 1)
    B = rng.normal(size=(4, 2))
    np.testing.assert_allclose(np.array(f(junk, B)[1]), np.linalg.solve(S, B), atol=1e-12)
    f3 = _f(3)
    np.testing.assert_allclose(np.array(f3(junk[:3, :3], B[:3])[1]), np.linalg.solve(S[:3, :3], B[:3]), atol=1e-12)


def test_solve_rejects_a_non_square_matrix():
    with pytest.raises(ValueError, match="square"):
        linalg.solve(ca.SX.sym("A", 2, 3), ca.SX.sym("b", 2))


def test_no_square_root_and_the_guards_det_is_the_solves():
    """No square root (CasADi's QR takes one per column from 4 x 4 on), and up to 3 x 3 the det
    the guards of Assumptions 2 and 3 test is the solve's own (CSE merges them: at most the
    output copy is extra)."""
    for n in (2, 3, 4):
        S = ca.SX.sym("S", n, n)
        spd = ca.Function("h", [S], [linalg.ldl_solve(S, ca.SX.eye(n))])
        assert ca.OP_SQRT not in [spd.instruction_id(k) for k in range(spd.n_instructions())], n
    for n in (2, 3):
        A, b = ca.SX.sym("A", n, n), ca.SX.sym("b", n, 3)
        alone = ca.Function("f", [A, b], [linalg.solve(A, b)], {"cse": True})
        both = ca.Function("g", [A, b], [linalg.solve(A, b), linalg.det(A)], {"cse": True})
        ops = [alone.instruction_id(k) for k in range(alone.n_instructions())]
        assert ca.OP_SQRT not in ops, n
        assert both.n_instructions() <= alone.n_instructions() + 1, n


def test_schur_complement_keeps_phi_ddot_at_an_lu_solves_accuracy():
    """The augmented solve of a 4-link chain by Schur complement (n + m > 3) against LAPACK's LU
    of [M J; J^T 0], with stiff joints (large spring torques for the wall to balance): q'' and
    lambda agree, and J^T q'' = c holds to 1e-15 of its scale. That is the refinement step's
    doing: without it, 3.2e-15 on these draws (4.5e-16 with it)."""
    from codegen.robots import FAMILIES
    robot = FAMILIES["planar"].build(4, ("line",))
    q, dq, th = (ca.SX.sym(s, 4) for s in ("q", "dq", "th"))
    p = ca.SX.sym("p", robot.n_p)
    ddq, lam = dyn.augmented_accelerations(robot, q, dq, th, p, ca.DM([0.0, 0.0]))
    M, h, J = robot.mass_matrix(q, p), robot.bias(q, dq, p), dyn.constraint_jacobian(robot, q, p)
    c = -dyn.jdot_t_dq(robot, q, dq, p)
    f = ca.Function("f", [q, dq, th, p], [ddq, lam, M, -h - robot.stiffness(p) * (q - th), J, c])
    rng = np.random.default_rng(1)
    stiff = [i for i, name in enumerate(robot.param_names) if name[0] == "k" and name[1:].isdigit()]
    worst = 0.0
    for _ in range(2000):
        pv = rng.uniform(0.2, 1.5, robot.n_p)
        pv[stiff] = rng.uniform(100, 1e4, len(stiff))
        args = rng.uniform(-2, 2, 4), rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4), pv
        a, l, Mv, fv, Jv, cv = (np.array(v) for v in f(*args))
        K = np.block([[Mv, Jv], [Jv.T, np.zeros((1, 1))]])
        sol = np.linalg.solve(K, np.concatenate([fv, cv]).ravel())
        np.testing.assert_allclose(np.concatenate([a, l]).ravel(), sol, rtol=0,
                                   atol=1e-13 * np.linalg.cond(K) * np.abs(sol).max())
        scale = np.abs(Jv).max() * np.abs(sol[:4]).max() + np.abs(cv).max()
        worst = max(worst, np.abs(Jv.T @ a - cv).max() / scale)
    assert worst <= 1e-15, worst


def _ops(f: ca.Function, op: int) -> int:
    return sum(f.instruction_id(k) == op for k in range(f.n_instructions()))


def test_reciprocal_has_the_bits_of_one_over_d_and_stays_one_division():
    """x * reciprocal(d) must not fold back into x / d (CasADi folds x * (1/d)), and 0.5 * (2/d) is 1/d exactly."""
    d, x, y = ca.SX.sym("d"), ca.SX.sym("x"), ca.SX.sym("y")
    r = linalg.reciprocal(d)
    f = ca.Function("f", [d, x, y], [r, x * r, y * r], {"cse": True})
    assert _ops(f, ca.OP_DIV) == 1
    assert _ops(ca.Function("g", [d, x, y], [x * (1 / d), y * (1 / d)], {"cse": True}), ca.OP_DIV) == 2
    rng = np.random.default_rng(3)
    for v in np.concatenate([rng.normal(size=500) * 10.0 ** rng.integers(-300, 300, 500), [1e-307, -3.0, 7.0]]):
        assert float(f(v, 1.0, 1.0)[0]) == 1.0 / v


def test_a_solve_divides_once_per_matrix():
    """Two solves with one 2 x 2 matrix share its det's reciprocal: one division in all."""
    A, B, C = ca.SX.sym("A", 2, 2), ca.SX.sym("B", 2), ca.SX.sym("C", 2)
    f = ca.Function("f", [A, B, C], [linalg.solve(A, B), linalg.solve(A, C)], {"cse": True})
    assert _ops(f, ca.OP_DIV) == 1


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_a_factored_spd_matrix_solves_and_gives_its_det(n):
    """One factorisation, several right-hand sides and det A, on the adjugate and the LDL^T paths."""
    A, B = ca.SX.sym("A", n, n), ca.SX.sym("B", n, 3)
    F = linalg.SPD(A)
    f = ca.Function("f", [A, B], [F.solve(B[:, 0]), F.solve(B[:, 1:]), F.det()])
    rng = np.random.default_rng(n)
    for _ in range(50):
        G = rng.normal(size=(n, n))
        S, Bv = G @ G.T + 0.1 * np.eye(n), rng.normal(size=(n, 3))
        x0, x12, d = (np.array(v) for v in f(S, Bv))
        tol = 1e-14 * np.linalg.cond(S)
        np.testing.assert_allclose(np.hstack([x0, x12]), np.linalg.solve(S, Bv), rtol=0,
                                   atol=tol * np.abs(np.linalg.solve(S, Bv)).max())
        assert d.item() == pytest.approx(np.linalg.det(S), rel=1e-12)

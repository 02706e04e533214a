"""Small dense solves written out for code generation.

CasADi's SX ``solve`` is explicit up to 3 x 3, and from 4 x 4 on factorises by
Gram-Schmidt QR: a square root and a division per column, with nothing shared
between two solves with one matrix. The systems of this model are small
(J_sigma is m x m, D is (n-m) x (n-m), M is n x n and the augmented system
n + m), so they are written out:

- up to 3 x 3, by the adjugate (cofactors over det), whose det the guards of
  Assumptions 2 and 3 test too (CSE merges the identical expressions);
- a larger symmetric positive definite matrix (M, and the S of D = K^-1 S) by LDL^T,
  without square roots, factored once for all its solves and its determinant (:class:`SPD`);
- anything else by CasADi's ``solve``.

The adjugate is Cramer's rule, which is backward stable for 2 x 2 and, in
practice, for 3 x 3 at the condition numbers the guards let through. Every
entry multiplies by one :func:`reciprocal` of det, so the generated code
divides once per matrix, not once per entry and solve.
"""

from __future__ import annotations

import casadi as ca

EXPLICIT_MAX = 3  # the largest size solved by the adjugate


def reciprocal(d: ca.SX) -> ca.SX:
    """1/d as a factor that stays one: x * reciprocal(d) is a multiplication.

    CasADi rewrites x * (1/d) as x / d, so k products with one reciprocal
    become k divisions, each some 14 cycles on the critical path where a
    multiplication takes 4. 2/d is not a reciprocal to CasADi, and halving it
    is exact: 0.5 * (2/d) has the bits of 1/d wherever 2/d neither overflows
    nor is subnormal (|d| between about 2e-308 and 9e307 in double).
    """
    return 0.5 * (2 / d)


def _minor(A: ca.SX, i: int, j: int) -> ca.SX:
    keep_r = [r for r in range(A.shape[0]) if r != i]
    keep_c = [c for c in range(A.shape[1]) if c != j]
    return A[keep_r, keep_c]


def _det_small(A: ca.SX) -> ca.SX:
    n = A.shape[0]
    if n == 1:
        return A[0, 0]
    if n == 2:
        return A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return sum((A[0, j] * (-1) ** j * _det_small(_minor(A, 0, j)) for j in range(1, n)),
               A[0, 0] * _det_small(_minor(A, 0, 0)))


def det(A: ca.SX) -> ca.SX:
    """det A, by cofactors up to 3 x 3 (the expression :func:`solve` divides by)."""
    return _det_small(A) if A.shape[0] <= EXPLICIT_MAX else ca.det(A)


def adjugate(A: ca.SX, symmetric: bool = False) -> ca.SX:
    """adj A = det(A) A^-1, for n <= 3; a symmetric A's adjugate is built from its lower triangle."""
    n = A.shape[0]
    if n == 1:
        return ca.SX.ones(1, 1)
    adj = ca.SX(n, n)
    for i in range(n):
        for j in range(i if symmetric else 0, n):
            adj[j, i] = (-1) ** (i + j) * _det_small(_minor(A, i, j))
            if symmetric:
                adj[i, j] = adj[j, i]
    return adj


def solve(A: ca.SX, B: ca.SX) -> ca.SX:
    """A^-1 B for a square, invertible A."""
    n = A.shape[0]
    if n != A.shape[1]:
        raise ValueError(f"solve: A must be square, got {A.shape}")
    if n > EXPLICIT_MAX:
        return ca.solve(A, B)
    return adjugate(A) @ B * reciprocal(det(A))


class SPD:
    """A symmetric positive definite A (only its lower triangle is read), factored once for any
    number of solves and its determinant: by the adjugate up to 3 x 3, else as A = L diag(d) L^T,
    with n divisions and no square roots."""

    def __init__(self, A: ca.SX):
        n = self.n = A.shape[0]
        if n <= EXPLICIT_MAX:
            S = ca.tril(A) + ca.tril(A, False).T
            self.adj, self.det_A = adjugate(S, symmetric=True), det(S)
            return
        L = ca.SX.eye(n)
        d: list[ca.SX] = []
        d_inv: list[ca.SX] = []
        for j in range(n):
            dj = A[j, j] - sum((L[j, k] ** 2 * d[k] for k in range(j)), ca.SX(0))
            d.append(dj)
            d_inv.append(reciprocal(dj))
            for i in range(j + 1, n):
                L[i, j] = (A[i, j] - sum((L[i, k] * L[j, k] * d[k] for k in range(j)), ca.SX(0))) * d_inv[j]
        self.L, self.d, self.d_inv = L, d, d_inv

    def solve(self, B: ca.SX) -> ca.SX:
        """A^-1 B."""
        n = self.n
        if n <= EXPLICIT_MAX:
            return self.adj @ B * reciprocal(self.det_A)
        L, d_inv = self.L, self.d_inv
        rows = [B[i, :] for i in range(n)]
        for i in range(n):  # L y = b
            rows[i] = rows[i] - sum((L[i, k] * rows[k] for k in range(i)), ca.SX.zeros(1, B.shape[1]))
        for i in range(n):  # D z = y
            rows[i] = rows[i] * d_inv[i]
        for i in reversed(range(n)):  # L^T x = z
            rows[i] = rows[i] - sum((L[k, i] * rows[k] for k in range(i + 1, n)), ca.SX.zeros(1, B.shape[1]))
        return ca.vertcat(*rows)

    def det(self) -> ca.SX:
        """det A: the adjugate's det, or the product of the pivots d."""
        if self.n <= EXPLICIT_MAX:
            return self.det_A
        out = self.d[0]
        for dj in self.d[1:]:
            out = out * dj
        return out


def ldl_solve(A: ca.SX, B: ca.SX) -> ca.SX:
    """A^-1 B for a symmetric positive definite A (only its lower triangle is read): :class:`SPD`."""
    return SPD(A).solve(B)

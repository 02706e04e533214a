"""Symbolic dynamics of a constrained flexible-joint robot, eqs. (1)-(3), (8)-(12).

Every function takes a :class:`~codegen.robot.Robot` and symbolic arguments and
returns CasADi SX expressions. The same functions build the true plant (with
the plant's parameter vector) and the controller's model (with the model's).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from codegen import linalg
from codegen.layout import plant_state_layout
from codegen.robot import Robot


def constraint_jacobian(robot: Robot, q: ca.SX, p: ca.SX) -> ca.SX:
    """J(q) = (dphi/dq)^T, n x m, by AD (3), or the robot's own ``constraint_gradient``."""
    if robot.constraint_gradient is not None:
        return robot.constraint_gradient(q, p)
    return ca.jacobian(robot.constraint(q, p), q).T


def jdot_t_dq(robot: Robot, q: ca.SX, dq: ca.SX, p: ca.SX) -> ca.SX:
    """J'^T q', the velocity term of phi'' = J^T q'' + J'^T q' (10), by AD.

    ``q`` must be a symbol; ``dq`` may be any expression, also one of q (the
    law's estimated velocity is one: the observer corrects it by q - q_hat).
    A robot's own ``constraint_bias`` is taken where it has one.
    """
    if robot.constraint_bias is not None:
        return robot.constraint_bias(q, dq, p)
    J = constraint_jacobian(robot, q, p)
    # With v a symbol independent of q, d/dq (J^T v) . v = (d/dt J^T) v; differentiating
    # J^T dq itself would add J^T (d dq/dq) dq wherever dq depends on q.
    v = ca.SX.sym("v", robot.n)
    return ca.substitute(ca.jtimes(J.T @ v, q, v), v, dq)


def split(v: ca.SX, idx: tuple[int, ...]) -> ca.SX:
    """Rows ``idx`` of ``v`` (the subscript nu in Z_nu)."""
    return v[list(idx), :]


def block(Z: ca.SX, rows: tuple[int, ...], cols: tuple[int, ...]) -> ca.SX:
    """Z_{rows, cols}."""
    return Z[list(rows), list(cols)]


@dataclass(frozen=True)
class Split:
    """The joint split: alpha position-controlled, sigma force-controlled (0-based)."""

    alpha: tuple[int, ...]
    sigma: tuple[int, ...]

    @classmethod
    def from_sigma(cls, n: int, sigma: tuple[int, ...]) -> "Split":
        alpha = tuple(j for j in range(n) if j not in sigma)
        return cls(alpha=alpha, sigma=tuple(sigma))


def augmented_accelerations(robot: Robot, q, dq, theta, p, baumgarte) -> tuple[ca.SX, ca.SX]:
    """q'' and lambda from (1) and phi'' = 0, index-reduced with Baumgarte terms.

    Solves [M J; J^T 0] [q''; lambda] = [f; c] with f = -h - K (q - theta) and
    c = -J'^T q' - 2 a J^T q' - b^2 phi, ``baumgarte = (a, b)``; on the
    constraint manifold the extra terms vanish. By the Schur complement
    S = J^T M^-1 J: lambda = S^-1 (J^T M^-1 f - c), q'' = M^-1 (f - J lambda),
    two symmetric positive definite solves of sizes n and m.
    """
    M = robot.mass_matrix(q, p)
    h = robot.bias(q, dq, p)
    J = constraint_jacobian(robot, q, p)
    phi = robot.constraint(q, p)
    a, b = baumgarte[0], baumgarte[1]
    f = -h - robot.stiffness(p) * (q - theta)
    c = -jdot_t_dq(robot, q, dq, p) - 2 * a * (J.T @ dq) - b**2 * phi
    n, m = robot.n, robot.m
    if n + m <= linalg.EXPLICIT_MAX:
        sol = linalg.solve(ca.blockcat([[M, J], [J.T, ca.SX(m, m)]]), ca.vertcat(f, c))
        return sol[:n], sol[n:]
    X = linalg.ldl_solve(M, ca.horzcat(f, J))
    Minv_f, Minv_J = X[:, 0], X[:, 1:]
    S = J.T @ Minv_J
    lam = linalg.ldl_solve(S, J.T @ Minv_f - c)
    ddq = Minv_f - Minv_J @ lam
    # One refinement step on phi'' = 0: the subtraction above leaves J^T q'' - c at eps |M^-1 J lambda|,
    # which D amplifies through J_sigma^-1 (12); the correction brings it back to an LU solve's.
    dlam = linalg.ldl_solve(S, J.T @ ddq - c)
    return ddq - Minv_J @ dlam, lam + dlam


def motor_accelerations(robot: Robot, q, theta, dtheta, tau, p) -> ca.SX:
    """theta'' from T theta'' + F theta' - K (q - theta) = tau (2)."""
    T = robot.motor_inertia(p)
    F = robot.motor_friction(p)
    K = robot.stiffness(p)
    return (tau - F * dtheta + K * (q - theta)) * linalg.reciprocal(T)


def plant_rhs(robot: Robot, x, tau, p, baumgarte) -> ca.SX:
    """x' for the state x = [q; q'; theta; theta'] of (1)-(3)."""
    q, dq, theta, dtheta = plant_state_layout(robot.n).views(x)
    ddq, _ = augmented_accelerations(robot, q, dq, theta, p, baumgarte)
    ddtheta = motor_accelerations(robot, q, theta, dtheta, tau, p)
    return ca.vertcat(dq, ddq, dtheta, ddtheta)


def rk4(f, x, dt) -> ca.SX:
    """One classical Runge-Kutta step of x' = f(x)."""
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def sigma_accelerations(robot: Robot, sp: Split, q, dq, ddq_alpha, p) -> ca.SX:
    """q''_sigma = -J_sigma^-T (J'^T q' + J_alpha^T q''_alpha) (11)."""
    J = constraint_jacobian(robot, q, p)
    J_s, J_a = split(J, sp.sigma), split(J, sp.alpha)
    return -linalg.solve(J_s.T, jdot_t_dq(robot, q, dq, p) + J_a.T @ ddq_alpha)


def contact_force(robot: Robot, sp: Split, q, ddq, dq, theta, p) -> ca.SX:
    """lambda = -J_sigma^-1 [M_sigma q'' + h_sigma + K_sigma sigma (q_sigma - theta_sigma)] (8)."""
    M = robot.mass_matrix(q, p)
    h = robot.bias(q, dq, p)
    K = robot.stiffness(p)
    J_s = split(constraint_jacobian(robot, q, p), sp.sigma)
    s = list(sp.sigma)
    return -linalg.solve(J_s, M[s, :] @ ddq + h[s] + K[s] * (q[s] - theta[s]))


class ReducedInertia:
    """D(q) of (12) in factored form: D = K_alpha^-1 S, S = N^T M N.

    With X = J_sigma^-T J_alpha^T and N = [I; -X] (the link velocities that keep
    J^T q' = 0, alpha first), (12)'s K_alpha D = M_aa - M_as X - X^T M_sa + X^T M_ss X
    is the link inertia on the constraint's tangent space: symmetric positive definite
    wherever M is and J_sigma is regular. So D^-1 u = S^-1 (K_alpha u) and
    D^-T w = K_alpha S^-1 w take one LDL^T of S and no general solve, det D is
    S's pivots over prod K_alpha, and D itself is never formed.
    """

    def __init__(self, S: ca.SX, K_alpha: ca.SX):
        self.S, self.K_alpha = S, K_alpha
        self.factored = linalg.SPD(S)

    @property
    def matrix(self) -> ca.SX:
        """D itself, K_alpha^-1 S, for analyses that need its entries."""
        return ca.diag(linalg.reciprocal(self.K_alpha)) @ self.S

    def times(self, v: ca.SX) -> ca.SX:
        """D v."""
        return (self.S @ v) * linalg.reciprocal(self.K_alpha)

    def solve(self, u: ca.SX) -> ca.SX:
        """D^-1 u."""
        return self.factored.solve(self.K_alpha * u)

    def solve_T(self, w: ca.SX) -> ca.SX:
        """D^-T w."""
        return self.K_alpha * self.factored.solve(w)


def D_and_g(robot: Robot, sp: Split, q, dq, theta_sigma, p) -> tuple[ReducedInertia, ca.SX]:
    """D(q) and g(q, q', theta_sigma) of the reduced position dynamics (12)."""
    a, s = sp.alpha, sp.sigma
    M = robot.mass_matrix(q, p)
    h = robot.bias(q, dq, p)
    K = robot.stiffness(p)
    J = constraint_jacobian(robot, q, p)
    J_s, J_a = split(J, s), split(J, a)
    Jdq = jdot_t_dq(robot, q, dq, p)
    M_aa, M_as = block(M, a, a), block(M, a, s)
    M_sa, M_ss = block(M, s, a), block(M, s, s)
    K_aa_inv = ca.diag(linalg.reciprocal(split(K, a)))
    X = linalg.solve(J_s.T, J_a.T)
    # K_alpha D = M_aa + R + R^T with R = X^T (M_ss X / 2 - M_sa), built on one triangle so that S
    # is symmetric to the bit.
    R = X.T @ (0.5 * (M_ss @ X) - M_sa)
    na = len(a)
    S = ca.SX(na, na)
    for i in range(na):
        for j in range(i + 1):
            S[i, j] = S[j, i] = M_aa[i, j] + (R[i, j] + R[j, i])
    JsT_Jdq = linalg.solve(J_s.T, Jdq)
    inner = -M_ss @ JsT_Jdq + split(h, s) + split(K, s) * (split(q, s) - theta_sigma)
    g = K_aa_inv @ (-M_as @ JsT_Jdq + split(h, a) - J_a @ linalg.solve(J_s, inner)) + split(q, a)
    return ReducedInertia(S, split(K, a)), g


def guard_values(J: ca.SX, sp: Split, D: ReducedInertia, phi: ca.SX) -> ca.SX:
    """What the guards judge, in the order of :data:`codegen.layout.GUARDS` (Assumptions 2 and 3).

    |det J_sigma|, |det D|, max |phi|, then the two determinants without their scale:
    |det J_sigma| / prod_i |J_i| (J_i the i-th constraint's gradient over all n joints) and
    |det D| / prod_i |D_ii| = det S / prod_i S_ii (D = K_alpha^-1 S, :class:`ReducedInertia`).
    Both ratios lie in [0, 1] by Hadamard's inequality (S is positive definite), are 1 for
    decoupled rows, 0 at a loss of rank, and do not change with the joints' stiffness, the
    links' masses or the units of phi: one threshold serves a 2-link arm and a 7-DoF one,
    whose |det D| is some 1e-30. A 1 x 1 D has ratio 1: with J_sigma regular, D is never
    singular, and only the J ratio can fire. The divisions run one factor at a time, so
    neither product under- nor overflows; a zero norm or diagonal gives NaN, which the guard
    counts as failed.
    """
    J_s = split(J, sp.sigma)
    det_J, det_S = ca.fabs(linalg.det(J_s)), ca.fabs(D.factored.det())
    ratio_J, det_D, ratio_D = det_J, det_S, det_S
    for i in range(J.shape[1]):
        ratio_J = ratio_J / ca.norm_2(J[:, i])
    for i in range(D.S.shape[0]):
        det_D = det_D / ca.fabs(D.K_alpha[i])
        ratio_D = ratio_D / ca.fabs(D.S[i, i])
    return ca.vertcat(det_J, det_D, ca.mmax(ca.fabs(phi)), ratio_J, ratio_D)

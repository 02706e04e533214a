"""The robust position/force control law, eqs. (13)-(24) and (45)-(47).

All model quantities here are the controller's (the hats of the paper): they
are built from the robot evaluated at the model parameter vector ``p_model``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from codegen.dynamics import D_and_g, Split, constraint_jacobian, split
from codegen.layout import RHO_ALLOWED, RHO_SIGNALS, Layout
from codegen.robot import Robot


@dataclass(frozen=True)
class Gains:
    """Symbolic views of p_ctrl, sliced by :func:`codegen.layout.control_layout`."""

    K1: ca.SX
    K2: ca.SX
    K3: ca.SX
    K4: ca.SX
    K5: ca.SX
    eps: ca.SX
    rho: ca.SX
    P1: ca.SX
    Ac: ca.SX
    Bc: ca.SX
    Cc: ca.SX
    Dc: ca.SX
    guard: ca.SX
    tau_max: ca.SX

    @classmethod
    def unpack(cls, p_ctrl: ca.SX, layout: Layout) -> "Gains":
        views = {b.name: ca.reshape(p_ctrl[b.offset:b.stop], *b.shape) for b in layout.blocks}
        return cls(**views)


def B1(D_hat: ca.SX) -> ca.SX:
    """B1 = [0; D^-1] (19)."""
    na = D_hat.shape[0]
    return ca.vertcat(ca.SX(na, na), ca.solve(D_hat, ca.SX.eye(na)))


def rho_bound(i: int, coeffs: ca.SX, signals: dict[str, ca.SX]) -> ca.SX:
    """rho_{i+1} as a non-negative combination of signal norms (the user's bound, (20), (23), (25))."""
    terms = [coeffs[i, RHO_SIGNALS.index(s)] * (1 if s == "const" else ca.norm_2(signals[s]))
             for s in RHO_ALLOWED[i]]
    return sum(terms[1:], terms[0])


def theta_d_alpha(D_hat, g_hat, ddqd, e1, e2, r1, B1_, G: Gains, rho1) -> ca.SX:
    """theta^d_alpha = D (q''^d - K1 e1 - K2 e2) + g - B1^T P1 r1 rho1^2 / eps1 (18)."""
    return (D_hat @ (ddqd - G.K1 * e1 - G.K2 * e2) + g_hat
            - B1_.T @ G.P1 @ r1 * rho1**2 / G.eps[0])


def beta(B1_, r1, e3, G: Gains, rho2) -> ca.SX:
    """beta = -B1^T P1 r1 - K3 e3 - e3 rho2^2 / eps2 (22)."""
    return -B1_.T @ G.P1 @ r1 - G.K3 * e3 - e3 * rho2**2 / G.eps[1]


def tau_alpha(T_aa, F_aa, K_aa, q_a, theta_a, dtheta_a, e3, e4, G: Gains, rho3) -> ca.SX:
    """tau_alpha = T (-e3 - K4 e4 - e4 rho3^2/eps3) + F theta'_alpha - K (q_alpha - theta_alpha) (24)."""
    return T_aa * (-e3 - G.K4 * e4 - e4 * rho3**2 / G.eps[2]) + F_aa * dtheta_a - K_aa * (q_a - theta_a)


def theta_d_sigma(e5, q_s, G: Gains) -> ca.SX:
    """theta^d_sigma = K5 e5 + q_sigma (47)."""
    return G.K5 * e5 + q_s


def force_controller(xc, u, G: Gains) -> tuple[ca.SX, ca.SX]:
    """tau_sigma = Cc xc + Dc u and xc+ = Ac xc + Bc u, a discrete LTI law on u = -e6.

    The PID with filtered derivative is the special case the runtime builds;
    any linear law that keeps e6 bounded for plant (7) will do (Section 4).
    """
    return G.Cc @ xc + G.Dc @ u, G.Ac @ xc + G.Bc @ u


class Measurement(NamedTuple):
    """What the controller may measure: q, q', theta, theta', lambda (no accelerations)."""

    q: ca.SX
    dq: ca.SX
    theta: ca.SX
    dtheta: ca.SX
    lam: ca.SX


class Reference(NamedTuple):
    """Desired q_alpha with its first two derivatives, and desired lambda."""

    qd: ca.SX
    dqd: ca.SX
    ddqd: ca.SX
    lambda_d: ca.SX


# Status bits. The generated law sets the guard bits; the C API adds the others.
NONFINITE_INPUT = 1
NONFINITE_OUTPUT = 2
J_SIGMA_SINGULAR = 4      # Assumption 2
D_SINGULAR = 8            # Assumption 3
CONSTRAINT_RESIDUAL = 16
TAU_SATURATED = 32        # not fatal: the torque was clipped
EVAL_FAILED = 64
NONFINITE_STATE = 128     # simulation only: the plant state went non-finite
PLANT_J_SIGMA_SINGULAR = 256  # simulation only: the true plant's J_sigma (Assumption 2)
PLANT_D_SINGULAR = 512        # simulation only: the true plant's D (Assumption 3)


def guard_flags(J_sigma: ca.SX, D_hat: ca.SX, phi_hat: ca.SX, G: Gains) -> ca.SX:
    """Bits for a near-singular J_sigma or D and a large model residual, from p_ctrl thresholds."""
    det_J = ca.fabs(ca.det(J_sigma))
    det_D = ca.fabs(ca.det(D_hat))
    phi_off = ca.mmax(ca.fabs(phi_hat))
    # Comparisons are 0/1; products rather than && or ?: keep the C free of
    # float-to-bool conversions (clang -Wfloat-conversion).
    return (J_SIGMA_SINGULAR * (det_J < G.guard[0]) + D_SINGULAR * (det_D < G.guard[1])
            + CONSTRAINT_RESIDUAL * (G.guard[2] > 0) * (phi_off > G.guard[2]))


def saturate(tau: ca.SX, tau_max: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Clip each torque to +-tau_max (inf for no limit); the flag says whether any was clipped."""
    clipped = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
    return clipped, TAU_SATURATED * (ca.sum1(ca.fabs(tau) > tau_max) > 0)


@dataclass(frozen=True)
class ControlOutput:
    """What one sample of the control law produces."""

    flags: ca.SX
    tau: ca.SX
    xc_next: ca.SX
    theta_d: ca.SX
    rho: ca.SX
    beta: ca.SX
    e5: ca.SX
    e6: ca.SX


def control_law(robot: Robot, sp: Split, meas: Measurement, ref: Reference,
                xc: ca.SX, p_model: ca.SX, G: Gains) -> ControlOutput:
    """The whole controller of Fig. 2 for one sample, from measurements and references."""
    q, dq, theta, dtheta, lam = meas
    a, s = sp.alpha, sp.sigma
    q_a, dq_a, theta_a, dtheta_a = (split(v, a) for v in (q, dq, theta, dtheta))
    q_s, theta_s = split(q, s), split(theta, s)

    D_hat, g_hat = D_and_g(robot, sp, q, dq, theta_s, p_model)
    B1_ = B1(D_hat)

    e1 = q_a - ref.qd                                   # (13)
    e2 = dq_a - ref.dqd                                 # (14)
    r1 = ca.vertcat(e1, e2)                                # (15)
    signals = {"r1": r1, "dq": dq}
    rho1 = rho_bound(0, G.rho, signals)
    th_d_a = theta_d_alpha(D_hat, g_hat, ref.ddqd, e1, e2, r1, B1_, G, rho1)
    e3 = theta_a - th_d_a                                  # (16)
    signals["e3"] = e3
    rho2 = rho_bound(1, G.rho, signals)
    beta_ = beta(B1_, r1, e3, G, rho2)
    e4 = dtheta_a - beta_                                  # (17)
    signals["e4"] = e4
    rho3 = rho_bound(2, G.rho, signals)
    T_aa, F_aa, K_aa = (split(d(p_model), a) for d in
                        (robot.motor_inertia, robot.motor_friction, robot.stiffness))
    tau_a = tau_alpha(T_aa, F_aa, K_aa, q_a, theta_a, dtheta_a, e3, e4, G, rho3)

    e5 = lam - ref.lambda_d                             # (45)
    th_d_s = theta_d_sigma(e5, q_s, G)
    e6 = theta_s - th_d_s                                  # (46)
    tau_s, xc_next = force_controller(xc, -e6, G)

    tau = ca.SX(robot.n, 1)
    tau[list(a)] = tau_a
    tau[list(s)] = tau_s
    tau, saturated = saturate(tau, G.tau_max)
    theta_d = ca.SX(robot.n, 1)
    theta_d[list(a)] = th_d_a
    theta_d[list(s)] = th_d_s
    J_s = split(constraint_jacobian(robot, q, p_model), s)
    flags = guard_flags(J_s, D_hat, robot.constraint(q, p_model), G) + saturated
    return ControlOutput(flags=flags, tau=tau, xc_next=xc_next, theta_d=theta_d,
                         rho=ca.vertcat(rho1, rho2, rho3), beta=beta_, e5=e5, e6=e6)

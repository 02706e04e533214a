"""The true plant's contact with its surfaces: compliant normal forces and tangential friction.

The controller's model keeps the paper's rigid, frictionless constraint (3): the
difference is the constraint uncertainty the law has to be robust to. The true
plant may instead, per constraint row k:

- touch **compliantly**: the surface is a spring-damper on the penetration
  delta_k = phi_k(q) > 0 (phi > 0 lies inside). The normal force is
  Kelvin-Voigt, lambda_k = max(0, k delta + d delta'), or Hunt-Crossley with
  exponent 1, lambda_k = max(0, k delta + d delta delta') (Hunt and Crossley,
  J. Appl. Mech. 42 (1975) 440-445), whose damping grows with the
  penetration, so that the force is continuous at the touch. Zero off the surface
  and never a pull. The row is then no constraint: q'' comes from (1) alone;
- **rub**: a tangential force at the contact point p(q) opposes the slip
  velocity v_k = P_k J_p q', with P_k = I - n_k n_k^T the projection on the
  surface's tangent plane (n_k the unit normal, the gradient of phi_k in p):

      F_k = -mu_k(v) lambda_k v_k / sqrt(|v_k|^2 + v_smooth^2) - viscous v_k,
      mu_k(v) = mu + (mu_static - mu) exp(-|v_k|^2 / v_stribeck^2)

  Coulomb with a regularised sign (smooth below ``v_smooth``), Stribeck's drop
  from static to kinetic friction, and viscous friction; the links feel J_p^T F_k.

On a rigid row the Coulomb part depends on lambda, which the augmented solve
finds: [M, J + W; J^T, 0] [q''; lambda] = [f; c] with W's column k
mu_k J_p^T u_k. That system loses its solution when friction can cancel the
normal mass (Painleve's paradox); :func:`signals` reports the margin to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from codegen import linalg
from codegen.dynamics import constraint_jacobian, jdot_t_dq, motor_accelerations
from codegen.layout import Layout, plant_state_layout
from codegen.robot import Robot

# Per constraint row, in p_sim after the integration settings (codegen.layout.simulation_layout).
PARAMS = ("stiffness", "damping", "hunt_crossley", "mu", "mu_static", "v_stribeck", "viscous", "v_smooth")


@dataclass(frozen=True)
class Contact:
    """How each constraint row of the true plant touches: what changes the generated plant.

    Parameters
    ----------
    compliant : tuple of bool
        Per row: a spring-damper surface (True) or a rigid constraint (False).
    friction : tuple of bool
        Per row: tangential friction at the contact point. Only rows that
        constrain the point (not an orientation) can rub.
    """

    compliant: tuple[bool, ...]
    friction: tuple[bool, ...]

    def __post_init__(self) -> None:
        if len(self.compliant) != len(self.friction):
            raise ValueError(f"contact: {len(self.compliant)} compliant flags, {len(self.friction)} friction flags")

    @property
    def rigid_rows(self) -> tuple[int, ...]:
        return tuple(k for k, c in enumerate(self.compliant) if not c)

    @property
    def label(self) -> str:
        """Part of a structure's name: a letter per row, r(igid) or c(ompliant), f after a rubbing one."""
        return "".join(("c" if c else "r") + ("f" if f else "") for c, f in zip(self.compliant, self.friction))


def layout(m: int) -> Layout:
    """The contact's numbers in p_sim, each a block of one entry per row."""
    return Layout.of(*((name, (m, 1)) for name in PARAMS))


@dataclass(frozen=True)
class Params:
    """The blocks of :func:`layout`, as column vectors."""

    stiffness: ca.SX
    damping: ca.SX
    hunt_crossley: ca.SX
    mu: ca.SX
    mu_static: ca.SX
    v_stribeck: ca.SX
    viscous: ca.SX
    v_smooth: ca.SX


def normal_force(delta: ca.SX, ddelta: ca.SX, cp: Params, k: int) -> ca.SX:
    """Row k's compliant normal force: Kelvin-Voigt, or Hunt-Crossley where ``hunt_crossley`` = 1."""
    hc = cp.hunt_crossley[k]
    damping = cp.damping[k] * ddelta * (1 - hc + hc * delta)
    # A product, not if_else: CasADi writes if_else as a ?: on a double, which clang's
    # -Wfloat-conversion refuses (codegen/templates/cflags.txt).
    return (delta > 0) * ca.fmax(cp.stiffness[k] * delta + damping, 0)


def tangent_projection(robot: Robot, q: ca.SX, p: ca.SX) -> tuple[ca.SX, list[ca.SX]]:
    """The contact point's Jacobian J_p (d x n) and each row's tangent projection P_k (d x d)."""
    point = robot.contact_point(q, p)
    N = robot.surface_normals(q, p)
    Jp = ca.jacobian(point, q)
    d = point.shape[0]
    projections = []
    for k in range(robot.m):
        n_k = N[:, k] / ca.norm_2(N[:, k])
        projections.append(ca.SX.eye(d) - n_k @ n_k.T)
    return Jp, projections


def _friction_terms(robot: Robot, contact: Contact, q, dq, p, cp: Params):
    """Per rubbing row: slip v_k, mu_k(v) u_k (the Coulomb direction times its coefficient), viscous force.

    Returns J_p, the rows' tangent projections and three dicts keyed by row.
    """
    Jp, projections = tangent_projection(robot, q, p)
    v_point = Jp @ dq
    slip, coulomb, viscous = {}, {}, {}
    for k in (k for k, f in enumerate(contact.friction) if f):
        v = projections[k] @ v_point
        v2 = ca.dot(v, v)
        mu = cp.mu[k] + (cp.mu_static[k] - cp.mu[k]) * ca.exp(-v2 / cp.v_stribeck[k] ** 2)
        slip[k] = v
        coulomb[k] = mu * v / ca.sqrt(v2 + cp.v_smooth[k] ** 2)
        viscous[k] = -cp.viscous[k] * v
    return Jp, projections, slip, coulomb, viscous


def _unconstrained(robot: Robot, M: ca.SX, f: ca.SX) -> ca.SX:
    return linalg.ldl_solve(M, f) if robot.n > linalg.EXPLICIT_MAX else linalg.solve(M, f)


def accelerations(robot: Robot, contact: Contact, q, dq, theta, p, cp: Params, baumgarte) -> tuple[ca.SX, ca.SX]:
    """q'' and the normal forces lambda of (1) with the contact of ``contact``.

    Compliant rows give their force explicitly; the rigid rows' lambda solve
    [M, J_R + W; J_R^T, 0] [q''; lambda_R] = [f; c_R] with c as in
    :func:`codegen.dynamics.augmented_accelerations` (Baumgarte terms on the rigid rows only).
    """
    M = robot.mass_matrix(q, p)
    h = robot.bias(q, dq, p)
    J = constraint_jacobian(robot, q, p)
    phi = robot.constraint(q, p)
    f = -h - robot.stiffness(p) * (q - theta)
    lam = [None] * robot.m
    for k in (k for k, c in enumerate(contact.compliant) if c):
        lam[k] = normal_force(phi[k], ca.dot(J[:, k], dq), cp, k)
        f -= J[:, k] * lam[k]
    W = {}
    if any(contact.friction):
        Jp, _, _, coulomb, viscous = _friction_terms(robot, contact, q, dq, p, cp)
        for k in coulomb:
            f += Jp.T @ viscous[k]
            if contact.compliant[k]:
                f -= Jp.T @ coulomb[k] * lam[k]
            else:
                W[k] = Jp.T @ coulomb[k]
    R = list(contact.rigid_rows)
    if not R:
        return _unconstrained(robot, M, f), ca.vertcat(*lam)
    a, b = baumgarte[0], baumgarte[1]
    J_R = J[:, R]
    c = (-jdot_t_dq(robot, q, dq, p) - 2 * a * (J.T @ dq) - b**2 * phi)[R]
    A = ca.horzcat(*(J[:, k] + W[k] if k in W else J[:, k] for k in R))
    n, r = robot.n, len(R)
    if n + r <= linalg.EXPLICIT_MAX:
        sol = linalg.solve(ca.blockcat([[M, A], [J_R.T, ca.SX(r, r)]]), ca.vertcat(f, c))
        ddq, lam_R = sol[:n], sol[n:]
    else:
        X = linalg.ldl_solve(M, ca.horzcat(f, A))
        Minv_f, Minv_A = X[:, 0], X[:, 1:]
        S = J_R.T @ Minv_A
        lam_R = linalg.solve(S, J_R.T @ Minv_f - c)
        ddq = Minv_f - Minv_A @ lam_R
        dlam = linalg.solve(S, J_R.T @ ddq - c)  # the refinement of augmented_accelerations
        ddq, lam_R = ddq - Minv_A @ dlam, lam_R + dlam
    for i, k in enumerate(R):
        lam[k] = lam_R[i]
    return ddq, ca.vertcat(*lam)


def rhs(robot: Robot, contact: Contact, x, tau, p, cp: Params, baumgarte) -> ca.SX:
    """x' for x = [q; q'; theta; theta'], as :func:`codegen.dynamics.plant_rhs` with this contact."""
    q, dq, theta, dtheta = plant_state_layout(robot.n).views(x)
    ddq, _ = accelerations(robot, contact, q, dq, theta, p, cp, baumgarte)
    return ca.vertcat(dq, ddq, dtheta, motor_accelerations(robot, q, theta, dtheta, tau, p))


def signals(robot: Robot, contact: Contact, q, dq, lam, p, cp: Params) -> dict[str, ca.SX]:
    """What a run logs and checks of the contact, at a state and its normal forces ``lam``.

    - ``slip``: |v_k|, the slip speed (0 on a row without friction);
    - ``friction``: |F_k|, the tangential force;
    - ``painleve``: 1 - sum_k mu_max,k |A^-1 J_R^T M^-1 J_p^T P_k| over the rigid rubbing rows,
      A = J_R^T M^-1 J_R: above 0, friction cannot cancel the normal mass whatever the slip's
      direction (exact for one rigid row, conservative for several); 1 without such rows;
    - ``rate``: per row, the fastest rate (1/s) the contact adds to the plant: sqrt(k a) + d a for a
      compliant row (a = J_k^T M^-1 J_k, its inverse normal mass; d lambda / k for Hunt-Crossley), plus
      (mu_max lambda / v_smooth + viscous) b for friction (b = tr(P_k J_p M^-1 J_p^T P_k)).
      RK4 is stable for rate h < 2.78; the runtime asks for rate h <= 1.
    """
    m = robot.m
    M = robot.mass_matrix(q, p)
    J = constraint_jacobian(robot, q, p)
    Minv_J = _unconstrained(robot, M, J)
    slip, friction, rate = [ca.SX(0)] * m, [ca.SX(0)] * m, [ca.SX(0)] * m
    for k in (k for k, c in enumerate(contact.compliant) if c):
        inv_mass = ca.dot(J[:, k], Minv_J[:, k])
        # Hunt-Crossley's damping is d delta: at the depth that holds lambda, lambda / k.
        hc = cp.hunt_crossley[k]
        damping = cp.damping[k] * (1 - hc + hc * ca.fabs(lam[k]) * linalg.reciprocal(cp.stiffness[k]))
        rate[k] = ca.sqrt(cp.stiffness[k] * inv_mass) + damping * inv_mass
    painleve = ca.SX(1)
    if any(contact.friction):
        Jp, projections, v, coulomb, viscous = _friction_terms(robot, contact, q, dq, p, cp)
        Minv_JpT = _unconstrained(robot, M, Jp.T)
        R = list(contact.rigid_rows)
        if R:
            A_inv_JRT = linalg.solve(J[:, R].T @ Minv_J[:, R], J[:, R].T)
        for k in coulomb:
            F = -coulomb[k] * lam[k] + viscous[k]
            slip[k], friction[k] = ca.norm_2(v[k]), ca.norm_2(F)
            mu_max = ca.fmax(cp.mu[k], cp.mu_static[k])
            tangential = projections[k] @ Jp
            b = ca.trace(tangential @ Minv_JpT @ projections[k])
            rate[k] += (mu_max * ca.fabs(lam[k]) / cp.v_smooth[k] + cp.viscous[k]) * b
            if not contact.compliant[k]:
                painleve -= mu_max * ca.norm_fro(A_inv_JRT @ Minv_JpT @ projections[k])
    return {"slip": ca.vertcat(*slip), "friction": ca.vertcat(*friction), "painleve": painleve,
            "rate": ca.vertcat(*rate)}

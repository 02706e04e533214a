"""A rigid-joint baseline for comparison: constrained computed torque plus PI force control.

Not the paper's method: the controller a designer would write if the joints
were rigid (theta = q). With rigid joints the link and motor equations (1), (2)
add up to (M + T) q'' + h + F q' + J lambda = tau, so

- position, alpha joints: v_alpha = q''^d + Kd (q'^d - q') + Kp (q^d - q);
- the sigma accelerations that keep the contact, from (11):
  v_sigma = -J_sigma^-T (J'^T q' + J_alpha^T v_alpha);
- force, sigma joints: a PI on e_lambda = lambda^d - lambda, through J_sigma;
- tau = (M + T) v + h + F q' + J lambda^d + S_sigma^T J_sigma (Kpf e_lambda + Kif xi).

Everything is the model's (hats). `sweep --compare rigid` runs it beside the robust law
on the same draws, to show what modelling the flexibility buys.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from codegen.dynamics import Split, constraint_jacobian, sigma_accelerations, split
from codegen.functions import SymbolicModel, plant_output, plant_rk4
from codegen.layout import Layout, measurement_layout
from codegen.robot import Robot


def rigid_layout(n: int, m: int) -> Layout:
    """Gains of the rigid baseline, in p_rigid order (dt is the PI's sample time)."""
    na = n - m
    return Layout.of(("Kp", (na, 1)), ("Kd", (na, 1)), ("Kpf", (m, 1)), ("Kif", (m, 1)), ("dt", (1, 1)))


def rigid_log_layout(n: int, m: int) -> Layout:
    """One row of the rigid loop's log: the measurement, tau and the true phi (no diagnostics)."""
    return Layout.of(*measurement_layout(n, m).named_shapes(), ("tau", (n, 1)), ("phi", (m, 1)))


@dataclass(frozen=True)
class RigidGains:
    """Symbolic views of p_rigid."""

    Kp: ca.SX
    Kd: ca.SX
    Kpf: ca.SX
    Kif: ca.SX
    dt: ca.SX

    @classmethod
    def unpack(cls, p_rigid: ca.SX, layout: Layout) -> RigidGains:
        return cls(**{b.name: p_rigid[b.offset:b.stop] for b in layout.blocks})


def rigid_law(robot: Robot, sp: Split, q, dq, lam, qd, dqd, ddqd, lambda_d, xi, p_model,
              G: RigidGains) -> tuple[ca.SX, ca.SX]:
    """One sample of the rigid baseline: (tau, xi_next), xi the force error's integral."""
    a, s = list(sp.alpha), list(sp.sigma)
    v = ca.SX(robot.n, 1)
    v[a] = ddqd + G.Kd * (dqd - dq[a]) + G.Kp * (qd - q[a])
    v[s] = sigma_accelerations(robot, sp, q, dq, v[a], p_model)      # (11) with q''_alpha = v_alpha
    M_rigid = robot.mass_matrix(q, p_model) + ca.diag(robot.motor_inertia(p_model))
    J = constraint_jacobian(robot, q, p_model)
    e_lam = lambda_d - lam
    tau = (M_rigid @ v + robot.bias(q, dq, p_model) + robot.motor_friction(p_model) * dq
           + J @ lambda_d)
    tau[s] += split(J, sp.sigma) @ (G.Kpf * e_lam + G.Kif * xi)
    return tau, xi + G.dt * e_lam


def closed_loop_step(model: SymbolicModel, substeps: int) -> ca.Function:
    """One control period of the rigid baseline on the true plant.

    (x, xi, ref, p_plant, p_model, p_rigid, p_sim) -> (x_next, xi_next, row), with
    ``row`` laid out by :func:`rigid_log_layout`.
    """
    r, sp = model.robot, model.split
    n = r.n
    x = ca.SX.sym("x", model.n_x)
    xi = ca.SX.sym("xi", r.m)
    ref = ca.SX.sym("ref", model.reference.size)
    p_plant, p_model = ca.SX.sym("p_plant", r.n_p), ca.SX.sym("p_model", r.n_p)
    layout = rigid_layout(n, r.m)
    p_rigid = ca.SX.sym("p_rigid", layout.size)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    lam, phi, _ = plant_output(model)(x, p_plant, p_sim)
    qd, dqd, ddqd, lambda_d = model.reference.views(ref)
    q, dq, _, _ = model.plant_state.views(x)
    tau, xi_next = rigid_law(r, sp, q, dq, lam, qd, dqd, ddqd, lambda_d, xi, p_model,
                             RigidGains.unpack(p_rigid, layout))
    step = plant_rk4(model)
    x_next = x
    for _ in range(substeps):
        x_next = step(x_next, tau, p_plant, p_sim)
    return ca.Function("rigid_step", [x, xi, ref, p_plant, p_model, p_rigid, p_sim],
                       [x_next, xi_next, ca.vertcat(x, lam, tau, phi)],
                       ["x", "xi", "ref", "p_plant", "p_model", "p_rigid", "p_sim"],
                       ["x_next", "xi_next", "row"], {"cse": True})

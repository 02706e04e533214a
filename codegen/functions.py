"""CasADi Functions for one structure: the controller and the plant, ready to emit.

Each function's arguments are flat dense column vectors whose layouts are in
:mod:`codegen.layout`, so that the C boundary is a handful of double arrays.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca

from codegen import contact as C
from codegen import layout as L
from codegen.control import Gains, Measurement, Reference, State, control_law
from codegen.dynamics import (D_and_g, Split, augmented_accelerations, constraint_jacobian,
                              guard_values, plant_rhs, rk4)
from codegen.robot import Robot
from codegen.robots import FAMILIES
from codegen.spec import Structure


@dataclass(frozen=True)
class SymbolicModel:
    """A structure resolved into its robot, split and layouts."""

    structure: Structure
    robot: Robot  # the true plant's
    split: Split
    control: L.Layout
    simulation: L.Layout
    measurement: L.Layout
    reference: L.Layout
    diagnostics: L.Layout
    log: L.Layout
    state: L.Layout
    hardware: L.Layout
    hardware_state: L.Layout
    plant_state: L.Layout
    law_robot: Robot  # the model's: the plant's, or its arm with the model's own link inertials

    @classmethod
    def of(cls, structure: Structure) -> "SymbolicModel":
        family = FAMILIES[structure.robot]
        robot = family.build(structure.n_links, structure.surfaces, structure.arm)
        law_robot = (robot if structure.model_arm is None
                     else family.build(structure.n_links, structure.surfaces, structure.model_arm))
        n, m = robot.n, robot.m
        if structure.contact is not None and len(structure.contact.compliant) != m:
            raise ValueError(f"{structure.name}: contact given for {len(structure.contact.compliant)} rows, "
                             f"the robot has m = {m}")
        if structure.compensation and len(structure.compensation) != m:
            raise ValueError(f"{structure.name}: compensation given for {len(structure.compensation)} rows, "
                             f"the robot has m = {m}")
        return cls(structure=structure, robot=robot,
                   split=Split.from_sigma(n, structure.sigma),
                   control=L.control_layout(n, m, structure.n_xc, any(structure.compensation), structure.approach),
                   simulation=L.simulation_layout(C.layout(m) if structure.contact else None),
                   measurement=L.measurement_layout(n, m),
                   reference=L.reference_layout(n, m, structure.approach),
                   diagnostics=L.diagnostics_layout(n, m),
                   log=L.log_layout(n, m),
                   state=L.state_layout(n, m, structure.n_xc, structure.approach, any(structure.compensation)),
                   hardware=L.hardware_layout(n, m),
                   hardware_state=L.hardware_state_layout(n, m),
                   plant_state=L.plant_state_layout(n), law_robot=law_robot)

    @property
    def n_x(self) -> int:
        return self.plant_state.size

    def plant_accelerations(self, q, dq, theta, p, p_sim) -> tuple[ca.SX, ca.SX]:
        """q'' and lambda of the true plant at a state: rigid and frictionless (the paper's, as the
        model's), or with the structure's contact model (:mod:`codegen.contact`)."""
        _, baum, *cp = self.simulation.views(p_sim)
        if self.structure.contact is None:
            return augmented_accelerations(self.robot, q, dq, theta, p, baum)
        return C.accelerations(self.robot, self.structure.contact, q, dq, theta, p, C.Params(*cp), baum)


def _function(name: str, inputs: dict[str, ca.SX], outputs: dict[str, ca.SX]) -> ca.Function:
    # cse merges the repeated solves and trigonometry that the equation-by-equation
    # construction leaves behind.
    # Dense outputs keep the C boundary plain arrays, whatever structural zeros AD found.
    return ca.Function(name, list(inputs.values()), [ca.densify(v) for v in outputs.values()],
                       list(inputs), list(outputs), {"cse": True})


def _law(model: SymbolicModel, meas: ca.SX, ref: ca.SX, xk: ca.SX, p_model: ca.SX, p_ctrl: ca.SX,
         steady: bool) -> dict[str, ca.SX]:
    """The control law's outputs (tau, xk_next, diag, flags) on symbolic inputs.

    ``steady`` is the law after the start and without the model-driven observer
    (p_ctrl's estimator "model" = 0): :func:`codegen.control.control_law`'s
    ``steady``, with that flag a constant 0 so that the model's accelerations drop out.
    """
    G = Gains.unpack(p_ctrl, model.control)
    if steady:
        est = ca.vertsplit(G.estimator)
        est[L.ESTIMATOR.index("model")] = ca.SX(0)
        G = dataclasses.replace(G, estimator=ca.vertcat(*est))
    state_in = State(**dict(zip(model.state.names(), model.state.views(xk))))
    out = control_law(model.law_robot, model.split, Measurement(*model.measurement.views(meas)),
                      Reference(*model.reference.views(ref)), state_in, p_model, G,
                      steady=steady, compensation=model.structure.compensation, approach=model.structure.approach)
    diag = ca.vertcat(*(getattr(out, name) for name in model.diagnostics.names()))
    state = [getattr(out.state, name) for name in model.state.names()]  # the blocks this structure has
    return {"tau": out.tau, "xk_next": ca.vertcat(*state), "diag": diag, "flags": out.flags}


def controller(model: SymbolicModel, steady: bool = False) -> ca.Function:
    """One sample of the control law: (meas, ref, xk, p_model, p_ctrl) -> (tau, xk_next, diag, flags).

    ``xk`` is the controller state of :func:`codegen.layout.state_layout`. The
    ``steady`` variant (``*_controller_steady``) gives the same bits wherever
    ``P_step`` runs it: once started, t >= start_time, and the estimator's
    "model" = 0 (see :func:`_law`).
    """
    r, s = model.robot, model.structure
    inputs = {"meas": ca.SX.sym("meas", model.measurement.size), "ref": ca.SX.sym("ref", model.reference.size),
              "xk": ca.SX.sym("xk", model.state.size), "p_model": ca.SX.sym("p_model", r.n_p),
              "p_ctrl": ca.SX.sym("p_ctrl", model.control.size)}
    return _function(f"{s.name}_controller" + ("_steady" if steady else ""), inputs,
                     _law(model, *inputs.values(), steady=steady))


def sample(model: SymbolicModel, steady: bool = False) -> ca.Function:
    """One closed-loop sample with ideal sensors and actuators, fused for the simulation loop:
    (x, ref, xk, p_plant, p_model, p_ctrl, p_sim) -> (lambda, phi, guard, tau, xk_next, diag, flags, x_next).

    The plant's output at x (:func:`plant_output`), the law on it (meas = [x;
    lambda], :func:`controller`) and one RK4 substep with the law's tau
    (:func:`plant_rk4`), as one expression graph: CSE computes the sines of q
    and the augmented solve at x once for all three, where the separate
    functions compute them three times and twice.
    """
    r = model.robot
    x = ca.SX.sym("x", model.n_x)
    ref = ca.SX.sym("ref", model.reference.size)
    xk = ca.SX.sym("xk", model.state.size)
    p_plant = ca.SX.sym("p_plant", r.n_p)
    p_model = ca.SX.sym("p_model", r.n_p)
    p_ctrl = ca.SX.sym("p_ctrl", model.control.size)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    lam, phi, guard = plant_output(model)(x, p_plant, p_sim)
    law = _law(model, ca.vertcat(x, lam), ref, xk, p_model, p_ctrl, steady)
    x_next = plant_rk4(model)(x, law["tau"], p_plant, p_sim)
    return _function(f"{model.structure.name}_sample" + ("_steady" if steady else ""),
                     {"x": x, "ref": ref, "xk": xk, "p_plant": p_plant, "p_model": p_model, "p_ctrl": p_ctrl,
                      "p_sim": p_sim},
                     {"lambda": lam, "phi": phi, "guard": guard, **law, "x_next": x_next})


def plant_rk4(model: SymbolicModel) -> ca.Function:
    """One RK4 substep of the true plant with tau held: (x, tau, p_plant, p_sim) -> x_next."""
    r = model.robot
    x = ca.SX.sym("x", model.n_x)
    tau = ca.SX.sym("tau", r.n)
    p = ca.SX.sym("p_plant", r.n_p)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    dt, baum, *cp = model.simulation.views(p_sim)
    contact = model.structure.contact
    xdot = (plant_rhs(r, x, tau, p, baum) if contact is None
            else C.rhs(r, contact, x, tau, p, C.Params(*cp), baum))
    # AD needs purely symbolic arguments, so the RK4 stages call the rhs as a Function.
    rhs = ca.Function("rhs", [x, tau, p, p_sim], [xdot])
    x_next = rk4(lambda xx: rhs(xx, tau, p, p_sim), x, dt)
    return _function(f"{model.structure.name}_plant_rk4",
                     {"x": x, "tau": tau, "p_plant": p, "p_sim": p_sim}, {"x_next": x_next})


def plant_output(model: SymbolicModel) -> ca.Function:
    """What the true plant shows at a state: (x, p_plant, p_sim) -> (lambda, phi, guard).

    ``guard`` holds the *true* plant's values of the guards
    (:func:`codegen.dynamics.guard_values`), which the simulation monitors for
    Assumptions 2 and 3 (the controller only sees its model's).
    """
    r = model.robot
    x = ca.SX.sym("x", model.n_x)
    p = ca.SX.sym("p_plant", r.n_p)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    q, dq, theta, _ = model.plant_state.views(x)
    _, lam = model.plant_accelerations(q, dq, theta, p, p_sim)
    D, _ = D_and_g(r, model.split, q, dq, theta[list(model.split.sigma)], p)
    phi = r.constraint(q, p)
    guard = guard_values(constraint_jacobian(r, q, p), model.split, D, phi)
    return _function(f"{model.structure.name}_plant_output",
                     {"x": x, "p_plant": p, "p_sim": p_sim},
                     {"lambda": lam, "phi": phi, "guard": guard})


def constraint(model: SymbolicModel) -> ca.Function:
    """phi(q) and J(q) for building consistent initial conditions: (q, p) -> (phi, J)."""
    r = model.robot
    q = ca.SX.sym("q", r.n)
    p = ca.SX.sym("p", r.n_p)
    return _function(f"{model.structure.name}_constraint", {"q": q, "p": p},
                     {"phi": r.constraint(q, p), "J": constraint_jacobian(r, q, p)})


def static_theta(model: SymbolicModel, law: bool = False) -> ca.Function:
    """theta balancing (1) with q'' = 0: theta = q + K^-1 (h(q, q') + J lambda), (q, dq, lambda, p) -> theta;
    of the law's robot with ``law`` (the model's own link inertials), else of the plant's."""
    r = model.law_robot if law else model.robot
    q = ca.SX.sym("q", r.n)
    dq = ca.SX.sym("dq", r.n)
    lam = ca.SX.sym("lambda", r.m)
    p = ca.SX.sym("p", r.n_p)
    theta = q + (r.bias(q, dq, p) + constraint_jacobian(r, q, p) @ lam) / r.stiffness(p)
    return _function(f"{model.structure.name}_static_theta" + ("_law" if law else ""),
                     {"q": q, "dq": dq, "lambda": lam, "p": p}, {"theta": theta})


def joint_diagonals(model: SymbolicModel) -> ca.Function:
    """Diagonals of K, T and F, for tuning the linear sigma loop: p -> (K, T, F)."""
    r = model.robot
    p = ca.SX.sym("p", r.n_p)
    return _function(f"{model.structure.name}_joint_diagonals", {"p": p},
                     {"K": r.stiffness(p), "T": r.motor_inertia(p), "F": r.motor_friction(p)})


def rigid_body(model: SymbolicModel) -> ca.Function:
    """The arm's rigid-body model, for checks against other tools: (q, dq, p) -> (M, h, tool), with
    ``tool`` the tool frame's 4 x 4 transform in the base frame (column-major)."""
    r = model.robot
    q, dq, p = ca.SX.sym("q", r.n), ca.SX.sym("dq", r.n), ca.SX.sym("p", r.n_p)
    return _function(f"{model.structure.name}_rigid_body", {"q": q, "dq": dq, "p": p},
                     {"M": r.mass_matrix(q, p), "h": r.bias(q, dq, p), "tool": r.tool_pose(q)})


# Columns per call of a contact model's mapped signals (*_contact_signals_map).
CONTACT_CHUNK = 1024


def contact_signals(model: SymbolicModel) -> ca.Function:
    """What a run logs and checks of a contact model (:func:`codegen.contact.signals`):
    (x, lambda, p_plant, p_sim) -> (slip, friction, painleve, rate)."""
    r = model.robot
    x = ca.SX.sym("x", model.n_x)
    lam = ca.SX.sym("lambda", r.m)
    p = ca.SX.sym("p_plant", r.n_p)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    q, dq, _, _ = model.plant_state.views(x)
    _, _, *cp = model.simulation.views(p_sim)
    out = C.signals(r, model.structure.contact, q, dq, lam, p, C.Params(*cp))
    return _function(f"{model.structure.name}_contact_signals",
                     {"x": x, "lambda": lam, "p_plant": p, "p_sim": p_sim}, out)


def all_functions(model: SymbolicModel) -> tuple[ca.Function, ...]:
    """Every function the library exports, in emission order (the rigid body for a URDF arm's,
    the contact's signals, one sample and mapped, for a plant with a contact model)."""
    extra = (rigid_body(model),) if model.robot.tool_pose is not None else ()
    if model.structure.contact is not None:
        one = contact_signals(model)
        # A log's worth of samples in one call: the map loops in C over CONTACT_CHUNK columns
        # of x and lambda, with p_plant and p_sim shared.
        extra += (one, one.map(f"{one.name()}_map", "serial", CONTACT_CHUNK, [2, 3], []))
    return (controller(model), controller(model, steady=True), plant_rk4(model), plant_output(model),
            sample(model), sample(model, steady=True),
            constraint(model), static_theta(model), joint_diagonals(model), *extra)

"""``gains = "design"``: the design rule's K3, K5 and force PID, from the model at the task's start.

The rule itself is :mod:`codegen.gains`; the config reader sets the gains that
need only the control period (K1 ... K4, KI). The rest needs the controller's
model at the start's pose: D^-1 (for K3's floor, and the slowest link mode the
rule refuses below), each sigma spring's largest deflection over lambda^d's
range (for K5), and each sigma loop's T, F, K and gamma (for the PID).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from codegen import gains
from codegen.config import PID, Config, model_parameters
from codegen.dynamics import D_and_g, Split
from codegen.functions import SymbolicModel, static_theta
from codegen.selection import load_chosen
from runtime.errors import InputError
from runtime.library import Library, load
from runtime.loop import run_start
from runtime.resolve import sigma_loops


def load_designed(path, say=None) -> Config:
    """A config read, its sigma chosen and its gains designed if it asks: ready to run.

    The library is loaded (built on first use) only for a config with gains = "design";
    ``say`` receives the build's progress lines.
    """
    config = load_chosen(path)
    if not config.gains_design or config.excitation is not None:  # an experiment runs on the drives' loop
        return config
    return designed(config, load(config.structure, say=say))


def designed(config: Config, lib: Library) -> Config:
    """``config`` with K3, K5 and the force PID set by the rule; a config with given gains, unchanged.

    The model is the config's own (its mismatch draw, or its explicit values), at the start the run
    would take; K3's floor holds against its largest relative error (:attr:`Config.uncertainty`).

    Raises
    ------
    runtime.errors.InputError
        For joints too soft for the rule: the slowest link mode, sqrt of D^-1's smallest
        eigenvalue, below omega1 / LINK_RATIO_MIN.
    """
    if not config.gains_design:
        return config
    p_model = model_parameters(config)
    x0 = run_start(config, lib, np.array(config.plant), np.zeros(1))[2]
    n, sigma = config.robot.n, config.chosen_sigma
    q0 = x0[:n]
    # The deflection is affine in lambda: its largest over lambda^d's range is at one of its ends.
    lambda_min, lambda_max = (np.array([f(p.value) for p in config.lambda_d]) for f in (min, max))
    static = _static_theta(config, lib)
    theta, theta_low = (static(q0, lam, p_model) for lam in (lambda_max, lambda_min))
    deflection = np.maximum(np.abs(theta - q0), np.abs(theta_low - q0))
    J_s_inv = np.linalg.inv(lib.phi_J(q0, p_model)[1][list(sigma), :])
    K = lib.joint_diagonals(p_model)[0]
    K5 = tuple(gains.K5(deflection[j], lambda_max[i], K[j], J_s_inv[i, i]) for i, j in enumerate(sigma))
    D_inv = np.linalg.inv(_D(config, q0, theta, p_model))
    omega1 = float(np.sqrt(config.control.K1[0]))
    link = float(np.sqrt(np.abs(np.linalg.eigvals(D_inv)).min()))
    if link < omega1 / gains.LINK_RATIO_MIN:
        raise InputError(f"{config.path.name}: [control] gains = \"design\" assumes joints stiffer than its loops, "
                         f"but the slowest link mode at the start, sqrt(min eig D^-1) = {link:.3g} rad/s, is below "
                         f"omega1 / {gains.LINK_RATIO_MIN:g} = {omega1 / gains.LINK_RATIO_MIN:.3g} rad/s: give K1 ... "
                         "K5, KI and the [force] PID by hand")
    K3, capped = zip(*(gains.K3(K4, d, config.uncertainty) for K4, d in zip(config.control.K4, np.diag(D_inv))))
    with_K5 = dataclasses.replace(config, control=dataclasses.replace(config.control, K3=K3, K5=K5))
    pids = [gains.force_pid(lp.T, lp.F, lp.K, lp.gamma, omega1) for lp in sigma_loops(with_K5, lib, p_model, q0)]
    force: PID = config.force  # gains = "design" reads [force] as a PID
    pid = dataclasses.replace(force, kp=tuple(p.kp for p in pids), ki=tuple(p.ki for p in pids),
                              kd=tuple(p.kd for p in pids))
    c = with_K5.control
    notes = [f"gains by the design rule: K1 = {c.K1[0]:.4g}, K2 = {c.K2[0]:.4g}, K3 = {_list(K3)}, "
             f"K4 = {c.K4[0]:.4g}, KI = {c.KI[0]:.4g}, K5 = {_list(K5)}; force PID kp = {_list(pid.kp)}, "
             f"ki = {_list(pid.ki)}, kd = {_list(pid.kd)}, tf = {_list(pid.tf)}"]
    notes += [f"joint {config.alpha[i] + 1}: the feedforward's model error asks for K3 above K4 / "
              f"{gains.K3_CEILING:g} = {K3[i]:.4g}; check it with `fjr modes`" for i, cut in enumerate(capped) if cut]
    return dataclasses.replace(with_K5, force=pid, gains_design=False, notes=config.notes + tuple(notes))


def _static_theta(config: Config, lib: Library):
    """(q, lambda, p) -> the model's theta at rest at q under lambda: the library's, or with the
    model's own link inertials (which the library has only in its law) the CasADi VM's, built once."""
    zero = np.zeros(config.robot.n)
    if config.model_arm is None:
        return lambda q, lam, p: lib.static_theta(q, zero, lam, p)[0].copy()
    f = static_theta(SymbolicModel.of(config.structure), law=True)
    return lambda q, lam, p: np.array(f(q, zero, lam, p)).ravel()


def _D(config: Config, q: np.ndarray, theta: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The model's D (12) at rest at q (theta's sigma entries held), by the CasADi VM."""
    robot, sigma = config.model_robot, config.chosen_sigma
    x = ca.SX.sym("q", robot.n)
    D, _ = D_and_g(robot, Split.from_sigma(robot.n, sigma), x, ca.DM.zeros(robot.n), theta[list(sigma)], p)
    return np.array(ca.Function("D", [x], [D.matrix])(q))


def _list(values) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"

"""Turn a config into the numeric vectors the generated functions take.

Here the numbers left implicit in a config become explicit: the model's
parameter draw, P1 from the Lyapunov equation (21), and the force
controller's discrete matrices (tuned for a settling time if asked).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from codegen.config import PID, Config, Sensor, SlipSource, StateSpace, model_parameters
from codegen.contact import PARAMS as CONTACT_PARAMS
from codegen.layout import GUARDS, Layout
from runtime.library import Library
from runtime.tuning import PIDGains, SigmaLoop, discretize_pids, tune_for_settling


def A1(K1: np.ndarray, K2: np.ndarray) -> np.ndarray:
    """A1 = [0 I; -K1 -K2] (21)."""
    na = len(K1)
    return np.block([[np.zeros((na, na)), np.eye(na)], [-np.diag(K1), -np.diag(K2)]])


def P1(K1: np.ndarray, K2: np.ndarray, Q1: np.ndarray) -> np.ndarray:
    """P1 solving A1^T P1 + P1 A1 = -Q1 (21)."""
    P = solve_continuous_lyapunov(A1(K1, K2).T, -Q1)
    return (P + P.T) / 2


def pack(layout: Layout, **blocks: np.ndarray) -> np.ndarray:
    """A flat vector from named blocks, column-major within each block."""
    if set(blocks) != set(layout.names()):
        raise ValueError(f"blocks {sorted(blocks)} do not match layout {list(layout.names())}")
    v = np.zeros(layout.size)
    for b in layout.blocks:
        a = np.asarray(blocks[b.name], dtype=float).reshape(b.shape, order="F")
        v[b.offset:b.stop] = a.ravel(order="F")
    return v


def sigma_loops(config: Config, lib: Library, p_model: np.ndarray, q0: np.ndarray) -> list[SigmaLoop]:
    """The linearised sigma loops at the start, from model values (see :mod:`runtime.tuning`)."""
    J = lib.phi_J(q0, p_model)[1]
    J_s_inv = np.linalg.inv(J[list(config.sigma), :])
    K, T, F = (v.copy() for v in lib.joint_diagonals(p_model))
    # d e6 / d theta_sigma = I - K5 J_sigma^-1 K_sigma sigma; its diagonal per channel.
    return [SigmaLoop(T=T[j], F=F[j], K=K[j], gamma=1.0 - config.control.K5[i] * J_s_inv[i, i] * K[j])
            for i, j in enumerate(config.sigma)]


def anti_windup_gain(B: np.ndarray, D: np.ndarray) -> np.ndarray:
    """L_aw = Bc Dc^-1: the force controller's state follows the input that gives the clipped torque.

    Zero (no anti-windup) when Dc is singular.
    """
    if D.size == 0 or abs(np.linalg.det(D)) < 1e-12:
        return np.zeros_like(B)
    return B @ np.linalg.inv(D)


def start_map(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """V with C V = I whose columns lie in the force controller's integrator modes (eigenvalue 1 of A).

    ``xc = V tau`` then holds the output at ``tau`` for zero input, which is
    how the bumpless start takes over at the holding torque. Without enough
    integrator modes, the minimum-norm V = C^+.
    """
    m = C.shape[0]
    if A.size == 0:
        return np.zeros((0, m))
    w, vecs = np.linalg.eig(A)
    N = np.real(vecs[:, np.abs(w - 1) < 1e-9])
    if N.shape[1] >= m and np.linalg.matrix_rank(C @ N) == m:
        return N @ np.linalg.pinv(C @ N)
    return np.linalg.pinv(C)


def hardware_vector(config: Config, layout: Layout) -> np.ndarray:
    """p_hw: the simulated actuators and sensors of ``config`` (ideal ones when it has none)."""
    n = config.robot.n
    act = config.actuators
    per_entry = [(s or Sensor(), k) for _, s, k in config.sensors.channels(n, config.robot.m)]
    return pack(layout,
                tau_limit=act.tau_max if act else [np.inf] * n,
                tau_rate=act.rate_max if act else [np.inf] * n,
                lag=act.lag if act else [0.0] * n,
                quantum=np.concatenate([[s.quantum] * k for s, k in per_entry]),
                sigma=np.concatenate([[s.noise] * k for s, k in per_entry]),
                bias=np.concatenate([[s.bias] * k for s, k in per_entry]),
                delay=np.concatenate([[s.delay] * k for s, k in per_entry]),
                contact_fatal=[float(config.simulation.stops_on_contact_loss)])


def _compensation_blocks(config: Config) -> dict[str, list[float]]:
    """p_ctrl's friction-compensation blocks, for a law that has them (codegen.layout.control_layout)."""
    f = config.control.friction
    if f is None:
        return {}
    return {"mu_hat": list(f.mu_hat), "v_smooth_hat": list(f.v_smooth_hat),
            "slip_measured": [float(f.slip is SlipSource.MEASURED)], "lambda_filter": [f.lambda_filter]}


def _approach_blocks(config: Config) -> dict[str, np.ndarray]:
    """p_ctrl's free-space law and contact detector, for a task that approaches (control_layout)."""
    a = config.approach
    if a is None:
        return {}
    return {"K1f": a.K1, "K2f": a.K2, "K3f": a.K3, "K4f": a.K4, "P1f": P1(np.array(a.K1), np.array(a.K2), a.Q1),
            "epsf": a.eps, "rhof": a.rho, "KIf": a.KI, "threshold": list(a.threshold), "debounce": [float(a.debounce)]}


def simulation_vector(config: Config, layout: Layout) -> np.ndarray:
    """p_sim: the plant's integration step and Baumgarte terms, then its contact's numbers per
    constraint row where it has a contact model (:mod:`codegen.contact`)."""
    sim = config.simulation
    blocks = {}
    if config.contact_model is not None:
        rows = config.contact
        blocks = {name: [float(getattr(c, name)) for c in rows] for name in CONTACT_PARAMS}
    return pack(layout, h=sim.h, baumgarte=sim.baumgarte, **blocks)


@dataclass(frozen=True)
class Resolved:
    """Every number the generated code will see, plus what produced them."""

    p_plant: np.ndarray
    p_model: np.ndarray
    p_ctrl: np.ndarray
    p_sim: np.ndarray
    p_hw: np.ndarray
    P1: np.ndarray
    force: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    pid: tuple[PIDGains, ...] | None
    loops: tuple[SigmaLoop, ...] | None


def resolve(config: Config, lib: Library, q0: np.ndarray, p_model: np.ndarray | None = None) -> Resolved:
    """All parameter vectors for ``config`` (``q0`` is the start, used for PID tuning).

    ``p_model`` replaces the config's own mismatch draw (a robustness campaign's draw).
    """
    if config.gains_design:
        raise ValueError(f"{config.path.name}: [control] gains = \"design\" is not designed yet: pass the config "
                         "through runtime.design.designed (or read it with runtime.design.load_designed)")
    c, sim = config.control, config.simulation
    p_plant = np.array(config.plant)
    p_model = model_parameters(config) if p_model is None else np.asarray(p_model, dtype=float)
    P = P1(np.array(c.K1), np.array(c.K2), c.Q1)
    pid = loops = None
    if isinstance(config.force, StateSpace):
        force = (config.force.A, config.force.B, config.force.C, config.force.D)
    else:
        f: PID = config.force
        if f.settling_time is not None:
            loops = tuple(sigma_loops(config, lib, p_model, q0))
            pid = tuple(tune_for_settling(lp, f.settling_time, tf, f.pole_ratio) for lp, tf in zip(loops, f.tf))
        else:
            pid = tuple(PIDGains(*g) for g in zip(f.kp, f.ki, f.kd, f.tf))
        force = discretize_pids(list(pid), sim.control_period, f.discretization.value)
    layouts = lib.manifest.layouts
    g = config.guards
    est = config.estimator
    p_ctrl = pack(layouts["control"], K1=c.K1, K2=c.K2, K3=c.K3, K4=c.K4, K5=c.K5, eps=c.eps,
                  rho=c.rho, P1=P, Ac=force[0], Bc=force[1], Cc=force[2], Dc=force[3],
                  guard=[getattr(g, k) for k in GUARDS],
                  tau_max=[v if v > 0 else np.inf for v in c.tau_max],
                  L_aw=anti_windup_gain(force[1], force[3]), xc_start=start_map(force[0], force[2]),
                  period=sim.control_period, start_time=c.start_time,
                  estimator=[1.0, est.omega, est.zeta, float(est.model)] if est else [0.0, 0.0, 1.0, 0.0],
                  KI=c.KI or np.zeros(len(config.alpha)), feedforward=[float(c.feedforward)],
                  **_compensation_blocks(config), **_approach_blocks(config))
    p_sim = simulation_vector(config, layouts["simulation"])
    return Resolved(p_plant=p_plant, p_model=p_model, p_ctrl=p_ctrl, p_sim=p_sim,
                    p_hw=hardware_vector(config, layouts["hardware"]), P1=P,
                    force=force, pid=pid, loops=loops)

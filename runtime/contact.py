"""A plant with a contact model (:mod:`codegen.contact`): the checks before a run and its logged signals.

Before a run, along the desired motion on the true surface:

- **Painleve.** A rigid surface with Coulomb friction keeps a unique normal force only
  while friction cannot cancel the normal mass; the generated ``contact_signals``
  gives the margin to that (1 without friction, 0 at the paradox). A config whose
  margin falls below :data:`PAINLEVE_MIN` anywhere on the motion is refused: there,
  friction could multiply the normal force by more than 1 / PAINLEVE_MIN.
- **Substeps.** A compliant surface and a regularised Coulomb force each add a fast
  mode to the plant (``rate``, 1/s). RK4 is stable for rate h < 2.78; the run asks
  for rate h <= :data:`RATE_STEP_MAX` at the largest lambda^d, and refuses fewer
  ``[simulation] substeps`` with the number that would do.

After a run, the slip speed and the tangential force of each row are computed
from the logged true state and lambda, in the library's own C.
"""

from __future__ import annotations

import math

import numpy as np

from codegen.config import Config
from codegen.motion import SurfaceError, desired_motion
from runtime.errors import InputError
from runtime.library import Library

PAINLEVE_MIN = 0.25
RATE_STEP_MAX = 1.0
CHECK_POINTS = 200  # samples of the desired motion the checks visit


class ContactConfigError(InputError):
    """A contact model this plant cannot be simulated with as configured; the message says why."""


def _signals(lib: Library, x: np.ndarray, lam: np.ndarray, p_plant: np.ndarray, p_sim: np.ndarray):
    slip, friction, painleve, rate = lib.contact_signals(x, lam, p_plant, p_sim)
    return slip.copy(), friction.copy(), float(painleve[0]), rate.copy()


def check(config: Config, lib: Library, p_plant: np.ndarray, p_sim: np.ndarray) -> None:
    """Refuse a contact model that breaks the Painleve margin or needs more substeps (module doc).

    Raises
    ------
    ContactConfigError
        Naming the key to change and the value that would do.
    """
    if lib.contact_signals is None:
        return
    sim = config.simulation
    t = np.linspace(0.0, sim.t_end, CHECK_POINTS)
    try:
        q, dq, _ = desired_motion(config.robot, p_plant, config.drivers, config.driver_motion,
                                  config.q_sigma_guess, t, constraint=lib.phi_J)
    except SurfaceError as exc:
        raise ContactConfigError(f"{config.path.name}: {exc}") from None
    lam_max = np.array([max(p.value) for p in config.lambda_d])
    worst_margin, worst_rate = (math.inf, 0.0), (0.0, 0.0, 0)
    for k in range(len(t)):
        x = np.concatenate([q[k], dq[k], q[k], dq[k]])
        _, _, margin, rate = _signals(lib, x, lam_max, p_plant, p_sim)
        worst_margin = min(worst_margin, (margin, t[k]))
        j = int(np.argmax(rate))
        if rate[j] > worst_rate[0]:
            worst_rate = (float(rate[j]), float(t[k]), j)
    margin, at = worst_margin
    if not margin >= PAINLEVE_MIN:
        mus = [c.mu_static for c in config.contact if c.friction and not c.compliant]
        raise ContactConfigError(
            f"{config.path.name}: rigid contact with friction (mu_static up to {max(mus):g}) is too close to "
            f"Painleve's paradox at t={at:.2f} s of the desired motion: margin {margin:.3g} < {PAINLEVE_MIN} "
            "(friction could cancel the normal mass there); lower the surface's mu and mu_static, move the "
            "motion away from that pose, or make the surface compliant (contact = \"compliant\")")
    rate, at, j = worst_rate
    needed = math.ceil(rate * sim.control_period / RATE_STEP_MAX)
    if needed > sim.substeps:
        raise ContactConfigError(
            f"{config.path.name}: [simulation.substeps] = {sim.substeps} is too few for surface row {j + 1}'s "
            f"contact: its fastest rate is {rate:.3g} 1/s (at t={at:.2f} s, lambda = {lam_max[j]:g} N), and RK4 "
            f"needs rate x step <= {RATE_STEP_MAX:g}; use substeps >= {needed}, or a softer surface "
            "or a larger v_smooth")


def static_penetration(config: Config, lam: np.ndarray) -> np.ndarray | None:
    """phi at which each compliant row pushes with ``lam`` at rest (lambda / stiffness; 0 on a rigid
    row), or None for a plant without compliant rows."""
    if not any(c.compliant for c in config.contact):
        return None
    return np.array([l / c.stiffness if c.compliant else 0.0 for c, l in zip(config.contact, lam)])


def log_signals(lib: Library, log: np.ndarray, p_plant: np.ndarray, p_sim: np.ndarray) -> dict[str, np.ndarray]:
    """``slip`` (|v_k|, m/s) and ``friction`` (|F_k|, N) per logged row (rows x m), and ``in_contact``
    (1 where the true lambda > 0), from the log's true state and lambda; {} without a contact model."""
    if lib.contact_signals is None:
        return {}
    n_x, m = lib.manifest.n_x, lib.manifest.m
    f = lib.contact_signals_map
    chunk = len(f.inputs[0]) // n_x
    rows = len(log)
    slip, friction = np.zeros((rows, m)), np.zeros((rows, m))
    for start in range(0, rows, chunk):
        part = log[start:start + chunk, :n_x + m]
        k = len(part)
        part = np.vstack([part, np.repeat(part[-1:], chunk - k, axis=0)])  # the last chunk repeats its last row
        out = f(part[:, :n_x].T, part[:, n_x:].T, p_plant, p_sim)
        slip[start:start + k] = out[0].reshape(m, chunk, order="F")[:, :k].T
        friction[start:start + k] = out[1].reshape(m, chunk, order="F")[:, :k].T
    return {"slip": slip, "friction": friction, "in_contact": (log[:, n_x:n_x + m] > 0).astype(float)}

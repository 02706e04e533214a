"""Consistent initial conditions for the constrained plant.

The reduced dynamics (2), (11), (12) only hold on phi = 0 with J^T q' = 0, and
a motor angle far from static equilibrium gives a huge first torque. So:
q_alpha starts on its reference, q_sigma is found by Newton on phi(q) = 0 from
the configured guess (which picks the branch), q'_sigma makes q' tangent, and
theta balances (1) with q'' = 0 at the desired force lambda^d(0). A compliant
surface starts pressed to the depth that gives that force.
"""

from __future__ import annotations

import numpy as np

from codegen.motion import SurfaceError, on_constraint
from runtime.library import Library


TOL = 1e-14  # |phi| at which Newton stops, before the scale of the arm and the surface


def tolerance(p_plant: np.ndarray, tol: float = TOL) -> float:
    """The |phi| a start is judged converged at: ``tol`` times the size of the surface and the arm
    (the largest parameter, in its units, at least 1): a circle of radius 1e6 m rounds its phi to
    about 1e6 eps."""
    return tol * max(1.0, float(np.max(np.abs(p_plant))))


def residual(lib: Library, p_plant: np.ndarray, x0: np.ndarray, penetration: np.ndarray | None = None) -> float:
    """max |phi(q0) - penetration| of a plant state x0: how far the start is off its surface."""
    phi = lib.phi_J(x0[:lib.manifest.n], p_plant)[0]
    return float(np.max(np.abs(phi - (0.0 if penetration is None else np.asarray(penetration)))))


class InitialStateError(SurfaceError):
    """No consistent initial state near the guess (e.g. the wall is out of reach)."""


def consistent_initial_state(lib: Library, p_plant: np.ndarray, q_alpha: np.ndarray,
                             dq_alpha: np.ndarray, q_sigma_guess: np.ndarray,
                             lambda0: np.ndarray, tol: float = TOL,
                             max_iter: int = 50, penetration: np.ndarray | None = None) -> np.ndarray:
    """x0 = [q; q'; theta; theta'] on the true constraint, at rest in the motors.

    ``penetration`` (per constraint row, default 0) puts the start at phi(q) = it
    instead: a compliant surface pressed to its static depth, lambda^d(0) / stiffness.

    Returns
    -------
    ndarray
        The plant state, with |phi(q)| <= tol and J^T q' = 0 to rounding.

    Raises
    ------
    InitialStateError
        If Newton does not converge or J_sigma is singular at the solution.
    """
    mf = lib.manifest
    a, s = list(mf.alpha), list(mf.sigma)
    q = np.zeros(mf.n)
    q[a], q[s] = q_alpha, q_sigma_guess
    depth = np.zeros(mf.m) if penetration is None else np.asarray(penetration, dtype=float)

    def constraint(qv: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi, J = lib.phi_J(qv, pv)
        return phi - depth, J

    scale = tolerance(p_plant, tol) / tol
    try:
        q, J, converged = on_constraint(constraint, p_plant, q, s, tol, max_iter,
                                        where=" at the start; change [initial] q_sigma_guess", scale=scale)
    except SurfaceError as exc:
        raise InitialStateError(str(exc)) from None
    if not converged:
        phi = constraint(q, p_plant)[0]
        raise InitialStateError(f"no q on the constraint near q_alpha={np.round(q_alpha, 4).tolist()} "
                                f"(|phi|={np.max(np.abs(phi)):.3g} after {max_iter} Newton steps, against "
                                f"{tol * scale:.3g} for this arm and surface): the contact surface is out of "
                                "reach; change the reference or the wall")
    dq = np.zeros(mf.n)
    dq[a] = dq_alpha
    dq[s] = -np.linalg.solve(J[s, :].T, J[a, :].T @ dq_alpha)  # J^T q' = 0
    theta = lib.static_theta(q, dq, lambda0, p_plant)[0].copy()
    return np.concatenate([q, dq, theta, dq])

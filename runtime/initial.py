"""Consistent initial conditions for the constrained plant.

The reduced dynamics (2), (11), (12) only hold on phi = 0 with J^T q' = 0, and
a motor angle far from static equilibrium gives a huge first torque. So:
q_alpha starts on its reference, q_sigma is found by Newton on phi(q) = 0 from
the configured guess (which picks the branch), q'_sigma makes q' tangent, and
theta balances (1) with q'' = 0 at the desired force lambda^d(0).
"""

from __future__ import annotations

import numpy as np

from runtime.library import Library


class InitialStateError(ValueError):
    """No consistent initial state near the guess (e.g. the wall is out of reach)."""


def on_constraint(lib: Library, p: np.ndarray, q: np.ndarray, tol: float, max_iter: int = 50,
                  where: str = "") -> tuple[np.ndarray, np.ndarray, bool]:
    """Newton on phi(q) = 0 over q_sigma, from ``q`` (updated in place; q_alpha is kept).

    Returns
    -------
    q, J, converged
        The last iterate, J(q) as n x m, and whether |phi| <= tol was reached.

    Raises
    ------
    InitialStateError
        If J_sigma is singular at an iterate; ``where`` says where that was.
    """
    mf = lib.manifest
    s = list(mf.sigma)
    for _ in range(max_iter):
        phi, J = (v.copy() for v in lib.constraint(q, p))
        J = J.reshape(mf.n, mf.m, order="F")
        if np.max(np.abs(phi)) <= tol:
            return q, J, True
        J_s = J[s, :]
        if np.linalg.cond(J_s) > 1e12:
            raise InitialStateError(f"J_sigma is singular at q={q.round(4).tolist()}: Assumption 2 fails{where}")
        q[s] -= np.linalg.solve(J_s.T, phi)
    return q, J, False


def consistent_initial_state(lib: Library, p_plant: np.ndarray, q_alpha: np.ndarray,
                             dq_alpha: np.ndarray, q_sigma_guess: np.ndarray,
                             lambda0: np.ndarray, tol: float = 1e-14,
                             max_iter: int = 50) -> np.ndarray:
    """x0 = [q; q'; theta; theta'] on the true constraint, at rest in the motors.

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
    q, J, converged = on_constraint(lib, p_plant, q, tol, max_iter,
                                    where=" at the start; change [initial] q_sigma_guess")
    if not converged:
        phi = lib.constraint(q, p_plant)[0]
        raise InitialStateError(f"no q on the constraint near q_alpha={np.round(q_alpha, 4).tolist()} "
                                f"(|phi|={np.max(np.abs(phi)):.3g} after {max_iter} Newton steps): "
                                "the contact surface is out of reach; change the reference or the wall")
    dq = np.zeros(mf.n)
    dq[a] = dq_alpha
    dq[s] = -np.linalg.solve(J[s, :].T, J[a, :].T @ dq_alpha)  # J^T q' = 0
    theta = lib.static_theta(q, dq, lambda0, p_plant)[0].copy()
    return np.concatenate([q, dq, theta, dq])

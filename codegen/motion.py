"""The desired motion on the contact surface: q(t), q'(t), q''(t) for all n joints.

A reference names n - m *driving* joints. The other m follow from the
constraint: phi(q) = 0 (3) by Newton, J^T q' = 0 and J^T q'' + J'^T q' = 0 (10).
With a hand-set sigma the drivers are the alpha joints and only q_sigma is
solved; with ``sigma = "auto"`` the chosen alpha may include driven joints,
whose q^d_alpha, q'^d_alpha and q''^d_alpha are read off this motion.

This runs on the CasADi VM, before any C exists, because it decides the
structure that is generated.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from codegen.dynamics import constraint_jacobian, jdot_t_dq
from codegen.robot import Robot

#: ``(q, p) -> (phi, J)`` with phi of length m and J n x m.
ConstraintFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

COARSE_DT = 0.01  # s: the sequential Newton's step, small enough to stay on one branch
CHUNK = 1000  # columns per mapped call: building a CasADi map grows faster than linearly in its size
NEWTON_SV_MIN = 1e-12  # sigma_min of J_sigma, relative to |J|, below which Newton refuses to step


class SurfaceError(ValueError):
    """The motion cannot be put on the contact surface (out of reach, or J_sigma singular)."""


def constraint_function(robot: Robot) -> ConstraintFn:
    """phi(q) (3) and J(q) = (dphi/dq)^T, evaluated by the CasADi VM."""
    q, p = ca.SX.sym("q", robot.n), ca.SX.sym("p", robot.n_p)
    f = ca.Function("phi_J", [q, p], [robot.constraint(q, p), constraint_jacobian(robot, q, p)])

    def phi_J(qv: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi, J = f(qv, pv)
        return np.array(phi).ravel(), np.array(J)

    return phi_J


def on_constraint(constraint: ConstraintFn, p: np.ndarray, q: np.ndarray, unknowns: Sequence[int],
                  tol: float, max_iter: int = 50, where: str = "",
                  scale: float = 1.0) -> tuple[np.ndarray, np.ndarray, bool]:
    """Newton on phi(q) = 0 over q[unknowns] (m of them), from ``q`` (updated in place).

    Newton stops at |phi| <= ``tol``. Where ``max_iter`` steps do not get there, |phi| <= ``tol``
    times ``scale`` (the size of the surface and the arm, >= 1) is converged too: a surface of
    large size rounds phi to about its size times eps, above any fixed tol.

    Returns
    -------
    q, J, converged
        The last iterate, J(q) as n x m, and whether |phi| <= tol was reached.

    Raises
    ------
    SurfaceError
        If J restricted to ``unknowns`` is singular at an iterate; ``where`` says where.
    """
    u = list(unknowns)
    for _ in range(max_iter):
        phi, J = constraint(q, p)
        if np.max(np.abs(phi)) <= tol:
            return q, J, True
        J_u = J[u, :]
        # sigma_min, not cond: a 1 x 1 J_sigma has condition number 1 however small it is.
        if np.linalg.svd(J_u, compute_uv=False).min() <= NEWTON_SV_MIN * max(1.0, np.abs(J).max()):
            raise SurfaceError(f"J_sigma is singular at q={q.round(4).tolist()}: Assumption 2 fails{where}")
        q[u] -= np.linalg.solve(J_u.T, phi)
    phi, J = constraint(q, p)
    return q, J, bool(np.max(np.abs(phi)) <= tol * max(1.0, scale))


def _kinematics(robot: Robot, drivers: Sequence[int]) -> ca.Function:
    """(q, q'_drv, q''_drv, p) -> (q', q'', one Newton step of q, |phi|) for the driven joints (3), (10)."""
    n = robot.n
    d = list(drivers)
    o = [j for j in range(n) if j not in d]
    q, p = ca.SX.sym("q", n), ca.SX.sym("p", robot.n_p)
    dq_d, ddq_d = ca.SX.sym("dq_d", len(d)), ca.SX.sym("ddq_d", len(d))
    J = constraint_jacobian(robot, q, p)
    J_o, J_d = J[o, :], J[d, :]
    phi = robot.constraint(q, p)
    dq = ca.SX.zeros(n)
    dq[d] = dq_d
    dq[o] = -ca.solve(J_o.T, J_d.T @ dq_d)  # J^T q' = 0
    ddq = ca.SX.zeros(n)
    ddq[d] = ddq_d
    ddq[o] = -ca.solve(J_o.T, J_d.T @ ddq_d + jdot_t_dq(robot, q, dq, p))  # (10) with phi'' = 0
    q_next = ca.SX(q)
    q_next[o] = q[o] - ca.solve(J_o.T, phi)
    return ca.Function("kinematics", [q, dq_d, ddq_d, p], [dq, ddq, q_next, ca.mmax(ca.fabs(phi))])


def map_columns(f: ca.Function, args: Sequence[np.ndarray], *shared: np.ndarray) -> list[np.ndarray]:
    """``f`` on every column of ``args`` on the CasADi VM, the ``shared`` inputs (last) the same for all.

    The map runs in fixed-size chunks: building one CasADi map over 100,000
    columns costs more than evaluating it.
    """
    n_cols = args[0].shape[1]
    mapped = f.map(f"{f.name()}_map", "serial", CHUNK, list(range(len(args), len(args) + len(shared))), [])
    pad = -n_cols % CHUNK  # the last chunk repeats the last column
    padded = [np.hstack([a, np.repeat(a[:, -1:], pad, axis=1)]) for a in args]
    # call() returns a list even for one output (a plain call would return the DM itself).
    chunks = [mapped.call([*(a[:, k:k + CHUNK] for a in padded), *shared]) for k in range(0, n_cols + pad, CHUNK)]
    return [np.hstack([np.array(c[i]) for c in chunks])[:, :n_cols] for i in range(f.n_out())]


def desired_motion(robot: Robot, p: np.ndarray, drivers: Sequence[int], driver_motion: Callable,
                   guess: Sequence[float], t: np.ndarray, tol: float = 1e-12,
                   constraint: ConstraintFn | None = None) -> tuple[np.ndarray, ...]:
    """q, q', q'' (each len(t) x n) of the motion whose ``drivers`` follow ``driver_motion``.

    Parameters
    ----------
    robot, p : Robot, ndarray
        The robot and the parameters whose contact surface the motion lies on.
    drivers : sequence of int
        The n - m joints (0-based, sorted) that the reference names.
    driver_motion : callable ``t -> (q, q', q'')``
        The drivers' reference, each array len(drivers) x len(t).
    guess : sequence of float
        Start of Newton for the driven joints at t[0]; it picks the branch.
    t : ndarray
        Increasing sample times.
    constraint : callable ``(q, p) -> (phi, J)``, optional
        phi and J for the sequential Newton, by default the CasADi VM's
        (:func:`constraint_function`); a compiled one (``Library.phi_J``) is 4x faster.

    Raises
    ------
    SurfaceError
        Where the motion leaves the surface or J of the driven joints is singular.
    """
    n = robot.n
    d = list(drivers)
    o = [j for j in range(n) if j not in d]
    # Sequential Newton on a coarse grid keeps one branch; the fine grid then
    # starts from its interpolation and needs only a few vectorised steps.
    tc = np.arange(t[0], t[-1] + COARSE_DT, COARSE_DT)
    qc = np.zeros((len(tc), n))
    qc[:, d] = driver_motion(tc)[0].T
    constraint = constraint or constraint_function(robot)
    q = np.zeros(n)
    q[o] = guess
    for k in range(len(tc)):
        q[d] = qc[k, d]
        where = f" at t={tc[k]:.2f} s of the desired motion"
        q, _, converged = on_constraint(constraint, p, q, o, tol / 10, where=where)
        if not converged:
            raise SurfaceError(f"the desired motion leaves the contact surface{where}")
        qc[k] = q
    q_d, dq_d, ddq_d = driver_motion(t)
    qf = np.zeros((n, len(t)))
    qf[d] = q_d
    if np.array_equal(t, tc[:len(t)]):  # the coarse grid itself (coarse_motion): nothing to interpolate
        qf[o] = qc[:len(t), o].T
    else:
        from scipy.interpolate import CubicSpline  # 0.3 s to import, for the fine grid only
        qf[o] = CubicSpline(tc, qc[:, o])(t).T
    kin = _kinematics(robot, d)
    for _ in range(2):  # the spline is within ~1e-8 of the surface: two steps reach rounding
        qf = map_columns(kin, [qf, dq_d, ddq_d], p)[2]
    dq, ddq, _, residual = map_columns(kin, [qf, dq_d, ddq_d], p)
    worst = int(np.argmax(residual))
    if residual.ravel()[worst] > tol or not np.all(np.isfinite(ddq)):
        raise SurfaceError(f"the desired motion leaves the contact surface near t={t[worst]:.3f} s "
                           f"(|phi| = {residual.ravel()[worst]:.2e})")
    return qf.T, dq.T, ddq.T


def beyond_limits(limits: Sequence, t: np.ndarray, q: np.ndarray, dq: np.ndarray) -> str | None:
    """The first joint whose desired motion leaves its URDF limits (``limits`` per joint, a
    :class:`codegen.robots.urdf.JointLimits` each; None bounds nothing), naming the joint, the
    limit and the time; None if the motion keeps within them all."""
    for j, lim in enumerate(limits):
        for what, signal, low, high, unit in (("position", q[:, j], lim.lower, lim.upper, "rad"),
                                              ("speed", np.abs(dq[:, j]), None, lim.velocity, "rad/s")):
            over = np.flatnonzero(((signal < low) if low is not None else False)
                                  | ((signal > high) if high is not None else False))
            if over.size:
                k = int(over[0])
                bound = (f"[{-np.inf if low is None else low:g}, {np.inf if high is None else high:g}]"
                         if what == "position" else f"{high:g}")
                return (f"joint {j + 1} ({lim.name}) leaves its URDF {what} limit {bound} {unit} at "
                        f"t={t[k]:.2f} s ({signal[k]:.4g} {unit})")
    return None


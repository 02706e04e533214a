"""The model (1)-(2) as a regression: Y(q, q', q'', theta, theta', theta'', lambda) pi = b.

A flexible-joint robot's equations are linear in its dynamic parameters once each link's
mass, centre of mass and inertia are taken as the barycentric triple (Gautier & Khalil)

    m_j,   m_j lc_j   and   I_j = i_j + m_j lc_j^2   (inertia about the joint).

Link side (1):  M(q) q'' + h(q, q') + K (q - theta) + J lambda = 0,
motor side (2): T theta'' + F theta' + K (theta - q) = tau.

The regressor is the Jacobian of those residuals in pi, built by CasADi from the same
robot functions the controller and the plant are generated from. The geometry (link
lengths, the wall, the surfaces) and g are known: they fix the regressor, not its unknowns.
The stiffness K appears in both equations, which is what ties the link side to the
motor side.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from codegen.dynamics import constraint_jacobian
from codegen.robot import Robot

# What an identification takes as known: link lengths, the paper arm's wall, the surfaces, g.
KNOWN = re.compile(r"l\d+|a|g|s\d+_\w+")
_LINK = re.compile(r"(m|lc|i)(\d+)")
INPUTS = ("q", "dq", "ddq", "theta", "dtheta", "ddtheta", "lambda", "tau")


@dataclass(frozen=True)
class Regressor:
    """The identification's unknowns ``names`` (pi) and the function of a sample to its rows.

    ``function(q, dq, ddq, theta, dtheta, ddtheta, lambda, tau, pi0, p_known) -> (Y, b)``,
    2n rows (the link side (1), then the motor side (2)), with Y pi = b for the true pi:
    Y does not depend on ``pi0`` (it is only where CasADi evaluates an expression that is
    linear in pi), and b holds the known terms (tau, and a URDF arm's fixed inertials).
    """

    robot: Robot
    names: tuple[str, ...]
    known: tuple[str, ...]
    function: ca.Function

    @cached_property
    def _index(self) -> dict[str, int]:
        return {k: i for i, k in enumerate(self.robot.param_names)}

    def split(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pi, p_known) of a parameter vector."""
        p = np.asarray(p, dtype=float)
        v = dict(zip(self.robot.param_names, p))
        pi = []
        for name in self.names:
            kind, j = _barycentric(name)
            if kind == "mlc":
                pi.append(v[f"m{j}"] * v[f"lc{j}"])
            elif kind == "I":
                pi.append(v[f"i{j}"] + v[f"m{j}"] * v[f"lc{j}"] ** 2)
            else:
                pi.append(v[name])
        return np.array(pi), np.array([v[k] for k in self.known])

    def join(self, pi: np.ndarray, p_known: np.ndarray) -> np.ndarray:
        """The parameter vector of (pi, p_known): lc = (m lc) / m and i = I - m lc^2."""
        v = dict(zip(self.known, map(float, p_known)))
        barycentric = {}
        for name, x in zip(self.names, map(float, pi)):
            kind, j = _barycentric(name)
            if kind in ("mlc", "I"):
                barycentric[(kind, j)] = x
            else:
                v[name] = x
        for (kind, j), x in barycentric.items():
            if kind == "mlc":
                v[f"lc{j}"] = x / v[f"m{j}"]
        for (kind, j), x in barycentric.items():
            if kind == "I":
                v[f"i{j}"] = x - v[f"m{j}"] * v[f"lc{j}"] ** 2
        return np.array([v[k] for k in self.robot.param_names])


def _barycentric(name: str) -> tuple[str, str]:
    """("mlc", j) or ("I", j) for a barycentric unknown, else (name, "")."""
    m = re.fullmatch(r"(mlc|I)(\d+)", name)
    return (m[1], m[2]) if m else (name, "")


def regressor(robot: Robot) -> Regressor:
    """The robot's regressor (see the module's docstring)."""
    names, n, m = robot.param_names, robot.n, robot.m
    known = tuple(k for k in names if KNOWN.fullmatch(k))
    links = sorted({int(mt[2]) for k in names if (mt := _LINK.fullmatch(k))})
    unknown = [u for j in links for u in (f"m{j}", f"mlc{j}", f"I{j}")]
    unknown += [k for k in names if k not in known and not _LINK.fullmatch(k)]
    pi, pk = ca.SX.sym("pi", len(unknown)), ca.SX.sym("p_known", len(known))
    at = {k: pi[i] for i, k in enumerate(unknown)}
    at.update({k: pk[i] for i, k in enumerate(known)})
    for j in links:
        mass, first = at[f"m{j}"], at[f"mlc{j}"]
        at[f"lc{j}"] = first / mass
        at[f"i{j}"] = at[f"I{j}"] - first**2 / mass
    p = ca.vertcat(*(at[k] for k in names))
    q, dq, ddq, theta, dtheta, ddtheta = (ca.SX.sym(k, n) for k in INPUTS[:6])
    lam, tau = ca.SX.sym("lambda", m), ca.SX.sym("tau", n)
    K, T, F = robot.stiffness(p), robot.motor_inertia(p), robot.motor_friction(p)
    link = (robot.mass_matrix(q, p) @ ddq + robot.bias(q, dq, p) + K * (q - theta)    # (1)
            + constraint_jacobian(robot, q, p) @ lam)
    motor = T * ddtheta + F * dtheta + K * (theta - q) - tau                           # (2)
    r = ca.vertcat(link, motor)
    Y = ca.jacobian(r, pi)
    f = ca.Function("regressor", [q, dq, ddq, theta, dtheta, ddtheta, lam, tau, pi, pk], [Y, Y @ pi - r],
                    [*INPUTS, "pi0", "p_known"], ["Y", "b"])
    return Regressor(robot=robot, names=tuple(unknown), known=known, function=f)


def base_parameters(Y: np.ndarray, scale: np.ndarray, tol: float = 1e-8) -> tuple[np.ndarray, np.ndarray]:
    """The identifiable combinations of pi from a regressor stacked over many samples, by QR
    with column pivoting on the columns scaled by ``scale`` (pi's magnitudes): (independent,
    P) with P the r x len(pi) map pi -> base parameters beta = P pi, the columns of
    ``independent`` each with a unit coefficient in its own row (Gautier 1990)."""
    from scipy.linalg import qr
    Ys = Y * scale
    _, R, piv = qr(Ys, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > tol * d[0]))
    independent, dependent = piv[:rank], piv[rank:]
    # Y_D = Y_B K: beta_B = pi_B + K pi_D (in the scaled columns, then unscaled).
    Kd = np.linalg.solve(R[:rank, :rank], R[:rank, rank:]) if len(dependent) else np.zeros((rank, 0))
    P = np.zeros((rank, Y.shape[1]))
    P[np.arange(rank), independent] = 1.0
    P[:, dependent] = Kd * scale[independent][:, None] / scale[dependent][None, :]
    order = np.argsort(independent)
    return independent[order], P[order]

"""Theorem 1 as a property of the generated law, not a transcription of it.

The proof's Lyapunov function (37) is V = 1/2 (r1^T P1 r1 + e3^T e3 + e4^T e4).
Along the exact-model closed loop its derivative is, by (39) with (33) and (36)
substituted and the cross terms r1^T P1 B1 e3 and e3^T e4 cancelled,

    V' = -1/2 r1^T Q1 r1 - |B1^T P1 r1|^2 rho1^2/eps1
         - e3^T K3 e3 - |e3|^2 rho2^2/eps2 - e3^T theta'^d_alpha
         - e4^T K4 e4 - |e4|^2 rho3^2/eps3 + e4^T eta3,      eta1 = 0, eta3 = -beta',

and where rho2 >= |theta'^d_alpha| (23) and rho3 >= |eta3| (25) that gives (43):
V' <= -1/2 r1^T Q1 r1 - e3^T K3 e3 - e4^T K4 e4 + (eps1 + eps2 + eps3)/4.

V' is taken here exactly, by AD of the controller Function along the true
plant's vector field with tau the law's own torque: no time step and no
zero-order hold enter. P1 is solved from an A1 built here from
e1'' = -K1 e1 - K2 e1', B1 from D written as the tangent-space inertia, and
the reference and its derivatives from the config's sinusoid formula. States
lie on the contact manifold (phi = 0, J^T q' = 0), where the plant's Baumgarte
terms vanish and (11)-(12) hold, with e3 and e4 placed far from the ball.

The identity is the sharp check (2e-14 achieved; a wrong P1, B1, gain or a
dropped term of (18), (22) or (24) moves it by 1e-8 or more on each arm). The inequality is
what the theorem states, and it is slack by orders of magnitude: a bound that
covers beta' makes the rho3^2/eps3 term dominate.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from codegen.config import load_config
from codegen.dynamics import augmented_accelerations
from codegen.functions import SymbolicModel, constraint, controller
from runtime.library import Library
from runtime.resolve import resolve
from tests.conftest import ROOT

POINTS = 400
IDENTITY_TOL = 2e-13  # relative; 1.9e-14 achieved, the smallest mutant found moves it 1.3e-8


def _rho(rho1, rho2, rho3):
    """rho1 constant; rho2 = rho2 (1 + |r1| + |e3| + |q'|); rho3 = rho3 (1 + every signal)."""
    rho = np.zeros((3, 5))
    rho[0, 0] = rho1
    rho[1, [0, 1, 2, 4]] = rho2
    rho[2, :] = rho3
    return rho


# Gains that break the symmetries hiding bugs: K3 != K4, eps all different, Q1 not diagonal; and
# joints of different stiffness, with which D = K^-1 S is not symmetric (D^-T != D^-1).
CASES = {
    "paper_two_link": ("paper_fig4.toml", dict(
        K1=(6.0,), K2=(11.0,), K3=(4.0,), K4=(13.0,), eps=(0.7, 0.5, 2.0),
        Q1=np.array([[2.0, 0.4], [0.4, 0.5]]), rho=_rho(2.0, 3.0, 3e4)), {}),
    "three_link_wall": ("three_link_wall.toml", dict(
        K1=(30.0, 45.0), K2=(12.0, 9.0), K3=(3.0, 5.0), K4=(11.0, 7.0), eps=(0.9, 0.4, 0.6),
        Q1=np.diag([2.0, 1.0, 0.5, 0.3]) + 0.1, rho=_rho(2.0, 6.0, 90.0)), {"k2": 3.0}),
}


def _exact(name):
    """The case's config with the model equal to the plant, no bumpless start, and its gains."""
    path, gains, plant = CASES[name]
    c = load_config(ROOT / "configs" / path)
    values = {**dict(zip(c.robot.param_names, c.plant)), **plant}
    return replace(c, plant=tuple(values[k] for k in c.robot.param_names), mismatch=0.0,
                   control=replace(c.control, start_time=0.0, **gains))


def _D(robot, config, q, p, K):
    """D of (12) as the tangent-space inertia K_aa^-1 N^T M N, N = dq/dq_alpha on phi = 0."""
    a, s = list(config.alpha), list(config.sigma)
    J = ca.jacobian(robot.constraint(q, p), q).T
    N = ca.SX(robot.n, len(a))
    N[a, :] = ca.SX.eye(len(a))
    N[s, :] = -ca.solve(J[s, :].T, J[a, :].T)  # J^T q' = 0
    return (N.T @ robot.mass_matrix(q, p) @ N) / K[a]


class Theorem1:
    """V' by AD, V' by the proof, the bound (43) and whether (23), (25) hold, at (x, t)."""

    def __init__(self, config):
        self.config = config
        self.model = SymbolicModel.of(config.structure)
        lib = Library(config.structure)
        r, a, c = self.model.robot, list(config.alpha), config.control
        n, m, na = r.n, r.m, len(a)
        p = ca.DM(config.plant)

        x, t = ca.SX.sym("x", 4 * n), ca.SX.sym("t")
        q, dq, theta, dtheta = ca.vertsplit(x, [0, n, 2 * n, 3 * n, 4 * n])
        ddq, lam = augmented_accelerations(r, q, dq, theta, p, ca.DM(config.simulation.baumgarte))
        wave = [(s.offset, s.amplitude, s.omega, s.omega * t + s.phase) for s in config.q_d]
        qd = ca.vertcat(*[o + A * ca.sin(ph) for o, A, _, ph in wave])
        dqd = ca.vertcat(*[A * w * ca.cos(ph) for _, A, w, ph in wave])
        ddqd = ca.vertcat(*[-A * w**2 * ca.sin(ph) for _, A, w, ph in wave])

        q0 = self.states(np.random.default_rng(0), 1, place=False)[:n, 0]
        res = resolve(config, lib, q0, p_model=np.array(config.plant))
        xk = np.zeros(self.model.state.size)
        xk[self.model.state["started"].offset] = 1.0
        out = controller(self.model)(
            meas=ca.vertcat(q, dq, theta, dtheta, lam), ref=ca.vertcat(qd, dqd, ddqd, ca.DM.ones(m)),
            xk=xk, p_model=res.p_model, p_ctrl=res.p_ctrl)
        dg, diag = self.model.diagnostics, out["diag"]
        theta_d_a = diag[dg["theta_d"].offset:dg["theta_d"].stop][a]
        beta = diag[dg["beta"].offset:dg["beta"].stop]
        rho = diag[dg["rho"].offset:dg["rho"].stop]

        K, T, F = (ca.DM(v) for v in lib.joint_diagonals(np.array(config.plant)))
        ddtheta = (out["tau"] - F * dtheta + K * (q - theta)) / T  # (2)
        xt, flow = ca.vertcat(x, t), ca.vertcat(dq, ddq, dtheta, ddtheta, 1)

        K1, K2, K3, K4 = (np.diag(np.broadcast_to(v, na)) for v in (c.K1, c.K2, c.K3, c.K4))
        A1 = np.block([[np.zeros((na, na)), np.eye(na)], [-K1, -K2]])  # e1'' = -K1 e1 - K2 e1'
        P1 = solve_continuous_lyapunov(A1.T, -c.Q1)
        B1 = ca.vertcat(ca.DM(na, na), ca.inv(_D(r, config, q, p, K)))  # (19), exact model

        r1 = ca.vertcat(q[a] - qd, dq[a] - dqd)
        e3 = theta[a] - theta_d_a
        e4 = dtheta[a] - beta
        V = 0.5 * (ca.bilin(P1, r1, r1) + ca.dot(e3, e3) + ca.dot(e4, e4))  # (37)
        dtheta_d_a = ca.jtimes(theta_d_a, xt, flow)
        eta3 = -ca.jtimes(beta, xt, flow)
        a1 = B1.T @ P1 @ r1
        eps1, eps2, eps3 = c.eps
        V_dot_proof = (-0.5 * ca.bilin(c.Q1, r1, r1) - ca.dot(a1, a1) * rho[0]**2 / eps1
                       - ca.bilin(K3, e3, e3) - ca.dot(e3, e3) * rho[1]**2 / eps2 - ca.dot(e3, dtheta_d_a)
                       - ca.bilin(K4, e4, e4) - ca.dot(e4, e4) * rho[2]**2 / eps3 + ca.dot(e4, eta3))
        bound = -0.5 * ca.bilin(c.Q1, r1, r1) - ca.bilin(K3, e3, e3) - ca.bilin(K4, e4, e4) + sum(c.eps) / 4
        covered = ca.logic_and(ca.norm_2(dtheta_d_a) <= rho[1], ca.norm_2(eta3) <= rho[2])
        self._f = ca.Function("theorem1", [xt], [ca.jtimes(V, xt, flow), V_dot_proof, bound, covered])
        self._virtual = ca.Function("virtual", [xt], [theta_d_a, beta])

    def states(self, rng, count, place=True):
        """Columns (x, t) with phi(q) = 0 and J^T q' = 0; with ``place``, theta_alpha and
        theta'_alpha at theta^d_alpha + e3 and beta + e4 for e3, e4 ~ N(0, 0.5^2)."""
        config, phi_J = self.config, constraint(self.model)
        n, a, s = config.robot.n, list(config.alpha), list(config.sigma)
        p = np.array(config.plant)
        cols = []
        while len(cols) < count:
            q = np.zeros(n)
            q[a] = [qd.offset + rng.uniform(-0.3, 0.3) for qd in config.q_d]
            q[s] = config.q_sigma_guess
            for _ in range(30):  # Newton on phi(q) = 0 over q_sigma
                phi, J = (np.array(v) for v in phi_J(q, p))
                q[s] -= np.linalg.solve(J[s, :].T, phi.ravel())
            phi, J = (np.array(v) for v in phi_J(q, p))
            if np.max(np.abs(phi)) > 1e-13:
                continue
            dq = np.zeros(n)
            dq[a] = rng.uniform(-1.0, 1.0, len(a))
            dq[s] = -np.linalg.solve(J[s, :].T, J[a, :].T @ dq[a])
            cols.append(np.concatenate([q, dq, q + rng.uniform(-0.3, 0.3, n),
                                        dq + rng.uniform(-1.0, 1.0, n), [rng.uniform(0, 2 * np.pi)]]))
        pts = np.array(cols).T
        if place:
            virtual = self._virtual.map(count)
            pts[2 * n + np.array(a)] = np.array(virtual(pts)[0]) + rng.normal(0, 0.5, (len(a), count))
            pts[3 * n + np.array(a)] = np.array(virtual(pts)[1]) + rng.normal(0, 0.5, (len(a), count))
        return pts

    def __call__(self, pts):
        """(V' by AD, V' by the proof, the bound (43), covered) at each column."""
        return tuple(np.array(v).ravel() for v in self._f.map(pts.shape[1])(pts))


@pytest.fixture(scope="module", params=sorted(CASES))
def theorem1(request):
    th = Theorem1(_exact(request.param))
    return th, th(th.states(np.random.default_rng(7), POINTS))


def test_lyapunov_derivative_is_the_proofs(theorem1):
    _, (V_dot, V_dot_proof, _, _) = theorem1
    err = np.abs(V_dot - V_dot_proof) / (np.abs(V_dot) + 1)
    assert err.max() <= IDENTITY_TOL, err.max()


# On the three-link arm, rho2 covering theta'^d at errors this large makes beta' too fast
# for any rho3 tried (3e2 to 3e4): no state was covered, so only the identity is checked there.
@pytest.mark.parametrize("theorem1", ["paper_two_link"], indirect=True)
def test_lyapunov_function_decreases_outside_the_ball_where_the_bounds_cover(theorem1):
    _, (V_dot, _, bound, covered) = theorem1
    covered = covered > 0
    outside = covered & (bound < 0)  # outside the ball, where (43) says V decreases
    assert outside.sum() >= POINTS // 20, outside.sum()
    assert np.all(V_dot[covered] <= bound[covered]), (V_dot - bound)[covered].max()
    assert np.all(V_dot[outside] < 0)

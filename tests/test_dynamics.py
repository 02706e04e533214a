"""codegen.dynamics against the paper's closed forms and against each other: (1), (8), (11), (12)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import paper_numpy as ref
from codegen import dynamics as dyn
from codegen.robots.paper_two_link import ROBOT

q_s, dq_s, th_s = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("theta", 2)
p_s = ca.SX.sym("p", 18)
baum = ca.DM([0.0, 0.0])


def _f(*outs):
    return ca.Function("f", [q_s, dq_s, th_s, p_s], list(outs))


@pytest.fixture
def samples(envelope):
    return [(envelope.state(), envelope.params()) for _ in range(100)]


def test_jacobian_and_velocity_term_by_ad_match_hand(samples):
    f = _f(dyn.constraint_jacobian(ROBOT, q_s, p_s), dyn.jdot_t_dq(ROBOT, q_s, dq_s, p_s))
    for x, p in samples:
        J, Jd = (np.array(v) for v in f(x[:2], x[2:4], x[4:6], p))
        np.testing.assert_allclose(J, ref.J(x[:2], p), rtol=2e-15, atol=2e-15)
        np.testing.assert_allclose(Jd.ravel(), ref.Jdot_t_dq(x[:2], x[2:4], p), rtol=2e-15, atol=2e-15)


def test_augmented_solve_satisfies_1_and_constraint(samples):
    ddq, lam = dyn.augmented_accelerations(ROBOT, q_s, dq_s, th_s, p_s, baum)
    f = _f(ddq, lam)
    for x, p in samples:
        q, dq, th = x[:2], x[2:4], x[4:6]
        a, l = (np.array(v).ravel() for v in f(q, dq, th, p))
        M, h = ref.M_h(q, dq, p)
        K, _, _ = ref.KTF(p)
        Jm = ref.J(q, p)
        np.testing.assert_allclose(M @ a + h + K * (q - th) + Jm @ l, 0, atol=1e-13)   # (1); 6e-15 achieved
        np.testing.assert_allclose(Jm.T @ a + ref.Jdot_t_dq(q, dq, p), 0, atol=1e-13)  # phi'' = 0; 4e-15


@pytest.mark.parametrize("sigma", [(1,), (0,)])
def test_reduced_dynamics_8_11_12_agree_with_the_full_model(samples, sigma):
    """On the true motion, (12) holds, and (8), (11) recover lambda and q''_sigma."""
    sp = dyn.Split.from_sigma(2, sigma)
    a, s = list(sp.alpha), list(sp.sigma)
    ddq, lam = dyn.augmented_accelerations(ROBOT, q_s, dq_s, th_s, p_s, baum)
    D, g = dyn.D_and_g(ROBOT, sp, q_s, dq_s, th_s[s], p_s)
    ddq_s = dyn.sigma_accelerations(ROBOT, sp, q_s, dq_s, ddq[a], p_s)
    lam8 = dyn.contact_force(ROBOT, sp, q_s, ddq, dq_s, th_s, p_s)
    f = _f(ddq, lam, D.matrix, g, ddq_s, lam8)
    for x, p in samples:
        q, dq, th = x[:2], x[2:4], x[4:6]
        A, L, Dv, gv, As, L8 = (np.array(v) for v in f(q, dq, th, p))
        np.testing.assert_allclose(Dv @ A[a] + gv, th[a].reshape(-1, 1), rtol=0, atol=3e-13)  # (12); 7e-14
        np.testing.assert_allclose(As, A[s], rtol=0, atol=3e-14)                               # (11); 5e-15
        np.testing.assert_allclose(L8, L, rtol=2e-12, atol=2e-12)                                # (8); 4e-13
        Dn, gn = ref.D_g(q, dq, th[s], p, a, s)
        np.testing.assert_allclose(Dv, Dn, rtol=5e-14)  # 1e-14 achieved
        np.testing.assert_allclose(gv.ravel(), gn, rtol=5e-14, atol=5e-14)


def test_rk4_converges_at_fourth_order():
    """Halving h divides the one-interval error of the plant integration by about 2^4 (global)."""
    x = ca.SX.sym("x", 8)
    tau = ca.DM([-5.0, -8.0])
    p = ca.DM([1, 1, 1 / 12, 1 / 12, 1, 1, 0.5, 0.5, 9.81, 10, 10, 0.5, 0.5, 0.1, 0.1, 1.2, 0.1, 0.1])
    rhs = ca.Function("rhs", [x], [dyn.plant_rhs(ROBOT, x, tau, p, ca.DM([0, 0]))])
    x0 = np.array([0.4, 1.796448, 0.1, 0.0572781, -0.4, 1.1, 0.1, 0.05])

    def integrate(steps):
        h = 0.2 / steps
        xx = ca.DM(x0)
        for _ in range(steps):
            xx = dyn.rk4(rhs, xx, h)
        return np.array(xx).ravel()

    exact = integrate(512)
    errs = [np.max(np.abs(integrate(k) - exact)) for k in (8, 16, 32)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7), orders


def test_passive_plant_conserves_energy(lib):
    """tau = 0, no friction, no Baumgarte: |E - E0| <= 2e-13 max(E0, 1) over 1 s at the shipped step
    (1.8e-13 achieved on E0 = 10.9: RK4's truncation is below the rounding)."""
    p = np.array([1, 1, 1 / 12, 1 / 12, 1, 1, 0.5, 0.5, 9.81, 10, 10, 0.5, 0.5, 0.0, 0.0, 1.2, 0.0, 0.0])
    p_sim = np.array([1e-4, 0.0, 0.0])

    def energy(x):
        q, dq, th, dth = x[:2], x[2:4], x[4:6], x[6:]
        M, _ = ref.M_h(q, np.zeros(2), p)
        K, T, _ = ref.KTF(p)
        c3, c4 = 9.81 * (0.5 + 1.0), 9.81 * 0.5
        V = c3 * np.cos(q[0]) + c4 * np.cos(q[0] + q[1])
        return 0.5 * dq @ M @ dq + 0.5 * dth @ (T * dth) + 0.5 * (q - th) @ (K * (q - th)) + V

    q = np.array([0.4, 1.796448])
    J = ref.J(q, p)
    dq = np.array([0.3, -0.3 * J[0, 0] / J[1, 0]])  # tangent to the wall
    x = np.concatenate([q, dq, q + 0.1, [0.5, -0.2]])
    e0 = energy(x)
    worst = 0.0
    for _ in range(10000):
        x = lib.plant_rk4(x, np.zeros(2), p, p_sim)[0].copy()
        worst = max(worst, abs(energy(x) - e0))
    assert worst <= 2e-13 * max(abs(e0), 1.0), worst
    assert worst > 0  # the check is live: the energy is computed from the integrated state


def test_baumgarte_terms_off_the_wall(envelope):
    """Off the constraint, the augmented solve gives J^T q'' + J'^T q' + 2 a J^T q' + b^2 phi = 0
    for random a and b (a mutant writing b phi or a J^T q' fails it); M q'' + ... = -J lambda holds too."""
    rng = np.random.default_rng(7)
    a_s, b_s = ca.SX.sym("a"), ca.SX.sym("b")
    ddq, lam = dyn.augmented_accelerations(ROBOT, q_s, dq_s, th_s, p_s, ca.vertcat(a_s, b_s))
    f = ca.Function("f", [q_s, dq_s, th_s, p_s, a_s, b_s], [ddq, lam])
    for _ in range(100):
        x, p = envelope.state(), envelope.params()
        q = x[:2] + rng.uniform(-0.05, 0.05, 2)  # off the wall
        dq, th = x[2:4] + rng.uniform(-0.3, 0.3, 2), x[4:6]
        a, b = rng.uniform(0.5, 40), rng.uniform(0.5, 40)
        acc, l = (np.array(v).ravel() for v in f(q, dq, th, p, a, b))
        Jm, phi = ref.J(q, p), ref.phi(q, p)
        assert abs(phi[0]) > 1e-4
        lhs = Jm.T @ acc + ref.Jdot_t_dq(q, dq, p) + 2 * a * (Jm.T @ dq) + b**2 * phi
        np.testing.assert_allclose(lhs, 0, atol=2e-12 * max(1.0, b**2 * abs(phi[0])))  # 2.4e-13 achieved
        M, h = ref.M_h(q, dq, p)
        K, _, _ = ref.KTF(p)
        np.testing.assert_allclose(M @ acc + h + K * (q - th) + Jm @ l, 0, atol=1e-12)  # 1e-13 achieved


def test_velocity_term_takes_a_velocity_that_depends_on_q(samples):
    """J'^T v for a v computed from q (the law's estimated velocity, corrected by q - q_hat, is one)
    is J'^T at q times that v's value: the dependence of v on q must not be differentiated.
    Differentiating J^T v(q) itself adds J^T (dv/dq) v: with the hardware scenario's observer
    (dv/dq = period omega^2 = 9) that was 9 J^T v in D, g and lambda's model."""
    v_of_q = 3.0 * q_s + ca.sin(q_s)
    f = _f(dyn.jdot_t_dq(ROBOT, q_s, v_of_q, p_s), v_of_q)
    for x, p in samples:
        got, v = (np.array(a).ravel() for a in f(x[:2], x[2:4], x[4:6], p))
        np.testing.assert_allclose(got, ref.Jdot_t_dq(x[:2], v, p), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("n,surfaces,sigma", [(3, ("line", "orientation"), (1, 2)), (4, ("circle",), (2,)),
                                              (5, ("line",), (4,)), (6, ("line",), (1,))])
def test_D_is_the_tangent_space_inertia_over_K_and_its_solves_and_guards_are_D_s(n, surfaces, sigma):
    """D = K_alpha^-1 N^T M N, N = [I; -J_sigma^-T J_alpha^T] built here in NumPy from M and J, and
    D's products, solves and guard values against NumPy's on it (D of 1 x 1 to 5 x 5: the adjugate
    and the LDL^T paths). S is symmetric to the bit, which the LDL^T relies on."""
    from codegen.layout import GUARDS
    from codegen.robots.planar import planar_chain
    r = planar_chain(n, surfaces)
    sp = dyn.Split.from_sigma(n, sigma)
    a, s = list(sp.alpha), list(sp.sigma)
    na = len(a)
    q, p = ca.SX.sym("q", n), ca.SX.sym("p", r.n_p)
    u, w = ca.SX.sym("u", na), ca.SX.sym("w", na)
    D, _ = dyn.D_and_g(r, sp, q, ca.DM.zeros(n), ca.DM.zeros(len(s)), p)
    J = dyn.constraint_jacobian(r, q, p)
    f = ca.Function("f", [q, p, u, w], [r.mass_matrix(q, p), J, r.stiffness(p), D.S, D.matrix, D.times(u),
                                        D.solve(u), D.solve_T(w), dyn.guard_values(J, sp, D, r.constraint(q, p))])
    rng = np.random.default_rng(n)
    for _ in range(20):
        pv, x = rng.uniform(0.5, 1.5, r.n_p), rng.uniform(0.2, 1.2, n)
        uv, wv = rng.normal(size=na), rng.normal(size=na)
        M, Jv, K, S, Dm, Du, Dinv_u, DinvT_w, guard = (np.array(o) for o in f(x, pv, uv, wv))
        N = np.zeros((n, na))
        N[a, :] = np.eye(na)
        N[s, :] = -np.linalg.solve(Jv[s, :].T, Jv[a, :].T)
        D_np = (N.T @ M @ N) / K.ravel()[a, None]
        np.testing.assert_array_equal(S, S.T)
        np.testing.assert_allclose(Dm, D_np, rtol=1e-11, atol=1e-13 * np.abs(D_np).max())
        np.testing.assert_allclose(Du.ravel(), D_np @ uv, rtol=1e-11, atol=1e-13 * np.abs(D_np @ uv).max())
        for got, want in ((Dinv_u, np.linalg.solve(D_np, uv)), (DinvT_w, np.linalg.solve(D_np.T, wv))):
            np.testing.assert_allclose(got.ravel(), want, rtol=0, atol=1e-13 * np.linalg.cond(D_np) * np.abs(want).max())
        g = dict(zip(GUARDS, guard.ravel()))
        det, rel = abs(np.linalg.det(D_np)), 1e-13 * np.linalg.cond(D_np)
        assert g["det_D_min"] == pytest.approx(det, rel=rel)
        assert g["D_ratio_min"] == pytest.approx(det / np.prod(np.abs(np.diag(D_np))), rel=rel)

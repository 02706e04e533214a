"""Plain NumPy of the paper's two-link arm and control law, written from the paper only.

No CasADi, no AD and nothing from codegen: M, h, J and J'^T q' are the closed
forms of eqs. (50)-(54) differentiated by hand, and the control law is
(12), (13)-(24) and (45)-(47) line by line, for a general index split.
"""

from __future__ import annotations

import numpy as np

NAMES = ("m1", "m2", "i1", "i2", "l1", "l2", "lc1", "lc2", "g", "k1", "k2", "t1", "t2",
         "f1", "f2", "a", "c5", "c6")


def unpack(p):
    return dict(zip(NAMES, p))


def M_h(q, dq, p):
    s = unpack(p)
    c0 = s["m2"] * s["l1"] * s["lc2"]
    c1 = s["m1"] * s["lc1"] ** 2 + s["i1"] + s["m2"] * s["l1"] ** 2 + s["m2"] * s["lc2"] ** 2 + s["i2"]
    c2 = s["m2"] * s["lc2"] ** 2 + s["i2"]
    c3 = s["g"] * (s["m1"] * s["lc1"] + s["m2"] * s["l1"])
    c4 = s["m2"] * s["g"] * s["lc2"]
    M = np.array([[c1 + 2 * c0 * np.cos(q[1]), c2 + c0 * np.cos(q[1])],
                  [c2 + c0 * np.cos(q[1]), c2]])
    h = np.array([
        -c0 * np.sin(q[1]) * dq[1] * (2 * dq[0] + dq[1]) - c3 * np.sin(q[0]) - c4 * np.sin(q[0] + q[1]) + s["c5"] * dq[0],
        c0 * np.sin(q[1]) * dq[0] ** 2 - c4 * np.sin(q[0] + q[1]) + s["c6"] * dq[1]])
    return M, h


def KTF(p):
    s = unpack(p)
    return (np.array([s["k1"], s["k2"]]), np.array([s["t1"], s["t2"]]), np.array([s["f1"], s["f2"]]))


def phi(q, p):
    s = unpack(p)
    return np.array([s["l1"] * np.sin(q[0]) + s["l2"] * np.sin(q[0] + q[1]) - s["a"]])


def J(q, p):
    """(d phi / dq)^T by hand, 2 x 1."""
    s = unpack(p)
    c12 = s["l2"] * np.cos(q[0] + q[1])
    return np.array([[s["l1"] * np.cos(q[0]) + c12], [c12]])


def Jdot_t_dq(q, dq, p):
    """d/dt(J^T) q' by hand: -l1 sin q1 q1'^2 - l2 sin(q1+q2)(q1'+q2')^2."""
    s = unpack(p)
    return np.array([-s["l1"] * np.sin(q[0]) * dq[0] ** 2
                     - s["l2"] * np.sin(q[0] + q[1]) * (dq[0] + dq[1]) ** 2])


def D_g(q, dq, theta_s, p, a, s, Q=None):
    """(12); ``Q``, friction's torques on the links, enters (1) as h - Q."""
    M, h = M_h(q, dq, p)
    h = h if Q is None else h - Q
    K, _, _ = KTF(p)
    Jm = J(q, p)
    Js, Ja = Jm[s, :], Jm[a, :]
    Jsi = np.linalg.inv(Js)
    JsiT = np.linalg.inv(Js.T)
    Jd = Jdot_t_dq(q, dq, p)
    Kaa_inv = np.diag(1 / K[a])
    Maa, Mas, Msa, Mss = M[np.ix_(a, a)], M[np.ix_(a, s)], M[np.ix_(s, a)], M[np.ix_(s, s)]
    D = Kaa_inv @ (Maa - Mas @ JsiT @ Ja.T - Ja @ Jsi @ (Msa - Mss @ JsiT @ Ja.T))
    g = Kaa_inv @ (-Mas @ JsiT @ Jd + h[a]
                   - Ja @ Jsi @ (-Mss @ JsiT @ Jd + h[s] + np.diag(K[s]) @ (q[s] - theta_s))) + q[a]
    return D, g


def guards(q, p, a=(0,), s=(1,)):
    """What the guards judge: |det J_sigma|, |det D|, max |phi|, and the two ratios of
    Hadamard's inequality, |det J_sigma| over the product of J's column norms and |det D|
    over the product of |D_ii| (1 for this arm's 1 x 1 D)."""
    a, s = list(a), list(s)
    D = D_g(q, np.zeros(2), np.zeros(len(s)), p, a, s)[0]
    Jm = J(q, p)
    det_J, det_D = abs(np.linalg.det(Jm[s, :])), abs(np.linalg.det(D))
    return np.array([det_J, det_D, np.max(np.abs(phi(q, p))),
                     det_J / np.prod(np.linalg.norm(Jm, axis=0)), det_D / np.prod(np.abs(np.diag(D)))])


def controller(meas, ref, xc, p_model, gains, a=(0,), s=(1,), z=None, Q=None):
    """One sample of the law; ``gains`` is a dict of K1..K5, KI, eps, rho (3x5), P1, Ac, Bc, Cc, Dc, guard,
    tau_max, L_aw, period; ``z`` the integral of e1 (zeros by default). ``Q`` is the model's friction
    torque on the links for a law that compensates it: h - Q in (12), and the sigma motors held
    against it, by -K_sigma^-1 Q_sigma in (47) and -Q_sigma in their torque.

    Returns tau, xc_next, theta_d, rho, beta, e5, e6, the guard/saturation status bits and z_next.
    """
    a, s = list(a), list(s)
    n = 2
    q, dq, th, dth, lam = meas[:n], meas[n:2 * n], meas[2 * n:3 * n], meas[3 * n:4 * n], meas[4 * n:]
    na = len(a)
    qd, dqd, ddqd, lamd = ref[:na], ref[na:2 * na], ref[2 * na:3 * na], ref[3 * na:]
    G = gains
    D, g = D_g(q, dq, th[s], p_model, a, s, Q)
    B1 = np.vstack([np.zeros((na, na)), np.linalg.inv(D)])                      # (19)
    e1 = q[a] - qd                                                              # (13)
    e2 = dq[a] - dqd                                                            # (14)
    # The KI extension: the law tracks qd - KI z, z the integral of e1 (z' = e1).
    z = np.zeros(na) if z is None else np.asarray(z, dtype=float)
    KI = G.get("KI", np.zeros(na))
    z_next = z + G["period"][0] * e1
    e1, e2, ddqd = e1 + KI * z, e2 + KI * e1, ddqd - KI * e2
    r1 = np.concatenate([e1, e2])                                               # (15)
    c = G["rho"]
    rho1 = c[0, 0] + c[0, 1] * np.linalg.norm(r1) + c[0, 4] * np.linalg.norm(dq)
    th_d_a = D @ (ddqd - G["K1"] * e1 - G["K2"] * e2) + g - B1.T @ G["P1"] @ r1 * rho1**2 / G["eps"][0]  # (18)
    e3 = th[a] - th_d_a                                                         # (16)
    rho2 = c[1, 0] + c[1, 1] * np.linalg.norm(r1) + c[1, 2] * np.linalg.norm(e3) + c[1, 4] * np.linalg.norm(dq)
    kappa = G.get("feedforward", np.zeros(1))[0]
    # (22), and the stiff-joint feedforward: kappa times theta^d's exact part q_alpha's rate.
    beta = -B1.T @ G["P1"] @ r1 - G["K3"] * e3 - e3 * rho2**2 / G["eps"][1] + kappa * dq[a]
    e4 = dth[a] - beta                                                          # (17)
    rho3 = (c[2, 0] + c[2, 1] * np.linalg.norm(r1) + c[2, 2] * np.linalg.norm(e3)
            + c[2, 3] * np.linalg.norm(e4) + c[2, 4] * np.linalg.norm(dq))
    K, T, F = KTF(p_model)
    ddq_a = np.linalg.solve(D, th[a] - g)  # (12) solved for q''_alpha: the feedforward's rate
    tau_a = (T[a] * (-e3 - G["K4"] * e4 - e4 * rho3**2 / G["eps"][2] + kappa * ddq_a)
             + F[a] * dth[a] - K[a] * (q[a] - th[a]))                           # (24)
    e5 = lam - lamd                                                             # (45)
    Q_s = np.zeros(len(s)) if Q is None else Q[s]
    th_d_s = G["K5"] * e5 + q[s] - Q_s / K[s]                                   # (47)
    e6 = th[s] - th_d_s                                                         # (46)
    u = -e6
    tau_s = G["Cc"] @ xc + G["Dc"] @ u - Q_s
    xc_next = G["Ac"] @ xc + G["Bc"] @ u
    tau = np.zeros(n)
    tau[a], tau[s] = tau_a, tau_s
    limit = G["tau_max"]  # inf: no limit
    saturated = bool(np.any(np.abs(tau) > limit))
    tau = np.clip(tau, -limit, limit)
    xc_next = xc_next + G["L_aw"] @ (tau[s] - tau_s)  # back-calculation anti-windup
    theta_d = np.zeros(n)
    theta_d[a], theta_d[s] = th_d_a, th_d_s
    det_J, det_D, resid, ratio_J, ratio_D = guards(q, p_model, a, s)
    det_J_min, det_D_min, phi_max, ratio_J_min, ratio_D_min = G["guard"]
    flags = (4 * (det_J < det_J_min or not ratio_J >= ratio_J_min)
             + 8 * (det_D < det_D_min or not ratio_D >= ratio_D_min)
             + 16 * (phi_max > 0 and resid > phi_max) + 32 * saturated)
    z_next = z_next if not saturated else z  # the integral holds while clipped
    return tau, xc_next, theta_d, np.array([rho1, rho2, rho3]), beta, e5, e6, float(flags), z_next


def augmented(q, dq, theta, p, a=0.0, b=0.0):
    """q'' and lambda from (1) with phi'' + 2 a phi' + b^2 phi = 0 (Baumgarte)."""
    M, h = M_h(q, dq, p)
    K, _, _ = KTF(p)
    Jm = J(q, p)
    A = np.block([[M, Jm], [Jm.T, np.zeros((1, 1))]])
    rhs = np.concatenate([-h - K * (q - theta),
                          -Jdot_t_dq(q, dq, p) - 2 * a * (Jm.T @ dq) - b**2 * phi(q, p)])
    sol = np.linalg.solve(A, rhs)
    return sol[:2], sol[2:]


def plant_rk4(x, tau, p, h, a, b):
    """One RK4 step of (1)-(3) in the state [q; q'; theta; theta']."""
    K, T, F = KTF(p)

    def f(x):
        q, dq, th, dth = x[:2], x[2:4], x[4:6], x[6:]
        ddq, _ = augmented(q, dq, th, p, a, b)
        return np.concatenate([dq, ddq, dth, (tau - F * dth + K * (q - th)) / T])

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


VECTORS = {"K1", "K2", "K3", "K4", "K5", "KI", "eps", "guard", "tau_max", "period", "start_time", "estimator", "feedforward"}


def gains(p_ctrl, layout):
    """The ``gains`` dict of :func:`controller` from a packed p_ctrl and its layout."""
    blocks = {b.name: p_ctrl[b.offset:b.stop].reshape(b.shape, order="F") for b in layout.blocks}
    return {k: v.ravel() if k in VECTORS else v for k, v in blocks.items()}


def rigid_baseline(q, dq, lam, qd, dqd, ddqd, lamd, xi, p, Kp, Kd, Kpf, Kif, dt):
    """Rigid-joint computed torque (alpha = joint 1) and PI force on tau_2, from
    (M + T) q'' + h + F q' + J lambda = tau, written out for the two-link arm."""
    M, h = M_h(q, dq, p)
    _, T, F = KTF(p)
    J1, J2 = J(q, p).ravel()
    v1 = ddqd + Kd * (dqd - dq[0]) + Kp * (qd - q[0])
    v2 = -(Jdot_t_dq(q, dq, p)[0] + J1 * v1) / J2          # J^T q'' + J'^T q' = 0
    v = np.array([v1, v2])
    e = lamd - lam
    tau = (M + np.diag(T)) @ v + h + F * dq + np.array([J1, J2]) * lamd
    tau[1] += J2 * (Kpf * e + Kif * xi)
    return tau, xi + dt * e

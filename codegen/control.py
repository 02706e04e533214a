"""The robust position/force control law, eqs. (13)-(24) and (45)-(47).

All model quantities here are the controller's (the hats of the paper): they
are built from the robot evaluated at the model parameter vector ``p_model``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import casadi as ca

from codegen import linalg
from codegen.contact import tangent_projection
from codegen.dynamics import (D_and_g, ReducedInertia, Split, constraint_jacobian, guard_values,
                              motor_accelerations, split)
from codegen.layout import GUARDS, RHO_ALLOWED, RHO_SIGNALS, Layout
from codegen.robot import Robot
from codegen.status import Status


@dataclass(frozen=True)
class Gains:
    """Symbolic views of p_ctrl, sliced by :func:`codegen.layout.control_layout`."""

    K1: ca.SX
    K2: ca.SX
    K3: ca.SX
    K4: ca.SX
    K5: ca.SX
    eps: ca.SX
    rho: ca.SX
    P1: ca.SX
    Ac: ca.SX
    Bc: ca.SX
    Cc: ca.SX
    Dc: ca.SX
    guard: ca.SX
    tau_max: ca.SX
    L_aw: ca.SX
    xc_start: ca.SX
    period: ca.SX
    start_time: ca.SX
    estimator: ca.SX
    KI: ca.SX
    feedforward: ca.SX
    # A law with friction compensation only (codegen.layout.control_layout)
    mu_hat: ca.SX | None = None
    v_smooth_hat: ca.SX | None = None
    slip_measured: ca.SX | None = None
    lambda_filter: ca.SX | None = None
    # A task that starts in free space only
    K1f: ca.SX | None = None
    K2f: ca.SX | None = None
    K3f: ca.SX | None = None
    K4f: ca.SX | None = None
    P1f: ca.SX | None = None
    epsf: ca.SX | None = None
    rhof: ca.SX | None = None
    KIf: ca.SX | None = None
    threshold: ca.SX | None = None
    debounce: ca.SX | None = None

    @classmethod
    def unpack(cls, p_ctrl: ca.SX, layout: Layout) -> "Gains":
        views = {b.name: ca.reshape(p_ctrl[b.offset:b.stop], *b.shape) for b in layout.blocks}
        return cls(**views)


class B1:
    """B1 = [0; D^-1] (19), by its two products with vectors (D^-1 from :class:`ReducedInertia`)."""

    def __init__(self, D_hat: ReducedInertia):
        self.D_hat = D_hat

    def T_times(self, w: ca.SX) -> ca.SX:
        """B1^T w = D^-T w_2, w_2 the lower half of w."""
        return self.D_hat.solve_T(w[self.D_hat.S.shape[0]:])

    def lower_times(self, u: ca.SX) -> ca.SX:
        """The lower block of B1 times u, D^-1 u."""
        return self.D_hat.solve(u)


def rho_bound(i: int, coeffs: ca.SX, signals: dict[str, ca.SX]) -> ca.SX:
    """rho_{i+1} as a non-negative combination of signal norms (the user's bound, (20), (23), (25))."""
    terms = [coeffs[i, RHO_SIGNALS.index(s)] * (1 if s == "const" else ca.norm_2(signals[s]))
             for s in RHO_ALLOWED[i]]
    return sum(terms[1:], terms[0])


def theta_d_alpha(D_hat: ReducedInertia, g_hat, ddqd, e1, e2, r1, B1_: B1, G: Gains, rho1) -> ca.SX:
    """theta^d_alpha = D (q''^d - K1 e1 - K2 e2) + g - B1^T P1 r1 rho1^2 / eps1 (18)."""
    return (D_hat.times(ddqd - G.K1 * e1 - G.K2 * e2) + g_hat
            - B1_.T_times(G.P1 @ r1) * (rho1**2 * linalg.reciprocal(G.eps[0])))


def integral_shaping(e1, e2, ddqd, z, G: Gains) -> tuple[ca.SX, ca.SX, ca.SX]:
    """e1, e2 and q''^d for the reference q^d - KI z, where z is the integral of e1.

    KI = 0, the default, is the paper's law. With KI > 0 the law tracks a
    reference shifted by KI z; whatever steady offset the model error leaves
    there, z integrates it away, at the rate KI (1/s), which must stay well
    below the closed loop's bandwidth. Theorem 1 holds for the shifted reference.
    """
    return e1 + G.KI * z, e2 + G.KI * e1, ddqd - G.KI * e2


def beta(B1_: B1, r1, e3, G: Gains, rho2, dq_a) -> ca.SX:
    """beta = -B1^T P1 r1 - K3 e3 - e3 rho2^2 / eps2 (22), plus kappa q'_alpha (the stiff-joint feedforward).

    kappa = p_ctrl's ``feedforward``, 0 for the paper's law. g^ of (12) holds
    q_alpha itself, so theta^d_alpha = q_alpha + K^-1 (a torque) and its rate is
    q'_alpha plus a torque rate over K. (22) leaves all of it to rho2, and on a
    stiff joint the e3 loop then lags q'_alpha / (K3 + rho2^2/eps2): a drag of
    K / (K3 + rho2^2/eps2) on the link. With kappa = 1, rho2 bounds only
    ||theta'^d_alpha - q'_alpha|| (23).
    """
    return (-B1_.T_times(G.P1 @ r1) - G.K3 * e3 - e3 * (rho2**2 * linalg.reciprocal(G.eps[1]))
            + G.feedforward * dq_a)


def ddq_alpha_model(B1_: B1, theta_a, g_hat) -> ca.SX:
    """q''_alpha = D^-1 (theta_alpha - g^) (12), from the model: the rate of beta's feedforward term."""
    return B1_.lower_times(theta_a - g_hat)


def tau_alpha(T_aa, F_aa, K_aa, q_a, theta_a, dtheta_a, e3, e4, G: Gains, rho3, ddq_a) -> ca.SX:
    """tau_alpha = T (-e3 - K4 e4 - e4 rho3^2/eps3 + kappa q''_alpha) + F theta'_alpha - K (q_alpha - theta_alpha) (24).

    kappa q''_alpha (from :func:`ddq_alpha_model`) is the rate of beta's
    feedforward, which (25) would leave to rho3: eta3 then holds beta' - kappa
    q''_alpha instead of beta'. Without it the e4 loop lags q''_alpha, which
    adds K / ((K3 + rho2^2/eps2)(K4 + rho3^2/eps3)) to a light link's inertia.
    """
    return (T_aa * (-e3 - G.K4 * e4 - e4 * (rho3**2 * linalg.reciprocal(G.eps[2])) + G.feedforward * ddq_a)
            + F_aa * dtheta_a - K_aa * (q_a - theta_a))


def theta_d_sigma(e5, q_s, G: Gains) -> ca.SX:
    """theta^d_sigma = K5 e5 + q_sigma (47)."""
    return G.K5 * e5 + q_s


def low_passed_lambda(lam, lambda_f, first, G: Gains) -> ca.SX:
    """lambda through a first-order low pass of time constant ``lambda_filter`` (backward Euler,
    exact at 0: no filter), started on the measurement at the first sample: the size of the
    friction the compensation takes.

    The force sensor's noise would otherwise reach the torque through mu^ lambda K^-1 and the
    law's inner gains; the filter's lag (tens of ms against a force loop of seconds) is part of
    the compensation's error that rho1 covers (Theorem 1).
    """
    a = G.period / (G.period + G.lambda_filter)
    return first * lam + (1 - first) * (lambda_f + a * (lam - lambda_f))


def friction_torque(robot: Robot, q, dq_slip, lam, p_model, rows: tuple[bool, ...], G: Gains) -> ca.SX:
    """Q^ = sum_k J_p^T F_k, the model's friction on the links, for the rows the law compensates.

    F_k = -mu^_k lambda_k u_k, with u_k = v_k / sqrt(|v_k|^2 + v_smooth^_k^2) the smooth sign of
    the model's slip v_k = P_k J_p q'_slip (:func:`codegen.contact.tangent_projection`) and
    lambda the measured force, low-passed (:func:`low_passed_lambda`). (1) with friction is (1)
    with h - Q: the law compensates it by taking h^ - Q^ into g^ of (12), and into
    theta^d_sigma (:func:`compensated`).
    """
    Jp, projections = tangent_projection(robot, q, p_model)
    v_point = Jp @ dq_slip
    Q = ca.SX(robot.n, 1)
    for k in (k for k, on in enumerate(rows) if on):
        v = projections[k] @ v_point
        u = v / ca.sqrt(ca.dot(v, v) + G.v_smooth_hat[k] ** 2)
        Q += Jp.T @ (-G.mu_hat[k] * lam[k] * u)
    return Q


def compensated(sp: Split, g_hat, J_hat, K_hat, Q) -> tuple[ca.SX, ca.SX, ca.SX]:
    """g^ of (12) with h^ - Q^ for h^; the sigma motors' offset -K^_sigma^-1 Q^_sigma in (47);
    and their torque -Q^_sigma, the part of (2) that holds the springs against it.

    (12)'s g holds h as K_aa^-1 (h_alpha - J_alpha J_sigma^-1 h_sigma). The sigma rows of (1)
    hold it as K_sigma (theta_sigma - q_sigma) = ... + h_sigma - Q_sigma: where friction moves,
    the sigma motors must move by -K^-1 Q_sigma, which the force controller alone does at its
    own pace (a 2 s settling time), while the torque that holds them there is known now.
    """
    a, s = sp.alpha, sp.sigma
    Q_a, Q_s = split(Q, a), split(Q, s)
    g = g_hat - (Q_a - split(J_hat, a) @ linalg.solve(split(J_hat, s), Q_s)) * linalg.reciprocal(split(K_hat, a))
    return g, -Q_s * linalg.reciprocal(split(K_hat, s)), -Q_s


def force_controller(xc, u, G: Gains) -> tuple[ca.SX, ca.SX]:
    """tau_sigma = Cc xc + Dc u and xc+ = Ac xc + Bc u, a discrete LTI law on u = -e6.

    The PID with filtered derivative is the special case the runtime builds;
    any linear law that keeps e6 bounded for plant (7) will do (Section 4).
    """
    return G.Cc @ xc + G.Dc @ u, G.Ac @ xc + G.Bc @ u


def anti_windup(xc_next, tau_s, tau_s_clipped, G: Gains) -> ca.SX:
    """xc+ corrected by L_aw (tau_sigma clipped - tau_sigma): back-calculation, zero while nothing clips.

    With L_aw = Bc Dc^-1 (the runtime's choice) the state evolves as if the
    controller's input had been the one that yields the clipped torque
    (Hanus' conditioning), so it cannot wind up while the actuator is at its limit.
    """
    return xc_next + G.L_aw @ (tau_s_clipped - tau_s)


def start_blend(t, T) -> tuple[ca.SX, ca.SX]:
    """s(t) falling from 1 at t = 0 to 0 at t = T (quintic smoothstep, C2), and s'(t); s = 0 for T = 0.

    The bumpless start subtracts s(t) times the first sample's errors from each
    error, so the law starts from zero errors and is the paper's own from t = T on.
    """
    on = T > 0
    x = ca.fmin(t / ca.fmax(T, 1e-30), 1)
    s = on * (1 - x**3 * (10 - 15 * x + 6 * x**2))
    ds = on * (-30 * x**2 * (1 - x)**2) / ca.fmax(T, 1e-30)
    return s, ds


def rho_ramps(t, T) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The factors on rho1, rho2, rho3 during a bumpless start: 0 at t = 0, full by t = T.

    Inner loops first, as in cascade control: rho3 is full at T/3, rho2 at 2T/3,
    rho1 at T. Each virtual control's derivative is then covered by the next
    bound before the outer loop asks for it (rho2 covers theta'^d of (18), rho3
    covers beta'). Ramped together, the outer loop's high gain rho1^2/eps1 came
    while rho2, rho3 were still small, and the arm rang at about 12 Hz.
    """
    return tuple(1 - start_blend(t, T * k / 3)[0] for k in (3, 2, 1))  # type: ignore[return-value]


def model_accelerations(robot: Robot, q, dq, theta, dtheta, lam, tau, J, p_model) -> ca.SX:
    """[q''; theta''] the model predicts from (1) with the measured lambda and J = J(q), and from (2)."""
    spring = robot.stiffness(p_model) * (q - theta)
    ddq = linalg.ldl_solve(robot.mass_matrix(q, p_model), -robot.bias(q, dq, p_model) - spring - J @ lam)
    return ca.vertcat(ddq, motor_accelerations(robot, q, theta, dtheta, tau, p_model))


def velocity_estimate(y, pos_hat, vel_hat, accel, G: Gains) -> tuple[ca.SX, ca.SX]:
    """Velocities from positions: an observer x1' = x2 + 2 zeta omega (y - x1), x2' = a + omega^2 (y - x1).

    With ``model`` on, a is the model's acceleration (so the estimate lags only
    by the model's error); with it off, a = 0 and x2/y = omega^2 s / (s^2 + 2
    zeta omega s + omega^2), a filtered derivative. Symplectic Euler at the
    control period; returns (x1+, x2+), and the law uses x2+.
    """
    omega, zeta, model = G.estimator[1], G.estimator[2], G.estimator[3]
    err = y - pos_hat
    vel = vel_hat + G.period * (model * accel + omega**2 * err)
    return pos_hat + G.period * (vel + 2 * zeta * omega * err), vel


class Measurement(NamedTuple):
    """What the controller may measure: q, q', theta, theta', lambda (no accelerations)."""

    q: ca.SX
    dq: ca.SX
    theta: ca.SX
    dtheta: ca.SX
    lam: ca.SX


class Reference(NamedTuple):
    """Desired q_alpha with its first two derivatives, and desired lambda; for a task that starts
    in free space, the free-space law's q, q', q'' of all joints too."""

    qd: ca.SX
    dqd: ca.SX
    ddqd: ca.SX
    lambda_d: ca.SX
    qf: ca.SX | None = None
    dqf: ca.SX | None = None
    ddqf: ca.SX | None = None


def guard_flags(values: ca.SX, G: Gains) -> ca.SX:
    """Bits for a near-singular J_sigma or D and a large model residual: ``values``
    (:func:`codegen.dynamics.guard_values`) against the p_ctrl thresholds of the same names."""
    v = dict(zip(GUARDS, ca.vertsplit(values)))
    limit = dict(zip(GUARDS, ca.vertsplit(G.guard)))
    # Comparisons are 0/1; products rather than && or ?: keep the C free of
    # float-to-bool conversions (clang -Wfloat-conversion). A ratio fails unless it is at
    # least its threshold, so that a NaN one (a zero row or diagonal) fails too.
    low_J = ca.fmax(v["det_J_sigma_min"] < limit["det_J_sigma_min"],
                    1 - (v["J_sigma_ratio_min"] >= limit["J_sigma_ratio_min"]))
    low_D = ca.fmax(v["det_D_min"] < limit["det_D_min"], 1 - (v["D_ratio_min"] >= limit["D_ratio_min"]))
    return (Status.J_SIGMA_SINGULAR * low_J + Status.D_SINGULAR * low_D
            + Status.CONSTRAINT_RESIDUAL * (limit["phi_max"] > 0) * (v["phi_max"] > limit["phi_max"]))


def saturate(tau: ca.SX, tau_max: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Clip each torque to +-tau_max (inf for no limit); also returns how many were clipped,
    and how many were inf or NaN, which the clip would hide: fmax(NaN, -tau_max) is -tau_max."""
    clipped = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
    return clipped, ca.sum1(ca.fabs(tau) > tau_max), tau.numel() - ca.sum1(ca.fabs(tau) < ca.inf)


class State(NamedTuple):
    """The controller's state between samples (:func:`codegen.layout.state_layout`)."""

    xc: ca.SX
    started: ca.SX
    t: ca.SX
    offset: ca.SX
    pos_hat: ca.SX
    vel_hat: ca.SX
    tau_prev: ca.SX
    z: ca.SX
    held: ca.SX
    tau_offset: ca.SX
    phase: ca.SX | None = None
    count: ca.SX | None = None
    t_free: ca.SX | None = None
    offset_free: ca.SX | None = None
    z_free: ca.SX | None = None
    lambda_f: ca.SX | None = None


@dataclass(frozen=True)
class ControlOutput:
    """What one sample of the control law produces."""

    flags: ca.SX
    tau: ca.SX
    state: State
    theta_d: ca.SX
    rho: ca.SX
    beta: ca.SX
    e5: ca.SX
    e6: ca.SX
    dq_used: ca.SX
    dtheta_used: ca.SX
    guard: ca.SX  # the values the guards judged (codegen.dynamics.guard_values)


def free_space_law(robot: Robot, q, dq, theta, dtheta, ref: Reference, x: State, first, p_model,
                   G: Gains) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """(tau, theta^d, t_free+, offset_free+, z_free+): the law before contact, on all n joints.

    The position law (12)-(24) with m = 0: with no constraint, (12) is D = K^-1 M and
    g = K^-1 h + q, and B1 = [0; D^-1] = [0; M^-1 K]. Its gains are its own (``K1f`` ... ``K4f``,
    ``P1f``, ``epsf``, ``rhof``, ``KIf``): B1 is that of the free arm's lightest link, not of
    the constrained motion's D, so the constrained law's rho1^2/eps1 drives it unstable at the
    control period (docs/how-to/contact.md). A collocated PD on the motors cannot stand in for it on a joint
    whose spring is softer than gravity's gradient (the paper arm's k = 10 N m/rad against
    about 15). It starts bumplessly as the constrained law does, on its own clock.
    """
    n = robot.n
    Gf = Gains(**{**{f.name: getattr(G, f.name) for f in fields(G)},
                  "K1": G.K1f, "K2": G.K2f, "K3": G.K3f, "K4": G.K4f, "P1": G.P1f, "eps": G.epsf, "KI": G.KIf})
    K, T, F = robot.stiffness(p_model), robot.motor_inertia(p_model), robot.motor_friction(p_model)
    M = robot.mass_matrix(q, p_model)
    K_inv = linalg.reciprocal(K)
    D = ReducedInertia(M, K)                                            # (12), m = 0: D = K^-1 M
    g = K_inv * robot.bias(q, dq, p_model) + q
    B1_ = B1(D)                                                         # (19)
    blend, dblend = start_blend(x.t_free, G.start_time[0])
    ramp = rho_ramps(x.t_free, G.start_time[0])
    offsets = []

    def faded(raw, k):
        o = first * raw + (1 - first) * x.offset_free[k * n:(k + 1) * n]
        offsets.append(o)
        return raw - blend * o

    e1 = faded(q - ref.qf, 0)                                           # (13)
    e2 = faded(dq - ref.dqf, 1) - dblend * offsets[0]                   # (14)
    z_next = x.z_free + G.period * e1
    e1, e2, ddqf = integral_shaping(e1, e2, ref.ddqf, x.z_free, Gf)
    r1 = ca.vertcat(e1, e2)
    signals = {"r1": r1, "dq": dq}
    th_d = theta_d_alpha(D, g, ddqf, e1, e2, r1, B1_, Gf, ramp[0] * rho_bound(0, G.rhof, signals))  # (18)
    e3 = faded(theta - th_d, 2)                                         # (16)
    signals["e3"] = e3
    beta_ = beta(B1_, r1, e3, Gf, ramp[1] * rho_bound(1, G.rhof, signals), dq)  # (22)
    signals["e4"] = e4 = faded(dtheta - beta_, 3) - dblend * offsets[2]  # (17)
    tau = tau_alpha(T, F, K, q, theta, dtheta, e3, e4, Gf, ramp[2] * rho_bound(2, G.rhof, signals),
                    ddq_alpha_model(B1_, theta, g))                     # (24)
    return tau, th_d, ca.fmin(x.t_free + G.period, G.start_time[0] + G.period), ca.vertcat(*offsets), z_next


def _select(c, a, b):
    """a where c is 1, b where it is 0, as arithmetic: CasADi writes if_else as a ?: on a double,
    which clang's -Wfloat-conversion refuses. Exact for finite a and b (0 x finite is 0); a
    non-finite value in the branch not taken still shows, and the step's output check stops it."""
    return c * a + (1 - c) * b


def contact_phase(x: State, lam, G: Gains) -> tuple[ca.SX, ca.SX]:
    """The phase and the detector's count after this sample: 0 -> 1 once lambda has exceeded its
    threshold on ``debounce`` samples in a row, then 1 -> 2 after the first sample in contact."""
    count = (ca.sum1(lam > G.threshold) > 0) * (x.count + 1)
    touched = count >= G.debounce[0]
    phase = (x.phase == 0) * touched + (x.phase >= 1) * 2
    return phase, count


def control_law(robot: Robot, sp: Split, meas: Measurement, ref: Reference,
                x: State, p_model: ca.SX, G: Gains, steady: bool = False,
                compensation: tuple[bool, ...] = (), approach: bool = False) -> ControlOutput:
    """The whole controller of Fig. 2 for one sample, from measurements and references.

    Around the paper's law: velocities may come from the estimator instead of
    the measurement, the first sample's errors are faded out over
    ``start_time`` (the bumpless start), and the force controller starts at the
    torque that holds the motors still and does not wind up while clipped.

    ``steady`` builds the same law for the samples after the start (started,
    and t >= start_time), where the start's blend is exactly 0 and its ramps
    exactly 1: the terms they multiply drop out of the expression graph, and
    the outputs are bit for bit the full law's.

    ``compensation`` (per constraint row) adds the model's friction on those rows
    (:func:`friction_torque`, :func:`compensated`); () is the paper's law.

    ``approach``: the task starts in free space. Until the contact detector fires
    (:func:`contact_phase`) the step runs :func:`free_space_law` and sets the
    APPROACH bit; the constrained law then starts at the next sample, bumplessly,
    from where the arm is, with its own clock. ``steady`` is the law in contact.
    """
    n = robot.n
    q, dq_meas, theta, dtheta_meas, lam = meas
    started = ca.SX(1) if steady else x.started
    first = 1 - started  # 1 at the first sample after init
    # The constrained law's own first sample: the first after init, or the first in contact.
    law_first = (x.phase == 1) if approach and not steady else first
    law_started = (x.phase == 2) if approach and not steady else started
    a, s = sp.alpha, sp.sigma
    # Velocity estimator. At the first sample it starts on the measured positions and on
    # the reference's velocity, made tangent to the model's surface (J^T q' = 0) for the
    # sigma joints, with the motors moving as their links do.
    y = ca.vertcat(q, theta)
    pos0 = first * y + started * x.pos_hat
    J_hat = constraint_jacobian(robot, q, p_model)
    dq_ref = ca.SX(n, 1)
    dq_ref[list(a)] = ref.dqd
    dq_ref[list(s)] = -linalg.solve(split(J_hat, s).T, split(J_hat, a).T @ ref.dqd)
    dq_start = ref.dqf if approach else dq_ref  # a task that approaches starts on its free-space reference
    vel0 = first * ca.vertcat(dq_start, dq_start) + started * x.vel_hat
    accel = model_accelerations(robot, q, vel0[:n], theta, vel0[n:], lam, x.tau_prev, J_hat, p_model)
    pos_next, vel_est = velocity_estimate(y, pos0, vel0, started * accel, G)
    use_est = G.estimator[0]
    dq = use_est * vel_est[:n] + (1 - use_est) * dq_meas
    dtheta = use_est * vel_est[n:] + (1 - use_est) * dtheta_meas

    na, m = len(a), len(s)
    q_a, dq_a, theta_a, dtheta_a = (split(v, a) for v in (q, dq, theta, dtheta))
    q_s, theta_s, dtheta_s = split(q, s), split(theta, s), split(dtheta, s)
    blend, dblend = (ca.SX(0), ca.SX(0)) if steady else start_blend(x.t, G.start_time[0])
    starting = G.start_time[0] > 0

    def faded(raw, k, size):
        """raw minus s(t) times its first-sample value (captured now if this is the first sample)."""
        o = law_first * raw + law_started * x.offset[k:k + size]
        return raw - blend * o, o

    D_hat, g_hat = D_and_g(robot, sp, q, dq, theta_s, p_model)
    B1_ = B1(D_hat)
    friction_s = tau_friction_s = ca.SX(len(s), 1)
    lam_f = None
    if any(compensation):
        dq_slip = G.slip_measured * dq + (1 - G.slip_measured) * dq_ref
        lam_f = low_passed_lambda(lam, x.lambda_f, first, G)
        Q = friction_torque(robot, q, dq_slip, lam_f, p_model, compensation, G)
        g_hat, friction_s, tau_friction_s = compensated(sp, g_hat, J_hat, robot.stiffness(p_model), Q)

    e1, o1 = faded(q_a - ref.qd, 0, na)                 # (13)
    e2, o2 = faded(dq_a - ref.dqd, na, na)              # (14)
    e2 = e2 - dblend * o1  # the derivative of the faded e1 offset, so r1 stays consistent
    z_next = x.z + G.period * e1
    e1, e2, ddqd = integral_shaping(e1, e2, ref.ddqd, x.z, G)
    r1 = ca.vertcat(e1, e2)                             # (15)
    signals = {"r1": r1, "dq": dq}
    ramp = (1, 1, 1) if steady else rho_ramps(x.t, G.start_time[0])
    rho1 = ramp[0] * rho_bound(0, G.rho, signals)
    th_d_a = theta_d_alpha(D_hat, g_hat, ddqd, e1, e2, r1, B1_, G, rho1)
    e3, o3 = faded(theta_a - th_d_a, 2 * na, na)        # (16)
    signals["e3"] = e3
    rho2 = ramp[1] * rho_bound(1, G.rho, signals)
    beta_ = beta(B1_, r1, e3, G, rho2, dq_a)
    e4, o4 = faded(dtheta_a - beta_, 3 * na, na)        # (17)
    e4 = e4 - dblend * o3
    signals["e4"] = e4
    rho3 = ramp[2] * rho_bound(2, G.rho, signals)
    T_aa, F_aa, K_aa = (split(d(p_model), a) for d in
                        (robot.motor_inertia, robot.motor_friction, robot.stiffness))
    tau_a = tau_alpha(T_aa, F_aa, K_aa, q_a, theta_a, dtheta_a, e3, e4, G, rho3,
                      ddq_alpha_model(B1_, theta_a, g_hat))
    # A start from the torque the drives hold (x.held, set by P_init_held): the model's
    # holding torque, which the faded errors leave tau_alpha at, fades into the held one.
    o_tau = law_first * x.held * (tau_a - split(x.tau_prev, a)) + law_started * x.tau_offset
    tau_a = tau_a - blend * o_tau

    e5 = lam - ref.lambda_d                             # (45)
    th_d_s = theta_d_sigma(e5, q_s, G) + friction_s
    e6, o6 = faded(theta_s - th_d_s, 4 * na, m)         # (46)
    # A bumpless start takes over at the torque that holds the sigma motors still: the drives' own
    # (P_init_held), or else the model's, (2) with theta'' = 0, off by the model's error in K.
    F_ss, K_ss = (split(d(p_model), s) for d in (robot.motor_friction, robot.stiffness))
    tau_hold = x.held * split(x.tau_prev, s) + (1 - x.held) * (F_ss * dtheta_s - K_ss * (q_s - theta_s))
    xc = x.xc + law_first * starting * (G.xc_start @ (tau_hold - tau_friction_s - G.Dc @ (-e6)) - x.xc)
    tau_s, xc_next = force_controller(xc, -e6, G)
    tau_s = tau_s + tau_friction_s

    tau = ca.SX(n, 1)
    tau[list(a)] = tau_a
    tau[list(s)] = tau_s
    tau_c, n_clipped, n_nonfinite = saturate(tau, G.tau_max)
    xc_next = anti_windup(xc_next, tau_s, split(tau_c, s), G)
    theta_d = ca.SX(n, 1)
    theta_d[list(a)] = th_d_a
    theta_d[list(s)] = th_d_s
    guard = guard_values(J_hat, sp, D_hat, robot.constraint(q, p_model))
    pulling = Status.CONTACT_LOST * (ca.mmin(lam) < 0)
    # The clip comes last in the law, so its bit is added last.
    flags = (guard_flags(guard, G) + pulling
             + Status.NONFINITE_OUTPUT * (n_nonfinite > 0) + Status.TAU_SATURATED * (n_clipped > 0))
    t_next = ca.fmin(x.t + G.period, G.start_time[0] + G.period)
    # The integral holds while any torque is clipped (conditional integration): no wind-up.
    z_next = x.z + (z_next - x.z) * (n_clipped == 0)
    state = State(xc=xc_next, started=ca.SX(1), t=t_next, offset=ca.vertcat(o1, o2, o3, o4, o6),
                  pos_hat=pos_next, vel_hat=vel_est, tau_prev=tau_c, z=z_next, held=x.held, tau_offset=o_tau)
    if approach:
        phase, count = (ca.SX(2), x.count) if steady else contact_phase(x, lam, G)
        if not steady:
            # Before contact: the free-space law's torque and theta^d, and the constrained law's
            # state held as init left it, so that it starts at the first sample in contact.
            tau_f, th_d_f, t_free, offset_free, z_free = free_space_law(robot, q, dq, theta, dtheta, ref, x,
                                                                        first, p_model, G)
            tau_f, f_clipped, f_nonfinite = saturate(tau_f, G.tau_max)
            free = x.phase == 0
            held = State(xc=x.xc, started=ca.SX(1), t=x.t, offset=x.offset, pos_hat=pos_next, vel_hat=vel_est,
                         tau_prev=tau_f, z=x.z, held=x.held, tau_offset=x.tau_offset)
            state = State(*(_select(free, h, c) for h, c in zip(held[:10], state[:10])))
            tau_c = _select(free, tau_f, tau_c)
            theta_d = _select(free, th_d_f, theta_d)
            flags = _select(free, Status.APPROACH + Status.NONFINITE_OUTPUT * (f_nonfinite > 0)
                            + Status.TAU_SATURATED * (f_clipped > 0), flags)
            state = state._replace(t_free=t_free, offset_free=offset_free, z_free=z_free)
        else:
            state = state._replace(t_free=x.t_free, offset_free=x.offset_free, z_free=x.z_free)
        state = state._replace(phase=phase, count=count)
    if lam_f is not None:  # filtered in every phase, so that it is settled at contact
        state = state._replace(lambda_f=lam_f)
    return ControlOutput(flags=flags, tau=tau_c, state=state, theta_d=theta_d,
                         rho=ca.vertcat(rho1, rho2, rho3), beta=beta_, e5=e5, e6=e6,
                         dq_used=dq, dtheta_used=dtheta, guard=guard)

"""The generated control law against a plain NumPy implementation written from the paper."""

from __future__ import annotations

import numpy as np
import pytest

import paper_numpy as ref
from codegen.functions import SymbolicModel, controller
from codegen.layout import control_layout
from codegen.spec import Structure
from codegen.status import Status




def _compare(got, want):
    for g, w in zip(got, want):
        w = np.atleast_1d(w)
        scale = max(1.0, np.max(np.abs(w)))
        # The gain chain amplifies rounding: 4e-13 relative achieved over the envelope.
        np.testing.assert_allclose(np.asarray(g).ravel(), w.ravel(), rtol=5e-12, atol=5e-12 * scale)


def test_compiled_controller_matches_numpy(lib, model, envelope):
    """Joint 2 force-controlled (the shipped library), 500 random states, references and gains."""
    layout = model.control
    diag = model.diagnostics
    refused = 0
    for _ in range(500):
        meas, r, xc = envelope.measurement(), envelope.reference(), envelope.rng.uniform(-1, 1, 2)
        z = envelope.rng.uniform(-0.1, 0.1, 1)
        p_model, p_ctrl = envelope.params(), envelope.p_ctrl(layout)
        tau, xk_next, d, flags = (o.copy() for o in lib.controller(
            meas, r, envelope.controller_state(model.state, xc, z), p_model, p_ctrl))
        xc_next = xk_next[model.state["xc"].offset:model.state["xc"].stop]
        z_next = xk_next[model.state["z"].offset:model.state["z"].stop]
        want = ref.controller(meas, r, xc, p_model, ref.gains(p_ctrl, layout), z=z)
        got = (tau, xc_next) + tuple(d[b.offset:b.stop] for b in diag.blocks[:5]) + (flags, z_next)
        _compare(got, want)
        _compare([d[diag["guard"].offset:diag["guard"].stop]], [ref.guards(meas[:2], p_model)])
        refused += bool(int(flags[0]) & Status.J_SIGMA_SINGULAR)
        # With the estimator off the law uses the measured velocities, and says so.
        np.testing.assert_array_equal(d[diag["dq_used"].offset:diag["dtheta_used"].stop], meas[2:4].tolist() + meas[6:8].tolist())
    assert 0 < refused < 500  # the J_sigma guard both fired and held across the envelope


def test_symbolic_controller_matches_numpy_for_the_other_split(config, envelope):
    """Joint 1 force-controlled: the law is written for any split, not just the shipped one."""
    m = SymbolicModel.of(Structure(robot=config.robot.name, sigma=(0,), n_xc=2))
    f = controller(m)
    for _ in range(200):
        meas, r, xc = envelope.measurement(), envelope.reference(), envelope.rng.uniform(-1, 1, 2)
        meas[:2] = [envelope.rng.uniform(0.2, 0.6), envelope.rng.uniform(1.5, 2.1)]
        z = envelope.rng.uniform(-0.1, 0.1, 1)
        p_model, p_ctrl = envelope.params(), envelope.p_ctrl(m.control)
        tau, xk_next, d, flags = (np.array(o).ravel() for o in f(
            meas, r, envelope.controller_state(m.state, xc, z), p_model, p_ctrl))
        xc_next = xk_next[m.state["xc"].offset:m.state["xc"].stop]
        z_next = xk_next[m.state["z"].offset:m.state["z"].stop]
        want = ref.controller(meas, r, xc, p_model, ref.gains(p_ctrl, m.control), a=(1,), s=(0,), z=z)
        got = (tau, xc_next) + tuple(d[b.offset:b.stop] for b in m.diagnostics.blocks[:5]) + (flags, z_next)
        _compare(got, want)
        _compare([d[m.diagnostics["guard"].offset:m.diagnostics["guard"].stop]],
                 [ref.guards(meas[:2], p_model, a=(1,), s=(0,))])


def test_rho_ignores_signals_it_may_not_use(lib, model, envelope):
    """rho1 may not depend on e3 or e4 (they need rho1 first): those coefficients have no effect."""
    meas, r = envelope.measurement(), envelope.reference()
    xc = envelope.controller_state(model.state, np.zeros(2))
    p_model, p_ctrl = envelope.params(), envelope.p_ctrl(model.control)
    b = model.control["rho"]
    base = lib.controller(meas, r, xc, p_model, p_ctrl)[2].copy()
    rho = p_ctrl[b.offset:b.stop].reshape(3, 5, order="F")
    rho[0, 2:4] += 7.0
    p_ctrl[b.offset:b.stop] = rho.ravel(order="F")
    assert np.array_equal(lib.controller(meas, r, xc, p_model, p_ctrl)[2], base)


@pytest.mark.parametrize("name", ["K1", "eps"])
def test_every_gain_is_a_runtime_parameter(lib, model, envelope, name):
    """Retuning changes the output without regeneration."""
    meas, r = envelope.measurement(), envelope.reference()
    xc = envelope.controller_state(model.state, np.zeros(2))
    p_model, p_ctrl = envelope.params(), envelope.p_ctrl(model.control)
    p_ctrl[model.control["tau_max"].offset:model.control["tau_max"].stop] = np.inf  # a clipped tau hides changes
    tau0 = lib.controller(meas, r, xc, p_model, p_ctrl)[0].copy()
    b = model.control[name]
    p_ctrl[b.offset] *= 2
    assert not np.allclose(lib.controller(meas, r, xc, p_model, p_ctrl)[0], tau0)


def _first_sample(lib, model, meas, ref_row, p_model, p_ctrl):
    return [o.copy() for o in lib.controller(meas, ref_row, np.zeros(model.state.size), p_model, p_ctrl)]


def test_bumpless_start_gives_the_holding_torque_then_the_papers_law(paper_result, lib, model):
    """At the first sample every error is faded to zero, so tau is the static torque of (2)
    with theta'' = 0; from start_time on, the law is the paper's again (offsets ignored)."""
    res, cfg = paper_result.resolved, paper_result.config
    k = 0
    meas = np.concatenate([paper_result[s][k] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[s][k] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    tau, xk, _, flags = _first_sample(lib, model, meas, r, res.p_model, res.p_ctrl)
    K, T, F = (v.copy() for v in lib.joint_diagonals(res.p_model))
    q, th, dth = meas[:2], meas[4:6], meas[6:8]
    np.testing.assert_allclose(tau, F * dth - K * (q - th), rtol=0, atol=5e-15)  # 9e-16 achieved
    np.testing.assert_array_equal(paper_result["tau"][0], tau)
    # The off switch: the same sample with start_time = 0 is the paper's spike.
    p0 = res.p_ctrl.copy()
    p0[model.control["start_time"].offset] = 0.0
    spike = _first_sample(lib, model, meas, r, res.p_model, p0)[0]
    assert np.abs(spike).max() > 100 * np.abs(tau).max()
    # Continuity: no jump between samples while the start fades out.
    early = paper_result.t < cfg.control.start_time
    assert np.abs(np.diff(paper_result["tau"][early], axis=0)).max() < 1.0
    # After start_time the captured offsets change nothing.
    lay = model.state
    xk[lay["t"].offset] = cfg.control.start_time + 1.0
    moved = xk.copy()
    moved[lay["offset"].offset:lay["offset"].stop] += 0.3
    a = lib.controller(meas, r, xk, res.p_model, res.p_ctrl)[0].copy()
    b = lib.controller(meas, r, moved, res.p_model, res.p_ctrl)[0].copy()
    np.testing.assert_array_equal(a, b)


def test_a_held_start_takes_over_at_the_drives_torque_and_fades_into_the_law(paper_result, lib, model):
    """With held = 1 (P_init_held) the first tau is tau_prev on every joint, not the model's
    holding torque; the alpha joints' difference then fades with the start's blend, s(T/2) = 1/2."""
    res, cfg = paper_result.resolved, paper_result.config
    meas = np.concatenate([paper_result[s][0] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[s][0] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    lay = model.state
    tau_model, xk_model, _, _ = _first_sample(lib, model, meas, r, res.p_model, res.p_ctrl)
    tau_held = tau_model + np.array([1.5, -2.0])  # what a model 10 to 30 % off in K leaves undone
    x0 = np.zeros(lay.size)
    x0[lay["tau_prev"].offset:lay["tau_prev"].stop] = tau_held
    x0[lay["held"].offset] = 1.0
    tau, xk_held, _, _ = (o.copy() for o in lib.controller(meas, r, x0, res.p_model, res.p_ctrl))
    np.testing.assert_allclose(tau, tau_held, rtol=0, atol=1e-12)
    assert np.abs(tau - tau_model).min() > 1.0
    # Halfway through the start, with every other state alike, alpha's torque is half way back.
    a = [j for j in range(2) if j not in cfg.sigma]
    for xk in (xk_model, xk_held):
        xk[lay["t"].offset] = cfg.control.start_time / 2
    xk_held[lay["tau_prev"].offset:lay["tau_prev"].stop] = xk_model[lay["tau_prev"].offset:lay["tau_prev"].stop]
    half_model = lib.controller(meas, r, xk_model, res.p_model, res.p_ctrl)[0][a].copy()
    half_held = lib.controller(meas, r, xk_held, res.p_model, res.p_ctrl)[0][a].copy()
    np.testing.assert_allclose(half_held - half_model, 0.5 * (tau_held - tau_model)[a], rtol=1e-9, atol=1e-12)


def test_rho_come_in_inner_loop_first(paper_result):
    """During the start, rho3 is full at T/3, rho2 at 2T/3, rho1 at T, each on a quintic smoothstep."""
    cfg = paper_result.config
    T, t = cfg.control.start_time, paper_result.t
    full = cfg.control.rho[:, 0]
    for i, end in enumerate((T, 2 * T / 3, T / 3)):
        x = np.clip(t / end, 0, 1)
        expected = full[i] * x**3 * (10 - 15 * x + 6 * x**2)  # 1 - s(t), written out
        np.testing.assert_allclose(paper_result["rho"][:, i], expected, rtol=1e-12, atol=1e-12)
    # At T/2: rho1 half in (the smoothstep is symmetric), rho2 at x = 3/4: 0.75^3 (10 - 11.25 + 3.375), rho3 full.
    k = np.searchsorted(t, T / 2)
    np.testing.assert_allclose(paper_result["rho"][k] / full, [0.5, 0.896484375, 1.0], rtol=1e-12)


def test_force_controller_does_not_wind_up_while_clipped(paper_result, lib, model):
    """A constant force error with tau_sigma clipped at 1 N m for 2 s: with L_aw = Bc Dc^-1 the
    integrator stays where the clipped torque puts it; with L_aw = 0 it runs away."""
    res = paper_result.resolved
    k = 5000
    meas = np.concatenate([paper_result[s][k] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    meas[-1] += 2.0  # a 2 N force error, held
    r = np.concatenate([paper_result[s][k] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    lay, ctrl = model.state, model.control
    xc = slice(lay["xc"].offset, lay["xc"].stop)

    def run(p_ctrl):
        """xc after 0.2 s and after 2 s of the held error, and the last flags and torque."""
        xk = np.zeros(lay.size)
        xk[lay["started"].offset], xk[lay["t"].offset] = 1.0, 10.0
        seen = []
        for k in range(20000):
            tau, xk_next, _, flags = lib.controller(meas, r, xk, res.p_model, p_ctrl)
            xk = xk_next.copy()
            if k + 1 in (2000, 20000):
                seen.append(xk[xc].copy())
        return seen, int(np.asarray(flags).ravel()[0]), tau.copy()

    p = res.p_ctrl.copy()
    p[ctrl["tau_max"].offset:ctrl["tau_max"].stop] = [np.inf, 1.0]
    (early, late), flags, tau = run(p)
    assert flags & 32 and abs(tau[1]) == 1.0
    Cc = p[ctrl["Cc"].offset:ctrl["Cc"].stop].reshape(ctrl["Cc"].shape, order="F")
    # The state stays where its own output is near the limit: ready to leave saturation at once.
    assert 0.5 < abs((Cc @ late)[0]) < 2.0
    p_off = p.copy()
    p_off[ctrl["L_aw"].offset:ctrl["L_aw"].stop] = 0.0
    (early_off, late_off), _, _ = run(p_off)
    # The plain PID winds up: its state's output sits far past the limit.
    assert abs((Cc @ late_off)[0]) > 10 and abs((Cc @ early_off)[0]) > 10

def test_velocity_estimator_is_the_observer_it_says(lib, model, envelope):
    """diag's dq_used against the recurrence v+ = v + Ts(w^2 (y - p)), p+ = p + Ts(v+ + 2 zeta w (y - p)),
    written here in NumPy, on a sinusoid; and it converges to the true derivative."""
    p_model, p_ctrl = envelope.params(), envelope.p_ctrl(model.control)
    ctrl, lay, dg = model.control, model.state, model.diagnostics
    Ts, w, zeta = 1e-4, 200.0, 0.9
    p_ctrl[ctrl["period"].offset] = Ts
    p_ctrl[ctrl["start_time"].offset] = 0.0
    p_ctrl[ctrl["estimator"].offset:ctrl["estimator"].stop] = [1.0, w, zeta, 0.0]
    meas, r = envelope.measurement(), envelope.reference()
    xk = np.zeros(lay.size)
    t = np.arange(3000) * Ts
    y = 0.3 + 0.05 * np.sin(7 * t)
    est = []
    for k in range(len(t)):
        meas[0] = y[k]
        _, xk_next, d, _ = lib.controller(meas, r, xk, p_model, p_ctrl)
        est.append(d[dg["dq_used"].offset])
        xk = xk_next.copy()
    pos, vel = y[0], None
    want = []
    for k in range(len(t)):
        if vel is None:  # first sample: on the measurement, at the reference's velocity
            vel = r[1]
        err = y[k] - pos
        vel = vel + Ts * w**2 * err
        pos = pos + Ts * (vel + 2 * zeta * w * err)
        want.append(vel)
    np.testing.assert_allclose(est, want, rtol=1e-15, atol=1e-15)  # bit-identical achieved
    late = t > 0.2
    lag = 2 * zeta / w  # first-order lag of the estimate at low frequency
    true_late = 0.35 * np.cos(7 * (t[late] - lag))
    assert np.max(np.abs(np.array(est)[late] - true_late)) < 0.01


def test_the_integral_of_e1_advances_by_period_e1_and_holds_while_clipped(paper_result, lib, model):
    """z' = e1 past the start (conditional integration: z holds on a sample whose torque is clipped)."""
    res = paper_result.resolved
    k = 50000
    meas = np.concatenate([paper_result[s][k] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[s][k] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    lay, ctrl = model.state, model.control
    xk = np.zeros(lay.size)
    xk[lay["started"].offset], xk[lay["t"].offset] = 1.0, 10.0
    xk[lay["z"].offset] = 0.25
    p = res.p_ctrl.copy()
    p[ctrl["KI"].offset] = 3.0
    period = p[ctrl["period"].offset]
    z_next = lib.controller(meas, r, xk, res.p_model, p)[1][lay["z"].offset]
    assert z_next == pytest.approx(0.25 + period * (meas[0] - r[0]), rel=1e-14, abs=0)
    p[ctrl["tau_max"].offset:ctrl["tau_max"].stop] = 1e-3  # every torque clipped
    _, xk_next, _, flags = lib.controller(meas, r, xk, res.p_model, p)
    assert int(np.asarray(flags).ravel()[0]) & 32 and xk_next[lay["z"].offset] == 0.25


def friction_by_hand(meas, r, p_model, mu_hat, v_smooth, measured, lam):
    """Q = Jz^T F of the paper arm's wall (normal x, slip along z): F = -mu^ lambda u(v), v the tip's z
    velocity for the law's q' (measured) or the reference's made tangent, J^T q' = 0 (desired)."""
    from test_contact import tip_jacobian
    q, dq = meas[:2], meas[2:4]
    J = ref.J(q, p_model)[:, 0]
    dq_ref = np.array([r[1], -J[0] * r[1] / J[1]])
    Jz = tip_jacobian(q, p_model)[1]
    v = Jz @ (dq if measured else dq_ref)
    return Jz * (-mu_hat * lam * v / np.sqrt(v**2 + v_smooth**2))


def test_the_low_pass_on_lambda_starts_on_the_measurement(config, envelope):
    """At the first sample after init (started = 0) the filter's state is the measured lambda,
    whatever it held, so the compensation does not ramp up from zero at contact."""
    m = SymbolicModel.of(Structure(robot=config.robot.name, sigma=(1,), n_xc=2, compensation=(True,)))
    f = controller(m)
    for _ in range(20):
        meas = envelope.measurement()
        p_ctrl = np.concatenate([envelope.p_ctrl(control_layout(2, 1, 2)), [0.3, 0.05, 1.0, 0.02]])
        x = envelope.any_controller_state(m.state)
        x[m.state["started"].offset] = 0.0
        xk_next = np.array(f(meas, envelope.reference(), x, envelope.params(), p_ctrl)[1]).ravel()
        assert xk_next[m.state["lambda_f"].offset] == meas[8]


def test_friction_compensation_matches_numpy(config, envelope):
    """The law with friction compensation on the paper arm's wall: h^ - Q^ in (12), -K^-1 Q^_sigma in
    (47) and -Q^_sigma in the sigma torque, Q^ from the slip of the reference or of the measurement
    and from lambda through its low pass (backward Euler: lambda_f + h / (h + T) (lambda - lambda_f))."""
    m = SymbolicModel.of(Structure(robot=config.robot.name, sigma=(1,), n_xc=2, compensation=(True,)))
    assert m.control.names()[-4:] == ("mu_hat", "v_smooth_hat", "slip_measured", "lambda_filter")
    assert m.state.names()[-1] == "lambda_f"
    f = controller(m)
    for k in range(200):
        meas, r, xc = envelope.measurement(), envelope.reference(), envelope.rng.uniform(-1, 1, 2)
        p_model = envelope.params()
        mu_hat, v_smooth, measured = envelope.rng.uniform(0, 1), envelope.rng.uniform(1e-3, 0.2), k % 2
        T = envelope.rng.choice([0.0, envelope.rng.uniform(1e-4, 0.1)])
        p_ctrl = np.concatenate([envelope.p_ctrl(control_layout(2, 1, 2)), [mu_hat, v_smooth, measured, T]])
        lambda_f = envelope.rng.uniform(0, 20)
        tau, xk_next, d, flags = (np.array(o).ravel() for o in f(
            meas, r, envelope.controller_state(m.state, xc, lambda_f=[lambda_f]), p_model, p_ctrl))
        h = ref.gains(p_ctrl, m.control)["period"][0]
        filtered = lambda_f + h / (h + T) * (meas[8] - lambda_f)
        assert xk_next[m.state["lambda_f"].offset] == pytest.approx(filtered, rel=1e-12, abs=1e-12)
        Q = friction_by_hand(meas, r, p_model, mu_hat, v_smooth, measured, filtered)
        want = ref.controller(meas, r, xc, p_model, ref.gains(p_ctrl, m.control), Q=Q)
        xc_next = xk_next[m.state["xc"].offset:m.state["xc"].stop]
        z_next = xk_next[m.state["z"].offset:m.state["z"].stop]
        got = (tau, xc_next) + tuple(d[b.offset:b.stop] for b in m.diagnostics.blocks[:5]) + (flags, z_next)
        _compare(got, want)
        assert np.abs(Q).max() > 0 or mu_hat * meas[8] < 1e-9  # the check is not vacuous

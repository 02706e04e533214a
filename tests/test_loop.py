"""The closed loop of the paper scenario: accuracy targets, drift, and the C loop against a Python loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from codegen.config import StartTorque
from runtime.loop import simulate

SEEDS = [0, 2, 3, 4, 5, 6]


def _check_targets(result):
    m = result.metrics
    peak = max(abs(v) for p in result.config.lambda_d for v in p.value)
    assert result.ok, result.status_text
    assert all(np.all(np.isfinite(v)) for v in result.signals.values())
    assert m["position_error_max"] <= 5e-3
    assert m["force_error_rms"] <= 0.03 * peak
    assert m["constraint_residual_max"] <= 1e-8


def test_paper_scenario_meets_the_targets(paper_result):
    _check_targets(paper_result)
    assert len(paper_result.t) == 100001
    assert paper_result.t[-1] == pytest.approx(10.0)


def test_paper_run_is_as_accurate_as_measured(paper_result):
    """Limits a stated few times above what the run achieves; the targets above are the
    paper's and sit 30x above its position error, so a bug costing 10x (g-hat dropped from
    (18): 1.24e-3 rad) would pass them. Achieved: 1.66e-4 rad, and |phi| 3.3e-15 over the
    whole run (rounding: Baumgarte holds the drift there)."""
    assert paper_result.metrics["position_error_max"] <= 5e-4
    assert np.max(np.abs(paper_result["phi"])) <= 3e-14


@pytest.mark.parametrize("seed", SEEDS)
def test_targets_hold_for_other_mismatch_draws(config, lib, seed):
    _check_targets(simulate(dataclasses.replace(config, seed=seed), lib))


def test_tracking_actually_happens(paper_result):
    """The targets are not met by accident: q1 moves by its full amplitude and lambda follows its ramps."""
    q1 = paper_result["q"][:, 0]
    assert np.ptp(q1) > 0.19
    lam = paper_result["lambda"][:, 0]
    t = paper_result.t
    assert lam[np.searchsorted(t, 5.0)] == pytest.approx(10.0, abs=0.5)
    assert lam[np.searchsorted(t, 9.5)] == pytest.approx(7.0, abs=0.5)


@pytest.mark.parametrize("substeps, estimator", [(1, None), (3, None), (1, "derivative"), (1, "model")])
def test_one_call_loop_equals_a_python_loop_of_per_step_calls(config, lib, substeps, estimator):
    """Zero-order hold, substeps and logging of the C driver, step by step from Python with the
    full law: through a short bumpless start into the samples where the C runs the steady law
    (and, with the model-driven observer on, keeps the full one), with each velocity estimator."""
    from codegen.config import Estimator

    est = None if estimator is None else Estimator(omega=300.0, zeta=1.0, model=estimator == "model")
    cfg = dataclasses.replace(config, simulation=dataclasses.replace(
        config.simulation, t_end=0.02, substeps=substeps), estimator=est,
        control=dataclasses.replace(config.control, start_time=0.005))
    result = simulate(cfg, lib)
    res = result.resolved
    x, xc = result.x0.copy(), np.zeros(lib.manifest.layouts["state"].size)
    ref = np.column_stack([result[k] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    for k in range(len(result.t)):
        lam, phi, _ = (v.copy() for v in lib.plant_output(x, res.p_plant, res.p_sim))
        meas = np.concatenate([x, lam])
        tau, xc_next, _, _ = (v.copy() for v in lib.controller(meas, ref[k], xc, res.p_model, res.p_ctrl))
        np.testing.assert_array_equal(result["q"][k], x[:2])
        np.testing.assert_array_equal(result["lambda"][k], lam)
        np.testing.assert_array_equal(result["tau"][k], tau)
        np.testing.assert_array_equal(result["phi"][k], phi)
        xc = xc_next
        for _ in range(substeps):
            x = lib.plant_rk4(x, tau, res.p_plant, res.p_sim)[0].copy()


# The C plant against the NumPy plant, per block of [q; q'; theta; theta']: about 10x what the
# closed loops achieve (0, 1.2e-16, 3.2e-15, 2.1e-12; theta' carries the rounding of tau ~ 1e4).
STATE_ATOL = np.repeat([1e-14, 1e-15, 3e-14, 2e-11], 2)


def _assert_state(got, x, k):
    err = np.abs(got - x)
    assert np.all(err <= STATE_ATOL), (k, err)


def _asymmetric(config):
    """paper_fig4 with the symmetries that hide bugs broken: K3 != K4, three different eps,
    omega != 1 with a phase, unequal links, and the integral and the stiff-joint feedforward on."""
    names = config.robot.param_names
    plant = list(config.plant)
    plant[names.index("l2")], plant[names.index("lc2")] = 0.9, 0.4
    q = dataclasses.replace(config.q_d[0], omega=1.3, phase=0.4)
    return dataclasses.replace(config, plant=tuple(plant), q_d=(q,), control=dataclasses.replace(
        config.control, K3=(12.0,), K4=(7.0,), eps=(0.1, 0.15, 0.2), KI=(2.0,), feedforward=True))


@pytest.mark.parametrize("variant", ["paper", "asymmetric"])
def test_generated_closed_loop_matches_a_numpy_closed_loop(config, lib, model, variant):
    """0.05 s of the whole loop, controller and plant both in plain NumPy from the paper
    (with the bumpless start off: the paper's law from the first sample)."""
    import paper_numpy as ref

    base = config if variant == "paper" else _asymmetric(config)
    cfg = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, t_end=0.05),
                              control=dataclasses.replace(base.control, start_time=0.0))
    result = simulate(cfg, lib)
    res = result.resolved
    gains = ref.gains(res.p_ctrl, model.control)
    gains["feedforward"] = np.array([float(cfg.control.feedforward)])  # the config's word, not p_ctrl's
    h, a, b = res.p_sim
    x, xc, z = result.x0.copy(), np.zeros(2), np.zeros(1)
    for k in range(len(result.t)):
        _, lam = ref.augmented(x[:2], x[2:4], x[4:6], res.p_plant, a, b)
        r = np.array([result[key][k, 0] for key in ("qd", "dqd", "ddqd", "lambda_d")])
        tau, xc, *_, z = ref.controller(np.concatenate([x, lam]), r, xc, res.p_model, gains, z=z)
        _assert_state(np.concatenate([result[key][k] for key in ("q", "dq", "theta", "dtheta")]), x, k)
        np.testing.assert_allclose(result["tau"][k], tau, rtol=1e-9, atol=1e-9)  # 2.5e-10 achieved
        x = ref.plant_rk4(x, tau, res.p_plant, h, a, b)


def test_references_and_metrics_against_the_configs_formulas(paper_result):
    """q1^d = 0.4 + 0.1 sin t and the knots of lambda^d, written out here from paper_fig4.toml,
    and the metrics recomputed from the run's own arrays."""
    r, t = paper_result, paper_result.t
    np.testing.assert_allclose(r["qd"][:, 0], 0.4 + 0.1 * np.sin(t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["dqd"][:, 0], 0.1 * np.cos(t), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["ddqd"][:, 0], -0.1 * np.sin(t), rtol=0, atol=1e-15)
    knots = [(0.0, 5.0), (2.0, 5.0), (4.0, 10.0), (6.0, 10.0), (7.0, 7.0), (10.0, 7.0)]
    lam_d = np.empty_like(t)
    for i, ti in enumerate(t):
        for (t0, v0), (t1, v1) in zip(knots, knots[1:]):
            if t0 <= ti <= t1:
                lam_d[i] = v0 + (v1 - v0) * (ti - t0) / (t1 - t0)
                break
    np.testing.assert_allclose(r["lambda_d"][:, 0], lam_d, rtol=0, atol=1e-14)  # bit-identical achieved
    after = t >= 3.0
    e = r["q"][after, 0] - (0.4 + 0.1 * np.sin(t[after]))
    f = r["lambda"][after, 0] - lam_d[after]
    m = r.metrics
    assert m["position_error_max"] == pytest.approx(np.max(np.abs(e)), rel=1e-12)
    assert m["position_error_rms"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert m["force_error_rms_relative"] == pytest.approx(np.sqrt(np.mean(f**2)) / 10.0, rel=1e-12)
    assert m["constraint_residual_max"] == pytest.approx(np.max(np.abs(r["phi"][after])), rel=1e-12)
    assert m["samples"] == np.count_nonzero(after) and m["samples_computed"] == len(t)
    assert m["lambda_min"] == pytest.approx(np.min(r["lambda"]), rel=0)


def test_generated_closed_loop_matches_numpy_started_off_the_wall(config, lib, model):
    """The same comparison from a start 2 mm off the wall and moving off it, where the Baumgarte
    terms of both plants pull it back (the on-wall start hides them: phi = phi' = 0 there)."""
    import paper_numpy as ref

    cfg = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.05),
                              control=dataclasses.replace(config.control, start_time=0.0))
    on_wall = simulate(cfg, lib)
    res, lay = on_wall.resolved, lib.manifest.layouts
    x0 = on_wall.x0.copy()
    x0[1] += 2e-3   # q2: off the wall
    x0[3] += 0.05   # q2': moving off it
    refs = np.column_stack([on_wall[k] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    n = len(refs)
    status, log, _, _, _, _ = lib.simulate(n, 1, x0, np.zeros(lay["state"].size), np.zeros(lay["hardware_state"].size),
                                           refs, res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw)
    assert status & 0x3FF & ~32 == 0 and len(log) == n
    x_c = log[:, lay["log"]["q"].offset:lay["log"]["dtheta"].stop]
    tau_c = log[:, lay["log"]["tau"].offset:lay["log"]["tau"].stop]
    phi_c = log[:, lay["log"]["phi"].offset]
    gains = ref.gains(res.p_ctrl, model.control)
    h, a, b = res.p_sim
    x, xc, z = x0.copy(), np.zeros(2), np.zeros(1)
    for k in range(n):
        _, lam = ref.augmented(x[:2], x[2:4], x[4:6], res.p_plant, a, b)
        tau, xc, *_, z = ref.controller(np.concatenate([x, lam]), refs[k], xc, res.p_model, gains, z=z)
        _assert_state(x_c[k], x, k)
        np.testing.assert_allclose(tau_c[k], tau, rtol=1e-9, atol=1e-9)
        x = ref.plant_rk4(x, tau, res.p_plant, h, a, b)
    # Off the wall, phi follows phi'' + 2 a phi' + b^2 phi = 0; with a = b (critical damping),
    # phi(t) = (phi0 + (phi0' + a phi0) t) exp(-a t), whatever the controller does.
    assert a == b and abs(phi_c[0]) > 1e-4
    phi0 = ref.phi(x0[:2], res.p_plant)[0]
    dphi0 = (ref.J(x0[:2], res.p_plant).T @ x0[2:4])[0]
    t = np.arange(n) * h
    np.testing.assert_allclose(phi_c, (phi0 + (dphi0 + a * phi0) * t) * np.exp(-a * t), rtol=1e-11, atol=1e-14)  # 1.8e-15


def _fused_and_apart(cfg, lib=None):
    a, b = simulate(cfg, lib, fuse=True), simulate(cfg, lib, fuse=False)
    assert a.status == b.status
    np.testing.assert_array_equal(a.row_status, b.row_status)
    for name, v in b.signals.items():
        np.testing.assert_array_equal(a[name], v, err_msg=name)
    return a


@pytest.mark.parametrize("case", ["start", "substeps", "hardware_estimator", "model_observer"])
def test_fused_loop_gives_the_bits_of_the_loop_taken_apart(config, lib, case):
    """The fused sample (and its steady variant) against plant_output, the law and RK4 called in turn:
    across the bumpless start into the steady law, with 3 substeps, and with the estimator on."""
    import tomllib

    from codegen.config import parse
    from conftest import HARDWARE

    if case == "start":
        cfg = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=2.3),
                                  control=dataclasses.replace(config.control, start_time=0.2))
    elif case == "substeps":
        cfg = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.3, substeps=3),
                                  control=dataclasses.replace(config.control, start_time=0.1))
    else:  # the hardware scenario's controller (estimator on, torque limit) on ideal hardware
        data = tomllib.loads(HARDWARE.read_text())
        data["simulation"].update(t_end=0.5, metrics_from=0.0)
        data["estimator"]["model"] = case == "model_observer"
        del data["actuators"], data["sensors"]
        cfg = parse(data, HARDWARE)
    result = _fused_and_apart(cfg, lib)
    assert lib.fuses(result.resolved.p_hw), "the fused path did not run"
    assert result.ok and len(result.t) == cfg.simulation.n_steps + 1


def test_real_hardware_is_not_fused(lib):
    """Encoders, a noisy force sensor and a torque limit: the sample is taken apart (the fused one
    has no sensors or actuators in it); one non-ideal entry is enough."""
    from conftest import HARDWARE
    from codegen.config import load_config
    from runtime.resolve import resolve

    cfg = load_config(HARDWARE)
    p_hw = resolve(cfg, lib, np.array([0.4, 1.8])).p_hw
    assert not lib.fuses(p_hw)
    ideal = np.zeros_like(p_hw)
    lay = lib.manifest.layouts["hardware"]
    ideal[lay["tau_limit"].offset:lay["tau_rate"].stop] = np.inf
    assert lib.fuses(ideal)
    for block in lay.blocks:
        if block.name == "contact_fatal":
            continue
        for i in range(block.offset, block.stop):
            one = ideal.copy()
            one[i] = 1.0 if block.name not in ("tau_limit", "tau_rate") else 1e9
            assert not lib.fuses(one), (block.name, i - block.offset)


def test_fused_loop_stops_where_the_loop_taken_apart_stops(lib):
    """A fatal stop part way (a force reference that asks the wall to pull, so the true lambda
    goes negative): the same rows, the same stopping sample and the same status."""
    import tomllib

    from codegen.config import parse
    from conftest import PAPER
    from runtime import errors

    data = tomllib.loads(PAPER.read_text())
    data["simulation"].update(t_end=2.0, metrics_from=0.0)
    data["control"]["start_time"] = 0.1
    data["reference"]["lambda"] = [{"t": [0.0, 0.2, 0.6], "value": [5.0, 5.0, 20.0]}]
    cfg = parse(data, PAPER)
    # [reference] refuses a pulling force; the fault is made past the reader.
    cfg = dataclasses.replace(cfg, lambda_d=(dataclasses.replace(cfg.lambda_d[0], value=(5.0, 5.0, -20.0)),))
    faults = []
    for fuse in (True, False):
        with pytest.raises(errors.ControllerFault) as fault:
            simulate(cfg, lib, fuse=fuse)
        faults.append(fault.value.result)
    a, b = faults
    assert lib.fuses(a.resolved.p_hw)
    assert 1 < len(a.t) < cfg.simulation.n_steps and a.status == b.status
    for name, v in b.signals.items():
        np.testing.assert_array_equal(a[name], v, err_msg=name)


@pytest.mark.parametrize("fuse", [True, False])
def test_a_non_finite_controller_state_is_a_non_finite_input(config, lib, fuse):
    """A NaN in the controller state a call starts from: NONFINITE_INPUT at the first sample, tau
    zero, the run stopped there, fused or not."""
    from runtime import errors

    result = simulate(dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.01)),
                      lib)
    res = result.resolved
    lay = lib.manifest.layouts
    xk0 = np.zeros(lay["state"].size)
    xk0[lay["state"]["z"].offset] = np.nan
    ref = np.column_stack([result[k] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    status, log, row_status, *_ = lib.simulate(len(ref), 1, result.x0, xk0, np.zeros(lay["hardware_state"].size),
                                               ref, res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw,
                                               fuse=fuse)
    assert lib.fuses(res.p_hw)
    assert status & errors.Status.NONFINITE_INPUT and len(log) == 1 and row_status[0] == errors.Status.NONFINITE_INPUT
    np.testing.assert_array_equal(log[0, lay["log"]["tau"].offset:lay["log"]["tau"].stop], 0.0)


def test_a_held_start_takes_over_at_the_plants_own_holding_torque(config, lib):
    """start_torque = "held": the simulation's P_init_held torque is the true plant's, (2) at
    rest with the config's own k and f (not the model's), so the first torque applied is it."""
    from runtime.loop import initial_controller_state, run_start

    held = dataclasses.replace(config, control=dataclasses.replace(config.control, start_torque=StartTorque.HELD))
    p_plant = np.array(config.plant)
    x0 = run_start(held, lib, p_plant, np.zeros(1))[2]
    xk = initial_controller_state(held, lib, x0, p_plant)
    lay = lib.manifest.layouts["state"]
    value = dict(zip(config.robot.param_names, config.plant))
    K, F = (np.array([value[f"{p}{j}"] for j in (1, 2)]) for p in ("k", "f"))
    q, theta, dtheta = x0[0:2], x0[4:6], x0[6:8]
    want = F * dtheta - K * (q - theta)
    np.testing.assert_allclose(xk[lay["tau_prev"].offset:lay["tau_prev"].stop], want, rtol=1e-14)
    assert xk[lay["held"].offset] == 1.0
    assert not initial_controller_state(config, lib, x0, p_plant).any()  # "model": P_init's zeros
    result = simulate(dataclasses.replace(held, simulation=dataclasses.replace(held.simulation, t_end=0.01)), lib)
    np.testing.assert_allclose(result["tau"][0], want, rtol=1e-12)


def test_the_start_residual_is_the_plants_phi_at_the_start_and_its_tolerance_the_plants_size(paper_result):
    """Against the paper's phi in NumPy at the run's own x0, and 1e-14 x max(1, max |p|)."""
    import paper_numpy as ref

    m, p = paper_result.metrics, np.array(paper_result.config.plant)
    assert m["start_residual"] == pytest.approx(abs(ref.phi(paper_result.x0[:2], p)[0]), abs=1e-16)
    assert m["start_residual_tolerance"] == 1e-14 * max(1.0, np.max(np.abs(p)))
    assert m["start_residual"] <= m["start_residual_tolerance"]


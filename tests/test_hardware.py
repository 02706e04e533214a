"""The simulated robot's sensors and actuators (the C loop of ``*_simulate``), each against its definition."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from codegen.config import ConfigError, parse
from runtime import errors
from conftest import HARDWARE, PAPER
from runtime.loop import simulate


def _config(path: Path = PAPER, t_end: float = 0.2, **tables):
    data = tomllib.loads(path.read_text())
    data["simulation"]["t_end"] = t_end
    data["simulation"]["metrics_from"] = 0.0
    for key, value in tables.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key].update(value)
        else:
            data[key] = value
    return parse(data, path)


def test_encoder_reading_is_the_count_below_the_true_angle():
    counts = 2**12
    r = simulate(_config(sensors={"q": {"counts_per_rev": counts}, "theta": {"counts_per_rev": counts}}))
    step = 2 * math.pi / counts
    for name in ("q", "theta"):
        true, meas = r[name], r[f"{name}_meas"]
        np.testing.assert_allclose(meas / step, np.round(meas / step), rtol=0, atol=1e-12)  # 1.1e-13 achieved
        assert np.all(meas <= true) and np.all(true - meas < step)
        assert np.unique(meas[:, 0]).size > 1  # the arm moved across counts


def test_force_sensor_noise_has_the_configured_sigma_and_no_memory():
    sigma = 0.5
    r = simulate(_config(t_end=1.0, sensors={"seed": 3, "lambda": {"noise": sigma}},
                         control={"start_time": 0.0}))
    e = (r["lambda_meas"] - r["lambda"])[:, 0]
    n = e.size
    assert abs(np.std(e) / sigma - 1) < 4 / math.sqrt(2 * n)  # sd of a sample sd: sigma / sqrt(2 n)
    assert abs(np.mean(e)) < 4 * sigma / math.sqrt(n)
    assert abs(np.corrcoef(e[1:], e[:-1])[0, 1]) < 4 / math.sqrt(n)


def test_bias_is_added_exactly():
    r = simulate(_config(sensors={"lambda": {"bias": 0.3}, "dq": {"bias": -0.01}}))
    np.testing.assert_allclose(r["lambda_meas"] - r["lambda"], 0.3, rtol=0, atol=1e-15)  # 1.7e-16 achieved
    np.testing.assert_allclose(r["dq_meas"] - r["dq"], -0.01, rtol=0, atol=1e-16)  # 5e-18 achieved


def test_delay_is_an_exact_shift_and_starts_on_the_first_reading():
    d = 3
    r = simulate(_config(sensors={"q": {"delay": d}, "lambda": {"delay": 1}}))
    np.testing.assert_array_equal(r["q_meas"][d:], r["q"][:-d])
    np.testing.assert_array_equal(r["q_meas"][:d], np.repeat(r["q"][:1], d, axis=0))
    np.testing.assert_array_equal(r["lambda_meas"][1:], r["lambda"][:-1])
    np.testing.assert_array_equal(r["theta_meas"], r["theta"])  # undelayed channels untouched


def test_a_run_is_the_same_bits_whatever_its_chunking():
    cfg = _config(HARDWARE, t_end=0.3)
    whole = simulate(cfg, chunk=100_000)
    for chunk in (1, 7, 1000):
        part = simulate(cfg, chunk=chunk)
        for name, v in whole.signals.items():
            np.testing.assert_array_equal(part[name], v, err_msg=f"{name}, chunk {chunk}")
    other = simulate(cfg, sensor_seed=cfg.sensors.seed + 1)
    assert not np.array_equal(other["lambda_meas"], whole["lambda_meas"])


def test_ideal_sensors_written_out_change_nothing():
    ideal = {"q": {"counts_per_rev": 0, "noise": 0.0, "bias": 0.0, "delay": 0}, "lambda": {"noise": 0.0}}
    a, b = simulate(_config()), simulate(_config(sensors=ideal))
    for name, v in a.signals.items():
        np.testing.assert_array_equal(b[name], v, err_msg=name)
    np.testing.assert_array_equal(a["q_meas"], a["q"])


def _actuator_recurrence(tau, dt, limit, rate, lag):
    """The applied torque written out: lag, then rate limit, then torque limit; the first command as is."""
    want = np.empty_like(tau)
    prev = tau[0].copy()  # the actuator already gives the first command
    for k in range(len(tau)):
        v = tau[k].copy()
        for j in range(tau.shape[1]):
            if lag[j] > 0:
                v[j] = prev[j] + (1 - math.exp(-dt / lag[j])) * (v[j] - prev[j])
            v[j] = prev[j] + np.clip(v[j] - prev[j], -rate[j] * dt, rate[j] * dt)
            v[j] = np.clip(v[j], -limit[j], limit[j])
        want[k] = prev = v
    return want


def test_actuator_lag_and_rate_limit_against_their_recurrences():
    """Each model where it binds: the lag on joint 1 (the command moves faster than 20 ms), the
    rate limit on joint 2 (20 N m/s, below what the start asks)."""
    dt = 1e-4
    r = simulate(_config(t_end=0.5, actuators={"rate_max": [0.0, 20.0], "lag": [0.02, 0.0]}))
    tau, applied = r["tau"], r["tau_applied"]
    want = _actuator_recurrence(tau, dt, [np.inf, np.inf], [np.inf, 20.0], [0.02, 0.0])
    np.testing.assert_allclose(applied, want, rtol=1e-15, atol=1e-15)  # bit-identical achieved
    assert np.abs(applied[:, 0] - tau[:, 0]).max() > 1e-2  # the lag did act
    steps = np.abs(np.diff(applied[:, 1]))
    assert np.count_nonzero(np.isclose(steps, 20.0 * dt, rtol=1e-9)) > 100  # and the rate limit bound


def test_actuator_torque_limit_against_its_recurrence():
    dt = 1e-4
    r = simulate(_config(actuators={"tau_max": [8.0, 0.0]}, control={"start_time": 0.0}))
    tau, applied = r["tau"], r["tau_applied"]
    want = _actuator_recurrence(tau, dt, [8.0, np.inf], [np.inf, np.inf], [0.0, 0.0])
    np.testing.assert_allclose(applied, want, rtol=1e-15, atol=1e-15)  # bit-identical achieved
    assert tau[:, 0].min() < -8 and np.abs(applied[:, 0]).max() == 8.0  # the command did exceed the limit


def test_a_pulling_wall_stops_the_run_by_default_and_only_warns_when_asked():
    # The paper's shipped gains under a 30 N m limit with a short start: the arm is lost and pulls on the wall.
    setup = {"control": {"tau_max": [30.0, 30.0], "start_time": 0.5}}
    with pytest.raises(errors.ContactLost, match="contact lost") as stop:
        simulate(_config(t_end=3.0, **setup))
    r = stop.value.result
    assert r["lambda"][-1, 0] < 0 < r["lambda"][:-1, 0].min()
    assert r.row_status[-1] & errors.Status.CONTACT_LOST
    warn = _config(t_end=3.0, simulation={"contact_lost": "warn"}, **setup)
    try:
        w = simulate(warn)
    except errors.ControllerFault as fault:  # it may still diverge later, for another reason
        assert not isinstance(fault, errors.ContactLost)
        w = fault.result
    pulled = w["lambda"][:, 0] < 0
    assert pulled.any() and len(w.t) > len(r.t)
    np.testing.assert_array_equal((w.row_status & errors.Status.CONTACT_LOST) > 0, pulled)


@pytest.mark.parametrize("tables, key", [
    ({"reference": {"lambda": [{"t": [0.0, 1.0], "value": [5.0, 0.0]}]}}, "reference.lambda[0].value"),
    ({"sensors": {"q": {"delay": 17}}}, "sensors.q.delay"),
    ({"sensors": {"dq": "none"}}, "sensors"),
    ({"sensors": {"lambda": "none"}}, "sensors.lambda"),
    ({"actuators": {"tau_max": [-1.0, 3.0]}}, "actuators.tau_max"),
])
def test_impossible_hardware_is_refused_naming_the_key(tables, key):
    data = tomllib.loads(PAPER.read_text())
    for k, v in tables.items():
        data.setdefault(k, {}).update(v)
    with pytest.raises(ConfigError) as refused:
        parse(data, PAPER)
    assert f"[{key}]" in str(refused.value) and "\n" not in str(refused.value)


def _full(path: Path, **tables):
    """``path`` as shipped (10 s, metrics after 3 s), with tables replaced or merged."""
    data = tomllib.loads(path.read_text())
    for key, value in tables.items():
        data.setdefault(key, {}).update(value)
    return parse(data, path)


@pytest.mark.parametrize("seed", range(1, 7))
def test_hardware_config_meets_its_targets(seed):
    """The hardware scenario on seeds 1-6 (model draw and sensor noise), every target of the config's [targets]."""
    from runtime import verdict

    cfg = _full(HARDWARE, model={"seed": seed}, sensors={"seed": seed})
    result = simulate(cfg)
    checks = verdict.checks(result.metrics, cfg)
    assert verdict.passed(checks), [c.line() for c in checks if not c.passed]
    # The hardware targets, written out, on the run's own arrays.
    after = result.t >= 3.0
    assert np.max(np.abs(result["q"][after, 0] - result["qd"][after, 0])) <= 5e-3
    e = result["lambda"][after, 0] - result["lambda_d"][after, 0]
    assert np.sqrt(np.mean(e**2)) <= 0.05 * 10.0
    assert np.max(np.abs(result["tau_applied"])) <= 30.0 and np.min(result["lambda"]) > 0


def test_the_integral_removes_the_offset_the_model_error_leaves():
    """Seed 2 of the hardware config: without KI the low robust gain leaves a steady 7-9e-3 rad;
    with it the mean error after 3 s is a few percent of that, and the integral holds the difference."""
    off = simulate(_full(HARDWARE, model={"seed": 2}, sensors={"seed": 2}, control={"KI": 0.0}))
    on = simulate(_full(HARDWARE, model={"seed": 2}, sensors={"seed": 2}))
    after = off.t >= 3.0
    bias_off = np.mean(off["q"][after, 0] - off["qd"][after, 0])
    bias_on = np.mean(on["q"][after, 0] - on["qd"][after, 0])
    assert bias_off > 5e-3 and abs(bias_on) < 0.05 * bias_off
    assert on.metrics["position_error_max"] < 0.25 * off.metrics["position_error_max"]


@pytest.mark.slow
def test_hardware_config_passes_on_a_thousand_draws(tmp_path):
    """The hardware campaign: >= 99 % of 1,000 random-sign +-10 % draws meet every hardware target."""
    from codegen.config import load_config
    from runtime.analyses import sweep

    table = sweep.run_sweep(str(HARDWARE), 1000, 0.1, "random-sign", 0, tmp_path, ["robust"], progress=False)
    s = sweep.summarize(sweep.read_table(table), load_config(HARDWARE))
    assert s["variants"]["robust"]["draws"] == 1000
    assert s["variants"]["robust"]["pass_rate"] >= 0.99, s


def test_noise_is_independent_across_channels():
    """Each channel draws its own normal (SplitMix64 on seed, sample and channel): q1 and theta1
    with the same sigma get uncorrelated noise, and so do the two joints."""
    sigma = 1e-3
    r = simulate(_config(t_end=1.0, sensors={"seed": 5, "q": {"noise": sigma}, "theta": {"noise": sigma}},
                         control={"start_time": 0.0}))
    e_q = r["q_meas"] - r["q"]
    e_th = r["theta_meas"] - r["theta"]
    n = len(e_q)
    for a, b in ((e_q[:, 0], e_th[:, 0]), (e_q[:, 0], e_q[:, 1]), (e_th[:, 0], e_th[:, 1])):
        assert abs(np.corrcoef(a, b)[0, 1]) < 4 / math.sqrt(n)

"""The exciting trajectory (its series, its limits, its file) and the experiment that runs it."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import paper_numpy as pn
from codegen.config import DRIVE_NOISE, ConfigError, Sensor, excitation_file, load_config
from conftest import HARDWARE, ROOT
from runtime import excitation as ex
from runtime.errors import InputError


def _series(n=2, L=4, seed=0):
    rng = np.random.default_rng(seed)
    a, b = ex.at_rest(rng.normal(size=(n, L)) * 0.1, rng.normal(size=(n, L)) * 0.1)
    return ex.Fourier(2 * np.pi / 5.0, rng.normal(size=n), a, b)


def test_a_series_derivatives_are_its_rates_and_it_starts_and_repeats_at_rest():
    f = _series()
    h = 1e-4
    t = np.arange(0, 5.0, h)
    q, dq, ddq, dddq, ddddq = f.evaluate(t, 4)
    for lower, upper in ((q, dq), (dq, ddq), (ddq, dddq), (dddq, ddddq)):
        np.testing.assert_allclose(np.gradient(lower, h, axis=0)[2:-2], upper[2:-2], atol=1e-5 * np.abs(upper).max())
    for ends in f.evaluate(np.array([0.0, f.period]), 3)[1:]:
        np.testing.assert_allclose(ends, 0, atol=1e-12)  # the rates to the jerk, at 0 and at the period
    np.testing.assert_allclose(f.evaluate(np.array([0.0]))[0], f.evaluate(np.array([f.period]))[0], atol=1e-12)


def test_a_sensor_reads_floor_quantised_and_late():
    true = np.array([[0.24], [0.26], [0.51], [0.74]])
    got = ex.read_sensor(true, Sensor(quantum=0.25, delay=1), np.random.default_rng(0))
    np.testing.assert_array_equal(got.ravel(), [0.0, 0.0, 0.25, 0.5])  # floor(x/q) q, one sample late


@pytest.fixture(scope="module")
def designed():
    config = load_config(HARDWARE)
    return config, ex.design(config, harmonics=3, period=5.0, evaluations=450)


def test_the_designed_trajectory_keeps_every_limit_and_excites_better_than_its_start(designed):
    config, d = designed
    t = np.arange(ex.SAMPLES_PER_PERIOD) * d.fourier.period / ex.SAMPLES_PER_PERIOD
    mo = ex.motion(d.fourier, config, ex.prior(config), t)
    lim = d.limits
    assert np.all(np.abs(mo["dq"]) <= ex.SPEED_DEFAULT)
    assert np.all(np.abs(mo["tau"]) <= ex.TORQUE_MARGIN * np.array(config.actuators.tau_max))
    # The paper's wall, x = a, in NumPy: the tip stays the margin off it.
    x = np.array([pn.phi(q, ex.prior(config))[0] for q in mo["q"]])
    assert np.all(x <= -ex.MARGIN_DEFAULT) and np.allclose(x, mo["phi"].ravel())
    assert np.all(mo["q"] >= lim.lower) and np.all(mo["q"] <= lim.upper)
    assert 1 < d.condition < 1e4


def test_an_excite_file_reads_back_as_written_and_as_a_configs_reference(designed, tmp_path):
    config, d = designed
    path = tmp_path / "excite.toml"
    path.write_text(ex.excite_toml(d, config, repeats=3))
    e = excitation_file(path, config.robot.n)
    f = ex.Fourier.of(e)
    assert e.repeats == 3 and f.omega == pytest.approx(d.fourier.omega, rel=1e-15)
    assert e.torque_noise == (DRIVE_NOISE,) * 2 and e.t_end == pytest.approx(3 * d.fourier.period)
    for k in ("q0", "a", "b"):
        np.testing.assert_array_equal(getattr(f, k), getattr(d.fourier, k))
    task = tmp_path / "experiment.toml"
    text = HARDWARE.read_text()
    start, end = text.index("[reference]"), text.index("[initial]")
    task.write_text(text[:start] + '[reference]\nexcitation = "excite.toml"\n\n' + text[end:])
    c = load_config(task)
    assert c.excitation == dataclasses.replace(e, file="excite.toml") and c.q_d == () and c.lambda_d == ()
    with pytest.raises(ConfigError, match=r"\[reference.excitation.joints\] must be a list of 3 tables"):
        excitation_file(path, 3)
    path.write_text("[reference.excitation]\nperiod = 5.0\n")
    with pytest.raises(ConfigError, match=r"\[reference.excitation.joints\] is missing"):
        excitation_file(path, 2)


def test_the_experiment_follows_the_trajectory_and_its_plant_obeys_the_motor_equation(designed):
    """The true states of the run satisfy (2), T theta'' + F theta' + K (theta - q) = tau, with
    theta'' by differences of the log (the drives' torque noise included); the log is what
    the sensors read of those states."""
    config, d = designed
    log, truth = ex.run(config, d.fourier, 1, seed=3, torque_noise=0.05)
    q_d = d.fourier.evaluate(log.t)[0]
    # From the first sample: the motors start on the trajectory, so no drive meets a step of speed.
    assert np.abs(truth["q"] - q_d).max() < 1e-3
    assert np.all(np.abs(log.tau) < np.array(config.actuators.tau_max))
    np.testing.assert_array_equal(truth["dq"][0], 0.0)
    K, T, F = pn.KTF(np.array(config.plant))
    h = config.simulation.control_period
    th, dth = truth["theta"], truth["dtheta"]
    ddth = (dth[2:] - dth[:-2]) / (2 * h)
    lhs = T * ddth + F * dth[1:-1] + K * (th[1:-1] - truth["q"][1:-1])
    applied = 0.5 * (truth["tau_applied"][1:-1] + truth["tau_applied"][:-2])  # held over each sample
    assert np.abs(lhs - applied).max() < 0.02 * np.abs(applied).max()
    np.testing.assert_array_equal(log.q, ex.read_sensor(truth["q"], config.sensors.q, np.random.default_rng(0)))


def test_a_period_off_the_control_grid_is_refused(designed):
    config, d = designed
    f = ex.Fourier(2 * np.pi / 5.00005, d.fourier.q0, d.fourier.a, d.fourier.b)
    with pytest.raises(InputError, match="is not a whole number of control periods"):
        ex.run(config, f, 1, seed=0)


@pytest.mark.parametrize("args, message", [
    (["--harmonics", "2"], "--harmonics must be >= 3"),
    (["--period", "-1"], "--period must be > 0"),
    (["--centre", "0.1,0.2,0.3"], "--centre must be a number or 2 comma-separated"),
])
def test_bad_excite_options_get_one_line(tmp_path, args, message):
    proc = subprocess.run([sys.executable, "-m", "runtime", "excite", str(HARDWARE), "--out",
                           str(tmp_path / "e.toml"), *args], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1

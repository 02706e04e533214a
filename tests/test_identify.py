"""identify: the parameters of a simulated robot from its log, their standard errors, the model
file, and bad logs."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from codegen.config import load_config, model_parameters
from codegen.identification import KNOWN, regressor
from conftest import HARDWARE, ROOT
from runtime import excitation as ex
from runtime import identify as idf
from runtime.errors import InputError


def _drawn(config, seed: int, spread: float = 0.3) -> np.ndarray:
    """A plant every unknown of which is off the config's by +-spread (geometry and g kept)."""
    rng = np.random.default_rng(seed)
    return np.array([v if KNOWN.fullmatch(k) else v * (1 + spread * rng.choice([-1.0, 1.0]))
                     for k, v in zip(config.robot.param_names, config.plant)])


@pytest.fixture(scope="module")
def experiment():
    """The hardware task's sensors (20-bit, 0.05 N, one sample late) on a plant 30 % off."""
    config = load_config(HARDWARE)
    d = ex.design(config, harmonics=4, period=10.0, evaluations=600)
    plant = _drawn(config, 11)
    log, _ = ex.run(config, d.fourier, 4, seed=5, torque_noise=0.05, p_plant=plant)
    return config, plant, log, idf.identify(config, [log])


def test_a_plant_30_percent_off_is_identified_to_2_percent_at_the_motors_and_5_on_the_links(experiment):
    config, plant, _, ident = experiment
    truth = dict(zip(config.robot.param_names, plant))
    got = dict(zip(config.robot.param_names, ident.values))
    for k in ("k1", "k2", "t1", "t2", "f1", "f2"):
        assert k in ident.identified and got[k] == pytest.approx(truth[k], rel=0.02), k
    beta_true = ident.P @ regressor(config.robot).split(plant)[0]
    link = [i for i, name in enumerate(ident.base_names) if name[0] not in "ktf"]
    np.testing.assert_allclose(ident.base[link], beta_true[link], rtol=0.05)
    # And the errors are of the size the standard errors say.
    assert np.all(np.abs(ident.base - beta_true) < 4 * ident.base_se)
    assert np.all(ident.residual_rms < 0.01)


def test_the_model_file_is_a_model_a_config_takes(experiment, tmp_path):
    config, plant, _, ident = experiment
    (tmp_path / "identified.toml").write_text(idf.model_file(ident))
    task = tmp_path / "task.toml"
    task.write_text('model = "identified.toml"\n' + HARDWARE.read_text().replace("[model]\nmismatch = 0.10\nseed = 1\n", ""))
    back = load_config(task)
    np.testing.assert_array_equal(model_parameters(back), ident.values)
    names = back.robot.param_names
    for k, se in ident.identified.items():
        i = names.index(k)
        assert back.box.upper[i] - back.box.lower[i] == pytest.approx(2 * idf.COVERAGE_K * se, rel=1e-9)
    # The link inertials are not identifiable alone: they keep no box, and fit the base parameters.
    assert set(back.box.boxed(names)) == set(ident.identified) | set(ident.uncertain)
    reg = regressor(config.robot)
    np.testing.assert_allclose(ident.P @ reg.split(ident.values)[0], ident.base, rtol=1e-9)


def test_the_sensors_offsets_are_undone_before_filtering():
    """A log of the truth read by a floor quantiser one sample late comes back aligned, within a count."""
    config = load_config(HARDWARE)
    t = np.arange(2000) * config.simulation.control_period
    q = np.column_stack([np.sin(t), np.cos(t)])
    rng = np.random.default_rng(0)
    read = ex.read_sensor(q, config.sensors.q, rng)
    log = ex.Log(t, read, read, np.zeros((2000, 1)), np.zeros((2000, 2)))
    aligned = idf._aligned(log, config)
    assert len(aligned["t"]) == 1999
    assert np.abs(aligned["q"] - q[:1999]).max() <= 0.5 * config.sensors.q.quantum + 1e-15


def test_simulates_trajectory_csv_is_a_log(tmp_path):
    """What `simulate` writes reads as a log: its measured columns, its commanded torque."""
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(HARDWARE), "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    config = load_config(HARDWARE)
    log = idf.read_log(tmp_path / "trajectory.csv", config)
    import csv
    with open(tmp_path / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(log.t) == len(rows)
    assert log.q[10, 1] == float(rows[10]["q2_meas"]) and log.tau[10, 0] == float(rows[10]["tau1"])
    assert log.lam[10, 0] == float(rows[10]["lambda1_meas"])


@pytest.mark.parametrize("edit, message", [
    (lambda cols: {k: v for k, v in cols.items() if k != "theta2_meas"}, "has no column theta2_meas or theta2"),
    (lambda cols: {**cols, "t": cols["t"] * 2}, "t must step by the config's control_period"),
    (lambda cols: {**cols, "q1_meas": np.r_[np.nan, cols["q1_meas"][1:]]}, "column q holds a NaN"),
])
def test_a_bad_log_is_one_line_naming_what_is_wrong(experiment, tmp_path, edit, message):
    config, _, log, _ = experiment
    cols = dict(log.columns())
    path = tmp_path / "log.npz"
    np.savez(path, **edit(cols))
    with pytest.raises(InputError, match=message):
        idf.read_log(path, config)


def test_the_cli_runs_excite_run_simulate_and_identify_and_refuses_a_bad_cutoff(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT)

    excite = tmp_path / "excite.toml"
    proc = run("excite", str(HARDWARE), "--out", str(excite), "--harmonics", "3", "--period", "4", "--repeats", "1")
    assert proc.returncode == 0 and excite.exists() and excite.with_suffix(".png").exists(), proc.stderr
    proc = run("run-excitation", str(HARDWARE), str(excite), "--out", str(tmp_path / "run"))
    assert proc.returncode == 0, proc.stderr
    proc = run("run-excitation", str(HARDWARE), str(excite), "--out", str(tmp_path / "run"), "--format", "npz")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "identified.toml"
    proc = run("identify", str(HARDWARE), str(tmp_path / "run" / "log.csv"), "--out", str(out))
    assert proc.returncode == 0 and "base parameters" in proc.stdout, proc.stderr
    assert "[model]" in out.read_text() and out.with_suffix(".png").exists()
    config = load_config(HARDWARE)
    from_csv, from_npz = (idf.read_log(tmp_path / "run" / f"log.{k}", config) for k in ("csv", "npz"))
    for k in ("t", "q", "theta", "lam", "tau"):
        np.testing.assert_array_equal(getattr(from_csv, k), getattr(from_npz, k))
    # The same experiment as a config's [reference], simulated: the log run-excitation wrote, sample for sample.
    text = HARDWARE.read_text()
    task = tmp_path / "experiment.toml"
    task.write_text(text[:text.index("[reference]")] + '[reference]\nexcitation = "excite.toml"\n\n'
                    + text[text.index("[initial]"):])
    proc = run("simulate", str(task), "--out", str(tmp_path / "sim"))
    assert proc.returncode == 0 and "verdict: PASS" in proc.stdout, proc.stderr
    simulated = idf.read_log(tmp_path / "sim" / "trajectory.csv", config)
    for k in ("t", "q", "theta", "lam", "tau"):
        np.testing.assert_array_equal(getattr(simulated, k), getattr(from_csv, k))
    assert {"metrics.json", "figure.png", "run.json"} <= {p.name for p in (tmp_path / "sim").iterdir()}
    for verb in (("sweep", "--draws", "2", "--out", str(tmp_path / "sweep")), ("bounds",)):
        proc = run(verb[0], str(task), *verb[1:])
        assert proc.returncode == 2 and "[reference] excitation is an identification experiment" in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
    proc = run("identify", str(HARDWARE), str(tmp_path / "run" / "log.csv"), "--out", str(out), "--cutoff", "9000")
    assert proc.returncode == 2 and "--cutoff must be in (0, 2500) Hz" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_the_model_fills_what_the_log_cannot_tell_with_physical_bodies():
    """Over plants and priors 30 % apart, the unknowns that enter only in combinations are
    chosen to fit those combinations exactly and to be bodies the config's reader accepts."""
    from runtime.excitation import identification_setup
    config = load_config(HARDWARE)
    reg, independent, P = identification_setup(config, np.array(config.plant))
    constrained = 0
    for seed in range(40):
        plant, prior = _drawn(config, 100 + seed), _drawn(config, 200 + seed)
        beta = P @ reg.split(plant)[0]
        pi0, pk = reg.split(prior)
        pi = idf._consistent(reg, P, beta, pi0, pk)
        np.testing.assert_allclose(P @ pi, beta, rtol=1e-8, atol=1e-12)
        v = dict(zip(config.robot.param_names, reg.join(pi, pk)))
        for j in (1, 2):
            assert v[f"m{j}"] > 0 and v[f"i{j}"] > 0 and 0 <= v[f"lc{j}"] <= v[f"l{j}"]
        s = np.where(np.abs(pi0) > 0, np.abs(pi0), 1.0)
        least = pi0 + s * (np.linalg.pinv(P * s) @ (beta - P @ pi0))
        constrained += not np.allclose(pi, least)
    assert constrained > 0  # the least-change fill alone gave an impossible body somewhere

"""The command line: outputs, their public columns, and one-line errors."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import PAPER, ROOT


def _run(*args):
    return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def outdir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    proc = _run("simulate", str(PAPER), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


def test_writes_all_outputs(outdir):
    for name in ("trajectory.csv", "run.json", "metrics.json", "figure.png"):
        assert (outdir / name).stat().st_size > 0
    assert not list(outdir.glob(".*")), "temporary files left behind"


def test_trajectory_columns_are_the_public_contract(outdir):
    with open(outdir / "trajectory.csv") as f:
        header = next(csv.reader(f))
    public = ["t", "q1", "q2", "dq1", "dq2", "theta1", "theta2", "dtheta1", "dtheta2", "lambda1",
              "tau1", "tau2", "qd1", "dqd1", "ddqd1", "lambda_d1", "rho1", "rho2", "rho3", "phi1"]
    assert header[:len(public)] == public
    data = np.loadtxt(outdir / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (100001, len(header))
    assert np.all(np.isfinite(data))


def test_metrics_and_run_record(outdir):
    metrics = json.loads((outdir / "metrics.json").read_text())
    for key in ("position_error_max", "position_error_rms", "force_error_max", "force_error_rms",
                "constraint_residual_max", "tau_max"):
        assert np.isfinite(metrics[key])
    run = json.loads((outdir / "run.json").read_text())
    assert run["alpha"] == [1] and run["sigma"] == [2]
    assert set(run["plant"]) == set(run["model"])
    assert run["versions"]["casadi"] == "3.7.2"
    for key in ("K1", "K2", "K3", "K4", "K5", "eps", "rho", "Q1", "P1", "force_controller", "simulation"):
        assert key in run


def test_bad_config_is_one_line_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("K1 = 8.0", "K1 = -8.0"))
    proc = _run("simulate", str(bad), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: bad.toml: [control.K1] must be > 0, got -8.0"
    assert "Traceback" not in proc.stderr


def test_debug_shows_the_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("K1 = 8.0", "K1 = -8.0"))
    proc = _run("--debug", "simulate", str(bad), "--out", str(tmp_path / "o"))
    assert proc.returncode != 0 and "Traceback" in proc.stderr


def test_tune_force_reports_the_settling_time():
    proc = _run("tune-force", str(PAPER))
    assert proc.returncode == 0, proc.stderr
    settling = float(proc.stdout.split("2 % settling time ")[1].split()[0])
    assert abs(settling - 2.0) <= 0.01


def _config(tmp_path, old_new, name="case.toml"):
    text = PAPER.read_text()
    for old, new in old_new:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_CONFIGS = [
    ([("m1 = 1.0 ", "m1 = -1.0 ")], "[plant.m1] must be > 0, got -1.0"),
    ([("k1 = 10.0 ", "k1 = 0.0 ")], "[plant.k1] must be > 0, got 0.0"),
    ([("eps = [0.1, 0.1, 0.1]", "eps = [0.1, -0.1, 0.1]")], "[control.eps] must be > 0, got -0.1"),
    ([("Q1 = [[1.0, 0.0], [0.0, 1.0]]", "Q1 = [[1.0, 0.0], [0.0, -1.0]]")], "[control.Q1] must be symmetric positive definite"),
    ([("control_period = 1e-4", "control_period = -1e-4")], "[simulation.control_period] must be > 0"),
    ([("sigma = [2]", "sigma = [3]")], "[control.sigma] joint indices must be distinct and in 1..2"),
    ([("sigma = [2]", "sigma = [1, 2]")], "[control.sigma] must be a list of 1 joint indices"),
    ([("K5 = 50.0", "K55 = 50.0")], "[control.K5] is missing (is 'K55' a typo for it?)"),
    ([("seed = 1", "seed = 1\nsed = 2")], "[model.sed] is not a known key (did you mean 'seed'?)"),
    ([("t_end = 10.0", "t_end = \"ten\"")], "[simulation.t_end] must be a number, got 'ten'"),
    ([("offset = 0.4", "offset = -0.6")], "[reference] the desired motion leaves the contact surface at t=0.00 s"),
]


@pytest.mark.parametrize("changes,message", BAD_CONFIGS)
def test_bad_configs_through_the_cli(tmp_path, changes, message):
    proc = _run("simulate", str(_config(tmp_path, changes)), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert message in lines[0]
    assert "case.toml" in lines[0]
    assert not (tmp_path / "o" / "trajectory.csv").exists()


def test_missing_config_file(tmp_path):
    proc = _run("simulate", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "no such config file" in proc.stderr


def test_run_toward_the_assumption_2_singularity_stops_and_keeps_the_trajectory(tmp_path):
    """q1 -> 0.21 brings q1 + q2 near pi/2, where J_sigma = l2 cos(q1 + q2) vanishes.

    The motion stays reachable (at q1 = 0.19 it would leave the wall, which
    ``simulate`` refuses before simulating), and the guard at |J_sigma| = 0.2
    stops it. Near it the wall would also let go (lambda < 0); the run is told
    to only warn of that.
    """
    cfg = _config(tmp_path, [("offset = 0.4, amplitude = 0.1, omega = 1.0",
                              "offset = 0.33, amplitude = 0.12, omega = 1.0"),
                             ("[simulation]", "[guards]\ndet_J_sigma_min = 0.2\n\n[simulation]\n"
                              "contact_lost = \"warn\"")])
    out = tmp_path / "o"
    proc = _run("simulate", str(cfg), "--out", str(out), "--no-figure")
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "J_sigma near singular (Assumption 2) at t=" in lines[0]
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert 1000 < len(data) < 100001
    status = data["status"].astype(int)
    assert status[-1] & 4 and not np.any(status[:-1] & 4)
    assert np.all(np.isfinite(data["tau1"]))
    run = json.loads((out / "run.json").read_text())
    assert "Assumption 2" in run["stopped"] and run["samples"] == len(data)


def test_ctrl_c_saves_the_partial_run(tmp_path):
    import signal
    import time

    cfg = _config(tmp_path, [("substeps = 1", "substeps = 400")])
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "simulate", str(cfg), "--out", str(out),
                             "--no-figure"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("simulating")
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert re.fullmatch(r"interrupted at t=[0-9.]+ s: saved the \d+ samples computed of 100001: "
                        r"trajectory.csv, metrics.json, run.json in .*/\n", err), err
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert 0 < len(data) < 100001
    assert np.all(np.isfinite(data["tau1"]))
    run = json.loads((out / "run.json").read_text())
    assert run["interrupted"] is True and run["stopped"] is None and run["samples_kept"] == len(data)
    assert run["verdict"] == "FAIL"

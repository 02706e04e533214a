"""The command line: outputs, their public columns, and one-line errors."""

from __future__ import annotations

import csv
import json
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
    assert "2 % settling time 2.00" in proc.stdout

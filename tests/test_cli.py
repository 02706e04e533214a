"""The command line: outputs, their public columns, and one-line errors."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from codegen.config import load_config
from conftest import PAPER, ROOT, interrupt_after_rows, start_runtime, stored_rows


def _run(*args):
    return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=900)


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
    # Past the type checks: values no double or C int holds, and a run too short to measure.
    ([("m1 = 1.0 ", "m1 = " + "9" * 400 + " ")], "[plant.m1] must fit a double (at most 1.798e+308 in size), "
                                                  "got an integer of 400 digits"),
    ([("seed = 1", "seed = 18446744073709551616")], "[model.seed] must be <= 9223372036854775807"),
    ([("substeps = 1", "substeps = 4294967297")], "[simulation.substeps] must be <= 2147483647, got 4294967297"),
    ([("t_end = 10.0", "t_end = 3.0005")], "[simulation.t_end] = 3.0005 leaves fewer than 10 samples after "
                                           "metrics_from = 3.0: the targets would measure nothing"),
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


def test_a_config_that_is_not_utf8_is_one_line_and_a_bom_is_accepted(tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes(PAPER.read_bytes().replace(b"# paper", "# Käse".encode("latin-1"), 1))
    proc = _run("simulate", str(latin), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"error: latin.toml: not UTF-8 text (byte 0xe4 at offset {latin.read_bytes().index(bytes([0xE4]))}); "
        "save it as UTF-8"]
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + PAPER.read_bytes())
    with_bom, plain = load_config(bom), load_config(PAPER)
    assert with_bom.plant == plain.plant and with_bom.structure == plain.structure


@pytest.mark.parametrize("budget", ["5", "-0.01", "nan"])
def test_a_miss_budget_outside_zero_to_one_is_refused(budget):
    proc = _run("realtime", str(PAPER), "--miss-budget", budget, "--out", "unused")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"error: python -m runtime realtime: argument --miss-budget: must be a share in "
                                   f"[0, 1], got {budget!r} (see --help)")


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
    # The value the guard saw, the threshold and the key that sets it (the old absolute key still works).
    seen = float(re.search(r"\|det J_sigma\| = ([0-9.e+-]+) < \[guards\] det_J_sigma_min = 0\.2", lines[0])[1])
    assert 0.15 < seen < 0.2
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert 1000 < len(data) < 100001
    status = data["status"].astype(int)
    assert status[-1] & 4 and not np.any(status[:-1] & 4)
    assert np.all(np.isfinite(data["tau1"]))
    run = json.loads((out / "run.json").read_text())
    assert "Assumption 2" in run["stopped"] and run["samples"] == len(data)


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_ctrl_c_or_sigterm_saves_the_partial_run(tmp_path, sig, code):
    """A scheduler's or a service manager's SIGTERM saves what a Ctrl-C saves, with exit 143."""
    import signal
    import time

    cfg = _config(tmp_path, [("substeps = 1", "substeps = 400")])
    out = tmp_path / "o"
    proc = start_runtime(["simulate", str(cfg), "--out", str(out), "--no-figure"])
    assert proc.stdout.readline().startswith("simulating")
    time.sleep(3.0)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert re.fullmatch(r"interrupted at t=[0-9.]+ s: saved the \d+ samples computed of 100001: "
                        r"trajectory.csv, metrics.json, run.json in .*/\n", err), err
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert 0 < len(data) < 100001
    assert np.all(np.isfinite(data["tau1"]))
    run = json.loads((out / "run.json").read_text())
    assert run["interrupted"] is True and run["stopped"] is None and run["samples_kept"] == len(data)
    assert run["verdict"] == "FAIL"


# Bad input and faults, each through the CLI: (name, argv builder, exit status, text the one stderr line holds).
# The builders get tmp_path and return the arguments after `python -m runtime`.
def _auto(tmp_path, old_new=()):
    text = (ROOT / "configs" / "three_link_wall_normal_auto.toml").read_text()
    for old, new in old_new:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "auto.toml"
    path.write_text(text)
    return path


def _diverging(tmp_path):
    """The other elbow branch: the paper's gains lose the contact at t = 0.95 s there."""
    return _config(tmp_path, [("q_sigma_guess = [1.8]", "q_sigma_guess = [0.5]")])


def _existing_sweep(tmp_path):
    """A finished sweep of one draw."""
    out = tmp_path / "s"
    proc = subprocess.run([sys.executable, "-m", "runtime", "sweep", str(PAPER), "--draws", "1", "--workers", "1",
                           "--out", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode in (0, 3) and (out / "draws.sqlite").exists(), proc.stderr
    return out


CLI_CASES = [
    ("wrong elbow branch", lambda p: ["simulate", str(_diverging(p)), "--out", str(p / "o")], 1,
     "stopped: contact lost: the true lambda went negative"),
    ("select-joints on the other branch", lambda p: ["select-joints", str(_diverging(p))], 0, None),
    ("tune-force on a diverging config", lambda p: ["tune-force", str(_diverging(p))], 0, None),
    ("bounds on a diverging config", lambda p: ["bounds", str(_diverging(p))], 1, "stopped: contact lost"),
    ("export-scenario of sigma = auto", lambda p: ["export-scenario", str(_auto(p)), "--out", str(p / "s.h")], 2,
     "with sigma = \"auto\" the position joints [1] follow a motion solved on the surface"),
    ("export-scenario that diverges", lambda p: ["export-scenario", str(_diverging(p)), "--out", str(p / "s.h")], 2,
     "not exported, the scenario does not reach t_end: contact lost"),
    ("--out naming a file", lambda p: ["simulate", str(PAPER), "--out", str(PAPER)], 2,
     f"--out {PAPER}: is an existing file"),
    ("a header --out under a file", lambda p: ["export-scenario", str(PAPER), "--out", str(PAPER / "s.h")], 2,
     f"--out {PAPER / 's.h'}: cannot write there"),
    ("a figure --out naming a directory", lambda p: ["compare", str(PAPER), "--out", str(p)], 2,
     ": is a directory; name the .png file to write"),
    ("t_end = 1e5", lambda p: ["simulate", str(_config(p, [("t_end = 10.0", "t_end = 1e5")])), "--out", str(p / "o")],
     2, "[simulation] t_end = 100000 s keeps 1,000,000,002 samples"),
    ("lc1 beyond l1", lambda p: ["simulate", str(_config(p, [("lc1 = 0.5 ", "lc1 = 1.5 ")])), "--out", str(p / "o")],
     2, "[plant.lc1] must be within the link, 0 <= lc <= l = 1.0, got 1.5"),
    ("sinusoid without amplitude", lambda p: ["simulate", str(_config(p, [("amplitude = 0.1, ", "")])),
                                              "--out", str(p / "o")], 2, "[reference.q[0].amplitude] is missing"),
    ("--box 1.5", lambda p: ["sweep", str(PAPER), "--draws", "2", "--box", "1.5", "--out", str(p / "s")], 2,
     "argument --box: must be a number in (0, 1), got '1.5'"),
    ("--box -0.1", lambda p: ["sweep", str(PAPER), "--draws", "2", "--box", "-0.1", "--out", str(p / "s")], 2,
     "argument --box: must be a number in (0, 1), got '-0.1'"),
    ("--draws 0", lambda p: ["sweep", str(PAPER), "--draws", "0", "--out", str(p / "s")], 2,
     "argument --draws: must be an integer >= 1, got '0'"),
    ("--workers 0", lambda p: ["sweep", str(PAPER), "--draws", "2", "--workers", "0", "--out", str(p / "s")], 2,
     "argument --workers: must be an integer >= 1, got '0'"),
    ("suggest-bounds --draws 0", lambda p: ["suggest-bounds", str(PAPER), "--draws", "0", "--out", str(p / "s")], 2,
     "argument --draws: must be an integer >= 1"),
    ("typo kl for k1", lambda p: ["simulate", str(_config(p, [("k1 = 10.0 ", "kl = 10.0 ")])), "--out", str(p / "o")],
     2, "[plant.k1] is missing (is 'kl' a typo for it?)"),
    ("--resume with other settings", lambda p: ["sweep", str(PAPER), "--draws", "5", "--resume",
                                                "--out", str(_existing_sweep(p))], 2,
     "holds another campaign: settings.draws was 1, is 5"),
    ("motion leaving the wall mid-run", lambda p: ["simulate", str(_config(
        p, [("offset = 0.4, amplitude = 0.1, omega = 1.0", "offset = 0.33, amplitude = 0.14, omega = 1.0")])),
        "--out", str(p / "o")], 2,
     "[reference] the desired motion leaves the contact surface at t=4.31 s"),
    ("bad --scheduler address", lambda p: ["sweep", str(PAPER), "--draws", "1", "--scheduler", "tcp://127.0.0.1:9",
                                           "--out", str(p / "s")], 2,
     "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered within 5s"),
    ("pooled constraints", lambda p: ["simulate", str(_auto(p, [("settling_time = 1.5", "settling_time = 2.0")])),
                                      "--out", str(p / "o"), "--no-figure"], 3, None),
]


@pytest.mark.parametrize("name,argv,status,message", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_each_case_through_the_cli(tmp_path, name, argv, status, message):
    import time

    start = time.perf_counter()
    args = argv(tmp_path)
    proc = _run(*args)
    assert proc.returncode == status, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    if message is None:
        assert lines == [], proc.stderr
        if args[0] == "select-joints":  # sound sigma, and it says that is not a tracking verdict
            assert "verdict: PASS, the config's sigma keeps Assumptions 2 and 3" in proc.stdout
            assert "it says nothing of tracking" in proc.stdout
    else:
        assert len(lines) == 1 and message in lines[0], proc.stderr
    if status == 2 and args[0] == "simulate":
        assert not (tmp_path / "o" / "trajectory.csv").exists(), "bad input must be refused before writing"
    assert time.perf_counter() - start < 60, "a refusal should come quickly (the scheduler within seconds)"


@pytest.mark.parametrize("verb,name", [("export-scenario", "scenario.h"), ("compare", "compare.png")])
def test_a_file_out_in_a_missing_directory_makes_it(tmp_path, verb, name):
    out = tmp_path / "new" / "deeper" / name
    proc = _run(verb, str(PAPER), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0 and f"wrote {out}" in proc.stdout


def test_two_constraints_are_judged_each_on_its_own(tmp_path):
    """With 2 s settling, constraint 1 misses 3 % while constraint 2 is far inside: a pool of the two passed."""
    out = tmp_path / "o"
    proc = _run("simulate", str(_auto(tmp_path, [("settling_time = 1.5", "settling_time = 2.0")])), "--out", str(out),
                "--no-figure")
    assert proc.returncode == 3
    m = json.loads((out / "metrics.json").read_text())
    f1, f2 = m["force_error_rms_relative_1"], m["force_error_rms_relative_2"]
    assert f1 > 0.03 > f2 and m["force_error_rms_relative"] == max(f1, f2)
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    keep = data["t"] >= 3.0
    peaks = (10.0, 1.0)
    for i, key in ((1, f1), (2, f2)):  # each against its own peak lambda^d, from the CSV alone
        e = data[f"lambda{i}"][keep] - data[f"lambda_d{i}"][keep]
        assert np.isclose(np.sqrt(np.mean(e**2)) / peaks[i - 1], key, rtol=1e-9)
    verdicts = {t["key"]: t["pass"] for t in m["verdict"]["targets"]}
    assert verdicts["force_error_rms_relative_1"] is False and verdicts["force_error_rms_relative_2"] is True
    assert m["verdict"]["pass"] is False
    assert "FAIL  force error lambda1 rms / peak" in proc.stdout and "PASS  force error lambda2" in proc.stdout
    assert "verdict: FAIL, 1 of 5 targets missed: force error lambda1 rms / peak" in proc.stdout


def test_the_shipped_two_constraint_config_passes(tmp_path):
    proc = _run("simulate", str(ROOT / "configs" / "three_link_wall_normal_auto.toml"), "--out", str(tmp_path),
                "--no-figure")
    assert proc.returncode == 0, proc.stdout
    assert "verdict: PASS, all 5 targets met" in proc.stdout
    # The start's residual is printed with the verdict, as metrics.json has it.
    m = json.loads((tmp_path / "metrics.json").read_text())
    line = next(ln for ln in proc.stdout.splitlines() if "start on its surface" in ln)
    assert line.strip() == (f"start on its surface to |phi| = {m['start_residual']:.3g} (converged: <= "
                            f"{m['start_residual_tolerance']:.3g} for this arm and surface)")
    assert proc.stdout.index(line) < proc.stdout.index("verdict:")


def test_a_missed_torque_target_fails_with_exit_3(tmp_path):
    """[targets] tau_max is judged on what the motors applied, over the whole run."""
    cfg = _config(tmp_path, [("[simulation]", "[targets]\ntau_max = 5.0\n\n[simulation]")])
    proc = _run("simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-figure")
    assert proc.returncode == 3
    data = np.genfromtxt(tmp_path / "o" / "trajectory.csv", delimiter=",", names=True)
    assert np.max(np.abs([data["tau1"], data["tau2"]])) > 5.0
    assert "FAIL  |tau| applied max, from t = 0" in proc.stdout


def test_summary_prints_the_loop_and_the_whole_command_time(outdir):
    run = json.loads((outdir / "run.json").read_text())
    assert 0 < run["loop_time_s"] < run["wall_time_s"]
    assert run["verdict"] == "PASS" and run["files"] == ["trajectory.csv", "metrics.json", "figure.png", "run.json"]


def test_npz_is_lossless_and_csv_reads_back_the_same(tmp_path, outdir):
    proc = _run("simulate", str(PAPER), "--out", str(tmp_path), "--format", "npz", "--no-figure")
    assert proc.returncode == 0, proc.stderr
    z = np.load(tmp_path / "trajectory.npz")
    with open(outdir / "trajectory.csv") as f:
        header = next(csv.reader(f))
    assert list(z.keys()) == header
    data = np.loadtxt(outdir / "trajectory.csv", delimiter=",", skiprows=1)
    for i, name in enumerate(header):
        assert np.array_equal(data[:, i], z[name]), name  # bit-identical: the shortest round-trip form


def test_precision_sets_the_csv_digits(tmp_path):
    proc = _run("simulate", str(PAPER), "--out", str(tmp_path), "--precision", "6", "--no-figure", "--decimate", "1000")
    assert proc.returncode == 0, proc.stderr
    row = (tmp_path / "trajectory.csv").read_text().splitlines()[5].split(",")
    assert max(len(v.lstrip("-").replace(".", "").split("e")[0].lstrip("0")) for v in row) <= 6
    proc = _run("simulate", str(PAPER), "--out", str(tmp_path), "--precision", "18")
    assert proc.returncode == 2 and "argument --precision: must be 1..17" in proc.stderr


def test_decimate_keeps_every_nth_row_and_metrics_on_every_sample(tmp_path, outdir):
    proc = _run("simulate", str(PAPER), "--out", str(tmp_path), "--decimate", "7", "--no-figure")
    assert proc.returncode == 0, proc.stderr
    full = np.genfromtxt(outdir / "trajectory.csv", delimiter=",", names=True)
    kept = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    rows = list(range(0, 100001, 7)) + [100000]  # every 7th, and the last
    assert np.array_equal(kept["t"], full["t"][rows]) and np.array_equal(kept["tau1"], full["tau1"][rows])
    m_full = json.loads((outdir / "metrics.json").read_text())
    m_kept = json.loads((tmp_path / "metrics.json").read_text())
    assert m_kept == m_full
    assert json.loads((tmp_path / "run.json").read_text())["samples_kept"] == len(rows)


def _paper_for(tmp_path, t_end: float):
    return _config(tmp_path, [("t_end = 10.0", f"t_end = {t_end}")], name=f"t{t_end:g}.toml")


def _start(args):
    import os
    # faulthandler: a crash in compiled code shows where it was in the assertion's message.
    return start_runtime(args, env={**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1"})


def _wait_for_stage(out, pattern, proc, timeout=120):
    import time
    end = time.time() + timeout
    while time.time() < end and proc.poll() is None:
        for d in out.glob(".staging-*"):
            if list(d.glob(pattern)):
                return
        time.sleep(0.01)
    raise AssertionError(f"{pattern} never appeared in the staging directory")


def test_ctrl_c_while_writing_the_csv_finishes_the_files(tmp_path):
    import signal

    out = tmp_path / "o"
    out.mkdir()
    proc = _start(["simulate", str(_paper_for(tmp_path, 30.0)), "--out", str(out), "--no-figure"])
    _wait_for_stage(out, ".trajectory.csv.*", proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("interrupted while writing: finished all of trajectory.csv, "
                                                   "metrics.json, run.json")
    assert len((out / "trajectory.csv").read_text().splitlines()) == 300002  # header and every sample
    run = json.loads((out / "run.json").read_text())
    assert run["interrupted"] is True and run["samples_computed"] == 300001
    assert not list(out.glob(".*"))


def test_ctrl_c_twice_while_writing_leaves_the_previous_files(tmp_path):
    import signal

    out = tmp_path / "o"
    out.mkdir()
    (out / "trajectory.csv").write_text("an earlier run\n")
    # A million rows: seconds of writing, so the second Ctrl-C, sent as soon as the first is
    # acknowledged, lands while the CSV is still being written even on an idle machine.
    proc = _start(["simulate", str(_paper_for(tmp_path, 100.0)), "--out", str(out), "--no-figure"])
    _wait_for_stage(out, ".trajectory.csv.*", proc)
    proc.send_signal(signal.SIGINT)
    first = proc.stderr.readline()
    assert first.startswith("finishing the output files; press Ctrl-C again"), first
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "interrupted again while writing trajectory.csv: abandoned this run's files" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv"]
    assert (out / "trajectory.csv").read_text() == "an earlier run\n"


def test_ctrl_c_while_drawing_the_figure_finishes_it(tmp_path):
    import signal

    out = tmp_path / "o"
    out.mkdir()
    proc = _start(["simulate", str(_paper_for(tmp_path, 30.0)), "--out", str(out), "--format", "npz"])
    _wait_for_stage(out, "metrics.json", proc)  # written just before the figure
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err
    assert "finished all of trajectory.npz, metrics.json, figure.png, run.json" in err
    assert (out / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "metrics.json").read_text())["verdict"]["pass"] is True


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_ctrl_c_or_sigterm_during_a_sweep_counts_the_saved_draws(tmp_path, sig, code):
    import signal

    out = tmp_path / "s"
    table = out / "draws.csv"
    proc = interrupt_after_rows(["sweep", str(PAPER), "--draws", "60", "--workers", "1", "--out", str(out)],
                                out / "draws.sqlite", 2, sig=getattr(signal, sig))
    err = proc.stderr
    assert proc.returncode == code and "Traceback" not in err, err
    saved = len(table.read_text().splitlines()) - 1  # the export written on the interrupt holds them all
    assert saved == stored_rows(out / "draws.sqlite")
    assert 2 <= saved < 60
    assert err.strip() == (f"interrupted: {saved} of 60 draws are saved in {table}; "
                           "continue with the same command and --resume")


@pytest.mark.parametrize("delay", [0.05, 0.3, 1.0])
def test_ctrl_c_while_starting_is_one_line(tmp_path, delay):
    """Timed from the moment the interpreter has started (its own start-up, ``site`` and the .pth
    files, answers a Ctrl-C with Python's traceback whatever the program, and takes 30 ms idle but
    far longer on a loaded machine): from the first line of ``python -m runtime`` on, one line."""
    import signal
    import time

    ready = "import runpy, sys; print('ready', file=sys.stderr); runpy.run_module('runtime', run_name='__main__')"
    # A run of 60 s (decimated) outlasts the latest delay: a signal after the run has ended meets
    # the interpreter's finalisation, which has given SIGINT back to the system (exit -2, no line).
    longer = tmp_path / "longer.toml"
    longer.write_text(PAPER.read_text().replace("t_end = 10.0", "t_end = 60.0"))
    assert longer.read_text() != PAPER.read_text()
    proc = start_runtime(["simulate", str(longer), "--out", str(tmp_path / "o"), "--no-figure", "--decimate", "100"],
                         launch=("-c", ready))
    assert proc.stderr.readline() == "ready\n"
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("interrupted"), err


def test_suggest_bounds_states_how_often_each_bound_held_and_fails_when_one_did_not(tmp_path):
    out = tmp_path / "s"
    proc = _run("suggest-bounds", str(PAPER), "--draws", "3", "--workers", "2", "--out", str(out))
    assert "Traceback" not in proc.stderr
    held = [int(n) for n in re.findall(r"held on every sample in (\d+) of the 3 fresh draws", proc.stdout)]
    assert len(held) == 3, proc.stdout
    verify = json.loads((out / "suggest.json").read_text())["verify"]
    for name, k in zip(("rho1", "rho2", "rho3"), held):  # the printed counts are the table's
        rows = list(csv.DictReader(open(out / "verify" / "draws.csv")))
        assert k == sum(r["status"] == "ok" and float(r[f"{name}_held"]) == 1.0 for r in rows)
    fragment = (out / "bounds.toml").read_text()
    assert f"rho1 held on {held[0]} of 3, rho2 held on {held[1]} of 3, rho3 held on {held[2]} of 3" in fragment
    honest = all(k == 3 for k in held) and verify["pass_rate"] >= 0.99
    assert proc.returncode == (0 if honest else 3), proc.stdout
    assert ("verdict: PASS" if honest else "verdict: FAIL") in proc.stdout


def test_frontier_rows_are_the_runs_of_simulate(tmp_path):
    """One torque limit and one encoder resolution: each row holds what `simulate` reports for that setting."""
    hardware = ROOT / "configs" / "paper_fig4_hardware.toml"
    proc = _run("frontier", str(hardware), "--tau-max", "25", "--bits", "18", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / "frontier.csv")))
    assert [(r["sweep"], float(r["value"])) for r in rows] == [("tau_max", 25.0), ("encoder_bits", 18.0)]
    text = hardware.read_text()
    limited = tmp_path / "limited.toml"
    limited.write_text(text.replace("tau_max = [30.0, 30.0]  # N m (hw)", "tau_max = [25.0, 25.0]  # N m (hw)")
                       .replace("tau_max = [30.0, 30.0]      # N m", "tau_max = [25.0, 25.0]      # N m"))
    out = tmp_path / "sim"
    _run("simulate", str(limited), "--out", str(out), "--no-figure")
    m = json.loads((out / "metrics.json").read_text())
    for key in ("position_error_max", "force_error_rms_relative", "tau_max_whole_run", "lambda_min"):
        assert float(rows[0][key]) == pytest.approx(m[key], rel=1e-12), key
    assert float(rows[0]["tau_max_whole_run"]) <= 25.0
    assert (tmp_path / "frontier.png").read_bytes()[:4] == b"\x89PNG"


def test_hardware_run_decimated_to_npz_keeps_its_sensor_columns_and_metrics(tmp_path):
    """The hardware scenario through the new outputs: every measured and estimated column, lossless,
    and metrics that do not depend on --decimate."""
    hardware = ROOT / "configs" / "paper_fig4_hardware.toml"
    full, thin = tmp_path / "full", tmp_path / "thin"
    assert _run("simulate", str(hardware), "--out", str(full), "--no-figure", "--format", "npz").returncode == 0
    proc = _run("simulate", str(hardware), "--out", str(thin), "--no-figure", "--format", "npz", "--decimate", "10")
    assert proc.returncode == 0, proc.stderr
    a, b = np.load(full / "trajectory.npz"), np.load(thin / "trajectory.npz")
    for name in ("tau_applied1", "q1_meas", "theta2_meas", "lambda1_meas", "dq1_est", "dtheta2_est"):
        assert name in b and np.array_equal(b[name], a[name][::10]), name
    assert json.loads((thin / "metrics.json").read_text()) == json.loads((full / "metrics.json").read_text())
    assert "verdict: PASS, all 6 targets met" in proc.stdout


def test_precision_compares_the_builds_along_the_run(tmp_path):
    """`precision` feeds both builds the same states: tau2 differs by rounding, tau1 by the amplified rounding."""
    proc = _run("precision", str(PAPER), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "precision.json").read_text())
    assert 0 < s["tau2_max_abs_dtau"] < 1e-3 < s["tau1_max_abs_dtau"]  # tau1 carries the gain chain
    assert (tmp_path / "precision.png").read_bytes()[:4] == b"\x89PNG"


def test_ctrl_c_inside_casadi_is_an_interrupt(monkeypatch, capsys, tmp_path):
    """A Ctrl-C landing inside CasADi's C++ comes back as a SystemError caused by the KeyboardInterrupt
    (the startup motion check met it one run in ten at 0.9 s); it is an interrupt all the same: 130
    and one line. Any other SystemError still raises."""
    import runtime.cli as cli

    def interrupted_in_casadi(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<built-in function Function_call> returned a result with an exception set") from exc

    monkeypatch.setattr(cli, "_simulate", interrupted_in_casadi)
    assert cli.main(["simulate", str(PAPER), "--out", str(tmp_path)]) == 130
    assert capsys.readouterr().err.strip() == "interrupted: simulate was stopped before it wrote anything"

    def broken(args):
        raise SystemError("a real one")

    monkeypatch.setattr(cli, "_simulate", broken)
    with pytest.raises(SystemError, match="a real one"):
        cli.main(["simulate", str(PAPER), "--out", str(tmp_path)])


def test_bounds_on_a_run_stopped_before_metrics_from_says_so_and_prints_no_nan(tmp_path):
    proc = _run("bounds", str(_diverging(tmp_path)))
    assert proc.returncode == 1 and "nan" not in proc.stdout
    assert proc.stdout.count("after metrics_from = 3 s: no samples (the run stopped at t=1.66") == 3

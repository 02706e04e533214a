"""An identification experiment's config ([reference] excitation), its metrics and its targets."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import paper_numpy as pn
from codegen.config import ConfigError, Excitation, load_config
from conftest import HARDWARE, ROOT, PunctualClock
from runtime import excitation, experiment

UR5 = ROOT / "configs" / "ur5_table_hardware.toml"
JOINT = '{q0 = 0.4, a = [0.1, -0.1], b = [0.05, -0.025]}'


def _experiment_config(tmp_path, reference: str, excite: str | None = None):
    """The hardware task with its [reference] replaced by ``reference`` (and an excite.toml)."""
    text = HARDWARE.read_text()
    path = tmp_path / "experiment.toml"
    path.write_text(text[:text.index("[reference]")] + reference + "\n\n" + text[text.index("[initial]"):])
    if excite is not None:
        (tmp_path / "excite.toml").write_text(excite)
    return path


def test_an_inline_excitation_is_the_whole_reference(tmp_path):
    path = _experiment_config(tmp_path, f"[reference.excitation]\nperiod = 4.0\nrepeats = 2\ntorque_noise = [0.1, 0.0]\n"
                                        f"joints = [{JOINT}, {JOINT}]")
    c = load_config(path)
    assert c.excitation == Excitation(period=4.0, repeats=2, q0=(0.4, 0.4), a=((0.1, -0.1),) * 2,
                                      b=((0.05, -0.025),) * 2, torque_noise=(0.1, 0.0))
    assert c.excitation.t_end == 8.0 and c.q_d == () and c.lambda_d == () and c.approach is None


@pytest.mark.parametrize("reference, excite, message", [
    ('[reference]\nexcitation = "excite.toml"\nq = []', "", r"\[reference.q\] cannot be combined with excitation"),
    ('[reference]\nexcitation = "nowhere.toml"', None, r"\[reference.excitation\] 'nowhere.toml' .* is not a file"),
    ('[reference]\nexcitation = "excite.toml"', "[reference.excitation]\nperiod = 4.0\nrepeats = 1\n"
     f"joints = [{JOINT}, {{q0 = 0.0, a = [0.1], b = [0.1]}}]", "must give every joint the same number of harmonics"),
    ('[reference]\nexcitation = "excite.toml"', "[reference.excitation]\nperiod = 4.0\nrepeats = 1\n"
     "joints = [{q0 = 0.0, a = [0.1, 0.2], b = [0.1]}, {q0 = 0.0, a = [0.1, 0.2], b = [0.1]}]",
     r"\[reference.excitation.joints\[0\].b\] must have as many harmonics as a \(2\), got 1"),
    ('[reference]\nexcitation = "excite.toml"', f"[reference.excitation]\nperiod = 4.0\nrepeats = 0\n"
     f"joints = [{JOINT}, {JOINT}]", r"\[reference.excitation.repeats\] must be >= 1"),
    ('[reference]\nexcitation = "excite.toml"', f"[reference.excitation]\nperiod = 4.0\nrepeats = 1\n"
     f"torque_noise = -0.1\njoints = [{JOINT}, {JOINT}]", r"\[reference.excitation.torque_noise\] must be >= 0"),
    ('[reference]\nexcitation = "excite.toml"', f"[reference.excitation]\nperiod = 4.0\nrepeats = 1\nperoid = 3\n"
     f"joints = [{JOINT}, {JOINT}]", r"\[reference.excitation.peroid\] is not a known key \(did you mean 'period'"),
])
def test_a_bad_excitation_is_one_line_naming_the_key(tmp_path, reference, excite, message):
    path = _experiment_config(tmp_path, reference, excite)
    with pytest.raises(ConfigError, match=message) as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_the_tools_distance_is_the_paper_walls_and_the_torque_share_counts_the_limit():
    config = load_config(HARDWARE)
    config = dataclasses.replace(config, excitation=Excitation(period=2.0, repeats=1, q0=(0.3, 1.9),
                                                               a=((0.0,),) * 2, b=((0.0,),) * 2, torque_noise=(0.0, 0.0)))
    rng = np.random.default_rng(4)
    n = 50
    q = np.column_stack([0.3 + 0.2 * rng.normal(size=n), 1.9 + 0.2 * rng.normal(size=n)])
    truth = {"q": q, "dq": rng.normal(size=(n, 2))}
    tau = np.zeros((n, 2))
    tau[7, 1] = -30.0  # one sample at [actuators] tau_max
    log = experiment.Log(np.arange(n) * 1e-4, q, q, np.zeros((n, 1)), tau)
    m = experiment.metrics(config, log, truth)
    wall = min(-pn.phi(row, np.array(config.plant))[0] for row in q)
    assert m["surface_distance_min"] == pytest.approx(wall, rel=1e-12)
    assert m["tau_clipped_share_1"] == 0.0 and m["tau_clipped_share_2"] == 1 / n
    assert m["speed_max_q2"] == np.abs(truth["dq"][:, 1]).max()
    checks = {c.key: c for c in experiment.checks(config, m)}
    # The paper arm's URDF-less joints have no position or speed limit to check: only its motors and wall.
    assert set(checks) == {"tau_clipped_share_1", "tau_clipped_share_2", "surface_distance_min"}
    assert checks["tau_clipped_share_1"].passed and not checks["tau_clipped_share_2"].passed


def test_a_urdf_arms_limits_are_its_experiments_targets():
    config = load_config(UR5)
    n = config.robot.n
    lim = config.joint_limits
    m = {"surface_distance_min": 0.0}
    for j in range(n):
        k = f"q{j + 1}"
        m.update({f"position_min_{k}": lim[j].lower, f"position_max_{k}": lim[j].upper,
                  f"speed_max_{k}": lim[j].velocity, f"tau_clipped_share_{j + 1}": 0.0})
    for k in ("q1", "q2", "q4", "q5", "q6"):
        m[f"position_min_{k}"] += 1e-9  # a joint's range is open at its lower end, closed at its upper
    m["speed_max_q5"] = lim[4].velocity * (1 + 1e-9)
    failed = {c.key for c in experiment.checks(config, m) if not c.passed}
    # Inside or on the upper limit holds; past it fails, and a tool on its surface (distance 0) fails.
    assert failed == {"position_min_q3", "speed_max_q5", "surface_distance_min"}
    lower, upper, speed, torque = excitation.robot_limits(config)
    np.testing.assert_array_equal(lower, [v.lower for v in lim])
    np.testing.assert_array_equal(torque, config.actuators.tau_max)


def test_the_real_time_loop_runs_an_experiment_on_its_drives_loop(tmp_path):
    """realtime on an experiment's config: the drives' PD on the sensors' readings tracks the
    trajectory, and its trajectory.csv is a log identify reads. The deadline budget is open: the
    machine may be loaded, and the loop's timing is not what is tested here."""
    import subprocess
    import sys

    from runtime import excitation, identify
    text = "[reference.excitation]\nperiod = 2.0\nrepeats = 1\njoints = [\n"
    f = excitation.Fourier(np.pi, np.array([0.2, 1.9]), *excitation.at_rest(np.full((2, 3), 0.05), np.full((2, 3), 0.05)))
    for j in range(2):
        text += f"  {{q0 = {float(f.q0[j])!r}, a = {f.a[j].tolist()!r}, b = {f.b[j].tolist()!r}}},\n"
    path = _experiment_config(tmp_path, '[reference]\nexcitation = "excite.toml"', text + "]\n")
    run = [sys.executable, "-m", "runtime", "realtime", str(path), "--rate", "500", "--duration", "0.4",
           "--miss-budget", "1", "--max-misses", "100000", "--out", str(tmp_path / "rt")]
    proc = subprocess.run(run, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and "tool off its surfaces" in proc.stdout, proc.stderr
    config = load_config(path)
    log = identify.read_log(tmp_path / "rt" / "trajectory.csv", config)
    assert len(log.t) == 200 and np.all(np.isfinite(log.tau))
    q = np.loadtxt(tmp_path / "rt" / "trajectory.csv", delimiter=",", skiprows=1)[:, 8:10]  # the true q1, q2
    assert np.abs(q - f.evaluate(log.t)[0]).max() < 1e-3
    proc = subprocess.run(run[:5] + ["--rate", "10000", "--duration", "3"] + run[9:], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == 2 and "is longer than the experiment (2 s: 1 x 2 s" in proc.stderr


def test_the_drives_loop_on_the_readings_tracks_a_period_as_the_offline_experiment_does():
    """A whole period of the hardware config's experiment through runtime.realtime.run, with the
    drive on the quantised, late readings and its rates filtered at 300 rad/s: it follows the
    series to a few mrad (the offline run's PD, on true states, to 1e-7 rad), never at the
    torque limit, and what it read is what the sensors read of the true states."""
    from runtime import excitation, realtime
    config = load_config(HARDWARE)
    f = excitation.Fourier(2 * np.pi / 2.0, np.array([0.2, 1.9]),
                           *excitation.at_rest(np.full((2, 3), 0.1), np.full((2, 3), 0.1)))
    config = dataclasses.replace(config, excitation=Excitation(period=2.0, repeats=1, q0=tuple(f.q0),
                                 a=tuple(map(tuple, f.a)), b=tuple(map(tuple, f.b)), torque_noise=(0.05, 0.05)))
    p = np.array(config.plant)
    rows, x0 = excitation.setpoints(config, f, p)
    drive = experiment.Drive(config, p)
    robot = experiment.ExperimentRobot(config, x0, p, len(rows), seed=3)
    loop = realtime.run(drive, robot.read, robot.write, rows, 1e4, len(rows) * 1e-4, clock=PunctualClock())
    assert loop.status == "ok" and loop.cycles == len(rows)
    log, truth = robot.log()
    online = np.abs(truth["q"] - f.evaluate(log.t)[0]).max()
    offline_log, offline = excitation.run(config, f, 1, seed=3, torque_noise=0.05)
    assert np.abs(offline["q"] - f.evaluate(offline_log.t)[0]).max() < 1e-6 < online < 5e-3
    assert np.all(np.abs(log.tau) < 30.0)
    # What the robot read is what its sensors read of its true states: 20-bit floors, one sample late.
    quantum = 2 * np.pi / 2**20
    np.testing.assert_allclose(log.q[1:], np.floor(truth["q"][:-1] / quantum) * quantum, rtol=0, atol=1e-12)

"""The wall-clock loop: statistics, the overrun policy, bit-identity with simulate, no allocation per cycle.

The rates here are low (0.5-2 kHz) so that this shared machine's millisecond
stalls rarely cost a deadline; where one still could, the test says what it
then checks instead.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from codegen.config import load_config
from conftest import PAPER, ROOT, PunctualClock
from runtime import realtime
from runtime.controller import Controller
from runtime.library import load
from runtime.references import reference_array
from runtime.loop import controller_at_start, simulate

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="clock_nanosleep with TIMER_ABSTIME is Linux's")


def _setup(config, cycles):
    lib = load(config.structure)
    x0, res = controller_at_start(config, lib)
    ref, _ = reference_array(config, np.arange(cycles) * config.simulation.control_period)
    controller = Controller(lib, res.p_model, res.p_ctrl)
    robot = realtime.SimulatedRobot(config, lib, res, controller, x0, ref, config.sensors.seed)
    return controller, robot, ref


def test_a_short_run_has_coherent_statistics():
    config = load_config(PAPER)
    controller, robot, ref = _setup(config, 400)
    loop = realtime.run(controller, robot.read, robot.write, ref, 2000, 0.2, max_misses=10**9)
    s = loop.statistics()
    assert s["cycles"] == 400 == robot.k  # rate x duration, every one run
    assert s["wakeup_latency_us"]["min"] >= 0 and s["compute_us"]["min"] > 0
    assert sum(s["latency_histogram_us"]["counts"]) + s["latency_histogram_us"]["overflow"] == 400
    lat = s["wakeup_latency_us"]
    assert lat["min"] <= lat["p50"] <= lat["p99"] <= lat["p99.9"] <= lat["max"]
    assert s["missed_deadlines"] == int(loop.missed.sum()) and s["status"] == "ok"


@pytest.mark.parametrize("name", ["paper_fig4.toml", "paper_fig4_hardware.toml"])
def test_with_no_deadline_missed_the_trajectory_is_simulate_bit_for_bit(name):
    config = load_config(ROOT / "configs" / name)
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.05,
                                                                        metrics_from=0.0))
    cycles = 501
    controller, robot, ref = _setup(config, cycles)
    loop = realtime.run(controller, robot.read, robot.write, ref, 10000, 0.0501, clock=PunctualClock())
    assert loop.cycles == cycles and not loop.missed.any()
    offline, got = simulate(config), robot.result()
    for key in ("q", "dq", "theta", "dtheta", "lambda", "tau", "tau_applied", "q_meas", "lambda_meas",
                "theta_d", "rho", "beta", "e5", "e6", "dq_used", "phi"):
        assert np.array_equal(got[key], offline[key]), key
    assert np.array_equal(got.row_status, offline.row_status)
    assert got.metrics == offline.metrics


def test_an_approach_off_its_wall_runs_as_simulate_does():
    """The wall-clock loop's simulated robot judges contact as P_simulate: not before it (a start
    off the wall is no lost contact), bit for bit the same run."""
    config = load_config(ROOT / "examples" / "contact" / "approach_friction.toml")
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.05,
                                                                        metrics_from=0.0))
    controller, robot, ref = _setup(config, 501)
    loop = realtime.run(controller, robot.read, robot.write, ref, 10000, 0.0501, clock=PunctualClock())
    assert loop.cycles == 501 and not loop.missed.any()
    offline, got = simulate(config), robot.result()
    for key in ("q", "tau", "lambda", "slip", "friction"):
        assert np.array_equal(got[key], offline[key]), key
    assert np.array_equal(got.row_status, offline.row_status) and np.all(got.row_status & 2048)
    np.testing.assert_equal(got.metrics, offline.metrics)


def test_on_the_real_clock_the_on_time_cycles_are_simulate_bit_for_bit():
    """The same at 1 kHz of wall time, up to the first miss this shared machine may cause."""
    config = load_config(PAPER)
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.03,
                                                                        metrics_from=0.0))
    controller, robot, ref = _setup(config, 300)
    loop = realtime.run(controller, robot.read, robot.write, ref, 1000, 0.3, max_misses=10**9)
    on_time = int(np.argmax(loop.missed)) if loop.missed.any() else 300
    offline, got = simulate(config), robot.result()
    upto = min(on_time, len(offline.t))
    for key in ("q", "theta", "lambda", "tau", "theta_d"):
        assert np.array_equal(got[key][:upto], offline[key][:upto]), key


def _slow_on(read, clock, cycles, seconds):
    """``read``, taking ``seconds`` of ``clock`` on the given cycles: an injected overrun."""
    count = {"k": 0}

    def slow_read():
        if count["k"] in cycles:
            clock.t += int(seconds * 1e9)
        count["k"] += 1
        return read()
    return slow_read


def _overrun(late: set[int], cycles: int, **options):
    """The paper scenario for ``cycles`` at 1 kHz on a punctual clock, the read taking 1.5 ms on ``late``."""
    controller, robot, ref = _setup(load_config(PAPER), cycles)
    clock = PunctualClock()
    loop = realtime.run(controller, _slow_on(robot.read, clock, late, 0.0015), robot.write, ref, 1000,
                        cycles / 1000, clock=clock, **options)
    return loop, robot


def test_hold_keeps_the_last_torque_on_a_miss_and_carries_on():
    loop, robot = _overrun({50}, 200, policy="hold")
    assert loop.status == "ok" and loop.cycles == 200
    assert np.flatnonzero(loop.missed).tolist() == [50]
    tau = robot.result()["tau"]
    assert np.array_equal(tau[50], tau[49])  # the late torque was not sent: the last on-time one was
    assert not np.array_equal(tau[51], tau[50])  # and the next cycle is on time again
    s = loop.statistics()
    assert s["missed_deadlines"] == 1 and s["first_missed_cycles"] == [50] and s["longest_consecutive_misses"] == 1


def test_stop_policy_stops_at_the_first_miss_with_zero_torque():
    loop, robot = _overrun({30}, 200, policy="stop")
    assert loop.status == "deadline" and loop.cycles == 31 and robot.k == 31
    assert np.all(robot.result()["tau"][30] == 0.0)


def test_consecutive_misses_stop_hold_at_max_misses():
    """Overruns on cycles 40-59: hold sends the last on-time torque twice, and the third miss stops it."""
    loop, robot = _overrun(set(range(40, 60)), 300, policy="hold", max_misses=3)
    assert loop.status == "deadline" and "3 consecutive" in loop.detail
    assert loop.cycles == 43 and loop.statistics()["longest_consecutive_misses"] == 3
    tau = robot.result()["tau"]
    assert np.array_equal(tau[40], tau[39]) and np.array_equal(tau[41], tau[39])
    assert np.all(tau[42] == 0.0)


def test_a_cycle_allocates_nothing_that_outlives_it():
    """Two windows of 1,800 cycles each: a leak of even one byte per cycle grows both by 1.8 kB.
    The interpreter may keep a one-off kilobyte in either (a dict resize: 1,040 bytes seen once).
    Traced, a cycle takes longer than its period and the loop holds stale torques, which can let
    the tool leave the wall: the run goes on there (contact_lost = "warn"), as this is about memory."""
    config = load_config(PAPER)
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, contact_lost="warn"))
    controller, robot, ref = _setup(config, 3800)
    marks = (200, 2000, 3800)
    seen = {}

    def write(tau):
        robot.write(tau)
        if robot.k in marks:
            seen[robot.k] = tracemalloc.get_traced_memory()[0]

    tracemalloc.start()
    try:
        realtime.run(controller, robot.read, write, ref, 4000, 0.95, max_misses=10**9)
    finally:
        tracemalloc.stop()
    windows = [seen[b] - seen[a] for a, b in zip(marks, marks[1:])]
    assert min(windows) < 1024 and sum(windows) < 4096, seen


def test_policy_and_reference_are_checked():
    config = load_config(PAPER)
    controller, robot, ref = _setup(config, 10)
    with pytest.raises(ValueError, match="policy must be one of"):
        realtime.run(controller, robot.read, robot.write, ref, 1000, 0.01, policy="catch-up")
    with pytest.raises(ValueError, match="20 cycles need as many reference rows, got 10"):
        realtime.run(controller, robot.read, robot.write, ref, 1000, 0.02)


def test_cli_writes_the_statistics_the_trajectory_and_the_histogram(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "runtime", "realtime", str(PAPER), "--rate", "2000", "--duration",
                           "0.1", "--max-misses", "1000", "--out", str(tmp_path)], capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode in (0, 3), proc.stderr  # 3: this machine missed more than 1 % of deadlines
    s = json.loads((tmp_path / "realtime.json").read_text())
    assert s["cycles"] == 200 and s["rate_hz"] == 2000
    rows = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    assert len(rows) == 200 and np.all(np.isfinite(rows["tau1"]))
    assert (tmp_path / "latency.png").read_bytes()[:4] == b"\x89PNG"
    assert "wake-up latency" in proc.stdout and "verdict:" in proc.stdout


def test_the_c_only_loop_reports_the_same_statistics(tmp_path):
    subprocess.run(["make", "-s", "build/realtime/loop"], cwd=ROOT, check=True, capture_output=True)
    proc = subprocess.run([str(ROOT / "build" / "realtime" / "loop"), "2000", "0.1"], capture_output=True, text=True)
    assert proc.returncode in (0, 1), proc.stderr
    s = json.loads(proc.stdout)
    assert s["cycles"] == 200 or s["status"] == "deadline"
    assert sum(s["latency_histogram_us"]["counts"]) + s["latency_histogram_us"]["overflow"] == s["cycles"]
    assert s["wakeup_latency_us"]["min"] >= 0
    python_keys = set(realtime.Loop(rate=1.0, latency_us=np.ones(1), compute_us=np.ones(1),
                                    missed=np.zeros(1, bool), cycles=1).statistics())
    assert python_keys <= set(s), python_keys - set(s)

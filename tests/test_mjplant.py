"""MuJoCo as the true plant: the loop's wiring, and the closed loop against the library's own plant."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from codegen.config import load_config
from conftest import HARDWARE, PAPER, ROOT
from runtime import mjplant
from runtime.library import load
from runtime.loop import simulate
from runtime.resolve import simulation_vector


class LibraryPlant:
    """The library's own plant behind MujocoPlant's interface: MujocoRobot around it must be
    P_simulate, sample for sample, if it calls P_sense, P_step and P_actuate in P_simulate's order."""

    def __init__(self, config, lib):
        self.lib, self.p = lib, np.array(config.plant)
        self.p_sim = simulation_vector(config, lib.manifest.layouts["simulation"])
        self.x = np.zeros(lib.manifest.n_x)
        self.diverged = False

    def set_state(self, x):
        self.x[:] = x

    def state(self, out):
        out[:] = self.x

    def normal_forces(self, out):
        out[:] = self.lib.plant_output(self.x, self.p, self.p_sim)[0]

    def phi(self, out):
        out[:] = self.lib.plant_output(self.x, self.p, self.p_sim)[1]

    def step(self, applied, substeps):
        for _ in range(substeps):
            self.x[:] = self.lib.plant_rk4(self.x, applied, self.p, self.p_sim)[0]


def _short(path, t_end=1.0, metrics_from=0.5):
    config = load_config(path)
    return dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=t_end,
                                                                      metrics_from=metrics_from))


def test_the_loop_around_the_librarys_plant_is_p_simulate_on_noisy_delayed_hardware(monkeypatch):
    """Encoders, force noise, one sample of delay, the torque limit: P_sense and P_actuate on a
    plant of the caller's give P_simulate's run (the fused path is off: the hardware is not ideal)."""
    config = _short(HARDWARE, t_end=0.3, metrics_from=0.1)
    lib = load(config.structure)
    monkeypatch.setattr(mjplant, "MujocoPlant", lambda model, desc: LibraryPlant(config, lib))
    monkeypatch.setattr(mjplant, "start", lambda cfg, lb: _own_start(cfg, lb))
    ours = mjplant.simulate(config, lib)
    theirs = simulate(config, lib)
    assert len(ours.t) == len(theirs.t) > 1000
    for name in ("q", "theta", "lambda", "tau", "tau_applied", "q_meas", "lambda_meas"):
        np.testing.assert_allclose(ours[name], theirs[name], rtol=0, atol=1e-9, err_msg=name)
    assert ours.metrics["start_residual"] == theirs.metrics["start_residual"]
    assert np.any(ours["q_meas"] != ours["q"])  # the sensors did act


def _own_start(config, lib):
    from runtime.loop import run_start
    _, reference, x0 = run_start(config, lib, np.array(config.plant))
    from runtime import contact
    lam = lib.manifest.layouts["reference"]["lambda_d"]
    depth = contact.static_penetration(config, reference[0, lam.offset:lam.stop])  # None: a rigid wall, phi = 0
    return reference, x0, type("Built", (), {"model": None, "depth": depth})()


@pytest.mark.parametrize("name", ["paper_fig4.toml"])  # the chain and the UR5: the whole tasks, under slow
def test_mujocos_plant_meets_the_targets_the_librarys_does_within_ten_percent(name):
    """The task to 3.5 s (metrics from 2.5 s, after the start) on both plants: each error within 10 % of
    the other's, and the wall held throughout (the whole task's targets are under the slow marker)."""
    config = _short(ROOT / "configs" / name, t_end=3.5, metrics_from=2.5)
    lib = load(config.structure)
    mj, own = mjplant.simulate(config, lib), simulate(config, lib)
    for key in ("position_error_max", "force_error_rms_relative"):
        assert mj.metrics[key] == pytest.approx(own.metrics[key], rel=0.10), key
    assert np.all(mj["lambda"] > 0) and mj.t[-1] == pytest.approx(3.5)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_fig4.toml", "three_link_wall.toml", "ur5_table.toml"])
def test_the_whole_task_on_mujoco_meets_its_targets_within_ten_percent_of_the_librarys(name):
    config = load_config(ROOT / "configs" / name)
    lib = load(config.structure)
    mj, own = mjplant.simulate(config, lib), simulate(config, lib)
    for key in ("position_error_max", "force_error_rms_relative"):
        assert mj.metrics[key] == pytest.approx(own.metrics[key], rel=0.10), key
    from runtime import verdict
    assert verdict.passed(verdict.checks(mj.metrics, config, springs=True))


def test_decimation_keeps_every_nth_sample_and_the_metrics_of_all():
    config = _short(PAPER, t_end=0.2, metrics_from=0.1)
    whole, kept = mjplant.simulate(config), mjplant.simulate(config, decimate=7)
    np.testing.assert_array_equal(kept.t, np.r_[whole.t[::7], whole.t[-1]] if (len(whole.t) - 1) % 7 else whole.t[::7])
    np.testing.assert_array_equal(kept["q"], whole["q"][np.isin(whole.t, kept.t)])
    assert kept.metrics == whole.metrics


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def _short_file(tmp_path, source, t_end="2.0"):
    path = tmp_path / source.name
    text = source.read_text()
    assert "t_end = 10.0" in text and "metrics_from = 3.0" in text
    path.write_text(text.replace("t_end = 10.0", f"t_end = {t_end}").replace("metrics_from = 3.0", "metrics_from = 1.0"))
    return path


def test_simulate_on_mujoco_writes_the_runs_files_and_says_which_plant(tmp_path):
    out = tmp_path / "o"
    proc = _cli("simulate", str(_short_file(tmp_path, PAPER)), "--out", str(out), "--plant", "mujoco", "--no-figure")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "MuJoCo 4.1.0 as the plant" in proc.stdout and "constraint residual" not in proc.stdout
    run = json.loads((out / "run.json").read_text())
    assert run["plant_engine"] == "mujoco" and run["verdict"] == "PASS"
    assert (out / "trajectory.csv").stat().st_size > 0


def test_compare_plants_writes_its_table_and_figure(tmp_path):
    out = tmp_path / "c"
    proc = _cli("compare-plants", str(_short_file(tmp_path, PAPER)), "--out", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "compare-plants.json").read_text())
    own, mj = (summary["plants"][k]["metrics"] for k in ("own", "mujoco"))
    d = summary["relative_difference"]["position_error_max"]
    assert d == pytest.approx((mj["position_error_max"] - own["position_error_max"]) / own["position_error_max"])
    assert abs(d) < 0.1 and "verdict: PASS" in proc.stdout
    assert (out / "compare-plants.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("verb, extra", [("export-mjcf", ["--out", "m.xml"]), ("compare-plants", ["--out", "c"]),
                                         ("simulate", ["--out", "s", "--plant", "mujoco"])])
def test_a_robot_mujocos_model_does_not_express_is_one_line_before_any_work(tmp_path, verb, extra):
    args = [a if a in ("--out", "--plant", "mujoco") else str(tmp_path / a) for a in extra]
    proc = _cli(verb, str(ROOT / "configs" / "four_link_arc.toml"), *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == ("error: [plant] surfaces[0] is a 'circle': the MuJoCo plant has line surfaces "
                                   "only (a circle's inside is no MuJoCo geom)")


def test_export_mjcf_writes_a_model_mujoco_loads(tmp_path):
    import mujoco

    out = tmp_path / "model.xml"
    proc = _cli("export-mjcf", str(PAPER), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}: 2 links")
    model = mujoco.MjModel.from_xml_path(str(out))
    assert (model.nq, model.nu, model.ngeom) == (4, 2, 4)


def test_a_step_mujoco_cannot_take_is_named_and_leaves_no_log_file(tmp_path, monkeypatch):
    """MuJoCo answers a NaN or a huge value in its state by resetting it and writing MUJOCO_LOG.TXT
    where it runs: the plant says it diverged instead, and the loop stops on it."""
    from runtime import mjcf

    monkeypatch.chdir(tmp_path)
    config = load_config(PAPER)
    _, x0, built = mjplant.start(config, load(config.structure))
    plant = mjplant.MujocoPlant(built.model, mjcf.describe(config))
    plant.set_state(x0)
    plant.step(np.zeros(2), 1)
    assert not plant.diverged
    bad = x0.copy()
    bad[2] = 1e12  # a link speed MuJoCo refuses
    plant.set_state(bad)
    plant.step(np.zeros(2), 1)
    assert plant.diverged and not list(tmp_path.iterdir())

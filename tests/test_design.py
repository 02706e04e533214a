"""``gains = "design"``: the model's numbers the rule is fed, taken independently, and the design in use."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen import gains
from codegen.config import load_config, model_parameters
from codegen.dynamics import constraint_jacobian
from runtime.design import designed, load_designed
from runtime.library import load
from runtime.loop import run_start
from runtime.resolve import resolve

ROOT = Path(__file__).resolve().parent.parent
TEMPLATE = ROOT / "configs" / "urdf_table.toml"


@pytest.fixture(scope="module")
def template():
    config = load_config(TEMPLATE)
    return config, load(config.structure)


def _static_deflection(config, q, lam, p) -> np.ndarray:
    """theta - q at rest from (1) with q'' = q' = 0: K (theta - q) = h(q, 0) + J lambda, by the VM."""
    robot = config.robot
    x = ca.SX.sym("q", robot.n)
    torque = ca.Function("t", [x], [robot.bias(x, ca.DM.zeros(robot.n), p) + constraint_jacobian(robot, x, p) @ lam])
    return np.array(torque(q)).ravel() / np.array(robot.stiffness(p)).ravel()


def test_the_design_takes_K5_and_the_pid_from_the_models_pressing_spring_over_the_force_range(template):
    config, lib = template
    assert config.gains_design and config.control.K5 == ()
    d = designed(config, lib)
    assert not d.gains_design
    p = model_parameters(config)  # the controller's model, not the plant
    q0 = run_start(config, lib, np.array(config.plant), np.zeros(1))[2][:config.robot.n]
    s = config.chosen_sigma[0]
    lam_max = 20.0  # the task's lambda^d ramps from 10 to 20 N
    deflection = max(abs(_static_deflection(config, q0, ca.DM([lam]), p)[s]) for lam in (10.0, lam_max))
    J = np.array(ca.Function("J", [x := ca.SX.sym("q", config.robot.n)],
                             [constraint_jacobian(config.robot, x, p)])(q0))
    value = dict(zip(config.robot.param_names, p))
    k = value[f"k{s + 1}"]
    assert d.control.K5[0] == pytest.approx(max(abs(deflection) / (0.01 * lam_max), 10 / (abs(1 / J[s, 0]) * k)),
                                            rel=1e-9)
    gamma = 1 - d.control.K5[0] * k / J[s, 0]
    want = gains.force_pid(value[f"t{s + 1}"], value[f"f{s + 1}"], k, gamma, omega1=20.0)
    np.testing.assert_allclose([d.force.kp[0], d.force.ki[0], d.force.kd[0]], want, rtol=1e-9)
    assert d.force.tf == pytest.approx((3e-4,), rel=1e-12)
    # K1, K2, K4 and KI from the period; K3 at least a decade below K4 on every joint.
    np.testing.assert_allclose([d.control.K1, d.control.K2, d.control.K4, d.control.KI],
                               [[400.0] * 5, [40.0] * 5, [3000.0] * 5, [5.0] * 5], rtol=1e-12)
    # K3 from D^-1 of (12): D = K_alpha^-1 N^T M N, N the motions along the surface, [I; -J_s^-T J_a^T].
    M = np.array(ca.Function("M", [x], [config.robot.mass_matrix(x, p)])(q0))
    a = list(config.alpha)
    N = np.vstack([np.eye(len(a)), -np.linalg.solve(J[[s], :].T, J[a, :].T)])
    order = a + [s]
    D = (N.T @ M[np.ix_(order, order)] @ N) / np.array([value[f"k{j + 1}"] for j in a])[:, None]
    mu = config.mismatch
    want_K3 = np.clip(2 * (2 * mu + mu**2) * np.diag(np.linalg.inv(D)) / 3000.0, 300.0, 1000.0)
    np.testing.assert_allclose(d.control.K3, want_K3, rtol=1e-9)
    assert d.control.feedforward and "gains by the design rule" in d.notes[-1]


def test_a_config_with_its_own_gains_is_left_as_it_is(template):
    _, lib = template
    given = load_designed(ROOT / "configs" / "ur5_table.toml")
    assert designed(given, lib) is given and not given.gains_design


def test_an_undesigned_config_is_refused_where_its_gains_would_be_used(template):
    config, lib = template
    with pytest.raises(ValueError, match=r"gains = \"design\" is not designed yet: pass the config through"):
        resolve(config, lib, np.zeros(config.robot.n))


def test_the_design_follows_the_model_draw(template):
    """Another seed's model has other springs: another K5 and PID, the same rate gains."""
    config, lib = template
    a, b = designed(config, lib), designed(dataclasses.replace(config, seed=2), lib)  # k2 10 % low, not high
    assert a.control.K1 == b.control.K1 and a.control.K5 != b.control.K5 and a.force.ki != b.force.ki


def test_simulate_runs_the_template_with_designed_gains_and_says_which(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(TEMPLATE), "--no-figure", "--out",
                           str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "note: gains by the design rule: K1 = 400" in proc.stdout and "verdict: PASS" in proc.stdout
    run = json.loads((tmp_path / "run.json").read_text())
    text = json.dumps(run)
    assert "K5" in text and "design" in text


def test_joints_softer_than_the_loops_are_refused_in_one_line(tmp_path):
    """The planar chains' k = 10 N m/rad joints put their slowest link mode near 0.2 rad/s, a
    hundred times below omega1 = 20: the rule's gains would lose the wall (measured), so it
    refuses, naming the mode and the bound, and exits 2."""
    import tomlkit

    data = tomlkit.parse((ROOT / "configs" / "three_link_wall.toml").read_text())
    for k in ("K1", "K2", "K3", "K4", "K5", "KI", "feedforward"):
        data["control"].pop(k, None)
    data["control"]["gains"] = "design"
    del data["force"]
    path = tmp_path / "soft.toml"
    path.write_text(tomlkit.dumps(data))
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(path), "--no-figure", "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and line.startswith("error: soft.toml: [control] gains = \"design\" assumes joints "
                                                "stiffer than its loops, but the slowest link mode at the start, "
                                                "sqrt(min eig D^-1) = 0.")
    assert "is below omega1 / 4 = 5 rad/s: give K1 ... K5, KI and the [force] PID by hand" in line


def test_the_design_rules_D_is_the_models_arm():
    """With [model.inertials] the rule's D (12) is that of the model's arm, not the plant's."""
    from codegen.config import load_config
    from codegen.robots import FAMILIES
    from codegen.robots.urdf import Inertial, with_inertials
    from conftest import ROOT
    from runtime.design import _D
    config = load_config(ROOT / "configs" / "ur5_table_hardware.toml")
    heavier = (("link2", Inertial(mass=12.0)),)
    arm = dataclasses.replace(config.arm, urdf=with_inertials(config.arm.urdf, heavier))
    model = dataclasses.replace(config, model_inertials=heavier)
    as_plant = dataclasses.replace(config, arm=arm, robot=FAMILIES["urdf"].build(0, config.surfaces, arm))
    q, p = np.full(config.robot.n, 0.3), np.array(config.plant)
    theta = q + 1e-3
    np.testing.assert_array_equal(_D(model, q, theta, p), _D(as_plant, q, theta, p))
    D, D_plant = _D(model, q, theta, p), _D(config, q, theta, p)
    assert np.abs(D - D_plant).max() > 0.01 * np.abs(D_plant).max()

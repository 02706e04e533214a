"""Config validation: every bad input gives one line naming the file and the key."""

from __future__ import annotations

import copy
import subprocess
import sys
import dataclasses
import tomllib

import numpy as np
import pytest

from codegen.config import ConfigError, load_config, model_parameters, parse
from codegen.selection import choose_sigma
from conftest import PAPER

BASE = tomllib.loads(PAPER.read_text())


def _with(path_value):
    data = copy.deepcopy(BASE)
    for path, value in path_value:
        node = data
        *head, last = path
        for k in head:
            node = node[k]
        if value is None:
            del node[last]
        else:
            node[last] = value
    return data


BAD = [
    ([(("plant", "m1"), -1.0)], r"\[plant.m1\] must be > 0"),
    ([(("plant", "k2"), 0.0)], r"\[plant.k2\] must be > 0"),
    ([(("plant", "l1"), "long")], r"\[plant.l1\] must be a number"),
    ([(("plant", "mass1"), 1.0)], r"\[plant.mass1\] is not a known key"),
    ([(("plant", "a"), None)], r"\[plant.a\] is missing"),
    # "kl" for "k1": a lookalike, too far apart for difflib alone
    ([(("plant", "k1"), None), (("plant", "kl"), 10.0)], r"\[plant.k1\] is missing \(is 'kl' a typo for it\?\)"),
    ([(("plant", "lc1"), 1.5)], r"\[plant.lc1\] must be within the link, 0 <= lc <= l = 1.0, got 1.5"),
    ([(("reference", "q"), [{"joint": 1, "offset": 0.4, "omega": 1.0}])], r"\[reference.q\[0\].amplitude\] is missing"),
    ([(("targets",), {"pass_rate": 1.5})], r"\[targets.pass_rate\] must be a fraction in \(0, 1\]"),
    ([(("control", "K1"), -8.0)], r"\[control.K1\] must be > 0"),
    ([(("control", "K2"), [1.0, 2.0])], r"\[control.K2\] must have 1 entries"),
    ([(("control", "eps"), [0.1, 0.0, 0.1])], r"\[control.eps\] must be > 0"),
    ([(("control", "Q1"), [[1.0, 2.0], [2.0, 1.0]])], r"\[control.Q1\] must be symmetric positive definite"),
    ([(("control", "Q1"), [1.0, -2.0])], r"\[control.Q1\] must be > 0"),
    ([(("control", "Q1"), [1.0, 2.0, 3.0])], r"\[control.Q1\] must have 2 entries"),
    ([(("control", "Q1"), 0.0)], r"\[control.Q1\] must be > 0"),
    ([(("control", "Q1"), "identity")], r"\[control.Q1\] must be a number"),
    ([(("control", "feedforward"), 1)], r"\[control.feedforward\] must be true or false, got 1"),
    ([(("control", "gains"), "auto")], r"\[control.gains\] must be \"design\" \(or left out"),
    ([(("control", "gains"), "design")], r"\[control.K1\] cannot be combined with gains = \"design\", which sets it"),
    ([(("control", "gains"), "design")] + [(("control", k), None) for k in ("K1", "K2", "K3", "K4", "K5")],
     r"\[force.settling_time\] cannot be combined with \[control\] gains = \"design\", which sets the force PID"),
    ([(("control", "start_torque"), "drives")], r"\[control.start_torque\] must be one of \['model', 'held'\]"),
    ([(("control", "start_torque"), "held"), (("control", "start_time"), 0.0)],
     r"\[control.start_torque\] = \"held\" needs start_time > 0"),
    ([(("control", "sigma"), [3])], r"\[control.sigma\] joint indices must be distinct and in 1..2"),
    ([(("control", "sigma"), [1, 2])], r"\[control.sigma\] must be a list of 1 joint"),
    ([(("control", "sigma"), "automatic")], r"\[control.sigma\] must be a list of 1 joint indices \(1-based\) or \"auto\""),
    ([(("control", "sigma"), "auto"), (("reference", "q"), [{"joint": 3, "offset": 0.4, "amplitude": 0.0, "omega": 0.0}])],
     r"\[reference.q\[0\].joint\] must be a joint in 1..2"),
    ([(("control", "sigma"), "auto"), (("reference", "q"), [{"joint": 1, "offset": -0.5, "amplitude": 0.0, "omega": 0.0}])],
     r"\[control.sigma\] \"auto\" failed: the desired motion leaves the contact surface at t=0.00 s"),
    ([(("control", "rho1"), {"const": 1.0, "e3": 1.0})], r"\[control.rho1.e3\] is not a known key"),
    ([(("control", "rho3"), -1.0)], r"\[control.rho3\] must be >= 0"),
    ([(("control", "KK5"), 1.0)], r"did you mean 'K5'"),
    ([(("simulation", "control_period"), 0.0)], r"\[simulation.control_period\] must be > 0"),
    ([(("simulation", "substeps"), 0)], r"\[simulation.substeps\] must be >= 1"),
    ([(("simulation", "t_end"), 10.00005)], r"\[simulation.t_end\] must be a whole number of control periods"),
    ([(("simulation", "tend"), 1.0)], r"did you mean 't_end'"),
    ([(("model", "mismatch"), 1.5)], r"\[model.mismatch\] must be < 1"),
    ([(("model", "seed"), 1.5)], r"\[model.seed\] must be an integer"),
    ([(("force", "type"), "lqr")], r"\[force.type\] must be 'pid' or 'state_space'"),
    ([(("force", "kp"), 1.0)], r"\[force.kp\] cannot be combined with settling_time"),
    ([(("force", "settling_time"), None)], r"\[force.settling_time\] is needed"),
    ([(("force", "discretization"), "euler")], r"\[force.discretization\] must be one of"),
    ([(("reference", "q"), [{"joint": 2, "offset": 0.4, "amplitude": 0.0, "omega": 0.0}])], r"must be a position-controlled joint \[1\]"),
    ([(("reference", "lambda"), [{"t": [0.0, 0.0], "value": [1.0, 2.0]}])], r"must be strictly increasing"),
    ([(("robot",), "three_link")], r"\[robot\] must be one of \['paper_two_link', 'planar', 'urdf'\], got 'three_link'"),
    # the true wall's contact model
    ([(("plant", "wall"), {"contact": "soft"})], r"\[plant.wall.contact\] must be one of \['rigid', 'compliant'\]"),
    ([(("plant", "wall"), {"contact": "compliant", "damping": 10.0})], r"\[plant.wall.stiffness\] is missing"),
    ([(("plant", "wall"), {"contact": "compliant", "stiffness": 1e5})], r"\[plant.wall.damping\] is missing"),
    ([(("plant", "wall"), {"contact": "compliant", "stiffness": -1.0, "damping": 1.0})],
     r"\[plant.wall.stiffness\] must be > 0"),
    ([(("plant", "wall"), {"contact": "compliant", "stiffness": 1e5, "damping": 1.0, "damping_model": "hertz"})],
     r"\[plant.wall.damping_model\] must be one of \['kelvin_voigt', 'hunt_crossley'\]"),
    ([(("plant", "wall"), {"stiffness": 1e5})], r"\[plant.wall.stiffness\] is for contact = \"compliant\" only"),
    ([(("plant", "wall"), {"mu": -0.1})], r"\[plant.wall.mu\] must be >= 0"),
    ([(("plant", "wall"), {"mu": 0.5, "mu_static": 0.3})], r"\[plant.wall.mu_static\] must be >= mu = 0.5"),
    ([(("plant", "wall"), {"mu": 0.3, "v_smooth": 0.0})], r"\[plant.wall.v_smooth\] must be > 0"),
    ([(("plant", "wall"), {"v_stribeck": 0.01})], r"\[plant.wall.v_stribeck\] shapes friction, and none is given"),
    ([(("plant", "wall"), {"mu": 0.3, "friction": 0.3})], r"\[plant.wall.friction\] is not a known key"),
    ([(("plant", "wall"), 0.3)], r"\[plant.wall\] must be a table"),
    # the law's friction compensation
    ([(("control", "friction_compensation"), True)], r"\[control.mu_hat\] is missing"),
    ([(("control", "mu_hat"), 0.3)], r"\[control.mu_hat\] is for friction_compensation = true only"),
    ([(("control", "friction_compensation"), True), (("control", "mu_hat"), -0.3)], r"\[control.mu_hat\] must be >= 0"),
    ([(("control", "friction_compensation"), True), (("control", "mu_hat"), 0.3),
      (("control", "friction_slip"), "estimated")], r"\[control.friction_slip\] must be one of \['measured', 'desired'\]"),
    ([(("control", "friction_compensation"), True), (("control", "mu_hat"), 0.3), (("control", "v_smooth_hat"), 0.0)],
     r"\[control.v_smooth_hat\] must be > 0"),
    ([(("control", "friction_compensation"), True), (("control", "mu_hat"), 0.3), (("control", "lambda_filter"), -0.01)],
     r"\[control.lambda_filter\] must be >= 0"),
    ([(("control", "lambda_filter"), 0.02)], r"\[control.lambda_filter\] is for friction_compensation = true only"),
    # the guards: a ratio of Hadamard's inequality cannot exceed 1
    ([(("guards",), {"D_ratio_min": 1.5})], r"\[guards.D_ratio_min\] must be <= 1, got 1.5"),
    ([(("guards",), {"J_sigma_ratio_min": -1e-3})], r"\[guards.J_sigma_ratio_min\] must be >= 0"),
    ([(("guards",), {"det_D_mn": 1e-30})], r"did you mean 'det_D_min'"),
]


@pytest.mark.parametrize("changes,message", BAD)
def test_bad_config_is_rejected_with_key_and_file(changes, message):
    with pytest.raises(ConfigError, match=message) as info:
        choose_sigma(parse(_with(changes), PAPER))
    text = str(info.value)
    assert text.startswith("paper_fig4.toml: ")
    assert "\n" not in text


def test_shipped_config_loads():
    cfg = load_config(PAPER)
    assert cfg.sigma == (1,) and cfg.alpha == (0,)
    assert cfg.control.K1 == (8.0,) and cfg.control.K4 == (10.0,)
    assert cfg.mismatch == 0.10


@pytest.mark.parametrize("Q1,want", [(2.5, 2.5 * np.eye(2)), ([1.0, 3.0], np.diag([1.0, 3.0])),
                                     ([[2.0, 0.5], [0.5, 1.0]], [[2.0, 0.5], [0.5, 1.0]])])
def test_Q1_is_a_matrix_its_diagonal_or_a_multiple_of_the_identity(Q1, want):
    np.testing.assert_array_equal(parse(_with([(("control", "Q1"), Q1)]), PAPER).control.Q1, want)


def test_the_guards_judge_the_scale_free_ratios_and_only_a_floor_of_the_absolute_ones():
    g = parse(_with([]), PAPER).guards
    assert (g.det_J_sigma_min, g.det_D_min, g.J_sigma_ratio_min, g.D_ratio_min) == (1e-9, 0.0, 1e-3, 1e-6)
    g = parse(_with([(("guards",), {"det_D_min": 1e-30, "D_ratio_min": 0.0})]), PAPER).guards
    assert (g.det_D_min, g.D_ratio_min) == (1e-30, 0.0)


def test_the_feedforward_is_off_unless_asked_for():
    assert parse(_with([]), PAPER).control.feedforward is False
    assert parse(_with([(("control", "feedforward"), True)]), PAPER).control.feedforward is True


def test_sigma_auto_runs_the_joint_selection():
    """The paper's motion (q1 on its sinusoid) with sigma = "auto": the algorithm picks joint 2, as the paper does."""
    cfg = choose_sigma(parse(_with([(("control", "sigma"), "auto")]), PAPER))
    assert cfg.sigma_auto and cfg.sigma == (1,) and cfg.drivers == (0,)
    assert cfg.structure == load_config(PAPER).structure


def test_reading_auto_leaves_sigma_unchosen_and_says_so_where_it_is_needed():
    """Reading is parsing only: "auto" stays None until choose_sigma, and using it before fails in one line."""
    cfg = parse(_with([(("control", "sigma"), "auto")]), PAPER)
    assert cfg.sigma is None and cfg.sigma_auto and cfg.drivers == (0,)
    for use in (lambda: cfg.structure, lambda: cfg.alpha):
        with pytest.raises(ConfigError, match=r"^paper_fig4.toml: \[control\] sigma = \"auto\" is not chosen yet"):
            use()
    given = load_config(PAPER)
    assert choose_sigma(given) is given  # a given sigma passes through


def test_the_reader_does_not_import_the_selection_algorithm():
    code = "import sys, codegen.config; print(sorted(m for m in sys.modules if m.startswith('codegen')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "codegen.selection" not in out and "codegen.motion" not in out and "codegen.config" in out


def test_sigma_auto_accepts_a_reference_on_any_joint():
    """Driving joint 2 instead: it is still the best force joint, so q1^d becomes a derived reference."""
    cfg = choose_sigma(parse(_with([(("control", "sigma"), "auto"),
                                    (("reference", "q"), [{"joint": 2, "offset": 1.7, "amplitude": 0.0, "omega": 0.0}]),
                                    (("initial", "q_sigma_guess"), [0.3])]), PAPER))
    assert cfg.sigma == (1,) and cfg.alpha == (0,) and cfg.drivers == (1,)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("robot = \n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_config(bad)


def test_explicit_state_space_force_controller():
    data = _with([(("force",), {"type": "state_space", "A": [[0.5]], "B": [[1.0]], "C": [[0.1]], "D": [[0.2]]})])
    cfg = parse(data, PAPER)
    assert cfg.structure.n_xc == 1


def test_model_is_off_by_exactly_the_mismatch_on_the_uncertain_parameters(config):
    model = model_parameters(config)
    plant = np.array(config.plant)
    ratio = dict(zip(config.robot.param_names, model / plant))
    for name in config.robot.param_names:
        if name in config.robot.uncertain:
            assert abs(ratio[name] - 1) == pytest.approx(config.mismatch, rel=1e-12)
        else:
            assert ratio[name] == 1.0


def test_mismatch_signs_depend_on_the_seed(config):
    draws = {tuple(np.sign(model_parameters(dataclasses.replace(config, seed=s)) - config.plant))
             for s in range(6)}
    assert len(draws) == 6


def test_friction_compensation_covers_the_rows_that_touch():
    """On a wall and an orientation, the law compensates the wall's row only; the structure says so."""
    path = PAPER.parent / "three_link_wall_normal.toml"
    data = tomllib.loads(path.read_text())
    data["control"].update(friction_compensation=True, mu_hat=[0.3, 0.7], friction_slip="desired")
    cfg = parse(data, path)
    f = cfg.control.friction
    assert f.rows == (True, False) and f.mu_hat == (0.3, 0.0) and f.v_smooth_hat == (0.05, 0.05)
    assert f.slip.value == "desired" and f.lambda_filter == 0.0
    assert cfg.structure.compensation == (True, False) and cfg.structure.name.endswith("_fc")
    assert parse(tomllib.loads(path.read_text()), path).structure.compensation == ()


def test_designed_gains_need_only_the_period_and_leave_the_model_s_to_later():
    """gains = "design": K1 ... K4 and KI from the control period, the feedforward on, K5 and the
    force PID's gains empty until runtime.design fills them; [force] may be left out."""
    data = _with([(("control", "gains"), "design"), (("force",), None)]
                 + [(("control", k), None) for k in ("K1", "K2", "K3", "K4", "K5")])
    data["simulation"]["control_period"] = 1e-4
    config = parse(data, PAPER)
    assert config.gains_design and config.control.K5 == () and config.control.feedforward
    np.testing.assert_allclose([config.control.K1[0], config.control.K4[0]], [400.0, 3000.0], rtol=1e-12)
    assert config.force.kp is None and config.force.tf == pytest.approx((3e-4,), rel=1e-12)
    assert not parse(_with([]), PAPER).gains_design


def test_designed_gains_are_refused_for_a_task_that_starts_in_free_space():
    path = PAPER.parent / "paper_fig4_contact.toml"
    data = tomllib.loads(path.read_text())
    for k in ("K1", "K2", "K3", "K4", "K5", "KI"):
        data["control"].pop(k, None)
    data["control"]["gains"] = "design"
    data.pop("force")
    with pytest.raises(ConfigError, match=r"\[control.gains\] = \"design\" designs at a start in contact"):
        parse(data, path)

"""A contact model's checks before a run and its logged signals (runtime/contact.py)."""

from __future__ import annotations

import copy
import dataclasses
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import paper_numpy as ref
from codegen.config import ConfigError, parse
from runtime import contact
from runtime.library import load
from runtime.loop import run_start, simulate
from runtime.outputs import csv_columns
from runtime.resolve import simulation_vector

from conftest import PAPER, ROOT
from test_contact import tip_jacobian, wall_config

DAMPED = 'contact = "compliant"\nstiffness = 1e5\ndamping = 800.0'


def margin_by_hand(q, p, mu):
    """1 - mu |J_x M^-1 J_z^T| / (J_x M^-1 J_x^T): the wall's row is x, the slip is along z."""
    M, _ = ref.M_h(q, np.zeros(2), p)
    Jx, Jz = tip_jacobian(q, p)
    return 1 - mu * abs(Jx @ np.linalg.solve(M, Jz)) / (Jx @ np.linalg.solve(M, Jx))


@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_the_painleve_margin_is_the_two_link_formula(tmp_path, mu):
    cfg = wall_config(tmp_path, f"mu = {mu}\nmu_static = {mu}")
    lib = load(cfg.structure)
    p = np.array(cfg.plant)
    p_sim = simulation_vector(cfg, lib.manifest.layouts["simulation"])
    for q in ([0.4, 1.8], [0.3, 2.0], [0.5, 1.6]):
        x = np.concatenate([q, [0.1, -0.2], q, [0, 0]])
        margin = lib.contact_signals(x, [5.0], p, p_sim)[2][0]
        np.testing.assert_allclose(margin, margin_by_hand(np.array(q), p, mu), rtol=1e-12)


def test_a_rigid_wall_near_painleve_is_refused_before_the_run(tmp_path):
    """mu = 1 on the paper arm's rigid wall leaves a margin of 0.24 on the motion: refused in one
    line that names the keys; mu = 0.3 (margin about 0.77) runs."""
    cfg = wall_config(tmp_path, "mu = 1.0")
    with pytest.raises(contact.ContactConfigError, match=r"Painleve's paradox at t=.* margin 0\.2\d+ < 0\.25") as e:
        simulate(cfg)
    assert "\n" not in str(e.value) and "mu and mu_static" in str(e.value)
    ok = wall_config(tmp_path, "mu = 0.3", "ok.toml")
    lib = load(ok.structure)
    contact.check(ok, lib, np.array(ok.plant), simulation_vector(ok, lib.manifest.layouts["simulation"]))


def test_too_few_substeps_for_a_stiff_wall_are_refused_with_the_count_that_does(tmp_path):
    stiff = wall_config(tmp_path, 'contact = "compliant"\nstiffness = 1e9\ndamping = 0.0')
    with pytest.raises(contact.ContactConfigError, match=r"\[simulation.substeps\] = 1 is too few .* "
                                                          r"use substeps >= (\d+)") as e:
        simulate(stiff)
    needed = int(str(e.value).rsplit(">= ", 1)[1].split(",")[0])
    # the rate is sqrt(k / m_eff): at 1e9 N/m and an effective mass near 1 kg, about 3e4 1/s
    assert 2 <= needed <= 8
    text = wall_config(tmp_path, 'contact = "compliant"\nstiffness = 1e9\ndamping = 0.0').path.read_text()
    path = tmp_path / "enough.toml"
    path.write_text(text.replace("substeps = 1", f"substeps = {needed}"))
    cfg = parse(tomllib.loads(path.read_text()), path)
    lib = load(cfg.structure)
    contact.check(cfg, lib, np.array(cfg.plant), simulation_vector(cfg, lib.manifest.layouts["simulation"]))


def test_the_cli_refuses_a_contact_it_cannot_simulate_with_exit_2(tmp_path):
    cfg = wall_config(tmp_path, "mu = 2.0")
    run = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(cfg.path), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 2, run.stderr
    assert "Painleve" in run.stderr and "Traceback" not in run.stderr


def test_a_rubbing_run_logs_slip_friction_and_contact_per_row(tmp_path):
    """The CSV's slip1 is |tip z velocity| of the logged q, q'; friction1 is mu lambda u + viscous v
    from the formula; in_contact1 is 1 while lambda > 0. Absent without a contact model."""
    cfg = wall_config(tmp_path, DAMPED + "\nmu = 0.3\nviscous = 1.0")
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, t_end=2.0, metrics_from=1.0))
    result = simulate(cfg)
    cols = dict(csv_columns(result))
    p = np.array(cfg.plant)
    k = np.arange(0, len(result.t), 997)
    v = np.array([tip_jacobian(result["q"][i], p)[1] @ result["dq"][i] for i in k])
    np.testing.assert_allclose(cols["slip1"][k], np.abs(v), rtol=1e-9, atol=1e-12)
    lam = result["lambda"][k, 0]
    u = v / np.sqrt(v**2 + 1e-3**2)
    np.testing.assert_allclose(cols["friction1"][k], np.abs(0.3 * lam * u + 1.0 * v), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(cols["in_contact1"], (result["lambda"][:, 0] > 0).astype(float))
    assert cols["slip1"].max() > 0.05  # the tip does slide
    assert result.metrics["slip_max"] == pytest.approx(cols["slip1"].max())
    assert result.metrics["friction_max"] == pytest.approx(cols["friction1"].max())
    assert result.metrics["penetration_max"] == pytest.approx(result["phi"].max())
    assert np.isnan(result.metrics["constraint_residual_max"])  # no rigid row to hold
    plain = dict(csv_columns(simulate(parse(tomllib.loads(PAPER.read_text()), PAPER))))
    assert not {"slip1", "friction1", "in_contact1"} & set(plain)


def test_an_orientation_cannot_rub_or_give():
    data = tomllib.loads((ROOT / "configs" / "three_link_wall_normal.toml").read_text())
    bad = copy.deepcopy(data)
    bad["plant"]["surfaces"][1]["mu"] = 0.3
    with pytest.raises(ConfigError, match=r"\[plant.surfaces\[1\].mu\] is for a surface the tool touches"):
        parse(bad, ROOT / "configs" / "three_link_wall_normal.toml")
    good = copy.deepcopy(data)
    good["plant"]["surfaces"][0].update(contact="compliant", stiffness=1e5, damping=800.0, mu=0.2)
    cfg = parse(good, ROOT / "configs" / "three_link_wall_normal.toml")
    assert cfg.structure.contact.compliant == (True, False) and cfg.structure.contact.friction == (True, False)
    assert cfg.structure.name.endswith("_kcfr")


def test_a_compliant_start_is_pressed_to_its_static_depth(tmp_path):
    """phi(q0) = lambda^d(0) / stiffness: the surface pushes with lambda^d from the first sample."""
    cfg = wall_config(tmp_path, DAMPED)
    lib = load(cfg.structure)
    _, _, x0 = run_start(cfg, lib, np.array(cfg.plant), np.zeros(1))
    np.testing.assert_allclose(ref.phi(x0[:2], np.array(cfg.plant)), [5.0 / 1e5], rtol=1e-9)
    p_sim = simulation_vector(cfg, lib.manifest.layouts["simulation"])
    np.testing.assert_allclose(lib.plant_output(x0, np.array(cfg.plant), p_sim)[0], [5.0], rtol=1e-9)
    # The start's residual is measured from that depth, not from the surface.
    short = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, t_end=0.01, metrics_from=0.0))
    m = simulate(short, lib).metrics
    assert m["start_residual"] == pytest.approx(abs(ref.phi(x0[:2], np.array(cfg.plant))[0] - 5.0 / 1e5), abs=1e-18)
    assert m["start_residual"] <= m["start_residual_tolerance"]


def test_the_bounds_check_refuses_a_plant_it_does_not_model(tmp_path):
    """Theorem 1's eta1 is the rigid, frictionless plant's: a compliant wall gets one line, not
    ratios computed for the wrong plant."""
    from runtime.analyses import bounds
    from runtime.errors import InputError
    cfg = wall_config(tmp_path, DAMPED)
    cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, t_end=0.5, metrics_from=0.1))
    with pytest.raises(InputError, match=r"the bounds check covers the paper's rigid, frictionless plant"):
        bounds.check(simulate(cfg))

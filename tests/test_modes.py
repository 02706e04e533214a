"""`modes`: the closed loop's modes through the generated C, against CasADi's own derivatives."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from codegen.functions import SymbolicModel, sample
from codegen.selection import load_chosen
from conftest import PAPER, ROOT
from runtime.analyses import modes
from runtime.errors import InputError
from runtime.library import load
from runtime.loop import run_start
from runtime.resolve import resolve


def test_the_finite_differences_through_the_c_are_the_loops_exact_jacobian(lib):
    """The paper arm, ideal hardware, one substep: the fused sample is the whole one-period map,
    and CasADi differentiates it exactly (AD on the VM). In the coordinates the modes are taken in
    (along the wall, the states that act on the loop), the central differences through the C
    give the same matrix, and so the same modes."""
    config = load_chosen(PAPER)
    lin = modes.linearise(config, lib)
    model = SymbolicModel.of(config.structure)
    n_x, n_xk = lin.n_x, model.state.size
    assert np.all(lin.B[n_x + n_xk:, lin.keep] == 0)  # no hardware state acts: the hardware is ideal
    _, ref_rows, x0 = run_start(config, lib, np.array(config.plant), np.zeros(1))
    res = resolve(config, lib, x0[:config.robot.n])
    y = ca.SX.sym("y", n_x + n_xk)
    out = sample(model)(x=y[:n_x], ref=ref_rows[0], xk=y[n_x:], p_plant=res.p_plant, p_model=res.p_model,
                        p_ctrl=res.p_ctrl, p_sim=res.p_sim)
    jac = ca.Function("one_period", [y], [ca.jacobian(ca.vertcat(out["x_next"], out["xk_next"]), y)])
    J = np.array(jac(lin.y0[:n_x + n_xk]))
    B = lin.B[:n_x + n_xk]
    exact = np.linalg.lstsq(B, J @ B, rcond=None)[0][np.ix_(lin.keep, lin.keep)]
    fd = lin.A[np.ix_(lin.keep, lin.keep)]
    assert fd.shape[0] >= 6
    np.testing.assert_allclose(fd, exact, rtol=0, atol=1e-6 * np.abs(exact).max())
    found = modes.modes(lin, config.robot.n)
    rates = sorted(np.log(np.linalg.eigvals(exact)).real / lin.period, reverse=True)
    assert found[0].rate == pytest.approx(rates[0], rel=1e-6)


def test_a_task_that_approaches_has_no_static_contact_to_linearise(lib):
    config = load_chosen(ROOT / "configs" / "paper_fig4_contact.toml")
    with pytest.raises(InputError, match="starts in free space"):
        modes.linearise(config, lib)


def test_modes_exits_3_and_names_the_joints_when_a_mode_grows(tmp_path):
    """eps3 = 1e-5 puts rho3^2/eps3 = 4e7 1/s in the motor loop: beyond what 1 kHz holds."""
    cfg = tmp_path / "fast.toml"
    cfg.write_text(PAPER.read_text().replace("eps = [0.1, 0.1, 0.1]", "eps = [0.1, 0.1, 1e-5]"))
    assert cfg.read_text() != PAPER.read_text()
    proc = subprocess.run([sys.executable, "-m", "runtime", "modes", str(cfg), "--settle", "0.01"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "verdict: FAIL" in proc.stdout and "grows" in proc.stdout
    ok = subprocess.run([sys.executable, "-m", "runtime", "modes", str(PAPER)], capture_output=True, text=True,
                        cwd=ROOT, timeout=600)
    assert ok.returncode == 0 and ok.stdout.strip().splitlines()[-1].startswith("verdict: PASS, every mode decays")


@pytest.mark.slow  # two linearisations of a 6-DoF arm, about 30 s
def test_the_ur5_task_has_no_growing_mode_and_without_the_feedforward_a_slow_wrist():
    """With the stiff-joint feedforward the slowest mode is the integral's, near -KI = -5 1/s; without
    it the wrist's motor lag holds a mode near 0 rad/s (docs/how-to/modes.md), in the last wrist."""
    config = load_chosen(ROOT / "configs" / "ur5_table.toml")
    lib = load(config.structure, say=lambda msg: None)
    on = modes.modes(modes.linearise(config, lib, settle=0.5), 6)
    no_feedforward = dataclasses.replace(config, control=dataclasses.replace(config.control, feedforward=False))
    off = modes.modes(modes.linearise(no_feedforward, lib, settle=0.5), 6)
    assert not any(md.grows for md in on + off)
    assert -8.0 < on[0].rate < -3.0
    assert -0.5 < off[0].rate < 0.0 and off[0].joints[0][0] == 6

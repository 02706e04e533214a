"""Planar n-link chains: the builder against the paper, the reduced dynamics, and the shipped configs."""

from __future__ import annotations

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from codegen import dynamics as dyn
from codegen.selection import load_chosen
from codegen.robots import paper_two_link as arm
from codegen.robots.planar import planar_chain
from codegen.spec import Structure
from conftest import ROOT
from runtime.loop import simulate

SHIPPED = ["three_link_wall", "three_link_wall_normal", "three_link_wall_normal_auto", "four_link_arc"]


def test_two_link_chain_equals_the_paper_closed_form():
    """With n = 2 and the wall x = a, the builder's M, h and phi are eqs. (50)-(54), to 1e-12."""
    r = planar_chain(2, ("line",))
    q, dq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    p, pp = ca.SX.sym("p", r.n_p), ca.SX.sym("pp", 18)
    built = ca.Function("b", [q, dq, p], [r.mass_matrix(q, p), r.bias(q, dq, p), r.constraint(q, p)])
    paper = ca.Function("p", [q, dq, pp], [arm.mass_matrix(q, pp), arm.bias(q, dq, pp), arm.constraint(q, pp)])
    rng = np.random.default_rng(7)
    rename = {"c1": "c5", "c2": "c6"}
    for _ in range(300):
        P = dict(zip(arm.Params._fields, rng.uniform(0.2, 2.0, 18)))
        values = {**P, "s1_angle": 0.0, "s1_offset": P["a"]}
        vb = [values[rename.get(k, k)] for k in r.param_names]
        x, v = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        for a, b in zip(built(x, v, vb), paper(x, v, [P[k] for k in arm.Params._fields])):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=3e-14, atol=3e-14)  # 4e-15 achieved


@pytest.mark.parametrize("n,surfaces,sigma", [(3, ("line", "orientation"), (1, 2)), (4, ("circle",), (2,)),
                                              (5, ("line",), (4,))])
def test_reduced_dynamics_hold_for_chains(n, surfaces, sigma):
    """(12) and (8) on the full model's motion, for several constraints and splits."""
    r = planar_chain(n, surfaces)
    sp = dyn.Split.from_sigma(n, sigma)
    q, dq, th = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("th", n)
    p = ca.SX.sym("p", r.n_p)
    ddq, lam = dyn.augmented_accelerations(r, q, dq, th, p, ca.DM([0, 0]))
    D, g = dyn.D_and_g(r, sp, q, dq, th[list(sigma)], p)
    lam8 = dyn.contact_force(r, sp, q, ddq, dq, th, p)
    f = ca.Function("f", [q, dq, th, p], [ddq, lam, D.matrix, g, lam8])
    rng = np.random.default_rng(n)
    for _ in range(20):
        pv = rng.uniform(0.5, 1.5, r.n_p)
        x, v = rng.uniform(0.2, 1.2, n), rng.uniform(-1, 1, n)
        t = x + rng.uniform(-0.3, 0.3, n)
        A, L, Dv, gv, L8 = (np.array(o) for o in f(x, v, t, pv))
        a = list(sp.alpha)
        np.testing.assert_allclose(Dv @ A[a] + gv, t[a].reshape(-1, 1), rtol=1e-9, atol=1e-9)  # (12); 2e-10
        np.testing.assert_allclose(L8, L, rtol=1e-12, atol=1e-12)                                # (8); 1.4e-13


def test_passive_chain_keeps_the_constraint_and_energy_balance():
    """A 4-link chain on a circle, tau = 0, no friction, Baumgarte off, over 0.2 s: phi stays at
    rounding (1.8e-15 achieved) and the energy, written out here from the chain's geometry, is
    conserved (the ideal constraint does no work)."""
    r = planar_chain(4, ("circle",))
    x = ca.SX.sym("x", 16)
    p = ca.SX.sym("p", r.n_p)
    rhs = ca.Function("rhs", [x, p], [dyn.plant_rhs(r, x, ca.DM.zeros(4), p, ca.DM([0, 0]))])
    phi = ca.Function("phi", [x, p], [r.constraint(x[:4], p)])
    values = {k: 1.0 for k in r.param_names}
    values.update({f"c{j}": 0.0 for j in range(1, 5)}, **{f"f{j}": 0.0 for j in range(1, 5)})
    q0 = np.array([0.4, 0.5, 0.5, 0.6])
    tip = np.array([np.sum(np.sin(np.cumsum(q0))), np.sum(np.cos(np.cumsum(q0)))])
    values.update(s1_cx=0.3, s1_cz=0.5, s1_r=float(np.linalg.norm(tip - [0.3, 0.5])), g=9.81)
    pv = [values[k] for k in r.param_names]
    xv = ca.DM(np.concatenate([q0, np.zeros(4), q0, np.zeros(4)]))

    def energy(x):
        # Unit links, centres of mass at the link ends (lc = l = 1), unit inertias, m = 1.
        q, dq, th, dth = np.split(np.array(x).ravel(), 4)
        a, da = np.cumsum(q), np.cumsum(dq)
        vx, vz = np.cumsum(np.cos(a) * da), np.cumsum(-np.sin(a) * da)  # com velocities
        kinetic = 0.5 * np.sum(vx**2 + vz**2) + 0.5 * np.sum(da**2) + 0.5 * np.sum(dth**2)
        return kinetic + 0.5 * np.sum((q - th) ** 2) + 9.81 * np.sum(np.cumsum(np.cos(a)))

    e0, worst_phi, worst_e = energy(xv), 0.0, 0.0
    for _ in range(2000):
        xv = dyn.rk4(lambda y: rhs(y, pv), xv, 1e-4)
        worst_phi = max(worst_phi, abs(float(phi(xv, pv))))
        worst_e = max(worst_e, abs(energy(xv) - e0))
    assert worst_phi <= 2e-14
    assert 0 < worst_e <= 1e-14 * abs(e0), (worst_e, e0)  # 1.4e-13 on E0 = 53.7 achieved


@pytest.fixture(scope="module", params=SHIPPED)
def shipped(request):
    cfg = load_chosen(ROOT / "configs" / f"{request.param}.toml")
    return cfg, simulate(cfg)


def test_shipped_configs_meet_their_targets(shipped):
    cfg, result = shipped
    m = result.metrics
    assert result.ok and all(np.all(np.isfinite(v)) for v in result.signals.values())
    for j in cfg.alpha:
        assert m[f"position_error_max_q{j + 1}"] <= 1e-2, (cfg.path.name, j)
    for i in range(cfg.robot.m):
        assert m[f"force_error_rms_relative_{i + 1}"] <= 0.05, (cfg.path.name, i)
    assert m["constraint_residual_max"] <= 1e-8
    assert np.max(np.abs(result["phi"])) <= 5e-14  # drift at rounding: 7.6e-15 achieved


def test_shipped_code_is_committed(shipped):
    """`make generate` covers every shipped config: nothing is built on demand for them."""
    from runtime.paths import GENERATED
    cfg, _ = shipped
    assert (GENERATED / f"{cfg.structure.name}.json").exists()


@pytest.mark.parametrize("name", SHIPPED + ["paper_fig4"])
def test_select_joints_agrees_with_each_shipped_config(name):
    proc = subprocess.run([sys.executable, "-m", "runtime", "select-joints", str(ROOT / "configs" / f"{name}.toml")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert ("it matches the config's sigma" in proc.stdout
            or 'asks for sigma = "auto", so it uses' in proc.stdout)
    assert proc.stdout.count("\n") >= 4  # a header, a row per candidate, the verdict


def test_a_new_structure_is_generated_and_built_on_demand(capsys):
    """The paper arm with joint 1 force-controlled has no committed code: load() builds and caches it."""
    from runtime.library import load
    s = Structure(robot="paper_two_link", sigma=(0,), n_xc=2)
    messages = []
    lib = load(s, say=messages.append)
    assert lib.manifest.sigma == (0,)
    assert lib.path.parent.parent.parent.name == "cache"
    again = load(s, say=messages.append)
    assert again.path == lib.path
    assert len([m for m in messages if m.startswith("no generated code")]) <= 1

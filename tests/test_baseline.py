"""The rigid-joint baseline: its law against plain NumPy, its loop on a nearly rigid plant,
and what it does on the paper's soft joints."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import paper_numpy as ref
import pytest

from codegen.baseline import RigidGains, rigid_law, rigid_layout
from codegen.config import RigidBaseline
from runtime.analyses.baseline import p_rigid, simulate_rigid
from runtime.errors import ControllerFault


def test_rigid_law_matches_plain_numpy(config, model):
    r, sp = model.robot, model.split
    layout = rigid_layout(2, 1)
    q, dq, lam, xi = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("lam"), ca.SX.sym("xi")
    rr, p, g = ca.SX.sym("ref", 4), ca.SX.sym("p", r.n_p), ca.SX.sym("g", layout.size)
    tau, xi_next = rigid_law(r, sp, q, dq, lam, rr[0], rr[1], rr[2], rr[3], xi, p, RigidGains.unpack(g, layout))
    law = ca.Function("law", [q, dq, lam, rr, xi, p, g], [tau, xi_next])
    rng = np.random.default_rng(5)
    for _ in range(200):
        qv = np.array([rng.uniform(0.2, 0.6), rng.uniform(1.5, 2.1)])
        dqv, refv = rng.normal(size=2), rng.normal(size=4)
        lamv, xiv = rng.uniform(2, 12), rng.normal()
        pv = np.array(config.plant) * rng.uniform(0.9, 1.1, len(config.plant))
        b = RigidBaseline(omega=rng.uniform(0.5, 5), zeta=rng.uniform(0.5, 1.5), kpf=rng.uniform(0, 1),
                          kif=rng.uniform(0, 30))
        gv = p_rigid(b, 2, 1, 1e-4)
        got_tau, got_xi = (np.array(v).ravel() for v in law(qv, dqv, lamv, refv, xiv, pv, gv))
        want_tau, want_xi = ref.rigid_baseline(qv, dqv, lamv, *refv, xiv, pv, b.omega**2, 2 * b.zeta * b.omega,
                                               b.kpf, b.kif, 1e-4)
        np.testing.assert_allclose(got_tau, want_tau, rtol=0, atol=3e-13)  # 4e-14 achieved
        assert got_xi[0] == pytest.approx(want_xi, abs=1e-14)


def _stiff(config, factor):
    """The paper arm with joints ``factor`` times stiffer and a perfect model."""
    plant = tuple(v * factor if k in ("k1", "k2") else v for k, v in zip(config.robot.param_names, config.plant))
    return dataclasses.replace(config, plant=plant, mismatch=0.0)


def test_on_nearly_rigid_joints_the_baseline_tracks(config):
    """k x 100 and an exact model: the rigid design's assumption nearly holds, so it must work."""
    cfg = dataclasses.replace(_stiff(config, 100.0), baseline=RigidBaseline(omega=0.5, kpf=0.0, kif=0.0))
    m = simulate_rigid(cfg).metrics
    # The paper's targets; achieved 1.06e-3 rad, 1.8 % and 3.1e-15 (the drift at rounding).
    assert m["position_error_max"] <= 5e-3
    assert m["force_error_rms_relative"] <= 0.03
    assert m["constraint_residual_max"] <= 3e-14


def test_on_the_paper_joints_the_baseline_loses_the_task(config):
    """k = 10 with light motor damping: link-side PD through an elastic joint has no s^3 damping
    term to speak of (docs/how-to/campaigns.md), so the arm leaves its motion for any gain set tried."""
    for b in (RigidBaseline(), RigidBaseline(omega=0.5, kpf=0.0, kif=0.0)):
        try:
            m = simulate_rigid(dataclasses.replace(config, baseline=b)).metrics
        except ControllerFault as fault:
            assert "non-finite" in str(fault)
            continue
        assert m["position_error_max"] > 0.1

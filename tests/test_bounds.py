"""The bounds check: the real uncertainty terms of (20), (23) and (25) along a run."""

from __future__ import annotations

import dataclasses

import numpy as np

import paper_numpy as ref
from runtime import bounds
from runtime.simulate import simulate


def test_eta1_matches_a_numpy_evaluation_from_the_paper(paper_result):
    b = bounds.check(paper_result)
    res = paper_result.resolved
    a, s = [0], [1]
    for k in (0, 1234, 50000, 99999):
        q, dq, th = (paper_result[n][k] for n in ("q", "dq", "theta"))
        ddq, _ = ref.augmented(q, dq, th, res.p_plant, *res.p_sim[1:3])
        D, g = ref.D_g(q, dq, th[s], res.p_plant, a, s)
        Dh, gh = ref.D_g(q, dq, th[s], res.p_model, a, s)
        eta1 = (D - Dh) @ ddq[a] + g - gh
        assert np.isclose(b["rho1"]["ratio"][k], np.linalg.norm(eta1) / paper_result["rho"][k, 0], rtol=1e-9)


def test_with_an_exact_model_eta1_vanishes(config, lib):
    exact = dataclasses.replace(config, mismatch=0.0, simulation=dataclasses.replace(
        config.simulation, t_end=0.5, metrics_from=0.1))
    b = bounds.check(simulate(exact, lib))
    assert np.max(b["rho1"]["ratio"]) <= 1e-12


def test_the_shipped_bounds_hold_along_the_paper_run(paper_result):
    b = bounds.check(paper_result)
    for name in ("rho1", "rho2", "rho3"):
        assert b[name]["held_fraction"] == 1.0, (name, b[name]["worst_ratio"])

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


def _synthetic(rng, n=400):
    """Samples [term, const, r1, e3, e4, dq] with term = 0.5 + 2 |r1| exactly and dq irrelevant."""
    r1, dq = rng.uniform(0, 1, n), rng.uniform(0, 3, n)
    return np.column_stack([0.5 + 2 * r1, np.ones(n), r1, rng.uniform(0, 1, n), rng.uniform(0, 1, n), dq])


def test_constant_fit_is_the_largest_term_plus_margin():
    S = _synthetic(np.random.default_rng(0))
    row = bounds.fit_bound(0, S, 0.2, affine=False)
    assert row[0] == 1.2 * S[:, 0].max() and not np.any(row[1:])


def test_affine_fit_recovers_an_affine_term_and_only_uses_allowed_signals():
    """rho1 may use const, r1 and dq: the LP finds 0.5 + 2 |r1| and leaves dq (and e3, e4) at 0."""
    S = _synthetic(np.random.default_rng(1))
    row = bounds.fit_bound(0, S, 0.0, affine=True)
    np.testing.assert_allclose(row, [0.5, 2.0, 0.0, 0.0, 0.0], atol=1e-7)
    covered = S[:, 1:] @ row
    assert np.all(covered >= S[:, 0] - 1e-9) and np.all(covered <= S[:, 0].max() * (1 + 2e-6))


def test_affine_fit_never_exceeds_the_constant_bound_on_its_samples():
    """Tiny errors must not buy huge coefficients (they act as gains rho^2/eps in the next run)."""
    rng = np.random.default_rng(2)
    S = _synthetic(rng)
    S[:, 2:5] *= 1e-4  # a well-tracked run: all error norms tiny
    row = bounds.fit_bound(2, S, 0.2, affine=True)
    assert np.max(S[:, 1:] @ row) <= 1.2 * S[:, 0].max() * (1 + 2e-6)
    assert np.all(S[:, 1:] @ row >= 1.2 * S[:, 0] - 1e-9)

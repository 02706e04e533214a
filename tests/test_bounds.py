"""The bounds check: the real uncertainty terms of (20), (23) and (25) along a run."""

from __future__ import annotations

import dataclasses

import numpy as np

import paper_numpy as ref
from codegen.config import load_config
from runtime.analyses import bounds
from runtime.loop import simulate


def test_eta1_matches_a_numpy_evaluation_from_the_paper(paper_result):
    b = bounds.check(paper_result)
    res = paper_result.resolved
    a, s = [0], [1]
    for k in (1234, 50000, 99999):  # not k = 0, where rho = 0 at the start of its ramp
        q, dq, th = (paper_result[n][k] for n in ("q", "dq", "theta"))
        ddq, _ = ref.augmented(q, dq, th, res.p_plant, *res.p_sim[1:3])
        D, g = ref.D_g(q, dq, th[s], res.p_plant, a, s)
        Dh, gh = ref.D_g(q, dq, th[s], res.p_model, a, s)
        eta1 = (D - Dh) @ ddq[a] + g - gh
        # eta1 is a difference of terms some 25 times its size: a few ulps of each, times that.
        cancel = np.max((np.abs(D @ ddq[a]) + np.abs(Dh @ ddq[a]) + np.abs(g) + np.abs(gh)) / np.abs(eta1))
        assert np.isclose(b["rho1"]["ratio"][k], np.linalg.norm(eta1) / paper_result["rho"][k, 0],
                          rtol=4e-15 * cancel, atol=0)
    assert b["rho1"]["ratio"][0] == np.inf


def test_with_an_exact_model_eta1_vanishes(config, lib):
    exact = dataclasses.replace(config, mismatch=0.0, simulation=dataclasses.replace(
        config.simulation, t_end=0.5, metrics_from=0.1))
    b = bounds.check(simulate(exact, lib))
    assert np.max(b["rho1"]["ratio"]) == 0.0  # the same arithmetic on the same numbers


def test_with_the_feedforward_the_rate_terms_leave_out_what_the_law_feeds_forward(config, lib):
    """kappa = 1: rho2 must bound ||theta'^d_alpha - q'_alpha||, and eta3 holds beta' minus the
    model's q''_alpha = D^-1 (theta_alpha - g) of (12), from a NumPy evaluation from the paper."""
    ff = dataclasses.replace(config, control=dataclasses.replace(config.control, feedforward=True),
                             simulation=dataclasses.replace(config.simulation, t_end=0.5, metrics_from=0.1))
    r = simulate(ff, lib)
    b = bounds.check(r)
    res, a, s, dt = r.resolved, [0], [1], ff.simulation.control_period
    (K, T, F), (Kh, Th, Fh) = ref.KTF(res.p_plant), ref.KTF(res.p_model)
    for k in (1000, 4000):
        dthd = (r["theta_d"][k, a] - r["theta_d"][k - 1, a]) / dt - r["dq_used"][k, a]
        assert np.isclose(b["rho2"]["term"][k], np.linalg.norm(dthd), rtol=1e-12, atol=0)
        q, dq, th, dth = (r[n][k] for n in ("q", "dq", "theta", "dtheta"))
        Dh, gh = ref.D_g(q, dq, th[s], res.p_model, a, s)
        dbeta = (r["beta"][k] - r["beta"][k - 1]) / dt - np.linalg.solve(Dh, th[a] - gh)
        tau, spring = r["tau"][k, a], q[a] - th[a]
        eta3 = ((r["tau_applied"][k, a] - F[a] * dth[a] + K[a] * spring) / T[a]
                - (tau - Fh[a] * dth[a] + Kh[a] * spring) / Th[a] - dbeta)
        assert np.isclose(b["rho3"]["term"][k], np.linalg.norm(eta3), rtol=1e-9, atol=0)


def test_the_shipped_bounds_hold_after_metrics_from_along_the_paper_run(paper_result):
    """After metrics_from they hold; over the whole run the report says from when on, not "held"."""
    b = bounds.check(paper_result)
    t_m = paper_result.config.simulation.metrics_from
    for name in ("rho1", "rho2", "rho3"):
        r = b[name]
        assert r["held_fraction_after_metrics_from"] == 1.0, (name, r["worst_ratio_after_metrics_from"])
        assert r["holds_from"] <= t_m, (name, r["holds_from"])
        # the whole-run figures take in every defined sample, start-up included
        ratio = r["ratio"]
        assert r["worst_ratio"] == np.nanmax(ratio) >= r["worst_ratio_after_metrics_from"]
        assert r["held_fraction"] == np.mean(ratio[~np.isnan(ratio)] <= 1.0)


def _holds_from_by_definition(t, ratio):
    """The first t[i] with the bound holding (or undefined) on every sample from i to the end."""
    for i in range(len(t)):
        if all(np.isnan(r) or r <= 1.0 for r in ratio[i:]):
            return t[i]
    return float("nan")


def test_holds_from_matches_its_definition_on_synthetic_ratios():
    rng = np.random.default_rng(3)
    t = np.arange(200) * 1e-3
    cases = [np.full(200, 0.5), np.full(200, 2.0), np.r_[np.full(199, 0.5), 1.5], np.r_[np.full(150, 3.0),
             np.full(50, 0.2)], np.r_[np.nan, np.full(199, 0.9)], np.r_[np.nan, 5.0, np.full(198, 1.0)],
             np.r_[np.inf, np.full(199, 0.9)]]
    for _ in range(50):  # violations that die out at a random time, with isolated late spikes and NaNs
        r = np.where(t < rng.uniform(0, 0.2), rng.uniform(0.5, 50, 200), rng.uniform(0, 1, 200))
        r[rng.integers(0, 200, rng.integers(0, 4))] = rng.uniform(1.01, 3)
        r[rng.integers(0, 200, rng.integers(0, 3))] = np.nan
        cases.append(r)
    for r in cases:
        got, want = bounds.holds_from(t, r), _holds_from_by_definition(t, r)
        assert (np.isnan(got) and np.isnan(want)) or got == want, (got, want)
    assert bounds.holds_from(t, cases[0]) == 0.0 and bounds.holds_from(t, cases[3]) == t[150]
    assert np.isnan(bounds.holds_from(t, cases[1])) and np.isnan(bounds.holds_from(t, cases[2]))
    assert bounds.holds_from(t, cases[4]) == 0.0 and bounds.holds_from(t, cases[6]) == t[1]


def _with_rho(result, rho):
    return dataclasses.replace(result, signals={**result.signals, "rho": rho})


def test_a_violation_only_before_metrics_from_is_reported(paper_result):
    """Bounds far too small for t < 0.05 s and huge after: the old check (after metrics_from only) saw nothing."""
    t, t_m = paper_result.t, paper_result.config.simulation.metrics_from
    cut = 0.05
    assert cut < t_m
    rho = np.where((t < cut)[:, None], 1e-12, 1e12) * np.ones_like(paper_result["rho"])
    b = bounds.check(_with_rho(paper_result, rho))
    first_after = t[np.argmax(t >= cut)]
    for name in ("rho1", "rho2", "rho3"):
        r = b[name]
        assert r["held_fraction_after_metrics_from"] == 1.0 and r["worst_ratio_after_metrics_from"] < 1e-9
        assert r["worst_ratio"] > 1e6 and r["worst_t"] < cut, name
        assert r["held_fraction"] < 1.0 - 0.9 * cut / t[-1], (name, r["held_fraction"])
        assert r["holds_from"] == first_after, (name, r["holds_from"])


def test_only_sample_0_is_left_out_and_only_for_the_differenced_terms(paper_result):
    """theta'^d and beta' are backward differences: undefined at sample 0, defined from sample 1 on."""
    N, t = len(paper_result.t), paper_result.t
    b = bounds.check(paper_result)
    assert not np.isnan(b["rho1"]["ratio"]).any()  # inf is defined: rho = 0 under a non-zero term
    for name in ("rho2", "rho3"):
        assert np.isnan(b[name]["ratio"][0]) and not np.isnan(b[name]["ratio"][1:]).any()
    a, dt = list(paper_result.config.alpha), paper_result.config.simulation.control_period
    np.testing.assert_allclose(b["rho2"]["term"][1], np.linalg.norm(
        paper_result["theta_d"][1, a] - paper_result["theta_d"][0, a]) / dt, rtol=1e-12)

    huge = np.full_like(paper_result["rho"], 1e12)
    at0, at1 = huge.copy(), huge.copy()
    at0[0], at1[1] = 1e-12, 1e-12
    b0, b1 = bounds.check(_with_rho(paper_result, at0)), bounds.check(_with_rho(paper_result, at1))
    assert b0["rho1"]["holds_from"] == t[1] and b0["rho1"]["held_fraction"] == 1 - 1 / N
    for name in ("rho2", "rho3"):  # a tiny bound at sample 0 can neither fail nor hold there
        assert b0[name]["holds_from"] == 0.0 and b0[name]["held_fraction"] == 1.0
        assert b1[name]["holds_from"] == t[2] and b1[name]["held_fraction"] == 1 - 1 / (N - 1)
        assert b1[name]["worst_t"] == t[1]


def test_a_sweep_row_keeps_the_after_metrics_from_columns_and_adds_the_whole_run_ones():
    from conftest import PAPER
    from runtime.analyses import draws, sweep

    row = draws.run_draw(str(PAPER), 0, np.zeros(16), "robust", check_bounds=True)
    assert row["status"] == "ok", row["detail"]
    assert set(draws.BOUND_COLUMNS) <= set(row)
    for name in ("rho1", "rho2", "rho3"):
        assert row[f"{name}_worst_whole_run"] >= row[f"{name}_worst"]
        assert row[f"{name}_held_whole_run"] <= 1.0 and row[f"{name}_held"] == 1.0
        assert 0.0 <= row[f"{name}_holds_from"] <= 3.0
    s = sweep.summarize([row], load_config(PAPER))["variants"]["robust"]["bounds"]
    assert s["rho3"]["worst_ratio_whole_run"] == row["rho3_worst_whole_run"]
    assert s["rho3"]["latest_holds_from"] == row["rho3_holds_from"]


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
    np.testing.assert_allclose(row, [0.5, 2.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-15)  # 2.2e-16 achieved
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


def test_eta1_of_a_model_with_its_own_link_inertials_is_their_difference():
    """With the plant's and the model's parameters equal, eta1 (20) is zero, unless the model's
    arm has its own link inertials: then it is D - D^ and g - g^ of the two arms."""
    from codegen.robots.urdf import Inertial, with_inertials
    from conftest import ROOT
    config = load_config(ROOT / "configs" / "ur5_table_hardware.toml")
    plain = config.structure
    heavier = dataclasses.replace(plain, model_arm=dataclasses.replace(
        plain.arm, urdf=with_inertials(plain.arm.urdf, (("link3", Inertial(mass=3.0)),))))
    p = np.array(config.plant)
    rng = np.random.default_rng(2)
    n = config.robot.n
    p_sim = np.concatenate([[1e-4, 20.0, 20.0], np.zeros(bounds.SymbolicModel.of(plain).simulation.size - 3)])
    for _ in range(5):
        q = rng.uniform(-1, 1, n)
        x = np.concatenate([q, np.zeros(n), q + 0.01 * rng.normal(size=n), np.zeros(n)])
        same = np.array(bounds._terms(plain)(x, p, p, p_sim)[0])
        off = np.array(bounds._terms(heavier)(x, p, p, p_sim)[0])
        np.testing.assert_allclose(same, 0.0, atol=1e-12)
        assert np.abs(off).max() > 1e-6

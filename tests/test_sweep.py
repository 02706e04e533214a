"""Robustness sweeps: the samplers, Dask against a serial run, resuming, and the summary."""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config, parse
from conftest import PAPER
from runtime import sweep


@pytest.mark.parametrize("sampler", sweep.SAMPLERS)
def test_draws_stay_in_the_box_and_are_reproducible(sampler):
    a = sweep.draw_factors(64, 16, 0.1, sampler, seed=3)
    b = sweep.draw_factors(64, 16, 0.1, sampler, seed=3)
    assert a.shape == (64, 16) and np.array_equal(a, b)
    assert np.all(np.abs(a) <= 0.1 + 1e-15)
    if sampler == "random-sign":
        assert np.allclose(np.abs(a), 0.1)
    if sampler == "lhs":  # one sample per stratum in every dimension
        strata = np.floor((a + 0.1) / 0.2 * 64).astype(int)
        assert all(len(set(strata[:, j])) == 64 for j in range(16))


def test_unknown_sampler_is_refused():
    with pytest.raises(ValueError, match="--sampler must be one of"):
        sweep.draw_factors(2, 2, 0.1, "sobol", 0)


def _rows(table):
    with open(table, newline="") as f:
        return sorted((r["draw"], r["variant"], r["status"], r["position_error_max"]) for r in csv.DictReader(f))


@pytest.fixture(scope="module")
def serial():
    """The reference: each draw simulated in this process, one after another."""
    factors = sweep.draw_factors(4, 16, 0.1, "uniform", 11)
    return [sweep.run_draw(str(PAPER), k, factors[k], "robust") for k in range(4)]


def test_dask_local_cluster_equals_a_serial_run(tmp_path, serial):
    table = sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, tmp_path, ["robust"], workers=2, progress=False)
    got = {int(r[0]): float(r[3]) for r in _rows(table)}
    assert got == {r["draw"]: r["position_error_max"] for r in serial}
    assert all(r["status"] == "ok" for r in serial)


def test_resume_completes_without_recomputing_or_duplicating(tmp_path, serial):
    out = tmp_path / "s"
    table = sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, progress=False)
    lines = table.read_text().splitlines()
    table.write_text("\n".join(lines[:3]) + "\n")  # as if killed after two draws
    with pytest.raises(ValueError, match="--resume"):
        sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, progress=False)
    sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, resume=True, progress=False)
    rows = _rows(table)
    assert len(rows) == 4 and len({r[0] for r in rows}) == 4
    assert {int(r[0]): float(r[3]) for r in rows} == {r["draw"]: r["position_error_max"] for r in serial}
    with pytest.raises(ValueError, match=r"holds a sweep with draws = 4, this one has draws = 5"):
        sweep.run_sweep(str(PAPER), 5, 0.1, "uniform", 11, out, ["robust"], workers=1, resume=True, progress=False)


def test_summary_counts_passes_and_failures(serial):
    rows = [dict(r) for r in serial] + [dict(serial[0], draw=9, status="JSigmaSingular", position_error_max=np.nan)]
    s = sweep.summarize(rows, load_config(PAPER))["variants"]["robust"]
    assert s["draws"] == 5 and s["completed"] == 4 and s["failed"] == {"JSigmaSingular": 1}
    # The paper's targets, written out: joint 1 within 5e-3 rad, constraint 1 within 3 % rms, |phi| <= 1e-8.
    passed = sum(r["position_error_max_q1"] <= 5e-3 and r["force_error_rms_relative_1"] <= 0.03
                 and r["constraint_residual_max"] <= 1e-8 for r in serial)
    assert s["pass_rate"] == passed / 5
    assert s["pass_rate_each"]["stop"] == 4 / 5


def test_a_crashing_draw_is_recorded_not_raised(monkeypatch):
    import sys
    simulate_module = sys.modules["runtime.simulate"]  # the package re-exports the function under this name

    def boom(*args, **kwargs):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(simulate_module, "simulate", boom)
    row = sweep.run_draw(str(PAPER), 0, np.zeros(16), "robust")
    assert row["status"] == "crashed" and "kaboom" in row["detail"]


def test_suggest_bounds_fits_by_fixed_point_and_verifies_on_fresh_draws(tmp_path):
    s = sweep.suggest_bounds(str(PAPER), 2, 0.2, 5, tmp_path, workers=2, progress=False, rounds=3)
    rho = np.array(s["rho"])
    assert rho.shape == (3, 5) and np.all(rho[:, 0] > 0) and not np.any(rho[:, 1:])
    first = s["rounds"][0]["largest_terms"]
    assert all(b >= 1.2 * t - 1e-12 for b, t in zip(rho[:, 0], first))  # the margin over what was measured
    assert s["verify"]["draws"] == 2
    text = (tmp_path / "bounds.toml").read_text()
    assert "[control]" in text and f"rho1 = {rho[0, 0]:.6g}" in text
    assert (tmp_path / "verify" / "draws.csv").exists()
    assert len(list((tmp_path / "fit0" / "samples").glob("*.npz"))) == 2


def test_affine_suggestion_is_a_config_fragment_the_config_accepts(tmp_path):
    s = sweep.suggest_bounds(str(PAPER), 2, 0.2, 5, tmp_path, workers=2, progress=False, rounds=2, affine=True)
    fragment = (tmp_path / "bounds.toml").read_text()
    data = tomllib.loads(PAPER.read_text())
    data["control"].update(tomllib.loads(fragment)["control"])
    cfg = parse(data, PAPER)
    np.testing.assert_allclose(cfg.control.rho, np.array(s["rho"]), rtol=1e-5)


@pytest.mark.slow
def test_a_thousand_draws_meet_the_paper_targets(tmp_path):
    """Issue 7's campaign: >= 99 % of 1,000 random-sign +-10 % draws meet the pipeline targets."""
    table = sweep.run_sweep(str(PAPER), 1000, 0.1, "random-sign", 0, tmp_path, ["robust"], progress=False)
    s = sweep.summarize(sweep.read_table(table), load_config(PAPER))["variants"]["robust"]
    assert s["draws"] == 1000
    assert s["pass_rate"] >= 0.99, s


def test_rigid_variant_is_a_row_like_the_others():
    """`--compare rigid` on the paper arm: the same draw under the rigid baseline, recorded even when it diverges."""
    row = sweep.run_draw(str(PAPER), 0, np.zeros(16), "rigid")
    assert row["variant"] == "rigid" and row["draw"] == 0
    assert row["status"] in ("ok", "NonFiniteState")
    if row["status"] == "ok":
        assert row["position_error_max"] > 0.1
    with pytest.raises(ValueError, match="unknown variant 'pid'"):
        sweep.run_sweep(str(PAPER), 1, 0.1, "uniform", 0, Path("/nonexistent-never-created"), ["robust", "pid"])


def test_unmodelled_friction_changes_the_plant_only():
    from codegen.config import load_config
    config = load_config(PAPER)
    plant = sweep.plant_for(config, 0.3)
    names = config.robot.param_names
    for k, before, after in zip(names, config.plant, plant):
        assert after == (before + 0.3 if k in ("c5", "c6") else before)
    row = sweep.run_draw(str(PAPER), 0, np.zeros(16), "robust", unmodelled_friction=0.3)
    base = sweep.run_draw(str(PAPER), 0, np.zeros(16), "robust")
    assert row["status"] == base["status"] == "ok"
    assert row["position_error_max"] != base["position_error_max"]
    with pytest.raises(ValueError, match="--unmodelled-friction must be >= 0"):
        sweep.run_sweep(str(PAPER), 1, 0.1, "uniform", 0, Path("/nonexistent-never-created"), unmodelled_friction=-1.0)

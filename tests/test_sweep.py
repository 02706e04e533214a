"""Robustness sweeps: Dask against a serial run, resuming, refusals, and the summary."""

from __future__ import annotations

import csv
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from conftest import PAPER
from runtime.analyses import draws, sweep


def _rows(table):
    with open(table, newline="") as f:
        return sorted((r["draw"], r["variant"], r["status"], r["position_error_max"]) for r in csv.DictReader(f))


@pytest.fixture(scope="module")
def serial():
    """The reference: each draw simulated in this process, one after another."""
    factors = draws.draw_factors(4, 16, 0.1, "uniform", 11)
    return [draws.run_draw(str(PAPER), k, factors[k], "robust") for k in range(4)]


def test_dask_local_cluster_equals_a_serial_run(tmp_path, serial):
    table = sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, tmp_path, ["robust"], workers=2, progress=False)
    got = {int(r[0]): float(r[3]) for r in _rows(table)}
    assert got == {r["draw"]: r["position_error_max"] for r in serial}
    assert all(r["status"] == "ok" for r in serial)


def test_two_local_clusters_at_once_take_no_fixed_port():
    """Two sweeps on one machine: the second must not warn that Dask's port 8787 is taken."""
    import warnings

    from runtime.analyses.cluster import dask_client

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with dask_client(1) as a, dask_client(1) as b:
            assert a.submit(abs, -2).result() == b.submit(abs, -3).result() - 1
    assert not [w for w in caught if "already in use" in str(w.message)], [str(w.message) for w in caught]


def test_resume_completes_without_recomputing_or_duplicating(tmp_path, serial):
    out = tmp_path / "s"
    table = sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, progress=False)
    with sqlite3.connect(out / "draws.sqlite") as db:  # as if killed after two draws
        db.execute("DELETE FROM records WHERE id >= 2")
    db.close()
    with pytest.raises(ValueError, match="--resume"):
        sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, progress=False)
    sweep.run_sweep(str(PAPER), 4, 0.1, "uniform", 11, out, ["robust"], workers=1, resume=True, progress=False)
    rows = _rows(table)
    assert len(rows) == 4 and len({r[0] for r in rows}) == 4
    assert {int(r[0]): float(r[3]) for r in rows} == {r["draw"]: r["position_error_max"] for r in serial}
    with pytest.raises(ValueError, match=r"holds another campaign: settings.draws was 4, is 5"):
        sweep.run_sweep(str(PAPER), 5, 0.1, "uniform", 11, out, ["robust"], workers=1, resume=True, progress=False)


def test_unknown_variants_and_negative_friction_are_refused_before_any_work():
    nowhere = Path("/nonexistent-never-created")
    with pytest.raises(ValueError, match="unknown variant 'pid'"):
        sweep.run_sweep(str(PAPER), 1, 0.1, "uniform", 0, nowhere, ["robust", "pid"])
    with pytest.raises(ValueError, match="--unmodelled-friction must be >= 0"):
        sweep.run_sweep(str(PAPER), 1, 0.1, "uniform", 0, nowhere, unmodelled_friction=-1.0)
    assert not nowhere.exists()


def test_summary_counts_passes_and_failures(serial):
    rows = [dict(r) for r in serial] + [dict(serial[0], draw=9, status="JSigmaSingular", position_error_max=np.nan)]
    s = sweep.summarize(rows, load_config(PAPER))["variants"]["robust"]
    assert s["draws"] == 5 and s["completed"] == 4 and s["failed"] == {"JSigmaSingular": 1}
    # The paper's targets, written out: joint 1 within 5e-3 rad, constraint 1 within 3 % rms, |phi| <= 1e-8.
    passed = sum(r["position_error_max_q1"] <= 5e-3 and r["force_error_rms_relative_1"] <= 0.03
                 and r["constraint_residual_max"] <= 1e-8 for r in serial)
    assert s["pass_rate"] == passed / 5
    assert s["pass_rate_each"]["stop"] == 4 / 5


def test_a_finished_draw_with_a_metric_that_is_not_a_number_is_a_failure_not_the_worst_error(serial):
    """It measured nothing: "worst nan rad" beside "failures none" would say the opposite."""
    rows = [dict(r) for r in serial] + [dict(serial[0], draw=9, position_error_max=np.nan,
                                              position_error_max_q1=np.nan)]
    s = sweep.summarize(rows, load_config(PAPER))["variants"]["robust"]
    assert s["draws"] == 5 and s["completed"] == 4 and s["failed"] == {"nonfinite metric": 1}
    assert s["worst_position_error_max"] == max(r["position_error_max"] for r in serial)
    assert s["pass_rate_each"]["position_error_max_q1"] <= 4 / 5


@pytest.mark.slow
def test_a_thousand_draws_meet_the_paper_targets(tmp_path):
    """The paper campaign: >= 99 % of 1,000 random-sign +-10 % draws meet the pipeline targets."""
    table = sweep.run_sweep(str(PAPER), 1000, 0.1, "random-sign", 0, tmp_path, ["robust"], progress=False)
    s = sweep.summarize(sweep.read_table(table), load_config(PAPER))["variants"]["robust"]
    assert s["draws"] == 1000
    assert s["pass_rate"] >= 0.99, s

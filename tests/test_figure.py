"""The figures' decimation: what a screen shows of 100,000 samples, spikes included."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.figure import envelope


def _bins(n: int, columns: int) -> list[slice]:
    width = -(-n // columns)
    return [slice(k, min(k + width, n)) for k in range(0, n, width)]


@pytest.mark.parametrize("n", [100_001, 4_321, 1_201])
def test_each_column_keeps_its_extremes_and_a_one_sample_spike_survives(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-4
    y = np.sin(40 * t) + 1e-3 * rng.standard_normal(n)
    spike = int(rng.integers(1, n - 1))
    y[spike] = 50.0
    te, ye = envelope(t, y, columns=600)
    assert len(te) <= 2 * 600 + 2 and np.all(np.diff(te) > 0)
    assert te[0] == t[0] and te[-1] == t[-1]
    assert spike in np.searchsorted(t, te) and ye.max() == 50.0
    kept = set(np.searchsorted(t, te).tolist())
    for s in _bins(n, 600):  # an independent loop over the same columns
        inside = [k for k in kept if s.start <= k < s.stop]
        assert min(y[inside]) == y[s].min() and max(y[inside]) == y[s].max()
    assert np.array_equal(ye, y[np.searchsorted(t, te)])  # the samples themselves, not resampled


def test_several_curves_keep_what_any_of_them_needs_and_short_signals_stay_whole():
    t = np.arange(10_000) * 1e-3
    y = np.column_stack([np.zeros_like(t), np.zeros_like(t)])
    y[1234, 0], y[8765, 1] = 1.0, -1.0
    te, ye = envelope(t, y, columns=100)
    assert ye.shape[1] == 2 and ye[:, 0].max() == 1.0 and ye[:, 1].min() == -1.0
    short = np.arange(1200.0)
    assert envelope(short, short, columns=600)[0] is short


def test_an_arms_tcp_path_lies_on_its_table_and_its_figure_is_drawn(tmp_path):
    """The path's height is the table's less phi (n = -z: phi = 0.25 - z), its x, y the generated
    C's tool pose, and plot_run draws the arm's figure from the run."""
    import dataclasses

    from codegen.config import load_config
    from conftest import ROOT
    from runtime.figure import plot_run, tcp_path
    from runtime.library import load
    from runtime.loop import simulate

    config = load_config(ROOT / "configs" / "ur5_table.toml")
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.2,
                                                                        metrics_from=0.1))
    lib = load(config.structure, say=lambda msg: None)
    result = simulate(config, lib)
    t, xyz = tcp_path(result, points=40)
    rows = np.searchsorted(result.t, t)
    assert 40 <= len(t) <= 42 and rows[-1] == len(result.t) - 1 and np.all(result.t[rows] == t)
    np.testing.assert_allclose(xyz[2], 0.25 - result["phi"][rows, 0], rtol=0, atol=1e-12)
    p = result.resolved.p_plant
    for k, row in enumerate(rows[::10]):
        q = result["q"][row]
        pose = lib.rigid_body(q, np.zeros(6), p)[2].reshape(4, 4, order="F")
        np.testing.assert_allclose(xyz[:, 10 * k], pose[:3, 3], rtol=0, atol=1e-12)
    plot_run(result, tmp_path / "arm.png")
    assert (tmp_path / "arm.png").stat().st_size > 10_000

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

"""One draw: the samplers, the mismatched plant and model, and a row for every outcome."""

from __future__ import annotations

import numpy as np
import pytest

from codegen.config import load_config
from conftest import PAPER
from runtime.analyses import draws


@pytest.mark.parametrize("sampler", draws.SAMPLERS)
def test_draws_stay_in_the_box_and_are_reproducible(sampler):
    a = draws.draw_factors(64, 16, 0.1, sampler, seed=3)
    b = draws.draw_factors(64, 16, 0.1, sampler, seed=3)
    assert a.shape == (64, 16) and np.array_equal(a, b)
    assert np.all(np.abs(a) <= 0.1 + 1e-15)
    if sampler == "random-sign":
        assert np.allclose(np.abs(a), 0.1)
    if sampler == "lhs":  # one sample per stratum in every dimension
        strata = np.floor((a + 0.1) / 0.2 * 64).astype(int)
        assert all(len(set(strata[:, j])) == 64 for j in range(16))


def test_unknown_sampler_is_refused():
    with pytest.raises(ValueError, match="--sampler must be one of"):
        draws.draw_factors(2, 2, 0.1, "sobol", 0)


def test_a_crashing_draw_is_recorded_not_raised(monkeypatch):
    import sys
    simulate_module = sys.modules["runtime.loop"]

    def boom(*args, **kwargs):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(simulate_module, "simulate", boom)
    row = draws.run_draw(str(PAPER), 0, np.zeros(16), "robust")
    assert row["status"] == "crashed" and "kaboom" in row["detail"]


def test_rigid_variant_is_a_row_like_the_others():
    """`--compare rigid` on the paper arm: the same draw under the rigid baseline, recorded even when it diverges."""
    row = draws.run_draw(str(PAPER), 0, np.zeros(16), "rigid")
    assert row["variant"] == "rigid" and row["draw"] == 0
    assert row["status"] in ("ok", "NonFiniteState")
    if row["status"] == "ok":
        assert row["position_error_max"] > 0.1


def test_unmodelled_friction_changes_the_plant_only():
    config = load_config(PAPER)
    plant = draws.p_plant_for(config, 0.3)
    names = config.robot.param_names
    for k, before, after in zip(names, config.plant, plant):
        assert after == (before + 0.3 if k in ("c5", "c6") else before)
    row = draws.run_draw(str(PAPER), 0, np.zeros(16), "robust", unmodelled_friction=0.3)
    base = draws.run_draw(str(PAPER), 0, np.zeros(16), "robust")
    assert row["status"] == base["status"] == "ok"
    assert row["position_error_max"] != base["position_error_max"]

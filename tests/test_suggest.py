"""suggest-bounds: the fixed-point fit, its margin, its fresh-draw check and its TOML fragment."""

from __future__ import annotations

import tomllib

import numpy as np

from codegen.config import parse
from conftest import PAPER
from runtime.analyses import suggest


def test_suggest_bounds_fits_by_fixed_point_and_verifies_on_fresh_draws(tmp_path):
    s = suggest.suggest_bounds(str(PAPER), 2, 0.2, 5, tmp_path, workers=2, progress=False, rounds=3)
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
    s = suggest.suggest_bounds(str(PAPER), 2, 0.2, 5, tmp_path, workers=2, progress=False, rounds=2, affine=True)
    fragment = (tmp_path / "bounds.toml").read_text()
    data = tomllib.loads(PAPER.read_text())
    data["control"].update(tomllib.loads(fragment)["control"])
    cfg = parse(data, PAPER)
    np.testing.assert_allclose(cfg.control.rho, np.array(s["rho"]), rtol=1e-5)


def test_suggest_bounds_on_an_explicit_model_fits_on_plants_from_its_box(tmp_path):
    from codegen.config import load_config
    from runtime.modelfile import model_document
    config = load_config(PAPER)
    (tmp_path / "identified.toml").write_text(model_document(config, config.plant, {"t1": (0.4, 0.6)}))
    path = tmp_path / "task.toml"
    path.write_text('model = "identified.toml"\n' + PAPER.read_text().replace("[model]\nmismatch = 0.10\nseed = 1\n", ""))
    s = suggest.suggest_bounds(str(path), 2, 0.2, 5, tmp_path / "out", workers=2, progress=False, rounds=1)
    assert s["verify"]["draws"] == 2 and np.array(s["rho"]).shape == (3, 5)
    header = (tmp_path / "out" / "fit0" / "draws.csv").read_text().splitlines()[0].split(",")
    assert [c for c in header if c.startswith("d_")] == ["d_t1"]

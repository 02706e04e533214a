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
    import runtime.loop as simulate_module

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


CONTACT_TASK = PAPER.parent / "paper_fig4_contact.toml"


def _contact_task_with(tmp_path, lines: str):
    """The contact task with its wall's ranges replaced by ``lines`` (written after its mu)."""
    text = "".join(ln for ln in CONTACT_TASK.read_text().splitlines(keepends=True)
                   if not ln.startswith(("mu_range", "stiffness_range")))
    path = tmp_path / "ranges.toml"
    path.write_text(text.replace("mu = 0.3\n", "mu = 0.3\n" + lines, 1))
    return path


def _with_ranges(tmp_path, **ranges):
    return load_config(_contact_task_with(tmp_path, "".join(f"{k} = {list(v)}\n" for k, v in ranges.items())))


def test_a_draw_takes_mu_and_the_stiffness_from_their_ranges(tmp_path):
    """Factors at -box, 0 and +box give a range's ends and middle: mu linearly, the stiffness in
    log (1e4 ... 1e6: the middle is 1e5); the damping keeps its ratio to critical (sqrt(k)) and
    mu_static follows mu. The factor columns after the model's are the contact's."""
    config = _with_ranges(tmp_path, mu_range=(0.0, 0.6), stiffness_range=(1e4, 1e6))
    n = len(config.robot.uncertain)
    assert draws.n_factors(config) == n + 2
    assert draws.columns(config)[-3:] == ["mu_1", "stiffness_1", "detail"]
    base = config.contact[0]
    for f, mu, k in ((-0.1, 0.0, 1e4), (0.0, 0.3, 1e5), (0.1, 0.6, 1e6)):
        drawn, values = draws.drawn_contact(config, np.array([f, f]), 0.1)
        c = drawn.contact[0]
        assert c.mu == pytest.approx(mu, abs=1e-12) and c.mu_static == pytest.approx(mu, abs=1e-12)
        assert c.stiffness == pytest.approx(k, rel=1e-12)
        assert c.damping == pytest.approx(base.damping * np.sqrt(k / base.stiffness), rel=1e-12)
        assert values == {"mu_1": c.mu, "stiffness_1": c.stiffness}
        assert drawn.structure == config.structure  # the same library serves every draw


def test_a_draw_runs_on_its_drawn_wall_and_says_which(tmp_path):
    config = _with_ranges(tmp_path, mu_range=(0.0, 0.6))
    from runtime.library import load
    lib = load(config.structure, say=lambda msg: None)
    factors = np.zeros(draws.n_factors(config))
    factors[-1] = -0.1  # mu = 0: a frictionless wall
    row = draws.draw_row(config, lib, 0, factors)
    assert row["mu_1"] == 0.0 and row["status"] == "ok"
    assert row["friction_max"] == 0.0  # the run's own wall, not the config's mu = 0.3


@pytest.mark.parametrize("key, value, message", [
    ("mu_range", [0.4, 0.6], r"\[plant.wall.mu_range\] must be \[lowest, highest\] around the value 0.3"),
    ("mu_range", 0.5, r"\[plant.wall.mu_range\] must be a list of 2"),
    ("stiffness_range", [0.0, 1e6], r"\[plant.wall.stiffness_range\] must be > 0"),
])
def test_bad_contact_ranges_are_refused(tmp_path, key, value, message):
    from codegen.config import ConfigError
    import json
    with pytest.raises(ConfigError, match=message):
        load_config(_contact_task_with(tmp_path, f"{key} = {json.dumps(value)}\n"))


def test_a_campaign_spreads_the_contact_over_its_range_and_keeps_the_model_draws(tmp_path):
    """random-sign for the model (its corners), uniform over each contact range; the model's
    factors are those of the same config without ranges."""
    config = _with_ranges(tmp_path, mu_range=(0.0, 0.6))
    plain = _with_ranges(tmp_path)
    assert not draws.contact_ranges(plain)
    f = draws.campaign_factors(config, 200, 0.1, "random-sign", 5)
    n = len(config.robot.uncertain)
    assert np.array_equal(f[:, :n], draws.campaign_factors(plain, 200, 0.1, "random-sign", 5))
    assert np.allclose(np.abs(f[:, :n]), 0.1)
    contact = f[:, n]
    assert np.all(np.abs(contact) <= 0.1) and len(np.unique(contact)) == 200 and np.std(contact) > 0.05


def _identified(tmp_path, box: str):
    """The paper task with its model given explicitly (the plant's values) and ``box``."""
    text = PAPER.read_text().replace("[model]\nmismatch = 0.10\nseed = 1\n", "")
    from runtime.modelfile import model_document
    (tmp_path / "identified.toml").write_text(model_document(load_config(PAPER), load_config(PAPER).plant) + box)
    path = tmp_path / "identified_task.toml"
    path.write_text('model = "identified.toml"\n' + text)
    return load_config(path)


def test_an_explicit_model_draws_the_plant_across_its_box_and_keeps_the_model(tmp_path):
    config = _identified(tmp_path, 'box = { k1 = [9.0, 12.0], t2 = "10 %" }\n')
    names = config.robot.param_names
    assert draws.drawn_parameters(config) == ("k1", "t2") and draws.n_factors(config) == 2
    assert draws.campaign_box(config, None) == 1.0
    for f, (k1, t2) in (((-1.0, -1.0), (9.0, 0.45)), ((1.0, 1.0), (12.0, 0.55)), ((0.0, 0.0), (10.5, 0.5))):
        plant = dict(zip(names, draws.drawn_plant(config, np.array(f)).plant))
        assert (plant["k1"], plant["t2"]) == pytest.approx((k1, t2), rel=1e-15)
        assert all(plant[k] == v for k, v in zip(names, config.plant) if k not in ("k1", "t2"))
        assert np.array_equal(draws.p_model_for(config, np.array(f)), np.array(config.model))
    assert draws.columns(config)[-3:] == ["d_k1", "d_t2", "detail"]


def test_a_draw_of_an_explicit_model_runs_on_its_drawn_plant(tmp_path):
    """The row of factor +1 is the run of a config whose plant is the box's top end."""
    from runtime.library import load
    from runtime.loop import simulate
    config = _identified(tmp_path, "box = { k1 = [9.0, 12.0] }\n")
    lib = load(config.structure, say=lambda msg: None)
    row = draws.draw_row(config, lib, 0, np.array([1.0]), box=1.0)
    top = draws.drawn_plant(config, np.array([1.0]))
    assert dict(zip(top.robot.param_names, top.plant))["k1"] == 12.0
    direct = simulate(top, lib, sensor_seed=draws.sensor_seed_for(config, 0))
    assert row["status"] == "ok" and row["d_k1"] == 1.0
    assert row["position_error_max"] == direct.metrics["position_error_max"]
    nominal = draws.draw_row(config, lib, 0, np.array([-1.0 / 3.0]), box=1.0)  # k1 = 10: the model's own
    assert nominal["position_error_max"] != row["position_error_max"]


def test_a_campaign_on_an_explicit_model_takes_its_box_only(tmp_path):
    from runtime.errors import InputError
    config = _identified(tmp_path, 'box = "10 %"\n')
    with pytest.raises(InputError, match=r"--box: identified_task.toml's \[model\] gives its values and their box"):
        draws.campaign_box(config, 0.2)
    unboxed = _identified(tmp_path, "")
    with pytest.raises(InputError, match=r"\[model\] gives no box, and a campaign draws the plant from it"):
        draws.campaign_box(unboxed, None)
    plain = load_config(PAPER)
    assert draws.campaign_box(plain, None) == draws.DEFAULT_BOX and draws.campaign_box(plain, 0.3) == 0.3

"""The regression form of (1)-(2): linear in its unknowns, equal to the paper's equations, and
its base parameters."""

from __future__ import annotations

import numpy as np
import pytest

import paper_numpy as pn
from codegen.config import load_config
from codegen.identification import base_parameters, regressor
from conftest import PAPER, ROOT


def _residual_paper(q, dq, ddq, theta, dtheta, ddtheta, lam, tau, p):
    """(1) and (2) in NumPy, from the paper's M, h, J, K, T, F (tests/paper_numpy.py)."""
    M, h = pn.M_h(q, dq, p)
    K, T, F = pn.KTF(p)
    link = M @ ddq + h + K * (q - theta) + pn.J(q, p) @ lam
    motor = T * ddtheta + F * dtheta + K * (theta - q) - tau
    return np.concatenate([link, motor])


def test_the_paper_arms_regressor_is_its_equations_and_linear_in_the_unknowns():
    """Y pi - b is the paper's residual at the true pi, with Y taken at a pi0 far from it."""
    config = load_config(PAPER)
    reg = regressor(config.robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        p = np.array(config.plant) * rng.uniform(0.7, 1.3, len(config.plant))
        p0 = np.array(config.plant) * rng.uniform(0.7, 1.3, len(config.plant))
        pi, pk = reg.split(p)
        pi0 = reg.split(p0)[0]
        sample = [rng.normal(size=2) for _ in range(6)] + [rng.normal(size=1), rng.normal(size=2)]
        Y, b = (np.array(v) for v in reg.function(*sample, pi0, pk))
        np.testing.assert_allclose(Y @ pi - b.ravel(), _residual_paper(*sample, p), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["paper_fig4.toml", "three_link_wall.toml", "ur5_table.toml"])
def test_split_and_join_are_inverse(name):
    config = load_config(ROOT / "configs" / name)
    reg = regressor(config.robot)
    p = np.array(config.plant) * np.random.default_rng(1).uniform(0.8, 1.2, len(config.plant))
    np.testing.assert_allclose(reg.join(*reg.split(p)), p, rtol=1e-14)
    assert set(reg.known) == {k for k in config.robot.param_names
                              if k in ("g", "a") or k.startswith(("l", "s")) and not k.startswith("lc")}


def test_the_paper_arms_base_parameters_are_its_four_link_combinations_and_every_joint_parameter():
    """A planar 2R arm under gravity has four link base parameters (Gautier 1990): I1 + l1^2 m2,
    m1 lc1 + l1 m2, m2 lc2 and I2; m1 alone enters nothing. K, T, F and c are each their own."""
    config = load_config(PAPER)
    reg = regressor(config.robot)
    rng = np.random.default_rng(2)
    pi0, pk = reg.split(np.array(config.plant))
    Y = np.vstack([np.array(reg.function(*[rng.normal(size=2) for _ in range(6)], np.zeros(1), rng.normal(size=2),
                                         pi0, pk)[0]) for _ in range(50)])
    independent, P = base_parameters(Y, np.abs(pi0))
    assert len(independent) == 12
    names = reg.names
    joint = {k for k in names if k[0] in "ktfc"}
    assert joint <= {names[j] for j in independent}
    rows = [dict(zip(names, row)) for row in P]
    l1 = dict(zip(config.robot.param_names, config.plant))["l1"]
    link = [r for r in rows if not any(abs(r[k]) > 0 for k in joint)]
    assert len(link) == 4 and all(r["m1"] == 0 for r in link)
    # Each combination's null space: beta is unchanged by moving m2 with I1 -= l1^2 dm2 and mlc1 -= l1 dm2.
    move = np.zeros(len(names))
    move[names.index("m2")], move[names.index("I1")], move[names.index("mlc1")] = 1.0, -l1**2, -l1
    np.testing.assert_allclose(P @ move, 0, atol=1e-12)
    np.testing.assert_allclose(Y @ move, 0, atol=1e-10)  # the regressor does not see it either


def test_base_parameters_find_a_planted_dependence():
    """Column 2 = 3 col 0 - col 1: beta_0 = pi_0 + 3 pi_2 and beta_1 = pi_1 - pi_2 (or a pivot's equivalent)."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(40, 3))
    Y = np.column_stack([A[:, 0], A[:, 1], 3 * A[:, 0] - A[:, 1], A[:, 2]])
    independent, P = base_parameters(Y, np.array([1.0, 2.0, 0.5, 1.0]))
    assert len(independent) == 3
    pi = rng.normal(size=4)
    np.testing.assert_allclose(Y[:, independent] @ (P @ pi), Y @ pi, rtol=1e-12)

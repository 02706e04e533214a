"""Consistent initial conditions on the true constraint."""

from __future__ import annotations

import numpy as np
import pytest

import paper_numpy as ref
from runtime.initial import InitialStateError, consistent_initial_state


def _start(lib, config, q_alpha=0.4, guess=1.8):
    return consistent_initial_state(lib, np.array(config.plant), q_alpha=np.array([q_alpha]),
                                    dq_alpha=np.array([0.1]), q_sigma_guess=np.array([guess]),
                                    lambda0=np.array([5.0]))


@pytest.mark.parametrize("q_alpha", [0.3, 0.4, 0.5])
def test_start_is_on_the_constraint_and_tangent(lib, config, q_alpha):
    x = _start(lib, config, q_alpha)
    p = np.array(config.plant)
    q, dq, th, dth = x[:2], x[2:4], x[4:6], x[6:]
    assert abs(ref.phi(q, p)[0]) <= 1e-15  # 2.2e-16 achieved
    assert abs((ref.J(q, p).T @ dq)[0]) <= 1e-15  # 2e-17
    assert q[0] == q_alpha
    # theta balances (1) with q'' = 0 at lambda = 5: K (q - theta) = -(h + J lambda).
    M, h = ref.M_h(q, dq, p)
    K, _, _ = ref.KTF(p)
    np.testing.assert_allclose(K * (q - th), -(h + ref.J(q, p).ravel() * 5.0), rtol=0, atol=1e-14)  # 1.3e-15
    np.testing.assert_array_equal(dth, dq)


def test_guess_chooses_the_branch(lib, config):
    elbow = _start(lib, config, guess=1.8)
    other = _start(lib, config, guess=0.5)
    assert elbow[0] + elbow[1] > np.pi / 2 > other[0] + other[1]


def test_wall_out_of_reach_is_reported(lib, config):
    with pytest.raises(InitialStateError, match="out of reach"):
        _start(lib, config, q_alpha=-0.5)


def _arc_start():
    """The four-link arc task's start, its library and its plant: the tip P on the circle."""
    from pathlib import Path

    from codegen.config import load_config
    from runtime.library import load
    from runtime.loop import run_start

    config = load_config(Path(__file__).resolve().parent.parent / "configs" / "four_link_arc.toml")
    lib = load(config.structure)
    p = np.array(config.plant)
    _, reference, x0 = run_start(config, lib, p)
    return config, lib, p, reference, x0


@pytest.mark.parametrize("radius", [0.1, 1.0, 1e2, 1e3, 1e4, 1e5, 1e6])
def test_a_start_on_a_surface_of_any_size_is_found(radius):
    """A circle of the given radius through the same tip point: its phi rounds to about radius x eps,
    above any fixed tolerance for a large one, and the start must still be found (not "out of reach")."""
    config, lib, p, reference, x0 = _arc_start()
    names = list(lib.manifest.param_names)
    angles = np.cumsum(x0[:4])
    lengths = p[[names.index(f"l{i}") for i in range(1, 5)]]
    tip = np.array([lengths @ np.sin(angles), lengths @ np.cos(angles)])  # the chain's x, z (codegen.robots.planar)
    centre = p[[names.index("s1_cx"), names.index("s1_cz")]]
    r = p[names.index("s1_r")]
    assert abs(np.linalg.norm(tip - centre) - r) < 1e-12  # the tip is on the shipped circle
    lay = lib.manifest.layouts["reference"]
    row = {k: reference[0, lay[k].offset:lay[k].stop] for k in ("qd", "dqd", "lambda_d")}
    worst = 0.0
    for turn in np.linspace(-0.4, 0.4, 5):  # centres about the shipped one's direction from the tip
        a = np.arctan2(*(centre - tip)[::-1]) + turn
        moved = p.copy()
        moved[[names.index("s1_cx"), names.index("s1_cz")]] = tip + radius * np.array([np.cos(a), np.sin(a)])
        moved[names.index("s1_r")] = radius
        x = consistent_initial_state(lib, moved, row["qd"], row["dqd"], np.array(config.q_sigma_guess),
                                     row["lambda_d"])
        phi, J = lib.phi_J(x[:4], moved)
        worst = max(worst, abs(phi[0]) / (1.0 + radius))
        assert abs((J.T @ x[4:8])[0]) <= 1e-9
    assert worst <= 1e3 * np.finfo(float).eps  # on the surface to its own rounding

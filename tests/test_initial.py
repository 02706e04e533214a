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

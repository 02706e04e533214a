"""Numbers resolved from a config: P1 of (21) and the packed vectors."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.resolve import A1, P1, pack


@pytest.mark.parametrize("K1,K2", [([8.0], [16.0]), ([3.0, 40.0], [1.0, 7.0])])
def test_P1_solves_the_lyapunov_equation(K1, K2):
    na = len(K1)
    rng = np.random.default_rng(1)
    B = rng.normal(size=(2 * na, 2 * na))
    Q1 = B @ B.T + np.eye(2 * na)
    P = P1(np.array(K1), np.array(K2), Q1)
    A = A1(np.array(K1), np.array(K2))
    assert np.max(np.abs(A.T @ P + P @ A + Q1)) <= 1e-12 * max(1, np.max(np.abs(Q1)))
    assert np.allclose(P, P.T, atol=0)
    assert np.linalg.eigvalsh(P).min() > 0


def test_pack_is_column_major_and_rejects_missing_blocks(model):
    layout = model.control
    blocks = {b.name: np.arange(b.size, dtype=float).reshape(b.shape, order="F") for b in layout.blocks}
    blocks["P1"] = np.array([[1.0, 2.0], [3.0, 4.0]])
    v = pack(layout, **blocks)
    b = layout["P1"]
    assert v[b.offset:b.stop].tolist() == [1.0, 3.0, 2.0, 4.0]
    del blocks["K5"]
    with pytest.raises(ValueError, match="K5"):
        pack(layout, **blocks)


def test_P1_equals_the_hand_solved_value_for_the_paper_gains():
    """K1 = 8, K2 = 16, Q1 = I, with A1 built here from e1'' = -K1 e1 - K2 e1' (not runtime.resolve.A1).

    A1^T P + P A1 = -I by hand: 16 p12 = 1, p11 - 8 p22 - 16 p12 = 0, 2 p12 - 32 p22 = -1,
    so p12 = 1/16, p22 = 9/256 and p11 = 1 + 9/32.
    """
    A = np.array([[0.0, 1.0], [-8.0, -16.0]])
    P = P1(np.array([8.0]), np.array([16.0]), np.eye(2))
    np.testing.assert_allclose(P, [[1.28125, 0.0625], [0.0625, 0.03515625]], rtol=0, atol=1e-14)  # 2e-15 achieved
    np.testing.assert_allclose(A.T @ P + P @ A, -np.eye(2), rtol=0, atol=1e-14)  # 2.2e-15

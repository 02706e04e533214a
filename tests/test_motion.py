"""The desired motion on the contact surface, against closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import paper_numpy as ref
import pytest

from codegen.config import Sinusoid
from codegen.motion import (
    SurfaceError,
    constraint_function,
    desired_motion,
    on_constraint,
)
from codegen.robots import FAMILIES

ARM = FAMILIES["paper_two_link"].build(0, ())
Q2 = Sinusoid(joint=1, offset=1.7, amplitude=0.1, omega=1.3, phase=0.2)


def _drive_q2(t):
    return tuple(np.atleast_2d(v) for v in Q2.evaluate(t))


def _closed_form_q1(q2, p):
    """l1 sin q1 + l2 sin(q1 + q2) = a solved for q1 (the branch near 0.3 rad)."""
    s = ref.unpack(p)
    A, B = s["l1"] + s["l2"] * np.cos(q2), s["l2"] * np.sin(q2)
    return np.arcsin(s["a"] / np.hypot(A, B)) - np.arctan2(B, A)


def test_driven_joint_matches_the_closed_form_and_the_hand_jacobians(config):
    """Driving q2 on the paper arm: q1 from trigonometry, q1' and q1'' from (10) with paper_numpy's J."""
    p = np.array(config.plant)
    t = np.linspace(0.0, 5.0, 2001)
    q, dq, ddq = desired_motion(ARM, p, (1,), _drive_q2, [0.3], t)
    q2, dq2, ddq2 = Q2.evaluate(t)
    np.testing.assert_array_equal(q[:, 1], q2)
    np.testing.assert_allclose(q[:, 0], _closed_form_q1(q2, p), rtol=0, atol=1e-14)  # 1e-15 achieved
    for k in range(0, len(t), 97):
        J = ref.J(q[k], p).ravel()
        assert dq[k, 0] == pytest.approx(-J[1] * dq2[k] / J[0], abs=1e-15)  # 8e-17 achieved
        jdot = ref.Jdot_t_dq(q[k], dq[k], p)[0]
        assert ddq[k, 0] == pytest.approx(-(J[1] * ddq2[k] + jdot) / J[0], abs=3e-15)  # 3.3e-16


def test_motion_is_consistent_under_finite_differences(config):
    p = np.array(config.plant)
    h = 1e-4
    t = np.arange(0.0, 2.0, h)
    q, dq, ddq = desired_motion(ARM, p, (1,), _drive_q2, [0.3], t)
    inner = slice(2, -2)
    # Central differences at h = 1e-4 leave h^2 q'''/6: 9.5e-10 and 4.3e-9 achieved.
    assert np.max(np.abs(np.gradient(q[:, 0], h)[inner] - dq[inner, 0])) <= 5e-9
    assert np.max(np.abs(np.gradient(dq[:, 0], h)[inner] - ddq[inner, 0])) <= 2e-8
    assert max(abs(ref.phi(qk, p)[0]) for qk in q[::500]) <= 2e-15  # 2.2e-16 achieved


def test_unreachable_motion_names_the_time(config):
    p = np.array(config.plant)
    far = Sinusoid(joint=1, offset=1.7, amplitude=0.5, omega=1.0, phase=0.0)  # q2 = 2.2: R < a
    with pytest.raises(SurfaceError, match=r"leaves the contact surface .*t="):
        desired_motion(ARM, p, (1,), lambda t: tuple(np.atleast_2d(v) for v in far.evaluate(t)),
                       [0.3], np.linspace(0.0, 5.0, 101))


def test_newton_refuses_a_singular_jacobian(config):
    """At q1 + q2 = pi/2 the wall's normal is along q2's motion: J_sigma = 0 (Assumption 2)."""
    p = np.array(config.plant)
    q = np.array([0.3, np.pi / 2 - 0.3])  # phi = sin 0.3 + 1 - 1.2 != 0, so Newton must step
    with pytest.raises(SurfaceError, match="Assumption 2"):
        on_constraint(constraint_function(ARM), p, q, [1], tol=1e-14)


def test_the_compiled_constraint_gives_the_vms_motion(config, lib):
    """The CLI's reach check takes phi and J from the library instead of the VM (4x faster): the same
    motion, and the same refusal where it leaves the surface."""
    p = np.array(config.plant)
    t = np.linspace(0.0, 5.0, 501)
    vm = desired_motion(ARM, p, (1,), _drive_q2, [0.3], t)
    c = desired_motion(ARM, p, (1,), _drive_q2, [0.3], t, constraint=lib.phi_J)
    for a, b in zip(vm, c):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14)
    far = Sinusoid(joint=1, offset=1.7, amplitude=0.5, omega=1.0, phase=0.0)  # q2 = 2.2: R < a
    with pytest.raises(SurfaceError, match=r"leaves the contact surface .*t="):
        desired_motion(ARM, p, (1,), lambda t: tuple(np.atleast_2d(v) for v in far.evaluate(t)), [0.3], t,
                       constraint=lib.phi_J)

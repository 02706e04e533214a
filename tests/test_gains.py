"""The gain design rule, checked on the loops it places: poles by NumPy, not by the rule's own formulas."""

from __future__ import annotations

import numpy as np
import pytest

from codegen import gains


def _sigma_loop_poles(T, F, K, gamma, pid: gains.ForcePID, tf: float) -> np.ndarray:
    """Closed-loop poles of C(s) gamma / (T s^2 + F s + K), C = kp + ki/s + kd s/(tf s + 1):
    the roots of s (tf s + 1)(T s^2 + F s + K) + gamma (kp s (tf s + 1) + ki (tf s + 1) + kd s^2)."""
    plant = np.polymul([tf, 1.0, 0.0], [T, F, K])
    controller = gamma * np.polyadd(np.polyadd(pid.kp * np.array([tf, 1.0, 0.0]), pid.ki * np.array([tf, 1.0])),
                                    [pid.kd, 0.0, 0.0])
    return np.roots(np.polyadd(plant, controller))


def test_the_rate_gains_at_10_khz_are_the_ur5_tasks_hand_set_ones():
    """configs/ur5_table.toml's K1 ... K4 and KI were set by hand before the rule was written down."""
    g = gains.rate_gains(1e-4)
    np.testing.assert_allclose(g, [400.0, 40.0, 300.0, 3000.0, 5.0], rtol=1e-12)
    assert g.omega1 == pytest.approx(20.0)
    # The velocity loop loses 0.3 rad to one sample at its crossover, at any rate.
    assert gains.rate_gains(1e-3).K4 * 1e-3 == pytest.approx(0.3)


@pytest.mark.parametrize("T, F, K, gamma", [
    (0.13, 2.0, 3.0e4, -300.0),   # the UR5's shoulder pressing: gamma < 0
    (0.11, 1.1, 1.1e4, 54.9),     # the UR10's: gamma > 0 at its pose
    (0.1, 1.0, 1.0e4, -49.0),
])
def test_the_force_pid_stabilises_the_sigma_loop_of_either_sign_and_the_copied_sign_does_not(T, F, K, gamma):
    pid = gains.force_pid(T, F, K, gamma, omega1=20.0)
    tf = 3e-4
    assert pid.kp == 0.0 and np.sign(pid.ki) == np.sign(gamma) and np.sign(pid.kd) in (0.0, np.sign(gamma))
    poles = _sigma_loop_poles(T, F, K, gamma, pid, tf)
    assert poles.real.max() < 0
    # The integral's pole is near -omega_f = -omega1 / 2 (the slowest).
    assert -poles.real.max() == pytest.approx(10.0, rel=0.1)
    # The spring mode is damped to about zeta = 0.15.
    spring = poles[np.argmax(np.abs(poles.imag))]
    assert -spring.real / abs(spring) == pytest.approx(0.15, abs=0.03)
    # The other sign, a PID copied from an arm whose gamma had it: positive feedback.
    copied = gains.ForcePID(-pid.kp, -pid.ki, -pid.kd)
    assert _sigma_loop_poles(T, F, K, gamma, copied, tf).real.max() > 0


def test_the_force_pid_adds_no_damping_where_the_motor_friction_gives_enough():
    assert gains.force_pid(T=0.01, F=50.0, K=100.0, gamma=10.0, omega1=20.0).kd == 0.0


def test_K5_makes_the_force_error_at_rest_one_percent_and_keeps_the_force_term_in_e6():
    deflection, lam = 2e-3, 20.0
    k5 = gains.K5(deflection, lam, K=3e4, J_sigma_inv=2.0)
    assert deflection / k5 == pytest.approx(0.01 * lam)      # the force error at rest: deflection / K5
    # A spring that barely deflects: K5 from the floor, where the force term is ten times e6's unit.
    k5 = gains.K5(1e-9, lam, K=3e4, J_sigma_inv=-2.0)
    assert abs(k5 * 3e4 * -2.0) == pytest.approx(10.0)


def test_K3_rises_where_the_feedforward_on_a_light_link_needs_it_and_stops_at_a_third_of_K4():
    K4 = 3000.0
    assert gains.K3(K4, D_inv_ii=1e5, mismatch=0.1) == (300.0, False)   # a heavy link: a decade below K4
    k3, capped = gains.K3(K4, D_inv_ii=7e6, mismatch=0.1)                # a wrist with a light tool
    assert not capped and k3 * K4 == pytest.approx(2 * 0.21 * 7e6)
    assert gains.K3(K4, D_inv_ii=7e6, mismatch=0.0) == (300.0, False)   # an exact model asks nothing
    assert gains.K3(K4, D_inv_ii=1e8, mismatch=0.1) == (1000.0, True)

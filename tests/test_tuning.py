"""The force PID design, checked with plain polynomial algebra and SciPy, not python-control."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from runtime.tuning import PIDGains, SigmaLoop, discretize_pids, dominant_pole_gains, tune_for_settling

LOOPS = [SigmaLoop(T=0.45, F=0.09, K=11.0, gamma=1044.5), SigmaLoop(T=0.55, F=0.11, K=9.0, gamma=-700.0)]


def closed_loop(loop: SigmaLoop, g: PIDGains):
    """Numerator and denominator of C G / (1 + C G), multiplied out with numpy."""
    c_num = np.polyadd(np.polymul([g.kp, g.ki], [g.tf, 1]), [g.kd, 0, 0])  # (kp s + ki)(tf s + 1) + kd s^2
    c_den = np.polymul([1, 0], [g.tf, 1])
    num = loop.gamma * c_num
    den = np.polyadd(np.polymul(c_den, [loop.T, loop.F, loop.K]), num)
    return num, den


def settling(num, den, tol=0.02):
    t = np.linspace(0, 10, 200001)
    _, y = signal.step((num, den), T=t)
    outside = np.nonzero(np.abs(y - y[-1]) > tol * abs(y[-1]))[0]
    return t[outside[-1] + 1]


@pytest.mark.parametrize("loop", LOOPS)
def test_poles_are_where_they_were_placed(loop):
    w, ratio = 2.0, 5.0
    g = dominant_pole_gains(loop, w, ratio, 0.01)
    _, den = closed_loop(loop, g)
    poles = np.sort_complex(np.roots(den))
    slow = np.sort(poles.real[np.abs(poles.real) < 50])
    # A double root: np.roots gets it to about sqrt(eps) (3e-8 relative achieved).
    np.testing.assert_allclose(slow, [-ratio * w, -ratio * w, -w], rtol=1e-7)


@pytest.mark.parametrize("loop", LOOPS)
def test_tuned_loop_settles_in_two_seconds(loop):
    g = tune_for_settling(loop, 2.0, 0.01)
    num, den = closed_loop(loop, g)
    assert np.all(np.roots(den).real < 0)
    assert settling(num, den) == pytest.approx(2.0, abs=0.01)
    assert np.sign(g.kp) == np.sign(g.ki) == np.sign(g.kd) == np.sign(loop.gamma)


def test_discrete_pid_matches_the_continuous_one_below_nyquist():
    g = PIDGains(kp=0.03, ki=0.05, kd=0.007, tf=0.01)
    dt = 1e-4
    A, B, C, D = discretize_pids([g], dt, "tustin")
    for w in (0.1, 1.0, 10.0, 100.0):
        z = np.exp(1j * w * dt)
        discrete = (C @ np.linalg.solve(z * np.eye(2) - A, B) + D)[0, 0]
        s = 1j * w
        continuous = g.kp + g.ki / s + g.kd * s / (g.tf * s + 1)
        # Tustin's error grows as (w dt)^2: 0.06 to 0.09 (w dt)^2 achieved.
        assert abs(discrete - continuous) <= 0.25 * (w * dt) ** 2 * abs(continuous)


def test_unreachable_target_is_reported():
    with pytest.raises(ValueError, match="settles the sigma loop"):
        tune_for_settling(LOOPS[0], 1e-4, 0.01)


@pytest.mark.parametrize("loop", LOOPS)
def test_the_discretisations_are_scipy_signals_bit_for_bit(loop):
    """The design avoids importing scipy.signal; its four stand-ins must give what signal gives."""
    from runtime.tuning import _bilinear, _companion, _step_response, _zoh
    g = dominant_pole_gains(loop, 2.0, 5.0, 0.01)
    num, den = closed_loop(loop, g)
    A, B, C, D = _companion(num, den)
    sA, sB, sC, sD = signal.tf2ss(num, den)
    for mine, theirs in ((A, sA), (B, sB), (C, sC), (np.atleast_2d(D), sD)):
        np.testing.assert_array_equal(mine, theirs)
    for dt in (1e-4, 1.5e-3):
        zoh = signal.cont2discrete((A, B, C, np.atleast_2d(D)), dt, method="zoh")
        np.testing.assert_array_equal(np.hstack(_zoh(A, B, dt)), np.hstack(zoh[:2]))
        tustin = signal.cont2discrete((A, B, C, np.atleast_2d(D)), dt, method="bilinear")
        for mine, theirs in zip(_bilinear(A, B, C, np.atleast_2d(D), dt), tustin[:4]):
            np.testing.assert_array_equal(mine, theirs)
    # The step response against the plain recursion x <- Ad x + Bd, sample by sample (5e-15 achieved).
    # The lfilter route the design used before goes through the transfer function, whose
    # coefficients the double pole makes ill-conditioned: it is 8e-10 off.
    dt, points = 6.0 / 2000, 2001
    Ad, Bd = _zoh(A, B, dt)
    x, expected = np.zeros((len(Ad), 1)), []
    for _ in range(points):
        expected.append((C @ x).item() + D)
        x = Ad @ x + Bd
    expected = np.array(expected)
    got = _step_response(Ad, Bd, C, D, points)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * abs(expected).max())
    num_d, den_d = signal.ss2tf(Ad, Bd, C, np.atleast_2d(D))
    np.testing.assert_allclose(got, signal.lfilter(num_d[0], den_d, np.ones(points)), rtol=0, atol=1e-8)

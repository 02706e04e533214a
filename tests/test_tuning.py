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

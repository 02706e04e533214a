"""Design of the force PID on the linear sigma loop, and its discretisation.

Section 4 of the paper leaves the force controller open: any linear law that
keeps e6 bounded for plant (7) will do, and the simulations use a PID with a
filtered derivative tuned for a 2 s settling time. Linearising the sigma loop:

- plant (7): T theta'' + F theta' + K theta = tau + K q_sigma, with q_sigma
  fixed by the constraint, not by theta_sigma;
- by (8) and (47), e6 = theta_sigma - K5 (lambda - lambda^d) - q_sigma moves with
  theta_sigma by gamma = 1 - K5 K / J_sigma (one sigma joint, model values).

So the loop the PID really closes is ``C(s) gamma / (T s^2 + F s + K)``, not
(7) alone with theta^d_sigma as an exogenous reference: gamma is about 1e3 in
the paper scenario. The gains place the closed-loop poles at -w and -ratio w
(double; the fourth is the derivative filter's), and w is chosen so the 2 %
settling time of the closed loop's step response, measured by python-control,
is the target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import expm, solve

from runtime.errors import InputError

if TYPE_CHECKING:  # python-control takes 0.7 s to import: only the checks use it, not a run's design
    import control


class PIDGains(NamedTuple):
    """One sigma channel: C(s) = kp + ki/s + kd s / (tf s + 1)."""

    kp: float
    ki: float
    kd: float
    tf: float


@dataclass(frozen=True)
class SigmaLoop:
    """The linear loop of one sigma joint, from the model: gamma / (T s^2 + F s + K)."""

    T: float
    F: float
    K: float
    gamma: float

    def plant(self) -> control.TransferFunction:
        import control
        return control.tf([self.gamma], [self.T, self.F, self.K])


def pid_transfer_function(g: PIDGains) -> control.TransferFunction:
    import control
    s = control.tf("s")
    return g.kp + g.ki / s + g.kd * s / (g.tf * s + 1)


# scipy.signal would do what the four functions below do, but importing it costs 0.33 s
# (mostly scipy.stats' docstrings): a third of a command's start. The discretisations are
# cont2discrete's own formulas, operation for operation (tests/test_tuning.py compares them).

def _zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of x' = a x + b u with u held over dt: ``cont2discrete(..., "zoh")``."""
    n, m = b.shape
    em = np.zeros((n + m, n + m))
    em[:n, :n], em[:n, n:] = a, b
    ms = expm(dt * em)[:n]
    return ms[:, :n], ms[:, n:]


def _bilinear(a, b, c, d, dt: float) -> tuple[np.ndarray, ...]:
    """Tustin's (Ad, Bd, Cd, Dd): ``cont2discrete(..., "bilinear")``, the gbt with alpha 1/2."""
    ima = np.eye(a.shape[0]) - 0.5 * dt * a
    ad = solve(ima, np.eye(a.shape[0]) + 0.5 * dt * a)
    bd = solve(ima, dt * b)
    cd = solve(ima.T, c.T).T
    return ad, bd, cd, d + 0.5 * (c @ bd)


def _companion(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """The controllable canonical (A, B, C, D) of num/den, as ``tf2ss`` builds it."""
    num, den = np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]
    num = np.concatenate([np.zeros(len(den) - len(num)), num])
    k = len(den) - 1
    A = np.vstack([-den[1:], np.eye(k - 1, k)])
    return A, np.eye(k, 1), (num[1:] - num[0] * den[1:])[None, :], num[0]


def _step_response(ad: np.ndarray, bd: np.ndarray, c: np.ndarray, d: float, points: int) -> np.ndarray:
    """y_k = C x_k + D for a unit step from x_0 = 0: x_k sums Ad^j Bd over j < k, the powers
    taken by doubling (a dozen products instead of a loop over the samples)."""
    powers, step = bd, ad
    while powers.shape[1] < points - 1:
        powers = np.hstack([powers, step @ powers])
        step = step @ step
    x = np.hstack([np.zeros((ad.shape[0], 1)), np.cumsum(powers[:, :points - 1], axis=1)])
    return (c @ x).ravel() + d


def _fast_settling_time(loop: SigmaLoop, g: PIDGains, horizon: float, points: int = 2001) -> float:
    """The same 2 % settling time as :func:`settling_time`, from the exact ZOH discretisation.

    Used inside the root search, where python-control's step response costs
    about 0.1 s per call; the final design is re-checked with python-control.
    The step response is the ZOH discretisation's, sampled exactly at k dt.
    """
    c_num = np.polyadd(np.polymul([g.kp, g.ki], [g.tf, 1]), [g.kd, 0, 0])
    num = loop.gamma * c_num
    den = np.polyadd(np.polymul(np.polymul([1, 0], [g.tf, 1]), [loop.T, loop.F, loop.K]), num)
    dt = horizon / (points - 1)
    A, B, C, D = _companion(num, den)
    y = _step_response(*_zoh(A, B, dt), C, D, points)
    final = num[-1] / den[-1]
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    if not np.all(np.isfinite(y)) or (outside.size and outside[-1] == points - 1):
        return float("nan")
    return float((outside[-1] + 1) * dt) if outside.size else 0.0


def settling_time(loop: SigmaLoop, gains: PIDGains, horizon: float = 10.0) -> float:
    """2 % settling time of the closed sigma loop's step response (NaN if not within ``horizon`` s)."""
    import control
    closed = control.feedback(pid_transfer_function(gains) * loop.plant(), 1)
    t = np.linspace(0.0, horizon, 10001)
    return float(control.step_info(closed, T=t, SettlingTimeThreshold=0.02)["SettlingTime"])


def dominant_pole_gains(loop: SigmaLoop, w: float, ratio: float, tf: float) -> PIDGains:
    """Gains placing closed-loop poles at -w and a double pole at -ratio w; the filter keeps the fourth.

    The closed loop's characteristic polynomial is
    s (tf s + 1)(T s^2 + F s + K) + g [(kp tf + kd) s^2 + (kp + ki tf) s + ki].
    Matching it to tf T (s + p)(s + w)(s + ratio w)^2 fixes p by the s^3 term
    and leaves three equations linear in (kp, ki, kd).
    """
    T, F, K, g = loop.T, loop.F, loop.K, loop.gamma
    c = ratio
    # (s + w)(s + c w)^2 = s^3 + a2 s^2 + a1 s + a0
    a2, a1, a0 = (1 + 2 * c) * w, (c**2 + 2 * c) * w**2, c**2 * w**3
    p = (T + tf * F) / (tf * T) - a2
    c2 = tf * T * (a1 + p * a2) - F - tf * K   # = g (kp tf + kd)
    c1 = tf * T * (a0 + p * a1) - K            # = g (kp + ki tf)
    c0 = tf * T * p * a0                       # = g ki
    ki = c0 / g
    kp = c1 / g - ki * tf
    kd = c2 / g - kp * tf
    return PIDGains(kp=kp, ki=ki, kd=kd, tf=tf)


def _bisect(f, lo: float, f_lo: float, hi: float, xtol: float) -> float:
    """A sign change of ``f`` in [lo, hi] to ``xtol``, given f(lo) = ``f_lo`` and f(hi) of the other sign.

    The settling time moves in steps (whole samples of the step response), so
    Brent's interpolation gains nothing over bisection here; and scipy.optimize,
    imported for it, took 0.12 s of every command.
    """
    while hi - lo > xtol:
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        if f_lo * f_mid <= 0:
            hi = mid
        else:
            lo, f_lo = mid, f_mid
    return 0.5 * (lo + hi)


def tune_for_settling(loop: SigmaLoop, target: float, tf: float, ratio: float = 5.0) -> PIDGains:
    """PID gains whose closed sigma loop settles (2 %) in ``target`` seconds.

    The dominant pole -w sets the settling time; the pair at -ratio w is what
    rejects the disturbances the constraint feeds into (7) (a larger ratio
    gives a larger integral gain for the same settling time).

    Raises
    ------
    ValueError
        If no design with gains of the loop's sign reaches the target.
    """
    if loop.gamma == 0 or not np.isfinite(loop.gamma):
        raise InputError(f"sigma loop gain gamma={loop.gamma!r}: K5 K / J_sigma = 1, the force loop is not controllable")

    def design(w: float) -> PIDGains:
        return dominant_pole_gains(loop, w, ratio, tf)

    def mismatch(w: float) -> float:
        return _fast_settling_time(loop, design(w), horizon=3 * target) - target

    # A dominant real pole at -w settles (2 %) in about 4 / w. Search around that
    # for designs whose gains have the loop's sign (otherwise a closed-loop zero
    # lies in the right half-plane), then refine the first bracket of the target.
    w0 = 4.0 / target
    grid = [w for w in np.geomspace(w0 / 4, 4 * w0, 13)
            if min(np.sign(loop.gamma) * np.array(design(w)[:3])) > 0]
    prev = None
    for w in grid:
        v = mismatch(w)
        if prev is not None and prev[1] * v <= 0:
            return design(_bisect(mismatch, *prev, w, xtol=1e-4 * w0))
        prev = (w, v)
    raise InputError(f"no PID with tf={tf} and pole ratio {ratio} settles the sigma loop in {target} s "
                     f"(gamma={loop.gamma:.4g})")


def discretize_pids(gains: list[PIDGains], dt: float, method: str) -> tuple[np.ndarray, ...]:
    """Block-diagonal discrete (A, B, C, D) for the sigma channels, two states each.

    Per channel the continuous realisation is x1' = u (integral) and
    x2' = (u - x2) / tf (derivative filter), with y = ki x1 - kd/tf x2 + (kp + kd/tf) u.
    """
    m = len(gains)
    A, B, C, D = (np.zeros(s) for s in ((2 * m, 2 * m), (2 * m, m), (m, 2 * m), (m, m)))
    for i, g in enumerate(gains):
        a = np.array([[0.0, 0.0], [0.0, -1.0 / g.tf]])
        b = np.array([[1.0], [1.0 / g.tf]])
        c = np.array([[g.ki, -g.kd / g.tf]])
        d = np.array([[g.kp + g.kd / g.tf]])
        discretise = {"tustin": lambda: _bilinear(a, b, c, d, dt), "zoh": lambda: (*_zoh(a, b, dt), c, d)}[method]
        ad, bd, cd, dd = discretise()
        s = slice(2 * i, 2 * i + 2)
        A[s, s], B[s, i:i + 1], C[i:i + 1, s], D[i, i] = ad, bd, cd, dd[0, 0]
    return A, B, C, D

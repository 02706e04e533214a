"""The gain design rule (``[control] gains = "design"``): a starting point for a new arm.

The rule places each loop of the law by what limits it, inner loop first:

- **e4, the motor velocity loop** (24): K4 = 0.3 / T, with T the control
  period. A loop that crosses over at K4 loses K4 T = 0.3 rad of phase to one
  sample (17 degrees), and about as much again to one sample of sensor delay.
- **e3, the motor position loop** (22): K3 = K4 / 10, a decade below, and
  no lower than the feedforward's model error asks. Its q''_alpha term in
  (24), T^ D^-1 (theta - g^), is a stiffness on the motor, T^ (D^-1)_ii per
  joint, and a model off by mu in K and T makes it (2 mu + mu^2) too large:
  a light link on a heavy motor (a wrist) then has the motor pushed away from
  theta^d. The e3 and e4 loops hold it when T^ K3 K4 is twice that:
  K3 >= 2 (2 mu + mu^2) (D^-1)_ii / K4, with mu the config's [model]
  mismatch. K3 stays at most K4 / 3, where the two loops would merge.
- **e1 and e2, the links** (18): a double pole at -omega1 with omega1 = K3 / 15,
  that is K1 = omega1^2 and K2 = 2 omega1, and the integral KI = omega1 / 4.
  The stiff-joint feedforward is on: without it the motors lag theta^d by
  1/K3 and the links' loop sees that lag (its slow mode).
- **K5** (47): the force error at rest is the sigma spring's deflection / K5.
  K5 makes it 1 % of the largest lambda^d at the deflection's largest over
  lambda^d's range (the contact force may carry the link's weight, so the
  smallest force can deflect the most), and at least so large that the force
  term carries e6: |K5 K / J_sigma| >= 10.
- **The force PID** on -e6, per sigma joint, from the model's linear sigma
  loop gamma / (T s^2 + F s + K) (:mod:`runtime.tuning`): an integral that
  crosses over at omega_f = omega1 / 2, ki = omega_f K / gamma; a derivative
  that damps the motor on its spring to zeta = 0.15, kd = (2 zeta sqrt(K T) -
  F) / gamma (0 if F alone does); no proportional term, kp = 0, because the
  links about a pressing joint yield and a proportional term moves their
  modes; a derivative filter of three periods. Dividing by gamma gives each
  gain gamma's sign: a copied PID with the other sign is positive feedback.

At 10 kHz this gives K4 = 3000, K3 = 300, K1 = 400, K2 = 40 and KI = 5 1/s,
the UR5 task's hand-set gains. The rule assumes joints stiffer than its loops.
It is refused where the slowest link mode, the square root of D^-1's smallest
eigenvalue, lies below omega1 / 4: the five vendor arms it was checked on have
28 to 104 rad/s there against omega1 = 20, and the planar paper-scale chains
(k = 10 N m/rad), on which it fails, 0.2 to 1.4 rad/s. Within that, it does
not place the links' own modes: ``fjr modes`` checks them, and ``fjr tune``
starts from the rule.
"""

from __future__ import annotations

import math
from typing import NamedTuple

PHASE = 0.3            # rad lost to one sample at the velocity loop's crossover
INNER_RATIO = 10.0     # K4 / K3
LINK_RATIO = 15.0      # K3 / omega1
INTEGRAL_RATIO = 4.0   # omega1 / KI
FORCE_RATIO = 2.0      # omega1 / omega_f
FORCE_ERROR = 0.01     # the force error at rest, a fraction of the largest lambda^d
FORCE_SHARE = 10.0     # the least |K5 K / J_sigma|
ZETA = 0.15            # the damping of a sigma motor on its spring
FILTER_PERIODS = 3.0   # the derivative filter's time constant, in control periods


LINK_RATIO_MIN = 4.0   # omega1 / the slowest link mode, at most
HOLD_MARGIN = 2.0      # T^ K3 K4 over the feedforward's excess stiffness
K3_CEILING = 3.0       # K4 / K3 at least


class RateGains(NamedTuple):
    """The motor and link loops' gains, the same for every alpha joint."""

    K1: float
    K2: float
    K3: float
    K4: float
    KI: float

    @property
    def omega1(self) -> float:
        """The links' double pole (rad/s)."""
        return math.sqrt(self.K1)


def rate_gains(period: float) -> RateGains:
    """K1 ... K4 and KI for a control ``period`` (s): (18), (22), (24) and the integral."""
    K4 = float(f"{PHASE / period:.12g}")  # 3000, not 2999.9999999999995: the gains are written out
    K3 = K4 / INNER_RATIO
    omega1 = K3 / LINK_RATIO
    return RateGains(K1=omega1**2, K2=2 * omega1, K3=K3, K4=K4, KI=omega1 / INTEGRAL_RATIO)


def K3(K4: float, D_inv_ii: float, mismatch: float) -> tuple[float, bool]:
    """K3 (22) for one alpha joint of diagonal (D^-1)_ii (1/s^2 per rad of theta), and whether
    the ceiling K4 / 3 cut it below what the feedforward's model error asks."""
    need = HOLD_MARGIN * (2 * mismatch + mismatch**2) * abs(D_inv_ii) / K4
    ceiling = K4 / K3_CEILING
    return min(max(K4 / INNER_RATIO, need), ceiling), need > ceiling


def K5(deflection: float, lambda_max: float, K: float, J_sigma_inv: float) -> float:
    """K5 (47) for one sigma joint: its spring's largest ``deflection`` (rad) over lambda^d, the
    largest lambda^d ``lambda_max`` (N), its stiffness ``K`` and the diagonal entry of J_sigma^-1 (1/m)."""
    return max(abs(deflection) / (FORCE_ERROR * abs(lambda_max)), FORCE_SHARE / (abs(J_sigma_inv) * K))


class ForcePID(NamedTuple):
    """One sigma channel's designed PID on -e6, C(s) = kp + ki/s + kd s / (tf s + 1); its
    filter tf is FILTER_PERIODS control periods unless [force] gives one."""

    kp: float
    ki: float
    kd: float


def force_pid(T: float, F: float, K: float, gamma: float, omega1: float) -> ForcePID:
    """The force PID for the sigma loop gamma / (T s^2 + F s + K) (model values) under a links'
    loop of double pole ``omega1`` (rad/s)."""
    omega_f = omega1 / FORCE_RATIO
    return ForcePID(kp=0.0, ki=omega_f * K / gamma, kd=max(0.0, 2 * ZETA * math.sqrt(K * T) - F) / gamma)

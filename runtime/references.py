"""Desired trajectories q^d_alpha(t) with derivatives, and lambda^d(t)."""

from __future__ import annotations

import numpy as np

from codegen.config import Config


def reference_array(config: Config, t: np.ndarray) -> np.ndarray:
    """Rows [qd (alpha); dqd; ddqd; lambda_d] at the sample times ``t``.

    q^d is a sinusoid per alpha joint, so its derivatives are exact; lambda^d is
    piecewise linear (its derivatives are not needed by the control law).
    """
    by_joint = {s.joint: s for s in config.q_d}
    qd, dqd, ddqd = [], [], []
    for j in config.alpha:
        s = by_joint[j]
        arg = s.omega * t + s.phase
        qd.append(s.offset + s.amplitude * np.sin(arg))
        dqd.append(s.amplitude * s.omega * np.cos(arg))
        ddqd.append(-s.amplitude * s.omega**2 * np.sin(arg))
    lam = [np.interp(t, p.t, p.value) for p in config.lambda_d]
    return np.column_stack(qd + dqd + ddqd + lam)

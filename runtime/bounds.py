"""Were the bounds rho really upper bounds? The paper's open problem, checked in simulation.

Along a run the true plant is known, so the uncertainty terms the bounds must
cover can be computed sample by sample:

- eta1 = (D - D^) q''_alpha + g - g^, with q'' from the true plant, eq. (20);
- ||theta'^d_alpha||, eq. (23);
- eta3 = T^-1 [tau_a - F theta'_a + K (q_a - theta_a)]
         - T^^-1 [tau_a - F^ theta'_a + K^ (q_a - theta_a)] - beta', eq. (25).

theta^d and beta only change at the samples (zero-order hold), so their
derivatives are backward differences over one control period, as the loop
itself would see them.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from codegen.dynamics import D_and_g, augmented_accelerations
from codegen.functions import Model
from codegen.spec import Structure


@lru_cache(maxsize=None)
def _terms(structure: Structure) -> ca.Function:
    """(x, p_plant, p_model, baumgarte) -> eta1 = (D - D^) q''_a + g - g^, q'' from the true plant (20)."""
    model = Model.of(structure)
    r, sp = model.robot, model.split
    n = r.n
    x = ca.SX.sym("x", 4 * n)
    p, ph = ca.SX.sym("p", r.n_p), ca.SX.sym("ph", r.n_p)
    baum = ca.SX.sym("baum", 2)
    q, dq, th = x[:n], x[n:2 * n], x[2 * n:3 * n]
    ddq, _ = augmented_accelerations(r, q, dq, th, p, baum)
    a, s = list(sp.alpha), list(sp.sigma)
    D, g = D_and_g(r, sp, q, dq, th[s], p)
    Dh, gh = D_and_g(r, sp, q, dq, th[s], ph)
    eta1 = (D - Dh) @ ddq[a] + g - gh
    return ca.Function("terms", [x, p, ph, baum], [eta1])


def check(result) -> dict:
    """Ratios of the real uncertainty terms to rho1..rho3 along ``result``.

    Returns
    -------
    dict
        Per bound: the fraction of samples (after ``metrics_from``) where it held,
        the worst ratio and its time, plus the per-sample ratios.
    """
    cfg, res = result.config, result.resolved
    a = list(cfg.alpha)
    x = np.column_stack([result[k] for k in ("q", "dq", "theta", "dtheta")])
    N = len(result.t)
    f = _terms(cfg.structure).map(N)
    baum = res.p_sim[1:3]
    eta1 = np.array(f(x.T, ca.repmat(ca.DM(res.p_plant), 1, N), ca.repmat(ca.DM(res.p_model), 1, N),
                      ca.repmat(ca.DM(baum), 1, N))).T
    dt = cfg.simulation.control_period
    dthd = np.vstack([np.zeros((1, len(a))), np.diff(result["theta_d"][:, a], axis=0) / dt])
    dbeta = np.vstack([np.zeros((1, len(a))), np.diff(result["beta"], axis=0) / dt])
    ps = ca.SX.sym("p", cfg.robot.n_p)
    ktf = ca.Function("ktf", [ps], [cfg.robot.stiffness(ps), cfg.robot.motor_inertia(ps),
                                    cfg.robot.motor_friction(ps)])
    K, T, F = (np.array(v).ravel() for v in ktf(res.p_plant))
    Kh, Th, Fh = (np.array(v).ravel() for v in ktf(res.p_model))
    tau, q, th, dth = result["tau"][:, a], result["q"][:, a], result["theta"][:, a], result["dtheta"][:, a]
    eta3 = ((tau - F[a] * dth + K[a] * (q - th)) / T[a] - (tau - Fh[a] * dth + Kh[a] * (q - th)) / Th[a]
            - dbeta)
    keep = result.t >= cfg.simulation.metrics_from
    out = {}
    for i, (name, term) in enumerate((("rho1", eta1), ("rho2", dthd), ("rho3", eta3))):
        ratio = np.linalg.norm(term, axis=1) / np.maximum(result["rho"][:, i], 1e-300)
        r_keep = ratio[keep]
        worst = int(np.argmax(np.where(keep, ratio, -np.inf)))
        out[name] = {"held_fraction": float(np.mean(r_keep <= 1.0)), "worst_ratio": float(ratio[worst]),
                     "worst_t": float(result.t[worst]), "ratio": ratio,
                     "worst_term": float(np.max(np.linalg.norm(term, axis=1)[keep]))}
    return out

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
from scipy.optimize import linprog

from codegen.dynamics import D_and_g, augmented_accelerations
from codegen.functions import Model
from codegen.layout import RHO_ALLOWED, RHO_SIGNALS
from codegen.motion import map_columns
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
        the worst ratio and its time, plus the per-sample ratios and term norms.
        Under ``"signals"``, the per-sample norms each rho may depend on
        (:data:`codegen.layout.RHO_SIGNALS`; "const" is 1).
    """
    cfg, res = result.config, result.resolved
    a = list(cfg.alpha)
    x = np.column_stack([result[k] for k in ("q", "dq", "theta", "dtheta")])
    N = len(result.t)
    eta1 = map_columns(_terms(cfg.structure), [x.T], res.p_plant, res.p_model, res.p_sim[1:3])[0].T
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
    e12 = np.hstack([result["q"][:, a] - result["qd"], result["dq"][:, a] - result["dqd"]])
    out = {"signals": {"const": np.ones(N), "r1": np.linalg.norm(e12, axis=1),
                       "e3": np.linalg.norm(th - result["theta_d"][:, a], axis=1),
                       "e4": np.linalg.norm(dth - result["beta"], axis=1),
                       "dq": np.linalg.norm(result["dq"], axis=1)}}
    for i, (name, term) in enumerate((("rho1", eta1), ("rho2", dthd), ("rho3", eta3))):
        size = np.linalg.norm(term, axis=1)
        ratio = size / np.maximum(result["rho"][:, i], 1e-300)
        r_keep = ratio[keep]
        worst = int(np.argmax(np.where(keep, ratio, -np.inf)))
        out[name] = {"held_fraction": float(np.mean(r_keep <= 1.0)), "worst_ratio": float(ratio[worst]),
                     "worst_t": float(result.t[worst]), "ratio": ratio, "term": size,
                     "worst_term": float(np.max(size[keep]))}
    return out


def fit_samples(check_out: dict, metrics_from_mask: np.ndarray, n_even: int = 1000, n_top: int = 100) -> dict:
    """A compact set of samples to fit bounds on.

    Per bound, rows [term norm, signal norms in RHO_SIGNALS order] from every
    ``len/n_even``-th sample after ``metrics_from`` plus the ``n_top`` largest
    terms, so the worst case is always in. Under ``"everywhere"``, signal norms
    over the whole run, start-up included, evenly spaced plus the ``n_top``
    largest of each signal: where an affine bound would be largest.
    """
    signals = np.column_stack([check_out["signals"][s] for s in RHO_SIGNALS])

    def spread(idx: np.ndarray, by: list[np.ndarray]) -> np.ndarray:
        even = idx[np.linspace(0, len(idx) - 1, min(n_even, len(idx))).astype(int)]
        return np.unique(np.concatenate([even] + [idx[np.argsort(v[idx])[-n_top:]] for v in by]))

    after = np.flatnonzero(metrics_from_mask)
    out = {name: np.column_stack([check_out[name]["term"], signals])[spread(after, [check_out[name]["term"]])]
           for name in ("rho1", "rho2", "rho3")}
    out["everywhere"] = signals[spread(np.arange(len(signals)), list(signals.T[1:]))]
    return out


def fit_bound(i: int, samples: np.ndarray, margin: float, affine: bool,
              everywhere: np.ndarray | None = None) -> np.ndarray:
    """Coefficients of rho_{i+1} (one row of ``[control] rho``) covering ``samples`` with ``margin``.

    ``samples`` rows are [term norm, signal norms in RHO_SIGNALS order]. The
    constant bound is C = (1 + margin) max |term|. The affine one minimises the
    mean bound over the samples subject to rho >= (1 + margin) |term| there and
    rho <= C there and at the signal rows ``everywhere`` (the whole runs,
    start-up included), with non-negative coefficients on the signals rho_{i+1}
    may use (RHO_ALLOWED): a small linear program. The cap matters: errors are
    tiny along a well-tracked run and large at start-up, so without it the
    cheapest fit puts huge coefficients on them, which as gains (rho^2 / eps)
    make the next run diverge in its first samples.
    """
    term, S = samples[:, 0] * (1 + margin), samples[:, 1:]
    cap = term.max()
    row = np.zeros(len(RHO_SIGNALS))
    if not affine:
        row[0] = cap
        return row
    cols = [RHO_SIGNALS.index(s) for s in RHO_ALLOWED[i]]
    capped = S if everywhere is None else np.vstack([S, everywhere])
    # Columns scaled to comparable magnitudes for HiGHS; undone after.
    scale = np.maximum(capped[:, cols].max(axis=0), 1e-12)
    A, A_cap = S[:, cols] / scale, capped[:, cols] / scale
    # At the largest term both sides meet; a 1e-6 slack keeps HiGHS from calling that infeasible.
    lp = linprog(c=A.mean(axis=0), A_ub=np.vstack([-A, A_cap]),
                 b_ub=np.concatenate([-term, np.full(len(A_cap), cap * (1 + 1e-6))]),
                 bounds=(0, None), method="highs")
    if not lp.success:
        raise ValueError(f"fitting an affine rho{i + 1} failed: {lp.message}")
    row[cols] = lp.x / scale
    return row

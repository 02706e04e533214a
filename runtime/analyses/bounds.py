"""Were the bounds rho really upper bounds? The paper's open problem, checked in simulation.

Along a run the true plant is known, so the uncertainty terms the bounds must
cover can be computed sample by sample:

- eta1 = (D - D^) q''_alpha + g - g^, with q'' from the true plant, eq. (20);
- ||theta'^d_alpha||, eq. (23);
- eta3 = T^-1 [tau_a - F theta'_a + K (q_a - theta_a)]
         - T^^-1 [tau_a - F^ theta'_a + K^ (q_a - theta_a)] - beta', eq. (25).

With the stiff-joint feedforward kappa (:func:`codegen.control.beta`), the law
feeds kappa q'_alpha forward in beta and kappa q''_alpha (its model's, (12))
in tau_alpha, so rho2 must bound ||theta'^d_alpha - kappa q'_alpha|| and eta3
holds beta' - kappa q''_alpha instead of beta'.

theta^d and beta only change at the samples (zero-order hold), so their
derivatives are backward differences over one control period, as the loop
itself would see them.

The check covers the whole run from t = 0, start-up transient included: a
bound that only holds after ``[simulation] metrics_from`` is reported as such
(``holds_from``), not as held.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.optimize import linprog

from codegen.dynamics import D_and_g, augmented_accelerations
from codegen.functions import SymbolicModel, joint_diagonals
from codegen.layout import RHO_ALLOWED, RHO_SIGNALS, plant_state_layout
from codegen.motion import map_columns
from codegen.spec import Structure
from runtime.errors import InputError


@lru_cache(maxsize=None)
def _terms(structure: Structure) -> ca.Function:
    """(x, p_plant, p_model, p_sim) -> eta1 = (D - D^) q''_a + g - g^, q'' from the true plant (20),
    and the model's q''_a = D^-1 (theta_a - g^) (12) that the stiff-joint feedforward uses."""
    model = SymbolicModel.of(structure)
    r, sp = model.robot, model.split
    x = ca.SX.sym("x", model.n_x)
    p, ph = ca.SX.sym("p", r.n_p), ca.SX.sym("ph", r.n_p)
    p_sim = ca.SX.sym("p_sim", model.simulation.size)
    _, baum = model.simulation.views(p_sim)
    q, dq, th, _ = model.plant_state.views(x)
    ddq, _ = augmented_accelerations(r, q, dq, th, p, baum)
    a, s = list(sp.alpha), list(sp.sigma)
    D, g = D_and_g(r, sp, q, dq, th[s], p)
    Dh, gh = D_and_g(model.law_robot, sp, q, dq, th[s], ph)
    eta1 = D.times(ddq[a]) - Dh.times(ddq[a]) + g - gh
    ddq_model = Dh.solve(th[a] - gh)
    return ca.Function("terms", [x, p, ph, p_sim], [eta1, ddq_model], ["x", "p_plant", "p_model", "p_sim"],
                       ["eta1", "ddq_model"])


def holds_from(t: np.ndarray, ratio: np.ndarray) -> float:
    """The first sample time t* from which ``ratio <= 1`` on every sample to the end of the run.

    NaN entries (samples where the term is undefined) count neither way. Returns
    ``t[0]`` if the bound never failed, and NaN if it fails on the last sample.
    """
    failed = np.flatnonzero(ratio > 1.0)  # NaN > 1 is False: undefined samples are not failures
    if failed.size == 0:
        return float(t[0])
    last = failed[-1]
    return float(t[last + 1]) if last + 1 < len(t) else float("nan")


def _summary(t: np.ndarray, ratio: np.ndarray, size: np.ndarray, where: np.ndarray) -> tuple[float, float, float,
                                                                                            float]:
    """(held fraction, worst ratio, its time, largest term) over the defined samples selected by ``where``."""
    sel = where & ~np.isnan(ratio)  # inf (rho = 0 under a non-zero term) is a failure, and counts
    if not np.any(sel):
        return (float("nan"),) * 4
    worst = int(np.argmax(np.where(sel, ratio, -np.inf)))
    return (float(np.mean(ratio[sel] <= 1.0)), float(ratio[worst]), float(t[worst]), float(np.max(size[sel])))


def check(result) -> dict:
    """Ratios of the real uncertainty terms to rho1..rho3 along ``result``, from t = 0.

    Every sample of the run counts, the start-up transient included, with one
    exception: the backward differences theta'^d and beta' (so ||theta'^d_alpha||
    for rho2 and eta3 for rho3) are undefined at sample 0, which has no previous
    sample. There the term and ratio of rho2 and rho3 are NaN and sample 0 is
    left out of their statistics (it counts as neither held nor failed); rho1 is
    checked on every sample. Nothing else is skipped.

    Returns
    -------
    dict
        Per bound (``"rho1"`` .. ``"rho3"``), over the whole run:

        - ``held_fraction``: the fraction of (defined) samples where term <= rho;
        - ``worst_ratio``, ``worst_t``: the largest term / rho and its time;
        - ``worst_term``: the largest term norm;
        - ``holds_from``: the first time t* such that the bound holds on every
          sample from t* to the end (:func:`holds_from`): ``t[0]`` (0.0) if it
          always held, NaN if it does not hold on the last sample;

        the same restricted to t >= ``[simulation] metrics_from``, under
        ``held_fraction_after_metrics_from``, ``worst_ratio_after_metrics_from``,
        ``worst_t_after_metrics_from`` and ``worst_term_after_metrics_from``;
        and the per-sample ``ratio`` and ``term`` (NaN where undefined; the
        ratio is 0 where the term is 0 and inf where only rho is).
        Under ``"signals"``, the per-sample norms each rho may depend on
        (:data:`codegen.layout.RHO_SIGNALS`; "const" is 1); under
        ``"metrics_from"``, the time the ``*_after_metrics_from`` keys start at.
    """
    cfg, res = result.config, result.resolved
    if cfg.contact_model is not None or cfg.approach is not None or cfg.control.friction is not None:
        # eta1 here is Theorem 1's for the paper's plant and law: friction, a compliant surface, the
        # compensation and the free-space phase each change the terms the bounds must cover.
        raise InputError(f"{cfg.path.name}: the bounds check covers the paper's rigid, frictionless plant and "
                         "law; this config has a contact model, friction compensation or an approach")
    a = list(cfg.alpha)
    x = np.column_stack([result[k] for k in plant_state_layout(cfg.robot.n).names()])
    N = len(result.t)
    eta1, ddq_model = (v.T for v in map_columns(_terms(cfg.structure), [x.T], res.p_plant, res.p_model, res.p_sim))
    dt = cfg.simulation.control_period
    kappa = float(cfg.control.feedforward)
    undefined = np.full((1, len(a)), np.nan)  # sample 0: no previous sample to difference against
    dthd = np.vstack([undefined, np.diff(result["theta_d"][:, a], axis=0) / dt]) - kappa * result["dq_used"][:, a]
    dbeta = np.vstack([undefined, np.diff(result["beta"], axis=0) / dt]) - kappa * ddq_model
    ktf = joint_diagonals(SymbolicModel.of(cfg.structure))
    K, T, F = (np.array(v).ravel() for v in ktf(res.p_plant))
    Kh, Th, Fh = (np.array(v).ravel() for v in ktf(res.p_model))
    tau, q, th, dth = result["tau"][:, a], result["q"][:, a], result["theta"][:, a], result["dtheta"][:, a]
    # The true motors get what the actuators applied; the model assumes the command.
    applied = result.signals.get("tau_applied", result["tau"])[:, a]
    eta3 = ((applied - F[a] * dth + K[a] * (q - th)) / T[a] - (tau - Fh[a] * dth + Kh[a] * (q - th)) / Th[a]
            - dbeta)
    t = np.asarray(result.t)
    everywhere, after = np.ones(N, dtype=bool), t >= cfg.simulation.metrics_from
    e12 = np.hstack([result["q"][:, a] - result["qd"], result["dq"][:, a] - result["dqd"]])
    out = {"signals": {"const": np.ones(N), "r1": np.linalg.norm(e12, axis=1),
                       "e3": np.linalg.norm(th - result["theta_d"][:, a], axis=1),
                       "e4": np.linalg.norm(dth - result["beta"], axis=1),
                       "dq": np.linalg.norm(result["dq"], axis=1)},
           "metrics_from": float(cfg.simulation.metrics_from)}
    for i, (name, term) in enumerate((("rho1", eta1), ("rho2", dthd), ("rho3", eta3))):
        size = np.linalg.norm(term, axis=1)  # NaN at sample 0 for the differenced terms
        with np.errstate(divide="ignore", invalid="ignore"):  # rho = 0 bounds only a zero term: ratio inf
            ratio = np.where(size == 0.0, 0.0, size / result["rho"][:, i])
        held, worst, worst_t, worst_term = _summary(t, ratio, size, everywhere)
        held_a, worst_a, worst_t_a, worst_term_a = _summary(t, ratio, size, after)
        out[name] = {"held_fraction": held, "worst_ratio": worst, "worst_t": worst_t, "worst_term": worst_term,
                     "holds_from": holds_from(t, ratio),
                     "held_fraction_after_metrics_from": held_a, "worst_ratio_after_metrics_from": worst_a,
                     "worst_t_after_metrics_from": worst_t_a, "worst_term_after_metrics_from": worst_term_a,
                     "ratio": ratio, "term": size}
    return out


def fit_samples(check_out: dict, metrics_from_mask: np.ndarray, n_even: int = 1000, n_top: int = 100) -> dict:
    """A compact set of samples to fit bounds on.

    Per bound, rows [term norm, signal norms in RHO_SIGNALS order] from every
    ``len/n_even``-th sample after ``metrics_from`` plus the ``n_top`` largest
    terms there, so the worst case after ``metrics_from`` is always in (samples
    where a term is undefined, NaN in :func:`check`, are left out). The terms
    of the start-up transient before ``metrics_from`` are not fitted, so a
    fitted bound may still fail there: :func:`check` reports that
    (``holds_from``, the whole-run ``worst_ratio``). Under ``"everywhere"``, signal norms
    over the whole run, start-up included, evenly spaced plus the ``n_top``
    largest of each signal: where an affine bound would be largest.
    """
    signals = np.column_stack([check_out["signals"][s] for s in RHO_SIGNALS])

    def spread(idx: np.ndarray, by: list[np.ndarray]) -> np.ndarray:
        even = idx[np.linspace(0, len(idx) - 1, min(n_even, len(idx))).astype(int)]
        return np.unique(np.concatenate([even] + [idx[np.argsort(v[idx])[-n_top:]] for v in by]))

    out = {}
    for name in ("rho1", "rho2", "rho3"):
        term = check_out[name]["term"]
        after = np.flatnonzero(metrics_from_mask & np.isfinite(term))  # sample 0 has no theta'^d, beta'
        out[name] = np.column_stack([term, signals])[spread(after, [term])]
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
        raise InputError(f"fitting an affine rho{i + 1} failed: {lp.message}")
    row[cols] = np.maximum(lp.x, 0.0) / scale  # HiGHS may return -1e-7 within its tolerance; configs need >= 0
    return row

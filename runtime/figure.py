"""Fig. 4 of the paper, redrawn from a run: the twelve time flows plus the errors."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.outputs import atomic_path  # noqa: E402
from runtime.simulate import SimulationResult  # noqa: E402


def wall_distance(result: SimulationResult) -> np.ndarray:
    """The wall distance a computed back from q: a_true + phi (the paper's last panel)."""
    a = dict(zip(result.config.robot.param_names, result.resolved.p_plant))["a"]
    return a + result["phi"][:, 0]


def draw(result: SimulationResult, path: Path) -> None:
    """Write the Fig. 4 panels for a two-link run, with tracking errors on a log scale."""
    t = result.t
    cfg = result.config
    fig, axes = plt.subplots(4, 3, figsize=(13, 11), sharex=True)
    ax = axes.ravel()

    def panel(i, title, unit, *curves):
        for y, label, style in curves:
            ax[i].plot(t, y, style, label=label, lw=1.2)
        ax[i].set_title(title, fontsize=10)
        ax[i].set_ylabel(unit)
        if len(curves) > 1:
            ax[i].legend(fontsize=8, loc="best")
        ax[i].grid(alpha=0.3)

    q, th, thd = result["q"], result["theta"], result["theta_d"]
    j = cfg.alpha[0]
    panel(0, f"$q_{j + 1}$ and $q_{j + 1}^d$", "rad", (q[:, j], f"$q_{j + 1}$", "-"),
          (result["qd"][:, 0], f"$q_{j + 1}^d$", "--"))
    s = cfg.sigma[0]
    panel(1, f"$q_{s + 1}$ (set by the constraint)", "rad", (q[:, s], f"$q_{s + 1}$", "-"))
    panel(2, r"$\theta_1$ and $\theta_1^d$", "rad", (th[:, 0], r"$\theta_1$", "-"), (thd[:, 0], r"$\theta_1^d$", "--"))
    panel(3, r"$\theta_2$ and $\theta_2^d$", "rad", (th[:, 1], r"$\theta_2$", "-"), (thd[:, 1], r"$\theta_2^d$", "--"))
    panel(4, r"$\lambda$ and $\lambda^d$", "N", (result["lambda"][:, 0], r"$\lambda$", "-"),
          (result["lambda_d"][:, 0], r"$\lambda^d$", "--"))
    panel(5, r"$\tau_1$", "N m", (result["tau"][:, 0], r"$\tau_1$", "-"))
    panel(6, r"$\tau_2$", "N m", (result["tau"][:, 1], r"$\tau_2$", "-"))
    panel(7, "wall distance $a$ computed from $q$", "m", (wall_distance(result), "$a$", "-"))
    a_span = np.ptp(wall_distance(result))
    ax[7].set_ylim(np.mean(wall_distance(result)) - max(1e-3, a_span), np.mean(wall_distance(result)) + max(1e-3, a_span))
    ax[7].ticklabel_format(useOffset=False)
    panel(8, "position error $|q_1 - q_1^d|$", "rad",
          (np.abs(q[:, j] - result["qd"][:, 0]), "", "-"))
    panel(9, r"force error $|\lambda - \lambda^d|$", "N",
          (np.abs(result["lambda"][:, 0] - result["lambda_d"][:, 0]), "", "-"))
    panel(10, r"constraint residual $|\varphi(q)|$", "m", (np.abs(result["phi"][:, 0]), "", "-"))
    panel(11, r"bounds $\rho_1, \rho_2, \rho_3$", "", *[(result["rho"][:, i], rf"$\rho_{i + 1}$", "-") for i in range(3)])
    for i in (8, 9, 10):
        ax[i].set_yscale("log")
        ax[i].axvline(cfg.simulation.metrics_from, color="grey", lw=0.8, ls=":")
    # The first samples carry the start-up torque spike; show the tracking scale.
    for i in (5, 6):
        keep = t >= min(0.5, t[-1])
        lo, hi = np.min(result["tau"][keep]), np.max(result["tau"][keep])
        pad = 0.1 * (hi - lo + 1e-9)
        ax[i].set_ylim(lo - pad, hi + pad)
    for a_ in axes[-1]:
        a_.set_xlabel("t (s)")
    fig.suptitle(f"{cfg.path.name}: robust position/force control, {cfg.mismatch:.0%} model mismatch "
                 f"(seed {cfg.seed}), generated C", fontsize=12)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)

"""Fig. 4 of the paper, redrawn from a run: the twelve time flows plus the errors."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402

from runtime.outputs import save_figure  # noqa: E402
from runtime.loop import SimulationResult  # noqa: E402


# Where Fig. 4's grid and the per-joint grid sit (fractions of the figure), title above.
MARGINS = {"left": 0.07, "right": 0.985, "bottom": 0.05, "top": 0.93, "wspace": 0.28, "hspace": 0.32}
# A panel is about 450 pixels wide at the figures' size and dpi: more columns than that.
COLUMNS = 600
# Titles at a fixed height: placed automatically, each one measured every tick label of its
# panel to find clear space above it, which was half of what drawing Fig. 4 cost.
TITLE = {"fontsize": 10, "y": 1.0}


def envelope(t: np.ndarray, y: np.ndarray, columns: int = COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` cut to what a screen shows: in each of ``columns`` runs of samples, the minimum
    and the maximum, in time order, and the first and last sample. A one-sample spike is drawn
    as it is (every n-th sample would drop it); a short signal is returned whole. ``y`` may
    hold one curve per column: the samples kept are those any of them needs."""
    n = len(t)
    width = -(-n // columns)
    if width <= 2:
        return t, y
    keep = [np.array([0, n - 1])]
    start = np.arange(columns) * width
    for curve in np.reshape(y, (n, -1)).T:
        pad = np.concatenate([curve, np.repeat(curve[-1:], columns * width - n)]).reshape(columns, width)
        keep += [start + pad.argmin(axis=1), start + pad.argmax(axis=1)]
    kept = np.unique(np.minimum(np.concatenate(keep), n - 1))
    return t[kept], y[kept]


def wall_distance(result: SimulationResult) -> np.ndarray:
    """The wall distance a computed back from q: a_true + phi (the paper's last panel)."""
    a = dict(zip(result.config.robot.param_names, result.resolved.p_plant))["a"]
    return a + result["phi"][:, 0]


def _panel(ax, t, title, unit, *curves):
    for y, label, style in curves:
        ax.plot(*envelope(t, y), style, label=label, lw=1.2)
    ax.set_title(title, **TITLE)
    ax.set_ylabel(unit)
    if len(curves) > 1:
        ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)


def _log_scale(ax) -> None:
    """A log y axis with its decades only: the minor ticks of a dozen decades were some 200
    tick objects, a fifth of the figure's cost, for lines the grid does not draw."""
    ax.set_yscale("log")
    ax.yaxis.set_minor_locator(NullLocator())


def _torque_scale(ax, t, tau):
    """The first samples carry the start-up torque spike; show the tracking scale."""
    keep = t >= min(0.5, t[-1])
    lo, hi = np.min(tau[keep]), np.max(tau[keep])
    pad = 0.1 * (hi - lo + 1e-9)
    ax.set_ylim(lo - pad, hi + pad)


def _save(fig, cfg, path: Path) -> None:
    fig.suptitle(f"{cfg.path.name}: robust position/force control, {cfg.model_text}, generated C", fontsize=12)
    # Fixed margins for the fixed grid: tight_layout took 0.5 s of the 1.2 s this figure cost.
    save_figure(fig, path, dpi=110, margins=MARGINS)


def warm_up() -> None:
    """Draw a tiny figure with the kinds of artists a run's figure has (a log axis, a math
    title, a legend), so that the fonts, mathtext's parser and Agg are loaded: a tenth of a
    second that :class:`runtime.painter.Painter` spends while the run still simulates."""
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([1.0, 2.0], [1e-3, 1.0], label=r"$\theta_1$")
    _log_scale(ax)
    ax.set_title(r"$|q_1 - q_1^d|$", **TITLE)
    ax.legend(fontsize=8)
    fig.savefig(io.BytesIO(), format="png", dpi=20)
    plt.close(fig)


def plot_run(result: SimulationResult, path: Path) -> None:
    """Fig. 4's panels for the paper's arm, the tool's path and the errors for a URDF arm, and a
    row per joint for any other robot."""
    if result.config.robot.name == "paper_two_link":
        _fig4(result, path)
    elif result.config.robot.tool_pose is not None:
        _arm(result, path)
    else:
        _per_joint(result, path)


def tcp_path(result: SimulationResult, points: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """The TCP's position in the base frame (rows x, y, z) at about ``points`` samples of the run,
    from the true q through the robot's own kinematics, and those samples' times."""
    import casadi as ca

    from codegen.motion import map_columns

    robot = result.config.robot
    q = ca.SX.sym("q", robot.n)
    position = ca.Function("tcp", [q], [robot.tool_pose(q)[:3, 3]])
    every = max(1, len(result.t) // points)
    rows = np.r_[0:len(result.t):every, len(result.t) - 1]
    return result.t[rows], map_columns(position, [result["q"][rows].T])[0]


def _arm(result: SimulationResult, path: Path) -> None:
    """A spatial arm's run: the TCP's path seen from above, lambda, the torques; the position
    errors per joint, the force error and the residual, and the joints' spring torques."""
    t, cfg = result.t, result.config
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    ts, xyz = tcp_path(result)
    ax = axes[0, 0]
    points = ax.scatter(xyz[0], xyz[1], c=ts, s=2, cmap="viridis")
    ax.plot(xyz[0, 0], xyz[1, 0], "k^", label="start")
    fig.colorbar(points, ax=ax, label="t (s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("TCP on the table, from above", **TITLE)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    m = cfg.robot.m
    _panel(axes[0, 1], t, r"$\lambda$ and $\lambda^d$", "N",
           *[(result["lambda"][:, i], rf"$\lambda_{i + 1}$", "-") for i in range(m)],
           *[(result["lambda_d"][:, i], rf"$\lambda_{i + 1}^d$", "--") for i in range(m)])
    tau = result["tau"]
    _panel(axes[0, 2], t, r"$\tau$", "N m", *[(tau[:, j], rf"$\tau_{j + 1}$", "-") for j in range(cfg.robot.n)])
    _torque_scale(axes[0, 2], t, tau)
    e_pos = np.abs(result["q"][:, list(cfg.alpha)] - result["qd"])
    _panel(axes[1, 0], t, "position errors $|q_\\alpha - q_\\alpha^d|$", "rad",
           *[(e_pos[:, i], f"joint {j + 1}", "-") for i, j in enumerate(cfg.alpha)])
    axes[1, 0].axhline(cfg.targets.position_error_max, color="red", ls=":", lw=1, label="target")
    _panel(axes[1, 1], t, r"force error $|\lambda - \lambda^d|$ and residual $|\varphi|$", "",
           *[(np.abs(result["lambda"][:, i] - result["lambda_d"][:, i]), rf"$\lambda_{i + 1}$ (N)", "-")
             for i in range(m)],
           *[(np.abs(result["phi"][:, i]), rf"$\varphi_{i + 1}$", ":") for i in range(m)])
    spring = _stiffness(result) * (result["theta"] - result["q"])
    _panel(axes[1, 2], t, r"spring torques $K(\theta - q)$", "N m",
           *[(spring[:, j], f"joint {j + 1}", "-") for j in range(cfg.robot.n)])
    _torque_scale(axes[1, 2], t, spring)
    for a_ in (axes[1, 0], axes[1, 1]):
        _log_scale(a_)
        a_.axvline(cfg.simulation.metrics_from, color="grey", lw=0.8, ls=":")
    for a_ in (*axes[0, 1:], *axes[1]):
        a_.set_xlabel("t (s)")
    _save(fig, cfg, path)


def _stiffness(result: SimulationResult) -> np.ndarray:
    """The true plant's joint stiffnesses K."""
    from codegen.functions import SymbolicModel, joint_diagonals

    return np.array(joint_diagonals(SymbolicModel.of(result.config.structure))(result.resolved.p_plant)[0]).ravel()


def _per_joint(result: SimulationResult, path: Path) -> None:
    """Per joint: q (and q^d), theta and theta^d, tau; then per constraint lambda and the errors."""
    t, cfg = result.t, result.config
    n, m = cfg.robot.n, cfg.robot.m
    fig, axes = plt.subplots(n + 1, 3, figsize=(13, 2.6 * (n + 1)), sharex=True)
    q, th, thd, tau = result["q"], result["theta"], result["theta_d"], result["tau"]
    for j in range(n):
        role = "position" if j in cfg.alpha else "force"
        curves = [(q[:, j], f"$q_{j + 1}$", "-")]
        if j in cfg.alpha:
            curves.append((result["qd"][:, cfg.alpha.index(j)], f"$q_{j + 1}^d$", "--"))
        _panel(axes[j, 0], t, f"joint {j + 1} ({role}): $q_{j + 1}$", "rad", *curves)
        _panel(axes[j, 1], t, rf"$\theta_{j + 1}$ and $\theta_{j + 1}^d$", "rad",
               (th[:, j], rf"$\theta_{j + 1}$", "-"), (thd[:, j], rf"$\theta_{j + 1}^d$", "--"))
        _panel(axes[j, 2], t, rf"$\tau_{j + 1}$", "N m", (tau[:, j], "", "-"))
        _torque_scale(axes[j, 2], t, tau[:, j:j + 1])
    _panel(axes[n, 0], t, r"$\lambda$ and $\lambda^d$", "N",
           *[(result["lambda"][:, i], rf"$\lambda_{i + 1}$", "-") for i in range(m)],
           *[(result["lambda_d"][:, i], rf"$\lambda_{i + 1}^d$", "--") for i in range(m)])
    e_pos = np.abs(q[:, list(cfg.alpha)] - result["qd"])
    _panel(axes[n, 1], t, "position errors $|q_\\alpha - q_\\alpha^d|$", "rad",
           *[(e_pos[:, i], f"joint {j + 1}", "-") for i, j in enumerate(cfg.alpha)])
    _panel(axes[n, 2], t, r"force error $|\lambda - \lambda^d|$ and residual $|\varphi|$", "",
           *[(np.abs(result["lambda"][:, i] - result["lambda_d"][:, i]), rf"$\lambda_{i + 1}$ (N)", "-")
             for i in range(m)],
           *[(np.abs(result["phi"][:, i]), rf"$\varphi_{i + 1}$", ":") for i in range(m)])
    for a_ in (axes[n, 1], axes[n, 2]):
        _log_scale(a_)
        a_.axvline(cfg.simulation.metrics_from, color="grey", lw=0.8, ls=":")
    for a_ in axes[-1]:
        a_.set_xlabel("t (s)")
    _save(fig, cfg, path)


def _fig4(result: SimulationResult, path: Path) -> None:
    """Write the Fig. 4 panels for the two-link run, with tracking errors on a log scale."""
    t = result.t
    cfg = result.config
    fig, axes = plt.subplots(4, 3, figsize=(13, 11), sharex=True)
    ax = axes.ravel()

    def panel(i, title, unit, *curves):
        _panel(ax[i], t, title, unit, *curves)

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
    if "slip" in result.signals:  # a contact model: what the wall does along itself, for the residual
        panel(10, r"tangential force $|F_t|$ (left) and slip speed (right)", "N",
              (result["friction"][:, 0], r"$|F_t|$", "-"))
        slip = ax[10].twinx()
        slip.plot(*envelope(t, result["slip"][:, 0]), "C1", lw=1.0)
        slip.set_ylabel("m/s")
    else:
        panel(10, r"constraint residual $|\varphi(q)|$", "m", (np.abs(result["phi"][:, 0]), "", "-"))
    panel(11, r"bounds $\rho_1, \rho_2, \rho_3$", "", *[(result["rho"][:, i], rf"$\rho_{i + 1}$", "-") for i in range(3)])
    for i in (8, 9) if "slip" in result.signals else (8, 9, 10):
        _log_scale(ax[i])
    # An approach counts metrics_from from contact, and its steps before contact are shaded.
    contact = result.metrics.get("contact_time", 0.0)
    contact = contact if np.isfinite(contact) else t[-1]  # it never reached the surface
    for i in (8, 9, 10):
        ax[i].axvline(contact + cfg.simulation.metrics_from, color="grey", lw=0.8, ls=":")
    if contact > 0:
        for a_ in ax:
            a_.axvspan(t[0], contact, color="grey", alpha=0.12, lw=0)
    for i in (5, 6):
        _torque_scale(ax[i], t, result["tau"])
    for a_ in axes[-1]:
        a_.set_xlabel("t (s)")
    _save(fig, cfg, path)


def plot_side_by_side(results: list[SimulationResult], path: Path) -> None:
    """Several runs of one task in columns: torques (commanded and applied), lambda, and the errors."""
    fig, axes = plt.subplots(4, len(results), figsize=(6.5 * len(results), 11), sharex=True, squeeze=False)
    for col, r in enumerate(results):
        cfg, t = r.config, r.t
        ax = axes[:, col]
        for i in range(cfg.robot.n):
            ax[0].plot(*envelope(t, r["tau"][:, i]), lw=0.6, label=f"tau{i + 1} commanded")
            ax[0].plot(*envelope(t, r["tau_applied"][:, i]), "--", lw=0.8, label=f"tau{i + 1} applied")
        if cfg.actuators is not None:
            for lim in cfg.actuators.tau_max[:1]:
                ax[0].axhline(lim, color="red", ls=":", lw=1)
                ax[0].axhline(-lim, color="red", ls=":", lw=1, label="actuator limit")
        ax[0].set_title(f"{cfg.path.name}: torque", **TITLE)
        ax[0].set_ylabel("N m")
        ax[1].plot(*envelope(t, r["lambda"][:, 0]), lw=1, label="lambda (true)")
        if not cfg.sensors.ideal:
            ax[1].plot(*envelope(t, r["lambda_meas"][:, 0]), lw=0.3, alpha=0.5, label="lambda measured")
        ax[1].plot(*envelope(t, r["lambda_d"][:, 0]), "k--", lw=1, label="lambda^d")
        ax[1].set_title("contact force", **TITLE)
        ax[1].set_ylabel("N")
        e = np.abs(r["q"][:, list(cfg.alpha)] - r["qd"])
        ax[2].semilogy(*envelope(t, np.maximum(e, 1e-12)), lw=0.8)
        ax[2].axhline(cfg.targets.position_error_max, color="red", ls=":", label="target")
        ax[2].set_title("|q_alpha - q^d_alpha|", **TITLE)
        ax[2].set_ylabel("rad")
        ef = np.abs(r["lambda"] - r["lambda_d"]) / max(max(p.value) for p in cfg.lambda_d)
        ax[3].semilogy(*envelope(t, np.maximum(ef, 1e-12)), lw=0.8)
        ax[3].set_title("|lambda - lambda^d| / peak lambda^d", **TITLE)
        ax[3].set_xlabel("t (s)")
        for a_ in ax:
            a_.grid(alpha=0.3, which="both")
            a_.axvline(cfg.simulation.metrics_from, color="grey", ls="-.", lw=0.8)
            if a_.get_legend_handles_labels()[0]:
                a_.legend(fontsize=7, loc="best")
        _torque_scale(ax[0], t, np.concatenate([r["tau"], r["tau_applied"]], axis=1))
    save_figure(fig, path, dpi=90)

"""Figures of an identification: the exciting trajectory within its limits, and the identified
parameters with their error bars against a reference (the truth, when the log is simulated)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.outputs import save_figure  # noqa: E402


def plot_trajectory(t: np.ndarray, motion: dict[str, np.ndarray], lower: np.ndarray, upper: np.ndarray,
                    speed: np.ndarray, torque: np.ndarray, path: Path, title: str,
                    xlabel: str = "t (s), one period") -> None:
    """q, q' and the motor torque per joint, with the limits dashed."""
    n = motion["q"].shape[1]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for ax, key, lo, hi, unit in ((axes[0], "q", lower, upper, "rad"), (axes[1], "dq", -speed, speed, "rad/s"),
                                  (axes[2], "tau", -torque, torque, "N m")):
        for j in range(n):
            line, = ax.plot(t, motion[key][:, j], lw=1.2, label=f"joint {j + 1}")
            for bound in (lo[j], hi[j]):
                if np.isfinite(bound):
                    ax.axhline(bound, color=line.get_color(), ls="--", lw=0.7, alpha=0.6)
        ax.set_ylabel(f"{key} ({unit})")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=min(n, 6), fontsize=8, loc="upper right")
    axes[2].set_xlabel(xlabel)
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path, dpi=100)


def plot_parameters(names: list[str], values: np.ndarray, errors: np.ndarray, reference: np.ndarray,
                    path: Path, title: str, reference_label: str) -> None:
    """Each identified parameter's relative error against ``reference``, with its +- error bar."""
    rel = (values - reference) / np.abs(reference)
    bars = errors / np.abs(reference)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.38 * len(names) + 2), 4.2))
    x = np.arange(len(names))
    ax.errorbar(x, 100 * rel, yerr=100 * bars, fmt="o", ms=4, capsize=3, color="C0", label="identified +- box")
    ax.axhline(0.0, color="k", lw=0.8, label=reference_label)
    ax.set_xticks(x, names, rotation=60, fontsize=8)
    ax.set_ylabel("error (% of the value)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    save_figure(fig, path, dpi=100)

"""A campaign's figures: the error CDFs with what happened to each draw, and the bound ratios."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from codegen.config import Config
from runtime.analyses.draws import passes
from runtime.outputs import label_axes, save_figure

def plot_errors(rows: list[dict], path: Path, config: Config) -> None:
    """CDFs of the position and force errors per variant, over *all* of a variant's draws:
    a curve that tops out below 1 is the share of draws that completed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2), gridspec_kw={"width_ratios": [1, 1, 0.8]})
    targets = config.targets
    _outcomes(rows, axes[2], config)
    for ax, (metric, limit, unit) in zip(axes, (("position_error_max", targets.position_error_max, "rad"),
                                                ("force_error_rms_relative", targets.force_error_rms_relative,
                                                 "of peak lambda_d, worst constraint"))):
        for variant in sorted({r["variant"] for r in rows}):
            rs = [r for r in rows if r["variant"] == variant]
            v = np.sort([r[metric] for r in rs if r["status"] == "ok" and np.isfinite(r[metric])])
            label = f"{variant} ({v.size}/{len(rs)} completed)"
            if v.size:
                ax.semilogx(v, np.arange(1, v.size + 1) / len(rs), label=label)
            else:
                ax.plot([], [], label=label + ": no curve")
        ax.axvline(limit, color="red", ls=":", label="target")
        ax.set_ylim(0, 1.02)
        label_axes(ax, f"{metric} ({unit})", "fraction of all draws (CDF)")
    fig.suptitle("Robustness over the uncertainty box: one controller, many plants")
    save_figure(fig, path)



def _outcomes(rows: list[dict], ax, config: Config) -> None:
    """One stacked bar per variant: passed, completed but missed a target, or stopped (by status)."""
    variants = sorted({r["variant"] for r in rows})
    stops = sorted({r["status"] for r in rows} - {"ok"})
    parts = ["passed", "missed a target"] + [f"stopped: {st}" for st in stops]
    counts = {part: [] for part in parts}
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        ok = [r for r in rs if r["status"] == "ok"]
        passed = sum(passes(r, config) for r in ok)
        counts["passed"].append(passed / len(rs))
        counts["missed a target"].append((len(ok) - passed) / len(rs))
        for st in stops:
            counts[f"stopped: {st}"].append(sum(r["status"] == st for r in rs) / len(rs))
    bottom = np.zeros(len(variants))
    for part in parts:
        ax.bar(variants, counts[part], bottom=bottom, label=part)
        bottom += counts[part]
    ax.set_ylabel("fraction of draws")
    ax.set_title("what happened to each draw")
    ax.set_ylim(0, 1.45)  # room for the legend above the bars
    ax.legend(fontsize=7, loc="upper center", ncol=2)



def plot_bounds(rows: list[dict], path: Path) -> None:
    """Per draw, the worst ratio of each real uncertainty term to its bound (< 1: the bound held),
    over the whole run from t = 0 (solid) and after metrics_from (dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["variant"] == "robust" and r["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, (name, what) in enumerate((("rho1", "|eta1| / rho1 (20)"), ("rho2", "|theta'd_alpha| / rho2 (23)"),
                                      ("rho3", "|eta3| / rho3 (25)"))):
        for column, ls, when in ((f"{name}_worst_whole_run", "-", "from t = 0"),
                                 (f"{name}_worst", "--", "after metrics_from")):
            every = np.array([r[column] for r in ok if column in r and not np.isnan(r[column])])
            v = np.sort(every[np.isfinite(every)])  # inf: rho = 0 under a non-zero term, off the axis
            off = f" ({every.size - v.size} inf, off the axis)" if v.size < every.size else ""
            if v.size:
                ax.semilogx(v, np.arange(1, v.size + 1) / every.size, color=f"C{k}", ls=ls,
                            label=f"{what}, {when}{off}")
    ax.axvline(1.0, color="red", ls=":", label="bound reached")
    label_axes(ax, "worst term/bound ratio along the run", "fraction of draws (CDF)",
               f"Were the rho upper bounds? {len(ok)} draws",
               fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.15))  # below the curves
    save_figure(fig, path)

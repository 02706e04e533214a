"""``fjr compare-plants``: one config on the generated library's plant and on MuJoCo's, side by side.

The controller, the sensors and the actuators are the same code in both runs; only the true
plant differs (:mod:`runtime.mjplant`). The summary holds each run's metrics, its verdict and the
relative difference of MuJoCo's metric from the library's; the figure overlays q, lambda and tau.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from codegen.config import Config
from runtime import verdict
from runtime.errors import ControllerFault
from runtime.loop import SimulationResult

METRICS = ("position_error_max", "force_error_rms_relative", "lambda_min", "tau_max_whole_run")
PLANTS = {"own": "the library's plant", "mujoco": "MuJoCo"}


def _run(config: Config, run: Callable, progress) -> tuple[SimulationResult, str | None]:
    try:
        return run(config, progress=progress), None
    except ControllerFault as fault:
        return fault.result, f"{type(fault).__name__} at t={fault.t:.6g} s" if fault.t is not None else type(fault).__name__


def compare(config: Config, out: Path, progress: Callable[[int, int], None] | None = None) -> dict:
    """Run both plants, write ``compare-plants.json`` and ``compare-plants.png`` into ``out``, and
    return the summary (``pass``: both runs met every target)."""
    from runtime import mjplant
    from runtime.loop import simulate
    from runtime.outputs import write_json

    runs = {"own": _run(config, simulate, progress), "mujoco": _run(config, mjplant.simulate, progress)}
    summary: dict = {"config": str(config.path), "plants": {}}
    for name, (result, stopped) in runs.items():
        checks = verdict.checks(result.metrics, config, stopped=stopped, springs=name == "mujoco")
        summary["plants"][name] = {"metrics": {k: result.metrics[k] for k in METRICS}, "stopped": stopped,
                                   "pass": verdict.passed(checks), "missed": [c.label for c in checks if not c.passed]}
    own, mj = (summary["plants"][k]["metrics"] for k in ("own", "mujoco"))
    summary["relative_difference"] = {k: (mj[k] - own[k]) / abs(own[k]) if own[k] else math.nan for k in METRICS}
    summary["pass"] = all(p["pass"] for p in summary["plants"].values())
    write_json(summary, out / "compare-plants.json")
    plot(runs["own"][0], runs["mujoco"][0], out / "compare-plants.png")
    return summary


def table(summary: dict) -> list[str]:
    """The metrics of both plants and their relative difference, one line each."""
    own, mj = (summary["plants"][k]["metrics"] for k in ("own", "mujoco"))
    lines = [f"  {'metric':28s} {'own plant':>12s} {'MuJoCo':>12s} {'difference':>11s}"]
    for k in METRICS:
        lines.append(f"  {k:28s} {own[k]:12.4g} {mj[k]:12.4g} {summary['relative_difference'][k]:+11.2%}")
    return lines


def verdict_words(summary: dict) -> str:
    """Which plant met its targets, in words."""
    parts = []
    for name, p in summary["plants"].items():
        said = "met every target" if p["pass"] else f"missed {', '.join(p['missed'])}"
        parts.append(f"{PLANTS[name]} {said}")
    return "; ".join(parts)


def plot(own: SimulationResult, mj: SimulationResult, path: Path) -> None:
    """q per joint, lambda per constraint and tau per joint, the library's plant solid and MuJoCo's dashed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from runtime.outputs import label_axes, save_figure

    n, m = own.config.robot.n, own.config.robot.m
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, name, count, unit in ((axes[0], "q", n, "rad"), (axes[1], "lambda", m, "N"), (axes[2], "tau", n, "N m")):
        for j in range(count):
            c = colours[j % len(colours)]
            ax.plot(own.t, own[name][:, j], color=c, lw=1.2, label=f"{name}{j + 1}, own plant")
            ax.plot(mj.t, mj[name][:, j], color=c, lw=1.2, ls="--", label=f"{name}{j + 1}, MuJoCo")
        label_axes(ax, "", f"{name} ({unit})", fontsize=7, ncol=2, loc="best")
    both = min(len(mj.t), len(own.t))  # a run that stopped early is compared while both ran
    diff = mj["q"][:both] - own["q"][:both]
    for j in range(n):
        axes[3].plot(own.t[:both], diff[:, j], color=colours[j % len(colours)], lw=1.0, label=f"q{j + 1}")
    label_axes(axes[3], "t (s)", "q, MuJoCo - own (rad)", fontsize=7, ncol=n, loc="best")
    worst = float(np.nanmax(np.abs(diff))) if both else math.nan
    fig.suptitle(f"{own.config.path.name}: the library's plant (solid) and MuJoCo's (dashed); largest "
                 f"|q difference| {worst:.2g} rad")
    save_figure(fig, path)

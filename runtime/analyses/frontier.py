"""Where a config stops meeting its targets: sweeps of the torque limit and of the encoder resolution.

Each point is one ``simulate`` of the config with one setting changed: the
torque limit (the actuators' and the controller's clip alike) or the counts
per revolution of the q and theta encoders (2^bits). Metrics are the run's
own, after ``metrics_from``; a run that stopped is recorded with its reason.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from typing import Callable, Iterable

from codegen.config import Actuators, Config, Sensor
from runtime.errors import ControllerFault
from runtime.outputs import atomic_path, save_figure
from runtime.loop import simulate

COLUMNS = ("sweep", "value", "status", "position_error_max", "force_error_rms_relative",
           "tau_max_whole_run", "tau_saturated_fraction", "lambda_min")


def with_torque_limit(config: Config, limit: float) -> Config:
    """``config`` with ``limit`` N m on every joint, in the plant's actuators and the controller's clip."""
    n = config.robot.n
    act = config.actuators or Actuators(tau_max=(math.inf,) * n, rate_max=(math.inf,) * n, lag=(0.0,) * n)
    return dataclasses.replace(config, actuators=dataclasses.replace(act, tau_max=(limit,) * n),
                               control=dataclasses.replace(config.control, tau_max=(limit,) * n))


def with_encoder_bits(config: Config, bits: int) -> Config:
    """``config`` with 2^bits counts per revolution on its q and theta encoders (other settings kept)."""
    quantum = 2 * math.pi / 2**bits
    s = config.sensors
    return dataclasses.replace(config, sensors=dataclasses.replace(
        s, q=dataclasses.replace(s.q or Sensor(), quantum=quantum),
        theta=dataclasses.replace(s.theta or Sensor(), quantum=quantum)))


def _point(config: Config, sweep: str, value: float) -> dict:
    try:
        result, status = simulate(config), "ok"
    except ControllerFault as fault:
        result, status = fault.result, type(fault).__name__
    m = result.metrics
    return {"sweep": sweep, "value": value, "status": status,
            **{k: m.get(k, float("nan")) if status == "ok" or k in ("tau_max_whole_run", "lambda_min")
               else float("nan") for k in COLUMNS[3:]}}


def frontier(config: Config, limits: Iterable[float], bits: Iterable[int],
             progress: Callable[[dict], None] | None = None) -> list[dict]:
    """One row per torque limit, then one per encoder resolution."""
    rows = []
    for sweep, values, change in (("tau_max", limits, with_torque_limit), ("encoder_bits", bits, with_encoder_bits)):
        for v in values:
            rows.append(_point(change(config, v), sweep, v))
            if progress:
                progress(rows[-1])
    return rows


def write(rows: list[dict], path: Path) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)


def plot(rows: list[dict], config: Config, path: Path) -> None:
    """Position and force error against each swept setting, with the targets and the stopped runs."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col")
    tg = config.targets
    for col, (sweep, label) in enumerate((("tau_max", "torque limit (N m)"), ("encoder_bits", "encoder bits"))):
        rs = [r for r in rows if r["sweep"] == sweep]
        for row, (metric, target, unit) in enumerate(
                (("position_error_max", tg.position_error_max, "rad"),
                 ("force_error_rms_relative", tg.force_error_rms_relative, "of peak lambda_d"))):
            ax = axes[row, col]
            ok = [r for r in rs if r["status"] == "ok"]
            ax.semilogy([r["value"] for r in ok], [r[metric] for r in ok], "o-", label="completed")
            for r in rs:
                if r["status"] != "ok":
                    ax.axvline(r["value"], color="k", ls="--", alpha=0.5)
                    ax.annotate(f"stopped: {r['status']}", (r["value"], target), rotation=90, fontsize=7,
                                va="bottom", ha="right")
            ax.axhline(target, color="red", ls=":", label="target")
            ax.set_ylabel(f"{metric}\n({unit})", fontsize=8)
            ax.grid(alpha=0.3, which="both")
            if row == 1:
                ax.set_xlabel(label)
            if sweep == "tau_max":
                ax.set_xscale("log")
            ax.legend(fontsize=7)
    fig.suptitle(f"{config.path.name}: where the targets are met (after {config.simulation.metrics_from:g} s)")
    save_figure(fig, path)

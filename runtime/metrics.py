"""Tracking metrics of a run, measured after the transient (``metrics_from``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from codegen.control import TAU_SATURATED

if TYPE_CHECKING:
    from runtime.simulate import SimulationResult


def _max(a: np.ndarray) -> float:
    return float(np.max(np.abs(a))) if a.size else float("nan")


def _rms(a: np.ndarray) -> float:
    with np.errstate(over="ignore"):  # a diverged baseline's RMS is honestly inf
        return float(np.sqrt(np.mean(a**2))) if a.size else float("nan")


def metrics(result: "SimulationResult") -> dict[str, float]:
    """Position and force errors, residual and torque peak from ``metrics_from`` on.

    Position errors are over every alpha joint (rad); force errors over every
    constraint, in the units of lambda; ``force_error_rms_relative`` divides by
    the peak |lambda^d| of the whole reference. Per-joint and per-constraint
    figures follow (``position_error_max_q<j>``, ``force_error_rms_relative_<i>``,
    each relative to that constraint's own peak, and the worst of these,
    ``force_error_rms_relative_worst``). Over the whole run from t = 0:
    ``lambda_min`` (and per constraint), the largest torque the actuators
    applied ``tau_max_whole_run``, and the share of samples the controller
    clipped, ``tau_saturated_fraction``.
    """
    cfg = result.config
    keep = result.t >= cfg.simulation.metrics_from
    e_pos = result["q"][:, list(cfg.alpha)][keep] - result["qd"][keep]
    e_force = result["lambda"][keep] - result["lambda_d"][keep]
    peak = max(max(abs(v) for v in p.value) for p in cfg.lambda_d)
    per_joint = {f"position_error_max_q{j + 1}": _max(e_pos[:, i]) for i, j in enumerate(cfg.alpha)}
    per_constraint = {f"force_error_rms_relative_{i + 1}": _rms(e_force[:, i]) / max(abs(v) for v in p.value)
                      for i, p in enumerate(cfg.lambda_d)}
    # Over the whole run from t = 0: what the wall and the motors saw.
    lam, tau = result["lambda"], result.signals.get("tau_applied", result["tau"])
    whole = {"lambda_min": float(np.min(lam)) if lam.size else float("nan"),
             **{f"lambda_min_{i + 1}": float(np.min(lam[:, i])) if lam.size else float("nan") for i in range(lam.shape[1])},
             "tau_max_whole_run": _max(tau),
             "tau_saturated_fraction": float(np.mean(result.row_status & TAU_SATURATED > 0)) if tau.size else float("nan")}
    return {
        "position_error_max": _max(e_pos),
        "position_error_rms": _rms(e_pos),
        "force_error_max": _max(e_force),
        "force_error_rms": _rms(e_force),
        "force_error_rms_relative": _rms(e_force) / peak if peak else float("nan"),
        "constraint_residual_max": _max(result["phi"][keep]),
        "tau_max": _max(result["tau"][keep]),
        "samples": int(np.count_nonzero(keep)),
        "force_error_rms_relative_worst": max(per_constraint.values()),
        **per_joint,
        **per_constraint,
        **whole,
    }

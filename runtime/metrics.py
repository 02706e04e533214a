"""Tracking metrics of a run, per joint and per constraint, never pooled.

Errors are measured after the transient (``metrics_from``); what the wall and
the motors saw (``lambda_min``, ``tau_max_whole_run``, ``tau_saturated_fraction``)
over the whole run from t = 0. :class:`Accumulator` takes a run chunk by chunk,
so a decimated run (``--decimate``) still has its metrics on every sample.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from codegen.config import Config
from codegen.status import Status

if TYPE_CHECKING:
    from runtime.loop import SimulationResult


# A task that approaches: the impact is the peak lambda this long after contact, and contact has
# settled once every |lambda - lambda^d| stays within SETTLED of its peak lambda^d (within the window).
IMPACT_WINDOW = 2.0
SETTLED = 0.1


def _max(a: np.ndarray) -> np.ndarray:
    return np.max(np.abs(a), axis=0) if len(a) else np.zeros(a.shape[1])


class Accumulator:
    """Running maxima, sums of squares and minima of one run, column by column.

    ``add`` takes a chunk of consecutive samples: their times, the log and
    reference signals (as in :class:`runtime.loop.SimulationResult`) and
    their status bits. ``metrics`` gives the dict of :func:`metrics`.
    """

    def __init__(self, config: Config):
        self.config = config
        n, m, na = config.robot.n, config.robot.m, len(config.alpha)
        self.n_kept = self.n_all = self.n_saturated = 0
        self.pos_max, self.pos_sq = np.zeros(na), np.zeros(na)
        self.force_max, self.force_sq = np.zeros(m), np.zeros(m)
        self.phi_max, self.tau_max = np.zeros(m), np.zeros(n)
        self.tau_applied_max = np.zeros(n)
        self.lambda_min = np.full(m, np.inf)
        # A compliant row's phi is its penetration, not a residual: the residual is the rigid rows'.
        self.rigid = [k for k in range(m) if not (config.contact and config.contact[k].compliant)]
        self.contact = config.contact_model is not None
        self.lambda_max, self.slip_max, self.friction_max = np.zeros(m), np.zeros(m), np.zeros(m)
        self.penetration_max = np.zeros(m)
        # A task that approaches: when contact began (the first sample the constrained law ran),
        # the peak lambda within IMPACT_WINDOW of it, and the last time in it that |e5| was large.
        self.t_contact = self.t_settled = np.nan
        self.impact_max = np.zeros(m)

    def add(self, t: np.ndarray, signals: dict[str, np.ndarray], row_status: np.ndarray) -> None:
        cfg = self.config
        if cfg.approach is not None:
            self._approach(t, signals, row_status)
        keep = t >= self.metrics_from
        e_pos = signals["q"][:, list(cfg.alpha)][keep] - signals["qd"][keep]
        e_force = signals["lambda"][keep] - signals["lambda_d"][keep]
        # A diverged baseline's squares overflow to inf, which is honestly its RMS.
        with np.errstate(over="ignore", invalid="ignore"):
            self.pos_sq += np.sum(e_pos**2, axis=0)
            self.force_sq += np.sum(e_force**2, axis=0)
        self.pos_max = np.maximum(self.pos_max, _max(e_pos))
        self.force_max = np.maximum(self.force_max, _max(e_force))
        self.phi_max = np.maximum(self.phi_max, _max(signals["phi"][keep]))
        if self.contact and len(t):
            self.lambda_max = np.maximum(self.lambda_max, np.max(signals["lambda"], axis=0))
            self.penetration_max = np.maximum(self.penetration_max, np.max(signals["phi"], axis=0))
            if "slip" in signals:  # a loop that logs the contact's signals (the rigid baseline's does not)
                self.slip_max = np.maximum(self.slip_max, _max(signals["slip"]))
                self.friction_max = np.maximum(self.friction_max, _max(signals["friction"]))
        self.tau_max = np.maximum(self.tau_max, _max(signals["tau"][keep]))
        self.n_kept += int(np.count_nonzero(keep))
        tau_applied = signals.get("tau_applied", signals["tau"])
        self.tau_applied_max = np.maximum(self.tau_applied_max, _max(tau_applied))
        # A task that approaches is in free space, at lambda = 0, until contact: its minimum counts from there.
        touching = t >= self.t_contact if cfg.approach is not None else np.ones(len(t), dtype=bool)
        if touching.any():
            self.lambda_min = np.minimum(self.lambda_min, np.min(signals["lambda"][touching], axis=0))
        self.n_all += len(t)
        self.n_saturated += int(np.count_nonzero(row_status & Status.TAU_SATURATED))

    @property
    def metrics_from(self) -> float:
        """metrics_from, counted from contact for a task that approaches (inf before it)."""
        if self.config.approach is None:
            return self.config.simulation.metrics_from
        return self.t_contact + self.config.simulation.metrics_from if np.isfinite(self.t_contact) else np.inf

    def _approach(self, t: np.ndarray, signals: dict[str, np.ndarray], row_status: np.ndarray) -> None:
        in_contact = (row_status & Status.APPROACH) == 0
        if np.isnan(self.t_contact) and in_contact.any():
            self.t_contact = float(t[np.argmax(in_contact)])
        if np.isnan(self.t_contact):
            return
        window = (t >= self.t_contact) & (t < self.t_contact + IMPACT_WINDOW)
        if window.any():
            self.impact_max = np.maximum(self.impact_max, np.max(signals["lambda"][window], axis=0))
            peaks = np.array([max(abs(v) for v in p.value) for p in self.config.lambda_d])
            off = np.any(np.abs(signals["lambda"][window] - signals["lambda_d"][window]) > SETTLED * peaks, axis=1)
            if off.any():
                self.t_settled = float(t[window][off][-1])

    def metrics(self) -> dict[str, float]:
        cfg = self.config
        nan = float("nan")
        kept, every = self.n_kept, self.n_all

        def rms(sq: np.ndarray) -> np.ndarray:
            return np.sqrt(sq / kept) if kept else np.full(sq.shape, nan)

        def worst(a: np.ndarray) -> float:
            return float(np.max(a)) if kept and a.size else nan

        pos_max = self.pos_max if kept else np.full(self.pos_max.shape, nan)
        force_max = self.force_max if kept else np.full(self.force_max.shape, nan)
        pos_rms, force_rms = rms(self.pos_sq), rms(self.force_sq)
        peaks = np.array([max(abs(v) for v in p.value) for p in cfg.lambda_d])
        force_rel = force_rms / peaks
        out: dict[str, float] = {
            # The worst joint's and the worst constraint's figure: a bound on all of them.
            "position_error_max": worst(pos_max),
            "position_error_rms": worst(pos_rms),
            "force_error_max": worst(force_max),
            "force_error_rms": worst(force_rms),
            "force_error_rms_relative": worst(force_rel),
            "constraint_residual_max": worst(self.phi_max[self.rigid]),
            "tau_max": worst(self.tau_max),
            "samples": kept,
            "samples_computed": every,
            "lambda_min": float(np.min(self.lambda_min)) if np.isfinite(self.lambda_min).all() else nan,
            "tau_max_whole_run": float(np.max(self.tau_applied_max)) if every else nan,
            "tau_saturated_fraction": self.n_saturated / every if every else nan,
        }
        for i, j in enumerate(cfg.alpha):
            out[f"position_error_max_q{j + 1}"] = float(pos_max[i])
            out[f"position_error_rms_q{j + 1}"] = float(pos_rms[i])
        for i in range(cfg.robot.m):
            out[f"force_error_max_{i + 1}"] = float(force_max[i])
            out[f"force_error_rms_{i + 1}"] = float(force_rms[i])
            out[f"force_error_rms_relative_{i + 1}"] = float(force_rel[i])
            out[f"lambda_min_{i + 1}"] = float(self.lambda_min[i]) if np.isfinite(self.lambda_min[i]) else nan
        if cfg.approach is not None:
            out["contact_time"] = self.t_contact
            out["impact_force_max"] = float(np.max(self.impact_max)) if np.isfinite(self.t_contact) else nan
            out["contact_settle_time"] = (max(self.t_settled - self.t_contact, 0.0) if np.isfinite(self.t_settled)
                                          else 0.0 if np.isfinite(self.t_contact) else nan)
        if self.contact:
            for key, a in (("lambda_max", self.lambda_max), ("penetration_max", self.penetration_max),
                           ("slip_max", self.slip_max), ("friction_max", self.friction_max)):
                out[key] = float(np.max(a)) if every else nan
                out.update({f"{key}_{i + 1}": float(a[i]) if every else nan for i in range(cfg.robot.m)})
        return out


def metrics(result: "SimulationResult") -> dict[str, float]:
    """Position and force errors, residual and torque peaks of a whole run.

    From ``metrics_from`` on, per alpha joint j (rad): ``position_error_max_q<j>``
    and ``position_error_rms_q<j>``; per constraint i (units of lambda):
    ``force_error_max_<i>``, ``force_error_rms_<i>`` and
    ``force_error_rms_relative_<i>``, the last divided by that constraint's own
    peak |lambda^d_i|. The unsuffixed keys are the worst joint's or the worst
    constraint's, never a pool of several: ``force_error_rms_relative`` is the
    largest of the per-constraint ones. ``constraint_residual_max`` is max |phi|
    over the rigid rows (a compliant row's phi is its penetration; NaN where no row
    is rigid), ``tau_max`` the largest command. Over the whole run from t = 0:
    ``lambda_min`` (and ``lambda_min_<i>``), the largest torque the actuators
    applied ``tau_max_whole_run``, and the share of samples the controller
    clipped, ``tau_saturated_fraction`` (``lambda_min`` from contact on, for a task that
    approaches). ``samples`` counts the samples from
    ``metrics_from`` on, ``samples_computed`` all of them. A plant with a contact
    model adds, from t = 0 and per row (suffix ``_<i>``) as well as the worst:
    ``lambda_max`` (the peak normal force, an impact's), ``penetration_max`` (the
    deepest phi), ``slip_max`` and ``friction_max`` (the tangential force). A task that
    approaches from free space counts ``metrics_from`` from ``contact_time`` (the first sample
    the constrained law ran), and adds ``impact_force_max`` (the peak lambda within
    IMPACT_WINDOW of contact) and ``contact_settle_time`` (from contact until every
    |lambda - lambda^d| stays within SETTLED of its peak lambda^d, within that window).
    """
    acc = Accumulator(result.config)
    acc.add(result.t, result.signals, result.row_status)
    return acc.metrics()

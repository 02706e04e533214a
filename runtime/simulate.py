"""The closed-loop simulation: config -> library -> one C call -> arrays and metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from codegen.config import Config
from runtime.initial import consistent_initial_state
from runtime.library import Library
from runtime.metrics import metrics
from runtime.references import reference_array
from runtime.resolve import Resolved, resolve

STATUS_TEXT = {1: "a generated function failed", 2: "the controller produced a non-finite torque",
               4: "the plant state went non-finite"}


@dataclass(frozen=True)
class SimulationResult:
    """Arrays per control sample (rows) and the metrics of one run.

    ``signals`` maps the log layout's block names (``q``, ``dq``, ``theta``,
    ``dtheta``, ``lambda``, ``tau``, ``theta_d``, ``rho``, ``beta``, ``e5``,
    ``e6``, ``phi``) and the reference's (``qd``, ``dqd``, ``ddqd``,
    ``lambda_d``) to arrays of shape (samples, size).
    """

    config: Config
    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: int
    resolved: Resolved
    x0: np.ndarray
    metrics: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def status_text(self) -> str:
        return "ok" if self.ok else "; ".join(v for k, v in STATUS_TEXT.items() if self.status & k)


def simulate(config: Config, lib: Library | None = None) -> SimulationResult:
    """Simulate ``config`` with its generated library, entirely inside one C call.

    Parameters
    ----------
    config : Config
        From :func:`runtime.load_config`.
    lib : Library, optional
        A loaded library for ``config.structure``; loaded from ``build/`` if omitted.
    """
    lib = lib or Library(config.structure)
    sim = config.simulation
    n_samples = sim.n_steps + 1
    t = np.arange(n_samples) * sim.control_period
    ref = reference_array(config, t)
    layouts = lib.manifest.layouts
    r = layouts["reference"]
    na = len(config.alpha)
    x0 = consistent_initial_state(
        lib, np.array(config.plant), q_alpha=ref[0, r["qd"].offset:r["qd"].stop],
        dq_alpha=ref[0, r["dqd"].offset:r["dqd"].stop],
        q_sigma_guess=np.array(config.q_sigma_guess),
        lambda0=ref[0, r["lambda_d"].offset:r["lambda_d"].stop])
    res = resolve(config, lib, x0[:config.robot.n])
    status, log, _, _ = lib.simulate(n_samples, sim.substeps, x0, np.zeros(lib.manifest.n_xc), ref,
                                     res.p_plant, res.p_model, res.p_ctrl, res.p_sim)
    done = len(log)
    signals = {b.name: log[:, b.offset:b.stop] for b in layouts["log"].blocks}
    signals.update({b.name: ref[:done, b.offset:b.stop] for b in r.blocks})
    assert signals["qd"].shape[1] == na
    result = SimulationResult(config=config, t=t[:done], signals=signals, status=status,
                              resolved=res, x0=x0)
    result.metrics.update(metrics(result))
    return result

"""The closed-loop simulation: config -> library -> one C call -> arrays and metrics."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from codegen.config import Config
from runtime.errors import describe, fatal_mask, fault_for
from runtime.initial import consistent_initial_state
from runtime.library import Library, load
from runtime.metrics import metrics
from runtime.references import reference_array
from runtime.resolve import Resolved, resolve

# Plant substeps per C call: a few milliseconds, so Ctrl-C and progress act
# quickly and an interrupt loses at most one chunk, while the calls stay free.
CHUNK_WORK = 20_000


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run; ``result`` holds every sample computed before it."""

    def __init__(self, result: "SimulationResult"):
        super().__init__(f"interrupted at t={result.t[-1] if len(result.t) else 0:.6g} s")
        self.result = result


@dataclass(frozen=True)
class SimulationResult:
    """Arrays per control sample (rows) and the metrics of one run.

    ``signals`` maps the log layout's block names to arrays of shape (samples,
    size): the true plant's ``q``, ``dq``, ``theta``, ``dtheta``, ``lambda``;
    the commanded ``tau`` and the ``tau_applied`` by the actuators; the
    controller's ``theta_d``, ``rho``, ``beta``, ``e5``, ``e6`` and the
    velocities it used, ``dq_used`` and ``dtheta_used``; the true ``phi``; and
    what the sensors reported, ``q_meas`` ... ``lambda_meas``. The reference's
    ``qd``, ``dqd``, ``ddqd`` and ``lambda_d`` are there too.
    """

    config: Config
    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: int
    row_status: np.ndarray
    resolved: Resolved
    x0: np.ndarray
    metrics: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def ok(self) -> bool:
        """No fatal status: the run reached t_end (torque saturation is not fatal, and a
        lost contact only where the config says ``contact_lost = "warn"``)."""
        return not self.status & fatal_mask(self.config.simulation.stops_on_contact_loss)

    @property
    def status_text(self) -> str:
        return describe(self.status)


def run_start(config: Config, lib: Library, p_plant: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sample times, the reference rows and the plant's consistent start, shared by every loop."""
    t = np.arange(config.simulation.n_steps + 1) * config.simulation.control_period
    ref, q_sigma_guess = reference_array(config, t)
    r = lib.manifest.layouts["reference"]
    x0 = consistent_initial_state(
        lib, p_plant, q_alpha=ref[0, r["qd"].offset:r["qd"].stop],
        dq_alpha=ref[0, r["dqd"].offset:r["dqd"].stop], q_sigma_guess=q_sigma_guess,
        lambda0=ref[0, r["lambda_d"].offset:r["lambda_d"].stop])
    return t, ref, x0


def simulate(config: Config, lib: Library | None = None,
             progress: Callable[[int, int], None] | None = None, *,
             plant: np.ndarray | None = None, model: np.ndarray | None = None,
             controller: Resolved | None = None, sensor_seed: int | None = None,
             chunk: int | None = None) -> SimulationResult:
    """Simulate ``config`` with its generated library; the loop runs inside C.

    Parameters
    ----------
    config : Config
        From :func:`runtime.load_config`.
    lib : Library, optional
        A loaded library for ``config.structure``; by default the committed one,
        or one generated and built on first use (:func:`runtime.library.load`).
    progress : callable ``(done, total)``, optional
        Called after each chunk of samples.
    plant, model : array, optional
        True plant or model parameters replacing the config's (a robustness draw).
    controller : Resolved, optional
        A controller resolved before (model, gains, tuned PID), kept fixed
        instead of being resolved from ``config`` for this plant.
    sensor_seed : int, optional
        The sensor noise's seed instead of ``[sensors] seed``.
    chunk : int, optional
        Samples per C call (by default about CHUNK_WORK plant substeps); the
        result does not depend on it.

    Raises
    ------
    runtime.errors.ControllerFault
        On a fatal status; its ``result`` holds the run up to and including that sample.
    SimulationInterrupted
        On Ctrl-C; its ``result`` holds the samples computed so far.
    """
    lib = lib or load(config.structure)
    sim = config.simulation
    p_plant = np.array(config.plant if plant is None else plant, dtype=float)
    t, ref, x0 = run_start(config, lib, p_plant)
    n_samples = len(t)
    layouts = lib.manifest.layouts
    r = layouts["reference"]
    res = resolve(config, lib, x0[:config.robot.n], model) if controller is None else controller
    res = dataclasses.replace(res, p_plant=p_plant)
    logs, statuses, status = [], [], 0
    x, xk, hw = x0, np.zeros(layouts["state"].size), np.zeros(layouts["hardware_state"].size)
    seed = config.sensors.seed if sensor_seed is None else sensor_seed
    contact_fatal = config.simulation.stops_on_contact_loss
    fatal = fatal_mask(contact_fatal)
    interrupted = False
    try:
        chunk = chunk or max(1, CHUNK_WORK // sim.substeps)
        for start in range(0, n_samples, chunk):
            stop = min(start + chunk, n_samples)
            status, log, row_status, x, xk, hw = lib.simulate(
                stop - start, sim.substeps, x, xk, hw, ref[start:stop],
                res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw, k0=start, seed=seed)
            logs.append(log)
            statuses.append(row_status)
            if progress:
                progress(stop, n_samples)
            if status & fatal:
                break
    except KeyboardInterrupt:
        interrupted = True
    log = np.concatenate(logs) if logs else np.zeros((0, layouts["log"].size))
    row_status = np.concatenate(statuses) if statuses else np.zeros(0, dtype=np.intc)
    done = len(log)
    signals = {b.name: log[:, b.offset:b.stop] for b in layouts["log"].blocks}
    signals.update({b.name: ref[:done, b.offset:b.stop] for b in r.blocks})
    result = SimulationResult(config=config, t=t[:done], signals=signals,
                              status=int(np.bitwise_or.reduce(row_status)) | status if done else status,
                              row_status=row_status, resolved=res, x0=x0)
    result.metrics.update(metrics(result))
    if interrupted:
        raise SimulationInterrupted(result)
    fault = fault_for(result.status, t=float(result.t[-1]) if done else 0.0,
                      values=_last_values(result), result=result, contact_fatal=contact_fatal)
    if fault is not None:
        raise fault
    return result


def _last_values(result: SimulationResult) -> str:
    if not len(result.t):
        return ""
    return (f"q={np.round(result['q'][-1], 6).tolist()}, theta={np.round(result['theta'][-1], 6).tolist()}, "
            f"lambda={np.round(result['lambda'][-1], 6).tolist()}")

"""The closed-loop simulation: config -> library -> one C call -> arrays and metrics."""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from codegen.config import Config, StartTorque
from runtime import contact, interrupts
from runtime.errors import DIAG_UNWRITTEN, InputError, describe, fatal_mask, fault_for, guard_detail
from runtime.initial import consistent_initial_state, residual, tolerance
from runtime.library import Library, load
from runtime.metrics import Accumulator
from runtime.references import reference_array
from runtime.resolve import Resolved, resolve

# Plant substeps per C call: a few milliseconds, so Ctrl-C and progress act
# quickly between chunks, while the calls stay free.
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
    ``qd``, ``dqd``, ``ddqd`` and ``lambda_d`` are there too. A plant with a
    contact model adds ``slip``, ``friction`` and ``in_contact``
    (:func:`runtime.contact.log_signals`); its ``phi`` is the penetration.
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


def run_start(config: Config, lib: Library, p_plant: np.ndarray, t: np.ndarray | None = None,
              penetration: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sample times, the reference rows and the plant's consistent start, shared by every loop.

    ``t`` defaults to every sample of the run; the start needs only its first. A start on its
    surface is pressed to ``penetration`` (per row), by default a compliant surface's static depth.
    """
    if t is None:
        t = np.arange(config.simulation.n_steps + 1) * config.simulation.control_period
    ref, q_sigma_guess = reference_array(config, t)
    r = lib.manifest.layouts["reference"]
    lambda0 = ref[0, r["lambda_d"].offset:r["lambda_d"].stop]
    if config.approach is not None:  # at rest in the motors, on the free-space reference, off the surface
        q0, dq0 = (ref[0, r[k].offset:r[k].stop] for k in ("qf", "dqf"))
        theta0 = lib.static_theta(q0, dq0, np.zeros(config.robot.m), p_plant)[0].copy()
        return t, ref, np.concatenate([q0, dq0, theta0, dq0])
    x0 = consistent_initial_state(
        lib, p_plant, q_alpha=ref[0, r["qd"].offset:r["qd"].stop],
        dq_alpha=ref[0, r["dqd"].offset:r["dqd"].stop], q_sigma_guess=q_sigma_guess,
        lambda0=lambda0,
        penetration=contact.static_penetration(config, lambda0) if penetration is None else penetration)
    return t, ref, x0


def initial_controller_state(config: Config, lib: Library, x0: np.ndarray, p_plant: np.ndarray) -> np.ndarray:
    """The controller state at the first sample: zero (``P_init``), or with ``[control]
    start_torque = "held"`` what ``P_init_held`` writes for the torque the true plant's drives
    hold at x0, (2) with theta'' = 0 (whatever held the robot before the law took over)."""
    lay = lib.manifest.layouts["state"]
    xk = np.zeros(lay.size)
    if config.control.start_torque is StartTorque.HELD:
        n = config.robot.n
        q, theta, dtheta = x0[:n], x0[2 * n:3 * n], x0[3 * n:4 * n]
        K, _, F = lib.joint_diagonals(p_plant)
        xk[lay["tau_prev"].offset:lay["tau_prev"].stop] = F * dtheta - K * (q - theta)
        xk[lay["held"].offset] = 1.0
    return xk


def controller_at_start(config: Config, lib: Library) -> tuple[np.ndarray, Resolved]:
    """The plant's consistent start and the controller resolved there (PID tuned on the model),
    for a loop that runs the controller itself, without simulating."""
    _, _, x0 = run_start(config, lib, np.array(config.plant), np.zeros(1))
    return x0, resolve(config, lib, x0[:config.robot.n])


def available_memory() -> float:
    """Bytes this process may still allocate, by the kernel's MemAvailable."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))


def memory_estimate(config: Config, lib: Library, decimate: int = 1) -> tuple[int, float]:
    """The rows a run keeps and the bytes it needs at its peak.

    The kept rows (log, reference, time and status) are held twice while the
    chunks are joined, and once more while an output is formatted. A reference
    solved on the contact surface (``sigma = "auto"``) is computed for every
    sample, kept or not.
    """
    lay = lib.manifest.layouts
    n_samples = config.simulation.n_steps + 1
    rows = -(-n_samples // decimate) + 1
    per_row = 8 * (lay["log"].size + lay["reference"].size + 2)
    on_surface = config.drivers == config.alpha and config.approach is None
    solved = 0 if on_surface else 4 * 8 * n_samples * (lay["reference"].size + config.robot.n)
    return rows, 3.0 * rows * per_row + solved


class RunTooLarge(InputError):
    """A run whose kept samples would not fit in memory; the message says how to make it fit."""


def check_memory(config: Config, lib: Library, decimate: int = 1) -> None:
    """Refuse, before allocating, a run that cannot fit in the memory available.

    Raises
    ------
    RunTooLarge
        Naming the estimate, what is available and the ways out.
    """
    rows, need = memory_estimate(config, lib, decimate)
    free = available_memory()
    if need > free:
        sim = config.simulation
        factor = math.ceil(2 * decimate * need / free)  # to half of what is free: room for the rest
        raise RunTooLarge(
            f"{config.path.name}: [simulation] t_end = {sim.t_end:g} s keeps {rows:,} samples and needs about "
            f"{need / 2**30:.3g} GiB, more than the {free / 2**30:.3g} GiB available; keep fewer rows with "
            f"--decimate {factor} (metrics still use every sample) or shorten t_end")


def simulate(config: Config, lib: Library | None = None,
             progress: Callable[[int, int], None] | None = None, *,
             p_plant: np.ndarray | None = None, p_model: np.ndarray | None = None,
             sensor_seed: int | None = None,
             chunk: int | None = None, decimate: int = 1, fuse: bool = True) -> SimulationResult:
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
    p_plant, p_model : array, optional
        The true plant's or the controller's model's parameter vector, replacing
        the config's (a robustness draw).
    sensor_seed : int, optional
        The sensor noise's seed instead of ``[sensors] seed``.
    chunk : int, optional
        Samples per C call (by default about CHUNK_WORK plant substeps); the
        result does not depend on it.
    decimate : int, optional
        Keep every ``decimate``-th sample (and the last one) in the result's
        arrays. The metrics are computed on every sample all the same.
    fuse : bool, optional
        With ideal hardware, run each sample as one generated function (the
        default); ``False`` takes it apart into the plant's output, the law and
        RK4. The bits are the same (:meth:`runtime.library.Library.simulate`).

    Raises
    ------
    RunTooLarge
        If the kept samples would not fit in memory (checked before allocating).
    runtime.errors.ControllerFault
        On a fatal status; its ``result`` holds the run up to and including that sample.
    SimulationInterrupted
        On Ctrl-C; its ``result`` holds the samples computed so far.
    """
    if isinstance(decimate, bool) or not isinstance(decimate, int) or decimate < 1:
        raise ValueError(f"decimate must be an integer >= 1, got {decimate!r}")
    lib = lib or load(config.structure)
    check_memory(config, lib, decimate)
    sim = config.simulation
    p_plant = np.array(config.plant if p_plant is None else p_plant, dtype=float)
    n_samples = sim.n_steps + 1
    # A sinusoid reference is evaluated chunk by chunk, so a long decimated run never
    # holds it whole; a motion solved on the surface is solved once, for every sample.
    solved = config.drivers != config.alpha or config.approach is not None
    _, ref_all, x0 = run_start(config, lib, p_plant, None if solved else np.zeros(1))

    def rows_of(start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(start, stop) * sim.control_period
        return t, ref_all[start:stop] if solved else reference_array(config, t)[0]

    layouts = lib.manifest.layouts
    res = dataclasses.replace(resolve(config, lib, x0[:config.robot.n], p_model), p_plant=p_plant)
    contact.check(config, lib, p_plant, res.p_sim)
    kept: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    acc = Accumulator(config)
    status, any_status = 0, 0
    x, xk, hw = x0, initial_controller_state(config, lib, x0, p_plant), np.zeros(layouts["hardware_state"].size)
    seed = config.sensors.seed if sensor_seed is None else sensor_seed
    contact_fatal = config.simulation.stops_on_contact_loss
    fatal = fatal_mask(contact_fatal)
    chunk = chunk or max(1, CHUNK_WORK // sim.substeps)
    with interrupts.deferred() as interrupt:
        for start in range(0, n_samples, chunk):
            stop = min(start + chunk, n_samples)
            t, ref = rows_of(start, stop)
            status, log, row_status, x, xk, hw = lib.simulate(
                stop - start, sim.substeps, x, xk, hw, ref, res.p_plant, res.p_model, res.p_ctrl,
                res.p_sim, res.p_hw, k0=start, seed=seed, fuse=fuse)
            done = len(log)
            t, ref = t[:done], ref[:done]
            extra = contact.log_signals(lib, log, res.p_plant, res.p_sim)
            acc.add(t, {**log_signals(layouts, log, ref), **extra}, row_status)
            any_status |= status | (int(np.bitwise_or.reduce(row_status)) if done else 0)
            final = bool(status & fatal) or interrupt.requested or stop == n_samples
            keep = (np.arange(start, start + done) % decimate) == 0
            if done and final:
                keep[-1] = True  # the last sample computed is always kept
            kept.append((t[keep], log[keep], ref[keep], row_status[keep], {k: v[keep] for k, v in extra.items()}))
            if progress:
                progress(stop, n_samples)
            if final:
                break
    # The first chunk always runs (a run has at least two samples), so kept is never empty.
    t, log, ref, row_status = (np.concatenate([k[i] for k in kept]) for i in range(4))
    signals = log_signals(layouts, log, ref)
    signals.update({name: np.concatenate([k[4][name] for k in kept]) for name in kept[0][4]})
    result = SimulationResult(config=config, t=t, signals=signals,
                              status=any_status, row_status=row_status, resolved=res, x0=x0)
    result.metrics.update(acc.metrics())
    result.metrics.update(start_metrics(config, lib, p_plant, x0, ref_all[0]))
    if interrupt.requested:
        raise SimulationInterrupted(result)
    fault = fault_for(result.status, t=float(result.t[-1]) if len(t) else 0.0,
                      values=fault_values(lib, res, log[-1], int(row_status[-1])) if len(t) else "",
                      result=result, contact_fatal=contact_fatal)
    if fault is not None:
        raise fault
    return result


def start_metrics(config: Config, lib: Library, p_plant: np.ndarray, x0: np.ndarray, reference: np.ndarray,
                  depth: np.ndarray | None = None) -> dict[str, float]:
    """A start on its surface: how far off it Newton left it (``start_residual``, |phi - depth|,
    the depth a compliant surface's static one unless given) and what that was judged against."""
    if config.approach is not None:
        return {}
    if depth is None:
        lam = lib.manifest.layouts["reference"]["lambda_d"]
        depth = contact.static_penetration(config, reference[lam.offset:lam.stop])
    return {"start_residual": residual(lib, p_plant, x0, depth), "start_residual_tolerance": tolerance(p_plant)}


def log_signals(layouts, log: np.ndarray, ref: np.ndarray) -> dict[str, np.ndarray]:
    """The log's and the reference's blocks by name, as views into their rows."""
    signals = {b.name: log[:, b.offset:b.stop] for b in layouts["log"].blocks}
    signals.update({b.name: ref[:, b.offset:b.stop] for b in layouts["reference"].blocks})
    return signals


def fault_values(lib: Library, res: Resolved, row: np.ndarray, status: int) -> str:
    """What a stopped sample's message shows, from its log ``row``: the guards that fired with
    their values (the model's from the row's guard block, the true plant's from its output
    at the row's state), then q, theta and lambda."""
    lay = lib.manifest.layouts
    n_x = lib.manifest.n_x
    block, log = lay["control"]["guard"], lay["log"]
    guard = res.p_ctrl[block.offset:block.stop]
    written = not status & DIAG_UNWRITTEN
    model = row[log["guard"].offset:log["guard"].stop] if written else None
    x = row[log["q"].offset:log["q"].offset + n_x]
    plant = lib.plant_output(x, res.p_plant, res.p_sim)[2] if np.all(np.isfinite(x)) else None
    detail = guard_detail(status, guard, model, plant)
    return ((f"{detail}; " if detail else "")
            + ", ".join(f"{name}={np.round(row[log[name].offset:log[name].stop], 6).tolist()}"
                        for name in ("q", "theta", "lambda")))

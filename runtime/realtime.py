"""The controller against a wall clock: a fixed-rate loop with deadline statistics and an overrun policy.

:func:`run` is the loop for any robot: ``read()`` returns the measurement,
``write(tau)`` sends the torque, and the generated controller runs in between,
once per period. Each cycle sleeps to an absolute deadline (``clock_nanosleep``
with ``TIMER_ABSTIME`` on ``CLOCK_MONOTONIC``, optionally the last microseconds
busy-waited), so the period does not drift with the work done.

A cycle misses its deadline when its torque is ready only after the next
period has begun. Policy "hold" (libfranka's) then sends the last torque that
was on time; after ``max_misses`` consecutive misses, or at once with policy
"stop", the loop sends zero torque and stops, with status "deadline". Every
miss is recorded. The garbage collector is off during the loop, and a cycle
allocates nothing that outlives it.

:class:`SimulatedRobot` is the simulated pair: the generated plant stepped once
per cycle through the config's sensors and actuators (``P_robot_read`` and
``P_robot_write``, the two halves of ``P_simulate``), so a run without a miss
gives ``simulate``'s trajectory bit for bit.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from codegen.config import Config
from codegen.status import Status
from runtime import contact
from runtime.controller import Controller
from runtime.errors import DIAG_UNWRITTEN, ControllerFault, fatal_mask, fault_for
from runtime.library import Library
from runtime.resolve import Resolved
from runtime.loop import RunTooLarge, SimulationResult, available_memory, fault_values, log_signals, start_metrics

POLICIES = ("hold", "stop")
CLOCK_MONOTONIC, TIMER_ABSTIME, PR_SET_TIMERSLACK = 1, 1, 29
HISTOGRAM_US = 200  # 1 us bins up to here; beyond, the overflow count


def check_memory(config: Config, lib: Library, cycles: int) -> None:
    """Refuse, before allocating, a loop whose record cannot fit in the memory available: per cycle
    the reference and log rows and the timings, held about three times over while the outputs are
    written.

    Raises
    ------
    RunTooLarge
        Naming the estimate, what is available and the way out.
    """
    lay = lib.manifest.layouts
    need = 3.0 * cycles * 8 * (lay["log"].size + lay["reference"].size + 4)
    free = available_memory()
    if need > free:
        raise RunTooLarge(f"{config.path.name}: {cycles:,} cycles need about {need / 2**30:.3g} GiB, more than the "
                          f"{free / 2**30:.3g} GiB available; shorten --duration or lower --rate")


@lru_cache(maxsize=1)
def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class Clock:
    """CLOCK_MONOTONIC in ns, and a sleep to an absolute time on it (Linux)."""

    def __init__(self) -> None:
        libc = _libc()
        # A normal thread's timers may fire up to 50 us late by default (timer slack): ask for 1 ns.
        libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(1), ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0))
        self._sleep = libc.clock_nanosleep
        self._sleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
        self._ts = _Timespec()
        self._ts_p = ctypes.pointer(self._ts)
        self.now = time.monotonic_ns  # the same clock: CLOCK_MONOTONIC

    def sleep_until(self, t_ns: int) -> None:
        self._ts.tv_sec, self._ts.tv_nsec = divmod(t_ns, 1_000_000_000)
        while self._sleep(CLOCK_MONOTONIC, TIMER_ABSTIME, self._ts_p, None) == 4:  # EINTR: sleep on
            pass


def prepare(priority: int | None = None, cpu: int | None = None, lock_memory: bool = False) -> list[str]:
    """SCHED_FIFO at ``priority``, CPU affinity and mlockall, where permitted; one line for each refused."""
    notes = []
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except (OSError, ValueError) as exc:
            notes.append(f"--cpu {cpu}: refused here ({exc}); running on any CPU")
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, ValueError) as exc:
            notes.append(f"--priority {priority}: SCHED_FIFO refused here ({exc}); running at normal priority")
    if lock_memory:
        if _libc().mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
            notes.append(f"mlockall: not permitted here ({os.strerror(ctypes.get_errno())}); memory may be paged")
    return notes


@dataclass
class Loop:
    """What :func:`run` measured: per cycle, wake-up latency and compute time (us) and misses."""

    rate: float
    latency_us: np.ndarray
    compute_us: np.ndarray
    missed: np.ndarray
    cycles: int = 0
    status: str = "ok"
    detail: str = ""
    notes: list[str] = field(default_factory=list)

    def statistics(self) -> dict:
        """realtime.json: cycles, latency and compute percentiles, histogram, misses."""
        def spread(a: np.ndarray) -> dict[str, float]:
            if not a.size:
                return {}
            p = np.percentile(a, [50, 99, 99.9])
            return {"min": float(a.min()), "mean": float(a.mean()), "p50": float(p[0]), "p99": float(p[1]),
                    "p99.9": float(p[2]), "max": float(a.max())}

        n = self.cycles
        lat, comp, missed = self.latency_us[:n], self.compute_us[:n], self.missed[:n]
        counts, _ = np.histogram(lat, bins=HISTOGRAM_US, range=(0, HISTOGRAM_US))
        run = longest = 0
        for m in missed:
            run = run + 1 if m else 0
            longest = max(longest, run)
        first = np.flatnonzero(missed)[:20]
        return {"rate_hz": self.rate, "cycles": n, "status": self.status, "detail": self.detail,
                "wakeup_latency_us": spread(lat), "compute_us": spread(comp),
                "latency_histogram_us": {"bin_width": 1.0, "counts": counts.tolist(),
                                         "overflow": int(np.count_nonzero(lat >= HISTOGRAM_US))},
                "missed_deadlines": int(missed.sum()),
                "missed_fraction": float(missed.mean()) if n else float("nan"),
                "first_missed_cycles": first.tolist(), "longest_consecutive_misses": longest,
                "notes": self.notes}


def run(controller: Controller, read: Callable[[], np.ndarray], write: Callable[[np.ndarray], None],
        reference: np.ndarray, rate: float, duration: float, *, policy: str = "hold", max_misses: int = 20,
        spin_us: float = 0.0, clock: Clock | None = None) -> Loop:
    """Run ``controller`` at ``rate`` Hz for ``duration`` s between ``read`` and ``write``.

    Parameters
    ----------
    controller : runtime.controller.Controller
        The generated ``P_step`` on preallocated buffers.
    read, write : callable
        ``read()`` returns the measurement (the generated layout "measurement");
        ``write(tau)`` sends the torque. Either may raise
        :class:`runtime.errors.ControllerFault` to stop the loop.
    reference : array, shape (cycles, NREF)
        The reference row of every cycle.
    policy : {"hold", "stop"}
        On a missed deadline: send the last torque that was on time, or stop.
    max_misses : int
        Consecutive misses after which "hold" stops too.
    spin_us : float
        Busy-wait this long before each deadline instead of sleeping (sharper, costs a core).
    clock : Clock, optional
        Anything with ``now()`` (ns) and ``sleep_until(ns)``; CLOCK_MONOTONIC by default.

    Returns
    -------
    Loop
        The per-cycle timings; ``status`` is "ok", "deadline" or the fault's name.
    """
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    n = int(round(rate * duration))
    if n < 1 or len(reference) < n:
        raise ValueError(f"{n} cycles need as many reference rows, got {len(reference)}")
    period = int(round(1e9 / rate))
    spin = int(spin_us * 1e3)
    loop = Loop(rate=rate, latency_us=np.zeros(n), compute_us=np.zeros(n), missed=np.zeros(n, dtype=bool))
    zero = np.zeros_like(controller.tau)
    last = np.zeros_like(controller.tau)
    clock = clock or Clock()
    collecting = gc.isenabled()
    gc.disable()
    consecutive = 0
    try:
        start = clock.now() + period
        for k in range(n):
            deadline = start + k * period
            clock.sleep_until(deadline - spin)
            while clock.now() < deadline:
                pass
            woke = clock.now()
            try:
                tau = controller.step(read(), reference[k])
            except ControllerFault as fault:
                loop.cycles, loop.status, loop.detail = k + 1, type(fault).__name__, str(fault)
                _safe_stop(write, zero)
                break
            done = clock.now()
            loop.latency_us[k] = (woke - deadline) * 1e-3
            loop.compute_us[k] = (done - woke) * 1e-3
            late = done > deadline + period
            if late:
                loop.missed[k] = True
                consecutive += 1
                if policy == "stop" or consecutive >= max_misses:
                    loop.cycles, loop.status = k + 1, "deadline"
                    loop.detail = f"{consecutive} consecutive missed deadline(s) at cycle {k}"
                    _safe_stop(write, zero)
                    break
            else:
                consecutive = 0
                last[:] = tau
            try:
                write(last)
            except ControllerFault as fault:
                loop.cycles, loop.status, loop.detail = k + 1, type(fault).__name__, str(fault)
                break
        else:
            loop.cycles = n
    finally:
        if collecting:
            gc.enable()
    return loop


def _safe_stop(write, zero) -> None:
    """Zero torque as the last command; a robot that already faulted has nothing more to take."""
    try:
        write(zero)
    except ControllerFault:
        pass


class SimulatedRobot:
    """The config's plant, sensors and actuators, one control period per ``write``.

    A plant of another simulator's overrides ``_plant_read`` and ``_plant_write``
    (:class:`runtime.mjplant.MujocoRobot`); the logging and the status are this class's.

    ``read`` and ``write`` log each cycle as ``simulate`` does (true signals,
    command, the controller's diagnostics, phi, applied torque, measurements),
    so :meth:`result` is a :class:`runtime.loop.SimulationResult`.
    """

    def __init__(self, config: Config, lib: Library, resolved: Resolved, controller: Controller,
                 x0: np.ndarray, reference: np.ndarray, seed: int):
        lay = lib.manifest.layouts
        self.config, self.lib, self.res, self.controller = config, lib, resolved, controller
        self.reference, self.x0 = reference, x0
        n_rows = len(reference)
        self.log = np.zeros((n_rows, lay["log"].size))
        self.row_status = np.zeros(n_rows, dtype=np.intc)
        self.x = np.array(x0, dtype=float)
        self.hw = np.zeros(lay["hardware_state"].size)
        self.truth = np.zeros(lay["measurement"].size)
        self.meas = np.zeros(lay["measurement"].size)
        self.phi = np.zeros(config.robot.m)
        self.applied = np.zeros(config.robot.n)
        self.first = ctypes.c_int()
        self.plant_status = 0
        self.k = 0
        self.fatal = fatal_mask(config.simulation.stops_on_contact_loss)
        f = lib._lib
        self._read, self._write = getattr(f, f"{lib.name}_robot_read"), getattr(f, f"{lib.name}_robot_write")
        vp = ctypes.c_void_p
        self._read.argtypes = [ctypes.c_longlong, ctypes.c_ulonglong] + [vp] * 9 + [ctypes.POINTER(ctypes.c_int)]
        self._write.argtypes = [ctypes.c_longlong, ctypes.c_int] + [vp] * 7
        self._read.restype = self._write.restype = ctypes.c_int
        ptr = [a.ctypes.data_as(ctypes.c_void_p) for a in (self.x, self.hw, resolved.p_plant, resolved.p_sim,
                                                          resolved.p_hw, resolved.p_ctrl, self.truth, self.meas,
                                                          self.phi, self.applied)]
        x, hw, pp, ps, ph, pc, truth, meas, phi, applied = ptr
        self._read_args = (seed, x, hw, pp, ps, ph, pc, truth, meas, phi, ctypes.pointer(self.first))
        self._write_args = (x, hw, pp, ps, ph, applied)
        self._substeps = config.simulation.substeps
        lg = lay["log"]
        self._q, self._tau, self._diag = lg["q"].offset, lg["tau"].offset, lg["theta_d"].offset
        self._phi, self._applied, self._meas = lg["phi"].offset, lg["tau_applied"].offset, lg["q_meas"].offset
        self._n_meas, self._n_diag = lay["measurement"].size, lay["diagnostics"].size

    def _plant_read(self) -> int:
        """truth, meas, phi and first at cycle k, through the sensors; the plant's status bits."""
        return self._read(self.k, *self._read_args)

    def _plant_write(self, tau: np.ndarray) -> None:
        """tau through the actuators into applied, then one control period of the plant."""
        # An address, not tau.ctypes.data_as: that builds a reference cycle per call, and the loop runs without gc.
        self._write(self._substeps, self.first.value, tau.ctypes.data, *self._write_args)

    def read(self) -> np.ndarray:
        self.plant_status = self._plant_read()
        row = self.log[self.k]
        row[self._q:self._q + self._n_meas] = self.truth
        row[self._phi:self._phi + self.phi.size] = self.phi
        row[self._meas:self._meas + self._n_meas] = self.meas
        return self.meas

    def write(self, tau: np.ndarray) -> None:
        c = self.controller
        # The step flags the measured lambda; the simulation judges contact by the true one, except
        # before contact (the step's APPROACH bit), as P_simulate's judged().
        plant = self.plant_status & ~int(Status.CONTACT_LOST) if c.status & Status.APPROACH else self.plant_status
        status = (c.status & ~int(Status.CONTACT_LOST)) | plant
        self._plant_write(tau)
        row = self.log[self.k]
        row[self._tau:self._tau + tau.size] = tau
        if not c.status & DIAG_UNWRITTEN:
            row[self._diag:self._diag + self._n_diag] = c.diag
        row[self._applied:self._applied + tau.size] = self.applied
        self.row_status[self.k] = status
        self.k += 1
        if status & self.fatal:
            t = (self.k - 1) * self.config.simulation.control_period
            raise fault_for(status, t=t, values=fault_values(self.lib, self.res, row, status),
                            contact_fatal=self.config.simulation.stops_on_contact_loss)

    def result(self) -> SimulationResult:
        """The cycles run so far, as a simulation result (metrics included)."""
        from runtime.metrics import metrics

        done = self.k
        t = np.arange(done) * self.config.simulation.control_period
        log, ref = self.log[:done], self.reference[:done]
        signals = {**log_signals(self.lib.manifest.layouts, log, ref),
                   **contact.log_signals(self.lib, log, self.res.p_plant, self.res.p_sim)}
        result = SimulationResult(config=self.config, t=t, signals=signals,
                                  status=int(np.bitwise_or.reduce(self.row_status[:done])) if done else 0,
                                  row_status=self.row_status[:done], resolved=self.res, x0=self.x0)
        result.metrics.update(metrics(result))
        result.metrics.update(self._start_metrics())
        return result

    def _start_metrics(self) -> dict[str, float]:
        return start_metrics(self.config, self.lib, self.res.p_plant, self.x0, self.reference[0])


def plot(stats: dict, loops: dict[str, dict], path) -> None:
    """Wake-up latency histograms, one curve per loop (e.g. the Python loop and the C-only one)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from runtime.outputs import label_axes, save_figure

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for name, st in {"Python loop": stats, **{f"{st.get('loop', '')} loop ({k})": st for k, st in loops.items()}}.items():
        h = st["latency_histogram_us"]
        counts = np.array(h["counts"], dtype=float)
        lat = st["wakeup_latency_us"]
        ax.step(np.arange(counts.size) * h["bin_width"], np.maximum(counts, 0.5), where="post",
                label=f"{name}: p99 {lat.get('p99', float('nan')):.1f} us, max {lat.get('max', float('nan')):.0f} us, "
                      f"{st['missed_deadlines']} missed, {h['overflow']} over {counts.size} us")
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.5)
    label_axes(ax, "wake-up latency (us), 1 us bins", "cycles",
               f"{stats['cycles']} cycles at {stats['rate_hz']:g} Hz")
    save_figure(fig, path)

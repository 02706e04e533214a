"""``modes``: the closed loop linearised at a static contact, through the generated library.

The loop is held at its reference's start (q_alpha^d, lambda^d constant) until it
settles, and then one control period of ``P_simulate`` (plant, actuators,
sensors, their delays and the controller with its estimator) is a map
y_{k+1} = F(y_k) of the whole state: the plant's [q; q'; theta; theta'], the
controller's dynamic states (force controller, estimator, integral, last torque,
lambda filter) and the simulated hardware's (applied torque, the sensors' delay
line). Its Jacobian, by central differences through the compiled C, has
eigenvalues z; each is a mode of rate s = ln(z) / T (1/s): Re s < 0 decays, > 0
grows, and |Im s| / 2 pi is its frequency. On a rigid surface q and q' are
perturbed along the surface only (the null space of J^T), so that no mode is
the constraint's own stabilisation.

Noise, bias and quantisation are switched off for the linearisation: they make
the map non-differentiable, and delays, lags and the estimator stay in.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space

from codegen.config import Config, ContactLost
from runtime.errors import FATAL, InputError, describe, fault_for
from runtime.library import Library
from runtime.loop import initial_controller_state, run_start
from runtime.resolve import resolve

SETTLE = 2.0          # s held at the start's reference before the linearisation
STEP = 1e-7           # the central differences' step, in each state's own unit
# Controller states that are no dynamics of the loop: flags, clocks and the start's captured errors.
INERT = ("started", "t", "offset", "held", "tau_offset", "phase", "count", "t_free", "offset_free", "z_free")


@dataclass(frozen=True)
class Linearisation:
    """The one-period map's Jacobian ``A`` in reduced coordinates, the basis ``B`` that maps them
    to the full state y = [x; controller state; hardware state], the settled ``y0`` it was taken
    at, the control ``period`` (s), the plant state's size ``n_x``, and the reduced coordinates
    ``keep`` that act on the loop (:func:`_influential`), and when it was taken."""

    A: np.ndarray
    B: np.ndarray
    y0: np.ndarray
    period: float
    n_x: int
    keep: np.ndarray
    settled: float  # s held before the linearisation
    note: str = ""  # why it was taken earlier than asked (the loop stopped), or nothing


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of the one-period map: its rate (1/s, > 0 grows), frequency (Hz) and the
    joints (1-based) whose q or theta carry it, with their shares of the largest."""

    rate: float
    frequency: float
    joints: tuple[tuple[int, float], ...]

    @property
    def grows(self) -> bool:
        return self.rate > 0


def _held(config: Config) -> Config:
    """``config`` with noise, bias and quantisation off, every sensor's delay kept, and a pulling
    wall only noted: the linearisation holds the constraint as the model does, two-sided."""
    sensors = config.sensors
    quiet = {f.name: (None if getattr(sensors, f.name) is None else
                      dataclasses.replace(getattr(sensors, f.name), noise=0.0, bias=0.0, quantum=0.0))
             for f in dataclasses.fields(sensors) if f.name != "seed"}
    sim = dataclasses.replace(config.simulation, contact_lost=ContactLost.WARN)
    return dataclasses.replace(config, sensors=dataclasses.replace(sensors, **quiet), simulation=sim)


def linearise(config: Config, lib: Library, settle: float = SETTLE) -> Linearisation:
    """The Jacobian of the one-period map at the loop settled for ``settle`` s (:class:`Linearisation`).

    A loop that stops while it settles (it diverges) is linearised a tenth of the way to the
    stop instead, and ``note`` says so.

    Raises
    ------
    runtime.errors.InputError
        For a task that starts in free space (there is no static contact to linearise at).
    runtime.errors.ControllerFault
        If the loop stops even within that tenth.
    """
    if config.approach is not None:
        raise InputError(f"{config.path.name}: modes linearises a task at rest in contact; this one starts "
                         "in free space ([reference.approach])")
    config = _held(config)
    sim = config.simulation
    period = sim.control_period
    lay = lib.manifest.layouts
    p_plant = np.array(config.plant)
    _, ref_rows, x0 = run_start(config, lib, p_plant, np.zeros(1))
    res = resolve(config, lib, x0[:config.robot.n])
    samples = max(1, int(round(settle / period)))
    n_xk, n_hw = lay["state"].size, lay["hardware_state"].size

    def held(k: int):
        return lib.simulate(k, sim.substeps, x0, initial_controller_state(config, lib, x0, p_plant), np.zeros(n_hw),
                            np.repeat(ref_rows[:1], k, axis=0),
                            res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw)

    status, log, _, x, xk, hw = held(samples)
    note = ""
    if status & FATAL:
        # A loop that diverges has no rest to settle at: linearise where it still was near its
        # start, a tenth of the way to the stop, whose modes say why it left.
        stopped, why = len(log) * period, describe(int(status) & FATAL)
        samples = max(1, len(log) // 10)
        status, _, _, x, xk, hw = held(samples)
        fault = fault_for(status, t=samples * period)
        if fault is not None:
            raise fault
        note = f"the loop stopped at t={stopped:.4g} s ({why}); linearised at t={samples * period:.4g} s, before it"
    n, n_x = config.robot.n, lib.manifest.n_x
    y0 = np.concatenate([x, xk, hw])

    def F(y: np.ndarray) -> np.ndarray:
        out = lib.simulate(1, sim.substeps, y[:n_x], y[n_x:n_x + n_xk], y[n_x + n_xk:], ref_rows[:1],
                           res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw, k0=samples)
        return np.concatenate(out[3:6])

    columns = []
    rigid = config.contact_model is None or not any(config.contact_model.compliant)
    if rigid:  # q and q' along the surface: J^T dq = 0 (the rows a compliant surface lacks are all rigid here)
        N = null_space(lib.phi_J(x[:n], p_plant)[1].T)
        for block in (0, n):
            for c in N.T:
                e = np.zeros(y0.size)
                e[block:block + n] = c
                columns.append(e)
        first = 2 * n
    else:
        first = 0
    for i in range(first, n_x):
        columns.append(np.eye(y0.size)[i])
    for b in lay["state"].blocks:
        if b.name not in INERT:
            columns += [np.eye(y0.size)[n_x + i] for i in range(b.offset, b.stop)]
    for b in lay["hardware_state"].blocks:
        if b.name != "filled":
            columns += [np.eye(y0.size)[n_x + n_xk + i] for i in range(b.offset, b.stop)]
    B = np.column_stack(columns)
    scale = np.maximum(1.0, np.abs(B.T @ y0))
    A = np.column_stack([np.linalg.lstsq(B, (F(y0 + STEP * s * b) - F(y0 - STEP * s * b)) / (2 * STEP * s),
                                         rcond=None)[0] for b, s in zip(B.T, scale)])
    return Linearisation(A=A, B=B, y0=y0, period=period, n_x=n_x, keep=_influential(A), settled=samples * period,
                         note=note)


def _influential(A: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The coordinates that act on another one: a state that acts on no other (an unused
    estimator, an undelayed sensor's history) only carries itself, and is no mode of the loop.
    Dropping one may leave another acting on nothing but it, so the pruning repeats."""
    keep = np.arange(len(A))
    while True:
        S = np.abs(A[np.ix_(keep, keep)])
        np.fill_diagonal(S, 0.0)
        acts = S.max(axis=0) > tol * max(1.0, S.max())
        if acts.all():
            return keep
        keep = keep[acts]


def modes(lin: Linearisation, n: int) -> list[Mode]:
    """The modes of ``lin`` (an ``n``-joint arm's), slowest (largest rate) first; eigenvalues at 0
    (no dynamics, such as a delay line's unused slots) are left out."""
    A, B, period = lin.A[np.ix_(lin.keep, lin.keep)], lin.B[:, lin.keep], lin.period
    z, V = np.linalg.eig(A)
    out = []
    for zi, vi in zip(z, V.T):
        if abs(zi) < 1e-9:
            continue
        s = np.log(zi) / period
        full = B @ vi
        weight = np.abs(full[:n]) + np.abs(full[2 * n:3 * n])
        top = weight.max()
        joints = tuple((j + 1, float(w / top)) for j, w in sorted(enumerate(weight), key=lambda jw: -jw[1])
                       if top > 0 and w >= 0.3 * top)
        out.append(Mode(rate=float(s.real), frequency=float(abs(s.imag) / (2 * np.pi)), joints=joints))
    # A complex pair is one mode: keep the one of positive frequency (and each real one).
    unique, seen = [], set()
    for mode in sorted(out, key=lambda md: -md.rate):
        key = (round(mode.rate, 6), round(mode.frequency, 6))
        if key not in seen:
            seen.add(key)
            unique.append(mode)
    return unique


def table(found: list[Mode], count: int) -> list[str]:
    """The ``count`` slowest modes and every growing one, one line each."""
    shown = [md for md in found if md.grows] + [md for md in found if not md.grows][:count]
    lines = [f"{'rate 1/s':>12} {'frequency Hz':>13} {'time constant s':>16}  joints (share)"]
    for md in shown:
        tau = f"{-1 / md.rate:.3g}" if md.rate < 0 else "grows"
        joints = ", ".join(f"{j} ({w:.0%})" for j, w in md.joints) or "none (controller or sensor states)"
        lines.append(f"{md.rate:>12.4g} {md.frequency:>13.4g} {tau:>16}  {joints}")
    return lines


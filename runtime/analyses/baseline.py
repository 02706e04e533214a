"""The rigid-joint baseline (:mod:`codegen.baseline`) in closed loop, for comparisons.

The loop is one CasADi ``mapaccum`` over ``CHUNK`` control periods, emitted as
C and compiled once into ``build/cache/rigid-<hash>/``, keyed by a hash of
the C text (generate, build, load: three small steps). It is a research tool,
not firmware, so it is not committed to ``generated/``.
"""

from __future__ import annotations

import hashlib
import tempfile
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.baseline import closed_loop_step, rigid_layout, rigid_log_layout
from codegen.config import Config, RigidBaseline, model_parameters
from codegen.status import Status
from codegen.functions import SymbolicModel
from runtime import paths
from runtime.build import compile_shared
from runtime.errors import InputError, NonFiniteState
from runtime.library import Library, load
from runtime.metrics import metrics
from runtime.outputs import atomic_path
from runtime.resolve import pack, simulation_vector
from runtime.loop import SimulationResult, run_start

CHUNK = 1000  # control periods per call of the compiled loop


def p_rigid(baseline: RigidBaseline, n: int, m: int, dt: float) -> np.ndarray:
    """The baseline's gain vector (:func:`codegen.baseline.rigid_layout`) from its config."""
    na = n - m
    w, z = baseline.omega, baseline.zeta
    return pack(rigid_layout(n, m), Kp=[w**2] * na, Kd=[2 * z * w] * na,
                Kpf=[baseline.kpf] * m, Kif=[baseline.kif] * m, dt=dt)


@cache
def compiled_loop(lib: Library, substeps: int) -> ca.Function:
    """The rigid closed loop over CHUNK periods, compiled on first use and cached on disk."""
    model = SymbolicModel.of(lib.structure)
    loop = closed_loop_step(model, substeps).mapaccum("rigid_loop", CHUNK, [0, 1], [0, 1])
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("rigid_loop.c")
        cg.add(loop)
        cg.generate(tmp + "/")
        source = (Path(tmp) / "rigid_loop.c").read_text()
    where = paths.cache_dir() / f"rigid-{hashlib.sha256(source.encode()).hexdigest()[:16]}"
    so = where / "rigid_loop.so"
    if not so.exists():
        where.mkdir(parents=True, exist_ok=True)
        # Sweep workers may compile at once: the source and the library each land atomically.
        with atomic_path(where / "rigid_loop.c") as tmp:
            tmp.write_text(source)
        compile_shared([where / "rigid_loop.c"], so, ["-O2"])
    return ca.external(loop.name(), str(so))


def simulate_rigid(config: Config, lib: Library | None = None, *, p_plant: np.ndarray | None = None,
                   p_model: np.ndarray | None = None):
    """Simulate ``config`` under the rigid baseline (gains from ``[baseline]``) instead of the robust law.

    The plant, start, references and metrics are those of :func:`runtime.loop.simulate`.

    Raises
    ------
    runtime.errors.ControllerFault
        When the plant state goes non-finite (the baseline diverged); the result
        holds the run up to there.
    """
    if config.approach is not None:
        raise InputError(f"{config.path.name}: the rigid-joint baseline starts on the surface; this config "
                         "has [reference.approach]")
    lib = lib or load(config.structure)
    mf, sim = lib.manifest, config.simulation
    n, m = mf.n, mf.m
    p_plant = np.array(config.plant if p_plant is None else p_plant, dtype=float)
    t, ref, x0 = run_start(config, lib, p_plant)
    n_samples = len(t)
    p_model = model_parameters(config) if p_model is None else np.asarray(p_model, dtype=float)
    p_sim = simulation_vector(config, mf.layouts["simulation"])
    gains = p_rigid(config.baseline, n, m, sim.control_period)
    loop = compiled_loop(lib, sim.substeps)
    x, xi = x0, np.zeros(m)
    rows = []
    status = 0
    pad = -n_samples % CHUNK
    ref_padded = np.vstack([ref, np.repeat(ref[-1:], pad, axis=0)])
    for k in range(0, n_samples, CHUNK):
        # mapaccum returns every period's accumulator: the last column carries on.
        x_all, xi_all, block = loop(x, xi, ref_padded[k:k + CHUNK].T, p_plant, p_model, gains, p_sim)
        block = np.array(block).T
        bad = ~np.all(np.isfinite(block), axis=1)
        if bad.any():
            rows.append(block[:int(np.argmax(bad))])
            status = Status.NONFINITE_STATE
            break
        rows.append(block)
        x, xi = np.array(x_all)[:, -1], np.array(xi_all)[:, -1]
    log = np.vstack(rows)[:n_samples]
    done = len(log)
    signals = {b.name: log[:, b.offset:b.stop] for b in rigid_log_layout(n, m).blocks}
    signals.update({b.name: ref[:done, b.offset:b.stop] for b in mf.layouts["reference"].blocks})
    result = SimulationResult(config=config, t=t[:done], signals=signals, status=status,
                              row_status=np.zeros(done, dtype=np.intc), resolved=None, x0=x0)
    result.metrics.update(metrics(result))
    if status:
        stop = float(t[max(done - 1, 0)])
        # Not the robust law's advice (rho^2/eps): this controller ignores the elastic joints.
        raise NonFiniteState(f"{NonFiniteState.condition} under the rigid-joint baseline at t={stop:.6g} s; "
                             "its link-side feedback destabilises the elastic joints (see docs/how-to/campaigns.md)",
                             status, stop, result)
    return result

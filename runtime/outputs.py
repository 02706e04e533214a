"""Write a run's public outputs: trajectory.csv (or .npz), run.json, metrics.json, figure.png.

Every file is written to a temporary name in the same directory and renamed
into place, so an interrupted run never leaves a half-written file that looks
whole. :func:`write_run` writes a run's files as one transaction: into a
staging directory first, then all renamed into place together.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
from contextlib import contextmanager
import dataclasses
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from runtime import interrupts
from runtime.loop import SimulationResult

# orjson's module init crashes the process (SIGSEGV) when a KeyboardInterrupt is raised inside
# it, as when a Ctrl-C lands while it imports uuid. Imported here, with a Ctrl-C held until
# the import is done, and not inside a write, where a Ctrl-C is expected.
with interrupts.atomic():
    import orjson

FORMATS = ("csv", "npz")
# Rows write_csv formats at a time: some 10 MB of text.
CSV_BLOCK_ROWS = 20_000
# Enough %g digits for any double to read back bit-identical (the fallback of write_csv).
LOSSLESS_DIGITS = 17


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path that replaces ``path`` only if the block completes."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp makes the file private; results should read like any other file.
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def csv_columns(result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """The public trajectory.csv columns, in order, with their data."""
    cfg = result.config
    n, m = cfg.robot.n, cfg.robot.m
    cols: list[tuple[str, np.ndarray]] = [("t", result.t)]
    for name, key, count in (("q", "q", n), ("dq", "dq", n), ("theta", "theta", n),
                             ("dtheta", "dtheta", n), ("lambda", "lambda", m), ("tau", "tau", n)):
        cols += [(f"{name}{i + 1}", result[key][:, i]) for i in range(count)]
    for key in ("qd", "dqd", "ddqd"):
        cols += [(f"{key}{j + 1}", result[key][:, i]) for i, j in enumerate(cfg.alpha)]
    cols += [(f"lambda_d{i + 1}", result["lambda_d"][:, i]) for i in range(m)]
    cols += [(f"rho{i + 1}", result["rho"][:, i]) for i in range(3)]
    cols += [(f"phi{i + 1}", result["phi"][:, i]) for i in range(m)]
    # Beyond the public columns: the desired motor angles of (18) and (47), and
    # each sample's status bits (0 = ok; see docs/how-to/status-bits.md).
    cols += [(f"thetad{i + 1}", result["theta_d"][:, i]) for i in range(n)]
    # A robot with actuators and sensors of its own: what the motors applied, what the
    # sensors reported (those it has), and the velocities the controller estimated.
    if cfg.actuators is not None:
        cols += [(f"tau_applied{i + 1}", result["tau_applied"][:, i]) for i in range(n)]
    if not cfg.sensors.ideal:
        for name, sensor, count in cfg.sensors.channels(n, m):
            if sensor is not None:
                cols += [(f"{name}{i + 1}_meas", result[f"{name}_meas"][:, i]) for i in range(count)]
    if cfg.estimator is not None:
        cols += [(f"{name}{i + 1}_est", result[f"{name}_used"][:, i]) for name in ("dq", "dtheta") for i in range(n)]
    # A plant with a contact model: each row's slip speed, tangential force and contact flag
    # (its penetration is phi, its normal force lambda).
    if "slip" in result.signals:
        cols += [(f"{name}{i + 1}", result[name][:, i]) for name in ("slip", "friction", "in_contact")
                 for i in range(m)]
    cols += [("status", result.row_status)]
    return cols


def lossless_rows(data: np.ndarray) -> bytes:
    """The rows of a finite 2-D array as CSV lines, each number in the shortest form that reads
    back bit-identical. orjson formats them in compiled code (Ryu), about 6 times faster than
    numpy's %.17g (0.3 s against 1.9 s for a 10 s run); its JSON rows become CSV lines."""
    if not len(data):
        return b""
    text = orjson.dumps(np.ascontiguousarray(data, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY)
    return text[2:-2].replace(b"],[", b"\n") + b"\n"


def write_csv(result: SimulationResult, path: Path, digits: int | None = None) -> None:
    """The columns of :func:`csv_columns`: lossless by default, or with ``digits`` significant digits.

    Lossless is :func:`lossless_rows` where every value is finite, and ``%.17g``
    where one is not (orjson would write NaN as null).
    """
    cols = csv_columns(result)
    data = np.column_stack([c for _, c in cols])
    header = ",".join(n for n, _ in cols)
    with atomic_path(path) as tmp:
        if digits is None and np.isfinite(data).all():
            # Block by block: a long run's rows formatted at once took three times its CSV in
            # memory, and orjson, whose buffer cannot grow when memory is short, crashes
            # (SIGSEGV) where it should raise MemoryError.
            with open(tmp, "wb") as f:
                f.write(header.encode() + b"\n")
                for start in range(0, len(data), CSV_BLOCK_ROWS):
                    f.write(lossless_rows(data[start:start + CSV_BLOCK_ROWS]))
        else:
            np.savetxt(tmp, data, delimiter=",", header=header, comments="",
                       fmt=f"%.{digits or LOSSLESS_DIGITS}g")


def write_npz(result: SimulationResult, path: Path) -> None:
    """The columns of :func:`csv_columns`, one array each under its CSV name, lossless."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **dict(csv_columns(result)))


@dataclass(frozen=True)
class Written:
    """What :func:`write_run` left in the output directory."""

    files: tuple[str, ...]    # the names now in place, in the order written
    interrupted: bool         # Ctrl-C came while writing (the files were finished all the same)
    abandoned_at: str | None  # a second Ctrl-C came while writing this file: nothing was replaced
    removed: tuple[str, ...] = ()  # an earlier run's files this one did not write, removed with the renames
    leftovers: tuple[str, ...] = ()  # killed runs' private directories, removed first


# Every file a run may write into its directory: a run's own set replaces the whole set.
RUN_FILES = ("trajectory.csv", "trajectory.npz", "metrics.json", "figure.png", "run.json")
# The private directories of a run being written (write_run) and of its figure (runtime.painter).
PRIVATE = (".staging-", ".figure-")


def private_dir(out: Path, prefix: str) -> Path:
    """A run's private directory in ``out``, named with its process id, so that a later run can tell
    a killed run's leftovers (:func:`remove_leftovers`) from a live one's."""
    return Path(tempfile.mkdtemp(dir=out, prefix=f"{prefix}{os.getpid()}-"))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's: alive
        return True
    return True


def remove_leftovers(out: Path) -> tuple[str, ...]:
    """Remove the private directories that killed runs left in ``out``: those whose process is gone
    (and those of an older version, which named no process)."""
    removed = []
    for d in sorted(p for prefix in PRIVATE for p in out.glob(f"{prefix}*") if p.is_dir()):
        pid = d.name.split("-")[1]
        if not (pid.isdigit() and _alive(int(pid))):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d.name)
    return tuple(removed)


def write_run(out: Path, steps: list[tuple[str, Callable[[Path], None]]],
              last: tuple[str, Callable[[Path, "Written"], None]]) -> Written:
    """Write a run's files as one transaction, so an interrupt never mixes old and new files.

    Each step ``(name, write)`` writes ``name`` at the path it is given, in a
    staging directory inside ``out``; ``last`` (run.json) is written after them
    and told what was written. A first Ctrl-C lets the files finish (a notice says
    so); a second abandons them all and leaves ``out`` as it was. Then every file
    is renamed into place together.
    """
    leftovers = remove_leftovers(out)
    stage = private_dir(out, ".staging-")
    names: list[str] = []
    current = None
    try:
        with interrupts.deferred(second=True, notice="finishing the output files; press Ctrl-C again "
                                 "to abandon them (the output directory is then left as it was)") as request:
            for name, write in steps:
                current = name
                write(stage / name)
                names.append(name)
            current = last[0]
            written = Written(files=tuple(names + [last[0]]), interrupted=request.requested, abandoned_at=None)
            last[1](stage / last[0], written)
        with interrupts.deferred() as late:  # the renames are quick: let them all happen
            for name in written.files:
                os.replace(stage / name, out / name)
            removed = tuple(name for name in RUN_FILES if name not in written.files and (out / name).exists())
            for name in removed:  # an earlier run's, which this one did not write: they would read as its own
                (out / name).unlink()
        return dataclasses.replace(written, interrupted=written.interrupted or late.requested, removed=removed,
                                   leftovers=leftovers)
    except KeyboardInterrupt:
        return Written(files=(), interrupted=True, abandoned_at=current, leftovers=leftovers)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("casadi", "numpy", "scipy", "control", "matplotlib", "fjr-codegen"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def run_record(result: SimulationResult, library_path: Path, model_hash: str) -> dict:
    """Everything resolved for a run: parameters, split, gains, settings, versions."""
    cfg, res = result.config, result.resolved
    c, sim = cfg.control, cfg.simulation
    names = cfg.robot.param_names
    force: dict = {"A": res.force[0].tolist(), "B": res.force[1].tolist(),
                   "C": res.force[2].tolist(), "D": res.force[3].tolist()}
    if res.pid is not None:
        force["pid"] = [g._asdict() for g in res.pid]
        force["settling_time"] = getattr(cfg.force, "settling_time", None)
        force["pole_ratio"] = getattr(cfg.force, "pole_ratio", None)
        force["discretization"] = cfg.force.discretization.value
    if res.loops is not None:
        force["linear_loops"] = [vars(lp) for lp in res.loops]
    return {
        "config": str(cfg.path),
        "robot": cfg.robot.name,
        "status": result.status_text,
        "status_bits": int(result.status),
        "samples": len(result.t),
        "t_last": float(result.t[-1]) if len(result.t) else None,
        "plant": dict(zip(names, map(float, res.p_plant))),
        "model": dict(zip(names, map(float, res.p_model))),
        "mismatch": cfg.mismatch,
        "seed": cfg.seed,
        "model_source": cfg.model_text,
        "alpha": [j + 1 for j in cfg.alpha],
        "sigma": [j + 1 for j in cfg.sigma],
        "K1": list(c.K1), "K2": list(c.K2), "K3": list(c.K3), "K4": list(c.K4), "K5": list(c.K5),
        "eps": list(c.eps),
        "rho": {f"rho{i + 1}": dict(zip(("const", "r1", "e3", "e4", "dq"), map(float, c.rho[i])))
                for i in range(3)},
        "Q1": c.Q1.tolist(),
        "P1": res.P1.tolist(),
        "force_controller": force,
        "simulation": {"t_end": sim.t_end, "control_period": sim.control_period,
                       "substeps": sim.substeps, "plant_step": sim.h,
                       "baumgarte": list(sim.baumgarte), "metrics_from": sim.metrics_from,
                       "integrator": "RK4, index-reduced [M J; J^T 0] with Baumgarte terms"},
        "initial_state": result.x0.tolist(),
        "library": {"path": str(library_path), "model_hash": model_hash},
        "versions": _versions(),
    }


def label_axes(ax, xlabel: str, ylabel: str, title: str | None = None, **legend) -> None:
    """The house style of an axes: labels, an optional title, a light grid on every tick, and a
    legend (``legend`` as for ``ax.legend``; small type by default)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(**{"fontsize": 8, **legend})


def save_figure(fig, path: Path, dpi: int = 100, margins: dict | None = None) -> None:
    """A matplotlib figure laid out, written to ``path`` as PNG (whole or not at all), and closed.

    ``margins`` (``fig.subplots_adjust``'s) place a fixed grid at once; by default
    ``tight_layout`` measures every label first, which costs more than drawing.
    """
    import matplotlib.pyplot as plt

    if margins is None:
        fig.tight_layout()
    else:
        fig.subplots_adjust(**margins)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def write_json(obj: dict, path: Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=float) + "\n")

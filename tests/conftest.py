"""Shared fixtures: the shipped paper config, its library, and random inputs in the envelope."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.config import load_config
from codegen.functions import SymbolicModel
from runtime.library import Library

pytest_plugins = ["skips"]  # FJR_NO_SKIPS=1: a skip fails (CI)

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper_fig4.toml"
HARDWARE = ROOT / "configs" / "paper_fig4_hardware.toml"


def need(tool: str, package: str):
    """Skip where ``tool`` is missing, naming the Debian package (a failure under FJR_NO_SKIPS=1)."""
    return pytest.mark.skipif(shutil.which(tool) is None, reason=f"{tool} missing: apt-get install {package}")


@pytest.fixture(scope="session")
def config():
    return load_config(PAPER)


@pytest.fixture(scope="session")
def hardware():
    return load_config(HARDWARE)


@pytest.fixture(scope="session")
def lib(config):
    return Library(config.structure)


@pytest.fixture(scope="session")
def model(config):
    return SymbolicModel.of(config.structure)


@pytest.fixture(scope="session")
def paper_result(config, lib):
    from runtime.loop import simulate
    return simulate(config, lib)


class Envelope:
    """Random inputs around the paper scenario's working envelope."""

    def __init__(self, config, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.plant = np.array(config.plant)

    def params(self) -> np.ndarray:
        return self.plant * self.rng.uniform(0.8, 1.2, self.plant.size)

    def state(self) -> np.ndarray:
        q = np.array([self.rng.uniform(0.2, 0.6), self.rng.uniform(1.5, 2.1)])
        dq = self.rng.uniform(-1, 1, 2)
        theta = q + self.rng.uniform(-0.6, 0.6, 2)
        dtheta = self.rng.uniform(-2, 2, 2)
        return np.concatenate([q, dq, theta, dtheta])

    def measurement(self) -> np.ndarray:
        return np.concatenate([self.state(), [self.rng.uniform(0, 15)]])

    def reference(self) -> np.ndarray:
        return np.array([self.rng.uniform(0.3, 0.5), self.rng.uniform(-0.2, 0.2),
                         self.rng.uniform(-0.2, 0.2), self.rng.uniform(2, 12)])

    def p_ctrl(self, layout) -> np.ndarray:
        from runtime.resolve import P1, pack
        r = self.rng
        K1, K2 = r.uniform(2, 20, 1), r.uniform(2, 20, 1)
        A = r.normal(size=(2, 2))
        Q1 = A @ A.T + np.eye(2)
        rho = np.zeros((3, 5))
        rho[:, 0] = r.uniform(0, 20, 3)
        rho[0, [1, 4]] = r.uniform(0, 2, 2)
        rho[1, [1, 2, 4]] = r.uniform(0, 2, 3)
        rho[2, 1:] = r.uniform(0, 2, 4)
        return pack(layout, K1=K1, K2=K2, K3=r.uniform(2, 20, 1), K4=r.uniform(2, 20, 1),
                    K5=r.uniform(1, 100, 1), eps=r.uniform(0.05, 1, 3), rho=rho, P1=P1(K1, K2, Q1),
                    Ac=r.uniform(-1, 1, (2, 2)), Bc=r.uniform(-1, 1, (2, 1)),
                    Cc=r.uniform(-1, 1, (1, 2)), Dc=r.uniform(-1, 1, (1, 1)),
                    guard=[r.uniform(0, 1e-3), r.uniform(0, 1e-6), r.choice([0.0, r.uniform(0.05, 1.0)]),
                           r.uniform(0, 0.9), r.uniform(0, 1)],
                    tau_max=np.where(r.random(2) < 0.5, np.inf, r.uniform(5, 50, 2)),
                    L_aw=r.uniform(-1, 1, (2, 1)), xc_start=r.uniform(-1, 1, (2, 1)),
                    period=r.uniform(1e-5, 1e-3), start_time=r.uniform(0.1, 1.0), estimator=[0.0, 0.0, 1.0, 0.0],
                    KI=r.choice([0.0, r.uniform(0, 50)], 1), feedforward=r.choice([0.0, 1.0, r.uniform(0, 1)], 1))

    def controller_state(self, layout, xc: np.ndarray, z: np.ndarray | None = None, **extra) -> np.ndarray:
        """A controller state past its start (the paper's law): force-controller state ``xc``,
        integral of e1 ``z`` (zeros by default), and offsets and estimator states that must
        then have no effect; ``extra`` the blocks a structure adds (``lambda_f``)."""
        from runtime.resolve import pack
        r = self.rng
        return pack(layout, xc=xc, started=1.0, t=10.0, offset=r.uniform(-1, 1, layout["offset"].size),
                    pos_hat=r.uniform(-1, 1, 4), vel_hat=r.uniform(-1, 1, 4), tau_prev=r.uniform(-5, 5, 2),
                    z=np.zeros(layout["z"].size) if z is None else z, held=r.choice([0.0, 1.0]),
                    tau_offset=r.uniform(-5, 5, layout["tau_offset"].size), **extra)

    def any_controller_state(self, layout) -> np.ndarray:
        """Any controller state at all, first sample or not, for parity between builds."""
        v = self.rng.uniform(-1, 1, layout.size)
        v[layout["started"].offset] = self.rng.choice([0.0, 1.0])
        v[layout["t"].offset] = self.rng.uniform(0, 1)
        v[layout["held"].offset] = self.rng.choice([0.0, 1.0])
        return v

    def p_sim(self) -> np.ndarray:
        return np.array([self.rng.uniform(1e-5, 1e-3), self.rng.uniform(0, 30), self.rng.uniform(0, 30)])


@pytest.fixture
def envelope(config):
    return Envelope(config)


def _default_sigint() -> None:
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_runtime(args, launch=("-m", "runtime"), **popen) -> subprocess.Popen:
    """``python -m runtime ARGS`` (or ``python *launch ARGS``) with text pipes, Ctrl-C-able however
    this suite was started: a shell runs a background job (``make test &`` in a script) with SIGINT
    ignored, the child would inherit that, and Python then keeps it ignored."""
    import sys
    return subprocess.Popen([sys.executable, *launch, *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint, **popen)


def stored_rows(table: Path) -> int:
    """Rows committed so far: a campaign store's (``*.sqlite``) or a CSV's under its header."""
    import sqlite3

    if not table.exists():
        return 0
    if table.suffix == ".sqlite":
        try:
            with sqlite3.connect(f"file:{table}?mode=ro", uri=True) as db:
                return db.execute("SELECT COUNT(*) FROM records").fetchone()[0]
        except sqlite3.OperationalError:  # created, its tables not yet
            return 0
    return max(0, len(table.read_text().splitlines()) - 1)


def interrupt_after_rows(args, table: Path, rows: int, timeout: float = 120,
                         sig: int | None = None) -> subprocess.CompletedProcess:
    """``python -m runtime ARGS`` in its own session, signalled as a terminal does (the whole
    process group, Dask workers too: SIGINT unless ``sig``) once ``table`` has ``rows`` rows."""
    import os
    import signal
    import time

    proc = start_runtime(args, start_new_session=True)
    end = time.time() + timeout
    while stored_rows(table) < rows and time.time() < end:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT if sig is None else sig)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


class PunctualClock:
    """A clock for runtime.realtime.run on which every cycle takes 1 us and wakes exactly on time:
    no deadline can be missed, however loaded the machine."""

    def __init__(self):
        self.t = 0

    def now(self):
        self.t += 1000
        return self.t

    def sleep_until(self, t_ns):
        self.t = max(self.t, t_ns)

"""A run's figure drawn by a forked child, while the parent simulates and writes the rest.

Importing matplotlib and drawing Fig. 4 take longer than the simulation and the
CSV together. The child is forked before the simulation, imports matplotlib and
warms it up during it; given the result, it draws while the parent writes
trajectory.csv. On a second core the figure then costs the user little.

The child ignores Ctrl-C: the parent decides what an interrupt means
(:func:`runtime.outputs.write_run`), and stops the child if it abandons the run.
Where ``fork`` is not available the figure is drawn in the parent, as before.
"""

from __future__ import annotations

import ctypes
import dataclasses
import multiprocessing
import os
import pickle
import shutil
import signal
import threading
import traceback
from pathlib import Path

from codegen.config import Config
from runtime.loop import SimulationResult
from runtime.outputs import private_dir

# The signals runtime.figure.plot_run reads: the child gets these only, a third of the log.
FIGURE_SIGNALS = ("q", "qd", "theta", "theta_d", "tau", "lambda", "lambda_d", "phi", "rho")
# A plant with a contact model's, where the run has them.
CONTACT_SIGNALS = ("slip", "friction")


class FigureError(RuntimeError):
    """The child failed to draw the figure (its traceback is the message)."""


def _die_with(parent: int) -> None:
    """End this process when ``parent`` dies, even by kill -9: on Linux the kernel sends it SIGKILL
    (PR_SET_PDEATHSIG). The fork gave the child the parent's end of the pipe too, so it would
    otherwise wait on it for good. Elsewhere the parent's close() is the only stop."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # not Linux
        return
    PR_SET_PDEATHSIG = 1
    prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the call took effect
        os._exit(0)


def _serve(conn, config: Config, parent: int) -> None:
    _die_with(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    from runtime import figure

    figure.warm_up()
    job = pickle.loads(conn.recv_bytes())
    if job is None:
        return
    result, path = job
    try:
        figure.plot_run(dataclasses.replace(result, config=config), Path(path))
        conn.send(None)
    except Exception:  # the parent reports it, with the rest of the run
        conn.send(traceback.format_exc())


class Painter:
    """Draws one run's figure: :meth:`start` it with the result, :meth:`finish` it into place.

    Use as a context manager; leaving it stops a child still at work and removes
    its unfinished file.
    """

    def __init__(self, config: Config) -> None:
        self._proc = self._conn = self._sender = None
        self._scratch: Path | None = None  # the child's private directory, inside the output directory
        self._result: SimulationResult | None = None
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        # SIGINT stays blocked from the fork until the child has chosen to ignore it.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._proc = ctx.Process(target=_serve, args=(child, config, os.getpid()), name="fjr-figure",
                                     daemon=True)
            self._proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        child.close()

    def __enter__(self) -> "Painter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self, result: SimulationResult, directory: Path) -> None:
        """Begin drawing ``result``'s figure, in a hidden directory in ``directory``."""
        if self._proc is None:
            self._result = result
            return
        self._scratch = private_dir(directory, ".figure-")
        # The child has the config already (from the fork; a planar robot's does not pickle).
        keep = [k for k in FIGURE_SIGNALS + CONTACT_SIGNALS if k in result.signals]
        slim = dataclasses.replace(result, config=None, signals={k: result.signals[k] for k in keep})
        self._send((slim, str(self._scratch / "figure.png")))

    def _send(self, job) -> None:
        # From a thread: the pipe takes the bytes as fast as the child reads them, and
        # the parent has the CSV to write meanwhile. (Pickling holds the GIL; writing does not.)
        payload = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)

        def send() -> None:
            try:
                self._conn.send_bytes(payload)
            except OSError:  # the child was stopped: close() says so
                pass

        self._sender = threading.Thread(target=send, name="fjr-figure-send", daemon=True)
        self._sender.start()

    def finish(self, path: Path) -> None:
        """Wait for the figure and move it to ``path``."""
        if self._proc is None:
            from runtime.figure import plot_run
            plot_run(self._result, path)
            return
        self._sender.join()
        try:
            failure = self._conn.recv()
        except EOFError:
            self._proc.join()
            failure = f"it ended with exit code {self._proc.exitcode} before it said"
        if failure is not None:
            raise FigureError(f"drawing the figure failed in its process:\n{failure}")
        os.replace(self._scratch / "figure.png", path)

    def close(self) -> None:
        """Stop the child, whether it has nothing to draw or is still drawing, and remove its directory."""
        try:
            if self._proc is not None:
                if self._scratch is None:
                    self._send(None)
                else:
                    self._proc.terminate()
                if self._sender is not None:
                    self._sender.join()
                self._proc.join()
                self._conn.close()
                self._proc = None
        finally:
            if self._scratch is not None:
                shutil.rmtree(self._scratch, ignore_errors=True)
                self._scratch = None

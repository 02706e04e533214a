"""The Dask client campaigns run on: a local cluster of worker processes, or a scheduler's address."""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager

from runtime import interrupts
from runtime.errors import InputError

SCHEDULER_TIMEOUT = "5s"



@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client on ``scheduler``, or on a local cluster of ``workers`` processes (all cores by default)."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered within {SCHEDULER_TIMEOUT} "
                             f"({type(exc).__name__}); check the address and that `dask scheduler` runs there"
                             ) from None
    else:
        # The workers inherit an ignored SIGINT, so a Ctrl-C at the terminal (sent to the whole
        # process group) reaches only this process, which stops the work in order.
        with interrupts.ignored():
            # silence_logs: a worker whose heartbeat races the cluster's close logs a traceback
            # (a test caught one in a few hundred closes). A failed draw is a row, and a lost
            # worker an exception of its future, so the workers' log adds nothing a user needs.
            # No dashboard, and the scheduler's HTTP server (health and metrics, which it starts all
            # the same) on a free port: on 8787 a second sweep on the machine printed Dask's
            # "Port 8787 is already in use" into the command's output.
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None, silence_logs=logging.CRITICAL,
                                   scheduler_kwargs={"dashboard_address": ":0"})
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

"""Ctrl-C as a request the code answers at a safe point, instead of an exception anywhere.

Inside :func:`deferred`, SIGINT sets ``requested``; the code checks it where
stopping loses nothing (between C calls, between files). With ``second``, a
second Ctrl-C raises KeyboardInterrupt at once, for a user who will not wait.
Off the main thread signals cannot be caught; there the flag stays down and
Ctrl-C reaches the main thread as usual. After :func:`route_sigterm`, a SIGTERM
(a scheduler's or a service manager's stop) is answered as a Ctrl-C is, and
:data:`terminated` remembers it, for the exit status.
"""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager
from typing import Iterator


terminated = False  # a SIGTERM came (route_sigterm): the command exits 143, not 130


def route_sigterm() -> None:
    """SIGTERM answered by whatever answers SIGINT at that moment (a deferred block's handler, or
    Python's KeyboardInterrupt), so that a stopped job saves what a Ctrl-C would save."""
    def handler(signum, frame):  # noqa: ARG001 - the signal module's signature
        global terminated
        terminated = True
        current = signal.getsignal(signal.SIGINT)
        if callable(current):
            current(signal.SIGINT, frame)
        elif current != signal.SIG_IGN:
            raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


class Request:
    """Whether Ctrl-C was pressed inside the block, and how often."""

    def __init__(self) -> None:
        self.count = 0

    @property
    def requested(self) -> bool:
        return self.count > 0


@contextmanager
def _sigint(handler) -> Iterator[None]:
    """``handler`` for SIGINT inside the block (off the main thread, where it cannot be set: unchanged)."""
    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def deferred(second: bool = False, notice: str = "") -> Iterator[Request]:
    """SIGINT only sets the returned flag; with ``second``, the second one raises KeyboardInterrupt.

    ``notice`` is printed to stderr on the first Ctrl-C (what happens now, how to abandon).
    """
    request = Request()

    def handler(signum, frame):  # noqa: ARG001 - the signal module's signature
        request.count += 1
        if second and request.count > 1:
            raise KeyboardInterrupt
        if notice and request.count == 1:
            print(notice, file=sys.stderr, flush=True)

    with _sigint(handler):
        yield request


@contextmanager
def atomic() -> Iterator[None]:
    """A block a Ctrl-C does not cut: one that comes inside it is raised as KeyboardInterrupt
    when the block ends (so it is neither half-done nor lost)."""
    with deferred() as request:
        yield
    if request.requested:
        raise KeyboardInterrupt


@contextmanager
def ignored() -> Iterator[None]:
    """SIGINT ignored inside the block, and in every process started inside it (they inherit it)."""
    with _sigint(signal.SIG_IGN):
        yield

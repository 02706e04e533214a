"""Ctrl-C at safe points: held inside a block, answered after it, and never lost."""

from __future__ import annotations

import os
import signal

import pytest

from conftest import PAPER
from runtime import interrupts


def _ctrl_c() -> None:
    os.kill(os.getpid(), signal.SIGINT)


@pytest.fixture(autouse=True)
def python_sigint():
    """Python's own SIGINT handler, whatever this process inherited (a shell's background job
    starts with SIGINT ignored, and Python then leaves it so)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_deferred_holds_the_signal_and_restores_the_handler():
    with interrupts.deferred() as request:
        _ctrl_c()
        after = True  # reached: the signal did not cut the block
    assert after and request.requested and request.count == 1
    with pytest.raises(KeyboardInterrupt):
        _ctrl_c()


def test_a_second_ctrl_c_abandons_a_block_that_allows_it():
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.deferred(second=True):
            _ctrl_c()
            reached.append(1)
            _ctrl_c()
            reached.append(2)
    assert reached == [1]


def test_atomic_finishes_the_block_then_raises():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.atomic():
            _ctrl_c()
            done.append("the rest of the block")
    assert done == ["the rest of the block"]
    with interrupts.atomic():
        done.append("no signal, no exception")


def test_a_ctrl_c_while_a_row_is_written_stops_the_sweep_after_that_row(tmp_path, monkeypatch):
    """The window the row's own deferral opens: a Ctrl-C there used to be swallowed, and the sweep ran on."""
    from runtime.analyses import store, sweep

    real_add = store.Store.add

    def add_then_ctrl_c(self, row):
        real_add(self, row)
        _ctrl_c()

    monkeypatch.setattr(store.Store, "add", add_then_ctrl_c)
    with pytest.raises(sweep.SweepInterrupted) as stop:
        sweep.run_sweep(str(PAPER), 3, 0.1, "uniform", 0, tmp_path, ["robust"], workers=1, progress=False)
    assert stop.value.saved == 1 and stop.value.total == 3
    assert len((tmp_path / "draws.csv").read_text().splitlines()) == 2  # the header and that one row

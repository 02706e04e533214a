"""runtime.painter: the figure drawn in a forked child, against the figure drawn in-process."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import dataclasses

import pytest

from codegen.config import load_config
from runtime import figure
from runtime.library import load
from runtime.loop import simulate
from runtime.painter import FigureError, Painter


ROOT = Path(__file__).resolve().parent.parent


def _hidden(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def test_the_child_draws_the_bits_plot_run_draws(paper_result, tmp_path):
    """Same result, same PNG: the child got the whole result, not a part or a stale copy."""
    figure.plot_run(paper_result, tmp_path / "here.png")
    # Forked with Python's own Ctrl-C handler, whatever this suite inherited (a background job
    # starts with SIGINT ignored, and a child would inherit that): the child must ignore it itself.
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with Painter(paper_result.config) as painter:
            painter.start(paper_result, tmp_path)
            os.kill(painter._proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the child too: it ignores it
            painter.finish(tmp_path / "there.png")
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert (tmp_path / "there.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert _hidden(tmp_path) == []


def test_a_painter_never_started_leaves_nothing_running(config, tmp_path):
    with Painter(config) as painter:
        proc = painter._proc
    assert not proc.is_alive() and proc.exitcode == 0


def test_an_abandoned_figure_stops_the_child_and_leaves_no_file(paper_result, tmp_path):
    with Painter(paper_result.config) as painter:
        proc = painter._proc
        painter.start(paper_result, tmp_path)
        assert _hidden(tmp_path) != []  # the child's directory, while it draws
    assert not proc.is_alive()
    assert list(tmp_path.iterdir()) == []


def test_a_failure_in_the_child_is_raised_with_its_traceback(paper_result, tmp_path, monkeypatch):
    def broken(result, path):
        raise ValueError("no axes today")

    monkeypatch.setattr(figure, "plot_run", broken)  # the fork copies the patched module
    with Painter(paper_result.config) as painter:
        painter.start(paper_result, tmp_path)
        with pytest.raises(FigureError, match="ValueError: no axes today"):
            painter.finish(tmp_path / "figure.png")
    assert list(tmp_path.iterdir()) == []


def test_a_planar_chain_whose_robot_does_not_pickle(tmp_path):
    """The child keeps the config it was forked with; only the arrays cross the pipe."""
    config = load_config(ROOT / "configs" / "three_link_wall.toml")
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, t_end=0.05))
    result = simulate(config, load(config.structure))
    figure.plot_run(result, tmp_path / "here.png")
    with Painter(config) as painter:
        painter.start(result, tmp_path)
        painter.finish(tmp_path / "there.png")
    assert (tmp_path / "there.png").read_bytes() == (tmp_path / "here.png").read_bytes()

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


def _children(pid: int) -> list[int]:
    """The live (not zombie) processes whose parent is ``pid``, from /proc."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # it ended while we looked
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc (Linux)")
def test_the_figure_process_dies_with_a_parent_killed_by_sigkill(tmp_path):
    """kill -9 on the CLI gives it no chance to stop its child: the kernel must (PR_SET_PDEATHSIG),
    or the child waits on its pipe for good."""
    import subprocess
    import sys
    import time

    longer = tmp_path / "longer.toml"
    longer.write_text((ROOT / "configs" / "paper_fig4.toml").read_text().replace("t_end = 10.0", "t_end = 600.0"))
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "simulate", str(longer), "--out", str(tmp_path / "o")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("simulating")  # the figure's child is forked before the loop
    end = time.time() + 60
    while not (children := _children(proc.pid)) and time.time() < end:
        time.sleep(0.05)
    assert len(children) == 1, children
    proc.kill()
    proc.communicate(timeout=60)
    end = time.time() + 30
    while _alive(children[0]) and time.time() < end:
        time.sleep(0.05)
    assert not _alive(children[0]), "the figure's process outlived its parent"

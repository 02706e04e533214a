"""Faults a careless or unlucky user meets, through the command line: each is one line and the
contract's exit status, found before the work it would waste, with nothing lost and nothing mixed.

The faults of one module are tested beside it: the campaign store's kills in test_store.py, the
cache's damage in test_library.py, SIGTERM in test_cli.py, the run directory in test_outputs.py
and the figure's process in test_painter.py. These are the ones that cross the command line.
"""

from __future__ import annotations

import errno
import signal
import subprocess
import sys

import pytest

from conftest import PAPER, ROOT, interrupt_after_rows, stored_rows


def _run(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def _one_line(proc, status: int, text: str) -> None:
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], proc.stderr


def test_an_out_that_cannot_be_written_is_refused_before_the_run(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    proc = _run("simulate", str(PAPER), "--out", str(blocker / "out"))
    _one_line(proc, 2, f"error: --out {blocker / 'out'}: cannot write there (Not a directory)")
    assert proc.stdout == ""  # refused before "simulating ..."


def test_a_decimation_beyond_the_run_is_refused_before_it(tmp_path):
    proc = _run("simulate", str(PAPER), "--out", str(tmp_path / "o"), "--decimate", str(10**23))
    _one_line(proc, 2, f"error: --decimate {10**23} is more than the run's 100000 steps")
    assert proc.stdout == ""


def test_realtime_reads_the_files_it_compares_with_before_its_loop(tmp_path):
    proc = _run("realtime", str(PAPER), "--rate", "10000", "--duration", "60", "--compare", str(tmp_path / "none.json"),
                "--out", str(tmp_path / "o"))
    _one_line(proc, 2, f"error: --compare {tmp_path / 'none.json'}: cannot be read as a realtime.json")
    assert proc.stdout == "" and not (tmp_path / "o" / "realtime.json").exists()


def test_realtime_refuses_a_loop_that_cannot_fit_in_memory(tmp_path):
    """--rate 1e9 --duration 1 grew to 23.5 GB until the kernel's OOM killer ended it."""
    proc = _run("realtime", str(PAPER), "--rate", "1e9", "--duration", "1", "--out", str(tmp_path / "o"))
    _one_line(proc, 2, "1,000,000,000 cycles need about")
    assert "GiB available; shorten --duration or lower --rate" in proc.stderr


def test_a_full_disk_names_the_file_keeps_the_verdict_and_leaves_the_directory(tmp_path, monkeypatch, capsys):
    import runtime.outputs as outputs
    import runtime.cli as cli

    out = tmp_path / "o"
    out.mkdir()
    (out / "metrics.json").write_text("the earlier run's")

    def full(result, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(outputs, "write_csv", full)
    assert cli.main(["simulate", str(PAPER), "--out", str(out), "--no-figure"]) == 1
    captured = capsys.readouterr()
    assert "verdict: PASS, all 4 targets met" in captured.out  # the answer, although nothing could be saved
    assert captured.err.strip().splitlines() == [
        f"stopped: cannot write {out / 'trajectory.csv'} (No space left on device); {out}/ is as it was before "
        "this run"]
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert (out / "metrics.json").read_text() == "the earlier run's"


def _table(path):
    return sorted(path.read_text().splitlines())


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_sweep_killed_mid_run_resumes_to_the_uninterrupted_table(tmp_path, sig):
    """kill -9 leaves no chance to write anything but the rows already committed; SIGTERM exits 143."""
    args = ["sweep", str(PAPER), "--draws", "12", "--workers", "1"]
    clean = _run(*args, "--out", str(tmp_path / "clean"))
    assert clean.returncode in (0, 3), clean.stderr
    out = tmp_path / "killed"
    proc = interrupt_after_rows([*args, "--out", str(out)], out / "draws.sqlite", 3, sig=sig)
    assert proc.returncode == (-9 if sig == signal.SIGKILL else 143), proc.stderr
    assert 3 <= stored_rows(out / "draws.sqlite") < 12
    resumed = _run(*args, "--resume", "--out", str(out))
    assert resumed.returncode == clean.returncode, resumed.stderr
    assert _table(out / "draws.csv") == _table(tmp_path / "clean" / "draws.csv")

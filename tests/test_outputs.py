"""Output files: the lossless CSV rows, and its %.17g fallback where a value is not finite."""

from __future__ import annotations

import dataclasses

import numpy as np

from conftest import start_runtime
from runtime import outputs
from runtime.outputs import csv_columns, lossless_rows, write_csv

# Values where a short form is easy to get wrong: subnormals, the extremes, signed zero,
# integers written as floats, decimal fractions, and each step next to one.
HARD = np.array([5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -0.0, 0.0, 1.0, 32.0, 1e16, 1e-7,
                 0.1, 0.2 + 0.1, 1 / 3, np.pi, -2.5e-5, 123456789012345.67])


def _read(blob: bytes) -> np.ndarray:
    return np.loadtxt(blob.decode().splitlines(), delimiter=",", ndmin=2)


def test_the_lossless_rows_read_back_bit_identical():
    rng = np.random.default_rng(7)
    data = np.vstack([HARD, np.nextafter(HARD, 0.0), np.nextafter(HARD, 1.0),
                      rng.standard_normal((50, HARD.size)) * 10.0 ** rng.integers(-300, 300, (50, HARD.size))])
    back = _read(lossless_rows(data))
    assert back.shape == data.shape
    assert np.array_equal(back.view(np.int64), data.view(np.int64))  # bit for bit, the sign of zero too
    assert lossless_rows(np.zeros((0, 3))) == b""
    assert lossless_rows(np.array([[1.0, 2.0]])) == b"1.0,2.0\n"


def test_the_csv_is_written_in_blocks_that_join_to_the_whole(paper_result, tmp_path, monkeypatch):
    """Three blocks, the last one short: the file is the one-piece CSV, and no formatting call ever
    held more than a block."""
    whole = np.column_stack([c for _, c in csv_columns(paper_result)])
    header = ",".join(n for n, _ in csv_columns(paper_result)).encode() + b"\n"
    block = len(whole) // 3 + 1
    assert len(whole) % block != 0
    sizes = []

    def counted(data):
        sizes.append(len(data))
        return lossless_rows(data)

    monkeypatch.setattr(outputs, "CSV_BLOCK_ROWS", block)
    monkeypatch.setattr(outputs, "lossless_rows", counted)
    write_csv(paper_result, tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_bytes() == header + lossless_rows(whole)
    assert len(sizes) == 3 and max(sizes) == block and sum(sizes) == len(whole)


def test_a_non_finite_value_falls_back_to_17_digits_and_stays_lossless(paper_result, tmp_path):
    signals = dict(paper_result.signals)
    lam = signals["lambda"].copy()
    lam[3, 0] = np.nan
    signals["lambda"] = lam
    result = dataclasses.replace(paper_result, signals=signals)
    write_csv(result, tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    header = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",")
    expected = np.column_stack([c for _, c in csv_columns(result)])
    assert header == [n for n, _ in csv_columns(result)]
    np.testing.assert_array_equal(data, expected)  # NaN where NaN, every other value exact
    assert np.isnan(data[3, header.index("lambda1")])


def _write(out, names):
    """write_run with a step per name that writes the name into its file."""
    from runtime.outputs import write_run

    steps = [(n, lambda p, n=n: p.write_text(n)) for n in names]
    return write_run(out, steps, ("run.json", lambda p, written: p.write_text(",".join(written.files))))


def test_a_run_that_writes_fewer_files_leaves_only_its_own(tmp_path):
    """--no-figure or --format npz after a full run: the earlier figure and CSV would read as this run's."""
    _write(tmp_path, ["trajectory.csv", "metrics.json", "figure.png"])
    mine = tmp_path / "my_notes.txt"
    mine.write_text("the user's own")
    written = _write(tmp_path, ["trajectory.npz", "metrics.json"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json", "my_notes.txt", "run.json", "trajectory.npz"]
    assert written.removed == ("trajectory.csv", "figure.png")
    assert mine.read_text() == "the user's own"  # only a run's own file names are replaced


def test_what_killed_runs_left_is_removed_and_a_live_runs_is_kept(tmp_path):
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    gone = int(dead.stdout)  # a process id that has ended (and, on a busy machine, is unlikely to be reused yet)
    for name in (f".staging-{gone}-a1b2", f".figure-{gone}-c3d4", ".staging-x9y8z7", f".figure-{os.getpid()}-e5f6"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "partial.csv").write_text("1,2,3\n")
    written = _write(tmp_path, ["metrics.json"])
    assert written.leftovers == tuple(sorted((f".figure-{gone}-c3d4", f".staging-{gone}-a1b2", ".staging-x9y8z7")))
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == [f".figure-{os.getpid()}-e5f6"]


# A Ctrl-C at orjson's first import of a module of its own (uuid, datetime): inside its init,
# wherever the product imports it.
CTRL_C_IN_ORJSONS_INIT = """
import os, signal, sys
armed = False
def hook(event, args):
    global armed
    if event == "import" and args[0] == "orjson.orjson":
        armed = True
    elif event == "import" and armed:
        armed = False
        print("Ctrl-C at the import of", args[0], "inside orjson's", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
sys.addaudithook(hook)
try:
    import numpy
    import runtime.outputs
    runtime.outputs.lossless_rows(numpy.zeros((1, 2)))
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_a_ctrl_c_inside_orjsons_import_waits_for_it_instead_of_crashing_the_process():
    proc = start_runtime([], launch=("-c", CTRL_C_IN_ORJSONS_INIT))
    _, err = proc.communicate(timeout=120)
    assert "Ctrl-C at the import of" in err, err  # it did land inside orjson's init
    assert proc.returncode == 130, (proc.returncode, err)  # -11 (SIGSEGV) when orjson sees it there

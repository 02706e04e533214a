"""`make bench` still starts: its module imports what it names, and its CLI answers."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_the_bench_imports_and_answers_help():
    proc = subprocess.run([sys.executable, "-m", "bench.run", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "--samples" in proc.stdout

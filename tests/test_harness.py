"""The generated C under valgrind memcheck and ASan/UBSan, with canaries after every buffer,
and its EVAL_FAILED paths driven by functions that fail on request."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from conftest import ROOT

HARNESS = ROOT / "build" / "harness"


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "harness"], cwd=ROOT, check=True, capture_output=True)
    return HARNESS


def test_sanitizers_report_nothing_over_1e5_samples(built):
    proc = subprocess.run([str(built / "harness_asan")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "100000 samples, canaries intact" in proc.stdout


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind missing: apt-get install valgrind")
def test_valgrind_memcheck_reports_nothing(built):
    proc = subprocess.run(["valgrind", "-q", "--error-exitcode=1", "--leak-check=full", str(built / "harness")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "canaries intact" in proc.stdout


def test_eval_failed_zeroes_tau_keeps_the_states_and_stops_the_run(built):
    """tests/c/eval_failed.c: each generated function made to fail once, from the C (ld --wrap)."""
    proc = subprocess.run([str(built / "eval_failed")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "all stop cleanly" in proc.stdout

"""`make bench` still runs on today's API: every variant, on a few samples, with its parity checks."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT


def test_the_bench_runs_every_variant_and_they_agree(tmp_path):
    out = tmp_path / "results.json"
    proc = subprocess.run([sys.executable, "-m", "bench.run", "--quick", "--samples", "20", "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    results = json.loads(out.read_text())
    assert set(results["closed_loop"]) == {"a_generated_c_loop", "a0_generated_c_loop_taken_apart",
                                           "b_casadi_vm_mapaccum", "c_python_loop_casadi_function",
                                           "d1_numpy_rk4", "d2_scipy_solve_ivp_rk45"}
    assert results["parity"] and all(p["ok"] for p in results["parity"].values())
    # The fused loop and the loop taken apart: the same bits (the timings are make bench's to judge).
    assert results["parity"]["a_vs_a0_log_bits_differing"]["value"] == 0
    assert set(results["fused_speedup"]) == {"a0_over_a", "vm_over_a"}

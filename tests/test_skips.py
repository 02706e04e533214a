"""FJR_NO_SKIPS=1 turns a skip into a failure, and leaves passes, failures and xfails alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

CASES = '''
import pytest

def test_passes():
    pass

@pytest.mark.skipif(True, reason="gcc-arm-none-eabi missing")
def test_needs_a_toolchain():
    pass

@pytest.mark.xfail(reason="known")
def test_known_failure():
    assert False
'''


# A skipif skips at setup, so under FJR_NO_SKIPS it is reported as an error: red all the same.
@pytest.mark.parametrize("strict,expected", [("1", "1 passed, 1 xfailed, 1 error"),
                                             ("0", "1 passed, 1 skipped, 1 xfailed")])
def test_a_skip_fails_only_under_fjr_no_skips(tmp_path, strict, expected):
    (tmp_path / "test_cases.py").write_text(CASES)
    env = {**os.environ, "FJR_NO_SKIPS": strict, "PYTHONPATH": str(HERE)}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "skips", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), "-c", os.devnull, str(tmp_path)],
                          capture_output=True, text=True, env=env, cwd=tmp_path)
    assert expected in proc.stdout, proc.stdout
    assert (proc.returncode != 0) == (strict == "1")
    if strict == "1":
        assert "skipped under FJR_NO_SKIPS=1 (CI installs every toolchain): Skipped: gcc-arm-none-eabi missing" \
            in proc.stdout

"""With ``FJR_NO_SKIPS=1`` (``.ci/run`` sets it) a skipped test fails instead.

The toolchain tests skip, naming the Debian package, on a machine that lacks
it; CI installs every one, so a skip there is a missing install step, which
must not pass as green.
"""

from __future__ import annotations

import os

import pytest


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):  # noqa: ARG001 - pytest's hook signature
    outcome = yield
    report = outcome.get_result()
    if report.skipped and os.environ.get("FJR_NO_SKIPS") == "1" and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped under FJR_NO_SKIPS=1 (CI installs every toolchain): {reason}"

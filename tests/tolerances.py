"""`make tolerances`: how far each ``assert_allclose`` in the suite sits above what it achieves.

A pytest plugin (``-p tolerances``) that wraps :func:`numpy.testing.assert_allclose`,
records per call site the worst use of its tolerance, max |a - d| / (atol + rtol |d|),
and prints the sites sorted by headroom (1 / use) at the end of the session.
A limit far above what is achieved cannot catch a bug smaller than the gap;
sites with headroom above ``LOOSE`` are marked. Scalar ``assert x <= limit``
checks are not seen here: their achieved values are stated beside them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

LOOSE = 30.0
_TESTS = str(Path(__file__).resolve().parent)
_worst: dict[str, tuple[float, float]] = {}
_assert_allclose = np.testing.assert_allclose


def _site() -> str:
    frame = sys._getframe(2)
    while frame is not None and not frame.f_code.co_filename.startswith(_TESTS):
        frame = frame.f_back
    if frame is None:
        return "?"
    return f"{Path(frame.f_code.co_filename).name}:{frame.f_lineno}"


def _recording(actual, desired, rtol=1e-7, atol=0, *args, **kwargs):
    a, d = np.asarray(actual, dtype=float), np.asarray(desired, dtype=float)
    err = np.broadcast_to(np.abs(a - d), np.broadcast_shapes(a.shape, d.shape))
    limit = atol + rtol * np.abs(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(limit > 0, err / limit, np.where(err > 0, np.inf, 0.0))
    site = _site()
    used, worst_err = _worst.get(site, (0.0, 0.0))
    if use.size:
        _worst[site] = (max(used, float(np.nanmax(use))), max(worst_err, float(np.nanmax(err))))
    return _assert_allclose(actual, desired, rtol, atol, *args, **kwargs)


def pytest_configure(config):
    np.testing.assert_allclose = _recording


def pytest_terminal_summary(terminalreporter):
    tr = terminalreporter
    tr.section("tolerance headroom (assert_allclose)")
    tr.write_line(f"{'site':34s} {'headroom':>10s} {'max |a - d|':>12s}")
    for site, (used, err) in sorted(_worst.items(), key=lambda kv: -kv[1][0]):
        headroom = 1 / used if used > 0 else np.inf
        mark = "  loose" if headroom > LOOSE and used > 0 else ("  exact" if used == 0 else "")
        tr.write_line(f"{site:34s} {headroom:10.3g} {err:12.3g}{mark}")

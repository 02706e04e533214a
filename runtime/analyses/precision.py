"""Float against double: the generated controller in both precisions on one trajectory.

The float controller gets exactly the measurements, references and controller
states that the double controller saw along a double-precision
closed-loop run, so the difference is the controller's own rounding, not a
different trajectory.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from runtime.library import Library  # noqa: E402
from runtime.outputs import label_axes, save_figure  # noqa: E402
from runtime.loop import SimulationResult  # noqa: E402


def controller_precision(result: SimulationResult, double: Library, single: Library) -> dict[str, np.ndarray]:
    """tau from both builds at every sample of ``result`` (a double run).

    Returns
    -------
    dict
        ``t``, ``tau_double`` and ``tau_float`` (samples x n).
    """
    res = result.resolved
    layouts = double.manifest.layouts
    meas = np.column_stack([result[k] for k in layouts["measurement"].names()])
    ref = np.column_stack([result[k] for k in layouts["reference"].names()])
    xk = np.zeros(layouts["state"].size)  # the controller's whole state, as after init
    tau_d = np.zeros_like(result["tau"])
    tau_f = np.zeros_like(result["tau"])
    for k in range(len(result.t)):
        td, xk_next, _, _ = double.controller(meas[k], ref[k], xk, res.p_model, res.p_ctrl)
        tau_d[k] = td
        tau_f[k] = single.controller(meas[k], ref[k], xk, res.p_model, res.p_ctrl)[0]
        xk = xk_next.copy()
    return {"t": result.t, "tau_double": tau_d, "tau_float": tau_f}


def summary(p: dict[str, np.ndarray], after: float) -> dict[str, float]:
    """max |dtau| / max |tau| over the whole run and after ``after`` seconds, per joint and overall."""
    keep = p["t"] >= after
    d = np.abs(p["tau_float"] - p["tau_double"])
    out = {"max_abs_dtau_over_max_abs_tau": float(d.max() / np.abs(p["tau_double"]).max()),
           f"max_abs_dtau_over_max_abs_tau_after_{after:g}s":
               float(d[keep].max() / np.abs(p["tau_double"][keep]).max())}
    for j in range(d.shape[1]):
        out[f"tau{j + 1}_max_abs_dtau"] = float(d[:, j].max())
    return out


def plot(p: dict[str, np.ndarray], path: Path) -> None:
    t, d = p["t"], np.abs(p["tau_float"] - p["tau_double"])
    scale = np.abs(p["tau_double"]).max(axis=0)
    fig, ax = plt.subplots(1, 1, figsize=(8, 4))
    for j in range(d.shape[1]):
        ax.semilogy(t, np.maximum(d[:, j] / scale[j], 1e-12), lw=0.6, label=rf"$\tau_{j + 1}$")
    ax.axhline(np.finfo(np.float32).eps, color="grey", ls=":", lw=1, label="float eps")
    label_axes(ax, "t (s)", r"$|\tau_{float} - \tau_{double}|$ / max $|\tau|$",
               "Generated controller, float vs double, on the same measurements", fontsize=None)
    save_figure(fig, path, dpi=110)

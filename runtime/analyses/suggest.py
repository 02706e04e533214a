"""``suggest-bounds``: rho1..rho3 fitted to the real terms of many draws, and checked on fresh ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from codegen.layout import RHO_ALLOWED, RHO_SIGNALS
from codegen.selection import load_chosen
from runtime.analyses.bounds import fit_bound
from runtime.analyses.sweep import read_table, run_sweep, summarize
from runtime.errors import InputError

def suggest_bounds(config_path: str, draws: int, margin: float, seed: int, out: Path,
                   workers: int | None = None, progress: bool = True, rounds: int = 4,
                   affine: bool = False) -> dict:
    """rho1..rho3 that cover the real terms with ``margin``, verified on fresh draws.

    Constant bounds by default; with ``affine``, each rho is a non-negative
    combination of the signal norms it may use (:func:`runtime.analyses.bounds.fit_bound`).
    The terms depend on the bounds themselves (rho enters the law as a gain), so
    the fit is a fixed-point iteration: simulate the fitting draws with the
    current rho (the config's at first), fit each rho to the samples seen, keep
    the coefficient-wise maximum with the previous fit (so a bound never drops
    below one it already had to cover), and repeat until no term exceeds its
    bound along any fitting draw (at most ``rounds`` times). The result is then
    checked on as many fresh draws, from another seed.
    """
    config = load_chosen(config_path)

    def sweep_with(rho, seed_, where):
        table = run_sweep(config_path, draws, None, "uniform", seed_, where, workers=workers, progress=progress,
                          check_bounds=True, rho=rho, samples=True, resume=(where / "sweep.json").exists())
        rows = read_table(table)
        return [r for r in rows if r["status"] == "ok"], rows

    rho: np.ndarray | None = None
    history = []
    for k in range(rounds):
        where = out / f"fit{k}"
        ok, _ = sweep_with(rho, seed, where)
        if not ok:
            raise InputError(f"fit round {k}: no draw completed with "
                             + ("the config's rho1..rho3" if rho is None else f"rho = {np.round(rho, 4).tolist()}")
                             + "; nothing to fit bounds to: the law does not hold these draws with them (try "
                             "`fjr tune` on the box first, or a smaller box)")
        worst = [max(r[f"{n}_worst"] for r in ok) for n in ("rho1", "rho2", "rho3")]
        history.append({"rho": None if rho is None else rho.tolist(), "worst_ratio": worst, "completed": len(ok),
                        "largest_terms": [max(r[f"{n}_term"] for r in ok) for n in ("rho1", "rho2", "rho3")]})
        if rho is not None and all(w <= 1.0 for w in worst):
            break
        stacked = [np.load(where / "samples" / f"{r['draw']}.npz") for r in ok]
        everywhere = np.vstack([z["everywhere"] for z in stacked])
        fitted = np.vstack([fit_bound(i, np.vstack([z[name] for z in stacked]), margin, affine, everywhere)
                            for i, name in enumerate(("rho1", "rho2", "rho3"))])
        rho = fitted if rho is None else np.maximum(rho, fitted)
    _, rows = sweep_with(rho, seed + 1, out / "verify")
    verify = summarize(rows, config)["variants"]["robust"]
    kind = "affine" if affine else "constant"
    held = ", ".join(f"{name} held on {round(b['draws_where_it_always_held'] * verify['completed'])} of {draws}"
                     for name, b in verify.get("bounds", {}).items())
    fragment = (f"# Fitted by `python -m runtime suggest-bounds {Path(config_path).name} --draws {draws} "
                f"--margin {margin}{' --affine' if affine else ''}`:\n# {kind} bounds, {len(history)} fixed-point "
                f"rounds; checked on {draws} fresh draws after metrics_from: {held or 'no draw completed'};\n"
                f"# {verify['pass_rate']:.1%} of them met every target.\n[control]\n"
                + "".join(f"rho{i + 1} = {_toml_bound(i, rho[i])}\n" for i in range(3)))
    (out / "bounds.toml").write_text(fragment)
    return {"rho": rho.tolist(), "affine": affine, "rounds": history, "verify": verify, "fragment": fragment,
            "pass_rate_required": config.targets.pass_rate,
            "shipped_rho": config.control.rho.tolist()}



def _toml_bound(i: int, row: np.ndarray) -> str:
    """One rho as the config writes it: a number, or a table of coefficients on its signals."""
    if not np.any(row[1:]):
        return f"{row[0]:.6g}"
    return "{ " + ", ".join(f"{s} = {row[RHO_SIGNALS.index(s)]:.6g}" for s in RHO_ALLOWED[i]) + " }"

"""Robustness campaigns: many draws (:mod:`runtime.analyses.draws`), one table, one summary.

Draws run on Dask (:mod:`runtime.analyses.cluster`: a local cluster by
default, or ``--scheduler tcp://host:port``); each worker loads the library
once. Every finished draw is committed to the campaign's store
(:mod:`runtime.analyses.store`), so an interrupted or killed sweep resumes where
it stopped; ``draws.csv`` is its export, written at the end and on an interrupt.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Iterable

import numpy as np

from codegen.config import Config
from codegen.selection import load_chosen
from runtime import interrupts, verdict
from runtime.analyses import store
from runtime.analyses.cluster import dask_client
from runtime.analyses.draws import VARIANTS, campaign_box, campaign_factors, columns, draw_checks, metric_keys, run_draw
from runtime.errors import InputError
from runtime.paths import package_version


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: ``saved`` of ``total`` rows are in ``table``, and ``--resume`` continues."""

    def __init__(self, table: Path, saved: int, total: int):
        super().__init__(f"{saved} of {total} draws saved in {table}")
        self.table, self.saved, self.total = table, saved, total



def run_sweep(config_path: str, draws: int, box: float | None, sampler: str, seed: int, out: Path,
              variants: Iterable[str] = ("robust",), workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, progress: bool = True,
              check_bounds: bool = False, rho: np.ndarray | None = None, samples: bool = False,
              unmodelled_friction: float = 0.0) -> Path:
    """Simulate every (draw, variant) not yet in the campaign's store, committing each as it
    finishes; ``out/draws.csv`` is exported from the store at the end and on an interrupt.

    ``box`` is the relative half-width around [plant] (None: :data:`draws.DEFAULT_BOX`); a
    config with an explicit model draws from its [model] box instead, and takes no ``box``.

    With ``samples`` (and ``check_bounds``), each draw's fitting samples go to
    ``out/samples/<draw>.npz``, written before its row, so a resumed sweep has them.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    for name, value, ok in (("--draws", draws, isinstance(draws, int) and draws >= 1),
                            ("--box", box, box is None or 0 < box < 1),
                            ("--workers", workers, workers is None or (isinstance(workers, int) and workers >= 1))):
        if not ok:
            raise InputError(f"{name} must be {'in (0, 1)' if name == '--box' else 'an integer >= 1'}, got {value!r}")
    config = load_chosen(config_path)
    box = campaign_box(config, box)
    if not unmodelled_friction >= 0:
        raise InputError(f"--unmodelled-friction must be >= 0 (N m s/rad), got {unmodelled_friction!r}")
    variants = list(variants)
    for v in variants:
        if v not in VARIANTS:
            raise InputError(f"--compare: unknown variant {v!r}; known: {list(VARIANTS[1:])}")
    out.mkdir(parents=True, exist_ok=True)
    table = out / "draws.csv"
    settings = {"draws": draws, "box": box, "sampler": sampler, "seed": seed, "variants": variants,
                "bounds": check_bounds, "rho": None if rho is None else np.asarray(rho, dtype=float).tolist(),
                "unmodelled_friction": unmodelled_friction}
    identity = {"config": store.config_content(config_path), "settings": settings, "version": package_version()}
    records = store.Store(out, identity, [(k, v) for k in range(draws) for v in variants], resume)
    (out / "sweep.json").write_text(json.dumps({"config": str(config_path), **settings}, indent=2) + "\n")
    factors = campaign_factors(config, draws, box, sampler, seed)
    done = records.done()
    todo = [(k, v) for k in range(draws) for v in variants if (k, v) not in done]
    cols = columns(config, check_bounds)
    try:
        with dask_client(workers, scheduler) as client:
            path = str(Path(config_path).resolve())
            futures = [client.submit(run_draw, path, k, factors[k], v, check_bounds, rho, samples,
                                     unmodelled_friction, box, pure=False) for k, v in todo]
            bar = tqdm(total=len(todo), disable=not progress, unit="draw", desc="sweep")
            for future in as_completed(futures):
                row = future.result()
                if "samples" in row:
                    (out / "samples").mkdir(exist_ok=True)
                    np.savez(out / "samples" / f"{row['draw']}.npz", **row.pop("samples"))
                with interrupts.deferred() as stop:  # a row is in the store whole, or not at all
                    records.add(row)
                bar.update(1)
                if stop.requested:  # it came while the row was written: it stops the sweep all the same
                    raise KeyboardInterrupt
            bar.close()
    except KeyboardInterrupt:
        with interrupts.atomic():  # the export is written whole even if Ctrl-C comes again
            records.export_csv(table, cols)
            # Counted from the store: a Ctrl-C just after a commit, before the count, is not one row short.
            saved = len(records.done())
        raise SweepInterrupted(table, saved, draws * len(variants)) from None
    else:
        records.export_csv(table, cols)
    finally:
        records.close()
    return table



def read_table(table: Path) -> list[dict]:
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["draw"] = int(r["draw"])
        for k in r.keys() - {"draw", "variant", "status", "detail"}:  # metrics, bounds, factors
            r[k] = float(r[k]) if r[k] != "" else float("nan")
    return sorted(rows, key=lambda r: (r["draw"], r["variant"]))



def summarize(rows: list[dict], config: Config) -> dict:
    """Pass rates against the config's targets, per variant and per target, and the worst draws.

    ``verdict`` is PASS when the robust law's pass rate reaches ``[targets] pass_rate``.
    """
    limits = {c.key: {"limit": c.limit, "relation": ">" if c.above else "<="}
              for c in verdict.checks({k: float("nan") for k in metric_keys(config)}, config)}
    out: dict = {"targets": limits, "pass_rate_required": config.targets.pass_rate, "variants": {}}
    for variant in sorted({r["variant"] for r in rows}):
        rs = [r for r in rows if r["variant"] == variant]
        # A draw that ran to the end with a metric that is not a number measured nothing: it failed.
        status = {id(r): r["status"] if r["status"] != "ok" or all(np.isfinite(float(r[k])) for k in metric_keys(config))
                  else "nonfinite metric" for r in rs}
        ok = [r for r in rs if status[id(r)] == "ok"]
        each = [draw_checks(r, config) for r in rs]
        worst = sorted(ok, key=lambda r: -r["position_error_max"])[:5]
        out["variants"][variant] = {
            "draws": len(rs),
            "completed": len(ok),
            "failed": {s: sum(1 for r in rs if status[id(r)] == s) for s in set(status.values()) - {"ok"}},
            "pass_rate": sum(verdict.passed(c) for c in each) / len(rs) if rs else float("nan"),
            "pass_rate_each": {key: sum(next(c for c in cs if c.key == key).passed for cs in each) / len(rs)
                               for key in limits} if rs else {},
            "worst_position_error_max": max((r["position_error_max"] for r in ok), default=float("nan")),
            "worst_force_error_rms_relative": max((r["force_error_rms_relative"] for r in ok),
                                                  default=float("nan")),
            "worst_draws": [{"draw": r["draw"], "position_error_max": r["position_error_max"],
                             "force_error_rms_relative": r["force_error_rms_relative"]} for r in worst],
        }
        if ok and "rho1_held" in ok[0] and variant == "robust":  # only the robust law has bounds
            # The first three keys are after metrics_from; the *_whole_run ones and holds_from from t = 0.
            out["variants"][variant]["bounds"] = {
                name: {"held_fraction_mean": float(np.mean([r[f"{name}_held"] for r in ok])),
                       "draws_where_it_always_held": float(np.mean([r[f"{name}_held"] == 1.0 for r in ok])),
                       "worst_ratio": float(max(r[f"{name}_worst"] for r in ok))}
                for name in ("rho1", "rho2", "rho3")}
            if "rho1_holds_from" in ok[0]:  # tables written before the whole-run columns lack them
                for name, b in out["variants"][variant]["bounds"].items():
                    since = np.array([r[f"{name}_holds_from"] for r in ok], dtype=float)
                    b.update(
                        held_fraction_mean_whole_run=float(np.mean([r[f"{name}_held_whole_run"] for r in ok])),
                        draws_where_it_always_held_whole_run=float(np.mean(
                            [r[f"{name}_held_whole_run"] == 1.0 for r in ok])),
                        worst_ratio_whole_run=float(max(r[f"{name}_worst_whole_run"] for r in ok)),
                        draws_where_it_holds_at_the_end=float(np.mean(np.isfinite(since))),
                        # NaN if it failed on the last sample of some draw
                        latest_holds_from=float(np.max(since)) if np.all(np.isfinite(since)) else float("nan"))
    robust = out["variants"].get("robust")
    out["pass"] = bool(robust and robust["pass_rate"] >= config.targets.pass_rate)
    return out

"""Robustness campaigns: many model/plant mismatches drawn from the uncertainty box.

As in the paper and in ``runtime simulate``, the true plant is the config's
``[plant]`` and each draw perturbs every uncertain parameter of the
controller's *model* within the box (the contact surface's included). The
controller is then designed on that model as a user would: P1 from (21) and
the force PID tuned on the model's linear sigma loop. Draws run on Dask
(a local cluster by default, or ``--scheduler tcp://host:port``); each worker
loads the library once. Every finished draw is appended to ``draws.csv``
and flushed to disk, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import traceback
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Iterable

import numpy as np
from scipy.stats import qmc

from codegen.config import Config
from codegen.selection import load_chosen
from codegen.layout import RHO_ALLOWED, RHO_SIGNALS
from runtime import interrupts, verdict
from runtime.errors import InputError
from runtime.outputs import save_figure

SAMPLERS = ("random-sign", "uniform", "lhs")
VARIANTS = ("robust", "nominal", "rigid")
SCHEDULER_TIMEOUT = "5s"
# Every draw's metrics: the worst joint's and constraint's, then each of them (metric_keys).
METRICS = ("position_error_max", "position_error_rms", "force_error_max", "force_error_rms",
           "force_error_rms_relative", "constraint_residual_max", "tau_max", "lambda_min", "tau_max_whole_run",
           "tau_saturated_fraction")


def metric_keys(config: Config) -> list[str]:
    """METRICS, then the per-joint and per-constraint figures the verdict checks."""
    return [*METRICS, *(f"position_error_max_q{j + 1}" for j in config.alpha),
            *(f"{k}_{i + 1}" for i in range(config.robot.m)
              for k in ("force_error_rms_relative", "lambda_min"))]


def draw_checks(row: dict, config: Config) -> list[verdict.Check]:
    """A draw's verdict, as ``simulate`` would give it: its status is its stop, if not "ok"."""
    return verdict.checks(row, config, stopped=None if row["status"] == "ok" else row["status"])


def passes(row: dict, config: Config) -> bool:
    """A draw that met every target of ``config``."""
    return verdict.passed(draw_checks(row, config))


def draw_factors(n_draws: int, n_params: int, box: float, sampler: str, seed: int) -> np.ndarray:
    """Relative perturbations in [-box, box], one row per draw."""
    if sampler not in SAMPLERS:
        raise InputError(f"--sampler must be one of {list(SAMPLERS)}, got {sampler!r}")
    rng = np.random.default_rng(seed)
    if sampler == "random-sign":
        return box * rng.choice([-1.0, 1.0], size=(n_draws, n_params))
    if sampler == "uniform":
        return rng.uniform(-box, box, size=(n_draws, n_params))
    return box * (2 * qmc.LatinHypercube(d=n_params, seed=rng).random(n_draws) - 1)


@lru_cache(maxsize=None)
def worker_state(config_path: str):
    """Per process, once: the config and its library."""
    from runtime.library import load
    # A draw cancelled by Ctrl-C is the user's wish; the worker need not warn of it.
    logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)
    config = load_chosen(config_path)
    return config, load(config.structure, say=lambda msg: None)


def model_for(config: Config, factors: np.ndarray) -> np.ndarray:
    """The model parameters of one draw: plant x (1 + factor) on the uncertain ones."""
    scale = dict(zip(config.robot.uncertain, 1.0 + np.asarray(factors)))
    return np.array([v * scale.get(k, 1.0) for k, v in zip(config.robot.param_names, config.plant)])


def sensor_seed_for(config: Config, draw: int) -> int:
    """Each draw's sensors get noise of their own, reproducible from the config's seed."""
    return config.sensors.seed + draw


def plant_for(config: Config, unmodelled_friction: float) -> np.ndarray:
    """The true plant: ``[plant]``, with ``unmodelled_friction`` added to every link's viscous
    friction (N m s/rad), which the model keeps at the config's values."""
    extra = {k: unmodelled_friction for k in config.robot.link_friction}
    return np.array([v + extra.get(k, 0.0) for k, v in zip(config.robot.param_names, config.plant)])


def variant_config(config: Config, variant: str) -> Config:
    """``robust``: the config's law; ``nominal``: the same law with rho = 0 (nominal backstepping);
    ``rigid``: the config unchanged, run under the rigid-joint baseline (:mod:`runtime.baseline`)."""
    if variant == "nominal":
        return dataclasses.replace(config, control=dataclasses.replace(config.control, rho=0 * config.control.rho))
    return config


# Per bound: held fraction, worst ratio and largest term after metrics_from (what suggest-bounds fits and
# verifies), then over the whole run from t = 0: held fraction, worst ratio, its time, and holds_from (the
# first time from which the bound held to the end; NaN if it failed on the last sample). See bounds.check.
BOUND_COLUMNS = tuple(f"{r}_{k}" for r in ("rho1", "rho2", "rho3")
                      for k in ("held", "worst", "term", "held_whole_run", "worst_whole_run", "worst_t_whole_run",
                                "holds_from"))


def run_draw(config_path: str, draw: int, factors: np.ndarray, variant: str, check_bounds: bool = False,
             rho: np.ndarray | None = None, samples: bool = False, unmodelled_friction: float = 0.0) -> dict:
    """One closed-loop simulation of a mismatched model; failures become a row, not an exception.

    ``rho`` (3 x len(RHO_SIGNALS) coefficients) replaces the config's bounds;
    ``samples`` adds, under "samples", the points :func:`runtime.bounds.fit_bound` fits on.
    """
    config, lib = worker_state(config_path)
    return draw_row(config, lib, draw, factors, variant, check_bounds, rho, samples, unmodelled_friction)


def draw_row(config: Config, lib, draw: int, factors: np.ndarray, variant: str = "robust",
             check_bounds: bool = False, rho: np.ndarray | None = None, samples: bool = False,
             unmodelled_friction: float = 0.0) -> dict:
    """:func:`run_draw` on a loaded ``config`` and its library: ``t_stop`` is t_end, or when the run stopped."""
    from runtime.errors import ControllerFault
    from runtime.simulate import simulate

    uncertain = config.robot.uncertain
    row = {"draw": draw, "variant": variant, **{f"d_{k}": float(f) for k, f in zip(uncertain, factors)}}
    try:
        cfg = variant_config(config, variant)
        if rho is not None:  # bounds under test (suggest-bounds)
            coeffs = np.asarray(rho, dtype=float).reshape(cfg.control.rho.shape)
            cfg = dataclasses.replace(cfg, control=dataclasses.replace(cfg.control, rho=coeffs))
        plant = plant_for(config, unmodelled_friction)
        if variant == "rigid":
            from runtime.baseline import simulate_rigid
            result = simulate_rigid(cfg, lib, plant=plant, model=model_for(config, factors))
        else:
            result = simulate(cfg, lib, plant=plant, model=model_for(config, factors),
                              sensor_seed=sensor_seed_for(config, draw))
        row.update(status="ok", detail="", t_stop=cfg.simulation.t_end,
                   **{k: result.metrics[k] for k in metric_keys(config)})
        if check_bounds and variant == "robust":  # rho = 0 bounds nothing
            from runtime import bounds
            checked = bounds.check(result)
            for name in ("rho1", "rho2", "rho3"):
                b = checked[name]
                row[f"{name}_held"] = b["held_fraction_after_metrics_from"]
                row[f"{name}_worst"] = b["worst_ratio_after_metrics_from"]
                row[f"{name}_term"] = b["worst_term_after_metrics_from"]
                row[f"{name}_held_whole_run"], row[f"{name}_worst_whole_run"] = b["held_fraction"], b["worst_ratio"]
                row[f"{name}_worst_t_whole_run"], row[f"{name}_holds_from"] = b["worst_t"], b["holds_from"]
            if samples:
                row["samples"] = bounds.fit_samples(checked, result.t >= cfg.simulation.metrics_from)
    except ControllerFault as fault:
        m = fault.result.metrics if fault.result is not None else {}
        row.update(status=type(fault).__name__, detail=str(fault)[:200],
                   t_stop=float("nan") if fault.t is None else fault.t,
                   **{k: m.get(k, float("nan")) for k in metric_keys(config)})
    except Exception as exc:  # noqa: BLE001 - a crashed draw is recorded, the sweep goes on
        summary = traceback.format_exception_only(type(exc), exc)[-1].strip()
        row.update(status="crashed", detail=summary[:200], t_stop=float("nan"),
                   **{k: float("nan") for k in metric_keys(config)})
    return row


def columns(config: Config, check_bounds: bool = False) -> list[str]:
    return ["draw", "variant", "status", "t_stop", *metric_keys(config), *(BOUND_COLUMNS if check_bounds else ()),
            *[f"d_{k}" for k in config.robot.uncertain], "detail"]


def _done(path: Path) -> set[tuple[int, str]]:
    if not path.exists():
        return set()
    with open(path, newline="") as f:
        return {(int(r["draw"]), r["variant"]) for r in csv.DictReader(f)}


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: ``saved`` of ``total`` rows are in ``table``, and ``--resume`` continues."""

    def __init__(self, table: Path, saved: int, total: int):
        super().__init__(f"{saved} of {total} draws saved in {table}")
        self.table, self.saved, self.total = table, saved, total


def run_sweep(config_path: str, draws: int, box: float, sampler: str, seed: int, out: Path,
              variants: Iterable[str] = ("robust",), workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, progress: bool = True,
              check_bounds: bool = False, rho: np.ndarray | None = None, samples: bool = False,
              unmodelled_friction: float = 0.0) -> Path:
    """Simulate every (draw, variant) not yet in ``out/draws.csv``, appending each as it finishes.

    With ``samples`` (and ``check_bounds``), each draw's fitting samples go to
    ``out/samples/<draw>.npz``, written before its row, so a resumed sweep has them.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    for name, value, ok in (("--draws", draws, isinstance(draws, int) and draws >= 1),
                            ("--box", box, 0 < box < 1),
                            ("--workers", workers, workers is None or (isinstance(workers, int) and workers >= 1))):
        if not ok:
            raise InputError(f"{name} must be {'in (0, 1)' if name == '--box' else 'an integer >= 1'}, got {value!r}")
    config = load_chosen(config_path)
    if not unmodelled_friction >= 0:
        raise InputError(f"--unmodelled-friction must be >= 0 (N m s/rad), got {unmodelled_friction!r}")
    variants = list(variants)
    for v in variants:
        if v not in VARIANTS:
            raise InputError(f"--compare: unknown variant {v!r}; known: {list(VARIANTS[1:])}")
    out.mkdir(parents=True, exist_ok=True)
    table = out / "draws.csv"
    meta = {"config": str(config_path), "draws": draws, "box": box, "sampler": sampler, "seed": seed,
            "variants": variants, "bounds": check_bounds,
            "rho": None if rho is None else np.asarray(rho, dtype=float).tolist(),
            "unmodelled_friction": unmodelled_friction}
    meta_path = out / "sweep.json"
    if resume and meta_path.exists():
        before = json.loads(meta_path.read_text())
        differ = [k for k in meta if before.get(k) != meta[k]]
        if differ:
            k = differ[0]
            raise InputError(f"--resume: {out} holds a sweep with {k} = {before.get(k)!r}, this one has "
                             f"{k} = {meta[k]!r}; pass the same settings, or use a new --out")
    elif table.exists():
        raise InputError(f"{table} exists: pass --resume to continue it, or choose another --out")
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    factors = draw_factors(draws, len(config.robot.uncertain), box, sampler, seed)
    done = _done(table)
    todo = [(k, v) for k in range(draws) for v in variants if (k, v) not in done]
    cols = columns(config, check_bounds)
    fresh = not table.exists()
    if not fresh:
        with open(table, newline="") as f:
            header = next(csv.reader(f), None)
        if header is not None and header != cols:  # e.g. a --bounds table from before the whole-run columns
            raise InputError(f"--resume: {table} has other columns than this version writes; use a new --out")
    saved = len(done)
    with dask_client(workers, scheduler) as client:
        try:
            path = str(Path(config_path).resolve())
            futures = [client.submit(run_draw, path, k, factors[k], v, check_bounds, rho, samples,
                                     unmodelled_friction, pure=False) for k, v in todo]
            with open(table, "a", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=cols, restval="")
                if fresh:
                    writer.writeheader()
                bar = tqdm(total=len(todo), disable=not progress, unit="draw", desc="sweep")
                for future in as_completed(futures):
                    row = future.result()
                    if "samples" in row:
                        (out / "samples").mkdir(exist_ok=True)
                        np.savez(out / "samples" / f"{row['draw']}.npz", **row.pop("samples"))
                    with interrupts.deferred():  # a row is in the table whole, or not at all
                        writer.writerow(row)
                        f.flush()
                        os.fsync(f.fileno())
                    saved += 1
                    bar.update(1)
                bar.close()
        except KeyboardInterrupt:
            raise SweepInterrupted(table, saved, draws * len(variants)) from None
    return table


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client on ``scheduler``, or on a local cluster of ``workers`` processes (all cores by default)."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered within {SCHEDULER_TIMEOUT} "
                             f"({type(exc).__name__}); check the address and that `dask scheduler` runs there"
                             ) from None
    else:
        # The workers inherit an ignored SIGINT, so a Ctrl-C at the terminal (sent to the whole
        # process group) reaches only this process, which stops the work in order.
        with interrupts.ignored():
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()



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
        ok = [r for r in rs if r["status"] == "ok"]
        each = [draw_checks(r, config) for r in rs]
        worst = sorted(ok, key=lambda r: -r["position_error_max"])[:5]
        out["variants"][variant] = {
            "draws": len(rs),
            "completed": len(ok),
            "failed": {s: sum(1 for r in rs if r["status"] == s) for s in {r["status"] for r in rs} - {"ok"}},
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


def plot(rows: list[dict], path: Path, config: Config) -> None:
    """CDFs of the position and force errors per variant, over *all* of a variant's draws:
    a curve that tops out below 1 is the share of draws that completed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2), gridspec_kw={"width_ratios": [1, 1, 0.8]})
    targets = config.targets
    _outcomes(rows, axes[2], config)
    for ax, (metric, limit, unit) in zip(axes, (("position_error_max", targets.position_error_max, "rad"),
                                                ("force_error_rms_relative", targets.force_error_rms_relative,
                                                 "of peak lambda_d, worst constraint"))):
        for variant in sorted({r["variant"] for r in rows}):
            rs = [r for r in rows if r["variant"] == variant]
            v = np.sort([r[metric] for r in rs if r["status"] == "ok" and np.isfinite(r[metric])])
            label = f"{variant} ({v.size}/{len(rs)} completed)"
            if v.size:
                ax.semilogx(v, np.arange(1, v.size + 1) / len(rs), label=label)
            else:
                ax.plot([], [], label=label + ": no curve")
        ax.axvline(limit, color="red", ls=":", label="target")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel(f"{metric} ({unit})")
        ax.set_ylabel("fraction of all draws (CDF)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("Robustness over the uncertainty box: one controller, many plants")
    save_figure(fig, path)


def _outcomes(rows: list[dict], ax, config: Config) -> None:
    """One stacked bar per variant: passed, completed but missed a target, or stopped (by status)."""
    variants = sorted({r["variant"] for r in rows})
    stops = sorted({r["status"] for r in rows} - {"ok"})
    parts = ["passed", "missed a target"] + [f"stopped: {st}" for st in stops]
    counts = {part: [] for part in parts}
    for v in variants:
        rs = [r for r in rows if r["variant"] == v]
        ok = [r for r in rs if r["status"] == "ok"]
        passed = sum(passes(r, config) for r in ok)
        counts["passed"].append(passed / len(rs))
        counts["missed a target"].append((len(ok) - passed) / len(rs))
        for st in stops:
            counts[f"stopped: {st}"].append(sum(r["status"] == st for r in rs) / len(rs))
    bottom = np.zeros(len(variants))
    for part in parts:
        ax.bar(variants, counts[part], bottom=bottom, label=part)
        bottom += counts[part]
    ax.set_ylabel("fraction of draws")
    ax.set_title("what happened to each draw")
    ax.set_ylim(0, 1.45)  # room for the legend above the bars
    ax.legend(fontsize=7, loc="upper center", ncol=2)


def plot_bounds(rows: list[dict], path: Path) -> None:
    """Per draw, the worst ratio of each real uncertainty term to its bound (< 1: the bound held),
    over the whole run from t = 0 (solid) and after metrics_from (dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["variant"] == "robust" and r["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, (name, what) in enumerate((("rho1", "|eta1| / rho1 (20)"), ("rho2", "|theta'd_alpha| / rho2 (23)"),
                                      ("rho3", "|eta3| / rho3 (25)"))):
        for column, ls, when in ((f"{name}_worst_whole_run", "-", "from t = 0"),
                                 (f"{name}_worst", "--", "after metrics_from")):
            every = np.array([r[column] for r in ok if column in r and not np.isnan(r[column])])
            v = np.sort(every[np.isfinite(every)])  # inf: rho = 0 under a non-zero term, off the axis
            off = f" ({every.size - v.size} inf, off the axis)" if v.size < every.size else ""
            if v.size:
                ax.semilogx(v, np.arange(1, v.size + 1) / every.size, color=f"C{k}", ls=ls,
                            label=f"{what}, {when}{off}")
    ax.axvline(1.0, color="red", ls=":", label="bound reached")
    ax.set_xlabel("worst term/bound ratio along the run")
    ax.set_ylabel("fraction of draws (CDF)")
    ax.set_title(f"Were the rho upper bounds? {len(ok)} draws")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.15))  # below the curves
    save_figure(fig, path)


def suggest_bounds(config_path: str, draws: int, margin: float, seed: int, out: Path,
                   workers: int | None = None, progress: bool = True, rounds: int = 4,
                   affine: bool = False) -> dict:
    """rho1..rho3 that cover the real terms with ``margin``, verified on fresh draws.

    Constant bounds by default; with ``affine``, each rho is a non-negative
    combination of the signal norms it may use (:func:`runtime.bounds.fit_bound`).
    The terms depend on the bounds themselves (rho enters the law as a gain), so
    the fit is a fixed-point iteration: simulate the fitting draws with the
    current rho (the config's at first), fit each rho to the samples seen, keep
    the coefficient-wise maximum with the previous fit (so a bound never drops
    below one it already had to cover), and repeat until no term exceeds its
    bound along any fitting draw (at most ``rounds`` times). The result is then
    checked on as many fresh draws, from another seed.
    """
    from runtime.bounds import fit_bound

    config = load_chosen(config_path)

    def sweep_with(rho, seed_, where):
        table = run_sweep(config_path, draws, 0.10, "uniform", seed_, where, workers=workers, progress=progress,
                          check_bounds=True, rho=rho, samples=True, resume=(where / "sweep.json").exists())
        rows = read_table(table)
        return [r for r in rows if r["status"] == "ok"], rows

    rho: np.ndarray | None = None
    history = []
    for k in range(rounds):
        where = out / f"fit{k}"
        ok, _ = sweep_with(rho, seed, where)
        if not ok:
            raise InputError(f"fit round {k}: no draw completed with rho={rho}; nothing to fit bounds to")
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

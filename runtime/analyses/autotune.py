"""Gain design as a search: ``python -m runtime tune``.

CMA-ES (the ``cma`` package) searches the law's gains, each in log-space within
the bounds of :data:`BOUNDS`, for the lowest cost over N model draws from the
uncertainty box. The default cost (:func:`worst_case`) is the worst over the
draws of the position and force errors, each over its ``[targets]`` limit, plus
a penalty for a peak torque within 20 % of its limit; a fatal stop, a missed
limit target or lambda <= 0 makes a draw infeasible. Every
candidate sees the same draws and the same sensor noise (common random
numbers). It is first run on one draw to a short horizon, the draw hardest for
the best candidate so far, and only if it is feasible there on all N draws to
t_end (the early cut). At the end the best few are run again on five times the
draws, and the best there is chosen (:func:`rerank`).

Evaluations run on Dask, like ``sweep``. The search checkpoints after each ask
and each tell, and every evaluated candidate is committed to ``history.sqlite`` (the campaign
store of :mod:`runtime.analyses.store`, keyed by candidate, exported as ``history.csv``), so
``--resume`` continues an interrupted search with the same candidates.

A script can supply its own cost::

    from runtime.analyses.autotune import tune
    result = tune("my.toml", draws=8, budget=200, out=Path("t"),
                  cost=lambda rows, config: max(r["position_error_max"] for r in rows))
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import pickle
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from codegen.config import PID, Config
from codegen.selection import load_chosen
from runtime import interrupts, verdict
from runtime.analyses import store, sweep
from runtime.analyses.cluster import dask_client
from runtime.analyses.draws import campaign_box, draw_factors, draw_row, drawn_parameters, passes, worker_state
from runtime.design import load_designed
from runtime.errors import InputError
from runtime.outputs import atomic_path, label_axes, save_figure, write_json
from runtime.paths import package_version

# Where each gain is searched, log-uniformly (vectors: each entry on its own).
BOUNDS: dict[str, tuple[float, float]] = {
    "K1": (0.5, 500.0), "K2": (0.5, 500.0), "K3": (0.5, 500.0), "K4": (0.5, 500.0),
    "K5": (1.0, 1000.0), "KI": (0.1, 50.0), "eps": (1e-3, 100.0),
    "rho1": (0.1, 300.0), "rho2": (0.1, 300.0), "rho3": (0.1, 300.0),
    "settling_time": (0.3, 10.0), "pole_ratio": (1.5, 20.0), "bandwidth": (10.0, 5000.0),
}
SCALE = 10.0  # CMA-ES works on u in [0, SCALE] per dimension, linear in log(value)
SIGMA0 = 1.0  # initial step in u: a factor (upper/lower)^0.1 per dimension, 2 for K1
HISTORY = "history.sqlite"  # the search's store; history.csv is its export
INFEASIBLE = 10.0  # a feasible draw's cost is capped here; infeasible ones cost 10..20
SHORT_HORIZON = 0.25  # the early cut runs to metrics_from + this share of the rest
RERANK_TOP, RERANK_FACTOR = 8, 4  # finalists, run again on (1 + RERANK_FACTOR) x the draws
KI_START = 1.0  # 1/s, where the integral starts when the config has none
PID_GAINS = ("kp", "ki", "kd")  # a hand-set force PID's, searched within a decade of the config's
# Torque headroom: a peak above this share of [targets] tau_max adds TORQUE_WEIGHT per unit of share.
TORQUE_HEADROOM, TORQUE_WEIGHT = 0.8, 5.0


@dataclass(frozen=True)
class Dimension:
    """One searched number: ``key`` names it ("K1[0]", "eps[2]", "rho1", "bandwidth", ...)."""

    key: str
    lower: float
    upper: float
    start: float

    def to_unit(self, value: float) -> float:
        v = min(max(value, self.lower), self.upper)
        return SCALE * math.log(v / self.lower) / math.log(self.upper / self.lower)

    def from_unit(self, u: float) -> float:
        return self.lower * (self.upper / self.lower) ** (min(max(u, 0.0), SCALE) / SCALE)


def space(config: Config, integral: bool = True) -> tuple[Dimension, ...]:
    """What :func:`tune` searches for ``config``: K1-K4 per alpha joint, K5 per constraint,
    KI per alpha joint (with ``integral``), eps1-3, the constant rho1-3, the force loop's
    settling time and pole ratio (if it is tuned for one) or else the magnitudes of its PID's
    nonzero kp, ki and kd (each within a decade of the config's, its sign kept), and the
    estimator's bandwidth (if any)."""
    c = config.control

    def dim(key: str, bounds: str, start: float) -> Dimension:
        # The box widens to a decade past the config's own value where that lies outside it: a URDF
        # arm's K4 = 3000 or K5 = 5e-3 are off the paper-scale BOUNDS, and the search must start
        # from the config, not from its clipping (nor from CMA-ES's repair of a start on an edge).
        lower, upper = BOUNDS[bounds]
        return Dimension(key, start / 10 if start < lower else lower, start * 10 if start > upper else upper,
                         start=start)

    dims = []
    for name in ("K1", "K2", "K3", "K4", "K5") + (("KI",) if integral else ()):
        values = getattr(c, name) or (0.0,) * len(config.alpha)
        for j, v in enumerate(values):
            dims.append(dim(f"{name}[{j}]", name, v if v > 0 else KI_START))
    dims += [dim(f"eps[{i}]", "eps", e) for i, e in enumerate(c.eps)]
    dims += [dim(f"rho{i + 1}", f"rho{i + 1}", max(c.rho[i, 0], BOUNDS[f"rho{i + 1}"][0])) for i in range(3)]
    if isinstance(config.force, PID) and config.force.settling_time is not None:
        dims.append(dim("settling_time", "settling_time", config.force.settling_time))
        dims.append(dim("pole_ratio", "pole_ratio", config.force.pole_ratio))
    elif isinstance(config.force, PID):
        # A PID set by hand: the force loop's gains are the config's to search too, or a loop whose
        # growing mode is the force loop's (a UR10's shoulder) has nothing to change.
        for gain in PID_GAINS:
            for i, v in enumerate(getattr(config.force, gain)):
                if v != 0:
                    dims.append(Dimension(f"{gain}[{i}]", abs(v) / 10, abs(v) * 10, start=abs(v)))
    if config.estimator is not None:
        dims.append(dim("bandwidth", "bandwidth", config.estimator.omega))
    return tuple(dims)


def _vector(values: Mapping[str, float], name: str) -> tuple[float, ...] | None:
    keys = sorted((k for k in values if k.startswith(name + "[")), key=lambda k: int(k[len(name) + 1:-1]))
    return tuple(float(values[k]) for k in keys) or None


def apply(config: Config, values: Mapping[str, float]) -> Config:
    """``config`` with the searched numbers of ``values`` (keys of :func:`space`) in place."""
    c = config.control
    rho = c.rho.copy()
    for i in range(3):
        if f"rho{i + 1}" in values:
            rho[i, 0] = values[f"rho{i + 1}"]
    control = dataclasses.replace(c, rho=rho, **{name: v for name in ("K1", "K2", "K3", "K4", "K5", "KI", "eps")
                                                 if (v := _vector(values, name)) is not None})
    out = dataclasses.replace(config, control=control)
    if "settling_time" in values or "pole_ratio" in values:
        out = dataclasses.replace(out, force=dataclasses.replace(
            config.force, settling_time=values.get("settling_time", config.force.settling_time),
            pole_ratio=values.get("pole_ratio", config.force.pole_ratio)))
    pid = {gain: tuple(math.copysign(values[f"{gain}[{i}]"], v) if f"{gain}[{i}]" in values else v
                       for i, v in enumerate(getattr(config.force, gain)))
           for gain in PID_GAINS if isinstance(config.force, PID) and getattr(config.force, gain) is not None}
    if any(_vector(values, gain) is not None for gain in pid):
        out = dataclasses.replace(out, force=dataclasses.replace(config.force, **pid))
    if "bandwidth" in values:
        out = dataclasses.replace(out, estimator=dataclasses.replace(config.estimator, omega=values["bandwidth"]))
    return out


def draw_cost(row: Mapping[str, float | str], config: Config) -> float:
    """One draw: the larger of its position and force errors over their targets, plus the
    torque-headroom penalty (capped at INFEASIBLE); if infeasible, INFEASIBLE * (2 - the
    share of t_end it ran).

    The penalty is TORQUE_WEIGHT * max(0, peak |tau| / [targets] tau_max - TORQUE_HEADROOM),
    where that target is set: a peak near the limit means the clip acts on draws the search
    has not seen. A fatal stop, a missed limit (torque, residual, lambda_min) or
    lambda <= 0 is infeasible. A cost <= 1 meets every target.
    """
    checks = verdict.checks(row, config, stopped=None if row["status"] == "ok" else str(row["status"]))
    errors = [c for c in checks if c.key.startswith(("position_error_max_q", "force_error_rms_relative_"))]
    ratios = [c.value / c.limit for c in errors]
    feasible = (all(c.passed for c in checks if c not in errors) and all(map(math.isfinite, ratios))
                and row["lambda_min"] > 0)
    if feasible:
        tau_max = config.targets.tau_max
        penalty = (TORQUE_WEIGHT * max(0.0, row["tau_max_whole_run"] / tau_max - TORQUE_HEADROOM)
                   if math.isfinite(tau_max) else 0.0)
        return min(max(ratios) + penalty, INFEASIBLE)
    reached = row["t_stop"] / config.simulation.t_end if math.isfinite(row["t_stop"]) else 0.0
    return INFEASIBLE * (2.0 - min(reached, 1.0))


def worst_case(rows: Sequence[Mapping[str, float | str]], config: Config) -> float:
    """The default cost: :func:`draw_cost` at the worst draw."""
    return max(draw_cost(r, config) for r in rows)


def evaluate(config_path: str, values: Mapping[str, float], draw: int, factors: np.ndarray,
             t_end: float | None = None) -> dict:
    """One candidate on one draw, on a Dask worker (the config and its library load once per process)."""
    config, lib = worker_state(config_path)
    cfg = apply(config, values)
    if t_end is not None:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, t_end=t_end))
    return draw_row(cfg, lib, draw, factors)


class TuneInterrupted(KeyboardInterrupt):
    """Ctrl-C during a search: ``evaluated`` of ``budget`` candidates are in ``out``; ``--resume`` continues."""

    def __init__(self, out: Path, evaluated: int, budget: int):
        super().__init__(f"{evaluated} of {budget} candidates saved in {out}")
        self.out, self.evaluated, self.budget = out, evaluated, budget


@dataclass
class _State:
    """What the checkpoint holds: the optimiser (with its own random generator), the
    generation's candidates if asked and not yet told, and the probe draw."""

    es: object
    generation: int = 0
    pending: list | None = None
    probe: int = 0


@dataclass(frozen=True)
class TuneResult:
    """The best candidate of a search and how it did on fresh draws."""

    values: dict[str, float]
    cost: float
    evaluated: int
    config_path: Path  # tuned.toml
    summary: dict


def _history_columns(dims: Sequence[Dimension]) -> list[str]:
    return ["candidate", "generation", "cost", "stage", "worst_draw", "draws_passed", "position_ratio",
            "force_ratio", "status", "wall_s", *(d.key for d in dims)]


def _save(state: _State, path: Path) -> None:
    with interrupts.atomic(), atomic_path(path) as tmp:
        tmp.write_bytes(pickle.dumps(state))


def _ratios(rows: Sequence[Mapping], config: Config) -> tuple[float, float, int]:
    """Worst position and force error over their targets, and the draws that met every target."""
    tg = config.targets
    pos = max((r["position_error_max"] for r in rows), default=math.nan) / tg.position_error_max
    force = max((r["force_error_rms_relative"] for r in rows), default=math.nan) / tg.force_error_rms_relative
    return pos, force, sum(passes(r, config) for r in rows)


def _check(draws: int, budget: int, verify: int, box: float | None) -> None:
    for name, value, lowest in (("--draws", draws, 1), ("--budget", budget, 2), ("--verify", verify, 0)):
        if not (isinstance(value, int) and value >= lowest):
            raise InputError(f"{name} must be an integer >= {lowest}, got {value!r}")
    if box is not None and not 0 < box < 1:
        raise InputError(f"--box must be in (0, 1), got {box!r}")


def tune(config_path: str | Path, draws: int, budget: int, out: Path, seed: int = 0, workers: int | None = None,
         scheduler: str | None = None, resume: bool = False, verify: int = 50, box: float | None = None,
         sampler: str = "random-sign", integral: bool = True, progress: bool = True,
         cost: Callable[[Sequence[Mapping], Config], float] = worst_case,
         report: Callable[[str], None] | None = None) -> TuneResult:
    """Search the gains of ``config_path`` with CMA-ES; write tuned.toml, summary.json,
    history.csv and convergence.png into ``out``.

    Parameters
    ----------
    config_path : the config to tune; its plant is the truth and its gains the start.
    draws : model draws every candidate is judged on (the same for all).
    budget : candidates to evaluate, cut ones included.
    out : the directory for the outputs and the checkpoint.
    seed : seeds the draws (``sweep``'s sampler) and CMA-ES; the fresh draws use ``seed + 1``.
    workers, scheduler : a local Dask cluster of ``workers`` processes, or a scheduler's address.
    resume : continue the search checkpointed in ``out`` (the settings must match).
    verify : fresh draws the best candidate is run on at the end (0: none).
    box, sampler : the uncertainty box and how draws fill it, as in ``sweep`` (None: its default,
        or an explicit model's [model] box).
    integral : also search KI (the integral action of ``[control] KI``).
    progress : a progress bar with the best cost so far, on stderr.
    cost : ``cost(rows, config) -> float`` over one candidate's draw rows (``sweep`` columns plus
        ``t_stop``); lower is better. The default is :func:`worst_case`.
    report : called with one line per generation (its best cost, how many of the best's draws
        passed, the candidates done and the time so far) and per stage after the search, so a
        log shows where a long search is without a terminal's progress bar.

    Returns
    -------
    TuneResult
    """
    import cma
    from dask.distributed import as_completed
    from tqdm import tqdm

    entered = time.perf_counter()
    say = report or (lambda line: None)
    _check(draws, budget, verify, box)
    # A start near a bound is moved by cma's boundary repair, after which cma no longer knows it
    # as injected and warns at the tell; the candidate is evaluated as asked all the same.
    warnings.filterwarnings("ignore", category=cma.evolution_strategy.InjectionWarning)
    config_path = Path(config_path).resolve()
    config = load_designed(config_path)  # gains = "design": the search starts from the rule's
    dims = space(config, integral)
    given_box, box = box, campaign_box(config, box)
    out.mkdir(parents=True, exist_ok=True)
    # The search is of the config's content (as the campaign store judges it), not of its path.
    meta = {"config": store.config_content(config_path), "draws": draws, "budget": budget, "seed": seed, "box": box,
            "sampler": sampler, "integral": integral, "dimensions": [d.key for d in dims]}
    meta_path, state_path, history_path = out / "tune.json", out / "state.pkl", out / "history.csv"
    # The budget is left out of the identity: a resume with a larger one extends a finished search.
    identity = {**{k: v for k, v in meta.items() if k != "budget"}, "version": package_version()}
    records = store.Store(out, identity, None, resume, name=HISTORY, export=history_path.name, key=("candidate",),
                          kind="search")
    if resume and state_path.exists():
        state: _State = pickle.loads(state_path.read_bytes())
    elif records.done():
        records.close()
        raise InputError(f"--resume: {out} holds candidates but not the optimiser's checkpoint {state_path.name}: "
                         "use a new --out")
    else:
        opts = {"bounds": [0.0, SCALE], "seed": seed + 1, "verbose": -9}  # cma treats seed 0 as "random"
        x0 = [d.to_unit(d.start) for d in dims]
        es = cma.CMAEvolutionStrategy(x0, SIGMA0, opts)
        es.inject([x0], force=True)  # candidate 0 is the config's own gains
        state = _State(es=es)
        _save(state, state_path)
    write_json(meta, meta_path)

    factors = draw_factors(draws, len(drawn_parameters(config)), box, sampler, seed)
    short = config.simulation.metrics_from + SHORT_HORIZON * (config.simulation.t_end - config.simulation.metrics_from)
    history = records.rows()
    cols = _history_columns(dims)
    started = time.perf_counter() - max((r["wall_s"] for r in history), default=0.0)
    bar = tqdm(total=budget, initial=min(len(history), budget), disable=not progress, unit="cand", desc="tune")

    def best_so_far() -> dict | None:
        return min(history, key=lambda r: r["cost"]) if history else None

    def show() -> None:
        b = best_so_far()
        if b is not None:
            bar.set_postfix_str(f"best {b['cost']:.3g}")

    show()
    try:
        with dask_client(workers, scheduler) as client:
            while len(history) < budget:
                if state.pending is None:
                    state.pending = [list(x) for x in state.es.ask()]
                    _save(state, state_path)
                first = state.generation * len(state.pending)
                done = {r["candidate"]: r for r in history if r["candidate"] >= first}
                todo = [i for i in range(min(len(state.pending), budget - first)) if first + i not in done]
                values = {i: {d.key: d.from_unit(u) for d, u in zip(dims, state.pending[i])} for i in todo}
                rows: dict[int, list[dict]] = {i: [] for i in todo}
                futures, task = as_completed(), {}

                def submit(i: int, stage: str, k: int, t_end: float | None) -> None:
                    fut = client.submit(evaluate, str(config_path), values[i], k, factors[k], t_end, pure=False)
                    task[fut.key] = (i, stage)
                    futures.add(fut)

                for i in todo:
                    submit(i, "probe", state.probe, short)
                for fut in futures:
                    i, stage = task.pop(fut.key)
                    row = fut.result()
                    if stage == "probe":
                        if draw_cost(row, config) < INFEASIBLE:
                            for k in range(draws):
                                submit(i, "full", k, None)
                            continue
                        rows[i] = [row]
                    else:
                        rows[i].append(row)
                        if len(rows[i]) < draws:
                            continue
                    c = float(cost(rows[i], config))
                    pos, force, passed = _ratios(rows[i], config) if stage == "full" else (math.nan, math.nan, 0)
                    statuses = sorted({r["status"] for r in rows[i]} - {"ok"})
                    worst = max(rows[i], key=lambda r: draw_cost(r, config))["draw"]
                    record = {"candidate": first + i, "generation": state.generation, "cost": c,
                              "stage": "cut" if stage == "probe" else "full", "worst_draw": worst,
                              "draws_passed": passed, "position_ratio": pos, "force_ratio": force,
                              "status": ",".join(statuses) or "ok", "wall_s": time.perf_counter() - started,
                              **values[i]}
                    with interrupts.deferred() as stop:  # a candidate is in the history whole, or not at all
                        records.add(record)
                    history.append(record)
                    bar.update(1)
                    show()
                    if stop.requested:  # it came while the record was written: it stops the search all the same
                        raise KeyboardInterrupt
                generation = [r for r in history if r["candidate"] >= first]
                if len(generation) < len(state.pending):
                    break  # the budget ended inside this generation: it is evaluated, not told
                generation.sort(key=lambda r: r["candidate"])
                state.es.tell(state.pending, [r["cost"] for r in generation])
                best = best_so_far()
                say(f"generation {state.generation}: {len(history)}/{budget} candidates, best cost {best['cost']:.3g} "
                    f"(candidate {best['candidate']}, {best['draws_passed']} of {draws} draws passed"
                    + (f", {best['status']}" if best["status"] != "ok" else "")
                    + f"), {time.perf_counter() - started:.0f} s")
                if best["stage"] == "full":
                    state.probe = int(best["worst_draw"])
                state.pending, state.generation = None, state.generation + 1
                _save(state, state_path)
            bar.close()
            say(f"searched {len(history)} candidates in {time.perf_counter() - started:.0f} s; re-ranking the "
                f"{RERANK_TOP} best on {(1 + RERANK_FACTOR) * draws} draws")
            extra = draw_factors(RERANK_FACTOR * draws, len(drawn_parameters(config)), box, sampler, seed + 2)
            finalists = rerank(client, config_path, config, dims, history, np.vstack([factors, extra]), cost,
                               progress)
    except KeyboardInterrupt:
        bar.close()
        with interrupts.atomic():  # the export is written whole even if Ctrl-C comes again
            records.export_csv(history_path, cols)
            saved = len(records.done())  # from the store: a Ctrl-C between a commit and its count
        raise TuneInterrupted(out, saved, budget) from None
    else:
        records.export_csv(history_path, cols)
    finally:
        records.close()
    return _finish(config, config_path, dims, history, finalists, out, seed, verify, given_box, sampler, workers,
                   scheduler, progress, meta, say, entered)


def rerank(client, config_path: Path, config: Config, dims: Sequence[Dimension], history: Sequence[Mapping],
           factors: np.ndarray, cost: Callable, progress: bool) -> list[dict]:
    """The RERANK_TOP best fully run candidates, each run again on the tuning draws and more
    (``factors``: the tuning draws first), by their cost there, best first.

    A worst case over 8 draws overfits: the search finds gains that those draws tolerate and
    others do not. The finalists' ranking on five times the draws picks the one that generalises.
    """
    from dask.distributed import as_completed
    from tqdm import tqdm

    full = sorted((r for r in history if r["stage"] == "full"), key=lambda r: r["cost"])[:RERANK_TOP]
    if not full:  # every candidate was cut: nothing is worth more runs
        best = min(history, key=lambda r: r["cost"])
        return [{"candidate": best["candidate"], "tuning_cost": best["cost"], "cost": best["cost"],
                 "draws_passed": 0}]
    rows: dict[int, list[dict]] = {r["candidate"]: [] for r in full}
    futures, task = as_completed(), {}
    for r in full:
        values = {d.key: r[d.key] for d in dims}
        for k in range(len(factors)):
            fut = client.submit(evaluate, str(config_path), values, k, factors[k], None, pure=False)
            task[fut.key] = r["candidate"]
            futures.add(fut)
    with tqdm(total=len(task), disable=not progress, unit="run", desc="rerank") as bar:
        for fut in futures:
            rows[task.pop(fut.key)].append(fut.result())
            bar.update(1)
    out = [{"candidate": r["candidate"], "tuning_cost": r["cost"], "cost": float(cost(rows[r["candidate"]], config)),
            "draws_passed": sum(passes(x, config) for x in rows[r["candidate"]])} for r in full]
    return sorted(out, key=lambda f: f["cost"])


def tuned_toml(config: Config, values: Mapping[str, float], header: str, where: Path) -> str:
    """``config``'s own TOML with the searched numbers replaced, its comments kept (tomlkit):
    a config ``simulate`` runs as it is from directory ``where``, to which a URDF arm's
    ``[plant] urdf`` and a model file (``model = "..."``), relative to their config, are made
    relative (an absolute one is kept)."""
    import tomlkit

    data = tomlkit.parse(config.path.read_text())

    def relocate(table, key: str) -> None:
        if table is not None and isinstance(table.get(key), str) and not Path(str(table[key])).is_absolute():
            target = (config.path.parent / str(table[key])).resolve()
            table[key] = Path(os.path.relpath(target, where.resolve())).as_posix()

    relocate(data.get("plant"), "urdf")
    relocate(data, "model")  # model = "identified.toml"

    def put(table, key: str, value, why: str = "tuned") -> None:
        """``value`` at ``key``, commented with what it replaced (the old comment may no longer hold)."""
        was = table.get(key)
        item = tomlkit.item(value)
        item.comment(f"{why}; was {tomlkit.dumps({key: was}).split('=', 1)[1].strip()}" if was is not None
                     else why)
        table[key] = item

    control = data.setdefault("control", tomlkit.table())
    # A designed config's numbers become the tuned file's own: it gives every gain.
    design = "gains" in control
    if design:
        del control["gains"]
        if "feedforward" not in control:
            control["feedforward"] = config.control.feedforward
    for name in ("K1", "K2", "K3", "K4", "K5", "KI", "eps"):
        v, why = _vector(values, name), "tuned"
        if v is None and design and name != "eps":
            v, why = getattr(config.control, name), "designed"
        if v is not None:
            scalar = len(v) == 1 and name != "eps" and not isinstance(control.get(name), list)
            put(control, name, v[0] if scalar else list(v), why)
    for i in range(3):
        key = f"rho{i + 1}"
        if key in values:
            if isinstance(control.get(key), dict):
                put(control[key], "const", values[key])
            else:
                put(control, key, values[key])
    for key in ("settling_time", "pole_ratio"):
        if key in values:
            put(data["force"], key, values[key])
    tuned = apply(config, values).force
    if design:
        force = data.setdefault("force", tomlkit.table())
        force["type"] = "pid"
        if "tf" not in force:
            put(force, "tf", list(tuned.tf), "designed")
    for gain in PID_GAINS:
        searched = _vector(values, gain) is not None
        if searched or design:
            v = getattr(tuned, gain)
            put(data["force"], gain, v[0] if len(v) == 1 and not isinstance(data["force"].get(gain), list) else list(v),
                "tuned" if searched else "designed")
    if "bandwidth" in values:
        put(data["estimator"], "bandwidth", values["bandwidth"])
    return header + tomlkit.dumps(data)


def _finish(config, config_path, dims, history, finalists, out, seed, verify, box, sampler, workers, scheduler,
            progress, meta, say, entered) -> TuneResult:
    chosen = finalists[0]
    best = next(r for r in history if r["candidate"] == chosen["candidate"])
    values = {d.key: best[d.key] for d in dims}
    n_rerank = (1 + RERANK_FACTOR) * meta["draws"]
    header = (f"# Tuned by `python -m runtime tune {config_path.name} --draws {meta['draws']} --budget "
              f"{meta['budget']} --seed {seed}`: candidate {best['candidate']} of {len(history)}, cost "
              f"{chosen['cost']:.4g} on {n_rerank} draws\n# (the worst over the draws of the position and force "
              f"errors over their targets, plus the torque-headroom penalty; <= 1 meets every target on every "
              f"draw).\n# Everything else is {config_path.name}'s.\n")
    tuned = out / "tuned.toml"
    with atomic_path(tuned) as tmp:
        tmp.write_text(tuned_toml(config, values, header, out))
    fresh = None
    if verify:
        say(f"verifying candidate {best['candidate']} on {verify} fresh draws")
        where = out / "verify"
        table = sweep.run_sweep(str(tuned), verify, box, sampler, seed + 1, where, workers=workers,
                                scheduler=scheduler, resume=(where / "sweep.json").exists(), progress=progress)
        fresh = sweep.summarize(sweep.read_table(table), load_chosen(tuned))
    start = next((r for r in history if r["candidate"] == 0), None)
    summary = {"best": values, "cost": chosen["cost"], "candidate": best["candidate"],
               "tuning_cost": best["cost"], "rerank": {"draws": n_rerank, "seed": seed + 2, "finalists": finalists},
               "start_cost": start["cost"] if start else math.nan, "evaluated": len(history),
               "cut": sum(r["stage"] == "cut" for r in history), "draws": meta["draws"], "seed": seed,
               "bounds": {d.key: [d.lower, d.upper] for d in dims}, "optimizer": "CMA-ES (cma), log-space",
               "verify": None if fresh is None else {
                   "draws": verify, "seed": seed + 1, "pass_rate": fresh["variants"]["robust"]["pass_rate"],
                   "pass_rate_required": fresh["pass_rate_required"], "pass": fresh["pass"],
                   "worst_position_error_max": fresh["variants"]["robust"]["worst_position_error_max"],
                   "worst_force_error_rms_relative": fresh["variants"]["robust"]["worst_force_error_rms_relative"],
                   "failed": fresh["variants"]["robust"]["failed"]},
               "search_time_s": max(r["wall_s"] for r in history), "wall_time_s": time.perf_counter() - entered}
    write_json(summary, out / "summary.json")
    plot_convergence(history, out / "convergence.png", config_path.name, chosen=best["candidate"])
    return TuneResult(values=values, cost=chosen["cost"], evaluated=len(history), config_path=tuned, summary=summary)


def plot_convergence(history: Sequence[Mapping], path: Path, title: str, chosen: int | None = None) -> None:
    """Each candidate's cost, cut and fully run ones apart, the best so far, the line of every
    target met, and the ``chosen`` candidate (the reranking's winner)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    idx = np.array([r["candidate"] for r in history])
    c = np.array([r["cost"] for r in history])
    cut = np.array([r["stage"] == "cut" for r in history])
    ax.semilogy(idx[~cut], c[~cut], "o", ms=3, alpha=0.6, label="run on every draw")
    ax.semilogy(idx[cut], c[cut], "x", ms=4, alpha=0.6, color="grey", label="cut on the probe draw")
    order = np.argsort(idx)
    ax.semilogy(idx[order], np.minimum.accumulate(c[order]), "-", color="C3", label="best so far")
    if chosen is not None:
        pick = idx == chosen
        ax.semilogy(idx[pick], c[pick], "*", ms=14, color="gold", mec="k", label="chosen on 5x the draws")
    ax.axhline(1.0, color="green", ls=":", label="every target met on every draw")
    ax.axhline(INFEASIBLE, color="k", ls="--", lw=0.8, label="infeasible above")
    label_axes(ax, "candidate", "cost: worst value / target over the draws",
               f"tune {title}: {len(history)} candidates, {int(cut.sum())} cut early")
    save_figure(fig, path)


# The settings ``tune --frontier`` sweeps: one tuning per value.
FRONTIER_KEYS = ("tau_max", "encoder_bits")


def variant_toml(config: Config, key: str, value: float) -> str:
    """``config``'s TOML with one hardware setting changed: ``tau_max`` (N m, the motors, the
    controller's clip and the target alike) or ``encoder_bits`` (2^bits counts on q and theta)."""
    import tomlkit

    data = tomlkit.parse(config.path.read_text())
    n = config.robot.n
    if key == "tau_max":
        data.setdefault("actuators", tomlkit.table())["tau_max"] = [float(value)] * n
        data.setdefault("control", tomlkit.table())["tau_max"] = [float(value)] * n
        data.setdefault("targets", tomlkit.table())["tau_max"] = float(value)
    elif key == "encoder_bits":
        sensors = data.setdefault("sensors", tomlkit.table())
        for signal in ("q", "theta"):
            entry = sensors.get(signal)
            entry = entry if isinstance(entry, dict) else tomlkit.inline_table()
            entry["counts_per_rev"] = 2 ** int(value)
            sensors[signal] = entry
    else:
        raise InputError(f"--frontier: unknown key {key!r}; known: {list(FRONTIER_KEYS)}")
    return f"# {config.path.name} with {key} = {value:g} (tune --frontier)\n" + tomlkit.dumps(data)


def parse_frontier(text: str) -> tuple[str, list[float]]:
    """``KEY=V1,V2,...`` -> (KEY, values), with a one-line error naming what is wrong."""
    key, sep, rest = text.partition("=")
    if not sep or key not in FRONTIER_KEYS:
        raise InputError(f"--frontier must be KEY=V1,V2,... with KEY one of {list(FRONTIER_KEYS)}, got {text!r}")
    try:
        values = [float(v) for v in rest.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--frontier {key}: the values must be comma-separated numbers, got {rest!r}") from None
    ok = (lambda v: v > 0 and math.isfinite(v)) if key == "tau_max" else (lambda v: v == int(v) and 4 <= v <= 32)
    bad = [v for v in values if not ok(v)]
    if not values or bad:
        want = "numbers > 0 (N m)" if key == "tau_max" else "integers in 4..32"
        raise InputError(f"--frontier {key}: the values must be {want}, got {rest!r}")
    return key, values


def tune_frontier(config_path: str | Path, key: str, values: Sequence[float], out: Path,
                  report: Callable[[dict], None] | None = None, **options) -> list[dict]:
    """:func:`tune` once per value of ``key``; writes frontier.csv and frontier.png in ``out``.

    Each value gets its own config (``out/<key>_<value>/base.toml``) and search
    directory beside it, so ``resume`` continues every point. ``report`` gets
    each value's row as it finishes; ``options`` are :func:`tune`'s.
    """
    config = load_chosen(config_path)
    rows = []
    for v in values:
        where = out / f"{key}_{v:g}"
        where.mkdir(parents=True, exist_ok=True)
        base = where / "base.toml"
        with atomic_path(base) as tmp:
            tmp.write_text(variant_toml(config, key, v))
        result = tune(base, out=where / "search", **options)
        fresh = result.summary["verify"] or {}
        rows.append({"key": key, "value": v, "cost": result.cost, "pass_rate": fresh.get("pass_rate", math.nan),
                     "worst_position_error_max": fresh.get("worst_position_error_max", math.nan),
                     "worst_force_error_rms_relative": fresh.get("worst_force_error_rms_relative", math.nan),
                     "tuned": str(result.config_path)})
        if report:
            report(rows[-1])
    with atomic_path(out / "frontier.csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot_frontier(rows, config, out / "frontier.png")
    return rows


def plot_frontier(rows: Sequence[Mapping], config: Config, path: Path) -> None:
    """The best achievable worst-case position and force error against the swept setting."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = rows[0]["key"]
    x = [r["value"] for r in rows]
    tg = config.targets
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (metric, target, label) in zip(axes, (
            ("worst_position_error_max", tg.position_error_max, "worst position error (rad)"),
            ("worst_force_error_rms_relative", tg.force_error_rms_relative, "worst force error RMS / peak"))):
        ax.semilogy(x, [r[metric] for r in rows], "o-", label="tuned, on fresh draws")
        ax.axhline(target, color="red", ls=":", label="target")
        for r in rows:
            ax.annotate(f"{r['pass_rate']:.0%}", (r["value"], r[metric]), textcoords="offset points",
                        xytext=(4, 4), fontsize=7)
        label_axes(ax, "torque limit (N m)" if key == "tau_max" else "encoder bits", label)
    fig.suptitle(f"{config.path.name}: the best the tuner finds at each {key} (labels: pass rate on fresh draws)")
    save_figure(fig, path)

"""One draw of a robustness campaign: its mismatched model and plant, its run, and its row.

As in the paper and in ``runtime simulate``, the true plant is the config's
``[plant]`` and each draw perturbs every uncertain parameter of the
controller's *model* within the box (the contact surface's included). The
controller is then designed on that model as a user would: P1 from (21) and
the force PID tuned on the model's linear sigma loop. A draw that fails is a
row with its reason, not an exception.

A config whose ``[model]`` gives its own values (an identified model) turns
this round: the model is what it is, and each draw is a true plant from the
model's ``box``, the question a user with a measured model asks.
"""

from __future__ import annotations

import dataclasses
import logging
import traceback
from functools import lru_cache

import numpy as np
from scipy.stats import qmc

from codegen.config import Config, model_parameters
from runtime import verdict
from runtime.design import load_designed
from runtime.errors import InputError

SAMPLERS = ("random-sign", "uniform", "lhs")

VARIANTS = ("robust", "nominal", "rigid")

# Every draw's metrics: the worst joint's and constraint's, then each of them (metric_keys).
METRICS = ("position_error_max", "position_error_rms", "force_error_max", "force_error_rms",
           "force_error_rms_relative", "constraint_residual_max", "tau_max", "lambda_min", "tau_max_whole_run",
           "tau_saturated_fraction")



def metric_keys(config: Config) -> list[str]:
    """METRICS, then the per-joint and per-constraint figures the verdict checks, then a contact
    model's and an approach's (runtime.metrics)."""
    contact = ("lambda_max", "penetration_max", "slip_max", "friction_max") if config.contact_model else ()
    approach = ("contact_time", "impact_force_max", "contact_settle_time") if config.approach else ()
    return [*METRICS, *(f"position_error_max_q{j + 1}" for j in config.alpha),
            *(f"{k}_{i + 1}" for i in range(config.robot.m)
              for k in ("force_error_rms_relative", "lambda_min")), *contact, *approach]



def draw_checks(row: dict, config: Config) -> list[verdict.Check]:
    """A draw's verdict, as ``simulate`` would give it: its status is its stop, if not "ok"."""
    return verdict.checks(row, config, stopped=None if row["status"] == "ok" else row["status"])



def passes(row: dict, config: Config) -> bool:
    """A draw that met every target of ``config``."""
    return verdict.passed(draw_checks(row, config))



def contact_ranges(config: Config) -> list[tuple[int, str, float, float]]:
    """(row, "mu" or "stiffness", lowest, highest) for each range a surface's contact gives."""
    out = []
    for row, c in enumerate(config.contact or ()):
        for key, span in (("mu", c.mu_range), ("stiffness", c.stiffness_range)):
            if span is not None:
                out.append((row, key, *span))
    return out


DEFAULT_BOX = 0.10  # --box: the factors' half-width around [plant], where [model] is a mismatch


def drawn_parameters(config: Config) -> tuple[str, ...]:
    """What a draw moves: the model's uncertain parameters around [plant] (a mismatch), or the
    plant's boxed ones across an explicit model's box (the model then stays as it is given)."""
    if config.model is None:
        return config.robot.uncertain
    return config.box.boxed(config.robot.param_names) if config.box is not None else ()


def campaign_box(config: Config, box: float | None) -> float:
    """The factors' half-width: ``--box`` (default :data:`DEFAULT_BOX`) around [plant], or 1
    across an explicit model's box, whose intervals give each parameter its own width."""
    if config.model is None:
        return DEFAULT_BOX if box is None else box
    if box is not None:
        raise InputError(f"--box: {config.path.name}'s [model] gives its values and their box, which sets each "
                         "parameter's width: drop --box, or edit [model] box")
    if not drawn_parameters(config):
        raise InputError(f"{config.path.name}: [model] gives no box, and a campaign draws the plant from it: "
                         "add one (box = \"10 %\", or a width per parameter)")
    return 1.0


def n_factors(config: Config) -> int:
    """A draw's factors: one per drawn parameter (:func:`drawn_parameters`), then one per contact range."""
    return len(drawn_parameters(config)) + len(contact_ranges(config))


def drawn_contact(config: Config, factors: np.ndarray, box: float) -> tuple[Config, dict[str, float]]:
    """``config`` with its true contact drawn: each range's factor in [-box, box] maps onto
    [lowest, highest], linearly for mu and in log for the stiffness (a decade counts the same
    anywhere). The damping follows the stiffness as sqrt(k / k0), keeping its ratio to critical,
    and mu_static follows mu, keeping its ratio (or equal to it, from mu = 0). Also the drawn
    values, by column name (``mu_<row>``, ``stiffness_<row>``, 1-based)."""
    ranges = contact_ranges(config)
    if not ranges or len(factors) == 0:  # no range, or a caller that draws the model only (tune)
        return config, {}
    contact = list(config.contact)
    values = {}
    for (row, key, lo, hi), f in zip(ranges, factors):
        u = 0.5 * (1.0 + float(f) / box) if box > 0 else 0.5
        c = contact[row]
        if key == "mu":
            mu = lo + u * (hi - lo)
            static = c.mu_static * mu / c.mu if c.mu > 0 else mu
            contact[row] = dataclasses.replace(c, mu=mu, mu_static=static)
            values[f"mu_{row + 1}"] = mu
        else:
            k = float(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))))
            contact[row] = dataclasses.replace(c, stiffness=k, damping=c.damping * np.sqrt(k / c.stiffness))
            values[f"stiffness_{row + 1}"] = k
    return dataclasses.replace(config, contact=tuple(contact)), values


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



def campaign_factors(config: Config, n_draws: int, box: float, sampler: str, seed: int) -> np.ndarray:
    """Every draw's factors (:func:`n_factors`): the model's by ``sampler``, then the contact
    ranges' spread over the range (uniformly where the model's are random-sign: a range is a
    span to cover, not a box of corners), from a seed of their own."""
    model = draw_factors(n_draws, len(drawn_parameters(config)), box, sampler, seed)
    n_contact = len(contact_ranges(config))
    if not n_contact:
        return model
    spread = "uniform" if sampler == "random-sign" else sampler
    return np.hstack([model, draw_factors(n_draws, n_contact, box, spread, seed + CONTACT_SEED)])


# Offsets the contact ranges' seed from the model's, so that adding a range leaves the model draws as they were.
CONTACT_SEED = 7919


@lru_cache(maxsize=None)
def worker_state(config_path: str):
    """Per process, once: the config and its library."""
    from runtime.library import load
    # A draw cancelled by Ctrl-C is the user's wish; the worker need not warn of it.
    logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)
    config = load_designed(config_path, say=lambda msg: None)
    return config, load(config.structure, say=lambda msg: None)



def p_model_for(config: Config, factors: np.ndarray) -> np.ndarray:
    """The model parameters of one draw: plant x (1 + factor) on the uncertain ones, or an
    explicit model's own values."""
    if config.model is not None:
        return model_parameters(config)
    scale = dict(zip(config.robot.uncertain, 1.0 + np.asarray(factors)))
    return np.array([v * scale.get(k, 1.0) for k, v in zip(config.robot.param_names, config.plant)])



def sensor_seed_for(config: Config, draw: int) -> int:
    """Each draw's sensors get noise of their own, reproducible from the config's seed."""
    return config.sensors.seed + draw



def p_plant_for(config: Config, unmodelled_friction: float) -> np.ndarray:
    """The true plant: ``[plant]``, with ``unmodelled_friction`` added to every link's viscous
    friction (N m s/rad), which the model keeps at the config's values."""
    extra = {k: unmodelled_friction for k in config.robot.link_friction}
    return np.array([v + extra.get(k, 0.0) for k, v in zip(config.robot.param_names, config.plant)])



def drawn_plant(config: Config, factors: np.ndarray, box: float = 1.0) -> Config:
    """``config`` with its true plant a point of an explicit model's box: per drawn parameter
    (:func:`drawn_parameters`), factor -box is its lowest end and +box its highest. The start and
    the reference are then found on that plant, as on a robot. A mismatch's config is unchanged."""
    if config.model is None or not len(factors):
        return config
    names = config.robot.param_names
    plant = dict(zip(names, config.plant))
    lower, upper = dict(zip(names, config.box.lower)), dict(zip(names, config.box.upper))
    for k, f in zip(drawn_parameters(config), factors):
        plant[k] = lower[k] + 0.5 * (1.0 + float(f) / box) * (upper[k] - lower[k])
    return dataclasses.replace(config, plant=tuple(plant[k] for k in names))



def variant_config(config: Config, variant: str) -> Config:
    """``robust``: the config's law; ``nominal``: the same law with rho = 0 (nominal backstepping);
    ``rigid``: the config unchanged, run under the rigid-joint baseline (:mod:`runtime.analyses.baseline`)."""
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
             rho: np.ndarray | None = None, samples: bool = False, unmodelled_friction: float = 0.0,
             box: float = 0.1) -> dict:
    """One closed-loop simulation of a mismatched model; failures become a row, not an exception.

    ``rho`` (3 x len(RHO_SIGNALS) coefficients) replaces the config's bounds;
    ``samples`` adds, under "samples", the points :func:`runtime.analyses.bounds.fit_bound` fits on.
    """
    config, lib = worker_state(config_path)
    return draw_row(config, lib, draw, factors, variant, check_bounds, rho, samples, unmodelled_friction, box)



def draw_row(config: Config, lib, draw: int, factors: np.ndarray, variant: str = "robust",
             check_bounds: bool = False, rho: np.ndarray | None = None, samples: bool = False,
             unmodelled_friction: float = 0.0, box: float = 0.1) -> dict:
    """:func:`run_draw` on a loaded ``config`` and its library: ``t_stop`` is t_end, or when the run
    stopped. ``factors`` holds the model's (in [-box, box]), then the contact ranges' (:func:`n_factors`)."""
    from runtime.errors import ControllerFault
    from runtime.loop import simulate

    moved = drawn_parameters(config)
    factors = np.asarray(factors, dtype=float)
    model_factors = factors[:len(moved)]
    drawn, contact_values = drawn_contact(drawn_plant(config, model_factors, box), factors[len(moved):], box)
    row = {"draw": draw, "variant": variant, **{f"d_{k}": float(f) for k, f in zip(moved, model_factors)},
           **contact_values}
    try:
        cfg = variant_config(drawn, variant)
        if rho is not None:  # bounds under test (suggest-bounds)
            coeffs = np.asarray(rho, dtype=float).reshape(cfg.control.rho.shape)
            cfg = dataclasses.replace(cfg, control=dataclasses.replace(cfg.control, rho=coeffs))
        p_plant, p_model = p_plant_for(cfg, unmodelled_friction), p_model_for(config, model_factors)
        if variant == "rigid":
            from runtime.analyses.baseline import simulate_rigid
            result = simulate_rigid(cfg, lib, p_plant=p_plant, p_model=p_model)
        else:
            result = simulate(cfg, lib, p_plant=p_plant, p_model=p_model, sensor_seed=sensor_seed_for(config, draw))
        row.update(status="ok", detail="", t_stop=cfg.simulation.t_end,
                   **{k: result.metrics[k] for k in metric_keys(config)})
        if check_bounds and variant == "robust":  # rho = 0 bounds nothing
            from runtime.analyses import bounds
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
    drawn = [f"{key}_{row + 1}" for row, key, _, _ in contact_ranges(config)]
    return ["draw", "variant", "status", "t_stop", *metric_keys(config), *(BOUND_COLUMNS if check_bounds else ()),
            *[f"d_{k}" for k in drawn_parameters(config)], *drawn, "detail"]

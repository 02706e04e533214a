"""How well identification does on simulated robots: ``make identification-study``.

For each arm (the paper's, the UR5), on the hardware task's sensors:

* **accuracy**: plants whose every unknown (masses, centres of mass, inertias, K, T, F, c,
  the payload) is off the config's by +-30 % (the sign from a seed the identification never
  sees), each excited, logged and identified: the relative errors of T, F, K and of the
  link-side base parameters;
* **targets**: the hardware task on each of those plants, its controller built on the
  identified model (``model = "identified.toml"``), over sensor seeds 1-6, with the config's
  own gains; and for a plant those do not hold, with the gains ``fjr tune`` finds on the
  identified box (:data:`TUNE_BUDGET` candidates);
* **coverage**: one such plant identified again and again with fresh sensor and drive noise:
  per identified parameter, how often its box (+- k standard errors) holds the truth.

Writes ``identification.json`` and the figures ``identification.png`` (the identified
parameters' errors with their boxes, one plant per arm) and ``coverage.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = {"paper": ROOT / "configs" / "paper_fig4_hardware.toml", "ur5": ROOT / "configs" / "ur5_table_hardware.toml"}
SPREAD = 0.3
HIDDEN = 7_777_000  # offsets the plants' seeds from anything the identification is given
TORQUE_NOISE = 0.05  # N m per joint, white: the drives' current noise


def drawn_plant(config, seed: int) -> np.ndarray:
    from codegen.identification import KNOWN
    rng = np.random.default_rng(HIDDEN + seed)
    return np.array([v if KNOWN.fullmatch(k) else v * (1 + SPREAD * rng.choice([-1.0, 1.0]))
                     for k, v in zip(config.robot.param_names, config.plant)])


def plant_config_text(config, plant: np.ndarray, sensor_seed: int, model: str | None) -> str:
    """The config's TOML with [plant]'s values set to ``plant``, [sensors] seed, and (with
    ``model``) ``model = "..."`` in place of [model]'s mismatch."""
    import tomlkit

    from runtime.modelfile import model_table
    data = tomlkit.parse(config.path.read_text())
    values = model_table(config, plant)
    for key, item in values.items():
        data["plant"][key] = item
    if "urdf" in data["plant"]:
        data["plant"]["urdf"] = str((config.path.parent / str(data["plant"]["urdf"])).resolve())
    data["sensors"]["seed"] = sensor_seed
    if model is not None:
        del data["model"]
        text = tomlkit.dumps(data)
        return f'model = "{model}"\n' + text
    return tomlkit.dumps(data)


def identified(arm: str, plant_seed: int, noise_seed: int, excite: dict) -> dict:
    """One experiment on the drawn plant, identified: values, standard errors, base parameters."""
    from codegen.config import load_config
    from codegen.identification import regressor
    from runtime import excitation, identify
    config = load_config(CONFIGS[arm])
    plant = drawn_plant(config, plant_seed)
    fourier = excitation.Fourier(excite["omega"], np.array(excite["q0"]), np.array(excite["a"]),
                                 np.array(excite["b"]))
    log, _ = excitation.run(config, fourier, excite["repeats"], seed=noise_seed, torque_noise=TORQUE_NOISE,
                            p_plant=plant)
    ident = identify.identify(config, [log])
    beta_true = ident.P @ regressor(config.robot).split(plant)[0]
    names = config.robot.param_names
    truth, got = dict(zip(names, plant)), dict(zip(names, ident.values))
    box = ident.box()
    return {
        "plant_seed": plant_seed, "noise_seed": noise_seed,
        "identified": {k: {"value": got[k], "truth": truth[k], "se": se, "in_box": box[k][0] <= truth[k] <= box[k][1]}
                       for k, se in ident.identified.items()},
        "uncertain": list(ident.uncertain),
        "base": [{"name": n, "value": float(b), "truth": float(t), "se": float(s)}
                 for n, b, t, s in zip(ident.base_names, ident.base, beta_true, ident.base_se)],
        "model_file": identify.model_file(ident),
    }


def _run_task(task: Path) -> dict:
    """One hardware task simulated and judged: passed, and the targets it missed."""
    from runtime import verdict
    from runtime.design import load_designed
    from runtime.errors import ControllerFault
    from runtime.library import load
    from runtime.loop import simulate
    cfg = load_designed(task, say=lambda msg: None)
    lib = load(cfg.structure, say=lambda msg: None)
    try:
        metrics, stopped = simulate(cfg, lib).metrics, None
    except ControllerFault as fault:
        metrics, stopped = (fault.result.metrics if fault.result is not None else {}), type(fault).__name__
    checks = verdict.checks(metrics, cfg, stopped=stopped) if metrics else []
    return {"passed": bool(checks) and verdict.passed(checks),
            "failed": [c.key for c in checks if not c.passed] if checks else ["stopped"]}


def targets(arm: str, plant_seed: int, model_file: str, sensor_seed: int, where: str) -> dict:
    """The hardware task on the drawn plant with its controller on the identified model."""
    from codegen.config import load_config
    config = load_config(CONFIGS[arm])
    folder = Path(where) / f"{arm}_{plant_seed}_{sensor_seed}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "identified.toml").write_text(model_file)
    task = folder / "task.toml"
    task.write_text(plant_config_text(config, drawn_plant(config, plant_seed), sensor_seed, "identified.toml"))
    return {"plant_seed": plant_seed, "sensor_seed": sensor_seed, **_run_task(task)}


TUNE_BUDGET = 60  # candidates of `fjr tune` on a plant the config's own gains do not hold


def tuned_targets(arm: str, plant_seed: int, where: str) -> dict:
    """For a plant the config's hand-set gains do not hold: ``fjr tune`` on the identified box
    (2 draws a candidate, 6 fresh ones to verify), then the hardware task with the tuned gains
    over sensor seeds 1-6, as for :func:`targets`."""
    import subprocess

    import tomlkit
    folder = Path(where) / f"{arm}_{plant_seed}_1"
    proc = subprocess.run([sys.executable, "-m", "runtime", "tune", "task.toml", "--draws", "2", "--budget",
                           str(TUNE_BUDGET), "--verify", "6", "--workers", "1", "--out", "tune"],
                          cwd=folder, capture_output=True, text=True)
    tuned = folder / "tune" / "tuned.toml"
    if not tuned.exists():
        return {"plant_seed": plant_seed, "tuned": False, "why": proc.stderr.strip()[-300:], "runs": []}
    runs = []
    for seed in range(1, 7):
        data = tomlkit.parse(tuned.read_text())
        data["sensors"]["seed"] = seed
        task = tuned.parent / f"seed{seed}.toml"
        task.write_text(tomlkit.dumps(data))
        runs.append({"sensor_seed": seed, **_run_task(task)})
    return {"plant_seed": plant_seed, "tuned": True, "tune_exit": proc.returncode, "runs": runs}


def _design(arm: str, period: float, repeats: int) -> dict:
    from codegen.config import load_config
    from runtime import excitation
    config = load_config(CONFIGS[arm])
    d = excitation.design(config, harmonics=4, period=period)
    f = d.fourier
    return {"omega": f.omega, "q0": f.q0.tolist(), "a": f.a.tolist(), "b": f.b.tolist(), "repeats": repeats,
            "condition": d.condition}


def study(arm: str, plants: int, runs: int, workers: int, out: Path, say, coverage_seed: int = 100) -> dict:
    excite = _design(arm, 10.0, 4)
    say(f"{arm}: trajectory designed, condition {excite['condition']:.4g}")
    with ProcessPoolExecutor(workers) as pool:
        fits = list(pool.map(identified, [arm] * plants, range(1, plants + 1), [1] * plants, [excite] * plants))
        say(f"{arm}: {plants} plants identified")
        jobs = [(arm, f["plant_seed"], f["model_file"], s, str(out / "tasks")) for f in fits for s in range(1, 7)]
        runs_t = list(pool.map(targets, *zip(*jobs)))
        say(f"{arm}: {len(runs_t)} runs on the identified models, {sum(r['passed'] for r in runs_t)} passed")
        failing = sorted({r["plant_seed"] for r in runs_t if not r["passed"]})
        tuned = list(pool.map(tuned_targets, [arm] * len(failing), failing, [str(out / "tasks")] * len(failing)))
        if failing:
            say(f"{arm}: plants {failing} tuned on their identified boxes: "
                f"{sum(r['passed'] for t in tuned for r in t['runs'])} of {6 * len(failing)} runs passed")
        cover = list(pool.map(identified, [arm] * runs, [1] * runs, range(coverage_seed, coverage_seed + runs),
                              [excite] * runs))
        say(f"{arm}: {runs} identifications of plant 1 with fresh noise")
    return {"excite": excite, "fits": fits, "targets": runs_t, "tuned": tuned, "coverage": cover}


def summary(result: dict) -> dict:
    """The headline figures of one arm's study (its coverage of the box +- COVERAGE_K standard errors)."""
    from runtime.identify import COVERAGE_K
    motor, link = [], []
    for fit in result["fits"]:
        for k, v in fit["identified"].items():
            if k[0] in "ktf" and k[1:].isdigit():
                motor.append(abs(v["value"] - v["truth"]) / abs(v["truth"]))
        for b in fit["base"]:
            if b["name"][0] not in "ktf" and b["truth"] != 0 and b["se"] < 0.05 * abs(b["truth"]):
                link.append(abs(b["value"] - b["truth"]) / abs(b["truth"]))
    motor_missing = sorted({k for fit in result["fits"] for k in fit["uncertain"] if k[0] in "ktf"})
    counts: dict[str, list[bool]] = {}
    for run in result["coverage"]:
        for k, v in run["identified"].items():
            counts.setdefault(k, []).append(abs(v["value"] - v["truth"]) <= COVERAGE_K * v["se"])
    return {
        "condition": result["excite"]["condition"],
        "motor_max_relative_error": max(motor), "link_base_max_relative_error": max(link) if link else None,
        "motor_not_identified": motor_missing,
        "targets_passed": sum(r["passed"] for r in result["targets"]), "targets_runs": len(result["targets"]),
        "targets_failed": [r for r in result["targets"] if not r["passed"]],
        "tuned_plants": [t["plant_seed"] for t in result["tuned"]],
        "tuned_passed": sum(r["passed"] for t in result["tuned"] for r in t["runs"]),
        "tuned_runs": 6 * len(result["tuned"]),
        "coverage": {k: {"held": sum(v), "runs": len(v)} for k, v in counts.items()},
    }


def plot(results: dict, out: Path) -> None:
    from runtime.identification_figures import plot_parameters
    import matplotlib.pyplot as plt
    from runtime.outputs import save_figure
    from runtime.identify import COVERAGE, COVERAGE_K
    for arm, r in results.items():
        fit = r["fits"][0]
        names = list(fit["identified"])
        v = np.array([fit["identified"][k]["value"] for k in names])
        se = np.array([fit["identified"][k]["se"] for k in names])
        t = np.array([fit["identified"][k]["truth"] for k in names])
        plot_parameters(names, v, COVERAGE_K * se, t, out / f"identification_{arm}.png",
                        f"{CONFIGS[arm].name}: identified on a plant 30 % off, +- {COVERAGE_K:g} standard errors",
                        "the truth")
    fig, ax = plt.subplots(figsize=(11, 3.8))
    ax.set_xticks([])
    x0 = 0
    for arm, r in results.items():
        cov = summary(r)["coverage"]
        names = list(cov)
        share = [cov[k]["held"] / cov[k]["runs"] for k in names]
        ax.bar(np.arange(x0, x0 + len(names)), 100 * np.array(share), label=arm)
        for i, k in enumerate(names):
            ax.text(x0 + i, 1, k, rotation=90, fontsize=7, ha="center", va="bottom", color="w")
        x0 += len(names) + 1
    ax.axhline(100 * COVERAGE, color="k", ls="--", lw=1, label=f"claimed: {COVERAGE:.0%} (+- {COVERAGE_K:g} standard errors)")
    ax.set_ylim(0, 118)
    ax.set_ylabel("box holds the truth (% of runs)")
    ax.legend(fontsize=8, loc="upper center", ncol=3)
    save_figure(fig, out / "coverage.png", dpi=100)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", default="paper,ur5")
    p.add_argument("--plants", type=int, default=6)
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="build/identification")
    p.add_argument("--coverage-seed", type=int, default=1000,
                   help="the first noise seed of the coverage runs (COVERAGE_K was calibrated on seeds 100-199)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    def say(line: str) -> None:
        print(f"[{time.perf_counter() - started:6.0f} s] {line}", file=sys.stderr, flush=True)

    results = {arm: study(arm, args.plants, args.runs, args.workers, out, say, args.coverage_seed)
               for arm in args.arms.split(",")}
    report = {arm: summary(r) for arm, r in results.items()}
    (out / "identification.json").write_text(json.dumps({"summary": report, "results": results}, indent=1,
                                                        default=float) + "\n")
    plot(results, out)
    print(json.dumps(report, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())

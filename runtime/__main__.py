"""Command line: ``python -m runtime simulate CONFIG --out DIR``.

Errors a user can fix (config, library, initial state) print one line and exit
with status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

from codegen.config import ConfigError, load_config
from runtime.figure import draw
from runtime.initial import InitialStateError
from runtime.library import Library, LibraryError, load
from runtime.firmware import scenario_header
from runtime.outputs import atomic_path, run_record, write_csv, write_json
from runtime.errors import ControllerFault
from runtime.simulate import SimulationInterrupted, SimulationResult, simulate
from runtime.sweep import SAMPLERS
from runtime.tuning import settling_time


def _write(result: SimulationResult, out: Path, lib: Library, figure: bool, why: str | None,
           elapsed: float) -> None:
    write_csv(result, out / "trajectory.csv")
    record = run_record(result, lib.path, lib.manifest.model_hash)
    record["wall_time_s"] = elapsed
    record["stopped"] = why
    write_json(record, out / "run.json")
    write_json(result.metrics, out / "metrics.json")
    if figure and len(result.t) > 1:
        draw(result, out / "figure.png")


def _simulate(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    lib = load(config.structure)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    print(f"simulating {config.path.name}: {config.simulation.n_steps} samples of "
          f"{config.simulation.control_period:g} s in {lib.path.name} ...", flush=True)
    try:
        result = simulate(config, lib, progress=_progress if sys.stderr.isatty() else None)
    except ControllerFault as fault:
        _write(fault.result, out, lib, not args.no_figure, str(fault), time.perf_counter() - start)
        print(f"error: {fault}; wrote the {len(fault.result.t)} samples before it to {out}/", file=sys.stderr)
        return 1
    except SimulationInterrupted as stop:
        _write(stop.result, out, lib, not args.no_figure, "interrupted (Ctrl-C)", time.perf_counter() - start)
        print(f"interrupted: saved the {len(stop.result.t)} samples computed so far to {out}/", file=sys.stderr)
        return 130
    elapsed = time.perf_counter() - start
    _write(result, out, lib, not args.no_figure, None, elapsed)
    m = result.metrics
    print(f"{result.status_text} in {elapsed:.2f} s; after {config.simulation.metrics_from:g} s: "
          f"position error max {m['position_error_max']:.3g} rad, force error rms "
          f"{m['force_error_rms']:.3g} ({m['force_error_rms_relative']:.2%} of peak), "
          f"residual max {m['constraint_residual_max']:.2g}; wrote {out}/")
    return 0


def _progress(done: int, total: int) -> None:
    print(f"\r  {done}/{total} samples ({done / total:.0%})", end="\n" if done == total else "",
          file=sys.stderr, flush=True)


def _tune_force(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    result = simulate(config)
    res = result.resolved
    if res.loops is None:
        print(f"{config.path.name}: the force controller has fixed gains; nothing is tuned")
        return 0
    for j, loop, g in zip(config.sigma, res.loops, res.pid):
        print(f"joint {j + 1}: loop gamma/(T s^2 + F s + K) with T={loop.T:.4g}, F={loop.F:.4g}, "
              f"K={loop.K:.4g}, gamma={loop.gamma:.4g}")
        print(f"  PID kp={g.kp:.6g} ki={g.ki:.6g} kd={g.kd:.6g} tf={g.tf:g}: "
              f"2 % settling time {settling_time(loop, g):.3f} s")
    return 0


def _export_scenario(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    lib = load(config.structure)
    short = dataclasses.replace(config, simulation=dataclasses.replace(
        config.simulation, t_end=config.simulation.control_period))
    text = scenario_header(config, lib, simulate(short, lib))
    out = Path(args.out)
    with atomic_path(out) as tmp:
        tmp.write_text(text)
    print(f"wrote {out}")
    return 0


def _precision(args: argparse.Namespace) -> int:
    from runtime import precision

    config = load_config(args.config)
    double = load(config.structure)
    single = load(config.structure, precision="float")
    p = precision.controller_precision(simulate(config, double), double, single)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s = precision.summary(p, config.simulation.metrics_from)
    write_json(s, out / "precision.json")
    precision.draw(p, out / "precision.png")
    for k, v in s.items():
        print(f"{k}: {v:.3g}")
    print(f"wrote {out}/precision.json and precision.png")
    return 0


def _select_joints(args: argparse.Namespace) -> int:
    from codegen import selection
    from codegen.motion import SurfaceError

    # With sigma = "auto" the table is wanted most when no candidate is sound, and
    # loading would then refuse the config: keep the provisional split here.
    config = load_config(args.config, choose_sigma=False)
    try:
        candidates = selection.evaluate(config)
    except SurfaceError as exc:
        raise ConfigError(f"{config.path.name}: {exc}") from None
    table, best = selection.report(config, candidates)
    print(f"{config.path.name}: candidate force-controlled joints along the desired motion")
    print(table)
    return 0 if best is not None and (config.sigma_auto or best == config.sigma) else 3


def _bounds(args: argparse.Namespace) -> int:
    from runtime import bounds

    config = load_config(args.config)
    result = simulate(config, load(config.structure))
    b = bounds.check(result)
    print(f"{config.path.name}: the real uncertainty terms against the bounds over the whole run, "
          f"t = 0 to {result.t[-1]:g} s (the differenced terms of rho2, rho3 from the second sample)")
    for name, what in (("rho1", "|eta1| (20)"), ("rho2", "|theta'^d_alpha| (23)"), ("rho3", "|eta3| (25)")):
        r = b[name]
        since = (f"holds from t={r['holds_from']:.4g} s on" if math.isfinite(r["holds_from"])
                 else "does not hold at the end of the run")
        worst = f"{r['worst_ratio']:.3g}" + (" (rho = 0, term not)" if math.isinf(r["worst_ratio"]) else "")
        print(f"  {name} vs {what:<22} held in {r['held_fraction']:.2%} of samples; worst ratio "
              f"{worst} at t={r['worst_t']:.4g} s; {since}")
        print(f"  {'':<29}after metrics_from = {config.simulation.metrics_from:g} s: held in "
              f"{r['held_fraction_after_metrics_from']:.2%}; worst ratio {r['worst_ratio_after_metrics_from']:.3g}"
              f" at t={r['worst_t_after_metrics_from']:.4g} s")
    return 0


def _whole_run(b: dict) -> str:
    """A sweep summary's whole-run figures for one bound (from t = 0, start-up included)."""
    if "worst_ratio_whole_run" not in b:
        return "no whole-run figures in this table"
    since = (f"held from t={b['latest_holds_from']:.4g} s on in every draw" if math.isfinite(b["latest_holds_from"])
             else f"held at the end in {b['draws_where_it_holds_at_the_end']:.1%} of draws")
    return (f"from t = 0 held on {b['held_fraction_mean_whole_run']:.2%} of samples, always held in "
            f"{b['draws_where_it_always_held_whole_run']:.1%} of draws, worst ratio "
            f"{b['worst_ratio_whole_run']:.3g}, {since}")


def _suggest_bounds(args: argparse.Namespace) -> int:
    from runtime import sweep

    out = Path(args.out)
    s = sweep.suggest_bounds(args.config, args.draws, args.margin, args.seed, out, args.workers,
                             progress=sys.stderr.isatty(), affine=args.affine)
    write_json({k: v for k, v in s.items() if k != "fragment"}, out / "suggest.json")
    print(s["fragment"], end="")
    v = s["verify"]
    for k, r in enumerate(s["rounds"]):
        under = "the config's rho" if r["rho"] is None else "the previous round's fit"
        terms = ", ".join(f"{t:.4g}" for t in r["largest_terms"])
        ratios = ", ".join(f"{w:.3g}" for w in r["worst_ratio"])
        print(f"  round {k}, under {under}: largest terms {terms}; worst term/bound {ratios}")
    print(f"verified on {v['draws']} fresh draws: {v['completed']} completed, pass rate {v['pass_rate']:.1%}, "
          f"failures {v['failed'] or 'none'}")
    for name, b in v.get("bounds", {}).items():
        print(f"  {name}: after metrics_from always held in {b['draws_where_it_always_held']:.1%} of draws, worst "
              f"ratio {b['worst_ratio']:.3g}; {_whole_run(b)}")
    print(f"wrote {out}/bounds.toml and suggest.json")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from runtime import sweep

    variants = ["robust"] + [v for v in (args.compare.split(",") if args.compare else []) if v]
    out = Path(args.out)
    start = time.perf_counter()
    table = sweep.run_sweep(args.config, args.draws, args.box, args.sampler, args.seed, out, variants,
                            args.workers, args.scheduler, args.resume, progress=sys.stderr.isatty(),
                            check_bounds=args.bounds, unmodelled_friction=args.unmodelled_friction)
    rows = sweep.read_table(table)
    config = load_config(args.config)
    summary = sweep.summarize(rows, config.targets)
    summary["wall_time_s"] = time.perf_counter() - start
    write_json(summary, out / "summary.json")
    sweep.plot(rows, out / "cdf.png", config.targets)
    figures = "cdf.png"
    if args.bounds:
        sweep.plot_bounds(rows, out / "bounds.png")
        figures += ", bounds.png"
    robust = [r for r in rows if r["variant"] == "robust" and r["status"] == "ok"]
    if robust:
        worst = max(robust, key=lambda r: r["position_error_max"])
        _, lib = sweep._worker_state(str(Path(args.config).resolve()))
        factors = sweep.draw_factors(args.draws, len(config.robot.uncertain), args.box, args.sampler,
                                     args.seed)[worst["draw"]]
        draw(simulate(config, lib, plant=sweep.plant_for(config, args.unmodelled_friction),
                      model=sweep.model_for(config, factors), sensor_seed=sweep.sensor_seed_for(config, worst["draw"])),
             out / "worst_draw.png")
    for variant, s in summary["variants"].items():
        print(f"{variant}: {s['completed']}/{s['draws']} completed, pass rate {s['pass_rate']:.1%}; worst "
              f"position error {s['worst_position_error_max']:.3g} rad, worst force RMS "
              f"{s['worst_force_error_rms_relative']:.2%} of peak; failures {s['failed'] or 'none'}")
        for name, b in s.get("bounds", {}).items():
            print(f"  {name}: after metrics_from held on {b['held_fraction_mean']:.1%} of samples (mean over draws), "
                  f"always held in {b['draws_where_it_always_held']:.1%} of draws, worst ratio "
                  f"{b['worst_ratio']:.3g}; {_whole_run(b)}")
    print(f"wrote {table}, summary.json, {figures} and worst_draw.png in {summary['wall_time_s']:.0f} s")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from runtime.figure import draw_side_by_side

    results = []
    for path in args.configs:
        config = load_config(path)
        try:
            results.append(simulate(config))
        except ControllerFault as fault:
            print(f"{config.path.name}: {fault}; drawing the {len(fault.result.t)} samples before it", file=sys.stderr)
            results.append(fault.result)
    draw_side_by_side(results, Path(args.out))
    print(f"wrote {args.out}")
    return 0


def _frontier(args: argparse.Namespace) -> int:
    from runtime import frontier

    config = load_config(args.config)
    limits = [float(v) for v in args.tau_max.split(",") if v]
    bits = [int(v) for v in args.bits.split(",") if v]
    if any(v <= 0 for v in limits) or any(not 4 <= b <= 32 for b in bits):
        raise ValueError(f"--tau-max must be > 0 and --bits in 4..32, got {args.tau_max!r} and {args.bits!r}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def say(r: dict) -> None:
        print(f"  {r['sweep']} = {r['value']:g}: {r['status']}, position error {r['position_error_max']:.3g} rad, "
              f"force RMS {r['force_error_rms_relative_worst']:.2%}, |tau| <= {r['tau_max_whole_run']:.3g} N m",
              flush=True)

    rows = frontier.frontier(config, limits, bits, progress=say)
    frontier.write(rows, out / "frontier.csv")
    frontier.plot(rows, config, out / "frontier.png")
    print(f"wrote {out}/frontier.csv and frontier.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m runtime", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="simulate a config with its generated library")
    p.add_argument("config")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-figure", action="store_true", help="skip figure.png")
    p.set_defaults(run=_simulate)
    p = sub.add_parser("tune-force", help="show the force PID tuning of a config")
    p.add_argument("config")
    p.set_defaults(run=_tune_force)
    p = sub.add_parser("export-scenario", help="write a config's resolved numbers as a C header")
    p.add_argument("config")
    p.add_argument("--out", required=True, help="header file to write")
    p.set_defaults(run=_export_scenario)
    p = sub.add_parser("bounds", help="check rho1..rho3 against the real uncertainty terms")
    p.add_argument("config")
    p.set_defaults(run=_bounds)
    p = sub.add_parser("sweep", help="Monte Carlo over the uncertainty box, on Dask")
    p.add_argument("config")
    p.add_argument("--draws", type=int, required=True)
    p.add_argument("--box", type=float, default=0.10, help="relative half-width of the box (default 0.10)")
    p.add_argument("--sampler", default="random-sign", choices=SAMPLERS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--compare", default="", help="baselines on the same draws, comma-separated: nominal (rho = 0), "
                   "rigid (computed torque + PI force, joints assumed rigid)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--bounds", action="store_true", help="also check rho1..rho3 against the real terms")
    p.add_argument("--unmodelled-friction", type=float, default=0.0, metavar="C",
                   help="add C N m s/rad of viscous friction to every link of the plant only (default 0)")
    p.add_argument("--out", required=True)
    p.set_defaults(run=_sweep)
    p = sub.add_parser("suggest-bounds", help="fit rho1..rho3 (constant or affine) on draws, verify on fresh ones")
    p.add_argument("config")
    p.add_argument("--draws", type=int, required=True)
    p.add_argument("--margin", type=float, default=0.2, help="relative margin over the largest term (default 0.2)")
    p.add_argument("--affine", action="store_true",
                   help="fit each rho as const + coefficients on the error norms it may use (a linear program)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", required=True)
    p.set_defaults(run=_suggest_bounds)
    p = sub.add_parser("select-joints", help="score every choice of force-controlled joints")
    p.add_argument("config")
    p.set_defaults(run=_select_joints)
    p = sub.add_parser("compare", help="runs of several configs side by side: torque, lambda and the errors")
    p.add_argument("configs", nargs="+")
    p.add_argument("--out", required=True, help="PNG file to write")
    p.set_defaults(run=_compare)
    p = sub.add_parser("frontier", help="position and force error against the torque limit and encoder bits")
    p.add_argument("config")
    p.add_argument("--tau-max", default="10,20,30,50,100", help="torque limits in N m (default 10,20,30,50,100)")
    p.add_argument("--bits", default="14,16,18,20,22", help="encoder resolutions in bits (default 14,16,18,20,22)")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(run=_frontier)
    p = sub.add_parser("precision", help="compare the float and double controller builds")
    p.add_argument("config")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(run=_precision)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ConfigError, LibraryError, InitialStateError, ValueError) as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("interrupted before any sample was computed; nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

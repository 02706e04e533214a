"""Command line: ``fjr simulate CONFIG --out DIR`` (or ``python -m runtime``), and the analyses beside it.

Exit status: 0 every target met, 1 stopped (a fatal status), 2 bad input (one
line naming the key or value; ``--debug`` shows the traceback), 3 a target
missed, 130 interrupted. Modules load inside the commands, so that ``--help``
answers at once and a Ctrl-C while loading gets one line.
"""

from __future__ import annotations

import time

STARTED = time.perf_counter()

import argparse  # noqa: E402 - after the clock, which times the whole command
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from runtime import interrupts  # noqa: E402 - signal and contextlib only

EXIT_PASS, EXIT_STOPPED, EXIT_BAD_INPUT, EXIT_MISSED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
EXIT_TERMINATED = 143  # interrupted by SIGTERM: as by Ctrl-C, with the shell's own code for it
SAMPLERS = ("random-sign", "uniform", "lhs")  # runtime.analyses.draws.SAMPLERS, without importing it for --help


def _input_error(message: str) -> Exception:
    """A bad option value, reported in one line with the option's name (runtime.errors.InputError)."""
    from runtime.errors import InputError
    return InputError(message)


def _integer_from(lowest: int):
    """An argparse type: an integer >= ``lowest``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lowest}, got {text!r}") from None
        if v < lowest:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lowest}, got {text!r}")
        return v
    return parse


_positive_int, _non_negative_int = _integer_from(1), _integer_from(0)


def _share(text: str) -> float:
    """An argparse type: a share of a whole, 0 to 1 (a budget of 500 % or -1 % judges nothing)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a share in [0, 1], got {text!r}") from None
    if not 0 <= v <= 1:
        raise argparse.ArgumentTypeError(f"must be a share in [0, 1], got {text!r}")
    return v


def _open_fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1), got {text!r}") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1), got {text!r}")
    return v


def _digits(text: str) -> int:
    v = _positive_int(text)
    if v > 17:
        raise argparse.ArgumentTypeError(f"must be 1..17 significant digits (17 is lossless), got {text!r}")
    return v


def _out_dir(text: str) -> Path:
    """``--out`` as a directory, made if missing and checked writable before any work; an existing
    file is refused."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise _input_error(f"--out {text}: is an existing file; name a directory (it is made if missing)")
    _writable(out, text)
    return out


def _writable(folder: Path, text: str) -> None:
    """``folder`` made if missing, and a file written in it and removed; else one line on --out ``text``."""
    import tempfile

    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise _input_error(f"--out {text}: cannot write there ({exc.strerror or exc})") from None


# The reach check follows the motion in 0.01 s Newton steps, about 0.3 ms each:
# beyond this horizon it would take longer than the run itself.
REACH_HORIZON = 100.0


def _load(path, experiment: bool = False):
    """Read a config, choose its sigma and design its gains if it asks: every verb but
    select-joints and pose works on a config ready to run. An identification experiment's
    config ([reference] excitation) only where ``experiment``."""
    from runtime.design import load_designed
    config = load_designed(path)
    if not experiment:
        _refuse_experiment(config)
    return config


def _refuse_experiment(config) -> None:
    if config.excitation is not None:
        raise _input_error(f"{config.path.name}: [reference] excitation is an identification experiment, which "
                           "fjr simulate and realtime run (and run-excitation, identify read); this verb needs a "
                           "task's [reference] (q and lambda)")


def _check_reachable(config, lib=None) -> None:
    """The desired motion on the plant's surface, inside the URDF's limits and on the free side of
    the surface, before anything is simulated (by the library's compiled phi, J, or the VM's)."""
    import dataclasses

    from codegen.config import ConfigError
    from codegen.motion import SurfaceError, beyond_limits
    from codegen.selection import coarse_motion

    sim = config.simulation
    if sim.t_end > REACH_HORIZON:
        print(f"note: the desired motion's reach is checked up to t = {REACH_HORIZON:g} s of {sim.t_end:g} s",
              file=sys.stderr)
        config = dataclasses.replace(config, simulation=dataclasses.replace(sim, t_end=REACH_HORIZON))
    try:
        t, q, dq = coarse_motion(config, lib.phi_J if lib is not None else None)
    except SurfaceError as exc:
        raise ConfigError(f"{config.path.name}: [reference] {exc}; nothing was simulated "
                          f"(`python -m runtime select-joints` shows the motion's reach)") from None
    beyond = beyond_limits(config.joint_limits, t, q, dq)
    if beyond:
        raise ConfigError(f"{config.path.name}: [reference] the desired motion's {beyond}; nothing was simulated")
    if config.arm is not None:
        import numpy as np

        from codegen.robots.urdf import flange_side
        for k, phi in flange_side(config.robot, config.arm, config.surfaces, q[0], np.array(config.plant)).items():
            if phi > 0:
                raise ConfigError(
                    f"{config.path.name}: [plant.surfaces[{k}]] its normal points out of the surface: at the start "
                    f"the TCP is on it and the flange ({config.arm.tool}) {phi:.3g} m inside it; a surface's normal "
                    "points into it, the way the tool pushes (down, nz = -1, for a table below the tool); "
                    "nothing was simulated")


def _progress(done: int, total: int) -> None:
    print(f"\r  {done}/{total} samples ({done / total:.0%})", end="\n" if done == total else "",
          file=sys.stderr, flush=True)


def _simulate(args: argparse.Namespace) -> int:
    config = _load(args.config, experiment=True)
    if config.excitation is not None:
        return _simulate_experiment(args, config)
    if args.no_figure:
        return _simulate_drawing(args, config, None)
    from runtime.painter import Painter
    with Painter(config) as painter:  # forked now, so that it imports matplotlib while the run simulates
        return _simulate_drawing(args, config, painter)


def _simulate_drawing(args: argparse.Namespace, config, painter) -> int:
    from runtime import verdict
    from runtime.errors import ControllerFault
    from runtime.library import load
    from runtime.outputs import run_record, write_csv, write_json, write_npz, write_run
    from runtime.loop import SimulationInterrupted, check_memory, simulate

    out = _out_dir(args.out)
    sim = config.simulation
    if args.decimate > sim.n_steps:
        raise _input_error(f"--decimate {args.decimate} is more than the run's {sim.n_steps} steps: it would keep "
                           f"the first and the last sample only; give at most {sim.n_steps}")
    lib = load(config.structure)
    check_memory(config, lib, args.decimate)
    _check_reachable(config, lib)
    run, against = simulate, ""
    if args.plant == "mujoco":
        from runtime import mjcf, mjplant
        mjcf.describe(config)  # a robot MuJoCo's model does not express, before any work
        run, against = mjplant.simulate, f", MuJoCo {mjcf.require_mujoco().__version__} as the plant"
    print(f"simulating {config.path.name}: {sim.n_steps + 1} samples of {sim.control_period:g} s in "
          f"{lib.path.name}{against} ...", flush=True)
    for note in config.notes:
        print(f"  note: {note}")
    loop_start = time.perf_counter()
    stopped = interrupted = None
    try:
        result = run(config, lib, progress=_progress if sys.stderr.isatty() else None, decimate=args.decimate)
    except ControllerFault as fault:
        result, stopped = fault.result, fault
    except SimulationInterrupted as stop:
        result, interrupted = stop.result, stop
    loop_time = time.perf_counter() - loop_start
    computed = result.metrics["samples_computed"]
    why = (f"{type(stopped).__name__} at t={stopped.t:.6g} s" if stopped else
           f"interrupted at t={result.t[-1] if len(result.t) else 0:.6g} s" if interrupted else None)
    checks = verdict.checks(result.metrics, config, stopped=why, springs=args.plant == "mujoco")
    trajectory = f"trajectory.{args.format}"

    def write_trajectory(path: Path) -> None:
        if args.format == "csv":
            write_csv(result, path, args.precision)
        else:
            write_npz(result, path)

    def write_record(path: Path, written) -> None:
        record = run_record(result, lib.path, lib.manifest.model_hash)
        record.update(plant_engine=args.plant, from_urdf=list(config.notes), stopped=str(stopped) if stopped else None, interrupted=interrupted is not None or written.interrupted,
                      samples_computed=computed, samples_kept=len(result.t), decimate=args.decimate,
                      verdict="PASS" if verdict.passed(checks) else "FAIL", files=list(written.files),
                      loop_time_s=loop_time, wall_time_s=time.perf_counter() - STARTED)
        write_json(record, path)

    steps = [(trajectory, write_trajectory),
             ("metrics.json", lambda p: write_json({**result.metrics, "verdict": verdict.record(checks)}, p))]
    if painter is not None and len(result.t) > 1:
        painter.start(result, out)
        steps.append(("figure.png", painter.finish))
    # The verdict first: a write that fails (a full disk) must not cost the user the answer.
    for c in checks:
        print(c.line())
    if "start_residual" in result.metrics:
        print(f"      start on its surface to |phi| = {result.metrics['start_residual']:.3g} (converged: <= "
              f"{result.metrics['start_residual_tolerance']:.3g} for this arm and surface)")
    print(verdict.summary_line(checks), flush=True)
    try:
        written = write_run(out, steps, ("run.json", write_record))
    except OSError as exc:
        where = out / Path(exc.filename).name if exc.filename else out  # named as it would have been, not staged
        print(f"stopped: cannot write {where} ({exc.strerror or exc}); {out}/ is as it was before this run",
              file=sys.stderr)
        return EXIT_STOPPED
    if written.leftovers:
        print(f"note: removed what killed runs left in {out}/: {', '.join(written.leftovers)}", file=sys.stderr)
    if written.removed:
        print(f"note: removed the earlier run's {', '.join(written.removed)} from {out}/, which this run did not "
              "write", file=sys.stderr)
    if written.abandoned_at:
        print(f"interrupted again while writing {written.abandoned_at}: abandoned this run's files; "
              f"{out}/ is as it was before it", file=sys.stderr)
        return EXIT_INTERRUPTED
    if config.approach is not None:
        m = result.metrics
        from runtime.metrics import IMPACT_WINDOW
        settle = m["contact_settle_time"]
        settled = (f"settled in {settle:.3g} s" if settle < IMPACT_WINDOW - 2 * config.simulation.control_period
                   else f"not settled within {IMPACT_WINDOW:g} s")
        print(f"contact at t={m['contact_time']:.4g} s: impact {m['impact_force_max']:.3g} N, {settled}; "
              f"metrics from {config.simulation.metrics_from:g} s after it"
              if math.isfinite(m["contact_time"]) else "the tool never reached its surface")
    kept = f" ({len(result.t)} kept, every {args.decimate}th)" if args.decimate > 1 else ""
    saved = f"{', '.join(written.files)} in {out}/"
    if interrupted:
        print(f"interrupted at t={result.t[-1] if len(result.t) else 0:g} s: saved the {computed} samples computed"
              f"{kept} of {sim.n_steps + 1}: {saved}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if written.interrupted:
        print(f"interrupted while writing: finished all of {saved} for the {computed} samples{kept}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if stopped:
        print(f"stopped: {stopped}; saved the {computed} samples up to it{kept}: {saved}", file=sys.stderr)
        return EXIT_STOPPED
    print(f"loop {loop_time:.2f} s, command {time.perf_counter() - STARTED:.2f} s; {computed} samples{kept}; "
          f"wrote {saved}")
    return EXIT_PASS if verdict.passed(checks) else EXIT_MISSED


def _tune_force(args: argparse.Namespace) -> int:
    from runtime.library import load
    from runtime.loop import controller_at_start
    from runtime.tuning import settling_time

    config = _load(args.config)
    _, res = controller_at_start(config, load(config.structure))
    if res.loops is None:
        print(f"{config.path.name}: the force controller has fixed gains; nothing is tuned")
        return EXIT_PASS
    for j, loop, g in zip(config.sigma, res.loops, res.pid):
        print(f"joint {j + 1}: loop gamma/(T s^2 + F s + K) with T={loop.T:.4g}, F={loop.F:.4g}, "
              f"K={loop.K:.4g}, gamma={loop.gamma:.4g}")
        print(f"  PID kp={g.kp:.6g} ki={g.ki:.6g} kd={g.kd:.6g} tf={g.tf:g}: "
              f"2 % settling time {settling_time(loop, g):.3f} s")
    return EXIT_PASS


PLANTS = ("own", "mujoco")


def _export_mjcf(args: argparse.Namespace) -> int:
    import numpy as np

    from runtime import mjcf
    from runtime.library import load
    from runtime.mjplant import start
    from runtime.outputs import atomic_path

    config = _load(args.config)
    mjcf.describe(config)
    out = _file_out(args.out, "MJCF")
    _, x0, model = start(config, load(config.structure))
    with atomic_path(out) as tmp:
        tmp.write_text(model.xml)
    n = config.robot.n
    print(f"wrote {out}: {n} links with their motor rotors and springs, {len(model.stiffness)} surface(s) of "
          f"{', '.join(f'{k:.3g}' for k in model.stiffness)} N/m; the start is qpos = "
          f"{np.round(np.r_[x0[:n], x0[2 * n:3 * n]], 6).tolist()}")
    return EXIT_PASS


def _compare_plants(args: argparse.Namespace) -> int:
    from runtime.analyses import plants

    config = _load(args.config)
    out = _out_dir(args.out)
    from runtime import mjcf
    mjcf.describe(config)
    mjcf.require_mujoco()
    print(f"comparing plants on {config.path.name}: the generated library's, then MuJoCo's ...", flush=True)
    summary = plants.compare(config, out, progress=_progress if sys.stderr.isatty() else None)
    for line in plants.table(summary):
        print(line)
    print(f"verdict: {'PASS' if summary['pass'] else 'FAIL'}, {plants.verdict_words(summary)}")
    print(f"wrote compare-plants.json and compare-plants.png in {out}/")
    return EXIT_PASS if summary["pass"] else EXIT_MISSED


def _export_scenario(args: argparse.Namespace) -> int:
    from codegen.config import ConfigError
    from runtime.errors import ControllerFault
    from runtime.firmware import scenario_header
    from runtime.library import load
    from runtime.outputs import atomic_path
    from runtime.loop import simulate

    config = _load(args.config)
    if config.drivers != config.alpha:
        raise ConfigError(f"{config.path.name}: export-scenario writes q^d as one sinusoid per position joint, but "
                          f"with sigma = \"auto\" the position joints {[j + 1 for j in config.alpha]} follow a motion "
                          f"solved on the surface; give the reference on the position joints instead")
    out = _file_out(args.out, "header")
    lib = load(config.structure)
    try:
        result = simulate(config, lib)
    except ControllerFault as fault:
        raise ConfigError(f"{config.path.name}: not exported, the scenario does not reach t_end: {fault}") from None
    with atomic_path(out) as tmp:
        tmp.write_text(scenario_header(config, lib, result))
    print(f"wrote {out} (the scenario runs to t_end = {config.simulation.t_end:g} s)")
    return EXIT_PASS


def _precision(args: argparse.Namespace) -> int:
    from runtime.analyses import precision
    from runtime.library import load
    from runtime.outputs import write_json
    from runtime.loop import simulate

    config = _load(args.config)
    out = _out_dir(args.out)
    double = load(config.structure)
    single = load(config.structure, precision="float")
    p = precision.controller_precision(simulate(config, double), double, single)
    s = precision.summary(p, config.simulation.metrics_from)
    with interrupts.deferred() as stop:  # both files or neither
        write_json(s, out / "precision.json")
        precision.plot(p, out / "precision.png")
    if stop.requested:
        print(f"interrupted: {out}/precision.json and precision.png were finished first", file=sys.stderr)
        return EXIT_INTERRUPTED
    for k, v in s.items():
        print(f"{k}: {v:.3g}")
    print(f"wrote {out}/precision.json and precision.png")
    return EXIT_PASS


def _select_joints(args: argparse.Namespace) -> int:
    from codegen import selection
    from codegen.config import ConfigError, load_config
    from codegen.motion import SurfaceError

    # Read, not chosen: with sigma = "auto" the table is wanted most when no
    # candidate is sound, and choosing would then refuse the config.
    config = load_config(args.config)
    _refuse_experiment(config)
    try:
        candidates = selection.evaluate(config)
    except SurfaceError as exc:
        raise ConfigError(f"{config.path.name}: {exc}") from None
    table, best = selection.report(config, candidates)
    print(f"{config.path.name}: candidate force-controlled joints along the desired motion")
    print(table)
    print(selection.verdict(config, candidates))
    return EXIT_PASS if selection.sound(config, candidates) else EXIT_MISSED


def _pose(args: argparse.Namespace) -> int:
    from codegen.config import ConfigError, load_config
    from runtime.analyses import pose

    config = load_config(args.config)
    _refuse_experiment(config)
    out = _file_out(args.out, ".toml")
    near = None
    if args.near is not None:
        try:
            near = [float(v) for v in args.near.split(",")]
        except ValueError:
            raise _input_error(f"--near must be joint angles in rad separated by commas, got {args.near!r}") from None
    found = pose.solve(config, near, seed=args.seed)
    print(f"{config.path.name}: the TCP on its surface with the tool along the normal, sigma = "
          f"{[j + 1 for j in found.sigma]}: |det J_sigma| / prod |J_i| = {found.J_sigma_ratio:.3g}, "
          f"|det D| / prod |D_ii| = {found.D_ratio:.3g}")
    print("\n".join(pose.margins_text(config, found)))
    pose.write(config, found, out)
    try:
        _check_reachable(load_config(out))
    except ConfigError as exc:
        print(f"wrote {out}, but its motion about the pose is not one to run: {exc}", file=sys.stderr)
        return EXIT_MISSED
    print(f"wrote {out}: the drivers' offsets and [initial] q_sigma_guess; its motion stays on the surface "
          "and inside the limits")
    return EXIT_PASS


def _modes(args: argparse.Namespace) -> int:
    from runtime.analyses import modes
    from runtime.library import load

    config = _load(args.config)
    lib = load(config.structure)
    lin = modes.linearise(config, lib, settle=args.settle)
    print(f"{config.path.name}: the closed loop linearised at rest in contact after {lin.settled:g} s, "
          f"over one control period of {lib.path.name}" + (f" ({lin.note})" if lin.note else ""))
    found = modes.modes(lin, config.robot.n)
    print("\n".join(modes.table(found, args.count)))
    growing = [md for md in found if md.grows]
    if growing:
        worst = growing[0]
        print(f"verdict: FAIL, {len(growing)} mode(s) grow, the fastest at {worst.rate:.4g} 1/s "
              f"({worst.frequency:.4g} Hz) in joints {[j for j, _ in worst.joints]}")
        return EXIT_MISSED
    slow = found[0]
    print(f"verdict: PASS, every mode decays; the slowest at {slow.rate:.4g} 1/s (time constant "
          f"{-1 / slow.rate:.3g} s) in joints {[j for j, _ in slow.joints]}")
    return EXIT_PASS


def _bounds(args: argparse.Namespace) -> int:
    from runtime.analyses import bounds
    from runtime.errors import ControllerFault
    from runtime.library import load
    from runtime.loop import simulate

    config = _load(args.config)
    stopped = None
    try:
        result = simulate(config, load(config.structure))
    except ControllerFault as fault:
        result, stopped = fault.result, fault
        if len(result.t) < 3:
            print(f"error: {fault}; too few samples before it to check the bounds", file=sys.stderr)
            return EXIT_STOPPED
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
        after = f"  {'':<29}after metrics_from = {config.simulation.metrics_from:g} s: "
        if result.t[-1] < config.simulation.metrics_from:  # nothing measured there: say so, not nan
            print(after + f"no samples (the run stopped at t={result.t[-1]:.4g} s)")
            continue
        print(after + f"held in {r['held_fraction_after_metrics_from']:.2%}; worst ratio "
              f"{r['worst_ratio_after_metrics_from']:.3g} at t={r['worst_t_after_metrics_from']:.4g} s")
    if stopped:
        print(f"stopped: {stopped}; the figures above cover the run up to it", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_PASS


def _whole_run(b: dict) -> str:
    """A sweep summary's whole-run figures for one bound (from t = 0, start-up included)."""
    if "worst_ratio_whole_run" not in b:
        return "no whole-run figures in this table"
    since = (f"held from t={b['latest_holds_from']:.4g} s on in every draw" if math.isfinite(b["latest_holds_from"])
             else f"held at the end in {b['draws_where_it_holds_at_the_end']:.1%} of draws")
    return (f"from t = 0 held on {b['held_fraction_mean_whole_run']:.2%} of samples, always held in "
            f"{b['draws_where_it_always_held_whole_run']:.1%} of draws, worst ratio "
            f"{b['worst_ratio_whole_run']:.3g}, {since}")


def _sweep_verdict(summary: dict, variant: str = "robust") -> str:
    s = summary["variants"][variant]
    required = summary["pass_rate_required"]
    word = "PASS" if summary["pass"] else "FAIL"
    return (f"verdict: {word}, {s['pass_rate']:.1%} of the {s['draws']} draws met every target "
            f"({'at least' if summary['pass'] else 'below'} the required {required:.1%}, [targets] pass_rate)")


def _interrupted_sweep(stop, what: str) -> int:
    print(f"interrupted: {stop.saved} of {stop.total} draws are saved in {stop.table}; {what}", file=sys.stderr)
    return EXIT_INTERRUPTED


def _suggest_bounds(args: argparse.Namespace) -> int:
    from runtime.analyses import suggest
    from runtime.analyses.sweep import SweepInterrupted
    from runtime.outputs import write_json

    out = _out_dir(args.out)
    try:
        s = suggest.suggest_bounds(args.config, args.draws, args.margin, args.seed, out, args.workers,
                                 progress=sys.stderr.isatty(), affine=args.affine)
    except SweepInterrupted as stop:
        return _interrupted_sweep(stop, "run the same command again to continue where it stopped")
    write_json({k: v for k, v in s.items() if k != "fragment"}, out / "suggest.json")
    print(s["fragment"], end="")
    v = s["verify"]
    for k, r in enumerate(s["rounds"]):
        under = "the config's rho" if r["rho"] is None else "the previous round's fit"
        terms = ", ".join(f"{t:.4g}" for t in r["largest_terms"])
        ratios = ", ".join(f"{w:.3g}" for w in r["worst_ratio"])
        print(f"  round {k}, under {under}: largest terms {terms}; worst term/bound {ratios}")
    print(f"checked on {v['draws']} fresh draws: {v['completed']} completed, pass rate {v['pass_rate']:.1%}, "
          f"failures {v['failed'] or 'none'}")
    held_everywhere = True
    for name, b in v.get("bounds", {}).items():
        always = round(b["draws_where_it_always_held"] * v["completed"])
        held_everywhere &= always == v["draws"]
        print(f"  {name}: after metrics_from held on every sample in {always} of the {v['draws']} fresh draws "
              f"({always / v['draws']:.1%}), worst ratio {b['worst_ratio']:.3g}; {_whole_run(b)}")
    print(f"wrote {out}/bounds.toml and suggest.json")
    required = s["pass_rate_required"]
    if not held_everywhere:
        print("verdict: FAIL, a fitted bound did not hold on every fresh draw: fit on more draws or raise --margin")
        return EXIT_MISSED
    if not v["pass_rate"] >= required:
        print(f"verdict: FAIL, the bounds held, but only {v['pass_rate']:.1%} of the fresh draws met every target "
              f"under them (required {required:.1%}): the law needs larger rho than the terms it bounds")
        return EXIT_MISSED
    print(f"verdict: PASS, every fitted bound held on every sample after metrics_from in every fresh draw, and "
          f"{v['pass_rate']:.1%} of them met every target")
    return EXIT_PASS


def _sweep(args: argparse.Namespace) -> int:
    from runtime.analyses import draws, sweep, sweep_figures
    from runtime.figure import plot_run
    from runtime.outputs import write_json
    from runtime.loop import simulate

    variants = ["robust"] + [v for v in (args.compare.split(",") if args.compare else []) if v]
    out = _out_dir(args.out)
    try:
        table = sweep.run_sweep(args.config, args.draws, args.box, args.sampler, args.seed, out, variants,
                                args.workers, args.scheduler, args.resume, progress=sys.stderr.isatty(),
                                check_bounds=args.bounds, unmodelled_friction=args.unmodelled_friction)
    except sweep.SweepInterrupted as stop:
        return _interrupted_sweep(stop, "continue with the same command and --resume")
    rows = sweep.read_table(table)
    config = _load(args.config)
    summary = sweep.summarize(rows, config)
    summary["wall_time_s"] = time.perf_counter() - STARTED
    write_json(summary, out / "summary.json")
    sweep_figures.plot_errors(rows, out / "cdf.png", config)
    figures = ["cdf.png"]
    if args.bounds:
        sweep_figures.plot_bounds(rows, out / "bounds.png")
        figures.append("bounds.png")
    robust = [r for r in rows if r["variant"] == "robust" and r["status"] == "ok"]
    if robust:
        worst = max(robust, key=lambda r: r["position_error_max"])
        _, lib = draws.worker_state(str(Path(args.config).resolve()))
        box = draws.campaign_box(config, args.box)
        factors = draws.campaign_factors(config, args.draws, box, args.sampler, args.seed)[worst["draw"]]
        moved = len(draws.drawn_parameters(config))
        drawn, _ = draws.drawn_contact(draws.drawn_plant(config, factors[:moved], box), factors[moved:], box)
        plot_run(simulate(drawn, lib, p_plant=draws.p_plant_for(drawn, args.unmodelled_friction),
                          p_model=draws.p_model_for(config, factors[:moved]),
                          sensor_seed=draws.sensor_seed_for(config, worst["draw"])), out / "worst_draw.png")
        figures.append("worst_draw.png")
    for variant, s in summary["variants"].items():
        print(f"{variant}: {s['completed']}/{s['draws']} completed, pass rate {s['pass_rate']:.1%}; worst "
              f"position error {s['worst_position_error_max']:.3g} rad, worst force RMS "
              f"{s['worst_force_error_rms_relative']:.2%} of peak (worst constraint); failures {s['failed'] or 'none'}")
        each = ", ".join(f"{k} {v:.1%}" for k, v in s["pass_rate_each"].items())
        print(f"  passed per target: {each}")
        for name, b in s.get("bounds", {}).items():
            print(f"  {name}: after metrics_from held on {b['held_fraction_mean']:.1%} of samples (mean over draws), "
                  f"always held in {b['draws_where_it_always_held']:.1%} of draws, worst ratio "
                  f"{b['worst_ratio']:.3g}; {_whole_run(b)}")
    print(f"wrote {table.name}, summary.json, {', '.join(figures)} in {out}/ in {summary['wall_time_s']:.0f} s")
    print(_sweep_verdict(summary))
    return EXIT_PASS if summary["pass"] else EXIT_MISSED


def _worst_and_failed(v: dict) -> str:
    """The verify's worst errors over the draws that ran to the end, and the others by their cause."""
    pos, force = v["worst_position_error_max"], v["worst_force_error_rms_relative"]
    errors = (f"worst position error {pos:.3g} rad, worst force RMS {force:.2%}" if math.isfinite(pos)
              and math.isfinite(force) else "no error to report: no fresh draw ran to the end")
    failed = ", ".join(f"{why} on {count}" for why, count in sorted(v["failed"].items()))
    return errors + (f"; stopped early: {failed} of {v['draws']} draws" if failed else "")


def _tune(args: argparse.Namespace) -> int:
    from runtime.analyses import autotune

    frontier = autotune.parse_frontier(args.frontier) if args.frontier else None
    out = _out_dir(args.out)
    options = dict(draws=args.draws, budget=args.budget, seed=args.seed, workers=args.workers,
                   scheduler=args.scheduler, resume=args.resume, verify=args.verify, box=args.box,
                   sampler=args.sampler, integral=not args.no_integral, progress=sys.stderr.isatty())
    say = (lambda line: print(f"  {line}", flush=True))
    try:
        if frontier:
            def say(r: dict) -> None:
                print(f"  {r['key']} = {r['value']:g}: cost {r['cost']:.3g}, pass rate {r['pass_rate']:.1%} on fresh "
                      f"draws, worst position error {r['worst_position_error_max']:.3g} rad, worst force RMS "
                      f"{r['worst_force_error_rms_relative']:.2%} ({r['tuned']})", flush=True)

            autotune.tune_frontier(args.config, *frontier, out, report=say, **options)
            print(f"wrote {out}/frontier.csv and frontier.png")
            return EXIT_PASS
        result = autotune.tune(args.config, out=out, report=say, **options)
    except autotune.TuneInterrupted as stop:
        print(f"interrupted: {stop.evaluated} of {stop.budget} candidates are saved in {stop.out}; continue with the "
              f"same command and --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    s = result.summary
    rr = s["rerank"]
    print(f"chosen: candidate {s['candidate']} of {s['evaluated']} ({s['cut']} cut early), cost {s['cost']:.4g} on "
          f"{rr['draws']} draws, the best of {len(rr['finalists'])} finalists (tuning cost {s['tuning_cost']:.4g} on "
          f"{s['draws']}; the start's {s['start_cost']:.4g}; <= 1 meets every target)")
    print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in s["best"].items()))
    print(f"wrote tuned.toml, summary.json, history.csv and convergence.png in {out}/; the command took "
          f"{time.perf_counter() - STARTED:.0f} s (the search {s['search_time_s']:.0f} s)")
    v = s["verify"]
    if v is None:
        met = s["cost"] <= 1.0
        print(f"verdict: {'PASS' if met else 'FAIL'}, the best candidate {'met' if met else 'missed'} every target "
              f"on the {s['draws']} tuning draws (no fresh draws: --verify 0)")
        return EXIT_PASS if met else EXIT_MISSED
    word = "PASS" if v["pass"] else "FAIL"
    print(f"verdict: {word}, {v['pass_rate']:.1%} of {v['draws']} fresh draws met every target "
          f"({'at least' if v['pass'] else 'below'} the required {v['pass_rate_required']:.1%}, [targets] pass_rate); "
          + _worst_and_failed(v))
    return EXIT_PASS if v["pass"] else EXIT_MISSED


def _compare(args: argparse.Namespace) -> int:
    from runtime.errors import ControllerFault
    from runtime.figure import plot_side_by_side
    from runtime.loop import simulate

    out = _file_out(args.out, ".png")
    results = []
    for path in args.configs:
        config = _load(path)
        try:
            results.append(simulate(config))
        except ControllerFault as fault:
            print(f"{config.path.name}: {fault}; drawing the {len(fault.result.t)} samples before it", file=sys.stderr)
            results.append(fault.result)
    plot_side_by_side(results, out)
    print(f"wrote {out}")
    return EXIT_PASS


def _frontier(args: argparse.Namespace) -> int:
    from runtime.analyses import frontier

    config = _load(args.config)
    try:
        limits = [float(v) for v in args.tau_max.split(",") if v]
        bits = [int(v) for v in args.bits.split(",") if v]
    except ValueError:
        raise _input_error(f"--tau-max and --bits must be comma-separated numbers, got {args.tau_max!r} and "
                         f"{args.bits!r}") from None
    if any(not v > 0 for v in limits) or any(not 4 <= b <= 32 for b in bits):
        raise _input_error(f"--tau-max must be > 0 and --bits in 4..32, got {args.tau_max!r} and {args.bits!r}")
    out = _out_dir(args.out)

    def say(r: dict) -> None:
        print(f"  {r['sweep']} = {r['value']:g}: {r['status']}, position error {r['position_error_max']:.3g} rad, "
              f"force RMS {r['force_error_rms_relative']:.2%}, |tau| <= {r['tau_max_whole_run']:.3g} N m",
              flush=True)

    rows = frontier.frontier(config, limits, bits, progress=say)
    frontier.write(rows, out / "frontier.csv")
    frontier.plot(rows, config, out / "frontier.png")
    print(f"wrote {out}/frontier.csv and frontier.png")
    return EXIT_PASS


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not v > 0 or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def _realtime(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from runtime import realtime

    config = _load(args.config, experiment=True)
    out = _out_dir(args.out)
    if sys.platform != "linux":
        raise _input_error("realtime needs Linux (clock_nanosleep with TIMER_ABSTIME)")
    cycles = int(round(args.rate * args.duration))
    if cycles < 1:
        raise _input_error(f"--rate {args.rate:g} --duration {args.duration:g} is {cycles} cycles; give at least one")
    others = {}
    for p in args.compare:  # read before the loop: a missing file found after it would cost the run
        try:
            others[Path(p).stem] = json.loads(Path(p).read_text())
        except (OSError, ValueError) as exc:
            raise _input_error(f"--compare {p}: cannot be read as a realtime.json ({exc})") from None
    sim = config.simulation
    if config.excitation is None:
        from runtime.controller import Controller
        from runtime.library import load
        from runtime.loop import controller_at_start
        from runtime.outputs import write_csv
        from runtime.references import reference_array
        lib = load(config.structure)
        realtime.check_memory(config, lib, cycles)
        x0, res = controller_at_start(config, lib)
        ref, _ = reference_array(config, np.arange(cycles) * sim.control_period)
        controller = Controller(lib, res.p_model, res.p_ctrl)
        robot = realtime.SimulatedRobot(config, lib, res, controller, x0, ref, config.sensors.seed)
        what = "the simulated robot"

        def write_trajectory(path: Path) -> list:
            write_csv(robot.result(), path)
            return []
    else:
        from runtime import excitation, experiment
        e = config.excitation
        if cycles > round(e.t_end / sim.control_period):
            raise _input_error(f"--duration {args.duration:g} s at --rate {args.rate:g} Hz is longer than the "
                               f"experiment ({e.t_end:g} s: {e.repeats} x {e.period:g} s at {sim.control_period:g} s "
                               "a cycle)")
        p_plant = np.array(config.plant)
        rows, x0 = excitation.setpoints(config, excitation.Fourier.of(e), p_plant)
        ref = np.tile(rows, (-(-cycles // len(rows)), 1))[:cycles]
        controller = experiment.Drive(config, p_plant)
        robot = experiment.ExperimentRobot(config, x0, p_plant, cycles, config.sensors.seed)
        what = "the simulated robot, free of its surfaces, on its drives' loop (the exciting trajectory)"

        def write_trajectory(path: Path) -> list:
            log, truth = robot.log()
            experiment.write_table(experiment.columns(log, truth), path)
            if len(log.t) == 0:
                return []
            return experiment.checks(config, experiment.metrics(config, log, truth))
    notes = realtime.prepare(args.priority, args.cpu, args.lock_memory)
    if abs(args.rate * sim.control_period - 1) > 1e-9:
        notes.append(f"--rate {args.rate:g} Hz is not 1/control_period ({1 / sim.control_period:g} Hz): the simulated "
                     f"robot still advances {sim.control_period:g} s per cycle")
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"realtime {config.path.name}: {cycles} cycles at {args.rate:g} Hz against {what} "
          f"(policy {args.policy}, stop after {args.max_misses} consecutive misses) ...", flush=True)
    loop = realtime.run(controller, robot.read, robot.write, ref, args.rate, args.duration, policy=args.policy,
                        max_misses=args.max_misses, spin_us=args.spin)
    loop.notes = notes
    stats = loop.statistics()
    from runtime.outputs import write_json
    with interrupts.deferred() as stop:  # the files of one run together
        write_json(stats, out / "realtime.json")
        checks = write_trajectory(out / "trajectory.csv")
        realtime.plot(stats, others, out / "latency.png")
    if stop.requested:
        print(f"interrupted: realtime.json, trajectory.csv and latency.png in {out} were finished first",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    lat, comp = stats["wakeup_latency_us"], stats["compute_us"]
    print(f"{'us':<16}{'min':>8}{'mean':>8}{'p50':>8}{'p99':>8}{'p99.9':>8}{'max':>9}")
    for name, d in (("wake-up latency", lat), ("compute", comp)):
        print(f"{name:<16}" + "".join(f"{d.get(k, float('nan')):>8.1f}" for k in ("min", "mean", "p50", "p99", "p99.9"))
              + f"{d.get('max', float('nan')):>9.1f}")
    print(f"cycles {stats['cycles']}/{cycles}, missed deadlines {stats['missed_deadlines']} "
          f"({stats['missed_fraction']:.3%}), longest run {stats['longest_consecutive_misses']}, "
          f"latency over {realtime.HISTOGRAM_US} us: {stats['latency_histogram_us']['overflow']}")
    for c in checks:
        print(c.line())
    print(f"wrote realtime.json, trajectory.csv and latency.png in {out}/")
    if loop.status != "ok":
        print(f"stopped: {loop.status}: {loop.detail}; τ = 0 sent, {stats['cycles']} cycles kept", file=sys.stderr)
        return EXIT_STOPPED
    missed = [c.label for c in checks if not c.passed]
    if stats["missed_fraction"] > args.miss_budget or missed:
        print(f"verdict: FAIL, {stats['missed_fraction']:.3%} of deadlines missed (budget {args.miss_budget:.3%})"
              + (f"; the experiment missed: {', '.join(missed)}" if missed else ""))
        return EXIT_MISSED
    print(f"verdict: PASS, {stats['missed_fraction']:.3%} of deadlines missed (budget {args.miss_budget:.3%})")
    return EXIT_PASS


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors in one line (the usage is one ``--help`` away)."""

    def error(self, message: str):
        print(f"error: {self.prog}: {message} (see --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _excite(args: argparse.Namespace) -> int:
    import numpy as np

    from runtime import excitation
    from runtime.identification_figures import plot_trajectory
    from runtime.outputs import atomic_path

    config = _load(args.config)
    out = _file_out(args.out, ".toml")
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if sys.stderr.isatty() else (lambda line: None)
    centre = None if args.centre is None else _floats(args.centre, config.robot.n, "--centre")
    d = excitation.design(config, harmonics=args.harmonics, period=args.period, margin=args.margin, centre=centre,
                          seed=args.seed, say=say)
    with atomic_path(out) as tmp:
        tmp.write_text(excitation.excite_toml(d, config, args.repeats, out.name))
    t = np.arange(excitation.SAMPLES_PER_PERIOD) * args.period / excitation.SAMPLES_PER_PERIOD
    motion = excitation.motion(d.fourier, config, excitation.prior(config), t, config.model_robot)
    lim = d.limits
    figure = out.with_suffix(".png")
    plot_trajectory(t, motion, lim.lower, lim.upper, lim.speed, lim.torque, figure,
                    f"{config.path.name}: exciting trajectory, condition {d.condition:.4g} of the base regressor")
    print(f"wrote {out} and {figure.name}: {args.harmonics} harmonics of {args.period:g} s, {args.repeats} periods; "
          f"condition {d.condition:.4g} of the {len(d.independent)} base parameters' regressor; the tool stays "
          f"{args.margin:g} m off every surface (worst {-motion['phi'].max():.3g} m)")
    return EXIT_PASS


def _simulate_experiment(args: argparse.Namespace, config) -> int:
    """``simulate`` on an identification experiment: the log, its targets and the trajectory's figure."""
    from runtime import excitation, experiment, verdict
    from runtime.identification_figures import plot_trajectory
    from runtime.outputs import write_json, write_run

    if args.plant != "own":
        raise _input_error(f"--plant {args.plant}: an identification experiment runs on the config's own plant only")
    out = _out_dir(args.out)
    e = config.excitation
    print(f"running {config.path.name}'s exciting trajectory ({e.repeats} periods of {e.period:g} s) on its "
          "simulated robot, in free space ...", flush=True)
    log, truth = excitation.experiment(config)
    m = experiment.metrics(config, log, truth)
    checks = experiment.checks(config, m)
    for c in checks:
        print(c.line())
    print(verdict.summary_line(checks), flush=True)
    lower, upper, speed, torque = excitation.robot_limits(config)
    steps = [(f"trajectory.{args.format}", lambda path: experiment.write_table(
                 experiment.columns(log, truth), path, args.decimate, args.precision)),
             ("metrics.json", lambda path: write_json({**m, "verdict": verdict.record(checks)}, path))]
    if not args.no_figure:
        every = max(1, len(log.t) // 20000)
        motion = {"q": truth["q"][::every], "dq": truth["dq"][::every], "tau": log.tau[::every]}
        steps.append(("figure.png", lambda path: plot_trajectory(
            log.t[::every], motion, lower, upper, speed, torque, path,
            f"{config.path.name}: the exciting trajectory on the simulated robot", "t (s)")))
    written = write_run(out, steps, ("run.json", lambda path, w: write_json(
        {"config": str(config.path), "excitation": e.file, "samples": len(log.t), "files": list(w.files),
         "verdict": "PASS" if verdict.passed(checks) else "FAIL"}, path)))
    track = max(v for k, v in m.items() if k.startswith("tracking_error_max_"))
    print(f"wrote {', '.join(written.files)} in {out}/: {len(log.t)} samples; tracking within {track:.3g} rad, "
          f"the tool {m['surface_distance_min']:.3g} m off its surfaces at the closest")
    return EXIT_PASS if verdict.passed(checks) else EXIT_MISSED


def _run_excitation(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from codegen.config import excitation_file
    from runtime import excitation, experiment
    from runtime.outputs import atomic_path

    config = _load(args.config, experiment=True)
    e = excitation_file(Path(args.excite), config.robot.n)
    out = _out_dir(args.out)
    if args.torque_noise is not None:
        noise = _floats(args.torque_noise, config.robot.n, "--torque-noise")
        if np.any(noise < 0):
            raise _input_error(f"--torque-noise must be >= 0 (N m), got {args.torque_noise!r}")
        e = dataclasses.replace(e, torque_noise=tuple(noise))
    log, truth = excitation.run(config, excitation.Fourier.of(e), e.repeats, seed=args.seed,
                                torque_noise=np.array(e.torque_noise))
    table = out / f"log.{args.format}"
    with atomic_path(table) as tmp:
        experiment.write_table(log.columns(), tmp)
    q_d = excitation.Fourier.of(e).evaluate(log.t)[0]
    print(f"wrote {table}: {len(log.t)} samples of {config.path.name}'s robot on the exciting trajectory, as its "
          f"sensors read them; tracking within {np.abs(truth['q'] - q_d).max():.3g} rad, torque up to "
          f"{np.abs(log.tau).max():.3g} N m")
    return EXIT_PASS


def _identify(args: argparse.Namespace) -> int:
    import numpy as np

    from runtime import identify
    from runtime.identification_figures import plot_parameters
    from runtime.outputs import atomic_path

    config = _load(args.config, experiment=True)
    identify.check_cutoff(args.cutoff, args.skip)
    if not args.k > 0:
        raise _input_error(f"--k must be > 0 (standard errors), got {args.k!r}")
    out = _file_out(args.out, ".toml")
    logs = [identify.read_log(Path(p), config) for p in args.logs]
    ident = identify.identify(config, logs, cutoff=args.cutoff, skip=args.skip)
    with atomic_path(out) as tmp:
        tmp.write_text(identify.model_file(ident, args.k, " ".join(args.logs)))
    for line in identify.report(ident):
        print(line)
    names = list(ident.identified)
    v = dict(zip(config.robot.param_names, ident.values))
    plant = dict(zip(config.robot.param_names, config.plant))
    figure = out.with_suffix(".png")
    if names:
        plot_parameters(names, np.array([v[k] for k in names]), args.k * np.array(list(ident.identified.values())),
                        np.array([plant[k] for k in names]), figure,
                        f"{config.path.name}: identified parameters, +- {args.k:g} standard errors",
                        "[plant] (the truth, where the log is simulated)")
    print(f"wrote {out}{' and ' + figure.name if names else ''}: {len(names)} parameters identified "
          f"({', '.join(names) or 'none'}), boxed +- {args.k:g} standard errors; use it with model = \"{out.name}\"")
    return EXIT_PASS


def _file_out(path: str, suffix: str) -> Path:
    """``--out`` as a file: its directory made if missing and checked writable before any work,
    as :func:`_out_dir` does for a directory; an existing directory is refused."""
    out = Path(path)
    if out.is_dir():
        raise _input_error(f"--out {path}: is a directory; name the {suffix} file to write")
    _writable(out.parent, path)
    return out


def _floats(text: str, n: int, option: str):
    """One number for every joint, or ``n`` comma-separated."""
    import numpy as np
    try:
        values = np.array([float(v) for v in str(text).split(",")])
    except ValueError:
        raise _input_error(f"{option} must be a number or {n} comma-separated numbers, got {text!r}") from None
    if len(values) not in (1, n) or not np.all(np.isfinite(values)):
        raise _input_error(f"{option} must be a number or {n} comma-separated finite numbers, got {text!r}")
    return np.broadcast_to(values, (n,)).copy()


def _verb(sub, name: str, run, help: str) -> argparse.ArgumentParser:
    """The parser of a verb that takes one config, and runs ``run(args)``."""
    p = sub.add_parser(name, help=help)
    p.add_argument("config")
    p.set_defaults(run=run)
    return p


def parser() -> argparse.ArgumentParser:
    from runtime.paths import package_version

    prog = "fjr" if Path(sys.argv[0]).name == "fjr" else "python -m runtime"
    top = _Parser(prog=prog, description=__doc__.splitlines()[0])
    top.add_argument("--debug", action="store_true", help="show tracebacks")
    top.add_argument("--version", action="version", version=f"fjr-codegen {package_version()}")
    top.add_argument("--cache", metavar="DIR", default=None,
                     help="where libraries built on demand go (default: $FJR_CACHE, build/cache in a checkout, "
                          "else the user cache directory)")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = _verb(sub, "simulate", _simulate, "simulate a config with its generated library; PASS/FAIL per target")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-figure", action="store_true", help="skip figure.png")
    p.add_argument("--format", choices=("csv", "npz"), default="csv",
                   help="trajectory.csv, or trajectory.npz: one lossless array per CSV column (default csv)")
    p.add_argument("--precision", type=_digits, default=None, metavar="DIGITS",
                   help="significant digits in the CSV (default: the fewest that read back exactly)")
    p.add_argument("--decimate", type=_positive_int, default=1, metavar="N",
                   help="keep every N-th sample (and the last) in the outputs; metrics use every sample")
    p.add_argument("--plant", choices=PLANTS, default="own",
                   help="the true plant: the generated library's own (default), or MuJoCo's model of it "
                        "(pip install 'fjr-codegen[mujoco]')")
    p = _verb(sub, "export-mjcf", _export_mjcf, "write the config's true plant as a MuJoCo model (MJCF)")
    p.add_argument("--out", required=True, help="the MJCF file to write (model.xml)")
    p = _verb(sub, "compare-plants", _compare_plants, "the config on its own plant and on MuJoCo's, side by side; "
              "PASS when both meet the targets")
    p.add_argument("--out", required=True, help="output directory")
    _verb(sub, "tune-force", _tune_force, "show the force PID tuning of a config")
    p = _verb(sub, "export-scenario", _export_scenario, "write a config's resolved numbers as a C header")
    p.add_argument("--out", required=True, help="header file to write")
    _verb(sub, "bounds", _bounds, "check rho1..rho3 against the real uncertainty terms")
    p = _verb(sub, "sweep", _sweep, "Monte Carlo over the uncertainty box, on Dask; PASS/FAIL on the pass rate")
    p.add_argument("--draws", type=_positive_int, required=True)
    p.add_argument("--box", type=_open_fraction, default=None, help="relative half-width of the box, in (0, 1) "
                   "(default 0.10); a config whose [model] gives its values draws from its [model] box instead")
    p.add_argument("--sampler", default="random-sign", choices=SAMPLERS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--compare", default="", help="baselines on the same draws, comma-separated: nominal (rho = 0), "
                   "rigid (computed torque + PI force, joints assumed rigid)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--bounds", action="store_true", help="also check rho1..rho3 against the real terms")
    p.add_argument("--unmodelled-friction", type=float, default=0.0, metavar="C",
                   help="add C N m s/rad of viscous friction to every link of the plant only (default 0)")
    p.add_argument("--out", required=True)
    p = _verb(sub, "tune", _tune, "search the gains for the targets over model draws (CMA-ES, on Dask)")
    p.add_argument("--draws", type=_positive_int, required=True, help="model draws every candidate is run on")
    p.add_argument("--budget", type=_positive_int, required=True, help="candidates to evaluate")
    p.add_argument("--seed", type=int, default=0, help="seeds the draws and CMA-ES (fresh draws: seed + 1)")
    p.add_argument("--workers", type=_positive_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true", help="continue an interrupted search in --out")
    p.add_argument("--verify", type=_non_negative_int, default=50,
                   help="fresh draws the best candidate is checked on (default 50; 0: none)")
    p.add_argument("--box", type=_open_fraction, default=None, help="relative half-width of the box (default "
                   "0.10; an explicit [model] draws from its own box)")
    p.add_argument("--sampler", default="random-sign", choices=SAMPLERS)
    p.add_argument("--no-integral", action="store_true", help="keep [control] KI as it is (default: search it)")
    p.add_argument("--frontier", default=None, metavar="KEY=V1,V2,...",
                   help="tune once per value of tau_max (N m) or encoder_bits, and plot frontier.png")
    p.add_argument("--out", required=True)
    p = _verb(sub, "suggest-bounds", _suggest_bounds, "fit rho1..rho3 (constant or affine) on draws, verify on fresh ones")
    p.add_argument("--draws", type=_positive_int, required=True)
    p.add_argument("--margin", type=float, default=0.2, help="relative margin over the largest term (default 0.2)")
    p.add_argument("--affine", action="store_true",
                   help="fit each rho as const + coefficients on the error norms it may use (a linear program)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive_int, default=None)
    p.add_argument("--out", required=True)
    _verb(sub, "select-joints", _select_joints, "score every choice of force-controlled joints")
    p = _verb(sub, "modes", _modes, "the closed loop's modes at rest in contact: growth rates, frequencies "
              "and the joints that carry them (exit 3 if one grows)")
    p.add_argument("--count", type=_positive_int, default=10, help="decaying modes to list, slowest first (default 10)")
    p.add_argument("--settle", type=_positive_float, default=2.0,
                   help="seconds held at the start's reference before the linearisation (default 2)")
    p = _verb(sub, "pose", _pose, "joint angles that put a URDF arm's tool on its surface, away from limits "
              "and singularities, written into a copy of the config")
    p.add_argument("--out", required=True, help="the posed config to write (TOML)")
    p.add_argument("--near", default=None, help="a hint: n joint angles in rad, comma-separated "
                   "(default: the config's own drivers' offsets and q_sigma_guess)")
    p.add_argument("--seed", type=int, default=0, help="seeds the spread starts")
    p = sub.add_parser("compare", help="runs of several configs side by side: torque, lambda and the errors")
    p.add_argument("configs", nargs="+")
    p.add_argument("--out", required=True, help="PNG file to write")
    p.set_defaults(run=_compare)
    p = _verb(sub, "frontier", _frontier, "position and force error against the torque limit and encoder bits")
    p.add_argument("--tau-max", default="10,20,30,50,100", help="torque limits in N m (default 10,20,30,50,100)")
    p.add_argument("--bits", default="14,16,18,20,22", help="encoder resolutions in bits (default 14,16,18,20,22)")
    p.add_argument("--out", required=True, help="output directory")
    p = _verb(sub, "realtime", _realtime, "the controller at a wall-clock rate against the simulated robot")
    p.add_argument("--rate", type=_positive_float, required=True, help="cycles per second (Hz)")
    p.add_argument("--duration", type=_positive_float, required=True, help="seconds")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--policy", choices=("hold", "stop"), default="hold",
                   help="on a missed deadline: send the last on-time torque (default), or stop")
    p.add_argument("--max-misses", type=_positive_int, default=20, metavar="N",
                   help="consecutive misses after which hold stops too (default 20, as libfranka)")
    p.add_argument("--priority", type=_positive_int, default=None, metavar="P", help="SCHED_FIFO priority")
    p.add_argument("--cpu", type=int, default=None, metavar="C", help="pin the loop to CPU C")
    p.add_argument("--lock-memory", action="store_true", help="mlockall before the loop")
    p.add_argument("--spin", type=float, default=0.0, metavar="US",
                   help="busy-wait the last US microseconds before each deadline (default 0)")
    p.add_argument("--miss-budget", type=_share, default=0.01, metavar="F",
                   help="the share of missed deadlines that still passes (default 0.01)")
    p.add_argument("--compare", nargs="*", default=(), metavar="JSON",
                   help="other loops' realtime.json to draw beside this one (e.g. the C-only loop's)")
    p = _verb(sub, "excite", _excite, "design an exciting trajectory for identification (free space, in the limits)")
    p.add_argument("--out", required=True, help="the trajectory to write (excite.toml; a figure beside it)")
    p.add_argument("--harmonics", type=_positive_int, default=4, help="Fourier harmonics per joint (default 4)")
    p.add_argument("--period", type=float, default=10.0, help="the series' period, s (default 10)")
    p.add_argument("--repeats", type=_positive_int, default=4, help="periods the experiment runs (default 4)")
    p.add_argument("--margin", type=float, default=0.05, help="how far the tool stays off every surface (default 0.05)")
    p.add_argument("--centre", default=None, metavar="Q",
                   help="joint angles to excite around, comma-separated (default: the task's start, moved off "
                        "its surfaces)")
    p.add_argument("--seed", type=int, default=0, help="seeds the search's random starts")
    p = _verb(sub, "run-excitation", _run_excitation,
              "run an exciting trajectory on the config's simulated robot, and log what its sensors read")
    p.add_argument("excite", help="the trajectory (excite.toml, from excite)")
    p.add_argument("--out", required=True, help="output directory (log.csv or log.npz)")
    p.add_argument("--seed", type=int, default=1, help="seeds the sensors' and the drives' noise")
    p.add_argument("--torque-noise", default=None, metavar="N",
                   help="the drives' torque noise, N m per joint (one number or one per joint; default: the "
                        "file's torque_noise, else 0.05)")
    p.add_argument("--format", choices=("csv", "npz"), default="csv",
                   help="log.csv (default; trajectory.csv's column names) or log.npz (the same names, binary)")
    sub_identify = sub.add_parser("identify", help="estimate the model's parameters from logs: identified.toml")
    sub_identify.add_argument("config")
    sub_identify.add_argument("logs", nargs="+", metavar="LOG", help="logs (log.csv, trajectory.csv or .npz)")
    sub_identify.add_argument("--out", required=True, help="the model file to write (identified.toml)")
    sub_identify.add_argument("--cutoff", type=float, default=8.0, help="the low-pass filter, Hz (default 8)")
    sub_identify.add_argument("--skip", type=float, default=1.0, help="seconds left out at each log's start "
                              "(default 1)")
    sub_identify.add_argument("--k", type=float, default=2.5, help="the box's half-width in standard errors "
                              "(default 2.5: it holds the truth in 95 %% of identifications)")
    sub_identify.set_defaults(run=_identify)
    p = _verb(sub, "precision", _precision, "compare the float and double controller builds")
    p.add_argument("--out", required=True, help="output directory")
    return top


def _user_fixable(exc: BaseException) -> int | None:
    """The exit status of an error a user can fix (one line), or None for a bug (a traceback).

    Only the project's own input errors count: a ValueError from deep inside
    NumPy is a bug, and shows its traceback.
    """
    kinds = [OSError]
    for module, name in (("codegen.config", "ConfigError"), ("codegen.motion", "SurfaceError"),
                         ("runtime.errors", "InputError"), ("runtime.library", "LibraryError")):
        if module in sys.modules:
            kinds.append(getattr(sys.modules[module], name))
    if isinstance(exc, tuple(kinds)):
        return EXIT_BAD_INPUT
    errors = sys.modules.get("runtime.errors")
    if errors is not None and isinstance(exc, errors.ControllerFault):
        return EXIT_STOPPED
    return None


def _load_extensions() -> bool:
    """Import what every command needs, holding a Ctrl-C until the imports finish: inside
    numpy's or CasADi's C initialisers it would give an ImportError traceback, or an exit by
    SIGINT after the message. Returns whether one came."""
    from importlib import import_module

    with interrupts.deferred() as starting:
        for module in ("codegen.selection", "runtime.loop"):  # numpy, scipy, casadi; the library and the loop
            import_module(module)
    return starting.requested


def _is_interrupt(exc: BaseException) -> bool:
    """A Ctrl-C, also as the cause of the SystemError CasADi's bindings raise when one lands inside their C++."""
    while exc is not None:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.cache:
        import os
        os.environ["FJR_CACHE"] = str(Path(args.cache).resolve())  # read by runtime.paths, in Dask workers too
    if _load_extensions():
        print("interrupted while starting; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        return args.run(args)
    except (KeyboardInterrupt, SystemError) as exc:
        if args.debug or not _is_interrupt(exc):
            raise
        # Commands that write answer their own interrupts; any other wrote nothing yet.
        print(f"interrupted: {args.command} was stopped before it wrote anything", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        status = _user_fixable(exc)
        if args.debug or status is None:
            raise
        print(f"{'error' if status == EXIT_BAD_INPUT else 'stopped'}: {exc}", file=sys.stderr)
        return status


def cli() -> None:
    """The ``fjr`` console script, and ``python -m runtime``."""
    try:
        interrupts.route_sigterm()
        code = main()
    except KeyboardInterrupt:  # before main's own handler is in place
        print("interrupted while starting; nothing was written", file=sys.stderr)
        code = EXIT_INTERRUPTED
    sys.exit(EXIT_TERMINATED if code == EXIT_INTERRUPTED and interrupts.terminated else code)

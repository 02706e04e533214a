"""`make bench`: the generated path against the alternatives, side by side, in one run.

Every closed-loop variant simulates the same samples of the paper scenario
from the same start, and the trajectories are checked against each other
before any time is reported. Times are the median and min over repeats; the
ratios to our generated loop are what carry over to another machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from codegen.config import load_config
from codegen.functions import SymbolicModel, controller, plant_rk4, sample
from runtime.controller import Controller
from runtime.library import Library
from runtime.loop import simulate

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper_fig4.toml"


def _load_reference():
    """The plain NumPy implementation written from the paper (tests/paper_numpy.py)."""
    spec = importlib.util.spec_from_file_location("paper_numpy", ROOT / "tests" / "paper_numpy.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def timed(fn, repeats: int) -> tuple[list[float], object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def closed_loop_step(model: SymbolicModel) -> ca.Function:
    """The symbolic closed-loop sample (the fused one the C loop runs) on one state [x; xk], for mapaccum."""
    n_x = model.n_x
    xa = ca.SX.sym("xa", n_x + model.state.size)
    ref = ca.SX.sym("ref", model.reference.size)
    params = [ca.SX.sym(name, size) for name, size in (("p_plant", model.robot.n_p), ("p_model", model.robot.n_p),
                                                        ("p_ctrl", model.control.size),
                                                        ("p_sim", model.simulation.size))]
    fused = sample(model)
    out = dict(zip(fused.name_out(), fused(xa[:n_x], ref, xa[n_x:], *params)))
    return ca.Function("closed_loop_step", [xa, ref, *params], [ca.vertcat(out["x_next"], out["xk_next"])],
                       {"cse": True})


def _zoh_loop(ref_mod, x0, refs, res, gains, advance):
    """The NumPy controller at each sample time; ``advance(x, tau)`` moves the plant over one period."""
    _, a, b = res.p_sim
    x, xc, z = x0.copy(), np.zeros(2), np.zeros(1)
    xs = np.zeros((len(refs), x0.size))
    for k, r in enumerate(refs):
        xs[k] = x
        _, lam = ref_mod.augmented(x[:2], x[2:4], x[4:6], res.p_plant, a, b)
        tau, xc, *_, z = ref_mod.controller(np.concatenate([x, lam]), r, xc, res.p_model, gains, z=z)
        x = advance(x, tau)
    return xs


def numpy_rk4_loop(ref_mod, x0, refs, res, gains):
    h, a, b = res.p_sim
    return _zoh_loop(ref_mod, x0, refs, res, gains, lambda x, tau: ref_mod.plant_rk4(x, tau, res.p_plant, h, a, b))


def solve_ivp_loop(ref_mod, x0, refs, res, gains, rtol, atol):
    """The controller at its sample times, the plant by RK45 between them (zero-order hold)."""
    h, a, b = res.p_sim
    K, T, F = ref_mod.KTF(res.p_plant)

    def advance(x, tau):
        def f(_t, y):
            q, dq, th, dth = y[:2], y[2:4], y[4:6], y[6:]
            ddq, _ = ref_mod.augmented(q, dq, th, res.p_plant, a, b)
            return np.concatenate([dq, ddq, dth, (tau - F * dth + K * (q - th)) / T])
        return solve_ivp(f, (0.0, h), x, method="RK45", rtol=rtol, atol=atol).y[:, -1]
    return _zoh_loop(ref_mod, x0, refs, res, gains, advance)


def c_harness() -> dict:
    subprocess.run(["make", "-s", "build/bench/timing"], cwd=ROOT, check=True)
    out = subprocess.run([str(ROOT / "build" / "bench" / "timing")], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def cli_times(repeats: int = 5) -> dict:
    """Wall time of whole commands, each against a bare interpreter started the same way, interleaved
    so that the machine's load falls on all alike: ``--help``, and ``simulate`` of the paper scenario
    with its figure and CSV."""
    commands = {"bare_interpreter": [sys.executable, "-c", "pass"],
                "help": [sys.executable, "-m", "runtime", "--help"],
                "simulate_paper_fig4": [sys.executable, "-m", "runtime", "simulate", str(PAPER), "--out", ""]}
    times: dict[str, list[float]] = {k: [] for k in commands}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for name, cmd in commands.items():
                cmd = [tmp + f"/{r}" if c == "" else c for c in cmd]
                t0 = time.perf_counter()
                subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
                times[name].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {**{k: {"median_s": v, "min_s": float(min(times[k]))} for k, v in med.items()},
            "help_over_bare_s": med["help"] - med["bare_interpreter"],
            "simulate_over_bare_s": med["simulate_paper_fig4"] - med["bare_interpreter"], "repeats": repeats}


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "casadi": ca.__version__, "numpy": np.__version__, "platform": platform.platform()}


def stats(times: list[float], per: int) -> dict:
    t = np.array(times) / per
    return {"median_s": float(np.median(t)), "min_s": float(np.min(t)), "repeats": len(times)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.run", description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000, help="closed-loop samples per variant (default 2000)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results.json"))
    ap.add_argument("--quick", action="store_true",
                    help="the variants and their parity only: no CLI timing and no n-link scaling (a smoke test)")
    args = ap.parse_args(argv)
    N = args.samples

    config = load_config(PAPER)
    # The paper's law from the first sample (no bumpless start), as tests/paper_numpy.py writes it.
    config = dataclasses.replace(config, control=dataclasses.replace(config.control, start_time=0.0))
    lib = Library(config.structure)
    model = SymbolicModel.of(config.structure)
    ref_mod = _load_reference()
    full = simulate(config, lib)
    res, x0 = full.resolved, full.x0
    refs = np.column_stack([full[k] for k in ("qd", "dqd", "ddqd", "lambda_d")])[:N]
    gains = ref_mod.gains(res.p_ctrl, model.control)
    results: dict = {"machine": machine(), "samples": N, "closed_loop": {}, "control_law": {}, "parity": {}}
    print(f"bench: {N} closed-loop samples of {config.path.name} per variant; machine: {results['machine']['cpu']}",
          flush=True)

    # (a) our generated loop, one C call, each sample one fused function (what simulate runs),
    # (a0) the same loop with each sample taken apart into plant_output, P_step and plant_rk4 (the
    # loop before fusion), and (b) CasADi's VM, the same symbolic step in a mapaccum: their repeats
    # interleaved, so that the machine's load (it is shared) falls on all three alike.
    def run_a(fuse: bool):
        return lib.simulate(N, 1, x0, np.zeros(model.state.size), np.zeros(model.hardware_state.size), refs,
                            res.p_plant, res.p_model, res.p_ctrl, res.p_sim, res.p_hw, fuse=fuse)
    assert lib.fuses(res.p_hw), "the paper scenario's hardware is ideal: its samples fuse"
    step = closed_loop_step(model)
    acc = step.mapaccum(N)
    xa0 = np.concatenate([x0, np.zeros(model.state.size)])
    rep = [ca.repmat(ca.DM(v), 1, N) for v in (res.p_plant, res.p_model, res.p_ctrl, res.p_sim)]
    runs = {"a": lambda: run_a(True), "a0": lambda: run_a(False), "b": lambda: acc(xa0, refs.T, *rep)}
    times: dict[str, list[float]] = {k: [] for k in runs}
    outs: dict[str, object] = {}
    for r in range(30):
        for key, run in runs.items():
            if key == "b" and r % 6:
                continue  # the VM is 10x slower: 5 of its repeats against 30
            t, outs[key] = timed(run, 1)
            times[key].extend(t)
    out_a, out_a0, out_b = outs["a"], outs["a0"], outs["b"]
    n_x = model.n_x
    x_a = out_a[1][:, :n_x]
    results["closed_loop"]["a_generated_c_loop"] = stats(times["a"], N)
    results["closed_loop"]["a0_generated_c_loop_taken_apart"] = stats(times["a0"], N)
    x_b = np.hstack([xa0[:, None], np.array(out_b)[:, :-1]])[:n_x].T
    results["closed_loop"]["b_casadi_vm_mapaccum"] = stats(times["b"], N)

    # (c) a Python loop calling the CasADi Function once per step.
    def run_c():
        xa = ca.DM(xa0)
        xs = np.zeros((N, n_x))
        for k in range(N):
            xs[k] = np.array(xa[:n_x]).ravel()
            xa = step(xa, refs[k], res.p_plant, res.p_model, res.p_ctrl, res.p_sim)
        return xs
    t_c, x_c = timed(run_c, 2)
    results["closed_loop"]["c_python_loop_casadi_function"] = stats(t_c, N)

    # (d) plain NumPy from the paper: fixed-step RK4, and solve_ivp RK45 between samples.
    t_d1, x_d1 = timed(lambda: numpy_rk4_loop(ref_mod, x0, refs, res, gains), 1)
    results["closed_loop"]["d1_numpy_rk4"] = stats(t_d1, N)
    n_ivp = min(N, 500)
    t_d2, x_d2 = timed(lambda: solve_ivp_loop(ref_mod, x0, refs[:n_ivp], res, gains, 1e-10, 1e-12), 1)
    results["closed_loop"]["d2_scipy_solve_ivp_rk45"] = dict(stats(t_d2, n_ivp), samples=n_ivp)

    n = model.robot.n
    others = {"b": x_b, "c": x_c, "d1": x_d1, "d2": x_d2}
    # The fused loop and the loop taken apart compute the same operations: the same bits, every one.
    parity, limits = {"a_vs_a0_log_bits_differing": float(np.sum(out_a[1] != out_a0[1]))}, \
        {"a_vs_a0_log_bits_differing": 0.0}
    for k, x in others.items():
        rows = len(x)
        parity[f"a_vs_{k}_max_abs_dq"] = float(np.max(np.abs(x_a[:rows, :n] - x[:, :n])))
        parity[f"a_vs_{k}_max_abs_dx"] = float(np.max(np.abs(x_a[:rows] - x)))
        # solve_ivp takes adaptive RK45 steps inside each sample; the rest use the same RK4.
        limits[f"a_vs_{k}_max_abs_dq"] = 1e-6 if k == "d2" else 1e-9
        limits[f"a_vs_{k}_max_abs_dx"] = 1e-5 if k == "d2" else 1e-8
    results["parity"] = {k: {"value": v, "limit": limits[k], "ok": v <= limits[k]} for k, v in parity.items()}

    # Control law per call.
    c = c_harness()
    results["control_law"]["c_harness"] = c["control_law"]
    results["closed_loop_c_harness"] = c["closed_loop_sample"]
    meas = np.column_stack([full[k] for k in ("q", "dq", "theta", "dtheta", "lambda")])
    ctrl = Controller(lib, res.p_model, res.p_ctrl)
    M = 20000
    t_rt, _ = timed(lambda: [ctrl.step(meas[k], refs[k % N]) for k in range(M)], 5)
    results["control_law"]["python_realtime_api"] = stats(t_rt, M)
    ext = ca.external(f"{lib.name}_controller", str(lib.path))
    xk = np.zeros(model.state.size)
    M_ext = 5000
    t_ext, _ = timed(lambda: [ext(meas[k], refs[k % N], xk, res.p_model, res.p_ctrl) for k in range(M_ext)], 3)
    results["control_law"]["casadi_external"] = stats(t_ext, M_ext)

    if not args.quick:
        results["cli"] = cli_times()
        print(f"cli: --help {results['cli']['help_over_bare_s']:.2f} s and simulate (figure, CSV) "
              f"{results['cli']['simulate_over_bare_s']:.2f} s over a bare interpreter", flush=True)
        # Scaling: planar chains of n links on a wall.
        print("scaling: generating and building n-link chains ...", flush=True)
        results["scaling"] = scaling()
        results["scaling_exponents"] = plot_scaling(results["scaling"], ROOT / "bench" / "scaling.png")
        print("arms: generating and building the URDF arms on a table ...", flush=True)
        results["arms"] = arm_scaling()

    print("plants: the per-sample Python loop on the library's plant and on MuJoCo's ...", flush=True)
    results["plants"] = plant_loops(load_config(PAPER), lib)
    results["plants"]["mujoco"]["ratio_to_a"] = (results["plants"]["mujoco"]["median_s"]
                                                 / results["closed_loop"]["a_generated_c_loop"]["median_s"])
    a = results["closed_loop"]["a_generated_c_loop"]["median_s"]
    for v in results["closed_loop"].values():
        v["ratio_to_a"] = v["median_s"] / a
    results["fused_speedup"] = {"a0_over_a": results["closed_loop"]["a0_generated_c_loop_taken_apart"]["ratio_to_a"],
                                "vm_over_a": results["closed_loop"]["b_casadi_vm_mapaccum"]["ratio_to_a"]}
    rt = results["control_law"]["python_realtime_api"]["median_s"]
    results["control_law"]["casadi_external"]["ratio_to_python_realtime"] = \
        results["control_law"]["casadi_external"]["median_s"] / rt
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print_table(results)
    print(f"wrote {args.out}")
    return 0 if all(p["ok"] for p in results["parity"].values()) else 1


def _timing_controls(mf, K5: float, Q1_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """p_ctrl and p_hw of the timing scenarios: unit gains, no robust terms, the force law
    off, no guards or limits, and ideal hardware (one sigma joint, n_xc = 2)."""
    from codegen.layout import GUARDS
    from runtime.resolve import P1, pack
    n, na = mf.n, mf.n - 1
    ones = np.ones(na)
    p_ctrl = pack(mf.layouts["control"], K1=ones, K2=2 * ones, K3=ones, K4=ones, K5=[K5], eps=[1.0] * 3,
                  rho=np.zeros((3, 5)), P1=P1(ones, 2 * ones, Q1_scale * np.eye(2 * na)), Ac=np.eye(2) * 0.5,
                  Bc=np.ones((2, 1)), Cc=np.zeros((1, 2)), Dc=np.zeros((1, 1)), guard=np.zeros(len(GUARDS)),
                  tau_max=np.full(n, np.inf), L_aw=np.zeros((2, 1)), xc_start=np.zeros((2, 1)), period=[1e-4],
                  start_time=[0.0], estimator=[0.0, 0.0, 1.0, 0.0], KI=np.zeros(na),
                  feedforward=[0.0])
    n_meas = mf.layouts["measurement"].size
    p_hw = pack(mf.layouts["hardware"], tau_limit=np.full(n, np.inf), tau_rate=np.full(n, np.inf), lag=np.zeros(n),
                quantum=np.zeros(n_meas), sigma=np.zeros(n_meas), bias=np.zeros(n_meas), delay=np.zeros(n_meas),
                contact_fatal=[0.0])
    return p_ctrl, p_hw


def _chain_scenario(lib, n: int):
    """A resting n-link chain on a wall in a horizontal plane, for timing: the loop stays finite."""
    from runtime.initial import consistent_initial_state
    mf = lib.manifest
    values = {k: 1.0 / n if k[0] in "l" else 1.0 for k in mf.param_names}
    values.update({f"lc{j}": 0.5 / n for j in range(1, n + 1)}, g=0.0, s1_angle=0.0, s1_offset=0.6)
    p = np.array([values[k] for k in mf.param_names])
    na = n - 1
    q_alpha = np.full(na, 0.3)
    x0 = consistent_initial_state(lib, p, q_alpha, np.zeros(na), np.array([1.5]), np.array([1.0]))
    p_ctrl, p_hw = _timing_controls(mf, K5=1.0, Q1_scale=1.0)
    ref = np.tile(np.concatenate([q_alpha, np.zeros(2 * na), [1.0]]), (1, 1))
    return x0, p, p_ctrl, p_hw, ref


# The timing scenarios' p_sim: 0.1 ms substeps, Baumgarte's a and b.
P_SIM = np.array([1e-4, 20.0, 20.0])


class _Ready(NamedTuple):
    """A timing case once built: its row so far, model, library and scenario."""

    row: dict
    model: SymbolicModel
    lib: Library
    label: str
    x0: np.ndarray
    p: np.ndarray
    p_ctrl: np.ndarray
    p_hw: np.ndarray
    ref: np.ndarray


def _timed_structures(cases, samples: int, parts: bool = False, repeats: int = 7) -> list[dict]:
    """Codegen and first-build time, op counts, library size and C time per closed-loop sample, per
    ``(structure, scenario, label)`` case; with ``parts``, also the law alone and the plant step
    alone in C, and the op split. Every case is built before any is timed, and the repeats of
    the cases interleave: on this shared machine a loop timed right after a compile has run at
    twice its time, and that now falls on all the cases alike, not on the one built last."""
    from codegen.emit import generate
    from runtime.library import load
    ready = []
    for structure, scenario, label in cases:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            generate(structure, Path(d))
            t_gen = time.perf_counter() - t0
        m = SymbolicModel.of(structure)
        ops = {"controller": controller(m).n_instructions(), "plant_rk4": plant_rk4(m).n_instructions(),
               "controller_steady": controller(m, steady=True).n_instructions()}
        said: list[str] = []
        t0 = time.perf_counter()
        lib = load(structure, say=said.append)
        t_load = time.perf_counter() - t0 if said else None  # None: committed, or built by an earlier run
        row = {"n": m.robot.n, "structure": structure.name, "codegen_s": t_gen, "first_load_s": t_load,
               "ops": ops, "ops_total": ops["controller"] + ops["plant_rk4"], "library_bytes": lib.path.stat().st_size}
        ready.append(_Ready(row, m, lib, label, *scenario(lib)))
    times: list[list[float]] = [[] for _ in ready]
    outs: list[object] = [None] * len(ready)
    for _ in range(repeats):
        for k, c in enumerate(ready):
            lay = c.lib.manifest.layouts
            args = (samples, 1, c.x0, np.zeros(lay["state"].size), np.zeros(lay["hardware_state"].size),
                    np.repeat(c.ref, samples, axis=0), c.p, c.p, c.p_ctrl, P_SIM, c.p_hw)
            t0 = time.perf_counter()
            outs[k] = c.lib.simulate(*args)
            times[k].append(time.perf_counter() - t0)
    for c, t, out in zip(ready, times, outs):
        assert len(out[1]) == samples, f"{c.label}: the timing loop stopped early ({out[0]})"
        c.row.update(c_sample_median_s=float(np.median(t)) / samples, c_sample_min_s=float(np.min(t)) / samples)
        if parts:
            x, xk = out[3], out[4]
            # the plant's q, q', theta, theta' and lambda = lambda_d
            meas = np.concatenate([x, np.ones(c.model.robot.m)])
            law = [meas, c.ref[0], xk, c.p, c.p_ctrl]
            calls = {"controller": law, "controller_steady": law,
                     "plant_rk4": [x, np.zeros(c.model.robot.n), c.p, P_SIM]}
            c.row["c_call_ns"] = {fn: function_time(c.lib, fn, a) for fn, a in calls.items()}
            c.row["ops_parts"] = op_split(c.model)
    return [c.row for c in ready]


def function_time(lib, fn: str, inputs: list[np.ndarray], calls: int = 20000) -> dict:
    """One generated function of ``lib`` per call in C (bench/c/function_timing.c): median and min, ns."""
    subprocess.run(["make", "-s", "build/bench/function_timing"], cwd=ROOT, check=True)
    data = np.concatenate([np.asarray(v, dtype=float).ravel() for v in inputs]).tobytes()
    out = subprocess.run([str(ROOT / "build" / "bench" / "function_timing"), str(lib.path),
                          f"{lib.manifest.name}_{fn}", str(calls)], input=data, capture_output=True)
    if out.returncode:
        raise RuntimeError(f"function_timing {fn}: {out.stderr.decode().strip()}")
    return json.loads(out.stdout)


def op_split(m: SymbolicModel) -> dict:
    """SX operations of the terms the law and the plant are built from, each alone (with CSE):
    M, h, J, J'^T q', D-hat with g-hat (12), and one RK4 stage of the plant (q'' and lambda)."""
    from codegen import dynamics as dyn
    r = m.robot
    q, dq, th = (ca.SX.sym(k, r.n) for k in ("q", "dq", "th"))
    p = ca.SX.sym("p", r.n_p)
    D, g = dyn.D_and_g(r, m.split, q, dq, dyn.split(th, m.split.sigma), p)
    ddq, lam = dyn.augmented_accelerations(r, q, dq, th, p, ca.SX([1.0, 1.0]))
    terms = {"M": ([q, p], r.mass_matrix(q, p)), "h": ([q, dq, p], r.bias(q, dq, p)),
             "J": ([q, p], dyn.constraint_jacobian(r, q, p)), "Jdot_T_dq": ([q, dq, p], dyn.jdot_t_dq(r, q, dq, p)),
             "D_and_g": ([q, dq, th, p], ca.vertcat(ca.vec(D.matrix), g)),
             "plant_stage": ([q, dq, th, p], ca.vertcat(ddq, lam))}
    return {k: ca.Function(k, args, [out], {"cse": True}).n_instructions() for k, (args, out) in terms.items()}


def scaling(sizes=(2, 3, 4, 5, 7), samples: int = 2000) -> list[dict]:
    """Codegen and build time, op counts, library size and C time per sample for n-link chains."""
    from codegen.spec import Structure
    return _timed_structures([(Structure(robot="planar", sigma=(n - 1,), n_xc=2, n_links=n, surfaces=("line",)),
                               lambda lib, n=n: _chain_scenario(lib, n), f"n={n}") for n in sizes], samples)


def _arm_scenario(lib, q_alpha: np.ndarray, q_sigma: np.ndarray):
    """A URDF arm at rest on a table, for timing: g = 0, harmonic-drive-like joints, small gains.

    Q1 is 1e-6 I: the cross term B1^T P1 r1 of (22) grows as K M^-1, which reaches 1e8 on a
    light wrist link, and with Q1 = I the loop does not stay finite for the samples timed.
    """
    from runtime.initial import consistent_initial_state
    mf = lib.manifest
    n, na = mf.n, mf.n - 1
    values = dict.fromkeys(mf.param_names, 0.0)
    for j in range(1, n + 1):
        values.update({f"k{j}": 1e4, f"t{j}": 0.1, f"f{j}": 1.0, f"c{j}": 0.5})
    values.update(s1_pz=0.25, s1_nz=-1.0)
    p = np.array([values[k] for k in mf.param_names])
    x0 = consistent_initial_state(lib, p, q_alpha, np.zeros(na), q_sigma, np.array([1.0]))
    p_ctrl, p_hw = _timing_controls(mf, K5=1e-3, Q1_scale=1e-6)
    ref = np.concatenate([q_alpha, np.zeros(2 * na), [1.0]])[None, :]
    return x0, p, p_ctrl, p_hw, ref


def arm_scaling(samples: int = 2000) -> list[dict]:
    """The same figures for the URDF arms of configs/urdf, each on a table (sigma = joint 2)."""
    from codegen.robots.urdf import Arm
    from codegen.spec import Structure
    urdf = ROOT / "configs" / "urdf"
    arms = [(Arm("ur5", (urdf / "ur5.urdf").read_text(), tuple(f"joint{i}" for i in range(1, 7)), "tool0"),
             [0.0, 1.6, -1.97, -1.57, 0.0], [-1.2]),
            (Arm("panda_hand", (urdf / "panda_hand.urdf").read_text(), tuple(f"joint{i}" for i in range(1, 8)),
                 "tcp", (("finger_joint1", 0.02), ("finger_joint2", 0.02))),
             [0.0, 0.0, -2.2, 0.0, 1.9, 0.8], [0.3])]
    cases = [(Structure(robot="urdf", sigma=(1,), n_xc=2, surfaces=("plane",), arm=arm),
              lambda lib, qa=q_alpha, qs=q_sigma: _arm_scenario(lib, np.array(qa), np.array(qs)), arm.name)
             for arm, q_alpha, q_sigma in arms]
    return [{"arm": arm.name, **row} for (arm, _, _), row in zip(arms, _timed_structures(cases, samples, parts=True))]


def plot_scaling(rows: list[dict], path: Path) -> dict:
    """Log-log plot of ops and C time against n, with the fitted exponents."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = np.array([r["n"] for r in rows], dtype=float)
    series = {"SX operations (controller + RK4 step)": np.array([r["ops_total"] for r in rows], dtype=float),
              "C time per closed-loop sample (s)": np.array([r["c_sample_median_s"] for r in rows]),
              "library size (bytes)": np.array([r["library_bytes"] for r in rows], dtype=float),
              "code generation (s)": np.array([r["codegen_s"] for r in rows])}
    fig, axes = plt.subplots(1, len(series), figsize=(16, 4))
    slopes = {}
    for ax, (label, y) in zip(axes, series.items()):
        k, c = np.polyfit(np.log(n), np.log(y), 1)
        slopes[label] = float(k)
        ax.loglog(n, y, "o-")
        ax.loglog(n, np.exp(c) * n**k, "--", color="grey", label=f"~ n^{k:.2f}")
        ax.set_xlabel("links n")
        ax.set_title(label, fontsize=9)
        ax.legend()
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("Planar n-link chains on a wall (m = 1): how the generated code grows")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return slopes


def plant_loops(config, lib, samples: int = 2000, repeats: int = 5) -> dict:
    """The per-sample Python loop (P_step between the sensors and actuators) around the library's
    plant (SimulatedRobot) and around MuJoCo's (MujocoRobot), their repeats interleaved."""
    from runtime import mjcf, mjplant
    from runtime.loop import initial_controller_state, run_start
    from runtime.realtime import SimulatedRobot
    from runtime.resolve import resolve

    p = np.array(config.plant)
    _, reference, x0 = run_start(config, lib, p)
    ref_mj, x0_mj, model = mjplant.start(config, lib)
    res = resolve(config, lib, x0[:config.robot.n])

    def loop(kind: str):
        ctrl = Controller(lib, res.p_model, res.p_ctrl)
        ctrl.state[:] = initial_controller_state(config, lib, x0, p)
        if kind == "own":
            robot = SimulatedRobot(config, lib, res, ctrl, x0, reference[:samples], config.sensors.seed)
        else:
            robot = mjplant.MujocoRobot(config, lib, res, ctrl, x0_mj, ref_mj[:samples], config.sensors.seed,
                                        mjplant.MujocoPlant(model.model, mjcf.describe(config)), model.depth)
        for k in range(samples):
            robot.write(ctrl.step(robot.read(), reference[k]))
        return robot

    times: dict[str, list[float]] = {"own": [], "mujoco": []}
    for _ in range(repeats):
        for kind in times:
            times[kind].extend(timed(lambda: loop(kind), 1)[0])
    out = {k: stats(v, samples) for k, v in times.items()}
    out["mujoco"]["ratio_to_own"] = out["mujoco"]["median_s"] / out["own"]["median_s"]
    return out


def print_table(r: dict) -> None:
    print()
    print(f"{'closed loop, per sample':<40}{'median':>12}{'min':>12}{'x (a)':>10}")
    for name, v in r["closed_loop"].items():
        print(f"{name:<40}{v['median_s'] * 1e6:>10.3f}us{v['min_s'] * 1e6:>10.3f}us{v['ratio_to_a']:>10.1f}")
    f = r["fused_speedup"]
    print(f"fused sample: {f['a0_over_a']:.2f}x the loop taken apart (a0), {f['vm_over_a']:.1f}x the CasADi VM (b)")
    h = r["closed_loop_c_harness"]
    print(f"{'  C harness, one sample timed alone':<40}{h['median_ns'] / 1e3:>10.3f}us{h['min_ns'] / 1e3:>10.3f}us"
          f"   p99 {h['p99_ns']:.0f} ns")
    print()
    print(f"{'control law, per call':<40}{'median':>12}{'min':>12}")
    c = r["control_law"]["c_harness"]
    print(f"{'C harness (1e6 calls)':<40}{c['median_ns']:>10.1f}ns{c['min_ns']:>10.1f}ns"
          f"   p99 {c['p99_ns']:.0f} ns, max {c['max_ns']:.0f} ns")
    for name in ("python_realtime_api", "casadi_external"):
        v = r["control_law"][name]
        print(f"{name:<40}{v['median_s'] * 1e6:>10.3f}us{v['min_s'] * 1e6:>10.3f}us")
    print(f"casadi.external / realtime API: {r['control_law']['casadi_external']['ratio_to_python_realtime']:.1f}x")
    pl = r["plants"]
    print(f"{'Python loop, library plant (P_sense...)':<40}{pl['own']['median_s'] * 1e6:>10.3f}us"
          f"{pl['own']['min_s'] * 1e6:>10.3f}us")
    print(f"{'Python loop, MuJoCo plant':<40}{pl['mujoco']['median_s'] * 1e6:>10.3f}us"
          f"{pl['mujoco']['min_s'] * 1e6:>10.3f}us   {pl['mujoco']['ratio_to_own']:.1f}x the library plant's "
          f"Python loop, {pl['mujoco']['ratio_to_a']:.0f}x (a)")
    print()
    print("parity against (a), max |dq| and max |dx| over the whole state:")
    for k, v in r["parity"].items():
        print(f"  {k:<28}{v['value']:.3g}  (limit {v['limit']:g}) {'ok' if v['ok'] else 'FAIL'}")
    if "scaling" not in r:
        return
    print()
    print("scaling (planar chains on a wall):")
    print(f"  {'n':>2} {'codegen':>9} {'first build':>12} {'ops ctrl+rk4':>13} {'library':>10} {'C/sample':>10}")
    for row in r["scaling"]:
        build = "(cached)" if row["first_load_s"] is None else f"{row['first_load_s']:.1f}s"
        print(f"  {row['n']:>2} {row['codegen_s']:>8.2f}s {build:>12} {row['ops_total']:>13} "
              f"{row['library_bytes']:>9}B {row['c_sample_median_s'] * 1e6:>8.2f}us")
    print("  fitted exponents: " + ", ".join(f"{k}: n^{v:.2f}" for k, v in r["scaling_exponents"].items()))
    print()
    print("URDF arms on a table (configs/urdf):")
    for row in r.get("arms", []):
        build = "(cached)" if row["first_load_s"] is None else f"{row['first_load_s']:.1f}s"
        print(f"  {row['arm']:<11} n={row['n']} {row['codegen_s']:>6.2f}s {build:>9} {row['ops_total']:>7} ops "
              f"{row['library_bytes']:>9}B {row['c_sample_median_s'] * 1e6:>7.2f}us")
        if "c_call_ns" in row:
            calls = ", ".join(f"{fn} {v['median_ns'] / 1e3:.2f}us ({row['ops'].get(fn, '-')} ops)"
                              for fn, v in row["c_call_ns"].items())
            print(f"    alone: {calls}")
            print("    ops of each term alone: " + ", ".join(f"{k} {v}" for k, v in row["ops_parts"].items()))


if __name__ == "__main__":
    sys.exit(main())

"""Export a resolved scenario as a C header, for the C-only example in examples/firmware.

The header carries every number the generated code needs (parameter vectors,
the consistent initial state, the references' definitions) and the CSV header
of ``trajectory.csv``, so a firmware build reproduces ``runtime simulate``
without Python.
"""

from __future__ import annotations

import math

import numpy as np

from codegen.config import Config
from runtime.library import Library
from runtime.outputs import csv_columns
from runtime.loop import SimulationResult


def _c(v: float) -> str:
    """A literal that is exact in double and cast cleanly in float."""
    if math.isinf(v):
        return "FJR_R(INFINITY)" if v > 0 else "FJR_R(-INFINITY)"
    return f"FJR_R({float(v)!r})"


def _array(name: str, values, size_macro: str) -> str:
    vals = ", ".join(_c(v) for v in np.ravel(values))
    return f"static const casadi_real {name}[{size_macro}] = {{{vals}}};\n"


def scenario_header(config: Config, lib: Library, result: SimulationResult) -> str:
    """The C header for ``config`` (``result`` is a run of it, for the resolved numbers)."""
    P = lib.name
    PU = P.upper()
    res, sim = result.resolved, config.simulation
    header = ",".join(name for name, _ in csv_columns(result))
    knots = max(len(p.t) for p in config.lambda_d)
    by_joint = {s.joint: s for s in config.q_d}
    sines = [by_joint[j] for j in config.alpha]
    out = [
        f"/* GENERATED FILE - DO NOT EDIT. Written by `python -m runtime export-scenario {config.path.name}`.\n"
        f" * The scenario of {config.path.name} resolved for {P}_api.h (model hash {lib.manifest.model_hash}).\n */\n",
        "#ifndef SCENARIO_H\n#define SCENARIO_H\n\n",
        f'#include "{P}_api.h"\n\n',
        f"#define SC(name) {P}_##name\n",
        f"#define SC_N {PU}_N\n#define SC_M {PU}_M\n#define SC_NA {PU}_NA\n#define SC_NX {PU}_NX\n",
        f"#define SC_NP {PU}_NP\n#define SC_NCTRL {PU}_NCTRL\n#define SC_NSIM {PU}_NSIM\n",
        f"#define SC_NDIAG {PU}_NDIAG\n#define SC_DIAG_THETA_D {PU}_DIAG_THETA_D\n#define SC_DIAG_RHO {PU}_DIAG_RHO\n",
        f"#define SC_NHW {PU}_NHW\n#define SC_NHWS {PU}_NHWS\n#define SC_NMEAS {PU}_NMEAS\n",
        f"#define SC_SENSOR_SEED {config.sensors.seed}ULL\n",
        f"#define SC_FATAL {PU}_FATAL\n#define SC_MODEL_HASH {PU}_MODEL_HASH\n#define SC_SZ_W {PU}_SZ_W\n",
        f"#define SC_N_SAMPLES {sim.n_steps + 1}LL\n#define SC_SUBSTEPS {sim.substeps}\n",
        f"#define SC_CONTROL_PERIOD {_c(sim.control_period)}\n#define SC_KNOTS {knots}\n\n",
        f'static const char SC_CSV_HEADER[] = "{header}";\n',
        f'static const char SC_MODEL_HASH_EXPECTED[] = "{lib.manifest.model_hash}";\n\n',
        _array("SC_P_PLANT", res.p_plant, "SC_NP"),
        _array("SC_P_MODEL", res.p_model, "SC_NP"),
        _array("SC_P_CTRL", res.p_ctrl, "SC_NCTRL"),
        _array("SC_P_SIM", res.p_sim, "SC_NSIM"),
        "/* the simulated actuators and sensors (P_robot_read, P_robot_write, P_simulate) */\n",
        _array("SC_P_HW", res.p_hw, "SC_NHW"),
        _array("SC_X0", result.x0, "SC_NX"),
        "/* q^d_j(t) = offset + amplitude sin(omega t + phase), per position joint, in alpha order */\n",
        _array("SC_QD_OFFSET", [s.offset for s in sines], "SC_NA"),
        _array("SC_QD_AMPLITUDE", [s.amplitude for s in sines], "SC_NA"),
        _array("SC_QD_OMEGA", [s.omega for s in sines], "SC_NA"),
        _array("SC_QD_PHASE", [s.phase for s in sines], "SC_NA"),
        "/* lambda^d_i(t): piecewise linear through (t, value), held outside; unused knots repeat the last */\n",
        f"static const int SC_LD_COUNT[SC_M] = {{{', '.join(str(len(p.t)) for p in config.lambda_d)}}};\n",
        _array("SC_LD_T", [list(p.t) + [p.t[-1]] * (knots - len(p.t)) for p in config.lambda_d], "SC_M * SC_KNOTS"),
        _array("SC_LD_VALUE", [list(p.value) + [p.value[-1]] * (knots - len(p.t)) for p in config.lambda_d],
               "SC_M * SC_KNOTS"),
        "\n#endif\n",
    ]
    return "".join(out)

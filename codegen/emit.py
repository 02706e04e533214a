"""Emit C for one structure: CasADi's functions, the loop driver and a manifest.

Output, for a structure named ``P`` (see :attr:`codegen.spec.Structure.name`):

- ``P.c``, ``P.h``: the CasADi functions (controller, plant_step, plant_output,
  constraint, static_theta);
- ``P_loop.c``, ``P_loop.h``: the N-step closed loop in one call, and the dimensions;
- ``P.json``: the manifest the runtime loads by (layouts, sizes, hash).

Everything is deterministic: the same sources and CasADi version give the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path
from string import Template

import casadi as ca

from codegen.functions import Model, all_functions
from codegen.spec import Structure, model_hash

_TEMPLATES = Path(__file__).resolve().parent / "templates"


def _banner(model: Model, digest: str, functions: tuple[ca.Function, ...], what: str) -> str:
    s = model.structure
    ops = ", ".join(f"{f.name().removeprefix(s.name + '_')} {f.n_instructions()}" for f in functions)
    return (
        "/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.\n"
        f" * {what}\n"
        f" * Generator: codegen (this repository), CasADi {ca.__version__}\n"
        f" * Inputs: robot={s.robot} sigma={[j + 1 for j in s.sigma]} (1-based) n_xc={s.n_xc}\n"
        f" * Model hash: {digest}\n"
        f" * SX operations: {ops}\n"
        " */\n"
    )


def _manifest(model: Model, digest: str, functions: tuple[ca.Function, ...]) -> dict:
    r, s = model.robot, model.structure
    return {
        "name": s.name,
        "model_hash": digest,
        "casadi": ca.__version__,
        "robot": r.name,
        "n": r.n,
        "m": r.m,
        "alpha": list(model.split.alpha),
        "sigma": list(model.split.sigma),
        "n_x": model.n_x,
        "n_xc": s.n_xc,
        "param_names": list(r.param_names),
        "layouts": {name: getattr(model, name).to_json() for name in
                    ("control", "simulation", "measurement", "reference", "diagnostics", "log")},
        "functions": {f.name(): {"n_instructions": f.n_instructions(),
                                 "in": [f.name_in(i) for i in range(f.n_in())],
                                 "out": [f.name_out(i) for i in range(f.n_out())]}
                      for f in functions},
    }


def _substitutions(model: Model, digest: str, functions: tuple[ca.Function, ...]) -> dict[str, str]:
    r, s = model.robot, model.structure
    return {
        "P": s.name, "PU": s.name.upper(), "GUARD": s.name.upper() + "_LOOP_H", "HASH": digest,
        "N": str(r.n), "M": str(r.m), "NX": str(model.n_x), "NXC": str(s.n_xc), "NP": str(r.n_p),
        "NCTRL": str(model.control.size), "NSIM": str(model.simulation.size),
        "NMEAS": str(model.measurement.size), "NREF": str(model.reference.size),
        "NDIAG": str(model.diagnostics.size), "NLOG": str(model.log.size),
        "SZ_ARG": str(max(f.sz_arg() for f in functions)),
        "SZ_RES": str(max(f.sz_res() for f in functions)),
        "SZ_IW": str(max(f.sz_iw() for f in functions)),
        "SZ_W": str(max(f.sz_w() for f in functions)),
    }


def generate(structure: Structure, out_dir: Path) -> list[Path]:
    """Write the C sources, headers and manifest for ``structure`` into ``out_dir``.

    Returns
    -------
    list of Path
        The files written, in a fixed order.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    model = Model.of(structure)
    digest = model_hash(structure)
    functions = all_functions(model)
    name = structure.name

    cg = ca.CodeGenerator(name, {"with_header": True})
    for f in functions:
        cg.add(f)
    cg.generate(str(out_dir) + "/")
    written = []
    for suffix in (".c", ".h"):
        path = out_dir / f"{name}{suffix}"
        path.write_text(_banner(model, digest, functions, "CasADi functions of the control law and plant.")
                        + path.read_text())
        written.append(path)

    subs = _substitutions(model, digest, functions)
    for template in ("loop.c", "loop.h"):
        path = out_dir / f"{name}_{template}"
        body = Template((_TEMPLATES / template).read_text()).substitute(subs)
        path.write_text(_banner(model, digest, functions, f"Closed-loop driver, from codegen/templates/{template}.")
                        + body)
        written.append(path)

    path = out_dir / f"{name}.json"
    path.write_text(json.dumps(_manifest(model, digest, functions), indent=2, sort_keys=True) + "\n")
    written.append(path)
    return written

"""Emit C for one structure: CasADi's functions, the controller API and a manifest.

Output, for a structure named ``P`` (see :attr:`codegen.spec.Structure.name`):

- ``fjr_real.h``: the precision switch (``-DFJR_FLOAT``), shared by all structures;
- ``P.c``, ``P.h``: the CasADi functions (controller and its steady variant,
  plant_rk4, plant_output, the fused sample and its steady variant,
  constraint, static_theta, joint_diagonals), made precision-clean;
- ``P_api.c``, ``P_api.h``: the firmware API (structs, init, step, plant) and
  the N-sample simulation loop in one call;
- ``P.json``: the manifest the runtime loads by (layouts, sizes, hash).

Everything is deterministic: the same sources and CasADi version give the same bytes.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from string import Template

import casadi as ca

from codegen import layout as L
from codegen.functions import SymbolicModel, all_functions
from codegen.spec import Structure, model_hash
from codegen.status import FATAL, MEANING, Status

_TEMPLATES = Path(__file__).resolve().parent / "templates"

# libm functions CasADi's SX code generation may call; FJR_MATH picks the float variant.
_LIBM = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
         "exp", "log", "sqrt", "pow", "fabs", "floor", "ceil", "fmin", "fmax", "fmod", "erf")
_CALL = re.compile(r"(?<![\w.])(" + "|".join(_LIBM) + r")\(")
_INLINE = ("fmin", "fmax")  # fjr_real.h's own, inline
# Floating literals as CasADi prints them ("2.", "1.5e-01"); integers are left alone.
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
# CasADi guards every element read and write against NULL buffers; our callers
# (the API and the runtime) always pass every buffer, so the guards only cost.
_GUARDED_READ = re.compile(r"(arg\[\d+\])\? \1(\[\d+\]) : 0")
_GUARDED_WRITE = re.compile(r"if \((res\[\d+\])!=0\) ")
# A function definition on one line: "[qualifiers] type name(params) {".
_DEFINITION = re.compile(r"^(?!\s)([\w \*]+?\b\w+)\(([^()]*)\)\s*\{\s*$")


def _mark_parameters_used(line: str) -> str:
    """Append ``(void)p;`` for every named parameter, so -Wextra finds none unused."""
    m = _DEFINITION.match(line)
    if not m or m.group(2).strip() in ("", "void"):
        return line
    names = [re.findall(r"\w+", p)[-1] for p in m.group(2).split(",")]
    return line + " " + " ".join(f"(void){n};" for n in names)


def precision_clean(source: str) -> str:
    """CasADi's C made to build as float or double without any double promotion.

    Math calls become ``FJR_MATH(sin)(...)`` (``fmin`` and ``fmax`` fjr_real.h's inline
    ``fjr_fmin``, ``fjr_fmax``), floating literals ``FJR_R(...)``,
    and unused parameters are marked used. ``fjr_real.h`` is included first so
    that it, not CasADi's default, defines ``casadi_real``. The NULL guards on
    argument reads and result writes are removed: every buffer is required.
    """
    out = []
    for line in source.splitlines():
        if line.lstrip().startswith(("#", "/*", "*")):
            out.append(line)
            continue
        line = _GUARDED_READ.sub(r"\1\2", line)
        line = _GUARDED_WRITE.sub("", line)
        line = _CALL.sub(lambda mm: f"fjr_{mm.group(1)}(" if mm.group(1) in _INLINE
                         else f"FJR_MATH({mm.group(1)})(", line)
        line = _LITERAL.sub(lambda mm: f"FJR_R({mm.group(1)})", line)
        out.append(_mark_parameters_used(line))
    return '#include "fjr_real.h"\n' + "\n".join(out) + "\n"


def _banner(model: SymbolicModel, digest: str, functions: tuple[ca.Function, ...], what: str) -> str:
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


def _manifest(model: SymbolicModel, digest: str, functions: tuple[ca.Function, ...]) -> dict:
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
                    ("control", "simulation", "measurement", "reference", "diagnostics", "log",
                     "state", "hardware", "hardware_state", "plant_state")},
        "functions": {f.name(): {"n_instructions": f.n_instructions(),
                                 "in": [f.name_in(i) for i in range(f.n_in())],
                                 "out": [f.name_out(i) for i in range(f.n_out())],
                                 "sz_w": f.sz_w()}
                      for f in functions},
    }


def _status_macros(pu: str) -> str:
    """Every status bit of :mod:`codegen.status` as a macro with its meaning, and the FATAL mask."""
    lines = [f"#define {pu}_OK 0"]
    for bit in Status:
        fatal, meaning = MEANING[bit]
        lines.append(f"#define {pu}_{bit.name} {int(bit)}  /* {'fatal' if fatal else 'warning'}: {meaning} */")
    lines.append(f"#define {pu}_FATAL ({' | '.join(f'{pu}_{bit.name}' for bit in Status if bit & FATAL)})")
    return "\n".join(lines)


def _offsets(pu: str, prefix: str, layout: L.Layout, where: str = "") -> str:
    """``#define PU_PREFIX_BLOCK offset`` for each block (with ``where`` said beside each, if given)."""
    return "\n".join(f"#define {pu}_{prefix}_{b.name.upper()} {b.offset}"
                     + (f"  /* {b.name} ({b.size}) in {where} */" if where else "") for b in layout.blocks)


def _fields(layout: L.Layout) -> str:
    """A struct's members, one array per block, in the layout's order: ``q[2], dq[2], ...``."""
    return "casadi_real " + ", ".join(f"{b.name}[{b.size}]" for b in layout.blocks) + ";"


def _pack(what: str, struct: str, layout: L.Layout, unpack: bool = True) -> str:
    """``pack_<what>`` (struct to flat vector) and, if ``unpack``, its inverse, block by block of ``layout``."""
    to_v = "\n".join(f"  memcpy(v + {b.offset}, s->{b.name}, sizeof s->{b.name});" for b in layout.blocks)
    out = f"static void pack_{what}(const {struct} *s, casadi_real *v) {{\n{to_v}\n}}\n"
    if unpack:
        from_v = "\n".join(f"  memcpy(s->{b.name}, v + {b.offset}, sizeof s->{b.name});" for b in layout.blocks)
        out += f"\nstatic void unpack_{what}(const casadi_real *v, {struct} *s) {{\n{from_v}\n}}\n"
    return out


def _sz_w(functions: tuple[ca.Function, ...], *suffixes: str) -> str:
    """The largest work array among the functions named ``*_<suffix>``."""
    return str(max(f.sz_w() for f in functions if f.name().endswith(suffixes)))


def _substitutions(model: SymbolicModel, digest: str, functions: tuple[ca.Function, ...]) -> dict[str, str]:
    r, s = model.robot, model.structure
    pu = s.name.upper()
    # The fused sample writes the true [x; lambda] straight into a log row's opening.
    if model.log["lambda"].offset != model.n_x or model.log["q"].offset != 0:
        raise ValueError("log_layout must open with the measurement [q; dq; theta; dtheta; lambda]")
    return {
        "P": s.name, "PU": pu, "GUARD": s.name.upper() + "_API_H", "HASH": digest,
        "N": str(r.n), "M": str(r.m), "NA": str(r.n - r.m), "NX": str(model.n_x), "NXC": str(s.n_xc),
        "NXK": str(model.state.size), "NHW": str(model.hardware.size),
        "NHWS": str(model.hardware_state.size), "MAX_DELAY": str(L.MAX_DELAY),
        "NP": str(r.n_p), "NCTRL": str(model.control.size), "NSIM": str(model.simulation.size),
        "NMEAS": str(model.measurement.size), "NREF": str(model.reference.size),
        "NDIAG": str(model.diagnostics.size), "NLOG": str(model.log.size),
        "SZ_ARG": str(max(f.sz_arg() for f in functions)),
        "SZ_RES": str(max(f.sz_res() for f in functions)),
        "SZ_IW": str(max(f.sz_iw() for f in functions)),
        "SZ_W": str(max(f.sz_w() for f in functions)),
        "SZ_W_STEP": _sz_w(functions, "_controller", "_controller_steady"),
        "SZ_W_PLANT": _sz_w(functions, "_plant_rk4", "_plant_output"),
        "SZ_W_SAMPLE": _sz_w(functions, "_sample", "_sample_steady"),
        "GUARD_OFFSET": str(model.control["guard"].offset), "NGUARD": str(len(L.GUARDS)),
        "STATUS": _status_macros(pu),
        "DIAG_OFFSETS": _offsets(pu, "DIAG", model.diagnostics, "diag"),
        "MEASUREMENT_FIELDS": _fields(model.measurement),
        "REFERENCE_FIELDS": _fields(model.reference),
        "PLANT_STATE_FIELDS": _fields(model.plant_state),
        "OFFSETS": "\n".join(_offsets(pu, prefix, layout) for prefix, layout in (
            ("HW", model.hardware), ("HWS", model.hardware_state), ("LOG", model.log),
            ("SIM", model.simulation), ("XK", model.state), ("CTRL", model.control),
            ("GUARD", L.Layout.of(*[(g, (1, 1)) for g in L.GUARDS])),
            ("EST", L.Layout.of(*[(e, (1, 1)) for e in L.ESTIMATOR])))),
        "PACK": "\n".join((_pack("measurement", f"{s.name}_measurement", model.measurement),
                           _pack("reference", f"{s.name}_reference", model.reference),
                           _pack("state", f"{s.name}_plant_state", model.plant_state))),
    }


def generate(structure: Structure, out_dir: Path) -> list[Path]:
    """Write the C sources, headers and manifest for ``structure`` into ``out_dir``.

    Returns
    -------
    list of Path
        The files written, in a fixed order.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    model = SymbolicModel.of(structure)
    digest = model_hash(structure)
    functions = all_functions(model)
    name = structure.name

    real_h = out_dir / "fjr_real.h"
    real_h.write_text("/* Copied from codegen/templates/fjr_real.h by `make generate`. DO NOT EDIT. */\n"
                      + (_TEMPLATES / "fjr_real.h").read_text())
    written = [real_h]

    cg = ca.CodeGenerator(name, {"with_header": True})
    for f in functions:
        cg.add(f)
    cg.generate(str(out_dir) + "/")
    for suffix in (".c", ".h"):
        path = out_dir / f"{name}{suffix}"
        path.write_text(_banner(model, digest, functions, "CasADi functions of the control law and plant.")
                        + precision_clean(path.read_text()))
        written.append(path)

    subs = _substitutions(model, digest, functions)
    for template in ("api.c", "api.h"):
        path = out_dir / f"{name}_{template}"
        body = Template((_TEMPLATES / template).read_text()).substitute(subs)
        path.write_text(_banner(model, digest, functions, f"Controller API, from codegen/templates/{template}.")
                        + body)
        written.append(path)

    path = out_dir / f"{name}.json"
    path.write_text(json.dumps(_manifest(model, digest, functions), indent=2, sort_keys=True) + "\n")
    written.append(path)
    return written

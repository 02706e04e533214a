"""The generated C against CasADi's SX virtual machine, and the generated files against a fresh generation."""

from __future__ import annotations

import filecmp
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from codegen.emit import generate
from codegen.functions import all_functions
from runtime.paths import GENERATED

N_SAMPLES = 1000


def _inputs(name: str, env, model):
    n = model.robot.n
    return {
        "meas": env.measurement, "ref": env.reference, "xk": lambda: env.any_controller_state(model.state),
        "p_model": env.params, "p_plant": env.params, "p": env.params,
        "p_ctrl": lambda: env.p_ctrl(model.control), "p_sim": env.p_sim,
        "x": env.state, "tau": lambda: env.rng.uniform(-20, 20, n),
        "q": lambda: env.state()[:n], "dq": lambda: env.state()[n:2 * n],
        "lambda": lambda: env.rng.uniform(0, 15, model.robot.m),
    }[name]


@pytest.mark.parametrize("index", range(9))
def test_compiled_matches_sx(index, lib, model, envelope):
    """Every exported function, on 1,000 random inputs, to 1e-12 relative to the output's scale."""
    f = all_functions(model)[index]
    short = f.name().removeprefix(model.structure.name + "_")
    c_fun = getattr(lib, short)
    gens = [_inputs(f.name_in(i), envelope, model) for i in range(f.n_in())]
    samples = [[g() for g in gens] for _ in range(N_SAMPLES)]
    vm = f.map(N_SAMPLES)(*[np.column_stack([s[i] for s in samples]) for i in range(f.n_in())])
    vm = vm if isinstance(vm, (list, tuple)) else [vm]
    for k, s in enumerate(samples):
        got = [o.copy() for o in c_fun(*s)]
        for j, out in enumerate(got):
            ref = np.asarray(ca.DM(vm[j])[:, k]).ravel(order="F")
            assert np.all(np.isfinite(ref)), f"{f.name()} VM output {f.name_out(j)} not finite"
            scale = max(1.0, np.max(np.abs(ref)))
            assert np.max(np.abs(out - ref)) <= 1e-12 * scale, (f.name(), f.name_out(j), k)


@pytest.mark.parametrize("name", ["paper_fig4", "three_link_wall", "three_link_wall_normal", "four_link_arc"])
def test_generated_is_up_to_date(tmp_path, name):
    """A fresh generation equals the committed generated/ byte for byte (CasADi is pinned)."""
    from codegen.config import load_config
    from conftest import ROOT
    generate(load_config(ROOT / "configs" / f"{name}.toml").structure, tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    _, mismatch, missing = filecmp.cmpfiles(GENERATED, tmp_path, names, shallow=False)
    assert not mismatch and not missing, f"generated/ differs in {mismatch + missing}: run `make generate`"


def test_generation_is_deterministic(tmp_path, config):
    a, b = tmp_path / "a", tmp_path / "b"
    generate(config.structure, a)
    generate(config.structure, b)
    assert all(filecmp.cmp(a / p.name, b / p.name, shallow=False) for p in a.iterdir())


def test_banner_names_generator_and_op_count(config):
    text = (GENERATED / f"{config.structure.name}.c").read_text()
    head = text[:600]
    assert "GENERATED FILE - DO NOT EDIT" in head
    assert "robot=paper_two_link sigma=[2]" in head
    assert "SX operations: controller " in head


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
def test_every_exported_symbol_is_prefixed(lib, config):
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib.path)], capture_output=True,
                         text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert symbols, "nm found no exported symbols"
    stray = [s for s in symbols if not s.startswith(config.structure.name + "_")]
    assert not stray, f"unprefixed exports: {stray}"

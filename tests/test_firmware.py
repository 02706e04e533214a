"""Firmware-grade C: compile gates, the C-only example, ARM cross builds and qemu parity.

Tests that need a toolchain this machine lacks skip with the Debian package to
install; `.ci/run` installs all of them, so CI runs every one.
"""

from __future__ import annotations

import shutil
import sys
import subprocess

import numpy as np
import pytest

from conftest import PAPER, ROOT, need
from runtime.controller import Controller
from runtime.build import strict_flags
from runtime.paths import GENERATED

STRICT = strict_flags()  # the Makefile's, from codegen/templates/cflags.txt
# Closed-loop float against double (or float on two machines): the trajectories, not
# tau, whose float rounding the robust gains amplify (docs/tutorial/firmware.md, float against double).
# Achieved: 8.9e-6, 3.1e-5 and 3.6e-3.
FLOAT_TOL = {"q1": 3e-5, "q2": 1e-4, "lambda1": 1e-2}


def make(*targets: str) -> None:
    subprocess.run(["make", "-s", *targets], cwd=ROOT, check=True, capture_output=True)


def read_csv(text_or_path) -> np.ndarray:
    return np.genfromtxt(text_or_path, delimiter=",", names=True)


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cc", ["gcc", pytest.param("clang", marks=need("clang", "clang"))])
def test_generated_c_compiles_without_a_warning(tmp_path, cc, precision):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} missing: apt-get install {cc}")
    flags = STRICT + (["-DFJR_FLOAT"] if precision == "float" else [])
    for src in sorted(GENERATED.glob("*.c")):
        proc = subprocess.run([cc, *flags, "-O2", "-I", str(GENERATED), "-c", str(src), "-o",
                               str(tmp_path / (src.stem + ".o"))], capture_output=True, text=True)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr


@pytest.fixture(scope="module")
def contact_c(tmp_path_factory):
    """The C of structures that only build on demand: a compliant, rubbing wall with friction
    compensation and an approach (the example), and a rigid rubbing wall on a planar chain."""
    from codegen.config import load_config
    from codegen.emit import generate
    from codegen.contact import Contact
    import dataclasses
    out = tmp_path_factory.mktemp("contact_c")
    approach = load_config(ROOT / "examples" / "contact" / "approach_friction.toml").structure
    chain = load_config(ROOT / "configs" / "three_link_wall_normal.toml").structure
    for structure in (approach, dataclasses.replace(chain, contact=Contact((False, False), (True, False)))):
        generate(structure, out)
    return out


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cc", ["gcc", pytest.param("clang", marks=need("clang", "clang"))])
def test_the_contact_models_c_compiles_without_a_warning(contact_c, cc, precision):
    """The same gate for the contact models, the compensation and the approach: no ?: on a double
    (clang's -Wfloat-conversion), no double promotion in the float build."""
    flags = STRICT + (["-DFJR_FLOAT"] if precision == "float" else []) + ["-DFJR_SOURCE_DIGEST=\"x\""]
    sources = sorted(contact_c.glob("*.c"))
    assert len(sources) == 4
    for src in sources:
        proc = subprocess.run([cc, *flags, "-O2", "-I", str(contact_c), "-c", str(src), "-o",
                               str(contact_c / f"{src.stem}_{cc}_{precision}.o")], capture_output=True, text=True)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr


@pytest.fixture(scope="module")
def host_runs():
    make("firmware")
    out = {}
    for name in ("paper_fig4", "paper_fig4_float"):
        proc = subprocess.run([str(ROOT / "build" / "firmware" / name)], capture_output=True, text=True, check=True)
        out[name] = proc.stdout
    return out


@pytest.fixture(scope="module")
def python_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("py")
    subprocess.run([sys.executable, "-m", "runtime", "simulate", str(PAPER), "--out", str(out), "--no-figure"],
                   cwd=ROOT, check=True, capture_output=True)
    return read_csv(out / "trajectory.csv")


def test_host_example_matches_the_python_runtime(host_runs, python_run, tmp_path):
    (tmp_path / "c.csv").write_text(host_runs["paper_fig4"])
    c = read_csv(tmp_path / "c.csv")
    assert c.dtype.names == python_run.dtype.names
    assert len(c) == len(python_run) == 100001
    # The same C through the same compiler: bit-identical is what is achieved, at 17 digits.
    for col in c.dtype.names:
        np.testing.assert_array_equal(c[col], python_run[col], err_msg=col)


def test_float_example_tracks_like_the_double_one(host_runs, tmp_path):
    (tmp_path / "d.csv").write_text(host_runs["paper_fig4"])
    (tmp_path / "f.csv").write_text(host_runs["paper_fig4_float"])
    d, f = read_csv(tmp_path / "d.csv"), read_csv(tmp_path / "f.csv")
    for col, tol in FLOAT_TOL.items():
        assert np.max(np.abs(f[col] - d[col])) <= tol, col
    late = f["t"] >= 3
    assert np.max(np.abs(f["q1"] - f["qd1"])[late]) <= 5e-3
    assert np.sqrt(np.mean((f["lambda1"] - f["lambda_d1"])[late] ** 2)) <= 0.03 * 10.0


def test_no_heap_no_io_in_the_generated_objects(tmp_path):
    """Only libm and memcpy/memset are called: no malloc, printf or other libc."""
    allowed = {"memcpy", "memset", "sin", "cos", "sqrt", "fabs", "fmin", "fmax", "tan", "atan2", "exp", "log",
               "pow", "sincos", "__stack_chk_fail"}
    for src in sorted(GENERATED.glob("*.c")):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["gcc", *STRICT, "-O2", "-I", str(GENERATED), "-c", str(src), "-o", str(obj)], check=True)
        undefined = subprocess.run(["nm", "-u", "--format=just-symbols", str(obj)], capture_output=True,
                                   text=True, check=True).stdout.split()
        prefix = src.stem.removesuffix("_api")
        stray = [s for s in undefined if s not in allowed and not s.startswith(prefix)]
        assert not stray, (src.name, stray)


def test_two_controller_instances_are_independent(lib, paper_result):
    """Interleaving two instances on different inputs gives what each gives alone."""
    res = paper_result.resolved
    meas = np.column_stack([paper_result[k] for k in ("q", "dq", "theta", "dtheta", "lambda")])
    ref = np.column_stack([paper_result[k] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    alone_a, alone_b = Controller(lib, res.p_model, res.p_ctrl), Controller(lib, res.p_model, res.p_ctrl)
    a, b = Controller(lib, res.p_model, res.p_ctrl), Controller(lib, res.p_model, res.p_ctrl)
    ka, kb = range(0, 3000), range(50000, 53000)
    want_a = [alone_a.step(meas[k], ref[k]).copy() for k in ka]
    want_b = [alone_b.step(meas[k], ref[k]).copy() for k in kb]
    for i, (i_a, i_b) in enumerate(zip(ka, kb)):
        np.testing.assert_array_equal(a.step(meas[i_a], ref[i_a]), want_a[i])
        np.testing.assert_array_equal(b.step(meas[i_b], ref[i_b]), want_b[i])


@need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
def test_cortex_m4f_float_build_calls_no_double_code():
    make("build/arm/m4f.txt")
    report = (ROOT / "build" / "arm" / "m4f.txt").read_text()
    undefined = report.split("# undefined symbols")[1].split()
    assert not [s for s in undefined if s.startswith("__aeabi_d")], undefined
    double_libm = {"sin", "cos", "tan", "sqrt", "fabs", "fmin", "fmax", "exp", "log", "pow", "atan2"}
    assert not double_libm & set(undefined), undefined
    assert "sinf" in undefined and "cosf" in undefined
    assert "_step\t" in report  # the stack report lists the step function


@need("qemu-arm", "qemu-user")
@need("arm-linux-gnueabihf-gcc", "gcc-arm-linux-gnueabihf")
@pytest.mark.parametrize("name", ["paper_fig4", "paper_fig4_float"])
def test_arm_linux_build_under_qemu_matches_x86(host_runs, tmp_path, name):
    make(f"build/arm/{name}")
    proc = subprocess.run(["qemu-arm", str(ROOT / "build" / "arm" / name)], capture_output=True, text=True, check=True)
    (tmp_path / "arm.csv").write_text(proc.stdout)
    (tmp_path / "x86.csv").write_text(host_runs[name])
    arm, x86 = read_csv(tmp_path / "arm.csv"), read_csv(tmp_path / "x86.csv")
    assert arm.dtype.names == x86.dtype.names and len(arm) == len(x86)
    if name.endswith("float"):  # bit-identical achieved; a few float ulps allowed
        for col in FLOAT_TOL:
            assert np.max(np.abs(arm[col] - x86[col])) <= 1e-6 * max(1.0, np.max(np.abs(x86[col]))), col
    else:
        for col in ("tau1", "tau2"):
            # 7e-10 achieved on tau1 (qemu's libm differs in the last bits; the gain chain amplifies)
            assert np.max(np.abs(arm[col] - x86[col])) <= 1e-9 * np.max(np.abs(x86[col])), col


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_firmware_tutorials_example_compiles(tmp_path, precision):
    text = (ROOT / "docs" / "tutorial" / "firmware.md").read_text()
    block = text.split("```c\n", 1)[1].split("```", 1)[0]
    src = tmp_path / "tick.c"
    src.write_text(block)
    flags = STRICT + (["-DFJR_FLOAT"] if precision == "float" else [])
    proc = subprocess.run(["gcc", *flags, "-I", str(GENERATED), "-c", str(src), "-o", str(tmp_path / "tick.o")],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr

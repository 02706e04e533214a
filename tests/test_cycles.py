"""The Cortex-M report: instruction classes, the trace's count, the cycle model and the stack bound,
then the whole chain under qemu-arm on a loop of known work and on the paper arm's law."""

from __future__ import annotations

import collections
import subprocess

import casadi as ca
import pytest

from bench import cycles
from codegen.functions import controller
from conftest import ROOT, need
from runtime.paths import GENERATED

FW = ROOT / "examples" / "firmware"
PAPER = "fjr_paper_two_link_s2_c2"


@pytest.mark.parametrize("mnemonic, operands, want", [
    ("vadd.f32", "s0, s1, s2", ("fp", 1)),
    ("vnmul.f32", "s0, s1, s2", ("fp", 1)),
    ("vmla.f32", "s0, s1, s2", ("fp_mac", 1)),
    ("vfnms.f64", "d0, d1, d2", ("fp64_mac", 1)),
    ("vdiv.f32", "s0, s1, s2", ("fp_div", 1)),
    ("vsqrt.f64", "d0, d1", ("fp64_div", 1)),
    ("vmul.f64", "d0, d1, d2", ("fp64", 1)),
    ("vmov", "r0, r1, d0", ("fp", 1)),
    ("vldr", "s0, [r1, #4]", ("memory", 1)),
    ("vldr", "d8, [r1]", ("memory", 2)),
    ("ldrd", "r0, r1, [r2]", ("memory", 2)),
    ("str.w", "r3, [sp, #8]", ("memory", 1)),
    ("push.w", "{r4, r5, r6, r7, r8, lr}", ("multi", 6)),
    ("vpush", "{d8, d9, d10}", ("multi", 6)),
    ("vldmia", "r0!, {s0-s3}", ("multi", 4)),
    ("ldm.w", "r0, {r1, r2}", ("multi", 2)),
    ("b", "#0x104", ("branch", 1)),
    ("bls", "#0x104", ("branch", 1)),
    ("bne.w", "#0x104", ("branch", 1)),
    ("bl", "#0x104", ("branch", 1)),
    ("blx", "r3", ("branch", 1)),
    ("cbz", "r0, #0x10", ("branch", 1)),
    ("bic", "r0, r0, #3", ("alu", 1)),
    ("bfi", "r0, r1, #0, #8", ("alu", 1)),
    ("lsls", "r0, r0, #2", ("alu", 1)),
    ("ite", "eq", ("alu", 1)),
    ("mla", "r0, r1, r2, r3", ("mul", 1)),
    ("umull", "r0, r1, r2, r3", ("mul", 1)),
    ("sdiv", "r0, r1, r2", ("div", 1)),
])
def test_each_instruction_has_the_class_its_timing_needs(mnemonic, operands, want):
    assert cycles.instruction_class(mnemonic, operands) == want


def _log(program: list[tuple[int, str, str, str]], order: list[int]) -> str:
    """qemu's in_asm and exec lines for ``program`` (address, encoding, mnemonic, operands),
    translated once each, run in ``order``."""
    lines, seen = [], set()
    at = {pc: (enc, mn, ops) for pc, enc, mn, ops in program}
    for pc in order:
        if pc not in seen:
            enc, mn, ops = at[pc]
            lines += ["----------------", "IN: f", f"0x{pc:08x}:  {enc}  {mn:<8} {ops}", ""]
            seen.add(pc)
        lines.append(f"Trace 0: 0x7f65b40000c0 [00800480/{pc:08x}/00000000/00000201] f")
    return "\n".join(lines) + "\n"


PROGRAM = [
    (0x10000, "6808", "ldr", "r0, [r1]"),
    (0x10002, "684a", "ldr", "r2, [r1, #4]"),
    (0x10004, "ee30 0a20", "vadd.f32", "s0, s0, s1"),
    (0x10008, "e002", "b", "#0x10010"),
    (0x10010, "b108", "cbz", "r0, #0x10016"),
    (0x10012, "e8bd 8010", "pop.w", "{r4, pc}"),
]


def test_the_trace_tells_taken_branches_and_pipelined_loads():
    code, ran = cycles.parse_log(_log(PROGRAM, [0x10000, 0x10002, 0x10004, 0x10008, 0x10010, 0x10012]))
    assert code[0x10004] == (4, "vadd.f32", "s0, s0, s1") and code[0x10000][0] == 2
    assert ran == [0x10000, 0x10002, 0x10004, 0x10008, 0x10010, 0x10012]
    assert cycles.count(code, ran) == collections.Counter({
        ("memory", 1, False): 1, ("memory", 1, True): 1, ("fp", 1, False): 1,
        ("branch_taken", 1, False): 2, ("branch_not_taken", 1, False): 1, ("multi", 2, False): 1})


def test_the_cycle_model_adds_each_class_at_its_cost():
    code, ran = cycles.parse_log(_log(PROGRAM, [0x10000, 0x10002, 0x10004, 0x10008, 0x10010, 0x10012]))
    tally = cycles.count(code, ran)
    # Cortex-M4: load 2, the pipelined one 1, VADD 1, two taken branches 3 each, cbz falling
    # through 1, pop of two words 1 + 2.
    assert cycles.cycles(tally, cycles.M4F) == 2 + 1 + 1 + 3 + 3 + 1 + 3
    assert cycles.cycles(tally, cycles.M7) == 1 + 1 + 1 + 2 + 2 + 0.5 + 2
    with pytest.raises(ValueError, match="Cortex-M4F has no fp64 hardware, yet the trace ran 3"):
        cycles.cycles(collections.Counter({("fp64", 1, False): 3}), cycles.M4F)


CALL_GRAPH = """graph: { title: "api.c"
node: { title: "P_step" label: "P_step\\napi.c:216:5\\n600 bytes (static)" }
node: { title: "P_controller" label: "P_controller\\nP.h:28:5" shape : ellipse }
edge: { sourcename: "P_step" targetname: "P_controller" label: "api.c:235:42" }
edge: { sourcename: "P_step" targetname: "api.c:conclude" label: "api.c:239:10" }
node: { title: "api.c:conclude" label: "conclude\\napi.c:201:12\\n40 bytes (static)" }
edge: { sourcename: "api.c:conclude" targetname: "memcpy" }
}
graph: { title: "P.c"
node: { title: "P_controller" label: "P_controller\\nP.c:4971:5\\n16 bytes (static)" }
edge: { sourcename: "P_controller" targetname: "P.c:casadi_f0" label: "P.c:4972:10" }
node: { title: "P.c:casadi_f0" label: "casadi_f0\\nP.c:131:12\\n224 bytes (static)" }
edge: { sourcename: "P.c:casadi_f0" targetname: "sinf" }
}
"""


def test_the_stack_is_the_deepest_path_across_objects():
    assert cycles.stack_bytes([CALL_GRAPH], "P_step") == 600 + 16 + 224
    assert cycles.stack_bytes([CALL_GRAPH], "api.c:conclude") == 40
    looped = CALL_GRAPH + 'edge: { sourcename: "P.c:casadi_f0" targetname: "P_step" }\n'
    with pytest.raises(ValueError, match="recursive"):
        cycles.stack_bytes([looped], "P_step")


LOOP = r"""
#include <stdlib.h>
int main(int argc, char **argv) {
  volatile float x = 3.0f;
  float acc = 1.0f;
  long i, n = argc > 1 ? atol(argv[1]) : 0;
  for (i = 0; i < n; ++i) acc = acc / x + 1.0f;
  return acc > 0.0f ? 0 : 1;
}
"""


@need("qemu-arm", "qemu-user")
@need("arm-linux-gnueabihf-gcc", "gcc-arm-linux-gnueabihf")
def test_qemu_counts_the_work_of_ten_more_iterations(tmp_path):
    (tmp_path / "loop.c").write_text(LOOP)
    exe = tmp_path / "loop"
    subprocess.run(["arm-linux-gnueabihf-gcc", "-O1", "-mthumb", "-march=armv7-a", "-mfpu=vfpv4",
                    "-mfloat-abi=hard", "-static", str(tmp_path / "loop.c"), "-o", str(exe)], check=True)
    n10, n20 = cycles.run_counts(exe, "10"), cycles.run_counts(exe, "20")
    more, tally = cycles.difference(n20, n10)
    per_class = collections.Counter()
    for (cls, _, _), n in tally.items():
        per_class[cls] += n
    # Each iteration: one division, one load of the volatile, one loop branch taken back.
    assert per_class["fp_div"] == 10 and per_class["branch_taken"] == 10
    assert per_class["memory"] == 10 and more % 10 == 0 and 30 <= more <= 100
    with pytest.raises(ValueError, match="not deterministic"):
        cycles.difference(n10, n20)


@need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
@need("qemu-arm", "qemu-user")
@need("arm-linux-gnueabihf-gcc", "gcc-arm-linux-gnueabihf")
def test_the_paper_laws_divisions_on_the_cores_are_casadis(config, model, tmp_path):
    """The steady law runs as many divisions and square roots as CasADi's graph of it holds; float
    on the M4F is all single precision and double soft float, the M7 has double hardware."""
    rows = {}
    for core, precision in ((cycles.M4F, "float"), (cycles.M4F, "double"), (cycles.M7, "double")):
        v = cycles.Variant(core, precision, tmp_path / f"{core.name}_{precision}")
        rows[core.name, precision] = cycles.measure(v, PAPER, GENERATED, FW / "paper_fig4_scenario.h")
    law = controller(model, steady=True)
    ops = collections.Counter(law.instruction_id(k) for k in range(law.n_instructions()))
    roots_and_quotients = ops[ca.OP_DIV] + ops[ca.OP_SQRT]
    m4_float, m4_double, m7_double = rows["m4f", "float"], rows["m4f", "double"], rows["m7", "double"]
    assert m4_float["steady_mix"]["fp_div"] == roots_and_quotients
    assert m7_double["steady_mix"]["fp64_div"] == roots_and_quotients
    assert not [c for c in m4_float["steady_mix"] | m4_double["steady_mix"] if c.startswith("fp64")]
    assert "fp_div" not in m4_double["steady_mix"] and m4_double["instructions_steady"] > 5 * m4_float[
        "instructions_steady"]
    for r in rows.values():
        assert 0 < r["instructions_steady"] < r["instructions_full"]
        assert r["stack_bytes"] > 0 and r["text_bytes"] > 0

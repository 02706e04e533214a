"""A generated law on Cortex-M4F and Cortex-M7: code size, stack, instructions and a cycle estimate.

``python -m bench.cycles CONFIG`` (``make firmware-arm`` runs it on the UR5 task).

The objects are the firmware's: ``arm-none-eabi-gcc`` with the Makefile's strict flags and
``-O2``, in float and in double, for each core. Their size is that of a link that keeps
``P_step`` and what it calls (``--gc-sections``, newlib's libm and libgcc), and their stack
the deepest path below ``P_step`` in gcc's call graph (``-fcallgraph-info=su``).

The instructions are counted, not estimated: the same objects, linked with a small harness
(``bench/c/law_calls.c``) and newlib's libm and libgcc for that core, run under ``qemu-arm``
with one instruction per translation block and every block logged. Runs of 0, 1 and 2 calls
of ``P_step`` on the scenario's start differ by exactly what the first (full) law and a
steady law execute. The cycles are not counted: they come from each core's instruction
timings (:data:`CORES`, after the cores' technical reference manuals) applied to that
instruction stream, with code and data in zero-wait-state memory. They are an estimate to
hold against a control period, not a measurement; the report keeps the instruction mix so a
reader can apply their own timings.
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import dataclasses
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from runtime.build import strict_flags

ROOT = Path(__file__).resolve().parent.parent
STRICT = strict_flags()
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-objcopy", "arm-none-eabi-size", "arm-linux-gnueabihf-gcc", "qemu-arm")


@dataclasses.dataclass(frozen=True)
class Core:
    """A Cortex-M core: its gcc flags, a typical clock, and cycles per instruction class.

    ``cycles`` maps each class of :func:`instruction_class` to the cycles one instruction
    costs; ``memory_pipelined`` is what a load or store costs right after another one (the
    cores overlap neighbouring single loads and stores), and a multiple load or store costs
    ``multi_base + multi_per_word`` per word moved.
    """

    name: str
    title: str
    flags: tuple[str, ...]
    mhz: float
    cycles: dict[str, float]
    memory_pipelined: float
    multi_base: float
    multi_per_word: float


# Cortex-M4 TRM (DDI 0439B) table 3-1 and its FPU's table 7-1: one-cycle ALU and MAC, loads
# and stores 2 (1 when pipelined), a taken branch 1 + a refill of 1-3 (2 taken here),
# VMLA/VFMA 3, VDIV/VSQRT 14; SDIV 2-12 (12 here). No double-precision hardware: double
# arithmetic is libgcc's soft float, counted as the integer code it is.
M4F = Core(
    "m4f", "Cortex-M4F", ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"), 168.0,
    {"alu": 1, "mul": 1, "div": 12, "memory": 2, "branch_taken": 3, "branch_not_taken": 1,
     "fp": 1, "fp_mac": 3, "fp_div": 14, "fp64": float("nan"), "fp64_mac": float("nan"), "fp64_div": float("nan")},
    memory_pipelined=1, multi_base=1, multi_per_word=1)
# Cortex-M7: superscalar (two ALU instructions a cycle), one load or store a cycle on its
# 64-bit bus (two words a cycle for multiples), a predicted branch, a pipelined FPU of single
# and double precision, VDIV/VSQRT 14 cycles in float and 30 in double. Its manual gives no
# cycle table, so this one is coarser than the M4's.
M7 = Core(
    "m7", "Cortex-M7", ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"), 480.0,
    {"alu": 0.5, "mul": 0.5, "div": 10, "memory": 1, "branch_taken": 2, "branch_not_taken": 0.5,
     "fp": 1, "fp_mac": 1, "fp_div": 14, "fp64": 1, "fp64_mac": 2, "fp64_div": 30},
    memory_pipelined=1, multi_base=1, multi_per_word=0.5)
CORES = (M4F, M7)
PRECISIONS = ("float", "double")

_CONDITIONS = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al")
_BRANCHES = {"b", "bl", "blx", "bx", "cbz", "cbnz", "tbb", "tbh"}
_MULTI = re.compile(r"^v?(ldm|stm|push|pop)")
_MEMORY = re.compile(r"^v?(ldr|str|lda|stl|ldrex|strex)")
_FP_MAC = re.compile(r"^v(n?ml[as]|fn?m[as])$")


def _base(mnemonic: str) -> tuple[str, str]:
    """A mnemonic without its width or type suffix, and the type suffix (``vadd.f32`` -> vadd, f32)."""
    base, _, rest = mnemonic.lower().partition(".")
    return base, rest.rpartition(".")[2] if rest else ""


def _branch(base: str) -> bool:
    if base in _BRANCHES:
        return True
    return any(base == stem + c for stem in ("b", "bl", "blx", "bx") for c in _CONDITIONS)


def instruction_class(mnemonic: str, operands: str) -> tuple[str, int]:
    """The timing class of one instruction, and the 32-bit words it loads or stores (else 1).

    A ``pop`` or ``ldm`` that loads ``pc`` is a branch as well; :func:`count` judges that,
    since it sees where the next instruction is.
    """
    base, kind = _base(mnemonic)
    if _MULTI.match(base):
        words = 0
        for item in re.findall(r"[a-z]+\d*(?:-[a-z]+\d*)?", operands.partition("{")[2].partition("}")[0]):
            lo, _, hi = item.partition("-")
            span = int(hi[1:]) - int(lo[1:]) + 1 if hi else 1
            words += span * (2 if lo.startswith("d") else 1)
        return "multi", max(words, 1)
    if _MEMORY.match(base):
        return "memory", (2 if base in ("ldrd", "strd") or re.search(r"\bd\d+\b", operands) else 1)
    if base.startswith("v"):
        wide = "64" if kind == "f64" else ""
        if base in ("vdiv", "vsqrt"):
            return f"fp{wide}_div", 1
        if _FP_MAC.match(base):
            return f"fp{wide}_mac", 1
        return f"fp{wide}", 1
    if _branch(base):
        return "branch", 1
    if base in ("sdiv", "udiv"):
        return "div", 1
    if base.startswith(("mul", "mla", "mls", "smul", "umul", "smla", "umla", "smmul", "smmla")):
        return "mul", 1
    return "alu", 1


_IN_ASM = re.compile(r"^0x([0-9a-f]+):\s+((?:[0-9a-f]{4,8} )+)\s*(\S+)\s*(.*)$")
_TRACE = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")


def parse_log(text: str) -> tuple[dict[int, tuple[int, str, str]], list[int]]:
    """qemu's ``-d in_asm,exec,nochain -singlestep`` log: each address's (bytes, mnemonic,
    operands), and the addresses in the order they ran."""
    code: dict[int, tuple[int, str, str]] = {}
    ran: list[int] = []
    for line in text.splitlines():
        if (m := _TRACE.match(line)) is not None:
            ran.append(int(m.group(1), 16))
        elif (m := _IN_ASM.match(line)) is not None:
            code[int(m.group(1), 16)] = (len(m.group(2).replace(" ", "")) // 2, m.group(3), m.group(4).strip())
    return code, ran


def count(code: dict[int, tuple[int, str, str]], ran: list[int]) -> collections.Counter:
    """Executed instructions per (class, words, pipelined) from a parsed log.

    A branch is taken when the next instruction is not the one after it (a ``pop`` or ``ldm``
    of ``pc`` is tallied as a multiple load and as a taken branch); a load or store is
    pipelined when the instruction before it was a single load or store too.
    """
    tally: collections.Counter = collections.Counter()
    after_memory = False
    for i, pc in enumerate(ran):
        size, mnemonic, operands = code[pc]
        cls, words = instruction_class(mnemonic, operands)
        taken = i + 1 < len(ran) and ran[i + 1] != pc + size
        if cls == "multi" and re.search(r"\bpc\b", operands):
            tally[("multi", words, False)] += 1
            tally[("branch_taken", 1, False)] += 1
        elif cls == "branch":
            tally[("branch_taken" if taken else "branch_not_taken", 1, False)] += 1
        else:
            tally[(cls, words, cls == "memory" and after_memory)] += 1
        after_memory = cls == "memory" and words == 1
    return tally


def cycles(tally: collections.Counter, core: Core) -> float:
    """The estimated cycles of a tally on ``core``."""
    total = 0.0
    for (cls, words, pipelined), n in tally.items():
        if cls == "multi":
            total += n * (core.multi_base + core.multi_per_word * words)
        elif cls == "memory":
            first = core.memory_pipelined if pipelined else core.cycles["memory"]
            total += n * (first + core.multi_per_word * (words - 1))
        elif math.isnan(core.cycles[cls]):
            raise ValueError(f"{core.title} has no {cls} hardware, yet the trace ran {n} such instructions")
        else:
            total += n * core.cycles[cls]
    return total


@dataclasses.dataclass(frozen=True)
class Variant:
    """One core and one precision, built into ``where``."""

    core: Core
    precision: str
    where: Path

    @property
    def defines(self) -> list[str]:
        return ["-DFJR_FLOAT"] if self.precision == "float" else []


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"{Path(cmd[0]).name} failed ({proc.returncode}): {(proc.stderr or proc.stdout).strip()}")
    return proc


def _compile(v: Variant, name: str, gen: Path) -> list[Path]:
    """The firmware's objects of the generated C, with gcc's call graph beside them."""
    v.where.mkdir(parents=True, exist_ok=True)
    objects = []
    for src in (gen / f"{name}.c", gen / f"{name}_api.c"):
        obj = v.where / f"{src.stem}.o"
        _run(["arm-none-eabi-gcc", *v.core.flags, *STRICT, "-O2", "-ffunction-sections", "-fdata-sections",
              "-fcallgraph-info=su", *v.defines, f"-I{gen}", "-c", str(src), "-o", str(obj)], cwd=v.where)
        objects.append(obj)
    return objects


def _text_bytes(v: Variant, name: str, objects: list[Path]) -> int:
    """The code a firmware links for ``P_step``: the law, its libm and libgcc, nothing unused."""
    elf = v.where / "step.elf"
    _run(["arm-none-eabi-gcc", *v.core.flags, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs",
          "-Wl,--gc-sections", f"-Wl,--entry={name}_step", *map(str, objects), "-lm", "-o", str(elf)])
    berkeley = _run(["arm-none-eabi-size", str(elf)]).stdout.splitlines()[1].split()
    return int(berkeley[0])


_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?(?:\\n(\d+) bytes[^"]*)?"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def stack_bytes(callgraphs: list[str], entry: str) -> int:
    """The deepest stack below ``entry`` in gcc's ``-fcallgraph-info=su`` graphs (functions
    without a frame in them, libm's and memcpy, count as none)."""
    frame: dict[str, int] = {}
    calls: dict[str, set[str]] = collections.defaultdict(set)
    for text in callgraphs:
        for title, size in _NODE.findall(text):
            if size:
                frame[title] = int(size)
        for src, dst in _EDGE.findall(text):
            calls[src].add(dst)

    def deepest(fn: str, seen: frozenset) -> int:
        if fn in seen:
            raise ValueError(f"{fn} is recursive: its stack has no bound")
        return frame.get(fn, 0) + max((deepest(g, seen | {fn}) for g in calls[fn]), default=0)

    return deepest(entry, frozenset())


def _start_time_at(name: str, gen: Path) -> int:
    """Where ``start_time`` sits in ``p_ctrl``, from the manifest's layout."""
    layout = json.loads((gen / f"{name}.json").read_text())["layouts"]["control"]
    return next(entry["offset"] for entry in layout if entry["name"] == "start_time")


def _counting_binary(v: Variant, name: str, objects: list[Path], scenario: Path, gen: Path) -> Path:
    """The objects, newlib's libm and libgcc for the core and the harness, as a static ARM Linux
    program: qemu-arm runs Thumb-2 M-profile code, once the objects drop their M-profile tags
    (which the A-profile linker refuses to merge)."""
    libs = [_run(["arm-none-eabi-gcc", *v.core.flags, ask]).stdout.strip()
            for ask in ("-print-file-name=libm.a", "-print-libgcc-file-name")]
    untagged = []
    for src in [*map(str, objects), *libs]:
        untagged.append(v.where / f"untagged_{Path(src).name}")
        _run(["arm-none-eabi-objcopy", "--remove-section", ".ARM.attributes", src, str(untagged[-1])])
    exe = v.where / "law_calls"
    _run(["arm-linux-gnueabihf-gcc", *STRICT, "-O2", "-mthumb", "-march=armv7-a", "-mfpu=vfpv4", "-mfloat-abi=hard",
          *v.defines, f'-DSCENARIO="{scenario.name}"', f"-DSTART_TIME_AT={_start_time_at(name, gen)}",
          f"-I{scenario.parent}", f"-I{gen}", f"-I{ROOT / 'examples' / 'firmware'}", "-static",
          str(ROOT / "bench" / "c" / "law_calls.c"), *map(str, untagged), "-o", str(exe)])
    return exe


def run_counts(exe: Path, *args: str) -> tuple[int, collections.Counter]:
    """Instructions and tally of one run of ``exe ARGS...`` under qemu-arm."""
    with tempfile.NamedTemporaryFile(suffix=".log", dir=exe.parent) as log:
        _run(["qemu-arm", "-cpu", "max", "-singlestep", "-d", "in_asm,exec,nochain", "-D", log.name, str(exe), *args])
        code, ran = parse_log(Path(log.name).read_text())
    return len(ran), count(code, ran)


def difference(more: tuple[int, collections.Counter], fewer: tuple[int, collections.Counter]):
    """What one run executed beyond another: instructions and tally."""
    tally = collections.Counter({k: more[1][k] - fewer[1].get(k, 0) for k in more[1].keys() | fewer[1].keys()})
    if more[0] < fewer[0] or min(tally.values(), default=0) < 0:
        raise ValueError("the longer run executed fewer instructions of some kind: the law is not deterministic")
    return more[0] - fewer[0], +tally


def measure(v: Variant, name: str, gen: Path, scenario: Path) -> dict:
    """Size, stack, instructions and estimated cycles of one variant."""
    objects = _compile(v, name, gen)
    exe = _counting_binary(v, name, objects, scenario, gen)
    full = difference(run_counts(exe, "1"), run_counts(exe, "0"))
    steady = difference(run_counts(exe, "2", "steady"), run_counts(exe, "1", "steady"))
    graphs = [p.read_text() for p in sorted(v.where.glob("*.ci"))]
    mix = collections.Counter()
    for (cls, _, _), n in steady[1].items():
        mix[cls] += n
    return {"core": v.core.title, "precision": v.precision, "mhz": v.core.mhz,
            "text_bytes": _text_bytes(v, name, objects), "stack_bytes": stack_bytes(graphs, f"{name}_step"),
            "instructions_full": full[0], "instructions_steady": steady[0],
            "cycles_full": cycles(full[1], v.core), "cycles_steady": cycles(steady[1], v.core),
            "steady_mix": dict(sorted(mix.items()))}


def table(rows: list[dict], period_us: float) -> str:
    """The report as text: per core and precision, the steady law's time at the core's typical
    clock against a control period."""
    lines = [f"{'core':<11} {'precision':<9} {'text B':>8} {'stack B':>8} {'instr. full':>11} {'steady':>7} "
             f"{'cycles':>8} {'MHz':>4} {'us':>7} {'of ' + format(period_us, 'g') + ' us':>9}"]
    for r in rows:
        us = r["cycles_steady"] / r["mhz"]
        lines.append(f"{r['core']:<11} {r['precision']:<9} {r['text_bytes']:>8,} {r['stack_bytes']:>8,} "
                     f"{r['instructions_full']:>11,} {r['instructions_steady']:>7,} {r['cycles_steady']:>8,.0f} "
                     f"{r['mhz']:>4.0f} {us:>7.1f} {us / period_us:>9.0%}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.cycles", description=__doc__.splitlines()[0])
    ap.add_argument("config", help="a scenario TOML whose P_step is measured")
    ap.add_argument("--out", default=str(ROOT / "build" / "arm" / "cycles"), help="build and report directory")
    ap.add_argument("--period-us", type=float, default=100.0, help="the control period to compare with (default 100)")
    args = ap.parse_args(argv)
    if not (math.isfinite(args.period_us) and args.period_us > 0):
        print(f"--period-us {args.period_us}: must be a positive number of microseconds", file=sys.stderr)
        return 2
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        print(f"bench.cycles needs {', '.join(missing)} (Debian: gcc-arm-none-eabi libnewlib-arm-none-eabi "
              "gcc-arm-linux-gnueabihf libc6-dev-armhf-cross qemu-user)", file=sys.stderr)
        return 2
    from runtime.design import load_designed
    from runtime.library import load

    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    scenario = out / "scenario.h"
    export = subprocess.run([sys.executable, "-m", "runtime", "export-scenario", args.config, "--out", str(scenario)],
                            cwd=ROOT)
    if export.returncode != 0:
        return export.returncode
    config = load_designed(Path(args.config))
    lib = load(config.structure)
    variants = [Variant(core, precision, out / f"{core.name}_{precision}")
                for core in CORES for precision in PRECISIONS]
    print(f"building {lib.name} for {len(variants)} core and precision pairs, then counting under qemu-arm ...",
          file=sys.stderr, flush=True)
    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            rows = list(pool.map(lambda v: measure(v, lib.name, lib.generated, scenario), variants))
    except (RuntimeError, ValueError) as exc:
        print(f"bench.cycles: {exc}", file=sys.stderr)
        return 1
    text = (f"# {lib.name}: P_step on {Path(args.config).name}'s start, -O2. Instructions counted under qemu-arm;\n"
            "# cycles (of the steady law) estimated from them, code and data in zero-wait-state memory\n"
            + table(rows, args.period_us))
    (out / "report.json").write_text(json.dumps({"library": lib.name, "period_us": args.period_us, "rows": rows},
                                                indent=1) + "\n")
    (out / "report.txt").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

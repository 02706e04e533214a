"""Compile generated C into a shared library from Python, with the Makefile's own flags.

An installed copy has no Makefile: this builds the wheel's committed C, or C
generated on demand, into the user cache (:mod:`runtime.paths`). The flags come
from ``codegen/templates/cflags.txt``, which the Makefile reads too. Several
Dask workers may build one library at once: each compiles in a private
directory and renames the result into place.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from importlib.resources import files
from pathlib import Path

# The two builds of every library: casadi_real as double (the default) or float (-DFJR_FLOAT).
SUFFIX = {"double": "", "float": "_float"}
OPTIMISE = "-O3"  # the Makefile's default CFLAGS
# Position-independent code whose calls between its own functions bind inside the library (no
# interposition through the PLT): 9 % of the closed loop's time. The Makefile's PIC and SHARED.
PIC = ["-fPIC", "-fno-semantic-interposition"]
SHARED = ["-shared", "-Wl,-Bsymbolic"]


class BuildError(RuntimeError):
    """The C compiler is missing or refused the generated code."""


def strict_flags() -> list[str]:
    """The firmware gate's warning flags, as ``make build`` uses them."""
    return files("codegen").joinpath("templates", "cflags.txt").read_text().split()


def source_digest(name: str, generated: Path) -> str:
    """Digest of a structure's C sources, stamped into its library (the Makefile's ``digest``)."""
    parts = [f"{name}.c", f"{name}_api.c", f"{name}.h", f"{name}_api.h", "fjr_real.h"]
    return hashlib.sha256(b"".join((generated / f).read_bytes() for f in parts)).hexdigest()[:16]


def compile_shared(sources: list[Path], so_path: Path, flags: list[str]) -> Path:
    """``cc flags PIC SHARED sources -o so_path -lm``, atomically; ``CC`` picks the compiler."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"no C compiler {cc!r} on PATH: install gcc (or set CC) to build {so_path.name}")
    so_path.parent.mkdir(parents=True, exist_ok=True)
    private = Path(tempfile.mkdtemp(dir=so_path.parent))
    try:
        proc = subprocess.run([cc, *flags, *PIC, *SHARED, *map(str, sources), "-o", str(private / so_path.name),
                               "-lm"], capture_output=True, text=True)
        if proc.returncode:
            last = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
            raise BuildError(f"compiling {so_path.name} failed: {last}")
        digest = file_digest(private / so_path.name)
        os.replace(private / so_path.name, so_path)
        # The digest last: a library without one (killed between the two) is rebuilt, never trusted.
        (private / "digest").write_text(digest)
        os.replace(private / "digest", digest_path(so_path))
    finally:
        shutil.rmtree(private, ignore_errors=True)
    return so_path


def digest_path(so_path: Path) -> Path:
    """Where the SHA-256 of a library built by :func:`compile_shared` is kept."""
    return so_path.with_name(so_path.name + ".sha256")


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def intact(so_path: Path) -> bool:
    """The library is the file its build wrote: loading a truncated one would kill the process
    with SIGBUS (the loader maps pages the file no longer has), a zero-filled one is no ELF."""
    try:
        return digest_path(so_path).read_text().strip() == file_digest(so_path)
    except OSError:
        return False


def build_library(name: str, generated: Path, out: Path, precision: str = "double") -> Path:
    """``out/lib<name>[_float].so`` from ``generated/<name>{,_api}.c``, as ``make build`` makes it."""
    flags = [*strict_flags(), OPTIMISE, f"-I{generated}", f'-DFJR_SOURCE_DIGEST="{source_digest(name, generated)}"']
    if precision == "float":
        flags.append("-DFJR_FLOAT")
    return compile_shared([generated / f"{name}.c", generated / f"{name}_api.c"],
                          out / f"lib{name}{SUFFIX[precision]}.so", flags)


if __name__ == "__main__":
    # `python3 runtime/build.py digest NAME DIR`: the Makefile's stamp, from the one definition above.
    if sys.argv[1:2] != ["digest"] or len(sys.argv) != 4:
        sys.exit("usage: python3 runtime/build.py digest NAME GENERATED_DIR")
    print(source_digest(sys.argv[2], Path(sys.argv[3])))

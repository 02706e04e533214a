"""The structure of a generated library: what changes the C code, and its hash.

Numbers never belong here: they are runtime parameters. Only the robot, the
joint split and the force controller's order decide the generated code.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca

PREFIX = "fjr"
_CODEGEN_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Structure:
    """What a generated library is specialised to.

    Parameters
    ----------
    robot : str
        Name of a robot in :data:`codegen.robots.ROBOTS`.
    sigma : tuple of int
        Force-controlled joints, 0-based, sorted, ``m`` of them.
    n_xc : int
        Order of the discrete force controller (2 per sigma joint for a PID).
    """

    robot: str
    sigma: tuple[int, ...]
    n_xc: int

    @property
    def name(self) -> str:
        """C symbol prefix, e.g. ``fjr_paper_two_link_s2`` (sigma 1-based)."""
        return f"{PREFIX}_{self.robot}_s{''.join(str(j + 1) for j in self.sigma)}_c{self.n_xc}"


# Generator sources that cannot change the emitted C (config parsing, the CLI).
_NOT_EMITTING = {"config.py", "__main__.py"}


def _codegen_digest() -> str:
    """Digest of the generator's own sources: a change to them is a change to the C."""
    h = hashlib.sha256()
    for path in sorted(_CODEGEN_DIR.rglob("*")):
        if (path.is_file() and path.suffix in (".py", ".c", ".h") and "__pycache__" not in path.parts
                and path.relative_to(_CODEGEN_DIR).as_posix() not in _NOT_EMITTING):
            h.update(path.relative_to(_CODEGEN_DIR).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def model_hash(structure: Structure) -> str:
    """Hash stamped into the generated C and checked by the runtime before loading."""
    payload = {"structure": asdict(structure), "casadi": ca.__version__, "codegen": _codegen_digest()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]

"""The structure of a generated library: what changes the C code, and its hash.

Numbers never belong here: they are runtime parameters. Only the robot, the
joint split and the force controller's order decide the generated code.
"""

from __future__ import annotations

import ast
import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

from codegen.contact import Contact
from codegen.robots import FAMILIES
from codegen.robots.urdf import Arm

PREFIX = "fjr"
_CODEGEN_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Structure:
    """What a generated library is specialised to.

    Parameters
    ----------
    robot : str
        A family of :data:`codegen.robots.FAMILIES`.
    sigma : tuple of int
        Force-controlled joints, 0-based, sorted, ``m`` of them.
    n_xc : int
        Order of the discrete force controller (2 per sigma joint for a PID).
    n_links, surfaces : int, tuple of str
        For a shaped family (planar chains): the number of links and the contact
        surfaces, in order; 0 and () otherwise. A URDF arm has surfaces too.
    arm : Arm, optional
        For ``robot = "urdf"``: the URDF, the joints used and the tool frame.
    contact : Contact, optional
        The true plant's contact, per constraint row (compliant, friction);
        None is the paper's rigid, frictionless constraint.
    compensation : tuple of bool
        Per constraint row, whether the law compensates the model's friction there
        (:func:`codegen.control.friction_torque`); () is the paper's law.
    approach : bool
        The task starts in free space: a free-space law until the contact detector
        fires, then the constrained law (:func:`codegen.control.control_law`).
    model_arm : Arm, optional
        For a URDF arm whose model overrides link inertials: the law's arm, ``arm`` with
        those inertials in its URDF (the same joints, tool and kinematics); None is ``arm``.
    """

    robot: str
    sigma: tuple[int, ...]
    n_xc: int
    n_links: int = 0
    surfaces: tuple[str, ...] = ()
    arm: Arm | None = None
    contact: Contact | None = None
    compensation: tuple[bool, ...] = ()
    approach: bool = False
    model_arm: Arm | None = None

    @property
    def name(self) -> str:
        """C symbol prefix, e.g. ``fjr_paper_two_link_s2_c2``, ``fjr_planar3_line_s3_c2`` (sigma 1-based),
        ``fjr_paper_two_link_s2_c2_kcf`` for a compliant, rubbing wall (:attr:`Contact.label`), and
        ``_fc`` after it for a law that compensates friction, ``_ap`` for one that approaches from free space."""
        robot = FAMILIES[self.robot].label(self.n_links, self.surfaces, self.arm)
        contact = f"_k{self.contact.label}" if self.contact is not None else ""
        compensation = "_fc" if any(self.compensation) else ""
        approach = "_ap" if self.approach else ""
        # A model's own inertials: the law's URDF digest, so that two models of one arm build apart.
        model = f"_m{hashlib.sha256(self.model_arm.urdf.encode()).hexdigest()[:6]}" if self.model_arm else ""
        return (f"{PREFIX}_{robot}_s{''.join(str(j + 1) for j in self.sigma)}_c{self.n_xc}"
                f"{contact}{compensation}{approach}{model}")


def _module_file(root: Path, module: str) -> Path | None:
    """The source of ``codegen.x.y`` under ``root`` (a module or a package's ``__init__``), None if not ours."""
    parts = module.split(".")
    if parts[0] != "codegen":
        return None
    base = root.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(root: Path, path: Path) -> set[str]:
    """The ``codegen`` modules a source file imports (``from codegen import x`` counts x if a module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return {m for m in found if _module_file(root, m) is not None}


@lru_cache(maxsize=None)
def _emitting_sources(root: Path) -> tuple[Path, ...]:
    # Parsing the import graph costs 20 ms, and every library load hashes: walk it once per
    # process. The files' bytes are still read at each hash, so an edit changes it at once.
    seen, todo = set(), ["codegen.emit"]
    while todo:
        path = _module_file(root, todo.pop())
        if path not in seen:
            seen.add(path)
            todo.extend(_imports(root, path))
    templates = [p for p in (root / "templates").iterdir() if p.suffix in (".c", ".h")]
    return tuple(sorted(seen | set(templates)))


def emitting_sources() -> list[Path]:
    """Every generator source the emitted C can depend on: what :mod:`codegen.emit` imports,
    transitively, and the C templates. Parsing, selection and the CLI are left out by
    construction, so a change to them does not churn the generated files."""
    return list(_emitting_sources(_CODEGEN_DIR))


def _codegen_digest() -> str:
    """Digest of the emitting sources: a change to them is a change to the C."""
    h = hashlib.sha256()
    for path in emitting_sources():
        h.update(path.relative_to(_CODEGEN_DIR).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def model_hash(structure: Structure) -> str:
    """Hash stamped into the generated C and checked by the runtime before loading."""
    fields = asdict(structure)
    if fields["arm"] is None:  # the hashes of the other families are as they were before URDF arms
        del fields["arm"]
    if fields["contact"] is None:  # a rigid, frictionless plant's hash is as it was before contact models
        del fields["contact"]
    if not any(fields["compensation"]):  # and the paper's law's as it was before friction compensation
        del fields["compensation"]
    if not fields["approach"]:  # and before the approach from free space
        del fields["approach"]
    if fields["model_arm"] is None:  # and before a model's own link inertials
        del fields["model_arm"]
    if not FAMILIES[structure.robot].shaped:
        # A fixed robot's hash is as it was before shaped families existed.
        del fields["n_links"], fields["surfaces"]
    payload = {"structure": fields, "casadi": ca.__version__, "codegen": _codegen_digest()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]

"""The robot families the pipeline can build, by the name a config's ``robot`` gives.

A family is one fixed robot (``paper_two_link``), a shape built from a number
of links and a list of contact surfaces (``planar``), or an arm read from a
URDF with its surfaces (``urdf``). The family, not a string test, says how a
structure is named, hashed, built and read from ``[plant]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from codegen.robot import Robot
from codegen.robots import paper_two_link
from codegen.robots.planar import planar_chain
from codegen.robots.urdf import Arm


@dataclass(frozen=True)
class Family:
    """One kind of robot.

    Parameters
    ----------
    name : str
        The config's ``robot`` value, and the start of its structures' names.
    build : callable ``(n_links, surfaces, arm=None) -> Robot``
        The robot of one structure (a fixed robot ignores the arguments; only a URDF arm has an ``arm``).
    shaped : bool
        Built from ``n_links`` or an ``arm``, and ``surfaces``: they then name
        the structure and enter its model hash, and ``[plant]`` lists them.
    """

    name: str
    build: Callable[[int, tuple[str, ...], Arm | None], Robot]
    shaped: bool

    def label(self, n_links: int, surfaces: tuple[str, ...], arm: Arm | None = None) -> str:
        """The robot's part of a structure's name: ``paper_two_link``, ``planar3_line``, ``urdf_ur5_plane``."""
        if not self.shaped:
            return self.name
        size = f"_{arm.name}" if arm is not None else str(n_links)
        return f"{self.name}{size}_{'_'.join(surfaces)}"


def _fixed(robot: Robot) -> Family:
    return Family(robot.name, lambda n_links, surfaces, arm=None: robot, shaped=False)


def _urdf(n_links: int, surfaces: tuple[str, ...], arm: Arm | None = None) -> Robot:
    if arm is None:
        raise ValueError("robot urdf needs its arm (the URDF, joints and tool)")
    return arm.robot(surfaces)


FAMILIES: dict[str, Family] = {f.name: f for f in (
    _fixed(paper_two_link.ROBOT),
    Family("planar", lambda n_links, surfaces, arm=None: planar_chain(n_links, surfaces), shaped=True),
    Family("urdf", _urdf, shaped=True),
)}

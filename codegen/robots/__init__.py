"""The robot families the pipeline can build, by the name a config's ``robot`` gives.

A family is either one fixed robot (``paper_two_link``) or a shape built from
a number of links and a list of contact surfaces (``planar``). The family, not
a string test, says how a structure is named, hashed, built and read from
``[plant]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from codegen.robot import Robot
from codegen.robots import paper_two_link
from codegen.robots.planar import planar_chain


@dataclass(frozen=True)
class Family:
    """One kind of robot.

    Parameters
    ----------
    name : str
        The config's ``robot`` value, and the start of its structures' names.
    build : callable ``(n_links, surfaces) -> Robot``
        The robot of one structure (a fixed robot ignores both arguments).
    shaped : bool
        Built from ``n_links`` and ``surfaces``: they then name the structure
        and enter its model hash, and ``[plant]`` lists the links and surfaces.
    """

    name: str
    build: Callable[[int, tuple[str, ...]], Robot]
    shaped: bool

    def label(self, n_links: int, surfaces: tuple[str, ...]) -> str:
        """The robot's part of a structure's name: ``paper_two_link``, ``planar3_line``."""
        return f"{self.name}{n_links}_{'_'.join(surfaces)}" if self.shaped else self.name


def _fixed(robot: Robot) -> Family:
    return Family(robot.name, lambda n_links, surfaces: robot, shaped=False)


FAMILIES: dict[str, Family] = {f.name: f for f in (
    _fixed(paper_two_link.ROBOT),
    Family("planar", planar_chain, shaped=True),
)}

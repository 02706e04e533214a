"""Robots the pipeline can build: fixed ones by name, and planar chains by structure."""

from codegen.robot import Robot
from codegen.robots import paper_two_link
from codegen.robots.planar import planar_chain

ROBOTS: dict[str, Robot] = {r.name: r for r in (paper_two_link.ROBOT,)}


def robot_for(robot: str, n_links: int = 0, surfaces: tuple[str, ...] = ()) -> Robot:
    """The robot a structure names: a planar chain, or one of :data:`ROBOTS`."""
    if robot == "planar":
        return planar_chain(n_links, tuple(surfaces))
    return ROBOTS[robot]

"""Robots the pipeline can build, by the name a config uses."""

from codegen.robot import Robot
from codegen.robots import paper_two_link

ROBOTS: dict[str, Robot] = {r.name: r for r in (paper_two_link.ROBOT,)}

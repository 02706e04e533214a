"""``pose``: joint angles that put the tool on its surface, away from limits and singularities.

A new arm's table task needs a configuration to start from: the TCP on the
surface, the tool's z axis along the surface's normal (the way it pushes),
every joint inside its URDF limits, and J_sigma and D far from singular
(Assumptions 2 and 3). Finding one by hand took a Pinocchio script. Here it is
a small nonlinear program on the CasADi VM, solved by IPOPT (CasADi's own),
from the config's current pose and from a few spread starts:

- equalities: every touching row's phi(q) = 0, and the tool's x and y axes
  normal to the surface's normal (the ``normal`` surface's rows), unless the
  config constrains the orientation itself;
- inequalities: the tool's z axis along the normal, not against it; q inside
  each joint's limits, less a margin;
- cost: -log of the guards' two scale-free ratios (:func:`codegen.dynamics.guard_values`,
  the sigma of the config, or each candidate for ``sigma = "auto"``), plus the
  squared distance of each joint from the middle of its range over the range,
  plus the distance to the user's hint.

The posed config is the config's own TOML with the drivers' ``offset`` and
``[initial] q_sigma_guess`` replaced (tomlkit keeps its comments).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.config import Config, touching_rows
from codegen.dynamics import D_and_g, Split, constraint_jacobian, guard_values
from codegen.layout import GUARDS
from codegen.robots import FAMILIES
from codegen.robots.urdf import SURFACES
from runtime.errors import InputError

STARTS = 8             # spread starts besides the config's own pose and the hint
LIMIT_MARGIN = 0.05    # rad kept from each limit, or 5 % of a narrower range
FREE_RANGE = np.pi     # the range assumed for a joint without limits, either side of its start
HINT_WEIGHT = 1.0      # on |q - hint|^2 (rad^2), against the singularity terms' -log of a ratio
LIMIT_WEIGHT = 1.0     # on the sum of ((q - middle) / half range)^2


@dataclass(frozen=True)
class Pose:
    """A solved pose: q of all n joints, the sigma it was judged for (0-based), the guards'
    ratios there, and each joint's margin to its nearer limit (inf without limits)."""

    q: np.ndarray
    sigma: tuple[int, ...]
    J_sigma_ratio: float
    D_ratio: float
    margins: np.ndarray


def _ranges(config: Config, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = config.robot.n
    lower, upper = start - FREE_RANGE, start + FREE_RANGE
    for j, lim in enumerate(config.joint_limits[:n]):
        if lim.lower is not None and lim.upper is not None:
            lower[j], upper[j] = lim.lower, lim.upper
    return lower, upper


def _problem(config: Config, sigma: tuple[int, ...], hint: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """The NLP of the module docstring for one sigma, as a CasADi nlpsol with its bounds."""
    robot = config.robot
    n, m = robot.n, robot.m
    p = np.array(config.plant)
    q = ca.SX.sym("q", n)
    J = constraint_jacobian(robot, q, p)
    sp = Split.from_sigma(n, sigma)
    D, _ = D_and_g(robot, sp, q, ca.DM.zeros(n), ca.DM.zeros(m), p)
    phi = robot.constraint(q, p)
    values = dict(zip(GUARDS, ca.vertsplit(guard_values(J, sp, D, phi))))
    ratios = ca.vertcat(values["J_sigma_ratio_min"], values["D_ratio_min"])
    half, middle = (upper - lower) / 2, (upper + lower) / 2
    cost = (-ca.sum1(ca.log(ratios)) + LIMIT_WEIGHT * ca.sumsqr((q - middle) / half)
            + HINT_WEIGHT * ca.sumsqr(q - hint))
    touching = touching_rows(FAMILIES["urdf"], config.surfaces, m)
    oriented = not all(touching)  # a `normal` surface holds the tool's axis itself
    rows = [phi[i] for i in range(m) if touching[i]]
    R = robot.tool_pose(q)[:3, :3]
    normals = robot.surface_normals(q, p)
    first = touching.index(True)
    nrm = normals[:, first] / ca.norm_2(normals[:, first])
    eq = ca.vertcat(*rows)
    if not oriented:
        eq = ca.vertcat(eq, ca.dot(R[:, 0], nrm), ca.dot(R[:, 1], nrm))
    g = ca.vertcat(eq, ca.dot(R[:, 2], nrm))
    margin = np.minimum(LIMIT_MARGIN, 0.05 * (upper - lower))
    solver = ca.nlpsol("pose", "ipopt", {"x": q, "f": cost, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.max_iter": 300, "ipopt.tol": 1e-10})
    bounds = dict(lbx=lower + margin, ubx=upper - margin,
                  lbg=np.concatenate([np.zeros(eq.numel()), [0.5]]), ubg=np.concatenate([np.zeros(eq.numel()), [1.5]]))
    check = ca.Function("check", [q], [eq, ratios])
    return solver, bounds, check


def solve(config: Config, hint: np.ndarray | None = None, seed: int = 0) -> Pose:
    """The best pose (:class:`Pose`) over the sigmas to judge and the starts.

    Raises
    ------
    runtime.errors.InputError
        If the config is no URDF arm on a touching surface, the hint has the wrong length,
        or no start converges to a pose on the surface.
    """
    robot = config.robot
    n, m = robot.n, robot.m
    if config.arm is None:
        raise InputError(f"{config.path.name}: pose solves for a URDF arm (robot = \"urdf\"); this is "
                         f"{robot.name!r}")
    if not any(SURFACES[s].touches for s in config.surfaces):
        raise InputError(f"{config.path.name}: [plant] surfaces has no surface the tool touches: nothing to pose on")
    start = _current(config)
    if hint is not None and len(hint) != n:
        raise InputError(f"--near must give {n} joint angles (rad), got {len(hint)}")
    hint = start if hint is None else np.asarray(hint, dtype=float)
    lower, upper = _ranges(config, hint.copy())
    rng = np.random.default_rng(seed)
    starts = [hint, start] + [rng.uniform(lower, upper) for _ in range(STARTS)]
    sigmas = [config.sigma] if config.sigma is not None else list(combinations(range(n), m))
    best, best_cost = None, np.inf
    for sigma in sigmas:
        solver, bounds, check = _problem(config, sigma, hint, lower, upper)
        for x0 in starts:
            sol = solver(x0=np.clip(x0, bounds["lbx"], bounds["ubx"]), **bounds)
            q = np.array(sol["x"]).ravel()
            residual, ratios = (np.array(v).ravel() for v in check(q))
            if not (np.all(np.isfinite(ratios)) and np.max(np.abs(residual), initial=0.0) < 1e-9):
                continue
            cost = float(sol["f"])
            if cost < best_cost:
                best, best_cost = Pose(q=q, sigma=tuple(sigma), J_sigma_ratio=float(ratios[0]),
                                       D_ratio=float(ratios[1]), margins=np.minimum(q - lower, upper - q)), cost
    if best is None:
        raise InputError(f"{config.path.name}: no pose puts the TCP on the surface with the tool along its normal "
                         f"inside the joint limits, from {len(starts)} starts: check the surface's position and "
                         "the tool frame")
    free = [j for j, lim in enumerate(config.joint_limits[:n]) if lim.lower is None or lim.upper is None]
    best.margins[free] = np.inf
    return best


def _current(config: Config) -> np.ndarray:
    """The config's own pose: the drivers' offsets and the other joints' q_sigma_guess."""
    q = np.zeros(config.robot.n)
    drivers = config.drivers
    q[list(drivers)] = [s.offset for s in config.q_d]
    others = [j for j in range(config.robot.n) if j not in drivers]
    q[others] = config.q_sigma_guess
    return q


def posed_toml(config: Config, pose: Pose, where: Path) -> str:
    """``config``'s own TOML with each driver's ``offset`` and ``[initial] q_sigma_guess`` set to
    ``pose`` (comments kept), for a file in the directory ``where``: a relative ``[plant] urdf``
    is rewritten relative to it, so that the posed copy finds the same URDF."""
    import os

    import tomlkit

    data = tomlkit.parse(config.path.read_text())
    urdf = data["plant"]["urdf"]
    if not Path(str(urdf)).is_absolute():
        moved = tomlkit.item(os.path.relpath(config.path.parent.resolve() / str(urdf), where.resolve()))
        if urdf.trivia.comment:
            moved.comment(urdf.trivia.comment.lstrip("# "))
        data["plant"]["urdf"] = moved
    for row in data["reference"]["q"]:
        row["offset"] = round(float(pose.q[int(row["joint"]) - 1]), 6)
    drivers = config.drivers
    guess = tomlkit.item([round(float(pose.q[j]), 6) for j in range(config.robot.n) if j not in drivers])
    guess.comment("rad: posed by `fjr pose`")
    data["initial"]["q_sigma_guess"] = guess
    return tomlkit.dumps(data)


def margins_text(config: Config, pose: Pose) -> list[str]:
    """One line per joint: its angle, its limits and its margin to the nearer one."""
    lines = []
    for j in range(config.robot.n):
        lim = config.joint_limits[j] if j < len(config.joint_limits) else None
        bounds = (f"[{lim.lower:.4g}, {lim.upper:.4g}]" if lim is not None and lim.lower is not None
                  and lim.upper is not None else "no limits")
        margin = f"margin {pose.margins[j]:.3g} rad" if np.isfinite(pose.margins[j]) else "no margin to keep"
        name = f" ({lim.name})" if lim is not None else ""
        lines.append(f"  joint {j + 1}{name}: {pose.q[j]:+.4f} rad in {bounds}, {margin}")
    return lines


def write(config: Config, pose: Pose, out: Path) -> None:
    """POSED.toml, written whole or not at all."""
    from runtime.outputs import atomic_path

    with atomic_path(out) as tmp:
        tmp.write_text(posed_toml(config, pose, out.parent))

"""The paper's joint-selection algorithm: which joints can take force control (sigma).

Along the configured desired motion (the joints the reference names on it, the
others on the constraint; :mod:`codegen.motion`), every candidate sigma of size m
is judged by the guards the generated law applies at every sample
(:func:`codegen.dynamics.guard_values`, with the config's ``[guards]``
thresholds), for the true plant and for the controller's model: a candidate
fails where a guard would stop the run (Assumptions 2 and 3). The sound ones are
ranked by the product of the worst smallest singular values of J_sigma and of D.

It lives in codegen because ``sigma = "auto"`` makes its answer part of the
structure to generate; it runs on the CasADi VM. :func:`choose_sigma` is the
step between reading a config and generating or simulating it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from itertools import combinations

import casadi as ca
import numpy as np

from codegen.config import Config, ConfigError, load_config, model_parameters
from codegen.dynamics import D_and_g, Split, constraint_jacobian, guard_values
from codegen.layout import GUARDS, guard_fails, guard_text
from codegen.motion import COARSE_DT, ConstraintFn, SurfaceError, desired_motion, map_columns

# The guards of Assumptions 2 and 3, with the assumption each judges (phi_max is the model's residual).
ASSUMPTION = {"J_sigma_ratio_min": 2, "det_J_sigma_min": 2, "D_ratio_min": 3, "det_D_min": 3}


@dataclass(frozen=True)
class Worst:
    """A guard's worst value along the motion: the value, whose it is ("plant" or "model"), when (s)."""

    value: float
    who: str
    t: float


@dataclass(frozen=True)
class Candidate:
    """One sigma (0-based), its worst case along the motion, and the config's guard thresholds."""

    sigma: tuple[int, ...]
    j_min: dict[str, float]     # min over the motion of sigma_min(J_sigma), "plant" and "model"
    d_min: dict[str, float]     # the same for D
    worst: dict[str, Worst]     # per guard of ASSUMPTION, its worst value, plant or model
    limits: dict[str, float]    # the thresholds of [guards]

    @property
    def score(self) -> float:
        """Worst sigma_min(J_sigma) times worst sigma_min(D), plant or model: a candidate
        that is good in one and marginal in the other loses to one sound in both."""
        return min(self.j_min.values()) * min(self.d_min.values())

    def failure(self) -> str | None:
        """What would stop a run with this sigma: the first guard that fails along the motion."""
        for key, assumption in ASSUMPTION.items():
            w = self.worst[key]
            if guard_fails(key, w.value, self.limits[key]):
                what = "J_sigma" if assumption == 2 else "D"
                return (f"{what} near singular (Assumption {assumption}) in the {w.who}: "
                        f"{guard_text(key, w.value, self.limits[key])} near t={w.t:.2f} s")
        return None


def coarse_motion(config: Config, constraint: ConstraintFn | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant's desired motion every COARSE_DT s: the times, q and q', one row per time.

    It is also the check that the motion is reachable at all, before anything
    is simulated: ``runtime simulate`` calls it first, with the compiled
    ``constraint`` (see :func:`codegen.motion.desired_motion`).

    Raises
    ------
    codegen.motion.SurfaceError
        If the desired motion leaves the plant's contact surface, naming the time.
    """
    t = np.arange(0.0, config.simulation.t_end + COARSE_DT / 2, COARSE_DT)
    q, dq, _ = desired_motion(config.robot, np.array(config.plant), config.drivers, config.driver_motion,
                              config.q_sigma_guess, t, constraint=constraint)
    return t, q, dq


def evaluate(config: Config) -> list[Candidate]:
    """Every sigma of size m, scored along the plant's desired motion, best first.

    Raises
    ------
    codegen.motion.SurfaceError
        If the desired motion leaves the plant's contact surface.
    """
    robot = config.robot
    n, m = robot.n, robot.m
    params = {"plant": np.array(config.plant), "model": model_parameters(config)}
    limits = {key: getattr(config.guards, key) for key in GUARDS}
    t, qs, _ = coarse_motion(config)
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p", robot.n_p)
    zero = ca.DM.zeros(n)
    out = []
    for sigma in combinations(range(n), m):
        sp = Split.from_sigma(n, sigma)
        J = constraint_jacobian(robot, q, p)
        D, _ = D_and_g(robot, sp, q, zero, ca.DM.zeros(m), p)
        f = ca.Function("f", [q, p], [ca.vec(J[list(sigma), :]), ca.vec(D.matrix),
                                      guard_values(J, sp, D, robot.constraint(q, p))])
        j_min, d_min, worst = {}, {}, {}
        for name, pv in params.items():
            Jv, Dv, Gv = map_columns(f, [qs.T], pv)
            # Each column holds one matrix (transposed by the C-order reshape: the same singular values).
            sj = np.linalg.svd(Jv.T.reshape(-1, m, m), compute_uv=False).min(axis=1)
            # Where J_sigma is singular D is not defined (inf or NaN entries): its sigma_min counts as 0.
            Ds = Dv.T.reshape(-1, n - m, n - m)
            defined = np.isfinite(Ds).all(axis=(1, 2))
            sd = np.zeros(len(Ds))
            sd[defined] = np.linalg.svd(Ds[defined], compute_uv=False).min(axis=1)
            j_min[name], d_min[name] = float(sj.min()), float(sd.min())
            for key in ASSUMPTION:
                # NaN (undefined D, a zero gradient) is the worst value a guard can see.
                values = np.nan_to_num(Gv[GUARDS.index(key)], nan=-np.inf)
                k = int(values.argmin())
                if key not in worst or values[k] < worst[key].value:
                    worst[key] = Worst(value=float(Gv[GUARDS.index(key)][k]), who=name, t=float(t[k]))
        out.append(Candidate(sigma=sigma, j_min=j_min, d_min=d_min, worst=worst, limits=limits))
    return sorted(out, key=lambda c: -c.score)


def report(config: Config, candidates: list[Candidate]) -> tuple[str, tuple[int, ...] | None]:
    """The table, a verdict per candidate, and the chosen sigma (0-based; None if none is sound)."""
    lines = [f"{'sigma':>8} {'min sv J_s plant':>17} {'model':>9} {'min sv D plant':>15} {'model':>9} "
             f"{'J_s ratio':>10} {'D ratio':>9}  verdict"]
    for c in candidates:
        why = c.failure()
        lines.append(f"{str([j + 1 for j in c.sigma]):>8} {c.j_min['plant']:>17.3g} {c.j_min['model']:>9.3g} "
                     f"{c.d_min['plant']:>15.3g} {c.d_min['model']:>9.3g} "
                     f"{c.worst['J_sigma_ratio_min'].value:>10.3g} {c.worst['D_ratio_min'].value:>9.3g}  "
                     f"{why or 'ok'}")
    good = [c for c in candidates if c.failure() is None]
    best = good[0].sigma if good else candidates[0].sigma
    verdict = (f"best: sigma = {[j + 1 for j in best]} (largest product of worst-case singular values, "
               f"{good[0].score:.3g})" if good else "no candidate keeps Assumptions 2 and 3 along this motion")
    if config.sigma_auto:
        uses = f"so it uses sigma = {[j + 1 for j in best]}" if good else "so loading it fails"
        lines.append(f"{verdict}; the config asks for sigma = \"auto\", {uses}")
    else:
        match = "matches" if tuple(best) == config.sigma else "differs from"
        lines.append(f"{verdict}; it {match} the config's sigma = {[j + 1 for j in config.sigma]}")
    return "\n".join(lines), best if good else None


def _own(config: Config, candidates: list[Candidate]) -> Candidate:
    return next(c for c in candidates if c.sigma == config.sigma)


def sound(config: Config, candidates: list[Candidate]) -> bool:
    """Whether the sigma the config will run keeps Assumptions 2 and 3 along the motion: for
    ``sigma = "auto"`` whether any candidate does, else whether the config's own does, ranked
    first or not (the ranking is a static score, not a prediction of which tracks best)."""
    if config.sigma_auto:
        return any(c.failure() is None for c in candidates)
    return _own(config, candidates).failure() is None


def verdict(config: Config, candidates: list[Candidate]) -> str:
    """select-joints' last line: PASS when :func:`sound`, with the rank of a hand-set sigma."""
    if not sound(config, candidates):
        why = (candidates[0].failure() if config.sigma_auto else _own(config, candidates).failure())
        return f"verdict: FAIL, the config's sigma breaks an assumption along the motion: {why}"
    note = ""
    if not config.sigma_auto:
        rank = [c.sigma for c in candidates if c.failure() is None].index(config.sigma) + 1
        if rank > 1:
            note = f"; it ranks {rank} of the sound candidates by the score above, which predicts no tracking"
    return ("verdict: PASS, the config's sigma keeps Assumptions 2 and 3 along the motion" + note
            + " (it says nothing of tracking: `simulate` checks the targets)")


def choose(config: Config) -> tuple[int, ...]:
    """The best sigma for ``sigma = "auto"`` (0-based).

    Raises
    ------
    ValueError
        If no candidate keeps Assumptions 2 and 3 along the desired motion.
    """
    candidates = evaluate(config)
    good = [c for c in candidates if c.failure() is None]
    if not good:
        raise ValueError("no candidate sigma keeps Assumptions 2 and 3 along the desired motion: "
                         f"{candidates[0].failure()} even for the best, sigma = {[j + 1 for j in candidates[0].sigma]}")
    return good[0].sigma


def choose_sigma(config: Config) -> Config:
    """``config`` with its sigma chosen: for ``sigma = "auto"`` the best sound candidate, else as given.

    Raises
    ------
    ConfigError
        If the desired motion leaves the surface, or no candidate keeps
        Assumptions 2 and 3 along it.
    """
    if config.sigma is not None or config.excitation is not None:  # an experiment has no task to choose for
        return config
    try:
        sigma = choose(config)
    except (SurfaceError, ValueError) as exc:
        raise ConfigError(f"{config.path.name}: [control.sigma] \"auto\" failed: {exc}") from None
    return dataclasses.replace(config, sigma=sigma)


def load_chosen(path) -> Config:
    """:func:`codegen.config.load_config`, then :func:`choose_sigma`: a config ready to generate and run."""
    return choose_sigma(load_config(path))

"""An exciting trajectory for identification, and the experiment that runs it.

The trajectory is a finite Fourier series per joint (Swevers et al. 1997),

    q_i(t) = q0_i + sum_l  a_il / (w l) sin(w l t) - b_il / (w l) cos(w l t),   l = 1 .. L,

periodic in 2 pi / w, starting at rest to its jerk (:func:`at_rest`), motors included. Its
coefficients minimise the condition number of the base-parameter regressor stacked over a
period, with the columns scaled by the model's values (so that it weighs relative errors),
within the joints' position and speed limits, the motors' torque limits (the model's inverse
dynamics, with a margin) and a distance from every surface: identification runs in free space.

The experiment (:func:`run`) is the simulated robot's: the config's true plant, free of its
surfaces, under the position loop a drive's own controller would close, a PD on the motor
angles around the inverse dynamics' feedforward (theta^d = q^d + K^-1 tau_link, tau =
T theta''^d + F theta'^d + K (theta^d - q^d)). The drive is tuned on the robot itself, as a
vendor's is, so the feedforward is the true plant's: the experiment only has to move the arm
as asked, and the estimate never sees it. Its log is what the config's sensors read
(quantised, noisy, late) and the torque the drives were commanded; the drives add a torque
noise of their own, which the log does not see, as a real current loop does.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.config import DRIVE_NOISE, Config, Excitation, model_parameters
from codegen.dynamics import rk4
from codegen.identification import KNOWN, Regressor, base_parameters, regressor
from codegen.robot import Robot
from runtime.errors import InputError

SAMPLES_PER_PERIOD = 400  # where the limits are checked, and the regressor stacked (every 4th)
TORQUE_MARGIN = 0.7       # of the torque limit the model's inverse dynamics may use: room for its error
SPEED_MARGIN = 0.9        # of the speed limit the trajectory may reach at the points it is checked on: room
                          # between them, and for the drives' tracking error (a drive faults at its limit)
SPEED_DEFAULT = 3.0       # rad/s: a joint's speed limit where the URDF gives none
RANGE_DEFAULT = 0.6       # rad: how far a joint without position limits may move off its centre
MARGIN_DEFAULT = 0.05     # m (or the surface's unit): how far the tool stays off every surface
SIGMA_WEIGHT = 3.0        # the weight of the mean log10 singular value beside log10 cond in what the search minimises


@dataclass(frozen=True)
class Fourier:
    """A finite Fourier series per joint: ``q0`` (n), ``a`` and ``b`` (n x L), at ``omega`` rad/s."""

    omega: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega

    @classmethod
    def of(cls, excitation: Excitation) -> "Fourier":
        """The series of a config's [reference] excitation."""
        return cls(2 * math.pi / excitation.period, np.array(excitation.q0), np.array(excitation.a),
                   np.array(excitation.b))

    def evaluate(self, t: np.ndarray, order: int = 2) -> list[np.ndarray]:
        """q and its first ``order`` derivatives at ``t``, each len(t) x n."""
        t = np.asarray(t, dtype=float)
        L = self.a.shape[1]
        wl = self.omega * np.arange(1, L + 1)
        s, c = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
        out = [self.q0 + s @ (self.a / wl).T - c @ (self.b / wl).T]
        for k in range(1, order + 1):
            # d^k/dt^k of (a sin - b cos) / wl: a phase of k quarter turns and a factor wl^(k-1)
            ph = k * math.pi / 2
            sk, ck = np.sin(np.outer(t, wl) + ph), np.cos(np.outer(t, wl) + ph)
            out.append(sk @ (self.a * wl ** (k - 1)).T - ck @ (self.b * wl ** (k - 1)).T)
        return out


def at_rest(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) with the last two harmonics of a and the last of b set so that the series starts
    (and ends each period) at rest to its jerk: sum_l a_l = 0 (q' = 0), sum_l l b_l = 0
    (q'' = 0) and sum_l l^2 a_l = 0 (q''' = 0). Behind a spring, theta' = K^-1 M q''' at rest,
    so with the jerk zero the motors start at rest too, and no drive meets a step of speed."""
    a, b = a.copy(), b.copy()
    L = a.shape[1]
    l = np.arange(1, L + 1)
    s0, s2 = a[:, :-2].sum(axis=1), (a[:, :-2] * l[:-2] ** 2).sum(axis=1)
    # a_(L-1) + a_L = -s0 and (L-1)^2 a_(L-1) + L^2 a_L = -s2
    a[:, -1] = ((L - 1) ** 2 * s0 - s2) / (L**2 - (L - 1) ** 2)
    a[:, -2] = -s0 - a[:, -1]
    b[:, -1] = -(b[:, :-1] * l[:-1]).sum(axis=1) / L
    return a, b


@dataclass(frozen=True)
class Limits:
    """What the trajectory must keep: per joint the position range and speed, the motors'
    torque, and the tool's distance off the surfaces (phi <= -margin)."""

    lower: np.ndarray
    upper: np.ndarray
    speed: np.ndarray
    torque: np.ndarray
    margin: float


def limits(config: Config, centre: np.ndarray, margin: float = MARGIN_DEFAULT) -> Limits:
    """The trajectory's limits: the robot's own (:func:`robot_limits`), and where it has none
    ``centre`` +- RANGE_DEFAULT and SPEED_DEFAULT."""
    lower, upper, speed, torque = robot_limits(config)
    bounded = np.isfinite(lower)
    return Limits(np.where(bounded, lower, centre - RANGE_DEFAULT), np.where(bounded, upper, centre + RANGE_DEFAULT),
                  np.where(np.isfinite(speed), speed, SPEED_DEFAULT), torque, margin)


def robot_limits(config: Config) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The robot's own lower and upper positions and speeds per joint (a URDF's), and its
    torques (:func:`torque_limits`); inf where it has none."""
    n = config.robot.n
    lower, upper, speed = np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf)
    for j, lim in enumerate(config.joint_limits):
        if lim.lower is not None:
            lower[j], upper[j] = lim.lower, lim.upper
        if lim.velocity is not None:
            speed[j] = lim.velocity
    return lower, upper, speed, torque_limits(config)


@lru_cache(maxsize=4)
def _functions(robot) -> tuple[ca.Function, ca.Function]:
    """(q, q', q'', p) -> (link torque M q'' + h, phi), and the plant's free motion
    (x, tau, p) -> x' with x = (q, q', theta, theta'), both compiled."""
    n = robot.n
    q, dq, ddq = (ca.SX.sym(k, n) for k in ("q", "dq", "ddq"))
    theta, dtheta, tau = (ca.SX.sym(k, n) for k in ("theta", "dtheta", "tau"))
    p = ca.SX.sym("p", robot.n_p)
    M, h = robot.mass_matrix(q, p), robot.bias(q, dq, p)
    K, T, F = robot.stiffness(p), robot.motor_inertia(p), robot.motor_friction(p)
    inverse = ca.Function("inverse", [q, dq, ddq, p], [M @ ddq + h, robot.constraint(q, p)])
    x = ca.vertcat(q, dq, theta, dtheta)
    free = ca.Function("free", [x, tau, p], [ca.vertcat(dq, ca.solve(M, -h - K * (q - theta)), dtheta,
                                                        (tau - F * dtheta - K * (theta - q)) / T)])
    return _compiled(inverse), free


def _compiled(f: ca.Function) -> ca.Function:
    """``f`` as compiled C (gcc -O2), loaded back through CasADi."""
    where = Path(tempfile.mkdtemp(prefix="fjr_excite_"))
    source = f.generate(f"{f.name()}.c", {"with_header": False})
    Path(source).rename(where / source)
    so = where / f"{f.name()}.so"
    try:
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", str(where / source), "-o", str(so)], check=True,
                       capture_output=True)
        return ca.external(f.name(), str(so))
    finally:
        shutil.rmtree(where)  # the library stays mapped once loaded


def surface_distance(config: Config, q: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
    """The tool's distance off each surface, -phi, at the rows of ``q`` (samples x n), on the
    parameters ``p`` (the config's true plant by default)."""
    inverse, _ = _functions(config.robot)
    zero = np.zeros((config.robot.n, len(q)))
    _, phi = inverse.map(len(q))(np.asarray(q).T, zero, zero, np.array(config.plant) if p is None else p)
    return -np.array(phi).T


@dataclass(frozen=True)
class Design:
    """A designed trajectory: its series, the condition number, the limits it keeps, and the
    identification set-up the condition was computed for."""

    fourier: Fourier
    condition: float
    limits: Limits
    regressor: Regressor
    independent: np.ndarray
    P: np.ndarray


def motion(fourier: Fourier, config: Config, p: np.ndarray, t: np.ndarray,
           robot: Robot | None = None) -> dict[str, np.ndarray]:
    """q, q', q'', theta, theta', theta'', tau and phi along the series at ``t`` (one period,
    evenly spaced, so theta's rates come from periodic differences), by ``p``'s inverse dynamics
    on ``robot`` (the plant's by default; :attr:`Config.model_robot` for the model's):
    theta = q + K^-1 (M q'' + h), tau = T theta'' + F theta' + K (theta - q)."""
    inverse, _ = _functions(config.robot if robot is None else robot)
    q, dq, ddq = fourier.evaluate(t, 2)
    link, phi = (np.array(v).T for v in inverse.map(len(t))(q.T, dq.T, ddq.T, p))
    K, T, F = _diagonals(config, p)
    theta = q + link / K
    h = t[1] - t[0]
    dtheta = (np.roll(theta, -1, 0) - np.roll(theta, 1, 0)) / (2 * h)
    ddtheta = (np.roll(theta, -1, 0) - 2 * theta + np.roll(theta, 1, 0)) / h**2
    tau = T * ddtheta + F * dtheta + K * (theta - q)
    return dict(q=q, dq=dq, ddq=ddq, theta=theta, dtheta=dtheta, ddtheta=ddtheta, tau=tau, phi=phi)


def _diagonals(config: Config, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, T and F of ``p``."""
    return tuple(np.array(v).ravel() for v in _diagonals_function(config.robot)(p))


@lru_cache(maxsize=4)
def _diagonals_function(robot) -> ca.Function:
    """p -> (K, T, F), built once per robot: the design's search asks for it at every evaluation."""
    ps = ca.SX.sym("p", robot.n_p)
    return ca.Function("diagonals", [ps], [robot.stiffness(ps), robot.motor_inertia(ps), robot.motor_friction(ps)])


def prior(config: Config) -> np.ndarray:
    """What an identification starts from: the config's model, with the geometry and g (what it
    takes as known, :data:`codegen.identification.KNOWN`) as [plant] gives them, the robot as measured."""
    names = config.robot.param_names
    return np.array([v if KNOWN.fullmatch(k) else m for k, v, m in zip(names, config.plant, model_parameters(config))])


def identification_setup(config: Config, p: np.ndarray, seed: int = 0) -> tuple[Regressor, np.ndarray, np.ndarray]:
    """The regressor, its base parameters' columns and P (:func:`codegen.identification.base_parameters`),
    found on random free-space states around the model ``p``."""
    reg = regressor(config.model_robot)  # the link inertials it takes as known are the model's
    rng = np.random.default_rng(seed)
    n, m = config.robot.n, config.robot.m
    pi0, pk = reg.split(p)
    f = reg.function.map(60)
    Y = np.vstack(np.split(np.array(f(*[rng.normal(size=(n, 60)) for _ in range(6)], np.zeros((m, 60)),
                                       rng.normal(size=(n, 60)), pi0, pk)[0]), 60, axis=1))
    independent, P = base_parameters(Y, scale_of(pi0))
    return reg, independent, P


def scale_of(values: np.ndarray) -> np.ndarray:
    """Each parameter's magnitude, for scaling its column; 1 where the value is 0 (a payload)."""
    values = np.abs(np.asarray(values, dtype=float))
    return np.where(values > 0, values, 1.0)


def design(config: Config, harmonics: int = 4, period: float = 10.0, margin: float = MARGIN_DEFAULT,
           centre: np.ndarray | None = None, seed: int = 0, evaluations: int = 4000,
           say=lambda line: None) -> Design:
    """The Fourier coefficients that minimise the base regressor's condition within the
    limits (:func:`limits`), from ``seed``'s random starts; ``centre`` is where the search starts
    (by default the task's start, moved off its surfaces)."""
    from scipy.optimize import minimize
    if harmonics < 3:
        raise InputError(f"--harmonics must be >= 3 (the last two bring the series to rest), got {harmonics!r}")
    if not period > 0:
        raise InputError(f"--period must be > 0 (s), got {period!r}")
    p = prior(config)
    n, L = config.robot.n, harmonics
    centre = _free_centre(config, p, margin) if centre is None else np.asarray(centre, dtype=float)
    lim = limits(config, centre.copy(), margin)
    reg, independent, P = identification_setup(config, p)
    pi0, pk = reg.split(p)
    beta_scale = scale_of(P @ pi0)
    t = np.arange(SAMPLES_PER_PERIOD) * period / SAMPLES_PER_PERIOD
    stack = reg.function.map(SAMPLES_PER_PERIOD // 4)
    omega = 2 * math.pi / period

    def series(x: np.ndarray) -> Fourier:
        q0, a_free, b_free = x[:n], x[n:n * (L - 1)].reshape(n, L - 2), x[n * (L - 1):].reshape(n, L - 1)
        a, b = at_rest(np.pad(a_free, ((0, 0), (0, 2))), np.pad(b_free, ((0, 0), (0, 1))))
        return Fourier(omega, q0, a, b)

    def singular_values(f: Fourier, mo: dict[str, np.ndarray]) -> np.ndarray:
        k = slice(None, None, 4)
        Y = np.array(stack(*(mo[key][k].T for key in ("q", "dq", "ddq", "theta", "dtheta", "ddtheta")),
                           np.zeros((config.robot.m, SAMPLES_PER_PERIOD // 4)), mo["tau"][k].T, pi0, pk)[0])
        Yb = np.vstack(np.split(Y, SAMPLES_PER_PERIOD // 4, axis=1))[:, independent] * beta_scale
        return np.linalg.svd(Yb, compute_uv=False)

    def cost_condition(f: Fourier) -> float:
        s = singular_values(f, motion(f, config, p, t, config.model_robot))
        return s[0] / s[-1]

    def cost(x: np.ndarray) -> float:
        f = series(x)
        mo = motion(f, config, p, t, config.model_robot)
        violation = (np.maximum(mo["q"] - lim.upper, 0).sum() + np.maximum(lim.lower - mo["q"], 0).sum()
                     + np.maximum(np.abs(mo["dq"]) / (SPEED_MARGIN * lim.speed) - 1, 0).sum()
                     + np.maximum(np.abs(mo["tau"]) / (TORQUE_MARGIN * lim.torque) - 1, 0).sum()
                     + np.maximum(mo["phi"] + lim.margin, 0).sum() / lim.margin)
        if violation > 0:
            return 1e3 + violation
        s = singular_values(f, mo)
        if s[-1] <= 0:
            return 1e3
        # The condition, and the mean log singular value (log det per parameter): a well-conditioned
        # regressor of a motion too small to measure would identify nothing.
        return float(np.log10(s[0] / s[-1]) - SIGMA_WEIGHT * np.mean(np.log10(s)))

    rng = np.random.default_rng(seed)
    best = None
    scale = np.concatenate([lim.speed.repeat(L - 2), lim.speed.repeat(L - 1)])  # a's free part, then b's
    for start in range(3):
        # A small motion about the centre: inside every limit, so the search starts feasible.
        x0 = np.concatenate([centre, 0.05 * scale * rng.normal(size=scale.size) / L])
        r = minimize(cost, x0, method="Powell", options={"maxfev": evaluations // 3, "xtol": 1e-4, "ftol": 1e-6})
        say(f"start {start + 1}/3: cost {r.fun:.3f} after {r.nfev} evaluations")
        if best is None or r.fun < best.fun:
            best = r
    if best.fun >= 1e3:
        raise InputError(f"{config.path.name}: no exciting trajectory keeps the limits (position, speed, "
                         f"{TORQUE_MARGIN:.0%} of the torque, {margin} off the surfaces) from the centre "
                         f"{np.round(centre, 3).tolist()}: give another --centre or a smaller --margin")
    f = series(best.x)
    return Design(f, float(cost_condition(f)), lim, reg, independent, P)


def _free_centre(config: Config, p: np.ndarray, margin: float) -> np.ndarray:
    """The task's start moved off its surfaces by 3 margins (along :func:`away_from_surface`)."""
    from runtime.library import load
    from runtime.loop import run_start
    from runtime.references import away_from_surface
    lib = load(config.structure, say=lambda msg: None)
    q = run_start(config, lib, np.array(config.plant), np.zeros(1))[2][:config.robot.n]
    return q + 3 * margin * away_from_surface(config.robot, q, p)


def excite_toml(d: Design, config: Config, repeats: int, name: str = "excite.toml") -> str:
    """The trajectory as a [reference] excitation (:func:`codegen.config.excitation_file` reads it),
    with a header that says what it is and how to run it."""
    import tomlkit
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"An exciting trajectory for {config.path.name}: {d.fourier.a.shape[1]} harmonics of "
                            f"{d.fourier.period:g} s, condition {d.condition:.4g} of the base regressor"))
    doc.add(tomlkit.comment("(columns scaled by the model's values). Run it: fjr run-excitation CONFIG THIS --out DIR,"))
    doc.add(tomlkit.comment(f'or in a config\'s [reference]: excitation = "{name}", and fjr simulate it.'))
    table = tomlkit.table()
    table["period"] = d.fourier.period
    table["repeats"] = repeats
    table["torque_noise"] = DRIVE_NOISE
    table["torque_noise"].comment("N m, the simulated drives' own noise, which the log does not see")
    joints = tomlkit.array()
    for j in range(config.robot.n):
        row = tomlkit.inline_table()
        row.update({"q0": float(d.fourier.q0[j]), "a": [float(v) for v in d.fourier.a[j]],
                    "b": [float(v) for v in d.fourier.b[j]]})
        joints.append(row)
    table["joints"] = joints.multiline(True)
    reference = tomlkit.table(is_super_table=True)
    reference["excitation"] = table
    doc["reference"] = reference
    return tomlkit.dumps(doc)


@dataclass(frozen=True)
class Log:
    """An identification experiment's log, per sample: the time, the sensors' q, theta and lambda
    (as the config's sensors read them) and the torque the drives were commanded."""

    t: np.ndarray
    q: np.ndarray
    theta: np.ndarray
    lam: np.ndarray
    tau: np.ndarray

    COLUMNS = ("q", "theta", "lambda", "tau")

    def columns(self) -> list[tuple[str, np.ndarray]]:
        """The CSV's columns: t, q<i>_meas, theta<i>_meas, lambda<k>_meas, tau<i> (1-based), as
        ``simulate``'s trajectory.csv names them."""
        cols = [("t", self.t)]
        for name, data, suffix in (("q", self.q, "_meas"), ("theta", self.theta, "_meas"),
                                   ("lambda", self.lam, "_meas"), ("tau", self.tau, "")):
            cols += [(f"{name}{i + 1}{suffix}", data[:, i]) for i in range(data.shape[1])]
        return cols


def experiment_gains(config: Config, p: np.ndarray) -> tuple[np.ndarray, ...]:
    """The drive's loops: a PD on the motor angle (its rotor at OMEGA_MOTOR) and, on a joint whose
    spring is softer than that loop (K < T OMEGA_MOTOR^2, the paper arm's, whose spring is also
    softer than gravity's gradient), a link loop that moves theta's reference by
    KQ (q^d - q) + KQ_D (q'^d - q'). On a stiff joint the motor loop alone holds the link, and a
    link loop through the spring would excite it."""
    K, T, _ = _diagonals(config, p)
    kp = T * OMEGA_MOTOR**2
    soft = K < kp
    return kp, 2 * ZETA * T * OMEGA_MOTOR, np.where(soft, KQ, 0.0), np.where(soft, KQ_D, 0.0)


OMEGA_MOTOR = 100.0  # rad/s: the motor loop on its rotor
ZETA = 0.9
KQ, KQ_D = 3.0, 1.5  # the link loop: rad of theta per rad, and per rad/s, of link error


@lru_cache(maxsize=4)
def _experiment_step(robot, substeps: int, h: float) -> ca.Function:
    """:func:`_step`, compiled once per robot and sampling."""
    return _compiled(_step(robot, substeps, h))


def _step(robot, substeps: int, h: float) -> ca.Function:
    """One sample of the experiment: (x, reference and feedforward, gains, torque noise, limits, p)
    -> (x at the next sample, the commanded torque), RK4 over ``substeps``."""
    _, free = _functions(robot)
    n = robot.n
    x = ca.SX.sym("x", 4 * n)
    qd, dqd, thd, dthd, tff, noise, kp, kd, kq, kqd, tmax = (ca.SX.sym(k, n) for k in (
        "qd", "dqd", "thd", "dthd", "tff", "noise", "kp", "kd", "kq", "kqd", "tmax"))
    p = ca.SX.sym("p", robot.n_p)
    q, dq, th, dth = ca.vertsplit(x, [0, n, 2 * n, 3 * n, 4 * n])
    ref = thd + kq * (qd - q) + kqd * (dqd - dq)
    tau = ca.fmin(ca.fmax(tff + kp * (ref - th) + kd * (dthd - dth), -tmax), tmax)
    y = _free_rk4(free, x, tau + noise, p, h, substeps)
    return ca.Function("experiment_step", [x, ca.vertcat(qd, dqd, thd, dthd, tff, noise), ca.vertcat(kp, kd, kq, kqd,
                                                                                                    tmax), p], [y, tau])


def _free_rk4(free: ca.Function, x: ca.SX, tau: ca.SX, p: ca.SX, h: float, substeps: int) -> ca.SX:
    """x after one sample of ``h`` with tau held: ``substeps`` RK4 steps of the free plant."""
    for _ in range(substeps):
        x = rk4(lambda y: free(y, tau, p), x, h / substeps)
    return x


@lru_cache(maxsize=4)
def plant_step(robot, substeps: int, h: float) -> ca.Function:
    """One sample of the free plant alone, compiled: (x, tau, p) -> x at the next sample; for a
    loop that closes the drives' loop itself (:class:`runtime.experiment.Drive`)."""
    _, free = _functions(robot)
    x, tau, p = ca.SX.sym("x", 4 * robot.n), ca.SX.sym("tau", robot.n), ca.SX.sym("p", robot.n_p)
    return _compiled(ca.Function("plant_step", [x, tau, p], [_free_rk4(free, x, tau, p, h, substeps)]))


def setpoints(config: Config, fourier: Fourier, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The drives' setpoints at each sample of one period, rows [q^d, q'^d, theta^d, theta'^d,
    tau_ff] by ``p``'s inverse dynamics (the drives are tuned on the robot: the true plant's), and
    the state the experiment starts in."""
    h = config.simulation.control_period
    per = round(fourier.period / h)
    if abs(per * h - fourier.period) > 1e-9 * fourier.period:
        raise InputError(f"the excitation's period {fourier.period!r} s is not a whole number of control periods "
                         f"({h!r} s)")
    mo = motion(fourier, config, p, np.arange(per) * h)
    # On the trajectory where it starts: the link at rest, theta holding the true plant's gravity on
    # its springs, and theta' = K^-1 M q''' there, zero for a series at rest to its jerk (at_rest).
    x0 = np.concatenate([mo["q"][0], np.zeros(config.robot.n), mo["theta"][0], mo["dtheta"][0]])
    return np.hstack([mo[k] for k in ("q", "dq", "theta", "dtheta", "tau")]), x0


def torque_limits(config: Config) -> np.ndarray:
    """[actuators] tau_max per joint, where the motors clip (inf where none)."""
    torque = np.full(config.robot.n, np.inf)
    if config.actuators is not None:
        torque = np.where(np.array(config.actuators.tau_max) > 0, config.actuators.tau_max, np.inf)
    return torque


def run(config: Config, fourier: Fourier, repeats: int, seed: int, torque_noise: float | np.ndarray = 0.0,
        p_plant: np.ndarray | None = None) -> tuple[Log, dict[str, np.ndarray]]:
    """The experiment on the config's true plant (or ``p_plant``): its log, with the sensors'
    noise and the drives' torque noise (N m, white, per joint) from ``seed``; and the true
    states, for checks."""
    sim, n, m = config.simulation, config.robot.n, config.robot.m
    h = sim.control_period
    p_plant = np.array(config.plant if p_plant is None else p_plant, dtype=float)
    rows, x0 = setpoints(config, fourier, p_plant)
    N = len(rows) * repeats
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=(N, n)) * np.broadcast_to(torque_noise, (n,))
    u = np.hstack([np.tile(rows, (repeats, 1)), noise])
    torque = torque_limits(config)
    gains = np.concatenate([*experiment_gains(config, p_plant), np.where(np.isfinite(torque), torque, 1e30)])
    step = _experiment_step(config.robot, sim.substeps, h)
    loop = step.mapaccum("experiment", N, 1)
    X, tau = (np.array(v).T for v in loop(x0, u.T, gains, p_plant))
    X = np.vstack([x0, X[:-1]])  # the state at each sample, at which tau was commanded
    truth = dict(q=X[:, :n], dq=X[:, n:2 * n], theta=X[:, 2 * n:3 * n], dtheta=X[:, 3 * n:], tau_applied=tau + noise)
    t = np.arange(N) * h
    meas = {}
    for name, sensor, true in (("q", config.sensors.q, truth["q"]), ("theta", config.sensors.theta, truth["theta"]),
                               ("lambda", config.sensors.lam, np.zeros((N, m)))):
        meas[name] = read_sensor(true, sensor, rng)
    return Log(t, meas["q"], meas["theta"], meas["lambda"], tau), truth


def experiment(config: Config) -> tuple[Log, dict[str, np.ndarray]]:
    """:func:`run` on a config whose [reference] is an excitation, with its sensors' seed."""
    e = config.excitation
    if e is None:
        raise InputError(f"{config.path.name}: [reference] is a task, not an excitation")
    return run(config, Fourier.of(e), e.repeats, seed=config.sensors.seed, torque_noise=np.array(e.torque_noise))


def read_sensor(true: np.ndarray, sensor, rng: np.random.Generator) -> np.ndarray:
    """What ``sensor`` reads of ``true`` (samples x channels): floor((x + bias + noise) / quantum)
    quantum, ``delay`` samples late (the first sample held before)."""
    x = true + sensor.bias + sensor.noise * rng.normal(size=true.shape)
    if sensor.quantum > 0:
        x = np.floor(x / sensor.quantum) * sensor.quantum
    if sensor.delay:
        x = np.vstack([np.repeat(x[:1], sensor.delay, axis=0), x[:-sensor.delay]])
    return x

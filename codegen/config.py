"""Typed, validated scenario configuration, read from TOML.

This is the edge: every key is checked here (unknown keys, types, ranges), and
the rest of the pipeline only sees frozen dataclasses. Errors are
:class:`ConfigError`, whose message names the file, the key and the value.

Reading is parsing and validation only. ``sigma = "auto"`` is read as "not
chosen yet" (``sigma`` None); choosing it is a separate step,
:func:`codegen.selection.choose_sigma`, which the CLIs call after reading.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import functools
import math
import re
import sys
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from codegen.gains import FILTER_PERIODS, rate_gains
from codegen.layout import MAX_DELAY, RHO_ALLOWED, RHO_SIGNALS
from codegen.robot import Robot
from codegen.robots import FAMILIES, Family
from codegen.robots.planar import JOINT_PARAMS, LINK_PARAMS, SURFACES
from codegen.robots.urdf import JOINT_PARAMS as URDF_JOINT_PARAMS
from codegen.robots.urdf import SURFACES as URDF_SURFACES
from codegen.robots.urdf import (Arm, Inertial, JointLimits, ToolBody, dynamics_only, joint_limits, mimics,
                                 movable, with_inertials)
from codegen.contact import Contact
from codegen.spec import Structure


class ConfigError(ValueError):
    """A config file that cannot be used; the message is one line naming file and key."""


class Discretization(enum.Enum):
    """How the continuous PID is turned into the discrete law the C code runs."""

    TUSTIN = "tustin"
    ZOH = "zoh"


@dataclass(frozen=True)
class PID:
    """Per sigma joint: tau = kp u + ki/s u + kd s/(tf s + 1) u on u = -e6.

    Gains left as ``None`` are tuned for ``settling_time`` on the linearised sigma
    loop, with the fast poles ``pole_ratio`` times the dominant one (see
    :mod:`runtime.tuning`).
    """

    kp: tuple[float, ...] | None
    ki: tuple[float, ...] | None
    kd: tuple[float, ...] | None
    tf: tuple[float, ...]
    settling_time: float | None
    pole_ratio: float
    discretization: Discretization

    @property
    def order(self) -> int:
        return 2 * len(self.tf)


@dataclass(frozen=True)
class StateSpace:
    """A discrete LTI force controller xc+ = A xc + B u, tau_sigma = C xc + D u, on u = -e6."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]


@dataclass(frozen=True)
class Sinusoid:
    """q^d_j(t) = offset + amplitude sin(omega t + phase), for one alpha joint (0-based)."""

    joint: int
    offset: float
    amplitude: float
    omega: float
    phase: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q^d, q'^d and q''^d at ``t``, exactly."""
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return (self.offset + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega**2 * s)


def driver_motion(q_d: tuple[Sinusoid, ...], t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q' and q'' of the sinusoids ``q_d``, each len(q_d) x len(t)."""
    rows = [s.evaluate(np.asarray(t, dtype=float)) for s in q_d]
    return tuple(np.array([r[i] for r in rows]) for i in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class PiecewiseLinear:
    """lambda^d_i(t) through the knots (t, value), held constant outside them."""

    t: tuple[float, ...]
    value: tuple[float, ...]


class ContactLost(enum.Enum):
    """What the simulation does when the true lambda goes negative (a wall cannot pull)."""

    STOP = "stop"
    WARN = "warn"


@dataclass(frozen=True)
class Simulation:
    """Fixed-step settings: the controller samples every ``control_period``, the plant
    takes ``substeps`` RK4 steps in between."""

    t_end: float
    control_period: float
    substeps: int
    baumgarte: tuple[float, float]
    metrics_from: float
    contact_lost: ContactLost = ContactLost.STOP

    @property
    def stops_on_contact_loss(self) -> bool:
        return self.contact_lost is ContactLost.STOP

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end / self.control_period))

    @property
    def h(self) -> float:
        return self.control_period / self.substeps


class SlipSource(enum.Enum):
    """Which velocity the law's friction compensation takes the slip's direction from."""

    MEASURED = "measured"  # the velocity the law uses (measured or estimated): follows a stuck tool
    DESIRED = "desired"    # the reference's, made tangent to the model's surface: free of noise


class StartTorque(enum.Enum):
    """The torque the bumpless start takes over at: the model's holding torque, (2) with
    theta'' = 0 and K^ for K, or the one the drives hold (``P_init_held``; in simulation the
    plant's at t = 0)."""

    MODEL = "model"
    HELD = "held"


@dataclass(frozen=True)
class FrictionCompensation:
    """The law's model of friction (:func:`codegen.control.friction_torque`), per constraint row:
    ``rows`` those it compensates (the surfaces the tool touches), ``mu_hat`` its Coulomb
    coefficient, ``v_smooth_hat`` (m/s) the slip speed below which its sign is smoothed and
    ``lambda_filter`` (s) the time constant of the low pass on the measured lambda it takes."""

    rows: tuple[bool, ...]
    mu_hat: tuple[float, ...]
    v_smooth_hat: tuple[float, ...]
    slip: SlipSource = SlipSource.MEASURED
    lambda_filter: float = 0.0


@dataclass(frozen=True)
class Control:
    """Gains of (18)-(24) and (47); vectors have one entry per alpha (or sigma) joint."""

    K1: tuple[float, ...]
    K2: tuple[float, ...]
    K3: tuple[float, ...]
    K4: tuple[float, ...]
    K5: tuple[float, ...]
    eps: tuple[float, float, float]
    Q1: np.ndarray
    rho: np.ndarray  # 3 x len(RHO_SIGNALS) coefficients
    tau_max: tuple[float, ...]  # per joint, 0 = no limit
    start_time: float  # s over which the first sample's errors fade out (0: the paper's law from t = 0)
    KI: tuple[float, ...] = ()  # 1/s: the reference shifts by -KI * integral of e1 (0: the paper's law)
    feedforward: bool = False  # the stiff-joint feedforward in (22) and (24) (codegen.control.beta)
    friction: FrictionCompensation | None = None  # None: the paper's law, which has no friction term
    start_torque: StartTorque = StartTorque.MODEL  # what the start takes over at (StartTorque)


@dataclass(frozen=True)
class Estimator:
    """Velocities estimated from the position measurements inside the controller: a
    second-order observer with bandwidth ``omega`` (rad/s) and damping ``zeta``, driven
    between measurements by the model's accelerations if ``model`` (else a filtered derivative)."""

    omega: float
    zeta: float
    model: bool


@dataclass(frozen=True)
class Sensor:
    """One measured signal: floor((true + bias + noise N(0, sigma^2)) / quantum) * quantum,
    read ``delay`` samples late (quantum 0: continuous)."""

    quantum: float = 0.0
    noise: float = 0.0
    bias: float = 0.0
    delay: int = 0


@dataclass(frozen=True)
class Sensors:
    """The simulated robot's sensors; ``None`` for a velocity sensor the robot does not have."""

    seed: int = 0
    q: Sensor = Sensor()
    dq: Sensor | None = Sensor()
    theta: Sensor = Sensor()
    dtheta: Sensor | None = Sensor()
    lam: Sensor = Sensor()

    def channels(self, n: int, m: int) -> tuple[tuple[str, Sensor | None, int], ...]:
        """(signal, sensor, entries) in the order of the measurement vector."""
        return (("q", self.q, n), ("dq", self.dq, n), ("theta", self.theta, n), ("dtheta", self.dtheta, n),
                ("lambda", self.lam, m))

    @property
    def ideal(self) -> bool:
        return all(s == Sensor() for _, s, _ in self.channels(0, 0))


@dataclass(frozen=True)
class Actuators:
    """The simulated robot's motors, per joint: torque limit (N m), rate limit (N m/s), both
    inf for none, and a first-order lag (s, 0 for none)."""

    tau_max: tuple[float, ...]
    rate_max: tuple[float, ...]
    lag: tuple[float, ...]


@dataclass(frozen=True)
class Targets:
    """What a run must meet after ``metrics_from`` to pass (the paper scenario's by default).

    ``position_error_max`` holds for every alpha joint and
    ``force_error_rms_relative`` for every constraint, each against its own
    peak |lambda^d|; ``tau_max`` (N m, inf: not a target) and ``lambda_min``
    (N, -inf: not a target) hold over the whole run (``lambda_min`` from contact
    for a task that approaches, which may also bound ``impact_force_max``, N, the
    peak lambda just after contact). A run that stops early fails. ``pass_rate``
    is the share of draws a sweep needs to pass.
    """

    position_error_max: float = 5e-3
    force_error_rms_relative: float = 0.03
    constraint_residual_max: float = 1e-8
    tau_max: float = math.inf
    lambda_min: float = -math.inf
    impact_force_max: float = math.inf
    pass_rate: float = 0.99


@dataclass(frozen=True)
class RigidBaseline:
    """Gains of the rigid-joint baseline (:mod:`codegen.baseline`), for ``sweep --compare rigid``.

    ``omega`` (rad/s) and ``zeta`` place the computed-torque error dynamics at
    s^2 + 2 zeta omega s + omega^2; ``kpf`` and ``kif`` are the PI on the force
    error, through J_sigma. The defaults are what a rigid-robot designer would
    pick for the paper arm: a bandwidth well below its 4.5 rad/s joint resonance.
    """

    omega: float = 2.0
    zeta: float = 1.0
    kpf: float = 0.5
    kif: float = 20.0


@dataclass(frozen=True)
class Approach:
    """Getting into contact: the task starts ``distance`` (m) off the true surface, along its normal,
    and the free-space law drives the tool toward it at ``speed`` (m/s) until the measured lambda of
    a row exceeds its ``threshold`` (N; inf for a row that does not count) on ``debounce`` samples
    in a row. It first ``hold``s its distance (s; by default [control] start_time, over which the
    free-space law starts bumplessly). The free-space law (:func:`codegen.control.free_space_law`,
    the position law with m = 0) has gains of its own on all n joints: ``K1`` ... ``K4``, ``Q1``,
    ``eps``, ``rho`` and ``KI``, as [control]'s."""

    distance: float
    speed: float
    hold: float
    threshold: tuple[float, ...]
    debounce: int
    K1: tuple[float, ...]
    K2: tuple[float, ...]
    K3: tuple[float, ...]
    K4: tuple[float, ...]
    Q1: np.ndarray
    eps: tuple[float, float, float]
    rho: np.ndarray  # 3 x len(RHO_SIGNALS), as Control.rho
    KI: tuple[float, ...]


@dataclass(frozen=True)
class Excitation:
    """An identification experiment's reference ([reference] excitation): per joint a finite
    Fourier series q_i(t) = q0_i + sum_l a_il / (w l) sin(w l t) - b_il / (w l) cos(w l t), of
    ``period`` (w = 2 pi / period), run ``repeats`` times in free space under the drives' own
    loop (:mod:`runtime.excitation`), which add ``torque_noise`` (N m, white, per joint) of
    their own. ``file`` is where it came from, if a file."""

    period: float
    repeats: int
    q0: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    torque_noise: tuple[float, ...]
    file: str | None = None

    @property
    def t_end(self) -> float:
        return self.period * self.repeats


class ContactKind(enum.Enum):
    """How the true plant's surface meets the tool (the model's is always rigid)."""

    RIGID = "rigid"
    COMPLIANT = "compliant"


class DampingModel(enum.Enum):
    """A compliant surface's damping: d delta' (Kelvin-Voigt) or d delta delta' (Hunt-Crossley)."""

    KELVIN_VOIGT = "kelvin_voigt"
    HUNT_CROSSLEY = "hunt_crossley"


@dataclass(frozen=True)
class SurfaceContact:
    """The true plant's contact on one constraint row (:mod:`codegen.contact`); the defaults are
    the paper's rigid, frictionless constraint.

    ``stiffness`` in N/m and ``damping`` in N s/m (N s/m^2 for Hunt-Crossley) for a
    compliant surface; ``mu`` the kinetic and ``mu_static`` the static Coulomb
    coefficient, ``v_stribeck`` (m/s) the slip speed of Stribeck's drop between them,
    ``viscous`` in N s/m, and ``v_smooth`` (m/s) the slip speed below which Coulomb's
    sign is smoothed. ``friction`` is whether the config gave any friction key.
    ``mu_range`` and ``stiffness_range`` (lowest, highest) are what a campaign's draws
    take ``mu`` and ``stiffness`` from (``sweep``); a single run, and ``tune``, use the values.
    """

    compliant: bool = False
    stiffness: float = 0.0
    damping: float = 0.0
    hunt_crossley: bool = False
    friction: bool = False
    mu: float = 0.0
    mu_static: float = 0.0
    v_stribeck: float = 0.01
    viscous: float = 0.0
    v_smooth: float = 1e-3
    mu_range: tuple[float, float] | None = None
    stiffness_range: tuple[float, float] | None = None

    @property
    def ideal(self) -> bool:
        return not (self.compliant or self.friction)


CONTACT_KEYS = ("contact", "stiffness", "damping", "damping_model", "mu", "mu_static", "v_stribeck",
                "mu_range", "stiffness_range",
                "viscous", "v_smooth")
_FRICTION_KEYS = ("mu", "mu_static", "viscous")


@dataclass(frozen=True)
class Guards:
    """Thresholds at which a control step is refused (docs/how-to/status-bits.md), by
    the names of :data:`codegen.layout.GUARDS`: the scale-free ratios judge Assumptions 2
    and 3; of the absolute determinants only J_sigma's has a floor by default."""

    det_J_sigma_min: float
    det_D_min: float
    phi_max: float  # 0 = off
    J_sigma_ratio_min: float
    D_ratio_min: float


@dataclass(frozen=True)
class Box:
    """An explicit model's uncertainty: per parameter (``Robot.param_names``' order), the interval
    [lower, upper] the true value lies in; lower == upper where the value is known."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def boxed(self, names: tuple[str, ...]) -> tuple[str, ...]:
        """The parameters whose interval has a width: the ones a campaign draws."""
        return tuple(k for k, lo, hi in zip(names, self.lower, self.upper) if hi > lo)


@dataclass(frozen=True)
class Config:
    """A whole scenario: plant, model, controller, references, start and simulation."""

    path: Path
    robot: Robot
    surfaces: tuple[str, ...]  # shaped families (planar chains) only
    sigma: tuple[int, ...] | None  # None: "auto", until codegen.selection.choose_sigma picks it
    sigma_auto: bool  # the file asks for the joint-selection algorithm's choice
    plant: tuple[float, ...]
    mismatch: float
    seed: int
    control: Control
    guards: Guards
    force: PID | StateSpace
    baseline: RigidBaseline
    q_d: tuple[Sinusoid, ...]  # sorted by joint
    lambda_d: tuple[PiecewiseLinear, ...]
    q_sigma_guess: tuple[float, ...]  # for the joints q_d does not name
    simulation: Simulation
    estimator: Estimator | None = None
    sensors: Sensors = Sensors()
    actuators: Actuators | None = None
    targets: Targets = Targets()
    arm: Arm | None = None  # robot = "urdf" only
    contact: tuple[SurfaceContact, ...] = ()  # per constraint row; () is rigid and frictionless everywhere
    approach: Approach | None = None  # None: the task starts on the surface, as the paper's
    joint_limits: tuple[JointLimits, ...] = ()  # a URDF arm's, per joint used
    notes: tuple[str, ...] = ()  # defaults taken from the URDF, and the designed gains, for the run's summary
    # gains = "design": K3's floor, K5 and the force PID wait for runtime.design.designed (they need the model)
    gains_design: bool = False
    model: tuple[float, ...] | None = None  # an explicit [model]'s values; None: [plant]'s, off by mismatch
    box: Box | None = None  # an explicit [model]'s uncertainty
    model_file: str | None = None  # the file an explicit [model] came from (model = "identified.toml")
    excitation: Excitation | None = None  # an identification experiment: q_d and lambda_d are then ()
    model_inertials: tuple[tuple[str, Inertial], ...] = ()  # [model.inertials]: a URDF arm's model's own, per link

    @functools.cached_property
    def model_arm(self) -> Arm | None:
        """The law's arm: [plant]'s with the model's own link inertials, or None where it has none."""
        if not self.model_inertials:
            return None
        return dataclasses.replace(self.arm, urdf=with_inertials(self.arm.urdf, self.model_inertials))

    @property
    def model_robot(self) -> Robot:
        """The controller's robot: the plant's, or its arm with the model's own link inertials."""
        if self.model_arm is None:
            return self.robot
        return FAMILIES["urdf"].build(0, self.surfaces, self.model_arm)

    @property
    def model_text(self) -> str:
        """Where the controller's model comes from, for a title or a summary."""
        if self.model is None:
            return f"{self.mismatch:.0%} model mismatch (seed {self.seed})"
        return f"model from {self.model_file}" if self.model_file else "model given in [model]"

    @property
    def uncertainty(self) -> float:
        """The model's largest relative error: mismatch, or the widest side of an explicit box."""
        if self.model is None:
            return self.mismatch
        if self.box is None:
            return 0.0
        return max((max(hi - v, v - lo) / abs(v) for v, lo, hi in zip(self.model, self.box.lower, self.box.upper)
                    if v != 0), default=0.0)

    @property
    def contact_model(self) -> Contact | None:
        """The structure's part of the contact: None unless a row is compliant or rubs."""
        if all(c.ideal for c in self.contact):
            return None
        return Contact(compliant=tuple(c.compliant for c in self.contact),
                       friction=tuple(c.friction for c in self.contact))

    @property
    def chosen_sigma(self) -> tuple[int, ...]:
        """sigma, which must have been chosen (:func:`codegen.selection.choose_sigma` for "auto")."""
        if self.sigma is None:
            raise ConfigError(f"{self.path.name}: [control] sigma = \"auto\" is not chosen yet: pass the config "
                              "through codegen.selection.choose_sigma first (the CLIs do)")
        return self.sigma

    @property
    def alpha(self) -> tuple[int, ...]:
        return tuple(j for j in range(self.robot.n) if j not in self.chosen_sigma)

    @property
    def drivers(self) -> tuple[int, ...]:
        """The joints the position reference names; the alpha joints unless sigma is auto."""
        return tuple(s.joint for s in self.q_d)

    def driver_motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q' and q'' of the drivers' references, each len(drivers) x len(t)."""
        return driver_motion(self.q_d, t)

    @property
    def structure(self) -> Structure:
        shaped = FAMILIES[self.robot.name].shaped
        return Structure(robot=self.robot.name, sigma=self.chosen_sigma, n_xc=self.force.order,
                         n_links=self.robot.n if shaped and self.arm is None else 0, surfaces=self.surfaces,
                         arm=self.arm, contact=self.contact_model,
                         compensation=self.control.friction.rows if self.control.friction else (),
                         approach=self.approach is not None, model_arm=self.model_arm)


def model_parameters(config: Config) -> np.ndarray:
    """The controller's parameters: an explicit [model]'s, or else [plant]'s with each uncertain
    one off by +-mismatch, the sign drawn from the seed."""
    if config.model is not None:
        return np.array(config.model)
    names = config.robot.param_names
    signs = np.random.default_rng(config.seed).choice([-1.0, 1.0], size=len(config.robot.uncertain))
    factor = dict(zip(config.robot.uncertain, 1 + config.mismatch * signs))
    return np.array([v * factor.get(k, 1.0) for k, v in zip(names, config.plant)])


C_INT_MAX = 2**31 - 1  # the generated C's int, and its loop's counts
MIN_MEASURED_SAMPLES = 10  # a verdict on fewer samples after metrics_from would judge nothing
SEED_MAX = 2**63 - 1   # a seed: NumPy's and the sensors' counter-based generator (unsigned 64-bit) both take it

# Characters a typist confuses: "kl" for "k1", "tO" for "t0".
_LOOKALIKE = str.maketrans({"l": "1", "i": "1", "I": "1", "o": "0", "O": "0"})


def did_you_mean(key: str, candidates: list[str]) -> str | None:
    """The candidate ``key`` is most likely a typo of, or for (None if none is close)."""
    same = [c for c in candidates if c.translate(_LOOKALIKE) == key.translate(_LOOKALIKE)]
    if same:
        return same[0]
    close = difflib.get_close_matches(key, candidates, n=1)
    return close[0] if close else None


class _Table:
    """One TOML table being read: typed getters that name the file and key on error."""

    def __init__(self, data: Any, path: Path, where: str):
        self.path, self.where = path, where
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {type(data).__name__}")
        self.data: dict = data
        self.used: set[str] = set()

    def fail(self, key: str, why: str) -> None:
        name = f"{self.where}.{key}" if self.where and key else (self.where or key)
        raise ConfigError(f"{self.path.name}: [{name}] {why}" if name else f"{self.path.name}: {why}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                typo = did_you_mean(key, [k for k in self.data if k not in self.used])
                self.fail(key, "is missing" + (f" (is '{typo}' a typo for it?)" if typo else ""))
            return default
        return self.data[key]

    def table(self, key: str, default: Any = ...) -> "_Table":
        return _Table(self.raw(key, default), self.path, f"{self.where}.{key}" if self.where else key)

    def number(self, key: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, value: Any = ...) -> float:
        v = self.raw(key, default) if value is ... else value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(key, f"must be a number, got {v!r}")
        if isinstance(v, int) and abs(v) > sys.float_info.max:
            self.fail(key, f"must fit a double (at most {sys.float_info.max:.4g} in size), got an integer of "
                           f"{len(str(abs(v)))} digits")
        if not math.isfinite(v):
            self.fail(key, f"must be finite, got {v!r}")
        if positive and v <= 0:
            self.fail(key, f"must be > 0, got {v!r}")
        if nonnegative and v < 0:
            self.fail(key, f"must be >= 0, got {v!r}")
        return float(v)

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None,
                maximum: int = C_INT_MAX) -> int:
        """An integer, at most ``maximum``: by default what a C ``int`` holds, since every integer
        key crosses into the generated C or its loop (a seed may be given up to 2^63 - 1)."""
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"must be an integer, got {v!r}")
        if minimum is not None and v < minimum:
            self.fail(key, f"must be >= {minimum}, got {v!r}")
        if v > maximum:
            self.fail(key, f"must be <= {maximum}, got {v!r}")
        return v

    def vector(self, key: str, size: int, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, broadcast: bool = True) -> tuple[float, ...]:
        """A list of ``size`` numbers; a scalar is broadcast, unless ``broadcast`` is off (a point)."""
        v = self.raw(key, default)
        if not broadcast and not isinstance(v, list):
            self.fail(key, f"must be a list of {size} numbers, got {v!r}")
        items = v if isinstance(v, list) else [v] * size
        if len(items) != size:
            self.fail(key, f"must have {size} entries, got {len(items)}")
        return tuple(self.number(key, positive=positive, nonnegative=nonnegative, value=x) for x in items)

    def boolean(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.fail(key, f"must be true or false, got {v!r}")
        return v

    def matrix(self, key: str, rows: int, cols: int, default: Any = ...) -> np.ndarray:
        v = self.raw(key, default)
        if not isinstance(v, list) or len(v) != rows or any(
                not isinstance(r, list) or len(r) != cols for r in v):
            self.fail(key, f"must be a {rows} x {cols} list of rows, got {v!r}")
        return np.array([[self.number(key, value=x) for x in r] for r in v], dtype=float)

    def choice(self, key: str, enum_type: type[enum.Enum], default: Any = ...) -> Any:
        v = self.raw(key, default)
        options = [e.value for e in enum_type]
        if v not in options:
            self.fail(key, f"must be one of {options}, got {v!r}")
        return enum_type(v)

    def done(self) -> None:
        """Reject keys that nothing read, with a did-you-mean hint."""
        for key in self.data:
            if key not in self.used:
                hint = did_you_mean(key, sorted(self.used))
                self.fail(key, "is not a known key" + (f" (did you mean '{hint}'?)" if hint else ""))


def _joints(t: _Table, key: str, n: int, count: int) -> tuple[int, ...]:
    """1-based joint indices in the file, 0-based and sorted inside."""
    v = t.raw(key)
    if not isinstance(v, list) or len(v) != count or any(
            isinstance(j, bool) or not isinstance(j, int) for j in v):
        t.fail(key, f"must be a list of {count} joint indices (1-based), got {v!r}")
    if any(not 1 <= j <= n for j in v) or len(set(v)) != len(v):
        t.fail(key, f"joint indices must be distinct and in 1..{n}, got {v!r}")
    return tuple(sorted(j - 1 for j in v))


def _rho(t: _Table, i: int) -> np.ndarray:
    """rho_i: a constant, or a table of coefficients on the allowed signal norms."""
    key = f"rho{i + 1}"
    row = np.zeros(len(RHO_SIGNALS))
    v = t.raw(key)
    if isinstance(v, dict):
        sub = t.table(key)
        for s in RHO_ALLOWED[i]:
            row[RHO_SIGNALS.index(s)] = sub.number(s, 0.0, nonnegative=True)
        sub.done()
    else:
        row[0] = t.number(key, nonnegative=True)
    return row


def _baseline(t: _Table) -> RigidBaseline:
    d = RigidBaseline()
    b = RigidBaseline(omega=t.number("omega", d.omega, positive=True), zeta=t.number("zeta", d.zeta, positive=True),
                      kpf=t.number("kpf", d.kpf, nonnegative=True), kif=t.number("kif", d.kif, nonnegative=True))
    t.done()
    return b


def _guards(t: _Table) -> Guards:
    # The J_sigma floor catches a constraint whose gradient vanishes altogether (an arm stretched
    # along the normal), where the ratio is tiny over tiny; D has no scale to floor it by.
    g = Guards(det_J_sigma_min=t.number("det_J_sigma_min", 1e-9, nonnegative=True),
               det_D_min=t.number("det_D_min", 0.0, nonnegative=True),
               phi_max=t.number("phi_max", 0.0, nonnegative=True),
               J_sigma_ratio_min=t.number("J_sigma_ratio_min", 1e-3, nonnegative=True),
               D_ratio_min=t.number("D_ratio_min", 1e-6, nonnegative=True))
    for key in ("J_sigma_ratio_min", "D_ratio_min"):
        if getattr(g, key) > 1:
            t.fail(key, f"must be <= 1, got {getattr(g, key)!r}: the ratio it judges lies in [0, 1], "
                   "so every step would be refused")
    t.done()
    return g


def _Q1(t: _Table, size: int) -> np.ndarray:
    """Q1 of (21): a matrix, its diagonal, or a number times the identity (default 1)."""
    v = t.raw("Q1", 1.0)
    if isinstance(v, list) and v and not isinstance(v[0], list):
        return np.diag(t.vector("Q1", size, positive=True))  # raw() again: the same list
    if not isinstance(v, list):
        return t.number("Q1", positive=True, value=v) * np.eye(size)
    return t.matrix("Q1", size, size)


_COMPENSATION_KEYS = ("mu_hat", "v_smooth_hat", "friction_slip", "lambda_filter")


def _friction_compensation(t: _Table, touching: tuple[bool, ...]) -> FrictionCompensation | None:
    """[control] friction_compensation and its keys; ``touching`` the rows that can rub."""
    if not t.boolean("friction_compensation", False):
        for key in _COMPENSATION_KEYS:
            if t.has(key):
                t.fail(key, "is for friction_compensation = true only")
        return None
    if not any(touching):
        t.fail("friction_compensation", "needs a surface the tool touches; this robot's hold orientations only")
    m = len(touching)
    mu = t.vector("mu_hat", m, nonnegative=True)
    return FrictionCompensation(
        rows=touching, mu_hat=tuple(v if on else 0.0 for v, on in zip(mu, touching)),
        # 0.05 m/s: on the paper arm at mu = 0.3, 0.01 left 11 % force error and 0.1 7 %, with
        # the position error rising from 8e-4 to 1.7e-3 rad (docs/how-to/contact.md, friction in the law).
        v_smooth_hat=t.vector("v_smooth_hat", m, 0.05, positive=True),
        slip=t.choice("friction_slip", SlipSource, "measured"),
        # 0: the sensor's lambda as it comes. 20 ms cuts the paper arm's sensor noise (0.05 N at
        # 10 kHz) to 2.5e-3 N in the compensation, and tau_1's spread from 12 to 5 N m, but the
        # contact task's gains, searched without it, then lose three seeds of six (docs/how-to/contact.md).
        lambda_filter=t.number("lambda_filter", 0.0, nonnegative=True))


DESIGNED = ("K1", "K2", "K3", "K4", "K5", "KI")  # the [control] gains the design rule sets


def _gains_design(t: _Table) -> bool:
    """``gains = "design"``: the design rule's gains (:mod:`codegen.gains`) instead of given ones."""
    if not t.has("gains"):
        return False
    if t.raw("gains") != "design":
        t.fail("gains", f"must be \"design\" (or left out, to give K1 ... K5 and KI), got {t.raw('gains')!r}")
    given = [k for k in DESIGNED if t.has(k)]
    if given:
        t.fail(given[0], "cannot be combined with gains = \"design\", which sets it")
    return True


def _control(t: _Table, na: int, m: int, touching: tuple[bool, ...], design_period: float | None = None) -> Control:
    """[control]; with ``design_period`` (gains = "design") K1 ... K4 and KI by the design rule for
    that control period, the feedforward on unless the file says otherwise, and K3's floor and
    K5 left to the model (K5 empty until :func:`runtime.design.designed`)."""
    Q1 = _Q1(t, 2 * na)
    if not np.allclose(Q1, Q1.T, rtol=0, atol=1e-14) or np.linalg.eigvalsh(Q1).min() <= 0:
        t.fail("Q1", "must be symmetric positive definite")
    if design_period is not None:
        rule = rate_gains(design_period)
        K = {k: (getattr(rule, k),) * na for k in ("K1", "K2", "K3", "K4", "KI")}
        K5: tuple[float, ...] = ()
    else:
        K = {k: t.vector(k, na, positive=True) for k in ("K1", "K2", "K3", "K4")}
        K["KI"] = t.vector("KI", na, 0.0, nonnegative=True)
        K5 = t.vector("K5", m, positive=True)
    start_time = t.number("start_time", 0.5, nonnegative=True)
    return Control(
        K1=K["K1"], K2=K["K2"], K3=K["K3"], K4=K["K4"], K5=K5,
        eps=t.vector("eps", 3, positive=True),  # type: ignore[arg-type]
        Q1=Q1, rho=np.vstack([_rho(t, i) for i in range(3)]),
        tau_max=t.vector("tau_max", na + m, 0.0, nonnegative=True),
        start_time=start_time,
        KI=K["KI"],
        feedforward=t.boolean("feedforward", design_period is not None),
        friction=_friction_compensation(t, touching),
        start_torque=_start_torque(t, start_time),
    )


def _start_torque(t: _Table, start_time: float) -> StartTorque:
    start = t.choice("start_torque", StartTorque, "model")
    if start is StartTorque.HELD and start_time == 0:
        t.fail("start_torque", "= \"held\" needs start_time > 0: the held torque fades into the law over it")
    return start


def _estimator(t: _Table) -> Estimator:
    e = Estimator(omega=t.number("bandwidth", positive=True), zeta=t.number("zeta", 1.0, positive=True),
                  model=t.boolean("model", True))
    t.done()
    return e


def _sensor(t: _Table, key: str, angle: bool, period: float) -> Sensor | None:
    """[sensors.<key>]; angles take ``counts_per_rev``, other signals a ``resolution`` in their units."""
    if t.raw(key, {}) == "none":
        if key not in ("dq", "dtheta"):
            t.fail(key, "only a velocity sensor (dq, dtheta) can be \"none\"")
        return None
    s = t.table(key, {})
    if angle:
        counts = s.integer("counts_per_rev", 0, minimum=0, maximum=2**53)
        quantum = 2 * math.pi / counts if counts else 0.0
    else:
        quantum = s.number("resolution", 0.0, nonnegative=True)
    sensor = Sensor(quantum=quantum, noise=s.number("noise", 0.0, nonnegative=True),
                    bias=s.number("bias", 0.0), delay=s.integer("delay", 0, minimum=0))
    if sensor.delay > MAX_DELAY:
        s.fail("delay", f"must be at most {MAX_DELAY} samples ({MAX_DELAY * period:g} s), got {sensor.delay}")
    s.done()
    return sensor


def _sensors(t: _Table, period: float) -> Sensors:
    sensors = Sensors(seed=t.integer("seed", 0, minimum=0, maximum=SEED_MAX),
                      q=_sensor(t, "q", True, period), dq=_sensor(t, "dq", False, period),
                      theta=_sensor(t, "theta", True, period), dtheta=_sensor(t, "dtheta", False, period),
                      lam=_sensor(t, "lambda", False, period))
    t.done()
    return sensors


def _actuators(t: _Table, n: int, efforts: tuple[float | None, ...] = ()) -> Actuators:
    """[actuators]; without ``tau_max``, a URDF's ``efforts`` limit the torques (None or 0: no limit)."""
    def limits(key: str, default: Any = 0.0) -> tuple[float, ...]:
        return tuple(v if v > 0 else math.inf for v in t.vector(key, n, default, nonnegative=True))

    a = Actuators(tau_max=limits("tau_max", [e or 0.0 for e in efforts] if efforts else 0.0),
                  rate_max=limits("rate_max"), lag=t.vector("lag", n, 0.0, nonnegative=True))
    t.done()
    return a


def _targets(t: _Table, approach: bool) -> Targets:
    d = Targets()
    if t.has("impact_force_max") and not approach:
        t.fail("impact_force_max", "bounds the impact of a task with [reference.approach] only")
    tg = Targets(position_error_max=t.number("position_error_max", d.position_error_max, positive=True),
                 force_error_rms_relative=t.number("force_error_rms_relative", d.force_error_rms_relative,
                                                   positive=True),
                 constraint_residual_max=t.number("constraint_residual_max", d.constraint_residual_max,
                                                  positive=True),
                 tau_max=t.number("tau_max", 0.0, nonnegative=True) or math.inf,
                 lambda_min=t.number("lambda_min", d.lambda_min) if t.has("lambda_min") else d.lambda_min,
                 impact_force_max=(t.number("impact_force_max", None, positive=True) if t.has("impact_force_max")
                                   else d.impact_force_max),
                 pass_rate=t.number("pass_rate", d.pass_rate, positive=True))
    if tg.pass_rate > 1:
        t.fail("pass_rate", f"must be a fraction in (0, 1], got {tg.pass_rate!r}")
    t.done()
    return tg


def _force(t: _Table, m: int, design_period: float | None = None) -> PID | StateSpace:
    """[force]; with ``design_period`` (gains = "design") a PID whose kp, ki and kd the design rule
    sets from the model (:func:`runtime.design.designed`): the table may then be left out, or give
    only ``tf`` and ``discretization``."""
    if design_period is not None:
        if t.raw("type", "pid") != "pid":
            t.fail("type", f"must be 'pid' with gains = \"design\", got {t.raw('type')!r}")
        given = [k for k in ("kp", "ki", "kd", "settling_time") if t.has(k)]
        if given:
            t.fail(given[0], "cannot be combined with [control] gains = \"design\", which sets the force PID")
        pid = PID(kp=None, ki=None, kd=None,
                  tf=t.vector("tf", m, float(f"{FILTER_PERIODS * design_period:.12g}"), positive=True),
                  settling_time=None, pole_ratio=5.0,
                  discretization=t.choice("discretization", Discretization, "tustin"))
        t.done()
        return pid
    kind = t.raw("type")
    if kind == "pid":
        gains = {k: t.vector(k, m, None) if t.has(k) else None for k in ("kp", "ki", "kd")}
        settling = t.number("settling_time", None, positive=True) if t.has("settling_time") else None
        given = [k for k, v in gains.items() if v is not None]
        if settling is None and len(given) != 3:
            t.fail("settling_time", "is needed unless kp, ki and kd are all given")
        if settling is not None and given:
            t.fail(given[0], "cannot be combined with settling_time (which tunes it)")
        pid = PID(kp=gains["kp"], ki=gains["ki"], kd=gains["kd"],
                  tf=t.vector("tf", m, positive=True), settling_time=settling,
                  pole_ratio=t.number("pole_ratio", 5.0, positive=True),
                  discretization=t.choice("discretization", Discretization, "tustin"))
        t.done()
        return pid
    if kind == "state_space":
        A = np.array(t.raw("A"), dtype=float, ndmin=2)
        nxc = A.shape[0]
        ss = StateSpace(A=t.matrix("A", nxc, nxc), B=t.matrix("B", nxc, m),
                        C=t.matrix("C", m, nxc), D=t.matrix("D", m, m))
        t.done()
        return ss
    t.fail("type", f"must be 'pid' or 'state_space', got {kind!r}")
    raise AssertionError


def _reference(t: _Table, alpha: tuple[int, ...] | None, n: int,
               m: int) -> tuple[tuple[Sinusoid, ...], tuple[PiecewiseLinear, ...]]:
    """q^d for the alpha joints, or (``alpha`` None: sigma is auto) for any n - m joints."""
    qs = t.raw("q")
    which = "position joint" if alpha is not None else "driving joint (sigma is auto: any n - m joints)"
    if not isinstance(qs, list) or len(qs) != n - m:
        t.fail("q", f"must be a list of {n - m} tables, one per {which}")
    q_d = []
    for i, raw in enumerate(qs):
        s = _Table(raw, t.path, f"reference.q[{i}]")
        j = s.integer("joint", minimum=1) - 1
        if alpha is not None and j not in alpha:
            s.fail("joint", f"must be a position-controlled joint {[a + 1 for a in alpha]}, got {j + 1}")
        if j >= n:
            s.fail("joint", f"must be a joint in 1..{n}, got {j + 1}")
        # No silent zero amplitude or frequency: a constant reference says amplitude = 0.
        q_d.append(Sinusoid(joint=j, offset=s.number("offset"), amplitude=s.number("amplitude"),
                            omega=s.number("omega"), phase=s.number("phase", 0.0)))
        s.done()
    if len({s.joint for s in q_d}) != len(q_d):
        t.fail("q", f"names joint {[s.joint + 1 for s in q_d]} more than once; give each {which} once")
    q_d.sort(key=lambda s: s.joint)
    ls = t.raw("lambda")
    if not isinstance(ls, list) or len(ls) != m:
        t.fail("lambda", f"must be a list of {m} tables, one per constraint")
    lam_d = []
    for i, raw in enumerate(ls):
        s = _Table(raw, t.path, f"reference.lambda[{i}]")
        times = s.raw("t")
        values = s.raw("value")
        if not isinstance(times, list) or not isinstance(values, list) or len(times) != len(values) or not times:
            s.fail("t", "t and value must be lists of equal, non-zero length")
        tt = tuple(s.number("t", value=x) for x in times)
        if any(b <= a for a, b in zip(tt, tt[1:])):
            s.fail("t", f"must be strictly increasing, got {list(tt)}")
        vv = tuple(s.number("value", value=x) for x in values)
        if min(vv) <= 0:
            s.fail("value", f"must be > 0 at every knot (a wall can only push), got {list(vv)}")
        lam_d.append(PiecewiseLinear(t=tt, value=vv))
        s.done()
    return tuple(q_d), tuple(lam_d)


DRIVE_NOISE = 0.05  # N m: the simulated drives' own torque noise in an experiment, unless torque_noise says


def _excitation(t: _Table, n: int) -> Excitation:
    """[reference] excitation: an exciting trajectory inline, or the file (relative to the config)
    that gives one (:func:`excitation_file`). It is the whole reference."""
    others = [k for k in t.data if k != "excitation"]
    if others:
        t.fail(others[0], "cannot be combined with excitation: an identification experiment runs its "
                          "trajectory in free space, with no position or force task")
    raw = t.raw("excitation")
    if not isinstance(raw, str):
        return excitation_table(t.table("excitation"), n)
    path = t.path.parent / raw
    if not path.is_file():
        t.fail("excitation", f"{raw!r} (relative to the config) is not a file")
    return excitation_file(path, n, raw)


def excitation_file(path: Path, n: int, name: str | None = None) -> Excitation:
    """The [reference] excitation of an exciting trajectory's file, as ``fjr excite`` writes it.

    Raises
    ------
    ConfigError
        With a one-line message naming the file and the key.
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read it: {exc.strerror}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{Path(path).name}: not a valid TOML file: {exc}") from None
    outer = _Table(data, Path(path), "")
    inner = outer.table("reference")
    excitation = excitation_table(inner.table("excitation"), n, str(path) if name is None else name)
    inner.done()
    outer.done()
    return excitation


def excitation_table(e: _Table, n: int, file: str | None = None) -> Excitation:
    """One excitation table: period, repeats, joints (q0, a, b each) and torque_noise."""
    rows = e.raw("joints")
    if not isinstance(rows, list) or len(rows) != n:
        e.fail("joints", f"must be a list of {n} tables, one per joint, each with q0, a and b")
    q0, a, b = [], [], []
    for i, raw in enumerate(rows):
        j = _Table(raw, e.path, f"{e.where}.joints[{i}]")
        q0.append(j.number("q0"))
        for key, out in (("a", a), ("b", b)):
            v = j.raw(key)
            if not isinstance(v, list) or not v:
                j.fail(key, f"must be a non-empty list of numbers (one per harmonic), got {v!r}")
            out.append(tuple(j.number(key, value=x) for x in v))
        if len(a[-1]) != len(b[-1]):
            j.fail("b", f"must have as many harmonics as a ({len(a[-1])}), got {len(b[-1])}")
        j.done()
    if len({len(r) for r in a}) != 1:
        e.fail("joints", f"must give every joint the same number of harmonics, got {[len(r) for r in a]}")
    excitation = Excitation(period=e.number("period", positive=True), repeats=e.integer("repeats", minimum=1),
                            q0=tuple(q0), a=tuple(a), b=tuple(b), file=file,
                            torque_noise=e.vector("torque_noise", n, DRIVE_NOISE, nonnegative=True))
    e.done()
    return excitation


def _approach(t: _Table, free: _Table, control: Control, n: int, lambda_d: tuple[PiecewiseLinear, ...],
              touching: tuple[bool, ...], contact: tuple[SurfaceContact, ...]) -> Approach:
    """[reference.approach], and the free-space law's gains in [control.free]."""
    if not all(touching) or not contact or not all(c.compliant for c in contact):
        t.fail("", 'needs every surface compliant (contact = "compliant" in [plant]): a rigid one holds the '
                   "tool on it from the first sample, and an orientation has nothing to approach")
    if control.start_time <= 0:
        t.fail("", "needs [control] start_time > 0: the constrained law takes over over that time, bumplessly")
    lam0 = [p.value[0] for p in lambda_d]
    approach = Approach(
        distance=t.number("distance", positive=True), speed=t.number("speed", positive=True),
        hold=t.number("hold", control.start_time, nonnegative=True),
        threshold=t.vector("threshold", len(lam0), [0.2 * v for v in lam0], positive=True),
        debounce=t.integer("debounce", 5, minimum=1),
        K1=free.vector("K1", n, positive=True), K2=free.vector("K2", n, positive=True),
        K3=free.vector("K3", n, positive=True), K4=free.vector("K4", n, positive=True),
        Q1=_Q1(free, 2 * n), eps=free.vector("eps", 3, positive=True),  # type: ignore[arg-type]
        rho=np.vstack([_rho(free, i) for i in range(3)]), KI=free.vector("KI", n, 0.0, nonnegative=True))
    if not np.allclose(approach.Q1, approach.Q1.T, rtol=0, atol=1e-14) or np.linalg.eigvalsh(approach.Q1).min() <= 0:
        free.fail("Q1", "must be symmetric positive definite")
    t.done()
    free.done()
    return approach


def _simulation(t: _Table) -> Simulation:
    sim = Simulation(
        t_end=t.number("t_end", positive=True),
        control_period=t.number("control_period", 1e-4, positive=True),
        substeps=t.integer("substeps", 1, minimum=1),
        baumgarte=t.vector("baumgarte", 2, [20.0, 20.0]),  # type: ignore[arg-type]
        metrics_from=t.number("metrics_from", 3.0, nonnegative=True),
        contact_lost=t.choice("contact_lost", ContactLost, "stop"),
    )
    if sim.baumgarte[0] < 0:
        t.fail("baumgarte", f"damping must be >= 0, got {sim.baumgarte[0]!r}")
    ratio = sim.t_end / sim.control_period
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        t.fail("t_end", f"must be a whole number of control periods ({sim.control_period!r}), got {sim.t_end!r}")
    if sim.metrics_from >= sim.t_end:
        t.fail("metrics_from", f"must be before t_end={sim.t_end!r}, got {sim.metrics_from!r}")
    if (sim.t_end - sim.metrics_from) / sim.control_period < MIN_MEASURED_SAMPLES:
        t.fail("t_end", f"= {sim.t_end!r} leaves fewer than {MIN_MEASURED_SAMPLES} samples after metrics_from = "
                        f"{sim.metrics_from!r}: the targets would measure nothing")
    t.done()
    return sim


def _centre_of_mass_on_link(t: _Table, key: str, lc: float, length: float) -> None:
    """A link's centre of mass lies on the link: 0 <= lc <= l."""
    if lc > length:
        t.fail(key, f"must be within the link, 0 <= lc <= l = {length!r}, got {lc!r}")


def _contact(t: _Table, touches: bool) -> SurfaceContact:
    """A surface's contact keys (:data:`CONTACT_KEYS`); none given is the rigid, frictionless default."""
    if not touches:
        given = [k for k in CONTACT_KEYS if t.has(k)]
        if given:
            t.fail(given[0], "is for a surface the tool touches: this one holds an orientation, which can "
                             "be neither compliant nor rub")
        return SurfaceContact()
    compliant = t.choice("contact", ContactKind, "rigid") is ContactKind.COMPLIANT
    for key in ("stiffness", "damping", "damping_model", "stiffness_range"):
        if not compliant and t.has(key):
            t.fail(key, 'is for contact = "compliant" only (this surface is rigid)')
    friction = any(t.has(k) for k in _FRICTION_KEYS)
    if t.has("mu_range") and not t.has("mu"):
        t.fail("mu_range", "draws mu around a surface's mu: set mu too (the value a single run uses)")
    for key in ("v_stribeck", "v_smooth"):
        if not friction and t.has(key):
            t.fail(key, f"shapes friction, and none is given: set one of {list(_FRICTION_KEYS)}")
    mu = t.number("mu", 0.0, nonnegative=True)
    mu_static = t.number("mu_static", mu, nonnegative=True)
    if mu_static < mu:
        t.fail("mu_static", f"must be >= mu = {mu!r} (static friction is at least the kinetic), got {mu_static!r}")
    stiffness = t.number("stiffness", positive=True) if compliant else 0.0
    return SurfaceContact(
        compliant=compliant,
        stiffness=stiffness,
        # No default: an undamped spring (damping = 0) is a choice, and one the force loop excites.
        damping=t.number("damping", nonnegative=True) if compliant else 0.0,
        hunt_crossley=compliant and t.choice("damping_model", DampingModel, "kelvin_voigt")
        is DampingModel.HUNT_CROSSLEY,
        friction=friction, mu=mu, mu_static=mu_static,
        v_stribeck=t.number("v_stribeck", 0.01, positive=True),
        viscous=t.number("viscous", 0.0, nonnegative=True),
        v_smooth=t.number("v_smooth", 1e-3, positive=True),
        mu_range=_range(t, "mu_range", mu, positive=False) if t.has("mu_range") else None,
        stiffness_range=_range(t, "stiffness_range", stiffness, positive=True) if t.has("stiffness_range") else None)


def _range(t: _Table, key: str, value: float, positive: bool) -> tuple[float, float]:
    """[lowest, highest], ordered, around the key's own ``value``."""
    lo, hi = t.vector(key, 2, positive=positive, nonnegative=not positive, broadcast=False)
    if not lo <= value <= hi:
        t.fail(key, f"must be [lowest, highest] around the value {value!r}, got {[lo, hi]!r}")
    return lo, hi


def _surfaces(t: _Table, rows: list, catalogue: dict,
              values: dict[str, float]) -> tuple[list[str], list[SurfaceContact]]:
    """The ``type`` of each [plant] surface, its parameters read into ``values`` as s<k>_<param>,
    and its contact (:func:`_contact`), once per constraint row it adds."""
    kinds, contacts = [], []
    for k, row in enumerate(rows, 1):
        r = _Table(row, t.path, f"{t.where}.surfaces[{k - 1}]")
        kind = r.raw("type")
        if kind not in catalogue:
            r.fail("type", f"must be one of {sorted(catalogue)}, got {kind!r}")
        for p in catalogue[kind].params:
            values[f"s{k}_{p}"] = r.number(p, positive=p == "r")
        contacts += [_contact(r, catalogue[kind].touches)] * getattr(catalogue[kind], "rows", 1)
        r.done()
        kinds.append(kind)
    return kinds, contacts


def _shaped_plant(t: _Table, family: Family) -> _Plant:
    """[plant] of a chain built from its links (planar): g, and lists of links, joints and surfaces."""
    links, joints, surfaces = (t.raw(k) for k in ("links", "joints", "surfaces"))
    for key, v in (("links", links), ("joints", joints), ("surfaces", surfaces)):
        if not isinstance(v, list) or not v:
            t.fail(key, "must be a non-empty list of tables")
    if len(joints) != len(links):
        t.fail("joints", f"must have one entry per link ({len(links)}), got {len(joints)}")
    n = len(links)
    values: dict[str, float] = {"g": t.number("g", nonnegative=True)}  # 0: a horizontal plane
    for key, rows, names in (("links", links, LINK_PARAMS), ("joints", joints, JOINT_PARAMS)):
        for j, row in enumerate(rows, 1):
            r = _Table(row, t.path, f"{t.where}.{key}[{j - 1}]")
            for p in names:
                # link friction may be zero; everything else is a physical size
                values[f"{p}{j}"] = r.number(p, positive=p != "c", nonnegative=True)
            if key == "links":
                _centre_of_mass_on_link(r, "lc", values[f"lc{j}"], values[f"l{j}"])
            r.done()
    kinds, contacts = _surfaces(t, surfaces, SURFACES, values)
    if len(kinds) >= n:
        t.fail("surfaces", f"need fewer constraints than joints (m < n = {n}), got {len(kinds)}")
    t.done()
    robot = family.build(n, tuple(kinds), None)
    return _Plant(robot, tuple(kinds), tuple(values[k] for k in robot.param_names), None, tuple(contacts))


def _text(t: _Table, key: str) -> str:
    v = t.raw(key)
    if not isinstance(v, str) or not v:
        t.fail(key, f"must be a non-empty string, got {v!r}")
    return v


def _tool_body(t: _Table) -> ToolBody:
    """[plant.tool_body]: a tool's mass, centre of mass and principal inertias, along the tool frame."""
    com, inertia = t.vector("com", 3, broadcast=False), t.vector("inertia", 3, positive=True)
    body = ToolBody(mass=t.number("mass", positive=True), com=com, inertia=inertia)  # type: ignore[arg-type]
    small, middle, large = sorted(body.inertia)
    if large > small + middle:
        t.fail("inertia", f"{list(body.inertia)} breaks the triangle inequality: no rigid body has these moments")
    t.done()
    return body


def _urdf_plant(t: _Table, family: Family) -> _Plant:
    """[plant] of a URDF arm: the file (relative to the config), the tool frame, a table per joint
    (its URDF name, and c, k, t, f), the locked joints' values, g, the payload, the surfaces, and
    the tool mounted on the tool frame: its contact point ``tcp`` and its body ``tool_body``.
    A joint's link friction ``c`` defaults to its URDF ``<dynamics damping>``."""
    rel = _text(t, "urdf")
    try:
        urdf = (t.path.parent / rel).read_text()
    except OSError as exc:
        t.fail("urdf", f"cannot read {rel!r} (relative to the config): {exc.strerror}")
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        t.fail("urdf", f"{rel}: not valid XML: {exc}")
    moving, mimicking = movable(root), mimics(root)
    try:
        limits_of = {lim.name: lim for lim in joint_limits(urdf, tuple(moving))}
    except ValueError as exc:  # a <limit> or <dynamics> value that is no number
        t.fail("urdf", f"{rel}: {exc}")
    tool = _text(t, "tool")
    tcp = t.vector("tcp", 3, [0.0, 0.0, 0.0], broadcast=False)
    tool_body = _tool_body(t.table("tool_body")) if t.has("tool_body") else None
    joints = t.raw("joints")
    if not isinstance(joints, list) or not joints:
        t.fail("joints", "must be a non-empty list of tables")
    values: dict[str, float] = {"g": t.number("g", nonnegative=True),
                                "payload": t.number("payload", 0.0, nonnegative=True)}
    names, notes = [], []
    for j, row in enumerate(joints, 1):
        r = _Table(row, t.path, f"{t.where}.joints[{j - 1}]")
        names.append(_text(r, "name"))
        if names[-1] not in moving:
            close = did_you_mean(names[-1], moving)
            r.fail("name", f"{names[-1]!r} is not among the movable joints of {rel}"
                   + (f" (did you mean {close!r}?)" if close else "") + f"; its movable joints: {moving}")
        if names[-1] in mimicking:
            r.fail("name", f"{names[-1]!r} mimics {mimicking[names[-1]]!r} in {rel}, and the law drives each joint "
                   f"on its own: lock it instead ([plant] locked = {{ {names[-1]} = 0.0 }})")
        damping = limits_of[names[-1]].damping
        for p in URDF_JOINT_PARAMS:
            if p == "c" and not r.has("c") and damping is not None:
                values[f"c{j}"] = damping
                notes.append(f"c{j} = {damping:g} N m s/rad from the URDF's <dynamics damping>")
                continue
            values[f"{p}{j}"] = r.number(p, positive=p != "c", nonnegative=True)
        r.done()
    locked_t = t.table("locked", {})
    locked = tuple((k, locked_t.number(k)) for k in sorted(locked_t.data))
    locked_t.done()
    surfaces = t.raw("surfaces")
    if not isinstance(surfaces, list) or not surfaces:
        t.fail("surfaces", "must be a non-empty list of tables")
    kinds, contacts = _surfaces(t, surfaces, URDF_SURFACES, values)
    t.done()
    # The model hash reads only what the dynamics read: a limit or a damping edited rebuilds nothing.
    arm = Arm(name=Path(rel).stem, urdf=dynamics_only(urdf), joints=tuple(names), tool=tool, locked=locked,
              tool_body=tool_body, tcp=tcp)  # type: ignore[arg-type]
    try:
        robot = family.build(0, tuple(kinds), arm)
    except (ValueError, KeyError, RuntimeError) as exc:  # adam's and ours: a frame or joint the URDF lacks
        t.fail("urdf", f"{rel}: {exc}")
    # The build has checked that every locked joint is one of the URDF's movable joints.
    for name, value in locked:
        lim = limits_of[name]
        if not _within(value, lim):
            t.fail("locked", f"{name} = {value!r} is beyond the URDF's limits [{lim.lower}, {lim.upper}]")
    limits = tuple(limits_of[name] for name in names)
    return _Plant(robot, tuple(kinds), tuple(values[k] for k in robot.param_names), arm, tuple(contacts),
                  limits, tuple(notes))


def _within(value: float, lim: JointLimits) -> bool:
    return (lim.lower is None or value >= lim.lower) and (lim.upper is None or value <= lim.upper)


def _fixed_plant(t: _Table, family: Family) -> _Plant:
    """[plant] of a fixed robot: one number per parameter (link friction may be zero), and its
    surface's contact in an optional [plant.wall] table."""
    robot = family.build(0, (), None)
    plant = tuple(t.number(k, positive=k not in robot.link_friction, nonnegative=True) for k in robot.param_names)
    values = dict(zip(robot.param_names, plant))
    for j in range(1, robot.n + 1):
        if f"lc{j}" in values and f"l{j}" in values:
            _centre_of_mass_on_link(t, f"lc{j}", values[f"lc{j}"], values[f"l{j}"])
    contacts = ()
    if t.has("wall"):
        w = t.table("wall")
        contacts = (_contact(w, True),) * robot.m
        w.done()
    t.done()
    return _Plant(robot, (), plant, None, contacts)


class _Plant(NamedTuple):
    """What a [plant] reader returns: the robot, its surfaces, the plant's parameter values, the
    URDF arm, the contact per row, and a URDF's joint limits and what was taken from it (notes)."""

    robot: Robot
    surfaces: tuple[str, ...]
    plant: tuple[float, ...]
    arm: Arm | None
    contact: tuple[SurfaceContact, ...]
    limits: tuple[JointLimits, ...] = ()
    notes: tuple[str, ...] = ()


class _Model(NamedTuple):
    """What [model] says: a mismatch and its seed, or explicit values with their box and file."""

    mismatch: float
    seed: int
    values: tuple[float, ...] | None = None
    box: Box | None = None
    file: str | None = None
    inertials: tuple[tuple[str, Inertial], ...] = ()  # a URDF arm's model's own link inertials


_MISMATCH_KEYS = ("mismatch", "seed")
# What an explicit [model] takes from [plant] where it gives none: the arm and the task's surfaces.
_SHARED_KEYS = ("urdf", "tool", "tcp", "tool_body", "locked", "surfaces")


def _model_table(top: _Table) -> _Table:
    """[model], or the [model] of the file ``model = "..."`` names (relative to the config)."""
    raw = top.raw("model")
    if not isinstance(raw, str):
        return top.table("model")
    path = top.path.parent / raw
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        top.fail("model", f"cannot read {raw!r} (relative to the config): {exc.strerror}")
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        top.fail("model", f"{raw}: not a valid TOML file: {exc}")
    outer = _Table(data, path, "")
    t = outer.table("model")
    outer.done()
    if all(k in _MISMATCH_KEYS for k in t.data):
        t.fail("", "a model file gives the model's values (the keys of [plant]), not a mismatch")
    return t


def _model(top: _Table, reader, family: Family, plant_data: dict, plant: _Plant) -> _Model:
    """[model]: ``mismatch`` and ``seed`` (the plant's values perturbed), or the model's own values
    under [plant]'s keys, the arm and surfaces [plant]'s unless given, with an optional ``box``."""
    t = _model_table(top)
    # Explicit once it names a key of [plant] (or a box); otherwise a mismatch, whose typos get
    # their did-you-mean.
    if not any(k in plant_data or k in ("box", "inertials") for k in t.data):
        mismatch = t.number("mismatch", nonnegative=True)
        if mismatch >= 1:
            t.fail("mismatch", f"must be < 1 (a fraction), got {mismatch!r}")
        seed = t.integer("seed", minimum=0, maximum=SEED_MAX)
        t.done()
        return _Model(mismatch, seed)
    if t.has("seed"):
        t.fail("seed", "draws the signs of mismatch, and this [model] gives its own values: drop it")
    if t.number("mismatch", 0.0) != 0:
        t.fail("mismatch", "perturbs [plant]'s values, and this [model] gives its own: drop it, or set it to 0")
    given = {k: v for k, v in t.data.items() if k not in ("mismatch", "box", "inertials")}
    for key in _SHARED_KEYS:
        if key not in given and key in plant_data:
            given[key] = plant_data[key]
            if key == "urdf" and t.path != top.path:  # [plant]'s path is relative to the config
                given[key] = str((top.path.parent / plant_data[key]).resolve())
    rows = given.get("joints")
    if plant.arm is not None and isinstance(rows, list):
        names = [row.get("name") if isinstance(row, dict) else row for row in rows]
        if names != list(plant.arm.joints):
            t.fail("joints", f"must name [plant]'s joints in its order, {list(plant.arm.joints)}: the model is of "
                             f"the same arm, got {names}")
    read = reader(_Table(given, t.path, "model"), family)
    if read.robot.param_names != plant.robot.param_names or read.surfaces != plant.surfaces:
        t.fail("surfaces", f"must be of [plant]'s kinds {list(plant.surfaces)}: the model is of the same task, "
                           f"got {list(read.surfaces)}")
    if read.arm != plant.arm:
        t.fail(next((k for k in _SHARED_KEYS[:5] if k in t.data), "urdf"),
               "must be [plant]'s: the model is of the same arm")
    if ("surfaces" in t.data or "wall" in t.data) and not all(c.ideal for c in read.contact):
        t.fail("surfaces" if "surfaces" in t.data else "wall",
               "gives contact (stiffness, friction): that is the true surface's, in [plant]; the model is rigid")
    box = _box(t, read.plant, plant.robot) if t.has("box") else None
    inertials = _inertials(t.table("inertials"), plant.arm) if t.has("inertials") else ()
    if inertials:
        try:
            # Built once here, so that a link the URDF lacks is named now, not at the first run.
            family.build(0, plant.surfaces, dataclasses.replace(plant.arm, urdf=with_inertials(plant.arm.urdf,
                                                                                                inertials)))
        except ValueError as exc:
            t.fail("inertials", f"{plant.arm.name}.urdf {exc}")
    return _Model(0.0, 0, read.plant, box, t.path.name if t.path != top.path else None, inertials)


def _inertials(t: _Table, arm: Arm | None) -> tuple[tuple[str, Inertial], ...]:
    """[model.inertials]: per URDF link, the model's own ``mass`` (kg), ``com`` (m, in the link frame)
    and ``inertia`` ([ixx, ixy, ixz, iyy, iyz, izz], kg m^2, about the centre of mass in the URDF's
    inertial frame), each in place of the URDF's, for the law's arm (:class:`codegen.spec.Structure`)."""
    if arm is None:
        t.fail("", "overrides a URDF arm's link inertials; this robot's links are parameters under [plant]'s keys")
    links = []
    for name in sorted(t.data):
        r = t.table(name)
        given = [r.raw(k, None) for k in ("mass", "com", "inertia")]
        r.done()  # first: a typo gets its hint, not "give mass"
        if all(v is None for v in given):
            r.fail("", "must give mass, com or inertia")
        inertia = r.vector("inertia", 6, None, broadcast=False) if r.has("inertia") else None
        if inertia is not None:
            ixx, ixy, ixz, iyy, iyz, izz = inertia
            eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
            # A rigid body's principal moments are positive and each at most the sum of the other two.
            if eig.min() <= 0 or 2 * eig.max() > eig.sum() * (1 + 1e-9):
                r.fail("inertia", f"is not a rigid body's (principal moments {np.round(eig, 9).tolist()}: each > 0 "
                                  "and at most the sum of the other two)")
        links.append((name, Inertial(mass=r.number("mass", positive=True) if r.has("mass") else None,
                                     com=r.vector("com", 3, broadcast=False) if r.has("com") else None,  # type: ignore[arg-type]
                                     inertia=inertia)))  # type: ignore[arg-type]
    return tuple(links)


_SURFACE_PARAM = re.compile(r"s\d+_")  # s<k>_<param>: a surface's coordinates, of any sign
_MAY_BE_ZERO = ("g", "payload")  # beside the link friction: a horizontal plane, no payload


def _percent(t: _Table, key: str, text: str) -> float:
    """A relative width, "10 %" or "10%", as a fraction."""
    number = text.strip().removesuffix("%")
    try:
        fraction = float(number) / 100
    except ValueError:
        fraction = math.nan
    if not text.strip().endswith("%") or not math.isfinite(fraction) or fraction < 0:
        t.fail(key, f"must be a relative width such as \"10 %\", a half-width or [lowest, highest], got {text!r}")
    return fraction


def _box(t: _Table, values: tuple[float, ...], robot: Robot) -> Box:
    """[model] box: per parameter an absolute half-width (a number), a relative one ("5 %") or
    [lowest, highest] around the model's value; one relative width alone boxes every uncertain
    parameter. A parameter the box does not name is known exactly."""
    raw = t.raw("box")
    value = dict(zip(robot.param_names, values))
    if isinstance(raw, str):
        raw = {k: raw for k in robot.uncertain}
    if not isinstance(raw, dict) or not raw:
        t.fail("box", f"must be a relative width for every uncertain parameter (\"10 %\") or a table of "
                      f"parameters, got {raw!r}")
    lower, upper = dict(value), dict(value)
    for name, spec in raw.items():
        key = f"box.{name}"
        if name not in value:
            close = did_you_mean(name, list(robot.param_names))
            t.fail(key, "is not a parameter of this robot" + (f" (did you mean '{close}'?)" if close else "")
                   + f"; its parameters: {list(robot.param_names)}")
        v = value[name]
        if isinstance(spec, str):
            half = abs(v) * _percent(t, key, spec)
            lo, hi = v - half, v + half
        elif isinstance(spec, list):
            if len(spec) != 2:
                t.fail(key, f"must be [lowest, highest], got {spec!r}")
            lo, hi = (t.number(key, value=x) for x in spec)
            if not lo <= v <= hi:
                t.fail(key, f"= {[lo, hi]!r} excludes the model's value {name} = {v!r}")
        else:
            half = t.number(key, value=spec, nonnegative=True)
            lo, hi = v - half, v + half
        # A physical size keeps its sign across the box; a surface's coordinates may take any.
        strict = name not in (*robot.link_friction, *_MAY_BE_ZERO)
        if not _SURFACE_PARAM.match(name) and (lo < 0 or strict and lo <= 0):
            t.fail(key, f"reaches {lo:.6g}: {name} is a physical size and must stay {'> 0' if strict else '>= 0'}")
        lower[name], upper[name] = lo, hi
    return Box(tuple(lower[k] for k in robot.param_names), tuple(upper[k] for k in robot.param_names))


def touching_rows(family: Family, surfaces: tuple[str, ...], m: int) -> tuple[bool, ...]:
    """Per constraint row, whether it puts the tool on a surface (not an orientation)."""
    if not family.shaped:
        return (True,) * m  # a fixed robot's one surface, the paper arm's wall
    catalogue = URDF_SURFACES if family.name == "urdf" else SURFACES
    return tuple(catalogue[k].touches for k in surfaces for _ in range(getattr(catalogue[k], "rows", 1)))


def parse(data: dict, path: Path) -> Config:
    """Validate a parsed TOML document; see :func:`load_config`."""
    top = _Table(data, path, "")
    name = top.raw("robot")
    family = FAMILIES.get(name) if isinstance(name, str) else None
    if family is None:
        top.fail("robot", f"must be one of {sorted(FAMILIES)}, got {name!r}")
    reader = _urdf_plant if family.name == "urdf" else _shaped_plant if family.shaped else _fixed_plant
    robot, surfaces, plant, arm, contact, limits, notes = reader(top.table("plant"), family)
    n, m = robot.n, robot.m

    model = _model(top, reader, family, top.data["plant"], _Plant(robot, surfaces, plant, arm, contact))

    ctrl_t = top.table("control")
    sigma_auto = ctrl_t.raw("sigma") == "auto"
    if isinstance(ctrl_t.raw("sigma"), str) and not sigma_auto:
        ctrl_t.fail("sigma", f"must be a list of {m} joint indices (1-based) or \"auto\", got {ctrl_t.raw('sigma')!r}")
    sigma = None if sigma_auto else _joints(ctrl_t, "sigma", n, m)
    touching = touching_rows(family, surfaces, m)
    sim = _simulation(top.table("simulation"))
    design = _gains_design(ctrl_t)
    control = _control(ctrl_t, n - m, m, touching, sim.control_period if design else None)

    free_t = ctrl_t.table("free", {})  # read with [reference.approach] below
    ctrl_t.done()
    guards = _guards(top.table("guards", {}))
    baseline = _baseline(top.table("baseline", {}))
    force = _force(top.table("force", {}) if design else top.table("force"), m,
                   sim.control_period if design else None)
    alpha = None if sigma is None else tuple(j for j in range(n) if j not in sigma)
    ref_t = top.table("reference")
    excitation = _excitation(ref_t, n) if ref_t.has("excitation") else None
    q_d, lam_d = ((), ()) if excitation else _reference(ref_t, alpha, n, m)
    approach = (_approach(ref_t.table("approach"), free_t, control, n, lam_d, touching, contact)
                if ref_t.has("approach") else None)
    if design and approach is not None:
        ctrl_t.fail("gains", "= \"design\" designs at a start in contact; a task with [reference.approach] "
                    "starts in free space: give its gains")
    if approach is None and free_t.data and excitation is None:
        ctrl_t.fail("free", "sets the free-space law's gains, for a task with [reference.approach] only")
    ref_t.done()

    init_t = top.table("initial")
    q_sigma_guess = init_t.vector("q_sigma_guess", m)
    init_t.done()
    estimator = _estimator(top.table("estimator")) if top.has("estimator") else None
    sensors = _sensors(top.table("sensors", {}), sim.control_period)
    if estimator is None and (sensors.dq is None or sensors.dtheta is None):
        top.fail("sensors", "has no velocity sensor (dq or dtheta = \"none\"): add an [estimator] "
                 "table (bandwidth = ... rad/s) so the controller estimates velocities")
    actuators = None
    if top.has("actuators"):
        act_t = top.table("actuators")
        efforts = tuple(lim.effort for lim in limits)
        if any(efforts) and not act_t.has("tau_max"):
            notes = notes + (f"[actuators] tau_max = {[e or 'none' for e in efforts]} N m from the URDF's "
                             "effort limits",)
        actuators = _actuators(act_t, n, efforts)
    targets = _targets(top.table("targets", {}), approach is not None)
    top.done()
    return Config(path=path, robot=robot, surfaces=surfaces, sigma=sigma, sigma_auto=sigma_auto, plant=plant,
                  mismatch=model.mismatch, seed=model.seed, control=control, guards=guards, force=force, baseline=baseline, q_d=q_d,
                  lambda_d=lam_d, q_sigma_guess=q_sigma_guess, simulation=sim, estimator=estimator,
                  sensors=sensors, actuators=actuators, targets=targets, arm=arm, contact=contact,
                  approach=approach, joint_limits=limits, notes=notes, gains_design=design,
                  model=model.values, box=model.box, model_file=model.file, excitation=excitation,
                  model_inertials=model.inertials)


def load_config(path: str | Path) -> Config:
    """Read and validate a scenario TOML file.

    With ``sigma = "auto"`` the config's ``sigma`` is None: pass it through
    :func:`codegen.selection.choose_sigma` before generating or simulating.

    Raises
    ------
    ConfigError
        With a one-line message naming the file and the key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # TOML is UTF-8; an editor's BOM is accepted
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a config file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path.name}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
                          f"{exc.start}); save it as UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None
    return parse(data, path)

"""Named blocks of the flat vectors that cross the generated C boundary.

A layout is the one place where "entry 7 of p_ctrl is K5" is decided. The
generator writes it into the manifest beside the C code, and the runtime packs
and unpacks arrays from it; neither side repeats the offsets.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import prod


@dataclass(frozen=True)
class Block:
    """A named, column-major block of a flat vector."""

    name: str
    shape: tuple[int, int]
    offset: int

    @property
    def size(self) -> int:
        return prod(self.shape)

    @property
    def stop(self) -> int:
        return self.offset + self.size


@dataclass(frozen=True)
class Layout:
    """An ordered set of blocks filling a flat vector without gaps."""

    blocks: tuple[Block, ...]

    @classmethod
    def of(cls, *named_shapes: tuple[str, tuple[int, int]]) -> "Layout":
        blocks, offset = [], 0
        for name, shape in named_shapes:
            blocks.append(Block(name, shape, offset))
            offset += prod(shape)
        return cls(tuple(blocks))

    @property
    def size(self) -> int:
        return self.blocks[-1].stop if self.blocks else 0

    def __getitem__(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.blocks)

    def named_shapes(self, suffix: str = "") -> list[tuple[str, tuple[int, int]]]:
        """``(name + suffix, shape)`` of each block, to build a layout that embeds this one."""
        return [(b.name + suffix, b.shape) for b in self.blocks]

    def views(self, v):
        """The blocks of the flat vector ``v`` (CasADi or NumPy), as column slices in order."""
        return [v[b.offset:b.stop] for b in self.blocks]

    def to_json(self) -> list[dict]:
        return [{"name": b.name, "shape": list(b.shape), "offset": b.offset} for b in self.blocks]

    @classmethod
    def from_json(cls, rows: list[dict]) -> "Layout":
        return cls(tuple(Block(r["name"], tuple(r["shape"]), r["offset"]) for r in rows))


# Slots of each row of the rho coefficient matrix: rho_i = sum_k c_ik * signal_k.
RHO_SIGNALS = ("const", "r1", "e3", "e4", "dq")
# Which signals each bound may use without a circular definition: theta_d_alpha
# (18) needs rho1 before e3 exists, and beta (22) needs rho2 before e4 exists.
RHO_ALLOWED = (("const", "r1", "dq"), ("const", "r1", "e3", "dq"), RHO_SIGNALS)


# Guard thresholds in p_ctrl, in the order of the values they judge
# (codegen.dynamics.guard_values): |det J_sigma| and |det D| below which the step is
# refused (Assumptions 2 and 3, absolute: 0 is off), |phi_model(q)| above which it is
# refused (0: off), and the two assumptions without their scale (J_sigma_ratio_min,
# D_ratio_min: the ratios of Hadamard's inequality, in [0, 1]).
GUARDS = ("det_J_sigma_min", "det_D_min", "phi_max", "J_sigma_ratio_min", "D_ratio_min")
# What each judges, as messages name it.
GUARD_LABELS = {"det_J_sigma_min": "|det J_sigma|", "det_D_min": "|det D|", "phi_max": "max |phi|",
                "J_sigma_ratio_min": "|det J_sigma| / prod |J_i|", "D_ratio_min": "|det D| / prod |D_ii|"}


def guard_fails(key: str, value: float, threshold: float) -> bool:
    """The generated guards' test (codegen.control.guard_flags) on numbers: a ratio fails unless
    it is at least its threshold (so a NaN one fails), a determinant below its own, phi above."""
    if key == "phi_max":
        return threshold > 0 and value > threshold
    if key.endswith("_ratio_min"):
        return not value >= threshold
    return value < threshold


def guard_text(key: str, value: float, threshold: float) -> str:
    """``|det D| / prod |D_ii| = 3.2e-09 < [guards] D_ratio_min = 1e-06``, the value with as many
    digits as it takes to tell it from the threshold (0.19996 < 0.2, not 0.2 < 0.2)."""
    sign = ">" if key == "phi_max" else "<"
    digits = next((d for d in range(3, 17) if f"{value:.{d}g}" != f"{threshold:.{d}g}"), 17)
    return f"{GUARD_LABELS[key]} = {value:.{digits}g} {sign} [guards] {key} = {threshold:.3g}"


def control_layout(n: int, m: int, n_xc: int, compensation: bool = False, approach: bool = False) -> Layout:
    """Gains, bounds, P1, force-controller matrices, guards and torque limits, in p_ctrl order;
    then, for a law with friction compensation, the model's friction per constraint row
    (``mu_hat``, and ``v_smooth_hat``, the slip speed below which its sign is smoothed) and
    ``slip_measured`` (1: the slip from the velocity the law uses, 0: from the reference's) and
    ``lambda_filter`` (s, the time constant of the low pass on lambda; 0: none); then,
    for a task that starts in free space, the free-space law's gains on all n joints (``K1f`` ...
    ``K4f``, ``P1f``, ``epsf``, ``rhof``, ``KIf``), and the contact detector: ``threshold`` per row (N; inf: the row
    does not count) and ``debounce``, the samples above it that make a contact."""
    na = n - m
    friction = (("mu_hat", (m, 1)), ("v_smooth_hat", (m, 1)), ("slip_measured", (1, 1)),
                ("lambda_filter", (1, 1))) if compensation else ()
    free = (("K1f", (n, 1)), ("K2f", (n, 1)), ("K3f", (n, 1)), ("K4f", (n, 1)), ("P1f", (2 * n, 2 * n)),
            ("epsf", (3, 1)), ("rhof", (3, len(RHO_SIGNALS))), ("KIf", (n, 1)),
            ("threshold", (m, 1)), ("debounce", (1, 1))) if approach else ()
    return Layout.of(
        ("K1", (na, 1)), ("K2", (na, 1)), ("K3", (na, 1)), ("K4", (na, 1)), ("K5", (m, 1)),
        ("eps", (3, 1)), ("rho", (3, len(RHO_SIGNALS))), ("P1", (2 * na, 2 * na)),
        ("Ac", (n_xc, n_xc)), ("Bc", (n_xc, m)), ("Cc", (m, n_xc)), ("Dc", (m, m)),
        ("guard", (len(GUARDS), 1)), ("tau_max", (n, 1)),
        ("L_aw", (n_xc, m)), ("xc_start", (n_xc, m)),
        ("period", (1, 1)), ("start_time", (1, 1)), ("estimator", (len(ESTIMATOR), 1)),
        ("KI", (na, 1)), ("feedforward", (1, 1)), *friction, *free,
    )


# The velocity estimator's settings in p_ctrl: on (0/1), bandwidth omega (rad/s), damping zeta,
# and model (0/1): whether the model's accelerations drive it between measurements.
ESTIMATOR = ("on", "omega", "zeta", "model")


def state_layout(n: int, m: int, n_xc: int, approach: bool = False, compensation: bool = False) -> Layout:
    """The controller's state between samples (the API's ``state.x``), zero after init.

    ``xc`` is the force controller's; ``started`` is 0 before the first sample;
    ``t`` the time since it (capped once the start is over); ``offset`` the
    errors (e1, e2, e3, e4, e6) captured at the first sample for the bumpless
    start; ``pos_hat`` and ``vel_hat`` the velocity estimator's [q; theta] and
    [q'; theta']; ``tau_prev`` the last torque commanded, which drives the
    model-based estimator; ``z`` the integral of e1 (the KI extension of (18)); ``held`` is 1 when
    ``tau_prev`` at init holds the torque the drives apply (``P_init_held``): the start then takes
    over at that torque, and ``tau_offset`` is the alpha torques' captured difference from the
    model's holding torque, faded out over the start. A task that
    starts in free space adds ``phase`` (0 approach, 1 the first sample in contact, 2 in contact)
    and ``count``, the samples in a row the contact detector has fired; ``t`` then counts from contact,
    and ``t_free``, ``offset_free`` and ``z_free`` are the free-space law's clock, first errors (its
    own bumpless start) and integral of e1. A law with friction compensation adds ``lambda_f``, the
    low-passed lambda it takes the friction's size from.
    """
    na = n - m
    return Layout.of(("xc", (n_xc, 1)), ("started", (1, 1)), ("t", (1, 1)),
                     ("offset", (4 * na + m, 1)), ("pos_hat", (2 * n, 1)), ("vel_hat", (2 * n, 1)),
                     ("tau_prev", (n, 1)), ("z", (na, 1)), ("held", (1, 1)), ("tau_offset", (na, 1)),
                     *((("phase", (1, 1)), ("count", (1, 1)), ("t_free", (1, 1)), ("offset_free", (4 * n, 1)),
                        ("z_free", (n, 1))) if approach else ()),
                     *((("lambda_f", (m, 1)),) if compensation else ()))


def simulation_layout(contact: Layout | None = None) -> Layout:
    """Plant integration settings, in p_sim order, then the true contact's numbers if it has a
    contact model (:func:`codegen.contact.layout`)."""
    return Layout.of(("h", (1, 1)), ("baumgarte", (2, 1)), *(contact.named_shapes() if contact else ()))


# The deepest sensor delay the simulation loop keeps history for, in samples.
MAX_DELAY = 16


def hardware_layout(n: int, m: int) -> Layout:
    """The simulated robot's actuators and sensors, in p_hw order (simulation only).

    Actuators per joint: ``tau_limit`` (inf: none), ``tau_rate`` (N m/s, inf:
    none) and ``lag`` (first-order time constant in s, 0: none). Sensors per
    measured entry: ``quantum`` (0: continuous), noise ``sigma``, ``bias`` and
    ``delay`` in samples (0..MAX_DELAY). ``contact_fatal`` (0/1) makes a pulling
    wall (lambda < 0) stop the run.
    """
    n_meas = measurement_layout(n, m).size
    return Layout.of(("tau_limit", (n, 1)), ("tau_rate", (n, 1)), ("lag", (n, 1)),
                     ("quantum", (n_meas, 1)), ("sigma", (n_meas, 1)), ("bias", (n_meas, 1)),
                     ("delay", (n_meas, 1)), ("contact_fatal", (1, 1)))


def hardware_state_layout(n: int, m: int) -> Layout:
    """What the simulation loop carries between calls besides the plant and controller states:
    the applied torque (for the rate limit and the lag) and the sensors' history ring."""
    n_meas = measurement_layout(n, m).size
    return Layout.of(("tau_applied", (n, 1)), ("filled", (1, 1)),
                     ("history", (n_meas, MAX_DELAY + 1)))


def plant_state_layout(n: int) -> Layout:
    """The plant state x = [q; q'; theta; theta'] of (1)-(3)."""
    return Layout.of(("q", (n, 1)), ("dq", (n, 1)), ("theta", (n, 1)), ("dtheta", (n, 1)))


def measurement_layout(n: int, m: int) -> Layout:
    """What the controller may measure: the plant state's q, q', theta, theta', and lambda."""
    return Layout.of(*plant_state_layout(n).named_shapes(), ("lambda", (m, 1)))


def reference_layout(n: int, m: int, approach: bool = False) -> Layout:
    """Desired q_alpha, q'_alpha, q''_alpha and lambda; for a task that starts in free space, then
    the free-space law's desired q, q', q'' of all n joints (``qf``, ``dqf``, ``ddqf``)."""
    na = n - m
    free = (("qf", (n, 1)), ("dqf", (n, 1)), ("ddqf", (n, 1))) if approach else ()
    return Layout.of(("qd", (na, 1)), ("dqd", (na, 1)), ("ddqd", (na, 1)), ("lambda_d", (m, 1)), *free)


def diagnostics_layout(n: int, m: int) -> Layout:
    """Controller internals logged per sample: theta^d (both parts), rho, beta, e5, e6,
    the velocities the law used (measured, or estimated from positions), and the values
    its guards judged, one per threshold of :data:`GUARDS`."""
    return Layout.of(("theta_d", (n, 1)), ("rho", (3, 1)), ("beta", (n - m, 1)),
                     ("e5", (m, 1)), ("e6", (m, 1)), ("dq_used", (n, 1)), ("dtheta_used", (n, 1)),
                     ("guard", (len(GUARDS), 1)))


def log_layout(n: int, m: int) -> Layout:
    """One row of the closed-loop log: the true plant signals (measurement layout, true
    lambda), the commanded torque, diagnostics, true phi, the torque the actuator
    applied, and what the sensors reported (``*_meas``)."""
    meas, diag = measurement_layout(n, m), diagnostics_layout(n, m)
    return Layout.of(*meas.named_shapes(), ("tau", (n, 1)), *diag.named_shapes(), ("phi", (m, 1)),
                     ("tau_applied", (n, 1)), *meas.named_shapes("_meas"))

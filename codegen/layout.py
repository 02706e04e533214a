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


# Guard thresholds in p_ctrl: |det J_sigma| and |det D| below which the step is
# refused (Assumptions 2 and 3), and |phi_model(q)| above which it is refused (0: off).
GUARDS = ("det_J_sigma_min", "det_D_min", "phi_max")


def control_layout(n: int, m: int, n_xc: int) -> Layout:
    """Gains, bounds, P1, force-controller matrices, guards and torque limits, in p_ctrl order."""
    na = n - m
    return Layout.of(
        ("K1", (na, 1)), ("K2", (na, 1)), ("K3", (na, 1)), ("K4", (na, 1)), ("K5", (m, 1)),
        ("eps", (3, 1)), ("rho", (3, len(RHO_SIGNALS))), ("P1", (2 * na, 2 * na)),
        ("Ac", (n_xc, n_xc)), ("Bc", (n_xc, m)), ("Cc", (m, n_xc)), ("Dc", (m, m)),
        ("guard", (len(GUARDS), 1)), ("tau_max", (n, 1)),
    )


def simulation_layout() -> Layout:
    """Plant integration settings, in p_sim order."""
    return Layout.of(("h", (1, 1)), ("baumgarte", (2, 1)))


def measurement_layout(n: int, m: int) -> Layout:
    """What the controller may measure: q, q', theta, theta', lambda."""
    return Layout.of(("q", (n, 1)), ("dq", (n, 1)), ("theta", (n, 1)), ("dtheta", (n, 1)),
                     ("lambda", (m, 1)))


def reference_layout(n: int, m: int) -> Layout:
    """Desired q_alpha, q'_alpha, q''_alpha and lambda."""
    na = n - m
    return Layout.of(("qd", (na, 1)), ("dqd", (na, 1)), ("ddqd", (na, 1)), ("lambda_d", (m, 1)))


def diagnostics_layout(n: int, m: int) -> Layout:
    """Controller internals logged per sample: theta^d (both parts), rho, beta, e5, e6."""
    return Layout.of(("theta_d", (n, 1)), ("rho", (3, 1)), ("beta", (n - m, 1)),
                     ("e5", (m, 1)), ("e6", (m, 1)))


def log_layout(n: int, m: int) -> Layout:
    """One row of the closed-loop log: measurement, torque, diagnostics, true phi."""
    meas, diag = measurement_layout(n, m), diagnostics_layout(n, m)
    return Layout.of(*[(b.name, b.shape) for b in meas.blocks], ("tau", (n, 1)),
                     *[(b.name, b.shape) for b in diag.blocks], ("phi", (m, 1)))

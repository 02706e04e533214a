"""Typed errors for the status bits of the generated controller and simulation.

The bits are set inside the generated C (see ``generated/*_api.h``); this
module only names them. :func:`fault_for` picks the exception for a status,
with a message that names the condition, the time and the values.
"""

from __future__ import annotations

from typing import Any

from codegen import control as bits


class InputError(ValueError):
    """A bad argument, option or setting a user can fix; the message names it, in one line."""


class ControllerFault(RuntimeError):
    """A fatal status from the generated code. ``status`` holds all bits, ``t`` the time."""

    condition = "controller fault"
    fix = ""

    def __init__(self, message: str, status: int, t: float | None = None, result: Any = None):
        super().__init__(message)
        self.status, self.t, self.result = status, t, result


class NonFiniteInput(ControllerFault):
    condition = "non-finite input (a measurement, reference or controller state is inf or NaN)"
    fix = "check the sensors and references feeding the step"


class NonFiniteOutput(ControllerFault):
    condition = "non-finite output (the control law produced inf or NaN)"
    fix = "check the model parameters and gains"


class JSigmaSingular(ControllerFault):
    condition = "J_sigma near singular (Assumption 2)"
    fix = "choose another sigma, or keep the motion away from this configuration"


class DSingular(ControllerFault):
    condition = "D near singular (Assumption 3)"
    fix = "choose another sigma, or place the robot differently relative to the surface"


class ConstraintResidual(ControllerFault):
    condition = "model constraint residual |phi(q)| above its threshold"
    fix = "check the contact model, or raise [guards] phi_max"


class EvalFailed(ControllerFault):
    condition = "a generated function returned an error"
    fix = "rebuild with `make build`"


class PlantJSigmaSingular(ControllerFault):
    condition = "the true plant's J_sigma near singular (Assumption 2)"
    fix = "choose another sigma (`python -m runtime select-joints`), or keep the motion away from here"


class PlantDSingular(ControllerFault):
    condition = "the true plant's D near singular (Assumption 3)"
    fix = "choose another sigma (`python -m runtime select-joints`), or place the robot differently"


class NonFiniteState(ControllerFault):
    condition = "the plant state went non-finite (the simulation diverged)"
    fix = "reduce [simulation] control_period, or the gains rho^2/eps"


class ContactLost(ControllerFault):
    condition = "contact lost: the true lambda went negative, so a real wall would have let go"
    fix = ("lower the gains rho^2/eps or raise lambda^d; or set [simulation] contact_lost = \"warn\" "
           "to study the run as if the wall could pull")


# In order of precedence: the first bit present names the fault.
FAULTS: tuple[tuple[int, type[ControllerFault]], ...] = (
    (bits.NONFINITE_INPUT, NonFiniteInput),
    (bits.J_SIGMA_SINGULAR, JSigmaSingular),
    (bits.D_SINGULAR, DSingular),
    (bits.CONSTRAINT_RESIDUAL, ConstraintResidual),
    (bits.PLANT_J_SIGMA_SINGULAR, PlantJSigmaSingular),
    (bits.PLANT_D_SINGULAR, PlantDSingular),
    (bits.NONFINITE_OUTPUT, NonFiniteOutput),
    (bits.EVAL_FAILED, EvalFailed),
    (bits.NONFINITE_STATE, NonFiniteState),
)
FATAL = sum(b for b, _ in FAULTS)
# Fatal only where the config says so ([simulation] contact_lost = "stop", the default).
CONTACT = (bits.CONTACT_LOST, ContactLost)


def fatal_mask(contact_fatal: bool) -> int:
    """The status bits that stop a run: FATAL, and the contact-lost bit if ``contact_fatal``."""
    return FATAL | (bits.CONTACT_LOST if contact_fatal else 0)
STATUS_NAMES = {bits.NONFINITE_INPUT: "non_finite_input", bits.NONFINITE_OUTPUT: "non_finite_output",
                bits.J_SIGMA_SINGULAR: "j_sigma_singular", bits.D_SINGULAR: "d_singular",
                bits.CONSTRAINT_RESIDUAL: "constraint_residual", bits.TAU_SATURATED: "tau_saturated",
                bits.EVAL_FAILED: "eval_failed", bits.NONFINITE_STATE: "non_finite_state",
                bits.PLANT_J_SIGMA_SINGULAR: "plant_j_sigma_singular", bits.PLANT_D_SINGULAR: "plant_d_singular",
                bits.CONTACT_LOST: "contact_lost"}


def describe(status: int) -> str:
    """'ok', or the names of the bits set, joined by '+'."""
    return "+".join(v for k, v in STATUS_NAMES.items() if status & k) or "ok"


def fault_for(status: int, t: float | None = None, values: str = "", result: Any = None,
              contact_fatal: bool = False) -> ControllerFault | None:
    """The exception for a fatal ``status`` (None if it has no fatal bit).

    ``contact_fatal`` makes the contact-lost bit fatal too, after every other fault.
    """
    for bit, cls in FAULTS + ((CONTACT,) if contact_fatal else ()):
        if status & bit:
            when = f" at t={t:.6g} s" if t is not None else ""
            detail = f" ({values})" if values else ""
            return cls(f"{cls.condition}{when}{detail}; {cls.fix}", status, t, result)
    return None

"""Typed errors for the status bits of the generated controller and simulation.

The bits are declared in :mod:`codegen.status` and set inside the generated C
(see ``generated/*_api.h``); this module only names them. :func:`fault_for` picks the exception for a status,
with a message that names the condition, the time and the values.
"""

from __future__ import annotations

from typing import Any

from codegen.layout import GUARDS, guard_fails, guard_text
from codegen.status import FATAL, Status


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
    condition = ("contact lost: the true lambda went negative or to zero, so a real wall would have let go "
                 "(or a compliant one was left)")
    fix = ("lower the gains rho^2/eps or raise lambda^d; lost at once, check that the surface's normal points "
           "into it, the way the tool pushes; or set [simulation] contact_lost = \"warn\" "
           "to study the run as if the wall could pull")


# In order of precedence: the first bit present names the fault.
FAULTS: tuple[tuple[Status, type[ControllerFault]], ...] = (
    (Status.NONFINITE_INPUT, NonFiniteInput),
    (Status.J_SIGMA_SINGULAR, JSigmaSingular),
    (Status.D_SINGULAR, DSingular),
    (Status.CONSTRAINT_RESIDUAL, ConstraintResidual),
    (Status.PLANT_J_SIGMA_SINGULAR, PlantJSigmaSingular),
    (Status.PLANT_D_SINGULAR, PlantDSingular),
    (Status.NONFINITE_OUTPUT, NonFiniteOutput),
    (Status.EVAL_FAILED, EvalFailed),
    (Status.NONFINITE_STATE, NonFiniteState),
)
# Fatal only where the config says so ([simulation] contact_lost = "stop", the default).
CONTACT = (Status.CONTACT_LOST, ContactLost)


def fatal_mask(contact_fatal: bool) -> int:
    """The status bits that stop a run: FATAL, and the contact-lost bit if ``contact_fatal``."""
    return int(FATAL | (Status.CONTACT_LOST if contact_fatal else 0))


def status_name(bit: Status) -> str:
    """``tau_saturated``, ``non_finite_input``: the bit's name as summaries spell it."""
    return bit.name.lower().replace("nonfinite", "non_finite")


def describe(status: int) -> str:
    """'ok', or the names of the bits set, joined by '+'."""
    return "+".join(status_name(bit) for bit in Status if status & bit) or "ok"


# The steps after which P_step leaves diag as it was: the law was not evaluated, or its outputs
# are not finite. After any other step, also a refused one, diag holds what the law computed.
DIAG_UNWRITTEN = Status.NONFINITE_INPUT | Status.NONFINITE_OUTPUT | Status.EVAL_FAILED

# The bits each guard of codegen.layout.GUARDS sets in the controller and in the simulated
# plant (the residual is the model's alone).
GUARD_BITS = {
    "det_J_sigma_min": (Status.J_SIGMA_SINGULAR, Status.PLANT_J_SIGMA_SINGULAR),
    "det_D_min": (Status.D_SINGULAR, Status.PLANT_D_SINGULAR),
    "phi_max": (Status.CONSTRAINT_RESIDUAL, Status(0)),
    "J_sigma_ratio_min": (Status.J_SIGMA_SINGULAR, Status.PLANT_J_SIGMA_SINGULAR),
    "D_ratio_min": (Status.D_SINGULAR, Status.PLANT_D_SINGULAR),
}


def guard_detail(status: int, thresholds, model=None, plant=None) -> str:
    """Which guards fired, each with the value it saw, the threshold and the key that sets it:
    ``|det D| / prod |D_ii| = 3.2e-09 < [guards] D_ratio_min = 1e-06``.

    ``model`` and ``plant`` are the values the controller's model and the true plant showed,
    in :data:`codegen.layout.GUARDS` order (None: not known); ``thresholds`` likewise.
    """
    parts = []
    for values, who, column in ((model, "", 0), (plant, "the true plant's ", 1)):
        if values is None:
            continue
        for key, value, threshold in zip(GUARDS, values, thresholds):
            if status & GUARD_BITS[key][column] and guard_fails(key, float(value), float(threshold)):
                parts.append(who + guard_text(key, float(value), float(threshold)))
    return "; ".join(parts)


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

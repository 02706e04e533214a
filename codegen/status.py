"""The status bits of the generated controller and simulation, declared once.

The generated law sets the guard, saturation and contact bits; the C API adds
the others. :mod:`codegen.emit` writes every bit, its meaning and the FATAL mask
into ``P_api.h``, and :mod:`runtime.errors` names and raises them from here.
"""

from __future__ import annotations

from enum import IntFlag


class Status(IntFlag):
    """One bit per condition; a step or simulation returns their union (0: ok)."""

    NONFINITE_INPUT = 1 << 0
    NONFINITE_OUTPUT = 1 << 1
    J_SIGMA_SINGULAR = 1 << 2
    D_SINGULAR = 1 << 3
    CONSTRAINT_RESIDUAL = 1 << 4
    TAU_SATURATED = 1 << 5
    EVAL_FAILED = 1 << 6
    NONFINITE_STATE = 1 << 7
    PLANT_J_SIGMA_SINGULAR = 1 << 8
    PLANT_D_SINGULAR = 1 << 9
    CONTACT_LOST = 1 << 10
    APPROACH = 1 << 11


# Whether each bit stops a step (tau = 0, state not advanced), and what it means:
# the comment beside its macro in P_api.h.
MEANING: dict[Status, tuple[bool, str]] = {
    Status.NONFINITE_INPUT: (True, "a measurement, reference or state is inf/NaN"),
    Status.NONFINITE_OUTPUT: (True, "the law produced inf/NaN"),
    Status.J_SIGMA_SINGULAR: (True, "|det J_sigma(model)| below its threshold (Assumption 2)"),
    Status.D_SINGULAR: (True, "|det D(model)| below its threshold (Assumption 3)"),
    Status.CONSTRAINT_RESIDUAL: (True, "|phi_model(q)| above its threshold"),
    Status.TAU_SATURATED: (False, "a torque was clipped to its limit"),
    Status.EVAL_FAILED: (True, "a generated function returned an error"),
    Status.NONFINITE_STATE: (True, "(simulation only) the plant state went inf/NaN"),
    Status.PLANT_J_SIGMA_SINGULAR: (True, "(simulation only) the true J_sigma (Assumption 2)"),
    Status.PLANT_D_SINGULAR: (True, "(simulation only) the true D (Assumption 3)"),
    Status.CONTACT_LOST: (False, "lambda < 0: a wall would let go (in simulation fatal if p_hw says so)"),
    Status.APPROACH: (False, "the step ran the free-space approach law: the tool is not in contact yet"),
}

FATAL = Status(sum(bit for bit, (fatal, _) in MEANING.items() if fatal))

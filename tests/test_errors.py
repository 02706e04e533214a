"""Status bits to typed exceptions."""

from __future__ import annotations

import pytest

from codegen.status import Status
from runtime import errors


@pytest.mark.parametrize("bit,cls,words", [
    (Status.NONFINITE_INPUT, errors.NonFiniteInput, "non-finite input"),
    (Status.NONFINITE_OUTPUT, errors.NonFiniteOutput, "non-finite output"),
    (Status.J_SIGMA_SINGULAR, errors.JSigmaSingular, "Assumption 2"),
    (Status.D_SINGULAR, errors.DSingular, "Assumption 3"),
    (Status.CONSTRAINT_RESIDUAL, errors.ConstraintResidual, "residual"),
    (Status.EVAL_FAILED, errors.EvalFailed, "generated function"),
    (Status.NONFINITE_STATE, errors.NonFiniteState, "diverged"),
    (Status.PLANT_J_SIGMA_SINGULAR, errors.PlantJSigmaSingular, "true plant's J_sigma"),
    (Status.PLANT_D_SINGULAR, errors.PlantDSingular, "true plant's D"),
])
def test_each_fatal_bit_has_its_exception(bit, cls, words):
    fault = errors.fault_for(bit | Status.TAU_SATURATED, t=1.25, values="q=[0.1]")
    assert type(fault) is cls
    assert words in str(fault) and "t=1.25 s" in str(fault) and "q=[0.1]" in str(fault)
    assert fault.status & bit


def test_saturation_alone_is_not_a_fault():
    assert errors.fault_for(Status.TAU_SATURATED) is None
    assert errors.describe(Status.TAU_SATURATED) == "tau_saturated"
    assert errors.describe(0) == "ok"


def test_the_header_defines_each_bit_once_and_fatal_as_the_api_documents(config):
    """The macros emitted from codegen.status: one distinct power of two per bit, and FATAL
    is every bit but the three warnings (saturation, contact, which only p_hw makes fatal, and
    the approach phase)."""
    import re
    from runtime.paths import GENERATED
    header = (GENERATED / f"{config.structure.name}_api.h").read_text()
    prefix = config.structure.name.upper()
    macros = dict(re.findall(rf"#define {prefix}_(\w+) (\S+)", header))
    values = [int(macros[bit.name]) for bit in Status]
    assert values == [1 << k for k in range(len(values))] == [int(bit) for bit in Status]
    fatal_line = re.search(rf"#define {prefix}_FATAL (.*)", header).group(1)
    names = re.findall(rf"{prefix}_(\w+)", fatal_line)
    fatal = sum(int(macros[n]) for n in names)
    assert len(set(names)) == len(names)
    warnings = Status.TAU_SATURATED | Status.CONTACT_LOST | Status.APPROACH
    assert fatal == (1 << len(values)) - 1 - warnings == errors.FATAL


def test_every_fatal_bit_names_exactly_one_exception():
    named = [bit for bit, _ in errors.FAULTS]
    assert sorted(named) == sorted(bit for bit in Status if bit & errors.FATAL)


def test_a_guard_detail_names_the_guard_that_fired_with_its_value_threshold_and_key():
    # GUARDS order: det_J_sigma_min, det_D_min, phi_max, J_sigma_ratio_min, D_ratio_min.
    thresholds = [0.2, 0.0, 1e-3, 1e-3, 1e-6]
    model = [0.19996, 1e-30, 5e-4, 0.7, 0.02]
    plant = [0.5, 1e-30, 0.0, 0.6, 3e-9]
    status = Status.J_SIGMA_SINGULAR | Status.PLANT_D_SINGULAR
    detail = errors.guard_detail(status, thresholds, model, plant)
    # Enough digits to tell the value from its threshold; only the guards that fail, by whose they are.
    assert detail == ("|det J_sigma| = 0.19996 < [guards] det_J_sigma_min = 0.2; "
                      "the true plant's |det D| / prod |D_ii| = 3e-09 < [guards] D_ratio_min = 1e-06")
    assert errors.guard_detail(Status.CONSTRAINT_RESIDUAL, thresholds, [0, 0, 2e-3, 1, 1]) == \
        "max |phi| = 0.002 > [guards] phi_max = 0.001"
    nan = float("nan")  # a NaN ratio fails: a zero gradient
    assert "J_sigma| / prod |J_i| = nan < [guards] J_sigma_ratio_min" in errors.guard_detail(
        Status.J_SIGMA_SINGULAR, thresholds, [1, 1, 0, nan, 1])

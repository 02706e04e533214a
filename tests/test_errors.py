"""Status bits to typed exceptions."""

from __future__ import annotations

import pytest

from codegen import control as bits
from runtime import errors


@pytest.mark.parametrize("bit,cls,words", [
    (bits.NONFINITE_INPUT, errors.NonFiniteInput, "non-finite input"),
    (bits.NONFINITE_OUTPUT, errors.NonFiniteOutput, "non-finite output"),
    (bits.J_SIGMA_SINGULAR, errors.JSigmaSingular, "Assumption 2"),
    (bits.D_SINGULAR, errors.DSingular, "Assumption 3"),
    (bits.CONSTRAINT_RESIDUAL, errors.ConstraintResidual, "residual"),
    (bits.EVAL_FAILED, errors.EvalFailed, "generated function"),
    (bits.NONFINITE_STATE, errors.NonFiniteState, "diverged"),
    (bits.PLANT_J_SIGMA_SINGULAR, errors.PlantJSigmaSingular, "true plant's J_sigma"),
    (bits.PLANT_D_SINGULAR, errors.PlantDSingular, "true plant's D"),
])
def test_each_fatal_bit_has_its_exception(bit, cls, words):
    fault = errors.fault_for(bit | bits.TAU_SATURATED, t=1.25, values="q=[0.1]")
    assert type(fault) is cls
    assert words in str(fault) and "t=1.25 s" in str(fault) and "q=[0.1]" in str(fault)
    assert fault.status & bit


def test_saturation_alone_is_not_a_fault():
    assert errors.fault_for(bits.TAU_SATURATED) is None
    assert errors.describe(bits.TAU_SATURATED) == "tau_saturated"
    assert errors.describe(0) == "ok"


def test_bits_agree_with_the_generated_header(config):
    from runtime.paths import GENERATED
    header = (GENERATED / f"{config.structure.name}_api.h").read_text()
    prefix = config.structure.name.upper()
    for name in ("NONFINITE_INPUT", "NONFINITE_OUTPUT", "J_SIGMA_SINGULAR", "D_SINGULAR",
                 "CONSTRAINT_RESIDUAL", "TAU_SATURATED", "EVAL_FAILED", "NONFINITE_STATE",
                 "PLANT_J_SIGMA_SINGULAR", "PLANT_D_SINGULAR"):
        assert f"#define {prefix}_{name} {getattr(bits, name)} " in header

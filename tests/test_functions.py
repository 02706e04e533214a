"""codegen.functions: the variants the C runs in place of the plain functions give the plain functions' bits.

The steady law stands in for the full one once the start is over, and the
fused sample for plant_output, the law and plant_rk4 in a row; both only drop
or share terms, so they are compared here for exact equality on CasADi's VM
(the compiled C is compared with the VM in test_codegen.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from codegen.functions import controller, plant_output, plant_rk4, sample

N = 300


def _estimator(model, rng, on: float, driven: float = 0.0) -> np.ndarray:
    est = np.array([on, rng.uniform(10, 500), rng.uniform(0.5, 1.5), driven])
    assert model.control["estimator"].size == est.size
    return est


def _p_ctrl(model, envelope, on: float = 0.0, start_time: float | None = None, driven: float = 0.0) -> np.ndarray:
    p_ctrl = envelope.p_ctrl(model.control)
    est = _estimator(model, envelope.rng, on, driven)
    p_ctrl[model.control["estimator"].offset:model.control["estimator"].stop] = est
    if start_time is not None:
        p_ctrl[model.control["start_time"].offset] = start_time
    return p_ctrl


def _started(model, envelope, p_ctrl) -> np.ndarray:
    """A controller state past its start: started, and t at or beyond start_time."""
    xk = envelope.any_controller_state(model.state)
    xk[model.state["started"].offset] = 1.0
    t_start = p_ctrl[model.control["start_time"].offset]
    xk[model.state["t"].offset] = t_start + envelope.rng.choice([0.0, envelope.rng.uniform(0, 1)])
    return xk


@pytest.mark.parametrize("on", [0.0, 1.0])
@pytest.mark.parametrize("start_time", [0.0, None])
def test_steady_law_gives_the_full_laws_bits_past_the_start(model, envelope, on, start_time):
    """Where P_step runs it (started, t >= start_time, no model-driven observer), bit for bit."""
    full, steady = controller(model), controller(model, steady=True)
    assert steady.n_instructions() < 0.8 * full.n_instructions()
    for _ in range(N):
        p_ctrl = _p_ctrl(model, envelope, on, start_time)
        args = (envelope.measurement(), envelope.reference(), _started(model, envelope, p_ctrl),
                envelope.params(), p_ctrl)
        for name, a, b in zip(full.name_out(), full(*args), steady(*args)):
            np.testing.assert_array_equal(np.array(b), np.array(a), err_msg=name)


def test_steady_law_differs_where_it_does_not_apply(model, envelope):
    """Before the end of the start, or with the model-driven observer on, the two differ (so the
    selection in P_step matters): the blend and the model's accelerations are real terms there."""
    full, steady = controller(model), controller(model, steady=True)
    p_ctrl = _p_ctrl(model, envelope, start_time=1.0)
    xk = _started(model, envelope, p_ctrl)
    xk[model.state["t"].offset] = 0.5
    args = (envelope.measurement(), envelope.reference(), xk, envelope.params(), p_ctrl)
    assert not np.array_equal(np.array(full(*args)[0]), np.array(steady(*args)[0]))
    p_ctrl = _p_ctrl(model, envelope, on=1.0, start_time=0.0)
    p_ctrl[model.control["estimator"].offset + 3] = 1.0
    args = (envelope.measurement(), envelope.reference(), _started(model, envelope, p_ctrl), envelope.params(),
            p_ctrl)
    assert not np.array_equal(np.array(full(*args)[1]), np.array(steady(*args)[1]))


@pytest.mark.parametrize("steady", [False, True])
def test_fused_sample_is_output_then_law_then_rk4(model, envelope, steady):
    """sample(x, ...) = plant_output(x), then the law on [x; lambda], then one RK4 substep with its tau."""
    fused, out, law, rk4 = sample(model, steady=steady), plant_output(model), controller(model, steady), \
        plant_rk4(model)
    assert fused.n_instructions() < out.n_instructions() + law.n_instructions() + rk4.n_instructions()
    for _ in range(N):
        x, ref, p_plant, p_model, p_sim = (envelope.state(), envelope.reference(), envelope.params(),
                                           envelope.params(), envelope.p_sim())
        # The model-driven observer too (full law only): its accelerations take the lambda that the
        # fused function computes from x, which the law must not differentiate through.
        p_ctrl = _p_ctrl(model, envelope, on=float(envelope.rng.integers(2)), start_time=0.0,
                         driven=0.0 if steady else float(envelope.rng.integers(2)))
        xk = _started(model, envelope, p_ctrl) if steady else envelope.any_controller_state(model.state)
        lam, phi, guard, tau, xk_next, diag, flags, x_next = (np.array(v) for v in fused(
            x, ref, xk, p_plant, p_model, p_ctrl, p_sim))
        lam_o, phi_o, guard_o = (np.array(v) for v in out(x, p_plant, p_sim))
        tau_l, xk_l, diag_l, flags_l = (np.array(v) for v in law(np.concatenate([x, lam_o.ravel()]), ref, xk,
                                                                  p_model, p_ctrl))
        x_r = np.array(rk4(x, tau_l, p_plant, p_sim))
        for a, b in ((lam, lam_o), (phi, phi_o), (guard, guard_o), (tau, tau_l), (xk_next, xk_l),
                     (diag, diag_l), (flags, flags_l), (x_next, x_r)):
            np.testing.assert_array_equal(a, b)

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


def test_a_models_own_link_inertials_are_the_laws_and_not_the_plants():
    """A structure whose model overrides link inertials: its law is the law of the arm with those
    inertials, bit for bit, and its plant the plant of the arm as the URDF has it."""
    import dataclasses

    from codegen.config import load_config
    from codegen.functions import SymbolicModel
    from codegen.robots.urdf import Inertial, with_inertials
    from codegen.spec import model_hash
    from conftest import ROOT
    config = load_config(ROOT / "configs" / "ur5_table_hardware.toml")
    plain = config.structure
    arm = dataclasses.replace(plain.arm, urdf=with_inertials(plain.arm.urdf, (("link3", Inertial(mass=3.0)),)))
    both = SymbolicModel.of(dataclasses.replace(plain, model_arm=arm))
    law_of, plant_of = SymbolicModel.of(dataclasses.replace(plain, arm=arm)), SymbolicModel.of(plain)
    assert both.structure.name != plain.name and both.structure.name.startswith(plain.name + "_m")
    assert model_hash(both.structure) != model_hash(plain)
    rng = np.random.default_rng(7)
    p = np.array(config.plant)
    n = both.robot.n
    f, g = controller(both), controller(law_of)
    finite = 0
    for _ in range(20):
        q = rng.uniform(-1, 1, n)
        meas = np.concatenate([q, rng.normal(size=n), q + 1e-3 * rng.normal(size=n), rng.normal(size=n), [5.0]])
        xk, p_ctrl = rng.uniform(0, 1, both.state.size), rng.uniform(0.5, 2, both.control.size)
        p_ctrl[both.control["start_time"].offset] = 0.0  # past the start, where the law is all model
        p_ctrl[both.control["tau_max"].offset:both.control["tau_max"].stop] = 1e6  # and none of it clipped
        xk[both.state["started"].offset], xk[both.state["t"].offset] = 1.0, 1.0
        args = (meas, rng.normal(size=both.reference.size), xk, p * rng.uniform(0.9, 1.1, p.size), p_ctrl)
        out, ref = f(*args), g(*args)
        for a, b in zip(out, ref):
            np.testing.assert_array_equal(np.array(a), np.array(b))
        diag = np.array(out[2])  # theta^d and the rest, which no torque limit clips
        finite += np.isfinite(diag).all()
        x = np.concatenate([q, rng.normal(size=n), q, rng.normal(size=n)])
        tau, p_sim = rng.normal(size=n), np.concatenate([[1e-4], [20.0, 20.0], np.zeros(both.simulation.size - 3)])
        np.testing.assert_array_equal(np.array(plant_rk4(both)(x, tau, p, p_sim)),
                                      np.array(plant_rk4(plant_of)(x, tau, p, p_sim)))
    assert finite >= 15
    # The law differs from the plant's arm's: the override reaches it.
    assert not np.array_equal(np.array(controller(plant_of)(*args)[2]), diag)

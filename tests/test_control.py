"""The generated control law against a plain NumPy implementation written from the paper."""

from __future__ import annotations

import numpy as np
import pytest

import paper_numpy as ref
from codegen.functions import Model, controller
from codegen.spec import Structure




def _compare(got, want):
    for g, w in zip(got, want):
        w = np.atleast_1d(w)
        scale = max(1.0, np.max(np.abs(w)))
        np.testing.assert_allclose(np.asarray(g).ravel(), w.ravel(), rtol=1e-9, atol=1e-9 * scale)


def test_compiled_controller_matches_numpy(lib, model, envelope):
    """Joint 2 force-controlled (the shipped library), 500 random states, references and gains."""
    layout = model.control
    diag = model.diagnostics
    for _ in range(500):
        meas, r, xc = envelope.measurement(), envelope.reference(), envelope.rng.uniform(-1, 1, 2)
        p_model, p_ctrl = envelope.params(), envelope.p_ctrl(layout)
        tau, xc_next, d, flags = (o.copy() for o in lib.controller(meas, r, xc, p_model, p_ctrl))
        want = ref.controller(meas, r, xc, p_model, ref.gains(p_ctrl, layout))
        got = (tau, xc_next) + tuple(d[b.offset:b.stop] for b in diag.blocks) + (flags,)
        _compare(got, want)


def test_symbolic_controller_matches_numpy_for_the_other_split(config, envelope):
    """Joint 1 force-controlled: the law is written for any split, not just the shipped one."""
    m = Model.of(Structure(robot=config.robot.name, sigma=(0,), n_xc=2))
    f = controller(m)
    for _ in range(200):
        meas, r, xc = envelope.measurement(), envelope.reference(), envelope.rng.uniform(-1, 1, 2)
        meas[:2] = [envelope.rng.uniform(0.2, 0.6), envelope.rng.uniform(1.5, 2.1)]
        p_model, p_ctrl = envelope.params(), envelope.p_ctrl(m.control)
        tau, xc_next, d, flags = (np.array(o).ravel() for o in f(meas, r, xc, p_model, p_ctrl))
        want = ref.controller(meas, r, xc, p_model, ref.gains(p_ctrl, m.control), a=(1,), s=(0,))
        got = (tau, xc_next) + tuple(d[b.offset:b.stop] for b in m.diagnostics.blocks) + (flags,)
        _compare(got, want)


def test_rho_ignores_signals_it_may_not_use(lib, model, envelope):
    """rho1 may not depend on e3 or e4 (they need rho1 first): those coefficients have no effect."""
    meas, r, xc = envelope.measurement(), envelope.reference(), np.zeros(2)
    p_model, p_ctrl = envelope.params(), envelope.p_ctrl(model.control)
    b = model.control["rho"]
    base = lib.controller(meas, r, xc, p_model, p_ctrl)[2].copy()
    rho = p_ctrl[b.offset:b.stop].reshape(3, 5, order="F")
    rho[0, 2:4] += 7.0
    p_ctrl[b.offset:b.stop] = rho.ravel(order="F")
    assert np.array_equal(lib.controller(meas, r, xc, p_model, p_ctrl)[2], base)


@pytest.mark.parametrize("name", ["K1", "eps"])
def test_every_gain_is_a_runtime_parameter(lib, model, envelope, name):
    """Retuning changes the output without regeneration."""
    meas, r, xc = envelope.measurement(), envelope.reference(), np.zeros(2)
    p_model, p_ctrl = envelope.params(), envelope.p_ctrl(model.control)
    tau0 = lib.controller(meas, r, xc, p_model, p_ctrl)[0].copy()
    b = model.control[name]
    p_ctrl[b.offset] *= 2
    assert not np.allclose(lib.controller(meas, r, xc, p_model, p_ctrl)[0], tau0)

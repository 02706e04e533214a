"""The per-sample controller (the firmware's P_step): properties over the envelope, faults, singularity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import paper_numpy as ref
from codegen.layout import GUARDS
from codegen.status import Status
from runtime import errors
from runtime.controller import Controller
from codegen.config import model_parameters

FIELDS = ("q1", "q2", "dq1", "dq2", "theta1", "theta2", "dtheta1", "dtheta2", "lambda1",
          "qd1", "dqd1", "ddqd1", "lambda_d1")


def _in_envelope():
    """Measurements and references near the paper trajectory, on the elbow branch."""
    return st.tuples(
        st.floats(0.25, 0.55), st.floats(1.6, 2.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5),
        st.floats(-0.7, 0.2), st.floats(0.7, 1.6), st.floats(-1, 1), st.floats(-1, 1), st.floats(2, 12),
        st.floats(0.3, 0.5), st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(5, 10))


@pytest.fixture(scope="module")
def resolved(paper_result, model):
    """The paper run's numbers with the bumpless start off: a fresh controller is then the paper's law."""
    p_ctrl = paper_result.resolved.p_ctrl.copy()
    p_ctrl[model.control["start_time"].offset] = 0.0
    return dataclasses.replace(paper_result.resolved, p_ctrl=p_ctrl)


@settings(max_examples=300, deadline=None)
@given(values=_in_envelope(), seed=st.integers(0, 2**16))
def test_in_envelope_inputs_give_finite_ok_outputs_equal_to_sx(lib, model, config, resolved, values, seed):
    from codegen.functions import controller
    sx = _sx_controller(model, controller)
    p_model = model_parameters(dataclasses.replace(config, seed=seed))
    ctrl = Controller(lib, p_model, resolved.p_ctrl)
    v = np.array(values)
    tau = ctrl.step(v[:9], v[9:]).copy()
    assert ctrl.status == 0
    assert np.all(np.isfinite(tau))
    want = np.array(sx(v[:9], v[9:], np.zeros(model.state.size), p_model, resolved.p_ctrl)[0]).ravel()
    np.testing.assert_allclose(tau, want, rtol=1e-12, atol=1e-12 * max(1, np.max(np.abs(want))))


_SX = {}


def _sx_controller(model, build):
    if "f" not in _SX:
        _SX["f"] = build(model)
    return _SX["f"]


@settings(max_examples=200, deadline=None)
@given(values=_in_envelope(), field=st.sampled_from(range(len(FIELDS))),
       bad=st.sampled_from([np.nan, np.inf, -np.inf]))
def test_a_non_finite_field_gives_the_flag_and_a_finite_safe_output(lib, resolved, values, field, bad):
    ctrl = Controller(lib, resolved.p_model, resolved.p_ctrl)
    v = np.array(values)
    v[field] = bad
    with pytest.raises(errors.NonFiniteInput, match="non-finite input"):
        ctrl.step(v[:9], v[9:])
    assert ctrl.status & Status.NONFINITE_INPUT
    assert np.array_equal(ctrl.tau, np.zeros(2))


def test_state_is_not_advanced_on_a_fatal_step(lib, resolved, paper_result):
    ctrl = Controller(lib, resolved.p_model, resolved.p_ctrl)
    meas = np.concatenate([paper_result[k][100] for k in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[k][100] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    ctrl.step(meas, r)
    before = ctrl.state.copy()
    bad = meas.copy()
    bad[0] = np.nan
    with pytest.raises(errors.NonFiniteInput):
        ctrl.step(bad, r)
    np.testing.assert_array_equal(ctrl.state, before)


def test_singularity_sweep_flags_before_the_output_degrades(lib, model, resolved, config):
    """|J_sigma| from 1e-2 to exactly 0: the Assumption 2 flag is up before the C output and an
    independent NumPy evaluation disagree by 1e-12 relative (1.1e-13 achieved just before it),
    and it rises where the scale-free ratio |J_sigma| / |J| crosses [guards] J_sigma_ratio_min."""
    p_model = resolved.p_model
    value = dict(zip(config.robot.param_names, p_model))
    l2 = value["l2"]
    gains = ref.gains(resolved.p_ctrl, model.control)
    threshold = config.guards.J_sigma_ratio_min
    assert config.guards.det_J_sigma_min < 1e-6  # the absolute floor is far below: the ratio fires
    flagged_at = None
    for j_sigma in list(np.geomspace(1e-2, 1e-15, 60)) + [0.0]:
        s = np.arccos(-j_sigma / l2)  # q1 + q2 with l2 cos(q1 + q2) = -j_sigma
        q = np.array([0.3, s - 0.3])
        meas = np.array([q[0], q[1], 0.05, -0.02, -0.4, 1.1, 0.0, 0.0, 6.0])
        r = np.array([0.31, 0.0, 0.0, 6.0])
        ctrl = Controller(lib, p_model, resolved.p_ctrl)
        try:
            tau = ctrl.step(meas, r).copy()
        except errors.JSigmaSingular as exc:
            assert "Assumption 2" in str(exc) and "[guards] J_sigma_ratio_min = 0.001" in str(exc)
            assert np.all(np.isfinite(ctrl.tau)) and not np.any(ctrl.tau)
            flagged_at = flagged_at or ref.guards(q, p_model)[3]
            continue
        assert flagged_at is None, "flag dropped again closer to the singularity"
        want = ref.controller(meas, r, np.zeros(2), p_model, gains)[0]
        assert np.max(np.abs(tau - want)) <= 1e-12 * np.max(np.abs(want)), j_sigma
    assert flagged_at is not None and 0.55 * threshold <= flagged_at < threshold  # the sweep steps by 0.6


def test_an_arm_stretched_along_the_normal_is_refused_by_the_floor_of_J_sigma(lib, resolved):
    """At q = (pi/2, 0) the arm is stretched along the wall's normal and J vanishes: |J_sigma| is
    6e-17, but so is |J|, so their ratio (0.37) cannot see it. The absolute floor refuses it."""
    ctrl = Controller(lib, resolved.p_model, resolved.p_ctrl)
    meas = np.array([np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 6.0])
    with pytest.raises(errors.JSigmaSingular, match=r"\|det J_sigma\| = [0-9.e-]+ < \[guards\] det_J_sigma_min = 1e-09"):
        ctrl.step(meas, np.array([np.pi / 2, 0.0, 0.0, 6.0]))
    assert ref.guards(meas[:2], resolved.p_model)[3] > 0.1
    assert not np.any(ctrl.tau)


def test_a_model_without_a_constraint_gradient_is_assumption_2_not_a_nan(lib, resolved, config):
    """Links of zero length in the model: J = 0 exactly and the ratio is 0/0. With the floor off the
    guard counts the NaN ratio as failed and names Assumption 2, not the NaN output that follows."""
    from runtime.resolve import pack
    p_model = resolved.p_model.copy()
    names = list(config.robot.param_names)
    p_model[[names.index("l1"), names.index("l2")]] = 0.0
    layout = lib.manifest.layouts["control"]
    p_ctrl = pack(layout, **dict(ref.gains(resolved.p_ctrl, layout), guard=np.array([0.0, 0.0, 0.0, 1e-3, 1e-6])))
    ctrl = Controller(lib, p_model, p_ctrl)
    with pytest.raises(errors.JSigmaSingular):
        ctrl.step(np.array([0.3, 1.2, 0.0, 0.0, 0.3, 1.2, 0.0, 0.0, 6.0]), np.array([0.3, 0.0, 0.0, 6.0]))
    assert not np.any(ctrl.tau)


def test_D_guard_and_saturation_flags(lib, resolved, model, paper_result):
    from runtime.resolve import pack
    g = ref.gains(resolved.p_ctrl, model.control)
    meas = np.concatenate([paper_result[k][50000] for k in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[k][50000] for k in ("qd", "dqd", "ddqd", "lambda_d")])
    strict = dict(g, guard=np.array([0.0, 1e6, 0.0, 1e-3, 1e-6]))
    with pytest.raises(errors.DSingular, match=r"Assumption 3.*\|det D\| = [0-9.e-]+ < \[guards\] det_D_min = 1e\+06"):
        Controller(lib, resolved.p_model, pack(model.control, **strict)).step(meas, r)
    # A ratio above 1 cannot hold (Hadamard): the scale-free D guard fires, and says so.
    above = dict(g, guard=np.array([0.0, 0.0, 0.0, 1e-3, 1.0 + 1e-9]))
    with pytest.raises(errors.DSingular, match=r"\|det D\| / prod \|D_ii\| = 1 < \[guards\] D_ratio_min = 1"):
        Controller(lib, resolved.p_model, pack(model.control, **above)).step(meas, r)
    limited = dict(g, tau_max=np.array([1.0, np.inf]))
    ctrl = Controller(lib, resolved.p_model, pack(model.control, **limited))
    tau = ctrl.step(meas, r)
    assert ctrl.status == Status.TAU_SATURATED
    assert abs(tau[0]) == 1.0


def _running(lib, resolved, paper_result, k=2000):
    """A controller some steps into the paper run (nonzero force state, estimator and offsets)."""
    ctrl = Controller(lib, resolved.p_model, resolved.p_ctrl)
    for j in range(0, k, 100):
        meas = np.concatenate([paper_result[s][j] for s in ("q", "dq", "theta", "dtheta", "lambda")])
        r = np.concatenate([paper_result[s][j] for s in ("qd", "dqd", "ddqd", "lambda_d")])
        ctrl.step(meas, r)
    meas = np.concatenate([paper_result[s][k] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[s][k] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    return ctrl, meas, r


@pytest.mark.parametrize("block,index,value,bit,exc", [
    ("eps", 0, 0.0, Status.NONFINITE_OUTPUT, errors.NonFiniteOutput),   # rho1^2 / 0 in (18)
    # Ac enters only the next force state: tau stays finite, and the API's output check must say so.
    ("Ac", 0, np.inf, Status.NONFINITE_OUTPUT, errors.NonFiniteOutput),
    ("guard", 0, 1e9, Status.J_SIGMA_SINGULAR, errors.JSigmaSingular),  # every J_sigma is "near singular"
    ("guard", 1, 1e9, Status.D_SINGULAR, errors.DSingular),
])
def test_each_fatal_bit_from_the_c_gives_zero_torque_and_an_untouched_state(lib, model, resolved, paper_result,
                                                                            block, index, value, bit, exc):
    ctrl, meas, r = _running(lib, resolved, paper_result)
    assert np.any(ctrl.state != 0)
    before, diag = ctrl.state.copy(), ctrl.diag.copy()
    ctrl.params[len(lib.manifest.param_names) + model.control[block].offset + index] = value
    with pytest.raises(exc) as ctrl_error:
        ctrl.step(meas, r)
    assert ctrl.status & bit
    np.testing.assert_array_equal(ctrl.tau, 0.0)
    np.testing.assert_array_equal(ctrl.state, before)  # the force state and the rest: not advanced
    g = model.diagnostics["guard"]
    if block == "guard":  # a refused step's diag says why: the values its guards judged
        np.testing.assert_allclose(ctrl.diag[g.offset:g.stop], ref.guards(meas[:2], resolved.p_model),
                                   rtol=1e-12, atol=1e-15)  # phi there is rounding, 7e-16
        assert f"< [guards] {GUARDS[index]} = 1e+09" in str(ctrl_error.value)
    else:
        np.testing.assert_array_equal(ctrl.diag, diag)


def test_a_nonfinite_torque_is_not_clipped_into_a_finite_one(lib, model, resolved, paper_result):
    """The clip would make an inf or NaN tau_alpha +-tau_max (C's fmax(NaN, -t) is -t), which no
    other output shows: rho3^2 / eps3 overflows in (24) alone. The law flags it as the fatal bit."""
    ctrl, meas, r = _running(lib, resolved, paper_result)
    base = len(lib.manifest.param_names)
    ctrl.params[base + model.control["tau_max"].offset] = 1e9  # finite, and far from this step's tau
    ctrl.step(meas, r)
    assert ctrl.status == 0
    before = ctrl.state.copy()
    ctrl.params[base + model.control["eps"].offset + 2] = 1e-308
    with pytest.raises(errors.NonFiniteOutput):
        ctrl.step(meas, r)
    assert ctrl.status & Status.NONFINITE_OUTPUT
    np.testing.assert_array_equal(ctrl.tau, 0.0)
    np.testing.assert_array_equal(ctrl.state, before)
    assert np.all(np.isfinite(ctrl.diag))  # nothing else would have said it


def test_the_plant_guard_bits_come_from_the_true_plant_alone(lib, model, resolved, paper_result):
    """P_robot_read judges the true J_sigma and D against the controller's thresholds, without the controller."""
    from runtime import realtime

    config = paper_result.config
    ref_rows = np.column_stack([paper_result[s][:3] for s in ("qd", "dqd", "ddqd", "lambda_d")])

    def plant_bits(guard):
        p_ctrl = resolved.p_ctrl.copy()
        g = model.control["guard"]
        p_ctrl[g.offset:g.stop] = guard
        res = dataclasses.replace(resolved, p_ctrl=p_ctrl)
        ctrl = Controller(lib, res.p_model, p_ctrl)
        robot = realtime.SimulatedRobot(config, lib, res, ctrl, paper_result.x0, ref_rows, 0)
        robot.read()
        return robot.plant_status

    # In GUARDS order: the absolute determinants, phi_max (the model's only), the two ratios.
    assert plant_bits([1e-3, 1e-6, 0.0, 1e-3, 1e-6]) == 0
    assert plant_bits([1e9, 1e-6, 0.0, 1e-3, 1e-6]) == Status.PLANT_J_SIGMA_SINGULAR
    assert plant_bits([1e-3, 1e9, 0.0, 1e-3, 1e-6]) == Status.PLANT_D_SINGULAR
    assert plant_bits([0.0, 0.0, 1e-30, 0.99, 1e-6]) == Status.PLANT_J_SIGMA_SINGULAR  # the ratio alone
    assert plant_bits([0.0, 0.0, 0.0, 1e-3, 1.0 + 1e-9]) == Status.PLANT_D_SINGULAR
    assert errors.fault_for(Status.PLANT_D_SINGULAR).__class__ is errors.PlantDSingular


def test_a_non_finite_controller_state_is_a_non_finite_input(lib, resolved, paper_result):
    ctrl, meas, r = _running(lib, resolved, paper_result)
    ctrl.state[ctrl.state.size // 2] = np.inf
    before = ctrl.state.copy()
    with pytest.raises(errors.NonFiniteInput):
        ctrl.step(meas, r)
    assert ctrl.status == Status.NONFINITE_INPUT
    np.testing.assert_array_equal(ctrl.tau, 0.0)
    np.testing.assert_array_equal(ctrl.state, before)


def test_reset_with_a_held_torque_is_p_init_held(paper_result, lib, model):
    """reset(tau_held) calls the C P_init_held: the state is zero but for tau_prev and held, and
    the first step gives tau_held; reset() is P_init again, and a bad torque is refused."""
    res = paper_result.resolved
    meas = np.concatenate([paper_result[s][0] for s in ("q", "dq", "theta", "dtheta", "lambda")])
    r = np.concatenate([paper_result[s][0] for s in ("qd", "dqd", "ddqd", "lambda_d")])
    ctrl = Controller(lib, res.p_model, res.p_ctrl)
    held = np.array([-6.0, -9.0])
    ctrl.state[:] = 7.0
    ctrl.reset(held)
    lay = model.state
    want = np.zeros(lay.size)
    want[lay["tau_prev"].offset:lay["tau_prev"].stop] = held
    want[lay["held"].offset] = 1.0
    np.testing.assert_array_equal(ctrl.state, want)
    np.testing.assert_allclose(ctrl.step(meas, r), held, rtol=0, atol=1e-12)
    ctrl.reset()
    assert not ctrl.state.any()
    with pytest.raises(ValueError, match="tau_held must be 2 finite torques"):
        ctrl.reset([1.0, np.nan])

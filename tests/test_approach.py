"""Getting into contact: the free-space law, the contact detector and the hand-over to the
constrained law (codegen/control.py), the free-space reference (runtime/references.py) and a
closed loop that starts 5 mm off a compliant wall."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import paper_numpy as ref
from codegen.config import ConfigError, parse
from codegen.contact import Contact
from codegen.functions import SymbolicModel, controller
from codegen.layout import Layout, control_layout
from codegen.spec import Structure
from codegen.status import Status
from runtime.loop import simulate
from runtime.resolve import P1, pack
from runtime.references import approach_profile

from conftest import PAPER
from test_config import _with

WALL = {"contact": "compliant", "stiffness": 1e5, "damping": 800.0}
FREE = {"K1": 8.0, "K2": 16.0, "K3": 10.0, "K4": 10.0, "eps": [0.1, 0.1, 0.1], "rho1": 1.0, "rho2": 5.0,
        "rho3": 20.0, "KI": 2.0}
APPROACH = {"distance": 0.005, "speed": 0.005, "threshold": [1.0], "debounce": 5}


def approach_data(**changes) -> dict:
    """The paper scenario 5 mm off a compliant wall; ``changes`` maps a dotted key to a value
    (None deletes it)."""
    added = [(("plant", "wall"), dict(WALL)), (("control", "free"), dict(FREE)),
             (("reference", "approach"), dict(APPROACH))]
    return _with(added + [(tuple(k.split(".")), v) for k, v in changes.items()])


@pytest.fixture(scope="module")
def model():
    return SymbolicModel.of(Structure(robot="paper_two_link", sigma=(1,), n_xc=2,
                                      contact=Contact(compliant=(True,), friction=(False,)), approach=True))


def free_gains(rng) -> dict:
    K1, K2 = rng.uniform(2, 20, 2), rng.uniform(2, 20, 2)
    A = rng.normal(size=(4, 4))
    rho = np.zeros((3, 5))
    rho[:, 0] = rng.uniform(0, 5, 3)
    rho[0, [1, 4]] = rng.uniform(0, 1, 2)
    rho[1, [1, 2, 4]] = rng.uniform(0, 1, 3)
    rho[2, 1:] = rng.uniform(0, 1, 4)
    return {"K1f": K1, "K2f": K2, "K3f": rng.uniform(2, 20, 2), "K4f": rng.uniform(2, 20, 2),
            "P1f": P1(K1, K2, A @ A.T + np.eye(4)), "epsf": rng.uniform(0.05, 1, 3), "rhof": rho,
            "KIf": rng.uniform(0, 5, 2), "threshold": [rng.uniform(0.5, 3)], "debounce": [float(rng.integers(1, 20))]}


def p_ctrl_of(envelope, model, gains) -> np.ndarray:
    """The paper law's random gains (conftest's envelope), then the free-space law's and the detector's."""
    base = control_layout(2, 1, 2)
    tail = Layout.of(*((b.name, b.shape) for b in model.control.blocks[len(base.blocks):]))
    return np.concatenate([envelope.p_ctrl(base), pack(tail, **gains)])


def free_law_by_hand(meas, qf, dqf, ddqf, z, p_model, G, kappa):
    """(12)-(24) with m = 0, line by line: D = K^-1 M, g = K^-1 h + q, B1 = [0; M^-1 K], the
    integral shaping of e1 by KIf, rho from rhof on the same signal norms as the paper's law."""
    q, dq, th, dth = meas[:2], meas[2:4], meas[4:6], meas[6:8]
    M, h = ref.M_h(q, dq, p_model)
    K, T, F = ref.KTF(p_model)
    D = np.diag(1 / K) @ M
    g = h / K + q
    B1 = np.vstack([np.zeros((2, 2)), np.linalg.solve(M, np.diag(K))])
    e1, e2 = q - qf, dq - dqf
    e1, e2, ddqf = e1 + G["KIf"] * z, e2 + G["KIf"] * e1, ddqf - G["KIf"] * e2
    r1 = np.concatenate([e1, e2])
    c = G["rhof"]
    rho1 = c[0, 0] + c[0, 1] * np.linalg.norm(r1) + c[0, 4] * np.linalg.norm(dq)
    th_d = D @ (ddqf - G["K1f"] * e1 - G["K2f"] * e2) + g - B1.T @ G["P1f"] @ r1 * rho1**2 / G["epsf"][0]
    e3 = th - th_d
    rho2 = c[1, 0] + c[1, 1] * np.linalg.norm(r1) + c[1, 2] * np.linalg.norm(e3) + c[1, 4] * np.linalg.norm(dq)
    beta = -B1.T @ G["P1f"] @ r1 - G["K3f"] * e3 - e3 * rho2**2 / G["epsf"][1] + kappa * dq
    e4 = dth - beta
    rho3 = (c[2, 0] + c[2, 1] * np.linalg.norm(r1) + c[2, 2] * np.linalg.norm(e3)
            + c[2, 3] * np.linalg.norm(e4) + c[2, 4] * np.linalg.norm(dq))
    ddq = np.linalg.solve(D, th - g)
    return T * (-e3 - G["K4f"] * e4 - e4 * rho3**2 / G["epsf"][2] + kappa * ddq) + F * dth - K * (q - th), th_d


def state(model, rng, phase, count=0.0, t_free=10.0, z_free=None):
    v = rng.uniform(-1, 1, model.state.size)
    lay = model.state
    for name, value in (("started", 1.0), ("phase", phase), ("count", count), ("t_free", t_free), ("t", 0.0)):
        v[lay[name].offset] = value
    if z_free is not None:
        v[lay["z_free"].offset:lay["z_free"].stop] = z_free
    return v


def test_before_contact_the_step_runs_the_free_space_law(model, envelope):
    """Phase 0, past the free law's start: tau and theta^d are the m = 0 law by hand, the APPROACH
    bit is set, and the constrained law's state (xc, t, offsets, integral) is held as it was."""
    f = controller(model)
    rng = envelope.rng
    lay, diag = model.state, model.diagnostics
    for _ in range(100):
        meas = envelope.measurement()
        meas[8] = 0.0  # in free space
        r = np.concatenate([envelope.reference(), rng.uniform(0.2, 2.0, 2), rng.uniform(-0.2, 0.2, 2),
                            rng.uniform(-0.5, 0.5, 2)])
        gains = free_gains(rng)
        p_model, p_ctrl = envelope.params(), p_ctrl_of(envelope, model, gains)
        z = rng.uniform(-0.05, 0.05, 2)
        xk = state(model, rng, phase=0.0, z_free=z)
        tau, xk_next, d, flags = (np.array(o).ravel() for o in f(meas, r, xk, p_model, p_ctrl))
        kappa = p_ctrl[model.control["feedforward"].offset]
        want_tau, want_th_d = free_law_by_hand(meas, r[4:6], r[6:8], r[8:10], z, p_model, gains, kappa)
        limit = p_ctrl[model.control["tau_max"].offset:model.control["tau_max"].stop]
        np.testing.assert_allclose(tau, np.clip(want_tau, -limit, limit), rtol=1e-10, atol=1e-9 * max(1, np.abs(want_tau).max()))
        np.testing.assert_allclose(d[diag["theta_d"].offset:diag["theta_d"].stop], want_th_d, rtol=1e-10, atol=1e-10)
        assert int(flags[0]) & Status.APPROACH
        for name in ("xc", "t", "offset", "z"):
            np.testing.assert_array_equal(xk_next[lay[name].offset:lay[name].stop], xk[lay[name].offset:lay[name].stop])
        np.testing.assert_allclose(xk_next[lay["z_free"].offset:lay["z_free"].stop], z + gains_period(p_ctrl, model)
                                   * (meas[:2] - r[4:6]), rtol=1e-12, atol=1e-15)
        assert xk_next[lay["phase"].offset] == 0.0


def gains_period(p_ctrl, model) -> float:
    return float(p_ctrl[model.control["period"].offset])


def test_the_detector_needs_debounce_samples_in_a_row(model, envelope):
    """count grows while the measured lambda exceeds its threshold and restarts below it; at
    debounce the phase turns 1 (the next sample is the first in contact), then 2, and stays."""
    f = controller(model)
    rng = envelope.rng
    gains = free_gains(rng)
    gains["threshold"], gains["debounce"] = [2.0], [3.0]
    p_model, p_ctrl = envelope.params(), p_ctrl_of(envelope, model, gains)
    r = np.concatenate([envelope.reference(), [0.4, 1.8], [0, 0], [0, 0]])
    xk = state(model, rng, phase=0.0)
    lay = model.state
    seen = []
    for lam in (2.5, 2.5, 1.0, 2.5, 2.5, 2.5, 0.5, 0.5):
        meas = envelope.measurement()
        meas[8] = lam
        _, xk, _, flags = (np.array(o).ravel() for o in f(meas, r, xk, p_model, p_ctrl))
        seen.append((xk[lay["count"].offset], xk[lay["phase"].offset], bool(int(flags[0]) & Status.APPROACH)))
    assert [s[0] for s in seen[:6]] == [1, 2, 0, 1, 2, 3]
    assert [s[1] for s in seen] == [0, 0, 0, 0, 0, 1, 2, 2]
    assert [s[2] for s in seen] == [True] * 6 + [False, False]  # the sample that detects still ran the free law


def test_the_first_sample_in_contact_is_the_plain_laws_first_sample(model, envelope):
    """Phase 1 runs the constrained law from its start, bumplessly: the same torque and state as the
    structure without an approach at its first sample (the estimator off, so nothing else differs)."""
    plain = SymbolicModel.of(Structure(robot="paper_two_link", sigma=(1,), n_xc=2,
                                       contact=Contact(compliant=(True,), friction=(False,))))
    f, g = controller(model), controller(plain)
    rng = envelope.rng
    for _ in range(50):
        meas, r4 = envelope.measurement(), envelope.reference()
        p_ctrl = p_ctrl_of(envelope, model, free_gains(rng))
        base = p_ctrl[:plain.control.size]
        p_model = envelope.params()
        xk_plain = np.zeros(plain.state.size)
        xk_plain[plain.state["xc"].offset:plain.state["xc"].stop] = rng.uniform(-1, 1, 2)
        xk = state(model, rng, phase=1.0)
        xk[:plain.state.size] = xk_plain
        xk[model.state["started"].offset] = 1.0  # the estimator has run, but it is off
        r = np.concatenate([r4, rng.uniform(-1, 1, 6)])
        got = [np.array(o).ravel() for o in f(meas, r, xk, p_model, p_ctrl)]
        want = [np.array(o).ravel() for o in g(meas, r4, xk_plain, p_model, base)]
        np.testing.assert_allclose(got[0], want[0], rtol=1e-12, atol=1e-12)
        lay = plain.state
        for name in ("xc", "t", "offset", "z"):
            np.testing.assert_allclose(got[1][lay[name].offset:lay[name].stop], want[1][lay[name].offset:lay[name].stop],
                                       rtol=1e-12, atol=1e-12)
        assert got[1][model.state["phase"].offset] == 2.0 and not int(got[3][0]) & Status.APPROACH


def test_the_free_space_reference_holds_then_closes_in_smoothly():
    """The approach profile: still until hold, speed reached over the ramp with no step, then constant,
    its distance the integral of its speed (checked by the trapezoid rule)."""
    t = np.linspace(-0.2, 2.0, 22001)
    dist, speed, accel = approach_profile(t, 0.005, 0.5)
    assert np.all(dist[t <= 0] == 0) and np.all(speed[t <= 0] == 0)
    np.testing.assert_allclose(speed[t >= 0.5], 0.005, rtol=1e-15)
    np.testing.assert_allclose(np.diff(dist), (speed[1:] + speed[:-1]) / 2 * np.diff(t), atol=1e-12)
    np.testing.assert_allclose(np.diff(speed), (accel[1:] + accel[:-1]) / 2 * np.diff(t), atol=1e-10)
    assert np.abs(np.diff(speed)).max() < 1e-5  # C1 at least: no step anywhere


def test_the_free_space_reference_rides_the_task_off_the_wall_then_closes_in(tmp_path):
    """The free-space reference follows the task's motion ``distance`` off the wall: its phi is
    -s(t), and its tip's height along the wall is that of the task's pose at the same time
    (q1 = 0.4 + 0.1 sin t, q2 on the wall's elbow branch, solved by hand), both to second order
    in s. Its velocity and acceleration are the rates of its position and velocity."""
    from runtime.references import APPROACH_RAMP, free_space_reference
    cfg = parse(approach_data(), tmp_path / "approach.toml")
    h = 1e-3
    t = np.arange(0.0, 4.0, h)
    rows = free_space_reference(cfg, t)
    qf, dqf, ddqf = rows[:, :2], rows[:, 2:4], rows[:, 4:]
    p = np.array(cfg.plant)
    w = ref.unpack(p)
    s = 0.005 - approach_profile(t - cfg.approach.hold, 0.005, APPROACH_RAMP)[0]
    assert s.max() == 0.005 and s.min() < -0.003  # it holds off, then aims past the wall
    phi = np.array([ref.phi(q, p) for q in qf]).ravel()
    assert np.abs(phi + s).max() < (s**2).max()
    q1 = 0.4 + 0.1 * np.sin(t)
    q12 = np.pi - np.arcsin((w["a"] - w["l1"] * np.sin(q1)) / w["l2"])
    height = w["l1"] * np.cos(q1) + w["l2"] * np.cos(q12)
    assert np.abs(w["l1"] * np.cos(qf[:, 0]) + w["l2"] * np.cos(qf[:, 0] + qf[:, 1]) - height).max() < (s**2).max()
    np.testing.assert_allclose(np.diff(qf, axis=0), (dqf[1:] + dqf[:-1]) / 2 * h, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.diff(dqf, axis=0), (ddqf[1:] + ddqf[:-1]) / 2 * h, rtol=0, atol=1e-6)


def test_an_approach_reaches_the_wall_and_holds_it(tmp_path):
    """The paper arm 5 mm off a compliant wall, approaching at 5 mm/s: contact within a few tenths of
    a second of when the reference gets there, no loss of contact after it, an impact below twice
    the peak lambda^d, and the paper's targets 3 s after contact."""
    cfg = parse(approach_data(), tmp_path / "approach.toml")
    result = simulate(cfg)
    m = result.metrics
    expected = 2.0 + 0.25 + 0.005 / 0.005  # hold (start_time), half the ramp, distance / speed
    assert abs(m["contact_time"] - expected) < 0.3
    before = result.t < m["contact_time"]
    assert np.all(result.row_status[before] & Status.APPROACH) and not np.any(result.row_status[~before] & Status.APPROACH)
    assert np.all(result["lambda"][~before, 0] > 0)
    # lambda_min judges the contact, not the free space before it, where lambda is 0
    assert m["lambda_min"] == result["lambda"][~before, 0].min() > 0
    assert abs(result["phi"][0, 0] + 0.005) < 5e-5  # it starts 5 mm off the wall (to first order)
    assert np.all(result["lambda"][result.t < 2.0, 0] == 0)  # and stays off it while it holds
    assert m["impact_force_max"] <= 2 * 10.0
    assert m["position_error_max"] <= 5e-3 and m["force_error_rms_relative"] <= 0.03


def test_the_impact_is_a_target_of_a_task_that_approaches(tmp_path):
    """[targets] impact_force_max: the run's peak lambda just after contact, checked like any target."""
    from runtime import verdict
    cfg = parse(approach_data(**{"targets": {"impact_force_max": 20.0}}), tmp_path / "approach.toml")
    result = simulate(cfg)
    impact = next(c for c in verdict.checks(result.metrics, cfg) if c.key == "impact_force_max")
    assert impact.passed and impact.value == result.metrics["impact_force_max"] > 0
    tight = dataclasses.replace(cfg, targets=dataclasses.replace(cfg.targets, impact_force_max=impact.value / 2))
    assert not verdict.passed(verdict.checks(result.metrics, tight))


@pytest.mark.parametrize("changes, message", [
    ({"reference.approach": None, "control.free": None, "targets": {"impact_force_max": 20.0}},
     r"\[targets.impact_force_max\] bounds the impact of a task with \[reference.approach\] only"),
    ({"plant.wall": None}, r"\[reference.approach\] needs every surface compliant"),
    ({"plant.wall": {"mu": 0.3}}, r"\[reference.approach\] needs every surface compliant"),
    ({"control.start_time": 0.0}, r"\[reference.approach\] needs \[control\] start_time > 0"),
    ({"reference.approach.speed": 0.0}, r"\[reference.approach.speed\] must be > 0"),
    ({"reference.approach.debounce": 0}, r"\[reference.approach.debounce\] must be >= 1"),
    ({"reference.approach.distance": None, "reference.approach.dist": 0.005},
     r"\[reference.approach.distance\] is missing \(is 'dist' a typo for it\?\)"),
    ({"control.free.K1": None}, r"\[control.free.K1\] is missing"),
    ({"reference.approach": None}, r"\[control.free\] sets the free-space law's gains, for a task with "
                                   r"\[reference.approach\] only"),
])
def test_bad_approach_configs_are_refused(tmp_path, changes, message):
    with pytest.raises(ConfigError, match=message):
        parse(approach_data(**changes), tmp_path / "bad.toml")


def test_without_an_approach_the_structure_is_the_plain_one(tmp_path):
    data = approach_data(**{"reference.approach": None, "control.free": None})
    cfg = parse(data, tmp_path / "plain.toml")
    assert not cfg.structure.approach and cfg.approach is None
    assert dataclasses.replace(cfg.structure, approach=True).name.endswith("_ap")


def test_the_example_of_a_rubbing_wall_reaches_it_and_keeps_it():
    """examples/contact/approach_friction.toml, which docs/how-to/contact.md draws: compliant, mu = 0.3, the
    law compensating it; the tip starts off the wall, reaches it, never leaves it again, and
    meets the paper's position target 3 s after contact."""
    from codegen.config import load_config
    cfg = load_config(PAPER.parent.parent / "examples" / "contact" / "approach_friction.toml")
    assert cfg.approach is not None and cfg.control.friction is not None and cfg.contact[0].mu == 0.3
    result = simulate(cfg)
    after = result.t >= result.metrics["contact_time"]
    assert 2.0 < result.metrics["contact_time"] < 4.0
    assert np.all(result["lambda"][after, 0] > 0) and result["slip"][after, 0].max() > 0.1
    assert result.metrics["position_error_max"] <= 5e-3


def test_the_approach_direction_moves_the_tip_straight_out(config):
    """away_from_surface on the paper arm: the tip's velocity J_p dq is along the wall's normal
    (x) only, and it changes phi by -1, checked with the hand-written tip Jacobian and J."""
    from runtime.references import away_from_surface
    from test_contact import tip_jacobian
    p = np.array(config.plant)
    for q in ([0.4, 1.8], [0.3, 2.0], [0.5, 1.6]):
        dq = away_from_surface(config.robot, np.array(q), p)
        Jx, Jz = tip_jacobian(np.array(q), p)
        assert abs(Jz @ dq) < 1e-12 and Jx @ dq == pytest.approx(-1.0, abs=1e-12)
        assert ref.J(np.array(q), p)[:, 0] @ dq == pytest.approx(-1.0, abs=1e-12)


def test_the_rigid_baseline_refuses_an_approach(tmp_path):
    from runtime.analyses.baseline import simulate_rigid
    from runtime.errors import InputError
    with pytest.raises(InputError, match=r"the rigid-joint baseline starts on the surface"):
        simulate_rigid(parse(approach_data(), tmp_path / "approach.toml"))


def test_simulate_says_when_contact_came_and_what_it_cost(tmp_path):
    import subprocess
    import sys
    from conftest import ROOT
    example = ROOT / "examples" / "contact" / "approach_friction.toml"
    run = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(example), "--out", str(tmp_path / "o"),
                          "--no-figure"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode in (0, 3), run.stderr
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("contact at t="))
    metrics = __import__("json").loads((tmp_path / "o" / "metrics.json").read_text())
    assert f"t={metrics['contact_time']:.4g} s" in line and f"impact {metrics['impact_force_max']:.3g} N" in line


CONTACT_TASK = PAPER.parent / "paper_fig4_contact.toml"


@pytest.mark.parametrize("seed", range(1, 7))
def test_the_contact_task_meets_its_targets(seed):
    """configs/paper_fig4_contact.toml on seeds 1-6 (model draw and sensor noise): the hardware
    arm reaches a compliant wall that rubs at mu = 0.3 from 5 mm off it, every [targets] entry
    holds, and the targets, written out on the run's own arrays: no loss of contact after it, an
    impact at most twice the peak lambda^d, and 3 s after contact 5e-3 rad, 5 % and 30 N m."""
    import tomllib
    from runtime import verdict
    data = tomllib.loads(CONTACT_TASK.read_text())
    data["model"]["seed"] = data["sensors"]["seed"] = seed
    cfg = parse(data, CONTACT_TASK)
    result = simulate(cfg)
    checks = verdict.checks(result.metrics, cfg)
    assert verdict.passed(checks), [c.line() for c in checks if not c.passed]
    touched = result.t >= result.metrics["contact_time"]
    assert np.all(result["lambda"][touched, 0] > 0)
    assert np.max(result["lambda"][touched & (result.t < result.metrics["contact_time"] + 2.0), 0]) <= 2 * 10.0
    after = result.t >= result.metrics["contact_time"] + 3.0
    assert np.max(np.abs(result["q"][after, 0] - result["qd"][after, 0])) <= 5e-3
    e = result["lambda"][after, 0] - result["lambda_d"][after, 0]
    assert np.sqrt(np.mean(e**2)) <= 0.05 * 10.0
    assert np.max(np.abs(result["tau_applied"])) <= 30.0
    assert result["slip"][after, 0].max() > 0.05 and result["friction"][after, 0].max() > 0.25 * 7.0  # it rubs

"""The true plant's contact models (codegen/contact.py) against equations written here in NumPy.

The paper arm's tip and its Jacobian are differentiated by hand below, and the
normal and friction forces are the formulas of the module's docstring: nothing
here calls CasADi except through the generated library under test.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import paper_numpy as ref
from codegen.config import load_config
from codegen.contact import Contact
from codegen.functions import SymbolicModel
from codegen.spec import Structure
from runtime.library import load
from runtime.loop import run_start
from runtime.resolve import simulation_vector

from conftest import PAPER

BAUMGARTE = (20.0, 20.0)


def wall_config(tmp_path, wall: str, name: str = "wall.toml"):
    """The paper scenario with a [plant.wall] table of ``wall``'s lines."""
    text = PAPER.read_text()
    head, tail = text.split("\n[model]", 1)
    path = tmp_path / name
    path.write_text(f"{head}\n[plant.wall]\n{wall}\n\n[model]{tail}")
    return load_config(path)


def tip_jacobian(q, p):
    """d(x, z)/dq of the tip x = l1 sin q1 + l2 sin(q1+q2), z = l1 cos q1 + l2 cos(q1+q2), by hand."""
    s = ref.unpack(p)
    l1, l2 = s["l1"], s["l2"]
    return np.array([[l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]), l2 * np.cos(q[0] + q[1])],
                     [-l1 * np.sin(q[0]) - l2 * np.sin(q[0] + q[1]), -l2 * np.sin(q[0] + q[1])]])


def coulomb(v, w):
    """mu(v) v / sqrt(v^2 + v_smooth^2) along the wall (the tangent is z), Stribeck's mu(v)."""
    mu = w["mu"] + (w["mu_static"] - w["mu"]) * np.exp(-v**2 / w["v_stribeck"] ** 2)
    return mu * v / np.sqrt(v**2 + w["v_smooth"] ** 2)


def numpy_rhs(x, tau, p, w, compliant: bool):
    """x' of (1)-(2) with the wall's contact, from the equations: the rigid row's lambda and q''
    solve [M, J + Jz^T mu u; J^T, 0] [q''; lambda] = [f - viscous v Jz^T; c]."""
    q, dq, th, dth = x[:2], x[2:4], x[4:6], x[6:]
    M, h = ref.M_h(q, dq, p)
    K, T, F = ref.KTF(p)
    Jm = ref.J(q, p)
    Jz = tip_jacobian(q, p)[1]
    v = Jz @ dq  # the wall is vertical: the slip is the tip's z velocity
    f = -h - K * (q - th) - w["viscous"] * v * Jz
    if compliant:
        delta, ddelta = ref.phi(q, p)[0], (Jm.T @ dq)[0]
        lam = max(w["stiffness"] * delta + w["damping"] * ddelta, 0.0) if delta > 0 else 0.0
        ddq = np.linalg.solve(M, f - Jm[:, 0] * lam - coulomb(v, w) * lam * Jz)
    else:
        a, b = BAUMGARTE
        A = np.block([[M, (Jm[:, 0] + coulomb(v, w) * Jz)[:, None]], [Jm.T, np.zeros((1, 1))]])
        c = -ref.Jdot_t_dq(q, dq, p) - 2 * a * (Jm.T @ dq) - b**2 * ref.phi(q, p)
        sol = np.linalg.solve(A, np.concatenate([f, c]))
        ddq, lam = sol[:2], sol[2]
    return np.concatenate([dq, ddq, dth, (tau - F * dth + K * (q - th)) / T]), lam


def sliding_start(cfg, lib, slip: float):
    """The scenario's start on the wall, the tip sliding down it at ``slip`` m/s, the motors held."""
    p = np.array(cfg.plant)
    _, _, x0 = run_start(cfg, lib, p, np.zeros(1))
    q = x0[:2]
    J = ref.J(q, p)[:, 0]
    Jz = tip_jacobian(q, p)[1]
    # q' along the wall (J^T q' = 0) with the tip's z velocity = slip.
    tangent = np.array([J[1], -J[0]])
    dq = tangent * slip / (Jz @ tangent)
    x0 = np.concatenate([q, dq, x0[4:6], np.zeros(2)])
    K, _, _ = ref.KTF(p)
    tau = -K * (q - x0[4:6])  # what holds the motors where they are
    return p, x0, tau


WALLS = {
    "rigid, Coulomb": ('mu = 0.4', False),
    "rigid, Stribeck and viscous": ('mu = 0.3\nmu_static = 0.5\nv_stribeck = 0.05\nviscous = 2.0\nv_smooth = 0.01',
                                    False),
    "compliant, Coulomb": ('contact = "compliant"\nstiffness = 2e4\ndamping = 50.0\nmu = 0.4', True),
}


@pytest.mark.parametrize("case", list(WALLS))
def test_a_passive_arm_sliding_on_the_wall_matches_scipy(tmp_path, case):
    """The generated plant's RK4 at 1e-4 s against SciPy's DOP853 at 1e-12 on the equations above,
    while the tip slides down the wall (0.04 s) and after friction has stopped it (0.3 s): the
    same trajectory to RK4's own accuracy, with lambda > 0 throughout."""
    wall, compliant = WALLS[case]
    cfg = wall_config(tmp_path, wall)
    lib = load(cfg.structure)
    p, x0, tau = sliding_start(cfg, lib, slip=-0.3)
    w = dataclasses.asdict(cfg.contact[0])
    p_sim = simulation_vector(cfg, lib.manifest.layouts["simulation"])
    h, marks = cfg.simulation.h, (400, 3000)
    x, got = x0.copy(), {}
    for k in range(1, marks[-1] + 1):
        x = lib.plant_rk4(x, tau, p, p_sim)[0].copy()
        if k in marks:
            got[k] = x
    sol = solve_ivp(lambda t, y: numpy_rhs(y, tau, p, w, compliant)[0], (0, marks[-1] * h), x0,
                    method="DOP853", rtol=1e-12, atol=1e-12, t_eval=[k * h for k in marks])
    slip = [tip_jacobian(y[:2], p)[1] @ y[2:4] for y in sol.y.T]
    assert -0.25 < slip[0] < -0.02 and abs(slip[1]) < 1e-3  # slowed by friction, then stopped
    for k, expected in zip(marks, sol.y.T):
        assert numpy_rhs(expected, tau, p, w, compliant)[1] > 3.0  # still pressing
        np.testing.assert_allclose(got[k], expected, rtol=0, atol=1e-8)
        # lambda as the plant reports it (the measured one), against the equations at the same state
        np.testing.assert_allclose(lib.plant_output(got[k], p, p_sim)[0],
                                   numpy_rhs(got[k], tau, p, w, compliant)[1], rtol=1e-10, atol=1e-10)


def test_friction_slows_the_slide_and_its_absence_does_not(tmp_path):
    """Bug guard for a friction force with the wrong sign or none at all: with mu the slip decays,
    without it (rigid, frictionless) the same start keeps more speed."""
    out = {}
    for wall, key in (("mu = 0.6", "friction"), ('contact = "rigid"', "none")):
        cfg = wall_config(tmp_path, wall, f"{key}.toml")
        lib = load(cfg.structure)
        p, x, tau = sliding_start(cfg, lib, slip=-0.3)
        p_sim = simulation_vector(cfg, lib.manifest.layouts["simulation"])
        for _ in range(1000):
            x = lib.plant_rk4(x, tau, p, p_sim)[0].copy()
        out[key] = tip_jacobian(x[:2], p)[1] @ x[2:4]
    assert abs(out["friction"]) < abs(out["none"]) - 0.05


@pytest.mark.parametrize("law, depth, rate, expected", [
    ("kelvin_voigt", 1e-4, 0.0, 1e5 * 1e-4),
    ("kelvin_voigt", 1e-4, 0.02, 1e5 * 1e-4 + 300 * 0.02),
    ("kelvin_voigt", 1e-4, -0.05, 0.0),           # leaving faster than the spring pushes: no pull
    ("kelvin_voigt", -1e-4, 0.02, 0.0),           # off the wall
    ("hunt_crossley", 1e-4, 0.02, 1e5 * 1e-4 + 300 * 1e-4 * 0.02),
    ("hunt_crossley", 2e-3, -0.5, 1e5 * 2e-3 + 300 * 2e-3 * -0.5),
])
def test_the_compliant_normal_force_is_its_formula(tmp_path, law, depth, rate, expected):
    """lambda = max(0, k delta + d delta' [x delta for Hunt-Crossley]) where delta = phi > 0, else 0."""
    cfg = wall_config(tmp_path, f'contact = "compliant"\nstiffness = 1e5\ndamping = 300.0\ndamping_model = "{law}"')
    lib = load(cfg.structure)
    p = np.array(cfg.plant)
    s = ref.unpack(p)
    q = np.array([0.4, 0.0])
    # q2 with the tip at x = a + depth, and q' with phi' = J^T q' = rate
    q[1] = np.pi - q[0] - np.arcsin((s["a"] + depth - s["l1"] * np.sin(q[0])) / s["l2"])
    J = ref.J(q, p)[:, 0]
    dq = J * rate / (J @ J)
    np.testing.assert_allclose(ref.phi(q, p), [depth], atol=1e-14)
    x = np.concatenate([q, dq, q, dq])
    lam = lib.plant_output(x, p, simulation_vector(cfg, lib.manifest.layouts["simulation"]))[0]
    np.testing.assert_allclose(lam, [expected], rtol=1e-12, atol=1e-12)


def test_absent_or_default_contact_keys_leave_the_paper_plant_as_it_is(tmp_path):
    """No [plant.wall], or one saying only contact = "rigid": the paper's structure, its name and
    library, and a p_sim of the step and Baumgarte terms alone."""
    plain = load_config(PAPER)
    rigid = wall_config(tmp_path, 'contact = "rigid"')
    assert plain.structure == rigid.structure
    assert plain.structure.contact is None and plain.structure.name == "fjr_paper_two_link_s2_c2"
    assert SymbolicModel.of(plain.structure).simulation.names() == ("h", "baumgarte")
    with_friction = wall_config(tmp_path, "mu = 0.0", "mu0.toml")  # a friction key, even at 0: a rubbing plant
    assert with_friction.structure.contact == Contact(compliant=(False,), friction=(True,))
    assert with_friction.structure.name == "fjr_paper_two_link_s2_c2_krf"


def test_a_contact_needs_as_many_rows_as_the_robot_has():
    with pytest.raises(ValueError, match="contact given for 2 rows"):
        SymbolicModel.of(Structure(robot="paper_two_link", sigma=(1,), n_xc=2,
                                   contact=Contact(compliant=(True, True), friction=(False, False))))

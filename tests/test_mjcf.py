"""The MuJoCo model of the true plant against the project's own: mass matrix, bias, springs, a free
motion, and the contact's normal force against its stiffness."""

from __future__ import annotations


import casadi as ca
import mujoco
import numpy as np
import pytest

from codegen.config import load_config
from conftest import ROOT
from runtime import mjcf
from runtime.library import load
from runtime.loop import run_start
from runtime.resolve import simulation_vector

PLANTS = ["paper_fig4.toml", "three_link_wall.toml", "ur5_table.toml"]


def _model(name: str):
    config = load_config(ROOT / "configs" / name)
    lib = load(config.structure)
    _, _, x0 = run_start(config, lib, np.array(config.plant))
    built = mjcf.build(config, x0[:config.robot.n])
    return config, lib, x0, built, built.model


def _vm(config):
    """M(q), h(q, q') and K, T, F of the config's robot, by the CasADi VM from its symbolic model."""
    n, p = config.robot.n, ca.SX.sym("p", len(config.plant))
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    M = ca.Function("M", [q, p], [config.robot.mass_matrix(q, p)])
    h = ca.Function("h", [q, dq, p], [config.robot.bias(q, dq, p)])
    diag = ca.Function("d", [p], [config.robot.stiffness(p), config.robot.motor_inertia(p),
                                  config.robot.motor_friction(p)])
    return M, h, [np.array(v).ravel() for v in diag(config.plant)]


@pytest.mark.parametrize("name", PLANTS)
def test_mass_matrix_bias_and_springs_are_the_models_at_100_random_states(name):
    """Link block of M, the link side's bias less its passive torques (h - K (theta - q)), and the
    rotors' (T on the diagonal, F theta' + K (theta - q) passive, nothing else) to 1e-10, relative.
    The UR5's links are MuJoCo's import of its URDF, with the tool body the config mounts."""
    config, _, _, _, model = _model(name)
    data = mujoco.MjData(model)
    M_vm, h_vm, (K, T, F) = _vm(config)
    n, p = config.robot.n, np.array(config.plant)
    joints = mjcf.describe(config).joints
    order = mjcf.qpos_addresses(model, [*joints, *(f"theta{j}" for j in range(1, n + 1))])
    rng = np.random.default_rng(7)
    worst = dict(M=0.0, link=0.0, rotor=0.0)
    for _ in range(100):
        q, dq, th, dth = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        data.qpos[order], data.qvel[order] = np.r_[q, th], np.r_[dq, dth]  # hinges: qpos and qvel alike
        mujoco.mj_forward(model, data)
        M = np.zeros((2 * n, 2 * n))
        mujoco.mj_fullM(model, data, M)
        M = M[np.ix_(order, order)]
        Mv, hv = np.array(M_vm(q, p)), np.array(h_vm(q, dq, p)).ravel()
        worst["M"] = max(worst["M"], np.abs(M[:n, :n] - Mv).max() / np.abs(Mv).max(),
                         np.abs(M[:n, n:]).max(), np.abs(np.diag(M[n:, n:]) - T).max() / T.max())
        forces = (data.qfrc_bias - data.qfrc_passive)[order]
        link = forces[:n]
        worst["link"] = max(worst["link"], np.abs(link - (hv - K * (th - q))).max() / max(1.0, np.abs(hv).max()))
        rotor = forces[n:]
        worst["rotor"] = max(worst["rotor"], np.abs(rotor - (F * dth + K * (th - q))).max())
    assert max(worst.values()) <= 1e-10, worst


def test_a_free_motion_is_our_plants_to_1e_6_rad():
    """One second with zero torque, away from the wall (a compliant one pushes nothing there):
    MuJoCo's RK4 and the generated plant's RK4 at the same step."""
    config = load_config(ROOT / "configs" / "paper_fig4_contact.toml")
    lib = load(config.structure)
    n, p = config.robot.n, np.array(config.plant)
    q0, dq0 = np.array([-0.3, 0.5]), np.array([0.4, -0.2])
    x = np.r_[q0, dq0, q0 + 0.05, dq0]  # the springs loaded: the motors pull the links
    built = mjcf.build(config, q0)
    model = built.model
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = np.r_[x[:n], x[2 * n:3 * n]], np.r_[x[n:2 * n], x[3 * n:]]
    p_sim = simulation_vector(config, lib.manifest.layouts["simulation"])
    h = config.simulation.control_period / config.simulation.substeps
    assert model.opt.timestep == h
    worst = 0.0
    for _ in range(int(round(1.0 / h))):
        x = lib.plant_rk4(x, np.zeros(n), p, p_sim)[0].copy()
        mujoco.mj_step(model, data)
        worst = max(worst, np.abs(data.qpos[:n] - x[:n]).max(), np.abs(data.qpos[n:] - x[2 * n:3 * n]).max())
    assert data.ncon == 0 and np.abs(x[:n] - q0).max() > 0.1  # it moved, and never touched
    assert worst <= 1e-6, worst


@pytest.mark.parametrize("stiffness", [1e4, 1e5, 1e6])
def test_a_compliant_surfaces_normal_force_at_rest_is_its_stiffness_times_the_depth(tmp_path, stiffness):
    """The tip pressed into the wall at several depths and held (no motion): MuJoCo's normal force
    fitted against the depth has the config's stiffness for slope, to 0.5 %."""
    text = (ROOT / "configs" / "paper_fig4.toml").read_text()
    head, tail = text.split("\n[model]", 1)
    path = tmp_path / "wall.toml"
    path.write_text(f'{head}\n[plant.wall]\ncontact = "compliant"\nstiffness = {stiffness}\ndamping = 100.0\n'
                    f"\n[model]{tail}")
    config = load_config(path)
    lib = load(config.structure)
    _, _, x0 = run_start(config, lib, np.array(config.plant))
    n = config.robot.n
    model = mjcf.build(config, x0[:n]).model
    data = mujoco.MjData(model)
    plant_a = dict(zip(config.robot.param_names, config.plant))["a"]
    depths, forces = [], []
    for q2 in np.linspace(x0[1] - 2e-3, x0[1] - 1e-4, 6):  # the elbow bent toward the wall
        data.qpos[:] = np.r_[x0[0], q2, x0[0], q2]
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        tip_x = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")][0]
        assert data.ncon == 1
        f6 = np.zeros(6)
        mujoco.mj_contactForce(model, data, 0, f6)
        depths.append(tip_x - plant_a)
        forces.append(f6[0])
    slope, intercept = np.polyfit(depths, forces, 1)
    assert min(depths) > 0
    assert slope == pytest.approx(stiffness, rel=5e-3) and abs(intercept) <= 5e-3 * max(forces)


def test_the_surface_is_where_the_config_puts_it_and_a_plant_mujoco_cannot_express_is_named():
    from runtime import mjplant

    config = load_config(ROOT / "configs" / "paper_fig4.toml")
    _, x0, built = mjplant.start(config, load(config.structure))
    model = built.model
    data = mujoco.MjData(model)
    n = config.robot.n
    data.qpos[:] = np.r_[x0[:n], x0[2 * n:3 * n]]
    mujoco.mj_forward(model, data)
    tip = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")]
    a = dict(zip(config.robot.param_names, config.plant))["a"]
    assert tip[0] - a == pytest.approx(built.depth[0], abs=1e-12)  # the start is pressed to its depth
    # ... where MuJoCo's wall pushes with lambda^d(0) = 5 N (to A/R: the start is not at rest).
    from runtime import mjplant as mp
    plant = mp.MujocoPlant(model, mjcf.describe(config))
    plant.set_state(x0)
    lam = np.zeros(1)
    plant.normal_forces(lam)
    assert lam[0] == pytest.approx(5.0, rel=1e-2)
    with pytest.raises(mjcf.UnsupportedPlant, match=r"surfaces\[0\] is a 'circle'"):
        mjcf.describe(load_config(ROOT / "configs" / "four_link_arc.toml"))


def test_the_mjcf_written_to_a_file_loads_in_mujoco(tmp_path):
    _, _, _, built, _ = _model("three_link_wall.toml")
    path = tmp_path / "model.xml"
    path.write_text(built.xml)
    model = mujoco.MjModel.from_xml_path(str(path))
    assert (model.nq, model.nu, model.ntendon) == (6, 3, 3)

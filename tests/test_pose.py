"""`pose`: a contact pose for a URDF arm, checked against Pinocchio's kinematics and the URDF's limits."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin  # the independent kinematics
import pytest

from codegen.config import load_config
from codegen.selection import coarse_motion
from runtime.analyses import pose
from test_urdf import URDF, vendor_urdf

ROOT = URDF.parent.parent


def _vendor_task(tmp_path: Path, urdf: str, joints: list[str], tool: str, sigma: int, table_z: float,
                 locked: dict[str, float] | None = None, template: str = "ur5_table.toml") -> Path:
    """A table task for a vendor arm as a new user writes it: a shipped UR5 task's sections, this
    arm's joint names (and its ``locked`` ones), its flange with a 10 cm pad, a table top table_z
    above the base, every driver at 0."""
    (tmp_path / "arm.urdf").write_text(vendor_urdf(urdf))
    n = len(joints)
    rows = ",\n".join(f'  {{ name = "{j}", k = 1.0e4, t = 0.1, f = 1.0, c = 0.01 }}' for j in joints)
    drivers = [j for j in range(1, n + 1) if j != sigma]
    q = ",\n".join(f"  {{ joint = {j}, offset = 0.0, amplitude = {0.1 if j == drivers[0] else 0.0}, omega = 1.0, "
                   f"phase = 0.0 }}" for j in drivers)
    text = (ROOT / "configs" / template).read_text()
    head, rest = text.split("[model]", 1)
    plant = (f'robot = "urdf"\n\n[plant]\nurdf = "arm.urdf"\ntool = "{tool}"\ntcp = [0.0, 0.0, 0.10]\n'
             f"g = 9.80665\npayload = 0.0\njoints = [\n{rows},\n]\n"
             + (f"locked = {{ {', '.join(f'{k} = {v}' for k, v in locked.items())} }}\n" if locked else "")
             + 
             f"surfaces = [{{ type = \"plane\", px = 0.0, py = 0.0, pz = {table_z}, nx = 0.0, ny = 0.0, nz = -1.0 }}]\n\n")
    rest = "[model]" + rest
    rest = rest.replace("sigma = [2]", f"sigma = [{sigma}]")
    start, end = rest.index("[reference]"), rest.index("lambda = [")
    rest = rest[:start] + f"[reference]\nq = [\n{q},\n]\n" + rest[end:]
    rest = rest.replace("q_sigma_guess = [-1.3]", "q_sigma_guess = [0.0]")
    path = tmp_path / "task.toml"
    path.write_text(plant + rest)
    return path


def _tcp(urdf: str, tool: str, q: np.ndarray, locked: dict[str, float] | None = None,
         tcp=(0.0, 0.0, 0.10)) -> tuple[np.ndarray, np.ndarray]:
    """The pad's position and the tool frame's rotation, by Pinocchio from the vendor's file (a
    continuous joint's q as its cos and sin; ``locked`` joints at their values)."""
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    values = dict(locked or {})
    config, k = [], 0
    for i in range(1, model.njoints):
        name = model.names[i]
        if name in values:
            config.append([values[name]])
        elif model.joints[i].nq == 2:
            config.append([np.cos(q[k]), np.sin(q[k])])
            k += 1
        else:
            config.append([q[k]])
            k += 1
    pin.framesForwardKinematics(model, data, np.concatenate(config))
    oMf = data.oMf[model.getFrameId(tool)]
    return oMf.translation + oMf.rotation @ np.array(tcp), oMf.rotation


FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


@pytest.mark.parametrize("urdf, joints, tool, sigma, table_z, locked", [
    ("ur5_robot.urdf", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                        "wrist_2_joint", "wrist_3_joint"], "tool0", 2, 0.1, None),
    ("ur10_robot.urdf", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                         "wrist_2_joint", "wrist_3_joint"], "tool0", 2, 0.1, None),
    ("xarm7.urdf", [f"joint{i}" for i in range(1, 8)], "link_eef", 2, 0.1, None),
    ("panda.urdf", [f"panda_joint{i}" for i in range(1, 8)], "panda_link8", 2, 0.2, FINGERS),
    # three continuous joints, which have no position limits
    ("kinova.urdf", [f"j2s6s200_joint_{i}" for i in range(1, 7)], "j2s6s200_end_effector", 2, 0.1, None),
], ids=["ur5", "ur10", "xarm7", "panda", "kinova"])
def test_a_pose_puts_the_pad_on_the_table_along_its_normal_inside_every_limit(tmp_path, urdf, joints, tool,
                                                                             sigma, table_z, locked):
    config = load_config(_vendor_task(tmp_path, urdf, joints, tool, sigma, table_z, locked))
    found = pose.solve(config)
    x, R = _tcp(vendor_urdf(urdf), tool, found.q, locked)
    assert abs(x[2] - table_z) < 1e-9                              # on the table top
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-6)  # the tool's z axis down, the way it pushes
    for q, lim, margin in zip(found.q, config.joint_limits, found.margins):
        if lim.lower is None:  # a continuous joint
            assert margin == np.inf
            continue
        assert lim.lower + pose.LIMIT_MARGIN * 0.99 <= q <= lim.upper - pose.LIMIT_MARGIN * 0.99, lim
        assert margin == pytest.approx(min(q - lim.lower, lim.upper - q))
    # Far from both assumptions' guards, by the config's own thresholds.
    assert found.J_sigma_ratio > 10 * config.guards.J_sigma_ratio_min
    assert found.D_ratio > 10 * config.guards.D_ratio_min


def test_the_posed_config_keeps_its_comments_and_its_motion_stays_on_the_table(tmp_path):
    path = _vendor_task(tmp_path, "xarm7.urdf", [f"joint{i}" for i in range(1, 8)], "link_eef", 2, 0.1)
    config = load_config(path)
    found = pose.solve(config)
    posed = tmp_path / "posed.toml"
    pose.write(config, found, posed)
    text = posed.read_text()
    assert "# The position loop" in text and "posed by `fjr pose`" in text  # the UR5 task's comments, kept
    again = load_config(posed)
    q = np.zeros(7)
    q[list(again.drivers)] = [s.offset for s in again.q_d]
    q[[j for j in range(7) if j not in again.drivers]] = again.q_sigma_guess
    np.testing.assert_allclose(q, found.q, atol=1e-6)
    t, qs, _ = coarse_motion(again)  # the base's 0.1 rad sweep about the pose keeps the pad on the table
    assert len(t) > 100 and np.all(np.isfinite(qs))


def test_a_posed_copy_written_elsewhere_still_finds_its_urdf(tmp_path):
    """The template names its URDF relative to itself: a copy posed into another directory must
    name the same file from there, or it cannot be loaded."""
    config = load_config(ROOT / "configs" / "urdf_table.toml")
    elsewhere = tmp_path / "a" / "b"
    elsewhere.mkdir(parents=True)
    pose.write(config, pose.solve(config), elsewhere / "posed.toml")
    again = load_config(elsewhere / "posed.toml")
    assert again.structure.arm == config.structure.arm  # the same URDF, read from the same file


def test_pose_on_the_command_line_writes_the_config_and_prints_each_margin(tmp_path):
    path = _vendor_task(tmp_path, "xarm7.urdf", [f"joint{i}" for i in range(1, 8)], "link_eef", 2, 0.1)
    out = tmp_path / "posed.toml"
    proc = subprocess.run([sys.executable, "-m", "runtime", "pose", str(path), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and proc.stdout.count("margin") == 7 and "joint 4 (joint4)" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "runtime", "pose", str(path), "--out", str(out), "--near", "0,1"],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert bad.returncode == 2 and bad.stderr.strip() == "error: --near must give 7 joint angles (rad), got 2"


def test_pose_refuses_an_arm_that_is_not_a_urdf(tmp_path):
    from runtime.errors import InputError

    with pytest.raises(InputError, match="pose solves for a URDF arm"):
        pose.solve(load_config(ROOT / "configs" / "paper_fig4.toml"))


VENDOR_ARMS = [
    ("ur5_robot.urdf", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                        "wrist_2_joint", "wrist_3_joint"], "tool0", 0.1, None),
    ("ur10_robot.urdf", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                         "wrist_2_joint", "wrist_3_joint"], "tool0", 0.1, None),
    ("xarm7.urdf", [f"joint{i}" for i in range(1, 8)], "link_eef", 0.1, None),
    ("panda.urdf", [f"panda_joint{i}" for i in range(1, 8)], "panda_link8", 0.2, FINGERS),
    ("kinova.urdf", [f"j2s6s200_joint_{i}" for i in range(1, 7)], "j2s6s200_end_effector", 0.1, None),
]


@pytest.mark.slow
@pytest.mark.parametrize("urdf, joints, tool, table_z, locked", VENDOR_ARMS,
                         ids=["ur5", "ur10", "xarm7", "panda", "kinova"])
def test_a_vendor_arm_goes_from_its_unchanged_urdf_to_a_passing_table_task(tmp_path, urdf, joints, tool, table_z,
                                                                           locked):
    """The vendor file as published, the template's designed gains and held start, a 1 kg tool on
    its flange: pose, modes, then simulate, with no other edit. Every mode decays and every target
    is met. The arm is built on first use (30 to 100 s)."""
    path = _vendor_task(tmp_path, urdf, joints, tool, 2, table_z, locked, template="urdf_table.toml")
    path.write_text(path.read_text().replace(
        "tcp = [0.0, 0.0, 0.10]\n",
        "tcp = [0.0, 0.0, 0.10]\ntool_body = { mass = 1.0, com = [0.0, 0.0, 0.05], inertia = [3e-3, 3e-3, 2e-3] }\n"))
    posed = tmp_path / "posed.toml"
    for args in (["pose", str(path), "--out", str(posed)], ["modes", str(posed)],
                 ["simulate", str(posed), "--no-figure", "--out", str(tmp_path / "run")]):
        proc = subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT,
                              timeout=900)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "note: gains by the design rule" in proc.stdout and "verdict: PASS" in proc.stdout


def test_a_mimic_joint_listed_as_a_joint_is_refused_with_the_joint_it_follows(tmp_path):
    """The Panda's second finger mimics its first: the law cannot drive it on its own."""
    from codegen.config import ConfigError

    joints = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint2"]
    path = _vendor_task(tmp_path, "panda.urdf", joints, "panda_link8", 2, 0.2, {"panda_finger_joint1": 0.0})
    with pytest.raises(ConfigError, match=r"\[plant.joints\[7\].name\] 'panda_finger_joint2' mimics "
                                          r"'panda_finger_joint1' in arm.urdf, and the law drives each joint on its "
                                          r"own: lock it instead \(\[plant\] locked = \{ panda_finger_joint2 = 0.0 \}\)"):
        load_config(path)

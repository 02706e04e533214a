"""An explicit model: written as a [model] table, read back exactly, and run as the plant's own
values would be."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from codegen.config import ConfigError, load_config, model_parameters
from codegen.robots.urdf import Inertial
from conftest import HARDWARE, ROOT
from runtime.modelfile import model_document

CONFIGS = ROOT / "configs"


def _explicit(tmp_path, source, values=None, box=None, inline=False):
    """A copy of ``source`` whose [model] gives ``values`` (default: the plant's), from a file
    beside it or inline; its URDF path made absolute so the copy reads the shipped arm."""
    config = load_config(source)
    text = source.read_text()
    text = re.sub(r'urdf = "([^"]+)"', lambda m: f'urdf = "{(source.parent / m[1]).resolve()}"', text)
    text = re.sub(r"\[model\]\nmismatch = [^\n]*\nseed = [^\n]*\n", "", text)
    doc = model_document(config, config.plant if values is None else values, box)
    if inline:
        text += "\n" + doc
    else:
        (tmp_path / "identified.toml").write_text(doc)
        text = 'model = "identified.toml"\n' + text
    path = tmp_path / source.name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["paper_fig4.toml", "three_link_wall.toml", "ur5_table.toml"])
@pytest.mark.parametrize("inline", [False, True])
def test_a_written_model_reads_back_exactly(tmp_path, name, inline):
    """Every family's keys: the values and the box come back to the bit, the arm is [plant]'s."""
    source = CONFIGS / name
    config = load_config(source)
    rng = np.random.default_rng(4)
    values = np.array(config.plant) * rng.uniform(0.8, 1.2, len(config.plant))
    surfaces = [k for k in config.robot.param_names if re.match(r"s\d+_", k)]
    values[[config.robot.param_names.index(k) for k in surfaces]] = [
        config.plant[config.robot.param_names.index(k)] for k in surfaces]  # the task's surfaces stay
    k1 = config.robot.param_names.index("k1")
    box = {"k1": (values[k1] * 0.9, values[k1] * 1.05)}
    read = load_config(_explicit(tmp_path, source, values, box, inline))
    assert np.array_equal(model_parameters(read), values)
    assert read.plant == config.plant and read.arm == config.arm and read.surfaces == config.surfaces
    assert read.box.boxed(read.robot.param_names) == ("k1",)
    assert (read.box.lower[k1], read.box.upper[k1]) == box["k1"]
    assert read.uncertainty == pytest.approx(0.1)
    assert read.model_file == (None if inline else "identified.toml")


@pytest.mark.parametrize("source", [HARDWARE, pytest.param(CONFIGS / "paper_fig4_contact.toml", marks=pytest.mark.slow)],
                         ids=["hardware", "contact"])
def test_a_model_equal_to_the_plant_runs_bit_identical_to_no_mismatch(tmp_path, source):
    """The hardware task (quantised, noisy, late sensors) and the compliant, rubbing wall
    approached from free space: the same trajectory and metrics, byte for byte, as [model]
    mismatch = 0; and the firmware header holds the same numbers."""
    zero = tmp_path / "zero"
    zero.mkdir()
    plain = zero / source.name
    plain.write_text(source.read_text().replace("mismatch = 0.10", "mismatch = 0.0"))
    explicit = _explicit(tmp_path, source)
    outs = []
    for path, out in ((plain, tmp_path / "a"), (explicit, tmp_path / "b")):
        proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(path), "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        header = tmp_path / f"{out.name}.h"
        proc = subprocess.run([sys.executable, "-m", "runtime", "export-scenario", str(path), "--out", str(header)],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
        outs.append((out, header))
    (a, ha), (b, hb) = outs
    for name in ("trajectory.csv", "metrics.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    # The banner names the config; every number below it is the same.
    assert ha.read_text().split("\n", 3)[3] == hb.read_text().split("\n", 3)[3]


def test_the_firmware_export_takes_an_explicit_model(tmp_path):
    """A model off the plant's values reaches the header's p_model, not the mismatch draw's."""
    config = load_config(HARDWARE)
    values = np.array(config.plant) * 1.25
    path = _explicit(tmp_path, HARDWARE, values)
    header = tmp_path / "s.h"
    proc = subprocess.run([sys.executable, "-m", "runtime", "export-scenario", str(path), "--out", str(header)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in header.read_text().splitlines() if "P_MODEL" in ln.upper() and "{" in ln)
    got = [float(x) for x in re.findall(r"FJR_R\(([^)]+)\)", line)]
    assert got == values.tolist()


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("k1 = 10.0\n", ""), r"\[model.k1\] is missing"),
    (lambda t: t.replace("k1 = 10.0\n", "k1 = 10.0\nk9 = 1.0\n"), r"\[model.k9\] is not a known key"),
    (lambda t: t + "box = { k1 = [11.0, 12.0] }\n", r"\[model.box.k1\] = \[11.0, 12.0\] excludes the model's "
                                                    r"value k1 = 10.0"),
    (lambda t: t + "box = { m1 = 1.5 }\n", r"\[model.box.m1\] reaches -0.5: m1 is a physical size and must stay > 0"),
    (lambda t: t + "box = { c5 = [-0.1, 0.2] }\n", r"\[model.box.c5\] reaches -0.1: c5 .* must stay >= 0"),
    (lambda t: t + 'box = { k1 = "ten" }\n', r"\[model.box.k1\] must be a relative width such as \"10 %\""),
    (lambda t: t + 'box = { kk1 = "5 %" }\n', r"\[model.box.kk1\] is not a parameter of this robot \(did you mean "
                                              r"'k1'\?\)"),
    (lambda t: t + "mismatch = 0.1\n", r"\[model.mismatch\] perturbs \[plant\]'s values"),
    (lambda t: t + "seed = 3\n", r"\[model.seed\] draws the signs of mismatch"),
    (lambda t: t + 'wall = { contact = "compliant", stiffness = 1e5, damping = 10.0 }\n',
     r"\[model.wall\] gives contact .* the model is rigid"),
])
def test_a_bad_explicit_model_is_one_line_naming_the_key(tmp_path, edit, message):
    path = _explicit(tmp_path, HARDWARE)
    model = tmp_path / "identified.toml"
    model.write_text(edit(model.read_text()))
    with pytest.raises(ConfigError, match=message) as err:
        load_config(path)
    assert "\n" not in str(err.value) and str(err.value).startswith("identified.toml: ")


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('"joint2"', '"joint3"', 1), r"\[model.joints\] must name \[plant\]'s joints in its order"),
    (lambda t: t.replace("[model]\n", '[model]\ntcp = [0.0, 0.0, 0.2]\n'), r"\[model.tcp\] must be \[plant\]'s"),
    (lambda t: t.replace("[model]\n", "[model]\nsurfaces = [{ type = \"plane\", px = 0.0, py = 0.0, pz = 0.25, "
                                      "nx = 0.0, ny = 0.0, nz = -1.0, mu = 0.3 }]\n"),
     r"\[model.surfaces\] gives contact"),
])
def test_an_explicit_arm_model_is_of_the_plants_arm(tmp_path, edit, message):
    path = _explicit(tmp_path, CONFIGS / "ur5_table.toml")
    model = tmp_path / "identified.toml"
    model.write_text(edit(model.read_text()))
    with pytest.raises(ConfigError, match=message):
        load_config(path)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("k1 = 10.0\n", ""), "[model.k1] is missing"),
    (lambda t: t.replace("k1 = 10.0\n", "k1 = 10.0\nk9 = 1.0\n"), "[model.k9] is not a known key"),
    (lambda t: t + "box = { k1 = [11.0, 12.0] }\n", "excludes the model's value k1 = 10.0"),
])
def test_the_cli_refuses_a_bad_explicit_model_with_exit_2(tmp_path, edit, message):
    path = _explicit(tmp_path, HARDWARE)
    model = tmp_path / "identified.toml"
    model.write_text(edit(model.read_text()))
    proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_a_missing_model_file_is_named(tmp_path):
    path = _explicit(tmp_path, HARDWARE)
    (tmp_path / "identified.toml").unlink()
    with pytest.raises(ConfigError, match=r"\[model\] cannot read 'identified.toml' \(relative to the config\)"):
        load_config(path)


def test_a_model_file_gives_values_not_a_mismatch(tmp_path):
    path = _explicit(tmp_path, HARDWARE)
    (tmp_path / "identified.toml").write_text("[model]\nmismatch = 0.1\nseed = 1\n")
    with pytest.raises(ConfigError, match=r"identified.toml: \[model\] a model file gives the model's values"):
        load_config(path)


def test_a_relative_box_covers_every_uncertain_parameter(tmp_path):
    path = _explicit(tmp_path, HARDWARE)
    model = tmp_path / "identified.toml"
    model.write_text(model.read_text() + 'box = "5 %"\n')
    config = load_config(path)
    names = config.robot.param_names
    assert config.box.boxed(names) == config.robot.uncertain
    for k, v, lo, hi in zip(names, config.plant, config.box.lower, config.box.upper):
        if k in config.robot.uncertain:
            assert (lo, hi) == pytest.approx((0.95 * v, 1.05 * v), rel=1e-15)
        else:
            assert lo == hi == v


def test_a_urdf_arms_model_may_give_its_own_link_inertials(tmp_path):
    """[model.inertials] reaches the law's arm, not the plant's, names the library apart, and
    comes back through a written model file."""
    path = _explicit(tmp_path, CONFIGS / "ur5_table.toml")
    model = tmp_path / "identified.toml"
    model.write_text(model.read_text() + "\n[model.inertials.link6]\nmass = 0.3\ncom = [0.0, 0.0, 0.08]\n")
    config = load_config(path)
    plain = load_config(CONFIGS / "ur5_table.toml")
    assert config.arm == plain.arm and config.model_arm.urdf != plain.arm.urdf
    assert config.model_inertials == (("link6", Inertial(mass=0.3, com=(0.0, 0.0, 0.08))),)
    assert '<mass value="0.3" />' in config.model_arm.urdf and config.structure.name != plain.structure.name
    assert config.model_robot is not config.robot and config.robot.n == config.model_robot.n
    (tmp_path / "again.toml").write_text(model_document(config, config.plant))
    again = load_config(_with_model(path, "again.toml"))
    assert again.model_arm == config.model_arm


def _with_model(path, name):
    out = path.with_name("again_" + path.name)
    out.write_text(path.read_text().replace('model = "identified.toml"', f'model = "{name}"', 1))
    return out


@pytest.mark.parametrize("inertial, message", [
    ("[model.inertials.lnk6]\nmass = 0.3\n", r"\[model.inertials\] ur5.urdf has no link 'lnk6' \(did you mean 'link6'"),
    ("[model.inertials.link6]\nmass = -0.3\n", r"\[model.inertials.link6.mass\] must be > 0"),
    ("[model.inertials.link6]\nmas = 0.3\n", r"\[model.inertials.link6.mas\] is not a known key \(did you mean 'mass'"),
    ("[model.inertials.link6]\ninertia = [1.0, 0.0, 0.0, 1.0, 0.0, 3.0]\n",
     r"\[model.inertials.link6.inertia\] is not a rigid body's"),
    ("[model.inertials.link6]\ncom = [0.0, 0.1]\n", r"\[model.inertials.link6.com\] must have 3 entries"),
])
def test_a_bad_link_inertial_is_one_line_naming_the_key(tmp_path, inertial, message):
    path = _explicit(tmp_path, CONFIGS / "ur5_table.toml")
    model = tmp_path / "identified.toml"
    model.write_text(model.read_text() + "\n" + inertial)
    with pytest.raises(ConfigError, match=message) as err:
        load_config(path)
    assert "\n" not in str(err.value)


def test_link_inertials_are_a_urdf_arms_only(tmp_path):
    path = _explicit(tmp_path, HARDWARE)
    model = tmp_path / "identified.toml"
    model.write_text(model.read_text() + "\n[model.inertials.link2]\nmass = 0.3\n")
    with pytest.raises(ConfigError, match=r"\[model.inertials\] overrides a URDF arm's link inertials"):
        load_config(path)


@pytest.mark.slow
def test_the_urdfs_own_inertials_given_in_the_model_run_bit_identical(tmp_path):
    """[model.inertials] equal to the URDF's: a library of its own (a law of the model's arm),
    and the same trajectory, byte for byte, as the explicit model without them."""
    path = _explicit(tmp_path, CONFIGS / "ur5_table_hardware.toml")
    model = tmp_path / "identified.toml"
    same = tmp_path / "same.toml"
    same.write_text(model.read_text() + "\n[model.inertials.link3]\nmass = 2.33\ncom = [-0.24225, 0.0, 0.0265]\n"
                    "inertia = [0.001864, 0.0, 0.0, 0.0307684267, 0.0, 0.0307684267]\n")
    overridden = _with_model(path, "same.toml")
    assert load_config(overridden).structure.name != load_config(path).structure.name
    for config, out in ((path, tmp_path / "a"), (overridden, tmp_path / "b")):
        proc = subprocess.run([sys.executable, "-m", "runtime", "simulate", str(config), "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() == (tmp_path / "b" / "trajectory.csv").read_bytes()

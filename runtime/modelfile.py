"""A model as a file: parameter values (and their box) written as the [model] table a config
takes, either inline or through ``model = "identified.toml"``.

The table uses [plant]'s keys for the config's robot: one number per parameter for a fixed
robot, ``links`` and ``joints`` lists for a planar chain, ``joints`` (by URDF name), ``g`` and
``payload`` for a URDF arm. The arm and the surfaces are left to [plant] unless the values
move a surface.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import tomlkit

from codegen.config import Config
from codegen.robots import FAMILIES
from codegen.robots.planar import JOINT_PARAMS, LINK_PARAMS
from codegen.robots.planar import SURFACES as PLANAR_SURFACES
from codegen.robots.urdf import JOINT_PARAMS as URDF_JOINT_PARAMS
from codegen.robots.urdf import SURFACES as URDF_SURFACES


def model_table(config: Config, values: Sequence[float],
                box: Mapping[str, tuple[float, float]] | None = None) -> tomlkit.items.Table:
    """The [model] table giving ``values`` (in ``config.robot.param_names``' order) and, per
    parameter ``box`` names, its [lowest, highest]."""
    names = config.robot.param_names
    if len(values) != len(names):
        raise ValueError(f"{len(values)} values for the {len(names)} parameters {list(names)}")
    v = {k: float(x) for k, x in zip(names, values)}
    table = tomlkit.table()
    family = FAMILIES[config.robot.name]
    if config.arm is not None:
        table["g"], table["payload"] = v["g"], v["payload"]
        table["joints"] = _rows([{"name": name, **{p: v[f"{p}{j}"] for p in URDF_JOINT_PARAMS}}
                                 for j, name in enumerate(config.arm.joints, 1)])
    elif family.shaped:
        table["g"] = v["g"]
        n = config.robot.n
        table["links"] = _rows([{p: v[f"{p}{j}"] for p in LINK_PARAMS} for j in range(1, n + 1)])
        table["joints"] = _rows([{p: v[f"{p}{j}"] for p in JOINT_PARAMS} for j in range(1, n + 1)])
    else:
        for k in names:
            table[k] = v[k]
    surfaces = _surfaces(config, v)
    if surfaces is not None:
        table["surfaces"] = surfaces
    if box:
        spans = tomlkit.inline_table()
        for k, (lo, hi) in box.items():
            if k not in v:
                raise ValueError(f"box: {k!r} is not one of the parameters {list(names)}")
            spans[k] = [float(lo), float(hi)]
        table["box"] = spans
    return table


def _rows(rows: list[dict]) -> tomlkit.items.Array:
    array = tomlkit.array()
    for row in rows:
        item = tomlkit.inline_table()
        item.update(row)
        array.append(item)
    return array.multiline(True)


def _surfaces(config: Config, v: Mapping[str, float]) -> tomlkit.items.Array | None:
    """The surfaces, where the values move one off [plant]'s (else [plant] gives them)."""
    plant = dict(zip(config.robot.param_names, config.plant))
    own = [k for k in v if k.startswith("s") and "_" in k]
    if all(np.float64(v[k]) == np.float64(plant[k]) for k in own):
        return None
    catalogue = URDF_SURFACES if config.arm is not None else PLANAR_SURFACES
    return _rows([{"type": kind, **{p: v[f"s{k}_{p}"] for p in catalogue[kind].params}}
                  for k, kind in enumerate(config.surfaces, 1)])


def model_document(config: Config, values: Sequence[float], box: Mapping[str, tuple[float, float]] | None = None,
                   header: str = "") -> str:
    """A model file's text: ``header`` (comment lines), then [model]."""
    doc = tomlkit.document()
    doc["model"] = model_table(config, values, box)
    if config.model_inertials:  # the model's own link inertials, which the values were estimated with
        inertials = tomlkit.table(is_super_table=True)
        for name, given in config.model_inertials:
            link = tomlkit.table()
            for key in ("mass", "com", "inertia"):
                value = getattr(given, key)
                if value is not None:
                    link[key] = value if key == "mass" else list(value)
            inertials[name] = link
        doc["model"]["inertials"] = inertials
    return header + tomlkit.dumps(doc)

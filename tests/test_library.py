"""Loading the generated library: the model hash gate and clear errors."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from runtime.library import Library, LibraryError
from runtime.paths import GENERATED, build_dir

BUILD = build_dir()


def test_loads_and_reports_its_hash(lib, config):
    assert lib.manifest.model_hash
    assert lib.manifest.sigma == config.sigma


def test_stale_manifest_is_refused(tmp_path, config):
    name = config.structure.name
    gen = tmp_path / "generated"
    gen.mkdir()
    manifest = json.loads((GENERATED / f"{name}.json").read_text())
    manifest["model_hash"] = "0000000000000000"
    (gen / f"{name}.json").write_text(json.dumps(manifest))
    with pytest.raises(LibraryError, match="run `make generate`"):
        Library(config.structure, generated=gen, build=BUILD)


def test_corrupt_library_is_refused(tmp_path, config):
    name = config.structure.name
    build = tmp_path / "build"
    build.mkdir()
    (build / f"lib{name}.so").write_bytes(b"not a shared library")
    with pytest.raises(LibraryError, match="cannot load .* run `make build`"):
        Library(config.structure, generated=GENERATED, build=build)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
def test_library_stamped_with_another_hash_is_refused(tmp_path, config):
    """A .so compiled from C generated for another model is refused even beside a good manifest."""
    name = config.structure.name
    src = tmp_path / "src"
    shutil.copytree(GENERATED, src)
    header = src / f"{name}_api.h"
    real = json.loads((GENERATED / f"{name}.json").read_text())["model_hash"]
    header.write_text(header.read_text().replace(real, "feedfacefeedface"))
    build = tmp_path / "build"
    build.mkdir()
    subprocess.run(["gcc", "-shared", "-fPIC", "-O0", "-I", str(src), str(src / f"{name}.c"),
                    str(src / f"{name}_api.c"), "-o", str(build / f"lib{name}.so"), "-lm"], check=True)
    with pytest.raises(LibraryError, match="built for model feedfacefeedface"):
        Library(config.structure, generated=GENERATED, build=build)


def test_missing_library_names_the_fix(tmp_path, config):
    with pytest.raises(LibraryError, match="run `make build`"):
        Library(config.structure, generated=GENERATED, build=tmp_path)
    with pytest.raises(LibraryError, match="run `make generate`"):
        Library(config.structure, generated=tmp_path, build=BUILD)


def test_structure_change_changes_the_hash(config):
    import dataclasses

    from codegen.spec import model_hash
    other = dataclasses.replace(config.structure, sigma=(0,))
    assert model_hash(other) != model_hash(config.structure)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
def test_library_built_from_edited_sources_is_refused(tmp_path, config):
    """Same model hash, but the C differs from generated/ (a hand edit): refused, naming the fix."""
    from runtime.build import source_digest

    name = config.structure.name
    src = tmp_path / "src"
    shutil.copytree(GENERATED, src)
    with open(src / f"{name}.c", "a") as f:
        f.write("/* a hand edit */\n")
    build = tmp_path / "build"
    build.mkdir()
    stamp = f'-DFJR_SOURCE_DIGEST="{source_digest(name, src)}"'
    subprocess.run(["gcc", "-shared", "-fPIC", "-O0", stamp, "-I", str(src), str(src / f"{name}.c"),
                    str(src / f"{name}_api.c"), "-o", str(build / f"lib{name}.so"), "-lm"], check=True)
    with pytest.raises(LibraryError, match="differ from .* run `make build`"):
        Library(config.structure, generated=GENERATED, build=build)
    Library(config.structure, generated=src, build=build)  # and it loads beside its own sources

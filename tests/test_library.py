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


# The paper arm with joint 1 force-controlled: no committed code, so it is generated and built in the cache.
def _joint1_config(tmp_path):
    from conftest import PAPER

    text = PAPER.read_text()
    for old, new in (("sigma = [2]", "sigma = [1]"), ("joint = 1, offset = 0.4, amplitude = 0.1",
                                                       "joint = 2, offset = 1.8, amplitude = 0.05"),
                     ("q_sigma_guess = [1.8]", "q_sigma_guess = [0.4]"), ("t_end = 10.0", "t_end = 0.1"),
                     ("metrics_from = 3.0", "metrics_from = 0.0")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "joint1.toml"
    path.write_text(text)
    return path


def _simulate(config, cache, out):
    import sys

    from conftest import ROOT

    return subprocess.run([sys.executable, "-m", "runtime", "--cache", str(cache), "simulate", str(config),
                           "--out", str(out), "--no-figure"], capture_output=True, text=True, cwd=ROOT, timeout=600)


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory):
    """A cache holding the joint-1 structure, built once."""
    where = tmp_path_factory.mktemp("cache")
    config = _joint1_config(where)
    proc = _simulate(config, where / "cache", where / "o")
    assert proc.returncode in (0, 3) and "compiling fjr_paper_two_link_s1_c2" in proc.stderr, proc.stderr
    return config, where / "cache"


def _truncate(so):
    so.write_bytes(so.read_bytes()[: so.stat().st_size // 2])


def _zero_fill(so):
    so.write_bytes(bytes(so.stat().st_size))


def _foreign(so):
    """Another structure's library, with a digest that matches it: only its stamp tells."""
    import hashlib

    other = build_dir() / "libfjr_paper_two_link_s2_c2.so"
    shutil.copyfile(other, so)
    (so.parent / (so.name + ".sha256")).write_text(hashlib.sha256(other.read_bytes()).hexdigest())


def _truncated_manifest(so):
    manifest = so.parent.parent / "gen" / "fjr_paper_two_link_s1_c2.json"
    manifest.write_text(manifest.read_text()[:100])


@pytest.mark.parametrize("damage, why", [
    (_truncate, "libfjr_paper_two_link_s1_c2.so is not the file its build wrote (truncated or overwritten)"),
    (_zero_fill, "libfjr_paper_two_link_s1_c2.so is not the file its build wrote (truncated or overwritten)"),
    (_foreign, "libfjr_paper_two_link_s1_c2.so is not a library of fjr_paper_two_link_s1_c2 at model"),
    (_truncated_manifest, "Unterminated string"),
], ids=["truncated", "zero-filled", "foreign", "truncated-manifest"])
def test_a_damaged_cache_entry_is_built_afresh_once_with_one_line(built_cache, tmp_path, damage, why):
    """A truncated library would kill the process with SIGBUS when mapped; none of these may crash,
    send the user to `make build` (which does not repair a user cache) or print a traceback."""
    config, cache = built_cache
    mine = tmp_path / "cache"
    shutil.copytree(cache, mine)
    so = next(mine.glob("*/lib/libfjr_paper_two_link_s1_c2.so"))
    damage(so)
    proc = _simulate(config, mine, tmp_path / "o")
    assert proc.returncode in (0, 3), proc.stderr  # a signal would be negative
    assert "Traceback" not in proc.stderr and "make build" not in proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if "cannot be used" in ln]
    assert len(notes) == 1 and why in notes[0] and notes[0].endswith(": building it afresh"), proc.stderr
    again = _simulate(config, mine, tmp_path / "o2")  # healed: no second rebuild
    assert again.returncode in (0, 3) and "cannot be used" not in again.stderr and "compiling" not in again.stderr


def test_two_processes_that_need_one_new_library_build_it_once(tmp_path):
    """Started together on an empty cache, both load the library; one generates and builds it,
    the other waits on the entry's lock and loads what was built."""
    import os
    import sys

    from conftest import ROOT
    script = ("from codegen.spec import Structure; from runtime.library import load; "
              "lib = load(Structure('paper_two_link', (0,), 2), say=print); print('loaded', lib.name)")
    env = {**os.environ, "FJR_CACHE": str(tmp_path / "cache")}
    procs = [subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1] for o in outs]
    printed = "".join(o[0] for o in outs)
    assert printed.count("loaded fjr_paper_two_link_s1_c2") == 2
    assert printed.count("generating it into") == 1 and "cannot be used" not in printed

"""Building a library from Python (what an installed copy does), and where the runtime looks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from runtime import paths
from runtime.build import BuildError, build_library, strict_flags
from runtime.library import Library, LibraryError, load


def test_the_makefile_and_the_python_build_share_one_flag_list():
    assert "STRICT := $(shell cat codegen/templates/cflags.txt)" in (ROOT / "Makefile").read_text()
    assert strict_flags()[:5] == ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]


@pytest.mark.parametrize("precision", ["double", "float"])
def test_a_python_build_equals_make_builds_output(config, envelope, tmp_path, precision):
    """The same sources and flags: the controller's outputs agree bit for bit with make build's library."""
    name = config.structure.name
    build_library(name, paths.GENERATED, tmp_path, precision)
    ours = Library(config.structure, generated=paths.GENERATED, build=tmp_path, precision=precision)
    make = Library(config.structure, precision=precision)
    layout = make.manifest.layouts
    for _ in range(20):
        args = (envelope.measurement(), envelope.reference(), np.zeros(layout["state"].size), envelope.params(),
                envelope.p_ctrl(layout["control"]))
        for a, b in zip(ours.controller(*args), make.controller(*args)):
            np.testing.assert_array_equal(a, b)


def test_a_missing_compiler_is_one_clear_error(config, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(BuildError, match="no C compiler 'no-such-cc' on PATH: install gcc"):
        build_library(config.structure.name, paths.GENERATED, tmp_path)
    monkeypatch.setenv("FJR_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(paths, "CHECKOUT", None)  # as installed: the committed C is built into the cache
    with pytest.raises(LibraryError, match="no C compiler"):
        load(config.structure, say=lambda msg: None)


def test_installed_layout_builds_committed_code_into_the_cache(config, tmp_path, monkeypatch):
    monkeypatch.setenv("FJR_CACHE", str(tmp_path))
    monkeypatch.setattr(paths, "CHECKOUT", None)
    said = []
    lib = load(config.structure, say=said.append)
    assert lib.path.is_relative_to(tmp_path) and lib.path.parent.name == "lib"
    assert said[0].startswith(f"compiling {config.structure.name} into {tmp_path}")
    again = []
    assert load(config.structure, say=again.append).path == lib.path and again == []  # built once


def test_cache_is_the_environments_then_the_checkouts(monkeypatch, tmp_path):
    monkeypatch.setenv("FJR_CACHE", str(tmp_path))
    assert paths.cache_dir() == tmp_path
    monkeypatch.delenv("FJR_CACHE")
    assert paths.CHECKOUT == ROOT and paths.cache_dir() == ROOT / "build" / "cache"
    assert paths.GENERATED == ROOT / "generated"  # runtime/_generated is a symlink to it


def test_an_editable_install_run_elsewhere_builds_into_the_checkout_as_the_docs_say(tmp_path):
    """Run from another directory, the editable install is still the checkout: its cache is the
    checkout's build/cache, not the user cache, and the install guide says so."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "FJR_CACHE"}
    proc = subprocess.run([sys.executable, "-c", "from runtime import paths; print(paths.cache_dir())"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    where = Path(proc.stdout.strip())
    if where.parent.parent == ROOT:  # this checkout is the one installed (make's venv)
        assert where == ROOT / "build" / "cache"
    else:  # another checkout, the one the venv was installed from, is the editable install
        assert where.name == "cache" and where.parent.name == "build"
    guide = " ".join((ROOT / "docs" / "how-to" / "install.md").read_text().split())
    assert "An editable install (`pip install -e .`) is the checkout itself: wherever it runs, its builds go " \
           "into the checkout's `build/cache/`" in guide


def test_version_and_cache_options(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "runtime", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.strip() == f"fjr-codegen {paths.package_version()}"
    # The paper arm with joint 1 force-controlled has no committed code: it is built where --cache says.
    text = (ROOT / "configs" / "paper_fig4.toml").read_text()
    for old, new in (("sigma = [2]", "sigma = [1]"), ("joint = 1, offset = 0.4, amplitude = 0.1",
                                                       "joint = 2, offset = 1.8, amplitude = 0.05"),
                     ("q_sigma_guess = [1.8]", "q_sigma_guess = [0.4]"), ("t_end = 10.0", "t_end = 0.1"),
                     ("metrics_from = 3.0", "metrics_from = 0.0")):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "joint1.toml").write_text(text)
    proc = subprocess.run([sys.executable, "-m", "runtime", "--cache", str(tmp_path / "cache"), "simulate",
                           str(tmp_path / "joint1.toml"), "--out", str(tmp_path / "o"), "--no-figure"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode in (0, 3), proc.stderr
    assert f"generating it into {tmp_path / 'cache'}" in proc.stderr
    assert list((tmp_path / "cache").glob("*/lib/libfjr_paper_two_link_s1_c2.so"))

"""The model hash: it follows what the emitter imports, and nothing else."""

from __future__ import annotations

import shutil

import pytest

from codegen import spec
from codegen.spec import Structure, model_hash

PAPER = Structure("paper_two_link", (1,), 2)


@pytest.fixture
def codegen_copy(tmp_path, monkeypatch):
    """A private copy of the generator's sources that the hash reads instead of the real ones."""
    root = tmp_path / "codegen"
    shutil.copytree(spec._CODEGEN_DIR, root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(spec, "_CODEGEN_DIR", root)
    return root


def test_the_emitting_sources_are_the_emitters_imports_and_the_c_templates():
    names = {p.relative_to(spec._CODEGEN_DIR).as_posix() for p in spec.emitting_sources()}
    for emitting in ("emit.py", "functions.py", "control.py", "dynamics.py", "layout.py", "status.py",
                     "robots/planar.py", "robots/paper_two_link.py", "templates/api.c", "templates/api.h",
                     "templates/fjr_real.h"):
        assert emitting in names
    for parsing in ("config.py", "selection.py", "motion.py", "baseline.py", "__main__.py",
                    "templates/cflags.txt"):
        assert parsing not in names


@pytest.mark.parametrize("path,changes", [
    ("status.py", True), ("templates/api.c", True), ("robots/planar.py", True),
    ("config.py", False), ("selection.py", False),
])
def test_an_edit_changes_the_hash_only_if_the_emitter_reads_the_file(codegen_copy, path, changes):
    before = model_hash(PAPER)
    with open(codegen_copy / path, "a") as f:
        f.write("\n/* an edit */\n" if path.endswith(".c") else "\n# an edit\n")
    assert (model_hash(PAPER) != before) is changes


def test_a_new_module_the_emitter_does_not_import_leaves_the_hash(codegen_copy):
    before = model_hash(PAPER)
    (codegen_copy / "analysis.py").write_text("from codegen.functions import SymbolicModel\n")
    assert model_hash(PAPER) == before

"""The data path reads one way: config -> symbolic model -> C -> library -> loop -> results.

Checked on the import statements themselves (AST), so a reach back up the
chain fails here before it becomes a cycle somewhere else.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return found


def _modules(folder: str) -> list[Path]:
    return sorted((ROOT / folder).glob("*.py"))


@pytest.mark.parametrize("path", _modules("codegen") + sorted((ROOT / "codegen" / "robots").glob("*.py")),
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_codegen_never_imports_the_runtime(path):
    assert not {m for m in _imports(path) if m.split(".")[0] == "runtime"}


@pytest.mark.parametrize("path", [p for p in _modules("runtime") if p.name != "cli.py"],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_loop_path_never_imports_an_analysis(path):
    assert not {m for m in _imports(path) if m.startswith("runtime.analyses")}


def test_the_config_reader_imports_no_model_or_emitter():
    """config.py is the edge: it may know the robots' parameter names, not the law, the C or the selection."""
    banned = {"codegen.control", "codegen.functions", "codegen.emit", "codegen.selection", "codegen.motion"}
    assert not _imports(ROOT / "codegen" / "config.py") & banned


def test_no_shipped_file_speaks_of_the_tracker():
    """Code, configs, docs and tests speak to the product's users; history goes in CHANGELOG.md."""
    import re
    import subprocess
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    word = re.compile(r"\bissues?\b", re.IGNORECASE)
    found = []
    for name in files:
        path = ROOT / name
        if name in ("CHANGELOG.md", "tests/test_architecture.py") or name.startswith("tests/vendor/") \
                or not path.is_file():  # the vendor files are third-party text, licences included
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue  # binary: a figure
        found += [f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1) if word.search(line)]
    assert not found, found

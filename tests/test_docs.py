"""The documentation cannot drift from the code: every config key the reader accepts and every
command-line flag is on its reference page, the tutorial's commands run as written, and no page
or source speaks of how the work was organised."""

from __future__ import annotations

import ast
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

import codegen.config as config_reader

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
GETTERS = {"raw", "table", "number", "integer", "vector", "boolean", "matrix", "choice"}


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _documented(page: str, key: str, table: str = "") -> bool:
    """``key`` written as code on the page: `key`, the last word of a code span (`[table] key`),
    or a table's own name, `[table.key]`."""
    return (re.search(rf"[`\s\[]{re.escape(key)}[`\]]", page) is not None
            or f"[{table}.{key}]" in page or re.search(rf"\.{re.escape(key)}\]", page) is not None)


def _keys_read(monkeypatch) -> set[tuple[str, str]]:
    """(table, key) for every key the reader reads from the shipped and example configs."""
    seen: set[tuple[str, str]] = set()
    raw = config_reader._Table.raw

    def recording(self, key, default=...):
        seen.add((re.sub(r"\[\d+\]", "[]", self.where), key))
        return raw(self, key, default)

    monkeypatch.setattr(config_reader._Table, "raw", recording)
    paths = sorted((ROOT / "configs").glob("*.toml")) + sorted((ROOT / "examples").rglob("*.toml"))
    for path in paths:
        config_reader.load_config(path)
    assert len(paths) > 10 and len(seen) > 150  # the configs were read, not skipped
    return seen


def test_every_key_the_reader_reads_is_on_the_config_reference_page(monkeypatch):
    page = (DOCS / "reference" / "config.md").read_text()
    missing = sorted(f"[{table}] {key}" for table, key in _keys_read(monkeypatch) if not _documented(page, key, table))
    assert not missing, f"docs/reference/config.md lacks {missing}"


def test_every_key_the_reader_names_is_on_the_config_reference_page():
    """Also the keys no shipped config sets (a state-space force law, the rarer options): every
    literal key the reader's getters take."""
    tree = ast.parse((ROOT / "codegen" / "config.py").read_text())
    keys = {node.args[0].value for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in GETTERS
            and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)}
    assert len(keys) > 100
    page = (DOCS / "reference" / "config.md").read_text()
    missing = sorted(k for k in keys if not _documented(page, k))
    assert not missing, f"docs/reference/config.md lacks {missing}"


def test_the_cli_page_has_every_verb_and_every_flag_of_the_parser():
    import argparse

    from runtime.cli import parser

    text = _hooks().cli_reference()
    top = parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    assert len(sub.choices) > 10
    for verb, p in [("", top), *sub.choices.items()]:
        if verb:
            assert f"## `{verb}`" in text, verb
        for action in p._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}`" in text, f"{verb} {flag}"


def test_the_c_api_page_is_the_committed_header():
    header = (ROOT / "generated" / "fjr_paper_two_link_s2_c2_api.h").read_text()
    assert header in _hooks().c_api_reference()


def test_an_unknown_generated_block_is_an_error_naming_the_page():
    class Page:
        class file:
            src_path = "reference/x.md"

    with pytest.raises(ValueError, match=r"reference/x.md: unknown generated block 'nope'"):
        _hooks().on_page_markdown("<!-- generated: nope -->\n", Page, None, None)


def _tutorial(name: str) -> list[list[str]]:
    """The shell commands of a tutorial page's ```sh blocks, in order."""
    text = (DOCS / "tutorial" / name).read_text()
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        commands += [line.split("#")[0].split() for line in block.splitlines() if line.split("#")[0].strip()]
    return commands


def _run_tutorial(name: str, tmp_path: Path) -> None:
    """Each command as written, with what it writes (``--out``, ``out/...``) put under tmp_path;
    ``make`` targets by a dry run (``make firmware`` itself runs in test_firmware.py)."""
    commands = _tutorial(name)
    assert commands, f"docs/tutorial/{name} has no commands"
    for cmd in commands:
        if cmd[0] == "make":
            proc = subprocess.run(["make", "-n", *cmd[1:]], capture_output=True, text=True, cwd=ROOT, timeout=120)
            assert proc.returncode == 0, f"{' '.join(cmd)}: {proc.stderr}"
            continue
        assert cmd[:3] == ["python", "-m", "runtime"], f"docs/tutorial/{name}: {' '.join(cmd)} is not a command the test runs"
        args = [str(tmp_path / Path(a).name) if prev == "--out" or a.startswith("out/") else a
                for prev, a in zip(["", *cmd[3:]], cmd[3:])]
        proc = subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, cwd=ROOT,
                              timeout=1200)
        assert proc.returncode == 0, f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr[-2000:]}"


@pytest.mark.parametrize("name", ["fig4.md", "hardware.md", "firmware.md"])
def test_the_tutorials_commands_run_as_written(name, tmp_path):
    _run_tutorial(name, tmp_path)


@pytest.mark.slow
def test_the_your_arm_tutorials_commands_run_as_written(tmp_path):
    _run_tutorial("your-arm.md", tmp_path)


def test_every_tutorial_page_is_run_by_a_test():
    pages = {p.name for p in (DOCS / "tutorial").glob("*.md")}
    assert pages == {"fig4.md", "hardware.md", "firmware.md", "your-arm.md"}


def test_no_page_or_source_speaks_of_the_works_organisation():
    """A user has no tracker: a tracker's numbers or its words mean nothing to them."""
    pattern = re.compile("iss" + r"ue [0-9]+|iss" + "ue's", re.IGNORECASE)
    files = [ROOT / "README.md", *DOCS.rglob("*.md"), *DOCS.rglob("*.py")]
    for folder in ("codegen", "runtime", "tests", "bench", "examples"):
        files += [p for p in (ROOT / folder).rglob("*") if p.is_file() and p.suffix in (".py", ".md", ".toml", ".c", ".h")]
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in files
            for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1) if pattern.search(line)]
    assert not hits, hits


def test_readme_is_short_and_opens_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    first_screen = "\n".join(lines[:25])
    assert "make demo" in first_screen and "make test" in first_screen


def test_every_page_is_in_the_site_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    assert pages and all(f": {p}" in nav for p in pages), sorted(p for p in pages if f": {p}" not in nav)

"""mkdocs hooks: the reference pages that come from the code itself, so that they cannot drift.

A page holds a marker line ``<!-- generated: NAME -->`` and the build puts in its place:

- ``cli``: every verb of ``python -m runtime`` with its arguments, from the argparse parser;
- ``c-api``: the generated API header of the paper arm, as it is committed.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.MULTILINE)


def _flags(action: argparse.Action) -> str:
    if not action.option_strings:
        return f"`{action.metavar or action.dest}`"
    names = ", ".join(f"`{o}`" for o in action.option_strings)
    takes = action.nargs != 0 and not isinstance(action, (argparse._StoreTrueAction, argparse._VersionAction,
                                                          argparse._HelpAction))
    return names + (f" `{action.metavar or action.dest.upper()}`" if takes else "")


def _arguments(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | default | what it does |", "|---|---|---|"]
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        default = "" if a.default in (None, False, argparse.SUPPRESS) or not a.option_strings else f"`{a.default}`"
        if a.required and a.option_strings:
            default = "required"
        choices = f" One of {', '.join(f'`{c}`' for c in a.choices)}." if a.choices else ""
        text = (a.help or "").replace("|", "\\|")
        rows.append(f"| {_flags(a)} | {default} | {text}{choices} |")
    return rows


def cli_reference() -> str:
    """Markdown for the top-level options and each verb, in the parser's order."""
    sys.path.insert(0, str(ROOT))
    from runtime.cli import parser

    top = parser()
    out = ["## Options of every verb", "", *_arguments(top), ""]
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    for name, p in sub.choices.items():
        out += [f"## `{name}`", "", helps.get(name) or "", "", *_arguments(p), ""]
    return "\n".join(out)


def c_api_reference() -> str:
    header = ROOT / "generated" / "fjr_paper_two_link_s2_c2_api.h"
    return f"The paper arm's API header, `generated/{header.name}`, as committed:\n\n```c\n{header.read_text()}```\n"


GENERATORS = {"cli": cli_reference, "c-api": c_api_reference}


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (the hook's signature)
    def fill(m: re.Match) -> str:
        name = m.group(1)
        if name not in GENERATORS:
            raise ValueError(f"{page.file.src_path}: unknown generated block {name!r}; known: {sorted(GENERATORS)}")
        return GENERATORS[name]()
    return MARKER.sub(fill, markdown)

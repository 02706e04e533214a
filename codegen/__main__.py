"""Command line: ``python -m codegen --out generated CONFIG...``.

Emits the C for every distinct structure among the configs (several configs
may share one library).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from codegen.config import ConfigError
from codegen.selection import load_chosen
from codegen.emit import generate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+", help="scenario TOML files")
    parser.add_argument("--out", default="generated", help="output directory (default: generated)")
    args = parser.parse_args(argv)
    try:
        structures = sorted({load_chosen(c).structure for c in args.configs}, key=lambda s: s.name)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for s in structures:
        files = generate(s, Path(args.out))
        print(f"{s.name}: wrote {', '.join(f.name for f in files)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python -m runtime`` and the ``fjr`` console script: the command line of :mod:`runtime.cli`.

This module stays a few lines long because a Ctrl-C can land while Python is still loading it,
before any handler of ours exists; the less there is to load, the shorter that window.
"""

import sys


def cli() -> None:
    try:
        from runtime.cli import cli as run
    except KeyboardInterrupt:
        print("interrupted while starting; nothing was written", file=sys.stderr)
        sys.exit(130)
    try:
        run()
    except KeyboardInterrupt:  # in the instant before the command line's own handler
        print("interrupted while starting; nothing was written", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    cli()

"""Thin runtime over the generated library: load a config, simulate, write results.

>>> import runtime
>>> result = runtime.simulate(runtime.load_config("configs/paper_fig4.toml"))
>>> result.metrics["position_error_max"]  # doctest: +SKIP

``load_config`` reads and validates; for ``sigma = "auto"`` pass the config
through ``runtime.choose_sigma`` first (``runtime.load_chosen`` does both).
"""

import sys

from runtime import interrupts

# A Ctrl-C while the extensions load would land inside their C initialisers (numpy
# then fails with ImportError, or the interpreter kills itself on the way out):
# hold it until the imports are done, then answer it.
with interrupts.deferred() as _starting:
    from codegen.config import ConfigError, load_config
    from codegen.selection import choose_sigma, load_chosen
    from runtime.initial import InitialStateError
    from runtime.library import Library, LibraryError
    from runtime.simulate import SimulationResult, simulate
if _starting.requested:
    # While `python -m runtime` starts, sys.argv[0] is "-m": answer a Ctrl-C as the CLI does.
    if sys.argv[:1] != ["-m"]:
        raise KeyboardInterrupt
    print("interrupted while starting; nothing was written", file=sys.stderr)
    raise SystemExit(130)

__all__ = ["ConfigError", "InitialStateError", "Library", "LibraryError", "SimulationResult",
           "choose_sigma", "load_chosen", "load_config", "simulate"]

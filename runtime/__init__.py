"""Thin runtime over the generated library: load a config, simulate, write results.

>>> import runtime
>>> result = runtime.simulate(runtime.load_config("configs/paper_fig4.toml"))
>>> result.metrics["position_error_max"]  # doctest: +SKIP

``load_config`` reads and validates; for ``sigma = "auto"`` pass the config
through ``runtime.choose_sigma`` first (``runtime.load_chosen`` does both).
"""

import sys

try:
    from codegen.config import ConfigError, load_config
    from codegen.selection import choose_sigma, load_chosen
    from runtime.initial import InitialStateError
    from runtime.library import Library, LibraryError
    from runtime.simulate import SimulationResult, simulate
except KeyboardInterrupt:
    # While `python -m runtime` starts, sys.argv[0] is "-m": answer a Ctrl-C as the CLI does.
    if sys.argv[:1] != ["-m"]:
        raise
    print("interrupted while starting; nothing was written", file=sys.stderr)
    raise SystemExit(130) from None

__all__ = ["ConfigError", "InitialStateError", "Library", "LibraryError", "SimulationResult",
           "choose_sigma", "load_chosen", "load_config", "simulate"]

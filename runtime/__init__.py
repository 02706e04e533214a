"""Thin runtime over the generated library: load a config, simulate, write results.

>>> import runtime
>>> result = runtime.simulate(runtime.load_config("configs/paper_fig4.toml"))
>>> result.metrics["position_error_max"]  # doctest: +SKIP
"""

from codegen.config import ConfigError, load_config
from runtime.initial import InitialStateError
from runtime.library import Library, LibraryError
from runtime.simulate import SimulationResult, simulate

__all__ = ["ConfigError", "InitialStateError", "Library", "LibraryError", "SimulationResult",
           "load_config", "simulate"]

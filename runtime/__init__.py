"""Thin runtime over the generated library: load a config, simulate, write results.

>>> import runtime
>>> result = runtime.simulate(runtime.load_config("configs/paper_fig4.toml"))
>>> result.metrics["position_error_max"]  # doctest: +SKIP

``load_config`` reads and validates; for ``sigma = "auto"`` pass the config
through ``runtime.choose_sigma`` first (``runtime.load_chosen`` does both).

The names load on first use (PEP 562), so that ``import runtime`` and
``python -m runtime --help`` cost no NumPy or CasADi import.
"""

from importlib import import_module

# Each public name and the module that defines it.
_API = {"ConfigError": "codegen.config", "load_config": "codegen.config",
        "choose_sigma": "codegen.selection", "load_chosen": "codegen.selection",
        "InitialStateError": "runtime.initial", "Library": "runtime.library", "LibraryError": "runtime.library",
        "SimulationResult": "runtime.loop", "simulate": "runtime.loop"}

__all__ = sorted(_API)


def __getattr__(name: str):
    if name not in _API:
        raise AttributeError(f"module 'runtime' has no attribute {name!r}")
    value = getattr(import_module(_API[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})

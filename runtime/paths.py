"""Where the runtime reads generated C and writes compiled libraries.

In a checkout, ``generated/`` and ``build/`` beside the Makefile, as ``make
generate`` and ``make build`` leave them. Installed from a wheel, the wheel's
copy of ``generated/`` (``runtime/_generated``, a symlink to it in the
checkout) and a user cache directory, never site-packages. ``FJR_CACHE`` (or
the CLI's ``--cache``) names another cache.
"""

from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
# generated/ itself in a checkout (the symlink resolved), the wheel's copy when installed.
GENERATED = (PACKAGE / "_generated").resolve()
_ROOT = PACKAGE.parent
CHECKOUT = _ROOT if (_ROOT / "Makefile").is_file() and (_ROOT / "generated").is_dir() else None
DISTRIBUTION = "fjr-codegen"


def package_version() -> str:
    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:  # a checkout run without `pip install -e .`
        return "0+checkout"


def build_dir() -> Path:
    """Where ``make build`` puts the committed structures' libraries (a checkout only)."""
    if CHECKOUT is None:
        raise RuntimeError("build_dir: only a checkout has make build's directory")
    return CHECKOUT / "build"


def cache_dir() -> Path:
    """Libraries built by the runtime itself: ``$FJR_CACHE``, else ``build/cache`` in a
    checkout, else the user cache (platformdirs), one directory per package version."""
    if os.environ.get("FJR_CACHE"):
        return Path(os.environ["FJR_CACHE"]).expanduser()
    if CHECKOUT is not None:
        return CHECKOUT / "build" / "cache"
    from platformdirs import user_cache_dir
    return Path(user_cache_dir(DISTRIBUTION)) / package_version()

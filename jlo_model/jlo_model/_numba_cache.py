"""Numba's on-disk cache, keyed on the source of every compiled core.

Numba invalidates a cached function only when the file that defines it changes, not when a
function it inlines from another file does (``jlo_sim``'s ``kernel.py`` inlines ``jlo_model``'s
``models.py``; the controllers' laws inline it too). After an edit or a ``git pull`` a stale cache
would silently compute with the old equations. So, unless the user set ``NUMBA_CACHE_DIR``, the
cache lives in a directory named after a digest of all the compiled cores' sources (the
``jlo_model`` package, and jlo_sim, jlo_controller and jlo_ident ``core/``): any change to any of
them starts a fresh cache.

Imported first by ``jlo_model`` (every compiled core imports ``jlo_model``, ``jlo_sim.core``
does so first), before any ``@njit(cache=True)`` function is defined: numba picks a function's
cache directory when the decorator runs.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

import numba

# (package, folder of its compiled cores inside it): the whole of jlo_model is core.
_PACKAGES = (("jlo_model", "."), ("jlo_sim", "core"), ("jlo_controller", "core"), ("jlo_ident", "core"))


def core_sources() -> list[Path]:
    """The Python files of every package's core folder, found without importing them."""
    files: list[Path] = []
    for name, folder in _PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        for location in spec.submodule_search_locations:
            files.extend(sorted((Path(location) / folder).glob("*.py")))
    return files


def source_digest() -> str:
    """sha256 (first 16 hex digits) over the names and contents of :func:`core_sources`."""
    h = hashlib.sha256(numba.__version__.encode())
    for path in core_sources():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> str:
    """Point numba's cache at ``<cache home>/jlo/numba/<digest>`` unless NUMBA_CACHE_DIR is set."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    path = home / "jlo" / "numba" / source_digest()
    numba.config.CACHE_DIR = str(path)  # type: ignore[attr-defined]  # set at run time
    return str(path)


CACHE_DIR = configure()

"""Numba's on-disk cache, keyed on the source of every compiled core.

Numba invalidates a cached function only when the file that defines it changes, not when a
function it inlines from another file does (``jlo_sim``'s ``kernel.py`` inlines ``jlo_model``'s
``models.py``; the controllers' laws inline it too). After an edit or a ``git pull`` a stale cache
would silently compute with the old equations. So, unless the user set ``NUMBA_CACHE_DIR``, the
cache lives in a directory named after a digest of all the compiled cores' sources (the
``jlo_model`` package, and jlo_sim, jlo_controller and jlo_ident ``core/``): any change to any of
them starts a fresh cache.

Every clone and worktree shares that cache: numba files a function's cache under a folder named
after a hash of its source file's absolute path, so a second clone of the same sources compiled
everything again (minutes on two cores, in every process of a run); :class:`SharedLocator` files
the cores' functions under their package's name instead (``jlo_sim_core``). A cached function is
still only used when its source file's contents are those it was compiled from (numba's own
check, a sha256 of the file), and the digest above covers what it inlines from other files.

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
from numba.core import caching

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


def _core_places() -> dict[str, str]:
    """The real path of every core folder -> its folder in the cache (the same in every clone)."""
    places: dict[str, str] = {}
    for name, folder in _PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        for location in spec.submodule_search_locations:
            path = os.path.realpath(Path(location) / folder)
            places[path] = name if folder == "." else f"{name}_{folder}"
    return places


class SharedLocator(caching.UserProvidedCacheLocator):
    """numba's locator for ``numba.config.CACHE_DIR``, with a core file's functions filed under its
    package (:func:`_core_places`) instead of a hash of the file's absolute path. Any other file
    (a test's own compiled helpers) is left to numba's locators."""

    places: dict[str, str] = {}

    def __init__(self, py_func, py_file) -> None:  # type: ignore[no-untyped-def]  # numba's signature
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(numba.config.CACHE_DIR,  # type: ignore[attr-defined]
                                        self.places[os.path.dirname(os.path.realpath(py_file))])

    @classmethod
    def from_function(cls, py_func, py_file):  # type: ignore[no-untyped-def]
        if os.path.dirname(os.path.realpath(py_file)) not in cls.places:
            return None
        return super().from_function(py_func, py_file)


CACHE_DIR = configure()
SharedLocator.places = _core_places()
if SharedLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, SharedLocator)

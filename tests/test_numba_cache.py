"""The compiled cores' on-disk cache is keyed on all core sources (jlo_model._numba_cache)."""

from __future__ import annotations

import os
from pathlib import Path

import numba
import pytest

from jlo_model import _numba_cache as cache


def test_cache_covers_every_compiled_core() -> None:
    names = {(p.resolve().parent.parent.name, p.name) for p in cache.core_sources()}
    # kernel.py inlines models.py, the controller laws inline it too: all must be in the key.
    for expected in (("jlo_model", "models.py"), ("jlo_model", "gait.py"), ("jlo_sim", "kernel.py"),
                     ("jlo_sim", "closed_loop.py"),
                     ("jlo_controller", "feedback_linearizing.py"), ("jlo_ident", "stiffness.py")):
        assert expected in names
    assert numba.config.CACHE_DIR == cache.CACHE_DIR
    if os.environ.get("NUMBA_CACHE_DIR"):  # the user's choice wins (test_user_cache_dir_is_respected)
        assert cache.CACHE_DIR == os.environ["NUMBA_CACHE_DIR"]
    else:
        assert Path(cache.CACHE_DIR).name == cache.source_digest()


def test_an_edit_to_any_core_file_changes_the_cache_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = tmp_path / "models.py", tmp_path / "kernel.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    monkeypatch.setattr(cache, "core_sources", lambda: [a, b])
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    first = cache.configure()
    assert first == str(tmp_path / "cache" / "jlo" / "numba" / cache.source_digest())
    a.write_text("x = 3\n")  # only the inlined file changes
    second = cache.configure()
    assert second != first and numba.config.CACHE_DIR == second


def test_user_cache_dir_is_respected(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    assert cache.configure() == str(tmp_path)


def _load(path: Path, name: str):  # noqa: ANN202
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_second_clone_of_the_same_core_uses_the_first_ones_cache(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Two clones (two folders, the same core file): the second loads what the first compiled, and
    an edited file compiles afresh (numba checks the file's contents)."""
    source = "from numba import njit\n\n@njit(cache=True)\ndef plus_one(x):\n    return x + 1\n"
    folders = [tmp_path / clone / "jlo_sim" / "core" for clone in ("clone_a", "clone_b", "clone_c")]
    for folder in folders:
        folder.mkdir(parents=True)
        (folder / "step.py").write_text(source)
    (folders[2] / "step.py").write_text(source.replace("x + 1", "x + 2"))
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(cache.SharedLocator, "places", {os.path.realpath(f): "jlo_sim_core" for f in folders})
    a, b, c = (_load(f / "step.py", f"jlo_cache_test_{i}") for i, f in enumerate(folders))
    assert a.plus_one(1) == 2 and b.plus_one(1) == 2 and c.plus_one(1) == 3
    assert a.plus_one.stats.cache_misses and not a.plus_one.stats.cache_hits  # compiled, then saved
    assert b.plus_one.stats.cache_hits and not b.plus_one.stats.cache_misses  # the other clone's work
    assert c.plus_one.stats.cache_misses and not c.plus_one.stats.cache_hits  # other contents: compiled
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == ["jlo_sim_core"]


def test_no_function_cached_on_disk_takes_a_law() -> None:
    """A compiled function that takes a law (a dispatcher) as an argument is not cached on disk:
    numba keys it on the law's dispatcher object, so an entry never matches in another process,
    the index grows by one per process, and saving it again pickled dispatchers rebuilt from
    other processes' entries (a "ReferenceError: underlying object has vanished" once the
    garbage collector had taken them). Every compiled law runs in the background of a switched
    run here (``simulate_switched``'s shadow runs), then every cached core function is checked."""
    import sys

    from jlo_controller.core import FLILC, FeedbackLinearizing, PDStar, PDStarILC, make_reference, simulate_switched
    from jlo_model.params import PlantParams
    from jlo_sim.core.plant import Plant
    from numba.core import types
    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    ctrls = [PDStar(), FeedbackLinearizing(), PDStarILC(), FLILC()]
    switches = [(200 * (j + 1), j) for j in range(1, len(ctrls))]
    run = simulate_switched(Plant(PlantParams()), ctrls, make_reference("trapezoid_pulses"), 1000, switches)
    assert sorted(set(run.active.tolist())) == [0, 1, 2, 3]  # each drove, so each also ran in the background
    cached = [(f"{m.__name__}.{k}", d) for m in list(sys.modules.values())
              if (m.__name__ or "").startswith(("jlo_", "laws_util")) for k, d in vars(m).items()
              if isinstance(d, CPUDispatcher) and not isinstance(d._cache, NullCache)]
    assert len(cached) > 20  # the cores were found
    taking_a_law = [(name, sig) for name, d in cached for sig in d.signatures
                    if any(isinstance(a, types.Dispatcher) for a in sig)]
    assert not taking_a_law

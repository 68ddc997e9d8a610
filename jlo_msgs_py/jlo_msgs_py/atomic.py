"""Atomic output files: write under a temporary name, rename on success.

Every command that writes results (``identify``, ``experiment``, ``ros2 bag reindex``) goes
through these helpers, so that an error or an interrupt leaves either the previous file or the
complete new one, never a half-written or empty one:

    with atomic_path(out / "results.json") as tmp:   # tmp = out/.results.json.<pid>.tmp
        tmp.write_text(text)                          # renamed onto out/results.json on success

    atomic_write_text(out / "report.md", text)

    with staged_files(out) as stage:                 # a set of files that belong together
        (stage / "a.yaml").write_text(...)
        (stage / "b.yaml").write_text(...)
    # only now are a.yaml and b.yaml moved into out/ (each by rename); an error before leaves out/ as it was

    with atomic_dir(out / "bag") as tmp:             # a directory written in one go (an offline bag)
        write_the_bag(tmp)                            # renamed onto out/bag when complete

The temporary name is in the same directory as the target (``os.replace`` is atomic only within
one file system) and starts with a dot, so listings and globs for the real names skip it. A
SIGINT/SIGTERM during a write waits until it is complete (:func:`jlo_msgs_py.termination.hold`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from . import termination


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``, on an error
    (any exception) remove it. The parent directory must exist."""
    target = Path(path)
    tmp = _tmp_name(target)
    with termination.hold():
        try:
            yield tmp
            if not tmp.exists():
                raise FileNotFoundError(f"nothing was written to {tmp} for {target}")
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise


def atomic_write_text(path: Path | str, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding=encoding)
    return target


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return target


@contextlib.contextmanager
def staged_files(out_dir: Path | str) -> Iterator[Path]:
    """Yield an empty staging directory inside ``out_dir`` (created if missing). Files written
    into it are moved into ``out_dir`` by rename when the block ends without an error; on an error
    the staging directory is removed and ``out_dir`` keeps what it held before (a directory that
    this call created is removed again when it stays empty)."""
    out = Path(out_dir)
    with termination.hold():
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
        try:
            yield stage
            for item in sorted(stage.iterdir()):
                os.replace(item, out / item.name)
        except BaseException:
            if created:
                with contextlib.suppress(OSError):
                    shutil.rmtree(stage)
                    out.rmdir()  # only if nothing else is in it
            raise
        finally:
            shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def atomic_dir(path: Path | str) -> Iterator[Path]:
    """Yield ``<parent>/.staging-XXXX/<name>`` (not created) for a directory that must not exist
    yet (a bag written in one go); rename it onto ``path`` on success, remove it on an error."""
    target = Path(path)
    if target.exists():
        raise FileExistsError(f"{target} exists already")
    with termination.hold():
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=target.parent))
        try:
            yield stage / target.name
            os.rename(stage / target.name, target)
        finally:
            shutil.rmtree(stage, ignore_errors=True)


class OutputPathError(OSError):
    """An output path that cannot be written (one line: the path and why)."""


def _nearest_existing(path: Path) -> Path:
    ancestor = path
    while not ancestor.exists():
        if ancestor.is_symlink():
            raise OutputPathError(f"{path}: {ancestor} is a broken symbolic link")
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    return ancestor


def probe_writable(directory: Path) -> None:
    """Create and remove a file in ``directory``: the honest test (``os.access`` says yes to root
    on a read-only file system or where the kernel refuses files, e.g. /proc)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".jlo-write-test-", dir=directory)
    except OSError as exc:
        raise OutputPathError(f"cannot write in {directory}: {exc.strerror or exc}") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)


def check_output_dir(path: Path | str, what: str = "output") -> Path:
    """Before any work: ``path`` is a directory that can be written, or one that can be created
    (its nearest existing ancestor is a writable directory). Nothing is created (a test file is
    written and removed). Raises :class:`OutputPathError` with one line."""
    target = Path(path)
    ancestor = _nearest_existing(target)
    if not ancestor.is_dir():
        where = "is a file" if ancestor == target else f"cannot be created: {ancestor} is a file"
        raise OutputPathError(f"{what} {target} {where}, not a directory")
    try:
        probe_writable(ancestor)
    except OutputPathError as exc:
        raise OutputPathError(f"{what} {target}: {exc}") from None
    return target


__all__ = ["OutputPathError", "atomic_dir", "atomic_path", "atomic_write_bytes", "atomic_write_text",
           "check_output_dir", "probe_writable", "staged_files"]

"""A finished ROS run of the experiment runner, whose bag may still be being read, and the
progress lines' texts about a run (:mod:`.ros_runner`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from .trace import RunTrace

Progress = Callable[[str], None]


@dataclasses.dataclass
class DoneRun:
    """A finished ROS run whose bag may still be being read (in the background worker)."""

    label: str
    bag_dir: Path
    info: dict[str, Any]  # the run's own facts (wall time, timings); the bag's are added by get()
    reading: Future | None  # None: not read yet, read_job is
    text: str = ""  # what the progress line says about the run, before the bag's facts
    read_job: tuple[Callable[..., Any], tuple[Any, ...]] | None = None

    def start_reading(self, background: Any) -> None:
        """Hand the bag's reading to ``background`` (after the last ROS run: beside a lock-step run
        even an idle-class reader slowed it, bench/bench_main_job.py)."""
        if self.reading is None and self.read_job is not None:
            fn, args = self.read_job
            self.reading = background.submit(fn, *args)

    def get(self, progress: Progress | None = None) -> tuple[RunTrace, dict[str, Any]]:
        """The trace read from the bag and every fact of the run (the bag's and the run's)."""
        from .background import result

        if self.reading is None:  # nobody started it: read here
            from .background import Background

            self.start_reading(Background(enabled=False))
        assert self.reading is not None
        trace, bag_info = result(self.reading, f"reading the bag {self.bag_dir}")
        info = {**bag_info, **self.info}
        if progress is not None:
            progress(f"[ros] {self.text}: bag read, {bag_text(info)}")
        return trace, info


def bag_text(info: dict[str, Any]) -> str:
    return (f"{info['repeated_states']} re-sent states, commands per cycle "
            f"{info['commands_per_cycle_min']}..{info['commands_per_cycle_max']}")


def timings_text(t: dict[str, float]) -> str:
    names = (("configured_s", "nodes up"), ("stop_s", "nodes stopped"), ("bag_close_s", "bag closed"),
             ("bag_read_s", "bag read"))
    return ", ".join(f"{text} {t[k]:.1f} s" for k, text in names if k in t)

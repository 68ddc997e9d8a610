"""The arguments of ``ros2 bag play`` (:class:`PlayOptions`, validated on construction) and what a
play reports (:class:`PlayStats`). No rclpy: the CLI validates a user's input with these before
any node exists; :mod:`.player` plays."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import topics as contract
from .errors import PlayError

MODES = ("timed", "fast", "lockstep")


@dataclass(frozen=True)
class PlayOptions:
    """The ``ros2 bag play`` arguments."""

    bag: Path
    rate: float = 1.0
    start_offset_s: float = 0.0
    playback_duration_s: float | None = None  # play only this much bag time after the start offset
    loop: bool = False
    delay_s: float = 0.0  # sleep before playing (each loop), as rosbag2's --delay
    topics: tuple[str, ...] = ()  # empty: every topic of the bag
    remaps: dict[str, str] = field(default_factory=dict)  # bag topic -> published topic
    clock_hz: float | None = None
    mode: str = "timed"
    lockstep_trigger: str = contract.STATE
    lockstep_ack: str = contract.COMMAND
    lockstep_timeout_s: float = 10.0
    lockstep_resend_s: float = 0.5
    wait_for_subscribers: bool | None = None  # None: yes in fast/lockstep mode, no in timed mode
    wait_timeout_s: float = 30.0
    recover: bool = False
    skip_corrupt: bool = False  # skip chunks that fail their CRC32 check
    qos_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    node_name: str = "jlo_bag_player"
    record_timing: bool = False  # keep (scheduled, published) wall times for the benchmark
    # Relative names in ``topics`` and the lock-step topics (the contract's ``jlo/state``) are
    # resolved in this namespace: bags hold absolute names.
    namespace: str = "/"

    def __post_init__(self) -> None:
        res = functools.partial(contract.resolve, namespace=self.namespace)
        object.__setattr__(self, "topics", tuple(res(t) for t in self.topics))
        object.__setattr__(self, "lockstep_trigger", res(self.lockstep_trigger))
        object.__setattr__(self, "lockstep_ack", res(self.lockstep_ack))
        if self.mode not in MODES:
            raise PlayError(f"mode {self.mode!r} is not one of {', '.join(MODES)}")
        if not self.rate > 0:
            raise PlayError(f"--rate must be > 0, got {self.rate}")
        if self.start_offset_s < 0:
            raise PlayError(f"--start-offset must be >= 0 s, got {self.start_offset_s}")
        if not self.delay_s >= 0:
            raise PlayError(f"--delay must be >= 0 s, got {self.delay_s}")
        if self.playback_duration_s is not None and not self.playback_duration_s > 0:
            raise PlayError(f"--playback-duration must be > 0 s, got {self.playback_duration_s}")
        if self.clock_hz is not None and not self.clock_hz > 0:
            raise PlayError(f"--clock must be > 0 Hz, got {self.clock_hz}")
        if self.lockstep_timeout_s <= 0 or self.lockstep_resend_s <= 0:
            raise PlayError("--lockstep-timeout and --lockstep-resend must be > 0 s")
        for old, new in self.remaps.items():
            if not (old.startswith("/") and new.startswith("/")) or old == "/" or new == "/":
                raise PlayError(f"bad remap {old}:={new}: both names must be absolute topic names")


def parse_remap(text: str) -> tuple[str, str]:
    """``old:=new`` -> (old, new); names without a leading '/' are made absolute."""
    old, sep, new = text.partition(":=")
    if not sep or not old or not new:
        raise PlayError(f"bad remap {text!r}: expected OLD:=NEW (e.g. /jlo/state:=/replay/state)")
    return ("/" + old.lstrip("/"), "/" + new.lstrip("/"))


@dataclass
class PlayStats:
    published: dict[str, int]
    resends: int = 0
    acks: int = 0
    duplicates: int = 0  # lock-step: recorded copies of an already played trigger, skipped
    loops: int = 0
    wall_s: float = 0.0
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> why it was not played
    # timed mode with record_timing: publish time minus scheduled time, ns, one per message
    timing_error_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def total(self) -> int:
        return sum(self.published.values())

    def report(self) -> str:
        parts = [f"played {self.total} messages in {self.wall_s:.3f} s"]
        if self.acks:
            parts.append(f"{self.acks} lock-step acks, {self.resends} resends, "
                         f"{self.duplicates} recorded duplicates skipped")
        if self.loops > 1:
            parts.append(f"{self.loops} loops")
        lines = [", ".join(parts)]
        lines += [f"  {t}: {n}" for t, n in self.published.items()]
        lines += [f"  not played: {t}: {why}" for t, why in self.skipped.items()]
        return "\n".join(lines)

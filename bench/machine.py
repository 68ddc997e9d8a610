"""What of the machine's idle handling a loop bench's figures depend on, as one line.

In a VM whose cpuidle governor is ``haltpoll`` with ``guest_halt_poll_ns`` 0 (this project's
2-core machines), an idle vCPU halts at once, and waking it again (the lock-step loop's every
hand-over between plant and controller) takes tens of microseconds: the loop then runs latency-
bound, in steps of about 40 us per cycle that change from run to run, and whatever keeps the
other vCPU busy (a watcher) can even speed it up. With polling (``guest_halt_poll_ns`` 200000,
the kernel's default, or a PM QoS request of 0 us on /dev/cpu_dma_latency, as cyclictest makes)
the loop runs CPU-bound and steadily (docs/foxglove.md, "What it costs"). Print this with every
loop figure.
"""

from __future__ import annotations

import struct
from pathlib import Path


def _read(path: str) -> str | None:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return None


def idle_conditions() -> str:
    """``cpuidle haltpoll/haltpoll, guest_halt_poll_ns 0, cpu_dma_latency 2000000000 us`` (parts the
    machine does not have, or does not let this process read, are left out)."""
    parts = []
    driver = _read("/sys/devices/system/cpu/cpuidle/current_driver")
    governor = _read("/sys/devices/system/cpu/cpuidle/current_governor") or \
        _read("/sys/devices/system/cpu/cpuidle/current_governor_ro")
    if driver or governor:
        parts.append(f"cpuidle {driver or '?'}/{governor or '?'}")
    poll = _read("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
    if poll is not None:
        parts.append(f"guest_halt_poll_ns {poll}")
    try:
        with open("/dev/cpu_dma_latency", "rb") as f:  # the PM QoS limit in force [us] (root only)
            parts.append(f"cpu_dma_latency {struct.unpack('i', f.read(4))[0]} us")
    except OSError:
        pass
    return ", ".join(parts) or "idle handling unknown"


if __name__ == "__main__":
    print(idle_conditions())

"""What of the machine's idle handling a loop bench's figures depend on, as one line: the
cpuidle driver and governor, haltpoll's ``guest_halt_poll_ns`` and the PM QoS limit in force
(:func:`jlo_msgs_py.cpu_latency.current_us`). Why they matter: :mod:`jlo_msgs_py.cpu_latency`
and docs/foxglove.md, "What it costs". Print this with every loop figure.
"""

from __future__ import annotations

from pathlib import Path

from jlo_msgs_py import cpu_latency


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
    limit = cpu_latency.current_us()  # readable by root only
    if limit is not None:
        parts.append(f"cpu_dma_latency {limit} us")
    return ", ".join(parts) or "idle handling unknown"


if __name__ == "__main__":
    print(idle_conditions())

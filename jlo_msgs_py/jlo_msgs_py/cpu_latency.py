"""Keep the CPUs' wake-up latency low while a loop runs: a PM QoS request on /dev/cpu_dma_latency.

A CPU with nothing to do goes idle, and the deeper its idle state the longer it takes to wake: a
halted vCPU of this project's VMs (cpuidle ``haltpoll`` with ``guest_halt_poll_ns`` 0) takes tens
of microseconds, a deep C-state of a laptop up to a hundred or more. The lock-step loop hands
over between plant and controller twice a cycle, and the realtime loop wakes every millisecond,
so that latency is paid on every cycle: halting, 80 000 lock-step cycles of plant + PD* took
12.4-29.2 s over 15 runs on the 2-core VM, polling 10.1-10.5 s in 6 (docs/foxglove.md, "What it
costs"; ``bench/machine.py``).

Linux's PM QoS interface is the standard remedy (cyclictest does the same): a process writes the
longest wake-up latency it accepts, in microseconds, as a 32-bit integer to /dev/cpu_dma_latency
and keeps the file open; the cpuidle governor then uses no idle state that wakes slower, and with
0 the CPUs poll (``haltpoll`` and ``menu`` alike). The request ends when the file is closed, also
when the process dies. It costs the CPUs' idle time: they spin instead of sleeping while it is
held. Opening the file needs root (or a udev rule that grants it); without, nothing changes and
the caller logs why once.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import BinaryIO

DEVICE = "/dev/cpu_dma_latency"


def hold(latency_us: int, device: str = DEVICE) -> tuple[BinaryIO | None, str]:
    """Ask for CPU wake-ups within ``latency_us`` until the returned file is closed.

    ``latency_us`` < 0: nothing is asked, ``(None, "")``. Else ``(file, note)`` when granted, or
    ``(None, note)`` saying why not (the device missing, not permitted)."""
    if latency_us < 0:
        return None, ""
    try:
        f = open(device, "wb", buffering=0)  # noqa: SIM115 - held open: the request lasts as long
    except OSError as exc:
        return None, (f"CPU wake-up latency not limited ({device}: {exc.strerror}; needs root or write access): "
                      "idle CPUs may sleep deeply, and each wake-up of the loop then costs that")
    try:
        f.write(struct.pack("i", latency_us))
    except OSError as exc:
        f.close()
        return None, f"CPU wake-up latency not limited ({device}: {exc.strerror})"
    return f, f"CPU wake-up latency limited to {latency_us} us while this process runs ({device}, PM QoS)"


@contextmanager
def held(latency_us: int, log: Callable[[str], None], device: str = DEVICE) -> Iterator[bool]:
    """The request of :func:`hold` for the body of a ``with`` (a device executable's loop: the
    plant, the ADS bridge); ``log`` gets its one note (granted or why not). Yields whether it was
    granted; it ends when the body is left, whatever way."""
    f, note = hold(latency_us, device)
    if note:
        log(note)
    try:
        yield f is not None
    finally:
        if f is not None:
            f.close()  # the request ends with the file


def current_us(device: str = DEVICE) -> int | None:
    """The limit in force now [us] (the lowest of all requests; 2 000 000 000 = none), or None
    when the device cannot be read."""
    try:
        with open(device, "rb") as f:
            return int(struct.unpack("i", f.read(4))[0])
    except OSError:
        return None

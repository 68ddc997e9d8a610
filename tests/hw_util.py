"""Helpers of the hardware tests: a free loopback TCP port, the PLC emulator and the ADS bridge as
real processes (ADS over loopback TCP between them, pyads's client in the bridge)."""

from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path

from rosutil import start_process

# The emulated JLO of the tests: the ankle locked and no wearer, so a step is tracked against the
# motor and spring alone (the bridge and the PLC are what is tested, not the wearer model).
NO_WEARER = "plant:\n  ros__parameters:\n    gait: {mode: locked}\n    load: {model: none}\n"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_line(proc: subprocess.Popen, text: str, timeout_s: float = 120.0) -> list[str]:
    """Read the process's output until a line contains ``text`` (or the process ends)."""
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f"no line with {text!r}; got: {''.join(lines)}")


# The emulated JLO of the identification: the motor disconnected (Ch. 3), no endstops then.
DISCONNECTED = ("plant:\n  ros__parameters:\n    configuration: disconnected\n    gait: {mode: locked}\n"
                "    load: {model: none}\n")


def realtime_prefix(priority: int = 50) -> list[str]:
    """``chrt -f <priority>`` where this machine permits SCHED_FIFO, else nothing: the processes
    that answer the bridge's 1 kHz cycle (a controller, ``excite``) run as a lab runs them, on the
    real-time scheduler as the bridge itself does (``node.realtime_priority``), so that the
    default watchdogs hold on a loaded machine."""
    try:
        ok = subprocess.run(["chrt", "-f", str(priority), "true"], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.SubprocessError):
        ok = False
    return ["chrt", "-f", str(priority)] if ok else []


def start_emulator(port: int, tmp_path: Path, *extra: str, plant: str = NO_WEARER,
                   realtime: bool = False) -> subprocess.Popen:
    """The emulator with its default (realistic) watchdogs: 3 PLC cycles without a heartbeat advance
    quick-stop, 100 fault; with ``realtime`` on the real-time scheduler where permitted (a PLC's
    task is real time)."""
    path = tmp_path / "emulated_plant.yaml"
    path.write_text(plant)
    proc = start_process([*(realtime_prefix() if realtime else []), "ros2", "run", "jlo_hw", "plc_emulator",
                          "--port", str(port),
                          "--plant-params", str(path), *extra])
    wait_for_line(proc, "state RUN")
    return proc


def bridge_args(port: int, *extra: str, realtime: bool = False) -> list[str]:
    """The bridge with its default watchdogs (the 100-cycle drive watchdog, commands at most 2 cycles
    old) on the emulator's port; under the normal scheduler unless ``realtime`` (then its default,
    SCHED_FIFO where permitted): the tests that check what happens, not how precisely, leave the
    shared machine's cores to the test itself."""
    sched = [] if realtime else ["-p", "node.realtime_priority:=0"]
    return ["ros2", "run", "jlo_hw", "ads_bridge", "--ros-args", "-p", f"ads.tcp_port:={port}", *sched, *extra]

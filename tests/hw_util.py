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


def start_emulator(port: int, tmp_path: Path, *extra: str) -> subprocess.Popen:
    plant = tmp_path / "emulated_plant.yaml"
    plant.write_text(NO_WEARER)
    proc = start_process(["ros2", "run", "jlo_hw", "plc_emulator", "--port", str(port),
                          "--plant-params", str(plant), *(extra or EMULATOR_TOLERANT)])
    wait_for_line(proc, "state RUN")
    return proc


# The test machine is shared and loaded (2 cores, load averages of 10-30): the PLC task and the
# bridge's cycle run late by tens of milliseconds at times. The tests check what happens, not how
# fast, so the emulator and the bridge get watchdogs that tolerate that, and the normal scheduler.
EMULATOR_TOLERANT = ("--heartbeat-stall-cycles", "200", "--watchdog-cycles", "2000")


def bridge_args(port: int, *extra: str) -> list[str]:
    return ["ros2", "run", "jlo_hw", "ads_bridge", "--ros-args", "-p", f"ads.tcp_port:={port}",
            "-p", "ads.request_timeout_s:=0.5", "-p", "node.realtime_priority:=0",
            "-p", "node.realtime_max_command_age_cycles:=1000", "-p", "drive.watchdog_cycles:=60000",
            "-p", "ads.plc_heartbeat_timeout_s:=10.0", *extra]

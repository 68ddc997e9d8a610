"""The device executables' PM QoS request (jlo_msgs_py.cpu_latency, ``node.cpu_wakeup_latency_us``):
the CPUs' wake-up latency is limited while ``ros2 run jlo_sim plant`` or ``ros2 run jlo_hw
ads_bridge`` runs and given back when it exits."""

from __future__ import annotations

import os
import struct
import threading
from pathlib import Path

import pytest
from hw_util import bridge_args, free_port, start_emulator
from rosutil import start_process, stop_process

from jlo_msgs_py import cpu_latency


def test_the_request_is_the_latency_as_a_32_bit_integer_held_open(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    held, note = cpu_latency.hold(25, device=str(dev))
    assert held is not None and "limited to 25 us" in note
    assert struct.unpack("i", dev.read_bytes()) == (25,) and not held.closed
    held.close()
    assert cpu_latency.hold(-1, device=str(dev)) == (None, "")  # -1: nothing asked


def test_a_device_that_cannot_be_opened_is_one_note_and_no_request(tmp_path: Path) -> None:
    held, note = cpu_latency.hold(0, device=str(tmp_path / "no" / "cpu_dma_latency"))
    assert held is None and "not limited" in note and "No such file" in note
    assert cpu_latency.current_us(str(tmp_path / "no" / "cpu_dma_latency")) is None


def _holders() -> set[int]:
    """The processes that hold /dev/cpu_dma_latency open (a PM QoS request each; those of other
    users are not readable without root, and then not counted)."""
    pids = set()
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        try:
            if any(os.readlink(fd) == cpu_latency.DEVICE for fd in fd_dir.iterdir()):
                pids.add(int(fd_dir.parent.name))
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return pids


def _holds_while_running(cmd: list[str]) -> None:
    """Where the process may (root), it holds a request on /dev/cpu_dma_latency while ``cmd`` runs,
    the device reads 0 then, and once it exited it reads what it read before (unless another
    process took or gave back a request meanwhile: the value is the smallest of all requests on
    the machine); where it may not, it says so in one line and runs on."""
    before, others = cpu_latency.current_us(), _holders()
    proc = start_process(cmd)
    killer = threading.Timer(120.0, proc.kill)  # a bound on the wait for its log line, not a synchronization
    killer.start()
    lines: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if "CPU wake-up latency" in line:
                break
        granted = any("CPU wake-up latency limited to 0 us" in ln for ln in lines)
        during, holders_during = cpu_latency.current_us(), _holders()
        assert proc.poll() is None, "".join(lines)
    finally:
        killer.cancel()
        out = stop_process(proc)
    assert proc.returncode == 0, "".join(lines) + out
    if granted:
        assert during == 0 and proc.pid in holders_during, (during, holders_during)
        after, others_after = cpu_latency.current_us(), _holders()
        assert proc.pid not in others_after
        if others_after == others:  # nobody else's request changed meanwhile
            assert after == before, (after, before)
    else:
        assert any("CPU wake-up latency not limited" in ln for ln in lines), "".join(lines)


def test_a_request_in_a_with_block_ends_with_it_and_says_so_once(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    notes: list[str] = []
    with pytest.raises(RuntimeError), cpu_latency.held(7, notes.append, device=str(dev)) as granted:
        assert granted and struct.unpack("i", dev.read_bytes()) == (7,)
        raise RuntimeError("the loop failed")
    assert len(notes) == 1 and "limited to 7 us" in notes[0]
    with cpu_latency.held(0, notes.append, device=str(tmp_path / "no" / "dev")) as granted:
        assert not granted
    assert len(notes) == 2 and "not limited" in notes[1]


@pytest.mark.e2e
def test_the_plant_holds_the_limit_while_it_runs_and_gives_it_back() -> None:
    _holds_while_running(["ros2", "run", "jlo_sim", "plant"])


@pytest.mark.e2e
def test_the_ads_bridge_holds_the_limit_while_it_runs_and_gives_it_back(tmp_path: Path) -> None:
    port = free_port()
    emu = start_emulator(port, tmp_path)
    try:
        _holds_while_running(bridge_args(port))
    finally:
        stop_process(emu)

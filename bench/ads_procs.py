"""The child processes of bench_ads.py and its identification (ads_ident.py): started with the
bench's venv on PATH, stopped by Ctrl-C, the emulator waited for until it cycles, SCHED_FIFO by
``chrt -f``."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from children import start as start_child

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(args: list[str], log: Path) -> subprocess.Popen:
    env = dict(os.environ, PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONUNBUFFERED="1")
    return start_child(args, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=REPO)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_emulator(log: Path, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if "state RUN" in log.read_text():
            return
        time.sleep(0.2)
    raise RuntimeError(f"the emulator did not start: {log.read_text()}")


def chrt(priority: int) -> list[str]:
    return ["chrt", "-f", str(priority)] if priority > 0 else []



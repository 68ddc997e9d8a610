"""``ros2 bag record -a`` started BEFORE a lock-step graph, the machine loaded by two
busy-loop processes: is every cycle from 0 in the bag?

One run: two ``python -c "while True: pass"`` processes, then ``ros2 bag record -a``, then
``jlo_controller reference`` and ``pd_star``, then the plant (lock-step,
``node.start_after_subscribers:=3`` so that it waits for the reference, the controller and the
recorder, ``node.max_cycles`` = --cycles). When
the plant has exited the recorder gets SIGINT and the bag is read back: per per-cycle topic the
cycles present out of those published, the first missing one, the lock-step rate. With
``--compare`` the same run follows with the plant's keep-last publishers
(``node.lockstep_keep_all:=false``; controllers and reference
stay keep-all) and without the start gate, side by side.

    .venv/bin/python bench/bench_lossless.py [--cycles 60000] [--compare]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from children import hogs, start

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
PERIOD_NS = 1_000_000


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return start(args, stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=REPO,
                 env=dict(os.environ, PYTHONUNBUFFERED="1"))


def _stop(p: subprocess.Popen, timeout: float = 60.0) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run(cycles: int, workdir: Path, label: str, plant_extra: list[str]) -> None:
    from jlo_msgs_py.bag.reader import BagReader

    from jlo_msgs_py import topics

    ros2 = str(VENV_BIN / "ros2")
    bag = workdir / f"bag_{label}"
    busy = hogs(2)
    procs = []
    try:
        rec = _start([ros2, "bag", "record", "-a", "-o", str(bag), "--polling-interval", "20"],
                     workdir / f"rec_{label}.log")
        procs.append(rec)
        # reference and controller before the plant: the recorder subscribes to their topics once
        # it has discovered them, and they only publish in answer to the plant's states
        procs.append(_start([ros2, "run", "jlo_controller", "reference"], workdir / f"ref_{label}.log"))
        procs.append(_start([ros2, "run", "jlo_controller", "pd_star"], workdir / f"ctrl_{label}.log"))
        plant = _start([ros2, "run", "jlo_sim", "plant", "--ros-args", "-p", f"node.max_cycles:={cycles}",
                        *sum((["-p", x] for x in plant_extra), [])], workdir / f"plant_{label}.log")
        procs.append(plant)
        t0 = time.monotonic()
        plant.wait(timeout=cycles * 1e-3 * 10 + 120)
        wall = time.monotonic() - t0
        _stop(rec)
    finally:
        for p in busy:
            p.kill()
            p.wait()
        for p in procs:
            _stop(p)
    print(f"{label}: plant exit {plant.returncode}, {cycles} cycles in {wall:.1f} s wall from the plant's start "
          f"({cycles * 1e-3 / wall:.2f}x real time incl. start-up), load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    want = np.arange(cycles + 1) * PERIOD_NS
    with BagReader(bag) as b:
        for topic in (topics.STATE, topics.GAIT_PHASE, topics.PLANT_INTERNALS, topics.CLOCK, topics.COMMAND,
                      topics.REFERENCE):
            arr = b.topic_arrays(topic)
            stamps = np.unique(arr["cycle"].astype(np.int64) * PERIOD_NS) if topic == topics.PLANT_INTERNALS \
                else np.unique(arr.stamp_ns)
            expect = want[:-1] if topic in (topics.COMMAND, topics.REFERENCE) else want
            missing = np.setdiff1d(expect, stamps)
            first = f", first missing cycle {missing[0] // PERIOD_NS}" if missing.size else ""
            print(f"  {topic:24s} {expect.size - missing.size:7d} of {expect.size} cycles, "
                  f"missing {missing.size}{first}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=60000, help="lock-step cycles (1 kHz: simulated ms)")
    ap.add_argument("--compare", action="store_true", help="also run with keep-last publishers, no start gate")
    args = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["PATH"] = f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"
    import domain_coordinator

    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as tmp:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        print(f"bench_lossless: domain {domain}, {os.cpu_count()} CPUs, two busy loops, recorder started first")
        run(args.cycles, Path(tmp), "keep-all + start gate", ["node.start_after_subscribers:=3"])
        if args.compare:
            run(args.cycles, Path(tmp), "keep-last, no gate", ["node.lockstep_keep_all:=false"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

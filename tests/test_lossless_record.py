"""End to end: ``ros2 bag record -a`` started before a lock-step graph, with two busy
loops loading both cores, records every cycle from 0, without a gap.

Without the start gate the recorder gets none of the first cycles (the plant runs before discovery
has matched it), and keep-last writers overwrite samples it has not acknowledged under load. So the
plant holds cycle 0 until /jlo/state has three matched subscribers (``node.start_after_subscribers``:
the reference, the controller and the recorder) and keeps every per-cycle sample until it is acknowledged.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from jlo_msgs_py.bag.reader import BagReader
from rosutil import make_executor, spin_until, start_process, stop_process

from jlo_msgs_py import topics

N_CYCLES = 1000  # every cycle from 0 without a gap: the start gate and keep-all under load, not a long run
PERIOD_NS = 1_000_000


@pytest.mark.e2e
def test_recorder_started_first_gets_every_cycle_from_zero_under_load(tmp_path, ros_context):
    from rclpy.node import Node

    bag = tmp_path / "run"
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    procs = []
    try:
        rec = start_process(["ros2", "bag", "record", "-a", "-o", str(bag), "--polling-interval", "20"])
        procs.append(rec)
        procs.append(start_process(["ros2", "run", "jlo_controller", "reference"]))
        procs.append(start_process(["ros2", "run", "jlo_controller", "pd_star"]))
        # The plant's gate holds its own topics until the recorder has subscribed; /jlo/command is
        # the controller's, which `record -a` subscribes to once it has discovered the
        # controller's publisher. The controller only answers states, so wait for that
        # subscription (an event in the graph, not a fixed time) before the plant comes up.
        watcher = Node("jlo_test_lossless_watch", context=ros_context)
        ex = make_executor(ros_context, watcher)
        cmd = topics.resolve(topics.COMMAND)
        assert spin_until(ex, lambda: watcher.count_subscribers(cmd) >= 1, timeout_s=180.0), \
            "the recorder never subscribed to " + cmd
        plant = start_process(["ros2", "run", "jlo_sim", "plant", "--ros-args",
                               "-p", "node.start_after_subscribers:=3", "-p", f"node.max_cycles:={N_CYCLES}"])
        procs.append(plant)
        try:
            plant.wait(timeout=240)
        except subprocess.TimeoutExpired:
            pytest.fail("the plant did not finish: " + stop_process(plant))
        plant_out = plant.stdout.read()
        assert plant.returncode == 0, plant_out
        assert "starting at cycle 0" in plant_out, plant_out
        # The plant exits once every subscriber acknowledged its last cycles; the recorder takes in
        # what it already holds on SIGINT before it closes the bag.
        rec_out = stop_process(rec, timeout_s=60)
        assert rec.returncode == 0, rec_out
    finally:
        for p in busy:
            p.kill()
            p.wait()
        for p in procs:
            stop_process(p)
    with BagReader(bag) as b:
        want = np.arange(N_CYCLES + 1) * PERIOD_NS  # states of cycles 0..N (N+1 published)
        for topic in (topics.STATE, topics.GAIT_PHASE, topics.CLOCK):
            # /clock has no header: its stamp column is the clock time itself
            stamps = np.unique(b.topic_arrays(topic).stamp_ns)
            missing = np.setdiff1d(want, stamps)
            assert missing.size == 0, f"{topic}: {missing.size} cycles missing, first {missing[:5] // PERIOD_NS}"
        cycles = np.unique(b.topic_arrays(topics.PLANT_INTERNALS)["cycle"])
        assert np.array_equal(cycles, np.arange(N_CYCLES + 1)), f"{topics.PLANT_INTERNALS}: cycles missing"
        commands = np.unique(b.topic_arrays(topics.COMMAND).stamp_ns)
        missing = np.setdiff1d(want[:-1], commands)  # the plant may exit before the answer to cycle N
        assert missing.size == 0, f"{topics.COMMAND}: {missing.size} cycles missing, first {missing[:5] // PERIOD_NS}"

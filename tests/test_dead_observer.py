"""A dead observer does not stop the lock-step loop: ``ros2 bag record`` SIGKILLed mid-run.

The killed recorder's reader never acknowledges again; the plant's keep-all writers keep what it
did not acknowledge until its participant's lease runs out, and publishing waits once that history
(5000 samples) is full. With Fast DDS's default 20 s lease that froze the loop for ~12 s; the
stack's profile (jlo_msgs_py.dds_profile, 1.5 s) has every process announce a short lease, so the
plant sees the dead reader go within a few seconds, names it once at WARN and runs on.
"""

from __future__ import annotations

import os
import subprocess
import sys

from controller_util import plant_node, running
from jlo_controller.controller_node import ControllerNode
from jlo_controller.reference_node import ReferenceNode
from rosutil import spin_until, start_process, stop_process

from jlo_msgs_py import dds_profile

HISTORY = 5000  # Fast DDS's default max_samples of a keep-all writer


def test_every_process_gets_the_stacks_fast_dds_profile() -> None:
    """Importing jlo_msgs_py (every executable, the launch front, the tests) sets the profile, and
    a user's own profile file wins."""
    code = "import os, jlo_msgs_py; print(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])"
    env = {k: v for k, v in os.environ.items() if k != dds_profile.ENV}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(dds_profile.PROFILES_FILE) and dds_profile.PROFILES_FILE.is_file()
    mine = subprocess.run([sys.executable, "-c", code], env={**env, dds_profile.ENV: "/my/profiles.xml"},
                          capture_output=True, text=True, check=True)
    assert mine.stdout.strip() == "/my/profiles.xml"
    assert "<leaseDuration><sec>1</sec><nanosec>500000000</nanosec>" in dds_profile.PROFILES_FILE.read_text()


def test_a_killed_recorder_does_not_stop_the_lockstep_loop(ros_context, tmp_path, capfd) -> None:
    ctx = ros_context
    recorder = start_process(["ros2", "bag", "record", "-a", "-o", str(tmp_path / "bag")])
    try:
        # start gate: the reference, the controller and the recorder (as in docs/bags.md)
        plant = plant_node(ctx, {"node.start_after_subscribers": 3})
        ref = ReferenceNode(context=ctx)
        ctrl = ControllerNode("pd_star", context=ctx)
        assert ctrl.autostart()
        with running(ctx, plant, ref, ctrl) as run:
            ex = run.ex
            assert spin_until(ex, lambda: plant.plant.cycle >= 1000, 120.0), f"stopped at {plant.plant.cycle}"
            assert recorder.poll() is None
            recorder.kill()
            recorder.wait()
            killed_at = plant.plant.cycle
            # The plant notices the dead reader go (its lease, 1.5 s, ran out: a default 20 s lease
            # would not have ended yet) and names it ...
            assert spin_until(ex, lambda: plant.departed_subscribers, 10.0), \
                f"the dead recorder still matched; loop at cycle {plant.plant.cycle} (killed at {killed_at})"
            # ... and the loop runs on past what a keep-all history holds for a reader that is gone.
            assert spin_until(ex, lambda: plant.plant.cycle >= killed_at + HISTORY + 1000, 120.0), \
                f"the loop stopped at cycle {plant.plant.cycle} (recorder killed at {killed_at})"
        assert plant.departed_subscribers == ["/jlo_bag_recorder"]
        assert plant.drive.counters.faults == 0  # the controller never lost a cycle
    finally:
        stop_process(recorder)
    err = capfd.readouterr().err
    assert err.count("subscriber /jlo_bag_recorder went away") == 1, err


def test_a_best_effort_reader_leaving_is_named_at_info(ros_context, capfd) -> None:
    """A best-effort /jlo/state reader (the live view's, when its last client unsubscribes) never
    held the loop's history: its leaving is one INFO line, a reliable reader's stays a WARN."""
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    ctx = ros_context
    plant = plant_node(ctx, {})
    ref = ReferenceNode(context=ctx)
    ctrl = ControllerNode("pd_star", context=ctx)
    assert ctrl.autostart()
    viewer = Node("viewer", context=ctx)
    viewer.create_subscription(JointState, topics.STATE, lambda _m: None,
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    with running(ctx, plant, ref, ctrl) as run:
        assert spin_until(run.ex, lambda: plant.plant.cycle >= 1000, 120.0), f"stopped at {plant.plant.cycle}"
        viewer.destroy_node()
        assert spin_until(run.ex, lambda: plant.departed_subscribers, 10.0), "the viewer still matched"
    assert plant.departed_subscribers == ["/viewer"]
    err = capfd.readouterr().err
    line = next(ln for ln in err.splitlines() if "subscriber /viewer went away" in ln)
    assert line.startswith("[INFO]"), err

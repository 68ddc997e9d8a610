"""A controller that follows the ADS bridge onto the real-time scheduler finishes that set-up
(SCHED_FIFO, every page of its ~700 MB locked, objects frozen: jlo_controller/scheduling.py)
before it answers its first state, so a drive enabled at the controller's first command never
sees the set-up: no watchdog fault.

The emulator (a PLC's task), the bridge and the controller as a lab runs them: the emulator and
the bridge on SCHED_FIFO where the machine permits it, the controller started under the normal
scheduler and taking the bridge's priority itself (``node.realtime_priority`` -1, its default);
every watchdog at its default (the drive faults after 100 cycles without a command, the PLC
quick-stops after 3 cycles without a heartbeat and faults after 100). The drive is enabled as
soon as the first command is seen, the earliest a user or a bench can. Asserted, without a
timing threshold: the controller's "realtime scheduling" line was logged (its stamp) before this
test received its first command, and the drive never leaves ``enabled`` over the next 3000 cycles
(a set-up stall past the watchdog faults it; the earlier controller, which locked its memory in a
background thread while it already answered, stalled 74-150 cycles at load 8-12,
bench/bench_rt_startup.py)."""

from __future__ import annotations

import struct
import time

import pytest
from hw_util import bridge_args, free_port, start_emulator
from rosutil import make_executor, spin_until, start_process, stop_process

from jlo_msgs_py import topics

pytestmark = pytest.mark.e2e

STAMP = struct.Struct("<iI")  # CDR: encapsulation, then header.stamp (int32 sec, uint32 nanosec)


class _Watch:
    """The drive's status, the first command's arrival (wall time), the controller's set-up line."""

    def __init__(self, ctx: object) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from jlo_device.qos import qos_profile
        from rcl_interfaces.msg import Log
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool

        self.node = Node("watch", context=ctx)
        self.drive: list[tuple[str, str, str]] = []  # (state, fault_reason, message)
        self.first_command_wall_ns = 0
        self.commands = 0
        self.setup: tuple[int, str] | None = None  # (the log's stamp [ns, wall], its text)
        self.last_cycle = -1
        self.node.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, self._on_drive,
                                      qos_profile(topics.spec(topics.DRIVE_STATUS).qos))
        # Best effort: the controller's keep-all command writer waits for a reliable reader whose
        # history is full (back-pressure), and this test runs under the normal scheduler.
        self.node.create_subscription(JointState, topics.COMMAND, self._on_command,
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self.node.create_subscription(JointState, topics.STATE, self._on_state, qos_profile(topics.CYCLE_QOS),
                                      raw=True)
        self.node.create_subscription(Log, "/rosout", self._on_log,
                                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                                 durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.enable = self.node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)

    def _on_drive(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self.drive.append((values.get("state", ""), values.get("fault_reason", ""), msg.message))

    def _on_command(self, _raw: bytes) -> None:
        if not self.commands:
            self.first_command_wall_ns = time.time_ns()
        self.commands += 1

    def _on_state(self, raw: bytes) -> None:
        sec, nsec = STAMP.unpack_from(raw, 4)
        self.last_cycle = (sec * 1_000_000_000 + nsec) // 1_000_000

    def _on_log(self, log) -> None:
        if log.name == "pd_star" and "realtime scheduling" in log.msg:
            self.setup = (log.stamp.sec * 1_000_000_000 + log.stamp.nanosec, log.msg)


def test_a_controller_sets_up_real_time_before_it_answers_and_the_drive_never_faults(ros_context, tmp_path):
    from std_srvs.srv import SetBool

    port = free_port()
    emu = start_emulator(port, tmp_path, realtime=True)
    bridge = start_process(bridge_args(port, realtime=True))
    ctrl = start_process(["ros2", "run", "jlo_controller", "pd_star", "--with-reference"])
    watch = _Watch(ros_context)
    ex = make_executor(ros_context, watch.node, events=True)
    try:
        # The first command (a cold numba cache compiles first; a process start took minutes at
        # load 28): the drive is enabled at once.
        assert spin_until(ex, lambda: watch.commands > 0 and watch.enable.service_is_ready(), timeout_s=300.0)
        future = watch.enable.call_async(SetBool.Request(data=True))
        assert spin_until(ex, future.done, timeout_s=60.0) and future.result().success, future.result()
        assert spin_until(ex, lambda: watch.setup is not None, timeout_s=60.0)
        stamp_ns, text = watch.setup
        assert stamp_ns < watch.first_command_wall_ns, \
            f"the controller answered before its real-time set-up was over: {text}"
        assert spin_until(ex, lambda: watch.drive and watch.drive[-1][0] == "enabled", timeout_s=60.0), watch.drive
        k1 = watch.last_cycle
        n = len(watch.drive)
        assert spin_until(ex, lambda: watch.last_cycle > k1 + 3000, timeout_s=120.0)
        left = [d for d in watch.drive[n:] if d[0] != "enabled"]
        assert not left, f"the drive left 'enabled' after the controller's first command: {left[:3]}"
    finally:
        ex.shutdown()
        watch.node.destroy_node()
        out_c = stop_process(ctrl)
        out_b = stop_process(bridge)
        stop_process(emu)
    assert "Traceback" not in out_c + out_b, out_c + out_b

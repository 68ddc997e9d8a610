"""What bench_ads.py records of one loop, as this process receives it (see :class:`Recorder`)."""

from __future__ import annotations

import struct
import time

STAMP = struct.Struct("<iI")


class Recorder:
    """jlo/state and diagnostics as this process receives them, kept as bytes (decoded after the
    window: decoding a JointState costs tens of microseconds of this process's time each); every
    jlo/drive/status (a few: on change), whether a command came, and the controller's "realtime
    scheduling" line on /rosout."""

    def __init__(self, ctx, controller: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from jlo_device.qos import qos_profile
        from rcl_interfaces.msg import Log
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool

        from jlo_msgs_py import topics

        self.node = Node("bench_ads", context=ctx)
        self.states: list[bytes] = []
        self.diag_raw: list[bytes] = []
        self.drive_status: list[tuple[int, str, str]] = []  # (the device's cycle, state, message)
        self.commands = 0
        self.controller_setup = ""  # the controller's realtime scheduling line, once logged
        self.last_stamp_ns = -1
        self._controller = controller
        q = qos_profile(topics.CYCLE_QOS)
        self.node.create_subscription(JointState, topics.STATE, self._on_state, q, raw=True)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diag_raw.append, q, raw=True)
        self.node.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, self._on_drive,
                                      qos_profile(topics.spec(topics.DRIVE_STATUS).qos))
        # Best effort: a reliable reader is acknowledged by the controller's keep-all command
        # writer, which waits for it when its history is full (back-pressure), and this process
        # runs under the normal scheduler: a stall here would stall the controller.
        self.node.create_subscription(JointState, topics.COMMAND, self._on_command,
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        rosout = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(Log, "/rosout", self._on_log, rosout)
        self.enable = self.node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)

    def _on_drive(self, st) -> None:
        values = {kv.key: kv.value for kv in st.values}
        self.drive_status.append((int(values.get("cycle", -1)), values.get("state", ""), st.message))

    def _on_command(self, _raw: bytes) -> None:
        self.commands += 1

    def _on_log(self, log) -> None:
        if log.name == self._controller and "realtime scheduling" in log.msg:
            self.controller_setup = log.msg

    def _on_state(self, raw: bytes) -> None:
        self.states.append(raw)
        # CDR: 4 bytes of encapsulation, then header.stamp (int32 sec, uint32 nanosec)
        sec, nsec = STAMP.unpack_from(raw, 4)
        self.last_stamp_ns = sec * 1_000_000_000 + nsec

    @property
    def cycle(self) -> int:
        return self.last_stamp_ns // 1_000_000

    def diagnostics(self, start: int = 0) -> list[dict[str, str]]:
        """The device's status values (not the drive's) of each diagnostics message from ``start`` on."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message

        out = []
        for raw in self.diag_raw[start:]:
            for st in deserialize_message(raw, DiagnosticArray).status:
                if not st.name.endswith("/drive"):
                    out.append({kv.key: kv.value for kv in st.values})
        return out

    def drive_diagnostics(self, start: int = 0) -> list[dict[str, str]]:
        """The drive's status values (``<device>/drive``) of each diagnostics message from ``start`` on."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message

        out = []
        for raw in self.diag_raw[start:]:
            for st in deserialize_message(raw, DiagnosticArray).status:
                if st.name.endswith("/drive"):
                    out.append({kv.key: kv.value for kv in st.values} | {"message": st.message})
        return out

    def tau_s(self) -> dict[int, float]:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import convert

        out = {}
        for raw in self.states:
            st = convert.state_from_msg(deserialize_message(raw, JointState))
            out[st.stamp_ns // 1_000_000] = st.tau_s_nm
        return out


def spin_until(ex, cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        ex.spin_once(timeout_sec=0.01)
    return True



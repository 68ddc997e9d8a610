"""Helpers for the controller node tests: a recorder of the per-cycle topics and node factories."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

PERIOD_NS = 1_000_000


class CycleRecorder:
    """Records /jlo/state (first receipt per cycle), /jlo/reference and every /jlo/command."""

    def __init__(self, ctx: Any, name: str = "recorder", period_ns: int = PERIOD_NS) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from jlo_controller.ros_common import qos_profile
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        from jlo_msgs_py import convert, topics

        self._convert = convert
        self.period_ns = period_ns
        self.node = Node(name, context=ctx)
        self.states: dict[int, np.ndarray] = {}
        self.references: dict[int, tuple[float, float]] = {}
        self.commands: dict[int, list[tuple[str, float]]] = defaultdict(list)
        self.events: list[dict[str, str]] = []
        self.event_levels: list[int] = []
        self.active: list[str] = []
        self.drive: list[tuple[str, str]] = []
        q = qos_profile(topics.CYCLE_QOS)
        n = self.node
        n.create_subscription(JointState, topics.STATE, self._on_state, q)
        n.create_subscription(JointState, topics.COMMAND, self._on_command, q)
        n.create_subscription(JointState, topics.REFERENCE, self._on_reference, q)
        n.create_subscription(DiagnosticStatus, topics.SWITCH_EVENTS, self._on_event, qos_profile(topics.EVENT_QOS))
        n.create_subscription(String, topics.ACTIVE_CONTROLLER, lambda m: self.active.append(m.data),
                              qos_profile(topics.LATCHED_QOS))
        n.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, self._on_drive, qos_profile(topics.LATCHED_QOS))

    def _on_state(self, msg) -> None:
        st = self._convert.state_from_msg(msg)
        self.states.setdefault(st.stamp_ns // self.period_ns, st.as_array())

    def _on_command(self, msg) -> None:
        stamp, value = self._convert.command_from_msg(msg)
        self.commands[stamp // self.period_ns].append((msg.header.frame_id, value))

    def _on_reference(self, msg) -> None:
        stamp, ref = self._convert.reference_from_msg(msg)
        self.references[stamp // self.period_ns] = (float(ref[0]), float(ref[1]))

    def _on_event(self, msg) -> None:
        self.events.append({kv.key: kv.value for kv in msg.values})
        self.event_levels.append(msg.level[0] if isinstance(msg.level, bytes) else int(msg.level))

    def _on_drive(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self.drive.append((values.get("state", ""), values.get("fault_reason", "")))

    def has_cycles(self, n: int) -> bool:
        """True once the states of cycles 0..n and the references and commands of cycles 0..n-1 arrived
        (what a lock-step run of ``n`` cycles publishes): wait on this, never on a fixed time."""
        return (len(self.states) > n and all(k in self.states for k in range(n + 1))
                and all(k in self.references for k in range(n)) and all(k in self.commands for k in range(n)))

    def state_array(self, n: int) -> np.ndarray:
        return np.array([self.states[k] for k in range(n)])

    def single_commands(self, n: int) -> tuple[list[str], np.ndarray]:
        """(source, value) of cycles 0..n-1; asserts exactly one distinct source and value per cycle."""
        sources, values = [], []
        for k in range(n):
            got = set(self.commands.get(k, []))
            assert len(got) == 1, f"cycle {k}: commands {self.commands.get(k)}"
            (src, val), = got
            sources.append(src)
            values.append(val)
        return sources, np.array(values)


def overrides(params: dict[str, Any] | None = None) -> list[Any]:
    """ROS parameter overrides from a {dotted name: value} mapping."""
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in (params or {}).items()]


def plant_node(ctx: Any, params: dict[str, Any] | None = None):
    from jlo_sim.node import PlantNode

    return PlantNode(context=ctx, parameter_overrides=overrides(params))


class running:
    """``with running(ctx, *nodes) as ex:`` an EventsExecutor over ``nodes``; on exit the executor is
    shut down and every node destroyed (so no publisher outlives its test, e.g. latched events)."""

    def __init__(self, ctx: Any, *nodes: Any) -> None:
        from rosutil import make_executor

        self.nodes = [getattr(n, "node", n) for n in nodes]
        self.ex = make_executor(ctx, *self.nodes, events=True)

    def add(self, node: Any) -> None:
        node = getattr(node, "node", node)
        self.nodes.append(node)
        self.ex.add_node(node)

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.ex.shutdown()
        for n in self.nodes:
            try:
                n.destroy_node()
            except Exception:  # already destroyed
                pass

"""Shared helpers of the bag tests (no tests here): in-process publishers of the whole topic
contract and a recording made with the project's own recorder, in a fresh Context.

``record_contract_bag`` publishes ``cycles`` control cycles of every contract topic with the
recorder on simulated time: /clock is advanced first and each cycle's messages are published once
the recorder's clock shows that cycle, so every log time in the bag is exactly ``k * 1 ms`` (the
bag is deterministic, which the replay-timing test relies on).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from jlo_msgs_py.bag.recorder import Recorder, RecordOptions
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosutil import make_executor, spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, String

from jlo_msgs_py import convert, topics

PERIOD_NS = 1_000_000

CONTRACT_TYPES = {
    topics.STATE: JointState, topics.COMMAND: JointState, topics.REFERENCE: JointState,
    topics.CLOCK: Clock, topics.GAIT_PHASE: convert.Vector3Stamped, topics.PLANT_INTERNALS: Float64MultiArray,
    topics.HEEL_STRIKE: Header, topics.DRIVE_STATUS: DiagnosticStatus, topics.DIAGNOSTICS: DiagnosticArray,
    topics.ACTIVE_CONTROLLER: String,
}


def qos_of(name: str) -> QoSProfile:
    q = topics.spec(name).qos
    return QoSProfile(depth=q.depth,
                      reliability=ReliabilityPolicy.RELIABLE if q.reliability == "reliable"
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if q.durability == "transient_local"
                      else DurabilityPolicy.VOLATILE)


def cycle_values(k: int) -> np.ndarray:
    """Deterministic, non-trivial numbers for cycle k (measurement-like, 6 values)."""
    rng = np.random.default_rng(1000 + k)
    return rng.normal(size=6) * np.array([3.0, 0.2, 50.0, 2.0, 0.5, 8.0])


def contract_messages(k: int) -> dict[str, object]:
    """The messages of every contract topic but /clock for control cycle k (low-rate ones on some
    cycles). /clock is the time driver of :func:`record_contract_bag`."""
    stamp = k * PERIOD_NS
    m = cycle_values(k)
    msgs: dict[str, object] = {
        topics.STATE: convert.state_to_msg(stamp, m),
        topics.REFERENCE: convert.reference_to_msg(stamp, float(m[5]) * 0.5, float(m[3])),
        topics.COMMAND: convert.command_to_msg(stamp, float(m[2]) * 0.1),
        topics.GAIT_PHASE: convert.gait_to_msg(stamp, (k % 1000) / 1000.0, k // 1000, 1.0),
        topics.PLANT_INTERNALS: convert.internals_to_msg(np.concatenate([[k], np.linspace(0, 1, 9) * m[0], [k % 3]])),
    }
    if k % 50 == 0:
        st = DiagnosticStatus(level=DiagnosticStatus.OK if k % 100 else DiagnosticStatus.WARN, name="jlo/drive",
                              message=f"enabled at {k}", hardware_id="jlo",
                              values=[KeyValue(key="state", value="enabled"), KeyValue(key="cycle", value=str(k))])
        msgs[topics.DRIVE_STATUS] = st
        arr = DiagnosticArray(status=[st, DiagnosticStatus(level=DiagnosticStatus.ERROR, name="jlo/plant",
                                                           message="limits", hardware_id="jlo")])
        arr.header.stamp = convert.time_from_ns(stamp)
        msgs[topics.DIAGNOSTICS] = arr
        msgs[topics.HEEL_STRIKE] = Header(stamp=convert.time_from_ns(stamp), frame_id=str(k // 50))
    if k == 0:
        msgs[topics.ACTIVE_CONTROLLER] = String(data="pid")
    return msgs


@dataclass
class ContractPublishers:
    node: object
    pubs: dict[str, object] = field(default_factory=dict)

    @staticmethod
    def create(ctx: object, names: tuple[str, ...] | None = None, node_name: str = "contract_pub"
               ) -> ContractPublishers:
        import rclpy

        node = rclpy.create_node(node_name, context=ctx)
        cp = ContractPublishers(node)
        for name in names or tuple(CONTRACT_TYPES):
            cp.pubs[name] = node.create_publisher(CONTRACT_TYPES[name], name, qos_of(name))
        return cp

    def publish_cycle(self, k: int) -> dict[str, object]:
        sent = {}
        for name, msg in contract_messages(k).items():
            if name in self.pubs:
                self.pubs[name].publish(msg)
                sent[name] = msg
        return sent

    def matched(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in self.pubs.values())


def record_contract_bag(ctx: object, path: Path, cycles: int, *, names: tuple[str, ...] | None = None,
                        gaps_ns: list[int] | None = None, max_cache_bytes: int | None = None
                        ) -> tuple[dict[str, list[object]], object]:
    """Record ``cycles`` cycles of the contract into ``path`` (sim time). Returns (published, stats).

    ``gaps_ns[k]`` (optional) is the log-time step before cycle k, default 1 ms (so cycle k is
    logged at ``(k + 1) * 1 ms``); the published stamps stay ``k * 1 ms``.
    """
    names = names or tuple(CONTRACT_TYPES)
    cp = ContractPublishers.create(ctx, tuple(n for n in names if n != topics.CLOCK))
    clock_pub = cp.node.create_publisher(Clock, topics.CLOCK, qos_of(topics.CLOCK))
    extra = {} if max_cache_bytes is None else {"max_cache_bytes": max_cache_bytes}
    rec = Recorder(ctx, RecordOptions(path, topics=names, use_sim_time=True, polling_interval_s=0.02, **extra))
    ex = make_executor(ctx, cp.node, rec.node)
    # keyed by the resolved names; the constants look up too
    published: dict[str, list[object]] = topics.Names({topics.resolve(n): [] for n in names})
    try:
        assert spin_until(ex, lambda: cp.matched() and clock_pub.get_subscription_count() > 0, 30.0)
        assert spin_until(ex, lambda: len(rec.subscribed_topics) == len(names), 30.0)
        t = 0
        expected = 0
        for k in range(cycles):
            t += PERIOD_NS if gaps_ns is None else gaps_ns[k]
            clock = convert.clock_msg(t)
            clock_pub.publish(clock)
            if topics.CLOCK in names:
                published[topics.CLOCK].append(clock)
                expected += 1
            assert spin_until(ex, lambda t=t: rec.node.get_clock().now().nanoseconds == t, 30.0)
            sent = cp.publish_cycle(k)
            for n, msg in sent.items():
                published[n].append(msg)
            expected += len(sent)
            assert spin_until(ex, lambda e=expected: rec.received >= e, 30.0), (rec.received, expected)
    finally:
        stats = rec.close()
        ex.shutdown()
        cp.node.destroy_node()
    return published, stats

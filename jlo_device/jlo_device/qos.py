"""The topic contract's QoS (:mod:`jlo_msgs_py.topics`) as rclpy profiles. Re-exported by
:mod:`jlo_sim.node`."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from jlo_msgs_py import topics


def qos_profile(spec: topics.QosSpec, lockstep: bool = False) -> QoSProfile:
    """The contract's QoS (:mod:`jlo_msgs_py.topics`) as an rclpy profile (the lock-step variant:
    keep-all where the contract says so)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if spec.keep_all or (lockstep and spec.history == "keep_all_lockstep")
        else HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )

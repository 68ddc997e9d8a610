"""The suite's own isolation: a test's context ends the nodes the test left alive."""

from __future__ import annotations

import os

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosutil import destroy_nodes_of, track_nodes
from std_msgs.msg import String


def test_destroy_nodes_of_ends_the_live_nodes_of_its_context_only(ros_context) -> None:
    track_nodes()
    other = rclpy.context.Context()
    rclpy.init(context=other)
    try:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        left = Node("jlo_left_alive", context=ros_context)
        left.create_publisher(String, "jlo_isolation_latched", latched).publish(String(data="fault"))
        done = Node("jlo_destroyed_already", context=ros_context)
        done.destroy_node()
        elsewhere = Node("jlo_elsewhere", context=other)
        assert destroy_nodes_of(ros_context) == 1
        try:
            left.get_name()
        except Exception as exc:
            assert "destruction was requested" in str(exc)
        else:
            raise AssertionError("the node left alive was not destroyed")
        assert elsewhere.get_name() == "jlo_elsewhere"
        assert destroy_nodes_of(ros_context) == 0
    finally:
        destroy_nodes_of(other)
        rclpy.shutdown(context=other)


def test_shm_ports_are_the_listening_ports_of_this_process_with_their_lock_files() -> None:
    """rosutil.shm_ports, which the launch tests' failure messages show: a context of this process
    listens on shared-memory ports (its participant's data port and its graph reader's port) and
    holds their lock files; once the context is shut down it holds none of them."""
    from rosutil import shm_ports

    before = shm_ports(os.getpid())
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = Node("jlo_shm_ports", context=ctx)
        during = shm_ports(os.getpid())
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    mine = set(during) - set(before)
    assert len(mine) >= 2, (before, during)
    assert all(during[p] for p in mine), during  # each lock file still on disk
    assert not mine & set(shm_ports(os.getpid())), shm_ports(os.getpid())

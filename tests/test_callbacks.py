"""shutdown_safe: the wrapper every node's subscriptions and timers go through."""

from __future__ import annotations

import pytest
import rclpy
from jlo_msgs_py.callbacks import shutdown_safe
from rclpy.context import Context


def _context() -> Context:
    ctx = Context()
    rclpy.init(context=ctx)
    return ctx


def test_a_publish_after_shutdown_is_quiet_and_an_error_before_is_raised() -> None:
    ctx = _context()
    node = rclpy.create_node("shutdown_safe_pub", context=ctx)
    from std_msgs.msg import String

    pub = node.create_publisher(String, "/shutdown_safe", 10)
    guarded = shutdown_safe(ctx, lambda: pub.publish(String(data="x")))
    guarded()  # context alive: publishes

    def broken() -> None:
        raise ValueError("a real bug")

    with pytest.raises(ValueError, match="a real bug"):
        shutdown_safe(ctx, broken)()
    ctx.shutdown()
    with pytest.raises(Exception, match="context is invalid|not valid|shutdown"):
        pub.publish(String(data="x"))  # what the race looks like unguarded
    guarded()  # guarded: quiet
    node.destroy_node()


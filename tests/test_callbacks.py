"""shutdown_safe: the wrapper every node's subscriptions and timers go through."""

from __future__ import annotations

import pytest
import rclpy
from jlo_msgs_py.callbacks import shutdown_safe
from rclpy.context import Context


class _SignalHandlerWinsTheRace(Context):
    """A real Context whose ``try_shutdown`` loses the race with rclpy's signal handler: the
    handler's thread shuts the rcl context down between ``try_shutdown``'s ``ok()`` check and its
    own ``shutdown()`` (seen once in a loaded test run as "rcl_shutdown already called")."""

    def try_shutdown(self) -> None:
        inner = self.handle
        inner.shutdown()  # the signal handler's thread
        inner.shutdown()  # try_shutdown's own call, after its ok() check had passed


def _context(cls: type[Context] = Context) -> Context:
    ctx = cls()
    rclpy.init(context=ctx)
    return ctx


def test_the_race_reproduces_rcls_error() -> None:
    """The stand-in raises what rcl raises, so the next test exercises the real failure."""
    ctx = _context(_SignalHandlerWinsTheRace)
    with pytest.raises(Exception, match="rcl_shutdown already called"):
        ctx.try_shutdown()


@pytest.mark.parametrize("cls", [Context, _SignalHandlerWinsTheRace], ids=["alone", "racing_the_signal_handler"])
def test_ctrl_c_inside_a_callback_shuts_the_context_down_quietly(cls: type[Context]) -> None:
    ctx = _context(cls)

    def callback() -> None:
        raise KeyboardInterrupt

    shutdown_safe(ctx, callback)()
    assert not ctx.ok()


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


def test_try_shutdown_quietly_tolerates_the_signal_handlers_shutdown(monkeypatch) -> None:
    """rclpy's try_shutdown checks ok() and then shuts down; a signal handled in between shuts the
    context down first, and the shutdown raises. That race is a normal stop; any other failure
    (the context still up) is not."""
    import rclpy
    from jlo_msgs_py.callbacks import try_shutdown_quietly

    state = {"ok": True}

    def racing_shutdown(context=None) -> None:  # noqa: ANN001
        state["ok"] = False  # the signal handler won
        raise RuntimeError("failed to shutdown: rcl_shutdown already called on the given context")

    monkeypatch.setattr(rclpy, "try_shutdown", racing_shutdown)
    monkeypatch.setattr(rclpy, "ok", lambda context=None: state["ok"])
    try_shutdown_quietly()  # no exception

    def failing_shutdown(context=None) -> None:  # noqa: ANN001
        raise RuntimeError("something else")

    state["ok"] = True
    monkeypatch.setattr(rclpy, "try_shutdown", failing_shutdown)
    with pytest.raises(RuntimeError, match="something else"):
        try_shutdown_quietly()

"""The manager's sequential service procedures (:mod:`jlo_controller.manager_node`): a generator
of rclpy Futures resumed as each completes, and the lifecycle/parameter clients of one managed
controller."""

from __future__ import annotations

import time
from collections.abc import Callable, Generator
from typing import Any

from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.task import Future

from jlo_msgs_py import topics

from .errors import SwitchError

SERVICE_POLL_S = 0.01  # how often a call whose service is not matched yet looks again


def _fqn(name: str, namespace: str = "/") -> str:
    """A managed controller's fully qualified name: relative names are in the manager's
    namespace (the manager of /left manages /left/pd_star)."""
    return topics.resolve(name, namespace)


def call_when_matched(node: Node, client: Any, request: Any, timeout_s: float, clock: Clock) -> Future:
    """``client.call_async(request)``, once the service is matched. ``service_is_ready()`` can be
    False for a moment although the server runs (rmw_fastrtps compares the graph's count of the
    service's endpoints with the client's matched ones, and the graph may hold an endpoint not
    matched yet, e.g. a node that has just started or one that ended, until its lease runs out):
    such a call waits for the match, polled every SERVICE_POLL_S on ``clock`` (a timer of
    ``node``), up to ``timeout_s``; then its Future fails with a SwitchError naming the service."""
    if client.service_is_ready():
        return client.call_async(request)
    out = Future()
    deadline = time.monotonic() + timeout_s
    timer: Any = None

    def relay(inner: Future) -> None:
        exc = inner.exception()
        if not out.done():
            out.set_exception(exc) if exc is not None else out.set_result(inner.result())

    def poll() -> None:
        if out.done():
            stop()
        elif client.service_is_ready():
            stop()
            client.call_async(request).add_done_callback(relay)
        elif time.monotonic() >= deadline:
            stop()
            out.set_exception(SwitchError(f"service {client.srv_name} is not available (waited {timeout_s:g} s)"))

    def stop() -> None:
        timer.cancel()
        node.destroy_timer(timer)

    timer = node.create_timer(SERVICE_POLL_S, poll, clock=clock)
    return out


class _Procedure:
    """Runs a generator that yields rclpy Futures, resuming it when each completes (or times out).

    Sequential service calls without coroutine support in the executor (the EventsExecutor of
    rclpy 7.1.6 has none). Everything runs in the executor's thread. Timeouts run on ``clock``
    (the manager's steady clock: on sim time a ROS-time timer would wait for the very loop the
    procedure is starting).
    """

    def __init__(self, node: Node, gen: Generator[Future, Any, None], on_exit: Callable[[Exception | None], None],
                 timeout_s: float, clock: Clock | None = None) -> None:
        self.node = node
        self.clock = clock
        self.gen = gen
        self.on_exit = on_exit
        self.timeout_s = timeout_s
        self._timer: Any = None
        self._waiting: Future | None = None
        self.finished = False

    def start(self) -> None:
        self._resume(None, None)

    def _resume(self, value: Any, exc: Exception | None) -> None:
        self._cancel_timer()
        try:
            step = self.gen.throw(exc) if exc is not None else self.gen.send(value)
        except StopIteration:
            self._finish(None)
            return
        except Exception as err:  # a failed step ends the procedure with its reason
            self._finish(err)
            return
        fut, timeout = step if isinstance(step, tuple) else (step, self.timeout_s)
        self._waiting = fut
        if timeout > 0:
            self._timer = self.node.create_timer(timeout, lambda f=fut: self._on_timeout(f), clock=self.clock)
        fut.add_done_callback(self._on_done)

    def _on_done(self, fut: Future) -> None:
        if fut is not self._waiting or self.finished:
            return
        self._waiting = None
        exc = fut.exception()
        self._resume(None if exc else fut.result(), exc)

    def _on_timeout(self, fut: Future) -> None:
        if fut is not self._waiting or self.finished:
            return
        self._waiting = None
        self._resume(None, TimeoutError("timed out"))

    def _cancel_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self.node.destroy_timer(self._timer)
            self._timer = None

    def _finish(self, exc: Exception | None) -> None:
        self.finished = True
        self._cancel_timer()
        self.on_exit(exc)


class _Clients:
    def __init__(self, node: Node, name: str) -> None:
        base = _fqn(name, node.get_namespace())
        self.name = name
        self.source = base
        self.get_state = node.create_client(GetState, f"{base}/get_state")
        self.change_state = node.create_client(ChangeState, f"{base}/change_state")
        self.set_parameters = node.create_client(SetParameters, f"{base}/set_parameters")

    def ready(self) -> bool:
        return self.get_state.service_is_ready() and self.change_state.service_is_ready() and \
            self.set_parameters.service_is_ready()

"""How the experiment runner talks to a run's graph: spinning its executor (until a condition, for a
time, or in C++ slices) and calling the nodes' lifecycle and the manager's switch services.

A mix-in of :class:`.ros_runner.RosRun`: it uses the run's ``executor``, ``node``, ``namespace``,
``timeout_s``, ``scenario``, ``plan``, ``log_dir`` and ``_check_alive`` (a process that died ends a
wait with its log instead of a time-out).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from jlo_msgs_py import termination
from jlo_msgs_py import topics as T

from .errors import RunError

MANAGER_NODE = "jlo_manager"


class GraphCalls:
    """Spinning and service calls of one run (see the module docstring)."""

    executor: Any
    node: Any
    namespace: str
    timeout_s: float
    scenario: Any
    plan: Any
    log_dir: Any
    _never: Any

    def _check_alive(self, allow_exit: tuple[str, ...] = ()) -> None:  # pragma: no cover - RosRun's
        raise NotImplementedError

    def _spin_once(self, timeout_s: float = 0.05) -> None:
        termination.check()
        self.executor.spin_once(timeout_sec=timeout_s)

    def _spin_until(self, predicate: Callable[[], bool], what: str, allow_exit: tuple[str, ...] = (),
                    timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while not predicate():
            self._check_alive(allow_exit)
            if time.monotonic() > deadline:
                raise RunError(f"timed out after {self.timeout_s:g} s waiting for {what} "
                               f"({self.scenario.name} / {self.plan.label}; logs in {self.log_dir})")
            self._spin_once()

    def _spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._spin_once(min(0.05, max(0.0, end - time.monotonic())))

    def _lifecycle_client(self, name: str) -> Any:
        from lifecycle_msgs.srv import GetState

        return self.node.create_client(GetState, f"{name}/get_state")  # in the run's namespace

    def _call(self, client: Any, request: Any, what: str) -> Any:
        fut = client.call_async(request)
        self._spin_until(fut.done, what)
        return fut.result()

    def _lifecycle_state(self, client: Any) -> str:
        from lifecycle_msgs.srv import GetState

        return self._call(client, GetState.Request(), "a lifecycle state").current_state.label

    def _activate(self, name: str) -> None:
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        cl = self.node.create_client(ChangeState, f"{name}/change_state")
        self._spin_until(cl.service_is_ready, T.resolve(f"{name}/change_state", self.namespace))
        res = self._call(cl, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE)),
                         f"activating '{name}'")
        if not res.success:
            raise RunError(f"controller '{name}' refused to activate (see {self.log_dir / (name + '.log')})")

    def _manager_switch(self, target: str, retry_s: float) -> None:
        """Set the manager's ``active_controller`` (its switch request); retried while it is starting."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        cl = getattr(self, "_manager_client", None)
        if cl is None:
            cl = self._manager_client = self.node.create_client(SetParameters, f"{MANAGER_NODE}/set_parameters")
        self._spin_until(cl.service_is_ready, T.resolve(f"{MANAGER_NODE}/set_parameters", self.namespace))
        deadline = time.monotonic() + retry_s
        while True:
            req = SetParameters.Request(parameters=[Parameter("active_controller", value=target).to_parameter_msg()])
            res = self._call(cl, req, f"the manager's answer to the switch to '{target}'").results[0]
            if res.successful:
                return
            if time.monotonic() > deadline:
                raise RunError(f"the manager refused the switch to '{target}': {res.reason}")
            self._spin_for(0.05)  # "still starting" / "a switch is in progress": ask again

    def _spin_slice(self, seconds: float) -> None:
        """Handle every event for ``seconds`` without coming back to Python in between.

        ``spin_once`` returns after each event, and the Python around it (process polls, counter
        reads) then costs more than the recorder's callback itself at the ~6 messages per cycle of
        a lock-step run; ``spin_until_future_complete`` on a future that never completes keeps the
        EventsExecutor in its C++ loop for the whole slice (its ``spin()`` hangs in rclpy 7.1.6).
        """
        termination.check()
        self.executor.spin_until_future_complete(self._never, timeout_sec=seconds)

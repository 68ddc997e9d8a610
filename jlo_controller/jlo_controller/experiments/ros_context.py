"""The experiment runner's own DDS participant: one for all runs of a scenario, destroyed only when
no other participant is left to be discovered or removed.

Fast DDS 2.14 can hang for good in ``DomainParticipant::set_listener(nullptr)`` while it destroys a
participant whose discovery callback is in flight (another participant or its endpoints being
removed at that moment): the destroying thread re-takes the mutex in a tight loop and the callback
never gets it back (gdb, docs/signals.md). A run ends exactly in that state: the plant has just
exited, the runner stops the reference and the controllers, and each of them leaves the graph (its
endpoints at once, its participant when its 1.5 s lease runs out). A participant per run, destroyed
with its last node, was destroyed right then.

So the runner's participant lives from the scenario's first run to its last (each run creates and
destroys its own nodes and executor on it; a hidden node keeps the participant between them,
:func:`jlo_msgs_py.termination.participant_keeper`), and:

* in a console script (``ros2 run jlo_controller experiment``) it is never destroyed: it goes with
  the process (``os._exit``), like every jlo executable's participant. There is one per domain for
  the whole process (:func:`runner_context`), and the scenarios share one domain
  (:func:`.ros_runner.run_scenario` keeps the first it reserves), so one participant serves them all;
* in a library call it is destroyed once the graph holds no node but its own keeper, which in the
  scenario's isolated domain means no other participant is left to send discovery traffic (waited
  for at most :data:`QUIET_TIMEOUT_S`: the children's 1.5 s lease plus Fast DDS's lease check).
"""

from __future__ import annotations

import os
import time

from jlo_msgs_py import termination

# How long a library call waits for the graph to empty before it destroys its participant anyway
# (a graph it does not own, e.g. a user's plant, never empties) [s]. The children's participants go
# 1.5 s after they exit (their lease, jlo_msgs_py.dds_profile), Fast DDS checks leases about as often.
QUIET_TIMEOUT_S = 4.0
QUIET_POLL_S = 0.02


class RunnerContext:
    """An initialised rclpy context whose participant outlives the runs made on it (see above)."""

    def __init__(self) -> None:
        import rclpy

        self.context = rclpy.context.Context()
        termination.init_rclpy(context=self.context)
        self.held = termination.hold_participant(self.context)
        # the node whose graph queries tell when the domain is quiet (library call); None when held
        self._keeper = None if self.held else termination.participant_keeper(self.context)
        self.left_in_graph: tuple[str, ...] = ()  # nodes seen when the participant was destroyed

    def others_in_graph(self) -> tuple[str, ...]:
        """The fully qualified names of the nodes in the graph other than the keeper."""
        if self._keeper is None:
            return ()
        own = self._keeper.get_fully_qualified_name()
        return tuple(sorted(n for n in self._keeper.get_fully_qualified_node_names() if n != own))

    def close(self, timeout_s: float = QUIET_TIMEOUT_S) -> None:
        """Held: nothing (the participant goes with the process). Else wait (at most ``timeout_s``,
        or until a stop is asked for) for the graph to hold no other node, then destroy the keeper,
        the participant with it, and shut the context down."""
        import rclpy

        if self._keeper is not None:
            deadline = time.monotonic() + timeout_s
            while self.others_in_graph() and time.monotonic() < deadline:
                if termination.wait(QUIET_POLL_S):  # the graph cache is updated by Fast DDS's own threads
                    break  # a stop asked for: do not hold the process up
            self.left_in_graph = self.others_in_graph()
            self._keeper.destroy_node()
            self._keeper = None
        if not self.held and self.context.ok():
            rclpy.shutdown(context=self.context)

    def __enter__(self) -> RunnerContext:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_held: dict[str, RunnerContext] = {}  # a console script's runner contexts, by ROS_DOMAIN_ID


def runner_context() -> RunnerContext:
    """The context for a scenario's runs on the current ``ROS_DOMAIN_ID``. In a console script the
    process's one for that domain, made at the first call and held; in a library call a new one,
    destroyed by its :meth:`RunnerContext.close`."""
    if not termination.in_console_script():
        return RunnerContext()
    key = os.environ.get("ROS_DOMAIN_ID", "")
    rc = _held.get(key)
    if rc is None:
        rc = _held[key] = RunnerContext()
    return rc


__all__ = ["QUIET_TIMEOUT_S", "RunnerContext", "runner_context"]

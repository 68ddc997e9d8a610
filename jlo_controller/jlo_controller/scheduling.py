"""Real-time scheduling of a controller process (``node.realtime_priority``), as the plant decides.

A controller on a realtime plant is half of every cycle's round trip: under the normal scheduler
its answer waits behind every other process on a loaded machine, and the plant counts the cycle
missed. So a controller executable asks for what the realtime plant has: SCHED_FIFO for every
thread of its process (the DDS threads that deliver the states too; threads started later get it
from :func:`jlo_controller.ros_common.spin_events`) and its memory locked
(:func:`jlo_msgs_py.realtime.make_realtime`), and freezes the objects alive then out of the
garbage collector (a full collection then has only the objects made since to look at).

The set-up happens while the controller may already be answering the plant's cycles, so nothing
in it may stall the process: the memory (~700 MB with numba and the middleware) is locked in a
thread of its own, which took 0.3-1 s in the executor's thread and tripped the drive's 100-cycle
watchdog; the objects are frozen without a full collection first (0.15 s).

``node.realtime_priority``:

* ``-1`` (the default): as the plant. Once a node publishes /jlo/state, its parameters
  ``node.mode`` and ``node.realtime_priority`` are asked for (its ``get_parameters`` service,
  asynchronously, once); a realtime plant (or the ADS bridge, always realtime) with a priority
  above 0 gives this process the same priority; a lock-step plant leaves it alone (lock-step
  needs no wall-clock deadline: nothing changes, results bit for bit as without);
* ``0``: never;
* ``1``-``99``: that priority, at once.

Refused by the OS (no CAP_SYS_NICE, no rtprio limit): one WARN line, and the controller runs on
under the normal scheduler. Only the executables apply it (:func:`follow_plant`, from the
controller's main): a node built inside another process (a test) never changes that process's
scheduling.
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any

from jlo_msgs_py.config import param
from jlo_msgs_py.realtime import make_realtime

from jlo_msgs_py import topics

AS_PLANT = -1
LOOK_PERIOD_S = 0.5  # how often the graph is looked at until the plant has answered


def priority_param() -> Any:
    """The ``node.realtime_priority`` field of a node's parameter dataclass."""
    return param(AS_PLANT, lo=-1, hi=99,
                 doc="SCHED_FIFO priority (all threads, memory locked) of the process where permitted, read at "
                     "start: -1 = as the plant (its node.realtime_priority when it runs in realtime mode, none in "
                     "lock-step), 0 = none (jlo_controller/scheduling.py)")


class PlantScheduling:
    """What :func:`follow_plant` returns: ``applied`` (the priority given, 0 = none yet),
    ``decided`` (nothing more will change), ``restore()`` (the scheduling as found)."""

    def __init__(self, node: Any, priority: int) -> None:
        self.node = node
        self.applied = 0
        self.notes: list[str] = []  # what the set-up did (make_realtime's notes)
        self.decided = priority >= 0
        self._restore: Callable[[], None] | None = None
        self._timer: Any = None
        self._client: Any = None
        self._asked = False
        if priority > 0:
            self.apply(priority, "node.realtime_priority")
        elif priority == AS_PLANT:
            self._timer = node.create_timer(LOOK_PERIOD_S, self._look)

    def apply(self, priority: int, why: str) -> None:
        notes, self._restore = make_realtime(priority, lock_memory="background")
        gc.freeze()
        self.applied = priority
        self.notes = notes
        text = f"realtime scheduling ({why}): " + "; ".join(notes)
        if any("not permitted" in n or "not locked" in n for n in notes):
            self.node.get_logger().warning(text)
        else:
            self.node.get_logger().info(text)

    def restore(self) -> None:
        self._stop_looking()
        if self._restore is not None:
            self._restore()
            self._restore = None
            gc.unfreeze()

    # ---- as the plant -----------------------------------------------------------------------
    def _look(self) -> None:
        """Find the node that publishes /jlo/state and ask it for its mode and priority (once)."""
        if self._asked:
            return
        from rcl_interfaces.srv import GetParameters

        node = self.node
        if self._client is None:
            infos = node.get_publishers_info_by_topic(node.resolve_topic_name(topics.STATE))
            if not infos:
                return
            ns = infos[0].node_namespace.rstrip("/")
            self._client = node.create_client(GetParameters, f"{ns}/{infos[0].node_name}/get_parameters")
        if not self._client.service_is_ready():
            return
        self._asked = True
        future = self._client.call_async(GetParameters.Request(names=["node.mode", "node.realtime_priority"]))
        future.add_done_callback(self._answered)

    def _answered(self, future: Any) -> None:
        self.decided = True
        if self._timer is not None:
            self._timer.cancel()  # destroyed in restore(), outside the executor's callbacks
        try:
            mode, prio = future.result().values
        except Exception:  # noqa: BLE001 - not a plant of this stack (no such parameters): leave it
            return
        if mode.string_value == "realtime" and prio.integer_value > 0:
            self.apply(int(prio.integer_value), f"as the plant: {mode.string_value}, priority {prio.integer_value}")

    def _stop_looking(self) -> None:
        timer, client, self._timer, self._client = self._timer, self._client, None, None
        try:
            if timer is not None:
                self.node.destroy_timer(timer)
            if client is not None:
                self.node.destroy_client(client)
        except Exception:  # noqa: BLE001 - the node is destroyed already (and its timer and client with it)
            pass


def follow_plant(node: Any, priority: int) -> PlantScheduling:
    """Apply ``node.realtime_priority`` to this process (see the module docstring)."""
    return PlantScheduling(node, priority)

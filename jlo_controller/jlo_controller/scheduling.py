"""Real-time scheduling of a controller process (``node.realtime_priority``), as the plant decides.

A controller on a realtime plant is half of every cycle's round trip: under the normal scheduler
its answer waits behind every other process on a loaded machine, and the plant counts the cycle
missed. So a controller executable asks for what the realtime plant has: SCHED_FIFO for every
thread of its process (the DDS threads that deliver the states too; threads started later get it
from :func:`jlo_controller.ros_common.spin_events`) and its memory locked
(:func:`jlo_msgs_py.realtime.make_realtime`), and freezes the objects alive then out of the
garbage collector (a full collection then has only the objects made since to look at).

**The set-up is over before the node answers its first state.** Locking the memory of a process
with numba and the middleware loaded (~700 MB) faults every page in: 0.3-1 s idle, seconds at
load, during which the thread that does it answers nothing, and a lock taken in a thread of its
own while the node already answers stalls the answering thread's page faults and allocations
(the process's memory-map lock) for as long. Either way a drive already enabled sees no command
for hundreds of cycles, quick-stops and faults its 100-cycle watchdog
(``bench/bench_rt_startup.py`` measures it). So a node that follows a plant **holds** the states
it receives (:meth:`PlantScheduling.hold`: it neither answers nor publishes for them) until
the scheduling is decided and set up, and only then answers (the newest state it holds, as any
state). A drive is not enabled before its first command (the simulated plant's ``auto_enable``)
or before the service call that follows it (the ADS bridge, ``experiment --plant external``), so
the held cycles cost nothing.

``node.realtime_priority``:

* ``-1`` (the default): as the plant. Once a node publishes /jlo/state, its parameters ``node.mode``
  and ``node.realtime_priority`` are asked for (its ``get_parameters`` service, once the graph names
  that node: a publisher is seen a while before its node's name, :func:`parameter_service`;
  asynchronously; at once when the first state arrives, else every ``LOOK_PERIOD_S``; again every
  ``ASK_AGAIN_S`` through a new client until it answers, and a plant asked but silent
  ``ASKED_UNANSWERED_S`` after the first state is given up with one WARN line: the node then
  answers under the normal scheduler); a realtime plant (or the ADS bridge, always realtime) with a
  priority above 0 gives this process the same priority; a lock-step plant leaves it alone
  (lock-step needs no wall-clock deadline: nothing changes, results bit for bit as without). A state
  publisher without that service (``ros2 bag play``, a tool) is taken as "not this stack's plant"
  ``UNANSWERED_S`` after its first state (one WARN line): the node then answers under the normal
  scheduler;
* ``0``: never (nothing held);
* ``1``-``99``: that priority, at once, before the node spins.

Refused by the OS (no CAP_SYS_NICE, no rtprio limit): one WARN line, and the controller runs on
under the normal scheduler. Only the executables apply it (:func:`follow_plant`, from the
controller's main): a node built inside another process (a test) never changes that process's
scheduling, and holds nothing.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from typing import Any

from jlo_msgs_py.config import param
from jlo_msgs_py.realtime import make_realtime

from jlo_msgs_py import topics

AS_PLANT = -1
LOOK_PERIOD_S = 0.2  # how often the graph is looked at until the plant has answered
#: a state publisher that has not answered the parameter request this long after the first held
#: state is not a plant of this stack (a bag player, a tool): the node answers on the normal scheduler
UNANSWERED_S = 5.0
ASK_AGAIN_S = 1.0  # a request without an answer this long is sent again, through a new client
#: a plant that was asked but has not answered this long after the first held state: the node
#: answers on the normal scheduler (one WARN line) instead of holding the loop for good
ASKED_UNANSWERED_S = 30.0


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
        self.held_states = 0  # states received while holding
        self._held_since = 0.0  # when the first state was held (monotonic; 0 = none yet)
        self._held: dict[Callable[[Any], None], Any] = {}  # state callback -> the newest state it held
        self._restore: Callable[[], None] | None = None
        self._timer: Any = None
        self._client: Any = None
        self._asked_at = 0.0  # when the plant was last asked (monotonic; 0 = not yet)
        self.unanswered_asks = 0  # requests that got no answer within ASK_AGAIN_S
        if priority > 0:
            self.apply(priority, "node.realtime_priority")
        elif priority == AS_PLANT:
            self._timer = node.create_timer(LOOK_PERIOD_S, self._look)

    def hold(self, callback: Callable[[Any], None], msg: Any) -> bool:
        """True if the state ``msg`` must not be answered yet (see the module docstring): a node's
        state callback starts with ``if self.scheduling is not None and self.scheduling.hold(
        self._on_state, msg): return``. The newest held state is handed to ``callback`` (in the
        executor's thread) once the holding ends, so it is answered then (a lock-step plant sends
        the next only after that answer). The first held state makes the node look at the graph
        at once."""
        if self.decided:
            return False
        self.held_states += 1
        self._held[callback] = msg
        if not self._held_since:
            self._held_since = time.monotonic()
            self._look()
        return True

    def _decide(self) -> None:
        self.decided = True
        if self._timer is not None:
            self._timer.cancel()  # destroyed in restore(), outside the executor's callbacks
        held, self._held = self._held, {}
        for callback, msg in held.items():
            callback(msg)

    def apply(self, priority: int, why: str) -> None:
        # Synchronously, in the thread that will answer (already SCHED_FIFO when the lock runs):
        # every page faulted in and locked before the first answer (the module docstring).
        notes, self._restore = make_realtime(priority, lock_memory=True)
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
        """Find the node that publishes /jlo/state and ask it for its mode and priority; ask again
        every ``ASK_AGAIN_S`` until it answers (a request sent before the server's reply writer
        matched this client is lost, and on a loaded machine that matching takes seconds)."""
        if self.decided:
            return
        from rcl_interfaces.srv import GetParameters

        node = self.node
        now = time.monotonic()
        if self._asked_at:
            if now - self._asked_at < ASK_AGAIN_S:
                return
            # No answer: a request lost before the server's reply writer matched this client, or a
            # client matched to a server that never answers (one of a node gone, until its lease
            # runs out): asked again through a new client, whose endpoints are matched afresh.
            self.unanswered_asks += 1
            self._asked_at = 0.0
            self._drop_client()
        waited = now - self._held_since if self._held_since else 0.0
        if self.unanswered_asks and waited > ASKED_UNANSWERED_S:
            node.get_logger().warning(f"the node publishing {topics.STATE} did not answer its get_parameters "
                                      f"request ({self.unanswered_asks} asked, {waited:.0f} s after its first "
                                      "state): answering under the normal scheduler")
            self._decide()
            return
        if not self.unanswered_asks and waited > UNANSWERED_S:
            node.get_logger().warning(f"the node publishing {topics.STATE} has no get_parameters service "
                                      f"{UNANSWERED_S:g} s after its first state (not this stack's plant): "
                                      "answering under the normal scheduler")
            self._decide()
            return
        if self._client is None:
            service = parameter_service(node.get_publishers_info_by_topic(node.resolve_topic_name(topics.STATE)))
            if service is None:
                return  # looked at again at the next tick
            self._client = node.create_client(GetParameters, service)
        if self._client.service_is_ready():
            self._ask(now)

    def _ask(self, now: float) -> None:
        from rcl_interfaces.srv import GetParameters

        self._asked_at = now
        future = self._client.call_async(GetParameters.Request(names=["node.mode", "node.realtime_priority"]))
        future.add_done_callback(self._answered)

    def _answered(self, future: Any) -> None:
        if self.decided:
            return  # an answer to a request asked again
        try:
            mode, prio = future.result().values
        except Exception:  # noqa: BLE001 - not a plant of this stack (no such parameters): leave it
            mode = prio = None
        if mode is not None and mode.string_value == "realtime" and prio.integer_value > 0:
            self.apply(int(prio.integer_value), f"as the plant: {mode.string_value}, priority {prio.integer_value}")
        self._decide()  # after the set-up: the held states are answered from now on

    def _drop_client(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            try:
                self.node.destroy_client(client)
            except Exception:  # noqa: BLE001 - the node is destroyed already
                pass

    def _stop_looking(self) -> None:
        timer, client, self._timer, self._client = self._timer, self._client, None, None
        try:
            if timer is not None:
                self.node.destroy_timer(timer)
            if client is not None:
                self.node.destroy_client(client)
        except Exception:  # noqa: BLE001 - the node is destroyed already (and its timer and client with it)
            pass


#: what the middleware names a publisher's node before that node's graph information has arrived
#: (it comes after the endpoint itself in discovery: a publisher can be seen for a while first)
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
UNKNOWN_NODE_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"


def parameter_service(publishers: Any) -> str | None:
    """The ``get_parameters`` service of the first publisher (``TopicEndpointInfo``) whose node is
    known; None while none is (a client made for the unknown name would never find a server)."""
    for info in publishers:
        if info.node_name != UNKNOWN_NODE_NAME and info.node_namespace != UNKNOWN_NODE_NAMESPACE:
            return f"{info.node_namespace.rstrip('/')}/{info.node_name}/get_parameters"
    return None


def follow_plant(node: Any, priority: int) -> PlantScheduling:
    """Apply ``node.realtime_priority`` to this process (see the module docstring); the node's
    ``scheduling`` attribute is set to it (its state callback then asks :meth:`PlantScheduling.hold`)."""
    scheduling = PlantScheduling(node, priority)
    node.scheduling = scheduling
    return scheduling

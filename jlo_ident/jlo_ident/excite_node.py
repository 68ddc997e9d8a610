"""The excitation node: answers every /jlo/state with the experiment's command for that cycle.

A thin shell around :mod:`jlo_ident.core.excitation` (the same generators the offline path
uses): in lock-step the plant publishes the state of cycle k, this node publishes the command
stamped k, ``excitation.command(k - k0)`` with k0 the first cycle it saw. So a bag recorded from
this run holds exactly the numbers of ``run_open_loop(plant, excitation.commands_rad_s)``.

It also publishes the experiment's description on /jlo/ident/experiment (latched, then once per
second of experiment time), so that ``identify`` knows which experiment a bag holds and can
regenerate the schedule.
"""

from __future__ import annotations

import json
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from jlo_msgs_py import convert, topics

from .bagwrite import experiment_marker
from .core.excitation import Excitation

SOURCE = "jlo_ident_excite"  # header.frame_id of our commands (the drive tells senders apart by it)


def qos_profile(spec: topics.QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if spec.keep_all else HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
        else DurabilityPolicy.VOLATILE)


class ExciteNode(Node):
    """Answer /jlo/state with the excitation; ``finished`` once ``tail_cycles`` after its end.

    ``error`` is set (and the node stops answering) when the plant's stamps do not fit the
    excitation's control period, or (``tolerate_gaps`` False: a plant in lock-step) when a cycle's
    state never came. A device on its own clock (a hardware bridge) can lose a state under load:
    with ``tolerate_gaps`` the missing cycles are counted (``gaps``) and the experiment goes on on
    the device's clock (``identify`` aligns by stamp).

    ``start(hold=True)`` answers every state with 0 without starting the experiment (a drive that
    must be enabled by a service gets commands before and while it is enabled); :meth:`release`
    starts it with the next state.
    """

    def __init__(self, excitation: Excitation, *, tail_cycles: int = 100, context: Any = None,
                 node_name: str = "jlo_ident_excite", start: bool = True, namespace: str | None = None) -> None:
        # namespace None: the context's (``--ros-args -r __ns:=/left``); topics are relative
        super().__init__(node_name, context=context, **({} if namespace is None else {"namespace": namespace}))
        self.excitation = excitation
        self.period_ns = int(round(1e9 / excitation.control_rate_hz))
        self.tail_cycles = int(tail_cycles)
        self.first_cycle: int | None = None
        self.last_cycle: int | None = None
        self.answered = 0
        self.finished = False
        self.error: str | None = None
        self.started = start
        self.holding = False
        self.held = 0  # states answered with 0 while holding
        self.tolerate_gaps = False
        self.gaps = 0  # cycles whose state never came (tolerate_gaps)
        cq = qos_profile(topics.CYCLE_QOS)
        self._pub_cmd = self.create_publisher(JointState, topics.COMMAND, cq)
        self._pub_marker = self.create_publisher(String, topics.IDENT_EXPERIMENT, qos_profile(topics.LATCHED_QOS))
        self._sub = self.create_subscription(JointState, topics.STATE, self._on_state,
                                             qos_profile(topics.CYCLE_SUB_QOS))
        self._marker_msg: String | None = None

    @property
    def command_publisher(self) -> Any:
        return self._pub_cmd

    @property
    def end_cycle(self) -> int:
        return self.excitation.n_cycles + self.tail_cycles

    def start(self, hold: bool = False) -> None:
        """Begin answering (used when waiting for a recorder before the first command); with
        ``hold``, answer 0 until :meth:`release`."""
        self.holding = hold
        self.started = True

    def hold(self) -> None:
        """Answer every state with 0 from now on (while the drive is being disabled at the end)."""
        self.holding = True

    def release(self) -> None:
        """Start the experiment with the next state (after ``start(hold=True)``)."""
        self.holding = False

    def _on_state(self, msg: JointState) -> None:
        if not self.started or self.error or (self.finished and not self.holding):
            return
        stamp = convert.ns_from_time(msg.header.stamp)
        cycle, rest = divmod(stamp, self.period_ns)
        if rest:
            self.error = (f"/jlo/state stamp {stamp} ns is not a multiple of the excitation's control period "
                          f"{self.period_ns} ns: the plant runs at another rate (--control-rate-hz)")
            return
        if self.holding:
            self._pub_cmd.publish(convert.command_to_msg(stamp, 0.0, SOURCE))
            self.held += 1
            return
        if self.first_cycle is None:
            self.first_cycle = cycle
            self._marker_msg = String(data=json.dumps(experiment_marker(self.excitation, cycle, self.period_ns)))
            self._pub_marker.publish(self._marker_msg)
        elif self.last_cycle is not None and cycle > self.last_cycle + 1 and self.tolerate_gaps:
            self.gaps += cycle - self.last_cycle - 1
        elif self.last_cycle is not None and cycle > self.last_cycle + 1:
            self.error = (f"/jlo/state jumped from cycle {self.last_cycle} to {cycle}: the plant is not in lock-step "
                          "(or runs at another rate than --control-rate-hz)")
            return
        i = cycle - self.first_cycle
        if i < 0:
            return  # a state from before our start, re-sent
        self._pub_cmd.publish(convert.command_to_msg(stamp, self.excitation.command(i), SOURCE))
        if self.last_cycle is None or cycle > self.last_cycle:
            self.answered += 1
            if self._marker_msg is not None and i > 0 and i % int(self.excitation.control_rate_hz) == 0:
                self._pub_marker.publish(self._marker_msg)
        self.last_cycle = cycle
        if i + 1 >= self.end_cycle:
            self.finished = True

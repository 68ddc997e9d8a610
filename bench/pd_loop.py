"""The bench's side of a plant run: the plant as a ``ros2 run jlo_sim plant`` subprocess and a
PD* controller (Eq. 5.12) in the bench's own process that answers its states, with the arrival
of each state and the moment its answer went out traced (the controller side of the round trip).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from children import start

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def qos():
    from jlo_sim.node import qos_profile

    from jlo_msgs_py import topics

    return qos_profile(topics.CYCLE_QOS)


TRACE_MAX = 400_000  # states traced (400 s at 1 kHz)


class PdController:
    """PD* law of Eq. 5.12 (k_p = 100 rad/s/Nm on the torque error; the D term is left out as in
    the stack's tests), reference: 2 Nm. Answers every /jlo/state, re-answers re-sent ones.

    ``raw`` False: rclpy message objects both ways (the lock-step rounds, comparable with earlier
    figures); True: as the stack's controller nodes do it (``jlo_controller.cdr``: the few numbers
    read from the serialized state, a pre-serialized command patched in place; ~20 us less each
    way)."""

    def __init__(self, node, raw: bool = False) -> None:
        import numpy as np
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import topics

        q = qos()
        self.pub = node.create_publisher(JointState, topics.COMMAND, q)
        self.cmd = JointState()
        self.cmd.name = ["motor"]
        self.cmd.header.frame_id = "bench_pd"
        self.cycles = 0
        self.last_ns = -1
        self.t_first = 0.0
        self.t_mark = 0.0
        self.mark_at = 0
        self.closed = False
        self.node = node
        self.tracing = False
        # arrival of each new state in this process (monotonic ns): the controller side's stalls
        self.last_arrival = 0
        self.max_gap_ns = 0
        self.gaps_over_2ms = 0
        self.gaps: list[tuple[float, int]] = []  # (monotonic s, gap ns) of the gaps over 2 ms
        # per new state while tracing: its stamp, when it arrived here and when the answer was
        # handed to DDS (monotonic ns, the plant's clock too): the round trip's legs (print_legs)
        self.trace = np.zeros((TRACE_MAX, 3), dtype=np.int64)
        self.n_trace = 0
        if raw:
            from jlo_controller.cdr import CommandWriter, decode_joint_state

            self._decode = decode_joint_state
            self._writer = CommandWriter("bench_pd")
            self.sub = node.create_subscription(JointState, topics.STATE, self.on_state_raw, q, raw=True)
        else:
            self.sub = node.create_subscription(JointState, topics.STATE, self.on_state, q)

    def close(self) -> None:
        self.closed = True
        self.node.destroy_subscription(self.sub)
        self.node.destroy_publisher(self.pub)

    def _new_state(self, ns: int) -> bool:
        """Count a new state (not a re-sent one) and its arrival; True if it is new."""
        if ns == self.last_ns:
            return False
        self.last_ns = ns
        self.cycles += 1
        now = time.monotonic_ns()
        if self.last_arrival:
            gap = now - self.last_arrival
            if gap > self.max_gap_ns:
                self.max_gap_ns = gap
            if gap > 2_000_000:
                self.gaps_over_2ms += 1
                self.gaps.append((now * 1e-9, gap))
        self.last_arrival = now
        if self.cycles == self.mark_at:
            self.t_mark = time.perf_counter()
        return True

    def _traced(self, ns: int) -> None:
        if self.tracing and self.n_trace < TRACE_MAX:
            row = self.trace[self.n_trace]
            row[0], row[1], row[2] = ns, self.last_arrival, time.monotonic_ns()
            self.n_trace += 1

    def on_state(self, msg) -> None:
        if self.closed:  # the EventsExecutor may still deliver a state queued before close()
            return
        stamp = msg.header.stamp
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        new = self._new_state(ns)
        self.cmd.header.stamp = stamp
        self.cmd.velocity = [100.0 * (2.0 - msg.effort[1])]
        self.pub.publish(self.cmd)
        if new:
            self._traced(ns)

    def on_state_raw(self, raw: bytes) -> None:
        if self.closed:
            return
        ns, _p, _v, effort = self._decode(raw)
        new = self._new_state(ns)
        self.pub.publish(self._writer.serialize(ns, 100.0 * (2.0 - effort[1])))
        if new:
            self._traced(ns)


def start_plant(*params: str, root: Path = REPO) -> subprocess.Popen:
    """``ros2 run jlo_sim plant --ros-args -p ...`` of the checkout ``root`` (its ``.venv``; default:
    this one), a child of the bench (:mod:`children`)."""
    args = [str(root / ".venv" / "bin" / "ros2") if root != REPO else str(VENV_BIN / "ros2"), "run", "jlo_sim",
            "plant", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return start(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=root)

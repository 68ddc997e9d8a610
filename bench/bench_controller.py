"""Controller cost and the ROS closed loop with two controllers, measured side by side in one run.

    .venv/bin/python bench/bench_controller.py [--cycles 20000] [--ros-cycles 6000] [--repeats 5] [--no-ros]

Prints

1. the cost of one controller update, per cycle, for PD*, the feedback-linearizing law and their
   learning versions pd_star_ilc / fl_ilc (the learning update's cycle separately):
   * ``update()`` called from Python (what a controller node does per /jlo/state),
   * the law alone inside a compiled loop (``_shadow_run``: what a background controller costs
     offline), and the law's share of the compiled closed loop (``run_closed_loop`` minus
     ``run_open_loop`` of the same plant);
2. the lock-step ROS closed loop at 1 kHz, every node its own process (``ros2 run``: plant,
   reference, controllers): one active controller alone, and one active + one shadow controller
   (the inactive one computing every cycle in the background), as real-time factors (simulated
   seconds per wall second), next to a raw rclpy ping-pong between two processes measured in
   the same run (the floor of one cycle's round trip); and the loop with each learning
   controller driving.

Best of ``--repeats`` for the offline timings (compilation excluded). The machine may be shared:
compare the numbers of one run with each other, not with another run's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from children import start

REPO = Path(__file__).resolve().parents[1]


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def offline_costs(cycles: int, repeats: int) -> None:
    from jlo_controller.core import FLILC, FeedbackLinearizing, PDStar, PDStarILC, make_reference
    from jlo_controller.core.offline import _shadow_run, references_for
    from jlo_model.params import PlantParams
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_closed_loop, run_open_loop
    from jlo_sim.core.plant import Plant

    pp = PlantParams()
    ref = make_reference("trapezoid_pulses", rise_time_s=0.02)
    refs = references_for(Plant(pp), ref, cycles)
    print(f"controller update cost per cycle ({cycles} cycles of the default plant and gait, 10 Nm pulses, "
          f"best of {repeats}):")
    print(f"  {'controller':20s} {'Python update()':>15s} {'compiled law':>13s} {'closed loop':>12s} "
          f"{'open loop, same u':>18s} {'law share':>10s} {'closed-loop RTF':>16s}")
    for ctrl in (PDStar(), FeedbackLinearizing(), PDStarILC(), FLILC()):
        # The controller's own closed-loop run: its measurements (so the law takes its usual
        # branches) and its commands (the open-loop baseline replays them: same plant trajectory).
        run = run_closed_loop(Plant(pp), ctrl.law, ctrl.params_array, ctrl.state.copy(), refs)
        outputs = np.ascontiguousarray(run.outputs[:-1])
        commands = run.commands.copy()
        rows = [outputs[i, :K.N_MEAS].copy() for i in range(cycles)]

        def python_calls(ctrl=ctrl, rows=rows) -> None:
            upd = ctrl.update
            for i, m in enumerate(rows):
                upd(i * 1e-3, 1e-3, m, refs[i])

        ctrl.update(0.0, 1e-3, rows[0], refs[0])  # compile / load everything first
        _shadow_run(ctrl.law, outputs, refs, 0, pp.control_period_ns, ctrl.params_array, ctrl.state)
        run_open_loop(Plant(pp), commands[:10])
        t_py = _best(python_calls, repeats) / cycles
        t_law = _best(lambda ctrl=ctrl, outputs=outputs: _shadow_run(ctrl.law, outputs, refs, 0, pp.control_period_ns,
                                                      ctrl.params_array, ctrl.state), repeats) / cycles
        t_closed = _best(lambda ctrl=ctrl: run_closed_loop(Plant(pp), ctrl.law, ctrl.params_array,
                                                           ctrl.state.copy(), refs), repeats) / cycles
        t_open = _best(lambda commands=commands: run_open_loop(Plant(pp), commands), repeats) / cycles
        print(f"  {type(ctrl).__name__:20s} {t_py * 1e6:12.2f} us {t_law * 1e9:10.1f} ns {t_closed * 1e9:9.0f} ns "
              f"{t_open * 1e9:15.0f} ns {(t_closed - t_open) * 1e9:7.0f} ns {1e-3 / t_closed:15.0f}x")
    print("  (Python update(): what a controller node pays per /jlo/state; compiled law: the law alone in a "
          "compiled loop;\n   law share: closed loop minus the plant replaying the same commands -- noisy, "
          "can come out below 0)")
    learning_update_cost(pp, refs, repeats)


def learning_update_cost(pp, refs: np.ndarray, repeats: int) -> None:
    """The learning controllers' per-call cost through update(), split into ordinary cycles and the
    cycles on which the learning law runs (once per pulse: O(trial length))."""
    from jlo_controller.core import FLILC, PDStarILC, simulate
    from jlo_sim.core import kernel as K
    from jlo_sim.core.plant import Plant

    print("  learning controllers through update(), per call (min over repeats of each cycle's time):")
    for cls in (PDStarILC, FLILC):
        run = simulate(Plant(pp), cls(), refs)
        rows = [np.ascontiguousarray(run.outputs[i, :K.N_MEAS]) for i in range(refs.shape[0])]
        best = np.full(refs.shape[0], np.inf)
        learn = np.zeros(refs.shape[0], dtype=bool)
        for _ in range(repeats):
            ctrl = cls()
            ctrl.update(0.0, 1e-3, rows[0], refs[0])
            ctrl.reset(rows[0])
            upd = ctrl.update
            clock = time.perf_counter_ns
            for i, m in enumerate(rows):
                before = ctrl.updates
                t0 = clock()
                upd(i * 1e-3, 1e-3, m, refs[i])
                dt = clock() - t0
                if dt < best[i]:
                    best[i] = dt
                learn[i] = ctrl.updates > before
        ordinary = best[~learn]
        print(f"    {cls.name:12s} ordinary cycle median {np.median(ordinary) / 1e3:6.2f} us, p99 "
              f"{np.percentile(ordinary, 99) / 1e3:6.2f} us; learning-update cycle ({int(learn.sum())}x) max "
              f"{best[learn].max() / 1e3 if learn.any() else float('nan'):6.2f} us  (budget at 1 kHz: 1000 us)")


# ---- ROS ------------------------------------------------------------------------------------------
ECHO = r"""
import sys, rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from jlo_controller.ros_common import qos_profile
from jlo_msgs_py import topics
rclpy.init()
n = Node("bench_echo")
pub = n.create_publisher(JointState, "/bench/pong", qos_profile(topics.CYCLE_QOS))
n.create_subscription(JointState, "/bench/ping", lambda m: pub.publish(m), qos_profile(topics.CYCLE_QOS))
from rclpy.experimental import EventsExecutor
ex = EventsExecutor(); ex.add_node(n)
while rclpy.ok():
    ex.spin_once(timeout_sec=0.1)
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start(args: list[str]) -> subprocess.Popen:
    return start(args, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)


def _stop(procs: list[subprocess.Popen]) -> None:
    import signal

    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def ros_loop(node, executor, cycles: int, shadow: bool, active: str = "pd_star", compose: bool = False) -> float:
    """RTF of the lock-step loop over ``cycles`` cycles after a 500-cycle warm-up. ``compose``: the
    reference node in the controller's process (``--with-reference``, as the experiments run it)."""
    from jlo_controller.manager_node import _raw_stamp
    from jlo_controller.ros_common import qos_profile
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    warm = 500
    if compose:
        procs = [_start(["ros2", "run", "jlo_controller", active, "--with-reference"])]
    else:
        procs = [_start(["ros2", "run", "jlo_controller", "reference"]),
                 _start(["ros2", "run", "jlo_controller", active])]
    subscribers = 3 + int(shadow)  # reference, controller(s) and this process on /jlo/state
    if shadow:
        procs.append(_start(["ros2", "run", "jlo_controller", "feedback_linearizing", "--ros-args", "-p",
                             "node.autostart:=inactive", "-p", "node.shadow:=true"]))
    marks: dict[str, tuple[int, float]] = {}  # first state seen at/after the start and the end cycle

    def on_state(raw: bytes) -> None:
        # ">=": this process may drop a state when it falls behind (KEEP_LAST 10); use the cycle seen.
        k = _raw_stamp(raw) // 1_000_000
        if k >= warm and "start" not in marks:
            marks["start"] = (k, time.perf_counter())
        if k >= warm + cycles and "end" not in marks:
            marks["end"] = (k, time.perf_counter())

    sub = node.create_subscription(JointState, topics.STATE, on_state, qos_profile(topics.CYCLE_QOS), raw=True)
    try:
        # Every controller configured (subscribed to /jlo/state) before the plant starts, so the
        # shadow runs in every measured cycle.
        deadline = time.monotonic() + 120.0
        while node.count_subscribers(topics.STATE) < subscribers and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        # start gate: without it the plant may run before this process's subscription matched and
        # finish unseen (a NaN figure)
        procs.append(_start(["ros2", "run", "jlo_sim", "plant", "--ros-args", "-p",
                             f"node.max_cycles:={warm + cycles + 10}", "-p", "node.publish_internals:=false",
                             "-p", f"node.start_after_subscribers:={subscribers}"]))
        while "end" not in marks and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_subscription(sub)
        _stop(procs)
    if "end" not in marks:
        return float("nan")
    (k0, t0), (k1, t1) = marks["start"], marks["end"]
    return (k1 - k0) * 1e-3 / (t1 - t0)


def ping_pong(node, executor, n: int = 3000) -> float:
    """Round trips per second between this process and an echo process."""
    from jlo_controller.ros_common import qos_profile
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    proc = start([sys.executable, "-c", ECHO], env=_env(), stdout=subprocess.DEVNULL,
                 stderr=subprocess.DEVNULL)
    q = qos_profile(topics.CYCLE_QOS)
    pub = node.create_publisher(JointState, "/bench/ping", q)
    got = [0]
    running = [True]
    msg = JointState()
    msg.name = ["motor"]
    msg.velocity = [0.0]

    def on_pong(_m) -> None:
        if running[0]:
            got[0] += 1
            pub.publish(msg)

    sub = node.create_subscription(JointState, "/bench/pong", on_pong, q)
    try:
        deadline = time.monotonic() + 60.0
        while (pub.get_subscription_count() == 0 or sub.get_publisher_count() == 0) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        pub.publish(msg)
        while got[0] < 200 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        start_count, t0 = got[0], time.perf_counter()
        while got[0] < start_count + n and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        rate = (got[0] - start_count) / (time.perf_counter() - t0)
    finally:
        running[0] = False
        _stop([proc])
        for _ in range(5):
            executor.spin_once(timeout_sec=0.01)
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
    return rate


def ros_costs(cycles: int) -> None:
    import domain_coordinator
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with domain_coordinator.domain_id() as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        rclpy.init()
        node = Node("bench_controller")
        ex = EventsExecutor()
        ex.add_node(node)
        try:
            pp = ping_pong(node, ex)
            one = ros_loop(node, ex, cycles, shadow=False)
            two = ros_loop(node, ex, cycles, shadow=True)
            learning = {name: ros_loop(node, ex, cycles, shadow=False, active=name)
                        for name in ("pd_star_ilc", "fl_ilc")}
            composed = {name: ros_loop(node, ex, cycles, shadow=False, active=name, compose=True)
                        for name in ("pd_star", "pd_star_ilc", "fl_ilc")}
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(f"\nROS lock-step closed loop at 1 kHz, {cycles} cycles, every node its own process:")
    print(f"  raw ping-pong between two processes: {pp:8.0f} round trips/s ({pp / 1000:.2f}x a 1 kHz loop)")
    print(f"  plant + reference + PD*:              RTF {one:6.2f}  ({one * 1000 / pp * 100:.0f} % of ping-pong)")
    print(f"  ... + FL in the background (shadow):  RTF {two:6.2f}  ({two * 1000 / pp * 100:.0f} % of ping-pong, "
          f"{two / one * 100:.0f} % of one controller)")
    for name, rtf in learning.items():
        print(f"  plant + reference + {name:16s} RTF {rtf:6.2f}  ({rtf / one * 100:.0f} % of PD*'s loop)")
    print("  the reference node in the controller's process (--with-reference, as the experiments run):")
    for name, rtf in composed.items():
        sep = one if name == "pd_star" else learning[name]
        print(f"  plant + {name + ' + reference':28s} RTF {rtf:6.2f}  ({rtf / sep:.2f}x its own-process figure above)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--ros-cycles", type=int, default=6000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-ros", action="store_true")
    a = ap.parse_args()
    offline_costs(a.cycles, a.repeats)
    if not a.no_ros:
        ros_costs(a.ros_cycles)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Cost of the preview controller next to FL+FF, measured side by side in one run.

    .venv/bin/python bench/bench_preview.py [--seconds 5] [--ros-cycles 4000] [--no-ros]

Prints

1. the node-side ``update()`` per cycle over a pulse run (what a controller node does per
   /jlo/state): FL+FF, and preview with the 250-cycle horizon -- its mean, its median, and the
   cycles that plan a pulse (one per pulse) separately -- plus the horizon's cost per cycle in the
   reference node (the incremental cache) and its (de)serialization;
2. the same loop paced at 1 kHz (each cycle starts at its deadline, as the plant's realtime mode does):
   the cycles whose update() alone takes longer than the 1 ms period (a deadline miss of the
   controller) and the cycles the OS started more than a period late (scheduling, not the
   controller) -- the planning runs in a worker thread and drives ``plan_delay_cycles`` later, so
   no cycle should wait for it;
3. the lock-step ROS loop at 1 kHz through ``ros2 run`` processes: plant + reference + FL+FF, and
   plant + reference publishing the horizon + preview, as real-time factors (simulated seconds per
   wall second; target >= 2x), side by side with the reference node in its own process (old) and in
   the controller's process (``--with-reference``, new: what the experiments run), medians of
   ``--ros-rounds`` interleaved runs, with the raw ping-pong of bench_controller.py.

The machine may be shared: compare the numbers of one run with each other, not with another run's.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
H = 250


def _pulse_inputs(seconds: float) -> tuple[Any, int, Any, np.ndarray, np.ndarray, float]:
    """The pulse experiment's plant parameters, cycle count, reference, references and horizon (both benches)."""
    from jlo_controller.core import make_reference
    from jlo_controller.core.offline import references_for
    from jlo_controller.core.preview import horizon_values
    from jlo_model.params import PlantParams
    from jlo_sim.core.plant import Plant

    pp = PlantParams()
    n = int(seconds * pp.control_rate_hz)
    ref = make_reference("trapezoid_pulses")
    refs = references_for(Plant(pp), ref, n)
    ahead = horizon_values(ref, 0, n + H, pp.control_period_ns)
    return pp, n, ref, refs, ahead, pp.control_period_ns * 1e-9


def _warm_controllers(dt: float) -> tuple[tuple[str, Any], ...]:
    """FL+FF and preview, compiled (preview's planner too) before any cycle is timed."""
    from jlo_controller.core import FeedbackLinearizing
    from jlo_controller.core.preview import Preview

    fl, preview = FeedbackLinearizing(), Preview()
    fl.update(0.0, dt, np.zeros(6), np.zeros(2))
    preview.warm_up()
    return (("FL+FF", fl), ("preview", preview))


def offline_costs(seconds: float) -> None:
    from jlo_controller.horizon_io import HorizonWriter, decode_horizon
    from jlo_controller.reference_node import _HorizonCache
    from jlo_sim.core import kernel as K
    from jlo_sim.core.plant import Plant

    pp, n, ref, refs, ahead, dt = _pulse_inputs(seconds)
    out = {}
    for name, ctrl in _warm_controllers(dt):
        plant = Plant(pp)
        ctrl.reset(plant.y[:K.N_MEAS].copy())
        cost = np.empty(n)
        for k in range(n):
            meas = plant.y[:K.N_MEAS].copy()
            t0 = time.perf_counter()
            if ctrl.uses_horizon:
                ctrl.set_horizon(k * pp.control_period_ns, ahead[k:k + H])
            u = ctrl.update(k * pp.control_period_ns * 1e-9, dt, meas, refs[k])
            cost[k] = time.perf_counter() - t0
            plant.step(u)
        out[name] = (cost, getattr(ctrl, "plans", 0))
    print(f"node-side update() per cycle over {seconds:g} s of pulses ({len(out['preview'][0])} cycles):")
    base = np.median(out["FL+FF"][0])
    for name, (cost, plans) in out.items():
        c = np.sort(cost)[::-1]
        plan_cycles = c[:plans] if plans else np.zeros(0)
        rest = c[plans:]
        print(f"  {name:8s} mean {cost.mean() * 1e6:8.1f} us  median {np.median(cost) * 1e6:6.1f} us "
              f"({np.median(cost) / base:4.1f}x FL+FF)  without the planning cycles: p99 "
              f"{np.percentile(rest, 99) * 1e6:6.1f} us")
        if plans:
            print(f"  {'':8s} {plans} planning cycles (one per pulse): {plan_cycles.mean() * 1e3:.1f} ms mean, "
                  f"{plan_cycles.max() * 1e3:.1f} ms max")
    cache = _HorizonCache(ref, H, pp.control_period_ns)
    cache.values(0)
    t0 = time.perf_counter()
    for k in range(1, 5001):
        cache.values(k)
    t_cache = (time.perf_counter() - t0) / 5000
    w = HorizonWriter(H)
    vals = ahead[:H].copy()
    t0 = time.perf_counter()
    for k in range(5000):
        raw = w.serialize(k * 1_000_000, vals)
    t_ser = (time.perf_counter() - t0) / 5000
    t0 = time.perf_counter()
    for _ in range(5000):
        decode_horizon(raw)
    t_de = (time.perf_counter() - t0) / 5000
    print(f"horizon of {H} cycles: reference-node cache {t_cache * 1e6:.1f} us/cycle, serialize {t_ser * 1e6:.1f} us, "
          f"decode {t_de * 1e6:.1f} us")


def paced_misses(seconds: float) -> None:
    """Offline loop paced at 1 kHz wall time: deadline misses of FL+FF and preview, side by side."""
    from jlo_sim.core import kernel as K
    from jlo_sim.core.plant import Plant

    pp, n, ref, refs, ahead, dt = _pulse_inputs(seconds)
    print(f"\npaced at 1 kHz wall time, {seconds:g} s of pulses (the plan runs in preview's worker thread "
          "meanwhile):")
    for name, ctrl in _warm_controllers(dt):
        plant = Plant(pp)
        ctrl.reset(plant.y[:K.N_MEAS].copy())
        cost = np.empty(n)
        late = 0
        t_next = time.perf_counter() + 0.01
        for k in range(n):
            now = time.perf_counter()
            if now > t_next + dt:  # the OS let us start more than a cycle late: count it, re-anchor
                late += 1
                t_next = now
            wait = t_next - time.perf_counter()
            if wait > 0:
                time.sleep(wait)  # sleeping releases the GIL, as a node waiting in its executor does
            meas = plant.y[:K.N_MEAS].copy()
            t0 = time.perf_counter()
            if ctrl.uses_horizon:
                ctrl.set_horizon(k * pp.control_period_ns, ahead[k:k + H])
            u = ctrl.update(k * dt, dt, meas, refs[k])
            cost[k] = time.perf_counter() - t0
            plant.step(u)
            t_next += dt
        over = int(np.sum(cost > dt))
        print(f"  {name:8s} update() > 1 ms in {over:3d} of {n} cycles (p50 {np.median(cost) * 1e6:5.1f} us, "
              f"p99.9 {np.percentile(cost, 99.9) * 1e6:7.1f} us, max {cost.max() * 1e3:6.2f} ms; "
              f"{getattr(ctrl, 'plans', 0)} plans); cycles started > 1 cycle late: {late}")


def ros_costs(cycles: int, rounds: int = 3) -> None:
    import domain_coordinator
    import rclpy
    from bench_controller import _start, _stop, ping_pong
    from jlo_controller.manager_node import _raw_stamp
    from jlo_controller.ros_common import qos_profile
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    def loop(node, ex, active: str, horizon: int, compose: bool) -> float:
        warm = 500
        if compose:  # the reference node in the controller's process (what the experiments run)
            ref_file = Path(tmp) / f"reference_{horizon}.yaml"
            ref_file.write_text(f"reference:\n  ros__parameters:\n    node:\n      horizon_cycles: {horizon}\n")
            procs = [_start(["ros2", "run", "jlo_controller", "controller", active, f"--with-reference={ref_file}"])]
        else:
            procs = [_start(["ros2", "run", "jlo_controller", "reference", "--ros-args", "-p",
                             f"node.horizon_cycles:={horizon}"]),
                     _start(["ros2", "run", "jlo_controller", "controller", active])]
        marks: dict[str, tuple[int, float]] = {}

        def on_state(raw: bytes) -> None:
            k = _raw_stamp(raw) // 1_000_000
            if k >= warm and "start" not in marks:
                marks["start"] = (k, time.perf_counter())
            if k >= warm + cycles and "end" not in marks:
                marks["end"] = (k, time.perf_counter())

        sub = node.create_subscription(JointState, topics.STATE, on_state, qos_profile(topics.CYCLE_QOS), raw=True)
        try:
            deadline = time.monotonic() + 300.0
            while node.count_subscribers(topics.STATE) < 3 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            # start gate: the controller's, the reference's and this process's subscriptions matched,
            # or the plant may finish before this process sees its states (no figure at all)
            procs.append(_start(["ros2", "run", "jlo_sim", "plant", "--ros-args", "-p",
                                 f"node.max_cycles:={warm + cycles + 10}", "-p", "node.publish_internals:=false",
                                 "-p", "node.start_after_subscribers:=3"]))
            while "end" not in marks and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
        finally:
            node.destroy_subscription(sub)
            _stop(procs)
        if "end" not in marks:
            return float("nan")
        (k0, t0), (k1, t1) = marks["start"], marks["end"]
        return (k1 - k0) * 1e-3 / (t1 - t0)

    import statistics
    import tempfile

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    cases = (("FL+FF", "feedback_linearizing", 0), (f"preview (horizon {H})", "preview", H))
    rtf: dict[tuple[str, bool], list[float]] = {}
    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as tmp:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        rclpy.init()
        node = Node("bench_preview")
        ex = EventsExecutor()
        ex.add_node(node)
        try:
            pp = ping_pong(node, ex)
            for _ in range(rounds):  # interleaved, so both layouts see the same machine
                for label, active, horizon in cases:
                    for compose in (False, True):
                        rtf.setdefault((label, compose), []).append(loop(node, ex, active, horizon, compose))
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(f"\nROS lock-step closed loop at 1 kHz, {cycles} cycles (4 pulses per 3.9 s), {rounds} round(s) "
          f"interleaved; load average now {os.getloadavg()[0]:.2f}:")
    print(f"  raw ping-pong between two processes: {pp:8.0f} round trips/s")
    print("  | controller | reference in its own process (old) | in the controller's process (new) | new / old |")
    print("  |---|---|---|---|")
    for label, _a, _h in cases:
        old, new = (statistics.median(rtf[(label, c)]) for c in (False, True))
        runs = "; ".join(f"{x:.2f}" for x in rtf[(label, False)]), "; ".join(f"{x:.2f}" for x in rtf[(label, True)])
        print(f"  | plant + reference + {label} | RTF {old:.2f} (runs {runs[0]}) | RTF {new:.2f} (runs {runs[1]}) "
              f"| {new / old:.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--ros-cycles", type=int, default=4000)
    ap.add_argument("--no-ros", action="store_true")
    ap.add_argument("--ros-rounds", type=int, default=3, help="lock-step runs per layout and controller (median)")
    ap.add_argument("--paced-seconds", type=float, default=5.0, help="seconds of the 1 kHz paced loop (0 = skip)")
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    offline_costs(a.seconds)
    if a.paced_seconds > 0:
        paced_misses(a.paced_seconds)
    if not a.no_ros:
        ros_costs(a.ros_cycles, a.ros_rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

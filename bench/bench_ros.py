"""ROS-side benchmark of the plant node, measured side by side in one run.

1. raw rclpy ping-pong: round trips per second between two processes (JointState both ways,
   EventsExecutor), the ceiling of any lock-step loop over DDS on this machine;
2. lock-step closed loop: ``ros2 run jlo_sim plant`` (lockstep, all topics on) against a PD*
   controller (Eq. 5.12) in this process: control cycles per wall second, i.e. simulated seconds
   per wall second at 1 kHz, and its ratio to the ping-pong rate;
3. realtime mode at 1 kHz with the same law, cyclictest beside it: missed cycles, start delays,
   where the misses fall, and the machine's own floor for the missed cycles in the same seconds
   (``bench/realtime_round.py`` says what each figure is). ``--controller stack`` runs the stack's
   own ``pd_star`` executable instead of the bench's controller; ``--baseline DIR`` interleaves
   the windows with another checkout's (A B B A), for a before/after in one run; ``--watch-live``
   interleaves windows without and with a live view beside the loop (the Foxglove bridge and one
   official client subscribed to every per-cycle topic, ``bench/live_view.py``).

Targets: lock-step >= 2x real time and >= 60 % of the ping-pong rate; p99 <= 200 us
(the jitter's p99; the publish latency's p99 is printed next to it).
Rounds 1 and 2 alternate (``--rounds``) so that both see the same machine load.

    .venv/bin/python bench/bench_ros.py [--cycles 5000] [--rounds 2] [--realtime-s 6]
    .venv/bin/python bench/bench_ros.py --realtime-only --realtime-s 60
    .venv/bin/python bench/bench_ros.py --realtime-only --realtime-s 20 --realtime-windows 2 \\
        --controller stack --baseline /path/to/older/worktree [--hogs 1]
    .venv/bin/python bench/bench_ros.py --realtime-only --realtime-s 20 --realtime-windows 4 \
        --controller stack --watch-live

Its children (plant, controllers, echo, cyclictest, hogs) end with it, also on SIGINT/SIGTERM
(``bench/children.py``); its DDS domain is its own (domain_coordinator).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import realtime_round
from children import domain, hogs, start, stop
from live_view import LiveView
from pd_loop import REPO, VENV_BIN, PdController, qos, start_plant
from realtime_round import print_side_by_side, realtime, report


# ---- ping-pong ----------------------------------------------------------------------------------
def echo_main(gid: bool = False) -> int:
    """The other end of the ping-pong: answers every /bench/ping with a /bench/pong. With ``gid``
    (topics /bench/ping_gid, /bench/pong_gid) it subscribes as the plant takes its commands, with
    the publisher's GID (:class:`jlo_msgs_py.endpoint.GidSubscription`, the ping read from its bytes):
    the two ping-pong rates side by side are the cost of telling sources apart by endpoint."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_echo_gid" if gid else "bench_echo")
    q = qos()
    suffix = "_gid" if gid else ""
    pub = node.create_publisher(JointState, "/bench/pong" + suffix, q)
    out = JointState()
    out.name = ["motor"]

    def on_ping(msg: JointState) -> None:
        out.header.stamp = msg.header.stamp
        out.velocity = [msg.position[0]]
        pub.publish(out)

    if gid:
        from jlo_controller.cdr import joint_state_arrays
        from jlo_msgs_py.endpoint import GidSubscription

        from jlo_msgs_py import convert

        def on_raw(raw: bytes, _gid: bytes) -> None:  # read from the bytes, as the plant does
            stamp, pos, _v, _e = joint_state_arrays(raw)
            out.header.stamp = convert.time_from_ns(stamp)
            out.velocity = [pos[0]]
            pub.publish(out)

        GidSubscription(node, JointState, "/bench/ping" + suffix, q, on_raw)
    else:
        node.create_subscription(JointState, "/bench/ping", on_ping, q)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except BaseException:  # SIGINT / shutdown ends the helper
        pass
    return 0


def ping_pong(node, ex, n: int, suffix: str = "") -> float:
    """Round trips per second over ``n`` round trips (after a warm-up of 200)."""
    from sensor_msgs.msg import JointState

    q = qos()
    pub = node.create_publisher(JointState, "/bench/ping" + suffix, q)
    msg = JointState()
    msg.name = ["motor", "ankle"]
    msg.velocity = [0.0, 0.0]
    msg.effort = [0.0, 0.0]
    state = {"count": 0, "t0": 0.0}
    warm = 200

    def on_pong(_m) -> None:
        state["count"] += 1
        if state["count"] == warm:
            state["t0"] = time.perf_counter()
        if state["count"] >= warm + n:
            return  # done: let the exchange die out
        msg.position = [float(state["count"]), 0.0]
        pub.publish(msg)

    sub = node.create_subscription(JointState, "/bench/pong" + suffix, on_pong, q)
    deadline = time.monotonic() + 30.0
    while (pub.get_subscription_count() == 0 or node.count_publishers("/bench/pong" + suffix) == 0) and \
            time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    # Kick off; resend the first ping until the echo's reader is matched both ways.
    while state["count"] == 0 and time.monotonic() < deadline:
        msg.position = [0.0, 0.0]
        pub.publish(msg)
        t_kick = time.monotonic()
        while state["count"] == 0 and time.monotonic() - t_kick < 0.2:
            ex.spin_once(timeout_sec=0.05)
    while state["count"] < warm + n:
        ex.spin_once(timeout_sec=1.0)
    rate = n / (time.perf_counter() - state["t0"])
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)
    return rate


def lockstep(node, ex, n: int, *extra: str) -> float:
    """Control cycles per wall second over n cycles after a 500-cycle warm-up (1 kHz: = RTF)."""
    warm = 500
    proc = start_plant(f"node.max_cycles:={warm + n + 10}", "node.lockstep_resend_timeout_s:=0.02", *extra)
    ctrl = PdController(node)
    ctrl.mark_at = warm
    try:
        deadline = time.monotonic() + 120.0
        while ctrl.cycles < warm + n and time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.5)
        if ctrl.cycles < warm + n:
            err = proc.stderr.read() if proc.poll() is not None else ""
            raise RuntimeError(f"lock-step stalled at {ctrl.cycles} cycles: {err}")
        return n / (time.perf_counter() - ctrl.t_mark)
    finally:
        stop(proc)
        ctrl.close()



def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000, help="cycles per lock-step / ping-pong round")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--realtime-s", type=float, default=6.0, help="wall seconds of each realtime window")
    ap.add_argument("--realtime-windows", type=int, default=1,
                    help="realtime windows per checkout (with --baseline they alternate A B B A ...)")
    ap.add_argument("--realtime-only", action="store_true",
                    help="skip the ping-pong and lock-step rounds (e.g. a 60 s realtime run)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another checkout with its own .venv (e.g. a git worktree of an older commit): its plant "
                         "(and with --controller stack its controller) in realtime windows interleaved with this "
                         "checkout's, side by side in one run")
    ap.add_argument("--controller", choices=("bench", "stack"), default="bench",
                    help="the realtime run's controller: bench = a PD* law in this process (its set-up by the "
                         "stack's jlo_controller.scheduling; the round trip's legs traced), stack = `ros2 run "
                         "jlo_controller pd_star --with-reference` of the checkout (its own scheduling, as the plant)")
    ap.add_argument("--watch-live", action="store_true",
                    help="realtime windows alternate without and with a live view beside the loop: "
                         "`ros2 run jlo_msgs_py foxglove_bridge` as it starts and one official Foxglove client "
                         "subscribed to every per-cycle topic (bench/live_view.py)")
    ap.add_argument("--live-port", type=int, default=18766, help="the live view's WebSocket port")
    ap.add_argument("--hogs", type=int, default=0, help="busy-loop processes beside the realtime run")
    ap.add_argument("--diagnostics-period", type=float, default=realtime_round.DIAG_PERIOD_S,
                    help="the plant's node.diagnostics_period_s in the realtime run (the timeline's resolution)")
    ap.add_argument("--controller-priority", type=int, default=50,
                    help="SCHED_FIFO priority of this (the controller's) process in the realtime run; 0 = none")
    ap.add_argument("--controller-messages", choices=("raw", "typed"), default="raw",
                    help="the realtime run's controller: raw = serialized bytes as the stack's controller nodes "
                         "(jlo_controller.cdr), typed = rclpy message objects")
    ap.add_argument("--role", default="main", help=argparse.SUPPRESS)
    args = ap.parse_args()
    realtime_round.DIAG_PERIOD_S = args.diagnostics_period
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if args.role in ("echo", "echo-gid"):
        return echo_main(gid=args.role == "echo-gid")
    if args.baseline is not None and not (args.baseline / ".venv" / "bin" / "ros2").exists():
        print(f"bench_ros: error: --baseline {args.baseline}: no .venv/bin/ros2 there (run scripts/setup.sh in it)",
              file=sys.stderr)
        return 2
    if args.watch_live and args.baseline is not None:
        print("bench_ros: error: --watch-live and --baseline: one comparison per run", file=sys.stderr)
        return 2

    with domain() as dom, tempfile.TemporaryDirectory(prefix="bench_ros_") as work:
        os.environ["PATH"] = f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"
        import rclpy
        from rclpy.experimental import EventsExecutor

        rclpy.init()
        node = rclpy.create_node("bench_ros")
        ex = EventsExecutor()
        ex.add_node(node)
        print(f"bench_ros: domain {dom}, {os.cpu_count()} CPUs, load average "
              f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
        ratios, rtfs = [], []
        if not args.realtime_only:
            echo = start([sys.executable, __file__, "--role", "echo"], cwd=REPO)
            echo_gid = start([sys.executable, __file__, "--role", "echo-gid"], cwd=REPO)
            print(f"{'round':>5} {'ping-pong rt/s':>15} {'with GID sub':>13} {'lock-step cyc/s':>16} {'RTF':>6} "
                  f"{'lockstep/pingpong':>18} {'keep-last cyc/s':>16}", flush=True)
            try:
                for r in range(args.rounds):
                    pp = ping_pong(node, ex, args.cycles)
                    ppg = ping_pong(node, ex, args.cycles, "_gid")
                    ls = lockstep(node, ex, args.cycles)
                    ls_kl = lockstep(node, ex, args.cycles, "node.lockstep_keep_all:=false")
                    rtfs.append(ls / 1000.0)
                    ratios.append(ls / pp)
                    print(f"{r + 1:>5} {pp:>15.0f} {ppg:>13.0f} {ls:>16.0f} {ls / 1000.0:>6.2f} {ls / pp:>17.0%} "
                          f"{ls_kl:>16.0f}", flush=True)
            finally:
                stop(echo)
                stop(echo_gid)
        if args.watch_live:
            sides = [("without", REPO), ("live view", REPO)]
        else:
            sides = [("this checkout", REPO)] + ([("baseline", args.baseline.resolve())] if args.baseline else [])
        rows: list[tuple[str, dict[str, float]]] = []
        for i in range(args.realtime_windows):
            order = sides if i % 2 == 0 else sides[::-1]  # A B B A: both see the same drift of the load
            for name, root in order:
                busy = hogs(args.hogs)
                view = LiveView(root, args.live_port) if name == "live view" else None
                load0 = os.getloadavg()
                try:
                    run = realtime(node, ex, args.realtime_s, args.controller_priority,
                                   args.controller_messages == "raw", root=root, controller=args.controller,
                                   work=Path(work),
                                   on_settled=(lambda spin, v=view: v.start(node, spin, args.realtime_s))
                                   if view is not None else None)
                    got = view.counts(lambda s: ex.spin_once(timeout_sec=s)) if view is not None else None
                finally:
                    for h in busy:
                        stop(h, timeout=1.0, sig=signal.SIGKILL)
                    if view is not None:
                        view.stop()
                run.loads = (load0[0], os.getloadavg()[0])
                run.label = f"{name} #{i + 1}" + (f" ({root})" if root != REPO else "")
                if got is not None:
                    run.label += (f" (client got {sum(got.values()):.0f} msgs/s on {len(got)} topics: "
                                  + ", ".join(f"{t} {n:.0f}" for t, n in got.items()) + ")")
                rows.append((f"{name} #{i + 1}", report(run, seconds=args.realtime_s, hogs=args.hogs,
                                                         messages=args.controller_messages)))
                sys.stdout.flush()
        print(f"side by side ({args.controller} controller, {args.hogs} CPU hog(s), {args.realtime_s:g} s windows):")
        print_side_by_side(rows)
        if rtfs:
            p99 = max(r["p99"] for _, r in rows)
            print(f"targets: lock-step >= 2x real time: {min(rtfs):.2f}x {'ok' if min(rtfs) >= 2 else 'MISSED'}; "
                  f">= 60 % of ping-pong: {min(ratios):.0%} {'ok' if min(ratios) >= 0.6 else 'MISSED'}; "
                  f"realtime p99 <= 200 us: {p99:.0f} us {'ok' if p99 <= 200 else 'MISSED'}")
        print("(2 cores shared with whatever else runs now: figures vary with the machine's load)")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

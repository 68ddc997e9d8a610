"""What the Foxglove bridge costs the lock-step loop, and what it forwards, side by side in one run.

    .venv/bin/python bench/bench_foxglove.py [--rounds 2] [--warmup-s 8] [--seconds 20] [--nice 10 [0 ...]]

Each round starts, through ``ros2 run`` in an isolated DDS domain, the lock-step plant and PD* with
the reference in its process (publishing the 250-cycle horizon, as for preview), and measures the
loop's speed (simulated cycles per wall second, from the /clock stamps a best-effort subscriber of
this script sees) over ``--seconds`` after ``--warmup-s``. Rounds alternate: without the bridge,
then with the bridge and one official client (tests/foxglove_client, @foxglove/ws-protocol)
subscribed to every per-cycle topic of the contract. Printed per round: the loop's rate, the
client's messages per second per topic, the bridge's counters from its diagnostics (taken from
ROS, handed to the server, dropped from its send queue) and the machine's load (``uptime``).
Target: the loop with the bridge watched >= 90 % of the loop without it. ``--nice 0 10`` adds a
round with the bridge at each of those niceness values (its ``nice`` parameter), side by side.

The machine may be shared: compare the numbers of one run with each other, not with another run's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from children import domain, start, stop

REPO = Path(__file__).resolve().parents[1]
CLIENT = REPO / "tests" / "foxglove_client"
PER_CYCLE = ["/jlo/state", "/jlo/command", "/jlo/reference", "/jlo/reference/horizon", "/jlo/gait/phase",
             "/jlo/plant/internals", "/clock"]


def _load() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip().split("load average:")[-1]


def _tree_cpu(root: int) -> float:
    """CPU seconds (user + system) of ``root`` and all its descendants (``ros2 run`` starts the
    node as its child), from /proc."""
    tck = os.sysconf("SC_CLK_TCK")
    stats: dict[int, tuple[int, float]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tck)
    total, todo = 0.0, [root]
    while todo:
        pid = todo.pop()
        total += stats.get(pid, (0, 0.0))[1]
        todo += [c for c, (pp, _) in stats.items() if pp == pid]
    return total


def _start(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    """A child that ends with this bench, also on SIGINT/SIGTERM/SIGKILL (bench/children.py)."""
    return start(args, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def one_round(with_bridge: bool, warmup_s: float, seconds: float, port: int, workdir: Path, nice: int = 10) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["PATH"] = f"{REPO / '.venv' / 'bin'}{os.pathsep}{env['PATH']}"
    ref = workdir / "reference.yaml"
    ref.write_text("/**/reference:\n  ros__parameters:\n    node:\n      horizon_cycles: 250\n")
    procs = [_start(["ros2", "run", "jlo_sim", "plant"], env, workdir / "plant.log"),
             _start(["ros2", "run", "jlo_controller", "pd_star", f"--with-reference={ref}"], env, workdir / "ctrl.log")]
    client = None
    if with_bridge:
        procs.append(_start(["ros2", "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args", "-p", f"port:={port}",
                             "-p", "use_sim_time:=true", "-p", f"nice:={nice}"], env, workdir / "bridge.log"))
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_foxglove", context=ctx)
    clock = {"first": None, "last": None}
    diag: dict[str, str] = {}

    def on_clock(msg: Clock) -> None:
        clock["last"] = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.endswith("foxglove_bridge: websocket"):
                diag.update({kv.key: kv.value for kv in s.values})

    best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Clock, "/clock", on_clock, best_effort)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin_for(s: float) -> None:
        end = time.monotonic() + s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    try:
        end = time.monotonic() + 300
        while clock["last"] is None and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if clock["last"] is None:
            raise SystemExit(f"no /clock within 300 s: see {workdir}/plant.log, ctrl.log")
        if with_bridge:
            plan = {"steps": [{"op": "channels", "topics": PER_CYCLE}]
                    + [{"op": "subscribe", "topic": t} for t in PER_CYCLE]
                    + [{"op": "sleep", "seconds": warmup_s}, {"op": "count", "seconds": seconds}]}
            client = start(["node", str(CLIENT / "client.mjs"), f"ws://127.0.0.1:{port}", json.dumps(plan)],
                           stdout=subprocess.PIPE, text=True, cwd=CLIENT)
        spin_for(warmup_s)
        who = dict(zip(["plant", "controller", "bridge"], procs, strict=False))
        if client is not None:
            who["client"] = client
        cpu0 = {k: _tree_cpu(p.pid) for k, p in who.items()}
        c0, t0 = clock["last"], time.monotonic()
        load0 = _load()
        spin_for(seconds)
        c1, t1 = clock["last"], time.monotonic()
        cpu = {k: (_tree_cpu(p.pid) - cpu0[k]) / (t1 - t0) for k, p in who.items()}
        rate = (c1 - c0) / 1e6 / (t1 - t0)
        counts = {}
        if client is not None:
            out, _ = client.communicate(timeout=120)
            for line in out.splitlines():
                e = json.loads(line)
                if e.get("event") == "count":
                    counts = {k: v / e["seconds"] for k, v in e["messages"].items()}
            spin_for(1.5)  # one more diagnostics message
        return {"bridge": with_bridge, "nice": nice, "rate": rate, "client_per_s": counts, "diag": dict(diag),
                "load": load0, "cpu": cpu}
    finally:
        for p in reversed(procs):
            stop(p, timeout=20)
        if client is not None:
            stop(client, timeout=5)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2, help="pairs of rounds (without, with the bridge)")
    ap.add_argument("--warmup-s", type=float, default=8.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--port", type=int, default=18765)
    ap.add_argument("--nice", type=int, nargs="+", default=[10],
                    help="the bridge's nice parameter; several values: one round with the bridge per value")
    args = ap.parse_args()
    subprocess.run([str(REPO / "scripts" / "foxglove_client.sh")], check=True)
    import tempfile

    with domain() as dom, tempfile.TemporaryDirectory(prefix="bench_foxglove_") as tmp:
        print(f"domain {dom}", flush=True)
        rows = []
        for i in range(args.rounds):
            for with_bridge, nice in [(False, 0)] + [(True, n) for n in args.nice]:
                r = one_round(with_bridge, args.warmup_s, args.seconds, args.port, Path(tmp), nice)
                rows.append(r)
                total = sum(r["client_per_s"].values())
                what = f"bridge (nice {nice}) + client" if with_bridge else "no bridge"
                print(f"round {i + 1} {what:26s}: "
                      f"loop {r['rate']:7.0f} cycles/s ({r['rate'] / 1000:.2f}x real time), load {r['load']}"
                      + (f"; client got {total:.0f} msgs/s ("
                         + ", ".join(f"{k} {v:.0f}" for k, v in sorted(r['client_per_s'].items())) + "); bridge "
                         + ", ".join(f"{k} {r['diag'].get(k, '?')}" for k in ("received", "forwarded",
                                                                                "dropped_send_queue"))
                         if with_bridge else ""), flush=True)
                print("    CPU (cores): " + ", ".join(f"{k} {v:.2f}" for k, v in r["cpu"].items())
                      + f"; loop {(r['cpu']['plant'] + r['cpu']['controller']) / r['rate'] * 1e6:.0f} us/cycle"
                      + (f"; bridge {r['cpu']['bridge'] / max(1.0, total) * 1e6:.0f} us/msg, client "
                         f"{r['cpu']['client'] / max(1.0, total) * 1e6:.0f} us/msg" if with_bridge else ""), flush=True)
        without = sorted(r["rate"] for r in rows if not r["bridge"])
        med = lambda v: v[len(v) // 2]  # noqa: E731
        for nice in args.nice:
            with_ = sorted(r["rate"] for r in rows if r["bridge"] and r["nice"] == nice)
            print(f"median loop with the bridge (nice {nice}) watched / without: {med(with_):.0f} / {med(without):.0f} "
                  f"cycles/s = {med(with_) / med(without) * 100:.0f} % (target >= 90 %); load now {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

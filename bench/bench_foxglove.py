"""What the Foxglove bridge costs the lock-step loop, and what it forwards, side by side in one run.

    .venv/bin/python bench/bench_foxglove.py [--rounds 6] [--window-s 6] [--settle-s 2] [--nice 10]
        [--watch bridge [--watch reader+reliable ...]]

One lock-step loop runs for the whole bench, started through ``ros2 run`` in a DDS domain of its own:
the plant and PD* with the reference in its process (publishing the 250-cycle horizon, as for
preview). The bench measures it in windows of ``--window-s``, alternating a window *without* (nothing
but the loop and this bench) and a window *with* a watcher, A W A W ... A, for ``--rounds`` rounds
per watcher. A watcher is started after its A window, ready and settled (``--settle-s``) before its
W window begins, and stopped (its processes gone, settled) before the next A window. Each W window's
ratio is its loop rate over the mean of the two A windows beside it, so a machine that drifts (other
jobs) moves both alike. Printed per window: the loop's rate (simulated cycles per wall second, from
the plant's 1 Hz diagnostics: cycle counter and arrival time), each loop process's CPU per cycle
and how often its threads were put on a CPU per cycle (its threads' /proc schedstat), and the load;
per watcher window the client's messages per second, the bridge's counters (taken from ROS, handed
to the server, dropped from its send queue) and its CPU per forwarded message. At the end, per
watcher: the median ratio, its spread (min-max over the rounds) and the median CPU per cycle of
each loop process without and with it.

Watchers (``--watch``, repeatable; rounds of several watchers are interleaved):

* ``bridge``: ``foxglove_bridge`` as it starts (``nice`` from ``--nice``; its default
  ``max_rate_hz``, 1 000 messages a second of each topic: ``+param=max_rate_hz:=0`` forwards every
  message) with one official client (tests/foxglove_client, @foxglove/ws-protocol) subscribed to
  every per-cycle topic. The target: the loop >= 90 % of the loop without it.
* ``bridge-idle``: the bridge with nobody watching (it then has no subscription on the stack).
* ``reader``: ``bench/dds_reader.py`` on the same topics: the bridge's ROS side alone, to tell the
  writers' cost of one more reader from the bridge's own.
* ``hog``: a process that is busy ``cores`` (default 0.25) of every 10 ms and sleeps the rest, at
  the bridge's niceness: what that much CPU beside the loop costs it, whatever does the work.

Modifiers, appended with ``+``: ``reliable`` (reader), ``depth=N`` (reader: history depth;
bridge: ``subscription_depth``), ``notake`` (reader never takes), ``udp`` / ``shm`` (the
watcher's own Fast DDS transport, ``FASTDDS_BUILTIN_TRANSPORTS``; with this and ``profile`` the
watcher discovers the loop with the system's default discovery range, as rmw_fastrtps ignores
both under LOCALHOST), ``nice=N`` (bridge, hog),
``idle`` (the watcher's threads in the idle scheduling class, SCHED_IDLE, instead of a
niceness), ``shm-normal`` (bridge: its Fast DDS shared-memory listener threads back to the normal
class at niceness 0, the rest as it starts), ``profile=FILE`` (the watcher's Fast DDS XML profile,
``FASTRTPS_DEFAULT_PROFILES_FILE``, e.g. another shared-memory port capacity),
``param=name:=value`` (bridge: any of its parameters), ``src=DIR`` (bridge: its package
``jlo_msgs_py`` from the checkout DIR, e.g. ``git archive main jlo_msgs_py | tar -x -C DIR``, to
compare a change with the code before it in one run), ``cpu=N[,M]`` (bridge: every thread pinned
to those CPUs), ``quota=RUNTIME_US/PERIOD_US`` (bridge: its process in a cgroup of its own with
that CPU bandwidth, CFS ``cpu.max``; as root), ``cores=X`` (hog), ``client-idle`` (bridge: the
client's threads in the idle class; the bridge as it starts), ``client-nice=N`` (bridge: the client's
threads at niceness N): what the client's own CPU at the loop's priority costs, against a client
that runs elsewhere.

``--perf`` samples the plant's and the controller's CPU (perf's cpu-clock, as root;
:mod:`perf_split`) in every window and prints, per watcher, where the loop's CPU per cycle grew with
it: by shared object (Fast DDS, the kernel, Python, ...) and the functions that grew most, and
how many threads each loop process woke per cycle, by the woken thread's process and name (a
watcher's Fast DDS shared-memory listener ``dds.shm.N`` woken by each sample the loop writes), and
where each of the watcher's processes spends its own CPU (the bridge, the client).

``--threads`` prints, per window and process (the loop's and the watcher's), its threads grouped by
name (a number after the name's last ``.``, ``-`` or ``_`` as ``N``: ``dds.shm.N``) with the cores
each group used and its voluntary and involuntary context switches per second (/proc/PID/task/*/stat
and status; threads alive at both ends of the window), and per watcher the medians over its rounds.

``--sched`` also traces the scheduler (perf, as root; :mod:`sched_waits`) and prints per window
whom the loop's threads waited behind after they woke, per cycle: the watcher's threads, the
loop's own, other processes, or nobody (the wake-up's own latency). That share of the watcher
holds on a loaded machine too, where the rates scatter with the other jobs.

The machine may be shared: compare the numbers of one run with each other, not with another run's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import perf_split
import sched_waits
from children import domain, start, stop
from foxglove_client import ClientEvents, start_client
from foxglove_perf import perf_profile, print_perf
from foxglove_report import print_summary, report_window, show, show_threads, show_waits
from foxglove_watchers import Watcher
from machine import idle_conditions
from proc_tree import (
    cpu_quota,
    pin,
    remove_cgroup,
    renice,
    sched,
    sched_idle,
    shm_listeners_normal,
    thread_rates,
    threads,
    tree,
)

REPO = Path(__file__).resolve().parents[1]
PER_CYCLE = ["/jlo/state", "/jlo/command", "/jlo/reference", "/jlo/reference/horizon", "/jlo/gait/phase",
             "/jlo/plant/internals", "/clock"]


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


class Bench:
    def __init__(self, args: argparse.Namespace, workdir: Path) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray

        self.args, self.workdir = args, workdir
        self.env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.cgroups: list[Path] = []  # the watchers' +quota cgroups, removed when they stop
        self.env["PATH"] = f"{REPO / '.venv' / 'bin'}{os.pathsep}{self.env['PATH']}"
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("bench_foxglove", context=self.ctx)
        self.cycles: list[tuple[float, int]] = []  # (arrival, plant cycle) of the plant's diagnostics
        self.bridge_diag: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.loop: dict[str, subprocess.Popen] = {}
        self.windows = 0

    def _on_diag(self, msg) -> None:  # noqa: ANN001
        now = time.monotonic()
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            if s.name.endswith("foxglove_bridge: websocket"):
                self.bridge_diag = values
            elif s.hardware_id and "cycle" in values and "real_time_factor" in values:
                self.cycles.append((now, int(values["cycle"])))

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, pred, timeout_s: float, what: str) -> None:  # noqa: ANN001
        end = time.monotonic() + timeout_s
        while not pred():
            if time.monotonic() > end:
                raise SystemExit(f"bench_foxglove: {what} within {timeout_s:.0f} s (logs in {self.workdir})")
            self.ex.spin_once(timeout_sec=0.05)

    def _start(self, name: str, args: list[str], env: dict[str, str] | None = None, **kw) -> subprocess.Popen:  # noqa: ANN003
        log = (self.workdir / f"{name}.log").open("a")
        return start(args, env=env or self.env, stdout=kw.pop("stdout", log), stderr=log, stdin=subprocess.DEVNULL,
                     **kw)

    def start_loop(self) -> None:
        ref = self.workdir / "reference.yaml"
        ref.write_text("/**/reference:\n  ros__parameters:\n    node:\n      horizon_cycles: 250\n")
        self.loop["plant"] = self._start("plant", ["ros2", "run", "jlo_sim", "plant"])
        self.loop["controller"] = self._start("ctrl", ["ros2", "run", "jlo_controller", "pd_star",
                                                       f"--with-reference={ref}"])
        self.spin_until(lambda: len(self.cycles) >= 2 and self.cycles[-1][1] > self.cycles[0][1], 300,
                        "no running loop (the plant's diagnostics)")

    def window(self, watchers: dict[str, subprocess.Popen]) -> dict:
        """Measure the loop for ``--window-s``: rate, CPU and runs per cycle of each process."""
        who = {**self.loop, **watchers}
        tracer = None
        if self.args.sched:
            groups = {k: sched_waits.threads(tree(p.pid)) for k, p in who.items()}
            data = self.workdir / "sched.data"
            tracer = sched_waits.record(data, self.args.window_s)
        samplers = {}
        if self.args.perf:
            self.windows += 1
            for k, p in who.items():  # the loop's CPU and wake-ups; the watcher's CPU
                pids, f = tree(p.pid), self.workdir / f"perf-{self.windows}-{k}"
                samplers[k] = (f, perf_split.record(Path(f"{f}.cpu"), pids, self.args.window_s),
                               perf_split.record_wakeups(Path(f"{f}.wake"), pids, self.args.window_s)
                               if k in self.loop else None)
            thread_groups = {k: sched_waits.threads(tree(p.pid)) for k, p in who.items()}
        th0 = {k: threads(p.pid) for k, p in who.items()} if self.args.threads else {}
        s0 = {k: sched(p.pid) for k, p in who.items()}
        t0, load0, diag0 = time.monotonic(), load(), dict(self.bridge_diag)
        self.spin(self.args.window_s)
        t1 = time.monotonic()
        s1 = {k: sched(p.pid) for k, p in who.items()}
        th1 = {k: threads(p.pid) for k, p in who.items()} if self.args.threads else {}
        self.spin(1.1)  # the diagnostics that closes the window (and the bridge's counters)
        inside = [(t, c) for t, c in self.cycles if t0 <= t <= t1 + 1.1]
        if len(inside) < 2:
            raise SystemExit("bench_foxglove: fewer than 2 plant diagnostics in a window: make --window-s longer")
        rate = (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])
        cpu = {k: (s1[k][0] - s0[k][0]) / (t1 - t0) for k in who}
        runs = {k: (s1[k][1] - s0[k][1]) / (t1 - t0) for k in who}
        diag1 = dict(self.bridge_diag)
        counters = {k: int(diag1.get(k, 0)) - int(diag0.get(k, 0))
                    for k in ("received", "forwarded", "dropped_send_queue", "lost_before_take", "rate_limited")
                    if k in diag1}
        r = {"rate": rate, "cpu": cpu, "runs": runs, "load": load0, "load_end": load(), "seconds": t1 - t0,
             "bridge": counters}
        if th0:
            r["threads"] = {k: thread_rates(th0[k], th1[k], t1 - t0) for k in who}
        if samplers:  # split later (perf report takes CPU): the files stay until the summary
            r["perf_files"] = {k: str(f) for k, (f, cpu, wake) in samplers.items()
                               if cpu.wait() + (wake.wait() if wake else 0) == 0}
            r["perf_threads"] = {k: sorted(v) for k, v in thread_groups.items()}
        if tracer is not None:
            tracer.wait()
            loop_threads = groups["plant"] | groups["controller"]
            waits = sched_waits.charge(data, loop_threads, {("loop" if k in self.loop else k): v
                                                            for k, v in groups.items()})
            r["waits"] = {g: w / (rate * (t1 - t0)) * 1e6 for g, (w, _n) in waits.items()}  # us per cycle
        return r

    def start_watcher(self, w: Watcher) -> tuple[dict[str, subprocess.Popen], ClientEvents | None]:
        a = self.args
        env = dict(self.env)
        if w.transport or w.profile:
            # rmw_fastrtps replaces a participant's transports by its own shared memory + UDPv4 under
            # LOCALHOST discovery (ignoring FASTDDS_BUILTIN_TRANSPORTS and the XML's): the watcher
            # discovers the loop through the system default instead (the loop's LOCALHOST participants
            # announce themselves to 127.0.0.1, where it listens; the bench's domain is its own).
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        if w.transport:
            env["FASTDDS_BUILTIN_TRANSPORTS"] = w.transport
        if w.profile:
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(Path(w.profile).resolve())
        if w.src:  # the bridge's package from another checkout (this venv's everything else)
            env["PYTHONPATH"] = os.pathsep.join(x for x in (str(Path(w.src).resolve() / "jlo_msgs_py"),
                                                             env.get("PYTHONPATH")) if x)
        if w.kind == "hog":  # busy `cores` of every 10 ms, at the bridge's niceness
            nice = a.nice if w.nice is None else w.nice
            busy, idle = w.cores * 0.01, (1 - w.cores) * 0.01
            policy = "os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))" if w.idle else f"os.nice({nice})"
            code = (f"import os, time\n{policy}\nwhile True:\n    t = time.perf_counter()\n"
                    f"    while time.perf_counter() - t < {busy}: pass\n    time.sleep({idle})")
            proc = self._start("hog", [sys.executable, "-c", code])
            self.spin(a.settle_s)
            return {"hog": proc}, None
        if w.kind == "reader":
            cmd = [sys.executable, str(REPO / "bench" / "dds_reader.py"), *PER_CYCLE]
            cmd += ["--reliable"] * w.reliable + ["--no-take"] * w.notake + ["--depth", str(w.depth or 100)]
            proc = self._start("reader", cmd, env, stdout=subprocess.PIPE, text=True)
            ClientEvents(proc, "bench_foxglove").get("ready", self.spin, 120)
            if w.idle:
                sched_idle(proc.pid)
            self.spin(a.settle_s)
            return {"reader": proc}, None
        nice = a.nice if w.nice is None else w.nice
        # --toggle: wall time, so that the bridge with nobody subscribed has no subscription at all (with
        # sim time it keeps one on /clock for the time capability) and the A windows are the loop alone
        params = [f"port:={a.port}", f"use_sim_time:={'false' if a.toggle else 'true'}", f"nice:={nice}", *w.params]
        if w.depth:
            params.append(f"subscription_depth:={w.depth}")
        self.bridge_diag = {}
        bridge = self._start("bridge", ["ros2", "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args",
                                        *[x for p in params for x in ("-p", p)]], env)
        self.spin_until(lambda: bool(self.bridge_diag), 120, "no diagnostics from the bridge")
        if w.idle:
            sched_idle(bridge.pid)
        if w.shm_normal:
            shm_listeners_normal(bridge.pid)
        if w.cpus is not None:
            pin(bridge.pid, w.cpus)
        if w.quota is not None:
            self.cgroups.append(cpu_quota(bridge.pid, *w.quota))
        if w.kind == "bridge-idle":
            self.spin(a.settle_s)
            return {"bridge": bridge}, None
        topics = w.topics or PER_CYCLE
        if a.toggle:  # connected, nobody subscribed: the bench subscribes it for each W window (toggle_on)
            plan = {"steps": [{"op": "channels", "topics": topics}, {"op": "stdin"}]}
            client = start_client(f"ws://127.0.0.1:{a.port}", plan, stdin=subprocess.PIPE)
            lines = ClientEvents(client, "bench_foxglove")
            lines.get("channels", self.spin, 180)
        else:
            plan = {"steps": [{"op": "channels", "topics": topics}]
                    + [{"op": "subscribe", "topic": t} for t in topics]
                    + [{"op": "wait_more", "n": 200, "timeout_s": 120},
                       {"op": "sleep", "seconds": a.settle_s},
                       {"op": "count", "seconds": a.window_s}]}
            client = start_client(f"ws://127.0.0.1:{a.port}", plan)
            lines = ClientEvents(client, "bench_foxglove")
            lines.get("alive", self.spin, 180)
        if w.client_idle:
            sched_idle(client.pid)
        if w.client_nice is not None:
            renice(client.pid, w.client_nice)
        self.spin(a.settle_s)
        return {"bridge": bridge, "client": client}, lines

    def toggle(self, client: subprocess.Popen, lines: ClientEvents, w: Watcher, on: bool) -> None:
        """``--toggle``: the connected client subscribes to (``on``: then waits until every topic sent
        200 more) or unsubscribes from the watcher's topics, then the loop settles."""
        topics = w.topics or PER_CYCLE
        steps = ([{"op": "subscribe", "topic": t} for t in topics] + [{"op": "wait_more", "n": 200, "timeout_s": 120}]
                 if on else [{"op": "unsubscribe", "topic": t} for t in topics])
        assert client.stdin is not None
        for step in steps:
            client.stdin.write(json.dumps(step) + "\n")
        client.stdin.flush()
        for _ in steps:
            lines.get("ran", self.spin, 180)
        self.spin(self.args.settle_s)

    def stop_watcher(self, procs: dict[str, subprocess.Popen]) -> None:
        for p in reversed(list(procs.values())):
            stop(p, timeout=20)
        while self.cgroups:
            remove_cgroup(self.cgroups.pop())
        self.spin(self.args.settle_s)

    def close(self) -> None:
        for p in reversed(list(self.loop.values())):
            stop(p, timeout=20)
        self.ex.shutdown()
        self.node.destroy_node()
        import rclpy

        rclpy.shutdown(context=self.ctx)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=6, help="W windows per watcher (each between two A windows)")
    ap.add_argument("--window-s", type=float, default=6.0, help="length of each measured window [s]")
    ap.add_argument("--settle-s", type=float, default=2.0,
                    help="after a watcher started (ready) or stopped (gone), before the next window [s]")
    ap.add_argument("--warmup-s", type=float, default=5.0, help="the loop runs this long before the first window")
    ap.add_argument("--port", type=int, default=18765)
    ap.add_argument("--nice", type=int, default=10, help="the bridge's nice parameter")
    ap.add_argument("--watch", action="append", metavar="WATCHER", help="bridge (default), bridge-idle, reader; "
                    "modifiers +reliable +depth=N +notake +udp +shm +nice=N +param=name:=value (module docstring)")
    ap.add_argument("--perf", action="store_true",
                    help="sample the plant's and the controller's CPU (perf cpu-clock, root) in every window and "
                         "print where the loop's CPU per cycle grew with each watcher: by shared object and "
                         "the functions that grew most")
    ap.add_argument("--keep", type=Path, metavar="DIR",
                    help="keep the children's logs and the perf recordings in DIR (made if missing) instead of a "
                         "temporary directory")
    ap.add_argument("--threads", action="store_true",
                    help="per window and process (loop and watcher), its threads grouped by name (a number after "
                         "the last . - _ as N): cores, voluntary + involuntary context switches per second "
                         "(/proc/PID/task/*/stat and status; threads alive at both ends of the window)")
    ap.add_argument("--json", type=Path, help="also write every window's figures here")
    ap.add_argument("--toggle", action="store_true",
                    help="bridge watchers: start each once and alternate windows with its client subscribed (W) "
                         "and unsubscribed (A: the bridge running, nobody watching, no subscription on the stack), "
                         "--rounds W windows per watcher, watcher after watcher: no start-up between the windows, "
                         "so more pairs per minute and less drift between a W and its neighbours")
    ap.add_argument("--sched", action="store_true",
                    help="trace the scheduler (perf, root) and print whom the loop's threads waited behind after "
                         "each wake-up, per cycle: the watcher, the loop's own threads, other processes, none (idle)")
    args = ap.parse_args()
    watchers = [Watcher.parse(s) for s in (args.watch or ["bridge"])]
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
    if any(w.kind == "bridge" for w in watchers):
        subprocess.run([str(REPO / "scripts" / "foxglove_client.sh")], check=True)
    loop_names = ["plant", "controller"]
    with domain() as dom, tempfile.TemporaryDirectory(prefix="bench_foxglove_") as tmp:
        tmp = str(args.keep) if args.keep else tmp
        print(f"domain {dom}; windows of {args.window_s:g} s, {args.rounds} round(s) of "
              f"{', '.join(w.spec for w in watchers)}; load {load()}; {idle_conditions()}", flush=True)
        bench = Bench(args, Path(tmp))
        rows: list[tuple[str, dict]] = []
        try:
            bench.start_loop()
            bench.spin(args.warmup_s)
            rows.append(("without", bench.window({})))
            print(show("without", rows[-1][1], loop_names) + show_waits(rows[-1][1])
                  + show_threads(rows[-1][1], loop_names), flush=True)
            for w in watchers if args.toggle else []:
                procs, lines = bench.start_watcher(w)
                assert lines is not None
                client = procs["client"]
                rows.append(("without", bench.window(procs)))
                print(show("without (nobody subscribed)", rows[-1][1], loop_names)
                      + show_threads(rows[-1][1], loop_names), flush=True)
                for i in range(args.rounds):
                    bench.toggle(client, lines, w, True)
                    assert client.stdin is not None
                    client.stdin.write(json.dumps({"op": "count", "seconds": args.window_s}) + "\n")
                    client.stdin.flush()
                    r = bench.window(procs)
                    r["client"] = lines.get("count", bench.spin, 60)
                    report_window(rows, w, i, r, loop_names)
                    bench.toggle(client, lines, w, False)
                    rows.append(("without", bench.window(procs)))
                    print(show("without (nobody subscribed)", rows[-1][1], loop_names)
                          + show_threads(rows[-1][1], loop_names), flush=True)
                bench.stop_watcher(procs)
            for i in range(0 if args.toggle else args.rounds):
                for w in watchers:
                    procs, lines = bench.start_watcher(w)
                    r = bench.window(procs)
                    if lines is not None:
                        r["client"] = lines.get("count", bench.spin, 60)
                    bench.stop_watcher(procs)
                    report_window(rows, w, i, r, loop_names)
                    rows.append(("without", bench.window({})))
                    print(show("without", rows[-1][1], loop_names) + show_waits(rows[-1][1])
                          + show_threads(rows[-1][1], loop_names), flush=True)
            if args.perf:
                for _k, r in rows:
                    groups = {k: set(v) for k, v in r.pop("perf_threads", {}).items()}
                    r["perf"] = {k: perf_profile(Path(f), r, groups) for k, f in r.pop("perf_files", {}).items()}
        finally:
            bench.close()
    print_summary(rows, watchers, loop_names)
    if args.perf:
        print_perf(rows, watchers, loop_names)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ADS bridge against the PLC emulator, next to the realtime simulated plant, in one run.

1. ADS round trips per second against ``plc_emulator`` (a separate process, loopback TCP, pyads's
   client): single requests (one sum-read) and the bridge's pair per cycle (sum-write + sum-read);
2. for each controller (PD*, FL+FF) on the 10 Nm pulses (Sec. 5.2), two loops of ``--seconds``
   at 1 kHz, one after the other:

   * ``sim``: ``ros2 run jlo_sim plant`` in realtime mode + the controller (``--with-reference``);
   * ``ads``: ``plc_emulator`` + ``ros2 run jlo_hw ads_bridge`` + the same controller, the drive
     enabled by the service;

   and for each: missed cycles per 10 000 (the drive's ``commands.missed_cycles`` over the window,
   from ``diagnostics``), the cycle jitter p99, the bridge's per-cycle cost p50/p99/max (its two
   ADS transactions and the publish, from its diagnostics), and the RMSE of tau_s against the
   reference over the window (from jlo/state and jlo/reference as this process receives them).

The machine is shared: the load average is printed before and after; numbers are this run's.

    .venv/bin/python bench/bench_ads.py [--seconds 60] [--round-trips 2000] [--controllers pd_star,feedback_linearizing]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
WARMUP_S = 3.0  # cycles before the window (drive enabled, the loop settled)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(args: list[str], log: Path) -> subprocess.Popen:
    env = dict(os.environ, PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONUNBUFFERED="1")
    return subprocess.Popen(args, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=REPO)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_emulator(log: Path, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if "state RUN" in log.read_text():
            return
        time.sleep(0.2)
    raise RuntimeError(f"the emulator did not start: {log.read_text()}")


def round_trips(port: int, n: int) -> tuple[float, float]:
    from jlo_hw.ads_link import AdsLink
    from jlo_hw.symbol_map import load_symbol_map

    link = AdsLink("127.0.0.1.1.1", "127.0.0.1", port, 851, load_symbol_map(), timeout_s=1.0)
    link.open()
    try:
        t0 = time.perf_counter()
        for _ in range(n):
            link.read_state()
        single = n / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        for i in range(n):
            link.write_command(0.0, i, False, False)
            link.read_state()
        pairs = n / (time.perf_counter() - t0)
    finally:
        link.close()
    return single, pairs


class Recorder:
    """jlo/state, jlo/reference and diagnostics as this process receives them."""

    def __init__(self, ctx) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from jlo_device.qos import qos_profile
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool

        from jlo_msgs_py import convert, topics

        self._c = convert
        self.node = Node("bench_ads", context=ctx)
        self.tau: dict[int, float] = {}
        self.ref: dict[int, float] = {}
        self.diag: list[dict[str, str]] = []
        q = qos_profile(topics.CYCLE_QOS)
        self.node.create_subscription(JointState, topics.STATE, self._on_state, q)
        self.node.create_subscription(JointState, topics.REFERENCE, self._on_ref, q)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, q)
        self.enable = self.node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)

    def _on_state(self, msg) -> None:
        st = self._c.state_from_msg(msg)
        self.tau[st.stamp_ns // 1_000_000] = st.tau_s_nm

    def _on_ref(self, msg) -> None:
        stamp, r = self._c.reference_from_msg(msg)
        self.ref[stamp // 1_000_000] = float(r[0])

    def _on_diag(self, msg) -> None:
        for s in msg.status:
            if not s.name.endswith("/drive"):
                self.diag.append({kv.key: kv.value for kv in s.values})

    @property
    def cycle(self) -> int:
        return max(self.tau) if self.tau else -1


def spin_until(ex, cond, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        ex.spin_once(timeout_sec=0.01)
    return True


def loop(kind: str, controller: str, seconds: float, tmp: Path) -> dict[str, float]:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_srvs.srv import SetBool

    procs: list[subprocess.Popen] = []
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    rec = Recorder(ctx)
    ex = EventsExecutor(context=ctx)
    ex.add_node(rec.node)
    try:
        if kind == "ads":
            port = free_port()
            elog = tmp / f"emulator_{controller}.log"
            procs.append(start(["ros2", "run", "jlo_hw", "plc_emulator", "--port", str(port)], elog))
            wait_emulator(elog)
            procs.append(start(["ros2", "run", "jlo_hw", "ads_bridge", "--ros-args", "-p", f"ads.tcp_port:={port}",
                                "-p", "ads.request_timeout_s:=0.5"], tmp / f"bridge_{controller}.log"))
        else:
            procs.append(start(["ros2", "run", "jlo_sim", "plant", "--ros-args", "-p", "node.mode:=realtime"],
                               tmp / f"plant_{controller}.log"))
        procs.append(start(["ros2", "run", "jlo_controller", controller, "--with-reference"],
                           tmp / f"{kind}_{controller}.log"))
        if not spin_until(ex, lambda: rec.cycle > 0 and len(rec.ref) > 0, 300.0):
            logs = "".join(f"--- {f.name}\n{f.read_text()}" for f in sorted(tmp.glob("*.log")))
            raise RuntimeError(f"{kind}/{controller}: no loop (states {len(rec.tau)}, references "
                               f"{len(rec.ref)})\n{logs}")
        if kind == "ads":
            if not spin_until(ex, rec.enable.service_is_ready, 60.0):
                raise RuntimeError("no enable service")
            fut = rec.enable.call_async(SetBool.Request(data=True))
            spin_until(ex, fut.done, 60.0)
        k_start = rec.cycle + int(WARMUP_S * 1000)
        spin_until(ex, lambda: rec.cycle >= k_start, 120.0)
        d0 = len(rec.diag)
        spin_until(ex, lambda: len(rec.diag) > d0, 10.0)
        first = rec.diag[-1]
        k_end = k_start + int(seconds * 1000)
        spin_until(ex, lambda: rec.cycle >= k_end, seconds * 20 + 60)
        d1 = len(rec.diag)
        spin_until(ex, lambda: len(rec.diag) > d1, 10.0)
        last = rec.diag[-1]
    finally:
        for p in reversed(procs):
            stop(p)
        ex.shutdown()
        rec.node.destroy_node()
        rclpy.shutdown(context=ctx)
    cycles = int(last["cycle"]) - int(first["cycle"])
    missed = int(last["commands.missed_cycles"]) - int(first["commands.missed_cycles"])
    # The reference the controller tracks is a function of the stamp (time-triggered 10 Nm pulses,
    # the controller's --with-reference default): evaluated here for every state of the window.
    from jlo_controller.core import make_reference

    ks = [k for k in range(k_start, k_end) if k in rec.tau]
    want = make_reference("trapezoid_pulses").sample_times(np.array(ks, dtype=float) * 1e-3)[:, 0]
    err = np.array([rec.tau[k] for k in ks]) - want
    out = {"cycles": cycles, "missed_per_10k": 1e4 * missed / max(cycles, 1),
           "jitter_p99_us": float(last.get("jitter_p99_us", "nan")),
           "rmse_nm": float(np.sqrt(np.mean(err ** 2))) if len(err) else float("nan"), "samples": len(ks),
           "window": (k_start, k_end, min(rec.ref, default=-1), max(rec.ref, default=-1), min(rec.tau, default=-1),
                      max(rec.tau, default=-1)),
           "overruns": int(last.get("overruns", 0))}
    for key in ("cycle_cost_p50_us", "cycle_cost_p99_us", "cycle_cost_max_us"):
        out[key] = float(last.get(key, "nan"))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="window of each loop [s] at 1 kHz")
    ap.add_argument("--round-trips", type=int, default=2000)
    ap.add_argument("--controllers", default="pd_star,feedback_linearizing")
    args = ap.parse_args()
    import tempfile

    import domain_coordinator

    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as td:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        tmp = Path(td)
        print(f"load before: {os.getloadavg()}", flush=True)
        port = free_port()
        elog = tmp / "emulator_rt.log"
        emu = start(["ros2", "run", "jlo_hw", "plc_emulator", "--port", str(port)], elog)
        try:
            wait_emulator(elog)
            single, pairs = round_trips(port, args.round_trips)
        finally:
            stop(emu)
        print(f"ADS round trips vs plc_emulator: {single:.0f} sum-reads/s, {pairs:.0f} sum-write+sum-read pairs/s "
              f"(the bridge's cycle; 1 kHz needs 1000)", flush=True)
        rows = []
        for ctrl in args.controllers.split(","):
            for kind in ("sim", "ads"):
                r = loop(kind, ctrl, args.seconds, tmp)
                rows.append((ctrl, kind, r))
                print(f"{ctrl:22s} {kind:4s} cycles {r['cycles']:6d}  missed/10k {r['missed_per_10k']:7.1f}  "
                      f"overruns {r['overruns']:5d}  jitter p99 {r['jitter_p99_us']:8.1f} us  RMSE "
                      f"{r['rmse_nm']:.3f} Nm ({r['samples']} samples)"
                      + ("" if r["samples"] else f" window/ref/state cycles {r['window']}")
                      + (f"  bridge cycle cost p50/p99/max {r['cycle_cost_p50_us']:.0f}/{r['cycle_cost_p99_us']:.0f}/"
                         f"{r['cycle_cost_max_us']:.0f} us" if kind == "ads" else ""), flush=True)
        print(f"load after: {os.getloadavg()}")
        for ctrl in args.controllers.split(","):
            sim = next(r for c, k, r in rows if c == ctrl and k == "sim")
            ads = next(r for c, k, r in rows if c == ctrl and k == "ads")
            print(f"{ctrl}: RMSE ads/sim = {ads['rmse_nm'] / sim['rmse_nm']:.3f} (target within 5 %: 0.95-1.05); "
                  f"missed/10k ads {ads['missed_per_10k']:.1f} vs sim {sim['missed_per_10k']:.1f} (target: no worse)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

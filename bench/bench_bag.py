"""Bag benchmark: recorder throughput with zero loss, and player timing error, in one run.

    .venv/bin/python bench/bench_bag.py [--duration 60] [--multipliers 2 5 10] [--burst-seconds 10]
                                        [--play-seconds 10] [--keep DIR]

1. Recorder at the stack's full rate. A publisher process sends what the running stack sends:
   /jlo/state, /jlo/command, /jlo/reference, /clock, /jlo/gait/phase and /jlo/plant/internals at
   1 kHz, /diagnostics, /jlo/drive/status and /jlo/gait/heel_strike at 1 Hz, for ``--duration``
   seconds. The recorder is the real CLI (``python -m jlo_msgs_py.bag record``) in its own
   process, stopped with SIGINT afterwards. Reported: messages published, received by the
   recorder, written to the bag, and a hole check of every topic in the bag (each per-cycle topic
   must hold cycles 0..N-1 exactly), so "zero loss" is end to end, not the recorder's word.
2. Beyond the stack's rate: the same topic set with ``m`` control cycles per millisecond
   (``--multipliers``), ``--burst-seconds`` each; written messages per second and losses.
3. Player timing: the first ``--play-seconds`` of the 1 kHz bag are played (timed mode, rate 1)
   by the player in this process into a recorder process. Reported: p50/p99/max of the player's
   publish time minus its schedule, and of the end-to-end offset (re-recorded log time minus
   original log time, both relative to their first message).

DDS is isolated like the tests do it (LOCALHOST discovery, a domain from domain_coordinator).
All numbers depend on the machine's load (2 cores shared with other work here): read them side
by side within one run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from children import start

REPO = Path(__file__).resolve().parents[1]
CYCLE_TOPICS = ("/jlo/state", "/jlo/command", "/jlo/reference", "/clock", "/jlo/gait/phase", "/jlo/plant/internals")
SLOW_TOPICS = ("/diagnostics", "/jlo/drive/status", "/jlo/gait/heel_strike")
ALL_TOPICS = CYCLE_TOPICS + SLOW_TOPICS


# ---- the publisher process ----------------------------------------------------------------------
def publisher_main(duration_s: float, multiplier: int, depth: int = 10) -> int:
    """Publish the stack's topic set: ``multiplier`` control cycles per millisecond, raw CDR bytes
    (templates serialised once, cycle numbers patched in, so Python keeps up at 10x)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Header

    from jlo_msgs_py import convert

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_stack_publisher", context=ctx)
    cycle_qos = QoSProfile(depth=depth)  # the contract's depth 10 unless --publisher-depth
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    events = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    types = {"/jlo/state": JointState, "/jlo/command": JointState, "/jlo/reference": JointState, "/clock": Clock,
             "/jlo/gait/phase": convert.Vector3Stamped, "/jlo/plant/internals": Float64MultiArray,
             "/diagnostics": DiagnosticArray, "/jlo/drive/status": DiagnosticStatus, "/jlo/gait/heel_strike": Header}
    qos = {t: cycle_qos for t in CYCLE_TOPICS} | {"/diagnostics": cycle_qos, "/jlo/drive/status": latched,
                                                  "/jlo/gait/heel_strike": events}
    pubs = {t: node.create_publisher(types[t], t, qos[t]) for t in ALL_TOPICS}
    from jlo_msgs_py.bag.typestore import decode_cdr, jazzy_store

    store = jazzy_store()

    def serialize(msg: object) -> bytes:
        # rclpy's serialize_message leaves trailing bytes that rosbags' readers refuse; a normal
        # publish() sends the exact CDR, so re-serialise the template with rosbags.
        t = type(msg)
        name = f"{t.__module__.split('.')[0]}/msg/{t.__name__}"
        return bytes(store.serialize_cdr(decode_cdr(store, serialize_message(msg), name), name))

    marker = 123456.0
    templates = {
        "/jlo/state": serialize(convert.state_to_msg(0, np.arange(6) * 0.1)),
        "/jlo/command": serialize(convert.command_to_msg(0, 1.5)),
        "/jlo/reference": serialize(convert.reference_to_msg(0, 2.0, 3.0)),
        "/clock": serialize(convert.clock_msg(0)),
        "/jlo/gait/phase": serialize(convert.gait_to_msg(0, 0.5, 1, 1.0)),
        "/jlo/plant/internals": serialize(convert.internals_to_msg(np.r_[marker, np.ones(10)])),
    }
    cycle_offset = templates["/jlo/plant/internals"].index(np.float64(marker).tobytes())
    raws = {t: bytearray(b) for t, b in templates.items()}

    deadline = time.monotonic() + 60.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("publisher: no recorder subscribed within 60 s", file=sys.stderr)
            return 2
        time.sleep(0.01)
    time.sleep(0.5)  # let the recorder's readers match ours too (DDS discovery is two-sided)

    t0 = time.perf_counter()
    k = 0
    published = dict.fromkeys(ALL_TOPICS, 0)
    stamp_bytes = np.zeros(1, dtype="<i4,<u4")
    for tick in range(int(duration_s * 1000)):
        for _ in range(multiplier):
            stamp_ns = k * 1_000_000  # cycle k -> k ms of stack time, whatever the publishing rate
            stamp_bytes[0] = (stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
            sb = stamp_bytes.tobytes()
            for t in CYCLE_TOPICS:
                raw = raws[t]
                if t == "/jlo/plant/internals":
                    raw[cycle_offset:cycle_offset + 8] = np.float64(k).tobytes()
                else:
                    raw[4:12] = sb
                pubs[t].publish(bytes(raw))
                published[t] += 1
            if k % (1000 * multiplier) == 0:
                st = DiagnosticStatus(level=DiagnosticStatus.OK, name="jlo/drive", message="enabled",
                                      values=[KeyValue(key="cycle", value=str(k))])
                arr = DiagnosticArray(status=[st])
                arr.header.stamp = convert.time_from_ns(stamp_ns)
                pubs["/diagnostics"].publish(arr)
                pubs["/jlo/drive/status"].publish(st)
                pubs["/jlo/gait/heel_strike"].publish(Header(stamp=convert.time_from_ns(stamp_ns), frame_id=str(k)))
                for t in SLOW_TOPICS:
                    published[t] += 1
            k += 1
        target = t0 + (tick + 1) * 1e-3
        while (d := target - time.perf_counter()) > 0:
            time.sleep(d - 2e-4 if d > 4e-4 else 0)
    wall = time.perf_counter() - t0
    print("published " + " ".join(f"{t}={n}" for t, n in published.items()) + f" wall={wall:.3f}", flush=True)
    time.sleep(1.0)  # reliable delivery of the tail before the publisher goes away
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return 0


# ---- helpers ---------------------------------------------------------------------------------------
def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start_recorder(bag: Path, *topics_: str) -> subprocess.Popen:
    return start([sys.executable, "-m", "jlo_msgs_py.bag", "record", *topics_, "-o", str(bag),
                             "--polling-interval", "20"], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=REPO)


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _parse_published(text: str) -> dict[str, int]:
    line = next(ln for ln in text.splitlines() if ln.startswith("published "))
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split()[1:] if not kv.startswith("wall="))}


def _recorder_counts(text: str) -> tuple[int, int]:
    import re

    m = re.search(r"received (\d+), written (\d+)", text)
    return (int(m.group(1)), int(m.group(2))) if m else (-1, -1)


def _holes(bag: Path, published: dict[str, int]) -> dict[str, int]:
    """Per topic: published minus the messages in the bag, after checking cycles are 0..N-1."""
    from jlo_msgs_py.bag import BagReader

    out = {}
    with BagReader(bag) as b:
        for t, n in published.items():
            a = b.topic_arrays(t)
            if t == "/jlo/plant/internals":
                seq = a["cycle"].astype(np.int64)
            elif t == "/clock":
                seq = a["clock_ns"] // 1_000_000
            elif t in CYCLE_TOPICS:
                seq = a.stamp_ns // 1_000_000
            else:
                seq = None
            if seq is not None and not np.array_equal(seq, np.arange(len(seq))):
                missing = np.setdiff1d(np.arange(n), seq)
                print(f"    {t}: {len(missing)} cycles missing, first {missing[:5].tolist()}")
            out[t] = n - len(a)
    return out


def run_recording(root: Path, duration_s: float, multiplier: int, depth: int = 10) -> dict[str, float]:
    bag = root / f"rec_x{multiplier}"
    rec = _start_recorder(bag, *ALL_TOPICS)
    pub = subprocess.run([sys.executable, __file__, "--publisher", str(duration_s), str(multiplier), str(depth)],
                         env=_env(), capture_output=True, text=True, cwd=REPO)
    if pub.returncode != 0:
        _stop(rec)
        raise SystemExit(f"publisher failed: {pub.stderr.strip()}")
    published = _parse_published(pub.stdout)
    out = _stop(rec)
    received, written = _recorder_counts(out)
    holes = _holes(bag, published)
    from jlo_msgs_py.bag import BagReader

    with BagReader(bag) as b:
        span_s = b.duration_ns * 1e-9
    total = sum(published.values())
    return {"multiplier": multiplier, "published": total, "received": received, "written": written,
            "lost_end_to_end": sum(holes.values()), "span_s": span_s, "written_per_s": written / span_s,
            "bag": str(bag)}


def run_player_timing(bag: Path, root: Path, seconds: float) -> dict[str, float]:
    import threading

    import rclpy
    from jlo_msgs_py.bag import BagReader
    from jlo_msgs_py.bag.player import Player, PlayOptions

    out_bag = root / "replayed"
    rec = _start_recorder(out_bag, *CYCLE_TOPICS)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        player = Player(ctx, PlayOptions(bag, topics=CYCLE_TOPICS, playback_duration_s=seconds,
                                         wait_for_subscribers=True, record_timing=True))
        # wait until the recorder subscribed to all (its subscriptions match our publishers)
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() == 0 for p in player.publishers.values()):
            if time.monotonic() > deadline:
                raise SystemExit("recorder did not subscribe to the player's topics")
            time.sleep(0.02)
        time.sleep(0.5)
        result = {}
        th = threading.Thread(target=lambda: result.setdefault("stats", player.run()))
        th.start()
        th.join()
        player.close()
    finally:
        rclpy.shutdown(context=ctx)
    time.sleep(0.5)
    _stop(rec)
    stats = result["stats"]
    pub_err = np.abs(stats.timing_error_ns) * 1e-3
    with BagReader(bag) as b1, BagReader(out_bag) as b2:
        t1 = b1.log_times("/jlo/state")
        t1 = t1[t1 <= t1[0] + int(seconds * 1e9)]
        st2 = b2.topic_arrays("/jlo/state")
        st1 = b1.topic_arrays("/jlo/state", end_ns=int(t1[-1]) + 1)
    # match by stamp (the replay carries the original stamps)
    idx = np.searchsorted(st1.stamp_ns, st2.stamp_ns)
    ok = (idx < len(st1.stamp_ns)) & (st1.stamp_ns[np.minimum(idx, len(st1) - 1)] == st2.stamp_ns)
    orig = st1.log_time_ns[idx[ok]]
    rep = st2.log_time_ns[ok]
    e2e = np.abs((rep - rep[0]) - (orig - orig[0])) * 1e-3
    return {"messages": stats.total, "states_matched": int(ok.sum()), "states_played": stats.published["/jlo/state"],
            "publish_p50_us": float(np.percentile(pub_err, 50)), "publish_p99_us": float(np.percentile(pub_err, 99)),
            "publish_max_us": float(pub_err.max()),
            "e2e_p50_us": float(np.percentile(e2e, 50)), "e2e_p99_us": float(np.percentile(e2e, 99)),
            "e2e_max_us": float(e2e.max())}


def main() -> int:
    if len(sys.argv) >= 2 and sys.argv[1] == "--publisher":
        return publisher_main(float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds at the stack's rate")
    ap.add_argument("--multipliers", type=int, nargs="*", default=[2, 5, 10], help="beyond: cycles per ms")
    ap.add_argument("--burst-seconds", type=float, default=10.0)
    ap.add_argument("--play-seconds", type=float, default=10.0)
    ap.add_argument("--keep", type=Path, help="keep the bags in this directory")
    ap.add_argument("--publisher-depth", type=int, default=10, help="history depth of the publisher's per-cycle "
                    "topics (default 10, the topic contract): a deeper one shows whether losses happen in the "
                    "publisher's DDS history (overwritten before the recorder acknowledged) or later")
    a = ap.parse_args()

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        root = Path(tempfile.mkdtemp(prefix="bench_bag_")) if a.keep is None else a.keep
        root.mkdir(parents=True, exist_ok=True)
        try:
            print(f"# bench_bag: domain {domain}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}, "
                  f"publisher depth {a.publisher_depth}; numbers depend on the machine's load")
            rows = [run_recording(root, a.duration, 1, a.publisher_depth)]
            rows += [run_recording(root, a.burst_seconds, m, a.publisher_depth) for m in a.multipliers]
            print("\n## recorder (CLI process; publisher in another process)")
            print(f"{'cycles/ms':>9} {'msgs/s':>8} {'span s':>7} {'published':>10} {'received':>9} {'written':>9} "
                  f"{'lost e2e':>8} {'written/s':>10}")
            for r in rows:
                print(f"{r['multiplier']:>9} {r['published'] / r['span_s']:>8.0f} {r['span_s']:>7.1f} "
                      f"{r['published']:>10} {r['received']:>9} {r['written']:>9} {r['lost_end_to_end']:>8} "
                      f"{r['written_per_s']:>10.0f}")
            clean = [r for r in rows if r["lost_end_to_end"] == 0 and r["received"] == r["written"]]
            full = rows[0]
            print(f"stack rate ({a.duration:g} s): published {full['published']}, received {full['received']}, "
                  f"written {full['written']}, missing from the bag {full['lost_end_to_end']} -> "
                  + ("ZERO LOSS" if full in clean else "LOSS"))
            if clean:
                best = max(clean, key=lambda r: r["written_per_s"])
                print(f"highest zero-loss throughput measured: {best['written_per_s']:.0f} messages/s written "
                      f"({best['multiplier']} cycles/ms)")
            else:
                print("highest zero-loss throughput measured: none of the rates was loss-free")
            p = run_player_timing(Path(rows[0]["bag"]), root, a.play_seconds)
            print(f"\n## player timing ({a.play_seconds:g} s of the 1 kHz bag, {p['messages']} messages, timed, "
                  f"rate 1; recorder in another process)")
            print(f"publish time - schedule:            p50 {p['publish_p50_us']:7.1f} us   p99 "
                  f"{p['publish_p99_us']:7.1f} us   max {p['publish_max_us']:8.1f} us")
            print(f"replayed vs original log-time offset: p50 {p['e2e_p50_us']:7.1f} us   p99 "
                  f"{p['e2e_p99_us']:7.1f} us   max {p['e2e_max_us']:8.1f} us "
                  f"({p['states_matched']}/{p['states_played']} /jlo/state matched)")
        finally:
            if a.keep is None:
                shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

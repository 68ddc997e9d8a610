"""The Foxglove bridge against the official client (@foxglove/ws-protocol, decoded with
@foxglove/rosmsg + @foxglove/rosmsg2-serialization; tests/foxglove_client, installed by
scripts/foxglove_client.sh) and a lock-step graph: plant, reference (with its horizon) and a
controller in this process, plus a node that publishes the contract topics only other nodes
(manager, phase estimator, excite) would.

The client is a subprocess that runs a plan of steps and prints one JSON line per event; the
graph spins in a background thread meanwhile (the bridge forwards service calls to it).
"""

from __future__ import annotations

import json
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from jlo_msgs_py.foxglove import msgdefs
from rclpy.parameter import Parameter
from rosutil import REPO, BackgroundSpin, RecordingController, ros_env, run_cli

from jlo_msgs_py import topics

CLIENT = REPO / "tests" / "foxglove_client"
N_CYCLES = 25


@pytest.fixture(scope="module")
def node_client() -> Path:
    subprocess.run([str(REPO / "scripts" / "foxglove_client.sh")], check=True, timeout=600)
    return CLIENT / "client.mjs"


def run_client(script: Path, port: int, plan: dict[str, Any], timeout_s: float = 120.0) -> list[dict[str, Any]]:
    res = subprocess.run(["node", str(script), f"ws://127.0.0.1:{port}", json.dumps(plan)], capture_output=True,
                         text=True, timeout=timeout_s, cwd=CLIENT)
    events = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    return [dict(e, returncode=res.returncode, stderr=res.stderr) if i == len(events) - 1 else e
            for i, e in enumerate(events)] or [{"event": "none", "returncode": res.returncode, "stderr": res.stderr}]


def until(predicate: Any, what: str, timeout_s: float = 60.0) -> None:
    """Wait (a background thread spins the nodes) until ``predicate()`` holds; fail after ``timeout_s``."""
    import threading
    import time

    end, tick = time.monotonic() + timeout_s, threading.Event()
    while not predicate():
        assert time.monotonic() < end, f"{what}: not within {timeout_s} s"
        tick.wait(0.01)


def one(events: list[dict[str, Any]], kind: str, **match: Any) -> dict[str, Any]:
    found = [e for e in events if e["event"] == kind and all(e.get(k) == v for k, v in match.items())]
    assert len(found) == 1, (kind, match, events[-3:])
    return found[0]


# ---- schemas (pure) ------------------------------------------------------------------------------
def test_schema_is_the_msg_file_then_each_dependency_once() -> None:
    text = msgdefs.message_definition("diagnostic_msgs/msg/DiagnosticArray")
    blocks = text.split("\n" + msgdefs.SEPARATOR + "\n")
    assert [b.splitlines()[0] for b in blocks[1:]] == [
        "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: diagnostic_msgs/DiagnosticStatus",
        "MSG: diagnostic_msgs/KeyValue"]
    share = msgdefs.share_dirs()[-1]
    assert blocks[0] == (share / "diagnostic_msgs" / "msg" / "DiagnosticArray.msg").read_text().rstrip("\n")
    req, res = msgdefs.service_definitions("std_srvs/srv/SetBool")
    assert "bool data" in req and "MSG:" not in req and "bool success" in res and "string message" in res
    with pytest.raises(msgdefs.DefinitionError, match="no nopkg/msg/Nope.msg"):
        msgdefs.message_definition("nopkg/msg/Nope")


# ---- the bridge against the official client --------------------------------------------------------
class ContractStandIn:
    """Publishes the contract topics this graph has no node for (manager, phase estimator, excite,
    the ADS bridge's PLC cycle),
    with the contract's types and QoS, and has one settable parameter with a range."""

    def __init__(self, ctx: object) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import Vector3Stamped
        from jlo_controller.ros_common import qos_profile
        from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
        from rclpy.node import Node
        from std_msgs.msg import Float64MultiArray, String

        self.node = Node("contract_stand_in", context=ctx)
        self.node.declare_parameter("gain", 3, ParameterDescriptor(integer_range=[IntegerRange(
            from_value=0, to_value=10, step=1)]))
        self.pubs = []
        for name, cls in ((topics.SWITCH_EVENTS, DiagnosticStatus), (topics.ACTIVE_CONTROLLER, String),
                          (topics.IDENT_EXPERIMENT, String), (topics.GAIT_PHASE_ESTIMATE, Vector3Stamped),
                          (topics.DEVICE_CYCLE, Float64MultiArray)):
            pub = self.node.create_publisher(cls, name, qos_profile(topics.spec(name).qos))
            pub.publish(cls())
            self.pubs.append(pub)


class RawStates:
    """What a ROS subscriber got on /jlo/state: the decoded message per cycle stamp."""

    def __init__(self, ctx: object) -> None:
        from jlo_controller.ros_common import qos_profile
        from rclpy.node import Node
        from sensor_msgs.msg import JointState

        self.node = Node("ros_side_subscriber", context=ctx)
        self.by_stamp: dict[int, Any] = {}
        self.node.create_subscription(JointState, topics.STATE, self._on, qos_profile(topics.CYCLE_PUB_QOS))

    def _on(self, msg: Any) -> None:
        self.by_stamp.setdefault(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, msg)


def test_official_client_sees_decodes_calls_and_survives_bad_requests(ros_context, node_client) -> None:
    from jlo_controller.reference_node import ReferenceNode
    from jlo_msgs_py.foxglove.bridge import FoxgloveBridge
    from jlo_sim.node import PlantNode

    # The bridge first, on sim time: the graph appears after it, and /clock only once the plant runs
    # (its discovery must not wait for simulated time).
    # The loop here runs as fast as it can, in this process beside the bridge's threads, faster than
    # the client decodes: the bridge's queues and subscriptions are made deep enough to hold the
    # test's seconds and every message is forwarded (max_rate_hz 0), so the cycles the client gets
    # follow one another (with the defaults an unpaced loop is shown at 1 kHz, and a client that reads
    # slower than the loop publishes loses the oldest messages, by design: BridgeParams).
    bridge = FoxgloveBridge(context=ros_context, parameter_overrides=[
        Parameter("port", value=0), Parameter("discovery_period_s", value=0.1),
        Parameter("use_sim_time", value=True), Parameter("service_timeout_s", value=30.0),  # a loaded machine
        Parameter("subscription_depth", value=10_000), Parameter("send_queue_messages", value=1_000_000),
        Parameter("client_queue_messages", value=1_000_000), Parameter("max_rate_hz", value=0.0)])
    plant = PlantNode(context=ros_context)
    ref = ReferenceNode(context=ros_context, parameter_overrides=[Parameter("node.horizon_cycles", value=5)])
    ctrl = RecordingController(ros_context, "ctrl", lambda stamp_ns, y: 0.0)
    stand_in = ContractStandIn(ros_context)
    ros_side = RawStates(ros_context)
    nodes = [plant, ref, ctrl.node, stand_in.node, ros_side.node, bridge]
    try:
        assert bridge.stats().subscribed == []  # nobody watches: no subscription on the stack
        contract = sorted(topics.resolve(t.name) for t in topics.TOPICS)
        steps = [
            {"op": "channels", "topics": contract},
            {"op": "subscribe", "topic": "/jlo/state", "keep": N_CYCLES},
            {"op": "messages", "topic": "/jlo/state"},
            {"op": "subscribe", "topic": "/clock", "keep": N_CYCLES},
            {"op": "messages", "topic": "/clock"},
            {"op": "call", "service": "/jlo/drive/reset_fault"},
            {"op": "subscribe_unknown", "channel_id": 987654},
            {"op": "call_raw", "service": "/jlo/drive/enable", "payload_hex": "0001"},
            {"op": "call_raw", "service": "/jlo/drive/enable", "payload_hex": "0001000001", "service_id": 99999},
            {"op": "wait_more", "n": 20},
            {"op": "get_parameters", "names": ["/plant.node.mode", "/contract_stand_in.gain"]},
            {"op": "set_parameters", "id": "ok", "parameters": [{"name": "/contract_stand_in.gain", "value": 7}]},
            {"op": "set_parameters", "id": "refused", "parameters": [{"name": "/contract_stand_in.gain",
                                                                      "value": 70}]},
            {"op": "graph", "topic": "/jlo/state"},
            {"op": "time"},
        ]
        with BackgroundSpin(ros_context, *nodes):
            corked: list[int] = []  # the client's connection while it watches (cork_clients, the default)

            def is_corked() -> bool:
                corked.append(bridge.stats().corked)
                return corked[-1] > 0

            watch = threading.Thread(target=until, args=(is_corked, "the client's connection corked"), daemon=True)
            watch.start()
            events = run_client(node_client, bridge.port, {"steps": steps})
            watch.join(timeout=60)
            old_name = run_client(node_client, bridge.port, {"subprotocols": ["foxglove.websocket.v1"]})
            # the client gone, /clock's channel unsubscribed: the bridge still takes /clock for its time
            until(lambda: bridge.stats().subscribed == [], "the bridge unsubscribes")
            left_at = bridge.get_clock().now().nanoseconds
            until(lambda: bridge.get_clock().now().nanoseconds > left_at + 10_000_000, "the bridge's sim time goes on")
        assert events[-1]["event"] == "done", events[-4:]
        info = one(events, "serverInfo")
        assert {"services", "parameters", "connectionGraph", "time"} <= set(info["capabilities"])
        # every contract topic, with the contract's type as schema name, ros2msg over cdr
        channels = {c["topic"]: c for c in one(events, "channels")["channels"]}
        for t in topics.TOPICS:
            c = channels[topics.resolve(t.name)]
            assert (c["schemaName"], c["schemaEncoding"], c["encoding"]) == (t.type, "ros2msg", "cdr"), c
        # N consecutive cycles of jlo/state, decoded by the client = what the ROS subscriber got
        got = one(events, "messages", topic="/jlo/state")
        msgs = got["messages"]
        stamps = [int(m["header"]["stamp"]["sec"]) * 1_000_000_000 + int(m["header"]["stamp"]["nanosec"])
                  for m in msgs]
        # A lock-step plant re-sends a state nobody answered within lockstep_resend_timeout_s (a
        # loaded machine): the same cycle again, with the same stamp and contents. The client sees
        # it as the ROS subscriber does; the cycles themselves must follow one another without a gap.
        assert len(msgs) == N_CYCLES
        cycles = sorted(set(stamps))
        assert cycles == list(range(stamps[0], stamps[0] + len(cycles) * 1_000_000, 1_000_000)), stamps
        assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)), stamps
        # log times on sim time: the last /clock the bridge got before each state, so in order and
        # within the lock-step loop's few cycles of the state's own stamp (wall time would be ~1e18)
        log_times = [int(t) for t in got["logTimes"]]
        assert all(b >= a for a, b in zip(log_times, log_times[1:], strict=False)), log_times
        assert all(abs(lt - s) <= 100_000_000 for lt, s in zip(log_times, stamps, strict=True)), (log_times, stamps)
        for stamp, m in zip(stamps, msgs, strict=True):
            ros = ros_side.by_stamp[stamp]
            assert m["name"] == list(ros.name)
            assert [m["position"], m["velocity"], m["effort"]] == [list(ros.position), list(ros.velocity),
                                                                   list(ros.effort)]
        # /clock (served from the subscription the bridge keeps for its sim time): consecutive cycles
        clocks = [int(m["clock"]["sec"]) * 1_000_000_000 + int(m["clock"]["nanosec"])
                  for m in one(events, "messages", topic="/clock")["messages"]]
        assert len(clocks) == N_CYCLES and sorted(set(clocks)) == list(
            range(clocks[0], clocks[0] + len(set(clocks)) * 1_000_000, 1_000_000)), (clocks, bridge.stats())
        # services: a real call, then bad requests get an error and everything keeps running
        assert one(events, "serviceCallResponse", service="/jlo/drive/reset_fault")["response"]["success"] is True
        status = [e for e in events if e["event"] == "status"]
        assert any(s["level"] == 2 and "987654" in s["message"] for s in status), status
        failures = [e["message"] for e in events if e["event"] == "serviceCallFailure"]
        assert len(failures) == 2 and "std_srvs/srv/SetBool_Request" in failures[0], failures
        assert "unknown service" in failures[1].lower(), failures
        assert one(events, "alive")["counts"]["/jlo/state"] >= N_CYCLES + 20
        # parameters: get, a set that holds, a refused one reported back with the value still in force
        got = {p["name"]: p["value"] for p in one(events, "parameterValues", id="get")["parameters"]}
        assert got == {"/plant.node.mode": "lockstep", "/contract_stand_in.gain": 3}
        assert one(events, "parameterValues", id="ok")["parameters"] == [{"name": "/contract_stand_in.gain",
                                                                           "value": 7}]
        assert one(events, "parameterValues", id="refused")["parameters"] == [
            {"name": "/contract_stand_in.gain", "value": 7}]
        assert any(s["level"] == 2 and "gain = 70" in s["message"] for s in status), status
        # connection graph and sim time
        published = {p["name"]: p["publisherIds"] for p in one(events, "graph")["publishedTopics"]}
        assert published["/jlo/state"] == ["/plant"] and "/ctrl" in published["/jlo/command"]
        assert int(one(events, "time")["timestamp"]) > 0
        # the old subprotocol name alone is refused by foxglove-sdk's handshake (docs/foxglove.md)
        assert old_name[-1]["event"] == "refused" and old_name[-1]["status"] == 400, old_name
        assert plant.drive.counters.accepted_commands > N_CYCLES + 20  # the loop kept running
        stats = bridge.stats()
        assert stats.received >= N_CYCLES + 20 and stats.subscribed == []  # client gone: unsubscribed
        assert max(corked) == 1 and stats.corked == 0  # corked while it watched, let go when it left
    finally:
        bridge.close()
        for n in nodes[:-1]:
            n.destroy_node()


class OneTopic:
    """A bridge (any free port, discovery every 0.1 s, ``params``) and a node publishing std_msgs/Int32
    on ``topic``, both spun on the EventsExecutor in a background thread, as ``ros2 run`` spins the
    bridge (the client's subscribe reaches the executor as a task, call_soon), and the official
    client running ``plan`` (its stdin a pipe for a ``stdin`` step). ``publish(n)`` sends the next n
    integers; ``published`` is the last sent."""

    def __init__(self, ros_context: Any, node_client: Path, topic: str, params: list[Parameter],
                 plan: dict[str, Any]) -> None:
        from jlo_msgs_py.foxglove.bridge import FoxgloveBridge
        from rclpy.node import Node
        from rosutil import make_executor
        from std_msgs.msg import Int32

        self._int32, self.published, self.client = Int32, 0, None
        self.bridge = FoxgloveBridge(context=ros_context, parameter_overrides=[
            Parameter("port", value=0), Parameter("discovery_period_s", value=0.1), *params])
        self._node = Node("one_topic_publisher", context=ros_context)
        self._pub = self._node.create_publisher(Int32, topic, 1000)
        self._ex, self._stop = make_executor(ros_context, self.bridge, self._node, events=True), threading.Event()
        self._spin = threading.Thread(
            target=lambda: [self._ex.spin_once(timeout_sec=0.02) for _ in iter(self._stop.is_set, True)])
        self._spin.start()
        url = f"ws://127.0.0.1:{self.bridge.port}"
        self.client = subprocess.Popen(["node", str(node_client), url, json.dumps(plan)], stdin=subprocess.PIPE,
                                       stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=CLIENT)

    def publish(self, n: int) -> None:
        for _ in range(n):
            self.published += 1
            self._pub.publish(self._int32(data=self.published))

    def __enter__(self) -> OneTopic:
        return self

    def __exit__(self, *_exc: object) -> None:
        if self.client is not None:
            self.client.kill()
            self.client.wait(timeout=30)
        self._stop.set()
        self._spin.join(timeout=10)
        self._ex.shutdown()
        self.bridge.close()
        self._node.destroy_node()


@pytest.mark.e2e
def test_what_the_subscription_lost_before_the_pump_took_it_is_counted(ros_context, node_client) -> None:
    """A pump period longer than the burst and a history of 5: of 50 samples published at once the
    subscription keeps the newest, and every one it overwrote is counted lost (its sequence gap)."""
    plan = {"steps": [{"op": "channels", "topics": ["/gaps_test"]}, {"op": "subscribe", "topic": "/gaps_test"},
                      {"op": "sleep", "seconds": 300}]}
    with OneTopic(ros_context, node_client, "/gaps_test", [Parameter("subscription_depth", value=5),
                                                           Parameter("batch_period_s", value=1.0)], plan) as one:
        bridge = one.bridge
        until(lambda: bridge.stats().subscribed == ["/gaps_test"], "the bridge subscribes for the client")
        until(lambda: one.publish(1) or bridge.stats().received > 0, "the bridge takes a first sample", 120)
        gaps = bridge.topics["/gaps_test"].gaps
        until(lambda: gaps.last == one.published, "the bridge takes the newest sample")  # nothing left to take
        before, start = bridge.stats(), gaps.last
        one.publish(50)
        until(lambda: gaps.last == one.published, "the bridge takes the newest of the burst")
        after = bridge.stats()
        lost, received = after.lost - before.lost, after.received - before.received
        assert received + lost == 50 == one.published - start, (received, lost, before, after)
        assert lost >= 40 and received <= 10, (received, lost)  # a history of 5, at most a take or two meanwhile
        assert after.dropped == 0


def test_bad_parameter_and_port_in_use_are_one_line_and_exit_2() -> None:
    res = run_cli(["ros2", "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args", "-p", "port:=70000"])
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0, res.stderr
    assert "foxglove_bridge: error: parameter 'port' = 70000 is outside its valid range [0, 65535]" in res.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        res = subprocess.run(["ros2", "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args", "-p", f"port:={port}"],
                             env=ros_env(), capture_output=True, text=True, timeout=60, cwd=REPO)
    assert res.returncode == 2 and f"cannot serve on 127.0.0.1:{port}" in res.stderr, res.stderr
    assert res.stderr.strip().count("\n") == 0, res.stderr


def test_every_thread_goes_to_the_idle_class_and_a_session_of_its_own_gets_the_niceness() -> None:
    """The executable's priority (main.lower_priority) reaches the threads that exist (DDS's, the
    server's, the pump and the sender) and the ones they start later; its autogroup (the kernel's
    group of its session) gets the niceness only when no other process of the session works."""
    code = """
import os, subprocess, sys, threading
from jlo_msgs_py.foxglove.main import lower_priority
other = subprocess.Popen(["sleep", "60"]) if sys.argv[1] == "shared" else None
ready, go, started, done = threading.Event(), threading.Event(), threading.Event(), threading.Event()
late = []
def worker():
    ready.set()
    go.wait()
    t = threading.Thread(target=lambda: (late.append(threading.get_native_id()), started.set(), done.wait()))
    t.start()
    done.wait()
    t.join()
w = threading.Thread(target=worker)
w.start()
ready.wait()
before = os.getpriority(os.PRIO_PROCESS, 0)
lower_priority(3, True)
go.set()
started.wait()
tids = [int(t) for t in os.listdir("/proc/self/task")]
print(sorted({os.sched_getscheduler(t) for t in tids}), os.getpriority(os.PRIO_PROCESS, late[0]) - before,
      os.sched_getscheduler(late[0]) == os.SCHED_IDLE, late[0] in tids and len(tids) >= 3,
      open("/proc/self/autogroup").read().split()[-1])
done.set()
w.join()
if other:
    other.kill()
    other.wait()
"""
    import os
    import sys

    for session, group_nice in (("own", "3"), ("shared", "0")):
        res = subprocess.run([sys.executable, "-c", code, session], capture_output=True, text=True, timeout=60,
                             env=ros_env(), start_new_session=True)
        assert res.returncode == 0, res.stderr
        assert res.stdout.split() == [f"[{os.SCHED_IDLE}]", "3", "True", "True", group_nice], (session, res.stdout)


# ---- the checked-in layout -------------------------------------------------------------------------
def _panels(tree: Any) -> list[str]:
    return [tree] if isinstance(tree, str) else _panels(tree["first"]) + _panels(tree["second"])


def _field_exists(msgtype: str, path: list[str]) -> bool:
    from jlo_msgs_py.cli.common import get_type

    cls = get_type(msgtype)
    for part in path:
        name = part.split("[", 1)[0]
        fields = cls.get_fields_and_field_types()
        if name not in fields:
            return False
        tp = fields[name].split("<", 1)[-1].rstrip(">").split("[", 1)[0]
        if "/" not in tp:
            return part is path[-1]
        cls = get_type(tp.replace("/", "/msg/", 1) if tp.count("/") == 1 else tp)
    return True


def test_layout_panels_read_contract_topics_and_fields_that_exist() -> None:
    layout = json.loads((REPO / "docs" / "foxglove" / "jlo.json").read_text())
    ids = _panels(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])  # every panel placed, none without config
    outputs = {}
    for script in layout["userNodes"].values():
        src = script["sourceCode"]
        out = src.split('export const output = "', 1)[1].split('"', 1)[0]
        inputs = json.loads(src.split("export const inputs = ", 1)[1].split(";", 1)[0])
        assert all(topics.spec(i) for i in inputs)
        outputs[out] = src
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    paths += [c[k] for c in layout["configById"].values() for k in ("serviceName", "topicToRender") if k in c]
    assert len(paths) >= 12
    for value in paths:
        topic, _, fields = value.partition(".")
        if topic in outputs:
            assert f"{fields.split('.')[0]}:" in outputs[topic], value
        elif topic == "/" + topics.DIAGNOSTICS or topic in [topics.resolve(n) for n, *_ in topics.SERVICES]:
            continue
        else:
            assert _field_exists(topics.spec(topic).type, fields.split(".")), value


@pytest.mark.e2e
def test_max_rate_hz_thins_a_topic_to_the_limit_and_counts_what_it_left_out(ros_context, node_client) -> None:
    """A burst of 300 under a limit of 5 a second: the bridge forwards no more than the token bucket
    allows over the burst's publication times (its saved-up tokens, then 5 a second), the client
    gets exactly those, in order, and received = forwarded + rate_limited."""
    rate = 5.0
    plan = {"steps": [{"op": "channels", "topics": ["/rate_test"]},
                      {"op": "subscribe", "topic": "/rate_test", "keep": 1000}, {"op": "stdin"}]}
    with OneTopic(ros_context, node_client, "/rate_test", [Parameter("max_rate_hz", value=rate),
                                                           Parameter("subscription_depth", value=1000)], plan) as one:
        bridge, client = one.bridge, one.client
        until(lambda: bridge.stats().subscribed == ["/rate_test"], "the bridge subscribes for the client")
        until(lambda: one.publish(1) or bridge.stats().received > 0, "the bridge takes a first sample", 120)
        gaps = bridge.topics["/rate_test"].gaps
        until(lambda: gaps.last == one.published, "the bridge takes the first samples")
        before, t0 = bridge.stats(), time.time_ns()  # DDS's source time stamps are the system clock's
        one.publish(300)
        t1 = time.time_ns()
        until(lambda: gaps.last == one.published, "the bridge takes the newest of the burst")
        s = bridge.stats()
        assert s.lost == 0 and s.dropped == 0
        assert s.received == s.forwarded + s.rate_limited and s.rate_limited > 0, s
        assert s.forwarded - before.forwarded <= bridge.rate_limit.burst + rate * (t1 - t0) * 1e-9, (before, s)
        assert client.stdin is not None and client.stdout is not None
        client.stdin.write(json.dumps({"op": "messages", "topic": "/rate_test", "n": s.forwarded}) + "\n")
        client.stdin.flush()
        got = next(e for e in map(json.loads, client.stdout) if e["event"] in ("messages", "timeout", "error"))
        assert got["event"] == "messages", got
        data = [m["data"] for m in got["messages"]]
        assert len(data) == s.forwarded and data == sorted(data) and len(set(data)) == len(data)

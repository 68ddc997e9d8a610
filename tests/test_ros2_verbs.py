"""The ros2 verbs this project adds to the ``ros2`` front, each a real ``ros2`` subprocess against a plant that
runs in this process; the expected text follows ros2cli's (Jazzy) format, built from the graph the
test itself sees, never copied from the front's own output."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml
from rosutil import REPO, BackgroundSpin, ros_env, run_cli

ROS2 = str(Path(sys.executable).parent / "ros2")


def fq(name: str) -> str:
    """A contract name fully qualified without a namespace (``jlo/state`` and ``/jlo/state`` -> ``/jlo/state``)."""
    return "/" + name.lstrip("/")


def ros2(*args: str, **env: str) -> subprocess.CompletedProcess:
    return run_cli([ROS2, *args], **env)


def parallel(*calls: list[str]) -> list[subprocess.CompletedProcess]:
    procs = [subprocess.Popen([ROS2, *c], env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=REPO) for c in calls]
    out = []
    for c, p in zip(calls, procs, strict=True):
        stdout, stderr = p.communicate(timeout=120)
        out.append(subprocess.CompletedProcess([ROS2, *c], p.returncode, stdout, stderr))
    return out


def wait_for(predicate, timeout_s: float = 30.0) -> bool:
    """Poll a condition the background spin thread makes true; False after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    tick = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            return False
        tick.wait(0.01)
    return True


def _ros2node_section(entries: list[tuple[str, list[str]]]) -> list[str]:
    """ros2node's print_names_and_types: '    name: t1, t2' per entry, one empty line if none."""
    rows = [f"    {n}: {', '.join(t)}" for n, t in entries if not any(p.startswith("_") for p in n.split("/"))]
    return rows or [""]


def test_interface_show_and_list_follow_ros2interface():
    show = ros2("interface", "show", "sensor_msgs/msg/JointState")
    assert show.returncode == 0, show.stderr
    raw = (Path(sys.prefix) / "share" / "sensor_msgs" / "msg" / "JointState.msg").read_text().splitlines()
    header_at = raw.index("std_msgs/Header header")
    lines = show.stdout.splitlines()
    assert lines[:header_at + 1] == [ln.rstrip() for ln in raw[:header_at + 1]]  # comments kept at the top level
    # the nested Header (and its Time) follow, one tab per level, without their comments
    assert lines[header_at + 1:header_at + 5] == ["\tbuiltin_interfaces/Time stamp", "\t\tint32 sec",
                                                  "\t\tuint32 nanosec", "\tstring frame_id"]
    assert lines[-4:] == ["string[] name", "float64[] position", "float64[] velocity", "float64[] effort"]
    srv = ros2("interface", "show", "std_srvs/srv/SetBool", "--no-comments")
    assert srv.stdout.splitlines() == ["bool data", "---", "bool success", "string message"]
    listing = ros2("interface", "list").stdout.splitlines()
    assert listing.index("Messages:") < listing.index("    sensor_msgs/msg/JointState") < \
        listing.index("Services:") < listing.index("    std_srvs/srv/SetBool") < listing.index("Actions:")
    bad = ros2("interface", "show", "no_pkg/msg/X")
    assert bad.returncode == 2 and bad.stderr.strip() == "ros2 interface: error: Unknown package 'no_pkg'"


def test_topic_node_and_param_verbs_against_a_running_plant(ros_context, tmp_path):
    from jlo_sim.node import PlantNode
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from jlo_msgs_py import topics

    plant = PlantNode(context=ros_context, parameter_overrides=[Parameter("node.lockstep_resend_timeout_s", value=0.02),
                                                                Parameter("drive.watchdog_cycles", value=42),
                                                                # disabled: no watchdog, so no free-running
                                                                # at 1 kHz in this process after the command
                                                                Parameter("drive.auto_enable", value=False)])
    probe = Node("verbs_probe", context=ros_context)
    latched: list = []
    probe.create_subscription(String, "/verbs/latched", latched.append,
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                         durability=DurabilityPolicy.TRANSIENT_LOCAL))
    counted: list = []
    probe.create_subscription(String, "/verbs/counted", counted.append, 10)
    probe.create_publisher(String, "/verbs/info", 10)  # a topic only this test uses: exact counts
    for _ in range(2):
        probe.create_subscription(String, "/verbs/info", lambda _m: None, 10)
    with BackgroundSpin(ros_context, plant, probe):
        (info, info_v, typ, no_type, field, csv, node_info, describe, dump, pub_qos, pub_times) = parallel(
            ["topic", "info", "/verbs/info"], ["topic", "info", "-v", fq(topics.DRIVE_STATUS)],
            ["topic", "type", fq(topics.STATE)], ["topic", "type", "/no/such/topic", "--spin-time", "0.2"],
            ["topic", "echo", fq(topics.STATE), "--once", "--field", "name"],
            ["topic", "echo", fq(topics.STATE), "--once", "--csv"],
            ["node", "info", "/plant"],
            ["param", "describe", "/plant", "node.lockstep_resend_timeout_s", "drive.watchdog_cycles",
             "motor.velocity_limit_rad_s"],
            ["param", "dump", "/plant"],
            ["topic", "pub", "--once", "--qos-durability", "transient_local", "--qos-depth", "1",
             "--max-wait-time-secs", "60", "/verbs/latched", "std_msgs/msg/String", "{data: kept}"],
            ["topic", "pub", "-r", "20", "-t", "3", "-p", "3", "/verbs/counted", "std_msgs/msg/String",
             "data: n"])

        # topic info / type: ros2topic's lines
        assert info.stdout.splitlines() == ["Type: std_msgs/msg/String", "Publisher count: 1",
                                            "Subscription count: 2"], info.stdout + info.stderr
        blocks = info_v.stdout.split("\n\n")
        assert blocks[0] == "Type: diagnostic_msgs/msg/DiagnosticStatus" and blocks[1].startswith("Publisher count: ")
        endpoint = next(b for b in blocks if b.startswith("Node name: plant\n")).splitlines()  # rclpy's format
        assert endpoint[:4] == ["Node name: plant", "Node namespace: /",
                                "Topic type: diagnostic_msgs/msg/DiagnosticStatus", endpoint[3]]
        assert endpoint[3].startswith("Topic type hash: RIHS01_") and "Endpoint type: PUBLISHER" in endpoint
        assert "QoS profile:" in endpoint and "  Durability: TRANSIENT_LOCAL" in endpoint
        assert typ.stdout == "sensor_msgs/msg/JointState\n"
        assert no_type.returncode == 1 and no_type.stdout == ""

        # echo --field prints the selected value as ros2cli does (str() of a non-message value)
        assert field.stdout == "['motor', 'ankle']\n---\n", field.stdout + field.stderr
        state = csv.stdout.strip().split(",")  # stamp (sec, nanosec), frame_id, 2 names, 3 x 2 values
        assert state[:5] == ["0", "0", "", "motor", "ankle"] and len(state) == 11
        assert all(float(v) == float(v) for v in state[5:])

        # node info: ros2node's layout, entries as the graph API reports them for /plant
        expected = ["/plant", "  Subscribers:", *_ros2node_section(probe.get_subscriber_names_and_types_by_node(
            "plant", "/")), "  Publishers:", *_ros2node_section(probe.get_publisher_names_and_types_by_node(
                "plant", "/")), "  Service Servers:", *_ros2node_section(probe.get_service_names_and_types_by_node(
                    "plant", "/")), "  Service Clients:", "", "  Action Servers:", "", "  Action Clients:", ""]
        assert node_info.stdout.splitlines() == expected, node_info.stdout + node_info.stderr
        assert f"    {fq(topics.STATE)}: sensor_msgs/msg/JointState" in expected

        # describe: ros2param's layout with the schema's ranges
        lines = describe.stdout.splitlines()
        spec = plant.describe_parameter("node.lockstep_resend_timeout_s")
        rng = spec.floating_point_range[0]
        at = lines.index("Parameter name: node.lockstep_resend_timeout_s")
        assert lines[at + 1:at + 6] == ["  Type: double", f"  Description: {spec.description}", "  Constraints:",
                                        f"    Min value: {rng.from_value}", f"    Max value: {rng.to_value}"]
        at = lines.index("Parameter name: drive.watchdog_cycles")
        assert lines[at + 1] == "  Type: integer" and lines[at + 4].startswith("    Min value: ")
        assert lines[at + 6] == "    Step: 1"
        at = lines.index("Parameter name: motor.velocity_limit_rad_s")
        assert lines[at + 3:at + 5] == ["  Constraints:", "    Read only: true"]

        # pub: the QoS options took effect (a volatile publisher never matches the latched probe)
        assert pub_qos.returncode == 0, pub_qos.stdout + pub_qos.stderr
        assert "publisher: beginning loop" in pub_qos.stdout
        assert "publishing #1: std_msgs.msg.String(data='kept')" in pub_qos.stdout
        assert pub_times.returncode == 0 and pub_times.stdout.count("publishing #") == 1  # -p 3: every 3rd
        assert wait_for(lambda: latched and len(counted) >= 3, timeout_s=30.0)
        assert latched[0].data == "kept" and [m.data for m in counted] == ["n", "n", "n"]

        # param set out of range: refused by rclpy's own range check
        refused = ros2("param", "set", "/plant", "node.lockstep_resend_timeout_s", str(rng.to_value * 10))
        assert refused.returncode == 2 and "out of range" in refused.stderr, refused.stderr

        # param load: each parameter's result, ros2param's wording
        f = tmp_path / "load.yaml"
        f.write_text("/plant:\n  ros__parameters:\n    drive:\n      watchdog_cycles: 50\n"
                     "    motor:\n      velocity_limit_rad_s: 100.0\n")
        loaded = ros2("param", "load", "/plant", str(f))
        assert loaded.returncode == 2  # one value refused (ros2param exits 0)
        assert "Set parameter drive.watchdog_cycles successful" in loaded.stdout.splitlines()
        assert loaded.stderr.strip() == ("Set parameter motor.velocity_limit_rad_s failed: Trying to set a "
                                         "read-only parameter: motor.velocity_limit_rad_s.")
        assert plant.drive.params.watchdog_cycles == 50
        before = {n: p.value for n, p in plant.get_parameters_by_prefix("").items()}

        # pub into the contract: one command for the pending cycle 0 makes the lock-step plant step
        cmd = ros2("topic", "pub", "--once", fq(topics.COMMAND), "sensor_msgs/msg/JointState",
                   "{header: {stamp: {sec: 0, nanosec: 0}}, name: [motor], velocity: [0.0]}")
        assert cmd.returncode == 0, cmd.stderr
        assert wait_for(lambda: plant.plant.cycle >= 1, timeout_s=30.0)
        bad = ros2("topic", "pub", "--once", "/x", "std_msgs/msg/String", "{dat: 1}")
        assert bad.returncode == 2 and "no field 'dat'" in bad.stderr and len(bad.stderr.splitlines()) == 1

    plant.destroy_node()
    probe.destroy_node()

    # dump -> --params-file: a new plant started from the dump has the dumped values
    doc = yaml.safe_load(dump.stdout)
    assert list(doc) == ["/plant"] and doc["/plant"]["ros__parameters"]["drive"]["watchdog_cycles"] == 42
    dumped = tmp_path / "dump.yaml"
    dumped.write_text(dump.stdout)
    again = PlantNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(dumped)])
    try:
        after = {n: p.value for n, p in again.get_parameters_by_prefix("").items()}
    finally:
        again.destroy_node()
    before["drive.watchdog_cycles"] = 42  # the value at dump time (param load set 50 afterwards)
    assert {k: list(v) if hasattr(v, "tolist") or isinstance(v, list) else v for k, v in after.items()} == \
        {k: list(v) if hasattr(v, "tolist") or isinstance(v, list) else v for k, v in before.items()}

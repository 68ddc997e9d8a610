"""``ros2 launch``: the XML parser against hand-checked plans, one-line errors, and the
two launch files of jlo_controller started by the front as a subprocess.

The bilateral test brings up two complete stacks under /left and /right and checks that each loop
closes on its own (drive enabled, commands answering states), that no endpoint of one stack is on
a topic of the other, that a switch on /left changes only the left controller, and that SIGINT
stops everything with exit code 0.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from jlo_msgs_py.launchfile import parser as lp
from rosutil import REPO, make_executor, ros_env, run_cli, shm_ports, spin_until

from jlo_msgs_py import topics

LAUNCH_DIR = REPO / "jlo_controller" / "launch"
SHARES = {"jlo_sim": str(REPO / "jlo_sim" / "jlo_sim"), "jlo_controller": str(REPO / "jlo_controller")}


def find_share(pkg: str) -> str:
    # the source tree stands in for the install tree: share/jlo_sim/config = jlo_sim/jlo_sim/config,
    # share/jlo_controller/launch = jlo_controller/launch
    if pkg not in SHARES:
        raise LookupError(f"package '{pkg}' not found")
    return SHARES[pkg]


# ---- the parser --------------------------------------------------------------------------------
def test_bilateral_plan_is_two_namespaced_stacks_with_one_clock() -> None:
    plan = lp.parse(LAUNCH_DIR / "bilateral.launch.xml", find_share=find_share)
    names = [n.full_name for n in plan.nodes]
    stack = ["plant", "reference", "pd_star", "feedback_linearizing", "jlo_manager"]
    assert names == [f"/left/{s}" for s in stack] + [f"/right/{s}" for s in stack]
    assert [n.label for n in plan.nodes][:2] == ["left/plant", "left/reference"]
    plants = {n.namespace: n for n in plan.nodes if n.exec == "plant"}
    assert plants["/left"].ros_args == ("-r", "__node:=plant", "-r", "__ns:=/left", "--params-file",
                                        str(REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml"),
                                        "-p", "use_sim_time:=true", "-p", "node.publish_clock:=true")
    assert plants["/right"].ros_args[-1] == "node.publish_clock:=false"
    managers = [n for n in plan.nodes if n.exec == "manager"]
    assert all("initial_controller:=pd_star" in m.ros_args for m in managers)
    assert all("use_sim_time:=true" in n.ros_args for n in plan.nodes)  # one time base: the left plant's /clock
    assert [a.name for a in plan.arguments] == ["left_controller", "right_controller", "plant_params",
                                                "reference_shape", "use_sim_time", "foxglove", "foxglove_port"]
    assert all(n.required for n in plan.nodes)  # one node's exit stops both stacks


CONTROLLERS = ["pd_star", "feedback_linearizing", "preview"]


@pytest.mark.parametrize(("name", "arg"), [("stack.launch.xml", "controller"),
                                           ("bilateral.launch.xml", "left_controller"),
                                           ("bilateral.launch.xml", "right_controller")])
def test_an_unknown_controller_is_refused_before_anything_starts(name: str, arg: str) -> None:
    declared = {a.name: a for a in lp.parse(LAUNCH_DIR / name, find_share=find_share).arguments}
    assert list(declared[arg].choices) == CONTROLLERS
    for c in CONTROLLERS:
        assert lp.parse(LAUNCH_DIR / name, {arg: c}, find_share=find_share).nodes
    with pytest.raises(lp.LaunchError) as info:
        lp.parse(LAUNCH_DIR / name, {arg: "lqr"}, find_share=find_share)
    # launch's own wording (DeclareLaunchArgument with choices), after the file and line
    assert str(info.value).endswith(f'Argument "{arg}" provided value "lqr" is not valid. Valid options are: '
                                    f"{CONTROLLERS}"), str(info.value)


def test_show_args_words_choices_as_launch(tmp_path: Path) -> None:
    from jlo_msgs_py.cli.launch import show_args

    f = tmp_path / "choices.launch.xml"
    f.write_text('<launch>\n  <arg name="a" default="x" description="pick">\n    <choice value="x"/>\n'
                 '    <choice value="y"/>\n  </arg>\n  <arg name="b" default="x">\n    <choice value="x"/>\n'
                 '  </arg>\n  <arg name="c" default="1" description="done."/>\n</launch>\n')
    lines = show_args(lp.parse(f, find_share=find_share)).splitlines()
    assert lines[3] == "        pick. Valid choices are: ['x', 'y']"
    assert lines[7] == "        One of: ['x']"
    assert lines[11] == "        done."


def test_stack_plan_without_namespace_and_with_arguments() -> None:
    plan = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"controller": "feedback_linearizing",
                                                      "reference_shape": "step"}, find_share=find_share)
    assert [n.full_name for n in plan.nodes] == ["/plant", "/reference", "/pd_star", "/feedback_linearizing",
                                                 "/jlo_manager"]
    assert all("-r" in n.ros_args and not any(a.startswith("__ns") for a in n.ros_args) for n in plan.nodes)
    assert "shape:=step" in plan.nodes[1].ros_args
    assert "initial_controller:=feedback_linearizing" in plan.nodes[4].ros_args
    assert all(n.required for n in plan.nodes)  # on_exit="shutdown": a stack lacking one does not work
    nested = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"namespace": "/robot/left"}, find_share=find_share)
    assert {n.namespace for n in nested.nodes} == {"/robot/left"}


def test_stack_plan_with_the_preview_controller_publishes_the_horizon() -> None:
    plan = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"controller": "preview"}, find_share=find_share)
    by_name = {n.full_name: n for n in plan.nodes}
    assert list(by_name) == ["/plant", "/reference", "/pd_star", "/feedback_linearizing", "/preview",
                             "/jlo_manager"]
    assert by_name["/preview"].exec == "preview" and "node.autostart:=inactive" in by_name["/preview"].ros_args
    assert "node.horizon_cycles:=250" in by_name["/reference"].ros_args
    manager = by_name["/jlo_manager"].ros_args
    assert "controllers:=[pd_star, feedback_linearizing, preview]" in manager
    assert "initial_controller:=preview" in manager
    plain = lp.parse(LAUNCH_DIR / "stack.launch.xml", find_share=find_share)
    assert "/preview" not in [n.full_name for n in plain.nodes]
    assert "node.horizon_cycles:=0" in plain.nodes[1].ros_args


def test_foxglove_true_adds_one_bridge_per_launch() -> None:
    stack = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"namespace": "left", "foxglove": "true"},
                     find_share=find_share)
    bridges = [n for n in stack.nodes if n.exec == "foxglove_bridge"]
    assert [(b.pkg, b.full_name) for b in bridges] == [("jlo_msgs_py", "/left/foxglove_bridge")]
    assert "use_sim_time:=true" in bridges[0].ros_args and "port:=8765" in bridges[0].ros_args
    both = lp.parse(LAUNCH_DIR / "bilateral.launch.xml", {"foxglove": "true"}, find_share=find_share)
    assert [n.full_name for n in both.nodes if n.exec == "foxglove_bridge"] == ["/foxglove_bridge"]  # sees both
    assert not [n for n in lp.parse(LAUNCH_DIR / "stack.launch.xml", find_share=find_share).nodes
                if n.exec == "foxglove_bridge"]
    assert not bridges[0].required  # the live view is not part of the loop


def test_if_unless_and_equals(tmp_path: Path) -> None:
    f = tmp_path / "cond.launch.xml"
    f.write_text('<launch>\n  <arg name="c" default="a"/>\n  <let name="x" value="0"/>\n'
                 '  <let name="x" value="1" if="$(equals $(var c) b)"/>\n'
                 '  <node pkg="p" exec="e" name="n$(var x)"/>\n'
                 '  <node pkg="p" exec="e" name="only_b" if="$(equals $(var c) b)"/>\n'
                 '  <group unless="$(not-equals $(var c) b)">\n    <node pkg="p" exec="e" name="g"/>\n  </group>\n'
                 '  <node pkg="p" exec="e" name="bad" if="$(var c)"/>\n</launch>\n')
    with pytest.raises(lp.LaunchError, match=r"cond.launch.xml:10: if='a' must be true, false, 1 or 0"):
        lp.parse(f, find_share=find_share)
    f.write_text(f.read_text().replace('if="$(var c)"', 'unless="1"'))
    assert [n.full_name for n in lp.parse(f, find_share=find_share).nodes] == ["/n0"]
    assert [n.full_name for n in lp.parse(f, {"c": "b"}, find_share=find_share).nodes] == ["/n1", "/only_b", "/g"]


@pytest.mark.parametrize(("current", "pushed", "result"), [
    ("/", "", "/"), ("/", "left", "/left"), ("/outer", "left", "/outer/left"), ("/outer", "/left", "/left"),
    ("/", "left/", "/left"), ("/a", "b/c", "/a/b/c")])
def test_push_ros_namespace_rule(current: str, pushed: str, result: str) -> None:
    assert lp.push_namespace(current, pushed) == result


def test_substitutions_nest_and_groups_scope(tmp_path: Path) -> None:
    inner = tmp_path / "inner.launch.xml"
    inner.write_text('<launch>\n  <arg name="who" default="x"/>\n'
                     '  <node pkg="p" exec="e" name="$(var who)" args="--flag \'two words\'"/>\n</launch>\n')
    top = tmp_path / "top.launch.xml"
    top.write_text('<launch>\n  <let name="pkg" value="jlo_sim"/>\n  <let name="n" value="a"/>\n'
                   '  <group>\n    <let name="n" value="b"/>\n    <push-ros-namespace namespace="g"/>\n'
                   '    <node pkg="p" exec="e" name="$(var n)">\n'
                   '      <param from="$(find-pkg-share $(var pkg))/config/plant.yaml"/>\n'
                   '      <param name="k" value="$(var n)"/>\n      <remap from="jlo/state" to="/s"/>\n'
                   '    </node>\n  </group>\n  <node pkg="p" exec="e" name="$(var n)"/>\n'
                   '  <include file="inner.launch.xml">\n    <arg name="who" value="c$(var n)"/>\n  </include>\n'
                   '</launch>\n')
    plan = lp.parse(top, find_share=find_share)
    assert [n.full_name for n in plan.nodes] == ["/g/b", "/a", "/ca"]
    assert plan.nodes[0].ros_args == ("-r", "__node:=b", "-r", "__ns:=/g", "--params-file",
                                      str(REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml"),
                                      "-p", "k:=b", "-r", "jlo/state:=/s")
    assert plan.nodes[2].args == ("--flag", "two words")


@pytest.mark.parametrize(("body", "line", "words"), [
    ('<launch>\n  <node pkg="p" exec="e"/>\n  <timer period="1"/>\n</launch>\n', 3, "unknown tag <timer>"),
    ('<launch>\n\n  <node pkg="p" exec="e" respawn="true"/>\n</launch>\n', 3, "unknown attribute 'respawn'"),
    ('<launch>\n  <arg name="x"/>\n</launch>\n', 2, "required launch argument 'x'"),
    ('<launch>\n  <node pkg="p" exec="$(var nope)"/>\n</launch>\n', 2, "'nope' is not set"),
    ('<launch>\n  <node pkg="p" exec="e">\n    <param name="a"/>\n  </node>\n</launch>\n', 3, "<param> takes"),
    ('<launch>\n  <node pkg="p" exec="$(env HOME)"/>\n</launch>\n', 2, "unknown substitution $(env"),
    ('<launch>\n  <node pkg="p" exec="e">\n</launch>\n', 3, "not well-formed"),
    ('<launch>\n  <node pkg="p" exec="e" on_exit="restart"/>\n</launch>\n', 2, "only on_exit=\"shutdown\""),
    ('<launch>\n  <choice value="a"/>\n</launch>\n', 2, "<choice> cannot be inside <launch>"),
    ('<launch>\n  <arg name="x" default="b">\n    <choice value="a"/>\n  </arg>\n</launch>\n', 2,
     'Argument "x" provided value "b" is not valid'),
    ('<launch>\n  <include file="i.xml">\n    <arg name="x" value="a">\n      <choice value="a"/>\n'
     '    </arg>\n  </include>\n</launch>\n', 3, "<arg> inside <include> takes only name and value"),
])
def test_bad_files_are_one_error_naming_file_and_line(tmp_path: Path, body: str, line: int, words: str) -> None:
    f = tmp_path / "bad.launch.xml"
    f.write_text(body)
    with pytest.raises(lp.LaunchError) as info:
        lp.parse(f, find_share=find_share)
    text = str(info.value)
    assert text.startswith(f"{f}:{line}: ") and words in text and "\n" not in text, text


def test_the_front_prints_one_line_and_exits_2_for_a_bad_file(tmp_path: Path) -> None:
    f = tmp_path / "bad.launch.xml"
    f.write_text('<launch>\n  <nod pkg="jlo_sim" exec="plant"/>\n</launch>\n')
    res = run_cli(["ros2", "launch", str(f)])
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip() == f"ros2 launch: error: {f}:2: unknown tag <nod> (this front reads: arg, choice, " \
        "group, include, launch, let, node, param, push-ros-namespace, remap)"
    res = run_cli(["ros2", "launch", "jlo_controller", "nope.launch.xml"])
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "nope.launch.xml" in res.stderr
    res = run_cli(["ros2", "launch", "jlo_controller", "stack.launch.xml", "controller:=lqr"])
    assert res.returncode == 2 and res.stdout == "", res.stdout  # nothing started
    assert len(res.stderr.strip().splitlines()) == 1 and \
        'Argument "controller" provided value "lqr" is not valid' in res.stderr, res.stderr


# ---- the launch files, end to end --------------------------------------------------------------
def _launch(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, Path]:
    log = tmp_path / "launch.log"
    # output to a file, not a pipe nobody reads while the stacks run (a full pipe would stall them)
    proc = subprocess.Popen(["ros2", "launch", "jlo_controller", *args], env=ros_env(), cwd=REPO,
                            stdout=log.open("w"), stderr=subprocess.STDOUT, text=True)
    return proc, log


def _plant_yaml(tmp_path: Path, **groups: dict) -> Path:
    """The shipped plant.yaml with ``groups`` changed, and the lock-step watchdog at 30 s.

    In lock-step the plant waits for each command, and a switch makes it wait through the
    manager's service calls (the new controller's window and activation): on a loaded machine a
    loop process or that handover can stall past the watchdog's 1 s of wall time, which faults
    the drive (a scratch stress at load ~25 saw the plant's state stop for up to 1.1 s during
    switches). These tests are about launching, namespaces and switching, so, like the experiment
    runner, they give the watchdog 30 s; the watchdog has its own tests (test_plant_node,
    test_switching)."""
    params = yaml.safe_load((REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml").read_text())
    ros = params["/**/plant"]["ros__parameters"]
    for group, values in groups.items():
        ros[group].update(values)
    ros["node"]["lockstep_watchdog_timeout_s"] = 30.0
    path = tmp_path / "plant.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (the front's nodes), from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _interrupt(proc: subprocess.Popen, log: Path, ex=None) -> str:
    """SIGINT to the front, wait for it (90 s at most, then SIGKILL), SIGKILL its children left.
    ``ex``: the test's executor, spun meanwhile, so that its Watch's keep-all readers go on taking:
    readers of a test not spinning would fill and stop acknowledging, and the stopping stack's
    keep-all writers would wait on them."""
    children = _children(proc.pid)  # their own process groups: they outlive a killed front
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    if ex is not None:
        spin_until(ex, lambda: proc.poll() is not None, timeout_s=90.0)
    try:
        proc.wait(timeout=0.1 if ex is not None else 90)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    for pid in children:  # a failed run must not leave lock-step plants spinning on the machine
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return log.read_text()


class Watch:
    """Latest state/command stamps, drive state and active controller of one namespace."""

    def __init__(self, node, ns: str) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import Vector3Stamped
        from jlo_controller.ros_common import qos_profile
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        self.state_ns = self.command_ns = -1
        self.sources: set[str] = set()
        self.first_ns: dict[str, int] = {}  # per source (header.frame_id): the first and last stamp it
        self.last_ns: dict[str, int] = {}  # answered, since the Watch began or was cleared
        self.stride_s: set[float] = set()  # the plant's stride periods (jlo/gait/phase vector.z)
        self.drive = ""
        self.active = ""
        # Keep-all, as the loop's writers. They wait for every reliable reader's acknowledgements
        # (back-pressure); a reliable keep-last reader of theirs whose process was stopped for
        # ~1 s while the loop ran can stop acknowledging for good (Fast DDS 2.14), and the plant
        # then waits on it until the test's timeout. Keep-all readers heard the loop again after
        # every such stop (bench/bench_stalled_reader.py, which also shows a best-effort reader
        # going deaf). A keep-all reader takes the backlog of a switch too: sources are told
        # apart by the stamps they answer (first_ns, last_ns), not by when they arrive.
        cq = qos_profile(topics.CYCLE_PUB_QOS)
        full = lambda name: topics.resolve(name, ns)  # noqa: E731
        self._node = node
        self._subs = {
            topics.STATE: node.create_subscription(JointState, full(topics.STATE), self._on_state, cq),
            topics.COMMAND: node.create_subscription(JointState, full(topics.COMMAND), self._on_command, cq),
            topics.DRIVE_STATUS: node.create_subscription(DiagnosticStatus, full(topics.DRIVE_STATUS),
                                                          self._on_drive, qos_profile(topics.LATCHED_QOS)),
            topics.ACTIVE_CONTROLLER: node.create_subscription(String, full(topics.ACTIVE_CONTROLLER),
                                                               self._on_active, qos_profile(topics.LATCHED_QOS)),
            topics.GAIT_PHASE: node.create_subscription(Vector3Stamped, full(topics.GAIT_PHASE),
                                                        lambda m: self.stride_s.add(m.vector.z), cq),
        }

    @staticmethod
    def _ns(msg) -> int:
        return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec

    def _on_state(self, msg) -> None:
        self.state_ns = max(self.state_ns, self._ns(msg))

    def _on_command(self, msg) -> None:
        self.command_ns = max(self.command_ns, self._ns(msg))
        self.sources.add(msg.header.frame_id)
        src, ns = msg.header.frame_id, self._ns(msg)
        self.first_ns[src] = min(self.first_ns.get(src, ns), ns)
        self.last_ns[src] = max(self.last_ns.get(src, ns), ns)

    def clear_sources(self) -> None:
        self.sources.clear()
        self.first_ns.clear()
        self.last_ns.clear()

    def switched(self, old: str, new: str) -> bool:
        """Since the last clear_sources, ``new`` answered and ``old`` answered no state after the
        first that ``new`` answered (a backlog taken after the clear may hold ``old``'s last ones)."""
        return set(self.sources) <= {old, new} and new in self.first_ns and \
            self.last_ns.get(old, -1) < self.first_ns[new]

    def _on_drive(self, msg) -> None:
        self.drive = {kv.key: kv.value for kv in msg.values}.get("state", "")

    def _on_active(self, msg) -> None:
        self.active = msg.data

    def diagnose(self) -> dict:
        """What was received, and for each topic how many writers this reader has matched (DDS)
        against how many publishers the graph shows, plus the shared-memory ports this process
        listens on. A reader that got nothing from a writer it has matched was matched on both
        sides and not fed (transport); one that has not matched it never learnt of the writer
        (discovery)."""
        seen = {k: v for k, v in vars(self).items() if not k.startswith("_")}
        matched = {topic: (sub.get_publisher_count(), self._node.count_publishers(sub.topic_name))
                   for topic, sub in self._subs.items()}
        return {**seen, "matched_writers/graph_publishers": matched, "shm_ports(lock file on disk)":
                shm_ports(os.getpid())}

    def closed_since(self, command_ns: int, cycles: int = 200) -> bool:
        """The loop closed: the drive is enabled and commands answered ``cycles`` more states."""
        return self.drive == "enabled" and self.command_ns >= command_ns + cycles * 1_000_000 \
            and self.state_ns >= self.command_ns


UNKNOWN_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"  # rmw_dds_common's namespace of an endpoint whose node is unknown


def _endpoint_namespaces(node, topic: str) -> set[str]:
    infos = node.get_publishers_info_by_topic(topic) + node.get_subscriptions_info_by_topic(topic)
    return {i.node_namespace for i in infos if i.node_name != node.get_name()}


@pytest.mark.e2e
def test_bilateral_stacks_run_side_by_side_and_switch_independently(ros_context, tmp_path: Path) -> None:
    from rclpy.node import Node

    # the shipped plant.yaml with another stride: keyed /**/plant:, it applies in both namespaces
    plant_yaml = _plant_yaml(tmp_path, gait={"stride_period_s": 0.9})
    proc, log = _launch(tmp_path, "bilateral.launch.xml", f"plant_params:={plant_yaml}")
    node = Node("jlo_test_bilateral", context=ros_context)
    left, right = Watch(node, "/left"), Watch(node, "/right")
    ex = make_executor(ros_context, node)
    try:
        up = spin_until(ex, lambda: left.closed_since(0) and right.closed_since(0) and
                        left.active == right.active == "pd_star" and left.stride_s and right.stride_s,
                        timeout_s=180.0)
        assert up, (left.diagnose(), right.diagnose(), log.read_text()[-3000:])
        assert left.stride_s == right.stride_s == {0.9}
        # 1. both loops close on their own, each with its own controller
        lc, rc = left.command_ns, right.command_ns
        assert spin_until(ex, lambda: left.closed_since(lc) and right.closed_since(rc), timeout_s=60.0), \
            (lc, rc, left.diagnose(), right.diagnose(), log.read_text()[-6000:])
        assert left.sources == {"/left/pd_star"} and right.sources == {"/right/pd_star"}
        # 2. nothing crosses: every endpoint of a /left topic is a /left node, and so on
        # (Names outside /left and /right are not the stacks': the suite's DDS domain is shared
        # by the whole pytest run, and an earlier in-process test's node, e.g. /fl_ilc, can still
        # be in the graph.)
        graph = dict(node.get_topic_names_and_types())
        for side in ("left", "right"):
            for t in (topics.STATE, topics.COMMAND, topics.REFERENCE):
                assert topics.resolve(t, f"/{side}") in graph, (side, t, sorted(graph))
        sided = [name for name in graph if name.split("/")[1] in ("left", "right")]
        # An endpoint whose participant's node list has not arrived yet has no node (rmw's
        # placeholder namespace); after a stall of this process that can take a while.
        assert spin_until(ex, lambda: not any(UNKNOWN_NAMESPACE in _endpoint_namespaces(node, name)
                                              for name in sided), timeout_s=30.0), \
            {name: _endpoint_namespaces(node, name) for name in sided}
        for name in sided:
            side = name.split("/")[1]
            assert _endpoint_namespaces(node, name) <= {f"/{side}"}, (name, _endpoint_namespaces(node, name))
        clocks = node.get_publishers_info_by_topic(topics.CLOCK)
        assert [(c.node_namespace, c.node_name) for c in clocks] == [("/left", "plant")]
        # 3. a switch on /left changes the left controller only
        res = run_cli(["ros2", "run", "jlo_controller", "switch", "feedback_linearizing", "--namespace", "/left",
                       "--timeout", "60"], timeout_s=120.0)
        assert res.returncode == 0 and "pd_star -> feedback_linearizing" in res.stdout, (res.stdout, res.stderr)
        assert spin_until(ex, lambda: left.active == "feedback_linearizing", timeout_s=30.0)
        left.clear_sources()
        right.clear_sources()
        rc = right.command_ns
        old, new = "/left/pd_star", "/left/feedback_linearizing"
        assert spin_until(ex, lambda: left.switched(old, new) and left.closed_since(left.first_ns[new])
                          and right.closed_since(rc), timeout_s=60.0), \
            (rc, left.diagnose(), right.diagnose(), log.read_text()[-6000:])
        assert right.sources == {"/right/pd_star"}
        assert right.active == "pd_star"
    finally:
        out = _interrupt(proc, log, ex)
        ex.shutdown()
        node.destroy_node()
    # 4. Ctrl-C stops all ten processes, exit code 0, output prefixed with the node names
    assert proc.returncode == 0, out[-3000:]
    assert out.count("stopped (exit code 0)") == 10, out[-3000:]
    assert "[left/plant] " in out and "[right/jlo_manager] " in out and "Traceback" not in out
    # 5. a healthy start, run, switch and stop log nothing above INFO
    assert not _above_info(out), _above_info(out)


def _above_info(log: str) -> list[str]:
    return [line for line in log.splitlines() if "[WARN]" in line or "[ERROR]" in line or "[FATAL]" in line]


def _alive(pid: int) -> bool:
    """``pid`` exists and is not a zombie (an orphan's zombie waits for whoever reaps for pid 1)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.e2e
def test_a_required_node_that_exits_ends_the_launch_with_an_error(tmp_path: Path) -> None:
    """The reference refuses its shape (exit 2): the front says which node and why it stops,
    stops the other four and exits 1, instead of leaving a stack without its reference."""
    proc, log = _launch(tmp_path, "stack.launch.xml", "reference_shape:=bogus")
    try:
        proc.wait(timeout=120)
    finally:
        out = _interrupt(proc, log)
    started = [int(line.rsplit("pid ", 1)[1].rstrip(")")) for line in out.splitlines()
               if line.startswith("[launch] started ")]
    assert len(started) == 5, out
    assert proc.returncode == 1, out
    lines = out.splitlines()
    died = lines.index(f"[launch] /reference: process died with exit code 2 (pid {started[1]})")
    line = lp.parse(LAUNCH_DIR / "stack.launch.xml", find_share=find_share).nodes[1].source.rsplit(":", 1)[1]
    said = [i for i, text in enumerate(lines) if text.startswith('[launch] /reference is required (on_exit="shutdown"')]
    assert len(said) == 1 and said[0] > died, out
    assert lines[said[0]].endswith(f"stack.launch.xml:{line}): stopping the launch"), out
    assert "[reference] reference: error: parameter 'shape' = 'bogus' is not valid" in out
    for name in ("/plant", "/pd_star", "/feedback_linearizing", "/jlo_manager"):
        assert f"[launch] {name}: stopped (exit code 0)" in lines, out
    assert not any(_alive(pid) for pid in started)


@pytest.mark.e2e
def test_stack_launch_file_without_namespace_runs_and_its_nodes_end_when_the_front_is_killed(
        ros_context, tmp_path: Path) -> None:
    """The stack launch file closes the loop; a front SIGKILLed (no handler runs) takes its five
    nodes with it (child_guard: each gets SIGTERM, which stops it as Ctrl-C does) instead of
    leaving a plant spinning with ppid 1. The Ctrl-C path is the bilateral test's."""
    from rclpy.node import Node

    proc, log = _launch(tmp_path, "stack.launch.xml", "controller:=feedback_linearizing",
                        f"plant_params:={_plant_yaml(tmp_path)}")
    node = Node("jlo_test_stack", context=ros_context)
    watch = Watch(node, "/")
    ex = make_executor(ros_context, node)
    children: list[int] = []
    try:
        up = spin_until(ex, lambda: watch.closed_since(0) and watch.active == "feedback_linearizing",
                        timeout_s=120.0)
        assert up, (watch.diagnose(), log.read_text()[-3000:])
        assert watch.sources == {"/feedback_linearizing"}
        children = _children(proc.pid)
        assert len(children) == 5, (children, log.read_text()[-3000:])
        assert not _above_info(log.read_text()), log.read_text()  # a healthy start: nothing above INFO
        proc.kill()
        proc.wait()
        gone = spin_until(ex, lambda: not any(_alive(pid) for pid in children), timeout_s=60.0)
        assert gone, [pid for pid in children if _alive(pid)]
    finally:
        _interrupt(proc, log, ex)
        for pid in children:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        ex.shutdown()
        node.destroy_node()

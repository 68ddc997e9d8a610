"""``ros2 launch`` end to end: the launch files of jlo_controller started by the front as a subprocess.

The bilateral test brings up two complete stacks under /left and /right and checks that each loop
closes on its own (drive enabled, commands answering states), that no endpoint of one stack is on
a topic of the other, that a switch on /left changes only the left controller, and that SIGINT
stops everything with exit code 0. The stack test kills the front (no handler runs) and checks that
its nodes end; a required node that exits ends the launch with an error.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from jlo_msgs_py.launchfile import parser as lp
from rosutil import REPO, find_share, make_executor, ros_env, run_cli, shm_ports, spin_until

from jlo_msgs_py import topics

LAUNCH_DIR = REPO / "jlo_controller" / "launch"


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


def test_a_node_that_does_not_stop_gets_its_stacks_printed_before_it_is_killed(tmp_path: Path, monkeypatch) -> None:
    """The front's SIGTERM to a jlo node still running after the SIGINT grace comes with the
    signal layer's stack dump (termination.DUMP_STACKS): the launch log says where it hung. The
    node here is a jlo console script that ignores the stop request inside its hold()."""
    import io

    from jlo_msgs_py.launchfile import runner as launch_runner
    from jlo_msgs_py.launchfile.parser import LaunchPlan, NodeSpec

    script = tmp_path / "stuck_node"
    script.write_text(f"#!{sys.executable}\nimport sys\nfrom jlo_msgs_py import termination\n"
                      "import time\n\n\ndef stuck() -> int:\n    with termination.hold():\n"
                      "        print('holding', flush=True)\n        while True:\n            time.sleep(3600)\n\n\n"
                      "sys.exit(termination.run_entry_point(stuck, (), {}, termination.STOPPED))\n")
    script.chmod(0o755)
    monkeypatch.setattr(launch_runner, "STOP_GRACE_S", 2.0)
    monkeypatch.setattr(launch_runner, "KILL_GRACE_S", 2.0)
    spec = NodeSpec(pkg="jlo_controller", exec="reference", name="stuck", namespace="/", args=(), ros_args=(),
                    source="test")
    class Log(io.StringIO):
        holding = threading.Event()

        def write(self, text: str) -> int:
            if "holding" in text:
                self.holding.set()
            return super().write(text)

    out = Log()
    run = launch_runner.Runner(LaunchPlan((spec,), (), ()), out=out)
    run.commands = [[str(script)]]
    run.start()
    assert out.holding.wait(timeout=60.0), out.getvalue()  # it is inside its hold(): SIGINT only asks
    run.stop_all()
    log = out.getvalue()
    assert "sending SIGTERM (its threads' stacks follow" in log, log
    assert "most recent call first" in log and "in stuck" in log, log  # its main thread, in the script's loop
    assert "sending SIGKILL" in log and "stopped (exit code -9)" in log, log

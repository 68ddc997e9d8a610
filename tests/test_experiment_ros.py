"""Experiments through the real node graph: ``ros2 run jlo_controller experiment`` as a subprocess
starts plant, reference, controllers (and the manager) as processes in lock-step, records a bag
per run, scores the runs from the bags, and must agree exactly with the offline core."""

from __future__ import annotations

import json
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from jlo_controller.experiments import bagtrace
from jlo_controller.experiments.errors import IncompleteRecordingError, RunError
from jlo_controller.experiments.ros_context import runner_context
from jlo_controller.experiments.scenario import scenario_path
from jlo_msgs_py.bag import BagReader
from rosutil import REPO, VENV_BIN, ros_env

from jlo_msgs_py import termination
from jlo_msgs_py import topics as T

SCENARIOS = ("pulses", "step_1nm", "switch_walking")
# Each run as short as its assertions allow (every ROS run costs start-up plus its cycles in
# lock-step): pulses: the first pulse (0.5-0.6 s) and its tail, with the wearer's disturbance
# before and after it (FL+FF's RMSE between pulses is 0.27-0.33 of FL's over 0.7-1.5 s, offline);
# step_1nm: its own short run (the step at 0.1 s and the 0.45 s window after it); switch_walking:
# the switch at 0.75 s, as in the full scenario between two pulses (after the first one's tail).
SHORT_S = {"pulses": 1.0, "step_1nm": 0.6, "switch_walking": 1.0}
SWITCH_AT_S = 0.75
SEPARATE_REFERENCE = ("step_1nm",)


# The checked-in scenarios, with only the controllers each assertion needs (the suite must stay
# fast: every ROS run starts three or four Python processes).
KEEP = {"pulses": ("FL", "FL+FF"), "step_1nm": ("FL",), "switch_walking": ("PD*", "FL+FF")}
REALISTIC = "FL+FF"  # the one controller of pulses run with realistic sensing too


@pytest.fixture(scope="module")
def ros_results(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("experiment")
    files = []
    for name in SCENARIOS:
        doc = yaml.safe_load(scenario_path(name).read_text())
        doc["controllers"] = [c for c in doc["controllers"] if c["label"] in KEEP[name]]
        doc["thesis"] = {k: v for k, v in doc.get("thesis", {}).items() if k in KEEP[name]}
        doc["short_duration_s"] = SHORT_S[name]
        if "switch" in doc:
            doc["switch"]["short_at_s"] = SWITCH_AT_S
        # the reference node in the first controller's process (the default), and for step_1nm in
        # its own process: both graphs must give the offline numbers
        doc["compose_reference"] = name not in SEPARATE_REFERENCE
        variants = [("", doc)]
        if "realistic" in doc.get("sensing", ()):
            # realistic sensing through the graph too, on the controller with the most on its path
            # (FL+FF: the encoder-based slack detection and the loadcell offset it learns)
            realistic = dict(doc, sensing=["realistic"], controllers=[c for c in doc["controllers"]
                                                                      if c["label"] == REALISTIC])
            realistic["thesis"] = {k: v for k, v in doc["thesis"].items() if k == REALISTIC}
            variants = [("", dict(doc, sensing=["ideal"])), ("_realistic", realistic)]
        for suffix, d in variants:
            path = out / f"{name}{suffix}.yaml"
            path.write_text(yaml.safe_dump(d, sort_keys=False))
            files.append(str(path))
    # watched live meanwhile: the experiment's Foxglove bridge and the official client (the runs,
    # their bags and their numbers must be the same with somebody watching). The bridge at normal
    # priority: in its default idle class it gets only the CPU other work leaves, and beside 2 CPU
    # hogs it passed 55 and 249 /jlo/state messages, or none, to the client before the first
    # scenario ended (4 runs of 5 failed; at normal priority 1 of 1 passed).
    port = _free_port()
    cmd = [str(VENV_BIN / "ros2"), "run", "jlo_controller", "experiment", *files, "--short",
           "-o", str(out), "--timeout", "120", "--foxglove", str(port),
           "--foxglove-param", "sched_idle:=false", "--foxglove-param", "nice:=0"]
    keepers = _KeeperWatch()  # the participant-keeping hidden nodes in the graph while it runs
    # The runner starts its nodes from the ament index itself, never through the `ros2` on PATH
    # (ros2cli's `ros2 run` passes no signal on to the node it starts: each run's stop waited 10 s
    # and left the node running). A `ros2` first on PATH that refuses to run shows it.
    poison = tmp_path_factory.mktemp("path")
    (poison / "ros2").write_text("#!/bin/sh\necho \"the experiment runner called ros2 $*\" >&2\nexit 97\n")
    (poison / "ros2").chmod(0o755)
    env = ros_env()
    env["PATH"] = f"{poison}{os.pathsep}{env['PATH']}"
    proc = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines: list[str] = []
    watcher: list[subprocess.Popen] = []
    live = out / "live_client.jsonl"  # a file, not a pipe: nothing blocks the client while the runs go on
    thread = threading.Thread(target=lambda: watcher.append(_watch(port, proc, live)), daemon=True)
    try:
        for line in proc.stdout:  # type: ignore[union-attr]
            lines.append(line)
            if not thread.is_alive() and not watcher and f"live view on ws://127.0.0.1:{port}" in line:
                thread.start()
        proc.wait(timeout=280)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        seen = keepers.stop()
    stdout = "".join(lines)
    assert proc.returncode == 0, stdout[-6000:]
    thread.join(timeout=60)
    assert watcher, stdout[-3000:]
    watcher[0].wait(timeout=60)
    data = json.loads((out / "results.json").read_text())
    prefix = f"{termination.ANCHOR_PREFIX}{proc.pid}_"
    return {"out": out, "stdout": stdout, "runner_keepers": sorted(n for n in seen if n.startswith(prefix)),
            "live": [json.loads(ln) for ln in live.read_text().splitlines() if ln.startswith("{")],
            "data": {s["name"]: s for s in data["scenarios"]}}


class _KeeperWatch:
    """Collects, until :meth:`stop`, the names of the hidden nodes that keep the processes'
    participants (termination.ANCHOR_PREFIX) in the test's domain; on a runner context of its own,
    which leaves the graph only once the others have (jlo_controller.experiments.ros_context)."""

    def __init__(self) -> None:
        self.rc = runner_context()
        self.seen: set[str] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="keeper-watch", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.02):  # sampling the graph, not a synchronization
            self.seen.update(n.rsplit("/", 1)[-1] for n in self.rc.others_in_graph()
                             if n.rsplit("/", 1)[-1].startswith(termination.ANCHOR_PREFIX))

    def stop(self) -> set[str]:
        self._stop.set()
        self._thread.join()
        self.rc.close()
        return self.seen


LIVE_MESSAGES = 300  # /jlo/state messages the live client keeps (a pulses run has 1250 cycles)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _watch(port: int, experiment: subprocess.Popen, events: Path) -> subprocess.Popen:
    """The official Foxglove client (tests/foxglove_client) on the experiment's live view, once the
    bridge listens: waits for /jlo/state to be advertised, subscribes, keeps LIVE_MESSAGES decoded
    messages; its events (JSON lines) go to ``events``.

    The bridge closes a topic's channel when the topic leaves its graph, as between two runs of
    an experiment (unless its own subscription keeps the topic there), and advertises the next
    run's topic on a new channel. A subscription that reaches the bridge after the channel went is
    refused ("Unknown channel ID"). The client follows the topic to its newest channel, as a viewer that
    subscribes by topic does, and keeps that channel's messages from the start, so it gets
    LIVE_MESSAGES consecutive messages of one run."""
    import socket
    import time

    subprocess.run([str(REPO / "scripts" / "foxglove_client.sh")], check=True, timeout=600)
    deadline = time.monotonic() + 120
    while experiment.poll() is None and time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.05)  # polling the condition (the bridge's port accepts), not a synchronization by time
    client = REPO / "tests" / "foxglove_client"
    plan = {"timeout_s": 120, "steps": [{"op": "channels", "topics": ["/jlo/state"], "timeout_s": 120},
                                        {"op": "subscribe", "topic": "/jlo/state", "keep": LIVE_MESSAGES,
                                         "follow": True},
                                        {"op": "messages", "topic": "/jlo/state", "timeout_s": 120}]}
    with events.open("w") as sink:
        return subprocess.Popen(["node", str(client / "client.mjs"), f"ws://127.0.0.1:{port}", json.dumps(plan)],
                                stdout=sink, text=True, cwd=client)


def _controller(scenario: dict, label: str) -> dict:
    return next(c for c in scenario["controllers"] if c["label"] == label)


@pytest.mark.e2e
def test_ros_and_offline_paths_agree_exactly(ros_results: dict) -> None:
    data = ros_results["data"]
    # pulses also runs with realistic sensing (seeded sensor noise and quantization, a wearer the
    # model does not match): the ROS graph gives the offline numbers there too
    assert set(data) == set(SCENARIOS) | {"pulses_realistic"}
    runs = 0
    for sc in data.values():
        assert sc["scored_from"] == "ros"
        for label, ag in sc["agreement"].items():
            assert ag["agree"], (sc["name"], label, ag)
            assert ag["worst"] == 0.0 and ag["cycles"] == int(SHORT_S[sc["name"].removesuffix("_realistic")] * 1000)
            runs += 1
    assert runs == 2 + 1 + 1 + 1
    assert ros_results["stdout"].count("ROS and offline paths agree: max |diff| = 0 ") >= runs
    started = [ln for ln in ros_results["stdout"].splitlines() if ": started plant, reference" in ln]
    assert len(started) == runs, started
    for ln in started:  # where the reference node ran, as the scenario asked
        assert ("'s process)" in ln) == (not any(f"] {n} /" in ln for n in SEPARATE_REFERENCE)), ln


@pytest.mark.e2e
def test_orderings_hold_when_scored_from_the_bags(ros_results: dict) -> None:
    data = ros_results["data"]
    pulses = data["pulses"]
    # The feedforward's effect (Eq. 5.3), scored from the bags: the wearer's share of the error, between
    # the pulses, drops (test_experiment_offline explains why the pulse windows are not ordered).
    ff, no_ff = (_controller(pulses, c) for c in ("FL+FF", "FL"))
    assert ff["rmse_between_pulses_nm"] < 0.5 * no_ff["rmse_between_pulses_nm"]
    fl = _controller(data["step_1nm"], "FL")
    assert 0.030 <= fl["rise_time_s"] <= 0.045  # Eq. 5.13: 35 ms; thesis ~39 ms


@pytest.mark.e2e
def test_switch_bag_has_one_command_per_cycle_and_the_event(ros_results: dict) -> None:
    sw = ros_results["data"]["switch_walking"]
    (bag,) = sw["bags"].values()
    n = int(SHORT_S["switch_walking"] * 1000)
    trace, info = bagtrace.trace_from_bag(bag, "switch", 1_000_000, n, ("PD*", "FL+FF"))
    # every cycle has a command, and every copy of a cycle's command is the same (re-answers of a
    # re-sent state): the plant never saw a gap or two different commands
    assert info["commands_per_cycle_min"] == 1
    (k,) = trace.switch_cycles
    assert int(SWITCH_AT_S * 1000) <= k < n  # the manager's announced cycle, at or after the request
    assert np.all(trace.active[:k] == 0) and np.all(trace.active[k:] == 1)
    assert sw["agreement"]["PD* -> FL+FF"]["switch_cycles_ros"] == [k]
    events = info["switch_events"]
    assert any(e["status"] == "announced" and e["from"] == "pd_star" and e["to"] == "fl_ff" for e in events)
    with BagReader(bag) as b:
        sources = set(b.topic_arrays(T.COMMAND)["header.frame_id"])
    assert sources == {"/pd_star", "/fl_ff"}


@pytest.mark.e2e
def test_one_participant_of_the_runner_serves_every_scenario_and_run(ros_results: dict) -> None:
    """The runner's participant is never destroyed in its process (jlo_controller.experiments.
    ros_context): one hidden node keeps it from the first run of the first scenario to the end."""
    runs = ros_results["stdout"].count(" cycles in ")
    assert len(ros_results["data"]) >= 3 and runs >= 4, ros_results["stdout"][-3000:]
    assert len(ros_results["runner_keepers"]) == 1, ros_results["runner_keepers"]


@pytest.mark.e2e
def test_outputs_of_the_ros_run(ros_results: dict) -> None:
    out = ros_results["out"]
    for png in ("pulses_pulses.png", "pulses_phase_average.png", "step_1nm_step.png", "switch_walking_switch.png"):
        assert (out / png).stat().st_size > 10_000
    md = (out / "results.md").read_text()
    assert "| pulses | Fig. 5.7 | FL+FF | RMSE run [Nm] |" in md and "0.6361" in md
    for label, bag in ros_results["data"]["pulses"]["bags"].items():
        with BagReader(bag) as b:
            assert b.health.closed_cleanly, label
            for topic in bagtrace.PER_CYCLE:
                assert b.topics[topic].message_count >= int(SHORT_S["pulses"] * 1000), (label, topic)


def test_bag_rows_are_refused_when_a_cycle_is_missing_or_ambiguous() -> None:
    stamps = np.array([0, 1, 1, 3]) * 1_000_000
    vals = np.array([[0.0], [1.0], [1.0], [3.0]])
    # a missing cycle is an incomplete recording (the runner repeats such a run), never a gap
    with pytest.raises(IncompleteRecordingError, match="cycle 2"):
        bagtrace._by_cycle("/jlo/state", stamps, vals, 1_000_000, 4)
    out, counts = bagtrace._by_cycle("/jlo/state", stamps, vals, 1_000_000, 2)
    assert out[:, 0].tolist() == [0.0, 1.0] and counts.tolist() == [1, 2]
    with pytest.raises(RunError, match="twice with different values"):
        bagtrace._by_cycle("/jlo/state", stamps[:3], np.array([[0.0], [1.0], [1.5]]), 1_000_000, 2)
    with pytest.raises(RunError, match="not a control-cycle stamp"):
        bagtrace._by_cycle("/jlo/state", np.array([0, 1_500_000]), vals[:2], 1_000_000, 2)


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


@pytest.mark.e2e
def test_sigterm_stops_the_runner_and_the_processes_it_started(tmp_path: Path) -> None:
    """SIGTERM to ``ros2 run jlo_controller experiment`` while its plant and controller (with the
    reference node in its process) run: the runner stops them as on Ctrl-C and exits 130. (Before
    jlo_msgs_py.termination the runner, whose rclpy context installs no signal handlers, died on
    the spot with -15 and left them running with ppid 1.)"""
    import signal
    import time

    # a run long enough (60 s of walking) that SIGTERM always finds it running
    cmd = [str(VENV_BIN / "ros2"), "run", "jlo_controller", "experiment", "step_1nm", "--short",
           "--set", "short_duration_s=60", "-o", str(tmp_path), "--timeout", "120"]
    proc = subprocess.Popen(cmd, env=ros_env(), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 240.0
        nodes: list[int] = []
        while len(nodes) < 2 and proc.poll() is None and time.monotonic() < deadline:
            # the nodes: every child but the background workers, which are forks of the runner (its
            # command line); a node's command line is its own from its start (the guard, the ros2
            # front, then the executable each exec)
            runner = _cmdline(proc.pid)
            nodes = [k for k in _children(proc.pid) if _cmdline(k) not in (runner, "")]
            try:
                proc.wait(timeout=0.2)  # returns at once if the runner exits
            except subprocess.TimeoutExpired:
                pass
        assert len(nodes) >= 2, f"the runner did not start plant and controller: {nodes}; " + (
            proc.communicate(timeout=120)[0][-3000:] if proc.poll() is not None else "")
        kids = _children(proc.pid)  # the nodes and the background worker (the offline half)
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=120)[0]
        assert proc.returncode == 130, out[-3000:]
        assert "experiment: interrupted" in out
        left = [k for k in kids if Path(f"/proc/{k}").exists()]
        assert not left, f"processes left running after the runner exited: {left}"
    finally:
        for k in kids:
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.e2e
def test_a_run_watched_live_shows_what_its_bag_recorded(ros_results: dict) -> None:
    """``experiment --foxglove``: the official client, connected while the experiment ran, decoded
    /jlo/state of a run as it happened, message for message what that run's bag holds."""
    events = ros_results["live"]
    assert events and events[-1]["event"] == "done", events[-3:]
    (got,) = [e["messages"] for e in events if e["event"] == "messages"]
    assert len(got) == LIVE_MESSAGES
    stamps = [int(m["header"]["stamp"]["sec"]) * 1_000_000_000 + int(m["header"]["stamp"]["nanosec"]) for m in got]
    assert stamps == sorted(stamps) and len(set(stamps)) >= LIVE_MESSAGES // 3, stamps[:5]  # the loop ran
    matches = []
    for sc in ros_results["data"].values():
        for label, bag in sc["bags"].items():
            with BagReader(bag) as b:
                a = b.topic_arrays(T.STATE)
            by_stamp = {int(t): i for i, t in enumerate(a.stamp_ns)}
            if not all(s in by_stamp for s in stamps):
                continue
            rows = [by_stamp[s] for s in stamps]
            if all([m["position"], m["velocity"], m["effort"]] == [a["position"][i].tolist(), a["velocity"][i].tolist(),
                                                                   a["effort"][i].tolist()]
                   for m, i in zip(got, rows, strict=True)):
                matches.append((sc["name"], label))
    assert matches, "the live messages match no run's bag"

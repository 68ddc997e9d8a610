"""The ROS path of a scenario: the real node graph in lock-step, one bag per run.

Per run the runner starts, as separate processes through ``ros2 run``, the plant (``jlo_sim
plant``, lock-step, ``node.max_cycles`` = the scenario's cycles), the controller node(s)
(``jlo_controller controller <kind>``, configured but inactive) and the reference node, by default
in the first controller's process (``--with-reference``, ``compose_reference``: one lock-step
process fewer on two cores) or as ``jlo_controller reference``, plus the manager for a
switched run. Every child is ``guarded`` (it ends when this process dies). It records every topic
of the run with the project's recorder (:class:`jlo_msgs_py.bag.recorder.Recorder`, in this
process), and only activates the first controller once the recorder holds the plant's and the
reference's cycle-0 messages, so the bag starts at cycle 0. The plant exits after the last cycle;
the runner waits until the recorder has received everything, closes the bag and reads the run back
from it (:func:`.bagtrace.trace_from_bag`). All parameters go to the nodes as params files written
from the same validated dataclasses the offline path uses.

Processes log into ``<run dir>/logs``; a process that dies, or a run that makes no progress for
``timeout_s`` of wall time, ends the run with a :class:`RunError` quoting the process's last lines.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from jlo_msgs_py.child_guard import guarded
from jlo_msgs_py.config import to_dict

from jlo_controller.cdr import stamp_ns
from jlo_controller.core import get
from jlo_msgs_py import termination
from jlo_msgs_py import topics as T

from . import offline, ros_context
from .bagtrace import PER_CYCLE, trace_from_bag
from .done_run import DoneRun, Progress, bag_text, timings_text
from .errors import IncompleteRecordingError, RunError
from .ros_calls import MANAGER_NODE, GraphCalls
from .ros_context import RunnerContext
from .ros_processes import Proc, ensure_isolated_domain, node_executable, start_foxglove_bridge, write_params
from .scenario import ControllerSpec, Scenario, slug
from .trace import RunTrace

# Everything a run publishes that the metrics or a reader of the bag could want. Not /clock: in
# lock-step every per-cycle message carries its cycle's stamp, nothing in the graph subscribes to
# /clock, and a message less per cycle matters at 1 kHz in Python (the plant's publish_clock is
# off in experiments; `ros2 bag play --clock` regenerates it from the bag).
RECORDED = (T.STATE, T.COMMAND, T.REFERENCE, T.GAIT_PHASE, T.HEEL_STRIKE, T.DRIVE_STATUS,
            T.PLANT_INTERNALS, T.DIAGNOSTICS, T.SWITCH_EVENTS, T.ACTIVE_CONTROLLER)
# The reference node publishes this many cycles ahead of the newest state, so a reference node
# that falls behind for a moment (2 shared cores) does not hold up the lock-step loop.
REFERENCE_LEAD_CYCLES = 20
# A controller that stalls (machine under load) must not trip the drive watchdog mid-experiment:
# that would stop the motor and the run would no longer be the scenario.
WATCHDOG_TIMEOUT_S = 30.0
# The plant re-sends an unanswered state after this long (its default). Under heavy load messages
# do get lost between the nodes (every stall of a 92 s run on the shared 2-core machine was a
# state re-sent, sometimes several times), and each costs this much wall time; a longer timeout
# (0.25 s was tried) only saves the rare spurious re-send and cost ~10 s per run there.
RESEND_TIMEOUT_S = 0.05
# The plant runs this many cycles past the scenario's end before it exits (they are in the bag,
# not in the scores): a DDS writer that goes away takes the samples a lagging reader has not
# fetched yet with it, so the scenario's last cycles must not be the plant's last words.
TAIL_CYCLES = 250
MATCH_MARGIN_S = 0.3  # after the recorder subscribed to /jlo/command, before the first command
# The manager puts a switch at (newest cycle it saw) + this lead; the runner asks that many cycles
# before the scenario's switch time, so the switch lands at (or a few cycles after) it.
SWITCH_LEAD_CYCLES = 50
# The runner's follow loop (see RosRun._follow): executor slice, and how often it polls the
# processes and reports progress [s].
FOLLOW_SLICE_S = 0.05
SWITCH_SLICE_S = 0.005
ALIVE_CHECK_PERIOD_S = 0.2
PROGRESS_PERIOD_S = 5.0


def node_name_for(spec: ControllerSpec) -> str:
    return spec.slug or "controller"


@dataclasses.dataclass
class RunPlan:
    """What one ROS run starts: the label, the controllers (first drives) and an optional switch."""

    label: str
    controllers: tuple[ControllerSpec, ...]
    switch_cycle: int | None = None  # first cycle of controllers[1]


def plans(scenario: Scenario) -> list[RunPlan]:
    pp = scenario.plant_params()
    if scenario.switch.enabled:
        first = scenario.controllers[0]
        second = scenario.controller(scenario.switch.to)
        return [RunPlan(f"{first.label} -> {second.label}", (first, second), offline.switch_cycle(scenario, pp))]
    return [RunPlan(c.label, (c,)) for c in scenario.controllers]


class RosRun(GraphCalls):
    """One run of the node graph (see the module docstring)."""

    recorded = RECORDED  # the topics the run's bag holds

    def __init__(self, scenario: Scenario, plan: RunPlan, run_dir: Path, progress: Progress,
                 timeout_s: float = 60.0, namespace: str = "/", context: RunnerContext | None = None) -> None:
        # ``context``: the participant the run's own nodes live on, kept by the caller from run to
        # run (:mod:`.ros_context`); None: the run takes :func:`.ros_context.runner_context`'s and
        # closes it when it ends.
        self.runner_context = context
        # The whole graph of the run (its nodes, the recorder, the runner's clients) lives in
        # this namespace; the bag holds the resolved names (/left/jlo/state ...).
        self.namespace = T.normalize_namespace(namespace)
        self.scenario = scenario
        self.plan = plan
        self.run_dir = run_dir
        self.progress = progress
        self.timeout_s = timeout_s
        self.plant_params = scenario.plant_params()
        self.n = offline.n_cycles(scenario, self.plant_params)
        self.procs: list[Proc] = []
        self.bag_dir = run_dir / "bag"
        self.log_dir = run_dir / "logs"
        self.param_dir = run_dir / "params"
        self.wall_s = 0.0
        self.timings: dict[str, float] = {}  # wall seconds of the phases of a run (reported)

    # ---- set-up ---------------------------------------------------------------------------
    def _prepare(self) -> dict[str, Path]:
        if self.run_dir.exists():
            shutil.rmtree(self.run_dir)  # the previous result of this same run (we own this folder)
        self.log_dir.mkdir(parents=True)
        self.param_dir.mkdir(parents=True)
        files = {}
        plant_values = to_dict(self.plant_params)
        plant_values["node"] = {"mode": "lockstep", "max_cycles": self.n + TAIL_CYCLES, "publish_clock": False,
                                "lockstep_watchdog_timeout_s": WATCHDOG_TIMEOUT_S,
                                "lockstep_resend_timeout_s": RESEND_TIMEOUT_S}
        files["plant"] = write_params(self.param_dir / "plant.yaml", "plant", plant_values, self.namespace)
        ref = offline.make_scenario_reference(self.scenario)
        ref_values = to_dict(ref.params)
        # The horizon only where a controller of the run plans with it (preview): for the others
        # it is a 250-sample message per cycle nobody reads (the offline path gives it only to
        # a core with ``uses_horizon`` too, so the numbers are the same either way).
        horizon = self.scenario.horizon_cycles if any(get(s.kind).uses_horizon for s in self.plan.controllers) else 0
        ref_values["node"] = {"lead_cycles": REFERENCE_LEAD_CYCLES,
                              "control_rate_hz": self.plant_params.control_rate_hz,
                              "horizon_cycles": horizon}
        files["reference"] = write_params(self.param_dir / "reference.yaml", "reference", ref_values, self.namespace)
        for spec in self.plan.controllers:
            ctrl = offline.make_controller(spec)
            values = to_dict(ctrl.params)
            values["node"] = {"autostart": "inactive", "control_rate_hz": self.plant_params.control_rate_hz}
            name = node_name_for(spec)
            files[name] = write_params(self.param_dir / f"{name}.yaml", name, values, self.namespace)
        if self.plan.switch_cycle is not None:
            files["manager"] = write_params(self.param_dir / "manager.yaml", MANAGER_NODE, {
                "controllers": [node_name_for(s) for s in self.plan.controllers],
                "initial_controller": "",  # the runner starts the first one once the bag is ready
                "switch_lead_cycles": SWITCH_LEAD_CYCLES,
                "control_rate_hz": self.plant_params.control_rate_hz}, self.namespace)
        return files

    def _start(self, name: str, pkg: str, exe: list[str], params: Path | None, node_name: str | None) -> Proc:
        cmd = [node_executable(pkg, exe[0]), *exe[1:], "--ros-args"]
        if self.namespace != "/":
            cmd += ["-r", f"__ns:={self.namespace}"]
        if params is not None:
            cmd += ["--params-file", str(params)]
        if node_name is not None:
            cmd += ["-r", f"__node:={node_name}"]
        log_path = self.log_dir / f"{name}.log"
        log = log_path.open("w")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # guarded: the node gets SIGTERM if this process dies (SIGKILL, OOM), instead of living on
        with termination.blocked_for(cmd[0]):  # a jlo executable: signals wait for its handlers
            popen = subprocess.Popen(guarded(cmd), stdout=log, stderr=subprocess.STDOUT, env=env,
                                     stdin=subprocess.DEVNULL)
        proc = Proc(name, popen, log_path, log)
        self.procs.append(proc)
        return proc

    def _check_alive(self, allow_exit: tuple[str, ...] = ()) -> None:
        termination.check()  # a Ctrl-C in the terminal stops the children too: that is no node failure
        for p in self.procs:
            if not p.alive() and p.name not in allow_exit:
                raise RunError(f"{p.name} exited with status {p.popen.returncode} during "
                               f"{self.scenario.name} / {self.plan.label}; its last output:\n{p.tail()}")

    # ---- the run --------------------------------------------------------------------------
    def execute(self, read: bool = True) -> tuple[RunTrace | None, dict[str, Any]]:
        """The run. A signal meanwhile (jlo_msgs_py.termination) ends its waits at the next turn;
        its processes are stopped in reverse start order and the bag is closed before
        ``Interrupted`` leaves this call. ``read`` False: the bag is not read back here (the trace
        is None; :meth:`read_job` reads it, e.g. in the background worker)."""
        with termination.hold():
            return self._execute(read)

    def read_job(self) -> tuple[Callable[..., tuple[RunTrace, dict[str, Any]]], tuple[Any, ...]]:
        """(function, arguments) that read this run's closed bag back, in any process."""
        labels = tuple(s.label for s in self.plan.controllers)
        return trace_from_bag, (self.bag_dir, self.plan.label, self.plant_params.control_period_ns, self.n,
                                labels if len(labels) > 1 else (), self.namespace)

    def _execute(self, read: bool = True) -> tuple[RunTrace | None, dict[str, Any]]:
        import rclpy
        from jlo_msgs_py.bag.recorder import Recorder, RecordOptions
        from rclpy.experimental import EventsExecutor

        files = self._prepare()
        runner_context = self.runner_context or ros_context.runner_context()
        ctx = runner_context.context
        rec = None
        node = ex = None
        t_start = time.monotonic()
        try:
            recorder = rec = Recorder(ctx, RecordOptions(output=self.bag_dir, topics=self.recorded,
                                                         polling_interval_s=0.05, node_name="jlo_experiment_recorder",
                                                         namespace=self.namespace))
            node = rclpy.create_node("jlo_experiment", context=ctx, start_parameter_services=False,
                                     namespace=self.namespace)
            ex = EventsExecutor(context=ctx)
            ex.add_node(recorder.node)
            ex.add_node(node)
            self.executor, self.node, self.recorder = ex, node, recorder
            self._before_start(files)

            ctrl_names = [node_name_for(s) for s in self.plan.controllers]
            # The reference node in the first controller's process (scenario.compose_reference) or
            # in its own: the same node, topics and numbers either way.
            compose = self.scenario.compose_reference
            if not compose:
                self._start("reference", "jlo_controller", ["reference"], files["reference"], "reference")
            if offline.make_scenario_reference(self.scenario).needs_phase_estimate:
                # pulses.phase_source: estimate: the reference waits for the estimator's
                # /jlo/gait/phase_estimate (default parameters, as the offline path uses)
                self._start("phase_estimator", "jlo_controller", ["phase_estimator"], None, "phase_estimator")
            self._start_plant(files)
            for i, (spec, name) in enumerate(zip(self.plan.controllers, ctrl_names, strict=True)):
                extra = [f"--with-reference={files['reference']}"] if compose and i == 0 else []
                self._start(name, "jlo_controller", ["controller", spec.kind, *extra], files[name], name)
            if self.plan.switch_cycle is not None:
                self._start("manager", "jlo_controller", ["manager"], files["manager"], MANAGER_NODE)
                ctrl_names_shown = ctrl_names + ["manager"]
            else:
                ctrl_names_shown = ctrl_names
            self.progress(f"[ros] {self.scenario.name} / {self.plan.label}: started {self.plant_started}, reference"
                          + (f" (in {ctrl_names[0]}'s process)" if compose else "")
                          + f", {', '.join(ctrl_names_shown)}")

            # 1. the recorder holds cycle 0 of the plant and the reference (re-sent until answered)
            self._spin_until(self._recorded_start, "the recorder to receive cycle 0 of the plant and the reference",
                             allow_exit=())
            self.timings["cycle_zero_s"] = time.monotonic() - t_start
            # 2. the controllers are configured (their command publishers exist) and recorded
            clients = [self._lifecycle_client(name) for name in ctrl_names]
            self._spin_until(lambda: T.COMMAND in recorder.subscribed_topics  # resolved in the namespace
                             and all(c.service_is_ready() for c in clients),
                             "the controller nodes to be configured")
            for name, cl in zip(ctrl_names, clients, strict=True):
                def inactive(client: Any = cl) -> bool:
                    return self._lifecycle_state(client) == "inactive"
                self._spin_until(inactive, f"controller '{name}' to be inactive")
            self.timings["configured_s"] = time.monotonic() - t_start
            self._spin_for(MATCH_MARGIN_S)
            # 3. go: activate the first controller; the plant steps in lock-step from now on
            if self.plan.switch_cycle is None:
                self._activate(ctrl_names[0])
            else:
                self._manager_switch(ctrl_names[0], retry_s=self.timeout_s)
            self._after_go()
            t_go = time.monotonic()
            self._follow(t_go)
            self.wall_s = time.monotonic() - t_go
            t_close = time.monotonic()
            stats = rec.close()
            rec = None
            self.timings["bag_close_s"] = time.monotonic() - t_close
            if stats.lost:
                raise IncompleteRecordingError(f"the recorder lost {stats.lost} messages ({stats.report()})")
        finally:
            t_stop = time.monotonic()
            self._before_stop()
            for p in reversed(self.procs):
                p.stop()
            self.timings["stop_s"] = time.monotonic() - t_stop
            if rec is not None:
                try:
                    rec.close()
                except Exception:  # noqa: BLE001 - the run failed already; keep the first error
                    pass
            # The run's nodes go now, the participant stays (the next run's, ros_context).
            if ex is not None:
                ex.shutdown()
            if node is not None:
                node.destroy_node()
            self.executor = self.node = None
            if runner_context is not self.runner_context:  # the run's own (held in a console script)
                runner_context.close()
        self._check_plant_exit()
        labels = tuple(s.label for s in self.plan.controllers)
        trace: RunTrace | None = None
        info: dict[str, Any] = {}
        if read:
            t_read = time.monotonic()
            trace, info = self._read_trace(labels if len(labels) > 1 else ())
            self.timings["bag_read_s"] = time.monotonic() - t_read
        info["wall_s"] = self.wall_s
        info["timings"] = dict(self.timings)
        info["setup_s"] = time.monotonic() - t_start - self.wall_s
        info["real_time_factor"] = ((self.n + TAIL_CYCLES) * self.plant_params.control_period_ns * 1e-9) / self.wall_s \
            if self.wall_s > 0 else None
        return trace, info

    # ---- what a run on another plant changes (:mod:`.ros_external`) ---------------------------
    plant_started = "plant"  # what the start line names
    drain_quiet_s = 0.3  # after the plant's last cycle: the bag is complete after this long without a message

    def _before_start(self, files: dict[str, Path]) -> None:
        """After the run's own node exists, before any process starts."""

    def _start_plant(self, files: dict[str, Path]) -> None:
        self._start("plant", "jlo_sim", ["plant"], files["plant"], "plant")

    def _recorded_start(self) -> bool:
        """The recorder holds cycle 0 of every per-cycle topic of the plant and the reference."""
        c = self.recorder.topic_counts()
        return all(c.get(t, 0) >= 2 for t in (T.STATE, T.REFERENCE)) and \
            all(c.get(t, 0) >= 1 for t in (T.GAIT_PHASE, T.PLANT_INTERNALS))

    def _after_go(self) -> None:
        """The first controller was started."""

    def _before_stop(self) -> None:
        """The run is over (or failed): before its processes are stopped."""

    def _check_plant_exit(self) -> None:
        plant_rc = next(p.popen.returncode for p in self.procs if p.name == "plant")
        if plant_rc != 0:
            raise RunError(f"the plant exited with status {plant_rc}")

    def _read_trace(self, labels: tuple[str, ...]) -> tuple[RunTrace, dict[str, Any]]:
        return trace_from_bag(self.bag_dir, self.plan.label, self.plant_params.control_period_ns, self.n,
                              labels, namespace=self.namespace)

    def _plant_cycle(self, rec: Any) -> int:
        """The cycle of the newest state the recorder got (-1 before the first)."""
        raw = rec.latest(T.STATE)
        return stamp_ns(raw) // self.plant_params.control_period_ns if raw else -1

    def _plant_finished(self) -> bool:
        """The follow loop ends: the plant exited after its last cycle."""
        return not next(p for p in self.procs if p.name == "plant").alive()

    def _plant_log(self) -> str:
        return next(p for p in self.procs if p.name == "plant").tail()

    def _drained(self) -> bool:
        """Every per-cycle topic holds a message per scored cycle."""
        c = self.recorder.topic_counts()
        return all(c.get(t, 0) >= self.n for t in PER_CYCLE)

    def _follow(self, t_go: float) -> None:
        """Spin until the plant has finished (exited), with progress lines and stall detection."""
        from rclpy.task import Future

        self._never = Future()
        rec = self.recorder
        total_s = self.n * self.plant_params.control_period_ns * 1e-9
        last_count, last_change = -1, time.monotonic()
        next_report = time.monotonic() + PROGRESS_PERIOD_S
        next_check = 0.0
        switch_cycle = self.plan.switch_cycle
        switch_pending = switch_cycle is not None
        # States recorded before the start are cycle 0 (re-sent while nobody answered); after it,
        # one state per cycle (re-sends are rare then), so this estimates the plant's cycle.
        count_at_go = self._count_at_go = rec.topic_counts().get(T.STATE, 0)
        while True:
            now = time.monotonic()
            if now >= next_check:
                # A process poll is a system call per process: a few times a second is enough.
                if self._plant_finished():
                    break
                self._check_alive(allow_exit=("plant",))
                next_check = now + ALIVE_CHECK_PERIOD_S
            # Slices short enough that a pending switch is asked for well inside its lead.
            self._spin_slice(SWITCH_SLICE_S if switch_pending else FOLLOW_SLICE_S)
            now = time.monotonic()
            count = rec.topic_counts().get(T.STATE, 0)
            # The plant's cycle from the newest state's stamp, not from the count of states: a
            # state re-sent while a command was late counts twice, and a request made early by that
            # count let the manager hand over before the scenario's cycle.
            if switch_cycle is not None and switch_pending and \
                    self._plant_cycle(rec) >= switch_cycle - SWITCH_LEAD_CYCLES:
                switch_pending = False
                target = node_name_for(self.plan.controllers[1])
                self.progress(f"[ros] {self.scenario.name}: asking the manager to switch to '{target}' "
                              f"(at cycle {self._plant_cycle(rec)}, for cycle {self.plan.switch_cycle})")
                self._manager_switch(target, retry_s=self.timeout_s)
            if count != last_count:
                last_count, last_change = count, now
            elif now - last_change > self.timeout_s:
                raise RunError(f"no progress for {self.timeout_s:g} s at cycle ~{count} of {self.n} "
                               f"({self.scenario.name} / {self.plan.label}); plant log:\n{self._plant_log()}")
            if now >= next_report:
                sim = min(max(count - count_at_go, 0), self.n) * self.plant_params.control_period_ns * 1e-9
                self.progress(f"[ros] {self.scenario.name} / {self.plan.label}: {sim:6.1f} / {total_s:g} s simulated "
                              f"({100 * sim / total_s:3.0f} %), {sim / (now - t_go):.2f}x real time")
                next_report = now + PROGRESS_PERIOD_S
        # The plant published its last cycle and exited: take in whatever is still on its way
        # (every per-cycle topic has a message per scored cycle, then 0.3 s of quiet).
        quiet_since, last_total = time.monotonic(), rec.received
        deadline = time.monotonic() + 10.0

        while (time.monotonic() - quiet_since < self.drain_quiet_s or not self._drained()) \
                and time.monotonic() < deadline:
            self._spin_slice(0.05)
            if rec.received != last_total:
                quiet_since, last_total = time.monotonic(), rec.received


_kept_domains: list[Any] = []  # a console script's reserved domain, held until the process ends


def run_scenario(scenario: Scenario, out_dir: Path, progress: Progress, timeout_s: float = 60.0,
                 namespace: str = "/", plant: str = "sim", foxglove_port: int | None = None,
                 foxglove_params: tuple[str, ...] = (), background: Any = None) -> list[DoneRun]:
    """All runs of a scenario through the node graph, one after the other.

    ``plant``: ``sim`` starts our plant per run; ``external`` runs against the plant that is
    already running (:mod:`.ros_external`). ``foxglove_port``: also run the Foxglove bridge in the
    scenario's domain (the live view; it subscribes only while a client watches, best effort, so
    the runs and their bags are the same), with the ``NAME:=VALUE`` parameters ``foxglove_params``.
    ``background`` (an enabled :class:`.background.Background`): a simulated run's bag is not read
    here; the caller hands the readings to it after the last run (:meth:`DoneRun.start_reading`),
    else each is read here, at once."""
    run_class: type[RosRun] = RosRun
    extra: Callable[[dict[str, Any]], str] = lambda _info: ""
    if plant == "external":
        from .ros_external import ExternalRun, progress_text

        run_class, extra = ExternalRun, progress_text
    defer = background is not None and background.enabled and run_class is RosRun
    domain = ensure_isolated_domain() if plant == "sim" else None  # an external plant is on the user's domain
    bridge = None
    runner_context: RunnerContext | None = None
    try:
        if foxglove_port is not None:
            bridge = start_foxglove_bridge(out_dir, foxglove_port, namespace, foxglove_params)
            progress(f"[ros] {scenario.name}: live view on ws://127.0.0.1:{foxglove_port} (Foxglove / Lichtblick, "
                     f"layout docs/foxglove/jlo.json; log {bridge.log_path})")
        done: list[DoneRun] = []
        # one participant for the scenario's runs, on its domain (ros_context)
        runner_context = ros_context.runner_context()
        for plan in plans(scenario):
            # No repeat on an incomplete bag: the plant's per-cycle topics keep every
            # sample until the recorder acknowledged it, so a missing cycle is a bug, reported
            # (IncompleteRecordingError), never hidden by running again.
            run = run_class(scenario, plan, out_dir / slug(plan.label), progress, timeout_s, namespace,
                            context=runner_context)
            trace, info = run.execute(read=not defer)
            run_info = {k: info[k] for k in ("wall_s", "timings", "setup_s", "real_time_factor")}
            text = f"{scenario.name} / {plan.label}"
            line = (f"[ros] {text}: {run.n} cycles in {info['wall_s']:.1f} s "
                    f"({info['real_time_factor']:.2f}x real time; start-up and shut-down {info['setup_s']:.1f} s: "
                    f"{timings_text(info['timings'])}), bag {run.bag_dir}")
            if defer:
                progress(line + " (read back after the last run)")
                done.append(DoneRun(plan.label, run.bag_dir, run_info, None, text, run.read_job()))
            else:
                reading: Future = Future()
                reading.set_result((trace, {k: v for k, v in info.items() if k not in run_info}))
                progress(line + f"; {bag_text(info)}" + extra(info))
                done.append(DoneRun(plan.label, run.bag_dir, run_info, reading, text))
        return done
    finally:
        if bridge is not None:
            bridge.stop()
        if runner_context is not None:
            runner_context.close()  # after the bridge: its participant leaves the graph too
        if domain is not None and not termination.in_console_script():
            domain.__exit__(None, None, None)
            os.environ.pop("ROS_DOMAIN_ID", None)
        elif domain is not None:  # a console script: its later scenarios run on it too (ros_context)
            _kept_domains.append(domain)


__all__ = ["PER_CYCLE", "RECORDED", "DoneRun", "RosRun", "RunPlan", "plans", "run_scenario"]

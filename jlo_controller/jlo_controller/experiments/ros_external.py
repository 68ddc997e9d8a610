"""A ROS run against a plant this runner does not start (``experiment ... --plant external``).

The plant is whatever publishes ``jlo/state`` in the run's namespace on the current
``ROS_DOMAIN_ID``: the hardware bridge, or our simulator started by hand (lock-step or realtime).
Everything above it starts as in a simulated run (:class:`.ros_runner.RosRun`: reference,
controllers, manager, the recorder), with these differences:

* no plant process, no isolated domain (the plant is on the user's), and the bag holds no
  simulator-only topic (``topics.SIM_ONLY``): the run is scored on what any plant publishes
  (:func:`.bagtrace.trace_from_bag` without them: the gait phase from the phase estimator core);
* before anything starts the runner waits for a ``jlo/state`` publisher and reads the plant's
  mode from its ``/diagnostics`` (``mode``: our simulator says ``lockstep`` or ``realtime``; a
  plant that does not say is taken as realtime). On a realtime plant a controller with a
  ``late_plan`` parameter (preview) gets ``fall_back``: a cycle never waits for its planner;
* the drive: a drive in fault stops the run before anything starts (reset it yourself). After the
  first controller is active the runner enables the drive (``jlo/drive/enable``) unless it is
  enabled, and disables it again when the run ends or fails, before it stops the controllers (so the
  drive's watchdog does not fault it, and the motor is stopped). The scored window is the
  scenario's cycles from the first commanded cycle after the drive reported ``enabled``; its time 0
  is that cycle (the reference runs on the plant's clock, so a scenario with events at fixed times,
  a step at 0.1 s, needs a plant that starts at cycle 0 with the run);
* a realtime plant may miss cycles, and its recorder may drop some: the trace leaves out rows
  without a state or a reference and counts them, a cycle without a command has NaN;
* nothing is compared with the offline core bit for bit (another plant gives other numbers); the
  report says so, with the offline run's RMSE beside.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import yaml

from jlo_msgs_py import topics as T

from . import offline
from .bagtrace import trace_from_bag
from .errors import RunError, ScenarioError
from .ros_runner import RECORDED, RosRun, node_name_for
from .trace import RunTrace

# The bag of an external run: everything of a simulated run but what only a simulator publishes.
EXTERNAL_RECORDED = tuple(t for t in RECORDED if t not in T.SIM_ONLY)
# After the scored window the run goes on for this many cycles (the recorder and the reference's
# lead catch up), then the drive is disabled.
EXTERNAL_TAIL_CYCLES = 50
MODE_WAIT_S = 10.0  # how long to ask for the plant's mode (parameter service, /diagnostics) before assuming realtime


def progress_text(info: dict[str, Any]) -> str:
    """What a run's last progress line adds on an external plant."""
    return (f"; external plant ({info['plant_mode']}), scored from cycle {info['first_cycle']}; cycles without a "
            f"state {info['cycles_without_state']}, without a reference {info['cycles_without_reference']}, "
            f"without a command {info['cycles_without_command']}")


def check_external(scenario: Any) -> None:
    """Refuse (one line) a scenario that needs what only our simulator has."""
    if not scenario.ros:
        raise ScenarioError(f"{scenario.name}: runs offline only (on the model); --plant external has nothing to run")
    ref = offline.make_scenario_reference(scenario)
    if ref.needs_gait_phase and not ref.needs_phase_estimate:
        raise ScenarioError(f"{scenario.name}: its pulses are triggered by the simulator's true gait phase "
                            f"({T.GAIT_PHASE}, simulator only); on an external plant use the estimate: "
                            "--set reference.pulses.phase_source=estimate")


class ExternalRun(RosRun):
    """One run of a scenario's controllers on a plant that is already running."""

    recorded = EXTERNAL_RECORDED
    plant_started = "no plant (external)"
    drain_quiet_s = 0.0  # the plant goes on publishing: the tail cycles are the margin, not a quiet time

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.plant_mode = ""
        self.drive: dict[str, str] = {}  # latest jlo/drive/status values
        self.enabled_cycle: int | None = None
        self._count_at_enable = 0
        self._enabled_by_us = False

    # ---- before anything starts -------------------------------------------------------------
    def _before_start(self, files: dict[str, Path]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

        from ..ros_common import qos_profile

        def on_status(msg: Any) -> None:
            self.drive = {kv.key: kv.value for kv in msg.values}

        def on_diag(msg: Any) -> None:
            for st in msg.status:
                for kv in st.values:
                    if kv.key == "mode" and not self.plant_mode:
                        self.plant_mode = kv.value

        self.node.create_subscription(DiagnosticStatus, T.DRIVE_STATUS, on_status,
                                      qos_profile(T.spec(T.DRIVE_STATUS).qos))
        diag = self.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, on_diag,
                                             qos_profile(T.spec(T.DIAGNOSTICS).qos))
        state = T.resolve(T.STATE, self.namespace)
        self._spin_until(lambda: self.node.count_publishers(state) > 0,
                         f"a plant publishing {state} (--plant external: start the plant or the hardware bridge "
                         "first, on this ROS_DOMAIN_ID)")
        # The drive's status (its state: a fault must be reset first) and the mode, from whichever
        # answers first: the device's get_parameters service (node.mode; the
        # plant and the ADS bridge have one) or a /diagnostics message with its "mode" value (a
        # device without a parameter service). The diagnostics come once per diagnostics period, so
        # on a loaded machine the wait alone could miss them; the service answers when asked.
        client = self._mode_client(state)
        future = None
        end = time.monotonic() + MODE_WAIT_S
        while not (self.plant_mode and self.drive) and time.monotonic() < end:  # both, or the deadline
            if future is None and client is not None and client.service_is_ready():
                from rcl_interfaces.srv import GetParameters
                future = client.call_async(GetParameters.Request(names=["node.mode"]))
            if future is not None and future.done() and not self.plant_mode:
                values = getattr(future.result(), "values", None) or []
                if values and values[0].string_value:
                    self.plant_mode = values[0].string_value
            self._spin_once()
        self.node.destroy_subscription(diag)
        if client is not None:
            self.node.destroy_client(client)
        if self.drive.get("state") == "fault":
            raise RunError(f"the drive is in fault ({self.drive.get('fault_reason', '?')}: "
                           f"{self.drive.get('fault_detail', '')}); reset it first: ros2 service call "
                           f"{T.resolve(T.SRV_DRIVE_RESET_FAULT, self.namespace)} std_srvs/srv/Trigger")
        realtime = self.plant_mode != "lockstep"
        self.progress(f"[ros] {self.scenario.name} / {self.plan.label}: external plant on {state}, mode "
                      f"{self.plant_mode or 'unknown (taken as realtime)'}, drive "
                      f"{self.drive.get('state', 'without status')}")
        if realtime:
            for spec in self.plan.controllers:
                if "late_plan" in offline.make_controller(spec).params_dict():
                    # a cycle of a plant on wall time never waits for the planner (core/preview.py)
                    path = files[node_name_for(spec)]
                    doc = yaml.safe_load(path.read_text())
                    next(iter(doc.values()))["ros__parameters"]["late_plan"] = "fall_back"
                    path.write_text(yaml.safe_dump(doc, sort_keys=False))

    def _mode_client(self, state: str) -> Any:
        """A get_parameters client of the node publishing ``state`` (None when it has no name)."""
        from rcl_interfaces.srv import GetParameters

        infos = self.node.get_publishers_info_by_topic(state)
        if not infos:
            return None
        ns = infos[0].node_namespace.rstrip("/")
        return self.node.create_client(GetParameters, f"{ns}/{infos[0].node_name}/get_parameters")

    def _start_plant(self, files: dict[str, Path]) -> None:
        pass

    def _recorded_start(self) -> bool:
        c = self.recorder.topic_counts()
        return all(c.get(t, 0) >= 1 for t in (T.STATE, T.REFERENCE))

    # ---- the drive --------------------------------------------------------------------------
    def _enable(self, on: bool) -> None:
        from std_srvs.srv import SetBool

        cl = self.node.create_client(SetBool, T.SRV_DRIVE_ENABLE)
        name = T.resolve(T.SRV_DRIVE_ENABLE, self.namespace)
        self._spin_until(cl.service_is_ready, name)
        res = self._call(cl, SetBool.Request(data=on), f"the answer of {name}")
        if on and not res.success:
            raise RunError(f"the drive refused to enable ({name}): {res.message}")

    def _after_go(self) -> None:
        if self.drive.get("state") != "enabled":
            self.progress(f"[ros] {self.scenario.name} / {self.plan.label}: enabling the drive "
                          f"({T.resolve(T.SRV_DRIVE_ENABLE, self.namespace)})")
            self._enabled_by_us = True
            self._enable(True)
        self._spin_until(lambda: self.drive.get("state") in ("enabled", "fault"), "the drive to report 'enabled'")
        if self.drive.get("state") == "fault":
            raise RunError(f"the drive faulted ({self.drive.get('fault_reason', '?')}: "
                           f"{self.drive.get('fault_detail', '')})")
        self.enabled_cycle = int(self.drive.get("cycle", "0") or 0)
        self._count_at_enable = self.recorder.topic_counts().get(T.STATE, 0)

    def _before_stop(self) -> None:
        if self.enabled_cycle is None and not self._enabled_by_us:
            return
        try:  # the motor stops, and the watchdog does not fault the drive when the controllers go
            self._enable(False)
        except Exception as exc:  # noqa: BLE001 - the run's own error (if any) is the one to report
            self.progress(f"[ros] {self.scenario.name} / {self.plan.label}: could not disable the drive: {exc}")

    # ---- following, reading -----------------------------------------------------------------
    def _plant_finished(self) -> bool:
        if self.drive.get("state") != "enabled":  # a fault, or disabled by someone else: not the scenario
            raise RunError(f"the drive left 'enabled' during the run: {self.drive.get('state')} "
                           f"({self.drive.get('fault_reason', '')}: {self.drive.get('fault_detail', '')})")
        count = self.recorder.topic_counts().get(T.STATE, 0)
        return count - self._count_at_enable >= self.n + EXTERNAL_TAIL_CYCLES

    def _plant_log(self) -> str:
        return f"    (external plant; drive {self.drive})"

    def _drained(self) -> bool:
        return True  # a plant that goes on has nothing in flight that the tail did not bring

    def _check_plant_exit(self) -> None:
        pass

    def _read_trace(self, labels: tuple[str, ...]) -> tuple[RunTrace, dict[str, Any]]:
        from jlo_msgs_py.bag import BagReader

        period = self.plant_params.control_period_ns
        assert self.enabled_cycle is not None
        with BagReader(self.bag_dir, namespace=self.namespace) as bag:
            cmd = bag.topic_arrays(T.COMMAND)
        cycles = [int(s) // period for s in cmd.stamp_ns if int(s) // period > self.enabled_cycle]
        if not cycles:
            raise RunError(f"no command after the drive was enabled at cycle {self.enabled_cycle} (bag {self.bag_dir})")
        k0 = min(cycles)
        trace, info = trace_from_bag(self.bag_dir, self.plan.label, period, self.n, labels,
                                     namespace=self.namespace, first_cycle=k0, gaps_allowed=True)
        info["first_cycle"] = k0
        info["plant_mode"] = self.plant_mode or "unknown"
        return trace, info

"""``ros2 run jlo_ident excite --experiment motor|stiffness|load|friction [options]``.

Runs one of the thesis's identification experiments (jlo_ident.core.excitation) against the
plant (or the hardware bridge) over /jlo/command in lock-step, while a bag records:

    ros2 run jlo_sim plant --ros-args -p configuration:=disconnected      # terminal 1
    ros2 run jlo_ident excite --experiment motor --record bags/motor      # terminal 2

``--record DIR`` records /jlo/state, /jlo/command, /jlo/plant/internals (the simulator's),
/jlo/device/cycle (the hardware bridge's) and /jlo/ident/experiment in this process with the bag
library's recorder and starts the experiment only once the recorder listens (nothing is lost);
without it, run ``ros2 bag record`` yourself and start it first, with ``--subscribers 2``:
``excite`` waits until /jlo/command has that many subscribers (the plant and the recorder, which
subscribes only once it sees our publisher) and their number has not changed for ``--settle-s``.

``--offline -o DIR`` runs the offline plant core instead (no ROS), from the plant file
``--plant-params`` with the experiment's set-up, and writes the same bag.

A drive that reports ``disabled`` and does not enable itself on the first command (a hardware
bridge: it starts disabled, ``drive.auto_enable`` false) is enabled by ``excite`` over
``jlo/drive/enable`` once it answers the device's states (with 0: the drive's watchdog sees
commands from the moment it is enabled); the experiment starts with the next state, and the drive
is disabled again when the experiment (and its tail) is over or fails, so that the motor stops and
the watchdog does not fault the drive. A device that is no node ``plant`` (a hardware bridge) runs
on its own clock: a state lost on a loaded machine is counted, not an error (``identify`` aligns
states and commands by stamp).

When an experiment ends nobody answers the plant any more: its drive watchdog trips and it
free-runs with the motor stopped. The next ``excite`` against the same plant refuses to start on
a faulted drive unless ``--reset-fault`` (which calls /jlo/drive/reset_fault) is given.

Before starting, the plant node's parameters (configuration, gait.mode, control_rate_hz) are
checked against what the experiment needs; a mismatch stops with an error (``--force`` runs
anyway), a publisher of /jlo/state that is not a node 'plant' (a hardware bridge) only gets a
warning. Discovery is waited for, not guessed: a plant node that is slow to appear on a loaded
machine is still checked.
User errors print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from jlo_msgs_py import termination

from .core import excitation as ex
from .errors import ExperimentError, IdentError

PROG = "excite"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        self.print_usage(sys.stderr)
        print(f"{PROG}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Run a thesis identification experiment over /jlo/command "
                "(docs/identification.md).")
    p.add_argument("--experiment", required=True, choices=ex.EXPERIMENTS)
    p.add_argument("--control-rate-hz", type=float, default=1000.0, help="the plant's control rate (default 1000)")
    p.add_argument("--levels-rpm", type=float, nargs="+", help="motor: step levels (default: 17 levels 10-7000 rpm)")
    p.add_argument("--hold-s", type=float, help="motor: step duration (Sec. 3.1: 0.2 s)")
    p.add_argument("--amplitudes", type=float, nargs="*", help="stiffness: sine amplitudes [rad/s] (0.5 1 2 5)")
    p.add_argument("--velocities", type=float, nargs="*",
                   help="stiffness/friction: constant velocities [rad/s] (thesis lists)")
    p.add_argument("--travel-rad", type=float,
                   help=f"stiffness/friction: motor travel (default {ex.DEFAULT_TRAVEL_RAD})")
    p.add_argument("--max-leg-s", type=float, help=f"stiffness/friction: longest leg (default {ex.DEFAULT_MAX_LEG_S})")
    p.add_argument("--duration-s", type=float, help=f"load: walking time (default {ex.DEFAULT_LOAD_DURATION_S})")
    p.add_argument("--tail-s", type=float, default=0.1, help="keep answering with 0 this long after the end")
    p.add_argument("--record", metavar="DIR", help="record the run into this bag directory (in-process recorder)")
    p.add_argument("--namespace", metavar="NS", default=None,
                   help="namespace of the plant's stack (e.g. /left; default: that of --ros-args -r __ns:=, else /)")
    p.add_argument("--offline", action="store_true", help="run the offline plant core, no ROS (needs -o)")
    p.add_argument("-o", "--output", metavar="DIR", help="--offline: bag directory to write")
    p.add_argument("--plant-params", metavar="FILE", help="--offline: plant params file (default: the defaults)")
    p.add_argument("--reset-fault", action="store_true",
                   help="clear a fault of the plant's drive first (the watchdog trips when the previous "
                        "experiment ends)")
    p.add_argument("--force", action="store_true", help="run even if the plant's set-up does not fit the experiment")
    p.add_argument("--subscribers", type=int, default=1, metavar="N",
                   help="before the first command, wait until /jlo/command has at least N subscribers besides "
                        "--record's own recorder: 1 for the plant, 2 with one `ros2 bag record` started before "
                        "excite (default 1)")
    p.add_argument("--settle-s", type=float, default=0.5,
                   help="before the first command, wait until the subscribers of /jlo/command (plant, "
                        "`ros2 bag record`) have not changed for this long [wall s] (default 0.5)")
    p.add_argument("--timeout-s", type=float, default=30.0,
                   help="give up when no /jlo/state arrives for this long [wall s]")
    return p


def excitation_from_args(ns: argparse.Namespace) -> ex.Excitation:
    settings: dict[str, Any] = {"control_rate_hz": ns.control_rate_hz}
    e = ns.experiment
    if e == "motor":
        if ns.levels_rpm is not None:
            settings["levels_rpm"] = ns.levels_rpm
        if ns.hold_s is not None:
            settings["hold_s"] = ns.hold_s
    if e == "stiffness":
        if ns.amplitudes is not None:
            settings["sine_amplitudes_rad_s"] = ns.amplitudes
        if ns.velocities is not None:
            settings["constant_velocities_rad_s"] = ns.velocities
    if e == "friction" and ns.velocities is not None:
        settings["velocities_rad_s"] = ns.velocities
    if e in ("stiffness", "friction"):
        if ns.travel_rad is not None:
            settings["travel_rad"] = ns.travel_rad
        if ns.max_leg_s is not None:
            settings["max_leg_s"] = ns.max_leg_s
    if e == "load" and ns.duration_s is not None:
        settings["duration_s"] = ns.duration_s
    misplaced = [name for name, val, ok in (
        ("--levels-rpm", ns.levels_rpm, e == "motor"), ("--hold-s", ns.hold_s, e == "motor"),
        ("--amplitudes", ns.amplitudes, e == "stiffness"),
        ("--velocities", ns.velocities, e in ("stiffness", "friction")),
        ("--travel-rad", ns.travel_rad, e in ("stiffness", "friction")),
        ("--max-leg-s", ns.max_leg_s, e in ("stiffness", "friction")), ("--duration-s", ns.duration_s, e == "load"))
        if val is not None and not ok]
    if misplaced:
        raise ExperimentError(f"{', '.join(misplaced)} do(es) not apply to the {e} experiment")
    return ex.build(e, **settings)


def run_offline(excitation: ex.Excitation, output: Path, plant_params: str | None) -> Path:
    """The experiment on the offline plant core; writes the bag a lock-step recording would hold."""
    from .offline import write_bag

    return write_bag(output, excitation, plant_params)


def _spin_until(executor: Any, cond: Any, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        termination.check()  # a signal: unwind (the recorder is closed on the way out)
        executor.spin_once(timeout_sec=0.01)
    return True


def wait_for_subscribers(node: Any, executor: Any, settle_s: float, timeout_s: float, minimum: int) -> int:
    """Spin until /jlo/command has at least ``minimum`` subscribers and their number has not
    changed for ``settle_s``.

    ``ros2 bag record`` subscribes to a topic only once it discovers a publisher of it, i.e. after
    this node created its own: starting at once would lose the first commands from the bag. How
    long that takes depends on the machine's load, so a user who knows how many listen says so
    (``minimum``); the settle time only catches the ones not counted. The number of matched
    subscriptions is returned (fewer than ``minimum``: not within ``timeout_s``).
    """
    pub = node.command_publisher
    deadline = time.monotonic() + max(timeout_s, settle_s)
    count = pub.get_subscription_count()
    since = time.monotonic()
    while time.monotonic() < deadline:
        termination.check()
        executor.spin_once(timeout_sec=0.02)
        now_count = pub.get_subscription_count()
        if now_count != count:
            count, since = now_count, time.monotonic()
        elif count >= minimum and time.monotonic() - since >= settle_s:
            break
    return int(count)


def check_drive(node: Any, executor: Any, reset: bool, timeout_s: float = 2.0,
                status: dict[str, str] | None = None) -> str | None:
    """Read the plant's latched /jlo/drive/status; a faulted drive (e.g. its watchdog tripped at the
    end of the previous experiment) free-runs with the motor stopped and cannot run an experiment.
    With ``reset`` the fault is cleared over /jlo/drive/reset_fault; else an error text. A plant
    without the topic is not checked. ``status`` (if given) receives the status's values."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_srvs.srv import Trigger

    from jlo_msgs_py import topics

    from .excite_node import qos_profile

    got: list[Any] = []
    sub = node.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, got.append,
                                   qos_profile(topics.LATCHED_QOS))
    try:
        if not _spin_until(executor, lambda: bool(got), timeout_s):
            print(f"{PROG}: warning: no {topics.DRIVE_STATUS} (hardware?): drive state not checked", file=sys.stderr)
            return None
        values = {kv.key: kv.value for kv in got[-1].values}
        if status is not None:
            status.update(values)
        state = values.get("state", "")
        if state != "fault":
            return None
        what = f"{values.get('fault_reason', '')}: {values.get('fault_detail', '')}".strip(": ")
        if not reset:
            return (f"the plant's drive is in fault ({what}): it free-runs with the motor stopped; "
                    "give --reset-fault to clear it (/jlo/drive/reset_fault) or restart the plant")
        client = node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
        try:
            if not _spin_until(executor, client.service_is_ready, timeout_s):
                return f"the drive is in fault and {topics.SRV_DRIVE_RESET_FAULT} is not available"
            fut = client.call_async(Trigger.Request())
            if not _spin_until(executor, fut.done, timeout_s) or fut.result() is None:
                return f"{topics.SRV_DRIVE_RESET_FAULT} did not answer"
            if not fut.result().success:
                return f"{topics.SRV_DRIVE_RESET_FAULT} refused: {fut.result().message}"
            print(f"{PROG}: drive fault ({what}) cleared: {fut.result().message}", file=sys.stderr)
        finally:
            node.destroy_client(client)
        return None
    finally:
        node.destroy_subscription(sub)


def enable_drive(node: Any, executor: Any, on: bool, timeout_s: float) -> str | None:
    """Call /jlo/drive/enable with ``on``; an error text or None."""
    from std_srvs.srv import SetBool

    from jlo_msgs_py import topics

    client = node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)
    try:
        if not _spin_until(executor, client.service_is_ready, timeout_s):
            return f"{topics.SRV_DRIVE_ENABLE} is not available"
        fut = client.call_async(SetBool.Request(data=on))
        if not _spin_until(executor, fut.done, timeout_s) or fut.result() is None:
            return f"{topics.SRV_DRIVE_ENABLE} did not answer"
        if on and not fut.result().success:
            return f"the drive refused to enable: {fut.result().message}"
        return None
    finally:
        node.destroy_client(client)


def _needs_enable(status: dict[str, str]) -> bool:
    """A drive that is disabled and does not enable itself on the first command."""
    return status.get("state") == "disabled" and status.get("auto_enable", "").lower() not in ("true", "1")


def _state_publisher_names(node: Any) -> set[str] | None:
    """Node names of the /jlo/state publishers; None while discovery has not told them yet (no
    publisher seen, or one whose node is still unknown)."""
    from jlo_msgs_py import topics

    infos = node.get_publishers_info_by_topic(topics.STATE)
    names = {i.node_name for i in infos}
    if not names or any(n.startswith("_NODE_NAME_UNKNOWN") for n in names):
        return None
    return names


def check_plant(node: Any, executor: Any, excitation: ex.Excitation, force: bool, timeout_s: float) -> str | None:
    """Compare the plant node's parameters with the experiment's set-up; an error text or None.

    Waits (up to ``timeout_s``) until discovery tells who publishes /jlo/state: the plant node's
    parameter services, or a publisher that is no node 'plant' (a hardware bridge: a warning)."""
    from rclpy.parameter_client import AsyncParameterClient

    from jlo_msgs_py import topics

    client = AsyncParameterClient(node, "plant")

    def decided() -> bool:
        if client.services_are_ready():
            return True
        names = _state_publisher_names(node)
        return names is not None and "plant" not in names

    if not _spin_until(executor, decided, timeout_s):
        if _state_publisher_names(node) is None:
            return f"nobody publishes {topics.STATE} within {timeout_s:g} s (is the plant running?)"
        return f"the node 'plant' publishes {topics.STATE} but its parameter services did not appear in {timeout_s:g} s"
    if not client.services_are_ready():
        who = ", ".join(sorted(_state_publisher_names(node) or ()))
        print(f"{PROG}: warning: {topics.STATE} comes from {who}, no node 'plant' (hardware?): set-up not checked "
              f"({excitation.experiment} needs {excitation.plant_setup})", file=sys.stderr)
        return None
    names = ["configuration", "gait.mode", "control_rate_hz"]
    fut = client.get_parameters(names)
    if not _spin_until(executor, fut.done, timeout_s) or fut.result() is None:
        print(f"{PROG}: warning: the plant did not answer the parameter request: set-up not checked", file=sys.stderr)
        return None
    from rclpy.parameter import parameter_value_to_python

    values = dict(zip(names, (parameter_value_to_python(v) for v in fut.result().values), strict=True))
    problems = []
    for key, want in excitation.plant_setup.items():
        if values.get(key) != want:
            problems.append(f"{key} is {values.get(key)!r}, the {excitation.experiment} experiment needs {want!r}")
    if excitation.experiment == "load" and values.get("gait.mode") == "locked":
        problems.append("gait.mode is 'locked', the load experiment needs gait playback")
    rate = values.get("control_rate_hz")
    if isinstance(rate, (int, float)) and abs(float(rate) - excitation.control_rate_hz) > 1e-9:
        problems.append(f"control_rate_hz is {rate}, the excitation was built for {excitation.control_rate_hz:g} "
                        "(--control-rate-hz)")
    if problems and not force:
        return ("plant set-up does not fit: " + "; ".join(problems)
                + " (restart the plant with these -p values, or --force)")
    for p in problems:
        print(f"{PROG}: warning: {p}", file=sys.stderr)
    return None


def run_ros(excitation: ex.Excitation, ns: argparse.Namespace, args: list[str]) -> int:
    import rclpy
    from rclpy.experimental import EventsExecutor

    from jlo_msgs_py import topics

    from .excite_node import ExciteNode

    try:
        termination.init_rclpy(args)
    except Exception as exc:  # malformed --ros-args
        print(f"{PROG}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    recorder = None
    node = None
    executor = EventsExecutor()
    status = 0
    enabled_by_us = False
    try:
        node = ExciteNode(excitation, tail_cycles=int(round(ns.tail_s * excitation.control_rate_hz)), start=False,
                          namespace=None if ns.namespace is None else topics.normalize_namespace(ns.namespace))
        executor.add_node(node)
        err = check_plant(node, executor, excitation, ns.force, ns.timeout_s)
        # our plant node latches its drive status: wait for it as long as for anything else; a
        # hardware bridge may have none
        drive_wait_s = ns.timeout_s if "plant" in (_state_publisher_names(node) or ()) else 2.0
        drive: dict[str, str] = {}
        err = err or check_drive(node, executor, ns.reset_fault, drive_wait_s, drive)
        if err:
            print(f"{PROG}: error: {err}", file=sys.stderr)
            return 2
        if ns.record:
            from jlo_msgs_py.bag.errors import BagError
            from jlo_msgs_py.bag.recorder import Recorder, RecordOptions

            wanted = (topics.STATE, topics.COMMAND, topics.IDENT_EXPERIMENT, topics.PLANT_INTERNALS,
                      topics.DEVICE_CYCLE)
            try:
                recorder = Recorder(rclpy.get_default_context(), RecordOptions(Path(ns.record), topics=wanted,
                                                                               namespace=node.get_namespace()))
            except BagError as exc:
                print(f"{PROG}: error: {exc}", file=sys.stderr)
                return 2
            executor.add_node(recorder.node)
            needed = (topics.STATE, topics.COMMAND, topics.IDENT_EXPERIMENT)
            if not _spin_until(executor, lambda: all(t in recorder.subscribed_topics for t in needed), ns.timeout_s):
                print(f"{PROG}: error: the recorder did not see {', '.join(needed)} within {ns.timeout_s} s "
                      "(is the plant running?)", file=sys.stderr)
                return 2
        own = 1 if recorder is not None else 0  # --record's recorder subscribes to /jlo/command too
        subs = wait_for_subscribers(node, executor, ns.settle_s, ns.timeout_s, ns.subscribers + own) - own
        if subs < ns.subscribers:
            print(f"{PROG}: error: {subs} subscriber(s) of {topics.COMMAND} within {ns.timeout_s} s, --subscribers "
                  f"asks for {ns.subscribers} (is the plant running? the recorder?)", file=sys.stderr)
            return 2
        node.tolerate_gaps = "plant" not in (_state_publisher_names(node) or ())
        if _needs_enable(drive):
            node.start(hold=True)  # commands flow (0) before the drive is enabled
            if not _spin_until(executor, lambda: node.held > 0, ns.timeout_s):
                print(f"{PROG}: error: no /jlo/state for {ns.timeout_s} s", file=sys.stderr)
                return 2
            enabled_by_us = True
            err = enable_drive(node, executor, True, ns.timeout_s)
            if err:
                print(f"{PROG}: error: {err}", file=sys.stderr)
                return 2
            print(f"{PROG}: enabled the drive ({topics.SRV_DRIVE_ENABLE}); it is disabled again at the end",
                  file=sys.stderr)
            node.release()
        else:
            node.start()
        print(f"{PROG}: {excitation.experiment} experiment, {excitation.n_cycles} cycles "
              f"({excitation.duration_s:.1f} s of plant time)", file=sys.stderr)
        last_progress = time.monotonic()
        last_answered = -1
        while termination.ok() and not node.finished and node.error is None:
            executor.spin_once(timeout_sec=0.05)
            if node.answered != last_answered:
                last_answered = node.answered
                last_progress = time.monotonic()
            elif time.monotonic() - last_progress > ns.timeout_s:
                node.error = (f"no /jlo/state for {ns.timeout_s} s (after {node.answered} cycles): is the plant "
                              "running in lock-step?")
        if node.error:
            print(f"{PROG}: error: {node.error}", file=sys.stderr)
            status = 2
        elif node.finished:
            lost = f"; {node.gaps} states never came (the device's clock went on)" if node.gaps else ""
            print(f"{PROG}: done: answered {node.answered} cycles from cycle {node.first_cycle}{lost}", file=sys.stderr)
    finally:
        if enabled_by_us and node is not None:
            node.hold()  # zeros until the drive is disabled: its watchdog sees commands to the end
            err = enable_drive(node, executor, False, 5.0)  # the motor stops; the watchdog does not trip
            if err:
                print(f"{PROG}: warning: could not disable the drive: {err}", file=sys.stderr)
        if recorder is not None:
            # let the last messages arrive, then close the bag cleanly
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                executor.spin_once(timeout_sec=0.02)
            try:
                stats = recorder.close()
                print(stats.report(), file=sys.stderr)
            except IdentError as exc:  # pragma: no cover - defensive
                print(f"{PROG}: error: {exc}", file=sys.stderr)
                status = 2
            except Exception as exc:  # RecordError
                print(f"{PROG}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
                status = 2
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def main(argv: Sequence[str] | None = None) -> int:
    full = list(sys.argv if argv is None else [sys.argv[0], *argv])
    try:
        from rclpy.utilities import remove_ros_args

        user = remove_ros_args(full)[1:]
    except Exception as exc:
        from jlo_msgs_py.ros_params import rcl_args_error

        print(f"{PROG}: error: {rcl_args_error(exc, full)}", file=sys.stderr)
        return 2
    ns = build_parser().parse_args(user)
    try:
        excitation = excitation_from_args(ns)
        from jlo_msgs_py.bag.writer import check_output_path

        if ns.offline:
            if not ns.output:
                raise ExperimentError("--offline needs -o/--output DIR")
            check_output_path(Path(ns.output))  # before the simulation: one line if it cannot be written
            path = run_offline(excitation, Path(ns.output), ns.plant_params)
            print(f"{PROG}: wrote {path} ({excitation.n_cycles} cycles, {excitation.experiment})", file=sys.stderr)
            return 0
        if ns.output or ns.plant_params:
            raise ExperimentError("-o and --plant-params belong to --offline (use --record DIR with the plant node)")
        if ns.record:
            check_output_path(Path(ns.record))  # before anything is sent to the plant
        for name, value, low in (("--subscribers", ns.subscribers, 1), ("--settle-s", ns.settle_s, 0.0),
                                 ("--timeout-s", ns.timeout_s, 1e-9)):
            if not value >= low:
                raise ExperimentError(f"{name} must be >= {low:g}, got {value}")
    except IdentError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # the bag library's errors (e.g. the bag exists)
        from jlo_msgs_py.bag.errors import BagError

        if isinstance(exc, BagError):
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 2
        raise
    with termination.hold():  # a signal ends the run; the bag being recorded is closed (exit 130)
        return run_ros(excitation, ns, full)


if __name__ == "__main__":
    from .entry_points import excite

    raise SystemExit(excite())

"""The topic contract of the JLO stack: names, types, rates, QoS and field layouts.

This table is the single source of truth. The README's topic table is generated from it
(``python -m jlo_msgs_py.topics``) and a test checks that the two agree. Only common_interfaces
types are used, so any ROS 2 Jazzy tool (rosbag2, Foxglove, PlotJuggler) reads the topics.

All stamps of per-cycle topics are the cycle's time ``k * control_period`` (integer
nanoseconds, exact), so that messages belonging to one control cycle can be matched by stamp.
"""

from __future__ import annotations

from dataclasses import dataclass

# ---- names ---------------------------------------------------------------------------------
# Relative names: a node resolves them in its own namespace, so ``jlo/state`` of a
# plant started with ``-r __ns:=/left`` is ``/left/jlo/state``; without a namespace they are the
# absolute names ``/jlo/state`` ... of before. Remapping (``-r jlo/state:=/other``) works as for
# any ROS name. Only /clock is global (one simulated time per ROS graph; see ``node.publish_clock``
# of the plant). Tools that compare names as recorded in a bag (always absolute) use
# :func:`resolve` with the namespace the stack ran in (default ``/``).
STATE = "jlo/state"
COMMAND = "jlo/command"
CLOCK = "/clock"
REFERENCE = "jlo/reference"
GAIT_PHASE = "jlo/gait/phase"
HEEL_STRIKE = "jlo/gait/heel_strike"
DRIVE_STATUS = "jlo/drive/status"
PLANT_INTERNALS = "jlo/plant/internals"
DIAGNOSTICS = "diagnostics"
SWITCH_EVENTS = "jlo/controller/switch_events"
ACTIVE_CONTROLLER = "jlo/controller/active"
IDENT_EXPERIMENT = "jlo/ident/experiment"  # added by jlo_ident: which excitation a bag holds

SRV_DRIVE_ENABLE = "jlo/drive/enable"
SRV_DRIVE_RESET_FAULT = "jlo/drive/reset_fault"

# Joint names in /jlo/state and /jlo/command.
STATE_JOINT_NAMES = ("motor", "ankle")
COMMAND_JOINT_NAMES = ("motor",)
REFERENCE_JOINT_NAMES = ("spring_torque",)

# Column names of /jlo/plant/internals (std_msgs/Float64MultiArray, layout.dim[0].label holds
# them comma-separated so that a bag is self-describing).
INTERNALS_FIELDS = (
    "cycle",
    "motor_velocity_command_applied_rad_s",
    "motor_acceleration_rad_s2",
    "motor_current_a",
    "motor_torque_nm",
    "spring_torque_motor_side_nm",
    "spring_torque_load_side_nm",
    "moment_arm_m",
    "friction_force_n",
    "gait_phase",
    "limit_flags",
)

# Bits of ``limit_flags``: acceleration, velocity, position and torque are set when the limit was
# active in any physics sub-step of the cycle; load_model_range when the load-side model is held at
# its validity bound at the end of the cycle.
LIMIT_ACCELERATION = 1
LIMIT_VELOCITY = 2
LIMIT_POSITION = 4
LIMIT_TORQUE = 8
LIMIT_LOAD_MODEL_RANGE = 16
LIMIT_BITS = {
    "acceleration": LIMIT_ACCELERATION,
    "velocity": LIMIT_VELOCITY,
    "position": LIMIT_POSITION,
    "torque": LIMIT_TORQUE,
    "load_model_range": LIMIT_LOAD_MODEL_RANGE,
}


@dataclass(frozen=True)
class QosSpec:
    reliability: str  # "reliable" | "best_effort"
    durability: str  # "volatile" | "transient_local"
    depth: int
    # "keep_all": the publisher keeps every sample until each matched reliable subscriber
    # acknowledged it (a publish waits when the history is full: back-pressure instead of loss);
    # "keep_all_lockstep": keep-all when the plant runs in lock-step, keep-last `depth` in realtime.
    history: str = "keep_last"

    @property
    def keep_all(self) -> bool:
        return self.history == "keep_all"


CYCLE_QOS = QosSpec("reliable", "volatile", 10)
LATCHED_QOS = QosSpec("reliable", "transient_local", 1)
EVENT_QOS = QosSpec("reliable", "transient_local", 100)
# What the per-cycle publishers of a lock-step run offer (the plant's: keep-all in
# lock-step only, so a stalled subscriber never stalls a real-time plant; the controllers' and
# the reference's: always, they cannot know the plant's mode).
PLANT_CYCLE_QOS = QosSpec("reliable", "volatile", 10, "keep_all_lockstep")
CYCLE_PUB_QOS = QosSpec("reliable", "volatile", 10, "keep_all")
# What the stack's own subscribers of the per-cycle topics read (controllers, reference, manager,
# phase estimator, excite): keep-all, in both modes. A reliable keep-last reader of a keep-all
# writer can go deaf for good once its process was stopped about a second while the loop ran, and
# the loop's back-pressured writers then wait for it forever (its process is alive, the lease never
# ends). Fast DDS 2.14 (the ros-jazzy wheels' 2.14.5; the same code in its master): a sample that
# reaches a keep-last reader whose history is full of newer samples (a repair of one lost while the
# process was stopped) is discarded (DataReaderHistory::received_change_keep_last, "older than
# oldest"), yet reported as stored, so the reader's change pool never gets it back; once
# resource_limits.max_samples (5000) are gone that way every later sample is rejected ("Reached
# the maximum number of samples allowed by this reader's QoS"). A keep-all reader never discards
# so (bench/bench_stalled_reader.py, bench/bench_stalled_stack.py). A keep-all reader never stalls a
# real-time plant: there the plant's writers are keep-last, which never wait for a reader. The
# plant's own reader of jlo/command stays keep-last (CYCLE_QOS): it is the loop, its writers only
# answer its states, so no flood of newer samples can build up while it is stopped.
CYCLE_SUB_QOS = QosSpec("reliable", "volatile", 10, "keep_all")


@dataclass(frozen=True)
class TopicSpec:
    name: str
    type: str  # ROS 2 type name, "pkg/msg/Type"
    rate: str
    qos: QosSpec
    publisher: str
    layout: str
    # True for what only a simulated plant knows and publishes (its true gait phase and heel
    # strikes, its model internals, its simulated clock). A plant that is not our simulator (the
    # hardware bridge) publishes none of these; every tool that reads them (the experiment runner,
    # the bag scorer, identify) works without them (:data:`SIM_ONLY`).
    sim_only: bool = False


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(STATE, "sensor_msgs/msg/JointState", "every control cycle (1 kHz)", PLANT_CYCLE_QOS, "plant",
              "header.stamp = cycle time; name [motor, ankle]; position [theta_m rad, theta_e rad]; "
              "velocity [dtheta_m rad/s, dtheta_e rad/s]; effort [tau_m Nm (motor torque), "
              "tau_s Nm (loadcell spring torque)]"),
    TopicSpec(COMMAND, "sensor_msgs/msg/JointState", "every control cycle", CYCLE_PUB_QOS, "active controller",
              "header.stamp = stamp of the jlo/state it answers; name [motor]; "
              "velocity [desired motor velocity rad/s]"),
    TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", "every control cycle (lockstep)", PLANT_CYCLE_QOS, "plant",
              "clock = simulated time of the cycle just published (only when the plant runs on sim time)",
              sim_only=True),
    TopicSpec(REFERENCE, "sensor_msgs/msg/JointState", "every control cycle", CYCLE_PUB_QOS, "reference",
              "header.stamp = cycle time it belongs to; name [spring_torque]; position [tau_s,des Nm]; "
              "velocity [d tau_s,des / dt Nm/s]"),
    TopicSpec(GAIT_PHASE, "geometry_msgs/msg/Vector3Stamped", "every control cycle", PLANT_CYCLE_QOS, "plant",
              "header.stamp = cycle time; vector.x = gait phase [0, 1) (0 = heel strike); "
              "vector.y = stride index; vector.z = stride period s (nan when the ankle is locked)", sim_only=True),
    TopicSpec(HEEL_STRIKE, "std_msgs/msg/Header", "once per stride", EVENT_QOS, "plant",
              "stamp = time of the heel strike; frame_id = stride index", sim_only=True),
    TopicSpec(DRIVE_STATUS, "diagnostic_msgs/msg/DiagnosticStatus", "on change + 1 Hz", LATCHED_QOS, "plant",
              "level OK (enabled) / WARN (disabled) / ERROR (fault); message = state and reason; "
              "values: state, fault_reason, cycle"),
    TopicSpec(PLANT_INTERNALS, "std_msgs/msg/Float64MultiArray", "every control cycle", PLANT_CYCLE_QOS, "plant",
              "data = [" + ", ".join(INTERNALS_FIELDS) + "] at the end of the cycle; "
              "layout.dim[0].label lists the names; limit_flags bits: "
              + ", ".join(f"{v}={k}" for k, v in LIMIT_BITS.items()), sim_only=True),
    TopicSpec(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "1 Hz", CYCLE_QOS, "plant, manager, preview",
              "plant: limit hits, faults, missed/late/duplicate commands, real-time factor, jitter, overruns; "
              "preview (jlo_controller/preview, also when it stops driving): plans, late_plans (run as FL+FF), "
              "horizon_missing, commands_sent, skipped_cycles"),
    TopicSpec(SWITCH_EVENTS, "diagnostic_msgs/msg/DiagnosticStatus", "per switch", EVENT_QOS, "manager",
              "name = jlo/controller/switch; values: from, to, cycle (first cycle of the new controller), "
              "stamp_ns, requested_at_cycle"),
    TopicSpec(ACTIVE_CONTROLLER, "std_msgs/msg/String", "on change", LATCHED_QOS, "manager",
              "data = name of the controller that drives jlo/command"),
)

# Added by jlo_ident: the excite node describes the experiment it runs, so that a bag
# says which experiment it holds and `identify` can regenerate the exact schedule.
TOPICS = TOPICS + (
    TopicSpec(IDENT_EXPERIMENT, "std_msgs/msg/String", "once at the start of an experiment, then 1 Hz",
              LATCHED_QOS, "jlo_ident excite",
              "data = JSON {experiment, settings (generator arguments), first_cycle, first_stamp_ns, "
              "control_period_ns, n_cycles, plant_setup}"),
)

# The controller side's own gait-phase estimate, from the ankle angle
# and velocity of jlo/state only (jlo_controller.core.phase_estimator); same layout as GAIT_PHASE. A
# per-cycle publisher of the lock-step chain (state -> estimate -> reference), so keep-all as the
# reference's.
GAIT_PHASE_ESTIMATE = "jlo/gait/phase_estimate"
TOPICS = TOPICS + (
    TopicSpec(GAIT_PHASE_ESTIMATE, "geometry_msgs/msg/Vector3Stamped", "every control cycle", CYCLE_PUB_QOS,
              "jlo_controller phase_estimator",
              "header.stamp = stamp of the jlo/state it was estimated from; vector.x = estimated gait phase "
              "[0, 1) (0 = heel strike; nan until the first push-off is seen); vector.y = estimated stride "
              "index; vector.z = estimated stride period s (nan with the phase)"),
)

# For the preview controller: the reference's future, so a controller that plans
# ahead never has to invent the reference. Published with /jlo/reference of the same cycle.
REFERENCE_HORIZON = "jlo/reference/horizon"
TOPICS = TOPICS + (
    TopicSpec(REFERENCE_HORIZON, "std_msgs/msg/Float64MultiArray", "every control cycle (when node.horizon_cycles > 0)",
              CYCLE_PUB_QOS, "reference",
              "data = [tau_s,des Nm of cycles k, k+1, ..., k+H-1] (H = the reference node's node.horizon_cycles); "
              "layout.dim[0]: label = 'stamp_ns=<stamp of cycle k>', size = H, stride = H; data[0] equals "
              "jlo/reference of cycle k"),
)

# What only a device with its own clock publishes (the hardware bridge: a PLC cycles on its own
# task clock, not the bridge's): which of the device's cycles each jlo/state holds and the
# setpoint the device's drive held while it was reached, so that a tool that needs the samples
# one per device cycle (identify) takes them on the device's clock.
DEVICE_CYCLE = "jlo/device/cycle"
DEVICE_CYCLE_FIELDS = ("cycle", "device_cycle", "device_setpoint_rad_s", "device_setpoint_cycle")
TOPICS = TOPICS + (
    TopicSpec(DEVICE_CYCLE, "std_msgs/msg/Float64MultiArray", "every control cycle", PLANT_CYCLE_QOS,
              "ads_bridge (hardware only)",
              "data = [cycle (of the jlo/state it belongs to: stamp / period), device_cycle (the PLC task's own "
              "cycle counter, unwrapped; the same twice = a PLC cycle read twice, a jump > 1 = PLC cycles never "
              "read), device_setpoint_rad_s (the velocity setpoint the PLC's drive held while that state was "
              "reached), device_setpoint_cycle (the first PLC cycle of that setpoint)]; layout.dim[0].label lists "
              "the names"),
)

SERVICES = (
    (SRV_DRIVE_ENABLE, "std_srvs/srv/SetBool", "plant", "enable (true) / disable (false) the drive"),
    (SRV_DRIVE_RESET_FAULT, "std_srvs/srv/Trigger", "plant", "clear a drive fault (drive comes back disabled "
     "unless auto_enable)"),
)


NAMESPACE_RULE = (
    "Names without a leading `/` are relative: every node resolves them in its namespace "
    "(`jlo/state` of a stack started under `/left` is `/left/jlo/state`; without a namespace it is "
    "`/jlo/state`), and `-r name:=new` remaps them as any ROS name. `/clock` is global: at most one "
    "plant publishes it (`node.publish_clock`).")


# The topics only a simulated plant publishes (TopicSpec.sim_only), as contract names.
SIM_ONLY: frozenset[str] = frozenset(t.name for t in TOPICS if t.sim_only)

SIM_ONLY_RULE = (
    "Topics whose publisher says *simulator only* come from `jlo_sim plant` alone: a plant that is "
    "not our simulator (the hardware bridge) does not publish them, and the experiment runner "
    "(`--plant external`), the bag scorer and `identify` work without them.")


def is_sim_only(name: str, namespace: str = "/") -> bool:
    """True if ``name`` (a contract name or a name resolved in ``namespace``) is a topic only a
    simulated plant publishes."""
    try:
        return spec(name, namespace).sim_only
    except KeyError:
        return False


def markdown_table() -> str:
    """The README's topic section: the namespacing rule, the topics, the services."""
    rows = [NAMESPACE_RULE, "", SIM_ONLY_RULE, "", "| topic | type | rate | QoS | publisher | layout and units |",
            "|---|---|---|---|---|---|"]
    for t in TOPICS:
        q = f"{t.qos.reliability}, {t.qos.durability}, " + {
            "keep_last": f"depth {t.qos.depth}", "keep_all": "keep-all",
            "keep_all_lockstep": f"keep-all in lockstep, depth {t.qos.depth} in realtime"}[t.qos.history]
        pub = t.publisher + (" (simulator only)" if t.sim_only else "")
        rows.append(f"| `{t.name}` | `{t.type}` | {t.rate} | {q} | {pub} | {t.layout} |")
    rows += ["", "| service | type | server | what |", "|---|---|---|---|"]
    rows += [f"| `{name}` | `{typ}` | {server} | {what} |" for name, typ, server, what in SERVICES]
    return "\n".join(rows)


def spec(name: str, namespace: str = "/") -> TopicSpec:
    """The contract row of ``name``: a constant (``jlo/state``) or a resolved name
    (``/jlo/state``, or ``/left/jlo/state`` with ``namespace="/left"``)."""
    full = resolve(name, namespace)
    for t in TOPICS:
        if resolve(t.name, namespace) == full:
            return t
    raise KeyError(name)


def normalize_namespace(namespace: str | None) -> str:
    """``None``, ``""`` and ``"/"`` -> ``"/"``; ``"left"``, ``"/left/"`` -> ``"/left"``."""
    ns = (namespace or "").strip().strip("/")
    return "/" + ns


def resolve(name: str, namespace: str | None = "/") -> str:
    """ROS 2's resolution of a (contract) name in a namespace: absolute names stay as they are,
    relative ones are put under the namespace (``resolve("jlo/state", "/left")`` ->
    ``/left/jlo/state``). No ``~`` and no remapping: for a node's own names rclpy does that."""
    if name.startswith("/"):
        return name
    ns = normalize_namespace(namespace)
    return ("" if ns == "/" else ns) + "/" + name.lstrip("/")


def in_namespace(full: str, name: str) -> bool:
    """True if the absolute ``full`` is the contract's ``name`` resolved in some namespace
    (``/jlo/state``, ``/left/jlo/state`` for ``jlo/state``)."""
    return full in (name, resolve(name)) or (not name.startswith("/") and full.endswith("/" + name))


def namespaces_of(names: object, name: str) -> list[str]:
    """The namespaces in which the relative contract ``name`` occurs among the absolute ``names``
    (``["/left", "/right"]`` for a bilateral bag and ``jlo/state``), sorted."""
    out = set()
    for full in names:  # type: ignore[attr-defined]
        if isinstance(full, str) and in_namespace(full, name):
            out.add(normalize_namespace(full[: len(full) - len(name) - 1]))
    return sorted(out)


class Names(dict):  # type: ignore[type-arg]
    """A mapping keyed by absolute (resolved) topic names whose lookups also take the contract's
    relative names, resolved in ``namespace``: ``bag.topics[topics.STATE]`` finds ``/jlo/state``
    in an un-namespaced bag and ``/left/jlo/state`` in a bag read with ``namespace="/left"``."""

    def __init__(self, data: object = (), namespace: str | None = "/") -> None:
        super().__init__(data)  # type: ignore[call-overload]
        self.namespace = normalize_namespace(namespace)

    def _key(self, key: object) -> object:
        return resolve(key, self.namespace) if isinstance(key, str) else key

    def __contains__(self, key: object) -> bool:
        return super().__contains__(self._key(key))

    def __getitem__(self, key: object) -> object:
        return super().__getitem__(self._key(key))

    def get(self, key: object, default: object = None) -> object:  # type: ignore[override]
        return super().get(self._key(key), default)


if __name__ == "__main__":  # pragma: no cover
    print(markdown_table())


def is_hidden(name: str) -> bool:
    """ROS's hidden-name rule: a topic or service with a path part that starts with '_' is
    hidden (left out of listings and of ``bag record -a`` unless asked for)."""
    return any(part.startswith("_") for part in name.split("/"))

"""Parameters of the plant node's ROS shell (``node.*``, ``drive.*``) and the one place that splits
a plant params file into them and :class:`jlo_model.params.PlantParams`
(:func:`load_config`). Part of :mod:`jlo_sim.node`, which re-exports every name."""

from __future__ import annotations

import array
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jlo_device.drive import DriveParams
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import ParameterError, load, param, read_yaml, strip_ros_params

NODE_NAME = "plant"
NODE_GROUPS = ("node", "drive")  # parameter groups of the shell; everything else is PlantParams
# Parameters rclpy manages itself; they are not ours to validate.
_ROS_MANAGED = ("use_sim_time", "start_type_description_service", "qos_overrides.")


@dataclass(frozen=True)
class NodeParams:
    """Parameters of the ROS shell (ROS parameters ``node.*``)."""

    mode: str = param("lockstep", choices=("lockstep", "realtime"),
                      doc="lockstep: step when the command for the published state arrives (deterministic); "
                          "realtime: wall-clock cycle at control_rate_hz, newest command held")
    publish_clock: bool = param(True, doc="publish /clock with the simulated time of each published cycle; /clock is "
                                "global, so with several plants in one graph only one may")
    publish_gait: bool = param(True, doc="publish /jlo/gait/phase every cycle and /jlo/gait/heel_strike")
    publish_internals: bool = param(True, doc="publish /jlo/plant/internals every cycle")
    lockstep_resend_timeout_s: float = param(0.05, lo=0.001, hi=60.0,
                                             doc="re-send the pending /jlo/state when unanswered this long "
                                                 "(wall clock) [s]")
    lockstep_watchdog_timeout_s: float = param(1.0, lo=0.01, hi=3600.0,
                                               doc="a controller silent this long (wall clock) while the drive "
                                                   "is enabled trips the drive watchdog; the plant then "
                                                   "free-runs with the motor stopped [s]")
    realtime_max_command_age_cycles: int = param(2, lo=0, hi=1000,
                                                 doc="realtime: a command up to this many cycles old is still "
                                                     "applied (counted late)")
    realtime_busy_wait_s: float = param(0.0002, lo=0.0, hi=0.01,
                                        doc="realtime: busy-wait for the last part of each cycle for a precise "
                                            "cycle start (costs that fraction of a core; the cycle's command is "
                                            "still taken in until 30 us before the deadline) [s]")
    diagnostics_period_s: float = param(1.0, lo=0.05, hi=60.0, doc="period of /diagnostics (wall clock) [s]")
    max_cycles: int = param(0, lo=0, doc="stop after this many control cycles (0 = run until shut down)")
    # Lossless observation of a lock-step run, and real-time scheduling.
    start_after_subscribers: int = param(0, lo=0, hi=1000,
                                         doc="hold cycle 0 until /jlo/state has this many matched subscribers "
                                             "(e.g. 2: a controller and a recorder started first; 0 = start at once)")
    lockstep_keep_all: bool = param(True, doc="lockstep: per-cycle topics keep every sample until each matched "
                                              "reliable subscriber acknowledged it (lossless; a publish waits "
                                              "when the history is full); false: keep-last depth 10")
    realtime_priority: int = param(50, lo=0, hi=99,
                                   doc="realtime: SCHED_FIFO priority of the plant's thread where permitted "
                                       "(0 = leave the scheduler alone); a log line says when it is not")
    realtime_cpu: int = param(-1, lo=-1, hi=1023, doc="realtime: pin the plant process to this CPU (-1 = no pinning)")
    cpu_wakeup_latency_us: int = param(0, lo=-1, hi=1_000_000,
                                       doc="the executable asks the kernel (PM QoS, /dev/cpu_dma_latency, needs root) "
                                           "to wake idle CPUs within this many us while it runs: 0 = they poll "
                                           "instead of sleeping, so the loop's every hand-over is not delayed by "
                                           "a wake-up (costs their idle time); -1 = leave the kernel's choice")

    def validate(self) -> None:
        if self.lockstep_watchdog_timeout_s <= self.lockstep_resend_timeout_s:
            raise ParameterError(
                f"parameter 'node.lockstep_watchdog_timeout_s' = {self.lockstep_watchdog_timeout_s} must be "
                f"above 'node.lockstep_resend_timeout_s' = {self.lockstep_resend_timeout_s}")


@dataclass(frozen=True)
class ShellParams:
    """The ``node`` and ``drive`` groups of plant.yaml, loaded apart from PlantParams."""

    node: NodeParams = field(default_factory=NodeParams)
    drive: DriveParams = field(default_factory=DriveParams)


def _plain(value: Any) -> Any:
    if isinstance(value, array.array):
        return list(value)
    return value


def split_parameters(flat: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Dotted ROS parameters -> (plant part, shell part ``node.*``/``drive.*``)."""
    plant: dict[str, Any] = {}
    shell: dict[str, Any] = {}
    for name, value in flat.items():
        if name.startswith(_ROS_MANAGED):
            continue
        target = shell if name.split(".", 1)[0] in NODE_GROUPS else plant
        target[name] = _plain(value)
    return plant, shell


def load_config(*sources: str | Path | Mapping[str, Any] | None, node_name: str = NODE_NAME
                ) -> tuple[PlantParams, ShellParams]:
    """Plant and shell parameters from YAML files / flat or nested mappings (later wins).

    The plant's params file holds both (the shell groups at its end); this is the one place that
    splits them, so PlantParams never sees ``node``/``drive``.
    """
    flat: dict[str, Any] = {}
    for src in sources:
        if src is None:
            continue
        data = read_yaml(src) if isinstance(src, (str, Path)) else src
        flat.update(_flatten_nested(strip_ros_params(data, node_name)))
    plant_part, shell_part = split_parameters(flat)
    return load_plant_params(plant_part, node_name=None), load(ShellParams, shell_part)


def _flatten_nested(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flatten_nested(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out

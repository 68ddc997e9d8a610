"""Parameters of ``ads_bridge``: typed, validated on load (one message naming the parameter), the
same schema as the ROS parameter descriptors. Defaults: ``jlo_hw/config/ads_bridge.yaml`` (equal to
these, tested). Pure: no rclpy."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from jlo_device.drive import DriveParams
from jlo_model.params import MotorParams, PlantParams
from jlo_msgs_py.config import ParameterError, param

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parent / "config" / "ads_bridge.yaml"
NODE_NAME = "ads_bridge"  # the node that is the plant on the graph (same topics, services and contract)

_MOTOR = MotorParams()


def net_id_bytes(net_id: str) -> bytes:
    """An AMS Net ID's six bytes; ValueError (one line) if it is not six numbers 0-255 separated by dots."""
    parts = net_id.split(".")
    if len(parts) != 6 or not all(p.isdigit() and 0 <= int(p) <= 255 for p in parts):
        raise ValueError(f"AMS Net ID {net_id!r} is not six numbers 0-255 separated by dots")
    return bytes(int(p) for p in parts)


def _check_net_id(value: str) -> bool:
    try:
        net_id_bytes(value)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class AdsParams:
    """Where the PLC is and how the link behaves (ROS parameters ``ads.*``)."""

    ams_net_id: str = param("127.0.0.1.1.1", doc="the PLC's AMS Net ID (six numbers; TwinCAT: System > Routes)")
    ip_address: str = param("127.0.0.1", doc="the PLC's IP address")
    tcp_port: int = param(48898, lo=1, hi=65535, doc="ADS TCP port of the PLC's router (48898)")
    ams_port: int = param(851, lo=1, hi=65535, doc="AMS port of the PLC runtime (851: TwinCAT 3 PLC 1)")
    symbol_map_file: str = param("", doc="symbol map YAML; '' = jlo_hw/config/symbol_map.yaml (docs/hardware.md)")
    request_timeout_s: float = param(0.05, lo=0.001, hi=5.0, doc="timeout of one ADS request [s]")
    connect_timeout_s: float = param(3.0, lo=0.0, hi=600.0,
                                     doc="at start-up, keep trying to reach the PLC this long before giving up "
                                         "(exit 2) [s]; a symbol missing or of the wrong type ends it at once")
    link_fault_cycles: int = param(3, lo=1, hi=1000,
                                   doc="this many consecutive cycles with a failed ADS request fault the drive "
                                       "(connection lost)")
    plc_heartbeat_timeout_s: float = param(0.1, lo=0.002, hi=10.0,
                                           doc="the PLC's cycle counter not advancing this long faults the drive "
                                               "(PLC task stopped) [s]")
    reconnect_backoff_s: float = param(0.1, lo=0.001, hi=60.0, doc="first wait before reconnecting [s]; doubles")
    reconnect_backoff_max_s: float = param(2.0, lo=0.001, hi=600.0, doc="longest wait between reconnects [s]")
    phase_lock: bool = param(True, doc="move the bridge's deadlines to 'read_phase_s' after the PLC's cycle "
                                       "boundary (measured from its cycle counter; docs/hardware.md): a command "
                                       "written on arrival is then applied at the PLC's next cycle")
    read_phase_s: float = param(0.0001, lo=0.0, hi=0.0004,
                                doc="the bridge reads the PLC this long after the PLC's cycle boundary [s]")
    phase_step_s: float = param(0.00002, lo=0.000001, hi=0.0001,
                                doc="the phase lock's correction of the boundary's estimate per event [s]")
    phase_probe_s: float = param(0.05, lo=0.005, hi=1.0,
                                 doc="back-to-back reads that measure the PLC's cycle boundary before the "
                                     "loop starts [s]")

    def validate(self) -> None:
        if not _check_net_id(self.ams_net_id):
            raise ParameterError(f"parameter 'ads.ams_net_id' = {self.ams_net_id!r} must be six numbers 0-255 "
                                 "separated by dots (e.g. 5.12.34.56.1.1)")
        if self.reconnect_backoff_max_s < self.reconnect_backoff_s:
            raise ParameterError(f"parameter 'ads.reconnect_backoff_max_s' = {self.reconnect_backoff_max_s} must be "
                                 f"at least 'ads.reconnect_backoff_s' = {self.reconnect_backoff_s}")


@dataclass(frozen=True)
class BridgeNodeParams:
    """The bridge's cycle (ROS parameters ``node.*``); the realtime fields are the plant node's."""

    mode: str = param("realtime", choices=("realtime",), doc="the bridge always runs on wall time")
    control_rate_hz: float = param(PlantParams().control_rate_hz, lo=100.0, hi=4000.0,
                                   doc="cycle rate [Hz]: one sum-read + one sum-write per cycle")
    realtime_max_command_age_cycles: int = param(2, lo=0, hi=1000,
                                                 doc="a command up to this many cycles old is still applied "
                                                     "(counted late); older: quick stop")
    realtime_busy_wait_s: float = param(0.0002, lo=0.0, hi=0.01,
                                        doc="busy-wait on the clock for the last part of each cycle [s]")
    realtime_priority: int = param(50, lo=0, hi=99, doc="SCHED_FIFO priority where permitted (0 = leave it)")
    realtime_cpu: int = param(-1, lo=-1, hi=1023, doc="pin the bridge to this CPU (-1 = no pinning)")
    diagnostics_period_s: float = param(1.0, lo=0.05, hi=60.0, doc="period of diagnostics (wall clock) [s]")
    max_cycles: int = param(0, lo=0, doc="stop after this many cycles (0 = run until shut down)")
    cpu_wakeup_latency_us: int = param(0, lo=-1, hi=1_000_000,
                                       doc="ask the kernel (PM QoS, /dev/cpu_dma_latency, needs root) to wake idle "
                                           "CPUs within this many us while the bridge runs: 0 = they poll; -1 = "
                                           "leave the kernel's choice (as the plant's)")

    @property
    def period_ns(self) -> int:
        return int(round(1e9 / self.control_rate_hz))


@dataclass(frozen=True)
class LimitParams:
    """The contract's limits the bridge clamps every command to before it is written (``limits.*``)."""

    velocity_rad_s: float = param(_MOTOR.velocity_limit_rad_s, lo=0.0, lo_open=True,
                                  doc="|command| at most this [rad/s] (6000 rpm, Sec. 5.2)")
    acceleration_rad_s2: float = param(_MOTOR.acceleration_limit_rad_s2, lo=0.0, lo_open=True,
                                       doc="quick-stop ramp of a stale command [rad/s^2] (Sec. 3.2)")


@dataclass(frozen=True)
class BridgeParams:
    """Every parameter of ``ads_bridge``."""

    ads: AdsParams = field(default_factory=AdsParams)
    node: BridgeNodeParams = field(default_factory=BridgeNodeParams)
    limits: LimitParams = field(default_factory=LimitParams)
    drive: DriveParams = field(default_factory=lambda: DriveParams(auto_enable=False))

    def validate(self) -> None:
        if self.drive.auto_enable:
            raise ParameterError("parameter 'drive.auto_enable' = True is refused by the bridge: a real motor is "
                                 "enabled only by an explicit call of jlo/drive/enable")


def load_bridge_params(*sources: str | Path | dict | None, node_name: str | None = NODE_NAME) -> BridgeParams:
    """Defaults (the drive disabled until enabled by the service), then each source on top."""
    from jlo_msgs_py.config import load

    return load(BridgeParams, {"drive": {"auto_enable": False}}, *sources, node_name=node_name)

"""Parameters of the controller manager (``ros2 run jlo_controller manager``; see
:mod:`jlo_controller.manager_node`), its node name and the name of its switch events. No rclpy."""

from __future__ import annotations

from dataclasses import dataclass

from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError, param

NODE_NAME = "jlo_manager"
EVENT_NAME = "jlo/controller/switch"


@dataclass(frozen=True)
class ManagerParams:
    """Parameters of the controller manager."""

    controllers: tuple[str, ...] = param(("pd_star", "feedback_linearizing"),
                                         doc="node names of the managed controllers")
    load: tuple[str, ...] = param((), doc="controllers to run inside the manager's process: 'type' or "
                                          "'node_name:type' (registered types, e.g. pd_star)")
    params_files: tuple[str, ...] = param((), doc="ROS params files for the in-process controllers")
    initial_controller: str = param("pd_star", doc="controller made active at start ('' = leave the "
                                                   "lifecycle states as they are)")
    switch_lead_cycles: int = param(50, lo=1, hi=1_000_000,
                                    doc="cycles between the newest state and the first cycle of the new "
                                        "controller (announced in advance)")
    service_timeout_s: float = param(2.0, lo=0.01, hi=600.0, doc="timeout of one service call [s]")
    switch_timeout_s: float = param(10.0, lo=0.01, hi=3600.0,
                                    doc="time for the new controller's first command to appear [s]")
    max_attempts: int = param(5, lo=1, hi=100, doc="tries with a later cycle when the old controller passed it")
    control_rate_hz: float = param(PlantParams().control_rate_hz, lo=100.0, hi=4000.0,
                                   doc="control rate of the plant [Hz] (stamp -> cycle)")

    @property
    def period_ns(self) -> int:
        return int(round(1e9 / self.control_rate_hz))

    def validate(self) -> None:
        names = self.managed_names
        if len(set(names)) != len(names):
            raise ParameterError(f"parameter 'controllers' = {list(names)} names a controller twice")
        if self.initial_controller and self.initial_controller not in names:
            raise ParameterError(f"parameter 'initial_controller' = {self.initial_controller!r} is not one of the "
                                 f"managed controllers {list(names)}")

    @property
    def loaded(self) -> list[tuple[str, str]]:
        """(node name, registered type) of the in-process controllers."""
        out = []
        for entry in self.load:
            name, _, kind = entry.partition(":")
            out.append((name, kind or name))
        return out

    @property
    def managed_names(self) -> tuple[str, ...]:
        names = list(self.controllers)
        for name, _ in self.loaded:
            if name not in names:
                names.append(name)
        return tuple(names)

"""The controller node's parameters: the shell's schema (``node.*``, ``handover.*``) and the glue
between the ROS parameters and the typed dataclasses of the shell and the core.

At construction the overrides are split into the shell's and the core's groups, validated
(:class:`ParameterError` naming the parameter) and declared with descriptors from the same schema.
A ``ros2 param set`` of ``node.*`` or a core parameter is validated at once and applied at the
next configure; ``handover.drive_from_cycle`` / ``handover.drive_until_cycle`` (the cycle window
of an active node, :mod:`jlo_controller.controller_node`) apply at once, and a
``drive_until_cycle`` at or before a cycle already commanded is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError, load, param
from rcl_interfaces.msg import SetParametersResult

from .core.feedback_linearizing import ModelParams
from .ros_common import current_values, declare_dataclass, overrides_of, plain, schema_names, split_groups
from .scheduling import priority_param

SHELL_GROUPS = ("node", "handover")

@dataclass(frozen=True)
class ShellNodeParams:
    """Parameters of the controller node's shell (ROS parameters ``node.*``)."""

    autostart: str = param("active", choices=("active", "inactive", "unconfigured"),
                           doc="lifecycle state the node brings itself to at start ('active': drive at once; "
                               "start extra controllers 'inactive' and let the manager switch)")
    shadow: bool = param(True, doc="run the core on every state while inactive (filters and integrators stay "
                                   "warm for a bumpless takeover)")
    reset_on_takeover: bool = param(True, doc="reset the core from the current state before its first command")
    control_rate_hz: float = param(PlantParams().control_rate_hz, lo=100.0, hi=4000.0,
                                   doc="control rate of the plant [Hz]: dt of the law and stamp -> cycle")
    source: str = param("", doc="header.frame_id of the commands; '' = the node's fully qualified name")
    reference_buffer: int = param(64, lo=2, hi=100000, doc="references kept for states still to come")
    realtime_priority: int = priority_param()

    @property
    def period_ns(self) -> int:
        return int(round(1e9 / self.control_rate_hz))


@dataclass(frozen=True)
class HandoverParams:
    """Cycle window of an active node (ROS parameters ``handover.*``, settable at run time)."""

    drive_from_cycle: int = param(0, lo=0, doc="first cycle this node commands while active")
    drive_until_cycle: int = param(-1, lo=-1, doc="first cycle this node no longer commands; -1 = open")


@dataclass(frozen=True)
class ShellParams:
    node: ShellNodeParams = field(default_factory=ShellNodeParams)
    handover: HandoverParams = field(default_factory=HandoverParams)


def uses_nominal_model(core_params: Any) -> bool:
    """True when a controller with a model of the device (a ``model`` group: FL, FL-ILC, preview)
    has that model at its nominal defaults, i.e. no identified model was given."""
    model = getattr(core_params, "model", None)
    return isinstance(model, ModelParams) and model == ModelParams()


class ControllerParameters:
    """The parameter half of :class:`jlo_controller.controller_node.ControllerNode` (a mixin: it
    uses the node's parameter API, its window and ``_take_over_processed``)."""

    controller_class: Any
    _window_from: int
    _window_until: int
    _last_commanded: int
    _quiet: bool
    shell: ShellParams
    core_params: Any

    def _declare(self, cli_args: list[str] | None, use_global_arguments: bool) -> None:
        known = schema_names(ShellParams) | schema_names(self.controller_class.Params)
        over = overrides_of(self, known, cli_args, use_global_arguments)
        shell_part, core_part = split_groups(over, SHELL_GROUPS)
        self.shell: ShellParams = load(ShellParams, shell_part)
        core_params = self.controller_class.load_params(core_part)
        self._node_names = declare_dataclass(self, self.shell.node, "node.")
        declare_dataclass(self, self.shell.handover, "handover.")
        self._core_names = declare_dataclass(self, core_params)
        self.core_params = core_params
        if uses_nominal_model(core_params):
            # On sim time (a lock-step stack on the simulator's /clock) the plant is the simulator,
            # whose default model is this nominal one: nothing to act on, so INFO. Elsewhere (a
            # device) the user should identify it: WARN.
            # (two call sites: rclpy refuses one call site logging at two severities)
            text = ("no identified model given: running on the nominal model (the thesis's values, jlo_model); "
                    "identify the device and pass the result with --params-file identified.yaml "
                    "(docs/identification.md)")
            if self.get_parameter("use_sim_time").value:
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)

    def _read_parameters(self) -> None:
        """Validate the current parameter values (``ros2 param set`` while unconfigured counts)."""
        self.core_params = self.controller_class.load_params(current_values(self, self._core_names))
        self.shell = load(ShellParams, {"node": current_values(self, self._node_names, "node."),
                                        "handover": {"drive_from_cycle": self._window_from,
                                                     "drive_until_cycle": self._window_until}})

    def _validate_with(self, params: list[Any]) -> None:
        """Raise ParameterError (naming the parameter) if ``params`` on top of the current values
        are invalid for the core or the shell."""
        new = {prm.name: plain(prm.value) for prm in params if not prm.name.startswith("handover.")}
        core = current_values(self, self._core_names)
        core.update({k: v for k, v in new.items() if k in core})
        node = current_values(self, self._node_names, "node.")
        node.update({k[len("node."):]: v for k, v in new.items() if k.startswith("node.")})
        self.controller_class.load_params(core)
        load(ShellParams, {"node": node})

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        new_from, new_until = self._window_from, self._window_until
        deferred = False
        for prm in params:
            if prm.name == "handover.drive_until_cycle":
                value = int(plain(prm.value))
                if value < -1:
                    return SetParametersResult(successful=False, reason="drive_until_cycle must be >= -1")
                if value >= 0 and self._last_commanded >= value and not self._quiet:
                    return SetParametersResult(
                        successful=False,
                        reason=f"already commanded cycle {self._last_commanded} >= {value}")
                new_until = value
            elif prm.name == "handover.drive_from_cycle":
                value = int(plain(prm.value))
                if value < 0:
                    return SetParametersResult(successful=False, reason="drive_from_cycle must be >= 0")
                new_from = value
            else:
                deferred = True  # node.* and the core's parameters: validated now, applied at configure
        if deferred and not self._quiet and hasattr(self, "_core_names"):
            try:
                self._validate_with(params)
            except (ParameterError, ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        changed = (new_from, new_until) != (self._window_from, self._window_until)
        self._window_from, self._window_until = new_from, new_until
        if changed and not self._quiet:
            # A state already here that the new window covers is answered now (lock-step keeps
            # waiting for it; in real time the plant has moved on and this does nothing).
            self._take_over_processed()
        if deferred and getattr(self, "core", None) is not None and not self._quiet:
            # (rclpy drops the reason of a successful result, so it is said in the log.)
            self.get_logger().info(f"{', '.join(p.name for p in params if not p.name.startswith('handover.'))}: "
                                   "takes effect at the next configure (lifecycle cleanup, then configure)")
        return SetParametersResult(successful=True)


    def set_parameters_quietly(self) -> None:
        """Mirror the internal window in the declared parameters (``ros2 param get`` shows it)."""
        from rclpy.parameter import Parameter

        self._quiet = True
        try:
            self.set_parameters([Parameter("handover.drive_from_cycle", value=self._window_from),
                                 Parameter("handover.drive_until_cycle", value=self._window_until)])
        finally:
            self._quiet = False


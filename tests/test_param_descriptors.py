"""Parameter descriptors from the dataclass schema: real FloatingPointRange /
IntegerRange and read_only, so rclpy's own check refuses an out-of-range set; ``/**`` entries a
node does not know are a warning, node-specific sections and ``-p`` stay strict."""

from __future__ import annotations

import math

import pytest
from jlo_controller.controller_node import ControllerNode
from jlo_device.drive import DriveParams
from jlo_msgs_py.config import ParameterError, field_specs, param
from jlo_msgs_py.ros_params import descriptor
from jlo_sim.node import PlantNode
from rclpy.parameter import Parameter


def test_descriptor_ranges_follow_the_schema():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class P:
        gain: float = param(1.0, lo=0.0, hi=5.0)
        rate_hz: float = param(1.0, lo=0.0, lo_open=True)
        count: int = param(3, lo=0, hi=10, hi_open=True)
        limits: tuple[float, ...] = param((1.0, 2.0), lo=0.0)
        mode: str = param("a", choices=("a", "b"))

    specs = field_specs(P)
    gain = descriptor("gain", specs["gain"])
    assert (gain.floating_point_range[0].from_value, gain.floating_point_range[0].to_value) == (0.0, 5.0)
    assert gain.additional_constraints == ""  # closed: the range says it all
    rate = descriptor("rate_hz", specs["rate_hz"])
    assert rate.floating_point_range[0].from_value == 0.0 and rate.floating_point_range[0].to_value == math.inf
    assert "(0.0, inf)" in rate.additional_constraints  # the open end, stated exactly
    count = descriptor("count", specs["count"], read_only=True)
    assert (count.integer_range[0].from_value, count.integer_range[0].to_value) == (0, 9) and count.read_only
    limits = descriptor("limits", specs["limits"])
    assert not limits.floating_point_range and "each element in [0.0, inf)" in limits.additional_constraints
    assert descriptor("mode", specs["mode"]).additional_constraints == "one of a, b"


def test_plant_descriptors_carry_ranges_and_rclpy_refuses_out_of_range(ros_context):
    plant = PlantNode(context=ros_context)
    try:
        d = plant.describe_parameter("node.lockstep_resend_timeout_s")
        spec = field_specs(type(plant.node_params))["lockstep_resend_timeout_s"]
        assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (spec.lo, spec.hi)
        assert not d.read_only
        w = plant.describe_parameter("drive.watchdog_cycles")
        assert w.integer_range[0].from_value == field_specs(DriveParams)["watchdog_cycles"].lo
        assert plant.describe_parameter("motor.velocity_limit_rad_s").read_only  # physics: fixed at start
        res = plant.set_parameters([Parameter("node.lockstep_resend_timeout_s", value=spec.hi * 2)])[0]
        # rclpy's own range check answered (its wording), before the node's callback ran
        assert not res.successful and "out of range" in res.reason and "Max: " in res.reason, res.reason
        now = plant.get_parameter("node.lockstep_resend_timeout_s").value
        assert now == plant.node_params.lockstep_resend_timeout_s
    finally:
        plant.destroy_node()


def test_open_end_accepted_by_the_closed_range_is_refused_by_the_node(ros_context):
    node = ControllerNode("pd_star", context=ros_context)
    try:
        d = node.describe_parameter("command_limit_rad_s")
        assert d.floating_point_range[0].from_value == 0.0 and "(0.0, " in d.additional_constraints
        res = node.set_parameters([Parameter("command_limit_rad_s", value=0.0)])[0]  # the open end
        assert not res.successful and "outside its valid range (0.0," in res.reason, res.reason
        neg = node.set_parameters([Parameter("kp_rad_s_per_nm", value=-1.0)])[0]
        assert not neg.successful and "out of range" in neg.reason
    finally:
        node.destroy_node()


def _params_file(tmp_path, text: str) -> list[str]:
    f = tmp_path / "shared.yaml"
    f.write_text(text)
    return ["--ros-args", "--params-file", str(f)]


def test_unknown_wildcard_entries_are_a_warning_known_ones_apply(ros_context, tmp_path):
    args = _params_file(tmp_path, "/**:\n  ros__parameters:\n    kp_rad_s_per_nm: 50.0\n"
                                  "    node:\n      lockstep_resend_timeout_s: 0.5\n")
    plant = PlantNode(context=ros_context, cli_args=args)  # kp_rad_s_per_nm is the controller's
    try:
        assert plant.node_params.lockstep_resend_timeout_s == 0.5  # a known /** entry is applied
        assert not plant.has_parameter("kp_rad_s_per_nm")
    finally:
        plant.destroy_node()
    ctrl = ControllerNode("pd_star", context=ros_context, cli_args=args)
    try:
        assert ctrl.core_params.kp_rad_s_per_nm == 50.0
    finally:
        ctrl.destroy_node()


@pytest.mark.parametrize("text, extra", [
    ("plant:\n  ros__parameters:\n    kp_rad_s_per_nm: 50.0\n", []),  # node-specific section
    ("/**/plant:\n  ros__parameters:\n    kp_rad_s_per_nm: 50.0\n", []),  # names the node: specific too
    ("/**:\n  ros__parameters:\n    kp_rad_s_per_nm: 50.0\n", ["-p", "kp_rad_s_per_nm:=1.0"]),  # -p
])
def test_unknown_node_specific_or_p_entries_stop_start_up(ros_context, tmp_path, text, extra):
    with pytest.raises(ParameterError, match="unknown parameter 'kp_rad_s_per_nm'"):
        PlantNode(context=ros_context, cli_args=_params_file(tmp_path, text) + extra)

"""A controller executable's real-time scheduling follows the plant (jlo_controller.scheduling):
``node.realtime_priority`` -1 asks the node that publishes /jlo/state for its mode and priority
(a real PlantNode's parameter service); a realtime plant gives the controller's process its
priority (every thread SCHED_FIFO where the OS permits), a lock-step plant none; restore() puts
the process back as it was."""

from __future__ import annotations

import os

from jlo_controller.scheduling import AS_PLANT, follow_plant
from jlo_sim.node import PlantNode
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosutil import make_executor, spin_until

RESET = getattr(os, "SCHED_RESET_ON_FORK", 0)


def _main_policy() -> tuple[int, int]:
    return os.sched_getscheduler(0) & ~RESET, os.sched_getparam(0).sched_priority


def test_the_controller_takes_the_realtime_plants_priority_and_none_from_a_lockstep_plant(ros_context):
    before = _main_policy()
    for mode, priority, expected in (("lockstep", 50, 0), ("realtime", 7, 7)):
        plant = PlantNode(context=ros_context, parameter_overrides=[
            Parameter("node.mode", value=mode), Parameter("node.realtime_priority", value=priority)])
        ctrl = Node("sched_ctrl", context=ros_context)
        ex = make_executor(ros_context, plant, ctrl, events=True)
        sched = follow_plant(ctrl, AS_PLANT)
        assert spin_until(ex, lambda s=sched: s.decided, 60.0), mode
        assert sched.applied == expected, mode
        if expected and _main_policy()[0] == os.SCHED_FIFO:  # granted (root or an rtprio limit)
            assert _main_policy() == (os.SCHED_FIFO, expected)
        elif not expected:
            assert _main_policy() == before
        sched.restore()
        assert _main_policy() == before
        ex.shutdown()
        ctrl.destroy_node()
        plant.destroy_node()

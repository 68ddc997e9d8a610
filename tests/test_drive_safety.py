"""Pure cores: command sources by endpoint, the quick stop of a stale command, and the
software endstops that brake at the acceleration limit (no ROS)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from jlo_device.drive import Drive, DriveParams, FaultReason, Verdict
from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant

PARAMS = PlantParams()
A_MAX = PARAMS.motor.acceleration_limit_rad_s2
T = PARAMS.control_period_ns * 1e-9
V_MAX = PARAMS.motor.velocity_limit_rad_s


def with_motor(**kw) -> PlantParams:
    return dataclasses.replace(PARAMS, motor=dataclasses.replace(PARAMS.motor, **kw))


def test_two_endpoints_with_the_same_name_fault_two_sources():
    # The source is the endpoint, not the name (frame_id): the twin's command is no "duplicate".
    d = Drive(DriveParams())
    assert d.receive(0, 1.0, b"gid-a", "/pd_star") is Verdict.ACCEPTED
    assert d.receive(0, 0.0, b"gid-b", "/pd_star") is Verdict.FAULT
    assert d.fault_reason is FaultReason.TWO_SOURCES and d.fault_source == "/pd_star"
    assert "same name" in d.fault_detail
    # The same endpoint answering again is still a duplicate, not a second source.
    d2 = Drive(DriveParams())
    d2.receive(0, 1.0, b"gid-a", "/pd_star")
    assert d2.receive(0, 1.0, b"gid-a", "/pd_star") is Verdict.DUPLICATE and not d2.faulted


@pytest.mark.parametrize("hold", [0, 2, 5])
def test_stale_command_is_held_then_ramps_down_at_the_acceleration_limit(hold):
    step = A_MAX * T
    d = Drive(DriveParams(watchdog_cycles=100), max_command_age_cycles=hold, quick_stop_step_rad_s=step)
    d.receive(0, V_MAX, "c")
    assert d.advance() == V_MAX
    applied = [d.advance() for _ in range(60)]  # the controller is frozen from cycle 1 on
    assert applied[:hold] == [V_MAX] * hold  # held (ZOH) for at most `hold` cycles
    ramp = np.array(applied[hold:])
    n_ramp = int(np.ceil(V_MAX / step))
    expected = np.maximum(V_MAX - step * np.arange(1, ramp.size + 1), 0.0)
    np.testing.assert_allclose(ramp, expected, rtol=0, atol=1e-9)
    assert ramp[n_ramp - 1] == 0.0 and ramp[n_ramp - 2] > 0.0
    assert d.quick_stopping and d.counters.quick_stops == 1 and d.enabled
    # A fresh command ends the quick stop; the watchdog still faults a controller that stays away.
    d.receive(d.cycle, -3.0, "c")
    assert d.advance() == -3.0 and not d.quick_stopping
    for _ in range(100):
        d.advance()
    assert d.faulted and d.fault_reason is FaultReason.WATCHDOG


def test_frozen_controller_stops_the_motor_without_endstop_impact():
    """Closed loop on the plant core: 628 rad/s towards the +90 rad endstop, 40 rad from it, when
    the controller freezes. Without the quick stop the held command runs 100 cycles (62.8 rad):
    the motor hits the endstop. With it the motor decelerates at the limit and stays off it."""
    for quick_stop, hits in ((A_MAX * T, False), (None, True)):
        plant = Plant(PARAMS)
        plant.reset(0.0)
        drive = Drive(DriveParams(), max_command_age_cycles=2, quick_stop_step_rad_s=quick_stop)
        while plant.x[0] < 50.0:  # accelerate to the velocity limit, towards the stop
            drive.receive(drive.cycle, V_MAX, "c")
            plant.step(drive.advance())
        assert plant.x[1] == pytest.approx(V_MAX)
        flags, vel, acc = 0, [], []
        for _ in range(150):  # frozen: no command any more
            plant.step(drive.advance())
            flags |= int(plant.y[K.Y_FLAGS])
            vel.append(plant.x[1])
            acc.append(plant.y[K.Y_ACCEL])
        assert bool(flags & K.LIMIT_POSITION) is hits
        if quick_stop is not None:
            vel = np.array(vel)
            assert np.max(np.abs(acc)) <= A_MAX * (1 + 1e-9)
            # First zero crossing of the velocity: no earlier than hold + v/a (the ramp), and the
            # drive's closed-loop lag (Eq. 3.4 tracking a ramp: a * (a1 - 1) / a0) later at most.
            lag_s = A_MAX * (PARAMS.motor.tf_a1_per_s - 1.0) / PARAMS.motor.tf_a0_per_s2 / A_MAX
            first_zero = int(np.argmax(vel <= 0.0)) + 1
            assert 2 + V_MAX / (A_MAX * T) <= first_zero <= 2 + V_MAX / (A_MAX * T) + lag_s / T + 2
            assert np.all(np.abs(vel[60:]) < 1e-3)  # at rest, long before the watchdog


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_endstop_decelerates_at_the_acceleration_limit_and_rests_on_it(direction):
    stop = PARAMS.motor.position_max_rad if direction > 0 else PARAMS.motor.position_min_rad
    for mode in ("decelerate", "clamp"):
        plant = Plant(with_motor(position_limit_mode=mode))
        plant.reset(stop - direction * 30.0)
        pos, vel = [], []
        for _ in range(200):
            plant.step(direction * V_MAX)  # the command pushes into the stop all the time
            pos.append(plant.x[0])
            vel.append(plant.x[1])
        pos, vel = np.array(pos), np.array(vel)
        dv = np.abs(np.diff(vel)) / T  # per control cycle
        assert np.all(direction * (pos - stop) <= 1e-12)  # never beyond the stop
        assert pos[-1] == pytest.approx(stop, abs=1e-9) and vel[-1] == 0.0
        if mode == "decelerate":
            assert dv.max() <= A_MAX * (1 + 1e-9)  # braked at the acceleration limit
            # From full speed the braking takes v/a: ~25 cycles of deceleration before the rest.
            braking = np.flatnonzero((np.abs(vel) < V_MAX - 1e-6) & (np.abs(vel) > 0))
            assert braking.size >= int(V_MAX / (A_MAX * T)) - 1
        else:
            assert dv.max() > 10 * A_MAX  # the thesis's hard stop: one sub-step


def test_decelerating_endstop_changes_nothing_away_from_the_stops():
    law_plant = {mode: Plant(with_motor(position_limit_mode=mode)) for mode in ("decelerate", "clamp")}
    out = {}
    for mode, plant in law_plant.items():
        plant.reset(0.0)
        ys = []
        for k in range(3000):
            plant.step(200.0 * np.sin(2 * np.pi * k / 500.0))  # +-200 rad/s: well inside the stops
            ys.append(plant.y.copy())
        out[mode] = np.array(ys)
    assert np.array_equal(out["decelerate"], out["clamp"])

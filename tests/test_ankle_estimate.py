"""The ankle angle estimated within the encoder's count (core/ankle_estimate.py) and its use by preview."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from jlo_controller.core import ankle_estimate as AE
from jlo_controller.core import make_reference, simulate
from jlo_controller.core.preview import Preview, PreviewParams, horizon_values
from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant

Q = AE.resolution_rad(4096)  # 1.53 mrad
DT = 1e-3


def _floored(theta: np.ndarray, q: float = Q) -> np.ndarray:
    """The plant's encoder convention: the angle floored to a whole count."""
    return np.floor(theta / q) * q


def _estimates(readings: np.ndarray, velocities: np.ndarray, q: float = Q) -> np.ndarray:
    est = np.empty_like(readings)
    prev = math.nan
    for i, (r, v) in enumerate(zip(readings, velocities, strict=True)):
        prev = est[i] = AE.step(prev, float(r), float(v), DT, q)
    return est


def test_the_resolution_is_the_plants_and_zero_counts_is_off() -> None:
    assert AE.resolution_rad(4096) == 2.0 * math.pi / 4096
    assert AE.resolution_rad(0) == 0.0
    assert AE.step(0.5, 0.123, 3.0, DT, 0.0) == 0.123


def test_a_ramp_through_the_quantizer_is_tracked_within_the_count_and_far_below_the_raw_error() -> None:
    # 0.37 rad/s: a count every ~4 cycles, never a whole number of cycles per count
    theta = 0.0123 + 0.37 * DT * np.arange(2000)
    readings = _floored(theta)
    for scale in (1.0, 0.8, 1.25):  # the exact velocity, and one 20-25 % off
        est = _estimates(readings, np.full(theta.shape, 0.37 * scale))
        err = est - theta
        raw = readings - theta
        assert np.all(est >= readings) and np.all(est <= readings + Q)  # inside the reading's count
        assert np.max(np.abs(err)) < Q
        assert np.mean(np.abs(err[10:])) < 0.5 * np.mean(np.abs(raw[10:]))
    exact = _estimates(readings, np.full(theta.shape, 0.37))
    # with the exact velocity the error is constant between crossings; a crossing puts the estimate on
    # the new count's edge, which the angle passed less than one cycle's motion ago, so from the first
    # crossing on the estimate trails by less than 0.37 rad/s x 1 ms, and only ever less
    first = int(np.argmax(readings != readings[0]))
    lag = theta[first:] - exact[first:]
    assert np.all(lag >= -1e-12) and np.all(lag < 0.37 * DT)
    assert np.all(np.diff(lag) <= 1e-12) and lag[-1] < 0.01 * lag[0]
    assert np.mean(np.abs(readings - theta)) == pytest.approx(Q / 2, rel=0.05)


def test_a_gait_like_sine_with_the_lagged_velocity_of_the_sensor_model_is_better_than_the_reading() -> None:
    # theta = 0.2 sin(2 pi t), the velocity as the plant reports it: the count difference per cycle
    # through a first-order low-pass at 50 Hz (kernel._encoder, lagged)
    t = DT * np.arange(3000)
    theta = 0.2 * np.sin(2.0 * np.pi * t) + 0.013
    readings = _floored(theta)
    gain = 1.0 - math.exp(-2.0 * math.pi * 50.0 * DT)
    vel = np.empty_like(theta)
    vel[0] = 0.2 * 2.0 * np.pi
    for i in range(1, theta.shape[0]):
        vel[i] = vel[i - 1] + gain * ((readings[i] - readings[i - 1]) / DT - vel[i - 1])
    est = _estimates(readings, vel)
    assert np.max(np.abs(est - theta)) < Q
    assert np.sqrt(np.mean((est - theta) ** 2)) < 0.6 * np.sqrt(np.mean((readings - theta) ** 2))


def test_an_exact_reading_passes_unchanged() -> None:
    theta = 0.0123 + 0.37 * DT * np.arange(500) + 1e-7  # no whole counts
    assert np.array_equal(_estimates(theta, np.full(theta.shape, 0.37)), theta)
    # a reading held on a whole count with no motion (a locked ankle at 0) stays that count
    zeros = np.zeros(50)
    assert np.array_equal(_estimates(zeros, zeros), zeros)


def test_a_non_finite_reading_passes_and_the_next_count_restarts_the_estimate() -> None:
    r = float(_floored(np.array([0.05]))[0])
    assert math.isnan(AE.step(r + 0.5 * Q, math.nan, 1.0, DT, Q))
    assert AE.step(math.nan, r, 1.0, DT, Q) == r  # no estimate yet: the reading
    assert AE.step(r + 0.5 * Q, r, math.nan, DT, Q) == r + 0.5 * Q  # no velocity: held within the count


def _preview_run(sensors: bool, counts: int) -> np.ndarray:
    n, h = 1200, 250
    pp = PlantParams()
    if sensors:
        pp = dataclasses.replace(pp, sensors=dataclasses.replace(pp.sensors, enabled=True, seed=3,
                                                                 ankle_encoder_counts_per_rev=4096))
    ref = make_reference("trapezoid_pulses", first_pulse_start_s=0.2)
    ahead = horizon_values(ref, 0, n + h, pp.control_period_ns)
    run = simulate(Plant(pp), Preview(PreviewParams(ankle_encoder_counts_per_rev=counts)), ref, n,
                   horizon=lambda k: ahead[k:k + h])
    return np.column_stack([run.commands, run.outputs[:-1, K.Y_TAU_S_TRUE]])


def test_preview_with_an_exact_ankle_is_unchanged_bit_for_bit_and_uses_the_estimate_with_a_quantized_one() -> None:
    assert PreviewParams().ankle_encoder_counts_per_rev == 4096
    assert np.array_equal(_preview_run(False, 4096), _preview_run(False, 0))
    on, off = _preview_run(True, 4096), _preview_run(True, 0)
    assert not np.array_equal(on[:, 0], off[:, 0])
    assert np.array_equal(on, _preview_run(True, 4096))  # deterministic


def test_the_encoder_resolution_is_validated() -> None:
    from jlo_msgs_py.config import ParameterError, load

    with pytest.raises(ParameterError) as err:
        load(PreviewParams, {"ankle_encoder_counts_per_rev": -1})
    assert "'ankle_encoder_counts_per_rev'" in str(err.value) and "-1" in str(err.value)

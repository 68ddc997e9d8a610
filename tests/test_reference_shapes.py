"""Torque reference shapes (jlo_controller.core.references) against their analytic definitions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from jlo_controller.core import Reference, ReferenceParams, make_reference, reference_params
from jlo_controller.core.references import LOGISTIC_RISE_FACTOR, pulse_value
from jlo_controller.errors import TorqueReferenceError
from jlo_msgs_py.config import ParameterError, to_dict

PERIOD_NS = 1_000_000
CONFIG = Path(__file__).resolve().parents[1] / "jlo_controller/jlo_controller/config"


def _numeric_derivative(ref: Reference, t: np.ndarray, h: float = 1e-7) -> np.ndarray:
    return (ref.sample_times(t + h)[:, 0] - ref.sample_times(t - h)[:, 0]) / (2 * h)


def test_trapezoid_train_matches_fig_1_1_definition() -> None:
    ref = make_reference("trapezoid_pulses", rise_time_s=0.02, fall_time_s=0.03, first_pulse_start_s=0.5)
    pu = ref.params.pulses
    assert (pu.peak_nm, pu.duration_s, pu.period_s) == (10.0, 0.1, 0.975)  # Sec. 5.2
    for n in range(3):
        s0 = 0.5 + n * 0.975
        assert ref.at(s0 - 1e-6) == (0.0, 0.0)
        assert ref.at(s0 + 0.01) == pytest.approx((5.0, 10.0 / 0.02))  # half-way up the ramp
        assert ref.at(s0 + 0.05) == pytest.approx((10.0, 0.0))  # flat top
        assert ref.at(s0 + 0.085) == pytest.approx((5.0, -10.0 / 0.03))  # half-way down
        assert ref.at(s0 + 0.1 + 1e-6) == (0.0, 0.0)
    # Exactly periodic (integer-ns stamps of a 1 kHz loop hit the same pulse times).
    a = ref.sample(975, PERIOD_NS, first_cycle=500)
    b = ref.sample(975, PERIOD_NS, first_cycle=500 + 975)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_pulse_count_and_offset() -> None:
    ref = make_reference("trapezoid_pulses", count=2, first_pulse_start_s=0.0, offset_nm=1.5)
    assert ref.at(0.05)[0] == pytest.approx(11.5)
    assert ref.at(0.975 + 0.05)[0] == pytest.approx(11.5)
    assert ref.at(2 * 0.975 + 0.05) == (1.5, 0.0)  # the third pulse is not there


def test_logistic_pulses_have_continuous_derivative_and_the_trapezoid_half_points() -> None:
    rise = fall = 0.02
    ref = make_reference("logistic_pulses", rise_time_s=rise, fall_time_s=fall, first_pulse_start_s=0.5)
    trap = make_reference("trapezoid_pulses", rise_time_s=rise, fall_time_s=fall, first_pulse_start_s=0.5)
    # Same half-amplitude instants as the trapezoid of equal duration and edge times.
    for t in (0.5 + rise / 2, 0.6 - fall / 2):
        assert ref.at(t)[0] == pytest.approx(5.0, abs=1e-6)  # the other edge adds ~1e-7
        assert trap.at(t)[0] == pytest.approx(5.0, abs=1e-9)
    # 10-90 % rise time as requested.
    w = rise / LOGISTIC_RISE_FACTOR
    t10 = 0.5 + rise / 2 + w * math.log(1 / 9)
    t90 = 0.5 + rise / 2 + w * math.log(9)
    assert t90 - t10 == pytest.approx(rise)
    assert ref.at(t10)[0] == pytest.approx(1.0, rel=1e-3)
    # The derivative is the analytic one, and it is continuous (no jumps between 1 ms samples).
    t = np.linspace(0.45, 0.65, 2001)
    vals = ref.sample_times(t)
    np.testing.assert_allclose(vals[:, 1], _numeric_derivative(ref, t), rtol=1e-5, atol=1e-3)
    assert np.max(np.abs(np.diff(vals[:, 1]))) < 20.0  # trapezoid: jumps of 500 Nm/s
    assert np.max(np.abs(np.diff(trap.sample_times(t)[:, 1]))) == pytest.approx(500.0)


def test_gait_triggered_pulses_start_at_the_chosen_phase() -> None:
    ref = make_reference("trapezoid_pulses", trigger="gait_phase", trigger_phase=0.6, rise_time_s=0.02,
                         fall_time_s=0.02, first_pulse_start_s=0.0)
    assert ref.needs_gait_phase
    stride = 1.1
    # Phase 0.6 + 0.05 s / 1.1 s into the stride: 50 ms after the trigger = the flat top.
    assert ref.at(10.0, 0.6 + 0.05 / stride, stride) == pytest.approx((10.0, 0.0))
    assert ref.at(10.0, 0.6 + 0.01 / stride, stride) == pytest.approx((5.0, 500.0))
    assert ref.at(10.0, 0.59, stride) == (0.0, 0.0)
    # Locked ankle (stride period NaN): no pulses, no NaN.
    assert ref.at(10.0, 0.61, math.nan) == (0.0, 0.0)
    # A pulse that would have started before first_pulse_start_s is suppressed.
    late = make_reference("trapezoid_pulses", trigger="gait_phase", trigger_phase=0.0, first_pulse_start_s=5.0)
    assert late.at(0.05, 0.05, 1.0) == (0.0, 0.0)
    assert late.at(5.05, 0.05, 1.0)[0] == pytest.approx(10.0)
    with pytest.raises(TorqueReferenceError, match="gait phase"):
        ref.sample(10, PERIOD_NS)


def test_step_sine_chirp_against_their_formulas() -> None:
    step = make_reference("step", amplitude_nm=1.0, time_s=0.1)  # Fig. 5.6
    assert step.at(0.0999) == (0.0, 0.0) and step.at(0.1) == (1.0, 0.0)
    sine = make_reference("sine", amplitude_nm=2.0, frequency_hz=0.5, phase_rad=0.3, offset_nm=4.0)
    t = np.linspace(0, 3, 301)
    v = sine.sample_times(t)
    np.testing.assert_allclose(v[:, 0], 4.0 + 2.0 * np.sin(np.pi * t + 0.3), atol=1e-12)
    np.testing.assert_allclose(v[:, 1], 2.0 * np.pi * np.cos(np.pi * t + 0.3), atol=1e-12)
    for sweep in ("linear", "logarithmic"):
        ch = make_reference("chirp", amplitude_nm=1.0, start_frequency_hz=0.5, end_frequency_hz=10.0,
                            duration_s=4.0, start_time_s=1.0, sweep=sweep)
        tt = np.linspace(1.01, 4.99, 500)
        np.testing.assert_allclose(ch.sample_times(tt)[:, 1], _numeric_derivative(ch, tt), rtol=1e-4, atol=1e-4)
        assert ch.at(0.5) == (0.0, 0.0) and ch.at(5.5) == (0.0, 0.0)
        assert ch.at(1.0)[0] == pytest.approx(0.0)
    lin = make_reference("chirp", start_frequency_hz=1.0, end_frequency_hz=9.0, duration_s=2.0, sweep="linear")
    s_ = np.linspace(0, 2, 101)
    np.testing.assert_allclose(lin.sample_times(s_)[:, 0], np.sin(2 * np.pi * (s_ + 2.0 * s_**2)), atol=1e-9)
    log = make_reference("chirp", start_frequency_hz=1.0, end_frequency_hz=8.0, duration_s=3.0, sweep="logarithmic")
    beta = math.log(8.0) / 3.0
    np.testing.assert_allclose(log.sample_times(s_)[:, 0], np.sin(2 * np.pi * (np.exp(beta * s_) - 1) / beta),
                               atol=1e-9)


def test_csv_replay_linear_and_cubic(tmp_path) -> None:
    f = tmp_path / "profile.csv"
    f.write_text("time_s,torque_nm\n# a comment\n0.0,0.0\n0.1,2.0\n0.3,2.0\n0.4,-1.0\n")
    ref = make_reference("csv", path=str(f), start_time_s=1.0)
    assert ref.at(1.05) == pytest.approx((1.0, 20.0))
    assert ref.at(1.2) == pytest.approx((2.0, 0.0))
    assert ref.at(0.5) == (0.0, 0.0) and ref.at(2.0) == (-1.0, 0.0)  # held outside
    looped = make_reference("csv", path=str(f), loop=True)
    assert looped.at(0.45) == pytest.approx(looped.at(0.05))
    cubic = make_reference("csv", path=str(f), interpolation="cubic")
    for t, y in ((0.0, 0.0), (0.1, 2.0), (0.3, 2.0)):
        assert cubic.at(t)[0] == pytest.approx(y)
    t = np.linspace(0.01, 0.39, 200)
    np.testing.assert_allclose(cubic.sample_times(t)[:, 1], _numeric_derivative(cubic, t), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("text, match", [
    ("0.0,1.0\n", "at least 2 rows"),
    ("0.0,1.0\n0.2,x\n", ":2: expected"),
    ("0.0,1.0\n0.0,2.0\n", "increase strictly"),
    ("0.0,nan\n0.1,2.0\n", "NaN"),
])
def test_csv_errors_name_the_problem(tmp_path, text: str, match: str) -> None:
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(TorqueReferenceError, match=match):
        make_reference("csv", path=str(f))
    with pytest.raises(TorqueReferenceError, match="cannot read"):
        make_reference("csv", path=str(tmp_path / "missing.csv"))


def test_parameter_validation() -> None:
    with pytest.raises(ParameterError, match="rise_time_s"):
        reference_params("trapezoid_pulses", rise_time_s=0.06, fall_time_s=0.06)
    with pytest.raises(ParameterError, match="duration_s"):
        reference_params("trapezoid_pulses", duration_s=1.2)
    with pytest.raises(ParameterError, match="must be > 0"):
        reference_params("logistic_pulses", rise_time_s=0.0)
    with pytest.raises(ParameterError, match="'shape'"):
        reference_params("sawtooth")
    with pytest.raises(ParameterError, match="csv.path"):
        reference_params("csv")


def test_scalar_and_array_paths_are_bit_identical() -> None:
    """One scalar implementation: the node's per-cycle call equals the offline sample loop exactly."""
    for shape in ("trapezoid_pulses", "logistic_pulses", "sine", "chirp", "step"):
        ref = make_reference(shape, **({"frequency_hz": 0.7} if shape == "sine" else {}))
        arr = ref.sample(3000, PERIOD_NS)
        one = np.array([ref.at_stamp(k * PERIOD_NS) for k in range(3000)])
        assert np.array_equal(arr, one), shape
    gait = make_reference("logistic_pulses", trigger="gait_phase", first_pulse_start_s=0.0)
    phases = np.random.default_rng(0).random(500)
    arr = gait.sample(500, PERIOD_NS, phases=phases, stride_periods_s=1.0)
    one = np.array([gait.at_stamp(k * PERIOD_NS, phases[k], 1.0) for k in range(500)])
    assert np.array_equal(arr, one)


def test_checked_in_yaml_equals_the_defaults() -> None:
    data = yaml.safe_load((CONFIG / "reference.yaml").read_text())["/**/reference"]["ros__parameters"]
    data.pop("node")
    assert data == to_dict(ReferenceParams())
    assert reference_params(CONFIG / "reference.yaml") == ReferenceParams()


def test_pulse_value_edges() -> None:
    assert pulse_value(0.0, 10.0, 0.1, 0.0, 0.0, False) == (10.0, 0.0)  # zero rise time: a jump
    assert pulse_value(0.1, 10.0, 0.1, 0.02, 0.02, False) == (0.0, 0.0)

"""Gait-phase estimation from the ankle alone: the core against analytic walking
with stride-to-stride variability, on a recorded bag of the plant's playback, the node in the
lock-step graph (= the offline core bit for bit) and pulses triggered by the estimate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from controller_util import CycleRecorder, overrides, plant_node, running
from geometry_msgs.msg import Vector3Stamped
from jlo_controller.controller_node import ControllerNode
from jlo_controller.core import FeedbackLinearizing, make_reference, simulate
from jlo_controller.core.phase_estimator import (
    PhaseEstimatorParams,
    estimate_phases,
    estimator_params,
    phase_error,
)
from jlo_controller.core.references import plant_estimated_phases, plant_gait_phases
from jlo_controller.phase_estimator_node import PhaseEstimatorNode
from jlo_controller.reference_node import ReferenceNode
from jlo_model.gait import GaitProfile, close_profile, eval_profile_all, winter_profile
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import ParameterError
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant
from rclpy.qos import QoSProfile
from rosutil import spin_until

from jlo_msgs_py import convert, topics

CONFIG = Path(__file__).resolve().parents[1] / "jlo_controller/jlo_controller/config"
TARGET_RMS = 0.02  # RMS phase error <= 2 % of the cycle in steady walking


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def other_gaits() -> dict[str, GaitProfile]:
    """Gaits the estimator's template (Winter's profile) was not made from. No other subject's
    measured profile ships with the project, so these are Winter's transformed, as a person's gait
    differs from the normative one (synthetic, not a subject's data):

    * ``scaled_shifted``: 1.2x the amplitude, 3 % of the cycle later, 2 deg more dorsiflexion;
    * ``other_waveform``: 0.85x the amplitude plus a 3-deg second harmonic (another shape of
      stance and push-off, its plantarflexion peak moved)."""
    w = winter_profile()
    ph = np.linspace(0.0, 100.0, 101)
    x = ph / 100.0
    shifted = 1.2 * w.angle_rad((x - 0.03) % 1.0) + np.radians(2.0)
    waveform = 0.85 * w.angle_rad(x) + np.radians(3.0) * np.sin(4.0 * np.pi * x + 1.0)
    return {"scaled_shifted": close_profile(ph, shifted), "other_waveform": close_profile(ph, waveform)}


def walking(cv: float, seed: int, strides: int = 80, dt: float = 1e-3, period_s: float = 1.1, kick: float = 0.0,
            profile: GaitProfile | None = None):
    """An ankle angle (Winter's, or ``profile``) over strides whose periods vary by ``cv`` (seeded):
    t, theta, dtheta and the true phase (analytic: the profile and its derivative at the phase
    within each stride).

    ``kick``: in every stride the gait advances by this fraction of a cycle within 0.1 s from 45 %
    of the stride on (as a torque pulse advances an entraining wearer), the rest of the stride
    being correspondingly slower, so the phase is no longer linear in time within a stride."""
    g = winter_profile() if profile is None else profile
    periods = period_s * (1.0 + cv * np.random.default_rng(seed).standard_normal(strides))
    edges = np.r_[0.0, np.cumsum(periods)]
    t = np.arange(0.0, edges[-1], dt)
    k = np.searchsorted(edges, t, side="right") - 1
    tau = t - edges[k]
    window = np.clip((tau - 0.45 * periods[k]) / 0.1, 0.0, 1.0)
    inside = (window > 0.0) & (window < 1.0)
    phase = np.minimum(tau / periods[k] * (1.0 - kick) + kick * window, np.nextafter(1.0, 0.0))
    rate = (1.0 - kick) / periods[k] + np.where(inside, kick / 0.1, 0.0)
    theta = np.empty_like(t)
    dtheta = np.empty_like(t)
    for i in range(t.size):
        a, d1, _ = eval_profile_all(g.breaks, g.coefficients, phase[i])
        theta[i], dtheta[i] = a, d1 * rate[i]
    return t, theta, dtheta, phase, k


@pytest.mark.parametrize("correction", ["none", "template"])
@pytest.mark.parametrize("cv", [0.0, 0.02])
def test_core_meets_the_bound_with_stride_variability(cv: float, correction: str) -> None:
    # Stride period CV of healthy walking is ~1-3 %; timing alone errs by what the last strides'
    # mean period cannot know of this one, the template correction by much less.
    t, theta, dtheta, phase, stride = walking(cv, seed=7, strides=40)
    est = estimate_phases(t, theta, dtheta, estimator_params(correction=correction))
    steady = t >= 5.0  # after the first push-offs have given a stride period
    err = phase_error(est[steady, 0], phase[steady])
    assert np.all(np.isfinite(err))
    assert rms(err) <= TARGET_RMS
    if cv == 0.0:
        assert rms(err) < 1e-3  # only the 0.621 calibration of the push-off phase remains
        assert np.allclose(est[steady, 2], 1.1, atol=1e-6)
    elif correction == "none":
        assert rms(err) > 2e-3  # it does respond to the variability (the bound is not trivially met)
    else:
        timing = estimate_phases(t, theta, dtheta, estimator_params(correction="none"))
        assert rms(err) < 0.5 * rms(phase_error(timing[steady, 0], phase[steady]))
    away_from_heel_strike = np.abs(phase_error(phase[steady], 0.0)) > 0.05
    assert np.array_equal(est[steady, 1][away_from_heel_strike], stride[steady][away_from_heel_strike])


def test_template_correction_follows_a_gait_advanced_inside_the_stride() -> None:
    # A 5 % advance per stride inside a 0.1 s window (the locked state of a wearer entrained by
    # pulses 50 ms shorter than a 1 s stride): timing alone interpolates linearly between
    # push-offs and misses it; the template correction follows the measured angle.
    t, theta, dtheta, phase, _ = walking(0.01, seed=3, strides=40, period_s=1.0, kick=0.05)
    steady = t >= 5.0
    timing = estimate_phases(t, theta, dtheta, estimator_params(correction="none"))
    template = estimate_phases(t, theta, dtheta, estimator_params(correction="template"))
    e_timing = rms(phase_error(timing[steady, 0], phase[steady]))
    e_template = rms(phase_error(template[steady, 0], phase[steady]))
    assert e_template <= TARGET_RMS and e_template < 0.5 * e_timing, (e_template, e_timing)
    assert e_timing > 0.01  # the within-stride advance is a real error for timing alone


def test_no_gait_gives_nan_and_a_missed_push_off_keeps_the_stride_count() -> None:
    t, theta, dtheta, phase, stride = walking(0.0, seed=1, strides=20, period_s=1.0)
    locked = estimate_phases(t, np.zeros_like(t), np.zeros_like(t))
    assert np.all(np.isnan(locked))
    # one push-off hidden (the ankle held above the level through it): the stride count still holds
    hide = (t > 9.55) & (t < 9.7)
    th = np.where(hide, 0.0, theta)
    est = estimate_phases(t, th, dtheta)
    late = t >= 11.0
    assert np.allclose(est[late, 2], 1.0, atol=1e-6)  # the 2 s interval did not enter the period
    ok = np.abs(phase_error(phase[late], 0.0)) > 0.05
    assert np.array_equal(est[late, 1][ok], stride[late][ok])
    # a long stop: the gait is lost (NaN), then found again at the next push-off
    stop = (t > 12.0) & (t < 15.5)
    est2 = estimate_phases(t, np.where(stop, 0.0, theta), np.where(stop, 0.0, dtheta))
    assert np.all(np.isnan(est2[(t > 14.7) & (t < 15.5), 0]))
    assert np.all(np.isfinite(est2[t > 16.7, 0]))


def _write_playback_bag(path: Path, pp: PlantParams, n: int) -> None:
    """A real rosbag2/MCAP bag of /jlo/state and /jlo/gait/phase of the plant's playback."""
    from jlo_msgs_py.bag.writer import BagWriter
    from rclpy.serialization import serialize_message

    plant = Plant(pp)
    y = run_open_loop(plant, np.zeros(n - 1)).outputs
    period = pp.control_period_ns
    with BagWriter(path) as w:
        st = w.add_topic(topics.STATE, "sensor_msgs/msg/JointState")
        gp = w.add_topic(topics.GAIT_PHASE, "geometry_msgs/msg/Vector3Stamped")
        for k in range(n):
            stamp = k * period
            w.write(st, stamp, serialize_message(convert.state_to_msg(stamp, y[k, :K.N_MEAS])))
            w.write(gp, stamp, serialize_message(convert.gait_to_msg(stamp, y[k, K.Y_PHASE], int(y[k, K.Y_STRIDE]),
                                                                     pp.gait.stride_period_s)))


def test_estimate_on_recorded_playback_meets_the_bound(tmp_path: Path) -> None:
    from jlo_msgs_py.bag import BagReader

    # A stride that is not the estimator's initial guess, a phase offset, encoder quantization.
    pp = load_plant_params({"gait": {"stride_period_s": 1.15, "phase_offset": 0.3},
                            "sensors": {"enabled": True, "ankle_encoder_counts_per_rev": 4096}})
    _write_playback_bag(tmp_path / "walk", pp, 8_000)
    bag = BagReader(tmp_path / "walk")
    state, truth = bag.topic_arrays(topics.STATE), bag.topic_arrays(topics.GAIT_PHASE)
    assert np.array_equal(state.stamp_ns, truth.stamp_ns) and len(state) == 8_000
    est = estimate_phases(state.stamp_ns * 1e-9, state["theta_e_rad"], state["dtheta_e_rad_s"])
    steady = state.stamp_s >= 4.0
    err = phase_error(est[steady, 0], truth["phase"][steady])
    assert rms(err) <= TARGET_RMS
    assert np.allclose(est[steady, 2], 1.15, atol=1e-3)


def test_node_and_estimate_triggered_pulses_equal_offline(ros_context) -> None:
    # The lock-step graph: plant -> phase_estimator -> reference (phase_source: estimate) -> FL.
    ctx = ros_context
    n = 2300
    plant = plant_node(ctx, {"node.max_cycles": n})
    est_node = PhaseEstimatorNode(context=ctx)
    spec = {"pulses.trigger": "gait_phase", "pulses.trigger_phase": 0.7, "pulses.phase_source": "estimate",
            "pulses.first_pulse_start_s": 0.0}
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(spec))
    ctrl = ControllerNode("feedback_linearizing", context=ctx)
    rec = CycleRecorder(ctx)
    estimates: dict[int, tuple[float, float, float]] = {}
    rec.node.create_subscription(
        Vector3Stamped, topics.GAIT_PHASE_ESTIMATE,
        lambda m: estimates.setdefault(convert.ns_from_time(m.header.stamp) // 1_000_000,
                                       (m.vector.x, m.vector.y, m.vector.z)), QoSProfile(depth=1000))
    assert ctrl.autostart() and ref.gait_triggered
    with running(ctx, plant, est_node, ref, ctrl, rec.node) as run:
        assert spin_until(run.ex, lambda: plant.finished, 120.0), f"plant stopped at cycle {plant.plant.cycle}"
        spin_until(run.ex, lambda: len(estimates) >= n, 5.0)
    reference = make_reference("trapezoid_pulses", trigger="gait_phase", trigger_phase=0.7,
                               phase_source="estimate", first_pulse_start_s=0.0)
    offline = simulate(Plant(PlantParams()), FeedbackLinearizing(), reference, n)
    # the node's estimates are the offline core's, bit for bit
    phases, periods = plant_estimated_phases(Plant(PlantParams()), n)
    got = np.array([estimates[k] for k in range(n)])
    assert np.array_equal(got[:, 0], phases, equal_nan=True) and np.array_equal(got[:, 2], periods, equal_nan=True)
    assert np.array_equal(np.array([rec.references[k] for k in range(n)]), offline.references)
    _, commands = rec.single_commands(n)
    assert np.array_equal(commands, offline.commands)
    # no pulse before the first push-off (0.621 s); then one per stride where the estimate passes 0.7,
    # within a cycle of where the true phase does (700 and 1700 ms)
    tau = offline.references[:, 0]
    assert np.all(np.isnan(phases[:600])) and tau[:690].max() == 0.0
    onsets = np.flatnonzero((tau[1:] > 0.0) & (tau[:-1] == 0.0)) + 1
    assert np.all(np.abs(onsets - np.array([700, 1700])) <= 1), onsets
    truth, _ = plant_gait_phases(Plant(PlantParams()), n)
    assert rms(phase_error(phases[1000:], truth[1000:])) <= TARGET_RMS


def test_yaml_equals_defaults_and_bad_values_are_refused() -> None:
    data = yaml.safe_load((CONFIG / "phase_estimator.yaml").read_text())["/**/phase_estimator"]["ros__parameters"]
    assert estimator_params(data) == PhaseEstimatorParams()
    with pytest.raises(ParameterError, match="event_phase"):
        estimator_params(event_phase=1.5)
    with pytest.raises(ParameterError, match="initial_stride_period_s"):
        estimator_params(initial_stride_period_s=3.0, max_stride_period_s=2.0)
    with pytest.raises(ParameterError, match="phase_source"):
        make_reference("trapezoid_pulses", trigger="gait_phase", phase_source="treadmill")


@pytest.mark.parametrize("kick", [0.0, 0.05])
def test_adaptive_oscillator_option_meets_the_bound_and_trails_the_push_off_method(kick: float) -> None:
    # Method adaptive_oscillator (core/adaptive_oscillator.py) on analytic walking,
    # 2 % stride CV (steady) and with a 5 % advance inside each stride (as while entraining)
    t, theta, dtheta, phase, _ = walking(0.02 if kick == 0.0 else 0.01, seed=7, strides=40, kick=kick,
                                         period_s=1.1 if kick == 0.0 else 1.0)
    ao = estimate_phases(t, theta, dtheta, estimator_params(method="adaptive_oscillator"))
    assert np.all(np.isnan(ao[t < 5.0, 0])) and np.all(np.isfinite(ao[t >= 5.0]))  # 5-stride warm-up
    steady = t >= 10.0
    e_ao = rms(phase_error(ao[steady, 0], phase[steady]))
    # the push-off method with the template correction (on the template's own gait; the default,
    # timing alone, is the one that also holds on other gaits: test_error_on_gaits_...)
    e_push = rms(phase_error(estimate_phases(t, theta, dtheta, estimator_params(correction="template"))[steady, 0],
                             phase[steady]))
    assert e_ao <= TARGET_RMS and e_push < e_ao
    assert e_ao > 1e-3  # it is a different method: not the push-off estimate by another name
    assert abs(np.median(ao[steady, 2]) - np.median(np.diff(t[np.flatnonzero(np.diff(phase) < -0.5)]))) < 0.01
    # its stride index advances once per cycle of its phase
    wraps = np.flatnonzero(np.diff(ao[steady, 0]) < -0.5)
    assert np.all(np.diff(ao[steady, 1])[wraps] == 1.0) and np.count_nonzero(np.diff(ao[steady, 1])) == wraps.size
    with pytest.raises(ParameterError, match="method"):
        estimator_params(method="kalman")


@pytest.mark.parametrize("gait", ["scaled_shifted", "other_waveform"])
def test_error_on_gaits_the_template_was_not_made_from(gait: str) -> None:
    """On a gait other than its template (Winter's) timing alone stays within the event phase's
    calibration error (the push-off minimum moved by 3 % of the cycle: a 3 % bias) plus the
    stride variability; the template correction, which assumes the wearer walks the template,
    does not (docs/controllers.md reports all three)."""
    t, theta, dtheta, phase, _ = walking(0.02, seed=7, strides=40, profile=other_gaits()[gait])
    steady = t >= 10.0
    errors = {}
    for name, params in (("none", estimator_params(correction="none")),
                         ("template", estimator_params(correction="template")),
                         ("adaptive_oscillator", estimator_params(method="adaptive_oscillator"))):
        est = estimate_phases(t, theta, dtheta, params)
        err = phase_error(est[steady, 0], phase[steady])
        assert np.all(np.isfinite(err))
        errors[name] = rms(err)
    bound = {"scaled_shifted": 0.035, "other_waveform": 0.015}[gait]
    assert errors["none"] <= bound, errors
    assert errors["template"] > 3 * errors["none"], errors  # the template's assumption, measured
    # the default is the option that holds here (timing alone), not the template's
    assert PhaseEstimatorParams().correction == "none" and PhaseEstimatorParams().method == "push_off"

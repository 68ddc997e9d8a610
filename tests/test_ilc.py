"""Iterative learning control: pd_star_ilc and fl_ilc and their shared learning layer."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from controller_util import CycleRecorder, overrides, plant_node, running
from jlo_controller.controller_node import ControllerNode
from jlo_controller.core import (
    FLILC,
    FeedbackLinearizing,
    PDStarILC,
    available,
    get,
    make_reference,
    references_for,
    simulate,
    simulate_switched,
)
from jlo_controller.core.ilc import butterworth2, filtfilt2
from jlo_controller.reference_node import ReferenceNode
from jlo_model.params import PlantParams, load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from rosutil import spin_until

PERIOD = 975  # cycles between pulse starts (Sec. 5.2: 0.975 s)
FIRST = 500  # first pulse start [cycle]
LOCKED = {"gait": {"mode": "locked"}}  # no wearer motion: every pulse meets the same plant


def _per_pulse_rmse(run, n_pulses: int) -> np.ndarray:
    e = run.references[:, 0] - run.tau_s[:-1]
    return np.array([np.sqrt(np.mean(e[FIRST + j * PERIOD:FIRST + (j + 1) * PERIOD] ** 2)) for j in range(n_pulses)])


def test_zero_phase_q_filter_is_scipys_butterworth_filtfilt() -> None:
    dt = 1e-3
    b0, b1, b2, a1, a2, ok = butterworth2(10.0, dt)
    b, a = scipy.signal.butter(2, 10.0, fs=1.0 / dt)
    assert ok and np.allclose([b0, b1, b2], b, rtol=1e-12) and np.allclose([1.0, a1, a2], a, rtol=1e-12)
    x = np.random.default_rng(3).normal(size=700).cumsum()
    y = x.copy()
    filtfilt2(y, y.size, b0, b1, b2, a1, a2)
    assert np.allclose(y, scipy.signal.filtfilt(b, a, x, padtype=None), rtol=0, atol=1e-9)
    assert not butterworth2(600.0, dt)[-1]  # above Nyquist: no filter


@pytest.mark.parametrize("cls", [PDStarILC, FLILC], ids=["pd_star_ilc", "fl_ilc"])
def test_ilc_converges_on_a_repeating_pulse(cls) -> None:
    """Locked ankle: the pulses repeat exactly, so the per-pulse error must fall as the loop learns."""
    n_pulses = 12
    ref = make_reference("trapezoid_pulses")  # 10 Nm, 0.1 s, 20 ms edges, every 0.975 s from 0.5 s
    plain = simulate(Plant(load_plant_params(LOCKED)), cls(cls.load_params({"ilc": {"enabled": False}})), ref,
                     FIRST + n_pulses * PERIOD)
    ctrl = cls()
    run = simulate(Plant(load_plant_params(LOCKED)), ctrl, ref, FIRST + n_pulses * PERIOD)
    base = _per_pulse_rmse(plain, n_pulses)
    learned = _per_pulse_rmse(run, n_pulses)
    assert np.allclose(base[1:], base[1]), base  # the plain controller does the same every pulse
    assert learned[0] == base[0]  # nothing learned before the first pulse ended
    assert ctrl.pulses_detected == n_pulses and ctrl.updates == n_pulses - 1
    assert learned[-3:].max() < 0.45 * learned[0], learned
    assert np.mean(learned[-3:]) < np.mean(learned[1:4]) < learned[0], learned
    assert 0.0 < ctrl.max_correction_nm < ctrl.params.ilc.correction_limit_nm


def test_correction_stays_bounded_with_a_noisy_loadcell() -> None:
    """Walking, seeded loadcell noise (10x the default std): the correction settles, it does not grow."""
    pp = load_plant_params({"sensors": {"enabled": True, "seed": 7, "loadcell_noise_std_nm": 0.5}})
    plant = Plant(pp)
    ctrl = FLILC()
    n_pulses = 30
    refs = references_for(plant, make_reference("trapezoid_pulses"), FIRST + n_pulses * PERIOD)
    peaks, rmse = [], []
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    for j in range(n_pulses + 1):
        a, b = (0, FIRST) if j == 0 else (FIRST + (j - 1) * PERIOD, FIRST + j * PERIOD)
        run = simulate(plant, ctrl, refs[a:b], reset=False)
        assert run.result.fault_cycle is None
        peaks.append(ctrl.max_correction_nm)
        rmse.append(float(np.sqrt(np.mean((run.references[:, 0] - run.tau_s[:-1]) ** 2))))
    peaks_a = np.array(peaks[2:])
    assert np.all(np.isfinite(peaks_a)) and peaks_a.max() < 0.5 * ctrl.params.ilc.correction_limit_nm
    assert peaks_a[-10:].max() < 1.25 * peaks_a[5:15].max(), peaks_a  # not growing pulse after pulse
    assert np.mean(rmse[-10:]) < 0.7 * rmse[1], rmse  # and still learning through the noise


def test_pulse_starts_come_from_the_reference_on_any_baseline() -> None:
    """Logistic pulses on a 3 Nm baseline, gait-triggered: every start is found, nothing else.
    (Triggered on the plant's true phase: the estimate needs a stride to lock on, which would drop
    the first pulse; what is checked here is the learning layer's pulse detection.)"""
    ref = make_reference({"shape": "logistic_pulses", "offset_nm": 3.0,
                          "pulses": {"trigger": "gait_phase", "trigger_phase": 0.4, "first_pulse_start_s": 0.0,
                                     "phase_source": "truth"}})
    ctrl = FLILC()
    simulate(Plant(PlantParams()), ctrl, ref, 6200)  # strides of 1 s: pulses at 0.4, 1.4, ..., 5.4 s
    assert ctrl.pulses_detected == 6 and ctrl.updates == 5
    sine = FLILC()
    simulate(Plant(PlantParams()), sine, make_reference("sine", amplitude_nm=2.0, frequency_hz=1.0), 3000)
    assert sine.pulses_detected == 0 and sine.updates == 0 and sine.correction().size == 0


def test_the_learned_correction_is_reset_on_takeover() -> None:
    """ILC drives, FL takes over, ILC takes over again: it starts from nothing (the manager's switch)."""
    ref = make_reference("trapezoid_pulses")
    switches = [(FIRST + 4 * PERIOD + 300, 1), (FIRST + 6 * PERIOD + 300, 0)]
    n = FIRST + 9 * PERIOD
    counts = {}
    for reset in (True, False):
        ilc = PDStarILC()
        simulate_switched(Plant(PlantParams()), [ilc, FeedbackLinearizing()], ref, n, switches,
                          reset_on_takeover=reset)
        counts[reset] = (ilc.pulses_detected, ilc.updates)
    # Reset at the second takeover (cycle FIRST + 6.3 periods): pulses 8 and 9 seen, 1 update since.
    assert counts[True] == (2, 1)
    # Without the reset the shadowing learner kept everything from the start (9 pulses, 8 updates).
    assert counts[False] == (9, 8)


def test_registered_under_the_controller_entry_points() -> None:
    names = available()
    assert names["pd_star_ilc"] == "jlo_controller.core.ilc_controllers:PDStarILC"
    assert names["fl_ilc"] == "jlo_controller.core.ilc_controllers:FLILC"
    assert get("pd_star_ilc") is PDStarILC and get("fl_ilc") is FLILC


@pytest.mark.parametrize("name, cls", [("pd_star_ilc", PDStarILC), ("fl_ilc", FLILC)])
def test_lockstep_ros_run_equals_offline_bit_for_bit(ros_context, name: str, cls) -> None:
    """Short pulse period, so the node learns (3 updates) inside the compared run."""
    ctx = ros_context
    n = 1300
    spec = {"pulses.period_s": 0.3, "pulses.first_pulse_start_s": 0.1}
    plant = plant_node(ctx, {"node.max_cycles": n})
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(spec))
    ctrl = ControllerNode(name, context=ctx)
    rec = CycleRecorder(ctx)
    assert ctrl.autostart()
    with running(ctx, plant, ref, ctrl, rec.node) as run:
        assert spin_until(run.ex, lambda: plant.finished, 90.0), f"plant stopped at cycle {plant.plant.cycle}"
        assert spin_until(run.ex, lambda: rec.has_cycles(n), 20.0), "the recorder missed the last cycles"
        node_updates = ctrl.core.updates
    sources, commands = rec.single_commands(n)
    assert set(sources) == {f"/{name}"}
    offline_ctrl = cls()
    offline = simulate(Plant(PlantParams()), offline_ctrl,
                       make_reference("trapezoid_pulses", period_s=0.3, first_pulse_start_s=0.1), n)
    assert np.array_equal(np.array([rec.references[k] for k in range(n)]), offline.references)
    assert np.array_equal(commands, offline.commands)
    assert np.array_equal(rec.state_array(n + 1), offline.outputs[:, :K.N_MEAS])
    assert offline_ctrl.updates == node_updates == 3


@pytest.mark.parametrize("period_s", [0.6, 1.25])
def test_learning_window_adapts_to_the_measured_pulse_period(period_s: float) -> None:
    """window 'period' (the default): the correction is learned over the first 30 % and the last 10 %
    of the pulse period the controller measured in its reference, whatever that period is; with
    'seconds' the same controller keeps the fixed 0.3 s + 0.1 s (a share of the period that changes
    with it)."""
    ref = make_reference({"shape": "trapezoid_pulses", "pulses": {"period_s": period_s}})
    m = int(round(period_s * 1000))
    for window, after, before in (("period", round(0.3 * m), round(0.1 * m)), ("seconds", 300, 100)):
        ctrl = FLILC(FLILC.load_params({"ilc": {"window": window}}))
        simulate(Plant(load_plant_params(LOCKED)), ctrl, ref, FIRST + 3 * m + 50)
        c = ctrl.correction()
        assert ctrl.updates == 3 and c.size == m  # a trial is one measured period
        support = np.flatnonzero(np.abs(c) > 1e-9)
        # learned inside the window; the Q-filter spreads it a little, the window's inside is not 0
        assert np.all(np.abs(c[after + 80:m - before - 80]) < 0.05 * np.abs(c).max()), (window, support)
        assert np.abs(c[:after]).max() > 0.1 and np.abs(c[m - before:]).max() > 0.01, window

"""Entrainment runs: fixed-period torque pulses against the entraining wearer.

For each controller, detuning d and initial gait phase, the plant (``gait.mode: entraining``,
``jlo_sim/core/wearer.py``) walks ``strides`` preferred strides while the reference sends 10 Nm
pulses every T0 - d seconds (time-triggered: the pulses do not follow the gait). Scored per run:

* stride periods, from the oscillator's heel strikes (``Y_HEEL_STRIKE``, exact within the sub-step);
* the gait phase of each pulse onset, time-normalised within the stride that contains it
  ((t_pulse - t_hs,i) / (t_hs,i+1 - t_hs,i), the usual biomechanics convention);
* entrained: over a window of ``window_strides`` consecutive pulses, the mean period of the strides
  that start in it lies within ``period_tolerance`` of the pulse period and the pulse phase drifts
  (unwrapped, first to last pulse) by less than ``drift_threshold`` cycles; the run is entrained
  from the first window from which on every later window passes, and the time to entrain is
  that window's first pulse (stride index and seconds);
* the locked phase: the circular mean of the pulse phases from entrainment on.

With the sensor model on (the scenario's ``realistic`` sensing variant) a run is scored as hardware
would score it: the heel strikes are those of the gait-phase estimator (``core.phase_estimator``,
its defaults, the node's numbers) run on the measured ankle angle and velocity the controller saw
(quantized, filtered), not the oscillator's; the true-phase verdict is kept beside it
(``extra``: ``entrained_truth``, ``locked_phase_truth``).

Pure numpy; runs go through ``jlo_controller.core.simulate``-equivalent compiled closed loop
(``run_closed_loop`` with the controller's law), the same kernel as the ROS plant node.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from jlo_model.params import PlantParams, load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_closed_loop, run_closed_loop_heel_strikes
from jlo_sim.core.plant import Plant

from jlo_controller.core import Controller, Reference, make_reference, references_for

from .errors import RunError
from .offline import make_controller
from .scenario import ControllerSpec, EntrainmentSpec, Scenario

# Recorded columns of an entrainment run: enough to find heel strikes (small for populations).
COLUMNS = (K.Y_STRIDE, K.Y_HEEL_STRIKE)
# ... and with the sensor model on, what the phase estimator needs (the measured ankle).
ESTIMATOR_COLUMNS = (K.Y_STRIDE, K.Y_HEEL_STRIKE, K.Y_THETA_E, K.Y_DTHETA_E)


@dataclass
class EntrainmentRun:
    """One run's per-stride and per-pulse series and its scores."""

    label: str
    detuning_ms: float
    initial_phase: float
    preferred_period_s: float
    pulse_period_s: float
    heel_strikes_s: np.ndarray  # times of the heel strikes in the run [s]
    pulse_onsets_s: np.ndarray  # onsets of the pulses that fall inside a complete stride [s]
    pulse_phases: np.ndarray  # gait phase of each of those onsets [0, 1)
    pulse_strides: np.ndarray  # index (into stride_periods_s) of the stride containing each onset
    entrained: bool = False
    entrained_at_stride: int = -1  # stride containing the first pulse of the first passing window
    entrained_at_s: float = math.nan
    locked_phase: float = math.nan
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def stride_periods_s(self) -> np.ndarray:
        return np.diff(self.heel_strikes_s)

    def summary(self) -> dict[str, Any]:
        sp = self.stride_periods_s
        tail = sp[-min(sp.size, 50):] if sp.size else sp
        return {
            "controller": self.label, "detuning_ms": self.detuning_ms, "initial_phase": self.initial_phase,
            "preferred_period_s": self.preferred_period_s, "pulse_period_s": self.pulse_period_s,
            "strides": int(sp.size), "pulses": int(self.pulse_phases.size),
            "entrained": bool(self.entrained), "entrained_at_stride": int(self.entrained_at_stride),
            "entrained_at_s": _num(self.entrained_at_s), "locked_phase": _num(self.locked_phase),
            "mean_period_last_50_s": _num(float(np.mean(tail)) if tail.size else math.nan),
            **self.extra,
        }


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def heel_strikes(stride: np.ndarray, heel_strike_s: np.ndarray) -> np.ndarray:
    """Heel-strike times from the recorded ``Y_STRIDE`` / ``Y_HEEL_STRIKE`` columns (one per stride
    change; the first entry is the stride the run starts in, virtual when it started mid-stride)."""
    change = np.nonzero(np.diff(stride))[0] + 1
    return np.r_[heel_strike_s[0], heel_strike_s[change]]


def estimated_heel_strikes(t_s: np.ndarray, theta_e: np.ndarray, dtheta_e: np.ndarray) -> np.ndarray:
    """Heel strikes as the gait-phase estimator sees them (``core.phase_estimator``, its defaults) on
    the measured ankle angle and velocity: where its stride index advances, the time minus the phase
    it has grown since (t - phase x period)."""
    from jlo_controller.core.phase_estimator import estimate_phases

    est = estimate_phases(t_s, theta_e, dtheta_e)
    stride = est[:, 1]
    ok = np.isfinite(stride[1:]) & np.isfinite(stride[:-1]) & (stride[1:] > stride[:-1])
    k = np.flatnonzero(ok) + 1
    return t_s[k] - est[k, 0] * est[k, 2]


def pulse_onsets(reference: Reference, t_end_s: float) -> np.ndarray:
    """Onsets of the time-triggered pulses of ``reference`` before ``t_end_s``."""
    pu = reference.params.pulses
    if pu.trigger != "time":
        raise RunError("entrainment runs need time-triggered pulses (pulses.trigger: time)")
    n = int(math.floor((t_end_s - pu.first_pulse_start_s) / pu.period_s)) + 1
    if pu.count > 0:
        n = min(n, pu.count)
    return pu.first_pulse_start_s + pu.period_s * np.arange(max(n, 0))


def pulse_phases(onsets: np.ndarray, strikes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(onsets inside a complete stride, their gait phases, the index of that stride)."""
    i = np.searchsorted(strikes, onsets, side="right") - 1
    ok = (i >= 0) & (i < strikes.size - 1)
    i = i[ok]
    t = onsets[ok]
    phase = (t - strikes[i]) / (strikes[i + 1] - strikes[i])
    return t, phase, i


def circular_mean(phases: np.ndarray) -> float:
    if phases.size == 0:
        return math.nan
    z = np.mean(np.exp(2j * np.pi * phases))
    return float((np.angle(z) / (2.0 * np.pi)) % 1.0)


def score(run: EntrainmentRun, spec: EntrainmentSpec) -> EntrainmentRun:
    """Fill ``entrained``, ``entrained_at_*`` and ``locked_phase`` (criteria in the module doc)."""
    w = spec.window_strides
    ph = run.pulse_phases
    n = ph.size
    run.entrained, run.entrained_at_stride, run.entrained_at_s, run.locked_phase = False, -1, math.nan, math.nan
    if n < w:
        return run
    unwrapped = np.unwrap(2.0 * np.pi * ph) / (2.0 * np.pi)
    strikes = run.heel_strikes_s
    periods = np.diff(strikes)
    ok = np.zeros(n - w + 1, dtype=bool)
    for s in range(n - w + 1):
        drift = abs(unwrapped[s + w - 1] - unwrapped[s])
        first, last = run.pulse_strides[s], run.pulse_strides[s + w - 1]
        mean_t = float(np.mean(periods[first:last + 1]))
        ok[s] = drift < spec.drift_threshold and abs(mean_t - run.pulse_period_s) <= spec.period_tolerance * \
            run.pulse_period_s
    if not ok[-1]:
        return run
    failing = np.nonzero(~ok)[0]
    start = int(failing[-1] + 1) if failing.size else 0
    run.entrained = True
    run.entrained_at_stride = int(run.pulse_strides[start])
    run.entrained_at_s = float(run.pulse_onsets_s[start])
    run.locked_phase = circular_mean(ph[start:])
    return run


# ---- running -------------------------------------------------------------------------------------


def run_plant_params(scenario: Scenario, initial_phase: float, wearer: dict[str, Any] | None = None,
                     preferred_period_s: float | None = None) -> PlantParams:
    """The scenario's plant with the entraining wearer, the initial phase and subject overrides."""
    over: dict[str, Any] = {"gait": {"mode": "entraining", "phase_offset": float(initial_phase)}}
    if preferred_period_s is not None:
        over["gait"]["stride_period_s"] = float(preferred_period_s)
    if wearer:
        over["wearer"] = dict(wearer)
    return load_plant_params(dict(scenario.plant), over)


def pulse_reference(scenario: Scenario, pulse_period_s: float) -> Reference:
    ref = dict(scenario.reference)
    pulses = dict(ref.get("pulses", {}))
    pulses["period_s"] = float(pulse_period_s)
    pulses.setdefault("trigger", "time")
    ref["pulses"] = pulses
    return make_reference(ref)


def n_cycles_for(pp: PlantParams, strides: int) -> int:
    return int(round(strides * pp.gait.stride_period_s * pp.control_rate_hz))


_CONTROLLERS: dict[tuple[str, str], Controller] = {}


def cached_controller(spec: ControllerSpec) -> Controller:
    """The controller core of ``spec``, built once per process (finding a controller's entry point and
    loading its YAML costs ~70 ms; ``reset`` before each run makes a reused core a fresh one)."""
    key = (spec.kind, repr(sorted(spec.params.items())))
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = make_controller(spec)
    return _CONTROLLERS[key]


@dataclass(frozen=True)
class Prepared:
    """The plant parameters, pulse reference and its samples of one (subject, detuning): shared by
    the controllers compared on it. ``plant`` is built once (its kernel data: discretisation,
    gait profile, torque margin) and reset to cycle 0 before each run."""

    params: PlantParams
    reference: Reference
    references: np.ndarray
    detuning_ms: float
    initial_phase: float
    plant: Plant | None = None


def prepare(scenario: Scenario, detuning_ms: float, initial_phase: float = 0.0, wearer: dict[str, Any] | None = None,
            preferred_period_s: float | None = None, strides: int | None = None) -> Prepared:
    en = scenario.entrainment
    pp = run_plant_params(scenario, initial_phase, wearer, preferred_period_s)
    t0 = pp.gait.stride_period_s
    tp = t0 - detuning_ms * 1e-3
    if tp <= 0.0:
        raise RunError(f"detuning {detuning_ms} ms leaves no pulse period (preferred period {t0} s)")
    reference = pulse_reference(scenario, tp)
    n = n_cycles_for(pp, en.strides if strides is None else strides)
    plant = Plant(pp)
    refs = references_for(plant, reference, n)
    return Prepared(pp, reference, refs, float(detuning_ms), float(initial_phase), plant)


def run_prepared(scenario: Scenario, spec: ControllerSpec, prep: Prepared, keep_series: bool = True) -> EntrainmentRun:
    """One entrainment run on the offline core, scored with ``scenario.entrainment``."""
    pp = prep.params
    plant = prep.plant if prep.plant is not None else Plant(pp)
    plant.reset()  # cycle 0: the same state as a new Plant(pp)
    ctrl = cached_controller(spec)
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    if not ctrl.compiled:
        raise RunError(f"controller '{spec.label}' has no compiled law; entrainment runs need one")
    n = prep.references.shape[0]
    all_onsets = pulse_onsets(prep.reference, n * pp.control_period_ns * 1e-9)
    tp = prep.reference.params.pulses.period_s
    extra: dict[str, Any] = {}
    if pp.sensors.enabled:
        res = run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, prep.references,
                              columns=ESTIMATOR_COLUMNS)
        if res.fault_cycle is not None:
            raise RunError(f"controller '{spec.label}' gave a NaN/inf command at cycle {res.fault_cycle}")
        truth_strikes = heel_strikes(res.column(K.Y_STRIDE), res.column(K.Y_HEEL_STRIKE))
        truth = score(EntrainmentRun(spec.label, prep.detuning_ms, prep.initial_phase, pp.gait.stride_period_s, tp,
                                     truth_strikes, *pulse_phases(all_onsets, truth_strikes)), scenario.entrainment)
        strikes = estimated_heel_strikes(res.t_s, res.column(K.Y_THETA_E), res.column(K.Y_DTHETA_E))
        extra = {"phase_source": "estimate", "entrained_truth": bool(truth.entrained),
                 "entrained_at_stride_truth": int(truth.entrained_at_stride),
                 "locked_phase_truth": _num(truth.locked_phase)}
    else:
        # Only the heel strikes are recorded (what heel_strikes() takes from a full Y_STRIDE /
        # Y_HEEL_STRIKE record; the same numbers, tests/test_closed_loop_runners.py).
        strikes, fault = run_closed_loop_heel_strikes(plant, ctrl.law, ctrl.params_array, ctrl.state,
                                                      prep.references)
        if fault is not None:
            raise RunError(f"controller '{spec.label}' gave a NaN/inf command at cycle {fault}")
    onsets, phases, idx = pulse_phases(all_onsets, strikes)
    run = EntrainmentRun(spec.label, prep.detuning_ms, prep.initial_phase, pp.gait.stride_period_s, tp, strikes,
                         onsets, phases, idx, extra=extra)
    score(run, scenario.entrainment)
    if not keep_series:
        periods = np.diff(strikes)
        run = dataclasses.replace(run, heel_strikes_s=strikes[:0], pulse_onsets_s=onsets[:0],
                                  pulse_phases=phases[:0], pulse_strides=idx[:0],
                                  extra={**run.extra, "strides_run": int(periods.size),
                                         "mean_period_last_50_s": _num(float(np.mean(periods[-50:])))})
    return run


def run_one(scenario: Scenario, spec: ControllerSpec, detuning_ms: float, initial_phase: float = 0.0,
            wearer: dict[str, Any] | None = None, preferred_period_s: float | None = None,
            strides: int | None = None, keep_series: bool = True) -> EntrainmentRun:
    """One entrainment run: :func:`prepare` then :func:`run_prepared`."""
    prep = prepare(scenario, detuning_ms, initial_phase, wearer, preferred_period_s, strides)
    return run_prepared(scenario, spec, prep, keep_series)


def run_entrainment(scenario: Scenario, progress: Any = None) -> list[EntrainmentRun]:
    """Every (controller, detuning, initial phase) of an ``entrainment`` scenario."""
    runs = []
    en = scenario.entrainment
    for spec in scenario.controllers:
        for d in en.detunings_ms:
            for ph in en.initial_phases:
                r = run_one(scenario, spec, d, ph)
                runs.append(r)
                if progress is not None:
                    at = f"from stride {r.entrained_at_stride}, locked phase {r.locked_phase:.3f}" if r.entrained \
                        else "not entrained"
                    progress(f"[entrainment] {spec.label} d = {d:g} ms, initial phase {ph:g}: {at}")
    return runs


def ros_check_scenario(scenario: Scenario) -> Scenario:
    """The short lock-step ROS check of an entrainment scenario as a plain scenario (the generic
    runner compares its ROS run with the offline run cycle by cycle): the first controller, the
    entraining plant, pulses at T0 - ``ros_detuning_ms``, ``ros_strides`` strides."""
    en = scenario.entrainment
    pp = run_plant_params(scenario, en.initial_phases[0])
    tp = pp.gait.stride_period_s - en.ros_detuning_ms * 1e-3
    plant = dict(scenario.plant)
    gait = dict(plant.get("gait", {}))
    gait.update({"mode": "entraining", "phase_offset": en.initial_phases[0]})
    plant["gait"] = gait
    ref = dict(scenario.reference)
    ref["pulses"] = {**dict(ref.get("pulses", {})), "period_s": tp}
    duration = en.ros_strides * pp.gait.stride_period_s
    return dataclasses.replace(scenario, name=f"{scenario.name}_ros_check", plant=plant, reference=ref,
                               controllers=scenario.controllers[:1], duration_s=duration,
                               short_duration_s=duration, plots=(), thesis={},
                               entrainment=dataclasses.replace(en, detunings_ms=()))

"""Gait-phase estimators side by side: RMS phase error in % of the cycle.

    .venv/bin/python bench/bench_phase_estimators.py [--strides 60]

Every option of the phase estimator on the same signals, the gaits the estimator's template
(Winter's profile) was **not** made from first, then the template's own gait:

* ``template``: push-off event + timing + the template correction (gain 0.05, the former default);
* ``template, gain 0.01``: the same correction five times weaker;
* ``none``: push-off event + timing alone;
* ``adaptive_oscillator``: the adaptive-oscillator pool.

Signals: analytic walking (``tests/test_phase_estimator.walking``, 1.1 s stride, seeded stride
CV) on ``other_gaits()`` (Winter scaled and shifted, another waveform) and on Winter's profile;
then the entraining wearer (``gait.mode: entraining``, default wearer, FL+FF, 10 Nm pulses every
T0 - d) on the offline core against the oscillator's true phase (``Y_PHASE``, = /jlo/gait/phase),
whose gait is Winter's advanced by the pulses inside each stride. Steady = from t = 10 s on
(after the adaptive oscillator's 5-stride warm-up). An accuracy comparison (no timing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from jlo_controller.core import create, make_reference, references_for
from jlo_controller.core.phase_estimator import estimate_phases, estimator_params, phase_error
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_closed_loop
from jlo_sim.core.plant import Plant

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_phase_estimator import other_gaits, walking  # noqa: E402  (the tests' analytic walking and gaits)

OPTIONS = {
    "template": {"correction": "template"},
    "template, gain 0.01": {"correction": "template", "correction_gain": 0.01},
    "none": {"correction": "none"},
    "adaptive_oscillator": {"method": "adaptive_oscillator"},
}
T_STEADY = 10.0


def rms_pct(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(phase_error(est, truth))))) * 100.0


def entraining(d_ms: float, strides: int) -> tuple[np.ndarray, ...]:
    pp = load_plant_params({"gait": {"mode": "entraining"}})
    plant = Plant(pp)
    ref = make_reference({"shape": "trapezoid_pulses", "pulses": {"period_s": 1.0 - d_ms * 1e-3}})
    refs = references_for(plant, ref, strides * 1000)
    ctrl = create("feedback_linearizing", {"feedforward": True})
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    res = run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, refs,
                          columns=(K.Y_THETA_E, K.Y_DTHETA_E, K.Y_PHASE))
    return res.t_s, res.column(K.Y_THETA_E), res.column(K.Y_DTHETA_E), res.column(K.Y_PHASE)


def cases(strides: int) -> list[tuple[str, tuple[np.ndarray, ...]]]:
    out = []
    n = max(strides, 20)
    for name, profile in other_gaits().items():
        for cv in (0.0, 0.02):
            t, th, dth, ph, _ = walking(cv, seed=7, strides=n, period_s=1.1, profile=profile)
            out.append((f"not the template: {name}, stride CV {cv * 100:g} %", (t, th, dth, ph)))
    for cv in (0.0, 0.01, 0.02, 0.03):
        t, th, dth, ph, _ = walking(cv, seed=7, strides=n, period_s=1.1)
        out.append((f"the template (Winter), stride CV {cv * 100:g} %", (t, th, dth, ph)))
    t, th, dth, ph, _ = walking(0.01, seed=3, strides=n, period_s=1.0, kick=0.05)
    out.append(("the template, 5 % advance inside each stride, CV 1 %", (t, th, dth, ph)))
    for d in (0.0, 25.0, 50.0, 200.0):
        out.append((f"the template, entraining wearer, FL+FF, d = {d:g} ms", entraining(d, strides)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strides", type=int, default=60)
    args = ap.parse_args()
    print(f"RMS phase error [% of the cycle] from t = {T_STEADY:g} s on ({args.strides} strides)")
    print()
    print("| gait | " + " | ".join(OPTIONS) + " |")
    print("|---|" + "---|" * len(OPTIONS))
    worst = {k: 0.0 for k in OPTIONS}
    for label, (t, th, dth, ph) in cases(args.strides):
        steady = t >= T_STEADY
        row = {k: rms_pct(estimate_phases(t, th, dth, estimator_params(**o))[steady, 0], ph[steady])
               for k, o in OPTIONS.items()}
        for k, v in row.items():
            worst[k] = max(worst[k], v)
        print(f"| {label} | " + " | ".join(f"{row[k]:.3f}" for k in OPTIONS) + " |", flush=True)
    print("| **worst of all** | " + " | ".join(f"**{worst[k]:.3f}**" for k in OPTIONS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

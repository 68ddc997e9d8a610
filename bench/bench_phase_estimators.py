"""Gait-phase estimators side by side: RMS phase error in % of the cycle.

    .venv/bin/python bench/bench_phase_estimators.py [--strides 60]

The push-off event estimator (``method: push_off``, the default, with its template correction)
against the adaptive-oscillator pool (``method: adaptive_oscillator``), on the same signals:
analytic walking on Winter's profile with a seeded stride-period CV, and the entraining wearer
(``gait.mode: entraining``, default wearer, FL+FF, 10 Nm pulses every T0 - d) on the offline core,
against the oscillator's true phase (``Y_PHASE``, = /jlo/gait/phase). Steady = from t = 10 s on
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
from test_phase_estimator import walking  # noqa: E402  (the tests' analytic walking)

METHODS = ("push_off", "adaptive_oscillator")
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--strides", type=int, default=60)
    args = ap.parse_args()
    cases = []
    for cv in (0.0, 0.01, 0.02, 0.03):
        t, th, dth, ph, _ = walking(cv, seed=7, strides=max(args.strides, 20), period_s=1.1)
        cases.append((f"analytic walking, 1.1 s, stride CV {cv * 100:g} %", t, th, dth, ph))
    t, th, dth, ph, _ = walking(0.01, seed=3, strides=max(args.strides, 20), period_s=1.0, kick=0.05)
    cases.append(("analytic walking, 5 % advance inside each stride", t, th, dth, ph))
    for d in (0.0, 25.0, 50.0, 200.0):
        cases.append((f"entraining wearer, FL+FF, d = {d:g} ms", *entraining(d, args.strides)))
    print(f"RMS phase error [% of the cycle] from t = {T_STEADY:g} s on")
    print()
    print("| signal | " + " | ".join(METHODS) + " |")
    print("|---|" + "---|" * len(METHODS))
    for label, t, th, dth, ph in cases:
        steady = t >= T_STEADY
        row = [rms_pct(estimate_phases(t, th, dth, estimator_params(method=m))[steady, 0], ph[steady])
               for m in METHODS]
        print(f"| {label} | " + " | ".join(f"{v:.3f}" for v in row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

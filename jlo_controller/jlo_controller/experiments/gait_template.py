"""The gait template of preview's first-stride forecast prior, learned on the training walk.

    .venv/bin/python -m jlo_controller.experiments.gait_template [--scenario tuning] [-o FILE]

What a lab would do with a calibration walk of its wearer before the experiment (the assumption of
``forecast_prior: template``, :mod:`jlo_controller.core.gait_prior`): record the ankle angle, find the
stride period, average the strides. Here the walk is the training scenario's (``tuning``: 1.1 s
strides, its realistic sensors: the quantized ankle encoder, seed 7), never the scored one: its plant
is stepped open loop (the wearer drives the ankle; the motor does not change theta_e) for the
scenario's duration, and only the *measured* ankle angle is used:

1. the stride period P [cycles]: the lag in [forecast_period_min_s, forecast_period_max_s] (preview's
   defaults) that the periodic forecast's stride search (:func:`jlo_controller.core.gait_forecast.stride_lag`)
   finds with the whole record as its history;
2. the template: the record's whole strides folded at P and averaged, sampled at 0, 1, ..., 99 % of
   the cycle (linear interpolation), phase 0 at the record's first cycle (the prior fits the phase).

Written as ``phase_percent,angle_deg`` rows (the format of a gait CSV, :func:`jlo_model.gait.load_csv_profile`),
the default ``forecast_prior_csv`` (``jlo_controller/config/gait_prior_tuning.csv``). The simulated
wearer of the training walk plays the same normative profile (Winter's) as the scored walk, at
another stride period and phase: in simulation the template's shape therefore matches the scored
wearer as well as a calibration walk of the same person can; a person's stride-to-stride and
day-to-day variation is not in it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from jlo_controller.core.gait_prior import TRAINING_TEMPLATE

ROWS = 100


def measured_ankle(scenario_name: str = "tuning") -> tuple[np.ndarray, float, str]:
    """(the measured ankle angle per cycle [rad], the control period [s], the variant's name) of the
    scenario's realistic variant (its ideal one if it has none), its plant stepped open loop."""
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    from .scenario import is_realistic, load_scenario, sensing_variants

    sc = load_scenario(scenario_name)
    variants = sensing_variants(dataclasses.replace(sc, sensing=("ideal", "realistic")))
    v = next((x for x in variants if is_realistic(x)), variants[0])
    pp = v.plant_params()
    dt = pp.control_period_ns * 1e-9
    n = int(round(v.duration_s / dt))
    rec = run_open_loop(Plant(pp), np.zeros(n), columns=(K.Y_THETA_E,)).outputs
    return np.ascontiguousarray(rec[:n, 0]), dt, v.name


def template(theta: np.ndarray, period: int, rows: int = ROWS) -> np.ndarray:
    """The strides of ``theta`` folded at ``period`` cycles and averaged, at phases i / rows [rad]."""
    k = theta.size // period
    if k < 1:
        raise ValueError(f"the record ({theta.size} cycles) is shorter than one stride ({period} cycles)")
    mean = theta[:k * period].reshape(k, period).mean(axis=0)
    x = np.arange(period + 1) / period
    return np.interp(np.arange(rows) / rows, x, np.r_[mean, mean[0]])


def learn(scenario_name: str = "tuning") -> tuple[np.ndarray, str]:
    """(the template at 0, 1, ..., 99 % [deg], the CSV text with its provenance)."""
    from jlo_controller.core import gait_forecast as G
    from jlo_controller.core.preview_params import PreviewParams

    theta, dt, variant = measured_ankle(scenario_name)
    pr = PreviewParams()
    p_min, p_max = int(round(pr.forecast_period_min_s / dt)), int(round(pr.forecast_period_max_s / dt))
    # the periodic forecast's own stride search, over the whole record (the record as its history)
    p = G.stride_lag(theta, theta.size, p_min, p_max, theta.size - p_max)
    if p == 0:
        raise ValueError(f"the record ({theta.size} cycles) is too short or flat to find a stride")
    deg = np.degrees(template(theta, p))
    head = (f"# Gait template of preview's forecast_prior (core/gait_prior.py), learned on the training walk\n"
            f"# '{variant}': its measured ankle angle over {theta.size} cycles, stride period found {p} cycles,\n"
            f"# {theta.size // p} whole strides averaged; phase 0 = the walk's first cycle. Made by\n"
            f"#   .venv/bin/python -m jlo_controller.experiments.gait_template --scenario {scenario_name}\n"
            "phase_percent,angle_deg\n")
    return deg, head + "".join(f"{i},{v:.4f}\n" for i, v in enumerate(deg))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="tuning", help="the training walk (default: tuning)")
    ap.add_argument("-o", "--output", default=str(TRAINING_TEMPLATE), help="CSV to write")
    a = ap.parse_args(argv)
    try:
        _, text = learn(a.scenario)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"gait_template: {exc}", file=sys.stderr)
        return 2
    Path(a.output).write_text(text)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

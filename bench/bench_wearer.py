"""What the realistic rows' error is made of: sensing, the heavier wearer, the wearer-model error.

    .venv/bin/python bench/bench_wearer.py [--seconds 92] [--controllers fl_ff,preview]

The ``pulse_limit`` scenario's run (offline core, every default) for FL+FF and preview (and FL+FF+ILC
with ``--controllers fl_ilc``) under every combination, side by side in one run:

* sensing: ideal, or jlo_sim/config/sensors_realistic.yaml (loadcell noise, quantized encoders,
  velocities as reported);
* the plant's wearer: load transmission ratio 0.19 (the model's) or 0.23 (the realistic rows');
* the controller's wearer: the model as given (0.19), trusted blindly (``wearer_fit_time_constant_s:
  0``); the model made exact by hand (the plant's ratio); or the model's 0.19 with the online fit of
  the ratio (the default);
* preview with and without the wearer plans between the pulses (``wearer_plan_threshold_nm``).

Each row: RMSE over the run, between the pulses and in the pulse windows (scored as the scenario
scores: the delivered torque with realistic sensing), the ratio the fit ended at, and the run's RMSE
over the preview floor of the plant that row ran on (the floor depends on the plant's wearer). The
floors take ~1 min each; ``--no-floor`` leaves them out.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=92.0)
    ap.add_argument("--controllers", default="fl_ff,preview", help="any of fl_ff, preview, fl_ilc")
    ap.add_argument("--no-floor", action="store_true")
    args = ap.parse_args()

    from jlo_controller.experiments import floors
    from jlo_controller.experiments.scenario import ControllerSpec, load_scenario, realistic_sensor_overrides
    from jlo_controller.experiments.scoring import score
    from jlo_msgs_py.config import merge

    base = load_scenario("pulse_limit", {"duration_s": args.seconds})
    sens = realistic_sensor_overrides()
    kinds = {"fl_ff": ("feedback_linearizing", {"feedforward": True}), "preview": ("preview", {}),
             "fl_ilc": ("fl_ilc", {})}
    floor_of: dict[float, float] = {}
    if not args.no_floor:
        for rho in (0.19, 0.23):
            sc = dataclasses.replace(base, plant=merge(dict(base.plant), {"load": {"transmission_ratio": rho}}))
            floor_of[rho] = floors.scenario_floors(sc).preview.rmse_nm
            print(f"preview floor, plant ratio {rho}: {floor_of[rho]:.4f} Nm", flush=True)
    print(f"\n{args.seconds:g} s of pulse_limit, offline\n")
    print("| controller | sensing | plant ratio | controller's wearer | RMSE run | between pulses | pulses "
          "| fitted ratio | / preview floor |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.controllers.split(","):
        kind, prm = kinds[name]
        variants: list[tuple[str, dict[str, Any]]] = [
            ("model 0.19, trusted", {"wearer_fit_time_constant_s": 0.0}),
            ("exact model, trusted", {"wearer_fit_time_constant_s": 0.0, "exact": True}),
            ("model 0.19, fitted", {})]
        if kind == "preview":
            variants = [(f"{v} (no wearer plans)", {**o, "wearer_plan_threshold_nm": 0.0})
                        for v, o in variants] + variants
        for sensing in ("ideal", "realistic"):
            for rho in (0.19, 0.23):
                plant = merge(dict(base.plant), sens if sensing == "realistic" else {})
                plant = merge(plant, {"load": {"transmission_ratio": rho}})
                for label, over in variants:
                    if over.get("exact") and rho == 0.19:
                        continue
                    cp = {**prm, **{k: v for k, v in over.items() if k != "exact"}}
                    if over.get("exact"):
                        cp["model"] = {"load": {"transmission_ratio": rho}}
                    spec = ControllerSpec(label=name, kind=kind, params=cp)
                    sc = dataclasses.replace(base, plant=plant, controllers=(spec,))
                    t0 = time.time()
                    tr, ctrl = _run(sc, spec)
                    s = score(tr, sc).scalars
                    fitted = f"{ctrl.wearer_ratio:.4f}"
                    fl = floor_of.get(rho)
                    ratio_txt = f"{s['rmse_nm'] / fl:.2f}" if fl else "-"
                    print(f"| {name} | {sensing} | {rho} | {label} | {s['rmse_nm']:.4f} | "
                          f"{s['rmse_between_pulses_nm']:.4f} | {s['rmse_pulses_nm']:.4f} | {fitted} | {ratio_txt} |"
                          f"  ({time.time() - t0:.0f} s)", flush=True)


def _run(sc: Any, spec: Any) -> tuple[Any, Any]:
    """One offline run as ``experiments.offline.run_controller`` makes it, with the controller core kept."""
    from jlo_controller.core import simulate
    from jlo_controller.experiments import offline
    from jlo_controller.experiments.trace import from_outputs
    from jlo_sim.core.plant import Plant

    pp = sc.plant_params()
    ctrl = offline.make_controller(spec)
    refs = offline.scenario_references(sc, pp)
    run = simulate(Plant(pp), ctrl, refs, horizon=offline.scenario_horizon(sc, pp, refs.shape[0]))
    res = run.result
    return from_outputs(spec.label, pp.control_period_ns, res.outputs, res.commands, refs), ctrl


if __name__ == "__main__":
    main()

"""Throughput of the entrainment population, side by side: subjects per second.

    .venv/bin/python bench/bench_population.py [--subjects 6] [--strides 300] [--workers 0,1,2]

Runs the ``entrainment_population`` scenario (5 detunings x 3 controllers per subject, ``--strides``
strides each, the scenario's 1 kHz physics) for ``--subjects`` subjects in-process and on an
embedded Dask LocalCluster with 1 and 2 workers, and prints per case the wall time and subjects per
second (including the cluster's start and the workers' first compilation: what a user waits for),
the steady rate (the tasks after each worker's first one) in subjects and control cycles per
second, its ratio to one plain closed loop of the offline core measured in the same run (the
figure of bench_offline.py), whether the rows equal the in-process rows, and the time the full
target (1000 subjects x 5 detunings x 3 controllers x 300 strides) takes at the steady rate. A second table
compares one subject's runs at the scenario's 1 kHz physics with the plant's 4 kHz (same
controller laws at 1 kHz): the control-cycle cost ratio and whether the entrainment outcome agrees.
Timings depend on the machine's load: compare the rows of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from jlo_controller.experiments import population as P
from jlo_controller.experiments.batch import map_tasks
from jlo_controller.experiments.scenario import load_scenario


def timed_task(task: P.Task) -> tuple[list, int, float, float]:
    """(rows, pid, start, end) of one population task on whatever process runs it."""
    t0 = time.time()
    rows = P.run_task(task)
    return rows, os.getpid(), t0, time.time()


def reference_cycles_per_s(seconds: float = 20.0) -> float:
    """Control cycles per second of one normative (4 kHz physics) PD* closed loop, the figure of
    bench_offline.py, measured here side by side with the population."""
    from jlo_controller.core import create, make_reference, references_for
    from jlo_model.params import load_plant_params
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_closed_loop
    from jlo_sim.core.plant import Plant

    ctrl = create("pd_star")
    ref = make_reference({"shape": "trapezoid_pulses"})
    best = 0.0
    for _ in range(3):
        plant = Plant(load_plant_params({}))
        refs = references_for(plant, ref, int(seconds * 1000))
        ctrl.reset(plant.y[:K.N_MEAS].copy())
        t0 = time.perf_counter()
        run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, refs, columns=(K.Y_STRIDE,))
        best = max(best, refs.shape[0] / (time.perf_counter() - t0))
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", type=int, default=6)
    ap.add_argument("--strides", type=int, default=300)
    ap.add_argument("--workers", default="0,1,2", help="comma-separated; 0 = in-process")
    ap.add_argument("--physics-subjects", type=int, default=1, help="subjects of the 1 vs 4 kHz comparison")
    args = ap.parse_args()
    sc = load_scenario("entrainment_population", {"entrainment": {"strides": args.strides,
                                                                  "population": {"subjects": args.subjects}}})
    n_det = len(sc.entrainment.detunings_ms)
    runs_per_subject = n_det * len(sc.controllers)
    cycles_per_subject = runs_per_subject * args.strides * 1000.0  # T0 ~ 1 s at 1 kHz control
    print(f"# entrainment_population: {args.subjects} subjects x {runs_per_subject} runs x {args.strides} strides; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    # warm the in-process compile so the in-process row measures steady work
    P.run_population(dataclasses.replace(sc, entrainment=dataclasses.replace(
        sc.entrainment, strides=2, population=dataclasses.replace(sc.entrainment.population, subjects=1))))
    ref_cps = reference_cycles_per_s()
    tasks = P.tasks_for(sc)
    ref_rows = None
    print(f"reference: one normative 4 kHz PD* closed loop, {ref_cps:.3g} cycles/s (bench_offline.py's figure, "
          "measured now)")
    print()
    print("| workers | wall [s] | subjects/s | steady subjects/s | steady control cycles/s | x reference | "
          "rows equal | 1000 x 5 x 3 x 300 at the steady rate |")
    print("|---|---|---|---|---|---|---|---|")
    for w in (int(x) for x in args.workers.split(",")):
        t0 = time.time()
        out = map_tasks(timed_task, tasks, workers=w, progress=False)
        wall = time.time() - t0
        rows = [r for rows, *_ in out for r in rows]
        if ref_rows is None:
            ref_rows = rows
        # steady: the tasks after each worker's first one (start-up, imports, compilation excluded)
        first: dict[int, float] = {}
        for _rows, pid, _a, b in sorted(out, key=lambda o: o[3]):
            first.setdefault(pid, b)
        later = [o for o in out if o[2] >= first[o[1]]]
        span = max(o[3] for o in out) - min(first.values())
        steady = (len(later) / n_det) / span if later and span > 0 else float("nan")
        cps = steady * cycles_per_subject
        target_min = 1000.0 / steady * (300.0 / args.strides) / 60.0
        print(f"| {w if w else 'in-process'} | {wall:.1f} | {args.subjects / wall:.3f} | {steady:.3f} | {cps:.3g} | "
              f"{cps / ref_cps:.2f} | {rows == ref_rows} | {target_min:.1f} min |", flush=True)
    print(f"# load average after the worker rows: {os.getloadavg()[0]:.1f}", flush=True)
    # 1 kHz vs 4 kHz physics on a few subjects: cost and outcome
    n = args.physics_subjects
    fast = dataclasses.replace(sc, entrainment=dataclasses.replace(
        sc.entrainment, population=dataclasses.replace(sc.entrainment.population, subjects=n)))
    full = dataclasses.replace(fast, plant={**dict(fast.plant), "physics_rate_hz": 4000.0})
    out = {}
    for name, s in (("1 kHz", fast), ("4 kHz", full)):
        t0 = time.perf_counter()
        out[name] = (P.run_population(s), time.perf_counter() - t0)
    same = sum(a["entrained"] == b["entrained"] for a, b in zip(out["1 kHz"][0], out["4 kHz"][0], strict=True))
    dphase = [abs(a["locked_phase"] - b["locked_phase"]) for a, b in zip(out["1 kHz"][0], out["4 kHz"][0], strict=True)
              if a["locked_phase"] is not None and b["locked_phase"] is not None]
    print()
    print("| physics | wall [s] | x 4 kHz | same entrained verdict | max locked-phase difference |")
    print("|---|---|---|---|---|")
    for name in ("4 kHz", "1 kHz"):
        print(f"| {name} | {out[name][1]:.1f} | {out['4 kHz'][1] / out[name][1]:.2f} | "
              f"{same}/{len(out[name][0])} | {max(dphase) if dphase else float('nan'):.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

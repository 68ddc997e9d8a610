"""Throughput of the entrainment population (issue 12), side by side: subjects per second.

    .venv/bin/python bench/bench_population.py [--subjects 6] [--strides 300] [--workers 0,1,2]

Runs the ``entrainment_population`` scenario (5 detunings x 3 controllers per subject, ``--strides``
strides each, the scenario's 1 kHz physics) for ``--subjects`` subjects in-process and on an
embedded Dask LocalCluster with 1 and 2 workers, and prints per case the wall time, subjects per
second (including the cluster's start and the workers' first compilation: what a user waits for),
the ratio to in-process, whether the rows equal the in-process rows, and the time the full target
(1000 subjects x 5 detunings x 3 controllers x 300 strides) would take at that rate. A second table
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
from jlo_controller.experiments.offline import BatchOptions
from jlo_controller.experiments.scenario import load_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", type=int, default=6)
    ap.add_argument("--strides", type=int, default=300)
    ap.add_argument("--workers", default="0,1,2", help="comma-separated; 0 = in-process")
    ap.add_argument("--physics-subjects", type=int, default=2, help="subjects of the 1 vs 4 kHz comparison")
    args = ap.parse_args()
    sc = load_scenario("entrainment_population", {"entrainment": {"strides": args.strides,
                                                                  "population": {"subjects": args.subjects}}})
    runs_per_subject = len(sc.entrainment.detunings_ms) * len(sc.controllers)
    print(f"# entrainment_population: {args.subjects} subjects x {runs_per_subject} runs x {args.strides} strides; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    # warm the in-process compile so the in-process row measures steady work
    P.run_population(dataclasses.replace(sc, entrainment=dataclasses.replace(
        sc.entrainment, strides=2, population=dataclasses.replace(sc.entrainment.population, subjects=1))))
    ref_rows = None
    base = None
    print("| workers | wall [s] | subjects/s | x in-process | rows equal | full target (1000 subjects) |")
    print("|---|---|---|---|---|---|")
    for w in (int(x) for x in args.workers.split(",")):
        t0 = time.perf_counter()
        rows = P.run_population(sc, batch=BatchOptions(workers=w, progress=False))
        wall = time.perf_counter() - t0
        rate = args.subjects / wall
        if ref_rows is None:
            ref_rows, base = rows, rate
        target_min = 1000.0 / rate * (300.0 / args.strides) / 60.0
        print(f"| {w if w else 'in-process'} | {wall:.1f} | {rate:.3f} | {rate / base:.2f} | {rows == ref_rows} | "
              f"{target_min:.1f} min |", flush=True)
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

"""Throughput of the offline batch engine (``jlo_controller.experiments.batch.map_tasks``), side by side.

    .venv/bin/python bench/bench_batch.py [--tasks 24] [--duration 2] [--workers 1,2]

The tasks are robustness-sweep runs (``offline.sweep_task``: one FL+FF run of the pulse experiment
with a perturbed model, ``--duration`` seconds of walking each). The same tasks run

* in-process (``workers=0``),
* on an embedded LocalCluster with 1 worker process, and with 2,

and the script prints, per case, the wall time, tasks per second (including the cluster's start and
the workers' imports and first compilation: what a user waits for) and the steady rate (tasks after
each worker's first one), the ratio to in-process, whether the results equal the in-process ones
bit for bit, and what numba did on the workers: signatures loaded from the on-disk cache and
compiled, in the first task of a worker and in all later tasks (0 compiled = no per-task
recompilation). Timings depend on the machine's load: compare the rows of one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np
from jlo_controller.experiments import offline
from jlo_controller.experiments.batch import map_tasks, numba_compilations
from jlo_controller.experiments.scenario import load_scenario


def timed_task(task: Any) -> tuple[float, int, int, int, float, float]:
    """(rmse, pid, cache hits, compilations, start, end) of one sweep task on whatever process runs it."""
    h0, m0 = numba_compilations()
    t0 = time.time()
    value = offline.sweep_task(task)
    t1 = time.time()
    h1, m1 = numba_compilations()
    return value, os.getpid(), h1 - h0, m1 - m0, t0, t1


def run_case(tasks: list[Any], workers: int) -> dict[str, Any]:
    t0 = time.time()
    out = map_tasks(timed_task, tasks, workers=workers, progress=False)
    wall = time.time() - t0
    values = np.array([o[0] for o in out])
    first: dict[int, int] = {}
    for i, o in enumerate(out):
        if o[1] not in first or o[4] < out[first[o[1]]][4]:
            first[o[1]] = i
    later = [o for i, o in enumerate(out) if i not in first.values()]
    steady = (len(later) / (max(o[5] for o in later) - min(o[4] for o in later))) if later else float("nan")
    return {"workers": workers, "wall": wall, "rate": len(tasks) / wall, "steady": steady, "values": values,
            "first_hits": sum(out[i][2] for i in first.values()),
            "first_compiled": sum(out[i][3] for i in first.values()),
            "later_compiled": sum(o[3] for o in later), "later_hits": sum(o[2] for o in later),
            "processes": len(first)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=24)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per task")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts of the LocalCluster cases")
    a = ap.parse_args(argv)
    sc = load_scenario("robustness", {"duration_s": a.duration, "sweep.runs": a.tasks})
    i_fl = [c.label for c in sc.controllers].index("FL+FF")
    k, p, r = offline.sweep_draws(sc)
    tasks = [(sc, i_fl, (float(k[j]), float(p[j]), float(r[j]))) for j in range(a.tasks)]
    print(f"{a.tasks} tasks: FL+FF sweep runs of {a.duration:g} s each; machine: {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.1f}", flush=True)
    cases = [run_case(tasks, 0)] + [run_case(tasks, int(w)) for w in a.workers.split(",")]
    base = cases[0]
    print(f"{'case':<14} {'wall s':>7} {'tasks/s':>8} {'ratio':>6} {'steady/s':>9} {'ratio':>6} "
          f"{'same':>5} {'numba first task: cached/compiled':>34} {'later tasks: compiled':>22}")
    for c in cases:
        name = "in-process" if c["workers"] == 0 else f"{c['workers']} worker{'s' if c['workers'] > 1 else ''}"
        same = bool(np.array_equal(c["values"], base["values"], equal_nan=True))
        print(f"{name:<14} {c['wall']:7.1f} {c['rate']:8.2f} {c['rate'] / base['rate']:6.2f} {c['steady']:9.2f} "
              f"{c['steady'] / base['steady']:6.2f} {str(same):>5} "
              f"{c['first_hits']:>20}/{c['first_compiled']:<13} {c['later_compiled']:>22}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

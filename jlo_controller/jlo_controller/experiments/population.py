"""Entrainment over a virtual population: subjects x detunings x controllers.

Each virtual subject i is drawn from ``numpy.random.default_rng([population.seed, i])`` only, so a
subject is the same whatever the population size, the order of the tasks, the number of workers
or the scheduler: preferred stride period T0 (normal, clipped to +-3 sd), coupling (lognormal
around the plant's ``wearer.coupling_per_nm_s``), stride-noise CV (uniform), the seed of its
stride noise and its initial gait phase (uniform: the pulses start whatever the gait is doing).
Every (subject, detuning, controller) is one task: an :func:`entrainment.run_one` on the offline
core with pulses at that subject's T0 - d, reduced to one row of scores. The tasks (one per
subject and detuning: its controllers share the pulse samples) go through Dask's
:func:`.batch.map_tasks` (ordered results; embedded LocalCluster, an existing scheduler, or
in-process).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .batch import map_tasks
from .entrainment import circular_mean, prepare, run_prepared
from .offline import BatchOptions
from .scenario import Scenario

Progress = Callable[[str], None]


def draw_subject(scenario: Scenario, index: int) -> dict[str, Any]:
    """Virtual subject ``index``: a function of (population.seed, index) only."""
    po = scenario.entrainment.population
    base = scenario.plant_params().wearer
    rng = np.random.default_rng([po.seed, index])
    t0 = po.preferred_period_mean_s + po.preferred_period_sd_s * float(np.clip(rng.standard_normal(), -3.0, 3.0))
    s2 = math.log1p(po.coupling_cv ** 2)
    coupling = base.coupling_per_nm_s * math.exp(math.sqrt(s2) * float(rng.standard_normal()) - 0.5 * s2)
    noise = float(rng.uniform(po.noise_cv_min, po.noise_cv_max))
    seed = int(rng.integers(0, 2**53 - 1))
    phase = float(rng.uniform(0.0, 1.0))
    return {"subject": int(index), "preferred_period_s": t0, "coupling_per_nm_s": min(coupling, 1.0),
            "stride_noise_cv": noise, "noise_seed": seed, "initial_phase": phase}


@dataclass(frozen=True)
class Task:
    """One (subject, detuning): a run per controller on the same pulses; picklable (plain data)."""

    scenario: Scenario
    subject: dict[str, Any]
    detuning_ms: float


def run_task(task: Task) -> list[dict[str, Any]]:
    """The rows of one task, one per controller: the subject's draws and the run's scores (no
    series: rows stay small)."""
    sc = task.scenario
    s = task.subject
    wearer = {"coupling_per_nm_s": s["coupling_per_nm_s"], "stride_noise_cv": s["stride_noise_cv"],
              "seed": s["noise_seed"]}
    prep = prepare(sc, task.detuning_ms, s["initial_phase"], wearer, s["preferred_period_s"])
    rows = []
    for spec in sc.controllers:
        summ = run_prepared(sc, spec, prep, keep_series=False).summary()
        row = {"subject": s["subject"], "controller": spec.label, "detuning_ms": task.detuning_ms,
               "preferred_period_s": s["preferred_period_s"], "coupling_per_nm_s": s["coupling_per_nm_s"],
               "stride_noise_cv": s["stride_noise_cv"], "initial_phase": s["initial_phase"]}
        for k in ("pulse_period_s", "entrained", "entrained_at_stride", "entrained_at_s", "locked_phase",
                  "mean_period_last_50_s", "strides_run"):
            row[k] = summ.get(k)
        rows.append(row)
    return rows


def warm_up(task: Task) -> None:
    """Run ``task`` for 2 strides here, before an embedded cluster starts its workers: whatever numba
    still has to compile (a fresh clone, an edited core) is compiled once, in this process, and
    written to the on-disk cache, from which every worker then loads it (instead of each worker
    compiling the same functions at the same time). A no-op's cost when the cache is warm."""
    sc = task.scenario
    short = dataclasses.replace(sc, entrainment=dataclasses.replace(sc.entrainment, strides=2))
    run_task(dataclasses.replace(task, scenario=short))


def tasks_for(scenario: Scenario) -> list[Task]:
    """Every task, subject-major (subject, then detuning)."""
    en = scenario.entrainment
    out = []
    for i in range(en.population.subjects):
        subject = draw_subject(scenario, i)
        for d in en.detunings_ms:
            out.append(Task(scenario, subject, float(d)))
    return out


def run_population(scenario: Scenario, progress: Progress | None = None, batch: BatchOptions | None = None
                   ) -> list[dict[str, Any]]:
    """Every row of the population, in task order, computed where ``batch`` says (default: in-process)
    through :func:`.batch.map_tasks`: the same rows whatever the scheduler or number of workers."""
    po = scenario.entrainment.population
    tasks = tasks_for(scenario)
    b = batch if batch is not None else BatchOptions()
    if progress is not None:
        progress(f"[population] {scenario.name}: {po.subjects} subjects x {len(scenario.entrainment.detunings_ms)} "
                 f"detunings x {len(scenario.controllers)} controllers = {len(tasks) * len(scenario.controllers)} "
                 f"runs of {scenario.entrainment.strides} strides")
    if tasks and b.scheduler is None and b.workers != 0 and len(tasks) > 1:
        warm_up(tasks[0])
    results = map_tasks(run_task, tasks, scheduler=b.scheduler, workers=b.workers, progress=b.progress,
                        label=scenario.name)
    return [row for rows in results for row in rows]


def aggregate(rows: Sequence[dict[str, Any]], scenario: Scenario) -> list[dict[str, Any]]:
    """Per (controller, detuning): fraction entrained, time to entrain (median / p90 strides among the
    entrained), the locked phase (circular mean) and the share of locks in the push-off window."""
    lo, hi = scenario.entrainment.push_off_window
    out = []
    for c in scenario.controllers:
        for d in scenario.entrainment.detunings_ms:
            sel = [r for r in rows if r["controller"] == c.label and r["detuning_ms"] == float(d)]
            ent = [r for r in sel if r["entrained"]]
            strides = np.array([r["entrained_at_stride"] for r in ent], dtype=float)
            phases = np.array([r["locked_phase"] for r in ent], dtype=float)
            out.append({
                "controller": c.label, "detuning_ms": float(d), "subjects": len(sel),
                "fraction_entrained": (len(ent) / len(sel)) if sel else None,
                "median_strides_to_entrain": float(np.median(strides)) if strides.size else None,
                "p90_strides_to_entrain": float(np.percentile(strides, 90)) if strides.size else None,
                "locked_phase_mean": circular_mean(phases) if phases.size else None,
                "locked_in_push_off": float(np.mean((phases >= lo) & (phases < hi))) if phases.size else None,
            })
    return out

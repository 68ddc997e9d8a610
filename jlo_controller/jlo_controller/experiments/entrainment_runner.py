"""Run the entrainment scenarios from the experiment command line.

``entrainment``: every controller x detuning x initial phase on the offline core, then (unless
``--offline-only``) one short lock-step ROS run of the first controller at ``ros_detuning_ms``
through the real node graph, compared cycle by cycle with the offline core (the generic runner).
``entrainment_population``: the population on the offline core, on Dask (``batch.map_tasks``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import entrainment, entrainment_report, population
from .errors import AgreementError
from .offline import BatchOptions
from .scenario import Scenario, is_realistic, sensing_variants

Progress = Callable[[str], None]


def is_entrainment(scenario: Scenario) -> bool:
    return bool(scenario.entrainment.detunings_ms)


def run(scenario: Scenario, out_dir: Path, *, ros: bool, progress: Progress, timeout_s: float = 60.0,
        batch: BatchOptions | None = None) -> str:
    """Run one entrainment scenario, write its files; returns its Markdown table. Raises
    ``AgreementError`` when the ROS check disagrees with the offline core. With ``sensing: [ideal,
    realistic]`` each variant writes its own folder (``<name>``, ``<name>_realistic``: the sensor
    model on, scored on the estimated phase) and the table puts the two side by side; the ROS check
    runs the ideal one."""
    if scenario.entrainment.population.subjects > 0:
        return _population(scenario, out_dir, progress, batch)
    variants = sensing_variants(scenario)
    done = [_runs(v, out_dir, ros=ros and not is_realistic(v), progress=progress, timeout_s=timeout_s)
            for v in variants]
    md = "\n".join(m for _, m in done)
    if len(done) == 2:
        side = entrainment_report.sensing_markdown(scenario, done[0][0], done[1][0])
        (out_dir / scenario.name / "sensing.md").write_text(side)
        md = side + "\n" + md
    return md


def _population(scenario: Scenario, out_dir: Path, progress: Progress, batch: BatchOptions | None) -> str:
    t0 = time.monotonic()
    rows = population.run_population(scenario, progress, batch)
    wall = time.monotonic() - t0
    basin = population.aggregate(rows, scenario)
    po = scenario.entrainment.population
    b = batch if batch is not None else BatchOptions()
    where = b.scheduler or ("in-process" if b.workers == 0 else f"LocalCluster, {b.workers or 'all'} workers")
    info = {"wall_s": wall, "runs": len(rows), "subjects_per_s": po.subjects / wall if wall > 0 else None,
            "computed_on": where, "strides": scenario.entrainment.strides}
    folder, md = entrainment_report.write_population(scenario, rows, basin, out_dir, info)
    progress(f"[population] {scenario.name}: {len(rows)} runs in {wall:.1f} s; results in {folder}")
    return md


def _runs(scenario: Scenario, out_dir: Path, *, ros: bool, progress: Progress,
          timeout_s: float) -> tuple[list[entrainment.EntrainmentRun], str]:
    runs = entrainment.run_entrainment(scenario, progress)
    check: dict[str, Any] | None = None
    if ros and scenario.ros:
        from .runner import run_scenario

        sc = entrainment.ros_check_scenario(scenario)
        progress(f"[ros] {scenario.name}: lock-step check, {sc.controllers[0].label}, "
                 f"d = {scenario.entrainment.ros_detuning_ms:g} ms, {sc.duration_s:g} s")
        res = run_scenario(sc, out_dir / scenario.name, ros=True, progress=progress, timeout_s=timeout_s)
        check = {label: {"agree": ag.agree, "cycles": ag.cycles, "max_abs_diff": ag.max_abs_diff}
                 for label, ag in res.agreement.items()}
        bad = [f"{label}: {ag.summary()}" for label, ag in res.agreement.items() if not ag.agree]
        if bad or not res.agreement:
            entrainment_report.write_runs(scenario, runs, out_dir, check)
            raise AgreementError(f"{scenario.name}: the ROS and offline paths disagree: " + "; ".join(bad or
                                                                                                 ["no ROS run"]))
    folder, md = entrainment_report.write_runs(scenario, runs, out_dir, check)
    progress(f"[entrainment] {scenario.name}: {len(runs)} runs; results in {folder}")
    return runs, md

"""Run scenarios through both paths, score them, check agreement, write the outputs."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from pathlib import Path

from . import background, offline
from .background import Background
from .errors import AgreementError
from .report import LEGEND, ScenarioResult, write_tables
from .report_plots import write_plots
from .report_summary import summary_markdown
from .scenario import Scenario
from .scoring import score
from .trace import compare

Progress = Callable[[str], None]


def check_scenario(scenario: Scenario) -> None:
    """Fail early (one clear message) on a controller or reference parameter the scenario gets wrong."""
    offline.check_components(scenario)


@dataclasses.dataclass
class OfflineJobs:
    """A scenario's offline half, handed to the background worker (or done already): the offline
    runs the ROS runs are checked against, and the floors."""

    runs: Future
    floors: Future | None


def submit_offline(scenario: Scenario, bg: Background, progress: Progress) -> OfflineJobs:
    where = " (in a background worker)" if bg.enabled else ""
    for spec in scenario.controllers if not scenario.switch.enabled else scenario.controllers[:1]:
        progress(f"[offline] {scenario.name}: {spec.label} ({scenario.duration_s:g} s){where}")
    runs = bg.submit(offline.run_offline, scenario)
    floors = None
    if scenario.floor:
        from .floors import scenario_floors

        floors = bg.submit(scenario_floors, scenario)
    return OfflineJobs(runs, floors)


def run_scenario(scenario: Scenario, out_dir: Path, *, ros: bool, progress: Progress,
                 timeout_s: float = 60.0, batch: offline.BatchOptions | None = None,
                 namespace: str = "/", plant: str = "sim", foxglove_port: int | None = None,
                 foxglove_params: tuple[str, ...] = (), bg: Background | None = None,
                 jobs: OfflineJobs | None = None) -> ScenarioResult:
    """One scenario through both paths. ``bg``/``jobs``: its offline half was handed to the
    background worker (:func:`run_all`); without them it is done here, first."""
    wall: dict[str, float] = {}
    t0 = time.monotonic()
    if bg is None:
        bg = Background(enabled=False)
    if jobs is None:
        jobs = submit_offline(scenario, bg, progress)
    result = ScenarioResult(scenario, [], [], wall_s=wall)
    done: list = []
    if ros and scenario.ros:
        from . import ros_runner

        t1 = time.monotonic()
        done = ros_runner.run_scenario(scenario, out_dir / "bags" / scenario.name, progress, timeout_s=timeout_s,
                                       namespace=namespace, plant=plant, foxglove_port=foxglove_port,
                                       foxglove_params=foxglove_params, background=bg)
        wall["ros_s"] = time.monotonic() - t1
        result.bags = {d.label: str(d.bag_dir) for d in done}
        for d in done:  # the bags read back on both cores, now that no lock-step run goes on
            d.start_reading(bg)
    t2 = time.monotonic()
    off = result.traces = background.result(jobs.runs, f"running {scenario.name} offline")
    wall["offline_wait_s"] = time.monotonic() - t2  # what was left of the offline runs once the ROS runs ended
    scored = off
    if done:
        read = [d.get(progress if bg.enabled else None) for d in done]
        ros_traces = [tr for tr, _info in read]
        infos = {d.label: info for d, (_tr, info) in zip(done, read, strict=True)}
        if plant == "external":
            result.scores = [score(tr, scenario) for tr in ros_traces]
            _external_notes(result, infos, off, progress)
            result.path = "external"
            result.traces = ros_traces
            return _offline_parts(result, scenario, progress, batch, wall, jobs)
        if scenario.switch.enabled and ros_traces and ros_traces[0].switch_cycles:
            # A live switch lands where the manager puts it (newest cycle + its lead), which is a
            # few cycles after the requested time; the offline path then switches at that cycle.
            k_ros = ros_traces[0].switch_cycles[0]
            k_off = off[0].switch_cycles[0]
            if k_ros != k_off:
                period_s = scenario.plant_params().control_period_ns * 1e-9
                progress(f"[check] {scenario.name}: the manager switched at cycle {k_ros} (requested {k_off}); "
                         "re-running the offline path with the switch at that cycle")
                at = dataclasses.replace(scenario, switch=dataclasses.replace(scenario.switch, at_s=k_ros * period_s))
                off = offline.run_offline(at)
                result.traces = off
        for r_tr, o_tr in zip(ros_traces, off, strict=True):
            ag = compare(r_tr, o_tr)
            result.agreement[r_tr.label] = ag
            progress(f"[check] {scenario.name} / {r_tr.label}: {ag.summary()}")
        scored = ros_traces
        result.path = "ros"
        result.traces = ros_traces
    result.scores = [score(tr, scenario) for tr in scored]
    out = _offline_parts(result, scenario, progress, batch, wall, jobs)
    wall["total_s"] = time.monotonic() - t0
    return out


def _external_notes(result: ScenarioResult, infos: dict[str, dict], off: list, progress: Progress) -> None:
    """What the report says about runs on an external plant instead of the bit-for-bit check."""
    name = result.scenario.name
    for sc, o_tr in zip(result.scores, off, strict=True):
        info = infos.get(sc.label, {})
        late = sum(info.get("late_plans", {}).values())
        sc.scalars["late_plans"] = float(late)
        text = (f"{name} / {sc.label}: external plant ({info.get('plant_mode', '?')}), scored from its cycle "
                f"{info.get('first_cycle', '?')}; not compared with the offline core bit for bit (another plant "
                f"gives other numbers): RMSE {sc.scalars['rmse_nm']:.4f} Nm here, "
                f"{score(o_tr, result.scenario).scalars['rmse_nm']:.4f} Nm offline on the model; cycles without a "
                f"state {info.get('cycles_without_state', 0)}, "
                f"without a command {info.get('cycles_without_command', 0)}"
                + (f"; {late} late plan(s) ran as FL+FF" if info.get("late_plans") else ""))
        result.notes.append(text)
        progress(f"[check] {text}")


def _offline_parts(result: ScenarioResult, scenario: Scenario, progress: Progress,
                   batch: offline.BatchOptions | None, wall: dict[str, float], jobs: OfflineJobs) -> ScenarioResult:
    """The floors, sweeps and sensitivity a scenario asks for (offline, on the model)."""
    if jobs.floors is not None:
        from .floors import add_ratios

        t3 = time.monotonic()
        result.floors = f = background.result(jobs.floors, f"computing the floors of {scenario.name}")
        wall["floor_wait_s"] = time.monotonic() - t3
        progress(f"[floor] {scenario.name}: causal {f.causal.rmse_nm:.4f} Nm, preview {f.preview.rmse_nm:.4f} Nm")
        add_ratios(result)
    if scenario.sweep.runs > 0:
        t2 = time.monotonic()
        result.sweep, result.nominal_sweep = offline.run_sweep(scenario, progress, batch)
        wall["sweep_s"] = time.monotonic() - t2
    if scenario.sensitivity.enabled:
        from .sensitivity import run_sensitivity

        t3 = time.monotonic()
        result.sensitivity = run_sensitivity(scenario, progress, batch)
        wall["sensitivity_s"] = time.monotonic() - t3
    if scenario.tuning.enabled:
        from .tuning import run_tuning

        t4 = time.monotonic()
        result.tuning = run_tuning(scenario, progress, batch)
        wall["tuning_s"] = time.monotonic() - t4
    return result


def run_all(scenarios: Sequence[Scenario], out_dir: Path, *, ros: bool, progress: Progress,
            timeout_s: float = 60.0, batch: offline.BatchOptions | None = None,
            namespace: str = "/", plant: str = "sim", foxglove_port: int | None = None,
            foxglove_params: tuple[str, ...] = (), serial: bool = False) -> list[ScenarioResult]:
    """Every scenario. With ROS runs on the simulated plant (and not ``serial``), two background
    worker processes (:mod:`.background`) first do the offline half of every scenario on both
    cores (the offline runs, the floors), before the first ROS run starts, and read a scenario's
    bags back on both cores after its last ROS run; the ROS runs go one after the other, with
    nothing beside them: offline work beside a lock-step run slowed it 2-3x, reading a bag beside
    it 1.5x, even at the idle scheduling class (bench/bench_main_job.py). The numbers are the same
    either way."""
    parallel = not serial and ros and plant == "sim" and any(sc.ros for sc in scenarios)
    with Background(enabled=parallel, workers=2) as bg:
        jobs: list[OfflineJobs | None] = [None] * len(scenarios)
        if parallel:
            jobs = [submit_offline(sc, bg, progress) for sc in scenarios]
            for sc, job in zip(scenarios, jobs, strict=True):  # all of it before the first ROS run
                background.result(job.runs, f"running {sc.name} offline")
                if job.floors is not None:
                    background.result(job.floors, f"computing the floors of {sc.name}")
        return [run_scenario(sc, out_dir, ros=ros, progress=progress, timeout_s=timeout_s, batch=batch,
                             namespace=namespace, plant=plant, foxglove_port=foxglove_port,
                             foxglove_params=foxglove_params, bg=bg, jobs=job)
                for sc, job in zip(scenarios, jobs, strict=True)]


def write_outputs(results: Sequence[ScenarioResult], out_dir: Path, progress: Progress) -> str:
    for r in results:
        pp = r.scenario.plant_params()
        kp = None
        for c in r.scenario.controllers:
            if c.kind == "feedback_linearizing":
                kp = offline.make_controller(c).params.kp_per_s
                break
        for p in write_plots(r, out_dir, pp, kp):
            progress(f"[plot] {p}")
    for r in results:
        if r.tuning is not None:
            from .tuning import write_choice

            progress(f"[tuning] the choices: {write_choice(r.tuning, out_dir)}")
    md, js = write_tables(results, out_dir)
    progress(f"[table] {md}, {js}")
    return (summary_markdown(results) + "\n\n" + LEGEND + f"\nEvery number per metric, between the pulses, both "
            f"floors, the limits: {md}\n")


def raise_on_disagreement(results: Sequence[ScenarioResult]) -> None:
    bad = [f"{r.scenario.name}/{label}: {ag.summary()}" for r in results for label, ag in r.agreement.items()
           if not ag.agree]
    if bad:
        raise AgreementError("the ROS and offline paths disagree: " + "; ".join(bad))

"""Where preview loses against the preview floor: the pulse windows segment by segment, the plan's own
prediction against what the plant delivered, and what the plan's limit margin costs.

    .venv/bin/python bench/bench_preview_gap.py [--scenario pulse_limit] [--margins 0.8,0.9,1.0]
                                                [--sensing ideal,realistic] [--no-floor]
    .venv/bin/python bench/bench_preview_gap.py --plan-time --duration 10 --sensing realistic [--baseline REV]

For each sensing variant of the scenario (offline core, every default; the realistic variant is the
scenario's own: jlo_sim/config/sensors_realistic.yaml and its ``realistic_plant``):

1. the floors of that plant (core/bounds.py): the preview floor at the drive's limits, and the same
   optimum at ``limit_margin`` x the limits (the limits the plan is made with);
2. the squared error of each series summed per segment of the run and divided by the run's cycles
   (so the rows add up to the MSE; RMSE = the root of the column's sum): the 0.15 s before each pulse,
   its rise, plateau and fall (from the reference's own shape), the 0.1 s after it (the scored pulse
   tail), the next 0.15 s, and the rest (between the pulses). Series: preview as delivered (the scored
   torque), the plan's own prediction (the torque of the plan driving each cycle, NaN where no plan
   drives), both floors, the causal floor;
3. preview's run at each ``--margins`` value: delivered RMSE next to the plan's predicted one, and
   the delivered / plan ratio of the rise and plateau segments (how well the plant follows the plan);
4. per pulse, the excess of the delivered error over the margin floor's: the largest ones, and the
   first two pulses (inside the first stride, before the wearer forecast has a stride of history).

The plan is observed, not changed: each plan :class:`~jlo_controller.core.preview.Preview` installs is
copied as it is installed. The floors take ~30-60 s each on a 92 s run; ``--no-floor`` skips them.
Every figure is deterministic (offline, ``late_plan: wait``), so the load only changes the time.

``--plan-time`` times the plans instead (wall time, so it depends on the load: print it beside): each
plan of the run made again with both plan spaces on the same inputs, and how many took longer than the
``plan_delay_cycles`` cycles a plan has before it drives -- on a plant on wall time (``late_plan:
fall_back``) those would be dropped and their pulse run as FL+FF.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from typing import Any

import numpy as np

SEGMENTS = ("0.15 s before", "rise", "plateau", "fall", "0.1 s after", "0.1-0.25 s after", "between")


def segments(tau_des: np.ndarray) -> np.ndarray:
    """Segment index (SEGMENTS) of every cycle of a pulse run."""
    from jlo_controller.core.bounds import departures

    n = tau_des.size
    seg = np.full(n, 6)
    for i0, i1 in departures(tau_des):
        w = tau_des[i0:i1]
        top = np.flatnonzero(np.abs(w - w.max()) <= 1e-9)
        a, b = i0 + int(top[0]), i0 + int(top[-1]) + 1
        seg[max(0, i0 - 150):i0] = 0
        seg[i0:a] = 1
        seg[a:b] = 2
        seg[b:i1] = 3
        seg[i1:i1 + 100] = 4
        seg[i1 + 100:i1 + 250] = 5
    return seg


def run_preview(sc: Any, params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
    """(scored torque, tau_des, the plan's torque per cycle, the controller) of one offline preview run."""
    from jlo_controller.core import simulate
    from jlo_controller.experiments import offline
    from jlo_controller.experiments.scenario import ControllerSpec
    from jlo_controller.experiments.scoring import scored_torque
    from jlo_controller.experiments.trace import from_outputs
    from jlo_sim.core.plant import Plant

    spec = ControllerSpec(label="Preview", kind="preview", params=params)
    pp = sc.plant_params()
    ctrl = offline.make_controller(spec)
    plans: list[tuple[int, np.ndarray]] = []
    install = ctrl._install

    def observed(plan: Any, apply_from: int) -> None:
        if plan is not None:
            plans.append((max(apply_from, plan[3]), plan[3], plan[0].copy()))
        install(plan, apply_from)

    ctrl._install = observed
    refs = offline.scenario_references(sc, pp)
    res = simulate(Plant(pp), ctrl, refs, horizon=offline.scenario_horizon(sc, pp, refs.shape[0])).result
    tr = from_outputs(spec.label, pp.control_period_ns, res.outputs, res.commands, refs)
    n = tr.n
    plan = np.full(n, np.nan)
    for j, (apply, first, tau) in enumerate(plans):
        end = first + tau.size if j + 1 == len(plans) else min(first + tau.size, plans[j + 1][0])
        idx = np.arange(apply, min(end, n))
        plan[idx] = tau[idx - first]
    return scored_torque(tr, sc), tr.tau_des, plan, ctrl


def table(tau_des: np.ndarray, series: dict[str, np.ndarray]) -> list[str]:
    n = tau_des.size
    seg = segments(tau_des)
    rows = ["| segment | cycles | " + " | ".join(series) + " |", "|---|---|" + "---|" * len(series)]
    for s, name in enumerate(SEGMENTS):
        m = seg == s
        cells = []
        for v in series.values():
            e = (v - tau_des)[m]
            e = e[np.isfinite(e)]
            cells.append(f"{np.sum(e * e) / n:.5f}")
        rows.append(f"| {name} | {int(m.sum())} | " + " | ".join(cells) + " |")
    tot = []
    for v in series.values():
        e = v - tau_des
        e = e[np.isfinite(e)]
        tot.append(f"**{math.sqrt(np.sum(e * e) / n):.4f}**")
    rows.append("| RMSE over the run | " + f"{n} | " + " | ".join(tot) + " |")
    return rows


def seg_sum(v: np.ndarray, tau_des: np.ndarray, seg: np.ndarray, which: tuple[int, ...]) -> float:
    m = np.isin(seg, which)
    e = (v - tau_des)[m]
    e = e[np.isfinite(e)]
    return float(np.sum(e * e))


def baseline_module(rev: str) -> Any:
    """core/preview_drive.py as it is at git revision ``rev``, imported as a module beside the current one
    (numba compiles it on first use; its cache goes next to the temporary copy)."""
    import importlib.util
    import subprocess
    import tempfile
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    rel = "jlo_controller/jlo_controller/core/preview_drive.py"
    src = subprocess.run(["git", "-C", str(repo), "show", f"{rev}:{rel}"], capture_output=True, text=True,
                         check=True).stdout
    path = Path(tempfile.mkdtemp(prefix="preview_drive_baseline_")) / "preview_drive_baseline.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("jlo_controller.core.preview_drive_baseline", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def plan_times(sc: Any, extra: dict[str, Any], baseline: str = "") -> None:
    """Wall time of each plan of a run, made again with both plan spaces on the same inputs, interleaved
    (position, command, position, ...), each in this thread; with ``baseline`` (a git revision) also the
    command plan of core/preview_drive.py at that revision, and how far its plans are from the current ones."""
    import functools

    from jlo_controller.core import preview as P

    jobs: list[functools.partial[Any]] = []
    make = P.Preview._job

    def recorded(self: Any, *args: Any) -> Any:
        job = make(self, *args)
        jobs.append(job)
        return job

    P.Preview._job = recorded  # type: ignore[method-assign]
    try:
        run_preview(sc, dict(extra))
    finally:
        P.Preview._job = make  # type: ignore[method-assign]
    current = P.PD
    spaces: dict[str, tuple[str, Any]] = {"position": ("position", current), "command": ("command", current)}
    if baseline:
        spaces[f"command at {baseline}"] = ("command", baseline_module(baseline))
    times: dict[str, list[float]] = {name: [] for name in spaces}
    diff_tau: list[float] = []
    diff_du: list[float] = []
    for job in jobs:
        plans = {}
        for name, (space, mod) in spaces.items():
            pr = dataclasses.replace(job.args[0], plan_space=space)
            P.PD = mod
            try:
                t0 = time.perf_counter()
                plans[name] = job.func(pr, *job.args[1:])
                times[name].append(time.perf_counter() - t0)
            finally:
                P.PD = current
        if baseline and plans["command"] is not None:
            ref = plans[f"command at {baseline}"]
            diff_tau.append(float(np.max(np.abs(plans["command"][0] - ref[0]))))
            diff_du.append(float(np.max(np.abs(plans["command"][2] - ref[2]))))
    print(f"\n{len(jobs)} plans of {sc.name} ({sc.duration_s:g} s), each made with every plan space, interleaved, "
          f"in one thread [ms] (the first plan, a compile or a cache load, left out):\n")
    # the time a plan has: from the cycle it is made to the cycle it drives (late_plan: fall_back drops it
    # after that on a plant on wall time), at the scenario's control rate
    pr0 = jobs[0].args[0]
    budget_ms = pr0.plan_delay_cycles * sc.plant_params().control_period_ns * 1e-6
    print(f"| plan | median | p95 | max | over the {budget_ms:g} ms a plan has ({pr0.plan_delay_cycles} cycles) |")
    print("|---|---|---|---|---|")
    for name, v in times.items():
        ms = np.array(v[1:]) * 1e3
        over = int(np.sum(ms > budget_ms))
        print(f"| {name} | {np.median(ms):.2f} | {np.percentile(ms, 95):.2f} | {ms.max():.2f} | "
              f"{over} of {ms.size} ({100.0 * over / ms.size:.0f} %) |")
    pos = np.array(times["position"][1:])
    for name, v in times.items():
        if name != "position":
            ratio = np.array(v[1:]) / pos
            print(f"\n{name} / position per plan: median {np.median(ratio):.2f}, p95 {np.percentile(ratio, 95):.2f}")
    if baseline:
        bt = np.array(times[f"command at {baseline}"][1:]) / np.array(times["command"][1:])
        print(f"command at {baseline} / command per plan: median {np.median(bt):.2f}, p95 {np.percentile(bt, 95):.2f}")
        if diff_tau:
            print(f"the plans against those at {baseline}: max |tau_plan difference| {max(diff_tau):.3g} Nm, max "
                  f"|command difference| {max(diff_du):.3g} rad/s over {len(diff_tau)} plans")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="pulse_limit")
    ap.add_argument("--margins", default="0.8,0.9,1.0")
    ap.add_argument("--sensing", default="ideal,realistic")
    ap.add_argument("--no-floor", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a preview parameter for every run (YAML value), e.g. --set plan_space=command")
    ap.add_argument("--duration", type=float, default=0.0, help="run this many seconds (0: the scenario's)")
    ap.add_argument("--plan-time", action="store_true",
                    help="only time the plans: the plans of the run (of --sensing's first variant) re-made with "
                         "plan_space position and command, interleaved on the same inputs")
    ap.add_argument("--baseline", default="", metavar="REV",
                    help="with --plan-time: also time core/preview_drive.py of git revision REV on the same inputs "
                         "and compare its plans with the current ones")
    a = ap.parse_args()
    import yaml

    extra: dict[str, Any] = {}
    for item in a.set:
        name, _, value = item.partition("=")
        extra[name] = yaml.safe_load(value)

    from jlo_controller.core import bounds as B
    from jlo_controller.core.preview import PreviewParams
    from jlo_controller.experiments import floors
    from jlo_controller.experiments.scenario import is_realistic, load_scenario, sensing_variants
    from jlo_sim.core.plant import Plant

    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    base = load_scenario(a.scenario)
    if a.duration > 0:
        base = dataclasses.replace(base, duration_s=a.duration)
    margin0 = float(extra.get("limit_margin", PreviewParams().limit_margin))
    want = set(a.sensing.split(","))
    for sc in sensing_variants(dataclasses.replace(base, sensing=("ideal", "realistic"))):
        tag = "realistic" if is_realistic(sc) else "ideal"
        if tag not in want:
            continue
        if a.plan_time:
            plan_times(sc, extra, a.baseline)
            break
        t0 = time.time()
        tau, td, plan, ctrl = run_preview(sc, dict(extra))
        e = tau - td
        print(f"\n## {sc.name} ({tag}), preview with its defaults and {extra} (limit_margin {margin0}): RMSE "
              f"{math.sqrt(np.mean(e * e)):.4f} Nm, {ctrl.counters()}, fitted wearer ratio {ctrl.wearer_ratio:.4f} "
              f"({time.time() - t0:.0f} s)", flush=True)
        series: dict[str, np.ndarray] = {"preview (delivered)": tau, "its plan (predicted)": plan}
        if not a.no_floor:
            t0 = time.time()
            pp = sc.plant_params()
            fl = floors.scenario_floors(sc)
            r, tse, x0 = B.wearer_of_plant(Plant(pp), td.size)
            m = B.FloorModel.from_plant(pp)
            mm = dataclasses.replace(m, velocity_limit_rad_s=m.velocity_limit_rad_s * margin0,
                                     acceleration_limit_rad_s2=m.acceleration_limit_rad_s2 * margin0)
            fm = B.floor(td, r, tse, mm, "preview", x0, base=B.no_pulse_trajectory(td, r, tse, mm, x0))
            series[f"preview floor at {margin0} x the limits"] = fm.tau_s
            series["preview floor"] = fl.preview.tau_s
            series["causal floor"] = fl.causal.tau_s
            print(f"floors: preview {fl.preview.rmse_nm:.4f} Nm, at {margin0} x the limits {fm.rmse_nm:.4f} Nm "
                  f"({fm.rmse_nm / fl.preview.rmse_nm:.2f}x), causal {fl.causal.rmse_nm:.4f} Nm; preview delivered "
                  f"{math.sqrt(np.mean(e * e)) / fl.preview.rmse_nm:.2f}x the preview floor ({time.time() - t0:.0f} s)",
                  flush=True)
        print("\nsquared error per segment / cycles of the run [Nm^2] (the rows add up to the MSE):\n")
        print("\n".join(table(td, series)), flush=True)
        seg = segments(td)
        if not a.no_floor:
            ref = series[f"preview floor at {margin0} x the limits"]
            wins = B.departures(td)
            exc = []
            for j, (i0, i1) in enumerate(wins):
                lo, hi = max(0, i0 - 150), min(td.size, i1 + 250)
                exc.append((j, float(np.sum((tau[lo:hi] - td[lo:hi]) ** 2) - np.sum((ref[lo:hi] - td[lo:hi]) ** 2))))
            total = float(np.sum(e * e))
            big = sorted(exc, key=lambda x: -x[1])[:5]
            print(f"\nper pulse (0.15 s before to 0.25 s after), delivered minus the margin floor, squared error "
                  f"summed over the cycles [Nm^2] (the run's: {total:.0f}): first two pulses {exc[0][1]:.0f}, "
                  f"{exc[1][1]:.0f}; "
                  f"largest {', '.join(f'pulse {j}: {v:.0f}' for j, v in big)}; median "
                  f"{float(np.median([v for _, v in exc])):.1f}", flush=True)
        print(f"\nlimit_margin (offline, {sc.name}): delivered RMSE, the plan's predicted RMSE, delivered / predicted "
              "error of the rise + plateau:\n")
        print("| limit_margin | delivered [Nm] | plan predicted [Nm] | rise + plateau delivered / predicted |")
        print("|---|---|---|---|")
        for mg in (float(x) for x in a.margins.split(",")):
            tau_m, td_m, plan_m, _ = run_preview(sc, {**extra, "limit_margin": mg})
            pe = plan_m - td_m
            pe = pe[np.isfinite(pe)]
            d_rp = seg_sum(tau_m, td_m, seg, (1, 2))
            p_rp = seg_sum(plan_m, td_m, seg, (1, 2))
            delivered = math.sqrt(np.mean((tau_m - td_m) ** 2))
            predicted = math.sqrt(np.sum(pe * pe) / td_m.size)
            print(f"| {mg:g} | {delivered:.4f} | {predicted:.4f} | {d_rp / p_rp:.2f} |", flush=True)
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

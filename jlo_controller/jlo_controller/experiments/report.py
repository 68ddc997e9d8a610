"""Results tables (Markdown, JSON) beside the thesis's numbers, and the result types they are made of.

Pure: scores in, text and files out. The plots of the same results: :mod:`.report_plots`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from jlo_msgs_py.atomic import atomic_write_text

from .scenario import Scenario
from .scoring import Score
from .trace import Agreement, RunTrace

# Column headings of the metrics in the tables.
METRIC_TITLES = {
    "rmse_nm": "RMSE run [Nm]",
    "rmse_pulses_nm": "RMSE pulses [Nm]",
    "rmse_between_pulses_nm": "RMSE between pulses [Nm]",
    "rmse_phase_averaged_nm": "RMSE stride-avg [Nm]",
    "rise_time_s": "rise 10-90 % [ms]",
    "overshoot_percent": "overshoot [%]",
    "settling_time_s": "settling 2 % [ms]",
}
MS_METRICS = ("rise_time_s", "settling_time_s")
# What the summary table's columns mean (printed under it and in results.md).
LEGEND = ("RMSE: the spring torque against the reference over the whole run. Realistic: the sensors of "
          "jlo_sim/config/sensors_realistic.yaml and the scenario's realistic_plant (headline: a heavier wearer "
          "than the controllers' model), scored on the torque the wearer receives. / preview floor: that RMSE "
          "divided by the lowest one found for any motor trajectory within the drive's limits that knows the "
          "reference ahead (floor (causal): one that does not). ROS == offline: the run through the ROS node "
          "graph (bag) gave the offline core's numbers bit for bit.")


@dataclass
class SweepResult:
    """Robustness sweep: one row per perturbed run."""

    label: str
    k_scale: np.ndarray
    p_scale: np.ndarray
    r_scale: np.ndarray
    rmse_nm: np.ndarray
    faults: int = 0
    draws: dict[str, np.ndarray] = field(default_factory=dict)  # every scale of every run (offline.DRAWS)

    def summary(self) -> dict[str, float]:
        x = self.rmse_nm[np.isfinite(self.rmse_nm)]
        if x.size == 0:
            return {"runs": float(self.rmse_nm.size), "faults": float(self.faults)}
        q = np.percentile(x, [0, 5, 25, 50, 75, 95, 100])
        return {"runs": float(self.rmse_nm.size), "faults": float(self.faults), "mean": float(x.mean()),
                "min": q[0], "p5": q[1], "p25": q[2], "median": q[3], "p75": q[4], "p95": q[5], "max": q[6]}


@dataclass
class ScenarioResult:
    scenario: Scenario
    scores: list[Score]
    traces: list[RunTrace]
    agreement: dict[str, Agreement] = field(default_factory=dict)  # label -> ROS vs offline
    sweep: list[SweepResult] = field(default_factory=list)
    nominal_sweep: dict[str, float] = field(default_factory=dict)  # label -> RMSE with the exact model
    path: str = "offline"  # 'ros' when the scores come from the bags
    wall_s: dict[str, float] = field(default_factory=dict)
    bags: dict[str, str] = field(default_factory=dict)
    plots: list[str] = field(default_factory=list)
    sensitivity: Any = None  # sensitivity.SensitivityResult
    tuning: Any = None  # tuning.TuningResult
    floors: Any = None  # experiments.floors.Floors when the scenario asks for them
    notes: list[str] = field(default_factory=list)  # said under the table (a run on an external plant)


def _fmt(metric: str, v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if metric in MS_METRICS:
        return f"{1e3 * v:.1f}"
    if metric == "overshoot_percent":
        return f"{v:.1f}"
    return f"{v:.4f}"


def comparison_rows(result: ScenarioResult) -> list[dict[str, Any]]:
    """One row per (controller, metric) that the thesis reports, plus our other headline metrics."""
    rows = []
    sc = result.scenario
    for s in result.scores:
        thesis = sc.thesis.get(s.label, {})
        for metric in METRIC_TITLES:
            ours = s.scalars.get(metric, math.nan)
            if metric not in thesis and (ours is None or math.isnan(ours)):
                continue
            ref = thesis.get(metric)
            rows.append({"scenario": sc.name, "figure": sc.figure, "controller": s.label, "metric": metric,
                         "ours": None if math.isnan(ours) else ours, "thesis": ref,
                         "ratio": (ours / ref) if (ref and not math.isnan(ours)) else None})
    return rows


def markdown(results: Sequence[ScenarioResult]) -> str:
    out = ["| scenario | thesis | controller | metric | this project | thesis value | ours / thesis |",
           "|---|---|---|---|---|---|---|"]
    for r in results:
        for row in comparison_rows(r):
            m = row["metric"]
            ratio = "-" if row["ratio"] is None else f"{row['ratio']:.2f}"
            out.append(f"| {row['scenario']} | {row['figure']} | {row['controller']} | {METRIC_TITLES[m]} | "
                       f"{_fmt(m, row['ours'])} | {_fmt(m, row['thesis'])} | {ratio} |")
    text = "\n".join(out)
    extra = []
    side = sensing_markdown(results)
    if side:
        extra.append(side)
    for r in results:
        if r.floors is not None:
            from .floors import floors_markdown

            extra.append(floors_markdown(r))
        if r.sweep:
            extra.append(sweep_markdown(r))
        if r.sensitivity is not None:
            from .sensitivity import markdown as sensitivity_markdown

            extra.append(sensitivity_markdown(r.sensitivity))
        if r.tuning is not None:
            from .tuning import markdown as tuning_markdown

            extra.append(tuning_markdown(r.tuning))
        for label, ag in r.agreement.items():
            extra.append(f"- {r.scenario.name} / {label}: {ag.summary()}")
        extra.extend(f"- {note}" for note in r.notes)
        lim = limits_markdown(r)
        if lim:
            extra.append(lim)
    return text + ("\n\n" + "\n\n".join(extra) if extra else "") + "\n"


def sensing_markdown(results: Sequence[ScenarioResult]) -> str:
    """Ideal and realistic sensing side by side, one row per controller, for every scenario that ran
    both (``sensing: [ideal, realistic]``; the realistic run is ``<name>_realistic``)."""
    from .scenario import REALISTIC_SUFFIX

    by_name = {r.scenario.name: r for r in results}
    blocks = []
    for r in results:
        real = by_name.get(r.scenario.name + "_realistic")
        if real is None or r.scenario.name.endswith("_realistic"):
            continue
        rows = [f"Ideal and realistic sensing ({r.scenario.name}, scored from {r.path} / {real.path}). "
                "'delivered' = the torque the wearer receives (r F_s,m - r F_s,e from the plant's internals), "
                "'loadcell' = what the loadcell reads (noise and offset included: what the controller saw); with "
                "ideal sensing the two are equal. Realistic = jlo_sim/config/sensors_realistic.yaml:", "",
                "| controller | ideal: RMSE run [Nm] | realistic: RMSE run, delivered [Nm] | realistic: RMSE run, "
                "loadcell [Nm] | ideal: between pulses [Nm] | realistic: between pulses, delivered [Nm] |",
                "|---|---|---|---|---|---|"]
        real_scores = {s.label.removesuffix(REALISTIC_SUFFIX): s.scalars for s in real.scores}
        for sc in r.scores:
            d = sc.scalars
            q = real_scores.get(sc.label, {})
            rows.append(f"| {sc.label} | {_fmt('rmse_nm', d.get('rmse_nm'))} | {_fmt('rmse_nm', q.get('rmse_nm'))} | "
                        f"{_fmt('rmse_nm', q.get('rmse_loadcell_nm'))} | "
                        f"{_fmt('rmse_nm', d.get('rmse_between_pulses_nm'))} | "
                        f"{_fmt('rmse_nm', q.get('rmse_between_pulses_nm'))} |")
        blocks.append("\n".join(rows))
    return "\n\n".join(blocks)


def limits_markdown(result: ScenarioResult) -> str:
    if result.scenario.name and "limits" not in result.scenario.plots:
        return ""
    rows = [f"Limit hits in {result.scenario.name} (cycles active / separate episodes):", "",
            "| controller | acceleration | velocity | position | torque | load model range |",
            "|---|---|---|---|---|---|"]
    for s in result.scores:
        b = s.limits.by_limit
        cells = [f"{b[k].cycles} / {b[k].hits}" if k in b else "-" for k in
                 ("acceleration", "velocity", "position", "torque", "load_model_range")]
        rows.append(f"| {s.label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def sweep_markdown(result: ScenarioResult) -> str:
    sw = result.scenario.sweep
    rows = [f"Robustness sweep ({result.scenario.name}): controller model perturbed against the plant, "
            f"k_s,m x U[{1 - sw.spring_k_rel:.2f}, {1 + sw.spring_k_rel:.2f}], "
            f"p_m x U[{1 - sw.spring_p_rel:.2f}, {1 + sw.spring_p_rel:.2f}], "
            f"r x U[{1 - sw.moment_arm_rel:.2f}, {1 + sw.moment_arm_rel:.2f}], wearer model: load transmission "
            f"ratio x U[{1 - sw.load_ratio_rel:.2f}, {1 + sw.load_ratio_rel:.2f}] and validity bound x "
            f"U[{1 - sw.load_bound_rel:.2f}, {1 + sw.load_bound_rel:.2f}]; the plant's drive: omega_n x "
            f"U[{1 - sw.drive_omega_rel:.2f}, {1 + sw.drive_omega_rel:.2f}], zeta x "
            f"U[{1 - sw.drive_zeta_rel:.2f}, {1 + sw.drive_zeta_rel:.2f}], acceleration limit x "
            f"U[{sw.acceleration_limit_min_scale:.3f}, 1]; seed {sw.seed} (every draw: results.json "
            "sweep[].draws). RMSE run [Nm]:", "",
            "| controller | runs | nominal model | median | p5 | p95 | max | faults |",
            "|---|---|---|---|---|---|---|---|"]
    for s in result.sweep:
        d = s.summary()
        nominal = result.nominal_sweep.get(s.label, math.nan)
        rows.append(f"| {s.label} | {int(d['runs'])} | {_fmt('rmse_nm', nominal)} | "
                    f"{_fmt('rmse_nm', d.get('median'))} | {_fmt('rmse_nm', d.get('p5'))} | "
                    f"{_fmt('rmse_nm', d.get('p95'))} | {_fmt('rmse_nm', d.get('max'))} | {int(d['faults'])} |")
    return "\n".join(rows)


def to_json(results: Sequence[ScenarioResult]) -> dict[str, Any]:
    out: dict[str, Any] = {"scenarios": []}
    for r in results:
        sc = r.scenario
        out["scenarios"].append({
            "name": sc.name, "title": sc.title, "figure": sc.figure, "duration_s": sc.duration_s,
            "scored_from": r.path, "thesis": sc.thesis,
            "controllers": [s.as_dict() for s in r.scores],
            "comparison": comparison_rows(r),
            "agreement": {k: v.as_dict() for k, v in r.agreement.items()}, "notes": list(r.notes),
            "sweep": [{"label": s.label, **s.summary(), "nominal_rmse_nm": r.nominal_sweep.get(s.label),
                       "k_scale": s.k_scale.tolist(), "p_scale": s.p_scale.tolist(), "r_scale": s.r_scale.tolist(),
                       "draws": {k: v.tolist() for k, v in s.draws.items()},
                       "rmse_nm": [None if math.isnan(v) else float(v) for v in s.rmse_nm]} for s in r.sweep],
            "wall_s": r.wall_s, "bags": r.bags, "plots": r.plots,
            **(r.floors.as_dict() if r.floors is not None else {}),
        })
        if r.sensitivity is not None:
            from .sensitivity import as_json

            out["scenarios"][-1]["sensitivity"] = as_json(r.sensitivity)
        if r.tuning is not None:
            from .tuning import as_json as tuning_json

            out["scenarios"][-1]["tuning"] = tuning_json(r.tuning)
    return out


def write_tables(results: Sequence[ScenarioResult], out_dir: Path) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "results.md"
    js = out_dir / "results.json"
    text = json.dumps(to_json(results), indent=1, allow_nan=False)  # fails before anything is written
    from .report_summary import summary_markdown

    text_md = summary_markdown(results) + "\n\n" + LEGEND + "\n\n## Details\n\n" + markdown(results)
    atomic_write_text(md, text_md)  # temporary name, renamed when complete
    atomic_write_text(js, text)
    return md, js

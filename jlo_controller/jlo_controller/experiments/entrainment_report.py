"""Tables and plots of the entrainment scenarios: CSV + results.json + PNG per scenario.

Everything goes into ``<out>/<scenario name>/``: ``runs.csv`` (one row per run), ``strides.csv`` and
``pulses.csv`` (the series, long format) for ``entrainment``; ``population.csv`` (one row per
subject x detuning x controller) and ``basin.csv`` (the aggregate) for ``entrainment_population``;
``results.json`` and the plots for both. Writes go to a temporary name first and are renamed at
the end, so a failed run leaves nothing half-written.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .entrainment import EntrainmentRun
from .scenario import Scenario


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        if rows:
            w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    os.replace(tmp, path)
    return path


def _write_json(path: Path, data: Any) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False))
    os.replace(tmp, path)
    return path


def _fmt(v: Any, spec: str = ".3f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def runs_markdown(scenario: Scenario, runs: Sequence[EntrainmentRun]) -> str:
    lines = [f"### {scenario.title} ({scenario.name})", "",
             "| controller | d [ms] | initial phases | entrained | strides to entrain (min-max) | locked phase "
             "(min-max) |", "|---|---|---|---|---|---|"]
    keys = sorted({(r.label, r.detuning_ms) for r in runs}, key=lambda k: ([c.label for c in scenario.controllers]
                                                                             .index(k[0]), k[1]))
    for label, d in keys:
        sel = [r for r in runs if r.label == label and r.detuning_ms == d]
        ent = [r for r in sel if r.entrained]
        st = [r.entrained_at_stride for r in ent]
        ph = [r.locked_phase for r in ent]
        lines.append(f"| {label} | {d:g} | {len(sel)} | {len(ent)}/{len(sel)} | "
                     f"{f'{min(st)}-{max(st)}' if st else '-'} | "
                     f"{f'{min(ph):.3f}-{max(ph):.3f}' if ph else '-'} |")
    return "\n".join(lines) + "\n"


def sensing_markdown(scenario: Scenario, ideal: Sequence[EntrainmentRun], realistic: Sequence[EntrainmentRun]) -> str:
    """Ideal and realistic rows side by side per (controller, detuning): entrained runs, strides to
    entrain, locked phase. Realistic = the sensor model on (jlo_sim/config/sensors_realistic.yaml),
    scored on the heel strikes of the phase estimator run on the measured ankle, as hardware would."""
    from .scenario import REALISTIC_SUFFIX

    def cells(sel: Sequence[EntrainmentRun]) -> str:
        ent = [r for r in sel if r.entrained]
        st = [r.entrained_at_stride for r in ent]
        ph = [r.locked_phase for r in ent]
        return (f"{len(ent)}/{len(sel)} | {f'{min(st)}-{max(st)}' if st else '-'} | "
                f"{f'{min(ph):.3f}-{max(ph):.3f}' if ph else '-'}")

    lines = [f"### {scenario.title}: ideal and realistic ({scenario.name}, {scenario.name}_realistic)", "",
             "Ideal = exact sensors, scored on the wearer's true heel strikes; realistic = the sensors of "
             "jlo_sim/config/sensors_realistic.yaml (loadcell noise, quantized encoders, velocities as reported), "
             "scored on the heel strikes of the phase estimator (its defaults) run on the measured ankle, as "
             "hardware would score it. Per cell: runs entrained / runs, strides to entrain (min-max), locked "
             "phase (min-max).", "",
             "| controller | d [ms] | ideal: entrained | ideal: strides | ideal: locked phase | realistic: entrained "
             "| realistic: strides | realistic: locked phase | realistic, true phase: entrained |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in scenario.controllers:
        for d in scenario.entrainment.detunings_ms:
            a = [r for r in ideal if r.label == c.label and r.detuning_ms == d]
            b = [r for r in realistic if r.label == c.label + REALISTIC_SUFFIX and r.detuning_ms == d]
            truth = sum(1 for r in b if r.extra.get("entrained_truth"))
            lines.append(f"| {c.label} | {d:g} | {cells(a)} | {cells(b)} | {truth}/{len(b)} |")
    return "\n".join(lines) + "\n"


def write_runs(scenario: Scenario, runs: Sequence[EntrainmentRun], out_dir: Path,
               ros_check: dict[str, Any] | None = None) -> tuple[Path, str]:
    """All files of an ``entrainment`` scenario; returns (folder, Markdown table)."""
    d = out_dir / scenario.name
    d.mkdir(parents=True, exist_ok=True)
    _write_csv(d / "runs.csv", [r.summary() for r in runs])
    strides = []
    pulses = []
    for r in runs:
        for i, t in enumerate(r.stride_periods_s):
            strides.append({"controller": r.label, "detuning_ms": r.detuning_ms, "initial_phase": r.initial_phase,
                            "stride": i, "heel_strike_s": float(r.heel_strikes_s[i]), "period_s": float(t)})
        for i in range(r.pulse_phases.size):
            pulses.append({"controller": r.label, "detuning_ms": r.detuning_ms, "initial_phase": r.initial_phase,
                           "pulse": i, "onset_s": float(r.pulse_onsets_s[i]), "stride": int(r.pulse_strides[i]),
                           "phase": float(r.pulse_phases[i])})
    _write_csv(d / "strides.csv", strides)
    _write_csv(d / "pulses.csv", pulses)
    plots = [plot_series(scenario, runs, d / "stride_period.png", "period"),
             plot_series(scenario, runs, d / "pulse_phase.png", "phase")]
    md = runs_markdown(scenario, runs)
    _write_json(d / "results.json", {
        "name": scenario.name, "title": scenario.title, "criteria": _criteria(scenario),
        "runs": [r.summary() for r in runs], "ros_check": ros_check,
        "plots": [p.name for p in plots]})
    (d / "results.md").write_text(md)
    return d, md


def _criteria(scenario: Scenario) -> dict[str, Any]:
    en = scenario.entrainment
    return {"window_strides": en.window_strides, "period_tolerance": en.period_tolerance,
            "drift_threshold_cycles": en.drift_threshold, "push_off_window": list(en.push_off_window)}


def plot_series(scenario: Scenario, runs: Sequence[EntrainmentRun], path: Path, what: str) -> Path:
    """Stride period vs stride ('period') or pulse phase vs stride ('phase'), one panel per detuning,
    one colour per controller, one line per initial phase."""
    plt = _plt()
    dets = list(scenario.entrainment.detunings_ms)
    fig, axes = plt.subplots(len(dets), 1, figsize=(9, 2.0 * len(dets) + 0.6), sharex=True, squeeze=False)
    colors = {c.label: f"C{i}" for i, c in enumerate(scenario.controllers)}
    for ax, d in zip(axes[:, 0], dets, strict=True):
        for r in runs:
            if r.detuning_ms != d:
                continue
            label = r.label if r.initial_phase == scenario.entrainment.initial_phases[0] else None
            if what == "period":
                ax.plot(np.arange(r.stride_periods_s.size), r.stride_periods_s, lw=0.7, color=colors[r.label],
                        label=label, alpha=0.8)
                ax.axhline(r.pulse_period_s, color="k", lw=0.6, ls="--")
            else:
                ax.plot(r.pulse_strides, r.pulse_phases, ".", ms=1.5, color=colors[r.label], label=label)
        if what == "phase":
            lo, hi = scenario.entrainment.push_off_window
            ax.axhspan(lo, hi, color="0.9", zorder=0)
            ax.set_ylim(0, 1)
        ax.set_ylabel("period [s]" if what == "period" else "pulse phase")
        ax.set_title(f"d = {d:g} ms", fontsize=9, loc="left")
    axes[0, 0].legend(fontsize=7, loc="upper right", ncol=len(colors))
    axes[-1, 0].set_xlabel("stride")
    fig.suptitle("stride period vs stride (dashed: pulse period)" if what == "period"
                 else "gait phase of each pulse onset (grey: push-off window)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---- population ----------------------------------------------------------------------------------


def population_markdown(scenario: Scenario, basin: Sequence[dict[str, Any]], subjects: int) -> str:
    lines = [f"### {scenario.title} ({scenario.name}, {subjects} subjects)", "",
             "| controller | d [ms] | fraction entrained | strides to entrain (median / p90) | locked phase "
             "(mean) | locks in push-off |", "|---|---|---|---|---|---|"]
    for b in basin:
        lines.append(f"| {b['controller']} | {b['detuning_ms']:g} | {_fmt(b['fraction_entrained'])} | "
                     f"{_fmt(b['median_strides_to_entrain'], '.0f')} / {_fmt(b['p90_strides_to_entrain'], '.0f')} | "
                     f"{_fmt(b['locked_phase_mean'])} | {_fmt(b['locked_in_push_off'], '.2f')} |")
    return "\n".join(lines) + "\n"


def write_population(scenario: Scenario, rows: Sequence[dict[str, Any]], basin: Sequence[dict[str, Any]],
                     out_dir: Path, run_info: dict[str, Any]) -> tuple[Path, str]:
    d = out_dir / scenario.name
    d.mkdir(parents=True, exist_ok=True)
    _write_csv(d / "population.csv", rows)
    _write_csv(d / "basin.csv", basin)
    plots = [plot_basin(scenario, basin, d / "fraction_entrained.png"),
             plot_time_to_entrain(scenario, rows, d / "time_to_entrain.png")]
    subjects = scenario.entrainment.population.subjects
    md = population_markdown(scenario, basin, subjects)
    _write_json(d / "results.json", {"name": scenario.name, "title": scenario.title, "subjects": subjects,
                                     "criteria": _criteria(scenario), "basin": list(basin), "run": run_info,
                                     "plots": [p.name for p in plots]})
    (d / "results.md").write_text(md)
    return d, md


def plot_basin(scenario: Scenario, basin: Sequence[dict[str, Any]], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for i, c in enumerate(scenario.controllers):
        sel = [b for b in basin if b["controller"] == c.label]
        ax.plot([b["detuning_ms"] for b in sel], [b["fraction_entrained"] or 0.0 for b in sel], "o-",
                color=f"C{i}", label=c.label)
    ax.set_xlabel("detuning d = T0 - pulse period [ms]")
    ax.set_ylabel("fraction of subjects entrained")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("basin of entrainment", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_time_to_entrain(scenario: Scenario, rows: Sequence[dict[str, Any]], path: Path) -> Path:
    plt = _plt()
    dets = list(scenario.entrainment.detunings_ms)
    fig, ax = plt.subplots(figsize=(7, 4))
    n_c = len(scenario.controllers)
    for i, c in enumerate(scenario.controllers):
        data = [[r["entrained_at_stride"] for r in rows if r["controller"] == c.label and r["detuning_ms"] == d
                 and r["entrained"]] for d in dets]
        pos = [j + (i - (n_c - 1) / 2) * 0.25 for j in range(len(dets))]
        keep = [(p, x) for p, x in zip(pos, data, strict=True) if x]
        if keep:
            bp = ax.boxplot([x for _, x in keep], positions=[p for p, _ in keep], widths=0.2, patch_artist=True,
                            showfliers=False)
            for b in bp["boxes"]:
                b.set_facecolor(f"C{i}")
        ax.plot([], [], "s", color=f"C{i}", label=c.label)
    ax.set_xticks(range(len(dets)), [f"{d:g}" for d in dets])
    ax.set_xlabel("detuning d [ms]")
    ax.set_ylabel("strides to entrain (entrained subjects)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

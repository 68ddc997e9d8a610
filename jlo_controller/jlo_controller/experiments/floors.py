"""The floors of a scenario next to the controllers' scores: tables, JSON, the pulse plot.

The floor (:mod:`jlo_controller.core.bounds`) is computed for the scenario's plant (its limits,
its spring Eq. 4.3 and its wearer: the prescribed gait through Eq. 5.5 and the load-side model)
and reference. It depends on the plant only, never on a controller's model, so the robustness
sweep (which perturbs the controllers' models) is compared to the same floors.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from jlo_sim.core.plant import Plant

from jlo_controller.core import bounds as B

from . import metrics as M
from . import offline

Progress = Callable[[str], None]


@dataclass
class Floors:
    causal: B.FloorResult
    preview: B.FloorResult
    tau_des: np.ndarray
    period_s: float
    between_mask: np.ndarray

    def as_dict(self) -> dict[str, Any]:
        return {"floor_causal_nm": self.causal.rmse_nm, "floor_preview_nm": self.preview.rmse_nm,
                "floor_causal_between_pulses_nm": _nan(self.causal.rmse_over(self.tau_des, self.between_mask)),
                "floor_preview_between_pulses_nm": _nan(self.preview.rmse_over(self.tau_des, self.between_mask)),
                "floor_definition": "best trajectory found (a local optimum of a non-convex problem, not a "
                                    "certified lower bound; a multi-start check on a small case found nothing "
                                    "lower, tests/test_bounds.py): RMSE of tau_s over motor trajectories with "
                                    "|dtheta_m/dt| <= v_max and |d2theta_m/dt2| <= a_max (motor as a velocity "
                                    "source, Sec. 5.1), the plant's spring (Eq. 4.3) and wearer; causal = no motion "
                                    "before a pulse is seen, preview = free to move early "
                                    "(jlo_controller.core.bounds)"}


def _nan(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


def scenario_floors(scenario: Any, progress: Progress = lambda _: None) -> Floors:
    pp = scenario.plant_params()
    refs = offline.scenario_references(scenario, pp)
    n = refs.shape[0]
    r, tau_se, x0 = B.wearer_of_plant(Plant(pp), n)
    m = B.FloorModel.from_plant(pp)
    tau_des = refs[:, 0].copy()
    progress(f"[floor] {scenario.name}: no-pulse trajectory, then {len(B.departures(tau_des))} pulse windows "
             "per floor")
    base = B.no_pulse_trajectory(tau_des, r, tau_se, m, x0)
    causal = B.floor(tau_des, r, tau_se, m, "causal", x0, base=base)
    preview = B.floor(tau_des, r, tau_se, m, "preview", x0, base=base)
    for res in (causal, preview):
        v, a = B.check_feasible(res.theta_m, m, x0)
        if v > 1.0 + 1e-6 or a > 1.0 + 1e-6:
            raise RuntimeError(f"floor {res.mode}: trajectory breaks a limit (v {v:.6f}, a {a:.6f} of the limit)")
    period_s = pp.control_period_ns * 1e-9
    tail = int(round(scenario.metrics.pulse_tail_s / period_s))
    between = ~M.pulse_mask(tau_des, tail)
    progress(f"[floor] {scenario.name}: causal {causal.rmse_nm:.4f} Nm, preview {preview.rmse_nm:.4f} Nm")
    return Floors(causal, preview, tau_des, period_s, between)


def add_ratios(result: Any) -> None:
    """Each controller's RMSE over the run divided by the preview floor (``ratio_to_floor``, the best
    trajectory found with preview) and by the causal floor (``ratio_to_causal_floor``)."""
    f: Floors = result.floors
    for s in result.scores:
        rmse = s.scalars.get("rmse_nm", math.nan)
        s.scalars["ratio_to_floor"] = rmse / f.preview.rmse_nm if f.preview.rmse_nm > 0 else math.nan
        s.scalars["ratio_to_causal_floor"] = rmse / f.causal.rmse_nm if f.causal.rmse_nm > 0 else math.nan


def floors_markdown(result: Any) -> str:
    f: Floors = result.floors
    sc = result.scenario
    rows = [f"Floors of {sc.name} (the best motor trajectory within the limits found: a local optimum, 8 "
            f"starts of an independent solver found nothing lower on a small case, not a certified lower "
            f"bound; ratios are to these; scored from {result.path}):", "",
            "| controller | RMSE run [Nm] | RMSE between pulses [Nm] | / preview floor | / causal floor |",
            "|---|---|---|---|---|"]
    for s in result.scores:
        d = s.scalars
        rows.append(f"| {s.label} | {d.get('rmse_nm', math.nan):.4f} | {d.get('rmse_between_pulses_nm', math.nan):.4f} "
                    f"| {d.get('ratio_to_floor', math.nan):.2f} | {d.get('ratio_to_causal_floor', math.nan):.2f} |")
    for res in (f.causal, f.preview):
        rows.append(f"| floor ({res.mode}) | {res.rmse_nm:.4f} | {res.rmse_over(f.tau_des, f.between_mask):.4f} "
                    f"| {res.rmse_nm / f.preview.rmse_nm:.2f} | {res.rmse_nm / f.causal.rmse_nm:.2f} |")
    if result.sweep:
        rows += ["", "Under the robustness sweep's model error (controllers' spring, geometry and wearer models "
                 "perturbed; the plant's drive and acceleration limit perturbed too; ratios to the nominal plant's "
                 "floors):", "",
                 "| controller | runs | median [Nm] | worst [Nm] | median / preview floor | worst / preview floor |",
                 "|---|---|---|---|---|---|"]
        for sw in result.sweep:
            d = sw.summary()
            med, worst = d.get("median", math.nan), d.get("max", math.nan)
            rows.append(f"| {sw.label} | {int(d['runs'])} | {med:.4f} | {worst:.4f} | "
                        f"{med / f.preview.rmse_nm:.2f} | {worst / f.preview.rmse_nm:.2f} |")
    return "\n".join(rows)


def plot_pulse_floor(result: Any, path: Path, before_s: float = 0.1, after_s: float = 0.2) -> Path:
    """One pulse (the middle one) for every controller, with both floors' torque trajectories."""
    from .report_plots import _color, _plt

    f: Floors = result.floors
    plt = _plt()
    windows = B.departures(f.tau_des)
    fig, ax = plt.subplots(figsize=(9, 4.8))
    if windows:
        i0, i1 = windows[len(windows) // 2]
        a = max(0, i0 - int(round(before_s / f.period_s)))
        b = min(f.tau_des.shape[0], i1 + int(round(after_s / f.period_s)))
        t = (np.arange(a, b) - i0) * f.period_s * 1e3
        ax.plot(t, f.tau_des[a:b], "k-", lw=2.2, label="desired")
        ax.plot(t, f.causal.tau_s[a:b], "k--", lw=1.4, label=f"floor, causal ({f.causal.rmse_nm:.3f} Nm run)")
        ax.plot(t, f.preview.tau_s[a:b], "k:", lw=1.8, label=f"floor, preview ({f.preview.rmse_nm:.3f} Nm run)")
        for j, (tr, s) in enumerate(zip(result.traces, result.scores, strict=True)):
            k0 = int(tr.stamp_ns[0] // tr.control_period_ns) if tr.n else 0
            lo, hi = a - k0, b - k0
            if lo < 0 or hi > tr.n:
                continue
            ax.plot(t, tr.tau_s[lo:hi], color=_color(tr.label, j), lw=1.2,
                    label=f"{tr.label} ({s.scalars.get('rmse_nm', math.nan):.3f} Nm run)")
        ax.set_xlabel(f"time since the start of pulse {len(windows) // 2 + 1} of {len(windows)} [ms]")
    ax.set_ylabel("spring torque tau_s [Nm]")
    ax.set_title(f"{result.scenario.title}: one pulse, every controller and the floors", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

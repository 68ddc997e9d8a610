"""The plots of Figs. 5.4-5.8 (and the switch and sweep plots) of a scenario's results.

Pure: traces and scores in, PNG files out (matplotlib with the Agg backend, no display needed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from jlo_model.params import PlantParams
from jlo_msgs_py.atomic import atomic_path
from jlo_msgs_py.topics import LIMIT_ACCELERATION, LIMIT_POSITION, LIMIT_VELOCITY

from . import metrics as M
from .report import ScenarioResult


def _savefig(fig: Any, path: Path, dpi: int) -> None:
    """savefig under a temporary name, renamed when complete (jlo_msgs_py.atomic)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


COLORS = {"PD*": "tab:red", "FL+FF": "tab:blue", "FL": "tab:green"}


def _color(label: str, i: int) -> str:
    return COLORS.get(label, f"C{i % 10}")


def plot_phase_average(result: ScenarioResult, path: Path) -> Path:
    """Fig. 5.4: torque per gait phase averaged across strides, with the reference."""
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    ref_drawn = False
    for i, s in enumerate(result.scores):
        p = s.profile
        x = 100 * p.bin_centers
        if not ref_drawn:
            ax.plot(x, p.desired_mean, "k--", lw=1.5, label="reference")
            ref_drawn = True
        c = _color(s.label, i)
        ax.plot(x, p.actual_mean, color=c, lw=1.5,
                label=f"{s.label} (stride-avg RMSE {s.scalars['rmse_phase_averaged_nm']:.3f} Nm)")
        ax.fill_between(x, p.actual_mean - p.actual_std, p.actual_mean + p.actual_std, color=c, alpha=0.15)
        ax2.plot(x, p.rmse_per_bin, color=c, lw=1.2, label=s.label)
    ax.set_ylabel("spring torque tau_s [Nm]")
    ax.set_title(f"{result.scenario.figure}: {result.scenario.title} "
                 f"(mean +- std over {result.scores[0].profile.strides} strides)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.set_ylabel("RMSE per bin [Nm]")
    ax2.set_xlabel("gait phase [%] (0 = heel strike)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    _savefig(fig, path, 120)
    plt.close(fig)
    return path


def plot_limits(result: ScenarioResult, plant: PlantParams, path: Path, window_s: float = 7.0) -> Path:
    """Fig. 5.5: 7 s of unaveraged data over the gait phase, with the motor limits dashed."""
    plt = _plt()
    m = plant.motor
    n_ctrl = len(result.traces)
    fig, axes = plt.subplots(4, n_ctrl, figsize=(5 * n_ctrl, 9), sharex=True, squeeze=False)
    for j, (tr, s) in enumerate(zip(result.traces, result.scores, strict=True)):
        sel = tr.t_s < min(window_s, tr.t_s[-1] + 1e-9) if tr.n else slice(0)
        phase, _ = M.stride_phase(tr.t_s, tr.heel_strikes_s())
        ph = 100 * phase[sel]
        flags = tr.flags[sel]
        rows = [
            (tr.tau_s[sel], "tau_s [Nm]", None),
            (tr.dtheta_m[sel], "motor velocity [rad/s]", (m.velocity_limit_rad_s, LIMIT_VELOCITY)),
            (tr.accel[sel], "motor acceleration [rad/s^2]", (m.acceleration_limit_rad_s2, LIMIT_ACCELERATION)),
            (tr.theta_m[sel], "motor position [rad]", ((m.position_min_rad, m.position_max_rad), LIMIT_POSITION)),
        ]
        for i, (y, name, lim) in enumerate(rows):
            ax = axes[i, j]
            ax.plot(ph, y, ".", ms=1.2, color=_color(s.label, j))
            if i == 0:
                ax.plot(ph, tr.tau_des[sel], ".", ms=0.8, color="k", label="reference")
                ax.set_title(f"{s.label}: first {window_s:g} s over the gait phase")
            if lim is not None:
                bound, bit = lim
                lo, hi = bound if isinstance(bound, tuple) else (-bound, bound)
                for b in (lo, hi):
                    ax.axhline(b, color="k", ls="--", lw=0.8)
                hit = (flags & bit) != 0
                if np.any(hit):
                    ax.plot(ph[hit], y[hit], "x", ms=3, color="k", label=f"limit active ({int(hit.sum())} cycles)")
                    ax.legend(fontsize=7, loc="upper right")
                if bit == LIMIT_POSITION:
                    span = max(1.0, float(np.max(np.abs(y))) * 1.5) if y.size else 1.0
                    ax.set_ylim(min(-span, lo * 1.05) if abs(lo) < 3 * span else -span,
                                max(span, hi * 1.05) if abs(hi) < 3 * span else span)
                    ax.text(0.01, 0.02, f"endstops {lo:g} / {hi:g} rad", transform=ax.transAxes, fontsize=7)
            ax.set_ylabel(name, fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, j].set_xlabel("gait phase [%]")
    fig.suptitle(f"{result.scenario.figure}: motor limits (dashed) during {result.scenario.title}", fontsize=10)
    fig.tight_layout()
    _savefig(fig, path, 110)
    plt.close(fig)
    return path


def plot_step(result: ScenarioResult, path: Path, kp: float | None = None) -> Path:
    """Fig. 5.6: response to the reference step, with the 10/90 % levels and 2.2 / k_p (Eq. 5.13)."""
    plt = _plt()
    ms = result.scenario.metrics
    fig, ax = plt.subplots(figsize=(7, 4.5))
    t0 = ms.step_time_s
    for i, (tr, s) in enumerate(zip(result.traces, result.scores, strict=True)):
        sel = (tr.t_s >= t0 - 0.02) & (tr.t_s <= t0 + min(ms.step_window_s, 0.25))
        lab = s.label
        if s.step is not None:
            lab += f" (rise {1e3 * s.step.rise_time_s:.1f} ms, overshoot {s.step.overshoot_percent:.1f} %)"
        ax.plot(1e3 * (tr.t_s[sel] - t0), tr.tau_s[sel], color=_color(s.label, i), lw=1.5, label=lab)
        if i == 0:
            ax.plot(1e3 * (tr.t_s[sel] - t0), tr.tau_des[sel], "k--", lw=1, label="reference")
    h = ms.step_final_nm - ms.step_initial_nm
    for f in (0.1, 0.9):
        ax.axhline(ms.step_initial_nm + f * h, color="0.5", ls=":", lw=0.8)
    if kp:
        tt = np.linspace(0, min(ms.step_window_s, 0.25), 400)
        ax.plot(1e3 * tt, ms.step_initial_nm + h * (1 - np.exp(-kp * tt)), color="0.4", ls="-.", lw=1,
                label=f"1st order, k_p = {kp:g}: rise 2.2/k_p = {1e3 * 2.2 / kp:.1f} ms (Eq. 5.13)")
    ax.set_xlabel("time after the step [ms]")
    ax.set_ylabel("spring torque tau_s [Nm]")
    ax.set_title(f"{result.scenario.figure}: {result.scenario.title}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _savefig(fig, path, 120)
    plt.close(fig)
    return path


def plot_pulses(result: ScenarioResult, path: Path, start_s: float | None = None, window_s: float = 4.0) -> Path:
    """Figs. 5.7/5.8: the pulse responses over a few pulses, and the tracking error."""
    plt = _plt()
    tr0 = result.traces[0]
    end = tr0.t_s[-1] if tr0.n else 0.0
    if start_s is None:
        start_s = max(0.0, min(end - window_s, 0.5 * end - 0.5 * window_s))
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    for i, (tr, s) in enumerate(zip(result.traces, result.scores, strict=True)):
        sel = (tr.t_s >= start_s) & (tr.t_s <= start_s + window_s)
        if i == 0:
            ax.plot(tr.t_s[sel], tr.tau_des[sel], "k--", lw=1.2, label="reference")
            ax.plot(tr.t_s[sel], -tr.tau_se[sel], color="0.6", lw=0.8,
                    label="wearer torque -tau_s,e (what the spring feels at rest)")
        c = _color(s.label, i)
        ax.plot(tr.t_s[sel], tr.tau_s[sel], color=c, lw=1.3, label=f"{s.label} (RMSE {s.scalars['rmse_nm']:.3f} Nm)")
        ax2.plot(tr.t_s[sel], tr.error[sel], color=c, lw=1.0)
    ax.set_ylabel("spring torque [Nm]")
    ax.set_title(f"{result.scenario.figure}: {result.scenario.title} ({start_s:.1f}-{start_s + window_s:.1f} s)")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    ax2.set_ylabel("error [Nm]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    _savefig(fig, path, 120)
    plt.close(fig)
    return path


def plot_switch(result: ScenarioResult, path: Path, window_s: float = 0.6) -> Path:
    """The live switch: torque, command and active controller around the switch cycle."""
    plt = _plt()
    tr = result.traces[0]
    s = result.scores[0]
    fig, axes = plt.subplots(3, 2, figsize=(12, 7), sharex="col",
                             gridspec_kw={"height_ratios": [3, 2, 1]})
    t_sw = tr.switch_cycles[0] * tr.control_period_ns * 1e-9 if tr.switch_cycles else 0.5 * tr.t_s[-1]
    spans = [(0.0, tr.t_s[-1]), (t_sw - window_s / 2, t_sw + window_s / 2)]
    for col, (a, b) in enumerate(spans):
        sel = (tr.t_s >= a) & (tr.t_s <= b)
        ax, ax2, ax3 = axes[:, col]
        ax.plot(tr.t_s[sel], tr.tau_des[sel], "k--", lw=1, label="reference")
        ax.plot(tr.t_s[sel], tr.tau_s[sel], color="tab:purple", lw=1.2, label="tau_s")
        ax2.plot(tr.t_s[sel], tr.command[sel], color="tab:orange", lw=1.0, drawstyle="steps-post",
                 label="motor velocity command")
        ax3.plot(tr.t_s[sel], tr.active[sel], color="k", drawstyle="steps-post")
        ax3.set_yticks(range(len(tr.controllers)), tr.controllers)
        for x in (ax, ax2, ax3):
            x.axvline(t_sw, color="0.4", ls=":", lw=1)
            x.grid(alpha=0.3)
        ax.set_ylabel("torque [Nm]")
        ax2.set_ylabel("command [rad/s]")
        ax3.set_xlabel("time [s]")
        ax.legend(fontsize=8, loc="upper right")
    axes[0, 0].set_title(f"{result.scenario.title}: whole run")
    sw = s.switch
    detail = ""
    if sw:
        detail = (f" (cycle {int(sw['switch_cycle'])}: command jump {sw['command_jump_rad_s']:.2f} rad/s, "
                  f"run's max {sw['command_step_max_rad_s']:.2f})")
    axes[0, 1].set_title("around the switch" + detail, fontsize=9)
    fig.tight_layout()
    _savefig(fig, path, 120)
    plt.close(fig)
    return path


def plot_sweep(result: ScenarioResult, path: Path) -> Path:
    """Robustness: RMSE distributions of the perturbed runs, and RMSE against each model error."""
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(15, 4.2), gridspec_kw={"width_ratios": [1.4, 1, 1, 1]})
    swept = {s.label: s for s in result.sweep}
    labels = [c.label for c in result.scenario.controllers]
    ax = axes[0]
    for i, label in enumerate(labels):
        if label in swept:
            x = swept[label].rmse_nm
            ax.boxplot([x[np.isfinite(x)]], positions=[i + 1], whis=(5, 95), widths=0.5)
        nominal = result.nominal_sweep.get(label)
        if nominal is not None:
            ax.plot(i + 1, nominal, "k*", ms=9, label="exact model / no model" if i == 0 else None)
    ax.set_xticks(range(1, len(labels) + 1))
    ax.set_xticklabels(labels)
    data = [s.rmse_nm for s in result.sweep]
    ax.set_ylabel("RMSE run [Nm]")
    ax.set_title(f"{len(data[0]) if data else 0} perturbed models each")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for ax, attr, name in zip(axes[1:], ("k_scale", "p_scale", "r_scale"),
                              ("k_s,m model / plant", "p_m model / plant", "r model / plant"), strict=True):
        for i, s in enumerate(result.sweep):
            if np.ptp(getattr(s, attr)) > 0:
                ax.plot(getattr(s, attr), s.rmse_nm, ".", color=_color(s.label, i), label=s.label, ms=4)
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[1].set_ylabel("RMSE run [Nm]")
    fig.suptitle(f"{result.scenario.title}", fontsize=10)
    fig.tight_layout()
    _savefig(fig, path, 110)
    plt.close(fig)
    return path


def write_plots(result: ScenarioResult, out_dir: Path, plant: PlantParams, kp: float | None = None) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    sc = result.scenario
    paths = []
    for kind in sc.plots:
        p = out_dir / f"{sc.name}_{kind}.png"
        if kind == "phase_average":
            paths.append(plot_phase_average(result, p))
        elif kind == "limits":
            paths.append(plot_limits(result, plant, p))
        elif kind == "step":
            paths.append(plot_step(result, p, kp))
        elif kind == "pulses":
            paths.append(plot_pulses(result, p))
        elif kind == "switch":
            paths.append(plot_switch(result, p))
        elif kind == "sweep" and result.sweep:
            paths.append(plot_sweep(result, p))
        elif kind == "tornado" and result.sensitivity is not None:
            from .sensitivity import plot_tornado

            paths.append(plot_tornado(result.sensitivity, p))
        elif kind == "pulse_floor" and result.floors is not None:
            from .floors import plot_pulse_floor

            paths.append(plot_pulse_floor(result, p))
    result.plots = [str(p) for p in paths]
    return paths

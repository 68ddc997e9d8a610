"""The identification report: ``report.md`` and PNG plots (matplotlib, Agg backend).

Plots (as the thesis's figures): step responses with both models overlaid (Figs. 3.3, 3.6), the
10-50 % slopes against the step level with the acceleration limit (Fig. 3.4), Bode magnitude and
phase of the FRF and both fits with the coherence (Fig. 3.5), force-displacement data with both
spring models (Figs. 4.4, 4.5), the friction map (Fig. B.2), and the closed-loop comparisons.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .core import motor as M  # noqa: E402
from .core.friction import friction_map  # noqa: E402
from .core.stiffness import polynomial_force, power_law_force  # noqa: E402
from .identify import ExperimentResult  # noqa: E402

MAX_POINTS = 8000  # points per scatter plot (a 10-minute bag has 600k samples)


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_motor(er: ExperimentResult, out: Path) -> list[Path]:
    ident: M.MotorIdentification = er.ident
    files = []
    # step responses with the model overlay (Figs. 3.3, 3.6), and all steps normalized
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    lin = set(ident.linear_levels_rad_s)
    shown = [r for r in ident.records if abs(r.level_rad_s) in lin][-4:]
    for i, rec in enumerate(shown):
        t = rec.t_s * 1e3
        win = (t >= -10) & (t <= 60)
        ax.plot(t[win], rec.velocity[win], "o", ms=3, color=f"C{i}", label=f"measured {rec.level_rad_s:.4g} rad/s")
        for fit, style in ((ident.second, "--"), (ident.third, ":")):
            num, den = fit.tf()
            ax.plot(t[win], M.step_response(num, den, rec.command, rec.sample_rate_hz)[win], style, lw=1,
                    color="k" if fit.order == 3 else "C7")
    ax.plot([], [], "--", color="C7", label="2nd order (Eq. 3.4)")
    ax.plot([], [], ":", color="k", label="3rd order (Eq. 3.5)")
    ax.set(xlabel="time from step [ms]", ylabel="motor velocity [rad/s]",
           title="Steps below the acceleration limit, with both models")
    ax.legend(fontsize=7)
    for rec in ident.records:
        t = rec.t_s * 1e3
        win = (t >= -10) & (t <= 80)
        ax2.plot(t[win], rec.velocity[win] / rec.level_rad_s, lw=1,
                 color="C0" if abs(rec.level_rad_s) in lin else "C3")
    ax2.plot([], [], color="C0", label="used for the FRF (linear)")
    ax2.plot([], [], color="C3", label="acceleration-limited / not used")
    ax2.set(xlabel="time from step [ms]", ylabel="velocity / commanded", title="All steps, normalized")
    ax2.legend(fontsize=7)
    files.append(_save(fig, out / "motor_steps.png"))
    # acceleration plateau
    acc = ident.acceleration
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(np.asarray(acc.levels_rad_s) * 60 / (2 * math.pi), acc.slopes_rad_s2, "o-", label="10-50 % slope")
    if acc.value_rad_s2 is not None:
        ax.axhline(acc.value_rad_s2, color="C3", ls="--", label=f"limit {acc.value_rad_s2:.0f} rad/s^2")
    ax.set(xlabel="step level [rpm]", ylabel="acceleration [rad/s^2]", title="Acceleration limit (Sec. 3.2)")
    ax.legend()
    files.append(_save(fig, out / "motor_acceleration.png"))
    # Bode with coherence
    frf = ident.frf
    f = frf.frequency_hz
    fig, axs = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    axs[0].semilogx(f, 20 * np.log10(np.abs(frf.h)), ".", ms=3, label="FRF (Eq. 3.1)")
    axs[1].semilogx(f, np.degrees(np.unwrap(np.angle(frf.h))), ".", ms=3)
    for fit, style, name in ((ident.second, "--", "2nd order"), (ident.third, ":", "3rd order")):
        num, den = fit.tf()
        h = M.model_response(num, den, f, frf.sample_rate_hz, ident.domain)
        axs[0].semilogx(f, 20 * np.log10(np.abs(h)), style, label=f"{name}, V = {fit.cost:.3g}")
        axs[1].semilogx(f, np.degrees(np.unwrap(np.angle(h))), style)
    axs[2].semilogx(f, frf.coherence, ".-", ms=3)
    axs[0].set(ylabel="magnitude [dB]", title=f"FRF of the linear steps and fits ({ident.domain} model)")
    axs[1].set(ylabel="phase [deg]")
    axs[2].set(ylabel="coherence (Eq. 3.10)", xlabel="frequency [Hz]", ylim=(0, 1.05))
    axs[0].legend(fontsize=8)
    files.append(_save(fig, out / "motor_bode.png"))
    return files


def plot_spring(er: ExperimentResult, out: Path) -> list[Path]:
    ident = er.ident
    d = ident.data
    sl = _thin(d.deflection_m.size)
    x = d.deflection_m
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(x[sl] * 1e3, d.torque_nm[sl], ".", ms=1.5, color="0.6", label="measured (filtered, Eq. 4.1 LP)")
    order = np.argsort(x)
    xs, rs = x[order][_thin(x.size)], d.moment_arm_m[order][_thin(x.size)]
    k = ident.polynomial.params["polynomial_k"]
    ax.plot(xs * 1e3, rs * polynomial_force(xs, k), "-", label=f"polynomial (NRMSE {ident.polynomial.fit_error:.4f})")
    kp, pp = ident.power_law.params["power_law_k"], ident.power_law.params["power_law_p"]
    ax.plot(xs * 1e3, rs * power_law_force(xs, kp, pp), "--",
            label=f"power law k={kp:.4g}, p={pp:.4g} (NRMSE {ident.power_law.fit_error:.4f})")
    c = ident.power_law.details.get("transmission_ratio")
    side = "motor side, x = lambda theta_m" if d.side == "motor" else f"load side, x = {c:.3g} r theta_e"
    ax.set(xlabel=f"deflection [mm] ({side})", ylabel="spring torque [Nm]" if d.side == "motor"
           else "load-side torque -tau_s [Nm]", title=f"Force-displacement, {d.side} side")
    ax.legend(fontsize=8)
    name = "stiffness_motor.png" if d.side == "motor" else "stiffness_load.png"
    return [_save(fig, out / name)]


def plot_friction(er: ExperimentResult, out: Path) -> list[Path]:
    ident = er.ident
    d = ident.data
    sl = _thin(d.velocity_m_s.size)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(d.velocity_m_s[sl] * 1e3, d.force_n[sl], ".", ms=2, color="0.6", label="tau_m/lambda - F_s (Eq. B.6)")
    v = np.linspace(float(np.min(d.velocity_m_s)), float(np.max(d.velocity_m_s)), 801)
    p = ident.result.params
    ax.plot(v * 1e3, friction_map(v, p["alpha0_n"], p["alpha1_n"], p["alpha2_n_s_m"], p["stribeck_velocity_m_s"]),
            "-", label="static LuGre map (Eq. B.3)")
    ax.set(xlabel="cable velocity [mm/s]", ylabel="friction force [N]", title="Friction map (appendix B)")
    ax.legend(fontsize=8)
    return [_save(fig, out / "friction.png")]


def plot_validation(er: ExperimentResult, out: Path) -> list[Path]:
    v = er.validation
    sl = _thin(v.t_s.size)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(v.t_s[sl], v.measured[sl], "-", lw=1, label="bag")
    ax.plot(v.t_s[sl], v.simulated[sl], "--", lw=1, label=f"identified (NRMSE {v.nrmse_identified:.4f})")
    ax.plot(v.t_s[sl], v.simulated_base[sl], ":", lw=1, label=f"base parameters (NRMSE {v.nrmse_base:.4f})")
    ax.set(xlabel="time [s]", ylabel=f"{v.signal} [{v.unit}]", title=f"Closed loop: {er.experiment}")
    ax.legend(fontsize=8)
    return [_save(fig, out / f"closed_loop_{er.experiment}.png")]


def _fmt(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def write_report(out: Path, results: list[ExperimentResult], parameter_files: list[Path]) -> Path:
    """report.md with tables and the plots of every successful experiment."""
    out.mkdir(parents=True, exist_ok=True)
    lines = ["# JLO identification report", ""]
    lines += ["Parameter files: " + ", ".join(f"`{p.name}`" for p in parameter_files), ""]
    for er in results:
        lines += [f"## {er.experiment} ({er.source})", ""]
        if not er.ok:
            lines += [f"**Failed**: {er.error}", ""]
            continue
        for n in er.notes:
            lines.append(f"- {n}")
        if er.notes:
            lines.append("")
        lines += ["| fit | success | parameters | fit error | mean NRMSE est / val |", "|---|---|---|---|---|"]
        for r in er.results:
            params = "; ".join(f"{k} = {_fmt(v)}" for k, v in r.params.items())
            fe = "" if r.fit_error is None else f"{r.fit_error:.4g}"
            cv = "" if not r.folds else f"{r.mean_estimation_nrmse:.4g} / {r.mean_validation_nrmse:.4g}"
            state = "not written" if r.rejected else "yes" if r.success else "NO"
            lines.append(f"| {r.name} | {state} | {params} | {fe} | {cv} |")
        lines.append("")
        for r in er.results:
            lines.append(f"- **{r.name}**: {r.message}")
            if r.rejected:
                lines.append(f"  - {r.rejected}")
            for w in r.warnings:
                lines.append(f"  - warning: {w}")
        lines.append("")
        if er.results and er.results[0].folds:
            lines += ["| fit | fold | estimation NRMSE | validation NRMSE |", "|---|---|---|---|"]
            for r in er.results:
                for f in r.folds:
                    lines.append(f"| {r.name} | {f.fold} | {f.estimation_nrmse:.4g} | {f.validation_nrmse:.4g} |")
            lines.append("")
        plots: list[Path] = []
        if er.experiment == "motor":
            plots += plot_motor(er, out)
        elif er.experiment in ("stiffness", "load"):
            plots += plot_spring(er, out)
        elif er.experiment == "friction":
            plots += plot_friction(er, out)
        if er.validation is not None:
            v = er.validation
            lines += [f"Closed loop ({v.signal}): NRMSE {v.nrmse_identified:.4g} with the identified parameters, "
                      f"{v.nrmse_base:.4g} with the base parameters.", ""]
            plots += plot_validation(er, out)
        for p in plots:
            lines += [f"![{p.stem}]({p.name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path

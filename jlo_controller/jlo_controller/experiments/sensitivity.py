"""Sensitivity of the thesis's five headline numbers to what the thesis does not give.

The thesis reports three pulse numbers (Fig. 5.7: RMSE over the run of PD*, FL and FL+FF) and two
step numbers (Fig. 5.4: RMSE of the stride average of PD* and FL+FF). Our model needs several
numbers the thesis does not state; this study moves them over plausible ranges and reruns the two
base scenarios (``pulses``, ``step_disturbance``) offline for each set:

* pulse edge (rise = fall time of the trapezoid): not given,
* baseline torque (a constant added to the reference, the pre-tension the pulses start from),
* moment arm r at the neutral ankle (Eq. 5.5's a and b scaled together, which scales r exactly),
* load-side transmission ratio (share of r theta_e that deflects the spring; our assumption),
* the reading of the acceleration limit (``motor.acceleration_limit_mode``, Eq. 3.11),
* FL's linearization point, including the thesis-exact ``desired`` (Eq. 5.6 as printed).

In the grid the controllers' models follow the plant (no model error): in the thesis the simulated
plant and the controller share every one of these numbers. Model error -- which hardware always has
-- enters twice: as factors of the tornado (the controllers' wearer model, the load transmission
ratio, x 0.8 / 1.2 against the plant's; the plant's drive, omega_n and zeta of Eq. 3.4, x 0.9 / 1.1
against the identified values; the plant's acceleration limit at Sec. 3.3's 21429 instead of the
measured 24678 rad/s^2), and as seeded draws from the robustness sweep's ranges (the wearer model's
ratio and validity bound, the drive, the acceleration limit) under which the grid's closest sets are
rerun, every draw named in the results. Products: a tornado (one factor at a time from our defaults,
the range each number moves), the sets of a full grid that come closest to all five numbers at once
(distance: RMS over the five of ln(ours / thesis)), and those sets under model error. Nothing here
changes a default: a set that matches is a hypothesis about the thesis's set-up, not a measurement.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from jlo_model.models import moment_arm_m
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import to_dict

from jlo_controller.core.feedback_linearizing import ModelParams

from . import metrics as M
from .scenario import Scenario, load_scenario

Progress = Callable[[str], None]

UNKNOWNS = ("edge_s", "baseline_nm", "moment_arm_m", "transmission_ratio", "acceleration_limit_mode",
            "linearization_point")  # the grid's factors
MODEL_ERRORS = ("model_load_ratio_scale", "drive_omega_scale", "drive_zeta_scale", "acceleration_limit_scale")
FACTORS = UNKNOWNS + MODEL_ERRORS  # the tornado's
# A draw of model error (run_sensitivity's closest sets): the tornado's model errors and the wearer
# model's validity bound.
DRAWN = ("model_load_ratio_scale", "model_load_bound_scale", "drive_omega_scale", "drive_zeta_scale",
         "acceleration_limit_scale")
FACTOR_TITLES = {
    "edge_s": "pulse edge [ms]",
    "baseline_nm": "baseline torque [Nm]",
    "moment_arm_m": "moment arm r at neutral [m]",
    "transmission_ratio": "load transmission ratio",
    "acceleration_limit_mode": "acceleration-limit reading",
    "linearization_point": "FL linearization point",
    "model_load_ratio_scale": "model error: wearer model's load ratio / plant's",
    "model_load_bound_scale": "model error: wearer model's validity bound / plant's",
    "drive_omega_scale": "model error: plant's omega_n / identified",
    "drive_zeta_scale": "model error: plant's zeta / identified",
    "acceleration_limit_scale": "model error: plant's acceleration limit / measured",
}


def _quiet(_: str) -> None:
    pass


def neutral_moment_arm_m(plant: PlantParams) -> float:
    g = plant.geometry
    return float(moment_arm_m(0.0, g.a_m, g.b_m, g.alpha_rad, g.beta_rad))


def _merge(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


@dataclass(frozen=True)
class Target:
    """One number the thesis reports: base scenario, controller label, metric, value."""

    scenario: str
    label: str
    metric: str
    value: float
    kind: str = ""  # the controller's registered kind

    @property
    def name(self) -> str:
        kind = "pulses" if self.metric == "rmse_nm" else "step"
        return f"{self.label} {kind}"


def targets(scenario: Scenario) -> list[Target]:
    """The thesis's numbers, read from the base scenarios' ``thesis`` entries (not repeated here)."""
    out = []
    for base in (scenario.sensitivity.pulse_scenario, scenario.sensitivity.step_scenario):
        sc = load_scenario(base)
        for label, values in sc.thesis.items():
            for metric, value in values.items():
                out.append(Target(sc.name, label, metric, float(value), sc.controller(label).kind))
    return out


def nominal_levels(scenario: Scenario) -> dict[str, Any]:
    """Our defaults (the tornado's centre): the base pulse scenario's edge, no baseline, the default
    plant's r and ratio, the ``motion`` reading, FL's default point."""
    from jlo_controller.core.feedback_linearizing import FeedbackLinearizingParams

    pulses = load_scenario(scenario.sensitivity.pulse_scenario)
    pp = pulses.plant_params()
    return {
        "edge_s": float(pulses.reference.get("pulses", {}).get("rise_time_s", 0.02)),
        "baseline_nm": float(pulses.reference.get("offset_nm", 0.0)),
        "moment_arm_m": round(neutral_moment_arm_m(pp), 4),
        "transmission_ratio": pp.load.transmission_ratio,
        "acceleration_limit_mode": pp.motor.acceleration_limit_mode,
        "linearization_point": FeedbackLinearizingParams().linearization_point,
        **{f: 1.0 for f in MODEL_ERRORS},
    }


def overrides(levels: Mapping[str, Any], base_plant: PlantParams) -> tuple[dict[str, Any], dict[str, Any],
                                                                            dict[str, Any], dict[str, Any]]:
    """(plant, pulse reference, step reference, FL controller) overrides of one parameter set."""
    g = base_plant.geometry
    r0 = neutral_moment_arm_m(base_plant)
    # A level within 0.05 mm of the default r (tables show r to 0.1 mm) is the default geometry.
    scale = 1.0 if abs(float(levels["moment_arm_m"]) - r0) < 5e-5 else float(levels["moment_arm_m"]) / r0
    plant = {"geometry": {"a_m": g.a_m * scale, "b_m": g.b_m * scale},
             "load": {"transmission_ratio": float(levels["transmission_ratio"])},
             "motor": {"acceleration_limit_mode": str(levels["acceleration_limit_mode"])}}
    edge = float(levels["edge_s"])
    ref_pulses = {"offset_nm": float(levels["baseline_nm"]), "pulses": {"rise_time_s": edge, "fall_time_s": edge}}
    ref_step = {"offset_nm": float(levels["baseline_nm"])}
    pp = load_plant_params(_merge(to_dict(base_plant), plant))
    model = to_dict(ModelParams.from_plant(pp))  # the model of the set's plant, before any model error
    ratio, bound = float(levels.get("model_load_ratio_scale", 1.0)), float(levels.get("model_load_bound_scale", 1.0))
    if ratio != 1.0 or bound != 1.0:
        model["load"] = {**model["load"], "transmission_ratio": pp.load.transmission_ratio * ratio,
                         "deflection_limit_m": pp.load.deflection_limit_m * bound}
    drive = tuple(float(levels.get(f, 1.0)) for f in ("drive_omega_scale", "drive_zeta_scale",
                                                      "acceleration_limit_scale"))
    if drive != (1.0, 1.0, 1.0):  # the plant's drive and limit against what the controllers were given
        from .offline import perturbed_plant

        plant = _merge(plant, perturbed_plant(pp, *drive))
    fl = {"linearization_point": str(levels["linearization_point"]), "model": model}
    return plant, ref_pulses, ref_step, fl


# ---- tasks: one offline run each, self-contained (Dask workers recompute everything) -------------


def run_task(task: tuple[str, float, str, str, dict[str, Any], dict[str, Any], dict[str, Any]]) -> float:
    """One controller of a base scenario with the set's overrides; the target metric (NaN on a fault)."""
    from . import offline
    from .errors import RunError
    from .scoring import score

    base, duration, label, metric, plant, reference, ctrl = task
    sc = load_scenario(base, {"duration_s": duration})
    sc = dataclasses.replace(sc, plant=_merge(sc.plant, plant), reference=_merge(sc.reference, reference))
    spec = sc.controller(label)
    try:
        tr = offline.run_controller(sc, spec, None, ctrl)
    except RunError:
        return math.nan
    if metric == "rmse_nm":
        return M.rmse(tr.tau_s, tr.tau_des)
    return float(score(tr, sc).scalars[metric])


MODEL_ONLY = ("linearization_point", "model_load_ratio_scale", "model_load_bound_scale")  # FL's own


def relevant(t: Target) -> list[str]:
    """The factors a run depends on: no edge for the step, no linearization point or wearer model
    without FL."""
    return [f for f in FACTORS + ("model_load_bound_scale",) if not (f == "edge_s" and t.metric != "rmse_nm")
            and not (f in MODEL_ONLY and t.kind != "feedback_linearizing")]


def _key(levels: Mapping[str, Any], t: Target) -> tuple[Any, ...]:
    names = relevant(t)
    return (t.scenario, t.label, t.metric) + tuple((n, levels.get(n, 1.0)) for n in names)


@dataclass
class SensitivityResult:
    targets: list[Target]
    nominal: dict[str, Any]
    nominal_values: list[float]
    tornado: dict[str, list[tuple[Any, list[float]]]]  # factor -> [(level, values per target)]
    grid: list[tuple[dict[str, Any], list[float], float]] = field(default_factory=list)  # levels, values, distance
    tolerance_rel: float = 0.1
    runs: int = 0
    # the closest sets under model error: {"levels", "values", "distance", "draws": [{"scales", "values",
    # "distance"}]} per set
    model_error: list[dict[str, Any]] = field(default_factory=list)
    model_error_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    model_error_seed: int = 0

    def distance(self, values: Sequence[float]) -> float:
        return distance(values, [t.value for t in self.targets])

    @property
    def matching_all(self) -> int:
        """Sets of the grid with every number within the tolerance of the thesis's."""
        tv = [t.value for t in self.targets]
        return sum(1 for _, v, _ in self.grid
                   if all(abs(a / b - 1.0) <= self.tolerance_rel for a, b in zip(v, tv, strict=True)))

    def ranked(self) -> list[tuple[dict[str, Any], list[float], float]]:
        return sorted(self.grid, key=lambda row: (math.isnan(row[2]), row[2]))


def distance(values: Sequence[float], thesis: Sequence[float]) -> float:
    """RMS over the numbers of ln(ours / thesis): 0 = all equal; 0.1 ~ 10 % off on average."""
    if not all(a > 0.0 and b > 0.0 for a, b in zip(values, thesis, strict=True)):  # also NaN
        return math.nan
    logs = [math.log(a / b) for a, b in zip(values, thesis, strict=True)]
    return math.sqrt(sum(x * x for x in logs) / len(logs))


def run_sensitivity(scenario: Scenario, progress: Progress = _quiet, batch: Any = None) -> SensitivityResult:
    from .batch import map_tasks
    from .offline import BatchOptions

    spec = scenario.sensitivity
    opts = BatchOptions() if batch is None else batch
    tg = targets(scenario)
    nominal = nominal_levels(scenario)
    base_plant = load_scenario(spec.pulse_scenario).plant_params()
    levels = {f: tuple(getattr(spec, f)) for f in FACTORS}
    # The parameter sets: one factor at a time (tornado), then the full grid (closest matches) of the
    # unknowns with the models equal to the plant.
    sets: list[dict[str, Any]] = [dict(nominal)]
    for f in FACTORS:
        for v in levels[f]:
            sets.append({**nominal, f: v})
    grid_sets = [{**nominal, **dict(zip(UNKNOWNS, combo, strict=True))}
                 for combo in itertools.product(*(levels[f] for f in UNKNOWNS))]
    by_key: dict[tuple[Any, ...], float] = {}

    def compute(all_sets: Sequence[Mapping[str, Any]], what: str) -> None:
        tasks: dict[tuple[Any, ...], tuple[Any, ...]] = {}
        for s in all_sets:
            plant, ref_p, ref_s, fl = overrides(s, base_plant)
            for t in tg:
                key = _key(s, t)
                if key not in tasks and key not in by_key:
                    ctrl = fl if t.kind == "feedback_linearizing" else {}
                    ref = ref_p if t.metric == "rmse_nm" else ref_s
                    tasks[key] = (t.scenario, scenario.duration_s, t.label, t.metric, plant, ref, ctrl)
        keys = list(tasks)
        progress(f"[sensitivity] {scenario.name}: {what}, {len(keys)} distinct runs")
        values = map_tasks(run_task, [tasks[k] for k in keys], scheduler=opts.scheduler, workers=opts.workers,
                           progress=opts.progress, label=f"sensitivity {scenario.name}")
        by_key.update(zip(keys, values, strict=True))

    def vals(s: Mapping[str, Any]) -> list[float]:
        return [float(by_key[_key(s, t)]) for t in tg]

    compute(sets + grid_sets, f"{len(grid_sets)} sets in the grid, {len(sets)} in the tornado")
    tornado = {f: [(v, vals({**nominal, f: v})) for v in levels[f]] for f in FACTORS}
    res = SensitivityResult(tg, nominal, vals(nominal), tornado, tolerance_rel=spec.match_tolerance_rel)
    for s in grid_sets:
        v = vals(s)
        res.grid.append((s, v, res.distance(v)))
    # The closest sets again, under seeded draws of model error (every draw named in the result).
    draws = model_error_draws(scenario)
    res.model_error_ranges = model_error_ranges(scenario)
    res.model_error_seed = spec.model_error_seed
    closest = [row for row in res.ranked()[:spec.model_error_sets]]
    drawn_sets = [{**s, **d} for s, _, _ in closest for d in draws]
    if drawn_sets:
        compute(drawn_sets, f"the {len(closest)} closest sets under {len(draws)} draws of model error")
    for s, v, dist in closest:
        rows = []
        for d in draws:
            dv = vals({**s, **d})
            rows.append({"scales": dict(d), "values": dv, "distance": res.distance(dv)})
        res.model_error.append({"levels": dict(s), "values": v, "distance": dist, "draws": rows})
    res.runs = len(by_key)
    return res


def model_error_ranges(scenario: Scenario) -> dict[str, tuple[float, float]]:
    """The ranges of :data:`DRAWN`: the robustness sweep's (``scenario.sweep``: wearer model, drive,
    acceleration limit)."""
    sw = scenario.sweep
    return {"model_load_ratio_scale": (1 - sw.load_ratio_rel, 1 + sw.load_ratio_rel),
            "model_load_bound_scale": (1 - sw.load_bound_rel, 1 + sw.load_bound_rel),
            "drive_omega_scale": (1 - sw.drive_omega_rel, 1 + sw.drive_omega_rel),
            "drive_zeta_scale": (1 - sw.drive_zeta_rel, 1 + sw.drive_zeta_rel),
            "acceleration_limit_scale": (sw.acceleration_limit_min_scale, 1.0)}


def model_error_draws(scenario: Scenario) -> list[dict[str, float]]:
    """``model_error_draws`` draws of :data:`DRAWN`, uniform and independent, from ``model_error_seed``."""
    spec = scenario.sensitivity
    rng = np.random.default_rng(spec.model_error_seed)
    ranges = model_error_ranges(scenario)
    cols = {f: rng.uniform(*ranges[f], spec.model_error_draws) for f in DRAWN}
    return [{f: round(float(cols[f][i]), 6) for f in DRAWN} for i in range(spec.model_error_draws)]


# ---- report ---------------------------------------------------------------------------------------


def _lvl(f: str, v: Any) -> str:
    if f == "edge_s":
        return f"{1e3 * float(v):g}"
    return f"{v:g}" if isinstance(v, float) else str(v)


def markdown(res: SensitivityResult, top: int = 10) -> str:
    names = [t.name for t in res.targets]
    head = "| " + " | ".join(names) + " |"
    out = ["Sensitivity to the unknowns (offline; the controllers' models follow the plant except in the rows "
           "'model error'). One factor at a time from our defaults "
           f"({', '.join(f'{FACTOR_TITLES[f]} {_lvl(f, res.nominal[f])}' for f in FACTORS)}):", "",
           "| factor | level " + head + " distance |", "|---|---|" + "---|" * (len(names) + 1),
           "| thesis | - | " + " | ".join(f"{t.value:.4f}" for t in res.targets) + " | 0 |"]
    for f in FACTORS:
        for v, values in res.tornado[f]:
            cells = " | ".join(f"{x:.4f}" for x in values)
            out.append(f"| {FACTOR_TITLES[f]} | {_lvl(f, v)} | {cells} | {res.distance(values):.3f} |")
    ranked = res.ranked()
    out += ["", f"Closest of the {len(res.grid)} sets of the full grid ({res.runs} distinct runs in the study; "
            "no model error) to all five numbers (distance = RMS of ln(ours / thesis)):", "",
            "| " + " | ".join(FACTOR_TITLES[f] for f in UNKNOWNS) + " " + head + " distance |",
            "|" + "---|" * (len(UNKNOWNS) + len(names) + 1)]
    for s, values, d in ranked[:top]:
        out.append("| " + " | ".join(_lvl(f, s[f]) for f in UNKNOWNS) + " | "
                   + " | ".join(f"{x:.4f}" for x in values) + f" | {d:.3f} |")
    if res.model_error:
        out += ["", model_error_markdown(res)]
    n_match = res.matching_all
    best = ranked[0] if ranked else None
    out += [""]
    if n_match == 0:
        out.append(f"No set of the grid matches all five numbers within {100 * res.tolerance_rel:.0f} %"
                   + (f"; the closest is {best[2]:.3f} off (RMS of the log ratios)." if best else "."))
    else:
        out.append(f"{n_match} of {len(res.grid)} sets match all five numbers within {100 * res.tolerance_rel:.0f} %.")
    for i, t in enumerate(res.targets):
        s, values, _ = min(res.grid, key=lambda row, i=i: abs(math.log(row[1][i] / res.targets[i].value))
                           if row[1][i] > 0 else math.inf)
        out.append(f"- {t.name} (thesis {t.value:.4f}): best {values[i]:.4f} at "
                   + ", ".join(f"{FACTOR_TITLES[f]} {_lvl(f, s[f])}" for f in relevant(t) if f in UNKNOWNS))
    out.append("\nNone of these sets becomes a default: matching numbers is not evidence of the set-up.")
    return "\n".join(out)


def model_error_markdown(res: SensitivityResult) -> str:
    rng = ", ".join(f"{FACTOR_TITLES[f].removeprefix('model error: ')} x U[{lo:.3f}, {hi:.3f}]"
                    for f, (lo, hi) in res.model_error_ranges.items())
    n = len(res.model_error[0]["draws"])
    out = [f"The closest sets under model error: {n} seeded draws (seed {res.model_error_seed}; {rng}), the same "
           "draws for every set:", "",
           "| set (" + ", ".join(FACTOR_TITLES[f] for f in UNKNOWNS) + ") | distance, no model error | median "
           "distance under the draws | worst | " + " | ".join(f"{t.name}: median (min-max)" for t in res.targets)
           + " |", "|" + "---|" * (4 + len(res.targets))]
    for row in res.model_error:
        d = np.array([r["distance"] for r in row["draws"]], dtype=float)
        v = np.array([r["values"] for r in row["draws"]], dtype=float)
        cells = [f"{np.median(v[:, i]):.4f} ({v[:, i].min():.4f}-{v[:, i].max():.4f})" for i in range(v.shape[1])]
        out.append("| " + ", ".join(_lvl(f, row["levels"][f]) for f in UNKNOWNS) + f" | {row['distance']:.3f} | "
                   f"{np.nanmedian(d):.3f} | {np.nanmax(d):.3f} | " + " | ".join(cells) + " |")
    best = res.model_error[0]
    out += ["", "Every draw, on the closest set (" + ", ".join(_lvl(f, best["levels"][f]) for f in UNKNOWNS) + "):",
            "", "| draw | " + " | ".join(FACTOR_TITLES[f].removeprefix("model error: ") for f in DRAWN) + " | "
            + " | ".join(t.name for t in res.targets) + " | distance |",
            "|" + "---|" * (2 + len(DRAWN) + len(res.targets))]
    for i, r in enumerate(best["draws"]):
        out.append(f"| {i} | " + " | ".join(f"{r['scales'][f]:.4f}" for f in DRAWN) + " | "
                   + " | ".join(f"{x:.4f}" for x in r["values"]) + f" | {r['distance']:.3f} |")
    return "\n".join(out)


def as_json(res: SensitivityResult) -> dict[str, Any]:
    def num(x: float) -> float | None:
        return None if math.isnan(x) else float(x)

    return {
        "targets": [dataclasses.asdict(t) for t in res.targets],
        "nominal": res.nominal,
        "nominal_values": [num(x) for x in res.nominal_values],
        "tornado": {f: [{"level": v, "values": [num(x) for x in vals]} for v, vals in rows]
                    for f, rows in res.tornado.items()},
        "grid": [{"levels": s, "values": [num(x) for x in v], "distance": num(d)} for s, v, d in res.ranked()],
        "matching_all_within": {"tolerance_rel": res.tolerance_rel, "sets": res.matching_all},
        "runs": res.runs,
        "model_error": {"seed": res.model_error_seed, "ranges": {k: list(v) for k, v in res.model_error_ranges.items()},
                        "sets": [{"levels": row["levels"], "values": [num(x) for x in row["values"]],
                                  "distance": num(row["distance"]),
                                  "draws": [{"scales": r["scales"], "values": [num(x) for x in r["values"]],
                                             "distance": num(r["distance"])} for r in row["draws"]]}
                                 for row in res.model_error]},
    }


def plot_tornado(res: SensitivityResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(res.targets)
    fig, axes = plt.subplots(1, n, figsize=(3.4 * n, 3.6), sharey=True)
    axes = np.atleast_1d(axes)

    def span(f: str, i: int) -> tuple[float, float]:
        vals = [v[i] for _, v in res.tornado[f] if math.isfinite(v[i])]
        c = res.nominal_values[i]
        return min(vals, default=c), max(vals, default=c)

    # One order for every panel (labels are shared): by the summed span relative to the thesis value.
    order = sorted(FACTORS, key=lambda f: sum((span(f, i)[1] - span(f, i)[0]) / t.value
                                              for i, t in enumerate(res.targets)))
    for i, (ax, t) in enumerate(zip(axes, res.targets, strict=True)):
        for j, f in enumerate(order):
            lo, hi = span(f, i)
            ax.barh(j, max(hi - lo, 1e-9), left=lo, color="tab:blue", alpha=0.7)
        ax.axvline(res.nominal_values[i], color="k", lw=1, label="our defaults")
        ax.axvline(t.value, color="tab:red", lw=1.5, ls="--", label="thesis")
        ax.set_yticks(range(len(order)))
        ax.set_yticklabels([FACTOR_TITLES[f] for f in order], fontsize=7)
        ax.set_title(f"{t.name} [Nm]", fontsize=9)
        ax.set_xlabel("RMSE [Nm]", fontsize=8)
        if i == 0:
            ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("Sensitivity of the thesis's numbers to the unknowns (one factor at a time)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

"""Identification of a run: pick the experiment's samples, call the fits, collect the parameters.

This module is the pure core behind ``ros2 run jlo_ident identify`` (no rclpy): it turns a
:class:`~jlo_ident.rundata.RunData` into :class:`ExperimentResult` s and those into the parameter
file the plant and the controllers load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import to_dict

from jlo_msgs_py import topics

from .core import excitation
from .core.friction import identify_friction, steady_samples
from .core.motor import extract_step_records, identify_motor
from .core.results import FitResult
from .core.stiffness import identify_load_side, identify_motor_side, load_force_plateau
from .device_clock import MAX_FILL_IN_STEP, drop_steps_with_long_fills, has_device_clock, on_device_clock
from .errors import DataError, IdentError
from .rundata import RunData

EXPERIMENT_CHOICES = (*excitation.EXPERIMENTS, "all")
CONTROLLER_NODE = "feedback_linearizing"  # jlo_controller's model-based controller (Sec. 5.1)


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of an identification (CLI flags of ``identify``)."""

    experiment: str = "all"
    base: PlantParams = field(default_factory=PlantParams)
    motor_domain: str = "zoh"
    plateau_min_level_rad_s: float | None = None
    load_deflection_limit_m: float | None = None
    load_discard_s: float = 10.0
    folds: int = 5
    seed: int = 0
    validate: bool = True
    max_nrmse: float = 0.25  # ASSUMPTION: above the thesis's worst fit, friction's 0.137 (App. B.2)
    # "device": a run that carries the device's own cycles (the hardware bridge's jlo/device/cycle)
    # is fitted on the device's clock (jlo_ident.device_clock); "bridge": on the bridge's samples
    clock: str = "device"


@dataclass
class ExperimentResult:
    experiment: str
    source: str
    results: list[FitResult] = field(default_factory=list)
    ident: Any = None
    run: RunData | None = None
    validation: Any = None
    error: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.error is None


def geometry_of(params: PlantParams) -> tuple[float, float, float, float]:
    g = params.geometry
    return (g.a_m, g.b_m, g.alpha_rad, g.beta_rad)


# ---- which experiment does a run hold? ----------------------------------------------------------
def _runs(u: np.ndarray) -> list[tuple[int, int, float]]:
    change = np.flatnonzero(np.diff(u) != 0.0) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [u.size]))
    return [(int(a), int(b), float(u[a])) for a, b in zip(starts, stops, strict=True)]


# What the data must show of an experiment's set-up when the bag has no /jlo/ident/experiment
# description (a walking bag was taken for the stiffness experiment and fitted to the
# optimizer's bound). ASSUMPTIONS, the thesis gives no numbers: Sec. 4.1 locks the ankle for
# experiment 1 and App. B.1 for the friction runs; Sec. 3.1 disconnects the motor from the screw,
# so the loadcell reads no spring torque; Sec. 4.1 exp. 2 holds the motor still.
ANKLE_LOCKED_SPAN_RAD = 0.01  # theta_e constant: 0.6 deg, the gait spans ~0.5 rad
DISCONNECTED_TORQUE_NM = 0.5  # |tau_s| 99th percentile (offset removed); 10x the plant's loadcell noise
MOTOR_HELD_SPAN_RAD = 0.05  # theta_m constant (as load_side_data refuses beyond it)
SETUP_OF = {"motor": "the motor disconnected from the screw (Sec. 3.1)",
            "stiffness": "the ankle locked (Sec. 4.1, exp. 1)", "friction": "the ankle locked (App. B.1)",
            "load": "the motor held still (Sec. 4.1, exp. 2)"}


def _span(x: np.ndarray) -> float:
    f = x[np.isfinite(x)]
    return float(np.max(f) - np.min(f)) if f.size else 0.0


def setup_problem(run: RunData, experiment: str) -> str | None:
    """None when the data show ``experiment``'s set-up, else what they show instead (one phrase)."""
    if experiment in ("stiffness", "friction"):
        span = _span(run.theta_e)
        if span > ANKLE_LOCKED_SPAN_RAD:
            return f"the ankle angle spans {span:.3g} rad (locked: within {ANKLE_LOCKED_SPAN_RAD:g} rad)"
    elif experiment == "motor":
        ts = run.tau_s[np.isfinite(run.tau_s)]
        if ts.size:
            p99 = float(np.percentile(np.abs(ts - np.median(ts)), 99.0))
            if p99 > DISCONNECTED_TORQUE_NM:
                return (f"the spring torque reaches {p99:.3g} Nm (99th percentile; disconnected: below "
                        f"{DISCONNECTED_TORQUE_NM:g} Nm)")
    elif experiment == "load":
        span = _span(run.theta_m)
        if span > MOTOR_HELD_SPAN_RAD:
            return f"the motor position spans {span:.3g} rad (held: within {MOTOR_HELD_SPAN_RAD:g} rad)"
    return None


def refuse_setup(run: RunData, experiments: list[str]) -> None:
    """Raise a one-line DataError naming, for each experiment, the set-up the data do not show."""
    why = "; ".join(f"{e} needs {SETUP_OF[e]}, but {setup_problem(run, e)}" for e in experiments)
    marker = topics.resolve(topics.IDENT_EXPERIMENT)
    raise DataError(f"{run.source}: no {marker} description, and the data do not show an "
                    f"identification set-up: {why} (record with `ros2 run jlo_ident excite`)")


def _guess(run: RunData) -> list[str]:
    u = run.command
    if not np.all(np.isfinite(u)):
        raise DataError(f"{run.source}: the motor velocity command contains NaN/inf")
    if float(np.max(np.abs(u))) == 0.0:
        return ["load"]
    runs = _runs(u)
    nonzero = [r for r in runs if r[2] != 0.0]
    rate = run.sample_rate_hz
    if nonzero and len(runs) < 0.01 * u.size and all(b - a <= 1.0 * rate for a, b, _ in nonzero):
        return ["motor"]
    out = ["stiffness"]
    mask, count = steady_samples(u, rate)
    if count >= 2 and np.any(u[mask] > 0) and np.any(u[mask] < 0):
        out.append("friction")
    return out


def classify(run: RunData) -> list[str]:
    """The experiments a run can serve: the excite node's marker if the bag has one, else guessed
    from the commands (all zero -> load; short steps from rest -> motor; otherwise stiffness, plus
    friction when it has constant velocities in both directions) and kept only where the data
    show the experiment's set-up (:func:`setup_problem`); none left is a DataError."""
    if run.marker and run.marker.get("experiment") in excitation.EXPERIMENTS:
        return [str(run.marker["experiment"])]
    guesses = _guess(run)
    kept = [e for e in guesses if setup_problem(run, e) is None]
    if not kept:
        refuse_setup(run, guesses)
    return kept


def experiment_samples(run: RunData, experiment: str) -> tuple[RunData, list[str]]:
    """The part of the run that belongs to the experiment (the marker's cycles when there is one)."""
    notes: list[str] = []
    m = run.marker
    if not m or m.get("experiment") != experiment:
        return run, notes
    try:
        first = int(m["first_stamp_ns"])
        n = int(m["n_cycles"])
        ex = excitation.build(experiment, **dict(m.get("settings", {})))
    except (KeyError, TypeError, ValueError, IdentError) as exc:
        notes.append(f"experiment description in the bag is unusable ({exc}); using all samples")
        return run, notes
    period = run.period_ns
    if period <= 0:
        raise DataError(f"{run.source}: too short to identify ({run.n} cycles)")
    # align by stamp: a recorder that subscribed late misses the first cycles, a stopped one the last
    a = int(np.searchsorted(run.stamp_ns, first))
    b = int(np.searchsorted(run.stamp_ns, first + n * period))
    if b <= a:
        raise DataError(f"{run.source}: the bag holds none of the {experiment} experiment's cycles (stamps "
                        f"{first} ns on, the bag {int(run.stamp_ns[0])}..{int(run.stamp_ns[-1])} ns)")
    part = run.slice(a, b)
    k0 = int((int(part.stamp_ns[0]) - first) // period)
    if b - a < n:
        notes.append(f"the bag holds {b - a} of the experiment's {n} cycles (truncated: {k0} missing at the start, "
                     f"{n - k0 - (b - a)} at the end)")
    k = max(0, min(part.n, ex.n_cycles - k0))
    diff = float(np.max(np.abs(part.command[:k] - ex.commands_rad_s[k0:k0 + k]))) if k else 0.0
    if diff > 1e-9:
        notes.append(f"recorded commands differ from the regenerated schedule by up to {diff:.3g} rad/s "
                     "(another controller?); the recorded ones are used")
    return part, notes


# ---- one experiment ---------------------------------------------------------------------------------
def identify_run(run: RunData, experiment: str, options: IdentifyOptions) -> ExperimentResult:
    """Run the fits of ``experiment`` on ``run``; a DataError becomes the result's ``error``."""
    out = ExperimentResult(experiment, run.source, notes=list(run.notes))
    try:
        if not run.marker and setup_problem(run, experiment) is not None:
            refuse_setup(run, [experiment])
        part, notes = experiment_samples(run, experiment)
        out.notes.extend(notes)
        if options.clock == "device" and has_device_clock(part):
            part = on_device_clock(part)
            out.notes.append(part.notes[-1])
        out.run = part
        _fit(out, part, experiment, options)
    except IdentError as exc:
        out.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return out


def _fit(out: ExperimentResult, run: RunData, experiment: str, o: IdentifyOptions) -> None:
    base = o.base
    fs = run.sample_rate_hz
    lam = base.motor.screw_ratio_m_rad
    geo = geometry_of(base)
    ident: Any
    if experiment == "motor":
        u, v = run.command, run.dtheta_m
        if run.filled is not None and run.filled.any():
            u, v, dropped = drop_steps_with_long_fills(u, v, run.filled, extract_step_records(u, v, fs))
            if dropped:
                out.notes.append(f"{dropped} step(s) left out: more than {MAX_FILL_IN_STEP} device cycles in a row "
                                 "never read inside them")
        ident = identify_motor(u, v, fs, domain=o.motor_domain,
                               plateau_min_level_rad_s=o.plateau_min_level_rad_s)
    elif experiment == "stiffness":
        ident = identify_motor_side(run.theta_m, run.theta_e, run.tau_s, fs, lam, geo, folds=o.folds, seed=o.seed)
    elif experiment == "load":
        exclude = None
        ratio = base.load.transmission_ratio
        if run.limit_flags is not None:
            exclude = (run.limit_flags & topics.LIMIT_LOAD_MODEL_RANGE) != 0
            if exclude.any():
                out.notes.append(f"{int(exclude.sum())} samples flagged by the plant as outside its load-model "
                                 "validity range (/jlo/plant/internals) are left out")
        else:
            # no simulator flags (a bag from hardware, or recorded without /jlo/plant/internals):
            # the validity range from the measured signals, where the force stops growing
            exclude, onset = load_force_plateau(run.theta_e, run.tau_s, fs, geo, ratio)
            if onset is not None:
                out.notes.append(f"{int(exclude.sum())} samples beyond x = {onset:.4g} m, where the measured "
                                 "load-side force stops growing (a model held at its bound or a clipped loadcell; "
                                 "no /jlo/plant/internals in the bag), are left out")
        load_ident = identify_load_side(run.theta_m, run.theta_e, run.tau_s, fs, geo, transmission_ratio=ratio,
                                        deflection_limit_m=o.load_deflection_limit_m, exclude=exclude,
                                        discard_s=o.load_discard_s, folds=o.folds, seed=o.seed)
        ident = load_ident
        bound = float(np.max(load_ident.data.deflection_m))
        out.notes.append(f"load-side deflection x = transmission_ratio * r * theta_e with load.transmission_ratio = "
                         f"{ratio:.4g} taken from the base parameters: the ratio and the Eq. 4.2 / 4.4 coefficients "
                         "are not separately identifiable, so the identified coefficients hold only with this "
                         "ratio (give the plant's file with --base-params)")
        out.notes.append(f"load-side models fitted on deflections x from 0 to {bound:.4g} m "
                         + ("(the given validity bound)" if o.load_deflection_limit_m is not None else
                            "(the recorded range inside the validity range)")
                         + "; outside it they are extrapolations (the plant holds its load model at "
                           "load.deflection_limit_m)")
        ident.results[0].details["validity_bound_m"] = bound
        ident.results[1].details["validity_bound_m"] = bound
    elif experiment == "friction":
        ident = identify_friction(run.command, run.dtheta_m, run.theta_e, run.tau_m, run.tau_s, fs, lam, geo,
                                  folds=o.folds, seed=o.seed)
    else:
        raise DataError(f"unknown experiment {experiment!r}")
    out.ident = ident
    out.results = list(ident.results)
    check_cross_validation(out.results, o.max_nrmse)


def check_cross_validation(results: list[FitResult], max_nrmse: float) -> None:
    """A model whose held-out folds it does not predict (mean validation NRMSE, Sec. 4.2) is no fit."""
    for r in results:
        val = r.mean_validation_nrmse
        if r.success and val is not None and not val <= max_nrmse:
            r.success = False
            r.message = (f"fails its cross-validation: mean validation NRMSE {val:.3g} > {max_nrmse:g} "
                         f"(--max-nrmse): {r.message}")


def failures_of(er: ExperimentResult) -> list[str]:
    """One phrase per fit of a finished experiment that may not be written (failed, not rejected)."""
    return [f"{r.name}: {r.message}" for r in er.results if r.failed]


# ---- parameters -------------------------------------------------------------------------------------
def identified_plant_parameters(results: list[ExperimentResult]) -> dict[str, dict[str, Any]]:
    """Nested plant parameters (``jlo_model.params`` names) of every successful fit."""
    out: dict[str, dict[str, Any]] = {}
    for er in results:
        if not er.ok:
            continue
        for r in er.results:
            if not r.success or r.rejected:
                continue
            p = r.params
            if r.name == "motor.acceleration_limit":
                out.setdefault("motor", {})["acceleration_limit_rad_s2"] = float(p["acceleration_limit_rad_s2"])
            elif r.name == "motor.second_order":
                m = out.setdefault("motor", {})
                m["tf_a1_per_s"] = float(p["tf_a1_per_s"])
                m["tf_a0_per_s2"] = float(p["tf_a0_per_s2"])
            elif r.name == "motor.third_order":  # only when the F-test kept it (core/pole_test.py)
                out.setdefault("motor", {})["third_order_pole_rad_s"] = float(p["third_order_pole_rad_s"])
            elif r.name in ("spring.power_law", "load.power_law"):
                grp = out.setdefault(r.name.split(".")[0], {})
                grp["power_law_k"] = float(p["power_law_k"])
                grp["power_law_p"] = float(p["power_law_p"])
            elif r.name in ("spring.polynomial", "load.polynomial"):
                out.setdefault(r.name.split(".")[0], {})["polynomial_k"] = [float(v) for v in p["polynomial_k"]]
            elif r.name == "friction.static_lugre":
                out["friction"] = {k: float(v) for k, v in p.items()}
    return out


def merged_plant_params(base: PlantParams, identified: dict[str, dict[str, Any]]) -> PlantParams:
    """``base`` with the identified values on top, validated like any plant file."""
    return load_plant_params(to_dict(base), identified, node_name=None)


def controller_model_parameters(identified: dict[str, dict[str, Any]], base: PlantParams) -> dict[str, Any]:
    """The feedback-linearizing controller's ``model`` group (jlo_controller, Sec. 5.1) for the
    identified spring and load models: the controller keeps its own copy of the plant model."""
    model: dict[str, Any] = {}
    if "spring" in identified and "power_law_k" in identified["spring"]:
        model["spring"] = {"power_law_k": identified["spring"]["power_law_k"],
                           "power_law_p": identified["spring"]["power_law_p"],
                           "screw_lead_m": base.motor.screw_lead_m}
    if "load" in identified:
        # the rest of the load model as the plant file has it: the identified coefficients only hold
        # with the base's transmission ratio (not identifiable), bound and model choice
        model["load"] = {"model": base.load.model, "transmission_ratio": base.load.transmission_ratio,
                         "deflection_limit_m": base.load.deflection_limit_m, **identified["load"]}
    return model


def finite_params(params: dict[str, dict[str, Any]]) -> None:
    for grp, vals in params.items():
        for k, v in vals.items():
            for x in (v if isinstance(v, list) else [v]):
                if not math.isfinite(float(x)):
                    raise DataError(f"identified parameter {grp}.{k} = {x} is not finite")


def with_identified(base: PlantParams, identified: dict[str, dict[str, Any]]) -> PlantParams:
    finite_params(identified)
    return merged_plant_params(base, identified)


def replace_base(options: IdentifyOptions, base: PlantParams) -> IdentifyOptions:
    return replace(options, base=base)

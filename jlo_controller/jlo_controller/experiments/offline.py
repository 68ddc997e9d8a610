"""The offline path of a scenario: the plant core and the controller cores' compiled laws.

Each controller of a scenario runs on a fresh :class:`~jlo_sim.core.plant.Plant` through
``jlo_controller.core.simulate`` (``run_closed_loop`` with the controller's numba law), with the
references the reference node would publish for those cycles. A switched scenario runs the first
controller up to the switch cycle, then resets the second from the plant's current state and
runs it from that cycle on, as the manager does. The robustness sweep perturbs the controllers'
model parameters against the plant's and scores many seeded runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from jlo_msgs_py.config import ParameterError
from jlo_sim.core.params import PlantParams
from jlo_sim.core.plant import Plant

from jlo_controller.core import Controller, Reference, create, get, make_reference, references_for, simulate

from . import metrics as M
from .errors import RunError
from .report import SweepResult
from .scenario import ControllerSpec, Scenario
from .trace import RunTrace, from_outputs

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def n_cycles(scenario: Scenario, plant: PlantParams) -> int:
    """Control cycles of the scenario's duration."""
    return int(round(scenario.duration_s * plant.control_rate_hz))


def switch_cycle(scenario: Scenario, plant: PlantParams) -> int:
    """The first cycle of the controller switched to (the switch time rounded to a cycle)."""
    return int(round(scenario.switch.at_s * plant.control_rate_hz))


def make_controller(spec: ControllerSpec, *extra: Mapping[str, Any]) -> Controller:
    """The controller core of ``spec``: its defaults, the scenario's overrides, then ``extra``."""
    try:
        return create(spec.kind, dict(spec.params), *extra)
    except ParameterError as exc:
        raise ParameterError(f"controller '{spec.label}' ({spec.kind}): {exc}") from None


def make_scenario_reference(scenario: Scenario) -> Reference:
    try:
        return make_reference(dict(scenario.reference))
    except ParameterError as exc:
        raise ParameterError(f"in the scenario's 'reference': {exc}") from None


def check_components(scenario: Scenario) -> None:
    """Build every part once, so a bad controller or reference parameter fails before any run."""
    make_scenario_reference(scenario)
    for spec in scenario.controllers:
        make_controller(spec)


def scenario_references(scenario: Scenario, plant_params: PlantParams) -> np.ndarray:
    plant = Plant(plant_params)
    return references_for(plant, make_scenario_reference(scenario), n_cycles(scenario, plant_params))


def scenario_horizon(scenario: Scenario, plant_params: PlantParams, n: int) -> Callable[[int], np.ndarray] | None:
    """What the reference node publishes on /jlo/reference/horizon with the reference of cycle k
    (issue 11): the same compiled reference sampled over the next ``horizon_cycles`` cycles."""
    h = scenario.horizon_cycles
    ref = make_scenario_reference(scenario)
    if h <= 0 or ref.needs_gait_phase:
        return None
    from jlo_controller.core.preview import horizon_values

    ahead = horizon_values(ref, 0, n + h, plant_params.control_period_ns)
    return lambda k: ahead[k:k + h]


def run_controller(scenario: Scenario, spec: ControllerSpec, references: np.ndarray | None = None,
                   *extra: Mapping[str, Any]) -> RunTrace:
    """One controller over the whole scenario on a fresh plant."""
    pp = scenario.plant_params()
    refs = scenario_references(scenario, pp) if references is None else references
    plant = Plant(pp)
    ctrl = make_controller(spec, *extra)
    run = simulate(plant, ctrl, refs, horizon=scenario_horizon(scenario, pp, refs.shape[0]))
    res = run.result
    tr = from_outputs(spec.label, pp.control_period_ns, res.outputs, res.commands, refs)
    if res.fault_cycle is not None:
        raise RunError(f"controller '{spec.label}' gave a NaN/inf command at cycle {res.fault_cycle} "
                       "(the drive would fault)")
    return tr


def run_switched(scenario: Scenario, references: np.ndarray | None = None) -> RunTrace:
    """First controller until the switch cycle, then ``switch.to`` (reset from the current state)."""
    pp = scenario.plant_params()
    refs = scenario_references(scenario, pp) if references is None else references
    k_sw = switch_cycle(scenario, pp)
    first = scenario.controllers[0]
    second = scenario.controller(scenario.switch.to)
    plant = Plant(pp)
    a = simulate(plant, make_controller(first), refs[:k_sw])
    if a.result.fault_cycle is not None:
        raise RunError(f"controller '{first.label}' gave a NaN/inf command at cycle {a.result.fault_cycle}")
    b = simulate(plant, make_controller(second), refs[k_sw:])  # reset from the state of cycle k_sw
    if b.result.fault_cycle is not None:
        raise RunError(f"controller '{second.label}' gave a NaN/inf command at cycle {b.result.fault_cycle}")
    outputs = np.vstack([a.outputs[:-1], b.outputs])
    commands = np.concatenate([a.commands, b.commands])
    active = np.concatenate([np.zeros(k_sw, dtype=np.int64), np.ones(refs.shape[0] - k_sw, dtype=np.int64)])
    label = f"{first.label} -> {second.label}"
    return from_outputs(label, pp.control_period_ns, outputs, commands, refs, active=active,
                        controllers=(first.label, second.label), switch_cycles=(k_sw,))


def run_offline(scenario: Scenario, progress: Progress = _quiet) -> list[RunTrace]:
    """All runs of a scenario (one per controller, or one switched run)."""
    pp = scenario.plant_params()
    refs = scenario_references(scenario, pp)
    if scenario.switch.enabled:
        progress(f"[offline] {scenario.name}: switched run {scenario.controllers[0].label} -> "
                 f"{scenario.switch.to} at {scenario.switch.at_s:g} s")
        return [run_switched(scenario, refs)]
    traces = []
    for spec in scenario.controllers:
        progress(f"[offline] {scenario.name}: {spec.label} ({scenario.duration_s:g} s)")
        traces.append(run_controller(scenario, spec, refs))
    return traces


# ---- robustness sweep ----------------------------------------------------------------------------


def has_model(spec: ControllerSpec) -> bool:
    """True when the controller carries its own plant model (a ``model`` parameter group)."""
    import dataclasses

    return any(f.name == "model" for f in dataclasses.fields(get(spec.kind).Params))


def perturbed_model(plant: PlantParams, k_scale: float, p_scale: float, r_scale: float) -> dict[str, Any]:
    """Overrides of a controller's ``model`` group: the plant's spring (Eq. 4.3) with k and p scaled,
    and the geometry of Eq. 5.5 with a and b scaled together (l scales with them, so r scales
    exactly by ``r_scale`` at every ankle angle)."""
    g = plant.geometry
    return {"model": {
        "spring": {"power_law_k": plant.spring.power_law_k * k_scale,
                   "power_law_p": plant.spring.power_law_p * p_scale,
                   "screw_lead_m": plant.motor.screw_lead_m},
        "geometry": {"a_m": g.a_m * r_scale, "b_m": g.b_m * r_scale, "alpha_rad": g.alpha_rad,
                     "beta_rad": g.beta_rad},
    }}


def sweep_draws(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k, p, r) scales of every run, uniform and independent, from ``sweep.seed`` only."""
    sw = scenario.sweep
    rng = np.random.default_rng(sw.seed)
    n = sw.runs
    k = rng.uniform(1 - sw.spring_k_rel, 1 + sw.spring_k_rel, n)
    p = rng.uniform(1 - sw.spring_p_rel, 1 + sw.spring_p_rel, n)
    r = rng.uniform(1 - sw.moment_arm_rel, 1 + sw.moment_arm_rel, n)
    return k, p, r


def run_sweep(scenario: Scenario, progress: Progress = _quiet) -> tuple[list[SweepResult], dict[str, float]]:
    """RMSE over the run of every (controller, perturbed model); same draws for every controller."""
    pp = scenario.plant_params()
    refs = scenario_references(scenario, pp)
    k, p, r = sweep_draws(scenario)
    results: list[SweepResult] = []
    nominal: dict[str, float] = {}
    for spec in scenario.controllers:
        tr = run_controller(scenario, spec, refs)
        nominal[spec.label] = M.rmse(tr.tau_s, tr.tau_des)
        if not has_model(spec):
            progress(f"[sweep] {spec.label}: no model to perturb, RMSE {nominal[spec.label]:.4f} Nm (baseline)")
            continue
        rmse = np.full(k.size, math.nan)
        faults = 0
        for i in range(k.size):
            extra = perturbed_model(pp, k[i], p[i], r[i])
            try:
                t_i = run_controller(scenario, spec, refs, extra)
                rmse[i] = M.rmse(t_i.tau_s, t_i.tau_des)
            except RunError:
                faults += 1
            if (i + 1) % max(1, k.size // 4) == 0 or i + 1 == k.size:
                progress(f"[sweep] {spec.label}: {i + 1}/{k.size} perturbed runs")
        results.append(SweepResult(spec.label, k.copy(), p.copy(), r.copy(), rmse, faults))
    return results, nominal

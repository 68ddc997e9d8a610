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
from dataclasses import dataclass
from typing import Any

import numpy as np
from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError
from jlo_sim.core.plant import Plant

from jlo_controller.core import Controller, Reference, create, get, make_reference, references_for, simulate
from jlo_controller.core.offline import phase_in_loop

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
    """What the reference node publishes on /jlo/reference/horizon with the reference of cycle k:
    the same compiled reference sampled over the next ``horizon_cycles`` cycles."""
    h = scenario.horizon_cycles
    ref = make_scenario_reference(scenario)
    if h <= 0 or ref.needs_gait_phase:
        return None
    from jlo_controller.core.preview import horizon_values

    ahead = horizon_values(ref, 0, n + h, plant_params.control_period_ns)
    return lambda k: ahead[k:k + h]


def scenario_phase_in_loop(scenario: Scenario, plant_params: PlantParams) -> bool:
    """Gait-triggered pulses against the entraining wearer: each run computes its own references in
    the loop (``core.offline.phase_in_loop``; no shared ``scenario_references``)."""
    return phase_in_loop(plant_params, make_scenario_reference(scenario))


def run_controller(scenario: Scenario, spec: ControllerSpec, references: np.ndarray | None = None,
                   *extra: Mapping[str, Any]) -> RunTrace:
    """One controller over the whole scenario on a fresh plant."""
    pp = scenario.plant_params()
    plant = Plant(pp)
    ctrl = make_controller(spec, *extra)
    if references is None and scenario_phase_in_loop(scenario, pp):
        run = simulate(plant, ctrl, make_scenario_reference(scenario), n_cycles(scenario, pp))
        refs = run.references
    else:
        refs = scenario_references(scenario, pp) if references is None else references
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
    if references is None and scenario_phase_in_loop(scenario, pp):
        raise RunError(f"{scenario.name}: a controller switch with gait-triggered pulses against the entraining "
                       "wearer is not supported offline")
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
    refs = None if scenario_phase_in_loop(scenario, pp) else scenario_references(scenario, pp)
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


DRAWS = ("k_scale", "p_scale", "r_scale", "load_ratio_scale", "load_bound_scale", "drive_omega_scale",
         "drive_zeta_scale", "acceleration_limit_scale")


def perturbed_model(plant: PlantParams, k_scale: float, p_scale: float, r_scale: float, load_ratio_scale: float = 1.0,
                    load_bound_scale: float = 1.0) -> dict[str, Any]:
    """Overrides of a controller's ``model`` group: the plant's spring (Eq. 4.3) with k and p scaled,
    the geometry of Eq. 5.5 with a and b scaled together (l scales with them, so r scales
    exactly by ``r_scale`` at every ankle angle), and the controllers' nominal wearer model (their
    default load side, whatever the plant's) with its transmission ratio and validity bound scaled."""
    g = plant.geometry
    load = PlantParams().load
    return {"model": {
        "spring": {"power_law_k": plant.spring.power_law_k * k_scale,
                   "power_law_p": plant.spring.power_law_p * p_scale,
                   "screw_lead_m": plant.motor.screw_lead_m},
        "geometry": {"a_m": g.a_m * r_scale, "b_m": g.b_m * r_scale, "alpha_rad": g.alpha_rad,
                     "beta_rad": g.beta_rad},
        "load": {"transmission_ratio": load.transmission_ratio * load_ratio_scale,
                 "deflection_limit_m": load.deflection_limit_m * load_bound_scale},
    }}


def perturbed_plant(plant: PlantParams, omega_scale: float, zeta_scale: float, acc_scale: float) -> dict[str, Any]:
    """Plant overrides of a sweep run: the velocity loop of Eq. 3.4 with omega_n and zeta scaled
    (a0 = omega_n^2, a1 = 2 zeta omega_n) and the acceleration limit scaled."""
    m = plant.motor
    omega = math.sqrt(m.tf_a0_per_s2) * omega_scale
    zeta = m.tf_a1_per_s / (2.0 * math.sqrt(m.tf_a0_per_s2)) * zeta_scale
    return {"motor": {"tf_a0_per_s2": omega * omega, "tf_a1_per_s": 2.0 * zeta * omega,
                      "acceleration_limit_rad_s2": m.acceleration_limit_rad_s2 * acc_scale}}


def sweep_draws(scenario: Scenario) -> dict[str, np.ndarray]:
    """The scales of every run (``DRAWS``), uniform and independent, from ``sweep.seed`` only (k, p and r
    first: the same values as a sweep of those three alone)."""
    sw = scenario.sweep
    rng = np.random.default_rng(sw.seed)
    n = sw.runs
    ranges = ((1 - sw.spring_k_rel, 1 + sw.spring_k_rel), (1 - sw.spring_p_rel, 1 + sw.spring_p_rel),
              (1 - sw.moment_arm_rel, 1 + sw.moment_arm_rel), (1 - sw.load_ratio_rel, 1 + sw.load_ratio_rel),
              (1 - sw.load_bound_rel, 1 + sw.load_bound_rel), (1 - sw.drive_omega_rel, 1 + sw.drive_omega_rel),
              (1 - sw.drive_zeta_rel, 1 + sw.drive_zeta_rel), (sw.acceleration_limit_min_scale, 1.0))
    return {name: rng.uniform(lo, hi, n) for name, (lo, hi) in zip(DRAWS, ranges, strict=True)}


@dataclass(frozen=True)
class BatchOptions:
    """Where the offline batches (the sweep's runs) are computed: :func:`.batch.map_tasks`'s options.

    The default runs in-process; the command line's default is the embedded LocalCluster."""

    scheduler: str | None = None  # tcp://HOST:PORT of an existing Dask scheduler
    workers: int | None = 0  # processes of the embedded LocalCluster; None = cores, 0 = in-process
    progress: bool = True  # progress bar on stderr (only on a terminal)


def sweep_task(task: tuple[Scenario, int, tuple[float, ...] | None]) -> float:
    """One run of the sweep: controller ``scenario.controllers[i]``, with its model and the plant
    perturbed by the scales of ``DRAWS`` (``None``: the nominal run). RMSE over the run [Nm] (of the
    delivered torque with realistic sensors); NaN when the controller faulted. Self-contained (the
    references are recomputed from the scenario), so it runs unchanged on any Dask worker."""
    import dataclasses

    from jlo_msgs_py.config import merge

    from .scoring import scored_torque

    scenario, i, scales = task
    spec = scenario.controllers[i]
    pp = scenario.plant_params()
    extra: tuple[dict[str, Any], ...] = ()
    if scales is not None:
        extra = (perturbed_model(pp, *scales[:5]),)
        scenario = dataclasses.replace(scenario, plant=merge(dict(scenario.plant), perturbed_plant(pp, *scales[5:])))
        pp = scenario.plant_params()
    refs = None if scenario_phase_in_loop(scenario, pp) else scenario_references(scenario, pp)
    try:
        tr = run_controller(scenario, spec, refs, *extra)
    except RunError:
        if scales is None:
            raise
        return math.nan
    return float(M.rmse(scored_torque(tr, scenario), tr.tau_des))


def sweep_tasks(scenario: Scenario) -> list[tuple[Scenario, int, tuple[float, ...] | None]]:
    """The sweep's runs: the nominal run of every controller, then the perturbed runs of every
    controller with a model (the same draws for each)."""
    d = sweep_draws(scenario)
    cols = np.column_stack([d[name] for name in DRAWS]) if scenario.sweep.runs else np.zeros((0, len(DRAWS)))
    tasks: list[tuple[Scenario, int, tuple[float, ...] | None]] = [
        (scenario, i, None) for i in range(len(scenario.controllers))]
    for i, spec in enumerate(scenario.controllers):
        if has_model(spec):
            tasks += [(scenario, i, tuple(float(v) for v in row)) for row in cols]
    return tasks


def run_sweep(scenario: Scenario, progress: Progress = _quiet, batch: BatchOptions | None = None
              ) -> tuple[list[SweepResult], dict[str, float]]:
    """RMSE over the run of every (controller, perturbed model); same draws for every controller.

    The runs are independent tasks computed by :func:`.batch.map_tasks` (in-process by default, or
    on Dask per ``batch``); the results are the same bit for bit wherever they run."""
    from .batch import map_tasks

    opts = BatchOptions() if batch is None else batch
    draws = sweep_draws(scenario)
    n_runs = scenario.sweep.runs
    tasks = sweep_tasks(scenario)
    where = (opts.scheduler if opts.scheduler else "in-process" if opts.workers == 0
             else f"a local Dask cluster ({opts.workers or 'all cores'} workers)")
    progress(f"[sweep] {scenario.name}: {len(tasks)} runs on {where}")
    values = map_tasks(sweep_task, tasks, scheduler=opts.scheduler, workers=opts.workers,
                       progress=opts.progress, label=f"sweep {scenario.name}")
    n_ctrl = len(scenario.controllers)
    nominal = {spec.label: values[i] for i, spec in enumerate(scenario.controllers)}
    results: list[SweepResult] = []
    at = n_ctrl
    for spec in scenario.controllers:
        if not has_model(spec):
            progress(f"[sweep] {spec.label}: no model to perturb, RMSE {nominal[spec.label]:.4f} Nm (baseline)")
            continue
        rmse = np.array(values[at:at + n_runs], dtype=float)
        at += n_runs
        faults = int(np.count_nonzero(np.isnan(rmse)))
        progress(f"[sweep] {spec.label}: {n_runs} perturbed runs, {faults} faulted")
        results.append(SweepResult(spec.label, draws["k_scale"].copy(), draws["p_scale"].copy(),
                                   draws["r_scale"].copy(), rmse, faults,
                                   draws={k: v.copy() for k, v in draws.items()}))
    return results, nominal

"""Experiment scenarios: typed, validated dataclasses loaded from the checked-in YAML files.

A scenario names the plant overrides (on top of ``jlo_sim/config/plant.yaml``), the torque
reference, the controllers to compare, the duration, the metrics' settings, optionally a live
switch or a robustness sweep, and the numbers the thesis reports for it (Sec. 5.3), which the
results table shows beside ours. Files: ``experiments/scenarios/<name>.yaml``; loaded with
``jlo_msgs_py.config.load`` so a bad value is refused with its name, value and valid range.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import ParameterError, load, param

from .errors import ScenarioError

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

# Metrics a scenario may compare against the thesis (keys of ``thesis.<label>``).
METRIC_NAMES = (
    "rmse_nm",  # over the whole run
    "rmse_pulses_nm",  # over the pulse windows (+ tail)
    "rmse_phase_averaged_nm",  # stride-averaged torque vs stride-averaged reference (Fig. 5.4)
    "rise_time_s",  # 10-90 % (Fig. 5.6)
    "overshoot_percent",
    "settling_time_s",
)

SENSING = ("ideal", "realistic")
REALISTIC_SUFFIX = " [realistic]"

PLOTS = ("phase_average", "limits", "step", "pulses", "switch", "sweep", "tornado", "pulse_floor")


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of the comparison: a registered controller kind and its parameter overrides."""

    label: str = param("", doc="name in tables, plots and bag folders, e.g. 'FL+FF'")
    kind: str = param("", doc="registered controller name, e.g. 'pd_star', 'feedback_linearizing'")
    params: dict[str, Any] = field(default_factory=dict)  # overrides of the controller's own YAML

    def validate(self) -> None:
        if not self.label:
            raise ParameterError("parameter 'controllers[].label' = '' must name the controller")
        if not self.kind:
            raise ParameterError(f"parameter 'controllers[{self.label}].kind' = '' must name a controller kind")
        if not isinstance(self.params, Mapping):
            raise ParameterError(f"parameter 'controllers[{self.label}].params' = {self.params!r} must be a mapping")

    @property
    def slug(self) -> str:
        """File-system friendly label ('FL+FF' -> 'fl_ff', 'PD*' -> 'pd_star')."""
        return slug(self.label)


def slug(label: str) -> str:
    out = label.replace("*", "_star").replace("+", "_")
    out = "".join(c if c.isalnum() else "_" for c in out).strip("_").lower()
    while "__" in out:
        out = out.replace("__", "_")
    return out


@dataclass(frozen=True)
class SwitchSpec:
    """A live switch (through the manager): the first controller drives, then ``to`` from ``at_s`` on."""

    enabled: bool = param(False, doc="run the controllers as one switched run instead of one run each")
    at_s: float = param(0.0, lo=0.0, doc="simulated time of the switch [s]; rounded to a control cycle")
    to: str = param("", doc="label of the controller that takes over")
    short_at_s: float = param(0.0, lo=0.0, doc="switch time with --short [s]; 0 = half the short run")


@dataclass(frozen=True)
class MetricsSpec:
    pulse_tail_s: float = param(0.1, lo=0.0, doc="pulse windows extend this long past each pulse's end [s]")
    phase_bins: int = param(100, lo=1, hi=1000, doc="gait-phase bins of the stride average (Fig. 5.4)")
    step_time_s: float = param(0.0, lo=0.0, doc="time of the reference step scored by step metrics [s]")
    step_initial_nm: float = param(0.0, doc="reference before the step [Nm]")
    step_final_nm: float = param(0.0, doc="reference after the step [Nm]; 0 = no step metrics")
    step_window_s: float = param(0.5, lo=0.0, lo_open=True, doc="samples after the step used for step metrics [s]")


@dataclass(frozen=True)
class SweepSpec:
    """Robustness sweep: the controllers' model parameters perturbed relative to the plant's, and the
    plant's drive and acceleration limit relative to what the controllers assume.

    Each run draws, uniformly and independently, relative errors of the controller's spring
    constant k_s,m and exponent p_m (Eq. 4.3), of its moment arm r (Eq. 5.5; a and b are scaled
    together, which scales r exactly), of its wearer model (load transmission ratio and validity
    bound), and of the plant's velocity loop (omega_n, zeta of Eq. 3.4) and acceleration limit.
    Deterministic from ``seed``; the first three draws are those of a sweep without the others.
    """

    runs: int = param(0, lo=0, hi=100000, doc="number of perturbed runs per controller (0 = no sweep)")
    short_runs: int = param(4, lo=1, hi=100000, doc="runs with --short")
    seed: int = param(0, lo=0, doc="seed of the perturbation draws")
    spring_k_rel: float = param(0.2, lo=0.0, hi=0.9, doc="k_s,m drawn in [1-x, 1+x] times the plant's")
    spring_p_rel: float = param(0.2, lo=0.0, hi=0.9, doc="p_m drawn in [1-x, 1+x] times the plant's")
    moment_arm_rel: float = param(0.1, lo=0.0, hi=0.9, doc="r scaled by [1-x, 1+x] (a and b scaled together)")
    # The wearer model (the controllers' load side, around their nominal model): both are
    # assumptions (docs/plant_model.md), the ratio not separable from the polynomial by identification.
    load_ratio_rel: float = param(0.2, lo=0.0, hi=0.9, doc="the model's load.transmission_ratio x [1-x, 1+x]")
    load_bound_rel: float = param(0.2, lo=0.0, hi=0.9, doc="the model's load.deflection_limit_m x [1-x, 1+x]")
    # The plant's drive and limits against the identified values the controllers assume (Sec. 3.2):
    drive_omega_rel: float = param(0.1, lo=0.0, hi=0.9, doc="the plant's omega_n of Eq. 3.4 x [1-x, 1+x]")
    drive_zeta_rel: float = param(0.1, lo=0.0, hi=0.9, doc="the plant's zeta of Eq. 3.4 x [1-x, 1+x]")
    acceleration_limit_min_scale: float = param(
        21429.0 / 24678.0, lo=0.1, hi=1.0,
        doc="the plant's acceleration limit x U[this, 1]: Sec. 3.3 expects 21429 rad/s^2 from the torque limit "
            "against the 24678 measured")


@dataclass(frozen=True)
class SensitivitySpec:
    """The thesis's numbers against the unknowns (experiments/sensitivity.py). Each list
    holds the levels of one factor; the grid is their full product, the tornado moves one factor at
    a time from our defaults."""

    enabled: bool = param(False, doc="run the sensitivity study (offline only)")
    pulse_scenario: str = param("pulses", doc="base scenario of the pulse numbers (its thesis entries)")
    step_scenario: str = param("step_disturbance", doc="base scenario of the step numbers")
    edge_s: tuple[float, ...] = param((0.01, 0.02, 0.05), lo=0.001, hi=0.05, doc="pulse rise = fall time [s]")
    baseline_nm: tuple[float, ...] = param((0.0, 3.0), lo=0.0, hi=5.0, doc="constant added to the reference [Nm]")
    moment_arm_m: tuple[float, ...] = param((0.06, 0.0962, 0.15), lo=0.02, hi=0.3,
                                            doc="r at the neutral ankle (a and b of Eq. 5.5 scaled together) [m]")
    transmission_ratio: tuple[float, ...] = param((0.1, 0.19, 0.3), lo=0.0, hi=1.0,
                                                  doc="load.transmission_ratio levels")
    acceleration_limit_mode: tuple[str, ...] = param(("motion", "command_derivative"),
                                                     choices=("motion", "command_derivative"),
                                                     doc="motor.acceleration_limit_mode levels")
    linearization_point: tuple[str, ...] = param(("desired", "measured", "larger"),
                                                 choices=("desired", "measured", "larger"),
                                                 doc="FL's linearization_point levels ('desired' = Eq. 5.6)")
    match_tolerance_rel: float = param(0.1, lo=0.0, lo_open=True, doc="'matches' = within this share of the thesis")
    # Model error: the plant and the controllers' model no longer equal (tornado: one factor at a time;
    # the full grid keeps the models equal to the plant)
    model_load_ratio_scale: tuple[float, ...] = param((0.8, 1.0, 1.2), lo=0.1, hi=3.0,
                                                      doc="the controllers' wearer model: load transmission ratio "
                                                          "x this against the plant's")
    drive_omega_scale: tuple[float, ...] = param((0.9, 1.0, 1.1), lo=0.1, hi=3.0,
                                                 doc="the plant's omega_n of Eq. 3.4 x this against the identified "
                                                     "value")
    drive_zeta_scale: tuple[float, ...] = param((0.9, 1.0, 1.1), lo=0.1, hi=3.0,
                                                doc="the plant's zeta of Eq. 3.4 x this")
    acceleration_limit_scale: tuple[float, ...] = param((21429.0 / 24678.0, 1.0), lo=0.1, hi=1.0,
                                                        doc="the plant's acceleration limit x this (Sec. 3.3: 21429 "
                                                            "expected, 24678 measured)")
    model_error_sets: int = param(3, lo=0, hi=100, doc="the closest sets of the grid rerun under model error")
    model_error_draws: int = param(8, lo=0, hi=10000,
                                   doc="seeded draws of model error per set (the robustness sweep's wearer-model, "
                                       "drive and acceleration-limit ranges of 'sweep')")
    model_error_seed: int = param(20240, lo=0, doc="seed of those draws")

    def shortened(self) -> SensitivitySpec:
        """``--short``: a smoke run of two sets (the first two edges, the first level of the rest)."""
        first = {f: tuple(getattr(self, f))[:1] for f in ("baseline_nm", "moment_arm_m", "transmission_ratio",
                                                           "acceleration_limit_mode", "linearization_point")}
        model = {f: (1.0, max(getattr(self, f), key=lambda v: abs(v - 1.0)))
                 for f in ("model_load_ratio_scale", "acceleration_limit_scale")}
        return dataclasses.replace(self, edge_s=tuple(self.edge_s)[:2], drive_omega_scale=(1.0,),
                                   drive_zeta_scale=(1.0,), model_error_sets=min(self.model_error_sets, 1),
                                   model_error_draws=min(self.model_error_draws, 2), **first, **model)


@dataclass(frozen=True)
class TuningGroup:
    """One tuned controller of ``tuning``: a controller of the (training) scenario and its grid."""

    label: str = param("", doc="label of a controller of the training scenario")
    score_label: str = param("", doc="its label in the score scenario ('' = the same)")
    grid: dict[str, Any] = field(default_factory=dict)  # dotted parameter name -> list of values
    samples: int = param(-1, lo=-1, hi=100000,
                         doc="candidates drawn from this grid (-1 = tuning.samples, 0 = the whole grid)")

    def validate(self) -> None:
        if not self.label:
            raise ParameterError("parameter 'tuning.groups[].label' = '' must name a controller")
        if not isinstance(self.grid, Mapping) or not self.grid:
            raise ParameterError(f"parameter 'tuning.groups[{self.label}].grid' = {self.grid!r} must map parameter "
                                 "names to lists of values")
        for name, values in self.grid.items():
            if not isinstance(values, (list, tuple)) or not values:
                raise ParameterError(f"parameter 'tuning.groups[{self.label}].grid.{name}' = {values!r} must be a "
                                     "non-empty list")


@dataclass(frozen=True)
class TuningSpec:
    """Out-of-sample tuning (experiments/tuning.py): the scenario itself is the training scenario;
    every group's candidates are chosen on it and scored on ``score_scenario``."""

    enabled: bool = param(False, doc="run the tuning search (offline only)")
    score_scenario: str = param("pulse_limit", doc="the scenario the choices are scored on (the default one)")
    score_duration_s: float = param(0.0, lo=0.0, doc="its duration [s] (0 = the score scenario's own)")
    samples: int = param(0, lo=0, hi=100000, doc="candidates drawn from each grid (0 = the whole grid)")
    seed: int = param(0, lo=0, hi=2**53 - 1, doc="seed of the draws (group i draws with seed + i)")
    sensing: tuple[str, ...] = param(("ideal", "realistic"), choices=SENSING,
                                     doc="sensing variants of the training scenario the objective averages over")
    groups: tuple[TuningGroup, ...] = param(())


@dataclass(frozen=True)
class PopulationSpec:
    """Virtual subjects of ``entrainment_population``, each drawn from (seed, subject index)
    only: the same subject whatever the number of subjects, workers or the scheduler (where the
    runs are computed is the command line's ``--scheduler`` / ``--workers``, docs/scale_out.md)."""

    subjects: int = param(0, lo=0, hi=1000000, doc="number of virtual subjects (0 = no population)")
    short_subjects: int = param(4, lo=1, hi=1000000, doc="subjects with --short")
    seed: int = param(0, lo=0, hi=2**53 - 1, doc="seed of the subject draws")
    preferred_period_mean_s: float = param(1.0, lo=0.4, hi=3.0, doc="mean preferred stride period T0 [s]")
    preferred_period_sd_s: float = param(0.05, lo=0.0, hi=0.5, doc="its standard deviation (normal, clipped "
                                                                    "to +-3 sd) [s]")
    coupling_cv: float = param(0.3, lo=0.0, hi=2.0, doc="coupling drawn lognormal around the plant's "
                                                         "wearer.coupling_per_nm_s with this CV [-]")
    noise_cv_min: float = param(0.005, lo=0.0, hi=0.2, doc="stride-noise CV drawn uniformly in [min, max]")
    noise_cv_max: float = param(0.02, lo=0.0, hi=0.2, doc="stride-noise CV drawn uniformly in [min, max]")

    def validate(self) -> None:
        if self.noise_cv_min > self.noise_cv_max:
            raise ParameterError(f"parameter 'entrainment.population.noise_cv_min' = {self.noise_cv_min} must not "
                                 f"exceed 'entrainment.population.noise_cv_max' = {self.noise_cv_max}")


@dataclass(frozen=True)
class EntrainmentSpec:
    """Entrainment runs: fixed-period pulses at T0 - d for each detuning d, scored per
    stride; see ``experiments/entrainment.py`` and docs/entrainment.md."""

    detunings_ms: tuple[float, ...] = param((), doc="d: pulse period = preferred stride period - d [ms]; "
                                                    "empty = not an entrainment scenario")
    strides: int = param(300, lo=1, hi=100000, doc="run length in preferred strides")
    short_strides: int = param(30, lo=1, hi=100000, doc="run length with --short")
    initial_phases: tuple[float, ...] = param((0.0,), doc="gait phases at t = 0 (gait.phase_offset), one run each")
    window_strides: int = param(20, lo=2, hi=10000, doc="entrained: criteria hold over this many consecutive "
                                                       "pulses (and every later window)")
    period_tolerance: float = param(0.01, lo=0.0, lo_open=True, hi=0.5,
                                    doc="mean stride period within this fraction of the pulse period")
    drift_threshold: float = param(0.05, lo=0.0, lo_open=True, hi=1.0,
                                   doc="pulse-phase drift over a window below this [cycles]")
    push_off_window: tuple[float, ...] = param((0.4, 0.6), doc="gait-phase window of push-off "
                                                               "(the expected locked pulse onset) [0, 1)")
    ros_detuning_ms: float = param(25.0, doc="detuning of the lock-step ROS check run [ms]")
    ros_strides: int = param(3, lo=1, hi=1000, doc="strides of the ROS check run")
    population: PopulationSpec = field(default_factory=PopulationSpec)

    def validate(self) -> None:
        if len(self.push_off_window) != 2 or not 0.0 <= self.push_off_window[0] < self.push_off_window[1] <= 1.0:
            raise ParameterError(f"parameter 'entrainment.push_off_window' = {list(self.push_off_window)} must be "
                                 "[start, end] with 0 <= start < end <= 1")
        for ph in self.initial_phases:
            if not 0.0 <= ph < 1.0:
                raise ParameterError(f"parameter 'entrainment.initial_phases' has {ph!r}: phases lie in [0, 1)")
        if not self.initial_phases:
            raise ParameterError("parameter 'entrainment.initial_phases' = [] needs at least one phase")


@dataclass(frozen=True)
class Scenario:
    name: str = param("", doc="scenario name (the file stem)")
    title: str = param("", doc="one-line title for tables and plots")
    figure: str = param("", doc="thesis figure this reproduces, e.g. 'Fig. 5.7'")
    description: str = param("", doc="what is run and how it is scored")
    duration_s: float = param(92.0, lo=0.0, lo_open=True, hi=3600.0, doc="simulated duration [s]")
    short_duration_s: float = param(3.0, lo=0.0, lo_open=True, hi=3600.0, doc="duration with --short [s]")
    plant: dict[str, Any] = field(default_factory=dict)  # overrides of jlo_sim/config/plant.yaml
    reference: dict[str, Any] = field(default_factory=dict)  # parameters of the reference
    controllers: tuple[ControllerSpec, ...] = param(())
    switch: SwitchSpec = field(default_factory=SwitchSpec)
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    sweep: SweepSpec = field(default_factory=SweepSpec)
    sensitivity: SensitivitySpec = field(default_factory=SensitivitySpec)
    tuning: TuningSpec = field(default_factory=TuningSpec)
    ros: bool = param(True, doc="also run through the ROS node graph (false: offline core only, e.g. sweeps)")
    compose_reference: bool = param(True, doc="ROS runs: the reference node runs in the first controller's process "
                                              "(`controller <kind> --with-reference`), one lock-step process fewer "
                                              "on the 2 cores; false: its own process")
    plots: tuple[str, ...] = param((), choices=PLOTS)
    thesis: dict[str, Any] = field(default_factory=dict)  # label -> {metric: value reported in Sec. 5.3}
    source: str = param("", doc="file the scenario was loaded from (set by load_scenario)")
    # The floor and the reference's horizon
    floor: bool = param(False, doc="compute the floors (jlo_controller.core.bounds): the RMSE of the best motor "
                                   "trajectory within the limits found (a local optimum), causal and with preview")
    horizon_cycles: int = param(0, lo=0, hi=100000,
                                doc="the reference node publishes /jlo/reference/horizon of this many cycles "
                                    "(0 = off); the offline path gives controllers the same horizon")
    entrainment: EntrainmentSpec = field(default_factory=EntrainmentSpec)
    sensing: tuple[str, ...] = param(("ideal",), choices=SENSING,
                                     doc="sensor sets, one run of every controller each: 'ideal' (exact "
                                         "measurements) and/or 'realistic' (jlo_sim/config/sensors_realistic.yaml: "
                                         "loadcell noise, quantized encoders, velocities as reported; scored "
                                         "against the torque the wearer receives, the loadcell's reading beside it)")
    realistic_plant: dict[str, Any] = field(default_factory=dict)  # plant overrides of the realistic run only
    realistic_controllers: tuple[str, ...] = param((), doc="labels of the controllers the realistic run has "
                                                           "(empty = all of them)")
    realistic_ros: bool = param(True, doc="the realistic run through the ROS node graph too (false: offline "
                                          "only, when ros is on; its ROS path is the ideal runs' with other "
                                          "parameters, checked bit for bit by the tests)")

    def validate(self) -> None:
        for name in ("plant", "reference", "thesis", "realistic_plant"):
            if not isinstance(getattr(self, name), Mapping):
                raise ParameterError(f"parameter '{name}' = {getattr(self, name)!r} must be a mapping")
        if not self.controllers:
            raise ParameterError("parameter 'controllers' = [] must list at least one controller")
        labels = [c.label for c in self.controllers]
        dup = {x for x in labels if labels.count(x) > 1}
        if dup:
            raise ParameterError(f"parameter 'controllers' has duplicate labels: {sorted(dup)}")
        if self.switch.enabled:
            if self.switch.to not in labels:
                raise ParameterError(f"parameter 'switch.to' = {self.switch.to!r} is not one of the controllers "
                                     f"{labels}")
            if self.switch.to == labels[0]:
                raise ParameterError(f"parameter 'switch.to' = {self.switch.to!r} is the controller that starts")
            if not 0.0 < self.switch.at_s < self.duration_s:
                raise ParameterError(f"parameter 'switch.at_s' = {self.switch.at_s} must lie inside the run "
                                     f"(0, {self.duration_s})")
        for label, values in self.thesis.items():
            if label not in labels:
                raise ParameterError(f"parameter 'thesis.{label}' names no controller of this scenario ({labels})")
            if not isinstance(values, Mapping):
                raise ParameterError(f"parameter 'thesis.{label}' = {values!r} must map metric names to numbers")
            for metric, value in values.items():
                if metric not in METRIC_NAMES:
                    raise ParameterError(f"parameter 'thesis.{label}.{metric}' is not a known metric "
                                         f"({', '.join(METRIC_NAMES)})")
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParameterError(f"parameter 'thesis.{label}.{metric}' = {value!r} must be a number")
        unknown = [x for x in self.realistic_controllers if x not in labels]
        if unknown:
            raise ParameterError(f"parameter 'realistic_controllers' names no controller of this scenario: {unknown} "
                                 f"(controllers: {labels})")
        if not self.sensing or len(set(self.sensing)) != len(self.sensing):
            raise ParameterError(f"parameter 'sensing' = {list(self.sensing)} must list 'ideal' and/or 'realistic' "
                                 "once each")
        for g in self.tuning.groups if self.tuning.enabled else ():
            if g.label not in labels:
                raise ParameterError(f"parameter 'tuning.groups[].label' = {g.label!r} is not one of the controllers "
                                     f"{labels}")
        # The plant overrides are validated now, with the plant's own loader, so a typo in a scenario
        # fails on load and not minutes into a run.
        try:
            self.plant_params()
        except ParameterError as exc:
            raise ParameterError(f"in the scenario's 'plant' overrides: {exc}") from None

    def plant_params(self) -> PlantParams:
        """The plant: PlantParams defaults (== jlo_sim/config/plant.yaml) with the scenario's overrides."""
        return load_plant_params(dict(self.plant))

    def controller(self, label: str) -> ControllerSpec:
        for c in self.controllers:
            if c.label == label:
                return c
        raise KeyError(label)

    def shortened(self) -> Scenario:
        """The same scenario over ``short_duration_s`` (tests, ``--short``)."""
        d = self.short_duration_s
        sw = self.switch
        if sw.enabled:
            sw = dataclasses.replace(sw, at_s=sw.short_at_s if 0.0 < sw.short_at_s < d else round(d / 2.0, 3))
        en = self.entrainment
        en = dataclasses.replace(en, strides=min(en.strides, en.short_strides), population=dataclasses.replace(
            en.population, subjects=min(en.population.subjects, en.population.short_subjects)))
        tu = self.tuning
        if tu.enabled:  # a smoke run: two candidates per group, trained on the ideal run, scored as short
            # every group's own count too: a group that searches its whole grid (samples 0, the
            # preview's 200) would otherwise search all of it in the smoke run as well
            tu = dataclasses.replace(tu, samples=1, score_duration_s=d, sensing=tu.sensing[:1],
                                     groups=tuple(dataclasses.replace(g, samples=1) for g in tu.groups))
        return dataclasses.replace(self, duration_s=d, switch=sw, tuning=tu,
                                   sweep=dataclasses.replace(self.sweep, runs=min(self.sweep.runs,
                                                                                  self.sweep.short_runs)),
                                   sensitivity=self.sensitivity.shortened(),
                                   entrainment=en)


def realistic_sensor_overrides() -> dict[str, Any]:
    """The realistic sensor set as plant overrides (``jlo_sim/config/sensors_realistic.yaml``)."""
    from importlib.resources import files

    from jlo_msgs_py.config import read_yaml, strip_ros_params

    return strip_ros_params(read_yaml(Path(str(files("jlo_sim") / "config" / "sensors_realistic.yaml"))), "plant")


def is_realistic(scenario: Scenario) -> bool:
    """True for the realistic-sensing variant that :func:`sensing_variants` made."""
    return scenario.plant_params().sensors.enabled


def sensing_variants(scenario: Scenario) -> list[Scenario]:
    """One scenario per entry of ``sensing``: 'ideal' is the scenario itself; 'realistic' is it on
    the plant with the realistic sensors, named ``<name>_realistic``, its controllers labelled
    ``<label> [realistic]`` (the thesis's numbers stay with the ideal rows), with the scenario's
    ``realistic_plant`` overrides on top (e.g. a wearer the controllers' model does not match), and only the
    controllers ``realistic_controllers`` names (all when it is empty)."""
    from jlo_msgs_py.config import merge

    out = []
    for kind in scenario.sensing:
        if kind == "ideal":
            out.append(dataclasses.replace(scenario, sensing=("ideal",)))
            continue
        keep = scenario.realistic_controllers or tuple(c.label for c in scenario.controllers)
        ctrls = tuple(dataclasses.replace(c, label=c.label + REALISTIC_SUFFIX) for c in scenario.controllers
                      if c.label in keep)
        sw = scenario.switch
        if sw.enabled:
            sw = dataclasses.replace(sw, to=sw.to + REALISTIC_SUFFIX)
        out.append(dataclasses.replace(scenario, name=f"{scenario.name}_realistic", sensing=("realistic",),
                                       plant=merge(merge(dict(scenario.plant), realistic_sensor_overrides()),
                                                   dict(scenario.realistic_plant)),
                                       controllers=ctrls, switch=sw, thesis={}, realistic_controllers=(),
                                       ros=scenario.ros and scenario.realistic_ros,
                                       tuning=dataclasses.replace(scenario.tuning, enabled=False)))
    return out


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file: a path to a YAML file, or the name of a checked-in scenario."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {p} does not exist")
        return p
    candidate = SCENARIO_DIR / f"{name_or_path}.yaml"
    if candidate.is_file():
        return candidate
    raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; available: {', '.join(available_scenarios())}")


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario; ``overrides`` (nested or dotted keys) go on top of the file."""
    path = scenario_path(name_or_path)
    sources: list[Any] = [path, {"source": str(path)}]
    if overrides:
        sources.append(dict(overrides))
    sc = load(Scenario, *sources)
    if not sc.name:
        sc = dataclasses.replace(sc, name=path.stem)
    return sc

"""Parameters of the torque reference (``ReferenceParams``, the ``reference`` node's ROS
parameters) and :func:`reference_params`, which builds them from a spec and overrides (pure, no
rclpy). The shapes themselves: :mod:`jlo_controller.core.references`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from jlo_msgs_py.config import ParameterError, load, param

SHAPES = ("constant", "trapezoid_pulses", "logistic_pulses", "step", "sine", "chirp", "csv")


@dataclass(frozen=True)
class PulseParams:
    """Torque pulses (Fig. 1.1, Sec. 5.2)."""

    peak_nm: float = param(10.0, doc="pulse peak above offset_nm [Nm]; Sec. 5.2: 10 Nm (~10 % of the "
                                     "maximal ankle torque in walking)")
    duration_s: float = param(0.1, lo=0.0, lo_open=True,
                              doc="pulse length from the start of the rise to the end of the fall [s]; "
                                  "Sec. 5.2: 0.1 s")
    period_s: float = param(0.975, lo=0.0, lo_open=True,
                            doc="time between pulse starts (trigger 'time') [s]; Sec. 5.2: 0.975 s")
    rise_time_s: float = param(0.02, lo=0.0,
                               doc="rise time [s]: ramp length (trapezoid) or 10-90 % time (logistic); not "
                                   "given by the thesis (assumption)")
    fall_time_s: float = param(0.02, lo=0.0, doc="fall time [s], as rise_time_s")
    first_pulse_start_s: float = param(0.5, lo=0.0, doc="start of the first pulse (trigger 'time') [s]; with "
                                                        "trigger 'gait_phase', no pulse starts before it")
    count: int = param(0, lo=0, doc="number of pulses (trigger 'time'); 0 = unlimited")
    trigger: str = param("time", choices=("time", "gait_phase"),
                         doc="'time': one pulse every period_s; 'gait_phase': one pulse per stride, starting "
                             "when the plant's gait phase passes trigger_phase")
    trigger_phase: float = param(0.5, lo=0.0, hi=1.0, hi_open=True,
                                 doc="gait phase of the pulse start (0 = heel strike) [0, 1)")
    # The real exoskeleton does not see the treadmill
    phase_source: str = param("estimate", choices=("truth", "estimate"),
                              doc="trigger 'gait_phase': the controller side's estimate from the ankle angle "
                                  "(/jlo/gait/phase_estimate, core/phase_estimator.py; default: what hardware has) "
                                  "or the simulated plant's true phase (/jlo/gait/phase, which no exoskeleton has)")


@dataclass(frozen=True)
class StepParams:
    """A step of the desired torque (Fig. 5.6: 1 Nm)."""

    amplitude_nm: float = param(1.0, doc="step height [Nm] (Fig. 5.6: 1 Nm)")
    time_s: float = param(0.1, lo=0.0, doc="time of the step [s]")


@dataclass(frozen=True)
class SineParams:
    amplitude_nm: float = param(1.0, doc="amplitude [Nm] (around offset_nm)")
    frequency_hz: float = param(1.0, lo=0.0, doc="frequency [Hz]")
    phase_rad: float = param(0.0, doc="phase at start_time_s [rad]")
    start_time_s: float = param(0.0, lo=0.0, doc="before it the value at start_time_s is held [s]")


@dataclass(frozen=True)
class ChirpParams:
    amplitude_nm: float = param(1.0, doc="amplitude [Nm] (around offset_nm)")
    start_frequency_hz: float = param(0.1, lo=0.0, lo_open=True, doc="frequency at the start [Hz]")
    end_frequency_hz: float = param(20.0, lo=0.0, lo_open=True, doc="frequency at the end [Hz]")
    duration_s: float = param(10.0, lo=0.0, lo_open=True, doc="sweep duration [s]; offset_nm afterwards")
    start_time_s: float = param(0.0, lo=0.0, doc="start of the sweep [s]; offset_nm before it")
    sweep: str = param("logarithmic", choices=("linear", "logarithmic"), doc="frequency law of the sweep")


@dataclass(frozen=True)
class CsvParams:
    path: str = param("", doc="CSV file of 'time_s,torque_nm' rows (a header line and '#' comments allowed)")
    interpolation: str = param("linear", choices=("linear", "cubic"),
                               doc="'linear' (piecewise-constant derivative) or 'cubic' (not-a-knot spline, "
                                   "continuous derivative)")
    loop: bool = param(False, doc="repeat the profile; otherwise its last value is held")
    start_time_s: float = param(0.0, lo=0.0, doc="time at which the profile's t = 0 is played [s]")


@dataclass(frozen=True)
class ReferenceParams:
    """The torque reference (ROS parameters of the ``reference`` node)."""

    shape: str = param("trapezoid_pulses", choices=SHAPES, doc="reference shape")
    offset_nm: float = param(0.0, doc="constant torque added to the shape [Nm]")
    pulses: PulseParams = field(default_factory=PulseParams)
    step: StepParams = field(default_factory=StepParams)
    sine: SineParams = field(default_factory=SineParams)
    chirp: ChirpParams = field(default_factory=ChirpParams)
    csv: CsvParams = field(default_factory=CsvParams)

    def validate(self) -> None:
        pu = self.pulses
        if self.shape in ("trapezoid_pulses", "logistic_pulses"):
            if pu.rise_time_s + pu.fall_time_s > pu.duration_s:
                raise ParameterError(
                    f"parameter 'pulses.rise_time_s' + 'pulses.fall_time_s' = {pu.rise_time_s + pu.fall_time_s} "
                    f"must not exceed 'pulses.duration_s' = {pu.duration_s}")
            if pu.trigger == "time" and pu.duration_s > pu.period_s:
                raise ParameterError(f"parameter 'pulses.duration_s' = {pu.duration_s} must not exceed "
                                     f"'pulses.period_s' = {pu.period_s}")
        if self.shape == "logistic_pulses" and (pu.rise_time_s <= 0.0 or pu.fall_time_s <= 0.0):
            raise ParameterError(f"parameter 'pulses.rise_time_s' = {pu.rise_time_s} and 'pulses.fall_time_s' = "
                                 f"{pu.fall_time_s} must be > 0 for logistic pulses")
        if self.shape == "csv" and not self.csv.path:
            raise ParameterError("parameter 'csv.path' = '' must name a CSV file when shape is 'csv'")

    @property
    def needs_gait_phase(self) -> bool:
        """True when the reference at cycle k depends on the plant's gait phase at cycle k."""
        return self.shape in ("trapezoid_pulses", "logistic_pulses") and self.pulses.trigger == "gait_phase"

    @property
    def needs_phase_estimate(self) -> bool:
        """True when that gait phase is the estimate (``pulses.phase_source: estimate``)."""
        return self.needs_gait_phase and self.pulses.phase_source == "estimate"


_GROUP_OF_SHAPE = {"trapezoid_pulses": "pulses", "logistic_pulses": "pulses", "step": "step", "sine": "sine",
                   "chirp": "chirp", "csv": "csv"}


def reference_params(spec: ReferenceParams | Mapping[str, Any] | str | Path | None = None, /,
                     **overrides: Any) -> ReferenceParams:
    """Build validated :class:`ReferenceParams`.

    ``spec`` is a ``ReferenceParams``, a mapping or YAML file (plain or ROS params file of the node
    ``reference``), or a shape name. ``overrides`` are top-level fields (``offset_nm``), dotted
    names (``pulses.peak_nm``) or fields of the chosen shape's group (``peak_nm`` for pulses,
    ``frequency_hz`` for a sine, ...).
    """
    from jlo_msgs_py.config import nest_dotted, read_yaml, strip_ros_params, to_dict

    if spec is None:
        base: dict[str, Any] = {}
    elif isinstance(spec, ReferenceParams):
        base = to_dict(spec)
    elif isinstance(spec, str) and (spec in SHAPES or not (spec.endswith((".yaml", ".yml")) or Path(spec).exists())):
        base = {"shape": spec}  # a shape name (an unknown one is refused below, naming 'shape')
    else:
        data = read_yaml(spec) if isinstance(spec, (str, Path)) else spec
        base = strip_ros_params(data, "reference")
        base.pop("node", None)  # the node's shell parameters (node.*), not the reference's
    top = {f.name for f in fields(ReferenceParams)}
    shape = overrides.get("shape", base.get("shape", ReferenceParams().shape))
    group = _GROUP_OF_SHAPE.get(shape)
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in top or "." in key or group is None:
            flat[key] = value
        else:
            flat[f"{group}.{key}"] = value
    return load(ReferenceParams, base, nest_dotted(flat))


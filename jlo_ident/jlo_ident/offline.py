"""Run an identification experiment on the offline plant core (no ROS).

The offline path of ``excite``: the same excitation generators, the plant core stepped by
``jlo_sim.core.closed_loop.run_open_loop`` (the function the lock-step ROS plant calls per cycle),
so the result equals a lock-step recording of the same experiment. Used by ``excite --offline``,
the tests and the benchmark.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError
from jlo_sim.core.closed_loop import ClosedLoopResult, run_open_loop
from jlo_sim.core.plant import Plant

from .bagwrite import experiment_marker, write_run_bag
from .core.excitation import Excitation
from .errors import ExperimentError
from .params_io import plant_params_from
from .rundata import RunData, run_from_offline

Source = str | Path | Mapping[str, Any] | None


def plant_for(excitation: Excitation, *sources: Source) -> PlantParams:
    """Plant parameters from ``sources`` with the experiment's set-up (configuration, locked ankle,
    control rate) on top."""
    try:
        params = plant_params_from(*sources, {**excitation.plant_setup, "control_rate_hz": excitation.control_rate_hz})
    except ParameterError as exc:
        raise ExperimentError(f"plant parameters: {exc}") from None
    if excitation.experiment == "load" and params.gait.mode == "locked":
        raise ExperimentError("the load experiment needs gait playback: the plant file has gait.mode locked")
    return params


def simulate(excitation: Excitation, *sources: Source) -> tuple[PlantParams, ClosedLoopResult]:
    params = plant_for(excitation, *sources)
    return params, run_open_loop(Plant(params), excitation.commands_rad_s)


def simulate_run(excitation: Excitation, *sources: Source) -> RunData:
    """The run as :class:`RunData` (what ``load_run`` returns for its bag)."""
    params, res = simulate(excitation, *sources)
    period = params.control_period_ns
    return run_from_offline("offline", res.outputs, res.commands, period,
                            marker=experiment_marker(excitation, 0, period))


def write_bag(path: str | Path, excitation: Excitation, *sources: Source) -> Path:
    """Simulate and write the bag a lock-step recording of the run would hold."""
    out = Path(path)
    if out.exists():
        raise ExperimentError(f"{out} exists already; bags are never overwritten")
    params, res = simulate(excitation, *sources)
    period = params.control_period_ns
    return write_run_bag(out, res.outputs, res.commands, period, marker=experiment_marker(excitation, 0, period))

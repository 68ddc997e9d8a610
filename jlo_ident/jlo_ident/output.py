"""Files ``identify`` writes: parameter files the plant and controllers load, and a summary.

* ``identified.yaml``: a ROS 2 params file with only the identified keys, for node ``plant``
  (``jlo_model.params`` names; ``ros2 run jlo_sim plant --ros-args --params-file plant.yaml
  --params-file identified.yaml`` puts them on top of a full file) and, when a spring or load model
  was identified, for node ``feedback_linearizing`` (its ``model`` group, jlo_controller).
* ``plant_identified.yaml``: the full plant file: the base parameters (defaults or
  ``--base-params``) with the identified keys on top, validated by ``load_plant_params``.
* ``identification.yaml``: every fit's parameters, per-fold errors, success and message, and the
  closed-loop NRMSEs.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from jlo_model.params import PlantParams
from jlo_msgs_py.config import dump_ros_params

from .identify import CONTROLLER_NODE, ExperimentResult, controller_model_parameters

IDENTIFIED_FILE = "identified.yaml"
FULL_FILE = "plant_identified.yaml"
SUMMARY_FILE = "identification.yaml"


def _header(results: list[ExperimentResult]) -> str:
    lines = ["# Identified by `ros2 run jlo_ident identify` (docs/identification.md).", "# Sources:"]
    for er in results:
        state = "ok" if er.ok else f"FAILED: {er.error}"
        lines.append(f"#   {er.experiment}: {er.source} ({state})")
    return "\n".join(lines) + "\n"


def write_parameter_files(out_dir: Path, results: list[ExperimentResult], identified: dict[str, dict[str, Any]],
                          full: PlantParams, base: PlantParams) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    # deep copies: the two sections share lists, which YAML would write as anchors (&id001)
    # keyed /**/<node>: the file applies to the plant and the controller in any namespace
    doc: dict[str, Any] = {"/**/plant": {"ros__parameters": copy.deepcopy(identified)}}
    model = copy.deepcopy(controller_model_parameters(identified, base))
    if model:
        doc[f"/**/{CONTROLLER_NODE}"] = {"ros__parameters": {"model": model}}
    p1 = out_dir / IDENTIFIED_FILE
    p1.write_text(_header(results) + yaml.safe_dump(doc, sort_keys=False))
    p2 = out_dir / FULL_FILE
    p2.write_text(_header(results) + "# Full plant file: base parameters with the identified keys on top.\n"
                  + dump_ros_params(full, "plant"))
    return [p1, p2]


def write_summary(out_dir: Path, results: list[ExperimentResult]) -> Path:
    doc = []
    for er in results:
        entry: dict[str, Any] = {"experiment": er.experiment, "source": er.source, "ok": er.ok}
        if er.error:
            entry["error"] = er.error
        if er.notes:
            entry["notes"] = list(er.notes)
        entry["fits"] = [r.summary() for r in er.results]
        if er.validation is not None:
            entry["closed_loop"] = er.validation.summary()
        doc.append(entry)
    p = out_dir / SUMMARY_FILE
    p.write_text(yaml.safe_dump({"identification": doc}, sort_keys=False))
    return p

"""Plant parameter files as the identification reads them.

The plant node's params file (``jlo_sim/config/plant.yaml``) holds the plant's parameters and, at
its end, the node's own groups ``node`` and ``drive`` (``jlo_sim.node.NODE_GROUPS``), which
``PlantParams`` does not know. The plant node splits them off with
``jlo_sim.node_config.load_config``; this module drops those two groups itself (a test checks the
names against ``jlo_sim.node``) and loads the rest with ``load_plant_params``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import merge, read_yaml, strip_ros_params

PLANT_NODE_SHELL_GROUPS = ("node", "drive")  # == jlo_sim.node.NODE_GROUPS
Source = str | Path | Mapping[str, Any] | None


def plant_params_from(*sources: Source) -> PlantParams:
    """Defaults, then each source (plant params file, plain YAML or mapping); raises ParameterError."""
    merged: dict[str, Any] = {}
    for src in sources:
        if src is None:
            continue
        data = read_yaml(src) if isinstance(src, (str, Path)) else src
        merged = merge(merged, strip_ros_params(data, "plant"))
    for group in PLANT_NODE_SHELL_GROUPS:
        merged.pop(group, None)
    return load_plant_params(merged, node_name=None)

"""The controllers, the reference, the phase estimator, the manager and the excitation run on a
hardware install, where the simulator (``jlo_sim``) is absent: their model equations and defaults
come from ``jlo_model``. Checked in a fresh interpreter in which ``import jlo_sim`` fails."""

from __future__ import annotations

import subprocess
import sys

from jlo_controller.controller_params import uses_nominal_model
from jlo_controller.core import FeedbackLinearizingParams, PDStarParams

NO_SIM = """
import sys
from pathlib import Path
# A hardware install: the simulator's folder is not on the path (the editable install put it there).
sys.path[:] = [p for p in sys.path if not (Path(p) / "jlo_sim" / "__init__.py").is_file()]
import importlib.util
assert importlib.util.find_spec("jlo_sim") is None
"""

MODULES = ("jlo_controller.controller_main", "jlo_controller.reference_node", "jlo_controller.phase_estimator_node",
           "jlo_controller.manager_node", "jlo_controller.switch_cli", "jlo_ident.excite_main")


def test_the_nodes_above_the_plant_import_without_the_simulator(tmp_path) -> None:
    code = NO_SIM + "".join(
        f"import {m}\n" for m in MODULES) + (
        "from jlo_controller.core import create\n"
        "import numpy as np\n"
        "for name in ('pd_star', 'feedback_linearizing', 'fl_ilc', 'pd_star_ilc', 'preview'):\n"
        "    c = create(name)\n"
        "    c.reset(np.zeros(6))\n"
        "    u = c.update(0.0, 0.001, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), np.array([2.0, 0.0]))\n"
        "    assert np.isfinite(u), (name, u)\n"
        "print('sim modules:', sorted(m for m in sys.modules if m.split('.')[0] == 'jlo_sim'))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "sim modules: []" in res.stdout


def test_nominal_model_is_told_apart_from_an_identified_one() -> None:
    assert uses_nominal_model(FeedbackLinearizingParams())
    from jlo_msgs_py.config import load
    assert not uses_nominal_model(load(FeedbackLinearizingParams, {"model": {"spring": {"power_law_k": 5.1e4}}}))
    assert not uses_nominal_model(PDStarParams())  # PD* has no model of the device

"""``ros2 run jlo_controller experiment pulse_limit --short``: results.json carries every
controller's RMSE and its ratio to the floors, the floors themselves, the sweep and the pulse plot.
(The ROS path of the preview controller is checked bit for bit in tests/test_preview.py.)"""

from __future__ import annotations

import json
import math
import subprocess

import yaml
from jlo_controller.experiments.scenario import load_scenario, scenario_path
from rosutil import REPO, VENV_BIN, ros_env

KEEP = ("FL+FF", "Preview")


def test_pulse_limit_short_offline(tmp_path) -> None:
    sc = load_scenario("pulse_limit")
    assert sc.floor and sc.horizon_cycles > 0 and sc.sweep.runs > 0
    assert {"pd_star", "feedback_linearizing", "pd_star_ilc", "fl_ilc", "preview"} <= {c.kind for c in sc.controllers}
    doc = yaml.safe_load(scenario_path("pulse_limit").read_text())
    doc["controllers"] = [c for c in doc["controllers"] if c["label"] in KEEP]
    doc["thesis"] = {k: v for k, v in doc["thesis"].items() if k in KEEP}
    path = tmp_path / "pulse_limit.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    # --workers 0: the sweep in-process; the default, an embedded Dask cluster (two worker processes
    # for two tasks: most of this test's time), is tests/test_batch.py's.
    cmd = [str(VENV_BIN / "ros2"), "run", "jlo_controller", "experiment", str(path), "--short", "--offline-only",
           "--set", "short_duration_s=1.5", "--set", "sweep.short_runs=1", "--workers", "0",
           "-o", str(tmp_path / "out")]
    proc = subprocess.run(cmd, env=ros_env(), cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads((tmp_path / "out" / "results.json").read_text())["scenarios"][0]
    causal, preview = data["floor_causal_nm"], data["floor_preview_nm"]
    assert 0.0 < preview < causal
    rows = {c["label"]: c for c in data["controllers"]}
    assert set(rows) == set(KEEP)
    for c in rows.values():
        assert c["ratio_to_floor"] == c["rmse_nm"] / preview
        assert c["ratio_to_floor"] >= 1.0  # nothing beats the floor
        assert math.isfinite(c["rmse_between_pulses_nm"])
    assert rows["Preview"]["rmse_nm"] < rows["FL+FF"]["rmse_nm"]
    assert {s["label"] for s in data["sweep"]} == set(KEEP)
    assert any(p.endswith("pulse_limit_pulse_floor.png") for p in data["plots"])
    assert "floor (preview)" in (tmp_path / "out" / "results.md").read_text()

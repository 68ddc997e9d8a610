"""What a controller process imports before its first cycle: its core, built, without scipy's large
subpackages (scipy.signal alone pulls in scipy.stats, scipy.optimize and scipy.interpolate, about a
second of CPU at every start of a plant or controller process, and the suite starts dozens). The
plant discretises with scipy.linalg and builds its gait spline with scipy.interpolate when it is
constructed, not when it is imported."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy.signal", "scipy.interpolate", "scipy.stats", "scipy.optimize")


def test_controller_cores_are_built_and_the_plant_imported_without_heavy_scipy() -> None:
    code = ("import sys\n"
            "import jlo_sim.core.plant, jlo_sim.core.closed_loop\n"
            "from jlo_controller.core import create\n"
            "for kind in ('pd_star', 'feedback_linearizing', 'pd_star_ilc', 'fl_ilc', 'preview'):\n"
            "    create(kind)\n"
            f"print(sorted(m for m in sys.modules if m.startswith({HEAVY!r})))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]", proc.stdout

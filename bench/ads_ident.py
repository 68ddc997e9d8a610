"""bench_ads.py's identification over the bridge: ``plc_emulator`` with the motor disconnected,
``ads_bridge``, ``ros2 run jlo_ident excite --experiment motor --record``, then ``ros2 run jlo_ident
identify`` on the PLC's clock and on the bridge's samples (bench_ads.py's docstring, 3)."""

from __future__ import annotations

import argparse
import re
import subprocess
from pathlib import Path

from ads_procs import REPO, VENV_BIN, chrt, free_port, start, stop, wait_emulator

DISCONNECTED = "plant:\n  ros__parameters:\n    configuration: disconnected\n    gait: {mode: locked}\n" \
               "    load: {model: none}\n"


def identification(tmp: Path, opts: argparse.Namespace) -> dict:
    """excite --record + identify over the bridge (module docstring, 3)."""
    import yaml
    from jlo_model.params import PlantParams

    plant = tmp / "disconnected.yaml"
    plant.write_text(DISCONNECTED)
    port = free_port()
    elog = tmp / "emulator_ident.log"
    procs = [start([*chrt(opts.emulator_priority), "ros2", "run", "jlo_hw", "plc_emulator", "--port", str(port),
                    "--plant-params", str(plant)], elog)]
    bag, out = tmp / "motor_bag", tmp / "identified"
    try:
        wait_emulator(elog)
        procs.append(start(["ros2", "run", "jlo_hw", "ads_bridge", "--ros-args", "-p", f"ads.tcp_port:={port}",
                            "-p", f"node.realtime_max_command_age_cycles:={opts.ident_command_age}"],
                           tmp / "bridge_ident.log"))
        excite = subprocess.run([*chrt(opts.controller_priority), str(VENV_BIN / "ros2"), "run", "jlo_ident", "excite",
                                 "--experiment", "motor", "--record", str(bag), "--timeout-s", "120"],
                                capture_output=True, text=True, cwd=REPO, timeout=600)
    finally:
        for p in reversed(procs):
            stop(p)
    if excite.returncode != 0:
        raise RuntimeError(f"excite over the bridge failed: {excite.stderr}")
    done = next((ln for ln in excite.stderr.splitlines() if "done:" in ln), "")
    m = PlantParams().motor
    wn0 = m.tf_a0_per_s2 ** 0.5
    out_rows = {"omega_n_true": wn0, "zeta_true": m.tf_a1_per_s / (2.0 * wn0), "excite": done}
    for clock in ("device", "bridge"):
        where = out / clock
        ident = subprocess.run([str(VENV_BIN / "ros2"), "run", "jlo_ident", "identify", str(bag), "--experiment",
                                "motor", "-o", str(where), "--base-params", str(plant), "--clock", clock, "-q"],
                               capture_output=True, text=True, cwd=REPO, timeout=600)
        if ident.returncode != 0:
            raise RuntimeError(f"identify --clock {clock} failed: {ident.stderr}")
        summary = yaml.safe_load((where / "identification.yaml").read_text())["identification"]
        fit = _find(summary, "motor.second_order")
        found = re.search(r"transport delay of ([\d/]+) sample", fit.get("message", ""))
        notes = [n for e in summary for n in e.get("notes", []) if "device's clock" in n]
        out_rows[clock] = {"omega_n": float(fit["params"]["natural_frequency_rad_s"]),
                           "zeta": float(fit["params"]["damping_ratio"]),
                           "delay": found.group(1) if found else "0", "note": notes[0] if notes else ""}
    return out_rows


def _find(doc, name: str) -> dict:
    """The fit called ``name`` anywhere in identification.yaml."""
    if isinstance(doc, dict):
        if doc.get("name") == name:
            return doc
        items = list(doc.values())
    elif isinstance(doc, list):
        items = doc
    else:
        return {}
    for v in items:
        hit = _find(v, name)
        if hit:
            return hit
    return {}



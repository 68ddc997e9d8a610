"""The main job (the README's first command) side by side: its offline half in two worker
processes before and after the ROS runs (the default) and in the runner's process (``--serial``),
alternating in one run.

    .venv/bin/python bench/bench_main_job.py [--rounds 1] [--seconds 92] [--scenario headline]

Each round runs ``ros2 run jlo_controller experiment <scenario>`` once per mode (the order
alternates between rounds), each into its own folder, and reads its wall time, the phases the
runner reports (each ROS run's loop and real-time factor, its start-up and shut-down), the CPU
time of the job and its children (``getrusage``), and the load average before and after. It
then prints the medians per mode and the ratios default / serial. ``--seconds`` below 92
shortens every run with ``--set duration_s=...`` (a quicker look; the main job is 92 s). Both
modes must give the same scores (checked). The machine may be shared: quote the load with
every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RUN_LINE = re.compile(r"\[ros\] (\S+) / (.+?): (\d+) cycles in ([\d.]+) s \(([\d.]+)x real time; start-up and "
                      r"shut-down ([\d.]+) s")


def children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_once(mode: str, scenario: str, seconds: float, out: Path) -> dict:
    cmd = [str(REPO / ".venv" / "bin" / "ros2"), "run", "jlo_controller", "experiment", scenario, "-o", str(out)]
    if seconds < 92.0:
        cmd += ["--set", f"duration_s={seconds:g}"]
    if mode == "serial":
        cmd.append("--serial")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    load0 = os.getloadavg()[0]
    cpu0 = children_cpu_s()
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        sys.exit(f"bench_main_job: {mode} run failed (exit {proc.returncode}):\n{proc.stdout[-3000:]}")
    runs = [m.groups() for m in RUN_LINE.finditer(proc.stdout)]
    data = json.loads((out / "results.json").read_text())
    return {"mode": mode, "wall_s": wall, "cpu_s": children_cpu_s() - cpu0, "load": (load0, os.getloadavg()[0]),
            "loops_s": sum(float(r[3]) for r in runs), "setup_s": sum(float(r[5]) for r in runs),
            "rtf": [float(r[4]) for r in runs],
            "scores": [[c for c in s["controllers"]] for s in data["scenarios"]],
            "wall": [s["wall_s"] for s in data["scenarios"]]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=92.0, help="simulated seconds per run (92 = the main job)")
    ap.add_argument("--scenario", default="headline")
    args = ap.parse_args()
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="bench_main_job_") as tmp:
        for r in range(args.rounds):
            for mode in (("default", "serial") if r % 2 == 0 else ("serial", "default")):
                row = run_once(mode, args.scenario, args.seconds, Path(tmp) / f"{mode}{r}")
                rows.append(row)
                print(f"round {r} {mode:7s}: wall {row['wall_s']:6.1f} s, CPU {row['cpu_s']:6.1f} s, ROS loops "
                      f"{row['loops_s']:6.1f} s (x real time {', '.join(f'{x:.2f}' for x in row['rtf'])}), "
                      f"ROS start-up/shut-down {row['setup_s']:5.1f} s, load {row['load'][0]:.2f} -> "
                      f"{row['load'][1]:.2f}", flush=True)
    ref = rows[0]["scores"]
    same = all(row["scores"] == ref for row in rows)
    print(f"scores equal in every run: {same}")
    med = {m: {k: statistics.median(row[k] for row in rows if row["mode"] == m) for k in ("wall_s", "cpu_s",
                                                                                          "loops_s", "setup_s")}
           for m in ("default", "serial")}
    for k in ("wall_s", "cpu_s", "loops_s", "setup_s"):
        print(f"{k:8s}: default {med['default'][k]:7.1f}, serial {med['serial'][k]:7.1f}, "
              f"default / serial {med['default'][k] / med['serial'][k]:.3f}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

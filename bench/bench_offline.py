"""Offline plant-core throughput, measured side by side in one run.

    .venv/bin/python bench/bench_offline.py [--duration 92] [--repeats 5] [--batch 8]

Simulates the Sec. 5.2 experiment offline: a 92 s gait (default Winter profile, 1 s strides),
4 kHz physics, 1 kHz control, 10 Nm / 0.1 s torque pulses every 0.975 s, and a feedback law in
the loop. Prints simulated seconds per wall-clock second (the real-time factor, RTF) of

* the compiled closed loop (``run_closed_loop``: kernel and law in one numba loop) with a PD*-like
  law defined here, and with jlo_controller's PD* and feedback-linearizing laws when installed;
* the same kernel stepped from a plain Python loop (``Plant.step`` per cycle, the same compiled
  law called from Python per cycle, as a ROS node does): the baseline;
* the kernel alone (``run_open_loop``);
* N parameter sets at once (``run_closed_loop_batch``), on one thread and on all threads,

with the ratios to the Python baseline. Best of ``--repeats`` timings; compilation is excluded
(a warm-up run first); the cases are timed in interleaved rounds. Timing numbers depend on the
machine's load: compare the rows of one run.
No ROS here (no DDS traffic), so no domain isolation is needed.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_closed_loop, run_closed_loop_batch, run_open_loop
from jlo_sim.core.plant import Plant
from numba import njit

PULSE_PEAK_NM = 10.0  # Sec. 5.2
PULSE_DURATION_S = 0.1
PULSE_PERIOD_S = 0.975
PULSE_EDGE_S = 0.01  # rise/fall of the trapezoid (not given by the thesis)


@njit(cache=True)
def pd_star_like_law(t_s, dt_s, measurement, reference, params, state):  # noqa: ANN001, ANN201
    """Eq. 5.12 with damping sign: k_p (tau_des - tau_s) - k_d dtheta_m, clipped to the drive limit."""
    u = params[0] * (reference[0] - measurement[5]) - params[1] * measurement[2]
    limit = params[2]
    if u > limit:
        u = limit
    elif u < -limit:
        u = -limit
    state[0] = u
    return u


PD_PARAMS = np.array([100.0, 0.8, 628.0])  # k_p, k_d of Sec. 5.2 ([11]); 628 rad/s limit


def pulse_references(n: int, period_ns: int) -> np.ndarray:
    """Trapezoid torque pulses [tau_des, dtau_des/dt] at t = k * period (Sec. 5.2)."""
    t = np.arange(n) * period_ns * 1e-9
    s = np.mod(t, PULSE_PERIOD_S)
    flat = PULSE_DURATION_S - 2 * PULSE_EDGE_S
    rate = PULSE_PEAK_NM / PULSE_EDGE_S
    tau = np.clip(np.minimum(s, PULSE_DURATION_S - s) * rate, 0.0, PULSE_PEAK_NM)
    dtau = np.where(s < PULSE_EDGE_S, rate, 0.0) - np.where((s > PULSE_EDGE_S + flat) & (s < PULSE_DURATION_S),
                                                              rate, 0.0)
    return np.column_stack([tau, dtau])


def best_of(repeats: int, run: Callable[[], Any]) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def python_loop(plant: Plant, law: Any, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray) -> None:
    dt = plant.params.control_period_ns * 1e-9
    y = plant.y
    for i in range(refs.shape[0]):
        u = law(plant.stamp_ns * 1e-9, dt, y[:K.N_MEAS], refs[i], cparams, cstate)
        y = plant.step(u).y


def controller_laws() -> list[tuple[str, Any, np.ndarray, int]]:
    """jlo_controller's compiled laws (PD*, FL) when that package is installed."""
    try:
        from jlo_controller.core import create  # type: ignore[import-not-found]
    except ImportError:
        return []
    laws = []
    for name, label in (("pd_star", "jlo_controller PD* (Eq. 5.12)"),
                        ("feedback_linearizing", "jlo_controller FL + feedforward (Eqs. 5.3-5.11)")):
        try:
            ctrl = create(name)
            laws.append((label, type(ctrl).law, np.ascontiguousarray(ctrl.pack(ctrl.params), dtype=np.float64),
                         int(type(ctrl).n_state)))
        except Exception as exc:  # noqa: BLE001 - report and go on: the core figures stand alone
            print(f"(skipping jlo_controller '{name}': {type(exc).__name__}: {exc})")
    return laws


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=92.0, help="simulated seconds per run (Sec. 5.3: 92 s)")
    ap.add_argument("--python-duration", type=float, default=10.0,
                    help="simulated seconds of the (slow) Python-loop baseline")
    ap.add_argument("--repeats", type=int, default=5, help="rounds of timings (the best of each figure is reported)")
    ap.add_argument("--batch", type=int, default=8, help="parameter sets of the batch figure")
    args = ap.parse_args(argv)

    params = load_plant_params()
    period_ns = params.control_period_ns
    n = int(round(args.duration * 1e9 / period_ns))
    n_py = int(round(args.python_duration * 1e9 / period_ns))
    refs = pulse_references(n, period_ns)
    sim_s = n * period_ns * 1e-9
    sim_py = n_py * period_ns * 1e-9
    print(f"plant: {params.physics_rate_hz:.0f} Hz physics, {params.control_rate_hz:.0f} Hz control, "
          f"{params.gait.mode} gait {params.gait.stride_period_s} s; {sim_s:.0f} s simulated per run; "
          f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads")

    # Every case is a (label, simulated seconds, run) triple; the timings are taken in rounds over all
    # cases (best of --repeats per case), so a change of the machine's load hits every case alike.
    cases: list[tuple[str, float, Callable[[], Any]]] = []

    # -- baseline: Plant.step from Python, the compiled law called from Python per cycle
    py_plant = Plant(params)
    python_loop(py_plant, pd_star_like_law, PD_PARAMS, np.zeros(1), refs[:100])  # warm-up

    def run_python() -> None:
        py_plant.reset()
        python_loop(py_plant, pd_star_like_law, PD_PARAMS, np.zeros(1), refs[:n_py])

    cases.append(("Python loop: Plant.step + PD*-like law per cycle (baseline)", sim_py, run_python))

    # -- the compiled closed loop
    def closed(law: Any, cparams: np.ndarray, n_state: int) -> Callable[[], Any]:
        pl = Plant(params)
        run_closed_loop(pl, law, cparams, np.zeros(n_state), refs[:100])  # compile / warm-up

        def run() -> None:
            pl.reset()
            result = run_closed_loop(pl, law, cparams, np.zeros(n_state), refs)
            if result.fault_cycle is not None:
                raise RuntimeError(f"law returned a non-finite command at cycle {result.fault_cycle}")

        return run

    cases.append(("compiled closed loop, PD*-like law (run_closed_loop)", sim_s,
                  closed(pd_star_like_law, PD_PARAMS, 1)))
    for label, law, cparams, n_state in controller_laws():
        cases.append((f"compiled closed loop, {label}", sim_s, closed(law, cparams, n_state)))

    # -- the kernel alone
    commands = np.zeros(n)
    open_plant = Plant(params)
    run_open_loop(open_plant, commands[:100])

    def run_open() -> None:
        open_plant.reset()
        run_open_loop(open_plant, commands)

    cases.append(("kernel alone, zero command (run_open_loop)", sim_s, run_open))

    # -- N parameter sets at once
    nb = args.batch
    overrides = [{"gait": {"stride_period_s": 0.9 + 0.2 * i / max(1, nb - 1)}} for i in range(nb)]
    batch_cparams = np.tile(PD_PARAMS, (nb, 1))

    def batch(threads: int) -> Callable[[], Any]:
        plants = [Plant(load_plant_params(o)) for o in overrides]
        run_closed_loop_batch(plants, pd_star_like_law, batch_cparams, np.zeros((nb, 1)), refs[:100],
                              columns=(K.Y_TAU_S,), threads=threads)

        def run() -> None:
            for p in plants:
                p.reset()
            run_closed_loop_batch(plants, pd_star_like_law, batch_cparams, np.zeros((nb, 1)), refs,
                                  columns=(K.Y_TAU_S,), threads=threads)

        return run

    all_threads = numba.config.NUMBA_NUM_THREADS
    cases.append((f"batch of {nb} parameter sets, 1 thread (aggregate)", nb * sim_s, batch(1)))
    if all_threads > 1:
        cases.append((f"batch of {nb} parameter sets, {all_threads} threads (aggregate)", nb * sim_s,
                      batch(all_threads)))

    best = [math.inf] * len(cases)
    for _ in range(args.repeats):
        for i, (_, _, run) in enumerate(cases):
            best[i] = min(best[i], best_of(1, run))
    rows = [(label, sim / t) for (label, sim, _), t in zip(cases, best, strict=True)]
    rtf_python = rows[0][1]

    width = max(len(r[0]) for r in rows)
    print(f"\n{'run':<{width}}  {'sim-s / wall-s':>15}  {'x Python loop':>13}  {'us / cycle':>10}")
    for label, rtf in rows:
        us = 1e6 * (period_ns * 1e-9) / rtf
        print(f"{label:<{width}}  {rtf:>15.0f}  {rtf / rtf_python:>13.1f}  {us:>10.3f}")
    target = rows[1][1]
    print(f"\ntarget: >= 1000x real time with a feedback law in the loop -> {target:.0f}x "
          f"({'met' if target >= 1000 else 'NOT met'}); machine load disturbs these figures, ratios are robust")
    return 0


if __name__ == "__main__":
    sys.exit(main())

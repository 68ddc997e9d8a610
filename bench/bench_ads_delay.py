"""What one extra cycle of transport delay alone costs the RMSE, offline (deterministic).

On the simulated plant a command computed on state k shows in state k+1; over the ADS bridge too
when it reaches the PLC before the PLC's next cycle, and in state k+2 when it reaches it later
(docs/hardware.md, "The bridge's cycle": the PLC applies a command at its next task cycle; the
bridge counts both, ``commands_applied_next_plc_cycle`` and ``_a_plc_cycle_later``). This runs
PD* and FL+FF on the 10 Nm pulses (Sec. 5.2, the reference bench_ads tracks) on the plant kernel
with the default parameters (the emulator's), each twice: the command applied at the next step
(the sim plant) and one step later (every command reaching the PLC late), and prints the RMSE of
tau_s against the pulses over the same window as bench_ads (from ``--warmup-s`` for
``--seconds``) and their ratio. No scheduling, no missed cycles: what is left of bench_ads's
ratio beyond this is the loop's timing (missed cycles, quick stops) and the two rows' different
start.

    .venv/bin/python bench/bench_ads_delay.py [--seconds 60] [--warmup-s 3] [--controllers pd_star,feedback_linearizing]
"""

from __future__ import annotations

import argparse

import numpy as np


def run(name: str, delay: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """tau_s of cycles 1..n with the command applied ``delay`` cycles after the cycle it answers."""
    from jlo_controller.core import create, make_reference
    from jlo_model.params import load_plant_params
    from jlo_sim.core import kernel as K
    from jlo_sim.core.plant import Plant

    plant = Plant(load_plant_params({}))
    ctrl = create(name)
    period_ns = plant.params.control_period_ns
    refs = make_reference("trapezoid_pulses").sample_times(np.arange(n) * period_ns * 1e-9)
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    queue = [0.0] * delay
    tau = np.empty(n)
    y = plant.y
    for k in range(n):
        u = float(ctrl.update(k * period_ns * 1e-9, period_ns * 1e-9, y[:K.N_MEAS].copy(), refs[k]))
        queue.append(u)
        y = plant.step(queue.pop(0)).y
        tau[k] = y[K.Y_TAU_S]
    return tau, refs[:, 0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--warmup-s", type=float, default=3.0)
    ap.add_argument("--controllers", default="pd_star,feedback_linearizing")
    args = ap.parse_args()
    k0 = int(args.warmup_s * 1000)
    n = k0 + int(args.seconds * 1000)
    for name in args.controllers.split(","):
        rmse = []
        for delay in (0, 1):
            tau, want = run(name, delay, n)
            # tau[k] is the state of cycle k + 1, tracked against the reference of cycle k + 1
            err = tau[k0:n - 1] - want[k0 + 1:n]
            rmse.append(float(np.sqrt(np.mean(err ** 2))))
        print(f"{name:22s} RMSE command at k+1 (sim plant) {rmse[0]:.4f} Nm, at k+2 (bridge) {rmse[1]:.4f} Nm: "
              f"ratio {rmse[1] / rmse[0]:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The ADS bridge against the PLC emulator, next to the realtime simulated plant, in one run.

1. ADS round trips per second against ``plc_emulator`` (a separate process, loopback TCP, pyads's
   client library through :class:`jlo_hw.ads_link.AdsLink`): single requests (one sum-read) and
   the bridge's pair per cycle (sum-write + sum-read);
2. for each controller (PD*, FL+FF) on the 10 Nm pulses (Sec. 5.2), two loops of ``--seconds``
   at 1 kHz, one after the other (``--rounds`` times, interleaved):

   * ``ads``: ``plc_emulator`` + ``ros2 run jlo_hw ads_bridge`` + the controller
     (``--with-reference``), the drive enabled by the service;
   * ``sim``: ``ros2 run jlo_sim plant`` in realtime mode + the same controller, the plant's gait
     started at the phase the emulator's gait had at the bridge's cycle 0 (``gait.phase_offset``):
     the pulses are time-triggered (every 0.975 s) on a 1 s stride, so the RMSE over a window
     depends on where the two start against each other (a beat of 39 s), and without this the two
     rows would track the same reference against different gait phases;

   and for each: missed cycles per 10 000 (the drive's ``commands.missed_cycles`` over the
   window, from ``diagnostics``), the cycle jitter p99, the bridge's per-cycle cost p50/p99/max
   (its two ADS transactions and the publish, from its diagnostics), the emulator's PLC-cycle
   overruns, and the RMSE of tau_s against the reference over the window (the reference is a
   function of the stamp, evaluated here; jlo/state as this process receives it).

   **A row counts only if the drive drove its whole window**: the drive (``jlo/drive/status``,
   every change, and the drive's values in ``diagnostics`` at the window's start and end) must be
   enabled from the window's start to its end, with no fault, no quick stop, no disable or new
   enable, and the PLC no quick stop of its own; else the row is printed INVALID with why (a
   faulted drive applies 0: its RMSE is the reference's own, not the controller's). The quick
   stops are counted per row (in the window, and before it since the start). The drive is
   enabled (the bridge) or enables itself (the sim plant's ``auto_enable``, at the first command)
   only once the controller has finished its real-time set-up: its "realtime scheduling" line is
   on /rosout and it commands (it holds the states until its set-up is done,
   jlo_controller/scheduling.py).

Scheduling, the same in both rows: the plant and the bridge take SCHED_FIFO themselves
(``node.realtime_priority``, 50); the controller runs under ``chrt -f`` at ``--controller-priority``
(50; 0 = the normal scheduler), as bench_ros.py's controller does; this process records under the
normal scheduler and only stores the messages' bytes during the window (decoded afterwards). The
emulator runs at ``--emulator-priority`` (0 = normal; it shares the 2 cores with the bridge, where
a real PLC is another machine).

3. identification over the bridge (``--ident``, first): ``plc_emulator`` with the motor
   disconnected, ``ads_bridge``, ``ros2 run jlo_ident excite --experiment motor --record`` (under
   ``chrt -f`` at ``--controller-priority``: it answers every state like a controller), then
   ``ros2 run jlo_ident identify`` on the PLC's clock (the default: ``jlo/device/cycle``) and, on the
   same bag, ``--clock bridge`` (the bridge's own samples) side by side: the 2nd-order omega_n and
   zeta next to the emulator's (``jlo_model`` defaults), with their errors (target: within 2 %),
   how many PLC cycles the bridge read twice or never, and the transport delay the fit found.

The machine is shared: the load average is printed before and after; numbers are this run's.

    .venv/bin/python bench/bench_ads.py [--seconds 60] [--round-trips 2000] [--controllers pd_star,feedback_linearizing]
        [--rounds 1] [--controller-priority 50] [--emulator-priority 0] [--ident] [--ident-only] [--cpu N]

``--cpu N`` pins every process of both rows' loops to CPU N (``taskset -c``: all their threads),
the same in both rows; the default pins nothing.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import time
from pathlib import Path

import numpy as np
from ads_ident import identification
from ads_procs import chrt, free_port, start, stop, wait_emulator
from ads_recorder import Recorder, spin_until

WARMUP_S = 3.0  # cycles before the window (drive enabled, the loop settled)


def round_trips(port: int, n: int) -> tuple[float, float]:
    from jlo_hw.ads_link import AdsLink
    from jlo_hw.symbol_map import load_symbol_map

    link = AdsLink("127.0.0.1.1.1", "127.0.0.1", port, 851, load_symbol_map(), timeout_s=1.0)
    link.open()
    try:
        t0 = time.perf_counter()
        for _ in range(n):
            link.read_state()
        single = n / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        for i in range(n):
            link.write_command(0.0, i, False, False)
            link.read_state()
        pairs = n / (time.perf_counter() - t0)
    finally:
        link.close()
    return single, pairs


def loop(kind: str, controller: str, seconds: float, tmp: Path, opts: argparse.Namespace,
         phase_offset: float = 0.0, phase_lock: bool = True) -> dict[str, float]:
    """One loop (module docstring); ``phase_offset``: the sim plant's gait phase at cycle 0;
    ``phase_lock``: the bridge's ``ads.phase_lock``."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_srvs.srv import SetBool

    procs: list[subprocess.Popen] = []
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    rec = Recorder(ctx, controller)
    ex = EventsExecutor(context=ctx)
    ex.add_node(rec.node)
    tag = f"{kind}{'' if phase_lock else '_unlocked'}_{controller}"
    pin = ["taskset", "-c", str(opts.cpu)] if opts.cpu >= 0 else []  # the same in both rows
    try:
        if kind == "ads":
            port = free_port()
            elog = tmp / f"emulator_{tag}.log"
            procs.append(start([*pin, *chrt(opts.emulator_priority), "ros2", "run", "jlo_hw", "plc_emulator", "--port",
                                str(port)], elog))
            wait_emulator(elog)
            procs.append(start([*pin, "ros2", "run", "jlo_hw", "ads_bridge", "--ros-args", "-p",
                                f"ads.tcp_port:={port}", "-p", f"ads.phase_lock:={str(phase_lock).lower()}"],
                               tmp / f"bridge_{tag}.log"))
        else:
            procs.append(start([*pin, "ros2", "run", "jlo_sim", "plant", "--ros-args", "-p", "node.mode:=realtime",
                                "-p", f"gait.phase_offset:={phase_offset!r}"], tmp / f"plant_{tag}.log"))
        procs.append(start([*pin, *chrt(opts.controller_priority), "ros2", "run", "jlo_controller", controller,
                            "--with-reference"], tmp / f"{tag}.log"))
        # The controller's real-time set-up is over once it has logged it and commands (it holds
        # the states until then: jlo_controller/scheduling.py); only then is the drive enabled
        # (the bridge) or enables itself (the simulated plant's auto_enable, at the first command).
        if not spin_until(ex, lambda: rec.cycle > 0 and rec.enable.service_is_ready() and rec.commands > 0
                          and rec.controller_setup, 300.0):
            logs = "".join(f"--- {f.name}\n{f.read_text()}" for f in sorted(tmp.glob("*.log")))
            raise RuntimeError(f"{tag}: no loop (states {len(rec.states)}, commands {rec.commands}, controller "
                               f"set-up {rec.controller_setup or 'not logged'})\n{logs}")
        if kind == "ads":
            fut = rec.enable.call_async(SetBool.Request(data=True))
            if not spin_until(ex, fut.done, 60.0) or not fut.result().success:
                raise RuntimeError(f"{tag}: enabling the drive failed: {fut.result() if fut.done() else 'no answer'}")
        enabled_at = rec.cycle
        k_start = rec.cycle + int(WARMUP_S * 1000)
        spin_until(ex, lambda: rec.cycle >= k_start, 120.0)
        d0 = len(rec.diag_raw)
        spin_until(ex, lambda: len(rec.diag_raw) > d0, 10.0)
        first = rec.diagnostics(d0)[-1]
        drive_first = rec.drive_diagnostics(d0)[-1]
        s0 = len(rec.drive_status)
        rec.states.clear()
        k_end = k_start + int(seconds * 1000)
        spin_until(ex, lambda: rec.cycle >= k_end, seconds * 20 + 60)
        d1 = len(rec.diag_raw)
        spin_until(ex, lambda: len(rec.diag_raw) > d1, 10.0)
        last = rec.diagnostics(d1)[-1]
        drive_last = rec.drive_diagnostics(d1)[-1]
        window_status = rec.drive_status[s0:]
        plc_quick_stop = any(d.get("plc_quick_stop") == "True" for d in rec.diagnostics(d0))
    finally:
        for p in reversed(procs):
            stop(p)
        ex.shutdown()
        rec.node.destroy_node()
        rclpy.shutdown(context=ctx)
    tau = rec.tau_s()
    cycles = int(last["cycle"]) - int(first["cycle"])
    missed = int(last["commands.missed_cycles"]) - int(first["commands.missed_cycles"])
    # The reference the controller tracks is a function of the stamp (time-triggered 10 Nm pulses,
    # the controller's --with-reference default): evaluated here for every state of the window.
    from jlo_controller.core import make_reference

    ks = [k for k in range(k_start, k_end) if k in tau]
    want = make_reference("trapezoid_pulses").sample_times(np.array(ks, dtype=float) * 1e-3)[:, 0]
    err = np.array([tau[k] for k in ks]) - want
    # The row is valid only if the drive drove the whole window: enabled at its start and end,
    # no fault, no quick stop, no disable or new enable in between.
    def delta(key: str) -> int:
        return int(last[key]) - int(first[key])

    why = []
    if first["drive_state"] != "enabled" or last["drive_state"] != "enabled":
        why.append(f"drive {first['drive_state']} at the window's start, {last['drive_state']} at its end "
                   f"({drive_last['message']})")
    for key, what in (("commands.faults", "fault(s)"), ("commands.quick_stops", "quick stop(s)"),
                      ("commands.enables", "new enable(s)")):
        if delta(key):
            why.append(f"{delta(key)} {what}")
    left = [f"cycle {c}: {st} ({msg})" for c, st, msg in window_status if st != "enabled"]
    if left:
        why.append("drive status left enabled: " + "; ".join(left[:3]))
    if plc_quick_stop:
        why.append("the PLC reported a quick stop")
    out = {"valid": not why, "why": "; ".join(why), "quick_stops": delta("commands.quick_stops"),
           "quick_stops_warmup": int(first["commands.quick_stops"]), "enabled_at": enabled_at,
           "setup": rec.controller_setup, "drive_start": drive_first["message"],
           "cycles": cycles, "missed_per_10k": 1e4 * missed / max(cycles, 1),
           "jitter_p99_us": float(last.get("jitter_p99_us", "nan")),
           "rmse_nm": float(np.sqrt(np.mean(err ** 2))) if len(err) else float("nan"), "samples": len(ks),
           "overruns": int(last.get("overruns", 0)) - int(first.get("overruns", 0))}
    for key in ("cycle_cost_p50_us", "cycle_cost_p99_us", "cycle_cost_max_us", "ads_read_p50_us", "ads_read_p99_us",
                "ads_write_p50_us", "ads_write_p99_us", "publish_latency_p50_us", "publish_latency_p99_us",
                "command_delay_p50_us", "command_delay_p99_us"):
        out[key] = float(last.get(key, "nan"))
    if kind == "ads":
        # The emulator's PLC cycle at the bridge's cycle: their offset gives the emulated gait's
        # phase at the bridge's cycle 0 (the sim row starts its gait there).
        off0 = int(first["plc_cycle"]) - int(first["cycle"])
        off1 = int(last["plc_cycle"]) - int(last["cycle"])
        out["plc_offset_cycles"] = (off0, off1)
        out["emulator"] = (tmp / f"emulator_{tag}.log").read_text().strip().splitlines()[-1]
        # the bridge's writes and where its fresh commands took effect, over the window
        for key in ("arrival_writes", "deadline_writes", "arrivals_deferred", "commands_applied_next_plc_cycle",
                    "commands_applied_a_plc_cycle_later", "commands_applied_undecided"):
            out[key] = delta(key)
        for key in ("command_on_plc_p50_us", "command_on_plc_p99_us", "plc_phase_us", "plc_phase_at_start_us",
                    "plc_boundary_uncertainty_us"):
            out[key] = float(last.get(key, "nan"))
        for key in ("phase_moved_later", "phase_moved_earlier"):
            out[key] = delta(key)
    return out


def print_row(ctrl: str, kind: str, r: dict) -> None:
    print(f"{ctrl:22s} {kind:4s} {'valid' if r['valid'] else 'INVALID (' + r['why'] + ')'}; quick stops in the "
          f"window {r['quick_stops']}, before it (since start) {r['quick_stops_warmup']}; drive enabled at cycle "
          f"{r['enabled_at']}, after the controller's {r['setup'][:90]!r}", flush=True)
    print(f"{ctrl:22s} {kind:4s} cycles {r['cycles']:6d}  missed/10k {r['missed_per_10k']:7.1f}  "
          f"overruns {r['overruns']:5d}  jitter p99 {r['jitter_p99_us']:8.1f} us  RMSE "
          f"{r['rmse_nm']:.4f} Nm ({r['samples']} samples); state published - deadline p50/p99 "
          f"{r['publish_latency_p50_us']:.0f}/{r['publish_latency_p99_us']:.0f} us, command delay p50/p99 "
          f"{r['command_delay_p50_us']:.0f}/{r['command_delay_p99_us']:.0f} us"
          + (f"\n    bridge cycle cost p50/p99/max {r['cycle_cost_p50_us']:.0f}/{r['cycle_cost_p99_us']:.0f}/"
             f"{r['cycle_cost_max_us']:.0f} us (sum-read p50/p99 {r['ads_read_p50_us']:.0f}/"
             f"{r['ads_read_p99_us']:.0f} us, sum-write {r['ads_write_p50_us']:.0f}/{r['ads_write_p99_us']:.0f} us);"
             f" PLC - bridge cycle {r['plc_offset_cycles'][0]} at the window's "
             f"start, {r['plc_offset_cycles'][1]} at its end; {r['emulator']}"
             f"\n    writes on arrival {r['arrival_writes']}, at the deadline {r['deadline_writes']} (of which "
             f"{r['arrivals_deferred']} commands too late in their cycle); fresh commands "
             f"in the next state {r['commands_applied_next_plc_cycle']}, a PLC cycle later "
             f"{r['commands_applied_a_plc_cycle_later']}, undecided {r['commands_applied_undecided']}; command on "
             f"the PLC - deadline p50/p99 {r['command_on_plc_p50_us']:.0f}/{r['command_on_plc_p99_us']:.0f} us"
             f"\n    the deadline's phase after the PLC's cycle boundary: {r['plc_phase_us']:.0f} us at the "
             f"window's end ({r['plc_phase_at_start_us']:.0f} us where the loop started it; boundary measured to "
             f"{r['plc_boundary_uncertainty_us']:.0f} us), lock corrections in the window: later "
             f"{r['phase_moved_later']}, earlier {r['phase_moved_earlier']}"
             if kind.startswith("ads") else ""),
          flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="window of each loop [s] at 1 kHz")
    ap.add_argument("--round-trips", type=int, default=2000)
    ap.add_argument("--controllers", default="pd_star,feedback_linearizing")
    ap.add_argument("--rounds", type=int, default=1, help="ads/sim pairs per controller, interleaved")
    ap.add_argument("--controller-priority", type=int, default=50,
                    help="SCHED_FIFO priority of the controller process (chrt -f; 0 = normal scheduler)")
    ap.add_argument("--ident", action="store_true", help="also identify the motor over the bridge (first)")
    ap.add_argument("--ident-only", action="store_true", help="only the identification over the bridge")
    ap.add_argument("--ident-command-age", type=int, default=20,
                    help="the bridge's node.realtime_max_command_age_cycles in the identification (default 20, as "
                         "docs/hardware.md says for identification; the bridge's own is 2): a late excitation command "
                         "holds the plateau instead of quick-stopping the step")
    ap.add_argument("--phase-lock", choices=("on", "off", "both"), default="on",
                    help="the bridge's ads.phase_lock; 'both': a locked and an unlocked bridge row per round")
    ap.add_argument("--emulator-priority", type=int, default=0,
                    help="SCHED_FIFO priority of the emulator process (chrt -f; 0 = normal scheduler)")
    ap.add_argument("--cpu", type=int, default=-1,
                    help="pin every process of both rows' loops (emulator, bridge, sim plant, controller; all their "
                         "threads: taskset -c) to this CPU; -1 = no pinning (the default)")
    args = ap.parse_args()
    import tempfile

    import domain_coordinator
    from jlo_model.params import PlantParams

    stride_s = PlantParams().gait.stride_period_s
    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as td:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        tmp = Path(td)
        print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; controller priority "
              f"{args.controller_priority or 'normal'}, emulator priority {args.emulator_priority or 'normal'}",
              flush=True)
        if args.ident or args.ident_only:
            r = identification(tmp, args)
            print(f"identification over the bridge ({r['excite'].strip()}), emulator omega_n "
                  f"{r['omega_n_true']:.2f} rad/s, zeta {r['zeta_true']:.4f}:", flush=True)
            for clock, what in (("device", "on the PLC's clock (jlo/device/cycle)"),
                                ("bridge", "on the bridge's samples (--clock bridge)")):
                f = r[clock]
                e_wn = f["omega_n"] / r["omega_n_true"] - 1.0
                e_z = f["zeta"] / r["zeta_true"] - 1.0
                print(f"  {what:42s} omega_n {f['omega_n']:.2f} rad/s ({100 * e_wn:+.2f} %), zeta {f['zeta']:.4f} "
                      f"({100 * e_z:+.2f} %), transport delay taken out {f['delay']} sample(s); within 2 %: "
                      f"{'met' if max(abs(e_wn), abs(e_z)) <= 0.02 else 'NOT met'}", flush=True)
            print(f"  {r['device']['note']}", flush=True)
            if args.ident_only:
                print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
                return 0
        port = free_port()
        elog = tmp / "emulator_rt.log"
        emu = start([*chrt(args.emulator_priority), "ros2", "run", "jlo_hw", "plc_emulator", "--port", str(port)],
                    elog)
        try:
            wait_emulator(elog)
            single, pairs = round_trips(port, args.round_trips)
        finally:
            stop(emu)
        print(f"ADS round trips vs plc_emulator: {single:.0f} sum-reads/s, {pairs:.0f} sum-write+sum-read pairs/s "
              f"(the bridge's cycle; 1 kHz needs 1000)", flush=True)
        rows = []
        for ctrl in args.controllers.split(","):
            for _round in range(args.rounds):
                bridge_rows = []
                for lock in {"on": (True,), "off": (False,), "both": (True, False)}[args.phase_lock]:
                    ads = loop("ads", ctrl, args.seconds, tmp, args, phase_lock=lock)
                    print_row(ctrl, "ads" if lock else "ads (unlocked)", ads)
                    bridge_rows.append(("ads" if lock else "ads unlocked", ads))
                # the sim plant's gait from the emulator's phase at the first bridge row's cycle 0
                offset = (bridge_rows[0][1]["plc_offset_cycles"][0] * 1e-3 / stride_s) % 1.0
                sim = loop("sim", ctrl, args.seconds, tmp, args, phase_offset=offset)
                print_row(ctrl, "sim", sim)
                rows.extend((ctrl, name, ads, sim) for name, ads in bridge_rows)
        print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for ctrl, name, ads, sim in rows:
            invalid = [f"{k} row: {r['why']}" for k, r in ((name, ads), ("sim", sim)) if not r["valid"]]
            print(f"{ctrl}: RMSE {name}/sim = {ads['rmse_nm'] / sim['rmse_nm']:.3f} (target within 5 %: 0.95-1.05); "
                  f"missed/10k ads {ads['missed_per_10k']:.1f} vs sim {sim['missed_per_10k']:.1f} (target: no worse); "
                  f"quick stops ads {ads['quick_stops']} vs sim {sim['quick_stops']}"
                  + (f"; INVALID: {'; '.join(invalid)}" if invalid else "; both rows valid"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

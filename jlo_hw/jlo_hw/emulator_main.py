"""``ros2 run jlo_hw plc_emulator [options]``: a TwinCAT 3 PLC stand-in speaking real ADS over TCP
(:mod:`jlo_hw.emulator`). No ROS: an ADS server and a PLC task. Bad input is one line, exit 2;
SIGINT/SIGTERM stop it cleanly."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from jlo_msgs_py import termination

USAGE = "ros2 run jlo_hw plc_emulator [options]"


def _fail(message: str) -> int:
    print(f"plc_emulator: error: {message}", file=sys.stderr)
    return 2


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="plc_emulator", usage=USAGE,
                                description="A TwinCAT 3 PLC stand-in: ADS over TCP, the template's symbols, the "
                                            "simulated JLO stepped on wall time (docs/hardware.md).")
    p.add_argument("--ip", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=48898, help="ADS TCP port (default 48898)")
    p.add_argument("--ams-net-id", default="127.0.0.1.1.1", help="the PLC's AMS Net ID (default 127.0.0.1.1.1)")
    p.add_argument("--ams-port", type=int, default=851, help="the PLC runtime's AMS port (default 851)")
    p.add_argument("--symbol-map", default="", help="symbol map YAML (default: jlo_hw/config/symbol_map.yaml)")
    p.add_argument("--plant-params", default="", help="plant params file of the simulated JLO (jlo_sim format)")
    p.add_argument("--cycle-time-s", type=float, default=None, help="PLC task cycle time [s] (default 0.001)")
    p.add_argument("--heartbeat-stall-cycles", type=int, default=None,
                   help="quick stop after this many cycles without a heartbeat advance (default 3)")
    p.add_argument("--watchdog-cycles", type=int, default=None,
                   help="fault after this many cycles without a heartbeat advance (default 100)")
    p.add_argument("--max-cycles", type=int, default=0, help="stop after this many PLC cycles (0 = run)")
    return p


def _without_ros_args(argv: list[str]) -> list[str]:
    """Drop a ``--ros-args ... [--]`` block (a launch file's node tag adds one; the emulator is no ROS node)."""
    out, inside = [], False
    for a in argv:
        if a == "--ros-args":
            inside = True
        elif inside and a == "--":
            inside = False
        elif not inside:
            out.append(a)
    return out


class _Exit(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]  # one line, exit 2 (not argparse's usage dump)
        raise _Exit(message)


@termination.entry_point(termination.STOPPED)
def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(_without_ros_args(sys.argv[1:] if argv is None else argv))
    except _Exit as exc:
        return _fail(str(exc))
    from .bridge_params import net_id_bytes

    try:  # before the simulator is imported (its compiled kernel takes seconds to load)
        net_id_bytes(args.ams_net_id)
        if not 0 < args.port < 65536 or not 0 < args.ams_port < 65536:
            raise ValueError(f"port {args.port} / AMS port {args.ams_port} must be 1-65535")
    except ValueError as exc:
        return _fail(str(exc))
    from jlo_model.params import load_plant_params
    from jlo_msgs_py.config import ParameterError, load

    from .emulator import PlcEmulator
    from .plc_logic import PlcParams
    from .symbol_map import load_symbol_map

    plc_over = {k: v for k, v in (("cycle_time_s", args.cycle_time_s),
                                  ("heartbeat_stall_cycles", args.heartbeat_stall_cycles),
                                  ("watchdog_cycles", args.watchdog_cycles)) if v is not None}
    try:
        symbols = load_symbol_map(args.symbol_map or None)
        plant = load_plant_params(args.plant_params or None)
        # A disconnected motor (the motor experiments, Ch. 3) turns freely: no endstops, as in the plant
        # (the largest finite float: the function block's clamp never acts).
        free = plant.configuration == "disconnected"
        plc = load(PlcParams, {**plc_over, "velocity_limit_rad_s": plant.motor.velocity_limit_rad_s,
                               "acceleration_limit_rad_s2": plant.motor.acceleration_limit_rad_s2,
                               "position_min_rad": -sys.float_info.max if free else plant.motor.position_min_rad,
                               "position_max_rad": sys.float_info.max if free else plant.motor.position_max_rad})
        if abs(plc.cycle_time_s * plant.control_rate_hz - 1.0) > 1e-9:
            raise ValueError(f"the PLC cycle {plc.cycle_time_s} s must be the plant's control period "
                             f"{1.0 / plant.control_rate_hz} s (control_rate_hz)")
    except (ParameterError, ValueError) as exc:
        return _fail(str(exc))
    try:
        emu = PlcEmulator(ip_address=args.ip, tcp_port=args.port, net_id=args.ams_net_id, ams_port=args.ams_port,
                          symbols=symbols, plc=plc, plant=plant)
    except OSError as exc:  # the address is taken or not ours
        return _fail(f"cannot listen on {args.ip}:{args.port}: {exc.strerror or exc}")
    with termination.hold(interrupt=False):  # SIGINT/SIGTERM end the loop below; the server is stopped
        return _serve(emu, args, plc)


def _serve(emu: Any, args: argparse.Namespace, plc: Any) -> int:
    emu.start()
    print(f"plc_emulator: ADS on {args.ip}:{args.port}, AMS Net ID {args.ams_net_id} port {args.ams_port}, "
          f"PLC cycle {plc.cycle_time_s * 1e3:g} ms, state RUN", flush=True)
    try:
        while not termination.wait(0.1):
            if args.max_cycles and emu.cycles >= args.max_cycles:
                break
    finally:
        emu.stop()
    print(f"plc_emulator: stopped after {emu.cycles} PLC cycles ({emu.overruns} overruns, "
          f"{emu.handler.requests} ADS requests)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

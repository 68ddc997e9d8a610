"""A TwinCAT 3 PLC stand-in that speaks real ADS over TCP: what tests, CI and a user without the
device run (``ros2 run jlo_hw plc_emulator``).

* **ADS.** pyads's own test server's ``AdvancedHandler`` (symbols by name, handles, index
  group/offset, ADS sum read and sum write), served from the PLC task's thread
  (:class:`jlo_hw.ads_server.AdsServer`: no second thread contending for the interpreter), and
  extended where a PLC behaves differently: a request for another AMS Net ID is refused with ADS
  error 7 (target machine not found) and one for another AMS port with error 6 (target port not
  found); an unknown symbol is ADS error 1808 (symbol not found) instead of the test server's
  dying client thread; the ADS state is RUN while the PLC task cycles and STOP otherwise; requests
  are answered between PLC cycles, so a sum-read sees one PLC cycle. The bridge's two requests per
  cycle (a sum read and a sum write of known symbols) take a short path: their index
  group/offset lists are parsed with one precompiled ``struct`` each and the variables looked up
  in a dict, instead of the handler's general path (which also formats a log line per request).
* **Symbols.** Those of the template's GVL (``plc/GVL_JLO.st``), named and typed as the
  symbol map says (default: ``config/symbol_map.yaml``), values in the map's PLC units.
* **The PLC task.** A thread cycling on wall time at ``cycle_time_s`` (serving ADS until each
  cycle is due): read the command symbols,
  run ``FB_JloDrive``'s semantics (:class:`jlo_hw.plc_logic.PlcDrive`: heartbeat watchdog, quick
  stop, enable, clamps, faults), step the simulated JLO (``jlo_sim``'s plant kernel, one control
  cycle) with the setpoint, write the state symbols: the cycle counter (``nCycle``, the cycles
  run), the plant's outputs after the step, the setpoint it was stepped with (``fSetpoint``) and
  the first cycle of that setpoint (``nSetpointCycle``).
"""

from __future__ import annotations

import struct
import threading
import time
from typing import Any

from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from pyads import constants
from pyads.testserver import AdvancedHandler, PLCVariable
from pyads.testserver.handler import AmsPacket, AmsResponseData

from .ads_server import AdsServer
from .bridge_params import net_id_bytes
from .plc_logic import PlcDrive, PlcParams
from .symbol_map import STRUCT_FORMATS, SymbolEntry, SymbolMap

DEFAULT_NET_ID = "127.0.0.1.1.1"
DEFAULT_AMS_PORT = 851  # a TwinCAT 3 PLC runtime's
ADSERR_TARGET_PORT_NOT_FOUND = 6
ADSERR_TARGET_MACHINE_NOT_FOUND = 7
ADSERR_SYMBOL_NOT_FOUND = 1808

# PLC type -> (ADS data type, struct format)
_ADS_TYPES = {"LREAL": constants.ADST_REAL64, "REAL": constants.ADST_REAL32, "DINT": constants.ADST_INT32,
              "UDINT": constants.ADST_UINT32, "INT": constants.ADST_INT16, "UINT": constants.ADST_UINT16,
              "SINT": constants.ADST_INT8, "USINT": constants.ADST_UINT8, "BOOL": constants.ADST_BIT}
_TYPES = {t: (a, "<" + STRUCT_FORMATS[t]) for t, a in _ADS_TYPES.items()}


_RW = struct.Struct("<IIII")  # a read/write request: index group, index offset, read length, write length
_SUB_STRUCTS: dict[int, struct.Struct] = {}


def _sub_struct(n: int) -> struct.Struct:
    """The (index group, index offset, size) list of a sum request of ``n`` symbols."""
    st = _SUB_STRUCTS.get(n)
    if st is None:
        st = _SUB_STRUCTS[n] = struct.Struct("<" + "III" * n)
    return st


class PlcHandler(AdvancedHandler):
    """pyads's AdvancedHandler as a PLC answers (see the module docstring)."""

    def __init__(self, net_id: str, ams_port: int) -> None:
        super().__init__()
        self.lock = threading.Lock()
        self.net_id = net_id_bytes(net_id)
        self.ams_port = struct.pack("<H", ams_port)
        self.running = False
        self.requests = 0
        self._no_error = struct.pack("<I", 0)

    def _sum(self, h: Any, state: bytes) -> AmsResponseData | None:
        """The short path of a sum read or sum write; None for any other request (or a symbol
        it does not know: the general path answers that)."""
        data = h.data
        if len(data) < 16:
            return None
        group, n, _read_len, write_len = _RW.unpack_from(data)
        if group not in (constants.ADSIGRP_SUMUP_READ, constants.ADSIGRP_SUMUP_WRITE) or write_len < 12 * n:
            return None
        sub = _sub_struct(n).unpack_from(data, 16)
        variables = self._data
        try:
            found = [variables[(sub[3 * i], sub[3 * i + 1])] for i in range(n)]
        except KeyError:
            return None
        if group == constants.ADSIGRP_SUMUP_READ:
            body = b"".join([bytes(4 * n)] + [v.value for v in found])
        else:
            offset = 16 + 12 * n
            for i, var in enumerate(found):
                size = sub[3 * i + 2]
                var.value = bytes(data[offset:offset + size])  # no notifications on these symbols
                offset += size
            body = bytes(4 * n)
        return AmsResponseData(state, h.error_code, self._no_error + struct.pack("<I", len(body)) + body)

    def handle_request(self, request: AmsPacket) -> AmsResponseData:
        h = request.ams_header
        state = struct.pack("<H", struct.unpack("<H", h.state_flags)[0] | 0x0001)
        if h.target_net_id != self.net_id:
            return AmsResponseData(state, struct.pack("<I", ADSERR_TARGET_MACHINE_NOT_FOUND), b"")
        if h.target_port != self.ams_port:
            return AmsResponseData(state, struct.pack("<I", ADSERR_TARGET_PORT_NOT_FOUND), b"")
        command = struct.unpack("<H", h.command_id)[0]
        if command == constants.ADSCOMMAND_READSTATE:
            ads_state = constants.ADSSTATE_RUN if self.running else constants.ADSSTATE_STOP
            return AmsResponseData(state, h.error_code, struct.pack("<IHH", 0, ads_state, 0))
        with self.lock:
            self.requests += 1
            if command == constants.ADSCOMMAND_READWRITE:
                fast = self._sum(h, state)
                if fast is not None:
                    return fast
            try:
                return super().handle_request(request)
            except KeyError:
                # ADS result 1808 in the response data; a read/write response also carries a length
                body = struct.pack("<I", ADSERR_SYMBOL_NOT_FOUND)
                if command in (constants.ADSCOMMAND_READWRITE, constants.ADSCOMMAND_READ):
                    body += struct.pack("<I", 0)
                return AmsResponseData(state, h.error_code, body)

    def add(self, entry: SymbolEntry, value: Any = 0) -> PLCVariable:
        ads_type, fmt = _TYPES[entry.type]
        var = PLCVariable(entry.symbol, struct.pack(fmt, value), ads_type, entry.type)
        self.add_variable(var)
        return var


class PlcEmulator:
    """The ADS server and the PLC task (module docstring). ``start()``, then ``stop()``."""

    def __init__(self, *, ip_address: str = "127.0.0.1", tcp_port: int = 48898, net_id: str = DEFAULT_NET_ID,
                 ams_port: int = DEFAULT_AMS_PORT, symbols: SymbolMap | None = None,
                 plc: PlcParams | None = None, plant: PlantParams | None = None) -> None:
        self.symbols = symbols or SymbolMap()
        self.plc_params = plc or PlcParams()
        self.plant_params = plant or PlantParams()
        self.handler = PlcHandler(net_id, ams_port)
        self._state: list[tuple[str, SymbolEntry, PLCVariable, struct.Struct]] = []
        for key, entry in self.symbols.entries("state"):
            self._state.append((key, entry, self.handler.add(entry), struct.Struct(_TYPES[entry.type][1])))
        self._command = {key: (entry, self.handler.add(entry), struct.Struct(_TYPES[entry.type][1]))
                         for key, entry in self.symbols.entries("command")}
        self.drive = PlcDrive(self.plc_params)
        self.plant = Plant(self.plant_params)
        self.plant.step(0.0)  # compile (or load) the kernel before the task starts
        self.plant.reset()
        self.cycles = 0
        self.setpoint_since = 0  # the first cycle the drive's current setpoint was applied in
        self._last_setpoint = 0.0
        self.overruns = 0
        self.server = AdsServer(self.handler, ip_address, tcp_port)
        self._stop = threading.Event()
        self._task = threading.Thread(target=self._run, name="plc_task", daemon=True)
        self._publish_state()

    # ---- the PLC task ---------------------------------------------------------------------
    def _read_command(self) -> dict[str, Any]:
        out = {}
        for key, (entry, var, st) in self._command.items():
            raw = st.unpack_from(var.value)[0]
            out[key] = bool(raw) if entry.type == "BOOL" else (
                raw * entry.factor if key == "motor_velocity" else int(raw))
        return out

    def _publish_state(self) -> None:
        y = self.plant.y
        d = self.drive
        si = {"cycle": self.cycles, "motor_position": y[K.Y_THETA_M], "motor_velocity": y[K.Y_DTHETA_M],
              "ankle_position": y[K.Y_THETA_E], "ankle_velocity": y[K.Y_DTHETA_E], "motor_torque": y[K.Y_TAU_M],
              "spring_torque": y[K.Y_TAU_S], "enabled": d.enabled, "fault": d.faulted,
              "fault_code": d.fault_code, "quick_stop": d.quick_stop, "setpoint": d.setpoint_rad_s,
              "setpoint_cycle": self.setpoint_since}
        for key, entry, var, st in self._state:
            v = si[key]
            if entry.type == "BOOL":
                raw: Any = bool(v)
            elif entry.type in ("LREAL", "REAL"):
                raw = float(v) / entry.factor
            else:
                raw = int(round(v / entry.factor)) if key not in ("cycle", "fault_code", "setpoint_cycle") \
                    else int(v) & 0xFFFFFFFF
            var.value = st.pack(raw)

    def step(self) -> None:
        """One PLC cycle (the task calls it; a test may too, with the task not started)."""
        with self.handler.lock:
            c = self._read_command()
            u = self.drive.cycle(c["motor_velocity"], c["heartbeat"], c["enable"], c["reset_fault"],
                                 float(self.plant.y[K.Y_THETA_M]))
            if u != self._last_setpoint:
                self.setpoint_since, self._last_setpoint = self.cycles, u
            self.plant.step(u)
            self.cycles += 1
            self._publish_state()

    def _run(self) -> None:
        period = int(round(self.plc_params.cycle_time_s * 1e9))
        deadline = time.monotonic_ns() + period
        self.handler.running = True
        try:
            while not self._stop.is_set():
                self.server.serve_until(deadline)  # ADS requests until the cycle is due
                self.step()
                deadline += period
                late = time.monotonic_ns() - deadline
                if late > period:
                    self.overruns += 1
                    if late > 100 * period:  # far behind (a stall): restart the schedule from now
                        deadline = time.monotonic_ns() + period
        finally:
            self.handler.running = False

    # ---- life cycle -----------------------------------------------------------------------
    def start(self) -> None:
        self._task.start()

    def stop(self) -> None:
        self._stop.set()
        if self._task.is_alive():
            self._task.join(timeout=2.0)
        self.server.close()

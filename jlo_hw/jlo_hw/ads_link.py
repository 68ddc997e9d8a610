"""The bridge's ADS client: one sum-read of the state and one sum-write of the command per cycle.

Built on pyads (the ADS library it ships; a TwinCAT PLC or ``plc_emulator`` on the other end). At
:meth:`AdsLink.open` the link checks, before anything is written: the PLC answers at that address
and AMS Net ID, its ADS state is RUN, and every symbol of the symbol map exists with the PLC type
the map gives. Each failure is a :class:`LinkError` with one line saying what and where
(:class:`SymbolError` for a symbol). Afterwards :meth:`read_state` and :meth:`write_command`
raise :class:`LinkError` for a failed request (connection lost, timeout, an ADS error).

The ADS library logs to stderr by itself ("Socket(): connect failed"...); the link switches that
logger off (:func:`quiet_adslib`): the bridge reports every link problem itself, once.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from struct import error as struct_error  # a value that does not fit the PLC type
from typing import Any

import pyads
from pyads import pyads_ex

from .symbol_map import FLOAT_TYPES, SymbolEntry, SymbolMap

ADS_TCP_PORT = 48898  # the ADS/AMS TCP port of a TwinCAT router
ADSSTATE_RUN = pyads.constants.ADSSTATE_RUN
ADS_STATE_NAMES = {getattr(pyads.constants, n): n[len("ADSSTATE_"):] for n in dir(pyads.constants)
                   if n.startswith("ADSSTATE_") and isinstance(getattr(pyads.constants, n), int)}


class LinkError(Exception):
    """The PLC cannot be reached or refused a request (one line: what and where)."""


class SymbolError(LinkError):
    """A symbol of the map is missing in the PLC or has another type."""


def quiet_adslib() -> None:
    """Switch the ADS library's own stderr logger off (its level above every message's)."""
    try:
        ctypes.c_size_t.in_dll(pyads_ex._adsDLL, "_ZN6Logger8logLevelE").value = 4
    except (ValueError, AttributeError):  # another build of the library: its messages stay
        pass


@dataclass
class PlcState:
    """One sum-read, in SI units (the symbol map's scale and sign applied)."""

    cycle: int
    motor_position: float
    motor_velocity: float
    ankle_position: float
    ankle_velocity: float
    motor_torque: float
    spring_torque: float
    enabled: bool
    fault: bool
    fault_code: int
    quick_stop: bool


def _to_si(entry: SymbolEntry, raw: Any) -> Any:
    if entry.type == "BOOL":
        return bool(raw)
    if entry.scale == 1.0 and entry.sign == 1:
        return raw
    return entry.factor * raw


def _to_plc(entry: SymbolEntry, value: Any) -> Any:
    if entry.type == "BOOL":
        return bool(value)
    raw = value / entry.factor if (entry.scale != 1.0 or entry.sign != 1) else value
    return raw if entry.type in FLOAT_TYPES else int(round(raw))


class AdsLink:
    """A pyads connection to the PLC with the symbol map's state and command (module docstring)."""

    def __init__(self, ams_net_id: str, ip_address: str, tcp_port: int, ams_port: int, symbols: SymbolMap,
                 timeout_s: float) -> None:
        self.ams_net_id = ams_net_id
        self.ip_address = ip_address
        self.tcp_port = tcp_port
        self.ams_port = ams_port
        self.symbols = symbols
        self.timeout_ms = max(1, int(round(timeout_s * 1000)))
        self._state = symbols.entries("state")
        self._state_names = [e.symbol for _k, e in self._state]
        self._command = dict(symbols.entries("command"))
        self._plc: Any = None
        self.requests = 0
        quiet_adslib()

    @property
    def where(self) -> str:
        return f"AMS Net ID {self.ams_net_id} port {self.ams_port} at {self.ip_address}:{self.tcp_port}"

    @property
    def is_open(self) -> bool:
        return self._plc is not None

    def open(self) -> None:
        """Connect and check the PLC and every symbol (module docstring). Raises LinkError."""
        self.close()
        host = self.ip_address if self.tcp_port == ADS_TCP_PORT else f"{self.ip_address}:{self.tcp_port}"
        plc = pyads.Connection(self.ams_net_id, self.ams_port, host)
        try:
            plc.open()
            plc.set_timeout(self.timeout_ms)
            ads_state, _device_state = plc.read_state()
        except (pyads.ADSError, OSError, RuntimeError, ValueError) as exc:
            self._close(plc)
            raise LinkError(f"no PLC answers as {self.where}: {_text(exc)}") from None
        if ads_state != ADSSTATE_RUN:
            self._close(plc)
            raise LinkError(f"the PLC at {self.where} is in ADS state "
                            f"{ADS_STATE_NAMES.get(ads_state, ads_state)}, not RUN")
        cache: dict[str, Any] = {}
        for group in ("state", "command"):
            for key, entry in self.symbols.entries(group):
                try:
                    info = pyads_ex.adsGetSymbolInfo(plc._port, plc._adr, entry.symbol)
                except pyads.ADSError as exc:
                    self._close(plc)
                    if getattr(exc, "err_code", None) == 1808:  # ADSERR_DEVICE_SYMBOLNOTFOUND
                        raise SymbolError(f"symbol {entry.symbol} ({group}.{key} of the symbol map) does not exist "
                                          f"in the PLC at {self.where}") from None
                    raise LinkError(f"reading the symbol information of {entry.symbol} from {self.where}: "
                                    f"{_text(exc)}") from None
                plc_type = info.symbol_type.strip().upper()
                if plc_type != entry.type:
                    self._close(plc)
                    raise SymbolError(f"symbol {entry.symbol} ({group}.{key} of the symbol map) is {plc_type} in the "
                                      f"PLC, the symbol map says {entry.type}")
                cache[entry.symbol] = info
        plc._symbol_info_cache.update(cache)
        self._plc = plc

    def read_state(self) -> PlcState:
        """One ADS sum-read of every state symbol. Raises LinkError."""
        try:
            values = self._plc.read_list_by_name(self._state_names)
        except (pyads.ADSError, OSError, RuntimeError, AttributeError) as exc:
            raise LinkError(f"reading the state from {self.where}: {_text(exc)}") from None
        self.requests += 1
        out = {}
        for key, entry in self._state:
            raw = values.get(entry.symbol)
            if isinstance(raw, str) or raw is None:  # pyads puts a symbol's ADS error text there
                raise LinkError(f"reading {entry.symbol} from {self.where}: {raw}")
            out[key] = _to_si(entry, raw)
        return PlcState(**out)

    def write_command(self, velocity_rad_s: float, heartbeat: int, enable: bool, reset_fault: bool) -> None:
        """One ADS sum-write of the command and the heartbeat. Raises LinkError."""
        c = self._command
        data = {c["motor_velocity"].symbol: _to_plc(c["motor_velocity"], velocity_rad_s),
                c["heartbeat"].symbol: _to_plc(c["heartbeat"], heartbeat),
                c["enable"].symbol: bool(enable),
                c["reset_fault"].symbol: bool(reset_fault)}
        try:
            result = self._plc.write_list_by_name(data)
        except (pyads.ADSError, OSError, RuntimeError, AttributeError, struct_error) as exc:
            raise LinkError(f"writing the command to {self.where}: {_text(exc)}") from None
        self.requests += 1
        bad = [f"{name}: {text}" for name, text in result.items() if text != "no error"]
        if bad:
            raise LinkError(f"writing the command to {self.where}: {'; '.join(bad)}")

    def close(self) -> None:
        if self._plc is not None:
            self._close(self._plc)
            self._plc = None

    @staticmethod
    def _close(plc: Any) -> None:
        try:
            plc.close()
        except (pyads.ADSError, OSError, RuntimeError):
            pass
        try:  # an open() that failed half-way left its route behind: a reconnect would be refused
            pyads_ex.adsDelRoute(plc._adr.netIdStruct())
        except (pyads.ADSError, OSError, RuntimeError, AttributeError):
            pass


def _text(exc: BaseException) -> str:
    text = str(exc).strip().replace("ADSError: ", "")
    return text.splitlines()[0] if text else type(exc).__name__

"""The bridge's ADS client: one sum-read of the state and one sum-write of the command per cycle.

Built on pyads (the ADS library it ships; a TwinCAT PLC or ``plc_emulator`` on the other end). At
:meth:`AdsLink.open` the link checks, before anything is written: the PLC answers at that address
and AMS Net ID, its ADS state is RUN, and every symbol of the symbol map exists with the PLC type
the map gives. Each failure is a :class:`LinkError` with one line saying what and where
(:class:`SymbolError` for a symbol). Afterwards :meth:`read_state` and :meth:`write_command`
raise :class:`LinkError` for a failed request (connection lost, timeout, an ADS error).

The two requests of a cycle are the bridge's whole budget at 1 kHz, so they are built once, at
:meth:`AdsLink.open`, from the symbols' index group, offset and size: the sum-read request (the
(group, offset, size) list), the sum-write request (the list, then the values at fixed offsets)
and one precompiled ``struct`` each for the values; a cycle packs the command into the write
buffer, calls the ADS library's ``AdsSyncReadWriteReqEx2`` (the call pyads's
``read_list_by_name``/``write_list_by_name`` end in) with those buffers, and unpacks the answer in
one ``unpack_from``: no symbol lookups, dicts or ctypes objects per cycle.

The ADS library logs to stderr by itself ("Socket(): connect failed"...); the link switches that
logger off (:func:`quiet_adslib`): the bridge reports every link problem itself, once.
"""

from __future__ import annotations

import ctypes
import struct
from dataclasses import dataclass
from typing import Any

import pyads
from pyads import pyads_ex

from .symbol_map import FLOAT_TYPES, STRUCT_FORMATS, SymbolEntry, SymbolMap

ADS_TCP_PORT = 48898  # the ADS/AMS TCP port of a TwinCAT router
ADSSTATE_RUN = pyads.constants.ADSSTATE_RUN
ADSIGRP_SUMUP_READ = pyads.constants.ADSIGRP_SUMUP_READ
ADSIGRP_SUMUP_WRITE = pyads.constants.ADSIGRP_SUMUP_WRITE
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
    setpoint: float  # the velocity setpoint the drive held while this state was reached (the cycle before)
    setpoint_cycle: int  # the first PLC cycle of that setpoint


def _buffer(size: int) -> tuple[bytearray, Any]:
    """A bytearray and a ctypes array on its memory (what the ADS library reads or writes)."""
    buf = bytearray(size)
    return buf, (ctypes.c_ubyte * size).from_buffer(buf)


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
        self._call: Any = None
        self.cycle_modulus = 1 << (8 * struct.calcsize(STRUCT_FORMATS[symbols.state.cycle.type]))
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
        try:
            self._prepare(plc, cache)
        except SymbolError:
            self._close(plc)
            raise
        self._plc = plc

    def _prepare(self, plc: Any, infos: dict[str, Any]) -> None:
        """The cycle's two requests, built once (see the module docstring)."""
        def sub_requests(entries: list[SymbolEntry]) -> list[int]:
            out = []
            for e in entries:
                info = infos[e.symbol]
                size = struct.calcsize("<" + STRUCT_FORMATS[e.type])
                if info.size != size:
                    raise SymbolError(f"symbol {e.symbol} has {info.size} bytes in the PLC, a {e.type} has {size}")
                out += [info.iGroup, info.iOffs, info.size]
            return out

        state = [e for _k, e in self._state]
        n = len(state)
        self._read_request, read_request_c = _buffer(12 * n)
        struct.pack_into("<" + "III" * n, self._read_request, 0, *sub_requests(state))
        self._read_answer_format = struct.Struct("<" + "I" * n + "".join(STRUCT_FORMATS[e.type] for e in state))
        self._read_answer, read_answer_c = _buffer(self._read_answer_format.size)
        # physical = factor * plc value, None where the value is taken as it is
        self._read_factors = [None if e.type == "BOOL" or (e.scale == 1.0 and e.sign == 1) else e.factor
                              for e in state]
        command = [self._command[k] for k in ("motor_velocity", "heartbeat", "enable", "reset_fault")]
        m = len(command)
        self._write_values = struct.Struct("<" + "".join(STRUCT_FORMATS[e.type] for e in command))
        self._write_request, write_request_c = _buffer(12 * m + self._write_values.size)
        struct.pack_into("<" + "III" * m, self._write_request, 0, *sub_requests(command))
        self._write_offset = 12 * m
        self._write_answer, write_answer_c = _buffer(4 * m)
        v, hb = command[0], command[1]
        self._velocity_factor = None if (v.scale == 1.0 and v.sign == 1) else v.factor
        self._velocity_integer = v.type not in FLOAT_TYPES
        self._heartbeat_mask = (1 << (8 * struct.calcsize(STRUCT_FORMATS[hb.type]))) - 1
        self._heartbeat_signed = hb.type in ("DINT", "INT", "SINT")
        self._n_state, self._n_command = n, m
        bytes_read = ctypes.c_ulong()
        fn = pyads_ex._adsDLL.AdsSyncReadWriteReqEx2
        port, addr = plc._port, ctypes.pointer(plc._adr.amsAddrStruct())
        ulong = ctypes.c_ulong
        read_args = (port, addr, ulong(ADSIGRP_SUMUP_READ), ulong(n), ulong(len(self._read_answer)),
                     ctypes.pointer(read_answer_c), ulong(len(self._read_request)), ctypes.pointer(read_request_c),
                     ctypes.pointer(bytes_read))
        write_args = (port, addr, ulong(ADSIGRP_SUMUP_WRITE), ulong(m), ulong(len(self._write_answer)),
                      ctypes.pointer(write_answer_c), ulong(len(self._write_request)),
                      ctypes.pointer(write_request_c), ctypes.pointer(bytes_read))
        self._buffers_c = (read_request_c, read_answer_c, write_request_c, write_answer_c)  # kept alive
        self._bytes_read = bytes_read
        self._read_args, self._write_args, self._call = read_args, write_args, fn

    def read_state(self) -> PlcState:
        """One ADS sum-read of every state symbol. Raises LinkError."""
        if self._call is None:
            raise LinkError(f"reading the state from {self.where}: not connected")
        err = self._call(*self._read_args)
        if err:
            raise LinkError(f"reading the state from {self.where}: {_text(pyads.ADSError(err))}")
        if self._bytes_read.value != len(self._read_answer):
            raise LinkError(f"reading the state from {self.where}: {self._bytes_read.value} bytes in the answer, "
                            f"{len(self._read_answer)} expected")
        self.requests += 1
        values = self._read_answer_format.unpack_from(self._read_answer)
        n = self._n_state
        for i in range(n):
            if values[i]:  # a symbol's own ADS error code
                name = self._state_names[i]
                raise LinkError(f"reading {name} from {self.where}: {_text(pyads.ADSError(values[i]))}")
        out = list(values[n:])
        for i, f in enumerate(self._read_factors):
            if f is not None:
                out[i] = f * out[i]
        return PlcState(*out)

    def write_command(self, velocity_rad_s: float, heartbeat: int, enable: bool, reset_fault: bool) -> None:
        """One ADS sum-write of the command and the heartbeat. Raises LinkError."""
        if self._call is None:
            raise LinkError(f"writing the command to {self.where}: not connected")
        v = velocity_rad_s if self._velocity_factor is None else velocity_rad_s / self._velocity_factor
        hb = heartbeat & self._heartbeat_mask
        if self._heartbeat_signed and hb > self._heartbeat_mask >> 1:
            hb -= self._heartbeat_mask + 1
        try:
            if self._velocity_integer:
                v = int(round(v))
            self._write_values.pack_into(self._write_request, self._write_offset, v, hb, bool(enable),
                                         bool(reset_fault))
        except (struct.error, ValueError, OverflowError) as exc:  # a value the PLC type cannot hold
            raise LinkError(f"writing the command to {self.where}: {velocity_rad_s!r} rad/s does not fit "
                            f"the PLC type: {exc}") from None
        err = self._call(*self._write_args)
        if err:
            raise LinkError(f"writing the command to {self.where}: {_text(pyads.ADSError(err))}")
        self.requests += 1
        codes = struct.unpack_from("<" + "I" * self._n_command, self._write_answer)
        if any(codes):
            names = [e.symbol for e in (self._command[k] for k in ("motor_velocity", "heartbeat", "enable",
                                                                    "reset_fault"))]
            bad = [f"{name}: {_text(pyads.ADSError(c))}" for name, c in zip(names, codes, strict=True) if c]
            raise LinkError(f"writing the command to {self.where}: {'; '.join(bad)}")

    def close(self) -> None:
        self._call = None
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

"""Which ADS symbols of the PLC hold what: the symbol map (a YAML file, no code to change per lab).

Every entry names the symbol, its PLC type, a scale, a sign and the unit of the PLC value:
``physical = sign * scale * plc_value`` for the state the bridge reads, and
``plc_value = physical / (sign * scale)`` for the command it writes (booleans and counters are
taken as they are). The default (``jlo_hw/config/symbol_map.yaml``, equal to these defaults,
tested) is the template's GVL (``jlo_hw/plc/GVL_JLO.st``): SI units, scale 1, sign +1. A lab whose
PLC counts encoder ticks or mNm maps them here, e.g. ``scale: 0.0015339808`` (2 pi / 4096 rad per
tick). Pure: no rclpy, no pyads.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from jlo_msgs_py.config import ParameterError, load, param

DEFAULT_SYMBOL_MAP = Path(__file__).resolve().parent / "config" / "symbol_map.yaml"

#: PLC (IEC 61131-3) types a symbol may have, and whether each is a number, a counter or a flag.
PLC_TYPES = ("LREAL", "REAL", "DINT", "UDINT", "INT", "UINT", "SINT", "USINT", "BOOL")
FLOAT_TYPES = ("LREAL", "REAL")
INTEGER_TYPES = ("DINT", "UDINT", "INT", "UINT", "SINT", "USINT")


NUMBER_TYPES = FLOAT_TYPES + INTEGER_TYPES
#: the little-endian ``struct`` format of each PLC type (as ADS transfers it).
STRUCT_FORMATS = {"LREAL": "d", "REAL": "f", "DINT": "i", "UDINT": "I", "INT": "h", "UINT": "H", "SINT": "b",
                  "USINT": "B", "BOOL": "?"}


def _entry(symbol: str, plc_type: str, unit: str) -> Any:
    return field(default_factory=lambda: SymbolEntry(symbol, plc_type, 1.0, 1, unit))


@dataclass(frozen=True)
class SymbolEntry:
    """One ADS symbol: its name in the PLC, its PLC type, scale and sign to SI, and the PLC's unit."""

    symbol: str = param("", doc="the ADS symbol name (e.g. GVL_JLO.stState.fMotorPosition)")
    type: str = param("LREAL", choices=PLC_TYPES, doc="the symbol's PLC type")
    scale: float = param(1.0, doc="SI value per PLC unit (physical = sign * scale * plc value)")
    sign: int = param(1, choices=(1, -1), doc="+1 or -1: the PLC's positive direction against the contract's")
    unit: str = param("", doc="unit of the PLC value (documentation)")

    @property
    def factor(self) -> float:
        return self.sign * self.scale


@dataclass(frozen=True)
class StateSymbols:
    """The state the bridge sum-reads every cycle."""

    cycle: SymbolEntry = _entry("GVL_JLO.stState.nCycle", "UDINT", "1")
    motor_position: SymbolEntry = _entry("GVL_JLO.stState.fMotorPosition", "LREAL", "rad")
    motor_velocity: SymbolEntry = _entry("GVL_JLO.stState.fMotorVelocity", "LREAL", "rad/s")
    ankle_position: SymbolEntry = _entry("GVL_JLO.stState.fAnklePosition", "LREAL", "rad")
    ankle_velocity: SymbolEntry = _entry("GVL_JLO.stState.fAnkleVelocity", "LREAL", "rad/s")
    motor_torque: SymbolEntry = _entry("GVL_JLO.stState.fMotorTorque", "LREAL", "N m")
    spring_torque: SymbolEntry = _entry("GVL_JLO.stState.fSpringTorque", "LREAL", "N m")
    enabled: SymbolEntry = _entry("GVL_JLO.stState.bEnabled", "BOOL", "")
    fault: SymbolEntry = _entry("GVL_JLO.stState.bFault", "BOOL", "")
    fault_code: SymbolEntry = _entry("GVL_JLO.stState.nFaultCode", "UDINT", "")
    quick_stop: SymbolEntry = _entry("GVL_JLO.stState.bQuickStop", "BOOL", "")
    setpoint: SymbolEntry = _entry("GVL_JLO.stState.fSetpoint", "LREAL", "rad/s")
    setpoint_cycle: SymbolEntry = _entry("GVL_JLO.stState.nSetpointCycle", "UDINT", "1")


@dataclass(frozen=True)
class CommandSymbols:
    """The command the bridge sum-writes every cycle."""

    motor_velocity: SymbolEntry = _entry("GVL_JLO.stCommand.fMotorVelocity", "LREAL", "rad/s")
    heartbeat: SymbolEntry = _entry("GVL_JLO.stCommand.nHeartbeat", "UDINT", "1")
    enable: SymbolEntry = _entry("GVL_JLO.stCommand.bEnable", "BOOL", "")
    reset_fault: SymbolEntry = _entry("GVL_JLO.stCommand.bResetFault", "BOOL", "")


#: the PLC types each entry may have (flags BOOL, counters integers, values any number type).
KINDS: dict[str, tuple[str, ...]] = {
    **{f"state.{k}": NUMBER_TYPES for k in ("motor_position", "motor_velocity", "ankle_position", "ankle_velocity",
                                            "motor_torque", "spring_torque", "setpoint")},
    "state.cycle": INTEGER_TYPES, "state.fault_code": INTEGER_TYPES, "state.setpoint_cycle": INTEGER_TYPES,
    **{f"state.{k}": ("BOOL",) for k in ("enabled", "fault", "quick_stop")},
    "command.motor_velocity": NUMBER_TYPES, "command.heartbeat": INTEGER_TYPES,
    "command.enable": ("BOOL",), "command.reset_fault": ("BOOL",),
}


@dataclass(frozen=True)
class SymbolMap:
    """The whole map: ``state.*`` and ``command.*`` (see the module docstring)."""

    state: StateSymbols = field(default_factory=StateSymbols)
    command: CommandSymbols = field(default_factory=CommandSymbols)

    def validate(self) -> None:
        seen: dict[str, str] = {}
        for group in ("state", "command"):
            for f in fields(getattr(self, group)):
                e: SymbolEntry = getattr(getattr(self, group), f.name)
                where = f"{group}.{f.name}"
                kinds = KINDS[where]
                if not e.symbol:
                    raise ParameterError(f"symbol map entry '{where}.symbol' is empty")
                if e.type not in kinds:
                    raise ParameterError(f"symbol map entry '{where}.type' = {e.type!r} cannot hold it: one of "
                                         f"{', '.join(kinds)}")
                if e.sign not in (1, -1):
                    raise ParameterError(f"symbol map entry '{where}.sign' = {e.sign!r} must be 1 or -1")
                if e.scale == 0.0:
                    raise ParameterError(f"symbol map entry '{where}.scale' must not be 0")
                if e.symbol in seen:
                    raise ParameterError(f"symbol {e.symbol} is mapped twice ('{seen[e.symbol]}' and '{where}')")
                seen[e.symbol] = where

    def entries(self, group: str) -> list[tuple[str, SymbolEntry]]:
        """(key, entry) of ``state`` or ``command``, in the contract's order."""
        g = getattr(self, group)
        return [(f.name, getattr(g, f.name)) for f in fields(g)]


def load_symbol_map(path: str | Path | None = None) -> SymbolMap:
    """The symbol map from ``path`` (the default file when None or ''), on top of the defaults.
    Raises :class:`ParameterError` naming the entry."""
    source = Path(path) if path else DEFAULT_SYMBOL_MAP
    try:
        return load(SymbolMap, source)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {str(exc).replace('parameter ', 'entry ', 1)}") from None

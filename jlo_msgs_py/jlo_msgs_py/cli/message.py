"""Messages from YAML and to CSV as ros2cli does it (``ros2 topic pub`` values, ``echo --csv``,
``echo --field``), for machines without rosidl_runtime_py. Same rules as rosidl_runtime_py's
``set_message_fields`` / ``message_to_csv`` (Jazzy), written for this front:

* a mapping fills the named fields; a nested message takes a mapping, a sequence of messages a
  list of mappings; numbers convert to the field's type (``1`` for a double is ``1.0``);
* ``header: auto`` (a std_msgs/Header field) and ``stamp: now`` (a builtin_interfaces/Time field)
  become the current time at every publish (the returned setters);
* CSV: every leaf value in field order, comma-separated, nested messages and arrays flattened.
"""

from __future__ import annotations

import array
import importlib
from collections.abc import Callable
from typing import Any

from .common import CliError


def _nested_class(slot_type: Any) -> type | None:
    """The message class of a sequence/array's element type, if it is a message."""
    value_type = getattr(slot_type, "value_type", None)
    names = getattr(value_type, "namespaces", None)
    if value_type is None or names is None:
        return None
    module = importlib.import_module(".".join(names))
    return getattr(module, value_type.name)


def fill_message(msg: Any, values: Any, *, now_setters: list[Callable[[Any], None]] | None = None) -> list[Any]:
    """Set the fields of ``msg`` from the YAML mapping ``values``; returns the setters of the
    ``auto``/``now`` time fields. Raises CliError naming the field on a bad value."""
    setters: list[Any] = [] if now_setters is None else now_setters
    if values is None:
        return setters
    if not isinstance(values, dict):
        raise CliError(f"'{values}' must be a mapping of field names (YAML), e.g. 'data: hello'")
    slot_types = dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True))
    for name, given in values.items():
        if name not in slot_types:
            raise CliError(f"{type(msg).__name__} has no field '{name}' "
                           f"(fields: {', '.join(slot_types)})")
        current = getattr(msg, name)
        cls = type(current)
        qualified = f"{cls.__module__}.{cls.__name__}"
        try:
            if qualified == "std_msgs.msg._header.Header" and given == "auto":
                setters.append(lambda stamp, h=current: setattr(h, "stamp", stamp))
                continue
            if qualified == "builtin_interfaces.msg._time.Time" and given == "now":
                setters.append(lambda stamp, m=msg, n=name: setattr(m, n, stamp))
                continue
            if hasattr(current, "get_fields_and_field_types"):  # a nested message
                value = cls()
                fill_message(value, given, now_setters=setters)
            elif isinstance(current, array.array):
                value = array.array(current.typecode, given)
            elif cls.__name__ == "ndarray":
                value = type(current)(len(given), dtype=current.dtype)
                value[:] = given
            elif isinstance(current, list) and (elem := _nested_class(slot_types[name])) is not None:
                value = []
                for item in given:
                    sub = elem()
                    fill_message(sub, item, now_setters=setters)
                    value.append(sub)
            elif isinstance(current, bool) and not isinstance(given, bool):
                raise TypeError(f"expected true or false, got {given!r}")
            else:
                value = given if type(given) is cls else cls(given)
            setattr(msg, name, value)
        except CliError:
            raise
        except (TypeError, ValueError, AssertionError, AttributeError) as exc:
            raise CliError(f"Failed to populate field '{name}': {exc}") from None
    return setters


def select_field(msg: Any, field: str) -> Any:
    """``--field pose.position``: the sub-field of ``msg`` (ros2cli's dotted selection)."""
    parts = [p for p in field.split(".") if p]
    if not parts:
        raise CliError(f"Invalid field value '{field}'")
    value = msg
    for p in parts:
        if not hasattr(value, "get_fields_and_field_types") or p not in value.get_fields_and_field_types():
            raise CliError(f"Invalid field '{field}': {type(value).__name__} has no field '{p}'")
        value = getattr(value, p)
    return value


def is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def message_to_csv(msg: Any) -> str:
    """All leaf values of ``msg`` in field order, comma-separated (ros2cli's ``--csv``)."""
    def text(value: Any) -> str:
        if isinstance(value, (list, tuple, array.array)) or type(value).__name__ == "ndarray":
            return ",".join(text(v) for v in value)
        if is_message(value):
            return message_to_csv(value)
        return str(value)

    return ",".join(text(getattr(msg, f)) for f in msg.get_fields_and_field_types())

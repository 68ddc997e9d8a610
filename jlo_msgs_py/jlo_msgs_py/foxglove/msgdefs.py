"""``ros2msg`` schemas for the Foxglove WebSocket protocol, from the installed ``.msg``/``.srv`` files.

A channel's schema is what ``foxglove_bridge`` sends: the message's own ``.msg`` text, then each
message type it depends on (recursively, each once, in the order first met), every one preceded by
a line of 80 ``=`` and ``MSG: pkg/Name``::

    std_msgs/Header header
    string[] name
    ...
    ================================================================================
    MSG: std_msgs/Header
    builtin_interfaces/Time stamp
    ...

The texts are the ``.msg`` files the ROS wheels install under ``<prefix>/share/<pkg>/msg/`` (the
prefixes of ``AMENT_PREFIX_PATH``, then the running Python's prefix), comments included, as
rosidl and the ament index provide them: what the graph's own type support was generated from.
A service's request and response schemas (``pkg/srv/Name_Request`` / ``_Response``) are the two
halves of its ``.srv`` file, each with its own dependencies. Pure Python: no rclpy.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

SEPARATOR = "=" * 80
# rosidl's primitive types (and the ROS 1 aliases it still accepts).
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring", "time", "duration"})


class DefinitionError(LookupError):
    """No installed definition for a type (or one of its dependencies)."""


def share_dirs() -> list[Path]:
    """``share`` folders to search: AMENT_PREFIX_PATH first, then the running Python's prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return [p / "share" for p in prefixes]


def split_type(name: str, kind: str) -> tuple[str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> (pkg, Name); anything else is a DefinitionError."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] == kind and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise DefinitionError(f"{name!r} is not a {kind} type name (pkg/{kind}/Name)")


@functools.lru_cache(maxsize=256)
def _read(pkg: str, kind: str, name: str) -> str:
    for share in share_dirs():
        f = share / pkg / kind / f"{name}.{kind}"
        if f.is_file():
            return f.read_text()
    raise DefinitionError(f"no {pkg}/{kind}/{name}.{kind} under {', '.join(str(s) for s in share_dirs())}")


_FIELD = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+[A-Za-z]")


def field_types(text: str, pkg: str) -> list[str]:
    """The message types (``pkg/Name``) that the fields of a ``.msg`` text refer to, in order
    (primitives left out, and so every constant: rosidl allows constants of primitive types only;
    a bare ``Name`` is of the same package)."""
    out = []
    for line in text.splitlines():
        m = _FIELD.match(line.split("#", 1)[0])
        if m is None or m.group(1) in PRIMITIVES:
            continue
        tp = m.group(1)
        if "/" in tp:
            p, n = split_type(tp, "msg")
            out.append(f"{p}/{n}")
        else:
            out.append(f"{pkg}/{tp}")
    return out


def _with_dependencies(text: str, pkg: str) -> str:
    out = [text.rstrip("\n")]
    seen: set[str] = set()
    todo = field_types(text, pkg)
    order: list[str] = []
    while todo:  # depth first, each type once, in the order first met (foxglove_bridge's order)
        t = todo.pop(0)
        if t in seen:
            continue
        seen.add(t)
        order.append(t)
        p, n = t.split("/")
        todo = field_types(_read(p, "msg", n), p) + todo
    for t in order:
        p, n = t.split("/")
        out += [SEPARATOR, f"MSG: {t}", _read(p, "msg", n).rstrip("\n")]
    return "\n".join(out) + "\n"


def message_definition(msgtype: str) -> str:
    """The full ``ros2msg`` definition of ``pkg/msg/Name`` (see the module docstring)."""
    pkg, name = split_type(msgtype, "msg")
    return _with_dependencies(_read(pkg, "msg", name), pkg)


def service_definitions(srvtype: str) -> tuple[str, str]:
    """(request, response) ``ros2msg`` definitions of ``pkg/srv/Name``, each with its dependencies."""
    pkg, name = split_type(srvtype, "srv")
    text = _read(pkg, "srv", name)
    parts = re.split(r"^---\s*$", text, maxsplit=1, flags=re.M)
    if len(parts) != 2:
        raise DefinitionError(f"{pkg}/srv/{name}.srv has no '---' line between request and response")
    return _with_dependencies(parts[0], pkg), _with_dependencies(parts[1], pkg)

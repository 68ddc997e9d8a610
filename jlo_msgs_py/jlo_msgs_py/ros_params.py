"""The parameter dataclasses as ROS 2 parameters. Imports rclpy: for nodes only.

* :func:`take_overrides` reads a node's overrides (``--params-file``, ``-p``, the constructor's
  ``parameter_overrides``) through rclpy's public API: the node is built with
  ``automatically_declare_parameters_from_overrides=True`` (see :data:`NODE_KWARGS`), so every
  override is a declared parameter; they are read with ``get_parameters_by_prefix`` and
  undeclared again, to be declared with their validated value and a real descriptor.
* Entries under ``/**`` (or another section whose last token is a wildcard, ``/left/*``) of a
  shared params file that the node does not know are a warning for that node, not a start-up
  failure; node-specific sections (``/plant``, ``/**/plant``) and ``-p`` stay strict (the
  dataclass loader names the unknown parameter).
* A section keyed by the node's name without its namespace (``plant:`` for ``/left/plant``) is one
  rcl does not apply: a warning names the file and the key to use (``/**/plant:``, as the shipped
  files are keyed), unless the same file has a section that does apply to the node.
* :func:`descriptor` builds a ``ParameterDescriptor`` with a real ``FloatingPointRange`` /
  ``IntegerRange`` from the schema's ``param(lo=, hi=)``, so rclpy itself refuses an out-of-range
  ``ros2 param set`` and ``ros2 param describe``/rqt show the range.

Open intervals: ``FloatingPointRange`` is always closed (and rclpy accepts values within a
relative 1e-6 of either end), so ``(0, inf)`` is declared as ``[0, inf]``. The project's own
validation (:mod:`jlo_msgs_py.config`, run on every set) stays the authority and refuses the end
point itself; ``additional_constraints`` states the exact interval. Integer ranges are exact
(an open end is moved by one). Lists carry their element range in ``additional_constraints`` only
(the range messages apply to scalar parameters).
"""

from __future__ import annotations

import array
import math
import os
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .config import FieldSpec, field_specs, flatten

# Parameters rclpy manages itself; they are not ours to validate.
ROS_MANAGED = ("use_sim_time", "start_type_description_service", "qos_overrides.")
# Keyword arguments every jlo node passes to rclpy's Node so that take_overrides can read overrides.
NODE_KWARGS = {"automatically_declare_parameters_from_overrides": True}
_INT64 = (-(2**63), 2**63 - 1)


def plain(value: Any) -> Any:
    """A ROS parameter value as plain Python (double arrays arrive as array.array)."""
    if isinstance(value, array.array):
        return list(value)
    return value


def ros_value(value: Any) -> Any:
    """A dataclass value as a ROS parameter value (tuples -> lists; number lists as doubles)."""
    if isinstance(value, tuple):
        if value and all(isinstance(v, str) for v in value):
            return list(value)
        if value and all(isinstance(v, bool) for v in value):
            return list(value)
        return [float(v) for v in value]
    return value


def descriptor(name: str, spec: FieldSpec, *, description: str = "", read_only: bool = False,
               dynamic_typing: bool = False) -> ParameterDescriptor:
    """The ParameterDescriptor of one schema field (ranges from ``param(lo=, hi=)``)."""
    d = ParameterDescriptor(name=name, description=description or spec.doc, read_only=read_only,
                            dynamic_typing=dynamic_typing)
    bounded = spec.lo is not None or spec.hi is not None
    exact = True
    if bounded and not spec.is_list and spec.kind is float:
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.lo is None else float(spec.lo),
            to_value=math.inf if spec.hi is None else float(spec.hi), step=0.0)]
        exact = not (spec.lo_open or spec.hi_open)
    elif bounded and not spec.is_list and spec.kind is int:
        lo = _INT64[0] if spec.lo is None else math.ceil(spec.lo)
        hi = _INT64[1] if spec.hi is None else math.floor(spec.hi)
        if spec.lo is not None and spec.lo_open and lo == spec.lo:
            lo += 1
        if spec.hi is not None and spec.hi_open and hi == spec.hi:
            hi -= 1
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    elif bounded:
        exact = False  # lists: the element range is checked by the node only
    if spec.choices is not None:
        d.additional_constraints = f"one of {', '.join(str(c) for c in spec.choices)}"
    elif bounded and spec.is_list:
        d.additional_constraints = f"each element in {spec.valid} (checked by the node)"
    elif bounded and not exact:
        d.additional_constraints = f"{spec.valid} (checked by the node; the range above is closed)"
    return d


def declare_schema(node: Any, obj: Any, prefix: str = "", *,
                   read_only: bool | Callable[[str], bool] = False, dynamic_typing: bool = False,
                   docs: Mapping[str, str] | None = None) -> list[str]:
    """Declare every leaf of the parameter dataclass ``obj`` (already validated) with its value and
    a descriptor from the schema. ``read_only``: for all, or per full name. Returns the names."""
    specs = field_specs(type(obj))
    names = []
    for name, value in flatten(obj).items():
        full = prefix + name
        ro = read_only(full) if callable(read_only) else read_only
        desc = descriptor(full, specs[name], description=(docs or {}).get(name, ""), read_only=ro,
                          dynamic_typing=dynamic_typing)
        if node.has_parameter(full):  # e.g. declared from an override: replace it
            node.undeclare_parameter(full)
        node.declare_parameter(full, ros_value(value), desc, ignore_override=True)
        names.append(full)
    return names


def take_overrides(node: Any, known: Iterable[str], argv: list[str] | None = None,
                   cli_args: list[str] | None = None) -> dict[str, Any]:
    """The node's overrides as a flat dotted mapping, read with rclpy's public API (the node was
    built with :data:`NODE_KWARGS`) and undeclared, except rclpy's own (:data:`ROS_MANAGED`).

    ``known``: the full names of the node's schema. An unknown name that only a wildcard section
    (``/**``) of a params file sets is logged as a warning and dropped; any other unknown name is
    returned, so the strict loader refuses it by name. ``argv``/``cli_args``: the global and the
    node's own ROS arguments (for the params files and ``-p`` names; default ``sys.argv``).
    """
    known = set(known)
    args = list(sys.argv if argv is None else argv) + list(cli_args or [])
    for warning in unapplied_sections(node.get_fully_qualified_name(), args):
        node.get_logger().warning(warning)
    found = {name: plain(p.value) for name, p in node.get_parameters_by_prefix("").items()
             if not name.startswith(ROS_MANAGED)}
    for name in found:
        node.undeclare_parameter(name)
    unknown = [n for n in found if n not in known]
    if unknown:
        fqn = node.get_fully_qualified_name()
        wildcard_only = _wildcard_only(fqn, args)
        for name in unknown:
            if name in wildcard_only:
                node.get_logger().warning(f"ignoring '{name}' from {wildcard_only[name]}: not a parameter of {fqn}")
                del found[name]
    return found


def ros_arguments(args: list[str]) -> tuple[list[str], list[str]]:
    """(params files, ``-p`` names) of the ``--ros-args`` sections of ``args``."""
    files: list[str] = []
    names: list[str] = []
    inside = False
    it = iter(args)
    for a in it:
        if a == "--ros-args":
            inside = True
        elif a == "--":
            inside = False
        elif inside and a == "--params-file":
            files.append(next(it, ""))
        elif inside and a in ("-p", "--param"):
            names.append(next(it, "").split(":=", 1)[0])
    return files, names


def rcl_args_error(exc: BaseException, args: list[str]) -> str:
    """The one-line text for rcl refusing ``args``: rcl's own first line, except for a
    ``--params-file`` that is missing or unreadable, which rcl reports as a YAML parser error
    ("Error opening YAML file, at .../parser.c:271"); that is named as what it is."""
    for path in ros_arguments(args)[0]:
        if not os.path.exists(path):
            return f"params file '{path}' does not exist"
        if not os.path.isfile(path) or not os.access(path, os.R_OK):
            return f"params file '{path}' is not a readable file"
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _section_matches(key: str, fqn: str) -> bool:
    """rcl's node-name match of a params-file section: ``*`` is one name token, ``**`` any number
    (also none); a key without a leading ``/`` is taken from the root."""
    parts = [p for p in key.strip("/").split("/") if p]
    pattern = "".join("(/[^/]+)*" if tok == "**" else "/" + re.escape(tok).replace(r"\*", "[^/]*")
                      for tok in parts)
    return re.fullmatch(pattern or "/", fqn) is not None


def _shared_section(key: str) -> bool:
    """A section for many nodes (``/**``, ``/left/*``): its last token is a wildcard, so it does not
    name the node; ``/**/plant`` names it and is node-specific."""
    return "*" in key.rstrip("/").rsplit("/", 1)[-1]


def _sections(path: str) -> list[tuple[str, Mapping[str, Any]]]:
    """(key, ros__parameters) of every node section of a params file; none if it cannot be read
    (rcl read it already and said so)."""
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError):
        return []
    if not isinstance(data, Mapping):
        return []
    return [(str(key), section["ros__parameters"]) for key, section in data.items()
            if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping)]


def unapplied_sections(fqn: str, args: list[str]) -> list[str]:
    """One warning per params-file section that names node ``fqn`` by its name but not its
    namespace (``plant:`` for ``/left/plant``), so rcl did not apply it, in a file holding no
    section that does apply to it. Sections naming another namespace (``/right/plant``) are
    another node's and pass silently."""
    name = fqn.rsplit("/", 1)[-1]
    if fqn == "/" + name:
        return []
    warnings = []
    for path in ros_arguments(args)[0]:
        sections = _sections(path)
        if any(_section_matches(key, fqn) and not _shared_section(key) for key, _ in sections):
            continue
        for key, _ in sections:
            if not _shared_section(key) and _section_matches(key, "/" + name) and not _section_matches(key, fqn):
                warnings.append(f"params file {path}: section '{key}' is for /{name}, not this node {fqn}: "
                                f"rcl did not apply it (key it '/**/{name}:' to apply it in any namespace)")
    return warnings


def _flat_names(d: Mapping[str, Any], prefix: str = "") -> set[str]:
    out: set[str] = set()
    for k, v in d.items():
        if isinstance(v, Mapping):
            out |= _flat_names(v, f"{prefix}{k}.")
        else:
            out.add(f"{prefix}{k}")
    return out


def _wildcard_only(fqn: str, args: list[str]) -> dict[str, str]:
    """Names set for node ``fqn`` only by wildcard sections of its params files -> where."""
    files, p_names = ros_arguments(args)
    wild: dict[str, str] = {}
    specific = set(p_names)
    for path in files:
        for key, section in _sections(path):
            if not _section_matches(key, fqn):
                continue
            names = _flat_names(section)
            if _shared_section(key):
                for n in names:
                    wild.setdefault(n, f"'{key}' in {path}")
            else:
                specific |= names
    return {n: where for n, where in wild.items() if n not in specific}


def schema_names(cls: type, prefix: str = "") -> set[str]:
    """Full ROS names of the leaves of the parameter dataclass ``cls`` (for :func:`take_overrides`)."""
    return {prefix + name for name in field_specs(cls)}

"""Typed parameter dataclasses loaded from YAML, validated on load.

One source of truth for parameters: every package describes its parameters as (nested) frozen
dataclasses whose fields carry their valid range in ``metadata`` (see :func:`param`). This module
loads them from

* a plain nested mapping / YAML file (``motor: {acceleration_limit_rad_s2: 24678.0}``), or
* a ROS 2 parameter file (``<node>: {ros__parameters: {...}}``, nested or dotted keys), or
* flat dotted overrides (``{"motor.acceleration_limit_rad_s2": 2e4}``) as ROS ``-p`` gives them,

and refuses bad input with a :class:`ParameterError` that names the parameter, its value and its
valid range. It never imports rclpy, so the pure cores use it too.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter is unknown, of the wrong type or outside its valid range."""


def param(
    default: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    choices: tuple[Any, ...] | None = None,
    doc: str = "",
) -> Any:
    """A dataclass field with a valid range ``[lo, hi]`` (open ends with ``lo_open``/``hi_open``)
    or a set of ``choices``. Lists and tuples are checked element-wise."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices, "doc": doc}
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def describe_range(f: dataclasses.Field) -> str:
    m = f.metadata
    if m.get("choices") is not None:
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    lo, hi = m.get("lo"), m.get("hi")
    left = "(" if (lo is None or m.get("lo_open")) else "["
    right = ")" if (hi is None or m.get("hi_open")) else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def _check_number(name: str, value: float | int, f: dataclasses.Field) -> None:
    m = f.metadata
    if not math.isfinite(value):
        raise ParameterError(f"parameter '{name}' = {value!r} is not finite (valid range {describe_range(f)})")
    lo, hi = m.get("lo"), m.get("hi")
    bad = (
        (lo is not None and (value < lo or (m.get("lo_open") and value == lo)))
        or (hi is not None and (value > hi or (m.get("hi_open") and value == hi)))
    )
    if bad:
        raise ParameterError(f"parameter '{name}' = {value!r} is outside its valid range {describe_range(f)}")


def _coerce(name: str, value: Any, tp: Any, f: dataclasses.Field) -> Any:
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ParameterError(f"parameter group '{name}' must be a mapping, got {value!r}")
        return _build(tp, value, prefix=name + ".")
    if origin is tuple or tp is tuple:
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"parameter '{name}' = {value!r} must be a list")
        args = typing.get_args(tp)
        elem = args[0] if args else float
        out = tuple(_coerce(f"{name}[{i}]", v, elem, f) for i, v in enumerate(value))
        return out
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ParameterError(f"parameter '{name}' = {value!r} must be true or false")
    if tp is float or tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            try:
                value = float(value) if tp is float else int(value)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"parameter '{name}' = {value!r} is not a number (valid range {describe_range(f)})"
                ) from None
        if tp is int and isinstance(value, float):
            if not value.is_integer():
                raise ParameterError(f"parameter '{name}' = {value!r} must be an integer")
            value = int(value)
        value = tp(value)
        _check_number(name, value, f)  # as typed, so an int is shown as one in the message
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{name}' = {value!r} must be a string")
        choices = f.metadata.get("choices")
        if choices is not None and value not in choices:
            raise ParameterError(f"parameter '{name}' = {value!r} is not valid: {describe_range(f)}")
        return value
    return value


def _build(cls: type[T], data: Mapping[str, Any], prefix: str = "") -> T:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for key in data:
        if key not in fields:
            raise ParameterError(
                f"unknown parameter '{prefix}{key}' (known in this group: {', '.join(sorted(fields))})"
            )
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _coerce(prefix + name, data[name], hints[name], f)
    obj = cls(**kwargs)
    # Defaults are validated too, so a bad default in code cannot hide.
    for name, f in fields.items():
        if name not in data and not dataclasses.is_dataclass(hints[name]):
            _coerce(prefix + name, getattr(obj, name), hints[name], f)
    post = getattr(obj, "validate", None)
    if callable(post):
        post()
    return obj


def nest_dotted(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"a.b": 1, "c": 2}`` -> ``{"a": {"b": 1}, "c": 2}``."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ParameterError(f"parameter '{key}' clashes with a non-group parameter '{p}'")
        if isinstance(value, Mapping):
            node.setdefault(parts[-1], {}).update(nest_dotted(value))
        else:
            node[parts[-1]] = value
    return out


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def strip_ros_params(data: Any, node_name: str | None = None) -> dict[str, Any]:
    """Accept either a plain mapping or a ROS 2 params file and return the plain mapping."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameter file must hold a mapping at the top level, got {type(data).__name__}")
    ros_sections = {k: v for k, v in data.items() if isinstance(v, Mapping) and "ros__parameters" in v}
    if not ros_sections:
        return nest_dotted(data)
    merged: dict[str, Any] = {}
    for key, section in ros_sections.items():
        name = key.strip("/").split("/")[-1]
        if key in ("/**", "**") or node_name is None or name == node_name:
            merged = merge(merged, nest_dotted(section["ros__parameters"]))
    return merged


def read_yaml(path: str | Path) -> Any:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {p}: {exc.strerror}") from None
    try:
        return yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        raise ParameterError(f"malformed YAML in {p}: {exc}") from None


def load(
    cls: type[T],
    *sources: str | Path | Mapping[str, Any] | None,
    node_name: str | None = None,
) -> T:
    """Build ``cls`` from YAML files and/or mappings, later sources overriding earlier ones."""
    merged: dict[str, Any] = {}
    for src in sources:
        if src is None:
            continue
        data = read_yaml(src) if isinstance(src, (str, Path)) else src
        merged = merge(merged, strip_ros_params(data, node_name))
    return _build(cls, merged)


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested plain mapping of a parameter dataclass (tuples become lists, YAML friendly)."""
    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [conv(x) for x in v]
        return v
    return conv(obj)


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted names -> values, as ROS parameters (``motor.acceleration_limit_rad_s2``)."""
    out: dict[str, Any] = {}
    for k, v in to_dict(obj).items():
        _flatten_into(out, prefix + k, v)
    return out


def _flatten_into(out: dict[str, Any], key: str, v: Any) -> None:
    if isinstance(v, dict):
        for k2, v2 in v.items():
            _flatten_into(out, f"{key}.{k2}", v2)
    else:
        out[key] = v


def dump_ros_params(obj: Any, node_name: str) -> str:
    """A ROS 2 params file for ``obj`` (loadable by :func:`load` and ``--params-file``), keyed
    ``/**/<node_name>`` so that rcl applies it to a node of that name in any namespace."""
    return yaml.safe_dump({f"/**/{node_name}": {"ros__parameters": to_dict(obj)}}, sort_keys=False)


def field_docs(cls: type) -> dict[str, str]:
    """Dotted name -> 'doc (range)' for documentation and ``ros2 param describe``."""
    out: dict[str, str] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            for k, v in field_docs(tp).items():  # type: ignore[arg-type]
                out[f"{f.name}.{k}"] = v
        else:
            out[f.name] = f"{f.metadata.get('doc', '')} (valid: {describe_range(f)})"
    return out


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """One leaf parameter of a schema: its Python type (``float``, ``int``, ``bool``, ``str``; the
    element type for lists, ``is_list``), the range and choices of :func:`param`, and its doc."""

    kind: type
    is_list: bool
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    choices: tuple[Any, ...] | None
    doc: str
    valid: str  # describe_range() text, e.g. "(0.0, inf)"


def field_specs(cls: type) -> dict[str, FieldSpec]:
    """Dotted name -> :class:`FieldSpec` of every leaf of ``cls`` (the ROS parameter
    descriptors' ranges are generated from these, so the schema stays the one source of truth)."""
    out: dict[str, FieldSpec] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            for k, v in field_specs(tp).items():
                out[f"{f.name}.{k}"] = v
            continue
        is_list = typing.get_origin(tp) is tuple or tp is tuple
        if is_list:
            args = typing.get_args(tp)
            tp = args[0] if args else float
        m = f.metadata
        out[f.name] = FieldSpec(tp if isinstance(tp, type) else object, is_list, m.get("lo"), m.get("hi"),
                                bool(m.get("lo_open")), bool(m.get("hi_open")), m.get("choices"),
                                m.get("doc", ""), describe_range(f))
    return out

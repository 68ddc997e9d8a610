"""``ros2 interface list|show`` as ros2interface prints them (Jazzy), from the ament index.

``list``: the ``rosidl_interfaces`` resources of every prefix, grouped as ``Messages:``,
``Services:``, ``Actions:`` with four-space indented ``pkg/msg/Name`` rows. ``show``: the
definition file's lines, comments included; nested message types follow their field, indented one
tab per level, without their comments (``--all-comments`` keeps them, ``--no-comments`` drops all
comments and blank lines). Lines are classified with rosidl_adapter's parser, as ros2interface does.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .ament import prefixes
from .common import ArgumentParser, CliError

INDEX = Path("share") / "ament_index" / "resource_index"
_KINDS = (("Messages", "msg", (".idl", ".msg")), ("Services", "srv", (".idl", ".srv")),
          ("Actions", "action", (".idl", ".action")))


def interfaces() -> dict[str, tuple[Path, list[str]]]:
    """Package -> (its prefix, the lines of its rosidl_interfaces resource); first prefix wins."""
    out: dict[str, tuple[Path, list[str]]] = {}
    for prefix in prefixes():
        d = prefix / INDEX / "rosidl_interfaces"
        if d.is_dir():
            for res in sorted(d.iterdir()):
                if res.name not in out and (prefix / INDEX / "packages" / res.name).exists():
                    out[res.name] = (prefix, res.read_text().splitlines())
    return out


def _names(kind: str, suffixes: tuple[str, ...]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for pkg, (_prefix, lines) in interfaces().items():
        found = {ln.rsplit(".", 1)[0] for ln in lines
                 if "_" not in ln and ln.startswith(kind + "/") and any(ln.endswith(s) for s in suffixes)}
        if found:
            out[pkg] = sorted(found)
    return out


def print_list(kinds: list[str]) -> None:
    for title, kind, suffixes in _KINDS:
        if kinds and kind not in kinds:
            continue
        print(f"{title}:")
        names = _names(kind, suffixes)
        for pkg in sorted(names):
            for n in names[pkg]:
                print(f"    {pkg}/{n}")


def interface_path(type_name: str) -> Path:
    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise CliError(f"Invalid name '{type_name}'. Expected three parts separated by '/'")
    pkg, kind, name = parts
    found = interfaces().get(pkg)
    if found is None:
        raise CliError(f"Unknown package '{pkg}'")
    path = found[0] / "share" / pkg / kind / f"{name}.{kind}"
    if not path.is_file():
        raise CliError(f"Could not find the interface '{path}'")
    return path


def _classify(pkg: str, name: str, text: str) -> tuple[bool, str | None, str | None]:
    """(whole-line comment, trailing comment text, nested message type 'pkg/msg/T') of one line."""
    from rosidl_adapter.parser import (
        ACTION_REQUEST_RESPONSE_SEPARATOR,
        SERVICE_REQUEST_RESPONSE_SEPARATOR,
        parse_message_string,
    )

    if text in (SERVICE_REQUEST_RESPONSE_SEPARATOR, ACTION_REQUEST_RESPONSE_SEPARATOR):
        return False, None, None
    spec = parse_message_string(pkg_name=pkg, msg_name=name, message_string=text)
    if spec.annotations.get("comment") and not spec.fields and not spec.constants:
        return True, None, None
    item = spec.fields[0] if spec.fields else (spec.constants[0] if spec.constants else None)
    trailing = None
    if item is not None and item.annotations.get("comment"):
        trailing = item.annotations["comment"][0]
    nested = None
    if spec.fields and "/" in str(spec.fields[0].type):
        t = str(spec.fields[0].type)
        nested = (t[:t.find("[")] if spec.fields[0].type.is_array else t).replace("/", "/msg/")
    return False, trailing, nested


def show(type_name: str, comments: bool = True, nested_comments: bool = False, level: int = 0) -> None:
    pkg, _kind, name = type_name.split("/")
    for raw in interface_path(type_name).read_text().splitlines():
        text = raw.rstrip()
        is_comment, trailing, nested = _classify(pkg, name, text)
        if not comments:
            if not text or is_comment:
                continue
            if trailing is not None:
                text = text[:text.rfind("#", 0, text.find(trailing))].strip()  # the field without its comment
        print("\t" * level + text if text else "")
        if nested:
            show(nested, nested_comments, nested_comments, level + 1)


def main(argv: list[str]) -> int:
    p = ArgumentParser(prog="ros2 interface", description="Show information about ROS interfaces")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=ArgumentParser)
    pl = sub.add_parser("list", help="list all interface types available")
    pl.add_argument("-m", "--only-msgs", action="store_true", help="print out only the message types")
    pl.add_argument("-s", "--only-srvs", action="store_true", help="print out only the service types")
    pl.add_argument("-a", "--only-actions", action="store_true", help="print out only the action types")
    ps = sub.add_parser("show", help="output the interface definition")
    group = ps.add_mutually_exclusive_group()
    group.add_argument("--all-comments", action="store_true", help="show all comments, nested definitions' too")
    group.add_argument("--no-comments", action="store_true", help="show no comments or whitespace")
    ps.add_argument("type", help="e.g. sensor_msgs/msg/JointState; '-' reads it from stdin")
    args = p.parse_args(argv)
    if args.verb == "list":
        kinds = [k for flag, k in ((args.only_msgs, "msg"), (args.only_srvs, "srv"), (args.only_actions, "action"))
                 if flag]
        print_list(kinds)
        return 0
    type_name = sys.stdin.readline().strip() if args.type == "-" else args.type
    if not type_name:
        raise CliError("the passed value is empty")
    show(type_name, comments=not args.no_comments, nested_comments=args.all_comments)
    return 0

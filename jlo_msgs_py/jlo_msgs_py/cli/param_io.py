"""``ros2 param dump|load|describe`` with ros2param's syntax and output (Jazzy).

* ``dump NODE``: ``{/full/name: {ros__parameters: {...}}}`` as YAML, dotted names nested, keys
  sorted: the file loads back with ``--params-file`` (and ``ros2 param load``).
* ``load NODE FILE [--no-use-wildcard]``: every parameter of the file's sections (``/**`` too
  unless ``--no-use-wildcard``), read with rclpy's ``parameter_dict_from_yaml_file``, set one by
  one; ``Set parameter NAME successful`` on stdout, ``Set parameter NAME failed: REASON`` on stderr;
  exit 2 when the node refused one (ros2param exits 0).
* ``describe NODE NAME...``: ``Parameter name:``, ``Type:``, ``Description:``, ``Constraints:``
  (``Read only``, ``Min value``/``Max value``/``Step`` of the range, ``Additional constraints``).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .common import CliError, add_spin_time, call_service

TYPE_NAMES = {0: "not set", 1: "boolean", 2: "integer", 3: "double", 4: "string", 5: "byte array",
              6: "boolean array", 7: "integer array", 8: "double array", 9: "string array"}


def add_parsers(sub: Any) -> None:
    pd = sub.add_parser("dump", help="show all of the parameters of a node in a YAML file format")
    pd.add_argument("node_name", help="name of the ROS node")
    add_node_options(pd)
    pl = sub.add_parser("load", help="load a parameter file for a node")
    pl.add_argument("node_name", help="name of the ROS node")
    pl.add_argument("parameter_file", help="parameter file")
    pl.add_argument("--no-use-wildcard", action="store_true",
                    help="do not load parameters in the '/**' namespace into the node")
    add_node_options(pl)
    pr = sub.add_parser("describe", help="show descriptive information about declared parameters")
    pr.add_argument("node_name", help="name of the ROS node")
    pr.add_argument("parameter_names", nargs="+", help="names of the parameters")
    add_node_options(pr)


def add_node_options(p: argparse.ArgumentParser) -> None:
    """The options ros2param's verbs that address one node share: ``--include-hidden-nodes``,
    ``--timeout N`` (the wait for the node's parameter services is the longer of it and
    ``--spin-time``)."""
    p.add_argument("--include-hidden-nodes", action="store_true", help="consider hidden nodes as well")
    p.add_argument("--timeout", metavar="N", type=float, default=5.0,
                   help="wait for N seconds until the node becomes available (default %(default)s sec)")
    add_spin_time(p, 0.0)


def _insert(tree: dict[str, Any], dotted: str, value: Any) -> None:
    head, _, rest = dotted.partition(".")
    if rest:
        _insert(tree.setdefault(head, {}), rest, value)
    else:
        tree[dotted] = value


def dump(node: Any, node_name: str, client_for: Any) -> int:  # node_name: absolute
    import yaml
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    names = sorted(call_service(node, client_for(ListParameters, "list_parameters"),
                                ListParameters.Request()).result.names)
    values = call_service(node, client_for(GetParameters, "get_parameters"),
                          GetParameters.Request(names=names)).values
    params: dict[str, Any] = {}
    for name, value in zip(names, values, strict=True):
        _insert(params, name, parameter_value_to_python(value))
    print(yaml.dump({node_name: {"ros__parameters": params}}, default_flow_style=False))
    return 0


def load(node: Any, path: str, use_wildcard: bool, client_for: Any) -> int:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import parameter_dict_from_yaml_file

    try:
        parameters = list(parameter_dict_from_yaml_file(path, use_wildcard).values())
    except FileNotFoundError:
        raise CliError(f"cannot read parameter file {path}") from None
    except (RuntimeError, TypeError, ValueError, AttributeError) as exc:
        raise CliError(f"{path}: {exc}") from None
    res = call_service(node, client_for(SetParameters, "set_parameters"), SetParameters.Request(parameters=parameters))
    for prm, result in zip(parameters, res.results, strict=True):
        text = f"Set parameter {prm.name} {'successful' if result.successful else 'failed'}"
        text += f": {result.reason}" if result.reason else ""
        print(text, file=sys.stdout if result.successful else sys.stderr)
    return 0 if all(r.successful for r in res.results) else 2  # a refused value is bad input (ros2cli: 0)


def describe(node: Any, names: list[str], client_for: Any) -> int:
    from rcl_interfaces.srv import DescribeParameters

    res = call_service(node, client_for(DescribeParameters, "describe_parameters"),
                       DescribeParameters.Request(names=names))
    for d in res.descriptors:
        print("Parameter name:", d.name)
        print("  Type:", TYPE_NAMES.get(d.type, str(d.type)))
        if d.description:
            print("  Description:", d.description)
        print("  Constraints:")
        if d.read_only:
            print("    Read only: true")
        ranges = list(d.floating_point_range) + list(d.integer_range)
        if ranges:
            print("    Min value:", ranges[0].from_value)
            print("    Max value:", ranges[0].to_value)
            if ranges[0].step:
                print("    Step:", ranges[0].step)
        if d.additional_constraints:
            print("    Additional constraints:", d.additional_constraints)
    return 0


def main(node: Any, args: argparse.Namespace, client_for: Any) -> int:
    if args.verb == "dump":
        return dump(node, args.node_name if args.node_name.startswith("/") else "/" + args.node_name, client_for)
    if args.verb == "load":
        return load(node, args.parameter_file, not args.no_use_wildcard, client_for)
    return describe(node, args.parameter_names, client_for)

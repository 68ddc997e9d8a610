"""``ros2 param get|set|list|dump|load|describe`` through the node's rcl_interfaces parameter services
(``dump``/``load``/``describe``: :mod:`.param_io`).

Output as ros2param's (Jazzy). Exit codes: 0 on success (and for ``get`` of a declared parameter
without a value, ``Parameter not set.``); 2 for a user error, one line on stderr: a node or
parameter that is not there, and a value the node refuses (``Setting parameter failed: REASON``,
ros2param's line, where ros2param exits 0 and 1 for the others).
"""

from __future__ import annotations

import sys
from typing import Any

from . import param_io
from .common import ArgumentParser, CliError, add_spin_time, call_service, cli_node, discover, normalize_node_name


def _parser() -> ArgumentParser:
    p = ArgumentParser(prog="ros2 param", description="Various param related sub-commands")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=ArgumentParser)
    pg = sub.add_parser("get", help="get parameter")
    pg.add_argument("node_name")
    pg.add_argument("parameter_name")
    pg.add_argument("--hide-type", action="store_true", help="hide the type information")
    param_io.add_node_options(pg)
    ps = sub.add_parser("set", help="set parameter")
    ps.add_argument("node_name")
    ps.add_argument("parameter_name")
    ps.add_argument("value", help="value (YAML: 1, 2.5, true, abc, [1.0, 2.0])")
    param_io.add_node_options(ps)
    pl = sub.add_parser("list", help="output a list of available parameters")
    pl.add_argument("node_name", nargs="?")
    pl.add_argument("--param-prefixes", nargs="+", default=[])
    add_spin_time(pl)
    param_io.add_parsers(sub)
    return p


def _client(node: Any, srv_type: type, node_name: str, service: str, wait_s: float) -> Any:
    name = f"{node_name}/{service}"
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=wait_s):
        raise CliError(f"node '{node_name}' not found (no service {name})")
    return client


def value_text(value: Any, hide_type: bool = False) -> str:
    """ros2cli's rendering of an rcl_interfaces/ParameterValue."""
    from rcl_interfaces.msg import ParameterType as T

    table = {
        T.PARAMETER_BOOL: ("Boolean value is:", value.bool_value),
        T.PARAMETER_INTEGER: ("Integer value is:", value.integer_value),
        T.PARAMETER_DOUBLE: ("Double value is:", value.double_value),
        T.PARAMETER_STRING: ("String value is:", value.string_value),
        T.PARAMETER_BYTE_ARRAY: ("Byte values are:", value.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: ("Boolean values are:", value.bool_array_value),
        T.PARAMETER_INTEGER_ARRAY: ("Integer values are:", value.integer_array_value),
        T.PARAMETER_DOUBLE_ARRAY: ("Double values are:", value.double_array_value),
        T.PARAMETER_STRING_ARRAY: ("String values are:", value.string_array_value),
    }
    if value.type not in table:
        return "Parameter not set."
    label, v = table[value.type]
    return str(v) if hide_type else f"{label} {v}"


def parse_value(text: str) -> Any:
    """A command-line value as ros2cli reads it (YAML), as an rcl_interfaces/ParameterValue."""
    import yaml
    from rcl_interfaces.msg import ParameterType as T
    from rcl_interfaces.msg import ParameterValue

    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        v = text
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = T.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = T.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = T.PARAMETER_DOUBLE, v
    elif isinstance(v, list) and v and all(isinstance(x, bool) for x in v):
        pv.type, pv.bool_array_value = T.PARAMETER_BOOL_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        pv.type, pv.integer_array_value = T.PARAMETER_INTEGER_ARRAY, v
    elif isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        pv.type, pv.double_array_value = T.PARAMETER_DOUBLE_ARRAY, [float(x) for x in v]
    elif isinstance(v, list) and all(isinstance(x, str) for x in v):
        pv.type, pv.string_array_value = T.PARAMETER_STRING_ARRAY, v
    else:
        pv.type, pv.string_value = T.PARAMETER_STRING, text if v is None or not isinstance(v, str) else v
    return pv


def _list_names(node: Any, node_name: str, prefixes: list[str], wait_s: float) -> list[str]:
    from rcl_interfaces.srv import ListParameters

    client = _client(node, ListParameters, node_name, "list_parameters", wait_s)
    res = call_service(node, client, ListParameters.Request(prefixes=prefixes))
    return sorted(res.result.names)


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    with cli_node("ros2param") as node:
        if args.verb == "list":
            if args.node_name:
                for name in _list_names(node, normalize_node_name(args.node_name), args.param_prefixes,
                                        max(args.spin_time, 5.0)):
                    print(f"  {name}")
                return 0
            nodes = discover(node, args.spin_time, lambda: sorted(
                ns.rstrip("/") + "/" + n for n, ns in node.get_node_names_and_namespaces() if not n.startswith("_")))
            for full in nodes:
                try:
                    names = _list_names(node, full, args.param_prefixes, 0.5)
                except CliError:
                    continue  # a node without parameter services
                print(f"{full}:")
                for name in names:
                    print(f"  {name}")
            return 0
        node_name = normalize_node_name(args.node_name)
        wait_s = max(args.spin_time, args.timeout)
        if args.verb in ("dump", "load", "describe"):
            return param_io.main(node, args, lambda srv, service: _client(node, srv, node_name, service, wait_s))
        if args.verb == "get":
            from rcl_interfaces.srv import GetParameters

            client = _client(node, GetParameters, node_name, "get_parameters", wait_s)
            res = call_service(node, client, GetParameters.Request(names=[args.parameter_name]))
            if not res.values:
                raise CliError(f"parameter '{args.parameter_name}' not found on {node_name}")
            print(value_text(res.values[0], args.hide_type))  # "Parameter not set." too, as ros2param
            return 0
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        client = _client(node, SetParameters, node_name, "set_parameters", wait_s)
        request = SetParameters.Request(parameters=[Parameter(name=args.parameter_name,
                                                              value=parse_value(args.value))])
        res = call_service(node, client, request)  # setting the same value twice is harmless
        result = res.results[0]
        if result.successful:
            print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
            return 0
        # a refused value (out of range, read-only, wrong type, undeclared) is bad input
        print("Setting parameter failed" + (f": {result.reason}" if result.reason else ""), file=sys.stderr)
        return 2

"""``ros2 node list|info`` (``info``: :mod:`.node_info`)."""

from __future__ import annotations

from . import node_info
from .common import ArgumentParser, add_spin_time, cli_node, discover


def main(argv: list[str]) -> int:
    p = ArgumentParser(prog="ros2 node", description="Various node related sub-commands")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=ArgumentParser)
    pl = sub.add_parser("list", help="output a list of available nodes")
    pl.add_argument("-a", "--all", action="store_true", help="display all nodes even hidden ones")
    pl.add_argument("-c", "--count-nodes", action="store_true", help="only display the number of nodes")
    add_spin_time(pl)
    node_info.add_parser(sub)
    args = p.parse_args(argv)
    if args.verb == "info":
        return node_info.main(args)
    with cli_node("ros2node") as node:
        names = discover(node, args.spin_time, lambda: sorted(node.get_node_names_and_namespaces()))
    full = sorted({(ns.rstrip("/") + "/" + n) for n, ns in names})
    if not args.all:
        full = [n for n in full if not n.rsplit("/", 1)[-1].startswith("_")]
    if args.count_nodes:
        print(len(full))
    else:
        for n in full:
            print(n)
    return 0

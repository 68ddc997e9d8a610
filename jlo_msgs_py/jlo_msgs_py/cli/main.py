"""``ros2``: hands over to the real ros2cli when it is installed, else a small front with
ros2cli's argument syntax and output for ``run``, ``topic list|echo|hz|pub|info|type``,
``node list|info``, ``param get|set|list|dump|load|describe``, ``service list|type|call``,
``lifecycle get|set|list|nodes``, ``interface list|show``, ``pkg prefix|executables|list``,
``bag`` (delegated to :mod:`jlo_msgs_py.bag.cli` when present) and ``launch``
(:mod:`jlo_msgs_py.launchfile`).

User errors (unknown verb, missing package, malformed arguments, unknown node) print one line on
stderr and exit with code 2. SIGINT/SIGTERM end every verb at once with code 0 (``launch`` and
``bag`` after stopping their processes / closing their bag): :mod:`jlo_msgs_py.termination`,
installed before anything else is imported.
"""

from __future__ import annotations

import importlib
import importlib.util
import signal
import sys
from collections.abc import Callable

from .. import early_signals, termination

COMMANDS = {
    "run": ("jlo_msgs_py.cli.run", "run an executable of a package"),
    "topic": ("jlo_msgs_py.cli.topic", "list, echo, publish, inspect and measure the rate of topics"),
    "node": ("jlo_msgs_py.cli.node", "list and inspect nodes"),
    "param": ("jlo_msgs_py.cli.param", "get, set, list, describe, dump and load parameters of a node"),
    "service": ("jlo_msgs_py.cli.service", "list, inspect and call services (e.g. the drive's)"),
    "lifecycle": ("jlo_msgs_py.cli.lifecycle", "get and change the state of lifecycle nodes"),
    "pkg": ("jlo_msgs_py.cli.pkg", "package prefixes and executables (ament index)"),
    "interface": ("jlo_msgs_py.cli.interface", "list and show message/service/action definitions"),
    "bag": (None, "record, play and inspect bags (jlo_msgs_py.bag)"),
    "launch": ("jlo_msgs_py.cli.launch", "run an XML launch file (the subset the jlo launch files use)"),
}


def _real_ros2cli():
    if importlib.util.find_spec("ros2cli") is None:
        return None
    try:
        from ros2cli.cli import main as real_main
    except ImportError:
        return None
    return real_main


def _usage() -> str:
    lines = ["usage: ros2 <command> [options]", "", "commands:"]
    lines += [f"  {name:<10} {doc}" for name, (_, doc) in COMMANDS.items()]
    lines += ["", "This is jlo's small ros2 front (ros2cli is not installed); `ros2 <command> -h` for details."]
    return "\n".join(lines)


def _bag(argv: list[str]) -> int:
    if importlib.util.find_spec("jlo_msgs_py.bag") is None or \
            importlib.util.find_spec("jlo_msgs_py.bag.cli") is None:
        print("ros2 bag: bag support is missing (jlo_msgs_py.bag.cli is not installed)", file=sys.stderr)
        return 2
    module = importlib.import_module("jlo_msgs_py.bag.cli")
    return int(module.main(argv) or 0)


def main(argv: list[str] | None = None) -> int:
    """The genuine ros2cli when it is installed (:func:`_hand_over`); else the stack's signal layer
    first (code 0: every verb runs until it is stopped or done); for ``run`` the signals stay
    blocked if they are (early_signals), so that a signal before the exec is handled by the
    executable it execs, with that one's exit code."""
    if argv is None:
        real = _real_ros2cli()
        if real is not None:
            return _hand_over(real)
    words = sys.argv[1:] if argv is None else argv
    args = () if argv is None else (argv,)
    return termination.run_entry_point(_main, args, {}, termination.STOPPED,
                                       unblock=not (words and words[0] == "run"))


main.jlo_signal_layer = True  # type: ignore[attr-defined]  # checked by tests/test_signals.py


def _hand_over(real: Callable[[], int | None]) -> int:
    """Run the genuine ros2cli as its own ``ros2`` would: with the signals unblocked (the jlo
    launcher and early_signals block them for every jlo console script until its handlers are in
    place) and Python's own handlers, never this layer's. Its commands handle a signal
    themselves: ros2launch stops its processes (SIGINT, then SIGTERM) before it exits, rosbag2
    closes its bag. This layer would end the process at once: ros2launch exited with 0 within
    0.01 s of a SIGINT sent to it alone, and every process it had started ran on."""
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, early_signals.SIGNALS)  # a pending one arrives here
        return int(real() or 0)
    except KeyboardInterrupt:  # a SIGINT before ros2cli took over: nothing of it ran yet
        return 128 + signal.SIGINT


def _main(argv: list[str] | None = None) -> int:
    from .common import CliError

    if argv is None:
        argv = sys.argv[1:]
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    if verb not in COMMANDS:
        print(f"ros2: error: unknown command '{verb}' (known: {', '.join(COMMANDS)})", file=sys.stderr)
        return 2
    if verb == "bag":
        return _bag(rest)
    module = importlib.import_module(COMMANDS[verb][0])
    try:
        return int(module.main(rest) or 0)
    except CliError as exc:
        print(f"ros2 {verb}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `ros2 topic echo ... | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    raise SystemExit(main())

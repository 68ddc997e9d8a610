"""The project's commands as ros2cli extensions, for machines where the real ros2cli is installed.

ros2cli finds its commands as entry points of the ``ros2cli.command`` group and each command its
verbs in a group of its own (rosbag2 registers ``bag`` and the ``ros2bag.verb`` verbs so). This
package registers (setup.py):

* ``bag``: :class:`BagCommand`, its verbs ``record``, ``play``, ``info`` and ``reindex`` in the
  ``jlo_msgs_py.bag.verb`` group (:data:`jlo_msgs_py.bag.cli.VERBS`);
* ``launch``: :class:`LaunchCommand`, the launch front's XML subset.

Both serve only where no other package provides the command: when rosbag2's ``ros2bag`` or
ros2launch is installed too, the upstream command serves (ros2cli keeps one entry point per
name, whichever it meets last; ours then hands every call to the upstream one). ros2cli's own
commands (``topic``, ``node``, ``param``, ...) are not registered here: each of the front's verbs
is also one of theirs, so ros2cli's serve them. Without ros2cli, the front
(:mod:`jlo_msgs_py.cli.main`) serves everything, these classes unused.

The classes have ros2cli's extension interface (``NAME``, ``EXTENSION_POINT_VERSION``,
``add_arguments(parser, cli_name)``, ``main(*, parser, args)`` for a command and
``main(*, args)`` for a verb) without importing ros2cli, which calls them by that shape only.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from importlib import metadata
from typing import Any

COMMAND_GROUP = "ros2cli.command"
BAG_VERB_GROUP = "jlo_msgs_py.bag.verb"
OURS = "jlo_msgs_py."


def upstream_command(name: str) -> Any | None:
    """An instance of the ``name`` command another package registers with ros2cli, or None."""
    for ep in metadata.entry_points(group=COMMAND_GROUP, name=name):
        if ep.value.startswith(OURS):
            continue
        try:
            return ep.load()()
        except Exception:  # a broken upstream install: ours serves (ros2cli logs such a load failure itself)
            continue
    return None


class _Command:
    """A command this project serves unless an upstream package registers the same name."""

    NAME: str | None = None
    EXTENSION_POINT_VERSION = "0.1"
    COMMAND = ""

    def __init__(self) -> None:
        self._upstream = upstream_command(self.COMMAND)
        if self._upstream is not None:  # `ros2 --help` shows the upstream description
            self.__doc__ = self._upstream.__doc__

    def add_arguments(self, parser: argparse.ArgumentParser, cli_name: str, *, argv: list[str] | None = None) -> None:
        if self._upstream is not None:
            self._upstream.NAME = self.NAME
            kwargs = {"argv": argv} if "argv" in inspect.signature(self._upstream.add_arguments).parameters else {}
            self._upstream.add_arguments(parser, cli_name, **kwargs)
            return
        self._add_own_arguments(parser, cli_name, argv)

    def main(self, *, parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
        if self._upstream is not None:
            return int(self._upstream.main(parser=parser, args=args) or 0)
        return self._own_main(parser, args)

    def _add_own_arguments(self, parser: argparse.ArgumentParser, cli_name: str, argv: list[str] | None) -> None:
        raise NotImplementedError

    def _own_main(self, parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
        raise NotImplementedError


class BagCommand(_Command):
    """Record, play and inspect MCAP bags (jlo_msgs_py's recorder and player)."""

    COMMAND = "bag"

    def _add_own_arguments(self, parser: argparse.ArgumentParser, cli_name: str, argv: list[str] | None) -> None:
        from ros2cli.command import add_subparsers_on_demand  # only ros2cli calls this

        self._parser = parser
        add_subparsers_on_demand(parser, cli_name, "_verb", BAG_VERB_GROUP, required=False, argv=argv)

    def _own_main(self, parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
        verb = getattr(args, "_verb", None)
        if verb is None:
            self._parser.print_help()
            return 0
        return int(verb.main(args=args))


class BagVerb:
    """The extension point of ``ros2 bag``'s verbs (the ``jlo_msgs_py.bag.verb`` group)."""

    NAME: str | None = None
    EXTENSION_POINT_VERSION = "0.1"
    VERB = ""

    def add_arguments(self, parser: argparse.ArgumentParser, cli_name: str) -> None:
        from ..bag import cli as bag_cli

        bag_cli.VERBS[self.VERB][1](parser)
        parser.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                            help="ROS arguments of the recorder/player node (remaps, parameters)")

    def main(self, *, args: argparse.Namespace) -> int:
        from .. import termination
        from ..bag import cli as bag_cli

        # under the stack's signal layer, as the front runs it: SIGINT/SIGTERM close the bag
        return termination.run_entry_point(bag_cli.run, (self.VERB, args, list(args.ros_args or [])), {},
                                           termination.STOPPED)


class RecordVerb(BagVerb):
    """Record topics into a bag."""

    VERB = "record"


class PlayVerb(BagVerb):
    """Publish the messages of a bag."""

    VERB = "play"


class InfoVerb(BagVerb):
    """Print a bag's summary."""

    VERB = "info"


class ReindexVerb(BagVerb):
    """Rebuild the summary and metadata.yaml of a bag that was not closed."""

    VERB = "reindex"


class LaunchCommand(_Command):
    """Run a launch file (the XML subset the jlo launch files use)."""

    COMMAND = "launch"

    def _add_own_arguments(self, parser: argparse.ArgumentParser, cli_name: str, argv: list[str] | None) -> None:
        from . import launch

        launch.add_arguments(parser)

    def _own_main(self, parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
        from .. import termination
        from . import launch
        from .common import CliError

        def run(parsed: argparse.Namespace) -> int:
            try:
                return launch.run(parsed)
            except CliError as exc:
                print(f"ros2 launch: error: {exc}", file=sys.stderr)
                return 2

        return termination.run_entry_point(run, (args,), {}, termination.STOPPED)

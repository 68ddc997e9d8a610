"""The project's ros2cli extensions (jlo_msgs_py.cli.extensions): declared as entry points where
ros2cli looks for them, loadable, with ros2cli's extension interface, and serving the same code as
the front. ros2cli itself is not installed here (docs/upstream_tools.md checks with it)."""

from __future__ import annotations

import argparse
import inspect
import re
from importlib import metadata

import pytest
from jlo_msgs_py.bag.cli import main as bag_main
from jlo_msgs_py.cli import extensions
from jlo_msgs_py.cli.main import COMMANDS
from jlo_msgs_py.cli.main import main as front_main
from rosutil import REPO

SAMPLE_BAG = REPO / "bags" / "pulses_pd_star" / "bag"

# The verbs of ros2cli's Jazzy command packages (ros2cli 0.32: each package's setup.py entry points).
ROS2CLI_JAZZY_VERBS = {
    "topic": {"bw", "delay", "echo", "find", "hz", "info", "list", "pub", "type"},
    "node": {"info", "list"},
    "param": {"delete", "describe", "dump", "get", "list", "set", "load"},
    "service": {"call", "echo", "find", "info", "list", "type"},
    "lifecycle": {"get", "list", "nodes", "set"},
    "pkg": {"create", "executables", "list", "prefix", "xml"},
    "interface": {"list", "package", "proto", "packages", "show"},
    "run": set(),
}


def ours(group: str) -> dict[str, metadata.EntryPoint]:
    eps = metadata.distribution("jlo_msgs_py").entry_points
    return {ep.name: ep for ep in eps if ep.group == group}


def test_entry_points_are_declared_in_ros2clis_groups():
    assert set(ours("ros2cli.command")) == {"bag", "launch"}
    assert set(ours(extensions.BAG_VERB_GROUP)) == {"record", "play", "info", "reindex"}
    # the verb group is declared as an extension point, as rosbag2 declares ros2bag.verb
    assert set(ours("ros2cli.extension_point")) == {extensions.BAG_VERB_GROUP}
    # ...and visible through the global lookup ros2cli uses
    assert {ep.name for ep in metadata.entry_points(group="ros2cli.command")} >= {"bag", "launch"}


def _keyword_only(fn) -> set[str]:
    return {n for n, p in inspect.signature(fn).parameters.items() if p.kind is p.KEYWORD_ONLY}


def _positional(fn) -> list[str]:
    return [n for n, p in inspect.signature(fn).parameters.items()
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]


@pytest.mark.parametrize("group", ["ros2cli.command", extensions.BAG_VERB_GROUP, "ros2cli.extension_point"])
def test_every_entry_point_loads_and_has_ros2clis_extension_shape(group):
    for name, ep in ours(group).items():
        cls = ep.load()
        ext = cls()
        major, minor = (int(x) for x in ext.EXTENSION_POINT_VERSION.split("."))
        assert (major, minor) >= (0, 1) and major == 0, name  # ros2cli requires '^0.1'
        assert hasattr(ext, "NAME")
        assert (cls.__doc__ or "").strip().splitlines()[0], name  # ros2cli's one-line listing
        assert _positional(ext.add_arguments)[:2] == ["parser", "cli_name"], name
        if group == "ros2cli.command":
            assert _keyword_only(ext.main) == {"parser", "args"}, name
        else:
            assert _keyword_only(ext.main) == {"args"}, name


def test_without_an_upstream_bag_or_launch_ours_serve():
    assert extensions.upstream_command("bag") is None
    assert extensions.upstream_command("launch") is None


def _verb_parser(verb_cls) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ros2 bag x")
    verb_cls().add_arguments(parser, "ros2 bag x")
    return parser


def test_bag_info_verb_prints_what_the_front_prints(capsys):
    assert bag_main(["info", str(SAMPLE_BAG)]) == 0
    front = capsys.readouterr().out
    args = _verb_parser(extensions.InfoVerb).parse_args([str(SAMPLE_BAG)])
    assert extensions.InfoVerb().main(args=args) == 0
    assert capsys.readouterr().out == front
    assert "Messages:" in front or "messages" in front.lower()


def test_bag_record_verb_refuses_splitting_in_one_line(capsys, tmp_path):
    args = _verb_parser(extensions.RecordVerb).parse_args(
        ["/jlo/state", "-b", "-o", str(tmp_path / "x"), "--ros-args", "-r", "__node:=rec"])
    assert args.ros_args == ["-r", "__node:=rec"]
    assert extensions.RecordVerb().main(args=args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-bag-size" in err[0]
    assert not (tmp_path / "x").exists()


def test_launch_command_lists_the_stack_arguments_by_package_name(capsys):
    cmd = extensions.LaunchCommand()
    parser = argparse.ArgumentParser(prog="ros2 launch")
    cmd.add_arguments(parser, "ros2 launch")
    args = parser.parse_args(["-s", "jlo_controller", "stack.launch.xml"])
    assert cmd.main(parser=parser, args=args) == 0
    assert "'namespace':" in capsys.readouterr().out
    args = parser.parse_args(["jlo_controller", "no_such.launch.xml"])
    assert cmd.main(parser=parser, args=args) == 2
    assert "was not found" in capsys.readouterr().err


def _front_verbs(command: str, capsys) -> set[str]:
    with pytest.raises(SystemExit):
        front_main([command, "-h"])
    text = capsys.readouterr().out
    found = re.search(r"\{([a-z_,]+)\}", text)
    return set(found.group(1).split(",")) if found else set()


@pytest.mark.parametrize("command", [c for c in COMMANDS if c not in ("bag", "launch")])
def test_every_other_front_verb_is_one_ros2cli_serves(command, capsys):
    # So ros2cli's own verbs stay ros2cli's: a front verb ros2cli lacks must be registered above.
    verbs = _front_verbs(command, capsys)
    assert command == "run" or verbs, command
    assert verbs <= ROS2CLI_JAZZY_VERBS[command], (command, verbs - ROS2CLI_JAZZY_VERBS[command])

"""``ros2 launch``: the XML parser against hand-checked plans, and one-line errors for bad files and
arguments. The launch files started end to end: tests/test_launch_run.py."""

from __future__ import annotations

from pathlib import Path

import pytest
from jlo_msgs_py.launchfile import parser as lp
from rosutil import REPO, find_share, run_cli

LAUNCH_DIR = REPO / "jlo_controller" / "launch"
# ---- the parser --------------------------------------------------------------------------------
def test_bilateral_plan_is_two_namespaced_stacks_with_one_clock() -> None:
    plan = lp.parse(LAUNCH_DIR / "bilateral.launch.xml", find_share=find_share)
    names = [n.full_name for n in plan.nodes]
    stack = ["plant", "reference", "pd_star", "feedback_linearizing", "jlo_manager"]
    assert names == [f"/left/{s}" for s in stack] + [f"/right/{s}" for s in stack]
    assert [n.label for n in plan.nodes][:2] == ["left/plant", "left/reference"]
    plants = {n.namespace: n for n in plan.nodes if n.exec == "plant"}
    assert plants["/left"].ros_args == ("-r", "__node:=plant", "-r", "__ns:=/left", "--params-file",
                                        str(REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml"),
                                        "-p", "use_sim_time:=true", "-p", "node.publish_clock:=true")
    assert plants["/right"].ros_args[-1] == "node.publish_clock:=false"
    managers = [n for n in plan.nodes if n.exec == "manager"]
    assert all("initial_controller:=pd_star" in m.ros_args for m in managers)
    assert all("use_sim_time:=true" in n.ros_args for n in plan.nodes)  # one time base: the left plant's /clock
    assert [a.name for a in plan.arguments] == ["left_controller", "right_controller", "plant_params",
                                                "reference_shape", "use_sim_time", "foxglove", "foxglove_port",
                                                "foxglove_max_rate_hz"]
    assert all(n.required for n in plan.nodes)  # one node's exit stops both stacks


CONTROLLERS = ["pd_star", "feedback_linearizing", "preview"]


@pytest.mark.parametrize(("name", "arg"), [("stack.launch.xml", "controller"),
                                           ("bilateral.launch.xml", "left_controller"),
                                           ("bilateral.launch.xml", "right_controller")])
def test_an_unknown_controller_is_refused_before_anything_starts(name: str, arg: str) -> None:
    declared = {a.name: a for a in lp.parse(LAUNCH_DIR / name, find_share=find_share).arguments}
    assert list(declared[arg].choices) == CONTROLLERS
    for c in CONTROLLERS:
        assert lp.parse(LAUNCH_DIR / name, {arg: c}, find_share=find_share).nodes
    with pytest.raises(lp.LaunchError) as info:
        lp.parse(LAUNCH_DIR / name, {arg: "lqr"}, find_share=find_share)
    # launch's own wording (DeclareLaunchArgument with choices), after the file and line
    assert str(info.value).endswith(f'Argument "{arg}" provided value "lqr" is not valid. Valid options are: '
                                    f"{CONTROLLERS}"), str(info.value)


def test_show_args_words_choices_as_launch(tmp_path: Path) -> None:
    from jlo_msgs_py.cli.launch import show_args

    f = tmp_path / "choices.launch.xml"
    f.write_text('<launch>\n  <arg name="a" default="x" description="pick">\n    <choice value="x"/>\n'
                 '    <choice value="y"/>\n  </arg>\n  <arg name="b" default="x">\n    <choice value="x"/>\n'
                 '  </arg>\n  <arg name="c" default="1" description="done."/>\n</launch>\n')
    lines = show_args(lp.parse(f, find_share=find_share)).splitlines()
    assert lines[3] == "        pick. Valid choices are: ['x', 'y']"
    assert lines[7] == "        One of: ['x']"
    assert lines[11] == "        done."


def test_stack_plan_without_namespace_and_with_arguments() -> None:
    plan = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"controller": "feedback_linearizing",
                                                      "reference_shape": "step"}, find_share=find_share)
    assert [n.full_name for n in plan.nodes] == ["/plant", "/reference", "/pd_star", "/feedback_linearizing",
                                                 "/jlo_manager"]
    assert all("-r" in n.ros_args and not any(a.startswith("__ns") for a in n.ros_args) for n in plan.nodes)
    assert "shape:=step" in plan.nodes[1].ros_args
    assert "initial_controller:=feedback_linearizing" in plan.nodes[4].ros_args
    assert all(n.required for n in plan.nodes)  # on_exit="shutdown": a stack lacking one does not work
    nested = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"namespace": "/robot/left"}, find_share=find_share)
    assert {n.namespace for n in nested.nodes} == {"/robot/left"}


def test_stack_plan_with_the_preview_controller_publishes_the_horizon() -> None:
    plan = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"controller": "preview"}, find_share=find_share)
    by_name = {n.full_name: n for n in plan.nodes}
    assert list(by_name) == ["/plant", "/reference", "/pd_star", "/feedback_linearizing", "/preview",
                             "/jlo_manager"]
    assert by_name["/preview"].exec == "preview" and "node.autostart:=inactive" in by_name["/preview"].ros_args
    assert "node.horizon_cycles:=250" in by_name["/reference"].ros_args
    manager = by_name["/jlo_manager"].ros_args
    assert "controllers:=[pd_star, feedback_linearizing, preview]" in manager
    assert "initial_controller:=preview" in manager
    plain = lp.parse(LAUNCH_DIR / "stack.launch.xml", find_share=find_share)
    assert "/preview" not in [n.full_name for n in plain.nodes]
    assert "node.horizon_cycles:=0" in plain.nodes[1].ros_args


def test_foxglove_true_adds_one_bridge_per_launch() -> None:
    stack = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"namespace": "left", "foxglove": "true"},
                     find_share=find_share)
    bridges = [n for n in stack.nodes if n.exec == "foxglove_bridge"]
    assert [(b.pkg, b.full_name) for b in bridges] == [("jlo_msgs_py", "/left/foxglove_bridge")]
    assert "use_sim_time:=true" in bridges[0].ros_args and "port:=8765" in bridges[0].ros_args
    from jlo_msgs_py.foxglove.params import BridgeParams

    assert f"max_rate_hz:={BridgeParams().max_rate_hz}" in bridges[0].ros_args  # the bridge's own default
    every = lp.parse(LAUNCH_DIR / "stack.launch.xml", {"foxglove": "true", "foxglove_max_rate_hz": "0"},
                     find_share=find_share)
    assert "max_rate_hz:=0" in next(n for n in every.nodes if n.exec == "foxglove_bridge").ros_args
    both = lp.parse(LAUNCH_DIR / "bilateral.launch.xml", {"foxglove": "true"}, find_share=find_share)
    assert [n.full_name for n in both.nodes if n.exec == "foxglove_bridge"] == ["/foxglove_bridge"]  # sees both
    assert not [n for n in lp.parse(LAUNCH_DIR / "stack.launch.xml", find_share=find_share).nodes
                if n.exec == "foxglove_bridge"]
    assert not bridges[0].required  # the live view is not part of the loop


def test_if_unless_and_equals(tmp_path: Path) -> None:
    f = tmp_path / "cond.launch.xml"
    f.write_text('<launch>\n  <arg name="c" default="a"/>\n  <let name="x" value="0"/>\n'
                 '  <let name="x" value="1" if="$(equals $(var c) b)"/>\n'
                 '  <node pkg="p" exec="e" name="n$(var x)"/>\n'
                 '  <node pkg="p" exec="e" name="only_b" if="$(equals $(var c) b)"/>\n'
                 '  <group unless="$(not-equals $(var c) b)">\n    <node pkg="p" exec="e" name="g"/>\n  </group>\n'
                 '  <node pkg="p" exec="e" name="bad" if="$(var c)"/>\n</launch>\n')
    with pytest.raises(lp.LaunchError, match=r"cond.launch.xml:10: if='a' must be true, false, 1 or 0"):
        lp.parse(f, find_share=find_share)
    f.write_text(f.read_text().replace('if="$(var c)"', 'unless="1"'))
    assert [n.full_name for n in lp.parse(f, find_share=find_share).nodes] == ["/n0"]
    assert [n.full_name for n in lp.parse(f, {"c": "b"}, find_share=find_share).nodes] == ["/n1", "/only_b", "/g"]


@pytest.mark.parametrize(("current", "pushed", "result"), [
    ("/", "", "/"), ("/", "left", "/left"), ("/outer", "left", "/outer/left"), ("/outer", "/left", "/left"),
    ("/", "left/", "/left"), ("/a", "b/c", "/a/b/c")])
def test_push_ros_namespace_rule(current: str, pushed: str, result: str) -> None:
    assert lp.push_namespace(current, pushed) == result


def test_substitutions_nest_and_groups_scope(tmp_path: Path) -> None:
    inner = tmp_path / "inner.launch.xml"
    inner.write_text('<launch>\n  <arg name="who" default="x"/>\n'
                     '  <node pkg="p" exec="e" name="$(var who)" args="--flag \'two words\'"/>\n</launch>\n')
    top = tmp_path / "top.launch.xml"
    top.write_text('<launch>\n  <let name="pkg" value="jlo_sim"/>\n  <let name="n" value="a"/>\n'
                   '  <group>\n    <let name="n" value="b"/>\n    <push-ros-namespace namespace="g"/>\n'
                   '    <node pkg="p" exec="e" name="$(var n)">\n'
                   '      <param from="$(find-pkg-share $(var pkg))/config/plant.yaml"/>\n'
                   '      <param name="k" value="$(var n)"/>\n      <remap from="jlo/state" to="/s"/>\n'
                   '    </node>\n  </group>\n  <node pkg="p" exec="e" name="$(var n)"/>\n'
                   '  <include file="inner.launch.xml">\n    <arg name="who" value="c$(var n)"/>\n  </include>\n'
                   '</launch>\n')
    plan = lp.parse(top, find_share=find_share)
    assert [n.full_name for n in plan.nodes] == ["/g/b", "/a", "/ca"]
    assert plan.nodes[0].ros_args == ("-r", "__node:=b", "-r", "__ns:=/g", "--params-file",
                                      str(REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml"),
                                      "-p", "k:=b", "-r", "jlo/state:=/s")
    assert plan.nodes[2].args == ("--flag", "two words")


@pytest.mark.parametrize(("body", "line", "words"), [
    ('<launch>\n  <node pkg="p" exec="e"/>\n  <timer period="1"/>\n</launch>\n', 3, "unknown tag <timer>"),
    ('<launch>\n\n  <node pkg="p" exec="e" respawn="true"/>\n</launch>\n', 3, "unknown attribute 'respawn'"),
    ('<launch>\n  <arg name="x"/>\n</launch>\n', 2, "required launch argument 'x'"),
    ('<launch>\n  <node pkg="p" exec="$(var nope)"/>\n</launch>\n', 2, "'nope' is not set"),
    ('<launch>\n  <node pkg="p" exec="e">\n    <param name="a"/>\n  </node>\n</launch>\n', 3, "<param> takes"),
    ('<launch>\n  <node pkg="p" exec="$(env HOME)"/>\n</launch>\n', 2, "unknown substitution $(env"),
    ('<launch>\n  <node pkg="p" exec="e">\n</launch>\n', 3, "not well-formed"),
    ('<launch>\n  <node pkg="p" exec="e" on_exit="restart"/>\n</launch>\n', 2, "only on_exit=\"shutdown\""),
    ('<launch>\n  <choice value="a"/>\n</launch>\n', 2, "<choice> cannot be inside <launch>"),
    ('<launch>\n  <arg name="x" default="b">\n    <choice value="a"/>\n  </arg>\n</launch>\n', 2,
     'Argument "x" provided value "b" is not valid'),
    ('<launch>\n  <include file="i.xml">\n    <arg name="x" value="a">\n      <choice value="a"/>\n'
     '    </arg>\n  </include>\n</launch>\n', 3, "<arg> inside <include> takes only name and value"),
])
def test_bad_files_are_one_error_naming_file_and_line(tmp_path: Path, body: str, line: int, words: str) -> None:
    f = tmp_path / "bad.launch.xml"
    f.write_text(body)
    with pytest.raises(lp.LaunchError) as info:
        lp.parse(f, find_share=find_share)
    text = str(info.value)
    assert text.startswith(f"{f}:{line}: ") and words in text and "\n" not in text, text


def test_the_front_prints_one_line_and_exits_2_for_a_bad_file(tmp_path: Path) -> None:
    f = tmp_path / "bad.launch.xml"
    f.write_text('<launch>\n  <nod pkg="jlo_sim" exec="plant"/>\n</launch>\n')
    res = run_cli(["ros2", "launch", str(f)])
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip() == f"ros2 launch: error: {f}:2: unknown tag <nod> (this front reads: arg, choice, " \
        "group, include, launch, let, node, param, push-ros-namespace, remap)"
    res = run_cli(["ros2", "launch", "jlo_controller", "nope.launch.xml"])
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "nope.launch.xml" in res.stderr
    res = run_cli(["ros2", "launch", "jlo_controller", "stack.launch.xml", "controller:=lqr"])
    assert res.returncode == 2 and res.stdout == "", res.stdout  # nothing started
    assert len(res.stderr.strip().splitlines()) == 1 and \
        'Argument "controller" provided value "lqr" is not valid' in res.stderr, res.stderr

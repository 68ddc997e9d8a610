"""Parameter files in a namespace: the shipped files are keyed ``/**/<node>:`` so rcl applies them
to a node of that name in any namespace, and a section rcl skipped because it names the node
without its namespace (``plant:`` for ``/left/plant``) is a warning naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from jlo_msgs_py.ros_params import unapplied_sections
from rosutil import REPO

# every params file a package ships (a YAML file of node sections with ros__parameters)
CONFIGS = [p for p in sorted(REPO.glob("jlo_*/jlo_*/config/*.yaml"))
           if any(isinstance(v, dict) and "ros__parameters" in v
                  for v in (yaml.safe_load(p.read_text()) or {}).values())]


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_params_file_is_keyed_for_any_namespace(path: Path):
    assert len(CONFIGS) >= 10
    keys = list(yaml.safe_load(path.read_text()))
    assert len(keys) == 1 and keys[0].startswith("/**/"), (path, keys)


def _file(tmp_path: Path, name: str, sections: dict) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({k: {"ros__parameters": v} for k, v in sections.items()}))
    return str(path)


def test_a_bare_node_key_under_a_namespace_is_one_warning(tmp_path: Path):
    f = _file(tmp_path, "p.yaml", {"plant": {"gait": {"stride_period_s": 0.9}}})
    args = ["plant", "--ros-args", "-r", "__ns:=/left", "--params-file", f]
    (warning,) = unapplied_sections("/left/plant", args)
    assert f in warning and "'plant'" in warning and "/left/plant" in warning and "'/**/plant:'" in warning
    assert unapplied_sections("/plant", args) == []  # no namespace: rcl applied it
    g = _file(tmp_path, "q.yaml", {"/plant": {"x": 1}})
    assert len(unapplied_sections("/a/b/plant", ["--ros-args", "--params-file", g])) == 1


@pytest.mark.parametrize("sections", [
    {"/**/plant": {"x": 1}},  # any namespace
    {"/left/plant": {"x": 1}},  # this namespace
    {"/right/plant": {"x": 1}},  # another node's section
    {"/**": {"x": 1}, "/*": {"y": 2}},  # shared sections name no node
    {"plant": {"x": 1}, "/left/plant": {"x": 2}},  # a file for both stacks
    {"reference": {"x": 1}},  # another node
])
def test_sections_that_apply_or_are_another_nodes_pass_silently(tmp_path: Path, sections):
    f = _file(tmp_path, "p.yaml", sections)
    assert unapplied_sections("/left/plant", ["--ros-args", "--params-file", f]) == []


def test_the_shipped_plant_file_applies_under_a_namespace(ros_context, tmp_path: Path):
    from jlo_sim.node import PlantNode

    data = yaml.safe_load((REPO / "jlo_sim" / "jlo_sim" / "config" / "plant.yaml").read_text())
    data["/**/plant"]["ros__parameters"]["gait"]["stride_period_s"] = 0.9
    f = tmp_path / "plant.yaml"
    f.write_text(yaml.safe_dump(data))
    node = PlantNode(context=ros_context, namespace="left",
                     cli_args=["--ros-args", "--params-file", str(f)])
    try:
        assert node.get_fully_qualified_name() == "/left/plant"
        assert node.plant_params.gait.stride_period_s == 0.9
    finally:
        node.destroy_node()

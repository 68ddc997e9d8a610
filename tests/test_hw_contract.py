"""The PLC contract without a network: the checked-in files equal the schemas' defaults, the
Structured Text template declares exactly the default symbol map's symbols and types, the
function block's semantics (jlo_hw.plc_logic, which the emulator runs), the bridge's parameters
refuse what a real motor must not do, and the bridge imports without the simulator."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import pytest
from jlo_hw.bridge_params import DEFAULT_PARAMS_FILE, load_bridge_params
from jlo_hw.plc_logic import FAULT_HEARTBEAT, FAULT_NON_FINITE, PlcDrive, PlcParams
from jlo_hw.symbol_map import DEFAULT_SYMBOL_MAP, SymbolMap, load_symbol_map
from jlo_msgs_py.config import ParameterError, read_yaml, strip_ros_params, to_dict
from test_model_without_simulator import NO_SIM

PLC = DEFAULT_SYMBOL_MAP.parent.parent / "plc"


def test_the_checked_in_files_are_the_defaults() -> None:
    assert load_symbol_map() == SymbolMap()
    assert to_dict(load_symbol_map(DEFAULT_SYMBOL_MAP)) == read_yaml(DEFAULT_SYMBOL_MAP)
    assert strip_ros_params(read_yaml(DEFAULT_PARAMS_FILE), "ads_bridge") == to_dict(load_bridge_params())


def _struct_fields(path) -> dict[str, str]:
    return dict(re.findall(r"^\s*(\w+)\s*:\s*(\w+)\s*;", path.read_text(), re.M))


def test_the_template_declares_the_symbol_maps_symbols() -> None:
    gvl = _struct_fields(PLC / "GVL_JLO.st")
    assert gvl == {"stState": "ST_JloState", "stCommand": "ST_JloCommand"}
    declared = {f"GVL_JLO.stState.{k}": v for k, v in _struct_fields(PLC / "ST_JloState.st").items()}
    declared |= {f"GVL_JLO.stCommand.{k}": v for k, v in _struct_fields(PLC / "ST_JloCommand.st").items()}
    m = SymbolMap()
    mapped = {e.symbol: e.type for g in ("state", "command") for _k, e in m.entries(g)}
    assert declared == mapped


@pytest.mark.parametrize("change, message", [
    ("type: BOOL,", "state.enabled.type"), ("scale: 1.0, sign: 1, unit: rad}", "sign"),
    ("GVL_JLO.stState.bFault,", "mapped twice")])
def test_a_bad_symbol_map_names_the_entry(tmp_path, change, message) -> None:
    text = DEFAULT_SYMBOL_MAP.read_text()
    bad = {"type: BOOL,": "type: LREAL,", "scale: 1.0, sign: 1, unit: rad}": "scale: 1.0, sign: 2, unit: rad}",
           "GVL_JLO.stState.bFault,": "GVL_JLO.stState.bEnabled,"}[change]
    path = tmp_path / "map.yaml"
    path.write_text(text.replace(change, bad, 1))
    with pytest.raises(ParameterError, match=re.escape(message)):
        load_symbol_map(path)


def test_the_bridge_refuses_auto_enable_and_a_malformed_net_id() -> None:
    with pytest.raises(ParameterError, match="drive.auto_enable"):
        load_bridge_params({"drive": {"auto_enable": True}})
    with pytest.raises(ParameterError, match="ads.ams_net_id"):
        load_bridge_params({"ads": {"ams_net_id": "1.2.3.4"}})
    assert not load_bridge_params({"drive": {"watchdog_cycles": 50}}).drive.auto_enable


def _run(drive: PlcDrive, n: int, velocity: float, heartbeat, enable=True, reset=False, position=0.0) -> list[float]:
    return [drive.cycle(velocity, heartbeat(i), enable, reset, position) for i in range(n)]


def test_the_function_block_applies_clamps_quick_stops_and_faults() -> None:
    p = PlcParams()
    d = PlcDrive(p)
    assert _run(d, 3, 100.0, lambda i: i, enable=False) == [0.0, 0.0, 0.0]  # disabled: zero
    assert _run(d, 3, 100.0, lambda i: 10 + i)[-1] == 100.0
    assert _run(d, 1, 1e4, lambda i: 20)[-1] == p.velocity_limit_rad_s  # clamped
    assert _run(d, 1, 5.0, lambda i: 21, position=p.position_max_rad)[-1] == 0.0  # at the endstop
    assert _run(d, 1, -5.0, lambda i: 22, position=p.position_max_rad)[-1] == -5.0  # away from it
    _run(d, 1, 600.0, lambda i: 23)
    stalled = _run(d, p.watchdog_cycles + 2, 600.0, lambda i: 23)  # the heartbeat stops
    step = p.acceleration_limit_rad_s2 * p.cycle_time_s
    assert stalled[p.heartbeat_stall_cycles - 2] == 600.0 and d.faulted and d.fault_code == FAULT_HEARTBEAT
    ramp = stalled[p.heartbeat_stall_cycles - 1:]
    assert all(math.isclose(a - b, step) or b == 0.0 for a, b in zip([600.0] + ramp, ramp, strict=False) if a > 0)
    assert stalled[-1] == 0.0
    assert not _run(d, 1, 1.0, lambda i: 40)[-1] and d.faulted  # stays in fault
    _run(d, 1, 1.0, lambda i: 41, reset=True)
    assert not d.faulted and _run(d, 1, 1.0, lambda i: 42)[-1] == 1.0
    _run(d, 1, float("nan"), lambda i: 43)
    assert d.fault_code == FAULT_NON_FINITE


def test_the_bridge_runs_without_the_simulator(tmp_path) -> None:
    code = NO_SIM + ("import jlo_hw.bridge_main, jlo_hw.bridge_node\n"
                     "print('sim modules:', sorted(m for m in sys.modules if m.split('.')[0] == 'jlo_sim'))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "sim modules: []" in res.stdout


def test_the_hardware_launch_file_starts_the_bridge_and_with_emulator_true_the_emulator() -> None:
    from jlo_msgs_py.launchfile import parser as lp
    from rosutil import REPO, find_share

    launch = REPO / "jlo_hw" / "launch" / "hardware.launch.xml"
    real = lp.parse(launch, {"ams_net_id": "5.12.34.56.1.1", "ip_address": "192.168.1.10"}, find_share=find_share)
    names = [n.exec for n in real.nodes]
    assert names == ["ads_bridge", "reference", "pd_star", "feedback_linearizing", "manager"]
    bridge = real.nodes[0]
    assert "ads.ams_net_id:=5.12.34.56.1.1" in bridge.ros_args and "ads.ip_address:=192.168.1.10" in bridge.ros_args
    emu = lp.parse(launch, {"emulator": "true", "tcp_port": "48990"}, find_share=find_share)
    assert [n.exec for n in emu.nodes][:2] == ["plc_emulator", "ads_bridge"]
    assert "48990" in emu.nodes[0].args and "ads.connect_timeout_s:=120.0" in emu.nodes[1].ros_args
    # preview on hardware: started, and a late plan falls back to FL+FF (a cycle never waits)
    pre = lp.parse(launch, {"controller": "preview"}, find_share=find_share)
    assert [n.exec for n in pre.nodes] == ["ads_bridge", "reference", "pd_star", "feedback_linearizing", "preview",
                                           "manager"]
    assert "late_plan:=fall_back" in pre.nodes[4].ros_args
    assert "node.horizon_cycles:=250" in pre.nodes[1].ros_args
    assert "controllers:=[pd_star, feedback_linearizing, preview]" in pre.nodes[5].ros_args
    # every node is required (a stack without its bridge or manager must not run on), and an
    # unknown controller is refused before anything starts
    assert all(n.required for plan in (real, emu, pre) for n in plan.nodes)
    with pytest.raises(lp.LaunchError, match='Argument "controller" provided value "lqr" is not valid'):
        lp.parse(launch, {"controller": "lqr"}, find_share=find_share)

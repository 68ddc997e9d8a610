"""The topic contract: README table == code table, and message helpers round-trip exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from jlo_msgs_py import convert, topics

README = Path(__file__).resolve().parents[1] / "README.md"
BEGIN, END = "<!-- topics:begin -->", "<!-- topics:end -->"


def test_readme_topic_table_matches_code() -> None:
    text = README.read_text()
    assert BEGIN in text and END in text, "README must hold the generated topic table"
    table = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert table == topics.markdown_table(), "README topic table is stale: regenerate with " \
        "`python -m jlo_msgs_py.topics`"


def test_every_topic_type_imports() -> None:
    import importlib

    for spec in topics.TOPICS:
        pkg, _, name = spec.type.split("/")
        module = importlib.import_module(f"{pkg}.msg")
        assert hasattr(module, name), spec.type


def test_state_round_trip_is_exact() -> None:
    m = np.array([1.0 / 3.0, -0.1234567890123, 628.0, -2.5e-7, 1e-300, -33.0])
    stamp = 92_123_000_000
    msg = convert.state_to_msg(stamp, m)
    assert list(msg.name) == ["motor", "ankle"]
    back = convert.state_from_msg(msg)
    assert back.stamp_ns == stamp
    assert np.array_equal(back.as_array(), m)


def test_command_nan_is_returned_not_raised() -> None:
    stamp, value = convert.command_from_msg(convert.command_to_msg(7, float("nan")))
    assert stamp == 7 and math.isnan(value)


def test_malformed_command_is_a_contract_error() -> None:
    msg = convert.command_to_msg(1, 1.0)
    msg.velocity = [1.0, 2.0]
    with pytest.raises(convert.ContractError, match="exactly one velocity"):
        convert.command_from_msg(msg)


def test_malformed_state_names_the_topic() -> None:
    msg = convert.state_to_msg(1, np.zeros(6))
    msg.name = ["motor"]
    with pytest.raises(convert.ContractError, match=topics.STATE):
        convert.state_from_msg(msg)


def test_reference_and_time_round_trip() -> None:
    stamp, ref = convert.reference_from_msg(convert.reference_to_msg(3_000_000_123, 10.0, -400.0))
    assert stamp == 3_000_000_123 and ref.tolist() == [10.0, -400.0]
    assert convert.ns_from_time(convert.time_from_ns(2**40 + 5)) == 2**40 + 5


def test_internals_layout_is_self_describing() -> None:
    values = np.arange(len(topics.INTERNALS_FIELDS), dtype=float)
    d = convert.internals_from_msg(convert.internals_to_msg(values))
    assert list(d) == list(topics.INTERNALS_FIELDS)
    assert list(d.values()) == values.tolist()


def test_sim_only_topics_are_marked_in_the_contract_and_the_readme() -> None:
    # what a plant that is not our simulator (the hardware bridge) never publishes
    assert topics.SIM_ONLY == {topics.GAIT_PHASE, topics.HEEL_STRIKE, topics.PLANT_INTERNALS, topics.CLOCK}
    assert topics.is_sim_only("/left/jlo/gait/phase", "/left") and not topics.is_sim_only(topics.STATE)
    rows = [r for r in topics.markdown_table().splitlines() if "(simulator only)" in r]
    assert sorted(r.split("`")[1] for r in rows) == sorted(topics.SIM_ONLY)

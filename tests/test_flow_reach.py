"""Per-robot reachability: a target is reachable when some robot that may do it reaches it."""

from __future__ import annotations

from pathlib import Path

import pytest

from mcsynth.errors import ScenarioError
from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.robots.contracts import robot_contract
from mcsynth.robots.scenario import load_scenario, parse_scenario

SEALED = Path(__file__).resolve().parent.parent / "encodings" / "scenarios" / "flow_sealed_rooms.toml"


def test_two_sealed_rooms_are_accepted_and_validate() -> None:
    s = load_scenario(SEALED)
    # each robot is sent only to its own room's targets (and its start cell)
    assert s.allowed_targets("r1") == (0, 9, 14)
    assert s.allowed_targets("r2") == (6, 20)
    assert "target_r1' = 6" not in str(robot_contract(s, "r1").guarantees)
    r = run_flow(s)
    assert r.verdict == "validated"
    assert r.allocation is not None
    assert dict(r.allocation.robots) == {"r1": ("west", "west2"), "r2": ("east",)}
    # east's deadline is its shortest path (2 steps), met exactly
    assert r.allocation.finish["east"] == 2
    assert r.validation is not None and r.validation.worst_finish["east"] == 2


def test_a_target_no_robot_reaches_is_refused_with_its_cell() -> None:
    text = SEALED.read_text().replace('r2 = "B"', "r2 = 7").replace(". . B", ". . .")
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(text, "sealed.toml")
    e = ei.value
    assert "target east (cell 6) cannot be reached by any robot" in e.message
    assert e.loc is not None and (e.loc.line, e.loc.col) == (9, 13)   # the "b" of the map


def test_a_chain_split_across_the_rooms_is_refused() -> None:
    text = SEALED.read_text() + '\n[mission]\nchains = [["west", "east"]]\n'
    with pytest.raises(ScenarioError, match="no robot can reach every target of the chain "
                                            "west -> east"):
        parse_scenario(text, "sealed.toml")

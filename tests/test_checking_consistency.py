"""Consistency on an exactly equivalent smaller game, and the engine portfolio with a budget."""

from __future__ import annotations

import pytest
from conftest import ENCODINGS

from mcsynth.checking.consistency import (
    EXPLICIT_JOINT_LIMIT, _joint, collapse_values, decide_consistency, drop_free_outputs,
    effective_size, reduce_game, substitute_definitions,
)
from mcsynth.checking.obligations import check_decl
from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.base import Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import CheckDecl, ContractRef, GR1Spec
from mcsynth.robots.contracts import all_contracts
from mcsynth.robots.scenario import load_scenario

SCENARIOS = ["table1_9_2_2.toml", "flow_corridor_swap.toml", "table1_16_1_2.toml"]


def _spec(text: str) -> GR1Spec:
    return parse_text(text, "t.mcs").contracts[0].to_spec()


def _status(spec: GR1Spec) -> Status:
    res = synthesize(spec, strategy=False, reduce=False, timeout=600)
    assert res.status is not Status.UNKNOWN, res.reason
    return res.status


UNREAL = """contract Unreal {
  input x : 0..7;
  output y : bool;
  assume { always x' != 6; }
  guarantee { always x' = 3 -> y'; always x' = 5 -> !y'; infinitely often y; }
}"""
REAL = UNREAL.replace("infinitely often y;", "infinitely often y || x = 5 || x = 0;")
OVERLAP = """contract Overlap {
  input a, b : bool;
  output y : bool;
  guarantee { always a' -> y'; always b' -> !y'; }
}"""


def test_collapse_merges_the_values_no_clause_names() -> None:
    col = collapse_values(_spec(UNREAL))
    assert col is not None and col.values == {"x": (3, 5, 6, None)}
    assert col.spec.var("x").domain.size == 4


@pytest.mark.parametrize("text", [UNREAL, REAL, OVERLAP])
def test_reductions_keep_the_verdict_of_hand_written_games(text: str) -> None:
    spec = _spec(text)
    red = reduce_game(spec)
    assert red is not None or text is OVERLAP
    if red is not None:
        assert _status(red.spec) is _status(spec)
    assert _status(spec) is (Status.UNREALIZABLE if text in (UNREAL, OVERLAP)
                             else Status.REALIZABLE)


def test_overlapping_definitions_are_not_dropped() -> None:
    # a and b may hold together: y cannot satisfy both, so y is not free
    spec = _spec(OVERLAP)
    assert drop_free_outputs(spec)[1] == ()


@pytest.mark.parametrize("name", SCENARIOS)
def test_reductions_keep_the_verdict_of_the_papers_contracts(name: str) -> None:
    s = load_scenario(ENCODINGS / "scenarios" / name)
    for cname, c in all_contracts(s).items():
        if cname == "C_S":
            continue
        spec = c.to_spec()
        red = reduce_game(spec)
        if red is None:
            continue
        # two engines on two games: explicit on the reduced one, bdd on the original
        want = get_engine("bdd").synthesize(spec, strategy=False, timeout=600).status
        assert want is not Status.UNKNOWN
        assert _status(red.spec) is want, cname


def test_the_environment_contract_loses_its_sensors_and_counts_without_occupancy() -> None:
    s = load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml")
    spec = all_contracts(s)["C_E"].to_spec()
    dropped = set(drop_free_outputs(spec)[1])
    # C_E's sensors and moves read the positions, so the occupancy bits go as well
    assert dropped == {v.name for v in spec.outputs if v.name.startswith(("sensor_", "free_"))}
    sub, defined = substitute_definitions(spec)
    # the occupancy bits, and the first robot's sensors (no robot claims cells before it)
    assert set(defined) == {v.name for v in spec.outputs if v.name.startswith("free_")
                            or v.name.startswith("sensor_") and v.name.endswith("_r1")}
    red = reduce_game(spec)
    assert red is not None and _status(red.spec) is Status.REALIZABLE
    assert effective_size(spec) == effective_size(sub) < _joint(spec)


def test_portfolio_skips_explicit_on_huge_games_and_decides_with_bdd() -> None:
    ins = ", ".join(f"x{i}" for i in range(26))
    text = f"""contract Huge {{
      input {ins} : bool;
      output y : bool;
      guarantee {{ always y' <-> x0'; infinitely often y; }}
    }}"""
    spec = _spec(text)
    assert effective_size(spec) > EXPLICIT_JOINT_LIMIT
    got = decide_consistency(spec, budget=300)
    assert got.result.status is Status.UNREALIZABLE
    assert [t.split(" ")[0] for t in got.tried] == ["bdd"]


def test_an_exhausted_budget_is_unknown_with_its_reason() -> None:
    got = decide_consistency(_spec(REAL), budget=0.0)
    assert got.result.status is Status.UNKNOWN
    assert "0 s" in got.result.reason


def test_consistency_check_reports_the_reduction() -> None:
    s = load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml")
    from mcsynth.robots.system import system_module
    mod = system_module(s)
    (ob,) = check_decl(CheckDecl("consistent", (ContractRef("C_E"),)), mod)
    assert ob.verdict == "OK" and "free outputs dropped" in ob.evidence["reduced"]


def test_unrealizable_after_merging_values_replays_in_original_values() -> None:
    mod = parse_text(UNREAL, "t.mcs")
    (ob,) = check_decl(CheckDecl("consistent", (ContractRef("Unreal"),)), mod)
    assert ob.verdict == "FAILS"
    # the counterstrategy's play is shown over the declared values of x
    assert ob.trace and all(st["x"] in range(8) for st in ob.trace)


def test_the_holistic_contract_is_decided_by_the_one_player_search() -> None:
    # C_S's environment has one move per state: a lasso per initial valuation, verified
    s = load_scenario(ENCODINGS / "scenarios" / "table1_16_2_2.toml")
    spec = all_contracts(s)["C_S"].to_spec()
    got = decide_consistency(spec, budget=120)
    assert got.result.status is Status.REALIZABLE
    assert got.tried == ("one-player lasso search -> realizable",)
    assert got.result.stats["verified"]
    # the full game agrees
    assert synthesize(spec, one_player=False, strategy=False).status is Status.REALIZABLE

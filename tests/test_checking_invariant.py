"""The controlled-invariant proof of safety realizability against the explicit engine.

A proof (:func:`mcsynth.checking.invariant.prove_safety_realizable`) is a
claim of realizability: wherever the explicit engine can decide the same
game it must say realizable too.  Checked on the paper's two-robot world
contract, on a world without conflict resolution (unrealizable: no proof
allowed), and on random small safety games.
"""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ENCODINGS
from mcsynth.checking.consistency import decide_consistency, reduce_game
from mcsynth.checking.invariant import answer_order, prove_safety_realizable
from mcsynth.engines.base import Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.logic.parser import parse_text
from mcsynth.logic.printer import format_module
from mcsynth.logic.spec import GR1Spec, Module


@pytest.fixture(scope="module")
def world() -> str:
    from mcsynth.robots.contracts import all_contracts
    from mcsynth.robots.scenario import load_scenario
    s = load_scenario(str(ENCODINGS / "scenarios" / "paper_fig2.toml"))
    return format_module(Module((all_contracts(s)["C_E"],)))


def spec_of(text: str) -> GR1Spec:
    return parse_text(text).contracts[0].to_spec()


def explicit_status(spec: GR1Spec) -> Status:
    return synthesize(spec, strategy=False, reduce=False).status


def test_two_robot_world_is_proved_and_explicit_agrees(world: str) -> None:
    spec = spec_of(world)
    game = reduce_game(spec)
    assert game is not None
    for g in (spec, game.spec):
        proof = prove_safety_realizable(g)
        assert proof is not None
        # robot R1 moves first, R2 yields to it, occupancy follows the positions
        assert proof.order[:2] == ("position_R1", "position_R2")
    assert explicit_status(game.spec) is Status.REALIZABLE
    dec = decide_consistency(spec)
    assert dec.result.status is Status.REALIZABLE and dec.result.engine == "invariant"


def test_world_without_conflict_resolution_is_not_proved(world: str) -> None:
    # R2 no longer yields to R1: both may enter one free cell in the same step
    # (the yield is ``!(position_R1' + k = position_R2)`` in R2's move and refuse clauses)
    greedy = re.sub(r" && !\(position_R1' (\+ \d+ )?= position_R2( \+ \d+)?\)", "", world)
    assert greedy != world
    game = reduce_game(spec_of(greedy))
    assert game is not None
    assert prove_safety_realizable(game.spec) is None
    assert explicit_status(game.spec) is Status.UNREALIZABLE


def test_goals_are_out_of_scope() -> None:
    spec = spec_of("contract A { input a : bool; output y : bool; "
                   "guarantee { always y' <-> a'; infinitely often y; } }")
    assert prove_safety_realizable(spec) is None


def test_blocks_group_outputs_defined_together() -> None:
    spec = spec_of("contract A { input a : bool; output y, z : bool; output p : 0..2; "
                   "guarantee { always p' = 1 -> (y' <-> a') && !z'; "
                   "always a' -> p' = 1; always !a' -> p' = 0; } }")
    assert answer_order(spec) == (("p",), ("y", "z"))


# ---------------------------------------------------------------- random games

LITS = ["a", "!a", "a'", "!a'", "b = 0", "b = 1", "b' = 2", "b' != 1", "y = 0", "y = 2",
        "y' = 1", "z", "!z", "z'", "!z'"]
HEADS = ["y' = 0", "y' = 1", "y' = 2", "z'", "!z'", "y' != 1", "(z' <-> a')",
         "(z' <-> y' = 2)", "y' = y", "y' > b'"]
CLAUSES = st.one_of(
    st.builds(lambda g, h: f"always {g} -> {h};", st.sampled_from(LITS), st.sampled_from(HEADS)),
    st.builds(lambda g1, g2, h: f"always {g1} && {g2} -> {h};", st.sampled_from(LITS),
              st.sampled_from(LITS), st.sampled_from(HEADS)),
    st.builds(lambda h: f"always {h};", st.sampled_from(HEADS)),
    st.builds(lambda c: f"always !(y' = {c} && z');", st.integers(0, 2)),
    st.builds(lambda c: f"init y = {c};", st.integers(0, 2)),
    st.just("init z;"),
)
ASSUMPTIONS = st.lists(st.sampled_from(["init !a;", "always a -> !a';", "always b' != 2;",
                                        "always b = 0 -> b' = 1;", "init b = 0;"]),
                       max_size=2, unique=True)


@settings(max_examples=150, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(ASSUMPTIONS, st.lists(CLAUSES, min_size=1, max_size=6))
def test_a_proof_is_never_wrong(assume: list[str], guarantees: list[str]) -> None:
    text = ("contract Game { input a : bool; input b : 0..2; output y : 0..2; output z : bool; "
            f"assume {{ {' '.join(assume)} }} guarantee {{ {' '.join(guarantees)} }} }}")
    spec = spec_of(text)
    if prove_safety_realizable(spec) is not None:
        assert explicit_status(spec) is Status.REALIZABLE, text


def test_random_games_are_often_proved() -> None:
    # the comparison above is not vacuous: deterministic answers are proved
    proved = 0
    for c in range(3):
        spec = spec_of("contract Game { input a : bool; input b : 0..2; output y : 0..2; "
                       f"output z : bool; guarantee {{ init y = {c}; always a' -> y' = 1; "
                       "always !a' -> y' = 0; always z' <-> y' = 1; always !(y' = 2 && z'); } }")
        proved += prove_safety_realizable(spec) is not None
        assert explicit_status(spec) is Status.REALIZABLE
    assert proved == 3


def test_without_a_proof_the_engines_decide() -> None:
    # two robots that must both take the one free cell: no invariant, explicit says no
    spec = spec_of("contract W { input go : bool; output p, q : 0..2; guarantee { "
                   "init p = 0 && q = 2; always go' -> p' = 1 && q' = 1; "
                   "always !go' -> p' = p && q' = q; always !(p' = q'); } }")
    assert prove_safety_realizable(spec) is None
    dec = decide_consistency(spec, budget=30)
    assert dec.result.status is Status.UNREALIZABLE
    assert dec.tried[0].startswith("invariant -> unknown")

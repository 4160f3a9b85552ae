"""The one-player lasso search (engines/oneplayer.py) against the full explicit game.

Sound: every machine it returns passes verify and the full game agrees the
spec is realizable.  Complete on total deterministic environments: when
the full game says realizable, a lasso is found (the bounds exceed the
longest lasso the small state spaces below allow).
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from mcsynth.engines.base import InitSemantics, Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.engines.oneplayer import env_deterministic, synthesize_one_player, worth_trying
from mcsynth.formats.load import load_module, pick_contract
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from mcsynth.robots.contracts import system_contract
from mcsynth.robots.scenario import load_scenario
from mcsynth.strategy.verify import verify

from conftest import ENCODINGS

BOUNDS = (2, 4, 8, 16, 32, 64)


def _spec(text: str) -> GR1Spec:
    return pick_contract(parse_text(text)).to_spec()


def _random_spec(rng: random.Random, total: bool = True) -> str:
    """x: 0..3 moved by a random table of (x, y); random guarantees and goals."""
    lines = ["contract Rand {", "  input x : 0..3;", "  output y : 0..2;", "  assume {"]
    starts = rng.sample(range(4), rng.randint(1, 2))
    lines.append("    init " + " || ".join(f"x = {a}" for a in starts) + ";")
    for a in range(4):
        for b in range(3):
            if not total and rng.random() < 0.1:
                lines.append(f"    always x = {a} && y = {b} -> false;")
            else:
                lines.append(f"    always x = {a} && y = {b} -> x' = {rng.randrange(4)};")
    if rng.random() < 0.4:
        lines.append(f"    infinitely often x = {rng.randrange(4)};")
    lines += ["  }", "  guarantee {"]
    if rng.random() < 0.5:
        lines.append(f"    init y != {rng.randrange(3)};")
    for _ in range(rng.randint(0, 8)):
        a, b, d = rng.randrange(4), rng.randrange(3), rng.randrange(3)
        lines.append(f"    always !(x = {a} && y = {b} && y' = {d});")
    for _ in range(rng.randint(1, 3)):
        lines.append(f"    infinitely often x = {rng.randrange(4)} || y = {rng.randrange(3)};")
    lines += ["  }", "}"]
    return "\n".join(lines)


@pytest.mark.parametrize("seed", range(8))
def test_agrees_with_the_full_game_on_random_deterministic_specs(seed: int) -> None:
    rng = random.Random(seed)
    found = 0
    for _ in range(25):
        spec = _spec(_random_spec(rng))
        assert env_deterministic(spec)
        full = synthesize(spec, one_player=False, strategy=False)
        got = synthesize_one_player(spec, bounds=BOUNDS)
        if full.status is Status.REALIZABLE:
            assert got is not None, _random_spec(random.Random(seed))
            found += 1
        else:
            assert full.status is Status.UNREALIZABLE
            assert got is None
        if got is not None:
            assert got.strategy is not None
            assert verify(got.strategy, spec).ok
    assert found  # each seed exercises the search at least once


def test_never_wrong_when_the_environment_may_get_stuck() -> None:
    rng = random.Random(99)
    for _ in range(60):
        spec = _spec(_random_spec(rng, total=False))
        got = synthesize_one_player(spec, bounds=BOUNDS)
        if got is not None:
            assert synthesize(spec, one_player=False, strategy=False).status is Status.REALIZABLE
            assert got.strategy is not None and verify(got.strategy, spec).ok


ENV_GOAL = """
contract Dodge {
  input  x : bool;
  output y : bool;
  assume { init !x; always x' <-> y; infinitely often x; }
  guarantee { infinitely often false; }
}
"""


def test_a_loop_that_starves_an_environment_goal_wins() -> None:
    # the system can only win by keeping x false forever (the assumption fails)
    spec = _spec(ENV_GOAL)
    got = synthesize_one_player(spec, bounds=BOUNDS)
    assert got is not None and got.strategy is not None
    assert verify(got.strategy, spec).ok
    assert all(row[0] == 0 for row in got.strategy.state)


NONDET = """
contract Chooser {
  input  x : bool;
  output y : bool;
  assume { init !x; }
  guarantee { always y' <-> x'; infinitely often y || !x; }
}
"""


def test_an_environment_with_a_choice_is_left_to_the_full_game() -> None:
    spec = _spec(NONDET)
    assert not env_deterministic(spec)
    assert synthesize_one_player(spec, bounds=BOUNDS) is None
    assert synthesize(spec).status is Status.REALIZABLE


def test_holistic_system_contract_is_solved_as_a_one_player_game() -> None:
    sc = load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml")
    spec = system_contract(sc).to_spec()
    assert worth_trying(spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT)
    res = synthesize(spec)
    assert res.status is Status.REALIZABLE
    assert res.stats.get("method") == "one-player lasso"
    assert res.strategy is not None and verify(res.strategy, spec).ok
    # the full game agrees
    assert synthesize(spec, one_player=False, strategy=False).status is Status.REALIZABLE


def test_several_initial_valuations_get_a_lasso_each(tmp_path: Path) -> None:
    sc = load_scenario(ENCODINGS / "scenarios" / "table1_16_2_2.toml")
    spec = system_contract(sc).to_spec()
    got = synthesize_one_player(spec)
    assert got is not None and got.strategy is not None
    assert got.stats["initial_valuations"] == got.strategy.initial.size
    assert verify(got.strategy, spec).ok

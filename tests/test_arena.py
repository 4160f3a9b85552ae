"""The compressed arena of the explicit engine: its predecessor operators and attractors
equal the same operators computed directly on the uncompressed game graph, in both of
its modes (incremental, and layer-synchronous for small arenas)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.engines.arena import Arena
from mcsynth.engines.game import Game, build_game
from mcsynth.logic.parser import parse_text

from test_engines_common import random_specs


def _succ(game: Game) -> list[list[list[int]]]:
    """For each state, its env moves, each the list of answer states."""
    out = []
    for s in range(game.n_states):
        moves = []
        for mv in range(int(game.mv_ptr[s]), int(game.mv_ptr[s + 1])):
            moves.append([int(t) for t in game.ans_to[game.ans_ptr[mv]:game.ans_ptr[mv + 1]]])
        out.append(moves)
    return out


def _cpre(succ: list[list[list[int]]], z: np.ndarray) -> np.ndarray:
    return np.array([all(any(z[t] for t in mv) for mv in moves) for moves in succ], dtype=bool)


def _epre(succ: list[list[list[int]]], z: np.ndarray) -> np.ndarray:
    return np.array([any(all(z[t] for t in mv) for mv in moves) for moves in succ], dtype=bool)


def _check_arena(game: Game, seed: int) -> None:
    for dense in (False, True):
        _check_mode(game, seed, dense)


def _check_mode(game: Game, seed: int, dense: bool) -> None:
    # compressed whatever its size (small arenas are not, by default), against
    # the uncompressed arena in the other mode
    ar = Arena(game, compress_above=0)
    ar.dense = dense
    other = Arena(game, compress_above=game.ans_to.shape[0])
    other.dense = not dense
    succ = _succ(game)
    rng = np.random.default_rng(seed)
    n = game.n_states
    for _ in range(4):
        z = rng.random(n) < 0.5
        je = rng.random(n) < 0.5
        assert np.array_equal(ar.cpre(z), _cpre(succ, z))
        assert np.array_equal(ar.epre(z), _epre(succ, z))
        # mu Y. z | cpre(Y), by plain iteration
        y = np.zeros(n, dtype=bool)
        while True:
            y2 = z | _cpre(succ, y)
            if np.array_equal(y2, y):
                break
            y = y2
        got, layer = ar.attractor(z)
        assert np.array_equal(got, y)
        assert ((layer == 0) == (z | np.array([not m for m in succ], dtype=bool))).all()
        # the round each state joins is its distance in either mode
        assert np.array_equal(layer, other.attractor(z)[1])
        # nu X. z | (!je & cpre(X)), by plain iteration from the top
        x = np.ones(n, dtype=bool)
        while True:
            x2 = z | (~je & _cpre(succ, x))
            if np.array_equal(x2, x):
                break
            x = x2
        assert np.array_equal(ar.stay_or_reach(z, je), x)


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=random_specs(), seed=st.integers(0, 2**31))
def test_compressed_operators_match_the_game_graph(spec, seed) -> None:  # type: ignore[no-untyped-def]
    _check_arena(build_game(spec), seed)


def test_inputs_read_only_primed_compress() -> None:
    # `s` is picked afresh every step and read only primed by the safety
    # clauses: states that differ only in `s` share one core
    spec = parse_text("""
contract Sense {
  input  s : 0..3;
  output p : 0..4;
  assume { infinitely often s = 0; }
  guarantee {
    always s' = 0 -> p' = p;
    always p' = p || p' = p + 1 || p' + 1 = p;
    infinitely often p = 4;
  }
}""", "<test>").contracts[0].to_spec()
    game = build_game(spec)
    ar = Arena(game, compress_above=0)
    assert ar.k * 4 <= game.n_states
    # by default an arena this small is left uncompressed
    assert Arena(game).k == game.n_states
    _check_arena(game, 1)


@settings(max_examples=60, deadline=None, database=None)
@given(a=st.lists(st.integers(-5, 5), max_size=12), b=st.lists(st.integers(-5, 5), max_size=12))
def test_member_is_isin(a: list[int], b: list[int]) -> None:
    from mcsynth.engines.explicit import _member
    x, y = np.array(a, dtype=np.int64), np.array(b, dtype=np.int64)
    assert np.array_equal(_member(x, y), np.isin(x, y))


def _grow_sequence(game: Game, seed: int, lists: bool, dense: bool) -> list[np.ndarray]:
    from mcsynth.engines.arena import Growing
    ar = Arena(game, compress_above=0 if seed % 2 else game.ans_to.shape[0])
    ar.dense = dense
    grown = Growing(ar, lists=lists)
    rng = np.random.default_rng(seed)
    target = np.zeros(game.n_states, dtype=bool)
    out = []
    for _ in range(4):
        target |= rng.random(game.n_states) < 0.2
        grown.grow(target)
        out.append(grown.rank.copy())
    return out


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=random_specs(), seed=st.integers(0, 2**31))
def test_growing_attractor_on_lists_has_the_numpy_rounds(spec, seed) -> None:  # type: ignore[no-untyped-def]
    # the same states join in the same rounds, across a sequence of growing
    # targets, whether grown on Python lists or with numpy in either mode
    game = build_game(spec)
    want = _grow_sequence(game, seed, lists=False, dense=False)
    for lists, dense in ((False, True), (True, False), (True, True)):
        got = _grow_sequence(game, seed, lists=lists, dense=dense)
        assert all(np.array_equal(a, b) for a, b in zip(got, want))

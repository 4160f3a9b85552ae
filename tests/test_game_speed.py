"""Fast paths of game construction give the game the general path and enumeration give.

* untabulated disjunctions of literals (``t = i & p != j -> t' = k`` families
  over keys too wide for a truth table) are checked as one
  :class:`mcsynth.engines.clause_tables.LitFamily` family and fix the key of
  their consequent on the rows where they fire;
* joins of small specs are shared between builds (:func:`shared_join`);
* a join reading few source valuations answers from a table of all of them;
* fused table checks on few rows compute their indices by matrix products.

Random families are joined against brute-force enumeration; whole games (random
specs, the gr1c gridworlds, a shared-robot contract) are compared with the
game every fast path switched off gives (that path is held to enumeration by
tests/test_game_join.py), and the strategies synthesized on them are verified.
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mcsynth.engines.join as join_mod
import mcsynth.engines.move_tables as tables_mod
from mcsynth.engines.game import build_game
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join
from mcsynth.engines.move_tables import shared_join
from mcsynth.logic.evaluate import key
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.verify import verify
from mcsynth.logic.evaluate import compile_formula
from test_engines_common import random_specs
from test_game_join import _brute_game, _domains, _game_dict
from conftest import CORPUS

# tables of at most 2 cells: every family below stays a clause list; of at most
# 12: small tables index a key that a family over more keys also fixes
NO_TABLES = GameLimits(table_cells=2)
SOME_TABLES = GameLimits(table_cells=12)

# inputs p, t, b and outputs q, c: (declared domain, lowest value, size, direction);
# t does not start at 0, so codes offset by the lowest value are exercised
_VARS: dict[str, tuple[str, int, int, str]] = {
    "p": ("0..3", 0, 4, "input"), "t": ("2..5", 2, 4, "input"),
    "b": ("bool", 0, 2, "input"), "q": ("0..2", 0, 3, "output"),
    "c": ("bool", 0, 2, "output"),
}


@st.composite
def _literal(draw: Any, names: list[str]) -> str:
    name = draw(st.sampled_from(names))
    base, lo, size = _VARS[name.rstrip("'")][:3]
    if base == "bool":
        return name if draw(st.booleans()) else "!" + name
    value = draw(st.integers(lo, lo + size - 1))
    return f"{name} {draw(st.sampled_from(['=', '!=']))} {value}"


@st.composite
def _family(draw: Any, cur: list[str], nxt: list[str]) -> list[str]:
    """Clauses ``guard -> k' = c`` and plain disjunctions sharing their shape."""
    target = draw(st.sampled_from(nxt))
    base, lo, size = _VARS[target.rstrip("'")][:3]
    guard_keys = draw(st.lists(st.sampled_from(cur + nxt), min_size=1, max_size=3))
    out = []
    for _ in range(draw(st.integers(1, 6))):
        lits = [draw(_literal([k])) for k in guard_keys if k != target]
        if not lits:
            lits = [draw(_literal(cur))]
        if base == "bool":
            rhs = target if draw(st.booleans()) else "!" + target
        else:
            rhs = f"{target} = {draw(st.integers(lo, lo + size - 1))}"
        if draw(st.booleans()):
            out.append(" && ".join(lits) + " -> " + rhs)
        else:
            out.append(" || ".join(lits + [rhs]))
    return out


def _text(env: list[str], sys_: list[str]) -> str:
    decl = "".join(f"  {d} {n} : {b};\n" for n, (b, _, _, d) in _VARS.items())
    body = "".join(f"    always {c};\n" for c in env)
    gbody = "".join(f"    always {c};\n" for c in sys_)
    return (f"contract Fam {{\n{decl}  assume {{\n{body}    infinitely often p = 0;\n  }}\n"
            f"  guarantee {{\n{gbody}    infinitely often q = 0;\n  }}\n}}\n")


@st.composite
def _specs(draw: Any) -> GR1Spec:
    cur = list(_VARS)
    xp = [k + "'" for k, v in _VARS.items() if v[3] == "input"]
    yp = [k + "'" for k, v in _VARS.items() if v[3] == "output"]
    env = [c for _ in range(draw(st.integers(1, 2))) for c in draw(_family(cur, xp))]
    sys_ = [c for _ in range(draw(st.integers(0, 2))) for c in draw(_family(cur + xp, yp))]
    return parse_text(_text(env, sys_)).contracts[0].to_spec()


def _assert_join_is_enumeration(join: Join, clauses: Any, spec: GR1Spec, fixed: list[str],
                                bind: list[str], rows: int, seed: int) -> None:
    """On random contexts, ``join`` yields exactly the assignments of ``bind`` that
    the reference evaluator accepts among all of them (every context against the
    whole grid at once), in each of two runs (the second may retire checks)."""
    vmap = {v.name: v for v in spec.variables}
    doms = _domains(spec)
    rng = np.random.default_rng(seed)
    ctx = {k: rng.integers(doms[k][0], doms[k][0] + doms[k][1], rows) for k in fixed}
    grid = np.indices([doms[k][1] for k in bind]).reshape(len(bind), -1)
    m = grid.shape[1]
    a: dict[str, Any] = {k: np.repeat(v, m) for k, v in ctx.items()}
    a.update({k: np.tile(grid[i] + doms[k][0], rows) for i, k in enumerate(bind)})
    ok = np.ones(rows * m, dtype=bool)
    for c in clauses:
        ok &= np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(a), dtype=bool),
                              ok.shape)
    want = {(i // m,) + tuple(int(a[k][i]) for k in bind) for i in np.flatnonzero(ok)}
    for _ in range(2):
        src, bound = join.run(ctx, rows)
        got = {(int(src[i]),) + tuple(int(bound[k][i]) for k in bind)
               for i in range(src.shape[0])}
        assert got == want
        assert np.all(np.diff(src) >= 0), "rows leave the join in source order"


class _general_path:
    """Joins made inside the block evaluate each clause on its own; with ``every``
    they are also neither shared nor answered from context tables nor dense
    section tables, and fused table checks gather key by key."""

    def __init__(self, every: bool = False) -> None:
        self.every = every
        self.saved: dict[str, Any] = {}

    def __enter__(self) -> None:
        names = ["LIT_FAMILIES"] + (["_CTX_SPACE", "_FUSED_SMALL", "_SHARED_CELLS",
                                     "DENSE_CELLS"] if self.every else [])
        self.saved = {k: getattr(_owner(k), k) for k in names}
        join_mod.LIT_FAMILIES = False
        if self.every:
            join_mod._CTX_SPACE = join_mod._FUSED_SMALL = tables_mod.DENSE_CELLS = 0
            tables_mod._SHARED_CELLS = -1
        tables_mod._SHARED.clear()

    def __exit__(self, *exc: Any) -> None:
        for k, v in self.saved.items():
            setattr(_owner(k), k, v)
        tables_mod._SHARED.clear()


def _owner(name: str) -> Any:
    """The module whose setting ``name`` is (the join's or the move tables')."""
    return tables_mod if name in ("_SHARED_CELLS", "DENSE_CELLS") else join_mod


def _joins(spec: GR1Spec, limits: GameLimits) -> Iterator[tuple[Join, Any, list[str], list[str]]]:
    vmap = {v.name: v for v in spec.variables}
    doms = _domains(spec)
    cur = [v.name for v in spec.variables]
    xp = [key(v.name, True) for v in spec.inputs]
    yp = [key(v.name, True) for v in spec.outputs]
    for clauses, fixed, bind in ((spec.env_safety, cur, xp), (spec.sys_safety, cur + xp, yp)):
        yield Join(clauses, fixed, bind, doms, vmap, limits), clauses, fixed, bind


_SETTINGS = settings(max_examples=60, deadline=None, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@_SETTINGS
@given(spec=_specs(), seed=st.integers(0, 1 << 16), tabled=st.booleans())
def test_literal_families_join_like_enumeration(spec: GR1Spec, seed: int,
                                                tabled: bool) -> None:
    """Also with and without the context table (10 rows: the second run builds it)."""
    saved = join_mod._CTX_SPACE
    join_mod._CTX_SPACE = saved if tabled else 0
    try:
        for limits in (GameLimits(), NO_TABLES, SOME_TABLES):
            for join, clauses, fixed, bind in _joins(spec, limits):
                _assert_join_is_enumeration(join, clauses, spec, fixed, bind, rows=10,
                                            seed=seed)
                assert (join._ctx is not None) == (tabled and join._ctx_space > 0)
    finally:
        join_mod._CTX_SPACE = saved


def _edges(g: Any) -> np.ndarray:
    """Sorted ``(state code, x' code, answer code)`` rows; answer -1 lists every
    move (also those without answers), x' -1 every state (also env dead ends)."""
    src = g.codes[g.move_src()]
    mv = g.edge_move()
    none = -np.ones(g.n_states, dtype=np.int64)
    rows = np.concatenate([
        np.stack([src[mv], g.mv_x[mv], g.codes[g.ans_to]], axis=1),
        np.stack([src, g.mv_x, -np.ones_like(src)], axis=1),
        np.stack([g.codes, none, none], axis=1)])
    return rows[np.lexsort(rows.T[::-1])]


@_SETTINGS
@given(spec=_specs())
def test_literal_families_give_the_game_of_the_general_path(spec: GR1Spec) -> None:
    """Every valuation's env moves and answers, as the clause-by-clause plan finds
    them (that plan is held to enumeration by tests/test_game_join.py)."""
    for limits in (NO_TABLES, SOME_TABLES):
        with _general_path():
            want = _edges(build_game(spec, init_roots="all", limits=limits))
        assert np.array_equal(_edges(build_game(spec, init_roots="all", limits=limits)), want)


def test_a_literal_family_gives_the_enumerated_game() -> None:
    env = ["t = 3 && p != 1 -> t' = 3", "t = 4 && p != 2 -> t' = 4", "t = 2 -> t' != 2",
           "b' || p' = 3 || t' = 4", "p = 1 && b -> p' = 2", "p = 2 && !b -> p' = 0"]
    sys_ = ["q = 0 && c -> q' = 1", "p' = 3 && !c' -> q' = 2", "t' = 3 || c'"]
    spec = parse_text(_text(env, sys_)).contracts[0].to_spec()
    join = next(_joins(spec, NO_TABLES))[0]
    assert any(st.force for st in join.order)
    assert _game_dict(spec, NO_TABLES) == _brute_game(spec)


# a robot on a line of cells that keeps its target until it reaches it (the
# shared-robot contract's ``target = t & position != t -> target' = t``) over
# targets listed by a unary clause (the family also keeps cell 5, which the list
# forbids), and a make-way flag tying target to position
CELLS = 12
TARGETS = (0, 3, 7, 11)


def _robot_text() -> str:
    keep = "".join(f"    always target = {t} && position != {t} -> target' = {t};\n"
                   for t in TARGETS + (5,))
    listed = " || ".join(f"target' = {t}" for t in TARGETS)
    way = " || ".join(f"position' = {t} && target' = {t}" for t in TARGETS)
    moves = "".join(
        f"    always position = {i} && cmd = {c} -> position' = {j};\n"
        for i in range(CELLS)
        for c, j in (("stay", i), ("left", max(i - 1, 0)), ("right", min(i + 1, CELLS - 1))))
    return f"""
contract Robot {{
  input position : 0..{CELLS - 1};
  input target : 0..{CELLS - 1};
  input make_way : bool;
  output cmd : {{stay, left, right}};
  assume {{
    init position = 0 && target = {TARGETS[-1]} && !make_way;
{moves}{keep}    always {listed};
    always make_way' -> {way};
  }}
  guarantee {{
    init cmd = stay;
    always make_way' -> cmd' = stay;
    infinitely often position = target;
  }}
}}
"""


def _counts(spec: GR1Spec, limits: GameLimits) -> tuple[int, int, int]:
    g = build_game(spec, limits=limits)
    return g.n_states, g.n_moves, g.n_edges


@pytest.mark.parametrize("limits", [GameLimits(), GameLimits(table_cells=1 << 8)],
                         ids=["default", "small_tables"])
def test_target_family_fixes_the_target_and_keeps_the_game(limits: GameLimits) -> None:
    spec = parse_text(_robot_text()).contracts[0].to_spec()
    join = next(_joins(spec, limits))[0]
    steps = {st.var: st for st in join.order}
    if limits.table_cells < CELLS ** 3:
        # the keep-target group is too large to tabulate: a family fixes target'
        assert steps["target'"].force and steps["target'"].index is not None
    for join, clauses, fixed, bind in _joins(spec, limits):
        _assert_join_is_enumeration(join, clauses, spec, fixed, bind, rows=300, seed=11)
    with _general_path():
        want = build_game(spec, limits=limits)
    got = build_game(spec, limits=limits)
    assert (got.n_states, got.n_moves, got.n_edges) == (want.n_states, want.n_moves,
                                                         want.n_edges)
    assert np.array_equal(np.sort(got.codes), np.sort(want.codes))
    from mcsynth.synthesis.explicit import synthesize
    res = synthesize(spec, minimize=False)
    assert res.realizable and res.strategy is not None
    assert verify(res.strategy, spec).ok


@_SETTINGS
@given(spec=_specs())
def test_strategies_on_literal_families_verify(spec: GR1Spec) -> None:
    from mcsynth.synthesis.explicit import synthesize
    with _general_path():
        ref = synthesize(spec, strategy=False, limits=NO_TABLES)
    res = synthesize(spec, minimize=False, limits=NO_TABLES)
    assert res.status is ref.status
    if res.strategy is not None:
        assert verify(res.strategy, spec).ok


def _same_game(spec: GR1Spec, limits: GameLimits, roots: str = "both") -> None:
    with _general_path(every=True):
        want = build_game(spec, init_roots=roots, limits=limits)
    for _ in range(2):   # the second build reuses the shared joins and their tables
        got = build_game(spec, init_roots=roots, limits=limits)
        assert np.array_equal(_edges(got), _edges(want))
        assert np.array_equal(np.sort(got.codes[got.roots]), np.sort(want.codes[want.roots]))
        assert np.array_equal(got.env_init_x, want.env_init_x)


@_SETTINGS
@given(spec=random_specs(), roots=st.sampled_from(["both", "all"]))
def test_random_games_equal_the_general_path(spec: GR1Spec, roots: str) -> None:
    for limits in (GameLimits(), NO_TABLES):
        _same_game(spec, limits, roots)


GRIDWORLDS = sorted(p for p in (CORPUS / "gr1c").glob("*gridworld*.spc") if "dreach" not in p.name)


@pytest.mark.parametrize("path", GRIDWORLDS, ids=[p.stem for p in GRIDWORLDS])
def test_gridworld_games_equal_the_general_path_and_strategies_verify(path: Any) -> None:
    from mcsynth.synthesis.explicit import synthesize
    from mcsynth.formats.load import load_module
    spec = load_module(path).contracts[0].to_spec()
    _same_game(spec, GameLimits())
    with _general_path(every=True):
        ref = synthesize(spec, strategy=False)
    res = synthesize(spec)
    assert res.status is ref.status
    if res.strategy is not None:
        assert verify(res.strategy, spec).ok


def test_shared_joins_are_told_apart_by_domains_and_limits() -> None:
    """The same clause text over other domains or limits is another join."""
    def spec(hi: int) -> GR1Spec:
        return parse_text(f"""
contract D {{
  input x : 0..{hi};
  output y : 0..{hi};
  assume {{ init x = 0; always x' != x; }}
  guarantee {{ init y = 0; always y' != x'; always y = 1 -> y' != 0; }}
}}""").contracts[0].to_spec()
    small, big = spec(2), spec(3)
    for s in (small, big, small):
        for limits in (GameLimits(), NO_TABLES):
            assert _game_dict(s, limits) == _brute_game(s)
    a = shared_join(small.sys_safety, ["x", "y", "x'"], ["y'"], small.variables, GameLimits())
    b = shared_join(small.sys_safety, ["x", "y", "x'"], ["y'"], small.variables, GameLimits())
    c = shared_join(big.sys_safety, ["x", "y", "x'"], ["y'"], big.variables, GameLimits())
    d = shared_join(small.sys_safety, ["x", "y", "x'"], ["y'"], small.variables, NO_TABLES)
    assert a is b and c is not a and d is not a


def test_shared_robot_target_family_on_a_10x10_scenario() -> None:
    """The robust shared-robot contract of a 10x10 scenario with tables capped below
    its keep-target group: the family fixes target', the game is unchanged."""
    from mcsynth.engines.reduce import reduce_spec
    from mcsynth.flow.pipeline import FlowOptions, _steps_bound
    from mcsynth.robots.contracts import shared_robot_contract
    from mcsynth.robots.scenario import load_scenario
    from conftest import ROOT
    sc = load_scenario(ROOT / "encodings/scenarios/large_10x10_10_30.toml")
    opts = FlowOptions(robust=True)
    spec = shared_robot_contract(sc, robust=True, steps_bound=_steps_bound(sc, opts)).to_spec()
    red = reduce_spec(spec)
    assert red is not None
    limits = GameLimits(table_cells=1 << 16)
    join = next(_joins(red.spec, limits))[0]
    assert any(st.force for st in join.order)
    with _general_path(every=True):
        want = build_game(red.spec, limits=limits)
    got = build_game(red.spec, limits=limits)
    assert np.array_equal(_edges(got), _edges(want))


@pytest.mark.parametrize("n", [7, 20000])
def test_radix_matrices_code_like_the_column_encoder(n: int) -> None:
    """The BFS's radix matrices (one vectorized pass on few cells, Horner's rule
    row by row on many) give the codes and values of encode_cols/decode_codes."""
    from mcsynth.engines.codec import Radix, decode_codes, encode_cols
    from mcsynth.logic.domains import Domain, Variable
    vs = [Variable("a", Domain.int_range(-3, 4), "sys"), Variable("b", Domain.boolean(), "sys"),
          Variable("c", Domain.enum(("u", "v", "w")), "sys"),
          Variable("d", Domain.int_range(10, 16), "sys")]
    rng = np.random.default_rng(n)
    cols = {v.name: rng.integers(v.domain.lo, v.domain.hi + 1, n) for v in vs}
    rows = np.stack([cols[v.name] for v in vs])
    radix = Radix(vs)
    codes = encode_cols(vs, cols)
    assert np.array_equal(radix.encode(rows), codes)
    assert np.array_equal(radix.encode(rows.astype(np.int16)), codes)
    back = decode_codes(vs, codes)
    assert np.array_equal(radix.decode(codes), np.stack([back[v.name] for v in vs]))

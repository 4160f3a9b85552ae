"""The small-table paths of game construction give the game of the join planner.

Safety sections whose keys span a small grid are evaluated whole
(:mod:`mcsynth.engines.dense`) and answered from that table
(``move_tables.DenseJoin``); when both are, a BFS batch takes its moves and answers
straight from state codes (``move_tables.DenseMoves``).  One-hot encodings list
their next valuations (``exactly one`` clauses): their relations are tabulated
over the listed valuations (``move_tables.ListedMoves``).  The game must be the one
the join planner builds, array for array (states and their ids, CSR arrays,
roots, the input projection of env_init): on the gr1c grid worlds, on random
specs over int, enum and Boolean domains, and on edge cases.  The join path
is held to enumeration by tests/test_game_join.py.
"""

from __future__ import annotations

import glob
import itertools
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mcsynth.engines.move_tables as tables_mod
from mcsynth.engines.dense import TooLarge, dense_table
from mcsynth.engines.clause_tables import split_conjuncts
from mcsynth.engines.game import Game, build_game
from mcsynth.engines.game_limits import GameLimits
from mcsynth.formats.load import load_module
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from conftest import CORPUS

GRIDWORLDS = sorted(p for p in glob.glob(str(CORPUS / "gr1c" / "*gridworld*.spc"))
                    if "dreach" not in p)


class _path:
    """Inside the block every game is built with the small-table paths (``True``),
    only with tables over listed valuations (``"listed"``) or by the join planner
    alone (``False``), with no join shared from before."""

    def __init__(self, small: bool | str) -> None:
        self.small = small
        self.saved = tables_mod.DENSE_CELLS, tables_mod.LISTED_CELLS

    def __enter__(self) -> None:
        tables_mod.DENSE_CELLS = self.saved[0] if self.small is True else 0
        tables_mod.LISTED_CELLS = self.saved[1] if self.small else 0
        tables_mod._SHARED.clear()

    def __exit__(self, *exc: Any) -> None:
        tables_mod.DENSE_CELLS, tables_mod.LISTED_CELLS = self.saved
        tables_mod._SHARED.clear()


def _dense_sections() -> int:
    return sum(isinstance(j, tables_mod.DenseJoin) for j in tables_mod._SHARED.values())


def _arrays(g: Game) -> Iterator[tuple[str, Any]]:
    for name in ("codes", "mv_ptr", "mv_x", "ans_ptr", "ans_to", "roots", "env_init_x",
                 "xtable"):
        yield name, getattr(g, name)


def assert_same_game(a: Game, b: Game) -> None:
    for (name, x), (_, y) in zip(_arrays(a), _arrays(b)):
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.shape == y.shape and np.array_equal(x, y), name
    for k in ("states", "env_moves", "edges", "initial_states"):
        assert a.stats[k] == b.stats[k], k


def _both(spec: GR1Spec, **kw: Any) -> tuple[Game, Game, int]:
    """(small-table game, join path game, sections the dense path tabulated).

    The small-table game is built twice, searched at once from all candidate
    states (when they are few) and layer by layer: the two must agree."""
    with _path(True):
        g = build_game(spec, **kw)
        used = _dense_sections()
    saved = tables_mod._SMALL_EDGES
    tables_mod._SMALL_EDGES = 0
    try:
        with _path(True):
            layered = build_game(spec, **kw)
    finally:
        tables_mod._SMALL_EDGES = saved
    assert_same_game(g, layered)
    with _path(False):
        ref = build_game(spec, **kw)
        assert _dense_sections() == 0
    return g, ref, used


def _canonical(g: Game) -> None:
    """Moves of a state in ascending x' code, answers of a move in ascending y' code."""
    src, mv = g.move_src(), g.edge_move()
    y = g.codes[g.ans_to] % g.ysize
    assert np.all((src[1:] > src[:-1]) | (g.mv_x[1:] > g.mv_x[:-1]))
    assert np.all((mv[1:] > mv[:-1]) | (y[1:] > y[:-1]))


@pytest.mark.parametrize("path", GRIDWORLDS, ids=[Path(p).stem for p in GRIDWORLDS])
def test_gridworlds_dense_path_gives_the_join_game(path: str) -> None:
    spec = load_module(Path(path)).contracts[0].to_spec()
    g, ref, used = _both(spec)
    assert_same_game(g, ref)
    _canonical(g)
    # the integer-coded grid worlds tabulate both safety sections and the inits;
    # the one-hot ones list their next cells (and their env section is dense)
    ints = all(not v.domain.is_bool for v in spec.variables)
    assert g.stats["tables"] == ("dense" if ints else "listed")
    assert ref.stats["tables"] == "join"
    assert used >= (3 if ints else 1)
    with _path("listed"):
        assert_same_game(build_game(spec), ref)


def test_a_dropped_clause_is_caught() -> None:
    """The comparison above sees a dense path that loses one clause of a section."""
    spec = load_module(Path(GRIDWORLDS[3])).contracts[0].to_spec()   # 2x10, ints
    real = tables_mod.dense_table

    def lossy(formulas: Any, *args: Any) -> Any:
        return real(formulas[:-1], *args)
    tables_mod.dense_table = lossy    # type: ignore[assignment]
    try:
        g, ref, used = _both(spec)
    finally:
        tables_mod.dense_table = real
    assert used
    with pytest.raises(AssertionError):
        assert_same_game(g, ref)


def test_a_dropped_clause_of_a_listed_table_is_caught() -> None:
    """Likewise for the tables over listed valuations (a one-hot grid world)."""
    spec = load_module(Path(GRIDWORLDS[4])).contracts[0].to_spec()   # 2x10, one-hot
    real = tables_mod.listed_table

    def lossy(formulas: Any, *args: Any) -> Any:
        return real(formulas[1:], *args)
    tables_mod.listed_table = lossy    # type: ignore[assignment]
    try:
        with _path(True):
            g = build_game(spec)
    finally:
        tables_mod.listed_table = real
    with _path(False):
        ref = build_game(spec)
    assert g.stats["tables"] == "listed"
    with pytest.raises(AssertionError):
        assert_same_game(g, ref)


# ---------------------------------------------------------------------------
# random specs: int ranges not starting at 0, an enum, Booleans

_DECL = {"p": ("input", "1..3"), "e": ("input", "{lo, mid, hi}"), "a": ("input", "bool"),
         "q": ("output", "0..3"), "c": ("output", "{red, blue}"), "b": ("output", "bool")}
_VALUES = {"p": ["1", "2", "3"], "e": ["lo", "mid", "hi"], "q": ["0", "1", "2", "3"],
           "c": ["red", "blue"]}


@st.composite
def _atom(draw: Any, names: list[str]) -> str:
    n = draw(st.sampled_from(names))
    base = n.rstrip("'")
    if base in ("a", "b"):
        return n if draw(st.booleans()) else f"!{n}"
    kind = draw(st.integers(0, 5))
    if kind == 0 and base in ("p", "q"):
        other = draw(st.sampled_from([m for m in names if m.rstrip("'") in ("p", "q")]))
        return f"{n} = ({other} + 1) % 4" if base == "q" else f"{n} <= {other}"
    if kind == 1 and base in ("p", "q"):
        return f"{n} < {draw(st.sampled_from(_VALUES[base]))}"
    op = draw(st.sampled_from(["=", "!="]))
    return f"{n} {op} {draw(st.sampled_from(_VALUES[base]))}"


@st.composite
def _clause(draw: Any, guard: list[str], body: list[str]) -> str:
    """``g -> d1 | d2`` (a guarded move, as in grid worlds) or a free Boolean formula."""
    if draw(st.booleans()):
        g = " && ".join(draw(st.lists(_atom(guard), min_size=1, max_size=2)))
        terms = [" && ".join(draw(st.lists(_atom(body), min_size=1, max_size=2)))
                 for _ in range(draw(st.integers(1, 3)))]
        return f"{g} -> " + " || ".join(f"({t})" for t in terms)
    a, b = draw(_atom(guard + body)), draw(_atom(body))
    return draw(st.sampled_from([f"{a} || {b}", f"!({a} && {b})", f"{a} <-> {b}",
                                 f"{a} ^ {b}"]))


@st.composite
def small_specs(draw: Any) -> str:
    ins = draw(st.sampled_from([[], ["p"], ["e", "a"], ["p", "e", "a"]]))
    outs = draw(st.sampled_from([["q"], ["c", "b"], ["q", "c", "b"]]))
    cur = ins + outs
    xp = [n + "'" for n in ins]
    yp = [n + "'" for n in outs]
    lines = [f"  {_DECL[n][0]} {n} : {_DECL[n][1]};" for n in cur]
    assume = [f"init {draw(_atom(ins))};" for _ in range(draw(st.integers(0, 1)))] if ins \
        else []
    if xp:
        assume += [f"always {draw(_clause(cur, xp))};" for _ in range(draw(st.integers(0, 2)))]
    guarantee = [f"init {draw(_atom(cur))};" for _ in range(draw(st.integers(0, 2)))]
    guarantee += [f"always {draw(_clause(cur + xp, yp))};"
                  for _ in range(draw(st.integers(0, 4)))]
    return ("contract Rnd {\n" + "\n".join(lines) + "\n  assume {\n    "
            + "\n    ".join(assume) + "\n  }\n  guarantee {\n    " + "\n    ".join(guarantee)
            + "\n  }\n}\n")


_SETTINGS = settings(max_examples=80, deadline=None, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@_SETTINGS
@given(text=small_specs(), roots=st.sampled_from(["both", "env", "sys", "all"]))
def test_random_specs_dense_path_gives_the_join_game(text: str, roots: str) -> None:
    spec = parse_text(text).contracts[0].to_spec()
    g, ref, used = _both(spec, init_roots=roots)
    assert used >= 2, "every section of these specs is small enough to tabulate"
    assert_same_game(g, ref)
    _canonical(g)


@_SETTINGS
@given(text=small_specs())
def test_split_batches_give_the_same_game(text: str) -> None:
    """Batches of a few states (the rows of a batch over ``max_rows``) and the CSR
    gathers of rows that would not fit the padded tables: the same game."""
    spec = parse_text(text).contracts[0].to_spec()
    with _path(True):
        g = build_game(spec)
    tight = GameLimits(batch_rows=200, max_rows=600)
    g2, ref, _ = _both(spec, limits=tight)
    assert_same_game(g, g2)
    assert_same_game(g2, ref)


def _spec(body: str) -> GR1Spec:
    return parse_text("contract E {\n" + body + "\n}\n").contracts[0].to_spec()


@pytest.mark.parametrize("body", [
    # no inputs: one env move per state, to x' code 0
    "output q : 0..3;\n guarantee { init q = 0; always q' = (q + 1) % 4 || q' = q; }",
    # inputs but no env_safety: every x' is a move
    "input p : 1..3;\n output q : 0..3;\n assume { init p = 1; }\n"
    " guarantee { init q = 0; always q' != p'; }",
    # a system dead end (q = 3 has no answer) and an env dead end (p = 3 has no move)
    "input p : 1..3;\n output q : 0..3;\n assume { init p = 1; always p = 3 -> false;"
    " always p' >= p; }\n guarantee { init q = 0; always q' = q + 1; }",
    # no safety at all, no init: every valuation, every move
    "input a : bool;\n output c : {red, blue};",
    # an unsatisfiable init: no roots, an empty game
    "output q : 0..3;\n guarantee { init q = 0 && q = 1; always q' = q; }",
])
def test_edge_cases(body: str) -> None:
    spec = _spec(body)
    for roots in ("both", "all"):
        g, ref, used = _both(spec, init_roots=roots)
        assert used >= 2
        assert_same_game(g, ref)


def test_dead_ends_are_recorded() -> None:
    spec = _spec("input p : 1..3;\n output q : 0..3;\n assume { init p = 1;"
                 " always p = 3 -> false; always p' >= p; }\n"
                 " guarantee { init q = 0; always q' = q + 1; }")
    with _path(True):
        g = build_game(spec)
    moves = np.diff(g.mv_ptr)
    answers = np.diff(g.ans_ptr)
    p = g.decode(np.arange(g.n_states))["p"]
    assert np.all((moves == 0) == (p == 3))
    assert np.any(answers == 0)     # every move to q' = 4 does not exist


# ---------------------------------------------------------------------------
# one-hot specs: a Boolean per cell, ``exactly one`` cell each step

def _one_hot(cells: list[str], omit: set[str]) -> str:
    """``exactly one of`` the primed cells, leaving the ``omit`` ones out of every
    term (grid worlds leave obstacles out and forbid them by a clause of their own)."""
    keep = [c for c in cells if c not in omit]
    return " || ".join("(" + " && ".join((f"{c}'" if c == d else f"!{c}'") for c in keep) + ")"
                       for d in keep)


@st.composite
def one_hot_specs(draw: Any) -> str:
    ncell = draw(st.integers(2, 6))
    cells = [f"c{i}" for i in range(ncell)]
    nenv = draw(st.sampled_from([0, 2, 3]))
    envs = [f"d{i}" for i in range(nenv)]
    lines = [f"  input {d} : bool;" for d in envs] + [f"  output {c} : bool;" for c in cells]
    extra = draw(st.booleans())
    if extra:
        lines.append("  output m : 0..2;")
    omit = set(draw(st.lists(st.sampled_from(cells[1:]), max_size=1)))
    guarantee = []
    if draw(st.booleans()):     # the whole initial valuation, or just its cell
        guarantee.append("init " + " && ".join(["c0"] + [f"!{c}" for c in cells[1:]]))
    else:
        guarantee.append(f"init {draw(st.sampled_from(cells))}")
    guarantee.append(_one_hot(cells, omit))
    guarantee += [f"!{c}'" for c in omit]
    for c in cells:
        if draw(st.integers(0, 3)):
            nxt = draw(st.lists(st.sampled_from(cells), min_size=1, max_size=3, unique=True))
            guarantee.append(f"{c} -> (" + " || ".join(f"{n}'" for n in nxt) + ")")
    for d in envs:
        if draw(st.booleans()):
            guarantee.append(f"!({draw(st.sampled_from(cells))}' && {d}')")
    if extra:
        guarantee.append(f"c0' -> m' = {draw(st.integers(0, 2))}")
    assume = []
    if envs:
        assume.append(f"init {envs[0]} && " + " && ".join(f"!{d}" for d in envs[1:]))
        assume.append(_one_hot(envs, set()))
        for d in envs:
            if draw(st.booleans()):
                nxt = draw(st.lists(st.sampled_from(envs), min_size=1, max_size=2, unique=True))
                assume.append(f"{d} -> (" + " || ".join(f"{n}'" for n in nxt) + ")")
    body = lambda kind, cl: "\n    ".join(  # noqa: E731
        (c if c.startswith("init ") else f"always {c}") + ";" for c in cl)
    return ("contract OneHot {\n" + "\n".join(lines) + "\n  assume {\n    " + body("a", assume)
            + "\n  }\n  guarantee {\n    " + body("g", guarantee) + "\n  }\n}\n")


@_SETTINGS
@given(text=one_hot_specs(), roots=st.sampled_from(["both", "env", "sys"]))
def test_one_hot_specs_listed_path_gives_the_join_game(text: str, roots: str) -> None:
    spec = parse_text(text).contracts[0].to_spec()
    with _path("listed"):
        g = build_game(spec, init_roots=roots)
    g2, ref, _ = _both(spec, init_roots=roots)
    assert ref.stats["tables"] == "join"
    assert g.stats["tables"] == "listed"
    assert_same_game(g, ref)
    assert_same_game(g2, ref)
    _canonical(g)


# ---------------------------------------------------------------------------
# the tables themselves, against clause-by-clause evaluation on the whole grid

@_SETTINGS
@given(text=small_specs())
def test_dense_tables_are_enumeration(text: str) -> None:
    spec = parse_text(text).contracts[0].to_spec()
    vmap = {v.name: v for v in spec.variables}
    doms: dict[str, tuple[int, int]] = {}
    for v in spec.variables:
        doms[v.name] = doms[key(v.name, True)] = (v.domain.lo, v.domain.size)
    cur = [v.name for v in spec.variables]
    xp = [key(v.name, True) for v in spec.inputs]
    yp = [key(v.name, True) for v in spec.outputs]
    for clauses, fixed, bind in ((spec.env_safety, cur, xp), (spec.sys_safety, cur + xp, yp)):
        formulas = [f for c in clauses for f in split_conjuncts(c.formula)]
        ctx, table = dense_table(formulas, fixed, bind, doms, vmap, 1 << 16)
        keys = list(ctx) + bind
        assert set(ctx) <= set(fixed) and list(ctx) == [k for k in fixed if k in ctx]
        grid = list(itertools.product(*(range(doms[k][0], doms[k][0] + doms[k][1])
                                        for k in keys)))
        a = {k: np.array([row[i] for row in grid], dtype=np.int64) for i, k in enumerate(keys)}
        # keys the clauses do not read get any value: the table may not depend on them
        for k in fixed:
            a.setdefault(k, np.full(len(grid), doms[k][0], dtype=np.int64))
        want = np.ones(len(grid), dtype=bool)
        for c in clauses:
            want &= np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(a), dtype=bool),
                                    want.shape)
        assert table.shape == want.shape and np.array_equal(table, want)


def test_dense_tables_refuse_large_grids_and_stray_keys() -> None:
    spec = _spec("input p : 1..3;\n output q : 0..3;\n guarantee { always q' != p'; }")
    vmap = {v.name: v for v in spec.variables}
    doms = {k: (v.domain.lo, v.domain.size) for v in spec.variables
            for k in (v.name, v.name + "'")}
    f = spec.sys_safety[0].formula
    ctx, table = dense_table([f], ["p", "q", "p'"], ["q'"], doms, vmap, 12)
    assert ctx == ("p'",) and table.shape == (12,) and int(table.sum()) == 9
    with pytest.raises(TooLarge):
        dense_table([f], ["p", "q", "p'"], ["q'"], doms, vmap, 11)
    with pytest.raises(TooLarge):
        dense_table([f], ["p", "q"], ["q'"], doms, vmap, 1 << 16)

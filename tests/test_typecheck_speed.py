"""The fast path of ``build_contract`` agrees with the reference path.

:class:`mcsynth.logic.typecheck._FastChecker` checks and classifies a clause
in one memoized pass and declines (``_Slow``) whatever it does not accept;
the reference path (``_slow_clause``: check, classify, assumption rules in
separate walks) then decides and raises the exact error.  The property that
matters: whenever the fast path accepts a clause, the reference path accepts
it too with the same kind and an equal body, and whenever the reference
path rejects a clause, the fast path declines it.  Random formulas over a
small variable set (hypothesis), every clause of the generated scenario
contracts and of the spec corpus.  Speed itself is measured by
:func:`mcsynth.bench.contracts_bench.contracts_bench`, not here.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import get_args

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ENCODINGS
from mcsynth.errors import SpecError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.parser import parse_file
from mcsynth.logic.spec import Contract
from mcsynth.logic.typecheck import Kind, RawClause, _FastChecker, _Slow, _slow_clause
from mcsynth.robots.contracts import all_contracts
from mcsynth.robots.scenario import load_scenario

SCALE = int(os.environ.get("MCSYNTH_FUZZ_EXAMPLES", "200"))
SETTINGS = settings(max_examples=SCALE, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

VARS = [
    Variable("a", BOOL, "env"), Variable("b", BOOL, "sys"),
    Variable("x", Domain.int_range(0, 3), "env"), Variable("y", Domain.int_range(-1, 2), "sys"),
    Variable("c", Domain.enum(("red", "green")), "env"),
    Variable("d", Domain.enum(("up", "down", "green")), "sys"),
]
VARS_BY_NAME = {v.name: v for v in VARS}
KINDS: tuple[Kind, ...] = get_args(Kind)


def agree(rc: RawClause, vars_: dict[str, Variable]) -> str:
    """Compare both paths on one clause; the outcome's name, for coverage stats."""
    try:
        ref: tuple[str, Formula] | SpecError = _slow_clause(rc, vars_)
    except SpecError as e:
        ref = e
    try:
        fast = _FastChecker(vars_).clause(rc)
    except _Slow:
        assert not isinstance(ref, tuple) or _declined_legitimately(rc), (rc, ref)
        return "declined"
    assert isinstance(ref, tuple), f"fast path accepted what the reference rejects: {ref}"
    assert fast[0] == ref[0]
    assert fast[1] == ref[1]
    return "accepted"


def _declined_legitimately(rc: RawClause) -> bool:
    """The fast path may decline valid clauses only when they use temporal operators."""
    stack: list[Formula] = [rc.formula]
    while stack:
        n = stack.pop()
        if isinstance(n, Op):
            if n.op in ("X", "G", "F", "U", "R"):
                return True
            stack.extend(n.args)
    return False


def formulas() -> st.SearchStrategy[Formula]:
    names = st.builds(Name, st.sampled_from(["a", "b", "x", "y", "c", "d", "red", "up", "zz"]),
                      st.booleans())
    consts = st.builds(Const, st.one_of(st.booleans(), st.integers(-2, 5),
                                        st.sampled_from(["red", "green", "up", "blue"])))
    leaves = st.one_of(names, consts)

    def extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
        un = st.builds(lambda o, a: Op(o, (a,)), st.sampled_from(["!", "neg", "X", "G", "F"]),
                       children)
        bi = st.builds(lambda o, a, b: Op(o, (a, b)),
                       st.sampled_from(["&", "|", "->", "<->", "^", "=", "!=", "<", ">=",
                                        "+", "-", "*", "%", "U", "R"]), children, children)
        nary = st.builds(lambda o, xs: Op(o, tuple(xs)), st.sampled_from(["&", "|"]),
                         st.lists(children, min_size=2, max_size=4))
        ite = st.builds(lambda c, a, b: Op("ite", (c, a, b)), children, children, children)
        return st.one_of(un, bi, nary, ite)

    return st.recursive(leaves, extend, max_leaves=12)


@SETTINGS
@given(formulas(), st.sampled_from(["assume", "guarantee"]), st.sampled_from(KINDS))
def test_fast_path_agrees_on_random_formulas(f: Formula, side: str, kind: Kind) -> None:
    agree(RawClause(side, kind, f), VARS_BY_NAME)  # type: ignore[arg-type]


@SETTINGS
@given(st.sampled_from(["a", "b", "x", "y", "c", "d"]), st.booleans(),
       st.one_of(st.integers(-3, 6), st.sampled_from(["red", "green", "up", "down", "blue"])),
       st.sampled_from(["=", "!="]), st.sampled_from(["assume", "guarantee"]),
       st.sampled_from(KINDS))
def test_fast_path_agrees_on_atoms(name: str, primed: bool, value: int | str, op: str,
                                   side: str, kind: Kind) -> None:
    # atoms are what the generators emit; literal ranges and enum values matter here
    f = Op(op, (Name(name, primed), Name(value) if isinstance(value, str) else Const(value)))
    agree(RawClause(side, kind, Op("G", (f,))), VARS_BY_NAME)  # type: ignore[arg-type]
    agree(RawClause(side, kind, f), VARS_BY_NAME)  # type: ignore[arg-type]


def _reclauses(c: Contract) -> list[RawClause]:
    out: list[RawClause] = []
    for side, assertion in (("assume", c.assumptions), ("guarantee", c.guarantees)):
        for kind, cl in assertion.clauses():
            f = cl.formula
            wrapped = {"init": f, "safety": Op("G", (f,)),
                       "justice": Op("G", (Op("F", (f,)),))}[kind]
            out.append(RawClause(side, kind, cl.formula, cl.loc))  # type: ignore[arg-type]
            out.append(RawClause(side, "auto", wrapped, cl.loc))  # type: ignore[arg-type]
    return out


@pytest.mark.parametrize("scenario", ["paper_fig2.toml", "table1_16_4_8.toml"])
def test_fast_path_agrees_on_generated_contracts(scenario: str) -> None:
    s = load_scenario(ENCODINGS / "scenarios" / scenario)
    for c in all_contracts(s, robust=True).values():
        vars_ = {v.name: v for v in c.inputs + c.outputs}
        outcomes = {agree(rc, vars_) for rc in _reclauses(c)}
        assert outcomes == {"accepted"}  # generated clauses never need the slow path


def test_fast_path_agrees_on_the_spec_corpus() -> None:
    files = sorted((ENCODINGS / "specs").glob("*.mcs"))
    assert files
    for p in files:
        for c in parse_file(p).contracts:
            vars_ = {v.name: v for v in c.inputs + c.outputs}
            for rc in _reclauses(c):
                agree(rc, vars_)


# ---------------------------------------------------------------- the AST's cheaper nodes

def test_nodes_keep_their_equality_semantics() -> None:
    import pickle
    from mcsynth.errors import Loc

    here, there = Loc("a.mcs", 1, 1), Loc("b.mcs", 9, 9)
    a = Op("&", (Name("a", False, here), Op("=", (Name("x"), Const(1)), here)))
    b = Op("&", (Name("a", False, there), Op("=", (Name("x"), Const(1)))), there)
    assert a == b and hash(a) == hash(b)  # locations take no part
    assert Const(True) != Const(1) and Const(0) != Const(False)
    assert Op("=", (Name("x"), Const(True))) != Op("=", (Name("x"), Const(1)))
    assert Name("x") != Name("x", True) and Op("!", (Name("x"),)) != Name("x")
    assert {a: 1}[b] == 1
    # a cached hash never travels: str hashes differ between processes
    c = pickle.loads(pickle.dumps(a))
    assert c == a and "_hash" not in c.__dict__ and c.args[0].loc == here
    with pytest.raises(AttributeError):
        a.op = "|"  # type: ignore[misc]


# ---------------------------------------------------------------- the batched BFS

@pytest.mark.parametrize("path", sorted((ENCODINGS / "scenarios").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_batched_bfs_gives_the_scenarios_step_bound(path: Path) -> None:
    from mcsynth.robots.contracts import _bfs_rows, _steps_bound

    s = load_scenario(path)
    assert _steps_bound(s) == s.steps_bound()
    g = s.grid
    if g.ncells <= 100:
        assert (_bfs_rows(g, range(g.ncells)) == g.distance_matrix()).all()


def test_contracts_bench_row_is_complete() -> None:
    # plumbing only (the numbers belong in results/contracts_bench.md): this
    # checkout as its own baseline, on the smallest scenario
    from conftest import ROOT
    from mcsynth.bench.contracts_bench import PARTS, bench_contracts

    row = bench_contracts(ENCODINGS / "scenarios" / "table1_9_2_2.toml", reps=1, baseline=ROOT)
    s = load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml")
    assert row["clauses"] == sum(len(c.assumptions) + len(c.guarantees)
                                 for c in all_contracts(s).values())
    for key in PARTS + ("total",):
        assert row[f"{key}_s"] > 0 and row[f"base_{key}_s"] > 0
    assert row["speedup"] > 0

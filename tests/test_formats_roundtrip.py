"""Round trips native -> gr1c -> native and native -> slugs -> native.

Specs the target format can say give an *equal* contract back (equality
ignores locations and labels); specs it cannot say literally (arithmetic,
``^``, comparisons of two variables, negative literals) give an *equivalent*
one: every clause has the same truth table over its variables' domains.
Specs come from ``encodings/specs/*.mcs`` (globbed at test time) and from
hypothesis-generated contracts built through ``build_contract``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ENCODINGS
from mcsynth.errors import SpecError
from mcsynth.formats._common import free_names
from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.formats.slugs import (
    parse_slugsin, parse_structuredslugs, write_slugsin, write_structuredslugs,
)
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op, walk
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import SECTIONS, Contract
from mcsynth.logic.typecheck import RawClause, build_contract


# ---------------------------------------------------------------- semantic comparison

def table(f: Formula, vars_: dict[str, Variable], names: list[tuple[str, bool]]) -> np.ndarray:
    doms = [vars_[n].domain for n, _ in names]
    grid = np.indices(tuple(d.size for d in doms) or (1,), dtype=np.int64)
    a = {key(n, p): grid[i] + doms[i].lo for i, (n, p) in enumerate(names)}
    return np.broadcast_to(np.asarray(compile_formula(f, vars_)(a), dtype=bool), grid.shape[1:])


def equivalent(f: Formula, g: Formula, vars_: dict[str, Variable]) -> bool:
    names = sorted(set(free_names(f)) | set(free_names(g)))
    return bool(np.array_equal(table(f, vars_, names), table(g, vars_, names)))


def assert_equivalent(a: Contract, b: Contract) -> None:
    assert [(v.name, v.domain, v.owner) for v in a.variables] == \
        [(v.name, v.domain, v.owner) for v in b.variables]
    vars_ = {v.name: v for v in a.variables}
    sa, sb = a.to_spec(), b.to_spec()
    for s in SECTIONS:
        ca, cb = sa.section(s), sb.section(s)
        assert len(ca) == len(cb), s
        for x, y in zip(ca, cb):
            assert equivalent(x.formula, y.formula, vars_), (s, x.formula, y.formula)


def gr1c_literal(c: Contract) -> bool:
    """Does gr1c have syntax for every atom of ``c`` as it is?"""
    vars_ = {v.name: v for v in c.variables}
    for _, cl in c.to_spec().all_clauses():
        for n in walk(cl.formula):
            if isinstance(n, Op) and (n.op in ("^", "ite") or n.op in CMP_OPS and not (
                    isinstance(n.args[0], Name) and isinstance(n.args[1], Const)
                    and not vars_[n.args[0].name].domain.is_bool
                    and (not isinstance(n.args[1].value, int)
                         or n.args[1].value >= vars_[n.args[0].name].domain.lo))):
                return False
    return True


def slugs_literal(c: Contract) -> bool:
    """Does structured slugs have syntax for every atom of ``c`` as it is?"""
    vars_ = {v.name: v for v in c.variables}

    def num_ok(f: Formula) -> bool:
        if isinstance(f, Const):
            return isinstance(f.value, int) and not isinstance(f.value, bool) and f.value >= 0
        if isinstance(f, Name):
            d = vars_[f.name].domain
            return d.is_int and d.lo >= 0
        return f.op == "+" and all(num_ok(a) for a in f.args)

    for _, cl in c.to_spec().all_clauses():
        for n in walk(cl.formula):
            if not isinstance(n, Op):
                continue
            if n.op == "ite":
                return False
            if n.op in CMP_OPS:
                a, b = n.args
                if isinstance(a, Name) and vars_[a.name].domain.is_bool:
                    return False
                if isinstance(a, Name) and isinstance(b, Const):
                    d = vars_[a.name].domain
                    # negative ranges are shifted to 0; a literal below the range folds
                    if d.is_enum or isinstance(b.value, int) and b.value >= min(d.lo, 0):
                        continue
                    return False
                if isinstance(a, Name) and isinstance(b, Name) and vars_[a.name].domain.is_enum:
                    continue
                if not (num_ok(a) and num_ok(b)):
                    return False
    return True


# ---------------------------------------------------------------- generated contracts

@st.composite
def variables(draw: st.DrawFn) -> list[Variable]:
    n = draw(st.integers(1, 4))
    out = []
    for i in range(n):
        kind = draw(st.sampled_from(["bool", "int", "enum"]))
        if kind == "bool":
            d = BOOL
        elif kind == "int":
            lo = draw(st.integers(-3, 3))
            d = Domain.int_range(lo, lo + draw(st.integers(0, 4)))
        else:
            d = Domain.enum([f"e{i}v{j}" for j in range(draw(st.integers(1, 3)))])
        out.append(Variable(f"v{i}", d, draw(st.sampled_from(["env", "sys"]))))
    return out


def atoms(vs: list[Variable], primable: set[str], exotic: bool) -> st.SearchStrategy[Formula]:
    def primed(v: Variable) -> st.SearchStrategy[bool]:
        return st.booleans() if v.name in primable else st.just(False)

    choices: list[st.SearchStrategy[Formula]] = [st.sampled_from([Const(True), Const(False)])]
    for v in vs:
        d = v.domain
        if d.is_bool:
            choices.append(st.builds(Name, st.just(v.name), primed(v)))
        elif d.is_int:
            choices.append(st.builds(
                lambda p, op, k, v=v: Op(op, (Name(v.name, p), Const(k))),
                primed(v), st.sampled_from(sorted(CMP_OPS)), st.integers(d.lo, d.hi)))
        else:
            choices.append(st.builds(
                lambda p, op, k, v=v: Op(op, (Name(v.name, p), Const(v.domain.values[k]))),
                primed(v), st.sampled_from(["=", "!="]), st.integers(0, d.size - 1)))
    if exotic:
        ints = [v for v in vs if v.domain.is_int]
        bools = [v for v in vs if v.domain.is_bool]
        for v in ints:
            for w in ints:
                choices.append(st.builds(
                    lambda p, q, op, k, v=v, w=w: Op(op, (Name(v.name, p),
                                                          Op("+", (Name(w.name, q), Const(k))))),
                    primed(v), primed(w), st.sampled_from(sorted(CMP_OPS)), st.integers(-2, 2)))
            choices.append(st.builds(
                lambda p, k, v=v: Op("<", (Name(v.name, p), Const(k))),
                primed(v), st.integers(v.domain.lo - 2, v.domain.hi + 2)))
        for v in bools:
            for w in bools:
                choices.append(st.builds(lambda p, v=v, w=w: Op("=", (Name(v.name, p),
                                                                      Name(w.name))), primed(v)))
    return st.one_of(choices)


def formulas(vs: list[Variable], primable: set[str], exotic: bool) -> st.SearchStrategy[Formula]:
    ops = ["&", "|", "->", "<->"] + (["^"] if exotic else [])
    return st.recursive(
        atoms(vs, primable, exotic),
        lambda sub: st.one_of(
            sub.map(lambda f: Op("!", (f,))),
            st.builds(lambda op, a, b: Op(op, (a, b)), st.sampled_from(ops), sub, sub),
            st.builds(lambda a, b, c: Op("&", (a, b, c)), sub, sub, sub),
        ),
        max_leaves=6)


@st.composite
def contracts(draw: st.DrawFn, exotic: bool = False) -> Contract:
    vs = draw(variables())
    env = [v for v in vs if v.owner == "env"]
    every = {v.name for v in vs}
    raw: list[RawClause] = []
    plan = [("assume", "init", env, set()), ("assume", "safety", vs, {v.name for v in env}),
            ("assume", "justice", vs, set()), ("guarantee", "init", vs, set()),
            ("guarantee", "safety", vs, every), ("guarantee", "justice", vs, set())]
    for side, kind, pool, primable in plan:
        if not pool:
            continue
        for f in draw(st.lists(formulas(pool, primable, exotic), max_size=2)):
            raw.append(RawClause(side, kind, f))  # type: ignore[arg-type]
    return build_contract("H", vs, raw)


_SETTINGS = settings(max_examples=40, deadline=None, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@_SETTINGS
@given(contracts())
def test_gr1c_round_trip_is_exact(c: Contract) -> None:
    back = parse_gr1c(write_gr1c(c), "h.spc").contracts[0]
    assert back == c


@_SETTINGS
@given(contracts(exotic=True))
def test_gr1c_round_trip_keeps_the_meaning(c: Contract) -> None:
    back = parse_gr1c(write_gr1c(c), "h.spc").contracts[0]
    assert_equivalent(c, back)
    if gr1c_literal(c):
        assert back == c


@_SETTINGS
@given(contracts())
def test_slugs_round_trip_is_exact(c: Contract) -> None:
    back = parse_structuredslugs(write_structuredslugs(c), "h.structuredslugs").contracts[0]
    assert back == c


@_SETTINGS
@given(contracts(exotic=True))
def test_slugs_round_trip_keeps_the_meaning(c: Contract) -> None:
    back = parse_structuredslugs(write_structuredslugs(c), "h.structuredslugs").contracts[0]
    assert_equivalent(c, back)
    if slugs_literal(c):
        assert back == c


def bits_of(c: Contract, codes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The slugsin (bit) assignment for value codes of ``c``'s variables."""
    out: dict[str, np.ndarray] = {}
    for v in c.variables:
        for primed in (False, True):
            k = key(v.name, primed)
            if k not in codes:
                continue
            if v.domain.is_bool:
                out[k] = codes[k]
                continue
            rel = codes[k] - v.domain.lo
            nbits = 0
            while 2 ** nbits <= v.domain.size - 1:
                nbits += 1
            for i in range(nbits):
                out[key(f"{v.name}_bit{i}", primed)] = (rel >> i) & 1
    return out


@_SETTINGS
@given(contracts(exotic=True))
def test_slugsin_bit_blasting_keeps_the_meaning(c: Contract) -> None:
    back = parse_slugsin(write_slugsin(c), "h.slugsin").contracts[0]
    vars_ = {v.name: v for v in c.variables}
    bvars = {v.name: v for v in back.variables}
    names = [(v.name, p) for v in c.variables for p in (False, True)]
    doms = [vars_[n].domain for n, _ in names]
    grid = np.indices(tuple(d.size for d in doms), dtype=np.int64)
    codes = {key(n, p): grid[i] + doms[i].lo for i, (n, p) in enumerate(names)}
    bits = bits_of(c, codes)
    sa, sb = c.to_spec(), back.to_spec()
    for s in SECTIONS:
        if s.endswith("justice"):
            assert len(sa.section(s)) == len(sb.section(s))
            pairs = zip(sa.section(s), sb.section(s))
            for x, y in pairs:
                ex = np.broadcast_to(compile_formula(x.formula, vars_)(codes), grid.shape[1:])
                ey = np.broadcast_to(compile_formula(y.formula, bvars)(bits), grid.shape[1:])
                assert np.array_equal(ex, ey)
            continue
        fa = np.broadcast_to(compile_formula(sa.formula(s), vars_)(codes), grid.shape[1:])
        fb = np.broadcast_to(compile_formula(sb.formula(s), bvars)(bits), grid.shape[1:])
        assert np.array_equal(fa, fb), s


# ---------------------------------------------------------------- the native corpus

def _native_files() -> list[Path]:
    return sorted((ENCODINGS / "specs").glob("*.mcs")) if (ENCODINGS / "specs").is_dir() else []


def _native_contracts() -> list[tuple[Path, Contract]]:
    from mcsynth.logic.parser import parse_file
    out = []
    for p in _native_files():
        try:
            m = parse_file(p)
        except SpecError:
            continue  # malformed on purpose: the parser's own tests cover those
        out += [(p, c) for c in m.contracts]
    return out


_CORPUS = _native_contracts()


@pytest.mark.skipif(not _CORPUS, reason="no encodings/specs/*.mcs yet")
@pytest.mark.parametrize("path,contract", _CORPUS,
                         ids=[f"{p.name}:{c.name}" for p, c in _CORPUS] or None)
def test_native_corpus_round_trips_through_gr1c(path: Path, contract: Contract) -> None:
    try:
        text = write_gr1c(contract)
    except SpecError as e:
        pytest.skip(f"gr1c cannot express it: {e.message}")
    back = parse_gr1c(text, "x.spc").contracts[0]
    assert_equivalent(contract, back)
    if gr1c_literal(contract):
        assert back == contract


@pytest.mark.skipif(not _CORPUS, reason="no encodings/specs/*.mcs yet")
@pytest.mark.parametrize("path,contract", _CORPUS,
                         ids=[f"{p.name}:{c.name}" for p, c in _CORPUS] or None)
def test_native_corpus_round_trips_through_slugs(path: Path, contract: Contract) -> None:
    try:
        text = write_structuredslugs(contract)
    except SpecError as e:
        pytest.skip(f"slugs cannot express it: {e.message}")
    back = parse_structuredslugs(text, "x.structuredslugs").contracts[0]
    assert_equivalent(contract, back)
    if slugs_literal(contract):
        assert back == contract


def test_native_printer_round_trip_of_a_gr1c_corpus_file() -> None:
    from conftest import CORPUS
    from mcsynth.formats.gr1c import read_gr1c
    from mcsynth.logic.parser import parse_text
    from mcsynth.logic.printer import format_contract
    p = CORPUS / "gr1c" / "examples_counter.spc"
    if not p.exists():
        pytest.skip("no peer corpus")
    c = read_gr1c(p).contracts[0]
    native = parse_text(format_contract(c), "x.mcs").contracts[0]
    assert native == c
    assert parse_gr1c(write_gr1c(native), "y.spc").contracts[0] == c

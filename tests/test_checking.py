"""The explicit lasso search and the SAT BMC agree, and their lassos replay."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings, strategies as st

from mcsynth.checking.bmc import find_lasso_bmc
from mcsynth.checking.fragment import always, eventually, holds_on_lasso, normalize, persist, recur
from mcsynth.checking.lasso import find_lasso
from mcsynth.errors import SpecError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable

P = Variable("p", BOOL, "env")
Q = Variable("q", BOOL, "sys")
N = Variable("n", Domain.int_range(0, 2), "sys")
VARS = (P, Q, N)


def op(o: str, *a: Formula) -> Op:
    return Op(o, tuple(a))


cur_atoms: list[Formula] = [Name("p"), Name("q"), op("=", Name("n"), Const(1)),
                            op("<", Name("n"), Const(2))]
next_atoms: list[Formula] = cur_atoms + [Name("p", True), Name("q", True),
                          op("=", Name("n", True), op("+", Name("n"), Const(1)))]


def props(atoms: list[Formula]) -> st.SearchStrategy[Formula]:
    return st.recursive(
        st.sampled_from(atoms),
        lambda sub: st.one_of(st.builds(lambda f: op("!", f), sub),
                              st.builds(lambda f, g: op("&", f, g), sub, sub),
                              st.builds(lambda f, g: op("|", f, g), sub, sub)),
        max_leaves=3)


temporal_atoms = st.one_of(
    props(cur_atoms),
    st.builds(always, props(next_atoms)),
    st.builds(recur, props(cur_atoms)),
    st.builds(eventually, props(cur_atoms)),
    st.builds(persist, props(cur_atoms)),
)

ltl = st.recursive(
    temporal_atoms,
    lambda sub: st.one_of(st.builds(lambda f: op("!", f), sub),
                          st.builds(lambda f, g: op("&", f, g), sub, sub),
                          st.builds(lambda f, g: op("|", f, g), sub, sub),
                          st.builds(lambda f, g: op("->", f, g), sub, sub)),
    max_leaves=5)


@settings(max_examples=200, deadline=None)
@given(ltl)
def test_explicit_and_bmc_agree_and_replay(f0: Formula) -> None:
    for f in (f0, op("!", f0)):
        ex = find_lasso(f, VARS)
        sat = find_lasso_bmc(f, VARS)
        assert ex.status == sat.status, (f, ex, sat)
        for r in (ex, sat):
            if r.status == "sat":
                assert r.lasso is not None
                assert holds_on_lasso(f, VARS, r.lasso.trace, r.lasso.loop), (f, r)


def test_closed_form_cases() -> None:
    p = Name("p")
    # GF p & FG !p is unsatisfiable; G(p -> p') & init p & F !p too
    assert find_lasso(op("&", recur(p), persist(op("!", p))), VARS).status == "unsat"
    f = op("&", op("&", p, always(op("->", p, Name("p", True)))), eventually(op("!", p)))
    assert find_lasso(f, VARS).status == "unsat"
    assert find_lasso_bmc(f, VARS).status == "unsat"
    # a counter that must increase forever cannot exist over 0..2
    inc = always(op("=", Name("n", True), op("+", Name("n"), Const(1))))
    assert find_lasso(inc, VARS).status == "unsat"
    assert find_lasso_bmc(inc, VARS).status == "unsat"
    # but one that wraps does, with a loop of length three
    wrap = always(op("=", Name("n", True), op("%", op("+", Name("n"), Const(1)), Const(3))))
    r = find_lasso(op("&", wrap, recur(op("=", Name("n"), Const(2)))), VARS)
    assert r.status == "sat" and r.lasso is not None
    assert len(r.lasso.trace) - r.lasso.loop == 3


def test_outside_the_fragment_is_rejected() -> None:
    with pytest.raises(SpecError):
        normalize(op("U", Name("p"), Name("q")))
    with pytest.raises(SpecError):
        normalize(Name("p", True))


def test_explicit_reports_unknown_beyond_its_limit() -> None:
    big = tuple(Variable(f"v{i}", Domain.int_range(0, 9), "sys") for i in range(5))
    f: Any = recur(op("&", op("=", Name("v0"), Name("v4")),
                      op("=", op("+", Name("v1"), Name("v2")), Name("v3"))))
    assert find_lasso(f, big).status == "unknown"
    assert find_lasso_bmc(f, big).status == "sat"


@settings(max_examples=200, deadline=None)
@given(ltl)
def test_lemma_refutation_is_sound(f0: Formula) -> None:
    from mcsynth.checking.lemmas import refute
    for f in (f0, op("!", f0)):
        r = refute(f, VARS)
        if r.status == "unsat":
            assert find_lasso(f, VARS).status == "unsat", f

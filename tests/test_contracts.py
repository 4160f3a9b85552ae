"""Laws of the contract algebra on random small GR(1) contracts (hypothesis)."""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, assume, given, settings, strategies as st

from mcsynth.checking.fragment import holds_on_lasso
from mcsynth.contracts import (
    TraceContract, compose, conjoin, equivalent, quotient, refines, saturate, valid,
)
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import Assertion, Clause, Contract

P = Variable("p", BOOL, "env")
Q = Variable("q", BOOL, "sys")
R = Variable("r", BOOL, "sys")
ALL = (P, Q, R)


def op(o: str, *a: Formula) -> Op:
    return Op(o, tuple(a))


def props(names: list[str], primed: bool) -> st.SearchStrategy[Formula]:
    leaves: list[Formula] = [Name(n) for n in names] + [Const(True)]
    if primed:
        leaves += [Name(n, True) for n in names]
    return st.recursive(
        st.sampled_from(leaves),
        lambda sub: st.one_of(st.builds(lambda f: op("!", f), sub),
                              st.builds(lambda f, g: op("&", f, g), sub, sub),
                              st.builds(lambda f, g: op("|", f, g), sub, sub)),
        max_leaves=3)


def clauses(names: list[str], primed: bool, n: int) -> st.SearchStrategy[tuple[Clause, ...]]:
    return st.lists(props(names, primed), max_size=n).map(lambda fs: tuple(Clause(f) for f in fs))


@st.composite
def contracts(draw: Any) -> Contract:
    ins, outs = draw(st.sampled_from([((P,), (Q,)), ((P,), (R,)), ((Q,), (R,)), ((P, Q), (R,))]))
    names = [v.name for v in ins + outs]
    a = Assertion(draw(clauses([v.name for v in ins], False, 1)),
                  draw(clauses(names, True, 1)), draw(clauses(names, False, 1)))
    g = Assertion(draw(clauses(names, False, 1)), draw(clauses(names, True, 1)),
                  draw(clauses(names, False, 1)))
    return Contract("C", ins, outs, a, g)


SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(contracts(), contracts())
def test_composition_is_commutative(c1: Contract, c2: Contract) -> None:
    assert equivalent(compose(c1, c2), compose(c2, c1)) is True


@SETTINGS
@given(contracts(), contracts(), contracts())
def test_composition_is_associative(c1: Contract, c2: Contract, c3: Contract) -> None:
    left = compose(compose(c1, c2), c3)
    right = compose(c1, compose(c2, c3))
    assert equivalent(left, right) is True


@SETTINGS
@given(contracts(), contracts())
def test_quotient_composed_with_divisor_refines(c: Contract, c2: Contract) -> None:
    r = refines(compose(quotient(c, c2), c2), c)
    assert r.holds is True, r


@SETTINGS
@given(contracts())
def test_refinement_is_reflexive(c: Contract) -> None:
    assert refines(c, c).holds is True


@SETTINGS
@given(contracts(), contracts(), contracts())
def test_refinement_is_transitive(c1: Contract, c2: Contract, c3: Contract) -> None:
    # conjunction is a lower bound, so these chains always exist
    lo, mid = conjoin(c1, c2, c3), conjoin(c2, c3)
    assert refines(lo, mid).holds is True
    assert refines(mid, c3).holds is True
    assert refines(lo, c3).holds is True
    r12, r23 = refines(c1, c2).holds, refines(c2, c3).holds
    if r12 and r23:
        assert refines(c1, c3).holds is True


@SETTINGS
@given(contracts())
def test_saturation_keeps_the_implementations(c: Contract) -> None:
    t, s = TraceContract.from_contract(c), saturate(c)
    assert s.A == t.A
    assert valid(op("<->", op("->", t.A, t.G), op("->", s.A, s.G)), ALL).status == "unsat"
    assert equivalent(s, saturate(s)) is True


@SETTINGS
@given(contracts(), contracts())
def test_refinement_counterexamples_replay(c1: Contract, c2: Contract) -> None:
    r = refines(c1, c2)
    assume(r.holds is False)
    s1, s2 = saturate(c1), saturate(c2)
    lasso = (r.assumptions if r.failed_half == "assumptions" else r.guarantees).lasso
    assert lasso is not None
    if r.failed_half == "assumptions":
        # a word of A' outside A
        assert holds_on_lasso(s2.A, ALL, lasso.trace, lasso.loop)
        assert not holds_on_lasso(s1.A, ALL, lasso.trace, lasso.loop)
    else:
        assert holds_on_lasso(op("&", s2.A, s1.G), ALL, lasso.trace, lasso.loop)
        assert not holds_on_lasso(s2.G, ALL, lasso.trace, lasso.loop)


def test_explicit_and_bmc_agree_on_algebra() -> None:
    p, q = Name("p"), Name("q")
    c1 = Contract("C1", (P,), (Q,), Assertion(justice=(Clause(p),)),
                  Assertion(safety=(Clause(op("->", p, Name("q", True))),), justice=(Clause(q),)))
    c2 = Contract("C2", (P,), (Q,), Assertion(), Assertion(justice=(Clause(q),)))
    for m in ("explicit", "bmc"):
        assert refines(c1, c2, method=m).holds is False  # c1 assumes GF p, c2 nothing
        assert refines(c2, c1, method=m).holds is False
        assert refines(compose(c1, c2), compose(c2, c1), method=m).holds is True

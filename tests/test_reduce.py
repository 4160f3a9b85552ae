"""The cone-of-influence reduction (mcsynth.engines.reduce): same verdicts as the full
game and as the brute-force reference, lifted strategies verified against the original
spec, and the fallback when the dropped clauses do constrain the game."""

from __future__ import annotations

from typing import Any, Literal

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mcsynth.engines.base import InitSemantics, Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.engines.reduce import reduce_spec, unobserved_outputs
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.logic.typecheck import RawClause, build_contract
from mcsynth.strategy.verify import verify

from reference_solver import realizable
from test_engines_common import _formulas, random_specs

ALL_ENV = InitSemantics.ALL_ENV_EXIST_SYS_INIT
_CNT = Variable("cnt", Domain.int_range(0, 2), "sys")


def _spec(text: str) -> GR1Spec:
    return parse_text(text, "<test>").contracts[0].to_spec()


@st.composite
def _with_counter(draw: Any) -> GR1Spec:
    """A random spec plus an output ``cnt`` only system clauses read (maybe unsatisfiable)."""
    base = draw(random_specs())
    allv = base.variables + (_CNT,)
    cnt, cnt1 = Name("cnt"), Name("cnt", True)
    raws: list[RawClause] = []
    sections: tuple[tuple[Literal["assume", "guarantee"],
                          Literal["init", "safety", "justice"], tuple[Clause, ...]], ...] = (
        ("assume", "init", base.env_init), ("guarantee", "init", base.sys_init),
        ("assume", "safety", base.env_safety), ("guarantee", "safety", base.sys_safety),
        ("assume", "justice", base.env_justice), ("guarantee", "justice", base.sys_justice))
    for side, kind, clauses in sections:
        raws += [RawClause(side, kind, c.formula) for c in clauses]
    raws.append(RawClause("guarantee", "init", Op("=", (cnt, Const(0)))))
    # counting: cnt' is cnt + 1 (saturating) when a random condition holds, else 0
    cond: Formula = draw(_formulas(base.variables, False))
    step = Op("=", (cnt1, Op("+", (cnt, Const(1)))))
    raws.append(RawClause("guarantee", "safety", Op("->", (
        Op("&", (cond, Op("<", (cnt, Const(2))))), step))))
    raws.append(RawClause("guarantee", "safety", Op("->", (
        Op("!", (cond,)), Op("=", (cnt1, Const(0)))))))
    if draw(st.booleans()):
        # a guarantee tying cnt to another output: lifting may fail, the full game decides
        raws.append(RawClause("guarantee", "safety", Op("->", (
            Op("=", (cnt1, Const(2))), draw(_formulas(base.variables, True))))))
    return build_contract("Counted", allv, raws).to_spec()


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=_with_counter())
def test_reduction_agrees_with_full_game_and_reference(spec: GR1Spec) -> None:
    assert "cnt" in unobserved_outputs(spec)
    full = synthesize(spec, reduce=False)
    red = synthesize(spec, reduce=True, counterstrategy=False)
    assert red.status is full.status
    assert (red.status is Status.REALIZABLE) == realizable(spec, ALL_ENV)
    if red.status is Status.REALIZABLE:
        assert red.strategy is not None
        assert [v.name for v in red.strategy.variables] == \
            [v.name for v in spec.inputs + spec.outputs]
        assert verify(red.strategy, spec, ALL_ENV).ok


def test_steps_counter_shrinks_the_game() -> None:
    spec = _spec("""
contract Walk {
  input  go : bool;
  output pos : 0..3;
  output steps : 0..3;
  assume { infinitely often go; }
  guarantee {
    init pos = 0 && steps = 0;
    always !go' -> pos' = pos;
    always pos' = pos || pos' = pos + 1 || pos' + 1 = pos;
    always pos' != pos && steps < 3 -> steps' = steps + 1;
    always pos' = pos -> steps' = steps;
    always pos' != pos && steps = 3 -> steps' = 3;
    infinitely often pos = 3;
    infinitely often pos = 0;
  }
}""")
    assert unobserved_outputs(spec) == ("steps",)
    red = reduce_spec(spec)
    assert red is not None and [v.name for v in red.spec.variables] == ["go", "pos"]
    full = synthesize(spec, reduce=False)
    small = synthesize(spec)
    assert full.status is small.status is Status.REALIZABLE
    assert small.stats["states"] < full.stats["states"]
    assert small.stats["reduced_outputs"] == ["steps"]
    assert small.strategy is not None and verify(small.strategy, spec, ALL_ENV).ok


def test_lifting_fails_then_the_full_game_decides() -> None:
    # `c` is read only by guarantees, but those forbid y from the second step
    # on: the reduced
    # game (GF y) is realizable, its strategy cannot be lifted, and the full
    # game is unrealizable.
    spec = _spec("""
contract Trap {
  input  x : bool;
  output y : bool;
  output c : bool;
  guarantee {
    init c;
    always c';
    always c' -> !y;
    infinitely often y;
  }
}""")
    assert unobserved_outputs(spec) == ("c",)
    red = reduce_spec(spec)
    assert red is not None
    reduced = synthesize(red.spec)
    assert reduced.status is Status.REALIZABLE and reduced.strategy is not None
    assert red.lift(reduced.strategy) is None
    res = synthesize(spec)
    assert res.status is Status.UNREALIZABLE
    assert res.counterstrategy is not None


def test_observed_outputs_are_kept() -> None:
    spec = _spec("""
contract Seen {
  input  x : bool;
  output y : bool;
  assume { always y -> x'; }
  guarantee { infinitely often y; }
}""")
    assert unobserved_outputs(spec) == ()
    assert reduce_spec(spec) is None


def test_outputs_tied_to_kept_next_values_are_not_dropped() -> None:
    # one-hot positions: `a` is read by no goal, but its clause ties it to the
    # next value of `b`, so it is the system's state and stays in the game
    spec = _spec("""
contract OneHot {
  output a : bool;
  output b : bool;
  guarantee {
    init a && !b;
    always a -> a' || b';
    infinitely often b;
  }
}""")
    assert unobserved_outputs(spec) == ("a",)
    assert reduce_spec(spec) is None
    assert synthesize(spec).status is Status.REALIZABLE


@settings(max_examples=30, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=_with_counter())
def test_lift_table_filled_at_once_or_on_demand_gives_one_machine(spec: GR1Spec) -> None:
    # small step tables are filled whole before the search, large ones as the search
    # meets their contexts; both must pick the same values
    from mcsynth.engines import reduce as reduce_mod
    red = reduce_spec(spec)
    assume(red is not None)
    assert red is not None
    res = synthesize(red.spec, reduce=False, minimize=False, verify=False,
                     counterstrategy=False)
    if res.strategy is None:
        return
    eager = red.lift(res.strategy)
    saved = reduce_mod._EAGER_ROWS
    reduce_mod._EAGER_ROWS = 0
    try:
        lazy = red.lift(res.strategy)
    finally:
        reduce_mod._EAGER_ROWS = saved
    assert (eager is None) == (lazy is None)
    if eager is not None and lazy is not None:
        assert (eager.state == lazy.state).all() and (eager.trans_to == lazy.trans_to).all()
        assert (eager.trans_ptr == lazy.trans_ptr).all() and (eager.initial == lazy.initial).all()

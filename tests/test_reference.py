"""The explicit engine against the brute-force reference on random tiny specs.

Hypothesis draws specs over at most five Boolean variables with every
section populated at random (liveness on both sides, realizable or not);
the explicit engine and :mod:`tests.reference_solver` must agree on
realizability under every initial-state semantics.  Realizable: the
strategy passes the independent ``verify``.  Unrealizable: the
counterstrategy, replayed against random system choices, makes the system
lose in a way the reference interpreter confirms (an illegal initial
state, a dead end, or a lasso on which every assumption holds infinitely
often and some goal never holds), and the unrealizable core is minimal.
"""

from __future__ import annotations

import random
from typing import Any, Mapping, Sequence

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.engines.base import InitSemantics, Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.synthesis.explicit import unrealizable_core
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.synthesis.counter import replay
from mcsynth.strategy.verify import verify

from tests.reference_solver import ev, holds, realizable

SEMANTICS = list(InitSemantics)


def _formula(draw: Any, atoms: Sequence[Name], depth: int) -> Formula:
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        if draw(st.integers(0, 9)) == 0:
            return Const(draw(st.booleans()))
        a = draw(st.sampled_from(list(atoms)))
        return Op("!", (a,)) if draw(st.booleans()) else a
    op = draw(st.sampled_from(["&", "|", "->", "<->", "!"]))
    if op == "!":
        return Op("!", (_formula(draw, atoms, depth - 1),))
    return Op(op, (_formula(draw, atoms, depth - 1), _formula(draw, atoms, depth - 1)))


@st.composite
def specs(draw: Any) -> GR1Spec:
    ne = draw(st.integers(1, 2))
    ns = draw(st.integers(1, 5 - ne if ne < 3 else 2))
    ns = min(ns, 3)
    ins = tuple(Variable(f"x{i}", BOOL, "env") for i in range(ne))
    outs = tuple(Variable(f"y{i}", BOOL, "sys") for i in range(ns))
    cur_in = [Name(v.name) for v in ins]
    cur_all = cur_in + [Name(v.name) for v in outs]
    nxt_in = [Name(v.name, True) for v in ins]
    nxt_all = nxt_in + [Name(v.name, True) for v in outs]

    def clauses(atoms: Sequence[Name], lo: int, hi: int, depth: int = 2) -> tuple[Clause, ...]:
        n = draw(st.integers(lo, hi))
        return tuple(Clause(_formula(draw, atoms, depth)) for _ in range(n))

    def guarded(cur: Sequence[Name], nxt: Sequence[Name], lo: int, hi: int) -> tuple[Clause, ...]:
        # transition rules mostly read "if now ... then next ...", as real specs do
        n = draw(st.integers(lo, hi))
        out = []
        for _ in range(n):
            if draw(st.integers(0, 2)):
                out.append(Clause(Op("->", (_formula(draw, cur, 1), _formula(draw, nxt, 0)))))
            else:
                out.append(Clause(_formula(draw, list(cur) + list(nxt), 2)))
        return tuple(out)

    return GR1Spec(
        variables=ins + outs,
        env_init=clauses(cur_in, 0, 1, 1),
        sys_init=clauses(cur_all, 0, 1, 1),
        env_safety=guarded(cur_all, nxt_in, 0, 2),
        sys_safety=guarded(cur_all + nxt_in, nxt_all[len(ins):], 0, draw(st.sampled_from([1, 3]))),
        env_justice=clauses(cur_all, 0, 2, 1),
        sys_justice=clauses(cur_all, 0, 2, 1),
        name="random")


def _codes(val: Mapping[str, Any], spec: GR1Spec) -> dict[str, int]:
    return {v.name: v.domain.encode(val[v.name]) for v in spec.variables if v.name in val}


def _check_play(spec: GR1Spec, cs: Any, seed: int) -> None:
    rng = random.Random(seed)

    def choice(cur: Any, inputs: Any, legal: Sequence[Mapping[str, Any]]) -> Any:
        return rng.choice(list(legal)) if legal else None

    play = replay(cs, spec, choice)
    assert play.kind in ("init", "deadlock", "liveness")
    trace = [_codes(v, spec) for v in play.trace]
    if play.kind == "init":
        return
    # the environment kept its safety assumption on every step it took
    for t in range(len(trace) - 1):
        a = dict(trace[t])
        a.update({k + "'": v for k, v in trace[t + 1].items()})
        if len(trace[t + 1]) == len(spec.variables):
            assert holds(spec.sys_safety, a), "a legal answer broke sys_safety"
        env_only = {k: v for k, v in a.items() if not k.endswith("'") or
                    k[:-1] in {x.name for x in spec.inputs}}
        assert holds(spec.env_safety, env_only)
    if play.kind == "liveness":
        assert play.loop is not None
        loop = trace[play.loop:]
        # closing the loop is an environment move too
        a = dict(trace[-1])
        a.update({k + "'": v for k, v in trace[play.loop].items()})
        assert holds(spec.env_safety, a) and holds(spec.sys_safety, a)
        for c in spec.env_justice:
            assert any(ev(c.formula, s) for s in loop), "an assumption fails on the loop"
        assert any(not any(ev(c.formula, s) for s in loop) for c in spec.sys_justice), \
            "every goal holds on the loop"


def _fits(spec: GR1Spec, init: InitSemantics) -> GR1Spec:
    if init is InitSemantics.ONE_SIDE_INIT and spec.env_init and spec.sys_init:
        return spec.with_sections(sys_init=())
    return spec


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs(), st.sampled_from(SEMANTICS), st.integers(0, 1000))
def test_engine_agrees_with_reference(spec: GR1Spec, init: InitSemantics, seed: int) -> None:
    spec = _fits(spec, init)
    expect = realizable(spec, init)
    r = synthesize(spec, init=init)
    assert r.status is (Status.REALIZABLE if expect else Status.UNREALIZABLE), r.reason
    if r.realizable:
        assert r.strategy is not None
        if not (init is InitSemantics.ONE_SIDE_INIT and spec.sys_init):
            res = verify(r.strategy, spec, init)
            assert res.ok, res.message
        else:
            # the strategy picked one state of sys_init; it must satisfy it
            assert r.strategy.initial.shape[0] == 1
            s = r.strategy.valuation(int(r.strategy.initial[0]))
            assert holds(spec.sys_init, _codes(s, spec))
        assert r.stats["strategy_states"] <= r.stats["strategy_states_before"]
    else:
        assert r.counterstrategy is not None
        _check_play(spec, r.counterstrategy, seed)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs())
def test_core_is_minimal_and_unrealizable(spec: GR1Spec) -> None:
    init = InitSemantics.ALL_ENV_EXIST_SYS_INIT
    if realizable(spec, init):
        return
    core = unrealizable_core(spec, init=init)
    ids = {id(c) for c in core}

    def only(keep: set[int]) -> GR1Spec:
        return spec.with_sections(**{s: tuple(c for c in spec.section(s) if id(c) in keep)
                                     for s in ("sys_init", "sys_safety", "sys_justice")})

    assert not realizable(only(ids), init)
    for c in core:
        assert realizable(only(ids - {id(c)}), init), f"{c} is not needed in the core"


def test_reference_closed_form() -> None:
    """The reference itself: a system that must copy the input one step late wins;
    one that must predict it loses."""
    x = Variable("x", BOOL, "env")
    y = Variable("y", BOOL, "sys")
    copy = GR1Spec((x, y), sys_safety=(Clause(Op("<->", (Name("y", True), Name("x")))),))
    predict = GR1Spec((x, y), sys_safety=(Clause(Op("<->", (Name("y"), Name("x", True)))),))
    assert realizable(copy)
    assert not realizable(predict)
    # Mealy: the system sees x' before choosing y'
    same = GR1Spec((x, y), sys_safety=(Clause(Op("<->", (Name("y", True), Name("x", True)))),))
    assert realizable(same, InitSemantics.ALL_INIT)
    for init in SEMANTICS:
        assert synthesize(copy, init=init).realizable
        assert not synthesize(predict, init=init).realizable


@pytest.mark.parametrize("init", SEMANTICS)
def test_liveness_on_both_sides(init: InitSemantics) -> None:
    """GF x -> GF y with y' <-> x': realizable; without the assumption, not."""
    x = Variable("x", BOOL, "env")
    y = Variable("y", BOOL, "sys")
    follow = Clause(Op("<->", (Name("y", True), Name("x", True))))
    spec = GR1Spec((x, y), sys_safety=(follow,), env_justice=(Clause(Name("x")),),
                   sys_justice=(Clause(Name("y")),))
    assert realizable(spec, init) and synthesize(spec, init=init).realizable
    bare = spec.with_sections(env_justice=())
    assert not realizable(bare, init) and not synthesize(bare, init=init).realizable

"""verify()'s guard-aware clause evaluation: same verdicts as the definition.

The fast path splits clauses into (guard, body) pieces, matches equality
guards by a sorted join and prunes valuations with context-free pieces; these
tests check that it changes no verdict (against the brute-force reference of
``test_verify``), that the split preserves each clause's meaning, and the
ONE_SIDE_INIT reading of a nonempty SYSINIT (existential, as gr1c defines it).
Speed is measured by ``mcsynth.bench.engine_bench``, not here.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mcsynth.bench.engine_bench import robot_spec
from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op, conj, eq
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.guarded import cached_pieces
from mcsynth.strategy.replay import replay
from mcsynth.strategy.verify import verify
from test_verify import agrees_with_brute, atoms_next, formulas

P = Variable("p", Domain.int_range(0, 3), "env")
Q = Variable("q", BOOL, "env")
C = Variable("c", Domain.enum(("s", "u", "d")), "sys")


def _family(table: dict[tuple[int, int], int]) -> list[Clause]:
    """``p = i & c = j -> p' = table[i, j]``: the robot's motion-clause shape."""
    return [Clause(Op("->", (conj([eq(Name("p"), Const(i)), eq(Name("c"), Const(C.domain.values[j]))]),
                             eq(Name("p", True), Const(t)))))
            for (i, j), t in sorted(table.items())]


@st.composite
def guarded_cases(draw: Any) -> tuple[GR1Spec, Mealy]:
    cells = list(itertools.product(range(4), range(3)))
    table = draw(st.dictionaries(st.sampled_from(cells), st.integers(0, 3)))
    safety = _family(table)
    if draw(st.booleans()):  # a context-free piece: prunes (p', q') once
        safety.append(Clause(Op("<->", (Name("q", True), Op(">", (Name("p", True), Const(1)))))))
    if draw(st.booleans()):  # a guard mixing a known value with a free one
        safety.append(Clause(Op("->", (conj([Name("q"), Op("<", (Name("p", True), Const(2)))]),
                                       Op("!", (Name("q", True),))))))
    spec = GR1Spec(
        variables=(P, Q, C), env_init=(Clause(eq(Name("p"), Const(0))),),
        sys_init=(), env_safety=tuple(safety),
        sys_safety=(Clause(Op("!=", (Name("c", True), Const("d")))),) if draw(st.booleans())
        else (),
        sys_justice=(Clause(eq(Name("p"), Const(3))),) if draw(st.booleans()) else ())
    k = draw(st.integers(1, 10))
    states = [[draw(st.integers(0, 3)), draw(st.integers(0, 1)), draw(st.integers(0, 2))]
              for _ in range(k)]
    succ = [sorted(set(draw(st.lists(st.integers(0, k - 1), max_size=8)))) for _ in range(k)]
    initial = sorted(set(draw(st.lists(st.integers(0, k - 1), min_size=1, max_size=4))))
    return spec, Mealy.from_lists((P, Q), (C,), states, [0] * k, initial, succ)


@settings(max_examples=200, deadline=None)
@given(guarded_cases())
def test_guarded_families_agree_with_brute_force(case: tuple[GR1Spec, Mealy]) -> None:
    agrees_with_brute(*case)


@settings(max_examples=200, deadline=None)
@given(formulas(atoms_next, 3), st.sampled_from(["cur", "all", "none"]))
def test_pieces_preserve_the_clause(f: Formula, known_set: str) -> None:
    variables = {v.name: v for v in (Variable("a", BOOL, "env"), Variable("b", BOOL, "env"),
                                     Variable("x", BOOL, "sys"))}
    keys = [key(n, pr) for n in variables for pr in (False, True)]
    known = {"cur": lambda k: not k.endswith("'"), "all": lambda k: True,
             "none": lambda k: False}[known_set]
    pieces = cached_pieces([Clause(f)], variables, known)
    whole = compile_formula(f, variables)
    for bits in itertools.product((0, 1), repeat=len(keys)):
        a = dict(zip(keys, bits))
        split = all((p.guard is not None and not compile_formula(p.guard, variables)(a))
                    or compile_formula(p.body, variables)(a) for p in pieces)
        assert bool(whole(a)) == bool(split)
        for p in pieces:
            assert p.guard is None or all(known(k) for k in p.guard_reads)


def test_robot_strategy_passes_and_broken_copies_fail() -> None:
    from mcsynth.synthesis.registry import get_engine
    spec = robot_spec(3)
    m = get_engine("explicit").synthesize(spec).strategy
    assert m is not None and verify(m, spec).ok
    rng = np.random.default_rng(3)
    kinds = set()
    for _ in range(12):
        to = m.trans_to.copy()
        e = int(rng.integers(to.size))
        to[e] = (to[e] + 1 + int(rng.integers(m.n_nodes - 1))) % m.n_nodes
        bad = Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, to)
        r = verify(bad, spec)
        if not r.ok:
            kinds.add(r.kind)
            assert replay(spec, r, bad) is None, r
    assert kinds & {"deadlock", "safety"}, kinds


# ---------------------------------------------------------------------------
# ONE_SIDE_INIT: a nonempty SYSINIT is existential, a nonempty ENVINIT universal

A = Variable("a", BOOL, "env")
X = Variable("x", BOOL, "sys")


def _machine(states: list[list[int]], initial: list[int]) -> Mealy:
    succ = [list(range(len(states)))] * len(states)
    return Mealy.from_lists((A,), (X,), states, [0] * len(states), initial, succ)


def test_one_side_sys_init_needs_one_initial_node() -> None:
    spec = GR1Spec(variables=(A, X), sys_init=(Clause(Op("!", (Name("x"),))),))
    one = _machine([[0, 0], [1, 0]], [0])
    assert verify(one, spec, InitSemantics.ONE_SIDE_INIT).ok
    # the other semantics still demand every state of sys_init
    assert not verify(one, spec, InitSemantics.ALL_INIT).ok
    none = _machine([[0, 0], [1, 0]], [])
    r = verify(none, spec, InitSemantics.ONE_SIDE_INIT)
    assert not r.ok and r.kind == "init" and replay(spec, r, none) is None
    wrong = _machine([[0, 1], [1, 0]], [0])
    r = verify(wrong, spec, InitSemantics.ONE_SIDE_INIT)
    assert not r.ok and r.kind == "init" and replay(spec, r, wrong) is None


def test_one_side_env_init_is_universal() -> None:
    spec = GR1Spec(variables=(A, X), env_init=(Clause(Op("!", (Name("a"),))),))
    r = verify(_machine([[0, 0], [1, 0]], [0]), spec, InitSemantics.ONE_SIDE_INIT)
    assert not r.ok and r.kind == "init"  # the state a=0, x=1 has no initial node
    both = _machine([[0, 0], [0, 1], [1, 0]], [0, 1])
    # both initial nodes answer a=0: only the init check is at stake here
    assert verify(both, spec, InitSemantics.ONE_SIDE_INIT, deterministic=False).ok


def test_one_side_with_both_sides_is_an_error() -> None:
    spec = GR1Spec(variables=(A, X), env_init=(Clause(Name("a")),),
                   sys_init=(Clause(Name("x")),))
    with pytest.raises(McsynthError, match="ONE_SIDE_INIT"):
        verify(_machine([[1, 1]], [0]), spec, InitSemantics.ONE_SIDE_INIT)

"""Mission timing as SMT (:func:`mcsynth.engines.smt.check_timing`) against closed forms,
and the Z3 encoder's integer semantics against the vectorized evaluator."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcsynth.engines.smt import Z3Encoder, check_timing
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import GR1Spec

S = "@start"


@given(legs=st.lists(st.integers(0, 20), min_size=1, max_size=5), slack=st.integers(-3, 3),
       handover=st.integers(0, 2))
@settings(max_examples=30, deadline=None, database=None)
def test_one_robot_chain_arrives_at_the_prefix_sums(legs: list[int], slack: int,
                                                    handover: int) -> None:
    tasks = [f"T{i}" for i in range(len(legs))]
    travel = {"R": {((S if i == 0 else tasks[i - 1]), t): c
                    for i, (t, c) in enumerate(zip(tasks, legs))}}
    # earliest arrival at task i: the legs so far plus a handover at each earlier task
    earliest = [sum(legs[:i + 1]) + handover * i for i in range(len(legs))]
    last = tasks[-1]
    res = check_timing(travel, {"R": tasks}, {last: earliest[-1] + slack}, handover=handover)
    assert res.ok is (slack >= 0)
    if res.ok:
        assert [res.arrival[t] for t in tasks] == earliest
    else:
        # every leg and every wait up to the last task, and its deadline, are needed
        assert f"deadline {last} <= {earliest[-1] + slack}" in res.core
        assert sum(1 for c in res.core if c.startswith("travel")) == len(legs)


def test_precedence_across_robots_delays_the_later_task() -> None:
    travel = {"R1": {(S, "A"): 5}, "R2": {(S, "B"): 1}}
    res = check_timing(travel, {"R1": ["A"], "R2": ["B"]}, {}, precedence=[("A", "B")])
    assert res.ok and res.departure["B"] == 5 and res.arrival["B"] == 6
    bad = check_timing(travel, {"R1": ["A"], "R2": ["B"]}, {"B": 5}, precedence=[("A", "B")])
    assert not bad.ok
    assert set(bad.core) == {"travel R1: @start -> A = 5", "start R1 at time 0 or later",
                             "precedence A before B", "travel R2: @start -> B = 1",
                             "deadline B <= 5"}


def test_core_is_minimal() -> None:
    """Two deadlines missed independently: the core names one of them, not both."""
    travel = {"R1": {(S, "A"): 5}, "R2": {(S, "B"): 7}}
    res = check_timing(travel, {"R1": ["A"], "R2": ["B"]}, {"A": 4, "B": 6})
    assert not res.ok
    assert sum(1 for c in res.core if c.startswith("deadline")) == 1


def test_timing_rejects_unknown_tasks_and_missing_legs() -> None:
    with pytest.raises(McsynthError, match='"Z", which no robot visits'):
        check_timing({"R": {(S, "A"): 1}}, {"R": ["A"]}, {"Z": 3})
    with pytest.raises(McsynthError, match="no travel time for robot R from A to B"):
        check_timing({"R": {(S, "A"): 1}}, {"R": ["A", "B"]}, {})


def test_z3_arithmetic_matches_the_evaluator() -> None:
    """Floor division and modulo (negative operands, zero divisors) as the evaluator does."""
    x = Variable("x", Domain.int_range(-4, 4), "env")
    y = Variable("y", Domain.int_range(-3, 3), "sys")
    spec = GR1Spec((x, y))
    vmap = {"x": x, "y": y}
    for op in ("/", "%", "+", "-", "*"):
        term = Op(op, (Name("x"), Name("y")))
        for r in range(-6, 7):
            f = Op("=", (term, Const(r)))
            fn = compile_formula(f, vmap)
            enc = Z3Encoder(spec)
            for a, b in itertools.product(x.domain.codes(), y.domain.codes()):
                lit = enc.formula(f, enc.const((x, y), (a, b)))
                got = enc.z3.is_true(enc.z3.simplify(lit))
                assert got == bool(fn({"x": a, "y": b})), (op, a, b, r)

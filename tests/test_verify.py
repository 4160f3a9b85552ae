"""verify(): hand-built Mealy machines, hand-broken ones, and a brute-force reference."""

from __future__ import annotations

import functools
import itertools
from typing import Any

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mcsynth.engines.base import InitSemantics
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.replay import replay
from mcsynth.strategy.verify import verify

R = Variable("r", BOOL, "env")
G = Variable("g", BOOL, "sys")


def n(name: str, primed: bool = False) -> Name:
    return Name(name, primed)


def op(o: str, *args: Formula) -> Op:
    return Op(o, tuple(args))


def cl(f: Formula) -> tuple[Clause, ...]:
    return (Clause(f),)


# r held until granted; grant only on request; infinitely often served
ARBITER = GR1Spec(
    variables=(R, G),
    env_init=cl(op("!", n("r"))),
    sys_init=cl(op("!", n("g"))),
    env_safety=cl(op("->", op("&", n("r"), op("!", n("g"))), n("r", True))),
    sys_safety=cl(op("->", n("g", True), n("r", True))),
    sys_justice=cl(op("|", op("!", n("r")), n("g"))),
)


def arbiter(states: list[list[int]] | None = None, succ: list[list[int]] | None = None,
            initial: list[int] | None = None) -> Mealy:
    states = states or [[0, 0], [1, 1]]
    succ = succ or [[0, 1], [0, 1]]
    return Mealy.from_lists((R,), (G,), states, [0] * len(states),
                            [0] if initial is None else initial, succ)


def genuine(spec: GR1Spec, m: Mealy, **kw: Any) -> Any:
    res = verify(m, spec, **kw)
    assert not res.ok
    problem = replay(spec, res, m)
    assert problem is None, (res, problem)
    return res


def test_correct_arbiter_passes() -> None:
    res = verify(arbiter(), ARBITER)
    assert res.ok, res
    assert res.stats["reachable"] == 2


def test_changed_output_is_a_liveness_failure() -> None:
    # node 1 answers the request with no grant: the env must hold r forever
    res = genuine(ARBITER, arbiter(states=[[0, 0], [1, 0]]))
    assert res.kind == "liveness"
    assert res.clause == ARBITER.sys_justice[0]
    assert res.loop is not None and res.trace[res.loop] == {"r": True, "g": False}


def test_redirected_transition_is_a_deadlock() -> None:
    res = genuine(ARBITER, arbiter(succ=[[0, 0], [0, 1]]))
    assert res.kind == "deadlock"
    assert res.trace[-1] == {"r": True}


def test_unsafe_transition_names_the_clause() -> None:
    m = arbiter(states=[[0, 0], [1, 1], [0, 1]], succ=[[0, 1], [2, 1], [0, 1]])
    res = genuine(ARBITER, m)
    assert res.kind == "safety"
    assert res.clause == ARBITER.sys_safety[0]
    assert res.trace[-1] == {"r": False, "g": True}


def test_missing_initial_node() -> None:
    res = genuine(ARBITER, arbiter(initial=[]))
    assert res.kind == "init" and res.trace == ({"r": False},)


def test_initial_node_violating_sys_init() -> None:
    m = arbiter(states=[[0, 0], [1, 1], [0, 1]], succ=[[0, 1], [0, 1], [0, 1]], initial=[0, 2])
    res = genuine(ARBITER, m)
    assert res.kind == "init" and res.clause == ARBITER.sys_init[0]


def test_nondeterminism_is_reported_unless_allowed() -> None:
    m = arbiter(states=[[0, 0], [1, 1], [1, 1]], succ=[[0, 1, 2], [0, 1], [0, 1]])
    res = genuine(ARBITER, m)
    assert res.kind == "nondeterminism"
    assert verify(m, ARBITER, deterministic=False).ok


def test_all_init_needs_every_initial_state() -> None:
    spec = ARBITER.with_sections(sys_init=())
    # under ALL_INIT, (r=0, g=1) is an initial state too and must be covered
    res = genuine(spec, arbiter(), init=InitSemantics.ALL_INIT)
    assert res.kind == "init" and res.trace == ({"r": False, "g": True},)
    m = arbiter(states=[[0, 0], [1, 1], [0, 1]], succ=[[0, 1], [0, 1], [0, 1]], initial=[0, 2])
    assert verify(m, spec, init=InitSemantics.ALL_INIT).ok
    assert verify(arbiter(), spec).ok


E = Variable("e", Domain.int_range(0, 2), "env")
Y = Variable("y", BOOL, "sys")
# the env visits e=0 infinitely often; the system must set y infinitely often
FAIR = GR1Spec(
    variables=(E, Y),
    env_justice=cl(op("=", n("e"), Const(0))),
    sys_justice=cl(n("y")),
)


def follower(target: int) -> Mealy:
    """y' = (e' = target); nodes are the six (e, y) states reachable that way."""
    states = [[e, int(e == target)] for e in range(3)]
    return Mealy.from_lists((E,), (Y,), states, [0, 0, 0], [0, 1, 2],
                            [[0, 1, 2]] * 3)


def test_fair_liveness_uses_env_justice() -> None:
    assert verify(follower(0), FAIR).ok
    res = genuine(FAIR, follower(1))
    assert res.kind == "liveness"
    loop = res.trace[res.loop:]
    assert any(s["e"] == 0 for s in loop) and all(s["e"] != 1 for s in loop)


def test_unfair_cycles_are_ignored() -> None:
    # without the env justice, the env may avoid e=0 forever
    assert not verify(follower(0), FAIR.with_sections(env_justice=())).ok
    # a self-loop at the entry is a cycle too
    res = genuine(FAIR.with_sections(env_justice=()), follower(0))
    assert res.kind == "liveness"


def test_replay_rejects_forged_counterexample() -> None:
    res = verify(follower(1), FAIR)
    forged = type(res)(False, "liveness", res.clause, res.trace, 0, res.nodes)
    # loop starting at 0 with the first state included may or may not be genuine;
    # a loop that meets the goal never is
    bad = type(res)(False, "liveness", res.clause, ({"e": 1, "y": True},), 0, (1,))
    assert replay(FAIR, bad) is not None
    assert forged.kind == "liveness"


def test_mismatched_variables_are_an_error() -> None:
    from mcsynth.errors import McsynthError
    with pytest.raises(McsynthError):
        verify(follower(0), ARBITER)


# ---------------------------------------------------------------------------
# brute-force reference on random tiny machines


A = Variable("a", BOOL, "env")
B = Variable("b", BOOL, "env")
X = Variable("x", BOOL, "sys")

atoms_cur: list[Formula] = [n("a"), n("b"), n("x")]
atoms_next: list[Formula] = atoms_cur + [n("a", True), n("b", True), n("x", True)]


def formulas(atoms: list[Formula], depth: int = 2) -> st.SearchStrategy[Formula]:
    leaf = st.sampled_from(atoms + [Const(True)])
    return st.recursive(
        leaf,
        lambda sub: st.one_of(
            st.builds(lambda f: op("!", f), sub),
            st.builds(lambda f, g: op("&", f, g), sub, sub),
            st.builds(lambda f, g: op("|", f, g), sub, sub),
            st.builds(lambda f, g: op("->", f, g), sub, sub)),
        max_leaves=4)


env_next: list[Formula] = [n("a"), n("b"), n("x"), n("a", True), n("b", True)]


@st.composite
def cases(draw: Any) -> tuple[GR1Spec, Mealy]:
    spec = GR1Spec(
        variables=(A, B, X),
        env_init=cl(draw(formulas(list[Formula]([n("a"), n("b")])))),
        sys_init=cl(draw(formulas(atoms_cur))),
        env_safety=tuple(Clause(f) for f in draw(st.lists(formulas(env_next), max_size=3))),
        sys_safety=cl(draw(formulas(atoms_next))),
        env_justice=tuple(Clause(f) for f in draw(st.lists(formulas(atoms_cur), max_size=2))),
        sys_justice=tuple(Clause(f) for f in draw(st.lists(formulas(atoms_cur), max_size=2))),
    )
    k = draw(st.integers(1, 6))
    states = [list(draw(st.tuples(*[st.integers(0, 1)] * 3))) for _ in range(k)]
    succ = [sorted(set(draw(st.lists(st.integers(0, k - 1), max_size=5)))) for _ in range(k)]
    initial = sorted(set(draw(st.lists(st.integers(0, k - 1), min_size=1, max_size=3))))
    return spec, Mealy.from_lists((A, B), (X,), states, [0] * k, initial, succ)


@functools.lru_cache(maxsize=None)
def _compiled(f: Formula, variables: tuple[Variable, ...]) -> Any:
    return compile_formula(f, {v.name: v for v in variables})


def holds(spec: GR1Spec, c: Clause, env: dict[str, int]) -> bool:
    return bool(_compiled(c.formula, spec.variables)(env))


def brute(spec: GR1Spec, m: Mealy) -> bool:
    """The closed loop is correct, checked from the definition node by node."""
    names_ = [v.name for v in spec.variables]
    k = len(spec.inputs)
    val = [dict(zip(names_, (int(c) for c in m.state[i]))) for i in range(m.n_nodes)]
    allc = lambda cs, e: all(holds(spec, c, e) for c in cs)  # noqa: E731
    step = lambda i, nxt: {**val[i], **{a + "'": b for a, b in nxt.items()}}  # noqa: E731
    moves = [dict(zip(names_[:k], vs))
             for vs in itertools.product(*(v.domain.codes() for v in spec.inputs))]
    for mv in moves:
        if allc(spec.env_init, mv):
            if not any(all(val[i][a] == b for a, b in mv.items()) and allc(spec.sys_init, val[i])
                       for i in m.initial):
                return False
    starts = [int(i) for i in m.initial if allc(spec.env_init, val[i])]
    if any(not allc(spec.sys_init, val[i]) for i in starts):
        return False
    g = nx.DiGraph()
    todo, seen = list(starts), set(starts)
    while todo:
        i = todo.pop()
        g.add_node(i)
        for mv in moves:
            if not allc(spec.env_safety, step(i, mv)):
                continue
            js = sorted({int(j) for j in m.successors(i)
                         if all(val[j][a] == b for a, b in mv.items())})
            if len(js) != 1:
                return False
            j = js[0]
            if not allc(spec.sys_safety, step(i, val[j])):
                return False
            g.add_edge(i, j)
            if j not in seen:
                seen.add(j)
                todo.append(j)
    for goal in spec.sys_justice:
        sub = g.subgraph([i for i in g if not holds(spec, goal, val[i])])
        for comp in nx.strongly_connected_components(sub):
            if len(comp) == 1 and not sub.has_edge(*(2 * tuple(comp))):
                continue
            if all(any(holds(spec, e, val[i]) for i in comp) for e in spec.env_justice):
                return False
    return True


def agrees_with_brute(spec: GR1Spec, m: Mealy) -> None:
    """verify's verdict is the definition's, and a counterexample it gives replays."""
    res = verify(m, spec)
    assert res.ok == brute(spec, m), res
    if not res.ok:
        assert replay(spec, res, m) is None, res


@settings(max_examples=200, deadline=None)
@given(cases())
def test_verify_agrees_with_brute_force(case: tuple[GR1Spec, Mealy]) -> None:
    agrees_with_brute(*case)


# ---------------------------------------------------------------------------
# strategies synthesized by the explicit engine, and hand-broken copies of them


def _golden_specs() -> list[Any]:
    from conftest import ENCODINGS
    return sorted((ENCODINGS / "specs").glob("*.mcs"))


def _mutants(m: Mealy, rng: np.random.Generator, count: int) -> list[Mealy]:
    out = []
    for t in range(count):
        state, to = m.state.copy(), m.trans_to.copy()
        if t % 2 == 0 and m.outputs:
            node = int(rng.integers(m.n_nodes))
            col = len(m.inputs) + int(rng.integers(len(m.outputs)))
            d = m.variables[col].domain
            shift = 1 + int(rng.integers(d.size - 1))
            state[node, col] = d.lo + (state[node, col] - d.lo + shift) % d.size
        elif to.size:
            e = int(rng.integers(to.size))
            to[e] = int(rng.integers(m.n_nodes))
        out.append(Mealy(m.inputs, m.outputs, state, m.mode, m.initial, m.trans_ptr, to))
    return out


@pytest.mark.parametrize("path", _golden_specs(), ids=lambda p: p.stem)
def test_synthesized_strategies_pass_and_mutants_are_judged_right(path: Any) -> None:
    from mcsynth.synthesis.registry import available_engines, get_engine
    from mcsynth.logic.parser import parse_file
    if "explicit" not in available_engines():
        pytest.skip("explicit engine not built")
    module = parse_file(path)
    rng = np.random.default_rng(7)
    rejected = 0
    for c in module.contracts:
        spec = c.to_spec()
        if np.prod([v.domain.size for v in spec.inputs]) > 256:
            continue
        res = get_engine("explicit").synthesize(spec)
        if not res.realizable or res.strategy is None or res.strategy.n_nodes > 300:
            continue
        m = res.strategy
        assert verify(m, spec).ok
        assert brute(spec, m)
        for bad in _mutants(m, rng, 6):
            r = verify(bad, spec)
            assert r.ok == brute(spec, bad), (path.name, r)
            if not r.ok:
                rejected += 1
                assert replay(spec, r, bad) is None, r

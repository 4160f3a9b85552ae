"""Bounded-horizon games with strategies, bounded synthesis, and the SAT-enumerated game
graph, each checked against the explicit engine or against the definition."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.base import InitSemantics, Status
from mcsynth.engines.bounded import check_bounded, solve_bounded
from mcsynth.engines.bounded_synthesis import bounded_synthesis, machine_of_size
from mcsynth.engines.game import build_game
from mcsynth.synthesis.sat import SatEngine
from mcsynth.engines.satsucc import build_game_sat
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.parser import parse_file
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.verify import verify

from conftest import ENCODINGS
from test_engines_common import SPECS, attractor_layers, corridor_spec, random_specs

_SMALL = settings(max_examples=25, deadline=None, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _spec(name: str) -> GR1Spec:
    return parse_file(ENCODINGS / "specs" / f"{name}.mcs").contracts[0].to_spec()


def _canonical(g: Any) -> tuple[dict[int, dict[int, list[int]]], set[int], list[int]]:
    """The game up to state numbering: code -> {x' -> sorted answer codes}, roots, env_init_x."""
    out: dict[int, dict[int, list[int]]] = {}
    for i in range(g.n_states):
        moves: dict[int, list[int]] = {}
        for m in range(int(g.mv_ptr[i]), int(g.mv_ptr[i + 1])):
            ans = g.ans_to[g.ans_ptr[m]:g.ans_ptr[m + 1]]
            moves[int(g.mv_x[m])] = sorted(int(g.codes[j]) for j in ans)
        out[int(g.codes[i])] = moves
    return out, {int(g.codes[r]) for r in g.roots}, [int(x) for x in g.env_init_x]


@pytest.mark.parametrize("backend", ["sat", "smt"])
@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_solver_enumerated_game_is_the_explicit_game(backend: str, path: Path) -> None:
    """SAT/SMT successor enumeration builds exactly the graph of the explicit engine."""
    for c in parse_file(path).contracts:
        spec = c.to_spec()
        ref, got = build_game(spec), build_game_sat(spec, backend=backend)
        assert _canonical(got) == _canonical(ref)


# ---------------------------------------------------------------------------
# bounded-horizon games with strategies


@pytest.mark.parametrize("backend", ["sat", "smt"])
def test_bounded_horizon_strategy_on_door(backend: str) -> None:
    spec = _spec("door")
    goal = Op("=", (Name("pos"), Const(3)))
    states, layer = attractor_layers(spec, goal)
    # the horizon needed from the initial states: for every initial input the best
    # initial output, as ALL_ENV_EXIST_SYS_INIT quantifies them
    game = build_game(spec)
    init_rows = game.state_matrix(game.roots)
    lookup = {tuple(int(v) for v in s): int(k) for s, k in zip(states, layer)}
    best: dict[int, int] = {}
    for row in init_rows:
        k = lookup[tuple(int(v) for v in row)]
        if k >= 0:
            x = int(row[0])
            best[x] = min(best.get(x, k), k)
    need = max(best.values())
    res = solve_bounded(spec, need, goal, backend=backend)
    assert res.wins and res.strategy is not None
    assert check_bounded(res.strategy, spec, goal, need) == ""
    assert not solve_bounded(spec, need - 1, goal, backend=backend).wins


def _broken(m: Mealy) -> Mealy:
    """The same machine with the first transition sent to another node of another input."""
    to = m.trans_to.copy()
    k = len(m.inputs)
    for e, j in enumerate(to):
        other = [i for i in range(m.n_nodes)
                 if not np.array_equal(m.state[i, :k], m.state[j, :k])]
        if other:
            to[e] = other[0]
            break
    return Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, to, m.rgrad)


def test_check_bounded_rejects_a_broken_strategy() -> None:
    from mcsynth.logic.spec import Clause
    spec, goal = corridor_spec(3)
    spec = spec.with_sections(sys_init=(Clause(Op("=", (Name("pos"), Const(0)))),))
    res = solve_bounded(spec, 6, goal)
    assert res.strategy is not None and check_bounded(res.strategy, spec, goal, 6) == ""
    assert check_bounded(_broken(res.strategy), spec, goal, 6) != ""
    # the corridor from cell 0, barrier down, takes exactly 2 * 3 rounds
    assert not solve_bounded(spec, 5, goal).wins
    # and a horizon one round too short is caught too
    assert check_bounded(res.strategy, spec, goal, 0) != ""


# ---------------------------------------------------------------------------
# bounded synthesis


@pytest.mark.parametrize("backend", ["sat", "smt"])
@_SMALL
@given(spec=random_specs(small=True))
def test_bounded_synthesis_finds_the_smallest_machine(backend: str, spec: GR1Spec) -> None:
    ref = get_engine("explicit").synthesize(spec)
    if ref.status is Status.UNREALIZABLE:
        res = bounded_synthesis(spec, 3, backend=backend)
        assert res.status is Status.UNKNOWN
        return
    assert ref.strategy is not None
    bound = ref.strategy.n_nodes
    res = bounded_synthesis(spec, max(bound, 1), backend=backend)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    assert verify(res.strategy, spec).ok
    n = res.stats["bound"]
    assert res.strategy.n_nodes <= n <= max(bound, 1)
    # smallest: no machine with one node fewer
    if n > 1:
        assert machine_of_size(spec, n - 1, init=InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                               backend=backend) is None


@pytest.mark.parametrize("name", ["toy_copy", "toy_trivial", "toy_init_choice", "traffic_light"])
def test_bounded_synthesis_on_golden_specs(name: str) -> None:
    spec = _spec(name)
    ref = get_engine("explicit").synthesize(spec)
    assert ref.strategy is not None
    res = SatEngine(method="bounded", max_states=ref.strategy.n_nodes).synthesize(spec)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    assert res.strategy.n_nodes <= ref.strategy.n_nodes
    assert verify(res.strategy, spec).ok


@pytest.mark.parametrize("name", ["toy_unrealizable", "counter_pause_unfair"])
def test_bounded_synthesis_is_unknown_at_the_bound(name: str) -> None:
    res = SatEngine(method="bounded", max_states=3).synthesize(_spec(name))
    assert res.status is Status.UNKNOWN
    assert "at most 3 states" in res.reason


def test_bounded_synthesis_all_init() -> None:
    """Under ALL_INIT every admissible start is a node of the machine."""
    spec = _spec("toy_init_choice")
    assert bounded_synthesis(spec, 4, init=InitSemantics.ALL_INIT).status is Status.UNKNOWN
    res: Any = bounded_synthesis(spec, 4, init=InitSemantics.ALL_ENV_EXIST_SYS_INIT)
    assert res.status is Status.REALIZABLE


def test_bit_blasted_arithmetic_matches_the_evaluator() -> None:
    """Floor division, modulo, comparisons over bit-blasted integers, as the evaluator."""
    import itertools

    from mcsynth.engines.sat_encoder import SatEncoder
    from mcsynth.logic.domains import Domain, Variable
    from mcsynth.logic.evaluate import compile_formula
    x = Variable("x", Domain.int_range(-4, 4), "env")
    y = Variable("y", Domain.int_range(-3, 3), "sys")
    spec = GR1Spec((x, y))
    vmap = {"x": x, "y": y}
    enc = SatEncoder(spec)
    terms, ok = enc.fresh((x, y))
    for op in ("/", "%", "+", "-", "*"):
        for cmp in ("=", "<", ">="):
            for r in (-5, -1, 0, 2, 7):
                f = Op(cmp, (Op(op, (Name("x"), Name("y"))), Const(r)))
                fn = compile_formula(f, vmap)
                lit = enc.formula(f, dict(terms))
                for a, b in itertools.product(x.domain.codes(), y.domain.codes()):
                    fix = [enc.equals(x, terms["x"], a), enc.equals(y, terms["y"], b)]
                    assert enc.solve(fix + [lit]) == bool(fn({"x": a, "y": b})), (f, a, b)


@pytest.mark.parametrize("init", [InitSemantics.ALL_INIT, InitSemantics.ROBOTICS])
def test_bounded_horizon_universal_starts(init: InitSemantics) -> None:
    """Every state of env_init & sys_init must win: the horizon is their largest layer."""
    spec = _spec("door")
    goal = Op("=", (Name("pos"), Const(3)))
    states, layer = attractor_layers(spec, goal)
    lookup = {tuple(int(v) for v in s): int(k) for s, k in zip(states, layer)}
    game = build_game(spec)
    need = max(lookup[tuple(int(v) for v in row)] for row in game.state_matrix(game.roots))
    assert solve_bounded(spec, need, goal, init=init, strategy=False).wins
    assert not solve_bounded(spec, need - 1, goal, init=init, strategy=False).wins


def test_bit_vector_arithmetic_on_large_domains() -> None:
    """Domains above the table limit are bit-vectors: + - * const and comparisons exact."""
    import itertools

    from mcsynth.engines.bitblast import TABLE_LIMIT
    from mcsynth.engines.sat_encoder import SatEncoder
    from mcsynth.logic.domains import Domain, Variable
    from mcsynth.logic.evaluate import compile_formula
    x = Variable("x", Domain.int_range(-70, 60), "env")
    y = Variable("y", Domain.int_range(3, 100), "sys")
    assert x.domain.size > TABLE_LIMIT and y.domain.size > TABLE_LIMIT
    spec = GR1Spec((x, y))
    vmap = {"x": x, "y": y}
    enc = SatEncoder(spec)
    terms, ok = enc.fresh((x, y))
    exprs = [Op("+", (Name("x"), Name("y"))), Op("-", (Name("x"), Name("y"))),
             Op("*", (Name("x"), Const(-3))), Op("neg", (Name("y"),)),
             Op("-", (Op("*", (Const(2), Name("y"))), Const(5)))]
    samples = list(itertools.product((-70, -1, 0, 7, 60), (3, 4, 50, 99, 100)))
    for term in exprs:
        for cmp, r in itertools.product(("=", "<", ">="), (-130, -3, 0, 57, 150)):
            f = Op(cmp, (term, Const(r)))
            fn = compile_formula(f, vmap)
            lit = enc.formula(f, dict(terms))
            for a, b in samples:
                fix = [enc.equals(x, terms["x"], a), enc.equals(y, terms["y"], b)]
                assert enc.solve(fix + [lit]) == bool(fn({"x": a, "y": b})), (f, a, b)
    # the domain constraint excludes the unused codes, and values read back exactly
    assert not enc.solve([ok, enc.equals(y, terms["y"], 101)])
    assert enc.solve([ok, enc.equals(x, terms["x"], -70), enc.equals(y, terms["y"], 100)])
    assert (enc.value(x, terms["x"]), enc.value(y, terms["y"])) == (-70, 100)


@pytest.mark.parametrize("engine", ["sat", "smt"])
def test_solver_engines_handle_domains_too_large_to_tabulate(engine: str) -> None:
    """A million-value counter with 156 reachable states: solved by successor enumeration."""
    from mcsynth.bench.engines_bench import LARGE_DOMAIN_SPEC, load_spec
    spec = load_spec("inline:" + LARGE_DOMAIN_SPEC)
    res = get_engine(engine).synthesize(spec, timeout=120)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    assert res.stats["states"] == 2 * 78
    assert verify(res.strategy, spec).ok


@pytest.mark.parametrize("solver", ["glucose4", "cadical195"])
def test_sat_engine_on_other_solvers(solver: str) -> None:
    for name in ("arbiter3", "lift3_unrealizable", "gridworld_obstacle"):
        spec = _spec(name)
        ref = get_engine("explicit").synthesize(spec, strategy=False)
        res = SatEngine(solver=solver).synthesize(spec)
        assert res.status is ref.status
        if res.strategy is not None:
            assert verify(res.strategy, spec).ok


def test_unknown_sat_solver_lists_the_solvers() -> None:
    from mcsynth.errors import McsynthError
    with pytest.raises(McsynthError, match='unknown SAT solver "nosuch".*glucose4'):
        SatEngine(solver="nosuch").synthesize(_spec("toy_copy"))
    with pytest.raises(McsynthError, match="the methods are: graph, bounded"):
        SatEngine(method="bdd")

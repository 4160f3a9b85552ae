"""Strategy size: extraction candidates, their choice, and minimization.

Properties: every candidate machine of :func:`candidate_strategies` passes
the independent ``verify`` (on hypothesis-drawn tiny specs and on corpus
gridworlds with moving obstacles); the chosen machine is no larger after
minimization than any candidate; minimization never grows a machine and
keeps its input/output behaviour, checked exactly by exploring the product
of the two machines.  Merging nodes of equal label: the liveness check it
relies on agrees with ``verify`` on arbitrary (unchecked) merges, and the
merged machines verify.  Bound: on corpus specs the minimized strategy is no
larger than the one a sequential, omega-style enumeration of the same
strategy relation builds (depth first, one node at a time, an answer whose
node was visited if there is one), implemented here from the definition.
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.engines.base import InitSemantics, Status
from mcsynth.engines.arena import Arena
from mcsynth.engines.explicit import initial_check, init_roots, solve
from mcsynth.synthesis.explicit import synthesize
from mcsynth.engines.game import Game, build_game
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import GR1Spec
from mcsynth.synthesis.extract import candidate_strategies, extract_strategy
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.minimize import _fair_cycle_free, _reach, merge_equal_labels, minimize
from mcsynth.strategy.verify import verify

from tests.conftest import CORPUS
from tests.test_reference import specs

INIT = InitSemantics.ALL_ENV_EXIST_SYS_INIT
SIZE_SPECS = ["examples_gridworld_env_bool", "examples_jit_tunnel",
              "tests_specs_patching_gridworld_2x20_1obs", "examples_jit_gw2goals1obs"]


def _solved(spec: GR1Spec) -> tuple[Game, Any, Any]:
    game = build_game(spec, init_roots=init_roots(spec, INIT))
    sol = solve(game, Arena(game))
    return game, sol, initial_check(game, sol, INIT)


def _corpus_spec(name: str) -> GR1Spec:
    path = CORPUS / "gr1c" / f"{name}.spc"
    if not path.exists():
        pytest.skip(f"corpus not here: {path}")
    from mcsynth.formats.load import load_module
    return load_module(str(path)).contracts[0].to_spec()


def _equivalent(a: Mealy, u0: int, b: Mealy, v0: int) -> bool:
    """Exact I/O equivalence of node ``u0`` of ``a`` and ``v0`` of ``b``: explore pairs of
    nodes reached by the same input sequence; both must offer the same inputs, with the
    same outputs."""
    k = len(a.inputs)
    todo = [(u0, v0)]
    seen = set(todo)
    while todo:
        u, v = todo.pop()
        if not np.array_equal(a.state[u], b.state[v]):
            return False
        su = {tuple(int(x) for x in a.state[j, :k]): int(j) for j in a.successors(u)}
        sv = {tuple(int(x) for x in b.state[j, :k]): int(j) for j in b.successors(v)}
        if su.keys() != sv.keys():
            return False
        for inp, uj in su.items():
            if (uj, sv[inp]) not in seen:
                seen.add((uj, sv[inp]))
                todo.append((uj, sv[inp]))
    return True


def _same_behaviour(a: Mealy, b: Mealy) -> bool:
    """Every initial node of each machine has an equivalent initial node in the other."""
    return (all(any(_equivalent(a, int(u), b, int(v)) for v in b.initial) for u in a.initial)
            and all(any(_equivalent(a, int(u), b, int(v)) for u in a.initial)
                    for v in b.initial))


def _omega_style(game: Game, sol: Any, starts: np.ndarray) -> Mealy:
    """A sequential enumeration of the JCSS strategy relation, written from the definition.

    Node ``(j, s)``; allowed answers ``t`` (winning): any at a goal of ``j``,
    else lower rank, else, from outside ``Je_i``, staying in ``X_j^{r,i}``
    for the least ``i`` at the rank.  Depth first, one node at a time, an
    allowed answer whose node exists already is taken if there is one, else
    the first of least rank.  The mode skips the goals met on arrival.
    """
    xr = sol.xr
    k = sol.js.shape[0]

    def rank(j: int, s: int) -> int:
        return int(xr[j, :, s].min())

    def arrive(j: int, t: int) -> int:
        for _ in range(k):
            if not sol.js[j, t]:
                break
            j = (j + 1) % k
        return j

    def allowed(j: int, s: int, t: int) -> bool:
        if not sol.z[t]:
            return False
        if sol.js[j, s] or rank(j, t) < rank(j, s):
            return True
        i = int(xr[j, :, s].argmin())
        return not sol.je[i, s] and int(xr[j, i, t]) <= rank(j, s)

    ids: dict[tuple[int, int], int] = {}
    nodes: list[tuple[int, int]] = []
    succ: list[list[int]] = []

    def node(j: int, s: int) -> int:
        if (j, s) not in ids:
            ids[(j, s)] = len(nodes)
            nodes.append((j, s))
            succ.append([])
            stack.append(ids[(j, s)])
        return ids[(j, s)]

    stack: list[int] = []
    initial = [node(arrive(0, int(s)), int(s)) for s in starts]
    while stack:
        u = stack.pop()
        j, s = nodes[u]
        for mv in range(int(game.mv_ptr[s]), int(game.mv_ptr[s + 1])):
            ts = [int(t) for t in game.ans_to[game.ans_ptr[mv]:game.ans_ptr[mv + 1]]
                  if allowed(j, s, int(t))]
            assert ts, "a winning node has an allowed answer to every env move"
            old = [t for t in ts if (arrive(j, t), t) in ids]
            t = old[0] if old else min(ts, key=lambda t: rank(j, t))
            succ[u].append(node(arrive(j, t), t))
    states = game.state_matrix(np.array([s for _, s in nodes], dtype=np.int64))
    return Mealy.from_lists(game.inputs, game.outputs, states.tolist(),
                            [j for j, _ in nodes], sorted(set(initial)), succ)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs())
def test_every_candidate_verifies_on_random_specs(spec: GR1Spec) -> None:
    game, sol, chk = _solved(spec)
    if not chk.ok:
        return
    cands = candidate_strategies(game, sol, chk.starts)
    for m in cands:
        assert verify(m, spec, INIT).ok
    chosen = minimize(extract_strategy(game, sol, chk.starts))
    assert chosen.n_nodes <= min(minimize(m).n_nodes for m in cands)
    assert verify(chosen, spec, INIT).ok


@pytest.mark.parametrize("name", SIZE_SPECS)
def test_corpus_candidates_verify_and_beat_sequential_enumeration(name: str) -> None:
    spec = _corpus_spec(name)
    game, sol, chk = _solved(spec)
    assert chk.ok
    cands = candidate_strategies(game, sol, chk.starts)
    assert len(cands) > 1
    for m in cands:
        res = verify(m, spec, INIT)
        assert res.ok, res.message
    ref = _omega_style(game, sol, chk.starts)
    assert verify(ref, spec, INIT).ok, "the reference enumeration is itself a strategy"
    r = synthesize(spec)
    assert r.status is Status.REALIZABLE and r.strategy is not None
    assert r.strategy.n_nodes <= ref.n_nodes, (r.strategy.n_nodes, ref.n_nodes)
    assert r.strategy.n_nodes <= min(minimize(m).n_nodes for m in cands)


@pytest.mark.parametrize("name", SIZE_SPECS[:2])
def test_minimization_keeps_behaviour_on_corpus(name: str) -> None:
    spec = _corpus_spec(name)
    game, sol, chk = _solved(spec)
    for m in candidate_strategies(game, sol, chk.starts):
        small = minimize(m)
        assert small.n_nodes <= m.n_nodes
        assert _same_behaviour(m, small)
        assert minimize(small).n_nodes == small.n_nodes


def _random_machine(rng: random.Random) -> Mealy:
    """A deterministic machine over one input and one output bit with few labels, so
    many nodes share a label and some of them are equivalent."""
    x, y = Variable("x", BOOL, "env"), Variable("y", BOOL, "sys")
    n = rng.randrange(1, 24)
    states = [[rng.randrange(2), rng.randrange(2)] for _ in range(n)]
    by_input: dict[int, list[int]] = {0: [], 1: []}
    for i, s in enumerate(states):
        by_input[s[0]].append(i)
    succ = []
    for _ in range(n):
        out = []
        for inp in (0, 1):
            if by_input[inp] and rng.random() < 0.9:
                out.append(rng.choice(by_input[inp]))
        succ.append(out)
    initial = sorted({rng.randrange(n) for _ in range(rng.randrange(1, 3))})
    return Mealy.from_lists((x,), (y,), states, [0] * n, initial, succ)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 10**9))
def test_minimize_never_grows_and_keeps_behaviour(seed: int) -> None:
    m = _random_machine(random.Random(seed))
    small = minimize(m)
    assert small.n_nodes <= m.n_nodes
    assert small.meta["nodes_before"] == m.n_nodes
    assert _same_behaviour(m, small)
    assert minimize(small).n_nodes == small.n_nodes


def test_minimize_is_exact_on_a_duplicated_machine() -> None:
    """Two disjoint copies of a minimal machine minimize back to its size."""
    spec = _corpus_spec("examples_jit_tunnel")
    r = synthesize(spec)
    assert r.strategy is not None
    m = r.strategy
    n = m.n_nodes
    twin = Mealy(m.inputs, m.outputs, np.concatenate([m.state, m.state]),
                 np.concatenate([m.mode, m.mode]), np.concatenate([m.initial, m.initial + n]),
                 np.concatenate([m.trans_ptr, m.trans_ptr[1:] + m.trans_ptr[-1]]),
                 np.concatenate([m.trans_to, m.trans_to + n]))
    assert minimize(twin).n_nodes == n
    assert verify(minimize(twin), spec, INIT).ok


def test_variants_only_for_small_machines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past VARIANT_NODES one more greedy pass at most (LARGE_WORK), chosen by node count."""
    from mcsynth.synthesis import extract
    spec = _corpus_spec("examples_gridworld_env_bool")
    game, sol, chk = _solved(spec)
    assert len(candidate_strategies(game, sol, chk.starts)) == 4
    monkeypatch.setattr(extract, "VARIANT_NODES", 10)
    two = candidate_strategies(game, sol, chk.starts)
    assert len(two) == 2
    for m in two:
        assert verify(m, spec, INIT).ok
    assert extract_strategy(game, sol, chk.starts).n_nodes == min(m.n_nodes for m in two)
    monkeypatch.setattr(extract, "LARGE_WORK", 0)
    only = candidate_strategies(game, sol, chk.starts)
    assert len(only) == 1
    assert extract_strategy(game, sol, chk.starts).n_nodes == only[0].n_nodes


def test_behaviour_check_sees_a_changed_output() -> None:
    """The equivalence check used above rejects a machine with one output changed."""
    spec = _corpus_spec("examples_jit_tunnel")
    r = synthesize(spec)
    assert r.strategy is not None
    m = r.strategy
    k = len(m.inputs)
    node = int(m.successors(int(m.initial[0]))[0])
    state = m.state.copy()
    state[node, k] = 1 - state[node, k] if m.outputs[0].domain.is_bool else state[node, k] + 1
    bad = Mealy(m.inputs, m.outputs, state, m.mode, m.initial, m.trans_ptr, m.trans_to)
    assert _same_behaviour(m, m)
    assert not _same_behaviour(m, bad)


def _redirect(m: Mealy, v: int, u: int) -> Mealy:
    """``m`` with every edge into ``v`` (and ``v`` as an initial node) sent to ``u``."""
    to = np.where(m.trans_to == v, u, m.trans_to)
    initial = np.unique(np.where(m.initial == v, u, m.initial))
    return Mealy(m.inputs, m.outputs, m.state, m.mode, initial, m.trans_ptr, to)


@pytest.mark.parametrize("name", ["tests_specs_arbiter4", "examples_jit_gw2goals1obs"])
def test_liveness_check_agrees_with_verify_on_arbitrary_merges(name: str) -> None:
    spec = _corpus_spec(name)
    game, sol, chk = _solved(spec)
    m = minimize(candidate_strategies(game, sol, chk.starts, variants=False)[0])
    # the game state of each node, by its valuation
    lookup = {tuple(row): i for i, row in enumerate(game.state_matrix(
        np.arange(game.n_states, dtype=np.int64)).tolist())}
    sid = np.array([lookup[tuple(row)] for row in m.state.tolist()], dtype=np.int64)
    labels: dict[tuple[int, ...], list[int]] = {}
    for i, row in enumerate(m.state.tolist()):
        labels.setdefault(tuple(row), []).append(i)
    pairs = [(c[a], c[b]) for c in labels.values() for a in range(len(c))
             for b in range(len(c)) if a != b]
    assert pairs, "the machine has nodes of equal label"
    rng = random.Random(7)
    verdicts = set()
    for v, u in rng.sample(pairs, min(25, len(pairs))):
        trial = _redirect(m, v, u)
        src = np.repeat(np.arange(trial.n_nodes), np.diff(trial.trans_ptr))
        reach = _reach(trial.n_nodes, trial.trans_ptr, trial.trans_to, trial.initial)
        mine = _fair_cycle_free(trial.n_nodes, src, trial.trans_to, reach,
                                sol.js[:, sid], sol.je[:, sid])
        res = verify(trial, spec, INIT)
        assert res.ok or res.kind == "liveness", res.kind
        assert mine == res.ok, (v, u, res.message)
        verdicts.add(mine)
    # both answers occur: arbiters mostly merge, gridworlds with two goals do not
    assert (False if name == "examples_jit_gw2goals1obs" else True) in verdicts
    merged = merge_equal_labels(m, sol.js[:, sid], sol.je[:, sid])
    assert merged.n_nodes <= m.n_nodes
    assert verify(merged, spec, INIT).ok


def test_merging_shrinks_arbiters_and_verifies() -> None:
    spec = _corpus_spec("tests_specs_arbiter4")
    game, sol, chk = _solved(spec)
    plain = min(minimize(m).n_nodes for m in candidate_strategies(game, sol, chk.starts))
    r = synthesize(spec)
    assert r.strategy is not None and verify(r.strategy, spec, INIT).ok
    # arbiters grant by round robin: many nodes of one valuation differ only in
    # the goal they pursue, and most of them can share a node
    assert r.strategy.n_nodes < plain

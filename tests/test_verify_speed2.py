"""verify()'s second round of fast paths give the general path's answers.

* liveness: the strongly connected components over the rank-keeping edges
  only, when the machine's ``rgrad`` never rises along an edge
  (:func:`mcsynth.strategy.verify._cycle_edges`) -- the same partition as
  over all edges, and the same verdicts as the brute-force definition;
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import networkx as nx
import numpy as np
from hypothesis import given, settings, strategies as st

import mcsynth.strategy.verify as V
from mcsynth.graphs import scc_labels
from mcsynth.logic.ast import Op
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from test_verify import agrees_with_brute, cases


def _partition(labels: np.ndarray) -> set[frozenset[int]]:
    out: dict[int, set[int]] = {}
    for i, c in enumerate(labels.tolist()):
        out.setdefault(c, set()).add(i)
    return {frozenset(s) for s in out.values()}


def _condensation_rank(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """A labelling that never rises along an edge: the SCC's depth in the condensation."""
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from(zip(src.tolist(), dst.tolist()))
    cond = nx.condensation(g)
    depth = {c: 0 for c in cond}
    for c in reversed(list(nx.topological_sort(cond))):
        depth[c] = max((depth[d] + 1 for d in cond.successors(c)), default=0)
    return np.asarray([depth[cond.graph["mapping"][i]] for i in range(n)], dtype=np.int64)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 30), st.lists(st.tuples(st.integers(0, 29), st.integers(0, 29)),
                                    max_size=80), st.booleans())
def test_rank_keeping_edges_have_the_same_components(n: int, edges: list[tuple[int, int]],
                                                     hint: bool) -> None:
    e = [(a % n, b % n) for a, b in edges]
    src = np.asarray([a for a, _ in e], dtype=np.int64)
    dst = np.asarray([b for _, b in e], dtype=np.int64)
    rank = _condensation_rank(n, src, dst) if hint else np.arange(n, dtype=np.int64)
    s, t = V._cycle_edges(src, dst, rank, n)
    if hint:
        assert s.shape[0] <= src.shape[0]
    else:
        # a rising label (any edge i -> j with i < j) is no proof: every edge stays
        assert s.shape[0] == src.shape[0] or not bool((rank[dst] > rank[src]).any())
    assert _partition(scc_labels(n, s, t, method="python")) == \
        _partition(scc_labels(n, src, dst, method="python"))


def _with_rank(m: Mealy, rank: np.ndarray | None) -> Mealy:
    return replace(m, rgrad=rank)


@settings(max_examples=200, deadline=None)
@given(cases(), st.integers(0, 2 ** 32 - 1), st.sampled_from(["none", "random", "condensed"]))
def test_liveness_with_a_rank_hint_agrees_with_brute(case: tuple[GR1Spec, Mealy], seed: int,
                                                     kind: str) -> None:
    spec, m = case
    if kind == "none":
        rank = None
    elif kind == "random":
        rank = np.random.default_rng(seed).integers(0, 3, size=m.n_nodes).astype(np.int64)
    else:
        src = np.repeat(np.arange(m.n_nodes), np.diff(m.trans_ptr))
        rank = _condensation_rank(m.n_nodes, src, np.asarray(m.trans_to, dtype=np.int64))
    agrees_with_brute(spec, _with_rank(m, rank))


def _flow_jobs() -> Any:
    """The five robots' machines and contracts of the 25-cell flow (robust)."""
    from conftest import ROOT
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario
    scen = load_scenario(ROOT / "encodings" / "scenarios" / "table1_25_5_15.toml")
    res = run_flow(scen, FlowOptions(robust=True, contracts=True))
    return scen, res


def test_robot_machines_judged_alike_with_and_without_the_rank_hint() -> None:
    scen, res = _flow_jobs()
    for r in scen.robot_names[:2]:
        m = res.machines[r]
        spec = res.contracts[m.meta["contract"]].to_spec()
        assert m.rgrad is not None
        assert V.verify(m, spec).ok and V.verify(_with_rank(m, None), spec).ok
        # the goal negated: a fair cycle inside the old goal breaks it; found with the hint too
        bad = replace(spec, sys_justice=(Clause(Op("!", (spec.sys_justice[0].formula,))),))
        got, plain = V.verify(m, bad), V.verify(_with_rank(m, None), bad)
        assert got.ok == plain.ok
        if not got.ok:
            assert got.kind == plain.kind == "liveness"
            assert V.replay(bad, got, m) is None

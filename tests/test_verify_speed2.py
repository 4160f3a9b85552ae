"""verify()'s second round of fast paths give the general path's answers.

* liveness: the strongly connected components over the rank-keeping edges
  only, when the machine's ``rgrad`` never rises along an edge
  (:func:`mcsynth.strategy.paths.cycle_edges`) -- the same partition as
  over all edges, and the same verdicts as the brute-force definition;
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import mcsynth.strategy.guarded as G
import mcsynth.strategy.tabulate as T
import mcsynth.strategy.verify as V
from mcsynth.strategy.clause_join import ClauseJoin
from mcsynth.strategy.paths import cycle_edges
from mcsynth.strategy.replay import replay
from mcsynth.strategy.verify_batch import verify_all
from mcsynth.graphs import scc_labels
from mcsynth.logic.ast import Op
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
import itertools

from mcsynth.logic.ast import Const, Formula, Name
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula
from test_verify import agrees_with_brute, brute, cases
from test_verify_speed import guarded_cases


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
    s, t = cycle_edges(src, dst, rank, n)
    if hint:
        assert s.shape[0] <= src.shape[0]
    else:
        # a rising label (any edge i -> j with i < j) is no proof: every edge stays
        assert s.shape[0] == src.shape[0] or not bool((rank[dst] > rank[src]).any())
    assert _partition(scc_labels(n, s, t, method="python")) == \
        _partition(scc_labels(n, src, dst, method="python"))


def _with_rank(m: Mealy, rank: np.ndarray | None) -> Mealy:
    return replace(m, rgrad=rank)


@settings(max_examples=120, deadline=None)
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


@pytest.fixture(scope="module")
def flow() -> Any:
    """The five robots' machines and contracts of the 25-cell flow (robust)."""
    from conftest import ROOT
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario
    scen = load_scenario(ROOT / "encodings" / "scenarios" / "table1_25_5_15.toml")
    res = run_flow(scen, FlowOptions(robust=True, contracts=True))
    return scen, res


def test_robot_machines_judged_alike_with_and_without_the_rank_hint(flow: Any) -> None:
    scen, res = flow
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
            assert replay(bad, got, m) is None


def _renamed(spec: GR1Spec, m: Mealy, suffix: str) -> tuple[GR1Spec, Mealy]:
    """``spec`` and ``m`` with every variable name suffixed (a robot's copy of a contract)."""
    def ren(f: Formula) -> Formula:
        if isinstance(f, Op):
            return Op(f.op, tuple(ren(a) for a in f.args))
        if isinstance(f, Name):
            return Name(f.name + suffix, f.primed)
        return f

    def sec(cs: tuple[Clause, ...]) -> tuple[Clause, ...]:
        return tuple(Clause(ren(c.formula), name=c.name) for c in cs)

    def var(v: Variable) -> Variable:
        return Variable(v.name + suffix, v.domain, v.owner)

    out = GR1Spec(tuple(var(v) for v in spec.variables), sec(spec.env_init),
                  sec(spec.sys_init), sec(spec.env_safety), sec(spec.sys_safety),
                  sec(spec.env_justice), sec(spec.sys_justice))
    return out, replace(m, inputs=tuple(var(v) for v in m.inputs),
                        outputs=tuple(var(v) for v in m.outputs))


def _mixed(a: GR1Spec, b: GR1Spec) -> GR1Spec:
    """``a`` with ``b``'s safety sections: a spec that shares some clauses with ``a``."""
    return replace(a, env_safety=a.env_safety[:1] + b.env_safety,
                   sys_safety=b.sys_safety + a.sys_safety[:1])


def _same_as_one_by_one(jobs: list[tuple[GR1Spec, Mealy]]) -> None:
    together = verify_all([(m, s) for s, m in jobs])
    for (spec, m), got in zip(jobs, together):
        alone = V.verify(m, spec)
        assert got.ok == alone.ok == brute(spec, m)
        if not got.ok:
            assert (got.kind, got.clause, got.trace, got.loop, got.message) == \
                (alone.kind, alone.clause, alone.trace, alone.loop, alone.message)
            assert replay(spec, got, m) is None
        assert got.stats["seconds"] >= 0


@settings(max_examples=80, deadline=None)
@given(cases(), cases(), cases())
def test_verify_all_judges_each_job_as_verify(c1: tuple[GR1Spec, Mealy],
                                              c2: tuple[GR1Spec, Mealy],
                                              c3: tuple[GR1Spec, Mealy]) -> None:
    (s1, m1), (s2, m2), (s3, m3) = c1, c2, c3
    jobs = [(s1, m1), _renamed(s1, m2, "_r2"), _renamed(s2, m2, "_r3"),
            _renamed(_mixed(s1, s3), m3, "_r4"), (s1, m3)]
    _same_as_one_by_one(jobs)


@settings(max_examples=60, deadline=None)
@given(guarded_cases(), guarded_cases(), st.booleans())
def test_verify_all_on_guarded_families_with_tables_forced(c1: tuple[GR1Spec, Mealy],
                                                           c2: tuple[GR1Spec, Mealy],
                                                           forced: bool) -> None:
    saved = G._BUCKET_ROWS_PER_CELL, T._TABLE_LIMIT
    if forced:
        G._BUCKET_ROWS_PER_CELL, T._TABLE_LIMIT = 0, 1 << 16
    try:
        (s1, m1), (s2, m2) = c1, c2
        _same_as_one_by_one([(s1, m1), _renamed(s1, m2, "_b"), _renamed(s2, m1, "_c")])
    finally:
        G._BUCKET_ROWS_PER_CELL, T._TABLE_LIMIT = saved


def test_verify_all_of_specs_of_other_shapes_checks_each_alone() -> None:
    from test_verify import ARBITER, arbiter
    from test_verify import FAIR, follower
    jobs = [(ARBITER, arbiter()), (FAIR, follower(0)), (FAIR, follower(1)), (ARBITER, arbiter())]
    together = verify_all([(m, s) for s, m in jobs])
    assert [r.ok for r in together] == [V.verify(m, s).ok for s, m in jobs]


def test_flow_robots_verified_together_as_one_by_one(flow: Any) -> None:
    scen, res = flow
    jobs = [(res.machines[r], res.contracts[res.machines[r].meta["contract"]].to_spec())
            for r in scen.robot_names]
    assert all(r.ok for r in verify_all(jobs))
    # robot 2's machine with eight transitions redirected at random: verify_all says
    # what verify says about it, in r2's names, and the others still pass
    m2, s2 = jobs[1]
    rng = np.random.default_rng(3)
    to = np.asarray(m2.trans_to).copy()
    e = rng.choice(to.shape[0], size=8, replace=False)
    to[e] = rng.integers(0, m2.n_nodes, size=8)
    broken = replace(m2, trans_to=to)
    got = verify_all([jobs[0], (broken, s2), jobs[2]])
    alone = V.verify(broken, s2)
    assert got[0].ok and got[2].ok and got[1].ok == alone.ok
    if not alone.ok:
        assert (got[1].kind, got[1].trace, got[1].message) == (alone.kind, alone.trace,
                                                               alone.message)
        assert all(k.endswith("_r2") for k in got[1].trace[0])
        assert replay(s2, got[1], broken) is None


_JV = (Variable("p", Domain.int_range(0, 4), "env"), Variable("q", BOOL, "env"),
       Variable("c", Domain.enum(("s", "u", "d")), "env"), Variable("w", Domain.int_range(-1, 1), "env"))
_JATOMS: list[Formula] = ([Op("=", (Name("p"), Const(i))) for i in range(5)] + [Name("q")]
                          + [Op("=", (Name("c"), Const(v))) for v in ("s", "u", "d")]
                          + [Op("<", (Name("w"), Name("p"))), Op("=", (Name("w"), Const(-1)))])


@settings(max_examples=150, deadline=None)
@given(st.lists(st.recursive(st.sampled_from(_JATOMS), lambda sub: st.one_of(
    st.builds(lambda f: Op("!", (f,)), sub), st.builds(lambda f, g: Op("&", (f, g)), sub, sub),
    st.builds(lambda f, g: Op("|", (f, g)), sub, sub),
    st.builds(lambda f, g: Op("->", (f, g)), sub, sub)), max_leaves=5), min_size=1, max_size=4),
    st.permutations(list(range(4))))
def test_dense_join_lists_the_models_of_full_enumeration(fs: list[Formula],
                                                         order: list[int]) -> None:
    free = [(_JV[i].name, _JV[i]) for i in order]
    vmap = T.VarMap({v.name: v for v in _JV})
    join = ClauseJoin([Clause(f) for f in fs], vmap, free, {}, 1)
    want = []
    for vals in itertools.product(*(list(v.domain.codes()) for _, v in free)):
        a = {k: np.asarray([x]) for (k, _), x in zip(free, vals)}
        if all(bool(np.asarray(compile_formula(f, vmap)(a)).reshape(-1)[0]) for f in fs):
            want.append(tuple(int(x) for x in vals))
    assert int(join.counts()[0]) == len(want)
    assert sorted(join.models(0)) == sorted(want)

"""Independent model checking of a Mealy strategy against its GR(1) spec.

:func:`verify` checks the closed loop of a :class:`~mcsynth.strategy.mealy.Mealy`
machine with every environment the spec's assumptions allow, using nothing
of the solver that produced the machine:

1. *init* -- the initial nodes cover the initial valuations the chosen
   :class:`~mcsynth.engines.base.InitSemantics` quantifies universally (every
   env_init input valuation for ``ALL_ENV_EXIST_SYS_INIT``; every full
   valuation of env_init & sys_init for ``ALL_INIT`` and ``ROBOTICS``; for
   ``ONE_SIDE_INIT``, as gr1c defines it, every full valuation of a nonempty
   env_init (or of ``True`` when both are empty), while a nonempty sys_init
   is existential: at least one initial node), and every initial node a run
   may start from satisfies sys_init;
2. *safety / deadlock / nondeterminism* -- from every reachable node, every
   environment move that env_safety allows has exactly one successor (at
   least one when ``deterministic=False``), and every such transition
   satisfies sys_safety.  Edges are evaluated all at once with
   :func:`~mcsynth.logic.evaluate.compile_formula`; the number of allowed
   moves per node is counted by a clause join: the primed inputs are split
   into groups that no env_safety clause connects, each group's valuations
   are enumerated once against the distinct current values its clauses read,
   and the counts multiply.  Both are *guard-aware*: a clause ``G -> H`` whose
   guard reads only known values is evaluated only where ``G`` holds
   (guards ``x = c & y = d`` are matched by a sorted join), so a family of
   thousands of motion clauses costs about one clause per state; unguarded
   clauses over primed inputs alone (``s' <-> f(pos')``) prune a group's
   valuations once for every state.  A group whose grid times its distinct
   contexts is too large (the one-hot ``free_i`` cells and sensors of a
   holistic multi-robot spec tie 2^32 input valuations to a few positions)
   is enumerated instead by the clause join of game construction
   (:class:`mcsynth.engines.join.Join`, binding one variable at a time and
   dropping partial rows as soon as a clause fails), which costs about the
   number of admissible moves; it shares no code with the solver's
   fixpoint.  Only when a node has fewer distinct successors than allowed
   moves are the moves enumerated, to name one;
3. *liveness* -- no reachable fair cycle violates the GR(1) implication: for
   each system goal ``J_j``, the graph restricted to nodes outside ``J_j`` has
   no non-trivial strongly connected component that meets every env justice
   (the emptiness check of a generalized Büchi automaton by SCC
   decomposition, as in Emerson--Lei 1987 and the fair-cycle detection of
   Clarke, Grumberg and Peled, *Model Checking*, ch. 6).  When the
   machine's reach annotation (``rgrad``) never rises along those edges --
   checked, not trusted -- every cycle keeps one rank, and the components
   are computed over the rank-keeping edges alone
   (:func:`mcsynth.strategy.paths.cycle_edges`).

A failure comes with a counterexample: a finite trace (safety, deadlock,
init) or a lasso whose suffix from ``loop`` repeats forever (liveness).
:func:`mcsynth.strategy.replay.replay` re-evaluates such a trace from its
valuations alone, so tests and callers can confirm that it really shows what
it claims.

This module owns the check itself (:class:`Verifier`: init, safety,
deadlock and nondeterminism, liveness).  Its parts live beside it: the
verdict (:mod:`~mcsynth.strategy.verdict`), compiled and tabulated formulas
(:mod:`~mcsynth.strategy.tabulate`), guarded pieces and their evaluation
(:mod:`~mcsynth.strategy.clause_pieces`, :mod:`~mcsynth.strategy.guarded`),
the clause join that counts allowed moves (:mod:`~mcsynth.strategy.clause_join`),
graph paths (:mod:`~mcsynth.strategy.paths`), and the batch check of many
machines (:mod:`~mcsynth.strategy.verify_batch`).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from mcsynth import limits
from mcsynth.engines.base import InitSemantics
from mcsynth.engines.arrays import unique
from mcsynth.errors import McsynthError
from mcsynth.graphs import scc_labels
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.clause_join import ClauseJoin
from mcsynth.strategy.clause_pieces import forget_keys, formula_keys
from mcsynth.strategy.guarded import conj_mask
from mcsynth.strategy.mealy import Mealy, input_codes
from mcsynth.strategy.paths import bfs, cycle_edges, path_to, segment
from mcsynth.strategy.tabulate import (
    Columns, VarMap, all_masks, clause_masks, compile_cached, state_assignment, truth,
    vars_by_name,
)
from mcsynth.strategy.verdict import FailureKind, Value, VerifyResult, decode

__all__ = ["verify", "Verifier", "check_variables", "ALL_ENV_EXIST_SYS_INIT"]


ALL_ENV_EXIST_SYS_INIT = InitSemantics.ALL_ENV_EXIST_SYS_INIT


def _distinct_rows(variables: Sequence[Variable], rows: np.ndarray) -> int:
    """Number of distinct rows of codes (one mixed-radix integer each when it fits)."""
    if not rows.shape[0]:
        return 0
    if float(np.prod([v.domain.size for v in variables], dtype=np.float64)) >= 2.0 ** 62:
        return int(np.unique(rows, axis=0).shape[0])  # pragma: no cover - huge domains
    code = np.zeros(rows.shape[0], dtype=np.int64)
    for j, v in enumerate(variables):
        code = code * v.domain.size + (rows[:, j] - v.domain.lo)
    return int(unique(code).shape[0])


def check_variables(mealy: Mealy, spec: GR1Spec) -> None:
    """Raise unless ``mealy`` is a well-formed machine over the spec's variables."""
    want = ([(v.name, v.domain) for v in spec.inputs], [(v.name, v.domain) for v in spec.outputs])
    have = ([(v.name, v.domain) for v in mealy.inputs], [(v.name, v.domain) for v in mealy.outputs])
    if want != have:
        raise McsynthError(
            "verify: the strategy's variables "
            f"({', '.join(n for n, _ in have[0] + have[1])}) do not match the spec's "
            f"({', '.join(n for n, _ in want[0] + want[1])}) in order, name and domain")
    width = len(mealy.inputs) + len(mealy.outputs)
    if mealy.state.ndim != 2 or mealy.state.shape[1] != width:
        raise McsynthError(f"verify: strategy states must have {width} columns")
    if mealy.n_transitions and (mealy.trans_to.min() < 0 or mealy.trans_to.max() >= mealy.n_nodes):
        raise McsynthError("verify: a transition points to a node that does not exist")
    if mealy.initial.size and (mealy.initial.min() < 0 or mealy.initial.max() >= mealy.n_nodes):
        raise McsynthError("verify: an initial node does not exist")
    for i, v in enumerate(mealy.variables):
        if mealy.n_nodes:
            col = mealy.state[:, i]
            if col.min() < v.domain.lo or col.max() > v.domain.hi:
                raise McsynthError(f"verify: a node gives {v.name} a value outside {v.domain}")


def verify(mealy: Mealy, spec: GR1Spec, init: InitSemantics = ALL_ENV_EXIST_SYS_INIT, *,
           deterministic: bool = True) -> VerifyResult:
    """Model-check ``mealy`` in closed loop with every environment ``spec`` admits.

    ``deterministic`` demands at most one successor per allowed environment
    move (the gr1c layout); with ``False`` every successor is checked.
    """
    limits.check("verification")
    check_variables(mealy, spec)
    try:
        return Verifier(mealy, spec, init, deterministic).run()
    finally:
        forget_keys()


class Verifier:
    """One model check of one machine against one spec (:func:`verify` runs it)."""

    def __init__(self, mealy: Mealy, spec: GR1Spec, init: InitSemantics,
                 deterministic: bool, vmap: "VarMap | None" = None) -> None:
        self.m = mealy
        self.spec = spec
        self.init = init
        self.deterministic = deterministic
        self.vmap = vars_by_name(spec) if vmap is None else vmap
        self.variables = mealy.variables
        self.k = len(mealy.inputs)
        self.n = mealy.n_nodes
        self.ptr = np.asarray(mealy.trans_ptr, dtype=np.int64)
        self.to = np.asarray(mealy.trans_to, dtype=np.int64)
        self.src = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.ptr))
        self.state = np.asarray(mealy.state, dtype=np.int64)
        self.cols = [np.ascontiguousarray(self.state[:, i]) for i in range(self.state.shape[1])]
        self.stats: dict[str, Any] = {"nodes": self.n, "transitions": int(self.to.shape[0])}

    # -- results
    def _trace(self, nodes: Sequence[int]) -> tuple[dict[str, Value], ...]:
        return tuple(decode(self.variables, self.state[i]) for i in nodes)

    def _fail(self, kind: FailureKind, clause: Clause | None, nodes: list[int],
              message: str, loop: int | None = None,
              extra: dict[str, Value] | None = None) -> VerifyResult:
        trace = self._trace([i for i in nodes if i >= 0])
        if extra is not None:
            trace = trace + (extra,)
        return VerifyResult(False, kind, clause, trace, loop, tuple(nodes), message, self.stats)

    # -- 1. initial nodes
    def _check_init(self) -> tuple[VerifyResult | None, np.ndarray]:
        spec, m = self.spec, self.m
        initial = unique(np.asarray(m.initial, dtype=np.int64))
        a = state_assignment(self.variables, self.state, initial)
        ni = initial.shape[0]
        env_ok = all_masks(clause_masks(spec.env_init, self.vmap, a, ni), ni)
        sys_masks = clause_masks(spec.sys_init, self.vmap, a, ni)
        starts = initial[env_ok]
        for c, mask in zip(spec.sys_init, sys_masks):
            bad = np.nonzero(env_ok & ~mask)[0]
            if bad.size:
                node = int(initial[bad[0]])
                return self._fail("init", c, [node],
                                  f"initial node {node} violates the initial guarantee "
                                  f"{c.describe()}"), starts
        if self.init is InitSemantics.ONE_SIDE_INIT and spec.sys_init:
            if spec.env_init:
                raise McsynthError("verify: ONE_SIDE_INIT needs env_init or sys_init to be "
                                   "empty; both are given")
            # gr1c's reading: the strategy picks one state of SYSINIT, so one
            # initial node suffices (each was checked against sys_init above)
            self.stats["initial_valuations"] = 1
            if not starts.size:
                return self._fail("init", spec.sys_init[0], [-1],
                                  "no initial node: under ONE_SIDE_INIT the strategy must "
                                  "start in a state of sys_init"), starts
            return None, starts
        universal = self.init is InitSemantics.ALL_ENV_EXIST_SYS_INIT
        scope = list(m.inputs) if universal else list(self.variables)
        clauses = list(spec.env_init) if universal else list(spec.env_init) + list(spec.sys_init)
        width = len(scope)
        free = [(v.name, v) for v in scope]
        stray = set().union(*(formula_keys(c.formula) for c in clauses)) - {k for k, _ in free}
        if stray:
            raise McsynthError(
                "verify: under " + self.init.value + " the initial condition may not read "
                + ", ".join(sorted(stray)))
        join = ClauseJoin(clauses, self.vmap, free, {}, 1)
        need = int(join.counts()[0])
        start_rows = self.state[starts, :width]
        have = _distinct_rows(scope, start_rows)
        self.stats["initial_valuations"] = need
        if have < need:
            covered = {tuple(int(x) for x in row) for row in start_rows}
            for model in join.models(0):
                if model not in covered:
                    val = decode(scope, model)
                    what = "input" if universal else "initial state"
                    shown = ", ".join(f"{k}={v}" for k, v in val.items())
                    return self._fail("init", None, [-1],
                                      f"no initial node for the {what} {shown}",
                                      extra=val), starts
        return None, starts

    # -- 2. reachability, safety, deadlock
    def run(self) -> VerifyResult:
        bad, starts = self._check_init()
        if bad is not None:
            return bad
        spec = self.spec
        m_edges = self.to.shape[0]
        a = self._edges(self.src, self.to)
        env_edge = conj_mask(spec.env_safety, self.vmap, a, m_edges)
        dist, parent = bfs(self.ptr, self.to, env_edge, starts)
        reach = dist >= 0
        live_edge = env_edge & reach[self.src]
        self.stats["reachable"] = int(reach.sum())
        self.stats["env_edges"] = int(live_edge.sum())

        # safety: the shallowest violating transition over all clauses gives the
        # shortest trace, and a BFS path to it crosses only shallower, hence
        # safe, transitions (the first clause's shallowest one need not)
        eids = np.nonzero(live_edge)[0]
        sub = a if eids.shape[0] == m_edges else self._edges(self.src[eids], self.to[eids])
        best: tuple[int, int, Clause] | None = None
        # every clause at once first (guard-aware, tabulated); clause by clause
        # only when some transition breaks one, to find the shallowest
        clean = bool(conj_mask(spec.sys_safety, self.vmap, sub, eids.shape[0]).all())
        for c in () if clean else spec.sys_safety:
            viol = ~truth(compile_cached(c.formula, self.vmap), sub, eids.shape[0])
            if viol.any():
                cand = eids[viol]
                e = int(cand[np.argmin(dist[self.src[cand]])])
                d = int(dist[self.src[e]])
                if best is None or d < best[0]:
                    best = (d, e, c)
        if best is not None:
            _, e, c = best
            path = path_to(parent, int(self.src[e])) + [int(self.to[e])]
            return self._fail("safety", c, path,
                              f"transition {path[-2]} -> {path[-1]} violates the "
                              f"safety guarantee {c.describe()}")

        r = self._check_moves(reach, live_edge, dist, parent)
        if r is not None:
            return r
        return self._check_liveness(reach, live_edge, parent)

    def _edges(self, src: np.ndarray, dst: np.ndarray) -> Columns:
        """The assignment of the edges ``src -> dst`` (current and next values)."""
        source: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for i, v in enumerate(self.variables):
            source[key(v.name)] = (self.cols[i], src)
            source[key(v.name, True)] = (self.cols[i], dst)
        return Columns(source)

    def _check_moves(self, reach: np.ndarray, live_edge: np.ndarray, dist: np.ndarray,
                     parent: np.ndarray) -> VerifyResult | None:
        spec, m = self.spec, self.m
        read: set[str] = set()
        for c in spec.env_safety:
            read |= formula_keys(c.formula)
        for out in m.outputs:
            if key(out.name, True) in read:
                raise McsynthError(
                    f'verify: an assumption reads the next value of output "{out.name}"')
        rnodes = np.nonzero(reach)[0]
        ctx = state_assignment(self.variables, self.state, rnodes)
        free = [(key(v.name, True), v) for v in m.inputs]
        join = ClauseJoin(spec.env_safety, self.vmap, free, ctx, rnodes.shape[0])
        allowed = join.counts()
        eids = np.nonzero(live_edge)[0]
        if eids.shape[0] == self.to.shape[0]:
            src, dst = self.src, self.to
        else:
            src, dst = self.src[eids], self.to[eids]
        codes = input_codes(m)      # None past 62 bits of (node, input) pairs
        if codes is not None:
            width = int(np.prod([v.domain.size for v in m.inputs], dtype=np.int64))
            pair = src * width + codes[dst]
        else:  # pragma: no cover - astronomically many inputs
            rows = np.concatenate([src[:, None], self.state[dst, :self.k]], axis=1)
            pair = np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1)
        # edges grouped by (node, input): a repeated transition u -> v is
        # harmless, a second target for the same (node, input) is not.  Within
        # a group any two different targets differ somewhere side by side, so
        # the targets need no order; CSR edges usually come sorted already.
        # (the explicit engine's machines come sorted: mealy.by_input)
        order: np.ndarray | None = None
        if pair.shape[0] > 1 and bool((pair[1:] < pair[:-1]).any()):
            order = np.argsort(pair, kind="stable")
            ps, ds = pair[order], dst[order]
        else:
            ps, ds = pair, dst
        new_pair = np.ones(ps.shape[0], dtype=bool)
        new_pair[1:] = ps[1:] != ps[:-1]
        other = ~new_pair
        other[1:] &= ds[1:] != ds[:-1]
        if self.deterministic and other.any():
            at = int(np.argmax(other))
            e = int(eids[at if order is None else order[at]])
            u = int(self.src[e])
            inp = decode(m.inputs, self.state[self.to[e], :self.k])
            shown = ", ".join(f"{k}={v}" for k, v in inp.items())
            return self._fail("nondeterminism", None, path_to(parent, u),
                              f"node {u} has several successors for the input {shown}",
                              extra=inp)
        # the sort keeps each node's edges together and in node order (the node is
        # the key's high part), so a running count of new pairs gives each node's
        distinct_run = np.zeros(ps.shape[0] + 1, dtype=np.int64)
        np.cumsum(new_pair, out=distinct_run[1:])
        bounds = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=self.n), out=bounds[1:])
        distinct = (distinct_run[bounds[1:]] - distinct_run[bounds[:-1]])[rnodes]
        short = np.nonzero(distinct < allowed)[0]
        self.stats["env_moves"] = int(allowed.sum())
        if short.size == 0:
            return None
        row = int(short[np.argmin(dist[rnodes[short]])])
        u = int(rnodes[row])
        succ = self.to[self.ptr[u]:self.ptr[u + 1]]
        eok = live_edge[self.ptr[u]:self.ptr[u + 1]]
        have = {tuple(int(x) for x in self.state[j, :self.k]) for j in succ[eok]}
        for model in join.models(row):
            if model not in have:
                inp = decode(m.inputs, model)
                shown = ", ".join(f"{k}={v}" for k, v in inp.items())
                return self._fail("deadlock", None, path_to(parent, u),
                                  f"node {u} has no successor for the allowed input {shown}",
                                  extra=inp)
        raise AssertionError("verify: move count and move enumeration disagree")

    # -- 3. liveness
    def _check_liveness(self, reach: np.ndarray, live_edge: np.ndarray,
                        parent: np.ndarray) -> VerifyResult:
        spec = self.spec
        if not spec.sys_justice:
            return VerifyResult(True, stats=self.stats)
        nodes_a = state_assignment(self.variables, self.state)
        goals = clause_masks(spec.sys_justice, self.vmap, nodes_a, self.n)
        fair = clause_masks(spec.env_justice, self.vmap, nodes_a, self.n)
        for clause, goal in zip(spec.sys_justice, goals):
            inside = reach & ~goal
            e_ok = live_edge & inside[self.src] & inside[self.to]
            s, t = self.src[e_ok], self.to[e_ok]
            cs, ct = cycle_edges(s, t, self.m.rgrad, self.n)
            labels = scc_labels(self.n, cs, ct)
            ncomp = int(labels.max()) + 1 if self.n else 0
            size = np.bincount(labels[inside], minlength=ncomp)
            nontrivial = size > 1
            nontrivial[labels[s[s == t]]] = True
            cand = nontrivial.copy()
            for fm in fair:
                hit = np.zeros(ncomp, dtype=bool)
                hit[labels[inside & fm]] = True
                cand &= hit
            if not cand.any():
                continue
            comp = int(np.nonzero(cand)[0][0])
            members = inside & (labels == comp)
            lasso, loop = self._lasso(members, e_ok, parent, fair)
            return self._fail("liveness", clause, lasso,
                              f"a fair cycle never reaches the goal {clause.describe()}",
                              loop=loop)
        return VerifyResult(True, stats=self.stats)

    def _lasso(self, members: np.ndarray, e_ok: np.ndarray, parent: np.ndarray,
               fair: list[np.ndarray]) -> tuple[list[int], int]:
        entry = int(np.nonzero(members)[0][0])
        prefix = path_to(parent, entry)
        cycle: list[int] = []
        here = entry
        for fm in fair:
            if fm[here] or any(fm[j] for j in cycle):
                continue
            w = int(np.nonzero(members & fm)[0][0])
            cycle += segment(self.ptr, self.to, e_ok, members, here, w, False)
            here = w
        cycle += segment(self.ptr, self.to, e_ok, members, here, entry, not cycle)
        # the cycle ends at ``entry``: drop it, the loop jumps back to it
        loop = len(prefix) - 1
        return prefix + cycle[:-1], loop

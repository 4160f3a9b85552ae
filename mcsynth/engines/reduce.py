"""Cone-of-influence reduction for GR(1): solve without the outputs nobody reads.

A system variable ``v`` is *unobserved* when no environment clause (init,
safety, justice) and no system goal mentions it: only system init and
safety clauses do.  The paper's per-robot ``steps`` counter (Spellini et
al., CODES+ISSS 2019, Sec. 4.1: "each robot stores an integer value to
represent the number of steps it performed") is such a variable; it
multiplies the game by its domain size per robot (8 for one robot, 8^k for
the holistic C_S of k robots) without influencing who wins.

The reduction is the classic cone of influence of model checking
(Clarke, Grumberg and Peled, *Model Checking*, Sec. 13), used in the
direction that is always sound for games:

* The *reduced* spec drops the unobserved outputs and every system clause
  that mentions one.  Dropping guarantees can only help the system, and the
  environment's constraints do not change, so an unrealizable reduced spec
  means an unrealizable original.
* A clause that could restrict a kept variable's next value (a kept primed
  name outside an implication's premise) means the dropped outputs are
  state, not bookkeeping: then nothing is dropped.
* A realizable reduced spec gives a strategy over the other variables;
  :meth:`Reduction.lift` re-adds the dropped outputs by a forward search
  over the machine: at each transition it picks, among the values of the
  dropped outputs, the first that satisfies every dropped clause (given the
  current node, its dropped values and the successor).  If some transition
  has no such value, lifting fails (the dropped clauses did constrain the
  game) and the caller solves the full game instead.

Whatever comes out is a machine over the original variables, which the
caller model-checks against the *original* spec; the reduction is never
trusted.  Variables whose dropped clauses mention other dropped variables
are handled together (connected groups).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from mcsynth.engines.arrays import expand, unique
from mcsynth.engines.clause_tables import split_conjuncts
from mcsynth.logic.ast import Formula, Name, Op, conj, names, walk
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["Reduction", "reduce_spec", "unobserved_outputs"]

_MAX_COMBOS = 1 << 16          # joint values of the dropped outputs we enumerate per step
_EAGER_ROWS = 1 << 18          # a lift table of at most this many rows is filled at once


class _Reads:
    """What each formula reads (``(name, primed)`` pairs, variable names), found in
    one walk per formula however often asked.

    Formulas are keyed by identity and kept alive with the memo, so no id is
    reused while it lives (one reduction: the spec's clauses and their parts).
    """

    def __init__(self) -> None:
        self._memo: dict[int, tuple[Formula, frozenset[tuple[str, bool]], frozenset[str]]] = {}

    def _scan(self, f: Formula) -> tuple[Formula, frozenset[tuple[str, bool]], frozenset[str]]:
        hit = self._memo.get(id(f))
        if hit is None:
            pairs = frozenset((n.name, n.primed) for n in walk(f) if isinstance(n, Name))
            hit = self._memo[id(f)] = (f, pairs, frozenset(n for n, _ in pairs))
        return hit

    def pairs(self, f: Formula) -> frozenset[tuple[str, bool]]:
        return self._scan(f)[1]

    def support(self, f: Formula) -> frozenset[str]:
        return self._scan(f)[2]


def unobserved_outputs(spec: GR1Spec, reads: _Reads | None = None) -> tuple[str, ...]:
    """System variables read only by system init and safety clauses (see module docstring)."""
    reads = reads or _Reads()
    outputs = {v.name for v in spec.outputs}
    observed: set[str] = set()
    # goals first: they usually name every output, and then nothing else is walked
    for sec in ("sys_justice", "env_justice", "env_init", "env_safety"):
        for c in spec.section(sec):  # type: ignore[arg-type]
            observed |= reads.support(c.formula)
            if outputs <= observed:
                return ()
    # system init and safety clauses are propositional (Clause): they never observe
    return tuple(v.name for v in spec.outputs if v.name not in observed)


@dataclass(frozen=True)
class Reduction:
    """A reduced spec and what is needed to lift its strategies back."""

    original: GR1Spec
    spec: GR1Spec                          # without the dropped outputs and their clauses
    dropped: tuple[Variable, ...]          # in the original's variable order
    init_clauses: tuple[Clause, ...]       # dropped sys_init clauses
    safety_clauses: tuple[Clause, ...]     # dropped sys_safety clauses
    init_reads: frozenset[str] = frozenset()                   # variables the first read
    safety_reads: frozenset[tuple[str, bool]] = frozenset()    # (name, primed) the second read

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.dropped)

    def lift(self, m: Mealy) -> Mealy | None:
        """``m`` (over the reduced spec) with the dropped outputs re-added, or None.

        None when some reachable transition has no value of the dropped
        outputs satisfying the dropped clauses.
        """
        return _lift(self, m)


def reduce_spec(spec: GR1Spec) -> Reduction | None:
    """The cone-of-influence reduction of ``spec``, or None when nothing can be dropped."""
    reads = _Reads()
    drop = set(unobserved_outputs(spec, reads))
    if not drop or len(drop) == len(spec.variables):
        return None             # nothing to drop, or nothing left to play on
    dropped = tuple(v for v in spec.variables if v.name in drop)
    combos = 1
    for v in dropped:
        combos *= v.domain.size
    if combos > _MAX_COMBOS:
        return None
    # a dropped clause that ties the dropped outputs to the next values of kept
    # variables (one-hot positions: the "outputs" are the system's state) means
    # the lift would fail and the reduced solve be wasted: given up at the first
    split = _split(spec.sys_safety, drop, reads,
                   bail=lambda c: _constrains_kept_next(c.formula, drop))
    if split is None:
        return None
    keep_safe, gone_safe, safe_parts = split
    got = _split(spec.sys_init, drop, reads)
    assert got is not None          # no bail: always split
    keep_init, gone_init, init_parts = got
    reduced = GR1Spec(
        tuple(v for v in spec.variables if v.name not in drop),
        spec.env_init, keep_init, spec.env_safety, keep_safe,
        spec.env_justice, spec.sys_justice, name=spec.name)
    init_reads = frozenset().union(*(reads.support(f) for f in init_parts))
    safety_reads = frozenset().union(*(reads.pairs(f) for f in safe_parts))
    return Reduction(spec, reduced, dropped, gone_init, gone_safe, init_reads, safety_reads)


def _constrains_kept_next(f: Formula, drop: set[str]) -> bool:
    """Can ``f`` restrict the next value of a kept variable?  Syntactically: a
    kept primed name outside the premise of an implication (a premise only
    selects when the clause applies)."""
    body = f.args[1] if isinstance(f, Op) and f.op == "->" else f
    return any(p and n not in drop for n, p in names(body))


def _split(clauses: Sequence[Clause], drop: set[str], reads: _Reads,
           bail: Callable[[Clause], bool] | None = None
           ) -> tuple[tuple[Clause, ...], tuple[Clause, ...], list[Formula]] | None:
    """(kept, dropped) clauses, and the conjuncts the dropped ones are made of; a
    clause's top-level conjuncts are split first, so ``init pos = 0 && steps = 0``
    keeps ``pos = 0`` in the reduced spec.  None as soon as ``bail`` holds of a
    dropped clause."""
    keep: list[Clause] = []
    gone: list[Clause] = []
    gone_parts: list[Formula] = []
    for c in clauses:
        if not (reads.support(c.formula) & drop):
            keep.append(c)
            continue
        parts = split_conjuncts(c.formula)
        mine = [f for f in parts if reads.support(f) & drop]
        rest = [f for f in parts if not (reads.support(f) & drop)]
        g = Clause(conj(mine), c.loc, c.name)
        if bail is not None and bail(g):
            return None
        if rest:
            keep.append(Clause(conj(rest), c.loc, c.name))
        gone.append(g)
        gone_parts += mine
    return tuple(keep), tuple(gone), gone_parts


def _combos(vs: Sequence[Variable]) -> np.ndarray:
    """Every joint code of ``vs``, one row each (first variable slowest)."""
    if not vs:
        return np.zeros((1, 0), dtype=np.int64)
    grids = np.meshgrid(*[np.asarray(list(v.domain.codes()), dtype=np.int64) for v in vs],
                        indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def _conj(clauses: Sequence[Clause], vmap: dict[str, Variable]
          ) -> Callable[[dict[str, Any], "int | tuple[int, ...]"], np.ndarray]:
    """The conjunction of ``clauses`` as ``holds(assignment, shape)``.

    The assignment's arrays may have any shapes that broadcast to ``shape``
    (numpy broadcasting, as :func:`compile_formula` evaluates elementwise).
    """
    fns = [compile_formula(c.formula, vmap) for c in clauses]

    def holds(a: dict[str, Any], shape: int | tuple[int, ...]) -> np.ndarray:
        out = np.ones(shape, dtype=bool)
        for fn in fns:
            out &= np.broadcast_to(np.asarray(fn(a), dtype=bool), out.shape)
        return out
    return holds


def _first_choice(ok: np.ndarray) -> np.ndarray:
    """Per row of ``ok`` (rows x combos), the first true column, -1 where none."""
    first = ok.argmax(axis=1)
    return np.where(ok[np.arange(ok.shape[0]), first], first, -1)


def _rows_key(cols: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of the (nonempty) column stack ``cols``: representatives, inverse.

    The columns hold small codes, so each row is packed into one int64
    (mixed radix) and deduplicated in one flat ``np.unique``.
    """
    key = np.zeros(cols[0].shape[0], dtype=np.int64)
    span = 1
    for col in cols:
        lo = int(col.min()) if col.size else 0
        width = (int(col.max()) - lo + 1) if col.size else 1
        if span * width >= (1 << 62):
            mat = np.stack(cols, axis=1)
            _, first, inv = np.unique(mat, axis=0, return_index=True, return_inverse=True)
            return first.astype(np.int64), inv.reshape(-1).astype(np.int64)
        key += (col - lo) * span
        span *= width
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    return first.astype(np.int64), inv.reshape(-1).astype(np.int64)


class _StepTable:
    """The dropped outputs' next values, per transition context, filled on demand.

    A transition's *context* is what the dropped clauses read of it: the kept
    variables they read unprimed (at the source) and primed (at the target).
    ``lookup(e, c)`` gives, for transitions ``e`` taken with current dropped
    combo ``c``, the first next combo satisfying the dropped clauses (-1 if
    none); each (context, combo) pair is evaluated once, for all next combos
    at a time, and only when the forward search meets it.
    """

    def __init__(self, holds: Callable[[dict[str, Any], Any], np.ndarray], state: np.ndarray,
                 cols: dict[str, int], ptr: np.ndarray, to: np.ndarray, sup_cur: list[str],
                 sup_next: list[str], combos: np.ndarray, dnames: list[str]) -> None:
        self.holds, self.combos, self.dnames = holds, combos, dnames
        self.nc = nc = combos.shape[0]
        n = ptr.shape[0] - 1
        src_e = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr))
        keycols = ([state[src_e, cols[nm]] for nm in sup_cur]
                   + [state[to, cols[nm]] for nm in sup_next])
        if keycols and to.size:
            rep, self.ctx = _rows_key(keycols)
        else:
            rep, self.ctx = np.zeros(1, dtype=np.int64), np.zeros(to.shape[0], dtype=np.int64)
        self.cur = {nm: state[src_e[rep], cols[nm]] for nm in sup_cur} if to.size else {}
        self.nxt = {nm: state[to[rep], cols[nm]] for nm in sup_next} if to.size else {}
        self.table = np.full(rep.shape[0] * nc, -2, dtype=np.int64)
        if to.size and self.table.shape[0] * nc <= _EAGER_ROWS:
            # small enough to fill at once: one evaluation instead of one per search layer
            self._fill(np.arange(self.table.shape[0], dtype=np.int64))

    def lookup(self, e: np.ndarray, c: np.ndarray) -> np.ndarray:
        key = self.ctx[e] * self.nc + c
        miss = key[self.table[key] == -2]
        if miss.size:
            self._fill(unique(miss))
        return self.table[key]

    def _fill(self, miss: np.ndarray) -> None:
        """Table entries of the (context, combo) keys ``miss``, in blocks of 2^20 rows."""
        nc = self.nc
        for lo in range(0, miss.shape[0], max(1, (1 << 20) // nc)):
            blk = miss[lo:lo + max(1, (1 << 20) // nc)]
            cx, cc = blk // nc, blk % nc
            # rows are (context, current combo), columns the next combos: what a
            # clause reads of the context alone is computed once per row, not per cell
            a: dict[str, Any] = {}
            for nm, col in self.cur.items():
                a[nm] = col[cx][:, None]
            for nm, col in self.nxt.items():
                a[nm + "'"] = col[cx][:, None]
            for k, nm in enumerate(self.dnames):
                a[nm] = self.combos[cc, k][:, None]
                a[nm + "'"] = self.combos[:, k][None, :]
            ok = self.holds(a, (blk.shape[0], nc))
            self.table[blk] = _first_choice(ok)


def _init_choice(holds: Callable[[dict[str, Any], Any], np.ndarray],
                 kept: dict[str, np.ndarray], combos: np.ndarray, dnames: list[str],
                 n: int) -> np.ndarray:
    """Per initial node (its kept values ``kept``), the first dropped combo the
    dropped init clauses allow, -1 if none; evaluated once per distinct row."""
    nc = combos.shape[0]
    if kept:
        rep, inv = _rows_key(list(kept.values()))
    else:
        rep, inv = np.zeros(1, dtype=np.int64), np.zeros(n, dtype=np.int64)
    a: dict[str, Any] = {nm: np.repeat(col[rep], nc) for nm, col in kept.items()}
    for k, nm in enumerate(dnames):
        a[nm] = np.tile(combos[:, k], rep.shape[0])
    ok = holds(a, rep.shape[0] * nc).reshape(rep.shape[0], nc)
    return _first_choice(ok)[inv]


def _lift(red: Reduction, m: Mealy) -> Mealy | None:
    orig = red.original
    vmap = {v.name: v for v in orig.variables}
    cols = {v.name: i for i, v in enumerate(m.variables)}
    full_vars = orig.inputs + orig.outputs
    combos = _combos(red.dropped)                  # (nc, d)
    nc = combos.shape[0]
    dnames = [v.name for v in red.dropped]
    init_ok = _conj(red.init_clauses, vmap)
    step_ok = _conj(red.safety_clauses, vmap)
    state = np.asarray(m.state, dtype=np.int64)
    # the dropped clauses read few of the kept variables: evaluate them once
    # per distinct context (support values, dropped values), not per transition
    sup_init = sorted(red.init_reads & set(cols))
    sup_cur = sorted({n for n, p in red.safety_reads if not p} & set(cols))
    sup_next = sorted({n for n, p in red.safety_reads if p} & set(cols))

    init_nodes = np.asarray(m.initial, dtype=np.int64)
    c0 = _init_choice(init_ok, {nm: state[init_nodes, cols[nm]] for nm in sup_init}, combos,
                      dnames, init_nodes.shape[0])
    if (c0 < 0).any():
        return None
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to, dtype=np.int64)
    steps = _StepTable(step_ok, state, cols, ptr, to, sup_cur, sup_next, combos, dnames)
    node_src: list[np.ndarray] = []          # reduced node of each lifted node
    node_c: list[np.ndarray] = []            # dropped-values combo of each lifted node
    count = [0]
    space = m.n_nodes * nc
    dense = np.full(space, -1, dtype=np.int64) if space <= (1 << 26) else None
    ids: dict[int, int] = {}

    def intern(keys: np.ndarray) -> np.ndarray:
        if dense is not None:
            # only the keys not seen yet are sorted (most successors are known nodes);
            # new ids go to them in key order, as a sort of all the keys would give
            got = dense[keys]
            miss = got < 0
            fresh = unique(keys[miss]) if miss.any() else keys[:0]
            node_src.append(fresh // nc)
            node_c.append(fresh % nc)
            if fresh.size:
                dense[fresh] = np.arange(count[0], count[0] + fresh.shape[0], dtype=np.int64)
                count[0] += fresh.shape[0]
                got = dense[keys]
            return got
        uniq, inv = np.unique(keys, return_inverse=True)
        got = np.array([ids.get(k, -1) for k in uniq.tolist()], dtype=np.int64)
        new = got < 0
        fresh = uniq[new]
        got[new] = np.arange(count[0], count[0] + fresh.shape[0], dtype=np.int64)
        ids.update(zip(fresh.tolist(), got[new].tolist()))
        count[0] += fresh.shape[0]
        node_src.append(fresh // nc)
        node_c.append(fresh % nc)
        return got[inv.reshape(-1)]

    initial = intern(init_nodes * nc + c0)
    succ_parts: list[np.ndarray] = []
    deg_parts: list[np.ndarray] = []
    done = 0
    while done < count[0]:
        hi = count[0]
        src_all = np.concatenate(node_src)
        c_all = np.concatenate(node_c)
        node_src[:] = [src_all]
        node_c[:] = [c_all]
        src = src_all[done:hi]
        cc = c_all[done:hi]
        deg = ptr[src + 1] - ptr[src]
        e = expand(ptr[src], deg)
        c_cur = np.repeat(cc, deg)
        rows_next = to[e]
        if rows_next.size:
            c1 = steps.lookup(e, c_cur)
            if (c1 < 0).any():
                return None
            succ_parts.append(intern(rows_next * nc + c1))
        deg_parts.append(deg)
        done = hi
    src_all = np.concatenate(node_src)
    c_all = np.concatenate(node_c)
    n = src_all.shape[0]
    new_state = np.empty((n, len(full_vars)), dtype=np.int64)
    for j, v in enumerate(full_vars):
        if v.name in cols:
            new_state[:, j] = state[src_all, cols[v.name]]
        else:
            new_state[:, j] = combos[c_all, dnames.index(v.name)]
    new_ptr = np.zeros(n + 1, dtype=np.int64)
    if deg_parts:
        np.cumsum(np.concatenate(deg_parts), out=new_ptr[1:])
    new_to = np.concatenate(succ_parts) if succ_parts else np.zeros(0, dtype=np.int64)
    rg = None if m.rgrad is None else np.asarray(m.rgrad, dtype=np.int64)[src_all]
    return Mealy(orig.inputs, orig.outputs, new_state,
                 np.asarray(m.mode, dtype=np.int64)[src_all], unique(initial),
                 new_ptr, new_to, rg, dict(m.meta, reduced=list(dnames)))

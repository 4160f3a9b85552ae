"""The clause join: the next valuations a batch of states allows, one variable at a time.

The primed variables are bound one at a time: the table of (source,
partial next assignment) rows is extended by the values some completed
clause table (:mod:`mcsynth.engines.clause_tables`) allows for the new
variable -- an index join, as a relational database would do it -- and
filtered by every other table or clause whose variables are now all bound.
Intermediate tables thus stay close to the size of the final answer.
Clauses that cannot be tabulated are checked as soon as their variables
are bound; partial checks prune rows once a step has multiplied them; a
family of literal clauses only expands the rows it does not fix.

The join plan is a greedy one, as in the join ordering of relational query
optimizers (Selinger et al., SIGMOD 1979): it binds first the variable
with the smallest expected fan-out (a table or a Boolean definition
``k <-> f`` fixes it), and postpones a variable some clause still waiting
for others defines.  Implications with conjunctive consequents are split
(``g -> a & b`` into ``g -> a``, ``g -> b``) so each part becomes a small
table.  When several complete tables constrain the new variable, their
allowed-value bitmasks are intersected per row, so the rows grow only by
the values all of them allow; a Boolean variable defined by ``k <-> f`` is
computed from ``f`` instead of enumerated.  Three-valued partial checks
that have pruned nothing over many rows are retired (they only ever drop
rows early; every clause is checked in full once bound).

Small games are dominated by fixed costs, not by rows: a join whose
clauses read at most ``2^11`` source valuations is run once on all of them
and then answers by lookup, as a materialized view would.  A join step
that would need more than ``GameLimits.max_rows`` rows raises
:class:`JoinTooLarge`, so the caller can split its batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth import limits as mcs_limits
from mcsynth.engines.arrays import expand
from mcsynth.engines.clause_tables import (PARTIAL_ROWS, ClauseTable, Eval3, Fast, LitFamily,
                                           PointList, clause_keys, fast_compile, join_conjuncts,
                                           lazy3, lit_clause, lit_families, point_list, truth_mask)
from mcsynth.engines.game_limits import GameLimits
from mcsynth.errors import SpecError
from mcsynth.logic.ast import Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import Clause

__all__ = ["LIT_FAMILIES", "csr_lookup", "JoinTooLarge", "Join", "join_room"]


# a partial check that kept every one of this many rows is not run again
_IDLE_ROWS = 1 << 20
_SHIFTS = np.arange(63, dtype=np.int64)
# a point-list clause with more allowed points than this is not a join step of its own
_POINT_STEP_MAX = 1 << 10
# a join reading at most this many source valuations answers from a table of all
# of them (at most _CTX_ROWS rows)
_CTX_SPACE = 1 << 11
_CTX_ROWS = 1 << 16
# untabulated disjunctions of literals are checked (and fix keys) as :class:`LitFamily`
# families; False evaluates each clause on its own (tests compare the two)
LIT_FAMILIES = True


def csr_lookup(ctx_keys: Sequence[str], domains: Mapping[str, tuple[int, int]], max_rows: int,
               cols: Mapping[str, np.ndarray], n: int, ptr: np.ndarray, rows: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """A join's rows from its table of all contexts: ``ptr`` is CSR over the mixed-radix
    code of the ``ctx_keys`` values, ``rows`` the bound values."""
    code = np.zeros(n, dtype=np.int64)
    for k in ctx_keys:
        lo, size = domains[k]
        code *= size
        code += cols[k]
        if lo:
            code -= lo
    start = ptr[code]
    counts = ptr[code + 1] - start
    total = int(counts.sum())
    join_room(total, rows.shape[1] * rows.itemsize if rows.ndim > 1 else rows.itemsize, max_rows)
    return np.repeat(np.arange(n, dtype=np.int64), counts), rows[expand(start, counts)]


class JoinTooLarge(mcs_limits.LimitExceeded):
    """A join step would exceed :attr:`GameLimits.max_rows` rows, or the memory budget.

    Callers that can split their batch catch it; anywhere else it ends the
    run as the limit it is (exit code 4), with a message that says so.
    """

    def __init__(self, rows: int) -> None:
        super().__init__(f"the explicit engine would need {rows:,} rows for one step of its "
                         f"enumeration, beyond its row limit or the memory budget (--memory)")
        self.rows = rows


@dataclass
class _Step:
    var: str
    index: "ClauseTable | None"
    tables: list["ClauseTable"]
    full_points: list["PointList"]
    full_fns: list[Fast]
    full_keys: set[str]
    part_points: list["PointList"]
    part_fns: list[tuple[Eval3, frozenset[str], frozenset[str]]]  # (fn, its keys, keys it reads)
    part_keys: set[str]
    cands: list["ClauseTable"] = field(default_factory=list)   # every complete table (index too)
    define: Fast | None = None      # a Boolean key given as ``k <-> f(bound keys)``: computed
    define_keys: frozenset[str] = frozenset()
    # a step binding ``(var, *more)`` at once from the rows of ``pts``: those whose
    # code over the already bound ``pts_keys`` (sorted ``pts_codes``) is the row's
    more: tuple[str, ...] = ()
    pts: np.ndarray | None = None
    pts_codes: np.ndarray | None = None
    pts_keys: tuple[str, ...] = ()
    pts_lo: np.ndarray | None = None
    pts_str: np.ndarray | None = None

    full_lits: list["LitFamily"] = field(default_factory=list)
    # families among full_lits that fix ``var`` on the rows where they fire
    force: list["LitFamily"] = field(default_factory=list)

    _fused: "_Fused | None" = None

    @property
    def vars(self) -> tuple[str, ...]:
        return (self.var,) + self.more

    def fused(self) -> "_Fused | None":
        """The filter tables as one :class:`_Fused` check (built on first use)."""
        if self._fused is None and self.tables:
            self._fused = _Fused(self.tables)
        return self._fused


# a fused table check gathers a rows x (tables x keys) matrix: beyond this many
# cells the tables are checked one by one; up to this many rows the indices are
# computed by matrix products (a handful of numpy calls whatever the key count)
_FUSED_CELLS = 1 << 22
_FUSED_SMALL = 1 << 12


class _Fused:
    """Several complete tables checked at once.

    A step that completes many small tables (the ``c_i -> c_j' | ...`` move
    clauses of a one-hot grid, all complete after one point-list step) would
    compute each table's flat index key by key, a few numpy calls per key.
    Here the rows' codes form one matrix (a zero column pads tables with
    fewer keys); one gather of its columns per (table, key) slot, a product
    with the strides and a sum give every table's index at once, and one
    gather on the concatenated tables every verdict.
    """

    def __init__(self, tables: Sequence[ClauseTable]) -> None:
        keys = sorted({k for g in tables for k in g.keys})
        pos = {k: i for i, k in enumerate(keys)}
        self.keys = keys
        slots = max(max(len(g.keys) for g in tables), 1)
        self.width = slots * len(tables)
        total = sum(g.cells for g in tables)
        # key-major layout (a key's codes are one contiguous row) in int32 while the
        # concatenated tables allow it: half the memory traffic of int64
        self.dtype = np.int32 if total < 1 << 31 else np.int64
        self.cols = np.full((len(tables), slots), len(keys), dtype=np.int64)
        strides = np.zeros((len(tables), slots), dtype=np.int64)
        self.lo = np.zeros((len(keys), 1), dtype=self.dtype)
        offsets = []
        total = 0
        for j, g in enumerate(tables):
            assert g.table is not None
            for i, k in enumerate(g.keys):
                self.cols[j, i] = pos[k]
                strides[j, i] = g.strides[i]
                self.lo[pos[k], 0] = g.lo[i]
            offsets.append(total)
            total += g.cells
        self.strides = strides.astype(self.dtype)[:, :, None]
        self.offsets = np.array(offsets, dtype=self.dtype)[:, None]
        self.flat = np.concatenate([np.asarray(g.table, dtype=bool).reshape(-1) for g in tables])
        self.tables = list(tables)
        self._weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def weights(self, col_of: Mapping[str, int], src_of: Mapping[str, int]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(wb, ws, off)``: every table's flat index of a row is ``bound @ wb +
        source @ ws + off``, ``bound`` the join's row matrix, ``source`` the source
        columns ``src_of`` stacks; the codes' lowest values are folded into ``off``."""
        if self._weights is None:
            wb = np.zeros((len(col_of), len(self.tables)), dtype=np.int64)
            ws = np.zeros((len(src_of), len(self.tables)), dtype=np.int64)
            off = np.zeros(len(self.tables), dtype=np.int64)
            total = 0
            for t, g in enumerate(self.tables):
                off[t] = total
                for i, k in enumerate(g.keys):
                    w, row = (wb, col_of[k]) if k in col_of else (ws, src_of[k])
                    w[row, t] += g.strides[i]
                    off[t] -= g.strides[i] * g.lo[i]
                total += g.cells
            # float products: BLAS-fast, and exact, table indices being below 2^31
            self._weights = (wb.astype(np.float64), ws.astype(np.float64),
                             off[None, :].astype(np.float64))
        return self._weights

    def holds(self, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        m = np.zeros((len(self.keys) + 1, n), dtype=self.dtype)
        for i, k in enumerate(self.keys):
            m[i] = cols[k]
        m[:-1] -= self.lo
        # slot by slot (a table's j-th key): one gather of whole key rows each
        idx = np.repeat(self.offsets, n, axis=1)
        for j in range(self.cols.shape[1]):
            idx += m[self.cols[:, j]] * self.strides[:, j]
        return np.asarray(self.flat[idx].all(axis=0))


def _context_index(cur: Mapping[str, np.ndarray], okeys: Sequence[str], olo: Any,
                   ostr: Any, r: int) -> np.ndarray:
    """Row offsets into a table over ``okeys``: mixed radix of the codes in ``cur``
    (lowest code ``olo``, stride ``ostr`` per key), in int32 like the tables."""
    if not okeys:
        return np.zeros(r, dtype=np.int32)
    # the lowest codes fold into one constant: two array passes per key
    base = 0
    kidx: np.ndarray | None = None
    for i, k in enumerate(okeys):
        base -= int(olo[i]) * int(ostr[i])
        part = cur[k].astype(np.int32)
        if int(ostr[i]) != 1:
            part *= np.int32(ostr[i])
        if kidx is None:
            kidx = part
        else:
            kidx += part
    assert kidx is not None
    if base:
        kidx += np.int32(base)
    return kidx


class Join:
    """Enumerate the assignments of some variables that satisfy a set of clauses.

    ``clauses`` are conjuncts; ``fixed`` are the keys whose values every
    source row already has; :meth:`run` binds ``bind`` (all other keys the
    clauses read must be among them) and returns the satisfying rows.
    """

    def __init__(self, clauses: Sequence[Clause], fixed: Iterable[str], bind: Sequence[str],
                 domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                 limits: GameLimits) -> None:
        self.fixed = set(fixed)
        self.bind = list(bind)
        self.domains = domains
        by_keys: dict[tuple[str, ...], tuple[list[Formula], list[Clause]]] = {}
        for c in clauses:
            for f in join_conjuncts(c.formula):
                ks = clause_keys(f)
                stray = set(ks) - self.fixed - set(self.bind)
                if stray:
                    raise SpecError(
                        f"clause reads {', '.join(sorted(stray))}, which this section may not "
                        f"refer to", c.loc)
                fs, cs = by_keys.setdefault(ks, ([], []))
                fs.append(f)
                cs.append(c)
        self.vmap = vmap
        self.max_rows = limits.max_rows
        self._pt_cache: dict[int, tuple[Formula, Any]] = {}
        self._memo: dict[Formula, Fast] = {}
        self._tried: dict[int, int] = {}     # rows a partial check saw without pruning
        self._idle: set[int] = set()         # partial checks retired by _note_partial
        groups = [ClauseTable(ks, fs, cs, domains, vmap, limits.table_cells)
                  for ks, (fs, cs) in by_keys.items()]
        self.groups = _merge_subsets(groups)
        self.order = self._plan()
        self._col_of = {u: i for i, u in enumerate(u for st in self.order for u in st.vars)}
        self._src_keys = sorted({k for st in self.order for g in st.tables for k in g.keys
                                 if k not in self._col_of})
        self._src_of = {k: i for i, k in enumerate(self._src_keys)}
        # values are codes of the bound keys; int16 keeps the row matrix small
        big = max((max(abs(domains[k][0]), abs(domains[k][0] + domains[k][1]))
                   for k in self.bind), default=0)
        self.dtype = np.int16 if big < 1 << 15 else np.int32 if big < 1 << 31 else np.int64
        # the fixed keys the clauses read: the rows of a source row depend on these only
        self._ctx_keys = sorted({k for g in self.groups for k in g.keys if k in self.fixed})
        ctx_space = 1
        for k in self._ctx_keys:
            ctx_space *= domains[k][1]
        self._ctx_space = ctx_space if ctx_space <= _CTX_SPACE else 0
        self._ctx: tuple[np.ndarray, np.ndarray] | None = None
        self._ctx_calls = 0
        self._ctx_rows = [0, 0]     # source rows and result rows seen so far

    def _plan(self) -> list["_Step"]:
        """Binding order: each step binds one key, expands by an index, filters by the rest.

        Two kinds of step bind several keys at once, so that a join over wide
        Boolean encodings takes a few steps instead of one per bit: keys a
        one-variable table pins to a single value are bound together, with
        no row growth; and the unbound keys of a clause listing its allowed
        points (the ``exactly one of`` of a one-hot encoding) are bound from
        the points that agree with each row's bound keys, when that fans out
        less per key than the best single key would.

        Clauses still waiting for other keys are checked in three-valued
        logic (or, for point lists, by the points projected onto the bound
        keys) when a step has multiplied the rows.
        """
        bound = set(self.fixed)
        pending = [g for g in self.groups if set(g.keys) - bound]
        self.pre = [g for g in self.groups if not set(g.keys) - bound]
        plan: list[_Step] = []
        todo = list(self.bind)
        partial: dict[tuple[int, frozenset[str]], Eval3] = {}
        projected: dict[tuple[int, frozenset[str]], PointList] = {}
        # the scoring walks only the groups reading a key, and asks once per
        # (group, key) whether a formula there defines it
        touching: dict[str, list[ClauseTable]] = {}
        for g in pending:
            for k in g.keys:
                touching.setdefault(k, []).append(g)
        defines: dict[tuple[int, str], bool] = {}
        missing = {id(g): set(g.keys) - bound for g in pending}
        alive = {id(g) for g in pending}
        # keys a one-variable table pins, and clauses listing few allowed points
        pinned: dict[str, tuple[int, int]] = {}
        for g in pending:
            if len(g.keys) == 1 and g.table is not None and int(g.table.sum()) == 1:
                pinned[g.keys[0]] = (id(g), int(g.lo[0]) + int(np.flatnonzero(g.table)[0]))
        listed: list[tuple[Formula, tuple[str, ...], np.ndarray]] = []
        for g in pending:
            if len(missing[id(g)]) >= 2:
                for f in g.formulas:
                    pt = self._point_of(f)
                    if pt is not None and pt[2] and len(pt[0]) >= 2 and \
                            pt[1].shape[0] <= _POINT_STEP_MAX:
                        listed.append((f, pt[0], pt[1]))

        def is_def(g: ClauseTable, v: str) -> bool:
            ck = (id(g), v)
            hit = defines.get(ck)
            if hit is None:
                hit = defines[ck] = any(_definition(f, v) is not None for f in g.formulas)
            return hit

        def score(v: str) -> tuple[int, float, int, int, int]:
            # smallest expected fan-out first (a variable some complete table or
            # definition fixes costs no rows), then the most clauses completed;
            # a variable defined by a clause still waiting for others is bound
            # after them, when the definition computes it
            size = self.domains[v][1]
            fan = float(size)
            done = touch = 0
            defined_later = False
            for g in touching.get(v, ()):
                if id(g) not in alive:
                    continue
                miss = missing[id(g)]
                touch += 1
                d = is_def(g, v)
                if len(miss) == 1:
                    done += 1
                    if g.table is not None:
                        fan = min(fan, g.selectivity(v))
                    elif d:
                        fan = 1.0
                elif d:
                    defined_later = True
            return (int(defined_later and fan > 1.0), fan, -done, -touch, size)

        while todo:
            consts = [u for u in todo if u in pinned]
            pts_step: tuple[Formula, tuple[str, ...], np.ndarray, list[str]] | None = None
            if consts:
                step_vars = consts
            else:
                v = min(todo, key=score)
                step_vars = [v]
                best = score(v)[1]
                for f, ks, pts in listed:
                    new = [k for k in ks if k not in bound]
                    if len(new) < 2:
                        continue
                    old = [i for i, k in enumerate(ks) if k in bound]
                    groups = PointList(tuple(ks[i] for i in old), pts[:, old], self.domains,
                                       True).codes.shape[0] if old else 1
                    per_key = (pts.shape[0] / max(groups, 1)) ** (1.0 / len(new))
                    if per_key < best:
                        best, pts_step = per_key, (f, ks, pts, new)
                if pts_step is not None:
                    step_vars = pts_step[3]
            newv = set(step_vars)
            for u in step_vars:
                todo.remove(u)
                bound.add(u)
                for g in touching.get(u, ()):
                    missing[id(g)].discard(u)
            complete = [g for g in pending if not missing[id(g)]]
            pending = [g for g in pending if missing[id(g)]]
            for g in complete:
                alive.discard(id(g))
            v = step_vars[0]
            index: ClauseTable | None = None
            tables = [g for g in complete if g.table is not None]
            if not consts and pts_step is None:
                # a step binding from its own points checks every complete table
                index = min(tables, key=lambda g: g.selectivity(v)) if tables else None
            skip = {pinned[u][0] for u in consts} if consts else set()
            rest = [g for g in complete if g is not index and id(g) not in skip]
            full_tab = [g for g in rest if g.table is not None]
            full_pts: dict[tuple[tuple[str, ...], bool], list[np.ndarray]] = {}
            full_fns: list[Fast] = []
            full_keys: set[str] = set()
            define: Fast | None = None
            define_keys: frozenset[str] = frozenset()
            defining: Formula | None = pts_step[0] if pts_step is not None else None
            if not consts and pts_step is None and index is None and \
                    self.domains[v] == (0, 2) and \
                    self.vmap[v.rstrip("'")].domain.is_bool:
                # ``done' <-> done | reached'``: evaluate the right side instead of
                # doubling the rows and filtering half of them away
                for g in rest:
                    for f in g.formulas:
                        rhs = _definition(f, v)
                        if rhs is not None:
                            define = fast_compile(rhs, self.vmap, self.domains, self._memo)
                            define_keys, defining = frozenset(clause_keys(rhs)), f
                            break
                    if define is not None:
                        break
            found_lits: list[tuple[tuple[tuple[str, bool], ...], tuple[int, ...]]] = []
            for g in rest:
                if g.table is None:
                    full_keys |= set(g.keys)
                    for f in g.formulas:
                        if f is defining:
                            continue
                        pt = self._point_of(f)
                        lc = lit_clause(f, self.vmap, self.domains) \
                            if pt is None and LIT_FAMILIES else None
                        if lc is not None:
                            found_lits.append(lc)
                        elif pt is None:
                            full_fns.append(fast_compile(f, self.vmap, self.domains, self._memo))
                        elif pt[2]:
                            full_pts.setdefault((pt[0], True), []).append(pt[1])
                        else:
                            full_pts.setdefault((pt[0], False), []).append(pt[1])
            points: list[PointList] = []
            for (ks, allowed), arrs in full_pts.items():
                if allowed:
                    points.extend(PointList(ks, a, self.domains, True) for a in arrs)
                else:
                    points.append(PointList(ks, np.concatenate(arrs), self.domains, False))
            open_groups = [g for g in pending if set(g.keys) & bound]
            p_pts: list[PointList] = []
            p_fns: list[tuple[Eval3, frozenset[str], frozenset[str]]] = []
            p_keys: set[str] = set()
            for g in open_groups:
                seen = frozenset(set(g.keys) & bound)
                p_keys |= seen
                for f in g.formulas:
                    pt = self._point_of(f)
                    # a clause's partial evaluator depends only on which of its keys are
                    # bound: steps binding other keys reuse it (hundreds of clauses wait
                    # through dozens of steps in holistic specs)
                    ck = (id(f), seen)
                    if pt is None:
                        if any(_definition(f, k) is not None for k in set(g.keys) - bound):
                            # ``k <-> g`` with ``k`` unbound holds for one value of ``k``
                            # whatever the rest: a partial check can never prune it
                            continue
                        p3 = partial.get(ck)
                        if p3 is None:
                            p3 = partial[ck] = lazy3(f, set(seen), self.vmap, self.domains,
                                                     self._memo)
                        p_fns.append((p3, frozenset(g.keys), seen))
                    elif pt[2]:
                        pp = projected.get(ck)
                        if pp is None:
                            full_p = PointList(pt[0], pt[1], self.domains, True)
                            pp = projected[ck] = full_p.project(bound, pt[1], self.domains)
                        p_pts.append(pp)
            step = _Step(v, index, full_tab, points, full_fns, full_keys,
                         p_pts, p_fns, p_keys, tables, define, define_keys)
            step.full_lits = lit_families(found_lits, self.domains)
            if not consts and pts_step is None and define is None:
                step.force = [fam for fam in step.full_lits if fam.forces(v)]
            if consts:
                step.more = tuple(step_vars[1:])
                step.pts = np.array([[pinned[u][1] for u in step_vars]], dtype=np.int64)
            elif pts_step is not None:
                _, ks, pts, new = pts_step
                prev = [k for k in ks if k in bound and k not in newv]
                step.more = tuple(new[1:])
                cols = [ks.index(k) for k in new]
                if prev:
                    bp = PointList(tuple(prev), pts[:, [ks.index(k) for k in prev]], self.domains,
                                   True)
                    codes = bp._encode(pts[:, [ks.index(k) for k in prev]])
                    order = np.argsort(codes, kind="stable")
                    step.pts = pts[order][:, cols]
                    step.pts_codes = codes[order]
                    step.pts_keys = tuple(prev)
                    step.pts_lo, step.pts_str = bp.lo, bp.strides
                else:
                    step.pts = pts[:, cols]
            if step.pts is not None and step.pts_codes is None:
                step.pts_codes = np.zeros(step.pts.shape[0], dtype=np.int64)
            plan.append(step)
        return plan

    @staticmethod
    def _forced(st: "_Step", view: Callable[[Iterable[str]], dict[str, np.ndarray]], r: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(skip, rows, values)``: the rows where ``st.force`` fixes ``st.var``
        (``skip``, also those it gives two values, which have none), and the
        rows given one value with that value."""
        v = st.var
        cur = view(k for fam in st.force for k in fam.keys if k != v)
        parts = [fam.forced(cur, r, v) for fam in st.force]
        if len(parts) == 1 and st.force[0].lut is not None:
            rows, vals = parts[0]   # one clause per row at most: nothing to reconcile
            skip = np.zeros(r, dtype=bool)
            skip[rows] = True
            return skip, rows, vals
        rows = np.concatenate([p[0] for p in parts])
        vals = np.concatenate([p[1] for p in parts])
        low = np.full(r, np.iinfo(np.int64).max, dtype=np.int64)
        high = np.full(r, np.iinfo(np.int64).min, dtype=np.int64)
        np.minimum.at(low, rows, vals)
        np.maximum.at(high, rows, vals)
        skip = low <= high
        one = np.flatnonzero(skip & (low == high))
        return skip, one, low[one]

    def _note_partial(self, p3: Eval3, rows: int, hold: np.ndarray) -> None:
        """Retire a partial check that has pruned nothing over many rows.

        Partial checks only drop rows early; every clause is checked in full
        once its variables are bound, so skipping one never changes the
        result, only how many rows the later steps carry.
        """
        seen = self._tried.get(id(p3), 0) + rows
        if not hold.all():
            seen = -(1 << 62)   # it prunes: keep it for good
        self._tried[id(p3)] = seen
        if seen >= _IDLE_ROWS:
            self._idle.add(id(p3))

    def _point_of(self, f: Formula) -> tuple[tuple[str, ...], np.ndarray, bool] | None:
        hit = self._pt_cache.get(id(f))
        if hit is None:
            hit = self._pt_cache[id(f)] = (f, point_list(f, self.vmap, self.domains))
        return hit[1]

    def run(self, cols: Mapping[str, np.ndarray], n: int
            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Rows ``(src, assignment)``: ``src`` indexes the ``n`` source rows of ``cols``."""
        src, mat = self.run_matrix(cols, n)
        return src, {u: mat[:, i].astype(np.int64) for u, i in self._col_of.items()}

    def columns(self, keys: Sequence[str]) -> list[int]:
        """The columns of :meth:`run_matrix`'s matrix that hold ``keys``."""
        return [self._col_of[k] for k in keys]

    def run_matrix(self, cols: Mapping[str, np.ndarray], n: int
                   ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`run` with the bound values as one matrix (see :meth:`columns`).

        A join whose clauses read few source valuations (at most
        :data:`_CTX_SPACE`) is run once on all of them, from its second use
        on, and then answers by lookup: a BFS over a small game otherwise
        runs every join step once per layer on a handful of rows.
        """
        if self._ctx_space:
            if self._ctx is None:
                self._ctx_calls += 1
                seen, rows = self._ctx_rows
                # the table is expected to hold space x (rows per source seen so far)
                if (self._ctx_calls >= 2 or n * 8 >= self._ctx_space) and \
                        self._ctx_space * rows <= _CTX_ROWS * max(seen, 1):
                    self._ctx = self._contexts()
                    if self._ctx is None:
                        self._ctx_space = 0
            if self._ctx is not None:
                return self._lookup(cols, n, *self._ctx)
            src, mat = self._run(cols, n)
            self._ctx_rows[0] += n
            self._ctx_rows[1] += int(src.shape[0])
            return src, mat
        return self._run(cols, n)

    def _contexts(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(ptr, rows)``: the join's rows for every valuation of the keys it reads
        (mixed radix order, CSR), or None when they would be too many."""
        keys = self._ctx_keys
        sizes = [self.domains[k][1] for k in keys]
        cols: dict[str, np.ndarray] = {}
        if keys:
            grid = np.indices(sizes, dtype=np.int64).reshape(len(keys), -1)
            cols = {k: grid[i] + self.domains[k][0] for i, k in enumerate(keys)}
        try:
            src, mat = self._run(cols, self._ctx_space)
        except JoinTooLarge:
            return None
        if src.shape[0] > _CTX_ROWS:
            return None
        ptr = np.zeros(self._ctx_space + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=self._ctx_space), out=ptr[1:])
        return ptr, mat

    def _lookup(self, cols: Mapping[str, np.ndarray], n: int, ptr: np.ndarray,
                rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return csr_lookup(self._ctx_keys, self.domains, self.max_rows, cols, n, ptr, rows)

    def _room(self, total: int) -> None:
        join_room(total, len(self._col_of) * np.dtype(self.dtype).itemsize, self.max_rows)

    def _run(self, cols: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
        """The join proper: bind the keys step by step on the ``n`` source rows.

        The bound values live in one matrix (a column per step, the
        narrowest integer type that holds the domains), so that expanding
        or filtering the rows is a single gather however many keys are bound.
        """
        src = np.arange(n, dtype=np.int64)
        if self.pre:
            ok = np.ones(n, dtype=bool)
            for g in self.pre:
                ok &= g.holds(cols, n)
            src = src[ok]
        col_of = self._col_of
        mat = np.zeros((src.shape[0], len(col_of)), dtype=self.dtype)
        done: set[str] = set()

        # int64 columns of the current rows, shared by the checks of one step
        wide: dict[str, np.ndarray] = {}

        def view(keys: Iterable[str]) -> dict[str, np.ndarray]:
            out: dict[str, np.ndarray] = {}
            for k in keys:
                if k not in out:
                    col = wide.get(k)
                    if col is None:
                        col = wide[k] = (mat[:, col_of[k]].astype(np.int64) if k in done
                                         else cols[k][src])
                    out[k] = col
            return out

        narrow: dict[str, np.ndarray] = {}

        def raw(keys: Iterable[str]) -> dict[str, np.ndarray]:
            # narrow columns, for table lookups only (formulas get int64 from view);
            # a source column is gathered once per step however many tables read it
            out: dict[str, np.ndarray] = {}
            for k in keys:
                if k not in out:
                    if k in done:
                        out[k] = mat[:, col_of[k]]
                    else:
                        col = narrow.get(k)
                        if col is None:
                            col = narrow[k] = cols[k][src]
                        out[k] = col
            return out

        grown = 1.0
        since: set[str] = set()
        source: np.ndarray | None = None    # the source columns tables read, stacked
        for st in self.order:
            v, index = st.var, st.index
            lo, size = self.domains[v]
            r = src.shape[0]
            wide.clear()
            narrow.clear()
            filters = st.tables
            many: np.ndarray | None = None
            # rows where a clause family fixes ``v`` get that one value, the others
            # expand as usual (``skip``: fixed or contradictory rows)
            skip: np.ndarray | None = None
            fixed_rows = fixed_vals = np.zeros(0, dtype=np.int64)
            if st.force:
                skip, fixed_rows, fixed_vals = self._forced(st, view, r)
            if st.pts is not None:
                # several keys at once, from the listed points agreeing with each row
                assert st.pts_codes is not None
                if st.pts_keys:
                    assert st.pts_lo is not None and st.pts_str is not None
                    rc = np.zeros(r, dtype=np.int64)
                    for i, (k, col) in enumerate(view(st.pts_keys).items()):
                        rc += (col - st.pts_lo[i]) * st.pts_str[i]
                    first_pt = np.searchsorted(st.pts_codes, rc, "left")
                    counts = np.searchsorted(st.pts_codes, rc, "right") - first_pt
                else:
                    first_pt = np.zeros(r, dtype=np.int64)
                    counts = np.full(r, st.pts.shape[0], dtype=np.int64)
                total = int(counts.sum())
                self._room(total)
                rep = np.repeat(np.arange(r, dtype=np.int64), counts)
                many = st.pts[expand(first_pt, counts)]
                newv = many[:, 0]
            elif index is not None and size <= 63 and len(st.cands) > 1:
                # every complete table at once: AND their allowed-value bitmasks per
                # row, so rows grow only by the values all of them allow
                allowed = np.full(r, (1 << size) - 1, dtype=np.int64)
                for cand in st.cands:
                    masks, ostr, olo = cand.mask_for(v)
                    okeys = [k for k in cand.keys if k != v]
                    cur = raw(okeys)
                    kidx = _context_index(cur, okeys, olo, ostr, r)
                    allowed &= masks[kidx]
                if skip is not None:
                    allowed[skip] = 0
                if r * size <= 1 << 22:
                    bits = ((allowed[:, None] >> _SHIFTS[:size]) & 1).astype(bool)
                else:
                    # column by column: the one-shot shift would hold r x size int64s
                    bits = np.empty((r, size), dtype=bool)
                    for j in range(size):
                        bits[:, j] = (allowed >> j) & 1
                rep, jj = np.nonzero(bits)
                total = int(rep.shape[0])
                self._room(total)
                newv = jj.astype(np.int64) + lo
                filters = []
            elif index is not None:
                # the table with the fewest candidates on these very rows is the
                # index (a table's average fan-out over all its contexts misleads
                # when the rows sit in a few of them); the others filter
                best: tuple[int, ClauseTable, np.ndarray, np.ndarray, np.ndarray] | None = None
                for cand in st.cands if len(st.cands) > 1 else [index]:
                    ptr, vals, ostr, olo = cand.index_for(v)
                    okeys = [k for k in cand.keys if k != v]
                    cur = raw(okeys)
                    kidx = _context_index(cur, okeys, olo, ostr, r)
                    start = ptr[kidx]
                    counts = ptr[kidx + 1] - start
                    if skip is not None:
                        counts[skip] = 0
                    tot = int(counts.sum())
                    if best is None or tot < best[0]:
                        best = (tot, cand, start, counts, vals)
                assert best is not None
                total, chosen, start, counts, vals = best
                if chosen is not index:
                    filters = [g for g in st.cands if g is not chosen]
                self._room(total)
                rep = np.repeat(np.arange(r, dtype=np.int64), counts)
                first = np.cumsum(counts) - counts
                offs = np.arange(total, dtype=np.int64) - np.repeat(first, counts)
                newv = vals[np.repeat(start, counts) + offs]
            elif st.define is not None:
                total = r
                rep = np.arange(r, dtype=np.int64)
                newv = truth_mask(st.define(view(st.define_keys), {}), r).astype(np.int64)
            elif skip is not None:
                counts = np.where(skip, 0, size)
                total = int(counts.sum())
                self._room(total)
                rep = np.repeat(np.arange(r, dtype=np.int64), counts)
                newv = expand(np.full(r, lo, dtype=np.int64), counts)
            else:
                total = r * size
                self._room(total)
                rep = np.repeat(np.arange(r, dtype=np.int64), size)
                newv = np.broadcast_to(np.arange(lo, lo + size, dtype=np.int64),
                                       (r, size)).reshape(-1)
            if fixed_rows.size:
                # the fixed rows skipped the index: the tables it guaranteed check them
                # here, then they join the expanded rows in source order
                extra = [g for g in st.cands if not any(g is h for h in filters)]
                if extra:
                    cur = dict(raw(k for g in extra for k in g.keys if k != v))
                    cur = {k: a[fixed_rows] for k, a in cur.items()}
                    cur[v] = fixed_vals
                    ok = np.ones(fixed_rows.shape[0], dtype=bool)
                    for g in extra:
                        ok &= g.holds(cur, fixed_rows.shape[0])
                    fixed_rows, fixed_vals = fixed_rows[ok], fixed_vals[ok]
                order = np.argsort(np.concatenate([rep, fixed_rows]), kind="stable")
                rep = np.concatenate([rep, fixed_rows])[order]
                newv = np.concatenate([newv, fixed_vals])[order]
                total = int(rep.shape[0])
                self._room(total)
            if total != r or not np.array_equal(rep, np.arange(r)):
                src = src[rep]
                mat = mat[rep]
            mat[:, col_of[v]] = newv
            done.add(v)
            if many is not None:
                for j, u in enumerate(st.more, start=1):
                    mat[:, col_of[u]] = many[:, j]
                    done.add(u)
                    since.add(u)
            wide.clear()
            narrow.clear()
            grown *= total / max(r, 1)
            keep = np.ones(total, dtype=bool)
            if filters:
                fused = st.fused() if filters is st.tables and len(filters) >= 3 else None
                if fused is not None and total <= _FUSED_SMALL:
                    # few rows: two small matrix products give every table's index
                    if source is None:
                        source = np.empty((n, len(self._src_keys)), dtype=np.float64)
                        for i, k in enumerate(self._src_keys):
                            source[:, i] = cols[k]
                    wb, ws, off = fused.weights(col_of, self._src_of)
                    idx = mat.astype(np.float64) @ wb
                    idx += source[src] @ ws
                    idx += off
                    keep &= fused.flat[idx.astype(np.intp)].all(axis=1)
                elif fused is not None and total * fused.width <= _FUSED_CELLS:
                    keep &= fused.holds(raw(fused.keys), total)
                else:
                    cur = raw(k for g in filters for k in g.keys)
                    for g in filters:
                        keep &= g.holds(cur, total)
            if st.full_fns or st.full_points or st.full_lits:
                cur = view(st.full_keys)
                cache: dict[int, Any] = {}
                for fn in st.full_fns:
                    keep &= truth_mask(fn(cur, cache), total)
                for pt in st.full_points:
                    keep &= pt.holds(cur, total)
                for fam in st.full_lits:
                    keep &= fam.holds(cur, total)
            # point lists prune partial rows cheaply; three-valued checks cost more,
            # so they run once the rows have multiplied, and are many
            if st.part_points:
                cur = view(k for pt in st.part_points for k in pt.keys)
                for pt in st.part_points:
                    keep &= pt.holds(cur, total)
            since.add(v)
            if grown > 4.0 and st.part_fns and total >= PARTIAL_ROWS:
                # only clauses reading a key bound since the last check can have changed
                todo = [(p3, rd) for p3, ks, rd in st.part_fns
                        if ks & since and id(p3) not in self._idle]
                if todo:
                    cur = view(k for _, rd in todo for k in rd)
                    for p3, _ in todo:
                        hold = truth_mask(p3(cur)[0], total)
                        keep &= hold
                        self._note_partial(p3, total, hold)
                grown = 1.0
                since = set()
            if not keep.all():
                src = src[keep]
                mat = mat[keep]
                grown *= src.shape[0] / max(total, 1)
        return src, mat


def join_room(total: int, width: int, max_rows: int) -> None:
    """Refuse a join step of ``total`` rows of ``width`` columns before allocating it.

    Past ``max_rows``, or beyond the memory budget (:func:`mcsynth.limits.fits`),
    the caller splits its batch (:class:`JoinTooLarge`); the deadline is
    checked here too, so a batch stops between its join steps.
    """
    # the row matrix (``width`` bytes a row), the int64 columns gathered from it
    # and the repeat index: a step that would not fit in the memory budget splits
    # its batch too, and ends the run when the batch is one state
    if total > max_rows or not mcs_limits.fits(total * (width + 24)):
        raise JoinTooLarge(total)
    mcs_limits.check("game construction")


def _definition(f: Formula, k: str) -> Formula | None:
    """``g`` when ``f`` is ``k <-> g`` (either side) and ``g`` does not read ``k``."""
    if not (isinstance(f, Op) and f.op == "<->" and len(f.args) == 2):
        return None
    for a, b in (f.args, f.args[::-1]):
        if isinstance(a, Name) and key(a.name, a.primed) == k and k not in clause_keys(b):
            return b
    return None


def _merge_subsets(groups: list[ClauseTable]) -> list[ClauseTable]:
    """Fold a tabulated group into a tabulated group over a superset of its keys."""
    groups = sorted(groups, key=lambda g: -len(g.keys))
    out: list[ClauseTable] = []
    for g in groups:
        host = None
        # a one-variable table (``init pos = 0``) stays on its own: as a join index it
        # binds that variable first, folded into a wider table it would wait for the rest
        if g.table is not None and len(g.keys) > 1:
            for h in out:
                if h.table is not None and set(g.keys) <= set(h.keys) and g.keys != h.keys:
                    host = h
                    break
        if host is None:
            out.append(g)
            continue
        # broadcast g's table onto host's grid
        doms = {k: (int(host.lo[i]), int(host.size[i])) for i, k in enumerate(host.keys)}
        cols = host._grid(host.keys, doms)
        assert host.table is not None
        host.table = host.table & g.holds(cols, host.cells)
        host.formulas = host.formulas + g.formulas
        host.clauses = host.clauses + g.clauses
        host._fns = None
        host._index.clear()
        host._masks.clear()
        host._sel.clear()
    return out

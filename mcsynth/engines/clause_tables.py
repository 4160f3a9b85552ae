"""How one safety clause is evaluated on batches of rows, for the join.

Successor sets are never enumerated as the full product of next
valuations (:mod:`mcsynth.engines.join`).  The safety sections are split
into their top-level conjuncts (:func:`split_conjuncts`), each conjunct
becomes (where its variables span a small enough grid) a truth table over
exactly the variables it reads (:class:`ClauseTable`), and clauses on the
same variables share one table.  Clauses of the form
``guard -> consequence`` (the usual ``pos = n & cmd = c -> pos' = m``
families) are tabulated by evaluating the consequence only where the guard
holds.  Clauses that list points (the ``exactly one of`` disjunctions of
one-hot encodings, or ``!(x = 1 & y' = 2 & ...)`` exclusions) are checked
by binary search on encoded tuples (:class:`PointList`), allowed-point
lists already on partial rows (projected onto the bound variables); other
clauses still waiting for variables prune partial rows by Kleene
three-valued evaluation (:func:`compile3`).  Disjunctions of literals over
keys too wide to tabulate (the ``target = t & pos != t -> target' = t``
families of a 400-cell robot) are checked as families
(:class:`LitFamily`): the clauses of one shape sorted by the code of an
anchor literal, so a row meets only the clauses of its own anchor value; a
family whose clauses each end in ``v' = c`` fixes ``v'`` on the rows where
the rest of a clause fails.  :func:`fast_compile` evaluates what is left,
sharing subformulas between clauses.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.engines.arrays import expand, unique
from mcsynth.engines.dense import literal
from mcsynth.logic.ast import Formula, Name, Op, operands
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause

__all__ = ["split_conjuncts", "join_conjuncts", "clause_keys", "truth_mask", "ClauseTable",
           "Eval3", "compile3", "lazy3", "PointList", "point_list", "lit_clause", "LitFamily",
           "lit_families", "Fast", "fast_compile", "PARTIAL_ROWS"]


def split_conjuncts(f: Formula) -> list[Formula]:
    """The top-level conjuncts of ``f`` (nested ``&`` flattened)."""
    return operands(f, "&")


# implications reading more variables than this are split over their consequent
_SPLIT_KEYS = 6


def join_conjuncts(f: Formula) -> list[Formula]:
    """Conjuncts for a join: also ``g -> (a & b)`` as ``(g -> a) & (g -> b)``.

    Each part reads fewer variables (``pos' = 5 -> (sl' <-> free_4') & ...`` becomes
    one small table per sensor), so a join binds and checks them one at a time.
    """
    out: list[Formula] = []
    for c in split_conjuncts(f):
        # a clause over few variables is one small table already: splitting it
        # would only add tables to build and check
        if isinstance(c, Op) and c.op == "->" and len(clause_keys(c)) > _SPLIT_KEYS:
            parts = split_conjuncts(c.args[1])
            if len(parts) > 1:
                out.extend(p for b in parts for p in join_conjuncts(Op("->", (c.args[0], b))))
                continue
        out.append(c)
    return out


@functools.lru_cache(maxsize=1 << 16)
def clause_keys(f: Formula) -> tuple[str, ...]:
    """The sorted keys (``x`` / ``x'``) that ``f`` reads (cached: the planner asks often)."""
    out: set[str] = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, Name):
            out.add(g.name + "'" if g.primed else g.name)
        elif isinstance(g, Op):
            stack.extend(g.args)
    return tuple(sorted(out))


def truth_mask(val: Any, n: int) -> np.ndarray:
    arr = np.asarray(val, dtype=bool)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    return arr


class ClauseTable:
    """Clauses reading the same variables; a truth table over them when small enough."""

    def __init__(self, keys: tuple[str, ...], formulas: list[Formula], clauses: list[Clause],
                 domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                 limit: int) -> None:
        self.keys = keys
        self.formulas = formulas
        self.clauses = clauses
        self.lo = np.array([domains[k][0] for k in keys], dtype=np.int64)
        self.size = np.array([domains[k][1] for k in keys], dtype=np.int64)
        cells = 1
        for s in self.size:
            cells *= int(s)
        self.cells = cells
        self.vmap = vmap
        self.table: np.ndarray | None = None
        self._fns: list[Callable[[Mapping[str, np.ndarray]], Any]] | None = None
        # a table pays off as a join index over few variables; over many (wide
        # Boolean encodings) building it costs more than evaluating the clauses
        if cells <= limit and (len(keys) <= 6 or cells <= 1 << 12):
            self.table = self._tabulate(domains)
        self.strides = np.ones(len(keys), dtype=np.int64)
        for i in range(len(keys) - 2, -1, -1):
            self.strides[i] = self.strides[i + 1] * self.size[i + 1]
        self._index: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._masks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._sel: dict[str, float] = {}

    # -- tabulation
    def _grid(self, keys: Sequence[str], domains: Mapping[str, tuple[int, int]]
              ) -> dict[str, np.ndarray]:
        if not keys:
            return {}
        ck = tuple((k, domains[k]) for k in keys)
        hit = _GRIDS.get(ck)
        if hit is None:
            sizes = [domains[k][1] for k in keys]
            grids = np.indices(sizes, dtype=np.int64).reshape(len(keys), -1)
            hit = {k: grids[i] + domains[k][0] for i, k in enumerate(keys)}
            if len(_GRIDS) > 256:
                _GRIDS.clear()
            _GRIDS[ck] = hit
        return hit

    def _tabulate(self, domains: Mapping[str, tuple[int, int]]) -> np.ndarray:
        keys = self.keys
        shape = tuple(int(x) for x in self.size)
        table = np.ones(shape, dtype=bool)
        for f in self.formulas:
            guard, rest = _guarded(f)
            pin = _pin(guard, self.vmap) if guard is not None else None
            if pin is not None and rest is not None and set(pin) < set(keys):
                # ``point -> rest``: only the slice where the guard holds is constrained
                idx = tuple(pin[k] - domains[k][0] if k in pin else slice(None) for k in keys)
                sub = table[idx]
                others = [k for k in keys if k not in pin]
                rpin = _pin(rest, self.vmap)
                if rpin is not None and set(rpin) <= set(others):
                    # ``point -> point'``: one cell of the slice stays allowed
                    mask = np.zeros(sub.shape, dtype=bool)
                    mask[tuple(rpin[k] - domains[k][0] if k in rpin else slice(None)
                               for k in others)] = True
                    sub &= mask
                    continue
                rp = point_list(rest, self.vmap, domains)
                if rp is not None and rp[2] and set(rp[0]) <= set(others):
                    rkeys, pts, _ = rp
                    mask = np.zeros(sub.shape, dtype=bool)
                    ix = tuple(pts[:, rkeys.index(k)] - domains[k][0] if k in rkeys
                               else slice(None) for k in others)
                    mask[ix] = True
                    sub &= mask
                else:
                    a = dict(self._grid(others, domains))
                    cnt = int(np.prod(sub.shape)) if sub.shape else 1
                    for k, c in pin.items():
                        a[k] = np.full(cnt, c, dtype=np.int64)
                    sub &= truth_mask(compile_formula(rest, self.vmap)(a), cnt).reshape(sub.shape)
                continue
            if guard is not None and rest is not None:
                gkeys = clause_keys(guard)
                if set(gkeys) < set(keys):
                    g = self._grid(gkeys, domains)
                    m = int(np.prod([domains[k][1] for k in gkeys]))
                    hot = np.nonzero(truth_mask(compile_formula(guard, self.vmap)(g), m))[0]
                    if hot.size == 0:
                        continue
                    others = [k for k in keys if k not in gkeys]
                    osub = self._grid(others, domains)
                    r = int(np.prod([domains[k][1] for k in others])) if others else 1
                    a = {k: np.repeat(v[hot], r) for k, v in g.items()}
                    for k, v in osub.items():
                        a[k] = np.tile(v, hot.size)
                    val = truth_mask(compile_formula(rest, self.vmap)(a), hot.size * r)
                    flat = np.zeros(hot.size * r, dtype=np.int64)
                    for k in keys:
                        flat = flat * domains[k][1] + (a[k] - domains[k][0])
                    table.reshape(-1)[flat[~val]] = False
                    continue
            full = self._grid(keys, domains)
            table &= truth_mask(compile_formula(f, self.vmap)(full), self.cells).reshape(shape)
        return table.reshape(-1)

    @property
    def fns(self) -> list[Callable[[Mapping[str, np.ndarray]], Any]]:
        if self._fns is None or len(self._fns) != len(self.formulas):
            self._fns = [compile_formula(f, self.vmap) for f in self.formulas]
        return self._fns

    # -- use
    def flat_index(self, cols: Mapping[str, np.ndarray]) -> np.ndarray:
        # tables have at most 2^22 cells: int32 arithmetic halves the memory traffic
        idx: np.ndarray | None = None
        for i, k in enumerate(self.keys):
            part = cols[k].astype(np.int32)
            part -= np.int32(self.lo[i])
            part *= np.int32(self.strides[i])
            if idx is None:
                idx = part
            else:
                idx += part
        assert idx is not None
        return idx

    def holds(self, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        if self.table is not None:
            if not self.keys:
                return np.full(n, bool(self.table[0]))
            return self.table[self.flat_index(cols)]
        out = np.ones(n, dtype=bool)
        for fn in self.fns:
            out &= truth_mask(fn(cols), n)
        return out

    def mask_for(self, var: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bitmask over the other keys' flat index: bit ``j`` allows ``var = lo + j``.

        Returns ``(masks, other_strides, other_lo)``; for domains of at most 63 values.
        """
        hit = self._masks.get(var)
        if hit is not None:
            return hit
        assert self.table is not None
        pos = self.keys.index(var)
        shape = [int(s) for s in self.size]
        t = np.moveaxis(self.table.reshape(shape), pos, -1).reshape(-1, shape[pos])
        weights = np.left_shift(np.int64(1), np.arange(shape[pos], dtype=np.int64))
        masks = (t.astype(np.int64) * weights).sum(axis=1).astype(np.int64)
        _, _, ostr, olo = self.index_for(var)
        got = (masks, ostr, olo)
        self._masks[var] = got
        return got

    def index_for(self, var: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """CSR over the other keys' flat index: the values of ``var`` the table allows.

        Returns ``(ptr, vals, other_strides, other_lo)`` where the other keys
        keep their order in :attr:`keys`.
        """
        hit = self._index.get(var)
        if hit is not None:
            return hit
        assert self.table is not None
        pos = self.keys.index(var)
        shape = [int(s) for s in self.size]
        t = self.table.reshape(shape)
        t = np.moveaxis(t, pos, -1).reshape(-1, shape[pos])
        counts = t.sum(axis=1)
        ptr = np.zeros(t.shape[0] + 1, dtype=np.int64)
        np.cumsum(counts, out=ptr[1:])
        _, cols = np.nonzero(t)
        vals = cols.astype(np.int64) + self.lo[pos]
        osize = [s for i, s in enumerate(shape) if i != pos]
        ostr = np.ones(len(osize), dtype=np.int64)
        for i in range(len(osize) - 2, -1, -1):
            ostr[i] = ostr[i + 1] * osize[i + 1]
        olo = np.array([self.lo[i] for i in range(len(shape)) if i != pos], dtype=np.int64)
        hit = (ptr, vals, ostr, olo)
        self._index[var] = hit
        return hit

    def selectivity(self, var: str) -> float:
        """Average number of values of ``var`` the table allows per context of the others."""
        assert self.table is not None
        hit = self._sel.get(var)
        if hit is None:
            pos = self.keys.index(var)
            hit = float(self.table.sum()) / max(self.cells // int(self.size[pos]), 1)
            # a table that fixes ``var`` in most contexts (a move table with a few
            # unconstrained ones) fixes it: the mean would be dominated by the few
            shape = [int(x) for x in self.size]
            per = np.moveaxis(self.table.reshape(shape), pos, -1).reshape(
                -1, shape[pos]).sum(axis=1)
            live = per[per > 0]
            # the median of these counts (integers >= 1) is at most 1 exactly when
            # more than half of them are 1 (np.median costs more than the table)
            if live.size and int(np.count_nonzero(live == 1)) >= live.size // 2 + 1:
                hit = min(hit, 1.0)
            self._sel[var] = hit
        return hit


_GRIDS: dict[tuple[tuple[str, tuple[int, int]], ...], dict[str, np.ndarray]] = {}


def _pin(f: Formula | None, vmap: Mapping[str, Variable]) -> dict[str, int] | None:
    """``{key: code}`` when ``f`` is a conjunction of literals each fixing its variable."""
    if f is None:
        return None
    parts = list(f.args) if isinstance(f, Op) and f.op == "&" else [f]
    out: dict[str, int] = {}
    for p in parts:
        lit = literal(p, vmap)
        if lit is None:
            return None
        k, c, pos = lit
        if vmap[k.rstrip("'")].domain.is_bool:
            val = c if pos else 1 - c
        elif pos:
            val = c
        else:
            return None
        if out.get(k, val) != val:
            return None
        out[k] = val
    return out


def _guarded(f: Formula) -> tuple[Formula | None, Formula | None]:
    """``(g, r)`` with ``f == !g | r`` syntactically, for ``g -> r`` and disjunctions."""
    if isinstance(f, Op) and f.op == "->":
        return f.args[0], f.args[1]
    return None, None


Eval3 = Callable[[Mapping[str, np.ndarray]], tuple[Any, Any]]


def compile3(f: Formula, bound: set[str], vmap: Mapping[str, Variable],
             domains: Mapping[str, tuple[int, int]] | None = None,
             memo: "dict[Formula, Fast] | None" = None) -> Eval3:
    """Kleene evaluation under a partial assignment: ``(may be true, may be false)``.

    Keys outside ``bound`` are unknown; a Boolean connective combines the
    two possibilities of its arguments, any other operator reading an
    unknown key is unknown.  Used to drop partial rows of a join as soon
    as a clause can no longer hold, whatever the unbound variables become.
    """
    ks = set(clause_keys(f))
    if ks <= bound:
        if domains is not None and memo is not None:
            fc = fast_compile(f, vmap, domains, memo)

            def known_fast(a: Mapping[str, np.ndarray]) -> tuple[Any, Any]:
                v = np.asarray(fc(a, {}), dtype=bool)
                return v, ~v
            return known_fast
        fn = compile_formula(f, vmap)

        def known(a: Mapping[str, np.ndarray]) -> tuple[Any, Any]:
            v = np.asarray(fn(a), dtype=bool)
            return v, ~v
        return known
    if isinstance(f, Op) and f.op in ("!", "&", "|", "->", "<->", "^", "ite"):
        subs = [compile3(x, bound, vmap, domains, memo) for x in f.args]
        op = f.op

        def comb(a: Mapping[str, np.ndarray]) -> tuple[Any, Any]:
            vals = [s(a) for s in subs]
            if op == "!":
                return vals[0][1], vals[0][0]
            if op == "&":
                t, fl = vals[0]
                for vt, vf in vals[1:]:
                    t, fl = t & vt, fl | vf
                return t, fl
            if op == "|":
                t, fl = vals[0]
                for vt, vf in vals[1:]:
                    t, fl = t | vt, fl & vf
                return t, fl
            if op == "->":
                (at, af), (bt, bf) = vals
                return af | bt, at & bf
            if op == "ite":
                (ct, cf), (at, af), (bt, bf) = vals
                return (ct & at) | (cf & bt), (ct & af) | (cf & bf)
            (at, af), (bt, bf) = vals
            same_t, same_f = (at & bt) | (af & bf), (at & bf) | (af & bt)
            return (same_t, same_f) if op == "<->" else (same_f, same_t)
        return comb
    return lambda a: (True, True)


def lazy3(f: Formula, bound: set[str], vmap: Mapping[str, Variable],
          domains: Mapping[str, tuple[int, int]], memo: "dict[Formula, Fast]") -> Eval3:
    """:func:`compile3` compiled on first use: most partial checks of a small join
    never run (they wait for :data:`PARTIAL_ROWS` rows)."""
    box: list[Eval3] = []

    def run(a: Mapping[str, np.ndarray]) -> tuple[Any, Any]:
        if not box:
            box.append(compile3(f, bound, vmap, domains, memo))
        return box[0](a)
    return run


def _dnf(f: Formula, vmap: Mapping[str, Variable]) -> list[list[tuple[str, int, bool]]] | None:
    """``f`` as a disjunction of conjunctions of literals, if it syntactically is one."""
    if isinstance(f, Op) and f.op == "!" and isinstance(f.args[0], Op) and f.args[0].op == "&":
        lits = [literal(Op("!", (a,)), vmap) for a in f.args[0].args]
        return None if any(x is None for x in lits) else [[x] for x in lits if x is not None]
    if isinstance(f, Op) and f.op == "->":
        return _dnf(Op("|", (Op("!", (f.args[0],)), f.args[1])), vmap)
    disj = list(f.args) if isinstance(f, Op) and f.op == "|" else [f]
    terms: list[list[tuple[str, int, bool]]] = []
    for d in disj:
        if isinstance(d, Op) and d.op == "|":
            sub = _dnf(d, vmap)
            if sub is None:
                return None
            terms.extend(sub)
            continue
        if isinstance(d, Op) and d.op == "!" and isinstance(d.args[0], Op) and \
                d.args[0].op == "&":
            sub = _dnf(d, vmap)
            if sub is None:
                return None
            terms.extend(sub)
            continue
        parts = list(d.args) if isinstance(d, Op) and d.op == "&" else [d]
        lits = [literal(x, vmap) for x in parts]
        if any(x is None for x in lits):
            return None
        terms.append([x for x in lits if x is not None])
    return terms


class PointList:
    """Clauses that list points: allowed tuples (``exactly one of ...`` encodings) or a
    forbidden tuple (``!(x = 1 & y' = 2 & ...)``), checked by binary search on codes.

    With ``bound`` a subset of the keys (partial rows), allowed points are
    projected onto the bound keys: a row survives when some allowed point
    agrees with it there.  Forbidden points are only checked on complete rows.
    """

    def __init__(self, keys: tuple[str, ...], points: np.ndarray,
                 domains: Mapping[str, tuple[int, int]], allowed: bool) -> None:
        self.keys = keys
        self.allowed = allowed
        self.lo = np.array([domains[k][0] for k in keys], dtype=np.int64)
        size = np.array([domains[k][1] for k in keys], dtype=np.int64)
        self.strides = np.ones(len(keys), dtype=np.int64)
        for i in range(len(keys) - 2, -1, -1):
            self.strides[i] = self.strides[i + 1] * size[i + 1]
        self.codes = unique(self._encode(points))

    def _encode(self, vals: np.ndarray) -> np.ndarray:
        return np.asarray(((vals - self.lo) * self.strides).sum(axis=1), dtype=np.int64)

    def project(self, bound: set[str], points: np.ndarray,
                domains: Mapping[str, tuple[int, int]]) -> "PointList":
        idx = [i for i, k in enumerate(self.keys) if k in bound]
        return PointList(tuple(self.keys[i] for i in idx), points[:, idx], domains, True)

    def member(self, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        code = np.zeros(n, dtype=np.int64)
        for i, k in enumerate(self.keys):
            code += (cols[k] - self.lo[i]) * self.strides[i]
        if self.codes.size == 0:
            return np.zeros(n, dtype=bool)
        pos = np.minimum(np.searchsorted(self.codes, code), self.codes.shape[0] - 1)
        return np.asarray(self.codes[pos] == code)

    def holds(self, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        hit = self.member(cols, n)
        return hit if self.allowed else ~hit


def point_list(f: Formula, vmap: Mapping[str, Variable], domains: Mapping[str, tuple[int, int]]
               ) -> tuple[tuple[str, ...], np.ndarray, bool] | None:
    """``(keys, points, allowed)`` when ``f`` is a point list (see :class:`PointList`)."""
    if isinstance(f, Op) and f.op == "->":
        # ``k = c & ... -> a & b | ...`` over a non-Boolean k: its ``k != c`` term
        # lists no point, and a conjunction beside it rules out a forbidden point
        guard = _pin(f.args[0], vmap)
        rest = f.args[1]
        if guard is not None and any(not vmap[k.rstrip("'")].domain.is_bool for k in guard) and \
                any(isinstance(d, Op) and d.op == "&"
                    for d in (rest.args if isinstance(rest, Op) and rest.op == "|" else (rest,))):
            return None
    terms = _dnf(f, vmap)
    if not terms:
        return None
    space = 1
    keys = sorted({k for t in terms for (k, _, _) in t})
    for k in keys:
        space *= domains[k][1]
    if space >= 1 << 62:
        return None
    if all(len(t) == 1 for t in terms) and len({t[0][0] for t in terms}) == len(terms):
        point = {}
        for ((k, c, pos),) in terms:
            if domains[k] == (0, 2) and vmap[k.rstrip("'")].domain.is_bool:
                point[k] = 0 if pos else 1
            elif not pos:
                point[k] = c
            else:
                point = {}
                break
        if point and len(point) == len(keys):
            return tuple(keys), np.array([[point[k] for k in keys]], dtype=np.int64), False
    rows = []
    for t in terms:
        pin: dict[str, int] = {}
        ok = True
        for (k, c, pos) in t:
            boolean = vmap[k.rstrip("'")].domain.is_bool
            if boolean:
                val = c if pos else 1 - c
            elif pos:
                val = c
            else:
                return None
            if pin.get(k, val) != val:
                ok = False  # a contradictory term never holds
            pin[k] = val
        if not ok:
            continue
        if len(pin) != len(keys):
            return None
        rows.append([pin[k] for k in keys])
    if len(rows) < 1:
        return None
    return tuple(keys), np.array(rows, dtype=np.int64), True


def lit_clause(f: Formula, vmap: Mapping[str, Variable],
               domains: Mapping[str, tuple[int, int]]
               ) -> tuple[tuple[tuple[str, bool], ...], tuple[int, ...]] | None:
    """``f`` as a disjunction of literals, each ``(key, is_eq)`` with its code.

    A literal is false exactly when ``key == code`` (``is_eq``: ``k != c``,
    ``b``, ``!b``) or exactly when ``key != code`` (``k = c`` over a
    non-Boolean key).  Literals that always hold make the clause trivially
    true (None is returned: it is left to the general evaluator, which is
    exact), literals that never hold are dropped.  None also when ``f`` is
    no such disjunction or has no ``is_eq`` literal to index it by.
    """
    terms = _dnf(f, vmap)
    if not terms or any(len(t) != 1 for t in terms):
        return None
    lits: list[tuple[str, bool, int]] = []
    for ((k, c, pos),) in terms:
        lo, size = domains[k]
        if vmap[k.rstrip("'")].domain.is_bool:
            if c not in (0, 1):
                return None
            lits.append((k, True, c if not pos else 1 - c))
        elif not pos:
            if not lo <= c < lo + size:
                return None
            lits.append((k, True, c))
        elif lo <= c < lo + size:
            lits.append((k, False, c))
    if not lits or not any(eq for _, eq, _ in lits):
        return None
    lits.sort()
    return tuple((k, eq) for k, eq, _ in lits), tuple(c for _, _, c in lits)


class LitFamily:
    """Clauses that are disjunctions of literals with one shape, checked all at once.

    Families such as the 50 ``target = t & pos != t -> target' = t`` of a
    400-cell robot read three 400-valued keys: too many cells for a truth
    table, and evaluated one by one they cost a dozen array passes each on
    every row of the join.  A clause is violated only where its literals are
    all false, in particular where its anchor key (a ``k != c`` literal)
    equals the clause's code; the clauses are sorted by that code, so each
    row meets only the clauses of its own anchor value, and their other
    literals are compared with per-clause codes gathered for those rows:
    a few array passes for the whole family (the indexed nested-loop join
    of relational engines, with the clause list as the inner relation).
    """

    def __init__(self, shape: tuple[tuple[str, bool], ...], codes: np.ndarray,
                 domains: Mapping[str, tuple[int, int]]) -> None:
        self.keys = tuple(k for k, _ in shape)
        self.eq = tuple(e for _, e in shape)
        best: tuple[int, int, int] | None = None
        for j, (k, e) in enumerate(shape):
            if e:
                lo, size = domains[k]
                per = int(np.bincount(codes[:, j] - lo, minlength=size).max())
                cand = (per, -size, j)
                if best is None or cand < best:
                    best = cand
        assert best is not None
        self.per, _, self.anchor = best
        j = self.anchor
        self.lo, size = domains[self.keys[j]]
        order = np.argsort(codes[:, j], kind="stable")
        self.codes = codes[order]
        counts = np.bincount(self.codes[:, j] - self.lo, minlength=size)
        self.ptr = np.zeros(size + 1, dtype=np.int64)
        np.cumsum(counts, out=self.ptr[1:])
        # one clause per anchor value at most: a direct lookup, no row expansion
        self.lut = np.where(counts > 0, self.ptr[:-1], -1) if self.per <= 1 else None
        self.others = [(k, e, np.ascontiguousarray(self.codes[:, i]))
                       for i, (k, e) in enumerate(shape) if i != j]

    def _fired(self, cols: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, clauses)``: each row with each clause whose anchor literal it fails."""
        a = cols[self.keys[self.anchor]] - self.lo
        if self.lut is not None:
            cid = self.lut[a]
            rows = np.flatnonzero(cid >= 0)
            cl = cid[rows]
        else:
            start = self.ptr[a]
            cnt = self.ptr[a + 1] - start
            rows = np.repeat(np.arange(n, dtype=np.int64), cnt)
            cl = expand(start, cnt)
        return rows, cl

    def holds(self, cols: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        rows, cl = self._fired(cols, n)
        out = np.ones(n, dtype=bool)
        if rows.size == 0:
            return out
        viol: np.ndarray | None = None
        for k, e, c in self.others:
            col = cols[k][rows]
            false = (col == c[cl]) if e else (col != c[cl])
            viol = false if viol is None else viol & false
        out[rows if viol is None else rows[viol]] = False
        return out

    def forces(self, var: str) -> bool:
        """Whether every clause reads ``var`` once, as ``var = c``: a clause whose
        other literals all fail on a row then fixes ``var`` there."""
        return self.keys.count(var) == 1 and not self.eq[self.keys.index(var)]

    def forced(self, cols: Mapping[str, np.ndarray], n: int, var: str
               ) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, values)``: each row must give ``var`` each value listed for it."""
        rows, cl = self._fired(cols, n)
        fire: np.ndarray | None = None
        target = np.zeros(0, dtype=np.int64)
        for k, e, c in self.others:
            if k == var:
                target = c
                continue
            col = cols[k][rows]
            false = (col == c[cl]) if e else (col != c[cl])
            fire = false if fire is None else fire & false
        if fire is not None:
            rows, cl = rows[fire], cl[fire]
        return rows, target[cl]


def lit_families(found: Sequence[tuple[tuple[tuple[str, bool], ...], tuple[int, ...]]],
                 domains: Mapping[str, tuple[int, int]]) -> list[LitFamily]:
    by_shape: dict[tuple[tuple[str, bool], ...], list[tuple[int, ...]]] = {}
    for shape, codes in found:
        by_shape.setdefault(shape, []).append(codes)
    return [LitFamily(shape, np.array(rows, dtype=np.int64).reshape(len(rows), len(shape)), domains)
            for shape, rows in by_shape.items()]


Fast = Callable[[Mapping[str, np.ndarray], dict[int, Any]], Any]


def fast_compile(f: Formula, vmap: Mapping[str, Variable],
                 domains: Mapping[str, tuple[int, int]], memo: dict[Formula, Fast]) -> Fast:
    """A row evaluator for ``f`` that shares work between clauses.

    Sub-formulas that list points (``pos = 0 & tgt = 0 | pos = 1 & tgt = 1 | ...``)
    become one binary search on encoded tuples; equal sub-formulas are compiled
    once (``memo``) and evaluated once per call (the ``cache`` argument).
    """
    hit = memo.get(f)
    if hit is not None:
        return hit
    fn: Fast
    pt = None
    if isinstance(f, Op) and f.op in ("|", "&", "!") and sum(1 for _ in _walk_names(f)) >= 4:
        pt = point_list(f, vmap, domains)
    if pt is not None:
        pts = PointList(pt[0], pt[1], domains, pt[2])

        def fn(a: Mapping[str, np.ndarray], cache: dict[int, Any], pts: PointList = pts) -> Any:
            n = a[pts.keys[0]].shape[0]
            return pts.holds(a, n)
    elif isinstance(f, Op) and f.op in ("!", "&", "|", "->"):
        subs = [fast_compile(x, vmap, domains, memo) for x in f.args]
        op = f.op

        def fn(a: Mapping[str, np.ndarray], cache: dict[int, Any],
               subs: list[Fast] = subs, op: str = op) -> Any:
            vals = [np.asarray(s(a, cache), dtype=bool) for s in subs]
            if op == "!":
                return ~vals[0]
            if op == "->":
                return ~vals[0] | vals[1]
            out = vals[0]
            for v in vals[1:]:
                out = (out & v) if op == "&" else (out | v)
            return out
    else:
        plain = compile_formula(f, vmap)

        def fn(a: Mapping[str, np.ndarray], cache: dict[int, Any],
               plain: Callable[[Mapping[str, np.ndarray]], Any] = plain) -> Any:
            return plain(a)
    memo[f] = fn

    def cached(a: Mapping[str, np.ndarray], cache: dict[int, Any], fn: Fast = fn) -> Any:
        k = id(fn)
        if k not in cache:
            cache[k] = fn(a, cache)
        return cache[k]
    memo[f] = cached
    return cached


def _walk_names(f: Formula) -> Iterable[Name]:
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, Name):
            yield g
        elif isinstance(g, Op):
            stack.extend(g.args)
# three-valued checks wait until a step carries this many rows: on fewer, checking each
# waiting clause costs more than carrying the rows to the step that completes it
PARTIAL_ROWS = 1 << 11

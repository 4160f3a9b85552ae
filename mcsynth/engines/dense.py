"""Dense truth tables of small safety sections, by broadcast evaluation.

A safety section of a small spec (a grid world in bounded-integer
coordinates: 20 to a few thousand valuations of the keys it reads) is
cheaper to evaluate whole than to plan a join for: each clause is
evaluated once over a grid of all values of the keys, numpy broadcasting
giving every variable its own axis (a clause reading two of six keys
makes a two-dimensional array), and the clauses are AND-ed into one
table.  The result is the relation itself, as a database would
materialize a small view (cf. the join planner in
:mod:`mcsynth.engines.game`, which this replaces for such sections).

One-hot encodings (a Boolean per grid cell) have too many valuations for
that, but their ``exactly one of`` clauses list the few valuations a step
may take (:func:`listed_points`); :func:`listed_table` evaluates a section on
one axis per group of keys, each listing valuations of its group (the
states, the listed ``x'``, the listed ``y'``).

Leaves that recur across clauses (``Y_r' = 0`` in every move clause of a
grid world) are evaluated once per table.
Nodes other than the Boolean connectives and ``variable = constant``
comparisons are evaluated by :func:`mcsynth.logic.evaluate.compile_formula`
on the same broadcast arrays, so the semantics are exactly those of the
general evaluator.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from mcsynth.logic.ast import Const, Formula, Name, Op, operands, walk
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key

__all__ = ["dense_table", "listed_table", "listed_points", "unit_values", "literal", "TooLarge"]


class TooLarge(Exception):
    """A table (or an intermediate array) would exceed its cell limit, or a
    formula reads a key outside the grid: the caller takes its general path."""


class _Broadcast:
    """Evaluates formulas on a grid with one axis per group of keys.

    An axis lists values of its keys (a row per value): every key its own axis
    over its whole domain (:func:`dense_table`), or several keys sharing an
    axis of listed valuations (:func:`listed_table`).  Shares equal leaves
    (``k = c``, Boolean ``k``) and records the keys the formulas read
    (:attr:`read`).
    """

    def __init__(self, axes: Sequence[tuple[Sequence[str], np.ndarray]],
                 vmap: Mapping[str, Variable], limit: int) -> None:
        self.vmap = vmap
        self.limit = limit
        self.ndim = len(axes)
        self.where: dict[str, tuple[int, np.ndarray]] = {}
        for i, (keys, vals) in enumerate(axes):
            for j, k in enumerate(keys):
                self.where[k] = (i, vals[:, j])
        self.env: dict[str, np.ndarray] = {}     # columns made on first use
        self.memo: dict[Any, Any] = {}
        self.read: set[str] = set()
        # keys whose axis the final table keeps only if read, and the cells it has
        # so far: a table growing past the limit is given up at the first key that
        # takes it there, before any array over it is made
        self.grow: Mapping[str, int] = {}
        self.cells = 0

    def _col(self, k: str) -> np.ndarray:
        col = self.env.get(k)
        if col is None:
            hit = self.where.get(k)
            if hit is None:
                raise TooLarge(k)
            shape = [1] * self.ndim
            shape[hit[0]] = hit[1].shape[0]
            if k in self.grow:
                self.cells *= self.grow[k]
                if self.cells > self.limit:
                    raise TooLarge(k)
            col = self.env[k] = hit[1].reshape(shape)
            self.read.add(k)
        return col

    def _general(self, f: Formula) -> Any:
        for g in walk(f):
            if isinstance(g, Name):
                self._col(g.name + "'" if g.primed else g.name)
        return compile_formula(f, self.vmap)(self.env)

    def value(self, f: Formula) -> Any:
        """The truth (or integer value) of ``f`` over the grid, broadcastable to it."""
        if type(f) is Op or isinstance(f, Op):
            op, args = f.op, f.args
            out: Any
            if op == "&" or op == "|":
                fold = np.logical_and if op == "&" else np.logical_or
                out = self.value(args[0])
                for a in args[1:]:
                    out = fold(out, self.value(a))
            elif op == "!":
                out = np.logical_not(self.value(args[0]))
            elif op == "->":
                out = np.logical_or(np.logical_not(self.value(args[0])), self.value(args[1]))
            elif op in ("=", "!=") and len(args) == 2:
                out = self._compare(f)
            else:
                out = self._general(f)
            if getattr(out, "size", 1) > self.limit:
                raise TooLarge(f)
            return out
        if isinstance(f, Name):
            k = f.name + "'" if f.primed else f.name
            v = self.vmap.get(f.name)
            if v is not None and v.domain.is_bool:
                hit = self.memo.get(k)
                if hit is None:
                    hit = self.memo[k] = self._col(k) != 0
                return hit
            return self._col(k)
        return self._general(f)

    def _compare(self, f: Op) -> Any:
        a, b = f.args
        if type(b) is Name and type(a) is Const:
            a, b = b, a
        if type(a) is Name and type(b) is Const:
            # a leaf seen before: one lookup by its raw text
            raw = (a.name, a.primed, b.value, f.op)
            hit = self.memo.get(raw)
            if hit is not None:
                return hit
        if isinstance(a, Name) and isinstance(b, Const) and a.name in self.vmap:
            dom = self.vmap[a.name].domain
            c = b.value
            code: int | None
            if isinstance(c, str):
                code = dom.values.index(c) if dom.is_enum and c in dom.values else None
            else:
                code = int(c)
            if code is not None:
                k = a.name + "'" if a.primed else a.name
                ck = (k, code, f.op)
                hit = self.memo.get(ck)
                if hit is None:
                    col = self._col(k)
                    hit = self.memo[ck] = col == code if f.op == "=" else col != code
                self.memo[(a.name, a.primed, b.value, f.op)] = hit
                return hit
        return self._general(f)


def _conjunction(ev: _Broadcast, formulas: Sequence[Formula]
                 ) -> tuple[bool, list[np.ndarray]]:
    """``(satisfiable, parts)``: the formulas AND-ed, those of one shape together."""
    acc: dict[tuple[int, ...], np.ndarray] = {}
    for f in formulas:
        r = np.asarray(ev.value(f), dtype=bool)
        if r.ndim == 0:
            if not bool(r):
                return False, []
            continue
        hit = acc.get(r.shape)
        if hit is None:
            acc[r.shape] = r.copy()   # r may be shared (memo): never AND into it
        else:
            np.logical_and(hit, r, out=hit)
    return True, list(acc.values())


def dense_table(formulas: Sequence[Formula], fixed: Sequence[str], bind: Sequence[str],
                domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                limit: int) -> tuple[tuple[str, ...], np.ndarray]:
    """``(context, table)``: the conjunction of ``formulas`` on every valuation of
    ``context + bind``, flattened in mixed-radix order (first key most
    significant; values ``lo .. lo + size - 1``), ``context`` being the keys of
    ``fixed`` the formulas read, in that order.

    Raises :class:`TooLarge` when the table or an intermediate array would
    exceed ``limit`` cells, or a formula reads a key of neither list.
    """
    keys = list(fixed) + list(bind)
    axes = []
    for k in keys:
        lo, size = domains[k]
        axes.append(([k], np.arange(lo, lo + size, dtype=np.int64)[:, None]))
    ev = _Broadcast(axes, vmap, limit)
    ev.grow = {k: domains[k][1] for k in fixed}
    ev.cells = 1
    for k in bind:
        ev.cells *= domains[k][1]
    ok, parts = _conjunction(ev, formulas)
    ctx = tuple(k for k in fixed if k in ev.read)
    kept = [i for i, k in enumerate(keys) if k in ev.read or i >= len(fixed)]
    shape = tuple(domains[keys[i]][1] for i in kept)
    cells = 1
    for n in shape:
        cells *= n
    if cells > limit:
        raise TooLarge(cells)
    table = np.full(shape, ok, dtype=bool)
    for part in parts:
        np.logical_and(table, part.reshape([part.shape[i] for i in kept]), out=table)
    return ctx, table.reshape(-1)


def listed_table(formulas: Sequence[Formula], axes: Sequence[tuple[Sequence[str], np.ndarray]],
                 vmap: Mapping[str, Variable], limit: int) -> np.ndarray:
    """The conjunction of ``formulas`` on every combination of one listed valuation
    per axis (``(keys, values)`` with a row of values per valuation), flattened
    with the first axis most significant.

    Raises :class:`TooLarge` as :func:`dense_table` does.
    """
    shape = tuple(int(vals.shape[0]) for _, vals in axes)
    cells = 1
    for n in shape:
        cells *= n
    if cells > limit:
        raise TooLarge(cells)
    ev = _Broadcast(axes, vmap, limit)
    ok, parts = _conjunction(ev, formulas)
    table = np.full(shape, ok, dtype=bool)
    for part in parts:
        np.logical_and(table, part, out=table)
    return table.reshape(-1)


def literal(f: Formula, vmap: Mapping[str, Variable]) -> tuple[str, int, bool] | None:
    """``(key, code, positive)`` when ``f`` is ``k = c``, ``k != c``, ``b`` or ``!b``."""
    neg = False
    while isinstance(f, Op) and f.op == "!":
        neg, f = not neg, f.args[0]
    if isinstance(f, Name):
        v = vmap.get(f.name)
        if v is not None and v.domain.is_bool:
            return key(f.name, f.primed), 1, not neg
        return None
    if isinstance(f, Op) and f.op in ("=", "!=") and len(f.args) == 2:
        a, b = f.args
        if isinstance(b, Name) and isinstance(a, Const):
            a, b = b, a
        if isinstance(a, Name) and isinstance(b, Const) and a.name in vmap:
            dom = vmap[a.name].domain
            val = b.value
            if isinstance(val, str):
                if not dom.is_enum or val not in dom.values:
                    return None
                code = dom.values.index(val)
            else:
                code = int(val)
            pos = (f.op == "=") != neg
            return key(a.name, a.primed), code, pos
    return None


def _allowed(f: Formula, vmap: Mapping[str, Variable]) -> tuple[str, int] | None:
    """``(key, code)`` when ``f`` allows exactly one value of one key (``b``, ``!b``, ``k = c``)."""
    lit = literal(f, vmap)
    if lit is None:
        return None
    k, code, positive = lit
    if positive:
        return k, code
    # a negated literal leaves one value only for a Boolean
    v = vmap.get(k[:-1] if k.endswith("'") else k)
    return (k, 1 - code) if v is not None and v.domain.is_bool else None


def unit_values(formulas: Sequence[Formula], vmap: Mapping[str, Variable]) -> dict[str, int]:
    """``{key: code}`` for the formulas that are a single literal (``!Y_0_1'``: an
    obstacle cell of a one-hot grid); a key given two values is left out."""
    out: dict[str, int] = {}
    clash: set[str] = set()
    for f in formulas:
        lit = _allowed(f, vmap)
        if lit is not None:
            if out.setdefault(lit[0], lit[1]) != lit[1]:
                clash.add(lit[0])
    for k in clash:
        del out[k]
    return out


def listed_points(f: Formula | None, keys: Sequence[str],
                  domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                  units: Mapping[str, int], cap: int) -> np.ndarray | None:
    """The valuations of ``keys`` (sorted mixed-radix codes, first key most
    significant) a section with the clause ``f`` and the single-literal clauses
    ``units`` (:func:`unit_values`) can allow, when ``f`` lists them: a
    disjunction of conjunctions of literals (``b``, ``!b``, ``k = c``) over
    ``keys``; a key a term leaves out takes its unit value, keys no term
    mentions take theirs or range over their domain.  ``f`` None: every
    valuation the units allow.  None when ``f`` is no such list or there would
    be more than ``cap`` valuations.

    The ``exactly one of`` clauses of one-hot encodings are such lists (grid
    worlds leave obstacle cells out of them and forbid those by units); every
    valuation that satisfies the section is among the listed ones, so a
    relation restricted to them is the whole relation.
    """
    place: dict[str, tuple[int, int, int]] = {}   # key -> (weight, lo, size)
    w = 1
    for k in reversed(keys):
        lo, size = domains[k]
        place[k] = (w, lo, size)
        w *= size
    terms: list[dict[str, int]] = []
    mentioned: set[str] = set()
    for term in (operands(f, "|") if f is not None else []):
        got: dict[str, int] = {}
        clash = False
        for lit in operands(term, "&"):
            hit = _allowed(lit, vmap)
            if hit is None or hit[0] not in place:
                return None
            k, val = hit
            lo, size = place[k][1], place[k][2]
            if not lo <= val < lo + size or got.setdefault(k, val) != val:
                clash = True    # the term never holds
        mentioned.update(got)
        if not clash:
            terms.append(got)
    if f is None:
        terms = [{}]
    base: list[int] = []
    for got in terms:
        code = 0
        for k in mentioned:
            fill = got.get(k, units.get(k))
            if fill is None:
                return None     # the term leaves k free: no short list
            code += (fill - place[k][1]) * place[k][0]
        base.append(code)
    free_offsets = np.zeros(1, dtype=np.int64)
    for k in keys:
        if k in mentioned:
            continue
        wk, lo, size = place[k]
        if k in units:
            if not lo <= units[k] < lo + size:
                return np.zeros(0, dtype=np.int64)
            free_offsets = free_offsets + (units[k] - lo) * wk
        else:
            if free_offsets.shape[0] * size * max(len(base), 1) > cap:
                return None
            free_offsets = (free_offsets[:, None]
                            + np.arange(size, dtype=np.int64)[None, :] * wk).reshape(-1)
    if len(base) * free_offsets.shape[0] > cap:
        return None
    codes = np.sort((np.array(base, dtype=np.int64)[:, None]
                     + free_offsets[None, :]).reshape(-1))
    # sorted and deduplicated by hand: np.unique would import numpy.ma (a cost a
    # fresh process pays once, and the flow keeps out)
    return codes[np.r_[True, codes[1:] != codes[:-1]]] if codes.size > 1 else codes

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

Sub-formulas that recur across clauses (``Y_r' = 0``, ``Y_r' = 0 & Y_c' = 3``,
in every move clause of a grid world) are evaluated once per table.
Nodes other than the Boolean connectives and ``variable = constant``
comparisons are evaluated by :func:`mcsynth.logic.evaluate.compile_formula`
on the same broadcast arrays, so the semantics are exactly those of the
general evaluator.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from mcsynth.logic.ast import Const, Formula, Name, Op, walk
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula

__all__ = ["dense_table", "grid_cells", "TooLarge"]


def grid_cells(keys: Sequence[str], domains: Mapping[str, tuple[int, int]]) -> int:
    """The number of cells of the grid over ``keys``."""
    cells = 1
    for k in keys:
        cells *= domains[k][1]
    return cells


class TooLarge(Exception):
    """A table (or an intermediate array) would exceed its cell limit, or a
    formula reads a key outside the grid: the caller takes its general path."""


class _Broadcast:
    """Evaluates formulas on one axis per key, sharing equal sub-formulas.

    Records the keys the formulas read (:attr:`read`), so that a table over
    only those can be cut out of the grid afterwards.
    """

    def __init__(self, keys: Sequence[str], domains: Mapping[str, tuple[int, int]],
                 vmap: Mapping[str, Variable], limit: int) -> None:
        self.vmap = vmap
        self.keys = tuple(keys)
        self.limit = limit
        n = len(self.keys)
        self.env: dict[str, np.ndarray] = {}
        for i, k in enumerate(self.keys):
            lo, size = domains[k]
            shape = [1] * n
            shape[i] = size
            self.env[k] = np.arange(lo, lo + size, dtype=np.int64).reshape(shape)
        self.memo: dict[Any, Any] = {}
        self.read: set[str] = set()

    def _col(self, k: str) -> np.ndarray:
        col = self.env.get(k)
        if col is None:
            raise TooLarge(k)
        self.read.add(k)
        return col

    def _general(self, f: Formula) -> Any:
        for g in walk(f):
            if isinstance(g, Name):
                self._col(g.name + "'" if g.primed else g.name)
        return compile_formula(f, self.vmap)(self.env)

    def value(self, f: Formula) -> Any:
        """The truth (or integer value) of ``f`` over the grid, broadcastable to it."""
        if isinstance(f, Op):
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
        if isinstance(b, Name) and isinstance(a, Const):
            a, b = b, a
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
                return hit
        return self._general(f)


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
    ev = _Broadcast(keys, domains, vmap, limit)
    # clauses reading the same keys are AND-ed at their own (small) shape first
    acc: dict[tuple[int, ...], np.ndarray] = {}
    false = False
    for f in formulas:
        r = np.asarray(ev.value(f), dtype=bool)
        if r.ndim == 0:
            false = false or not bool(r)
            continue
        hit = acc.get(r.shape)
        if hit is None:
            acc[r.shape] = r.copy()   # r may be shared (memo): never AND into it
        else:
            np.logical_and(hit, r, out=hit)
    ctx = tuple(k for k in fixed if k in ev.read)
    kept = [i for i, k in enumerate(keys) if k in ev.read or i >= len(fixed)]
    shape = tuple(domains[keys[i]][1] for i in kept)
    cells = 1
    for s in shape:
        cells *= s
    if cells > limit:
        raise TooLarge(cells)
    table = np.full(shape, not false, dtype=bool)
    if not false:
        for part in acc.values():
            np.logical_and(table, part.reshape([part.shape[i] for i in kept]), out=table)
    return ctx, table.reshape(-1)

"""Formulas compiled for the model check, with small sub-formulas tabulated.

The checker evaluates every clause on arrays of rows (nodes, edges, or
distinct contexts of a clause join).  This module owns how a formula becomes
such an evaluator and what one check keeps between evaluations:

* :class:`VarMap` -- the spec's variables by name, with the caches of one
  :func:`~mcsynth.strategy.verify.verify` call (compiled formulas, codes,
  pieces, bucket tables, joins);
* :func:`tabulated` -- an evaluator whose small Boolean sub-formulas are
  truth-table look-ups by one mixed-radix code per row (see below);
* :class:`Columns` -- an edge assignment whose columns are gathered from the
  node columns only when some clause reads them.

Everything goes through :func:`~mcsynth.logic.evaluate.compile_formula`, so
the values are that evaluator's; the rest is speed.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np

from mcsynth.engines.join import Join
from mcsynth.logic.ast import Formula, Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.clause_pieces import Piece

__all__ = ["VarMap", "Columns", "vars_by_name", "truth", "clause_masks", "all_masks",
           "state_assignment", "compile_cached", "tabulated", "mixed_code"]


def vars_by_name(spec: GR1Spec) -> "VarMap":
    """The spec's variables by name, in a fresh :class:`VarMap` (empty caches)."""
    return VarMap({v.name: v for v in spec.variables})


def truth(fn: Callable[[Mapping[str, Any]], Any], a: Mapping[str, Any], n: int) -> np.ndarray:
    """``fn(a)`` as a Boolean array of ``n`` rows (a constant is broadcast)."""
    out = np.asarray(fn(a)).astype(bool, copy=False)
    if out.shape != (n,):
        out = np.broadcast_to(out, (n,)).copy()
    return out


def clause_masks(clauses: Sequence[Clause], vmap: dict[str, Variable],
                 a: Mapping[str, Any], n: int) -> list[np.ndarray]:
    """One truth array of ``n`` rows per clause."""
    return [truth(compile_cached(c.formula, vmap), a, n) for c in clauses]


def all_masks(masks: list[np.ndarray], n: int) -> np.ndarray:
    """The rows where every mask holds (all rows for no mask)."""
    out = np.ones(n, dtype=bool)
    for m in masks:
        out &= m
    return out


def state_assignment(variables: Sequence[Variable], state: np.ndarray,
                     rows: np.ndarray | None = None,
                     primed: bool = False) -> dict[str, np.ndarray]:
    """The assignment of rows ``rows`` of ``state`` (None: all), current or primed keys."""
    # one contiguous array per column: numpy passes over strided columns are slower
    if rows is None:
        return {key(v.name, primed): np.ascontiguousarray(state[:, i])
                for i, v in enumerate(variables)}
    return {key(v.name, primed): state[rows, i] for i, v in enumerate(variables)}


class Columns(dict[str, np.ndarray]):
    """An assignment whose columns are gathered on first use.

    ``source[k] = (column, rows)``: ``a[k]`` is ``column[rows]``.  Edge
    assignments have two keys per variable and most clauses read a few, so
    only the columns some clause reads are ever gathered.
    """

    def __init__(self, source: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
        super().__init__()
        self.source = source
        self.codes: dict[tuple[Any, ...], np.ndarray] = {}

    def __missing__(self, k: str) -> np.ndarray:
        col, rows = self.source[k]
        out = col[rows]
        self[k] = out
        return out

    def take(self, k: str, rows: np.ndarray) -> np.ndarray:
        """``self[k][rows]``, without gathering the whole column when it is not there yet."""
        got = dict.get(self, k)
        if got is not None:
            return got[rows]
        col, src = self.source[k]
        return col[src[rows]]

    def code(self, ks: Sequence[str], los: Sequence[int], strides: Sequence[int]) -> np.ndarray:
        """Each row's mixed-radix code of ``ks``, without gathering their columns.

        The code is linear in the values, so the keys read through the same
        rows (all current values, all next values) are combined per source
        row first -- a few thousand nodes, not the edges -- and gathered once.
        """
        tag = (tuple(ks), tuple(los), tuple(strides))
        hit = self.codes.get(tag)
        if hit is not None:
            return hit
        parts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for k, lo, st in zip(ks, los, strides):
            col, rows = self.source[k]
            term = (col - lo) * st if st != 1 or lo else col
            have = parts.get(id(rows))
            parts[id(rows)] = (rows, term if have is None else have[1] + term)
        out: np.ndarray | None = None
        for rows, node_code in parts.values():
            g = node_code[rows]
            out = g if out is None else out + g
        assert out is not None
        if len(self.codes) >= _CODE_CACHE // 2:
            del self.codes[next(iter(self.codes))]
        self.codes[tag] = out
        return out


class _Overlay(dict[str, Any]):
    """``base`` with a few more keys (the tabulated sub-formulas' values)."""

    def __init__(self, base: Mapping[str, Any]) -> None:
        super().__init__()
        self.base = base

    def __missing__(self, k: str) -> Any:
        return self.base[k]


# ---------------------------------------------------------------------------
# compiled formulas, with small sub-formulas tabulated
#
# Generated specs are full of disjunctions such as ``pos = 0 & tgt = 0 | pos
# = 1 & tgt = 1 | ...`` (dozens of comparisons over two variables).  A
# Boolean sub-formula whose variables have few joint values is evaluated
# once on all of them (its truth table) and then looked up by one
# mixed-radix code per row: two multiply-adds and a gather instead of one
# numpy pass per comparison.  The table is computed by the same
# :func:`compile_formula`, so the values are the same.

# joint values of a tabulated sub-formula
_TABLE_LIMIT = 4096
_BOOL_OPS = frozenset({"&", "|", "!", "->", "<->", "^", "=", "!=", "<", "<=", ">", ">="})
_CONNECTIVES = frozenset({"&", "|", "!", "->", "<->", "^"})
# codes kept per verify call, and the smallest arrays worth keeping one for
_CODE_CACHE = 16
_CODE_CACHE_ROWS = 4096

_Fn = Callable[[Mapping[str, Any]], Any]


class VarMap(dict[str, Variable]):
    """The spec's variables by name, with a cache of compiled formulas.

    One lives for one :func:`verify` call; the cache keeps each formula it
    compiled alive, so its ``id`` cannot be reused while the entry exists.
    """

    def __init__(self, items: Mapping[str, Variable]) -> None:
        super().__init__(items)
        self.compiled: dict[int, tuple[Formula, _Fn]] = {}
        self.by_value: dict[Formula, _Fn] = {}
        # codes of the last few (keys, arrays): many clauses read the same
        # pair of variables on the same rows; the arrays are held, so their
        # ids stay theirs while the entry lives
        self.codes: dict[tuple[Any, ...], tuple[list[Any], Any]] = {}
        # the pieces of a clause formula by (its id, what is known), and bucket
        # tables by their pieces' ids: reused when one VarMap serves several
        # checks of specs whose clauses are the same objects (verify_all)
        self.pieces: dict[tuple[int, Any], tuple[Formula, list[Piece]]] = {}
        self.tables: dict[tuple[Any, ...], tuple[list[Piece], np.ndarray]] = {}
        self.joins: dict[tuple[Any, ...], tuple[list[Piece], Join]] = {}
        self.grids: dict[tuple[Any, ...], tuple[Piece, np.ndarray]] = {}

    def code(self, a: Mapping[str, Any], ks: tuple[str, ...], los: tuple[int, ...],
             strides: tuple[int, ...]) -> Any:
        if isinstance(a, Columns) and all(k in a.source for k in ks):
            return a.code(ks, los, strides)
        cols = [a[k] for k in ks]
        if not all(isinstance(c, np.ndarray) and c.size >= _CODE_CACHE_ROWS for c in cols):
            return mixed_code(a, ks, los, strides)
        tag = (strides, los) + tuple(id(c) for c in cols)
        hit = self.codes.get(tag)
        if hit is not None and all(x is y for x, y in zip(hit[0], cols)):
            return hit[1]
        out = mixed_code(a, ks, los, strides)
        if len(self.codes) >= _CODE_CACHE:
            del self.codes[next(iter(self.codes))]
        self.codes[tag] = (cols, out)
        return out

    def fn(self, f: Formula) -> _Fn:
        hit = self.compiled.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        # generated clauses repeat sub-formulas as distinct but equal objects
        # (``!(at target)`` in every counter clause): equal formulas share one
        out = self.by_value.get(f)
        if out is None:
            out = self.by_value[f] = tabulated(f, self)
        self.compiled[id(f)] = (f, out)
        return out


def compile_cached(f: Formula, vmap: Mapping[str, Variable]) -> _Fn:
    """``compile_formula``, through the cache of ``vmap`` when it has one."""
    return vmap.fn(f) if isinstance(vmap, VarMap) else compile_formula(f, vmap)


def tabulated(f: Formula, vmap: "VarMap | Mapping[str, Variable]") -> _Fn:
    """An evaluator of ``f`` whose small Boolean sub-formulas are table look-ups."""
    tables: list[_Table] = []
    extra: dict[str, Variable] = {}
    info: dict[int, tuple[frozenset[str], int]] = {}

    def domain_of(k: str) -> Any:
        v = vmap.get(k[:-1] if k.endswith("'") else k)
        return None if v is None else v.domain

    def measure(g: Formula) -> tuple[frozenset[str], int]:
        # keys read and node count of every sub-formula, bottom-up, once
        got = info.get(id(g))
        if got is None:
            if isinstance(g, Op):
                parts = [measure(x) for x in g.args]
                got = (frozenset().union(*(p[0] for p in parts)), 1 + sum(p[1] for p in parts))
            elif isinstance(g, Name):
                got = (frozenset((key(g.name, g.primed),)), 1)
            else:
                got = (frozenset(), 1)
            info[id(g)] = got
        return got

    def rewrite(g: Formula) -> Formula:
        if not isinstance(g, Op) or g.op not in _BOOL_OPS:
            return g
        reads, size = measure(g)
        ks = sorted(reads)
        doms = [domain_of(k) for k in ks]
        if ks and all(d is not None for d in doms):
            grid = int(np.prod([d.size for d in doms], dtype=np.float64))
            # worth it when the table is small and the formula costs more
            # numpy passes than the code (two per variable) and the gather
            if grid <= _TABLE_LIMIT and size > 2 * len(ks) + 2:
                mesh = np.indices([d.size for d in doms]).reshape(len(ks), -1)
                cells = {k: mesh[j] + d.lo for j, (k, d) in enumerate(zip(ks, doms))}
                table = truth(compile_formula(g, vmap), cells, grid)
                name = f"\0tab{len(tables)}"
                strides = tuple(int(np.prod([d.size for d in doms[j + 1:]], dtype=np.int64))
                                for j in range(len(ks)))
                tables.append((name, tuple(ks), tuple(d.lo for d in doms), strides, table))
                extra[name] = Variable(name, BOOL, "env")
                return Name(name)
        if g.op in _CONNECTIVES:
            args = tuple(rewrite(x) for x in g.args)
            if any(x is not y for x, y in zip(args, g.args)):
                return Op(g.op, args)
        return g

    f2 = rewrite(f)
    if not tables:
        return compile_formula(f, vmap)
    codes = vmap.code if isinstance(vmap, VarMap) else mixed_code
    if isinstance(f2, Name) and len(tables) == 1:
        _, ks, los, strides, table = tables[0]
        return lambda a: table[codes(a, ks, los, strides)]
    vm = dict(vmap)
    vm.update(extra)
    inner = compile_formula(f2, vm)

    def run(a: Mapping[str, Any]) -> Any:
        b = _Overlay(a)
        for name, ks, los, strides, table in tables:
            b[name] = table[codes(a, ks, los, strides)]
        return inner(b)
    return run


# (synthetic name, keys, their domains' lows, mixed-radix strides, truth table)
_Table = tuple[str, tuple[str, ...], tuple[int, ...], tuple[int, ...], np.ndarray]


def mixed_code(a: Mapping[str, Any], ks: tuple[str, ...], los: tuple[int, ...],
               strides: tuple[int, ...]) -> Any:
    """The mixed-radix code of the values of ``ks`` in ``a`` (an index into a table)."""
    code: Any = None
    for k, lo, st in zip(ks, los, strides):
        x = a[k]
        part = (x - lo) * st if st != 1 else (x - lo if lo else x)
        code = part if code is None else code + part
    return code

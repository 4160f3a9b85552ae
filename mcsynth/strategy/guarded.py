"""Guard-aware evaluation of a conjunction of clauses on many rows.

Each clause is split into pieces (:mod:`mcsynth.strategy.clause_pieces`);
the guards are matched against the rows first -- a conjunction of
``x = constant`` by sorting and binary search, for all pieces with the same
guard variables at once -- and each body is evaluated only on its rows.  On
top of that, three shortcuts that compute the same truth values:

* pieces that read one end of an edge only are checked once per node
  (:func:`_one_sided`);
* pieces over few joint values are evaluated once on all of them, as one
  truth table per bucket (:func:`_table_buckets`);
* families ``x = c & y = d -> z = e`` are checked by one table over their
  guards (:func:`equality_families`).

:func:`conj_mask` is the entry: the rows of an assignment that satisfy
every clause.  :class:`~mcsynth.strategy.clause_join.ClauseJoin` uses the
same pieces, guard matching and families on its grids.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.logic.ast import Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause
from mcsynth.strategy.clause_pieces import Piece, clause_pieces, equalities, formula_keys
from mcsynth.strategy.tabulate import Columns, VarMap, compile_cached, mixed_code, truth

__all__ = ["cached_pieces", "guard_rows", "distinct_contexts", "conj_mask", "equality_families"]


def cached_pieces(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
                  known: Callable[[str], bool], sig: Any = None) -> list[Piece]:
    """The pieces of ``clauses``; ``sig`` names ``known`` for ``vmap``'s cache (None: no cache)."""
    if sig is None or not isinstance(vmap, VarMap):
        return clause_pieces(clauses, vmap, known)
    out: list[Piece] = []
    cache = vmap.pieces
    for c in clauses:
        hit = cache.get((id(c.formula), sig))
        if hit is None or hit[0] is not c.formula:
            hit = cache[(id(c.formula), sig)] = (c.formula, clause_pieces((c,), vmap, known))
        out += hit[1]
    return out


def guard_rows(pieces: Sequence[Piece], vmap: Mapping[str, Variable],
               ctx: Mapping[str, np.ndarray], n: int) -> list[np.ndarray | None]:
    """For each piece, the rows of ``ctx`` where its guard holds (None: all rows)."""
    out: list[np.ndarray | None] = [None] * len(pieces)
    by_keys: dict[tuple[str, ...], list[int]] = {}
    for i, p in enumerate(pieces):
        if p.eqs is not None:
            by_keys.setdefault(tuple(k for k, _ in p.eqs), []).append(i)
        elif p.guard is not None:
            out[i] = np.nonzero(truth(compile_cached(p.guard, vmap), ctx, n))[0]
    for ks, idx in by_keys.items():
        # one mixed-radix code per row and per guard, then a sorted join
        consts = np.asarray([[c for _, c in pieces[i].eqs or ()] for i in idx], dtype=np.int64)
        gdoms = [vmap[k.rstrip("'")].domain for k in ks]
        want = _radix(consts, gdoms)
        code = _rows_code(ctx, ks, gdoms, vmap) if n else np.zeros(0, dtype=np.int64)
        if code.shape != (n,):
            code = np.broadcast_to(code, (n,))
        space = int(np.prod([vmap[k.rstrip("'")].domain.size for k in ks], dtype=np.float64))
        if space <= _RADIX_CODES:
            # small codes: a stable radix sort and the start of each code by counting
            order = np.argsort(code.astype(np.uint16), kind="stable")
            ends = np.cumsum(np.bincount(code, minlength=space))
            hi = ends[want]
            lo = hi - (ends[want] - np.concatenate(([0], ends[:-1]))[want])
        else:
            order = np.argsort(code)
            sc = code[order]
            lo = np.searchsorted(sc, want, side="left")
            hi = np.searchsorted(sc, want, side="right")
        for i, a, b in zip(idx, lo.tolist(), hi.tolist()):
            rows = order[a:b]
            rest = pieces[i].rest
            if rest is not None and rows.size:
                sub = {k: _take(ctx, k, rows) for k in formula_keys(rest)}
                rows = rows[truth(compile_cached(rest, vmap), sub, rows.shape[0])]
            out[i] = rows
    return out


# guard codes below this are sorted by a 16-bit radix sort
_RADIX_CODES = 1 << 16


def distinct_contexts(ks: Sequence[str], vmap: Mapping[str, Variable],
                      context: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of the columns ``ks`` and each row's index among them."""
    doms = [vmap[k.rstrip("'")].domain for k in ks]
    cols = [np.asarray(context[k], dtype=np.int64) for k in ks]
    if float(np.prod([d.size for d in doms], dtype=np.float64)) >= 2.0 ** 62:
        distinct, rows = np.unique(np.stack(cols, axis=1), axis=0, return_inverse=True)
        return distinct, rows.reshape(-1)  # pragma: no cover - huge domains
    # one mixed-radix code per row: a 1-D unique is much cheaper than rows-unique
    code = np.zeros(cols[0].shape[0], dtype=np.int64)
    for d, c in zip(doms, cols):
        code = code * d.size + (c - d.lo)
    ucode, rows = np.unique(code, return_inverse=True)
    distinct = np.empty((ucode.shape[0], len(ks)), dtype=np.int64)
    for j in range(len(ks) - 1, -1, -1):
        distinct[:, j] = ucode % doms[j].size + doms[j].lo
        ucode = ucode // doms[j].size
    return distinct, rows.reshape(-1)


def conj_mask(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
              a: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """Rows of the full assignment ``a`` satisfying every clause (guard-aware)."""
    return _conj_pieces(cached_pieces(clauses, vmap, lambda k: True, "all"), vmap, a, n)


def _conj_pieces(pieces: list[Piece], vmap: Mapping[str, Variable],
                 a: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    out = np.ones(n, dtype=bool)
    if isinstance(a, Columns):
        pieces = _one_sided(pieces, vmap, a, out)
    pieces = _table_buckets(pieces, vmap, a, n, out)
    pieces = equality_families(pieces, vmap, a, n, out)
    for p, rows in zip(pieces, guard_rows(pieces, vmap, a, n)):
        fn = compile_cached(p.body, vmap)
        if rows is None:
            out &= truth(fn, a, n)
        elif rows.size:
            sub = {k: _take(a, k, rows) for k in p.reads}
            out[rows] &= truth(fn, sub, rows.shape[0])
    return out


def _one_sided(pieces: list[Piece], vmap: Mapping[str, Variable], a: "Columns",
               out: np.ndarray) -> list[Piece]:
    """Apply the pieces that read one end of the edges only; return the others.

    A piece over next values alone (``s' <-> f(pos')``) or current values
    alone holds on an edge exactly when it holds at that end's node: such
    pieces are checked once per node (a few thousand rows, not one per edge)
    and gathered to the edges once per end.
    """
    sides: dict[int, tuple[np.ndarray, list[Piece]]] = {}
    rest: list[Piece] = []
    for p in pieces:
        ks = p.reads | p.guard_reads
        ends = {id(a.source[k][1]) for k in ks if k in a.source}
        if len(ends) != 1 or not all(k in a.source for k in ks):
            rest.append(p)
            continue
        rows = a.source[next(iter(ks))][1]
        sides.setdefault(id(rows), (rows, []))[1].append(p)
    for rows, members in sides.values():
        node: dict[str, np.ndarray] = {}
        for p in members:
            for k in p.reads | p.guard_reads:
                node[k] = a.source[k][0]
        size = next(iter(node.values())).shape[0]
        out &= _conj_pieces(members, vmap, node, size)[rows]
    return rest


def _take(a: Mapping[str, Any], k: str, rows: np.ndarray) -> np.ndarray:
    """``a[k][rows]``; a lazy edge assignment gathers just those rows."""
    if isinstance(a, Columns):
        return a.take(k, rows)
    return np.asarray(a[k])[rows]


# joint values of one bucket of pieces tabulated together, and the rows each of
# its table's cells must stand for to be worth it (0: always; tests force it)
_BUCKET_LIMIT = 1 << 16
_BUCKET_ROWS_PER_CELL = 4
# two buckets are merged while their joint table stays this small
_BUCKET_MERGE = 4096


def _table_buckets(pieces: list[Piece], vmap: Mapping[str, Variable],
                   a: Mapping[str, np.ndarray], n: int, out: np.ndarray) -> list[Piece]:
    """Apply the pieces that read few joint values to ``out``; return the others.

    Pieces are put in buckets whose variables have at most
    :data:`_BUCKET_LIMIT` joint values (a piece joins the first bucket that
    reads its variables already, or whose table it leaves under
    :data:`_BUCKET_MERGE` values).  Each bucket's conjunction is evaluated once on all of those
    values (a truth table), and each row looks its value up by one
    mixed-radix code: a family of a hundred motion clauses over (command,
    position, next position) costs one look-up per edge.  Worth it only
    when the rows outnumber the table.
    """
    if not pieces:
        return pieces
    sizes: dict[str, int] = {}

    def dom(k: str) -> Any:
        v = vmap.get(k[:-1] if k.endswith("'") else k)
        return None if v is None else v.domain

    def space(ks: Iterable[str]) -> float:
        out = 1.0
        for k in ks:
            size = sizes.get(k)
            if size is None:
                d = dom(k)
                size = sizes[k] = -1 if d is None else d.size
            if size < 0:
                return float("inf")
            out *= size
        return out

    limit = float(_BUCKET_LIMIT) if not _BUCKET_ROWS_PER_CELL else \
        min(float(_BUCKET_LIMIT), n / _BUCKET_ROWS_PER_CELL)
    buckets: list[tuple[set[str], list[Piece]]] = []
    rest: list[Piece] = []
    for p in pieces:
        ks = p.reads | p.guard_reads
        if not ks or space(ks) > limit:
            rest.append(p)
            continue
        for bks, members in buckets:
            # merged tables grow as the product of their parts: merge small ones only
            if ks <= bks or space(bks | ks) <= min(limit, _BUCKET_MERGE):
                bks |= ks
                members.append(p)
                break
        else:
            buckets.append((set(ks), [p]))
    for bks, members in buckets:
        order = sorted(bks)
        doms = [dom(k) for k in order]
        tag = (tuple(order),) + tuple(id(p) for p in members)
        hit = vmap.tables.get(tag) if isinstance(vmap, VarMap) else None
        if hit is not None and all(x is y for x, y in zip(hit[0], members)):
            ok = hit[1]
        else:
            ok = _bucket_table(members, vmap, order, doms, int(space(order)))
            if isinstance(vmap, VarMap):
                vmap.tables[tag] = (members, ok)
        out &= ok[_rows_code(a, order, doms, vmap)]
    return rest


def _bucket_table(members: list[Piece], vmap: Mapping[str, Variable], order: list[str],
                  doms: list[Any], grid: int) -> np.ndarray:
    """The conjunction of ``members`` at every joint value of ``order`` (mixed-radix order)."""
    mesh = np.indices([d.size for d in doms]).reshape(len(order), -1)
    cells = {k: mesh[j] + d.lo for j, (k, d) in enumerate(zip(order, doms))}
    ok = np.ones(grid, dtype=bool)
    # on the table itself: the equality families at once, the rest one by one
    # (compiled plainly: tabulating within a table gains nothing)
    for p in equality_families(members, vmap, cells, grid, ok):
        f = p.body if p.guard is None else Op("->", (p.guard, p.body))
        ok &= truth(compile_formula(f, vmap), cells, grid)
    return ok


# joint guard values of one family looked up in a table
_FAMILY_TABLE = 1 << 20


def equality_families(pieces: list[Piece], vmap: Mapping[str, Variable],
                      a: Mapping[str, np.ndarray], n: int, out: np.ndarray,
                      body: Mapping[str, np.ndarray] | None = None) -> list[Piece]:
    """Apply the families ``x = c & y = d -> z = e`` to ``out``; return the other pieces.

    With ``body``, guards are read from ``a`` (``n`` rows) and bodies from
    ``body`` (the valuations of a clause join's free variables), and ``out``
    is the (rows, valuations) matrix; only families whose bodies read
    ``body``'s keys alone are applied.

    A family is the pieces whose guard and body are both conjunctions of
    ``variable = constant`` over the same guard keys and the same body
    keys (a motion relation written one clause per cell and command).  Per
    row, the guard's code picks the body code its pieces demand (a table
    over the guard's values), and one comparison checks all of them: the
    same truth values as evaluating each piece on its rows.
    """
    Family = list[tuple[Piece, tuple[int, ...], tuple[int, ...]]]
    fams: dict[tuple[tuple[str, ...], tuple[str, ...]], Family] = {}
    rest: list[Piece] = []
    for p in pieces:
        beqs = equalities(p.body, vmap) if p.eqs is not None and p.rest is None else None
        if p.eqs is None or not beqs:
            rest.append(p)
            continue
        gk = tuple(k for k, _ in p.eqs)
        bk = tuple(k for k, _ in beqs)
        if body is not None and not all(k in body for k in bk):
            rest.append(p)
            continue
        fams.setdefault((gk, bk), []).append((p, tuple(c for _, c in p.eqs),
                                              tuple(c for _, c in beqs)))
    for (gk, bk), members in fams.items():
        gdoms = [vmap[k.rstrip("'")].domain for k in gk]
        bdoms = [vmap[k.rstrip("'")].domain for k in bk]
        space = float(np.prod([d.size for d in gdoms], dtype=np.float64))
        bspace = float(np.prod([d.size for d in bdoms], dtype=np.float64))
        if len(members) < 2 or space > _FAMILY_TABLE or bspace >= 2.0 ** 62:
            rest.extend(p for p, _, _ in members)
            continue
        gconst = np.asarray([g for _, g, _ in members], dtype=np.int64)
        bconst = np.asarray([b for _, _, b in members], dtype=np.int64)
        gw = _radix(gconst, gdoms)
        bw = _radix(bconst, bdoms)
        # -1: no piece guards this value; -2: two pieces demand different bodies
        need = np.full(int(space), -1, dtype=np.int64)
        order = np.lexsort((bw, gw))
        gs, bs = gw[order], bw[order]
        need[gs] = bs
        clash = np.zeros(int(space), dtype=bool)
        same = gs[1:] == gs[:-1]
        clash[gs[1:][same & (bs[1:] != bs[:-1])]] = True
        need[clash] = -2
        gcode = _rows_code(a, gk, gdoms, vmap)
        req = need[gcode]
        if body is None:
            out &= (req == -1) | (_rows_code(a, bk, bdoms, vmap) == req)
        else:
            bcode = _rows_code(body, bk, bdoms, vmap)
            out &= (req[:, None] == -1) | (bcode[None, :] == req[:, None])
    return rest


def _radix(consts: np.ndarray, doms: Sequence[Any]) -> np.ndarray:
    code = np.zeros(consts.shape[0], dtype=np.int64)
    for j, d in enumerate(doms):
        code = code * d.size + (consts[:, j] - d.lo)
    return code


def _rows_code(a: Mapping[str, np.ndarray], ks: Sequence[str], doms: Sequence[Any],
               vmap: Mapping[str, Variable]) -> np.ndarray:
    """Each row's mixed-radix code of the values of ``ks`` (through ``vmap``'s cache)."""
    los = tuple(d.lo for d in doms)
    strides = tuple(int(np.prod([d.size for d in doms[j + 1:]], dtype=np.int64))
                    for j in range(len(doms)))
    codes = vmap.code if isinstance(vmap, VarMap) else mixed_code
    return np.asarray(codes(a, tuple(ks), los, strides), dtype=np.int64)

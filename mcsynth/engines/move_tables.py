"""Where a BFS layer of the game build takes its moves: shared joins and whole tables.

A join over small tables is kept between builds (:func:`shared_join`,
keyed by its clauses, variables and limits), since small games are
dominated by fixed costs, not by rows.

A safety section whose keys span a small grid (at most :data:`DENSE_CELLS`
cells over the source keys it reads and all keys it binds: the integer-coded
grid worlds) is not planned at all: it is evaluated whole by broadcasting
(:mod:`mcsynth.engines.dense`) and answered from that table; when both
sections are, a BFS batch takes its moves and answers from state codes
through the two tables, a handful of gathers per layer.  One-hot encodings
(a Boolean per grid cell) have too many valuations for that, but their
``exactly one of`` clauses list the few next valuations allowed: every state
but the roots is a listed ``x'`` with a listed ``y'``, and the relations are
tabulated over those lists instead (:class:`ListedMoves`), the roots over
the valuations the init sections list.  A small game's whole BFS runs on
those tables at once (:func:`search_small`).
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.engines.arrays import expand, unique
from mcsynth.engines.clause_tables import split_conjuncts
from mcsynth.engines.codec import space_size
from mcsynth.engines.dense import TooLarge, dense_table, listed_points, listed_table, unit_values
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join, JoinTooLarge, csr_lookup, join_room
from mcsynth.logic.ast import Formula, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["DenseJoin", "DenseMoves", "ListedMoves", "roots_from_lists", "moves_from_lists",
           "search_small", "DENSE_CELLS", "LISTED_CELLS", "shared_join"]


class _Rows:
    """The true cells of each row of a 2-D table: CSR (``ptr``, column ``codes``),
    and padded with -1 to the longest row, so that the rows of a batch of row
    indices are one gather and one mask, no CSR expansion."""

    def __init__(self, table: np.ndarray) -> None:
        # 1-D nonzero and a division: the 2-D np.nonzero costs several times more
        width = table.shape[1]
        flat = table.reshape(-1).nonzero()[0]
        ri = flat // width if width > 1 else flat
        self.codes = flat - ri * width
        self.counts = np.bincount(ri, minlength=table.shape[0])
        self.ptr = np.zeros(table.shape[0] + 1, dtype=np.int64)
        np.cumsum(self.counts, out=self.ptr[1:])
        width = int(self.counts.max()) if self.counts.size else 0
        self.padded = np.full((table.shape[0], width), -1, dtype=np.int64)
        self.padded[ri, np.arange(ri.shape[0], dtype=np.int64) - self.ptr[ri]] = self.codes

    def rows(self, idx: np.ndarray, max_rows: int) -> tuple[np.ndarray, np.ndarray]:
        """``(cells per row, their column codes)`` for the rows ``idx``."""
        counts = self.counts[idx]
        if idx.shape[0] * self.padded.shape[1] <= max_rows:
            got = self.padded[idx]
            return counts, got[got >= 0]
        total = int(counts.sum())
        join_room(total, 8, max_rows)
        return counts, self.codes[expand(self.ptr[idx], counts)]


class DenseJoin:
    """A join answered from the dense table of its clauses (:mod:`mcsynth.engines.dense`).

    The rows of a source row are the nonzeros of its context's table row, in
    ascending mixed-radix code of the bound keys: the order build_game puts
    every join's rows in.
    """

    def __init__(self, ctx: Sequence[str], table: np.ndarray, bind: Sequence[str],
                 domains: Mapping[str, tuple[int, int]], limits: GameLimits) -> None:
        self._ctx_keys = list(ctx)
        self.domains = domains
        self.max_rows = limits.max_rows
        self._col_of = {u: i for i, u in enumerate(bind)}
        bsize = 1
        for k in bind:
            bsize *= domains[k][1]
        self.lists = _Rows(table.reshape(-1, bsize))
        self.ptr, self.codes = self.lists.ptr, self.lists.codes
        self._bind = list(bind)
        self._rows: np.ndarray | None = None

    @property
    def rows(self) -> np.ndarray:
        """The bound values of each row (for :meth:`run_matrix`; :class:`DenseMoves`
        reads the codes only)."""
        if self._rows is None:
            self._rows = _decode_matrix(self.codes, self._bind, self.domains)
        return self._rows

    def columns(self, keys: Sequence[str]) -> list[int]:
        return [self._col_of[k] for k in keys]

    def run(self, cols: Mapping[str, np.ndarray], n: int
            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        src, mat = self.run_matrix(cols, n)
        return src, {u: mat[:, i] for u, i in self._col_of.items()}

    def run_matrix(self, cols: Mapping[str, np.ndarray], n: int
                   ) -> tuple[np.ndarray, np.ndarray]:
        return csr_lookup(self._ctx_keys, self.domains, self.max_rows, cols, n, self.ptr,
                          self.rows)


class DenseMoves:
    """A batch's env moves and system answers straight from state codes, when both
    safety sections are :class:`DenseJoin` tables (direct codes ``x * ysize + y``).

    The context code of a table row is a sum over its keys of (digit of the key in
    the state or x' code) x (its stride in the table): the part read from the state
    and the part read from ``x'`` are looked up in arrays over all state codes (or
    computed digit by digit, for large spaces) and all x' codes.
    """

    def __init__(self, env: DenseJoin, sys: DenseJoin, inputs: Sequence[Variable],
                 outputs: Sequence[Variable], domains: Mapping[str, tuple[int, int]]) -> None:
        variables = list(inputs) + list(outputs)
        place: dict[str, tuple[int, int]] = {}     # key -> (weight, size) in its code
        w = 1
        for v in reversed(variables):
            place[v.name] = (w, v.domain.size)
            w *= v.domain.size
        space = w
        w = 1
        for v in reversed(inputs):
            place[key(v.name, True)] = (w, v.domain.size)
            w *= v.domain.size
        xsize = w

        def terms(ctx: Sequence[str], keep: Callable[[str], bool]
                  ) -> list[tuple[int, int, int, int]]:
            out = []
            stride = 1
            for k in reversed(ctx):
                if keep(k):
                    out.append((place[k][0], place[k][1], stride, domains[k][0]))
                stride *= domains[k][1]
            return out

        self.eterms = terms(env._ctx_keys, lambda k: True)
        self.sterms = terms(sys._ctx_keys, lambda k: not k.endswith("'"))
        self.sx = self._digits(np.arange(xsize, dtype=np.int64),
                               terms(sys._ctx_keys, lambda k: k.endswith("'")))
        self.eall: np.ndarray | None = None
        self.sall: np.ndarray | None = None
        if space <= _DENSE_SPACE:
            allc = np.arange(space, dtype=np.int64)
            self.eall = self._digits(allc, self.eterms)
            self.sall = self._digits(allc, self.sterms)
        self.env, self.sys = env, sys
        self.ysize = space // xsize

    @staticmethod
    def _digits(codes: np.ndarray, terms: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
        out = np.zeros(codes.shape[0], dtype=np.int64)
        for w, size, stride, _ in terms:
            d = codes // w if w != 1 else codes
            if stride != 1:
                out += d % size * stride
            else:
                out += d % size
        return out

    def batch(self, codes: np.ndarray, max_rows: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(moves per state, x' codes, answers per move, successor codes)``."""
        ec = self.eall[codes] if self.eall is not None else self._digits(codes, self.eterms)
        nmv, mx = self.env.lists.rows(ec, max_rows)
        sc = self.sall[codes] if self.sall is not None else self._digits(codes, self.sterms)
        sc = sc.repeat(nmv)
        sc += self.sx[mx]
        nans, ay = self.sys.lists.rows(sc, max_rows)
        succ = (mx * self.ysize).repeat(nans)
        succ += ay
        return nmv, mx, nans, succ


def _decode_matrix(codes: np.ndarray, keys: Sequence[str],
                   domains: Mapping[str, tuple[int, int]]) -> np.ndarray:
    """``(n, len(keys))`` values of mixed-radix codes (first key most significant)."""
    out = np.empty((codes.shape[0], len(keys)), dtype=np.int64)
    rest = codes.copy()
    for i in range(len(keys) - 1, -1, -1):
        lo, size = domains[keys[i]]
        out[:, i] = rest % size + lo
        rest //= size
    return out


def _candidates(clauses: Sequence[Clause], keys: Sequence[str],
                domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                limit: int) -> tuple[np.ndarray, Formula | None] | None:
    """``(codes, clause formula)``: the valuations of ``keys`` that the shortest
    list some clause gives allows (:func:`mcsynth.engines.dense.listed_points`),
    or else those the single-literal clauses allow (formula None); None when
    they would be more than ``limit``."""
    best: tuple[np.ndarray, Formula | None] | None = None
    formulas = [f for c in clauses for f in split_conjuncts(c.formula)]
    units = unit_values(formulas, vmap)
    for f in formulas:
        if isinstance(f, Op) and f.op not in ("|", "&"):
            continue    # (a one-literal list is a unit)
        pts = listed_points(f, keys, domains, vmap, units, limit)
        if pts is not None and (best is None or pts.shape[0] < best[0].shape[0]):
            best = (pts, f)
    if best is None:
        pts = listed_points(None, keys, domains, vmap, units, limit)
        if pts is not None:
            best = (pts, None)
    return best


class ListedMoves:
    """A batch's moves and answers from relation tables over listed valuations.

    One-hot encodings (a Boolean per grid cell, ``exactly one of`` them each
    step) have far too many valuations for :class:`DenseJoin`, but their
    safety sections list the few next valuations allowed (the ``exactly one``
    clause is a point list over all of ``x'``, or of ``y'``), so every state
    but the roots is one of those ``x'`` times one of those ``y'``.  The env
    relation is then tabulated over (state, listed ``x'``) and the system's over
    (state, listed ``x'``, listed ``y'``), by broadcast evaluation, and the
    BFS gathers rows of those tables as :class:`DenseMoves` does.
    """

    def __init__(self, states: np.ndarray, cx: np.ndarray, cy: np.ndarray,
                 env: np.ndarray, sys: np.ndarray, ysize: int) -> None:
        self.states, self.cx, self.cy, self.ysize = states, cx, cy, ysize
        self.env = _Rows(env.reshape(states.shape[0], cx.shape[0]))
        self.sys = _Rows(sys.reshape(states.shape[0] * cx.shape[0], cy.shape[0]))

    def batch(self, codes: np.ndarray, max_rows: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        si = np.searchsorted(self.states, codes)
        nmv, xi = self.env.rows(si, max_rows)
        mx = self.cx[xi]
        sc = (si * self.cx.shape[0]).repeat(nmv)
        sc += xi
        nans, yi = self.sys.rows(sc, max_rows)
        succ = (mx * self.ysize).repeat(nans)
        succ += self.cy[yi]
        return nmv, mx, nans, succ


def roots_from_lists(init: Sequence[Clause], inputs: Sequence[Variable],
                     outputs: Sequence[Variable], domains: Mapping[str, tuple[int, int]],
                     vmap: Mapping[str, Variable], limit: int
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x codes, y codes)`` of the initial states, ascending, from a table over the
    listed (or all) valuations of the inputs and of the outputs; None when some
    side has neither few valuations nor a clause listing them."""
    axes: list[tuple[Sequence[str], np.ndarray]] = []
    used: list[Formula] = []
    codes: list[np.ndarray] = []
    for side in (inputs, outputs):
        keys = [v.name for v in side]
        got = _candidates(init, keys, domains, vmap, limit)
        if got is None:
            return None
        codes.append(got[0])
        axes.append((keys, _decode_matrix(got[0], keys, domains)))
        if got[1] is not None:
            used.append(got[1])
    formulas = [f for c in init for f in split_conjuncts(c.formula)
                if not any(f is u for u in used)]
    try:
        table = listed_table(formulas, axes, vmap, limit)
    except TooLarge:
        return None
    xi, yi = np.divmod(np.flatnonzero(table), codes[1].shape[0])
    return codes[0][xi], codes[1][yi]


def moves_from_lists(spec: GR1Spec, roots: np.ndarray, domains: Mapping[str, tuple[int, int]],
                     vmap: Mapping[str, Variable], limit: int) -> ListedMoves | None:
    """The :class:`ListedMoves` of ``spec`` from the root codes ``roots``, or None
    when its tables would exceed ``limit`` cells."""
    inputs, outputs = spec.inputs, spec.outputs
    cur = [v.name for v in spec.variables]
    xp = [key(v.name, True) for v in inputs]
    yp = [key(v.name, True) for v in outputs]
    gx = _candidates(spec.env_safety, xp, domains, vmap, limit)
    gy = _candidates(spec.sys_safety, yp, domains, vmap, limit) if gx is not None else None
    if gx is None or gy is None:
        return None
    cx, cy = gx[0], gy[0]
    # every state is a root or a listed x' with a listed y'
    if (cx.shape[0] * cy.shape[0] + roots.shape[0]) * cx.shape[0] * cy.shape[0] > limit:
        return None
    ysize = space_size(outputs)
    states = unique(np.concatenate([roots, (cx[:, None] * ysize + cy[None, :]).reshape(-1)]))
    if states.shape[0] * cx.shape[0] * cy.shape[0] > limit:
        return None
    sv = _decode_matrix(states, cur, domains)
    xv = _decode_matrix(cx, xp, domains)
    yv = _decode_matrix(cy, yp, domains)
    try:
        env = listed_table([f for c in spec.env_safety for f in split_conjuncts(c.formula)
                            if f is not gx[1]], [(cur, sv), (xp, xv)], vmap, limit)
        sys = listed_table([f for c in spec.sys_safety for f in split_conjuncts(c.formula)
                            if f is not gy[1]], [(cur, sv), (xp, xv), (yp, yv)], vmap, limit)
    except TooLarge:
        return None
    return ListedMoves(states, cx, cy, env, sys, ysize)


def search_small(moves: "DenseMoves | ListedMoves", space: int, roots: np.ndarray,
                 max_rows: int) -> tuple[np.ndarray, ...] | None:
    """The BFS of a game with few candidate states, from every candidate's moves at
    once: ``(codes, moves per state, x' codes, answers per move, answer ids, root
    ids)``, the arrays the batched BFS of :func:`build_game` gives; None when the
    candidates (all states, or the listed ones) have more than :data:`_SMALL_EDGES`
    answers between them.

    One batch of all candidates replaces a dozen BFS layers of a dozen numpy
    calls each; the discovery order is then a plain queue over the successor
    lists (ids by first discovery, successors in the batch's canonical order).
    """
    if isinstance(moves, ListedMoves):
        cands = moves.states
    elif space <= _SMALL_SPACE:
        cands = np.arange(space, dtype=np.int64)
    else:
        return None
    if cands.shape[0] > _SMALL_EDGES:
        return None
    try:
        nmv, mx, nans, succ = moves.batch(cands, max_rows)
    except JoinTooLarge:
        return None
    if succ.shape[0] > _SMALL_EDGES:
        return None
    listed = isinstance(moves, ListedMoves)
    sidx = np.searchsorted(cands, succ) if listed else succ
    ridx = np.searchsorted(cands, roots) if listed else roots
    mstart = np.zeros(cands.shape[0] + 1, dtype=np.int64)
    np.cumsum(nmv, out=mstart[1:])
    astart = np.zeros(mx.shape[0] + 1, dtype=np.int64)
    np.cumsum(nans, out=astart[1:])
    sp = astart[mstart].tolist()
    si = sidx.tolist()
    seen = [-1] * cands.shape[0]
    order: list[int] = []
    for r in ridx.tolist():
        if seen[r] < 0:
            seen[r] = len(order)
            order.append(r)
    i = 0
    while i < len(order):
        c = order[i]
        i += 1
        for t in si[sp[c]:sp[c + 1]]:
            if seen[t] < 0:
                seen[t] = len(order)
                order.append(t)
    at = np.array(order, dtype=np.int64)
    ids = np.array(seen, dtype=np.int64)
    mc = nmv[at]
    mv = expand(mstart[at], mc)
    ac = nans[mv]
    edges = expand(astart[mv], ac)
    return cands[at], mc, mx[mv], ac, ids[sidx[edges]], unique(ids[ridx])


# a game whose candidate states have at most this many answers between them (and
# at most this many states, or a dense space of at most _SMALL_SPACE) is searched
# by :func:`search_small`
_SMALL_EDGES = 1 << 12
_SMALL_SPACE = 1 << 10
# state spaces up to this size have their tables' context codes precomputed
_DENSE_SPACE = 1 << 16
# sections whose table over the keys they read (and all bound keys) has at most
# this many cells are joined by :class:`DenseJoin` (also bounded by
# ``GameLimits.table_cells``); 0: never (tests compare the two paths)
DENSE_CELLS = 1 << 16
# tables over listed valuations (:class:`ListedMoves`) up to this many cells; 0: never
LISTED_CELLS = 1 << 16
# numpy arrays have at most 64 axes; broadcast evaluation gives each key one
_DENSE_KEYS = 48


def _dense_join(clauses: Sequence[Clause], fixed: Sequence[str], bind: Sequence[str],
                domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                limits: GameLimits) -> "DenseJoin | None":
    limit = min(DENSE_CELLS, limits.table_cells)
    bsize = 1
    for k in bind:
        bsize *= domains[k][1]
    if bsize > limit or len(fixed) + len(bind) > _DENSE_KEYS:
        return None
    formulas = [f for c in clauses for f in split_conjuncts(c.formula)]
    try:
        ctx, table = dense_table(formulas, fixed, bind, domains, vmap, limit)
    except TooLarge:
        return None
    return DenseJoin(ctx, table, bind, domains, limits)


# joins of small specs are kept for reuse, keyed by what defines them: the plan
# and tables cost more than the runs there (a gridworld game has a few dozen
# states), and synthesis builds the same sections again (reduced and full games,
# unrealizable cores, portfolios)
_SHARED: "dict[tuple[Any, ...], Join | DenseJoin]" = {}
_SHARED_MAX = 64
_SHARED_CELLS = 1 << 16


def shared_join(clauses: Sequence[Clause], fixed: Iterable[str], bind: Sequence[str],
                variables: Sequence[Variable], limits: GameLimits) -> "Join | DenseJoin":
    """The :class:`Join` of ``clauses`` over the domains of ``variables``, reused
    when an equal one was built before (only joins with small tables are kept)."""
    fixed = tuple(sorted(fixed))
    ck = (tuple(clauses), fixed, tuple(bind), tuple(variables), limits, DENSE_CELLS)
    hit = _SHARED.pop(ck, None)
    if hit is None:
        vmap = {v.name: v for v in variables}
        domains: dict[str, tuple[int, int]] = {}
        for v in variables:
            domains[v.name] = domains[key(v.name, True)] = (v.domain.lo, v.domain.size)
        dense = _dense_join(clauses, fixed, bind, domains, vmap, limits)
        if dense is not None:
            hit = dense
        else:
            hit = Join(clauses, fixed, bind, domains, vmap, limits)
            if sum(g.cells for g in hit.groups if g.table is not None) > _SHARED_CELLS:
                return hit
        while len(_SHARED) >= _SHARED_MAX:
            del _SHARED[next(iter(_SHARED))]
    _SHARED[ck] = hit   # most recently used last
    return hit

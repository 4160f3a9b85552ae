"""The clause join: models of a conjunction over some free variables, per context row.

The model check counts, at every reachable node, the environment moves that
the assumptions allow, and lists them when a node answers fewer.  The primed
inputs are the free variables; the node's values are the context.
:class:`ClauseJoin` groups the pieces by the free variables they share
(union-find), so the count is a product of small per-group counts, and
enumerates each group either densely (every valuation against every distinct
context) or, when that grid is too large, by the clause join of game
construction (:class:`mcsynth.engines.join.Join`), whose work follows the
number of models.  None of the solver's fixpoint code is used.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Iterator, Mapping, Sequence

import numpy as np

from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join, JoinTooLarge
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause
from mcsynth.strategy.clause_pieces import Piece
from mcsynth.strategy.guarded import (
    cached_pieces, distinct_contexts, equality_families, guard_rows,
)
from mcsynth.strategy.tabulate import VarMap, compile_cached, truth

__all__ = ["ClauseJoin"]


# cells of one vectorized evaluation block (rows x grid), to bound memory
_BLOCK = 1 << 21
# a clause group whose own valuations exceed this is never enumerated densely
_GRID_LIMIT = 1 << 24
# a group whose valuations times distinct contexts exceed this is joined, not gridded
_DENSE_CELLS = float(1 << 22)
# rows one batch of the sparse clause join may hold
_JOIN_ROWS = 1 << 23


@dataclass(frozen=True)
class _Group:
    """The models of one group of free variables, for each distinct context.

    Dense (``grid``/``ok``): every valuation of the group against every
    distinct context.  Sparse (``ptr``/``vals``): only the models, found by a
    clause join that binds the group's variables one at a time, for groups
    whose grid is too large to enumerate (wide one-hot or sensor encodings
    that the assumptions tie to a few positions).
    """

    free: tuple[int, ...]          # indices into the free-variable list
    rows: np.ndarray               # (n,) index of each context row among the distinct ones
    count: np.ndarray              # (u,) int64 number of models per distinct context
    grid: np.ndarray | None = None  # dense: (g, len(free)) codes of every valuation
    ok: np.ndarray | None = None    # dense: (u, g) valuation allowed for context u
    ptr: np.ndarray | None = None   # sparse: (u + 1,) CSR into ``vals``
    vals: np.ndarray | None = None  # sparse: (k, len(free)) models, context by context

    def models_at(self, u: int) -> np.ndarray:
        """The models for distinct context ``u``, one row of codes each."""
        if self.grid is not None and self.ok is not None:
            return self.grid[self.ok[u]]
        assert self.ptr is not None and self.vals is not None
        return self.vals[int(self.ptr[u]):int(self.ptr[u + 1])]


class ClauseJoin:
    """Models of ``AND clauses`` over free variables ``free``, for each context row.

    ``free`` are ``(assignment key, variable)`` pairs enumerated here;
    ``context`` maps every other key the clauses read to an array of ``n``
    rows.  Clauses are grouped by the free variables they share (union-find),
    so the model count is a product of small per-group counts.
    """

    def __init__(self, clauses: Sequence[Clause], vmap: dict[str, Variable],
                 free: Sequence[tuple[str, Variable]], context: Mapping[str, np.ndarray],
                 n: int, dense_cells: float = _DENSE_CELLS) -> None:
        self.free = list(free)
        self.n = n
        self.dense_cells = dense_cells
        fidx = {k: i for i, (k, _) in enumerate(self.free)}
        parent = list(range(len(self.free)))

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        # pieces, not whole clauses, are grouped: a guard reads no free variable
        pieces = cached_pieces(clauses, vmap, lambda k: k not in fidx, ("free", frozenset(fidx)))
        reads: list[tuple[list[int], list[str]]] = []
        for p in pieces:
            ks = p.reads | p.guard_reads
            fr = sorted(fidx[k] for k in ks if k in fidx)
            ctx = sorted(k for k in ks if k not in fidx)
            reads.append((fr, ctx))
            for i in fr[1:]:
                parent[find(i)] = find(fr[0])
        by_root: dict[int, list[int]] = {}
        for pi, (fr, _) in enumerate(reads):
            by_root.setdefault(find(fr[0]) if fr else -1, []).append(pi)
        self.mentioned = {find(i) for fr, _ in reads for i in fr}
        self.unmentioned = [i for i in range(len(self.free))
                            if not any(find(i) == r for r in self.mentioned)]
        self.groups: list[_Group] = []
        for root, pis in by_root.items():
            members = tuple(sorted(i for i in range(len(self.free))
                                   if root >= 0 and find(i) == root))
            ctx_keys = sorted({k for pi in pis for k in reads[pi][1]})
            self.groups.append(self._evaluate(
                [pieces[pi] for pi in pis], vmap, members, ctx_keys, context))

    def _evaluate(self, pieces: list[Piece], vmap: dict[str, Variable], members: tuple[int, ...],
                  ctx_keys: list[str], context: Mapping[str, np.ndarray]) -> _Group:
        sizes = [self.free[i][1].domain.size for i in members]
        g = int(np.prod(sizes, dtype=np.float64)) if sizes else 1
        if ctx_keys and not self.n:
            empty = np.zeros(0, dtype=np.int64)
            return _Group(members, empty, empty, ptr=np.zeros(1, dtype=np.int64),
                          vals=np.zeros((0, len(members)), dtype=np.int64))
        if ctx_keys:
            distinct, rows = distinct_contexts(ctx_keys, vmap, context)
        else:
            distinct = np.zeros((1, 0), dtype=np.int64)
            rows = np.zeros(self.n, dtype=np.int64)
        u = distinct.shape[0]
        ctx = {k: distinct[:, j] for j, k in enumerate(ctx_keys)}
        if g <= _GRID_LIMIT and float(g) * u <= self.dense_cells:
            return self._dense(pieces, vmap, members, sizes, ctx, rows, u)
        return self._sparse(pieces, vmap, members, ctx_keys, ctx, rows, u)

    def _dense(self, pieces: list[Piece], vmap: dict[str, Variable], members: tuple[int, ...],
               sizes: list[int], ctx: Mapping[str, np.ndarray], rows: np.ndarray,
               u: int) -> _Group:
        g = int(np.prod(sizes, dtype=np.int64)) if sizes else 1
        los = [self.free[i][1].domain.lo for i in members]
        # unguarded pieces over free variables alone (``s' <-> f(pos')``) rule
        # valuations out for every context: drop them from the grid first.  Each
        # is evaluated on one axis per variable it reads (numpy broadcasting: a
        # clause over position and target costs their joint values, not the
        # whole grid's), and only the valuations they keep are ever listed
        axes = {self.free[i][0]: (np.arange(sizes[j], dtype=np.int64) + los[j]).reshape(
            [sizes[j] if t == j else 1 for t in range(len(members))])
            for j, i in enumerate(members)}
        rest: list[Piece] = []
        alone: list[Piece] = []
        for p in pieces:
            if members and p.guard is None and all(k in axes for k in p.reads):
                alone.append(p)
            else:
                rest.append(p)
        # each piece's values on the axes depend on the free variables and the piece
        # only: another job of verify_all with the same (interned) piece reuses them
        axes_tag = tuple(self.free[i][0] for i in members) + tuple(sizes)
        keep_nd = np.ones(sizes, dtype=bool)
        for p in alone:
            hit = vmap.grids.get((id(p),) + axes_tag) if isinstance(vmap, VarMap) else None
            if hit is not None and hit[0] is p:
                val = hit[1]
            else:
                val = np.asarray(compile_cached(p.body, vmap)({k: axes[k] for k in p.reads}),
                                 dtype=bool)
                if isinstance(vmap, VarMap):
                    vmap.grids[(id(p),) + axes_tag] = (p, val)
            keep_nd &= val
        keep = keep_nd.reshape(-1)
        grid = np.zeros((g, len(members)), dtype=np.int64)
        if members and keep.all():
            mesh = np.indices(sizes).reshape(len(members), -1).T
            for j in range(len(members)):
                grid[:, j] = mesh[:, j] + los[j]
        elif members:
            kept = np.unravel_index(np.nonzero(keep)[0], sizes)
            grid = np.stack([c + lo for c, lo in zip(kept, los)], axis=1).astype(np.int64)
        g = grid.shape[0]
        cells = {self.free[i][0]: grid[:, j] for j, i in enumerate(members)}
        pieces = rest
        ok = np.ones((u, g), dtype=bool)
        if u:
            # motion families ``pos = p & cmd = c -> pos' = q`` against every valuation at once
            pieces = equality_families(pieces, vmap, ctx, u, ok, body=cells)
        step = max(1, _BLOCK // max(g, 1))
        for p, sel in zip(pieces, guard_rows(pieces, vmap, ctx, u)):
            if sel is not None and not sel.size:
                continue
            fn = compile_cached(p.body, vmap)
            own = [k for k in p.reads if k not in cells]
            if not own:
                # the body reads free variables only: one row serves every context
                vec = truth(fn, {k: cells[k] for k in p.reads}, g)
                if sel is None:
                    ok &= vec[None, :]
                else:
                    ok[sel] &= vec[None, :]
                continue
            todo = np.arange(u) if sel is None else sel
            for lo in range(0, todo.shape[0], step):
                r = todo[lo:lo + step]
                a: dict[str, np.ndarray] = {k: ctx[k][r][:, None] for k in own}
                a.update({k: cells[k][None, :] for k in p.reads if k in cells})
                ok[r] &= np.broadcast_to(np.asarray(fn(a), dtype=bool), (r.shape[0], g))
        return _Group(members, rows, ok.sum(axis=1).astype(np.int64), grid=grid, ok=ok)

    def _sparse(self, pieces: list[Piece], vmap: dict[str, Variable], members: tuple[int, ...],
                ctx_keys: list[str], ctx: Mapping[str, np.ndarray], rows: np.ndarray,
                u: int) -> _Group:
        """Models by a clause join (:class:`mcsynth.engines.join.Join`), contexts in batches.

        The join binds one free variable at a time and drops partial rows as
        soon as a clause fails, so its work follows the number of models, not
        the size of the grid.  It is the same enumeration the explicit game
        construction uses for env moves; none of the solver's fixpoint code.
        """
        bind = [self.free[i][0] for i in members]
        domains: dict[str, tuple[int, int]] = {}
        for k in list(ctx_keys) + bind:
            d = vmap[k.rstrip("'")].domain
            domains[k] = (d.lo, d.size)
        # a join over the same pieces (another job of verify_all) is planned once:
        # its state between runs only tunes which partial checks it tries
        tag = (tuple(ctx_keys), tuple(bind)) + tuple(id(p) for p in pieces)
        hit = vmap.joins.get(tag) if isinstance(vmap, VarMap) else None
        if hit is not None and all(x is y for x, y in zip(hit[0], pieces)):
            join = hit[1]
        else:
            clauses = [Clause(p.body if p.guard is None else Op("->", (p.guard, p.body)))
                       for p in pieces]
            join = Join(clauses, ctx_keys, bind, domains, vmap, GameLimits(max_rows=_JOIN_ROWS))
            if isinstance(vmap, VarMap):
                vmap.joins[tag] = (list(pieces), join)
        counts: list[np.ndarray] = []
        parts: list[np.ndarray] = []
        lo, chunk = 0, u
        while lo < u:
            hi = min(u, lo + chunk)
            sub = {k: v[lo:hi] for k, v in ctx.items()}
            try:
                src, bound = join.run(sub, hi - lo)
            except JoinTooLarge as e:
                if hi - lo == 1:
                    names = ", ".join(bind)
                    raise McsynthError(f"verify: the assumptions allow more than {e.rows} joint "
                                       f"values of {names} in one state: too many to "
                                       "enumerate") from None
                chunk = max(1, (hi - lo) // 2)
                continue
            counts.append(np.bincount(src, minlength=hi - lo))
            vals = np.empty((src.shape[0], len(bind)), dtype=np.int64)
            for j, k in enumerate(bind):
                vals[:, j] = bound[k]
            parts.append(vals)
            lo = hi
        count = np.concatenate(counts).astype(np.int64) if counts else np.zeros(0, np.int64)
        ptr = np.zeros(u + 1, dtype=np.int64)
        np.cumsum(count, out=ptr[1:])
        allv = np.concatenate(parts) if parts else np.zeros((0, len(bind)), dtype=np.int64)
        return _Group(members, rows, count, ptr=ptr, vals=allv)

    def counts(self) -> np.ndarray:
        """Number of models of the conjunction for each context row (int64)."""
        total = np.ones(self.n, dtype=np.int64)
        for gr in self.groups:
            total *= gr.count[gr.rows]
        for i in self.unmentioned:
            total *= self.free[i][1].domain.size
        return total

    def models(self, row: int) -> Iterator[tuple[int, ...]]:
        """The models for one context row, as codes in ``free`` order (lazily)."""
        parts: list[tuple[tuple[int, ...], np.ndarray]] = []
        for gr in self.groups:
            parts.append((gr.free, gr.models_at(int(gr.rows[row]))))
        for i in self.unmentioned:
            codes = np.asarray(list(self.free[i][1].domain.codes()), dtype=np.int64)
            parts.append(((i,), codes.reshape(-1, 1)))
        width = len(self.free)
        for combo in itertools.product(*(range(p[1].shape[0]) for p in parts)):
            out = [0] * width
            for (idx, vals), r in zip(parts, combo):
                for j, i in enumerate(idx):
                    out[i] = int(vals[r, j])
            yield tuple(out)

"""Explicit game graphs of GR(1) specs: reachable states, env moves, sys answers.

A state is a full valuation ``(x, y)`` of the inputs and outputs, stored as
one ``int64`` mixed-radix code (inputs first, most significant first, so
``code = xcode * ysize + ycode``).  From a state the environment moves first
(``x'`` allowed by env_safety), then the system answers (``y'`` allowed by
sys_safety, seeing ``x'``: Mealy semantics).  :func:`build_game` enumerates
the part of this graph reachable from the initial states breadth-first, in
batches of states evaluated as numpy arrays, and keeps the intermediate
env-move layer explicitly, because the GR(1) controllable predecessor
quantifies over it (``forall x' exists y'``):

* ``mv_ptr``/``mv_x``: CSR from a state to its env moves (the code of ``x'``);
* ``ans_ptr``/``ans_to``: CSR from an env move to the states the system may
  answer with.

A state without env moves is a dead end of the environment (it cannot keep
its safety assumption); an env move without answers is a dead end of the
system.  The solver decides who wins there; the graph just records it.

Successor sets are never enumerated as the full product of next
valuations.  The safety sections are split into their top-level conjuncts,
each conjunct becomes (where its variables span a small enough grid) a
truth table over exactly the variables it reads, clauses on the same
variables share one table, and the primed variables are bound one at a
time: the table of (source, partial next assignment) rows is extended by
the values some completed table allows for the new variable -- an index
join, as a relational database would do it -- and filtered by every other
table or clause whose variables are now all bound.  Intermediate tables
thus stay close to the size of the final answer.  Clauses of the form
``guard -> consequence`` (the usual ``pos = n & cmd = c -> pos' = m``
families) are tabulated by evaluating the consequence only where the guard
holds.  Clauses that cannot be tabulated are checked as soon as their
variables are bound; clauses that list points (the ``exactly one of``
disjunctions of one-hot encodings, or ``!(x = 1 & y' = 2 & ...)``
exclusions) are checked by binary search on encoded tuples, allowed-point
lists already on partial rows (projected onto the bound variables); other
clauses still waiting for variables prune partial rows by Kleene
three-valued evaluation once a step has multiplied the rows.  Disjunctions
of literals over keys too wide to tabulate (the ``target = t & pos != t ->
target' = t`` families of a 400-cell robot) are checked as families: the
clauses of one shape sorted by the code of an anchor literal, so a row meets
only the clauses of its own anchor value; a family whose clauses each end in
``v' = c`` fixes ``v'`` on the rows where the rest of a clause fails, and
only the other rows expand.  The same join
enumerates the initial states (binding unprimed variables against the init
sections).  A batch whose join would exceed ``GameLimits.max_rows`` rows is
split; a single state that would is reported as too large for explicit
enumeration.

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

Small games are dominated by fixed costs, not by rows: a join over small
tables is kept between builds (:func:`shared_join`, keyed by its clauses,
variables and limits); a join whose clauses read at most ``2^11`` source
valuations is run once on all of them and then answers by lookup, as a
materialized view would; a BFS layer decodes and encodes its states as one
``(variables, n)`` radix matrix rather than a few numpy calls per variable.

A safety section whose keys span a small grid (at most :data:`DENSE_CELLS`
cells over the source keys it reads and all keys it binds: the integer-coded
grid worlds) is not planned at all: it is evaluated whole by broadcasting
(:mod:`mcsynth.engines.dense`) and answered from that table; when both
sections are, a BFS batch takes its moves and answers from state codes
through the two tables, a handful of gathers per layer.  One-hot encodings
(a Boolean per grid cell) have too many valuations for that, but their
``exactly one of`` clauses list the few next valuations allowed: every state
but the roots is a listed ``x'`` with a listed ``y'``, and the relations are
tabulated over those lists instead (:class:`_ListedMoves`), the roots over
the valuations the init sections list.

The game does not depend on which of these paths ran, nor on how the BFS
cut its layers into batches: a state's moves are kept in ascending ``x'``
code and a move's answers in ascending ``y'`` code, the roots in ascending
``(x, y)`` code, and ids go to states in order of first discovery.

State codes are ``x * ysize + y`` while that fits in 63 bits.  Holistic
specs with one-hot cell and sensor encodings exceed it (3 robots on 16
cells: 2^40 input times 2^25 output valuations) although few input
valuations are reachable; their states are coded ``xid * ysize + y`` with
``xid`` the discovery index of the input valuation (``Game.xtable``).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.engines.dense import (TooLarge, dense_table, listed_points, listed_table, literal,
                                   unit_values)
from mcsynth import limits as mcs_limits
from mcsynth.errors import McsynthError, SpecError, TimeoutExpired
from mcsynth.logic.ast import Formula, Name, Op, operands
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Game", "build_game", "split_conjuncts", "Join", "shared_join", "JoinTooLarge",
           "GameLimits",
           "compile3", "expand", "encode_cols", "decode_codes", "unique", "unique_inverse"]

Progress = Callable[[int, "int | None", str], None]


@dataclass(frozen=True)
class GameLimits:
    """Sizes that bound memory: tables, join rows per batch, dense id maps."""

    table_cells: int = 1 << 22      # largest truth table built for one clause group
    batch_rows: int = 1 << 21       # target number of answer rows per BFS batch
    dense_codes: int = 1 << 28      # state spaces up to this size use a dense id map
    max_rows: int = 1 << 24         # a join step needing more rows than this splits its batch
    full_space: int = 0             # state spaces up to this size are enumerated whole


def unique(a: np.ndarray) -> np.ndarray:
    """Sorted distinct values of a 1-D array (by sorting: ``numpy.unique`` may hash, slowly)."""
    b = np.sort(np.asarray(a).reshape(-1), kind="stable")
    if b.size < 2:
        return b
    return b[np.r_[True, b[1:] != b[:-1]]]


def unique_inverse(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(values, inverse, first_index)`` of a 1-D array, as ``numpy.unique`` would give."""
    a = np.asarray(a).reshape(-1)
    order = np.argsort(a, kind="stable")
    b = a[order]
    flag = np.ones(b.shape[0], dtype=bool)
    if b.size > 1:
        flag[1:] = b[1:] != b[:-1]
    ids = np.cumsum(flag) - 1
    inv = np.empty(a.shape[0], dtype=np.int64)
    inv[order] = ids
    return b[flag], inv, order[flag]


def split_conjuncts(f: Formula) -> list[Formula]:
    """The top-level conjuncts of ``f`` (nested ``&`` flattened)."""
    return operands(f, "&")


# implications reading more variables than this are split over their consequent
_SPLIT_KEYS = 6


def _join_conjuncts(f: Formula) -> list[Formula]:
    """Conjuncts for a join: also ``g -> (a & b)`` as ``(g -> a) & (g -> b)``.

    Each part reads fewer variables (``pos' = 5 -> (sl' <-> free_4') & ...`` becomes
    one small table per sensor), so a join binds and checks them one at a time.
    """
    out: list[Formula] = []
    for c in split_conjuncts(f):
        # a clause over few variables is one small table already: splitting it
        # would only add tables to build and check
        if isinstance(c, Op) and c.op == "->" and len(_support(c)) > _SPLIT_KEYS:
            parts = split_conjuncts(c.args[1])
            if len(parts) > 1:
                out.extend(p for b in parts for p in _join_conjuncts(Op("->", (c.args[0], b))))
                continue
        out.append(c)
    return out


@functools.lru_cache(maxsize=1 << 16)
def _support(f: Formula) -> tuple[str, ...]:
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


def _truth(val: Any, n: int) -> np.ndarray:
    arr = np.asarray(val, dtype=bool)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    return arr


class _Group:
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
                rp = _points(rest, self.vmap, domains)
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
                    sub &= _truth(compile_formula(rest, self.vmap)(a), cnt).reshape(sub.shape)
                continue
            if guard is not None and rest is not None:
                gkeys = _support(guard)
                if set(gkeys) < set(keys):
                    g = self._grid(gkeys, domains)
                    m = int(np.prod([domains[k][1] for k in gkeys]))
                    hot = np.nonzero(_truth(compile_formula(guard, self.vmap)(g), m))[0]
                    if hot.size == 0:
                        continue
                    others = [k for k in keys if k not in gkeys]
                    osub = self._grid(others, domains)
                    r = int(np.prod([domains[k][1] for k in others])) if others else 1
                    a = {k: np.repeat(v[hot], r) for k, v in g.items()}
                    for k, v in osub.items():
                        a[k] = np.tile(v, hot.size)
                    val = _truth(compile_formula(rest, self.vmap)(a), hot.size * r)
                    flat = np.zeros(hot.size * r, dtype=np.int64)
                    for k in keys:
                        flat = flat * domains[k][1] + (a[k] - domains[k][0])
                    table.reshape(-1)[flat[~val]] = False
                    continue
            full = self._grid(keys, domains)
            table &= _truth(compile_formula(f, self.vmap)(full), self.cells).reshape(shape)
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
            out &= _truth(fn(cols), n)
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
    ks = set(_support(f))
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


def _lazy3(f: Formula, bound: set[str], vmap: Mapping[str, Variable],
           domains: Mapping[str, tuple[int, int]], memo: "dict[Formula, Fast]") -> Eval3:
    """:func:`compile3` compiled on first use: most partial checks of a small join
    never run (they wait for :data:`_PARTIAL_ROWS` rows)."""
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


class _Points:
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
                domains: Mapping[str, tuple[int, int]]) -> "_Points":
        idx = [i for i, k in enumerate(self.keys) if k in bound]
        return _Points(tuple(self.keys[i] for i in idx), points[:, idx], domains, True)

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


def _points(f: Formula, vmap: Mapping[str, Variable], domains: Mapping[str, tuple[int, int]]
            ) -> tuple[tuple[str, ...], np.ndarray, bool] | None:
    """``(keys, points, allowed)`` when ``f`` is a point list (see :class:`_Points`)."""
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


def _lit_clause(f: Formula, vmap: Mapping[str, Variable],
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


class _Lits:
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


def _lit_families(found: Sequence[tuple[tuple[tuple[str, bool], ...], tuple[int, ...]]],
                  domains: Mapping[str, tuple[int, int]]) -> list[_Lits]:
    by_shape: dict[tuple[tuple[str, bool], ...], list[tuple[int, ...]]] = {}
    for shape, codes in found:
        by_shape.setdefault(shape, []).append(codes)
    return [_Lits(shape, np.array(rows, dtype=np.int64).reshape(len(rows), len(shape)), domains)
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
        pt = _points(f, vmap, domains)
    if pt is not None:
        pts = _Points(pt[0], pt[1], domains, pt[2])

        def fn(a: Mapping[str, np.ndarray], cache: dict[int, Any], pts: _Points = pts) -> Any:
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


# a partial check that kept every one of this many rows is not run again
_IDLE_ROWS = 1 << 20
_SHIFTS = np.arange(63, dtype=np.int64)
# three-valued checks wait until a step carries this many rows: on fewer, checking each
# waiting clause costs more than carrying the rows to the step that completes it
_PARTIAL_ROWS = 1 << 11
# a point-list clause with more allowed points than this is not a join step of its own
_POINT_STEP_MAX = 1 << 10
# a join reading at most this many source valuations answers from a table of all
# of them (at most _CTX_ROWS rows)
_CTX_SPACE = 1 << 11
_CTX_ROWS = 1 << 16
# untabulated disjunctions of literals are checked (and fix keys) as :class:`_Lits`
# families; False evaluates each clause on its own (tests compare the two)
LIT_FAMILIES = True


def _csr_lookup(ctx_keys: Sequence[str], domains: Mapping[str, tuple[int, int]], max_rows: int,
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
    _join_room(total, rows.shape[1] * rows.itemsize if rows.ndim > 1 else rows.itemsize, max_rows)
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
    index: "_Group | None"
    tables: list["_Group"]
    full_points: list["_Points"]
    full_fns: list[Fast]
    full_keys: set[str]
    part_points: list["_Points"]
    part_fns: list[tuple[Eval3, frozenset[str], frozenset[str]]]  # (fn, its keys, keys it reads)
    part_keys: set[str]
    cands: list["_Group"] = field(default_factory=list)   # every complete table (index too)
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

    full_lits: list["_Lits"] = field(default_factory=list)
    # families among full_lits that fix ``var`` on the rows where they fire
    force: list["_Lits"] = field(default_factory=list)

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

    def __init__(self, tables: Sequence[_Group]) -> None:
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
            for f in _join_conjuncts(c.formula):
                ks = _support(f)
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
        groups = [_Group(ks, fs, cs, domains, vmap, limits.table_cells)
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
        projected: dict[tuple[int, frozenset[str]], _Points] = {}
        # the scoring walks only the groups reading a key, and asks once per
        # (group, key) whether a formula there defines it
        touching: dict[str, list[_Group]] = {}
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

        def is_def(g: _Group, v: str) -> bool:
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
                    groups = _Points(tuple(ks[i] for i in old), pts[:, old], self.domains,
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
            index: _Group | None = None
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
                            define_keys, defining = frozenset(_support(rhs)), f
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
                        lc = _lit_clause(f, self.vmap, self.domains) \
                            if pt is None and LIT_FAMILIES else None
                        if lc is not None:
                            found_lits.append(lc)
                        elif pt is None:
                            full_fns.append(fast_compile(f, self.vmap, self.domains, self._memo))
                        elif pt[2]:
                            full_pts.setdefault((pt[0], True), []).append(pt[1])
                        else:
                            full_pts.setdefault((pt[0], False), []).append(pt[1])
            points: list[_Points] = []
            for (ks, allowed), arrs in full_pts.items():
                if allowed:
                    points.extend(_Points(ks, a, self.domains, True) for a in arrs)
                else:
                    points.append(_Points(ks, np.concatenate(arrs), self.domains, False))
            open_groups = [g for g in pending if set(g.keys) & bound]
            p_pts: list[_Points] = []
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
                            p3 = partial[ck] = _lazy3(f, set(seen), self.vmap, self.domains,
                                                      self._memo)
                        p_fns.append((p3, frozenset(g.keys), seen))
                    elif pt[2]:
                        pp = projected.get(ck)
                        if pp is None:
                            full_p = _Points(pt[0], pt[1], self.domains, True)
                            pp = projected[ck] = full_p.project(bound, pt[1], self.domains)
                        p_pts.append(pp)
            step = _Step(v, index, full_tab, points, full_fns, full_keys,
                         p_pts, p_fns, p_keys, tables, define, define_keys)
            step.full_lits = _lit_families(found_lits, self.domains)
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
                    bp = _Points(tuple(prev), pts[:, [ks.index(k) for k in prev]], self.domains,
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
            hit = self._pt_cache[id(f)] = (f, _points(f, self.vmap, self.domains))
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
        return _csr_lookup(self._ctx_keys, self.domains, self.max_rows, cols, n, ptr, rows)

    def _room(self, total: int) -> None:
        _join_room(total, len(self._col_of) * np.dtype(self.dtype).itemsize, self.max_rows)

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
                best: tuple[int, _Group, np.ndarray, np.ndarray, np.ndarray] | None = None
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
                newv = _truth(st.define(view(st.define_keys), {}), r).astype(np.int64)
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
                    keep &= _truth(fn(cur, cache), total)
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
            if grown > 4.0 and st.part_fns and total >= _PARTIAL_ROWS:
                # only clauses reading a key bound since the last check can have changed
                todo = [(p3, rd) for p3, ks, rd in st.part_fns
                        if ks & since and id(p3) not in self._idle]
                if todo:
                    cur = view(k for _, rd in todo for k in rd)
                    for p3, _ in todo:
                        hold = _truth(p3(cur)[0], total)
                        keep &= hold
                        self._note_partial(p3, total, hold)
                grown = 1.0
                since = set()
            if not keep.all():
                src = src[keep]
                mat = mat[keep]
                grown *= src.shape[0] / max(total, 1)
        return src, mat


def _join_room(total: int, width: int, max_rows: int) -> None:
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
        _join_room(total, 8, max_rows)
        return counts, self.codes[expand(self.ptr[idx], counts)]


class _DenseJoin:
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
        """The bound values of each row (for :meth:`run_matrix`; :class:`_DenseMoves`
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
        return _csr_lookup(self._ctx_keys, self.domains, self.max_rows, cols, n, self.ptr,
                           self.rows)


class _DenseMoves:
    """A batch's env moves and system answers straight from state codes, when both
    safety sections are :class:`_DenseJoin` tables (direct codes ``x * ysize + y``).

    The context code of a table row is a sum over its keys of (digit of the key in
    the state or x' code) x (its stride in the table): the part read from the state
    and the part read from ``x'`` are looked up in arrays over all state codes (or
    computed digit by digit, for large spaces) and all x' codes.
    """

    def __init__(self, env: _DenseJoin, sys: _DenseJoin, inputs: Sequence[Variable],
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


class _ListedMoves:
    """A batch's moves and answers from relation tables over listed valuations.

    One-hot encodings (a Boolean per grid cell, ``exactly one of`` them each
    step) have far too many valuations for :class:`_DenseJoin`, but their
    safety sections list the few next valuations allowed (the ``exactly one``
    clause is a point list over all of ``x'``, or of ``y'``), so every state
    but the roots is one of those ``x'`` times one of those ``y'``.  The env
    relation is then tabulated over (state, listed ``x'``) and the system's over
    (state, listed ``x'``, listed ``y'``), by broadcast evaluation, and the
    BFS gathers rows of those tables as :class:`_DenseMoves` does.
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


def _listed_roots(init: Sequence[Clause], inputs: Sequence[Variable],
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


def _listed_moves(spec: GR1Spec, roots: np.ndarray, domains: Mapping[str, tuple[int, int]],
                  vmap: Mapping[str, Variable], limit: int) -> _ListedMoves | None:
    """The :class:`_ListedMoves` of ``spec`` from the root codes ``roots``, or None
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
    ysize = _space(outputs)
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
    return _ListedMoves(states, cx, cy, env, sys, ysize)


def _small_bfs(moves: "_DenseMoves | _ListedMoves", space: int, roots: np.ndarray,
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
    if isinstance(moves, _ListedMoves):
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
    listed = isinstance(moves, _ListedMoves)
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
# by :func:`_small_bfs`
_SMALL_EDGES = 1 << 12
_SMALL_SPACE = 1 << 10
# state spaces up to this size have their tables' context codes precomputed
_DENSE_SPACE = 1 << 16
# sections whose table over the keys they read (and all bound keys) has at most
# this many cells are joined by :class:`_DenseJoin` (also bounded by
# ``GameLimits.table_cells``); 0: never (tests compare the two paths)
DENSE_CELLS = 1 << 16
# tables over listed valuations (:class:`_ListedMoves`) up to this many cells; 0: never
LISTED_CELLS = 1 << 16
# numpy arrays have at most 64 axes; broadcast evaluation gives each key one
_DENSE_KEYS = 48


def _dense_join(clauses: Sequence[Clause], fixed: Sequence[str], bind: Sequence[str],
                domains: Mapping[str, tuple[int, int]], vmap: Mapping[str, Variable],
                limits: GameLimits) -> "_DenseJoin | None":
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
    return _DenseJoin(ctx, table, bind, domains, limits)


# joins of small specs are kept for reuse, keyed by what defines them: the plan
# and tables cost more than the runs there (a gridworld game has a few dozen
# states), and synthesis builds the same sections again (reduced and full games,
# unrealizable cores, portfolios)
_SHARED: "dict[tuple[Any, ...], Join | _DenseJoin]" = {}
_SHARED_MAX = 64
_SHARED_CELLS = 1 << 16


def shared_join(clauses: Sequence[Clause], fixed: Iterable[str], bind: Sequence[str],
                variables: Sequence[Variable], limits: GameLimits) -> "Join | _DenseJoin":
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


def _definition(f: Formula, k: str) -> Formula | None:
    """``g`` when ``f`` is ``k <-> g`` (either side) and ``g`` does not read ``k``."""
    if not (isinstance(f, Op) and f.op == "<->" and len(f.args) == 2):
        return None
    for a, b in (f.args, f.args[::-1]):
        if isinstance(a, Name) and key(a.name, a.primed) == k and k not in _support(b):
            return b
    return None


def _merge_subsets(groups: list[_Group]) -> list[_Group]:
    """Fold a tabulated group into a tabulated group over a superset of its keys."""
    groups = sorted(groups, key=lambda g: -len(g.keys))
    out: list[_Group] = []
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


@dataclass(frozen=True, eq=False)
class Game:
    """The reachable explicit game graph of a spec (see module docstring)."""

    spec: GR1Spec
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    codes: np.ndarray       # (n,) int64 state codes, in discovery (BFS) order
    mv_ptr: np.ndarray      # (n+1,) env moves of each state
    mv_x: np.ndarray        # (m,) code of x' of each env move
    ans_ptr: np.ndarray     # (m+1,) answers of each env move
    ans_to: np.ndarray      # (e,) successor state ids
    roots: np.ndarray       # ids of the states satisfying env_init & sys_init
    env_init_x: np.ndarray  # sorted x codes of the input projection of env_init
    stats: dict[str, Any] = field(default_factory=dict)
    # x codes by x id when state codes are ``xid * ysize + ycode`` (the full
    # ``xcode * ysize + ycode`` would overflow int64); None: codes are direct
    xtable: np.ndarray | None = None

    @property
    def n_states(self) -> int:
        return int(self.codes.shape[0])

    @property
    def n_moves(self) -> int:
        return int(self.mv_x.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.ans_to.shape[0])

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs

    @property
    def ysize(self) -> int:
        return _space(self.outputs)

    @property
    def xsize(self) -> int:
        return _space(self.inputs)

    def decode(self, ids: np.ndarray, primed: bool = False) -> dict[str, np.ndarray]:
        """Columns of encoded values (``x`` or ``x'`` keys) of the states ``ids``."""
        if self.xtable is None:
            return decode_codes(self.variables, self.codes[ids], primed)
        codes = self.codes[ids]
        ysize = self.ysize
        out = decode_codes(self.inputs, self.xtable[codes // ysize], primed)
        out.update(decode_codes(self.outputs, codes % ysize, primed))
        return out

    def state_matrix(self, ids: np.ndarray) -> np.ndarray:
        cols = self.decode(ids)
        out = np.empty((len(ids), len(self.variables)), dtype=np.int64)
        for i, v in enumerate(self.variables):
            out[:, i] = cols[v.name]
        return out

    def mask(self, formula: Formula) -> np.ndarray:
        """Truth of a state formula (no primes) on every state."""
        vmap = {v.name: v for v in self.variables}
        n = self.n_states
        out = np.empty(n, dtype=bool)
        fn = compile_formula(formula, vmap)
        step = 1 << 20
        for a in range(0, n, step):
            ids = np.arange(a, min(n, a + step), dtype=np.int64)
            out[a:a + len(ids)] = _truth(fn(self.decode(ids)), len(ids))
        return out

    def move_src(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.mv_ptr))

    def edge_move(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_moves, dtype=np.int64), np.diff(self.ans_ptr))

    def root_x(self) -> np.ndarray:
        """The x codes (input valuations) of the initial states."""
        xs = self.codes[self.roots] // self.ysize
        return xs if self.xtable is None else self.xtable[xs]


def _space(vs: Sequence[Variable]) -> int:
    s = 1
    for v in vs:
        s *= v.domain.size
    return s


def encode_cols(variables: Sequence[Variable], cols: Mapping[str, np.ndarray],
                primed: bool = False) -> np.ndarray:
    code: np.ndarray | int = 0
    for v in variables:
        code = code * v.domain.size + (cols[key(v.name, primed)] - v.domain.lo)
    return np.asarray(code, dtype=np.int64)


def decode_codes(variables: Sequence[Variable], codes: np.ndarray,
                 primed: bool = False) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    rest = np.asarray(codes, dtype=np.int64)
    for v in reversed(variables):
        s = v.domain.size
        out[key(v.name, primed)] = rest % s + v.domain.lo
        rest = rest // s
    return out


# radix matrices up to this many cells are encoded in one vectorized pass
_RADIX_CELLS = 1 << 15


class _Radix:
    """Mixed-radix codes of a variable list, encoded and decoded for all at once.

    Rows of a ``(variables, n)`` matrix, not one dict entry per variable: a
    gridworld with 42 Boolean cells would otherwise spend a few numpy calls
    per variable per BFS layer on arrays of a few dozen states.
    """

    def __init__(self, variables: Sequence[Variable]) -> None:
        self.lo = np.array([v.domain.lo for v in variables], dtype=np.int64)[:, None]
        sizes = [v.domain.size for v in variables]
        # the weights in Python integers first: a product past int64 is refused, not wrapped
        weights = [1] * len(sizes)
        for i in range(len(sizes) - 2, -1, -1):
            weights[i] = weights[i + 1] * sizes[i + 1]
        if weights and weights[0] * sizes[0] >= _CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine encodes states in 64 bits; these {len(sizes)} variables "
                f"have 2^{(weights[0] * sizes[0]).bit_length() - 1} valuations or more "
                f"(try --engine bdd or auto)")
        self.size = np.array(sizes, dtype=np.int64)[:, None]
        self.w = np.array(weights, dtype=np.int64)[:, None]

    def decode(self, codes: np.ndarray) -> np.ndarray:
        return np.asarray(codes // self.w % self.size + self.lo)

    def encode(self, rows: np.ndarray) -> np.ndarray:
        if rows.size <= _RADIX_CELLS:
            return np.asarray(((rows - self.lo) * self.w).sum(axis=0), dtype=np.int64)
        # many rows: Horner's rule row by row, without (variables, n) temporaries
        code = np.zeros(rows.shape[1], dtype=np.int64)
        for i in range(rows.shape[0]):
            if i:
                code *= self.size[i, 0]
            code += rows[i]
        code -= int((self.lo[:, 0] * self.w[:, 0]).sum())
        return code


# dense id tables up to this many codes are made at once; larger ones once this many
# states (or codes to look up) are known
_DENSE_SMALL = 1 << 20
_DENSE_AFTER = 1 << 14


class _IdMap:
    """State code -> id: a dense array for small spaces, a sorted index otherwise."""

    def __init__(self, space: int, dense_limit: int) -> None:
        self.space = space
        # a large dense table starts sorted: a game of a few hundred states spread
        # over 2^25 codes would touch a fresh page per state; it turns dense once
        # enough states are known for the table to pay
        self.dense_later = _DENSE_SMALL < space <= dense_limit
        self.dense = space <= min(dense_limit, _DENSE_SMALL)
        self.n = 0
        self.skeys = np.zeros(0, dtype=np.int64)
        self.svals = np.zeros(0, dtype=np.int64)
        if self.dense:
            self._make_dense()

    def _make_dense(self) -> None:
        # id + 1, 0 = unseen: np.zeros maps lazily zeroed pages, so only the
        # pages the reachable codes touch cost memory
        space = self.space
        self.ids = np.zeros(space, dtype=np.int64 if space >= 1 << 31 else np.int32)
        if self.skeys.size:
            self.ids[self.skeys] = self.svals + 1
        self.skeys = self.svals = np.zeros(0, dtype=np.int64)
        self.dense = True

    def lookup_or_add(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids of ``codes``; new codes get fresh ids.  Returns (ids, new_codes)."""
        if not self.dense and self.dense_later and self.n + codes.shape[0] >= _DENSE_AFTER:
            self._make_dense()
        if self.dense:
            table = self.ids
            raw = table[codes]
            newpos = (raw == 0).nonzero()[0]
            if newpos.size == 0:
                ids = raw.astype(np.int64)
                ids -= 1
                return ids, codes[:0]
            nc = codes[newpos]
            # deduplicate the new codes through the table itself (no sort): each code
            # keeps the least (negative) mark of its occurrences, its first one reads
            # it back; ids go to new codes in order of first occurrence, so the ids
            # do not depend on how the BFS cuts its layers into batches
            mark = np.arange(-nc.shape[0], 0, dtype=table.dtype)
            np.minimum.at(table, nc, mark)
            uniq = nc[table[nc] == mark]
            k = uniq.shape[0]
            table[uniq] = np.arange(self.n + 1, self.n + k + 1, dtype=table.dtype)
            self.n += k
            raw[newpos] = table[nc]
            ids = raw.astype(np.int64)
            ids -= 1
            return ids, uniq
        uniq, inv, first = unique_inverse(codes)
        pos = np.searchsorted(self.skeys, uniq)
        pos_c = np.minimum(pos, max(self.skeys.shape[0] - 1, 0))
        found = (self.skeys.shape[0] > 0) & (self.skeys[pos_c] == uniq) if self.skeys.size else \
            np.zeros(uniq.shape[0], dtype=bool)
        uid = np.where(found, self.svals[pos_c] if self.skeys.size else 0, -1).astype(np.int64)
        new = ~found
        k = int(new.sum())
        if k == 0:
            return uid[inv], uniq[:0]
        # ids in order of first occurrence, as in the dense table
        fresh = np.flatnonzero(new)
        fresh = fresh[np.argsort(first[fresh], kind="stable")]
        uid[fresh] = np.arange(self.n, self.n + k, dtype=np.int64)
        self.n += k
        allk = np.concatenate([self.skeys, uniq[new]])
        allv = np.concatenate([self.svals, uid[new]])
        order = np.argsort(allk, kind="stable")
        self.skeys, self.svals = allk[order], allv[order]
        return uid[inv], uniq[fresh]


# state codes above this would risk int64 overflow in ``x * ysize + y`` arithmetic
_CODE_LIMIT = 1 << 62


class _StateCodec:
    """State codes ``x * ysize + y``, with x replaced by a dense x id when that overflows.

    Holistic specs carry wide input encodings (one-hot ``free_i`` cells,
    four sensors per robot): 3 robots on 16 cells give 2^40 input values and
    2^25 output values, a product beyond int64, although only a few thousand
    input valuations are ever reachable.  Numbering the input valuations in
    discovery order keeps every state code exact.
    """

    def __init__(self, xsize: int, ysize: int) -> None:
        if xsize >= _CODE_LIMIT or ysize >= _CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine encodes inputs and outputs in 64 bits; this spec has "
                f"{xsize} input and {ysize} output valuations (try --engine bdd)")
        self.ysize = ysize
        self.mapped = xsize * ysize >= _CODE_LIMIT
        self.xmap = _IdMap(xsize, 0) if self.mapped else None
        self.xt = np.zeros(0, dtype=np.int64)   # x codes by x id

    def encode(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.xmap is None:
            return np.asarray(x * self.ysize + y, dtype=np.int64)
        xid, new = self.xmap.lookup_or_add(np.asarray(x, dtype=np.int64))
        if new.size:
            self.xt = np.concatenate([self.xt, new])
        if self.xmap.n * self.ysize >= _CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine reached {self.xmap.n} input valuations of "
                f"{self.ysize} output valuations each: too many for 64-bit state codes")
        return xid * self.ysize + y

    def xtable(self) -> np.ndarray | None:
        return None if self.xmap is None else self.xt

    def decode_rows(self, xr: _Radix, yr: _Radix, vr: _Radix, codes: np.ndarray
                    ) -> np.ndarray:
        """The ``(variables, n)`` value matrix of state codes (inputs first)."""
        if self.xmap is None:
            return vr.decode(codes)
        return np.concatenate([xr.decode(self.xt[codes // self.ysize]),
                               yr.decode(codes % self.ysize)])

    def decode(self, variables: Sequence[Variable], ninputs: int,
               codes: np.ndarray) -> dict[str, np.ndarray]:
        if self.xmap is None:
            return decode_codes(variables, codes)
        out = decode_codes(variables[:ninputs], self.xt[codes // self.ysize])
        out.update(decode_codes(variables[ninputs:], codes % self.ysize))
        return out


def _canonical(major: np.ndarray, minor: np.ndarray) -> np.ndarray | None:
    """The order sorting distinct ``(major, minor)`` pairs of non-negative codes;
    None when they are sorted."""
    if major.shape[0] < 2:
        return None
    span = int(minor.max()) + 1
    if int(major.max()) < (1 << 62) // span:
        # one int64 key: np.lexsort costs 20x a stable argsort of it on 2M rows
        k = major * span
        k += minor
        if not bool((k[1:] < k[:-1]).any()):
            return None
        return np.argsort(k, kind="stable")
    if not bool(np.any((major[1:] < major[:-1])
                       | ((major[1:] == major[:-1]) & (minor[1:] < minor[:-1])))):
        return None
    return np.lexsort((minor, major))


def build_game(spec: GR1Spec, *, init_roots: str = "both", timeout: float | None = None,
               progress: Progress | None = None, limits: GameLimits | None = None,
               deadline: float | None = None) -> Game:
    """Enumerate the reachable game graph of ``spec``.

    ``init_roots`` chooses the initial states the search starts from:
    ``both`` (env_init & sys_init), ``env`` (env_init only), ``sys``
    (sys_init only) or ``all`` (every valuation).  Raises
    :class:`TimeoutExpired` past ``timeout`` seconds (or the absolute
    ``deadline`` of :func:`time.perf_counter`).
    """
    limits = limits or GameLimits()
    t0 = time.perf_counter()
    if deadline is None and timeout is not None:
        deadline = t0 + timeout

    def check() -> None:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("game construction did not finish within the timeout")
        mcs_limits.check("game construction")

    inputs, outputs = spec.inputs, spec.outputs
    variables = inputs + outputs
    if not variables:
        raise McsynthError("the spec declares no variables")
    vmap = {v.name: v for v in variables}
    domains: dict[str, tuple[int, int]] = {}
    for v in variables:
        domains[v.name] = (v.domain.lo, v.domain.size)
        domains[key(v.name, True)] = (v.domain.lo, v.domain.size)
    cur = [v.name for v in variables]
    xp = [key(v.name, True) for v in inputs]
    yp = [key(v.name, True) for v in outputs]
    xsize, ysize = _space(inputs), _space(outputs)
    space = xsize * ysize

    codec = _StateCodec(xsize, ysize)
    full = not codec.mapped and space <= limits.full_space
    small = min(DENSE_CELLS, limits.table_cells)
    few = min(LISTED_CELLS, limits.table_cells)

    # initial states
    if init_roots == "both":
        init_clauses = tuple(spec.env_init) + tuple(spec.sys_init)
    elif init_roots == "env":
        init_clauses = tuple(spec.env_init)
    elif init_roots == "sys":
        init_clauses = tuple(spec.sys_init)
    else:
        init_clauses = ()
    listed_roots = _listed_roots(init_clauses, inputs, outputs, domains, vmap, few) \
        if few and not codec.mapped else None
    if listed_roots is not None:
        rx, ry = listed_roots
        root_codes = codec.encode(rx, ry)
    else:
        root_join = shared_join(init_clauses, (), cur, variables, limits)
        _, rcols = root_join.run({}, 1)
        nroot = len(rcols[cur[0]])
        rx = encode_cols(inputs, rcols) if inputs else np.zeros(nroot, dtype=np.int64)
        ry = encode_cols(outputs, rcols) if outputs else np.zeros(nroot, dtype=np.int64)
        # roots in ascending (x, y) code, whatever order the join found them in
        order = _canonical(rx, ry)
        if order is not None:
            rx, ry = rx[order], ry[order]
        root_codes = codec.encode(rx, ry)

    # the safety sections: dense tables (small domains), tables over listed
    # valuations (one-hot encodings), or planned joins
    env_join = shared_join(spec.env_safety, cur, xp, variables, limits)
    sys_join: Join | _DenseJoin | None = None
    moves: _DenseMoves | _ListedMoves | None = None
    if isinstance(env_join, _DenseJoin) and ysize <= small:
        sys_join = shared_join(spec.sys_safety, cur + xp, yp, variables, limits)
        if isinstance(sys_join, _DenseJoin) and not codec.mapped and not full:
            moves = _DenseMoves(env_join, sys_join, inputs, outputs, domains)
    elif few and not codec.mapped and not full:
        moves = _listed_moves(spec, root_codes, domains, vmap, few)
    if moves is None and sys_join is None:
        sys_join = shared_join(spec.sys_safety, cur + xp, yp, variables, limits)
    env_xcols = env_join.columns(xp)
    sys_ycols = sys_join.columns(yp) if sys_join is not None else []
    # the input projection of env_init (outputs it reads are bound too, then dropped)
    in_names = [v.name for v in inputs]
    env_keys = sorted({k for c in spec.env_init for k in _support(c.formula)} - set(in_names))
    ex_join = shared_join(spec.env_init, (), in_names + env_keys, variables, limits)
    esrc, ecols = ex_join.run({}, 1)
    if inputs:
        env_x = unique(encode_cols(inputs, ecols))
    else:
        env_x = np.zeros(1 if esrc.shape[0] else 0, dtype=np.int64)

    check()
    searched = _small_bfs(moves, space, root_codes, limits.max_rows) \
        if moves is not None and not full else None
    codes_parts: list[np.ndarray]
    mv_counts: list[np.ndarray]
    mv_x_parts: list[np.ndarray]
    ans_counts: list[np.ndarray]
    ans_parts: list[np.ndarray]
    all_codes: np.ndarray
    roots: np.ndarray
    if searched is not None:
        all_codes, mv_c, mx_all, ans_c, ans_all, roots = searched
        codes_parts, mv_counts, mv_x_parts = [all_codes], [mv_c], [mx_all]
        ans_counts, ans_parts = [ans_c], [ans_all]
        n = int(all_codes.shape[0])
        dense_index = True
    else:
        xr, yr = _Radix(inputs), _Radix(outputs)
        # whole-state codes only when they fit: mapped codes decode inputs and outputs apart
        vr = xr if codec.mapped else _Radix(variables)
        idmap = _IdMap(space, 0 if codec.mapped else limits.dense_codes)
        # a small state space is enumerated whole, in a few large batches, then cut down
        # to its reachable part: cheaper than many tiny BFS layers
        if full:
            idmap.lookup_or_add(np.arange(space, dtype=np.int64))
        root_ids, root_new = idmap.lookup_or_add(root_codes)
        # codes in id order: ids are handed out in the order lookup_or_add returns them
        codes_parts = [np.arange(space, dtype=np.int64) if full else root_new]
        roots = unique(root_ids)
        mv_counts, mv_x_parts, ans_counts, ans_parts = [], [], [], []
        done = 0
        all_codes = codes_parts[0]
        answers_so_far = 0
        cap = float(limits.batch_rows)

        def join_batch(codes: np.ndarray, b: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """One batch's moves and answers by the clause joins (raises JoinTooLarge)."""
            vals = codec.decode_rows(xr, yr, vr, codes)
            cols = dict(zip(cur, vals))
            msrc, emat = env_join.run_matrix(cols, b)
            xrows = np.ascontiguousarray(emat[:, env_xcols].T, dtype=np.int64)
            mx = xr.encode(xrows) if inputs else np.zeros(msrc.shape[0], dtype=np.int64)
            # a state's moves in ascending x' code: the game does not depend on the
            # order a join plan binds the keys in (nor on which join ran)
            perm = _canonical(msrc, mx)
            if perm is not None:
                msrc, mx, xrows = msrc[perm], mx[perm], xrows[:, perm]
            # take, not vals[:, msrc]: that result is Fortran-ordered, its rows strided
            mfix = dict(zip(cur, np.take(vals, msrc, axis=1)))
            mfix.update(zip(xp, xrows))
            assert sys_join is not None
            asrc, smat = sys_join.run_matrix(mfix, msrc.shape[0])
            # moves: (state, x') rows; sorted by state since the join preserves source order
            nmv = np.bincount(msrc, minlength=b)
            nans = np.bincount(asrc, minlength=msrc.shape[0])
            ay = yr.encode(smat[:, sys_ycols].T) if outputs else np.zeros(asrc.shape[0],
                                                                          dtype=np.int64)
            perm = _canonical(asrc, ay)
            if perm is not None:
                asrc, ay = asrc[perm], ay[perm]
            return nmv, mx, nans, codec.encode(mx[asrc], ay)

        def record(nmv: np.ndarray, mx: np.ndarray, nans: np.ndarray, succ: np.ndarray) -> int:
            """Keep one batch's moves and answers (successor codes); its answer count."""
            succ_ids, new_codes = idmap.lookup_or_add(succ)
            if new_codes.size:
                codes_parts.append(new_codes)
            mv_counts.append(nmv)
            mv_x_parts.append(mx)
            ans_counts.append(nans)
            ans_parts.append(succ_ids)
            return int(succ_ids.shape[0])

        while done < idmap.n:
            check()
            if all_codes.shape[0] < idmap.n:
                all_codes = np.concatenate(codes_parts)
                codes_parts = [all_codes]
            # pick a batch whose answer table should stay near ``batch_rows``
            avg = answers_so_far / done if done else 8.0
            b = int(max(1, min(idmap.n - done, cap / max(avg, 1.0))))
            try:
                if moves is not None:
                    nmv, mx, nans, succ = moves.batch(all_codes[done:done + b], limits.max_rows)
                else:
                    nmv, mx, nans, succ = join_batch(all_codes[done:done + b], b)
            except JoinTooLarge as e:
                if b == 1:
                    raise mcs_limits.LimitExceeded(
                        f"the explicit engine would need {e.rows} intermediate rows for the moves "
                        f"of one state: the spec is too large for explicit enumeration "
                        f"(try --engine bdd)") from None
                cap = max(1.0, (b // 2) * max(avg, 1.0))
                continue
            answers_so_far += record(nmv, mx, nans, succ)
            done += b
            if progress is not None:
                progress(done, idmap.n, "game states")
        n = idmap.n
        dense_index = idmap.dense
    all_codes = np.concatenate(codes_parts) if len(codes_parts) > 1 else all_codes
    mv_ptr = np.zeros(n + 1, dtype=np.int64)
    if mv_counts:
        np.cumsum(np.concatenate(mv_counts), out=mv_ptr[1:])
    mv_x = np.concatenate(mv_x_parts) if mv_x_parts else np.zeros(0, dtype=np.int64)
    m = mv_x.shape[0]
    ans_ptr = np.zeros(m + 1, dtype=np.int64)
    if ans_counts:
        np.cumsum(np.concatenate(ans_counts), out=ans_ptr[1:])
    ans_to = np.concatenate(ans_parts) if ans_parts else np.zeros(0, dtype=np.int64)
    if full:
        keep = _reachable(roots, mv_ptr, ans_ptr, ans_to, n)
        all_codes, mv_ptr, mv_x, ans_ptr, ans_to, roots = _subgraph(
            keep, all_codes, mv_ptr, mv_x, ans_ptr, ans_to, roots)
        n = int(all_codes.shape[0])
        m = int(mv_x.shape[0])
    t1 = time.perf_counter()
    stats: dict[str, Any] = {
        "states": n, "env_moves": int(m), "edges": int(ans_to.shape[0]),
        "construction_seconds": t1 - t0,
        "construction_states_per_second": n / max(t1 - t0, 1e-9),
        "initial_states": int(roots.shape[0]),
        "dense_index": dense_index,
        # how the moves were found: dense tables, listed valuations, or joins
        "tables": "dense" if isinstance(moves, _DenseMoves) else
                  "listed" if moves is not None else "join",
    }
    if codec.xmap is not None:
        stats["input_valuations"] = codec.xmap.n
    return Game(spec, inputs, outputs, all_codes[:n], mv_ptr, mv_x, ans_ptr, ans_to,
                roots, env_x, stats, codec.xtable())


def expand(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + c) for s, c in zip(starts, counts)])``, vectorized."""
    total = int(counts.sum())
    first = np.cumsum(counts) - counts
    return np.repeat(starts, counts) + (np.arange(total, dtype=np.int64)
                                        - np.repeat(first, counts))


def _reachable(roots: np.ndarray, mv_ptr: np.ndarray, ans_ptr: np.ndarray,
               ans_to: np.ndarray, n: int) -> np.ndarray:
    seen = np.zeros(n, dtype=bool)
    seen[roots] = True
    frontier = unique(roots)
    while frontier.size:
        mv = expand(mv_ptr[frontier], mv_ptr[frontier + 1] - mv_ptr[frontier])
        e = expand(ans_ptr[mv], ans_ptr[mv + 1] - ans_ptr[mv])
        t = unique(ans_to[e])
        frontier = t[~seen[t]]
        seen[frontier] = True
    return seen


def _subgraph(keep: np.ndarray, codes: np.ndarray, mv_ptr: np.ndarray, mv_x: np.ndarray,
              ans_ptr: np.ndarray, ans_to: np.ndarray, roots: np.ndarray
              ) -> tuple[np.ndarray, ...]:
    new_id = np.cumsum(keep) - 1
    states = np.flatnonzero(keep)
    mc = mv_ptr[states + 1] - mv_ptr[states]
    mv = expand(mv_ptr[states], mc)
    new_mv_ptr = np.zeros(states.shape[0] + 1, dtype=np.int64)
    np.cumsum(mc, out=new_mv_ptr[1:])
    ac = ans_ptr[mv + 1] - ans_ptr[mv]
    e = expand(ans_ptr[mv], ac)
    new_ans_ptr = np.zeros(mv.shape[0] + 1, dtype=np.int64)
    np.cumsum(ac, out=new_ans_ptr[1:])
    return (codes[states], new_mv_ptr, mv_x[mv], new_ans_ptr, new_id[ans_to[e]],
            new_id[roots])



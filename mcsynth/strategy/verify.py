"""Independent model checking of a Mealy strategy against its GR(1) spec.

:func:`verify` checks the closed loop of a :class:`~mcsynth.strategy.mealy.Mealy`
machine with every environment the spec's assumptions allow, using nothing
of the solver that produced the machine:

1. *init* -- the initial nodes cover the initial valuations the chosen
   :class:`~mcsynth.engines.base.InitSemantics` quantifies universally (every
   env_init input valuation for ``ALL_ENV_EXIST_SYS_INIT``; every full
   valuation of env_init & sys_init for ``ALL_INIT`` and ``ROBOTICS``; for
   ``ONE_SIDE_INIT``, as gr1c defines it, every full valuation of a nonempty
   env_init (or of ``True`` when both are empty), while a nonempty sys_init
   is existential: at least one initial node), and every initial node a run
   may start from satisfies sys_init;
2. *safety / deadlock / nondeterminism* -- from every reachable node, every
   environment move that env_safety allows has exactly one successor (at
   least one when ``deterministic=False``), and every such transition
   satisfies sys_safety.  Edges are evaluated all at once with
   :func:`~mcsynth.logic.evaluate.compile_formula`; the number of allowed
   moves per node is counted by a clause join: the primed inputs are split
   into groups that no env_safety clause connects, each group's valuations
   are enumerated once against the distinct current values its clauses read,
   and the counts multiply.  Both are *guard-aware*: a clause ``G -> H`` whose
   guard reads only known values is evaluated only where ``G`` holds
   (guards ``x = c & y = d`` are matched by a sorted join), so a family of
   thousands of motion clauses costs about one clause per state; unguarded
   clauses over primed inputs alone (``s' <-> f(pos')``) prune a group's
   valuations once for every state.  A group whose grid times its distinct
   contexts is too large (the one-hot ``free_i`` cells and sensors of a
   holistic multi-robot spec tie 2^32 input valuations to a few positions)
   is enumerated instead by the clause join of game construction
   (:class:`mcsynth.engines.join.Join`, binding one variable at a time and
   dropping partial rows as soon as a clause fails), which costs about the
   number of admissible moves; it shares no code with the solver's
   fixpoint.  Only when a node has fewer distinct successors than allowed
   moves are the moves enumerated, to name one;
3. *liveness* -- no reachable fair cycle violates the GR(1) implication: for
   each system goal ``J_j``, the graph restricted to nodes outside ``J_j`` has
   no non-trivial strongly connected component that meets every env justice
   (the emptiness check of a generalized Büchi automaton by SCC
   decomposition, as in Emerson--Lei 1987 and the fair-cycle detection of
   Clarke, Grumberg and Peled, *Model Checking*, ch. 6).  When the
   machine's reach annotation (``rgrad``) never rises along those edges --
   checked, not trusted -- every cycle keeps one rank, and the components
   are computed over the rank-keeping edges alone (:func:`_cycle_edges`).

A failure comes with a counterexample: a finite trace (safety, deadlock,
init) or a lasso whose suffix from ``loop`` repeats forever (liveness).
:func:`replay` re-evaluates such a trace from its valuations alone, so tests
and callers can confirm that it really shows what it claims.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Literal, Mapping, Sequence

import numpy as np

from mcsynth import limits
from mcsynth.engines.base import InitSemantics
from mcsynth.engines.arrays import unique
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join, JoinTooLarge
from mcsynth.errors import McsynthError
from mcsynth.graphs import edge_index, scc_labels
from mcsynth.logic.ast import Const, Formula, Name, Op, conj
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy, input_codes

__all__ = ["verify", "verify_all", "VerifyResult", "FailureKind", "Value", "replay", "ALL_ENV_EXIST_SYS_INIT"]

ALL_ENV_EXIST_SYS_INIT = InitSemantics.ALL_ENV_EXIST_SYS_INIT

FailureKind = Literal["init", "safety", "deadlock", "liveness", "nondeterminism"]
Value = bool | int | str

# cells of one vectorized evaluation block (rows x grid), to bound memory
_BLOCK = 1 << 21
# a clause group whose own valuations exceed this is never enumerated densely
_GRID_LIMIT = 1 << 24
# a group whose valuations times distinct contexts exceed this is joined, not gridded
_DENSE_CELLS = float(1 << 22)
# rows one batch of the sparse clause join may hold
_JOIN_ROWS = 1 << 23


@dataclass(frozen=True)
class VerifyResult:
    """The verdict of :func:`verify`.

    ``trace`` lists valuations (variable name -> user-level value), step by
    step; ``nodes`` the Mealy node of each step (-1 for a state the machine
    lacks, e.g. an uncovered initial input).  For ``liveness``, ``loop`` is
    the index where the repeating part starts: the step after the last one
    is ``trace[loop]``.  For ``deadlock`` the last valuation holds only the
    inputs of the environment move that has no answer.
    """

    ok: bool
    kind: FailureKind | None = None
    clause: Clause | None = None
    trace: tuple[dict[str, Value], ...] = ()
    loop: int | None = None
    nodes: tuple[int, ...] = ()
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict, compare=False)

    def __bool__(self) -> bool:
        return self.ok


# ---------------------------------------------------------------------------
# evaluation helpers


def _vars_by_name(spec: GR1Spec) -> "_VarMap":
    return _VarMap({v.name: v for v in spec.variables})


def _truth(fn: Callable[[Mapping[str, Any]], Any], a: Mapping[str, Any], n: int) -> np.ndarray:
    out = np.asarray(fn(a)).astype(bool, copy=False)
    if out.shape != (n,):
        out = np.broadcast_to(out, (n,)).copy()
    return out


def _clause_masks(clauses: Sequence[Clause], vmap: dict[str, Variable],
                  a: Mapping[str, Any], n: int) -> list[np.ndarray]:
    return [_truth(_compile(c.formula, vmap), a, n) for c in clauses]


def _all(masks: list[np.ndarray], n: int) -> np.ndarray:
    out = np.ones(n, dtype=bool)
    for m in masks:
        out &= m
    return out


def _state_assignment(variables: Sequence[Variable], state: np.ndarray,
                      rows: np.ndarray | None = None,
                      primed: bool = False) -> dict[str, np.ndarray]:
    # one contiguous array per column: numpy passes over strided columns are slower
    if rows is None:
        return {key(v.name, primed): np.ascontiguousarray(state[:, i])
                for i, v in enumerate(variables)}
    return {key(v.name, primed): state[rows, i] for i, v in enumerate(variables)}


class _Columns(dict[str, np.ndarray]):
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


class _VarMap(dict[str, Variable]):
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
        # tables by their pieces' ids: reused when one _VarMap serves several
        # checks of specs whose clauses are the same objects (verify_all)
        self.pieces: dict[tuple[int, Any], tuple[Formula, list[_Piece]]] = {}
        self.tables: dict[tuple[Any, ...], tuple[list[_Piece], np.ndarray]] = {}
        self.joins: dict[tuple[Any, ...], tuple[list[_Piece], Join]] = {}
        self.grids: dict[tuple[Any, ...], tuple[_Piece, np.ndarray]] = {}

    def code(self, a: Mapping[str, Any], ks: tuple[str, ...], los: tuple[int, ...],
             strides: tuple[int, ...]) -> Any:
        if isinstance(a, _Columns) and all(k in a.source for k in ks):
            return a.code(ks, los, strides)
        cols = [a[k] for k in ks]
        if not all(isinstance(c, np.ndarray) and c.size >= _CODE_CACHE_ROWS for c in cols):
            return _code(a, ks, los, strides)
        tag = (strides, los) + tuple(id(c) for c in cols)
        hit = self.codes.get(tag)
        if hit is not None and all(x is y for x, y in zip(hit[0], cols)):
            return hit[1]
        out = _code(a, ks, los, strides)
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
            out = self.by_value[f] = _tabulated(f, self)
        self.compiled[id(f)] = (f, out)
        return out


def _size(f: Formula) -> int:
    return 1 + sum(_size(x) for x in f.args) if isinstance(f, Op) else 1


def _compile(f: Formula, vmap: Mapping[str, Variable]) -> _Fn:
    """``compile_formula``, through the cache of ``vmap`` when it has one."""
    return vmap.fn(f) if isinstance(vmap, _VarMap) else compile_formula(f, vmap)


def _tabulated(f: Formula, vmap: "_VarMap | Mapping[str, Variable]") -> _Fn:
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
                table = _truth(compile_formula(g, vmap), cells, grid)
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
    codes = vmap.code if isinstance(vmap, _VarMap) else _code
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


def _code(a: Mapping[str, Any], ks: tuple[str, ...], los: tuple[int, ...],
          strides: tuple[int, ...]) -> Any:
    """The mixed-radix code of the values of ``ks`` in ``a`` (an index into a table)."""
    code: Any = None
    for k, lo, st in zip(ks, los, strides):
        x = a[k]
        part = (x - lo) * st if st != 1 else (x - lo if lo else x)
        code = part if code is None else code + part
    return code


# ---------------------------------------------------------------------------
# guard-aware clause evaluation
#
# A clause ``G -> H`` whose guard ``G`` reads only values already known (the
# current state, or every value when whole edges are checked) constrains
# nothing where ``G`` is false.  Families such as ``pos = p & cmd = c ->
# pos' = q`` have thousands of members of which one or two hold at any
# state, so each clause is split into conjunctive *pieces* (guard, body),
# the guards are matched against the rows first -- a conjunction of
# ``x = constant`` by sorting and binary search, for all pieces with the same
# guard variables at once -- and each body is evaluated only on its rows.


@dataclass(frozen=True)
class _Piece:
    guard: Formula | None                          # None: holds everywhere
    eqs: tuple[tuple[str, int], ...] | None        # guard as ``key = code`` conjunction
    body: Formula
    reads: frozenset[str]                          # assignment keys the body reads
    guard_reads: frozenset[str]                    # assignment keys the guard reads
    # with ``eqs``: the guard's other conjuncts (None: ``eqs`` is the whole guard),
    # evaluated only on the rows the equalities select
    rest: Formula | None = None


# keys read by a formula, remembered during one verify() call (its clauses are split
# more than once); each entry holds its formula, so the id stays that formula's
_KEYS_SEEN: dict[int, tuple[Formula, frozenset[str]]] = {}


def _keys(f: Formula) -> frozenset[str]:
    hit = _KEYS_SEEN.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1]
    out = frozenset(_walk_keys(f))
    if len(_KEYS_SEEN) < 1 << 16:
        _KEYS_SEEN[id(f)] = (f, out)
    return out


def _walk_keys(f: Formula) -> set[str]:
    # plain recursion: thousands of small clauses make a generator walk the hot spot
    if isinstance(f, Name):
        return {key(f.name, f.primed)}
    if isinstance(f, Op):
        out: set[str] = set()
        for x in f.args:
            out |= _walk_keys(x)
        return out
    return set()


def _equalities(f: Formula, vmap: Mapping[str, Variable]) -> tuple[tuple[str, int], ...] | None:
    """``f`` as a conjunction of ``variable = constant`` (codes), else None."""
    parts = f.args if isinstance(f, Op) and f.op == "&" else (f,)
    out: dict[str, int] = {}
    for p in parts:
        nm: Name | None = None
        val: Any = None
        if isinstance(p, Name):
            nm, val = p, True
        elif isinstance(p, Op) and p.op == "!" and isinstance(p.args[0], Name):
            nm, val = p.args[0], False
        elif isinstance(p, Op) and p.op == "=":
            a, b = p.args
            if isinstance(a, Name) and isinstance(b, Const):
                nm, val = a, b.value
            elif isinstance(b, Name) and isinstance(a, Const):
                nm, val = b, a.value
        if nm is None or nm.name not in vmap:
            return None
        dom = vmap[nm.name].domain
        try:
            code = dom.encode(val)
        except Exception:  # noqa: BLE001 - a constant of another type: not this fast path
            return None
        k = key(nm.name, nm.primed)
        if out.get(k, code) != code:
            return None
        out[k] = code
    return tuple(sorted(out.items()))


_Split = tuple[list[Formula], frozenset[str], Formula, frozenset[str]]


def _split(f: Formula, known: Callable[[str], bool]) -> list[_Split]:
    """Conjunctive pieces ``(guards, their keys, body, its keys)`` of ``f``.

    Each guard reads known keys only.
    """
    if isinstance(f, Op) and f.op == "&":
        return [p for a in f.args for p in _split(a, known)]
    if isinstance(f, Op) and f.op == "->":
        lhs, rhs = f.args
        parts = lhs.args if isinstance(lhs, Op) and lhs.op == "&" else (lhs,)
        pkeys = [_keys(p) for p in parts]
        mine = [all(known(k) for k in ks) for ks in pkeys]
        if any(mine):
            fixed = [p for p, m in zip(parts, mine) if m]
            fkeys = frozenset().union(*(ks for ks, m in zip(pkeys, mine) if m))
            rest = [p for p, m in zip(parts, mine) if not m]
            body = rhs if not rest else Op("->", (conj(rest), rhs))
            return [(fixed + g, fkeys | gk, b, bk) for g, gk, b, bk in _split(body, known)]
    return [([], frozenset(), f, frozenset(_keys(f)))]


def _pieces(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
            known: Callable[[str], bool], sig: Any = None) -> list[_Piece]:
    """The pieces of ``clauses``; ``sig`` names ``known`` for ``vmap``'s cache (None: no cache)."""
    if sig is None or not isinstance(vmap, _VarMap):
        return _clause_pieces(clauses, vmap, known)
    out: list[_Piece] = []
    cache = vmap.pieces
    for c in clauses:
        hit = cache.get((id(c.formula), sig))
        if hit is None or hit[0] is not c.formula:
            hit = cache[(id(c.formula), sig)] = (c.formula, _clause_pieces((c,), vmap, known))
        out += hit[1]
    return out


def _clause_pieces(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
                   known: Callable[[str], bool]) -> list[_Piece]:
    out = []
    for c in clauses:
        for guards, greads, body, reads in _split(c.formula, known):
            g = conj(guards) if guards else None
            eqs = _equalities(g, vmap) if g is not None else None
            rest: Formula | None = None
            if eqs is None and g is not None and isinstance(g, Op) and g.op == "&":
                # ``x = c & y = d & <other>``: join on the equalities, then test the rest
                eq_parts = [q for q in g.args if _equalities(q, vmap) is not None]
                others = [q for q in g.args if _equalities(q, vmap) is None]
                if eq_parts:
                    eqs = _equalities(conj(eq_parts), vmap)
                    rest = conj(others) if eqs is not None else None
            out.append(_Piece(g, eqs, body, reads, greads, rest))
    return out


def _guard_rows(pieces: Sequence[_Piece], vmap: Mapping[str, Variable],
                ctx: Mapping[str, np.ndarray], n: int) -> list[np.ndarray | None]:
    """For each piece, the rows of ``ctx`` where its guard holds (None: all rows)."""
    out: list[np.ndarray | None] = [None] * len(pieces)
    by_keys: dict[tuple[str, ...], list[int]] = {}
    for i, p in enumerate(pieces):
        if p.eqs is not None:
            by_keys.setdefault(tuple(k for k, _ in p.eqs), []).append(i)
        elif p.guard is not None:
            out[i] = np.nonzero(_truth(_compile(p.guard, vmap), ctx, n))[0]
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
                sub = {k: _take(ctx, k, rows) for k in _keys(rest)}
                rows = rows[_truth(_compile(rest, vmap), sub, rows.shape[0])]
            out[i] = rows
    return out


# guard codes below this are sorted by a 16-bit radix sort
_RADIX_CODES = 1 << 16


def _distinct_contexts(ks: Sequence[str], vmap: Mapping[str, Variable],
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


def _conj_mask(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
               a: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """Rows of the full assignment ``a`` satisfying every clause (guard-aware)."""
    return _conj_pieces(_pieces(clauses, vmap, lambda k: True, "all"), vmap, a, n)


def _conj_pieces(pieces: list[_Piece], vmap: Mapping[str, Variable],
                 a: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    out = np.ones(n, dtype=bool)
    if isinstance(a, _Columns):
        pieces = _one_sided(pieces, vmap, a, out)
    pieces = _table_buckets(pieces, vmap, a, n, out)
    pieces = _equality_families(pieces, vmap, a, n, out)
    for p, rows in zip(pieces, _guard_rows(pieces, vmap, a, n)):
        fn = _compile(p.body, vmap)
        if rows is None:
            out &= _truth(fn, a, n)
        elif rows.size:
            sub = {k: _take(a, k, rows) for k in p.reads}
            out[rows] &= _truth(fn, sub, rows.shape[0])
    return out


def _one_sided(pieces: list[_Piece], vmap: Mapping[str, Variable], a: "_Columns",
               out: np.ndarray) -> list[_Piece]:
    """Apply the pieces that read one end of the edges only; return the others.

    A piece over next values alone (``s' <-> f(pos')``) or current values
    alone holds on an edge exactly when it holds at that end's node: such
    pieces are checked once per node (a few thousand rows, not one per edge)
    and gathered to the edges once per end.
    """
    sides: dict[int, tuple[np.ndarray, list[_Piece]]] = {}
    rest: list[_Piece] = []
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
    if isinstance(a, _Columns):
        return a.take(k, rows)
    return np.asarray(a[k])[rows]


# joint values of one bucket of pieces tabulated together, and the rows each of
# its table's cells must stand for to be worth it (0: always; tests force it)
_BUCKET_LIMIT = 1 << 16
_BUCKET_ROWS_PER_CELL = 4
# two buckets are merged while their joint table stays this small
_BUCKET_MERGE = 4096


def _table_buckets(pieces: list[_Piece], vmap: Mapping[str, Variable],
                   a: Mapping[str, np.ndarray], n: int, out: np.ndarray) -> list[_Piece]:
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
    buckets: list[tuple[set[str], list[_Piece]]] = []
    rest: list[_Piece] = []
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
        hit = vmap.tables.get(tag) if isinstance(vmap, _VarMap) else None
        if hit is not None and all(x is y for x, y in zip(hit[0], members)):
            ok = hit[1]
        else:
            ok = _bucket_table(members, vmap, order, doms, int(space(order)))
            if isinstance(vmap, _VarMap):
                vmap.tables[tag] = (members, ok)
        out &= ok[_rows_code(a, order, doms, vmap)]
    return rest


def _bucket_table(members: list[_Piece], vmap: Mapping[str, Variable], order: list[str],
                  doms: list[Any], grid: int) -> np.ndarray:
    """The conjunction of ``members`` at every joint value of ``order`` (mixed-radix order)."""
    mesh = np.indices([d.size for d in doms]).reshape(len(order), -1)
    cells = {k: mesh[j] + d.lo for j, (k, d) in enumerate(zip(order, doms))}
    ok = np.ones(grid, dtype=bool)
    # on the table itself: the equality families at once, the rest one by one
    # (compiled plainly: tabulating within a table gains nothing)
    for p in _equality_families(members, vmap, cells, grid, ok):
        f = p.body if p.guard is None else Op("->", (p.guard, p.body))
        ok &= _truth(compile_formula(f, vmap), cells, grid)
    return ok


# joint guard values of one family looked up in a table
_FAMILY_TABLE = 1 << 20


def _equality_families(pieces: list[_Piece], vmap: Mapping[str, Variable],
                       a: Mapping[str, np.ndarray], n: int, out: np.ndarray,
                       body: Mapping[str, np.ndarray] | None = None) -> list[_Piece]:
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
    Family = list[tuple[_Piece, tuple[int, ...], tuple[int, ...]]]
    fams: dict[tuple[tuple[str, ...], tuple[str, ...]], Family] = {}
    rest: list[_Piece] = []
    for p in pieces:
        beqs = _equalities(p.body, vmap) if p.eqs is not None and p.rest is None else None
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
    codes = vmap.code if isinstance(vmap, _VarMap) else _code
    return np.asarray(codes(a, tuple(ks), los, strides), dtype=np.int64)


# ---------------------------------------------------------------------------
# clause join: models of a conjunction over some "free" variables, per context row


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


class _Join:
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
        pieces = _pieces(clauses, vmap, lambda k: k not in fidx, ("free", frozenset(fidx)))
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

    def _evaluate(self, pieces: list[_Piece], vmap: dict[str, Variable], members: tuple[int, ...],
                  ctx_keys: list[str], context: Mapping[str, np.ndarray]) -> _Group:
        sizes = [self.free[i][1].domain.size for i in members]
        g = int(np.prod(sizes, dtype=np.float64)) if sizes else 1
        if ctx_keys and not self.n:
            empty = np.zeros(0, dtype=np.int64)
            return _Group(members, empty, empty, ptr=np.zeros(1, dtype=np.int64),
                          vals=np.zeros((0, len(members)), dtype=np.int64))
        if ctx_keys:
            distinct, rows = _distinct_contexts(ctx_keys, vmap, context)
        else:
            distinct = np.zeros((1, 0), dtype=np.int64)
            rows = np.zeros(self.n, dtype=np.int64)
        u = distinct.shape[0]
        ctx = {k: distinct[:, j] for j, k in enumerate(ctx_keys)}
        if g <= _GRID_LIMIT and float(g) * u <= self.dense_cells:
            return self._dense(pieces, vmap, members, sizes, ctx, rows, u)
        return self._sparse(pieces, vmap, members, ctx_keys, ctx, rows, u)

    def _dense(self, pieces: list[_Piece], vmap: dict[str, Variable], members: tuple[int, ...],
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
        rest: list[_Piece] = []
        alone: list[_Piece] = []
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
            hit = vmap.grids.get((id(p),) + axes_tag) if isinstance(vmap, _VarMap) else None
            if hit is not None and hit[0] is p:
                val = hit[1]
            else:
                val = np.asarray(_compile(p.body, vmap)({k: axes[k] for k in p.reads}),
                                 dtype=bool)
                if isinstance(vmap, _VarMap):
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
            pieces = _equality_families(pieces, vmap, ctx, u, ok, body=cells)
        step = max(1, _BLOCK // max(g, 1))
        for p, sel in zip(pieces, _guard_rows(pieces, vmap, ctx, u)):
            if sel is not None and not sel.size:
                continue
            fn = _compile(p.body, vmap)
            own = [k for k in p.reads if k not in cells]
            if not own:
                # the body reads free variables only: one row serves every context
                vec = _truth(fn, {k: cells[k] for k in p.reads}, g)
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

    def _sparse(self, pieces: list[_Piece], vmap: dict[str, Variable], members: tuple[int, ...],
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
        hit = vmap.joins.get(tag) if isinstance(vmap, _VarMap) else None
        if hit is not None and all(x is y for x, y in zip(hit[0], pieces)):
            join = hit[1]
        else:
            clauses = [Clause(p.body if p.guard is None else Op("->", (p.guard, p.body)))
                       for p in pieces]
            join = Join(clauses, ctx_keys, bind, domains, vmap, GameLimits(max_rows=_JOIN_ROWS))
            if isinstance(vmap, _VarMap):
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


# ---------------------------------------------------------------------------
# graph helpers (CSR arrays; level-synchronous BFS in numpy)


def _bfs(ptr: np.ndarray, to: np.ndarray, edge_ok: np.ndarray, sources: np.ndarray,
         node_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distances and BFS parents from ``sources`` along edges with ``edge_ok``."""
    n = ptr.shape[0] - 1
    dist = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    frontier = unique(np.asarray(sources, dtype=np.int64))
    if node_ok is not None:
        frontier = frontier[node_ok[frontier]]
    dist[frontier] = 0
    parent[frontier] = frontier
    d = 0
    while frontier.size:
        eidx, own = edge_index(ptr, frontier)
        keep = edge_ok[eidx]
        tgt, own = to[eidx][keep], own[keep]
        if node_ok is not None:
            m = node_ok[tgt]
            tgt, own = tgt[m], own[m]
        new = dist[tgt] < 0
        tgt, own = tgt[new], own[new]
        # one parent per new node (any node of the previous level keeps paths
        # shortest): scatter instead of a sort; the frontier comes out sorted
        d += 1
        parent[tgt] = own
        dist[tgt] = d
        seen = np.zeros(n, dtype=bool)
        seen[tgt] = True
        frontier = np.nonzero(seen)[0] if tgt.shape[0] * 8 > n else unique(tgt)
    return dist, parent


def _cycle_edges(src: np.ndarray, dst: np.ndarray, rank: np.ndarray | None,
                 n: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges among ``src -> dst`` that may lie on a cycle, by a node labelling ``rank``.

    When no edge raises ``rank`` (checked here: the labelling is only a
    hint, e.g. the reach annotation a synthesizer left in the machine), the
    label is constant around every cycle, so every edge of a cycle joins two
    nodes of equal label: the strongly connected components of those edges
    alone are the components of the whole graph.  The extracted GR(1)
    strategies never let the rank rise while a goal is pursued (Bloem et
    al. 2012, Sec. 5), and about half of their edges lower it.  Otherwise
    (no hint, or a rise somewhere) all edges are returned.
    """
    if rank is None or rank.shape != (n,) or not src.shape[0]:
        return src, dst
    rs, rt = rank[src], rank[dst]
    if bool((rt > rs).any()):
        return src, dst
    same = rt == rs
    return src[same], dst[same]


def _path_to(parent: np.ndarray, node: int) -> list[int]:
    out = [node]
    while parent[out[-1]] != out[-1]:
        out.append(int(parent[out[-1]]))
    return out[::-1]


def _segment(ptr: np.ndarray, to: np.ndarray, edge_ok: np.ndarray, node_ok: np.ndarray,
             src: int, dst: int, at_least_one: bool) -> list[int]:
    """Nodes strictly after ``src`` up to ``dst`` inside ``node_ok`` (``[]`` if src == dst)."""
    if src == dst and not at_least_one:
        return []
    eidx, _ = edge_index(ptr, np.asarray([src], dtype=np.int64))
    starts = to[eidx][edge_ok[eidx]]
    starts = starts[node_ok[starts]]
    if dst in set(starts.tolist()):
        return [dst]
    _, parent = _bfs(ptr, to, edge_ok, starts, node_ok)
    if parent[dst] < 0:
        raise AssertionError("verify: SCC member not reachable inside its SCC")
    return _path_to(parent, dst)


def _distinct_rows(variables: Sequence[Variable], rows: np.ndarray) -> int:
    """Number of distinct rows of codes (one mixed-radix integer each when it fits)."""
    if not rows.shape[0]:
        return 0
    if float(np.prod([v.domain.size for v in variables], dtype=np.float64)) >= 2.0 ** 62:
        return int(np.unique(rows, axis=0).shape[0])  # pragma: no cover - huge domains
    code = np.zeros(rows.shape[0], dtype=np.int64)
    for j, v in enumerate(variables):
        code = code * v.domain.size + (rows[:, j] - v.domain.lo)
    return int(unique(code).shape[0])


def _decode(variables: Sequence[Variable], codes: Sequence[int] | np.ndarray) -> dict[str, Value]:
    return {v.name: v.domain.decode(int(c)) for v, c in zip(variables, codes)}


def _check_variables(mealy: Mealy, spec: GR1Spec) -> None:
    want = ([(v.name, v.domain) for v in spec.inputs], [(v.name, v.domain) for v in spec.outputs])
    have = ([(v.name, v.domain) for v in mealy.inputs], [(v.name, v.domain) for v in mealy.outputs])
    if want != have:
        raise McsynthError(
            "verify: the strategy's variables "
            f"({', '.join(n for n, _ in have[0] + have[1])}) do not match the spec's "
            f"({', '.join(n for n, _ in want[0] + want[1])}) in order, name and domain")
    width = len(mealy.inputs) + len(mealy.outputs)
    if mealy.state.ndim != 2 or mealy.state.shape[1] != width:
        raise McsynthError(f"verify: strategy states must have {width} columns")
    if mealy.n_transitions and (mealy.trans_to.min() < 0 or mealy.trans_to.max() >= mealy.n_nodes):
        raise McsynthError("verify: a transition points to a node that does not exist")
    if mealy.initial.size and (mealy.initial.min() < 0 or mealy.initial.max() >= mealy.n_nodes):
        raise McsynthError("verify: an initial node does not exist")
    for i, v in enumerate(mealy.variables):
        if mealy.n_nodes:
            col = mealy.state[:, i]
            if col.min() < v.domain.lo or col.max() > v.domain.hi:
                raise McsynthError(f"verify: a node gives {v.name} a value outside {v.domain}")


def verify(mealy: Mealy, spec: GR1Spec, init: InitSemantics = ALL_ENV_EXIST_SYS_INIT, *,
           deterministic: bool = True) -> VerifyResult:
    """Model-check ``mealy`` in closed loop with every environment ``spec`` admits.

    ``deterministic`` demands at most one successor per allowed environment
    move (the gr1c layout); with ``False`` every successor is checked.
    """
    limits.check("verification")
    _check_variables(mealy, spec)
    try:
        return _Verifier(mealy, spec, init, deterministic).run()
    finally:
        _KEYS_SEEN.clear()


def verify_all(jobs: Sequence[tuple[Mealy, GR1Spec]],
               init: InitSemantics = ALL_ENV_EXIST_SYS_INIT, *,
               deterministic: bool = True,
               before: Callable[[], object] | None = None) -> list[VerifyResult]:
    """``[verify(m, spec) for m, spec in jobs]``, sharing the work on the specs.

    The robots of a flow have specs of one shape: the same variables up to
    their names (same domains and owners, in order) and mostly the same
    clauses up to those names.  Each spec is renamed to the first one's
    variable names, its formulas hash-consed into one table (equal
    sub-formulas of different jobs become one object), and all checks share
    one :class:`_VarMap`: a clause that two jobs have is split, compiled and
    tabulated once, and so is a bucket of such clauses.  Each machine is
    still checked on its own, against its own spec.  A job that fails is
    checked again by :func:`verify`, so its counterexample and clause are
    in its own names.  Specs of other shapes are checked one by one.

    ``before`` is called before each job (e.g. to raise on a timeout); each
    result's ``stats["seconds"]`` is the time its job took.
    """
    jobs = list(jobs)
    for m, spec in jobs:
        _check_variables(m, spec)
    if len(jobs) < 2:
        return [_timed(lambda: verify(m, spec, init, deterministic=deterministic), before)
                for m, spec in jobs]
    m0, s0 = jobs[0]
    shape = [(v.domain, v.owner) for v in s0.variables]
    names = {v.name: v for v in s0.variables}
    interned: dict[Formula, Formula] = {}
    vmap = _VarMap(names)
    out: list[VerifyResult] = []

    def one(m: Mealy, spec: GR1Spec) -> VerifyResult:
        if [(v.domain, v.owner) for v in spec.variables] != shape:
            return verify(m, spec, init, deterministic=deterministic)
        canon = _interned_spec(spec, s0.variables, interned)
        cm = Mealy(m0.inputs, m0.outputs, m.state, m.mode, m.initial, m.trans_ptr,
                   m.trans_to, m.rgrad, m.meta)
        try:
            res = _Verifier(cm, canon, init, deterministic, vmap).run()
        except McsynthError:
            # e.g. a join another job tuned carries too many rows: the general path decides
            res = None
        return res if res is not None and res.ok else verify(m, spec, init,
                                                             deterministic=deterministic)

    try:
        for m, spec in jobs:
            out.append(_timed(lambda: one(m, spec), before))
    finally:
        _KEYS_SEEN.clear()
    return out


def _timed(run: Callable[[], VerifyResult], before: Callable[[], object] | None) -> VerifyResult:
    if before is not None:
        before()
    t0 = time.perf_counter()
    res = run()
    res.stats["seconds"] = time.perf_counter() - t0
    return res


def _interned_spec(spec: GR1Spec, variables: Sequence[Variable],
                   table: dict[Formula, Formula]) -> GR1Spec:
    """``spec`` over ``variables`` (renamed by position), every node taken from ``table``.

    Hash-consing bottom-up: a node's arguments are table entries already,
    so looking the node up compares them by identity, not by walking them.
    """
    names = {v.name: w.name for v, w in zip(spec.variables, variables)}
    memo: dict[int, Formula] = {}

    def canon(f: Formula) -> Formula:
        got = memo.get(id(f))
        if got is None:
            if isinstance(f, Op):
                g: Formula = Op(f.op, tuple(canon(a) for a in f.args))
            elif isinstance(f, Name):
                g = Name(names.get(f.name, f.name), f.primed)
            else:
                g = f
            got = memo[id(f)] = table.setdefault(g, g)
        return got

    def sec(cs: tuple[Clause, ...]) -> tuple[Clause, ...]:
        return tuple(Clause(canon(c.formula), c.loc, c.name) for c in cs)

    return GR1Spec(tuple(variables), sec(spec.env_init), sec(spec.sys_init),
                   sec(spec.env_safety), sec(spec.sys_safety), sec(spec.env_justice),
                   sec(spec.sys_justice), spec.name)


class _Verifier:
    def __init__(self, mealy: Mealy, spec: GR1Spec, init: InitSemantics,
                 deterministic: bool, vmap: "_VarMap | None" = None) -> None:
        self.m = mealy
        self.spec = spec
        self.init = init
        self.deterministic = deterministic
        self.vmap = _vars_by_name(spec) if vmap is None else vmap
        self.variables = mealy.variables
        self.k = len(mealy.inputs)
        self.n = mealy.n_nodes
        self.ptr = np.asarray(mealy.trans_ptr, dtype=np.int64)
        self.to = np.asarray(mealy.trans_to, dtype=np.int64)
        self.src = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.ptr))
        self.state = np.asarray(mealy.state, dtype=np.int64)
        self.cols = [np.ascontiguousarray(self.state[:, i]) for i in range(self.state.shape[1])]
        self.stats: dict[str, Any] = {"nodes": self.n, "transitions": int(self.to.shape[0])}

    # -- results
    def _trace(self, nodes: Sequence[int]) -> tuple[dict[str, Value], ...]:
        return tuple(_decode(self.variables, self.state[i]) for i in nodes)

    def _fail(self, kind: FailureKind, clause: Clause | None, nodes: list[int],
              message: str, loop: int | None = None,
              extra: dict[str, Value] | None = None) -> VerifyResult:
        trace = self._trace([i for i in nodes if i >= 0])
        if extra is not None:
            trace = trace + (extra,)
        return VerifyResult(False, kind, clause, trace, loop, tuple(nodes), message, self.stats)

    # -- 1. initial nodes
    def _check_init(self) -> tuple[VerifyResult | None, np.ndarray]:
        spec, m = self.spec, self.m
        initial = unique(np.asarray(m.initial, dtype=np.int64))
        a = _state_assignment(self.variables, self.state, initial)
        ni = initial.shape[0]
        env_ok = _all(_clause_masks(spec.env_init, self.vmap, a, ni), ni)
        sys_masks = _clause_masks(spec.sys_init, self.vmap, a, ni)
        starts = initial[env_ok]
        for c, mask in zip(spec.sys_init, sys_masks):
            bad = np.nonzero(env_ok & ~mask)[0]
            if bad.size:
                node = int(initial[bad[0]])
                return self._fail("init", c, [node],
                                  f"initial node {node} violates the initial guarantee "
                                  f"{c.describe()}"), starts
        if self.init is InitSemantics.ONE_SIDE_INIT and spec.sys_init:
            if spec.env_init:
                raise McsynthError("verify: ONE_SIDE_INIT needs env_init or sys_init to be "
                                   "empty; both are given")
            # gr1c's reading: the strategy picks one state of SYSINIT, so one
            # initial node suffices (each was checked against sys_init above)
            self.stats["initial_valuations"] = 1
            if not starts.size:
                return self._fail("init", spec.sys_init[0], [-1],
                                  "no initial node: under ONE_SIDE_INIT the strategy must "
                                  "start in a state of sys_init"), starts
            return None, starts
        universal = self.init is InitSemantics.ALL_ENV_EXIST_SYS_INIT
        scope = list(m.inputs) if universal else list(self.variables)
        clauses = list(spec.env_init) if universal else list(spec.env_init) + list(spec.sys_init)
        width = len(scope)
        free = [(v.name, v) for v in scope]
        stray = set().union(*(_keys(c.formula) for c in clauses)) - {k for k, _ in free}
        if stray:
            raise McsynthError(
                "verify: under " + self.init.value + " the initial condition may not read "
                + ", ".join(sorted(stray)))
        join = _Join(clauses, self.vmap, free, {}, 1)
        need = int(join.counts()[0])
        start_rows = self.state[starts, :width]
        have = _distinct_rows(scope, start_rows)
        self.stats["initial_valuations"] = need
        if have < need:
            covered = {tuple(int(x) for x in row) for row in start_rows}
            for model in join.models(0):
                if model not in covered:
                    val = _decode(scope, model)
                    what = "input" if universal else "initial state"
                    shown = ", ".join(f"{k}={v}" for k, v in val.items())
                    return self._fail("init", None, [-1],
                                      f"no initial node for the {what} {shown}",
                                      extra=val), starts
        return None, starts

    # -- 2. reachability, safety, deadlock
    def run(self) -> VerifyResult:
        bad, starts = self._check_init()
        if bad is not None:
            return bad
        spec = self.spec
        m_edges = self.to.shape[0]
        a = self._edges(self.src, self.to)
        env_edge = _conj_mask(spec.env_safety, self.vmap, a, m_edges)
        dist, parent = _bfs(self.ptr, self.to, env_edge, starts)
        reach = dist >= 0
        live_edge = env_edge & reach[self.src]
        self.stats["reachable"] = int(reach.sum())
        self.stats["env_edges"] = int(live_edge.sum())

        # safety: the shallowest violating transition over all clauses gives the
        # shortest trace, and a BFS path to it crosses only shallower, hence
        # safe, transitions (the first clause's shallowest one need not)
        eids = np.nonzero(live_edge)[0]
        sub = a if eids.shape[0] == m_edges else self._edges(self.src[eids], self.to[eids])
        best: tuple[int, int, Clause] | None = None
        # every clause at once first (guard-aware, tabulated); clause by clause
        # only when some transition breaks one, to find the shallowest
        clean = bool(_conj_mask(spec.sys_safety, self.vmap, sub, eids.shape[0]).all())
        for c in () if clean else spec.sys_safety:
            viol = ~_truth(_compile(c.formula, self.vmap), sub, eids.shape[0])
            if viol.any():
                cand = eids[viol]
                e = int(cand[np.argmin(dist[self.src[cand]])])
                d = int(dist[self.src[e]])
                if best is None or d < best[0]:
                    best = (d, e, c)
        if best is not None:
            _, e, c = best
            path = _path_to(parent, int(self.src[e])) + [int(self.to[e])]
            return self._fail("safety", c, path,
                              f"transition {path[-2]} -> {path[-1]} violates the "
                              f"safety guarantee {c.describe()}")

        r = self._check_moves(reach, live_edge, dist, parent)
        if r is not None:
            return r
        return self._check_liveness(reach, live_edge, parent)

    def _edges(self, src: np.ndarray, dst: np.ndarray) -> _Columns:
        """The assignment of the edges ``src -> dst`` (current and next values)."""
        source: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for i, v in enumerate(self.variables):
            source[key(v.name)] = (self.cols[i], src)
            source[key(v.name, True)] = (self.cols[i], dst)
        return _Columns(source)

    def _check_moves(self, reach: np.ndarray, live_edge: np.ndarray, dist: np.ndarray,
                     parent: np.ndarray) -> VerifyResult | None:
        spec, m = self.spec, self.m
        read: set[str] = set()
        for c in spec.env_safety:
            read |= _keys(c.formula)
        for out in m.outputs:
            if key(out.name, True) in read:
                raise McsynthError(
                    f'verify: an assumption reads the next value of output "{out.name}"')
        rnodes = np.nonzero(reach)[0]
        ctx = _state_assignment(self.variables, self.state, rnodes)
        free = [(key(v.name, True), v) for v in m.inputs]
        join = _Join(spec.env_safety, self.vmap, free, ctx, rnodes.shape[0])
        allowed = join.counts()
        eids = np.nonzero(live_edge)[0]
        if eids.shape[0] == self.to.shape[0]:
            src, dst = self.src, self.to
        else:
            src, dst = self.src[eids], self.to[eids]
        codes = input_codes(m)      # None past 62 bits of (node, input) pairs
        if codes is not None:
            width = int(np.prod([v.domain.size for v in m.inputs], dtype=np.int64))
            pair = src * width + codes[dst]
        else:  # pragma: no cover - astronomically many inputs
            rows = np.concatenate([src[:, None], self.state[dst, :self.k]], axis=1)
            pair = np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1)
        # edges grouped by (node, input): a repeated transition u -> v is
        # harmless, a second target for the same (node, input) is not.  Within
        # a group any two different targets differ somewhere side by side, so
        # the targets need no order; CSR edges usually come sorted already.
        # (the explicit engine's machines come sorted: mealy.by_input)
        order: np.ndarray | None = None
        if pair.shape[0] > 1 and bool((pair[1:] < pair[:-1]).any()):
            order = np.argsort(pair, kind="stable")
            ps, ds = pair[order], dst[order]
        else:
            ps, ds = pair, dst
        new_pair = np.ones(ps.shape[0], dtype=bool)
        new_pair[1:] = ps[1:] != ps[:-1]
        other = ~new_pair
        other[1:] &= ds[1:] != ds[:-1]
        if self.deterministic and other.any():
            at = int(np.argmax(other))
            e = int(eids[at if order is None else order[at]])
            u = int(self.src[e])
            inp = _decode(m.inputs, self.state[self.to[e], :self.k])
            shown = ", ".join(f"{k}={v}" for k, v in inp.items())
            return self._fail("nondeterminism", None, _path_to(parent, u),
                              f"node {u} has several successors for the input {shown}",
                              extra=inp)
        # the sort keeps each node's edges together and in node order (the node is
        # the key's high part), so a running count of new pairs gives each node's
        distinct_run = np.zeros(ps.shape[0] + 1, dtype=np.int64)
        np.cumsum(new_pair, out=distinct_run[1:])
        bounds = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(src, minlength=self.n), out=bounds[1:])
        distinct = (distinct_run[bounds[1:]] - distinct_run[bounds[:-1]])[rnodes]
        short = np.nonzero(distinct < allowed)[0]
        self.stats["env_moves"] = int(allowed.sum())
        if short.size == 0:
            return None
        row = int(short[np.argmin(dist[rnodes[short]])])
        u = int(rnodes[row])
        succ = self.to[self.ptr[u]:self.ptr[u + 1]]
        eok = live_edge[self.ptr[u]:self.ptr[u + 1]]
        have = {tuple(int(x) for x in self.state[j, :self.k]) for j in succ[eok]}
        for model in join.models(row):
            if model not in have:
                inp = _decode(m.inputs, model)
                shown = ", ".join(f"{k}={v}" for k, v in inp.items())
                return self._fail("deadlock", None, _path_to(parent, u),
                                  f"node {u} has no successor for the allowed input {shown}",
                                  extra=inp)
        raise AssertionError("verify: move count and move enumeration disagree")

    # -- 3. liveness
    def _check_liveness(self, reach: np.ndarray, live_edge: np.ndarray,
                        parent: np.ndarray) -> VerifyResult:
        spec = self.spec
        if not spec.sys_justice:
            return VerifyResult(True, stats=self.stats)
        nodes_a = _state_assignment(self.variables, self.state)
        goals = _clause_masks(spec.sys_justice, self.vmap, nodes_a, self.n)
        fair = _clause_masks(spec.env_justice, self.vmap, nodes_a, self.n)
        for clause, goal in zip(spec.sys_justice, goals):
            inside = reach & ~goal
            e_ok = live_edge & inside[self.src] & inside[self.to]
            s, t = self.src[e_ok], self.to[e_ok]
            cs, ct = _cycle_edges(s, t, self.m.rgrad, self.n)
            labels = scc_labels(self.n, cs, ct)
            ncomp = int(labels.max()) + 1 if self.n else 0
            size = np.bincount(labels[inside], minlength=ncomp)
            nontrivial = size > 1
            nontrivial[labels[s[s == t]]] = True
            cand = nontrivial.copy()
            for fm in fair:
                hit = np.zeros(ncomp, dtype=bool)
                hit[labels[inside & fm]] = True
                cand &= hit
            if not cand.any():
                continue
            comp = int(np.nonzero(cand)[0][0])
            members = inside & (labels == comp)
            lasso, loop = self._lasso(members, e_ok, parent, fair)
            return self._fail("liveness", clause, lasso,
                              f"a fair cycle never reaches the goal {clause.describe()}",
                              loop=loop)
        return VerifyResult(True, stats=self.stats)

    def _lasso(self, members: np.ndarray, e_ok: np.ndarray, parent: np.ndarray,
               fair: list[np.ndarray]) -> tuple[list[int], int]:
        entry = int(np.nonzero(members)[0][0])
        prefix = _path_to(parent, entry)
        cycle: list[int] = []
        here = entry
        for fm in fair:
            if fm[here] or any(fm[j] for j in cycle):
                continue
            w = int(np.nonzero(members & fm)[0][0])
            cycle += _segment(self.ptr, self.to, e_ok, members, here, w, False)
            here = w
        cycle += _segment(self.ptr, self.to, e_ok, members, here, entry, not cycle)
        # the cycle ends at ``entry``: drop it, the loop jumps back to it
        loop = len(prefix) - 1
        return prefix + cycle[:-1], loop


# ---------------------------------------------------------------------------
# independent replay of a counterexample


def _encode(spec: GR1Spec, val: Mapping[str, Value]) -> dict[str, int]:
    return {v.name: v.domain.encode(val[v.name]) for v in spec.variables if v.name in val}


def _holds(clauses: Sequence[Clause], vmap: dict[str, Variable],
           a: Mapping[str, int]) -> list[bool]:
    return [bool(np.asarray(compile_formula(c.formula, vmap)(a))) for c in clauses]


def replay(spec: GR1Spec, result: VerifyResult, mealy: Mealy | None = None) -> str | None:
    """Re-check a counterexample from its valuations alone; ``None`` if it is genuine.

    Otherwise a sentence saying what is wrong with it.  With ``mealy``, the
    trace must also follow the machine's transitions (``result.nodes``).
    """
    if result.ok:
        return "not a counterexample"
    vmap = _vars_by_name(spec)
    tr = [_encode(spec, s) for s in result.trace]
    full = [s for s in tr if len(s) == len(spec.variables)]

    def step(i: int) -> dict[str, int]:
        a: dict[str, int] = dict(tr[i])
        a.update({key(k, True): v for k, v in tr[i + 1].items()})
        return a

    if not tr:
        # only "the machine has no initial node at all" has nothing to show
        if result.kind == "init" and mealy is not None and not mealy.initial.size:
            return None
        return "empty trace"
    if not all(_holds(spec.env_init, vmap, tr[0])):
        return "the first state violates env_init"
    if mealy is not None and result.kind != "init":
        real = [i for i in result.nodes if i >= 0]
        if not real or real[0] not in set(int(x) for x in mealy.initial):
            return "the trace does not start in an initial node"
        for i, j in zip(real, real[1:]):
            if j not in set(int(x) for x in mealy.successors(i)):
                return f"{i} -> {j} is not a transition of the machine"
        for i, s in zip(real, full):
            if _encode(spec, _decode(mealy.variables, mealy.state[i])) != s:
                return f"node {i} does not carry the valuation of the trace"
    last = len(tr) - 1
    for i in range(last):
        if not all(_holds(spec.env_safety, vmap, step(i))):
            return f"step {i} -> {i + 1} violates env_safety"
    kind = result.kind
    if kind == "init":
        if len(tr) != 1:
            return "an init counterexample has one state"
        if result.clause is not None:
            return None if not _holds([result.clause], vmap, tr[0])[0] else "sys_init holds"
        return None
    for i in range(last - (1 if kind in ("deadlock", "nondeterminism", "safety") else 0)):
        if not all(_holds(spec.sys_safety, vmap, step(i))):
            return f"step {i} -> {i + 1} already violates sys_safety"
    if kind == "safety":
        if last < 1 or result.clause is None:
            return "a safety counterexample needs a transition and a clause"
        return None if not _holds([result.clause], vmap, step(last - 1))[0] else \
            "the last transition satisfies the clause"
    if kind in ("deadlock", "nondeterminism"):
        if last < 1:
            return "no move"
        if mealy is not None:
            u = [i for i in result.nodes if i >= 0][-1]
            want = tuple(tr[last][v.name] for v in mealy.inputs)
            hits = [j for j in mealy.successors(u)
                    if tuple(int(x) for x in mealy.state[j, :len(mealy.inputs)]) == want]
            if kind == "deadlock" and hits:
                return "the machine does answer that move"
            if kind == "nondeterminism" and len(set(int(h) for h in hits)) < 2:
                return "the machine answers that move once"
        return None
    if kind == "liveness":
        loop = result.loop
        if loop is None or not 0 <= loop <= last or result.clause is None:
            return "a liveness counterexample needs a loop start and a goal"
        back = dict(tr[last])
        back.update({key(k, True): v for k, v in tr[loop].items()})
        if not all(_holds(spec.env_safety, vmap, back)) or \
                not all(_holds(spec.sys_safety, vmap, back)):
            return "the step back to the loop start violates a safety clause"
        if mealy is not None:
            nodes = result.nodes
            if nodes[loop] not in set(int(x) for x in mealy.successors(nodes[last])):
                return "the loop does not close in the machine"
        cyc = tr[loop:]
        for j, c in enumerate(spec.env_justice):
            if not any(_holds([c], vmap, s)[0] for s in cyc):
                return f"the loop never satisfies env justice {j}"
        if any(_holds([result.clause], vmap, s)[0] for s in cyc):
            return "the loop reaches the goal"
        return None
    return f"unknown kind {kind!r}"

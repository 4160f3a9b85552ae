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
holds.  The same join enumerates the initial states (binding unprimed
variables against the init sections).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from mcsynth.errors import McsynthError, SpecError, TimeoutExpired
from mcsynth.logic.ast import Formula, Op, names
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Game", "build_game", "split_conjuncts", "Join", "GameLimits"]

Progress = Callable[[int, "int | None", str], None]


@dataclass(frozen=True)
class GameLimits:
    """Sizes that bound memory: tables, join rows per batch, dense id maps."""

    table_cells: int = 1 << 22      # largest truth table built for one clause group
    batch_rows: int = 1 << 21       # target number of answer rows per BFS batch
    dense_codes: int = 1 << 25      # state spaces up to this size use a dense id map


def split_conjuncts(f: Formula) -> list[Formula]:
    """The top-level conjuncts of ``f`` (nested ``&`` flattened)."""
    if isinstance(f, Op) and f.op == "&":
        out: list[Formula] = []
        for a in f.args:
            out.extend(split_conjuncts(a))
        return out
    return [f]


def _support(f: Formula) -> tuple[str, ...]:
    return tuple(sorted(key(n, p) for n, p in names(f)))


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
        self.fns = [compile_formula(f, vmap) for f in formulas]
        if cells <= limit:
            self.table = self._tabulate(domains)
        self.strides = np.ones(len(keys), dtype=np.int64)
        for i in range(len(keys) - 2, -1, -1):
            self.strides[i] = self.strides[i + 1] * self.size[i + 1]
        self._index: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    # -- tabulation
    def _grid(self, keys: Sequence[str], domains: Mapping[str, tuple[int, int]]
              ) -> dict[str, np.ndarray]:
        sizes = [domains[k][1] for k in keys]
        if not keys:
            return {}
        grids = np.indices(sizes, dtype=np.int64).reshape(len(keys), -1)
        return {k: grids[i] + domains[k][0] for i, k in enumerate(keys)}

    def _tabulate(self, domains: Mapping[str, tuple[int, int]]) -> np.ndarray:
        keys = self.keys
        full = self._grid(keys, domains)
        n = self.cells
        table = np.ones(n, dtype=bool)
        sizes = [domains[k][1] for k in keys]
        for f, fn in zip(self.formulas, self.fns):
            guard, rest = _guarded(f)
            if guard is not None:
                gkeys = _support(guard)
                if set(gkeys) < set(keys) and rest is not None:
                    sub = self._grid(gkeys, domains)
                    m = int(np.prod([domains[k][1] for k in gkeys]))
                    hot = np.nonzero(_truth(compile_formula(guard, self.vmap)(sub), m))[0]
                    # where the guard is false the clause holds; evaluate the rest there only
                    if hot.size == 0:
                        continue
                    others = [k for k in keys if k not in gkeys]
                    osub = self._grid(others, domains)
                    r = int(np.prod([domains[k][1] for k in others])) if others else 1
                    a = {k: np.repeat(v[hot], r) for k, v in sub.items()}
                    for k, v in osub.items():
                        a[k] = np.tile(v, hot.size)
                    val = _truth(compile_formula(rest, self.vmap)(a), hot.size * r)
                    flat = np.zeros(hot.size * r, dtype=np.int64)
                    for i, k in enumerate(keys):
                        flat = flat * sizes[i] + (a[k] - domains[k][0])
                    table[flat[~val]] = False
                    continue
            table &= _truth(fn(full), n)
        return table

    # -- use
    def flat_index(self, cols: Mapping[str, np.ndarray]) -> np.ndarray:
        idx: np.ndarray | None = None
        for i, k in enumerate(self.keys):
            part = (cols[k] - self.lo[i]) * self.strides[i]
            idx = part if idx is None else idx + part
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
        assert self.table is not None
        pos = self.keys.index(var)
        return float(self.table.sum()) / max(self.cells // int(self.size[pos]), 1)


def _guarded(f: Formula) -> tuple[Formula | None, Formula | None]:
    """``(g, r)`` with ``f == !g | r`` syntactically, for ``g -> r`` and disjunctions."""
    if isinstance(f, Op) and f.op == "->":
        return f.args[0], f.args[1]
    return None, None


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
            for f in split_conjuncts(c.formula):
                ks = _support(f)
                stray = set(ks) - self.fixed - set(self.bind)
                if stray:
                    raise SpecError(
                        f"clause reads {', '.join(sorted(stray))}, which this section may not "
                        f"refer to", c.loc)
                fs, cs = by_keys.setdefault(ks, ([], []))
                fs.append(f)
                cs.append(c)
        groups = [_Group(ks, fs, cs, domains, vmap, limits.table_cells)
                  for ks, (fs, cs) in by_keys.items()]
        self.groups = _merge_subsets(groups)
        self.order = self._plan()

    def _plan(self) -> list[tuple[str, _Group | None, list[_Group]]]:
        """Binding order: each step binds one key, expands by an index, filters by the rest."""
        bound = set(self.fixed)
        pending = [g for g in self.groups if set(g.keys) - bound]
        self.pre = [g for g in self.groups if not set(g.keys) - bound]
        plan: list[tuple[str, _Group | None, list[_Group]]] = []
        todo = list(self.bind)
        while todo:
            def score(v: str) -> tuple[int, int, int]:
                done = sum(1 for g in pending if set(g.keys) - bound == {v})
                touch = sum(1 for g in pending if v in g.keys)
                return (-done, -touch, self.domains[v][1])
            v = min(todo, key=score)
            todo.remove(v)
            bound.add(v)
            complete = [g for g in pending if not set(g.keys) - bound]
            pending = [g for g in pending if set(g.keys) - bound]
            tables = [g for g in complete if g.table is not None]
            index = min(tables, key=lambda g: g.selectivity(v)) if tables else None
            rest = [g for g in complete if g is not index]
            plan.append((v, index, rest))
        return plan

    def run(self, cols: Mapping[str, np.ndarray], n: int
            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Rows ``(src, assignment)``: ``src`` indexes the ``n`` source rows of ``cols``."""
        src = np.arange(n, dtype=np.int64)
        ok = np.ones(n, dtype=bool)
        for g in self.pre:
            ok &= g.holds(cols, n)
        src = src[ok]
        bound: dict[str, np.ndarray] = {}

        def view(keys: Iterable[str]) -> dict[str, np.ndarray]:
            out: dict[str, np.ndarray] = {}
            for k in keys:
                if k not in out:
                    out[k] = bound[k] if k in bound else cols[k][src]
            return out

        for v, index, rest in self.order:
            lo, size = self.domains[v]
            r = src.shape[0]
            if index is not None:
                ptr, vals, ostr, olo = index.index_for(v)
                okeys = [k for k in index.keys if k != v]
                cur = view(okeys)
                kidx = np.zeros(r, dtype=np.int64)
                for i, k in enumerate(okeys):
                    kidx += (cur[k] - olo[i]) * ostr[i]
                start = ptr[kidx]
                counts = ptr[kidx + 1] - start
                total = int(counts.sum())
                rep = np.repeat(np.arange(r, dtype=np.int64), counts)
                first = np.cumsum(counts) - counts
                offs = np.arange(total, dtype=np.int64) - np.repeat(first, counts)
                newv = vals[np.repeat(start, counts) + offs]
            else:
                rep = np.repeat(np.arange(r, dtype=np.int64), size)
                newv = np.tile(np.arange(lo, lo + size, dtype=np.int64), r)
                total = r * size
            src = src[rep]
            bound = {k: a[rep] for k, a in bound.items()}
            bound[v] = newv
            if rest:
                cur = view(k for g in rest for k in g.keys)
                keep = np.ones(total, dtype=bool)
                for g in rest:
                    keep &= g.holds(cur, total)
                if not keep.all():
                    src = src[keep]
                    bound = {k: a[keep] for k, a in bound.items()}
        return src, bound


def _merge_subsets(groups: list[_Group]) -> list[_Group]:
    """Fold a tabulated group into a tabulated group over a superset of its keys."""
    groups = sorted(groups, key=lambda g: -len(g.keys))
    out: list[_Group] = []
    for g in groups:
        host = None
        if g.table is not None:
            for h in out:
                if h.table is not None and set(g.keys) <= set(h.keys) and g.keys != h.keys:
                    host = h
                    break
        if host is None:
            out.append(g)
            continue
        # broadcast g's table onto host's grid
        shape = [int(s) for s in host.size]
        grids = np.indices(shape, dtype=np.int64).reshape(len(shape), -1)
        cols = {k: grids[i] + host.lo[i] for i, k in enumerate(host.keys)}
        assert host.table is not None
        host.table = host.table & g.holds(cols, host.cells)
        host.formulas = host.formulas + g.formulas
        host.clauses = host.clauses + g.clauses
        host.fns = host.fns + g.fns
        host._index.clear()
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
        return decode_codes(self.variables, self.codes[ids], primed)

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
        return self.codes[self.roots] // self.ysize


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


class _IdMap:
    """State code -> id: a dense array for small spaces, a sorted index otherwise."""

    def __init__(self, space: int, dense_limit: int) -> None:
        self.dense = space <= dense_limit
        self.n = 0
        if self.dense:
            self.ids = np.full(space, -1, dtype=np.int64 if space >= 1 << 31 else np.int32)
        else:
            self.skeys = np.zeros(0, dtype=np.int64)
            self.svals = np.zeros(0, dtype=np.int64)

    def lookup_or_add(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids of ``codes``; new codes get fresh ids.  Returns (ids, new_codes)."""
        uniq, inv = np.unique(codes, return_inverse=True)
        if self.dense:
            uid = self.ids[uniq].astype(np.int64)
            new = uid < 0
            k = int(new.sum())
            if k:
                uid[new] = np.arange(self.n, self.n + k, dtype=np.int64)
                self.ids[uniq[new]] = uid[new]
                self.n += k
            return uid[inv], uniq[new]
        pos = np.searchsorted(self.skeys, uniq)
        pos_c = np.minimum(pos, max(self.skeys.shape[0] - 1, 0))
        found = (self.skeys.shape[0] > 0) & (self.skeys[pos_c] == uniq) if self.skeys.size else \
            np.zeros(uniq.shape[0], dtype=bool)
        uid = np.where(found, self.svals[pos_c] if self.skeys.size else 0, -1).astype(np.int64)
        new = ~found
        k = int(new.sum())
        if k:
            uid[new] = np.arange(self.n, self.n + k, dtype=np.int64)
            self.n += k
            allk = np.concatenate([self.skeys, uniq[new]])
            allv = np.concatenate([self.svals, uid[new]])
            order = np.argsort(allk, kind="stable")
            self.skeys, self.svals = allk[order], allv[order]
        return uid[inv], uniq[new]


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

    env_join = Join(spec.env_safety, cur, xp, domains, vmap, limits)
    sys_join = Join(spec.sys_safety, cur + xp, yp, domains, vmap, limits)

    # initial states
    if init_roots == "both":
        init_clauses = tuple(spec.env_init) + tuple(spec.sys_init)
    elif init_roots == "env":
        init_clauses = tuple(spec.env_init)
    elif init_roots == "sys":
        init_clauses = tuple(spec.sys_init)
    else:
        init_clauses = ()
    root_join = Join(init_clauses, (), cur, domains, vmap, limits)
    _, rcols = root_join.run({}, 1)
    root_codes = encode_cols(variables, rcols) if rcols else np.zeros(0, dtype=np.int64)
    # the input projection of env_init (outputs it reads are bound too, then dropped)
    in_names = [v.name for v in inputs]
    env_keys = sorted({k for c in spec.env_init for k in _support(c.formula)} - set(in_names))
    ex_join = Join(spec.env_init, (), in_names + env_keys, domains, vmap, limits)
    esrc, ecols = ex_join.run({}, 1)
    if inputs:
        env_x = np.unique(encode_cols(inputs, ecols))
    else:
        env_x = np.zeros(1 if esrc.shape[0] else 0, dtype=np.int64)

    idmap = _IdMap(space, limits.dense_codes)
    root_ids, _ = idmap.lookup_or_add(root_codes)
    codes_parts: list[np.ndarray] = [np.unique(root_codes)]
    # unique() sorted the codes and ids were given in that order
    roots = np.unique(root_ids)
    mv_counts: list[np.ndarray] = []
    mv_x_parts: list[np.ndarray] = []
    ans_counts: list[np.ndarray] = []
    ans_parts: list[np.ndarray] = []
    done = 0
    all_codes = codes_parts[0]
    while done < idmap.n:
        check()
        if all_codes.shape[0] < idmap.n:
            all_codes = np.concatenate(codes_parts)
            codes_parts = [all_codes]
        # pick a batch whose answer table should stay near ``batch_rows``
        avg = (sum(int(a.sum()) for a in ans_counts) / max(done, 1)) if done else 8.0
        b = int(max(1, min(idmap.n - done, limits.batch_rows / max(avg, 1.0))))
        ids = np.arange(done, done + b, dtype=np.int64)
        cols = decode_codes(variables, all_codes[ids])
        msrc, mcols = env_join.run(cols, b)
        # moves: (state, x') rows; sorted by state since the join preserves source order
        nmv = np.bincount(msrc, minlength=b)
        mx = encode_cols(inputs, mcols, primed=True) if inputs else np.zeros(msrc.shape[0],
                                                                              dtype=np.int64)
        mfix = {k: a[msrc] for k, a in cols.items()}
        mfix.update(mcols)
        asrc, acols = sys_join.run(mfix, msrc.shape[0])
        nans = np.bincount(asrc, minlength=msrc.shape[0])
        ay = encode_cols(outputs, acols, primed=True) if outputs else np.zeros(asrc.shape[0],
                                                                               dtype=np.int64)
        succ = mx[asrc] * ysize + ay
        succ_ids, new_codes = idmap.lookup_or_add(succ)
        if new_codes.size:
            codes_parts.append(new_codes)
        mv_counts.append(nmv)
        mv_x_parts.append(mx)
        ans_counts.append(nans)
        ans_parts.append(succ_ids)
        done += b
        if progress is not None:
            progress(done, idmap.n, "game states")
    all_codes = np.concatenate(codes_parts) if len(codes_parts) > 1 else all_codes
    n = idmap.n
    mv_ptr = np.zeros(n + 1, dtype=np.int64)
    if mv_counts:
        np.cumsum(np.concatenate(mv_counts), out=mv_ptr[1:])
    mv_x = np.concatenate(mv_x_parts) if mv_x_parts else np.zeros(0, dtype=np.int64)
    m = mv_x.shape[0]
    ans_ptr = np.zeros(m + 1, dtype=np.int64)
    if ans_counts:
        np.cumsum(np.concatenate(ans_counts), out=ans_ptr[1:])
    ans_to = np.concatenate(ans_parts) if ans_parts else np.zeros(0, dtype=np.int64)
    t1 = time.perf_counter()
    stats = {
        "states": n, "env_moves": int(m), "edges": int(ans_to.shape[0]),
        "construction_seconds": t1 - t0,
        "construction_states_per_second": n / max(t1 - t0, 1e-9),
        "initial_states": int(roots.shape[0]),
        "dense_index": idmap.dense,
    }
    return Game(spec, inputs, outputs, all_codes[:n], mv_ptr, mv_x, ans_ptr, ans_to,
                roots, env_x, stats)



"""Explicit-state lasso search for the contract fragment (satisfiability and validity).

:func:`find_lasso` decides whether some infinite word over finite-domain
variables satisfies a formula of the fragment of
:mod:`mcsynth.checking.fragment`, and returns a shortest-prefix lasso when
one does.  The method is the automata-theoretic emptiness check (Vardi and
Wolper, LICS 1986) specialised to the fragment:

1. the Boolean structure over the atoms is handed to a SAT solver (PySAT),
   whose models are shrunk to implicants -- *cases* -- by three-valued
   evaluation; each refuted case is blocked and the next one drawn;
2. for a case, the positive ``G s`` atoms restrict the edges of the complete
   graph over all valuations of the variables read (the cone), each negative
   one (``F !s``) adds a sticky monitor bit set by a violating step, the
   positive ``init`` atoms restrict the first state;
3. a witness exists iff a product state with every monitor bit set reaches a
   non-trivial strongly connected component (Tarjan 1972, via scipy) of the
   graph restricted to states outside every negative ``GF p`` (``FG !p``)
   that meets every positive ``GF p`` -- the generalised Büchi emptiness check.

The state space is explicit: all valuations of the cone, capped by
``max_states``; beyond it the answer is ``unknown`` and
:mod:`mcsynth.checking.bmc` (SAT) is the tool.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np

from mcsynth.checking.fragment import (
    Atom, BAnd, BAtom, BConst, BExpr, BNot, cone, normalize,
)
from mcsynth.errors import SpecError, TimeoutExpired
from mcsynth.graphs import edge_index, scc_labels
from mcsynth.logic.ast import Formula, names, neg
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key

__all__ = ["Lasso", "SearchResult", "find_lasso", "is_valid", "Status", "cone_variables",
           "atom_cases"]

Status = Literal["sat", "unsat", "unknown"]
Value = bool | int | str


@dataclass(frozen=True)
class Lasso:
    """The word ``trace[:loop] (trace[loop:])^omega`` (valuations by name)."""

    trace: tuple[dict[str, Value], ...]
    loop: int


@dataclass(frozen=True)
class SearchResult:
    """``sat`` with a lasso, ``unsat``, or ``unknown`` with a reason."""

    status: Status
    lasso: Lasso | None = None
    reason: str = ""
    stats: dict[str, Any] = field(default_factory=dict, compare=False)


def cone_variables(atoms: Sequence[Atom], variables: Sequence[Variable]) -> list[Variable]:
    """The declared variables the atoms read, in declaration order."""
    want = cone(atoms)
    declared = {v.name for v in variables}
    missing = sorted(want - declared)
    if missing:
        raise SpecError(f'undeclared variable "{missing[0]}" in a checked formula; declared: '
                        + ", ".join(sorted(declared)))
    return [v for v in variables if v.name in want]


# ---------------------------------------------------------------------------
# cases: implicants of the Boolean structure, enumerated with a SAT solver


def _tseitin(e: BExpr, n_atoms: int) -> tuple[list[list[int]], int]:
    """CNF whose models restricted to variables 1..n_atoms are the models of ``e``."""
    clauses: list[list[int]] = []
    top = [n_atoms]

    def fresh() -> int:
        top[0] += 1
        return top[0]

    def enc(x: BExpr) -> int:
        if isinstance(x, BAtom):
            return x.index + 1
        if isinstance(x, BConst):
            v = fresh()
            clauses.append([v] if x.value else [-v])
            return v
        if isinstance(x, BNot):
            return -enc(x.arg)
        lits = [enc(a) for a in x.args]
        v = fresh()
        if isinstance(x, BAnd):
            for lit in lits:
                clauses.append([-v, lit])
            clauses.append([v] + [-lit for lit in lits])
        else:
            for lit in lits:
                clauses.append([v, -lit])
            clauses.append([-v] + lits)
        return v

    root = enc(e)
    clauses.append([root])
    return clauses, top[0]


def _justify(e: BExpr, truth: list[bool]) -> dict[int, bool]:
    """An implicant of ``e`` inside the model ``truth``: the atoms that make ``e`` true.

    One pass (a justification, as in ATPG and circuit SAT): a true AND needs
    all its children, a true OR one true child (the first), dually for false.
    """
    memo: dict[int, bool] = {}

    def value(x: BExpr) -> bool:
        k = id(x)
        v = memo.get(k)
        if v is None:
            if isinstance(x, BConst):
                v = x.value
            elif isinstance(x, BAtom):
                v = truth[x.index]
            elif isinstance(x, BNot):
                v = not value(x.arg)
            elif isinstance(x, BAnd):
                v = all([value(a) for a in x.args])
            else:
                v = any([value(a) for a in x.args])
            memo[k] = v
        return v

    out: dict[int, bool] = {}
    seen: set[tuple[int, bool]] = set()
    stack: list[tuple[BExpr, bool]] = [(e, True)]
    while stack:
        x, want = stack.pop()
        if (id(x), want) in seen:
            continue
        seen.add((id(x), want))
        if isinstance(x, BConst):
            continue
        if isinstance(x, BAtom):
            out[x.index] = want
        elif isinstance(x, BNot):
            stack.append((x.arg, not want))
        elif isinstance(x, BAnd) == want:
            # AND wanted true / OR wanted false: every child must agree
            stack.extend((a, want) for a in x.args)
        else:
            stack.append((next(a for a in x.args if value(a) == want), want))
    return out


class atom_cases:
    """Implicants (dict atom -> value) of ``e`` drawn from a SAT solver, one at a time.

    :meth:`next` gives a fresh implicant (``None`` when every model is
    covered or blocked); :meth:`block` excludes every model that agrees
    with a (possibly smaller) partial assignment.
    """

    def __init__(self, e: BExpr, n_atoms: int) -> None:
        from pysat.solvers import Solver
        self.e = e
        self.n = n_atoms
        cnf, _ = _tseitin(e, n_atoms)
        self.solver = Solver(name="minisat22", bootstrap_with=cnf)
        self.done = False

    def next(self) -> dict[int, bool] | None:
        if self.done or not self.solver.solve():
            self.close()
            return None
        model = self.solver.get_model() or []
        full = [i < len(model) and model[i] > 0 for i in range(self.n)]
        return _justify(self.e, full)

    def block(self, partial: dict[int, bool]) -> None:
        if not partial:
            self.done = True
            return
        self.solver.add_clause([-(i + 1) if v else (i + 1) for i, v in partial.items()])

    def close(self) -> None:
        self.done = True
        self.solver.delete()


# ---------------------------------------------------------------------------
# graph helpers


def _bfs(ptr: np.ndarray, to: np.ndarray, sources: np.ndarray,
         node_ok: np.ndarray) -> np.ndarray:
    """BFS parents (-1 unreached, self for sources) inside ``node_ok``."""
    n = ptr.shape[0] - 1
    parent = np.full(n, -1, dtype=np.int64)
    frontier = np.unique(sources[node_ok[sources]])
    parent[frontier] = frontier
    while frontier.size:
        eidx, own = edge_index(ptr, frontier)
        tgt = to[eidx]
        keep = node_ok[tgt] & (parent[tgt] < 0)
        tgt, first = np.unique(tgt[keep], return_index=True)
        parent[tgt] = own[keep][first]
        frontier = tgt
    return parent


def _walk_back(parent: np.ndarray, node: int) -> list[int]:
    out = [node]
    while parent[out[-1]] != out[-1]:
        out.append(int(parent[out[-1]]))
    return out[::-1]


# ---------------------------------------------------------------------------
# the explicit search


class _Space:
    """All valuations of the cone; per-atom truth on states and on state pairs."""

    def __init__(self, atoms: Sequence[Atom], cvars: list[Variable], max_states: int) -> None:
        sizes = [v.domain.size for v in cvars]
        self.n = int(np.prod(sizes, dtype=np.int64)) if sizes else 1
        if self.n > max_states:
            raise _TooLarge(f"{self.n} valuations of {len(cvars)} variables exceed the explicit "
                            f"limit of {max_states}")
        self.vars = cvars
        self.codes = np.zeros((self.n, len(cvars)), dtype=np.int64)
        if cvars:
            mesh = np.indices(sizes).reshape(len(cvars), -1).T
            for i, v in enumerate(cvars):
                self.codes[:, i] = mesh[:, i] + v.domain.lo
        vmap = {v.name: v for v in cvars}
        cur = {v.name: self.codes[:, i] for i, v in enumerate(cvars)}
        n = self.n
        self.state_mask: dict[int, np.ndarray] = {}
        self.pair_mask: dict[int, np.ndarray] = {}
        for i, a in enumerate(atoms):
            fn = compile_formula(a.body, vmap)
            if a.kind == "always":
                self.pair_mask[i] = self._pairs(a.body, fn, vmap)
            else:
                val = np.asarray(fn(cur), dtype=bool)
                self.state_mask[i] = np.broadcast_to(val, (n,))

    def _project(self, names_: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Index of each state's projection on ``names_``, and the projections' codes."""
        col = {v.name: i for i, v in enumerate(self.vars)}
        sizes = [self.vars[col[nm]].domain.size for nm in names_]
        idx = np.zeros(self.n, dtype=np.int64)
        for nm, sz in zip(names_, sizes):
            v = self.vars[col[nm]]
            idx = idx * sz + (self.codes[:, col[nm]] - v.domain.lo)
        total = int(np.prod(sizes, dtype=np.int64)) if sizes else 1
        grid = np.zeros((total, len(names_)), dtype=np.int64)
        if names_:
            mesh = np.indices(sizes).reshape(len(names_), -1).T
            for j, nm in enumerate(names_):
                grid[:, j] = mesh[:, j] + self.vars[col[nm]].domain.lo
        return idx, grid

    def _pairs(self, body: Formula, fn: Any, vmap: dict[str, Variable]) -> np.ndarray:
        """Truth on every (state, next state) pair, through a table over the names read."""
        read = names(body)
        cur_names = sorted(nm for nm, pr in read if not pr)
        nxt_names = sorted(nm for nm, pr in read if pr)
        ci, cg = self._project(cur_names)
        ni, ng = self._project(nxt_names)
        a: dict[str, np.ndarray] = {}
        for j, nm in enumerate(cur_names):
            a[nm] = np.repeat(cg[:, j], ng.shape[0])
        for j, nm in enumerate(nxt_names):
            a[key(nm, True)] = np.tile(ng[:, j], cg.shape[0])
        size = cg.shape[0] * ng.shape[0]
        table = np.broadcast_to(np.asarray(fn(a), dtype=bool), (size,)).reshape(
            cg.shape[0], ng.shape[0])
        return table[ci[:, None], ni[None, :]]

    def decode(self, states: Sequence[int],
               variables: Sequence[Variable]) -> tuple[dict[str, Value], ...]:
        col = {v.name: i for i, v in enumerate(self.vars)}
        out = []
        for s in states:
            out.append({v.name: v.domain.decode(int(self.codes[s, col[v.name]]) if v.name in col
                                                else v.domain.lo) for v in variables})
        return tuple(out)


class _TooLarge(Exception):
    pass


def _search_case(sp: _Space, atoms: Sequence[Atom],
                 case: dict[int, bool]) -> tuple[list[int], int] | None:
    n = sp.n
    init = np.ones(n, dtype=bool)
    edge = np.ones((n, n), dtype=bool)
    region = np.ones(n, dtype=bool)
    must_visit: list[np.ndarray] = []
    monitors: list[int] = []
    for i, val in case.items():
        a = atoms[i]
        if a.kind == "init":
            init &= sp.state_mask[i] if val else ~sp.state_mask[i]
        elif a.kind == "always":
            if val:
                edge &= sp.pair_mask[i]
            else:
                monitors.append(i)
        elif val:
            must_visit.append(sp.state_mask[i])
        else:
            region &= ~sp.state_mask[i]
    src, dst = np.nonzero(edge)
    src = src.astype(np.int64)
    dst = dst.astype(np.int64)
    k = len(monitors)
    bits = np.zeros(src.shape[0], dtype=np.int64)
    for b, i in enumerate(monitors):
        bits |= (~sp.pair_mask[i][src, dst]).astype(np.int64) << b
    full = (1 << k) - 1
    m = 1 << k
    # product graph (state, monitor bits); node id = state * m + bits
    psrc = np.repeat(src * m, m) + np.tile(np.arange(m), src.shape[0])
    pdst = np.repeat(dst * m, m) + (np.tile(np.arange(m), src.shape[0]) | np.repeat(bits, m))
    order = np.argsort(psrc, kind="stable")
    psrc, pdst = psrc[order], pdst[order]
    pn = n * m
    ptr = np.zeros(pn + 1, dtype=np.int64)
    np.add.at(ptr, psrc + 1, 1)
    ptr = np.cumsum(ptr)
    starts = np.nonzero(init)[0] * m
    parent = _bfs(ptr, pdst, starts.astype(np.int64), np.ones(pn, dtype=bool))
    reach_full = np.zeros(n, dtype=bool)
    reach_full[:] = parent[np.arange(n) * m + full] >= 0
    inside = reach_full & region
    e_ok = inside[src] & inside[dst]
    s_in, d_in = src[e_ok], dst[e_ok]
    labels = scc_labels(n, s_in, d_in)
    ncomp = int(labels.max()) + 1 if n else 0
    size = np.bincount(labels[inside], minlength=ncomp)
    good = size > 1
    good[labels[s_in[s_in == d_in]]] = True
    members_any = np.zeros(ncomp, dtype=bool)
    members_any[labels[inside]] = True
    good &= members_any
    for mv in must_visit:
        hit = np.zeros(ncomp, dtype=bool)
        hit[labels[inside & mv]] = True
        good &= hit
    if not good.any():
        return None
    # the entry closest to an initial state gives the shortest prefix
    cand = np.nonzero(inside & good[labels])[0]
    depth = np.array([len(_walk_back(parent, int(v) * m + full)) for v in cand[:64]])
    entry = int(cand[:64][int(np.argmin(depth))])
    comp = labels == labels[entry]
    comp &= inside
    prefix = [p // m for p in _walk_back(parent, entry * m + full)]
    # cycle inside the component through one state of each positive GF atom
    sub_src, sub_dst = s_in[comp[s_in] & comp[d_in]], d_in[comp[s_in] & comp[d_in]]
    order2 = np.argsort(sub_src, kind="stable")
    sub_src, sub_dst = sub_src[order2], sub_dst[order2]
    cptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(cptr, sub_src + 1, 1)
    cptr = np.cumsum(cptr)
    cycle: list[int] = []
    here = entry
    for mv in must_visit:
        if mv[here] or any(mv[j] for j in cycle):
            continue
        w = int(np.nonzero(comp & mv)[0][0])
        cycle += _segment(cptr, sub_dst, comp, here, w, False)
        here = w
    cycle += _segment(cptr, sub_dst, comp, here, entry, not cycle)
    return prefix + cycle[:-1], len(prefix) - 1


def _segment(ptr: np.ndarray, to: np.ndarray, ok: np.ndarray, src: int, dst: int,
             at_least_one: bool) -> list[int]:
    if src == dst and not at_least_one:
        return []
    starts = to[ptr[src]:ptr[src + 1]]
    if dst in set(starts.tolist()):
        return [dst]
    parent = _bfs(ptr, to, starts, ok)
    return _walk_back(parent, dst)


def find_lasso(f: Formula, variables: Sequence[Variable], *, max_states: int = 2048,
               timeout: float | None = None) -> SearchResult:
    """Search a lasso satisfying ``f`` over ``variables`` (see module docstring)."""
    t0 = time.monotonic()
    e, atoms = normalize(f)
    cvars = cone_variables(atoms, variables)
    try:
        sp = _Space(atoms, cvars, max_states)
    except _TooLarge as exc:
        return SearchResult("unknown", reason=str(exc))
    cases = 0
    gen = atom_cases(e, len(atoms))
    while True:
        case = gen.next()
        if case is None:
            break
        cases += 1
        if timeout is not None and time.monotonic() - t0 > timeout:
            gen.close()
            raise TimeoutExpired(f"lasso search: no answer within {timeout:g} s")
        found = _search_case(sp, atoms, case)
        if found is not None:
            states, loop = found
            gen.close()
            return SearchResult("sat", Lasso(sp.decode(states, variables), loop),
                                stats={"cases": cases, "states": sp.n,
                                       "seconds": time.monotonic() - t0})
        gen.block(_core(sp, atoms, case))
    return SearchResult("unsat", stats={"cases": cases, "states": sp.n,
                                        "seconds": time.monotonic() - t0})


def _core(sp: "_Space", atoms: Sequence[Atom], case: dict[int, bool]) -> dict[int, bool]:
    """A subset of a refuted case that is refuted already (deletion), to block more models."""
    core = dict(case)
    # small cases are cheaper to enumerate than to shrink
    if len(core) <= 4:
        return core
    for i in sorted(core, key=lambda j: (atoms[j].kind != "init", j)):
        val = core.pop(i)
        if _search_case(sp, atoms, core) is not None:
            core[i] = val
    return core


def is_valid(f: Formula, variables: Sequence[Variable], **kw: Any) -> SearchResult:
    """Validity of ``f``: ``unsat`` of its negation; a ``sat`` lasso is a counterexample."""
    return find_lasso(neg(f), variables, **kw)

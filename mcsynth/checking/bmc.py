"""SAT bounded model checking of the contract fragment, with a completeness bound.

:func:`find_lasso_bmc` looks for a lasso of exactly ``k`` states
``s_0 .. s_{k-1}`` with a loop back to ``s_l`` that satisfies a formula of
:mod:`mcsynth.checking.fragment` (Biere, Cimatti, Clarke and Zhu, TACAS
1999; the loop selector and ``in-loop`` encoding of Biere, Heljanko,
Junttila, Latvala and Schuppan, LMCS 2006):

* each variable is one-hot encoded per position; position ``k`` is a copy
  of the loop state, so every step ``s_t -> s_{t+1}``, ``t < k``, includes
  the back edge;
* ``init p`` is ``p(s_0)``; ``G s`` is ``AND_t s(s_t, s_{t+1})``; ``GF p`` is
  ``OR_t (in_loop_t & p(s_t))``; the Boolean structure is Tseitin-encoded,
  so the solver does the case split the explicit checker enumerates;
* comparisons and arithmetic become truth tables over the variables they
  read; ``x = c`` is the one-hot literal itself.

A lasso ``p L^omega`` with ``|p| + |L| <= k`` is also a lasso of exactly
``k`` states (unwind the loop), so one query per bound suffices.  Bounds
grow by doubling up to the completeness bound ``(S + R + 2) * N`` (``N``
valuations of the cone, ``S`` safety and ``R`` recurrence atoms: a witness
needs at most ``S + 1`` simple paths before the loop and ``R + 1`` in it);
when that exceeds ``max_bound`` and no lasso was found the answer is
``unknown``.

Queries share one incremental SAT instance per bound (:class:`Pool`): the
obligations of a system file ask about the same clauses over and over, so
each atom is encoded once per process and the solver keeps what it learned;
a query is its Boolean structure under an activation literal (the
assumption-based incremental scheme of Eén and Sörensson, *Temporal
induction by incremental SAT solving*, BMC 2003).
"""

from __future__ import annotations

import atexit
import itertools
import time
from typing import Any, Sequence

import numpy as np

from mcsynth.checking.fragment import Atom, BAnd, BAtom, BConst, BExpr, BNot, _names_of, normalize
from mcsynth.checking.lasso import Lasso, SearchResult, cone_variables
from mcsynth.errors import SpecError, TimeoutExpired
from mcsynth.logic.ast import Const, Formula, Name, Op, names, neg
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key

__all__ = ["find_lasso_bmc", "is_valid_bmc", "completeness_bound", "Encoder", "Pool", "pool",
           "reset_pools"]

_TABLE_LIMIT = 1 << 20


def completeness_bound(atoms: Sequence[Atom], cvars: Sequence[Variable]) -> int:
    n = 1
    for v in cvars:
        n *= v.domain.size
    s = sum(a.kind == "always" for a in atoms)
    r = sum(a.kind == "recur" for a in atoms)
    return (s + r + 2) * n


class _Enc:
    """CNF of a k-state lasso (or, with ``lasso=False``, of k + 1 unconstrained states)."""

    def __init__(self, cvars: Sequence[Variable], k: int, lasso: bool = True,
                 one_hot: bool = True) -> None:
        self.k = k
        self.one_hot = one_hot
        self.vars = list(cvars)
        self.vmap = {v.name: v for v in cvars}
        self.clauses: list[list[int]] = []
        self.top = 0
        # one-hot value literals, positions 0..k (k = copy of the loop state)
        self.val: dict[str, list[list[int]]] = {}
        for v in self.vars:
            rows = []
            for _t in range(k + 1):
                lits = [self.fresh() for _ in range(v.domain.size)]
                if one_hot:
                    self.exactly_one(lits)
                rows.append(lits)
            self.val[v.name] = rows
        self.true = self.fresh()
        self.clauses.append([self.true])
        self.loop = [self.fresh() for _ in range(k)] if lasso else []
        if lasso:
            self.exactly_one(self.loop)
        for j in range(len(self.loop)):
            for v in self.vars:
                for a, b in zip(self.val[v.name][j], self.val[v.name][k]):
                    self.clauses.append([-self.loop[j], -a, b])
        self.in_loop: list[int] = []
        prev = None
        for j in range(len(self.loop)):
            cur = self.loop[j] if prev is None else self.or_([prev, self.loop[j]])
            self.in_loop.append(cur)
            prev = cur
        # keyed by node identity: hashing formula trees is linear in their size,
        # and every node stays alive while the encoder runs
        self.tables: dict[int, tuple[list[tuple[str, bool]], np.ndarray, np.ndarray]] = {}
        self.cache: dict[tuple[int, int], int] = {}
        self.alive: list[Formula] = []

    def fresh(self) -> int:
        self.top += 1
        return self.top

    def exactly_one(self, lits: list[int]) -> None:
        self.clauses.append(list(lits))
        if len(lits) <= 6:
            for a, b in itertools.combinations(lits, 2):
                self.clauses.append([-a, -b])
            return
        # sequential counter (Sinz 2005) for at-most-one
        s = [self.fresh() for _ in lits[:-1]]
        self.clauses.append([-lits[0], s[0]])
        for i in range(1, len(lits) - 1):
            self.clauses.append([-lits[i], s[i]])
            self.clauses.append([-s[i - 1], s[i]])
            self.clauses.append([-lits[i], -s[i - 1]])
        self.clauses.append([-lits[-1], -s[-1]])

    def and_(self, lits: list[int]) -> int:
        if not lits:
            return self.true
        if len(lits) == 1:
            return lits[0]
        v = self.fresh()
        for lit in lits:
            self.clauses.append([-v, lit])
        self.clauses.append([v] + [-lit for lit in lits])
        return v

    def or_(self, lits: list[int]) -> int:
        if not lits:
            return -self.true
        if len(lits) == 1:
            return lits[0]
        v = self.fresh()
        for lit in lits:
            self.clauses.append([v, -lit])
        self.clauses.append([-v] + lits)
        return v

    def iff(self, a: int, b: int) -> int:
        return self.or_([self.and_([a, b]), self.and_([-a, -b])])

    # -- propositional bodies at position t (primes read position t + 1)
    def prop(self, f: Formula, t: int) -> int:
        ck = (id(f), t)
        hit = self.cache.get(ck)
        if hit is not None:
            return hit
        out = self._prop(f, t)
        self.cache[ck] = out
        self.alive.append(f)
        return out

    def _prop(self, f: Formula, t: int) -> int:
        if isinstance(f, Const) and isinstance(f.value, bool):
            return self.true if f.value else -self.true
        if isinstance(f, Name):
            v = self.vmap[f.name]
            if v.domain.is_bool:
                return self.val[f.name][t + f.primed][1]
            raise SpecError(f'"{f.name}" is not Boolean', f.loc)
        assert isinstance(f, Op)
        op = f.op
        if op == "!":
            return -self.prop(f.args[0], t)
        if op == "&":
            return self.and_([self.prop(a, t) for a in f.args])
        if op == "|":
            return self.or_([self.prop(a, t) for a in f.args])
        if op == "->":
            return self.or_([-self.prop(f.args[0], t), self.prop(f.args[1], t)])
        if op == "<->":
            return self.iff(self.prop(f.args[0], t), self.prop(f.args[1], t))
        if op == "^":
            return -self.iff(self.prop(f.args[0], t), self.prop(f.args[1], t))
        if op in ("=", "!=") and isinstance(f.args[0], Name) and isinstance(f.args[1], Const):
            lit = self._value_literal(f.args[0], f.args[1], t)
            if lit is not None:
                return lit if op == "=" else -lit
        return self._table(f, t)

    def _value_literal(self, n: Name, c: Const, t: int) -> int | None:
        v = self.vmap[n.name]
        d = v.domain
        val = c.value
        if isinstance(val, bool):
            return None
        if isinstance(val, str):
            if not d.is_enum or val not in d.values:
                return None
            code = d.values.index(val)
        else:
            code = val
        if not d.lo <= code <= d.hi:
            return -self.true
        return self.val[n.name][t + n.primed][code - d.lo]

    def _table(self, f: Formula, t: int) -> int:
        tab = self.tables.get(id(f))
        if tab is None:
            reads = sorted(names(f))
            sizes = [self.vmap[nm].domain.size for nm, _ in reads]
            total = int(np.prod(sizes, dtype=np.int64)) if sizes else 1
            if total > _TABLE_LIMIT:
                raise SpecError(f"bmc: a subformula reads {total} joint values, too many "
                                "to tabulate", f.loc)
            mesh = (np.indices(sizes).reshape(len(reads), -1).T if reads
                    else np.zeros((1, 0), dtype=np.int64))
            a = {key(nm, pr): mesh[:, i] + self.vmap[nm].domain.lo
                 for i, (nm, pr) in enumerate(reads)}
            truth = np.broadcast_to(np.asarray(compile_formula(f, self.vmap)(a), dtype=bool),
                                    (total,))
            tab = (reads, mesh, truth)
            self.tables[id(f)] = tab
            self.alive.append(f)
        reads, mesh, truth = tab
        if truth.all():
            return self.true
        if not truth.any():
            return -self.true
        y = self.fresh()
        for row, tv in zip(mesh, truth):
            cl = [-self.val[nm][t + pr][int(c)] for (nm, pr), c in zip(reads, row)]
            cl.append(y if tv else -y)
            self.clauses.append(cl)
        return y

    def atom(self, a: Atom) -> int:
        if a.kind == "init":
            return self.inst(a.body, 0)
        if a.kind == "always":
            return self.and_([self.inst(a.body, t) for t in range(self.k)])
        return self.or_([self.and_([self.in_loop[t], self.inst(a.body, t)])
                         for t in range(self.k)])

    def inst(self, f: Formula, t: int) -> int:
        """``prop(f, t)`` by instantiating a cached CNF template of ``f``."""
        read = _names_of(f)
        dkey = tuple((nm, self.vmap[nm].domain) for nm in sorted(read))
        tk = (id(f), dkey)
        hit = _TEMPLATES.get(tk)
        if hit is None or hit[0] is not f:
            hit = (f, _template(f, [self.vmap[nm] for nm in sorted(read)]))
            if len(_TEMPLATES) > 100000:
                _TEMPLATES.clear()
            _TEMPLATES[tk] = hit
        slots, clauses, out, n_aux = hit[1]
        base = self.top
        true, val = self.true, self.val
        m = [0] + [true if sl == "true" else base + sl if isinstance(sl, int)
                   else val[sl[0]][t + sl[1]][sl[2]] for sl in slots[1:]]
        self.top += n_aux
        self.clauses.extend([[m[x] if x > 0 else -m[-x] for x in cl] for cl in clauses])
        return m[out] if out > 0 else -m[-out]

    def bexpr(self, e: BExpr, atom_lits: list[int]) -> int:
        if isinstance(e, BConst):
            return self.true if e.value else -self.true
        if isinstance(e, BAtom):
            return atom_lits[e.index]
        if isinstance(e, BNot):
            return -self.bexpr(e.arg, atom_lits)
        lits = [self.bexpr(a, atom_lits) for a in e.args]
        return self.and_(lits) if isinstance(e, BAnd) else self.or_(lits)

    def decode(self, model: list[int], only: Sequence[Variable] | None = None
               ) -> tuple[list[dict[str, int]], int]:
        pos = {lit for lit in model if lit > 0}
        states = []
        for t in range(self.k):
            s = {}
            for v in (self.vars if only is None else only):
                idx = [i for i, lit in enumerate(self.val[v.name][t]) if lit in pos]
                s[v.name] = idx[0] + v.domain.lo
            states.append(s)
        loop = [j for j, lit in enumerate(self.loop) if lit in pos][0]
        return states, loop


Encoder = _Enc


class _LazyEnc(_Enc):
    """An :class:`_Enc` whose variables are added on first use (see :class:`Pool`)."""

    def __init__(self, k: int, lasso: bool = True) -> None:
        super().__init__((), k, lasso)

    def ensure(self, v: Variable) -> bool:
        """Add ``v`` (one-hot rows, loop copies); False if its name has another domain."""
        old = self.vmap.get(v.name)
        if old is not None:
            return old.domain == v.domain
        self.vars.append(v)
        self.vmap[v.name] = v
        rows = []
        for _t in range(self.k + 1):
            lits = [self.fresh() for _ in range(v.domain.size)]
            self.exactly_one(lits)
            rows.append(lits)
        self.val[v.name] = rows
        for j, sel in enumerate(self.loop):
            for a, b in zip(rows[j], rows[self.k]):
                self.clauses.append([-sel, -a, b])
        return True


class Pool:
    """One incremental SAT instance for every query of one shape (a bound ``k``).

    The obligations of a system file ask about the same clauses again and
    again (C_S's assumptions occur in every relation with C_S), so the CNF of
    each atom at each position is built once per process and the solver keeps
    what it learned.  Each query adds its Boolean structure under a fresh
    activation literal and solves under that assumption; afterwards the
    literal is fixed false, which satisfies the query's root clause for good.
    Everything else in the instance is definitional (one-hot values, loop
    copies, Tseitin definitions of atoms), hence satisfiable together with
    any later query: sharing it changes no answer.
    """

    MAX_VARS = 4_000_000

    def __init__(self, k: int, lasso: bool) -> None:
        from pysat.solvers import Solver
        self.enc = _LazyEnc(k, lasso)
        self.solver = Solver(name="minisat22")
        self.atoms: dict[int, tuple[Atom, int]] = {}
        self.bodies: dict[int, tuple[Formula, int]] = {}
        self.selectors: dict[tuple[int, bool], tuple[Formula, int]] = {}

    def admit(self, cvars: Sequence[Variable]) -> bool:
        return all(self.enc.ensure(v) for v in cvars)

    def flush(self) -> None:
        if self.enc.clauses:
            self.solver.append_formula(self.enc.clauses)
            self.enc.clauses = []

    def atom(self, a: Atom) -> int:
        hit = self.atoms.get(id(a))
        if hit is not None and hit[0] is a:
            return hit[1]
        lit = self.enc.atom(a)
        self.atoms[id(a)] = (a, lit)
        return lit

    def body(self, f: Formula) -> int:
        """The literal of a propositional body at position 0 (the lemmas' one step)."""
        hit = self.bodies.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        lit = self.enc.inst(f, 0)
        self.bodies[id(f)] = (f, lit)
        return lit

    def selector(self, f: Formula, positive: bool) -> int:
        """A literal that, assumed, asserts the body ``f`` (or its negation)."""
        hit = self.selectors.get((id(f), positive))
        if hit is not None and hit[0] is f:
            return hit[1]
        lit = self.body(f)
        sel = self.enc.fresh()
        self.enc.clauses.append([-sel, lit if positive else -lit])
        self.selectors[(id(f), positive)] = (f, sel)
        return sel

    def solve(self, assumptions: list[int]) -> bool:
        self.flush()
        return bool(self.solver.solve(assumptions=assumptions))

    def query(self, e: BExpr, atoms: Sequence[Atom]) -> list[int] | None:
        """A model of ``e`` over ``atoms`` (already admitted), or None."""
        lits = [self.atom(a) for a in atoms]
        root = self.enc.bexpr(e, lits)
        act = self.enc.fresh()
        self.enc.clauses.append([-act, root])
        try:
            if self.solve([act]):
                return list(self.solver.get_model() or [])
            return None
        finally:
            self.enc.clauses.append([-act])

    def close(self) -> None:
        self.solver.delete()


_POOLS: dict[tuple[int, bool], Pool] = {}


def pool(k: int, lasso: bool, cvars: Sequence[Variable]) -> Pool:
    """The shared :class:`Pool` of bound ``k`` holding ``cvars`` (a fresh one if it cannot)."""
    p = _POOLS.get((k, lasso))
    if p is not None and (p.enc.top > Pool.MAX_VARS or not p.admit(cvars)):
        p.close()
        p = None
    if p is None:
        p = Pool(k, lasso)
        p.admit(cvars)
        _POOLS[(k, lasso)] = p
    return p


def reset_pools() -> None:
    """Drop the shared SAT instances (memory, or a fresh start in tests)."""
    for p in _POOLS.values():
        p.close()
    _POOLS.clear()


# the solvers are C objects: free them before the interpreter tears pysat down
atexit.register(reset_pools)

# CNF templates of propositional bodies, by (formula identity, domains read):
# slots (None, "true", an aux number, or (name, primed, value index)), clauses
# over slot numbers, the output slot, and the number of aux variables
_Template = tuple[list[Any], list[list[int]], int, int]
_TEMPLATES: dict[tuple[int, tuple[Any, ...]], tuple[Formula, _Template]] = {}


def _template(f: Formula, read_vars: list[Variable]) -> _Template:
    # the value literals become slots mapped to the instance's own (already
    # one-hot constrained) literals, so the template needs no constraint on them
    enc = _Enc(read_vars, 1, lasso=False, one_hot=False)
    n0 = len(enc.clauses)
    top0 = enc.top
    out = enc.prop(f, 0)
    slots: list[Any] = [None] * (enc.top + 1)
    for v in read_vars:
        for pos in (0, 1):
            for c, lit in enumerate(enc.val[v.name][pos]):
                slots[lit] = (v.name, pos, c)
    slots[enc.true] = "true"
    n_aux = 0
    for i in range(top0 + 1, enc.top + 1):
        n_aux += 1
        slots[i] = n_aux
    # renumber densely: only the variables the clauses use are mapped per instance
    clauses = enc.clauses[n0:]
    used = sorted({abs(x) for cl in clauses for x in cl} | {abs(out)})
    dense = {u: i + 1 for i, u in enumerate(used)}
    dslots: list[Any] = [None] + [slots[u] for u in used]
    dclauses = [[dense[x] if x > 0 else -dense[-x] for x in cl] for cl in clauses]
    dout = dense[out] if out > 0 else -dense[-out]
    return dslots, dclauses, dout, n_aux


def _schedule(bound: int) -> list[int]:
    # a lasso of at most k states is also one of exactly k (see the module
    # docstring), so k = 1 is covered by k = 2
    ks, k = [], 2 if bound >= 2 else 1
    while k < bound:
        ks.append(k)
        k *= 2
    ks.append(bound)
    return ks


def find_lasso_bmc(f: Formula, variables: Sequence[Variable], *, max_bound: int = 96,
                   timeout: float | None = None, start: int = 2) -> SearchResult:
    """Search a lasso satisfying ``f`` by SAT (see module docstring)."""
    t0 = time.monotonic()
    e, atoms = normalize(f)
    cvars = cone_variables(atoms, variables)
    complete = completeness_bound(atoms, cvars)
    bound = min(complete, max_bound)
    for k in [k for k in _schedule(bound) if k >= min(start, bound)]:
        if timeout is not None and time.monotonic() - t0 > timeout:
            raise TimeoutExpired(f"bmc: no answer within {timeout:g} s")
        p = pool(k, True, cvars)
        model = p.query(e, atoms)
        if model is not None:
            states, loop = p.enc.decode(model, cvars)
            trace = tuple(
                {v.name: v.domain.decode(st.get(v.name, v.domain.lo)) for v in variables}
                for st in states)
            return SearchResult("sat", Lasso(trace, loop),
                                stats={"bound": k, "completeness_bound": complete,
                                       "seconds": time.monotonic() - t0})
    stats: dict[str, Any] = {"bound": bound, "completeness_bound": complete,
                             "seconds": time.monotonic() - t0}
    if bound < complete:
        return SearchResult("unknown", reason=f"no lasso up to {bound} states; completeness "
                            f"needs {complete}", stats=stats)
    return SearchResult("unsat", stats=stats)


def is_valid_bmc(f: Formula, variables: Sequence[Variable], **kw: Any) -> SearchResult:
    """Validity of ``f`` by BMC: ``unsat`` of its negation, else a counterexample lasso."""
    return find_lasso_bmc(neg(f), variables, **kw)

"""Realizability of a GR(1) contract without system goals, by a controlled invariant.

A contract whose guarantees have no justice part (``[]<>``) is a safety
game: the system wins iff it can answer every legal environment move
forever.  The world contract C_E of Spellini et al. (CODES+ISSS 2019,
section 4) is one: every robot's next cell follows from its command, the
occupancy and the cells of the robots with a lower index (the conflict
resolution), and "no two robots in one cell" must hold after every step.
Its game has 10^6-10^7 states with 5^5 inputs each, too many to enumerate,
and its transition relation is too large for a monolithic BDD; but the
reason it is realizable is local, and SAT can check that reason.

:func:`prove_safety_realizable` looks for a proof of this shape:

* **Invariant** ``Inv(y)``: the system safety clauses that read next
  values of outputs only (``!(p1' = c & p2' = c)``, ``free_c' <-> ...``),
  read on the current state -- each holds after every system step by
  definition -- and a box of the values each output can reach
  (:func:`_reachable_box`; a robot never stands on an obstacle).
* **Initial step**: for every initial input valuation ``x0`` (``env_init``)
  some output valuation ``y0`` satisfies ``sys_init`` and ``Inv``
  (``ALL_ENV_EXIST_SYS_INIT``, the engines' default).
* **Answer step**, one block of outputs at a time (the outputs one clause
  defines together, such as a robot's four sensors).  The blocks are
  ordered ``y_1 .. y_n`` so that a clause defining ``y_i'`` reads only
  earlier primed outputs (a topological order of the guards'
  dependencies), and
  each system safety clause goes to the latest output it primes (``D_i``;
  ``D_0`` for clauses priming none).  For every state in ``Inv``, every
  next input allowed by ``env_safety`` and every choice of ``y_1'..y_{i-1}'``
  meeting ``D_1..D_{i-1}``, some value of ``y_i'`` meets ``D_i`` -- a
  forall-exists question whose single existential variable has a small
  domain, so it is decided by expanding it (``\\/_v D_i[y_i' := v]``; the
  universal expansion of QBF, Biere, *Resolve and expand*, SAT 2004) and
  asking one SAT query: ``Inv & rho_e & D_<i & /\\_v !D_i[y_i' := v]`` must
  be unsatisfiable.  ``D_0`` must follow from ``Inv & rho_e``.

If every query is unsatisfiable the system wins: it picks ``y0`` by the
initial step, and then ``y_1' .. y_n'`` in order, each by its answer step;
the answer meets every ``D_i``, i.e. all of ``rho_s``, and so lands in
``Inv`` again.  A play on which the environment breaks ``env_safety`` is
won anyway, and with no system justice nothing else is asked (Bloem et
al., *Synthesis of Reactive(1) Designs*, JCSS 2012: the winning condition
with empty ``Js``).  This is the controlled-invariant argument of safety
control (Ramadge and Wonham; Maler, Pnueli and Sifakis, STACS 1995), with
the invariant guessed from the spec and every proof obligation discharged
by a SAT solver; the answer strategy is the one the queries describe.

Only a proof is looked for: when a query is satisfiable (the invariant may
be too weak, the order wrong, or the game lost) the answer is ``None`` and
the caller asks the engines.  The proof is never the only evidence that
tests see: they compare it with the explicit engine on every contract both
can decide.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

from mcsynth.engines.bitblast import CnfAlg, Compiler, Term, bits_needed, make_var_bits
from mcsynth.errors import TimeoutExpired
from mcsynth.logic.ast import Const, Formula, Name, Op, names, walk
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["InvariantProof", "prove_safety_realizable", "answer_order", "INIT_LIMIT",
           "BLOCK_LIMIT"]

#: initial input valuations enumerated for the initial step (more: no proof)
INIT_LIMIT = 4096
#: joint values of a block of outputs answered together (expanded in one query)
BLOCK_LIMIT = 256


@dataclass(frozen=True)
class InvariantProof:
    """What was proved: the order of outputs and the size of each step."""

    invariant: tuple[Clause, ...]
    order: tuple[str, ...]
    queries: int
    initial_inputs: int
    seconds: float
    stats: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        return (f"controlled invariant of {len(self.invariant)} clauses; outputs answered in "
                f"the order {', '.join(self.order[:6])}{', ...' if len(self.order) > 6 else ''}; "
                f"{self.queries} SAT queries, {self.initial_inputs} initial input valuations")


def _primed_outputs(f: Formula, outs: set[str]) -> set[str]:
    return {n for n, p in names(f) if p and n in outs}


def _unprime(f: Formula) -> Formula:
    if isinstance(f, Name):
        return Name(f.name, False, f.loc) if f.primed else f
    if isinstance(f, Op):
        return Op(f.op, tuple(_unprime(a) for a in f.args), f.loc)
    return f


def _next_only(f: Formula) -> bool:
    """Reads next values only (and at least one)."""
    seen = [p for n in walk(f) if isinstance(n, Name) for p in (n.primed,)]
    return bool(seen) and all(seen)


def _defined(body: Formula, outs: set[str]) -> tuple[set[str], list[Formula]]:
    """Outputs a conjunct of ``body`` gives a next value (``y'``, ``!y'``, ``y' = e``,
    ``y' <-> e``), and the formulas those definitions read."""
    heads: set[str] = set()
    reads: list[Formula] = []
    for c in (body.args if isinstance(body, Op) and body.op == "&" else (body,)):
        lit = c.args[0] if isinstance(c, Op) and c.op == "!" else c
        if isinstance(lit, Name) and lit.primed and lit.name in outs:
            heads.add(lit.name)
            continue
        if isinstance(c, Op) and c.op in ("=", "<->") and len(c.args) == 2:
            a, b = c.args
            if not (isinstance(a, Name) and a.primed and a.name in outs):
                a, b = b, a
            if isinstance(a, Name) and a.primed and a.name in outs:
                heads.add(a.name)
                reads.append(b)
                continue
        reads.append(c)
    return heads, reads


def answer_order(spec: GR1Spec) -> tuple[tuple[str, ...], ...]:
    """Blocks of outputs, ordered so that a definition reads only earlier blocks, where possible.

    In ``g -> b`` (or a clause ``b``) the outputs that conjuncts of ``b``
    define (``y' = e``, ``y' <-> e``, ``y'``, ``!y'``) form one block (they
    are answered together, up to :data:`BLOCK_LIMIT` joint values), which
    depends on the primed outputs that ``g`` and the rest of ``b`` read.
    Kahn's algorithm, ties broken by declaration order, a cycle by the block
    with fewest unplaced dependencies.  Any order gives a sound proof; this
    one makes the natural proof findable.
    """
    outs = [v.name for v in spec.outputs]
    out_set = set(outs)
    size = {v.name: v.domain.size for v in spec.outputs}
    parent = {y: y for y in outs}

    def find(y: str) -> str:
        while parent[y] != y:
            parent[y] = parent[parent[y]]
            y = parent[y]
        return y

    members: dict[str, list[str]] = {y: [y] for y in outs}
    edges: list[tuple[set[str], set[str]]] = []
    for c in spec.sys_safety:
        f = c.formula
        guard, body = (f.args[0], f.args[1]) if isinstance(f, Op) and f.op == "->" \
            else (None, f)
        heads, reads = _defined(body, out_set)
        if not heads:
            continue
        used = set().union(*(_primed_outputs(r, out_set) for r in reads)) if reads else set()
        if guard is not None:
            used |= _primed_outputs(guard, out_set)
        edges.append((heads, used))
        roots = sorted({find(y) for y in heads}, key=outs.index)
        for r in roots[1:]:
            a, b = find(roots[0]), find(r)
            joint = 1
            for y in members[a] + members[b]:
                joint *= size[y]
            if a != b and joint <= BLOCK_LIMIT:
                parent[b] = a
                members[a] += members.pop(b)
    blocks = [tuple(sorted(m, key=outs.index)) for r, m in members.items() if find(r) == r]
    blocks.sort(key=lambda b: outs.index(b[0]))
    deps: dict[str, set[str]] = {find(y): set() for y in outs}
    for heads, used in edges:
        for y in heads:
            deps[find(y)] |= {find(u) for u in used} - {find(y)}
    order: list[tuple[str, ...]] = []
    placed: set[str] = set()
    while len(order) < len(blocks):
        left = [b for b in blocks if find(b[0]) not in placed]
        pick = min(left, key=lambda b: len(deps[find(b[0])] - placed))
        order.append(pick)
        placed.add(find(pick[0]))
    return tuple(order)


class _Sat:
    """One incremental solver, the current and next copies of every variable."""

    def __init__(self, spec: GR1Spec) -> None:
        from pysat.solvers import Solver
        self.solver = Solver(name="minisat22")
        self.top = 0
        self.alg = CnfAlg(self.solver.add_clause, self.new_var)
        self.vmap = {v.name: v for v in spec.variables}
        self.comp = Compiler(self.alg, self.vmap)
        self.env: dict[str, Term] = {}
        self.bits: dict[str, list[int]] = {}
        for v in spec.variables:
            for primed in (False, True):
                w = max(bits_needed(v.domain), 1) if v.domain.is_bool else bits_needed(v.domain)
                bits = [self.new_var() for _ in range(w)]
                vb = make_var_bits(self.alg, v, bits)
                self.solver.add_clause([vb.domain_ok])
                key = v.name + ("'" if primed else "")
                self.env[key] = vb.term()
                self.bits[key] = bits
        self.queries = 0
        self._reads_memo: dict[int, tuple[Formula, set[str]]] = {}
        self._sym_memo: dict[int, tuple[Formula, int]] = {}

    def new_var(self) -> int:
        self.top += 1
        return self.top

    def lit(self, f: Formula, env: dict[str, Term] | None = None) -> int:
        return int(self.comp.formula(f, self.env if env is None else env))

    def lit_fixed(self, f: Formula, fixed: dict[str, int], memo: dict[int, Any]) -> int:
        """``lit(f)`` with the primed outputs in ``fixed`` set to codes.

        The Boolean skeleton above the atoms that read a fixed name is
        rebuilt; every subformula that reads none keeps the literal it has in
        the symbolic encoding (``memo``, by node identity, holds it), so
        expanding a block over its values re-encodes only the atoms it reads.
        """
        key = id(f)
        hit = memo.get(key)
        if hit is not None and hit[0] is f:
            return int(hit[1])
        if not (self._reads(f) & fixed.keys()):
            sym = self._sym_memo.get(key)
            if sym is None or sym[0] is not f:
                sym = self._sym_memo[key] = (f, self.lit(f))
            out = sym[1]
        elif isinstance(f, Name):
            out = self.alg.true if fixed[f.name + "'"] else self.alg.false
        elif isinstance(f, Op) and f.op in ("=", "!=") and isinstance(f.args[0], Name) \
                and isinstance(f.args[1], Const) and not isinstance(f.args[1].value, bool) \
                and f.args[0].name + "'" in fixed and f.args[0].primed:
            # the common atom y' = c: decided by the value itself
            v = self.vmap[f.args[0].name]
            same = v.domain.decode(fixed[f.args[0].name + "'"]) == f.args[1].value
            out = self.alg.true if same == (f.op == "=") else self.alg.false
        elif isinstance(f, Op) and f.op in ("!", "&", "|", "->", "<->", "^"):
            args = [self.lit_fixed(a, fixed, memo) for a in f.args]
            alg = self.alg
            if f.op == "!":
                out = -args[0]
            elif f.op == "&":
                out = alg.and_(args)
            elif f.op == "|":
                out = alg.or_(args)
            elif f.op == "->":
                out = alg.or_([-args[0], args[1]])
            else:
                out = alg.iff(args[0], args[1])
                out = out if f.op == "<->" else -out
        else:
            env = dict(self.env)
            for name, code in fixed.items():
                env[name] = self.comp.const_term(self.vmap[name[:-1]], code)
            out = self.lit(f, env)
        memo[key] = (f, out)
        return out

    def _reads(self, f: Formula) -> set[str]:
        """Primed names ``f`` reads, as env keys (``y'``); memoized by identity."""
        hit = self._reads_memo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]  # type: ignore[no-any-return]
        out = {n + "'" for n, p in names(f) if p}
        self._reads_memo[id(f)] = (f, out)
        return out

    def holds(self, lit: int) -> None:
        self.solver.add_clause([lit])

    def sat(self, assumptions: Sequence[int]) -> bool:
        self.queries += 1
        return bool(self.solver.solve(assumptions=list(assumptions)))

    def values(self, vs: Sequence[Variable], primed: bool) -> dict[str, int]:
        """The model's codes of ``vs``."""
        model = set(self.solver.get_model() or ())
        out: dict[str, int] = {}
        for v in vs:
            bits = self.bits[v.name + ("'" if primed else "")]
            off = sum(1 << k for k, b in enumerate(bits) if b in model)
            out[v.name] = v.domain.lo + off if not v.domain.is_bool else int(bool(off))
        return out

    def close(self) -> None:
        self.solver.delete()


def _initial_step(s: "_Sat", spec: GR1Spec, inv_lits: Sequence[int],
                  deadline: float | None) -> int | None:
    """Initial input valuations, each with a ``sys_init`` output in ``Inv`` and the box.

    The valuations are enumerated by a solver of their own, which knows
    ``env_init`` and nothing of the system, so that an empty invariant or
    box cannot make the enumeration empty.  None when some valuation has no
    such output, when there is none at all, or more than :data:`INIT_LIMIT`.
    """
    good = s.alg.and_([s.lit(c.formula) for c in spec.sys_init] + list(inv_lits))
    e = _Sat(spec)
    try:
        for c in spec.env_init:
            e.holds(e.lit(c.formula))
        n = 0
        while e.sat([]):
            if n >= INIT_LIMIT:
                return None
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutExpired("the invariant proof ran out of time")
            x0 = e.values(spec.inputs, False)
            fix = [s.lit(_is_value(v, x0[v.name], False)) for v in spec.inputs]
            if not s.sat(fix + [good]):
                return None
            n += 1
            e.solver.add_clause([-e.lit(_is_value(v, x0[v.name], False))
                                 for v in spec.inputs] or [-e.alg.true])
        return n or None
    finally:
        e.close()


def _is_value(v: Variable, code: int, primed: bool) -> Formula:
    n = Name(v.name, primed)
    if v.domain.is_bool:
        return n if code else Op("!", (n,))
    return Op("=", (n, _const(v, code)))


def _reachable_box(s: "_Sat", spec: GR1Spec, inv_lits: Sequence[int],
                   deadline: float | None) -> dict[str, set[int]]:
    """Values each output can have in a reachable state, over-approximated by a box.

    Starts from the values of initial states (``env_init & sys_init & Inv``)
    and adds every value some move meeting ``rho_e & rho_s`` reaches from a
    state of the box, until no move leaves it: the box is then closed under
    every system answer, whichever the strategy picks.  One SAT query per
    step finds any value outside the box (Cousot and Cousot's interval
    abstraction, here on finite value sets).
    """
    outs = spec.outputs
    box: dict[str, set[int]] = {v.name: set() for v in outs}
    # a_{y,v}: "the current value of y may be v"; assumed false while v is outside
    allow: dict[tuple[str, int], int] = {}
    cur_is: dict[tuple[str, int], int] = {}
    nxt_is: dict[tuple[str, int], int] = {}
    for v in outs:
        for code in v.domain.codes():
            a = s.new_var()
            allow[(v.name, code)] = a
            lit = s.lit(_is_value(v, code, False))
            cur_is[(v.name, code)] = lit
            s.solver.add_clause([-lit, a])
            nxt_is[(v.name, code)] = s.lit(_is_value(v, code, True))
    init = s.alg.and_([s.lit(c.formula) for c in spec.env_init]
                      + [s.lit(c.formula) for c in spec.sys_init] + list(inv_lits))
    step = s.alg.and_([s.lit(c.formula) for c in spec.env_safety]
                      + [s.lit(c.formula) for c in spec.sys_safety] + list(inv_lits))

    def grow(base: list[int], table: dict[tuple[str, int], int], primed: bool) -> bool:
        outside = [table[k] for k in table if k[1] not in box[k[0]]]
        if not outside:
            return False
        goal = s.new_var()
        s.solver.add_clause([-goal] + outside)
        # a move starts inside the box; an initial state anywhere
        closed = [-allow[k] for k in allow if k[1] not in box[k[0]]] if primed else []
        found = s.sat(base + closed + [goal])
        s.solver.add_clause([-goal])
        if found:
            for name, code in s.values(outs, primed).items():
                box[name].add(code)
        return found

    while grow([init], cur_is, False):
        pass
    while True:
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutExpired("the invariant proof ran out of time")
        if not grow([step], nxt_is, True):
            break
    # from now on the current state lies in the box
    for k, a in allow.items():
        if k[1] not in box[k[0]]:
            s.solver.add_clause([-a])
    return box


def _const(v: Variable, code: int) -> Const:
    d = v.domain
    if d.is_bool:
        return Const(bool(code))
    return Const(d.decode(code))


def prove_safety_realizable(spec: GR1Spec, *, timeout: float | None = None
                            ) -> InvariantProof | None:
    """A proof that ``spec`` (no system justice) is realizable, or None (module docstring).

    Raises :class:`TimeoutExpired` when ``timeout`` seconds run out.
    """
    if any(not (isinstance(c.formula, Const) and c.formula.value is True)
           for c in spec.sys_justice):
        return None
    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    outs = {v.name for v in spec.outputs}
    # clauses that also read inputs hold after every step but not always at the start
    ins = {v.name for v in spec.inputs}
    inv_clauses = tuple(c for c in spec.sys_safety if _next_only(c.formula)
                        and not any(n in ins for n, _ in names(c.formula)))
    inv = [_unprime(c.formula) for c in inv_clauses]
    blocks = answer_order(spec)
    rank = {y: i + 1 for i, b in enumerate(blocks) for y in b}
    groups: list[list[Clause]] = [[] for _ in range(len(blocks) + 1)]
    for c in spec.sys_safety:
        ys = _primed_outputs(c.formula, outs)
        groups[max((rank[y] for y in ys), default=0)].append(c)
    s = _Sat(spec)
    try:
        inv_lits = [s.lit(f) for f in inv]
        box = _reachable_box(s, spec, inv_lits, deadline)
        n_init = _initial_step(s, spec, inv_lits, deadline)
        if n_init is None:
            return None
        for lit in inv_lits:
            s.holds(lit)
        for c in spec.env_safety:
            s.holds(s.lit(c.formula))
        sizes: list[int] = []
        for i, group in enumerate(groups):
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutExpired("the invariant proof ran out of time")
            if not group:
                continue
            here = s.alg.and_([s.lit(c.formula) for c in group])
            if i == 0:
                if s.sat([-here]):
                    return None
            else:
                block = [s.vmap[y] for y in blocks[i - 1]]
                options = []
                for codes in itertools.product(*(list(y.domain.codes()) for y in block)):
                    fixed = {y.name + "'": code for y, code in zip(block, codes)}
                    memo: dict[int, Any] = {}
                    options.append(s.alg.and_([s.lit_fixed(c.formula, fixed, memo)
                                               for c in group]))
                if s.sat([-o for o in options]):
                    return None
            # later outputs answer after this one has
            s.holds(here)
            sizes.append(len(group))
        narrowed = sum(len(b) < s.vmap[y].domain.size for y, b in box.items())
        order = tuple(y for b in blocks for y in b)
        return InvariantProof(inv_clauses, order, s.queries, n_init, time.monotonic() - t0,
                              {"clauses_per_step": max(sizes, default=0),
                               "outputs_narrowed": narrowed})
    finally:
        s.close()

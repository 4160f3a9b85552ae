"""A GR(1) game as BDDs: the bit encoding, the partitioned transition relation, ``cpre``.

Every variable is bit-blasted (``name.k`` and its next copy ``name.k'``)
and unused codes of a domain are excluded by a domain constraint, as gr1c
and slugs do.  The variable order interleaves each current bit with its
next copy, and on CUDD each such pair is *grouped*, so dynamic reordering
(sifting, on by default in CUDD) moves the pair as one block and renaming
between the two copies stays a local operation.

The transition relations are never conjoined into one BDD for solving.
Each safety clause (split at its top-level conjunctions) is one
*partition*; the partitions are ordered and clustered up to a size bound,
and each variable to be quantified is quantified right after the last
partition that mentions it ("early quantification": Burch, Clarke and
Long, *Symbolic model checking with partitioned transition relations*,
VLSI 1991; Ranjan et al., *Efficient BDD algorithms for FSM synthesis and
verification*, IWLS 1995).  The controllable predecessor of the GR(1)
fixpoint (Bloem et al., JCSS 78(3) 2012, Sec. 3)::

    cpre(Z) = forall x'. (rho_e -> exists y'. (rho_s & Z'))

is then two chains of relational products (``and_exists``): one over the
system's partitions that removes ``y'``, one over the environment's that
removes ``x'`` from the complement.
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from typing import Any, Sequence

from mcsynth.engines.bitblast import Compiler, Term, VarBits, bits_needed, make_var_bits
from mcsynth.engines.support import Deadline, available_backends
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Name, operands, walk
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["SymbolicGame", "Schedule", "bdd_backend", "CLUSTER_NODES"]

#: partitions are conjoined while the cluster stays at most this many BDD nodes, or
#: while conjoining them costs no more nodes than keeping them apart
CLUSTER_NODES = 1000
# and never past this many nodes
_CLUSTER_CAP = 50000
# cpre results remembered (the fixpoint asks cpre(Z) once per goal, rank and assumption)
_MEMO = 64


def _import_dd(module: str) -> Any:
    """Import ``module`` of ``dd`` without the networkx it loads for an optional graph
    export this engine never calls (half a second of every run's start-up)."""
    block = "networkx" not in sys.modules
    if block:
        sys.modules["networkx"] = None  # type: ignore[assignment]
    try:
        return importlib.import_module(module)
    finally:
        if block and "networkx" in sys.modules and sys.modules["networkx"] is None:
            del sys.modules["networkx"]


def bdd_backend(prefer: str | None = None) -> Any:
    """The ``dd`` BDD class: CUDD when importable, else ``dd.autoref``."""
    order = [prefer] if prefer else ["cudd", "autoref"]
    for name in order:
        if name not in ("cudd", "autoref"):
            break
        try:
            return _import_dd(f"dd.{name}").BDD
        except ImportError:
            continue
    have = ", ".join(available_backends()) or "none"
    raise McsynthError(f'engine "bdd" needs the package dd (dd.cudd or dd.autoref), which is not '
                       f"installed; the available backends are: {have}")


class _BddAlg:
    """:class:`~mcsynth.engines.bitblast.BoolAlg` on ``dd`` nodes."""

    def __init__(self, bdd: Any) -> None:
        self.bdd = bdd

    @property
    def true(self) -> Any:
        return self.bdd.true

    @property
    def false(self) -> Any:
        return self.bdd.false

    def and_(self, xs: Sequence[Any]) -> Any:
        out = self.bdd.true
        for x in xs:
            out = out & x
        return out

    def or_(self, xs: Sequence[Any]) -> Any:
        out = self.bdd.false
        for x in xs:
            out = out | x
        return out

    def not_(self, a: Any) -> Any:
        return ~a

    def iff(self, a: Any, b: Any) -> Any:
        return (a & b) | (~a & ~b)

    def ite(self, c: Any, a: Any, b: Any) -> Any:
        return self.bdd.ite(c, a, b)


@dataclass
class Schedule:
    """``exists qvars. (u & p_1 & ... & p_k)`` as a chain of relational products.

    ``pre`` are the quantified variables no partition mentions (removed from
    ``u`` first); ``steps[k]`` is partition ``p_k`` with the variables whose
    last mention it is.
    """

    pre: list[str]
    steps: list[tuple[Any, list[str]]]

    @property
    def parts(self) -> list[Any]:
        return [p for p, _ in self.steps]


def _initial_order(spec: GR1Spec) -> list[Variable]:
    """The variables in the order the safety clauses first mention them, then the rest.

    Variables that occur in one clause end up near each other: a clause per
    request-grant pair, as in an arbiter, then has a BDD of constant width
    instead of one that remembers every request until it reaches the grants.
    Dynamic reordering improves on it; a good start saves it most of its work.
    """
    vmap = {v.name: v for v in spec.variables}
    seen: dict[str, Variable] = {}
    for c in spec.env_safety + spec.sys_safety + spec.env_justice + spec.sys_justice:
        for n in walk(c.formula):
            if isinstance(n, Name) and n.name in vmap and n.name not in seen:
                seen[n.name] = vmap[n.name]
    return list(seen.values()) + [v for v in spec.variables if v.name not in seen]


def _split(clauses: Sequence[Clause]) -> list[Any]:
    """The top-level conjuncts of ``clauses``' formulas."""
    return [f for c in clauses for f in operands(c.formula, "&")]


class SymbolicGame:
    """A GR(1) spec as BDDs: initial sets, partitioned transition relations, goals, cpre."""

    def __init__(self, spec: GR1Spec, backend: str | None = None,
                 deadline: Deadline | None = None, cluster: int = CLUSTER_NODES) -> None:
        self.spec = spec
        cls = bdd_backend(backend)
        self.bdd = cls()
        self._mod = importlib.import_module(cls.__module__)
        self._and_exists = getattr(self._mod, "and_exists", None)
        self.cudd = self._and_exists is not None
        self._rho: Any = None
        self._rho_e: Any = None
        self._rho_s: Any = None
        self._memo: dict[Any, Any] = {}
        self._swap = getattr(self.bdd, "_swap", None) if self.cudd else None
        self.inputs = spec.inputs
        self.outputs = spec.outputs
        self.vmap = {v.name: v for v in spec.variables}
        names: list[str] = []
        self.bit_names: dict[tuple[str, bool], list[str]] = {}
        slots: list[tuple[int, int, str, str]] = []
        for pos, v in enumerate(_initial_order(spec)):
            w = max(bits_needed(v.domain), 1) if v.domain.is_bool else bits_needed(v.domain)
            cur = [f"{v.name}.{k}" for k in range(w)]
            nxt = [f"{v.name}.{k}'" for k in range(w)]
            self.bit_names[(v.name, False)] = cur
            self.bit_names[(v.name, True)] = nxt
            for k, (a, b) in enumerate(zip(cur, nxt)):
                slots.append((pos, k, a, b))
        for _, _, a, b in sorted(slots):
            names += [a, b]
        if names:
            self.bdd.declare(*names)
        if self.cudd:
            # each current bit and its next copy move together when CUDD sifts
            for a in names[::2]:
                self.bdd.group({a: 2})
        alg = _BddAlg(self.bdd)
        self.alg = alg
        self.vb: dict[tuple[str, bool], VarBits[Any]] = {}
        env: dict[str, Term] = {}
        for v in spec.variables:
            for primed in (False, True):
                bits = [self.bdd.var(n) for n in self.bit_names[(v.name, primed)]]
                vb = make_var_bits(alg, v, bits)
                self.vb[(v.name, primed)] = vb
                env[v.name + ("'" if primed else "")] = vb.term()
        comp = Compiler(alg, self.vmap)

        def each(clauses: Sequence[Clause]) -> list[Any]:
            out = []
            for f in _split(clauses):
                if deadline is not None:
                    deadline.check()
                out.append(comp.formula(f, env))
            return out

        def conj(clauses: Sequence[Clause]) -> Any:
            return alg.and_(each(clauses))

        def dom(vs: tuple[Variable, ...], primed: bool) -> list[Any]:
            return [self.vb[(v.name, primed)].domain_ok for v in vs]

        self.dom_x, self.dom_y = alg.and_(dom(self.inputs, False)), alg.and_(dom(self.outputs, False))
        self.dom = self.dom_x & self.dom_y
        dxp, dyp = dom(self.inputs, True), dom(self.outputs, True)
        self.dom_xp, self.dom_yp = alg.and_(dxp), alg.and_(dyp)
        self.env_init = conj(spec.env_init) & self.dom_x
        self.sys_init = conj(spec.sys_init) & self.dom
        self.je = [comp.formula(c.formula, env) & self.dom for c in spec.env_justice] or [self.dom]
        self.js = [comp.formula(c.formula, env) & self.dom for c in spec.sys_justice] or [self.dom]
        self.xp = [n for v in self.inputs for n in self.bit_names[(v.name, True)]]
        self.yp = [n for v in self.outputs for n in self.bit_names[(v.name, True)]]
        self.x = [n for v in self.inputs for n in self.bit_names[(v.name, False)]]
        self.y = [n for v in self.outputs for n in self.bit_names[(v.name, False)]]
        self.to_next = {n: n + "'" for n in self.x + self.y}
        self.to_cur = {n + "'": n for n in self.x + self.y}
        t = self.bdd.true
        env_parts = [p for p in each(spec.env_safety) + dxp if p != t]
        sys_parts = [p for p in each(spec.sys_safety) + dyp if p != t]
        self.env_sched = self.schedule(env_parts, self.xp, cluster)
        self.sys_sched = self.schedule(sys_parts, self.yp, cluster)

    # -- partitions
    def schedule(self, parts: list[Any], qvars: Sequence[str], cluster: int) -> Schedule:
        """Order, cluster and annotate ``parts`` for ``exists qvars. (u & /\\ parts)``.

        Greedy order: next comes the partition that lets the most quantified
        variables go (those no other remaining partition mentions), the
        smaller support first on ties; consecutive partitions are then
        conjoined while the cluster stays within ``cluster`` nodes or no
        larger than the two apart.
        """
        q = set(qvars)
        sup = [self.bdd.support(p) & q for p in parts]
        left = list(range(len(parts)))
        order: list[int] = []
        while left:
            seen: dict[str, int] = {}
            for i in left:
                for v in sup[i]:
                    seen[v] = seen.get(v, 0) + 1
            best = max(left, key=lambda i: (sum(1 for v in sup[i] if seen[v] == 1),
                                            -len(sup[i]), -i))
            order.append(best)
            left.remove(best)
        clusters: list[Any] = []
        for i in order:
            p = parts[i]
            if clusters:
                merged = clusters[-1] & p
                size = len(merged)
                if size <= cluster or size <= min(len(clusters[-1]) + len(p), _CLUSTER_CAP):
                    clusters[-1] = merged
                    continue
            clusters.append(p)
        csup = [self.bdd.support(c) & q for c in clusters]
        later: set[str] = set()
        steps: list[tuple[Any, list[str]]] = []
        for c, s in reversed(list(zip(clusters, csup))):
            steps.append((c, sorted(s - later)))
            later |= s
        steps.reverse()
        return Schedule(sorted(q - later), steps)

    def image(self, sched: Schedule, u: Any) -> Any:
        """``exists qvars. (u & /\\ partitions)`` along ``sched``."""
        if sched.pre:
            u = self.bdd.exist(sched.pre, u)
        for p, q in sched.steps:
            u = self.and_exists(u, p, q)
        return u

    @property
    def rho_e(self) -> Any:
        """The environment's transition relation, conjoined (for strategies and tests)."""
        if self._rho_e is None:
            self._rho_e = self.alg.and_(self.env_sched.parts) & self.dom
        return self._rho_e

    @property
    def rho_s(self) -> Any:
        """The system's transition relation, conjoined (for strategies and tests)."""
        if self._rho_s is None:
            self._rho_s = self.alg.and_(self.sys_sched.parts) & self.dom
        return self._rho_s

    def and_exists(self, u: Any, v: Any, qvars: Sequence[str]) -> Any:
        """``exists qvars. u & v`` -- CUDD's relational product, which quantifies
        while it conjoins and never builds ``u & v`` whole."""
        if not qvars:
            return u & v
        if self._and_exists is not None:
            return self._and_exists(u, v, set(qvars))
        return self.bdd.exist(list(qvars), u & v)

    def cpre(self, z: Any) -> Any:
        """States from which, for every env move, some sys answer lands in ``z``."""
        hit = self._memo.get(z)
        if hit is not None:
            return hit
        sys_ok = self.image(self.sys_sched, self.prime(z))
        stuck = self.image(self.env_sched, ~sys_ok)
        out = self.dom & ~stuck
        if len(self._memo) >= _MEMO:
            del self._memo[next(iter(self._memo))]
        self._memo[z] = out
        return out

    def reachable(self, start: Any, deadline: Deadline, budget: float | None = None) -> Any:
        """States reachable from ``start`` by env-move-then-sys-answer steps (forward image).

        ``None`` when ``budget`` seconds (if given) run out first.
        """
        qvars = self.x + self.y
        t0 = time.perf_counter()
        if self._rho is None:
            self._rho = self.rho_e & self.rho_s
        reach = frontier = start
        while frontier != self.bdd.false:
            deadline.check()
            if budget is not None and time.perf_counter() - t0 > budget:
                return None
            post = self.unprime(self.and_exists(self._rho, frontier, qvars))
            frontier = post & ~reach
            reach = reach | frontier
        return reach

    def count(self, u: Any, nvars: int | None = None) -> int:
        """Models of ``u`` over the current-state bits (or ``nvars`` bits)."""
        n = len(self.x) + len(self.y) if nvars is None else nvars
        return int(self.bdd.count(u, nvars=n)) if n else int(u == self.bdd.true)

    def prime(self, u: Any) -> Any:
        """``u`` over the current bits, renamed to the next ones."""
        if not self.to_next:
            return u
        # a set over one copy only: swapping the copies renames it, and CUDD swaps
        # in one pass where a general substitution composes bit by bit
        return self._swap(u, self.to_next) if self._swap else self.bdd.let(self.to_next, u)

    def unprime(self, u: Any) -> Any:
        """``u`` over the next bits, renamed to the current ones."""
        if not self.to_cur:
            return u
        return self._swap(u, self.to_next) if self._swap else self.bdd.let(self.to_cur, u)

    def exist(self, qvars: Sequence[str], u: Any) -> Any:
        return self.bdd.exist(list(qvars), u) if qvars else u

    # -- concrete states <-> bits
    def cube(self, vs: tuple[Variable, ...], codes: Sequence[int], primed: bool) -> dict[str, bool]:
        out: dict[str, bool] = {}
        for v, c in zip(vs, codes):
            off = int(c) - v.domain.lo
            for k, n in enumerate(self.bit_names[(v.name, primed)]):
                out[n] = bool((off >> k) & 1)
        return out

    def decode(self, vs: tuple[Variable, ...], model: dict[str, bool],
               primed: bool) -> tuple[int, ...]:
        codes = []
        for v in vs:
            off = 0
            for k, n in enumerate(self.bit_names[(v.name, primed)]):
                if model.get(n, False):
                    off |= 1 << k
            codes.append(v.domain.lo + off)
        return tuple(codes)

    def restrict(self, u: Any, assignment: dict[str, bool]) -> Any:
        return self.bdd.let(assignment, u) if assignment else u

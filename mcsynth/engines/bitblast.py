"""Compiling GR(1) formulas onto a Boolean algebra: CNF literals or BDD nodes.

One formula compiler serves the ``sat`` engines (PySAT literals, Tseitin
encoding) and the ``bdd`` engine (``dd`` nodes).  Integer and enum
variables are bit-blasted into ``w = ceil(log2 |D|)`` bits holding
``value - lo`` with an explicit domain constraint for the unused codes, as
gr1c and slugs do (slugs' ``name@k`` bits).  An integer *term* is kept as
a value table ``{value: condition}`` whose conditions are pairwise
exclusive ("value enumeration", the standard encoding of finite-domain
arithmetic in SAT, cf. Tamura et al., *Compiling finite linear CSP into
SAT*, Constraints 2009, for the direct/order encodings).  Arithmetic
combines tables pairwise, which is exact for every operator of the
language (floor ``/`` and ``%`` with the evaluator's ``x / 0 = 0``).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Callable, Generic, Mapping, Protocol, Sequence, TypeVar, Union

from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.errors import McsynthError
from mcsynth.logic.domains import Domain, Variable

__all__ = ["BoolAlg", "CnfAlg", "IntTerm", "BV", "Term", "VarBits", "bv_width", "Compiler", "bits_needed",
           "value_conditions", "make_var_bits", "floor_div", "floor_mod"]

T = TypeVar("T")


class BoolAlg(Protocol[T]):
    """The Boolean operations the compiler needs, with constants."""

    @property
    def true(self) -> T: ...

    @property
    def false(self) -> T: ...

    def and_(self, xs: Sequence[T]) -> T: ...

    def or_(self, xs: Sequence[T]) -> T: ...

    def not_(self, a: T) -> T: ...

    def iff(self, a: T, b: T) -> T: ...

    def ite(self, c: T, a: T, b: T) -> T: ...


class CnfAlg:
    """Tseitin encoding into a clause sink, literals as signed ints (DIMACS).

    Constants are folded, so formulas over concrete values stay small.
    ``new_var`` and ``add_clause`` are given by the owner (a PySAT solver
    or a clause list) so several solvers can share one numbering.
    """

    def __init__(self, add_clause: Callable[[list[int]], None], new_var: Callable[[], int]) -> None:
        self.add_clause = add_clause
        self.new_var = new_var
        self._true = new_var()
        add_clause([self._true])
        self._cache: dict[tuple[str, tuple[int, ...]], int] = {}

    @property
    def true(self) -> int:
        return self._true

    @property
    def false(self) -> int:
        return -self._true

    def not_(self, a: int) -> int:
        return -a

    def and_(self, xs: Sequence[int]) -> int:
        t = self._true
        lits: set[int] = set()
        for x in xs:
            if x == -t:
                return -t
            if x != t:
                if -x in lits:
                    return -t
                lits.add(x)
        if not lits:
            return t
        if len(lits) == 1:
            return next(iter(lits))
        key = ("and", tuple(sorted(lits)))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        g = self.new_var()
        for x in lits:
            self.add_clause([-g, x])
        self.add_clause([g] + [-x for x in lits])
        self._cache[key] = g
        return g

    def or_(self, xs: Sequence[int]) -> int:
        return -self.and_([-x for x in xs])

    def iff(self, a: int, b: int) -> int:
        t = self._true
        if a in (t, -t):
            return b if a == t else -b
        if b in (t, -t):
            return a if b == t else -a
        if a == b:
            return t
        if a == -b:
            return -t
        key = ("iff", (min(a, b), max(a, b)))
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        g = self.new_var()
        self.add_clause([-g, -a, b])
        self.add_clause([-g, a, -b])
        self.add_clause([g, a, b])
        self.add_clause([g, -a, -b])
        self._cache[key] = g
        return g

    def ite(self, c: int, a: int, b: int) -> int:
        return self.or_([self.and_([c, a]), self.and_([-c, b])])


IntTerm = dict[int, Any]   # value -> condition (exclusive)

# domains larger than this are bit-vectors from the start, not value tables
TABLE_LIMIT = 64
# pairwise table arithmetic beyond this many value pairs switches to bit-vectors
PAIR_LIMIT = 4096


@dataclass(frozen=True)
class BV:
    """A two's complement bit-vector (LSB first) whose value lies in ``lo..hi``.

    The log encoding for large domains: adders, subtractors and comparators
    are ripple-carry circuits (the textbook bit-blasting of SMT solvers,
    Kroening and Strichman, *Decision Procedures*, ch. 6), linear in the
    width instead of in the domain size.
    """

    bits: tuple[Any, ...]
    lo: int
    hi: int


Term = Union[Any, IntTerm, BV]


def bv_width(lo: int, hi: int) -> int:
    """Bits of the smallest two's complement type holding ``lo..hi``."""
    w = 1
    while not (-(1 << (w - 1)) <= lo and hi <= (1 << (w - 1)) - 1):
        w += 1
    return w


def bits_needed(d: Domain) -> int:
    """Bits for ``value - lo`` (a one-value domain needs none): :attr:`Domain.bits`."""
    return d.bits


def value_conditions(alg: BoolAlg[T], d: Domain, bits: Sequence[T]) -> IntTerm:
    """``{value: condition}`` for a bit-blasted variable, LSB first."""
    out: IntTerm = {}
    for v in d.codes():
        off = v - d.lo
        out[v] = alg.and_([b if (off >> k) & 1 else alg.not_(b) for k, b in enumerate(bits)])
    return out


def floor_div(a: int, b: int) -> int:
    return 0 if b == 0 else a // b


def floor_mod(a: int, b: int) -> int:
    return 0 if b == 0 else a % b


_ARITH: dict[str, Callable[[int, int], int]] = {
    "+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
    "/": floor_div, "%": floor_mod,
}
_CMP: dict[str, Callable[[int, int], bool]] = {
    "=": lambda a, b: a == b, "!=": lambda a, b: a != b, "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b,
}


@dataclass(frozen=True)
class VarBits(Generic[T]):
    """One copy of a variable on the algebra: its bits and value table."""

    var: Variable
    bits: tuple[T, ...]
    values: IntTerm          # empty for Booleans and for bit-vector variables
    domain_ok: T             # the code lies in the domain
    vector: BV | None = None

    def term(self) -> Term:
        if self.var.domain.is_bool:
            return self.bits[0]
        return self.vector if self.vector is not None else self.values


def make_var_bits(alg: BoolAlg[T], var: Variable, bits: Sequence[T]) -> VarBits[T]:
    d = var.domain
    if d.is_bool:
        return VarBits(var, tuple(bits), {}, alg.true)
    if d.is_int and d.size > TABLE_LIMIT:
        # value = lo + unsigned offset bits
        comp = Compiler(alg, {})
        off = BV(tuple(bits) + (alg.false,), 0, (1 << len(bits)) - 1)
        vec = comp.bv_add(off, comp.to_bv({d.lo: alg.true}))
        vec = BV(vec.bits, d.lo, d.lo + (1 << len(bits)) - 1)
        ok = alg.true if d.size == 1 << len(bits) else \
            comp.bv_less(vec, comp.to_bv({d.hi + 1: alg.true}))
        return VarBits(var, tuple(bits), {}, ok, vec)
    vals = value_conditions(alg, d, bits)
    ok = alg.true if d.size == 1 << len(bits) else alg.or_(list(vals.values()))
    return VarBits(var, tuple(bits), vals, ok)


class Compiler:
    """Compile resolved formulas on ``alg`` given a term per assignment key.

    ``env`` maps ``"x"`` / ``"x'"`` to a Boolean condition (bool variables)
    or an :data:`IntTerm` (int and enum variables), e.g. from
    :meth:`VarBits.term`, or a concrete code via :meth:`const_term`.
    """

    def __init__(self, alg: BoolAlg[Any], variables: Mapping[str, Variable]) -> None:
        self.alg: BoolAlg[Any] = alg
        self.variables = variables

    def const_term(self, var: Variable, code: int) -> Term:
        if var.domain.is_bool:
            return self.alg.true if code else self.alg.false
        return {int(code): self.alg.true}

    def formula(self, f: Formula, env: Mapping[str, Term]) -> Any:
        out = self._c(f, env, None)
        if isinstance(out, dict):
            raise ValueError("formula is not Boolean")
        return out

    def _enum_domain(self, f: Formula) -> Domain | None:
        if isinstance(f, Name):
            v = self.variables.get(f.name)
            if v is not None and v.domain.is_enum:
                return v.domain
        if isinstance(f, Op) and f.op == "ite":
            return self._enum_domain(f.args[1]) or self._enum_domain(f.args[2])
        return None

    def _c(self, f: Formula, env: Mapping[str, Term], ctx: Domain | None) -> Term:
        alg = self.alg
        if isinstance(f, Const):
            v = f.value
            if isinstance(v, bool):
                return alg.true if v else alg.false
            if isinstance(v, str):
                code = ctx.values.index(v) if ctx is not None and v in ctx.values else \
                    -1 - (hash(v) & 0x7FFFFFFF)
                return {code: alg.true}
            return {int(v): alg.true}
        if isinstance(f, Name):
            return env[f.name + "'" if f.primed else f.name]
        op = f.op
        if op in _CMP:
            dom = self._enum_domain(f.args[0]) or self._enum_domain(f.args[1])
            a = self._c(f.args[0], env, dom)
            b = self._c(f.args[1], env, dom)
            if not isinstance(a, (dict, BV)):
                if isinstance(b, (dict, BV)):
                    raise ValueError("Boolean compared with an integer")
                return alg.iff(a, b) if op == "=" else alg.not_(alg.iff(a, b))
            if isinstance(a, dict) and isinstance(b, dict):
                return self._compare(op, a, b)
            return self._bv_compare(op, self.to_bv(a), self.to_bv(b))
        if op == "ite":
            dom = ctx or self._enum_domain(f)
            c = self._c(f.args[0], env, None)
            t = self._c(f.args[1], env, dom)
            e = self._c(f.args[2], env, dom)
            if isinstance(t, BV) or isinstance(e, BV):
                tb, eb = self.to_bv(t), self.to_bv(e)
                w = max(len(tb.bits), len(eb.bits))
                return BV(tuple(alg.ite(c, x, y) for x, y in zip(self._ext(tb, w),
                                                                 self._ext(eb, w))),
                          min(tb.lo, eb.lo), max(tb.hi, eb.hi))
            if isinstance(t, dict):
                assert isinstance(e, dict)
                out: dict[int, list[Any]] = {}
                for val, cond in t.items():
                    out.setdefault(val, []).append(alg.and_([c, cond]))
                for val, cond in e.items():
                    out.setdefault(val, []).append(alg.and_([alg.not_(c), cond]))
                return {val: alg.or_(cs) for val, cs in out.items()}
            return alg.ite(c, t, e)
        if op in _ARITH:
            a = self._c(f.args[0], env, ctx)
            b = self._c(f.args[1], env, ctx)
            # floor division and modulo stay tables: exact, if large
            if not (isinstance(a, dict) and isinstance(b, dict)
                    and (len(a) * len(b) <= PAIR_LIMIT or op in ("/", "%"))):
                return self._bv_arith(op, a, b)
            fn = _ARITH[op]
            acc: dict[int, list[Any]] = {}
            for va, ca in a.items():
                for vb, cb in b.items():
                    acc.setdefault(fn(va, vb), []).append(alg.and_([ca, cb]))
            return {val: alg.or_(cs) for val, cs in acc.items()}
        if op == "neg":
            a = self._c(f.args[0], env, ctx)
            if isinstance(a, BV):
                return self.bv_sub(self.to_bv({0: alg.true}), a)
            assert isinstance(a, dict)
            return {-val: cond for val, cond in a.items()}
        subs = [self._c(x, env, None) for x in f.args]
        if op == "!":
            return alg.not_(subs[0])
        if op == "&":
            return alg.and_(subs)
        if op == "|":
            return alg.or_(subs)
        if op == "->":
            return alg.or_([alg.not_(subs[0]), subs[1]])
        if op == "<->":
            return alg.iff(subs[0], subs[1])
        if op == "^":
            return alg.not_(alg.iff(subs[0], subs[1]))
        raise ValueError(f"cannot compile temporal operator {op!r}: classify the clause first")

    def _compare(self, op: str, a: IntTerm, b: IntTerm) -> Any:
        alg = self.alg
        if op in ("=", "!="):
            hits = [alg.and_([ca, b[v]]) for v, ca in a.items() if v in b]
            eq = alg.or_(hits)
            return eq if op == "=" else alg.not_(eq)
        # prefix disjunctions over b's sorted values keep this linear in |a| + |b|
        bvals = sorted(b)
        if op in ("<", "<="):
            # a < b  <=>  b takes a value above a: suffix-ORs
            suffix: list[Any] = [alg.false] * (len(bvals) + 1)
            for k in range(len(bvals) - 1, -1, -1):
                suffix[k] = alg.or_([suffix[k + 1], b[bvals[k]]])
            parts = []
            for va, ca in a.items():
                k = bisect.bisect_right(bvals, va) if op == "<" else bisect.bisect_left(bvals, va)
                parts.append(alg.and_([ca, suffix[k]]))
            return alg.or_(parts)
        # > and >= are the mirrored comparisons
        return self._compare({">": "<", ">=": "<="}[op], b, a)

    # -- bit-vectors (large domains)
    def to_bv(self, t: Term) -> BV:
        """A value table (or a bit-vector) as a bit-vector."""
        if isinstance(t, BV):
            return t
        assert isinstance(t, dict) and t
        lo, hi = min(t), max(t)
        w = bv_width(lo, hi)
        mask = (1 << w) - 1
        bits = tuple(self.alg.or_([c for v, c in t.items() if ((v & mask) >> k) & 1])
                     for k in range(w))
        return BV(bits, lo, hi)

    def _ext(self, a: BV, w: int) -> tuple[Any, ...]:
        return a.bits + (a.bits[-1],) * (w - len(a.bits))

    def _ripple(self, xs: Sequence[Any], ys: Sequence[Any], carry: Any) -> tuple[Any, ...]:
        alg = self.alg
        out = []
        for x, y in zip(xs, ys):
            xy = alg.not_(alg.iff(x, y))
            out.append(alg.not_(alg.iff(xy, carry)))
            carry = alg.or_([alg.and_([x, y]), alg.and_([carry, xy])])
        return tuple(out)

    def bv_add(self, a: BV, b: BV) -> BV:
        lo, hi = a.lo + b.lo, a.hi + b.hi
        w = max(bv_width(lo, hi), len(a.bits), len(b.bits))
        return BV(self._ripple(self._ext(a, w), self._ext(b, w), self.alg.false), lo, hi)

    def bv_sub(self, a: BV, b: BV) -> BV:
        lo, hi = a.lo - b.hi, a.hi - b.lo
        w = max(bv_width(lo, hi), len(a.bits), len(b.bits)) + 1
        nb = tuple(self.alg.not_(x) for x in self._ext(b, w))
        return BV(self._ripple(self._ext(a, w), nb, self.alg.true), lo, hi)

    def bv_less(self, a: BV, b: BV) -> Any:
        """``a < b``: the sign of ``a - b`` computed wide enough not to overflow."""
        d = self.bv_sub(a, b)
        return d.bits[-1]

    def _bv_equal(self, a: BV, b: BV) -> Any:
        w = max(len(a.bits), len(b.bits))
        return self.alg.and_([self.alg.iff(x, y) for x, y in zip(self._ext(a, w),
                                                                 self._ext(b, w))])

    def _bv_compare(self, op: str, a: BV, b: BV) -> Any:
        alg = self.alg
        if op in ("=", "!="):
            eq = self._bv_equal(a, b)
            return eq if op == "=" else alg.not_(eq)
        if op == "<":
            return self.bv_less(a, b)
        if op == ">":
            return self.bv_less(b, a)
        if op == "<=":
            return alg.not_(self.bv_less(b, a))
        return alg.not_(self.bv_less(a, b))

    def _bv_arith(self, op: str, a: Term, b: Term) -> BV:
        if op == "+":
            return self.bv_add(self.to_bv(a), self.to_bv(b))
        if op == "-":
            return self.bv_sub(self.to_bv(a), self.to_bv(b))
        if op == "*":
            for x, y in ((a, b), (b, a)):
                if isinstance(y, dict) and len(y) == 1 and self.alg.true in y.values():
                    return self._bv_times(self.to_bv(x), next(iter(y)))
        raise McsynthError(
            f'the bit-blasted encoding supports "{op}" on large integer domains (more than '
            f"{TABLE_LIMIT} values) only with a constant factor; the smt engine keeps integers "
            f"as integers and has no such limit")

    def _bv_times(self, a: BV, c: int) -> BV:
        """``a * c`` by shifts and adds."""
        alg = self.alg
        acc = self.to_bv({0: alg.true})
        mag = abs(c)
        k = 0
        while mag:
            if mag & 1:
                shifted = BV((alg.false,) * k + a.bits, a.lo << k, a.hi << k)
                acc = self.bv_add(acc, shifted)
            mag >>= 1
            k += 1
        if c < 0:
            acc = self.bv_sub(self.to_bv({0: alg.true}), acc)
        return acc

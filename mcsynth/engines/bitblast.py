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
from mcsynth.logic.domains import Domain, Variable

__all__ = ["BoolAlg", "CnfAlg", "IntTerm", "Term", "VarBits", "Compiler", "bits_needed",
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
Term = Union[Any, IntTerm]


def bits_needed(d: Domain) -> int:
    """Bits for ``value - lo`` (a one-value domain needs none)."""
    return max(d.size - 1, 0).bit_length()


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
    values: IntTerm          # empty for Booleans
    domain_ok: T             # the code lies in the domain

    def term(self) -> Term:
        return self.bits[0] if self.var.domain.is_bool else self.values


def make_var_bits(alg: BoolAlg[T], var: Variable, bits: Sequence[T]) -> VarBits[T]:
    d = var.domain
    if d.is_bool:
        return VarBits(var, tuple(bits), {}, alg.true)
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
            if not isinstance(a, dict):
                if isinstance(b, dict):
                    raise ValueError("Boolean compared with an integer")
                return alg.iff(a, b) if op == "=" else alg.not_(alg.iff(a, b))
            assert isinstance(b, dict)
            return self._compare(op, a, b)
        if op == "ite":
            dom = ctx or self._enum_domain(f)
            c = self._c(f.args[0], env, None)
            t = self._c(f.args[1], env, dom)
            e = self._c(f.args[2], env, dom)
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
            assert isinstance(a, dict) and isinstance(b, dict)
            fn = _ARITH[op]
            acc: dict[int, list[Any]] = {}
            for va, ca in a.items():
                for vb, cb in b.items():
                    acc.setdefault(fn(va, vb), []).append(alg.and_([ca, cb]))
            return {val: alg.or_(cs) for val, cs in acc.items()}
        if op == "neg":
            a = self._c(f.args[0], env, ctx)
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

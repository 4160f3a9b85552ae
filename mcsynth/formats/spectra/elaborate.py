"""Spectra elaboration: declarations to mcsynth variables and raw GR(1) clauses.

Defines and predicates are expanded as macros, patterns and monitors become
auxiliary system variables with guarantees, past operators become
auxiliary system variables with the initial and step constraints of
Spectra's translation, arrays become one variable per cell, quantifiers are
expanded over their finite domain (see the package docstring).
"""

from __future__ import annotations

from pathlib import Path

from mcsynth.errors import Loc, SpecError
from mcsynth.formats._common import Token
from mcsynth.formats.spectra.syntax import (
    _Decls, _E, _Pattern, _Type, _refuse,
)
from mcsynth.logic.ast import Const, Formula, Name, Op, conj, disj, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Module
from mcsynth.logic.typecheck import RawClause, build_contract

__all__ = ["_Elaborator"]


_DWYER_RESPONSE = "pRespondsToS"


def _library_pattern(name: str, loc: Loc) -> _Pattern | None:
    """The response pattern of Spectra's Dwyer library, by its meaning ``G(p -> F s)``.

    One Boolean ``pending`` (the library's state S1): it becomes true when
    ``p`` holds without ``s`` and stays until ``s``; justice: not pending.
    """
    if name != _DWYER_RESPONSE:
        return None

    def n(x: str) -> _E:
        return _E("name", x, (), loc)

    def op(o: str, *a: _E) -> _E:
        return _E("op", o, a, loc)

    pend = n("pending")
    body = [
        ("init", _E("not", None, (pend,), loc), loc),
        ("safety", op("<->", _E("next", None, (pend,), loc),
                      op("&", op("|", n("p"), pend), _E("not", None, (n("s"),), loc))), loc),
        ("justice", _E("not", None, (pend,), loc), loc),
    ]
    return _Pattern(name, ["p", "s"], [(_Type("bool", loc=loc), Token("ident", "pending", loc))],
                    body, loc)


class _Elaborator:
    """Turns the parsed declarations into variables and raw clauses."""

    def __init__(self, d: _Decls, filename: str, lines: list[str]) -> None:
        self.d = d
        self.filename = filename
        self.lines = lines
        self.variables: list[Variable] = []
        self.by_name: dict[str, Variable] = {}
        self.literals: set[str] = set()
        self.clauses: list[RawClause] = []
        self.define_cache: dict[str, Formula] = {}
        self.define_busy: set[str] = set()
        self.past: dict[tuple[str, Formula, Formula | None], Name] = {}
        self.used: set[str] = set()
        self.counter = 0
        self.arrays: dict[str, tuple[tuple[int, ...], str]] = {}
        self.labels: set[str] = set()
        self.has_dwyer = any(Path(p).name == "DwyerPatterns.spectra" for p, _ in d.imports)

    # names
    def fresh(self, base: str) -> str:
        taken = self.used
        name = base
        while name in taken:
            self.counter += 1
            name = f"{base}_{self.counter}"
        taken.add(name)
        return name

    def domain(self, t: _Type, seen: frozenset[str] = frozenset()) -> Domain:
        loc = t.loc
        if t.kind == "bool":
            return BOOL
        if t.kind == "enum":
            try:
                return Domain.enum(t.values)
            except ValueError as e:
                raise SpecError(str(e), loc) from None
        if t.kind == "int":
            lo, hi = self.bound(t.lo, loc), self.bound(t.hi, loc)
            if lo > hi:
                raise SpecError(f"empty integer range {lo}..{hi}", loc)
            return Domain.int_range(lo, hi)
        if t.ref in seen or t.ref not in self.d.types:
            known = ", ".join(sorted(self.d.types)) or "none"
            raise SpecError(f'unknown type "{t.ref}"; the declared types are: {known}', loc)
        return self.domain(self.d.types[t.ref], seen | {t.ref})

    def bound(self, b: object, loc: Loc | None) -> int:
        if isinstance(b, int):
            return b
        assert isinstance(b, _E)
        k = _const_int(self.expr(b, {}))
        if k is None:
            raise SpecError("a range bound or array size must be an integer constant", b.loc)
        return k

    def declare_typed(self, name: Token, t: _Type, owner: str) -> None:
        """A scalar variable, or one per cell of an array (``a[i][j]`` is ``a_i_j``)."""
        dom = self.domain(t)
        if not t.dims:
            self.declare(name, dom, owner)
            return
        dims = tuple(self.bound(b, t.loc) for b in t.dims)
        if any(n <= 0 for n in dims):
            raise SpecError("an array needs a positive size", t.loc)
        base = self.fresh(name.text)
        self.arrays[name.text] = (dims, base)
        for cell in _cells(dims):
            cname = "_".join([base] + [str(i) for i in cell])
            if cname in self.used:
                raise SpecError(f'array cell {name.text}{"".join(f"[{i}]" for i in cell)} '
                                f'would be named "{cname}", which is taken', name.loc)
            self.declare(Token("ident", cname, name.loc), dom, owner)

    def declare(self, name: Token, dom: Domain, owner: str) -> Variable:
        if name.text in self.by_name:
            first = self.by_name[name.text]
            raise SpecError(f'duplicate variable "{name.text}" (first declared at {first.loc})',
                            name.loc)
        v = Variable(name.text, dom, owner, name.loc)  # type: ignore[arg-type]
        self.variables.append(v)
        self.by_name[v.name] = v
        self.used.add(v.name)
        if dom.is_enum:
            self.literals.update(dom.values)
        return v

    def aux(self, base: str, dom: Domain, loc: Loc) -> Name:
        v = self.declare(Token("ident", self.fresh(base), loc), dom, "sys")
        return Name(v.name, False, loc)

    def add(self, side: str, kind: str, f: Formula, loc: Loc, label: str | None = None) -> None:
        # a label names one clause: the clauses of one pattern or monitor get label, label_2...
        if label is not None:
            n, base = 1, label
            while label in self.labels:
                n += 1
                label = f"{base}_{n}"
            self.labels.add(label)
        self.clauses.append(RawClause(side, kind, f, loc, label))  # type: ignore[arg-type]

    # the whole file
    def run(self) -> Module:
        d = self.d
        self.used.update(d.defines, d.predicates, d.patterns)
        for owner, typ, name in d.vars:
            self.declare_typed(name, typ, owner)
        for m in d.monitors:
            if m.type.dims:
                raise _refuse("array monitors", m.name.loc)
            self.declare(m.name, self.domain(m.type), "sys")
        for t in d.types.values():
            if t.kind == "enum":
                self.literals.update(t.values)
        for m in d.monitors:
            for kind, e, loc in m.body:
                self.add("guarantee", kind, self.expr(e, {}), loc, m.name.text)
        for side, kind, e, loc, label in d.clauses:
            # a pattern instance is a whole constraint; under G (the corpus writes
            # `G pRespondsToS(p, s)`) it means the same, G of an invariant being itself
            if e.kind == "call" and self.pattern_of(e) is not None:
                if kind == "justice":
                    raise SpecError(f"pattern {e.val} under GF/alwEv: a pattern instance "
                                    "must be a whole assumption or guarantee", loc)
                self.instantiate(side, e, label)
                continue
            self.add(side, kind, self.expr(e, {}), loc, label)
        if not self.variables:
            first = Loc(self.filename, 1, 1, self.lines[0] if self.lines else "")
            raise SpecError("no variables declared", first)
        first = Loc(self.filename, 1, 1, self.lines[0] if self.lines else "")
        contract = build_contract(d.name, self.variables, self.clauses, first)
        return Module((contract,), (), self.filename)

    def pattern_of(self, e: _E) -> _Pattern | None:
        name = str(e.val)
        if name in self.d.predicates:
            return None
        p = self.d.patterns.get(name)
        if p is None and self.has_dwyer:
            p = _library_pattern(name, e.loc)
        return p

    def instantiate(self, side: str, e: _E, label: str | None) -> None:
        p = self.pattern_of(e)
        assert p is not None
        if len(e.args) != len(p.params):
            raise SpecError(f"pattern {p.name} takes {len(p.params)} arguments, "
                            f"{len(e.args)} given", e.loc)
        env: dict[str, Formula] = {n: self.expr(a, {}) for n, a in zip(p.params, e.args)}
        for typ, tok in p.vars:
            if typ.dims:
                raise _refuse("array pattern variables", tok.loc)
            env[tok.text] = self.aux(f"{p.name}_{tok.text}", self.domain(typ), e.loc)
        for kind, body, _ in p.body:
            f = self.expr(body, env, in_pattern=True)
            self.add("guarantee" if kind != "justice" else side, kind, f, e.loc,
                     label or p.name)

    # expressions
    def define(self, name: str, loc: Loc) -> Formula:
        if name in self.define_cache:
            return self.define_cache[name]
        if name in self.define_busy:
            raise SpecError(f'define "{name}" refers to itself', loc)
        self.define_busy.add(name)
        f = self.expr(self.d.defines[name], {})
        self.define_busy.discard(name)
        self.define_cache[name] = f
        return f

    def expr(self, e: _E, env: dict[str, Formula], in_pattern: bool = False) -> Formula:
        k = e.kind
        loc = e.loc
        if k == "num":
            return Const(int(e.val), loc)  # type: ignore[call-overload]
        if k == "bool":
            return Const(bool(e.val), loc)
        if k == "name":
            n = str(e.val)
            if n in env:
                return env[n]
            if n in self.by_name:
                return Name(n, False, loc)
            if n in self.d.defines:
                return self.define(n, loc)
            if n in self.literals:
                return Const(n, loc)
            if n in ("F", "X", "U", "W", "R"):
                raise SpecError(f"the LTL operator {n} is not Spectra (GR(1)); use alwEv/GF "
                                f"or a pattern", loc)
            raise SpecError(f'undeclared name "{n}"; the declared variables are: '
                            + (", ".join(sorted(self.by_name)) or "(none)"), loc)
        if k == "quant":
            assert isinstance(e.val, tuple)
            q, var, typ = str(e.val[0]), str(e.val[1]), e.val[2]
            assert isinstance(typ, _Type)
            if typ.dims:
                raise _refuse("quantifiers over arrays", loc)
            dom = self.domain(typ)
            parts = [self.expr(e.args[0], {**env, var: Const(dom.decode(c), loc)}, in_pattern)
                     for c in dom.codes()]
            return (conj if q == "forall" else disj)(parts)
        if k == "index":
            return self.index(e, env, in_pattern)
        sub = [self.expr(a, env, in_pattern) for a in e.args]
        if k == "not":
            return Op("!", (sub[0],), loc)
        if k == "neg":
            a = sub[0]
            if isinstance(a, Const) and isinstance(a.value, int) and not isinstance(a.value, bool):
                return Const(-a.value, loc)
            return Op("neg", (a,), loc)
        if k == "op":
            f = Op(str(e.val), tuple(sub), loc)
            if e.val in ("+", "-", "*", "/"):
                c = _const_int(f)
                if c is not None:
                    return Const(c, loc)
                if e.val == "/":
                    raise _refuse("divisions of non-constant values", loc)
            return f
        if k == "ite":
            return Op("ite", tuple(sub), loc)
        if k == "next":
            try:
                return prime(sub[0])
            except ValueError:
                raise SpecError("outside GR(1): next inside next", loc) from None
        if k == "past":
            return self.past_op(str(e.val), sub, loc)
        if k == "call":
            return self.call(e, sub, loc)
        raise SpecError(f"unsupported expression {k}", loc)  # pragma: no cover

    def index(self, e: _E, env: dict[str, Formula], in_pattern: bool) -> Formula:
        name = str(e.val)
        if name not in self.arrays:
            raise SpecError(f'"{name}" is not an array', e.loc)
        dims, base = self.arrays[name]
        if len(e.args) != len(dims):
            raise SpecError(f"{name} has {len(dims)} dimension(s), {len(e.args)} indices given",
                            e.loc)
        cell = []
        for a, n in zip(e.args, dims):
            k = _const_int(self.expr(a, env, in_pattern))
            if k is None:
                raise _refuse("array indices that are not constants", a.loc)
            if not 0 <= k < n:
                raise SpecError(f"index {k} is outside {name}'s bounds 0..{n - 1}", a.loc)
            cell.append(k)
        return Name("_".join([base] + [str(i) for i in cell]), False, e.loc)

    def call(self, e: _E, args: list[Formula], loc: Loc) -> Formula:
        name = str(e.val)
        pred = self.d.predicates.get(name)
        if pred is not None:
            if len(args) != len(pred.params):
                raise SpecError(f"predicate {name} takes {len(pred.params)} arguments, "
                                f"{len(args)} given", loc)
            for (typ, _), a in zip(pred.params, args):
                self.domain(typ)
            return self.expr(pred.body, {p: a for (_, p), a in zip(pred.params, args)})
        if self.pattern_of(e) is not None:
            raise SpecError(f"pattern {name} used inside a formula; a pattern instance must "
                            "be a whole assumption or guarantee", loc)
        if name in ("F", "X", "U"):
            raise SpecError(f"the LTL operator {name} is not Spectra (GR(1)); use alwEv/GF "
                            f"or a pattern", loc)
        if self.d.imports:
            where = ", ".join(p for p, _ in self.d.imports)
            raise SpecError(f'unknown predicate or pattern "{name}" (imports: {where}; of '
                            f"the Dwyer patterns only {_DWYER_RESPONSE} is built in)", loc)
        raise SpecError(f'unknown predicate or pattern "{name}"', loc)

    def past_op(self, op: str, args: list[Formula], loc: Loc) -> Formula:
        for a in args:
            if any(isinstance(n, Name) and n.primed for n in _walk(a)):
                raise _refuse("next inside past operators", loc)
        key = (op, args[0], args[1] if len(args) > 1 else None)
        got = self.past.get(key)
        if got is not None:
            return Name(got.name, False, loc)
        a = self.aux(f"{op.lower()}_aux", BOOL, loc)
        self.past[key] = a
        a1 = Name(a.name, True, loc)
        if op == "PREV":
            self.add("guarantee", "init", Op("!", (a,), loc), loc)
            self.add("guarantee", "safety", Op("<->", (a1, args[0]), loc), loc)
        elif op in ("O", "H"):
            self.add("guarantee", "init", Op("<->", (a, args[0]), loc), loc)
            comb = disj if op == "O" else conj
            self.add("guarantee", "safety", Op("<->", (a1, comb([a, prime(args[0])])), loc), loc)
        else:  # S: p S q
            p, q = args
            self.add("guarantee", "init", Op("<->", (a, q), loc), loc)
            self.add("guarantee", "safety",
                     Op("<->", (a1, disj([prime(q), conj([a, prime(p)])])), loc), loc)
        return Name(a.name, False, loc)


def _cells(dims: tuple[int, ...]) -> list[tuple[int, ...]]:
    out: list[tuple[int, ...]] = [()]
    for n in dims:
        out = [c + (i,) for c in out for i in range(n)]
    return out


def _const_int(f: Formula) -> int | None:
    """The value of an integer expression over constants only (Spectra's integer division)."""
    if isinstance(f, Const):
        v = f.value
        return v if isinstance(v, int) and not isinstance(v, bool) else None
    if not isinstance(f, Op):
        return None
    vals = [_const_int(a) for a in f.args]
    if any(v is None for v in vals):
        return None
    xs = [v for v in vals if v is not None]
    if f.op == "neg" and len(xs) == 1:
        return -xs[0]
    if len(xs) != 2:
        return None
    a, b = xs
    if f.op == "+":
        return a + b
    if f.op == "-":
        return a - b
    if f.op == "*":
        return a * b
    if f.op == "/" and b != 0 and a >= 0 and b > 0:
        return a // b
    return None


def _walk(f: Formula) -> list[Formula]:
    out: list[Formula] = []
    stack = [f]
    while stack:
        n = stack.pop()
        out.append(n)
        if isinstance(n, Op):
            stack.extend(n.args)
    return out

"""Spectra ``.spectra`` files (the SYNTECH group's specification language): reader.

The grammar followed is Spectra's (``module``/``spec`` NAME, declarations,
``asm``/``gar`` constraints), with its operator precedence, lowest first:
``forall``/``exists``, ``in``, ``->`` (right-associative), ``<->``,
``|``/``or``/``xor``, ``&``/``and``, one comparison, ``mod``, ``+ -``,
``* /``, the binary past operators ``S``/``SINCE``, the unary past
operators ``Y``/``PREV``, ``H``, ``O``, and primaries (``!`` and unary
``-`` bind to a primary, ``next(e)``, ``ite(c, a, b)``, calls).  Comments
are ``//``, ``--`` and ``/* */``.

What is read, and how it becomes one :class:`~mcsynth.logic.spec.Contract`
(the semantics is Spectra's compilation to a GR(1) game):

* ``env`` / ``sys`` / ``aux`` variables (``input``, ``output`` ... too) of
  type ``boolean``, ``Int(a..b)``, ``{A, B, ...}`` or a ``type`` name;
  ``aux`` variables belong to the system, as in Spectra;
* ``define`` (macros, may use ``next``), ``predicate`` (typed macros),
  ``type`` declarations, in any order;
* ``asm``/``gar`` (``assumption``/``guarantee``) with an optional
  ``name:`` label and ``ini``/``initially`` (or no keyword: initial),
  ``G``/``trans``/``alw``/``always`` (safety) and ``GF``/``alwEv``/
  ``alwaysEventually`` (justice);
* past operators: each distinct past subformula becomes a Boolean system
  variable ``a`` with guarantees, as Spectra's translation does:
  ``PREV p``: ``!a`` initially, ``G(a' <-> p)``; ``O p``: ``a <-> p``,
  ``G(a' <-> a | p')``; ``H p``: ``a <-> p``, ``G(a' <-> a & p')``;
  ``p S q``: ``a <-> q``, ``G(a' <-> q' | a & p')``;
* ``pattern`` declarations and instances: the pattern's variables become
  fresh system variables, its initial and safety constraints guarantees,
  its justice constraints justice of the side that instantiates it (as
  Spectra compiles them).  An instance must be a whole constraint
  (optionally under ``G``, which changes nothing for a pattern);
* ``monitor`` declarations: a system variable whose constraints are guarantees;
* ``import "…/DwyerPatterns.spectra"``: an imported file beside the spec is
  read for its patterns, predicates and types; when it is absent the
  library's response pattern ``pRespondsToS(p, s)`` (``G(p -> F s)``,
  a two-state monitor with justice "nothing pending") is built in.

Refused with ``file:line:col`` and the construct named, because a wrong
translation would be worse than none: arrays, quantifiers (``forall``,
``exists``), counters, ``TRIGGERED``/``T``, regular expressions and
triggers (``trig``, ``regexp``), ``weight``, existential guarantees
(``GE``/``GEF``), parametrized constraints, ``.all``/``.any``-style
aggregates, a pattern instance inside a larger formula, next under a past
operator, and the future LTL operators ``F``/``U``/``X`` (not GR(1)).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import TRUE, Const, Formula, Name, Op, conj, disj, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Module
from mcsynth.logic.typecheck import RawClause, build_contract

from mcsynth.formats._common import Token, TokenStream, tokenize

__all__ = ["parse_spectra", "read_spectra"]

_TOKENS = [
    ("comment", r"//[^\n]*|--[^\n]*|/\*[\s\S]*?\*/"),
    ("ws", r"[ \t\r\n]+"),
    ("string", r'"[^"\n]*"'),
    ("op", r"<->|->|\|=>|:=|!=|<=|>=|\.\.|[-+*/%()\[\]{},;:.=<>!&|~?@]"),
    ("num", r"[0-9]+"),
    ("ident", r"\^?[A-Za-z_][A-Za-z0-9_]*"),
]

_OWNERS = {"env": "env", "input": "env", "in": "env", "envvar": "env",
           "sys": "sys", "output": "sys", "out": "sys", "sysvar": "sys",
           "aux": "sys", "auxvar": "sys"}
_CLAUSE = {"asm": "assume", "assumption": "assume", "gar": "guarantee", "guarantee": "guarantee"}
_KIND = {"ini": "init", "initially": "init", "G": "safety", "trans": "safety",
         "alw": "safety", "always": "safety",
         "GF": "justice", "alwEv": "justice", "alwaysEventually": "justice"}
_UNARY_PAST = {"Y": "PREV", "PREV": "PREV", "H": "H", "HISTORICALLY": "H", "O": "O", "ONCE": "O"}
_BINARY_PAST = {"S": "S", "SINCE": "S", "T": "T", "TRIGGERED": "T"}
_REFUSED_DECL = {
    "counter": "counters", "weight": "weights", "regexp": "regular expressions",
    "regtest": "regular-expression tests",
}
_LTL = {"F": "the LTL operator F (eventually)", "X": "the LTL operator X",
        "U": "the LTL operator U (until)", "G": "G (always)", "GF": "GF (always eventually)"}
_REL = ("=", "!=", "<", ">", "<=", ">=")
_BOOLS = {"TRUE": True, "true": True, "FALSE": False, "false": False}


def _refuse(what: str, loc: Loc) -> SpecError:
    return SpecError(f"Spectra {what} are not supported by mcsynth's reader", loc)


# ---------------------------------------------------------------- syntax tree

@dataclass(frozen=True)
class _E:
    """A parsed Spectra expression: ``kind`` with a value and sub-expressions."""

    kind: str           # name num bool op call next past not neg ite in
    val: object
    args: tuple["_E", ...]
    loc: Loc


@dataclass
class _Type:
    kind: Literal["bool", "int", "enum", "ref"]
    lo: object = None
    hi: object = None
    values: tuple[str, ...] = ()
    ref: str = ""
    loc: Loc | None = None
    dims: tuple[object, ...] = ()


@dataclass
class _Pattern:
    name: str
    params: list[str]
    vars: list[tuple[_Type, Token]]
    body: list[tuple[str, _E, Loc]]
    loc: Loc


@dataclass
class _Predicate:
    name: str
    params: list[tuple[_Type, str]]
    body: _E
    loc: Loc


@dataclass
class _Monitor:
    type: _Type
    name: Token
    body: list[tuple[str, _E, Loc]]


@dataclass
class _Decls:
    """Everything a file (and its imports) declares, before elaboration."""

    name: str = "spec"
    vars: list[tuple[str, _Type, Token]] = field(default_factory=list)
    types: dict[str, _Type] = field(default_factory=dict)
    defines: dict[str, _E] = field(default_factory=dict)
    predicates: dict[str, _Predicate] = field(default_factory=dict)
    patterns: dict[str, _Pattern] = field(default_factory=dict)
    monitors: list[_Monitor] = field(default_factory=list)
    clauses: list[tuple[str, str, _E, Loc, str | None]] = field(default_factory=list)
    imports: list[tuple[str, Loc]] = field(default_factory=list)


# ---------------------------------------------------------------- parser

class _Parser:
    def __init__(self, text: str, filename: str) -> None:
        self.filename = filename
        lines = text.split("\n")
        toks = tokenize(text, filename, _TOKENS)
        self.ts = TokenStream(toks, Loc(filename, len(lines), len(lines[-1]) + 1, lines[-1]))
        self.d = _Decls()

    # helpers
    def _ident(self, what: str = "a name") -> Token:
        t = self.ts.peek()
        if t.kind != "ident":
            found = "end of input" if t.kind == "eof" else f'"{t.text}"'
            raise SpecError(f"expected {what}, found {found}", t.loc)
        return self.ts.take()

    def _int(self) -> int:
        neg = self.ts.at("-")
        if neg:
            self.ts.take()
        t = self.ts.peek()
        if t.kind != "num":
            raise SpecError(f'expected a number, found "{t.text}"', t.loc)
        self.ts.take()
        return -int(t.text) if neg else int(t.text)

    def parse(self, library: bool = False) -> _Decls:
        ts = self.ts
        while ts.at("import"):
            ts.take()
            s = ts.peek()
            if s.kind != "string":
                raise SpecError("expected a quoted file name after import", s.loc)
            ts.take()
            self.d.imports.append((s.text[1:-1], s.loc))
        if not ts.at("module", "spec"):
            t = ts.peek()
            raise SpecError('a Spectra file starts with "module NAME" (or "spec NAME")', t.loc)
        ts.take()
        self.d.name = self._ident("the module name").text
        while not ts.done():
            self._decl()
        return self.d

    def _decl(self) -> None:
        ts = self.ts
        t = ts.peek()
        w = t.text
        if t.kind == "ident" and w in _OWNERS:
            ts.take()
            typ = self._type()
            name = self._ident("a variable name")
            ts.expect(";")
            self.d.vars.append((_OWNERS[w], typ, name))
        elif w == "type":
            ts.take()
            name = self._ident("a type name")
            ts.expect("=")
            self.d.types[name.text] = self._type()
            ts.expect(";")
        elif w == "define":
            ts.take()
            while ts.peek().kind == "ident" and ts.peek(1).text in (":=", "["):
                name = ts.take()
                if ts.at("["):
                    raise _refuse("array defines", ts.peek().loc)
                ts.expect(":=")
                self.d.defines[name.text] = self._expr()
                ts.expect(";")
        elif w == "predicate":
            self._predicate()
        elif w == "pattern":
            self._pattern()
        elif w == "monitor":
            ts.take()
            typ = self._type()
            name = self._ident("a monitor name")
            self.d.monitors.append(_Monitor(typ, name, self._block(justice=False)))
        elif w in _CLAUSE:
            self._clause()
        elif w in _REFUSED_DECL:
            raise _refuse(_REFUSED_DECL[w], t.loc)
        else:
            found = "end of input" if t.kind == "eof" else f'"{w}"'
            raise SpecError(f"expected a declaration (env, sys, aux, type, define, predicate, "
                            f"pattern, monitor, asm, gar), found {found}", t.loc)

    def _type(self) -> _Type:
        ts = self.ts
        t = ts.peek()
        if ts.at("boolean"):
            ts.take()
            typ = _Type("bool", loc=t.loc)
        elif ts.at("Int"):
            ts.take()
            ts.expect("(")
            lo = self._bound()
            ts.expect("..")
            hi = self._bound()
            ts.expect(")")
            typ = _Type("int", lo, hi, loc=t.loc)
        elif ts.at("{"):
            ts.take()
            vals = [self._literal()]
            while ts.at(","):
                ts.take()
                vals.append(self._literal())
            ts.expect("}")
            typ = _Type("enum", values=tuple(vals), loc=t.loc)
        elif t.kind == "ident":
            ts.take()
            typ = _Type("ref", ref=t.text, loc=t.loc)
        else:
            raise SpecError(f'expected a type (boolean, Int(a..b), {{A, B}} or a type name), '
                            f'found "{t.text}"', t.loc)
        dims = []
        while ts.at("["):
            ts.take()
            dims.append(self._bound())
            ts.expect("]")
        typ.dims = tuple(dims)
        return typ

    def _literal(self) -> str:
        t = self.ts.peek()
        if t.kind == "num":
            raise _refuse("integer enum values", t.loc)
        return self._ident("an enum value").text

    def _bound(self) -> object:
        t = self.ts.peek()
        if t.kind == "ident":
            self.ts.take()
            return _E("name", t.text, (), t.loc)
        if self.ts.at("("):
            self.ts.take()
            e = self._expr()
            self.ts.expect(")")
            return e
        return self._int()

    def _predicate(self) -> None:
        ts = self.ts
        start = ts.take()
        name = self._ident("a predicate name")
        params: list[tuple[_Type, str]] = []
        ts.expect("(")
        if not ts.at(")"):
            while True:
                typ = self._type()
                params.append((typ, self._ident("a parameter name").text))
                if not ts.at(","):
                    break
                ts.take()
        ts.expect(")")
        if ts.at(":"):
            ts.take()
            body = self._expr()
            ts.expect(";")
        else:
            ts.expect("{", '":" or "{"')
            body = self._expr()
            ts.expect("}")
        self.d.predicates[name.text] = _Predicate(name.text, params, body, start.loc)

    def _pattern(self) -> None:
        ts = self.ts
        start = ts.take()
        name = self._ident("a pattern name")
        params: list[str] = []
        if ts.at("("):
            ts.take()
            params.append(self._ident("a parameter name").text)
            while ts.at(","):
                ts.take()
                params.append(self._ident("a parameter name").text)
            ts.expect(")")
        ts.expect("{")
        pvars: list[tuple[_Type, Token]] = []
        while ts.at("var"):
            ts.take()
            typ = self._type()
            pvars.append((typ, self._ident("a variable name")))
            ts.expect(";")
        body = self._block(justice=True, opened=True)
        self.d.patterns[name.text] = _Pattern(name.text, params, pvars, body, start.loc)

    def _block(self, justice: bool, opened: bool = False) -> list[tuple[str, _E, Loc]]:
        ts = self.ts
        if not opened:
            ts.expect("{")
        out: list[tuple[str, _E, Loc]] = []
        while not ts.at("}"):
            t = ts.peek()
            if t.kind == "eof":
                raise SpecError('expected "}"', t.loc)
            kind = "init"
            if t.kind == "ident" and t.text in _KIND and ts.peek(1).text not in _REL:
                kind = _KIND[t.text]
                ts.take()
                if kind == "justice" and not justice:
                    raise SpecError("a monitor cannot have a justice (GF) constraint", t.loc)
            out.append((kind, self._expr(), t.loc))
            ts.expect(";")
        ts.take()
        return out

    def _clause(self) -> None:
        ts = self.ts
        start = ts.take()
        side = _CLAUSE[start.text]
        label = None
        if ts.peek().kind == "ident" and ts.peek(1).text in (":", "{") \
                and ts.peek().text not in _KIND:
            if ts.peek(1).text == "{":
                raise _refuse("parametrized constraints", ts.peek().loc)
            label = ts.take().text
            ts.take()
        t = ts.peek()
        if t.text == "trig":
            raise _refuse("triggers (trig)", t.loc)
        if t.text in ("GE", "GEF"):
            raise _refuse("existential guarantees (GE, GEF)", t.loc)
        kind = "init"
        if t.kind == "ident" and t.text in _KIND and ts.peek(1).text not in _REL + (";",):
            kind = _KIND[t.text]
            ts.take()
        e = self._expr()
        ts.expect(";")
        self.d.clauses.append((side, kind, e, t.loc, label))

    # expressions
    def _expr(self) -> _E:
        t = self.ts.peek()
        if t.text in ("forall", "exists"):
            self.ts.take()
            var = self._ident("a bound variable")
            self.ts.expect("in")
            typ = self._type()
            self.ts.expect(".")
            return _E("quant", (t.text, var.text, typ), (self._expr(),), t.loc)
        return self._in()

    def _in(self) -> _E:
        ts = self.ts
        e = self._imp()
        neg = False
        if ts.at("not") and ts.peek(1).text == "in":
            ts.take()
            neg = True
        if ts.at("in"):
            t = ts.take()
            ts.expect("{")
            vals = [self._value()]
            while ts.at(","):
                ts.take()
                vals.append(self._value())
            ts.expect("}")
            alts = tuple(_E("op", "=", (e, v), t.loc) for v in vals)
            out = _E("op", "|", alts, t.loc) if len(alts) > 1 else alts[0]
            return _E("not", None, (out,), t.loc) if neg else out
        return e

    def _value(self) -> _E:
        t = self.ts.peek()
        if t.kind == "num":
            self.ts.take()
            if self.ts.at("-"):
                raise _refuse('value ranges in "in" sets', self.ts.peek().loc)
            return _E("num", int(t.text), (), t.loc)
        if t.text in _BOOLS:
            self.ts.take()
            return _E("bool", _BOOLS[t.text], (), t.loc)
        return _E("name", self._ident("a value").text, (), t.loc)

    def _imp(self) -> _E:
        e = self._iff()
        t = self.ts.peek()
        if t.text in ("->", "implies"):
            self.ts.take()
            return _E("op", "->", (e, self._imp()), t.loc)
        return e

    def _iff(self) -> _E:
        e = self._or()
        while self.ts.peek().text in ("<->", "iff"):
            t = self.ts.take()
            e = _E("op", "<->", (e, self._or()), t.loc)
        return e

    def _or(self) -> _E:
        e = self._and()
        while self.ts.peek().text in ("|", "or", "xor"):
            t = self.ts.take()
            e = _E("op", "^" if t.text == "xor" else "|", (e, self._and()), t.loc)
        return e

    def _and(self) -> _E:
        e = self._rel()
        while self.ts.peek().text in ("&", "and"):
            t = self.ts.take()
            e = _E("op", "&", (e, self._rel()), t.loc)
        return e

    def _rel(self) -> _E:
        e = self._rem()
        t = self.ts.peek()
        if t.kind == "op" and t.text in _REL:
            self.ts.take()
            return _E("op", t.text, (e, self._rem()), t.loc)
        return e

    def _rem(self) -> _E:
        e = self._add()
        t = self.ts.peek()
        if t.text in ("mod", "%"):
            raise _refuse("remainders (mod)", t.loc)
        return e

    def _add(self) -> _E:
        e = self._mul()
        while self.ts.peek().text in ("+", "-"):
            t = self.ts.take()
            e = _E("op", t.text, (e, self._mul()), t.loc)
        return e

    def _mul(self) -> _E:
        e = self._binpast()
        while self.ts.peek().text in ("*", "/"):
            t = self.ts.take()
            e = _E("op", t.text, (e, self._binpast()), t.loc)
        return e

    def _binpast(self) -> _E:
        e = self._unary()
        while self.ts.peek().kind == "ident" and self.ts.peek().text in _BINARY_PAST:
            t = self.ts.take()
            op = _BINARY_PAST[t.text]
            if op == "T":
                raise _refuse("TRIGGERED (T) operators", t.loc)
            e = _E("past", op, (e, self._unary()), t.loc)
        return e

    def _unary(self) -> _E:
        t = self.ts.peek()
        if t.kind == "ident" and t.text in _UNARY_PAST:
            self.ts.take()
            return _E("past", _UNARY_PAST[t.text], (self._unary(),), t.loc)
        return self._primary()

    def _args(self) -> tuple[_E, ...]:
        ts = self.ts
        ts.expect("(")
        if ts.at(")"):
            ts.take()
            return ()
        args = [self._in()]
        while ts.at(","):
            ts.take()
            args.append(self._in())
        ts.expect(")")
        return tuple(args)

    def _primary(self) -> _E:
        ts = self.ts
        t = ts.peek()
        if t.kind == "num":
            ts.take()
            return _E("num", int(t.text), (), t.loc)
        if t.text in _BOOLS:
            ts.take()
            return _E("bool", _BOOLS[t.text], (), t.loc)
        if t.text == "(":
            ts.take()
            e = self._expr()
            ts.expect(")")
            return e
        if t.text in ("!", "-"):
            ts.take()
            return _E("not" if t.text == "!" else "neg", None, (self._primary(),), t.loc)
        if t.text == "next":
            ts.take()
            ts.expect("(")
            e = self._in()
            ts.expect(")")
            return _E("next", None, (e,), t.loc)
        if t.text == "ite":
            ts.take()
            args = self._args()
            if len(args) != 3:
                raise SpecError("ite takes three arguments (condition, then, else)", t.loc)
            return _E("ite", None, args, t.loc)
        if t.text == "regexp":
            raise _refuse("regular expressions", t.loc)
        if t.kind == "ident" and t.text in _LTL and (ts.peek(1).kind in ("ident", "num")
                                                     or ts.peek(1).text in ("(", "!")):
            raise SpecError(f"{_LTL[t.text]} inside a formula is outside GR(1) (Spectra "
                            "has G/GF only as the keyword of a whole constraint)", t.loc)
        if t.kind == "ident":
            ts.take()
            if ts.at("("):
                return _E("call", t.text, self._args(), t.loc)
            if ts.at("["):
                idx = []
                while ts.at("["):
                    ts.take()
                    idx.append(self._in())
                    ts.expect("]")
                return _E("index", t.text, tuple(idx), t.loc)
            if ts.at(".") and ts.peek(1).kind == "ident":
                raise _refuse(f"aggregates (.{ts.peek(1).text})", ts.peek().loc)
            return _E("name", t.text, (), t.loc)
        found = "end of input" if t.kind == "eof" else f'"{t.text}"'
        raise SpecError(f"expected an expression, found {found}", t.loc)


# ---------------------------------------------------------------- elaboration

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
            q, var, typ = e.val  # type: ignore[misc]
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


# ---------------------------------------------------------------- entry points

def _parse_imports(d: _Decls, base: Path | None, depth: int = 0) -> None:
    """Read imported files that exist beside the spec (patterns, predicates, types, defines)."""
    if base is None:
        return
    for rel, loc in list(d.imports):
        p = (base / rel)
        if not p.is_file():
            if Path(rel).name == "DwyerPatterns.spectra":
                continue
            raise SpecError(f"cannot read imported file {rel}", loc)
        if depth > 8:
            raise SpecError("imports nested too deeply", loc)
        sub = _Parser(read_source(p), str(p)).parse()
        _parse_imports(sub, p.parent, depth + 1)
        if sub.vars or sub.clauses or sub.monitors:
            raise _refuse("imported files with variables or constraints", loc)
        for table in ("types", "defines", "predicates", "patterns"):
            mine = getattr(d, table)
            for k, v in getattr(sub, table).items():
                mine.setdefault(k, v)
    d.imports = [(rel, loc) for rel, loc in d.imports
                 if Path(rel).name == "DwyerPatterns.spectra" and not (base / rel).is_file()]


def parse_spectra(text: str, filename: str = "<string>", base: Path | None = None) -> Module:
    """Parse Spectra text into a module with one contract (see module docstring)."""
    d = _Parser(text, filename).parse()
    _parse_imports(d, base)
    return _Elaborator(d, filename, text.split("\n")).run()


def read_spectra(path: str | Path) -> Module:
    """Read a ``.spectra`` file."""
    p = Path(path)
    return parse_spectra(read_source(p), str(path), p.parent)

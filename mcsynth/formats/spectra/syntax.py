"""Spectra syntax: tokens, the parsed declarations and the recursive-descent parser.

Precedence and the declaration forms follow Spectra's grammar (see the
package docstring); the parser builds :class:`_Decls` with located
expressions and refuses, at their position, the constructs the package
does not support.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from mcsynth.errors import Loc, SpecError
from mcsynth.formats._common import Token, TokenStream, tokenize

__all__ = ["_E", "_Type", "_Pattern", "_Predicate", "_Monitor", "_Decls", "_Parser", "_refuse",
           "_KIND"]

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

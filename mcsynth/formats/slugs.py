"""slugs files: ``.structuredslugs`` (read and write) and ``.slugsin`` (read and write).

Both formats are slugs' (VerifiableRobotics/slugs, ``doc/input_formats.md``
and ``tools/StructuredSlugsParser``): sections ``[INPUT]``, ``[OUTPUT]``,
``[ENV_INIT]``, ``[SYS_INIT]``, ``[ENV_TRANS]``, ``[SYS_TRANS]``,
``[ENV_LIVENESS]``, ``[SYS_LIVENESS]``, one formula a line (INIT and TRANS
lines are conjoined, each LIVENESS line is one goal), ``#`` comment lines.

* ``.structuredslugs``: declarations ``name`` or ``name:lo...hi``; a line is
  slugs prefix notation when it reads as one (as slugs' compiler decides),
  otherwise infix with slugs' precedence (low to high ``<->``, ``->``, ``^``,
  ``|``, ``&``, unary ``! ~ X next``), comparisons of sums ``= != < <= > >=``.
* ``.slugsin``: Boolean variables only, prefix ``! & | ^``, constants ``0 1``,
  ``'`` for next, memory buffers ``$ N f0 .. fN-1`` (value: the last one) with
  ``? i`` naming element i of the innermost buffer.  The bits ``x@k`` of an
  integer compiled by structured slugs are read as plain Booleans named
  ``x_bitk`` (the range constraints slugs adds keep the meaning).

slugs allows next values in liveness goals (``[]<>`` over transitions); GR(1)
as mcsynth states it does not.  A goal whose names are all primed is read
without the primes (``GF p'`` equals ``GF p``); a goal mixing both gets a
fresh Boolean output ``slugs_live_<side><i>`` with the guarantee
``[](aux' <-> goal)`` and the goal ``[]<> aux``: the same winning plays.

Writing ``.structuredslugs`` is exact for what slugs can say; as in
:mod:`mcsynth.formats.gr1c`, enums become ``0...n-1`` integers and negative
ranges are shifted, both recorded in ``#@mcsynth`` comment lines, and an
atom slugs' compiler cannot translate (``-``, ``*``, ``/``, ``%``, negative
literals) is expanded into an equivalent formula.  Writing ``.slugsin``
bit-blasts integers exactly as slugs' compiler does (``x@0.lo.hi``, ``x@1``,
..., plus the INIT/TRANS constraints that keep a non-power-of-two range).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Callable

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import (
    CMP_OPS, MAX_DEPTH, TRUE, Const, Formula, Name, Op, conj, disj, nesting_depth, prime, walk,
)
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Contract, GR1Spec, Module
from mcsynth.logic.typecheck import RawClause, build_contract
from mcsynth.text import comment_line

from mcsynth.formats._common import (
    Pragmas, Token, TokenStream, expand_atom, parse_pragma, pragma_lines, tokenize, value_set,
)
from mcsynth.formats.gr1c_syntax import contract_name

__all__ = [
    "parse_structuredslugs", "read_structuredslugs", "write_structuredslugs",
    "parse_slugsin", "read_slugsin", "write_slugsin",
]

_SECTIONS = ("INPUT", "OUTPUT", "ENV_INIT", "SYS_INIT", "ENV_TRANS", "SYS_TRANS",
             "ENV_LIVENESS", "SYS_LIVENESS")
_SPECIAL = {"OUTPUT_S": "--IROSfastslow", "OUTPUT_F": "--IROSfastslow",
            "OUTPUT_A": "--analyzeInterleaving", "OUTPUT_B": "--analyzeInterleaving"}
_NAME_OK = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


# ---------------------------------------------------------------- line structure

def _sections(text: str, filename: str, prag: Pragmas
              ) -> dict[str, list[tuple[str, Loc]]]:
    """The lines of each section, with their locations; pragmas collected."""
    lines = text.splitlines()
    out: dict[str, list[tuple[str, Loc]]] = {s: [] for s in _SECTIONS}
    mode: str | None = None
    for i, raw in enumerate(lines, 1):
        stripped = raw.strip()
        col = len(raw) - len(raw.lstrip()) + 1
        loc = Loc(filename, i, col, raw)
        if not stripped:
            continue
        if stripped.startswith("#"):
            parse_pragma(stripped, prag, loc)
            continue
        if stripped.startswith("[") and stripped.endswith("]") and re.fullmatch(
                r"\[[A-Z_]+\]", stripped):
            sec = stripped[1:-1]
            if sec in _SPECIAL:
                raise SpecError(f"section [{sec}] belongs to slugs' {_SPECIAL[sec]} mode, "
                                f"which mcsynth does not implement", loc)
            if sec not in out:
                raise SpecError(f"unknown section [{sec}]; slugs sections are "
                                + ", ".join(f"[{s}]" for s in _SECTIONS), loc)
            mode = sec
            continue
        if mode is None:
            raise SpecError("text before the first section (expected [INPUT], [OUTPUT], ...)",
                            loc)
        # an inline comment is not slugs syntax, but harmless to drop
        body = raw.split("#", 1)[0].rstrip() if "#" in raw else raw.rstrip()
        out[mode].append((body, loc))
    return out


def _declare(entries: list[tuple[str, Loc]], owner: str, prag: Pragmas, structured: bool
             ) -> list[Variable]:
    out: list[Variable] = []
    for text, loc in entries:
        body = text.strip()
        lead = len(text) - len(text.lstrip())
        vloc = Loc(loc.file, loc.line, lead + 1, loc.source_line)
        if ":" in body and structured:
            name, _, rng = body.partition(":")
            name = name.strip()
            m = re.fullmatch(r"\s*(-?[0-9]+)\s*\.\.\.\s*(-?[0-9]+)\s*", rng)
            if m is None:
                raise SpecError(f'expected "{name}:lo...hi" with integer bounds, found '
                                f'"{body}"', vloc)
            lo, hi = int(m.group(1)), int(m.group(2))
            if lo > hi:
                raise SpecError(f"empty range {lo}...{hi} for {name}", vloc)
            dom = Domain.int_range(lo, hi)
        else:
            name, dom = body, BOOL
        ok = (r"[A-Za-z_.][A-Za-z0-9_.]*" if structured
              else r"[A-Za-z_.@][A-Za-z0-9_.@\-]*")  # slugsin bits: x@0.-3.4
        if not re.fullmatch(ok, name):
            raise SpecError(f'invalid variable name "{name}"', vloc)
        want = prag.domain_for(name)
        if want is not None:
            if want.size != dom.size or not dom.is_int or dom.lo != 0:
                raise SpecError(f"the #@mcsynth pragma gives {name} the domain {want} but it "
                                f"is declared {body}", vloc)
            dom = want
        out.append(Variable(name, dom, owner, vloc))  # type: ignore[arg-type]
    return out


# ---------------------------------------------------------------- infix formulas

_INFIX_TOKENS = [
    ("ws", r"[ \t\r]+"),
    ("op", r"<-->|<->|-->|->|\\/|/\\|\|\||&&|!=|<=|>=|<>|\[\]|\(\)"),
    ("word", r"[a-zA-Z_.'@][a-zA-Z0-9_.'@]*"),
    ("num", r"[0-9]+"),
    ("char", r"[()\[\]!~&|^=<>+\-*]"),
]
_IFF, _IMP = ("<->", "<-->"), ("->", "-->")
_OR, _AND = ("|", "||", "\\/"), ("&", "&&", "/\\")


class _Infix:
    def __init__(self, text: str, loc: Loc, bools: set[str], known: set[str]) -> None:
        toks = tokenize(text, loc.file, _INFIX_TOKENS, line_offset=loc.line - 1)
        self.ts = TokenStream(toks, Loc(loc.file, loc.line, len(text) + 1, loc.source_line))
        self.bools = bools
        self.known = known
        self.src = loc.source_line

    def parse(self) -> Formula:
        f = self.iff()
        if not self.ts.done():
            t = self.ts.peek()
            raise SpecError(f'unexpected "{t.text}"', t.loc)
        return f

    def _binary(self, sub: Callable[[], Formula], ops: tuple[str, ...], name: str,
                chain: bool) -> Formula:
        left = sub()
        if not chain:
            while self.ts.at(*ops):
                t = self.ts.take()
                left = Op(name, (left, sub()), t.loc)
            return left
        # one n-ary node, its operands collected first (a tuple grown per
        # operand would make an n-term chain cost n^2)
        args = [left]
        loc = None
        while self.ts.at(*ops):
            t = self.ts.take()
            loc = loc or t.loc
            args.append(sub())
        return left if loc is None else Op(name, tuple(args), loc)

    def iff(self) -> Formula:
        return self._binary(self.imp, _IFF, "<->", False)

    def imp(self) -> Formula:
        return self._binary(self.xor, _IMP, "->", False)

    def xor(self) -> Formula:
        return self._binary(self.disj, ("^",), "^", False)

    def disj(self) -> Formula:
        return self._binary(self.conj, _OR, "|", True)

    def conj(self) -> Formula:
        return self._binary(self.temporal, _AND, "&", True)

    def temporal(self) -> Formula:
        f = self.unary()
        t = self.ts.peek()
        if t.kind == "word" and t.text in ("U", "W"):
            raise SpecError(f"outside GR(1): the {t.text} operator", t.loc)
        return f

    def unary(self) -> Formula:
        ts = self.ts
        t = ts.peek()
        if t.text in ("!", "~"):
            ts.take()
            return Op("!", (self.unary(),), t.loc)
        if t.text in ("X", "next", "()"):
            ts.take()
            inner = self.unary()
            try:
                return prime(inner)
            except ValueError as e:
                raise SpecError(f"outside GR(1): {e}", t.loc) from None
        if t.text in ("F", "G", "<>", "[]"):
            raise SpecError(f"outside GR(1): the temporal operator {t.text} in a slugs line "
                            f"(the section says whether a line is init, safety or liveness)",
                            t.loc)
        return self.atom()

    def atom(self) -> Formula:
        ts = self.ts
        t = ts.peek()
        if t.text in ("TRUE", "FALSE"):
            ts.take()
            return Const(t.text == "TRUE", t.loc)
        if t.text in ("(", "["):
            save = ts.i
            try:
                return self.comparison()
            except SpecError:
                ts.i = save
            ts.take()
            f = self.iff()
            ts.expect(")" if t.text == "(" else "]")
            return f
        if t.kind == "word" and t.text.rstrip("'") in self.bools and not self._cmp_follows():
            ts.take()
            return self._name(t)
        if t.kind in ("word", "num"):
            return self.comparison()
        found = "end of line" if t.kind == "eof" else f'"{t.text}"'
        raise SpecError(f"expected a formula, found {found}", t.loc)

    def _cmp_follows(self) -> bool:
        return self.ts.peek(1).text in CMP_OPS

    def _name(self, t: Token) -> Name:
        base = t.text.rstrip("'")
        if base not in self.known:
            raise SpecError(f'undeclared variable "{base}", the declared variables are: '
                            + (", ".join(sorted(self.known)) or "(none)"), t.loc)
        primes = len(t.text) - len(base)
        if primes > 1 or "'" in base:
            raise SpecError(f'bad name "{t.text}" (one trailing \' marks the next value)', t.loc)
        return Name(base, primes == 1, t.loc)

    def comparison(self) -> Formula:
        left = self.sum()
        t = self.ts.peek()
        if t.text not in CMP_OPS:
            found = "end of line" if t.kind == "eof" else f'"{t.text}"'
            raise SpecError(f"expected a comparison (= != < <= > >=), found {found}", t.loc)
        self.ts.take()
        right = self.sum()
        return Op(t.text, (left, right), t.loc)

    def sum(self) -> Formula:
        left = self.product()
        while self.ts.at("+", "-"):
            t = self.ts.take()
            left = Op(t.text, (left, self.product()), t.loc)
        return left

    def product(self) -> Formula:
        left = self.num_atom()
        while self.ts.at("*"):
            t = self.ts.take()
            left = Op("*", (left, self.num_atom()), t.loc)
        return left

    def num_atom(self) -> Formula:
        ts = self.ts
        t = ts.take()
        if t.kind == "num":
            return Const(int(t.text), t.loc)
        if t.kind == "word" and t.text not in ("TRUE", "FALSE", "X", "F", "G", "U", "W", "next"):
            return self._name(t)
        if t.text == "(":
            f = self.sum()
            ts.expect(")")
            return f
        found = "end of line" if t.kind == "eof" else f'"{t.text}"'
        raise SpecError(f"expected a number or an integer variable, found {found}", t.loc)


# ---------------------------------------------------------------- prefix formulas

def _prefix_tokens(text: str, loc: Loc) -> list[tuple[str, Loc]]:
    out = []
    for m in re.finditer(r"\S+", text):
        out.append((m.group(), Loc(loc.file, loc.line, m.start() + 1, loc.source_line)))
    return out


def _is_prefix(text: str, bools: set[str]) -> bool:
    """slugs' own test: the tokens, applied right to left, leave one value."""
    depth = 0
    toks = text.split()
    if not toks:
        return False
    for tok in reversed(toks):
        if tok in ("|", "&", "^"):
            if depth < 2:
                return False
            depth -= 1
        elif tok == "!":
            if depth < 1:
                return False
        elif tok in ("0", "1") or tok.rstrip("'") in bools and tok.count("'") <= 1:
            depth += 1
        else:
            return False
    return depth == 1


class _Prefix:
    def __init__(self, text: str, loc: Loc, rename: dict[str, str], bools: set[str]) -> None:
        self.toks = _prefix_tokens(text, loc)
        self.i = 0
        self.end = Loc(loc.file, loc.line, len(text) + 1, loc.source_line)
        self.rename = rename
        self.bools = bools
        self.memory: list[list[Formula]] = []

    def parse(self) -> Formula:
        f = self.formula()
        if self.i < len(self.toks):
            tok, loc = self.toks[self.i]
            raise SpecError(f'extra "{tok}" after a complete prefix formula', loc)
        return f

    def next(self) -> tuple[str, Loc]:
        if self.i >= len(self.toks):
            raise SpecError("incomplete prefix formula (an operator lacks an operand)", self.end)
        t = self.toks[self.i]
        self.i += 1
        return t

    def number(self) -> int:
        tok, loc = self.next()
        if not tok.isdigit():
            raise SpecError(f'expected a number, found "{tok}"', loc)
        return int(tok)

    def formula(self) -> Formula:
        tok, loc = self.next()
        if tok == "!":
            return Op("!", (self.formula(),), loc)
        if tok in ("&", "|", "^"):
            a = self.formula()
            b = self.formula()
            return Op(tok, (a, b), loc)
        if tok == "1":
            return Const(True, loc)
        if tok == "0":
            return Const(False, loc)
        if tok == "$":
            n = self.number()
            if n < 1:
                raise SpecError("a $ buffer needs at least one formula", loc)
            self.memory.append([])
            for _ in range(n):
                self.memory[-1].append(self.formula())
            return self.memory.pop()[-1]
        if tok == "?":
            k = self.number()
            if not self.memory:
                raise SpecError("? outside a $ buffer", loc)
            if k >= len(self.memory[-1]):
                raise SpecError(f"? {k} refers to a buffer element not defined yet", loc)
            return self.memory[-1][k]
        base = tok[:-1] if tok.endswith("'") else tok
        if base not in self.bools:
            raise SpecError(f'undeclared variable "{base}"', loc)
        return Name(self.rename.get(base, base), tok.endswith("'"), loc)


# ---------------------------------------------------------------- building

def _decode(f: Formula, vars_: dict[str, Variable], prag: Pragmas) -> Formula:
    """Literal values in the true domains (enum/offset pragmas; out-of-range literals)."""
    if isinstance(f, (Const, Name)):
        if isinstance(f, Name) and prag.ints and f.name in prag.ints:
            v = vars_.get(f.name)
            if v is not None and v.domain.lo != 0:
                return Op("-", (f, Const(v.domain.lo)), f.loc)
        return f
    if f.op in CMP_OPS and isinstance(f.args[0], Name) and isinstance(f.args[1], Const) \
            and isinstance(f.args[1].value, int) and not isinstance(f.args[1].value, bool):
        name, num = f.args
        assert isinstance(name, Name) and isinstance(num, Const)
        v = vars_.get(name.name)
        if v is not None and not v.domain.is_bool:
            d = v.domain
            k = int(num.value) + (d.lo if (prag.ints and name.name in prag.ints) else 0)
            if d.is_enum:
                if f.op in ("=", "!=") and 0 <= k < d.size:
                    return Op(f.op, (name, Const(d.values[k], num.loc)), f.loc)
            elif f.op not in ("=", "!=") or d.lo <= k <= d.hi:
                return Op(f.op, (name, Const(k, num.loc)), f.loc)
            codes = [c for c in d.codes() if _cmp(f.op, c, k)]
            return value_set(v, name.primed, codes)
    return Op(f.op, tuple(_decode(a, vars_, prag) for a in f.args), f.loc)


def _cmp(op: str, a: int, b: int) -> bool:
    return {"=": a == b, "!=": a != b, "<": a < b, "<=": a <= b,
            ">": a > b, ">=": a >= b}[op]


def _build(secs: dict[str, list[tuple[str, Loc]]], variables: list[Variable],
           parse_line: Callable[[str, Loc], Formula], filename: str, prag: Pragmas,
           first: Loc) -> Module:
    vars_ = {v.name: v for v in variables}
    raw: list[RawClause] = []
    extra_vars: list[Variable] = []
    kinds = {"INIT": "init", "TRANS": "safety", "LIVENESS": "justice"}
    for sec in ("ENV_INIT", "SYS_INIT", "ENV_TRANS", "SYS_TRANS", "ENV_LIVENESS", "SYS_LIVENESS"):
        side = "assume" if sec.startswith("ENV") else "guarantee"
        kind = kinds[sec.split("_", 1)[1]]
        for i, (text, loc) in enumerate(secs[sec]):
            try:
                f = parse_line(text, loc)
            except RecursionError:
                raise SpecError(f"formula nested too deeply (at most {MAX_DEPTH} levels)",
                                loc) from None
            d = nesting_depth(f)
            if d > MAX_DEPTH:
                raise SpecError(f"formula nested too deeply ({d} levels; at most {MAX_DEPTH})",
                                loc)
            f = _decode(f, vars_, prag)
            if kind == "justice":
                f, aux = _live(f, side, len(extra_vars), vars_, loc)
                if aux is not None:
                    extra_vars.append(aux[0])
                    raw.append(RawClause("guarantee", "safety", aux[1], loc))
            raw.append(RawClause(side, kind, f, loc))  # type: ignore[arg-type]
    name = prag.contract or contract_name(filename)
    contract = build_contract(name, variables + extra_vars, raw, first)
    return Module((contract,), (), filename)


def _live(f: Formula, side: str, n: int, vars_: dict[str, Variable], loc: Loc
          ) -> tuple[Formula, tuple[Variable, Formula] | None]:
    ns = [x for x in walk(f) if isinstance(x, Name) and x.name in vars_]
    if not any(x.primed for x in ns):
        return f, None
    if all(x.primed for x in ns):
        return _unprime(f), None
    base = f"slugs_live_{'env' if side == 'assume' else 'sys'}{n}"
    name = base
    k = 0
    while name in vars_:
        k += 1
        name = f"{base}_{k}"
    aux = Variable(name, BOOL, "sys", loc)
    vars_[name] = aux
    return Name(name, False, loc), (aux, Op("<->", (Name(name, True, loc), f), loc))


def _unprime(f: Formula) -> Formula:
    if isinstance(f, Const):
        return f
    if isinstance(f, Name):
        return Name(f.name, False, f.loc)
    return Op(f.op, tuple(_unprime(a) for a in f.args), f.loc)


def _read(path: str | Path) -> str:
    return read_source(path, "slugs file")


def _first(text: str, filename: str) -> Loc:
    lines = text.splitlines()
    return Loc(filename, 1, 1, lines[0] if lines else "")


def parse_structuredslugs(text: str, filename: str = "<string>") -> Module:
    """Parse ``.structuredslugs`` text into a one-contract module."""
    prag = Pragmas()
    secs = _sections(text, filename, prag)
    variables = (_declare(secs["INPUT"], "env", prag, True)
                 + _declare(secs["OUTPUT"], "sys", prag, True))
    bools = {v.name for v in variables if v.domain.is_bool}
    known = {v.name for v in variables}

    def line(text: str, loc: Loc) -> Formula:
        try:
            if _is_prefix(text, bools):
                return _Prefix(text, loc, {}, bools).parse()
            return _Infix(text, loc, bools, known).parse()
        except RecursionError:
            raise SpecError("formula nested too deeply", loc) from None

    return _build(secs, variables, line, filename, prag, _first(text, filename))


def read_structuredslugs(path: str | Path) -> Module:
    return parse_structuredslugs(_read(path), str(path))


def _sanitize(name: str) -> str:
    m = re.fullmatch(r"(.*)@([0-9]+)(?:\.-?[0-9]+\.-?[0-9]+)?", name)
    if m:
        name = f"{m.group(1)}_bit{m.group(2)}"
    name = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return name if _NAME_OK.match(name) else "v_" + name


def parse_slugsin(text: str, filename: str = "<string>") -> Module:
    """Parse ``.slugsin`` text (Boolean variables, prefix formulas)."""
    prag = Pragmas()
    secs = _sections(text, filename, prag)
    raw_vars = (_declare(secs["INPUT"], "env", prag, False)
                + _declare(secs["OUTPUT"], "sys", prag, False))
    rename: dict[str, str] = {}
    variables: list[Variable] = []
    taken: dict[str, str] = {}
    for v in raw_vars:
        new = _sanitize(v.name)
        if new in taken and taken[new] != v.name:
            raise SpecError(f'variable "{v.name}" and "{taken[new]}" both become "{new}"', v.loc)
        taken[new] = v.name
        rename[v.name] = new
        variables.append(Variable(new, v.domain, v.owner, v.loc))
    bools = {v.name for v in raw_vars}

    def line(text: str, loc: Loc) -> Formula:
        try:
            return _Prefix(text, loc, rename, bools).parse()
        except RecursionError:
            raise SpecError("formula nested too deeply", loc) from None

    return _build(secs, variables, line, filename, prag, _first(text, filename))


def read_slugsin(path: str | Path) -> Module:
    return parse_slugsin(_read(path), str(path))


# ---------------------------------------------------------------- structured writer

def _sum_ok(f: Formula, vars_: dict[str, Variable]) -> bool:
    """Can slugs' compiler translate this number expression (sums of variables and numerals)?"""
    if isinstance(f, Const):
        return isinstance(f.value, int) and not isinstance(f.value, bool) and f.value >= 0
    if isinstance(f, Name):
        v = vars_.get(f.name)
        return v is not None and v.domain.is_int and v.domain.lo >= 0
    return f.op == "+" and all(_sum_ok(a, vars_) for a in f.args)


class _SlugsWriter:
    def __init__(self, variables: tuple[Variable, ...]) -> None:
        self.vars = {v.name: v for v in variables}

    def emit(self, f: Formula) -> str:
        if isinstance(f, Const):
            if isinstance(f.value, bool):
                return "TRUE" if f.value else "FALSE"
            return str(f.value)
        if isinstance(f, Name):
            return f.name + ("'" if f.primed else "")
        op = f.op
        if op == "!":
            return "!" + self.sub(f.args[0])
        if op in ("&", "|", "^", "->", "<->"):
            return f" {op} ".join(self.sub(a) for a in f.args)
        if op == "ite":
            cs, ts, es = (self.sub(x) for x in f.args)
            return f"({cs} -> {ts}) & (!{cs} -> {es})"
        if op == "+":
            return " + ".join(self.sub(a) for a in f.args)
        if op in CMP_OPS:
            return self.comparison(f)
        raise SpecError(f'slugs has no operator "{op}" here', f.loc)

    def sub(self, f: Formula) -> str:
        s = self.emit(f)
        atomic = isinstance(f, (Const, Name)) or (isinstance(f, Op) and f.op == "!")
        return s if atomic else f"({s})"

    def comparison(self, f: Op) -> str:
        a, b = f.args
        op = f.op
        va = self.vars.get(a.name) if isinstance(a, Name) else None
        vb = self.vars.get(b.name) if isinstance(b, Name) else None
        if va is not None and va.domain.is_bool or vb is not None and vb.domain.is_bool:
            if op in ("=", "!="):
                sym = "<->" if op == "=" else "^"
                return f"{self.sub(a)} {sym} {self.sub(b)}"
        if isinstance(a, Name) and isinstance(b, Const) and va is not None:
            d = va.domain
            if d.is_enum and isinstance(b.value, str) and op in ("=", "!="):
                return f"{self.emit(a)} {op} {d.values.index(b.value)}"
            if d.is_int and isinstance(b.value, int) and not isinstance(b.value, bool):
                k = b.value - (d.lo if d.lo < 0 else 0)
                if k < 0:
                    return "TRUE" if op in ("!=", ">", ">=") else "FALSE"
                return f"{self.emit(a)} {op} {k}"
        if va is not None and vb is not None and va.domain.is_enum and vb.domain == va.domain \
                and op in ("=", "!="):
            return f"{self.emit(a)} {op} {self.emit(b)}"
        if _sum_ok(a, self.vars) and _sum_ok(b, self.vars):
            return f"{self.emit(a)} {op} {self.emit(b)}"
        return self.emit(expand_atom(f, self.vars, "slugs", f.loc))


def write_structuredslugs(spec: Contract | GR1Spec) -> str:
    """``.structuredslugs`` text for a contract or spec (see module docstring)."""
    c = spec.as_contract() if isinstance(spec, GR1Spec) else spec
    variables = c.inputs + c.outputs
    for v in variables:
        if not _NAME_OK.match(v.name) or v.name in ("TRUE", "FALSE", "X", "F", "G", "U", "W",
                                                     "next"):
            raise SpecError(f'variable "{v.name}" is not a valid slugs name', v.loc)
    w = _SlugsWriter(variables)
    lines = [f"# structured slugs specification written by mcsynth from contract {comment_line(c.name)}"]
    lines += pragma_lines(c.name, variables, lambda v: v.domain.lo < 0)

    def decl(v: Variable) -> str:
        d = v.domain
        if d.is_bool:
            return v.name
        if d.is_enum or d.lo < 0:
            return f"{v.name}:0...{d.size - 1}"
        return f"{v.name}:{d.lo}...{d.hi}"

    for sec, vs in (("INPUT", c.inputs), ("OUTPUT", c.outputs)):
        lines.append(f"[{sec}]")
        lines += [decl(v) for v in vs]
        lines.append("")
    for prefix, a in (("ENV", c.assumptions), ("SYS", c.guarantees)):
        for sec, clauses in (("INIT", a.init), ("TRANS", a.safety), ("LIVENESS", a.justice)):
            if not clauses:
                continue
            lines.append(f"[{prefix}_{sec}]")
            lines += [w.emit(cl.formula) for cl in clauses]
            lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------- slugsin writer

def _nbits(d: Domain) -> int:
    n = 0
    while 2 ** n <= d.hi - d.lo:
        n += 1
    return n


def _bit_names(v: Variable) -> list[str]:
    d = v.domain
    lo, hi = (0, d.size - 1) if d.is_enum else (d.lo, d.hi)
    return [f"{v.name}@{i}" + (f".{lo}.{hi}" if i == 0 else "") for i in range(_nbits(d))]


def _bits_le(bits: list[Formula], m: int) -> Formula:
    """Unsigned ``bits <= m`` (bits least significant first)."""
    out: Formula = TRUE
    for i, b in enumerate(bits):
        if (m >> i) & 1:
            out = disj([Op("!", (b,)), out]) if out != TRUE else TRUE
        else:
            out = conj([Op("!", (b,)), out])
    if m >= 2 ** len(bits) - 1:
        return TRUE
    return out


class _Blaster:
    def __init__(self, variables: tuple[Variable, ...]) -> None:
        self.vars = {v.name: v for v in variables}
        self.bits = {v.name: _bit_names(v) for v in variables if not v.domain.is_bool}

    def bitvec(self, n: Name) -> list[Formula]:
        return [Name(b, n.primed) for b in self.bits[n.name]]

    def code_eq(self, n: Name, code: int) -> Formula:
        bits = self.bitvec(n)
        return conj([b if (code >> i) & 1 else Op("!", (b,)) for i, b in enumerate(bits)])

    def lower(self, f: Formula) -> Formula:
        """``f`` over Booleans and bits only."""
        if isinstance(f, Const):
            return f
        if isinstance(f, Name):
            return f
        if f.op in CMP_OPS:
            return self.lower_atoms(expand_atom(f, self.vars, "slugsin", f.loc))
        if f.op == "ite":
            c, a, b = (self.lower(x) for x in f.args)
            return Op("|", (Op("&", (c, a)), Op("&", (Op("!", (c,)), b))))
        return Op(f.op, tuple(self.lower(a) for a in f.args), f.loc)

    def lower_atoms(self, f: Formula) -> Formula:
        if isinstance(f, (Const, Name)):
            return f
        if f.op in CMP_OPS:
            n, k = f.args
            assert isinstance(n, Name) and isinstance(k, Const)
            d = self.vars[n.name].domain
            code = d.values.index(k.value) if d.is_enum else int(k.value) - d.lo
            if f.op == "=":
                return self.code_eq(n, code)
            if f.op == "<=":
                return _bits_le(self.bitvec(n), code)
            if f.op == ">=":
                return Op("!", (_bits_le(self.bitvec(n), code - 1),)) if code > 0 else TRUE
            raise AssertionError(f.op)
        return Op(f.op, tuple(self.lower_atoms(a) for a in f.args), f.loc)


def _prefix(f: Formula) -> str:
    out: list[str] = []

    def go(g: Formula) -> None:
        if isinstance(g, Const):
            out.append("1" if g.value else "0")
        elif isinstance(g, Name):
            out.append(g.name + ("'" if g.primed else ""))
        elif g.op == "!":
            out.append("!")
            go(g.args[0])
        elif g.op in ("&", "|", "^"):
            args = list(g.args)
            out.extend([g.op] * (len(args) - 1))
            for a in args:
                go(a)
        elif g.op == "->":
            out.extend(["|", "!"])
            go(g.args[0])
            go(g.args[1])
        elif g.op == "<->":
            out.extend(["!", "^"])
            go(g.args[0])
            go(g.args[1])
        else:
            raise AssertionError(g.op)

    go(f)
    return " ".join(out)


def write_slugsin(spec: Contract | GR1Spec) -> str:
    """``.slugsin`` text (bit-blasted) for a contract or spec."""
    c = spec.as_contract() if isinstance(spec, GR1Spec) else spec
    variables = c.inputs + c.outputs
    for v in variables:
        if not _NAME_OK.match(v.name):
            raise SpecError(f'variable "{v.name}" is not a valid slugs name', v.loc)
    b = _Blaster(variables)
    lines = [f"# slugsin specification written by mcsynth from contract {comment_line(c.name)}"]
    for v in variables:
        if v.domain.is_enum:
            lines.append(f"# {v.name}: " + ", ".join(
                f"{i} = {x}" for i, x in enumerate(v.domain.values)))
    extra: dict[str, list[str]] = {"ENV_INIT": [], "SYS_INIT": [], "ENV_TRANS": [],
                                   "SYS_TRANS": []}
    for sec, vs in (("INPUT", c.inputs), ("OUTPUT", c.outputs)):
        lines.append(f"[{sec}]")
        side = "ENV" if sec == "INPUT" else "SYS"
        for v in vs:
            if v.domain.is_bool:
                lines.append(v.name)
                continue
            lines += b.bits[v.name]
            d = v.domain
            if 2 ** _nbits(d) != d.size:
                n = Name(v.name)
                extra[f"{side}_INIT"].append(_prefix(_bits_le(b.bitvec(n), d.size - 1)))
                extra[f"{side}_TRANS"].append(
                    _prefix(_bits_le(b.bitvec(Name(v.name, True)), d.size - 1)))
        lines.append("")
    for prefix, a in (("ENV", c.assumptions), ("SYS", c.guarantees)):
        for sec, clauses in (("INIT", a.init), ("TRANS", a.safety), ("LIVENESS", a.justice)):
            body = extra.get(f"{prefix}_{sec}", []) + [_prefix(b.lower(cl.formula))
                                                       for cl in clauses]
            if not body:
                continue
            lines.append(f"[{prefix}_{sec}]")
            lines += body
            lines.append("")
    return "\n".join(lines)


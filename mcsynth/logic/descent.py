"""The recursive-descent path of the native parser: fast, and only for text that parses.

A line-by-line regex lexer and a precedence-climbing parser over the same
grammar as :mod:`mcsynth.logic.lalr`, building the same nodes with the same
locations.  It only *accepts*: at the first thing it does not like (a syntax
error, a reserved word, a bad range, a type error from build_contract, a
too-deep formula, Python's recursion limit) it raises :class:`Decline`, and
the text goes through the LALR path, which raises the exact error with its
position and plain-words message.  So error messages are those of the
grammar by construction, and ``test_parser*.py`` checks on the corpus and on
random text that both paths give equal modules with equal locations.  A
generated 25-cell / 5-robot system file (0.6 MB) parses about three times
faster than through the LALR tables.
"""

from __future__ import annotations

import re
from typing import Any

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import MAX_DEPTH, Const, Formula, Name, Op, nesting_depth, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import CheckDecl, Contract, ContractExpr, ContractOp, ContractRef
from mcsynth.logic.tokens import KEYWORDS, SYM_RE, SYMBOLS, UNARY_OPS
from mcsynth.logic.typecheck import Kind, RawClause, build_contract

__all__ = ["Decline", "descent"]


class Decline(Exception):
    """The recursive-descent path gives the text to the LALR path."""


# precedence levels, low to high (grammar.lark): ite, <->, ->, ||, ^, &&,
# U/R, unary ! X [] <>, comparison, + -, * / %, unary minus, atoms
(_LV_ITE, _LV_IFF, _LV_IMP, _LV_OR, _LV_XOR, _LV_AND, _LV_UNTIL, _LV_UNARY, _LV_CMP,
 _LV_ARITH, _LV_TERM, _LV_FACTOR, _LV_ATOM) = range(13)

# infix token -> (level, least level of the left operand, level of the right
# operand): left-associative a level L takes L on the left and L+1 on the
# right, right-associative L+1 and L, non-associative (comparison) L+1 and L+1
_INFIX: dict[str, tuple[int, int, int]] = {
    "IFF": (_LV_IFF, _LV_IFF, _LV_IMP),
    "IMPLIES": (_LV_IMP, _LV_OR, _LV_IMP),
    "OR": (_LV_OR, _LV_OR, _LV_XOR),
    "XOR": (_LV_XOR, _LV_XOR, _LV_AND),
    "AND": (_LV_AND, _LV_AND, _LV_UNTIL),
    "UNTIL": (_LV_UNTIL, _LV_UNARY, _LV_UNTIL),
    "RELEASE": (_LV_UNTIL, _LV_UNARY, _LV_UNTIL),
    "CMP": (_LV_CMP, _LV_ARITH, _LV_ARITH),
    "PLUS": (_LV_ARITH, _LV_ARITH, _LV_TERM),
    "MINUS": (_LV_ARITH, _LV_ARITH, _LV_TERM),
    "MULOP": (_LV_TERM, _LV_TERM, _LV_FACTOR),
}
_INFIX_OP = {"IFF": "<->", "IMPLIES": "->", "XOR": "^", "UNTIL": "U", "RELEASE": "R",
             "PLUS": "+", "MINUS": "-"}

# a line's tokens: 1 word, 2 number, 3 primes, 4 symbol, 5 any other character
# (lark's whitespace is [ \t\r\f]; anything else is a token or an error)
_LINE_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|([0-9]+)|('+)|(" + SYM_RE
                         + r")|([^ \t\r\f])")
_GROUP_TYPE = ("BAD", "NAME", "INT", "PRIME", "BAD", "BAD")
_FIXED_TYPE = {**KEYWORDS, **SYMBOLS}

_NEW = object.__new__


def _loc_maker(filename: str, lines: list[str]) -> Any:
    """``(line, col) -> Loc``, filling the frozen dataclass's fields directly.

    ``Loc.__init__`` (generated, frozen) costs one ``object.__setattr__`` per
    field, a fifth of the parse of a large file; the instances are the same.
    """
    probe = _NEW(Loc)
    if not hasattr(probe, "__dict__"):  # pragma: no cover - if Loc ever gets slots
        return lambda line, col: Loc(filename, line, col, lines[line - 1])

    def make(line: int, col: int) -> Loc:
        loc = _NEW(Loc)
        d = loc.__dict__
        d["file"] = filename
        d["line"] = line
        d["col"] = col
        d["source_line"] = lines[line - 1]
        return loc
    return make


def _lex(lines: list[str]) -> tuple[list[str], list[str], list[int], list[int]]:
    """Token types, texts, lines and 1-based columns, ending with ``$END``."""
    raw: list[tuple[int, str, int, int]] = []
    scan = _LINE_TOKEN.finditer
    for ln, line in enumerate(lines, 1):
        if "#" in line or "//" in line:
            # no token contains # or //: a comment starts at the first one
            cut = [i for i in (line.find("#"), line.find("//")) if i >= 0]
            line = line[:min(cut)]
        raw.extend([(m.lastindex or 5, m.group(), ln, m.start() + 1) for m in scan(line)])
    fixed, group = _FIXED_TYPE, _GROUP_TYPE
    types = [fixed.get(v) or group[g] for g, v, _, _ in raw]
    texts = [r[1] for r in raw]
    lns = [r[2] for r in raw]
    cols = [r[3] for r in raw]
    last = len(lines)
    types.append("$END")
    texts.append("")
    lns.append(last)
    cols.append(len(lines[-1]) + 1)
    return types, texts, lns, cols


def descent(text: str, filename: str, lines: list[str], start: str) -> Any:
    """Parse ``text`` like the grammar's ``start`` rule, or raise :class:`Decline`."""
    T, V, LN, CO = _lex(lines)
    make_loc = _loc_maker(filename, lines)
    pos = 0

    def loc(k: int) -> Loc:
        return make_loc(LN[k], CO[k])  # type: ignore[no-any-return]

    def expect(ty: str) -> None:
        nonlocal pos
        if T[pos] != ty:
            raise Decline
        pos += 1

    def number(k: int) -> int:
        try:
            return int(V[k])
        except ValueError:  # too many digits: the LALR path says so
            raise Decline from None

    def signed_int_at(k: int) -> bool:
        # the grammar's SIGNED_INT: a minus written right against the digits
        return T[k + 1] == "INT" and LN[k + 1] == LN[k] and CO[k + 1] == CO[k] + 1

    def expr(min_level: int) -> Formula:
        nonlocal pos
        k = pos
        ty = T[k]
        left: Formula
        if ty == "NAME":
            pos = k + 1
            if T[pos] == "PRIME":
                if len(V[pos]) > 1:
                    raise Decline
                pos += 1
                left = Name(V[k], True, loc(k))
            else:
                left = Name(V[k], False, loc(k))
            lv = _LV_ATOM
        elif ty == "INT":
            pos = k + 1
            left = Const(number(k), loc(k))
            lv = _LV_ATOM
        elif ty in UNARY_OPS:
            if min_level > _LV_UNARY:
                raise Decline
            pos = k + 1
            arg = expr(_LV_UNARY)
            left = Op(UNARY_OPS[ty], (arg,), loc(k))
            lv = _LV_UNARY
        elif ty == "LPAR":
            pos = k + 1
            left = expr(_LV_ITE)
            expect("_RPAR")
            lv = _LV_ATOM
        elif ty == "MINUS":
            if signed_int_at(k):
                pos = k + 2
                left = Const(-number(k + 1), loc(k))
            else:
                pos = k + 1
                arg = expr(_LV_FACTOR)
                left = Op("neg", (arg,), loc(k))
            lv = _LV_FACTOR
        elif ty == "TRUE" or ty == "FALSE":
            pos = k + 1
            left = Const(ty == "TRUE", loc(k))
            lv = _LV_ATOM
        elif ty == "NEXT":
            pos = k + 1
            expect("LPAR")
            arg = expr(_LV_ITE)
            expect("_RPAR")
            try:
                left = prime(arg)
            except ValueError:
                raise Decline from None
            lv = _LV_ATOM
        elif ty == "IF":
            if min_level > _LV_ITE:
                raise Decline
            pos = k + 1
            c = expr(_LV_ITE)
            expect("THEN")
            a = expr(_LV_ITE)
            expect("ELSE")
            b = expr(_LV_ITE)
            # the else branch took every operator that follows
            return Op("ite", (c, a, b), loc(k))
        else:
            raise Decline
        infix = _INFIX
        while True:
            ty = T[pos]
            info = infix.get(ty)
            if info is None:
                return left
            level, need, right = info
            if level < min_level or lv < need:
                return left
            k = pos
            pos += 1
            if ty == "AND" or ty == "OR":
                args = [left, expr(right)]
                while T[pos] == ty:
                    pos += 1
                    args.append(expr(right))
                left = Op("&" if ty == "AND" else "|", tuple(args), loc(k))
            else:
                b = expr(right)
                if ty == "CMP":
                    op = "=" if V[k] == "==" else V[k]
                elif ty == "MULOP":
                    op = V[k]
                else:
                    op = _INFIX_OP[ty]
                left = Op(op, (left, b), loc(k))
            lv = level

    def too_deep(f: Formula, first: int) -> bool:
        # an Op per token at most: a clause shorter than MAX_DEPTH tokens is shallow
        return pos - first >= MAX_DEPTH and nesting_depth(f) > MAX_DEPTH

    def clause(side: Any) -> tuple[RawClause, int | None]:
        nonlocal pos
        first = pos
        label = None
        if T[pos] == "NAME" and T[pos + 1] == "_COLON":
            label = pos
            pos += 2
        ty = T[pos]
        kind: Kind = "auto"
        if ty == "INIT":
            kind = "init"
            pos += 1
        elif ty == "ALWAYS":
            kind = "safety"
            pos += 1
        elif ty == "INFINITELY":
            kind = "justice"
            pos += 1
            expect("OFTEN")
        f = expr(_LV_ITE)
        expect("_SEMI")
        if too_deep(f, first):
            raise Decline
        return RawClause(side, kind, f, loc(first), V[label] if label is not None else None), label

    def bound() -> int:
        nonlocal pos
        k = pos
        if T[k] == "INT":
            pos = k + 1
            return number(k)
        if T[k] == "MINUS" and signed_int_at(k):
            pos = k + 2
            return -number(k + 1)
        raise Decline

    def domain() -> Domain:
        nonlocal pos
        ty = T[pos]
        if ty == "BOOL":
            pos += 1
            return BOOL
        if ty == "_LBRACE":
            pos += 1
            values = [name_token()]
            while T[pos] == "_COMMA":
                pos += 1
                values.append(name_token())
            expect("_RBRACE")
            if len(set(values)) != len(values):
                raise Decline
            return Domain.enum(values)
        lo = bound()
        expect("_DOTDOT")
        hi = bound()
        if lo > hi:
            raise Decline
        return Domain.int_range(lo, hi)

    def name_token() -> str:
        nonlocal pos
        if T[pos] != "NAME":
            raise Decline
        pos += 1
        return V[pos - 1]

    def contract() -> Contract:
        nonlocal pos
        pos += 1
        name_at = pos
        name = name_token()
        expect("_LBRACE")
        variables: list[Variable] = []
        raws: list[RawClause] = []
        labels: set[str] = set()
        while True:
            ty = T[pos]
            if ty == "INPUT" or ty == "OUTPUT":
                owner = "env" if ty == "INPUT" else "sys"
                pos += 1
                at = [pos]
                name_token()
                while T[pos] == "_COMMA":
                    pos += 1
                    at.append(pos)
                    name_token()
                expect("_COLON")
                dom = domain()
                expect("_SEMI")
                variables.extend(Variable(V[k], dom, owner, loc(k))  # type: ignore[arg-type]
                                 for k in at)
            elif ty == "ASSUME" or ty == "GUARANTEE":
                side = "assume" if ty == "ASSUME" else "guarantee"
                pos += 1
                expect("_LBRACE")
                while T[pos] != "_RBRACE":
                    rc, label = clause(side)
                    if label is not None:
                        if V[label] in labels:
                            raise Decline
                        labels.add(V[label])
                    raws.append(rc)
                pos += 1
            elif ty == "_RBRACE":
                pos += 1
                break
            else:
                raise Decline
        try:
            return build_contract(name, variables, raws, loc(name_at))
        except (SpecError, RecursionError):
            raise Decline from None

    def catom() -> ContractExpr:
        nonlocal pos
        k = pos
        if T[k] == "NAME":
            pos = k + 1
            return ContractRef(V[k], loc(k))
        if T[k] == "LPAR":
            pos = k + 1
            e = cexpr()
            expect("_RPAR")
            return e
        raise Decline

    def cquot() -> ContractExpr:
        nonlocal pos
        left = catom()
        while T[pos] == "MULOP":
            k = pos
            if V[k] != "/":
                raise Decline
            pos += 1
            left = ContractOp("/", (left, catom()), loc(k))
        return left

    def cchain(ty: str, op: Any, operand: Any) -> ContractExpr:
        nonlocal pos
        left = operand()
        if T[pos] != ty:
            return left  # type: ignore[no-any-return]
        k = pos
        args = [left]
        while T[pos] == ty:
            pos += 1
            args.append(operand())
        return ContractOp(op, tuple(args), loc(k))

    def cand() -> ContractExpr:
        return cchain("AND", "&&", cquot)

    def cexpr() -> ContractExpr:
        return cchain("OR", "||", cand)

    def check() -> CheckDecl:
        nonlocal pos
        k = pos
        pos += 1
        ty = T[pos]
        if ty in ("CONSISTENT", "COMPATIBLE", "WELL_SEPARATED", "VACUITY"):
            kind = V[pos]
            pos += 1
            e = cexpr()
            expect("_SEMI")
            return CheckDecl(kind, (e,), loc(k))
        a = cexpr()
        if T[pos] != "CMP" or V[pos] != "<=":
            raise Decline
        pos += 1
        b = cexpr()
        expect("_SEMI")
        return CheckDecl("refines", (a, b), loc(k))

    if start == "formula_only":
        f = expr(_LV_ITE)
        if T[pos] != "$END" or nesting_depth(f) > MAX_DEPTH:
            raise Decline
        return f
    items: list[Any] = []
    while True:
        ty = T[pos]
        if ty == "CONTRACT":
            items.append(contract())
        elif ty == "CHECK":
            items.append(check())
        elif ty == "$END":
            return items
        else:
            raise Decline

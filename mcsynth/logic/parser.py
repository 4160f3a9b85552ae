"""Parser of the native mcsynth spec language (``.mcs`` files).

Owns the text -> :class:`~mcsynth.logic.spec.Module` direction: contracts
with input/output declarations, assume/guarantee blocks of GR(1) clauses,
and ``check`` statements.

Two paths over one grammar.  Text is first read by :func:`_descent`, a
line-by-line regex lexer and a precedence-climbing (recursive-descent)
parser that builds the nodes directly; it accepts only what the grammar
accepts and declines at the first doubt (any syntax, name, type or depth
error), handing the text to the LALR path below, which reports the error.
A generated 25-cell / 5-robot system file (0.6 MB) parses about three times
faster than through the LALR tables; tests check that both paths build equal
modules with equal locations and that errors are the LALR path's.

The grammar (``grammar.lark``) is LALR(1); lark builds its tables.  The
syntax tree is never materialized: an embedded transformer builds AST nodes
during the reductions (lark's "tree-less" LALR mode).  Those tables are
driven by :class:`_FastLALR`, an integer-table loop fed by a one-regex
lexer that makes the same context decision as lark's contextual lexer;
lark's own driver and contextual lexer remain available
(:class:`_LarkDriver`), are used if lark's internals ever change shape, and
are checked against the table loop in the tests.

Locations: every Name, Const and Op node, variable, clause, contract and
check carries a :class:`Loc` with its source line; an operator node sits at
its operator token, a clause at its first token (label, kind or formula).

Each contract goes through :func:`mcsynth.logic.typecheck.build_contract`,
so name resolution, typing and GR(1) classification errors come from one
place.  Every lark error is translated into a :class:`SpecError` carrying
the exact :class:`Loc` and a message in plain words (what was found, what
was expected); nothing else escapes.
"""

from __future__ import annotations

import difflib
import gc
import re
import threading
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from lark import Lark, Token, Transformer
from lark.parse_tree_builder import ExpandSingleChild
from lark.parsers.lalr_analysis import Shift
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import MAX_DEPTH, Const, Formula, Name, Op, nesting_depth, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import CheckDecl, Contract, ContractExpr, ContractOp, ContractRef, Module
from mcsynth.logic.typecheck import Kind, RawClause, build_contract

__all__ = ["parse_text", "parse_file", "parse_formula", "RESERVED", "MAX_DEPTH", "CHECK_KINDS"]

#: words of the language that cannot name a variable, enum value or contract
RESERVED = frozenset({
    "contract", "input", "output", "bool", "boolean", "assume", "guarantee",
    "init", "always", "infinitely", "often", "check", "consistent", "compatible",
    "well_separated", "vacuity", "if", "then", "else", "next", "X", "U", "R",
    "true", "false", "TRUE", "FALSE", "True", "False",
})

#: kinds of ``check KIND C;`` statements (besides ``check A <= B;``)
CHECK_KINDS = ("consistent", "compatible", "well_separated", "vacuity")


_UNARY = {"NOT": "!", "NEXT_X": "X", "ALWAYS_OP": "G", "EVENTUALLY": "F"}
_BINARY = {"IFF": "<->", "IMPLIES": "->", "XOR": "^", "UNTIL": "U", "RELEASE": "R",
           "PLUS": "+", "MINUS": "-"}


class _Builder(Transformer):  # type: ignore[type-arg]
    """Reduction callbacks: build AST nodes with locations as lark reduces."""

    def __init__(self) -> None:
        super().__init__()
        self.reset("<string>", [])

    def reset(self, filename: str, lines: list[str]) -> None:
        self.filename = filename
        self.lines = lines
        # nodes written in parentheses (not flattened into an n-ary parent) and
        # the leftmost source position of nodes whose first token is not their
        # loc (``(`` and ``next(``); values keep the nodes alive so ids stay unique
        self.parens: dict[int, Any] = {}
        self.starts: dict[int, tuple[tuple[int, int], Any]] = {}
        # operator nodes built since the last clause: a bound on its depth
        self.ops = 0
        # n-ary ``&``/``|`` (and contract ``||``/``&&``) chains still growing:
        # id -> (node, its operands so far).  Copying the operand tuple at every
        # ``&&`` of a left-recursive chain would make an n-term chain cost n^2;
        # the list grows instead, and :meth:`_fin` writes it into the node when
        # a callback takes the node as an operand (before anyone can hash it)
        self.pending: dict[int, tuple[Any, list[Any]]] = {}

    # ------------------------------------------------------------ helpers
    def loc(self, tok: Token) -> Loc:
        return self.loc_at(tok.line or 1, tok.column or 1)

    def loc_at(self, line: int, col: int) -> Loc:
        lines = self.lines
        src = lines[line - 1] if 0 < line <= len(lines) else None
        return Loc(self.filename, line, col, src)

    def _start(self, f: Formula) -> tuple[int, int]:
        """Leftmost source position of formula ``f`` (its first token)."""
        best = (1 << 30, 0)
        node: Formula = f
        while True:
            if node.loc is not None:
                best = min(best, (node.loc.line, node.loc.col))
            s = self.starts.get(id(node))
            if s is not None:
                best = min(best, s[0])
            if isinstance(node, Op):
                node = node.args[0]
            else:
                return best

    def _fin(self, f: Any) -> Any:
        """``f`` with its operand list written in, if it is a growing chain."""
        got = self.pending.pop(id(f), None)
        if got is not None:
            object.__setattr__(f, "args", tuple(got[1]))
        return f

    def finish(self, value: Any) -> Any:
        """The parse result, its last chain (a lone formula) written in."""
        value = self._fin(value)
        self.pending.clear()
        return value

    # ------------------------------------------------------------ atoms
    def name(self, ch: list[Any]) -> Name:
        tok = ch[0]
        return Name(str(tok), False, self.loc(tok))

    def primed(self, ch: list[Any]) -> Name:
        tok, primes = ch
        if len(primes) > 1:
            raise SpecError(
                f"outside GR(1): {tok}{primes} is a nested next (only one step of next is "
                "allowed)", self.loc(primes))
        return Name(str(tok), True, self.loc(tok))

    def int_const(self, ch: list[Any]) -> Const:
        tok = ch[0]
        try:
            value = int(tok)
        except ValueError:
            raise SpecError(f"the number {str(tok)[:20]}... is too long", self.loc(tok)) from None
        return Const(value, self.loc(tok))

    def true(self, ch: list[Any]) -> Const:
        return Const(True, self.loc(ch[0]))

    def false(self, ch: list[Any]) -> Const:
        return Const(False, self.loc(ch[0]))

    def paren(self, ch: list[Any]) -> Formula:
        lpar, f = ch
        f = self._fin(f)
        self.parens[id(f)] = f
        self._note_start(f, lpar)
        return f

    def _note_start(self, f: Formula, tok: Token) -> None:
        pos = (tok.line or 1, tok.column or 1)
        old = self.starts.get(id(f))
        if old is None or pos < old[0]:
            self.starts[id(f)] = (pos, f)

    def next_call(self, ch: list[Any]) -> Formula:
        kw, _lpar, f = ch
        f = self._fin(f)
        try:
            g = prime(f)
        except ValueError as e:
            raise SpecError(f"outside GR(1): {e} in next(...) (only one step of next is "
                            "allowed)", self.loc(kw)) from None
        except RecursionError:
            raise SpecError("formula nested too deeply", self.loc(kw)) from None
        self.parens[id(g)] = g
        self._note_start(g, kw)
        return g

    # ------------------------------------------------------------ operators
    def neg(self, ch: list[Any]) -> Op:
        self.ops += 1
        tok, f = ch
        return Op("neg", (self._fin(f),), self.loc(tok))

    def unop(self, ch: list[Any]) -> Op:
        self.ops += 1
        tok, f = ch
        return Op(_UNARY[tok.type], (self._fin(f),), self.loc(tok))

    def binop(self, ch: list[Any]) -> Op:
        self.ops += 1
        a, tok, b = ch
        a, b = self._fin(a), self._fin(b)
        t = tok.type
        if t == "CMP":
            op = "=" if tok.value == "==" else tok.value
        elif t == "MULOP":
            op = tok.value
        else:
            op = _BINARY[t]
        return Op(op, (a, b), self.loc(tok))

    def nop(self, ch: list[Any]) -> Op:
        self.ops += 1
        a, tok, b = ch
        b = self._fin(b)
        op = "&" if tok.type == "AND" else "|"
        if isinstance(a, Op) and a.op == op and id(a) not in self.parens:
            # a is this chain's node so far, taken by nothing else (LALR reduces
            # each node once): it grows in place, see ``pending``
            got = self.pending.get(id(a))
            if got is None:
                got = self.pending[id(a)] = (a, list(a.args))
            got[1].append(b)
            return a
        return Op(op, (self._fin(a), b), self.loc(tok))

    def ite(self, ch: list[Any]) -> Op:
        self.ops += 1
        kw, c, _then, a, _else, b = ch
        return Op("ite", (self._fin(c), self._fin(a), self._fin(b)), self.loc(kw))

    # ------------------------------------------------------------ clauses
    def kind(self, ch: list[Any]) -> tuple[Kind, Token]:
        t = ch[0]
        k: Kind = "init" if t.type == "INIT" else "safety" if t.type == "ALWAYS" else "justice"
        return k, t

    def _clause(self, label: Token | None, kind: tuple[Kind, Token] | None,
                f: Formula) -> tuple[Kind, Formula, Loc, Token | None]:
        f = self._fin(f)
        if label is not None:
            self._not_reserved(label, "a clause label")
            where = self.loc(label)
        elif kind is not None:
            where = self.loc(kind[1])
        else:
            where = self.loc_at(*self._start(f))
        depth = _depth(f) if self.ops >= MAX_DEPTH else 0
        self.ops = 0
        if depth > MAX_DEPTH:
            raise SpecError(f"formula nested too deeply ({depth} levels; at most {MAX_DEPTH})",
                            where)
        # nodes of a finished clause are never combined again
        self.parens.clear()
        self.starts.clear()
        return (kind[0] if kind else "auto"), f, where, label

    def clause_lk(self, ch: list[Any]) -> tuple[Kind, Formula, Loc, Token | None]:
        return self._clause(ch[0], ch[1], ch[2])

    def clause_l(self, ch: list[Any]) -> tuple[Kind, Formula, Loc, Token | None]:
        return self._clause(ch[0], None, ch[1])

    def clause_k(self, ch: list[Any]) -> tuple[Kind, Formula, Loc, Token | None]:
        return self._clause(None, ch[0], ch[1])

    def clause_(self, ch: list[Any]) -> tuple[Kind, Formula, Loc, Token | None]:
        return self._clause(None, None, ch[0])

    def block(self, ch: list[Any]) -> tuple[str, list[tuple[RawClause, Token | None]]]:
        side: Any = "assume" if ch[0].type == "ASSUME" else "guarantee"
        out = [(RawClause(side, k, f, where, str(lab) if lab is not None else None), lab)
               for k, f, where, lab in ch[1:]]
        return "block", out

    # ------------------------------------------------------------ declarations
    def name_list(self, ch: list[Any]) -> list[Token]:
        return ch

    def bound(self, ch: list[Any]) -> tuple[int, Token]:
        return self.int_const(ch).value, ch[0]  # type: ignore[return-value]

    def dom_bool(self, ch: list[Any]) -> tuple[Domain, Token]:
        return BOOL, ch[0]

    def dom_range(self, ch: list[Any]) -> tuple[Domain, Token]:
        (lo, tlo), (hi, _thi) = ch
        if lo > hi:
            raise SpecError(f"empty integer range {lo}..{hi} (the lower bound exceeds the upper)",
                            self.loc(tlo))
        return Domain.int_range(lo, hi), tlo

    def dom_enum(self, ch: list[Any]) -> tuple[Domain, Token]:
        seen: set[str] = set()
        for tok in ch:
            self._not_reserved(tok, "an enum value")
            if str(tok) in seen:
                raise SpecError(f'duplicate enum value "{tok}"', self.loc(tok))
            seen.add(str(tok))
        return Domain.enum([str(t) for t in ch]), ch[0]

    def _not_reserved(self, tok: Token, what: str) -> None:
        if str(tok) in RESERVED:
            raise SpecError(f'"{tok}" is a reserved word and cannot be {what}', self.loc(tok))

    def decl(self, ch: list[Any]) -> tuple[str, list[Variable]]:
        owner_tok, names, (domain, _dtok) = ch
        owner = "env" if owner_tok.type == "INPUT" else "sys"
        out = []
        for tok in names:
            self._not_reserved(tok, "the name of a variable")
            out.append(Variable(str(tok), domain, owner, self.loc(tok)))  # type: ignore[arg-type]
        return "decl", out

    def contract(self, ch: list[Any]) -> Contract:
        _kw, name_tok = ch[0], ch[1]
        self._not_reserved(name_tok, "the name of a contract")
        variables: list[Variable] = []
        raws: list[RawClause] = []
        labels: dict[str, Loc] = {}
        for what, items in ch[2:]:
            if what == "decl":
                variables.extend(items)
                continue
            for rc, lab in items:
                if lab is not None:
                    if rc.name in labels:
                        raise SpecError(f'duplicate clause label "{rc.name}" (first used at '
                                        f"{labels[rc.name]})", self.loc(lab))
                    labels[str(rc.name)] = self.loc(lab)
                raws.append(rc)
        try:
            return build_contract(str(name_tok), variables, raws, self.loc(name_tok))
        except RecursionError:
            raise SpecError("formula nested too deeply", self.loc(name_tok)) from None

    # ------------------------------------------------------------ checks
    def cref(self, ch: list[Any]) -> ContractRef:
        return ContractRef(str(ch[0]), self.loc(ch[0]))

    def cparen(self, ch: list[Any]) -> ContractExpr:
        e = self._fin(ch[1])
        self.parens[id(e)] = e
        return e  # type: ignore[no-any-return]

    def cop(self, ch: list[Any]) -> ContractOp:
        a, tok, b = ch
        if tok.type == "MULOP" and tok != "/":
            raise SpecError(f'"{tok}" is not a contract operator; use || (composition), '
                            "&& (conjunction) or / (quotient)", self.loc(tok))
        op = "||" if tok.type == "OR" else "&&" if tok.type == "AND" else "/"
        b = self._fin(b)
        if op != "/" and isinstance(a, ContractOp) and a.op == op and id(a) not in self.parens:
            got = self.pending.get(id(a))
            if got is None:
                got = self.pending[id(a)] = (a, list(a.args))
            got[1].append(b)
            return a
        return ContractOp(op, (self._fin(a), b), self.loc(tok))  # type: ignore[arg-type]

    def check_rel(self, ch: list[Any]) -> CheckDecl:
        kw, a, rel, b = ch
        a, b = self._fin(a), self._fin(b)
        if rel != "<=":
            raise SpecError(f'unknown relation "{rel}" between contracts; '
                            'use "<=" (refinement)', self.loc(rel))
        self.parens.clear()
        return CheckDecl("refines", (a, b), self.loc(kw))

    def check_kind(self, ch: list[Any]) -> Token:
        return ch[0]  # type: ignore[no-any-return]

    def check_kind_decl(self, ch: list[Any]) -> CheckDecl:
        kw, kind, e = ch
        e = self._fin(e)
        self.parens.clear()
        return CheckDecl(str(kind), (e,), self.loc(kw))

    def start(self, ch: list[Any]) -> list[Any]:
        return ch


_depth = nesting_depth


class _DriverState:
    """The parser state lark's contextual lexer and our error reporting look at."""

    __slots__ = ("state_stack", "value_stack", "parse_conf")

    def __init__(self, start: int, parse_conf: Any) -> None:
        self.state_stack = [start]
        self.value_stack: list[Any] = []
        self.parse_conf = parse_conf

    @property
    def position(self) -> int:
        return self.state_stack[-1]


# ---------------------------------------------------------------- fast lexer
#
# The same tokens as grammar.lark, scanned by one regular expression.  The
# one context-dependent token is SIGNED_INT: lark's contextual lexer only
# offers it where the parser can take a literal, which is exactly "not
# right after an operand" -- so `x-1` is x minus 1 and `x = -1` a literal.

_KEYWORDS = {
    "contract": "CONTRACT", "input": "INPUT", "output": "OUTPUT", "bool": "BOOL",
    "boolean": "BOOL", "assume": "ASSUME", "guarantee": "GUARANTEE", "init": "INIT",
    "always": "ALWAYS", "infinitely": "INFINITELY", "often": "OFTEN", "check": "CHECK",
    "consistent": "CONSISTENT", "compatible": "COMPATIBLE", "well_separated": "WELL_SEPARATED",
    "vacuity": "VACUITY", "if": "IF", "then": "THEN", "else": "ELSE", "next": "NEXT",
    "X": "NEXT_X", "U": "UNTIL", "R": "RELEASE",
    "true": "TRUE", "TRUE": "TRUE", "True": "TRUE",
    "false": "FALSE", "FALSE": "FALSE", "False": "FALSE",
}
_SYMBOLS = {
    "<->": "IFF", "->": "IMPLIES", "||": "OR", "|": "OR", "&&": "AND", "&": "AND", "^": "XOR",
    "!=": "CMP", "!": "NOT", "[]": "ALWAYS_OP", "<>": "EVENTUALLY", "==": "CMP", "<=": "CMP",
    ">=": "CMP", "=": "CMP", "<": "CMP", ">": "CMP", "+": "PLUS", "-": "MINUS", "*": "MULOP",
    "/": "MULOP", "%": "MULOP", "(": "LPAR", ")": "_RPAR", "{": "_LBRACE", "}": "_RBRACE",
    ";": "_SEMI", ":": "_COLON", ",": "_COMMA", "..": "_DOTDOT",
}
_SYM_RE = "|".join(re.escape(k) for k in sorted(_SYMBOLS, key=len, reverse=True))
_COMMON = r"(?P<NL>\n)|(?P<WS>[ \t\r\f]+)|(?P<COMMENT>#[^\n]*|//[^\n]*)|" \
          r"(?P<NAME>[A-Za-z_][A-Za-z0-9_]*)|(?P<INT>[0-9]+)|(?P<PRIME>'+)|"
_SCAN_LITERAL = re.compile(_COMMON + r"(?P<SIGNED_INT>-[0-9]+)|(?P<SYM>" + _SYM_RE + ")")
_SCAN_AFTER_OPERAND = re.compile(_COMMON + r"(?P<SYM>" + _SYM_RE + ")")
_OPERAND_END = frozenset({"NAME", "INT", "SIGNED_INT", "PRIME", "_RPAR", "TRUE", "FALSE"})


def _tokens(text: str, state: _DriverState) -> Iterator[Token]:
    """Tokens of ``text`` with lark positions (1-based line and column)."""
    pos, n = 0, len(text)
    line, line_start = 1, 0
    scan = _SCAN_LITERAL.match
    keywords, symbols, after = _KEYWORDS, _SYMBOLS, _OPERAND_END
    new = str.__new__
    while pos < n:
        m = scan(text, pos)
        if m is None:
            raise UnexpectedCharacters(text, pos, line, pos - line_start + 1, state=state)
        kind = m.lastgroup
        end = m.end()
        if kind == "NL":
            line += 1
            line_start = end
        elif kind != "WS" and kind != "COMMENT":
            value = m.group()
            if kind == "NAME":
                kind = keywords.get(value, "NAME")
            elif kind == "SYM":
                kind = symbols[value]
            col = pos - line_start + 1
            # lark's Token.__new__ is a two-level Python call; fill the slots directly
            tok = new(Token, value)
            tok.type = kind  # type: ignore[assignment]
            tok.value = value
            tok.start_pos = pos
            tok.line = tok.end_line = line
            tok.column = col
            tok.end_column = col + end - pos
            tok.end_pos = end
            yield tok
            scan = _SCAN_AFTER_OPERAND.match if kind in after else _SCAN_LITERAL.match
        pos = end


class _FastLALR:
    """lark's LALR tables and callbacks, driven by a loop over integer tables.

    lark's own driver looks reductions up in dicts keyed by ``Rule`` objects
    (hashed in Python) and calls a pass-through for every unit rule of the
    precedence chain; here the tables are plain dicts of ints, chains of
    unit reductions are memoized, and tokens come from one regular
    expression (:func:`_tokens`).  Same tables, same callbacks, same
    exceptions: a 10,000-clause file parses about twice as fast.
    """

    def __init__(self, lk: Lark) -> None:
        frontend = lk.parser
        inner = frontend.parser.parser  # type: ignore[attr-defined]
        table = inner.parse_table
        self.parse_conf = _Conf(table.states)
        self.starts = dict(table.start_states)
        self.ends = dict(table.end_states)
        rule_index: dict[Any, int] = {}
        self.rules: list[tuple[int, str, Any]] = []
        n = max(table.states) + 1
        self.actions: list[dict[str, int]] = [{} for _ in range(n)]
        self.gotos: list[dict[str, int]] = [{} for _ in range(n)]
        for st, row in table.states.items():
            for sym, (action, arg) in row.items():
                if sym.isupper():
                    if action is Shift:
                        self.actions[st][sym] = arg
                    else:
                        i = rule_index.get(arg)
                        if i is None:
                            i = rule_index[arg] = len(self.rules)
                            cb = inner.callbacks[arg]
                            # a `?rule` reduced from one child returns that child:
                            # only the state changes, no call needed
                            if len(arg.expansion) == 1 and isinstance(cb, ExpandSingleChild):
                                cb = None
                            self.rules.append((len(arg.expansion), arg.origin.name, cb))
                        self.actions[st][sym] = ~i
                else:
                    self.gotos[st][sym] = arg
        # (state below, state on top, token type) -> top state after all unit reductions
        self.chains: dict[tuple[int, int, str], int] = {}

    def _chain(self, below: int, top: int, ttype: str) -> int:
        while True:
            a = self.actions[top].get(ttype)
            if a is None or a >= 0 or self.rules[~a][2] is not None:
                break
            top = self.gotos[below][self.rules[~a][1]]
        self.chains[(below, top, ttype)] = top
        return top

    def parse(self, text: str, start: str = "start") -> Any:
        state = _DriverState(self.starts[start], self.parse_conf)
        final = self.ends[start]
        sstack, vstack = state.state_stack, state.value_stack
        actions, gotos, rules, chains = self.actions, self.gotos, self.rules, self.chains
        token: Token | None = None
        for token in _tokens(text, state):
            ttype = token.type
            while True:
                a = actions[sstack[-1]].get(ttype)
                if a is None:
                    raise UnexpectedToken(token, set(actions[sstack[-1]]), state=state)
                if a >= 0:
                    sstack.append(a)
                    vstack.append(token)
                    break
                size, origin, callback = rules[~a]
                if callback is None:
                    key = (sstack[-2], sstack[-1], ttype)
                    top = chains.get(key)
                    if top is None:
                        top = self._chain(key[0], key[1], ttype)
                        chains[key] = top
                    sstack[-1] = top
                    continue
                if size:
                    args = vstack[-size:]
                    del vstack[-size:]
                    del sstack[-size:]
                else:
                    args = []
                vstack.append(callback(args))
                sstack.append(gotos[sstack[-1]][origin])
        if token is None:
            end = Token("$END", "", 0, 1, 1)
        else:
            end = Token("$END", "", token.end_pos, token.end_line, token.end_column)
        while True:
            a = actions[sstack[-1]].get("$END")
            if a is None or a >= 0:
                raise UnexpectedToken(end, set(actions[sstack[-1]]), state=state)
            size, origin, callback = rules[~a]
            if callback is None:
                sstack[-1] = gotos[sstack[-2]][origin]
                if sstack[-1] == final:
                    return vstack[-1]
                continue
            if size:
                args = vstack[-size:]
                del vstack[-size:]
                del sstack[-size:]
            else:
                args = []
            value = callback(args)
            sstack.append(gotos[sstack[-1]][origin])
            vstack.append(value)
            if sstack[-1] == final:
                return value


# ---------------------------------------------------------------- recursive descent
#
# The fast path for text that parses: a line-by-line regex lexer and a
# precedence-climbing parser over the same grammar, building the same nodes
# with the same locations as the LALR path above.  It only *accepts*: at the
# first thing it does not like (a syntax error, a reserved word, a bad range,
# a type error from build_contract, a too-deep formula, Python's recursion
# limit) it declines, and the text goes through the LALR path, which raises
# the exact error with its position and plain-words message.  So error
# messages are those of the grammar by construction, and
# ``test_parser*.py`` checks on the corpus and on random text that both paths
# give equal modules with equal locations.

class _Decline(Exception):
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
_LINE_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|([0-9]+)|('+)|(" + _SYM_RE
                         + r")|([^ \t\r\f])")
_GROUP_TYPE = ("BAD", "NAME", "INT", "PRIME", "BAD", "BAD")
_FIXED_TYPE = {**_KEYWORDS, **_SYMBOLS}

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


def _descent(text: str, filename: str, lines: list[str], start: str) -> Any:
    """Parse ``text`` like the grammar's ``start`` rule, or raise :class:`_Decline`."""
    T, V, LN, CO = _lex(lines)
    make_loc = _loc_maker(filename, lines)
    pos = 0

    def loc(k: int) -> Loc:
        return make_loc(LN[k], CO[k])  # type: ignore[no-any-return]

    def expect(ty: str) -> None:
        nonlocal pos
        if T[pos] != ty:
            raise _Decline
        pos += 1

    def number(k: int) -> int:
        try:
            return int(V[k])
        except ValueError:  # too many digits: the LALR path says so
            raise _Decline from None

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
                    raise _Decline
                pos += 1
                left = Name(V[k], True, loc(k))
            else:
                left = Name(V[k], False, loc(k))
            lv = _LV_ATOM
        elif ty == "INT":
            pos = k + 1
            left = Const(number(k), loc(k))
            lv = _LV_ATOM
        elif ty in _UNARY:
            if min_level > _LV_UNARY:
                raise _Decline
            pos = k + 1
            arg = expr(_LV_UNARY)
            left = Op(_UNARY[ty], (arg,), loc(k))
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
                raise _Decline from None
            lv = _LV_ATOM
        elif ty == "IF":
            if min_level > _LV_ITE:
                raise _Decline
            pos = k + 1
            c = expr(_LV_ITE)
            expect("THEN")
            a = expr(_LV_ITE)
            expect("ELSE")
            b = expr(_LV_ITE)
            # the else branch took every operator that follows
            return Op("ite", (c, a, b), loc(k))
        else:
            raise _Decline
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
        return pos - first >= MAX_DEPTH and _depth(f) > MAX_DEPTH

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
            raise _Decline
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
        raise _Decline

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
                raise _Decline
            return Domain.enum(values)
        lo = bound()
        expect("_DOTDOT")
        hi = bound()
        if lo > hi:
            raise _Decline
        return Domain.int_range(lo, hi)

    def name_token() -> str:
        nonlocal pos
        if T[pos] != "NAME":
            raise _Decline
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
                            raise _Decline
                        labels.add(V[label])
                    raws.append(rc)
                pos += 1
            elif ty == "_RBRACE":
                pos += 1
                break
            else:
                raise _Decline
        try:
            return build_contract(name, variables, raws, loc(name_at))
        except (SpecError, RecursionError):
            raise _Decline from None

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
        raise _Decline

    def cquot() -> ContractExpr:
        nonlocal pos
        left = catom()
        while T[pos] == "MULOP":
            k = pos
            if V[k] != "/":
                raise _Decline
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
            raise _Decline
        pos += 1
        b = cexpr()
        expect("_SEMI")
        return CheckDecl("refines", (a, b), loc(k))

    if start == "formula_only":
        f = expr(_LV_ITE)
        if T[pos] != "$END" or _depth(f) > MAX_DEPTH:
            raise _Decline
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
            raise _Decline


class _Conf:
    __slots__ = ("states",)

    def __init__(self, states: Any) -> None:
        self.states = states


_GRAMMAR = (Path(__file__).with_name("grammar.lark")).read_text(encoding="utf-8")
_LOCK = threading.Lock()
_BUILDER = _Builder()
_LARK: Lark | None = None
_PARSER: Any = None


def _lark() -> Lark:
    """lark's own LALR parser (contextual lexer, embedded transformer)."""
    global _LARK
    if _LARK is None:
        _LARK = Lark(_GRAMMAR, parser="lalr", lexer="contextual", transformer=_BUILDER,
                     start=["start", "formula_only"], maybe_placeholders=False)
    return _LARK


class _LarkDriver:
    """lark's own driver behind the interface of :class:`_FastLALR`."""

    def __init__(self, lk: Lark) -> None:
        self.lk = lk

    def parse(self, text: str, start: str = "start") -> Any:
        return self.lk.parse(text, start=start)


def _parser() -> Any:
    """The parser, built on first use: fast driver, or lark's own if its internals moved."""
    global _PARSER
    if _PARSER is None:
        try:
            _PARSER = _FastLALR(_lark())
        except (AttributeError, KeyError, TypeError):
            _PARSER = _LarkDriver(_lark())
    return _PARSER


def _run(parser: Any, text: str, filename: str, start: str) -> tuple[Any, list[str]]:
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    if parser is None:
        # parsing allocates only acyclic nodes; the collector's passes, set off
        # by allocation counts, would each walk the whole growing heap
        collecting = gc.isenabled()
        gc.disable()
        try:
            return _descent(text, filename, lines, start), lines
        except (_Decline, RecursionError):
            parser = _parser()
        finally:
            if collecting:
                gc.enable()
    with _LOCK:
        _BUILDER.reset(filename, lines)
        try:
            return _BUILDER.finish(parser.parse(text, start)), lines
        except UnexpectedInput as e:
            raise _syntax_error(e, text, filename, lines, start) from None
        except RecursionError:
            raise SpecError("formula nested too deeply", Loc(filename, 1, 1, lines[0])) from None
        finally:
            _BUILDER.reset("<string>", [])


def parse_text(text: str, filename: str = "<string>") -> Module:
    """Parse native spec text into a checked :class:`Module`.

    Raises :class:`SpecError` (with file, line, column and source line) for
    any syntax, name, type or GR(1) shape error.
    """
    return _module(None, text, filename)


def _module(parser: Any, text: str, filename: str) -> Module:
    items, _lines = _run(parser, text, filename, "start")
    contracts: list[Contract] = []
    checks: list[CheckDecl] = []
    for it in items:
        (contracts if isinstance(it, Contract) else checks).append(it)
    _check_contract_names(contracts, checks)
    return Module(tuple(contracts), tuple(checks), filename)


def parse_formula(text: str, filename: str = "<string>") -> Formula:
    """Parse one formula, without name resolution or type checking.

    Names stay :class:`Name` nodes (enum literals included) and temporal
    operators stay as written; use :func:`mcsynth.logic.typecheck.check_formula`
    to resolve and type-check the result against declared variables.
    """
    f, lines = _run(None, text, filename, "formula_only")
    depth = _depth(f)
    if depth > MAX_DEPTH:
        raise SpecError(f"formula nested too deeply ({depth} levels; at most {MAX_DEPTH})",
                        Loc(filename, 1, 1, lines[0]))
    return f  # type: ignore[no-any-return]


def parse_file(path: str | Path) -> Module:
    """Parse a ``.mcs`` file; errors name the file as given."""
    p = Path(path)
    text = read_source(path, "spec file")
    return parse_text(text, str(path))


def _check_contract_names(contracts: Sequence[Contract], checks: Sequence[CheckDecl]) -> None:
    seen: dict[str, Contract] = {}
    for c in contracts:
        if c.name in seen:
            first = seen[c.name].loc
            raise SpecError(f'duplicate contract "{c.name}" (first declared at {first})', c.loc)
        seen[c.name] = c
    declared = ", ".join(seen) or "(none)"
    for chk in checks:
        for ref in _refs(chk.args):
            if ref.name not in seen:
                raise SpecError(f'undeclared contract "{ref.name}", the declared contracts are: '
                                f"{declared}", ref.loc)


def _refs(exprs: Iterable[ContractExpr]) -> Iterable[ContractRef]:
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if isinstance(e, ContractRef):
            yield e
        else:
            stack.extend(e.args)


# ---------------------------------------------------------------- syntax errors

_KEYWORD_TERMINALS = {
    "CONTRACT": "contract", "INPUT": "input", "OUTPUT": "output", "BOOL": "bool",
    "ASSUME": "assume", "GUARANTEE": "guarantee", "INIT": "init", "ALWAYS": "always",
    "INFINITELY": "infinitely", "OFTEN": "often", "CHECK": "check",
    "CONSISTENT": "consistent", "COMPATIBLE": "compatible", "WELL_SEPARATED": "well_separated",
    "VACUITY": "vacuity", "IF": "if", "THEN": "then", "ELSE": "else", "NEXT": "next",
    "NEXT_X": "X", "UNTIL": "U", "RELEASE": "R", "TRUE": "true", "FALSE": "false",
}
_PUNCT_TERMINALS = {
    "IFF": "<->", "IMPLIES": "->", "OR": "||", "XOR": "^", "AND": "&&", "NOT": "!",
    "ALWAYS_OP": "[]", "EVENTUALLY": "<>", "CMP": "a comparison", "PLUS": "+", "MINUS": "-",
    "MULOP": "*", "PRIME": "'", "LPAR": "(", "_RPAR": ")", "_LBRACE": "{", "_RBRACE": "}",
    "_SEMI": ";", "_COLON": ":", "_COMMA": ",", "_DOTDOT": "..",
}
_FORMULA_START = {"NAME", "INT", "SIGNED_INT", "TRUE", "FALSE", "LPAR", "MINUS", "NEXT",
                  "NOT", "NEXT_X", "ALWAYS_OP", "EVENTUALLY", "IF"}
_BOOL_START = {"NOT", "NEXT_X", "ALWAYS_OP", "EVENTUALLY", "IF"}
_EXPR_START = {"NAME", "INT", "SIGNED_INT", "TRUE", "FALSE", "LPAR", "MINUS", "NEXT"}
_OPERATORS = {"IFF", "IMPLIES", "OR", "XOR", "AND", "UNTIL", "RELEASE", "CMP", "PLUS",
              "MINUS", "MULOP", "PRIME"}
_KINDS = {"INIT", "ALWAYS", "INFINITELY"}
_DOMAIN_START = {"BOOL", "INT", "SIGNED_INT", "_LBRACE"}


def _describe_found(tok: Token) -> str:
    t = tok.type
    if t == "$END":
        return "the end of the file"
    if t == "NAME":
        return f'the name "{tok}"'
    if t in ("INT", "SIGNED_INT"):
        return f"the number {tok}"
    if t in _KEYWORD_TERMINALS:
        return f'the keyword "{tok}"'
    return f'"{tok}"'


def _describe_expected(expected: set[str], context: str) -> str:
    exp = set(expected)
    parts: list[str] = []
    if context == "check" and exp & {"OR", "AND", "MULOP"}:
        exp -= {"OR", "AND", "MULOP"}
        parts.append("a contract operator (||, &&, /)")
    if context == "check" and "CMP" in exp:
        exp.discard("CMP")
        parts.append('"<="')
    if exp & _KINDS and "NAME" in exp and exp & _BOOL_START:
        exp -= _KINDS | _FORMULA_START
        parts.append("a clause")
    elif "NAME" in exp and exp & _BOOL_START:
        exp -= _FORMULA_START
        parts.append("a formula")
    elif {"NAME", "INT", "LPAR"} <= exp:
        exp -= _EXPR_START
        parts.append("a value or an expression")
    elif "CONSISTENT" in exp and "NAME" in exp:
        exp -= {"NAME", "LPAR", "CONSISTENT", "COMPATIBLE", "WELL_SEPARATED", "VACUITY"}
        parts.append("a contract name or a check kind (consistent, compatible, "
                     "well_separated, vacuity)")
    if _DOMAIN_START <= exp:
        exp -= _DOMAIN_START
        parts.append("a domain (bool, a range lo..hi or an enum {a, b, ...})")
    ops = exp & _OPERATORS
    if len(ops) >= 3:
        exp -= _OPERATORS
        parts.append("an operator")
    if {"INPUT", "OUTPUT", "ASSUME", "GUARANTEE"} <= exp:
        exp -= {"INPUT", "OUTPUT", "ASSUME", "GUARANTEE"}
        parts.append('a declaration ("input", "output")')
        parts.append('a block ("assume", "guarantee")')
    if {"CONTRACT", "CHECK"} <= exp:
        exp -= {"CONTRACT", "CHECK"}
        parts.append('"contract"')
        parts.append('"check"')
    for t in sorted(exp):
        if t == "$END":
            parts.append("the end of the file")
        elif t == "NAME":
            parts.append("a name")
        elif t in ("INT", "SIGNED_INT"):
            if "a number" not in parts:
                parts.append("a number")
        elif t in _KEYWORD_TERMINALS:
            parts.append(f'"{_KEYWORD_TERMINALS[t]}"')
        elif t in _PUNCT_TERMINALS:
            parts.append(_PUNCT_TERMINALS[t] if t == "CMP" else f'"{_PUNCT_TERMINALS[t]}"')
        else:
            parts.append(t.lower())
    if not parts:
        return "something else"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _context(state: Any) -> str:
    """What the parser was in the middle of: from the unreduced tokens on its stack."""
    stack = getattr(state, "value_stack", None)
    if not stack:
        return "top"
    for v in reversed(stack):
        if isinstance(v, Token):
            if v.type in ("INPUT", "OUTPUT"):
                return "declaration"
            if v.type in ("ASSUME", "GUARANTEE"):
                return "clause"
            if v.type == "CONTRACT":
                return "contract"
            if v.type == "CHECK":
                return "check"
    return "top"


_START_SYMBOLS = ("start", "formula_only")


def _can_shift(states: Any, stack: list[int], term: str) -> bool:
    """Whether the parser, from state ``stack``, would eventually shift ``term``.

    The row of a merged LALR state lists lookaheads that only lead to an
    error after some reductions (a ``)`` with no parenthesis open, say);
    running those reductions on a copy of the state stack tells.
    """
    stack = list(stack)
    for _ in range(10_000):  # every reduction shortens the input-independent work
        row = states[stack[-1]]
        if term not in row:
            return False
        action, arg = row[term]
        if action is Shift:
            return True
        if arg.origin.name in _START_SYMBOLS:
            return term == "$END"
        size = len(arg.expansion)
        if size:
            del stack[-size:]
        stack.append(states[stack[-1]][arg.origin.name][1])
    return False


class _Config:
    """The parser configuration just before the offending token was looked at."""

    def __init__(self, states: Any, state_stack: list[int], value_stack: list[Any]) -> None:
        self.states = states
        self.state_stack = state_stack
        self.value_stack = value_stack


def _configuration(e: UnexpectedInput, text: str, start: str) -> _Config | None:
    """Replay the tokens before the error without callbacks, stopping short of it.

    An LALR parser may reduce on a lookahead before it finds that the
    lookahead cannot be shifted; the configuration before those reductions
    is the one that knows everything that could have come next.
    """
    state = getattr(e, "state", None)
    try:
        states = state.parse_conf.states  # type: ignore[union-attr]
        sstack: list[int] = [_parser_start_state(start)]
    except (AttributeError, KeyError, TypeError):
        return None
    stop = e.pos_in_stream if e.pos_in_stream is not None else len(text)
    if isinstance(e, UnexpectedToken) and e.token.type == "$END":
        stop = len(text) + 1
    vstack: list[Any] = []
    try:
        for tok in _tokens(text, _DriverState(0, None)):
            if (tok.start_pos or 0) >= stop:
                break
            while True:
                action, arg = states[sstack[-1]][tok.type]
                if action is Shift:
                    sstack.append(arg)
                    vstack.append(tok)
                    break
                size = len(arg.expansion)
                if size:
                    del sstack[-size:]
                    del vstack[-size:]
                sstack.append(states[sstack[-1]][arg.origin.name][1])
                vstack.append(None)
    except UnexpectedCharacters as bad:
        if (bad.pos_in_stream or 0) < stop:
            return None
    except (KeyError, UnexpectedInput):
        return None  # the replay disagrees with the parse: keep lark's view
    return _Config(states, sstack, vstack)


def _parser_start_state(start: str) -> int:
    parser = _parser()
    if isinstance(parser, _FastLALR):
        return parser.starts[start]
    return _lark().parser.parser.parser.parse_table.start_states[start]  # type: ignore[attr-defined, no-any-return]


def _expected(config: _Config | None, fallback: Iterable[str]) -> set[str]:
    """Terminals the parser could really take at the error."""
    if config is None:
        return set(fallback)
    states, stack = config.states, config.state_stack
    try:
        exp = {t for t in states[stack[-1]] if t.isupper() and _can_shift(states, stack, t)}
    except (KeyError, IndexError):
        return set(fallback)
    return exp or set(fallback)


def _end_of_previous_token(lines: list[str], line: int, col: int) -> tuple[int, int] | None:
    """Position just after the last token before (line, col), skipping comments."""
    ln = line
    seg = lines[ln - 1][: col - 1] if 0 < ln <= len(lines) else ""
    while True:
        cut = len(seg)
        for mark in ("#", "//"):
            i = seg.find(mark)
            if 0 <= i < cut:
                cut = i
        stripped = seg[:cut].rstrip()
        if stripped:
            return ln, len(stripped) + 1
        ln -= 1
        if ln < 1:
            return None
        seg = lines[ln - 1]


def _syntax_error(e: UnexpectedInput, text: str, filename: str, lines: list[str],
                  start: str = "start") -> SpecError:
    def at(line: int, col: int) -> Loc:
        src = lines[line - 1] if 0 < line <= len(lines) else None
        return Loc(filename, line, col, src)

    if isinstance(e, UnexpectedCharacters):
        i = e.pos_in_stream if e.pos_in_stream is not None else -1
        ch = text[i] if 0 <= i < len(text) else "?"
        shown = ch if ch.isprintable() else repr(ch)[1:-1]
        config = _configuration(e, text, start)
        allowed = _expected(config, e.allowed or ())
        what = _describe_expected(allowed, _context(config or e.state)) if allowed else None
        msg = f'unexpected character "{shown}"'
        if ch == "'":
            msg += " (a prime can only follow a variable name, as in x')"
        elif what:
            msg += f"; expected {what}"
        return SpecError(msg, at(e.line, e.column))
    if isinstance(e, UnexpectedToken):
        tok = e.token
        config = _configuration(e, text, start)
        context = _context(config or e.state)
        expected = _expected(config, e.expected or ())
        found = _describe_found(tok)
        if tok.type == "$END":
            pos = _end_of_previous_token(lines, len(lines), len(lines[-1]) + 1) or (1, 1)
        else:
            pos = (tok.line or 1, tok.column or 1)
        hint = ""
        if tok.type in _KEYWORD_TERMINALS and "NAME" in expected:
            hint = " (a reserved word cannot be a name)"
        elif tok.type == "PRIME":
            hint = " (a prime can only follow a variable name, as in x')"
        elif tok.type == "EVENTUALLY" and "CMP" in expected:
            hint = ' (not-equal is written "!="; "<>" means eventually)'
        elif tok.type == "NAME":
            words = [_KEYWORD_TERMINALS[t] for t in expected if t in _KEYWORD_TERMINALS]
            close = difflib.get_close_matches(str(tok), words, n=1, cutoff=0.7)
            if close:
                hint = f' (did you mean "{close[0]}"?)'
        if "_SEMI" in expected and context in ("clause", "declaration", "check"):
            rest = expected - {"_SEMI"}
            what = {"clause": "the clause", "declaration": "the declaration",
                    "check": "the check"}[context]
            msg = f'expected ";" after {what}, found {found}'
            if hint:
                msg += hint
            elif rest and context != "declaration":
                msg += f" (or {_describe_expected(rest, context)} to continue it)"
            # a forgotten ";" shows up on the next line: point where it belongs
            if tok.type == "$END" or (tok.line or 0) > 0:
                prev = _end_of_previous_token(lines, pos[0], pos[1])
                if prev is not None and (prev[0] < pos[0] or tok.type == "$END"):
                    pos = prev
            return SpecError(msg, at(*pos))
        msg = f"expected {_describe_expected(expected, context)}, found {found}{hint}"
        return SpecError(msg, at(*pos))
    if isinstance(e, UnexpectedEOF):
        pos = _end_of_previous_token(lines, len(lines), len(lines[-1]) + 1) or (1, 1)
        return SpecError("unexpected end of the file", at(*pos))
    return SpecError(str(e).splitlines()[0] if str(e) else "syntax error", at(1, 1))

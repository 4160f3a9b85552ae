"""AST nodes with locations, built by lark's reduction callbacks.

:class:`Builder` is the transformer embedded in the LALR parser
(:mod:`mcsynth.logic.lalr`): the syntax tree is never materialized, each
reduction builds its :mod:`~mcsynth.logic.ast` node at once, with the
:class:`~mcsynth.errors.Loc` of its token.  It also owns the checks that need
no types (nested primes, reserved words as names, empty ranges, duplicate
enum values and labels, formula depth) and hands each contract to
:func:`mcsynth.logic.typecheck.build_contract`.
"""

from __future__ import annotations

from typing import Any

from lark import Token, Transformer

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import MAX_DEPTH, Const, Formula, Name, Op, nesting_depth, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import CheckDecl, Contract, ContractExpr, ContractOp, ContractRef
from mcsynth.logic.tokens import BINARY_OPS, RESERVED, UNARY_OPS
from mcsynth.logic.typecheck import Kind, RawClause, build_contract

__all__ = ["Builder"]


class Builder(Transformer):  # type: ignore[type-arg]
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
        return Op(UNARY_OPS[tok.type], (self._fin(f),), self.loc(tok))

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
            op = BINARY_OPS[t]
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
        depth = nesting_depth(f) if self.ops >= MAX_DEPTH else 0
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

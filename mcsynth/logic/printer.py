"""Printer of the native mcsynth spec language, and spec summaries.

Owns the AST -> text direction: :func:`format_formula` writes a formula
with the fewest parentheses the grammar (``grammar.lark``) needs to read it
back as the same tree, :func:`format_contract` / :func:`format_module`
write whole contracts and files that :func:`mcsynth.logic.parser.parse_text`
reads back to an equal :class:`~mcsynth.logic.spec.Module` (equality ignores
locations).  :func:`describe_spec` gives the numbers ``mcsynth show``
prints: variables with domains and sizes, clause counts per section and the
size of the state space.

Speed (a 20x20 design prints ~10^5 clauses): a shared node is formatted
once per contract (:class:`_Printer`), the garbage collector is paused
while the text is built (:func:`gc_paused`), and the text of a contract
is kept while the contract lives, since a design directory prints each
contract twice (its own file and ``system.mcs``).
"""

from __future__ import annotations

import gc
import math
import weakref
from contextlib import contextmanager
from functools import partial
from typing import Any, Iterator

from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.text import check_identifier
from mcsynth.logic.spec import (
    SECTIONS, Assertion, CheckDecl, Clause, Contract, ContractExpr, ContractRef, GR1Spec, Module,
)

__all__ = ["format_formula", "format_domain", "format_contract", "format_module",
           "format_contract_expr", "describe_spec", "gc_paused"]

# binding strength, low to high, as in grammar.lark
_ITE, _IFF, _IMP, _OR, _XOR, _AND, _UNTIL, _UNARY, _CMP, _ADD, _MUL, _NEG, _ATOM = range(13)

_LEVEL = {
    "ite": _ITE, "<->": _IFF, "->": _IMP, "|": _OR, "^": _XOR, "&": _AND, "U": _UNTIL,
    "R": _UNTIL, "!": _UNARY, "X": _UNARY, "G": _UNARY, "F": _UNARY,
    "=": _CMP, "!=": _CMP, "<": _CMP, "<=": _CMP, ">": _CMP, ">=": _CMP,
    "+": _ADD, "-": _ADD, "*": _MUL, "/": _MUL, "%": _MUL, "neg": _NEG,
}
_SYMBOL = {"&": "&&", "|": "||", "G": "[]", "F": "<>"}
_RIGHT_ASSOC = {"->", "U", "R"}
_NARY = {"&", "|"}


# per operator: (kind, level, text before/between operands, operand levels that need no
# parentheses); kind 0 n-ary (& |), 1 binary, 2 prefix (! X [] <> neg), 3 if-then-else
_NARY_OP, _BINARY_OP, _PREFIX_OP, _ITE_OP = range(4)


def _spec(op: str, level: int) -> tuple[int, int, str, int, int]:
    sym = _SYMBOL.get(op, op)
    if op in _NARY:
        return _NARY_OP, level, f" {sym} ", level + 1, 0
    if op == "ite":
        return _ITE_OP, level, "", 0, 0
    if level in (_UNARY, _NEG):
        # -(1) stays the operator applied to 1: the text -1 is the literal
        return _PREFIX_OP, level, "X " if op == "X" else "-" if op == "neg" else sym, \
            level + (1 if level == _NEG else 0), 0
    if level == _CMP:
        need_l, need_r = level + 1, level + 1
    elif op in _RIGHT_ASSOC:
        need_l, need_r = level + 1, level
    else:
        need_l, need_r = level, level + 1
    if op in ("U", "R"):
        need_l = _UNARY  # the left operand of U/R is a unary formula
    return _BINARY_OP, level, f" {sym} ", need_l, need_r


_SPEC = {op: _spec(op, level) for op, level in _LEVEL.items()}


def _leaf(f: Formula) -> tuple[str, int]:
    if isinstance(f, Name):
        return (f.name + "'" if f.primed else f.name), _ATOM
    if isinstance(f, Const):
        v = f.value
        if isinstance(v, bool):
            return ("true" if v else "false"), _ATOM
        if isinstance(v, int):
            # "-1" is one token (a negative literal), weaker than an atom
            return str(v), (_NEG if v < 0 else _ATOM)
        return str(v), _ATOM
    raise ValueError(f"cannot print {f!r}")


class _Printer:
    """Formats formulas, each shared node once.

    Generated contracts share sub-formulas (one ``position_r = n`` node in
    every clause that reads it, per-cell pieces used by many clauses), so
    the text of a node is kept by node identity for as long as
    the printer lives (one contract); the nodes stay alive meanwhile, so an
    ``id`` is never reused.  The text of a node is a pure function of the
    node, so the output is that of formatting every occurrence anew.  Each
    operator's layout comes from one table (:data:`_SPEC`), so a node costs
    one lookup there and one per operand in the memo.
    """

    __slots__ = ("memo",)

    def __init__(self) -> None:
        self.memo: dict[int, tuple[str, int]] = {}

    def fmt(self, f: Formula) -> tuple[str, int]:
        """Text of ``f`` and its binding level."""
        memo = self.memo
        got = memo.get(id(f))
        if got is not None:
            return got
        if type(f) is not Op:
            got = memo[id(f)] = _leaf(f)
            return got
        assert isinstance(f, Op)
        spec = _SPEC.get(f.op)
        if spec is None:
            raise ValueError(f"cannot print operator {f.op!r}")
        kind, level, sym, need_l, need_r = spec
        # an operand printed already is looked up here, without a call (most are:
        # generated clauses share their atoms and per-cell pieces)
        fmt, args = self.fmt, f.args
        if kind == _NARY_OP:
            parts = []
            for a in args:
                text, lv = memo.get(id(a)) or fmt(a)
                parts.append(text if lv >= need_l else "(" + text + ")")
            got = (sym.join(parts), level)
        elif kind == _BINARY_OP:
            left, right = args
            lt, ll = memo.get(id(left)) or fmt(left)
            rt, rl = memo.get(id(right)) or fmt(right)
            if ll < need_l:
                lt = "(" + lt + ")"
            if rl < need_r:
                rt = "(" + rt + ")"
            got = (lt + sym + rt, level)
        elif kind == _PREFIX_OP:
            a = args[0]
            text, lv = memo.get(id(a)) or fmt(a)
            # `!x = 1` means !(x = 1) but reads like (!x) = 1: spell it out
            if (lv < need_l or (level == _UNARY and lv == _CMP)
                    or (level == _NEG and isinstance(a, Const))):
                text = "(" + text + ")"
            got = (sym + text, level)
        else:
            tc, ta, tb = (fmt(x)[0] for x in args)
            got = (f"if {tc} then {ta} else {tb}", level)
        memo[id(f)] = got
        return got


def format_formula(f: Formula) -> str:
    """Native text of a formula, with minimal parentheses (primes as ``x'``)."""
    return _Printer().fmt(f)[0]


def format_domain(d: Domain) -> str:
    """``bool``, ``lo..hi`` or ``{a, b, c}``."""
    return str(d)


def _decl(v: Variable, width: int) -> str:
    # names are written bare: one that is not an identifier would be syntax
    check_identifier(v.name, "variable")
    if v.domain.kind == "enum":
        for val in v.domain.values:
            check_identifier(val, f"enum value of {v.name}")
    kw = "input " if v.owner == "env" else "output"
    return f"  {kw} {v.name.ljust(width)} : {format_domain(v.domain)};"


# the words of the language that cannot be a label: :data:`mcsynth.logic.tokens.RESERVED`,
# spelled out here because importing the parser imports lark, which costs more
# than printing a robot design (a test keeps the two equal)
_RESERVED = frozenset({
    "contract", "input", "output", "bool", "boolean", "assume", "guarantee",
    "init", "always", "infinitely", "often", "check", "consistent", "compatible",
    "well_separated", "vacuity", "if", "then", "else", "next", "X", "U", "R",
    "true", "false", "TRUE", "FALSE", "True", "False",
})


def _label(c: Clause) -> str:
    name = c.name
    if name and name.isidentifier() and name.isascii() and name not in _RESERVED:
        return f"{name}: "
    return ""


def _block(keyword: str, a: Assertion, p: _Printer) -> list[str]:
    if not len(a):
        return []
    out = [f"  {keyword} {{"]
    for kind, word in (("init", "init"), ("safety", "always"), ("justice", "infinitely often")):
        for c in getattr(a, kind):
            out.append(f"    {_label(c)}{word} {p.fmt(c.formula)[0]};")
    out.append("  }")
    return out


# the text of recently printed contracts, by identity: a design directory prints
# every contract to its own file and then again into system.mcs
_TEXTS: dict[int, tuple["weakref.ref[Contract]", str]] = {}


@contextmanager
def gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off for a while (restored after, also on errors).

    Printing a large contract allocates ~10^5 strings and tuples while ~10^6
    formula nodes are alive; every collection the allocations trigger would
    rescan that heap (over two thirds of the time on a 20x20 C_S), and the
    printer makes no cycles.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def format_contract(c: Contract) -> str:
    """A ``contract NAME { ... }`` block that parses back to ``c``."""
    got = _TEXTS.get(id(c))
    if got is not None and got[0]() is c:
        return got[1]
    width = max((len(v.name) for v in c.variables), default=0)
    p = _Printer()
    lines = [f"contract {check_identifier(c.name, 'contract name')} {{"]
    lines += [_decl(v, width) for v in c.inputs]
    lines += [_decl(v, width) for v in c.outputs]
    with gc_paused():
        lines += _block("assume", c.assumptions, p)
        lines += _block("guarantee", c.guarantees, p)
        # the nodes' texts go before the collector resumes: it would scan every one
        p.memo.clear()
    lines.append("}")
    text = "\n".join(lines) + "\n"
    key = id(c)
    try:
        ref = weakref.ref(c, partial(_forget, key))
    except TypeError:      # not weakly referenceable: not kept
        return text
    _TEXTS[key] = (ref, text)
    return text


def _forget(key: int, ref: "weakref.ref[Contract]") -> None:
    """The contract is gone: its entry goes too (unless the id has a new owner already)."""
    got = _TEXTS.get(key)
    if got is not None and got[0] is ref:
        del _TEXTS[key]


def _cexpr(e: ContractExpr) -> tuple[str, int]:
    if isinstance(e, ContractRef):
        return check_identifier(e.name, "contract name"), 4
    level = {"||": 1, "&&": 2, "/": 3}[e.op]
    parts = []
    for i, a in enumerate(e.args):
        text, lv = _cexpr(a)
        # quotient is left-associative: a right operand of the same level needs parentheses
        need = level + 1 if e.op != "/" or i > 0 else level
        parts.append(text if lv >= need else f"({text})")
    return f" {e.op} ".join(parts), level


def format_contract_expr(e: ContractExpr) -> str:
    """``A || (B && C) / D`` -- contract expressions of ``check`` statements."""
    return _cexpr(e)[0]


def _check(chk: CheckDecl) -> str:
    if chk.kind == "refines":
        a, b = chk.args
        return f"check {format_contract_expr(a)} <= {format_contract_expr(b)};"
    return f"check {chk.kind} {format_contract_expr(chk.args[0])};"


def format_module(m: Module) -> str:
    """Native text of a whole module: its contracts, then its checks."""
    parts = [format_contract(c) for c in m.contracts]
    text = "\n".join(parts)
    if m.checks:
        text += ("\n" if parts else "") + "".join(_check(c) + "\n" for c in m.checks)
    return text


def describe_spec(spec: GR1Spec | Contract) -> dict[str, Any]:
    """Summary of a spec for ``mcsynth show``: variables, clause counts, state space."""
    if isinstance(spec, Contract):
        spec = spec.to_spec()
    variables = [
        {"name": v.name, "owner": "input" if v.owner == "env" else "output",
         "domain": format_domain(v.domain), "kind": v.domain.kind, "size": v.domain.size}
        for v in spec.variables
    ]
    states = math.prod(v.domain.size for v in spec.variables)
    return {
        "name": spec.name,
        "variables": variables,
        "inputs": len(spec.inputs),
        "outputs": len(spec.outputs),
        "clauses": {s: len(spec.section(s)) for s in SECTIONS},
        "clause_count": spec.clause_count(),
        "states": states,
        "log2_states": sum(math.log2(v.domain.size) for v in spec.variables),
        "input_states": math.prod(v.domain.size for v in spec.inputs),
        "output_states": math.prod(v.domain.size for v in spec.outputs),
    }

"""The immutable formula AST.

Three node kinds keep pattern matching short:

* :class:`Const` -- ``True``/``False``, an integer, or an enum literal (a str);
* :class:`Name` -- a variable, possibly primed (``x'``, the next value);
* :class:`Op` -- an operator applied to arguments.

Operators (``Op.op``):

=============  ======================================================
propositional  ``!`` (1), ``&`` (n>=2), ``|`` (n>=2), ``->``, ``<->``, ``^`` (xor), ``ite`` (3)
comparison     ``=``, ``!=``, ``<``, ``<=``, ``>``, ``>=``
arithmetic     ``+``, ``-``, ``*``, ``/`` (floor), ``%``, ``neg`` (1)
temporal       ``X`` (next), ``G`` (always, ``[]``), ``F`` (eventually, ``<>``), ``U``, ``R``
=============  ======================================================

Locations are carried but do not take part in equality, so two specs parsed
from different files (or round-tripped through gr1c) compare equal when
their formulas are the same.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Sequence, Union

from mcsynth.errors import Loc

__all__ = [
    "Const", "Name", "Op", "Formula", "TRUE", "FALSE",
    "BOOL_OPS", "CMP_OPS", "ARITH_OPS", "TEMPORAL_OPS",
    "conj", "disj", "neg", "implies", "iff", "eq", "prime",
    "names", "has_temporal", "max_next_depth", "walk", "substitute", "operands",
    "nesting_depth", "MAX_DEPTH",
]

BOOL_OPS = frozenset({"!", "&", "|", "->", "<->", "^", "ite"})
CMP_OPS = frozenset({"=", "!=", "<", "<=", ">", ">="})
ARITH_OPS = frozenset({"+", "-", "*", "/", "%", "neg"})
TEMPORAL_OPS = frozenset({"X", "G", "F", "U", "R"})


# The constructors below write the instance dict directly instead of the
# generated frozen ``__init__`` (one ``object.__setattr__`` per field): the
# contract generators build hundreds of thousands of nodes, and this halves
# the cost of each.  The classes stay frozen dataclasses (fields, repr,
# ``replace``, no assignment after construction).


@dataclass(frozen=True, init=False)
class Const:
    value: bool | int | str
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def __init__(self, value: bool | int | str, loc: Loc | None = None) -> None:
        d = self.__dict__
        d["value"] = value
        d["loc"] = loc
        # keep True distinct from 1 in equality: (type, value) identifies a constant
        d["_key"] = (type(value).__name__, value)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Const) and self._key == other._key  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(("Const",) + self._key)  # type: ignore[attr-defined]


@dataclass(frozen=True, init=False)
class Name:
    name: str
    primed: bool = False
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def __init__(self, name: str, primed: bool = False, loc: Loc | None = None) -> None:
        d = self.__dict__
        d["name"] = name
        d["primed"] = primed
        d["loc"] = loc

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not Name:
            return NotImplemented
        assert isinstance(other, Name)
        return self.name == other.name and self.primed == other.primed

    def __hash__(self) -> int:
        return hash((self.name, self.primed))


@dataclass(frozen=True, init=False)
class Op:
    op: str
    args: tuple["Formula", ...]
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def __init__(self, op: str, args: tuple["Formula", ...], loc: Loc | None = None) -> None:
        d = self.__dict__
        d["op"] = op
        d["args"] = args
        d["loc"] = loc

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if other.__class__ is not Op:
            return NotImplemented
        assert isinstance(other, Op)
        # differing cached hashes settle inequality without walking the trees
        h1, h2 = self.__dict__.get("_hash"), other.__dict__.get("_hash")
        if h1 is not None and h2 is not None and h1 != h2:
            return False
        return self.op == other.op and self.args == other.args

    def __hash__(self) -> int:
        # a frozen node's hash is computed once: the generated one rehashes the subtree
        h: int | None = self.__dict__.get("_hash")
        if h is None:
            h = hash((self.op, self.args))
            self.__dict__["_hash"] = h
        return h

    def __getstate__(self) -> dict[str, object]:
        # str hashes differ between processes: never ship the cached one
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}


Formula = Union[Const, Name, Op]

TRUE = Const(True)
FALSE = Const(False)


def _assoc(op: str, unit: Const, parts: "Sequence[Formula]") -> Formula:
    """``op`` over ``parts``, flattening nested ``op`` and dropping ``unit``."""
    flat: list[Formula] = []
    for p in parts:
        # only a Const can equal the unit; `!=` on an Op would take two
        # reflected __eq__ calls to find that out
        if isinstance(p, Op):
            if p.op == op:
                flat.extend(p.args)
            else:
                flat.append(p)
        elif not isinstance(p, Const) or p != unit:
            flat.append(p)
    if not flat:
        return unit
    if len(flat) == 1:
        return flat[0]
    return Op(op, tuple(flat))


def conj(parts: "Sequence[Formula]") -> Formula:
    """Conjunction of ``parts`` (``TRUE`` when empty), flattening nested ``&``."""
    return _assoc("&", TRUE, parts)


def disj(parts: "Sequence[Formula]") -> Formula:
    """Disjunction of ``parts`` (``FALSE`` when empty), flattening nested ``|``."""
    return _assoc("|", FALSE, parts)


def operands(f: Formula, op: str) -> list[Formula]:
    """The operands of ``f`` read as a chain of ``op`` (nested ``op`` flattened; ``[f]`` else)."""
    if isinstance(f, Op) and f.op == op:
        out: list[Formula] = []
        for a in f.args:
            out.extend(operands(a, op))
        return out
    return [f]


def neg(f: Formula) -> Formula:
    if isinstance(f, Const):
        if f == TRUE:
            return FALSE
        if f == FALSE:
            return TRUE
    return Op("!", (f,))


def implies(a: Formula, b: Formula) -> Formula:
    return Op("->", (a, b))


def iff(a: Formula, b: Formula) -> Formula:
    return Op("<->", (a, b))


def eq(a: Formula, b: Formula | bool | int | str) -> Formula:
    rhs = b if isinstance(b, (Const, Name, Op)) else Const(b)
    return Op("=", (a, rhs))


def walk(f: Formula) -> Iterator[Formula]:
    """Every node of ``f``, pre-order."""
    stack = [f]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, Op):
            stack.extend(reversed(node.args))


def names(f: Formula) -> set[tuple[str, bool]]:
    """The ``(name, primed)`` pairs that occur in ``f``."""
    return {(n.name, n.primed) for n in walk(f) if isinstance(n, Name)}


def has_temporal(f: Formula) -> bool:
    return any(isinstance(n, Op) and n.op in TEMPORAL_OPS for n in walk(f))


#: deepest formula a reader accepts (``formula nested too deeply`` beyond): the
#: recursive passes downstream (type checking, evaluation, printing) need a few
#: Python frames per level
MAX_DEPTH = 250


def nesting_depth(f: Formula) -> int:
    """Nesting depth of ``f`` (an atom: 1), without recursion (the input may be adversarial)."""
    best = 0
    stack: list[tuple[Formula, int]] = [(f, 1)]
    while stack:
        node, d = stack.pop()
        if d > best:
            best = d
        if isinstance(node, Op):
            stack.extend((a, d + 1) for a in node.args)
    return best


def max_next_depth(f: Formula) -> int:
    """Nesting depth of next (``X`` and primes) in ``f``."""
    if isinstance(f, Const):
        return 0
    if isinstance(f, Name):
        return 1 if f.primed else 0
    inner = max((max_next_depth(a) for a in f.args), default=0)
    return inner + 1 if f.op == "X" else inner


def prime(f: Formula) -> Formula:
    """``X f`` pushed onto the variables: every name in ``f`` becomes primed.

    ValueError if ``f`` already contains a primed name or a temporal operator
    (that would be a nested next, outside GR(1)).
    """
    if isinstance(f, Const):
        return f
    if isinstance(f, Name):
        if f.primed:
            raise ValueError(f"nested next on {f.name}'")
        return Name(f.name, True, f.loc)
    if f.op in TEMPORAL_OPS:
        raise ValueError(f"temporal operator {f.op} under next")
    return Op(f.op, tuple(prime(a) for a in f.args), f.loc)


def substitute(f: Formula, mapping: "dict[tuple[str, bool], Formula]") -> Formula:
    """Replace names by formulas, keyed by ``(name, primed)``."""
    if isinstance(f, Const):
        return f
    if isinstance(f, Name):
        return mapping.get((f.name, f.primed), f)
    return Op(f.op, tuple(substitute(a, mapping) for a in f.args), f.loc)

"""Name resolution, type checking and GR(1) classification of clauses.

Parsers and importers produce raw formulas; :func:`build_contract` turns
them into a checked :class:`~mcsynth.logic.spec.Contract`: every name is
declared, Booleans and integers are not mixed, literals lie in the domain
they are compared with, and each clause has the GR(1) shape its section
demands.  Every error names the clause's location.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Literal, Sequence

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import (
    ARITH_OPS, CMP_OPS, TEMPORAL_OPS, Const, Formula, Name, Op, has_temporal, prime, walk,
)
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.spec import Assertion, Clause, Contract

__all__ = ["RawClause", "Kind", "check_formula", "classify", "build_contract", "check_names"]

Kind = Literal["init", "safety", "justice", "auto"]


@dataclass(frozen=True, init=False)
class RawClause:
    """A clause as a parser sees it: which side, which kind (or ``auto``), a formula."""

    side: Literal["assume", "guarantee"]
    kind: Kind
    formula: Formula
    loc: Loc | None = None
    name: str | None = None

    def __init__(self, side: Literal["assume", "guarantee"], kind: Kind, formula: Formula,
                 loc: Loc | None = None, name: str | None = None) -> None:
        # the generated frozen __init__ costs one object.__setattr__ per field;
        # generators create one RawClause per clause, 10^5 on a large map
        d = self.__dict__
        d["side"] = side
        d["kind"] = kind
        d["formula"] = formula
        d["loc"] = loc
        d["name"] = name


_IDENT_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_")


def check_names(variables: Sequence[Variable]) -> None:
    """Duplicate names and enum literals clashing with variables are errors."""
    seen: dict[str, Variable] = {}
    for v in variables:
        if v.name in seen:
            first = seen[v.name]
            where = f" (first declared at {first.loc})" if first.loc else ""
            raise SpecError(f'duplicate variable "{v.name}"{where}', v.loc)
        seen[v.name] = v
    for v in variables:
        if v.domain.is_enum:
            for lit in v.domain.values:
                if lit in seen:
                    raise SpecError(
                        f'enum value "{lit}" of {v.name} is also the name of a variable', v.loc)


def _loc(f: Formula, default: Loc | None) -> Loc | None:
    return f.loc or default


def _declared(vars_: dict[str, Variable]) -> str:
    return ", ".join(sorted(vars_)) or "(none)"


def check_formula(f: Formula, vars_: dict[str, Variable], loc: Loc | None = None) -> Formula:
    """Resolve enum literals and type-check ``f``; it must be Boolean.

    Returns the resolved formula.  Raises :class:`SpecError` at the node.
    """
    resolved, typ = _check(f, vars_, loc)
    if typ != "bool":
        raise SpecError(f"expected a Boolean formula, got {_typename(typ)}", _loc(f, loc))
    return resolved


_Type = object  # "bool" | "int" | Domain (enum) | ("lit", str)


def _typename(t: _Type) -> str:
    if isinstance(t, Domain):
        return f"a value of {t}"
    if isinstance(t, tuple):
        return f'the enum value "{t[1]}"'
    return "an integer" if t == "int" else "a Boolean"


def _check(f: Formula, vars_: dict[str, Variable], loc: Loc | None) -> tuple[Formula, _Type]:
    here = _loc(f, loc)
    if isinstance(f, Const):
        if isinstance(f.value, bool):
            return f, "bool"
        if isinstance(f.value, int):
            return f, "int"
        return f, ("lit", f.value)
    if isinstance(f, Name):
        v = vars_.get(f.name)
        if v is None:
            for other in vars_.values():
                if other.domain.is_enum and f.name in other.domain.values:
                    if f.primed:
                        raise SpecError(f'enum value "{f.name}" cannot be primed', here)
                    return Const(f.name, f.loc), ("lit", f.name)
            raise SpecError(
                f'undeclared variable "{f.name}", the declared variables are: {_declared(vars_)}',
                here)
        d = v.domain
        return f, ("bool" if d.is_bool else "int" if d.is_int else d)
    op = f.op
    parts = [_check(a, vars_, loc) for a in f.args]
    args = tuple(p[0] for p in parts)
    types = [p[1] for p in parts]
    out = Op(op, args, f.loc)
    if op in ("!", "&", "|", "->", "<->", "^") or op in TEMPORAL_OPS:
        for a, t in zip(f.args, types):
            if t != "bool":
                raise SpecError(f'operator "{_sym(op)}" needs Boolean operands, got {_typename(t)}',
                                _loc(a, here))
        return out, "bool"
    if op == "ite":
        if types[0] != "bool":
            raise SpecError("the condition of if-then-else must be Boolean", _loc(f.args[0], here))
        if types[1] != types[2]:
            raise SpecError("the branches of if-then-else have different types", here)
        return out, types[1]
    if op in ARITH_OPS:
        for a, t in zip(f.args, types):
            if t != "int":
                raise SpecError(f'operator "{_sym(op)}" needs integer operands, got {_typename(t)}',
                                _loc(a, here))
        return out, "int"
    if op in CMP_OPS:
        (a, ta), (b, tb) = parts
        if op in ("=", "!="):
            _check_equal_types(f, ta, tb, vars_, here)
        else:
            for x, t in ((f.args[0], ta), (f.args[1], tb)):
                if t != "int":
                    raise SpecError(f'operator "{op}" needs integer operands, got {_typename(t)}',
                                    _loc(x, here))
        _check_literal_range(f, vars_, here)
        return out, "bool"
    raise SpecError(f'unknown operator "{op}"', here)


def _sym(op: str) -> str:
    return {"G": "[]", "F": "<>", "neg": "-"}.get(op, op)


def _check_equal_types(f: Op, ta: _Type, tb: _Type, vars_: dict[str, Variable],
                       here: Loc | None) -> None:
    if ta == tb and not isinstance(ta, tuple):
        return
    # enum variable against a literal (either side), or two literals
    for t_enum, t_lit, node in ((ta, tb, f.args[1]), (tb, ta, f.args[0])):
        if isinstance(t_enum, Domain) and isinstance(t_lit, tuple):
            if t_lit[1] not in t_enum.values:
                raise SpecError(
                    f'"{t_lit[1]}" is not a value of {t_enum}', _loc(node, here))
            return
    if isinstance(ta, tuple) and isinstance(tb, tuple):
        return
    raise SpecError(f"cannot compare {_typename(ta)} with {_typename(tb)}", here)


def _check_literal_range(f: Op, vars_: dict[str, Variable], here: Loc | None) -> None:
    a, b = f.args
    for var_side, const_side in ((a, b), (b, a)):
        if isinstance(var_side, Name) and isinstance(const_side, Const):
            v = vars_.get(var_side.name)
            val = const_side.value
            if v is None or not v.domain.is_int or isinstance(val, (bool, str)):
                continue
            d = v.domain
            if f.op in ("=", "!=") and not d.lo <= val <= d.hi:
                raise SpecError(
                    f"value {val} is outside the domain {d} of {var_side.name}",
                    _loc(const_side, here))


def _strip_g(f: Formula) -> Formula:
    return f.args[0] if isinstance(f, Op) and f.op == "G" else f


def _push_next(f: Formula, here: Loc | None) -> Formula:
    """Rewrite ``X g`` as ``g`` with primed names; error on nesting."""
    if isinstance(f, (Const, Name)):
        return f
    if f.op == "X":
        try:
            return prime(_push_next(f.args[0], here))
        except ValueError as e:
            raise SpecError(f"outside GR(1): {e} (only one step of next is allowed)",
                            _loc(f, here)) from None
    return Op(f.op, tuple(_push_next(a, here) for a in f.args), f.loc)


def classify(formula: Formula, kind: Kind, loc: Loc | None) -> tuple[Kind, Formula]:
    """The GR(1) kind of a clause and its propositional body.

    ``auto`` classifies by shape: ``[]<> p`` is justice, ``[] p`` safety,
    a formula without temporal operators an initial condition.  Anything
    else (``<> p``, ``p U q``, nested next, next in init or justice) is
    outside GR(1) and an error that says which operator is the problem.
    """
    f = formula
    if kind == "auto":
        if isinstance(f, Op) and f.op == "G":
            inner = f.args[0]
            if isinstance(inner, Op) and inner.op == "F":
                kind, f = "justice", inner.args[0]
            else:
                kind, f = "safety", inner
        else:
            kind = "init"
    elif kind == "safety":
        f = _strip_g(f)
    elif kind == "justice":
        if isinstance(f, Op) and f.op == "G" and isinstance(f.args[0], Op) and f.args[0].op == "F":
            f = f.args[0].args[0]
        elif isinstance(f, Op) and f.op == "F":
            f = f.args[0]
    f = _push_next(f, loc)
    for node in walk(f):
        if isinstance(node, Op) and node.op in TEMPORAL_OPS:
            what = {"G": "[] (always)", "F": "<> (eventually)", "U": "U (until)",
                    "R": "R (release)", "X": "X (next)"}[node.op]
            raise SpecError(
                f"outside GR(1): {what} cannot appear inside a{'n' if kind == 'init' else ''} "
                f"{kind} clause; GR(1) allows init, [] safety and []<> justice clauses only",
                _loc(node, loc))
        if isinstance(node, Name) and node.primed and kind != "safety":
            raise SpecError(
                f"outside GR(1): next value {node.name}' in a{'n' if kind == 'init' else ''} "
                f"{kind} clause (next is allowed in [] safety clauses only)", _loc(node, loc))
    assert not has_temporal(f)
    return kind, f


# ---------------------------------------------------------------- fast path
#
# One pass per clause instead of the four walks above (_check, _push_next,
# classify's walk, _check_env_side).  It only *accepts*: whenever it sees
# anything the slow path would reject or rewrite beyond enum resolution (a
# type error, a temporal operator or X below the clause's wrapper, a prime
# or an output where the section forbids it), it gives up and the clause
# goes through the slow path, which raises the exact error at the exact
# position.  So messages stay those of the slow path by construction.

_PRIMED, _SYS, _PRIMED_SYS, _TEMPORAL = 1, 2, 4, 8
_PROP_OPS = frozenset({"!", "&", "|", "->", "<->", "^"}) | TEMPORAL_OPS


class _Slow(Exception):
    """The fast path declines a formula; the slow path decides."""


# a node's summary: (type, resolved node, flags)
_Summary = tuple[_Type, Formula, int]


class _FastChecker:
    """Memoized one-pass checker over the variables of one contract.

    Summaries are memoized by node identity, so a subformula the generator
    shares between clauses is checked once; the memo keeps each node alive,
    so an identity is never reused while the checker lives.
    """

    def __init__(self, vars_: dict[str, Variable]) -> None:
        self.vars_ = vars_
        # name -> (type, flags unprimed, flags primed)
        self.info: dict[str, tuple[_Type, int, int]] = {}
        self.ranges: dict[str, tuple[int, int]] = {}
        self.lits: set[str] = set()
        for v in vars_.values():
            d = v.domain
            t: _Type = "bool" if d.is_bool else "int" if d.is_int else d
            sys_ = v.owner == "sys"
            self.info[v.name] = (t, _SYS if sys_ else 0,
                                 _PRIMED | (_SYS | _PRIMED_SYS if sys_ else 0))
            if d.is_int:
                self.ranges[v.name] = (d.lo, d.hi)
            if d.is_enum:
                self.lits.update(str(x) for x in d.values)
        self.memo: dict[int, tuple[Formula, _Type, Formula, int]] = {}

    def _leaf(self, f: Formula) -> _Summary:
        if isinstance(f, Name):
            info = self.info.get(f.name)
            if info is None:
                if f.primed or f.name not in self.lits:
                    raise _Slow
                return ("lit", f.name), Const(f.name, f.loc), 0
            return info[0], f, info[2] if f.primed else info[1]
        if isinstance(f, Const):
            v = f.value
            if isinstance(v, bool):
                return "bool", f, 0
            if isinstance(v, int):
                return "int", f, 0
            return ("lit", v), f, 0
        raise _Slow

    def visit(self, f: Formula) -> _Summary:
        if f.__class__ is not Op:
            return self._leaf(f)
        assert isinstance(f, Op)
        memo = self.memo
        hit = memo.get(id(f))
        if hit is not None:
            return hit[1], hit[2], hit[3]
        if f.op not in _PROP_OPS:
            if f.op in CMP_OPS:
                atom = self._atom(f)
                if atom is not None:
                    return atom
            return self._general(f)
        # the common case, Boolean connectives: no lists, no rebuilding; any
        # enum literal to resolve below sends the node to the general path
        flags = 0
        info_of = self.info.get
        for a in f.args:
            ca = a.__class__
            if ca is Op:
                hit = memo.get(id(a))
                if hit is None:
                    t, r, fl = self.visit(a)
                else:
                    t, r, fl = hit[1], hit[2], hit[3]
                if r is not a:
                    return self._general(f)
            elif ca is Name:
                assert isinstance(a, Name)
                info = info_of(a.name)
                if info is None:
                    return self._general(f)
                t, fl = info[0], info[2] if a.primed else info[1]
            elif ca is Const:
                assert isinstance(a, Const)
                if not isinstance(a.value, bool):
                    raise _Slow
                t, fl = "bool", 0
            else:
                raise _Slow
            if t != "bool":
                raise _Slow
            flags |= fl
        if f.op in TEMPORAL_OPS:
            flags |= _TEMPORAL
        memo[id(f)] = (f, "bool", f, flags)
        return "bool", f, flags

    def _atom(self, f: Op) -> _Summary | None:
        """``x = 3`` or ``cmd = stay`` (a variable against a literal), or None.

        These are most of the nodes of a generated contract; the general path
        would build lists for them.  Anything unusual is left to it.
        """
        args = f.args
        if len(args) != 2:
            return None
        a, b = args
        if a.__class__ is not Name or b.__class__ not in (Const, Name):
            return None
        assert isinstance(a, Name)
        info = self.info.get(a.name)
        if info is None:
            return None
        t = info[0]
        flags = info[2] if a.primed else info[1]
        out: Formula = f
        if b.__class__ is Const:
            assert isinstance(b, Const)
            val = b.value
            if t != "int" or val.__class__ is not int:
                return None
            if f.op == "=" or f.op == "!=":
                lo, hi = self.ranges[a.name]
                if not lo <= val <= hi:
                    return None
        else:
            assert isinstance(b, Name)
            # an enum value, resolved to a literal
            if not isinstance(t, Domain) or f.op not in ("=", "!=") or b.primed \
                    or b.name in self.info or b.name not in t.values:
                return None
            out = Op(f.op, (a, Const(b.name, b.loc)), f.loc)
        self.memo[id(f)] = (f, "bool", out, flags)
        return "bool", out, flags

    def _general(self, f: Op) -> _Summary:
        op, args = f.op, f.args
        info_of = self.info.get
        types: list[_Type] = []
        outs: list[Formula] = []
        flags = 0
        changed = False
        # leaves inline: most nodes are names and constants under an atom
        for a in args:
            ca = a.__class__
            t: _Type
            r: Formula
            if ca is Name:
                assert isinstance(a, Name)
                info = info_of(a.name)
                if info is None:
                    t, r, fl = self._leaf(a)
                    changed = True
                else:
                    t, r = info[0], a
                    flags |= info[2] if a.primed else info[1]
            elif ca is Const:
                assert isinstance(a, Const)
                v = a.value
                t = "bool" if isinstance(v, bool) else "int" if isinstance(v, int) else ("lit", v)
                r = a
            else:
                t, r, fl = self.visit(a)
                flags |= fl
                if r is not a:
                    changed = True
            types.append(t)
            outs.append(r)
        if op in _PROP_OPS:
            for t in types:
                if t != "bool":
                    raise _Slow
            if op in TEMPORAL_OPS:
                flags |= _TEMPORAL
            t = "bool"
        elif op in CMP_OPS:
            if len(types) != 2:
                raise _Slow
            ta, tb = types
            if op == "=" or op == "!=":
                if not (ta == tb and not isinstance(ta, tuple)):
                    if isinstance(ta, Domain) and isinstance(tb, tuple):
                        if tb[1] not in ta.values:
                            raise _Slow
                    elif isinstance(tb, Domain) and isinstance(ta, tuple):
                        if ta[1] not in tb.values:
                            raise _Slow
                    elif not (isinstance(ta, tuple) and isinstance(tb, tuple)):
                        raise _Slow
                # a literal outside an integer variable's domain (either side)
                a, b = args
                if a.__class__ is Const:
                    a, b = b, a
                if a.__class__ is Name and b.__class__ is Const:
                    assert isinstance(a, Name) and isinstance(b, Const)
                    rng = self.ranges.get(a.name)
                    val = b.value
                    if (rng is not None and not isinstance(val, (bool, str))
                            and not rng[0] <= val <= rng[1]):
                        raise _Slow
            elif ta != "int" or tb != "int":
                raise _Slow
            t = "bool"
        elif op in ARITH_OPS:
            for t in types:
                if t != "int":
                    raise _Slow
            t = "int"
        elif op == "ite":
            if len(types) != 3 or types[0] != "bool" or types[1] != types[2]:
                raise _Slow
            t = types[1]
        else:
            raise _Slow
        out: Formula = Op(op, tuple(outs), f.loc) if changed else f
        self.memo[id(f)] = (f, t, out, flags)
        return t, out, flags

    def clause(self, rc: RawClause) -> tuple[Kind, Formula]:
        """``classify(check_formula(...))`` plus the assumption rules, or :class:`_Slow`."""
        f, kind = rc.formula, rc.kind
        wrapped = False
        if isinstance(f, Op) and f.op in ("G", "F"):
            if len(f.args) != 1:
                raise _Slow
            if kind == "auto":
                if f.op == "G":
                    inner = f.args[0]
                    if isinstance(inner, Op) and inner.op == "F":
                        if len(inner.args) != 1:
                            raise _Slow
                        kind, f, wrapped = "justice", inner, True
                    else:
                        kind, f, wrapped = "safety", f, True
                else:
                    kind = "init"
            elif kind == "safety":
                if f.op == "G":
                    wrapped = True
            elif kind == "justice":
                if f.op == "G" and isinstance(f.args[0], Op) and f.args[0].op == "F":
                    if len(f.args[0].args) != 1:
                        raise _Slow
                    f, wrapped = f.args[0], True
                elif f.op == "F":
                    wrapped = True
        elif kind == "auto":
            kind = "init"
        if wrapped:
            assert isinstance(f, Op)
            if len(f.args) != 1:
                raise _Slow
            f = f.args[0]
        t, body, flags = self.visit(f)
        if t != "bool" or flags & _TEMPORAL:
            raise _Slow
        if kind != "safety" and flags & _PRIMED:
            raise _Slow
        if rc.side == "assume":
            if kind == "init" and flags & _SYS:
                raise _Slow
            if kind == "safety" and flags & _PRIMED_SYS:
                raise _Slow
        return kind, body


def _slow_clause(rc: RawClause, vars_: dict[str, Variable]) -> tuple[Kind, Formula]:
    """The reference path: every check in its own walk, exact errors."""
    resolved = check_formula(rc.formula, vars_, rc.loc)
    kind, body = classify(resolved, rc.kind, rc.loc)
    if rc.side == "assume":
        _check_env_side(kind, body, vars_, rc.loc)
    return kind, body


def build_contract(name: str, variables: Sequence[Variable], clauses: Iterable[RawClause],
                   loc: Loc | None = None) -> Contract:
    """Check and classify raw clauses into a :class:`Contract`."""
    check_names(variables)
    vars_ = {v.name: v for v in variables}
    sections: dict[tuple[str, str], list[Clause]] = {
        (s, k): [] for s in ("assume", "guarantee") for k in ("init", "safety", "justice")}
    fast = _FastChecker(vars_)
    for rc in clauses:
        try:
            kind, body = fast.clause(rc)
        except _Slow:
            kind, body = _slow_clause(rc, vars_)
        sections[(rc.side, kind)].append(Clause(body, rc.loc, rc.name))
    inputs = tuple(v for v in variables if v.owner == "env")
    outputs = tuple(v for v in variables if v.owner == "sys")

    def assertion(side: str) -> Assertion:
        return Assertion(tuple(sections[(side, "init")]), tuple(sections[(side, "safety")]),
                         tuple(sections[(side, "justice")]))

    return Contract(name, inputs, outputs, assertion("assume"), assertion("guarantee"), loc)


def _check_env_side(kind: str, body: Formula, vars_: dict[str, Variable],
                    loc: Loc | None) -> None:
    for node in walk(body):
        if not isinstance(node, Name):
            continue
        v = vars_[node.name]
        if kind == "init" and v.owner == "sys":
            raise SpecError(
                f'an initial assumption may only mention inputs; "{v.name}" is an output',
                _loc(node, loc))
        if kind == "safety" and node.primed and v.owner == "sys":
            raise SpecError(
                f"an assumption cannot constrain the next value of output \"{v.name}\" "
                f"(the environment moves first)", _loc(node, loc))
